"""FMI 2.0 rules on the header, the unit and type definitions and ModelVariables.

Sections are those of the FMI 2.0 standard (2.2.1 fmiModelDescription, 2.2.2
UnitDefinitions, 2.2.3 TypeDefinitions, 2.2.5 DefaultExperiment, 2.2.7
ModelVariables, 2.2.9 variable naming conventions).
"""

import math
import re

from .fmi2_model import BASE_TYPE
from .fmi2_rulebase import (
    CAUSALITIES,
    INITIAL_ALLOWED,
    VARIABILITIES,
    Finding,
    Rule,
    cell,
    effective_attr,
    effective_initial,
    invalid_cell_reason,
    is_finite,
    parse_number,
)

MAX_VR = 2**32 - 1  # fmi2ValueReference is an unsigned int


def _f(rule_id, subject, message):
    return Finding(rule_id, subject, message)


def check_guid(model):
    guid = model.attrs.get("guid")
    if guid is None or not guid.strip():
        return [_f("fmi2-guid", "fmiModelDescription",
                   "no guid attribute" if guid is None else "the guid attribute is empty")]
    return []


def check_default_experiment(model):
    de = model.default_experiment
    if de is None:
        return []
    out = []
    values = {}
    for name in ("startTime", "stopTime", "tolerance", "stepSize"):
        if name in de:
            x = parse_number(de[name], "Real")
            if not is_finite(x):
                out.append(_f("fmi2-default-experiment", f"DefaultExperiment/@{name}",
                              f"{de[name]!r} is not a finite number"))
            else:
                values[name] = x
    for name in ("tolerance", "stepSize"):
        if name in values and values[name] <= 0:
            out.append(_f("fmi2-default-experiment", f"DefaultExperiment/@{name}",
                          f"{de[name]} is not > 0"))
    if "startTime" in values and "stopTime" in values and values["stopTime"] < values["startTime"]:
        out.append(_f("fmi2-default-experiment", "DefaultExperiment/@stopTime",
                      f"stopTime {de['stopTime']} is before startTime {de['startTime']}"))
    return out


def check_name_unique(model):
    seen = {}
    out = []
    for v in model.variables:
        if v.name in seen:
            out.append(_f("fmi2-name-unique", v.name,
                          f"ScalarVariable {v.index} has the name of ScalarVariable "
                          f"{seen[v.name]}"))
        else:
            seen[v.name] = v.index
    return out


# 2.2.9, variableNamingConvention = "structured" (EBNF of the standard)
_Q_CHAR = r"[A-Za-z_0-9!#$%&()*+,\-./:;<>=?@\[\]^{}|~ ]"
_ESCAPE = r"\\['\"?\\abfnrtv]"
_B_NAME = rf"(?:[A-Za-z_][A-Za-z_0-9]*|'(?:{_Q_CHAR}|{_ESCAPE})+')"
_INDICES = r"\[[0-9]+(?:,[0-9]+)*\]"
_IDENT = rf"{_B_NAME}(?:{_INDICES})?(?:\.{_B_NAME}(?:{_INDICES})?)*"
STRUCTURED_NAME = re.compile(rf"(?:{_IDENT}|der\({_IDENT}(?:,[0-9]+)?\))")


def check_naming(model):
    convention = model.attrs.get("variableNamingConvention", "flat")
    if convention not in ("flat", "structured"):
        return [_f("fmi2-naming", "fmiModelDescription/@variableNamingConvention",
                   f"{convention!r} is neither 'flat' nor 'structured'")]
    out = []
    for v in model.variables:
        if not v.name:
            out.append(_f("fmi2-naming", f"ScalarVariable {v.index}", "the name is empty"))
        elif convention == "structured" and not STRUCTURED_NAME.fullmatch(v.name):
            out.append(_f("fmi2-naming", v.name,
                          "does not parse as a structured name (2.2.9 grammar)"))
    return out


def check_value_reference(model):
    out = []
    for v in model.variables:
        vr = v.value_reference
        if vr is None:
            out.append(_f("fmi2-value-reference", v.name, "no valueReference"))
        elif not vr.strip().isdigit() or int(vr) > MAX_VR:
            out.append(_f("fmi2-value-reference", v.name,
                          f"valueReference {vr!r} is not an unsigned 32-bit integer"))
    return out


