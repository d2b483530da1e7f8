"""Who leads the table: each partner's driving and braking work, and the table's lead or lag.

Section 2 of the thesis, after (2.40): "the human operator is the leader and the robot is
the follower. Also, the robot always complies with the human operator." These measures
say, from a run's time series, whether the simulation does that (docs/who-leads.md).

Work. With the project's integration convention (orchestrator.study.metrics: the force
recorded at t_k is held over [t_(k-1), t_k], the velocity is linear over the step), the
work of a force F over step k is w_k = F_k (v_(k-1) + v_k) / 2 h_k. A partner's
*driving* work is the sum of its positive w_k, its *braking* work minus the sum of its
negative ones; driving minus braking is its net work (``metrics.net_work``). On the
frictionless table of (2.5) the two partners' net works add up to the change of kinetic
energy, zero over a rest-to-rest move: a robot that puts in net energy makes the human
a net brake.

Moves and phases, from the reference x_des alone. Step k *moves* when x_des changes over
it; a *move* is a maximal run of consecutive moving steps in one direction (a reversal
without a pause starts a new move). Its *accelerate* phase is the points up to the step
of largest |dx_des| (the peak reference speed; the middle of a minimum-jerk segment),
its *decelerate* phase the rest of the move, its *hold* the points after it until the
next move starts. A *transport* is a move with its hold: the steps from the move's first point to
the next move's first point (the last one to the end of the run). The time before the
first move belongs to no transport.

Lead. The signed lead of the table is d (x - x_des), d = +1 for a move towards larger x,
-1 otherwise, and the hold keeps the direction of its move: positive when the table is
ahead of the human's reference, negative when it lags. Per phase: the largest lead over
every move (``lead_acc``, ``lead_dec``, ``lead_hold``, m) and the mean lead over the
phase's points (``lead_acc_mean``, ...).

Following. The robot's law (2.32) is a damping term b v beside the part Kp e driven by
the predictor, which carries the estimated human force. ``follow_lag`` fits
F_r(t) = kappa F_h(t - s) + beta v(t) by least squares at every whole-sample shift s and
keeps the best fit: s is the lag of the part of the robot's force that copies the
human's, with the damping beta v taken out. A plain cross-correlation of F_r with F_h
mixes the two, and reads a damper (whose force is a quarter period ahead of the
acceleration the human's force produces) as a robot that is ahead of the human.
"""

import numpy as np

WORK_COLUMNS = ("W_h_drive", "W_h_brake", "W_r_drive", "W_r_brake", "W_h_net_min", "W_r_net_max")
PHASES = ("acc", "dec", "hold")
LEAD_COLUMNS = tuple(f"lead_{p}" for p in PHASES) + tuple(f"lead_{p}_mean" for p in PHASES)
LEADERSHIP_COLUMNS = WORK_COLUMNS + LEAD_COLUMNS
UNITS = {**{c: "J" for c in WORK_COLUMNS}, **{c: "m" for c in LEAD_COLUMNS}}


def step_work(time, v, F):
    """w_k = F_k (v_(k-1) + v_k) / 2 h_k for k = 1..n (the work of the held force per step)."""
    t = np.asarray(time, dtype=float)
    v = np.asarray(v, dtype=float)
    F = np.asarray(F, dtype=float)
    return F[1:] * 0.5 * (v[:-1] + v[1:]) * np.diff(t)


def moves(x_des):
    """The moves of a reference: a list of (first point, last point, direction, peak step).

    Points are indices into x_des; step k joins point k-1 to point k. ``peak step`` is
    the step of largest |dx_des| within the move.
    """
    x_des = np.asarray(x_des, dtype=float)
    dx = np.diff(x_des)
    sign = np.sign(dx)
    out = []
    k, n = 0, len(dx)
    while k < n:
        if sign[k] == 0.0:
            k += 1
            continue
        j = k
        while j + 1 < n and sign[j + 1] == sign[k]:
            j += 1
        # steps k..j move in one direction: points k..j+1
        peak = k + int(np.argmax(np.abs(dx[k:j + 1])))
        out.append((k, j + 1, float(sign[k]), peak + 1))
        k = j + 1
    return out


def transports(x_des):
    """[(first point, end point exclusive)] of each move with its hold (see the module)."""
    found = moves(x_des)
    starts = [m[0] for m in found]
    return list(zip(starts, starts[1:] + [len(x_des)], strict=True)) if starts else []


