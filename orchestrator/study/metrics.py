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

Two internal-force columns, both on the true forces (the human's and the robot's actual
force on the table): ``F_int_avg_241`` follows (2.41), as the thesis computes it ("the
internal force in our approach is calculated as (2.41)": the robot is the one
responsible for a disagreement, F_int = -F_r whenever F_h F_r <= 0), and the claim
catalogue reads it; ``F_int_avg`` follows the symmetric (2.40), the smaller of two
opposing forces, kept as the second reading (docs/claims.md).
"""

import numpy as np

METRIC_UNITS = {  # the metrics.csv columns and their units, in column order
    "ISE": "m2.s", "ITSE": "m2.s2", "F_r_avg": "N", "F_h_avg": "N", "F_int_avg": "N",
    "E_r": "J", "E_h": "J", "efficiency": "1", "relative_effort": "1", "F_int_avg_241": "N",
}
METRIC_COLUMNS = tuple(METRIC_UNITS)
METRIC_INPUTS = ("x", "x_des", "v", "F_h", "F_r_act")  # the plant outputs the metrics read


def internal_force(F_h, F_r):
    """Internal (wasted) force of (2.40): the smaller of two opposing forces, signed."""
    F_h = np.asarray(F_h, dtype=float)
    F_r = np.asarray(F_r, dtype=float)
    opposing = F_h * F_r <= 0.0
    human_smaller = np.abs(F_h) <= np.abs(F_r)
    return np.where(opposing, np.where(human_smaller, F_h, -F_r), 0.0)


def internal_force_241(F_h, F_r):
    """Internal force of (2.41): -F_r whenever the partners disagree (F_h F_r <= 0), else 0."""
    F_h = np.asarray(F_h, dtype=float)
    F_r = np.asarray(F_r, dtype=float)
    return np.where(F_h * F_r <= 0.0, -F_r, 0.0)


def _integral(y, t):
    return float(np.trapezoid(y, t))


def _held_average(y, t):
    """Average of a force held over each step (value at t_k acts over [t_(k-1), t_k])."""
    return float(np.sum(y[1:] * np.diff(t))) / float(t[-1] - t[0])


def abs_velocity_integrals(time, v):
    """Per step k = 1..n: the integral of |v| over [t_(k-1), t_k] with v linear in between.

    Same sign at both ends: h (|a| + |b|) / 2. A sign change inside the step: the
    two triangles, h (a^2 + b^2) / (2 (|a| + |b|)).
    """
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
    t = np.asarray(time, dtype=float)
    v = np.asarray(v, dtype=float)
    F = np.asarray(F, dtype=float)
    return float(np.sum(F[1:] * 0.5 * (v[:-1] + v[1:]) * np.diff(t)))


def compute_metrics(time, x, x_des, v, F_h, F_r):
    """The metrics of (3.1)-(3.8) as a dict (keys ``METRIC_COLUMNS``).

    ``relative_effort`` = E_h / E_r (Figure 4.6a); ``F_int_avg`` is (3.5) with (2.40),
    ``F_int_avg_241`` (3.5) with (2.41).
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(x, dtype=float)
    x_des = np.asarray(x_des, dtype=float)
    v = np.asarray(v, dtype=float)
    F_h = np.asarray(F_h, dtype=float)
    F_r = np.asarray(F_r, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError("metrics need at least two recorded time points")
    err2 = (x_des - x) ** 2
    speed = abs_velocity_integrals(t, v)  # int |v| over each step
    E_r = float(np.sum(np.abs(F_r[1:]) * speed))  # (3.6)
    E_h = float(np.sum(np.abs(F_h[1:]) * speed))  # (3.7)
    E_total = float(np.sum(np.abs(F_r[1:] + F_h[1:]) * speed))
    return {
        "ISE": _integral(err2, t),  # (3.1)
        "ITSE": _integral((t - t[0]) * err2, t),  # (3.2)
        "F_r_avg": _held_average(np.abs(F_r), t),  # (3.3)
        "F_h_avg": _held_average(np.abs(F_h), t),  # (3.4)
        "F_int_avg": _held_average(np.abs(internal_force(F_h, F_r)), t),  # (3.5)
        "E_r": E_r,
        "E_h": E_h,
        "efficiency": E_total / (E_r + E_h) if E_r + E_h > 0.0 else float("nan"),  # (3.8)
        "relative_effort": E_h / E_r if E_r > 0.0 else float("nan"),
        "F_int_avg_241": _held_average(np.abs(internal_force_241(F_h, F_r)), t),  # (3.5), (2.41)
    }


def metrics_from_timeseries(df, plant="plant"):
    """Metrics from a time-series DataFrame with ``COMPONENT.VARIABLE`` columns, read one
    column at a time (the same numbers; selecting the six columns as one frame first
    cost a batch run about 2 ms more, pandas' look-up of a list of labels)."""
    names = ["time", *(f"{plant}.{name}" for name in METRIC_INPUTS)]
    return compute_metrics(*(df[name].to_numpy(dtype=float) for name in names))
