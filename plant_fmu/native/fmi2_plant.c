/* TableHumanPlantNative.fmu: the FMI 2.0 layer around table_plant.c, life cycle, values
 * and co-simulation (Model Exchange: fmi2_plant_me.c; FMU states: fmi2_plant_state.c).
 *
 * It behaves like the pythonfmu TableHumanPlant.fmu (orchestrator/fmukit/shell.py),
 * so either can be swapped into a system without a master noticing:
 *
 * - the same variables, value references, units, start values and
 *   DefaultExperiment (modelDescription.xml is generated from the Python slave);
 * - parameters are fixed: set them before fmi2ExitInitializationMode; the plant
 *   is (re)built from them lazily, at the next get, initialisation or step;
 * - the same error model: a value the plant refuses (a parameter out of range, an
 *   unknown scenario, a NaN or infinite input, a fixed parameter changed after
 *   initialisation, a set of an output or of an unknown value reference) is
 *   logged at once with status fmi2Error naming the variable and value, is not
 *   applied, and the set call returns fmi2OK; fmi2EnterInitializationMode and
 *   fmi2ExitInitializationMode return fmi2Error while such a value is pending,
 *   and every fmi2DoStep returns fmi2Discard with the message until a valid value
 *   is set or the instance is reset. A step size that is not finite and > 0 is
 *   refused with fmi2Error. A step that would give a non-finite output is discarded and the
 *   outputs keep their last finite values (then only fmi2Reset or a good FMU
 *   state help);
 * - communication points must be contiguous (relative/absolute tolerance 1e-9);
 * - fmi2Reset goes back to the start values; FMU state get/set/serialise covers
 *   the whole plant (delay buffers, noise generator) and re-steps bit-identically.
 *   A corrupt or foreign serialised state is refused with fmi2Error.
 *
 * The error model, logging, the experiment, initialisation, reset and the FMU state
 * plumbing are the shared FMI layer's (orchestrator/fmukit/native_common/fmi2_instance.c);
 * this file maps the plant onto it: its variables and its co-simulation step.
 *
 * Differences: messages of status fmi2Error are logged whether or not logging
 * is on (pythonfmu forwards them only with loggingOn); the scenario parameter
 * takes shipped names and inline JSON waypoints, not TOML text or file paths.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_plant.h"

/* -- parameters -> plant (PlantParams.__post_init__ and load_scenario) ------ */

static int make_params(const double *reals, fmi2Integer seed, phri_plant_params *p, char *err,
                       size_t size)
{
    char r[40];
    for (int i = 0; i < PHRI_N_REAL; i++) {
        double v = reals[i];
        const char *name = PHRI_REAL_NAMES[i];
        if (!isfinite(v)) {
            snprintf(err, size, "plant parameter '%s' must be finite, got %s", name,
                     py_repr(v, r, sizeof r));
            return -1;
        }
        char rule = PHRI_REAL_RULES[i];
        if (rule == 'p' && v <= 0.0) {
            snprintf(err, size, "plant parameter '%s' must be > 0, got %s", name,
                     py_repr(v, r, sizeof r));
            return -1;
        }
        if ((rule == 'n' || rule == 'd') && v < 0.0) {
            snprintf(err, size, "plant parameter '%s' must be >= 0, got %s", name,
                     py_repr(v, r, sizeof r));
            return -1;
        }
        if (rule == 'd' && v > PHRI_MAX_DELAY) {
            char m[40];
            snprintf(err, size, "plant parameter '%s' must be at most %s s, got %s", name,
                     py_repr(PHRI_MAX_DELAY, m, sizeof m), py_repr(v, r, sizeof r));
            return -1;
        }
    }
    if (seed < 0) {
        snprintf(err, size, "plant parameter 'seed' must be an integer in [0, 2^31-1], got %d",
                 (int)seed);
        return -1;
    }
    p->M = reals[PHRI_P_M];
    p->Kp_h = reals[PHRI_P_Kp_h];
    p->Kd_h = reals[PHRI_P_Kd_h];
    p->F_h_max = reals[PHRI_P_F_h_max];
    p->human_delay = reals[PHRI_P_human_delay];
    p->act_delay = reals[PHRI_P_act_delay];
    p->act_tau = reals[PHRI_P_act_tau];
    p->v_noise = reals[PHRI_P_v_noise];
    p->F_noise = reals[PHRI_P_F_noise];
    p->seed = (uint64_t)seed;
    return 0;
}

