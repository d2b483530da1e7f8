"""Exit codes and error classes: 0 ok, 1 check failed, 2 usage/configuration, 3 FMU/run failed,
130/143 interrupted, 70 internal error with its traceback."""

import json
import os
import signal

import pandas as pd
import pytest

import orchestrator
from orchestrator.cli import main
from plant_fmu.core import ScenarioError as CoreScenarioError


def test_a_bad_flag_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--scenario", "scenario1"])  # --controller missing
    assert info.value.code == 2


@pytest.mark.parametrize("argv, message", [
    (["run", "--scenario", "nope", "--controller", "VIC", "--in-process", "--out", "o"],
     "unknown scenario 'nope'"),
    (["run", "--scenario", "scenario1", "--controller", "VIC", "--in-process", "--out", "o",
      "--param", "controller.b_min=nan"], "controller parameter 'b_min' must be finite"),
    (["run", "--scenario", "scenario1", "--controller", "SIC", "--in-process", "--out", "o",
      "--param", "controller.variable_impedance=true"], "set by the run's controller"),
    (["batch", "no_such_spec", "--out", "o"], "batch spec 'no_such_spec' not found"),
])
def test_bad_configuration_exits_2_with_one_line(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_core_errors_leave_the_api_as_phri_cosim_errors():
    with pytest.raises(orchestrator.PhriCosimError) as info:
        orchestrator.run("nope", "VIC", 0, in_process=True)
    assert isinstance(info.value, orchestrator.ConfigError)
    assert isinstance(info.value, CoreScenarioError)  # and still the core's class
    with pytest.raises(orchestrator.ConfigError, match="controller parameter 'Kp'"):
        orchestrator.run("scenario1", "VIC", 0, {"controller.Kp": -1.0}, in_process=True)


def test_an_internal_error_prints_its_traceback_and_exits_70(capsys, monkeypatch):
    import orchestrator.commands.list as listing

    def broken(args):
        return {}["a bug"]

    monkeypatch.setattr(listing, "main", broken)
    assert main(["list", "scenarios"]) == 70
    err = capsys.readouterr().err
    assert "Traceback" in err and "KeyError: 'a bug'" in err and "internal error" in err


def test_a_value_error_of_a_library_is_not_disguised_as_usage(capsys, monkeypatch):
    import orchestrator.commands.list as listing

    def broken(args):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(listing, "main", broken)
    assert main(["list", "scenarios"]) == 70


def test_sigterm_stops_a_batch_like_ctrl_c_and_it_resumes_exactly(tmp_path):
    """SIGTERM (a job scheduler's stop) while runs are held at a gate: exit 143, the summary,
    a batch.json that agrees with metrics.csv, and a resume that runs exactly the rest."""
    from test_batch_runs import _gated_cli, _wait_rows

    spec = tmp_path / "spec.toml"
    spec.write_text('scenarios = ["scenario1"]\ncontrollers = ["SIC", "VIC"]\nseeds = 4\n')
    out = tmp_path / "out"
    gate = tmp_path / "gate"
    gate.write_text("2")  # two runs may finish, the others wait for the gate
    env = dict(os.environ, PHRI_TEST_GATE=str(gate), PHRI_TEST_OUT=str(out))
    args = (str(spec), "--out", str(out), "--workers", "1", "--quiet")
    proc = _gated_cli(*args, env=env)
    _wait_rows(str(out), 2, proc)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, stderr
    assert "terminated" in stderr and "rerun the same command to resume" in stderr
    assert "ok/n" in stdout  # the summary table was printed
    meta = json.loads((out / "batch.json").read_text())
    rows = pd.read_csv(out / "metrics.csv")
    assert meta["runs"]["ok"] == len(rows) and meta["runs"]["pending"] == 8 - len(rows)
    assert meta["invocations"][-1]["interrupted"] is True
    gate.write_text("")
    proc = _gated_cli(*args, env=env)
    _, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    after = pd.read_csv(out / "metrics.csv")
    assert len(after) == 8 and after["run_id"].is_unique
    assert after["run_id"].tolist()[:len(rows)] == rows["run_id"].tolist()
    assert json.loads((out / "batch.json").read_text())["runs"]["pending"] == 0
