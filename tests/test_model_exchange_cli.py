"""Choosing the FMI interface and the Model Exchange solver above the master: the
``Integration`` value (orchestrator.engine.integration), ``simulate(integration=...)``,
``orchestrator.run(integration=...)`` and the CLI flags ``--interface``, ``--solver``,
``--solver-option`` of ``phri-cosim simulate`` and ``phri-cosim run``; ME test FMUs compiled
from tests/me_fmus.c, the study's FMUs built from source."""

import dataclasses
import json
from pathlib import Path

import master_fmus as mf
import me_fmus
import numpy as np
import pandas as pd
import pytest
from tools import needs_compiler

import orchestrator
from orchestrator.cli import main
from orchestrator.engine.errors import ConfigError
from orchestrator.engine.integration import Integration, parse_integration
from orchestrator.engine.master import Master
from orchestrator.engine.preflight import preflight
from orchestrator.engine.simulate import simulate
from orchestrator.engine.ssp import read_system

K = -20.0  # the gain's k: F = k x, a stable sampled-data loop


@pytest.fixture
def loop_ssd(tmp_path):
    """The CS gain (ctl) driving the ME mass (mass): mass.x -> ctl.u, ctl.y -> mass.F."""
    return mf.write_ssd(tmp_path, components={"ctl": mf.gain_fmu(), "mass": me_fmus.mass_fmu()},
                        connections=[("mass.x", "ctl.u"), ("ctl.y", "mass.F")],
                        bindings={"ctl": {"k": ("Real", K)}}, stop=1.0, step=0.01)


def master_frame(ssd, **kwargs):
    """The loop run through preflight + Master directly (the API below simulate)."""
    system = read_system(ssd)
    report = preflight(system, step=0.01, stop=1.0,
                       **{k: v for k, v in kwargs.items() if k in ("interfaces", "solver")})
    report.raise_for_errors()
    res = Master(system, report.models, report.start_values, step=0.01, stop=1.0,
                 order=report.order, **kwargs).run()
    assert res.error is None, res.error
    return res.recorder.frame()


# --------------------------------------------------------------------------- the value

def test_integration_normalises_and_checks_on_construction():
    it = Integration({"plant": "me", "ctl": "CS", "x": "ModelExchange"}, "RK4",
                     {"rk4_step": 1e-3})
    assert it.interfaces == {"plant": "ModelExchange", "ctl": "CoSimulation",
                             "x": "ModelExchange"}
    assert it.as_config() == {"interfaces": it.interfaces, "solver": "RK4",
                              "solver_options": {"rk4_step": 1e-3}}
    with pytest.raises(dataclasses.FrozenInstanceError):
        it.solver = "CVode"
    assert Integration().is_default and Integration().identity() is None
    assert Integration(solver="RK4").identity() == {"interfaces": {}, "solver": "RK4",
                                                    "options": {}}
    with pytest.raises(ConfigError, match="interfaces={'plant': 'XY'}: unknown FMI interface"):
        Integration({"plant": "XY"})
    with pytest.raises(ConfigError, match="unknown Model Exchange solver 'Euler'"):
        Integration(solver="Euler")
    with pytest.raises(ConfigError, match="unknown solver option"):
        Integration(options={"tol": 1e-6})
    with pytest.raises(ConfigError, match="rk4_step is one of RK4's, the solver is CVode"):
        Integration(options={"rk4_step": 1e-3})
    for bad in (0.0, -1.0, float("inf"), True):
        with pytest.raises(ConfigError, match="give a finite number > 0"):
            Integration(options={"rtol": bad})
    assert parse_integration([], None, []) is None
    assert parse_integration([], "CVode", []) == Integration()


