"""What the user reads: one message per problem, the right words for the caller, close
matches that are the user's candidates, and no warning where nothing is wrong."""

import os
import pydoc
import subprocess
import sys
from pathlib import Path

import pytest

import orchestrator
from orchestrator.study.data import SSP

CLI = [sys.executable, "-m", "orchestrator.cli"]


def phri(args, fmus, cwd):
    """`phri-cosim run` in a subprocess (its stderr as a user sees it, logging included)."""
    argv = CLI + ["run", "--scenario", "scenario1", "--controller", "VIC",
                  "--fmu", f"plant={fmus['plant']}", "--fmu", f"controller={fmus['controller']}",
                  *args]
    return subprocess.run(argv, capture_output=True, text=True, cwd=cwd, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})


@pytest.mark.parametrize("param, message", [
    ("controller.Ts=5", "controller parameter 'Ts' must be in [0.0001, 1] s, got 5.0"),
    ("plant.M=-5", "plant parameter 'M' must be > 0, got -5.0"),
    ("controller.b0=500", "b_min <= b0 <= b_max"),
])
def test_an_out_of_range_parameter_is_printed_once(tmp_path, built_fmus, param, message):
    proc = phri(["--out", str(tmp_path / "r"), "--param", param], built_fmus, tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "r" / "metrics.csv").exists()


