/* The FMI 2.0 instance layer of both native FMUs: see fmi2_instance.h.
 *
 * The model is FI_MODEL (defined by each FMU's own FMI file); an fmi2Component is the
 * model's instance, whose first member is the FiInstance used here.
 */
#include "fmi2_instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define M FI_MODEL

/* -- errors and logging ------------------------------------------------------ */

char *fi_copy_string(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

void fi_log(FiInstance *in, fmi2Status status, const char *format, ...)
{
    if (in->cb.logger == NULL || (status < fmi2Warning && !in->logging_on))
        return;
    char text[FI_MSG];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    static const char *categories[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                       "logStatusError", "logStatusFatal", "logAll"};
    in->cb.logger(in->cb.componentEnvironment, in->name, status,
                  categories[(unsigned)status < 6 ? status : 5], "%s", text);
}

void fi_clear_error(FiInstance *in, const char *key)
{
    for (int i = 0; i < in->n_errors; i++)
        if (strcmp(in->errors[i].key, key) == 0) {
            free(in->errors[i].message);
            memmove(&in->errors[i], &in->errors[i + 1],
                    (size_t)(in->n_errors - i - 1) * sizeof(FiPendingError));
            in->n_errors--;
            return;
        }
}

void fi_clear_errors(FiInstance *in)
{
    for (int i = 0; i < in->n_errors; i++)
        free(in->errors[i].message);
    in->n_errors = 0;
}

void fi_pending_error(FiInstance *in, const char *key, const char *format, ...)
{
    char text[FI_MSG];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    char *message = fi_copy_string(text);
    int i;
    for (i = 0; i < in->n_errors; i++)
        if (strcmp(in->errors[i].key, key) == 0)
            break;
    if (i < in->n_errors) {
        free(in->errors[i].message);
        in->errors[i].message = message;
    } else if (in->n_errors < FI_MAX_ERRORS) {
        snprintf(in->errors[i].key, sizeof in->errors[i].key, "%s", key);
        in->errors[i].message = message;
        in->n_errors++;
    } else {
        free(message);
    }
    fi_log(in, fmi2Error, "%s", text);
}

void fi_set_broken(FiInstance *in, const char *text)
{
    free(in->broken);
    in->broken = fi_copy_string(text);
    fi_log(in, fmi2Error, "%s: %s", M.who, text);
}

const char *fi_refusal(FiInstance *in, char *buf, size_t size)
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

int fi_is_close(double a, double b, double tol)
{
    if (a == b)
        return 1;
    if (isinf(a) || isinf(b))
        return 0;
    double diff = fabs(b - a);
    return diff <= fabs(tol * b) || diff <= fabs(tol * a) || diff <= tol;
}

void fi_ensure_core(FiInstance *in)
{
    if (!in->dirty)
        return;
    in->dirty = 0;
    char err[FI_MSG];
    if (M.build_core(in, err, sizeof err) != 0) {
        fi_pending_error(in, "parameters", "%s parameters refused: %s", M.who, err);
        return;
    }
    in->has_core = 1;
    fi_clear_error(in, "parameters");
    memcpy(M.outputs(in), M.core_outputs(in), (size_t)M.n_outputs * sizeof(double));
    in->time = in->t0;
}

/* back to the start values (fmi2Instantiate, fmi2Reset) */
static void start_values(FiInstance *in)
{
    in->t0 = 0.0;
    in->time = 0.0;
    in->initialized = 0;
    in->dirty = 1;
    fi_clear_errors(in);
    free(in->broken);
    in->broken = NULL;
    M.start_values(in);
    fi_ensure_core(in);
}

/* -- a communication step ---------------------------------------------------- */

/* why fmi2DoStep(t, h) cannot go ahead (pending errors, h not finite and > 0, t not where
 * the instance is, no core), or NULL; *status: fmi2Error for an impossible h */
static const char *step_problem(FiInstance *in, double t, double h, char *buf, size_t size,
                                fmi2Status *status)
{
    char r1[40], r2[40];
    const char *problem = fi_refusal(in, buf, size);
    if (!problem && !(isfinite(h) && h > 0.0)) {
        snprintf(buf, size, "communication step must be finite and > 0, got %s",
                 py_repr(h, r1, sizeof r1));
        problem = buf;
        *status = fmi2Error;
    }
    if (!problem && !fi_is_close(t, in->time, M.time_tol)) {
        snprintf(buf, size, "communication point t = %s s does not continue from %s s, where "
                 "this instance is (restore an FMU state to go back)",
                 py_repr(t, r1, sizeof r1), py_repr(in->time, r2, sizeof r2));
        problem = buf;
    }
    if (!problem && !in->has_core) {
        snprintf(buf, size, "no %s (its parameters were refused)", M.core);
        problem = buf;
    }
    return problem;
}

/* log the refusal of fmi2DoStep(t, h) and return status */
static fmi2Status step_refused(FiInstance *in, double t, double h, const char *problem,
                               fmi2Status status)
{
    char r1[40], r2[40];
    fi_log(in, fmi2Error, "%s: fmi2DoStep(t = %s, h = %s) refused: %s", M.who,
           py_repr(t, r1, sizeof r1), py_repr(h, r2, sizeof r2), problem);
    return status;
}

/* the step from t over h gave the core's outputs: take them as the outputs and move on to t + h
 * (fmi2OK), or, if one is not finite, keep the last outputs and refuse until reset
 * (fmi2Discard) */
static fmi2Status step_done(FiInstance *in, double t, double h)
{
    const double *core_out = M.core_outputs(in);
    int n = M.n_outputs;
    const char *const *names = M.output_names;
    char bad[FI_MSG] = "", r[40];
    for (int i = 0; i < n; i++)
        if (!isfinite(core_out[i])) {
            size_t len = strlen(bad);
            snprintf(bad + len, sizeof bad - len, "%s%s = %s", len ? ", " : "", names[i],
                     py_repr(core_out[i], r, sizeof r));
        }
    if (bad[0]) {
        char text[FI_MSG + 200];
        snprintf(text, sizeof text, "non-finite output after the step from t = %s s: %s; "
                 "outputs keep their last finite values", py_repr(t, r, sizeof r), bad);
        fi_set_broken(in, text);
        return fmi2Discard;
    }
    memcpy(M.outputs(in), core_out, (size_t)n * sizeof *core_out);
    in->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    FiInstance *in = c;
    char buf[FI_MSG];
    fmi2Status status = fmi2Discard; /* what a refusal returns, unless the step is impossible */
    fi_ensure_core(in);
    if (in->model_exchange) {
        fi_log(in, fmi2Error, "%s: fmi2DoStep called on a Model Exchange instance; integrate "
               "it, or instantiate it as fmi2CoSimulation", M.who);
        return fmi2Error;
    }
    const char *problem = step_problem(in, t, h, buf, sizeof buf, &status);
    if (!problem) {
        int rc = M.step(in, t, h, buf, sizeof buf, &status);
        if (rc == -2)
            return fmi2Discard;
        if (rc != 0)
            problem = buf;
    }
    if (problem)
        return step_refused(in, t, h, problem, status);
    return step_done(in, t, h);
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
    FiInstance *in = calloc(1, M.instance_size);
    if (!in)
        return NULL;
    if (functions)
        in->cb = *functions;
    in->name = fi_copy_string(instanceName ? instanceName : "");
    in->logging_on = loggingOn == fmi2True;
    int refused = 0;
    if (!M.model_exchange && fmuType != fmi2CoSimulation) {
        fi_log(in, fmi2Fatal, "%s: %s is a co-simulation FMU only (fmuType %d)", M.who,
               M.model_identifier, (int)fmuType);
        refused = 1;
    } else if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        fi_log(in, fmi2Fatal, "%s: unknown fmuType %d (give fmi2ModelExchange or "
               "fmi2CoSimulation)", M.who, (int)fmuType);
        refused = 1;
    } else if (fmuGUID && strcmp(fmuGUID, M.guid) != 0) {
        fi_log(in, fmi2Fatal, "%s: GUID %s does not match this binary's %s: the "
               "modelDescription.xml is from another build", M.who, fmuGUID, M.guid);
        refused = 1;
    }
    if (refused) {
        free(in->name);
        free(in);
        return NULL;
    }
    in->model_exchange = fmuType == fmi2ModelExchange;
    start_values(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    FiInstance *in = c;
    if (!in)
        return;
    M.free_model(in);
    fi_clear_errors(in);
    free(in->broken);
    free(in->name);
    free(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    ((FiInstance *)c)->logging_on = loggingOn == fmi2True;
    return fmi2OK;
}

/* -- FMI: experiment, initialisation, reset ---------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    FiInstance *in = c;
    char r[40];
    if (!isfinite(startTime)) {
        fi_pending_error(in, "startTime", "%s: start time must be finite, got %s", M.who,
                         py_repr(startTime, r, sizeof r));
        return fmi2OK;
    }
    fi_clear_error(in, "startTime");
    if (startTime != in->t0) {
        in->t0 = startTime;
        in->dirty = 1;
    }
    return fmi2OK;
}

/* fmi2Error (logged) if anything is pending after an initialisation call, as the
 * Python FMU answers through its loader shim */
static fmi2Status initialisation_status(FiInstance *in, const char *call, const char *done)
{
    char buf[FI_MSG];
    const char *problem = fi_refusal(in, buf, sizeof buf);
    if (!problem)
        return fmi2OK;
    fi_log(in, fmi2Error, "%s: %s returns fmi2Error: %s; fix the value and %s, or reset the "
           "instance", M.who, call, problem, done);
    return fmi2Error;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    fi_ensure_core(c);
    return initialisation_status(c, "fmi2EnterInitializationMode", "initialise again");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FiInstance *in = c;
    fi_ensure_core(in);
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

/* -- FMI: what neither FMU does ---------------------------------------------- */

fmi2Status fmi2CancelStep(fmi2Component c)
{
    fi_log(c, fmi2Error, "%s: fmi2CancelStep: fmi2DoStep is never asynchronous", M.who);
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
        *value = ((FiInstance *)c)->time;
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
    fi_log(c, fmi2Error, "%s: fmi2SetRealInputDerivatives is not supported "
           "(canInterpolateInputs is false)", M.who);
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
    fi_log(c, fmi2Error, "%s: fmi2GetRealOutputDerivatives is not supported "
           "(maxOutputDerivativeOrder is 0)", M.who);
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
    fi_log(c, fmi2Error, "%s: fmi2GetDirectionalDerivative is not supported "
           "(providesDirectionalDerivative is false)", M.who);
    return fmi2Error;
}
