"""Pre-flight check: everything that can be known about a system before any FMU runs.

Checked, per component: the FMU can be read, FMI 2.0 or 3.0 (3.0: no clocks; its
Float64, Int32, Boolean and String variables are the engine's Real, Integer, Boolean and
String, ``fmi3_types``, so types are compared across the standards), the interface it is run through
(CoSimulation, or ModelExchange integrated by the master: the report says which), a
binary for this platform, the SSD connectors against the FMU's variables, the
parameter bindings (variable exists, can be set, value fits its type), the
communication step against the FMU's default step; per connection: both ends
exist, output -> input, same type, same unit (``orchestrator.engine.units``: 'N.s/m'
and 'kg/s' agree, 'mm' and 'm' do not), no input driven twice;
unconnected inputs (a warning naming the start value used); direct-feedthrough
loops (an error naming the loop when every dependency in it is declared, a
warning when some are undeclared); the step against the stop time.

``preflight`` returns a ``PreflightReport``: a table (``report.table()``),
``errors``/``warnings``, the coerced start values per component for the master,
and ``raise_for_errors()``, which raises a ``PreflightError`` listing every
failed check.

A batch host checks the same system for every run; only its parameter bindings differ.
A ``PreflightCache`` passed as ``cache=`` keeps what depends on the system and the
FMU files only (each component's checks, the connection checks, the feedthrough loops
and the Gauss-Seidel order) and replays it, so a report is the same, check for check
and in the same order, as one made without it; the bindings, the unconnected inputs'
values and the stop time are checked for every run.
"""

import math
import os

from .errors import ConfigError, PreflightError, SystemDescriptionError
from .fmi3_types import type_label
from .fmu import SSV_TYPE_OF, FMUModel, coerce_value, fmi_version_of
from .grid import fixed_step_components, too_many_steps, whole_steps
from .interfaces import (
    DEFAULT_SOLVER,
    MODEL_EXCHANGE,
    choose_interface,
    requested_interfaces,
)
from .master import NUMERIC
from .order import feedthrough_loops, gauss_seidel_order
from .records import field, record
from .units import compare_units

OK, WARNING, ERROR = "ok", "warning", "error"
RUNS = ("2.0", "3.0")  # the FMI versions the master runs
SETTABLE = ("parameter", "input")


@record
class Check:
    item: str
    check: str
    status: str
    detail: str = ""


@record
class PreflightReport:
    checks: list = field(default_factory=list)
    start_values: dict = field(default_factory=dict)  # component -> {variable: value}
    models: dict = field(default_factory=dict)
    order: list | None = None
    interfaces: dict = field(default_factory=dict)  # component -> CoSimulation|ModelExchange
    requested: dict = field(default_factory=dict)  # component -> interface the user asked for
    solver: str = "CVode"  # of the Model Exchange components

    def add(self, item, check, status, detail=""):
        self.checks.append(Check(item, check, status, detail))

    @property
    def errors(self):
        return [c for c in self.checks if c.status == ERROR]

    @property
    def warnings(self):
        return [c for c in self.checks if c.status == WARNING]

    @property
    def ok(self):
        return not self.errors

    def table(self):
        """The checks as a fixed-width text table."""
        rows = [("status", "item", "check", "detail")]
        rows += [(c.status.upper() if c.status != OK else "ok", c.item, c.check, c.detail)
                 for c in self.checks]
        widths = [max(len(r[i]) for r in rows) for i in range(3)]
        lines = []
        for i, r in enumerate(rows):
            lines.append("  ".join(r[j].ljust(widths[j]) for j in range(3)) + "  " + r[3])
            if i == 0:
                lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 6)
        n_e, n_w = len(self.errors), len(self.warnings)
        lines.append(f"{n_e} error(s), {n_w} warning(s)")
        return "\n".join(lines)

    def as_list(self):
        return [{"item": c.item, "check": c.check, "status": c.status, "detail": c.detail}
                for c in self.checks]

    def raise_for_errors(self):
        if self.errors:
            lines = "\n".join(f"  - {c.item}: {c.check}: {c.detail}" for c in self.errors)
            raise PreflightError(f"pre-flight check failed with {len(self.errors)} error(s):\n"
                                 f"{lines}")


