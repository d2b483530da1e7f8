"""Docs that match the code: every parameter and its default appear in docs/parameters.md."""

import re
from pathlib import Path

import pytest

from controller_fmu.core import PARAMETERS as CONTROLLER_PARAMETERS
from plant_fmu.core import PARAMETERS as PLANT_PARAMETERS

DOC = Path(__file__).resolve().parent.parent / "docs" / "parameters.md"
ROWS = {}
for component, table in (("controller", CONTROLLER_PARAMETERS), ("plant", PLANT_PARAMETERS)):
    for name, (default, unit, _rule, _desc) in table.items():
        ROWS[f"{component}.{name}"] = (name, default, unit)


def _doc_rows():
    """{(section, name): (default text, unit text)} from the markdown tables."""
    rows = {}
    section = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        heading = re.match(r"## (Controller|Plant) \(`(\w+)\.\*`\)", line)
        if heading:
            section = heading.group(2)
        elif line.startswith("## "):
            section = None
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if section and len(cells) >= 3 and cells[0].startswith("`"):
            rows[(section, cells[0].strip("`"))] = (cells[1], cells[2])
    return rows


@pytest.mark.parametrize("address", sorted(ROWS))
def test_parameter_documented_with_its_default_and_unit(address):
    component, _ = address.split(".")
    name, default, unit = ROWS[address]
    documented = _doc_rows()
    assert (component, name) in documented, f"{address} missing from docs/parameters.md"
    doc_default, doc_unit = documented[(component, name)]
    if isinstance(default, (str, bool)):
        assert doc_default == str(default)
    else:
        assert float(doc_default) == float(default), (address, doc_default, default)
    assert doc_unit == unit, (address, doc_unit, unit)


def test_no_documented_parameter_is_unknown():
    known = {tuple(a.split(".")) for a in ROWS}
    assert set(_doc_rows()) <= known, set(_doc_rows()) - known


# -- docs/thesis-reading.md quotes defaults through doctools.docvalues ------------

READING = DOC.parent / "thesis-reading.md"


def test_thesis_reading_quotes_the_code_defaults():
    from doctools.docvalues import quoted, sync

    text = READING.read_text(encoding="utf-8")
    assert sync(text) == text, ("docs/thesis-reading.md quotes a default the code no longer "
                                "has; run python -m doctools.docvalues --write "
                                "docs/thesis-reading.md")
    names = {name for _component, name, _value in quoted(text)}
    # the readings of sections 2-8 rely on these; each must be quoted, hence checked
    assert {"R_v", "R_w", "v_scale", "dF_scale", "tau_dF", "K_RRG_low", "K_RRG_high",
            "kp_ifc", "ki_ifc", "F_max", "dF_max", "b_min", "b_max", "human_delay",
            "act_delay", "act_tau", "v_noise", "F_noise"} <= names


def test_docvalues_rewrites_stale_values_and_refuses_other_forms():
    from controller_fmu.core import PARAMETERS as C
    from doctools.docvalues import sync

    assert sync("`dF_scale` = 100 N/s.") == f"`dF_scale` = {C['dF_scale'][0]:g} N/s."
    assert sync("`tau_dF` = 50 ms") == f"`tau_dF` = {C['tau_dF'][0]:g} s"
    assert sync("`b_min` = -40 N.s/m.") == f"`b_min` = {C['b_min'][0]:g} N.s/m."
    for bad in ("`K_RRG_low` (10 N.s/m)", "`v_noise` 5 mm/s", "`M` = 44 kg", "`nope` = 1"):
        with pytest.raises(ValueError):
            sync(bad)


def test_batch_doc_lists_every_metric_unit():
    from orchestrator.study.record import metric_units

    doc = (DOC.parent / "batch.md").read_text(encoding="utf-8")
    section = doc.split("### Metric units", 1)[1]
    table = section[section.index("| column | unit |"):].split("\n\n", 1)[0]
    rows = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = cells[1]
    assert rows == metric_units()  # every metric, its unit, nothing else
