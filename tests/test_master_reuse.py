"""A batch run host keeps its master's layout, compiled calls and packed loop across runs
(``orchestrator.engine.reuse.MasterPlans``): a run's bits must not depend on the runs
before it in the same host. Runs A, B (another scenario length, controller and seed), a
failing run, then A again in one host are compared with A and B each in a fresh host,
every recorded value to the bit, and the plans must really have been replayed."""

import pytest

from orchestrator.engine.fmu import FMUModel
from orchestrator.study.batch.runners import FMURunner, execute_run
from orchestrator.study.batch.spec import RunConfig


def _runner(native_fmus):
    paths = {"plant": native_fmus["plant2"], "controller": native_fmus["controller2"]}
    return FMURunner(fmus={r: (str(p), FMUModel.load(p).sha256) for r, p in paths.items()})


def _bits(runner, cfg):
    table = runner.run_table(cfg)
    rec = table.recorder
    return list(rec.columns), rec.rows, bytes(memoryview(rec.buf).cast("B")[:8 * rec.rows
                                                                           * rec.width])


A = RunConfig(run_id="", scenario="scenario1", scenario_source="scenario1",
              controller="VIC+IFC", seed=3)
B = RunConfig(run_id="", scenario="scenario2", scenario_source="scenario2",
              controller="SIC", seed=11)
# a controller gain the FMU refuses at initialisation: the failed run frees an instance
BAD = RunConfig(run_id="", scenario="scenario1", scenario_source="scenario1",
                controller="VIC+IFC", seed=3, params={"controller.Kp": -1.0})


def test_a_run_in_a_used_host_is_the_run_in_a_fresh_host(native_fmus):
    fresh = {}
    for name, cfg in (("A", A), ("B", B)):
        runner = _runner(native_fmus)
        try:
            fresh[name] = _bits(runner, cfg)
        finally:
            runner.close()
    assert fresh["A"][1] != fresh["B"][1]  # B really has another grid
    runner = _runner(native_fmus)
    try:
        first = _bits(runner, A)
        b = _bits(runner, B)
        bad = execute_run(runner, BAD)
        again = _bits(runner, A)
        twice = _bits(runner, A)
        replayed = dict(runner._plans.replayed)
    finally:
        runner.close()
    assert bad["status"] != "ok"
    assert first == fresh["A"]
    assert b == fresh["B"]
    assert again == fresh["A"]
    assert twice == fresh["A"]
    # the layout every run but the first; the compiled calls and the packed loop where
    # the instances were the same (not right after the failed run's fresh instance)
    assert replayed["layout"] >= 4
    assert replayed["compiled"] >= 2 and replayed["packed"] >= 2


def test_values_left_in_the_replayed_tables_do_not_reach_the_next_run(native_fmus):
    runner = _runner(native_fmus)
    try:
        _bits(runner, A)
        (_, (R_c, I_c, compiled, _, _)) = runner._plans._compiled
        R_c[0] = 1e300  # what a run left behind in the value table and an input buffer
        next(cc for cc in compiled.values() if cc.sets).sets[0][3][0] = -7.0
        second = _bits(runner, A)
        assert runner._plans.replayed["compiled"] == 1
    finally:
        runner.close()
    assert list(R_c) != [] and 1e300 not in list(R_c)
    runner = _runner(native_fmus)
    try:
        assert second == _bits(runner, A)
    finally:
        runner.close()


def test_plan_retarget_refuses_a_table_of_another_width(native_fmus):
    runner = _runner(native_fmus)
    try:
        _bits(runner, A)
        plan = runner._plans._packed[1]
        import ctypes

        with pytest.raises(ValueError):
            plan.retarget(t0=0.0, h=0.01, n_steps=10, data=(ctypes.c_double * 1000)(),
                          n_columns=plan.n_columns + 1)
    finally:
        runner.close()


