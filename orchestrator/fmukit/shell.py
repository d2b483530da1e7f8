"""The FMI shell shared by the two pythonfmu slaves (stdlib, pythonfmu and the unit parser).

``phri-cosim build`` copies this file into each FMU's ``resources/`` under a name
unique to that FMU and build (``phri_haptic_controller_shell_<digest>``,
``phri_table_plant_shell_<digest>``, see ``orchestrator/fmukit/build.py``), so two
FMUs, or two builds of one, never share a module in one process; the unit parser
``orchestrator/engine/units.py`` goes beside it (``..._units_<digest>``). A slave
subclasses ``CoreSlave`` and says only which core it wraps; this class maps the
FMI variables onto that core object and keeps every Python exception inside the
FMU.

Inside an FMU this module uses the ``pythonfmu`` package shipped beside it in
``resources/`` (``_own_pythonfmu``): the one already imported in the process only
if it is the same release, else its own copy (the modules a slave uses, shared by
our FMUs shipping that release), loaded without registering it as ``pythonfmu`` in
``sys.modules``, so the FMU neither runs another release's pythonfmu nor leaves its
copy to shadow the host's. After each instantiation the
FMU's ``resources/`` is moved to the end of ``sys.path`` (``_demote_resources``).

What pythonfmu 0.7.0 lets a Python slave return, measured on its linux64 binary:

- a callback that returns normally gives fmi2OK, whatever it logged;
- ``do_step`` returning False gives fmi2Discard;
- an exception gives fmi2Fatal, and the binary then releases the Python instance
  twice (once in its error handler, once in fmi2FreeInstance): a process that
  does this a few hundred times crashes.

There is no way to return fmi2Error from Python through pythonfmu's binary. So no
callback here raises; instead the status a call should have is kept in
``requested_status`` and read by the FMU's loader shim (``orchestrator/fmukit/shim``)
through fmi2GetInteger of the reserved value reference ``STATUS_VR`` (declared in no
modelDescription.xml) after fmi2EnterInitializationMode, fmi2ExitInitializationMode
and any fmi2DoStep that returned fmi2Discard; the shim returns fmi2Error when asked.
Without the shim (an FMU built on a machine without a C compiler) those calls
return fmi2OK and fmi2Discard as pythonfmu allows.

- A problem found while entering or leaving initialisation (a parameter the
  core refuses, a pending rejected value, an internal failure) is logged with
  status fmi2Error and the call returns fmi2Error.
- A communication step this FMU cannot take (h not finite and > 0, or, for the
  controller, h neither a multiple nor a fraction of Ts) is logged with status
  fmi2Error and fmi2DoStep returns fmi2Error: a host stops and says so.
- A rejected value (an input that is NaN or infinite, a fixed parameter changed
  after initialisation, a bad FMU state) is logged at once through the FMI logger
  with status fmi2Error, naming the variable and the value, is not applied, and
  is kept as a pending error: every other fmi2DoStep then returns fmi2Discard,
  repeating the message, until a valid value is set for that variable, a good FMU
  state is restored or the instance is reset (fmi2Reset creates a fresh Python
  instance). Outputs keep their last finite values, so they are never NaN.

The binary forwards log messages only when the FMU was instantiated with
loggingOn=true (or after fmi2SetDebugLogging(true)).
"""

import datetime
import functools
import importlib
import json
import math
import operator
import os
import re
import sys
from xml.etree.ElementTree import Element, SubElement


def _shipped_version(package_dir):
    """The __version__ written in a pythonfmu package folder's _version.py, or None."""
    try:
        with open(os.path.join(package_dir, "_version.py"), encoding="utf-8") as fh:
            match = re.search(r"__version__\s*=\s*[\"']([^\"']+)[\"']", fh.read())
    except OSError:
        return None
    return match.group(1) if match else None


def _is_pythonfmu(name):
    return name == "pythonfmu" or name.startswith("pythonfmu.")