int new_plant(const double *reals, fmi2Integer seed, const char *scenario, double t0,
              phri_plant *core, char *err, size_t size)
{
    phri_plant_params p;
    if (make_params(reals, seed, &p, err, size) != 0)
        return -1;
    phri_scenario s;
    err[0] = '\0';
    if (phri_scenario_load(scenario, &s, err, size) != 0)
        return -1;
    if (phri_plant_init(core, &p, &s) != 0) {
        phri_scenario_free(&s);
        snprintf(err, size, "out of memory");
        return -1;
    }
    phri_plant_reset(core, t0);
    return 0;
}

/* FiModel.build_core */
static int build_core(FiInstance *fi, char *err, size_t size)
{
    Instance *in = (Instance *)fi;
    phri_plant core;
    if (new_plant(in->reals, in->seed, in->scenario, fi->t0, &core, err, size) != 0)
        return -1;
    if (fi->has_core)
        phri_plant_free(&in->core);
    in->core = core;
    return 0;
}

static const double *core_outputs(FiInstance *fi) { return ((Instance *)fi)->core.out; }
static double *outputs(FiInstance *fi) { return ((Instance *)fi)->out; }

static void start_values(FiInstance *fi)
{
    Instance *in = (Instance *)fi;
    memcpy(in->reals, PHRI_REAL_DEFAULTS, sizeof in->reals);
    in->seed = PHRI_SEED_DEFAULT;
    free(in->scenario);
    in->scenario = fi_copy_string(PHRI_SCENARIO_DEFAULT);
    in->F_r = PHRI_F_R_START;
    in->Ts = PHRI_TS_DEFAULT;
    memset(in->out, 0, sizeof in->out);
}

static void free_model(FiInstance *fi)
{
    Instance *in = (Instance *)fi;
    if (fi->has_core)
        phri_plant_free(&in->core);
    free(in->scenario);
}

/* -- values ---------------------------------------------------------------------- */

/* as Model Exchange, the outputs at the current time and states */
static void observe(FiInstance *fi)
{
    Instance *in = (Instance *)fi;
    if (fi->model_exchange && fi->has_core) {
        phri_plant_observe(&in->core, fi->time);
        memcpy(in->out, in->core.out, sizeof in->out);
    }
}

static fmi2Real get_real(FiInstance *fi, int k)
{
    Instance *in = (Instance *)fi;
    double der[2] = {0.0, 0.0};
    switch (PHRI_VARS[k].kind) {
    case 'P': return in->reals[PHRI_VARS[k].index];
    case 'T': return in->Ts;
    case 'U': return in->F_r;
    case 'D':
        if (fi->has_core)
            phri_plant_derivatives(&in->core, &der[0], &der[1]);
        return der[PHRI_VARS[k].index];
    default: return in->out[PHRI_VARS[k].index];
    }
}

static fmi2Integer get_integer(FiInstance *fi, int k)
{
    (void)k; /* the seed */
    return ((const Instance *)fi)->seed;
}

static fmi2String get_string(FiInstance *fi, int k)
{
    (void)k; /* the scenario, valid until the next set or fmi2FreeInstance */
    return ((const Instance *)fi)->scenario;
}

/* a fixed Real parameter (now cur) set to v: refused after initialisation if it changes;
 * 1 if v may be taken */
static int may_set(Instance *in, const char *name, double v, double cur)
{
    char r[40], r2[40];
    if (in->fi.initialized && !(v == cur)) {
        fi_fixed_after_init(&in->fi, name, py_repr(v, r, sizeof r), py_repr(cur, r2, sizeof r2));
        return 0;
    }
    return 1;
}

