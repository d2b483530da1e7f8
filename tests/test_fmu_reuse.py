"""Our FMUs used again in one process, as third-party hosts use them.

Each test runs a small script in a fresh Python process (libcosim and Ecos only
there: libcosimpy can abort at exit), so what an earlier test loaded cannot help
or hide anything. Hosts extract an FMU into a new temporary folder per run and
delete it afterwards; each instance must still use its own FMU's code and data:

- fmpy.simulate_fmu twice on each FMU, the planar ones and the native plant as Model
  Exchange too: two identical full results;
- libcosim, then Ecos, running the exported .ssp twice one after the other: equal;
- an instance created after its predecessor's extraction folder was deleted works;
- two different builds of the plant in one process each behave as their own build.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from tempdir import child_env

import orchestrator

TESTS = Path(__file__).resolve().parent


def child(script, *args, timeout=300):
    """Run ``script`` in a fresh interpreter; returns the JSON it prints last."""
    with child_env() as env:  # Ecos leaves its ecos_ssp_* extractions in TMPDIR
        proc = subprocess.run([sys.executable, "-c", textwrap.dedent(script), str(TESTS),
                               *args], capture_output=True, text=True, timeout=timeout,
                              cwd="/", env=env)
    lines = proc.stdout.strip().splitlines()
    assert proc.returncode == 0 and lines, (proc.returncode, proc.stdout[-2000:],
                                           proc.stderr[-3000:])
    return json.loads(lines[-1])


SIMULATE_TWICE = """
    import json, sys
    import fmpy
    path, fmi_type = sys.argv[2], sys.argv[3]
    runs = [fmpy.simulate_fmu(path, stop_time=2.0, output_interval=0.01, fmi_type=fmi_type)
            for _ in range(2)]
    print(json.dumps({"rows": [len(r) for r in runs], "names": list(runs[0].dtype.names),
                      "runs": [[list(map(float, row)) for row in r] for r in runs]}))
"""


@pytest.mark.parametrize("role", ["plant", "controller", "plant_native", "plant_native_me",
                                  "plant2d", "controller2d"])
def test_fmpy_simulate_fmu_twice_gives_two_identical_full_results(request, built_fmus, role):
    fmi_type = "ModelExchange" if role.endswith("_me") else "CoSimulation"
    if role.startswith("plant_native"):
        path = request.getfixturevalue("native_plant_fmu")
    elif role.endswith("2d"):  # the planar FMUs: the plant reads its scenario twice
        path = request.getfixturevalue("planar_fmus")[role[:-2]]
    else:
        path = built_fmus[role]
    out = child(SIMULATE_TWICE, path, fmi_type)
    if fmi_type == "ModelExchange":  # fmpy also records a row before and after each event
        assert out["rows"][0] == out["rows"][1] >= 201
    else:
        assert out["rows"] == [201, 201]  # every step of [0, 2] s, both times
    first, second = (np.array(r) for r in out["runs"])
    assert np.array_equal(first, second)
    assert np.all(np.isfinite(first))
    if role.startswith("plant"):  # the plant moves: x(2 s) is the human's doing
        assert first[-1, out["names"].index("x")] > 0.01


AFTER_DELETE = """
    import json, shutil, sys
    sys.path.insert(0, sys.argv[1])
    import fmu_testing
    from fmu_testing import closed_loop, loop_instances
    plant_fmu, controller_fmu = sys.argv[2], sys.argv[3]
    rows, folders = [], []
    for attempt in range(2):
        fmu_testing._unzipped.clear()  # a new extraction folder for each pair
        plant, ctrl = loop_instances({"plant": plant_fmu, "controller": controller_fmu},
                                     "VIC+IFC", scenario="scenario2", seed=4, name=str(attempt))
        rows.append(closed_loop(plant, ctrl, 300).tolist())
        errors = plant.errors() + ctrl.errors()
        plant.free(); ctrl.free()
        folders += [str(f) for f in fmu_testing._unzipped.values()]
        for folder in fmu_testing._unzipped.values():  # what fmpy and libcosim do after a run
            shutil.rmtree(folder)
    print(json.dumps({"rows": rows, "errors": errors, "folders": folders}))
