"""Who leads (orchestrator/study/leadership.py): the work split and the lead per phase.

Each expected value is derived here without the module's code: hand values on
constructed signals, and on closed-loop runs plain loops over time windows taken from
the scenario's waypoints (not from x_des) and the kinetic-energy balance of (2.5).
"""

import numpy as np
import pytest

from orchestrator.study.batch.spec import shipped_fixed
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.leadership import (
    LEADERSHIP_COLUMNS,
    follow_lag,
    lead_lag,
    leadership,
    leadership_from_timeseries,
    moves,
    transports,
    work_split,
)
from orchestrator.study.report import leadership_section
from plant_fmu.core.scenario import load_scenario

H = 0.01


def test_constant_force_and_velocity_hand_values():
    # F_h = +30 N pushing at v = 0.2 m/s, F_r = -10 N braking, over 1 s (100 steps)
    t = np.arange(101) * H
    x_des = np.linspace(0.0, 1.0, 101)  # one move, towards +x
    v = np.full(101, 0.2)
    m = work_split(t, x_des, v, np.full(101, 30.0), np.full(101, -10.0))
    assert m["W_h_drive"] == pytest.approx(30.0 * 0.2 * 1.0, rel=1e-12)  # 6 J
    assert m["W_h_brake"] == 0.0
    assert m["W_r_drive"] == 0.0
    assert m["W_r_brake"] == pytest.approx(10.0 * 0.2 * 1.0, rel=1e-12)  # 2 J
    assert m["W_h_net_min"] == pytest.approx(6.0, rel=1e-12)
    assert m["W_r_net_max"] == pytest.approx(-2.0, rel=1e-12)


def test_force_recorded_at_t0_does_no_work():
    # the reset value at t_0 acts over no step: a huge F at t_0 changes nothing
    t = np.arange(11) * H
    x_des = np.linspace(0.0, 0.1, 11)
    v = np.full(11, 1.0)
    F = np.full(11, 5.0)
    a = work_split(t, x_des, v, F, F)
    F[0] = 1e6
    b = work_split(t, x_des, v, F, F)
    assert a == b


def test_driving_and_braking_split_by_sign_of_each_step():
    # v = 1 m/s throughout, F_h alternates +10 / -4 N per step over 10 steps
    t = np.arange(11) * H
    v = np.ones(11)
    F_h = np.array([0.0] + [10.0, -4.0] * 5)
    m = work_split(t, np.linspace(0.0, 1.0, 11), v, F_h, np.zeros(11))
    assert m["W_h_drive"] == pytest.approx(5 * 10.0 * H, rel=1e-12)
    assert m["W_h_brake"] == pytest.approx(5 * 4.0 * H, rel=1e-12)


def test_moves_split_at_a_reversal_without_a_pause_and_skip_holds():
    # rest (3 points), up 4 steps, hold 3 steps, down 3 steps, up again 2 steps at once
    x_des = np.array([0, 0, 0, 1, 2, 3, 4, 4, 4, 4, 3, 2, 1, 2, 3], dtype=float)
    found = moves(x_des)
    assert [(a, b, d) for a, b, d, _ in found] == [(2, 6, 1.0), (9, 12, -1.0), (12, 14, 1.0)]
    assert transports(x_des) == [(2, 9), (9, 12), (12, 15)]


def test_transport_net_work_is_per_move_and_hold():
    # two transports; the human drives 1 J in the first and brakes 3 J in the second
    t = np.arange(9) * H
    x_des = np.array([0, 1, 2, 2, 2, 1, 0, 0, 0], dtype=float)  # up (steps 1-2), down (5-6)
    v = np.ones(9)
    F_h = np.zeros(9)
    F_h[2] = 1.0 / H  # step 2: +1 J (first transport: steps 1-4)
    F_h[6] = -3.0 / H  # step 6: -3 J (second transport: steps 5-8)
    m = work_split(t, x_des, v, F_h, np.zeros(9))
    assert m["W_h_net_min"] == pytest.approx(-3.0, rel=1e-12)
    assert m["W_h_drive"] == pytest.approx(1.0, rel=1e-12)
    assert m["W_h_brake"] == pytest.approx(3.0, rel=1e-12)


