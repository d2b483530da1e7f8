"""The planar internal wrench: its decomposition, its 1D case, and a squeeze moves nothing;
the per-axis baseline's effective mass and its stability; the blend in the 1D case."""

import math
import random

import numpy as np
import pytest

from controller_fmu.core.planar import PlanarController, PlanarControllerParams
from controller_fmu.core.planar.wrench import (
    centre_moment,
    internal_part,
    internal_wrench,
    lateral_effective_mass,
    robot_internal_part,
    robot_internal_wrench,
)
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.metrics import internal_force
from orchestrator.study.planar.inprocess import run_planar_in_process
from orchestrator.study.planar.metrics import planar_metrics_from_timeseries
from plant_fmu.core.planar import PlanarPlantParams, PlanarTablePlant

HALF = 1.0


def _thesis_2_40(F_h, F_r):
    """(2.40) as printed, written out independently of the code under test."""
    if F_h * F_r <= 0.0 and abs(F_h) <= abs(F_r):
        return F_h
    if F_h * F_r <= 0.0 and abs(F_h) > abs(F_r):
        return -F_r
    return 0.0


def test_the_axial_case_is_2_40_and_2_41_to_1e_12():
    """A carry along the axis (the 1D plant and controller): per sample, the planar
    internal wrench is (2.40) on the forces with no internal moment, and its
    robot-responsible form is the 1D controller's (2.41) estimate."""
    one = run_in_process("scenario1", "VIC+IFC", 3)
    two = run_planar_in_process("straight", "blend", 3, params={"plant.lateral_noise": 0.0})
    F_h, F_r = one["plant.F_h"].to_numpy(), one["plant.F_r_act"].to_numpy()
    assert np.count_nonzero(internal_force(F_h, F_r)) > 50  # conflicts do occur
    for k in range(len(two)):
        r = two.iloc[k]
        T_h = centre_moment(r["plant.F_h_y"], r["plant.tau_h"], HALF, at_robot=False)
        T_r = centre_moment(r["plant.F_r_act_y"], r["plant.tau_r_act"], HALF, at_robot=True)
        f_int, T_int = internal_wrench(r["plant.F_h_x"], T_h, r["plant.F_r_act_x"], T_r)
        assert abs(f_int - _thesis_2_40(F_h[k], F_r[k])) <= 1e-12
        assert T_int == 0.0
        if k == 0:
            continue
        # (2.41) on what the robot knew at the sample: its estimate of F_h and the wrist
        # reading of the row before (the sample of row k read the plant at t_(k-1))
        f_rob, _ = robot_internal_wrench(r["controller.F_h_e_est"], 0.0,
                                         two["plant.F_r_e_meas"].iloc[k - 1], 0.0)
        assert abs(f_rob - one["controller.F_int_est"].iloc[k]) <= 1e-12
    # the blend's axial channel is the thesis's controller: the 1D run, to 1e-9
    np.testing.assert_allclose(two["plant.x"], one["plant.x"], rtol=0, atol=1e-9)


def test_the_decomposition_splits_each_pair_into_parts_that_sum_and_cancel():
    rng = random.Random(5)
    for _ in range(2000):
        h = (rng.uniform(-50, 50), rng.uniform(-20, 20))
        r = (rng.uniform(-50, 50), rng.uniform(-20, 20))
        f_int, T_int = internal_wrench(h[0], h[1], r[0], r[1])
        for q_h, q_r, q_int in ((h[0], r[0], f_int), (h[1], r[1], T_int)):
            man_h, man_r = q_h - q_int, q_r + q_int  # (2.38), (2.39)
            assert man_h + man_r == pytest.approx(q_h + q_r, abs=1e-12)
            if q_h * q_r > 0.0:
                assert q_int == 0.0
            else:  # opposing: the smaller part is wasted, the larger keeps the rest
                assert abs(q_int) == pytest.approx(min(abs(q_h), abs(q_r)))
                assert man_h * man_r >= 0.0  # no conflict is left
        assert robot_internal_part(h[0], r[0]) == (-r[0] if h[0] * r[0] <= 0.0 else 0.0)
    assert internal_part(3.0, -5.0) == 3.0 and internal_part(-7.0, 2.0) == -2.0


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.4])
def test_a_pure_internal_squeeze_and_moment_move_nothing(theta):
    """The internal pair, a squeeze along the grasp line and opposing moments about the
    centre, applied by the human and the robot to the plant at rest: nothing moves."""
    plant = PlanarTablePlant(PlanarPlantParams(
        scenario=f"[[0, 0, 0, {theta}], [1, 0, 0, {theta}]]", act_delay=0.0, act_tau=0.0,
        v_noise=0.0, F_noise=0.0, lateral_noise=0.0))
    f_int, T_int = internal_wrench(30.0, 4.0, -45.0, -9.0)  # (30 squeeze, 4 N m)
    assert (f_int, T_int) == (30.0, 4.0)
    e = (math.cos(theta), math.sin(theta))
    human = (f_int * e[0], f_int * e[1], T_int)  # no lateral force: T = tau
    plant.human_wrench = lambda: human
    for k in range(300):
        plant.step(0.01 * k, 0.01, -f_int * e[0], -f_int * e[1], -T_int)
    o = plant.outputs
    assert max(abs(o.x), abs(o.y), abs(o.theta - theta), abs(o.vx), abs(o.vy),
               abs(o.omega)) <= 1e-12
    # the same pair with the robot's half missing does move it (the test can fail)
    plant.reset()
    plant.human_wrench = lambda: human
    for k in range(30):
        plant.step(0.01 * k, 0.01, 0.0, 0.0, 0.0)
    assert abs(plant.outputs.omega) > 1e-3 and math.hypot(plant.outputs.vx,
                                                          plant.outputs.vy) > 1e-3


