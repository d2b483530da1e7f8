"""Planar frames by symmetry and by models written here, independently of the cores.

- Rotating a whole planar task (its waypoints and the initial heading) by an angle
  rotates every world-frame result, leaves every robot-frame result and every metric
  unchanged (to 1e-9), for each strategy: the plant, the controller and their frames
  agree about which way a rotation goes.
- The yaw inertia of the plant and of the controller's rotation model is the plate's,
  M (L^2 + W^2) / 12, checked against a numerical integral over the table's area.
- The plant against a rigid body integrated here by scipy (M c'' = F_r,
  I theta'' = tau_r + (L/2) e x F_r) under a seeded sequence of robot wrenches.
- The controller's estimators against a table spun about its centre by a known human
  wrench, integrated here: the estimated lateral force and wrist torque are the
  human's.
"""

import json
import math

import numpy as np
import pytest
from scipy.integrate import dblquad, solve_ivp

from controller_fmu.core.planar import (
    STRATEGIES,
    PlanarController,
    PlanarControllerOutput,
    PlanarControllerParams,
)
from orchestrator.study.planar.inprocess import run_planar_in_process
from orchestrator.study.planar.metrics import planar_metrics_from_timeseries
from plant_fmu.core.planar import PlanarPlantOutputs, PlanarPlantParams, PlanarTablePlant

ALPHA = 0.7  # rad
TASK = [[0.5, 0.3, -0.2, 0.1], [4.0, 1.3, 0.3, 0.7], [7.0, 1.6, -0.4, -0.1]]  # t, x, y, theta

# the columns of a planar run, by how a rotation of the task acts on them
VECTORS = [("x", "y"), ("vx", "vy"), ("xr", "yr"), ("vrx", "vry"), ("xh", "yh"),
           ("vhx", "vhy"), ("F_h_x", "F_h_y"), ("F_r_act_x", "F_r_act_y"),
           ("x_des", "y_des"), ("vx_des", "vy_des")]
ANGLES = ("theta", "theta_meas", "theta_des")
CONTROLLER_VECTORS = [("F_r_x", "F_r_y")]