# what a slave uses of pythonfmu: its package's names, from these of its modules
_PYTHONFMU_PARTS = {"_version": ("__version__",),
                    "enums": ("Fmi2Causality", "Fmi2Initial", "Fmi2Variability"),
                    "variables": ("Boolean", "Integer", "Real", "String"),
                    "default_experiment": ("DefaultExperiment",),
                    "fmi2slave": ("Fmi2Slave",)}
_SHARED_PYTHONFMU = "_phri_cosim_shipped_pythonfmu_"  # + release: sys.modules key


def _own_pythonfmu(resources):
    """pythonfmu for this FMU: the ``pythonfmu/`` shipped in ``resources``.

    The process's ``pythonfmu`` is used when it is the same release (say the
    builder's own, while ``phri-cosim build`` instantiates the slave). Otherwise
    the shipped copy is imported and then taken out of ``sys.modules`` again (the
    modules stay alive through this module), restoring whatever was there: the
    host keeps its own pythonfmu, and an FMU shipping another release gets its own.
    Only the modules a slave uses are imported (pythonfmu's ``__init__`` would import
    its builder too: argparse, inspect, minidom, ...), and the copy is kept under
    ``_phri_cosim_shipped_pythonfmu_<release>`` in ``sys.modules``, a name no import
    statement reaches, so the next of our FMUs shipping that release reuses it.
    """
    shipped = _shipped_version(os.path.join(resources, "pythonfmu"))
    loaded = sys.modules.get("pythonfmu")
    if shipped is None or (loaded is not None and getattr(loaded, "__version__", None) == shipped):
        import pythonfmu

        return pythonfmu
    key = _SHARED_PYTHONFMU + shipped
    if key in sys.modules:
        return sys.modules[key]
    import importlib.machinery
    import types

    folder = os.path.join(resources, "pythonfmu")
    package = types.ModuleType("pythonfmu")
    package.__file__ = os.path.join(folder, "__init__.py")
    package.__path__ = [folder]
    package.__package__ = "pythonfmu"
    package.__spec__ = importlib.machinery.ModuleSpec("pythonfmu", None, is_package=True)
    package.__spec__.submodule_search_locations = [folder]
    saved = {name: sys.modules.pop(name) for name in list(sys.modules) if _is_pythonfmu(name)}
    sys.modules["pythonfmu"] = package
    try:
        for module, names in _PYTHONFMU_PARTS.items():
            imported = importlib.import_module(f"pythonfmu.{module}")
            for name in names:
                setattr(package, name, getattr(imported, name))
    finally:
        for name in [name for name in sys.modules if _is_pythonfmu(name)]:
            del sys.modules[name]
        sys.modules.update(saved)
    sys.modules[key] = package
    return package


if __package__:  # in the host, as orchestrator.fmukit.shell
    import pythonfmu as _pythonfmu
else:  # inside an FMU (or its build): a top-level module in resources/
    _pythonfmu = _own_pythonfmu(os.path.dirname(os.path.abspath(__file__)))

Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability = (
    _pythonfmu.Boolean, _pythonfmu.DefaultExperiment, _pythonfmu.Fmi2Causality,
    _pythonfmu.Fmi2Slave, _pythonfmu.Fmi2Variability)
Integer, Real, String = _pythonfmu.Integer, _pythonfmu.Real, _pythonfmu.String
Fmi2Status = _pythonfmu.enums.Fmi2Status
PYTHONFMU_FILE = _pythonfmu.__file__  # where this FMU's pythonfmu came from

if __package__:  # in the host, as orchestrator.fmukit.shell
    from ..engine.units import base_unit_attributes
else:  # inside an FMU: phri-cosim build copies engine/units.py beside this file
    base_unit_attributes = importlib.import_module(
        __name__.replace("_shell_", "_units_")).base_unit_attributes

_isfinite = math.isfinite
_DISCARD, _ERROR = int(Fmi2Status.discard), int(Fmi2Status.error)
_isclose = math.isclose

