"""FMI 2.0 Model Exchange FMUs stepped like co-simulation slaves.

A Model Exchange (ME) FMU gives the equations (states x, derivatives dx/dt, event
indicators z), not a solver. ``MEInstance`` integrates one between communication
points and presents the stepping interface the master uses for a co-simulation
instance (``orchestrator.engine.fmu.FMUInstance``): the same life cycle calls, the
same ctypes get/set functions through ``raw``, and ``raw("fmi2DoStep")`` returning a
function ``(component, t, h, noSetFMUStatePriorToCurrentPoint) -> status`` that
advances the FMU from t to t + h with its inputs held at the values the master set.

Solvers (``solver=``):

- ``"CVode"`` (default): SUNDIALS CVode (BDF, dense Newton) through FMPy's binding
  ``fmpy.sundials.CVodeSolver``, with root finding on the event indicators;
  ``rtol`` (default 1e-6), absolute tolerance rtol times each state's nominal value,
  at most ``max_step`` per internal step (default the communication step).
- ``"RK4"``: the classical fixed-step Runge-Kutta method, ``rk4_step`` per step
  (default the communication step / 10); a sign change of an event indicator over
  a step is located by bisection of that step to ``EVENT_TOL`` seconds.

Event handling, FMI 2.0 section 3.1 (the loop of FMPy's ``simulateME``):

- after initialisation: event iteration (``fmi2NewDiscreteStates`` until no new
  discrete states are needed), then continuous-time mode;
- every step [t, t + h] is integrated in pieces ending at the next of: t + h, the
  FMU's next time event (``nextEventTime``), a state event (an event indicator
  changes sign; CVode's root finding, or RK4's bisection);
- after each piece ``fmi2CompletedIntegratorStep``; a time, state or step event
  (``enterEventMode`` requested) enters event mode, iterates
  ``fmi2NewDiscreteStates``, returns to continuous-time mode and restarts the solver
  from the (possibly re-initialised) states;
- inputs are piecewise constant and may jump at every communication point: for an
  FMU with inputs each communication point t is an input event (FMI 2.0 section
  3.1; FMPy's ``simulateME`` does the same at a discontinuity of its input signal),
  handled after the master has set the inputs at t and before integrating, so that
  the FMU sees them in Event Mode (a sampled-data model samples them there, state
  events caused by them are settled there) and its solver restarts at t; an FMU
  without inputs integrates on. Discrete inputs (Integer, Boolean, a discrete Real) are
  set in that Event Mode, not when the master sets them in Continuous-Time Mode, where
  FMI 2.0 forbids it (``event_setter``); an input event of the file at the start time is
  handled when the first step begins;
- ``terminateSimulation`` from the FMU ends the run with an ``FMUError``.
"""

import ctypes
import math

from .errors import ConfigError, FMUError
from .fmu import FMUInstance, fmpy_loader
from .interfaces import (  # noqa: F401 (the interface choice and the solvers, re-exported)
    ALIASES,
    CO_SIMULATION,
    DEFAULT_SOLVER,
    INTERFACES,
    MODEL_EXCHANGE,
    SOLVER_OPTIONS,
    SOLVERS,
    check_solver,
    choose_interface,
    interface_name,
    interfaces_of,
    requested_interfaces,
)

EVENT_TOL = 1e-12  # s, width to which RK4 locates a state event (relative to the step)
MAX_EVENT_ITERATIONS = 1000
MAX_EVENTS_PER_STEP = 10_000  # a chattering model stops with an error, not a hang


class _HeldInputs:
    """CVodeSolver's input object: the master's inputs are held over a step."""

    @staticmethod
    def apply(*args, **kwargs):
        return None


