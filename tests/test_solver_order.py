"""The Model Exchange solvers by their order, on a time-dependent right-hand side.

The ME test FMU ``me_cos`` (tests/me_fmus.c) has x1' = cos t and x2' = cos t - x2,
closed form x1 = sin t, x2 = (cos t + sin t + e^-t)/2, and a state event where
x1 crosses 1/2 (at t = pi/6, 5 pi/6, 13 pi/6, 17 pi/6 in 10 s). Run through the
master's Model Exchange path (orchestrator.engine.model_exchange):

- RK4 is of fourth order: halving its step divides the error by about 16, in both
  states, one a quadrature of t and one with the state in the right-hand side
  (a stage evaluated at the wrong time or state drops the order);
- the event location converges with it, and at a small step it is exact to the
  solver's error plus the bisection width;
- CVode meets its tolerance on the same model.
"""

import math

import master_fmus as mf
import me_fmus
import numpy as np
import pytest
from tools import needs_compiler

from orchestrator.engine import model_exchange
from orchestrator.engine.master import Master
from orchestrator.engine.preflight import preflight
from orchestrator.engine.ssp import read_system

pytestmark = needs_compiler  # the ME test FMU is compiled from C

STOP = 10.0
CROSSINGS = (math.pi / 6, 5 * math.pi / 6, 13 * math.pi / 6, 17 * math.pi / 6)


def run(tmp_path, step, solver="RK4", options=None):
    ssd = mf.write_ssd(tmp_path, name=f"cos-{solver}-{step}-{options}.ssd",
                       components={"c": me_fmus.cos_fmu()}, connections=[], stop=STOP,
                       step=step)
    system = read_system(ssd)
    report = preflight(system, step=step, stop=STOP, algorithm="gauss-seidel", solver=solver)
    report.raise_for_errors()
    master = Master(system, report.models, report.start_values, algorithm="gauss-seidel",
                    step=step, stop=STOP, order=report.order, solver=solver,
                    solver_options=options)
    result = master.run()
    assert result.error is None, result.error
    return result.recorder.frame()


def errors(df):
    t = df["time"].to_numpy()
    e1 = np.abs(df["c.x1"].to_numpy() - np.sin(t)).max()
    e2 = np.abs(df["c.x2"].to_numpy() - 0.5 * (np.cos(t) + np.sin(t) + np.exp(-t))).max()
    return e1, e2


def first_event_error(df):
    seen = df["c.t_event"].to_numpy()
    first = seen[np.argmax(seen > 0)]
    return abs(first - CROSSINGS[0])


@pytest.fixture(scope="module")
def rk4_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("rk4")
    return {h: run(d, 0.5, options={"rk4_step": h}) for h in (0.5, 0.25, 0.125)}


def test_rk4_is_of_fourth_order_on_a_time_dependent_rhs(rk4_runs):
    errs = {h: errors(df) for h, df in rk4_runs.items()}
    for which in (0, 1):
        e = [errs[h][which] for h in (0.5, 0.25, 0.125)]
        ratios = [e[0] / e[1], e[1] / e[2]]
        print(f"\nx{which + 1}: max errors {e}, ratios {ratios}")
        assert e[2] < 1e-5
        assert all(12.0 < r < 20.0 for r in ratios), (which, e, ratios)


def test_rk4_event_location_converges_with_the_solver(rk4_runs):
    e = [first_event_error(rk4_runs[h]) for h in (0.5, 0.25, 0.125)]
    print(f"\nfirst event time errors {e}")
    assert e[0] < 1e-3
    assert e[0] / e[1] > 8.0 and e[1] / e[2] > 8.0, e


def test_rk4_events_at_a_small_step_are_where_sin_t_crosses_one_half(tmp_path):
    df = run(tmp_path, 0.05, options={"rk4_step": 0.005})
    e1, e2 = errors(df)
    assert max(e1, e2) < 1e-10
    assert df["c.n_events"].iloc[-1] == len(CROSSINGS)
    # each latched crossing time, read where it first appears
    t_event = df["c.t_event"].to_numpy()
    latched = [t_event[i] for i in range(1, len(t_event)) if t_event[i] != t_event[i - 1]]
    assert len(latched) == len(CROSSINGS)
    for got, exact in zip(latched, CROSSINGS, strict=True):
        # the solver's error over |cos t| = sqrt(3)/2 plus the bisection width
        assert abs(got - exact) < 1e-9 + 2 * model_exchange.EVENT_TOL * 10.0
        assert got >= exact - 1e-9  # located at the first point past the crossing


def test_rk4_stage_times_matter(tmp_path):
    """x1' = cos t: with every stage at t the method is Euler's rule and the
    10 s error grows by orders of magnitude (the test above would fail)."""
    right = errors(run(tmp_path, 0.5, options={"rk4_step": 0.125}))[0]
    assert right < 1e-5
    rk4 = model_exchange._RK4._rk4

    def stale(self, t, x, h):
        return x + h * self._f(t, x)  # one stage at t: first order

    try:
        model_exchange._RK4._rk4 = stale
        wrong = errors(run(tmp_path, 0.5, options={"rk4_step": 0.125}))[0]
    finally:
        model_exchange._RK4._rk4 = rk4
    assert wrong > 1000 * right


def test_cvode_meets_its_tolerance_on_the_same_model(tmp_path):
    df = run(tmp_path, 0.05, solver="CVode", options={"rtol": 1e-10})
    e1, e2 = errors(df)
    assert max(e1, e2) < 1e-7
    assert df["c.n_events"].iloc[-1] == len(CROSSINGS)
