"""Static FMI 3.0 rules: ``phri-cosim validate``'s ``fmi3-rules`` check.

The rules where FMI 3.0 differs from FMI 2.0 (and so from ``fmi2_rules``): the
instantiation token, value references unique across all types, the independent variable,
the causality x variability x initial table of section 2.4.7.4 (with
``structuralParameter``), start values per type (String and Binary as ``<Start>``
elements), array dimensions, clocks, and the ModelStructure of section 2.4.8 (``Output``,
``ContinuousStateDerivative``, ``InitialUnknown``, ``EventIndicator``, all by value
reference), units and declared types, and a binary per platform tuple. Each rule has an
id (``fmi3-...``), the section of the FMI 3.0 standard and a fix; a finding names the
variable. Clocks are checked, and also reported as a warning: the master does not run
clocked FMUs (its pre-flight check refuses them).

FMI 2.0 FMUs are not checked by these rules (status ``not-checked``).
"""

import math

from .fmi2_model import ModelDescriptionUnreadable
from .fmi2_rulebase import Finding, Rule
from .fmi3_model import FLOAT_TYPES, INT_RANGE, read_fmu3

CHECK_ID = "fmi3-rules"
LIB_EXTENSIONS = (".so", ".dll", ".dylib")

# 2.4.7.4: A exact; B approx or calculated (default calculated); C exact, approx or
# calculated (default calculated); D (input) start, no initial; E (independent) neither
CELLS = {
    ("parameter", "fixed"): "A", ("parameter", "tunable"): "A",
    ("structuralParameter", "fixed"): "A", ("structuralParameter", "tunable"): "A",
    ("calculatedParameter", "fixed"): "B", ("calculatedParameter", "tunable"): "B",
    ("input", "discrete"): "D", ("input", "continuous"): "D",
    ("output", "constant"): "A", ("output", "discrete"): "C", ("output", "continuous"): "C",
    ("local", "constant"): "A", ("local", "fixed"): "B", ("local", "tunable"): "B",
    ("local", "discrete"): "C", ("local", "continuous"): "C",
    ("independent", "continuous"): "E",
}
INITIAL_ALLOWED = {"A": ("exact",), "B": ("approx", "calculated"),
                   "C": ("exact", "approx", "calculated"), "D": (), "E": ()}
INITIAL_DEFAULT = {"A": "exact", "B": "calculated", "C": "calculated", "D": None, "E": None}
CAUSALITIES = ("parameter", "calculatedParameter", "structuralParameter", "input", "output",
               "local", "independent")
DEPENDENCY_KINDS = ("independent", "constant", "fixed", "tunable", "discrete", "dependent")
INTERVAL_VARIABILITIES = ("constant", "fixed", "tunable", "changing", "countdown", "triggered")


def _f(rule_id, subject, message, warning=False):
    return Finding(rule_id, subject, message, warning)


def cell(var):
    return CELLS.get((var.causality, var.variability))


def effective_initial(var):
    c = cell(var)
    if c is None or c in ("D", "E"):
        return None
    return var.initial if var.initial is not None else INITIAL_DEFAULT[c]


def _ordinary(var):
    """Not a Clock and not a structuralParameter: the table rules' variables."""
    return var.type != "Clock" and var.causality != "structuralParameter"


def _parse(type_, text):
    """A start/min/max text as a value of ``type_``, or None when it does not parse."""
    if text is None:
        return None
    words = text.split()
    if not words:
        return None
    try:
        if type_ in FLOAT_TYPES:
            return [float(w) for w in words]
        if type_ in INT_RANGE:
            return [int(w) for w in words]
        if type_ == "Boolean":
            if any(w not in ("true", "false", "1", "0") for w in words):
                return None
            return [w in ("true", "1") for w in words]
    except ValueError:
        return None
    return [text]


# -- the header and the interfaces ------------------------------------------------------------

def check_token(model):
    token = model.attrs.get("instantiationToken")
    if token is None or not token.strip():
        return [_f("fmi3-token", "fmiModelDescription",
                   "no instantiationToken" if token is None else "instantiationToken is empty")]
    return []


