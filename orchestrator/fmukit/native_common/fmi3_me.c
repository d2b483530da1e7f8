/* The FMI 3.0 Model Exchange calls of a native FMU that is also FMI 2.0 Model Exchange
 * (the plant): each one is the model's FMI 2.0 call (see fmi3_instance.h). The numbers of
 * continuous states and event indicators come from the generated phri_fmi3_generated.h
 * (counted in the FMI 3.0 modelDescription.xml the builder writes). */
#include "fmi3_instance.h"
#include "phri_fmi3_generated.h"

static fmi3Status st(fmi2Status s) { return (fmi3Status)s; }
#define C(instance) (((Fi3Instance *)(instance))->c)

static fmi3Status enter_event_mode(fmi2Component c) { return st(fmi2EnterEventMode(c)); }

static fmi3Status update_discrete_states(fmi2Component c, fmi2EventInfo *info)
{
    return st(fmi2NewDiscreteStates(c, info));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    Fi3Instance *w = fi3_instantiate(fmi2ModelExchange, instanceName, instantiationToken,
                                     resourcePath, visible, loggingOn, instanceEnvironment,
                                     logMessage);
    if (w) {
        w->enter_event_mode = enter_event_mode;
        w->update_discrete_states = update_discrete_states;
    }
    return w;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return st(fmi2EnterContinuousTimeMode(C(instance)));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    fmi2Boolean event = fmi2False, terminate = fmi2False;
    fmi2Status s = fmi2CompletedIntegratorStep(
        C(instance), noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False, &event,
        &terminate);
    if (enterEventMode)
        *enterEventMode = event != fmi2False;
    if (terminateSimulation)
        *terminateSimulation = terminate != fmi2False;
    return st(s);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    return st(fmi2SetTime(C(instance), time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx)
{
    return st(fmi2SetContinuousStates(C(instance), x, nx));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx)
{
    return st(fmi2GetDerivatives(C(instance), dx, nx));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz)
{
    return st(fmi2GetEventIndicators(C(instance), z, nz));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx)
{
    return st(fmi2GetContinuousStates(C(instance), x, nx));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nx)
{
    return st(fmi2GetNominalsOfContinuousStates(C(instance), nominals, nx));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n)
{
    (void)instance;
    *n = FI3_N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n)
{
    (void)instance;
    *n = FI3_N_CONTINUOUS_STATES;
    return fmi3OK;
}
