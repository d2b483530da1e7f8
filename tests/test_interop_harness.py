"""Must-show: our FMUs run in a host without Python -- a C program of our own
(tests/host_harness/fmi_harness.c, compiled here with the system C compiler against
fmpy's FMI 2.0 headers) -- and its closed-loop run equals our master's to 1e-9,
with the pythonfmu plant and with the native plant.

The harness process has no Python: it links no libpython, runs with no PYTHONPATH,
PYTHONHOME, LD_PRELOAD or LD_LIBRARY_PATH; the FMUs' loader shim (orchestrator/fmukit/shim)
finds and loads libpython itself. The harness prints its per-step cost; the figures
are in docs/interop.md (tests/host_harness/measure.py reproduces them).
"""

import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from host_harness.harness import (
    clean_env,
    compile_cosim_host,
    compile_harness,
    libcosimc_dir,
    read_csv,
    run_cosim_host,
    run_harness,
)
from tools import need, needs

import orchestrator

pytestmark = needs("cc", "unzip", why="the harness is compiled here and unpacks .fmu files with "
                                      "`unzip`")
TOL = 1e-9


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    return compile_harness(tmp_path_factory.mktemp("harness"))


def master_and_harness(harness, tmp_path, fmus, scenario, controller, seed, params=None,
                       algorithm="gauss-seidel"):
    """Our master's run and the harness's run of the same configured system."""
    ours = orchestrator.run(scenario, controller, seed, params, fmus=fmus, algorithm=algorithm)
    cfg = ours.config
    out = tmp_path / "harness.csv"
    _, timing = run_harness(harness, fmus["plant"], fmus["controller"], out,
                            start=cfg["start_time"], stop=cfg["stop_time"], step=cfg["step"],
                            algorithm=algorithm, order=cfg["order"], values=ours.bindings)
    return ours.timeseries, read_csv(out), timing


def max_abs_difference(a, b):
    assert list(a.columns) == list(b.columns)
    assert a.shape == b.shape
    return float(np.abs(a.to_numpy() - b.to_numpy()).max())


def test_harness_is_a_host_without_python(harness):
    readelf = need("readelf")
    dynamic = subprocess.run([readelf, "-d", str(harness)], capture_output=True, text=True,
                             check=True).stdout
    assert "libpython" not in dynamic
    assert "Shared library: [libc.so.6]" in dynamic


CASES = [
    ("scenario1", "VIC+IFC", 0, None, "gauss-seidel"),
    ("scenario2", "SIC", 5, {"plant.F_noise": 0.8, "controller.b0": 25.0}, "jacobi"),
]


@pytest.mark.parametrize(("scenario", "controller", "seed", "params", "algorithm"), CASES)
def test_harness_runs_both_pythonfmu_fmus_equal_to_our_master(
        harness, tmp_path, built_fmus, scenario, controller, seed, params, algorithm):
    ours, theirs, timing = master_and_harness(harness, tmp_path, built_fmus, scenario,
                                              controller, seed, params, algorithm)
    assert timing["steps"] == len(ours) - 1
    gap = max_abs_difference(ours, theirs)
    print(f"\nC harness, pythonfmu plant + controller, {scenario} {controller} {algorithm}: "
          f"max |harness - master| = {gap:.3g}, {timing['us_per_step']:.1f} us/step")
    assert gap <= TOL


@pytest.mark.parametrize(("scenario", "controller", "seed", "params", "algorithm"), CASES)
def test_harness_runs_the_native_plant_equal_to_our_master(
        harness, tmp_path, built_fmus, native_plant_fmu, scenario, controller, seed, params,
        algorithm):
    fmus = {"plant": native_plant_fmu, "controller": built_fmus["controller"]}
    ours, theirs, timing = master_and_harness(harness, tmp_path, fmus, scenario, controller,
                                              seed, params, algorithm)
    gap = max_abs_difference(ours, theirs)
    # and both equal the run with the Python plant
    python = orchestrator.run(scenario, controller, seed, params, fmus=built_fmus,
                              algorithm=algorithm).timeseries
    gap_python = max_abs_difference(theirs, python)
    print(f"\nC harness, native plant + pythonfmu controller, {scenario} {controller} "
          f"{algorithm}: max |harness - master| = {gap:.3g}, max |native - Python plant "
          f"loop| = {gap_python:.3g}, {timing['us_per_step']:.1f} us/step")
    assert gap <= TOL
    assert gap_python <= TOL


