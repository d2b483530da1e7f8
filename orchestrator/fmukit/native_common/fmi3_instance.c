/* The FMI 3.0 layer of the native FMUs: see fmi3_instance.h. Common and co-simulation
 * calls; the Model Exchange ones are in fmi3_me.c (the plant only). */
#include "fmi3_instance.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define M FI_MODEL

_Static_assert(sizeof(fmi3ValueReference) == sizeof(fmi2ValueReference),
               "FMI 3.0 and 2.0 value references differ in size");
_Static_assert(sizeof(fmi3Int32) == sizeof(fmi2Integer), "Int32 is not fmi2Integer");
_Static_assert(sizeof(fmi3Float64) == sizeof(fmi2Real), "Float64 is not fmi2Real");
_Static_assert((int)fmi3OK == (int)fmi2OK && (int)fmi3Warning == (int)fmi2Warning &&
               (int)fmi3Discard == (int)fmi2Discard && (int)fmi3Error == (int)fmi2Error &&
               (int)fmi3Fatal == (int)fmi2Fatal, "status codes differ");

#define TIME_VR ((fmi3ValueReference)M.n_vars)
#define IN(w) ((FiInstance *)(w)->c)
#define VR2(vr) ((const fmi2ValueReference *)(vr))

static fmi3Status st(fmi2Status s) { return (fmi3Status)s; }
static fmi2Status worse(fmi2Status a, fmi2Status b) { return a > b ? a : b; }

/* FMI 2.0 names in the FMI 2.0 layer's messages -> the FMI 3.0 ones (any other fmi2X is
 * fmi3X: fmi2DoStep, fmi2Error ...) */
static const char *const RENAMED[][2] = {
    {"GetReal", "GetFloat64"},          {"SetReal", "SetFloat64"},
    {"GetInteger", "GetInt32"},         {"SetInteger", "SetInt32"},
    {"SetupExperiment", "EnterInitializationMode"},
    {"GetFMUstate", "GetFMUState"},     {"SetFMUstate", "SetFMUState"},
    {"FreeFMUstate", "FreeFMUState"},   {"DeSerializeFMUstate", "DeserializeFMUState"},
    {"SerializedFMUstateSize", "SerializedFMUStateSize"},
    {"SerializeFMUstate", "SerializeFMUState"},
    {"NewDiscreteStates", "UpdateDiscreteStates"},
    {"GetDerivatives", "GetContinuousStateDerivatives"},
    {"CoSimulation", "InstantiateCoSimulation"}, {"ModelExchange", "InstantiateModelExchange"},
};

/* `text` with the FMI 2.0 function, status and type names as FMI 3.0 names them */
static void fmi3_names(const char *text, char *out, size_t size)
{
    size_t o = 0;
    while (*text && o + 1 < size) {
        if (strncmp(text, "fmi2", 4) != 0) {
            out[o++] = *text++;
            continue;
        }
        const char *rest = text + 4, *to = NULL;
        size_t n = 0;
        for (size_t i = 0; i < sizeof RENAMED / sizeof RENAMED[0]; i++) {
            size_t len = strlen(RENAMED[i][0]);
            if (strncmp(rest, RENAMED[i][0], len) == 0 && len > n &&
                !(rest[len] >= 'a' && rest[len] <= 'z') &&
                !(rest[len] >= 'A' && rest[len] <= 'Z')) {
                n = len;
                to = RENAMED[i][1];
            }
        }
        int k = snprintf(out + o, size - o, "fmi3%s", to ? to : "");
        o = k < 0 ? o : (o + (size_t)k < size ? o + (size_t)k : size - 1);
        text = rest + n;
    }
    out[o] = '\0';
}

/* the FMI 2.0 layer's logger: formats the message, names the FMI 3.0 calls and hands it to
 * the FMI 3.0 callback */
static void forward_log(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    (void)name;
    Fi3Instance *w = env;
    if (!w || !w->log)
        return;
    char text[FI_MSG], renamed[FI_MSG + 256];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    fmi3_names(text, renamed, sizeof renamed);
    w->log(w->env, (fmi3Status)status, category, renamed);
}