class PreflightCache:
    """What ``preflight`` found about a system that the next run's bindings cannot change,
    keyed by everything it was computed from (component name, FMU file and its size and
    modification time, connectors, step, interface, solver; the connections and the
    models). A batch host keeps one for its life; a run host runs one run at a time."""

    def __init__(self):
        self._components = {}  # key -> (checks, model, interface)
        self._system = {}  # key -> (value, the models it was computed from)

    @staticmethod
    def component_key(report, name, comp, step):
        try:
            st = os.stat(comp.file)
        except (OSError, TypeError):
            return None  # not cached: the check itself reports the file
        connectors = tuple((c.name, c.kind, c.type, c.unit) for c in comp.connectors)
        return (name, comp.file, st.st_size, st.st_mtime_ns, connectors, step,
                report.requested.get(name), report.solver)

    def component(self, report, name, comp, step):
        """``_check_component``, replayed from the cache when its inputs are the same."""
        key = self.component_key(report, name, comp, step)
        hit = self._components.get(key) if key is not None else None
        if hit is None:
            first = len(report.checks)
            model = _check_component(report, name, comp, step)
            if key is None or model is None:  # a failure is checked again next time
                return model
            hit = (report.checks[first:], model, report.interfaces.get(name))
            self._components[key] = hit
            return model
        checks, model, interface = hit
        report.checks.extend(checks)
        if interface is not None:
            report.interfaces[name] = interface
        return model

    def system_part(self, what, system, models, compute):
        """``compute()`` once per (``what``, components, connections, models): its value."""
        key = (what, tuple(system.components), tuple(system.connections),
               tuple((n, id(m)) for n, m in models.items()))
        hit = self._system.get(key)
        if hit is None:
            hit = self._system[key] = (compute(), tuple(models.values()))  # ids kept alive
        return hit[0]


def _names(vars_):
    return ", ".join(v.name for v in vars_) or "(none)"


def _suggest(name, candidates):
    import difflib  # only for a name that is not found

    close = difflib.get_close_matches(name, list(candidates), n=3)
    return f"; did you mean {', '.join(close)}?" if close else ""


def step_relation(step, default, tol=1e-9):
    """How ``step`` relates to an FMU's default step: "equals", "is N x", "is 1/N of", or None.

    A step that is a whole multiple or a whole fraction of the default keeps the FMU's
    sample instants on the communication grid, so it is not warned about.
    """
    ratio = step / default
    n = round(ratio)
    if n == 1 and abs(ratio - 1.0) <= tol:
        return "equals"
    if n >= 2 and abs(ratio - n) <= tol * n:
        return f"is {n} x"
    if ratio < 1.0:
        m = round(1.0 / ratio)
        if m >= 2 and abs(1.0 / ratio - m) <= tol * m:
            return f"is 1/{m} of"
    return None


def _suggest_settable(name, model, list_all=True):
    """Close matches among the variables a user can set (parameters, inputs); when none is
    close, the list of them, so that a typo never ends the search."""
    settable = [v.name for v in model.md.modelVariables
                if v.causality in SETTABLE and v.variability != "constant"]
    import difflib

    close = difflib.get_close_matches(name, settable, n=3, cutoff=0.5)
    lowered = [n for n in settable if n.lower() == name.lower() and n not in close]
    close = lowered + close
    if close:
        return f"; did you mean {', '.join(close[:3])}?"
    if not list_all:
        return ""
    return f"; its settable variables: {', '.join(settable) or '(none)'}"


