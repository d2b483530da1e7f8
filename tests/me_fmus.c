/* Model Exchange test FMUs of tests/me_fmus.py (FMI 2.0 ME only), one model per build:
   -DMODEL_BOUNCE  bouncing ball: h' = v, v' = -g; state event z = h, v := -e v on impact
   -DMODEL_PULSE   x' = rate; rate = 1, then -1 from the time event t = t_switch; a step
                   event (fmi2CompletedIntegratorStep) latches passed = 1 once x > 0.2
   -DMODEL_MASS    x' = v, v' = (F - d v) / m with input F (no direct feedthrough)
   -DMODEL_COS     a time-dependent right-hand side: x1' = cos t, x2' = cos t - x2
                   (x1 = sin t, x2 = (cos t + sin t + e^-t) / 2 from x1 = 0, x2 = 1); state
                   event z = x1 - 1/2, the time of the last crossing latched in t_event
                   and the crossings counted in n_events
   -DMODEL_PROBE   the event machinery, each behaviour set by a parameter: x' = u (input u);
                   a state event z = x - z_at; time events at t_first, t_first + dt_event,
                   ... (t_first < 0: none; dt_event = 0: one), handled only in an Event
                   Mode the master entered (one at t_first = the start time is due at once);
                   a step event once x >= step_at; terminateSimulation from the event
                   iteration once t >= t_term, from fmi2CompletedIntegratorStep once
                   t >= t_term_step; every event iteration needs `rounds` extra rounds;
                   silent != 0: fmi2NewDiscreteStates never writes fmi2EventInfo; the
                   nominal of x is `nominal`; fmi2GetDerivatives logs and returns fmi2Error
                   once t >= t_fail. A discrete input d, refused (fmi2Error) in
                   Continuous-Time Mode as FMI 2.0 requires; d_ev: d at the last event.
                   Counted: n_calls (fmi2NewDiscreteStates), n_time, n_state (t_state:
                   the last), n_completed (fmi2CompletedIntegratorStep)
   All Reals live in r[], addressed by value reference. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#if defined(MODEL_BOUNCE)
enum { H, DH, V, DV, G, E, NR };
#define NX 2
#define NZ 1
static const int STATE[NX] = {H, V}, DER[NX] = {DH, DV};
static const double START[NR] = {1.0, 0.0, 0.0, -9.81, 9.81, 0.7};
#elif defined(MODEL_PULSE)
enum { X, DX, RATE, TSW, PASSED, NR };
#define NX 1
#define NZ 0
static const int STATE[NX] = {X}, DER[NX] = {DX};
static const double START[NR] = {0.0, 1.0, 1.0, 0.37, 0.0};
#elif defined(MODEL_MASS)
enum { X, DX, V, DV, F, M, D, NR };
#define NX 2
#define NZ 0
static const int STATE[NX] = {X, V}, DER[NX] = {DX, DV};
static const double START[NR] = {1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.5};
#elif defined(MODEL_COS)
enum { X1, DX1, X2, DX2, TEV, NEV, SIDE, NR };  /* SIDE: the sign of z at the last event */
#define NX 2
#define NZ 1
static const int STATE[NX] = {X1, X2}, DER[NX] = {DX1, DX2};
static const double START[NR] = {0.0, 1.0, 1.0, 0.0, -1.0, 0.0, -1.0};
#elif defined(MODEL_PROBE)
enum { X, DX, U, Z_AT, T_FIRST, DT_EVENT, T_TERM, T_TERM_STEP, ROUNDS, SILENT, STEP_AT,
       N_CALLS, N_TIME, N_STATE, T_STATE, N_COMPLETED, STEP_DONE,
       PENDING, SIDE, EVMODE, T_NEXT, D, D_EV, NOMINAL, T_FAIL, CTMODE, NR };
