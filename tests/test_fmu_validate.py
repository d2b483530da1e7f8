"""``phri-cosim validate`` on our FMUs and on third-party ones."""

import json
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest

RAW_SLAVE = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real


    class {name}(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u = 1.0
            self.y = 0.0
            self.register_variable(Real("u", causality=Fmi2Causality.input))
            self.register_variable(Real("y", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            {body}
            return True
''')


def validate(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", *args],
                          capture_output=True, text=True, timeout=600)


def raw_pythonfmu_fmu(tmp_path, name, body):
    """A third-party-like FMU: plain pythonfmu, no InitialUnknowns, no units."""
    script = tmp_path / f"{name.lower()}_third_party.py"
    script.write_text(RAW_SLAVE.format(name=name, body=body))
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script),
                           "-d", str(tmp_path)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    return str(tmp_path / f"{name}.fmu")


def test_validate_passes_our_fmus_as_a_table(built_fmus):
    proc = validate(built_fmus["plant"], built_fmus["controller"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[-1] == "8 passed, 0 failed"
    # progress on stderr (plain lines off a terminal), the table alone on stdout
    assert "validate: 2/2 files (100 %)" in proc.stderr and "0 failed" in proc.stderr
    assert not any(line.startswith("validate:") for line in lines)
    for fmu in ("TableHumanPlant.fmu", "HapticController.fmu"):
        for check in ("fmpy-validate", "fmutool-check", "runtime-smoke", "fmi2-rules"):
            assert any(line.startswith(fmu) and check in line and "PASS" in line
                       for line in lines), (fmu, check)


def test_validate_json_and_junit(built_fmus):
    proc = validate(built_fmus["controller"], "--format", "json")
    assert proc.returncode == 0
    report = json.loads(proc.stdout)
    assert report["passed"] is True
    smoke = [r for r in report["results"] if r["check"] == "runtime-smoke"][0]
    assert "fmi2GetFMUstate/fmi2SetFMUstate: re-steps bit-identical" in smoke["details"]
    proc = validate(built_fmus["controller"], "--format", "junit")
    assert proc.returncode == 0
    suites = ET.fromstring(proc.stdout)
    suite = suites.find("testsuite")
    assert suite.get("name") == "HapticController.fmu"
    assert (suite.get("tests"), suite.get("failures")) == ("4", "0")


def test_validate_fails_a_third_party_fmu_with_problems(tmp_path):
    path = raw_pythonfmu_fmu(tmp_path, "PlainThirdParty", "self.y = 2.0 * self.u")
    proc = validate(path, "--format", "json")
    assert proc.returncode == 1
    results = {r["check"]: r for r in json.loads(proc.stdout)["results"]}
    assert results["fmpy-validate"]["passed"] is False
    assert any("InitialUnknowns" in d for d in results["fmpy-validate"]["details"])
    assert results["runtime-smoke"]["passed"] is True  # it runs fine, it is only not compliant


def test_validate_survives_an_fmu_that_crashes_its_host(tmp_path):
    path = raw_pythonfmu_fmu(tmp_path, "CrashingThirdParty",
                             "import ctypes; ctypes.string_at(0)  # segmentation fault")
    proc = validate(path, "--format", "junit")
    assert proc.returncode == 1
    case = [c for c in ET.fromstring(proc.stdout).iter("testcase")
            if c.get("name") == "runtime-smoke"][0]
    assert "the smoke-test process died" in case.find("failure").get("message")


@pytest.mark.parametrize("fmt", ["table", "json", "junit"])
def test_validate_missing_file_fails(tmp_path, fmt):
    """A path that does not exist is a usage error (exit 2, as in every verb), not a check
    that failed (exit 1): no report, the message names the path."""
    proc = validate(str(tmp_path / "nothing.fmu"), "--format", fmt)
    assert proc.returncode == 2
    assert "no such file" in proc.stderr and "nothing.fmu" in proc.stderr
    assert proc.stdout == ""
