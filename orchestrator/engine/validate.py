"""``phri-cosim validate FMU...``: four independent checks on any FMI 2.0 FMU.

1. ``fmpy-validate``: fmpy's validation of modelDescription.xml (XML schema,
   names, start values, causality/variability/initial, units, ModelStructure).
2. ``fmutool-check``: ``fmutool -input FMU -check`` (PyPI fmu-manipulation-toolbox),
   a second checker (XSD and the FMI rules the schema cannot express).
3. ``runtime-smoke``: instantiate, set up and initialise, 10 steps of the
   DefaultExperiment step size with finite outputs, reset, re-initialise and the
   same 10 steps with bit-identical outputs ("outputs differ after fmi2Reset"
   otherwise), get/set (and serialise) the FMU state with bit-identical re-steps
   when the FMU says it can, terminate, free. The modelDescription.xml is read
   without fmpy's validating reader: its defects are the other checks' to report.
   It runs in a child process, so an
   FMU that crashes its host fails the check instead of killing the validator.
   A Model Exchange interface (alone or beside Co-Simulation) is simulated for 10
   output intervals with fmpy.
4. ``fmi2-rules``: our static FMI 2.0 rules (``fmi2_rules`` in this package), each failure
   naming the variable, the rule id, the spec section and the fix. FMI 3.0 and
   Model Exchange-only FMUs are reported as not checked (SKIP), not as a pass.
   ``--rules`` lists the rules.

An ``.ssp`` or ``.ssd`` (or a directory holding SystemStructure.ssd) is checked as a
system instead: schema, archive, every FMU, connections, bindings
(``orchestrator.engine.validate_ssp``).

Output: a table (default), ``--format json`` or ``--format junit`` (one testsuite
per FMU, one testcase per check; a failed ``fmi2-rules`` carries the rule ids).
``--check NAME`` runs only the named checks. Exit code 0 when every check passes
(or is skipped), 1 otherwise.
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from ctypes import byref
from dataclasses import asdict, dataclass, field

from .master import DEFAULT_STEP

SMOKE_STEPS = 10
SMOKE_TIMEOUT = 300.0  # s, for the child process of one smoke test
FMUTOOL_TIMEOUT = 300.0
_RESULT_MARK = "PHRI_SMOKE_RESULT "


@dataclass
class CheckResult:
    fmu: str
    check: str
    passed: bool
    seconds: float
    details: list = field(default_factory=list)
    rules: list = field(default_factory=list)  # fmi2-rules: the ids of the violated rules
    skipped: bool = False  # the check does not apply to this FMU (said in details)

    @property
    def summary(self):
        return self.details[0] if self.details else ("ok" if self.passed else "failed")


# -- the checks --------------------------------------------------------------------

def check_fmpy(path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(path)
    return not problems, [f"{len(problems)} problem(s)"] + list(problems)


def check_fmutool(path):
    code = "from fmu_manipulation_toolbox.cli.fmutool import fmutool; fmutool()"
    try:
        proc = subprocess.run([sys.executable, "-c", code, "-input", path, "-check"],
                              capture_output=True, text=True, timeout=FMUTOOL_TIMEOUT)
    except subprocess.TimeoutExpired:
        return False, [f"fmutool -check did not finish in {FMUTOOL_TIMEOUT:g} s"]
    lines = (proc.stdout + proc.stderr).splitlines()
    errors = [line.strip() for line in lines if "ERROR" in line or "FATAL" in line]
    passed = proc.returncode == 0 and not errors
    return passed, [f"exit code {proc.returncode}, {len(errors)} error line(s)"] + errors


def check_runtime(path):
    """The smoke test in a child process (``python -m orchestrator.engine.validate --smoke``)."""
    try:
        smoke = [sys.executable, "-m", "orchestrator.engine.validate", "--smoke", path]
        proc = subprocess.run(smoke,
                              capture_output=True, text=True, timeout=SMOKE_TIMEOUT)
    except subprocess.TimeoutExpired:
        return False, [f"the smoke test did not finish in {SMOKE_TIMEOUT:g} s"]
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(_RESULT_MARK):
            result = json.loads(line[len(_RESULT_MARK):])
            return result["passed"], result["details"]
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
    return False, [f"the smoke-test process died (exit code {proc.returncode})"] + tail


def check_fmi2_rules(path):
    from . import fmi2_rules

    passed, details, rules, skipped = fmi2_rules.check(path)
    return passed, details, {"rules": rules, "skipped": skipped}


CHECKS = (("fmpy-validate", check_fmpy), ("fmutool-check", check_fmutool),
          ("runtime-smoke", check_runtime), ("fmi2-rules", check_fmi2_rules))


def screen(path):
    """Why ``path`` is refused before any check reads it with fmpy or runs it, or None.

    The screen of ``orchestrator.engine.fmu.fmi_version_of``: a safe archive (no ``..`` or
    absolute members, no links, no zip bomb) and a bounded, well-formed
    modelDescription.xml without DTD entities (docs/security.md).
    """
    from .errors import SystemDescriptionError
    from .fmu import fmi_version_of

    try:
        fmi_version_of(path)
    except SystemDescriptionError as exc:
        return str(exc)
    return None


def validate_fmu(path, only=None):
    """All checks (or those named in ``only``) on one FMU; a list of CheckResult."""
    results = []
    refused = screen(path) if os.path.isfile(path) else None
    for name, check in CHECKS:
        if only and name not in only:
            continue
        start = time.perf_counter()
        extra = {}
        if not os.path.isfile(path):
            passed, details = False, [f"no such file: {path}"]
        elif refused is not None:
            passed, details = False, [f"refused before checking: {refused}"]
        else:
            try:
                passed, details, *more = check(path)
                extra = more[0] if more else {}
            except Exception as exc:  # a check that cannot run is a failed check
                passed, details = False, [f"{type(exc).__name__}: {exc}"]
        results.append(CheckResult(path, name, passed, time.perf_counter() - start, details,
                                   **extra))
    return results


# -- the runtime smoke test (runs in the child process) -------------------------------

def _reset_difference(outputs, before, after):
    """The first output that differs between two runs of the same steps, as words, or ""."""
    for k, (a, b) in enumerate(zip(before, after, strict=True)):
        for v, x, y in zip(outputs, a, b, strict=True):
            if x != y and not (math.isnan(x) and math.isnan(y)):
                return f"{v.name} = {y!r} instead of {x!r} after step {k + 1}"
    return ""


_LOG_SINKS = {}  # instance name -> list of (status, category, message)
_ROUTER = None


def _route_message(env, instance, status, category, message):
    name = (instance or b"").decode("utf-8", "replace")
    _LOG_SINKS.setdefault(name, []).append(
        (int(status), (category or b"").decode("utf-8", "replace"),
         (message or b"").decode("utf-8", "replace")))


def fmi2_callbacks(messages, instance_name):
    """fmi2CallbackFunctions whose logger appends (status, category, message) to ``messages``.

    fmpy's native proxy (which formats the printf-style messages) keeps a single,
    process-wide Python logger: the last one registered gets every instance's
    messages. So there is one router for all instances, and it files each message
    under the instance name the FMU passes. Use a unique ``instance_name`` per live
    instance, and keep the returned object alive as long as the instance.
    """
    global _ROUTER
    from fmpy.fmi2 import (
        calloc,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        free,
    )
    from fmpy.logging import addLoggerProxy

    if _ROUTER is None:
        _ROUTER = fmi2CallbackLoggerTYPE(_route_message)
    _LOG_SINKS[instance_name] = messages
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _ROUTER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    return callbacks


def _smoke_cs(path, md, unzipdir, details):
    from fmpy.fmi2 import FMU2Slave

    de = md.defaultExperiment
    t0 = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    h = float(de.stepSize) if de is not None and de.stepSize else DEFAULT_STEP
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    vrs = [v.valueReference for v in outputs]
    messages = []
    callbacks = fmi2_callbacks(messages, "smoke")
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="smoke")
    problems = []

    def step(k):
        fmu.doStep(t0 + k * h, h)
        values = fmu.getReal(vrs)
        bad = [f"{v.name} = {x!r}" for v, x in zip(outputs, values, strict=True)
               if not math.isfinite(x)]
        if bad:
            problems.append(f"non-finite outputs after step {k + 1}: {', '.join(bad)}")
        return values

    def init():
        fmu.setupExperiment(startTime=t0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

    try:
        fmu.instantiate(callbacks=callbacks, loggingOn=True)
        init()
        details.append(f"instantiated and initialised at t0 = {t0!r} s")
        trajectory = [step(k) for k in range(SMOKE_STEPS)]
        details.append(f"{SMOKE_STEPS} steps of h = {h!r} s, {len(vrs)} Real outputs")
        fmu.reset()  # FMI 2.0 section 2.1.6: reset is the state after fmi2Instantiate
        init()
        differ = _reset_difference(outputs, trajectory, [step(k) for k in range(SMOKE_STEPS)])
        if differ:
            problems.append(f"outputs differ after fmi2Reset: the same {SMOKE_STEPS} steps "
                            f"from the same start gave {differ}")
        details.append("fmi2Reset, re-initialised: the same outputs" if not differ
                       else "fmi2Reset: the outputs differ")
        cs = md.coSimulation
        if cs.canGetAndSetFMUstate:
            fmu.reset()
            init()
            half = SMOKE_STEPS // 2
            for k in range(half):
                step(k)
            state = fmu.getFMUstate()
            second = [step(k) for k in range(half, SMOKE_STEPS)]
            fmu.setFMUstate(state)
            again = [step(k) for k in range(half, SMOKE_STEPS)]
            if again != second:
                problems.append("re-stepping after fmi2SetFMUstate gave different outputs")
            details.append("fmi2GetFMUstate/fmi2SetFMUstate: re-steps bit-identical"
                           if again == second else "fmi2SetFMUstate: re-steps differ")
            if cs.canSerializeFMUstate:
                data = fmu.serializeFMUstate(state)
                restored = fmu.deSerializeFMUstate(data)
                fmu.setFMUstate(restored)
                again = [step(k) for k in range(half, SMOKE_STEPS)]
                if again != second:
                    problems.append("re-stepping after fmi2DeSerializeFMUstate gave different "
                                    "outputs")
                details.append(f"fmi2SerializeFMUstate: {len(data)} bytes")
                fmu.freeFMUstate(restored)
            fmu.freeFMUstate(state)
        fmu.terminate()
    except Exception as exc:
        problems.append(f"{type(exc).__name__}: {exc}")
    finally:
        try:
            fmu.freeInstance()
        except Exception as exc:
            problems.append(f"fmi2FreeInstance: {exc}")
    errors = [f"log [{status}] {text}" for status, _, text in messages if status >= 2]
    if errors and problems:
        problems.extend(errors[-5:])
    return problems


def smoke_test(path):
    """The runtime smoke test in this process; (passed, details)."""
    from fmpy import read_model_description, simulate_fmu

    from .archive import safe_extract

    refused = screen(path)
    if refused is not None:
        return False, [f"refused: {refused}"]
    # not fmpy's validating reader: the XML is fmpy-validate's and fmi2-rules' to judge,
    # and one defect is reported once, by the check it belongs to
    md = read_model_description(path, validate=False)
    if md.fmiVersion != "2.0":
        return False, [f"FMI {md.fmiVersion}: the runtime smoke test handles FMI 2.0 only"]
    details = []
    with tempfile.TemporaryDirectory(prefix="phri_smoke_") as tmp:
        unzipdir = str(safe_extract(path, tmp))
        problems = []  # every interface the FMU declares must run
        if md.coSimulation is not None:
            problems += _smoke_cs(path, md, unzipdir, details)
        if md.modelExchange is not None:
            de = md.defaultExperiment
            h = float(de.stepSize) if de is not None and de.stepSize else DEFAULT_STEP
            try:
                simulate_fmu(unzipdir, fmi_type="ModelExchange", stop_time=SMOKE_STEPS * h,
                             output_interval=h, validate=False)
                details.append(f"Model Exchange: simulated {SMOKE_STEPS} intervals of {h!r} s")
            except Exception as exc:
                problems.append(f"Model Exchange: {type(exc).__name__}: {exc}")
    passed = not problems
    summary = "all runtime steps passed" if passed else f"{len(problems)} problem(s)"
    return passed, [summary] + problems + details


# -- reports ---------------------------------------------------------------------------

def format_table(results):
    width = max(len(os.path.basename(r.fmu)) for r in results)
    lines = [f"{'FMU':<{width}}  {'check':<14}  {'result':<6}  {'time':>7}  details"]
    for r in results:
        lines.append(f"{os.path.basename(r.fmu):<{width}}  {r.check:<14}  "
                     f"{_verdict(r):<6}  {r.seconds:6.2f}s  {r.summary}")
        lines.extend(f"{'':<{width}}    - {d}" for d in r.details[1:]
                     if not r.passed or d.startswith("warning: "))
    failed = sum(not r.passed for r in results)
    skipped = sum(r.skipped for r in results)
    lines.append(f"{len(results) - failed - skipped} passed, {failed} failed"
                 + (f", {skipped} skipped" if skipped else ""))
    return "\n".join(lines)


def _verdict(r):
    return "SKIP" if r.skipped else ("PASS" if r.passed else "FAIL")


def format_json(results):
    return json.dumps({"passed": all(r.passed for r in results),
                       "results": [asdict(r) for r in results]}, indent=2)


def format_junit(results):
    suites = ET.Element("testsuites", name="phri-cosim validate")
    by_fmu = {}
    for r in results:
        by_fmu.setdefault(r.fmu, []).append(r)
    for fmu, checks in by_fmu.items():
        suite = ET.SubElement(suites, "testsuite", name=os.path.basename(fmu),
                              tests=str(len(checks)),
                              failures=str(sum(not r.passed for r in checks)),
                              skipped=str(sum(r.skipped for r in checks)),
                              time=f"{sum(r.seconds for r in checks):.3f}")
        for r in checks:
            case = ET.SubElement(suite, "testcase", classname=os.path.basename(fmu), name=r.check,
                                 time=f"{r.seconds:.3f}")
            if r.skipped:
                ET.SubElement(case, "skipped", message=r.summary)
            elif r.passed:
                ET.SubElement(case, "system-out").text = "\n".join(r.details)
            else:
                failure = ET.SubElement(case, "failure", message=r.summary)
                if r.rules:
                    failure.set("type", " ".join(r.rules))
                failure.text = "\n".join(r.details)
    ET.indent(suites)
    return ET.tostring(suites, encoding="unicode", xml_declaration=True)


FORMATS = {"table": format_table, "json": format_json, "junit": format_junit}


def validate_command(args):
    """CLI handler of ``phri-cosim validate FMU|SYSTEM... [--format table|json|junit]``."""
    if getattr(args, "rules", False):
        from .fmi2_rules import rules_table
        print(rules_table())
        return 0
    from .errors import ConfigError
    from .validate_ssp import is_system, validate_system

    only = getattr(args, "check", None) or None
    names = [name for name, _ in CHECKS]
    if not args.fmus:
        raise ConfigError("validate: give one or more FMU files or SSP systems (or --rules to "
                          "list the rules)")
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise ConfigError(f"validate --check {', '.join(unknown)}: no such check "
                          f"(the checks are {', '.join(names)})")
    results = []
    for path in args.fmus:
        results.extend(validate_system(path) if is_system(path) else validate_fmu(path, only))
    print(FORMATS[args.format](results))
    return 0 if all(r.passed for r in results) else 1


def _smoke_main(path):
    try:
        passed, details = smoke_test(path)
    except Exception as exc:
        passed, details = False, [f"{type(exc).__name__}: {exc}"]
    print(_RESULT_MARK + json.dumps({"passed": passed, "details": details}), flush=True)
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--smoke":
        sys.exit(_smoke_main(sys.argv[2]))
    sys.exit("usage: python -m orchestrator.engine.validate --smoke FMU")
