"""Metrics (3.1)-(3.8) and the internal force (2.40) on synthetic series with known integrals.

Every expected value is an integral done by hand. Forces are held over the step
ending at their sample (zero-order hold) and the velocity is linear within a step,
so force averages and energies are exact for such series; the position error uses
the trapezoidal rule, exact where the integrand is at most linear in t, otherwise
within the rule's own error bound.
"""

import numpy as np
import pandas as pd
import pytest

from orchestrator.study.metrics import (
    METRIC_COLUMNS,
    compute_metrics,
    internal_force,
    internal_force_241,
    metrics_from_timeseries,
    net_work,
)

T = 8.0
N = 801  # h = 10 ms
t = np.linspace(0.0, T, N)
h = T / (N - 1)


def series(err=0.0, v=0.0, F_h=0.0, F_r=0.0):
    """Arrays for compute_metrics from constants or arrays; x_des = x + err."""
    def full(a):
        return np.broadcast_to(np.asarray(a, dtype=float), t.shape).copy()

    x = np.zeros_like(t)
    return dict(time=t, x=x, x_des=x + full(err), v=full(v), F_h=full(F_h), F_r=full(F_r))


def test_metric_columns():
    m = compute_metrics(**series(err=0.1, v=0.2, F_h=10.0, F_r=5.0))
    assert set(m) == set(METRIC_COLUMNS)
    assert {"ISE", "ITSE", "F_r_avg", "F_h_avg", "F_int_avg", "E_r", "E_h",
            "efficiency"} <= set(m)


@pytest.mark.parametrize("c", [0.05, -0.2, 1.0])
def test_constant_error(c):
    """(3.1) ISE = c^2 T; (3.2) ITSE = c^2 T^2 / 2 (trapezoid exact: integrand linear)."""
    m = compute_metrics(**series(err=c))
    assert m["ISE"] == pytest.approx(c * c * T, rel=1e-12)
    assert m["ITSE"] == pytest.approx(c * c * T * T / 2.0, rel=1e-12)


@pytest.mark.parametrize("alpha", [0.01, -0.3])
def test_linear_error(alpha):
    """e = alpha t: ISE = alpha^2 T^3 / 3, ITSE = alpha^2 T^4 / 4.

    Trapezoid error for f = alpha^2 t^2: T h^2 f''/12 = alpha^2 T h^2 / 6; for
    f = alpha^2 t^3 at most alpha^2 T^2 h^2 / 2.
    """
    m = compute_metrics(**series(err=alpha * t))
    a2 = alpha * alpha
    assert m["ISE"] == pytest.approx(a2 * T ** 3 / 3.0, abs=a2 * T * h * h / 6.0 + 1e-15)
    assert m["ITSE"] == pytest.approx(a2 * T ** 4 / 4.0, abs=a2 * T ** 2 * h * h / 2.0 + 1e-15)
    # the trapezoid is not exact here, so the bound is not vacuous
    assert m["ISE"] != a2 * T ** 3 / 3.0


def test_constant_forces_and_velocity_opposing_forces():
    """F_h = 50 N, F_r = -30 N, v = 0.2 m/s for T s, all by hand.

    (3.3) F_r_avg = 30, (3.4) F_h_avg = 50; (2.40) opposing with |F_h| > |F_r|:
    F_int = -F_r = 30 so (3.5) F_int_avg = 30; (3.6) E_r = 30 * 0.2 T = 6 T;
    (3.7) E_h = 10 T; (3.8) efficiency = |20 * 0.2| T / (16 T) = 0.25.
    """
    m = compute_metrics(**series(v=0.2, F_h=50.0, F_r=-30.0))
    assert m["ISE"] == 0.0 and m["ITSE"] == 0.0
    assert m["F_r_avg"] == pytest.approx(30.0, rel=1e-12)
    assert m["F_h_avg"] == pytest.approx(50.0, rel=1e-12)
    assert m["F_int_avg"] == pytest.approx(30.0, rel=1e-12)
    assert m["E_r"] == pytest.approx(6.0 * T, rel=1e-12)
    assert m["E_h"] == pytest.approx(10.0 * T, rel=1e-12)
    assert m["efficiency"] == pytest.approx(0.25, rel=1e-12)
    assert m["relative_effort"] == pytest.approx(10.0 / 6.0, rel=1e-12)


def test_agreeing_forces_are_fully_efficient_and_conflict_free():
    m = compute_metrics(**series(v=-0.4, F_h=-25.0, F_r=-15.0))
    assert m["F_int_avg"] == 0.0
    assert m["efficiency"] == pytest.approx(1.0, rel=1e-12)
    assert m["E_r"] == pytest.approx(15.0 * 0.4 * T, rel=1e-12)
    assert m["E_h"] == pytest.approx(25.0 * 0.4 * T, rel=1e-12)


