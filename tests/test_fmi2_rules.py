"""The static FMI 2.0 rules (``validate``'s ``fmi2-rules`` check) on their corpus.

Each defective copy of our real FMUs (tests/fmi2_corpus.py) is flagged by exactly the
rule it breaks, and ``phri-cosim validate`` exits 1 on it; the good FMUs (ours and
one built here from C with a richer modelDescription) are flagged by none.
"""

import itertools
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import fmi2_corpus
import pytest
from tools import need, needs_compiler

from orchestrator import cli
from orchestrator.engine.validate import fmi2_rules
from orchestrator.engine.validate.fmi2_model import parse_model_description

DOC = Path(__file__).resolve().parent.parent / "docs" / "ci.md"
NEEDS_CC = needs_compiler


@pytest.fixture(scope="session")
def defects(built_fmus, tmp_path_factory):
    return fmi2_corpus.make_defects(built_fmus, tmp_path_factory.mktemp("fmi2_defects"))


@pytest.fixture(scope="session")
def rich_fmu(tmp_path_factory):
    need("cc", why="the RichGain FMU is compiled from C")
    return fmi2_corpus.make_good(tmp_path_factory.mktemp("fmi2_good"))["RichGain"]


def test_every_rule_has_a_defect_in_the_corpus():
    assert {d.rule for d in fmi2_corpus.DEFECTS} == set(fmi2_rules.RULES_BY_ID)


@pytest.mark.parametrize("defect", fmi2_corpus.DEFECTS, ids=lambda d: d.name)
def test_defect_is_flagged_by_exactly_its_rule(defects, defect):
    report = fmi2_rules.check_fmu(str(defects[defect.name]))
    assert report.status == "failed"
    assert report.rule_ids == [defect.rule], [fmi2_rules.format_finding(f)
                                              for f in report.findings]
    rule = fmi2_rules.RULES_BY_ID[defect.rule]
    for finding in report.findings:
        line = fmi2_rules.format_finding(finding)
        assert f"[{rule.id}, FMI 2.0 section {rule.section}; fix: {rule.fix}]" in line
        assert line.startswith(finding.subject + ": ")


def test_messages_name_the_variable():
    # two of the defects, read from the messages themselves
    model = parse_model_description(fmi2_corpus.RICH_XML.replace(
        '<Real start="0.7" min="0.5" max="1"/>', '<Real start="0.2" min="0.5" max="1"/>'))
    (finding,) = [f for f in fmi2_rules.check_model(model) if f.rule != "fmi2-binaries"]
    assert fmi2_rules.format_finding(finding).startswith(
        "e: start=0.2 is below min=0.5 [fmi2-start-range, FMI 2.0 section 2.2.7; fix: ")


