"""FMUs that behave like the ones other tools export, built from ``foreign_fmus.c`` with the
system C compiler and fmpy's FMI 2.0 headers (like ``me_fmus``), one per behaviour:

- ``counter_fmu(variant)``, Co-Simulation, inputs of each variability (u Real continuous,
  n Integer discrete, sw Boolean discrete). Variants of its modelDescription.xml, each
  with one of the habits of an exporter and otherwise correct:
  ``"clean"``; ``"source_files"`` (a <SourceFiles> list, binaries only, as MapleSim and
  the Simulink FMI Kit export); ``"alias_no_unit"`` (``F`` without a unit aliases
  ``force.f`` in N); ``"integer_no_variability"`` (an Integer output without a
  variability attribute: continuous by the schema's default, illegal);
  ``"reset_leaks"`` (the binary's fmi2Reset keeps the state: outputs differ after it);
  ``"fixed_step"`` (canHandleVariableCommunicationStepSize="false": no step of another
  size, so an input event between two communication points waits for the next one);
  ``"tolerance"`` (outputs tol and tol_defined: the tolerance fmi2SetupExperiment was
  given; its DefaultExperiment has tolerance ``TOLERANCE``); ``"integer_only"`` (only the
  Integer and Boolean variables n, sw, count, m, swo, and a binary whose fmi2GetReal is
  fmi2Error even for no value references, as the Reference FMUs' early Stair has it);
  ``"integer_only_leaks"`` (the same with the leaky fmi2Reset: count differs after it).
- ``switch_fmu(silent=False)``, Model Exchange: a state event inside a step
  (x' = u, then x' = -2 u from x = 0.55); ``silent=True``: fmi2NewDiscreteStates never
  writes fmi2EventInfo; ``forever=True``: it always asks for another round;
  ``strict=True``: a discrete input set in Continuous-Time Mode is fmi2Error, as the FMI
  2.0 state machine has it; ``record_tolerance=True``: outputs tol and tol_defined.
"""

import hashlib
import os
import subprocess
import zipfile
from pathlib import Path

import master_fmus as mf

SOURCE = Path(__file__).with_name("foreign_fmus.c")


def _tag(text):
    return hashlib.md5(text.encode()).hexdigest()[:12]


def _sv(name, vr, causality, variability, body, initial=None):
    attrs = f'name="{name}" valueReference="{vr}" causality="{causality}"'
    if variability is not None:
        attrs += f' variability="{variability}"'
    if initial is not None:
        attrs += f' initial="{initial}"'
    return f"    <ScalarVariable {attrs}>{body}</ScalarVariable>\n"


TOLERANCE = 1e-7  # the DefaultExperiment tolerance of the "tolerance" variant


def _tolerance_outputs(first_index, vr_real, vr_int):
    """The outputs tol and tol_defined (-DRECORD_TOLERANCE) and their ModelStructure rows."""
    variables = (_sv("tol", vr_real, "output", "discrete", "<Real/>", "calculated")
                 + _sv("tol_defined", vr_int, "output", "discrete", "<Integer/>",
                       "calculated"))
    rows = "".join(f'<Unknown index="{first_index + k}" dependencies=""/>' for k in (0, 1))
    return variables, rows


MODEL_IDENTIFIERS = {"reset_leaks": "counter_leaky", "tolerance": "counter_tolerance",
                     "integer_only": "counter_int", "integer_only_leaks": "counter_int_leaky"}


def _integer_only_xml(mi):
    variables = "".join([
        _sv("n", 0, "input", "discrete", '<Integer start="0"/>'),
        _sv("sw", 0, "input", "discrete", '<Boolean start="false"/>'),
        _sv("count", 1, "output", "discrete", "<Integer/>", "calculated"),
        _sv("m", 2, "output", "discrete", "<Integer/>", "calculated"),
        _sv("swo", 1, "output", "discrete", "<Boolean/>", "calculated"),
    ])
    rows = ('<Unknown index="3" dependencies=""/><Unknown index="4" dependencies="1"/>'
            '<Unknown index="5" dependencies="2"/>')
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="counter"
  guid="{{6a0c3f52-1d2e-4b7a-9c41-{_tag(mi)}}}" generationTool="phri-cosim tests"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{mi}" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
{variables}  </ModelVariables>
  <ModelStructure>
    <Outputs>{rows}</Outputs>
    <InitialUnknowns>{rows}</InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''