def check_binary(model):
    if not model.interfaces:
        return [_f("fmi3-binary", "fmiModelDescription", "no CoSimulation, ModelExchange or "
                   "ScheduledExecution element")]
    out = []
    has_sources = any(m.startswith("sources/") for m in model.members)
    for name, attrs in model.interfaces.items():
        ident = attrs.get("modelIdentifier")
        libs = [m for m in model.members if m.startswith("binaries/") and m.count("/") == 2
                and "-" in m.split("/")[1]  # a platform tuple: x86_64-linux
                and m.rsplit("/", 1)[1] in {f"{ident}{e}" for e in LIB_EXTENSIONS}]
        if not libs and not has_sources:
            fmi2_style = [m for m in model.members
                          if m.split("/")[1:2] in (["linux64"], ["win64"], ["darwin64"])]
            out.append(_f("fmi3-binary", name,
                          f"no binaries/<platform tuple>/{ident}.so|.dll|.dylib and no sources/"
                          + (f" ({fmi2_style[0]} is an FMI 2.0 platform name)"
                             if fmi2_style else "")))
    return out


# -- ModelVariables ----------------------------------------------------------------------------

def check_names(model):
    seen, out = set(), []
    for v in model.variables:
        if v.name in seen:
            out.append(_f("fmi3-names-unique", v.name, "a second variable has this name"))
        seen.add(v.name)
    return out


def check_vr_unique(model):
    out = []
    for vr, vs in model.by_vr().items():
        if vr is None:
            out += [_f("fmi3-vr-unique", v.name, "no valueReference") for v in vs]
            continue
        try:
            if not 0 <= int(vr) <= 2**32 - 1:
                raise ValueError
        except ValueError:
            out += [_f("fmi3-vr-unique", v.name, f"valueReference {vr!r} is not a 32-bit "
                       "unsigned integer") for v in vs]
            continue
        if len(vs) > 1:
            out.append(_f("fmi3-vr-unique", vs[1].name,
                          f"valueReference {vr} is also {vs[0].name!r} ({vs[0].type}); "
                          f"this one is {vs[1].type}"))
    return out


def check_independent(model):
    ind = [v for v in model.variables if v.causality == "independent"]
    out = [_f("fmi3-independent", v.name, f"a second independent variable (the first is "
              f"{ind[0].name!r})") for v in ind[1:]]
    for v in ind[:1]:
        if v.type not in FLOAT_TYPES:
            out.append(_f("fmi3-independent", v.name, f"the independent variable is {v.type}"))
        for attr in ("start", "initial"):
            if attr in v.attrs:
                out.append(_f("fmi3-independent", v.name,
                              f"the independent variable has {attr}={v.attrs[attr]!r}"))
    return out


def check_cells(model):
    out = []
    for v in model.variables:
        if not _ordinary(v) or v.causality == "independent":
            continue
        if v.causality not in CAUSALITIES:
            out.append(_f("fmi3-causality-variability", v.name,
                          f"unknown causality {v.causality!r}"))
        elif cell(v) is None:
            out.append(_f("fmi3-causality-variability", v.name,
                          f"causality {v.causality} with variability {v.variability} is not "
                          "a cell of the table"))
    return out


def check_continuous(model):
    return [_f("fmi3-continuous-float", v.name, f"a {v.type} variable cannot be continuous")
            for v in model.variables
            if v.variability == "continuous" and v.type not in FLOAT_TYPES]


def check_initial(model):
    out = []
    for v in model.variables:
        c = cell(v)
        if not _ordinary(v) or c is None or v.initial is None or c == "E":
            continue
        if v.initial not in INITIAL_ALLOWED[c]:
            allowed = ", ".join(INITIAL_ALLOWED[c]) or "none (no initial attribute)"
            out.append(_f("fmi3-initial", v.name,
                          f"initial={v.initial!r} with causality {v.causality} and "
                          f"variability {v.variability}; allowed: {allowed}"))
    return out


def check_start(model):
    out = []
    for v in model.variables:
        c = cell(v)
        if not _ordinary(v) or c is None or c == "E":
            continue
        init = effective_initial(v)
        needs = c == "D" or init in ("exact", "approx")
        if needs and v.start is None:
            out.append(_f("fmi3-start", v.name, f"no start value (causality {v.causality}"
                          + (f", initial {init}" if init else "") + ")"))
        elif init == "calculated" and v.start is not None:
            out.append(_f("fmi3-start", v.name,
                          f"start={v.start!r} with initial calculated"))
    return out


