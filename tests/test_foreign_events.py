"""Event instants in a run's result (orchestrator/engine/events.py) and Co-Simulation steps
cut at the input events of a CSV, on our own small C FMUs (tests/foreign_fmus.py),
compared with fmpy.simulate_fmu on the same FMU and input file and with closed forms:
one FMU, and a system of two Co-Simulation FMUs and one Model Exchange FMU."""

import fmpy
import foreign_fmus as ff
import master_fmus as mf
import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv
from tools import needs_compiler

from orchestrator.engine.simulate import simulate
from orchestrator.engine.single import simulate_fmu

pytestmark = needs_compiler  # the FMUs are compiled from C

# u linear (2 t) to 0.72, then a jump to 3 (a repeated stamp); n an Integer that changes
# at 0.35: input events at 0.35 and 0.72, both between two points of a 0.1 s grid
CUT_INPUTS = "time,u,n\n0,0,0\n0.35,0.7,2\n0.72,1.44,2\n0.72,3,2\n1,3,2\n"
CUTS = (0.35, 0.72)
T_SWITCH = 0.55  # the switch FMU's state event with u = 1


def write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def counter_closed_form(times):
    """The counter FMU stepped over ``times``: x += u(t) (t' - t) with u(t) the right limit
    of 2 t | 3 at t; count the steps done; F = 2 u as set at the last step's start."""
    def u(t):
        return 3.0 if t >= 0.72 - 1e-12 else 2.0 * t

    x, out = 0.0, [(0.0, 0, 2.0 * u(0.0))]
    for k, (a, b) in enumerate(zip(times[:-1], times[1:], strict=True), start=1):
        x += u(a) * (b - a)
        out.append((x, k, 2.0 * u(a)))
    return np.array(out)


def fmpy_frame(path, csv, **kwargs):
    return pd.DataFrame(fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=0.1,
                                          input=read_csv(str(csv)), **kwargs))


def test_a_cs_step_is_cut_at_each_input_event_like_fmpy(tmp_path):
    csv = write(tmp_path, CUT_INPUTS)
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_frame(path, csv)
    # 11 communication points and one row at each cut, the times of the file
    times = np.sort(np.concatenate([np.arange(11) * 0.1, CUTS]))
    assert len(ours) == len(theirs) == 13
    np.testing.assert_allclose(ours["time"], times, rtol=0, atol=1e-15)
    for col in ours.columns:
        np.testing.assert_allclose(ours[col].astype(float), theirs[col].astype(float),
                                   rtol=0, atol=1e-12, err_msg=col)
    closed = counter_closed_form(ours["time"].to_numpy())
    np.testing.assert_allclose(ours["x"], closed[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ours["count"], closed[:, 1])
    np.testing.assert_allclose(ours["F"], closed[:, 2], rtol=0, atol=1e-12)
    # the row at a cut is after the step to it, before the inputs' right limit is set
    at = {round(t, 2): i for i, t in enumerate(ours["time"])}
    assert ours["m"][at[0.35]] == 0 and ours["m"][at[0.4]] == 2
    assert ours["F"][at[0.72]] == pytest.approx(2 * 2 * 0.7, abs=1e-12)  # u(0.7) stepped
    assert ours["F"][at[0.8]] == 6.0
    assert sim.config["cuts"] == 2


def test_without_variable_steps_the_event_waits_for_the_next_point_like_fmpy(tmp_path):
    """canHandleVariableCommunicationStepSize="false": no cut (fmpy does not cut either)."""
    csv = write(tmp_path, CUT_INPUTS)
    path = ff.counter_fmu("fixed_step")
    sim = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours, theirs = sim.timeseries, fmpy_frame(path, csv)
    assert len(ours) == len(theirs) == 11 and sim.config["cuts"] == 0
    for col in ours.columns:
        np.testing.assert_allclose(ours[col].astype(float), theirs[col].astype(float),
                                   rtol=0, atol=1e-12, err_msg=col)
    # the steps of the grid: the jump to 3 at 0.72 is seen from 0.8 on
    closed = counter_closed_form(np.arange(11) * 0.1)
    np.testing.assert_allclose(ours["x"], closed[:, 0], rtol=0, atol=1e-12)
    assert ours["x"][8] == pytest.approx(0.56, abs=1e-12)  # 0.1 (0 + 0.2 + ... + 1.4)


def test_the_cut_is_made_also_when_events_are_not_recorded(tmp_path):
    csv = write(tmp_path, CUT_INPUTS)
    sim = simulate_fmu(ff.counter_fmu(), stop_time=1.0, step=0.1, input_file=csv,
                       record_events=False)
    df = sim.timeseries
    assert len(df) == 11
    closed = counter_closed_form(np.sort(np.concatenate([np.arange(11) * 0.1, CUTS])))
    grid = [i for i in range(13) if i not in (4, 9)]  # not the cuts' rows
    np.testing.assert_allclose(df["x"], closed[grid, 0], rtol=0, atol=1e-12)
    assert df["count"].iloc[-1] == 12


def test_input_events_at_communication_points_add_no_row(tmp_path):
    """Events on the grid: nothing to cut, every row is a communication point."""
    csv = write(tmp_path, "time,u,n\n0,0,0\n0.3,0.6,2\n0.7,1.4,2\n0.7,3,2\n1,3,2\n")
    path = ff.counter_fmu()
    on = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv)
    off = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv, record_events=False)
    pd.testing.assert_frame_equal(on.timeseries, off.timeseries, check_exact=True)
    assert len(on.timeseries) == 11 and on.config["cuts"] == 0
    np.testing.assert_allclose(on.timeseries["x"], fmpy_frame(path, csv)["x"], rtol=0,
                               atol=1e-12)


