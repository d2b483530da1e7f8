"""``phri-cosim validate SYSTEM.ssp|.ssd``: schema, archive, every FMU, connections and
bindings, in the table/json/junit formats and exit codes of ``validate FMU``, each
problem naming the element."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import master_fmus as mf
import pytest

from orchestrator.engine.validate.reports import format_junit, format_table
from orchestrator.engine.validate.system import validate_system
from orchestrator.study import api

CLI = [sys.executable, "-m", "orchestrator.cli"]
PLANT_CONNECTORS = [("F_r", "input", "Real", "N"), ("v_meas", "output", "Real", "m/s"),
                    ("F_r_meas", "output", "Real", "N")]
CONTROLLER_CONNECTORS = [("v_meas", "input", "Real", "m/s"), ("F_r_meas", "input", "Real", "N"),
                         ("F_r_cmd", "output", "Real", "N")]
LOOP = [("plant.v_meas", "controller.v_meas"), ("plant.F_r_meas", "controller.F_r_meas"),
        ("controller.F_r_cmd", "plant.F_r")]


def by_check(results):
    return {(Path(r.fmu).name, r.check): r for r in results}


def table_ssd(tmp_path, built_fmus, connections=LOOP, bindings=None, connectors=None,
              name="system.ssd"):
    return mf.write_ssd(tmp_path, name=name,
                        components={"plant": built_fmus["plant"],
                                    "controller": built_fmus["controller"]},
                        connections=connections, bindings=bindings, stop=1.0, step=0.01,
                        connectors=connectors or {"plant": PLANT_CONNECTORS,
                                                  "controller": CONTROLLER_CONNECTORS})


def test_an_exported_ssp_passes_every_check(tmp_path, built_fmus):
    ssp = tmp_path / "system.ssp"
    api.export_configured(api.configure("scenario1", "VIC", 1, fmus=built_fmus), ssp, ssv=True)
    proc = subprocess.run([*CLI, "validate", str(ssp), "--format", "json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads(proc.stdout)
    assert report["passed"]
    checks = {(Path(r["fmu"]).name, r["check"]) for r in report["results"]}
    for check in ("ssp-archive", "ssp-schema", "ssp-read", "components", "connectors",
                  "connections", "bindings"):
        assert ("system.ssp", check) in checks
    for comp in ("plant", "controller"):
        for check in ("fmpy-validate", "fmutool-check", "runtime-smoke"):
            assert (f"system.ssp[{comp}]", check) in checks
    schema = next(r for r in report["results"] if r["check"] == "ssp-schema")
    assert "resources/plant.ssv" in schema["details"][0]  # the .ssv files are checked too


def test_a_misspelt_connector_fails_naming_the_connection(tmp_path, built_fmus):
    wrong = [("plant.v_meas", "controller.v_mes"), *LOOP[1:]]
    ssd = table_ssd(tmp_path, built_fmus, connections=wrong)
    proc = subprocess.run([*CLI, "validate", str(ssd)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 1, proc.stdout
    failed = [r for r in validate_system(ssd, fmu_checks=False) if not r.passed]
    assert [r.check for r in failed] == ["connections"]
    detail = failed[0].details[1]
    assert detail.startswith("plant.v_meas -> controller.v_mes: ")
    assert "HapticController.fmu has no variable 'v_mes'; did you mean v_meas" in detail
    assert "plant.v_meas -> controller.v_mes" in proc.stdout  # the table names it too


@pytest.mark.parametrize(("connections", "connectors", "check", "expected"), [
    ([("controller.v_meas", "plant.F_r"), *LOOP[:2]], None, "connections",
     "controller.v_meas -> plant.F_r: controller.v_meas is input, not an output"),
    (LOOP, {"plant": [("F_r", "input", "Real", "m")] + PLANT_CONNECTORS[1:],
            "controller": CONTROLLER_CONNECTORS}, "connectors",
     "plant.F_r: unit m but the FMU variable has N (unit m is not the dimension of N)"),
    (LOOP, {"plant": [("F_r", "input", "Integer", None)] + PLANT_CONNECTORS[1:],
            "controller": CONTROLLER_CONNECTORS}, "connectors",
     "plant.F_r: type Integer but the FMU variable is Real"),
    (LOOP, {"plant": [("x", "input", "Real", "m")] + PLANT_CONNECTORS,
            "controller": CONTROLLER_CONNECTORS}, "connectors",
     "plant.x: kind input but the FMU variable is output"),
])
def test_causality_type_and_unit_problems_name_the_element(tmp_path, built_fmus, connections,
                                                          connectors, check, expected):
    ssd = table_ssd(tmp_path, built_fmus, connections=connections, connectors=connectors)
    results = validate_system(ssd, fmu_checks=False)
    failed = {r.check: r for r in results if not r.passed}
    assert list(failed) == [check], format_table(results)
    assert any(d.startswith(expected) for d in failed[check].details[1:]), failed[check].details


def test_bindings_are_checked_against_the_fmus_variables(tmp_path, built_fmus):
    ssd = table_ssd(tmp_path, built_fmus, bindings={
        "controller": {"b00": ("Real", 25.0), "b0": ("Real", 25.0)},
        "plant": {"seed": ("Boolean", "true")}})
    results = validate_system(ssd, fmu_checks=False)
    failed = {r.check: r for r in results if not r.passed}
    assert list(failed) == ["bindings"], format_table(results)
    details = failed["bindings"].details
    assert any(d.startswith("controller.b00: HapticController.fmu has no variable 'b00'; did "
                            "you mean b0") for d in details), details
    assert any(d.startswith("plant.seed: ") and "needs an integer" in d for d in details), details


def test_schema_problems_name_the_line(tmp_path, built_fmus):
    ssd = table_ssd(tmp_path, built_fmus)
    text = ssd.read_text().replace('kind="output"', 'kind="outptu"', 1)
    ssd.write_text(text)
    results = by_check(validate_system(ssd, fmu_checks=False))
    schema = results[("system.ssd", "ssp-schema")]
    assert not schema.passed
    assert any("outptu" in d and "line" in d for d in schema.details[1:]), schema.details
    read = results[("system.ssd", "ssp-read")]  # our reader names the connector too
    assert not read.passed and "connector 'v_meas' has kind 'outptu'" in read.details[0]


def test_a_hostile_archive_is_refused_before_anything_is_read(tmp_path):
    ssp = tmp_path / "evil.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", "<x/>")
        zf.writestr("../escape.txt", "outside")
    results = validate_system(ssp)
    assert [(r.check, r.passed) for r in results] == [("ssp-archive", False)]
    assert "refusing to extract member '../escape.txt'" in results[0].details[0]
    assert not (tmp_path.parent / "escape.txt").exists()
    junit = ET.fromstring(format_junit(results))
    case = junit.find("testsuite/testcase")
    assert case.get("name") == "ssp-archive" and case.find("failure") is not None


def test_an_archive_without_an_ssd_and_a_missing_file(tmp_path):
    ssp = tmp_path / "empty.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("resources/readme.txt", "no system here")
    (result,) = validate_system(ssp)
    assert not result.passed and "holds no SystemStructure.ssd at its root" in result.details[0]
    proc = subprocess.run([*CLI, "validate", str(tmp_path / "missing.ssp"), "--format", "junit"],
                          capture_output=True, text=True, timeout=120)
    # a missing path is a usage error (exit 2), named on stderr, not a failed check (exit 1)
    assert proc.returncode == 2
    assert "no such file" in proc.stderr and "missing.ssp" in proc.stderr
    # the library still reports it as a failed check, for a caller that lists results
    (missing,) = validate_system(tmp_path / "missing.ssp")
    assert not missing.passed and "no such file" in missing.details[0]