def check_start_value(model):
    out = []
    for v in model.variables:
        if v.start is None or v.type in ("String", "Binary", "Clock"):
            continue
        values = _parse(v.type, v.start)
        if values is None:
            out.append(_f("fmi3-start-value", v.name,
                          f"start={v.start!r} is not a {v.type} value"))
            continue
        lo_hi = INT_RANGE.get(v.type)
        if lo_hi and any(not lo_hi[0] <= x <= lo_hi[1] for x in values):
            out.append(_f("fmi3-start-value", v.name, f"start={v.start!r} is outside the "
                          f"range of {v.type}"))
            continue
        for bound, bad in (("min", lambda x, b: x < b), ("max", lambda x, b: x > b)):
            b = _parse(v.type, _attr(model, v, bound))
            if b and any(bad(x, b[0]) for x in values if not (isinstance(x, float)
                                                               and math.isnan(x))):
                out.append(_f("fmi3-start-value", v.name,
                              f"start={v.start!r} is beyond {bound}={b[0]!r}"))
    return out


def _attr(model, var, name):
    if name in var.attrs:
        return var.attrs[name]
    declared = model.types.get(var.attrs.get("declaredType"))
    return declared[1].get(name) if declared else None


def check_structural(model):
    out = []
    for v in model.variables:
        if v.causality != "structuralParameter":
            continue
        if v.variability not in ("fixed", "tunable"):
            out.append(_f("fmi3-structural-parameter", v.name,
                          f"variability {v.variability}; a structural parameter is fixed or "
                          "tunable"))
        if v.initial not in (None, "exact"):
            out.append(_f("fmi3-structural-parameter", v.name, f"initial={v.initial!r}"))
        if v.start is None:
            out.append(_f("fmi3-structural-parameter", v.name, "no start value"))
    return out


def check_dimensions(model):
    out = []
    vrs = model.by_vr()
    for v in model.variables:
        for i, d in enumerate(v.dimensions, 1):
            where = f"{v.name} Dimension {i}"
            if ("start" in d) == ("valueReference" in d):
                out.append(_f("fmi3-dimension", where, "needs exactly one of start and "
                              "valueReference"))
            elif "start" in d:
                size = _parse("UInt64", d["start"])
                if not size or len(size) != 1:
                    out.append(_f("fmi3-dimension", where, f"start={d['start']!r} is not an "
                                  "integer >= 0"))
            else:
                ref = vrs.get(d["valueReference"], [])
                if not ref:
                    out.append(_f("fmi3-dimension", where, f"valueReference "
                                  f"{d['valueReference']} is no variable"))
                elif ref[0].type != "UInt64" or not (
                        ref[0].causality == "structuralParameter"
                        or ref[0].variability == "constant"):
                    out.append(_f("fmi3-dimension", where, f"valueReference "
                                  f"{d['valueReference']} is {ref[0].name!r} ({ref[0].type}, "
                                  f"{ref[0].causality}), not a UInt64 structuralParameter or "
                                  "constant"))
    return out


def check_clocks(model):
    out = []
    vrs = model.by_vr()
    clocks = [v for v in model.variables if v.type == "Clock"]
    for v in clocks:
        if v.variability != "discrete":
            out.append(_f("fmi3-clocks", v.name, f"a Clock with variability {v.variability}"))
        if v.causality not in ("input", "output", "local"):
            out.append(_f("fmi3-clocks", v.name, f"a Clock with causality {v.causality}"))
        if v.attrs.get("intervalVariability") not in INTERVAL_VARIABILITIES:
            out.append(_f("fmi3-clocks", v.name, "intervalVariability is "
                          f"{v.attrs.get('intervalVariability')!r}, not one of "
                          f"{', '.join(INTERVAL_VARIABILITIES)}"))
    for v in model.variables:
        for ref in (v.attrs.get("clocks") or "").split():
            if not any(c.type == "Clock" for c in vrs.get(ref, [])):
                out.append(_f("fmi3-clocks", v.name, f"clocks names {ref}, which is no Clock"))
    if clocks or "ScheduledExecution" in model.interfaces:
        out.append(_f("fmi3-clocks", clocks[0].name if clocks else "ScheduledExecution",
                      f"{len(clocks)} Clock variable(s)"
                      + (" and Scheduled Execution" if "ScheduledExecution" in model.interfaces
                         else "")
                      + ": phri-cosim's master does not run clocked FMUs (it refuses them "
                        "before the run)", warning=True))
    return out


