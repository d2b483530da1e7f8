"""A run shorter than one communication step (``grid.step_grid``: no whole step, then one
step of stop - start), as ``fmpy.simulate_fmu`` takes it: Co-Simulation in both loop
settings, Model Exchange with a state event inside that step, a system under Gauss-Seidel
and Jacobi, and the Co-Simulation FMU that may take no step of another size (refused: fmpy
takes no step at all). The C test FMUs of foreign_fmus, against fmpy and closed forms."""

import fmpy
import foreign_fmus as ff
import master_fmus as mf
import numpy as np
import pandas as pd
import pytest
from tools import needs_compiler

from orchestrator.engine import master as M
from orchestrator.engine.errors import ConfigError
from orchestrator.engine.preflight import preflight
from orchestrator.engine.simulate import simulate
from orchestrator.engine.single import simulate_fmu
from orchestrator.engine.ssp import read_system
from orchestrator.engine.steploop import ENV

pytestmark = needs_compiler  # the FMUs are compiled from C


def fmpy_frame(path, **kwargs):
    return pd.DataFrame(fmpy.simulate_fmu(str(path), **kwargs))


@pytest.mark.parametrize("loop", ["default", "python"])
def test_a_cs_run_shorter_than_one_step_is_one_step_like_fmpy(monkeypatch, loop):
    """stop 0.2 s with steps of 0.3 s: one step of 0.2 s, x = u t = 0.2, count 1. The
    compiled loop has no whole step to take: the Python loop takes the one step."""
    if loop == "python":
        monkeypatch.setenv(ENV, "python")
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=0.2, step=0.3)
    assert sim.complete, sim.error
    assert sim.config["loop"] == "python"
    assert (sim.config["n_steps"], sim.config["steps_done"]) == (1, 1)
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=0.2, output_interval=0.3)
    assert ours["time"].tolist() == [0.0, 0.2]
    assert len(theirs) == 2
    for col in ours.columns:
        np.testing.assert_allclose(ours[col].astype(float), theirs[col].astype(float),
                                   rtol=0, atol=1e-12, err_msg=col)
    assert ours["x"].tolist() == [0.0, 0.2] and ours["count"].tolist() == [0, 1]


def test_an_me_run_shorter_than_one_step_has_its_state_event_like_fmpy():
    """The switch with u = 4: x = 4 t reaches 0.55 at t = 0.1375, then x' = -8:
    x(0.2) = 0.55 - 8 * 0.0625 = 0.05; the event's two limits inside the one step."""
    path = ff.switch_fmu()
    sim = simulate_fmu(path, stop_time=0.2, step=0.3, params={"u": 4.0})
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=0.2, output_interval=0.3, start_values={"u": 4.0},
                        output=["x", "mode"])
    assert len(ours) == len(theirs) == 4  # t0, the event's left and right limits, stop
    np.testing.assert_allclose(ours["time"], [0.0, 0.1375, 0.1375, 0.2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-6)
    for col in ("x", "mode"):
        np.testing.assert_allclose(ours[col], theirs[col], rtol=0, atol=1e-5, err_msg=col)
    assert ours["mode"].tolist() == [0.0, 0.0, 1.0, 1.0]
    assert ours["x"].iloc[-1] == pytest.approx(0.05, abs=1e-6)
    assert sim.config["events"] == 1


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_every_component_of_a_system_takes_the_one_step(tmp_path, algorithm):
    """a.F = 2 a.u = 2 drives b.u: b.x = 2 * 0.2 after the one step of 0.2 s."""
    counter = ff.counter_fmu()
    ssd = mf.write_ssd(tmp_path, components={"a": counter, "b": counter},
                       connections=[("a.F", "b.u")], stop=0.2, step=0.3)
    sim = simulate(ssd, algorithm=algorithm)
    assert sim.complete, sim.error
    df = sim.timeseries
    assert df["time"].tolist() == [0.0, 0.2]
    np.testing.assert_allclose(df["a.x"], [0.0, 0.2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(df["b.x"], [0.0, 0.4], rtol=0, atol=1e-15)
    assert df["a.count"].tolist() == df["b.count"].tolist() == [0, 1]
    (check,) = [c for c in sim.preflight if c["check"] == "stop time"]
    assert check["status"] == "warning"
    assert "it takes one step of 0.2 s to 0.2 s" in check["detail"]


def test_a_fixed_step_fmu_with_no_whole_step_is_refused(tmp_path):
    """canHandleVariableCommunicationStepSize="false": fmpy would take no step at all (its
    result is the row at t0 alone); ours refuses the run, naming the step that would run."""
    path = ff.counter_fmu("fixed_step")
    theirs = fmpy_frame(path, stop_time=0.2, output_interval=0.3)
    assert theirs["time"].tolist() == [0.0]
    ssd = mf.write_ssd(tmp_path, components={"a": path}, connections=[], stop=0.2, step=0.3)
    system = read_system(ssd)
    report = preflight(system, step=0.3, stop=0.2)
    (check,) = [c for c in report.checks if c.check == "stop time"]
    assert check.status == "error"
    assert check.detail.endswith("component 'a' cannot take a step of another size "
                                 "(canHandleVariableCommunicationStepSize is not true); give a "
                                 "step of at most 0.2 s (--step)")
    with pytest.raises(ConfigError, match="give a step of at most 0.2 s"):
        M.Master(system, report.models, report.start_values, step=0.3, stop=0.2)
    ok = simulate_fmu(path, stop_time=0.2, step=0.2)  # the step the message names
    assert ok.complete and ok.timeseries["x"].tolist() == [0.0, 0.2]
