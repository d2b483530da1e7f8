"""The ``runtime-smoke`` check: instantiate, set up and initialise, 10 steps of the
DefaultExperiment step size with finite outputs, reset, re-initialise and the same 10
steps with bit-identical outputs ("outputs differ after fmi2Reset" otherwise), get/set
(and serialise) the FMU state with bit-identical re-steps when the FMU says it can,
terminate, free. The modelDescription.xml is read without fmpy's validating reader: its
defects are the other checks' to report. It runs in a child process (``python -m
orchestrator.engine.validate.runtime_smoke --smoke FMU``), so an FMU that crashes its
host fails the check instead of killing the validator. A Model Exchange interface
(alone or beside Co-Simulation) is simulated for 10 output intervals with fmpy. An FMI 3.0
FMU's co-simulation interface gets the same test through the FMI 3.0 calls
(``runtime_smoke3``).
"""

import json
import math
import os
import subprocess
import sys
import tempfile
from ctypes import byref

from ..master import DEFAULT_STEP
from .screen import screen
from .smoke_steps import SMOKE_STEPS, reset_difference

SMOKE_TIMEOUT = 300.0  # s, for the child process of one smoke test
_RESULT_MARK = "PHRI_SMOKE_RESULT "


def check_runtime(path):
    """The smoke test in a child process (``python -m
    orchestrator.engine.validate.runtime_smoke --smoke``). The child's temporary files go
    into a folder of this process, removed here also when the FMU crashed the child."""
    smoke = [sys.executable, "-m", "orchestrator.engine.validate.runtime_smoke",
             "--smoke", path]
    with tempfile.TemporaryDirectory(prefix="phri_smoke_") as tmp:
        try:
            proc = subprocess.run(smoke, capture_output=True, text=True, timeout=SMOKE_TIMEOUT,
                                  env={**os.environ, "TMPDIR": tmp})
        except subprocess.TimeoutExpired:
            return False, [f"the smoke test did not finish in {SMOKE_TIMEOUT:g} s"]
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(_RESULT_MARK):
            result = json.loads(line[len(_RESULT_MARK):])
            return result["passed"], result["details"]
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
    return False, [f"the smoke-test process died (exit code {proc.returncode})"] + tail


# -- the runtime smoke test (runs in the child process) -------------------------------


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
    # every output, each type through its getter; a getter only for a type the FMU has
    # outputs of (no master calls fmi2GetReal with no value references for an FMU without
    # Real outputs, and an FMU may refuse it: the smoke test must not make that call)
    groups = [[v for v in md.modelVariables if v.causality == "output" and v.type in types]
              for types in (("Real",), ("Integer", "Enumeration"), ("Boolean",))]
    outputs = [v for group in groups for v in group]
    vrs = [v.valueReference for v in groups[0]]
    messages = []
    callbacks = fmi2_callbacks(messages, "smoke")
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="smoke")
    problems = []

    def read():
        values = []
        for group, get in zip(groups, (fmu.getReal, fmu.getInteger, fmu.getBoolean),
                              strict=True):
            if group:
                values += [float(x) for x in get([v.valueReference for v in group])]
        return values

    def step(k):
        fmu.doStep(t0 + k * h, h)
        values = read()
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
        others = len(outputs) - len(vrs)
        details.append(f"{SMOKE_STEPS} steps of h = {h!r} s, {len(vrs)} Real outputs"
                       + (f", {others} Integer and Boolean outputs" if others else ""))
        fmu.reset()  # FMI 2.0 section 2.1.6: reset is the state after fmi2Instantiate
        init()
        differ = reset_difference(outputs, trajectory, [step(k) for k in range(SMOKE_STEPS)])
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

    from ..archive import safe_extract

    refused = screen(path)
    if refused is not None:
        return False, [f"refused: {refused}"]
    # not fmpy's validating reader: the XML is fmpy-validate's and fmi2-rules' to judge,
    # and one defect is reported once, by the check it belongs to
    md = read_model_description(path, validate=False)
    if md.fmiVersion not in ("2.0", "3.0"):
        return False, [f"FMI {md.fmiVersion}: the runtime smoke test handles FMI 2.0 and 3.0 "
                       "only"]
    details = []
    with tempfile.TemporaryDirectory(prefix="phri_smoke_") as tmp:
        unzipdir = str(safe_extract(path, tmp))
        problems = []  # every interface the FMU declares must run
        if md.coSimulation is not None and md.fmiVersion == "3.0":
            from .runtime_smoke3 import smoke_cs3

            problems += smoke_cs3(md, unzipdir, details)
        elif md.coSimulation is not None:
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
    sys.exit("usage: python -m orchestrator.engine.validate.runtime_smoke --smoke FMU")