"""


def test_an_instance_after_its_predecessors_folder_was_deleted_works(built_fmus):
    out = child(AFTER_DELETE, built_fmus["plant"], built_fmus["controller"])
    assert len(set(out["folders"])) == 4  # two extractions of each FMU
    first, second = (np.array(r) for r in out["rows"])
    assert first.shape == (301, 17)
    assert np.array_equal(first, second)  # scenario2 was read from the second folder
    assert out["errors"] == []
    from orchestrator.study.inprocess import run_in_process

    reference = run_in_process("scenario2", "VIC+IFC", 4)["plant.x"].to_numpy()[:301]
    np.testing.assert_allclose(first[:, 1], reference, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def exported_ssp(built_fmus, tmp_path_factory):
    """The default system as .ssp, and our own Jacobi run of it (1 s)."""
    ssp = tmp_path_factory.mktemp("reuse") / "system.ssp"
    ours = orchestrator.run("scenario1", "VIC+IFC", 2, algorithm="jacobi", fmus=built_fmus,
                            stop_time=1.0, export_ssp=ssp)
    return ssp, ours.timeseries


LIBCOSIM_TWICE = """
    import gc, json, os, sys
    sys.path.insert(0, sys.argv[1])
    from test_libcosim import run_libcosim
    columns = ["plant.x", "plant.v_meas", "controller.F_r_cmd", "controller.b"]
    runs = []
    for _ in range(2):  # libcosim extracts each execution into a fresh folder, then removes it
        frame, _ = run_libcosim(sys.argv[2], columns, int(sys.argv[3]))
        runs.append(frame.to_dict(orient="list"))
        gc.collect()
    print(json.dumps(runs), flush=True)
    os._exit(0)  # libcosimpy can abort in its exit handlers
"""


def test_two_libcosim_executions_one_after_the_other_are_equal(exported_ssp):
    pytest.importorskip("libcosimpy")
    ssp, ours = exported_ssp
    first, second = child(LIBCOSIM_TWICE, str(ssp), str(len(ours) - 1))
    assert first == second
    assert len(first["plant.x"]) == len(ours)
    np.testing.assert_allclose(second["plant.x"], ours["plant.x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(second["controller.F_r_cmd"], ours["controller.F_r_cmd"],
                               rtol=0, atol=1e-9)


ECOS_TWICE = """
    import json, os, sys
    from ecospy import EcosLib, EcosSimulation
    EcosLib.set_log_level("warn")
    names = ["plant::x", "plant::v_meas", "controller::F_r_cmd", "controller::b"]
    runs = []
    for _ in range(2):  # Ecos extracts the FMUs of each simulation into a fresh folder
        sim = EcosSimulation(step_size=0.01, ssp_path=sys.argv[2])
        assert sim.init()
        rows = []
        for _ in range(int(sys.argv[3])):
            sim.step(1)
            rows.append([sim.get_time()] + [sim.get_real(n) for n in names])
        sim.terminate()
        sim.free()
        runs.append(rows)
    print(json.dumps(runs), flush=True)
    os._exit(0)