def check_units(model):
    out = []
    subjects = [(v.name, v.attrs) for v in model.variables]
    subjects += [(f"type {name}", attrs) for name, (_, attrs) in model.types.items()]
    for subject, attrs in subjects:
        unit = attrs.get("unit")
        if unit is not None and unit not in model.units:
            out.append(_f("fmi3-unit-defined", subject, f"unit {unit!r} is not defined"))
        shown = attrs.get("displayUnit")
        if shown is not None and unit in model.units and shown not in model.units[unit]:
            out.append(_f("fmi3-unit-defined", subject,
                          f"displayUnit {shown!r} is not a DisplayUnit of {unit!r}"))
    return out


def check_declared_type(model):
    out = []
    for v in model.variables:
        name = v.attrs.get("declaredType")
        if name is None:
            continue
        declared = model.types.get(name)
        if declared is None:
            out.append(_f("fmi3-declared-type", v.name, f"declaredType {name!r} is not defined"))
        elif declared[0] != v.type:
            out.append(_f("fmi3-declared-type", v.name,
                          f"declaredType {name!r} is a {declared[0]}Type, the variable a "
                          f"{v.type}"))
    return out


def check_derivative_ref(model):
    out = []
    vrs = model.by_vr()
    for v in model.variables:
        ref = v.attrs.get("derivative")
        if ref is None:
            continue
        target = vrs.get(ref, [])
        if v.type not in FLOAT_TYPES:
            out.append(_f("fmi3-derivative-ref", v.name, f"a {v.type} cannot be a derivative"))
        elif not target or target[0].type not in FLOAT_TYPES:
            out.append(_f("fmi3-derivative-ref", v.name, f"derivative={ref!r} is "
                          + (f"{target[0].name!r} ({target[0].type})" if target
                             else "no variable")))
    return out


# -- ModelStructure -----------------------------------------------------------------------------

def _entry_var(model, entry):
    found = model.by_vr().get(entry.value_reference, [])
    return found[0] if found else None


def check_outputs(model):
    out = []
    listed = {}
    for e in model.entries("Output"):
        v = _entry_var(model, e)
        if v is None:
            out.append(_f("fmi3-structure-output", f"Output {e.value_reference}",
                          "no variable has this valueReference"))
        elif v.causality != "output":
            out.append(_f("fmi3-structure-output", v.name, f"listed as Output but its "
                          f"causality is {v.causality}"))
        elif v.name in listed:
            out.append(_f("fmi3-structure-output", v.name, "listed twice"))
        if v is not None:
            listed[v.name] = e
    for v in model.variables:
        if v.causality == "output" and v.name not in listed:
            out.append(_f("fmi3-structure-output", v.name, "an output not listed in "
                          "ModelStructure/Output"))
    return out


def check_state_derivatives(model):
    out = []
    listed = set()
    for e in model.entries("ContinuousStateDerivative"):
        v = _entry_var(model, e)
        if v is None or "derivative" not in v.attrs:
            out.append(_f("fmi3-structure-derivative",
                          v.name if v else f"ContinuousStateDerivative {e.value_reference}",
                          "not a variable with a derivative attribute" if v
                          else "no variable has this valueReference"))
        else:
            listed.add(v.name)
    if "ModelExchange" in model.interfaces:
        for v in model.variables:
            if "derivative" in v.attrs and v.variability == "continuous" \
                    and v.name not in listed:
                out.append(_f("fmi3-structure-derivative", v.name, "a state derivative not "
                              "listed as ContinuousStateDerivative"))
    return out


def check_initial_unknowns(model):
    out = []
    vrs = model.by_vr()
    required = {}
    for v in model.variables:
        init = effective_initial(v)
        if init in ("approx", "calculated") and v.causality in (
                "output", "calculatedParameter") and "clocks" not in v.attrs:  # not clocked
            required[v.name] = v
    if "ModelExchange" in model.interfaces:  # the states and their derivatives
        for der in model.variables:
            if "derivative" not in der.attrs or der.variability != "continuous":
                continue
            for v in (der, *vrs.get(der.attrs.get("derivative"), [])[:1]):
                if effective_initial(v) in ("approx", "calculated"):
                    required[v.name] = v
    listed = set()
    for e in model.entries("InitialUnknown"):
        v = _entry_var(model, e)
        if v is None:
            out.append(_f("fmi3-structure-initial-unknown", f"InitialUnknown "
                          f"{e.value_reference}", "no variable has this valueReference"))
            continue
        if v.name not in required:
            out.append(_f("fmi3-structure-initial-unknown", v.name,
                          f"listed as InitialUnknown but it is not an unknown of "
                          f"Initialization Mode (causality {v.causality}, initial "
                          f"{effective_initial(v)})"))
        listed.add(v.name)
    out += [_f("fmi3-structure-initial-unknown", name, "an unknown of Initialization Mode "
               "not listed as InitialUnknown") for name in required if name not in listed]
    return out


