"""Event instants in a run's result: the rows the master records between its communication
points (``Master(record_events=True)``), merged into the table of communication points by
:func:`merge`, as ``fmpy.simulate_fmu`` (``record_events``) and the FMI cross-check's
result files record them.

Two kinds of rows, each with every recorded variable of every component:

- **An event of a Model Exchange component** inside a communication step (a state event,
  a time event, a step event, an input event of ``--input-file``): two rows at the event
  instant, the left limit (before the event's discrete update) and the right limit (after
  it). The component that has the event is read there (``fmi2Get*``). Every other
  component shows what was recorded at the last communication point before the event
  (t_k, or the last cut below), held: a Co-Simulation component's outputs exist only at
  communication points, and the other components are not stopped at the instant (with
  Gauss-Seidel some of them have already stepped to t_k+1, whose values are not those at
  the instant).
- **A cut** (``Master`` steps exactly to an input event of ``--input-file`` that falls
  between two communication points, see ``orchestrator.engine.master``): one row at the
  cut, every component read after the step to it and before the inputs' right limit is
  set, as ``fmpy.simulate_fmu`` records a Co-Simulation FMU's input event (one row).

- **An input event at the start time** (``--input-file`` jumps at t0, handled when the first
  step begins): one row at t0, the right limit, after row 0 (the initialisation's values,
  its left limit).

Merged by time: at one instant an event's left and right limits come before the
communication point (or cut) recorded after them, and a communication point identical to
the right limit just before it is dropped (a Model Exchange FMU alone: the right limit of
an event at a communication point is that point's row).
"""

import ctypes
import math

from .lazylog import Logger

CLOSE = 1e-12  # relative: an event this close to a communication point is at it
EVENT, CUT, AFTER = 0, 1, 2  # AFTER: the right limit of an event at the start time

log = Logger(__name__)

KINDS = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}


class EventRows:
    """The rows recorded between communication points (storage column order of the
    master's recorder: time, the recorded Reals, the recorded integers)."""

    def __init__(self, master, recorder):
        self.master = master
        self.recorder = recorder
        self.columns = list(recorder.columns)
        self.rows = []
        self.kinds = []  # per row: EVENT (a limit of an event) or CUT (a communication point)
        self.events = 0  # events of Model Exchange components (each two rows)
        self.cuts = 0  # communication points added at input events
        self._held = None  # the last cut's row
        self._samplers = {}

    def attach(self, name, inst):
        """Record the events of ``inst`` (a Model Exchange instance; others have none)."""
        if not hasattr(inst, "event_sink"):
            return
        groups = {}
        for col, addr in enumerate(self.columns):
            comp, _, var = addr.partition(".")
            if comp != name:
                continue
            v = inst.model.variable(var)
            kind = {"Real": "Real", "Boolean": "Boolean"}.get(v.type, "Integer")
            groups.setdefault(kind, []).append((col, v.valueReference))
        samplers = []
        for kind, items in groups.items():
            n = len(items)
            samplers.append((inst.raw(f"fmi2Get{kind}"), f"fmi2Get{kind}",
                             (ctypes.c_uint * n)(*(vr for _, vr in items)),
                             n, (KINDS[kind] * n)(), [col for col, _ in items]))
        self._samplers[name] = (inst, samplers)

        def sink(t, limit):
            self.event(name, t, limit)

        inst.event_sink = sink

    def _last_point(self):
        """The row of the last communication point recorded (a grid point or a cut)."""
        rec = self.recorder
        grid = rec.data[rec.rows - 1 - rec.base]
        if self._held is not None and self._held[0] > grid[0]:
            return self._held
        return grid

    def event(self, name, t, limit):
        """A Model Exchange component's event at ``t``: its ``limit`` ("left", "right"; or
        "start", the right limit of an input event at the start time, after row 0)."""
        import numpy as np

        row = np.array(self._last_point(), dtype=np.float64)
        row[0] = t
        inst, samplers = self._samplers[name]
        for fn, call, vrs, n, buf, cols in samplers:
            status = fn(inst.component, vrs, n, buf)
            if status > 1:
                raise inst.error(call, status, t)
            row[cols] = buf[:n]
        self.rows.append(row)
        self.kinds.append(AFTER if limit == "start" else EVENT)
        if limit in ("right", "start"):
            self.events += 1

    def communication(self, t):
        """A cut at ``t``: every recorded value as the master's value tables hold it."""
        import numpy as np

        m = self.master
        row = np.empty(len(self.columns))
        row[0] = t
        nr = len(m.rec_real)
        if nr:
            row[1:1 + nr] = [m.R[i] for i in m.rec_real]
        if len(m.rec_int):
            row[1 + nr:] = [m.I[i] for i in m.rec_int]
        self.rows.append(row)
        self.kinds.append(CUT)
        self._held = row
        self.cuts += 1

    def frame(self):
        """The rows as a DataFrame in the recorder's output column order."""
        import numpy as np
        import pandas as pd

        block = np.array(self.rows).reshape(len(self.rows), len(self.columns))
        df = pd.DataFrame(block, columns=self.columns)
        return df[self.recorder.order]


