"""Must-show: TableHumanPlantNative.fmu (C, plant_fmu/native) equals the Python plant to
1e-12 per step for identical inputs, is compliant, and swaps in for TableHumanPlant.fmu
(--fmu plant=, the API, an SSD) with the same behaviour, errors included.

The C code repeats the Python plant's operations in the same order, so the agreement
is in fact exact (0.0) on this machine; the tests assert the 1e-12 of the issue.
"""

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu_testing import DISCARD, OK, Instance
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tools import need

import orchestrator
from orchestrator.engine.validate.fmu_checks import validate_fmu as phri_validate
from orchestrator.study.data import __file__ as data_init
from plant_fmu.core import PlantOutputs, PlantParams, TableHumanPlant

TOL = 1e-12
OUTPUTS = list(PlantOutputs._fields)
NAN, INF = float("nan"), float("inf")


@pytest.fixture
def native(native_plant_fmu):
    instance = Instance(native_plant_fmu, "native")
    yield instance
    instance.free()


# -- per step, identical inputs ------------------------------------------------------------

CASES = [
    ("scenario1", 0, {}, 0.0, "fixed"),
    ("scenario2", 7, {"act_tau": 0.0, "human_delay": 0.0, "act_delay": 0.0}, 0.0, "fixed"),
    ("[[0.2, -0.3], [3.3, 2.0], [5, 1e0]]", 123,
     {"M": 12.5, "act_delay": 0.013, "human_delay": 0.37, "F_h_max": 50.0, "v_noise": 0.0},
     0.25, "varying"),
    ("scenario1", 2**31 - 1, {"Kp_h": 0.0, "Kd_h": 900.0, "F_noise": 3.0, "act_tau": 0.2},
     1.0, "varying"),
]


@pytest.mark.parametrize(("scenario", "seed", "params", "t0", "steps"), CASES)
def test_native_plant_equals_the_python_plant_per_step(native, scenario, seed, params, t0,
                                                       steps):
    assert native.initialize(t0, scenario=scenario, seed=seed, **params) == OK, native.errors()
    python = TableHumanPlant(PlantParams(scenario=scenario, seed=seed, **params))
    python.reset(t0)
    rng = np.random.default_rng(seed % 1000)
    gap = np.abs(np.array(native.get(*OUTPUTS)) - np.array(python.outputs)).max()
    t = t0
    for k in range(1500):
        h = 0.01 if steps == "fixed" or k < 500 else float(rng.choice([0.004, 0.01, 0.025]))
        F_r = float(rng.normal(0.0, 60.0))
        assert native.set(F_r=F_r) == OK
        assert native.step(t, h) == OK
        python.step(t, h, F_r)
        t += h
        gap = max(gap, np.abs(np.array(native.get(*OUTPUTS)) - np.array(python.outputs)).max())
    print(f"\nnative vs Python plant, {scenario} seed {seed}, {steps} h: max abs difference "
          f"over 1500 steps and 8 outputs = {gap:.3g}")
    assert gap <= TOL


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_valid_parameters_and_inputs_agree(native_plant_fmu, data):
    def real(lo, hi):
        return st.floats(lo, hi, allow_nan=False, allow_infinity=False)

    params = {"M": data.draw(real(0.5, 500.0)), "Kp_h": data.draw(real(0.0, 2000.0)),
              "Kd_h": data.draw(real(0.0, 500.0)), "F_h_max": data.draw(real(1.0, 1000.0)),
              "human_delay": data.draw(real(0.0, 1.0)), "act_delay": data.draw(real(0.0, 1.0)),
              "act_tau": data.draw(real(0.0, 0.5)), "v_noise": data.draw(real(0.0, 0.1)),
              "F_noise": data.draw(real(0.0, 5.0))}
    seed = data.draw(st.integers(0, 2**31 - 1))
    # waypoints on a 1 ms grid: the Python reference divides by the squared segment
    # length, which underflows to 0 (ZeroDivisionError) for segments below ~1e-154 s
    times = [k / 1000 for k in sorted(data.draw(st.lists(st.integers(0, 20000), min_size=1,
                                                          max_size=6, unique=True)))]
    if times[-1] == 0.0:
        times.append(1.0)
    scenario = "[" + ", ".join(f"[{t!r}, {data.draw(real(-5.0, 5.0))!r}]" for t in times) + "]"
    t0 = data.draw(st.sampled_from([0.0, 0.3, 2.0]))
    h = data.draw(st.sampled_from([0.001, 0.01, 0.02, 0.1]))
    inputs = data.draw(st.lists(real(-500.0, 500.0), min_size=1, max_size=150))
    native = Instance(native_plant_fmu, "prop")
    try:
        assert native.initialize(t0, scenario=scenario, seed=seed, **params) == OK, \
            native.errors()
        python = TableHumanPlant(PlantParams(scenario=scenario, seed=seed, **params))
        python.reset(t0)
        assert native.get(*OUTPUTS) == list(python.outputs)
        for k, F_r in enumerate(inputs):
            t = t0 + k * h
            native.set(F_r=F_r)
            assert native.step(t, h) == OK
            python.step(t, h, F_r)
            assert np.abs(np.array(native.get(*OUTPUTS)) - np.array(python.outputs)).max() <= TOL
    finally:
        native.free()