STATE_FORMAT = "phri-cosim-fmu-state-1"
STEP_SIZE = 0.01  # s; DefaultExperiment stepSize of both FMUs
TIME_TOL = 1e-9  # relative tolerance on communication times and step ratios
INT32_MAX = 2**31 - 1
# reserved value reference (in no modelDescription.xml): fmi2GetInteger of it alone
# answers the status the last initialisation call or refused fmi2DoStep asks for
STATUS_VR = INT32_MAX
CAPABILITIES = {
    "canHandleVariableCommunicationStepSize": True,
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
}

class StepRefused(Exception):
    """A communication step this FMU does not take (not an internal failure)."""


class UnitReal(Real):
    """A pythonfmu Real with a unit, and a start value written to round-trip exactly."""

    def __init__(self, name, unit, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        real = node.find("Real")
        real.set("unit", self.unit)
        if self.start is not None:
            real.set("start", repr(float(self.start)))
        return node


def _now_utc():
    """Build time as UTC, honouring SOURCE_DATE_EPOCH for reproducible builds."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None and epoch.isdigit():
        return datetime.datetime.fromtimestamp(int(epoch), datetime.UTC)
    return datetime.datetime.now(datetime.UTC)


def _demote_resources(resources):
    """Keep one copy of ``resources`` in sys.path, at the end.

    pythonfmu's fmi2Instantiate prepends the FMU's resources/ to sys.path each
    time, before it imports the slave; a host that instantiates thousands of times
    would otherwise carry thousands of entries, and the folder (perhaps deleted
    since, or another build's) would come before the host's own packages for every
    later import. Once the slave is imported the FMU needs it no more; one copy is
    kept, last, because pythonfmu's builder removes the entry it added.
    """
    if resources and resources in sys.path:
        sys.path[:] = [p for p in sys.path if p != resources]
        sys.path.append(resources)


class CoreSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave around one pure-Python core object.

    A subclass sets ``parameters`` (a core's PARAMETERS table: name -> (default,
    unit, rule, description)), ``inputs`` ((name, unit, description, start), ...),
    ``outputs`` ((name, unit, description), ..., in the order of the core's output
    tuple), ``output_variability``, ``role`` and ``input_errors`` (the core's
    exceptions for inputs it refuses before changing anything: fmi2DoStep then
    returns fmi2Discard with their message), and implements ``make_core``,
    ``core_outputs``, ``advance`` and ``default_stop_time``.
    """

    role = "component"
    parameters = {}
    inputs = ()
    outputs = ()
    output_variability = Fmi2Variability.continuous
    input_errors = ()  # the core's exceptions for inputs it refuses, raised before any change
    author = "phri-cosim"
    license = "MIT"

    # -- what a subclass provides ------------------------------------------------

    def make_core(self, values, t0):
        """A new core for these parameter values, reset at start time t0 (may raise)."""
        raise NotImplementedError

    def core_outputs(self, core):
        """The core's current outputs, a tuple in the order of ``outputs``."""
        raise NotImplementedError

    def advance(self, core, t, h, inputs):
        """Advance the core over [t, t+h] with the inputs held; return its outputs."""
        raise NotImplementedError

    def default_stop_time(self):
        raise NotImplementedError

    def packaged(self, package, *parts):
        """A path in this instance's own copy of ``package`` in its resources/ (the
        staged core inside the FMU), so that it never reads another extraction's
        files; None for a ``package`` of None (in the host) or without resources."""
        if package is None or not self.resources:
            return None
        return os.path.join(self.resources, package, *parts)

    # -- construction ------------------------------------------------------------

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = self.model_identifier
        self._values = {name: spec[0] for name, spec in self.parameters.items()}
        self._inputs = {name: float(start) for name, _, _, start in self.inputs}
        self._out = tuple(0.0 for _ in self.outputs)
        self._t0 = 0.0
        self._time = 0.0
        self._initialized = False
        self._dirty = True
        self._core = None
        self._errors = {}  # variable -> message; any entry makes fmi2DoStep refuse
        self._broken = None  # message of an internal failure: refuse until reset
        self.requested_status = int(Fmi2Status.ok)  # read by the loader shim (STATUS_VR)
        self._out_index = {}  # output value reference -> index in self._out (fast get_real)
        self._input_name = {}  # input value reference -> name (fast set_real)
        self._out_getters = {}  # tuple of output value references -> getter (fast get_real)
        try:
            _demote_resources(self.resources)
            self._register()
            self._index_variables()
            self._ensure_core()
        except Exception as exc:  # never let an exception reach the binary
            self._fail("fmi2Instantiate", exc)

    def _register(self):
        for name, (_, unit, rule, description) in self.parameters.items():
            common = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                          description=description,
                          getter=functools.partial(self._get_parameter, name),
                          setter=functools.partial(self._set_parameter, name))
            if rule == "bool":
                self.register_variable(Boolean(name, **common))
            elif rule == "seed":
                self.register_variable(Integer(name, **common))
            elif rule in ("scenario", "choice"):  # "choice": one of named options
                self.register_variable(String(name, **common))
            else:
                self.register_variable(UnitReal(name, unit or "1", **common))
        for name, unit, description, _ in self.inputs:
            self.register_variable(UnitReal(
                name, unit, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                description=description, getter=functools.partial(self._get_input, name),
                setter=functools.partial(self._set_input, name)))
        for index, (name, unit, description) in enumerate(self.outputs):
            self.register_variable(UnitReal(
                name, unit, causality=Fmi2Causality.output, variability=self.output_variability,
                description=description, getter=functools.partial(self._get_output, index),
                setter=functools.partial(self._set_output, name)))

    def _index_variables(self):
        """Value-reference tables of the per-step fast paths (get_real, set_real)."""
        outputs = {name: index for index, (name, _, _) in enumerate(self.outputs)}
        inputs = {name for name, _, _, _ in self.inputs}
        for vr, var in self.vars.items():
            if not isinstance(var, Real):
                continue
            if var.causality == Fmi2Causality.output and var.name in outputs:
                self._out_index[vr] = outputs[var.name]
            elif var.causality == Fmi2Causality.input and var.name in inputs:
                self._input_name[vr] = var.name

    # -- errors and logging ------------------------------------------------------

    def _log(self, message, status=Fmi2Status.error):
        # the FMI logger takes a printf format: a bare '%' would read missing arguments
        self.log(message.replace("%", "%%"), status)

    def _error(self, key, message):
        """Reject a value: log it now and refuse to step until ``key`` is set validly."""
        self._errors[key] = message
        self._log(message)

    def _fail(self, call, exc):
        """An unexpected exception: log it with its traceback, refuse to step until reset."""
        import traceback  # here: an FMU's instantiation would pay for it (4 ms) otherwise

        self._broken = f"internal error in {call}: {type(exc).__name__}: {exc}"
        detail = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)).strip()
        self._log(f"{self.role}: {self._broken}\n{detail}", Fmi2Status.error)

    def _refusal(self):
        if self._broken is not None:
            return self._broken + "; reset or free the instance"
        if self._errors:
            return "; ".join(self._errors.values())
        return None

    # -- parameters, inputs and the core -----------------------------------------

    def _get_parameter(self, name):
        return self._values[name]

    def _get_input(self, name):
        return self._inputs[name]

    def _get_output(self, index):
        return self._out[index]

    def _set_output(self, name, value):
        self._error(name, f"{self.role} output {name!r} cannot be set (got {value!r})")

    def _set_parameter(self, name, value):
        if self._initialized and value != self._values[name]:
            self._error(name, f"{self.role} parameter {name!r} is fixed after initialisation: got "
                              f"{value!r}, keeps {self._values[name]!r}; set it before "
                              "fmi2ExitInitializationMode, or reset the instance")
            return
        self._errors.pop(name, None)
        if value != self._values[name]:  # always true for NaN: the core then refuses it
            self._values[name] = value
            self._dirty = True

    def _set_input(self, name, value):
        if not math.isfinite(value):
            self._error(name, f"{self.role} input {name!r} must be finite, got {value!r}; "
                              f"it keeps {self._inputs[name]!r} and fmi2DoStep refuses until "
                              "a finite value is set")
            return
        self._errors.pop(name, None)
        self._inputs[name] = float(value)

    def _ensure_core(self):
        """(Re)build the core after a parameter change; a refused value is kept as an error."""
        if not self._dirty:
            return
        self._dirty = False
        try:
            core = self.make_core(dict(self._values), self._t0)
        except ValueError as exc:  # the cores' parameter and scenario errors are ValueErrors
            self._error("parameters", f"{self.role} parameters refused: {exc}")
            return
        except Exception as exc:  # e.g. a Riccati iteration that does not converge
            self._error("parameters", f"{self.role} parameters refused: the core cannot be "
                                      f"built with them: {type(exc).__name__}: {exc}")
            return
        self._errors.pop("parameters", None)
        self._core = core
        self._out = tuple(float(v) for v in self.core_outputs(core))
        self._time = self._t0

    # -- FMI callbacks: every one catches everything -----------------------------

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            if not math.isfinite(start_time):
                self._error("startTime",
                            f"{self.role}: start time must be finite, got {start_time!r}")
                return
            self._errors.pop("startTime", None)
            if start_time != self._t0:
                self._t0 = float(start_time)
                self._dirty = True
        except Exception as exc:
            self._fail("fmi2SetupExperiment", exc)

    def _initialisation_status(self, call, done):
        """fmi2Error (logged, and asked of the shim) if anything is pending after ``call``."""
        problem = self._refusal()
        if problem:
            self._log(f"{self.role}: {call} returns fmi2Error: {problem}; fix the value and "
                      f"{done}, or reset the instance")
            self.requested_status = int(Fmi2Status.error)
        else:
            self.requested_status = int(Fmi2Status.ok)

    def enter_initialization_mode(self):
        try:
            self._ensure_core()
            self._initialisation_status("fmi2EnterInitializationMode", "initialise again")
        except Exception as exc:
            self._fail("fmi2EnterInitializationMode", exc)
            self.requested_status = int(Fmi2Status.error)

    def exit_initialization_mode(self):
        try:
            self._ensure_core()
            self._initialized = True
            self._initialisation_status("fmi2ExitInitializationMode",
                                        "set it before fmi2DoStep (which refuses until then)")
        except Exception as exc:
            self._fail("fmi2ExitInitializationMode", exc)
            self.requested_status = int(Fmi2Status.error)

    def terminate(self):
        pass

    def do_step(self, current_time, step_size):
        # the hot path: the same checks in the same order as before, each done once
        try:
            if self._dirty:
                self._ensure_core()
            problem = None
            status = _DISCARD  # what a refusal returns, unless the step is impossible
            if self._broken is not None or self._errors:
                problem = self._refusal()
            elif not (_isfinite(step_size) and step_size > 0.0):
                problem = f"communication step must be finite and > 0, got {step_size!r}"
                status = _ERROR
            elif not _isclose(current_time, self._time, rel_tol=TIME_TOL, abs_tol=TIME_TOL):
                problem = (f"communication point t = {current_time!r} s does not continue from "
                           f"{self._time!r} s, where this instance is (restore an FMU state to "
                           "go back)")
            else:
                try:
                    out = tuple(map(float, self.advance(
                        self._core, current_time, step_size, self._inputs)))
                except StepRefused as exc:  # a step this FMU never takes: the host must stop
                    problem = str(exc)
                    status = _ERROR
                except self.input_errors as exc:
                    problem = str(exc)
            if problem is not None:
                self.requested_status = status
                self._log(f"{self.role}: fmi2DoStep(t = {current_time!r}, h = {step_size!r}) "
                          f"refused: {problem}")
                return False
            if not all(map(_isfinite, out)):
                names = [name for name, _, _ in self.outputs]
                bad = [f"{name} = {value!r}" for name, value in zip(names, out, strict=True)
                       if not _isfinite(value)]
                self._broken = (f"non-finite output after the step from t = {current_time!r} s: "
                                f"{', '.join(bad)}; outputs keep their last finite values")
                self.requested_status = int(Fmi2Status.discard)
                self._log(f"{self.role}: {self._broken}")
                return False
            self._out = out
            self._time = current_time + step_size
            return True
        except Exception as exc:
            self._fail(f"fmi2DoStep(t = {current_time!r}, h = {step_size!r})", exc)
            self.requested_status = int(Fmi2Status.discard)
            return False

    def _get(self, vrs, kind, default, convert):
        try:
            self._ensure_core()
        except Exception as exc:
            self._fail(f"fmi2Get{kind.__name__}", exc)
        values = []
        for vr in vrs:
            try:
                var = self.vars[vr]
                if not isinstance(var, kind):
                    raise TypeError(f"variable {var.name!r} is not of type {kind.__name__}")
                values.append(convert(var.getter()))
            except Exception as exc:
                self._log(f"{self.role}: fmi2Get{kind.__name__} of value reference {vr!r} "
                          f"failed: {exc}; returned {default!r}")
                values.append(default)
        return values

    def _set(self, vrs, values, kind):
        for vr, value in zip(vrs, values, strict=False):
            try:
                var = self.vars[vr]
                if not isinstance(var, kind):
                    raise TypeError(f"variable {var.name!r} is not of type {kind.__name__}")
                var.setter(value)
            except Exception as exc:
                self._error(f"vr {vr}", f"{self.role}: fmi2Set{kind.__name__} of value reference "
                                        f"{vr!r} to {value!r} failed: {exc}")

    def get_real(self, vrs):
        # fast path: outputs only, core up to date (what a master reads every step, with
        # the same value references every time: one itemgetter per list of them)
        if not self._dirty:
            key = tuple(vrs)
            getter = self._out_getters.get(key)
            if getter is None:
                getter = self._out_getter(key)
            if getter is not None:
                return getter(self._out)
        return self._get(vrs, Real, 0.0, float)

    def _out_getter(self, key):
        """A function returning the outputs at value references ``key`` as a list, or None
        when one of them is not an output (then the checked path answers)."""
        try:
            indices = [self._out_index[vr] for vr in key]
        except (KeyError, TypeError):
            return None
        if len(indices) == 1:
            (i,) = indices
            getter = lambda out: [out[i]]  # noqa: E731
        elif indices:
            pick = operator.itemgetter(*indices)
            getter = lambda out: list(pick(out))  # noqa: E731
        else:
            getter = lambda out: []  # noqa: E731
        if len(self._out_getters) >= 64:
            self._out_getters.clear()
        self._out_getters[key] = getter
        return getter

    def get_integer(self, vrs):
        if len(vrs) == 1 and vrs[0] == STATUS_VR:  # the loader shim asks (see the docstring)
            return [self.requested_status]
        return self._get(vrs, Integer, 0, int)

    def get_boolean(self, vrs):
        return self._get(vrs, Boolean, False, bool)

    def get_string(self, vrs):
        return self._get(vrs, String, "", str)

    def set_real(self, vrs, values):
        # fast path: finite float inputs (what a master writes every step); anything else
        # goes through the checked setters, which log and keep the error
        names, inputs, errors = self._input_name, self._inputs, self._errors
        for vr, value in zip(vrs, values, strict=False):
            name = names.get(vr) if type(vr) is int else None
            if name is not None and type(value) is float and _isfinite(value):
                if errors:
                    errors.pop(name, None)
                inputs[name] = value
            else:
                self._set((vr,), (value,), Real)

    def set_integer(self, vrs, values):
        self._set(vrs, values, Integer)

    def set_boolean(self, vrs, values):
        self._set(vrs, values, Boolean)

    def set_string(self, vrs, values):
        self._set(vrs, values, String)

    # -- FMU state: the whole core state, not only the registered variables ------

    def _get_fmu_state(self):
        try:
            self._ensure_core()
            if self._core is None:
                raise RuntimeError("no core to save (its parameters were refused)")
            return {"format": STATE_FORMAT, "model": self.modelName, "values": dict(self._values),
                    "t0": self._t0, "time": self._time, "inputs": dict(self._inputs),
                    "initialized": self._initialized, "outputs": list(self._out),
                    "core": self._core.get_state()}
        except Exception as exc:
            message = f"{self.role}: fmi2GetFMUstate failed: {type(exc).__name__}: {exc}"
            self._log(message)
            return {"format": STATE_FORMAT, "error": message}

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
                raise ValueError(f"not an FMU state of this FMU (format {STATE_FORMAT!r})")
            if "error" in state:
                raise ValueError(f"the state was saved with an error: {state['error']}")
            if state["model"] != self.modelName:
                raise ValueError(f"state of {state['model']!r}, not of {self.modelName!r}")
            values = dict(state["values"])
            t0 = float(state["t0"])
            if self._core is None or values != self._values or t0 != self._t0:
                core = self.make_core(values, t0)
            else:
                core = self._core
            core.set_state(state["core"])
            self._core = core
            self._values = values
            self._t0 = t0
            self._time = float(state["time"])
            self._inputs = {name: float(v) for name, v in state["inputs"].items()}
            self._initialized = bool(state["initialized"])
            self._out = tuple(float(v) for v in state["outputs"])
            self._dirty = False
            self._errors = {}
            self._broken = None
        except Exception as exc:
            self._broken = f"fmi2SetFMUstate failed: {type(exc).__name__}: {exc}"
            self._log(f"{self.role}: {self._broken}; the instance must be reset")

    @staticmethod
    def _fmu_state_to_bytes(state):
        try:
            return json.dumps(state, separators=(",", ":")).encode("utf-8")
        except Exception as exc:
            error = {"format": STATE_FORMAT, "error": f"cannot serialise the state: {exc}"}
            return json.dumps(error).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data):
        try:
            state = json.loads(bytes(data).decode("utf-8"))
            if isinstance(state, dict) and state.get("format") == STATE_FORMAT:
                return state
            raise ValueError(f"not a serialised state of format {STATE_FORMAT!r}")
        except Exception as exc:
            return {"format": STATE_FORMAT, "error": f"cannot deserialise the state: {exc}"}

    # -- modelDescription.xml ----------------------------------------------------

    def to_xml(self, model_options=None):
        """pythonfmu's description plus what it leaves out (fmpy's validation needs it).

        Adds UnitDefinitions for every unit used, InitialUnknowns (every output),
        dependencies="" on the outputs (no direct feedthrough: outputs change only
        in fmi2DoStep), the state capabilities, a DefaultExperiment, and writes
        generationDateAndTime in UTC with a 'Z'.
        """
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=self.default_stop_time(), step_size=STEP_SIZE)
        root = super().to_xml({**CAPABILITIES, **(model_options or {})})
        root.set("generationDateAndTime", _now_utc().strftime("%Y-%m-%dT%H:%M:%SZ"))

        units = sorted({v.unit for v in self.vars.values() if isinstance(v, UnitReal)})
        unit_node = Element("UnitDefinitions")
        for unit in units:
            node = SubElement(unit_node, "Unit", name=unit)
            attributes = base_unit_attributes(unit)
            if attributes is not None:
                SubElement(node, "BaseUnit", attributes)
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, unit_node)

        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                unknown.set("dependencies", "")
                SubElement(initial, "Unknown", index=unknown.get("index"))
        return root
