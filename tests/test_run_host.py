"""A crashing, hanging or stuck FMU in ``run`` and ``simulate`` without a watchdog flag: the
forked run host (``orchestrator.engine.watchdog``) makes it an FMU error, exit 3 (130/143
when a signal ended it), with one line naming the FMU and the call, ``run.json`` saying
what happened, the rows recorded before it kept with ``--save-partial`` (the same bytes
as the first rows of the same run without the fault), no traceback, and nothing left in
the temp folder.

The faults come from the C fault controller of ``security_fmus`` (a segfault in
fmi2DoStep, an abort() in fmi2ExitInitializationMode, a sleep in C), driving the native
plant in the shipped system, or alone (``simulate MODEL.fmu``).
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import security_fmus as sf
from tools import needs_compiler

pytestmark = needs_compiler

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
GUARD = {".phri-cosim.lock", ".phri-cosim.owner"}


def _env(tmp_path, **more):
    tmp = tmp_path / "tmpdir"
    tmp.mkdir(exist_ok=True)
    return dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=os.pathsep.join(
        [ROOT, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep), **more)


def cli(args, tmp_path, timeout=300, **env):
    """``phri-cosim ARGS`` with TMPDIR a fresh folder: (process, stderr, temp folder)."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], cwd=tmp_path,
                          env=_env(tmp_path, **env), capture_output=True, timeout=timeout)
    return proc, proc.stderr.decode("utf-8", "replace"), sorted(os.listdir(tmp_path / "tmpdir"))


def error_line(err, verb):
    """The one error line of ``err`` (other lines are log warnings), without its prefix."""
    prefix = f"phri-cosim {verb}: error: "
    found = [line for line in err.splitlines() if line.startswith(prefix)]
    assert len(found) == 1, err
    return found[0][len(prefix):]


def run_args(plant, out, fault="none", *extra):
    return ["run", "--scenario", "scenario1", "--controller", "SIC", "--fmu", f"plant={plant}",
            "--fmu", f"controller={sf.fault_fmu()}", "--param",
            f"controller.fault={sf.FAULTS[fault]}", *extra, "--out", str(out)]


def lines(path):
    return path.read_text().splitlines()


CHUNKED = ["--step", "0.001", "--param", "controller.fault_step=9001"]  # 2 chunks, 9001 rows


@pytest.mark.parametrize("loop, interval, rows", [
    ("c", None, 9001), ("c", "0.003", 3001), ("python", None, 9001), ("python", "0.003", 3001)])
def test_a_segfault_in_run_is_an_fmu_error_that_keeps_its_rows(tmp_path, native_plant_fmu, loop,
                                                               interval, rows):
    """The segfault in the 9001st step: the rows of two flushed chunks (from the streamed
    CSV) and of the chunk in the spool, one kept in three with --output-interval 0.003."""
    extra = [*CHUNKED, *(["--output-interval", interval] if interval else [])]
    env = {"PHRI_COSIM_STEP_LOOP": loop}
    ref, err, _ = cli(run_args(native_plant_fmu, tmp_path / "ref", "none", *extra), tmp_path,
                      **env)
    assert ref.returncode == 0, err
    out = tmp_path / "out"  # a complete run there first: its files must not pass for this one
    assert cli(run_args(native_plant_fmu, out, "none", *extra), tmp_path,
               **env)[0].returncode == 0
    proc, err, left = cli(run_args(native_plant_fmu, out, "segfault", *extra, "--save-partial"),
                          tmp_path, **env)
    assert proc.returncode == 3, err
    assert "Traceback" not in err
    message = error_line(err, "run")
    assert message.startswith("crashed: the run host was killed by SIGSEGV")
    assert ("in the step from t = 9 s: fmi2DoStep or a get/set call of FMU 'controller' "
            f"(fault.fmu) or 'plant' ({os.path.basename(native_plant_fmu)})") in message
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == message and record["complete"] is False
    assert record["rows"] == rows and record["error"]["status"] == "crashed"
    assert record["error"]["signal"] == "SIGSEGV"
    assert record["error"]["time"] == 0.0 + 9000 * 0.001  # the step from t_9000 = t0 + k h
    assert record["files"] == ["FAILED", "timeseries.partial.csv", "run.json"]
    assert set(os.listdir(out)) - GUARD == {"FAILED", "run.json", "timeseries.partial.csv"}
    partial = lines(out / "timeseries.partial.csv")
    assert len(partial) == rows + 1
    assert partial == lines(tmp_path / "ref" / "timeseries.csv")[:rows + 1]  # the same bytes
    assert left == []


