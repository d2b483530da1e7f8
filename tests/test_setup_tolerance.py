"""The relative tolerance in fmi2SetupExperiment (``Master.tolerance_of``), as
``fmpy.simulate_fmu`` passes it: a Co-Simulation FMU gets the user's relative tolerance,
else its DefaultExperiment's, else none (toleranceDefined false); a Model Exchange FMU gets
none (its tolerance is the solver's). The C FMUs of foreign_fmus built with
-DRECORD_TOLERANCE output what fmi2SetupExperiment was given (tol, tol_defined)."""

import fmpy
import foreign_fmus as ff
import master_fmus as mf
import pandas as pd
import pytest
from tools import needs_compiler

from orchestrator.engine.simulate import simulate
from orchestrator.engine.single import simulate_fmu

pytestmark = needs_compiler  # the FMUs are compiled from C

OUT = ["tol", "tol_defined"]


def no_default_tolerance(xml):
    assert f' tolerance="{ff.TOLERANCE!r}"' in xml
    return xml.replace(f' tolerance="{ff.TOLERANCE!r}"', "")


def given(sim):
    """(tol, tol_defined) that the FMU recorded, the same in every row."""
    df = sim.timeseries
    assert df["tol"].nunique() == 1 and df["tol_defined"].nunique() == 1
    return float(df["tol"].iloc[0]), int(df["tol_defined"].iloc[0])


def fmpy_given(path, **kwargs):
    df = pd.DataFrame(fmpy.simulate_fmu(str(path), output=OUT, **kwargs))
    return float(df["tol"].iloc[-1]), int(df["tol_defined"].iloc[-1])


@pytest.mark.parametrize(("rtol", "expected"), [(None, (ff.TOLERANCE, 1)), (1e-4, (1e-4, 1))])
def test_a_cs_fmu_gets_the_tolerance_fmpy_gives_it(rtol, expected):
    """The DefaultExperiment's 1e-7, or the user's relative tolerance over it."""
    path = ff.counter_fmu("tolerance")
    sim = simulate_fmu(path, relative_tolerance=rtol, output=OUT)
    assert sim.complete, sim.error
    assert given(sim) == expected
    assert fmpy_given(path, relative_tolerance=rtol) == expected


def test_without_a_default_tolerance_none_is_defined_like_fmpy():
    path = mf.variant(ff.counter_fmu("tolerance"), "counter_no_tolerance",
                      edit_xml=no_default_tolerance)
    sim = simulate_fmu(path, output=OUT)
    assert sim.complete, sim.error
    assert given(sim) == (-1.0, 0) == fmpy_given(path)
    assert given(simulate_fmu(path, relative_tolerance=1e-3, output=OUT)) == (1e-3, 1)


@pytest.mark.parametrize("rtol", [None, 1e-4])
def test_a_model_exchange_fmu_gets_none_like_fmpy(rtol):
    """fmpy's simulateME calls fmi2SetupExperiment without a tolerance: so does ours (the
    tolerance is CVode's rtol)."""
    path = ff.switch_fmu(record_tolerance=True)
    sim = simulate_fmu(path, relative_tolerance=rtol, output=OUT + ["x"])
    assert sim.complete, sim.error
    assert given(sim) == (-1.0, 0) == fmpy_given(path, relative_tolerance=rtol)
    assert sim.timeseries["x"].iloc[-1] == pytest.approx(-0.35, abs=1e-5)


def test_a_model_exchange_fmu_is_solved_at_its_default_tolerance_like_fmpy():
    """Without --relative-tolerance, CVode's rtol is the DefaultExperiment's tolerance (as
    fmpy takes it), else ours, 1e-6."""
    path = ff.switch_fmu(record_tolerance=True)  # DefaultExperiment tolerance 1e-7
    bare = mf.variant(path, "switch_no_tolerance", edit_xml=no_default_tolerance)

    def x(p, rtol=None):
        sim = simulate_fmu(p, relative_tolerance=rtol, output=["x"])
        assert sim.complete, sim.error
        return sim.timeseries["x"].to_numpy()

    at_default = x(path)
    assert (at_default == x(path, ff.TOLERANCE)).all()
    assert (x(bare) == x(bare, 1e-6)).all()
    assert not (at_default == x(bare)).all()  # the tolerance reached the solver


@pytest.mark.parametrize("loop", ["c", "python"])
def test_in_a_system_each_cs_component_gets_its_fmus_default_tolerance(tmp_path, monkeypatch,
                                                                       loop):
    """A system of the counter with a DefaultExperiment tolerance, one without, and the
    Model Exchange switch: 1e-7, none, none; in both step loops (the tolerance is set up
    before either runs)."""
    from orchestrator.engine.steploop import ENV

    if loop == "python":
        monkeypatch.setenv(ENV, "python")
    plain = mf.variant(ff.counter_fmu("tolerance"), "counter_no_tolerance",
                       edit_xml=no_default_tolerance)
    components = {"a": ff.counter_fmu("tolerance"), "b": plain}
    ssd = mf.write_ssd(tmp_path, components=components, connections=[("a.x", "b.u")],
                       stop=0.5, step=0.1)
    sim = simulate(ssd)
    assert sim.complete, sim.error
    assert sim.config["loop"] == loop
    df = sim.timeseries
    assert set(df["a.tol"]) == {ff.TOLERANCE} and set(df["a.tol_defined"]) == {1}
    assert set(df["b.tol"]) == {-1.0} and set(df["b.tol_defined"]) == {0}
    (tmp_path / "me").mkdir()
    me = mf.write_ssd(tmp_path / "me", components={"s": ff.switch_fmu(record_tolerance=True)},
                      connections=[], stop=0.5, step=0.1)
    df = simulate(me).timeseries
    assert set(df["s.tol_defined"]) == {0}


def test_relative_tolerance_from_the_command_line(tmp_path, capsys):
    """``simulate MODEL.fmu --relative-tolerance``: the CS FMU's tolerance, in run.json's
    config too."""
    import json

    from orchestrator import cli

    out = tmp_path / "out"
    code = cli.main(["simulate", str(ff.counter_fmu("tolerance")), "--relative-tolerance",
                     "1e-5", "--output-variables", "tol,tol_defined", "--out", str(out)])
    assert code == 0, capsys.readouterr()
    df = pd.read_csv(out / "timeseries.csv")
    assert set(df["tol"]) == {1e-5} and set(df["tol_defined"]) == {1}
    assert json.loads((out / "run.json").read_text())["config"]["relative_tolerance"] == 1e-5