def test_simulate_api_passes_the_integration_to_the_master(loop_ssd):
    rk4 = simulate(loop_ssd, integration=Integration(solver="RK4",
                                                     options={"rk4_step": 0.001}))
    direct = master_frame(loop_ssd, solver="RK4", solver_options={"rk4_step": 0.001})
    pd.testing.assert_frame_equal(rk4.timeseries, direct, check_exact=True)
    assert rk4.config["integration"] == {
        "interfaces": {"ctl": "CoSimulation", "mass": "ModelExchange"}, "solver": "RK4",
        "solver_options": {"rk4_step": 0.001}}
    # None is the master's default exactly (CVode), and no integration in the config
    default = simulate(loop_ssd)
    pd.testing.assert_frame_equal(default.timeseries, master_frame(loop_ssd), check_exact=True)
    assert "integration" not in default.config
    # the solver did reach the master: CVode and RK4 differ, by CVode's error at its default
    # rtol 1e-6 restarted at each of the 100 communication points (1.4e-4 here)
    gap = np.abs(default.timeseries["mass.x"] - rk4.timeseries["mass.x"]).max()
    assert 0 < gap < 1e-3


# --------------------------------------------------------------------------- the CLI

def test_simulate_cli_rk4_equals_the_master_api(loop_ssd, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["simulate", str(loop_ssd), "--solver", "RK4", "--solver-option",
                 "rk4_step=0.001", "--interface", "mass=ME", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    ts = pd.read_csv(out / "timeseries.csv")
    direct = master_frame(loop_ssd, interfaces={"mass": "ModelExchange"}, solver="RK4",
                          solver_options={"rk4_step": 0.001})
    assert list(ts.columns) == list(direct.columns)
    np.testing.assert_array_equal(ts.to_numpy(), direct.to_numpy())  # %.17g: exact
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["integration"] == {
        "interfaces": {"ctl": "CoSimulation", "mass": "ModelExchange"}, "solver": "RK4",
        "solver_options": {"rk4_step": 0.001}}
    interface = {c["item"]: c["detail"] for c in record["preflight"] if c["check"] == "interface"}
    assert interface["mass"].startswith("ModelExchange (me_mass;")
    assert "integrated by RK4" in interface["mass"]


def test_simulate_check_shows_the_chosen_interface(loop_ssd, capsys):
    assert main(["simulate", str(loop_ssd), "--check", "--solver", "RK4"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if "interface" in line]
    mass = next(line for line in rows if "mass" in line)
    ctl = next(line for line in rows if "ctl" in line)
    assert "ModelExchange (me_mass" in mass and "integrated by RK4" in mass
    assert "CoSimulation (mw_gain)" in ctl


@pytest.mark.parametrize("mode", ["check", "out"])
@pytest.mark.parametrize(("extra", "message"), [
    (["--interface", "mass"], "--interface 'mass' must look like COMPONENT=CS or COMPONENT=ME"),
    (["--interface", "=ME"], "--interface '=ME' must look like COMPONENT=CS or COMPONENT=ME"),
    (["--interface", "robot=ME"], "--interface robot=...: the system has no component "
                                  "'robot'; components: ctl, mass"),
    (["--interface", "mass=XY"], "--interface mass=XY: unknown FMI interface 'XY'; choose CS "
                                 "(CoSimulation) or ME (ModelExchange)"),
    (["--interface", "mass=CS"], "component 'mass' (me_mass.fmu): the FMU has no CoSimulation "
                                 "interface; it offers ModelExchange"),
    (["--interface", "ctl=ModelExchange"], "component 'ctl' (mw_gain.fmu): the FMU has no "
                                           "ModelExchange interface; it offers CoSimulation"),
    (["--interface", "mass=ME", "--interface", "mass=me"], "--interface mass given twice"),
    (["--solver", "Euler"], "--solver 'Euler': unknown Model Exchange solver; choose CVode or "
                            "RK4"),
    (["--solver-option", "rtol"], "--solver-option 'rtol' must look like KEY=VALUE with KEY "
                                  "one of rtol, max_step, rk4_step"),
    (["--solver-option", "atol=1e-9"], "--solver-option 'atol=1e-9': unknown solver option "
                                       "'atol'; known: rtol, max_step, rk4_step"),
    (["--solver-option", "rtol=0"], "--solver-option 'rtol=0': rtol must be a finite number "
                                    "> 0"),
    (["--solver-option", "max_step=-0.1"], "max_step must be a finite number > 0"),
    (["--solver-option", "rk4_step=fast"], "rk4_step must be a finite number > 0"),
    (["--solver-option", "rtol=1e-8", "--solver-option", "rtol=1e-9"],
     "--solver-option rtol given twice"),
    (["--solver-option", "rk4_step=0.001"], "--solver-option rk4_step is one of RK4's, the "
                                            "solver is CVode: drop it or give --solver RK4"),
    (["--solver", "RK4", "--solver-option", "max_step=0.01"],
     "--solver-option max_step is one of CVode's, the solver is RK4"),
])
def test_simulate_flag_errors(loop_ssd, tmp_path, capsys, mode, extra, message):
    tail = ["--check"] if mode == "check" else ["--out", str(tmp_path / "o")]
    code = main(["simulate", str(loop_ssd), *extra, *tail])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err
    assert not (tmp_path / "o").exists()


@pytest.fixture
def fmu_env(built_fmus, monkeypatch, tmp_path):
    """The study's FMUs found by file name through PHRI_COSIM_FMU_DIR."""
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", str(Path(built_fmus["plant"]).parent))
    monkeypatch.chdir(tmp_path)
    return built_fmus


RUN = ["run", "--scenario", "scenario1", "--controller", "VIC"]


@pytest.mark.parametrize("tail", [["--out", "o"], ["--check"]])
def test_run_refuses_me_for_the_cs_only_controller(fmu_env, capsys, tail):
    assert main([*RUN, "--interface", "controller=ME", *tail]) == 2
    err = capsys.readouterr().err
    assert ("component 'controller' (HapticController.fmu): the FMU has no ModelExchange "
            "interface; it offers CoSimulation") in err
    assert not Path("o").exists()


@pytest.mark.parametrize("extra", [["--solver", "RK4"], ["--interface", "plant=CS"],
                                   ["--solver-option", "rtol=1e-8"]])
def test_run_in_process_refuses_the_integration_flags(fmu_env, capsys, extra):
    assert main([*RUN, "--in-process", *extra, "--out", "o"]) == 2
    assert ("--interface, --solver and --solver-option apply to FMU runs only: the "
            "in-process runner steps the Python cores without FMI; drop --in-process or "
            "them") in capsys.readouterr().err


def test_run_check_shows_the_interfaces(fmu_env, capsys):
    assert main([*RUN, "--check", "--interface", "plant=CS"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if " interface " in line]
    assert len(rows) == 2 and all("CoSimulation" in line for line in rows), rows


def test_study_run_records_the_integration_and_its_id(fmu_env, tmp_path):
    plain = orchestrator.run("scenario1", "VIC", 4, stop_time=1.0)
    asked = orchestrator.run("scenario1", "VIC", 4, stop_time=1.0, out=tmp_path / "r",
                             integration=Integration({"plant": "CS", "controller": "cs"}))
    # both FMUs are CoSimulation-only, so the numbers are the same run's
    pd.testing.assert_frame_equal(plain.timeseries, asked.timeseries, check_exact=True)
    assert "integration" not in plain.config
    record = json.loads((tmp_path / "r" / "run.json").read_text())
    assert record["config"]["integration"] == {
        "interfaces": {"plant": "CoSimulation", "controller": "CoSimulation"},
        "solver": "CVode", "solver_options": {}}
    assert record["run_id"] == asked.run_id != plain.run_id
    # asking for nothing explicitly is asking for nothing: the id stays
    same = orchestrator.run("scenario1", "VIC", 4, stop_time=1.0, integration=Integration())
    assert same.run_id == plain.run_id
    with pytest.raises(ConfigError, match="integration= .* applies to FMU runs"):
        orchestrator.run("scenario1", "VIC", 4, in_process=True,
                         integration=Integration(solver="RK4"))


pytestmark = needs_compiler  # the ME test FMUs are compiled from C
