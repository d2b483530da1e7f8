/* The FMUs of tests/foreign_fmus.py: small models that behave the way FMUs exported by
   other tools do. One model per build; every build exports every FMI 2.0 function of
   both interfaces (what the modelDescription declares decides which are used).

   -DMODEL_COUNTER  Co-Simulation. Inputs u (Real, start 1), n (Integer), sw (Boolean); outputs
                    x (x += u h per step, u as set at the step's start), F = force.f = 2 u
                    (one value reference), count (steps done), m = n, swo = sw.
                    -DRESET_LEAKS: fmi2Reset leaves x and count as they are.
   -DMODEL_SWITCH   Model Exchange. x' = u while mode = 0, x' = -2 u once mode = 1; the
                    state event z = 0.55 - x (mode 0) switches mode when x reaches 0.55.
                    Input u (Real, start 1), d (Integer); outputs x, mode, yd = d.
                    -DSILENT_EVENT_INFO: fmi2NewDiscreteStates never writes fmi2EventInfo
                    (as some exporters' FMUs do). -DNEEDS_FOREVER: it always asks for
                    another round (newDiscreteStatesNeeded), returning fmi2OK.
                    -DSTRICT_MODES: a discrete input set in Continuous-Time Mode is an
                    fmi2Error (refused(), below), as the FMI 2.0 state machine has it;
                    so is any input (u or d) set before fmi2EnterInitializationMode
                    (refused_instantiated()), as the Reference FMUs' early Feedthrough
                    refuses its discrete input there.
   -DRECORD_TOLERANCE (either model): outputs tol and tol_defined, the relative tolerance
                    fmi2SetupExperiment was given (-1 and 0 when toleranceDefined is false).
   -DNO_REAL_GETTER (either model): fmi2GetReal is fmi2Error, also for no value references,
                    as an FMU without Real variables from the Reference FMUs' early sources
                    (Stair) has it. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#if defined(MODEL_COUNTER) && defined(RECORD_TOLERANCE)
enum { U, X, F, TOL, NR };
enum { N, COUNT, M, TOL_DEFINED, NI };
#elif defined(MODEL_COUNTER)
enum { U, X, F, NR };
enum { N, COUNT, M, NI };
#elif defined(MODEL_SWITCH) && defined(RECORD_TOLERANCE)
enum { X, DX, MODE, U, TOL, NR };
enum { D, YD, TOL_DEFINED, NI };
#elif defined(MODEL_SWITCH)
enum { X, DX, MODE, U, NR };
enum { D, YD, NI };
#endif
#if defined(MODEL_COUNTER)
enum { SW, SWO, NB };
#define NX 0
#define NZ 0
static const double RSTART[NR] = {1.0, 0.0, 0.0};
#elif defined(MODEL_SWITCH)
enum { NB = 1 };
#define NX 1
#define NZ 1
static const double RSTART[NR] = {0.0, 1.0, 0.0, 1.0};
#else
#error "define MODEL_COUNTER or MODEL_SWITCH"
#endif

enum { INSTANTIATED, INITIALIZATION, EVENT_MODE, CONTINUOUS_TIME };

typedef struct {
    double r[NR];
    int i[NI];
    int b[NB];
    double t;
    int state;  /* the FMI 2.0 Model Exchange state: INSTANTIATED ... CONTINUOUS_TIME */
    const fmi2CallbackFunctions* cb;
    char name[64];
} Inst;

/* -DSTRICT_MODES: fmi2SetInteger and fmi2SetBoolean (the discrete inputs) return fmi2Error
   in Continuous-Time Mode, which the FMI 2.0 state machine forbids (a discrete input may be
   set in Initialization Mode and Event Mode only). */
static int refused(Inst* m, const char* call) {
#if defined(STRICT_MODES)
    if (m->state == CONTINUOUS_TIME) {
        if (m->cb && m->cb->logger)
            m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Error, "logStatusError",
                          "%s of a discrete input in Continuous-Time Mode", call);
        return 1;
    }
#endif
    (void)m; (void)call;
    return 0;
}

/* -DSTRICT_MODES: an input set in the state Instantiated (before
   fmi2EnterInitializationMode) is an fmi2Error: FMI 2.0's table of the calls allowed per
   state lets a master set there only variables with initial exact or approx, which an input
   does not have; Initialization Mode is where it sets an input first. kind: 0 Real,
   1 Integer, 2 Boolean. */
static int is_input(int kind, fmi2ValueReference vr) {
#if defined(MODEL_SWITCH)
    return (kind == 0 && vr == U) || (kind == 1 && vr == D);
#else
    return (kind == 0 && vr == U) || (kind == 1 && vr == N) || (kind == 2 && vr == SW);
#endif
}

static int refused_instantiated(Inst* m, int kind, const fmi2ValueReference vr[], size_t n,
                                const char* call) {
#if defined(STRICT_MODES)
    if (m->state != INSTANTIATED) return 0;
    for (size_t k = 0; k < n; k++) {
        if (!is_input(kind, vr[k])) continue;
        if (m->cb && m->cb->logger)
            m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Error, "logStatusError",
                          "%s of an input before fmi2EnterInitializationMode", call);
        return 1;
    }
