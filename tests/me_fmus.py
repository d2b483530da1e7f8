"""Model Exchange test FMUs, compiled from ``me_fmus.c`` with the system C compiler and
fmpy's FMI 2.0 headers (like ``master_fmus.faulty_fmu``): ``bounce_fmu()``,
``pulse_fmu()``, ``mass_fmu()``, ``cos_fmu()``, ``probe_fmu()`` (see the C file for the
equations)."""

import hashlib
import os
import re
import subprocess
import zipfile
from pathlib import Path

import master_fmus as mf

from orchestrator.engine.units import base_unit_attributes

SOURCE = Path(__file__).with_name("me_fmus.c")


def _real(name, vr, causality="local", variability="continuous", start=None, derivative=None,
          initial=None, unit=None):
    attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" ' \
            f'variability="{variability}"'
    if initial:
        attrs += f' initial="{initial}"'
    real = "<Real"
    if unit:
        real += f' unit="{unit}"'
    if start is not None:
        real += f' start="{start!r}"'
    if derivative is not None:
        real += f' derivative="{derivative}"'
    return f"    <ScalarVariable {attrs}>{real}/></ScalarVariable>\n"


# the probe's parameters and counters (tests/me_fmus.c, MODEL_PROBE), with their defaults
# (value reference, start): the enum of the C file
PROBE_PARAMETERS = {"z_at": (3, 1e9), "t_first": (4, -1.0), "dt_event": (5, 0.0),
                    "t_term": (6, 1e9), "t_term_step": (7, 1e9), "rounds": (8, 0.0),
                    "silent": (9, 0.0), "step_at": (10, 1e9), "nominal": (23, 1.0),
                    "t_fail": (24, 1e9)}
PROBE_COUNTS = {"n_calls": (11, 0.0), "n_time": (12, 0.0), "n_state": (13, 0.0),
                "t_state": (14, -1.0), "n_completed": (15, 0.0), "step_done": (16, 0.0)}

MODELS = {
    "me_bounce": ("MODEL_BOUNCE", 1, [
        _real("h", 0, "output", start=1.0, initial="exact", unit="m"),
        _real("der(h)", 1, derivative=1, unit="m/s"),
        _real("v", 2, "output", start=0.0, initial="exact", unit="m/s"),
        _real("der(v)", 3, derivative=3, unit="m/s2"),
        _real("g", 4, "parameter", "fixed", start=9.81, unit="m/s2"),
        _real("e", 5, "parameter", "tunable", start=0.7, unit="1"),
    ], {"outputs": [1, 3], "derivatives": [2, 4]}),
    "me_pulse": ("MODEL_PULSE", 0, [
        _real("x", 0, "output", start=0.0, initial="exact"),
        _real("der(x)", 1, derivative=1),
        _real("rate", 2, "output", "discrete", start=1.0, initial="exact"),
        _real("t_switch", 3, "parameter", "fixed", start=0.37, unit="s"),
        _real("passed", 4, "output", "discrete", start=0.0, initial="exact"),
    ], {"outputs": [1, 3, 5], "derivatives": [2]}),
    "me_mass": ("MODEL_MASS", 0, [
        _real("x", 0, "output", start=1.0, initial="exact", unit="m"),
        _real("der(x)", 1, derivative=1, unit="m/s"),
        _real("v", 2, "output", start=0.0, initial="exact", unit="m/s"),
        _real("der(v)", 3, derivative=3, unit="m/s2"),
        _real("F", 4, "input", start=0.0, unit="N"),
        _real("m", 5, "parameter", "fixed", start=1.0, unit="kg"),
        _real("d", 6, "parameter", "fixed", start=0.5, unit="N.s/m"),
    ], {"outputs": [1, 3], "derivatives": [2, 4]}),
    "me_cos": ("MODEL_COS", 1, [
        _real("x1", 0, "output", start=0.0, initial="exact"),
        _real("der(x1)", 1, derivative=1),
        _real("x2", 2, "output", start=1.0, initial="exact"),
        _real("der(x2)", 3, derivative=3),
        _real("t_event", 4, "output", "discrete", start=-1.0, initial="exact", unit="s"),
        _real("n_events", 5, "output", "discrete", start=0.0, initial="exact"),
    ], {"outputs": [1, 3, 5, 6], "derivatives": [2, 4]}),
    "me_probe": ("MODEL_PROBE", 1, [  # in the order of their value references
        _real("x", 0, "output", start=0.0, initial="exact"),
        _real("der(x)", 1, derivative=1),
        _real("u", 2, "input", start=1.0),
        *(_real(name, vr, "parameter", "fixed", start=start)
          for name, (vr, start) in PROBE_PARAMETERS.items() if vr < 11),
        *(_real(name, vr, "output", "discrete", start=start, initial="exact")
          for name, (vr, start) in PROBE_COUNTS.items()),
        _real("d", 21, "input", "discrete", start=0.0),
        _real("d_ev", 22, "output", "discrete", start=-1.0, initial="exact"),
        *(_real(name, vr, "parameter", "fixed", start=start)
          for name, (vr, start) in PROBE_PARAMETERS.items() if vr > 11),
    ], {"outputs": [1, *range(12, 18), 19], "derivatives": [2]}),
}
MODELS["me_probe_lean"] = MODELS["me_probe"]  # the same model, declaring that it needs no
# fmi2CompletedIntegratorStep
ME_ATTRIBUTES = {"me_probe_lean": ' completedIntegratorStepNotNeeded="true"'}


