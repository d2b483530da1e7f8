"""Batch engine end to end with the in-process runner: failures, timeouts, crashes, resume.

Runs are real closed-loop simulations of short scenarios (a few seconds of
simulated time, ~10 ms each). The plug-in run functions below are loaded by the
engine's run hosts through the ``module:function`` runner interface; they make
a chosen run crash its process or hang, which is the engine's business to
survive.
"""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from timing import calibrated_timeout

from orchestrator.study.batch import load_metrics, load_spec, run_batch
from orchestrator.study.batch.hosts import HOST_DEPTH
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.metrics import METRIC_COLUMNS, metrics_from_timeseries


def scenario_file(path, duration, name="short"):
    path.write_text(f'name = "{name}"\nduration = {duration}\n'
                    f'waypoints = [[0.2, 0.0], [{duration * 0.7:.3f}, 0.4]]\n')
    return path


def write_spec(tmp_path, text, duration=2.0):
    scenario_file(tmp_path / "short.toml", duration)
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return str(path)


def in_process(cfg):
    return run_in_process(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params)


def crash_or_hang(cfg):
    """Seed 1 kills its process with SIGSEGV, seed 2 never returns, others run for real."""
    if cfg.seed == 1:
        os.kill(os.getpid(), signal.SIGSEGV)
    if cfg.seed == 2:
        time.sleep(3600)
    return in_process(cfg)


def fails_until_marker(cfg):
    """Odd seeds fail until the file named by $PHRI_TEST_MARKER exists."""
    if cfg.seed % 2 and not os.path.exists(os.environ["PHRI_TEST_MARKER"]):
        raise RuntimeError("transient failure\nsecond line never reaches the CSV")
    return in_process(cfg)


def _row_count(out):
    try:
        with open(os.path.join(out, "metrics.csv"), "rb") as fh:
            return max(fh.read().count(b"\n") - 1, 0)
    except FileNotFoundError:
        return 0


def gated(cfg):
    """A real run that starts only while $PHRI_TEST_OUT/metrics.csv has fewer rows than
    the number in the file $PHRI_TEST_GATE (empty: no limit); otherwise it waits for the
    test to open the gate, or exits when the batch that started its host is gone."""
    parent = os.getppid()
    while True:
        with open(os.environ["PHRI_TEST_GATE"]) as fh:
            limit = fh.read().strip()
        if not limit or _row_count(os.environ["PHRI_TEST_OUT"]) < int(limit):
            return in_process(cfg)
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.01)


def rows(out):
    with open(os.path.join(out, "metrics.csv"), newline="") as fh:
        return list(csv.DictReader(fh))


def test_failure_isolation_invalid_parameter_and_non_finite_metrics(tmp_path):
    # "still": the human never moves and there is no noise, so no energy flows and the
    # efficiency (3.8) is 0/0; Kp = -1 is refused by the controller core
    (tmp_path / "still.toml").write_text('name = "still"\nduration = 1.0\n'
                                         'waypoints = [[0.0, 0.0], [1.0, 0.0]]\n')
    spec = write_spec(tmp_path, 'scenarios = ["short.toml", "still.toml"]\n'
                                'controllers = ["SIC", "VIC"]\nseeds = [0]\n'
                                '[grid]\n"controller.Kp" = [1000.0, -1.0]\n'
                                '[fixed]\n"plant.v_noise" = 0.0\n"plant.F_noise" = 0.0\n')
    outcome = run_batch(spec, str(tmp_path / "out"), runner="in-process", workers=2)
    assert (outcome.ran, outcome.ok, outcome.failed) == (8, 2, 6)
    assert len(outcome.hosts) <= 2  # two run hosts, each reused across runs
    df = load_metrics(str(tmp_path / "out"))
    assert len(df) == 8 and df["run_id"].is_unique
    bad_kp = df[df["controller.Kp"] == -1.0]
    assert len(bad_kp) == 4
    assert set(bad_kp["status"]) == {"ControllerParameterError: controller parameter 'Kp' "
                                     "must be >= 0, got -1.0"}
    still = df[(df["controller.Kp"] == 1000.0) & (df["scenario"] == "still")]
    assert list(still["status"]) == ["non-finite metric(s): efficiency, relative_effort"] * 2
    assert (still["E_r"] == 0.0).all() and still["efficiency"].isna().all()
    ok = df[df["status"] == "ok"]
    assert len(ok) == 2 and set(ok["scenario"]) == {"short"}
    for _, row in ok.iterrows():  # the batch row equals the runner called directly
        direct = metrics_from_timeseries(run_in_process(
            str(tmp_path / "short.toml"), row["controller"], 0,
            {"controller.Kp": 1000.0, "plant.v_noise": 0.0, "plant.F_noise": 0.0}))
        assert {k: row[k] for k in METRIC_COLUMNS} == direct
        assert row["wall_time"] > 0


