"""The Model Exchange path's event machinery and error paths, one behaviour at a time
(orchestrator.engine.model_exchange.MEInstance), on the probe FMU ``me_probe``
(tests/me_fmus.c, MODEL_PROBE: x' = u, every behaviour switched on by a parameter, the
FMU counting what the master asks of it).

Each test drives one instance directly (instantiate, initialise, ``do_step``) and
checks what the FMU saw (its counters), what the master counted and recorded, and the
error it raised, by its exact words: termination requested by the FMU from the event
iteration and from fmi2CompletedIntegratorStep, an event iteration that does not end
(at 999 extra rounds and at 1000), an FMU that never writes fmi2EventInfo, time events
(due at once, inside a step, at its end), state events at the bisection's width and
with an indicator exactly 0 at a sample, step events, file inputs, chattering at the
limit of events per step and one past it, CVode's failure and the solvers' defaults.
"""

import math

import master_fmus as mf
import me_fmus
import numpy as np
import pytest
from tools import needs_compiler

from orchestrator.engine import model_exchange
from orchestrator.engine.errors import ConfigError, FMUError
from orchestrator.engine.fmu import FMUModel
from orchestrator.engine.inputs import InputSignals
from orchestrator.engine.model_exchange import EVENT_TOL, MEInstance

pytestmark = needs_compiler  # the probe is compiled from C

NO_EVENTS = {"time": 0, "state": 0, "step": 0, "input": 0}


@pytest.fixture
def probe():
    """``probe(params, ...)``: an initialised MEInstance of the probe; closed after the test."""
    made = []

    def start(params=None, solver="RK4", options=None, step=0.1, lean=False, inputs=None,
              connected=False, t0=0.0, **kwargs):
        model = FMUModel.load(me_fmus.probe_fmu(lean))
        inst = MEInstance(model, "probe", solver=solver, options=options, step=step, **kwargs)
        made.append(inst)
        if inputs is not None:  # {name: (times, values)} read as from a file
            times = next(iter(inputs.values()))[0]
            inst.use_inputs(InputSignals(model, times, {n: v for n, (_, v) in inputs.items()}),
                            connected)
        inst.instantiate()
        inst.set_values({name: float(value) for name, value in (params or {}).items()})
        inst.setup(t0)
        inst.enter_initialization()
        inst.exit_initialization()
        return inst

    yield start
    for inst in made:
        inst.close()


def held(u=1.0):
    """u from a file, constant: the instance then has no input event at its steps."""
    return {"u": ([0.0, 100.0], [u, u])}


def read(inst, *names):
    values = inst.fmu.getReal([inst.model.variables[n].valueReference for n in names])
    return values[0] if len(names) == 1 else values


def run(inst, stop, step=0.1, t0=0.0):
    for k in range(round((stop - t0) / step)):
        inst.do_step(t0 + k * step, step)


# -- termination and the event iteration ------------------------------------------------

def test_termination_requested_in_the_event_iteration(probe):
    inst = probe({"t_first": 0.25, "t_term": 0.25})
    inst.do_step(0.0, 0.1)
    inst.do_step(0.1, 0.1)
    with pytest.raises(FMUError) as err:
        inst.do_step(0.2, 0.1)  # the time event at 0.25 asks to terminate
    e = err.value
    assert str(e) == ("FMU 'probe' (me_probe.fmu) requested termination "
                      "(terminateSimulation) at t = 0.25 s")
    assert (e.status, e.call, e.component, e.time) == (
        "terminated", "fmi2NewDiscreteStates", "probe", 0.25)
    assert e.fmu == str(inst.model.path)


def test_termination_requested_at_an_input_event(probe):
    inst = probe({"t_term": 0.3})
    run(inst, 0.3)
    with pytest.raises(FMUError) as err:
        inst.do_step(0.3, 0.1)  # u may jump at 0.3: an input event, where it terminates
    assert str(err.value).endswith("requested termination (terminateSimulation) at t = 0.3 s")
    assert err.value.call == "fmi2NewDiscreteStates"