def _xml(ident, n_z, variables, structure, me_attributes=""):
    outputs = "".join(f'<Unknown index="{i}" dependencies=""/>' for i in structure["outputs"])
    ders = "".join(f'<Unknown index="{i}"/>' for i in structure["derivatives"])
    initial = ders  # the states are exact, their derivatives calculated
    units = sorted({m.group(1) for v in variables for m in [re.search(r'unit="([^"]+)"', v)]
                    if m})
    unit_defs = "".join(
        f'<Unit name="{u}"><BaseUnit '
        + " ".join(f'{k}="{v}"' for k, v in base_unit_attributes(u).items()) + "/></Unit>"
        for u in units)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{ident}"
  guid="{{5e1c0a10-0000-4000-8000-{hashlib.md5(ident.encode()).hexdigest()[:12]}}}"
  generationTool="phri-cosim tests" variableNamingConvention="structured"
  numberOfEventIndicators="{n_z}">
  <ModelExchange modelIdentifier="{ident}"{me_attributes}/>
  <UnitDefinitions>{unit_defs}</UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
{"".join(variables)}  </ModelVariables>
  <ModelStructure>
    <Outputs>{outputs}</Outputs>
    <Derivatives>{ders}</Derivatives>
    <InitialUnknowns>{initial}</InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''


@mf.built_once
def me_fmu(ident):
    """The ME FMU ``ident`` (a key of ``MODELS``), built once per test process."""
    import fmpy

    define, n_z, variables, structure = MODELS[ident]
    d = mf.root() / "me"
    d.mkdir(exist_ok=True)
    so = d / f"{ident}.so"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O1", f"-D{define}",
                    f"-I{include}", str(SOURCE), "-o", str(so), "-lm"],
                   check=True, capture_output=True)
    fmu = d / f"{ident}.fmu"
    xml = _xml(ident, n_z, variables, structure, ME_ATTRIBUTES.get(ident, ""))
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(so, f"binaries/linux64/{ident}.so")
    return fmu


def bounce_fmu():
    return me_fmu("me_bounce")


def pulse_fmu():
    return me_fmu("me_pulse")


def mass_fmu():
    return me_fmu("me_mass")


def cos_fmu():
    return me_fmu("me_cos")


def probe_fmu(lean=False):
    """The event-machinery probe; ``lean``: it declares completedIntegratorStepNotNeeded."""
    return me_fmu("me_probe_lean" if lean else "me_probe")
