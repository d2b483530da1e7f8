"""The master on FMUs with other exporters' habits (tests/foreign_fmus.py), compared with
fmpy.simulate_fmu on the same FMU or with the closed form: an FMU that never writes
fmi2EventInfo, a state event inside a step recorded at its instant (left and right
limits), an output interval finer than the step, inputs of each variability from a CSV
(one FMU and a system), and ``simulate MODEL.fmu`` without an SSP."""

import json
import math
import re

import fmpy
import foreign_fmus as ff
import master_fmus as mf
import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv
from tools import needs_compiler

from orchestrator import cli
from orchestrator.engine.errors import ConfigError, FMUError
from orchestrator.engine.inputs import InputSignals, read_input_csv
from orchestrator.engine.simulate import parse_record, simulate
from orchestrator.engine.single import simulate_fmu

pytestmark = needs_compiler  # the FMUs are compiled from C

T_SWITCH = 0.55  # the switch FMU's state event: x reaches 0.55 (x' = 1 from x = 0)


def switch_closed_form(t):
    """x(t) of the switch FMU with u = 1: x = t, then 0.55 - 2 (t - 0.55)."""
    t = np.asarray(t, dtype=float)
    return np.where(t < T_SWITCH, t, T_SWITCH - 2.0 * (t - T_SWITCH))


def fmpy_frame(path, **kwargs):
    return pd.DataFrame(fmpy.simulate_fmu(str(path), **kwargs))


def write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


# -- events -----------------------------------------------------------------------------------

@pytest.mark.parametrize("silent", [False, True], ids=["writes-event-info", "never-writes-it"])
def test_state_event_inside_a_step_is_recorded_like_fmpy(silent):
    path = ff.switch_fmu(silent=silent)
    sim = simulate_fmu(path, stop_time=1.0, step=0.1)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.1)
    # the same rows: 11 communication points and the event's two limits at t = 0.55
    assert len(ours) == len(theirs) == 13
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(ours["mode"], theirs["mode"])
    at = ours[np.isclose(ours["time"], T_SWITCH, rtol=0, atol=1e-9)]
    assert at["mode"].tolist() == [0.0, 1.0]  # left limit, then right limit
    np.testing.assert_allclose(ours["x"], switch_closed_form(ours["time"]), rtol=0, atol=1e-6)
    assert sim.config["events"] == 1


def test_an_fmu_that_never_writes_event_info_is_not_iterated_forever():
    """fmi2NewDiscreteStates that leaves the struct as it is: zeroed before each call,
    it asks for nothing (before, a preset newDiscreteStatesNeeded looped 1000 rounds)."""
    sim = simulate_fmu(ff.switch_fmu(silent=True), stop_time=1.0, step=0.1,
                       interface="ME", solver="RK4")
    assert sim.complete, sim.error
    np.testing.assert_allclose(sim.timeseries["x"], switch_closed_form(sim.timeseries["time"]),
                               rtol=0, atol=1e-9)


def test_a_never_ending_event_iteration_is_the_masters_words_not_the_fmus():
    sim = simulate_fmu(ff.switch_fmu(forever=True), stop_time=1.0, step=0.1)
    assert not sim.complete
    err = sim.error
    assert isinstance(err, FMUError)
    assert not re.search(r"returned fmi2(Error|Fatal|Discard)", str(err))
    assert "newDiscreteStatesNeeded after 1000 rounds" in str(err)
    assert "every call returned fmi2OK or fmi2Warning" in str(err)
    assert err.status == "stopped by the master"


def test_an_output_interval_finer_than_the_step():
    path = ff.switch_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.1, output_interval=0.025)
    df = sim.timeseries
    grid = df[~df["time"].duplicated(keep=False)]["time"].to_numpy()
    np.testing.assert_allclose(grid, np.arange(41)[np.arange(41) != 22] * 0.025, atol=1e-12)
    np.testing.assert_allclose(df["x"], switch_closed_form(df["time"]), rtol=0, atol=1e-6)
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.025)
    np.testing.assert_allclose(df["x"], theirs["x"], rtol=0, atol=1e-6)
    # a coarser one keeps every n-th point (the event rows stay)
    coarse = simulate_fmu(path, stop_time=1.0, step=0.1, output_interval=0.2).timeseries
    assert len(coarse) == 6 + 2
    with pytest.raises(ConfigError, match="whole multiple"):
        simulate_fmu(path, stop_time=1.0, step=0.1, output_interval=0.15)


# -- inputs from a CSV --------------------------------------------------------------------