def test_fully_cancelling_forces_have_zero_efficiency():
    m = compute_metrics(**series(v=0.1, F_h=40.0, F_r=-40.0))
    assert m["efficiency"] == 0.0
    assert m["F_int_avg"] == pytest.approx(40.0, rel=1e-12)


def test_linear_velocity_energy():
    """v = beta t, F constant: E = |F| beta T^2 / 2 (integrand linear: trapezoid exact)."""
    beta = 0.05
    m = compute_metrics(**series(v=beta * t, F_h=20.0, F_r=-8.0))
    assert m["E_r"] == pytest.approx(8.0 * beta * T * T / 2.0, rel=1e-12)
    assert m["E_h"] == pytest.approx(20.0 * beta * T * T / 2.0, rel=1e-12)
    assert m["efficiency"] == pytest.approx(12.0 / 28.0, rel=1e-12)


def test_sign_changing_velocity_energy_uses_absolute_power():
    """v = sin(pi t / T * 4): int |F v| dt = |F| * 4 * (2 T / (4 pi)) = 2 |F| T / pi."""
    v = np.sin(4.0 * np.pi * t / T)
    m = compute_metrics(**series(v=v, F_h=10.0, F_r=0.0))
    assert m["E_h"] == pytest.approx(2.0 * 10.0 * T / np.pi, rel=1e-3)
    assert m["E_r"] == 0.0
    assert np.isnan(m["relative_effort"])  # E_h / E_r with E_r = 0


def test_averages_divide_by_task_duration():
    """A force that acts for the first half only averages to half of it, (3.3)-(3.4)."""
    F = np.where(t <= T / 2, 60.0, 0.0)
    m = compute_metrics(**series(F_h=F, F_r=-F))
    # held forces: the value at t_k acts over [t_(k-1), t_k]; the last 60 N sample is at
    # T / 2, so the force acts over exactly [0, T / 2]
    assert m["F_h_avg"] == pytest.approx(30.0, rel=1e-12)
    assert m["F_r_avg"] == pytest.approx(m["F_h_avg"], rel=1e-15)


def test_no_motion_efficiency_is_nan():
    m = compute_metrics(**series(v=0.0, F_h=10.0, F_r=-3.0))
    assert m["E_r"] == 0.0 and m["E_h"] == 0.0
    assert np.isnan(m["efficiency"])


@pytest.mark.parametrize("F_h, F_r, expected", [
    # case 1 of (2.40): opposing, |F_h| <= |F_r|  ->  F_h
    (10.0, -30.0, 10.0),
    (-12.0, 12.0, -12.0),
    (0.0, 5.0, 0.0),
    # case 2: opposing, |F_h| > |F_r|  ->  -F_r
    (50.0, -30.0, 30.0),
    (-50.0, 30.0, -30.0),
    (5.0, 0.0, 0.0),
    # case 3: same sign  ->  0
    (10.0, 20.0, 0.0),
    (-7.0, -1.0, 0.0),
])
def test_internal_force_2_40_all_cases(F_h, F_r, expected):
    assert internal_force(F_h, F_r) == expected
    got = internal_force(np.array([F_h, F_h]), np.array([F_r, F_r]))
    assert got.tolist() == [expected, expected]


def test_internal_force_average_mixed_phases():
    """Three equal phases: (10, -30) -> 10; (50, -30) -> 30; (10, 20) -> 0. Average 40/3."""
    tt = np.linspace(0.0, 3.0, 3001)
    F_h = np.select([tt < 1.0, tt < 2.0], [10.0, 50.0], 10.0)
    F_r = np.select([tt < 1.0, tt < 2.0], [-30.0, -30.0], 20.0)
    m = compute_metrics(tt, np.zeros_like(tt), np.zeros_like(tt), np.full_like(tt, 0.1),
                        F_h, F_r)
    # two switching intervals of 1 ms each perturb the trapezoid by at most 30 * 1e-3 / 3
    assert m["F_int_avg"] == pytest.approx(40.0 / 3.0, abs=0.011)


def test_internal_force_241_all_cases():
    """(2.41): the robot is responsible for every disagreement, F_int = -F_r when F_h F_r <= 0."""
    F_h = np.array([10.0, 50.0, 10.0, -5.0, 0.0, 7.0])
    F_r = np.array([-30.0, -30.0, 20.0, 20.0, 4.0, 0.0])
    assert internal_force_241(F_h, F_r).tolist() == [30.0, 30.0, 0.0, -20.0, -4.0, 0.0]
    # (2.40) differs where the human's force is the smaller: 10 against 30 N
    assert internal_force(F_h, F_r).tolist()[:2] == [10.0, 30.0]


