/* The table carried by a virtual human: the C twin of plant_fmu/core (plant.py,
 * rng.py, scenario.py). Same equations, same operation order, same noise stream:
 * for identical inputs its outputs equal the Python plant's bit for bit on
 * IEEE-754 doubles (compile with -ffp-contract=off so no multiply-add is fused).
 * The FMI layer is fmi2_plant.c; constants and defaults come from the generated
 * header phri_plant_generated.h (orchestrator/fmukit/native_plant.py writes it from the
 * Python tables at build time).
 */
#ifndef PHRI_TABLE_PLANT_H
#define PHRI_TABLE_PLANT_H

#include <stddef.h>
#include <stdint.h>

#include "py_repr.h" /* Python's repr() of a float, for messages like the Python plant's */

/* -- rng.py: splitmix64 + Box-Muller (cosine branch) ---------------------- */

typedef struct {
    uint64_t state;
} phri_rng;

void phri_rng_seed(phri_rng *rng, uint64_t seed);
uint64_t phri_rng_next(phri_rng *rng);
double phri_rng_uniform(phri_rng *rng); /* in (0, 1] */
double phri_rng_normal(phri_rng *rng);

/* -- scenario.py: waypoints joined by minimum-jerk segments --------------- */

typedef struct {
    double *t; /* strictly increasing waypoint times (s) */
    double *x; /* waypoint positions (m) */
    size_t n;
} phri_scenario;

/* Resolve a shipped name, a scenario file's TOML text (the subset scenario files are
 * written in) or inline JSON waypoints "[[t, x], ...]" (after stripping surrounding
 * white space, as load_scenario does). Returns 0, or -1 with a message in err. */
int phri_scenario_load(const char *spec, phri_scenario *out, char *err, size_t err_size);
int phri_scenario_copy(const phri_scenario *from, phri_scenario *to);
void phri_scenario_free(phri_scenario *s);
void phri_scenario_reference(const phri_scenario *s, double t, double *x, double *v,
                             double *a);

/* -- a deque of fixed-width records (collections.deque of tuples) --------- */

typedef struct {
    double *data;
    size_t head, len, cap, width;
} phri_ring;

int phri_ring_init(phri_ring *r, size_t width);
void phri_ring_free(phri_ring *r);
void phri_ring_clear(phri_ring *r);
int phri_ring_push(phri_ring *r, const double *record);
void phri_ring_pop_front(phri_ring *r);
double *phri_ring_at(const phri_ring *r, size_t i); /* i from the front */

/* -- plant.py: TableHumanPlant -------------------------------------------- */

typedef struct {
    double M, Kp_h, Kd_h, F_h_max, human_delay, act_delay, act_tau, v_noise, F_noise;
    uint64_t seed;
} phri_plant_params;

enum { PHRI_OUT_X, PHRI_OUT_V, PHRI_OUT_V_MEAS, PHRI_OUT_F_H, PHRI_OUT_F_R_MEAS,
       PHRI_OUT_F_R_ACT, PHRI_OUT_X_DES, PHRI_OUT_V_DES, PHRI_N_OUTPUTS };

typedef struct {
    phri_plant_params p;
    phri_scenario scenario; /* owned */
    phri_rng rng;
    double t, x, v, F_act;
    phri_ring history;  /* (t, x, v) seen by the human */
    phri_ring commands; /* (t, F_r) for the actuator delay */
    double out[PHRI_N_OUTPUTS];
    double v_noise_term; /* v_noise times the last velocity noise draw: v_meas = v + it */
    /* the sampled-data form (phri_plant_sample) */
    double F_h;          /* the human force applied since the last sample */
    double F_act_before; /* F_act before the last sample, to take that sample again */
    double t_sample;     /* the time of the last sample */
    uint64_t n_samples;  /* samples taken since the reset */
} phri_plant;

/* takes ownership of *scenario; returns 0 or -1 (out of memory) */
int phri_plant_init(phri_plant *plant, const phri_plant_params *p, phri_scenario *scenario);
void phri_plant_free(phri_plant *plant);
void phri_plant_reset(phri_plant *plant, double t0);
/* advance from t to t + h with the force command F_r; returns 0 or -1 (out of memory) */
int phri_plant_step(phri_plant *plant, double t, double h, double F_r);

/* The same plant as a sampled-data system, for Model Exchange: phri_plant_step split
 * at its sample points. A sample at t does the discrete part of the step that ends at
 * t (the history entry, the outputs and their noise) and of the step from t (the
 * actuator's delay and lag over [t, t + Ts], the human force), in the same order and
 * with the same operations; between samples the host integrates the table (2.5),
 *     dx/dt = v,  dv/dt = (F_h + F_act) / M    (phri_plant_derivatives),
 * with both forces constant. `again`: take the last sample once more with a new F_r
 * (the input the host gives at that time), redoing only the actuator's part. So with
 * Ts = h, and an exact integrator, the outputs at the sample points are
 * phri_plant_step's. Returns 0 or -1 (out of memory). */
int phri_plant_sample(phri_plant *plant, double t, double Ts, double F_r, int again);
void phri_plant_derivatives(const phri_plant *plant, double *dx, double *dv);
/* the outputs at time t between samples: the states, the measured velocity, the
 * reference; the forces are those of the last sample */
void phri_plant_observe(phri_plant *plant, double t);

#endif