def _check_component(report, name, comp, step):
    try:
        version = fmi_version_of(comp.file)
        if version in RUNS:
            model = FMUModel.load(comp.file)
            model.unzipdir  # noqa: B018 (extracted now: a corrupt archive fails here, not later)
    except (SystemDescriptionError, OSError) as exc:
        report.add(name, "FMU file", ERROR, str(exc))
        return None
    fname = os.path.basename(comp.file)
    if version not in RUNS:
        report.add(name, "FMU file", OK, fname)
        report.add(name, "FMI version", ERROR,
                   f"{fname} is FMI {version}; the master runs FMI 2.0 and FMI 3.0 FMUs "
                   "(Co-Simulation and Model Exchange): export the model as one")
        return None
    report.add(name, "FMU file", OK, f"{fname} (sha256 {model.sha256[:12]})")
    report.add(name, "FMI version", OK, version)
    clocks = [n for n, t in model.fmi3_types.items() if t == "Clock"]
    if clocks:
        report.add(name, "clocks", ERROR,
                   f"{fname} has {len(clocks)} Clock variable(s) ({', '.join(clocks[:3])}): "
                   "the master does not activate FMI 3.0 clocks; export the model without "
                   "clocks or run it in a clock-aware importer")
        return None
    try:
        interface = choose_interface(model, report.requested.get(name), name)
    except ConfigError as exc:
        report.add(name, "interface", ERROR, str(exc))
        return None
    report.interfaces[name] = interface
    if interface == MODEL_EXCHANGE:
        me = model.md.modelExchange
        report.add(name, "interface", OK,
                   f"ModelExchange ({me.modelIdentifier}; {model.md.numberOfContinuousStates} "
                   f"state(s), {model.md.numberOfEventIndicators} event indicator(s)), "
                   f"integrated by {report.solver} between communication points")
    else:
        report.add(name, "interface", OK, f"CoSimulation ({model.model_identifier})")
    if not model.has_binary(interface=interface):
        import fmpy
        from fmpy import supported_platforms

        try:
            found = ", ".join(p for p in supported_platforms(model.file)) or "none"
        except Exception:  # pragma: no cover
            found = "unknown"
        report.add(name, "platform binary", ERROR,
                   f"{fname} has no {model.binary_member(interface=interface)} for this "
                   f"platform ({fmpy.platform}); "
                   f"platforms in the FMU: {found}")
        return None
    report.add(name, "platform binary", OK, model.binary_member(interface=interface))
    # communication step against the FMU's capabilities
    cs = model.md.coSimulation
    de = model.md.defaultExperiment
    suggested = getattr(de, "stepSize", None) if de is not None else None
    details = []
    if suggested is not None:
        try:
            s = float(suggested)
        except (TypeError, ValueError):
            report.add(name, "communication step", WARNING,
                       f"the FMU's DefaultExperiment stepSize {suggested!r} is not a number; "
                       "ignored")
            s = suggested = details = None
    if suggested is not None and not (isinstance(step, (int, float)) and math.isfinite(step)
                                      and step > 0 and s > 0):
        details = None  # a bad h is the system's error (one message); nothing to compare
    elif suggested is not None:
        relation = step_relation(step, s)
        if relation is None:
            report.add(name, "communication step", WARNING,
                       f"h = {step:g} s is neither the FMU's default step {s:g} s nor an "
                       "integer multiple or fraction of it; the FMU may refuse or resample")
            details = None
        else:
            details.append(f"h = {step:g} s {relation} the FMU's default step {s:g} s")
    if details is not None:
        if cs is not None and interface == "CoSimulation" \
                and not cs.canHandleVariableCommunicationStepSize:
            details.append("fixed step (the FMU cannot vary it; the master never does)")
        report.add(name, "communication step", OK, "; ".join(details) or f"h = {step:g} s")
    # SSD connectors against the FMU
    for con in comp.connectors:
        var = model.variable(con.name)
        where = f"{name}.{con.name}"
        if var is None:
            report.add(where, "connector", ERROR,
                       f"the SSD declares connector {con.name!r} but {fname} has no such "
                       f"variable{_suggest(con.name, model.variables)}")
            continue
        problems = []
        if con.kind in ("input", "output", "parameter") and var.causality != con.kind:
            problems.append(f"kind {con.kind} but the FMU variable is {var.causality}")
        if SSV_TYPE_OF.get(var.type) != con.type and not (var.type == "Enumeration"
                                                          and con.type == "Integer"):
            problems.append(f"type {con.type} but the FMU variable is {type_label(model, var)}")
        unit = model.unit(var)
        if con.unit and unit and compare_units(con.unit, unit):
            problems.append(f"unit {con.unit} but the FMU variable has {unit} "
                            f"({compare_units(con.unit, unit)})")
        if problems:
            report.add(where, "connector", ERROR, "; ".join(problems))
    return model


