"""TableHumanPlant.fmu: the pythonfmu slave around ``plant_fmu.core``.

Thin: the variables come from the core's PARAMETERS and OUTPUT_UNITS tables, the
FMI plumbing from the shared shell (``orchestrator/fmukit/shell.py``). Inside the FMU
this file is the module ``phri_table_plant_slave_<digest>`` and imports the core and
the shell of the same build, ``phri_table_plant_core_<digest>`` and
``phri_table_plant_shell_<digest>`` (``<digest>`` names the build, see
``orchestrator/fmukit/build.py``): names no host package uses, and no other build.

The plant integrates exactly over any communication step h (zero-order hold on
F_r), so every h > 0 is accepted. ``scenario`` is a String parameter: a shipped
name (scenario1, scenario2) or inline JSON waypoints such as "[[0, 0], [4, 1.5]]".
Shipped names are read from the instance's own resource location (the one the
host passed to fmi2Instantiate), never from where the core module was first
imported: another extraction of the FMU may be gone. ``seed`` is an FMI Integer,
so through FMI it is limited to [0, 2^31 - 1].
"""


FMU_PREFIX = "phri_table_plant_slave_"

if __name__.startswith(FMU_PREFIX):  # inside TableHumanPlant.fmu
    import importlib

    _build = __name__[len(FMU_PREFIX):]
    _core = importlib.import_module(f"phri_table_plant_core_{_build}")
    CoreSlave = importlib.import_module(f"phri_table_plant_shell_{_build}").CoreSlave
    OUTPUT_UNITS, PARAMETERS, PlantInputError, PlantOutputs, PlantParams = (
        _core.OUTPUT_UNITS, _core.PARAMETERS, _core.PlantInputError, _core.PlantOutputs,
        _core.PlantParams)
    TableHumanPlant, load_scenario = _core.TableHumanPlant, _core.load_scenario
    CORE_PACKAGE = _core.__name__  # its folder in resources/ holds scenarios/
else:  # in the host, as plant_fmu.slave
    from orchestrator.fmukit.shell import CoreSlave

    from .core import (
        OUTPUT_UNITS,
        PARAMETERS,
        PlantInputError,
        PlantOutputs,
        PlantParams,
        TableHumanPlant,
        load_scenario,
    )

    CORE_PACKAGE = None  # the host's plant_fmu.core reads its own scenarios/

INPUTS = (("F_r", "N", "force the robot is commanded to apply to the table", 0.0),)
OUTPUT_DESCRIPTIONS = {
    "x": "true table position",
    "v": "true table velocity",
    "v_meas": "measured table velocity, with seeded sensor noise",
    "F_h": "true human force applied over the last step",
    "F_r_meas": "wrist force-sensor reading of the robot force, with seeded noise",
    "F_r_act": "robot force actually applied over the last step (after delay and lag)",
    "x_des": "the human's reference position (minimum jerk), for metrics",
    "v_des": "the human's reference velocity, for metrics",
}


class TableHumanPlantSlave(CoreSlave):
    """FMI 2.0 co-simulation slave of the table carried by a virtual human (TableHumanPlant)."""

    model_identifier = "TableHumanPlant"
    description = ("A 44 kg table carried along a line by a virtual human (minimum-jerk "
                   "reference, delayed PD) and the robot, with actuator and sensor models")
    role = "plant"
    parameters = PARAMETERS
    inputs = INPUTS
    outputs = tuple((name, OUTPUT_UNITS[name], OUTPUT_DESCRIPTIONS[name])
                    for name in PlantOutputs._fields)
    input_errors = (PlantInputError,)

    def scenario_dir(self):
        """The shipped scenarios of this instance: in its own resources/ inside the FMU."""
        return self.packaged(CORE_PACKAGE, "scenarios")

    def make_core(self, values, t0):
        plant = TableHumanPlant(PlantParams.from_mapping(values, self.scenario_dir()))
        plant.reset(t0)
        return plant

    def core_outputs(self, core):
        return core.outputs

    def advance(self, core, t, h, inputs):
        return core.step(t, h, inputs["F_r"])

    def default_stop_time(self):
        return load_scenario(PARAMETERS["scenario"][0], self.scenario_dir()).duration
