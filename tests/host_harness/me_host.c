/* me_host: a plain C host that integrates a Model Exchange FMU, no Python in it.
 *
 * It drives one ME FMU with one Real input, as phri-cosim's master drives an ME
 * component (orchestrator/engine/model_exchange.py): at every communication point
 * t_k = k h it sets the input in Event Mode (an input event) and iterates
 * fmi2NewDiscreteStates, integrates the continuous states over [t_k, t_k + h] with one
 * classical Runge-Kutta step, and handles the time event the FMU asked for at t_k + h
 * before it reads the Real outputs there. The FMU must schedule its time events at the
 * communication points (TableHumanPlantNative.fmu with Ts = h does).
 *
 * The input u_k = 40 ((k mod 50) / 25 - 1) + (15 if (k div 7) is odd else -15) N uses
 * no libm, so the linux64 and win64 builds feed the FMU the same doubles.
 *
 * Usage:
 *     me_host DIR MODEL_IDENTIFIER GUID --steps N --step H --input VR --outputs VR,VR,...
 *             [--real VR=VALUE ...] [--integer VR=VALUE ...] --out FILE.csv
 * DIR is the unpacked FMU. The CSV: time, then the outputs (17 significant digits).
 * Exit status: 0, 1 an FMI call failed (the message on stderr), 2 a usage problem.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#define PLATFORM "win64"
#define SUFFIX ".dll"
#else
#include <dlfcn.h>
#define PLATFORM "linux64"
#define SUFFIX ".so"
#endif
#include "fmi2Functions.h"

#define MAX_VARS 64
#define N_STATES 2

static void *library;

static void *function(const char *name)
{
#ifdef _WIN32
    void *f = (void *)GetProcAddress((HMODULE)library, name);
#else
    void *f = dlsym(library, name);
#endif
    if (!f) {
        fprintf(stderr, "me_host: the FMU exports no %s\n", name);
        exit(2);
    }
    return f;
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)category;
    if (status >= fmi2Warning) {
        va_list args;
        va_start(args, message);
        fprintf(stderr, "[%s %d] ", instance, (int)status);
        vfprintf(stderr, message, args);
        fprintf(stderr, "\n");
        va_end(args);
    }
}

static void check(fmi2Status status, const char *call)
{
    if (status > fmi2Warning) {
        fprintf(stderr, "me_host: %s returned %d\n", call, (int)status);
        exit(1);
    }
}

#define CALL(name, ...) check(((name##TYPE *)function(#name))(__VA_ARGS__), #name)

static double input(long k)
{
    return 40.0 * ((double)(k % 50) / 25.0 - 1.0) + (((k / 7) % 2) ? 15.0 : -15.0);
}

/* fmi2NewDiscreteStates until the FMU needs no more */
static void event_iteration(fmi2Component c)
{
    fmi2EventInfo info;
    do {
        CALL(fmi2NewDiscreteStates, c, &info);
        if (info.terminateSimulation) {
            fprintf(stderr, "me_host: the FMU asked to terminate\n");
            exit(1);
        }
    } while (info.newDiscreteStatesNeeded);
}

static void event(fmi2Component c)
{
    CALL(fmi2EnterEventMode, c);
    event_iteration(c);
    CALL(fmi2EnterContinuousTimeMode, c);
}

/* x(t + h) = x + h/6 (k1 + 2 k2 + 2 k3 + k4), the derivatives from the FMU */
static void rk4(fmi2Component c, double t, double h, double *x)
{
    static const double at[4] = {0.0, 0.5, 0.5, 1.0};
    double k[4][N_STATES], xs[N_STATES];
    for (int s = 0; s < 4; s++) {
        for (int i = 0; i < N_STATES; i++)
            xs[i] = s == 0 ? x[i] : x[i] + at[s] * h * k[s - 1][i];
        CALL(fmi2SetTime, c, t + at[s] * h);
        CALL(fmi2SetContinuousStates, c, xs, N_STATES);
        CALL(fmi2GetDerivatives, c, k[s], N_STATES);
    }
    for (int i = 0; i < N_STATES; i++)
        x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    CALL(fmi2SetTime, c, t + h);
    CALL(fmi2SetContinuousStates, c, x, N_STATES);
}

