"""TableHumanPlant2D.fmu: the pythonfmu slave around ``plant_fmu.core.planar``.

Built like TableHumanPlant.fmu (``orchestrator/fmukit/build.py``): inside the FMU this
file is ``phri_table_plant2d_slave_<digest>`` and imports the planar core from the
staged copy of the whole 1D core, ``phri_table_plant2d_core_<digest>.planar``, and
the shell of the same build. The translation is exact over any step and the yaw
is integrated by Runge-Kutta, so every h > 0 is accepted. ``scenario`` is a String:
a shipped planar or 1D name, or inline JSON waypoints "[[0, 0, 0, 0], [4, 1, 0.5, 0]]".
"""


FMU_PREFIX = "phri_table_plant2d_slave_"

if __name__.startswith(FMU_PREFIX):  # inside TableHumanPlant2D.fmu
    import importlib

    _build = __name__[len(FMU_PREFIX):]
    _core = importlib.import_module(f"phri_table_plant2d_core_{_build}.planar")
    _errors = importlib.import_module(f"phri_table_plant2d_core_{_build}.errors")
    CoreSlave = importlib.import_module(f"phri_table_plant2d_shell_{_build}").CoreSlave
    OUTPUT_UNITS, PARAMETERS, PlanarPlantOutputs, PlanarPlantParams, PlanarTablePlant = (
        _core.OUTPUT_UNITS, _core.PARAMETERS, _core.PlanarPlantOutputs, _core.PlanarPlantParams,
        _core.PlanarTablePlant)
    load_planar_scenario, PlantInputError = _core.load_planar_scenario, _errors.PlantInputError
    CORE_PACKAGE = f"phri_table_plant2d_core_{_build}"  # its folder in resources/ holds
    # scenarios/ and planar/scenarios/
else:  # in the host, as plant_fmu.planar_slave
    from orchestrator.fmukit.shell import CoreSlave

    from .core.errors import PlantInputError
    from .core.planar import (
        OUTPUT_UNITS,
        PARAMETERS,
        PlanarPlantOutputs,
        PlanarPlantParams,
        PlanarTablePlant,
        load_planar_scenario,
    )

    CORE_PACKAGE = None  # the host's plant_fmu.core reads its own scenarios

INPUTS = (("F_r_x", "N", "robot force at its grasp, world x", 0.0),
          ("F_r_y", "N", "robot force at its grasp, world y", 0.0),
          ("tau_r", "N.m", "robot wrist torque at its grasp", 0.0))
_TRUE = {"x": "table centre x", "y": "table centre y", "theta": "table heading",
         "vx": "table centre velocity x", "vy": "table centre velocity y",
         "omega": "table yaw rate", "xr": "robot grasp x", "yr": "robot grasp y",
         "vrx": "robot grasp velocity x", "vry": "robot grasp velocity y",
         "xh": "human grasp x", "yh": "human grasp y", "vhx": "human grasp velocity x",
         "vhy": "human grasp velocity y"}
OUTPUT_DESCRIPTIONS = {
    **{k: f"true {v}" for k, v in _TRUE.items()},
    "vr_e_meas": "measured robot grasp velocity along the table (robot frame), seeded noise",
    "vr_n_meas": "measured robot grasp velocity across the table (robot frame), seeded noise",
    "omega_meas": "measured yaw rate, seeded noise",
    "theta_meas": "heading as the robot knows it (its own kinematics)",
    "F_h_x": "human force x over the last step", "F_h_y": "human force y over the last step",
    "tau_h": "human wrist torque over the last step",
    "F_r_act_x": "robot force x actually applied (after delay and lag)",
    "F_r_act_y": "robot force y actually applied (after delay and lag)",
    "tau_r_act": "robot torque actually applied (after delay and lag)",
    "F_r_e_meas": "wrist force reading along the table, seeded noise",
    "F_r_n_meas": "wrist force reading across the table, seeded noise",
    "tau_r_meas": "wrist torque reading, seeded noise",
    "x_des": "reference x (minimum jerk)", "y_des": "reference y (minimum jerk)",
    "theta_des": "reference heading (minimum jerk)", "vx_des": "reference velocity x",
    "vy_des": "reference velocity y", "omega_des": "reference yaw rate",
}


class TableHumanPlant2DSlave(CoreSlave):
    """FMI 2.0 co-simulation slave of the planar table (model identifier TableHumanPlant2D)."""

    model_identifier = "TableHumanPlant2D"
    description = ("A 44 kg rigid table in the plane (x, y, theta) carried by a virtual human "
                   "(minimum-jerk pose reference, delayed PD at the grasp, wrist torque) and the "
                   "robot, with actuator and sensor models")
    role = "plant"
    parameters = PARAMETERS
    inputs = INPUTS
    outputs = tuple((name, OUTPUT_UNITS[name], OUTPUT_DESCRIPTIONS[name])
                    for name in PlanarPlantOutputs._fields)
    input_errors = (PlantInputError,)

    def core_dir(self):
        """The core package of this instance: in its own resources/ inside the FMU."""
        return self.packaged(CORE_PACKAGE)

    def make_core(self, values, t0):
        plant = PlanarTablePlant(PlanarPlantParams.from_mapping(values, self.core_dir()))
        plant.reset(t0)
        return plant

    def core_outputs(self, core):
        return core.outputs

    def advance(self, core, t, h, inputs):
        return core.step(t, h, inputs["F_r_x"], inputs["F_r_y"], inputs["tau_r"])

    def default_stop_time(self):
        return load_planar_scenario(PARAMETERS["scenario"][0], self.core_dir()).duration
