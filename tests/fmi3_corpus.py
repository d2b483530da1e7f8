"""The corpus of the static FMI 3.0 rules: defective copies of our FMI 3.0 FMUs, and a good
FMI 3.0 FMU that uses what ours do not.

- ``DEFECTS``: one defect per rule of ``orchestrator.engine.validate.fmi3_rules``, each made by
  editing the modelDescription.xml (or the member list) of a built HapticControllerNative3.fmu
  or TableHumanPlantNative3.fmu so that it breaks exactly that rule.
- ``make_defects(fmus, out)`` writes them; ``rich_fmu(out)`` writes ``Rich3.fmu``, a
  source-code FMI 3.0 FMU whose description has arrays sized by a structural parameter, a
  Clock, Int32/Boolean/String/Binary variables, an event indicator, dependencies with kinds
  and a type definition with a display unit.

As a script it prints the table of docs/ci.md (what fmpy and our rules catch):

    python tests/fmi3_corpus.py [--fmus DIR]   # DIR with the built FMI 3.0 FMUs
"""

import argparse
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Defect:
    name: str
    base: str        # 'controller' or 'plant'
    rule: str
    what: str
    edit: object     # callable(root Element), edits in place
    drop: tuple = ()  # archive members (prefixes) left out


def _var(root, name):
    for v in root.find("ModelVariables"):
        if v.get("name") == name:
            return v
    raise KeyError(name)


def _set(var, **attrs):
    def edit(root):
        for k, v in attrs.items():
            _var(root, var).set(k, v)
    return edit


def _unset(name, attr):
    def edit(root):
        del _var(root, name).attrib[attr]
    return edit


def _add(xml):
    def edit(root):
        root.find("ModelVariables").append(ET.fromstring(xml))
    return edit


def _drop_entry(kind, name):
    def edit(root):
        vr = _var(root, name).get("valueReference")
        structure = root.find("ModelStructure")
        for e in list(structure):
            if e.tag == kind and e.get("valueReference") == vr:
                structure.remove(e)
                return
        raise KeyError((kind, name))
    return edit


def _add_entry(kind, name, **attrs):
    def edit(root):
        vr = _var(root, name).get("valueReference")
        structure = root.find("ModelStructure")
        e = ET.Element(kind, {"valueReference": vr, **attrs})
        if kind == "EventIndicator":
            structure.append(e)
        else:
            structure.insert(0, e)
    return edit


def _set_entry(kind, name, **attrs):
    def edit(root):
        vr = _var(root, name).get("valueReference")
        for e in root.find("ModelStructure"):
            if e.tag == kind and e.get("valueReference") == vr:
                e.attrib.update(attrs)
    return edit


def _vr_of(other):
    def edit(root):
        _var(root, "Ki").set("valueReference", _var(root, other).get("valueReference"))
    return edit


def _drop_token(root):
    del root.attrib["instantiationToken"]