static int parse_list(const char *text, fmi2ValueReference *out)
{
    int n = 0;
    for (const char *p = text; *p && n < MAX_VARS; n++) {
        out[n] = (fmi2ValueReference)strtoul(p, (char **)&p, 10);
        if (*p == ',')
            p++;
    }
    return n;
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: me_host DIR MODEL_IDENTIFIER GUID --steps N --step H "
                "--input VR --outputs VR,... [--real VR=V] [--integer VR=V] --out FILE\n");
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3], *out_path = NULL;
    long steps = 0;
    double h = 0.0;
    fmi2ValueReference u_vr = 0, outputs[MAX_VARS];
    int n_out = 0;
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/%s/%s%s", dir, PLATFORM, id, SUFFIX);
#ifdef _WIN32
    library = LoadLibraryA(path);
#else
    library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
#endif
    if (!library) {
        fprintf(stderr, "me_host: cannot load %s\n", path);
        return 2;
    }
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((fmi2InstantiateTYPE *)function("fmi2Instantiate"))(
        "me_host", fmi2ModelExchange, guid, "", &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "me_host: fmi2Instantiate failed\n");
        return 1;
    }
    for (int i = 4; i + 1 < argc; i += 2) {
        const char *flag = argv[i], *value = argv[i + 1];
        if (!strcmp(flag, "--steps")) {
            steps = strtol(value, NULL, 10);
        } else if (!strcmp(flag, "--step")) {
            h = strtod(value, NULL);
        } else if (!strcmp(flag, "--input")) {
            u_vr = (fmi2ValueReference)strtoul(value, NULL, 10);
        } else if (!strcmp(flag, "--outputs")) {
            n_out = parse_list(value, outputs);
        } else if (!strcmp(flag, "--out")) {
            out_path = value;
        } else if (!strcmp(flag, "--real") || !strcmp(flag, "--integer")) {
            char *eq;
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(value, &eq, 10);
            if (*eq != '=') {
                fprintf(stderr, "me_host: %s %s: give VR=VALUE\n", flag, value);
                return 2;
            }
            if (flag[2] == 'r') {
                fmi2Real v = strtod(eq + 1, NULL);
                CALL(fmi2SetReal, c, &vr, 1, &v);
            } else {
                fmi2Integer v = (fmi2Integer)strtol(eq + 1, NULL, 10);
                CALL(fmi2SetInteger, c, &vr, 1, &v);
            }
        } else {
            fprintf(stderr, "me_host: unknown flag %s\n", flag);
            return 2;
        }
    }
    if (!out_path || steps <= 0 || !(h > 0.0) || n_out == 0) {
        fprintf(stderr, "me_host: --steps, --step, --outputs and --out are required\n");
        return 2;
    }
    FILE *out = fopen(out_path, "w");
    if (!out) {
        fprintf(stderr, "me_host: cannot write %s\n", out_path);
        return 2;
    }
    CALL(fmi2SetupExperiment, c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    CALL(fmi2EnterInitializationMode, c);
    CALL(fmi2ExitInitializationMode, c);
    event_iteration(c);
    CALL(fmi2EnterContinuousTimeMode, c);
    double x[N_STATES], y[MAX_VARS];
    CALL(fmi2GetContinuousStates, c, x, N_STATES);
    for (long k = 0; k < steps; k++) {
        double t = (double)k * h, t1 = (double)(k + 1) * h, u = input(k);
        CALL(fmi2SetTime, c, t);
        CALL(fmi2EnterEventMode, c); /* the input event at t_k */
        CALL(fmi2SetReal, c, &u_vr, 1, &u);
        event_iteration(c);
        CALL(fmi2EnterContinuousTimeMode, c);
        rk4(c, t, h, x);
        event(c); /* the time event at t_k + h */
        CALL(fmi2GetReal, c, outputs, (size_t)n_out, y);
        fprintf(out, "%.17g", t1);
        for (int i = 0; i < n_out; i++)
            fprintf(out, ",%.17g", y[i]);
        fprintf(out, "\n");
    }
    fclose(out);
    CALL(fmi2Terminate, c);
    ((fmi2FreeInstanceTYPE *)function("fmi2FreeInstance"))(c);
    return 0;
}
