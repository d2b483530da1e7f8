/* The FMI 2.0 instance layer both native FMUs compile in (HapticControllerNative and
 * TableHumanPlantNative): the error model of the pythonfmu shell
 * (orchestrator/fmukit/shell.py) in C, and every FMI function that does not depend on
 * the model.
 *
 * A model's instance begins with an FiInstance (its first member, `fi`), and the model
 * defines FI_MODEL: its name in messages, identifier, GUID, state format and the hooks
 * below. This layer then implements every FMI 2.0 call both FMUs have: instantiation
 * and freeing, logging, the experiment, initialisation and reset, the lazy rebuild of the
 * core, the get and set functions (fmi2_values.c: value references, types, messages),
 * fmi2DoStep's checks and its outputs, the status inquiries, the unsupported calls and
 * the FMU state plumbing (fmi2_state.c); the model keeps what one variable's value is,
 * what one step does and the bytes of its state (and the plant its Model Exchange calls).
 *
 * The error model: a value the model refuses is logged at once with status fmi2Error and
 * kept as a pending error under a key (the variable's name); the set call returns fmi2OK;
 * initialisation returns fmi2Error and every step refuses while one is pending; setting
 * the key validly clears it. An internal failure (`broken`) refuses until reset.
 */
#ifndef PHRI_FMI2_INSTANCE_H
#define PHRI_FMI2_INSTANCE_H

#include <stddef.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "py_repr.h"

#define FI_MAX_ERRORS 64
#define FI_MSG 2048

#if defined(__MINGW32__) /* with __USE_MINGW_ANSI_STDIO, printf is the GNU one (%zu) */
#define FI_PRINTF_LIKE(f, a) __attribute__((format(gnu_printf, f, a)))
#elif defined(__GNUC__)
#define FI_PRINTF_LIKE(f, a) __attribute__((format(printf, f, a)))
#else
#define FI_PRINTF_LIKE(f, a)
#endif

typedef struct {
    char key[64];
    char *message;
} FiPendingError;

/* what every instance has; the first member of a model's instance */
typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    int model_exchange; /* instantiated as fmi2ModelExchange */
    double t0, time;
    int initialized, dirty; /* dirty: a parameter changed, the core is rebuilt lazily */
    int has_core;
    FiPendingError errors[FI_MAX_ERRORS]; /* in the order first set (a Python dict) */
    int n_errors;
    char *broken; /* an internal failure: refuse until reset */
} FiInstance;

/* a growing byte string (a serialised state); `failed` after an allocation failed */
typedef struct {
    unsigned char *data;
    size_t len, cap;
    int failed;
} FiWriter;

/* reading a serialised state; `failed` after a read past its end (which gives zeros) */
typedef struct {
    const unsigned char *p;
    size_t left;
    int failed;
} FiReader;

enum { FI_REAL, FI_INTEGER, FI_BOOLEAN, FI_STRING };

