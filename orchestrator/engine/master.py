"""Fixed-step co-simulation master algorithms: Gauss-Seidel and Jacobi.

Time is drift-free: the k-th communication point is t_k = t0 + k h, never an
accumulated sum. Over [t_k, t_k+1] each component's inputs are set from the
outputs it is connected to, then ``fmi2DoStep(t_k, h)`` is called:

- **Gauss-Seidel** steps the components one after the other in an order taken
  from the connection graph (below); a component stepped later in the step sees
  the outputs its predecessors produced in this step. For the default system
  the order is controller, plant: the controller samples the plant at t_k and
  its command drives the plant over [t_k, t_k+1], no coupling delay, exactly
  the in-process reference loop (``orchestrator.study.inprocess``).
- **Jacobi** sets every component's inputs from the outputs at t_k, then steps
  them all: each connection carries a value one step old. In the default
  system the plant is driven over [t_k, t_k+1] by the command computed at
  t_k-1 (a one-step coupling delay), the semantics of libcosim's
  ``fixed_step_algorithm``.

The stop time (``grid.step_grid``): n whole steps of h, n = (stop - t0) / h when that is
within 1e-9 (relative) of an integer, else floor((stop - t0) / h) whole steps and then
one last, shorter step of r = stop - (t0 + n h) for every component (Gauss-Seidel and
Jacobi alike), recorded as one more row at exactly ``stop``: the run ends at its stop
time, as ``fmpy.simulate_fmu`` ends it. A run shorter than one step is that step alone
(n = 0, one step of stop - t0, as fmpy takes it), in the Python loop. A Co-Simulation
component that does not declare ``canHandleVariableCommunicationStepSize`` may not be
given that step (fmpy then ends at t0 + n h too): the run then ends at t0 + n h, and says
so in a log line; with n = 0 (fmpy would take no step at all) the run is refused with a
``ConfigError``.

Gauss-Seidel order, from the connection graph: for a connection A.y -> B.u,

1. y depends directly on A's inputs (FMI ``ModelStructure/Outputs``
   dependencies): A goes first, its output needs this step's inputs;
2. y is ``discrete`` (a sampled output, e.g. a controller's command): A goes
   first, the value it reports after fmi2DoStep(t_k) is the one held over
   [t_k, t_k+1], so B should use it for that interval;
3. y's dependencies are undeclared (FMI 2.0: it may depend on every input): A
   goes first;
4. y is continuous without direct feedthrough (a plant's state): B goes first
   and samples y at t_k, where it is already valid.

Constraints are added in that priority order, each skipped when it would close
a cycle; ties keep the SSD element order. For the default system rules 2 and 4
agree: controller, then plant.

Model Exchange: a component whose FMU has only a ModelExchange interface (or one given
as ``interfaces={NAME: "ModelExchange"}``) is integrated between communication points by
``orchestrator.engine.model_exchange.MEInstance`` (CVode, or fixed-step RK4 with
``solver="RK4"``), with FMI 2.0 event handling; it steps like a co-simulation slave.

Inputs from a file (``inputs=``, ``orchestrator.engine.inputs``): an input event of the
file between t_k and t_k+1 cuts the step: every component steps to the event time t_e,
the inputs' right limit is set there and the step goes on to t_k+1 (as
``fmpy.simulate_fmu`` steps a Co-Simulation FMU; only when every co-simulation component
can handle a variable communication step, ``events.plan_cuts``). ``record_events=True``
keeps rows at the cuts and at the Model Exchange components' events
(``orchestrator.engine.events``) in ``MasterResult.events``.

Initialisation: instantiate, set start values (the parameter bindings),
fmi2SetupExperiment, fmi2EnterInitializationMode, then propagate outputs to
inputs until a fixed point (bit-identical outputs in two consecutive rounds) or
``len(components) + 1`` rounds, fmi2ExitInitializationMode. Row 0 of the
recording is every output after initialisation; row k+1 every output after
the step to t_k+1; after a last, shorter step row n+1 is at the stop time (n + 2 rows).

Speed: one value table holds every Real output (one ``fmi2GetReal`` per
component per step writes straight into it), inputs are copied from it into
preallocated buffers (one ``fmi2SetReal`` per component per step), the recording row
is copied from it too, into the recorder's flat table (``Recorder.buf``). Nothing is
allocated per step but ctypes' argument conversion, and nothing here needs numpy.

The compiled step loop (``orchestrator.engine.steploop``, ``steploop.c``) runs the same
steps in C when every component is a co-simulation ``FMUInstance``: the same calls in the
same order, doubles only moved, so the results are bit-identical to the Python loop
(``_loop_python``, the reference, which runs otherwise: Model Exchange components,
``PHRI_COSIM_STEP_LOOP=python``, no C compiler, Windows). The last, shorter step to the
stop time is taken by ``_loop_python`` after the compiled loop's whole steps.
"""

