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

int build_core(const double *reals, fmi2Integer seed, const char *scenario, double t0,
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

void ensure_core(FiInstance *fi)
{
    Instance *in = (Instance *)fi;
    if (!fi->dirty)
        return;
    fi->dirty = 0;
    char err[FI_MSG];
    phri_plant core;
    if (build_core(in->reals, in->seed, in->scenario, fi->t0, &core, err, sizeof err) != 0) {
        fi_pending_error(fi, "parameters", "plant parameters refused: %s", err);
        return;
    }
    fi_clear_error(fi, "parameters");
    if (fi->has_core)
        phri_plant_free(&in->core);
    in->core = core;
    fi->has_core = 1;
    memcpy(in->out, in->core.out, sizeof in->out);
    fi->time = fi->t0;
}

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

/* -- FMI: getting and setting values --------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Instance *in = c;
    ensure_core(&in->fi);
    if (in->fi.model_exchange && in->fi.has_core) { /* the outputs at the current time and
                                                      * states */
        phri_plant_observe(&in->core, in->fi.time);
        memcpy(in->out, in->core.out, sizeof in->out);
    }
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = fi_lookup(vr[i], FI_REAL, why, sizeof why);
        if (k < 0) {
            fi_get_failed(&in->fi, "fmi2GetReal", vr[i], why, "0.0");
            value[i] = 0.0;
            continue;
        }
        double der[2] = {0.0, 0.0};
        switch (PHRI_VARS[k].kind) {
        case 'P': value[i] = in->reals[PHRI_VARS[k].index]; break;
        case 'T': value[i] = in->Ts; break;
        case 'U': value[i] = in->F_r; break;
        case 'D':
            if (in->fi.has_core)
                phri_plant_derivatives(&in->core, &der[0], &der[1]);
            value[i] = der[PHRI_VARS[k].index];
            break;
        default: value[i] = in->out[PHRI_VARS[k].index]; break;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    Instance *in = c;
    ensure_core(&in->fi);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        if (fi_lookup(vr[i], FI_INTEGER, why, sizeof why) < 0) {
            fi_get_failed(&in->fi, "fmi2GetInteger", vr[i], why, "0");
            value[i] = 0;
        } else {
            value[i] = in->seed;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    Instance *in = c;
    ensure_core(&in->fi);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        fi_lookup(vr[i], FI_BOOLEAN, why, sizeof why); /* there is no Boolean variable */
        fi_get_failed(&in->fi, "fmi2GetBoolean", vr[i], why, "False");
        value[i] = fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    Instance *in = c;
    ensure_core(&in->fi);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        if (fi_lookup(vr[i], FI_STRING, why, sizeof why) < 0) {
            fi_get_failed(&in->fi, "fmi2GetString", vr[i], why, "''");
            value[i] = "";
        } else {
            value[i] = in->scenario; /* valid until the next set or fmi2FreeInstance */
        }
    }
    return fmi2OK;
}

/* a fixed Real parameter (*cur, or the sample period) set to v: refused after
 * initialisation if it changes; 1 if v may be taken */
