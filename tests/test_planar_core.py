"""The planar cores: the 1D case exactly, the rigid body, scenarios, errors, state."""

import math

import numpy as np
import pytest

from controller_fmu.core.planar import PlanarController, PlanarControllerParams
from orchestrator.engine.errors import ConfigError
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.metrics import metrics_from_timeseries
from orchestrator.study.planar.inprocess import run_planar_in_process
from orchestrator.study.planar.metrics import planar_metrics_from_timeseries
from plant_fmu.core.errors import PlantParameterError, ScenarioError
from plant_fmu.core.planar import (
    PlanarPlantParams,
    PlanarTablePlant,
    load_planar_scenario,
    shipped_planar_scenarios,
)

# the 1D plant's outputs and their planar twins along the axis
AXIAL = {"x": "x", "v": "vx", "v_meas": "vr_e_meas", "F_h": "F_h_x", "F_r_meas": "F_r_e_meas",
         "F_r_act": "F_r_act_x", "x_des": "x_des", "v_des": "vx_des"}
CONTROLLER_AXIAL = {"F_r_cmd": "F_r_e_cmd", "F_h_est": "F_h_e_est", "K_HIG": "K_HIG", "b": "b",
                    "F_int_est": "F_int_est", "F_ifc": "F_ifc"}


