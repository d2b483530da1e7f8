"""Any SSP system of FMI 2.0 Co-Simulation FMUs, run end to end: ``phri-cosim simulate``.

The pieces are the ones the table study uses too: :func:`load_system` (read the
SSP/SSD, swap FMUs, find them), :func:`bind_parameters` (``COMPONENT.VARIABLE``
values on top of the system's own bindings), :func:`experiment_times` (the
DefaultExperiment unless overridden), the pre-flight check and the master.
:func:`simulate` composes them for a system the study knows nothing about.
"""

import math
import time

from . import spool
from .errors import ConfigError, SystemDescriptionError
from .integration import master_kwargs, preflight_kwargs
from .master import DEFAULT_STEP, Master, check_algorithm
from .preflight import preflight
from .recording import every_row
from .records import field, record
from .ssp import Parameter, in_archive, read_system


def load_system(system, fmus=None, fmu_dirs=()):
    """Read ``system`` (.ssp, .ssd or directory) and swap in ``{component: fmu_path}``."""
    sys_ = read_system(system, fmu_dirs=fmu_dirs, resolve=False)
    if not sys_.components:
        raise SystemDescriptionError(f"{str(system)!r}: the system has no components, so "
                                     "there is nothing to simulate; give a system with FMUs")
    for role, path in dict(fmus or {}).items():
        if role not in sys_.components:
            tail = f"the system has no component {role!r}; components: " \
                   f"{', '.join(sys_.components)}"
            raise ConfigError(f"fmus={{{role!r}: ...}}: {tail}",
                              cli_message=f"--fmu {role}=...: {tail}")
        sys_.replace_fmu(role, path)
    extracted = getattr(sys_, "_extracted", None)
    if extracted is None:
        sys_.resolve(fmu_dirs)
    else:
        with in_archive(extracted.dir, system):
            sys_.resolve(fmu_dirs)
    return sys_


def bind(component, name, value):
    """Bind one parameter value on ``component`` (its SSP type from the Python type)."""
    type_ = ("Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int)
             else "Real" if isinstance(value, float) else "String")
    component.parameters.pop(name, None)
    component.parameters[name] = Parameter(name, type_, value)


def bind_parameters(sys_, values):
    """Bind ``{"COMPONENT.VARIABLE": value}``; returns the set of addresses bound."""
    bound = set()
    for address, value in dict(values or {}).items():
        component, sep, variable = address.partition(".")
        if not sep or not component or not variable:
            raise ConfigError(f"parameter {address!r} must be addressed as COMPONENT.VARIABLE")
        if component not in sys_.components:
            raise ConfigError(f"parameter {address!r} names unknown component {component!r}; "
                              f"components: {', '.join(sys_.components)}")
        bind(sys_.components[component], variable, value)
        bound.add(address)
    return bound


def experiment_times(sys_, step=None, start_time=None, stop_time=None, duration=None):
    """(h, t0, t1): the arguments, else ``duration`` after t0, else the DefaultExperiment.
    The pre-flight check judges them (finite, h > 0, t1 > t0)."""
    exp = sys_.experiment
    h = float(step) if step is not None else (exp.step_size or DEFAULT_STEP)
    t0 = float(start_time) if start_time is not None else float(exp.start_time or 0.0)
    if stop_time is not None:
        t1 = float(stop_time)
    elif duration is not None:
        t1 = t0 + float(duration)
    elif exp.stop_time is not None:
        t1 = float(exp.stop_time)
    else:
        raise ConfigError("no stop time: the system has no DefaultExperiment stopTime; give "
                          "--stop-time")
    exp.start_time, exp.stop_time, exp.step_size = t0, t1, h
    return h, t0, t1


@record
class Simulation:
    """A finished (or failed) simulation of a system."""

    timeseries: object  # pandas DataFrame: time, then COMPONENT.VARIABLE columns
    complete: bool
    error: Exception | None
    config: dict = field(default_factory=dict)
    preflight: list = field(default_factory=list)
    fmus: dict = field(default_factory=dict)
    elapsed_s: float = float("nan")