def test_crashed_worker_and_hung_run_are_recorded_and_the_batch_goes_on(tmp_path):
    spec = write_spec(tmp_path, 'scenarios = ["short.toml"]\ncontrollers = ["SIC", "VIC"]\n'
                                'seeds = [0, 1, 2, 3]\n')
    out = str(tmp_path / "out")
    timeout = calibrated_timeout(tmp_path, 'scenarios = ["short.toml"]\n'
                                           'controllers = ["SIC", "VIC"]\nseeds = [0]\n',
                                 "test_batch_runs:in_process")
    outcome = run_batch(spec, out, runner="test_batch_runs:crash_or_hang", workers=2,
                        run_timeout=timeout)
    status = {(r["controller"], r["seed"]): r["status"] for r in rows(out)}
    assert len(status) == 8 and outcome.ok == 4
    for c in ("SIC", "VIC"):
        assert status[(c, "0")] == status[(c, "3")] == "ok"
        assert status[(c, "1")] == "worker crashed: killed by signal SIGSEGV"
        assert status[(c, "2")] == (f"timeout: run exceeded --run-timeout {timeout:g} s; "
                                    "worker killed")


def test_retry_failed_reruns_only_failed_runs_without_duplicates(tmp_path, monkeypatch):
    marker = tmp_path / "marker"
    monkeypatch.setenv("PHRI_TEST_MARKER", str(marker))
    spec = write_spec(tmp_path, 'scenarios = ["short.toml"]\ncontrollers = ["VIC"]\n'
                                'seeds = 4\n')
    out = str(tmp_path / "out")
    kw = {"runner": "test_batch_runs:fails_until_marker", "workers": 2}
    first = run_batch(spec, out, **kw)
    assert (first.ok, first.failed) == (2, 2)
    assert {r["status"] for r in rows(out)} == {"ok", "RuntimeError: transient failure"}
    marker.write_text("")
    assert run_batch(spec, out, **kw).ran == 0  # failed runs are finished runs
    ok_before = [r for r in rows(out) if r["status"] == "ok"]
    again = run_batch(spec, out, retry_failed=True, **kw)
    assert (again.ran, again.ok) == (2, 2)
    after = rows(out)
    assert len(after) == 4 and len({r["run_id"] for r in after}) == 4
    assert all(r["status"] == "ok" for r in after)
    assert after[:2] == ok_before  # finished rows untouched


def test_save_timeseries_writes_parquet_matching_the_metrics(tmp_path):
    spec = write_spec(tmp_path, 'scenarios = ["short.toml"]\ncontrollers = ["VIC+IFC"]\n'
                                'seeds = [0, 5]\n[fixed]\n"plant.F_noise" = 1.0\n')
    out = str(tmp_path / "out")
    run_batch(spec, out, runner="in-process", workers=1, save_timeseries=True)
    df = load_metrics(out)
    for _, row in df.iterrows():
        ts = pd.read_parquet(os.path.join(out, "timeseries", f"{row['run_id']}.parquet"))
        assert list(ts.columns)[:3] == ["time", "plant.x", "plant.v"]
        assert metrics_from_timeseries(ts) == {k: row[k] for k in METRIC_COLUMNS}
    assert set(df["plant.F_noise"]) == {1.0}


def test_batch_json_records_spec_versions_and_invocations(tmp_path):
    import json
    spec = write_spec(tmp_path, 'scenarios = ["short.toml", "scenario2"]\n'
                                'controllers = ["SIC"]\nseeds = 1\n')
    out = str(tmp_path / "out")
    run_batch(spec, out, runner="in-process", workers=1, argv=["phri-cosim", "batch"])
    run_batch(spec, out, runner="in-process", workers=1)
    meta = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert meta["spec"]["scenarios"] == [str(tmp_path / "short.toml"), "scenario2"]
    assert meta["runner"] == "in-process" and meta["fmus"] == {}
    assert meta["versions"]["pandas"] == pd.__version__
    assert meta["runs"] == {"total": 2, "ok": 2, "failed": 0, "pending": 0}
    assert [i["ran"] for i in meta["invocations"]] == [2, 0]
    with pytest.raises(ValueError, match="holds a batch run with the 'in-process' runner"):
        run_batch(load_spec(spec), out, runner="test_batch_runs:in_process")


