"""The partner strategy's law and the wrist-torque estimate it rests on (docs/planar.md)."""

import numpy as np
import pytest

from controller_fmu.core.controller import HapticController
from controller_fmu.core.planar import PlanarController, PlanarControllerParams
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
    params = {"controller.rho_partner": 4.0, "controller.b_partner": 15.0}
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