def simulate(system, *, fmus=None, params=None, algorithm="gauss-seidel", step=None,
             start_time=None, stop_time=None, record=None, output_interval=None, fmu_dirs=(),
             logging_on=True, integration=None, input_file=None, record_events=True):
    """Run ``system`` once and return a :class:`Simulation` (never raises for a failing FMU:
    ``error`` holds the FMUError and ``timeseries`` the rows recorded before it).

    ``output_interval``: keep every n-th communication point, n = interval / step (an
    integer, else a ConfigError naming both), and the row at the stop time after a last,
    shorter step (``grid.step_grid``).
    ``integration``: an :class:`~orchestrator.engine.integration.Integration` (FMI interface
    per component, Model Exchange solver); None: the master's default.
    ``input_file``: a CSV of inputs no connection drives (``orchestrator.engine.inputs``);
    a step with one of its input events inside is cut there (``orchestrator.engine.master``).
    ``record_events``: rows at the Model Exchange components' events and at the cuts too
    (``orchestrator.engine.events``), between the communication points.
    """
    check_algorithm(algorithm)
    sys_ = load_system(system, fmus, fmu_dirs)
    user = bind_parameters(sys_, params)
    h, t0, t1 = experiment_times(sys_, step, start_time, stop_time)
    every = output_every(output_interval, h)
    report = check_system(sys_, h, t0, t1, algorithm, user, integration)
    report.raise_for_errors()
    signals = None  # no input file
    if input_file is not None:
        from .inputs import system_inputs

        signals = system_inputs(input_file, sys_, report.models)
    start = time.perf_counter()
    master = Master(sys_, report.models, report.start_values, algorithm=algorithm, step=h,
                    start=t0, stop=t1, order=report.order, record=record,
                    logging_on=logging_on, inputs=signals, record_events=record_events,
                    **master_kwargs(integration))
    master.interrupt_result = True  # an interrupted run is written, then raised
    spool.describe(["time", *master.recorded], every)  # the rows of a run host that dies
    res = master.run()
    df = res.recorder.frame()
    df = every_row(df, every, res.final_row)  # the row at the stop time is kept
    if res.events is not None:
        from .events import merge

        df = merge(df, res.events)
    config = {"system": str(system), "fmu_overrides": {k: str(v) for k, v in (fmus or {}).items()},
              "params": dict(params or {}), "algorithm": algorithm, "step": h,
              "start_time": t0, "stop_time": t1, "order": res.order,
              "output_interval": output_interval, "n_steps": res.n_steps,
              "steps_done": res.steps_done, "loop": res.loop,
              "input_file": None if input_file is None else str(input_file),
              "events": res.events.events if res.events is not None else 0,
              "cuts": res.events.cuts if res.events is not None else 0}
    if integration is not None:
        config["integration"] = integration.as_config(report.interfaces)
    return Simulation(df, res.complete, res.error, config, report.as_list(),
                      {n: m.info() for n, m in report.models.items()},
                      time.perf_counter() - start)


def check_system(sys_, step, start, stop, algorithm, user_parameters, integration=None,
                 order=None, cache=None):
    """The pre-flight report of a loaded, bound system (``integration``'s components are
    checked to exist first); ``cache``: a ``preflight.PreflightCache`` (a batch host's)."""
    if integration is not None:
        integration.check_components(sys_.components)
    return preflight(sys_, step=step, start=start, stop=stop, algorithm=algorithm, order=order,
                     user_parameters=user_parameters, cache=cache,
                     **preflight_kwargs(integration))


def output_every(output_interval, step):
    """Communication points per recorded row for ``output_interval`` (None: every point)."""
    if output_interval is None:
        return 1
    interval = float(output_interval)
    n = round(interval / step) if math.isfinite(interval) and interval > 0 else 0
    if n < 1 or abs(n * step - interval) > 1e-9 * max(interval, step):
        raise ConfigError(f"--output-interval {output_interval!r} s must be a whole multiple of "
                          f"the communication step {step!r} s")
    return n


def parse_assignments(items, flag):
    """['c.v=1.5', ...] -> {'c.v': 1.5}: true/false, integers, reals, else the string."""
    out = {}
    for item in items or ():
        address, sep, text = item.partition("=")
        if not sep or "." not in address.strip():
            raise ConfigError(f"{flag} {item!r} must look like COMPONENT.VARIABLE=VALUE")
        out[address.strip()] = parse_value(text)
    return out


def parse_value(text):
    """A CLI value: true/false, an integer, a real number, else the string itself."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_fmu_overrides(items):
    """['plant=path.fmu'] -> {'plant': 'path.fmu'}."""
    out = {}
    for item in items or ():
        role, sep, path = item.partition("=")
        if not sep or not role.strip() or not path.strip():
            raise ConfigError(f"--fmu {item!r} must look like ROLE=PATH, e.g. plant=my_plant.fmu")
        if role.strip() in out:
            raise ConfigError(f"--fmu {role.strip()} given twice")
        out[role.strip()] = path.strip()
    return out


def parse_record(items):
    """--record values (repeatable, comma-separated) -> a list of names, or None. A comma
    inside brackets or quotes is part of the name (``c.A[1,1]``, ``c.'a,b'``)."""
    if not items:
        return None
    return [name.strip() for item in items for name in _split_names(item) if name.strip()]


def _split_names(text):
    names, current, depth, quoted = [], [], 0, False
    for ch in text:
        if ch == "'":
            quoted = not quoted
        elif not quoted and ch == "[":
            depth += 1
        elif not quoted and ch == "]":
            depth = max(0, depth - 1)
        elif ch == "," and not quoted and depth == 0:
            names.append("".join(current))
            current = []
            continue
        current.append(ch)
    names.append("".join(current))
    return names