CS_INPUTS = "time,u,n,sw\n0,0,1,0\n0.25,1,1,0\n0.5,1,3,1\n0.5,2,3,1\n1,0,2,0\n"


def test_input_interpolation_rules(tmp_path):
    """Continuous Real linear, Integer and Boolean held, a repeated stamp a jump."""
    from orchestrator.engine.fmu import FMUModel

    table = read_input_csv(write(tmp_path, CS_INPUTS))
    model = FMUModel.load(ff.counter_fmu())
    s = InputSignals(model, table.time, table.columns)
    assert s.values(0.125).tolist() == [0.5, 1.0, 0.0]       # u halfway, n and sw held
    assert s.values(0.5).tolist() == [1.0, 1.0, 0.0]         # left limit at the jump
    assert s.values(0.5, after_event=True).tolist() == [2.0, 3.0, 1.0]
    assert s.values(0.75).tolist() == [1.0, 3.0, 1.0]        # u from 2 to 0, n held
    assert s.values(-1.0).tolist() == [0.0, 1.0, 0.0]        # before: the first row
    assert s.values(2.0).tolist() == [0.0, 2.0, 0.0]         # after: the last row
    assert s.events.tolist() == [0.5, 1.0]                   # the jump and n's change
    assert s.next_event(0.5) == 1.0 and math.isinf(s.next_event(1.0))


def test_cs_inputs_of_each_variability_match_fmpy(tmp_path):
    csv = write(tmp_path, CS_INPUTS)
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.1, input=read_csv(str(csv)))
    assert list(ours.columns) == list(theirs.columns)
    for col in ours.columns:
        np.testing.assert_allclose(ours[col].astype(float), theirs[col].astype(float),
                                   rtol=0, atol=1e-12, err_msg=col)
    # closed form: the row at t_k + h shows F = 2 u(t_k), the input set for the step from
    # t_k; u(0.1) = 0.4 (linear); n and sw held at 1 and false until the jump at 0.5
    row = ours.iloc[2]
    assert (row["F"], row["m"], row["swo"]) == (pytest.approx(0.8, abs=1e-12), 1.0, 0.0)
    assert ours.iloc[5]["m"] == 1.0 and ours.iloc[5]["swo"] == 0.0
    assert ours.iloc[6]["m"] == 3.0 and ours.iloc[6]["swo"] == 1.0  # the right limit at 0.5
    assert ours.iloc[6]["F"] == pytest.approx(4.0, abs=1e-12)       # u = 2 after the jump


ME_INPUTS = "time,u,d\n0,0,1\n0.3,1,1\n0.6,1,4\n0.6,0.5,4\n1,2,2\n"


def test_me_inputs_from_a_csv_match_the_closed_form(tmp_path):
    """u: linear 0 -> 1 over [0, 0.3], 1, a jump to 0.5 at 0.6, linear to 2 at 1; d held.
    x' = u until x = 0.55, then -2 u: x(0.3) = 0.15, x(0.6) = 0.45, the state event at
    0.6 + s with 0.5 s + 1.875 s^2 = 0.1 (s = 2/15), x(1) = 0.55 - 2 * 0.4 = -0.25."""
    csv = write(tmp_path, ME_INPUTS)
    path = ff.switch_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv, relative_tolerance=1e-8)
    assert sim.complete, sim.error
    df = sim.timeseries

    def at(t):
        return df[np.isclose(df["time"], t, rtol=0, atol=1e-9)]

    assert at(0.3)["x"].item() == pytest.approx(0.15, abs=1e-6)
    assert at(0.6)["x"].tolist() == pytest.approx([0.45, 0.45], abs=1e-6)
    assert at(0.6)["yd"].tolist() == [1.0, 4.0]  # the input event's left and right limits
    t_event = 0.6 + 2.0 / 15.0
    (event,) = np.flatnonzero(np.diff(df["mode"].to_numpy()) != 0)
    assert df["time"].iloc[event] == pytest.approx(t_event, abs=1e-6)
    assert df["time"].iloc[event + 1] == df["time"].iloc[event]
    assert at(1.0)["x"].tolist() == pytest.approx([-0.25, -0.25], abs=1e-6)
    assert at(1.0)["yd"].tolist() == [4.0, 2.0]
    # the event instants and the held Integer input agree with fmpy's, but for the left
    # limit at 0.6: fmpy's CVode right-hand side sets every input, the discrete ones too,
    # outside Event Mode (after_event=False, at the solver's times past 0.6), so its left
    # limit already shows the new d; FMI 2.0 changes a discrete input in Event Mode only
    # (fmpy's x is off the closed form by up to 5e-3 on this input, so its state event
    # comes at 0.7407 s instead of 0.7333 s: only the rows are compared there)
    theirs = fmpy_frame(path, stop_time=1.0, output_interval=0.1, input=read_csv(str(csv)))
    assert len(theirs) == len(df)
    grid = np.ones(len(df), dtype=bool)
    grid[[event, event + 1]] = False
    np.testing.assert_allclose(df["time"][grid], theirs["time"][grid], rtol=0, atol=1e-12)
    left = int(np.flatnonzero(np.isclose(df["time"], 0.6, rtol=0, atol=1e-9))[0])
    same = np.arange(len(df)) != left
    np.testing.assert_array_equal(df["yd"][same], theirs["yd"][same])
    assert (df["yd"][left], theirs["yd"][left]) == (1.0, 4)
    ours_err = np.abs(df["x"] - me_inputs_closed_form(df["time"])).max()
    theirs_err = np.abs(theirs["x"] - me_inputs_closed_form(theirs["time"])).max()
    assert ours_err < 1e-6
    print(f"\nME inputs from a CSV, max |x - closed form|: ours {ours_err:.2g} (rtol 1e-8), "
          f"fmpy {fmpy.__version__} {theirs_err:.2g}; state event: ours "
          f"{df['time'].iloc[event]:.6f} s, fmpy {theirs['time'].iloc[event]:.6f} s")


