"""The compiled step loop (``orchestrator/engine/steploop.c``) against the Python loop.

Both loops run the same system on real FMUs built from source; the C loop must give the
same recording bit for bit (``np.array_equal`` on the whole preallocated table, NaN rows
included), the same value tables, and on a failing FMU the same ``FMUError`` with the same
rows. ``PHRI_COSIM_STEP_LOOP=python`` selects the Python loop (the reference); a chunk
of a few steps makes the C loop cross chunk boundaries inside these short runs.
"""

import logging

import master_fmus as mf
import me_fmus
import numpy as np
import pytest
from tools import needs_compiler

import orchestrator
from orchestrator import FMUError
from orchestrator.engine import steploop
from orchestrator.engine.fmu import FMUInstance, FMUModel
from orchestrator.engine.master import Master
from orchestrator.engine.preflight import preflight
from orchestrator.engine.ssp import read_system
from orchestrator.study.batch.runners import SpoolRecorder, _InstancePool

pytestmark = needs_compiler

COUNTER = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class {name}(Fmi2Slave):
    author = "phri-cosim tests"
    description = "Integer and Boolean inputs and outputs beside a Real one"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 3
        self.m = 0
        self.b = False
        self.u = 0.0
        self.n = 1
        self.odd = True
        self.y = 0.0
        self.register_variable(Integer("gain", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Integer("m", causality=Fmi2Causality.input))
        self.register_variable(Boolean("b", causality=Fmi2Causality.input))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Integer("n", causality=Fmi2Causality.output))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.n = (self.gain * self.n + self.m + 1) % 1009
        self.odd = (self.n % 2 == 1) != self.b
        self.y = 0.5 * self.y + self.u * step_size + (0.25 if self.b else -0.125) + self.m / 7
        return True
