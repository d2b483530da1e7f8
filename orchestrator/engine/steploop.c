/* The master's communication steps in C (orchestrator/engine/steploop.py builds and loads it).

   The same loop as Master._loop in orchestrator/engine/master.py, over the plan that
   Master._compile built: per component, in stepping order, its input sets (values gathered
   from the value tables into a buffer, one fmi2Set<Type> call), fmi2DoStep(t_k, h) and its
   output gets (one fmi2Get<Type> call writing straight into a run of a value table); then
   the recording row. Gauss-Seidel gets each component's outputs right after its step,
   Jacobi after every component stepped.

   Doubles are only moved, never computed, except the communication points
   t_k = t0 + k h and t_k+1 = t0 + (k + 1) h, evaluated as Python evaluates them (an int64
   converted to double, one product, one sum; built with -ffp-contract=off so that no fused
   multiply-add changes them), so a run is bit-identical to the Python loop.

   A status > 1 (fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending) stops the loop: the caller
   gets the steps completed and which component, call and status failed; the value tables
   hold what they held at that moment in the Python loop. */

#include <stddef.h>
#include <stdint.h>

typedef void (*fmi_fn)(void); /* any FMI function; cast to its own type to be called */
typedef int (*set_real_fn)(void *c, const unsigned *vr, size_t n, const double *v);
typedef int (*set_int_fn)(void *c, const unsigned *vr, size_t n, const int *v);
typedef int (*get_real_fn)(void *c, const unsigned *vr, size_t n, double *v);
typedef int (*get_int_fn)(void *c, const unsigned *vr, size_t n, int *v);
typedef int (*do_step_fn)(void *c, double t, double h, int no_set_prior_state);

/* One fmi2Get<Type> or fmi2Set<Type> call of a component. */
typedef struct {
    fmi_fn fn;           /* the FMU's function */
    int32_t real;        /* 1: fmi2Real values (table R), 0: fmi2Integer/fmi2Boolean (table I) */
    int32_t n;           /* number of values */
    const unsigned *vrs; /* their value references */
    void *buf;           /* gets: the run of the table they go to; sets: the input buffer */
    const int64_t *src;  /* sets: buf[j] = table[src[j]] */
} transfer;

typedef struct {
    void *component;
    fmi_fn do_step;
    int32_t n_sets, n_gets;
    const transfer *sets, *gets;
} component;

typedef struct {
    int32_t n_components; /* in stepping order */
    int32_t jacobi;
    const component *components;
    double t0, h;
    const double *R;   /* the value tables */
    const int32_t *I;
    /* the recording: row k+1 = t_k+1, R[rec_real[...]], I[rec_int[...]] */
    double *data;
    int64_t n_columns;
    int32_t n_rec_real, n_rec_int;
    const int64_t *rec_real, *rec_int;
    double *rows;      /* if not NULL: set to k + 2 after step k (rows recorded so far) */
    int64_t row0;      /* the row data[0] holds: 0 for a whole table, the first row of a chunk */
} plan;

/* Where a run stopped: component index (stepping order), phase, transfer index, status. */
typedef struct {
    int32_t component;
    int32_t phase;     /* 0 a set, 1 fmi2DoStep, 2 a get */
    int32_t index;     /* the set or get within the component */
    int32_t status;
} failure;

enum { PHASE_SET = 0, PHASE_STEP = 1, PHASE_GET = 2 };

static int set_inputs(const plan *p, const component *c, int32_t *which) {
    for (int32_t s = 0; s < c->n_sets; s++) {
        const transfer *x = &c->sets[s];
        int status;
        if (x->real) {
            double *buf = x->buf;
            for (int32_t j = 0; j < x->n; j++) buf[j] = p->R[x->src[j]];
            status = ((set_real_fn)x->fn)(c->component, x->vrs, (size_t)x->n, buf);
        } else {
            int *buf = x->buf;
            for (int32_t j = 0; j < x->n; j++) buf[j] = p->I[x->src[j]];
            status = ((set_int_fn)x->fn)(c->component, x->vrs, (size_t)x->n, buf);
        }
        if (status > 1) { *which = s; return status; }
    }
    return 0;
}

static int get_outputs(const component *c, int32_t *which) {
    for (int32_t g = 0; g < c->n_gets; g++) {
        const transfer *x = &c->gets[g];
        int status = x->real
            ? ((get_real_fn)x->fn)(c->component, x->vrs, (size_t)x->n, x->buf)
            : ((get_int_fn)x->fn)(c->component, x->vrs, (size_t)x->n, x->buf);
        if (status > 1) { *which = g; return status; }
    }
    return 0;
}

static int64_t fail(failure *f, int64_t done, int32_t comp, int32_t phase, int32_t index,
                    int status) {
    f->component = comp;
    f->phase = phase;
    f->index = index;
    f->status = status;
    return done;
}

/* Steps k0 .. k1-1; returns the number of steps completed (k1 - k0 unless one failed, then
   *f says where). */
int64_t phri_steploop_run(const plan *p, int64_t k0, int64_t k1, failure *f) {
    f->status = 0;
    for (int64_t k = k0; k < k1; k++) {
        const double t = p->t0 + (double)k * p->h;  /* drift-free: never a running sum */
        const double t1 = p->t0 + (double)(k + 1) * p->h;
        int status;
        int32_t which = 0;
        for (int32_t i = 0; i < p->n_components; i++) {
            const component *c = &p->components[i];
            if ((status = set_inputs(p, c, &which)) > 1)
                return fail(f, k - k0, i, PHASE_SET, which, status);
            if ((status = ((do_step_fn)c->do_step)(c->component, t, p->h, 1)) > 1)
                return fail(f, k - k0, i, PHASE_STEP, 0, status);
            if (!p->jacobi && (status = get_outputs(c, &which)) > 1)
                return fail(f, k - k0, i, PHASE_GET, which, status);
        }
        if (p->jacobi) {
            for (int32_t i = 0; i < p->n_components; i++)
                if ((status = get_outputs(&p->components[i], &which)) > 1)
                    return fail(f, k - k0, i, PHASE_GET, which, status);
        }
        double *row = p->data + (k + 1 - p->row0) * p->n_columns;
        row[0] = t1;
        for (int32_t j = 0; j < p->n_rec_real; j++) row[1 + j] = p->R[p->rec_real[j]];
        for (int32_t j = 0; j < p->n_rec_int; j++)
            row[1 + p->n_rec_real + j] = (double)p->I[p->rec_int[j]];
        if (p->rows) *p->rows = (double)(k + 2);
    }
    return k1 - k0;
}