def test_without_save_partial_the_crash_is_recorded_and_no_rows_written(tmp_path,
                                                                         native_plant_fmu):
    out = tmp_path / "out"
    proc, err, left = cli(run_args(native_plant_fmu, out, "segfault", "--param",
                                   "controller.fault_step=20"), tmp_path)
    assert proc.returncode == 3 and "Traceback" not in err, err
    assert "in the step from t = 0.19 s" in error_line(err, "run")
    record = json.loads((out / "run.json").read_text())
    assert record["rows"] == 20 and record["files"] == ["FAILED", "run.json"]
    assert set(os.listdir(out)) - GUARD == {"FAILED", "run.json"}
    assert (out / "FAILED").read_text().strip() == record["status"]
    assert left == []


def test_an_abort_in_an_initialisation_call_names_that_call(tmp_path, native_plant_fmu):
    out = tmp_path / "out"
    proc, err, left = cli(run_args(native_plant_fmu, out, "abort-at-init", "--save-partial"),
                          tmp_path)
    assert proc.returncode == 3 and "Traceback" not in err, err
    message = error_line(err, "run")
    assert message == ("crashed: the run host was killed by SIGABRT (an FMU's native code "
                       "failed) in fmi2ExitInitializationMode of FMU 'controller' (fault.fmu)")
    record = json.loads((out / "run.json").read_text())
    assert record["error"]["component"] == "controller"
    assert record["error"]["call"] == "fmi2ExitInitializationMode"
    assert record["rows"] == 0 and len(lines(out / "timeseries.partial.csv")) == 1  # a header
    assert left == []


def test_a_segfault_in_simulate_of_one_fmu_keeps_its_rows(tmp_path):
    fmu = str(sf.fault_fmu())
    flags = ["--stop-time", "1", "--step", "0.01"]
    ref, err, _ = cli(["simulate", fmu, *flags, "--out", "ref"], tmp_path)
    assert ref.returncode == 0, err
    proc, err, left = cli(["simulate", fmu, *flags, "--param", "fault=5", "--param",
                           "fault_step=50", "--save-partial", "--out", "out"], tmp_path)
    assert proc.returncode == 3 and "Traceback" not in err, err
    assert error_line(err, "simulate") == (
        "crashed: the run host was killed by SIGSEGV (an FMU's native code failed) in the "
        "step from t = 0.49 s: fmi2DoStep or a get/set call of FMU 'fault' (fault.fmu)")
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["rows"] == 50 and record["error"]["component"] == "fault"
    partial = lines(tmp_path / "out" / "timeseries.partial.csv")
    assert partial[0] == "time,F_r_cmd"  # the bare names, as simulate MODEL.fmu writes them
    assert partial == lines(tmp_path / "ref" / "timeseries.csv")[:51]
    assert left == []


def _stop_twice(args, tmp_path):
    """Start ``args``, then SIGTERM it once the fault FMU sleeps in C, and again a second
    later: (exit code, stderr, temp folder)."""
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "-v", *args],
                                cwd=tmp_path, env=_env(tmp_path), stdout=subprocess.DEVNULL,
                                stderr=err)
        end = time.monotonic() + 300
        while "step loop" not in err_path.read_text() and time.monotonic() < end:
            assert proc.poll() is None, err_path.read_text()
            time.sleep(0.05)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        time.sleep(1.0)
        assert proc.poll() is None  # the host cannot stop inside the C sleep
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
    return proc.returncode, err_path.read_text(), sorted(os.listdir(tmp_path / "tmpdir"))


