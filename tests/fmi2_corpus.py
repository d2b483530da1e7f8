"""The corpus of the static FMI 2.0 rules: defective copies of our real FMUs and good FMUs.

- ``DEFECTS``: one or more defects per rule of ``orchestrator.engine.validate.fmi2_rules``, each
  made by editing the modelDescription.xml of a real built HapticController.fmu or
  TableHumanPlant.fmu so that it breaks exactly that rule.
- ``make_defects(fmus, out)`` writes them; ``make_good(fmus, out)`` writes the good FMUs
  besides ours: ``RichGain.fmu``, a C FMU (the compiled gain of ``master_fmus_faulty.c``)
  whose modelDescription uses what ours do not (the independent variable, states and
  derivatives, aliases, type definitions, display units, an Enumeration, quoted and
  array names, a calculatedParameter, dependenciesKind).

As a script it prints the table of docs/ci.md, what fmpy, fmutool and our rules each
catch on the corpus:

    python tests/fmi2_corpus.py [--fmus DIR]   # DIR with the built FMUs, default: build
"""

import argparse
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from controller_fmu.core import ControllerOutput
from controller_fmu.core.params import PARAMETERS as CONTROLLER_PARAMETERS


@dataclass(frozen=True)
class Defect:
    name: str
    base: str        # 'controller' or 'plant'
    rule: str        # the one rule it breaks
    what: str        # one line for the table
    edit: object     # callable(root Element), edits in place


def _var(root, name):
    for sv in root.iter("ScalarVariable"):
        if sv.get("name") == name:
            return sv
    raise KeyError(name)


def _type(root, name):
    return next(iter(_var(root, name)))


def _set(var_name, **attrs):
    def edit(root):
        for k, v in attrs.items():
            _type(root, var_name).set(k, v)
    return edit


def _set_sv(var_name, **attrs):
    def edit(root):
        for k, v in attrs.items():
            _var(root, var_name).set(k, v)
    return edit


def _add_variables(*specs):
    """Append ScalarVariables (name, vr, causality, variability, type tag): at the end, so
    no ScalarVariable index of ModelStructure moves."""
    def edit(root):
        mv = root.find("ModelVariables")
        for name, vr, causality, variability, tag in specs:
            sv = ET.SubElement(mv, "ScalarVariable", name=name, valueReference=str(vr),
                               causality=causality, variability=variability)
            ET.SubElement(sv, tag)
    return edit


def _unknown(section, index):
    def find(root):
        for u in root.find("ModelStructure").find(section):
            if u.get("index") == str(index):
                return u
        raise KeyError((section, index))
    return find


def _drop_unknown(section, index):
    def edit(root):
        root.find("ModelStructure").find(section).remove(_unknown(section, index)(root))
    return edit


def _set_unknown(section, index, **attrs):
    def edit(root):
        for k, v in attrs.items():
            _unknown(section, index)(root).set(k, v)
    return edit


def _drop_start(name):
    def edit(root):
        del _type(root, name).attrib["start"]
    return edit


def _drop_guid(root):
    del root.attrib["guid"]


def _add_model_exchange(root):
    cs = root.find("CoSimulation")
    me = ET.Element("ModelExchange", modelIdentifier=cs.get("modelIdentifier"))
    root.insert(list(root).index(cs) + 1, me)