def test_internal_force_241_average_mixed_phases():
    """The phases of test_internal_force_average_mixed_phases under (2.41): 30, 30, 0 -> 20."""
    tt = np.linspace(0.0, 3.0, 3001)
    F_h = np.select([tt < 1.0, tt < 2.0], [10.0, 50.0], 10.0)
    F_r = np.select([tt < 1.0, tt < 2.0], [-30.0, -30.0], 20.0)
    m = compute_metrics(tt, np.zeros_like(tt), np.zeros_like(tt), np.full_like(tt, 0.1),
                        F_h, F_r)
    assert m["F_int_avg_241"] == pytest.approx(20.0, abs=0.011)
    assert m["F_int_avg"] == pytest.approx(40.0 / 3.0, abs=0.011)


def test_itse_time_origin_is_the_first_sample():
    """(3.2) integrates t from the task start: the recorded start, not an absolute clock."""
    a = compute_metrics(**series(err=0.3))
    b = compute_metrics(**{**series(err=0.3), "time": t + 100.0})
    assert b["ITSE"] == pytest.approx(a["ITSE"], rel=1e-12)
    assert b["ISE"] == pytest.approx(a["ISE"], rel=1e-12)


def test_nonuniform_time_grid():
    """Integrals weigh samples by the actual step: a constant error on a random grid."""
    rng = np.random.default_rng(0)
    tt = np.sort(np.concatenate([[0.0, 5.0], rng.uniform(0.0, 5.0, 300)]))
    m = compute_metrics(tt, np.zeros_like(tt), np.full_like(tt, 0.5), np.full_like(tt, 1.0),
                        np.full_like(tt, 4.0), np.full_like(tt, 2.0))
    assert m["ISE"] == pytest.approx(0.25 * 5.0, rel=1e-12)
    assert m["ITSE"] == pytest.approx(0.25 * 12.5, rel=1e-12)
    assert m["E_h"] == pytest.approx(20.0, rel=1e-12)


def test_from_timeseries_dataframe_uses_true_plant_forces():
    """The metrics use plant.F_h and the actual robot force plant.F_r_act, not sensor readings."""
    df = pd.DataFrame({
        "time": t, "plant.x": np.zeros_like(t), "plant.x_des": np.full_like(t, 0.1),
        "plant.v": np.full_like(t, 0.2), "plant.F_h": np.full_like(t, 50.0),
        "plant.F_r_act": np.full_like(t, -30.0),
        "plant.F_r_meas": np.full_like(t, 999.0), "controller.F_r_cmd": np.full_like(t, 999.0),
    })
    m = metrics_from_timeseries(df)
    assert m["ISE"] == pytest.approx(0.01 * T, rel=1e-12)
    assert m["F_r_avg"] == pytest.approx(30.0, rel=1e-12)
    assert m["F_int_avg"] == pytest.approx(30.0, rel=1e-12)
    assert m["efficiency"] == pytest.approx(0.25, rel=1e-12)


@pytest.mark.parametrize("n", [0, 1])
def test_too_short_series_is_rejected(n):
    z = np.zeros(n)
    with pytest.raises(ValueError, match="at least two"):
        compute_metrics(z, z, z, z, z, z)


def test_energy_pairs_the_held_force_with_the_step_it_acts_over():
    """F at t_k acts over [t_(k-1), t_k]; v is linear there; F at t_0 acts over no step.

    Steps: [0, 1] v 0 -> 1, F_h 2: 2 * 1/2 = 1; [1, 3] v 1 -> -1 (crossing at 2), F_h 3:
    3 * (1/2 + 1/2) = 3; [3, 4] v -1 -> -1, F_h -4: 4. E_h = 8.
    """
    tt = np.array([0.0, 1.0, 3.0, 4.0])
    v = np.array([0.0, 1.0, -1.0, -1.0])
    F_h = np.array([999.0, 2.0, 3.0, -4.0])
    zero = np.zeros_like(tt)
    m = compute_metrics(tt, zero, zero, v, F_h, zero)
    assert m["E_h"] == 8.0
    assert m["F_h_avg"] == (2.0 * 1 + 3.0 * 2 + 4.0 * 1) / 4.0
    assert net_work(tt, v, F_h) == 2.0 * 0.5 + 3.0 * 0.0 - 4.0 * -1.0


@pytest.mark.parametrize(("scenario", "controller", "seed"),
                         [("scenario1", "VIC+IFC", 0), ("scenario2", "SIC", 3)])
