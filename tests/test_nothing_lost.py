"""No verb loses another's results, no interrupt loses a row, a tune stops and resumes
exactly: the output-folder guard (``orchestrator.engine.outdir``), the metric store under a
signal, and ``phri-cosim tune`` under SIGTERM and kill -9."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest

from orchestrator.cli import main
from orchestrator.engine import outdir
from orchestrator.engine.errors import ConfigError

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "orchestrator", "study", "data")


def digest(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def _holder(path, verb):
    """A child process holding ``path`` for ``verb`` until its stdin closes."""
    code = ("import sys; from orchestrator.engine import outdir\n"
            f"with outdir.claim({str(path)!r}, {verb!r}):\n"
            "    print('held', flush=True); sys.stdin.read()\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


# ---------------------------------------------------------------------------
# the guard


def _claim(path, verb, **kw):
    with outdir.claim(path, verb, **kw):
        pass


def test_a_folder_with_another_verbs_results_is_refused_unless_forced(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / "batch.json").write_text("{}")  # a batch folder from before the owner file
    (d / "metrics.csv").write_text("run_id\nabc\n")
    with pytest.raises(ConfigError, match=r"holds the results of phri-cosim batch \(batch.json"
                                          r", metrics.csv\).*--force"):
        _claim(d, "run")
    with outdir.claim(d, "batch"):  # the same verb resumes
        pass
    with outdir.claim(d, "run", force=True):
        pass
    assert outdir.owner(str(d))[0] == "run"
    with outdir.claim(d, "simulate"):  # a run's and a simulate's results are one kind
        pass
    with pytest.raises(ConfigError, match="holds the results of phri-cosim simulate"):
        _claim(d, "tune")
    (tmp_path / "f").write_text("x")
    with pytest.raises(ConfigError, match="is not a directory"):
        _claim(tmp_path / "f", "run")


def test_a_folder_being_written_is_refused_naming_the_verb_even_with_force(tmp_path):
    d = tmp_path / "d"
    holder = _holder(d, "batch")
    try:
        for verb in ("run", "batch", "report"):
            with pytest.raises(ConfigError, match="being written by phri-cosim batch"):
                _claim(d, verb, force=True)
    finally:
        holder.communicate("")
    with outdir.claim(d, "batch"):  # released with the process
        pass


def test_run_into_a_batch_folder_is_refused_and_the_batch_is_untouched(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('scenarios = ["scenario1"]\ncontrollers = ["SIC", "VIC"]\nseeds = 1\n')
    out = tmp_path / "out"
    assert main(["batch", str(spec), "--out", str(out), "--in-process", "--quiet",
                 "--workers", "1"]) == 0
    before = {name: digest(out / name) for name in ("metrics.csv", "batch.json")}
    capsys.readouterr()
    run = ["run", "--scenario", "scenario1", "--controller", "VIC", "--in-process",
           "--out", str(out)]
    assert main(run) == 2
    err = capsys.readouterr().err
    assert "holds the results of phri-cosim batch" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert before == {name: digest(out / name) for name in before}
    assert main(["report", str(out), "--out", str(out)]) == 2  # a report in place, too
    assert before == {name: digest(out / name) for name in before}
    assert main([*run, "--force"]) == 0  # asked for: the run's files replace the batch's
    assert len(pd.read_csv(out / "metrics.csv")) == 1


def test_a_batch_and_a_run_racing_on_one_folder_lose_no_row(tmp_path):
    """The batch is held at a gate after 2 of 8 runs; the run started meanwhile is refused
    at once; the batch then finishes with all 8 rows, and batch.json agrees."""
    sys.path.insert(0, HERE)
    from test_batch_runs import _gated_cli, _wait_rows

    spec = tmp_path / "spec.toml"
    spec.write_text('scenarios = ["scenario1"]\ncontrollers = ["SIC", "VIC"]\nseeds = 4\n')
    out = tmp_path / "out"
    gate = tmp_path / "gate"
    gate.write_text("2")
    env = dict(os.environ, PHRI_TEST_GATE=str(gate), PHRI_TEST_OUT=str(out))
    batch = _gated_cli(str(spec), "--out", str(out), "--workers", "1", "--quiet", env=env)
    _wait_rows(str(out), 2, batch)
    run = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "--scenario",
                          "scenario1", "--controller", "VIC", "--in-process", "--out", str(out),
                          "--force"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr
    assert "being written by phri-cosim batch" in run.stderr and "Traceback" not in run.stderr
    gate.write_text("")
    _, stderr = batch.communicate(timeout=600)
    assert batch.returncode == 0, stderr
    rows = pd.read_csv(out / "metrics.csv")
    assert len(rows) == 8 and rows["run_id"].is_unique and (rows["status"] == "ok").all()
    meta = json.loads((out / "batch.json").read_text())
    assert meta["runs"] == {"total": 8, "ok": 8, "failed": 0, "pending": 0}


# ---------------------------------------------------------------------------
# the metric store under a signal


def test_a_signal_during_a_rows_write_waits_until_the_row_is_counted(tmp_path, monkeypatch):
    """SIGINT delivered to another thread while the main thread writes a row (as a process
    signal may be, to any thread that does not mask it): the row is written *and* counted
    before the interrupt is raised, so batch.json (which counts ``rows``) agrees with the
    file."""
    from orchestrator.study.batch.store import MetricStore

    store = MetricStore(str(tmp_path / "metrics.csv")).open()
    real_fsync = os.fsync
    # Ctrl-C as an interactive Python has it: a suite started from a background job
    # inherits SIGINT ignored, and an ignored signal rightly stays ignored by the store
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    def fsync_then_signal(fd):
        t = threading.Thread(target=os.kill, args=(os.getpid(), signal.SIGINT))
        t.start()
        t.join()
        time.sleep(0.05)  # bytecodes run: a pending Python handler fires now, if it may
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync_then_signal)
    try:
        with pytest.raises(KeyboardInterrupt):
            store.append({"run_id": "r1", "status": "ok"})
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.setattr(os, "fsync", real_fsync)
    store.close()
    assert list(store.rows) == ["r1"]
    assert pd.read_csv(tmp_path / "metrics.csv")["run_id"].tolist() == ["r1"]


def test_rows_are_written_at_once_and_fsynced_in_groups(tmp_path, monkeypatch):
    """Every row is in the file as soon as append returns (a killed parent loses none);
    fsync runs at the first row, then not again within ``sync_interval``, and at close."""
    from orchestrator.study.batch.store import MetricStore

    synced = []
    real_fsync = os.fsync
    store = MetricStore(str(tmp_path / "metrics.csv"), sync_interval=3600.0).open()
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd)))
    for k in range(3):
        store.append({"run_id": f"r{k}", "status": "ok"})
    assert len(synced) == 1  # the first row only
    assert pd.read_csv(tmp_path / "metrics.csv")["run_id"].tolist() == ["r0", "r1", "r2"]
    store.close()
    assert len(synced) == 2  # the rest at close
    eager = MetricStore(str(tmp_path / "eager.csv"), sync_interval=0.0).open()
    synced.clear()
    for k in range(3):
        eager.append({"run_id": f"r{k}", "status": "ok"})
    eager.close()
    assert len(synced) == 3  # an interval of 0: a row, an fsync (nothing left at close)


# ---------------------------------------------------------------------------
# tune


def _tune_spec(tmp_path, trials):
    path = tmp_path / "study.toml"
    quick = os.path.abspath(os.path.join(DATA, "heldout", "short_quick.toml"))
    path.write_text(f"""trials = {trials}