# HapticController: indices 1..P parameters in PARAMETERS order (Ts is 1, Kp 7, b0 9),
# P+1 v_meas and P+2 F_r_meas inputs, then the outputs (F_r_cmd first, F_h_est second);
# value references count from 0 in the same order. TableHumanPlant: 1-11 parameters
# (M is 1), 12 F_r input, 13-20 outputs.
P = len(CONTROLLER_PARAMETERS)
V_MEAS_VR, F_R_CMD, LAST_OUTPUT = P, P + 3, P + 2 + len(ControllerOutput._fields)
DEFECTS = (
    Defect("no_guid", "controller", "fmi2-guid", "no guid attribute", _drop_guid),
    Defect("negative_step", "controller", "fmi2-default-experiment",
           "DefaultExperiment stepSize=-0.01",
           lambda r: r.find("DefaultExperiment").set("stepSize", "-0.01")),
    Defect("duplicate_name", "controller", "fmi2-name-unique", "M renamed Ts (Ts exists)",
           _set_sv("M", name="Ts")),
    Defect("bad_structured_name", "controller", "fmi2-naming",
           "Ts renamed 2Ts under variableNamingConvention=structured", _set_sv("Ts", name="2Ts")),
    Defect("negative_vr", "controller", "fmi2-value-reference", "Ts valueReference=-1",
           _set_sv("Ts", valueReference="-1")),
    Defect("discrete_parameter", "controller", "fmi2-causality-variability",
           "parameter Ts variability=discrete", _set_sv("Ts", variability="discrete")),
    Defect("continuous_integer", "controller", "fmi2-continuous-real",
           "a local Integer with variability=continuous added",
           _add_variables(("counter", 1000, "local", "continuous", "Integer"))),
    Defect("two_independent", "controller", "fmi2-independent",
           "two Real independent variables added",
           _add_variables(("time", 1000, "independent", "continuous", "Real"),
                          ("time2", 1001, "independent", "continuous", "Real"))),
    Defect("calculated_parameter_initial", "controller", "fmi2-initial",
           "parameter Ts initial=calculated", _set_sv("Ts", initial="calculated")),
    Defect("parameter_without_start", "controller", "fmi2-start",
           "parameter Ts without start", _drop_start("Ts")),
    Defect("min_above_max", "controller", "fmi2-min-max", "output F_h_est min=1 max=0",
           _set("F_h_est", min="1", max="0")),
    Defect("start_outside_range", "controller", "fmi2-start-range",
           "parameter Ts start=0.01 with min=0.02 max=1", _set("Ts", min="0.02", max="1")),
    Defect("zero_nominal", "controller", "fmi2-nominal", "Ts nominal=0", _set("Ts", nominal="0")),
    Defect("negative_nominal_plant", "plant", "fmi2-nominal", "plant M nominal=-44",
           _set("M", nominal="-44")),
    Defect("undefined_unit", "controller", "fmi2-unit", "Ts unit=furlong",
           _set("Ts", unit="furlong")),
    Defect("undefined_display_unit", "controller", "fmi2-display-unit",
           "Ts displayUnit=ms (no DisplayUnit ms of s)", _set("Ts", displayUnit="ms")),
    Defect("undefined_declared_type", "controller", "fmi2-declared-type",
           "Ts declaredType=NoSuchType", _set("Ts", declaredType="NoSuchType")),
    Defect("two_parameters_one_vr", "controller", "fmi2-vr-unique",
           "parameters b0 and Kp (both N.s/m) share valueReference 6",
           _set_sv("b0", valueReference="6")),
    Defect("output_aliases_input", "controller", "fmi2-alias",
           "output F_r_cmd (N) given the valueReference of input v_meas (m/s)",
           _set_sv("F_r_cmd", valueReference=str(V_MEAS_VR))),
    Defect("output_missing", "controller", "fmi2-outputs",
           f"output {LAST_OUTPUT} missing from Outputs", _drop_unknown("Outputs", LAST_OUTPUT)),
    Defect("initial_unknown_missing", "controller", "fmi2-initial-unknowns",
           f"output {LAST_OUTPUT} missing from InitialUnknowns",
           _drop_unknown("InitialUnknowns", LAST_OUTPUT)),
    Defect("dependency_out_of_range", "controller", "fmi2-dependencies",
           f"output {F_R_CMD} dependencies=99 ({LAST_OUTPUT} variables)",
           _set_unknown("Outputs", F_R_CMD, dependencies="99")),
    Defect("dependency_on_parameter_plant", "plant", "fmi2-dependencies",
           "plant output 13 depends on parameter 5 (not a Known)",
           _set_unknown("Outputs", 13, dependencies="5")),
    Defect("dependencies_kind_count", "controller", "fmi2-dependencies-kind",
           f"output {F_R_CMD} dependencies={P + 1} dependenciesKind=\"dependent fixed\"",
           _set_unknown("Outputs", F_R_CMD, dependencies=str(P + 1),
                        dependenciesKind="dependent fixed")),
    Defect("derivative_out_of_range", "controller", "fmi2-derivative",
           "F_h_est derivative=999", _set("F_h_est", derivative="999")),
    Defect("serialize_without_get_set", "controller", "fmi2-capabilities",
           "canSerializeFMUstate=true, canGetAndSetFMUstate=false",
           lambda r: r.find("CoSimulation").set("canGetAndSetFMUstate", "false")),
    Defect("model_exchange_without_binary", "controller", "fmi2-binaries",
           "ModelExchange declared, the binaries export no fmi2GetDerivatives ...",
           _add_model_exchange),
)

