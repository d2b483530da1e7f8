"""FMU error paths: each failing FMI call stops the run with an FMUError naming the FMU,
the call and the time; what was recorded before is kept, written and flagged incomplete.

The failing FMU is real (``tests/master_fmus_faulty.c``, compiled here): a gain that
returns the configured status from the configured call once t >= the configured time.
It sits behind an integrator (``src``, x' = 1) in a two-component system stepped with
h = 0.1 s for 1 s.
"""

import json
import logging
import os

import master_fmus as mf
import pandas as pd
import pytest
from tools import needs_compiler

import orchestrator
from orchestrator import FMUError
from orchestrator.cli import main


def faulty_system(tmp_path, call, status, time):
    return mf.write_ssd(tmp_path, components={"src": mf.integrator_fmu(),
                                              "f": mf.faulty_fmu(call, status, time)},
                        connections=[("src.x", "f.u")], bindings={"src": {"u": ("Real", 1.0)}},
                        stop=1.0, step=0.1)


# call, status, time, expected status label, rows recorded before the failure, t in the message
CASES = [
    ("fmi2DoStep", 3, 0.35, "fmi2Error", 5, 0.4),
    ("fmi2DoStep", 4, 0.35, "fmi2Fatal", 5, 0.4),
    ("fmi2DoStep", 2, 0.35, "fmi2Discard", 5, 0.4),
    ("fmi2GetReal", 3, 0.35, "fmi2Error", 4, 0.4),
    ("fmi2SetReal", 3, 0.35, "fmi2Error", 5, 0.4),
    ("fmi2SetupExperiment", 3, 0.0, "fmi2Error", 0, 0.0),
    ("fmi2EnterInitializationMode", 3, 0.0, "fmi2Error", 0, 0.0),
    ("fmi2ExitInitializationMode", 4, 0.0, "fmi2Fatal", 0, 0.0),
]


@pytest.mark.parametrize(("call", "status", "time", "label", "rows", "t_msg"), CASES)
@needs_compiler
def test_fmu_error_names_fmu_call_and_time(tmp_path, call, status, time, label, rows, t_msg):
    ssd = faulty_system(tmp_path, call, status, time)
    out = tmp_path / "out"
    with pytest.raises(FMUError) as info:
        orchestrator.run(system=ssd, out=out)
    exc = info.value
    fname = mf.faulty_fmu(call, status, time).name
    assert str(exc).startswith(
        f"FMU 'f' ({fname}) returned {label} from {call} at t = {t_msg:g} s: "
        f"faulty: injected status {status} in {call}")
    assert (exc.component, exc.call, exc.status) == ("f", call, label)
    assert exc.time == pytest.approx(t_msg, abs=1e-12)
    if status == 2:
        assert "fmi2Discard: the FMU could not complete the request; the master stops" in str(exc)
    # partial results: attached, and written with the incomplete flag
    partial = exc.result
    assert not partial.complete and len(partial.timeseries) == rows
    if rows:
        assert partial.timeseries["time"].tolist() == pytest.approx([0.1 * k for k in range(rows)])
        assert partial.timeseries["src.x"].tolist() == pytest.approx([0.1 * k for k in range(rows)])
    # a failed run's directory cannot pass for a good one
    assert not (out / "timeseries.csv").exists() and not (out / "metrics.csv").exists()
    assert (out / "FAILED").read_text().startswith(f"FMU 'f' ({fname}) returned {label}")
    with pytest.raises(FMUError):
        orchestrator.run(system=ssd, out=out, save_partial=True)
    written = pd.read_csv(out / "timeseries.partial.csv")
    assert len(written) == rows and list(written.columns) == ["time", "src.x", "f.y"]
    record = json.loads((out / "run.json").read_text())
    assert record["complete"] is False and record["rows"] == rows
    assert record["error"]["component"] == "f" and record["error"]["call"] == call
    assert record["status"] == str(exc).splitlines()[0]
    assert not (out / "metrics.csv").exists()


@needs_compiler
def test_failed_instantiate(tmp_path):
    ssd = faulty_system(tmp_path, "fmi2Instantiate", 3, 0.0)
    with pytest.raises(FMUError, match=r"FMU 'f' \(faulty_fmi2Instantiate_3_0\.fmu\): "
                                       r"fmi2Instantiate failed: faulty: injected status 3"):
        orchestrator.run(system=ssd)


@needs_compiler
def test_fatal_instance_is_not_called_again_and_the_other_is_freed(tmp_path):
    from orchestrator.engine.fmu import FMUModel
    from orchestrator.engine.master import Master
    from orchestrator.engine.preflight import preflight
    from orchestrator.engine.ssp import read_system

    system = read_system(faulty_system(tmp_path, "fmi2DoStep", 4, 0.35))
    report = preflight(system, step=0.1, stop=1.0)
    models = {n: FMUModel.load(c.path) for n, c in system.components.items()}
    master = Master(system, models, report.start_values, step=0.1, stop=1.0)
    result = master.run()
    assert result.error.status == "fmi2Fatal" and result.steps_done == 4
    states = {n: cc.inst.state for n, cc in master.compiled.items()}
    assert states == {"src": "freed", "f": "fatal"}


def test_corrupt_binary_is_a_load_error(tmp_path):
    bad = mf.variant(mf.gain_fmu(), "gain_corrupt_binary", drop=("binaries/linux64/",),
                     add={"binaries/linux64/mw_gain.so": b"not a shared library"})
    ssd = mf.write_ssd(tmp_path, components={"g": bad}, connections=[])
    with pytest.raises(FMUError, match=r"FMU 'g' \(gain_corrupt_binary\.fmu\): cannot load its "
                                       r"shared library") as info:
        orchestrator.run(system=ssd)
    assert info.value.call == "load"


