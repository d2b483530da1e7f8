"""Planar performance measures: (3.1)-(3.8) generalised to the pose (x, y, theta).

Integrated as in 1D (``orchestrator.study.metrics``): the position and heading
errors by the trapezoidal rule; the forces and torques recorded at t_k are held over
[t_(k-1), t_k], so averages are sums of |F_k| (t_k - t_(k-1)), and a power F_k . v is
integrated exactly over the step with v linear in it (a held force), pairing F_k with
v_(k-1) and v_k; the rotational power T_k omega is paired the same way (exact when the
moment arm turns little over a step). With e = (cos theta, sin theta), n = (-sin theta,
cos theta), the half-length L/2 and the partners' moments about the table's centre

    T_h = tau_h - (L/2) F_h . n,    T_r = tau_r + (L/2) F_r . n,

- ``ISE``/``ITSE``: (3.1)/(3.2) on the centre's position error |c_des - c|^2;
  ``ISE_theta``/``ITSE_theta`` the same on the heading error (rad).
- ``F_r_avg``/``F_h_avg``: (3.3)/(3.4) on the force magnitudes |F|;
  ``tau_r_avg``/``tau_h_avg``: mean |T| (moments about the centre).
- ``F_int_avg``: (2.40) on the grasp-line components F . e (the only force pair that
  squeezes or stretches the table without moving it), (3.5);
  ``tau_int_avg``: (2.40) on the moments T_h, T_r (opposing moments fight over the
  rotation: the smaller is wasted).
- energies: each partner's power at its grasp, F . p' + tau omega, split into its
  translational part F . v_c and its rotational part T omega; ``E_r``/``E_h``
  (3.6)/(3.7) are the sums of the magnitudes, ``E_*_trans``/``E_*_rot`` the parts.
- ``efficiency`` (3.8): (int |(F_r + F_h) . v_c| + int |(T_r + T_h) omega|) / (E_r + E_h);
  ``relative_effort`` = E_h / E_r.

Along the axis (theta = y = 0, no torques) each reduces to its 1D definition and
the rotational ones are zero.

Success (``docs/planar.md``, "What success means"): with the table's corners
k_1..k_4 (an L x W rectangle) at the pose and at the reference pose,

- ``final_pos_err``/``final_theta_err``: |c_des - c| and |theta_des - theta| at the end;
- ``peak_pos_err``/``peak_theta_err``: their largest values over the run;
- ``path_dev``: the peak deviation from the human's intended path, time left out:
  max_t min_s max_k |k_i(pose(t)) - k_i(pose_des(s))|, how far the table's footprint
  strays from every pose the reference passes through (lagging along the path costs
  nothing, cutting a corner does);
- ``diverged``: 1 when the centre was ever more than L/2 off the reference or the
  heading more than pi/2 (no carrier carries on), else 0;
- ``success``: 1 when final_pos_err <= 0.10 m, final_theta_err <= 0.10 rad,
  path_dev <= 0.25 m and the run did not diverge (``SUCCESS``).
"""

import numpy as np

from ..metrics import _held_average, _integral, internal_force, internal_force_241

PLANAR_METRIC_UNITS = {
    "ISE": "m2.s", "ITSE": "m2.s2", "ISE_theta": "rad2.s", "ITSE_theta": "rad2.s2",
    "F_r_avg": "N", "F_h_avg": "N", "tau_r_avg": "N.m", "tau_h_avg": "N.m",
    "F_int_avg": "N", "tau_int_avg": "N.m",
    "E_r": "J", "E_h": "J", "E_r_trans": "J", "E_r_rot": "J", "E_h_trans": "J", "E_h_rot": "J",
    "efficiency": "1", "relative_effort": "1",
    "final_pos_err": "m", "final_theta_err": "rad", "peak_pos_err": "m", "peak_theta_err": "rad",
    "path_dev": "m", "diverged": "1", "success": "1", "F_int_avg_241": "N",
}
# the success criteria (docs/planar.md, "What success means"): largest values
SUCCESS = {"final_pos_err": 0.10, "final_theta_err": 0.10, "path_dev": 0.25}
DEFAULT_WIDTH = 1.0  # m, the plant's default table width W
PLANAR_METRIC_COLUMNS = tuple(PLANAR_METRIC_UNITS)
PLANAR_METRIC_INPUTS = ("x", "y", "theta", "vx", "vy", "omega", "x_des", "y_des", "theta_des",
                        "F_h_x", "F_h_y", "tau_h", "F_r_act_x", "F_r_act_y", "tau_r_act")


