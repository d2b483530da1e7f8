"""Performance measures of Section 3.1, eqs (3.1)-(3.8), from recorded time series.

Each quantity is integrated as the co-simulation makes it behave between the
recorded communication points t_0 < t_1 < ... < t_n:

- The forces are held over each step (zero-order hold): the force recorded at
  t_k is the one applied over [t_(k-1), t_k] (the plant's output convention), and
  the force recorded at t_0 (the reset value) acts over no step. Averages (3.3)-(3.5)
  are sums of |F_k| (t_k - t_(k-1)).
- Under a held force the table's velocity is linear over the step, from v_(k-1)
  to v_k, so the energies (3.6)-(3.8) pair the force of step k with the exact
  integral of |v| over that step (``abs_velocity_integrals``). The signed net work
  sum_k (F_h + F_r)_k (v_(k-1) + v_k)/2 h_k then equals the change of kinetic
  energy M (v_n^2 - v_0^2)/2 to rounding (``net_work``; tests/test_metrics.py).
- The position error (3.1)-(3.2) uses the trapezoidal rule over the points.

:func:`compute_metrics` computes them on numpy arrays (:func:`metrics_on_arrays`) when
numpy is imported already (a batch host, the API with its DataFrames), else (a run of the
FMUs from the command line imports no numpy) in C, ``metrics.c``, where a C compiler
built it (:func:`metrics_in_c`), else with the standard library only
(:func:`metrics_on_lists`): the same operations in the same order as the array
expressions, ``numpy.sum``'s pairwise summation reproduced by :func:`pairwise_sum`, so
all three give the same metrics to the last bit (``tests/test_metrics_lean.py``). A batch
host's recorded table goes to the C in place (:func:`metrics_from_timeseries`). On
1 201 points the arrays and the C take a tenth of a millisecond, the lists a few: the
lists are for a process that would otherwise import numpy (a tenth of a second) for
them.

Two internal-force columns, both on the true forces (the human's and the robot's actual
force on the table): ``F_int_avg_241`` follows (2.41), as the thesis computes it ("the
internal force in our approach is calculated as (2.41)": the robot is the one
responsible for a disagreement, F_int = -F_r whenever F_h F_r <= 0), and the claim
catalogue reads it; ``F_int_avg`` follows the symmetric (2.40), the smaller of two
opposing forces, kept as the second reading (docs/claims.md).
"""

import os
import sys
from array import array
from itertools import pairwise

METRIC_UNITS = {  # the metrics.csv columns and their units, in column order
    "ISE": "m2.s", "ITSE": "m2.s2", "F_r_avg": "N", "F_h_avg": "N", "F_int_avg": "N",
    "E_r": "J", "E_h": "J", "efficiency": "1", "relative_effort": "1", "F_int_avg_241": "N",
}
METRIC_COLUMNS = tuple(METRIC_UNITS)
METRIC_INPUTS = ("x", "x_des", "v", "F_h", "F_r_act")  # the plant outputs the metrics read


def internal_force(F_h, F_r):
    """Internal (wasted) force of (2.40): the smaller of two opposing forces, signed."""
    import numpy as np

    F_h = np.asarray(F_h, dtype=float)
    F_r = np.asarray(F_r, dtype=float)
    opposing = F_h * F_r <= 0.0
    human_smaller = np.abs(F_h) <= np.abs(F_r)
    return np.where(opposing, np.where(human_smaller, F_h, -F_r), 0.0)


def internal_force_241(F_h, F_r):
    """Internal force of (2.41): -F_r whenever the partners disagree (F_h F_r <= 0), else 0."""
    import numpy as np

    F_h = np.asarray(F_h, dtype=float)
    F_r = np.asarray(F_r, dtype=float)
    return np.where(F_h * F_r <= 0.0, -F_r, 0.0)


def _integral(y, t):
    import numpy as np

    return float(np.trapezoid(y, t))


def _held_average(y, t):
    """Average of a force held over each step (value at t_k acts over [t_(k-1), t_k])."""
    import numpy as np

    return float(np.sum(y[1:] * np.diff(t))) / float(t[-1] - t[0])


def abs_velocity_integrals(time, v):
    """Per step k = 1..n: the integral of |v| over [t_(k-1), t_k] with v linear in between.

    Same sign at both ends: h (|a| + |b|) / 2. A sign change inside the step: the
    two triangles, h (a^2 + b^2) / (2 (|a| + |b|)).
    """
    import numpy as np

    t = np.asarray(time, dtype=float)
    v = np.asarray(v, dtype=float)
    h, a, b = np.diff(t), v[:-1], v[1:]
    s = np.abs(a) + np.abs(b)
    crossing = a * b < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        tri = np.where(crossing, (a * a + b * b) / s, s)
    return 0.5 * h * tri