def test_the_effective_lateral_mass_is_the_grasp_mobility():
    """1/m = 1/M + (L/2)^2/I_z: a lateral force F at the grasp accelerates the grasp at
    F/m, checked against the plant's own rigid body."""
    M, L, W = 44.0, 2.0, 1.0
    I_z = M * (L * L + W * W) / 12.0
    m = lateral_effective_mass(M, I_z, 0.5 * L)
    assert m == pytest.approx(12.94, abs=0.01)
    plant = PlanarTablePlant(PlanarPlantParams(
        scenario="[[0, 0, 0, 0], [1, 0, 0, 0]]", act_delay=0.0, act_tau=0.0, Kp_h=0.0, Kd_h=0.0,
        Kp_th_h=0.0, Kd_th_h=0.0, v_noise=0.0, F_noise=0.0, lateral_noise=0.0))
    h = 1e-4
    plant.step(0.0, h, 0.0, 10.0, 0.0)
    a_grasp = plant.outputs.vry / h  # the grasp's lateral acceleration over a short step
    assert a_grasp == pytest.approx(10.0 / m, rel=1e-3)
    ctrl = PlanarController(PlanarControllerParams(strategy="per-axis"))
    assert pytest.approx(m, rel=1e-12) == ctrl.lateral.params.M
    assert ctrl.lateral.params.b0 == 0.0  # b0_lat


@pytest.mark.parametrize("scenario", ["straight", "lateral", "rotate"])
@pytest.mark.parametrize("seed", [0, 5])
def test_the_fair_per_axis_baseline_is_stable(scenario, seed):
    """The per-axis baseline, with its effective mass, does not diverge on the three basic
    tasks: bounded error, settled at the end (it diverged with the full mass)."""
    m = planar_metrics_from_timeseries(run_planar_in_process(scenario, "per-axis", seed), 2.0)
    assert m["diverged"] == 0.0
    assert m["peak_pos_err"] < 0.5 and m["peak_theta_err"] < 0.5
    assert m["final_pos_err"] < 0.15 and m["final_theta_err"] < 0.2
    if scenario != "straight":  # with the thesis's b0 across, the far end's assist spins it
        full = run_planar_in_process(scenario, "per-axis", seed,
                                     params={"controller.b0_lat": 20.0})
        assert planar_metrics_from_timeseries(full, 2.0)["diverged"] == 1.0


def test_the_moment_ifc_acts_on_the_robot_responsible_moment():
    """With moment_ifc the blend's wrist torque is the PI (2.42) of (2.41) on the moments
    about the centre (before the translate-mode yaw damping, here off)."""
    df = run_planar_in_process("rotate", "blend", 1, params={"controller.moment_ifc": True,
                                                              "controller.b_rot": 0.0})
    T_int, T_ifc = df["controller.T_int_est"].to_numpy(), df["controller.T_ifc"].to_numpy()
    assert np.count_nonzero(T_int) > 20
    kp, ki, Ts = 1.6, 1.7, 0.01
    integral, prev = 0.0, 0.0
    for k in range(1, len(df)):
        if T_int[k] != 0.0:
            integral += 0.5 * Ts * (T_int[k] + prev)
        else:
            integral = 0.0
        prev = T_int[k]
        assert T_ifc[k] == pytest.approx(kp * T_int[k] + ki * integral, abs=1e-9)
    np.testing.assert_allclose(df["controller.tau_r"], np.clip(T_ifc, -150, 150), atol=1e-12)
    off = run_planar_in_process("rotate", "blend", 1, params={"controller.b_rot": 0.0})
    assert np.all(off["controller.tau_r"] == 0.0) and np.all(off["controller.T_ifc"] == 0.0)
