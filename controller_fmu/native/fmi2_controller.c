/* HapticControllerNative.fmu: the FMI 2.0 co-simulation layer around haptic_controller.c.
 *
 * It behaves like the pythonfmu HapticController.fmu (controller_fmu/slave.py on the
 * shell orchestrator/fmukit/shell.py), so either can be swapped into a system without a
 * master noticing:
 *
 * - the same variables, value references, units, start values and DefaultExperiment
 *   (modelDescription.xml is generated from the Python slave);
 * - parameters are fixed: set them before fmi2ExitInitializationMode; the controller
 *   is (re)built from them lazily, at the next get, initialisation or step;
 * - the same error model: a value the controller refuses (a parameter out of range, a
 *   NaN or infinite input, a fixed parameter changed after initialisation, a set of
 *   an output, of a variable of another type or of an unknown value reference) is
 *   logged at once with status fmi2Error naming the variable and value, is not
 *   applied, and the set call returns fmi2OK; every fmi2DoStep then returns
 *   fmi2Discard with the message until a valid value is set or the instance is reset;
 *   fmi2EnterInitializationMode and fmi2ExitInitializationMode return fmi2Error while
 *   such a value is pending, and a communication step the controller never takes (h not
 *   finite and > 0, or neither n Ts nor Ts / n) is refused with fmi2Error.
 *   An input beyond the plausibility limits makes fmi2DoStep refuse before anything
 *   changes. A step that would give a non-finite output is discarded and the outputs
 *   keep their last finite values (then only fmi2Reset or a good FMU state help);
 * - the communication-step rule of the slave: h = Ts, n Ts or Ts / n (relative
 *   tolerance 1e-9), one controller sample at every instant t0 + j Ts in [t, t + h)
 *   on the inputs held at t; communication points must be contiguous;
 * - fmi2Reset goes back to the start values; FMU state get/set/serialise covers the
 *   whole controller and re-steps bit-identically. A corrupt or foreign serialised
 *   state is refused with fmi2Error.
 *
 * The error model, logging, the experiment, initialisation, reset and the FMU state
 * plumbing are the shared FMI layer's (orchestrator/fmukit/native_common/fmi2_instance.c);
 * this file maps the controller onto it: its variables, its step and its state's bytes.
 *
 * Differences: messages of status fmi2Error are logged whether or not logging is on
 * (pythonfmu forwards them only with loggingOn); fmi2GetFMUstate with refused
 * parameters and fmi2SetFMUstate of a bad state return fmi2Error (the pythonfmu
 * binary cannot return it and says fmi2OK).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_instance.h"
#include "haptic_controller.h"
#include "phri_controller_generated.h"

typedef struct {
    FiInstance fi; /* first: the shared layer's part */
    double values[PHRC_N_PARAMS]; /* parameter values as set (maybe refused) */
    double inputs[PHRC_N_INPUTS];
    double out[PHRC_N_OUTPUTS];
    phrc_controller core;
    /* the last two controllers built from parameters (phrc_init is a function of the
     * values alone): the same values, to the bit, build one again by copying it, so that
     * a pooled instance's fmi2Reset (the default values) and next initialisation (a
     * batch run's) do not iterate the Riccati equation again for values it has seen */
    struct {
        int valid;
        double values[PHRC_N_PARAMS];
        phrc_controller core;
    } built[2];
    int built_next; /* the entry the next new build replaces */
} Instance;

static const char *py_bool(double v) { return v != 0.0 ? "True" : "False"; }

/* repr() of a parameter value as Python holds it (a float, or a bool) */
static const char *param_repr(int index, double v, char *buf, size_t size)
{
    if (PHRC_PARAM_RULES[index] == 'b')
        return py_bool(v);
    return py_repr(v, buf, size);
}

/* -- parameters -> controller --------------------------------------------------- */

/* FiModel.build_core */
static int build_core(FiInstance *fi, char *err, size_t size)
{
    Instance *in = (Instance *)fi;
    for (int i = 0; i < 2; i++)
        if (in->built[i].valid &&
            memcmp(in->values, in->built[i].values, sizeof in->values) == 0) {
            in->core = in->built[i].core;
            return 0;
        }
    phrc_controller core;
    if (phrc_init(&core, in->values, err, size) != 0)
        return -1;
    in->core = core;
    int i = in->built_next;
    in->built[i].core = core;
    memcpy(in->built[i].values, in->values, sizeof in->values);
    in->built[i].valid = 1;
    in->built_next = 1 - i;
    return 0;
}

static const double *core_outputs(FiInstance *fi) { return ((Instance *)fi)->core.s.last; }
static double *outputs(FiInstance *fi) { return ((Instance *)fi)->out; }

static void start_values(FiInstance *fi)
{
    Instance *in = (Instance *)fi;
    memcpy(in->values, PHRC_PARAM_DEFAULTS, sizeof in->values);
    memcpy(in->inputs, PHRC_INPUT_STARTS, sizeof in->inputs);
    fi->has_core = 0;
    memset(in->out, 0, sizeof in->out);
}

static void free_model(FiInstance *fi) { (void)fi; } /* the controller holds no heap */