def test_termination_requested_after_an_integrator_step(probe):
    inst = probe({"t_term_step": 0.25})
    run(inst, 0.2)
    assert read(inst, "n_completed") == 2  # one integrator step per communication step
    with pytest.raises(FMUError) as err:
        inst.do_step(0.2, 0.1)
    e = err.value
    assert str(e) == ("FMU 'probe' (me_probe.fmu) requested termination "
                      "(terminateSimulation) at t = 0.3 s")
    assert (e.status, e.call) == ("terminated", "fmi2CompletedIntegratorStep")
    assert e.time == pytest.approx(0.3, abs=1e-15)


def test_an_fmu_that_needs_no_completed_integrator_step_is_not_asked(probe):
    """completedIntegratorStepNotNeeded: never called, so its termination is never seen."""
    inst = probe({"t_term_step": 0.25, "step_at": 0.05}, lean=True)
    assert not inst.needs_completed
    run(inst, 1.0)
    assert read(inst, "n_completed") == 0
    assert inst.events["step"] == 0
    assert read(inst, "x") == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("rounds", [0, 3, 999])
def test_the_event_iteration_runs_until_the_fmu_needs_no_more_rounds(probe, rounds):
    inst = probe({"rounds": rounds})
    assert read(inst, "n_calls") == rounds + 1  # after initialisation
    inst.do_step(0.0, 0.1)  # the input event at t = 0 (u may jump there)
    assert read(inst, "n_calls") == 2 * (rounds + 1)
    assert inst.events == {**NO_EVENTS, "input": 1}


def test_an_event_iteration_that_never_ends_is_stopped_at_1000_rounds(probe):
    with pytest.raises(FMUError) as err:
        probe({"rounds": 1000})
    e = err.value
    assert str(e) == (
        "FMU 'probe' (me_probe.fmu) at t = 0 s, in fmi2NewDiscreteStates: the FMU still set "
        "newDiscreteStatesNeeded after 1000 rounds of the event iteration (every call "
        "returned fmi2OK or fmi2Warning); the master stops the run")
    assert (e.status, e.call, e.component, e.time) == (
        "stopped by the master", "fmi2NewDiscreteStates", "probe", 0.0)
    assert e.fmu.endswith("me_probe.fmu")


def test_the_event_iteration_stops_at_1000_rounds_in_a_step_too(probe):
    inst = probe({"t_first": 0.15, "rounds": 0})
    inst.do_step(0.0, 0.1)
    inst.set_values({"rounds": 1000.0})  # a fixed parameter set again: the probe allows it
    with pytest.raises(FMUError) as err:
        inst.do_step(0.1, 0.1)
    assert "at t = 0.1 s, in fmi2NewDiscreteStates" in str(err.value)
    assert inst.state == "error"  # close() then frees the instance


def test_an_fmu_that_never_writes_the_event_info(probe):
    """The struct is zeroed before every call: no more rounds, no time event, no
    termination, whatever the FMU would have said."""
    inst = probe({"silent": 1, "rounds": 5, "t_first": 0.25, "t_term": 0.0})
    assert read(inst, "n_calls") == 1
    run(inst, 1.0)
    assert read(inst, "n_calls") == 1 + 10  # one round at each step's input event
    assert inst.events == {**NO_EVENTS, "input": 10}
    assert read(inst, "x") == pytest.approx(1.0, abs=1e-12)


# -- time events ---------------------------------------------------------------------------

def test_time_events_inside_steps_and_at_their_ends(probe):
    inst = probe({"t_first": 0.25, "dt_event": 0.25}, inputs=held())
    seen = []
    inst.event_sink = lambda t, limit: seen.append((round(t, 12), limit))
    run(inst, 1.0)
    assert read(inst, "n_time") == 4
    assert inst.events == {**NO_EVENTS, "time": 4}
    assert seen == [(t, limit) for t in (0.25, 0.5, 0.75, 1.0) for limit in ("left", "right")]
    assert inst.time == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("solver", ["RK4", "CVode"])