def test_rollback_and_serialised_state_restep_bit_identically(native, native_plant_fmu):
    assert native.initialize(scenario="scenario2", seed=4) == OK

    def run(instance, k0, n):
        rows = []
        for k in range(k0, k0 + n):
            instance.set(F_r=20.0 * math.sin(0.05 * k))
            assert instance.step(k * 0.01, 0.01) == OK
            rows.append(instance.get_outputs())
        return np.array(rows)

    run(native, 0, 300)
    state = native.fmu.getFMUstate()
    blob = native.fmu.serializeFMUstate(state)
    first = run(native, 300, 200)
    native.fmu.setFMUstate(state)
    assert np.array_equal(run(native, 300, 200), first)
    fresh = Instance(native_plant_fmu, "fresh")
    try:
        fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
        assert np.array_equal(run(fresh, 300, 200), first)
        assert fresh.call("deSerializeFMUstate", b"not a state") > OK
    finally:
        fresh.free()
    native.fmu.freeFMUstate(state)
    assert native.errors() == []


# -- the FMU ----------------------------------------------------------------------------------

def test_model_description_is_the_python_plants_with_its_own_identity(native_plant_fmu,
                                                                       built_fmus):
    ours = read_model_description(native_plant_fmu)
    python = read_model_description(built_fmus["plant"])
    assert ours.modelName == ours.coSimulation.modelIdentifier == "TableHumanPlantNative"
    assert ours.guid != python.guid

    def variables(md):
        return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit,
                 v.start, v.description) for v in md.modelVariables]

    n = len(python.modelVariables)  # then what Model Exchange adds
    assert variables(ours)[:n] == variables(python)
    assert [v.name for v in ours.modelVariables[n:]] == ["Ts", "der(x)", "der(v)"]
    assert [u.variable.name for u in ours.outputs] == OUTPUTS
    assert [u.variable.name for u in ours.initialUnknowns] == OUTPUTS + ["der(x)", "der(v)"]
    assert ours.defaultExperiment.stopTime == python.defaultExperiment.stopTime
    assert ours.coSimulation.canGetAndSetFMUstate and ours.coSimulation.canSerializeFMUstate
    with zipfile.ZipFile(native_plant_fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        names = zf.namelist()
    assert root.find("CoSimulation").get("needsExecutionTool") == "false"
    assert "binaries/linux64/TableHumanPlantNative.so" in names
    sources = [f.get("name") for f in root.find("CoSimulation/SourceFiles")]
    assert sources == ["table_plant.c", "plant_scenario.c", "fmi2_plant.c", "fmi2_plant_me.c",
                       "fmi2_plant_state.c",
                       # then the layer both native FMUs share
                       "py_repr.c", "fmi2_instance.c", "fmi2_values.c", "fmi2_state.c"]
    assert [f.get("name") for f in root.find("ModelExchange/SourceFiles")] == sources
    headers = {"sources/table_plant.h", "sources/fmi2_plant.h", "sources/phri_plant_generated.h",
               "sources/py_repr.h", "sources/fmi2_instance.h"}
    assert {f"sources/{s}" for s in sources} | headers <= set(names)
    assert not any(n.startswith("resources/") for n in names)  # no Python inside


def test_native_plant_is_compliant(native_plant_fmu):
    assert validate_fmu(native_plant_fmu) == []
    results = phri_validate(native_plant_fmu)  # fmpy, fmutool, runtime smoke, static rules
    assert [(r.check, r.passed) for r in results] == [
        ("fmpy-validate", True), ("fmutool-check", True), ("runtime-smoke", True),
        ("fmi2-rules", True)], results
    smoke = results[2].details  # both interfaces ran
    assert "10 steps of h = 0.01 s, 8 Real outputs" in smoke
    assert "Model Exchange: simulated 10 intervals of 0.01 s" in smoke


def test_wrong_guid_is_refused(native_plant_fmu, tmp_path):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(native_plant_fmu)
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}",
                    unzipDirectory=extract(native_plant_fmu, str(tmp_path / "fmu")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="guid")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate()


