/* Small FMI 3.0 FMUs of our own (Model Exchange and Co-Simulation), for the master's FMI 3.0
 * paths against fmpy: compiled by tests/fmi3_fmus.py with -DMODEL=1, 2 or 3.
 *
 *   MODEL 1  VanDerPol3:  x0' = x1, x1' = mu (1 - x0^2) x1 - x0
 *   MODEL 2  Bounce3:     h' = v, v' = -g; a state event at h = 0 (event indicator h):
 *            v := -e v, h := 0
 *   MODEL 3  Ticker3:     a time event every `period` s increments the counter n (Float64
 *            output); x' = n - x
 *
 * Value references: 0 time, 1 and 2 the states, 3 and 4 their derivatives, 5 and 6 the
 * parameters (VanDerPol3: mu; Bounce3: g, e; Ticker3: period), 7 the counter n (Ticker3).
 * Co-Simulation steps the same equations with RK4 in 100 sub-steps per fmi3DoStep (Bounce3:
 * a sub-step that ends below the floor is cut at the crossing by linear interpolation;
 * Ticker3: sub-steps end at the time events). No FMU state, no clocks.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifndef MODEL
#error "compile with -DMODEL=1, 2 or 3"
#endif

#define NX 2
#define NZ (MODEL == 2 ? 1 : 0)
#define SUBSTEPS 100

typedef struct {
    double time, x[NX], p[2], n, next_event;
    int me, event_mode;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Inst;

static void start(Inst *m)
{
    m->time = 0.0;
#if MODEL == 1
    m->x[0] = 2.0, m->x[1] = 0.0, m->p[0] = 1.0, m->p[1] = 0.0;
#elif MODEL == 2
    m->x[0] = 1.0, m->x[1] = 0.0, m->p[0] = 9.81, m->p[1] = 0.7;
#else
    m->x[0] = 0.0, m->x[1] = 0.0, m->p[0] = 0.25, m->p[1] = 0.0;
#endif
    m->n = 0.0;
    m->next_event = MODEL == 3 ? m->p[0] : 0.0;
}

static void derivatives(const Inst *m, const double *x, double *dx)
{
#if MODEL == 1
    dx[0] = x[1];
    dx[1] = m->p[0] * (1.0 - x[0] * x[0]) * x[1] - x[0];
#elif MODEL == 2
    dx[0] = x[1];
    dx[1] = -m->p[0];
#else
    dx[0] = m->n - x[0];
    dx[1] = 0.0;
    (void)x;
#endif
}

static void rk4(const Inst *m, double *x, double h)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    derivatives(m, x, k1);
    for (int i = 0; i < NX; i++) y[i] = x[i] + 0.5 * h * k1[i];
    derivatives(m, y, k2);
    for (int i = 0; i < NX; i++) y[i] = x[i] + 0.5 * h * k2[i];
    derivatives(m, y, k3);
    for (int i = 0; i < NX; i++) y[i] = x[i] + h * k3[i];
    derivatives(m, y, k4);
    for (int i = 0; i < NX; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* the discrete update at an event: Bounce3 reflects, Ticker3 counts */
static void event_update(Inst *m)
{
#if MODEL == 2
    if (m->x[0] <= 0.0 && m->x[1] < 0.0) {
        m->x[0] = 0.0;
        m->x[1] = -m->p[1] * m->x[1];
    }
#elif MODEL == 3
    if (m->time >= m->next_event - 1e-12) {
        m->n += 1.0;
        m->next_event += m->p[0];
    }
#else
    (void)m;
#endif
}

static double *slot(Inst *m, fmi3ValueReference vr, double *tmp)
{
    switch (vr) {
    case 0: *tmp = m->time; return tmp;
    case 1: return &m->x[0];
    case 2: return &m->x[1];
    case 3: case 4: {
        double dx[NX];
        derivatives(m, m->x, dx);
        *tmp = dx[vr - 3];
        return tmp;
    }
    case 5: return &m->p[0];
    case 6: return &m->p[1];
    case 7: return MODEL == 3 ? &m->n : NULL;
    default: return NULL;
    }
}

static fmi3Status fail(Inst *m, const char *what)
{
    if (m && m->log)
        m->log(m->env, fmi3Error, "logStatusError", what);
    return fmi3Error;
}

