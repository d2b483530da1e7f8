/* What the three files of the native plant's FMI layer share (not part of its API):
 * fmi2_plant.c (the plant's variables and co-simulation step, the model for the shared
 * layer orchestrator/fmukit/native_common/fmi2_instance.c), fmi2_plant_me.c (Model
 * Exchange), fmi2_plant_state.c (the bytes of its FMU states). */
#ifndef PHRI_FMI2_PLANT_H
#define PHRI_FMI2_PLANT_H

#include "fmi2_instance.h"
#include "phri_plant_generated.h"
#include "table_plant.h"

typedef struct {
    FiInstance fi; /* first: the shared layer's part */
    /* parameter values as set (maybe refused), inputs, outputs */
    double reals[PHRI_N_REAL];
    fmi2Integer seed;
    char *scenario;
    double F_r;
    double Ts; /* the sample period as Model Exchange (fmi2_plant_me.c) */
    double out[PHRI_N_OUTPUTS];
    phri_plant core;
} Instance;

/* a new plant for `reals`, `seed`, `scenario`, reset at t0; 0, or -1 with err */
int new_plant(const double *reals, fmi2Integer seed, const char *scenario, double t0,
              phri_plant *core, char *err, size_t size);
/* the FMU state after its magic (fmi2_plant_state.c): FiModel's save and restore */
int plant_save(FiInstance *fi, FiWriter *w);
int plant_restore(FiInstance *fi, FiReader *r, size_t size, char *err, size_t err_size);

#endif