def check_causality_variability(model):
    out = []
    for v in model.variables:
        c, var = v.causality, v.variability
        if c not in CAUSALITIES:
            out.append(_f("fmi2-causality-variability", v.name, f"causality {c!r} is unknown"))
        elif var not in VARIABILITIES:
            out.append(_f("fmi2-causality-variability", v.name,
                          f"variability {var!r} is unknown"))
        elif cell(v) is None:
            out.append(_f("fmi2-causality-variability", v.name,
                          f"causality={c} with variability={var} is not allowed: "
                          f"{invalid_cell_reason(c, var)}"))
    return out


def check_continuous_real(model):
    return [_f("fmi2-continuous-real", v.name,
               f"a {v.type} variable has variability=\"continuous\""
               + ("" if "variability" in v.attrs else
                  " (no variability attribute: the schema's default is continuous)"))
            for v in model.variables
            if v.type is not None and v.type != "Real" and v.variability == "continuous"]


def check_independent(model):
    ind = [v for v in model.variables if v.causality == "independent"]
    out = []
    if len(ind) > 1:
        out.append(_f("fmi2-independent", ", ".join(v.name for v in ind),
                      f"{len(ind)} variables have causality=\"independent\""))
    out += [_f("fmi2-independent", v.name, f"the independent variable is a {v.type}")
            for v in ind if v.type != "Real"]
    return out


def check_initial(model):
    out = []
    for v in model.variables:
        c = cell(v)
        if c is None or v.initial is None:
            continue
        allowed = INITIAL_ALLOWED[c]
        if v.initial not in allowed:
            what = (f"one of {', '.join(allowed)}" if allowed
                    else "no initial attribute at all")
            out.append(_f("fmi2-initial", v.name,
                          f"initial={v.initial} with causality={v.causality}, "
                          f"variability={v.variability}: the table allows {what}"))
    return out


def check_start(model):
    out = []
    for v in model.variables:
        c = cell(v)
        if c is None or (v.initial is not None and v.initial not in INITIAL_ALLOWED[c]):
            continue  # reported by fmi2-causality-variability or fmi2-initial
        initial = effective_initial(v)
        has = v.start is not None
        if (initial in ("exact", "approx") or v.causality == "input") and not has:
            why = "causality=input" if v.causality == "input" else f"initial={initial}"
            out.append(_f("fmi2-start", v.name, f"no start value although {why}"))
        elif (initial == "calculated" or v.causality == "independent") and has:
            why = ("causality=independent" if v.causality == "independent"
                   else "initial=calculated")
            out.append(_f("fmi2-start", v.name, f"start={v.start} although {why}"))
    return out


def _bounds(model, v):
    lo = effective_attr(model, v, "min")
    hi = effective_attr(model, v, "max")
    return (lo, parse_number(lo, v.type)), (hi, parse_number(hi, v.type))


def check_min_max(model):
    out = []
    for v in model.variables:
        if v.type not in ("Real", "Integer", "Enumeration"):
            continue
        (lo_t, lo), (hi_t, hi) = _bounds(model, v)
        if lo is not None and hi is not None and lo > hi:
            out.append(_f("fmi2-min-max", v.name, f"min={lo_t} is greater than max={hi_t}"))
    return out


def check_start_range(model):
    out = []
    for v in model.variables:
        if v.type not in ("Real", "Integer", "Enumeration") or v.start is None:
            continue
        (lo_t, lo), (hi_t, hi) = _bounds(model, v)
        if lo is not None and hi is not None and lo > hi:
            continue  # reported by fmi2-min-max
        x = parse_number(v.start, v.type)
        if x is None or (isinstance(x, float) and math.isnan(x)):
            continue
        if lo is not None and x < lo:
            out.append(_f("fmi2-start-range", v.name, f"start={v.start} is below min={lo_t}"))
        if hi is not None and x > hi:
            out.append(_f("fmi2-start-range", v.name, f"start={v.start} is above max={hi_t}"))
    return out