def merge(df, events):
    """``df`` (the communication points, output column order) with the rows of
    ``events`` (an ``EventRows``, or None), by time (see the module docstring)."""
    import numpy as np

    if events is None or not events.rows:
        return df
    import pandas as pd

    units = df.attrs.get("units", {})
    extra = events.frame()
    extra.columns = list(df.columns)
    # an event at a communication point has that point's time (t + h and t0 + (k + 1) h
    # may differ in the last bit)
    grid = df["time"].to_numpy()
    te = extra["time"].to_numpy()
    if len(grid):
        i = np.clip(np.searchsorted(grid, te), 1, max(len(grid) - 1, 1))
        for j in (i - 1, i):
            j = np.clip(j, 0, len(grid) - 1)
            near = np.abs(grid[j] - te) <= CLOSE * np.maximum(1.0, np.abs(te))
            te = np.where(near, grid[j], te)
    extra["time"] = te
    # the grid's points after the events at their instant (the cuts are in insertion order)
    # (the right limit of an input event at the start time after row 0)
    key = np.concatenate([np.where(np.asarray(events.kinds) == AFTER, 2.0, 0.0),
                          np.ones(len(df))])
    kind = np.concatenate([np.asarray(events.kinds), np.full(len(df), CUT)])
    merged = pd.concat([extra, df], ignore_index=True)
    order = np.lexsort((np.arange(len(merged)), key, merged["time"].to_numpy()))
    out = merged.iloc[order].reset_index(drop=True)
    kind = kind[order]
    values = out[out.columns[1:]]
    # a communication point equal to the right limit just before it at its instant
    same = ((out["time"].diff() == 0) & (values.diff().abs().sum(axis=1) == 0)
            & ~values.isna().any(axis=1)).to_numpy()
    same = same & (kind == CUT) & (np.roll(kind, 1) == EVENT)
    out = out[~same].reset_index(drop=True)
    out.attrs["units"] = units
    return out


def cut_times(signals, start, stop, step):
    """The input events of ``signals`` (``{component: InputSignals}``) strictly between
    two communication points t0 + k h of the run (an event at a point needs no cut)."""
    found = set()
    for s in signals.values():
        found.update(float(t) for t in s.events)
    out = []
    for t in sorted(found):
        if not (start < t < stop) or math.isclose(t, stop, rel_tol=CLOSE):
            continue
        k = round((t - start) / step)
        point = start + k * step
        if abs(t - point) <= CLOSE * max(1.0, abs(t)):
            continue
        if out and abs(t - out[-1]) <= CLOSE * max(1.0, abs(t)):
            continue
        out.append(t)
    return out


def plan_cuts(signals, start, stop, step, co_simulation):
    """The cuts of a run: the input events of ``signals`` between two communication points
    (:func:`cut_times`), when every Co-Simulation component (``co_simulation``:
    ``{component: FMUModel}``) can take a step of any size
    (``canHandleVariableCommunicationStepSize``, what ``fmpy.simulate_fmu`` asks before it
    cuts); else none, and those events wait for the next communication point."""
    if not signals:
        return []
    cuts = cut_times(signals, start, stop, step)
    for name, model in co_simulation.items():
        if cuts and not getattr(model.md.coSimulation,
                                "canHandleVariableCommunicationStepSize", False):
            log.info("the input events between two communication points (first at %.9g s) "
                     "wait for the next one: component %r cannot take a step of another "
                     "size (canHandleVariableCommunicationStepSize is false)", cuts[0], name)
            return []
    return cuts
