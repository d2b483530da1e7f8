/* The FMI 3.0 Model Exchange calls of a native FMU that is co-simulation only (the
 * controller): instantiation refuses, the rest refuse (no instance can reach them). They
 * exist because importers such as fmpy look up every FMI 3.0 function when they load. */
#include <stdio.h>

#include "fmi3_instance.h"

#define M FI_MODEL

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage) {
        char text[300];
        snprintf(text, sizeof text, "%s: %s is a co-simulation FMU only (instance %s)", M.who,
                 M.model_identifier, instanceName ? instanceName : "");
        logMessage(instanceEnvironment, fmi3Fatal, "logStatusFatal", text);
    }
    return NULL;
}

static fmi3Status not_me(fmi3Instance instance, const char *call)
{
    FI3_LOG((Fi3Instance *)instance, fmi2Error, "%s: %s: %s is a co-simulation FMU only",
            M.who, call, M.model_identifier);
    return fmi3Error;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return not_me(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return not_me(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return not_me(instance, "fmi3SetTime");
}

#define NO_ARRAY(NAME, CONST)                                                               \
    fmi3Status NAME(fmi3Instance instance, CONST fmi3Float64 values[], size_t n)            \
    {                                                                                       \
        (void)values;                                                                       \
        (void)n;                                                                            \
        return not_me(instance, #NAME);                                                     \
    }
NO_ARRAY(fmi3SetContinuousStates, const)
NO_ARRAY(fmi3GetContinuousStateDerivatives, )
NO_ARRAY(fmi3GetEventIndicators, )
NO_ARRAY(fmi3GetContinuousStates, )
NO_ARRAY(fmi3GetNominalsOfContinuousStates, )

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n)
{
    (void)n;
    return not_me(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n)
{
    (void)n;
    return not_me(instance, "fmi3GetNumberOfContinuousStates");
}
