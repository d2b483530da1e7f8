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
 * Differences: messages of status fmi2Error are logged whether or not logging
 * is on (pythonfmu forwards them only with loggingOn); the scenario parameter
 * takes shipped names and inline JSON waypoints, not TOML text or file paths.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_plant.h"

/* -- small helpers ----------------------------------------------------------- */

char *copy_string(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

void log_message(Instance *in, fmi2Status status, const char *format, ...)
{
    if (in->cb.logger == NULL || (status < fmi2Warning && !in->logging_on))
        return;
    char text[MSG];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    static const char *categories[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                       "logStatusError", "logStatusFatal", "logAll"};
    in->cb.logger(in->cb.componentEnvironment, in->name, status,
                  categories[(unsigned)status < 6 ? status : 5], "%s", text);
}

void clear_error(Instance *in, const char *key)
{
    for (int i = 0; i < in->n_errors; i++)
        if (strcmp(in->errors[i].key, key) == 0) {
            free(in->errors[i].message);
            memmove(&in->errors[i], &in->errors[i + 1],
                    (size_t)(in->n_errors - i - 1) * sizeof(PendingError));
            in->n_errors--;
            return;
        }
}

void clear_errors(Instance *in)
{
    for (int i = 0; i < in->n_errors; i++)
        free(in->errors[i].message);
    in->n_errors = 0;
}

/* reject a value: log it now and refuse to step until `key` is set validly */
void pending_error(Instance *in, const char *key, const char *format, ...)
{
    char text[MSG];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    char *message = copy_string(text);
    int i;
    for (i = 0; i < in->n_errors; i++)
        if (strcmp(in->errors[i].key, key) == 0)
            break;
    if (i < in->n_errors) {
        free(in->errors[i].message);
        in->errors[i].message = message;
    } else if (in->n_errors < MAX_ERRORS) {
        snprintf(in->errors[i].key, sizeof in->errors[i].key, "%s", key);
        in->errors[i].message = message;
        in->n_errors++;
    } else {
        free(message);
    }
    log_message(in, fmi2Error, "%s", text);
}

void set_broken(Instance *in, const char *text)
{
    free(in->broken);
    in->broken = copy_string(text);
    log_message(in, fmi2Error, "plant: %s", text);
}

/* the reason fmi2DoStep refuses, or NULL */
const char *refusal(Instance *in, char *buf, size_t size)
{
    if (in->broken) {
        snprintf(buf, size, "%s; reset or free the instance", in->broken);
        return buf;
    }
    if (in->n_errors == 0)
        return NULL;
    buf[0] = '\0';
    for (int i = 0; i < in->n_errors; i++) {
        size_t n = strlen(buf);
        snprintf(buf + n, size - n, "%s%s", i ? "; " : "", in->errors[i].message);
    }
    return buf;
}

/* math.isclose(a, b, rel_tol=tol, abs_tol=tol) */
int is_close(double a, double b, double tol)
{
    if (a == b)
        return 1;
    if (isinf(a) || isinf(b))
        return 0;
    double diff = fabs(b - a);
    return diff <= fabs(tol * b) || diff <= fabs(tol * a) || diff <= tol;
}

/* -- parameters -> plant (PlantParams.__post_init__ and load_scenario) ------ */

static int make_params(Instance *in, const double *reals, fmi2Integer seed,
                       phri_plant_params *p, char *err, size_t size)
{
    char r[40];
    for (int i = 0; i < PHRI_N_REAL; i++) {
        double v = reals[i];
        const char *name = PHRI_REAL_NAMES[i];
        if (!isfinite(v)) {
            snprintf(err, size, "plant parameter '%s' must be finite, got %s", name,
                     phri_repr(v, r, sizeof r));
            return -1;
        }
        char rule = PHRI_REAL_RULES[i];
        if (rule == 'p' && v <= 0.0) {
            snprintf(err, size, "plant parameter '%s' must be > 0, got %s", name,
                     phri_repr(v, r, sizeof r));
            return -1;
        }
        if ((rule == 'n' || rule == 'd') && v < 0.0) {
            snprintf(err, size, "plant parameter '%s' must be >= 0, got %s", name,
                     phri_repr(v, r, sizeof r));
            return -1;
        }
        if (rule == 'd' && v > PHRI_MAX_DELAY) {
            char m[40];
            snprintf(err, size, "plant parameter '%s' must be at most %s s, got %s", name,
                     phri_repr(PHRI_MAX_DELAY, m, sizeof m), phri_repr(v, r, sizeof r));
            return -1;
        }
    }
    if (seed < 0) {
        snprintf(err, size, "plant parameter 'seed' must be an integer in [0, 2^31-1], got %d",
                 (int)seed);
        return -1;
    }
    (void)in;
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

/* a new plant for `reals`, `seed`, `scenario`, reset at t0; 0, or -1 with err */
int build_core(Instance *in, const double *reals, fmi2Integer seed,
                      const char *scenario, double t0, phri_plant *core, char *err,
                      size_t size)
{
    phri_plant_params p;
    if (make_params(in, reals, seed, &p, err, size) != 0)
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

/* (re)build the plant after a parameter change; a refused value stays a pending error */
void ensure_core(Instance *in)
{
    if (!in->dirty)
        return;
    in->dirty = 0;
    char err[MSG];
    phri_plant core;
    if (build_core(in, in->reals, in->seed, in->scenario, in->t0, &core, err, sizeof err) != 0) {
        pending_error(in, "parameters", "plant parameters refused: %s", err);
        return;
    }
    clear_error(in, "parameters");
    if (in->has_core)
        phri_plant_free(&in->core);
    in->core = core;
    in->has_core = 1;
    memcpy(in->out, in->core.out, sizeof in->out);
    in->time = in->t0;
}

static void start_values(Instance *in)
{
    memcpy(in->reals, PHRI_REAL_DEFAULTS, sizeof in->reals);
    in->seed = PHRI_SEED_DEFAULT;
    free(in->scenario);
    in->scenario = copy_string(PHRI_SCENARIO_DEFAULT);
    in->F_r = PHRI_F_R_START;
    in->Ts = PHRI_TS_DEFAULT;
    in->t0 = 0.0;
    in->time = 0.0;
    in->initialized = 0;
    in->dirty = 1;
    clear_errors(in);
    free(in->broken);
    in->broken = NULL;
    memset(in->out, 0, sizeof in->out);
    ensure_core(in);
}

/* -- FMI: inquiry, creation, destruction ----------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    Instance *in = calloc(1, sizeof *in);
    if (!in)
        return NULL;
    if (functions)
        in->cb = *functions;
    in->name = copy_string(instanceName ? instanceName : "");
    in->logging_on = loggingOn == fmi2True;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        log_message(in, fmi2Fatal, "plant: unknown fmuType %d (give fmi2ModelExchange or "
                    "fmi2CoSimulation)", (int)fmuType);
        free(in->name);
        free(in);
        return NULL;
    }
    in->model_exchange = fmuType == fmi2ModelExchange;
    if (fmuGUID && strcmp(fmuGUID, PHRI_GUID) != 0) {
        log_message(in, fmi2Fatal, "plant: GUID %s does not match this binary's %s: the "
                    "modelDescription.xml is from another build", fmuGUID, PHRI_GUID);
        free(in->name);
        free(in);
        return NULL;
    }
    start_values(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = c;
    if (!in)
        return;
    if (in->has_core)
        phri_plant_free(&in->core);
    clear_errors(in);
    free(in->broken);
    free(in->scenario);
    free(in->name);
    free(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    ((Instance *)c)->logging_on = loggingOn == fmi2True;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    Instance *in = c;
    char r[40];
    if (!isfinite(startTime)) {
        pending_error(in, "startTime", "plant: start time must be finite, got %s",
                      phri_repr(startTime, r, sizeof r));
        return fmi2OK;
    }
    clear_error(in, "startTime");
    if (startTime != in->t0) {
        in->t0 = startTime;
        in->dirty = 1;
    }
    return fmi2OK;
}

/* fmi2Error (logged) if anything is pending after an initialisation call */
static fmi2Status initialisation_status(Instance *in, const char *call, const char *done)
{
    char buf[MSG];
    const char *problem = refusal(in, buf, sizeof buf);
    if (!problem)
        return fmi2OK;
    log_message(in, fmi2Error, "plant: %s returns fmi2Error: %s; fix the value and %s, or "
                "reset the instance", call, problem, done);
    return fmi2Error;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ensure_core(c);
    return initialisation_status(c, "fmi2EnterInitializationMode", "initialise again");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *in = c;
    ensure_core(in);
    in->initialized = 1;
    return initialisation_status(in, "fmi2ExitInitializationMode",
                                 "set it before fmi2DoStep (which refuses until then)");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    start_values(c);
    return fmi2OK;
}

/* -- FMI: getting and setting values --------------------------------------- */

static const char *TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};
enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };

static int var_type(char kind)
{
    return kind == 'I' ? T_INTEGER : kind == 'S' ? T_STRING : T_REAL;
}

/* the variable of `vr` if it has type `type`, else NULL and a reason in why */
static int lookup(fmi2ValueReference vr, int type, char *why, size_t size)
{
    if (vr >= PHRI_N_VARS) {
        snprintf(why, size, "no variable has value reference %u", (unsigned)vr);
        return -1;
    }
    if (var_type(PHRI_VARS[vr].kind) != type) {
        snprintf(why, size, "variable '%s' is not of type %s", PHRI_VARS[vr].name,
                 TYPE_NAMES[type]);
        return -1;
    }
    return (int)vr;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Instance *in = c;
    ensure_core(in);
    if (in->model_exchange && in->has_core) { /* the outputs at the current time and states */
        phri_plant_observe(&in->core, in->time);
        memcpy(in->out, in->core.out, sizeof in->out);
    }
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = lookup(vr[i], T_REAL, why, sizeof why);
        if (k < 0) {
            log_message(in, fmi2Error, "plant: fmi2GetReal of value reference %u failed: %s; "
                        "returned 0.0", (unsigned)vr[i], why);
            value[i] = 0.0;
            continue;
        }
        double der[2] = {0.0, 0.0};
        switch (PHRI_VARS[k].kind) {
        case 'P': value[i] = in->reals[PHRI_VARS[k].index]; break;
        case 'T': value[i] = in->Ts; break;
        case 'U': value[i] = in->F_r; break;
        case 'D':
            if (in->has_core)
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
    ensure_core(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        if (lookup(vr[i], T_INTEGER, why, sizeof why) < 0) {
            log_message(in, fmi2Error, "plant: fmi2GetInteger of value reference %u failed: "
                        "%s; returned 0", (unsigned)vr[i], why);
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
    ensure_core(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        lookup(vr[i], T_BOOLEAN, why, sizeof why); /* there is no Boolean variable */
        log_message(in, fmi2Error, "plant: fmi2GetBoolean of value reference %u failed: %s; "
                    "returned False", (unsigned)vr[i], why);
        value[i] = fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    Instance *in = c;
    ensure_core(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        if (lookup(vr[i], T_STRING, why, sizeof why) < 0) {
            log_message(in, fmi2Error, "plant: fmi2GetString of value reference %u failed: "
                        "%s; returned ''", (unsigned)vr[i], why);
            value[i] = "";
        } else {
            value[i] = in->scenario; /* valid until the next set or fmi2FreeInstance */
        }
    }
    return fmi2OK;
}

static void fixed_after_init(Instance *in, const char *name, const char *given,
                             const char *kept)
{
    pending_error(in, name, "plant parameter '%s' is fixed after initialisation: got %s, keeps "
                  "%s; set it before fmi2ExitInitializationMode, or reset the instance", name,
                  given, kept);
}

static void set_bad_vr(Instance *in, const char *call, fmi2ValueReference vr,
                       const char *value, const char *why)
{
    char key[32];
    snprintf(key, sizeof key, "vr %u", (unsigned)vr);
    pending_error(in, key, "plant: %s of value reference %u to %s failed: %s", call,
                  (unsigned)vr, value, why);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Instance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], r[40], r2[40];
        double v = value[i];
        int k = lookup(vr[i], T_REAL, why, sizeof why);
        if (k < 0) {
            set_bad_vr(in, "fmi2SetReal", vr[i], phri_repr(v, r, sizeof r), why);
            continue;
        }
        const char *name = PHRI_VARS[k].name;
        switch (PHRI_VARS[k].kind) {
        case 'P': {
            double *cur = &in->reals[PHRI_VARS[k].index];
            if (in->initialized && !(v == *cur)) {
                fixed_after_init(in, name, phri_repr(v, r, sizeof r),
                                 phri_repr(*cur, r2, sizeof r2));
                break;
            }
            clear_error(in, name);
            if (!(v == *cur)) { /* always true for NaN: the plant then refuses it */
                *cur = v;
                in->dirty = 1;
            }
            break;
        }
        case 'T':
            if (in->initialized && !(v == in->Ts)) {
                fixed_after_init(in, name, phri_repr(v, r, sizeof r),
                                 phri_repr(in->Ts, r2, sizeof r2));
                break;
            }
            if (!(isfinite(v) && v > 0.0)) {
                pending_error(in, name, "plant parameter '%s' must be finite and > 0, got %s",
                              name, phri_repr(v, r, sizeof r));
                break;
            }
            clear_error(in, name);
            in->Ts = v;
            break;
        case 'U':
            if (!isfinite(v)) {
                pending_error(in, name, "plant input '%s' must be finite, got %s; it keeps %s "
                              "and fmi2DoStep refuses until a finite value is set", name,
                              phri_repr(v, r, sizeof r), phri_repr(in->F_r, r2, sizeof r2));
                break;
            }
            clear_error(in, name);
            in->F_r = v;
            break;
        default:
            pending_error(in, name, "plant %s '%s' cannot be set (got %s)",
                          PHRI_VARS[k].kind == 'D' ? "derivative" : "output", name,
                          phri_repr(v, r, sizeof r));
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
        if (lookup(vr[i], T_INTEGER, why, sizeof why) < 0) {
            set_bad_vr(in, "fmi2SetInteger", vr[i], a, why);
            continue;
        }
        if (in->initialized && value[i] != in->seed) {
            snprintf(b, sizeof b, "%d", (int)in->seed);
            fixed_after_init(in, "seed", a, b);
            continue;
        }
        clear_error(in, "seed");
        if (value[i] != in->seed) {
            in->seed = value[i];
            in->dirty = 1;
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
        lookup(vr[i], T_BOOLEAN, why, sizeof why);
        set_bad_vr(in, "fmi2SetBoolean", vr[i], value[i] ? "True" : "False", why);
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
        snprintf(shown, sizeof shown, "'%.200s%s'", v, strlen(v) > 200 ? "..." : "");
        if (lookup(vr[i], T_STRING, why, sizeof why) < 0) {
            set_bad_vr(in, "fmi2SetString", vr[i], shown, why);
            continue;
        }
        if (in->initialized && strcmp(v, in->scenario) != 0) {
            char kept[240];
            snprintf(kept, sizeof kept, "'%.200s'", in->scenario);
            fixed_after_init(in, "scenario", shown, kept);
            continue;
        }
        clear_error(in, "scenario");
        if (strcmp(v, in->scenario) != 0) {
            char *copy = copy_string(v);
            if (!copy) {
                pending_error(in, "scenario", "plant: out of memory setting the scenario");
                continue;
            }
            free(in->scenario);
            in->scenario = copy;
            in->dirty = 1;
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
    char buf[MSG], r1[40], r2[40], r3[40];
    fmi2Status status = fmi2Discard; /* what a refusal returns, unless the step is impossible */
    ensure_core(in);
    if (in->model_exchange) {
        log_message(in, fmi2Error, "plant: fmi2DoStep called on a Model Exchange instance; "
                    "integrate it, or instantiate it as fmi2CoSimulation");
        return fmi2Error;
    }
    const char *problem = refusal(in, buf, sizeof buf);
    if (!problem && !(isfinite(h) && h > 0.0)) {
        snprintf(buf, sizeof buf, "communication step must be finite and > 0, got %s",
                 phri_repr(h, r1, sizeof r1));
        problem = buf;
        status = fmi2Error;
    }
    if (!problem && !is_close(t, in->time, PHRI_TIME_TOL)) {
        snprintf(buf, sizeof buf, "communication point t = %s s does not continue from %s s, "
                 "where this instance is (restore an FMU state to go back)",
                 phri_repr(t, r1, sizeof r1), phri_repr(in->time, r2, sizeof r2));
        problem = buf;
    }
    if (!problem && !in->has_core) {
        snprintf(buf, sizeof buf, "no plant (its parameters were refused)");
        problem = buf;
    }
    if (!problem && phri_plant_step(&in->core, t, h, in->F_r) != 0) {
        snprintf(buf, sizeof buf, "out of memory");
        problem = buf;
    }
    if (problem) {
        log_message(in, fmi2Error, "plant: fmi2DoStep(t = %s, h = %s) refused: %s",
                    phri_repr(t, r1, sizeof r1), phri_repr(h, r3, sizeof r3), problem);
        return status;
    }
    char bad[MSG] = "";
    for (int i = 0; i < PHRI_N_OUTPUTS; i++)
        if (!isfinite(in->core.out[i])) {
            size_t n = strlen(bad);
            snprintf(bad + n, sizeof bad - n, "%s%s = %s", n ? ", " : "", PHRI_OUTPUT_NAMES[i],
                     phri_repr(in->core.out[i], r2, sizeof r2));
        }
    if (bad[0]) {
        char text[MSG + 200];
        snprintf(text, sizeof text, "non-finite output after the step from t = %s s: %s; "
                 "outputs keep their last finite values", phri_repr(t, r1, sizeof r1), bad);
        set_broken(in, text);
        return fmi2Discard;
    }
    memcpy(in->out, in->core.out, sizeof in->out);
    in->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    log_message(c, fmi2Error, "plant: fmi2CancelStep: fmi2DoStep is never asynchronous");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (s == fmi2LastSuccessfulTime) {
        *value = ((Instance *)c)->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)c;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    log_message(c, fmi2Error, "plant: fmi2SetRealInputDerivatives is not supported "
                "(canInterpolateInputs is false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    log_message(c, fmi2Error, "plant: fmi2GetRealOutputDerivatives is not supported "
                "(maxOutputDerivativeOrder is 0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    log_message(c, fmi2Error, "plant: fmi2GetDirectionalDerivative is not supported "
                "(providesDirectionalDerivative is false)");
    return fmi2Error;
}

