"""The ``runtime-smoke`` check's co-simulation part for FMI 3.0 FMUs (``runtime_smoke`` runs
it in its child process): fmi3InstantiateCoSimulation (no event mode, no early return),
fmi3EnterInitializationMode / fmi3ExitInitializationMode, 10 fmi3DoStep of the
DefaultExperiment step with finite Float64 outputs (a step that ends early, asks for event
handling or to terminate is a problem), fmi3Reset and the same 10 steps bit-identical, FMU
state get/set (and serialise) with bit-identical re-steps when the FMU says it can,
fmi3Terminate, fmi3FreeInstance."""

import ctypes
import math

from ..master import DEFAULT_STEP
from .smoke_steps import SMOKE_STEPS, reset_difference


def smoke_cs3(md, unzipdir, details):
    """The problems found (a list of strings); appends what ran to ``details``."""
    from fmpy.fmi3 import FMU3Slave

    de = md.defaultExperiment
    t0 = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    h = float(de.stepSize) if de is not None and de.stepSize else DEFAULT_STEP
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"
               and not v.dimensions]
    vrs = [v.valueReference for v in outputs]
    messages = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="smoke")
    problems = []
    flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]

    def step(k):
        t = t0 + k * h
        status = fmu.fmi3DoStep(fmu.component, t, h, True, *(ctypes.byref(f) for f in flags))
        event, terminate, early, last = (f.value for f in flags)
        if event or terminate or early:
            problems.append(f"fmi3DoStep(t = {t!r}) set "
                            + ", ".join(n for n, x in (("eventHandlingNeeded", event),
                                                       ("terminateSimulation", terminate),
                                                       ("earlyReturn", early)) if x)
                            + f" (lastSuccessfulTime {last!r}), though instantiated without "
                            "event mode and early return")
        if status > 1:
            raise RuntimeError(f"fmi3DoStep(t = {t!r}) returned status {status}")
        values = fmu.getFloat64(vrs) if vrs else []
        bad = [f"{v.name} = {x!r}" for v, x in zip(outputs, values, strict=True)
               if not math.isfinite(x)]
        if bad:
            problems.append(f"non-finite outputs after step {k + 1}: {', '.join(bad)}")
        return values

    def init():
        fmu.enterInitializationMode(startTime=t0)
        fmu.exitInitializationMode()

    try:
        fmu.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg:
                        messages.append((int(status), (msg or b"").decode("utf-8",
                                                                          "replace"))))
        init()
        details.append(f"FMI 3.0 instantiated and initialised at t0 = {t0!r} s")
        trajectory = [step(k) for k in range(SMOKE_STEPS)]
        details.append(f"{SMOKE_STEPS} fmi3DoStep of h = {h!r} s, {len(vrs)} Float64 outputs")
        fmu.reset()
        init()
        differ = reset_difference(outputs, trajectory, [step(k) for k in range(SMOKE_STEPS)])
        if differ:
            problems.append(f"outputs differ after fmi3Reset: the same {SMOKE_STEPS} steps "
                            f"from the same start gave {differ}")
        details.append("fmi3Reset, re-initialised: the same outputs" if not differ
                       else "fmi3Reset: the outputs differ")
        cs = md.coSimulation
        if cs.canGetAndSetFMUstate:  # fmpy keeps the FMI 2.0 attribute name
            fmu.reset()
            init()
            half = SMOKE_STEPS // 2
            for k in range(half):
                step(k)
            state = fmu.getFMUState()
            second = [step(k) for k in range(half, SMOKE_STEPS)]
            fmu.setFMUState(state)
            again = [step(k) for k in range(half, SMOKE_STEPS)]
            if again != second:
                problems.append("re-stepping after fmi3SetFMUState gave different outputs")
            details.append("fmi3GetFMUState/fmi3SetFMUState: re-steps bit-identical"
                           if again == second else "fmi3SetFMUState: re-steps differ")
            if cs.canSerializeFMUstate:
                data = fmu.serializeFMUState(state)
                restored = fmu.deserializeFMUState(data)
                fmu.setFMUState(restored)
                again = [step(k) for k in range(half, SMOKE_STEPS)]
                if again != second:
                    problems.append("re-stepping after fmi3DeserializeFMUState gave "
                                    "different outputs")
                details.append(f"fmi3SerializeFMUState: {len(data)} bytes")
                fmu.freeFMUState(restored)
            fmu.freeFMUState(state)
        fmu.terminate()
    except Exception as exc:
        problems.append(f"{type(exc).__name__}: {exc}")
    finally:
        try:
            fmu.freeInstance()
        except Exception as exc:
            problems.append(f"fmi3FreeInstance: {exc}")
    errors = [f"log [{status}] {text}" for status, text in messages if status >= 2]
    if errors and problems:
        problems.extend(errors[-5:])
    return problems
