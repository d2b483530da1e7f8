"""FMI 2.0 rules on ModelStructure (2.2.8), derivatives (2.2.7), the interface
capability flags (3.3.1, 4.3.1) and what the archive ships (2.3).
"""

import re

from .fmi2_rulebase import Finding, Rule, effective_initial

DEPENDENCY_KINDS = ("dependent", "constant", "fixed", "tunable", "discrete")
BOOLEAN_VALUES = ("true", "false", "1", "0")
BINARY_SUFFIXES = (".so", ".dll", ".dylib")

# the functions of fmi2Functions.h an FMU must export for what it declares (2.1, 3.2, 4.2)
COMMON_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString")
INTERFACE_FUNCTIONS = {
    "CoSimulation": ("fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus",
                     "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"),
    "ModelExchange": ("fmi2EnterEventMode", "fmi2NewDiscreteStates",
                      "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep",
                      "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives",
                      "fmi2GetEventIndicators", "fmi2GetContinuousStates",
                      "fmi2GetNominalsOfContinuousStates"),
}
CAPABILITY_FUNCTIONS = {
    "canGetAndSetFMUstate": ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate"),
    "canSerializeFMUstate": ("fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
                             "fmi2DeSerializeFMUstate"),
    "providesDirectionalDerivative": ("fmi2GetDirectionalDerivative",),
    "canInterpolateInputs": ("fmi2SetRealInputDerivatives",),
}


def _f(rule_id, subject, message):
    return Finding(rule_id, subject, message)


def _true(attrs, name):
    return attrs.get(name, "false") in ("true", "1")


def _listed(model, unknowns):
    """[(Unknown, Variable or None)] for a ModelStructure list."""
    return [(u, model.variable(u.index)) for u in unknowns]


def check_outputs(model):
    out = []
    seen = set()
    for u, v in _listed(model, model.outputs):
        if v is None:
            out.append(_f("fmi2-outputs", f"Outputs/Unknown index={u.index}",
                          f"index {u.index!r} is not a ScalarVariable index "
                          f"(1..{len(model.variables)})"))
        elif v.causality != "output":
            out.append(_f("fmi2-outputs", v.name,
                          f"listed in Outputs (index {u.index}) but causality={v.causality}"))
        elif v.index in seen:
            out.append(_f("fmi2-outputs", v.name, f"listed twice in Outputs (index {u.index})"))
        else:
            seen.add(v.index)
    out += [_f("fmi2-outputs", v.name, f"an output (index {v.index}) missing from Outputs")
            for v in model.variables if v.causality == "output" and v.index not in seen]
    return out


def _states(model):
    """Indices of the continuous states: the variables the listed derivatives point to."""
    states = set()
    for _, v in _listed(model, model.derivatives):
        target = model.variable(v.type_attrs.get("derivative")) if v is not None else None
        if target is not None:
            states.add(target.index)
    return states


def check_derivative(model):
    out = []
    for v in model.variables:
        ref = v.type_attrs.get("derivative")
        if ref is None:
            continue
        target = model.variable(ref)
        if v.type != "Real":
            out.append(_f("fmi2-derivative", v.name, "derivative attribute on a non-Real"))
        elif target is None:
            out.append(_f("fmi2-derivative", v.name,
                          f"derivative={ref!r} is not a ScalarVariable index "
                          f"(1..{len(model.variables)})"))
        elif target.index == v.index:
            out.append(_f("fmi2-derivative", v.name, "is declared its own derivative"))
        elif target.type != "Real":
            out.append(_f("fmi2-derivative", v.name,
                          f"derivative={ref} points to {target.name}, a {target.type}"))
    seen = set()
    for u, v in _listed(model, model.derivatives):
        if v is None:
            out.append(_f("fmi2-derivative", f"Derivatives/Unknown index={u.index}",
                          f"index {u.index!r} is not a ScalarVariable index"))
        elif "derivative" not in v.type_attrs:
            out.append(_f("fmi2-derivative", v.name,
                          "listed in Derivatives but has no derivative attribute"))
        elif v.index in seen:
            out.append(_f("fmi2-derivative", v.name, "listed twice in Derivatives"))
        seen.add(getattr(v, "index", None))
    return out


def required_initial_unknowns(model):
    """ScalarVariable indices InitialUnknowns must list (2.2.8): outputs and, of the
    states and derivatives, those with initial approx/calculated, and calculatedParameters."""
    required = set()
    for v in model.variables:
        if v.causality == "output" and effective_initial(v) in ("approx", "calculated"):
            required.add(v.index)
        if v.causality == "calculatedParameter":
            required.add(v.index)
    candidates = _states(model) | {v.index for _, v in _listed(model, model.derivatives)
                                   if v is not None}
    for i in candidates:
        if effective_initial(model.variables[i - 1]) in ("approx", "calculated"):
            required.add(i)
    return required