DEFECTS = (
    Defect("no_token", "controller", "fmi3-token", "no instantiationToken", _drop_token),
    Defect("fmi2_platform_name", "controller", "fmi3-binary",
           "the binary under binaries/linux64 (FMI 2.0's name), no sources",
           lambda root: None, drop=("sources/",)),
    Defect("duplicate_name", "controller", "fmi3-names-unique", "two variables named Kp",
           _set("Ki", name="Kp")),
    Defect("shared_value_reference", "controller", "fmi3-vr-unique",
           "Ki has the value reference of the Boolean variable_impedance",
           _vr_of("variable_impedance")),
    Defect("independent_with_start", "plant", "fmi3-independent", "time has a start value",
           _set("time", start="0.0")),
    Defect("continuous_parameter", "plant", "fmi3-causality-variability",
           "a continuous parameter", _set("M", variability="continuous")),
    Defect("continuous_int32", "plant", "fmi3-continuous-float", "a continuous Int32 local",
           _add('<Int32 name="count" valueReference="900" causality="local" '
                'variability="continuous" initial="exact" start="0"/>')),
    Defect("parameter_initial_approx", "plant", "fmi3-initial", "a parameter with initial "
           "approx", _set("M", initial="approx")),
    Defect("parameter_without_start", "controller", "fmi3-start", "a parameter without start",
           _unset("Kp", "start")),
    Defect("int32_start_not_integer", "plant", "fmi3-start-value", "seed start 1.5",
           _set("seed", start="1.5")),
    Defect("structural_parameter_no_start", "plant", "fmi3-structural-parameter",
           "a structuralParameter without start",
           _add('<UInt64 name="n" valueReference="901" causality="structuralParameter" '
                'variability="fixed"/>')),
    Defect("dimension_of_a_float", "plant", "fmi3-dimension",
           "an array sized by a Float64 parameter",
           _add('<Float64 name="arr" valueReference="902" causality="local" '
                'variability="continuous" initial="calculated"><Dimension valueReference="0"/>'
                '</Float64>')),
    Defect("clock_without_interval_variability", "controller", "fmi3-clocks",
           "a Clock without intervalVariability",
           _add('<Clock name="tick" valueReference="903" causality="input"/>')),
    Defect("unit_not_defined", "plant", "fmi3-unit-defined", "M in lb, which is not defined",
           _set("M", unit="lb")),
    Defect("declared_type_missing", "plant", "fmi3-declared-type",
           "M of a declaredType that is not defined", _set("M", declaredType="Mass")),
    Defect("derivative_of_nothing", "plant", "fmi3-derivative-ref",
           "der(x)'s derivative names no variable", _set("der(x)", derivative="99999")),
    Defect("output_not_listed", "controller", "fmi3-structure-output",
           "an output missing from ModelStructure/Output", _drop_entry("Output", "F_r_cmd")),
    Defect("state_derivative_not_listed", "plant", "fmi3-structure-derivative",
           "der(v) missing from ContinuousStateDerivative",
           _drop_entry("ContinuousStateDerivative", "der(v)")),
    Defect("initial_unknown_missing", "plant", "fmi3-structure-initial-unknown",
           "x_des missing from InitialUnknown", _drop_entry("InitialUnknown", "x_des")),
    Defect("event_indicator_parameter", "plant", "fmi3-structure-event-indicator",
           "a parameter as EventIndicator", _add_entry("EventIndicator", "M")),
    Defect("dependency_on_nothing", "controller", "fmi3-dependencies",
           "an output depending on value reference 12345",
           _set_entry("Output", "F_r_cmd", dependencies="12345")),
)

BASES = {"controller": "HapticControllerNative3.fmu", "plant": "TableHumanPlantNative3.fmu"}


def edited_copy(src, dst, edit, drop=()):
    """A copy of FMU ``src`` at ``dst``: its description edited by ``edit``, the members under
    ``drop`` left out; with ``drop``, binaries/x86_64-linux is renamed binaries/linux64."""
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if any(info.filename.startswith(p) for p in drop):
                continue
            data = zin.read(info)
            name = info.filename
            if name == "modelDescription.xml":
                root = ET.fromstring(data)
                edit(root)
                data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
            elif drop and name.startswith("binaries/x86_64-linux/"):
                name = name.replace("x86_64-linux", "linux64", 1)
            zout.writestr(name, data)
    return dst


def make_defects(fmus, out):
    """{defect name: path}, from the built FMI 3.0 FMUs {'controller', 'plant'}."""
    return {d.name: edited_copy(fmus[d.base], Path(out) / f"{d.name}.fmu", d.edit, d.drop)
            for d in DEFECTS}


