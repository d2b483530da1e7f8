"""Planar tasks: the shipped scenarios, the seeded random tasks and their envelope, and the
success measures (final pose error, path deviation, divergence)."""

import math

import numpy as np
import pytest

from orchestrator.study.planar.metrics import SUCCESS, corners, path_deviation, success_metrics
from plant_fmu.core.errors import ScenarioError
from plant_fmu.core.planar import load_planar_scenario, shipped_planar_scenarios
from plant_fmu.core.planar.generate import (
    ACROSS,
    ALONG,
    MOVE_TIME,
    REST,
    SETTLE,
    START,
    TURN,
    random_waypoints,
)


def test_the_new_tasks_are_shipped_with_their_motion():
    names = set(shipped_planar_scenarios())
    assert {"diagonal_turn", "turn180", "slalom", "stop_reverse"} <= names
    turn = load_planar_scenario("turn180")
    (x, y, th), _, _ = turn.reference(turn.duration)
    assert (x, y) == (0.0, 0.0) and th == pytest.approx(math.pi)
    slalom = load_planar_scenario("slalom")
    ys = [slalom.reference(t)[0][1] for t in np.arange(0.0, slalom.duration, 0.05)]
    assert max(ys) == pytest.approx(0.5) and min(ys) == pytest.approx(-0.5)
    back = load_planar_scenario("stop_reverse")
    vx = [back.reference(t)[1][0] for t in np.arange(0.0, back.duration, 0.05)]
    assert max(vx) > 0.3 and min(vx) < -0.3  # forward, then back
    diag = load_planar_scenario("diagonal_turn")
    (x, y, th), _, _ = diag.reference(diag.duration)
    assert x > 1.0 and y > 1.0 and th == pytest.approx(math.pi / 4)


def test_a_random_task_is_seeded_and_inside_its_envelope():
    for seed in range(200):
        points, duration = random_waypoints(seed)
        assert points == random_waypoints(seed)[0]  # the same task every time
        assert points[0] == (START, 0.0, 0.0, 0.0)
        assert duration == pytest.approx(points[-1][0] + SETTLE, abs=0.01)
        moves = 0
        for a, b in zip(points, points[1:], strict=False):
            dt = b[0] - a[0]
            if b[1:] == a[1:]:  # a rest
                assert REST[0] <= dt <= REST[1]
                continue
            moves += 1
            assert MOVE_TIME[0] <= dt <= MOVE_TIME[1]
            c, s = math.cos(a[3]), math.sin(a[3])
            dx, dy = b[1] - a[1], b[2] - a[2]
            assert abs(dx * c + dy * s) <= ALONG + 1e-12  # along the table at the start
            assert abs(-dx * s + dy * c) <= ACROSS + 1e-12  # across it
            assert abs(b[3] - a[3]) <= TURN + 1e-12
        assert moves in (2, 3)
    assert random_waypoints(1)[0] != random_waypoints(2)[0]
    spread = np.array([random_waypoints(s)[0][1][1:] for s in range(300)])
    assert spread.min(axis=0)[2] < -1.2 and spread.max(axis=0)[2] > 1.2  # both ways, wide


def test_random_tasks_load_by_name_and_bad_names_are_refused():
    task = load_planar_scenario("random:42")
    points, duration = random_waypoints(42)
    assert task.name == "random-42" and task.duration == duration
    assert task.waypoints == points
    for bad in ("random:", "random:x", "random:-1", "random:1.5"):
        with pytest.raises(ScenarioError, match="random:SEED"):
            load_planar_scenario(bad)


def _poses(x, y, th):
    return {"x": np.asarray(x, float), "y": np.asarray(y, float),
            "theta": np.asarray(th, float)}


