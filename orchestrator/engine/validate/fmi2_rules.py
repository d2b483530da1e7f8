"""Static FMI 2.0 rule checker for Co-Simulation FMUs: ``phri-cosim validate``'s
``fmi2-rules`` check.

Pure Python over the FMU's modelDescription.xml (and the archive's member list and
binaries): every rule has an id, the FMI 2.0 section it comes from and a one-line
fix (``RULES``; ``phri-cosim validate --rules`` lists them). The rules live in
``fmi2_rules_variables`` (header, units, types, ModelVariables, aliases) and
``fmi2_rules_structure`` (ModelStructure, derivatives, capabilities, binaries).

FMI 1.0/3.0 FMUs and Model Exchange-only FMUs are not checked: ``check_fmu`` says so
(status ``not-checked``) instead of passing them.
"""

from dataclasses import dataclass, field

from . import fmi2_rules_structure, fmi2_rules_variables
from .fmi2_model import ModelDescriptionUnreadable, read_fmu

CHECK_ID = "fmi2-rules"
RULES = tuple(fmi2_rules_variables.RULES + fmi2_rules_structure.RULES)
RULES_BY_ID = {r.id: r for r in RULES}
assert len(RULES_BY_ID) == len(RULES), "duplicate rule id"


@dataclass
class RulesReport:
    status: str                     # 'passed', 'failed' or 'not-checked'
    findings: list = field(default_factory=list)
    note: str = ""
    warnings: list = field(default_factory=list)  # Findings that do not fail the check

    @property
    def rule_ids(self):
        return sorted({f.rule for f in self.findings})


def format_finding(finding):
    """One line: the subject, what is wrong, the rule id, the section and the fix."""
    r = RULES_BY_ID[finding.rule]
    return (f"{finding.subject}: {finding.message} [{r.id}, FMI 2.0 section {r.section}; "
            f"fix: {r.fix}]")


def check_model(model):
    """Every rule on a parsed Model; the list of Findings, in rule order."""
    findings = []
    for r in RULES:
        findings.extend(r.check(model))
    return findings


def check_fmu(path):
    """The rules on the FMU at ``path``: a RulesReport."""
    try:
        model = read_fmu(path)
    except ModelDescriptionUnreadable as exc:
        return RulesReport("failed", note=f"cannot read the FMU: {exc}")
    if model.fmi_version != "2.0":
        return RulesReport("not-checked",
                           note=f"FMI {model.fmi_version}: not checked by these rules "
                                f"(they are the FMI 2.0 rules)")
    if "CoSimulation" not in model.interfaces:
        return RulesReport("not-checked",
                           note="Model Exchange-only FMU: not checked by these rules "
                                "(they cover FMI 2.0 Co-Simulation FMUs)")
    found = check_model(model)
    findings = [f for f in found if not f.warning]
    warnings = [f for f in found if f.warning]
    said = f", {len(warnings)} warning(s)" if warnings else ""
    if findings:
        ids = sorted({f.rule for f in findings})
        return RulesReport("failed", findings,
                           f"{len(findings)} violation(s) of {len(ids)} rule(s): "
                           f"{', '.join(ids)}{said}", warnings)
    return RulesReport("passed", note=f"{len(RULES)} rules, 0 violations{said}",
                       warnings=warnings)


def check(path):
    """``validate``'s adapter: (passed, details, rule ids, skipped)."""
    report = check_fmu(path)
    details = ([report.note] + [format_finding(f) for f in report.findings]
               + ["warning: " + format_finding(f) for f in report.warnings])
    return report.status != "failed", details, report.rule_ids, report.status == "not-checked"


def rules_table():
    """The rules as text lines: id, section, title and fix (``validate --rules``)."""
    width = max(len(r.id) for r in RULES)
    lines = [f"{'rule':<{width}}  {'FMI 2.0':<12}  what it checks / fix"]
    for r in RULES:
        lines.append(f"{r.id:<{width}}  {'§' + r.section:<12}  {r.title}")
        lines.append(f"{'':<{width}}  {'':<12}  fix: {r.fix}")
    lines.append(f"{len(RULES)} rules")
    return "\n".join(lines)