static void set_real(FiInstance *fi, int k, fmi2Real v)
{
    Instance *in = (Instance *)fi;
    const char *name = PHRI_VARS[k].name;
    char r[40];
    switch (PHRI_VARS[k].kind) {
    case 'P': {
        double *cur = &in->reals[PHRI_VARS[k].index];
        if (!may_set(in, name, v, *cur))
            break;
        fi_clear_error(fi, name);
        if (!(v == *cur)) { /* always true for NaN: the plant then refuses it */
            *cur = v;
            fi->dirty = 1;
        }
        break;
    }
    case 'T':
        if (!may_set(in, name, v, in->Ts))
            break;
        if (!(isfinite(v) && v > 0.0)) {
            fi_pending_error(fi, name, "plant parameter '%s' must be finite and > 0, got %s",
                             name, py_repr(v, r, sizeof r));
            break;
        }
        fi_clear_error(fi, name);
        in->Ts = v;
        break;
    case 'U': fi_set_input(fi, name, &in->F_r, v); break;
    default:
        fi_not_settable(fi, PHRI_VARS[k].kind == 'D' ? "derivative" : "output", name, v);
    }
}

static void set_integer(FiInstance *fi, int k, fmi2Integer v, const char *shown)
{
    (void)k; /* the seed */
    Instance *in = (Instance *)fi;
    if (fi->initialized && v != in->seed) {
        char kept[24];
        snprintf(kept, sizeof kept, "%d", (int)in->seed);
        fi_fixed_after_init(fi, "seed", shown, kept);
        return;
    }
    fi_clear_error(fi, "seed");
    if (v != in->seed) {
        in->seed = v;
        fi->dirty = 1;
    }
}

static void set_string(FiInstance *fi, int k, const char *v, const char *shown)
{
    (void)k; /* the scenario */
    Instance *in = (Instance *)fi;
    if (fi->initialized && strcmp(v, in->scenario) != 0) {
        char kept[240];
        snprintf(kept, sizeof kept, "'%.200s'", in->scenario);
        fi_fixed_after_init(fi, "scenario", shown, kept);
        return;
    }
    fi_clear_error(fi, "scenario");
    if (strcmp(v, in->scenario) != 0) {
        char *copy = fi_copy_string(v);
        if (!copy) {
            fi_pending_error(fi, "scenario", "plant: out of memory setting the scenario");
            return;
        }
        free(in->scenario);
        in->scenario = copy;
        fi->dirty = 1;
    }
}

/* -- stepping ---------------------------------------------------------------------- */

/* FiModel.step: one step of the plant with F_r held */
static int step(FiInstance *fi, double t, double h, char *buf, size_t size,
                fmi2Status *status)
{
    (void)status;
    Instance *in = (Instance *)fi;
    if (phri_plant_step(&in->core, t, h, in->F_r) != 0) {
        snprintf(buf, size, "out of memory");
        return -1;
    }
    return 0;
}

/* -- the model, for the shared layer ------------------------------------------- */

static const char *var_name(unsigned vr) { return PHRI_VARS[vr].name; }
static char var_kind(unsigned vr) { return PHRI_VARS[vr].kind; }

const FiModel FI_MODEL = {
    .who = "plant",
    .model_identifier = PHRI_MODEL_IDENTIFIER,
    .guid = PHRI_GUID,
    .instance_size = sizeof(Instance),
    .model_exchange = 1,
    .core = "plant",
    .time_tol = PHRI_TIME_TOL,
    .n_outputs = PHRI_N_OUTPUTS,
    .output_names = PHRI_OUTPUT_NAMES,
    .n_vars = PHRI_N_VARS,
    .var_name = var_name,
    .var_kind = var_kind,
    .unknown_vr = "no variable has value reference %u",
    .no_core_to_save = "no plant to save (its parameters were refused)",
    .state_magic = "PHRIPLT2",
    .state_size = 0, /* the scenario and the delay buffers vary */
    .start_values = start_values,
    .build_core = build_core,
    .core_outputs = core_outputs,
    .outputs = outputs,
    .free_model = free_model,
    .observe = observe,
    .get_real = get_real,
    .get_integer = get_integer,
    .get_string = get_string, /* no Boolean variables */
    .set_real = set_real,
    .set_integer = set_integer,
    .set_string = set_string,
    .step = step,
    .save = plant_save,
    .restore = plant_restore,
};