def check_event_indicators(model):
    out = []
    entries = model.entries("EventIndicator")
    if entries and "ModelExchange" not in model.interfaces:
        out.append(_f("fmi3-structure-event-indicator", "ModelStructure",
                      f"{len(entries)} EventIndicator(s) in an FMU without Model Exchange"))
    for e in entries:
        v = _entry_var(model, e)
        if v is None:
            out.append(_f("fmi3-structure-event-indicator", f"EventIndicator "
                          f"{e.value_reference}", "no variable has this valueReference"))
        elif v.type not in FLOAT_TYPES or v.variability != "continuous" \
                or v.causality not in ("local", "output"):
            out.append(_f("fmi3-structure-event-indicator", v.name,
                          f"an EventIndicator must be a continuous Float local or output, "
                          f"this is a {v.variability} {v.type} {v.causality}"))
    return out


def check_dependencies(model):
    out = []
    vrs = model.by_vr()
    for e in model.structure:
        v = _entry_var(model, e)
        subject = v.name if v else f"{e.kind} {e.value_reference}"
        deps = (e.dependencies or "").split()
        kinds = None if e.dependencies_kind is None else e.dependencies_kind.split()
        for d in deps:
            if d not in vrs:
                out.append(_f("fmi3-dependencies", subject, f"depends on valueReference {d}, "
                              "which is no variable"))
        if kinds is not None:
            if e.dependencies is None:
                out.append(_f("fmi3-dependencies", subject, "dependenciesKind without "
                              "dependencies"))
            elif len(kinds) != len(deps):
                out.append(_f("fmi3-dependencies", subject, f"{len(deps)} dependencies but "
                              f"{len(kinds)} dependenciesKind"))
            out += [_f("fmi3-dependencies", subject, f"unknown dependency kind {k!r}")
                    for k in kinds if k not in DEPENDENCY_KINDS]
    return out


# -- the registry: the rules in the order they run and `validate --rules` lists them

RULES = [
    Rule("fmi3-token", "2.4.1", "instantiationToken present",
         "write the token the binary checks in fmi3Instantiate* into "
         "fmiModelDescription/@instantiationToken", check_token),
    Rule("fmi3-binary", "2.5.1", "a binary or sources for every interface",
         "ship binaries/<platform tuple>/<modelIdentifier>.so|.dll|.dylib (FMI 3.0 tuples such "
         "as x86_64-linux, not FMI 2.0's linux64) or the sources/", check_binary),
    Rule("fmi3-names-unique", "2.4.7", "variable names unique",
         "give every variable its own name", check_names),
    Rule("fmi3-vr-unique", "2.4.7", "value references unique across all types",
         "give every variable its own valueReference: in FMI 3.0 they are unique over all "
         "variables, not per type as in FMI 2.0", check_vr_unique),
    Rule("fmi3-independent", "2.4.7.4", "at most one independent variable, a float",
         "declare one variable with causality independent, of type Float64 (or Float32), "
         "without start and initial", check_independent),
    Rule("fmi3-causality-variability", "2.4.7.4", "causality x variability allowed",
         "use a combination of the table of section 2.4.7.4 (e.g. a fixed output is a "
         "calculatedParameter, an input is discrete or continuous)", check_cells),
    Rule("fmi3-continuous-float", "2.4.7.4", "only Float32/Float64 are continuous",
         "make the variable discrete, or a Float64", check_continuous),
    Rule("fmi3-initial", "2.4.7.4", "initial allowed for the cell",
         "drop initial or use one the table allows for this causality and variability",
         check_initial),
    Rule("fmi3-start", "2.4.7.4", "start where required, none where not allowed",
         "give start for initial exact/approx and inputs; drop it for initial calculated",
         check_start),
    Rule("fmi3-start-value", "2.4.7.5", "start parses for its type, within min/max",
         "write the start value in the variable's type (Boolean: true/false), within its "
         "range, min and max", check_start_value),
    Rule("fmi3-structural-parameter", "2.4.7.4",
         "structural parameters fixed or tunable with a start",
         "give the structuralParameter variability fixed or tunable, initial exact and a start "
         "value", check_structural),
    Rule("fmi3-dimension", "2.4.7.5", "array dimensions: a size or a structural parameter",
         "give each <Dimension> either start (an integer >= 0) or the valueReference of a "
         "UInt64 structuralParameter or constant", check_dimensions),
    Rule("fmi3-clocks", "2.4.7.5", "clocks well formed (the master does not run them)",
         "give a Clock variability discrete, causality input, output or local and an "
         "intervalVariability; list only Clock value references in clocks", check_clocks),
    Rule("fmi3-unit-defined", "2.4.2", "units and display units are defined",
         "add the Unit (and its DisplayUnit) to UnitDefinitions, or drop the attribute",
         check_units),
    Rule("fmi3-declared-type", "2.4.3", "declaredType exists and has the same type",
         "name a type definition of the variable's own type (Float64Type for a Float64)",
         check_declared_type),
    Rule("fmi3-derivative-ref", "2.4.7.5", "derivative names a float variable",
         "set derivative to the valueReference of the state (a Float variable)",
         check_derivative_ref),
    Rule("fmi3-structure-output", "2.4.8", "every output listed once as Output",
         "list each variable of causality output once in ModelStructure/Output, and nothing "
         "else", check_outputs),
    Rule("fmi3-structure-derivative", "2.4.8",
         "ContinuousStateDerivative lists the "
         "state derivatives",
         "list each continuous variable with a derivative attribute "
         "as ContinuousStateDerivative (Model Exchange), and only those", check_state_derivatives),
    Rule("fmi3-structure-initial-unknown", "2.4.8",
         "InitialUnknown lists exactly the "
         "unknowns of Initialization Mode",
         "list as InitialUnknown the outputs (not clocked) "
         "and calculatedParameters with initial approx or calculated and (Model Exchange) the "
         "states and state derivatives with initial approx or calculated; nothing else",
         check_initial_unknowns),
    Rule("fmi3-structure-event-indicator", "2.4.8",
         "EventIndicator names a continuous "
         "float of a Model Exchange FMU",
         "list as EventIndicator only continuous Float "
         "variables (local or output), in a Model Exchange FMU", check_event_indicators),
    Rule("fmi3-dependencies", "2.4.8", "dependencies name variables, kinds match",
         "list valueReferences of existing variables in dependencies, and one kind of "
         f"{', '.join(DEPENDENCY_KINDS)} per dependency in dependenciesKind", check_dependencies),
]