def me_inputs_closed_form(t):
    """x(t) of the switch FMU under ME_INPUTS (see the test above)."""
    te = 0.6 + 2.0 / 15.0

    def big_u(t):  # the integral of u from 0.6
        s = t - 0.6
        return 0.5 * s + 1.875 * s * s

    t = np.asarray(t, dtype=float)
    return np.select([t <= 0.3, t <= 0.6, t <= te],
                     [t * t / 0.6, 0.15 + (t - 0.3), 0.45 + big_u(t)],
                     0.55 - 2.0 * (big_u(t) - big_u(te)))


def test_me_inputs_with_rk4_are_exact_through_the_jump(tmp_path):
    """x is piecewise quadratic, which RK4 integrates exactly: what is left is the right
    limit of u after the jump at 0.6 (the left limit there cost 2.5e-3 in x)."""
    csv = write(tmp_path, ME_INPUTS)
    # 4 x 0.15 is 0.6 to the bit: the jump is a communication point exactly
    sim = simulate_fmu(ff.switch_fmu(), stop_time=0.9, step=0.15, input_file=csv,
                       interface="ME", solver="RK4")
    assert sim.complete, sim.error
    df = sim.timeseries
    np.testing.assert_allclose(df["x"], me_inputs_closed_form(df["time"]), rtol=0, atol=1e-9)