Fi3Instance *fi3_instantiate(fmi2Type type, fmi3String instanceName,
                             fmi3String instantiationToken, fmi3String resourcePath,
                             fmi3Boolean visible, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    Fi3Instance *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    w->env = env;
    w->log = log;
    w->model_exchange = type == fmi2ModelExchange;
    fmi2CallbackFunctions cb = {log ? forward_log : NULL, calloc, free, NULL, w};
    w->c = fmi2Instantiate(instanceName, type, instantiationToken, resourcePath, &cb,
                           visible ? fmi2True : fmi2False, loggingOn ? fmi2True : fmi2False);
    if (!w->c) {
        free(w);
        return NULL;
    }
    return w;
}

/* -- inquiry, creation, destruction ------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[])
{
    Fi3Instance *w = instance;
    return st(fmi2SetDebugLogging(w->c, loggingOn ? fmi2True : fmi2False, nCategories,
                                  categories));
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    /* no event mode (hasEventMode false), never returns early, no intermediate update */
    (void)eventModeUsed;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return fi3_instantiate(fmi2CoSimulation, instanceName, instantiationToken, resourcePath,
                           visible, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage) {
        char text[300];
        snprintf(text, sizeof text, "%s: %s is not a Scheduled Execution FMU (instance %s)",
                 M.who, M.model_identifier, instanceName ? instanceName : "");
        logMessage(instanceEnvironment, fmi3Fatal, "logStatusFatal", text);
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Fi3Instance *w = instance;
    if (!w)
        return;
    fmi2FreeInstance(w->c);
    free(w);
}

/* -- initialisation, events, termination, reset ------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Fi3Instance *w = instance;
    fmi2Status s = fmi2SetupExperiment(w->c, toleranceDefined ? fmi2True : fmi2False,
                                       tolerance, startTime,
                                       stopTimeDefined ? fmi2True : fmi2False, stopTime);
    return st(worse(s, fmi2EnterInitializationMode(w->c)));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return st(fmi2ExitInitializationMode(((Fi3Instance *)instance)->c));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    Fi3Instance *w = instance;
    if (w->enter_event_mode)
        return w->enter_event_mode(w->c);
    FI3_LOG(w, fmi2Error, "%s: fmi3EnterEventMode: a co-simulation instance of %s has no "
            "event mode (hasEventMode is false)", M.who, M.model_identifier);
    return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return st(fmi2Terminate(((Fi3Instance *)instance)->c));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return st(fmi2Reset(((Fi3Instance *)instance)->c));
}

/* -- getting and setting values ------------------------------------------------ */

static int count_ok(Fi3Instance *w, const char *call, size_t nvr, size_t nValues)
{
    if (nvr == nValues)
        return 1;
    FI3_LOG(w, fmi2Error, "%s: %s with %zu value references and %zu values: every variable "
            "of %s is a scalar", M.who, call, nvr, nValues, M.model_identifier);
    return 0;
}