BASES = {"controller": "HapticController.fmu", "plant": "TableHumanPlant.fmu"}


def edited_copy(src, dst, edit):
    """A copy of FMU ``src`` at ``dst`` with its modelDescription.xml root edited by ``edit``."""
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                edit(root)
                data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
            zout.writestr(info, data)
    return dst


def make_defects(fmus, out):
    """{defect name: path} of every defect, from the built FMUs {'controller', 'plant'}."""
    return {d.name: edited_copy(fmus[d.base], Path(out) / f"{d.name}.fmu", d.edit)
            for d in DEFECTS}


RICH_XML = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="RichGain"
  guid="{3f1d2f8e-52c4-4c1e-9d53-6c2b1f0e0a11}" generationTool="phri-cosim tests"
  variableNamingConvention="structured">
  <CoSimulation modelIdentifier="faulty" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Acceleration"><Real unit="m/s2" nominal="10" min="0"/></SimpleType>
    <SimpleType name="Mode"><Enumeration>
      <Item name="off" value="1"/><Item name="on" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="3" tolerance="1e-6" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent"
      variability="continuous"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="body.h" valueReference="1" causality="output" initial="exact">
      <Real start="1" unit="m" displayUnit="mm"/></ScalarVariable>
    <ScalarVariable name="der(body.h)" valueReference="2"><Real derivative="2" unit="m/s"/>
      </ScalarVariable>
    <ScalarVariable name="body.v" valueReference="3" causality="output" initial="exact">
      <Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="der(body.v)" valueReference="4"><Real derivative="4" unit="m/s2"/>
      </ScalarVariable>
    <ScalarVariable name="g" valueReference="5" causality="parameter" variability="fixed">
      <Real declaredType="Acceleration" start="9.81" max="100"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="6" causality="parameter" variability="tunable">
      <Real start="0.7" min="0.5" max="1"/></ScalarVariable>
    <ScalarVariable name="h_out" valueReference="1" causality="output">
      <Real unit="m"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="0" causality="input" variability="discrete">
      <Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="bounces" valueReference="1" causality="output"
      variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="wheel[1].angle" valueReference="7" initial="approx"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="'a quoted name'" valueReference="0" variability="discrete"
      initial="exact">
      <Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="g2" valueReference="8" causality="calculatedParameter"
      variability="fixed"><Real declaredType="Acceleration"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="10" dependencies="9" dependenciesKind="dependent"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="4" dependenciesKind="constant"/>
      <Unknown index="5" dependencies=""/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="4"/>
      <Unknown index="5" dependencies="6"/>
      <Unknown index="8" dependencies="2"/>
      <Unknown index="10" dependencies="9"/>
      <Unknown index="13" dependencies="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''


