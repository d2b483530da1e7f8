"""TableHumanPlantNative.fmu: the plant in C, built by ``phri-cosim build``.

The C source in ``plant_fmu/native/`` is the twin of ``plant_fmu/core``: ``table_plant.c``
holds the equations of ``plant.py`` (table, virtual human, actuator, sensors) and the
splitmix64 + Box-Muller noise of ``rng.py``, ``plant_scenario.c`` the scenario parsing
and the minimum-jerk reference of ``scenario.py``, written in the same operation order so
that, compiled with ``-ffp-contract=off``, it gives the Python plant's outputs bit for bit;
``fmi2_plant.c`` maps it onto the FMI 2.0 layer both native FMUs compile in
(``native_common/``, see ``native.py``: the error model of the pythonfmu shell,
``orchestrator/fmukit/shell.py``), ``fmi2_plant_state.c`` writes and reads its FMU
states and ``fmi2_plant_me.c`` is its Model Exchange interface: the same plant as a sampled-data
system, sampled every ``Ts`` by time events, the table's motion integrated by the host.

Nothing numeric is hard-coded in C. At build time this module writes
``phri_plant_generated.h`` from the Python tables:

- the parameters' names, defaults (as exact hexadecimal doubles) and rules from
  ``plant_fmu.core.params.PARAMETERS``, the value references of the slave;
- the shipped scenarios' waypoints (read with ``load_scenario``);
- the constants ``MAX_HISTORY``, ``_EPS`` (plant.py), ``MAX_DELAY`` (params.py),
  ``MAX_DURATION``, ``MAX_ABS_POSITION``, ``MAX_WAYPOINTS`` (scenario.py) and the
  shell's communication-time tolerance.

``modelDescription.xml`` is the pythonfmu slave's own description
(``TableHumanPlantSlave.to_xml()``: same variables, value references, units,
start values, ModelStructure and DefaultExperiment) with the model identifier,
GUID and capabilities of this FMU (``orchestrator/fmukit/native.py`` compiles it and
writes the archive), plus what Model Exchange needs (``ME_VARIABLES`` after the slave's
value references: the sample period ``Ts`` and the derivatives of the states ``x`` and
``v``; the ``ModelExchange`` element; ``Derivatives`` in the ModelStructure). The
build fails with a message naming the parameter when ``PARAMETERS`` gains a parameter
the C code does not implement.
"""

import copy
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from controller_fmu.core.params import PARAMETERS as CONTROLLER_PARAMETERS

from ..engine.units import base_unit_attributes
from .native import NativeBuildError, NativeFMU, build_native_fmu, c_double, c_string

MODEL_IDENTIFIER = "TableHumanPlantNative"
HERE = Path(__file__).resolve().parents[2] / "plant_fmu" / "native"  # the C sources
SOURCES = ("table_plant.c", "plant_scenario.c", "fmi2_plant.c", "fmi2_plant_me.c",
           "fmi2_plant_state.c")
HEADERS = ("table_plant.h", "fmi2_plant.h")
GENERATED = "phri_plant_generated.h"
# the Real parameters the C code implements (PARAMETERS' order is the FMU's)
C_REAL_PARAMETERS = ("M", "Kp_h", "Kd_h", "F_h_max", "human_delay", "act_delay", "act_tau",
                     "v_noise", "F_noise")
RULES = {"pos": "p", "nonneg": "n", "delay": "d"}
# as Model Exchange the plant samples at the controller's period (its default Ts)
SAMPLE_PERIOD = CONTROLLER_PARAMETERS["Ts"][0]
# Model Exchange's variables, after the slave's: (name, kind, index, attributes, Real
# attributes); kind T the sample period, D a derivative (of the state named in "derivative")
ME_VARIABLES = (
    ("Ts", "T", 0, {"causality": "parameter", "variability": "fixed", "description":
                    "sample period of the actuator, the virtual human and the sensors when "
                    "used as Model Exchange (in co-simulation the communication step is)"},
     {"start": repr(SAMPLE_PERIOD), "unit": "s"}),
    ("der(x)", "D", 0, {"causality": "local", "variability": "continuous",
                        "description": "table velocity, the derivative of x"},
     {"unit": "m/s", "derivative": "x"}),
    ("der(v)", "D", 1, {"causality": "local", "variability": "continuous",
                        "description": "table acceleration (F_h + F_r_act) / M (2.5)"},
     {"unit": "m/s2", "derivative": "v"}),
)


