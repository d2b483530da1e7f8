"""A Model Exchange FMU's discrete inputs are set in Event Mode only (FMI 2.0 section 3.2,
the table of allowed calls: fmi2SetInteger/Boolean, and fmi2SetReal of a discrete Real, not
in Continuous-Time Mode), through the input event at each communication point
(``MEInstance.event_setter``); and a jump of an input file at its first time stamp (the
rows of t0 written twice), as fmpy handles it. With the C FMUs of foreign_fmus: the switch
built with -DSTRICT_MODES returns fmi2Error for a discrete input set in Continuous-Time
Mode, as a strict exporter's FMU may; the counter (Co-Simulation)."""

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

T_SWITCH = 0.55  # the switch's state event with u = 1: x = t reaches 0.55
# d (Integer, discrete) jumps at 0.35 (a repeated stamp: 2, then 5) and changes at 1 to 7
D_INPUTS = "time,u,d\n0,1,0\n0.35,1,2\n0.35,1,5\n1,1,7\n"


def write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def switch_x(t):
    """The switch with u = 1: x = t, then x' = -2 from x = 0.55."""
    t = np.asarray(t, dtype=float)
    return np.where(t <= T_SWITCH, t, T_SWITCH - 2.0 * (t - T_SWITCH))


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # fmpy's
def test_the_strict_fmu_refuses_a_discrete_input_in_continuous_time_mode(tmp_path):
    """What the strict switch checks (the test of the tests): fmpy 0.3.32 sets every input,
    the discrete ones too, in its root function, i.e. in Continuous-Time Mode, and fails on
    it; on the lenient build the same file runs."""
    csv = write(tmp_path, D_INPUTS)
    unzipped = fmpy.extract(str(ff.switch_fmu(strict=True)), unzipdir=str(tmp_path / "fmu"))
    with pytest.raises(RuntimeError, match="rootfinding routine failed"):
        fmpy.simulate_fmu(unzipped, input=read_csv(str(csv)), output_interval=0.1)
    fmpy.simulate_fmu(str(ff.switch_fmu()), input=read_csv(str(csv)), output_interval=0.1)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_connected_discrete_input_is_set_in_event_mode(tmp_path, algorithm):
    """c.count (Integer, k after step k) drives s.d of the strict switch: set in Event Mode
    at each communication point, the run completes (before: fmi2Error from fmi2SetInteger
    at t = 0). s.yd = d: c.count after c's step (Gauss-Seidel: c steps first, its output is
    discrete), one step old under Jacobi; the lenient switch gives the same rows."""
    rows = {}
    for strict in (True, False):
        (tmp_path / str(strict)).mkdir()
        ssd = mf.write_ssd(tmp_path / str(strict), components={
            "c": ff.counter_fmu(), "s": ff.switch_fmu(strict=strict)},
            connections=[("c.count", "s.d")], stop=1.0, step=0.1)
        sim = simulate(ssd, algorithm=algorithm)
        assert sim.complete, sim.error
        rows[strict] = sim.timeseries
    df = rows[True]
    k = np.arange(11)
    expected = k if algorithm == "gauss-seidel" else np.maximum(k - 1, 0)
    # the communication points (the state event's two rows at 0.55 between them)
    on_grid = df[np.isclose(df["time"] * 10, np.round(df["time"] * 10))]
    assert len(on_grid) == 11 and len(df) == 13
    assert on_grid["c.count"].tolist() == k.tolist()
    np.testing.assert_array_equal(on_grid["s.yd"], expected)
    np.testing.assert_allclose(on_grid["s.x"], switch_x(on_grid["time"]), rtol=0, atol=1e-5)
    pd.testing.assert_frame_equal(rows[True], rows[False], check_exact=True)


