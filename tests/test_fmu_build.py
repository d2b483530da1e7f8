"""The built FMUs: contents, modelDescription.xml, and compliance (fmpy, fmutool)."""

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from controller_fmu.core import OUTPUT_UNITS as CONTROLLER_UNITS
from controller_fmu.core import PARAMETERS as CONTROLLER_PARAMETERS
from controller_fmu.slave import DEFAULT_STOP_TIME
from orchestrator.fmukit.build import FMUS, module_names, source_digest
from plant_fmu.core import OUTPUT_UNITS as PLANT_UNITS
from plant_fmu.core import PARAMETERS as PLANT_PARAMETERS
from plant_fmu.core import load_scenario

ROLES = {
    "controller": ("HapticController", "phri_haptic_controller", CONTROLLER_PARAMETERS,
                   CONTROLLER_UNITS, {"v_meas": "m/s", "F_r_meas": "N"}),
    "plant": ("TableHumanPlant", "phri_table_plant", PLANT_PARAMETERS, PLANT_UNITS,
              {"F_r": "N"}),
}
TYPES = {"bool": "Boolean", "seed": "Integer", "scenario": "String"}


@pytest.mark.parametrize("role", ROLES)
def test_fmu_file_layout(built_fmus, role):
    identifier, unique, *_ = ROLES[role]
    path = built_fmus[role]
    assert path.endswith(f"{identifier}.fmu")
    spec = next(spec for spec in FMUS if spec.role == role)
    digest = source_digest(spec.package)  # of the sources in this checkout
    slave, core, shell, units = module_names(spec, digest)
    assert slave == f"{unique}_slave_{digest}" and len(digest) == 16
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        assert zf.read("resources/slavemodule.txt").decode().strip() == slave
    assert f"binaries/linux64/{identifier}.so" in names
    assert f"resources/{slave}.py" in names
    assert f"resources/{shell}.py" in names
    assert f"resources/{units}.py" in names
    assert f"resources/{core}/__init__.py" in names
    # nothing inside can shadow the host's packages
    tops = {n.split("/")[1] for n in names if n.startswith("resources/") and n.count("/") > 1}
    assert tops & {"controller_fmu", "plant_fmu", "orchestrator"} == set()
    # no stray bytecode: __pycache__ holds exactly the checked pyc of each shipped source
    # (orchestrator/fmukit/bytecode.py; test_the_fmu_ships_checked_bytecode_... checks them)
    from orchestrator.fmukit.bytecode import pyc_member

    sources = {n for n in names if n.startswith("resources/") and n.endswith(".py")}
    assert {n for n in names if "__pycache__" in n} == {pyc_member(n) for n in sources}
    if role == "plant":
        assert f"resources/{core}/scenarios/scenario1.toml" in names