def test_a_time_event_at_the_start_is_handled_before_integrating(probe, solver):
    inst = probe({"t_first": 0.0}, inputs=held(), solver=solver)
    assert read(inst, "n_time") == 0  # announced at initialisation, not handled there
    seen = []
    inst.event_sink = lambda t, limit: seen.append((t, limit))
    inst.do_step(0.0, 0.1)
    assert read(inst, "n_time") == 1
    assert inst.events == {**NO_EVENTS, "time": 1}
    assert seen == [(0.0, "left"), (0.0, "right")]
    assert read(inst, "n_completed") == 1  # then one integrator step, not one of length 0
    assert read(inst, "x") == pytest.approx(0.1, abs=1e-12)


def test_input_events_are_counted_and_not_recorded(probe):
    inst = probe({"t_first": 0.25})
    seen = []
    inst.event_sink = lambda t, limit: seen.append((round(t, 12), limit))
    run(inst, 0.5)
    assert inst.events == {**NO_EVENTS, "input": 5, "time": 1}
    assert seen == [(0.25, "left"), (0.25, "right")]


def test_file_inputs_continuous_and_with_a_jump(probe):
    """u from a file: a ramp (x = t^2/2, exact under RK4), then a jump at 0.5 inside a
    step, an input event there: u's right limit from 0.5 on."""
    inst = probe(inputs={"u": ([0.0, 0.5, 0.5, 1.0], [0.0, 0.5, -1.0, -1.0])},
                 options={"rk4_step": 0.1}, step=1.0)
    inst.do_step(0.0, 1.0)
    assert read(inst, "x") == pytest.approx(0.125 - 0.5, abs=1e-12)
    assert inst.events == {**NO_EVENTS, "input": 1}  # the file's jump, no step event
    connected = probe(inputs=held(), connected=True)
    run(connected, 0.3)
    assert connected.events == {**NO_EVENTS, "input": 3}  # every step: connections


@pytest.mark.parametrize("connected", [False, True])
def test_a_discrete_file_input_is_set_in_event_mode_only(probe, connected):
    """d jumps at 0.25 (inside a step) and 0.5 (a communication point); the probe
    refuses d in Continuous-Time Mode (FMI 2.0) and latches the value seen at events."""
    table = {"u": ([0.0, 0.25, 0.5, 0.5, 1.0], [1.0, 1.0, 1.0, 2.0, 2.0]),
             "d": ([0.0, 0.25, 0.5, 0.5, 1.0], [0.0, 1.0, 1.0, 2.0, 2.0])}
    inst = probe(inputs=table, connected=connected, options={"rk4_step": 0.05}, step=0.25)
    seen = []
    for k in range(3):
        inst.do_step(0.25 * k, 0.25)
        seen.append(read(inst, "d_ev"))
    assert seen == [1.0, 2.0, 2.0]  # the right limits, at the events at 0.25 and 0.5
    # u: 1 until 0.5, 2 from there on (the right limit from the event on)
    assert read(inst, "x") == pytest.approx(0.5 + 2 * 0.25, abs=1e-12)
    assert inst.events["input"] == (2 + 3 if connected else 2)


# -- state events ----------------------------------------------------------------------------

@pytest.mark.parametrize("z_at", [0.3, 0.1 * math.pi, 0.7071, 0.123456789])
def test_a_state_event_is_located_to_the_bisection_width(probe, z_at):
    inst = probe({"z_at": z_at}, options={"rk4_step": 1.0}, step=1.0, inputs=held())
    seen = []
    inst.event_sink = lambda t, limit: seen.append((t, limit))
    inst.do_step(0.0, 1.0)
    t_state = read(inst, "t_state")
    assert read(inst, "n_state") == 1
    assert 0.0 < t_state - z_at <= EVENT_TOL  # the first point past the crossing
    assert inst.events == {**NO_EVENTS, "state": 1}
    assert seen == [(t_state, "left"), (t_state, "right")]
    assert read(inst, "x") == pytest.approx(1.0, abs=1e-12)


