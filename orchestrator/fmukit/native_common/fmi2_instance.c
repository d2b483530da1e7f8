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
    M.ensure_core(in);
}

/* -- values ---------------------------------------------------------------- */

static const char *TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

int fi_lookup(fmi2ValueReference vr, int type, char *why, size_t size)
{
    if (vr >= M.n_vars) {
        snprintf(why, size, M.unknown_vr, (unsigned)vr);
        return -1;
    }
    char kind = M.var_kind(vr);
    int t = kind == 'B' ? FI_BOOLEAN : kind == 'I' ? FI_INTEGER : kind == 'S' ? FI_STRING
                                                                                : FI_REAL;
    if (t != type) {
        snprintf(why, size, "variable '%s' is not of type %s", M.var_name(vr), TYPE_NAMES[type]);
        return -1;
    }
    return (int)vr;
}

void fi_get_failed(FiInstance *in, const char *call, fmi2ValueReference vr, const char *why,
                   const char *returned)
{
    fi_log(in, fmi2Error, "%s: %s of value reference %u failed: %s; returned %s", M.who, call,
           (unsigned)vr, why, returned);
}

void fi_set_bad_vr(FiInstance *in, const char *call, fmi2ValueReference vr, const char *value,
                   const char *why)
{
    char key[32];
    snprintf(key, sizeof key, "vr %u", (unsigned)vr);
    fi_pending_error(in, key, "%s: %s of value reference %u to %s failed: %s", M.who, call,
                     (unsigned)vr, value, why);
}

const char *fi_string_repr(const char *value, char *buf, size_t size)
{
    snprintf(buf, size, "'%.200s%s'", value, strlen(value) > 200 ? "..." : "");
    return buf;
}

void fi_fixed_after_init(FiInstance *in, const char *name, const char *given,
                         const char *kept)
{
    fi_pending_error(in, name, "%s parameter '%s' is fixed after initialisation: got %s, keeps "
                     "%s; set it before fmi2ExitInitializationMode, or reset the instance",
                     M.who, name, given, kept);
}

void fi_set_input(FiInstance *in, const char *name, double *slot, double v)
{
    char r[40], r2[40];
    if (!isfinite(v)) {
        fi_pending_error(in, name, "%s input '%s' must be finite, got %s; it keeps %s and "
                         "fmi2DoStep refuses until a finite value is set", M.who, name,
                         py_repr(v, r, sizeof r), py_repr(*slot, r2, sizeof r2));
        return;
    }
    fi_clear_error(in, name);
    *slot = v;
}

void fi_not_settable(FiInstance *in, const char *what, const char *name, double v)
{
    char r[40];
    fi_pending_error(in, name, "%s %s '%s' cannot be set (got %s)", M.who, what, name,
                     py_repr(v, r, sizeof r));
}

/* -- a communication step ---------------------------------------------------- */

const char *fi_step_problem(FiInstance *in, double t, double h, const char *core, char *buf,
                            size_t size, fmi2Status *status)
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
        snprintf(buf, size, "no %s (its parameters were refused)", core);
        problem = buf;
    }
    return problem;
}

fmi2Status fi_step_refused(FiInstance *in, double t, double h, const char *problem,
                           fmi2Status status)
{
    char r1[40], r2[40];
    fi_log(in, fmi2Error, "%s: fmi2DoStep(t = %s, h = %s) refused: %s", M.who,
           py_repr(t, r1, sizeof r1), py_repr(h, r2, sizeof r2), problem);
    return status;
}