def _check_bindings(report, system, models, user_parameters):
    for name, comp in system.components.items():
        model = models.get(name)
        values = {}
        report.start_values[name] = values
        if model is None:
            continue
        for p in comp.parameters.values():
            addr = f"{name}.{p.name}"
            from_user = addr in user_parameters
            var = model.variable(p.name)
            if var is None:
                msg = (f"{model.path.name} has no variable {p.name!r}"
                       f"{_suggest_settable(p.name, model, list_all=from_user)}")
                if from_user:
                    report.add(addr, "parameter", ERROR, msg)
                else:
                    report.add(addr, "parameter", WARNING,
                               f"SSD binding ignored: {msg} (SSP lets a tool skip bindings that "
                               "do not apply)")
                continue
            if var.causality not in SETTABLE or var.variability == "constant":
                report.add(addr, "parameter", ERROR if from_user else WARNING,
                           f"{var.causality} variable with variability {var.variability} "
                           "cannot be set; only parameters and inputs can"
                           + ("" if from_user else " (SSD binding ignored)"))
                continue
            try:
                values[p.name] = coerce_value(var, p.value, addr)
            except ConfigError as exc:
                report.add(addr, "parameter", ERROR, str(exc).split(": ", 1)[-1])
                continue
            p.type = SSV_TYPE_OF.get(var.type, p.type)  # exported SSPs carry the FMU's type
            p.value = values[p.name]
        if values:
            report.add(name, "parameter bindings", OK,
                       f"{len(values)} value(s): " + ", ".join(sorted(values)))


def _start_value(var):
    """The start value of ``var`` typed (fmpy keeps the XML text)."""
    text = var.start
    if text is None:
        return None
    try:
        if var.type == "Real":
            return float(text)
        if var.type in ("Integer", "Enumeration"):
            return int(text)
        if var.type == "Boolean":
            return str(text).lower() in ("true", "1")
    except ValueError:
        pass
    return text


def _check_connections(report, system, models, cache=None):
    """The connection checks (cached), then the unconnected inputs (their values are the
    run's bindings)."""
    if cache is None:
        checks, driven = _connection_checks(system, models)
    else:
        checks, driven = cache.system_part("connections", system, models,
                                           lambda: _connection_checks(system, models))
    report.checks.extend(checks)
    _check_unconnected(report, models, driven)