def test_a_late_state_event_is_located_to_its_relative_width(probe):
    """At t = 100.3 the width is 1e-12 t (an absolute 1e-12 s is below the spacing of
    the doubles there: the bisection would not end)."""
    inst = probe({"z_at": 0.3}, options={"rk4_step": 1.0}, step=1.0, t0=100.0, inputs=held())
    inst.do_step(100.0, 1.0)
    assert read(inst, "n_state") == 1
    assert 0.0 < read(inst, "t_state") - 100.3 <= EVENT_TOL * 100.3 + 1e-13


@pytest.mark.parametrize(("rk4_step", "where"), [(0.25, "a sample"), (1.0, "a bisection point")])
def test_an_indicator_exactly_zero_is_not_yet_past_the_crossing(probe, rk4_step, where):
    """z = x - 1/2 is 0.0 exactly at t = 1/2 (RK4 is exact on x' = 1, 1/2 is a sample or
    the first midpoint): the event is the first point with z > 0, and the FMU sees it."""
    inst = probe({"z_at": 0.5}, options={"rk4_step": rk4_step}, step=1.0, inputs=held())
    inst.do_step(0.0, 1.0)
    inst.do_step(1.0, 1.0)
    assert read(inst, "n_state") == 1, where
    assert 0.0 < read(inst, "t_state") - 0.5 <= EVENT_TOL, where
    assert inst.events["state"] == 1


def test_a_step_event(probe):
    inst = probe({"step_at": 0.35}, inputs=held())
    run(inst, 1.0)
    assert read(inst, "step_done") == 1
    assert inst.events == {**NO_EVENTS, "step": 1}
    assert read(inst, "n_completed") == 10


# -- chattering ---------------------------------------------------------------------------------

LIMIT = 100  # MAX_EVENTS_PER_STEP for the two tests below (10 000 events take seconds)


def test_events_per_step_up_to_the_limit(probe, monkeypatch):
    monkeypatch.setattr(model_exchange, "MAX_EVENTS_PER_STEP", LIMIT)
    n = LIMIT - 1  # one more pass of the loop ends the step
    inst = probe({"t_first": 1.0 / n, "dt_event": 1.0 / n}, options={"rk4_step": 1.0},
                 step=1.0)
    inst.do_step(0.0, 1.0)
    assert inst.events == {**NO_EVENTS, "time": n, "input": 1}
    assert read(inst, "n_time") == n


def test_chattering_past_the_limit_stops_the_run(probe, monkeypatch):
    monkeypatch.setattr(model_exchange, "MAX_EVENTS_PER_STEP", LIMIT)
    n = LIMIT
    inst = probe({"t_first": 1.0 / n, "dt_event": 1.0 / n}, options={"rk4_step": 1.0},
                 step=1.0)
    with pytest.raises(FMUError) as err:
        inst.do_step(0.0, 1.0)
    e = err.value
    assert str(e) == (f"FMU 'probe' (me_probe.fmu) at t = 1 s, in the integration: more than "
                      f"{n} events in one step [0, 1] s (chattering?); the master stops the run")
    assert (e.status, e.call) == ("stopped by the master", "the integration")
    assert inst.state == "error"


# -- the solvers ------------------------------------------------------------------------------

def test_cvode_failing_stops_the_run_with_its_words(probe):
    inst = probe({"z_at": 0.5}, solver="CVode", inputs={"u": ([0.0, 1.0], [math.nan] * 2)})
    with pytest.raises(FMUError) as err:
        inst.do_step(0.0, 0.1)
    e = err.value
    assert str(e).startswith("FMU 'probe' (me_probe.fmu) at t = 0 s, in the integration: "
                             "CVode failed: CVode error (code ")
    assert str(e).endswith("; the master stops the run")
    assert (e.status, e.call, e.time) == ("stopped by the master", "the integration", 0.0)


@pytest.mark.parametrize(("solver", "logging_on"), [("RK4", None), ("RK4", False),
                                                    ("CVode", True)])