def test_a_model_exchange_input_event_between_points_is_recorded_like_fmpy(tmp_path):
    """d changes at 0.35: the switch's two limits there (the cut's row equals the right
    limit and is dropped), then its state event at 0.55: fmpy's 15 rows."""
    csv = write(tmp_path, "time,u,d\n0,1,0\n0.35,1,2\n1,1,2\n")
    path = ff.switch_fmu()
    sim = simulate_fmu(path, stop_time=1.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours, theirs = sim.timeseries, fmpy_frame(path, csv)
    assert len(ours) == len(theirs) == 15
    assert (sim.config["events"], sim.config["cuts"]) == (2, 1)
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ours["yd"], theirs["yd"])
    np.testing.assert_array_equal(ours["mode"], theirs["mode"])
    np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-6)
    at = np.flatnonzero(np.isclose(ours["time"], 0.35, rtol=0, atol=1e-12))
    assert ours["yd"][at].tolist() == [0.0, 2.0]


# -- a system ---------------------------------------------------------------------------

SYSTEM_INPUTS = ("time,a.u,a.n,s.d\n0,0,0,0\n0.35,0.7,2,2\n0.72,1.44,2,2\n0.72,3,2,2\n"
                 "1,3,2,2\n")


@pytest.fixture(scope="module")
def system_run(tmp_path_factory):
    """a (counter, CS) driven by the file, b (counter, CS) with b.u = a.F, s (switch, ME,
    u = 1, d from the file): a's input events cut the steps, s has a state event at 0.55
    and input events at 0.35 (d changes) and 0.72 (a repeated stamp)."""
    tmp = tmp_path_factory.mktemp("events")
    ssd = mf.write_ssd(tmp, components={"a": ff.counter_fmu(), "b": ff.counter_fmu(),
                                        "s": ff.switch_fmu()},
                       connections=[("a.F", "b.u")], stop=1.0, step=0.1)
    csv = write(tmp, SYSTEM_INPUTS)
    record = ["a.x", "a.F", "a.m", "b.x", "s.x", "s.mode", "s.yd"]
    sim = simulate(ssd, input_file=csv, record=record)
    assert sim.complete, sim.error
    jacobi = simulate(ssd, input_file=csv, record=record, algorithm="jacobi")
    assert jacobi.complete, jacobi.error
    return sim, write(tmp, CUT_INPUTS, "a.csv"), jacobi


