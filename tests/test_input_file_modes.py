"""An input file (``--input-file``) in the FMI 2.0 states where an FMU accepts it, as fmpy
sets it (``fmpy.simulation.Input``): the values at the start time in Initialization Mode
(not before ``fmi2EnterInitializationMode``: FMI 2.0's table of the calls allowed per
state lets a master set there only variables with initial exact or approx, which an input
does not have; the Reference FMUs' early Feedthrough refuses its discrete input there), and
a column that names a tunable parameter, which fmpy drives like a discrete input (held,
a change is an input event, set in Event Mode or between two steps). Each result is
compared with fmpy's and a closed form."""

import fmpy
import foreign_fmus as ff
import master_fmus as mf
import me_fmus
import numpy as np
import pandas as pd
import pytest
from fmpy.fmi2 import FMU2Model
from fmpy.util import read_csv
from tools import needs_compiler

from orchestrator.engine.errors import ConfigError
from orchestrator.engine.single import simulate_fmu

pytestmark = needs_compiler  # the FMUs are compiled from C


def write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def fmpy_rows(fmu, csv, stop, interval):
    return pd.DataFrame(fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=interval,
                                          input=read_csv(str(csv))))


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # fmpy's
def test_the_strict_switch_refuses_an_input_before_initialization_mode(tmp_path):
    """The test of the tests: the strict switch returns fmi2Error for u (Real) or d
    (Integer) set in the state Instantiated, and takes both in Initialization Mode; the
    lenient build takes them in Instantiated too."""
    for strict in (True, False):
        path = ff.switch_fmu(strict=strict)
        md = fmpy.read_model_description(str(path))
        fmu = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(
            str(path), str(tmp_path / str(strict))),
            modelIdentifier=md.modelExchange.modelIdentifier, instanceName="t")
        fmu.instantiate()
        for setter, vr, value in ((fmu.setReal, 3, 0.5), (fmu.setInteger, 0, 2)):
            if strict:
                with pytest.raises(Exception, match="fmi2Set"):
                    setter([vr], [value])
            else:
                setter([vr], [value])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([3], [0.5])
        fmu.setInteger([0], [2])
        fmu.exitInitializationMode()
        assert fmu.getInteger([1]) == [2]  # yd = d
        fmu.terminate()
        fmu.freeInstance()


def test_an_input_file_is_set_first_in_initialization_mode(tmp_path):
    """u = 0.4 and d = 2 from the start: the strict switch runs (before: fmi2Error from
    fmi2SetReal at t = 0, the file's first row set right after fmi2Instantiate), yd = 2 from
    row 0 on, x = u t to 0.55 (t = 1.375, between two points), then x' = -2 u; the rows are
    fmpy's on the lenient build."""
    csv = write(tmp_path, "time,u,d\n0,0.4,2\n2,0.4,2\n")
    sim = simulate_fmu(ff.switch_fmu(strict=True), stop_time=2.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_rows(ff.switch_fmu(), csv, 2.0, 0.1)
    assert len(ours) == len(theirs) == 23  # 21 points and the state event's two rows
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(ours["yd"], np.full(len(ours), 2.0))
    np.testing.assert_array_equal(ours["yd"], theirs["yd"].astype(float))
    np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-5)
    t = ours["time"].to_numpy()
    t_switch = 0.55 / 0.4
    closed = np.where(t <= t_switch, 0.4 * t, 0.55 - 0.8 * (t - t_switch))
    np.testing.assert_allclose(ours["x"], closed, rtol=0, atol=1e-5)


# -- a tunable parameter from the file -----------------------------------------------------

K_FILE = "time,k,u\n0,2,1\n0.45,2,1.45\n0.45,5,1.45\n1,5,2\n"  # k: 2, then 5 from 0.45