def check_nominal(model):
    out = []
    for v in model.variables:
        if v.type != "Real":
            continue
        text = effective_attr(model, v, "nominal")
        if text is None:
            continue
        x = parse_number(text, "Real")
        if not is_finite(x) or x <= 0:
            out.append(_f("fmi2-nominal", v.name, f"nominal={text} is not a positive number"))
    for name, (tag, attrs) in model.types.items():
        text = attrs.get("nominal") if tag == "Real" else None
        x = parse_number(text, "Real")
        if text is not None and (not is_finite(x) or x <= 0):
            out.append(_f("fmi2-nominal", f"type {name}", f"nominal={text} is not positive"))
    return out


def check_unit(model):
    out = []
    holders = [(v.name, v.type, v.type_attrs) for v in model.variables]
    holders += [(f"type {n}", tag, attrs) for n, (tag, attrs) in model.types.items()]
    for subject, tag, attrs in holders:
        unit = attrs.get("unit") if tag == "Real" else None
        if unit is not None and unit not in model.units:
            out.append(_f("fmi2-unit", subject,
                          f"unit {unit!r} is not defined in UnitDefinitions"))
    return out


def check_display_unit(model):
    out = []
    holders = [(v.name, v.type, v.type_attrs, lambda a, v=v: effective_attr(model, v, a))
               for v in model.variables]
    holders += [(f"type {n}", tag, attrs, attrs.get) for n, (tag, attrs) in model.types.items()]
    for subject, tag, attrs, get in holders:
        display = attrs.get("displayUnit") if tag == "Real" else None
        if display is None:
            continue
        unit = get("unit")
        if unit is None:
            out.append(_f("fmi2-display-unit", subject,
                          f"displayUnit {display!r} without a unit to convert from"))
        elif unit in model.units and display not in model.units[unit]:
            out.append(_f("fmi2-display-unit", subject,
                          f"displayUnit {display!r} is not a DisplayUnit of unit {unit!r}"))
    return out


def check_declared_type(model):
    out = []
    for v in model.variables:
        name = v.declared_type
        if name is None:
            if v.type == "Enumeration":
                out.append(_f("fmi2-declared-type", v.name,
                              "an Enumeration variable needs a declaredType"))
            continue
        if name not in model.types:
            out.append(_f("fmi2-declared-type", v.name,
                          f"declaredType {name!r} is not a SimpleType of TypeDefinitions"))
        elif model.types[name][0] != v.type:
            out.append(_f("fmi2-declared-type", v.name,
                          f"a {v.type} variable declares type {name!r}, which is a "
                          f"{model.types[name][0]}"))
    return out


def alias_sets(model):
    """{(base type, value reference): [Variable]} for the sets of two or more."""
    sets = {}
    for v in model.variables:
        vr = v.value_reference
        if v.type is None or vr is None or not vr.strip().isdigit():
            continue
        sets.setdefault((BASE_TYPE[v.type], int(vr)), []).append(v)
    return {k: vs for k, vs in sets.items() if len(vs) > 1}


def check_vr_unique(model):
    out = []
    for (base, vr), vs in sorted(alias_sets(model).items()):
        with_start = [v for v in vs if v.variability != "constant" and v.start is not None]
        if len(with_start) > 1:
            names = ", ".join(v.name for v in with_start)
            out.append(_f("fmi2-vr-unique", names,
                          f"{len(with_start)} non-constant {base} variables with start values "
                          f"share valueReference {vr}: aliases have one value, so at most one "
                          f"of them may have a start value"))
    return out


def _value(text, type_name):
    """A start value as the value it stands for: a number, a String as written, and a
    Boolean's xs:boolean forms 1/0 as true/false."""
    if type_name == "Boolean":
        return {"1": "true", "0": "false"}.get(text, text)
    return text if type_name == "String" else parse_number(text, type_name)


def check_alias(model):
    out = []
    for (base, vr), vs in sorted(alias_sets(model).items()):
        names = ", ".join(v.name for v in vs)
        subject = f"valueReference {vr} ({base}: {names})"
        constants = [v for v in vs if v.variability == "constant"]
        if constants and len(constants) != len(vs):
            out.append(_f("fmi2-alias", subject,
                          "mixes constants with variables that change"))
        starts = {_value(v.start, v.type) for v in constants}
        if len(starts) > 1:
            out.append(_f("fmi2-alias", subject, "constant aliases with different start values"))
        if base == "Real":
            # a variable without a unit says nothing about it: only two declared units conflict
            units = {effective_attr(model, v, "unit") for v in vs} - {None}
            if len(units) > 1:
                shown = ", ".join(f"{v.name}: {effective_attr(model, v, 'unit')}" for v in vs)
                out.append(_f("fmi2-alias", subject,
                              f"aliases (one value) with different units ({shown})"))
        if any(v.causality == "independent" for v in vs):
            out.append(_f("fmi2-alias", subject, "the independent variable has an alias"))
    return out


