"""``phri-cosim validate`` on FMUs with other exporters' habits (tests/foreign_fmus.py):
no false alarm where the only "defect" is one FMI 2.0 allows, the false negative of the
variability default caught, and each defect reported once, by the check it belongs to."""

import json

import foreign_fmus as ff
import pytest
from tools import needs_compiler

from orchestrator import cli
from orchestrator.engine.validate import fmi2_rules, validate_fmu
from orchestrator.engine.validate.fmi2_model import parse_model_description
from orchestrator.engine.validate.fmi2_rules_structure import check_binaries

pytestmark = needs_compiler  # the FMUs are compiled from C


@pytest.fixture(scope="module")
def verdicts():
    """{variant: {check: CheckResult}} of a full validate of every counter variant."""
    return {v: {r.check: r for r in validate_fmu(str(ff.counter_fmu(v)))}
            for v in ff.VARIANTS}


@pytest.mark.parametrize("variant", ["clean", "source_files", "alias_no_unit"])
def test_exporter_habits_fmi2_allows_pass_every_check(verdicts, variant):
    results = verdicts[variant]
    assert set(results) == {"fmpy-validate", "fmutool-check", "runtime-smoke", "fmi2-rules"}
    failed = {c: r.details for c, r in results.items() if not r.passed or r.skipped}
    assert not failed


def test_source_files_beside_a_complete_binary_are_a_warning(verdicts, capsys):
    details = verdicts["source_files"]["fmi2-rules"].details
    assert details[0].endswith("0 violations, 2 warning(s)")
    warnings = [d for d in details if d.startswith("warning: ")]
    assert [w.split(":")[1].strip() for w in warnings] == [
        "CoSimulation/SourceFiles/File counter.c", "CoSimulation/SourceFiles/File rt_main.c"]
    assert all("the FMU runs from binaries/linux64/counter.so" in w for w in warnings)
    # the table shows the warning of a passed check, and the exit code is 0
    code = cli.main(["validate", str(ff.counter_fmu("source_files")), "--check", "fmi2-rules"])
    out = capsys.readouterr().out
    assert code == 0
    assert "- warning: CoSimulation/SourceFiles/File counter.c" in out


def test_listed_sources_still_fail_without_a_complete_binary():
    model = parse_model_description(ff.counter_xml("source_files"))
    model.members = ["modelDescription.xml"]  # neither sources nor binaries
    findings = check_binaries(model)
    assert [(f.subject, f.warning) for f in findings] == [
        ("CoSimulation/SourceFiles/File counter.c", False),
        ("CoSimulation/SourceFiles/File rt_main.c", False)]
    # a binary that exports nothing: it fails, and so do the absent sources
    model.members = ["modelDescription.xml", "binaries/linux64/counter.so"]
    model.archive = lambda member: b"\x7fELF nothing exported"
    findings = check_binaries(model)
    assert [f.warning for f in findings] == [False, False, False]
    assert findings[0].subject == "binaries/linux64/counter.so"
    assert "does not export" in findings[0].message


def _alias_findings(xml):
    return [f for f in fmi2_rules.check_model(parse_model_description(xml))
            if f.rule == "fmi2-alias"]


def test_a_missing_unit_is_no_alias_conflict_but_two_units_are():
    assert _alias_findings(ff.counter_xml("alias_no_unit")) == []
    # F in m, force.f in N: one value, two declared units, still flagged
    xml = ff.counter_xml("clean").replace('<ScalarVariable name="F" valueReference="2" '
                                          'causality="output" variability="continuous" '
                                          'initial="calculated"><Real unit="N"/>',
                                          '<ScalarVariable name="F" valueReference="2" '
                                          'causality="output" variability="continuous" '
                                          'initial="calculated"><Real unit="m"/>')
    assert xml != ff.counter_xml("clean")
    (finding,) = _alias_findings(xml)
    assert "F: m, force.f: N" in finding.message


def test_an_integer_output_without_variability_is_flagged_like_fmpy_and_fmutool(verdicts):
    results = verdicts["integer_no_variability"]
    rules = results["fmi2-rules"]
    assert (rules.passed, rules.rules) == (False, ["fmi2-continuous-real"])
    assert any(d.startswith('count: a Integer variable has variability="continuous" (no '
                            "variability attribute: the schema's default is continuous)")
               for d in rules.details)
    # the other two checkers say the same
    assert not results["fmpy-validate"].passed
    assert any('"count"' in d for d in results["fmpy-validate"].details)
    assert not results["fmutool-check"].passed
    assert any("'count'" in d for d in results["fmutool-check"].details)
    # the FMU runs: the smoke test does not report the XML's defect a fourth time
    assert results["runtime-smoke"].passed, results["runtime-smoke"].details