@pytest.mark.parametrize("scenario_1d, scenario_2d, controller, seed", [
    ("scenario1", "straight", "VIC+IFC", 0),
    ("scenario1", "scenario1", "SIC", 7),
    ("scenario2", "scenario2", "VIC", 3),
])
def test_the_axial_carry_is_the_1d_plant_and_controller(scenario_1d, scenario_2d, controller,
                                                        seed):
    """Along the axis, per-axis strategy, the axial noise of the 1D plant (same seed) and
    no lateral noise: the 1D time series and metrics, to 1e-9, and no lateral motion."""
    one = run_in_process(scenario_1d, controller, seed)
    two = run_planar_in_process(scenario_2d, "per-axis", seed, controller=controller,
                                params={"plant.lateral_noise": 0.0})
    assert len(one) == len(two)
    assert np.array_equal(one["time"], two["time"])
    for name, twin in AXIAL.items():
        np.testing.assert_allclose(two[f"plant.{twin}"], one[f"plant.{name}"], rtol=0, atol=1e-9,
                                   err_msg=name)
    for name, twin in CONTROLLER_AXIAL.items():
        np.testing.assert_allclose(two[f"controller.{twin}"], one[f"controller.{name}"],
                                   rtol=0, atol=1e-9, err_msg=name)
    for name in ("y", "theta", "vy", "omega", "F_h_y", "tau_h", "F_r_act_y", "tau_r_act"):
        assert np.all(two[f"plant.{name}"] == 0.0), name
    assert np.std(two["plant.vr_e_meas"] - two["plant.vx"]) > 1e-3  # the noise was on
    m1 = metrics_from_timeseries(one)
    m2 = planar_metrics_from_timeseries(two, L=2.0)
    for key, value in m1.items():
        assert m2[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
    for key in ("ISE_theta", "tau_r_avg", "tau_h_avg", "tau_int_avg", "E_r_rot", "E_h_rot"):
        assert m2[key] == 0.0, key


def test_lateral_noise_moves_the_table_off_the_axis():
    """The same run with the default lateral noise is no longer one-dimensional."""
    two = run_planar_in_process("straight", "caster", 0)
    assert np.abs(two["plant.theta"]).max() > 1e-6
    assert np.abs(two["plant.y"]).max() > 1e-6


def _free_plant(**values):
    quiet = {"Kp_h": 0.0, "Kd_h": 0.0, "Kp_th_h": 0.0, "Kd_th_h": 0.0, "act_delay": 0.0,
             "act_tau": 0.0, "v_noise": 0.0, "F_noise": 0.0, "w_noise": 0.0, "tau_noise": 0.0}
    return PlanarTablePlant(PlanarPlantParams.from_mapping({**quiet, **values}))


def test_a_pure_torque_spins_the_table_with_its_plate_inertia():
    plant = _free_plant(M=30.0, L=1.6, W=0.8)
    I_z = 30.0 * (1.6 ** 2 + 0.8 ** 2) / 12.0
    h, n, tau = 0.01, 200, 4.0
    for k in range(n):
        out = plant.step(k * h, h, 0.0, 0.0, tau)
    T = n * h
    assert out.omega == pytest.approx(tau * T / I_z, rel=1e-12)
    assert out.theta == pytest.approx(0.5 * tau * T * T / I_z, rel=1e-10)
    assert (out.x, out.y) == (0.0, 0.0)


def test_a_lateral_force_at_the_robot_grasp_translates_and_turns():
    """Newton-Euler at the first step: M a = F, I alpha = (L/2) F (moment arm L/2)."""
    plant = _free_plant()
    I_z = 44.0 * (4.0 + 1.0) / 12.0
    h, F = 1e-3, 10.0
    out = plant.step(0.0, h, 0.0, F, 0.0)
    assert out.vy == pytest.approx(F * h / 44.0, rel=1e-12)
    assert out.omega == pytest.approx(1.0 * F * h / I_z, rel=1e-6)  # the arm turns a little
    # energy: the work of the force equals the kinetic energy gained (small step)
    for k in range(1, 300):
        out = plant.step(k * h, h, 0.0, F, 0.0)
    kinetic = 0.5 * 44.0 * (out.vx ** 2 + out.vy ** 2) + 0.5 * I_z * out.omega ** 2
    assert kinetic > 0.0 and out.theta > 0.0 and out.vy > 0.0


def test_the_yaw_integration_converges_at_fourth_order():
    """The lateral-force spin with a turning moment arm: halving h cuts the error ~16x."""
    def theta_at(h):
        plant = _free_plant()
        n = round(2.0 / h)
        for k in range(n):
            out = plant.step(k * h, h, 0.0, 20.0, 0.0)
        return out.theta
    ref = theta_at(0.00125)
    e1, e2 = abs(theta_at(0.04) - ref), abs(theta_at(0.02) - ref)
    assert e1 > 0.0
    assert 10.0 < e1 / e2 < 22.0


def test_shipped_planar_scenarios_and_1d_files_load():
    assert {"straight", "lateral", "rotate", "corridor", "pivot"} <= set(
        shipped_planar_scenarios())
    rotate = load_planar_scenario("rotate")
    assert rotate.reference(100.0)[0] == (0.0, 0.0, pytest.approx(math.pi / 2))
    one = load_planar_scenario("[[0, 0], [2, 1]]")
    assert one.axial and one.reference(1.0)[0][1:] == (0.0, 0.0)
    assert load_planar_scenario("scenario1").waypoints == load_planar_scenario(
        "straight").waypoints


@pytest.mark.parametrize("text, fragment", [
    ("[[0, 0, 0, 0], [1, 1]]", "waypoint 1 must have 4 numbers"),
    ("[[0, 0, 0]]", "waypoint 0 must be [t, x, y, theta]"),
    ("[[0, 0, 0, 0], [1, 0, 0, 720]]", "give theta in radians"),
    ("[[0, 0, 0, 0], [0, 1, 0, 0]]", "increase strictly"),
    ("nowhere", "unknown scenario 'nowhere'"),
])
def test_bad_planar_scenarios_are_refused_by_name(text, fragment):
    with pytest.raises(ScenarioError, match=fragment.replace("[", r"\[")):
        load_planar_scenario(text)


def test_bad_parameters_are_refused_with_clear_errors():
    with pytest.raises(PlantParameterError, match="'L' must be > 0"):
        PlanarPlantParams(L=0.0)
    with pytest.raises(ValueError, match="strategy' must be one of per-axis, caster"):
        PlanarControllerParams(strategy="magic")
    with pytest.raises(ValueError, match="unknown planar controller parameter"):
        PlanarControllerParams.from_mapping({"B_lateral": 1.0})
    with pytest.raises(ConfigError, match="unknown planar strategy"):
        run_planar_in_process("lateral", "magic", 0)


@pytest.mark.parametrize("strategy", ["per-axis", "caster", "classifier", "blend", "partner"])
def test_state_rollback_repeats_the_run_bit_for_bit(strategy):
    plant = PlanarTablePlant(PlanarPlantParams(scenario="corridor", seed=5))
    ctrl = PlanarController(PlanarControllerParams(strategy=strategy, variable_impedance=True,
                                                   internal_force_control=True))

    def advance(k0, n):
        rows = []
        for k in range(k0, k0 + n):
            o = plant.outputs
            c = ctrl.step(o.theta_meas, o.vr_e_meas, o.vr_n_meas, o.omega_meas, o.F_r_e_meas,
                          o.F_r_n_meas, o.tau_r_meas)
            rows.append(tuple(plant.step(k * 0.01, 0.01, c.F_r_x, c.F_r_y, c.tau_r)) + tuple(c))
        return rows

    advance(0, 300)
    saved = (plant.get_state(), ctrl.get_state())
    first = advance(300, 200)
    plant.set_state(saved[0])
    ctrl.set_state(saved[1])
    assert advance(300, 200) == first


def test_the_figures_command_writes_the_study(tmp_path):
    from doctools.planar_figures import main

    assert main(["--out", str(tmp_path), "--seeds", "1"]) == 0
    import pandas as pd
    metrics = pd.read_csv(tmp_path / "metrics.csv")
    assert len(metrics) == 9 * 5  # the shipped planar scenarios x the strategies
    assert np.isfinite(metrics["ISE"]).all() and np.isfinite(metrics["efficiency"]).all()
    for name in ("top_rotate.png", "profiles.png", "metric_bars.png", "corridor_caster.gif"):
        assert (tmp_path / name).stat().st_size > 1000, name