@needs_compiler
def test_an_archive_that_fails_to_extract_is_a_file_error_not_an_fmu_failure(tmp_path):
    """Without the pre-flight check (which extracts first) the master meets the corrupt
    member when it loads the FMU: a SystemDescriptionError (exit 2: nothing of the FMU
    ran), not an FMUError, and the working directory is where it was."""
    import security_fmus as sf

    from orchestrator.engine.errors import SystemDescriptionError
    from orchestrator.engine.fmu import FMUModel
    from orchestrator.engine.master import Master
    from orchestrator.engine.ssp import read_system

    src = sf.edited(sf.fault_fmu(), "fault_corrupt", add=[("resources/data.bin", b"A" * 50_000)])
    raw = bytearray(src.read_bytes())
    at = raw.find(b"resources/data.bin") + len("resources/data.bin") + 20
    raw[at:at + 8] = b"\xff" * 8
    bad = tmp_path / "corrupt.fmu"
    bad.write_bytes(bytes(raw))
    system = read_system(mf.write_ssd(tmp_path, components={"c": bad}, connections=[]))
    models = {"c": FMUModel.load(bad)}
    cwd = os.getcwd()
    with pytest.raises(SystemDescriptionError, match=r"FMU 'c' \(corrupt\.fmu\): cannot "
                                                     r"extract it: .*member 'resources/data\.bin' "
                                                     r"is corrupt"):
        Master(system, models, {}, step=0.1, stop=0.5).run()
    assert os.getcwd() == cwd


def test_a_binary_that_fails_to_load_leaves_the_working_directory_and_names_the_fmu(tmp_path):
    """fmpy changes into the binary's folder to load it and stays there when the load fails:
    the outputs of the failed run would land in the extraction folder (and be lost)."""
    bad = mf.variant(mf.gain_fmu(), "gain_corrupt_so", drop=("binaries/linux64/",),
                     add={"binaries/linux64/mw_gain.so": b"not a shared library"})
    ssd = mf.write_ssd(tmp_path, components={"g": bad}, connections=[])
    cwd = os.getcwd()
    with pytest.raises(FMUError) as info:
        orchestrator.run(system=ssd, out=tmp_path / "out")
    assert os.getcwd() == cwd
    assert "gain_corrupt_so.fmu!/binaries/linux64/mw_gain.so" in str(info.value)
    assert "phri-fmus-" not in str(info.value)
    assert json.loads((tmp_path / "out" / "run.json").read_text())["complete"] is False


@needs_compiler
def test_fmu_log_messages_go_to_python_logging(tmp_path, caplog):
    ssd = faulty_system(tmp_path, "fmi2DoStep", 3, 0.35)
    with caplog.at_level(logging.DEBUG, logger="orchestrator.engine.fmu"), pytest.raises(FMUError):
        orchestrator.run(system=ssd)
    records = [r for r in caplog.records if r.name == "orchestrator.engine.fmu.f"]
    assert [r.levelno for r in records] == [logging.ERROR]
    assert "faulty: injected status 3 in fmi2DoStep at t=0.4" in records[0].getMessage()


def test_our_plant_refusing_a_parameter_stops_the_run(built_fmus):
    # the engine runs any system: the FMU itself refuses (the study's API checks our FMUs'
    # parameters before instantiating them, so the refusal is the engine's to show)
    from orchestrator.engine.simulate import simulate
    from orchestrator.study.data import SSP

    sim = simulate(SSP, fmus=built_fmus, params={"plant.M": -1.0})
    exc = sim.error
    assert isinstance(exc, FMUError) and sim.complete is False
    # the plant says so when it is initialised, not at the first step
    assert (exc.component, exc.call, exc.time) == ("plant", "fmi2EnterInitializationMode", 0.0)
    assert str(exc).startswith("FMU 'plant' (TableHumanPlant.fmu) returned fmi2Error from "
                               "fmi2EnterInitializationMode at t = 0 s: ")
    assert "plant parameter 'M' must be > 0, got -1.0" in str(exc)
    assert len(sim.timeseries) == 0  # nothing was initialised, so nothing recorded


def test_the_api_refuses_our_fmus_bad_parameter_before_running(tmp_path, built_fmus):
    out = tmp_path / "out"
    with pytest.raises(orchestrator.ConfigError, match=r"plant parameter 'M' must be > 0, "
                                                       r"got -1\.0"):
        orchestrator.run("scenario1", "SIC", params={"plant.M": -1.0}, fmus=built_fmus, out=out)
    assert not out.exists()  # nothing ran, nothing written


def test_cli_marks_a_failed_run_and_exits_3(tmp_path, capsys, built_fmus):
    # h = 1.5 Ts: the controller FMU refuses its first fmi2DoStep
    out = tmp_path / "out"
    code = main(["run", "--scenario", "scenario1", "--controller", "SIC", "--step", "0.015",
                 "--fmu", f"plant={built_fmus['plant']}", "--fmu",
                 f"controller={built_fmus['controller']}", "--out", str(out), "--save-partial"])
    assert code == 3
    err = capsys.readouterr().err
    assert "phri-cosim run: error: FMU 'controller' (HapticController.fmu) returned " in err
    assert "from fmi2DoStep at t = 0 s" in err
    partial = pd.read_csv(out / "timeseries.partial.csv")
    assert list(partial["time"]) == [0.0]  # the initial point, recorded before the step
    assert not (out / "timeseries.csv").exists() and (out / "FAILED").is_file()
    assert not (out / "metrics.csv").exists()
    assert json.loads((out / "run.json").read_text())["complete"] is False