def check_initial_unknowns(model):
    out = []
    listed = []
    for u, v in _listed(model, model.initial_unknowns):
        if v is None:
            out.append(_f("fmi2-initial-unknowns", f"InitialUnknowns/Unknown index={u.index}",
                          f"index {u.index!r} is not a ScalarVariable index"))
        else:
            listed.append(v.index)
    required = required_initial_unknowns(model)
    names = {v.index: v.name for v in model.variables}
    out += [_f("fmi2-initial-unknowns", names[i], f"missing from InitialUnknowns (index {i})")
            for i in sorted(required - set(listed))]
    out += [_f("fmi2-initial-unknowns", names[i],
               f"listed in InitialUnknowns (index {i}) but is not an initial unknown")
            for i in sorted(set(listed) - required)]
    dupes = sorted({i for i in listed if listed.count(i) > 1})
    out += [_f("fmi2-initial-unknowns", names[i], "listed twice in InitialUnknowns")
            for i in dupes]
    if not dupes and listed != sorted(listed):
        out.append(_f("fmi2-initial-unknowns", "InitialUnknowns",
                      "not ordered by ScalarVariable index"))
    return out


def _lists(model):
    return (("Outputs", model.outputs), ("Derivatives", model.derivatives),
            ("InitialUnknowns", model.initial_unknowns))


def _known(list_name, v, states):
    """Whether ``v`` may be a Known of an Unknown of ``list_name`` (2.2.8)."""
    if v.causality in ("input", "independent"):
        return True
    if list_name == "InitialUnknowns":
        return effective_initial(v) == "exact"
    return v.index in states


def check_dependencies(model):
    out = []
    states = _states(model)
    for list_name, unknowns in _lists(model):
        for u, v in _listed(model, unknowns):
            if u.dependencies is None or v is None:
                continue
            subject = f"{v.name} ({list_name})"
            tokens = u.dependencies.split()
            bad = [t for t in tokens if model.variable(t) is None]
            if bad:
                out.append(_f("fmi2-dependencies", subject,
                              f"dependencies {' '.join(bad)} not ScalarVariable indices "
                              f"(1..{len(model.variables)})"))
                continue
            indices = [int(t) for t in tokens]
            if indices != sorted(set(indices)):
                out.append(_f("fmi2-dependencies", subject,
                              f"dependencies {u.dependencies!r} are not strictly ascending"))
            for i in indices:
                k = model.variables[i - 1]
                if k.index == v.index:
                    out.append(_f("fmi2-dependencies", subject, "depends on itself"))
                elif not _known(list_name, k, states):
                    out.append(_f("fmi2-dependencies", subject,
                                  f"depends on {k.name} (index {i}, causality={k.causality}), "
                                  f"which is not a Known of {list_name}"))
    return out


def check_dependencies_kind(model):
    out = []
    for list_name, unknowns in _lists(model):
        for u in unknowns:
            if u.dependencies_kind is None:
                continue
            v = model.variable(u.index)
            subject = f"{v.name if v else 'index ' + str(u.index)} ({list_name})"
            kinds = u.dependencies_kind.split()
            if u.dependencies is None:
                out.append(_f("fmi2-dependencies-kind", subject,
                              "dependenciesKind without dependencies"))
                continue
            n = len(u.dependencies.split())
            if len(kinds) != n:
                out.append(_f("fmi2-dependencies-kind", subject,
                              f"{len(kinds)} dependenciesKind for {n} dependencies"))
            bad = [k for k in kinds if k not in DEPENDENCY_KINDS]
            if bad:
                out.append(_f("fmi2-dependencies-kind", subject,
                              f"unknown dependenciesKind {' '.join(bad)}"))
    return out


_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")


def check_capabilities(model):
    out = []
    for iface, attrs in model.interfaces.items():
        mi = attrs.get("modelIdentifier")
        if mi is None or not _C_IDENTIFIER.fullmatch(mi):
            out.append(_f("fmi2-capabilities", f"{iface}/@modelIdentifier",
                          f"{mi!r} is not a C identifier (it prefixes the binary's functions "
                          f"and names the binary)"))
        for name, value in attrs.items():
            if (name.startswith(("can", "needs", "provides")) and
                    value not in BOOLEAN_VALUES):
                out.append(_f("fmi2-capabilities", f"{iface}/@{name}",
                              f"{value!r} is not a boolean"))
        order = attrs.get("maxOutputDerivativeOrder")
        if order is not None and not order.strip().isdigit():
            out.append(_f("fmi2-capabilities", f"{iface}/@maxOutputDerivativeOrder",
                          f"{order!r} is not a non-negative integer"))
        if _true(attrs, "canSerializeFMUstate") and not _true(attrs, "canGetAndSetFMUstate"):
            out.append(_f("fmi2-capabilities", iface,
                          "canSerializeFMUstate=true but canGetAndSetFMUstate is false: only a "
                          "state got with fmi2GetFMUstate can be serialised"))
    events = model.attrs.get("numberOfEventIndicators")
    if events is not None and not events.strip().isdigit():
        out.append(_f("fmi2-capabilities", "fmiModelDescription/@numberOfEventIndicators",
                      f"{events!r} is not a non-negative integer"))
    return out