# -- the registry: the rules in the order they run and `validate --rules` lists them

RULES = [
    Rule("fmi2-guid", "2.2.1", "guid present",
         "write the FMU's GUID (the same string the binary checks in fmi2Instantiate) "
         "into fmiModelDescription/@guid", check_guid),
    Rule("fmi2-default-experiment", "2.2.5", "DefaultExperiment values",
         "give startTime/stopTime/tolerance/stepSize as numbers with stopTime >= startTime, "
         "tolerance > 0 and stepSize > 0", check_default_experiment),
    Rule("fmi2-name-unique", "2.2.7", "variable names unique",
         "rename one of the variables: a name identifies one ScalarVariable", check_name_unique),
    Rule("fmi2-naming", "2.2.9", "names follow variableNamingConvention",
         "use names of the structured grammar (a.b[1].c, der(x), quoted 'names' for other "
         "characters) or declare variableNamingConvention=\"flat\"", check_naming),
    Rule("fmi2-value-reference", "2.2.7", "valueReference present and an unsigned int",
         "give every ScalarVariable a valueReference between 0 and 4294967295",
         check_value_reference),
    Rule("fmi2-causality-variability", "2.2.7", "causality x variability is a cell of the table",
         "pick a combination the table allows (parameter: fixed/tunable; input: "
         "discrete/continuous; output: constant/discrete/continuous; independent: continuous)",
         check_causality_variability),
    Rule("fmi2-continuous-real", "2.2.7", "only Real variables are continuous",
         "give a non-Real variable variability=\"discrete\" (or another non-continuous one)",
         check_continuous_real),
    Rule("fmi2-independent", "2.2.7", "at most one independent variable, a Real",
         "declare one Real variable with causality=\"independent\" (time), or none",
         check_independent),
    Rule("fmi2-initial", "2.2.7", "initial allowed for the causality x variability cell",
         "drop initial or use one the table allows (parameter/constant: exact; "
         "calculatedParameter, fixed/tunable local: approx/calculated; input, independent: none)",
         check_initial),
    Rule("fmi2-start", "2.2.7", "start given exactly where required",
         "give a start value when initial is exact/approx or causality is input; drop it when "
         "initial is calculated or causality is independent", check_start),
    Rule("fmi2-min-max", "2.2.7", "min <= max",
         "swap or correct min and max (of the variable or of its declaredType)", check_min_max),
    Rule("fmi2-start-range", "2.2.7", "min <= start <= max",
         "move start into [min, max] or widen the range", check_start_range),
    Rule("fmi2-nominal", "2.2.7", "nominal > 0",
         "give a positive, finite nominal (the magnitude used for scaling), or none",
         check_nominal),
    Rule("fmi2-unit", "2.2.2", "every unit defined in UnitDefinitions",
         "add <Unit name=...> to UnitDefinitions or correct the unit attribute", check_unit),
    Rule("fmi2-display-unit", "2.2.2", "every displayUnit defined for its unit",
         "add <DisplayUnit name=...> under the variable's Unit, or drop displayUnit "
         "(the standard ignores an undefined one, which is never what was meant)",
         check_display_unit),
    Rule("fmi2-declared-type", "2.2.3", "every declaredType defined and of the same type",
         "point declaredType at a SimpleType of TypeDefinitions with the variable's type element "
         "(Real to Real, Enumeration to Enumeration ...)", check_declared_type),
    Rule("fmi2-vr-unique", "2.2.7",
         "value references unique per type except aliases (at most one settable per set)",
         "give each independently settable variable (parameter, input, or with a start value) "
         "its own valueReference", check_vr_unique),
    Rule("fmi2-alias", "2.2.7", "alias sets consistent (unit, constants, independent)",
         "give the aliased variables one unit, alias constants only with constants of the same "
         "start value, and never alias the independent variable; else separate valueReferences",
         check_alias),
]
