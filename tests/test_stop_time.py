"""A stop time that is not a whole number of communication steps (``grid.step_grid``):
n whole steps on t0 + k h, then one last, shorter step to the stop time for every
component and a row there, as ``fmpy.simulate_fmu`` ends a run; a Co-Simulation FMU
without canHandleVariableCommunicationStepSize ends at t0 + n h, as in fmpy. With the C
test FMUs of foreign_fmus (the counter: x += u h, count += 1 per step; the switch, Model
Exchange) against fmpy and the closed form."""

import logging

import fmpy
import foreign_fmus as ff
import master_fmus as mf
import numpy as np
import pandas as pd
import pytest
from tools import needs_compiler

from orchestrator.engine import grid as G
from orchestrator.engine import master as M
from orchestrator.engine.errors import ConfigError
from orchestrator.engine.preflight import preflight
from orchestrator.engine.recording import CsvStream, StreamRecorder, kept
from orchestrator.engine.simulate import simulate
from orchestrator.engine.single import simulate_fmu
from orchestrator.engine.ssp import read_system
from orchestrator.engine.steploop import ENV

pytestmark = needs_compiler  # the FMUs are compiled from C


def fmpy_frame(path, **kwargs):
    return pd.DataFrame(fmpy.simulate_fmu(str(path), **kwargs))


def counter_closed_form(stop, h):
    """The counter with u = 1 from 0: the times t0 + k h then stop, x = t, count = k."""
    n = int(np.floor(stop / h + 1e-9))
    t = [k * h for k in range(n + 1)]
    if stop - t[-1] > 1e-9:
        t.append(stop)
    return np.array(t), np.arange(len(t), dtype=float)


# -- the grid ------------------------------------------------------------------------------

@pytest.mark.parametrize(("start", "stop", "step", "expected"), [
    (0.0, 1.0, 0.1, (10, 0.0)),  # 10.000000000000002 h: whole within the tolerance
    (0.0, 1.0 + 1e-12, 0.1, (10, 0.0)),
    (0.3, 100.3, 0.1, (1000, 0.0)),
    (0.0, 1.0, 0.3, (3, 1.0 - 3 * 0.3)),
    (0.0, 0.37, 0.1, (3, 0.37 - 3 * 0.1)),  # 3.7 steps: no longer rounded up to 4
    (0.0, 1.0 - 1e-6, 0.1, (9, (1.0 - 1e-6) - 9 * 0.1)),
])
def test_step_grid(start, stop, step, expected):
    assert G.step_grid(start, stop, step) == expected


def test_shorter_than_one_step_is_one_short_step_and_no_duration_is_refused():
    """A run shorter than one step is no whole step and one step of stop - start (fmpy
    takes it; tests/test_short_runs.py); a stop time not after the start is refused."""
    assert G.step_grid(0.0, 0.07, 0.1) == (0, 0.07)
    for stop in (0.0, -0.05):
        with pytest.raises(ConfigError, match="the stop time must be after the start time"):
            G.step_grid(0.0, stop, 0.1)


# -- Co-Simulation --------------------------------------------------------------------------

@pytest.mark.parametrize("loop", ["c", "python"])
def test_stop_not_on_the_grid_ends_at_the_stop_time_like_fmpy(monkeypatch, loop):
    if loop == "python":
        monkeypatch.setenv(ENV, "python")
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.3)
    assert sim.complete, sim.error
    assert sim.config["loop"] == loop
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.3)
    t, count = counter_closed_form(1.0, 0.3)
    assert len(ours) == len(theirs) == 5
    assert ours["time"].iloc[-1] == 1.0  # exactly the stop time
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["time"], t, rtol=0, atol=1e-12)
    for col in ("x", "F", "count"):
        np.testing.assert_allclose(ours[col], theirs[col].astype(float), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["x"], t, rtol=0, atol=1e-12)  # x = t
    np.testing.assert_array_equal(ours["count"], count)  # four steps, the last 0.1 s
    assert (sim.config["n_steps"], sim.config["steps_done"]) == (4, 4)


