"""FMI 3.0 Co-Simulation FMUs stepped by the master beside FMI 2.0 ones.

``FMU3Instance`` is an ``fmu.FMUInstance`` for an FMI 3.0 Co-Simulation FMU: loaded through
fmpy's ``FMU3Slave`` (its ctypes functions, as for FMI 2.0), instantiated with
``eventModeUsed`` and ``earlyReturnAllowed`` false, so ``fmi3DoStep`` steps over the whole
communication step. The master sees the FMI 2.0 calls it knows: ``raw("fmi2GetReal")`` is
``fmi3GetFloat64`` with ``nValues = nValueReferences``, ``raw("fmi2GetInteger")``
``fmi3GetInt32``, ``raw("fmi2GetBoolean")`` ``fmi3GetBoolean`` through a byte buffer (FMI 3.0
Booleans are C ``bool``), ``raw("fmi2DoStep")`` ``fmi3DoStep``. The variables' types are the
FMI 2.0 classes (``fmi3_types``). An FMU that sets ``terminateSimulation`` in fmi3DoStep
stops the run as a refused step does (status fmi3Discard), an ``eventHandlingNeeded`` or
``earlyReturn`` the FMU was not allowed to ask for is refused too. Errors name the FMI 3.0
call and status (``fmi3DoStep``, ``fmi3Discard``).

Such an instance runs in the master's Python step loop, not the compiled one
(``steploop.c`` calls FMI 2.0 functions): the same calls, a few microseconds more per step.
"""

import ctypes

from .fmi3_types import is_fmi3
from .fmu import FMUInstance, fmpy_loader, host_imports_guarded

STATUS3 = ("fmi3OK", "fmi3Warning", "fmi3Discard", "fmi3Error", "fmi3Fatal")
# the master's FMI 2.0 names -> the FMI 3.0 calls that do the same
CALLS = {"fmi2GetReal": "fmi3GetFloat64", "fmi2GetInteger": "fmi3GetInt32",
         "fmi2GetBoolean": "fmi3GetBoolean", "fmi2GetString": "fmi3GetString",
         "fmi2SetReal": "fmi3SetFloat64", "fmi2SetInteger": "fmi3SetInt32",
         "fmi2SetBoolean": "fmi3SetBoolean", "fmi2SetString": "fmi3SetString",
         "fmi2DoStep": "fmi3DoStep", "fmi2Instantiate": "fmi3InstantiateCoSimulation",
         "fmi2SetupExperiment": "fmi3EnterInitializationMode",
         "fmi2EnterInitializationMode": "fmi3EnterInitializationMode",
         "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
         "fmi2Terminate": "fmi3Terminate", "fmi2Reset": "fmi3Reset",
         "fmi2FreeInstance": "fmi3FreeInstance",
         # Model Exchange (fmi3_me.py)
         "fmi2SetTime": "fmi3SetTime", "fmi2GetContinuousStates": "fmi3GetContinuousStates",
         "fmi2SetContinuousStates": "fmi3SetContinuousStates",
         "fmi2GetDerivatives": "fmi3GetContinuousStateDerivatives",
         "fmi2GetEventIndicators": "fmi3GetEventIndicators",
         "fmi2GetNominalsOfContinuousStates": "fmi3GetNominalsOfContinuousStates",
         "fmi2EnterEventMode": "fmi3EnterEventMode",
         "fmi2EnterContinuousTimeMode": "fmi3EnterContinuousTimeMode",
         "fmi2NewDiscreteStates": "fmi3UpdateDiscreteStates",
         "fmi2CompletedIntegratorStep": "fmi3CompletedIntegratorStep"}
DISCARD = 2