import ctypes
import math
import os
import sys
import time as _time

from . import interrupts, spool, steploop, watchdog
from .errors import ConfigError, FMUError
from .fmi3_types import is_fmi3
from .fmu import FMUInstance
from .grid import fixed_step_components, n_steps, step_grid  # noqa: F401 (n_steps: re-exported)
from .interfaces import (
    DEFAULT_SOLVER,
    MODEL_EXCHANGE,
    check_solver,
    choose_interface,
    requested_interfaces,
)
from .lazylog import Logger
from .order import gauss_seidel_order
from .recording import Recorder, first_nonfinite
from .records import record

ALGORITHMS = ("gauss-seidel", "jacobi")
DEFAULT_STEP = 0.01  # s, when neither the caller nor the system's DefaultExperiment gives one
NUMERIC = ("Real", "Integer", "Enumeration", "Boolean")
MAX_RECORDING_BYTES = 2**30  # the preallocated recording table of one run

log = Logger(__name__)


def check_algorithm(name):
    if name not in ALGORITHMS:
        raise ConfigError(f"unknown master algorithm {name!r}; choose one of "
                          f"{', '.join(ALGORITHMS)}")
    return name


# ---------------------------------------------------------------------------
# the compiled system

class _Compiled:
    """One component: its instance and its batched get/set arguments."""

    def __init__(self, inst):
        self.inst = inst
        self.name = inst.name
        self.ptr = None
        self.gets = []  # (ctypes function, vrs, n, buffer, call name)
        self.sets = []  # (ctypes function, vrs, n, buffer, numpy view, source table, source idx)


@record
class MasterResult:
    recorder: Recorder
    steps_done: int
    n_steps: int
    error: FMUError | None
    order: list
    elapsed_s: float
    init_rounds: int
    loop: str | None = None  # the step loop that ran: "c" (steploop.c) or "python"
    # events.EventRows or None: the rows between communication points (record_events)
    events: object = None
    # the size of the last, shorter step to the stop time (0.0: whole steps only); its row,
    # at the stop time, is the last one (``final_row``)
    last_step: float = 0.0

    @property
    def final_row(self):
        """The index of the row after the last, shorter step (None without one)."""
        return self.n_steps if self.last_step else None

    @property
    def complete(self):
        return self.error is None and self.steps_done == self.n_steps