def _slave_variables():
    """(name, kind, index) per value reference, from the pythonfmu slave's registration."""
    from pythonfmu import Integer, Real, String
    from pythonfmu.enums import Fmi2Causality

    from plant_fmu.slave import TableHumanPlantSlave

    slave = TableHumanPlantSlave(instance_name="phri-native-build")
    variables = []
    counts = {"P": 0, "I": 0, "S": 0, "U": 0, "O": 0}
    for vr, var in sorted(slave.vars.items()):
        if var.causality == Fmi2Causality.parameter:
            kind = ("P" if isinstance(var, Real) else "I" if isinstance(var, Integer)
                    else "S" if isinstance(var, String) else None)
        elif var.causality == Fmi2Causality.input:
            kind = "U"
        elif var.causality == Fmi2Causality.output:
            kind = "O"
        else:
            kind = None
        if kind is None:
            raise NativeBuildError(f"the plant slave's variable {var.name!r} has a type or "
                                   "causality the native plant does not implement")
        variables.append((vr, var.name, kind, counts[kind]))
        counts[kind] += 1
    if [vr for vr, *_ in variables] != list(range(len(variables))):
        raise NativeBuildError("the plant slave's value references are not 0..n-1")
    return slave, variables


def _all_variables():
    """The slave's (vr, name, kind, index), then Model Exchange's."""
    _, variables = _slave_variables()
    n = len(variables)
    return variables + [(n + i, name, kind, index)
                        for i, (name, kind, index, _, _) in enumerate(ME_VARIABLES)]


def add_model_exchange(root):
    """Make the description ``root`` (the co-simulation one) describe both interfaces."""
    cs = root.find("CoSimulation")
    me = Element("ModelExchange", {k: v for k, v in cs.attrib.items() if k in (
        "modelIdentifier", "needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess",
        "canNotUseMemoryManagementFunctions", "canGetAndSetFMUstate",
        "canSerializeFMUstate")})
    me.set("completedIntegratorStepNotNeeded", "true")
    me.append(copy.deepcopy(cs.find("SourceFiles")))
    root.insert(list(root).index(cs), me)  # ModelExchange comes first (the XSD's order)
    root.set("numberOfEventIndicators", "0")
    variables = root.find("ModelVariables")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}  # 1-based, as FMI counts
    n = len(variables)
    for i, (name, _, _, attrs, real) in enumerate(ME_VARIABLES):
        var = SubElement(variables, "ScalarVariable", {"name": name,
                                                        "valueReference": str(n + i), **attrs})
        real = dict(real)
        if "derivative" in real:
            real["derivative"] = str(index[real["derivative"]])
        SubElement(var, "Real", real)
        index[name] = n + i + 1
    units = root.find("UnitDefinitions")
    defined = {u.get("name") for u in units}
    for _, _, _, _, real in ME_VARIABLES:
        if real["unit"] not in defined:
            unit = SubElement(units, "Unit", name=real["unit"])
            SubElement(unit, "BaseUnit", base_unit_attributes(real["unit"]))
            defined.add(real["unit"])
    units[:] = sorted(units, key=lambda u: u.get("name"))
    structure = root.find("ModelStructure")
    derivatives = Element("Derivatives")
    initial = structure.find("InitialUnknowns")
    for name, kind, *_ in ME_VARIABLES:
        if kind == "D":
            SubElement(derivatives, "Unknown", index=str(index[name]))
            SubElement(initial, "Unknown", index=str(index[name]))
    structure.insert(list(structure).index(initial), derivatives)