seeds = 1
scenarios = [{json.dumps(quick)}]
heldout_seeds = 1
sampler = "tpe"
seed = 5
[space]
"controller.kp_ifc" = [0.5, 3.0]
"controller.ifc_reset" = [true, false]
""")
    return str(path)


def _tune_cli(spec, out):
    # a tune killed with -9 cannot remove its temporary files (its run hosts' spools):
    # they go under the test's own tmp_path, not the suite's temporary folder
    tmp = os.path.join(os.path.dirname(str(out)), "process-tmp")
    os.makedirs(tmp, exist_ok=True)
    env = dict(os.environ, TMPDIR=tmp, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(HERE), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))")
    return subprocess.Popen([sys.executable, "-c", code, "tune", spec, "--out", str(out),
                             "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)


def _rows_in_trials(out):
    """Rows of each trial batch's metrics.csv (header not counted)."""
    counts = {}
    root = out / "trials"
    for d in sorted(root.iterdir()) if root.is_dir() else ():
        m = d / "metrics.csv"
        if m.exists():
            counts[d.name] = max(0, m.read_bytes().count(b"\n") - 1)
    return counts


def _wait_mid_trial(out, proc, trial_dirs, limit=600.0):
    """Wait until the batch of trial number ``trial_dirs`` (counting from 1) has a row."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        counts = _rows_in_trials(out)
        if len(counts) >= trial_dirs and sum(1 for n in counts.values() if n >= 1) >= trial_dirs:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("the tune did not reach the trial")


def _complete_params(out):
    trials = pd.read_csv(out / "trials.csv")
    done = trials[trials["state"] == "COMPLETE"]
    return [(round(r["controller.kp_ifc"], 9), bool(r["controller.ifc_reset"]))
            for _, r in done.iterrows()], trials


def test_tune_stops_on_sigterm_unscored_resumes_after_kill_9_and_repeats_nothing(tmp_path):
    """The same study three ways: uninterrupted; and SIGTERM mid trial 0 (exit 143, the
    trial failed as interrupted, not scored), kill -9 mid trial 1, then a rerun to the end.
    The interrupted study completes the same trials, with the same parameters in the same
    order, as the uninterrupted one: no finished trial repeated, no sequence restarted."""
    ref_out, out = tmp_path / "ref", tmp_path / "out"
    spec = _tune_spec(tmp_path, trials=3)
    assert main(["tune", spec, "--out", str(ref_out), "--workers", "1"]) == 0
    reference, _ = _complete_params(ref_out)
    assert len(reference) == 3 and len(set(reference)) == 3

    proc = _tune_cli(spec, out)
    _wait_mid_trial(out, proc, 1)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "terminated" in stderr
    assert "trial 0 interrupted" in stdout and "rerun the same command" in stdout
    _, trials = _complete_params(out)
    assert list(trials["state"]) == ["FAIL"] and bool(trials.loc[0, "interrupted"])
    assert trials["claims_held"].isna().all()  # not scored on partial results
    kept = _rows_in_trials(out)
    # the finished runs of the trial are kept: all four when its batch, whose runs take
    # milliseconds, ended before the signal arrived (the trial is interrupted all the same,
    # above); a stop inside a batch is test_batch_runs's, whose runs are gated
    assert 1 <= sum(kept.values()) <= 4

    proc = _tune_cli(spec, out)
    _wait_mid_trial(out, proc, 2)
    proc.kill()  # kill -9 in the middle of the second trial
    proc.communicate(timeout=60)

    proc = _tune_cli(spec, out)
    stdout, stderr = proc.communicate(timeout=900)
    assert proc.returncode == 0, stderr
    assert stdout.strip().endswith("heldout.md")
    resumed, trials = _complete_params(out)
    assert resumed == reference
    for d, n in _rows_in_trials(out).items():  # every trial batch whole, no duplicate row
        rows = pd.read_csv(out / "trials" / d / "metrics.csv")
        assert n == 4 and rows["run_id"].is_unique
    # a rerun of the finished study runs nothing new
    again = _tune_cli(spec, out)
    stdout, stderr = again.communicate(timeout=600)
    assert again.returncode == 0 and "tune: 3 of 3 trials done" in stdout + stderr


def test_tune_checks_its_options_before_any_trial_and_locks_its_folder(tmp_path, capsys):
    spec = _tune_spec(tmp_path, trials=60)
    out = tmp_path / "out"
    assert main(["tune", spec, "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "--workers must be an integer >= 1" in err and "Traceback" not in err
    assert not out.exists()  # nothing ran, no study.db with 60 failed trials
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'trials = 1\nscenarios = ["nope"]\n[space]\n"controller.kp_ifc" = [1, 2]\n')
    assert main(["tune", str(bad), "--out", str(out)]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err and not out.exists()
    bad.write_bytes(b'trials = 1\n# \xff\n')
    assert main(["tune", str(bad), "--out", str(out)]) == 2
    assert "is not UTF-8 text" in capsys.readouterr().err
    holder = _holder(out, "tune")
    try:
        assert main(["tune", spec, "--out", str(out), "--workers", "1"]) == 2
        assert "being written by phri-cosim tune" in capsys.readouterr().err
    finally:
        holder.communicate("")
    assert not (out / "study.db").exists()


# ---------------------------------------------------------------------------
# run and simulate over the Python FMUs under a signal

AS_FROM_A_TERMINAL = ("import signal, sys; "
                      "signal.signal(signal.SIGINT, signal.default_int_handler); "
                      "from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))")


def _signal_while_stepping(args, signum, tmp_path):
    """Start the CLI with ``args``, send ``signum`` once the master steps (its debug line
    "step loop"), return (exit code, stderr)."""
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen([sys.executable, "-c", AS_FROM_A_TERMINAL, "-v", *args],
                                stdout=subprocess.DEVNULL, stderr=err)
        end = time.monotonic() + 300
        while "step loop" not in err_path.read_text() and time.monotonic() < end:
            assert proc.poll() is None, err_path.read_text()
            time.sleep(0.05)
        proc.send_signal(signum)
        proc.wait(timeout=120)
    return proc.returncode, err_path.read_text()


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_over_the_python_fmus_stops_on_a_signal_and_says_so(tmp_path, built_fmus, signum,
                                                                code):
    """The signal ends the run between two steps (not inside the FMU's embedded Python,
    which would report an FMU failure and exit 3): exit 130/143, run.json "interrupted",
    the rows so far kept with --save-partial."""
    (tmp_path / "long.toml").write_text('name = "long"\nduration = 3000.0\n'
                                        'waypoints = [[0.0, 0.0], [3000.0, 1.0]]\n')
    out = tmp_path / "out"
    rc, err = _signal_while_stepping(
        ["run", "--scenario", str(tmp_path / "long.toml"), "--controller", "VIC",
         "--fmu", f"plant={built_fmus['plant']}", "--fmu",
         f"controller={built_fmus['controller']}", "--save-partial", "--out", str(out)],
        signum, tmp_path)
    assert rc == code, err
    assert "Traceback" not in err and "fmi2Fatal" not in err
    record = json.loads((out / "run.json").read_text())
    name = signal.Signals(signum).name
    assert record["status"] == f"interrupted ({name})" and record["complete"] is False
    partial = pd.read_csv(out / "timeseries.partial.csv")
    # every row counted is kept; on a loaded machine the signal can land before the
    # second step, so the start row alone is a valid outcome
    assert len(partial) == record["rows"] >= 1
    assert (out / "FAILED").exists() and not (out / "timeseries.csv").exists()


def test_simulate_one_python_fmu_stops_on_sigterm_and_says_so(tmp_path, built_fmus):
    out = tmp_path / "out"
    rc, err = _signal_while_stepping(["simulate", built_fmus["plant"], "--stop-time", "5000",
                                      "--out", str(out)], signal.SIGTERM, tmp_path)
    assert rc == 143, err
    assert "Traceback" not in err and "fmi2Fatal" not in err
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "interrupted (SIGTERM)" and record["complete"] is False
    assert 1 < record["rows"] < 500_001


def test_a_verb_that_fails_before_writing_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "new"
    assert main(["run", "--scenario", "nope", "--controller", "VIC", "--in-process",
                 "--out", str(out)]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err
    assert not out.exists()
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    assert main(["run", "--scenario", "nope", "--controller", "VIC", "--in-process",
                 "--out", str(out)]) == 2
    assert (out / "mine.txt").read_text() == "kept"  # a folder that was there stays
