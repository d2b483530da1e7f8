"""Batches through the FMUs and the master: instance reuse (fmi2Reset), failures, Dask.

The reference is the master's public API, ``orchestrator.study.api.run``, which
instantiates fresh FMU instances for every run: the batch's FMU runner, which
resets and reuses them, must give the same numbers bit for bit.
"""

import json
import os

import pandas as pd
import pytest

from orchestrator.engine.fmu import file_sha256
from orchestrator.study import api
from orchestrator.study.batch import FMURunner, load_metrics, load_spec, run_batch
from orchestrator.study.metrics import METRIC_COLUMNS

SPEC = ('scenarios = ["short.toml"]\ncontrollers = ["SIC", "VIC+IFC"]\nseeds = [0, 1]\n'
        '[grid]\n"controller.Kp" = [1000.0, -1.0]\n')


@pytest.fixture
def fmu_spec(tmp_path, built_fmus, monkeypatch):
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", os.path.dirname(built_fmus["plant"]))
    (tmp_path / "short.toml").write_text('name = "short"\nduration = 2.0\n'
                                         'waypoints = [[0.2, 0.0], [1.4, 0.4]]\n')
    (tmp_path / "spec.toml").write_text(SPEC)
    return str(tmp_path / "spec.toml")


def test_fmu_runner_resets_and_reuses_instances_and_equals_fresh_instances(fmu_spec):
    spec = load_spec(fmu_spec)
    options, fmus = FMURunner.prepare(spec)
    runs = {(r.controller, r.seed, r.params["controller.Kp"]): r for r in spec.runs("fmu")}
    runner = FMURunner(**options)
    try:
        sequence = [("SIC", 0, 1000.0), ("VIC+IFC", 1, -1.0), ("VIC+IFC", 1, 1000.0),
                    ("SIC", 1, 1000.0)]
        results = {}
        for key in sequence:
            try:
                results[key] = runner.run(runs[key])
            except Exception as exc:  # the failing run of the sequence
                results[key] = exc
        assert type(results[("VIC+IFC", 1, -1.0)]).__name__ == "FMUError"
        # 2 instances at first; the failed controller instance was freed and replaced
        assert (runner.pool.instantiated, runner.pool.reused) == (3, 5)
        for key in sequence:
            if key[2] < 0:
                continue
            cfg = runs[key]
            fresh = api.run(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params)
            pd.testing.assert_frame_equal(results[key], fresh.timeseries, check_exact=True)
    finally:
        runner.close()
    assert fmus["plant"]["sha256"] == file_sha256(fmus["plant"]["path"])


def test_fmu_batch_records_fmu_failures_and_fmu_hashes(fmu_spec, tmp_path, built_fmus,
                                                      caplog):
    out = str(tmp_path / "out")
    outcome = run_batch(fmu_spec, out, runner="fmu", workers=1)
    assert (outcome.ran, outcome.ok, outcome.failed) == (8, 4, 4)
    assert list(outcome.hosts.values()) == [8]  # one host ran every run
    df = load_metrics(out)
    bad = df[df["controller.Kp"] < 0]
    assert all(s.startswith("FMUError: FMU 'controller' (HapticController.fmu) returned "
                            "fmi2Error from fmi2EnterInitializationMode") for s in bad["status"])
    assert all("'Kp' must be >= 0" in s for s in bad["status"])
    for _, row in df[df["status"] == "ok"].iterrows():
        fresh = api.run(str(tmp_path / "short.toml"), row["controller"], int(row["seed"]),
                        {"controller.Kp": 1000.0})
        assert {k: row[k] for k in METRIC_COLUMNS} == fresh.metrics
    # the same spec through the in-process runner: the same metrics (FMU == core)
    reference = str(tmp_path / "in-process")
    run_batch(fmu_spec, reference, runner="in-process", workers=1)
    ref = load_metrics(reference)
    merged = df.merge(ref, on=["scenario", "controller", "seed", "controller.Kp"],
                      suffixes=("", "_ref"))
    assert len(merged) == 8
    assert ((merged["status"] == "ok") == (merged["status_ref"] == "ok")).all()
    ok = merged[merged["status"] == "ok"]
    for k in METRIC_COLUMNS:
        assert ok[k].to_numpy() == pytest.approx(ok[f"{k}_ref"].to_numpy(), rel=1e-9)
    meta = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert meta["runner"] == "fmu"
    assert {role: info["sha256"] for role, info in meta["fmus"].items()} == {
        role: file_sha256(path) for role, path in built_fmus.items()}
    # resumed with other FMUs (here: batch.json remembers another plant): it says plainly
    # what it keeps and why, and how to rerun everything
    meta["fmus"]["plant"]["sha256"] = "0" * 64
    (tmp_path / "out" / "batch.json").write_text(json.dumps(meta))
    with caplog.at_level("WARNING"):
        again = run_batch(fmu_spec, out, runner="fmu", workers=1)
    assert again.ran == 0
    note = [r.getMessage() for r in caplog.records if "changed since" in r.getMessage()]
    assert len(note) == 1 and "the FMUs of plant changed" in note[0]
    assert "the 8 runs already in metrics.csv are kept" in note[0]
    assert "only the 0 others run with the new ones" in note[0] and "another --out" in note[0]