class _RK4:
    """Fixed-step classical Runge-Kutta with state events located by bisection."""

    def __init__(self, inst, nx, nz, step):
        import numpy as np

        self.inst, self.nx, self.nz, self.h = inst, nx, nz, step
        self.x = np.zeros(nx)
        self.dx = np.zeros(nx)
        self.z = np.zeros(nz)
        self._px = self.x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pdx = self.dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pz = self.z.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def reset(self, time):
        pass  # a one-step method keeps no history

    def _f(self, t, x):
        inst = self.inst
        inst._set_time(t)
        if self.nx:
            self.x[:] = x
            inst._set_x(self._px, self.nx)
            inst._get_dx(self._pdx, self.nx)
        return self.dx.copy()

    def _rk4(self, t, x, h):
        # x(t+h) = x + h/6 (k1 + 2 k2 + 2 k3 + k4), the classical Runge-Kutta method
        k1 = self._f(t, x)
        k2 = self._f(t + h / 2, x + h / 2 * k1)
        k3 = self._f(t + h / 2, x + h / 2 * k2)
        k4 = self._f(t + h, x + h * k3)
        return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def _indicators(self, t, x):
        inst = self.inst
        inst._set_time(t)
        if self.nx:
            self.x[:] = x
            inst._set_x(self._px, self.nx)
        if self.nz:
            inst._get_z(self._pz, self.nz)
        return self.z.copy()

    def _apply(self, t, x):
        self._indicators(t, x)

    def step(self, t, t_next):
        """Integrate from t to t_next or to the first state event; (event, roots, time)."""
        import numpy as np

        inst = self.inst
        x = np.zeros(self.nx)
        if self.nx:
            inst._get_x(self._px, self.nx)
            x[:] = self.x
        z0 = self._indicators(t, x)
        n = max(1, math.ceil((t_next - t) / self.h - 1e-9))
        for i in range(n):
            ta = t + (t_next - t) * i / n
            tb = t_next if i == n - 1 else t + (t_next - t) * (i + 1) / n
            xb = self._rk4(ta, x, tb - ta)
            zb = self._indicators(tb, xb)
            crossed = (z0 > 0) != (zb > 0)
            if crossed.any():
                lo, hi, x_hi = ta, tb, xb  # the crossing lies in (lo, hi]
                while hi - lo > EVENT_TOL * max(1.0, abs(hi)):
                    mid = 0.5 * (lo + hi)
                    xm = self._rk4(ta, x, mid - ta)
                    zm = self._indicators(mid, xm)
                    if ((z0 > 0) != (zm > 0)).any():
                        hi, x_hi, zb = mid, xm, zm
                    else:
                        lo = mid
                self._apply(hi, x_hi)
                roots = ((z0 > 0) != (zb > 0)).astype(np.int32)
                return True, roots, hi
            x, z0 = xb, zb
        self._apply(t_next, x)
        return False, np.zeros(self.nz, dtype=np.int32), t_next