#define NX 1
#define NZ 1
static const int STATE[NX] = {X}, DER[NX] = {DX};
static const double START[NR] = {0.0, 1.0, 1.0, 1e9, -1.0, 0.0, 1e9, 1e9, 0.0, 0.0, 1e9,
                                 0.0, 0.0, 0.0, -1.0, 0.0, 0.0,
                                 0.0, -1.0, 0.0, -1.0, 0.0, -1.0, 1.0, 1e9, 0.0};
#else
#error "define MODEL_BOUNCE, MODEL_PULSE, MODEL_MASS, MODEL_COS or MODEL_PROBE"
#endif

typedef struct {
    double r[NR];
    double t;
    const fmi2CallbackFunctions* cb;  /* the probe logs through it when logging is on */
    int log;
    char name[64];  /* its instance name, which it logs under (the master files by it) */
} Inst;

static void derivatives(Inst* m) {
    double* r = m->r;
#if defined(MODEL_BOUNCE)
    r[DH] = r[V];
    r[DV] = -r[G];
#elif defined(MODEL_PULSE)
    r[DX] = r[RATE];
#elif defined(MODEL_COS)
    r[DX1] = cos(m->t);
    r[DX2] = cos(m->t) - r[X2];
#elif defined(MODEL_PROBE)
    r[DX] = r[U];
#else
    r[DX] = r[V];
    r[DV] = (r[F] - r[D] * r[V]) / r[M];
#endif
}

static void indicators(Inst* m, double z[]) {
#if defined(MODEL_BOUNCE)
    z[0] = m->r[H];
#elif defined(MODEL_COS)
    z[0] = m->r[X1] - 0.5;
#elif defined(MODEL_PROBE)
    z[0] = m->r[X] - m->r[Z_AT];
#else
    (void)m; (void)z;
#endif
}

/* one round of the event iteration; fills the event info */
static void event_update(Inst* m, fmi2EventInfo* info) {
    double* r = m->r;
#if defined(MODEL_PROBE)
    int needed = r[PENDING] > 0.0, terminate = m->t >= r[T_TERM] - 1e-12;
    r[N_CALLS] += 1.0;
    if (needed) r[PENDING] -= 1.0;
    if (r[EVMODE] != 0.0 && r[T_NEXT] >= 0.0 && m->t >= r[T_NEXT] - 1e-12) {
        r[N_TIME] += 1.0;
        r[T_NEXT] = r[DT_EVENT] > 0.0 ? r[T_FIRST] + r[N_TIME] * r[DT_EVENT] : -1.0;
    }
    double side = r[X] - r[Z_AT] > 0.0 ? 1.0 : -1.0;
    if (side != r[SIDE]) {
        r[SIDE] = side;
        r[T_STATE] = m->t;
        r[N_STATE] += 1.0;
    }
    if (r[X] >= r[STEP_AT]) r[STEP_DONE] = 1.0;
    r[D_EV] = r[D];
    derivatives(m);
    if (r[SILENT] != 0.0) return;  /* the caller's struct keeps whatever it held */
    memset(info, 0, sizeof *info);
    info->newDiscreteStatesNeeded = needed;
    info->terminateSimulation = terminate;
    if (r[T_NEXT] >= 0.0) {
        info->nextEventTimeDefined = fmi2True;
        info->nextEventTime = r[T_NEXT];
    }
    return;
#endif
    memset(info, 0, sizeof *info);
#if defined(MODEL_BOUNCE)
    if (r[H] <= 0.0 && r[V] < 0.0) {
        r[V] = -r[E] * r[V];
        info->valuesOfContinuousStatesChanged = fmi2True;
    }
#elif defined(MODEL_PULSE)
    if (m->t >= r[TSW] - 1e-12) r[RATE] = -1.0;
    if (r[X] > 0.2) r[PASSED] = 1.0;
    if (m->t < r[TSW] - 1e-12) {
        info->nextEventTimeDefined = fmi2True;
        info->nextEventTime = r[TSW];
    }
#elif defined(MODEL_COS)
    double side = r[X1] - 0.5 > 0.0 ? 1.0 : -1.0;
    if (side != r[SIDE]) {
        r[SIDE] = side;
        r[TEV] = m->t;
        r[NEV] += 1.0;
    }
#endif
    derivatives(m);
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean vis, fmi2Boolean log) {
    if (type != fmi2ModelExchange) return NULL;
    Inst* m = (Inst*)calloc(1, sizeof(Inst));
    memcpy(m->r, START, sizeof START);
    m->cb = cb;
    m->log = log;
    strncpy(m->name, name ? name : "", sizeof m->name - 1);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) { ((Inst*)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst* m = (Inst*)c;
#if defined(MODEL_PROBE)  /* the parameters are set: the first time event, the side of z */
    m->r[T_NEXT] = m->r[T_FIRST];
    m->r[PENDING] = m->r[ROUNDS];
    m->r[SIDE] = m->r[X] - m->r[Z_AT] > 0.0 ? 1.0 : -1.0;
#endif
    derivatives(m);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Inst* m = (Inst*)c; memcpy(m->r, START, sizeof START); m->t = 0; return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst* m = (Inst*)c;
    derivatives(m);
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NR) return fmi2Error; v[i] = m->r[vr[i]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst* m = (Inst*)c;
#if defined(MODEL_PROBE)
    for (size_t i = 0; i < n; i++) if (vr[i] == D && m->r[CTMODE] != 0.0) return fmi2Error;
#endif
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NR) return fmi2Error; m->r[vr[i]] = v[i]; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
    const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real df[]) { return fmi2Error; }

/* Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
#if defined(MODEL_PROBE)
    ((Inst*)c)->r[EVMODE] = 1.0;
    ((Inst*)c)->r[CTMODE] = 0.0;
    ((Inst*)c)->r[PENDING] = ((Inst*)c)->r[ROUNDS];
#endif
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
    event_update((Inst*)c, info); return fmi2OK; }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
#if defined(MODEL_PROBE)
    ((Inst*)c)->r[EVMODE] = 0.0;
    ((Inst*)c)->r[CTMODE] = 1.0;
#endif
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean nsp, fmi2Boolean* enter,
                                       fmi2Boolean* terminate) {
    Inst* m = (Inst*)c;
    *terminate = fmi2False;
#if defined(MODEL_PULSE)
    *enter = m->r[X] > 0.2 && m->r[PASSED] == 0.0;
#elif defined(MODEL_PROBE)
    m->r[N_COMPLETED] += 1.0;
    *terminate = m->t >= m->r[T_TERM_STEP] - 1e-12;
    *enter = m->r[X] >= m->r[STEP_AT] && m->r[STEP_DONE] == 0.0;
#else
    (void)m;
    *enter = fmi2False;
#endif
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Inst*)c)->t = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Inst* m = (Inst*)c;
    if (nx != NX) return fmi2Error;
    for (size_t i = 0; i < nx; i++) m->r[STATE[i]] = x[i];
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Inst* m = (Inst*)c;
    if (nx != NX) return fmi2Error;
#if defined(MODEL_PROBE)
    if (m->t >= m->r[T_FAIL]) {
        if (m->log && m->cb && m->cb->logger)
            m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Error, "error",
                          "probe: the derivatives fail from t_fail on");
        return fmi2Error;
    }
#endif
    derivatives(m);
    for (size_t i = 0; i < nx; i++) dx[i] = m->r[DER[i]];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    if (nz != NZ) return fmi2Error;
    indicators((Inst*)c, z);
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Inst* m = (Inst*)c;
    if (nx != NX) return fmi2Error;
    for (size_t i = 0; i < nx; i++) x[i] = m->r[STATE[i]];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
#if defined(MODEL_PROBE)
    for (size_t i = 0; i < nx; i++) x[i] = ((Inst*)c)->r[NOMINAL];
#else
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
#endif
    return fmi2OK;
}
