"""Inputs from a CSV file (``--input-file CSV``): the format of the FMI cross-check and of
``fmpy simulate --input-file``, with fmpy's interpolation rules.

The file: a header row, then one row per time stamp. The first column is time (seconds,
non-decreasing), every other column one input. A column names ``COMPONENT.INPUT`` in a
system, or the bare input name where that is unique among the inputs no connection
drives (``bind_columns``); for one FMU the bare name. A column may also name a tunable
parameter (causality parameter, variability tunable), as ``fmpy.simulation.Input`` takes
every variable that is an input or tunable: it is held like a discrete input, a change is
an input event, and it is set where FMI 2.0 allows a tunable parameter to change (Event
Mode of Model Exchange, between two steps of Co-Simulation).

Between the time stamps (``InputSignals``, the rules of ``fmpy.simulation.Input``):

- a continuous Real input is interpolated linearly, held before the first and after the
  last time stamp;
- a discrete input (Integer, Boolean, Enumeration, a Real with variability discrete) is
  held from its time stamp until the next one (the value of the last time stamp <= t);
- a time stamp written twice is a jump: the first row is the left limit, the second the
  right limit. Such a time stamp, and every time stamp where a discrete input changes,
  is an input event (``events``): the master enters Event Mode there (Model Exchange)
  and applies the right limit (``after_event=True``);
- a jump at the run's start time t0 (the file's first stamp written twice): the FMU is
  initialised with the left limit (fmpy's rule). A Model Exchange FMU then has an input
  event at t0 when its first step begins and gets the right limit in Event Mode, which is
  what fmpy's results show after t0. A Co-Simulation FMU's first step holds the first
  row, as fmpy's does (``fmpy.simulation.Input.interpolate`` returns the first row at the
  first stamp, also after an event); the right limit from its second step on.
"""

import csv
import math
from pathlib import Path

from .errors import ConfigError
from .records import record

CLOSE = 1e-12  # relative: two times this close are the same instant


def isclose(a, b):
    return abs(a - b) <= CLOSE * max(1.0, abs(a), abs(b))


@record
class InputTable:
    """The CSV's time column and its other columns, by header name, as floats."""

    path: str
    time: object  # a float64 array
    columns: dict  # header -> a float64 array, in file order


def _number(text, where):
    value = text.strip().lower()
    if value in ("true", "false"):
        return 1.0 if value == "true" else 0.0
    try:
        return float(value)
    except ValueError:
        raise ConfigError(f"{where}: {text!r} is not a number (give numbers, or true/false "
                          "for a Boolean input)") from None


def read_input_csv(path):
    """An ``InputTable`` from ``path`` (ConfigError naming the row for a bad file)."""
    import numpy as np

    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    except OSError as exc:
        raise ConfigError(f"--input-file {path}: cannot read it ({exc.strerror or exc})") \
            from None
    if len(rows) < 2:
        raise ConfigError(f"--input-file {path}: give a header row (time, then one column per "
                          "input) and at least one row of values")
    header = [h.strip().strip('"') for h in rows[0]]
    if len(set(header)) != len(header):
        raise ConfigError(f"--input-file {path}: a column name is given twice in {header}")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ConfigError(f"--input-file {path}, row {i}: {len(row)} values for "
                              f"{len(header)} columns")
        data[i - 2] = [_number(c, f"--input-file {path}, row {i}") for c in row]
    t = data[:, 0]
    if not np.isfinite(data).all():
        raise ConfigError(f"--input-file {path}: every value must be finite")
    if (np.diff(t) < 0).any():
        i = int(np.flatnonzero(np.diff(t) < 0)[0]) + 3
        raise ConfigError(f"--input-file {path}, row {i}: time goes back; times must not "
                          "decrease (a time written twice is a jump)")
    return InputTable(str(path), t, {h: data[:, j] for j, h in enumerate(header) if j})


def is_tunable(var):
    """A tunable parameter: a file may drive it like a discrete input (fmpy's rule)."""
    return var.causality == "parameter" and var.variability == "tunable"


def is_continuous(var):
    """Interpolated linearly (a continuous Real input), else held (fmpy's rule)."""
    return var.type == "Real" and var.variability not in ("discrete", "tunable")