def _configuration(got):
    system, report, step, start, stop = got
    params = [(c.name, [(p.name, p.type, repr(p.value)) for p in c.parameters.values()])
              for c in system.components.values()]
    return (params, report.as_list(), [(n, list(v.items())) for n, v in
                                       report.start_values.items()],
            report.order, report.interfaces, step, start, stop)


def test_a_run_reseeded_is_configured_as_a_whole_configuration(native_fmus):
    """A run that differs from one before it in its seed alone is reseeded; its system and
    report are the ones configure makes, binding for binding and check for check."""
    runner = _runner(native_fmus)
    try:
        runner.run_table(A)  # configures A whole, kept without its seed
        for seed in (0, 4, 2**31 - 1):
            cfg = RunConfig(run_id="", scenario=A.scenario, scenario_source=A.scenario_source,
                            controller=A.controller, seed=seed)
            key = next(iter(runner._configured))
            reseeded = runner._configured[key].reseeded(seed)
            assert reseeded is not None
            whole = runner._configure(cfg, runner._system, runner._fmus, runner._loaded,
                                      runner._preflight)
            assert _configuration(reseeded) == _configuration(whole), seed
            assert reseeded[0].components["plant"].parameters["seed"].value == seed
        # a seed the plant refuses is configured whole, and the run fails naming it
        out = execute_run(runner, RunConfig(run_id="", scenario=A.scenario,
                                            scenario_source=A.scenario_source,
                                            controller=A.controller, seed=2**40))
        assert out["status"] != "ok" and "plant.seed" in out["status"]
        # the next seed's run, reseeded in this host, is its run in a fresh host
        c5 = RunConfig(run_id="", scenario=A.scenario, scenario_source=A.scenario_source,
                       controller=A.controller, seed=5)
        used = _bits(runner, c5)
    finally:
        runner.close()
    runner = _runner(native_fmus)
    try:
        assert used == _bits(runner, c5)
    finally:
        runner.close()


def test_a_pooled_native_controller_builds_each_runs_parameters_not_a_kept_one(native_fmus):
    """The native controller keeps the controllers it built and copies one back for
    parameter values equal to the bit: runs that differ in a Riccati input (R_v) or only
    in the last parameter (b_max), one after another in one host and back again, each
    equal that run in a fresh host, to the bit."""
    def cfg(params):
        return RunConfig(run_id="", scenario="scenario1", scenario_source="scenario1",
                         controller="VIC+IFC", seed=3, params=params)

    configs = [cfg({}), cfg({"controller.R_v": 1e-4}), cfg({"controller.b_max": -10.0}),
               cfg({"controller.R_v": 1e-4, "controller.b_max": -10.0}),
               cfg({"controller.R_v": 1e-4}), cfg({})]
    runner = _runner(native_fmus)
    try:
        used = [_bits(runner, c) for c in configs]
        assert runner.pool.reused >= len(configs) - 1  # really the same instances
    finally:
        runner.close()
    for c, got in zip(configs[:4], used[:4], strict=True):
        runner = _runner(native_fmus)
        try:
            assert got == _bits(runner, c), c.params
        finally:
            runner.close()
    assert used[4] == used[1] and used[5] == used[0]
    assert len({u[2] for u in used[:4]}) == 4  # the four really differ


def test_a_recorded_tables_array_is_its_recorders_table(native_fmus):
    """``RunTable.to_numpy`` (what a host's metrics read): the recorder's rows in output
    order, value for value, whether it reads the storage directly or through
    ``Recorder.table``."""
    import numpy as np

    runner = _runner(native_fmus)
    try:
        table = runner.run_table(A)
        direct = table.to_numpy()
        rec = table.recorder
        assert direct.shape == (rec.rows, len(rec.order)) and rec.rows > 2
        assert np.array_equal(direct, rec.table(), equal_nan=True)  # through table()
        assert np.array_equal(table.to_numpy(), direct, equal_nan=True)
        rec.order = rec.order[1:] + rec.order[:1]  # another output order: the permutation
        assert np.array_equal(table.to_numpy()[:, -1], direct[:, 0], equal_nan=True)
    finally:
        runner.close()