'''


@mf.built_once
def counter_fmu():
    return mf.build_pythonfmu(COUNTER.format(name="mw_counter"), "mw_counter")


def counter_system(tmp_path, stop=2.0, step=0.1):
    """Two counters: a's Integer and Boolean outputs drive b, b's drive a, Reals both ways."""
    return mf.write_ssd(tmp_path, components={"a": counter_fmu(), "b": counter_fmu()},
                        connections=[("a.n", "b.m"), ("a.odd", "b.b"), ("a.y", "b.u"),
                                     ("b.n", "a.m"), ("b.odd", "a.b"), ("b.y", "a.u")],
                        bindings={"b": {"gain": ("Integer", 5)}}, stop=stop, step=step)


def master_of(ssd, algorithm="gauss-seidel", **kwargs):
    system = read_system(ssd)
    exp = system.experiment
    report = preflight(system, step=exp.step_size, stop=exp.stop_time, algorithm=algorithm)
    report.raise_for_errors()
    models = {n: FMUModel.load(c.path) for n, c in system.components.items()}
    return Master(system, models, report.start_values, algorithm=algorithm,
                  step=exp.step_size, stop=exp.stop_time, order=report.order, **kwargs)


def run_both(monkeypatch, make_master, chunk=3):
    """(C-loop result, its master), (Python-loop result, its master)."""
    monkeypatch.setattr(steploop, "CHUNK", chunk)
    out = []
    for loop in ("c", "python"):
        if loop == "python":
            monkeypatch.setenv(steploop.ENV, "python")
        else:
            monkeypatch.delenv(steploop.ENV, raising=False)
        master = make_master()
        res = master.run()
        assert res.loop == loop
        out.append((res, master))
    return out


def assert_same_run(c, py):
    (rc, mc), (rp, mp) = c, py
    assert rc.recorder.rows == rp.recorder.rows
    assert rc.recorder.columns == rp.recorder.columns
    assert np.array_equal(rc.recorder.data, rp.recorder.data, equal_nan=True)
    assert np.array_equal(mc.R, mp.R, equal_nan=True) and np.array_equal(mc.I, mp.I)
    assert rc.steps_done == rp.steps_done


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_integer_and_boolean_connections_bit_identical(tmp_path, monkeypatch, algorithm):
    ssd = counter_system(tmp_path)
    c, py = run_both(monkeypatch, lambda: master_of(ssd, algorithm))
    assert_same_run(c, py)
    rec = c[0].recorder
    assert rec.rows == 21 and c[0].complete
    # the run is not trivial: integers changed, booleans flipped, reals moved
    df = rec.frame()
    assert df["a.n"].nunique() > 10 and set(df["b.odd"]) == {0.0, 1.0}
    assert df["a.y"].nunique() > 10


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_recorded_subset_bit_identical(tmp_path, monkeypatch, algorithm):
    ssd = counter_system(tmp_path)
    record = ["b.odd", "a.y", "b.n"]  # not in table order, Reals and integers mixed
    c, py = run_both(monkeypatch, lambda: master_of(ssd, algorithm, record=record))
    assert_same_run(c, py)
    assert c[0].recorder.columns == ["time", "a.y", "b.odd", "b.n"]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_linear_loop_bit_identical_over_many_chunks(tmp_path, monkeypatch, algorithm):
    ssd = mf.write_ssd(tmp_path, components={"a": mf.gain_fmu(), "b": mf.integrator_fmu()},
                       connections=[("a.y", "b.u"), ("b.x", "a.u")],
                       bindings={"a": {"k": ("Real", -0.7)}, "b": {"x0": ("Real", 1.0)}},
                       stop=0.3 + 500 * 0.001, step=0.001)
    c, py = run_both(monkeypatch, lambda: master_of(ssd, algorithm), chunk=64)
    assert_same_run(c, py)
    assert c[0].recorder.rows == 801


def run_study(monkeypatch, fmus, algorithm, loop):
    if loop == "python":
        monkeypatch.setenv(steploop.ENV, "python")
    else:
        monkeypatch.delenv(steploop.ENV, raising=False)
    res = orchestrator.run("scenario1", "VIC+IFC", 3, fmus=fmus, algorithm=algorithm)
    assert res.config["loop"] == loop
    return res.timeseries


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_our_python_fmus_bit_identical(built_fmus, monkeypatch, algorithm):
    monkeypatch.setattr(steploop, "CHUNK", 500)
    c = run_study(monkeypatch, built_fmus, algorithm, "c")
    py = run_study(monkeypatch, built_fmus, algorithm, "python")
    assert len(c) == 1201 and list(c.columns) == list(py.columns)
    assert np.array_equal(c.to_numpy(), py.to_numpy())


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_both_native_fmus_bit_identical(native_plant_fmu, native_controller_fmu, monkeypatch,
                                        algorithm):
    fmus = {"plant": native_plant_fmu, "controller": native_controller_fmu}
    monkeypatch.setattr(steploop, "CHUNK", 500)
    c = run_study(monkeypatch, fmus, algorithm, "c")
    py = run_study(monkeypatch, fmus, algorithm, "python")
    assert len(c) == 1201
    assert np.array_equal(c.to_numpy(), py.to_numpy())


# -- failures ---------------------------------------------------------------------------

def faulty_system(tmp_path, call, status, time):
    return mf.write_ssd(tmp_path, components={"src": mf.integrator_fmu(),
                                              "f": mf.faulty_fmu(call, status, time)},
                        connections=[("src.x", "f.u")], bindings={"src": {"u": ("Real", 1.0)}},
                        stop=1.0, step=0.1)


@pytest.mark.parametrize(("call", "status"), [("fmi2DoStep", 3), ("fmi2DoStep", 4),
                                              ("fmi2DoStep", 2), ("fmi2GetReal", 3),
                                              ("fmi2SetReal", 3)])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_failing_fmu_gives_the_same_error_and_rows(tmp_path, monkeypatch, call, status,
                                                     algorithm):
    ssd = faulty_system(tmp_path, call, status, 0.35)  # fails at step 4, in the second chunk
    c, py = run_both(monkeypatch, lambda: master_of(ssd, algorithm))
    assert_same_run(c, py)
    ec, ep = c[0].error, py[0].error
    assert isinstance(ec, FMUError) and isinstance(ep, FMUError)
    assert str(ec) == str(ep) and f"from {call} at t = " in str(ec)
    assert (ec.component, ec.call, ec.time, ec.status, ec.fmu) == \
        (ep.component, ep.call, ep.time, ep.status, ep.fmu)
    assert c[0].recorder.rows == py[0].recorder.rows and 4 <= c[0].recorder.rows <= 5
    states_c = {n: cc.inst.state for n, cc in c[1].compiled.items()}
    assert states_c == {n: cc.inst.state for n, cc in py[1].compiled.items()}


# -- when the C loop runs, and the fallbacks ---------------------------------------------

def test_the_environment_variable_selects_the_python_loop(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv(steploop.ENV, "python")
    with caplog.at_level(logging.INFO, logger="orchestrator.engine.master"):
        res = master_of(counter_system(tmp_path)).run()
    assert res.loop == "python" and res.complete
    lines = [r.getMessage() for r in caplog.records if "step loop" in r.getMessage()
             and r.levelno == logging.INFO]
    assert lines == [f"the Python step loop runs: {steploop.ENV}=python is set"]


def test_without_a_compiler_the_python_loop_runs(tmp_path, monkeypatch, caplog):
    monkeypatch.delenv(steploop.ENV, raising=False)
    monkeypatch.delenv("PHRI_COSIM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # nothing compiled there
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    assert steploop.find_compiler() is None
    with caplog.at_level(logging.INFO, logger="orchestrator.engine.master"):
        res = master_of(counter_system(tmp_path)).run()
    assert res.loop == "python" and res.complete and res.steps_done == 20
    assert any("the Python step loop runs: no C compiler" in r.getMessage()
               for r in caplog.records)
    assert not list((tmp_path / "cache" / "phri-cosim").glob("*.so"))


def test_a_failing_compile_gives_the_python_loop(tmp_path, monkeypatch, caplog):
    monkeypatch.delenv(steploop.ENV, raising=False)
    monkeypatch.delenv("PHRI_COSIM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "false")  # a "compiler" that exits 1
    with caplog.at_level(logging.INFO, logger="orchestrator.engine.master"):
        res = master_of(counter_system(tmp_path)).run()
    assert res.loop == "python" and res.complete
    assert any("the Python step loop runs: compiling it failed" in r.getMessage()
               for r in caplog.records)
    assert list((tmp_path / "cache" / "phri-cosim").iterdir()) == []  # no temporary left


def test_a_fresh_cache_is_built_once_and_reused(tmp_path, monkeypatch):
    monkeypatch.delenv(steploop.ENV, raising=False)
    monkeypatch.delenv("PHRI_COSIM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    fn, why = steploop.run_function()
    assert why is None and fn is not None
    built = list((tmp_path / "cache" / "phri-cosim").iterdir())
    assert [p.name for p in built] == [steploop.library_name()]
    # a later process finds it: no compiler needed any more
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    steploop._loaded.clear()
    fn2, why2 = steploop.run_function()
    assert why2 is None and fn2 is not None


def test_model_exchange_and_overriding_instances_use_the_python_loop(tmp_path, monkeypatch):
    monkeypatch.delenv(steploop.ENV, raising=False)

    class Traced(FMUInstance):
        def do_step(self, t, h):  # the master's loop does not call it, but it could mean
            super().do_step(t, h)  # anything: such an instance gets the Python loop

    res = master_of(counter_system(tmp_path), instance_factory=Traced).run()
    assert res.loop == "python" and res.complete
    # a Model Exchange component: its fmi2DoStep is the master's integrator, in Python
    ssd = mf.write_ssd(tmp_path, name="me.ssd",
                       components={"ctl": mf.gain_fmu(), "mass": me_fmus.mass_fmu()},
                       connections=[("mass.x", "ctl.u"), ("ctl.y", "mass.F")],
                       bindings={"ctl": {"k": ("Real", -20.0)}}, stop=0.2, step=0.01)
    res = master_of(ssd, solver="RK4").run()
    assert res.loop == "python" and res.complete
    assert res.recorder.frame()["mass.x"].nunique() > 10


def test_pooled_batch_instances_and_the_spool_use_the_c_loop(tmp_path, monkeypatch):
    """The batch run host's instances (an FMUInstance subclass that only changes the life
    cycle) and its file-backed recorder: the C loop, rows counted in the file each step."""
    monkeypatch.delenv(steploop.ENV, raising=False)
    pool = _InstancePool()
    ssd = counter_system(tmp_path)
    spool = str(tmp_path / "spool.bin")
    try:
        res = master_of(ssd, instance_factory=pool.factory,
                        recorder_factory=lambda *a, **k: SpoolRecorder(spool, *a, **k)).run()
        assert res.loop == "c" and res.complete
        again = master_of(ssd, instance_factory=pool.factory).run()
        assert again.loop == "c" and pool.reused == 2
    finally:
        pool.close()
    assert res.recorder.rows == 21
    recovered = SpoolRecorder.recover(spool)
    assert np.array_equal(recovered.to_numpy(), res.recorder.frame().to_numpy())
    assert np.array_equal(again.recorder.data, res.recorder.data)