def test_the_smoke_test_says_outputs_differ_after_reset(verdicts):
    smoke = verdicts["reset_leaks"]["runtime-smoke"]
    assert not smoke.passed
    (problem,) = [d for d in smoke.details if "fmi2Reset" in d and "differ" in d
                  and d.startswith("outputs")]
    # x = sum of u h over 10 steps of 0.1 s with u = 1: 1.0; after the leaky reset the
    # first step continues from there
    head = "outputs differ after fmi2Reset: the same 10 steps from the same start gave x = "
    assert problem.startswith(head)
    value, tail = problem[len(head):].split(" ", 1)
    assert float(value) == pytest.approx(1.1, abs=1e-12)
    assert tail == "instead of 0.1 after step 1"
    # every other check passes this FMU: only the smoke test's run can see it
    others = verdicts["reset_leaks"]
    assert all(others[c].passed for c in ("fmpy-validate", "fmutool-check", "fmi2-rules"))
    clean = verdicts["clean"]["runtime-smoke"]
    assert "fmi2Reset, re-initialised: the same outputs" in clean.details


def test_the_integer_only_fmu_refuses_fmi2getreal_even_for_nothing(tmp_path):
    """The test of the tests: the integer_only counter's fmi2GetReal is fmi2Error also for
    no value references (the habit of the Reference FMUs' early Stair, which has no Real
    variable); its Integer and Boolean getters answer."""
    import fmpy
    from fmpy.fmi2 import FMU2Slave

    path = ff.counter_fmu("integer_only")
    md = fmpy.read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path), str(tmp_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(Exception, match="fmi2GetReal"):
        fmu.getReal([])
    assert fmu.getInteger([1, 2]) == [0, 0] and fmu.getBoolean([1]) == [False]
    fmu.terminate()
    fmu.freeInstance()


def test_an_fmu_without_real_outputs_is_not_asked_for_reals(verdicts):
    """No master asks an FMU without Real outputs for Reals (fmpy.simulate_fmu does not),
    and neither does the smoke test: the integer_only counter passes every check, its
    Integer and Boolean outputs read through their own getters (before: fmi2GetReal with
    no value references on every step, a runtime-smoke failure of a sound FMU)."""
    results = verdicts["integer_only"]
    failed = {c: r.details for c, r in results.items() if not r.passed or r.skipped}
    assert not failed
    assert "10 steps of h = 0.1 s, 0 Real outputs, 3 Integer and Boolean outputs" in \
        results["runtime-smoke"].details


def test_the_smoke_test_sees_an_integer_output_differ_after_reset(verdicts):
    """The leaky fmi2Reset keeps count: after it the first step gives 11, not 1. The smoke
    test compares the Integer and Boolean outputs too (before: the Real ones only)."""
    smoke = verdicts["integer_only_leaks"]["runtime-smoke"]
    assert not smoke.passed
    (problem,) = [d for d in smoke.details if d.startswith("outputs differ after fmi2Reset")]
    assert problem == ("outputs differ after fmi2Reset: the same 10 steps from the same "
                       "start gave count = 11.0 instead of 1.0 after step 1")
    others = verdicts["integer_only_leaks"]
    assert all(others[c].passed for c in ("fmpy-validate", "fmutool-check", "fmi2-rules"))


def test_validate_json_of_the_reset_defect(capsys):
    code = cli.main(["validate", str(ff.counter_fmu("reset_leaks")), "--check",
                     "runtime-smoke", "--format", "json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 1
    (result,) = report["results"]
    assert result["details"][1].startswith("outputs differ after fmi2Reset")


def test_the_rules_table_of_docs_ci_md_is_the_code():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "ci.md").read_text()
    block = text.split("<!-- fmi2-rules-list: phri-cosim validate --rules -->\n")[1]
    block = block.split("\n<!-- end fmi2-rules-list -->")[0]
    rows = [line for line in block.splitlines()[2:]]
    assert rows == [f"| `{r.id}` | {r.section} | {r.title} |" for r in fmi2_rules.RULES]