assert len({r.id for r in RULES}) == len(RULES), "duplicate rule id"


# -- the check ----------------------------------------------------------------------------------

def format_finding(finding):
    r = next(r for r in RULES if r.id == finding.rule)
    return (f"{finding.subject}: {finding.message} [{r.id}, FMI 3.0 section {r.section}; "
            f"fix: {r.fix}]")


def check_fmu(path):
    """(status, findings, warnings, note): status passed, failed or not-checked."""
    try:
        model = read_fmu3(path)
    except ModelDescriptionUnreadable as exc:
        return "failed", [], [], f"cannot read the FMU: {exc}"
    if model.fmi_version != "3.0":
        return ("not-checked", [], [], f"FMI {model.fmi_version}: not checked by these rules "
                "(they are the FMI 3.0 rules)")
    found = [f for r in RULES for f in r.check(model)]
    findings = [f for f in found if not f.warning]
    warnings = [f for f in found if f.warning]
    said = f", {len(warnings)} warning(s)" if warnings else ""
    if findings:
        ids = sorted({f.rule for f in findings})
        return ("failed", findings, warnings, f"{len(findings)} violation(s) of {len(ids)} "
                f"rule(s): {', '.join(ids)}{said}")
    return "passed", [], warnings, f"{len(RULES)} rules, 0 violations{said}"


def check(path):
    """``validate``'s adapter: (passed, details, {rules, skipped})."""
    status, findings, warnings, note = check_fmu(path)
    details = ([note] + [format_finding(f) for f in findings]
               + ["warning: " + format_finding(f) for f in warnings])
    return (status != "failed", details,
            {"rules": sorted({f.rule for f in findings}), "skipped": status == "not-checked"})


def rules_table():
    width = max(len(r.id) for r in RULES)
    lines = [f"{'rule':<{width}}  {'FMI 3.0':<12}  what it checks / fix"]
    for r in RULES:
        lines.append(f"{r.id:<{width}}  {'§' + r.section:<12}  {r.title}")
        lines.append(f"{'':<{width}}  {'':<12}  fix: {r.fix}")
    lines.append(f"{len(RULES)} rules")
    return "\n".join(lines)