def generated_header(guid):
    """Text of phri_plant_generated.h (see the module docstring)."""
    from orchestrator.fmukit.shell import TIME_TOL
    from plant_fmu.core import PARAMETERS, PlantOutputs, load_scenario, shipped_scenarios
    from plant_fmu.core import params as params_module
    from plant_fmu.core import plant as plant_module
    from plant_fmu.core import scenario as scenario_module

    reals = [n for n, spec in PARAMETERS.items() if spec[2] in RULES]
    others = {n: spec[2] for n, spec in PARAMETERS.items() if spec[2] not in RULES}
    if tuple(reals) != C_REAL_PARAMETERS or others != {"seed": "seed", "scenario": "scenario"}:
        new = sorted(set(PARAMETERS) - set(C_REAL_PARAMETERS) - {"seed", "scenario"})
        raise NativeBuildError(
            "plant_fmu.core.PARAMETERS no longer matches the native plant's C code "
            f"(expected Real parameters {list(C_REAL_PARAMETERS)} then seed and scenario, got "
            f"{list(PARAMETERS)}{'; not implemented in C: ' + ', '.join(new) if new else ''}): "
            "implement them in plant_fmu/native/table_plant.c")
    variables = _all_variables()
    outputs = [name for _, name, kind, _ in variables if kind == "O"]
    if outputs != list(PlantOutputs._fields):
        raise NativeBuildError(f"plant outputs {outputs} differ from the C code's "
                               f"{list(PlantOutputs._fields)}")
    lines = [
        "/* Generated by orchestrator/fmukit/native_plant.py from the Python plant's tables:",
        " * do not edit. */",
        "#ifndef PHRI_PLANT_GENERATED_H",
        "#define PHRI_PLANT_GENERATED_H",
        "#include <stddef.h>",
        f"#define PHRI_MODEL_IDENTIFIER {c_string(MODEL_IDENTIFIER)}",
        f"#define PHRI_GUID {c_string(guid)}",
        f"#define PHRI_EPS ({c_double(plant_module._EPS)})",
        f"#define PHRI_MAX_HISTORY ({c_double(plant_module.MAX_HISTORY)})",
        f"#define PHRI_MAX_DELAY ({c_double(params_module.MAX_DELAY)})",
        f"#define PHRI_MAX_DURATION ({c_double(scenario_module.MAX_DURATION)})",
        f"#define PHRI_MAX_ABS_POSITION ({c_double(scenario_module.MAX_ABS_POSITION)})",
        f"#define PHRI_MAX_WAYPOINTS {int(scenario_module.MAX_WAYPOINTS)}",
        f"#define PHRI_MIN_SEGMENT ({c_double(scenario_module.MIN_SEGMENT)})",
        f"#define PHRI_TIME_TOL ({c_double(TIME_TOL)})",
        "",
        "/* Real parameters, in PARAMETERS order */",
        f"#define PHRI_N_REAL {len(reals)}",
        "enum { " + ", ".join(f"PHRI_P_{n}" for n in reals) + " };",
        "static const char *const PHRI_REAL_NAMES[PHRI_N_REAL] = {"
        + ", ".join(c_string(n) for n in reals) + "};",
        "static const double PHRI_REAL_DEFAULTS[PHRI_N_REAL] = {",
        *[f"    {c_double(PARAMETERS[n][0])}," for n in reals],
        "};",
        "/* p: > 0, n: >= 0, d: in [0, MAX_DELAY] */",
        "static const char PHRI_REAL_RULES[PHRI_N_REAL] = {"
        + ", ".join(f"'{RULES[PARAMETERS[n][2]]}'" for n in reals) + "};",
        f"#define PHRI_SEED_DEFAULT {int(PARAMETERS['seed'][0])}",
        f"#define PHRI_SCENARIO_DEFAULT {c_string(PARAMETERS['scenario'][0])}",
    ]
    inputs = [(name, idx) for _, name, kind, idx in variables if kind == "U"]
    if [n for n, _ in inputs] != ["F_r"]:
        raise NativeBuildError(f"plant inputs {[n for n, _ in inputs]}, the C code has F_r only")
    from plant_fmu.slave import INPUTS

    lines += [
        f"#define PHRI_F_R_START ({c_double(INPUTS[0][3])})",
        f"#define PHRI_TS_DEFAULT ({c_double(SAMPLE_PERIOD)})",
        "",
        "/* variables by value reference: P Real parameter, I Integer parameter (seed),",
        " * S String parameter (scenario), U Real input, O Real output, T the sample period",
        " * (Model Exchange), D a state derivative; index in its group */",
        f"#define PHRI_N_VARS {len(variables)}",
        "static const struct { const char *name; char kind; int index; } "
        "PHRI_VARS[PHRI_N_VARS] = {",
        *[f"    {{{c_string(name)}, '{kind}', {idx}}}, /* vr {vr} */"
          for vr, name, kind, idx in variables],
        "};",
        "static const char *const PHRI_OUTPUT_NAMES[] = {"
        + ", ".join(c_string(n) for n in outputs) + "};",
        "",
        "/* shipped scenarios (plant_fmu/core/scenarios/NAME.toml) */",
    ]
    names = shipped_scenarios()
    for i, name in enumerate(names):
        sc = load_scenario(name)
        lines.append(f"static const double PHRI_SCENARIO_{i}_T[] = {{"
                     + ", ".join(c_double(t) for t, _ in sc.waypoints) + "};")
        lines.append(f"static const double PHRI_SCENARIO_{i}_X[] = {{"
                     + ", ".join(c_double(x) for _, x in sc.waypoints) + "};")
    lines += [
        f"#define PHRI_N_SHIPPED {len(names)}",
        f"#define PHRI_SHIPPED_NAMES {c_string(', '.join(names))}",
        "static const struct { const char *name; size_t n; const double *t; const double *x; } "
        "PHRI_SHIPPED[PHRI_N_SHIPPED] = {",
        *[f"    {{{c_string(name)}, {len(load_scenario(name).waypoints)}, "
          f"PHRI_SCENARIO_{i}_T, PHRI_SCENARIO_{i}_X}},"
          for i, name in enumerate(names)],
        "};",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def build_native_plant(out_dir, compiler, win64_compiler=None):
    """Compile the C plant and write ``out_dir/TableHumanPlantNative.fmu`` (linux64, and
    win64 with ``win64_compiler``); returns its path, raises ``NativeBuildError``."""
    return build_native_fmu(NATIVE_PLANT, out_dir, compiler, win64_compiler)


NATIVE_PLANT = NativeFMU(
    model_identifier=MODEL_IDENTIFIER, source_dir=HERE, sources=SOURCES, headers=HEADERS,
    generated=GENERATED, generation_tool="phri-cosim plant_fmu/native (C)",
    description_note="; native C implementation, the same equations and noise as "
                     "TableHumanPlant",
    slave=_slave_variables, header=generated_header, extend=add_model_exchange)