RICH_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Rich3" instantiationToken="{rich-3}">
  <ModelExchange modelIdentifier="Rich3"/>
  <CoSimulation modelIdentifier="Rich3" hasEventMode="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions><Float64Type name="Length" unit="m" displayUnit="mm"/></TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed"
            start="3"/>
    <Float64 name="h" valueReference="2" declaredType="Length" initial="exact" start="1 2 3">
      <Dimension valueReference="1"/>
    </Float64>
    <Float64 name="der(h)" valueReference="3" derivative="2"><Dimension valueReference="1"/>
    </Float64>
    <Float64 name="g" valueReference="4" causality="parameter" variability="fixed" start="9.81"
             min="0"/>
    <Float64 name="z" valueReference="5" causality="output"/>
    <Int32 name="count" valueReference="6" causality="output" variability="discrete"/>
    <Boolean name="on" valueReference="7" causality="input" start="true"/>
    <String name="label" valueReference="8" causality="parameter" variability="fixed">
      <Start value="a"/></String>
    <Binary name="blob" valueReference="9" causality="parameter" variability="fixed">
      <Start value="00ff"/></Binary>
    <Float64 name="fixedSize" valueReference="10" causality="parameter" variability="tunable"
             start="0 0"><Dimension start="2"/></Float64>
    <Clock name="tick" valueReference="11" causality="input" intervalVariability="triggered"/>
    <Int32 name="ticks" valueReference="12" causality="output" variability="discrete"
           clocks="11"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="5" dependencies="2 7" dependenciesKind="dependent fixed"/>
    <Output valueReference="6"/>
    <Output valueReference="12"/>
    <ContinuousStateDerivative valueReference="3"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="3"/>
    <EventIndicator valueReference="5"/>
  </ModelStructure>
</fmiModelDescription>
"""


def rich_fmu(out):
    """Rich3.fmu: a good FMI 3.0 description (sources only) using what ours do not."""
    dst = Path(out) / "Rich3.fmu"
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dst, "w") as zf:
        zf.writestr("modelDescription.xml", RICH_MD)
        zf.writestr("sources/rich3.c", "/* the description is what is checked */\n")
    return dst


def checker_verdicts(path):
    """{checker: set of what it flags}: fmpy's problem count and our rule ids."""
    from fmpy.validation import validate_fmu

    from orchestrator.engine.validate import fmi3_rules

    try:
        problems = validate_fmu(str(path))
    except Exception as exc:  # fmpy cannot read it at all
        problems = [str(exc)]
    status, findings, _, _ = fmi3_rules.check_fmu(str(path))
    return {"fmpy": len(problems), "fmi3-rules": sorted({f.rule for f in findings})}


def table(fmus, work):
    defects = make_defects(fmus, work)
    verdicts = {d.name: checker_verdicts(defects[d.name]) for d in DEFECTS}
    lines = ["| defect | rule | fmpy | fmi3-rules |", "| --- | --- | --- | --- |"]
    for d in DEFECTS:
        v = verdicts[d.name]
        lines.append(f"| {d.what} | `{d.rule}` | {'caught' if v['fmpy'] else 'missed'} | "
                     f"{'caught' if v['fmi3-rules'] == [d.rule] else v['fmi3-rules']} |")
    fmpy_caught = sum(v["fmpy"] > 0 for v in verdicts.values())
    ours = sum(verdicts[d.name]["fmi3-rules"] == [d.rule] for d in DEFECTS)
    lines.append(f"\nfmpy catches {fmpy_caught} of {len(DEFECTS)}; fmi3-rules {ours} of "
                 f"{len(DEFECTS)}.")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus", help="directory with the built FMI 3.0 FMUs (default: build)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as work:
        if args.fmus:
            fmus = {role: Path(args.fmus) / name for role, name in BASES.items()}
        else:
            from orchestrator.fmukit.native_controller import NATIVE_CONTROLLER
            from orchestrator.fmukit.native_fmi3 import build_native_fmu3
            from orchestrator.fmukit.native_plant import NATIVE_PLANT

            fmus = {"controller": build_native_fmu3(NATIVE_CONTROLLER, work, "cc"),
                    "plant": build_native_fmu3(NATIVE_PLANT, work, "cc")}
        print(table(fmus, Path(work) / "defects"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