static Inst *make(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, int me)
{
    Inst *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->env = env, m->log = log, m->me = me;
    start(m);
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log)
{
    (void)name, (void)token, (void)res, (void)visible, (void)logging;
    return make(env, log, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
                                         fmi3Boolean visible, fmi3Boolean logging,
                                         fmi3Boolean event_mode, fmi3Boolean early,
                                         const fmi3ValueReference req[], size_t nreq,
                                         fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update)
{
    (void)name, (void)token, (void)res, (void)visible, (void)logging, (void)event_mode;
    (void)early, (void)req, (void)nreq, (void)update;
    return make(env, log, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String a, fmi3String b, fmi3String c,
                                               fmi3Boolean d, fmi3Boolean e,
                                               fmi3InstanceEnvironment f,
                                               fmi3LogMessageCallback g,
                                               fmi3ClockUpdateCallback h,
                                               fmi3LockPreemptionCallback i,
                                               fmi3UnlockPreemptionCallback j)
{
    (void)a, (void)b, (void)c, (void)d, (void)e, (void)f, (void)g, (void)h, (void)i, (void)j;
    return NULL;
}

const char *fmi3GetVersion(void) { return fmi3Version; }
void fmi3FreeInstance(fmi3Instance i) { free(i); }
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[])
{
    (void)i, (void)on, (void)n, (void)c;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean td, fmi3Float64 tol,
                                       fmi3Float64 t0, fmi3Boolean sd, fmi3Float64 stop)
{
    (void)td, (void)tol, (void)sd, (void)stop;
    Inst *m = i;
    m->time = t0;
    if (MODEL == 3) m->next_event = t0 + m->p[0];
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance i)
{
    ((Inst *)i)->event_mode = ((Inst *)i)->me;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance i)
{
    ((Inst *)i)->event_mode = 1;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance i) { (void)i; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance i) { start(i); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 v[], size_t nv)
{
    double tmp;
    if (n != nv) return fail(i, "fmi3GetFloat64: array variables are not supported");
    for (size_t k = 0; k < n; k++) {
        double *s = slot(i, vr[k], &tmp);
        if (!s) return fail(i, "fmi3GetFloat64: unknown value reference");
        v[k] = *s;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv)
{
    double tmp;
    if (n != nv) return fail(i, "fmi3SetFloat64: array variables are not supported");
    for (size_t k = 0; k < n; k++) {
        double *s = slot(i, vr[k], &tmp);
        if (!s || s == &tmp) return fail(i, "fmi3SetFloat64: not settable");
        *s = v[k];
    }
    return fmi3OK;
}

#define NO_TYPE(T, CT)                                                                         \
    fmi3Status fmi3Get##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, CT v[],     \
                          size_t nv)                                                           \
    {                                                                                          \
        (void)vr, (void)v, (void)nv;                                                           \
        return n ? fail(i, "no " #T " variables") : fmi3OK;                                    \
    }                                                                                          \
    fmi3Status fmi3Set##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n,             \
                          const CT v[], size_t nv)                                             \
    {                                                                                          \
        (void)vr, (void)v, (void)nv;                                                           \
        return n ? fail(i, "no " #T " variables") : fmi3OK;                                    \
    }
NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(Int32, fmi3Int32)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(Boolean, fmi3Boolean)
NO_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n, size_t s[],
                         fmi3Binary v[], size_t nv)
{
    (void)vr, (void)s, (void)v, (void)nv;
    return n ? fail(i, "no Binary variables") : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                         const size_t s[], const fmi3Binary v[], size_t nv)
{
    (void)vr, (void)s, (void)v, (void)nv;
    return n ? fail(i, "no Binary variables") : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Clock v[])
{
    (void)vr, (void)v;
    return n ? fail(i, "no clocks") : fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                        const fmi3Clock v[])
{
    (void)vr, (void)v;
    return n ? fail(i, "no clocks") : fmi3OK;
}

#define UNSUPPORTED(NAME, ...)                                                                 \
    fmi3Status NAME(__VA_ARGS__) { return fail(NULL, #NAME); }
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, fmi3Instance i, fmi3ValueReference v,
            size_t *n)
UNSUPPORTED(fmi3GetVariableDependencies, fmi3Instance i, fmi3ValueReference d, size_t a[],
            fmi3ValueReference b[], size_t c[], fmi3DependencyKind k[], size_t n)
UNSUPPORTED(fmi3GetFMUState, fmi3Instance i, fmi3FMUState *s)
UNSUPPORTED(fmi3SetFMUState, fmi3Instance i, fmi3FMUState s)
UNSUPPORTED(fmi3FreeFMUState, fmi3Instance i, fmi3FMUState *s)
UNSUPPORTED(fmi3SerializedFMUStateSize, fmi3Instance i, fmi3FMUState s, size_t *n)
UNSUPPORTED(fmi3SerializeFMUState, fmi3Instance i, fmi3FMUState s, fmi3Byte b[], size_t n)
UNSUPPORTED(fmi3DeserializeFMUState, fmi3Instance i, const fmi3Byte b[], size_t n,
            fmi3FMUState *s)
UNSUPPORTED(fmi3GetDirectionalDerivative, fmi3Instance i, const fmi3ValueReference u[],
            size_t nu, const fmi3ValueReference k[], size_t nk, const fmi3Float64 s[],
            size_t ns, fmi3Float64 r[], size_t nr)
UNSUPPORTED(fmi3GetAdjointDerivative, fmi3Instance i, const fmi3ValueReference u[],
            size_t nu, const fmi3ValueReference k[], size_t nk, const fmi3Float64 s[],
            size_t ns, fmi3Float64 r[], size_t nr)
UNSUPPORTED(fmi3EnterConfigurationMode, fmi3Instance i)
UNSUPPORTED(fmi3ExitConfigurationMode, fmi3Instance i)
UNSUPPORTED(fmi3GetIntervalDecimal, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            fmi3Float64 a[], fmi3IntervalQualifier q[])
UNSUPPORTED(fmi3GetIntervalFraction, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            fmi3UInt64 a[], fmi3UInt64 b[], fmi3IntervalQualifier q[])
UNSUPPORTED(fmi3GetShiftDecimal, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            fmi3Float64 a[])
UNSUPPORTED(fmi3GetShiftFraction, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            fmi3UInt64 a[], fmi3UInt64 b[])
UNSUPPORTED(fmi3SetIntervalDecimal, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            const fmi3Float64 a[])
UNSUPPORTED(fmi3SetIntervalFraction, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            const fmi3UInt64 a[], const fmi3UInt64 b[])
UNSUPPORTED(fmi3SetShiftDecimal, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            const fmi3Float64 a[])
UNSUPPORTED(fmi3SetShiftFraction, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            const fmi3UInt64 a[], const fmi3UInt64 b[])
UNSUPPORTED(fmi3EvaluateDiscreteStates, fmi3Instance i)
UNSUPPORTED(fmi3GetOutputDerivatives, fmi3Instance i, const fmi3ValueReference v[], size_t n,
            const fmi3Int32 o[], fmi3Float64 a[], size_t na)
UNSUPPORTED(fmi3ActivateModelPartition, fmi3Instance i, fmi3ValueReference c, fmi3Float64 t)

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *again, fmi3Boolean *term,
                                    fmi3Boolean *nominals, fmi3Boolean *values,
                                    fmi3Boolean *defined, fmi3Float64 *next)
{
    Inst *m = i;
    double before[NX] = {m->x[0], m->x[1]};
    event_update(m);
    *again = fmi3False, *term = fmi3False, *nominals = fmi3False;
    *values = before[0] != m->x[0] || before[1] != m->x[1];
    *defined = MODEL == 3;
    *next = MODEL == 3 ? m->next_event : 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance i)
{
    ((Inst *)i)->event_mode = 0;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance i, fmi3Boolean no_set, fmi3Boolean *enter,
                                       fmi3Boolean *term)
{
    (void)i, (void)no_set;
    *enter = fmi3False, *term = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance i, fmi3Float64 t)
{
    ((Inst *)i)->time = t;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance i, const fmi3Float64 x[], size_t n)
{
    if (n != NX) return fail(i, "fmi3SetContinuousStates: 2 states");
    memcpy(((Inst *)i)->x, x, sizeof(double) * NX);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n)
{
    if (n != NX) return fail(i, "fmi3GetContinuousStates: 2 states");
    memcpy(x, ((Inst *)i)->x, sizeof(double) * NX);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance i, fmi3Float64 dx[], size_t n)
{
    if (n != NX) return fail(i, "fmi3GetContinuousStateDerivatives: 2 states");
    derivatives(i, ((Inst *)i)->x, dx);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance i, fmi3Float64 z[], size_t n)
{
    if (n != NZ) return fail(i, "fmi3GetEventIndicators: wrong count");
    if (MODEL == 2 && n) z[0] = ((Inst *)i)->x[0];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n)
{
    (void)i;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance i, size_t *n)
{
    (void)i;
    *n = NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance i, size_t *n)
{
    (void)i;
    *n = NX;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance i) { (void)i; return fmi3OK; }

fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_set,
                      fmi3Boolean *event, fmi3Boolean *term, fmi3Boolean *early,
                      fmi3Float64 *last)
{
    (void)no_set;
    Inst *m = i;
    double end = t + h, dt = h / SUBSTEPS;
    m->time = t;
    for (int k = 0; k < SUBSTEPS; k++) {
        double t1 = k == SUBSTEPS - 1 ? end : t + (k + 1) * dt;
        if (MODEL == 3 && m->next_event < t1 - 1e-12) { /* a time event inside: stop there */
            rk4(m, m->x, m->next_event - m->time);
            m->time = m->next_event;
            event_update(m);
        }
        double x0[NX] = {m->x[0], m->x[1]};
        rk4(m, m->x, t1 - m->time);
        if (MODEL == 2 && m->x[0] < 0.0 && x0[0] > 0.0) { /* cut at the crossing */
            double frac = x0[0] / (x0[0] - m->x[0]);
            double tc = m->time + frac * (t1 - m->time);
            m->x[0] = x0[0], m->x[1] = x0[1];
            rk4(m, m->x, tc - m->time);
            m->x[0] = 0.0;
            event_update(m);
            m->x[1] = fabs(m->x[1]);
            rk4(m, m->x, t1 - tc);
        }
        m->time = t1;
        if (MODEL == 3 && fabs(m->next_event - t1) <= 1e-12)
            event_update(m);
    }
    *event = fmi3False, *term = fmi3False, *early = fmi3False, *last = end;
    return fmi3OK;
}