@pytest.mark.parametrize("ending", ["two SIGTERMs", "--run-timeout"])
def test_a_hung_fmu_ended_by_a_second_signal_or_the_timeout_keeps_its_rows(tmp_path, ending):
    fmu = str(sf.fault_fmu())
    flags = ["--stop-time", "1", "--step", "0.01"]
    ref, err, _ = cli(["simulate", fmu, *flags, "--out", "ref"], tmp_path)
    assert ref.returncode == 0, err
    args = ["simulate", fmu, *flags, "--param", "fault=4", "--param", "fault_step=30",
            "--save-partial", "--out", "out"]
    if ending == "two SIGTERMs":
        code, err, left = _stop_twice(args, tmp_path)
        assert code == 143, err
        assert "phri-cosim simulate: terminated" in err
        status = ("interrupted (SIGTERM): the run host did not stop at the first signal and "
                  "was killed in the step from t = 0.29 s: fmi2DoStep or a get/set call of "
                  "FMU 'fault' (fault.fmu)")
    else:
        proc, err, left = cli([*args, "--run-timeout", "2"], tmp_path)
        code = proc.returncode
        assert code == 3, err
        status = ("timeout: the run exceeded --run-timeout 2 s; its run host was killed in the "
                  "step from t = 0.29 s: fmi2DoStep or a get/set call of FMU 'fault' (fault.fmu)")
        assert error_line(err, "simulate") == status
    assert "Traceback" not in err
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == status and record["rows"] == 30
    assert lines(tmp_path / "out" / "timeseries.partial.csv") == \
        lines(tmp_path / "ref" / "timeseries.csv")[:31]
    assert left == []


def test_without_a_run_host_a_crash_ends_the_verb_and_run_timeout_is_refused(tmp_path):
    """``PHRI_COSIM_FORK=0`` (and Windows, which has no fork): the work runs in the
    command's process, as documented: the segfault kills it, no run.json."""
    fmu = str(sf.fault_fmu())
    args = ["simulate", fmu, "--stop-time", "1", "--param", "fault=5", "--out", "out"]
    proc, err, _ = cli(args, tmp_path, PHRI_COSIM_FORK="0")
    assert proc.returncode == -signal.SIGSEGV, err
    assert not (tmp_path / "out" / "run.json").exists()
    proc, err, _ = cli([*args, "--run-timeout", "5"], tmp_path, PHRI_COSIM_FORK="0")
    assert proc.returncode == 2 and "--run-timeout needs a run host forked" in err, err


def test_simulate_keeps_the_rows_of_an_fmi2error_with_save_partial(tmp_path):
    """The same flag for a failure the host survives (fmi2Error in the 20th step): the rows
    before it, and an earlier run's timeseries.csv in the folder removed."""
    fmu = str(sf.fault_fmu())
    flags = ["--stop-time", "1", "--step", "0.01"]
    assert cli(["simulate", fmu, *flags, "--out", "out"], tmp_path)[0].returncode == 0
    reference = lines(tmp_path / "out" / "timeseries.csv")
    proc, err, left = cli(["simulate", fmu, *flags, "--param", "fault=1", "--param",
                           "fault_step=20", "--save-partial", "--out", "out"], tmp_path)
    assert proc.returncode == 3 and "Traceback" not in err, err
    assert "returned fmi2Error from fmi2DoStep at t = 0.19 s" in error_line(err, "simulate")
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["rows"] == 20 and record["files"] == ["timeseries.partial.csv", "run.json"]
    assert lines(tmp_path / "out" / "timeseries.partial.csv") == reference[:21]
    assert not (tmp_path / "out" / "timeseries.csv").exists()
    assert left == []