def test_a_tunable_parameter_from_a_file_in_co_simulation_like_fmpy(tmp_path):
    """The gain y = k u (a Co-Simulation FMU; y after a step is k u as set at its start):
    k, a tunable parameter, is held at 2 and jumps to 5 at 0.45 (the step is cut there, the
    FMU can handle a variable step), u rises linearly from 1 to 2. The rows are fmpy's, bit
    for bit (before: the column was refused, "names no input")."""
    csv = write(tmp_path, K_FILE)
    sim = simulate_fmu(mf.faulty_fmu(""), stop_time=1.0, step=0.1, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_rows(mf.faulty_fmu(""), csv, 1.0, 0.1)
    np.testing.assert_array_equal(ours["time"], theirs["time"])
    np.testing.assert_array_equal(ours["y"], theirs["y"])
    t = ours["time"].to_numpy()
    # closed form: the row at t ends the step that began at the previous row, s
    s = np.concatenate([[0.0], t[:-1]])
    k = np.where(s < 0.45 - 1e-12, 2.0, 5.0)
    u = np.interp(s, [0, 0.45, 1], [1, 1.45, 2])
    expected = np.concatenate([[2.0], (k * u)[1:]])  # row 0: y = k u after initialisation
    np.testing.assert_allclose(ours["y"], expected, rtol=1e-12, atol=0)
    assert ours["time"].tolist()[5] == pytest.approx(0.45) and ours["y"].iloc[6] == 7.25


E_FILE = "time,e\n0,0.7\n0.7,0.7\n0.7,0.4\n2,0.4\n"  # the restitution e: 0.7, 0.4 from 0.7


def test_a_tunable_parameter_from_a_file_in_model_exchange_like_fmpy(tmp_path):
    """The bouncing ball (Model Exchange) with its tunable restitution e from the file: 0.7
    at the first impact (t = 0.4515 s), 0.4 at the second (1.0837 s), set in Event Mode at
    the input event 0.7. Closed form at each impact: v right = -e v left, and the impact
    times; the rows are fmpy's to 5e-4 (CVode's, both; fmpy finds the second impact
    1.2e-5 s early, so its v differs by up to 1.4e-4 after it)."""
    csv = write(tmp_path, E_FILE)
    sim = simulate_fmu(me_fmus.bounce_fmu(), stop_time=1.3, step=0.01, input_file=csv)
    assert sim.complete, sim.error
    ours = sim.timeseries
    theirs = fmpy_rows(me_fmus.bounce_fmu(), csv, 1.3, 0.01)
    assert len(ours) == len(theirs)
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=5e-5)
    for name in ("h", "v"):
        np.testing.assert_allclose(ours[name], theirs[name], rtol=0, atol=5e-4)
    v = ours["v"].to_numpy()
    impacts = [i for i in range(len(v) - 1) if v[i] < 0 < v[i + 1]]
    assert ours["time"].iloc[impacts].round(3).tolist() == [0.452, 1.084]
    ratios = [-v[i + 1] / v[i] for i in impacts]
    np.testing.assert_allclose(ratios, [0.7, 0.4], rtol=1e-9)
    g = 9.81
    t1 = np.sqrt(2.0 / g)  # the first impact, from h = 1 at rest
    t2 = t1 + 2.0 * 0.7 * g * t1 / g  # the flight after it, at 0.7 of the impact speed
    np.testing.assert_allclose(ours["time"].iloc[impacts], [t1, t2], rtol=0, atol=1e-5)


def test_a_column_of_a_fixed_parameter_is_refused(tmp_path):
    """g of the bouncing ball is a fixed parameter: no file may drive it after the start
    (fmpy ignores such a column); the message says what a column may name."""
    csv = write(tmp_path, "time,g\n0,9.81\n1,5\n")
    with pytest.raises(ConfigError, match=r"column 'g' names no input or tunable parameter "
                                          r"that a connection does not drive \(g of .* is a "
                                          r"fixed parameter\); the free inputs and tunable "
                                          r"parameters are e$"):
        simulate_fmu(me_fmus.bounce_fmu(), stop_time=1.0, step=0.01, input_file=csv)
    bad = write(tmp_path, "time,v\n0,0\n", "v.csv")  # an output
    with pytest.raises(ConfigError, match=r"\(v of .* is an output\)"):
        simulate_fmu(me_fmus.bounce_fmu(), stop_time=1.0, step=0.01, input_file=bad)