"""


def test_two_ecos_simulations_one_after_the_other_are_equal(exported_ssp):
    if os.environ.get("CI") != "true":
        pytest.importorskip("ecospy")  # in CI the install step provides it (Makefile)
    ssp, ours = exported_ssp
    first, second = (np.array(r) for r in child(ECOS_TWICE, str(ssp), str(len(ours) - 1)))
    assert first.shape == (len(ours) - 1, 5)
    assert np.array_equal(first, second)
    assert np.all(np.isfinite(first)) and first[-1, 1] > 0.001  # the table moved


# -- two builds of the plant in one process ------------------------------------------------

VARIANT_SCENARIO = 'name = "scenario1"\nwaypoints = [[0, 0], [2, -0.5]]\n'


@pytest.fixture(scope="module")
def variant_plant(tmp_path_factory):
    """TableHumanPlant.fmu built from a copy of plant_fmu whose shipped scenario1 differs
    and which ships a scenario3: the same model identifier, another build."""
    import plant_fmu

    root = tmp_path_factory.mktemp("variant")
    source = root / "plant_fmu_variant"
    shutil.copytree(Path(plant_fmu.__file__).parent, source,
                    ignore=shutil.ignore_patterns("__pycache__"))
    scenarios = source / "core" / "scenarios"
    (scenarios / "scenario1.toml").write_text(VARIANT_SCENARIO)
    (scenarios / "scenario3.toml").write_text(VARIANT_SCENARIO.replace("scenario1", "scenario3"))
    build = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[1])
        from orchestrator.fmukit.build import FMUSpec, build_fmu
        spec = FMUSpec("plant", "TableHumanPlant", "plant_fmu_variant", "phri_table_plant")
        print(build_fmu(spec, sys.argv[2]))
    """)
    proc = subprocess.run([sys.executable, "-c", build, str(root), str(root / "fmus")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout.strip().splitlines()[-1]


TWO_BUILDS = """
    import json, sys
    sys.path.insert(0, sys.argv[1])
    from fmu_testing import OK, Instance
    def run(path, scenario, name):
        plant = Instance(path, name)
        status = plant.initialize(scenario=scenario)
        xs = []
        if status == OK:
            for k in range(200):
                plant.step(k * 0.01, 0.01)
                xs.append(plant.get("x_des")[0])
        return {"status": status, "x_des": xs, "errors": plant.errors()}
    paths = {"ours": sys.argv[2], "variant": sys.argv[3]}
    order = sys.argv[4].split(",")
    print(json.dumps([[label, scenario, run(paths[label], scenario, f"{label}-{i}")]
                      for i, (label, scenario) in enumerate(o.split(":") for o in order)]),
          flush=True)
    # Not the interpreter's exit: with two builds of a pythonfmu 0.7.0 FMU loaded, the
    # export library's finalizer reads memory a static destructor of the other copy freed
    # (valgrind: finalizePythonInterpreter, docs/interop.md), which aborts now and then
    # ("corrupted double-linked list"), whatever the runs did
    import os
    os._exit(0)
"""


@pytest.mark.parametrize("order", ["ours:scenario1,variant:scenario1,variant:scenario3,"
                                   "ours:scenario3,ours:scenario1",
                                   "variant:scenario1,ours:scenario1,variant:scenario3"])
def test_two_builds_of_the_plant_in_one_process_each_behave_as_their_own(
        built_fmus, variant_plant, order):
    results = child(TWO_BUILDS, built_fmus["plant"], variant_plant, order)
    seen = {}
    for label, scenario, result in results:
        if (label, scenario) == ("ours", "scenario3"):  # ours ships no scenario3
            assert result["status"] == 3  # fmi2Error, from initialisation
            assert any("unknown scenario 'scenario3'" in e for e in result["errors"])
            continue
        assert result["status"] == 0 and result["errors"] == [], result
        x_des = result["x_des"]
        assert len(x_des) == 200
        if label == "variant":  # its own scenario1 (and scenario3): to -0.5 m in 2 s
            assert abs(x_des[-1] + 0.5) < 1e-9
        else:  # the shipped scenario1 of this checkout moves forward
            assert x_des[-1] > 0.0
        seen.setdefault((label, scenario), x_des)
        assert seen[(label, scenario)] == x_des  # the same build, the same run


@pytest.mark.parametrize("kind", ["FMU2Slave", "FMU2Model"])
def test_the_reused_prototypes_are_fmpys_own(native_plant_fmu, kind):
    """fmpy_loader reads fmpy's C prototypes once; a later load gets the same ones."""
    from fmpy import fmi2

    from orchestrator.engine.fmu import FMUModel, fmpy_loader

    model = FMUModel.load(native_plant_fmu)
    cls = getattr(fmi2, kind)
    kwargs = {"guid": model.guid, "unzipDirectory": model.unzipdir,
              "modelIdentifier": model.md.coSimulation.modelIdentifier}
    loads = [cls(**kwargs), fmpy_loader(cls)(**kwargs), fmpy_loader(cls)(**kwargs)]
    try:
        tables = [{name: (f.argnames, f.argtypes, f.restype) for name, f in fmu._functions.items()}
                  for fmu in loads]
        assert tables[0] == tables[1] == tables[2]
        assert isinstance(loads[2], cls) and type(loads[2]).__name__ == kind
        assert len(tables[0]) > 20
    finally:
        for fmu in loads:
            fmu.freeLibrary()
