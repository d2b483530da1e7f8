/* The FMI 3.0 layer of the native FMUs (HapticControllerNative3, TableHumanPlantNative3):
 * every FMI 3.0 call is carried out by the FMI 2.0 instance layer (fmi2_instance.h) and the
 * model's FMI 2.0 functions compiled into the same library, so the FMI 3.0 FMU computes
 * exactly what its FMI 2.0 twin computes, with the same error model and messages.
 *
 * An fmi3Instance is an Fi3Instance: the FMI 2.0 instance it drives, the importer's
 * environment and log callback (the FMI 2.0 logger forwards to it), and for Model
 * Exchange the model's event-mode calls. Value references are the FMI 2.0 ones (they are
 * unique across types already); the independent variable `time` takes the next one,
 * FI_MODEL.n_vars. Integer is Int32, Real is Float64; the FMUs have no other types. The
 * library exports only the fmi3 symbols (a linker version script hides the fmi2 ones).
 */
#ifndef PHRI_FMI3_INSTANCE_H
#define PHRI_FMI3_INSTANCE_H

#include "fmi2_instance.h"
#include "fmi3Functions.h"

typedef struct {
    fmi2Component c; /* the FMI 2.0 instance (an FiInstance first) */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int model_exchange;
    /* Model Exchange only (fmi3_me.c), NULL for co-simulation */
    fmi3Status (*enter_event_mode)(fmi2Component c);
    fmi3Status (*update_discrete_states)(fmi2Component c, fmi2EventInfo *info);
} Fi3Instance;

/* a new instance of `type` (fmi2CoSimulation, fmi2ModelExchange), or NULL (logged) */
Fi3Instance *fi3_instantiate(fmi2Type type, fmi3String instanceName,
                             fmi3String instantiationToken, fmi3String resourcePath,
                             fmi3Boolean visible, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback log);
/* log through the FMI 2.0 instance's logger, as the FMI 2.0 layer does */
#define FI3_LOG(w, status, ...) fi_log((FiInstance *)(w)->c, (status), __VA_ARGS__)

#endif