def test_net_work_equals_the_change_of_kinetic_energy(scenario, controller, seed):
    """The plant integrates held forces exactly, so the paired signed work is Delta KE."""
    from orchestrator.study.inprocess import run_in_process
    from plant_fmu.core import PlantParams

    df = run_in_process(scenario, controller, seed)
    v = df["plant.v"].to_numpy()
    work = net_work(df["time"], v, df["plant.F_h"] + df["plant.F_r_act"])
    delta_ke = 0.5 * PlantParams().M * (v[-1] ** 2 - v[0] ** 2)
    scale = float(np.sum(np.abs(df["plant.F_h"] + df["plant.F_r_act"]).to_numpy()[1:]
                         * np.abs(v[1:]) * 0.01))
    print(f"\n{scenario} {controller} seed {seed}: net work {work:.12g} J, "
          f"Delta KE {delta_ke:.12g} J (relative gap {abs(work / delta_ke - 1):.1e}), "
          f"|F v| integral {scale:.4g} J")
    assert work == pytest.approx(delta_ke, rel=1e-9)
    # and the pairing matters: force of the step ending at t_k with v(t_k) alone is off
    offset = float(np.sum((df["plant.F_h"] + df["plant.F_r_act"]).to_numpy()[1:] * v[1:]
                          * 0.01))
    assert abs(offset - delta_ke) > 1e3 * abs(work - delta_ke) + 1e-6


# Four 1 s phases in which every force and the velocity change sign. Each phase is
# constant and its boundaries are recorded twice (a zero-width trapezoid), so every
# integral below is exact and done by hand from this table:
#   phase  err    F_h   F_r   v     F_int (2.40)       F_h + F_r
#   1      +0.1   +10   -30   +0.5  +10 (|F_h| smaller)   -20
#   2      -0.2   -50   +30   -0.2  -30 (-F_r)            -20
#   3      +0.3   -20   -10   +0.4    0 (same sign)       -30
#   4      -0.4    -5   +20   -1.0   -5 (|F_h| smaller)   +15
SIGN_PHASES = [(0.1, 10.0, -30.0, 0.5), (-0.2, -50.0, 30.0, -0.2),
               (0.3, -20.0, -10.0, 0.4), (-0.4, -5.0, 20.0, -1.0)]


def sign_changing_series():
    cols = {k: [] for k in ("time", "err", "F_h", "F_r", "v")}
    for k, (err, F_h, F_r, v) in enumerate(SIGN_PHASES):
        for tk in (k, k + 1.0):
            for name, value in zip(cols, (tk, err, F_h, F_r, v), strict=True):
                cols[name].append(value)
    tt = np.array(cols["time"])
    return dict(time=tt, x=np.zeros_like(tt), x_des=np.array(cols["err"]), v=np.array(cols["v"]),
                F_h=np.array(cols["F_h"]), F_r=np.array(cols["F_r"]))


def test_internal_force_keeps_its_sign_in_sign_changing_phases():
    s = sign_changing_series()
    assert internal_force(s["F_h"], s["F_r"])[::2].tolist() == [10.0, -30.0, 0.0, -5.0]


def test_every_metric_with_forces_and_velocity_changing_sign():
    """(3.1)-(3.8) on the table above; a missing abs or a sign slip changes each value.

    ISE = .01 + .04 + .09 + .16; ITSE = sum err^2 * (phase midpoint);
    (3.3) |F_r| = (30 + 30 + 10 + 20) / 4; (3.4) |F_h| = (10 + 50 + 20 + 5) / 4;
    (3.5) |F_int| = (10 + 30 + 0 + 5) / 4; (3.6) |F_r v| = 15 + 6 + 4 + 20;
    (3.7) |F_h v| = 5 + 10 + 8 + 5; |(F_h + F_r) v| = 10 + 4 + 12 + 15 = 41;
    (3.8) efficiency = 41 / (45 + 28).
    """
    m = compute_metrics(**sign_changing_series())
    expected = {"ISE": 0.30, "ITSE": 0.01 * 0.5 + 0.04 * 1.5 + 0.09 * 2.5 + 0.16 * 3.5,
                "F_r_avg": 22.5, "F_h_avg": 21.25, "F_int_avg": 11.25, "E_r": 45.0,
                "E_h": 28.0, "efficiency": 41.0 / 73.0, "relative_effort": 28.0 / 45.0,
                # (3.5) with (2.41): |F_int| = |F_r| whenever F_h F_r <= 0: (30 + 30 + 0 + 20) / 4
                "F_int_avg_241": 20.0}
    assert set(expected) == set(METRIC_COLUMNS)
    for name, value in expected.items():
        assert m[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