# -- swapping it in ---------------------------------------------------------------------------

def test_swapped_in_with_the_api_equals_the_python_plant(built_fmus, native_plant_fmu):
    python = orchestrator.run("scenario2", "VIC+IFC", 3, fmus=built_fmus).timeseries
    native = orchestrator.run("scenario2", "VIC+IFC", 3,
                              fmus={**built_fmus, "plant": native_plant_fmu}).timeseries
    gap = float(np.abs(native.to_numpy() - python.to_numpy()).max())
    print(f"\nclosed loop (our master), native vs Python plant, scenario2 VIC+IFC seed 3: "
          f"max abs difference = {gap:.3g}")
    assert list(native.columns) == list(python.columns)
    assert gap <= TOL


def test_swapped_in_with_the_cli(tmp_path, built_fmus, native_plant_fmu):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", "--scenario", "scenario1",
           "--controller", "SIC+IFC", "--seed", "2", "--fmu", f"plant={native_plant_fmu}",
           "--fmu", f"controller={built_fmus['controller']}", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    import pandas as pd

    cli = pd.read_csv(out / "timeseries.csv")
    python = orchestrator.run("scenario1", "SIC+IFC", 2, fmus=built_fmus).timeseries
    assert np.abs(cli.to_numpy() - python.to_numpy()).max() <= 1e-9  # CSV text round trip
    assert "TableHumanPlantNative.fmu" in (out / "run.json").read_text()


def test_swapped_in_with_an_ssd(tmp_path, built_fmus, native_plant_fmu):
    shipped = Path(data_init).with_name("table_transport.ssd").read_text()
    ssd = tmp_path / "native.ssd"
    ssd.write_text(shipped.replace("resources/TableHumanPlant.fmu",
                                   "resources/TableHumanPlantNative.fmu"))
    fmu_dir = Path(native_plant_fmu).parent
    run = orchestrator.run("scenario1", "VIC", 1, system=ssd, fmu_dirs=[fmu_dir])
    assert run.fmus["plant"]["path"].endswith("TableHumanPlantNative.fmu")
    python = orchestrator.run("scenario1", "VIC", 1, fmus=built_fmus).timeseries
    assert np.abs(run.timeseries.to_numpy() - python.to_numpy()).max() <= TOL


def test_inline_waypoints_through_the_master(built_fmus, native_plant_fmu):
    inline = "[[0.5, 0], [3, 0.8], [6, 0.2]]"
    python = orchestrator.run(inline, "VIC", 0, fmus=built_fmus).timeseries
    native = orchestrator.run(inline, "VIC", 0,
                              fmus={**built_fmus, "plant": native_plant_fmu}).timeseries
    assert len(native) == 601
    assert np.abs(native.to_numpy() - python.to_numpy()).max() <= TOL


