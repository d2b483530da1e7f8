"""FMI 3.0 Model Exchange FMUs stepped like co-simulation slaves.

``FMU3MEInstance`` is the master's ``model_exchange.MEInstance`` (the same solvers, event
handling and input events) for an FMI 3.0 Model Exchange FMU, loaded through fmpy's
``FMU3Model``. The ME calls keep their FMI 2.0 names inside the master and go to their FMI
3.0 equivalents: ``fmi3SetTime``, ``fmi3Get/SetContinuousStates``,
``fmi3GetContinuousStateDerivatives``, ``fmi3GetEventIndicators``,
``fmi3GetNominalsOfContinuousStates``, ``fmi3EnterEventMode``,
``fmi3EnterContinuousTimeMode``; ``fmi3UpdateDiscreteStates`` fills the master's
``fmi2EventInfo`` (discreteStatesNeedUpdate is newDiscreteStatesNeeded) and
``fmi3CompletedIntegratorStep`` its C int flags. Values are got and set as for an FMI 3.0
co-simulation FMU (``fmi3.FMU3Instance``), and errors name the FMI 3.0 calls.
"""

import ctypes

from .fmi3 import FMU3Instance
from .fmu import fmpy_loader, host_imports_guarded
from .model_exchange import MEInstance

SAME = ("SetTime", "GetContinuousStates", "SetContinuousStates", "GetEventIndicators",
        "GetNominalsOfContinuousStates", "EnterEventMode", "EnterContinuousTimeMode")


class FMU3MEInstance(MEInstance, FMU3Instance):
    """One instantiated FMI 3.0 Model Exchange FMU (see the module docstring)."""

    def _load(self, unzipdir):
        from fmpy.fmi3 import FMU3Model

        return fmpy_loader(FMU3Model)(
            guid=self.model.guid, unzipDirectory=unzipdir,
            modelIdentifier=self.model.md.modelExchange.modelIdentifier,
            instanceName=self.instance_name)

    def instantiate(self):
        def log_message(env, status, category, message):
            self._log(status, category, message)

        try:
            with host_imports_guarded():
                self.fmu.instantiate(loggingOn=self.logging_on, logMessage=log_message)
        except Exception:
            exc = self.error("fmi2Instantiate", 3, None,
                             self.last_message() or "it returned NULL")
            self.state = "loaded"
            raise exc from None
        self.component = self.fmu.component
        self.state = "instantiated"

    def _call(self, name, *args):
        short = name[4:]
        if short in SAME:
            return self._call3(name, self._f["fmi3" + short], *args)
        if name == "fmi2GetDerivatives":
            return self._call3(name, self._f["fmi3GetContinuousStateDerivatives"], *args)
        if name == "fmi2NewDiscreteStates":
            component, info = args
            info = info._obj  # the master's fmi2EventInfo
            flags = [ctypes.c_bool() for _ in range(5)]
            next_time = ctypes.c_double()
            status = self._call3(name, self._f["fmi3UpdateDiscreteStates"], component,
                                 *(ctypes.byref(f) for f in flags), ctypes.byref(next_time))
            (info.newDiscreteStatesNeeded, info.terminateSimulation,
             info.nominalsOfContinuousStatesChanged, info.valuesOfContinuousStatesChanged,
             info.nextEventTimeDefined) = (int(f.value) for f in flags)
            info.nextEventTime = next_time.value
            return status
        if name == "fmi2CompletedIntegratorStep":
            component, no_set_prior, enter, terminate = args
            e, t = ctypes.c_bool(), ctypes.c_bool()
            status = self._call3(name, self._f["fmi3CompletedIntegratorStep"], component,
                                 bool(no_set_prior), ctypes.byref(e), ctypes.byref(t))
            enter._obj.value, terminate._obj.value = int(e.value), int(t.value)
            return status
        return super()._call(name, *args)