fmi2Status fi_step_done(FiInstance *in, double t, double h, const double *core_out, double *out,
                        int n, const char *const *names)
{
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
    memcpy(out, core_out, (size_t)n * sizeof *out);
    in->time = t + h;
    return fmi2OK;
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
    M.ensure_core(c);
    return initialisation_status(c, "fmi2EnterInitializationMode", "initialise again");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FiInstance *in = c;
    M.ensure_core(in);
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

/* -- serialised states ----------------------------------------------------- */

void fi_put(FiWriter *w, const void *p, size_t n)
{
    if (w->failed)
        return;
    if (w->len + n > w->cap) {
        size_t cap = w->cap ? w->cap : 1024;
        while (cap < w->len + n)
            cap *= 2;
        unsigned char *d = realloc(w->data, cap);
        if (!d) {
            w->failed = 1;
            return;
        }
        w->data = d;
        w->cap = cap;
    }
    memcpy(w->data + w->len, p, n);
    w->len += n;
}

void fi_put_u64(FiWriter *w, uint64_t v) { fi_put(w, &v, sizeof v); }
void fi_put_f64(FiWriter *w, double v) { fi_put(w, &v, sizeof v); }

void fi_get(FiReader *r, void *out, size_t n)
{
    if (r->failed || r->left < n) {
        r->failed = 1;
        memset(out, 0, n);
        return;
    }
    memcpy(out, r->p, n);
    r->p += n;
    r->left -= n;
}

uint64_t fi_get_u64(FiReader *r)
{
    uint64_t v;
    fi_get(r, &v, sizeof v);
    return v;
}

double fi_get_f64(FiReader *r)
{
    double v;
    fi_get(r, &v, sizeof v);
    return v;
}

/* -- FMI: FMU states (one serialised byte string, also in memory) ------------ */

typedef struct {
    size_t size;
    unsigned char *bytes;
} Snapshot;

/* the magic, then the model's state, into s; 0, or -1 out of memory */
static int serialize(FiInstance *in, Snapshot *s)
{
    FiWriter w = {0};
    fi_put(&w, M.state_magic, 8);
    if (M.save(in, &w) != 0 || w.failed) {
        free(w.data);
        return -1;
    }
    free(s->bytes);
    s->bytes = w.data;
    s->size = w.len;
    return 0;
}

/* restore `bytes` into the instance; returns 0, or -1 with err (instance unchanged) */
static int deserialize(FiInstance *in, const unsigned char *bytes, size_t size, char *err,
                       size_t err_size)
{
    if (size < 8 || memcmp(bytes, M.state_magic, 8) != 0) {
        snprintf(err, err_size, "not an FMU state of %s (format %s)", M.model_identifier,
                 M.state_magic);
        return -1;
    }
    if (M.state_size && size != M.state_size) {
        snprintf(err, err_size, "truncated or corrupt FMU state (%zu bytes, expected %zu)", size,
                 M.state_size);
        return -1;
    }
    FiReader r = {bytes + 8, size - 8, 0};
    if (M.restore(in, &r, size, err, err_size) != 0)
        return -1;
    in->dirty = 0;
    fi_clear_errors(in);
    free(in->broken);
    in->broken = NULL;
    return 0;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    FiInstance *in = c;
    M.ensure_core(in);
    if (!in->has_core) {
        fi_log(in, fmi2Error, "%s: fmi2GetFMUstate failed: %s", M.who, M.no_core_to_save);
        return fmi2Error;
    }
    Snapshot *s = *state;
    int fresh = s == NULL;
    if (fresh && !(s = calloc(1, sizeof *s)))
        return fmi2Error;
    if (serialize(in, s) != 0) {
        if (fresh)
            free(s);
        fi_log(in, fmi2Error, "%s: fmi2GetFMUstate failed: out of memory", M.who);
        return fmi2Error;
    }
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    FiInstance *in = c;
    Snapshot *s = state;
    char err[FI_MSG];
    if (!s || deserialize(in, s->bytes, s->size, err, sizeof err) != 0) {
        char text[FI_MSG + 64];
        snprintf(text, sizeof text, "fmi2SetFMUstate failed: %s", s ? err : "NULL state");
        free(in->broken);
        in->broken = fi_copy_string(text);
        fi_log(in, fmi2Error, "%s: %s; the instance must be reset", M.who, text);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        Snapshot *s = *state;
        free(s->bytes);
        free(s);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c;
    *size = ((Snapshot *)state)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    Snapshot *s = state;
    if (size < s->size) {
        fi_log(c, fmi2Error, "%s: fmi2SerializeFMUstate: buffer of %zu bytes, the state needs "
               "%zu", M.who, size, s->size);
        return fmi2Error;
    }
    memcpy(bytes, s->bytes, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    FiInstance *in = c;
    if (M.state_size ? size != M.state_size || memcmp(bytes, M.state_magic, 8) != 0
                     : size < 8 || memcmp(bytes, M.state_magic, 8) != 0) {
        if (M.state_size)
            fi_log(in, fmi2Error, "%s: fmi2DeSerializeFMUstate: not a serialised state of %s "
                   "(format %s, %zu bytes), got %zu bytes", M.who, M.model_identifier,
                   M.state_magic, M.state_size, size);
        else
            fi_log(in, fmi2Error, "%s: fmi2DeSerializeFMUstate: not a serialised state of %s "
                   "(format %s)", M.who, M.model_identifier, M.state_magic);
        return fmi2Error;
    }
    Snapshot *s = calloc(1, sizeof *s);
    unsigned char *copy = malloc(size);
    if (!s || !copy) {
        free(s);
        free(copy);
        return fmi2Error;
    }
    memcpy(copy, bytes, size);
    s->bytes = copy;
    s->size = size;
    if (state && *state)
        fmi2FreeFMUstate(c, state);
    *state = s;
    return fmi2OK;
}