def _connection_checks(system, models):
    """(checks, driven inputs) of ``system``'s connections against ``models``."""
    report = PreflightReport()
    driven = {}
    for c in system.connections:
        item = str(c)
        ms, me = models.get(c.start_element), models.get(c.end_element)
        if ms is None or me is None:
            report.add(item, "connection", ERROR,
                       "not checked: " + ", ".join(n for n, m in ((c.start_element, ms),
                                                                  (c.end_element, me))
                                                   if m is None) + " failed to load")
            continue
        vs, ve = ms.variable(c.start_connector), me.variable(c.end_connector)
        problems = []
        if vs is None:
            problems.append(f"{c.start_element}'s FMU {ms.path.name} has no variable "
                            f"{c.start_connector!r}{_suggest(c.start_connector, ms.variables)}; "
                            f"its outputs: {_names(ms.outputs())}")
        elif vs.causality != "output":
            problems.append(f"{c.start} is {vs.causality}, not an output")
        if ve is None:
            problems.append(f"{c.end_element}'s FMU {me.path.name} has no variable "
                            f"{c.end_connector!r}{_suggest(c.end_connector, me.variables)}; "
                            f"its inputs: {_names(me.inputs())}")
        elif ve.causality != "input":
            problems.append(f"{c.end} is {ve.causality}, not an input")
        if vs is not None and ve is not None:
            ts, te = SSV_TYPE_OF.get(vs.type, vs.type), SSV_TYPE_OF.get(ve.type, ve.type)
            if ts != te:
                across = (" (FMI 3.0 Float64 is FMI 2.0 Real, Int32 Integer)"
                          if ms.fmi3_types or me.fmi3_types else "")
                problems.append(f"type {type_label(ms, vs)} -> {type_label(me, ve)}: both "
                                f"ends must have one type{across}")
            elif vs.type not in NUMERIC:
                problems.append(f"{type_label(ms, vs)} connections are not supported")
            us, ue = ms.unit(vs), me.unit(ve)
            if us and ue and compare_units(us, ue):
                problems.append(f"unit {us} -> {ue}: both ends must have one unit "
                                f"({compare_units(us, ue)})")
        if c.end in driven:
            problems.append(f"input {c.end} is already driven by {driven[c.end]}")
        driven.setdefault(c.end, c.start)
        if problems:
            report.add(item, "connection", ERROR, "; ".join(problems))
        else:
            unit = ms.unit(vs) or "no unit"
            kind = (vs.type if type_label(ms, vs) == type_label(me, ve)
                    else f"{type_label(ms, vs)} -> {type_label(me, ve)} ({vs.type})")
            report.add(item, "connection", OK, f"{kind}, {unit}")
    return report.checks, driven


def _check_unconnected(report, models, driven):
    for name, model in models.items():
        if model is None:
            continue
        bound = report.start_values.get(name, {})
        for var in model.inputs():
            addr = f"{name}.{var.name}"
            if addr in driven:
                continue
            value = bound.get(var.name, _start_value(var))
            source = "bound value" if var.name in bound else "start value"
            report.add(addr, "unconnected input", WARNING,
                       f"not connected; keeps its {source} {value!r}")


def preflight(system, *, step, start=0.0, stop=None, algorithm="gauss-seidel", order=None,
              user_parameters=(), interfaces=None, solver=DEFAULT_SOLVER, cache=None):
    """Check ``system`` (component FMU paths resolved) for a run with step ``step``.

    ``interfaces`` maps a component to the FMI interface to use (``"ModelExchange"`` for
    an FMU that has both), over the SSD's ``implementation`` attributes; by default
    CoSimulation when the FMU has it, else ModelExchange
    (``orchestrator.engine.model_exchange``), integrated with ``solver``.
    ``cache``: a ``PreflightCache`` kept across the runs of one system (a batch host).
    """
    report = PreflightReport(requested=requested_interfaces(system, interfaces), solver=solver)
    for name in report.requested:
        if name not in system.components:
            report.add(name, "interface", ERROR,
                       f"no component {name!r} to use as {report.requested[name]}; components: "
                       f"{', '.join(system.components)}")
    user_parameters = set(user_parameters)
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        report.add("system", "communication step", ERROR,
                   f"h = {step!r}; give a finite step > 0 s, e.g. --step 0.01")
        step_ok = False
    else:
        step_ok = True
    models = {}
    for name, comp in system.components.items():
        h = step if step_ok else 0.0
        models[name] = (_check_component(report, name, comp, h) if cache is None
                        else cache.component(report, name, comp, h))
    report.models = models
    _check_bindings(report, system, models, user_parameters)
    _check_connections(report, system, models, cache)
    loaded = {n: m for n, m in models.items() if m is not None}
    if cache is None:
        declared, possible = feedthrough_loops(system, loaded)
    else:
        declared, possible = cache.system_part(
            "feedthrough loops", system, loaded,
            lambda: feedthrough_loops(system, loaded))
    for loop in declared:
        report.add("system", "direct-feedthrough loop", ERROR,
                   " -> ".join(loop) + ": every output in this loop depends directly on its "
                   "inputs (an algebraic loop); break it with a delay or a component without "
                   "direct feedthrough")
    for loop in possible:
        report.add("system", "direct-feedthrough loop", WARNING,
                   " -> ".join(loop) + ": possible algebraic loop (some FMUs do not declare "
                   "output dependencies); Gauss-Seidel breaks it by component order")
    _check_stop_time(report, step if step_ok else None, start, stop, loaded)
    if not report.errors:
        try:
            if algorithm == "gauss-seidel":
                report.order = _gauss_seidel_order(system, loaded, order, cache)
                report.add("system", "Gauss-Seidel order", OK, ", ".join(report.order))
            else:
                report.order = list(system.components)
                report.add("system", "Jacobi", OK, "all components step from the outputs at t_k")
        except ConfigError as exc:
            report.add("system", "Gauss-Seidel order", ERROR, str(exc))
    return report