def test_the_digest_names_code_and_data(tmp_path, monkeypatch):
    """Another shipped scenario (data only) or another line of code: another digest."""
    import shutil

    import plant_fmu

    source = tmp_path / "plant_fmu_variant"
    shutil.copytree(Path(plant_fmu.__file__).parent, source,
                    ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.syspath_prepend(str(tmp_path))
    original = source_digest("plant_fmu")
    assert source_digest("plant_fmu_variant") == original  # same files, same digest
    scenarios = source / "core" / "scenarios"
    (scenarios / "scenario3.toml").write_text((scenarios / "scenario1.toml").read_text())
    with_data = source_digest("plant_fmu_variant")
    (source / "slave.py").write_text((source / "slave.py").read_text() + "\n# changed\n")
    with_code = source_digest("plant_fmu_variant")
    assert len({original, with_data, with_code}) == 3


@pytest.mark.parametrize("role", ROLES)
def test_fmpy_validate_reports_no_problem(built_fmus, role):
    assert validate_fmu(built_fmus[role]) == []


@pytest.mark.parametrize("role", ROLES)
def test_fmutool_check_reports_no_error(built_fmus, role):
    code = "from fmu_manipulation_toolbox.cli.fmutool import fmutool; fmutool()"
    proc = subprocess.run([sys.executable, "-c", code, "-input", built_fmus[role], "-check"],
                          capture_output=True, text=True, timeout=300)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output
    assert "ERROR" not in output
    assert "compliant with FMI-2.0" in output
    assert "No semantic error" in output


@pytest.mark.parametrize("role", ROLES)
def test_model_description(built_fmus, role):
    identifier, _, parameters, output_units, input_units = ROLES[role]
    md = read_model_description(built_fmus[role])
    assert md.fmiVersion == "2.0"
    assert md.modelName == identifier
    assert md.coSimulation.modelIdentifier == identifier
    assert md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate
    assert md.generationDateAndTime.endswith("Z")
    variables = {v.name: v for v in md.modelVariables}
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
        else:
            assert v.variability in ("fixed", "discrete"), v.name
    # parameters: exactly the core's table, with its defaults, units and descriptions
    params = {n: v for n, v in variables.items() if v.causality == "parameter"}
    assert set(params) == set(parameters)
    for name, (default, unit, rule, description) in parameters.items():
        var = params[name]
        assert var.type == TYPES.get(rule, "Real"), name
        assert var.variability == "fixed"
        assert var.description == description
        if var.type == "Real":
            assert var.unit == (unit or "1")
            assert float(var.start) == default
        elif var.type == "Boolean":
            assert var.start in ("false", "true") and (var.start == "true") == default
        else:
            assert str(var.start) == str(default)
    inputs = {n: v.unit for n, v in variables.items() if v.causality == "input"}
    assert inputs == input_units
    outputs = {n: v.unit for n, v in variables.items() if v.causality == "output"}
    assert outputs == output_units
    # ModelStructure: every output, no direct feedthrough, all initial unknowns
    assert [u.variable.name for u in md.outputs] == list(output_units)
    assert all(u.dependencies == [] for u in md.outputs)
    assert [u.variable.name for u in md.initialUnknowns] == list(output_units)
    de = md.defaultExperiment
    assert float(de.startTime) == 0.0
    assert float(de.stepSize) == 0.01
    assert float(de.stopTime) == load_scenario("scenario1").duration == DEFAULT_STOP_TIME


def test_unit_definitions_carry_si_exponents(built_fmus):
    with zipfile.ZipFile(built_fmus["controller"]) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    base = {u.get("name"): u.find("BaseUnit").attrib for u in root.iter("Unit")}
    assert base["N"] == {"kg": "1", "m": "1", "s": "-2"}
    assert base["N.s/m"] == {"kg": "1", "s": "-1"}
    assert base["m/(s.N)"] == {"kg": "-1", "s": "1"}
    assert base["1"] == {}


def test_build_cli_writes_both_fmus(tmp_path, _built_all):
    """... and writes the very bytes of the session's build (another process, another
    directory, another time): the build is reproducible (orchestrator/fmukit/reproducible.py)."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "build", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    from orchestrator.engine.steploop import find_compiler
    from orchestrator.fmukit.shim import platform_supported

    native = platform_supported() and find_compiler()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "HapticController.fmu", "HapticController2D.fmu",
        *(["HapticControllerNative.fmu", "HapticControllerNative3.fmu"] if native else []),
        "TableHumanPlant.fmu", "TableHumanPlant2D.fmu",
        *(["TableHumanPlantNative.fmu", "TableHumanPlantNative3.fmu"] if native else [])]
    assert validate_fmu(str(tmp_path / "HapticController.fmu")) == []
    n = 8 if native else 4  # the 1D and planar FMUs, the native twins and their FMI 3.0 ones
    assert f"build: {n}/{n} FMUs (100 %)" in proc.stderr  # its progress, off a terminal
    assert len(_built_all) == len(list(tmp_path.iterdir()))
    for path in _built_all.values():
        name = Path(path).name
        # the members that differ, not the archives' bytes (pytest's diff of two FMUs'
        # bytes takes half an hour)
        differ = _members_that_differ(tmp_path / name, Path(path))
        assert differ == [], f"{name}: two builds of one checkout differ in {differ}"
        same = (tmp_path / name).read_bytes() == Path(path).read_bytes()
        assert same, f"{name}: two builds of one checkout differ in their zip headers"


def _members_that_differ(a, b):
    with zipfile.ZipFile(a) as za, zipfile.ZipFile(b) as zb:
        names = sorted(set(za.namelist()) | set(zb.namelist()))
        return [n for n in names if n not in za.namelist() or n not in zb.namelist()
                or za.read(n) != zb.read(n)]


def test_build_leaves_this_process_as_it_was(tmp_path):
    """pythonfmu's builder imports the staged slave; build_fmus must undo that."""
    from orchestrator.fmukit.build import build_fmus

    path_before = list(sys.path)
    modules_before = set(sys.modules)
    build_fmus(tmp_path)
    assert sys.path == path_before
    assert {m for m in set(sys.modules) - modules_before if m.startswith("phri_")} == set()


BUILD_AFTER_FMU = """
import os, sys, zipfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from orchestrator.fmukit.build import build_fmus
fmu, out, shadow = sys.argv[1], sys.argv[2], sys.argv[3] == "shadow"
md = read_model_description(fmu)
unzipped = extract(fmu, os.path.join(out, "unzipped"))
if shadow:  # what a plain pythonfmu FMU leaves: its resources/ first on sys.path
    sys.path.insert(0, os.path.join(unzipped, "resources"))
else:
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    slave.instantiate()
try:
    paths = build_fmus(out)
except Exception as exc:
    print(type(exc).__name__, exc)
else:
    with zipfile.ZipFile(paths["plant"]) as archive:
        print("built", sum(n.startswith("binaries/linux64/") for n in archive.namelist()))
"""


def test_build_after_loading_an_fmu_in_the_same_process(built_fmus, tmp_path):
    """Our FMU leaves pythonfmu alone (own copy, resources/ last), so a build works after it."""
    proc = subprocess.run([sys.executable, "-c", BUILD_AFTER_FMU, built_fmus["plant"],
                           str(tmp_path / "out"), "load"], capture_output=True, text=True,
                          timeout=120)
    assert proc.stdout.strip().splitlines()[-1:] == ["built 2"], (proc.stdout, proc.stderr)


def test_build_refuses_to_write_fmus_without_binaries(built_fmus, tmp_path):
    """After a resources/ shadowed pythonfmu, build stops instead of writing a broken FMU."""
    proc = subprocess.run([sys.executable, "-c", BUILD_AFTER_FMU, built_fmus["plant"],
                           str(tmp_path / "out"), "shadow"], capture_output=True, text=True,
                          timeout=120)
    assert "FMUError" in proc.stdout and "was built without binaries" in proc.stdout, (
        proc.stdout, proc.stderr)


@pytest.mark.parametrize("role", ["plant", "controller"])
def test_the_fmu_ships_checked_bytecode_the_import_system_uses(built_fmus, role, tmp_path,
                                                               monkeypatch):
    """Each resources/**/*.py has its checked hash-based pyc (PEP 552) beside it, and an
    import from a fresh extraction reads it instead of compiling the source."""
    import importlib.machinery
    import importlib.util

    from orchestrator.fmukit.bytecode import pyc_member

    with zipfile.ZipFile(built_fmus[role]) as zf:
        names = set(zf.namelist())
        sources = sorted(n for n in names if n.startswith("resources/") and n.endswith(".py"))
        assert len(sources) > 10
        for name in sources:
            pyc = zf.read(pyc_member(name))
            assert int.from_bytes(pyc[4:8], "little") == 0b11  # hash-based, checked
            assert pyc[8:16] == importlib.util.source_hash(zf.read(name))
        zf.extractall(tmp_path)
    slave = next(n for n in sources if "_slave_" in n)
    loader = importlib.machinery.SourceFileLoader("probe", str(tmp_path / slave))

    def no_compiling(*args, **kwargs):
        raise AssertionError("compiled from source: the shipped pyc was not used")

    monkeypatch.setattr(loader, "source_to_code", no_compiling)
    assert loader.get_code("probe") is not None
    # a source that no longer matches its pyc is compiled again (the pyc is checked)
    (tmp_path / slave).write_text((tmp_path / slave).read_text() + "\n# changed\n")
    with pytest.raises(AssertionError, match="compiled from source"):
        loader.get_code("probe")