SCENARIO_FILE = """# a scenario of one's own, in the TOML scenario files are written in
name = "mine"   # its name
description = 'literal, with "quotes"'
waypoints = [
  [0.5, 0.0],      # start
  [3, 1_0.25e-1],
  [+6.0, -0.3],    # a trailing comma next
]
duration = 7.5
"""


def test_a_scenario_file_gives_the_python_plants_run_bit_for_bit(tmp_path, built_fmus,
                                                                 native_plant_fmu):
    """The master passes a scenario file's TOML text; the native plant reads it as the
    Python plant does (comments, a multi-line array, an integer, underscores, a '+')."""
    path = tmp_path / "mine.toml"
    path.write_text(SCENARIO_FILE)
    python = orchestrator.run(str(path), "VIC+IFC", 2, fmus=built_fmus)
    native = orchestrator.run(str(path), "VIC+IFC", 2,
                              fmus={**built_fmus, "plant": native_plant_fmu})
    assert len(native.timeseries) == 751  # the file's duration, 7.5 s
    assert np.array_equal(native.timeseries.to_numpy(), python.timeseries.to_numpy())
    assert native.metrics == python.metrics
    assert python.timeseries["plant.x_des"].iloc[-1] == -0.3


# -- the same behaviour as the Python plant, misuse included ----------------------------------

MISUSE = [
    ("negative seed", [("set", {"seed": -1}), ("init",), ("step", 0.0)],
     "plant parameter 'seed' must be an integer in [0, 2^31-1], got -1"),
    ("zero mass", [("set", {"M": 0.0}), ("init",), ("step", 0.0)],
     "plant parameter 'M' must be > 0, got 0.0"),
    ("NaN gain", [("set", {"Kp_h": NAN}), ("init",), ("step", 0.0)],
     "plant parameter 'Kp_h' must be finite, got nan"),
    ("long delay", [("set", {"human_delay": 1.5}), ("init",), ("step", 0.0)],
     "plant parameter 'human_delay' must be at most 1.0 s, got 1.5"),
    ("unknown scenario", [("set", {"scenario": "scenario9"}), ("init",), ("step", 0.0)],
     "unknown scenario 'scenario9'"),
    ("unsorted waypoints", [("set", {"scenario": "[[1, 0], [0.5, 1]]"}), ("init",),
                            ("step", 0.0)], "waypoint times must increase strictly"),
    ("boolean waypoint", [("set", {"scenario": "[[0, true], [1, 1]]"}), ("init",),
                          ("step", 0.0)], "waypoint 0"),
    ("bad JSON", [("set", {"scenario": "[[0, 0], [1, 1]"}), ("init",), ("step", 0.0)],
     "not valid JSON"),
    ("TOML text", [("set", {"scenario": SCENARIO_FILE}), ("init",), ("step", 0.0)], None),
    ("TOML unknown key", [("set", {"scenario": 'name = "a"\nspeed = 2\n'
                                               'waypoints = [[0.5, 0], [2, 1]]\n'}),
                          ("init",), ("step", 0.0)], "unknown key(s) 'speed'; allowed:"),
    ("TOML short duration", [("set", {"scenario": 'name = "a"\nduration = 1.5\n'
                                                  'waypoints = [[0.5, 0], [2, 1]]\n'}),
                             ("init",), ("step", 0.0)], "ends before the last waypoint"),
    ("TOML unsorted", [("set", {"scenario": 'name = "a"\nwaypoints = [[1, 0], [0.5, 1]]'}),
                       ("init",), ("step", 0.0)], "waypoint times must increase strictly"),
    ("TOML blank name", [("set", {"scenario": 'name = " "\nwaypoints = [[0.5, 0], [2, 1]]'}),
                         ("init",), ("step", 0.0)], "'name' must be a non-empty string"),
    ("TOML table", [("set", {"scenario": 'name = "a"\n[extra]\nwaypoints = [[0.5, 0]]'}),
                    ("init",), ("step", 0.0)], "scenario <inline TOML>"),
    ("infinite input", [("init",), ("step", 0.0), ("set", {"F_r": INF}), ("step", 0.01)],
     "plant input 'F_r' must be finite, got inf"),
    ("fixed after init", [("init",), ("set", {"M": 50.0}), ("step", 0.0)],
     "plant parameter 'M' is fixed after initialisation: got 50.0, keeps 44.0"),
    ("output set", [("init",), ("set", {"x": 1.0}), ("step", 0.0)],
     "plant output 'x' cannot be set (got 1.0)"),
    ("time gap", [("init",), ("step", 0.0), ("step", 0.05)],
     "communication point t = 0.05 s does not continue from 0.01 s"),
    ("diverging", [("set", {"M": 1e-300, "act_delay": 0.0, "act_tau": 0.0}), ("init",),
                   ("set", {"F_r": 1e308}), ("step", 0.0), ("step", 0.01)],
     "non-finite output after the step from t = 0.0 s"),
    ("fixed then repaired", [("init",), ("set", {"M": 50.0}), ("set", {"M": 44.0}),
                             ("step", 0.0)], None),
    ("refused then repaired", [("set", {"M": -1.0}), ("set", {"M": 2.0}), ("init",),
                               ("step", 0.0)], None),
    ("reset", [("set", {"F_r": NAN}), ("reset",), ("init",), ("step", 0.0)], None),
]