def work_split(time, x_des, v, F_h, F_r):
    """{W_h_drive, W_h_brake, W_r_drive, W_r_brake, W_h_net_min, W_r_net_max} in J.

    ``W_h_net_min``: the smallest net work of the human over the run's transports;
    positive means the human put more energy in than it took out in every transport.
    ``W_r_net_max``: the largest net work of the robot over the transports; zero or
    negative means the robot never put net energy into a transport. (The two differ by
    the change of kinetic energy over a transport, zero for a move that ends at rest.)
    Both are 0 when the reference never moves.
    """
    w_h = step_work(time, v, F_h)
    w_r = step_work(time, v, F_r)
    nets, robot = [], []
    for first, end in transports(x_des):
        # steps first+1 .. end (step k is w_h[k - 1]): the transports' steps partition the run's
        # steps from the first move on
        nets.append(float(np.sum(w_h[first:end])))
        robot.append(float(np.sum(w_r[first:end])))
    return {"W_h_drive": float(np.sum(w_h[w_h > 0.0])),
            "W_h_brake": float(-np.sum(w_h[w_h < 0.0])),
            "W_r_drive": float(np.sum(w_r[w_r > 0.0])),
            "W_r_brake": float(-np.sum(w_r[w_r < 0.0])),
            "W_h_net_min": min(nets) if nets else 0.0,
            "W_r_net_max": max(robot) if robot else 0.0}


def phase_points(x_des):
    """{"acc": [(indices, direction)], "dec": [...], "hold": [...]} of the reference's moves."""
    found = moves(x_des)
    n = len(x_des)
    out = {p: [] for p in PHASES}
    for i, (first, last, d, peak) in enumerate(found):
        out["acc"].append((np.arange(first, peak), d))
        out["dec"].append((np.arange(peak, last + 1), d))
        nxt = found[i + 1][0] if i + 1 < len(found) else n
        if nxt > last + 1:
            out["hold"].append((np.arange(last + 1, nxt), d))
    return out


def lead_lag(x, x_des):
    """{lead_acc, lead_dec, lead_hold, lead_acc_mean, ...} in m (0 for a phase that never occurs).

    ``lead_P``: the largest signed lead d (x - x_des) over the points of phase P of every
    move; ``lead_P_mean``: its mean over those points.
    """
    x = np.asarray(x, dtype=float)
    x_des = np.asarray(x_des, dtype=float)
    out = {}
    for phase, parts in phase_points(x_des).items():
        leads = np.concatenate([d * (x[idx] - x_des[idx]) for idx, d in parts if len(idx)]
                               or [np.zeros(0)])
        out[f"lead_{phase}"] = float(np.max(leads)) if len(leads) else 0.0
        out[f"lead_{phase}_mean"] = float(np.mean(leads)) if len(leads) else 0.0
    return {c: out[c] for c in LEAD_COLUMNS}


def follow_lag(time, F_h, F_r, v, max_lag=1.0):
    """(s, kappa, beta): the best fit of F_r(t) = kappa F_h(t - s) + beta v(t) (see the module).

    s in seconds, a whole number of samples of the (uniform) time grid within
    +-``max_lag``; the fit at each shift uses the points both series cover, and the
    shift with the least mean squared residual wins (the smaller |s| on a tie). NaNs when
    the grid is not uniform (a shift in samples would not be a shift in time).
    """
    t = np.asarray(time, dtype=float)
    F_h, F_r, v = (np.asarray(a, dtype=float) for a in (F_h, F_r, v))
    h = (t[-1] - t[0]) / (len(t) - 1)
    if not np.allclose(np.diff(t), h, rtol=1e-6, atol=0.0):
        return (float("nan"),) * 3
    n = min(int(round(max_lag / h)), len(t) - 3)
    best = None
    for k in sorted(range(-n, n + 1), key=abs):
        if k >= 0:  # F_r at t_j against F_h at t_(j-k)
            y, f, w = F_r[k:], F_h[:len(F_h) - k], v[k:]
        else:
            y, f, w = F_r[:k], F_h[-k:], v[:k]
        X = np.column_stack([f, w])
        coef = np.linalg.lstsq(X, y, rcond=None)[0]
        r = y - X @ coef
        mse = float(r @ r) / len(y)
        if best is None or mse < best[0]:
            best = (mse, k * h, float(coef[0]), float(coef[1]))
    return best[1:]


def leadership(time, x, x_des, v, F_h, F_r):
    """Every measure of this module for one run (keys ``LEADERSHIP_COLUMNS``)."""
    return {**work_split(time, x_des, v, F_h, F_r), **lead_lag(x, x_des)}


def leadership_from_timeseries(df, plant="plant"):
    """``leadership`` from a time-series DataFrame with ``COMPONENT.VARIABLE`` columns."""
    col = {n: df[f"{plant}.{n}"].to_numpy(dtype=float)
           for n in ("x", "x_des", "v", "F_h", "F_r_act")}
    return leadership(df["time"].to_numpy(dtype=float), col["x"], col["x_des"], col["v"],
                      col["F_h"], col["F_r_act"])


def follow_lag_from_timeseries(df, plant="plant"):
    """``follow_lag`` (s, kappa, beta) from a time-series DataFrame, on the true forces."""
    def col(n):
        return df[f"{plant}.{n}"].to_numpy(dtype=float)
    return follow_lag(df["time"].to_numpy(dtype=float), col("F_h"), col("F_r_act"), col("v"))