class Master:
    """Steps a configured ``System`` of FMUs; ``start_values`` per component come from
    the bindings (already checked and coerced by the pre-flight check)."""

    def __init__(self, system, models, start_values, *, algorithm="gauss-seidel", step=DEFAULT_STEP,
                 start=0.0, stop=None, order=None, record=None, max_init_rounds=None,
                 logging_on=True, instance_factory=None, recorder_factory=None,
                 interfaces=None, solver=DEFAULT_SOLVER, solver_options=None, inputs=None,
                 on_instance=None, record_events=False, tolerance=None, plans=None):
        self.system = system
        # a ``reuse.MasterPlans`` kept across the runs of one system (a batch run host):
        # the layout, the compiled calls and the packed loop made once, not every run
        self.plans = plans
        # the relative tolerance a Co-Simulation component gets in fmi2SetupExperiment
        # (fmi3EnterInitializationMode): ``tolerance``, else its FMU's DefaultExperiment
        # tolerance, else none (toleranceDefined false), as fmpy.simulate_fmu sets one up
        self.tolerance = None if tolerance is None else float(tolerance)
        # rows at event instants and at cuts (``orchestrator.engine.events``), kept in
        # ``MasterResult.events``; they need the whole-table recorder
        self.record_events = bool(record_events)
        self.event_rows = None
        # {component: inputs.InputSignals}: inputs read from a file (``--input-file``)
        self.input_signals = dict(inputs or {})
        self.on_instance = on_instance  # callable(name, instance) after each fmi2Instantiate
        self.models = models
        self.start_values = start_values
        self.algorithm = check_algorithm(algorithm)
        self.step = float(step)
        self.start = float(start)
        # n whole steps on t0 + k h, then (``last`` > 0) one last, shorter step to ``stop``
        self.n, self.last = step_grid(self.start, stop, self.step)
        names = list(system.components)
        self.order = (gauss_seidel_order(system, models, order)
                      if self.algorithm == "gauss-seidel" else names)
        self.max_init_rounds = max_init_rounds or len(names) + 1
        self.logging_on = logging_on
        # CoSimulation, or ModelExchange integrated by ``solver`` (model_exchange.MEInstance)
        if plans is None:
            self.interfaces, fixed = self._choose_interfaces(interfaces)
        else:
            self.interfaces, fixed = plans.interfaces(self, interfaces)
        fixed = fixed if self.last else []
        if fixed and not self.n:  # fmpy would take no step at all
            raise ConfigError(
                f"the run from {self.start} s to {stop} s is shorter than one step of "
                f"{self.step} s, and component {fixed[0]!r} cannot take a step of another size "
                "(canHandleVariableCommunicationStepSize is not true); give a step of at most "
                f"{float(stop) - self.start:.9g} s")
        if fixed:  # fmpy.simulate_fmu too ends such an FMU's run at its last whole step
            log.info("the run ends at t0 + %d h = %.9g s, %.9g s before the stop time %.9g s: "
                     "component %r cannot take the last, shorter step "
                     "(canHandleVariableCommunicationStepSize is not true)", self.n,
                     self.start + self.n * self.step, self.last, float(stop), fixed[0])
            self.last = 0.0
        # the run's end: t0 + n h, or the stop time itself after the last, shorter step
        self.stop = float(stop) if self.last else self.start + self.n * self.step
        self.steps = self.n + (1 if self.last else 0)  # every step, the last, shorter one too
        self.solver, self.solver_options = check_solver(solver, solver_options)
        # (model, component name, logging_on=) -> an FMUInstance-like object; a batch
        # runner can hand out reset instances instead of fresh ones
        self.instance_factory = instance_factory
        # (columns, n_rows, units=, order=) -> a Recorder; a batch run host records into
        # a file it can recover after a crash (``orchestrator.study.batch``)
        self.recorder_factory = recorder_factory or Recorder
        if plans is None:
            self._plan_variables(record)
        else:
            plans.layout(self, record)
        columns = 1 + len(self.recorded)
        size = (self.steps + 1) * columns * 8
        if size > MAX_RECORDING_BYTES:
            raise ConfigError(
                f"recording {self.steps + 1} rows of {columns} columns needs {size} bytes, more "
                f"than the limit of {MAX_RECORDING_BYTES}; give a larger step, a shorter run "
                "or record fewer variables")

    def _choose_interfaces(self, interfaces):
        """({component: the interface it runs through}, the Co-Simulation components that
        cannot take a step of another size) for the ``interfaces`` asked for."""
        names = list(self.system.components)
        interfaces = requested_interfaces(self.system, interfaces)
        unknown = sorted(set(interfaces) - set(names))
        if unknown:
            raise ConfigError(f"interfaces given for unknown component(s) {', '.join(unknown)}; "
                              f"components: {', '.join(names)}")
        chosen = {n: choose_interface(self.models[n], interfaces.get(n), n) for n in names}
        return chosen, fixed_step_components(self.models, chosen)

    # -- what is read, written and recorded ------------------------------------------

    def _plan_variables(self, record):
        system, models = self.system, self.models
        names = list(system.components)
        # numeric variables read after every step: connection sources and recorded ones
        reads = {n: [] for n in names}
        if record is None:
            recorded = [f"{n}.{v.name}" for n in names for v in models[n].outputs()
                        if v.type in NUMERIC]
        else:
            recorded = []
            for addr in record:
                comp, _, var = addr.partition(".")
                if comp not in models or models[comp].variable(var) is None:
                    raise ConfigError(f"cannot record {addr!r}: no such variable; give "
                                      "COMPONENT.VARIABLE of a component's FMU")
                if models[comp].variable(var).type not in NUMERIC:
                    raise ConfigError(f"cannot record {addr!r}: only numeric variables are "
                                      "recorded")
                recorded.append(addr)
        for addr in recorded:
            comp, _, var = addr.partition(".")
            if var not in reads[comp]:
                reads[comp].append(var)
        for c in system.connections:
            if c.start_connector not in reads[c.start_element]:
                reads[c.start_element].append(c.start_connector)
        # table layout: Real variables in one float64 table, the others in one int32 table
        # contiguous per component and type, so one get call fills each run
        self.real_index, self.int_index = {}, {}
        for n in names:
            for type_ in ("Real", "Integer", "Boolean"):
                table = self.real_index if type_ == "Real" else self.int_index
                for var in reads[n]:
                    if _ftype(models[n].variables[var].type) == type_:
                        table[f"{n}.{var}"] = len(table)
        self.reads = reads
        self.recorded = recorded
        self.units = {"time": "s"}
        for addr in recorded:
            comp, _, var = addr.partition(".")
            unit = models[comp].unit(models[comp].variables[var])
            self.units[addr] = unit or ""
        self.inputs = {n: [] for n in names}
        for c in system.connections:
            self.inputs[c.end_element].append((c.end_connector, c.start))
        # the recording table's storage columns: time, the recorded Reals, the integers
        self.storage = (["time"] + [a for a in recorded if a in self.real_index]
                        + [a for a in recorded if a in self.int_index])
        self.finite = _FiniteColumns(system.connections, self.storage, recorded,
                                     self.real_index)

    def _compile(self, instances):
        self.R_c = (ctypes.c_double * max(1, len(self.real_index)))()
        self.I_c = (ctypes.c_int * max(1, len(self.int_index)))()
        self.R, self.I = self.R_c, self.I_c  # indexed by value-table position
        compiled = {}
        for name, inst in instances.items():
            cc = _Compiled(inst)
            cc.ptr = inst.component
            model = inst.model
            # gets: contiguous runs of the table per type
            for type_, call, table_c, index, ctype in (
                    ("Real", "fmi2GetReal", self.R_c, self.real_index, ctypes.c_double),
                    ("Integer", "fmi2GetInteger", self.I_c, self.int_index, ctypes.c_int),
                    ("Boolean", "fmi2GetBoolean", self.I_c, self.int_index, ctypes.c_int)):
                vars_ = [v for v in self.reads[name]
                         if _ftype(model.variables[v].type) == type_]
                if not vars_:
                    continue
                # place this component's variables of this type contiguously
                idx = [index[f"{name}.{v}"] for v in vars_]
                if idx != list(range(idx[0], idx[0] + len(idx))):
                    raise AssertionError("value table is not contiguous")  # by construction
                n = len(vars_)
                vrs = (ctypes.c_uint * n)(*(model.variables[v].valueReference for v in vars_))
                buf = (ctype * n).from_buffer(table_c, idx[0] * ctypes.sizeof(ctype))
                cc.gets.append((inst.raw(call), vrs, n, buf, call))
            # sets: connected inputs, grouped by type; a Model Exchange FMU's discrete
            # inputs apart, set through ``MEInstance.event_setter`` (in Event Mode only)
            me = _is_model_exchange(inst)
            for type_, call, ctype, table_c, index in (
                    ("Real", "fmi2SetReal", ctypes.c_double, self.R_c, self.real_index),
                    ("Integer", "fmi2SetInteger", ctypes.c_int, self.I_c, self.int_index),
                    ("Boolean", "fmi2SetBoolean", ctypes.c_int, self.I_c, self.int_index)):
                conns = [(inp, src) for inp, src in self.inputs[name]
                         if _ftype(model.variables[inp].type) == type_]
                for discrete in (False, True):
                    part = [(inp, src) for inp, src in conns
                            if not me or discrete != _is_continuous(model.variables[inp])]
                    if not part or (discrete and not me):
                        continue
                    n = len(part)
                    vrs = (ctypes.c_uint * n)(*(model.variables[i].valueReference
                                                for i, _ in part))
                    buf = (ctype * n)()
                    # (position in buf, position in the table): a set has one or two values,
                    # and element copies between ctypes arrays cost a fraction of np.take
                    pairs = tuple(enumerate(index[s] for _, s in part))
                    f = inst.event_setter(call) if discrete else inst.raw(call)
                    cc.sets.append((f, vrs, n, buf, table_c, pairs, call))
            compiled[name] = cc
        self.compiled = compiled
        # recording: time, then Real columns, then integer columns (reordered at the end)
        self.rec_real = [self.real_index[a] for a in self.recorded if a in self.real_index]
        self.rec_int = [self.int_index[a] for a in self.recorded if a in self.int_index]

    # -- one step's pieces -------------------------------------------------------------

    @staticmethod
    def _set_inputs(cc, t):
        for f, vrs, n, buf, table_c, pairs, call in cc.sets:
            for j, i in pairs:
                buf[j] = table_c[i]
            status = f(cc.ptr, vrs, n, buf)
            if status > 1:
                raise cc.inst.error(call, status, t)

    @staticmethod
    def _get_outputs(cc, t):
        for f, vrs, n, buf, call in cc.gets:
            status = f(cc.ptr, vrs, n, buf)
            if status > 1:
                raise cc.inst.error(call, status, t)

    def _record(self, recorder, k, t):
        """Row ``k`` (absolute) of ``recorder``: ``t``, the recorded Reals, the integers."""
        buf, w = recorder.buf, recorder.width
        off = (k - recorder.base) * w
        buf[off] = t
        R, I = self.R, self.I
        nr = len(self.rec_real)
        for j, i in enumerate(self.rec_real, off + 1):
            buf[j] = R[i]
        for j, i in enumerate(self.rec_int, off + 1 + nr):
            buf[j] = I[i]

    # -- the run -------------------------------------------------------------------------

    # Ctrl-C and SIGTERM are noted while the FMUs run (``orchestrator.engine.interrupts``),
    # never raised inside an FMU's code, and end the run between two steps. False: then
    # raised, after the instances are freed; True: returned as the result's error (an
    # ``Interrupted``) with the rows recorded so far, for the caller to write and raise.
    interrupt_result = False
    library = None  # the compiled step loop's library a run took (``_compiled_loop``)
    _stop = interrupts.Pending()

    def run(self):
        """Initialise, step to the stop time, record; always frees the instances.

        Returns a ``MasterResult``; an ``FMUError`` is returned in it (not raised),
        with the rows recorded before the failure; so is an ``Interrupted`` with
        :attr:`interrupt_result`.
        """
        with interrupts.deferred(escalate=True) as stop:
            self._stop = stop
            try:
                result = self._run()
            finally:
                self._stop = Master._stop
        if isinstance(result.error, interrupts.Interrupted) and not self.interrupt_result:
            stop.signum = result.error.signum
        elif isinstance(result.error, interrupts.Interrupted):
            stop.signum = None
        stop.deliver()  # raises (the command line's handlers) when a signal is left
        return result

    def _run(self):
        recorder = spool.recorder_factory(self.recorder_factory)(
            self.storage, self.steps + 1, units=self.units, order=["time"] + self.recorded)
        if self.record_events and recorder.streaming:
            raise ConfigError("event rows are recorded into the whole-table recorder only; "
                              "drop record_events or the streaming recorder")
        self.event_rows = None
        if self.record_events:
            from .events import EventRows

            self.event_rows = EventRows(self, recorder)
        instances = {}
        error = None
        rounds = 0
        self.loop = None
        self.library = None  # the compiled step loop's library, once the loop took it
        self._nonfinite, self._nonfinite_recorded, self._scanned = None, set(), 0
        t_wall = _time.perf_counter()
        try:
            for name in self.system.components:
                self._note("loading the shared library", name)
                if self.interfaces[name] == MODEL_EXCHANGE:
                    from .model_exchange import MEInstance as me_class  # only for one

                    if is_fmi3(self.models[name]):
                        from .fmi3_me import FMU3MEInstance as me_class
                    inst = me_class(self.models[name], name, logging_on=self.logging_on,
                                      solver=self.solver, options=self.solver_options,
                                      step=self.step)
                else:
                    factory = self.instance_factory or FMUInstance
                    if self.instance_factory is None and is_fmi3(self.models[name]):
                        from .fmi3 import instance_class  # fmpy's FMI 3.0: only for one

                        factory = instance_class(self.models[name])
                    inst = factory(self.models[name], name, logging_on=self.logging_on)
                instances[name] = inst
                self._note("fmi3Instantiate" + ("ModelExchange" if self.interfaces[name]
                                                 == MODEL_EXCHANGE else "CoSimulation")
                           if is_fmi3(self.models[name]) else "fmi2Instantiate", name)
                inst.instantiate()
                if self.start_values.get(name):
                    self._note("{fmi}Set* (the start values)", name)
                    inst.time = self.start
                    inst.set_values(self.start_values[name])
                if self.on_instance is not None:
                    self.on_instance(name, inst)
                if self.event_rows is not None:
                    self.event_rows.attach(name, inst)
                signals = self.input_signals.get(name)
                if signals is not None and _is_model_exchange(inst):
                    inst.use_inputs(signals, connected=bool(self.inputs[name]))
            if self.plans is None:
                self._compile(instances)
            else:
                self.plans.compile(self, instances)
            rounds = self._initialize(instances)
            for cc in self.compiled.values():
                self._get_outputs(cc, self.start)
            self._record(recorder, 0, self.start)
            recorder.rows = 1
            me = any(self.interfaces[n] == MODEL_EXCHANGE for n in self.order)
            self._note("a Model Exchange solver's call, {fmi}DoStep or a get/set call" if me
                       else "{fmi}DoStep or a get/set call", *self.order, start=self.start,
                       step=self.step)
            self._loop(recorder, [self.compiled[n] for n in self.order])
        except (FMUError, interrupts.Interrupted) as exc:
            error = exc
            log.info("run stopped: %s", exc)
        finally:
            for name, inst in instances.items():
                self._note("{fmi}Terminate or {fmi}FreeInstance", name)
                inst.close()
            watchdog.note(None)
        self._flush(recorder)
        if not isinstance(error, interrupts.Interrupted):
            error = self._check_finite(error)
        steps_done = max(recorder.rows - 1, 0)
        return MasterResult(recorder, steps_done, self.steps, error, list(self.order),
                            _time.perf_counter() - t_wall, rounds, self.loop, self.event_rows,
                            self.last)

    def _note(self, call, *names, **more):
        """Say which FMI call of which components runs now, for a run host that dies in
        it (``watchdog.note``; ``{fmi}``: fmi2 or fmi3, as the components are)."""
        if not watchdog.in_host():
            return
        models = [self.models[n] for n in names]
        prefix = "/".join(sorted({"fmi3" if is_fmi3(m) else "fmi2" for m in models}))
        watchdog.note(call.format(fmi=prefix), [(n, os.path.basename(m.file)) for n, m in
                                                zip(names, models, strict=True)], **more)

    def _flush(self, recorder):
        """Scan the rows recorded since the last flush for non-finite values; a
        streaming recorder then writes them out (a whole-table one keeps them)."""
        base = getattr(recorder, "base", 0)  # the absolute row of the storage's row 0
        first = base if recorder.streaming else self._scanned
        if recorder.rows > first:
            self._scan_finite(recorder, first - base, recorder.rows - base)
        self._scanned = recorder.rows
        if recorder.streaming:
            recorder.flush()

    def _scan_finite(self, recorder, lo, hi):
        """Remember the first non-finite connection source in the rows ``lo`` to ``hi``
        of the recording table's storage (by row, then by column) and the other recorded
        outputs that are not finite (``recording.first_nonfinite``)."""
        columns = recorder.columns
        finite = self.finite if columns == self.storage else _FiniteColumns(
            self.system.connections, columns, self.recorded, self.real_index)
        wanted = finite.wanted if self._nonfinite is None else []
        seen = self._nonfinite_recorded
        others = [j for a, j in finite.others if a not in seen]
        lib = self.library
        bad = first_nonfinite(recorder, lo, hi, wanted + others,
                              scan=None if lib is None else lib.phri_first_nonfinite)
        found = min(((bad[j], j) for j in wanted if bad[j] is not None), default=None)
        if found is not None:
            r, j = found
            w, buf = recorder.width, recorder.buf
            self._nonfinite = (columns[j], float(buf[(lo + r) * w + j]),
                               float(buf[(lo + r) * w]))
        for j in others:
            if bad[j] is not None:
                seen.add(columns[j])

    def _check_finite(self, error):
        """Flag a non-finite (NaN, inf) output that a connection passed on.

        FMI does not forbid NaN outputs, but one fed into another FMU corrupts the
        rest of the run. Checked on the recorded rows as they are flushed (the hot
        loop stays as it is): the recorded connection sources, then the last values
        exchanged. A run that completed becomes a failed run, its rows kept; a run
        that failed gets the non-finite value added to its message (the FMU it
        reached often refused it).
        """
        sources = self.finite.sources
        found = self._nonfinite
        if found is None and getattr(self, "R", None) is not None:
            for addr, i in self.finite.exchanged:
                if not math.isfinite(self.R[i]):
                    found = (addr, float(self.R[i]), None)
                    break
        if found is None:
            for addr in self.recorded:
                if addr in self._nonfinite_recorded:
                    log.warning("recorded output %s is not finite in every row", addr)
        if found is None:
            return error
        addr, value, t = found
        comp, _, var = addr.partition(".")
        if error is not None:  # the cause first: a batch status keeps 400 characters
            error.args = (f"non-finite output {addr} = {value!r} passed on to "
                          f"{sources[addr]}, then: {error}",)
            return error
        when = "" if t is None else f" at t = {t:.9g} s"
        exc = FMUError(
            f"FMU {comp!r} ({self.models[comp].path.name}) output {var} = {value!r}{when}, "
            f"passed on to {sources[addr]}: a non-finite value; the run is flagged incomplete",
            component=comp, call="fmi2GetReal", time=t)
        exc.status = "non-finite output"
        exc.fmu = str(self.models[comp].path)
        return exc

    def _loop(self, recorder, ordered):
        """The communication steps: the compiled loop (``steploop``) when every component
        is a plain co-simulation ``FMUInstance``, else the Python loop. Both stop with the
        same ``FMUError`` and the same rows; their results are bit-identical."""
        if self.n:
            fn, plan, why = self._compiled_loop(recorder, ordered)
        else:  # a run shorter than one step: its only step is the last, shorter one
            fn, plan, why = None, None, "no whole step (the run is shorter than one step)"
        self.loop = "python" if plan is None else "c"
        log.debug("step loop: %s%s", self.loop, f" ({why})" if why else "")
        if plan is None:
            return self._loop_python(recorder, ordered)
        h, t0 = self.step, self.start
        k = 0
        stop = self._stop
        while k < self.n:  # in chunks: KeyboardInterrupt and SIGTERM get through between them
            if stop.signum is not None:
                raise interrupts.Interrupted(stop.signum)
            done, failed = plan.run(fn, k, min(k + steploop.CHUNK, self.n))
            k += done
            recorder.rows = k + 1
            if recorder.streaming and failed is None:
                self._flush(recorder)
                plan.rebase(recorder.base)
            if failed is not None:
                cc, call, status, phase = failed
                t = t0 + (k + 1) * h if phase == steploop.PHASE_GET else t0 + k * h
                raise cc.inst.error(call, status, t)
        if self.last:  # the last, shorter step to the stop time: the same calls, in Python
            self._loop_python(recorder, ordered, first=self.n)

    def _compiled_loop(self, recorder, ordered):
        """(C function, packed plan, None), or (None, None, why the Python loop runs)."""
        for cc in ordered:
            cls = type(cc.inst)
            if not (isinstance(cc.inst, FMUInstance) and cls.raw is FMUInstance.raw
                    and cls.do_step is FMUInstance.do_step and cls._load is FMUInstance._load):
                return None, None, (f"component {cc.name!r} is a {cls.__name__}, not a "
                                    "co-simulation FMUInstance")
        if self.input_signals:
            return None, None, "inputs are read from a file"
        lib, why = steploop.library()
        if lib is None:
            log.info("the Python step loop runs: %s", why)
            return None, None, why
        fn = lib.phri_steploop_run
        self.library = lib  # the run's other compiled helpers: the non-finite scan
        try:
            pack = steploop.Plan if self.plans is None else self.plans.packed
            plan = pack(ordered, jacobi=self.algorithm == "jacobi", t0=self.start,
                        h=self.step, n_steps=self.n, R_c=self.R_c, I_c=self.I_c,
                        rec_real=self.rec_real, rec_int=self.rec_int,
                        data=recorder.buf, n_columns=recorder.width,
                        rows_slot=getattr(recorder, "rows_slot", None),
                        window=recorder.streaming)
        except ValueError as exc:
            log.info("the Python step loop runs: %s", exc)
            return None, None, str(exc)
        return fn, plan, None

    def _loop_python(self, recorder, ordered, first=0):
        """The communication steps in Python: the reference, with everything looked up once.
        A step with an input event of the file inside it is cut there (``_cuts``). The
        steps from step ``first`` on (the compiled loop hands the last, shorter one here);
        the last, shorter step (``self.last``) goes from t0 + n h to the stop time."""
        jacobi = self.algorithm == "jacobi"
        rec_buf, w, R, I = recorder.buf, recorder.width, self.R, self.I
        rec_r, rec_i = self.rec_real, self.rec_int
        nr = len(rec_r)
        # recorded Reals that sit in one run of the table are copied as one block of bytes
        contiguous = nr > 0 and rec_r == list(range(rec_r[0], rec_r[0] + nr))
        memmove, r_addr = ctypes.memmove, ctypes.addressof(R) + 8 * (rec_r[0] if nr else 0)
        rec_addr = ctypes.addressof(rec_buf)
        int_cols = list(enumerate(rec_i, 1 + nr))
        plan = [(cc.inst, cc.ptr, cc.inst.raw("fmi2DoStep"), tuple(cc.sets), tuple(cc.gets))
                for cc in ordered]
        # a co-simulation component's inputs from a file: their values at t (the right
        # limit at a jump) over [t, t + h]; a Model Exchange one applies its own
        from_file = {id(cc.inst): self.input_signals[cc.name] for cc in ordered
                     if cc.name in self.input_signals and not _is_model_exchange(cc.inst)}
        h, t0 = self.step, self.start
        cuts = [c for c in self._cuts() if c > t0 + first * h]
        next_cut = cuts.pop(0) if cuts else math.inf
        events = self.event_rows
        base, capacity = recorder.base, recorder.capacity  # a streaming one: one chunk
        stop = self._stop
        n_whole, t_stop, last = self.n, self.stop, self.last
        for k in range(first, self.steps):
            if stop.signum is not None:
                raise interrupts.Interrupted(stop.signum)
            t = t0 + k * h  # drift-free: never a running sum
            t1 = t0 + (k + 1) * h
            hs = h
            if k == n_whole:  # the last, shorter step: to exactly the stop time
                t1, hs = t_stop, last
            while True:  # once, but for a step cut at input events of the file
                ts = t1
                if next_cut < t1:  # step exactly to the event, then on
                    ts = next_cut
                    hs = ts - t
                for inst, ptr, do_step, sets, gets in plan:
                    for f, vrs, n, buf, table_c, pairs, call in sets:
                        for j, i in pairs:
                            buf[j] = table_c[i]
                        status = f(ptr, vrs, n, buf)
                        if status > 1:
                            raise inst.error(call, status, t)
                    if from_file and id(inst) in from_file:
                        from_file[id(inst)].apply(inst, t, after_event=True)
                    status = do_step(ptr, t, hs, 1)
                    if status > 1:
                        raise inst.error("fmi2DoStep", status, t)
                    if not jacobi:  # Gauss-Seidel: later components see these outputs now
                        for f, vrs, n, buf, call in gets:
                            status = f(ptr, vrs, n, buf)
                            if status > 1:
                                raise inst.error(call, status, ts)
                if jacobi:  # Jacobi: outputs are read only after every component stepped
                    for inst, ptr, _, _, gets in plan:
                        for f, vrs, n, buf, call in gets:
                            status = f(ptr, vrs, n, buf)
                            if status > 1:
                                raise inst.error(call, status, ts)
                if ts is t1:
                    break
                if events is not None:
                    events.communication(ts)
                t, hs = ts, t1 - ts
                next_cut = cuts.pop(0) if cuts else math.inf
            if k + 1 - base == capacity:  # a streaming recorder's chunk is full
                self._flush(recorder)
                base = recorder.base
            off = (k + 1 - base) * w
            rec_buf[off] = t1
            if contiguous:
                memmove(rec_addr + 8 * (off + 1), r_addr, 8 * nr)
            else:
                for j, i in enumerate(rec_r, off + 1):
                    rec_buf[j] = R[i]
            for j, i in int_cols:
                rec_buf[off + j] = I[i]
            recorder.rows = k + 2

    def _cuts(self):
        """The times the Python loop steps to besides t0 + k h (``events.plan_cuts``)."""
        from .events import plan_cuts

        cs = {n: self.models[n] for n in self.system.components
              if self.interfaces[n] != MODEL_EXCHANGE}
        return plan_cuts(self.input_signals, self.start, self.stop, self.step, cs)

    def tolerance_of(self, name):
        """The relative tolerance component ``name`` is set up with (None: not defined).
        Co-Simulation only: fmpy gives a Model Exchange FMU none (its solver's rtol is
        ours, ``solver_options``)."""
        if self.interfaces[name] == MODEL_EXCHANGE:
            return None
        if self.tolerance is not None:
            return self.tolerance
        return self.models[name].default_tolerance

    def _initialize(self, instances):
        for name, inst in instances.items():
            if not is_fmi3(self.models[name]):  # FMI 3.0 sets up in EnterInitializationMode
                self._note("fmi2SetupExperiment", name)
            tol = self.tolerance_of(name)
            if tol is None:
                inst.setup(self.start, self.stop)
            else:
                inst.setup(self.start, self.stop, tolerance=tol)
        for name, inst in instances.items():
            self._note("{fmi}EnterInitializationMode", name)
            inst.enter_initialization()
        for name, inst in instances.items():
            # an input file's values at the start time, in Initialization Mode, as fmpy
            # sets them: FMI 2.0 allows an input to be set there, not before (the table of
            # the calls allowed per state, sections 3.2.3 and 4.2.4: in Instantiated only
            # a variable with initial exact or approx, which an input does not have)
            signals = self.input_signals.get(name)
            if signals is not None:
                self._note("{fmi}Set* (the input file at the start time)", name)
                signals.apply(inst, self.start)
        self._note("a {fmi}Get*/{fmi}Set* call of the initialisation", *instances)
        rounds = 0
        prev_r = prev_i = None
        for rounds in range(1, self.max_init_rounds + 1):  # noqa: B007
            for cc in self.compiled.values():
                self._get_outputs(cc, self.start)
            now_r, now_i = self.R[:], self.I[:]
            if prev_r is not None and prev_i == now_i and all(
                    a == b or (a != a and b != b) for a, b in zip(prev_r, now_r, strict=True)):
                break  # the same values (NaN the same as NaN)
            prev_r, prev_i = now_r, now_i
            for cc in self.compiled.values():
                self._set_inputs(cc, self.start)
        else:
            if self.system.connections:
                log.warning("initialisation: outputs still changing after %d rounds of "
                            "propagation; continuing with the last values", self.max_init_rounds)
        for name, inst in instances.items():
            self._note("{fmi}ExitInitializationMode", name)
            inst.exit_initialization()
        return rounds


class _FiniteColumns:
    """What the non-finite checks of a run look at, worked out with the master's layout:
    ``sources`` {connection source: its end}; ``wanted`` the storage columns of the
    recorded connection sources; ``others`` (address, storage column) of the other
    recorded Reals; ``exchanged`` (address, value-table index) of the Real sources."""

    __slots__ = ("sources", "wanted", "others", "exchanged")

    def __init__(self, connections, columns, recorded, real_index):
        self.sources = {c.start: c.end for c in connections}
        position = {c: j for j, c in enumerate(columns)}
        self.wanted = [j for j, c in enumerate(columns) if c in self.sources]
        self.others = [(a, position[a]) for a in recorded
                       if a not in self.sources and a in real_index]
        self.exchanged = [(a, i) for a, i in real_index.items() if a in self.sources]


def _is_model_exchange(inst):
    """Whether ``inst`` is a ``model_exchange.MEInstance`` (imported for an ME run only)."""
    me = sys.modules.get(f"{__package__}.model_exchange")
    return me is not None and isinstance(inst, me.MEInstance)


def _ftype(t):
    return "Integer" if t == "Enumeration" else t


def _is_continuous(variable):
    from .inputs import is_continuous  # Model Exchange inputs only

    return is_continuous(variable)