# where the C parser words its scenario messages differently (same refusal, same status)
OWN_WORDING = {"unknown scenario", "boolean waypoint", "bad JSON", "TOML blank name",
               "TOML table"}


def play(instance, script):
    """Statuses of a script of calls, and the outputs at the end."""
    statuses = []
    for op, *args in script:
        if op == "set":
            statuses.append(instance.set(**args[0]))
        elif op == "init":
            statuses.append(instance.initialize())
        elif op == "step":
            statuses.append(instance.step(args[0], 0.01))
        elif op == "reset":
            statuses.append(instance.call("reset"))
    return statuses, instance.get_outputs()


@pytest.mark.parametrize(("case", "script", "message"), MISUSE, ids=[c[0] for c in MISUSE])
def test_misuse_gives_the_python_plants_statuses_and_outputs(built_fmus, native_plant_fmu,
                                                             case, script, message):
    python, native = Instance(built_fmus["plant"], "py"), Instance(native_plant_fmu, "c")
    try:
        py_statuses, py_out = play(python, script)
        c_statuses, c_out = play(native, script)
        assert c_statuses == py_statuses
        assert c_out == py_out
        if case not in OWN_WORDING:
            assert native.errors() == python.errors()  # word for word
        if message is None:
            assert c_statuses[-1] == OK
        else:
            assert c_statuses[-1] == DISCARD
            assert any(message in m for m in native.errors()), native.errors()
            assert any(message in m for m in python.errors()), python.errors()
    finally:
        python.free()
        native.free()


def test_it_is_also_a_source_code_fmu_that_fmpy_compiles(tmp_path, native_plant_fmu):
    """sources/ + <SourceFiles>: a binary for another platform is one fmpy call away."""
    from fmpy import extract
    from fmpy.build import build_platform_binary

    need("cmake", why="fmpy's build_platform_binary runs cmake")
    unzipped = Path(extract(native_plant_fmu, str(tmp_path / "fmu")))
    (unzipped / "binaries" / "linux64" / "TableHumanPlantNative.so").unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(str(unzipped), str(tmp_path / "build"))
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for path in sorted(unzipped.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(unzipped).as_posix())
    native = Instance(str(rebuilt), "rebuilt")
    try:
        assert native.initialize(scenario="scenario2", seed=5) == OK
        python = TableHumanPlant(PlantParams(scenario="scenario2", seed=5))
        for k in range(300):
            native.set(F_r=10.0 * math.cos(0.1 * k))
            assert native.step(k * 0.01, 0.01) == OK
            python.step(k * 0.01, 0.01, 10.0 * math.cos(0.1 * k))
        assert np.abs(np.array(native.get(*OUTPUTS)) - np.array(python.outputs)).max() <= TOL
    finally:
        native.free()
