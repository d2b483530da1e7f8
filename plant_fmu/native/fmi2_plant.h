/* What the three files of the native plant's FMI layer share (not part of its API):
 * fmi2_plant.c (life cycle, values, co-simulation), fmi2_plant_me.c (Model Exchange),
 * fmi2_plant_state.c (FMU states). */
#ifndef PHRI_FMI2_PLANT_H
#define PHRI_FMI2_PLANT_H

#include "fmi2Functions.h"
#include "phri_plant_generated.h"
#include "table_plant.h"

#define MAX_ERRORS 64
#define MSG 2048

typedef struct {
    char key[64];
    char *message;
} PendingError;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    /* parameter values as set (maybe refused), inputs, outputs */
    double reals[PHRI_N_REAL];
    fmi2Integer seed;
    char *scenario;
    double F_r;
    double Ts; /* the sample period as Model Exchange (fmi2_plant_me.c) */
    double out[PHRI_N_OUTPUTS];
    double t0, time;
    int initialized, dirty;
    int has_core;
    int model_exchange; /* instantiated as fmi2ModelExchange */
    phri_plant core;
    PendingError errors[MAX_ERRORS];
    int n_errors;
    char *broken; /* an internal failure: refuse until reset */
} Instance;

char *copy_string(const char *s);
void log_message(Instance *in, fmi2Status status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
/* reject a value: log it now and refuse to step until `key` is set validly */
void pending_error(Instance *in, const char *key, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
void clear_error(Instance *in, const char *key);
void clear_errors(Instance *in);
void set_broken(Instance *in, const char *text);
/* the reason the plant refuses to advance, or NULL */
const char *refusal(Instance *in, char *buf, size_t size);
/* math.isclose(a, b, rel_tol=tol, abs_tol=tol) */
int is_close(double a, double b, double tol);
/* a new plant for `reals`, `seed`, `scenario`, reset at t0; 0, or -1 with err */
int build_core(Instance *in, const double *reals, fmi2Integer seed, const char *scenario,
               double t0, phri_plant *core, char *err, size_t size);
/* (re)build the plant after a parameter change; a refused value stays a pending error */
void ensure_core(Instance *in);

#endif