def test_lead_per_phase_hand_values():
    # a move up over points 0..4 (peak step 3 -> points 0-2 accelerate, 3-4 decelerate),
    # then a hold; the table runs 0.1 ahead while decelerating and lags 0.2 while holding
    x_des = np.array([0.0, 0.1, 0.3, 0.6, 0.7, 0.7, 0.7])
    x = x_des + np.array([0.0, -0.05, -0.1, 0.1, 0.1, -0.2, -0.2])
    m = lead_lag(x, x_des)
    assert m["lead_acc"] == pytest.approx(0.0)
    assert m["lead_acc_mean"] == pytest.approx(-0.05)
    assert m["lead_dec"] == pytest.approx(0.1)
    assert m["lead_dec_mean"] == pytest.approx(0.1)
    assert m["lead_hold"] == pytest.approx(-0.2)
    # the same motion mirrored (a move towards -x): the signed leads are the same
    mirrored = lead_lag(-x, -x_des)
    assert mirrored == pytest.approx(m)


def test_no_move_gives_zeros_not_nan():
    t = np.arange(5) * H
    z = np.zeros(5)
    m = leadership(t, z, z, z, z, z)
    assert set(m) == set(LEADERSHIP_COLUMNS)
    assert all(v == 0.0 for v in m.values())


def _windows(scenario):
    """Transport windows [t_start, t_next_start) from the waypoints (moves between distinct
    consecutive waypoints), independently of x_des."""
    sc = load_scenario(scenario)
    wp = sc.waypoints
    starts = [a[0] for a, b in zip(wp[:-1], wp[1:], strict=True) if b[1] != a[1]]
    return list(zip(starts, starts[1:] + [float("inf")], strict=True))


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
@pytest.mark.parametrize("controller", ["SIC", "VIC+IFC"])
def test_closed_loop_work_split_against_a_plain_loop(scenario, controller):
    df = run_in_process(scenario, controller, 0)
    m = leadership_from_timeseries(df)
    t = df["time"].to_numpy()
    v = df["plant.v"].to_numpy()
    F_h = df["plant.F_h"].to_numpy()
    F_r = df["plant.F_r_act"].to_numpy()
    drive_h = brake_h = drive_r = brake_r = 0.0
    nets = {w: 0.0 for w in _windows(scenario)}
    robot = dict(nets)
    for k in range(1, len(t)):
        wh = F_h[k] * (v[k - 1] + v[k]) / 2.0 * (t[k] - t[k - 1])
        wr = F_r[k] * (v[k - 1] + v[k]) / 2.0 * (t[k] - t[k - 1])
        drive_h, brake_h = drive_h + max(wh, 0.0), brake_h + max(-wh, 0.0)
        drive_r, brake_r = drive_r + max(wr, 0.0), brake_r + max(-wr, 0.0)
        for a, b in nets:
            if a < t[k] - 1e-9 and t[k] <= b + 1e-9:
                nets[(a, b)] += wh
                robot[(a, b)] += wr
    assert m["W_h_drive"] == pytest.approx(drive_h, rel=1e-9)
    assert m["W_h_brake"] == pytest.approx(brake_h, rel=1e-9)
    assert m["W_r_drive"] == pytest.approx(drive_r, rel=1e-9)
    assert m["W_r_brake"] == pytest.approx(brake_r, rel=1e-9)
    assert m["W_h_net_min"] == pytest.approx(min(nets.values()), rel=1e-9, abs=1e-9)
    assert m["W_r_net_max"] == pytest.approx(max(robot.values()), rel=1e-9, abs=1e-9)
    # (2.5): the two partners' net works add to the change of kinetic energy
    dke = 0.5 * 44.0 * (v[-1] ** 2 - v[0] ** 2)
    net = m["W_h_drive"] - m["W_h_brake"] + m["W_r_drive"] - m["W_r_brake"]
    assert net == pytest.approx(dke, abs=1e-9 * (drive_h + brake_h + drive_r + brake_r))


