"""The partner strategy's law and the wrist-torque estimate it rests on (docs/planar.md)."""

import math

import numpy as np
import pytest

from controller_fmu.core.controller import HapticController
from controller_fmu.core.planar import PlanarController, PlanarControllerParams
from doctools.planar_wrist import NOISE_STD, table_frame_run
from orchestrator.study.planar.inprocess import run_planar_in_process


def _free_table_under_a_push(ctrl, tau_h=5.0, F_h_n=20.0, n=300):
    """The table pushed across at the human's end with a wrist torque, the robot's wrist
    reading nothing (rigid body, exact for constant forces); the wrist-torque estimates."""
    p = ctrl.params
    half, I_z = 0.5 * p.L, p.M * (p.L ** 2 + p.W ** 2) / 12.0
    v_c = omega = 0.0
    estimates = []
    for _ in range(n):
        out = ctrl.step(0.0, 0.0, v_c + half * omega, omega, 0.0, 0.0, 0.0)
        estimates.append(out.tau_h_est)
        v_c += p.Ts * F_h_n / p.M
        omega += p.Ts * (tau_h - half * F_h_n) / I_z  # the push's moment is -(L/2) F_h,n
    return np.array(estimates)


def test_the_wrist_torque_estimate_is_the_true_torque_through_one_filter():
    tau_h = 5.0
    est = _free_table_under_a_push(PlanarController(), tau_h)
    assert est[-1] == pytest.approx(tau_h, rel=1e-9)
    # one filter on a step: never the wrong sign, at most a few per cent over
    assert est.min() >= -1e-9 and est.max() <= 1.1 * tau_h
    # the two observers with the thesis's R_v each (two different lags): the difference of
    # their estimates first reads the push's moment as a wrist torque the wrong way
    ctrl = PlanarController()
    p = ctrl.params
    ctrl.rotation = HapticController(p.axial.with_values(M=ctrl.rotation.params.M))
    unmatched = _free_table_under_a_push(ctrl, tau_h)
    assert unmatched.min() < -0.2 * tau_h


