/* TableHumanPlantNative.fmu: FMU states (fmi2GetFMUstate ... fmi2DeSerializeFMUstate):
 * one serialised byte string, also in memory, covering the whole plant (delay buffers,
 * noise generator, the sampled-data fields) so that it re-steps bit-identically. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_plant.h"

#define STATE_MAGIC "PHRIPLT2"

typedef struct {
    size_t size;
    unsigned char *bytes;
} Snapshot;

typedef struct {
    unsigned char *data;
    size_t len, cap;
    int failed;
} Writer;

static void put(Writer *w, const void *p, size_t n)
{
    if (w->failed)
        return;
    if (w->len + n > w->cap) {
        size_t cap = w->cap ? w->cap : 1024;
        while (cap < w->len + n)
            cap *= 2;
        unsigned char *d = realloc(w->data, cap);
        if (!d) {
            w->failed = 1;
            return;
        }
        w->data = d;
        w->cap = cap;
    }
    memcpy(w->data + w->len, p, n);
    w->len += n;
}

static void put_u64(Writer *w, uint64_t v) { put(w, &v, sizeof v); }
static void put_f64(Writer *w, double v) { put(w, &v, sizeof v); }

static void put_ring(Writer *w, const phri_ring *r)
{
    put_u64(w, r->len);
    for (size_t i = 0; i < r->len; i++)
        put(w, phri_ring_at(r, i), r->width * sizeof(double));
}

typedef struct {
    const unsigned char *p;
    size_t left;
    int failed;
} Reader;

static void get(Reader *r, void *out, size_t n)
{
    if (r->failed || r->left < n) {
        r->failed = 1;
        memset(out, 0, n);
        return;
    }
    memcpy(out, r->p, n);
    r->p += n;
    r->left -= n;
}

static uint64_t get_u64(Reader *r)
{
    uint64_t v;
    get(r, &v, sizeof v);
    return v;
}

static double get_f64(Reader *r)
{
    double v;
    get(r, &v, sizeof v);
    return v;
}

static int serialize(Instance *in, Snapshot *s)
{
    Writer w = {0};
    put(&w, STATE_MAGIC, 8);
    put_u64(&w, PHRI_N_REAL);
    for (int i = 0; i < PHRI_N_REAL; i++)
        put_f64(&w, in->reals[i]);
    put_u64(&w, (uint64_t)(int64_t)in->seed);
    size_t n = strlen(in->scenario);
    put_u64(&w, n);
    put(&w, in->scenario, n);
    put_f64(&w, in->t0);
    put_f64(&w, in->time);
    put_f64(&w, in->F_r);
    put_f64(&w, in->Ts);
    put_u64(&w, (uint64_t)in->initialized);
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        put_f64(&w, in->out[i]);
    const phri_plant *p = &in->core;
    put_f64(&w, p->t);
    put_f64(&w, p->x);
    put_f64(&w, p->v);
    put_f64(&w, p->F_act);
    put_u64(&w, p->rng.state);
    put_ring(&w, &p->history);
    put_ring(&w, &p->commands);
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        put_f64(&w, p->out[i]);
    put_f64(&w, p->v_noise_term);
    put_f64(&w, p->F_h);
    put_f64(&w, p->F_act_before);
    put_f64(&w, p->t_sample);
    put_u64(&w, p->n_samples);
    if (w.failed) {
        free(w.data);
        return -1;
    }
    free(s->bytes);
    s->bytes = w.data;
    s->size = w.len;
    return 0;
}

/* restore `bytes` into the instance; returns 0, or -1 with err (instance unchanged) */
static int deserialize(Instance *in, const unsigned char *bytes, size_t size, char *err,
                       size_t err_size)
{
    Reader r = {bytes, size, 0};
    char magic[8];
    get(&r, magic, 8);
    if (r.failed || memcmp(magic, STATE_MAGIC, 8) != 0) {
        snprintf(err, err_size, "not an FMU state of %s (format %s)", PHRI_MODEL_IDENTIFIER,
                 STATE_MAGIC);
        return -1;
    }
    if (get_u64(&r) != PHRI_N_REAL) {
        snprintf(err, err_size, "state of a plant with another parameter set");
        return -1;
    }
    double reals[PHRI_N_REAL];
    for (int i = 0; i < PHRI_N_REAL; i++)
        reals[i] = get_f64(&r);
    fmi2Integer seed = (fmi2Integer)(int64_t)get_u64(&r);
    uint64_t n = get_u64(&r);
    if (r.failed || n > r.left) {
        snprintf(err, err_size, "truncated FMU state");
        return -1;
    }
    char *scenario = malloc(n + 1);
    if (!scenario) {
        snprintf(err, err_size, "out of memory");
        return -1;
    }
    get(&r, scenario, n);
    scenario[n] = '\0';
    double t0 = get_f64(&r), time = get_f64(&r), F_r = get_f64(&r), Ts = get_f64(&r);
    int initialized = (int)get_u64(&r);
    double out[PHRI_N_OUTPUTS], core_out[PHRI_N_OUTPUTS];
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        out[i] = get_f64(&r);
    double ct = get_f64(&r), cx = get_f64(&r), cv = get_f64(&r), cF = get_f64(&r);
    uint64_t rng = get_u64(&r);
    phri_ring rings[2];
    int ok = phri_ring_init(&rings[0], 3) == 0;
    ok = (phri_ring_init(&rings[1], 2) == 0) && ok;
    for (int k = 0; k < 2 && ok && !r.failed; k++) {
        uint64_t len = get_u64(&r);
        /* the history is never empty; the commands may be */
        if ((k == 0 && len == 0) || len > r.left / (rings[k].width * sizeof(double))) {
            r.failed = 1;
            break;
        }
        for (uint64_t i = 0; i < len && ok && !r.failed; i++) {
            double rec[3];
            get(&r, rec, rings[k].width * sizeof(double));
            ok = phri_ring_push(&rings[k], rec) == 0;
        }
    }
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        core_out[i] = get_f64(&r);
    double noise = get_f64(&r), F_h = get_f64(&r), F_before = get_f64(&r);
    double t_sample = get_f64(&r);
    uint64_t n_samples = get_u64(&r);
    int rc = -1;
    if (!ok) {
        snprintf(err, err_size, "out of memory");
    } else if (r.failed || r.left != 0) {
        snprintf(err, err_size, "truncated or corrupt FMU state (%zu bytes)", size);
    } else {
        /* a plant for the state's parameters: reuse ours when they are the same */
        int same = in->has_core && seed == in->seed && t0 == in->t0 &&
                   strcmp(scenario, in->scenario) == 0 &&
                   memcmp(reals, in->reals, sizeof reals) == 0;
        phri_plant core;
        if (same || build_core(in, reals, seed, scenario, t0, &core, err, err_size) == 0) {
            if (!same) {
                if (in->has_core)
                    phri_plant_free(&in->core);
                in->core = core;
                in->has_core = 1;
            }
            phri_plant *p = &in->core;
            p->t = ct;
            p->x = cx;
            p->v = cv;
            p->F_act = cF;
            p->rng.state = rng;
            phri_ring_free(&p->history);
            phri_ring_free(&p->commands);
            p->history = rings[0];
            p->commands = rings[1];
            rings[0].data = rings[1].data = NULL;
            memcpy(p->out, core_out, sizeof core_out);
            p->v_noise_term = noise;
            p->F_h = F_h;
            p->F_act_before = F_before;
            p->t_sample = t_sample;
            p->n_samples = n_samples;
            memcpy(in->reals, reals, sizeof reals);
            in->seed = seed;
            free(in->scenario);
            in->scenario = scenario;
            scenario = NULL;
            in->t0 = t0;
            in->time = time;
            in->F_r = F_r;
            in->Ts = Ts;
            in->initialized = initialized;
            memcpy(in->out, out, sizeof out);
            in->dirty = 0;
            clear_errors(in);
            free(in->broken);
            in->broken = NULL;
            rc = 0;
        }
    }
    free(rings[0].data);
    free(rings[1].data);
    free(scenario);
    return rc;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *in = c;
    ensure_core(in);
    if (!in->has_core) {
        log_message(in, fmi2Error, "plant: fmi2GetFMUstate failed: no plant to save (its "
                    "parameters were refused)");
        return fmi2Error;
    }
    Snapshot *s = *state;
    int fresh = s == NULL;
    if (fresh && !(s = calloc(1, sizeof *s)))
        return fmi2Error;
    if (serialize(in, s) != 0) {
        if (fresh)
            free(s);
        log_message(in, fmi2Error, "plant: fmi2GetFMUstate failed: out of memory");
        return fmi2Error;
    }
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *in = c;
    Snapshot *s = state;
    char err[MSG];
    if (!s || deserialize(in, s->bytes, s->size, err, sizeof err) != 0) {
        char text[MSG + 64];
        snprintf(text, sizeof text, "fmi2SetFMUstate failed: %s", s ? err : "NULL state");
        set_broken(in, text);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        Snapshot *s = *state;
        free(s->bytes);
        free(s);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c;
    *size = ((Snapshot *)state)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    Snapshot *s = state;
    if (size < s->size) {
        log_message(c, fmi2Error, "plant: fmi2SerializeFMUstate: buffer of %zu bytes, the state "
                    "needs %zu", size, s->size);
        return fmi2Error;
    }
    memcpy(bytes, s->bytes, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    Instance *in = c;
    if (size < 8 || memcmp(bytes, STATE_MAGIC, 8) != 0) {
        log_message(in, fmi2Error, "plant: fmi2DeSerializeFMUstate: not a serialised state "
                    "of %s (format %s)", PHRI_MODEL_IDENTIFIER, STATE_MAGIC);
        return fmi2Error;
    }
    Snapshot *s = calloc(1, sizeof *s);
    unsigned char *copy = malloc(size);
    if (!s || !copy) {
        free(s);
        free(copy);
        return fmi2Error;
    }
    memcpy(copy, bytes, size);
    s->bytes = copy;
    s->size = size;
    if (state && *state)
        fmi2FreeFMUstate(c, state);
    *state = s;
    return fmi2OK;
}