def _abs_work(t, before, after):
    """sum_k int |P| over [t_(k-1), t_k] for P linear from before[k] to after[k] (k >= 1)."""
    h, a, b = np.diff(t), before[1:], after[1:]
    s = np.abs(a) + np.abs(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        tri = np.where(a * b < 0.0, (a * a + b * b) / s, s)
    return float(np.sum(0.5 * h * tri))


def _power_ends(fx, fy, vx, vy):
    """(F_k . v_(k-1), F_k . v_k) per point (the first entry is unused)."""
    before = fx * np.concatenate(([0.0], vx[:-1])) + fy * np.concatenate(([0.0], vy[:-1]))
    return before, fx * vx + fy * vy


def corners(x, y, theta, L, W):
    """The table's four corners at the poses (arrays): shape (n, 4, 2)."""
    local = np.array([[0.5 * L, 0.5 * W], [-0.5 * L, 0.5 * W], [-0.5 * L, -0.5 * W],
                      [0.5 * L, -0.5 * W]])
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    return np.stack((x[:, None] + c * local[:, 0] - s * local[:, 1],
                     y[:, None] + s * local[:, 0] + c * local[:, 1]), axis=-1)


def path_deviation(actual, reference, chunk=256):
    """max_t min_s max_k |actual[t, k] - reference[s, k]| for corner arrays (n, 4, 2)."""
    worst = 0.0
    for i in range(0, len(actual), chunk):
        a = actual[i:i + chunk]
        d = np.sqrt(((a[:, None, :, :] - reference[None, :, :, :]) ** 2).sum(-1)).max(-1)
        worst = max(worst, float(d.min(axis=1).max()))
    return worst


def success_metrics(s, L, W):
    """The success measures (module docstring) from the pose and reference arrays."""
    pos = np.hypot(s["x_des"] - s["x"], s["y_des"] - s["y"])
    th = np.abs(s["theta_des"] - s["theta"])
    dev = path_deviation(corners(s["x"], s["y"], s["theta"], L, W),
                         corners(s["x_des"], s["y_des"], s["theta_des"], L, W))
    diverged = bool(pos.max() > 0.5 * L or th.max() > 0.5 * np.pi)
    out = {"final_pos_err": float(pos[-1]), "final_theta_err": float(th[-1]),
           "peak_pos_err": float(pos.max()), "peak_theta_err": float(th.max()),
           "path_dev": dev, "diverged": float(diverged)}
    ok = not diverged and all(out[k] <= limit for k, limit in SUCCESS.items())
    out["success"] = float(ok)
    return out


def planar_metrics(time, series, L, W=DEFAULT_WIDTH):
    """The planar metrics (keys ``PLANAR_METRIC_COLUMNS``) from arrays named as
    ``PLANAR_METRIC_INPUTS`` in ``series``, the table length L and width W (m)."""
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError("metrics need at least two recorded time points")
    s = {k: np.asarray(series[k], dtype=float) for k in PLANAR_METRIC_INPUTS}
    half = 0.5 * float(L)
    c, sn = np.cos(s["theta"]), np.sin(s["theta"])
    # along e and n
    f_h_e = s["F_h_x"] * c + s["F_h_y"] * sn
    f_r_e = s["F_r_act_x"] * c + s["F_r_act_y"] * sn
    f_h_n = -s["F_h_x"] * sn + s["F_h_y"] * c
    f_r_n = -s["F_r_act_x"] * sn + s["F_r_act_y"] * c
    T_h = s["tau_h"] - half * f_h_n
    T_r = s["tau_r_act"] + half * f_r_n
    err2 = (s["x_des"] - s["x"]) ** 2 + (s["y_des"] - s["y"]) ** 2
    th2 = (s["theta_des"] - s["theta"]) ** 2
    zero = np.zeros_like(t)
    Fx, Fy = s["F_r_act_x"] + s["F_h_x"], s["F_r_act_y"] + s["F_h_y"]
    E_r_trans = _abs_work(t, *_power_ends(s["F_r_act_x"], s["F_r_act_y"], s["vx"], s["vy"]))
    E_h_trans = _abs_work(t, *_power_ends(s["F_h_x"], s["F_h_y"], s["vx"], s["vy"]))
    E_r_rot = _abs_work(t, *_power_ends(T_r, zero, s["omega"], zero))
    E_h_rot = _abs_work(t, *_power_ends(T_h, zero, s["omega"], zero))
    E_r, E_h = E_r_trans + E_r_rot, E_h_trans + E_h_rot
    E_total = (_abs_work(t, *_power_ends(Fx, Fy, s["vx"], s["vy"]))
               + _abs_work(t, *_power_ends(T_r + T_h, zero, s["omega"], zero)))
    t0 = t - t[0]
    return {
        "ISE": _integral(err2, t), "ITSE": _integral(t0 * err2, t),
        "ISE_theta": _integral(th2, t), "ITSE_theta": _integral(t0 * th2, t),
        "F_r_avg": _held_average(np.hypot(s["F_r_act_x"], s["F_r_act_y"]), t),
        "F_h_avg": _held_average(np.hypot(s["F_h_x"], s["F_h_y"]), t),
        "tau_r_avg": _held_average(np.abs(T_r), t), "tau_h_avg": _held_average(np.abs(T_h), t),
        "F_int_avg": _held_average(np.abs(internal_force(f_h_e, f_r_e)), t),
        "tau_int_avg": _held_average(np.abs(internal_force(T_h, T_r)), t),
        "E_r": E_r, "E_h": E_h, "E_r_trans": E_r_trans, "E_r_rot": E_r_rot,
        "E_h_trans": E_h_trans, "E_h_rot": E_h_rot,
        "efficiency": E_total / (E_r + E_h) if E_r + E_h > 0.0 else float("nan"),
        "relative_effort": E_h / E_r if E_r > 0.0 else float("nan"),
        **success_metrics(s, float(L), float(W)),
        "F_int_avg_241": _held_average(np.abs(internal_force_241(f_h_e, f_r_e)), t),  # (2.41)
    }


def planar_metrics_from_timeseries(df, L, plant="plant", W=DEFAULT_WIDTH):
    """Planar metrics from a time-series DataFrame with ``COMPONENT.VARIABLE`` columns."""
    return planar_metrics(df["time"], {k: df[f"{plant}.{k}"] for k in PLANAR_METRIC_INPUTS},
                          L, W)