def test_a_step_that_is_half_the_fmus_step_is_not_warned_about(tmp_path, built_fmus):
    proc = phri(["--out", str(tmp_path / "r"), "--step", "0.005"], built_fmus, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "WARNING" not in proc.stderr and "may refuse" not in proc.stderr
    assert proc.stdout.startswith("ok: 2401 rows")


def test_a_zero_step_is_one_error_and_no_warning(tmp_path, built_fmus):
    proc = phri(["--out", str(tmp_path / "r"), "--step", "0"], built_fmus, tmp_path)
    assert proc.returncode == 2
    assert "WARNING" not in proc.stderr
    assert "h = 0.0; give a finite step > 0 s" in proc.stderr


def test_a_misspelt_parameter_suggests_parameters_and_else_lists_them(built_fmus):
    with pytest.raises(orchestrator.PreflightError, match=r"no variable 'bo'; did you mean b0\?"):
        orchestrator.run("scenario1", "VIC", 0, {"controller.bo": 3.0}, fmus=built_fmus)
    with pytest.raises(orchestrator.PreflightError) as info:
        orchestrator.run("scenario1", "VIC", 0, {"controller.nonexistent": 3.0}, fmus=built_fmus)
    text = str(info.value)
    assert "no variable 'nonexistent'; its settable variables: Ts, M, R_v" in text
    assert "b0" in text and "b_max" in text
    assert "F_r_cmd" not in text  # an output is not a candidate


def test_a_misspelt_spec_key_gets_a_did_you_mean(tmp_path, capsys):
    from orchestrator.cli import main

    spec = tmp_path / "spec.toml"
    spec.write_text('scenarios = ["scenario1"]\ncontrolers = ["VIC"]\nseeds = 1\n')
    assert main(["batch", str(spec), "--out", str(tmp_path / "b"), "--in-process"]) == 2
    err = capsys.readouterr().err
    assert "unknown key(s) 'controlers' (did you mean 'controllers'?)" in err


def _ssd_without_its_plant(tmp_path):
    """The shipped system with its plant FMU renamed to one that exists nowhere."""
    import zipfile

    with zipfile.ZipFile(SSP) as z:
        text = z.read("SystemStructure.ssd").decode()
    assert "TableHumanPlant.fmu" in text
    ssd = tmp_path / "system.ssd"
    ssd.write_text(text.replace("TableHumanPlant.fmu", "NoSuchPlant.fmu"))
    return ssd


def test_the_missing_fmu_message_speaks_the_callers_words(tmp_path, built_fmus, capsys):
    from orchestrator.cli import main

    ssd = _ssd_without_its_plant(tmp_path)
    with pytest.raises(orchestrator.SystemDescriptionError) as info:
        orchestrator.run("scenario1", "VIC", 0, system=ssd)
    assert "NoSuchPlant.fmu' not found" in str(info.value)
    assert "fmus={'plant': PATH}" in str(info.value) and "--fmu" not in str(info.value)
    assert main(["run", "--scenario", "scenario1", "--controller", "VIC", "--system", str(ssd),
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "pass --fmu plant=PATH" in err and "fmus=" not in err
    with pytest.raises(orchestrator.SystemDescriptionError, match=r"^fmus=\{'plant': "):
        orchestrator.run("scenario1", "VIC", 0, fmus={"plant": tmp_path / "none.fmu"})


def test_run_is_listed_and_documented():
    assert "run" in dir(orchestrator)
    text = pydoc.render_doc(orchestrator.run)
    for name in ("start_time", "stop_time", "fmu_dirs", "logging_on", "record",
                 "output_interval", "save_partial"):
        assert f"{name} :" in text or f"{name}, " in text, name


def test_a_scenario_ending_before_its_last_waypoint_is_refused(tmp_path, capsys, built_fmus):
    from orchestrator.cli import main

    short = tmp_path / "short.toml"
    short.write_text('name = "short"\nduration = 2.0\nwaypoints = [[0, 0], [1, 0.5], [4, 1]]\n')
    message = ("duration 2 s ends before the last waypoint at t = 4 s, which the task would "
               "never reach; set duration >= 4")
    assert main(["run", "--scenario", str(short), "--controller", "VIC", "--in-process",
                 "--out", str(tmp_path / "r")]) == 2
    assert message in capsys.readouterr().err
    with pytest.raises(orchestrator.ConfigError, match=message):
        orchestrator.run(str(short), "VIC", 0, fmus=built_fmus)
    spec = tmp_path / "spec.toml"
    spec.write_text(f'scenarios = ["{short}"]\ncontrollers = ["VIC"]\nseeds = 1\n')
    assert main(["batch", str(spec), "--out", str(tmp_path / "b"), "--in-process"]) == 2
    assert message in capsys.readouterr().err
    # a duration past the last waypoint (hold still at the end) is fine
    short.write_text('name = "short"\nduration = 5.0\nwaypoints = [[0, 0], [1, 0.5], [4, 1]]\n')
    assert orchestrator.run(str(short), "VIC", 0, in_process=True).config["stop_time"] == 5.0


def test_list_shows_every_study_kind():
    """`list scenarios` and `list controllers` show the planar study's too, named by kind."""
    from controller_fmu.core.planar.params import STRATEGIES
    from orchestrator.study.listing import rows
    from plant_fmu.core.planar.scenario import shipped_planar_scenarios

    scenarios = {(r[0], r[1]) for r in rows("scenarios")[1:]}
    assert {("scenario1", "1d"), ("scenario2", "1d")} <= scenarios
    assert {(s, "planar") for s in shipped_planar_scenarios()} <= scenarios
    controllers = {(r[0], r[1]) for r in rows("controllers")[1:]}
    assert {(s, "planar") for s in STRATEGIES} <= controllers and ("VIC+IFC", "1d") in controllers


def test_near_misses_get_a_suggestion():
    from orchestrator.study.controllers import controller_switches
    from plant_fmu.core.scenario import load_scenario

    with pytest.raises(ValueError, match=r"did you mean 'VIC\+IFC'\?$"):
        controller_switches("vic+ifc")
    with pytest.raises(ValueError, match=r"did you mean 'scenario1'"):
        load_scenario("scenaro1")
    with pytest.raises(ValueError, match=r"is a directory; give a scenario file"):
        load_scenario(str(Path(__file__).parent))
    with pytest.raises(ValueError) as info:
        load_scenario("zzz")
    assert "did you mean" not in str(info.value)


def test_the_help_is_argparses_own_at_the_terminals_width(monkeypatch):
    """``phri-cosim run --help`` is the text argparse's own formatter writes (gettext's
    lookup of argparse's strings, shutil's terminal width) although the program looks up
    neither: argparse's strings as written (``cli.as_program``), the width found once when
    the parser is made (a resize after that does not change it)."""
    import argparse
    import gettext

    from orchestrator import cli

    monkeypatch.setattr(argparse, "_", str)  # what cli.as_program sets in phri-cosim

    def helps(columns):
        monkeypatch.setenv("COLUMNS", str(columns))
        parser = cli.make_parser(("run",))
        run = next(a for a in parser._actions
                   if isinstance(a, argparse._SubParsersAction)).choices["run"]
        return parser, run

    parser, run = helps(61)
    assert argparse._ is str
    ours = run.format_help(), parser.format_help()
    monkeypatch.setenv("COLUMNS", "200")  # after the parser is made: its width stays
    assert (run.format_help(), parser.format_help()) == ours
    monkeypatch.setattr(argparse, "_", gettext.gettext)
    plain_parser, plain_run = helps(61)
    for p in (plain_parser, plain_run):  # argparse's formatter: the width from shutil
        p._get_formatter = argparse.ArgumentParser._get_formatter.__get__(p)
    monkeypatch.setenv("COLUMNS", "61")
    assert (plain_run.format_help(), plain_parser.format_help()) == ours
    assert ours[0].startswith("usage: phri-cosim run ") and "\noptions:\n" in ours[0]
    assert max(map(len, ours[0].splitlines())) <= 59
    monkeypatch.setenv("COLUMNS", "120")
    assert max(map(len, helps(120)[1].format_help().splitlines())) > 61  # the width is used