def net_work(time, v, F):
    """Signed work of a held force F over the recorded steps (v linear within a step)."""
    import numpy as np

    t = np.asarray(time, dtype=float)
    v = np.asarray(v, dtype=float)
    F = np.asarray(F, dtype=float)
    return float(np.sum(F[1:] * 0.5 * (v[:-1] + v[1:]) * np.diff(t)))


def pairwise_sum(a):
    """``numpy.sum`` of the floats ``a`` (a list or an ``array('d')``), to the last bit:
    numpy adds a contiguous float64 array pairwise (``pairwise_sum`` in its
    ``loops_utils.h``): fewer than 8 values one after the other; up to 128 in eight running
    sums, combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the remainder;
    more: the two halves, split at n / 2 rounded down to a multiple of 8. The reduction
    starts from 0.0."""
    return 0.0 + _pairwise(a, 0, len(a))


def _pairwise(a, lo, n):
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3, r4, r5, r6, r7 = a[lo:lo + 8]
        end = lo + n - n % 8
        for i in range(lo + 8, end, 8):
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        for i in range(end, lo + n):
            res += a[i]
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(a, lo, n2) + _pairwise(a, lo + n2, n - n2)


def _floats(x):
    """A column as an ``array('d')`` (8 bytes a value: a long run's columns stay small)."""
    if isinstance(x, array) and x.typecode == "d":
        return x
    values = x.tolist() if hasattr(x, "tolist") else x
    try:
        return array("d", [float(v) for v in values])
    except TypeError:
        raise ValueError("metrics need one-dimensional columns of numbers") from None


def _trapezoid(y, dt):
    """``numpy.trapezoid(y, t)``: sum of dt_k (y_k + y_(k-1)) / 2, as numpy evaluates it."""
    return pairwise_sum(array("d", (d * (b + a) / 2.0
                                    for d, (a, b) in zip(dt, pairwise(y), strict=True))))


def _held(y, dt):
    """The sum of :func:`_held_average` of the values ``y`` (before its division by the
    time span)."""
    return pairwise_sum(array("d", (b * d for b, d in zip(y[1:], dt, strict=True))))


def compute_metrics(time, x, x_des, v, F_h, F_r):
    """The metrics of (3.1)-(3.8) as a dict (keys ``METRIC_COLUMNS``).

    ``relative_effort`` = E_h / E_r (Figure 4.6a); ``F_int_avg`` is (3.5) with (2.40),
    ``F_int_avg_241`` (3.5) with (2.41). On arrays when numpy is imported, else in C
    (``metrics.c``) where it is built, else on lists: the same bits (see the module
    docstring).
    """
    if "numpy" in sys.modules:
        return metrics_on_arrays(time, x, x_des, v, F_h, F_r)
    sums = c_sums_function()
    if sums is not None:
        return metrics_in_c(time, x, x_des, v, F_h, F_r, sums=sums)
    return metrics_on_lists(time, x, x_des, v, F_h, F_r)


def _from_sums(sums, span):
    """The metrics from ``sums``, the nine sums over the steps in the order of
    ``metrics.c``'s (held |F_r|, |F_h|, |(2.40)|, |(2.41)| times dt; E_r, E_h, the energy
    of F_r + F_h; the trapezoids of (3.1) and (3.2)), and the time span t_n - t_0."""
    Fr, Fh, Fint, F241, E_r, E_h, E_total, ISE, ITSE = sums
    return {
        "ISE": ISE,  # (3.1)
        "ITSE": ITSE,  # (3.2)
        "F_r_avg": Fr / span,  # (3.3)
        "F_h_avg": Fh / span,  # (3.4)
        "F_int_avg": Fint / span,  # (3.5)
        "E_r": E_r,  # (3.6)
        "E_h": E_h,  # (3.7)
        "efficiency": E_total / (E_r + E_h) if E_r + E_h > 0.0 else float("nan"),  # (3.8)
        "relative_effort": E_h / E_r if E_r > 0.0 else float("nan"),
        "F_int_avg_241": F241 / span,  # (3.5), (2.41)
    }


C_SOURCE = os.path.join(os.path.dirname(os.path.realpath(__file__)), "metrics.c")
N_SUMS = 9  # the sums phri_metric_sums writes (metrics.c)


def _load_c(path):
    import ctypes

    lib = ctypes.CDLL(str(path))
    fn = lib.phri_metric_sums
    fn.argtypes = (*(ctypes.c_void_p,) * 6, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p)
    fn.restype = ctypes.c_int
    return lib