@pytest.mark.parametrize(("stop", "steps"), [(1.005, 101), (0.005, 1)])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_harness_takes_the_last_shorter_step_as_our_master(harness, tmp_path, built_fmus,
                                                           native_plant_fmu, algorithm, stop,
                                                           steps):
    """A stop time of 1.005 s in steps of 10 ms: 100 steps, then one of 5 ms (Ts / 2) to
    1.005 s, in the C host as in our master; 0.005 s: that one step alone (a run shorter
    than one step)."""
    fmus = {"plant": native_plant_fmu, "controller": built_fmus["controller"]}
    ours = orchestrator.run("scenario1", "VIC+IFC", 0, fmus=fmus, algorithm=algorithm,
                            step=0.01, stop_time=stop)
    assert ours.complete, ours.error
    cfg = ours.config
    out = tmp_path / "harness.csv"
    _, timing = run_harness(harness, fmus["plant"], fmus["controller"], out,
                            start=cfg["start_time"], stop=cfg["stop_time"], step=cfg["step"],
                            algorithm=algorithm, order=cfg["order"], values=ours.bindings)
    theirs = read_csv(out)
    assert timing["steps"] == len(ours.timeseries) - 1 == steps
    assert ours.timeseries["time"].iloc[-1] == theirs["time"].iloc[-1] == stop
    assert max_abs_difference(ours.timeseries, theirs) <= TOL


def test_many_runs_in_one_host_process(harness, tmp_path, built_fmus, native_plant_fmu):
    """Instantiate ... free, 40 times: the shim's interpreter outlives the instances."""
    values = {"plant.scenario": "scenario2", "plant.seed": 9,
              "controller.variable_impedance": True}
    for plant in (built_fmus["plant"], native_plant_fmu):
        _, timing = run_harness(harness, plant, built_fmus["controller"], tmp_path / "r.csv",
                                stop=0.3, values=values, repeat=40)
        assert timing["runs"] == 40 and timing["identical"] == 1 and timing["steps"] == 30


def test_shim_falls_back_to_the_soname_when_the_recorded_file_is_gone(harness, tmp_path,
                                                                       built_fmus,
                                                                       native_plant_fmu):
    from orchestrator.engine.steploop import find_compiler
    from orchestrator.fmukit.shim import compile_shim, libpython

    lib, home = libpython()
    member = "binaries/linux64/HapticController.so"

    def controller_recording(path, name):
        shim = compile_shim(tmp_path / f"{name}.so", "HapticController", find_compiler(),
                            str(path), home)
        fmu = tmp_path / name / "HapticController.fmu"
        fmu.parent.mkdir()
        with zipfile.ZipFile(built_fmus["controller"]) as src, zipfile.ZipFile(fmu, "w") as dst:
            for item in src.namelist():
                dst.writestr(item, shim.read_bytes() if item == member else src.read(item))
        return fmu

    # the native plant: the controller's shim is the only one that loads Python
    gone = tmp_path / "gone" / Path(lib).name  # never created; the soname is real
    fmu = controller_recording(gone, "moved")
    proc, _ = run_harness(harness, native_plant_fmu, fmu, tmp_path / "a.csv", stop=0.1,
                          env=clean_env(LD_LIBRARY_PATH=str(Path(lib).parent)))
    assert proc.returncode == 0, proc.stderr

    nowhere = tmp_path / "gone" / "libpython3-nowhere.so.1.0"
    fmu = controller_recording(nowhere, "nowhere")
    proc, _ = run_harness(harness, native_plant_fmu, fmu, tmp_path / "b.csv", stop=0.1,
                          check=False)
    assert proc.returncode == 1
    assert str(nowhere) in proc.stderr and "PHRI_COSIM_LIBPYTHON" in proc.stderr


def test_harness_reports_a_plain_pythonfmu_fmu_it_cannot_load(harness, tmp_path, built_fmus):
    """What the shim fixes: pythonfmu's own binary in a host without Python."""
    plain = tmp_path / "TableHumanPlant.fmu"
    with zipfile.ZipFile(built_fmus["plant"]) as src, zipfile.ZipFile(plain, "w") as dst:
        names = src.namelist()
        for name in names:
            if name == "binaries/linux64/TableHumanPlant.so":
                continue
            data = src.read(name)
            if name == "binaries/linux64/TableHumanPlant_pythonfmu.so":
                name = "binaries/linux64/TableHumanPlant.so"
            dst.writestr(name, data)
    proc, _ = run_harness(harness, plain, built_fmus["controller"], tmp_path / "x.csv", stop=0.1,
                          check=False)
    assert proc.returncode == 2
    assert "undefined symbol: _Py_NoneStruct" in proc.stderr


