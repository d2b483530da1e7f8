"""``validate`` on FMI 3.0 FMUs: fmpy's FMI 3.0 validation, the runtime smoke test through
the FMI 3.0 calls, and the static ``fmi3-rules`` on a corpus of defective copies of our FMI
3.0 FMUs (``tests/fmi3_corpus.py``); and the pre-flight check's refusal of clocks."""

import json
import re
from pathlib import Path

import fmi3_corpus
import pytest
from tools import need

from orchestrator import cli
from orchestrator.engine.validate import fmi3_rules, validate_fmu

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fmus3(native_fmus):
    """The FMI 3.0 twins of the session's build (tests/conftest.py)."""
    return {"controller": native_fmus["controller3"], "plant": native_fmus["plant3"]}


@pytest.fixture(scope="module")
def defects(fmus3, tmp_path_factory):
    return fmi3_corpus.make_defects(fmus3, tmp_path_factory.mktemp("defects3"))


def test_every_rule_has_a_defect_in_the_corpus():
    assert {d.rule for d in fmi3_corpus.DEFECTS} == {r.id for r in fmi3_rules.RULES}


@pytest.mark.parametrize("defect", fmi3_corpus.DEFECTS, ids=lambda d: d.name)
def test_defect_is_flagged_by_exactly_its_rule(defects, defect):
    status, findings, _, note = fmi3_rules.check_fmu(str(defects[defect.name]))
    assert status == "failed", note
    assert sorted({f.rule for f in findings}) == [defect.rule], [
        fmi3_rules.format_finding(f) for f in findings]


@pytest.mark.parametrize("defect", fmi3_corpus.DEFECTS[:3], ids=lambda d: d.name)
def test_validate_exits_1_on_the_defect(defects, defect, capsys):
    assert cli.main(["validate", str(defects[defect.name]), "--check", "fmi3-rules"]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out.splitlines()[1] and defect.rule in out


def test_our_fmi3_fmus_pass_every_check(fmus3):
    for role, path in fmus3.items():
        results = validate_fmu(str(path))
        assert [r.check for r in results] == ["fmpy-validate", "fmutool-check",
                                              "runtime-smoke", "fmi3-rules"], role
        for r in results:
            assert r.passed and not r.skipped, (role, r.check, r.details)
        smoke = next(r for r in results if r.check == "runtime-smoke").details
        assert "fmi3Reset, re-initialised: the same outputs" in smoke
        assert "fmi3GetFMUState/fmi3SetFMUState: re-steps bit-identical" in smoke
        assert any(d.startswith("fmi3SerializeFMUState: ") for d in smoke)
        if role == "plant":
            assert any(d.startswith("Model Exchange: simulated 10 intervals") for d in smoke)


def test_rich_fmi3_description_is_flagged_by_no_rule_and_warned_of_its_clock(tmp_path):
    path = fmi3_corpus.rich_fmu(tmp_path)
    status, findings, warnings, note = fmi3_rules.check_fmu(str(path))
    assert (status, findings) == ("passed", []), note
    assert [w.rule for w in warnings] == ["fmi3-clocks"]
    assert "does not run clocked FMUs" in warnings[0].message
    from fmpy.validation import validate_fmu as fmpy_validate

    assert fmpy_validate(str(path)) == []  # fmpy agrees it is a good description


def test_fmi2_fmu_is_not_checked_by_the_fmi3_rules(tmp_path, fmus3):
    path = fmi3_corpus.edited_copy(fmus3["controller"], tmp_path / "two.fmu",
                                   lambda root: root.set("fmiVersion", "2.0"))
    status, findings, _, note = fmi3_rules.check_fmu(str(path))
    assert (status, findings) == ("not-checked", [])
    assert note.startswith("FMI 2.0: not checked by these rules")
    results = validate_fmu(str(path), only=["fmi3-rules"])
    assert results[0].skipped and results[0].passed


def test_rules_list_and_the_docs_table(capsys):
    assert cli.main(["validate", "--rules", "fmi3"]) == 0
    out = capsys.readouterr().out
    for r in fmi3_rules.RULES:
        assert re.search(rf"^{re.escape(r.id)} +§{re.escape(r.section)} +{re.escape(r.title)}$",
                         out, re.M), r.id
    assert out.splitlines()[-1] == f"{len(fmi3_rules.RULES)} rules"
    text = (ROOT / "docs" / "ci.md").read_text()
    block = text.split("<!-- fmi3-rules-list: phri-cosim validate --rules fmi3 -->\n")[1]
    block = block.split("\n<!-- end fmi3-rules-list -->")[0]
    rows = [line for line in block.splitlines()[2:] if line.startswith("| `")]
    assert [(r.split("|")[1].strip(" `"), r.split("|")[2].strip(), r.split("|")[3].strip())
            for r in rows] == [(r.id, r.section, r.title) for r in fmi3_rules.RULES]


def test_docs_corpus_table_is_what_fmpy_and_our_rules_say(fmus3, tmp_path):
    text = (ROOT / "docs" / "ci.md").read_text()
    block = text.split("<!-- fmi3-corpus: python tests/fmi3_corpus.py -->\n")[1]
    block = block.split("\n<!-- end fmi3-corpus -->")[0]
    assert block.strip() == fmi3_corpus.table(fmus3, tmp_path).strip()


def test_json_report_of_an_fmi3_fmu(fmus3, capsys):
    assert cli.main(["validate", str(fmus3["controller"]), "--check", "fmi3-rules",
                     "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    rows = data if isinstance(data, list) else data["results"]
    assert [(r["check"], r["passed"]) for r in rows] == [("fmi3-rules", True)]


def test_preflight_refuses_an_fmi3_fmu_with_clocks(fmus3, tmp_path):
    import master_fmus as mf

    from orchestrator.engine.preflight import preflight
    from orchestrator.engine.ssp import read_system

    clocked = fmi3_corpus.edited_copy(
        fmus3["controller"], tmp_path / "clocked.fmu",
        fmi3_corpus._add('<Clock name="tick" valueReference="903" causality="input" '
                         'intervalVariability="triggered"/>'))
    system = read_system(mf.write_ssd(tmp_path, stop=0.1, step=0.01,
                                      components={"c": clocked}, connections=[]))
    report = preflight(system, step=0.01, stop=0.1)
    (err,) = [c for c in report.checks if c.check == "clocks"]
    assert err.status == "error" and "1 Clock variable(s) (tick)" in err.detail


def test_a_mixed_fmi2_fmi3_ssp_validates(fmus3, tmp_path):
    """An exported SSP with the FMI 3.0 plant and an FMI 2.0 controller: each FMU gets the
    rules of its standard, and the system checks pass."""
    import orchestrator
    from orchestrator.engine.validate import validate_system
    from orchestrator.fmukit.native_controller import build_native_controller

    controller2 = build_native_controller(tmp_path, need("cc"))
    ssp = tmp_path / "mixed.ssp"
    run = orchestrator.run("scenario1", "VIC+IFC", seed=3, export_ssp=ssp,
                           fmus={"plant": fmus3["plant"], "controller": controller2})
    assert run.complete
    results = validate_system(str(ssp))
    checks = {(Path(r.fmu).name, r.check): r for r in results}
    assert checks[("mixed.ssp[plant]", "fmi3-rules")].passed
    assert checks[("mixed.ssp[controller]", "fmi2-rules")].passed
    assert ("mixed.ssp[plant]", "fmi2-rules") not in checks
    assert all(r.passed for r in results), [(r.fmu, r.check, r.details) for r in results
                                            if not r.passed]