def c_sums_function():
    """The C function ``phri_metric_sums`` of ``metrics.c`` (built by the step loop's
    builder, ``orchestrator.engine.steploop.compiled``), or None where it cannot be built
    (then the lists compute the metrics)."""
    from ..engine import steploop

    lib, _ = steploop.compiled(C_SOURCE, _load_c)
    return None if lib is None else lib.phri_metric_sums


def metrics_in_c(time, x, x_des, v, F_h, F_r, *, sums):
    """:func:`compute_metrics` by ``sums`` (:func:`c_sums_function`): the operations of
    :func:`metrics_on_lists` in C, in the same order."""
    cols = [_floats(c) for c in (time, x, x_des, v, F_h, F_r)]
    n = len(cols[0])
    if n < 2:
        raise ValueError("metrics need at least two recorded time points")
    if any(len(c) != n for c in cols):
        raise ValueError("metrics need columns of one length")
    out = array("d", bytes(8 * N_SUMS))
    sums(*(c.buffer_info()[0] for c in cols), n, 1, out.buffer_info()[0])
    t = cols[0]
    return _from_sums(out, t[-1] - t[0])


def metrics_on_arrays(time, x, x_des, v, F_h, F_r):
    """:func:`compute_metrics` with numpy, in few passes: the element-wise operations of
    the definitions (``numpy.trapezoid``, :func:`_held_average`, :func:`internal_force`,
    :func:`internal_force_241`, :func:`abs_velocity_integrals`), each on the steps
    k = 1..n the sums read, written into the rows of one block, and the block's rows
    summed in one reduction (each row a contiguous run: numpy's pairwise sum, as
    ``numpy.sum`` of that row alone). The same bits as those functions composed
    (``tests/test_metrics_lean.py``)."""
    import numpy as np

    t = np.asarray(time, dtype=float)
    x, x_des, v, F_h, F_r = (np.asarray(c, dtype=float) for c in (x, x_des, v, F_h, F_r))
    if t.ndim != 1 or len(t) < 2:
        raise ValueError("metrics need at least two recorded time points")
    dt = t[1:] - t[:-1]  # numpy.diff
    n = len(dt)
    # the rows summed: 0-4 the held forces |F_r|, |F_h|, |F_r + F_h|, |(2.40)|, |(2.41)|
    # times dt; 5-7 |F_r|, |F_h|, |F_r + F_h| times the integral of |v|; 8-9 the trapezoids
    block = np.empty((10, n))
    r, h = F_r[1:], F_h[1:]
    absr, absh = block[0], block[1]
    np.abs(r, out=absr)
    np.abs(h, out=absh)
    np.abs(np.add(r, h), out=block[2])
    opposing = h * r <= 0.0
    # (2.40) the smaller of two opposing forces, (2.41) -F_r when they disagree: |.| of each
    np.copyto(block[3], np.where(opposing, np.where(absh <= absr, absh, absr), 0.0))
    np.copyto(block[4], np.where(opposing, absr, 0.0))
    # int |v| over each step, v linear in it (abs_velocity_integrals)
    a, b = v[:-1], v[1:]
    speed = np.abs(a) + np.abs(b)
    tri = speed.copy()
    with np.errstate(divide="ignore", invalid="ignore"):  # inf / inf: NaN, as before
        np.divide(a * a + b * b, speed, out=tri, where=a * b < 0.0)
    np.multiply(0.5 * dt, tri, out=speed)
    np.multiply(block[:3], speed, out=block[5:8])
    np.multiply(block[:5], dt, out=block[:5])
    # the trapezoids of (x_des - x)^2 and (t - t0) (x_des - x)^2 (numpy.trapezoid)
    y = np.empty((2, n + 1))
    np.square(np.subtract(x_des, x), out=y[0])
    np.multiply(t - t[0], y[0], out=y[1])
    trap = block[8:]
    np.add(y[:, 1:], y[:, :-1], out=trap)
    np.multiply(dt, trap, out=trap)
    np.divide(trap, 2.0, out=trap)
    (Fr_avg, Fh_avg, _, Fint_avg, F241_avg, E_r, E_h, E_total, ISE, ITSE) = \
        np.add.reduce(block, axis=1).tolist()
    return _from_sums((Fr_avg, Fh_avg, Fint_avg, F241_avg, E_r, E_h, E_total, ISE, ITSE),
                      float(t[-1] - t[0]))