def test_a_system_records_cuts_and_model_exchange_events(system_run):
    sim, _, _ = system_run
    df = sim.timeseries
    t = df["time"].to_numpy()
    counts = pd.Series(t).round(9).value_counts()
    # s's events: the left and right limits; a cut: one row after s's limits there
    assert counts[0.35] == 3 and counts[0.72] == 3 and counts[T_SWITCH] == 2
    assert len(df) == 11 + 3 + 3 + 2  # no point of the grid is at an event
    assert sim.config["cuts"] == 2 and sim.config["events"] == 3
    assert (np.diff(t) >= 0).all()
    np.testing.assert_allclose(df["s.x"], np.where(t < T_SWITCH, t, T_SWITCH - 2 * (t - T_SWITCH)),
                               rtol=0, atol=1e-6)
    i = int(np.flatnonzero(np.isclose(t, T_SWITCH, rtol=0, atol=1e-9))[0])
    assert df["s.mode"][i:i + 2].tolist() == [0.0, 1.0]
    # the Co-Simulation components at s's event: as recorded at the point before it (0.5)
    at_05 = int(np.flatnonzero(np.isclose(t, 0.5, rtol=0, atol=1e-12))[0])
    for col in ("a.x", "a.F", "a.m", "b.x"):
        assert df[col][i] == df[col][i + 1] == df[col][at_05], col
    # at 0.35: s's input event (yd 0 -> 2) with a and b held from 0.3, then the cut
    j = int(np.flatnonzero(np.isclose(t, 0.35, rtol=0, atol=1e-12))[0])
    assert df["s.yd"][j:j + 3].tolist() == [0.0, 2.0, 2.0]
    at_03 = j - 1
    assert df["a.x"][j] == df["a.x"][j + 1] == df["a.x"][at_03]
    x_cut = counter_closed_form([0.0, 0.1, 0.2, 0.3, 0.35])[-1, 0]  # 0.06 + u(0.3) 0.05
    assert df["a.x"][j + 2] == pytest.approx(x_cut, abs=1e-12)  # stepped to the cut


def test_a_system_cut_matches_fmpy_for_the_driven_component(system_run):
    """The rows of a (communication points and cuts) are fmpy's rows of the counter alone
    on the same file; b.x = 2 a.x (b.u = a.F = 2 a.u, set after a stepped: Gauss-Seidel)."""
    sim, single_csv, jacobi = system_run
    df = sim.timeseries
    points = df.drop_duplicates("time", keep="last")
    points = points[~np.isclose(points["time"], T_SWITCH)].reset_index(drop=True)
    theirs = fmpy_frame(ff.counter_fmu(), single_csv)
    assert len(points) == len(theirs) == 13
    np.testing.assert_allclose(points["time"], theirs["time"], rtol=0, atol=1e-15)
    for col in ("x", "F", "m"):
        np.testing.assert_allclose(points[f"a.{col}"], theirs[col].astype(float), rtol=0,
                                   atol=1e-12, err_msg=col)
    np.testing.assert_allclose(points["b.x"], 2.0 * points["a.x"], rtol=0, atol=1e-12)
    # s alone in fmpy: the same values at its rows (its communication points and events)
    s_fmpy = pd.DataFrame(fmpy.simulate_fmu(str(ff.switch_fmu()), stop_time=1.0,
                                            output_interval=0.1))
    for _, row in s_fmpy.iterrows():
        ours = df[np.isclose(df["time"], row["time"], rtol=0, atol=1e-6)]
        assert np.abs(ours["s.x"] - row["x"]).min() < 1e-6, row["time"]
    # Jacobi: the same rows; a has no connected input, so the same values; b.u is a.F one
    # (sub)step old, so b.x at each point is 2 a.x at the point before it
    jdf = jacobi.timeseries
    assert len(jdf) == len(df)
    pd.testing.assert_series_equal(jdf["a.x"], df["a.x"], check_exact=True)
    jpoints = jdf.drop_duplicates("time", keep="last")
    jpoints = jpoints[~np.isclose(jpoints["time"], T_SWITCH)].reset_index(drop=True)
    # b.u = a.F at the start of each (sub)step = 2 u_a of a's previous (sub)step
    f_prev = np.concatenate([[0.0], jpoints["a.F"][:-1]])
    dt = np.diff(jpoints["time"], prepend=0.0)  # 0 for the first row
    np.testing.assert_allclose(jpoints["b.x"], np.cumsum(f_prev * dt), rtol=0, atol=1e-12)
