"""``phri-cosim run`` end to end: files in --out, run.json, --in-process, --export-ssp,
--algorithm, --param, and the flag errors."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import orchestrator
from orchestrator.cli import main
from orchestrator.engine.fmu import file_sha256
from orchestrator.engine.ssp import read_system
from orchestrator.study.inprocess import COLUMNS, run_in_process
from orchestrator.study.metrics import METRIC_COLUMNS


@pytest.fixture
def fmu_env(built_fmus, monkeypatch, tmp_path):
    """FMUs found by file name through PHRI_COSIM_FMU_DIR; the cwd has no fmus/."""
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", str(Path(built_fmus["plant"]).parent))
    monkeypatch.chdir(tmp_path)
    return built_fmus


def test_run_writes_the_three_files(fmu_env, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", "--scenario", "scenario1", "--controller", "VIC+IFC", "--seed", "2",
                 "--param", "controller.b0=25", "--out", str(out)])
    assert code == 0
    assert capsys.readouterr().out.startswith(f"ok: 1201 rows -> {out} (ISE ")
    ts = pd.read_csv(out / "timeseries.csv")
    assert list(ts.columns) == COLUMNS
    ref = run_in_process("scenario1", "VIC+IFC", 2, {"controller.b0": 25.0})
    np.testing.assert_allclose(ts.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-9)
    metrics = pd.read_csv(out / "metrics.csv")
    assert list(metrics.columns) == ["run_id", "scenario", "controller", "seed",
                                     *METRIC_COLUMNS, "status", "controller.b0"]
    assert metrics.loc[0, "status"] == "ok" and metrics.loc[0, "controller.b0"] == 25
    record = json.loads((out / "run.json").read_text())
    assert record["complete"] is True and record["status"] == "ok"
    assert record["run_id"] == metrics.loc[0, "run_id"]
    cfg = record["config"]
    assert (cfg["scenario"], cfg["controller"], cfg["seed"], cfg["algorithm"], cfg["step"],
            cfg["order"], cfg["n_steps"]) == ("scenario1", "VIC+IFC", 2, "gauss-seidel", 0.01,
                                             ["controller", "plant"], 1200)
    assert cfg["params"] == {"controller.b0": 25}
    for role, path in fmu_env.items():
        assert record["fmus"][role]["sha256"] == file_sha256(path)
        assert record["fmus"][role]["path"] == str(Path(path).resolve())
    assert record["versions"]["fmpy"] == "0.3.32" and record["versions"]["pythonfmu"] == "0.7.0"
    assert record["bindings"]["controller.b0"] == 25.0
    assert record["bindings"]["plant.scenario"] == "scenario1"
    assert record["units"]["plant.v"] == "m/s"
    assert {c["check"] for c in record["preflight"]} >= {"FMI version", "connection"}
    assert set(record["files"]) >= {"timeseries.csv", "metrics.csv", "run.json"}


def test_in_process_and_fmu_runs_agree(fmu_env, tmp_path):
    a, b = tmp_path / "fmu", tmp_path / "inproc"
    args = ["run", "--scenario", "scenario2", "--controller", "SIC+IFC", "--seed", "6"]
    assert main([*args, "--out", str(a)]) == 0
    assert main([*args, "--in-process", "--out", str(b)]) == 0
    ta, tb = pd.read_csv(a / "timeseries.csv"), pd.read_csv(b / "timeseries.csv")
    assert list(ta.columns) == list(tb.columns)
    np.testing.assert_allclose(ta.to_numpy(), tb.to_numpy(), rtol=0, atol=1e-9)
    assert json.loads((b / "run.json").read_text())["config"]["in_process"] is True
    ma, mb = pd.read_csv(a / "metrics.csv"), pd.read_csv(b / "metrics.csv")
    for col in METRIC_COLUMNS:
        assert ma.loc[0, col] == pytest.approx(mb.loc[0, col], rel=1e-9)


def test_export_ssp_is_self_contained_and_reproduces_the_run(fmu_env, tmp_path, monkeypatch):
    ssp, out = tmp_path / "system.ssp", tmp_path / "out"
    args = ["run", "--scenario", "scenario2", "--controller", "VIC", "--seed", "8",
            "--param", "plant.F_noise=0.7", "--algorithm", "jacobi"]
    assert main([*args, "--export-ssp", str(ssp), "--out", str(out)]) == 0
    with zipfile.ZipFile(ssp) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd", "resources/HapticController.fmu",
                                         "resources/TableHumanPlant.fmu"]
    system = read_system(ssp)
    assert system.bindings() == {
        "plant.scenario": "scenario2", "plant.seed": 8, "plant.F_noise": 0.7,
        "controller.Ts": 0.01, "controller.variable_impedance": True,
        "controller.internal_force_control": False}
    assert (system.experiment.stop_time, system.experiment.step_size) == (17.0, 0.01)
    assert [c.name for c in system.components["plant"].connectors][:1] == ["F_r"]
    # the archive alone reproduces the run: no FMU directory needed
    monkeypatch.delenv("PHRI_COSIM_FMU_DIR")
    again = orchestrator.run(system=ssp, algorithm="jacobi")
    first = pd.read_csv(out / "timeseries.csv")
    assert np.array_equal(again.timeseries.to_numpy(), first.to_numpy())
    assert (again.config["controller"], again.config["seed"]) == ("VIC", 8)


def test_two_exports_are_byte_identical(built_fmus, tmp_path, monkeypatch):
    """--export-ssp is reproducible: fixed member times and modes, whatever the FMU files'
    mtimes and the clock say; SOURCE_DATE_EPOCH sets the time (orchestrator/engine/zipstamp.py)."""
    import os
    import shutil

    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for path in built_fmus.values():
        shutil.copy(path, fmus)
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", str(fmus))
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    monkeypatch.chdir(tmp_path)
    args = ["run", "--scenario", "scenario2", "--controller", "VIC+IFC", "--seed", "4",
            "--export-ssp"]

    def export(name):
        assert main([*args, str(tmp_path / name)]) == 0
        return (tmp_path / name).read_bytes()

    first = export("a.ssp")
    for fmu in fmus.iterdir():  # other mtimes: an archive that took them would differ
        os.utime(fmu, (1_600_000_000, 1_600_000_000))
    assert export("b.ssp") == first
    with zipfile.ZipFile(tmp_path / "a.ssp") as zf:
        infos = zf.infolist()
    assert [i.filename for i in infos] == ["SystemStructure.ssd",
                                           "resources/HapticController.fmu",
                                           "resources/TableHumanPlant.fmu"]
    assert {(i.date_time, i.external_attr >> 16, i.compress_type) for i in infos} == {
        ((1980, 1, 1, 0, 0, 0), 0o100644, zipfile.ZIP_DEFLATED)}
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # 2023-11-14T22:13:20Z
    dated = export("c.ssp")
    assert dated != first
    with zipfile.ZipFile(tmp_path / "c.ssp") as zf:
        assert {i.date_time for i in zf.infolist()} == {(2023, 11, 14, 22, 13, 20)}
        assert zf.read("resources/TableHumanPlant.fmu") == (fmus / "TableHumanPlant.fmu"
                                                              ).read_bytes()


def test_export_only(fmu_env, tmp_path, capsys):
    ssp = tmp_path / "only.ssp"
    assert main(["run", "--scenario", "scenario1", "--controller", "SIC", "--export-ssp",
                 str(ssp)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {ssp}"
    assert read_system(ssp).bindings()["controller.variable_impedance"] is False


@pytest.mark.parametrize(("extra", "message"), [
    (["--fmu", "plant"], "--fmu 'plant' must look like ROLE=PATH, e.g. plant=my_plant.fmu"),
    (["--fmu", "robot=x.fmu", "--out", "o"], "--fmu robot=...: the system has no component "
                                             "'robot'; components: plant, controller"),
    (["--fmu", "plant=missing.fmu", "--out", "o"], "--fmu plant=missing.fmu: no such file"),
    ([], "phri-cosim run needs --out DIR (or --check, or --export-ssp PATH)"),
    (["--in-process", "--algorithm", "jacobi", "--out", "o"],
     "the in-process runner steps the Python cores directly (the shipped system, Gauss-Seidel "
     "order, no FMUs, no SSP export): drop --algorithm, or run the FMUs"),
    (["--in-process", "--check"], "--check and --export-ssp apply to the FMU system; drop "
                                  "--in-process"),
    (["--param", "b0=3", "--out", "o"], "parameter 'b0' must be addressed as "
                                        "COMPONENT.VARIABLE"),
    (["--param", "robot.b0=3", "--out", "o"], "parameter 'robot.b0' names unknown component "
                                              "'robot'; components: plant, controller"),
    (["--step", "0", "--out", "o"], "h = 0.0; give a finite step > 0 s"),
    (["--system", "nope.ssp", "--out", "o"], "system description 'nope.ssp' not found"),
])
def test_flag_errors(fmu_env, capsys, extra, message):
    code = main(["run", "--scenario", "scenario1", "--controller", "SIC", *extra])
    assert code == 2
    assert message in capsys.readouterr().err


def test_unknown_controller_and_scenario(fmu_env, capsys):
    assert main(["run", "--scenario", "scenario1", "--controller", "PID", "--out", "o"]) == 2
    assert "unknown controller 'PID'; choose one of SIC, VIC, SIC+IFC, VIC+IFC" in \
        capsys.readouterr().err
    assert main(["run", "--scenario", "scenario9", "--controller", "SIC", "--out", "o"]) == 2
    assert "scenario9" in capsys.readouterr().err