def required_functions(iface, attrs):
    names = list(COMMON_FUNCTIONS) + list(INTERFACE_FUNCTIONS[iface])
    for flag, functions in CAPABILITY_FUNCTIONS.items():
        if _true(attrs, flag):
            names += functions
    if iface == "CoSimulation" and (attrs.get("maxOutputDerivativeOrder") or "0").strip() not in (
            "0", ""):
        names.append("fmi2GetRealOutputDerivatives")
    return list(dict.fromkeys(names))


def _exports(data, function):
    """Whether a shared library names ``function`` as a symbol string (ELF and PE export
    names are NUL-terminated; Mach-O ones carry a leading underscore)."""
    return (function.encode() + b"\0") in data or (b"_" + function.encode() + b"\0") in data


def check_binaries(model):
    out = []
    for iface, attrs in model.interfaces.items():
        mi = attrs.get("modelIdentifier") or ""
        binaries = [m for m in model.members
                    if m.startswith("binaries/") and m.count("/") == 2
                    and m.rsplit("/", 1)[1] in {mi + s for s in BINARY_SUFFIXES}]
        sources = model.source_files.get(iface, [])
        missing_sources = [s for s in sources if f"sources/{s}" not in model.members]
        if not binaries and not sources:
            out.append(_f("fmi2-binaries", iface,
                          f"no binaries/<platform>/{mi}.so|.dll|.dylib and no SourceFiles"))
        complete = []  # the binaries that export every function the interface needs
        for member in binaries if model.archive is not None else []:
            data = model.archive(member)
            missing = [fn for fn in required_functions(iface, attrs) if not _exports(data, fn)]
            if missing:
                shown = ", ".join(missing[:4]) + (" ..." if len(missing) > 4 else "")
                out.append(_f("fmi2-binaries", member,
                              f"does not export {len(missing)} function(s) {iface} with its "
                              f"declared capabilities needs: {shown}"))
            else:
                complete.append(member)
        # SourceFiles is "only meaningful for source code FMUs" (fmi2ModelDescription.xsd):
        # beside a complete binary, absent sources are a warning
        out += [Finding("fmi2-binaries", f"{iface}/SourceFiles/File {s}",
                        f"listed but sources/{s} is not in the archive"
                        + (f" (the FMU runs from {complete[0]}; SourceFiles is only "
                           "meaningful for a source code FMU)" if complete else ""),
                        warning=bool(complete)) for s in missing_sources]
    return out


# -- the registry: the rules in the order they run and `validate --rules` lists them

RULES = [
    Rule("fmi2-outputs", "2.2.8", "ModelStructure/Outputs lists every output once",
         "list each causality=\"output\" variable once in <Outputs> (by its ScalarVariable "
         "index) and nothing else", check_outputs),
    Rule("fmi2-derivative", "2.2.7, 2.2.8", "derivative references and Derivatives",
         "make Real/@derivative the ScalarVariable index of the state's (Real) variable, and "
         "list in <Derivatives> only variables that have a derivative attribute", check_derivative),
    Rule("fmi2-initial-unknowns", "2.2.8", "ModelStructure/InitialUnknowns complete",
         "list in <InitialUnknowns>, ascending by index, exactly the outputs, states and "
         "derivatives with initial approx/calculated and the calculatedParameters",
         check_initial_unknowns),
    Rule("fmi2-dependencies", "2.2.8", "dependencies in range, ascending, Knowns only",
         "list as dependencies the ascending ScalarVariable indices of Knowns only (inputs, "
         "states, the independent variable; at initialisation also initial=exact variables)",
         check_dependencies),
    Rule("fmi2-dependencies-kind", "2.2.8", "dependenciesKind matches dependencies",
         "give dependenciesKind only with dependencies, one kind per dependency, each of "
         "dependent/constant/fixed/tunable/discrete", check_dependencies_kind),
    Rule("fmi2-capabilities", "3.3.1, 4.3.1", "capability flags well formed and consistent",
         "write the flags as true/false, a valid C identifier as modelIdentifier, and set "
         "canSerializeFMUstate only together with canGetAndSetFMUstate", check_capabilities),
    Rule("fmi2-binaries", "2.3", "a binary or the sources for each declared interface",
         "ship binaries/<platform>/<modelIdentifier>.so|.dll|.dylib exporting the functions the "
         "declared interface and capabilities need (or the listed sources), or drop the "
         "declaration",
         check_binaries),
]
