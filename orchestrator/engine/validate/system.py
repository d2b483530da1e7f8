"""``phri-cosim validate SYSTEM.ssp|.ssd``: the checks of an SSP system, before it runs.

In order, each a row of the same table/json/junit report as ``validate FMU``
(``orchestrator.engine.validate``), each problem naming the element:

1. ``ssp-archive``: an ``.ssp`` is a safe archive (``archive.safe_extract``: no ``..`` or
   absolute members, no links, no zip bomb, no corrupt member) holding
   ``SystemStructure.ssd`` at its root. A refused archive stops here: nothing in it
   is read.
2. ``ssp-schema``: the SSD, and every ``.ssv`` file a binding references, against the
   SSP 1.0 XML schemas FMPy ships (``fmpy/ssp/schema/``), after the untrusted-XML screen
   (no DTD entities, no external references; ``untrusted_xml.parse_xml_bytes``).
3. ``ssp-read``: phri-cosim reads it (the subset of ``orchestrator.engine.ssp``) and
   every component's FMU is found.
4. per component (the report's item ``SYSTEM[COMPONENT]``): the FMU checks of
   ``validate FMU`` (``fmpy-validate``, ``fmutool-check``, ``runtime-smoke``).
5. ``components``, ``connectors``, ``connections``, ``bindings``: the pre-flight checks
   (``orchestrator.engine.preflight``) grouped: each FMU loads, is FMI 2.0 with an
   interface the master runs and a binary for this platform; SSD connectors exist in
   the FMU with the same causality, type and unit; connections join an existing output
   to an existing input of one type and one unit (``orchestrator.engine.units``), no
   input driven twice; parameter bindings name settable variables and fit their types.
   A binding that names no variable of the FMU fails here, although a run only warns
   and skips it (SSP lets a tool skip bindings that do not apply): a validator is
   strict. Unconnected inputs are listed without failing.

Exit code 0 when every check passes, 1 otherwise (the same as ``validate FMU``).
"""

import os
import tempfile
import time
import zipfile
from pathlib import Path

from ..errors import SystemDescriptionError
from ..master import DEFAULT_STEP
from .fmu_checks import validate_fmu
from .result import CheckResult

SCHEMAS = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}
GROUPS = {  # pre-flight check name -> validate check
    "FMU file": "components", "FMI version": "components", "interface": "components",
    "platform binary": "components",
    "connector": "connectors",
    "connection": "connections", "unconnected input": "connections",
    "parameter": "bindings", "parameter bindings": "bindings",
}
STRICT = ("bindings",)  # pre-flight warnings that fail validation


def is_system(path):
    """True when ``path`` names an SSP system (``.ssp``, ``.ssd`` or a directory)."""
    p = str(path).lower()
    return p.endswith((".ssp", ".ssd")) or os.path.isdir(path)


def _schema_dir():
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "ssp" / "schema"


def schema_problems(data, where, kind="ssd"):
    """Why the XML ``data`` (SSD or SSV) does not conform to its SSP 1.0 schema: a list."""
    from lxml import etree

    from ..untrusted_xml import parse_xml_bytes

    parse_xml_bytes(data, where)  # the untrusted-XML screen first (SystemDescriptionError)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    doc = etree.fromstring(data, parser)
    schema = etree.XMLSchema(file=str(_schema_dir() / SCHEMAS[kind]))
    if schema.validate(doc):
        return []
    return [f"{where} line {e.line}: {e.message}" for e in schema.error_log]


def _referenced_ssvs(ssd_path):
    """The .ssv files the SSD's parameter bindings reference, resolved next to it."""
    from ..paths import as_path
    from ..ssp import SSD_NS, _q, _uri_to_path
    from ..untrusted_xml import parse_xml_file

    root = parse_xml_file(ssd_path)
    out = []
    for b in root.iter(_q(SSD_NS, "ParameterBinding")):
        if b.get("source"):
            out.append((b.get("source"),
                        as_path(_uri_to_path(b.get("source"), ssd_path.parent))))
    return out


class _Report:
    def __init__(self, label):
        self.label = label
        self.results = []

    def add(self, check, passed, details, start, item=None):
        self.results.append(CheckResult(item or self.label, check, passed,
                                        time.perf_counter() - start, details))
        return passed


def _check_archive(report, path, dest):
    from ..archive import safe_extract
    from ..ssp import SSD_NAME

    start = time.perf_counter()
    if not path.lower().endswith(".ssp") and not zipfile.is_zipfile(path):
        report.add("ssp-archive", True, ["a bare SSD: no archive to check"], start)
        return Path(path)
    try:
        safe_extract(path, dest)
    except SystemDescriptionError as exc:
        report.add("ssp-archive", False, [f"refused: {exc}"], start)
        return None
    ssd = Path(dest) / SSD_NAME
    if not ssd.is_file():
        report.add("ssp-archive", False, [f"{os.path.basename(path)}: the archive holds no "
                                          f"{SSD_NAME} at its root"], start)
        return None
    n = sum(1 for _ in Path(dest).rglob("*"))
    report.add("ssp-archive", True, [f"safe archive, {n} entries, {SSD_NAME} at its root"],
               start)
    return ssd