def test_the_partner_mirrors_along_and_adds_rho_L_tau_across():
    params = {"controller.rho_partner": 4.0, "controller.b_partner": 15.0,
              "controller.k_pair": 0.0, "controller.k_pivot": 0.0}
    df = run_planar_in_process("diagonal_turn", "partner", 1, params)
    c = {k: df[f"controller.{k}"].to_numpy()[1:] for k in
         ("F_r_e_cmd", "F_r_n_cmd", "F_h_e_est", "F_h_n_est", "tau_h_est", "tau_r")}
    omega = df["plant.omega_meas"].to_numpy()[:-1]  # the sample that made row k + 1
    assert np.abs(c["F_r_n_cmd"]).max() < 150.0  # the law, not the saturation, below
    np.testing.assert_allclose(c["F_r_e_cmd"], c["F_h_e_est"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(c["F_r_n_cmd"], c["F_h_n_est"] + 4.0 * 2.0 * c["tau_h_est"],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(c["tau_r"], -15.0 * omega, rtol=0, atol=1e-12)
    assert np.abs(c["tau_h_est"]).max() > 1.0  # the turn shows in the wrist


def test_the_partner_parameters_are_checked():
    from controller_fmu.core.errors import ControllerParameterError
    with pytest.raises(ControllerParameterError, match="rho_partner"):
        PlanarControllerParams(strategy="partner", rho_partner=-1.0)
    for k_pair in (3.5, 10.0):  # the pair's lever L - k_pair kappa must stay positive
        with pytest.raises(ControllerParameterError, match="k_pair"):
            PlanarControllerParams(strategy="partner", k_pair=k_pair)
    # the lever follows the table: a short wide one has a negative kappa, still allowed
    short = PlanarControllerParams(strategy="partner", L=0.5, W=1.0)
    assert short.pair_lever() == pytest.approx((2 * 0.5 ** 2 - 1.0) / (6 * 0.5), rel=1e-12)
    for name in ("k_pivot", "v_pivot"):
        with pytest.raises(ControllerParameterError, match=name):
            PlanarControllerParams(strategy="partner", **{name: -1.0})


def test_the_wrist_estimate_is_the_thesis_observer_on_a_mass_J_whatever_the_push():
    """Closed form: the angular momentum about the human's grasp is driven by the wrist torque
    alone, so under a push that changes as fast as an arm and a moving robot wrist the
    partner's wrist estimate is, sample by sample, the 1D observer (2.22) of mass
    J = I_z + M (L/2)^2 on that torque alone, with R_s (docs/planar.md)."""
    from controller_fmu.core.observer import KalmanObserver
    p = PlanarControllerParams(strategy="partner")
    n, tau_h = 600, 4.0
    est = table_frame_run(PlanarController(p), n, tau_h,
                           push=lambda j: 60.0 * np.sin(2.0 * np.pi * 0.7 * j * p.Ts) + 15.0,
                           robot=lambda j: (-30.0 * np.cos(2.0 * np.pi * 0.4 * j * p.Ts),
                                            3.0 * np.sin(2.0 * np.pi * 0.9 * j * p.Ts)))
    half, I_z = 0.5 * p.L, p.M * (p.L ** 2 + p.W ** 2) / 12.0
    J = I_z + p.M * half ** 2
    R_s = ((half * p.M) ** 2 * p.R_v + (I_z - p.M * half ** 2) ** 2 * p.R_omega) / J ** 2
    ref_obs = KalmanObserver(J, p.Ts, R_s, p.R_w_tau)
    ref = np.array([ref_obs.update(k * p.Ts * tau_h / J, 0.0)[2] for k in range(n)])
    np.testing.assert_allclose(est, ref, rtol=0, atol=1e-9)
    # a constant wrist torque is estimated without bias, and the push is not in it
    assert abs(est[-1] - tau_h) < 1e-9
    assert np.abs(est[300:] - tau_h).max() < 1e-6


def test_a_wrist_sized_random_walk_is_quieter_than_the_primitives_difference():
    """The same seeded sensor noise (the plant's levels) on a table under a constant push and
    torque: the wrist estimate is unbiased for every R_w_tau, its variance grows with R_w_tau,
    and with a wrist's random walk (0.3 N^2 m^2 per step) it is less than half that of the two
    primitives' difference, which the partner used before. (The default, 3, chosen on held-out
    tasks, is not quieter than the old estimate: docs/planar.md, "partner".)"""
    rng = np.random.default_rng(7)
    n = 4000
    noise = rng.standard_normal((n, 4)) * np.array(NOISE_STD)
    args = dict(tau_h=3.0, push=lambda j: 10.0, robot=lambda j: (-10.0, -3.0), noise=noise)
    old = table_frame_run(PlanarController(PlanarControllerParams(strategy="classifier")), n,
                           **args)[1000:]
    new = {r: table_frame_run(PlanarController(PlanarControllerParams(
        strategy="partner", R_w_tau=r)), n, **args)[1000:] for r in (0.3, 1.0, 3.0)}
    assert abs(old.mean() - 3.0) < 0.2
    for est in new.values():
        assert abs(est.mean() - 3.0) < 0.2
    assert new[0.3].var() < new[1.0].var() < new[3.0].var()
    assert new[0.3].var() < 0.5 * old.var()


def test_the_wrist_observer_parameters_are_checked():
    from controller_fmu.core.errors import ControllerParameterError
    for name in ("R_w_tau", "R_omega"):
        with pytest.raises(ControllerParameterError, match=name):
            PlanarControllerParams(strategy="partner", **{name: 0.0})


def _pushed_at_the_robot_grasp(F_n, tau, steps=5):
    """The plant at rest, no human, the robot's grasp pushed across the table with a wrist
    torque (no actuator lag): the human's grasp velocity and the yaw rate after a few steps."""
    from plant_fmu.core.planar import PlanarPlantParams, PlanarTablePlant
    plant = PlanarTablePlant(PlanarPlantParams(
        scenario="[[0, 0, 0, 0], [1, 0, 0, 0]]", act_delay=0.0, act_tau=0.0, v_noise=0.0,
        F_noise=0.0, lateral_noise=0.0))
    plant.human_wrench = lambda: (0.0, 0.0, 0.0)
    for k in range(steps):
        plant.step(0.01 * k, 0.01, 0.0, F_n, tau)
    o = plant.outputs
    return math.hypot(o.vhx, o.vhy), o.omega


def test_the_hand_still_pair_turns_the_table_about_the_human_grasp():
    """A lateral force F at the robot's grasp with the wrist torque -kappa F, kappa =
    h - I_z/(M h) (0.583 m for the default table), turns the table without moving the
    human's grasp; the force alone, or the pair with the lever's sign or I_z wrong, pushes
    his hand."""
    from controller_fmu.core.planar.wrench import hand_still_lever
    p = PlanarControllerParams()
    half, I_z = 0.5 * p.L, p.M * (p.L ** 2 + p.W ** 2) / 12.0
    kappa = hand_still_lever(p.M, I_z, half)
    assert kappa == pytest.approx(1.0 - 18.333333 / 44.0, rel=1e-6)
    v_pair, omega_pair = _pushed_at_the_robot_grasp(20.0, -kappa * 20.0)
    v_alone, omega_alone = _pushed_at_the_robot_grasp(20.0, 0.0)
    assert omega_pair > 0.01  # it turns the table
    assert v_alone > 1e-2 and v_pair < 1e-3 * v_alone  # second order in the turn
    for wrong in (-kappa, half - p.M * half * half / (p.M * half)):  # sign; I_z as M h^2
        assert _pushed_at_the_robot_grasp(20.0, -wrong * 20.0)[0] > 0.1 * v_alone


def test_the_partner_wrist_term_is_a_pair_with_the_moment_rho_L2_tau_and_a_pivot_share():
    """F_r,n = F_h,n + F_w and tau_r = -b_partner omega - kappa F_w - g k_pivot L F_h,n
    (low-passed), F_w = rho L^2 tau_h / (L - kappa), kappa = k_pair (h - I_z/(M h)): the
    pair's moment about the human's grasp, (L - kappa) F_w, is the wrist term's
    rho L^2 tau_h whatever kappa; the pivot evidence g is rebuilt here from the recorded
    inputs, sample by sample."""
    params = {"controller.rho_partner": 4.0, "controller.b_partner": 15.0,
              "controller.k_pair": 0.6, "controller.k_pivot": 0.7,
              "controller.v_pivot": 0.03}
    kappa = 0.6 * (1.0 - 44.0 * (2.0 ** 2 + 1.0 ** 2) / 12.0 / 44.0)  # I_z/(M h), h = 1
    df = run_planar_in_process("pivot", "partner", 2, params)
    tau_r = df["controller.tau_r"].to_numpy()[1:]
    tau_h = df["controller.tau_h_est"].to_numpy()[1:]
    F_h_n = df["controller.F_h_n_est"].to_numpy()[1:]
    omega = df["plant.omega_meas"].to_numpy()[:-1]  # the sample that made row k + 1
    v_n = df["plant.vr_n_meas"].to_numpy()[:-1]
    r = 0.01 / 0.3  # Ts / T_cls
    f = np.zeros(3)
    share = np.empty_like(tau_r)
    for k in range(len(tau_r)):
        f += r * (np.array([v_n[k], omega[k], F_h_n[k]]) - f)
        g = (1.0 * f[1]) ** 2 / ((1.0 * f[1]) ** 2 + f[0] ** 2 + 0.03 ** 2)
        share[k] = g * 0.7 * 2.0 * f[2]
    F_w = 4.0 * 2.0 ** 2 * tau_h / (2.0 - kappa)
    np.testing.assert_allclose(df["controller.F_r_n_cmd"].to_numpy()[1:], F_h_n + F_w, rtol=0,
                               atol=1e-9)
    expected = -15.0 * omega - kappa * F_w - share
    F_max = PlanarControllerParams().F_max
    assert np.abs(expected).max() < 0.5 * F_max  # the law, not the saturation F_max L/2
    assert np.abs(F_h_n + F_w).max() < F_max
    np.testing.assert_allclose(tau_r, expected, rtol=0, atol=1e-9)
    assert np.abs(share).max() > 1.0  # the pivot share acts in a pivot


def test_the_pivot_share_assists_a_turn_about_the_robot_grasp_only():
    """The share's evidence: held inputs of a turn about the robot's grasp (v_n = 0) give
    nearly the full share k_pivot L F_h,n, signed to turn the table the way the human's push
    turns it about that grasp (positive work); a translation (omega = 0) gives none, and a
    turn about the centre (v_n = h omega) half at most."""
    ctrl = PlanarController(PlanarControllerParams(strategy="partner", k_pivot=1.0))

    def held(v_n, omega, F_h_n, n=800):
        ctrl.reset()
        for _ in range(n):
            share = ctrl._pivot_share(v_n, omega, F_h_n)
        return -share  # the torque it adds

    F = -10.0  # a push across, -n: it turns the table about the robot's grasp with +omega
    full = 1.0 * 2.0 * -F
    assert held(0.0, 0.3, F) == pytest.approx(full * 0.09 / (0.09 + 0.02 ** 2), rel=1e-6)
    assert held(0.0, 0.3, F) * 0.3 > 0.0  # with the turn: positive work
    assert held(0.3, 0.0, F) == 0.0
    assert 0.0 < held(0.3, 0.3, F) <= 0.5 * full