static int may_set(Instance *in, const char *name, double v, double cur)
{
    char r[40], r2[40];
    if (in->fi.initialized && !(v == cur)) {
        fi_fixed_after_init(&in->fi, name, py_repr(v, r, sizeof r), py_repr(cur, r2, sizeof r2));
        return 0;
    }
    return 1;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Instance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], r[40];
        double v = value[i];
        int k = fi_lookup(vr[i], FI_REAL, why, sizeof why);
        if (k < 0) {
            fi_set_bad_vr(&in->fi, "fmi2SetReal", vr[i], py_repr(v, r, sizeof r), why);
            continue;
        }
        const char *name = PHRI_VARS[k].name;
        switch (PHRI_VARS[k].kind) {
        case 'P': {
            double *cur = &in->reals[PHRI_VARS[k].index];
            if (!may_set(in, name, v, *cur))
                break;
            fi_clear_error(&in->fi, name);
            if (!(v == *cur)) { /* always true for NaN: the plant then refuses it */
                *cur = v;
                in->fi.dirty = 1;
            }
            break;
        }
        case 'T':
            if (!may_set(in, name, v, in->Ts))
                break;
            if (!(isfinite(v) && v > 0.0)) {
                fi_pending_error(&in->fi, name, "plant parameter '%s' must be finite and > 0, "
                                 "got %s", name, py_repr(v, r, sizeof r));
                break;
            }
            fi_clear_error(&in->fi, name);
            in->Ts = v;
            break;
        case 'U': fi_set_input(&in->fi, name, &in->F_r, v); break;
        default:
            fi_not_settable(&in->fi, PHRI_VARS[k].kind == 'D' ? "derivative" : "output", name,
                            v);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    Instance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], a[24], b[24];
        snprintf(a, sizeof a, "%d", (int)value[i]);
        if (fi_lookup(vr[i], FI_INTEGER, why, sizeof why) < 0) {
            fi_set_bad_vr(&in->fi, "fmi2SetInteger", vr[i], a, why);
            continue;
        }
        if (in->fi.initialized && value[i] != in->seed) {
            snprintf(b, sizeof b, "%d", (int)in->seed);
            fi_fixed_after_init(&in->fi, "seed", a, b);
            continue;
        }
        fi_clear_error(&in->fi, "seed");
        if (value[i] != in->seed) {
            in->seed = value[i];
            in->fi.dirty = 1;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    Instance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        fi_lookup(vr[i], FI_BOOLEAN, why, sizeof why); /* there is no Boolean variable */
        fi_set_bad_vr(&in->fi, "fmi2SetBoolean", vr[i], value[i] ? "True" : "False", why);
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    Instance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], shown[240];
        const char *v = value[i] ? value[i] : "";
        fi_string_repr(v, shown, sizeof shown);
        if (fi_lookup(vr[i], FI_STRING, why, sizeof why) < 0) {
            fi_set_bad_vr(&in->fi, "fmi2SetString", vr[i], shown, why);
            continue;
        }
        if (in->fi.initialized && strcmp(v, in->scenario) != 0) {
            char kept[240];
            snprintf(kept, sizeof kept, "'%.200s'", in->scenario);
            fi_fixed_after_init(&in->fi, "scenario", shown, kept);
            continue;
        }
        fi_clear_error(&in->fi, "scenario");
        if (strcmp(v, in->scenario) != 0) {
            char *copy = fi_copy_string(v);
            if (!copy) {
                fi_pending_error(&in->fi, "scenario", "plant: out of memory setting the "
                                 "scenario");
                continue;
            }
            free(in->scenario);
            in->scenario = copy;
            in->fi.dirty = 1;
        }
    }
    return fmi2OK;
}

/* -- FMI: stepping ------------------------------------------------------------ */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *in = c;
    char buf[FI_MSG];
    fmi2Status status = fmi2Discard; /* what a refusal returns, unless the step is impossible */
    ensure_core(&in->fi);
    if (in->fi.model_exchange) {
        fi_log(&in->fi, fmi2Error, "plant: fmi2DoStep called on a Model Exchange instance; "
               "integrate it, or instantiate it as fmi2CoSimulation");
        return fmi2Error;
    }
    const char *problem = fi_step_problem(&in->fi, t, h, "plant", buf, sizeof buf, &status);
    if (!problem && phri_plant_step(&in->core, t, h, in->F_r) != 0) {
        snprintf(buf, sizeof buf, "out of memory");
        problem = buf;
    }
    if (problem)
        return fi_step_refused(&in->fi, t, h, problem, status);
    return fi_step_done(&in->fi, t, h, in->core.out, in->out, PHRI_N_OUTPUTS, PHRI_OUTPUT_NAMES);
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
    .time_tol = PHRI_TIME_TOL,
    .n_vars = PHRI_N_VARS,
    .var_name = var_name,
    .var_kind = var_kind,
    .unknown_vr = "no variable has value reference %u",
    .no_core_to_save = "no plant to save (its parameters were refused)",
    .state_magic = "PHRIPLT2",
    .state_size = 0, /* the scenario and the delay buffers vary */
    .start_values = start_values,
    .ensure_core = ensure_core,
    .free_model = free_model,
    .save = plant_save,
    .restore = plant_restore,
};