def test_closed_loop_lead_against_the_waypoints():
    # scenario1: moves 0.5-4.5 s (+x, peak at 2.5 s) and 7-10 s (-x, peak at 8.5 s)
    df = run_in_process("scenario1", "SIC", 0)
    m = leadership_from_timeseries(df)
    t = df["time"].to_numpy()
    lead = df["plant.x"].to_numpy() - df["plant.x_des"].to_numpy()
    # a move's accelerate phase starts at its first point (the reference still at rest)
    acc = ((t > 0.5 - 1e-9) & (t < 2.5 - 1e-9), (t > 7.0 - 1e-9) & (t < 8.5 - 1e-9))
    dec = ((t > 2.5 + 1e-9) & (t <= 4.5 + 1e-9), (t > 8.5 + 1e-9) & (t <= 10.0 + 1e-9))
    assert m["lead_acc"] == pytest.approx(max(lead[acc[0]].max(), -lead[acc[1]].min()),
                                          abs=1e-12)
    assert m["lead_dec"] == pytest.approx(max(lead[dec[0]].max(), -lead[dec[1]].min()),
                                          abs=1e-12)
    hold = ((t > 4.5 + 1e-9) & (t < 7.0 - 1e-9), t > 10.0 + 1e-9)
    assert m["lead_hold"] == pytest.approx(max(lead[hold[0]].max(), -lead[hold[1]].min()),
                                           abs=1e-12)
    # at the defaults the human drives the table (docs/who-leads.md) ...
    assert m["W_h_drive"] > m["W_h_brake"]
    # ... and with the active damping of the robot_drives profile it brakes more than it drives
    pushed = leadership_from_timeseries(
        run_in_process("scenario1", "SIC", 0, shipped_fixed("robot_drives")))
    assert pushed["W_h_brake"] > pushed["W_h_drive"]


def test_report_section_has_one_row_per_run():
    series = {("scenario1", c): run_in_process("scenario1", c, 0) for c in ("SIC", "VIC")}
    lines = leadership_section(series, ["scenario1"], ["SIC", "VIC", "SIC+IFC"])
    rows = [ln for ln in lines if ln.startswith("| scenario1 |")]
    assert len(rows) == 2
    m = leadership_from_timeseries(series[("scenario1", "VIC")])
    assert f"| {m['W_h_drive']:.1f} | {m['W_h_brake']:.1f} |" in rows[1]
    df = series[("scenario1", "VIC")]
    lag = follow_lag(df["time"], df["plant.F_h"], df["plant.F_r_act"], df["plant.v"])[0]
    assert rows[1].endswith(f"| {lag:+.2f} |") and lag > 0


def test_human_alone_equals_a_closed_loop_whose_robot_commands_nothing():
    # SIC with Kp = b0 = 0 commands F_r = 0 at every step, so the table moves as under the
    # virtual human alone
    from orchestrator.study.premise import human_alone

    for scenario in ("scenario1", "scenario2"):
        alone = human_alone(scenario)
        idle = leadership_from_timeseries(run_in_process(
            scenario, "SIC", 0, {"controller.Kp": 0.0, "controller.b0": 0.0}))
        assert alone == pytest.approx(idle, rel=1e-12, abs=1e-12)
        assert alone["W_r_drive"] == alone["W_r_brake"] == 0.0


def test_who_leads_verdicts_hand_cases():
    from orchestrator.study.premise import LEAD_TOL, verdicts

    alone = {"lead_acc": 0.02}
    base = {"W_r_net_max": 0.0, "lead_acc": 0.02 + LEAD_TOL}
    follows = (0.1, 0.4, -20.0)  # (lag s, kappa, beta) of leadership.follow_lag
    assert verdicts(base, alone, follows) == {"H1": True, "H2": True, "H3": True}
    assert verdicts({**base, "W_r_net_max": 1e-6}, alone, follows)["H1"] is False
    assert verdicts(base, alone, (0.0, 0.4, -20.0))["H2"] is False  # simultaneous: no lag
    assert verdicts(base, alone, (0.1, -0.4, -20.0))["H2"] is False  # opposes, not copies
    assert verdicts({**base, "lead_acc": 0.0251}, alone, follows)["H3"] is False