/* what a model tells the layer */
typedef struct {
    const char *who;              /* "controller", "plant": the messages' prefix */
    const char *model_identifier;
    const char *guid;
    size_t instance_size;         /* sizeof the model's instance (FiInstance first) */
    int model_exchange;           /* it may also be instantiated as fmi2ModelExchange */
    const char *core;             /* what it steps, for "no <core> (its parameters ...)" */
    double time_tol;              /* communication points: math.isclose tolerance */
    int n_outputs;
    const char *const *output_names;
    /* value references 0 .. n_vars - 1; kind B Boolean, I Integer, S String, else Real */
    unsigned n_vars;
    const char *(*var_name)(unsigned vr);
    char (*var_kind)(unsigned vr);
    const char *unknown_vr;       /* the reason for an unknown value reference (%u) */
    const char *no_core_to_save;  /* fmi2GetFMUstate's reason when the core was refused */
    const char *state_magic;      /* 8 characters, the first of a serialised state */
    size_t state_size;            /* the size of every serialised state, or 0: it varies */
    void (*start_values)(FiInstance *in);  /* the model's own start values */
    /* a new core for the parameters as set, at t0, in place of the old one (freed); 0, or
     * -1 with the reason in err (the old one stays) */
    int (*build_core)(FiInstance *in, char *err, size_t size);
    const double *(*core_outputs)(FiInstance *in); /* the core's outputs, n_outputs */
    double *(*outputs)(FiInstance *in);            /* the outputs as got */
    void (*free_model)(FiInstance *in);    /* free what the model allocated */
    /* variable k's value (k of the hook's type; a hook for a type the model has no
     * variable of may be NULL); observe, if given, runs before fmi2GetReal's values */
    void (*observe)(FiInstance *in);
    fmi2Real (*get_real)(FiInstance *in, int k);
    fmi2Integer (*get_integer)(FiInstance *in, int k);
    fmi2Boolean (*get_boolean)(FiInstance *in, int k);
    fmi2String (*get_string)(FiInstance *in, int k);
    /* set variable k (shown: the value as a message shows it); a refusal is pending */
    void (*set_real)(FiInstance *in, int k, fmi2Real v);
    void (*set_integer)(FiInstance *in, int k, fmi2Integer v, const char *shown);
    void (*set_boolean)(FiInstance *in, int k, fmi2Boolean v);
    void (*set_string)(FiInstance *in, int k, const char *v, const char *shown);
    /* fmi2DoStep after the layer's checks: advance the core from t over h; 0 (its outputs
     * are taken if all finite), -1 refused (the reason in buf; *status stays fmi2Discard
     * or is fmi2Error), -2 an internal failure (the model set it broken) */
    int (*step)(FiInstance *in, double t, double h, char *buf, size_t size,
                fmi2Status *status);
    /* the state after the magic; 0, or -1 (the writer failed) */
    int (*save)(FiInstance *in, FiWriter *w);
    /* read it back (size: the whole state's); 0, or -1 with err and the instance unchanged */
    int (*restore)(FiInstance *in, FiReader *r, size_t size, char *err, size_t err_size);
} FiModel;

extern const FiModel FI_MODEL; /* each FMU defines its own */

char *fi_copy_string(const char *s);
void fi_log(FiInstance *in, fmi2Status status, const char *format, ...) FI_PRINTF_LIKE(3, 4);
/* reject a value: log it now and refuse to step until `key` is set validly (a dict
 * entry: a new key goes last, an existing one keeps its place) */
void fi_pending_error(FiInstance *in, const char *key, const char *format, ...)
    FI_PRINTF_LIKE(3, 4);
void fi_clear_error(FiInstance *in, const char *key);
void fi_clear_errors(FiInstance *in);
/* an internal failure (logged): refuse until reset */
void fi_set_broken(FiInstance *in, const char *text);
/* the reason the instance refuses to advance, or NULL */
const char *fi_refusal(FiInstance *in, char *buf, size_t size);
/* math.isclose(a, b, rel_tol=tol, abs_tol=tol) */
int fi_is_close(double a, double b, double tol);
/* (re)build the core after a parameter change (lazily: at the next get, initialisation or
 * step); a refused value stays a pending error */
void fi_ensure_core(FiInstance *in);

/* -- values (fmi2_values.c: the FMI get and set functions) ------------------ */

/* a fixed parameter `name` changed after initialisation (given and kept as shown) */
void fi_fixed_after_init(FiInstance *in, const char *name, const char *given,
                         const char *kept);
/* set the input `name` (*slot) to v, or refuse a non-finite v (pending) */
void fi_set_input(FiInstance *in, const char *name, double *slot, double v);
/* a set of a variable that cannot be set (`what`: output, derivative) */
void fi_not_settable(FiInstance *in, const char *what, const char *name, double v);

/* -- serialised states ----------------------------------------------------- */

void fi_put(FiWriter *w, const void *p, size_t n);
void fi_put_u64(FiWriter *w, uint64_t v);
void fi_put_f64(FiWriter *w, double v);
void fi_get(FiReader *r, void *out, size_t n);
uint64_t fi_get_u64(FiReader *r);
double fi_get_f64(FiReader *r);

#endif