def make_good(out):
    """{name: path} of the good FMUs built here from generated sources (needs a C
    compiler): RichGain.fmu."""
    import master_fmus

    so = master_fmus._faulty_library()
    dst = Path(out) / "RichGain.fmu"
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", RICH_XML)
        zf.write(so, "binaries/linux64/faulty.so")
        zf.writestr("resources/fail.txt", "none 3 0.0\n")
    return {"RichGain": dst}


# -- the table of docs/ci.md ----------------------------------------------------------------

def checker_verdicts(path):
    """{checker: (flagged, detail)} for fmpy, fmutool and our rules on one FMU."""
    from fmpy.validation import validate_fmu

    from orchestrator.engine.validate import fmi2_rules
    from orchestrator.engine.validate.fmutool_check import check_fmutool

    problems = validate_fmu(str(path))
    fmutool_ok, fmutool_details = check_fmutool(str(path))
    report = fmi2_rules.check_fmu(str(path))
    return {"fmpy": (bool(problems), f"{len(problems)} problem(s)"),
            "fmutool": (not fmutool_ok, fmutool_details[0]),
            "fmi2-rules": (report.status == "failed", ", ".join(report.rule_ids) or "none")}


def table(fmus, work):
    """The markdown table and the summary lines, computed on the corpus."""
    defects = make_defects(fmus, Path(work) / "defects")
    good = {"HapticController": fmus["controller"], "TableHumanPlant": fmus["plant"]}
    if "plant_native" in fmus:
        good["TableHumanPlantNative"] = fmus["plant_native"]
    good.update(make_good(Path(work) / "good"))
    rows = ["| FMU | defect (rule it breaks) | fmpy | fmutool | our rules (ids) |",
            "| --- | --- | --- | --- | --- |"]
    caught = {"fmpy": 0, "fmutool": 0, "fmi2-rules": 0}
    exact = 0

    def mark(flag, detail):
        return f"{'**flagged**' if flag else 'passed'} ({detail})"

    for d in DEFECTS:
        v = checker_verdicts(defects[d.name])
        for k in caught:
            caught[k] += v[k][0]
        exact += v["fmi2-rules"][1] == d.rule
        rows.append(f"| `{d.name}` ({d.base}) | {d.what} (`{d.rule}`) | {mark(*v['fmpy'])} | "
                    f"{mark(*v['fmutool'])} | {mark(*v['fmi2-rules'])} |")
    good_flags = {"fmpy": 0, "fmutool": 0, "fmi2-rules": 0}
    for name, path in good.items():
        v = checker_verdicts(path)
        for k in good_flags:
            good_flags[k] += v[k][0]
        rows.append(f"| `{name}` (good) | none | {mark(*v['fmpy'])} | {mark(*v['fmutool'])} | "
                    f"{mark(*v['fmi2-rules'])} |")
    n = len(DEFECTS)
    summary = [f"Defects flagged: fmpy {caught['fmpy']} of {n}, fmutool {caught['fmutool']} "
               f"of {n}, our rules {caught['fmi2-rules']} of {n} ({exact} by exactly the "
               f"intended rule).",
               f"Good FMUs flagged: fmpy {good_flags['fmpy']} of {len(good)}, fmutool "
               f"{good_flags['fmutool']} of {len(good)}, our rules {good_flags['fmi2-rules']} "
               f"of {len(good)}."]
    return "\n".join(rows), summary


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", help="directory with the built FMUs (default: build them)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="phri_fmi2_corpus_") as work:
        if args.fmus:
            d = Path(args.fmus)
            fmus = {"controller": d / BASES["controller"], "plant": d / BASES["plant"]}
            if (d / "TableHumanPlantNative.fmu").is_file():
                fmus["plant_native"] = d / "TableHumanPlantNative.fmu"
        else:
            from orchestrator.fmukit.build import build_fmus
            fmus = build_fmus(Path(work) / "fmus")
        rows, summary = table(fmus, work)
    print(rows)
    print()
    print("\n".join(summary))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