static fmi3Status no_such_type(Fi3Instance *w, const char *call, const char *type,
                               const fmi3ValueReference vr[], size_t nvr)
{
    if (nvr == 0)
        return fmi3OK;
    FI3_LOG(w, fmi2Error, "%s: %s(vr %u): %s has no %s variable", M.who, call,
            (unsigned)vr[0], M.model_identifier, type);
    return fmi3Error;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3GetFloat64", nvr, nValues))
        return fmi3Error;
    fmi2Status s = fmi2OK;
    size_t i = 0;
    while (i < nvr) { /* runs of FMI 2.0 variables, and the independent variable */
        if (vr[i] == TIME_VR) {
            values[i++] = IN(w)->time;
            continue;
        }
        size_t j = i;
        while (j < nvr && vr[j] != TIME_VR)
            j++;
        s = worse(s, fmi2GetReal(w->c, VR2(vr + i), j - i, values + i));
        i = j;
    }
    return st(s);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3SetFloat64", nvr, nValues))
        return fmi3Error;
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] == TIME_VR) {
            FI3_LOG(w, fmi2Error, "%s: fmi3SetFloat64: the independent variable time (vr %u) "
                    "cannot be set", M.who, (unsigned)vr[i]);
            return fmi3Error;
        }
    return st(fmi2SetReal(w->c, VR2(vr), nvr, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3GetInt32", nvr, nValues))
        return fmi3Error;
    return st(fmi2GetInteger(w->c, VR2(vr), nvr, (fmi2Integer *)values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3SetInt32", nvr, nValues))
        return fmi3Error;
    return st(fmi2SetInteger(w->c, VR2(vr), nvr, (const fmi2Integer *)values));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3GetBoolean", nvr, nValues))
        return fmi3Error;
    fmi2Status s = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        fmi2Boolean b = fmi2False;
        s = worse(s, fmi2GetBoolean(w->c, VR2(vr + i), 1, &b));
        values[i] = b != fmi2False;
    }
    return st(s);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3SetBoolean", nvr, nValues))
        return fmi3Error;
    fmi2Status s = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        fmi2Boolean b = values[i] ? fmi2True : fmi2False;
        s = worse(s, fmi2SetBoolean(w->c, VR2(vr + i), 1, &b));
    }
    return st(s);
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3GetString", nvr, nValues))
        return fmi3Error;
    return st(fmi2GetString(w->c, VR2(vr), nvr, values));
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    Fi3Instance *w = instance;
    if (!count_ok(w, "fmi3SetString", nvr, nValues))
        return fmi3Error;
    return st(fmi2SetString(w->c, VR2(vr), nvr, values));
}

/* the types neither FMU has a variable of */
#define NO_TYPE(T, CT)                                                                      \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                          CT values[], size_t nValues)                                      \
    {                                                                                       \
        (void)values;                                                                       \
        (void)nValues;                                                                      \
        return no_such_type(instance, "fmi3Get" #T, #T, vr, nvr);                            \
    }                                                                                       \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                          const CT values[], size_t nValues)                                \
    {                                                                                       \
        (void)values;                                                                       \
        (void)nValues;                                                                      \
        return no_such_type(instance, "fmi3Set" #T, #T, vr, nvr);                            \
    }
NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(instance, "fmi3GetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(instance, "fmi3SetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return no_such_type(instance, "fmi3GetClock", "Clock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return no_such_type(instance, "fmi3SetClock", "Clock", vr, nvr);
}

/* -- what neither FMU provides -------------------------------------------------- */

static fmi3Status unsupported(fmi3Instance instance, const char *call, const char *why)
{
    FI3_LOG((Fi3Instance *)instance, fmi2Error, "%s: %s is not supported (%s)", M.who, call,
            why);
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies",
                       "providesPerElementDependencies is false");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies",
                       "providesPerElementDependencies is false");
}

#define NO_DERIVATIVE(NAME)                                                                  \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference unknowns[],              \
                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,     \
                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],       \
                    size_t nSensitivity)                                                     \
    {                                                                                        \
        (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed;            \
        (void)nSeed, (void)sensitivity, (void)nSensitivity;                                  \
        return unsupported(instance, #NAME, "the FMU provides no partial derivatives");      \
    }
NO_DERIVATIVE(fmi3GetDirectionalDerivative)
NO_DERIVATIVE(fmi3GetAdjointDerivative)

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3ExitConfigurationMode", "no structural parameters");
}

/* the clock calls: (name, the types of the arguments after the value references) */
#define NO_CLOCK1(NAME, T1)                                                                   \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T1 a)  \
    {                                                                                         \
        (void)vr, (void)nvr, (void)a;                                                         \
        return unsupported(instance, #NAME, "the FMU has no clocks");                         \
    }
#define NO_CLOCK2(NAME, T1, T2)                                                               \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T1 a,  \
                    T2 b)                                                                     \
    {                                                                                         \
        (void)vr, (void)nvr, (void)a, (void)b;                                                \
        return unsupported(instance, #NAME, "the FMU has no clocks");                         \
    }
#define NO_CLOCK3(NAME, T1, T2, T3)                                                           \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T1 a,  \
                    T2 b, T3 c)                                                               \
    {                                                                                         \
        (void)vr, (void)nvr, (void)a, (void)b, (void)c;                                       \
        return unsupported(instance, #NAME, "the FMU has no clocks");                         \
    }
NO_CLOCK2(fmi3GetIntervalDecimal, fmi3Float64 *, fmi3IntervalQualifier *)
NO_CLOCK3(fmi3GetIntervalFraction, fmi3UInt64 *, fmi3UInt64 *, fmi3IntervalQualifier *)
NO_CLOCK1(fmi3GetShiftDecimal, fmi3Float64 *)
NO_CLOCK2(fmi3GetShiftFraction, fmi3UInt64 *, fmi3UInt64 *)
NO_CLOCK1(fmi3SetIntervalDecimal, const fmi3Float64 *)
NO_CLOCK2(fmi3SetIntervalFraction, const fmi3UInt64 *, const fmi3UInt64 *)
NO_CLOCK1(fmi3SetShiftDecimal, const fmi3Float64 *)
NO_CLOCK2(fmi3SetShiftFraction, const fmi3UInt64 *, const fmi3UInt64 *)

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EvaluateDiscreteStates",
                       "providesEvaluateDiscreteStates is false");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                    fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    Fi3Instance *w = instance;
    if (!w->update_discrete_states)
        return unsupported(instance, "fmi3UpdateDiscreteStates",
                           "a co-simulation instance has no event mode");
    fmi2EventInfo info;
    fmi3Status s = w->update_discrete_states(w->c, &info);
    if (discreteStatesNeedUpdate)
        *discreteStatesNeedUpdate = info.newDiscreteStatesNeeded != fmi2False;
    if (terminateSimulation)
        *terminateSimulation = info.terminateSimulation != fmi2False;
    if (nominalsOfContinuousStatesChanged)
        *nominalsOfContinuousStatesChanged = info.nominalsOfContinuousStatesChanged != fmi2False;
    if (valuesOfContinuousStatesChanged)
        *valuesOfContinuousStatesChanged = info.valuesOfContinuousStatesChanged != fmi2False;
    if (nextEventTimeDefined)
        *nextEventTimeDefined = info.nextEventTimeDefined != fmi2False;
    if (nextEventTime)
        *nextEventTime = info.nextEventTime;
    return s;
}