#endif
    (void)m; (void)kind; (void)vr; (void)n; (void)call; (void)is_input;
    return 0;
}

static void reset(Inst* m) {
    memcpy(m->r, RSTART, sizeof RSTART);
    memset(m->i, 0, sizeof m->i);
    memset(m->b, 0, sizeof m->b);
    m->t = 0.0;
    m->state = INSTANTIATED;
}

static void update(Inst* m) {  /* the variables computed from the others */
    double* r = m->r;
#if defined(MODEL_COUNTER)
    r[F] = 2.0 * r[U];
    m->i[M] = m->i[N];
    m->b[SWO] = m->b[SW];
#else
    r[DX] = r[MODE] == 0.0 ? r[U] : -2.0 * r[U];
    m->i[YD] = m->i[D];
#endif
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean vis, fmi2Boolean log) {
    Inst* m = (Inst*)calloc(1, sizeof(Inst));
    reset(m);
    m->cb = cb;
    strncpy(m->name, name ? name : "", sizeof m->name - 1);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) {
    Inst* m = (Inst*)c;
    m->t = t0;
#if defined(RECORD_TOLERANCE)  /* outputs tol (-1 when not defined) and tol_defined */
    m->r[TOL] = td ? tol : -1.0;
    m->i[TOL_DEFINED] = td ? 1 : 0;
#endif
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Inst*)c)->state = INITIALIZATION; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    update((Inst*)c); ((Inst*)c)->state = EVENT_MODE; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Inst* m = (Inst*)c;
#if defined(RESET_LEAKS)
    double x = m->r[X];
    int count = m->i[COUNT];
    reset(m);
    m->r[X] = x;
    m->i[COUNT] = count;
#else
    reset(m);
#endif
    return fmi2OK;
}

#if defined(NO_REAL_GETTER)
#define NO_REAL_GET 1
#else
#define NO_REAL_GET 0
#endif
#define GETSET(NAME, CTYPE, ARR, N, DISCRETE, KIND)                                                \
fmi2Status fmi2Get##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, CTYPE v[]) { \
    Inst* m = (Inst*)c; update(m);                                                         \
    if (KIND == 0 && NO_REAL_GET) return fmi2Error;                                        \
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N) return fmi2Error; v[k] = m->ARR[vr[k]]; } \
    return fmi2OK; }                                                                       \
fmi2Status fmi2Set##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, const CTYPE v[]) { \
    Inst* m = (Inst*)c;                                                                    \
    if (DISCRETE && n && refused(m, "fmi2Set" #NAME)) return fmi2Error;                  \
    if (refused_instantiated(m, KIND, vr, n, "fmi2Set" #NAME)) return fmi2Error;          \
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N) return fmi2Error; m->ARR[vr[k]] = v[k]; } \
    return fmi2OK; }
GETSET(Real, fmi2Real, r, NR, 0, 0)
GETSET(Integer, fmi2Integer, i, NI, 1, 1)
GETSET(Boolean, fmi2Boolean, b, NB, 1, 2)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
    const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real df[]) { return fmi2Error; }

/* Co-Simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean np) {
    Inst* m = (Inst*)c;
#if defined(MODEL_COUNTER)
    m->r[X] += m->r[U] * h;
    m->i[COUNT] += 1;
#endif
    m->t = t + h;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* v) { return fmi2Error; }

/* Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) { ((Inst*)c)->state = EVENT_MODE; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
    Inst* m = (Inst*)c;
#if defined(MODEL_SWITCH)
    if (m->r[MODE] == 0.0 && m->r[X] >= 0.55 - 1e-9) m->r[MODE] = 1.0;
#endif
    update(m);
#if defined(NEEDS_FOREVER)
    memset(info, 0, sizeof *info);
    info->newDiscreteStatesNeeded = fmi2True;  /* a defect: the iteration never ends */
#elif !defined(SILENT_EVENT_INFO)
    memset(info, 0, sizeof *info);
#else
    (void)info;  /* never written: the caller's struct keeps whatever it held */
#endif
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ((Inst*)c)->state = CONTINUOUS_TIME; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean nsp, fmi2Boolean* enter,
                                       fmi2Boolean* terminate) {
    *enter = fmi2False; *terminate = fmi2False; return fmi2OK; }
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Inst*)c)->t = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    if (nx != NX) return fmi2Error;
#if NX
    ((Inst*)c)->r[X] = x[0];
#endif
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Inst* m = (Inst*)c;
    if (nx != NX) return fmi2Error;
    update(m);
#if NX
    dx[0] = m->r[DX];
#endif
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    if (nz != NZ) return fmi2Error;
#if NZ
    Inst* m = (Inst*)c;
    z[0] = m->r[MODE] == 0.0 ? 0.55 - m->r[X] : -1.0;
#endif
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    if (nx != NX) return fmi2Error;
#if NX
    x[0] = ((Inst*)c)->r[X];
#endif
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return fmi2OK;
}