/* -- values ---------------------------------------------------------------------- */

static fmi2Real get_real(FiInstance *fi, int k)
{
    const Instance *in = (const Instance *)fi;
    int index = PHRC_VARS[k].index;
    switch (PHRC_VARS[k].kind) {
    case 'P': return in->values[index];
    case 'U': return in->inputs[index];
    default: return in->out[index];
    }
}

static fmi2Boolean get_boolean(FiInstance *fi, int k)
{
    return ((const Instance *)fi)->values[PHRC_VARS[k].index] != 0.0 ? fmi2True : fmi2False;
}

/* CoreSlave._set_parameter */
static void set_parameter(Instance *in, int index, double v)
{
    const char *name = PHRC_PARAM_NAMES[index];
    double *cur = &in->values[index];
    char r[40], r2[40];
    if (in->fi.initialized && !(v == *cur)) {
        fi_fixed_after_init(&in->fi, name, param_repr(index, v, r, sizeof r),
                            param_repr(index, *cur, r2, sizeof r2));
        return;
    }
    fi_clear_error(&in->fi, name);
    if (!(v == *cur)) { /* always true for NaN: the controller then refuses it */
        *cur = v;
        in->fi.dirty = 1;
    }
}

static void set_real(FiInstance *fi, int k, fmi2Real v)
{
    Instance *in = (Instance *)fi;
    const char *name = PHRC_VARS[k].name;
    int index = PHRC_VARS[k].index;
    switch (PHRC_VARS[k].kind) {
    case 'P': set_parameter(in, index, v); break;
    case 'U': fi_set_input(fi, name, &in->inputs[index], v); break;
    default: fi_not_settable(fi, "output", name, v);
    }
}

static void set_boolean(FiInstance *fi, int k, fmi2Boolean v)
{
    set_parameter((Instance *)fi, PHRC_VARS[k].index, v ? 1.0 : 0.0);
}

/* -- stepping (slave.py: samples_in_step, _check_step, advance) -------------- */

/* 0 and the number of samples in [t, t + h), or -1 with a StepRefused message, or -2
 * with the text of the Python exception */
static int samples_in_step(double t, double h, double t0, double Ts, long long *n, char *err,
                           size_t size)
{
    char r1[40], r2[40];
    double ratio = h / Ts;
    if (!(1.0 / PHRC_MAX_SAMPLES_PER_STEP <= ratio && ratio <= PHRC_MAX_SAMPLES_PER_STEP)) {
        snprintf(err, size, "communication step h = %s s is %g controller periods Ts = %s s, "
                 "outside [1/%d, %d]; use a communication step closer to Ts",
                 py_repr(h, r1, sizeof r1), ratio, py_repr(Ts, r2, sizeof r2),
                 PHRC_MAX_SAMPLES_PER_STEP, PHRC_MAX_SAMPLES_PER_STEP);
        return -1;
    }
    double m = nearbyint(ratio); /* round(): half to even */
    int multiple = m >= 1.0 && fabs(ratio - m) <= PHRC_TIME_TOL * m;
    int fraction = 0;
    if (ratio < 1.0) {
        double inv = 1.0 / ratio;
        fraction = fabs(inv - nearbyint(inv)) <= PHRC_TIME_TOL / ratio;
    }
    if (!(multiple || fraction)) {
        snprintf(err, size, "communication step h = %s s is neither an integer multiple nor an "
                 "integer fraction of the controller period Ts = %s s; use h = Ts, n*Ts or "
                 "Ts/n, or set the parameter Ts", py_repr(h, r1, sizeof r1),
                 py_repr(Ts, r2, sizeof r2));
        return -1;
    }
    double first = ceil((t - t0) / Ts - PHRC_TIME_TOL);
    double end = ceil((t + h - t0) / Ts - PHRC_TIME_TOL);
    if (!isfinite(first) || !isfinite(end)) {
        snprintf(err, size, "OverflowError: cannot convert float infinity to integer");
        return -2;
    }
    *n = (long long)(end - first);
    return 0;
}

/* FiModel.step: the samples of [t, t + h) on the inputs held at t */
static int step(FiInstance *fi, double t, double h, char *buf, size_t size,
                fmi2Status *status)
{
    Instance *in = (Instance *)fi;
    long long n = 0;
    int rc = samples_in_step(t, h, fi->t0, in->core.p.Ts, &n, buf, size);
    if (rc == -2) { /* an exception of the Python slave: an internal error there */
        char text[FI_MSG + 200], r1[40], r2[40];
        snprintf(text, sizeof text, "internal error in fmi2DoStep(t = %s, h = %s): %s",
                 py_repr(t, r1, sizeof r1), py_repr(h, r2, sizeof r2), buf);
        fi_set_broken(fi, text);
        return -2;
    }
    if (rc != 0) { /* h neither n Ts nor Ts / n: a step this FMU never takes */
        *status = fmi2Error;
        return -1;
    }
    for (long long j = 0; j < n; j++)
        if (phrc_step(&in->core, in->inputs[0], in->inputs[1], buf, size) != 0)
            return -1; /* refused before any change, on the first sample */
    return 0;
}