def metrics_on_lists(time, x, x_des, v, F_h, F_r):
    """:func:`compute_metrics` with the standard library: the operations of
    :func:`metrics_on_arrays` element by element, in numpy's order."""
    t, x, x_des, v, F_h, F_r = (_floats(c) for c in (time, x, x_des, v, F_h, F_r))
    if len(t) < 2:
        raise ValueError("metrics need at least two recorded time points")
    if not len(t) == len(x) == len(x_des) == len(v) == len(F_h) == len(F_r):
        raise ValueError("metrics need columns of one length")
    dt = array("d", (b - a for a, b in pairwise(t)))
    err2 = array("d", ((d - p) * (d - p) for p, d in zip(x, x_des, strict=True)))
    speed = array("d")  # int |v| over each step (abs_velocity_integrals)
    for h, (a, b) in zip(dt, pairwise(v), strict=True):
        s = abs(a) + abs(b)
        speed.append(0.5 * h * ((a * a + b * b) / s if a * b < 0.0 else s))
    Fr1, Fh1 = F_r[1:], F_h[1:]
    E_r = pairwise_sum(array("d", (abs(f) * w
                                   for f, w in zip(Fr1, speed, strict=True))))  # (3.6)
    E_h = pairwise_sum(array("d", (abs(f) * w
                                   for f, w in zip(Fh1, speed, strict=True))))  # (3.7)
    E_total = pairwise_sum(array("d", (abs(r + h) * w
                                       for r, h, w in zip(Fr1, Fh1, speed, strict=True))))
    t0 = t[0]
    # (2.40): the smaller of two opposing forces, signed; (2.41): -F_r when they disagree
    f_int = array("d", ((h if abs(h) <= abs(r) else -r) if h * r <= 0.0 else 0.0
                        for h, r in zip(F_h, F_r, strict=True)))
    f_241 = array("d", (-r if h * r <= 0.0 else 0.0 for h, r in zip(F_h, F_r, strict=True)))
    return _from_sums((
        _held(array("d", map(abs, F_r)), dt),  # (3.3)
        _held(array("d", map(abs, F_h)), dt),  # (3.4)
        _held(array("d", map(abs, f_int)), dt),  # (3.5)
        _held(array("d", map(abs, f_241)), dt),  # (3.5), (2.41)
        E_r, E_h, E_total,
        _trapezoid(err2, dt),  # (3.1)
        _trapezoid(array("d", ((tk - t0) * e for tk, e in zip(t, err2, strict=True))),
                   dt),  # (3.2)
    ), t[-1] - t[0])


def metrics_from_timeseries(df, plant="plant"):
    """Metrics from a time-series DataFrame with ``COMPONENT.VARIABLE`` columns, read as
    one array (the same numbers; pandas deep-copies a frame's ``attrs``, the units, into
    every column it hands out, which cost a batch run about 2 ms for six columns). Only
    ``df.columns`` and ``df.to_numpy(dtype=float)`` are read, so a batch host passes the
    recorded table itself (``batch.runners.RunTable``)."""
    names = ["time", *(f"{plant}.{name}" for name in METRIC_INPUTS)]
    position = {c: i for i, c in enumerate(df.columns)}
    where = [position[name] for name in names]  # KeyError: a column is missing
    table = df.to_numpy(dtype=float)
    sums = _compiled_sums(table, where)
    if sums is not None:
        return _from_sums(sums, float(table[-1, where[0]] - table[0, where[0]]))
    if "numpy" in sys.modules:  # the columns gathered into contiguous rows: the metrics'
        # element-wise operations then run on unit strides (the same values, the same bits)
        return metrics_on_arrays(*table.T[where])
    return compute_metrics(*(table[:, j] for j in where))


def _compiled_sums(table, where):
    """The sums of :func:`_from_sums` from a 2-D float64 array (its columns ``where``: time,
    x, x_des, v, F_h, F_r) by :func:`c_sums_function`, in either memory layout, or None: no
    compiled library (no C compiler), or a table it does not take (fewer than two rows,
    another type, strides that are not whole elements)."""
    import ctypes

    shape, strides = getattr(table, "shape", ()), getattr(table, "strides", ())
    if (len(shape) != 2 or shape[0] < 2 or getattr(table, "dtype", None) is None
            or table.dtype.char != "d" or strides[0] % 8 or strides[1] % 8):
        return None
    fn = c_sums_function()
    if fn is None:
        return None
    base = table.__array_interface__["data"][0]
    out = (ctypes.c_double * N_SUMS)()
    if fn(*(base + j * strides[1] for j in where), shape[0], strides[0] // 8,
          ctypes.addressof(out)) != 0:
        return None  # cannot happen with two rows or more: the arrays compute them
    return tuple(out)