@pytest.mark.parametrize("defect", fmi2_corpus.DEFECTS, ids=lambda d: d.name)
def test_validate_exits_1_on_the_defect(defects, defect, capsys):
    code = cli.main(["validate", str(defects[defect.name]), "--check", "fmi2-rules",
                     "--format", "json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 1
    (result,) = report["results"]
    assert (result["check"], result["passed"], result["rules"]) == (
        "fmi2-rules", False, [defect.rule])


def test_full_validate_exits_1_where_only_our_rules_see_the_defect(defects):
    """The issue's two defects every other checker passes: all four checks run."""
    paths = [str(defects[n]) for n in ("output_aliases_input", "start_outside_range")]
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", *paths,
                           "--format", "junit"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr
    suites = ET.fromstring(proc.stdout)
    for suite, rule in zip(suites.iter("testsuite"), ("fmi2-alias", "fmi2-start-range"),
                           strict=True):
        cases = {c.get("name"): c for c in suite.iter("testcase")}
        assert set(cases) == {"fmpy-validate", "fmutool-check", "runtime-smoke", "fmi2-rules"}
        assert all(cases[c].find("failure") is None
                   for c in ("fmpy-validate", "fmutool-check", "runtime-smoke"))
        failure = cases["fmi2-rules"].find("failure")
        assert failure.get("type") == rule
        assert f"[{rule}, FMI 2.0 section 2.2.7" in failure.text


def test_good_fmus_are_flagged_by_no_rule(built_fmus, native_plant_fmu):
    for path in (built_fmus["controller"], built_fmus["plant"], native_plant_fmu):
        report = fmi2_rules.check_fmu(path)
        assert (report.status, report.findings) == ("passed", []), path


@NEEDS_CC
def test_rich_c_fmu_is_flagged_by_no_rule(rich_fmu):
    report = fmi2_rules.check_fmu(str(rich_fmu))
    assert report.findings == []
    assert report.status == "passed"


@pytest.mark.parametrize("edit, note", [
    (lambda r: r.set("fmiVersion", "3.0"), "FMI 3.0: not checked by these rules"),
    (lambda r: setattr(r.find("CoSimulation"), "tag", "ModelExchange"),
     "Model Exchange-only FMU: not checked by these rules"),
])
def test_fmi3_and_model_exchange_only_are_not_checked_not_passed(built_fmus, tmp_path, edit,
                                                                 note, capsys):
    path = fmi2_corpus.edited_copy(built_fmus["controller"], tmp_path / "other.fmu", edit)
    report = fmi2_rules.check_fmu(str(path))
    assert (report.status, report.findings) == ("not-checked", [])
    assert report.note.startswith(note)
    assert cli.main(["validate", str(path), "--check", "fmi2-rules"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "  SKIP  " in lines[1] and note in lines[1]
    assert lines[-1] == "0 passed, 0 failed, 1 skipped"
    assert cli.main(["validate", str(path), "--check", "fmi2-rules", "--format", "junit"]) == 0
    case = ET.fromstring(capsys.readouterr().out).find("testsuite/testcase")
    assert case.find("skipped").get("message").startswith(note)


def test_rules_lists_every_rule(capsys):
    assert cli.main(["validate", "--rules"]) == 0
    out = capsys.readouterr().out
    for r in fmi2_rules.RULES:
        assert re.search(rf"^{re.escape(r.id)} +§{re.escape(r.section)} +{re.escape(r.title)}$",
                         out, re.M), r.id
    assert out.splitlines()[-1] == f"{len(fmi2_rules.RULES)} rules"


def test_validate_without_fmus_or_with_an_unknown_check_is_a_usage_error(built_fmus, capsys):
    assert cli.main(["validate"]) == 2
    assert cli.main(["validate", built_fmus["controller"], "--check", "nope"]) == 2
    assert "no such check" in capsys.readouterr().err


# -- the 2.2.7 table, every cell ----------------------------------------------------------

# The standard's table: the causality x variability cells it allows and, for each, the
# values of initial it allows ('' = no initial attribute), the first being the default.
ALLOWED = {
    ("parameter", "fixed"): ("exact",), ("parameter", "tunable"): ("exact",),
    ("calculatedParameter", "fixed"): ("calculated", "approx"),
    ("calculatedParameter", "tunable"): ("calculated", "approx"),
    ("input", "discrete"): ("",), ("input", "continuous"): ("",),
    ("output", "constant"): ("exact",),
    ("output", "discrete"): ("calculated", "exact", "approx"),
    ("output", "continuous"): ("calculated", "exact", "approx"),
    ("local", "constant"): ("exact",),
    ("local", "fixed"): ("calculated", "approx"), ("local", "tunable"): ("calculated", "approx"),
    ("local", "discrete"): ("calculated", "exact", "approx"),
    ("local", "continuous"): ("calculated", "exact", "approx"),
    ("independent", "continuous"): ("",),
}
CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local", "independent")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
INITIALS = ("", "exact", "approx", "calculated")


def one_variable(causality, variability, initial, start):
    """A modelDescription with one Real variable (listed where ModelStructure wants it)."""
    attrs = f'causality="{causality}" variability="{variability}"'
    if initial:
        attrs += f' initial="{initial}"'
    start_attr = ' start="1"' if start else ""
    outputs = '<Outputs><Unknown index="1"/></Outputs>' if causality == "output" else ""
    allowed = ALLOWED.get((causality, variability))
    effective = (initial or allowed[0]) if allowed else None  # a cell not allowed has none
    unknown = (causality == "output" and effective in ("approx", "calculated")
               or causality == "calculatedParameter")
    initial_unknowns = ('<InitialUnknowns><Unknown index="1"/></InitialUnknowns>'
                        if unknown else "")
    return parse_model_description(f'''<fmiModelDescription fmiVersion="2.0" modelName="m"
        guid="g"><CoSimulation modelIdentifier="m"/><ModelVariables>
        <ScalarVariable name="x" valueReference="0" {attrs}><Real{start_attr}/></ScalarVariable>
        </ModelVariables><ModelStructure>{outputs}{initial_unknowns}</ModelStructure>
        </fmiModelDescription>''')


def variable_rules(model):
    return {f.rule for f in fmi2_rules.check_model(model)} - {"fmi2-binaries"}


@pytest.mark.parametrize("causality, variability",
                         list(itertools.product(CAUSALITIES, VARIABILITIES)))
def test_every_cell_of_the_causality_variability_initial_table(causality, variability):
    allowed = ALLOWED.get((causality, variability))
    for initial in INITIALS:
        for start in (False, True):
            rules = variable_rules(one_variable(causality, variability, initial, start))
            if allowed is None:
                assert rules == {"fmi2-causality-variability"}, (initial, start)
                continue
            if initial not in allowed and initial != "":
                assert rules == {"fmi2-initial"}, (initial, start)
                continue
            effective = initial or allowed[0]
            needs_start = effective in ("exact", "approx") or causality == "input"
            forbids_start = effective == "calculated" or causality == "independent"
            start_ok = (start or not needs_start) and (not start or not forbids_start)
            assert rules == (set() if start_ok else {"fmi2-start"}), (initial, start)


# -- the table of docs/ci.md ----------------------------------------------------------------

def doc_rows():
    """{FMU name: (fmpy cell, our-rules cell)} from the corpus table of docs/ci.md."""
    text = DOC.read_text(encoding="utf-8")
    start = text.index("<!-- fmi2-corpus-table:")
    block = text[start:text.index("<!-- end fmi2-corpus-table -->")]
    rows = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].startswith("`"):
            rows[cells[0].split("`")[1]] = (cells[2], cells[4])
    return rows, block


@NEEDS_CC
def test_docs_table_is_what_fmpy_and_our_rules_say(defects, built_fmus, native_plant_fmu,
                                                    rich_fmu):
    from fmpy.validation import validate_fmu

    rows, block = doc_rows()
    fmus = dict(defects)
    fmus.update({"HapticController": built_fmus["controller"],
                 "TableHumanPlant": built_fmus["plant"],
                 "TableHumanPlantNative": native_plant_fmu, "RichGain": rich_fmu})
    assert set(rows) == set(fmus)
    flagged = {"fmpy": 0, "ours": 0}
    for name, path in fmus.items():
        problems = validate_fmu(str(path))
        report = fmi2_rules.check_fmu(str(path))
        fmpy_cell = f"{'**flagged**' if problems else 'passed'} ({len(problems)} problem(s))"
        ours_cell = (f"{'**flagged**' if report.findings else 'passed'} "
                     f"({', '.join(report.rule_ids) or 'none'})")
        assert rows[name] == (fmpy_cell, ours_cell), name
        if name in defects:
            flagged["fmpy"] += bool(problems)
            flagged["ours"] += bool(report.findings)
    n = len(defects)
    assert f"Defects flagged: fmpy {flagged['fmpy']} of {n}, " in block
    assert f"our rules {flagged['ours']} of {n} ({n} by exactly the intended rule)" in block