def test_a_discrete_input_from_a_file_is_set_in_event_mode_like_fmpy(tmp_path):
    """The strict switch driven by D_INPUTS alone (no connection): d is set at the file's
    input events in Event Mode; the rows are fmpy's on the lenient build (which fmpy can
    run): the jump at 0.35, the state event at 0.55, d = 7 at the stop time."""
    csv = write(tmp_path, D_INPUTS)
    sim = simulate_fmu(ff.switch_fmu(strict=True), stop_time=1.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = pd.DataFrame(fmpy.simulate_fmu(str(ff.switch_fmu()), stop_time=1.0,
                                            output_interval=0.1, input=read_csv(str(csv))))
    assert len(ours) == len(theirs) == 16
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(ours["yd"], theirs["yd"].astype(float))
    np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(ours["x"], switch_x(ours["time"]), rtol=0, atol=1e-5)
    at = np.flatnonzero(np.isclose(ours["time"], 0.35))
    assert ours["yd"].iloc[at].tolist() == [0.0, 5.0]  # the left and the right limit


def test_a_file_and_a_connection_into_one_strict_fmu(tmp_path):
    """s.u from c.F = 2 (a continuous Real: set in Continuous-Time Mode, allowed), s.d from
    the file: x = 2 t to 0.55 (t = 0.275), then x' = -4; yd follows the file."""
    csv = write(tmp_path, "time,s.d\n0,0\n0.5,4\n1,4\n")
    ssd = mf.write_ssd(tmp_path, components={"c": ff.counter_fmu(),
                                             "s": ff.switch_fmu(strict=True)},
                       connections=[("c.F", "s.u")], stop=1.0, step=0.1)
    sim = simulate(ssd, input_file=csv)
    assert sim.complete, sim.error
    df = sim.timeseries.drop_duplicates("time", keep="last")
    t = df["time"].to_numpy()
    np.testing.assert_allclose(df["s.x"], np.where(t <= 0.275, 2 * t, 0.55 - 4 * (t - 0.275)),
                               rtol=0, atol=1e-5)
    np.testing.assert_array_equal(df["s.yd"], np.where(t >= 0.5 - 1e-12, 4.0, 0.0))


# -- a jump at the file's first time stamp ------------------------------------------------------

T0_JUMP = "time,u,d\n0,0,0\n0,1,3\n1,1,3\n"  # u and d jump at t0: 0 -> 1, 0 -> 3


def test_a_jump_at_t0_into_model_exchange_like_fmpy(tmp_path):
    """fmpy initialises with the first row (u = 0, d = 0) and shows the right limit from t0
    on (x = t, yd = 3; its root function sets the inputs). Ours: an input event at t0 when
    the first step begins, in Event Mode (the strict build runs): row 0 the left limit,
    then one row at t0 with the right limit, then fmpy's rows. Before, d stayed 0."""
    csv = write(tmp_path, T0_JUMP)
    sim = simulate_fmu(ff.switch_fmu(strict=True), stop_time=0.5, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = pd.DataFrame(fmpy.simulate_fmu(str(ff.switch_fmu()), stop_time=0.5,
                                            output_interval=0.1, input=read_csv(str(csv))))
    assert ours["time"].tolist()[:2] == [0.0, 0.0] and len(ours) == len(theirs) + 1
    assert ours["yd"].tolist()[:2] == [0.0, 3.0]  # the left, then the right limit at t0
    same = ours.drop(index=1).reset_index(drop=True)
    np.testing.assert_allclose(same["time"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(same["yd"], theirs["yd"].astype(float))
    np.testing.assert_allclose(same["x"], theirs["x"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(same["x"], same["time"], rtol=0, atol=1e-9)  # x = t, u = 1
    off = simulate_fmu(ff.switch_fmu(strict=True), stop_time=0.5, step=0.1, input_file=csv,
                       record_events=False).timeseries
    pd.testing.assert_frame_equal(off, same, check_exact=True)


def test_a_jump_at_t0_into_co_simulation_like_fmpy(tmp_path):
    """fmpy holds the first row over a Co-Simulation FMU's first step (its
    Input.interpolate gives the first row at t0, also after an event), the right limit
    from the second step on: x(0.1) = 0, then x += 1 * 0.1; m = n = 0, then 3. Ours the
    same, in both step loops' settings (inputs from a file run the Python loop)."""
    csv = write(tmp_path, "time,u,n\n0,0,0\n0,1,3\n1,1,3\n")
    path = ff.counter_fmu()
    sim = simulate_fmu(path, stop_time=0.5, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = pd.DataFrame(fmpy.simulate_fmu(str(path), stop_time=0.5, output_interval=0.1,
                                            input=read_csv(str(csv))))
    assert len(ours) == len(theirs) == 6
    for col in ("time", "x", "F", "count", "m"):
        np.testing.assert_allclose(ours[col], theirs[col].astype(float), rtol=0, atol=1e-12,
                                   err_msg=col)
    np.testing.assert_allclose(ours["x"], [0, 0, 0.1, 0.2, 0.3, 0.4], rtol=0, atol=1e-12)
    assert ours["m"].tolist() == [0, 0, 3, 3, 3, 3]