def test_a_failing_call_inside_a_step_is_the_fmus_error(probe, solver, logging_on):
    """fmi2GetDerivatives returns fmi2Error from t = 0.25 on: the run stops with that
    error (its words, status and call; the step's start), not the solver's, and with
    CVode not later (its right-hand side is a ctypes callback, where an exception would
    be printed and dropped)."""
    logging = {} if logging_on is None else {"logging_on": logging_on}  # None: the default
    inst = probe({"t_fail": 0.25}, solver=solver, **logging)
    run(inst, 0.2)
    with pytest.raises(FMUError) as err:
        inst.do_step(0.2, 0.1)
    e = err.value
    said = "" if logging_on is False else ": probe: the derivatives fail from t_fail on"
    assert str(e) == ("FMU 'probe' (me_probe.fmu) returned fmi2Error from "
                      f"fmi2GetDerivatives at t = 0.2 s{said}")
    assert (e.status, e.call, e.time) == ("fmi2Error", "fmi2GetDerivatives", 0.2)
    assert inst.state == "error"


def test_cvode_may_take_many_internal_steps_in_one_communication_step(probe):
    """1000 internal steps of at most 1 ms in a step of 1 s (CVode's own limit is 500)."""
    inst = probe({"z_at": 0.5}, solver="CVode", options={"max_step": 1e-3}, step=1.0,
                 inputs=held())
    inst.do_step(0.0, 1.0)
    assert read(inst, "x") == pytest.approx(1.0, abs=1e-9)
    assert inst.events == {**NO_EVENTS, "state": 1}


def test_the_solvers_defaults(probe):
    assert probe(step=0.5).solver.h == 0.05  # RK4: a tenth of the communication step
    assert probe(step=None).solver.h == 0.1  # no step given: of 1 s
    assert probe(options={"rk4_step": 0.03}).solver.h == 0.03

    def cvode(options, step=0.5):
        inst = probe({"z_at": 0.3}, solver="CVode", options=options, step=step,
                     inputs={"u": ([0.0, 0.4, 0.4, 2.0], [1.0, -3.0, 2.0, 0.5])})
        run(inst, 2.0, 0.5)
        return read(inst, "x", "t_state")

    default = cvode({})
    # rtol 1e-6 and at most one communication step per internal step, by default
    assert default == cvode({"rtol": 1e-6, "max_step": 0.5})
    assert default != cvode({"rtol": 1.1e-6, "max_step": 0.5})
    assert default != cvode({"rtol": 1e-6, "max_step": 0.25})
    assert cvode({}, step=None) == cvode({"rtol": 1e-6, "max_step": 1.0}, step=None)


def test_the_instance_before_its_first_step(probe):
    inst = probe()
    assert (inst.nx, inst.nz, inst.needs_completed) == (1, 1, True)
    assert inst.events == NO_EVENTS
    assert inst.event_sink is None and inst.input_signals is None
    assert inst.raw("fmi2DoStep")(inst.component, 0.0, 0.1, 1) == 0
    assert inst.time == 0.1
    assert inst.raw("fmi2GetReal") is inst._f["fmi2GetReal"]


def test_an_fmu_without_model_exchange(tmp_path):
    cs_only = mf.variant(me_fmus.probe_fmu(), "probe_cs", edit_xml=lambda x: x.replace(
        '<ModelExchange modelIdentifier="me_probe"/>',
        '<CoSimulation modelIdentifier="me_probe"/>'))
    with pytest.raises(ConfigError) as err:
        MEInstance(FMUModel.load(cs_only), "p")
    assert str(err.value) == ("FMU 'p' (probe_cs.fmu) has no ModelExchange interface")
    with pytest.raises(ConfigError, match="unknown Model Exchange solver 'Euler'"):
        MEInstance(FMUModel.load(cs_only), "p", solver="Euler")


def test_rk4_keeps_no_history_and_ends_each_step_at_its_end(probe):
    """Sub-steps of unequal rounding still end at the communication point."""
    inst = probe(options={"rk4_step": 0.03}, step=0.1, inputs=held())
    ends = []
    for k in range(10):
        inst.do_step(k * 0.1, 0.1)
        ends.append(inst.time)
    np.testing.assert_array_equal(ends, [k * 0.1 + 0.1 for k in range(10)])
    assert read(inst, "x") == pytest.approx(1.0, abs=1e-12)