def _check_schema(report, ssd):
    start = time.perf_counter()
    problems, checked = [], [ssd.name]
    try:
        problems += schema_problems(ssd.read_bytes(), ssd.name, "ssd")
        for source, ssv in _referenced_ssvs(ssd):
            if ssv.is_file():
                checked.append(source)
                problems += schema_problems(ssv.read_bytes(), source, "ssv")
    except SystemDescriptionError as exc:
        problems.append(str(exc))
    except OSError as exc:
        problems.append(f"cannot read {ssd}: {exc.strerror or exc}")
    summary = (f"{', '.join(checked)}: valid SSP 1.0" if not problems
               else f"{len(problems)} schema problem(s)")
    report.add("ssp-schema", not problems, [summary] + problems, start)


def _strict(check):
    """A pre-flight warning worded as the validation failure it is here."""
    from ..preflight import WARNING

    if check.status != WARNING:
        return check.detail
    detail = check.detail.replace("SSD binding ignored: ", "").replace(
        " (SSD binding ignored)", "").split(" (SSP lets a tool skip")[0]
    return f"{detail} (a run skips this binding with a warning)"


def _preflight_groups(report, system, start):
    from ..master import check_algorithm
    from ..preflight import ERROR, OK, WARNING, preflight

    step = system.experiment.step_size or DEFAULT_STEP
    pre = preflight(system, step=step, start=system.experiment.start_time,
                    stop=system.experiment.stop_time, algorithm=check_algorithm("jacobi"))
    grouped = {name: [] for name in ("components", "connectors", "connections", "bindings")}
    other = []
    for c in pre.checks:
        group = GROUPS.get(c.check)
        (grouped[group] if group else other).append(c)
    for group, checks in grouped.items():
        failing = [c for c in checks if c.status == ERROR
                   or (c.status == WARNING and group in STRICT)]
        notes = [c for c in checks if c.status == WARNING and c not in failing]
        n_ok = sum(c.status == OK for c in checks)
        if group == "connectors":  # pre-flight reports only the connectors that disagree
            n_ok = sum(len(comp.connectors) for comp in system.components.values()) \
                - len(failing)
        summary = (f"{n_ok} ok" + (f", {len(notes)} warning(s)" if notes else "")
                   if not failing else f"{len(failing)} problem(s)")
        details = [summary] + [f"{c.item}: {_strict(c)}" for c in failing]
        details += [f"warning: {c.item}: {c.detail}" for c in notes]
        report.add(group, not failing, details, start)
        start = time.perf_counter()
    failing = [c for c in other if c.status == ERROR]
    if failing:
        report.add("system", False, [f"{len(failing)} problem(s)"]
                   + [f"{c.item}: {c.check}: {c.detail}" for c in failing], start)


def validate_system(path, fmu_checks=True, fmu_dirs=()):
    """Every check of the SSP system at ``path``; a list of ``CheckResult``.

    ``fmu_checks=False`` leaves out the per-FMU checks of step 4 (the others still load
    each FMU's modelDescription.xml).
    """
    from ..ssp import parse_ssd

    path = str(path)
    report = _Report(path)
    start = time.perf_counter()
    if not os.path.exists(path):
        report.add("ssp-archive", False, [f"no such file: {path}"], start)
        return report.results
    with tempfile.TemporaryDirectory(prefix="phri-validate-ssp-") as tmp:
        if os.path.isdir(path):
            ssd = Path(path) / "SystemStructure.ssd"
            report.add("ssp-archive", ssd.is_file(),
                       ["a directory: no archive to check" if ssd.is_file()
                        else f"directory {path} holds no SystemStructure.ssd"], start)
            if not ssd.is_file():
                return report.results
        else:
            ssd = _check_archive(report, path, tmp)
            if ssd is None:
                return report.results
        _check_schema(report, ssd)
        start = time.perf_counter()
        try:
            system = parse_ssd(ssd, fmu_dirs=fmu_dirs)
        except SystemDescriptionError as exc:
            report.add("ssp-read", False, [str(exc)], start)
            return report.results
        comps = ", ".join(f"{n} ({Path(c.path).name})" for n, c in system.components.items())
        report.add("ssp-read", True, [f"system {system.name!r}: {len(system.components)} "
                                      f"component(s), {len(system.connections)} connection(s)",
                                      comps], start)
        if fmu_checks:
            for name, comp in system.components.items():
                for r in validate_fmu(str(comp.path)):
                    r.fmu = f"{path}[{name}]"
                    report.results.append(r)
        _preflight_groups(report, system, time.perf_counter())
    return report.results
