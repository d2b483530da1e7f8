"""A real Dask LocalCluster (2 worker processes) gives the local pool's rows, row for row."""

import importlib
import os
import subprocess
import sys

import pandas as pd
import pytest
from timing import calibrated_timeout

from orchestrator.study.batch import DASK_MAX_CHUNK, dask_chunk_size, load_metrics, run_batch

distributed = pytest.importorskip("distributed")

SPEC = ('scenarios = ["short.toml"]\ncontrollers = ["SIC", "VIC+IFC"]\nseeds = [0, 3]\n'
        '[grid]\n"controller.b0" = [20.0, 30.0]\n"controller.Kp" = [1000.0, -5.0]\n')


@pytest.fixture
def spec(tmp_path):
    (tmp_path / "short.toml").write_text('name = "short"\nduration = 2.0\n'
                                         'waypoints = [[0.2, 0.0], [1.4, 0.4]]\n')
    (tmp_path / "spec.toml").write_text(SPEC)
    return str(tmp_path / "spec.toml")


def _table(out):
    df = load_metrics(out).drop(columns=["wall_time"])
    return df.sort_values("run_id").reset_index(drop=True)


def test_dask_local_cluster_equals_local_pool_row_for_row(spec, tmp_path):
    local, dask = str(tmp_path / "local"), str(tmp_path / "dask")
    run_batch(spec, local, runner="in-process", workers=2)
    # the CLI path: --dask-local starts a LocalCluster with 2 worker processes
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "batch", spec, "--out", dask,
                           "--in-process", "--dask-local", "--workers", "2"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "dask-local executor" in proc.stderr
    a, b = _table(local), _table(dask)
    assert len(a) == 16 and (a["status"] == "ok").sum() == 8  # Kp = -5 fails, recorded
    pd.testing.assert_frame_equal(a, b, check_exact=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    import dask
    from distributed import LocalCluster

    scratch = str(tmp_path_factory.mktemp("dask"))  # Dask's scratch space, pytest's folder
    with dask.config.set({"temporary-directory": scratch}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                         dashboard_address=None, local_directory=scratch) as cluster:
        yield cluster


def test_scheduler_address_joins_a_running_cluster(spec, tmp_path, cluster):
    from distributed import Client

    out = str(tmp_path / "joined")
    outcome = run_batch(spec, out, runner="in-process", scheduler=cluster.scheduler_address)
    assert (outcome.ran, outcome.ok, outcome.failed) == (16, 8, 8)
    # each worker process built one run host and reused it for all its runs
    assert 1 <= len(outcome.hosts) <= 2 and sum(outcome.hosts.values()) == 16
    with Client(cluster) as client:
        kept = client.run(lambda: len(importlib.import_module("orchestrator.study.batch.cluster")
                                      ._DASK_HOSTS["idle"]))
    assert sum(kept.values()) == len(outcome.hosts)
    assert run_batch(spec, out, runner="in-process", scheduler=cluster.scheduler_address).ran == 0
    local = str(tmp_path / "local")
    run_batch(spec, local, runner="in-process", workers=1)
    pd.testing.assert_frame_equal(_table(local), _table(out), check_exact=True)
    assert os.path.exists(os.path.join(out, "batch.json"))


def test_crash_and_timeout_inside_dask_workers_are_recorded(tmp_path, cluster):
    (tmp_path / "short.toml").write_text('name = "short"\nduration = 1.0\n'
                                         'waypoints = [[0.2, 0.0], [0.8, 0.2]]\n')
    (tmp_path / "spec.toml").write_text('scenarios = ["short.toml"]\ncontrollers = ["VIC"]\n'
                                        'seeds = [0, 1, 2, 3]\n')
    out = str(tmp_path / "out")
    timeout = calibrated_timeout(tmp_path, 'scenarios = ["short.toml"]\ncontrollers = ["VIC"]\n'
                                           'seeds = [0]\n', "test_batch_runs:in_process")
    run_batch(str(tmp_path / "spec.toml"), out, runner="test_batch_runs:crash_or_hang",
              scheduler=cluster.scheduler_address, run_timeout=timeout)
    status = dict(zip(*(load_metrics(out)[c] for c in ("seed", "status")), strict=True))
    assert status == {0: "ok", 1: "worker crashed: killed by signal SIGSEGV",
                      2: f"timeout: run exceeded --run-timeout {timeout:g} s; worker killed",
                      3: "ok"}


def test_dask_tasks_hold_chunks_of_runs_with_every_worker_kept_busy():
    assert dask_chunk_size(16, 2) == 2  # 8 tasks: 4 per worker
    assert dask_chunk_size(1, 2) == dask_chunk_size(0, 2) == 1
    assert dask_chunk_size(10_000, 2) == DASK_MAX_CHUNK
    assert dask_chunk_size(100, 0) == DASK_MAX_CHUNK


def test_a_planar_batch_on_the_cluster_equals_the_local_pool(tmp_path, cluster, planar_fmus):
    """The planar study's FMU runner in Dask worker processes: the local pool's rows."""
    spec = tmp_path / "planar.toml"
    spec.write_text('study = "planar"\nscenarios = ["rotate"]\nstrategies = ["per-axis", '
                    f'"classifier"]\nseeds = [0, 1]\n[fmus]\nplant = "{planar_fmus["plant"]}"\n'
                    f'controller = "{planar_fmus["controller"]}"\n')
    local, dask = str(tmp_path / "local"), str(tmp_path / "dask")
    run_batch(str(spec), local, workers=2)
    outcome = run_batch(str(spec), dask, scheduler=cluster.scheduler_address)
    assert (outcome.ok, outcome.failed) == (4, 0)
    a, b = _table(local), _table(dask)
    assert list(a["status"]) == ["ok"] * 4
    pd.testing.assert_frame_equal(a, b, check_exact=True)