def test_libpython_from_the_environment_variable(harness, tmp_path, built_fmus):
    from orchestrator.fmukit.shim import libpython

    values = {"plant.scenario": "scenario1", "plant.seed": 1}
    run_harness(harness, built_fmus["plant"], built_fmus["controller"],
                              tmp_path / "a.csv", stop=1.0, values=values)
    path, _ = libpython()
    run_harness(harness, built_fmus["plant"], built_fmus["controller"], tmp_path / "b.csv",
                stop=1.0, values=values, env=clean_env(PHRI_COSIM_LIBPYTHON=path))
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()

    proc, _ = run_harness(harness, built_fmus["plant"], built_fmus["controller"],
                          tmp_path / "c.csv", stop=1.0, check=False,
                          env=clean_env(PHRI_COSIM_LIBPYTHON=str(tmp_path / "no-libpython.so")))
    assert proc.returncode == 1
    assert "fmi2Instantiate returned NULL" in proc.stderr
    assert "PHRI_COSIM_LIBPYTHON=" in proc.stderr and "no-libpython.so" in proc.stderr


def test_a_broken_python_configuration_fails_instantiation_not_the_host(harness, tmp_path,
                                                                        built_fmus,
                                                                        native_plant_fmu):
    proc, timing = run_harness(harness, native_plant_fmu, built_fmus["controller"],
                               tmp_path / "x.csv", stop=0.1, check=False,
                               env=clean_env(PYTHONHOME=str(tmp_path / "no-python-here")))
    assert proc.returncode == 1  # the harness's own "an FMU failed", after its summary line
    assert timing is not None and timing["steps"] == 0
    assert "could not be initialised" in proc.stderr and "check PYTHONHOME" in proc.stderr
    assert "fmi2Instantiate returned NULL" in proc.stderr


def test_harness_reports_an_fmu_error_in_initialisation(harness, tmp_path, native_plant_fmu,
                                                        built_fmus):
    out = tmp_path / "bad.csv"
    proc, _ = run_harness(harness, native_plant_fmu, built_fmus["controller"], out, stop=0.5,
                          values={"plant.scenario": "no-such-scenario"}, check=False,
                          quiet=False)
    assert proc.returncode == 1
    assert "plant returned fmi2Error from fmi2EnterInitializationMode at t = 0 s" in proc.stderr
    assert "unknown scenario 'no-such-scenario'" in proc.stderr
    assert len(read_csv(out)) == 0  # it failed in initialisation: no row, not even t = 0


# -- libcosim, a third-party engine, in a process without Python ------------------------------

@pytest.fixture(scope="module")
def cosim_host(tmp_path_factory):
    if libcosimc_dir() is None:
        pytest.skip("could not import libcosimpy (the test extra's package that ships "
                    "libcosimc.so)")
    return compile_cosim_host(tmp_path_factory.mktemp("cosim_host"))


@pytest.mark.parametrize("plant", ["pythonfmu", "native"])
def test_libcosim_in_a_c_process_equals_our_jacobi_run(cosim_host, tmp_path, built_fmus,
                                                       native_plant_fmu, plant):
    fmus = dict(built_fmus, **({"plant": native_plant_fmu} if plant == "native" else {}))
    ssp = tmp_path / "system.ssp"
    ours = orchestrator.run("scenario1", "VIC+IFC", 6, algorithm="jacobi", fmus=fmus,
                            export_ssp=ssp).timeseries
    columns = []
    for role in ("plant", "controller"):
        md = read_model_description(fmus[role])
        columns += [(role, v.valueReference, f"{role}.{v.name}") for v in md.modelVariables
                    if v.causality == "output"]
    theirs = run_cosim_host(cosim_host, ssp, len(ours) - 1, tmp_path / "libcosim.csv", columns)
    gap = max_abs_difference(ours, theirs)  # libcosim counts time in ns: rounding only
    print(f"\nlibcosim in a C process, {plant} plant + pythonfmu controller, scenario1 "
          f"VIC+IFC jacobi: max |libcosim - our master| = {gap:.3g}")
    assert gap <= TOL