def test_the_path_deviation_ignores_a_lag_along_the_path_but_not_a_cut_corner():
    s = np.linspace(0.0, 1.0, 201)
    ref = _poses(2.0 * s, 0 * s, 0 * s)
    lag = _poses(2.0 * np.clip(s - 0.1, 0, None), 0 * s, 0 * s)  # 0.2 m behind, on the path
    kr = corners(ref["x"], ref["y"], ref["theta"], 2.0, 1.0)
    assert path_deviation(corners(lag["x"], lag["y"], lag["theta"], 2.0, 1.0), kr) <= 1e-12
    off = _poses(ref["x"], 0.1 * np.sin(np.pi * s), 0 * s)  # 0.1 m off sideways mid-way
    assert path_deviation(corners(off["x"], off["y"], off["theta"], 2.0, 1.0),
                          kr) == pytest.approx(0.1, abs=1e-9)
    turned = _poses(ref["x"], 0 * s, 0.1 * np.sin(np.pi * s))  # turned 0.1 rad mid-way
    dev = path_deviation(corners(turned["x"], turned["y"], turned["theta"], 2.0, 1.0), kr)
    assert dev == pytest.approx(math.hypot(1.0, 0.5) * 2 * math.sin(0.05), rel=1e-3)


def test_success_needs_every_criterion():
    s = np.linspace(0.0, 1.0, 101)
    zero = 0 * s
    ref = {"x_des": 2 * s, "y_des": zero, "theta_des": zero}
    good = success_metrics({**ref, "x": 2 * s, "y": zero + 0.05, "theta": zero}, 2.0, 1.0)
    assert good["success"] == 1.0 and good["final_pos_err"] == pytest.approx(0.05)
    late = success_metrics({**ref, "x": 2 * s, "y": np.where(s > 0.99, 0.2, 0.05),
                            "theta": zero}, 2.0, 1.0)
    assert late["final_pos_err"] > SUCCESS["final_pos_err"] and late["success"] == 0.0
    swung = success_metrics({**ref, "x": 2 * s, "y": zero, "theta": 0.3 * np.sin(np.pi * s)},
                            2.0, 1.0)
    assert swung["final_theta_err"] < 1e-12 and swung["path_dev"] > SUCCESS["path_dev"]
    assert swung["success"] == 0.0 and swung["diverged"] == 0.0
    lost = success_metrics({**ref, "x": 2 * s, "y": zero, "theta": 2.0 * s * (1 - s) * 4},
                           2.0, 1.0)
    assert lost["diverged"] == 1.0 and lost["success"] == 0.0


def test_a_batch_of_random_tasks_and_its_report(tmp_path):
    """random:SEED in a planar spec: the runs are the generated tasks, and the report's
    success section counts the batch's own success column."""
    import pandas as pd

    from orchestrator.cli import main

    spec = tmp_path / "random.toml"
    spec.write_text('study = "planar"\nscenarios = ["random:0", "random:1", "straight"]\n'
                    'strategies = ["per-axis", "blend"]\nseeds = 1\n')
    out = tmp_path / "batch"
    assert main(["batch", str(spec), "--out", str(out), "--in-process", "--workers", "1",
                 "--quiet"]) == 0
    rows = pd.read_csv(out / "metrics.csv")
    assert set(rows["scenario"]) == {"random-0", "random-1", "straight"}
    assert (rows["status"] == "ok").all()
    assert set(rows["success"]) <= {0.0, 1.0}
    assert main(["report", str(out), "--out", str(out / "report")]) == 0
    text = (out / "report" / "index.md").read_text()
    assert "### Random tasks (2 generated, `random:SEED`)" in text
    for strategy in ("per-axis", "blend"):
        r = rows[(rows["controller"] == strategy) & rows["scenario"].str.startswith("random-")]
        assert f"| {strategy} | 2 | {r['success'].mean():.0%} |" in text
        s = rows[(rows["controller"] == strategy) & (rows["scenario"] == "straight")].iloc[0]
        assert f"| straight | {strategy} | {s['success']:.0%} | {s['path_dev']:.3g} |" in text
    assert "top_straight.png" in text and "top_random-0.png" not in text