def _synthetic_follower(delay_steps, kappa, beta, noise=0.0, n=2001, seed=7):
    """A smooth human force, the table's velocity under it, and a robot force built as
    kappa F_h(t - delay) + beta v(t) (+ seeded noise); F_h before t_0 is taken as 0."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * H
    F_h = sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in
              zip(rng.uniform(5, 20, 4), (0.13, 0.31, 0.57, 0.9), rng.uniform(0, 6.28, 4),
                  strict=True))
    v = np.cumsum(F_h) * H / 44.0
    shifted = np.concatenate([np.zeros(delay_steps), F_h[:n - delay_steps]])
    F_r = kappa * shifted + beta * v + noise * rng.standard_normal(n)
    return t, F_h, F_r, v


def test_follow_lag_recovers_a_delayed_copy_beside_a_damper():
    t, F_h, F_r, v = _synthetic_follower(12, 0.4, -25.0)
    lag, kappa, beta = follow_lag(t, F_h, F_r, v)
    assert lag == pytest.approx(0.12, abs=1e-12)
    assert kappa == pytest.approx(0.4, rel=1e-9)
    assert beta == pytest.approx(-25.0, rel=1e-9)
    # with sensor-like noise the shift is still exact and the gains within 1 %
    lag, kappa, beta = follow_lag(*_synthetic_follower(12, 0.4, -25.0, noise=0.5))
    assert lag == pytest.approx(0.12, abs=1e-12)
    assert kappa == pytest.approx(0.4, rel=1e-2) and beta == pytest.approx(-25.0, rel=1e-2)


def test_plain_cross_correlation_reads_that_damped_follower_as_ahead():
    # why H2 takes the damping out: the argmax of the plain cross-correlation of the same
    # delayed, damped copy lies at a negative shift (the robot "ahead" of the human)
    t, F_h, F_r, v = _synthetic_follower(12, 0.4, -25.0)
    shifts = range(-100, 101)

    def corr(k):  # F_r at t_j against F_h at t_(j-k)
        a, b = (F_r[k:], F_h[:len(F_h) - k]) if k >= 0 else (F_r[:k], F_h[-k:])
        return np.corrcoef(a, b)[0, 1]
    assert max(shifts, key=corr) < 0
    assert follow_lag(t, F_h, F_r, v)[0] > 0


def test_follow_lag_refuses_a_grid_that_is_not_uniform():
    t, F_h, F_r, v = _synthetic_follower(12, 0.4, -25.0)
    t = t.copy()
    t[500] += 0.004  # an event row between two samples
    assert all(np.isnan(follow_lag(t, F_h, F_r, v)))


def test_follow_lag_of_an_anticipating_robot_is_negative():
    # a robot whose copy of the human's force runs 80 ms ahead (it knows the plan): s < 0
    t, F_h, _, v = _synthetic_follower(0, 0.4, 0.0)
    ahead = np.concatenate([F_h[8:], np.full(8, F_h[-1])])
    lag, kappa, _ = follow_lag(t, F_h, 0.4 * ahead - 10.0 * v, v)
    assert lag == pytest.approx(-0.08, abs=1e-12) and kappa == pytest.approx(0.4, rel=1e-3)


def test_the_defaults_make_the_human_lead_everywhere():
    # every condition of docs/who-leads.md holds in both shipped scenarios under every
    # controller at the default parameters
    from doctools.who_leads import count_held

    held, total, failing = count_held(("scenario1", "scenario2"), 0, {})
    assert (held, total, failing) == (24, 24, [])
    # and with the shipped robot_drives profile it does not: the robot puts energy into
    # every transport
    _, _, failing = count_held(("scenario1",), 0, shipped_fixed("robot_drives"))
    assert {f for _, _, f in failing} >= {"H1"}


def test_the_internal_force_split_by_phase_adds_up_to_the_average():
    # doctools.who_leads --conflicts: (2.41)'s held sum over each phase's steps, over the
    # whole duration; with the steps before the first move they make F_int_avg_241
    from doctools.who_leads import conflict_table
    from orchestrator.study.metrics import metrics_from_timeseries

    df = run_in_process("scenario1", "VIC", 0)
    t = df["time"].to_numpy()
    F_h, F_r = df["plant.F_h"].to_numpy(), df["plant.F_r_act"].to_numpy()
    held = np.where(F_h * F_r <= 0.0, np.abs(F_r), 0.0)[1:] * np.diff(t)
    # the points before the first move (scenario1 moves at 0.5 s; that point is the move's)
    before = float(held[t[1:] < 0.5 - 1e-9].sum()) / (t[-1] - t[0])
    row = [ln for ln in conflict_table(["scenario1"], 0).splitlines()
           if ln.startswith("| scenario1 | VIC |")][0]
    cells = [c.strip() for c in row.strip("|").split("|")]
    total, acc, dec, hold = (float(c) for c in cells[3:7])
    assert total == pytest.approx(metrics_from_timeseries(df)["F_int_avg_241"], abs=5e-4)
    assert acc + dec + hold + before == pytest.approx(total, abs=2e-3)
    assert min(acc, dec, hold) > 0.0