def rotated(task, alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return [[t, c * x - s * y, s * x + c * y, th + alpha] for t, x, y, th in task]


def run(task, strategy):
    return run_planar_in_process(scenario=json.dumps(task), strategy=strategy, seed=5)


def test_every_column_has_a_rule_under_rotation():
    plant_named = {n for v in VECTORS for n in v} | set(ANGLES)
    ctrl_named = {n for v in CONTROLLER_VECTORS for n in v}
    # everything else is a scalar or a robot-frame quantity: unchanged
    assert plant_named <= set(PlanarPlantOutputs._fields)
    assert ctrl_named <= set(PlanarControllerOutput._fields)
    assert {"vr_e_meas", "vr_n_meas", "F_r_e_meas", "omega", "tau_h"} <= (
        set(PlanarPlantOutputs._fields) - plant_named)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_rotating_the_task_rotates_every_result(strategy):
    a = run(TASK, strategy)
    b = run(rotated(TASK, ALPHA), strategy)
    c, s = math.cos(ALPHA), math.sin(ALPHA)
    done = {"time"}
    gaps = {}
    for prefix, vectors in (("plant", VECTORS), ("controller", CONTROLLER_VECTORS)):
        for u, v in vectors:
            ua, va = a[f"{prefix}.{u}"].to_numpy(), a[f"{prefix}.{v}"].to_numpy()
            gaps[u] = max(np.abs(b[f"{prefix}.{u}"] - (c * ua - s * va)).max(),
                          np.abs(b[f"{prefix}.{v}"] - (s * ua + c * va)).max())
            done |= {f"{prefix}.{u}", f"{prefix}.{v}"}
    for name in ANGLES:
        gaps[name] = np.abs(b[f"plant.{name}"] - (a[f"plant.{name}"] + ALPHA)).max()
        done.add(f"plant.{name}")
    for col in a.columns:
        if col not in done:  # scalars and robot-frame quantities
            gaps[col] = np.abs(b[col] - a[col]).max()
    worst = max(gaps, key=gaps.get)
    assert gaps[worst] < 1e-9, (worst, gaps[worst])
    assert np.ptp(a["plant.theta"]) > 0.1  # the task turns the table


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_rotating_the_task_leaves_every_metric_unchanged(strategy):
    ma = planar_metrics_from_timeseries(run(TASK, strategy), 2.0)
    mb = planar_metrics_from_timeseries(run(rotated(TASK, ALPHA), strategy), 2.0)
    assert set(ma) == set(mb)
    for k in ma:
        assert mb[k] == pytest.approx(ma[k], rel=1e-9, abs=1e-12), k


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_the_command_is_sent_in_the_world_frame_of_the_heading(strategy):
    """F_r = F_r,e e + F_r,n n with e = (cos theta, sin theta), n = (-sin theta, cos theta),
    theta the heading the controller read (the plant row before the controller's)."""
    df = run(rotated(TASK, ALPHA), strategy)
    th = df["plant.theta_meas"].to_numpy()[:-1]
    fx = df["controller.F_r_x"].to_numpy()[1:]
    fy = df["controller.F_r_y"].to_numpy()[1:]
    fe = df["controller.F_r_e_cmd"].to_numpy()[1:]
    fn = df["controller.F_r_n_cmd"].to_numpy()[1:]
    np.testing.assert_allclose(fx * np.cos(th) + fy * np.sin(th), fe, rtol=0, atol=1e-9)
    np.testing.assert_allclose(-fx * np.sin(th) + fy * np.cos(th), fn, rtol=0, atol=1e-9)
    assert np.abs(fn).max() > 0.1 and np.abs(fe).max() > 0.1


# -- the yaw inertia ------------------------------------------------------------------------

def plate_inertia(M, L, W):
    """The integral of rho (x^2 + y^2) over the L x W table, rho = M / (L W)."""
    rho = M / (L * W)
    value, _ = dblquad(lambda y, x: rho * (x * x + y * y), -L / 2, L / 2, -W / 2, W / 2,
                       epsabs=1e-13, epsrel=1e-13)
    return value


@pytest.mark.parametrize(("M", "L", "W"), [(44.0, 2.0, 1.0), (10.0, 1.2, 0.8), (3.0, 0.5, 2.5)])
def test_the_yaw_inertia_is_the_plates(M, L, W):
    integral = plate_inertia(M, L, W)
    assert integral == pytest.approx(M * (L * L + W * W) / 12.0, rel=1e-12)
    plant = PlanarPlantParams(M=M, L=L, W=W)
    assert plant.I_z == pytest.approx(integral, rel=1e-9)
    ctrl = PlanarController(PlanarControllerParams(M=M, L=L, W=W, strategy="classifier"))
    # the rotation primitive: the inertia written as a mass at the grasp, I_z / (L/2)^2
    modelled = ctrl.rotation.params.M * (L / 2) ** 2
    assert modelled == pytest.approx(integral, rel=1e-9)
    assert ctrl.translation.params.M == M


# -- the plant against a rigid body integrated here ----------------------------------------

def test_the_plant_is_the_rigid_body_under_the_robots_wrench():
    M, L, W, h = 44.0, 2.0, 1.0, 0.01
    I_z = plate_inertia(M, L, W)
    quiet = dict(Kp_h=0.0, Kd_h=0.0, Kp_th_h=0.0, Kd_th_h=0.0, act_delay=0.0, act_tau=0.0,
                 v_noise=0.0, F_noise=0.0, w_noise=0.0, tau_noise=0.0)
    plant = PlanarTablePlant(PlanarPlantParams(M=M, L=L, W=W, scenario=json.dumps(
        [[0.0, 0.2, -0.1, 0.4], [10.0, 0.2, -0.1, 0.4]]), **quiet))
    rng = np.random.default_rng(11)
    state = np.array([0.2, -0.1, 0.4, 0.0, 0.0, 0.0])  # x, y, theta, vx, vy, omega

    def rhs(_, s, fx, fy, tau):
        th = s[2]
        torque = tau + 0.5 * L * (math.cos(th) * fy - math.sin(th) * fx)
        return [s[3], s[4], s[5], fx / M, fy / M, torque / I_z]

    worst = 0.0
    for k in range(300):
        if k % 10 == 0:
            wrench = (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-3, 3))
        out = plant.step(k * h, h, *wrench)
        state = solve_ivp(rhs, (k * h, (k + 1) * h), state, args=wrench, method="DOP853",
                          rtol=1e-12, atol=1e-13).y[:, -1]
        got = np.array([out.x, out.y, out.theta, out.vx, out.vy, out.omega])
        worst = max(worst, np.abs(got - state).max())
        # the sensors read the rigid body in the robot's frame (e, n) at its grasp
        e = np.array([math.cos(state[2]), math.sin(state[2])])
        n = np.array([-e[1], e[0]])
        v = state[3:5]
        assert out.vr_e_meas == pytest.approx(v @ e, abs=1e-8)
        assert out.vr_n_meas == pytest.approx(v @ n + 0.5 * L * state[5], abs=1e-8)
        assert out.F_r_e_meas == pytest.approx(np.dot(wrench[:2], e), abs=1e-8)
        assert out.F_r_n_meas == pytest.approx(np.dot(wrench[:2], n), abs=1e-8)
        assert (out.xr, out.yr) == pytest.approx(tuple(state[:2] + 0.5 * L * e), abs=1e-8)
    assert abs(state[2] - 0.4) > 0.5  # it turned
    assert worst < 1e-9, worst


# -- the controller's estimators against a table spun here ---------------------------------

@pytest.mark.parametrize(("f_h", "tau_h"), [(3.0, 2.0), (-2.0, 0.0), (1.0, -4.0)])
def test_the_estimators_read_the_humans_wrench_off_a_spinning_table(f_h, tau_h):
    """The human pushes across the table at his end (f_h along n) with a wrist torque
    tau_h; the robot holds against the push (F_n = -f_h, no torque), so the centre
    stays and the table spins: I omega' = -(L/2) f_h + tau_h - (L/2) f_h."""
    M, L, W = 44.0, 2.0, 1.0
    params = PlanarControllerParams(M=M, L=L, W=W, strategy="classifier")
    ctrl = PlanarController(params)
    I_z = plate_inertia(M, L, W)
    alpha = (-L * f_h + tau_h) / I_z
    Ts = params.Ts
    theta, omega = 0.3, 0.0
    for k in range(400):
        t = k * Ts
        omega = alpha * t
        theta = 0.3 + 0.5 * alpha * t * t
        out = ctrl.step(theta, 0.0, 0.5 * L * omega, omega, 0.0, -f_h, 0.0)
    assert abs(omega) > 0.05  # it spins
    assert out.F_h_n_est == pytest.approx(f_h, abs=1e-3 * max(1.0, abs(f_h)))
    assert out.tau_h_est == pytest.approx(tau_h, abs=1e-3 * max(1.0, abs(tau_h)))
