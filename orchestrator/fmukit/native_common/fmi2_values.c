/* The FMI 2.0 get and set functions of both native FMUs: see fmi2_instance.h. The loops,
 * the value-reference checks and the messages are here; a variable's value is the
 * model's (FI_MODEL's get_* and set_* hooks). */
#include "fmi2_instance.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define M FI_MODEL

/* -- values ---------------------------------------------------------------- */

static const char *TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

/* the variable of `vr` if it has type `type` (FI_REAL ...), else -1 and the reason */
static int lookup(fmi2ValueReference vr, int type, char *why, size_t size)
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

/* log a get of `vr` that failed for `why` and gave `returned` */
static void get_failed(FiInstance *in, const char *call, fmi2ValueReference vr, const char *why,
                       const char *returned)
{
    fi_log(in, fmi2Error, "%s: %s of value reference %u failed: %s; returned %s", M.who, call,
           (unsigned)vr, why, returned);
}

/* a set of `vr` to `value` (as shown) that failed for `why`: pending until set validly */
static void set_bad_vr(FiInstance *in, const char *call, fmi2ValueReference vr, const char *value,
                       const char *why)
{
    char key[32];
    snprintf(key, sizeof key, "vr %u", (unsigned)vr);
    fi_pending_error(in, key, "%s: %s of value reference %u to %s failed: %s", M.who, call,
                     (unsigned)vr, value, why);
}

/* 'value' of a String, as repr() shows it (cut at 200 characters) */
static const char *string_repr(const char *value, char *buf, size_t size)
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

/* -- FMI: getting and setting values --------------------------------------- */

/* a model's hook for a type is called only with a variable of that type; a model
 * without such variables leaves it NULL */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    FiInstance *in = c;
    fi_ensure_core(in);
    if (M.observe)
        M.observe(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = lookup(vr[i], FI_REAL, why, sizeof why);
        if (k < 0) {
            get_failed(in, "fmi2GetReal", vr[i], why, "0.0");
            value[i] = 0.0;
        } else {
            value[i] = M.get_real(in, k);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    FiInstance *in = c;
    fi_ensure_core(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = lookup(vr[i], FI_INTEGER, why, sizeof why);
        if (k < 0) {
            get_failed(in, "fmi2GetInteger", vr[i], why, "0");
            value[i] = 0;
        } else {
            value[i] = M.get_integer(in, k);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    FiInstance *in = c;
    fi_ensure_core(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = lookup(vr[i], FI_BOOLEAN, why, sizeof why);
        if (k < 0) {
            get_failed(in, "fmi2GetBoolean", vr[i], why, "False");
            value[i] = fmi2False;
        } else {
            value[i] = M.get_boolean(in, k);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    FiInstance *in = c;
    fi_ensure_core(in);
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = lookup(vr[i], FI_STRING, why, sizeof why);
        if (k < 0) {
            get_failed(in, "fmi2GetString", vr[i], why, "''");
            value[i] = "";
        } else {
            value[i] = M.get_string(in, k);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    FiInstance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], r[40];
        int k = lookup(vr[i], FI_REAL, why, sizeof why);
        if (k < 0)
            set_bad_vr(in, "fmi2SetReal", vr[i], py_repr(value[i], r, sizeof r), why);
        else
            M.set_real(in, k, value[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    FiInstance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], shown[24];
        snprintf(shown, sizeof shown, "%d", (int)value[i]);
        int k = lookup(vr[i], FI_INTEGER, why, sizeof why);
        if (k < 0)
            set_bad_vr(in, "fmi2SetInteger", vr[i], shown, why);
        else
            M.set_integer(in, k, value[i], shown);
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    FiInstance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200];
        int k = lookup(vr[i], FI_BOOLEAN, why, sizeof why);
        if (k < 0)
            set_bad_vr(in, "fmi2SetBoolean", vr[i], value[i] ? "True" : "False", why);
        else
            M.set_boolean(in, k, value[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    FiInstance *in = c;
    for (size_t i = 0; i < nvr; i++) {
        char why[200], shown[240];
        const char *v = value[i] ? value[i] : "";
        string_repr(v, shown, sizeof shown);
        int k = lookup(vr[i], FI_STRING, why, sizeof why);
        if (k < 0)
            set_bad_vr(in, "fmi2SetString", vr[i], shown, why);
        else
            M.set_string(in, k, v, shown);
    }
    return fmi2OK;
}
