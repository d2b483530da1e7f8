/* TableHumanPlantNative.fmu: the bytes of its FMU states, which cover the whole plant
 * (delay buffers, noise generator, the sampled-data fields) so that it re-steps
 * bit-identically. The shared layer (fmi2_instance.c) writes the magic first and does
 * the FMI calls (fmi2GetFMUstate ... fmi2DeSerializeFMUstate).
 *
 * Layout (little-endian doubles and uint64 as in memory): magic, N reals, the reals,
 * seed, the scenario's length and bytes, t0, time, F_r, Ts, initialized, outputs, then
 * the plant: t, x, v, F_act, the noise state, the history and commands rings (length,
 * records), its outputs, v_noise_term, F_h, F_act_before, t_sample, n_samples. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_plant.h"

static void put_ring(FiWriter *w, const phri_ring *r)
{
    fi_put_u64(w, r->len);
    for (size_t i = 0; i < r->len; i++)
        fi_put(w, phri_ring_at(r, i), r->width * sizeof(double));
}

int plant_save(FiInstance *fi, FiWriter *w)
{
    Instance *in = (Instance *)fi;
    fi_put_u64(w, PHRI_N_REAL);
    for (int i = 0; i < PHRI_N_REAL; i++)
        fi_put_f64(w, in->reals[i]);
    fi_put_u64(w, (uint64_t)(int64_t)in->seed);
    size_t n = strlen(in->scenario);
    fi_put_u64(w, n);
    fi_put(w, in->scenario, n);
    fi_put_f64(w, in->fi.t0);
    fi_put_f64(w, in->fi.time);
    fi_put_f64(w, in->F_r);
    fi_put_f64(w, in->Ts);
    fi_put_u64(w, (uint64_t)in->fi.initialized);
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        fi_put_f64(w, in->out[i]);
    const phri_plant *p = &in->core;
    fi_put_f64(w, p->t);
    fi_put_f64(w, p->x);
    fi_put_f64(w, p->v);
    fi_put_f64(w, p->F_act);
    fi_put_u64(w, p->rng.state);
    put_ring(w, &p->history);
    put_ring(w, &p->commands);
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        fi_put_f64(w, p->out[i]);
    fi_put_f64(w, p->v_noise_term);
    fi_put_f64(w, p->F_h);
    fi_put_f64(w, p->F_act_before);
    fi_put_f64(w, p->t_sample);
    fi_put_u64(w, p->n_samples);
    return w->failed ? -1 : 0;
}

/* the shared layer checked the magic */
int plant_restore(FiInstance *fi, FiReader *r, size_t size, char *err, size_t err_size)
{
    Instance *in = (Instance *)fi;
    if (fi_get_u64(r) != PHRI_N_REAL) {
        snprintf(err, err_size, "state of a plant with another parameter set");
        return -1;
    }
    double reals[PHRI_N_REAL];
    for (int i = 0; i < PHRI_N_REAL; i++)
        reals[i] = fi_get_f64(r);
    fmi2Integer seed = (fmi2Integer)(int64_t)fi_get_u64(r);
    uint64_t n = fi_get_u64(r);
    if (r->failed || n > r->left) {
        snprintf(err, err_size, "truncated FMU state");
        return -1;
    }
    char *scenario = malloc(n + 1);
    if (!scenario) {
        snprintf(err, err_size, "out of memory");
        return -1;
    }
    fi_get(r, scenario, n);
    scenario[n] = '\0';
    double t0 = fi_get_f64(r), time = fi_get_f64(r), F_r = fi_get_f64(r), Ts = fi_get_f64(r);
    int initialized = (int)fi_get_u64(r);
    double out[PHRI_N_OUTPUTS], core_out[PHRI_N_OUTPUTS];
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        out[i] = fi_get_f64(r);
    double ct = fi_get_f64(r), cx = fi_get_f64(r), cv = fi_get_f64(r), cF = fi_get_f64(r);
    uint64_t rng = fi_get_u64(r);
    phri_ring rings[2];
    int ok = phri_ring_init(&rings[0], 3) == 0;
    ok = (phri_ring_init(&rings[1], 2) == 0) && ok;
    for (int k = 0; k < 2 && ok && !r->failed; k++) {
        uint64_t len = fi_get_u64(r);
        /* the history is never empty; the commands may be */
        if ((k == 0 && len == 0) || len > r->left / (rings[k].width * sizeof(double))) {
            r->failed = 1;
            break;
        }
        for (uint64_t i = 0; i < len && ok && !r->failed; i++) {
            double rec[3];
            fi_get(r, rec, rings[k].width * sizeof(double));
            ok = phri_ring_push(&rings[k], rec) == 0;
        }
    }
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        core_out[i] = fi_get_f64(r);
    double noise = fi_get_f64(r), F_h = fi_get_f64(r), F_before = fi_get_f64(r);
    double t_sample = fi_get_f64(r);
    uint64_t n_samples = fi_get_u64(r);
    int rc = -1;
    if (!ok) {
        snprintf(err, err_size, "out of memory");
    } else if (r->failed || r->left != 0) {
        snprintf(err, err_size, "truncated or corrupt FMU state (%zu bytes)", size);
    } else {
        /* a plant for the state's parameters: reuse ours when they are the same */
        int same = in->fi.has_core && seed == in->seed && t0 == in->fi.t0 &&
                   strcmp(scenario, in->scenario) == 0 &&
                   memcmp(reals, in->reals, sizeof reals) == 0;
        phri_plant core;
        if (same || new_plant(reals, seed, scenario, t0, &core, err, err_size) == 0) {
            if (!same) {
                if (in->fi.has_core)
                    phri_plant_free(&in->core);
                in->core = core;
                in->fi.has_core = 1;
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
            in->fi.t0 = t0;
            in->fi.time = time;
            in->F_r = F_r;
            in->Ts = Ts;
            in->fi.initialized = initialized;
            memcpy(in->out, out, sizeof out);
            rc = 0;
        }
    }
    free(rings[0].data);
    free(rings[1].data);
    free(scenario);
    return rc;
}