def _cli(*args, **kw):
    """A real ``phri-cosim batch`` process (the console script when installed)."""
    exe = shutil.which("phri-cosim")
    cmd = [exe] if exe else [sys.executable, "-m", "orchestrator.cli"]
    return subprocess.Popen([*cmd, "batch", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


# The CLI as a terminal starts it: Ctrl-C raises KeyboardInterrupt even when this test
# process was started with SIGINT ignored (a background job of a script), which a child
# would otherwise inherit and keep, as Python does for an ignored SIGINT.
AS_FROM_A_TERMINAL = ("import signal, sys; "
                      "signal.signal(signal.SIGINT, signal.default_int_handler); "
                      "from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))")


def _gated_cli(*args, **kw):
    """A real batch CLI process whose runs are ``gated`` (the plug-in runner above)."""
    env = dict(kw.pop("env", os.environ))
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__),
                                         env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.Popen([sys.executable, "-c", AS_FROM_A_TERMINAL, "batch", *args,
                             "--runner", "test_batch_runs:gated"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


def _wait_rows(out, n, proc, limit=600.0):
    path = os.path.join(out, "metrics.csv")
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if os.path.exists(path):
            with open(path, "rb") as fh:
                if fh.read().count(b"\n") - 1 >= n:
                    return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError(f"no {n} rows within {limit} s")


def test_resume_after_ctrl_c_and_after_kill_no_duplicates_nothing_lost(tmp_path):
    """The runs are gated (``gated``): each phase lets a few rows through and holds the
    rest, so the batch is certainly still running when the signal arrives."""
    spec = write_spec(tmp_path, 'scenarios = ["short.toml"]\n'
                                'controllers = ["SIC", "VIC", "SIC+IFC", "VIC+IFC"]\n'
                                'seeds = 12\n', duration=4.0)
    out = str(tmp_path / "out")
    gate = tmp_path / "gate"
    # the batch is killed with SIGKILL below and cannot remove its temporary files: they
    # go under tmp_path (tests/tempdir.py)
    (tmp_path / "tmp").mkdir()
    env = dict(os.environ, PHRI_TEST_GATE=str(gate), PHRI_TEST_OUT=out,
               TMPDIR=str(tmp_path / "tmp"))
    expected = {r.run_id for r in load_spec(spec).runs("test_batch_runs:gated")}
    args = (spec, "--out", out, "--workers", "2")

    # Ctrl-C (SIGINT to the whole process group, as a terminal sends it): a clean stop,
    # exit code 130, the finished rows kept
    gate.write_text("3")
    proc = _gated_cli(*args, start_new_session=True, env=env)
    _wait_rows(out, 3, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "rerun the same command to resume" in err
    first = rows(out)
    # a host holds two runs (the one it runs and the next) and starts the next as soon as
    # it has reported the last, before the parent has written that row: each of the two
    # hosts may pass two runs through the gate before the limit shows in metrics.csv
    in_flight = 2 * HOST_DEPTH  # --workers 2
    assert 3 <= len(first) <= 3 + in_flight

    # SIGKILL: no chance to clean up at all
    gate.write_text(str(len(first) + 3))
    proc = _gated_cli(*args, env=env)
    _wait_rows(out, len(first) + 3, proc)
    proc.kill()
    proc.wait(timeout=120)
    second = rows(out)
    assert len(first) + 3 <= len(second) <= len(first) + 3 + in_flight
    assert second[:len(first)] == first

    gate.write_text("")
    proc = _gated_cli(*args, env=env)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert f"{len(expected) - len(second)} to run" in err
    final = rows(out)
    ids = [r["run_id"] for r in final]
    assert len(ids) == len(set(ids)) == len(expected) and set(ids) == expected
    assert final[:len(second)] == second
    assert all(r["status"] == "ok" for r in final)


def test_cli_run_timeout_kills_a_real_long_run(tmp_path):
    scenario_file(tmp_path / "long.toml", 3000.0, name="long")
    spec = write_spec(tmp_path, 'scenarios = ["short.toml", "long.toml"]\n'
                                'controllers = ["SIC"]\nseeds = 1\n')
    out = str(tmp_path / "out")
    # the long run simulates 1500 times the short one: it outlasts any timeout that the
    # short run, measured now, fits in 20 times over
    timeout = calibrated_timeout(tmp_path, 'scenarios = ["short.toml"]\n'
                                           'controllers = ["SIC"]\nseeds = 1\n', "in-process")
    proc = _cli(spec, "--out", out, "--in-process", "--workers", "1", "--run-timeout",
                f"{timeout:g}")
    stdout, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    status = {r["scenario"]: r["status"] for r in rows(out)}
    assert status == {"short": "ok",
                      "long": f"timeout: run exceeded --run-timeout {timeout:g} s; worker killed"}
    assert "1 ok, 1 failed" in err and "short" in stdout  # the summary table


def test_the_run_queued_behind_a_crash_runs_on_a_fresh_host_once(tmp_path):
    """A host holds the next run while it runs one (``hosts.HOST_DEPTH``): when it crashes,
    the run it had not started goes back to the queue and runs once, on a new host."""
    from orchestrator.study.batch.hosts import HOST_DEPTH

    assert HOST_DEPTH >= 2  # else nothing is queued behind the crash
    spec = write_spec(tmp_path, 'scenarios = ["short.toml"]\ncontrollers = ["SIC"]\n'
                                'seeds = [0, 1, 3]\n')
    out = str(tmp_path / "out")
    outcome = run_batch(spec, out, runner="test_batch_runs:crash_or_hang", workers=1)
    status = {r["seed"]: r["status"] for r in rows(out)}
    assert status == {"0": "ok", "1": "worker crashed: killed by signal SIGSEGV", "3": "ok"}
    assert (outcome.ran, outcome.ok, outcome.failed) == (3, 2, 1)
    assert len(outcome.hosts) == 2  # seed 3 ran on the host started after the crash