def test_fmu_batch_on_a_dask_cluster_ships_the_fmus_and_equals_the_local_pool(
        fmu_spec, tmp_path):
    distributed = pytest.importorskip("distributed")
    local, joined = str(tmp_path / "local"), str(tmp_path / "dask")
    run_batch(fmu_spec, local, runner="fmu", workers=2)
    import dask

    scratch = str(tmp_path / "dask")  # Dask's scratch space, pytest's folder
    with dask.config.set({"temporary-directory": scratch}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, local_directory=scratch) as cluster:
        run_batch(fmu_spec, joined, runner="fmu", scheduler=cluster.scheduler_address)
    a, b = (load_metrics(d).drop(columns=["wall_time"]).sort_values("run_id")
            .reset_index(drop=True) for d in (local, joined))
    pd.testing.assert_frame_equal(a, b, check_exact=True)


@pytest.mark.parametrize("duration", [2.0, 120.0])
def test_metrics_from_the_recorded_table_equal_the_dataframes_bit_for_bit(
        tmp_path, native_fmus, duration):
    """A batch host's 1D metrics read the recorded table (``RunTable``), not the DataFrame
    (laid out column by column where the table is row by row): the same bits, also for a
    run longer than numpy's reduction buffer (8192 values)."""
    import math
    import struct

    from orchestrator.engine.fmu import FMUModel
    from orchestrator.study.batch.runners import RunTable
    from orchestrator.study.batch.spec import RunConfig
    from orchestrator.study.metrics import metrics_from_timeseries

    scenario = tmp_path / "s.toml"
    scenario.write_text(f'name = "s"\nduration = {duration!r}\n'
                        f'waypoints = [[0.2, 0.0], [{duration * 0.6!r}, 0.4]]\n')
    paths = {"plant": native_fmus["plant2"], "controller": native_fmus["controller2"]}
    runner = FMURunner(fmus={r: (str(p), FMUModel.load(p).sha256) for r, p in paths.items()})
    try:
        cfg = RunConfig(run_id="", scenario="s", scenario_source=str(scenario),
                        controller="VIC+IFC", seed=3)
        table = runner.run_table(cfg)
        assert isinstance(table, RunTable) and len(table.to_numpy()) > (
            8192 if duration > 100 else 100)
        from_table = metrics_from_timeseries(table)
        from_frame = metrics_from_timeseries(table.frame())
    finally:
        runner.close()
    assert from_table.keys() == from_frame.keys()
    assert all(math.isfinite(v) for v in from_table.values())
    assert {k: struct.pack("d", v) for k, v in from_table.items()} == \
        {k: struct.pack("d", v) for k, v in from_frame.items()}