class MEInstance(FMUInstance):
    """One instantiated Model Exchange FMU, stepped with ``solver`` between communication
    points (see the module docstring). ``step`` is the master's communication step."""

    def __init__(self, model, name, logging_on=True, solver=DEFAULT_SOLVER, options=None,
                 step=None):
        import numpy as np

        self.solver_name, self.options = check_solver(solver, options)
        self.comm_step = step
        me = model.md.modelExchange
        if me is None:
            raise ConfigError(f"FMU {name!r} ({model.path.name}) has no ModelExchange interface")
        super().__init__(model, name, logging_on=logging_on)
        self.nx = int(model.md.numberOfContinuousStates or 0)
        self.nz = int(model.md.numberOfEventIndicators or 0)
        self.needs_completed = bool(me.needsCompletedIntegratorStep)
        self.solver = None
        self._callback_error = None  # an FMUError inside CVode's callbacks (_kept)
        self.events = {"time": 0, "state": 0, "step": 0, "input": 0}
        self._z = np.zeros(self.nz)
        self._pz = self._z.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._next_event = None
        self._has_inputs = bool(model.inputs())
        self.input_signals = None  # inputs.InputSignals of the inputs read from a file
        self._input_event_at = None  # the time of the last input event handled
        self._started = False  # whether the first step began (``_do_step``)
        # callable(t, limit) for every event inside the run: limit "left" before the
        # event's discrete update, "right" after it (the single-FMU runner records both)
        self.event_sink = None
        # Continuous-Time Mode (FMI 2.0 section 3.2): no discrete input may be set there
        self.in_continuous_time = False
        self._pending = []  # discrete inputs the master set in it: (setter, vrs, n, values)

    def use_inputs(self, signals, connected):
        """Take some inputs from ``signals`` (``inputs.InputSignals``): continuous ones are
        set with the time (linear between the file's stamps), discrete ones at the file's
        input events. ``connected``: whether connections drive other inputs (then every
        communication point stays an input event, as without a file)."""
        self.input_signals = signals
        self._has_inputs = bool(connected)

    def event_setter(self, call):
        """The setter ``call`` (fmi2SetReal, fmi2SetInteger, fmi2SetBoolean) for discrete
        inputs, with the signature of the FMI function: outside Continuous-Time Mode
        (Initialization Mode, Event Mode) it sets them at once; in Continuous-Time Mode,
        where FMI 2.0 forbids it, it keeps a copy of the values, and the next event, the
        input event at the start of the next step (``_do_step``), sets them in Event Mode
        before its event iteration, as fmpy sets a discrete input at an input event."""
        setter = self.raw(call)

        def set_discrete(component, vrs, n, values):
            if not self.in_continuous_time:
                return setter(component, vrs, n, values)
            held = (values._type_ * n)()  # the master's buffer is refilled every step
            ctypes.memmove(held, values, ctypes.sizeof(values._type_) * n)
            self._pending.append((setter, call, vrs, n, held))
            return 0
        return set_discrete

    def _set_pending(self, t):
        """Set the discrete inputs kept in Continuous-Time Mode (in Event Mode now)."""
        pending, self._pending = self._pending, []
        for setter, call, vrs, n, values in pending:
            status = setter(self.component, vrs, n, values)
            if status > 1:
                raise self.error(call, status, t)

    def _load(self, unzipdir):
        from fmpy.fmi2 import FMU2Model

        return fmpy_loader(FMU2Model)(
            guid=self.model.guid, unzipDirectory=unzipdir,
            modelIdentifier=self.model.md.modelExchange.modelIdentifier,
            instanceName=self.instance_name)

    def _new_callbacks(self):
        return self._fmpy_callbacks()  # fmpy's FMU2Model checks fmpy's C types

    # -- the FMI calls the solvers use (status-checked) -----------------------------------

    def _set_time(self, t):
        self._call("fmi2SetTime", self.component, t)
        if self.input_signals is not None:  # continuous inputs move with the time
            # at the instant of an input event already handled: the right limit
            done = self._input_event_at
            after = done is not None and abs(t - done) <= 1e-12 * max(1.0, abs(t))
            self.input_signals.apply(self, t, discrete=False, after_event=after, at_start=True)

    def _get_x(self, px, nx):
        self._call("fmi2GetContinuousStates", self.component, px, nx)

    def _set_x(self, px, nx):
        self._call("fmi2SetContinuousStates", self.component, px, nx)

    def _get_dx(self, pdx, nx):
        self._call("fmi2GetDerivatives", self.component, pdx, nx)

    def _get_z(self, pz, nz):
        self._call("fmi2GetEventIndicators", self.component, pz, nz)

    def _get_nominals(self, p, nx):
        self._call("fmi2GetNominalsOfContinuousStates", self.component, p, nx)

    # -- life cycle -------------------------------------------------------------------------

    def exit_initialization(self):
        super().exit_initialization()
        self._event_iteration(self.time)
        self._call("fmi2EnterContinuousTimeMode", self.component)
        self.in_continuous_time = True
        self._make_solver(self.time)
        if self.nz:
            self._get_z(self._pz, self.nz)

    def _make_solver(self, t0):
        h = self.comm_step or 1.0
        if self.solver_name == "RK4":
            self.solver = _RK4(self, self.nx, self.nz, self.options.get("rk4_step", h / 10.0))
            return
        from fmpy.sundials import CVodeSolver

        kept = self._kept
        self.solver = CVodeSolver(
            nx=self.nx, nz=self.nz, get_x=self._get_x, set_x=kept(self._set_x),
            get_dx=kept(self._get_dx), get_z=kept(self._get_z),
            get_nominals=self._get_nominals, set_time=kept(self._set_time),
            input=_HeldInputs(), startTime=t0,
            maxStep=self.options.get("max_step", h), relativeTolerance=self.options.get(
                "rtol", 1e-6), maxNumSteps=100_000)

    def _kept(self, call):
        """``call`` for CVode's callbacks (the right-hand side, the root function): ctypes
        would print an ``FMUError`` raised there and drop it, and CVode would go on with
        the values left in its buffers. The first is kept instead, no later callback
        reaches the FMU, and ``_do_step`` raises it when CVode returns."""
        def guarded(*args):
            if self._callback_error is None:
                try:
                    call(*args)
                except FMUError as exc:
                    self._callback_error = exc
        return guarded

    def _event_iteration(self, t):
        """fmi2NewDiscreteStates until the FMU needs no more (FMI 2.0 section 3.2.2)."""
        from fmpy.fmi2 import fmi2EventInfo

        info = fmi2EventInfo()
        for _ in range(MAX_EVENT_ITERATIONS):
            # zeroed before every call, as fmpy does: an FMU that never writes the struct
            # (some exporters' do not) then needs no more rounds and has no time event
            ctypes.memset(ctypes.byref(info), 0, ctypes.sizeof(info))
            self._call("fmi2NewDiscreteStates", self.component, ctypes.byref(info))
            if info.terminateSimulation:
                raise self._terminated(t)
            if not info.newDiscreteStatesNeeded:
                break
        else:
            raise self._master_error("fmi2NewDiscreteStates", t,
                                     f"the FMU still set newDiscreteStatesNeeded after "
                                     f"{MAX_EVENT_ITERATIONS} rounds of the event iteration "
                                     "(every call returned fmi2OK or fmi2Warning)")
        self._next_event = info.nextEventTime if info.nextEventTimeDefined else None
        return info

    def _master_error(self, call, t, detail):
        """The ``FMUError`` for a run the master stops though the FMU returned no error
        status: the message says what the master saw, never a status the FMU did not
        return."""
        exc = FMUError(f"FMU {self.name!r} ({self.model.path.name}) at t = {t:.9g} s, in "
                       f"{call}: {detail}; the master stops the run", component=self.name,
                       call=call, time=t)
        exc.status = "stopped by the master"
        exc.fmu = str(self.model.path)
        self.state = "error"
        return exc

    def _terminated(self, t, call="fmi2NewDiscreteStates"):
        """The ``FMUError`` for the FMU's terminateSimulation, returned by ``call``."""
        exc = FMUError(f"FMU {self.name!r} ({self.model.path.name}) requested termination "
                       f"(terminateSimulation) at t = {t:.9g} s", component=self.name,
                       call=call, time=t)
        exc.status = "terminated"
        exc.fmu = str(self.model.path)
        return exc

    def _event(self, t, kind, record=True, file_input=False, at_start=False):
        """One event at ``t``; ``at_start``: the input event of the file at the start time,
        whose left limit is row 0 (only its right limit is recorded)."""
        self.events[kind] += 1
        sink = self.event_sink if record else None
        if sink is not None and not at_start:
            sink(t, "left")
        self._call("fmi2EnterEventMode", self.component)
        self.in_continuous_time = False
        if self._pending:  # discrete inputs the master set in Continuous-Time Mode
            self._set_pending(t)
        if file_input:  # the right limit of the file's inputs, in Event Mode
            self.input_signals.apply(self, t, after_event=True, at_start=True)
            self._input_event_at = t
        self._event_iteration(t)
        self._call("fmi2EnterContinuousTimeMode", self.component)
        self.in_continuous_time = True
        if sink is not None:
            sink(t, "start" if at_start else "right")

    # -- the step -----------------------------------------------------------------------------

    def raw(self, name):
        if name == "fmi2DoStep":
            return self._do_step
        return super().raw(name)

    def do_step(self, t, h):
        self._do_step(self.component, t, h, 1)

    def _do_step(self, component, t, h, no_set_prior=1):
        """Integrate [t, t + h] (the ``fmi2DoStep`` of a co-simulation slave)."""
        self.time = t
        t_end = t + h
        close = 1e-12 * max(1.0, abs(t_end))
        self._set_time(t)
        solver = self.solver
        signals = self.input_signals
        if not self._started:  # an input event of the file at the start time
            self._started = True
            if signals is not None and any(abs(te - t) <= close for te in signals.events):
                self._event(t, "input", file_input=True, at_start=True)
                solver.reset(t)
        if self._has_inputs or self._pending:  # the inputs may jump at t: an input event
            self._event(t, "input", record=False, file_input=signals is not None)
            solver.reset(t)
        time = t
        flag = ctypes.c_int(0)
        terminate = ctypes.c_int(0)
        for _ in range(MAX_EVENTS_PER_STEP):
            if time >= t_end - close:
                break
            t_next = t_end
            nxt = self._next_event
            if nxt is not None and nxt <= time + close:  # a time event now
                self._event(time, "time")
                solver.reset(time)
                continue
            if nxt is not None and nxt < t_next - close:
                t_next = nxt
            time_event = nxt is not None and abs(t_next - nxt) <= close
            nxt_input = signals.next_event(time) if signals is not None else math.inf
            if nxt_input < t_next - close:
                t_next = nxt_input
            input_event = abs(t_next - nxt_input) <= close
            try:
                state_event, _, time = solver.step(time, t_next)
                failed = None
            except FMUError:  # a call of the FMU's failed: its own words, status and state
                raise
            except RuntimeError as exc:  # CVode's failure
                failed = exc
            if self._callback_error is not None:  # a call of the FMU's failed inside CVode
                raise self._callback_error
            if failed is not None:
                raise self._master_error("the integration", time,
                                         f"{self.solver_name} failed: {failed}") from None
            if not state_event and abs(time - t_end) <= close:
                time = t_end
            self._set_time(time)
            step_event = False
            if self.needs_completed:
                self._call("fmi2CompletedIntegratorStep", self.component, 1,
                           ctypes.byref(flag), ctypes.byref(terminate))
                if terminate.value:
                    raise self._terminated(time, "fmi2CompletedIntegratorStep")
                step_event = bool(flag.value)
            input_event = input_event and not state_event
            if time_event or state_event or step_event or input_event:
                kind = ("state" if state_event else "time" if time_event else
                        "input" if input_event else "step")
                self._event(time, kind, file_input=input_event)
                solver.reset(time)
        else:
            raise self._master_error("the integration", time,
                                     f"more than {MAX_EVENTS_PER_STEP} events in one step "
                                     f"[{t:.9g}, {t_end:.9g}] s (chattering?)")
        if self.nz:
            self._get_z(self._pz, self.nz)
        self.time = t_end
        return 0
