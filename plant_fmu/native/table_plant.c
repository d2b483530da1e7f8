/* The table carried by a virtual human: see table_plant.h; its scenario is in
 * plant_scenario.c. Every expression below is written in the operation order of its
 * Python original (cited), because the two implementations must agree to the last bit. */
#include "table_plant.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "phri_plant_generated.h"

/* -- rng.py ---------------------------------------------------------------- */

void phri_rng_seed(phri_rng *rng, uint64_t seed) { rng->state = seed; }

uint64_t phri_rng_next(phri_rng *rng)
{
    rng->state += 0x9E3779B97F4A7C15ULL; /* mod 2^64 */
    uint64_t z = rng->state;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

double phri_rng_uniform(phri_rng *rng)
{
    /* ((next_u64() >> 11) + 1) * 2^-53: exact in doubles */
    return (double)((phri_rng_next(rng) >> 11) + 1) * (1.0 / 9007199254740992.0);
}

double phri_rng_normal(phri_rng *rng)
{
    double u1 = phri_rng_uniform(rng);
    double u2 = phri_rng_uniform(rng);
    /* math.sqrt(-2.0 * math.log(u1)) * math.cos(_TWO_PI * u2), _TWO_PI = 2.0 * math.pi */
    return sqrt(-2.0 * log(u1)) * cos((2.0 * 3.141592653589793) * u2);
}

/* -- deque ------------------------------------------------------------------ */

int phri_ring_init(phri_ring *r, size_t width)
{
    r->width = width;
    r->cap = 64;
    r->head = r->len = 0;
    r->data = malloc(r->cap * width * sizeof(double));
    return r->data ? 0 : -1;
}

void phri_ring_free(phri_ring *r)
{
    free(r->data);
    r->data = NULL;
    r->cap = r->len = r->head = 0;
}

void phri_ring_clear(phri_ring *r) { r->head = r->len = 0; }

double *phri_ring_at(const phri_ring *r, size_t i)
{
    return r->data + ((r->head + i) % r->cap) * r->width;
}

int phri_ring_push(phri_ring *r, const double *record)
{
    if (r->len == r->cap) {
        size_t cap = 2 * r->cap;
        double *data = malloc(cap * r->width * sizeof(double));
        if (!data)
            return -1;
        for (size_t i = 0; i < r->len; i++)
            memcpy(data + i * r->width, phri_ring_at(r, i), r->width * sizeof(double));
        free(r->data);
        r->data = data;
        r->cap = cap;
        r->head = 0;
    }
    memcpy(r->data + ((r->head + r->len) % r->cap) * r->width, record,
           r->width * sizeof(double));
    r->len++;
    return 0;
}

void phri_ring_pop_front(phri_ring *r)
{
    if (r->len) {
        r->head = (r->head + 1) % r->cap;
        r->len--;
    }
}

/* -- plant.py ------------------------------------------------------------------ */

/* _delayed(history, t, default): the latest record with time <= t, else NULL */
static const double *delayed(const phri_ring *r, double t)
{
    for (size_t i = r->len; i-- > 0;) {
        const double *e = phri_ring_at(r, i);
        if (e[0] <= t)
            return e;
    }
    return NULL;
}

/* _held_mean(commands, a, b, default): the mean over [a, b] of the held signal */
static double held_mean(const phri_ring *r, double a, double b, double fallback)
{
    size_t n = r->len; /* n = i + 1, i the latest record with time <= a + EPS */
    while (n > 0 && phri_ring_at(r, n - 1)[0] > a + PHRI_EPS)
        n--;
    double value = n > 0 ? phri_ring_at(r, n - 1)[1] : fallback;
    if (n == r->len || phri_ring_at(r, n)[0] >= b - PHRI_EPS)
        return value;
    double total = 0.0;
    double start = a;
    while (n < r->len && phri_ring_at(r, n)[0] < b - PHRI_EPS) {
        double end = phri_ring_at(r, n)[0];
        total += value * (end - start);
        start = end;
        value = phri_ring_at(r, n)[1];
        n++;
    }
    total += value * (b - start);
    return total / (b - a);
}

int phri_plant_init(phri_plant *plant, const phri_plant_params *p, phri_scenario *scenario)
{
    memset(plant, 0, sizeof *plant);
    plant->p = *p;
    plant->scenario = *scenario;
    scenario->t = scenario->x = NULL;
    scenario->n = 0;
    if (phri_ring_init(&plant->history, 3) != 0 || phri_ring_init(&plant->commands, 2) != 0) {
        phri_plant_free(plant);
        return -1;
    }
    phri_plant_reset(plant, 0.0);
    return 0;
}

void phri_plant_free(phri_plant *plant)
{
    phri_scenario_free(&plant->scenario);
    phri_ring_free(&plant->history);
    phri_ring_free(&plant->commands);
}

/* _outputs(F_h, F_r) */
static void outputs(phri_plant *plant, double F_h, double F_r)
{
    const phri_plant_params *p = &plant->p;
    double x_des, v_des, a_des;
    phri_scenario_reference(&plant->scenario, plant->t, &x_des, &v_des, &a_des);
    plant->v_noise_term = p->v_noise * phri_rng_normal(&plant->rng);
    double v_meas = plant->v + plant->v_noise_term;
    double F_r_meas = F_r + p->F_noise * phri_rng_normal(&plant->rng);
    double *o = plant->out;
    o[PHRI_OUT_X] = plant->x;
    o[PHRI_OUT_V] = plant->v;
    o[PHRI_OUT_V_MEAS] = v_meas;
    o[PHRI_OUT_F_H] = F_h;
    o[PHRI_OUT_F_R_MEAS] = F_r_meas;
    o[PHRI_OUT_F_R_ACT] = F_r;
    o[PHRI_OUT_X_DES] = x_des;
    o[PHRI_OUT_V_DES] = v_des;
}

void phri_plant_reset(phri_plant *plant, double t0)
{
    double v, a;
    phri_rng_seed(&plant->rng, plant->p.seed);
    plant->t = t0;
    phri_scenario_reference(&plant->scenario, plant->t, &plant->x, &v, &a);
    plant->v = 0.0;
    plant->F_act = 0.0;
    plant->F_h = plant->F_act_before = 0.0;
    plant->t_sample = t0;
    plant->n_samples = 0;
    phri_ring_clear(&plant->history);
    phri_ring_clear(&plant->commands);
    const double first[3] = {plant->t, plant->x, plant->v};
    phri_ring_push(&plant->history, first); /* capacity >= 1 after init: cannot fail */
    outputs(plant, 0.0, 0.0);
}

/* human_force(): the virtual human's PD on its delayed view, saturated */
static double human_force(const phri_plant *plant)
{
    const phri_plant_params *p = &plant->p;
    double x_des, v_des, a_des;
    phri_scenario_reference(&plant->scenario, plant->t, &x_des, &v_des, &a_des);
    const double *seen = delayed(&plant->history, plant->t - p->human_delay + PHRI_EPS);
    if (seen == NULL)
        seen = phri_ring_at(&plant->history, 0);
    double F = p->Kp_h * (x_des - seen[1]) + p->Kd_h * (v_des - seen[2]);
    /* min(max(F, -F_h_max), F_h_max) with Python's max/min choice on ties */
    double lo = -p->F_h_max;
    if (lo > F)
        F = lo;
    if (p->F_h_max < F)
        F = p->F_h_max;
    return F;
}

/* the actuator over [plant->t, plant->t + h]: delay, then first-order lag */
static void actuate(phri_plant *plant, double h)
{
    const phri_plant_params *p = &plant->p;
    double F_delayed = held_mean(&plant->commands, plant->t - p->act_delay,
                                 plant->t + h - p->act_delay, 0.0);
    double alpha = p->act_tau > 0.0 ? 1.0 - exp(-h / p->act_tau) : 1.0;
    plant->F_act += alpha * (F_delayed - plant->F_act);
}

/* drop what no delay can reach any more */
static void forget(phri_plant *plant)
{
    double horizon = plant->t - PHRI_MAX_HISTORY;
    while (plant->history.len > 1 && phri_ring_at(&plant->history, 1)[0] <= horizon)
        phri_ring_pop_front(&plant->history);
    while (plant->commands.len > 1 && phri_ring_at(&plant->commands, 1)[0] <= horizon)
        phri_ring_pop_front(&plant->commands);
}

int phri_plant_step(phri_plant *plant, double t, double h, double F_r)
{
    const phri_plant_params *p = &plant->p;
    plant->t = t;
    const double command[2] = {plant->t, F_r};
    if (phri_ring_push(&plant->commands, command) != 0)
        return -1;
    actuate(plant, h);
    double F_h = human_force(plant);
    /* table (2.5): exact zero-order-hold integration */
    double F = F_h + plant->F_act;
    plant->x += plant->v * h + F * h * h / (2.0 * p->M);
    plant->v += F * h / p->M;
    plant->t = t + h;
    const double seen[3] = {plant->t, plant->x, plant->v};
    if (phri_ring_push(&plant->history, seen) != 0)
        return -1;
    forget(plant);
    outputs(plant, F_h, plant->F_act);
    return 0;
}

int phri_plant_sample(phri_plant *plant, double t, double Ts, double F_r, int again)
{
    if (again) {
        plant->F_act = plant->F_act_before;
        phri_ring_at(&plant->commands, plant->commands.len - 1)[1] = F_r;
    } else {
        plant->t = t;
        if (plant->n_samples > 0) { /* the end of the step that ends at t (the reset did t0's) */
            const double seen[3] = {plant->t, plant->x, plant->v};
            if (phri_ring_push(&plant->history, seen) != 0)
                return -1;
            forget(plant);
            outputs(plant, plant->F_h, plant->F_act);
        }
        const double command[2] = {plant->t, F_r};
        if (phri_ring_push(&plant->commands, command) != 0)
            return -1;
        plant->F_act_before = plant->F_act;
        plant->t_sample = t;
        plant->n_samples++;
    }
    actuate(plant, Ts);
    plant->F_h = human_force(plant);
    return 0;
}

void phri_plant_derivatives(const phri_plant *plant, double *dx, double *dv)
{
    *dx = plant->v;
    *dv = (plant->F_h + plant->F_act) / plant->p.M;
}

void phri_plant_observe(phri_plant *plant, double t)
{
    double x_des, v_des, a_des;
    phri_scenario_reference(&plant->scenario, t, &x_des, &v_des, &a_des);
    double *o = plant->out;
    o[PHRI_OUT_X] = plant->x;
    o[PHRI_OUT_V] = plant->v;
    o[PHRI_OUT_V_MEAS] = plant->v + plant->v_noise_term;
    o[PHRI_OUT_X_DES] = x_des;
    o[PHRI_OUT_V_DES] = v_des;
}