/* -- FMU state -------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    return st(fmi2GetFMUstate(((Fi3Instance *)instance)->c, state));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state)
{
    return st(fmi2SetFMUstate(((Fi3Instance *)instance)->c, state));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    return st(fmi2FreeFMUstate(((Fi3Instance *)instance)->c, state));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size)
{
    return st(fmi2SerializedFMUstateSize(((Fi3Instance *)instance)->c, state, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state,
                                 fmi3Byte serializedState[], size_t size)
{
    return st(fmi2SerializeFMUstate(((Fi3Instance *)instance)->c, state,
                                    (fmi2Byte *)serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *state)
{
    return st(fmi2DeSerializeFMUstate(((Fi3Instance *)instance)->c,
                                      (const fmi2Byte *)serializedState, size, state));
}

/* -- co-simulation ------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterStepMode",
                       "hasEventMode is false: the instance is in step mode after "
                       "fmi3ExitInitializationMode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

/* fmi2DoStep; the step never ends early and never needs event handling; a step that
 * broke the instance (a non-finite output: it refuses until reset) asks to terminate */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Fi3Instance *w = instance;
    fmi2Status s = fmi2DoStep(w->c, currentCommunicationPoint, communicationStepSize,
                              noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    if (eventHandlingNeeded)
        *eventHandlingNeeded = false;
    if (earlyReturn)
        *earlyReturn = false;
    if (terminateSimulation)
        *terminateSimulation = IN(w)->broken != NULL;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = IN(w)->time;
    return st(s);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition",
                       "not a Scheduled Execution FMU");
}
