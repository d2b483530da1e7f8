/* The fault controller FMU of tests/security_fmus.py: FMI 2.0 co-simulation, a stand-in
   for the controller of the default system (inputs v_meas, F_r_meas; output F_r_cmd =
   gain * v_meas, held over the step) that injects the fault chosen by its parameters
   from its fault_step-th fmi2DoStep on:

     fault 1  fmi2DoStep returns fmi2Error (after logging why)
     fault 2  F_r_cmd becomes NaN (the step itself reports fmi2OK)
     fault 4  fmi2DoStep sleeps sleep_s seconds in C (no Python signal can interrupt it)
     fault 5  fmi2DoStep writes through a null pointer (SIGSEGV)

   -DFAULT_DEFAULT=K makes K the fault an instance starts with (default 0: none), for a
   run that sets no parameter.

   fmi2Instantiate refuses a GUID other than GUID below, as a generated FMU does. */
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include "fmi2Functions.h"

#ifndef FAULT_DEFAULT
#define FAULT_DEFAULT 0
#endif

#define GUID "{5ec0f1a7-0000-4000-8000-00000000fa17}"

enum { VR_GAIN, VR_SLEEP, VR_V, VR_F, VR_CMD, VR_FAULT, VR_FAULT_STEP, VR_VI, VR_IFC };

typedef struct {
    const fmi2CallbackFunctions* cb;
    char name[128];
    double gain, sleep_s, v, f, cmd;
    int fault, fault_step, steps, vi, ifc;
} Inst;

static volatile uintptr_t nowhere = 0;

static void logmsg(Inst* m, fmi2Status s, const char* msg) {
    if (m->cb && m->cb->logger)
        m->cb->logger(m->cb->componentEnvironment, m->name, s, "logStatusError", msg);
}

static void reset(Inst* m) {
    m->gain = 20.0; m->sleep_s = 3600.0; m->v = m->f = m->cmd = 0.0;
    m->fault = FAULT_DEFAULT; m->fault_step = 1; m->steps = 0; m->vi = m->ifc = 1;
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions* cb, fmi2Boolean vis, fmi2Boolean log) {
    Inst* m = (Inst*)calloc(1, sizeof(Inst));
    m->cb = cb;
    strncpy(m->name, name ? name : "fault", sizeof m->name - 1);
    if (!guid || strcmp(guid, GUID) != 0) {
        char buf[256];
        snprintf(buf, sizeof buf, "fault: GUID mismatch: modelDescription.xml says %s, this "
                 "binary was built for %s", guid ? guid : "(null)", GUID);
        logmsg(m, fmi2Error, buf);
        free(m);
        return NULL;
    }
    reset(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset((Inst*)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst* m = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_GAIN: v[i] = m->gain; break;
        case VR_SLEEP: v[i] = m->sleep_s; break;
        case VR_V: v[i] = m->v; break;
        case VR_F: v[i] = m->f; break;
        case VR_CMD: v[i] = m->cmd; break;
        default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst* m = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_GAIN: m->gain = v[i]; break;
        case VR_SLEEP: m->sleep_s = v[i]; break;
        case VR_V: m->v = v[i]; break;
        case VR_F: m->f = v[i]; break;
        default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Inst* m = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_FAULT) v[i] = m->fault;
        else if (vr[i] == VR_FAULT_STEP) v[i] = m->fault_step;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Inst* m = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_FAULT) m->fault = v[i];
        else if (vr[i] == VR_FAULT_STEP) m->fault_step = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Inst* m = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_VI) v[i] = m->vi;
        else if (vr[i] == VR_IFC) v[i] = m->ifc;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Inst* m = (Inst*)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_VI) m->vi = v[i];
        else if (vr[i] == VR_IFC) m->ifc = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
    const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real df[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nsp) {
    Inst* m = (Inst*)c;
    m->steps++;
    if (m->fault && m->steps >= m->fault_step) {
        char buf[256];
        switch (m->fault) {
        case 1:
            snprintf(buf, sizeof buf, "fault: injected fmi2Error at step %d (t = %g)", m->steps, t);
            logmsg(m, fmi2Error, buf);
            return fmi2Error;
        case 2:
            m->cmd = NAN;
            return fmi2OK;
        case 4: {
            struct timespec ts = {(time_t)m->sleep_s,
                                  (long)((m->sleep_s - (time_t)m->sleep_s) * 1e9)};
            while (nanosleep(&ts, &ts) != 0) {}
            break;
        }
        case 5:
            *(volatile int*)nowhere = 1;
            break;
        }
    }
    m->cmd = m->gain * m->v;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* v) { return fmi2Error; }