class FMU3Instance(FMUInstance):
    """One instantiated FMI 3.0 co-simulation FMU (see the module docstring)."""

    def _load(self, unzipdir):
        from fmpy.fmi3 import FMU3Slave

        return fmpy_loader(FMU3Slave)(
            guid=self.model.guid, unzipDirectory=unzipdir,
            modelIdentifier=self.model.md.coSimulation.modelIdentifier,
            instanceName=self.instance_name)

    # -- the master's FMI 2.0 view -------------------------------------------------------

    def _wrap_values(self, name):
        f = self._f[name]

        def call(ptr, vrs, n, buf):
            return f(ptr, vrs, n, buf, n)

        return call

    def _wrap_boolean(self, name, setter):
        f = self._f[name]

        def call(ptr, vrs, n, buf):  # buf: the master's C int buffer
            tmp = (ctypes.c_bool * n)(*(bool(buf[i]) for i in range(n))) if setter \
                else (ctypes.c_bool * n)()
            status = f(ptr, vrs, n, tmp, n)
            if not setter:
                for i in range(n):
                    buf[i] = 1 if tmp[i] else 0
            return status

        return call

    def _wrap_do_step(self):
        f = self._f["fmi3DoStep"]
        event, terminate = ctypes.c_bool(), ctypes.c_bool()
        early, last = ctypes.c_bool(), ctypes.c_double()
        refs = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early),
                ctypes.byref(last))

        def do_step(ptr, t, h, no_set_prior=1):
            status = f(ptr, t, h, bool(no_set_prior), *refs)
            if status <= 1 and (terminate.value or event.value or early.value):
                what = ("asked to terminate the simulation" if terminate.value
                        else "asked for event handling, though instantiated with "
                             "eventModeUsed false" if event.value
                        else f"returned early at t = {last.value!r} s, though instantiated "
                             "with earlyReturnAllowed false")
                self.messages.append((DISCARD, f"fmi3DoStep(t = {t!r}, h = {h!r}) {what}"))
                return DISCARD
            return status

        return do_step

    def raw(self, name):
        """The FMI 2.0 call ``name`` as this FMI 3.0 FMU carries it out (same signature)."""
        wrapped = self._raw.get(name)
        if wrapped is None:
            fmi3 = CALLS.get(name, name)
            if name == "fmi2DoStep":
                wrapped = self._wrap_do_step()
            elif name in ("fmi2GetBoolean", "fmi2SetBoolean"):
                wrapped = self._wrap_boolean(fmi3, name == "fmi2SetBoolean")
            elif name.startswith(("fmi2Get", "fmi2Set")) and fmi3 != name:
                wrapped = self._wrap_values(fmi3)
            else:
                wrapped = self._f[fmi3]
            self._raw[name] = wrapped
        return wrapped

    @property
    def _raw(self):
        cache = self.__dict__.get("_raw_cache")
        if cache is None:
            cache = self.__dict__["_raw_cache"] = {}
        return cache

    # -- errors: named as FMI 3.0 names them ------------------------------------------------

    def error(self, call, status, time=None, detail=None):
        exc = super().error(call, status, time, detail)
        label = STATUS3[status] if 0 <= status < len(STATUS3) else f"status {status}"
        text = str(exc).replace(call, CALLS.get(call, call), 1)
        text = text.replace(exc.status, label, 1).replace("(fmi2Discard:", "(fmi3Discard:")
        exc.args = (text,)
        exc.call = CALLS.get(call, call)
        exc.status = label
        return exc

    # -- life cycle ----------------------------------------------------------------------------

    def instantiate(self):
        def log_message(env, status, category, message):
            self._log(status, category, message)

        try:
            with host_imports_guarded():
                self.fmu.instantiate(loggingOn=self.logging_on, eventModeUsed=False,
                                     earlyReturnAllowed=False, logMessage=log_message)
        except Exception:
            exc = self.error("fmi2Instantiate", 3, None,
                             self.last_message() or "it returned NULL")
            self.state = "loaded"
            raise exc from None
        self.component = self.fmu.component
        self.state = "instantiated"

    def set_values(self, values):
        """Set {name: value} (already coerced) with one call per type."""
        groups = {}
        for name, value in values.items():
            var = self.model.variables[name]
            groups.setdefault(var.type, []).append((var.valueReference, value))
        for type_, items in groups.items():
            n = len(items)
            vrs = (ctypes.c_uint * n)(*(vr for vr, _ in items))
            if type_ == "Real":
                buf = (ctypes.c_double * n)(*(v for _, v in items))
            elif type_ == "Integer":
                buf = (ctypes.c_int32 * n)(*(v for _, v in items))
            elif type_ == "Boolean":
                buf = (ctypes.c_bool * n)(*(bool(v) for _, v in items))
            elif type_ == "String":
                buf = (ctypes.c_char_p * n)(*(str(v).encode("utf-8") for _, v in items))
            else:
                continue  # pre-flight refuses bindings of the types the engine does not take
            name = {"Real": "fmi2SetReal", "Integer": "fmi2SetInteger",
                    "Boolean": "fmi2SetBoolean", "String": "fmi2SetString"}[type_]
            self._call3(name, self._f[CALLS[name]], self.component, vrs, n, buf, n)

    def _call3(self, name, f, *args):
        status = f(*args)
        if status > 1:
            raise self.error(name, status, self.time)
        return status

    def setup(self, start, stop=None, tolerance=None):
        self.time = start
        self._experiment = (start, stop, tolerance)

    def enter_initialization(self):
        start, stop, tol = getattr(self, "_experiment", (0.0, None, None))
        self._call3("fmi2EnterInitializationMode", self._f["fmi3EnterInitializationMode"],
                    self.component, tol is not None, 0.0 if tol is None else float(tol),
                    start, stop is not None, 0.0 if stop is None else stop)

    def exit_initialization(self):
        self._call3("fmi2ExitInitializationMode", self._f["fmi3ExitInitializationMode"],
                    self.component)

    def do_step(self, t, h):
        self.time = t
        status = self.raw("fmi2DoStep")(self.component, t, h, 1)
        if status > 1:
            raise self.error("fmi2DoStep", status, t)

    def close(self):
        """Terminate and free, as far as the instance's state allows; never raises."""
        if self.state == "instantiated":
            try:
                status = self._f["fmi3Terminate"](self.component)
                if status > 1:
                    self.logger.warning("fmi3Terminate returned %s", STATUS3[min(status, 4)])
                    if status >= 4:
                        self.state = "fatal"
            except Exception as exc:  # pragma: no cover
                self.logger.warning("fmi3Terminate failed: %s", exc)
            if self.state == "instantiated":
                self.state = "error"  # free below
        super().close()


def instance_class(model):
    """The co-simulation instance class of ``model``: FMU3Instance for FMI 3.0."""
    return FMU3Instance if is_fmi3(model) else FMUInstance
