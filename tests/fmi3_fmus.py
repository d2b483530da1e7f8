"""Builds the FMI 3.0 FMUs of tests/fmi3_fmus.c (Model Exchange and Co-Simulation in one):
``VanDerPol3``, ``Bounce3`` (a state event) and ``Ticker3`` (time events)."""

import subprocess
import zipfile
from pathlib import Path

from orchestrator.fmukit.native import fmi2_headers

HERE = Path(__file__).resolve().parent
PLATFORM = "x86_64-linux"

# name: (MODEL, states (name, start), derivative names, parameters (name, start), extra
# outputs (vr, name, variability), event indicator?)
MODELS = {
    "VanDerPol3": (1, (("x0", "2.0"), ("x1", "0.0")), ("der(x0)", "der(x1)"),
                   (("mu", "1.0"),), (), False),
    "Bounce3": (2, (("h", "1.0"), ("v", "0.0")), ("der(h)", "der(v)"),
                (("g", "9.81"), ("e", "0.7")), (), True),
    "Ticker3": (3, (("x", "0.0"), ("z", "0.0")), ("der(x)", "der(z)"), (("period", "0.25"),),
                ((7, "n", "discrete"),), False),
}


def description(name):
    model, states, ders, params, extra, indicator = MODELS[name]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="3.0" modelName="{name}" '
             f'instantiationToken="{{{name}-token}}">',
             f'  <ModelExchange modelIdentifier="{name}" needsCompletedIntegratorStep="false"/>',
             f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize='
             '"true" hasEventMode="false"/>',
             '  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>',
             "  <ModelVariables>",
             '    <Float64 name="time" valueReference="0" causality="independent" '
             'variability="continuous"/>']
    for i, (s, start) in enumerate(states):
        causality = "local" if (name == "Ticker3" and i == 1) else "output"
        lines.append(f'    <Float64 name="{s}" valueReference="{1 + i}" causality="{causality}" '
                     f'variability="continuous" initial="exact" start="{start}"/>')
    for i, d in enumerate(ders):
        lines.append(f'    <Float64 name="{d}" valueReference="{3 + i}" causality="local" '
                     f'variability="continuous" derivative="{1 + i}"/>')
    for i, (p, start) in enumerate(params):
        lines.append(f'    <Float64 name="{p}" valueReference="{5 + i}" causality="parameter" '
                     f'variability="fixed" start="{start}"/>')
    for vr, out, variability in extra:
        lines.append(f'    <Float64 name="{out}" valueReference="{vr}" causality="output" '
                     f'variability="{variability}"/>')
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    outputs = [1 + i for i in range(2) if not (name == "Ticker3" and i == 1)]
    outputs += [vr for vr, *_ in extra]
    lines += [f'    <Output valueReference="{vr}"/>' for vr in outputs]
    lines += ['    <ContinuousStateDerivative valueReference="3"/>',
              '    <ContinuousStateDerivative valueReference="4"/>']
    lines += [f'    <InitialUnknown valueReference="{vr}"/>'
              for vr in [vr for vr, *_ in extra] + [3, 4]]
    if indicator:
        lines.append('    <EventIndicator valueReference="1"/>')
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    del model
    return "\n".join(lines)


def build(name, out, cc):
    """``out/<name>.fmu``, compiled with ``cc``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lib = out / f"{name}.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-std=c11", f"-DMODEL={MODELS[name][0]}",
                    f"-I{fmi2_headers()}", str(HERE / "fmi3_fmus.c"), "-o", str(lib), "-lm"],
                   check=True, capture_output=True, text=True)
    dest = out / f"{name}.fmu"
    with zipfile.ZipFile(dest, "w") as zf:
        zf.writestr("modelDescription.xml", description(name))
        zf.write(lib, f"binaries/{PLATFORM}/{name}.so")
    return dest
