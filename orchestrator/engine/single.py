"""One FMU without an SSP, like ``fmpy simulate``: ``phri-cosim simulate MODEL.fmu``.

The FMU becomes a system of one component (named after the file) and runs through the
pre-flight check and the master like any system; the columns of the result are the bare
variable names, as in fmpy's result and the cross-check's reference files.

Defaults come from the FMU's DefaultExperiment: start time (else 0), stop time (else
start + 1 s, fmpy's default), step (else (stop - start) / 500, fmpy's default output
interval). The output interval defaults to the step; a finer one becomes the
communication step (a single FMU exchanges nothing between communication points, so
for it they are only output points; fmpy steps a Co-Simulation FMU by its output
interval too), a coarser one must be a whole multiple of the step. ``relative_tolerance``
is CVode's ``rtol`` (Model Exchange; without it the DefaultExperiment's tolerance, as fmpy
takes it, else our 1e-6, where fmpy's fallback is 1e-5), and
for a Co-Simulation FMU the tolerance of ``fmi2SetupExperiment`` (toleranceDefined true;
without it the DefaultExperiment's tolerance, else none: what fmpy passes,
``Master.tolerance_of``).
The run ends at the stop time as fmpy's does: a stop time that is not a whole number of
steps gets a last, shorter step and its row (``grid.step_grid``; kept by a coarser
output interval too), except for a Co-Simulation FMU without
``canHandleVariableCommunicationStepSize``, which ends at its last whole step, as in fmpy.

Events are recorded as extra rows (``orchestrator.engine.events``), as fmpy's
``record_events`` and the cross-check's result files do: a Model Exchange FMU's event
inside a step at its instant, the left limit (before the discrete update) then the right
limit (after it), so that a state event inside a step shows in the result instead of
falling between two samples; a Co-Simulation FMU's step cut at an input event of
``input_file`` one row at the cut (``fmpy.simulate_fmu``'s row there).
"""

import math
import time as _time
from pathlib import Path

from . import spool
from .errors import ConfigError
from .events import merge
from .fmu import FMUModel
from .inputs import bind_columns, read_input_csv
from .integration import Integration, master_kwargs
from .master import Master
from .recording import every_row
from .simulate import Simulation, bind, output_every
from .ssp import Component, DefaultExperiment, System

FMPY_STEPS = 500  # fmpy's default output interval: (stop - start) / 500


def is_fmu_path(path):
    p = Path(path)
    return p.suffix.lower() == ".fmu" and p.is_file()


def component_name(path):
    """The component's name: the file's stem, made an identifier."""
    stem = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in Path(path).stem)
    return stem if stem and not stem[0].isdigit() else f"m_{stem}"


def experiment(model, start_time=None, stop_time=None, step=None, output_interval=None):
    """(h, t0, t1, every): communication step, start and stop, rows kept per point."""
    de = model.md.defaultExperiment
    t0 = float(start_time) if start_time is not None else float(
        de.startTime if de is not None and de.startTime is not None else 0.0)
    if stop_time is not None:
        t1 = float(stop_time)
    elif de is not None and de.stopTime is not None:
        t1 = float(de.stopTime)
    else:
        t1 = t0 + 1.0
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ConfigError(f"start time {t0!r} s and stop time {t1!r} s: give finite times with "
                          "stop > start (--start-time, --stop-time)")
    if step is not None:
        h = float(step)
    elif de is not None and de.stepSize is not None:
        h = float(de.stepSize)
    else:
        h = (t1 - t0) / FMPY_STEPS
    every = 1
    if output_interval is not None:
        interval = float(output_interval)
        if not (math.isfinite(interval) and interval > 0):
            raise ConfigError(f"--output-interval {output_interval!r}: give a finite number "
                              "> 0 s")
        if interval < h:
            h = interval
        else:
            every = output_every(interval, h)
    return h, t0, t1, every


def simulate_fmu(path, *, start_time=None, stop_time=None, step=None, output_interval=None,
                 relative_tolerance=None, input_file=None, output=None, params=None,
                 interface=None, solver=None, record_events=True, logging_on=True):
    """Simulate the FMU at ``path`` alone; a :class:`~orchestrator.engine.simulate.Simulation`
    whose ``timeseries`` has a ``time`` column, then one per variable (bare names).

    ``output``: the variable names to record (default every output); ``params``:
    ``{variable: value}`` start values; ``interface``: "CS"/"ME" (default CoSimulation when
    the FMU has it); ``solver``: the Model Exchange solver; ``input_file``: a CSV of the
    inputs (``orchestrator.engine.inputs``).
    """
    from .preflight import preflight

    path = Path(path)
    name = component_name(path)
    system = System(name=name, components={name: Component(name, path.name, path=path.resolve())},
                    connections=[], experiment=DefaultExperiment(), origin=str(path))
    model = FMUModel.load(path)
    rtol = relative_tolerance if relative_tolerance is not None else model.default_tolerance
    options = {"rtol": float(rtol)} if rtol is not None else {}
    integration = Integration({name: interface} if interface else {},
                              solver or "CVode", options)
    for var, value in dict(params or {}).items():
        bind(system.components[name], var, value)
    h, t0, t1, every = experiment(model, start_time, stop_time, step, output_interval)
    system.experiment = DefaultExperiment(t0, t1, h)
    report = preflight(system, step=h, start=t0, stop=t1,
                       user_parameters={f"{name}.{v}" for v in dict(params or {})},
                       **integration.preflight_kwargs())
    report.raise_for_errors()
    record = None
    if output:
        missing = [v for v in output if model.variable(v) is None]
        if missing:
            raise ConfigError(f"--output-variables {missing[0]!r}: {path.name} has no such "
                              "variable")
        record = [f"{name}.{v}" for v in output]
    signals = None
    if input_file is not None:
        signals = bind_columns(read_input_csv(input_file), {name: model})
    start = _time.perf_counter()
    master = Master(system, report.models, report.start_values, step=h, start=t0, stop=t1,
                    order=report.order, record=record, logging_on=logging_on,
                    inputs=signals, record_events=record_events, tolerance=relative_tolerance,
                    **master_kwargs(integration))
    names = [a.split(".", 1)[1] for a in master.recorded]
    master.interrupt_result = True  # an interrupted run is written, then raised
    spool.describe(["time", *names], every)  # the rows of a run host that dies
    res = master.run()
    df = res.recorder.frame()
    units = {("time" if c == "time" else c.split(".", 1)[1]): u
             for c, u in df.attrs.get("units", {}).items()}
    df = every_row(df, every, res.final_row)  # the row at the stop time is kept
    df = merge(df, res.events)
    df.columns = ["time"] + names
    df.attrs["units"] = units
    config = {"fmu": str(path), "component": name, "step": h, "start_time": t0,
              "stop_time": t1, "output_interval": output_interval if output_interval
              is not None else h, "relative_tolerance": relative_tolerance,
              "input_file": str(input_file) if input_file is not None else None,
              "interface": report.interfaces.get(name) if hasattr(report, "interfaces")
              else None, "events": res.events.events if res.events is not None else 0,
              "cuts": res.events.cuts if res.events is not None else 0,
              "n_steps": res.n_steps, "steps_done": res.steps_done, "loop": res.loop,
              "params": dict(params or {})}
    return Simulation(df, res.complete, res.error, config, report.as_list(),
                      {name: model.info()}, _time.perf_counter() - start)