def counter_xml(variant="clean"):
    mi = MODEL_IDENTIFIERS.get(variant, "counter")
    if variant.startswith("integer_only"):
        return _integer_only_xml(mi)
    tool = {"source_files": "Simulink R2023b with FMI Kit 3.1 (grtfmi.tlc)"}.get(
        variant, "phri-cosim tests")
    sources = ("\n    <SourceFiles><File name=\"counter.c\"/><File name=\"rt_main.c\"/>"
               "</SourceFiles>\n  " if variant == "source_files" else "")
    f_unit = "" if variant == "alias_no_unit" else ' unit="N"'
    count_var = None if variant == "integer_no_variability" else "discrete"
    variables = "".join([
        _sv("u", 0, "input", "continuous", '<Real start="1"/>'),
        _sv("n", 0, "input", "discrete", '<Integer start="0"/>'),
        _sv("sw", 0, "input", "discrete", '<Boolean start="false"/>'),
        _sv("x", 1, "output", "continuous", '<Real unit="m"/>', "calculated"),
        _sv("F", 2, "output", "continuous", f"<Real{f_unit}/>", "calculated"),
        _sv("force.f", 2, "output", "continuous", '<Real unit="N"/>', "calculated"),
        _sv("count", 1, "output", count_var, "<Integer/>", "calculated"),
        _sv("m", 2, "output", "discrete", "<Integer/>", "calculated"),
        _sv("swo", 1, "output", "discrete", "<Boolean/>", "calculated"),
    ])
    extra_rows = tolerance = ""
    if variant == "tolerance":
        extra, extra_rows = _tolerance_outputs(10, 3, 3)
        variables += extra
        tolerance = f' tolerance="{TOLERANCE!r}"'

    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="counter"
  guid="{{6a0c3f52-1d2e-4b7a-9c41-{_tag(mi)}}}" generationTool="{tool}"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{mi}" canHandleVariableCommunicationStepSize="{
    'false' if variant == 'fixed_step' else 'true'}">{
    sources}</CoSimulation>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"{tolerance}/>
  <ModelVariables>
{variables}  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies=""/><Unknown index="5" dependencies="1"/>
      <Unknown index="6" dependencies="1"/><Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies="2"/><Unknown index="9" dependencies="3"/>{
      extra_rows}</Outputs>
    <InitialUnknowns><Unknown index="4"/><Unknown index="5" dependencies="1"/>
      <Unknown index="6" dependencies="1"/><Unknown index="7"/>
      <Unknown index="8" dependencies="2"/><Unknown index="9" dependencies="3"/>{
      extra_rows}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''


def switch_xml(mi, record_tolerance=False):
    variables = "".join([
        _sv("x", 0, "output", "continuous", '<Real start="0"/>', "exact"),
        _sv("der(x)", 1, "local", "continuous", '<Real derivative="1"/>', "calculated"),
        _sv("mode", 2, "output", "discrete", '<Real start="0"/>', "exact"),
        _sv("u", 3, "input", "continuous", '<Real start="1"/>'),
        _sv("d", 0, "input", "discrete", '<Integer start="0"/>'),
        _sv("yd", 1, "output", "discrete", "<Integer/>", "calculated"),
    ])
    extra_rows = tolerance = ""
    if record_tolerance:
        extra, extra_rows = _tolerance_outputs(7, 4, 2)
        variables += extra
        tolerance = f' tolerance="{TOLERANCE!r}"'

    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{mi}"
  guid="{{6a0c3f52-1d2e-4b7a-9c41-{_tag(mi)}}}"
  generationTool="phri-cosim tests" variableNamingConvention="structured"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="{mi}"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"{tolerance}/>
  <ModelVariables>
{variables}  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/><Unknown index="3" dependencies=""/>
      <Unknown index="6" dependencies="5"/>{extra_rows}</Outputs>
    <Derivatives><Unknown index="2" dependencies="4"/></Derivatives>
    <InitialUnknowns><Unknown index="2" dependencies="4"/>
      <Unknown index="6" dependencies="5"/>{extra_rows}</InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''


@mf.built_once
def _library(mi, *defines):
    import fmpy

    d = mf.root() / "foreign"
    d.mkdir(exist_ok=True)
    so = d / f"{mi}.so"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([mf.compiler() or os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O1",
                    *(f"-D{x}" for x in defines), f"-I{include}", str(SOURCE), "-o", str(so)],
                   check=True, capture_output=True)
    return so


def _pack(name, xml, so, mi):
    fmu = mf.root() / "foreign" / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(so, f"binaries/linux64/{mi}.so")
    return fmu


VARIANTS = ("clean", "source_files", "alias_no_unit", "integer_no_variability", "reset_leaks",
            "fixed_step", "tolerance", "integer_only", "integer_only_leaks")
DEFINES = {"reset_leaks": ["RESET_LEAKS"], "tolerance": ["RECORD_TOLERANCE"],
           "integer_only": ["NO_REAL_GETTER"],
           "integer_only_leaks": ["NO_REAL_GETTER", "RESET_LEAKS"]}


@mf.built_once
def counter_fmu(variant="clean"):
    if variant not in VARIANTS:
        raise ValueError(variant)
    mi = MODEL_IDENTIFIERS.get(variant, "counter")
    so = _library(mi, "MODEL_COUNTER", *DEFINES.get(variant, []))
    return _pack(f"counter_{variant}", counter_xml(variant), so, mi)


@mf.built_once
def switch_fmu(silent=False, forever=False, strict=False, record_tolerance=False):
    """``strict``: a discrete input set in Continuous-Time Mode is fmi2Error (-DSTRICT_MODES);
    ``record_tolerance``: outputs tol and tol_defined (-DRECORD_TOLERANCE)."""
    mi = ("switch_forever" if forever else "switch_silent" if silent else "switch_strict"
          if strict else "switch_tolerance" if record_tolerance else "switch")
    defines = (["NEEDS_FOREVER"] if forever else ["SILENT_EVENT_INFO"] if silent else
               ["STRICT_MODES"] if strict else ["RECORD_TOLERANCE"] if record_tolerance
               else [])
    so = _library(mi, "MODEL_SWITCH", *defines)
    return _pack(mi, switch_xml(mi, record_tolerance), so, mi)