def _gauss_seidel_order(system, loaded, order, cache):
    """``gauss_seidel_order``, from ``cache`` when given (an order given is not cached: it
    is checked against the components every time)."""
    if cache is None or order is not None:
        return gauss_seidel_order(system, loaded, order)
    return list(cache.system_part("gauss-seidel order", system, loaded,
                                  lambda: tuple(gauss_seidel_order(system, loaded))))


def _check_stop_time(report, step, start, stop, models):
    """The "stop time" rule: the run's steps (``grid.step_grid``)."""
    if step is None or stop is None:
        return
    if not (math.isfinite(start) and math.isfinite(stop)):
        report.add("system", "stop time", ERROR,
                   f"the run from {start:g} s to {stop:g} s: start and stop must be finite")
        return
    if not stop > start:
        report.add("system", "stop time", ERROR,
                   f"the run from {start:g} s to {stop:g} s: the stop time must be after the "
                   "start time")
        return
    n, last = whole_steps(start, stop, step)
    if too_many_steps(n + (last > 0.0), step):
        report.add("system", "stop time", ERROR, too_many_steps(n + (last > 0.0), step))
        return
    end = start + n * step
    if not last:
        report.add("system", "stop time", OK,
                   f"{n} steps of {step:g} s from {start:g} s to {end:.9g} s")
        return
    fixed = fixed_step_components(models, report.interfaces)
    if n == 0 and fixed:  # fmpy takes no step at all: a run of no step is refused
        report.add("system", "stop time", ERROR,
                   f"the run from {start:g} s to {stop:g} s is shorter than one step of "
                   f"{step:g} s, and component {fixed[0]!r} cannot take a step of another "
                   "size (canHandleVariableCommunicationStepSize is not true); give a step "
                   f"of at most {stop - start:.9g} s (--step)")
    elif n == 0:
        report.add("system", "stop time", WARNING,
                   f"the run from {start:g} s to {stop:g} s is shorter than one step of "
                   f"{step:g} s; it takes one step of {last:.9g} s to {stop:.9g} s, as "
                   "fmpy does")
    elif fixed:
        report.add("system", "stop time", WARNING,
                   f"{stop:g} s is not a whole number of steps of {step:g} s, and component "
                   f"{fixed[0]!r} cannot take a shorter last step "
                   "(canHandleVariableCommunicationStepSize is not true); the run ends at "
                   f"t0 + {n} h = {end:.9g} s, as fmpy ends it")
    else:
        report.add("system", "stop time", WARNING,
                   f"{stop:g} s is not a whole number of steps of {step:g} s; the run takes "
                   f"{n} steps to t0 + {n} h = {end:.9g} s, then a last, shorter step of "
                   f"{last:.9g} s to {stop:.9g} s")