/* -- FMU state: the controller's bytes ----------------------------------------- */

/* layout (little-endian doubles and uint64 as in memory): magic, N params, the
 * parameter values, t0, time, inputs, initialized, outputs, then the run state:
 * x_post[3], F_h_prev, dF_h, e_prev, F_pi, F_int_prev, ifc_integral, F_cmd_prev, k,
 * last[8] */
#define STATE_DOUBLES (PHRC_N_PARAMS + 2 + PHRC_N_INPUTS + PHRC_N_OUTPUTS + 3 + 7 + \
                       PHRC_N_OUTPUTS)
#define STATE_SIZE (8 + 8 + 8 * STATE_DOUBLES + 8 + 8)

static int save(FiInstance *fi, FiWriter *w)
{
    const Instance *in = (const Instance *)fi;
    const phrc_state *st = &in->core.s;
    fi_put_u64(w, PHRC_N_PARAMS);
    fi_put(w, in->values, sizeof in->values);
    fi_put_f64(w, fi->t0);
    fi_put_f64(w, fi->time);
    fi_put(w, in->inputs, sizeof in->inputs);
    fi_put_u64(w, (uint64_t)fi->initialized);
    fi_put(w, in->out, sizeof in->out);
    fi_put(w, st->x_post, sizeof st->x_post);
    double scalars[7] = {st->F_h_prev, st->dF_h, st->e_prev, st->F_pi, st->F_int_prev,
                         st->ifc_integral, st->F_cmd_prev};
    fi_put(w, scalars, sizeof scalars);
    fi_put_u64(w, st->k);
    fi_put(w, st->last, sizeof st->last);
    return w->failed ? -1 : 0;
}

/* the shared layer checked the magic and the size */
static int restore(FiInstance *fi, FiReader *r, size_t size, char *err, size_t err_size)
{
    (void)size;
    Instance *in = (Instance *)fi;
    if (fi_get_u64(r) != PHRC_N_PARAMS) {
        snprintf(err, err_size, "state of a controller with another parameter set");
        return -1;
    }
    double values[PHRC_N_PARAMS], inputs[PHRC_N_INPUTS], out[PHRC_N_OUTPUTS];
    phrc_state st;
    double scalars[7];
    fi_get(r, values, sizeof values);
    double t0 = fi_get_f64(r), time = fi_get_f64(r);
    fi_get(r, inputs, sizeof inputs);
    uint64_t init = fi_get_u64(r);
    fi_get(r, out, sizeof out);
    fi_get(r, st.x_post, sizeof st.x_post);
    fi_get(r, scalars, sizeof scalars);
    st.k = fi_get_u64(r);
    fi_get(r, st.last, sizeof st.last);
    st.F_h_prev = scalars[0];
    st.dF_h = scalars[1];
    st.e_prev = scalars[2];
    st.F_pi = scalars[3];
    st.F_int_prev = scalars[4];
    st.ifc_integral = scalars[5];
    st.F_cmd_prev = scalars[6];
    /* a controller for the state's parameters: reuse ours when they are the same */
    int same = fi->has_core && !fi->dirty && t0 == fi->t0 &&
               memcmp(values, in->values, sizeof values) == 0;
    if (!same) {
        phrc_controller core;
        if (phrc_init(&core, values, err, err_size) != 0)
            return -1;
        in->core = core;
        fi->has_core = 1;
    }
    in->core.s = st;
    memcpy(in->values, values, sizeof values);
    fi->t0 = t0;
    fi->time = time;
    memcpy(in->inputs, inputs, sizeof inputs);
    fi->initialized = init != 0;
    memcpy(in->out, out, sizeof out);
    return 0;
}

/* -- the model, for the shared layer ------------------------------------------- */

static const char *var_name(unsigned vr) { return PHRC_VARS[vr].name; }
static char var_kind(unsigned vr) { return PHRC_VARS[vr].kind; }

const FiModel FI_MODEL = {
    .who = "controller",
    .model_identifier = PHRC_MODEL_IDENTIFIER,
    .guid = PHRC_GUID,
    .instance_size = sizeof(Instance),
    .model_exchange = 0,
    .core = "controller",
    .time_tol = PHRC_TIME_TOL,
    .n_outputs = PHRC_N_OUTPUTS,
    .output_names = PHRC_OUTPUT_NAMES,
    .n_vars = PHRC_N_VARS,
    .var_name = var_name,
    .var_kind = var_kind,
    .unknown_vr = "%u", /* str(KeyError(vr)) */
    .no_core_to_save = "RuntimeError: no core to save (its parameters were refused)",
    .state_magic = "PHRICTL1",
    .state_size = STATE_SIZE,
    .start_values = start_values,
    .build_core = build_core,
    .core_outputs = core_outputs,
    .outputs = outputs,
    .free_model = free_model,
    .get_real = get_real,
    .get_boolean = get_boolean, /* no Integer or String variables */
    .set_real = set_real,
    .set_boolean = set_boolean,
    .step = step,
    .save = save,
    .restore = restore,
};
