/* Model Exchange test FMUs of tests/me_fmus.py (FMI 2.0 ME only), one model per build:
   -DMODEL_BOUNCE  bouncing ball: h' = v, v' = -g; state event z = h, v := -e v on impact
   -DMODEL_PULSE   x' = rate; rate = 1, then -1 from the time event t = t_switch; a step
                   event (fmi2CompletedIntegratorStep) latches passed = 1 once x > 0.2
   -DMODEL_MASS    x' = v, v' = (F - d v) / m with input F (no direct feedthrough)
   -DMODEL_COS     a time-dependent right-hand side: x1' = cos t, x2' = cos t - x2
                   (x1 = sin t, x2 = (cos t + sin t + e^-t) / 2 from x1 = 0, x2 = 1); state
                   event z = x1 - 1/2, the time of the last crossing latched in t_event
                   and the crossings counted in n_events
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
#else
#error "define MODEL_BOUNCE, MODEL_PULSE, MODEL_MASS or MODEL_COS"
#endif

typedef struct {
    double r[NR];
    double t;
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
#else
    (void)m; (void)z;
#endif
}

/* one round of the event iteration; fills the event info */
static void event_update(Inst* m, fmi2EventInfo* info) {
    double* r = m->r;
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
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) { ((Inst*)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { derivatives((Inst*)c); return fmi2OK; }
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
fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
    event_update((Inst*)c, info); return fmi2OK; }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean nsp, fmi2Boolean* enter,
                                       fmi2Boolean* terminate) {
    Inst* m = (Inst*)c;
    *terminate = fmi2False;
#if defined(MODEL_PULSE)
    *enter = m->r[X] > 0.2 && m->r[PASSED] == 0.0;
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
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}