def test_the_compiled_and_the_python_loop_are_bit_identical_with_a_last_step(monkeypatch):
    path = ff.counter_fmu()
    c = simulate_fmu(path, stop_time=2.05, step=0.1)
    monkeypatch.setenv(ENV, "python")
    py = simulate_fmu(path, stop_time=2.05, step=0.1)
    assert (c.config["loop"], py.config["loop"]) == ("c", "python")
    assert len(c.timeseries) == 22 and c.timeseries["time"].iloc[-1] == 2.05
    pd.testing.assert_frame_equal(c.timeseries, py.timeseries, check_exact=True)


def test_a_ratio_of_3_7_does_not_overshoot():
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=0.37, step=0.1)
    assert sim.complete, sim.error
    df = sim.timeseries
    theirs = fmpy_frame(path, stop_time=0.37, output_interval=0.1)
    assert df["time"].iloc[-1] == 0.37 and df["time"].max() <= 0.37  # was 0.4
    assert len(df) == len(theirs) == 5
    np.testing.assert_allclose(df["x"], theirs["x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["x"].iloc[-1], 0.37, rtol=0, atol=1e-12)
    assert df["count"].iloc[-1] == 4


@pytest.mark.parametrize("stop", [1.0, 1.0 + 1e-12])
def test_a_whole_multiple_keeps_its_grid_bit_for_bit(stop):
    """Within the tolerance: the grid t0 + k h and no extra row; x is the FMU's own sum
    x += u h, so its bits are known without running anything of ours."""
    sim = simulate_fmu(ff.counter_fmu(), stop_time=stop, step=0.1)
    df = sim.timeseries
    assert len(df) == 11 and (sim.config["n_steps"], sim.config["steps_done"]) == (10, 10)
    assert df["time"].tolist() == [0.0 + k * 0.1 for k in range(11)]
    x, expected = 0.0, [0.0]
    for _ in range(10):
        x += 1.0 * 0.1
        expected.append(x)
    assert df["x"].tolist() == expected


def test_without_variable_step_size_it_ends_at_the_last_whole_step_like_fmpy(tmp_path, caplog):
    path = ff.counter_fmu("fixed_step")
    with caplog.at_level(logging.INFO, logger="orchestrator.engine.master"):
        sim = simulate_fmu(path, stop_time=1.0, step=0.3)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.3)
    assert len(ours) == len(theirs) == 4  # fmpy stops at 0.9 s too
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-12)
    assert (sim.config["n_steps"], sim.config["steps_done"]) == (3, 3)
    assert any("the run ends at t0 + 3 h = 0.9 s" in r.getMessage()
               and "canHandleVariableCommunicationStepSize" in r.getMessage()
               for r in caplog.records)
    ssd = mf.write_ssd(tmp_path, components={"a": path}, connections=[], stop=1.0, step=0.3)
    report = preflight(read_system(ssd), step=0.3, stop=1.0)
    (check,) = [c for c in report.checks if c.check == "stop time"]
    assert check.status == "warning"
    assert check.detail == (
        "1 s is not a whole number of steps of 0.3 s, and component 'a' cannot take a "
        "shorter last step (canHandleVariableCommunicationStepSize is not true); the run "
        "ends at t0 + 3 h = 0.9 s, as fmpy ends it")


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_every_component_of_a_system_takes_the_last_step(tmp_path, algorithm):
    """a.x = t drives b.u (b steps first: a.x has no feedthrough; Jacobi: the outputs at
    t_k): b.x = sum of a.x(t_k) h_k, the last h_k = 0.1 s."""
    counter = ff.counter_fmu()
    ssd = mf.write_ssd(tmp_path, components={"a": counter, "b": counter},
                       connections=[("a.x", "b.u")], stop=1.0, step=0.3)
    sim = simulate(ssd, algorithm=algorithm, stop_time=1.0, step=0.3)
    assert sim.complete, sim.error
    df = sim.timeseries
    np.testing.assert_allclose(df["time"], [0.0, 0.3, 0.6, 0.9, 1.0], rtol=0, atol=1e-12)
    assert df["time"].iloc[-1] == 1.0
    np.testing.assert_allclose(df["a.x"], df["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["b.x"].iloc[-1], 0.3 * (0.0 + 0.3 + 0.6) + 0.1 * 0.9,
                               rtol=0, atol=1e-12)
    assert df["a.count"].tolist() == df["b.count"].tolist() == [0, 1, 2, 3, 4]


def test_an_output_interval_keeps_the_row_at_the_stop_time():
    sim = simulate_fmu(ff.counter_fmu(), stop_time=1.05, step=0.1, output_interval=0.2)
    assert sim.complete, sim.error
    np.testing.assert_allclose(sim.timeseries["time"], [0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.05],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.timeseries["x"], sim.timeseries["time"], rtol=0, atol=1e-12)
    assert kept(0, 5, 2, None).tolist() == [0, 2, 4]
    assert kept(0, 5, 2, 4).tolist() == [0, 2, 4]  # on the interval's grid: once
    assert kept(3, 4, 2, 6).tolist() == [1, 3]  # rows 4 and 6
    assert kept(3, 3, 2, 5).tolist() == [1, 2]  # rows 4 and 5 (5: the stop time's, last)


@pytest.mark.parametrize("loop", ["c", "python"])
def test_the_streaming_recorder_writes_the_row_at_the_stop_time(tmp_path, monkeypatch, loop):
    """Chunks of 3 rows: the last, shorter step lands in a chunk of its own."""
    if loop == "python":
        monkeypatch.setenv(ENV, "python")
    path = ff.counter_fmu()
    ssd = mf.write_ssd(tmp_path, components={"a": path}, connections=[], stop=1.0, step=0.3)
    system = read_system(ssd)
    report = preflight(system, step=0.3, stop=1.0)
    sinks = []

    def factory(columns, n_rows, units=None, order=None):
        sinks.append(CsvStream(tmp_path / "stream.csv", order))
        return StreamRecorder(columns, n_rows, units=units, order=order, sink=sinks[-1],
                              keep=["time"], chunk=3)

    master = M.Master(system, report.models, report.start_values, step=0.3, stop=1.0,
                      recorder_factory=factory)
    res = master.run()
    sinks[0].close()
    assert res.complete and res.loop == loop and res.n_steps == res.steps_done == 4
    df = pd.read_csv(tmp_path / "stream.csv")
    whole = M.Master(system, report.models, report.start_values, step=0.3, stop=1.0).run()
    assert sinks[0].rows == 5 and df["time"].iloc[-1] == 1.0
    np.testing.assert_array_equal(df.to_numpy(), whole.recorder.table())
    np.testing.assert_array_equal(res.recorder.column("time"), df["time"])


# -- Model Exchange -------------------------------------------------------------------------

def test_model_exchange_integrates_to_the_stop_time():
    """The switch: x = t, then x' = -2 from x = 0.55; x(1) = 0.55 - 2 * 0.45 = -0.35."""
    path = ff.switch_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.3)
    assert sim.complete, sim.error
    df = sim.timeseries
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.3)
    assert df["time"].iloc[-1] == 1.0 and len(df) == len(theirs)
    np.testing.assert_allclose(df["time"], theirs["time"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(df["x"], theirs["x"], rtol=0, atol=1e-6)
    assert df["x"].iloc[-1] == pytest.approx(-0.35, abs=1e-6)


def test_an_input_event_inside_the_last_step_cuts_it_like_fmpy(tmp_path):
    """u jumps from 1 to 3 at 0.95 s, inside the last step [0.9, 1.0]: cut there."""
    from fmpy.util import read_csv

    csv = tmp_path / "in.csv"
    csv.write_text("time,u\n0,1\n0.95,1\n0.95,3\n1,3\n")
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.3, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.3, input=read_csv(str(csv)))
    np.testing.assert_allclose(ours["time"], [0, 0.3, 0.6, 0.9, 0.95, 1.0], rtol=0, atol=1e-12)
    assert len(ours) == len(theirs) and sim.config["cuts"] == 1
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-12)
    assert ours["x"].iloc[-1] == pytest.approx(0.95 + 3 * 0.05, abs=1e-12)


def test_model_exchange_without_event_rows_still_records_the_stop_time():
    """fmpy 0.3.32 with record_events=False samples a Model Exchange FMU only on its output
    grid and so leaves out the row at a stop time off it; ours keeps it."""
    sim = simulate_fmu(ff.switch_fmu(), stop_time=1.0, step=0.3, record_events=False)
    assert sim.complete, sim.error
    np.testing.assert_allclose(sim.timeseries["time"], [0, 0.3, 0.6, 0.9, 1.0], rtol=0,
                               atol=1e-12)
    assert sim.timeseries["x"].iloc[-1] == pytest.approx(-0.35, abs=1e-6)