def test_inputs_in_a_system_by_component_or_unique_bare_name(tmp_path):
    counter = ff.counter_fmu()
    ssd = mf.write_ssd(tmp_path, components={"a": counter, "b": counter},
                       connections=[("a.x", "b.u")], stop=1.0, step=0.1)
    csv = write(tmp_path, "time,u,b.n\n0,0,5\n1,1,5\n")  # u: only a's is not connected
    sim = simulate(ssd, input_file=csv, record=["a.F", "b.F", "b.m", "a.x"])
    assert sim.complete, sim.error
    df = sim.timeseries
    t = df["time"].to_numpy()
    # a.u = t from the file: the row at t_k + h shows F = 2 u(t_k); b.u = a.x(t_k), b
    # stepped first (a.x has no direct feedthrough)
    np.testing.assert_allclose(df["a.F"][1:], 2.0 * t[:-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["b.F"][1:], 2.0 * df["a.x"][:-1], rtol=0, atol=1e-12)
    assert df["a.x"].iloc[-1] == pytest.approx(sum(0.1 * 0.1 * k for k in range(10)))
    assert (df["b.m"] == 5.0).all()
    with pytest.raises(ConfigError, match="'n' is an input of a, b; name it COMPONENT.n"):
        simulate(ssd, input_file=write(tmp_path, "time,n\n0,1\n", "n.csv"))
    with pytest.raises(ConfigError, match="b.u is driven by a connection"):
        simulate(ssd, input_file=write(tmp_path, "time,b.u\n0,1\n", "bu.csv"))
    with pytest.raises(ConfigError, match="column 'v' names no input"):
        simulate(ssd, input_file=write(tmp_path, "time,v\n0,1\n", "v.csv"))


@pytest.mark.parametrize("text, match", [
    ("time,u\n0,1\n0.5,x\n", "row 3: 'x' is not a number"),
    ("time,u\n0.5,1\n0.2,1\n", "row 3: time goes back"),
    ("time,u\n0,1,2\n", "row 2: 3 values for 2 columns"),
    ("time,u\n", "at least one row"),
])
def test_bad_input_files_name_the_row(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        read_input_csv(write(tmp_path, text))


# -- one FMU without an SSP ---------------------------------------------------------------

def test_default_experiment_gives_the_defaults():
    sim = simulate_fmu(ff.counter_fmu())  # stopTime 1, stepSize 0.1, u = 1
    df = sim.timeseries
    assert len(df) == 11 and df["time"].iloc[-1] == pytest.approx(1.0)
    assert df["count"].iloc[-1] == 10.0
    assert df["x"].iloc[-1] == pytest.approx(1.0, abs=1e-12)
    assert sim.config["step"] == 0.1


def test_simulate_model_fmu_from_the_command_line(tmp_path, capsys):
    csv = write(tmp_path, CS_INPUTS)
    out = tmp_path / "out"
    code = cli.main(["simulate", str(ff.counter_fmu()), "--input-file", str(csv),
                     "--stop-time", "1", "--output-interval", "0.05",
                     "--output-variables", "x,F", "--out", str(out)])
    assert code == 0, capsys.readouterr()
    df = pd.read_csv(out / "timeseries.csv")
    assert list(df.columns) == ["time", "x", "F"]
    theirs = fmpy_frame(ff.counter_fmu(), stop_time=1.0, output_interval=0.05,
                        input=read_csv(str(csv)), output=["x", "F"])
    np.testing.assert_allclose(df["x"], theirs["x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["F"], theirs["F"], rtol=0, atol=1e-12)
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["input_file"] == str(csv) and run["config"]["step"] == 0.05


def test_record_keeps_commas_inside_array_names():
    assert parse_record(["c.A[1,1],c.b", "c.'x,y',d.z[2, 3]", "e.f"]) == [
        "c.A[1,1]", "c.b", "c.'x,y'", "d.z[2, 3]", "e.f"]
    assert parse_record(None) is None


# -- run and the API ------------------------------------------------------------------------

def test_run_takes_an_input_file(built_fmus, tmp_path, capsys):
    import orchestrator

    base = orchestrator.run("scenario1", "VIC", 4, fmus=built_fmus, stop_time=0.5)
    # the shipped system connects every input: a file with no input column changes nothing
    # but the run id (the file is part of what the run was given)
    same = orchestrator.run("scenario1", "VIC", 4, fmus=built_fmus, stop_time=0.5,
                            input_file=write(tmp_path, "time\n0\n"))
    pd.testing.assert_frame_equal(same.timeseries, base.timeseries)
    assert same.run_id != base.run_id
    assert same.config["input_file"].endswith("in.csv")
    with pytest.raises(ConfigError, match="plant.F_r is driven by a connection"):
        orchestrator.run("scenario1", "VIC", 4, fmus=built_fmus, stop_time=0.5,
                         input_file=write(tmp_path, "time,plant.F_r\n0,1\n", "f.csv"))
    code = cli.main(["run", "--scenario", "scenario1", "--controller", "VIC", "--in-process",
                     "--input-file", str(tmp_path / "f.csv"), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "--input-file" in capsys.readouterr().err


def test_simulate_model_fmu_refuses_the_flags_of_a_system(tmp_path, capsys):
    fmu = str(ff.counter_fmu())
    for flags, says in ((["--fmu", "a=b.fmu"], "drop --fmu"), (["--check"], "drop --check"),
                        ([], "needs --out DIR")):
        assert cli.main(["simulate", fmu, *flags]) == 2
        assert says in capsys.readouterr().err
    ssd = mf.write_ssd(tmp_path, components={"a": ff.counter_fmu()}, connections=[])
    assert cli.main(["simulate", str(ssd), "--relative-tolerance", "1e-8",
                     "--out", str(tmp_path / "o")]) == 2
    assert "flags of one FMU" in capsys.readouterr().err
    # --check reads the inputs file too, and names a column that fits no input
    bad = write(tmp_path, "time,a.nothing\n0,1\n")
    assert cli.main(["simulate", str(ssd), "--check", "--input-file", str(bad)]) == 2
    assert "column 'a.nothing' names no input" in capsys.readouterr().err
    good = write(tmp_path, "time,u\n0,1\n", "good.csv")
    assert cli.main(["simulate", str(ssd), "--check", "--input-file", str(good)]) == 0