class InputSignals:
    """The inputs of one component from a table: ``{variable name: column}``."""

    def __init__(self, model, time, columns):
        import numpy as np

        self.t = np.asarray(time, dtype=float)
        self.vars = [model.variable(name) for name in columns]
        self.names = list(columns)
        self.table = np.stack([np.asarray(columns[n], dtype=float) for n in self.names]) \
            if self.names else np.zeros((0, len(self.t)))
        self.continuous = np.array([is_continuous(v) for v in self.vars], dtype=bool)
        self.events = self._events()
        self._setters = None

    def _events(self):
        import numpy as np

        t = self.t
        found = set()
        if t.size >= 2:
            found.update(t[1:][np.diff(t) == 0])
            for row, cont in zip(self.table, self.continuous, strict=True):
                if not cont:
                    found.update(t[1:][np.diff(row) != 0])
        return np.array(sorted(found))

    def next_event(self, time):
        """The first input event after ``time`` (not at it), else inf."""
        for te in self.events:
            if te > time and not isclose(te, time):
                return float(te)
        return math.inf

    def values(self, time, after_event=False, at_start=False):
        """Every input's value at ``time`` (the right limit at a jump when ``after_event``).

        At the file's first time stamp the first row, also after an event, as
        ``fmpy.simulation.Input.interpolate`` has it (a Co-Simulation FMU's first step
        holds it); ``at_start`` with ``after_event``: the right limit there too (the last
        row of a repeated first stamp; a Model Exchange FMU's input event at t0)."""
        import numpy as np

        t = self.t
        out = np.empty(len(self.names))
        if t.size < 2:
            out[:] = self.table[:, 0]
            return out
        i0 = int(np.searchsorted(t, time))  # first stamp >= time
        if i0 == 0 and after_event and at_start and isclose(time, t[0]):
            j = 0
            while j < t.size - 1 and isclose(t[j], t[j + 1]):
                j += 1
            out[:] = self.table[:, j]
            return out
        if i0 == 0 or i0 == t.size:
            out[:] = self.table[:, 0 if i0 == 0 else -1]
            return out
        # discrete: the value of the last stamp before time; at or after a stamp equal to
        # time too when after_event (fmpy.simulation.Input.interpolate)
        i = i0 - 1
        if after_event:
            while i + 1 < t.size and (t[i + 1] < time or isclose(time, t[i + 1])):
                i += 1
        held = self.table[:, i]
        # continuous: linear, or at a repeated stamp its first (left) or last (right) row
        if isclose(time, t[i0]) and i0 < t.size - 1 and isclose(t[i0], t[i0 + 1]):
            j = i0
            if after_event:
                while j < t.size - 1 and isclose(t[j], t[j + 1]):
                    j += 1
            linear = self.table[:, j]
        else:
            t0, t1 = t[i0 - 1], t[i0]
            w0 = (t1 - time) / (t1 - t0)
            linear = w0 * self.table[:, i0 - 1] + (1.0 - w0) * self.table[:, i0]
        out[:] = np.where(self.continuous, linear, held)
        return out

    def apply(self, inst, time, continuous=True, discrete=True, after_event=False,
              at_start=False):
        """Set the inputs of the instantiated ``inst`` (an ``FMUInstance``) at ``time``
        (``after_event``, ``at_start``: :meth:`values`)."""
        import ctypes

        import numpy as np

        if self._setters is None:
            self._setters = []
            groups = {}
            for j, v in enumerate(self.vars):
                kind = {"Real": "Real", "Boolean": "Boolean"}.get(v.type, "Integer")
                groups.setdefault((kind, bool(self.continuous[j])), []).append(j)
            for (kind, cont), idx in groups.items():
                ctype = ctypes.c_double if kind == "Real" else ctypes.c_int
                vrs = (ctypes.c_uint * len(idx))(*(self.vars[j].valueReference for j in idx))
                self._setters.append((f"fmi2Set{kind}", cont, np.array(idx), vrs,
                                      (ctype * len(idx))(), kind))
        values = self.values(time, after_event, at_start)
        for call, cont, idx, vrs, buf, kind in self._setters:
            if (cont and not continuous) or (not cont and not discrete):
                continue
            for k, j in enumerate(idx):
                buf[k] = values[j] if kind == "Real" else int(round(values[j]))
            status = inst.raw(call)(inst.component, vrs, len(idx), buf)
            if status > 1:
                raise inst.error(call, status, time)


def _kind(var):
    """What a variable is, in words: its causality, with the variability of a parameter
    ("a fixed parameter", "an output")."""
    kind = f"{var.variability} {var.causality}" if var.causality == "parameter" \
        else var.causality
    return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind}"


def bind_columns(table, models, connected=()):
    """``{component: InputSignals}`` for an ``InputTable`` over the components' ``models``
    (``{component: FMUModel}``); ``connected``: the ``COMPONENT.INPUT`` addresses that a
    connection drives (a column may not name them). ConfigError for a column that names
    no input, or a bare name that is the input of several components."""
    free = {}  # bare input (or tunable parameter) name -> [component]
    for comp, model in models.items():
        for v in [*model.inputs(), *filter(is_tunable, model.md.modelVariables)]:
            if f"{comp}.{v.name}" not in connected:
                free.setdefault(v.name, []).append(comp)
    chosen = {}
    where = f"--input-file {table.path}"
    for header, column in table.columns.items():
        comp, var = None, None
        head, sep, tail = header.partition(".")
        if sep and head in models and models[head].variable(tail) is not None:
            comp, var = head, tail
        elif header in free and len(free[header]) == 1:
            comp, var = free[header][0], header
        elif header in free:
            raise ConfigError(f"{where}: column {header!r} is an input of "
                              f"{', '.join(free[header])}; name it COMPONENT.{header}")
        if comp is None:
            known = ", ".join(sorted(free)) or "(none)"
            owners = [c for c, m in models.items() if m.variable(header) is not None]
            what = (f" ({header} of {owners[0]} is {_kind(models[owners[0]].variable(header))})"
                    if len(owners) == 1 else "")
            raise ConfigError(f"{where}: column {header!r} names no input or tunable "
                              f"parameter that a connection does not drive{what}; the free "
                              f"inputs and tunable parameters are {known}")
        v = models[comp].variable(var)
        if v.causality != "input" and not is_tunable(v):
            raise ConfigError(f"{where}: column {header!r}: {var} of {comp} is "
                              f"{_kind(v)}, not an input or a tunable parameter")
        if f"{comp}.{var}" in connected:
            raise ConfigError(f"{where}: column {header!r}: {comp}.{var} is driven by a "
                              "connection; drop the column or the connection")
        if v.type == "String":
            raise ConfigError(f"{where}: column {header!r}: String inputs cannot be read "
                              "from a CSV")
        chosen.setdefault(comp, {})[var] = column
    return {comp: InputSignals(models[comp], table.time, cols) for comp, cols in chosen.items()}


def system_inputs(input_file, system, models):
    """``{component: InputSignals}`` of ``input_file`` for a system (None: no file)."""
    if input_file is None:
        return None
    connected = {c.end for c in system.connections}
    return bind_columns(read_input_csv(input_file), models, connected)
