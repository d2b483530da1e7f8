"""HapticController2D.fmu: the pythonfmu slave around ``controller_fmu.core.planar``.

Built like HapticController.fmu: inside the FMU this file is
``phri_haptic_controller2d_slave_<digest>`` and imports the planar core from the
staged copy of the whole 1D core, ``phri_haptic_controller2d_core_<digest>.planar``.
Sampling as in HapticController.fmu: one sample at every instant t0 + j Ts in
[t, t + h) on the held inputs, so h = Ts, n Ts or Ts / n; any other h is refused.
``strategy`` is a String parameter: per-axis, caster, classifier, blend or partner.
"""

import math

FMU_PREFIX = "phri_haptic_controller2d_slave_"

if __name__.startswith(FMU_PREFIX):  # inside HapticController2D.fmu
    import importlib

    _build = __name__[len(FMU_PREFIX):]
    _core = importlib.import_module(f"phri_haptic_controller2d_core_{_build}.planar")
    _errors = importlib.import_module(f"phri_haptic_controller2d_core_{_build}.errors")
    _shell = importlib.import_module(f"phri_haptic_controller2d_shell_{_build}")
    OUTPUT_UNITS, PARAMETERS, PlanarController, PlanarControllerOutput = (
        _core.OUTPUT_UNITS, _core.PARAMETERS, _core.PlanarController,
        _core.PlanarControllerOutput)
    PlanarControllerParams, ControllerInputError = (_core.PlanarControllerParams,
                                                    _errors.ControllerInputError)
    TIME_TOL, CoreSlave, StepRefused, Fmi2Variability = (
        _shell.TIME_TOL, _shell.CoreSlave, _shell.StepRefused, _shell.Fmi2Variability)
else:  # in the host, as controller_fmu.planar_slave
    from orchestrator.fmukit.shell import TIME_TOL, CoreSlave, Fmi2Variability, StepRefused

    from .core.errors import ControllerInputError
    from .core.planar import (
        OUTPUT_UNITS,
        PARAMETERS,
        PlanarController,
        PlanarControllerOutput,
        PlanarControllerParams,
    )

DEFAULT_STOP_TIME = 12.0  # s, the default planar scenario (straight)
INPUTS = (
    ("theta_meas", "rad", "table heading as the robot knows it", 0.0),
    ("vr_e_meas", "m/s", "measured grasp velocity along the table (robot frame)", 0.0),
    ("vr_n_meas", "m/s", "measured grasp velocity across the table (robot frame)", 0.0),
    ("omega_meas", "rad/s", "measured yaw rate", 0.0),
    ("F_r_e_meas", "N", "wrist force reading along the table", 0.0),
    ("F_r_n_meas", "N", "wrist force reading across the table", 0.0),
    ("tau_r_meas", "N.m", "wrist torque reading", 0.0),
)
OUTPUT_DESCRIPTIONS = {
    "F_r_x": "robot force command, world x", "F_r_y": "robot force command, world y",
    "tau_r": "robot torque command", "F_r_e_cmd": "force command along the table",
    "F_r_n_cmd": "force command across the table",
    "F_h_e_est": "estimated human force along the table (axial observer)",
    "F_h_n_est": "estimated human lateral force on the centre (translation observer)",
    "tau_h_est": "estimated human wrist torque (translation and rotation observers)",
    "p_rot": "classifier: degree of 'rotate' (0 translate, 1 rotate)",
    "T_int_est": "blend: robot-responsible internal moment about the centre (2.41)",
    "T_ifc": "blend: IFC output on the moment about the centre (2.42)",
    "K_HIG": "axial human intention gain (Table 2.1)", "b": "axial damping (2.35)",
    "F_int_est": "axial estimated internal force (2.41)", "F_ifc": "axial IFC output (2.42)",
}


def samples_in_step(t, h, t0, Ts):
    """Sampling instants t0 + j Ts in [t, t + h) (as HapticController.fmu), or StepRefused."""
    ratio = h / Ts
    n = round(ratio)
    multiple = n >= 1 and abs(ratio - n) <= TIME_TOL * n
    fraction = ratio < 1.0 and abs(1.0 / ratio - round(1.0 / ratio)) <= TIME_TOL / ratio
    if not (multiple or fraction):
        raise StepRefused(
            f"communication step h = {h!r} s is neither an integer multiple nor an integer "
            f"fraction of the controller period Ts = {Ts!r} s; use h = Ts, n*Ts or Ts/n, "
            "or set the parameter Ts")
    return math.ceil((t + h - t0) / Ts - TIME_TOL) - math.ceil((t - t0) / Ts - TIME_TOL)


class HapticController2DSlave(CoreSlave):
    """FMI 2.0 co-simulation slave of the planar controller (HapticController2D)."""

    model_identifier = "HapticController2D"
    description = ("Planar pHRI controller: the thesis's haptic controller along the table and "
                   "a strategy across it (per-axis, caster, or an intention classifier feeding "
                   "per-primitive VIC and IFC, a blend of mirror and per-axis driven by it, or "
                   "a partner that does at its end what a second carrier would), discrete with "
                   "period Ts")
    role = "controller"
    parameters = PARAMETERS
    inputs = INPUTS
    outputs = tuple((name, OUTPUT_UNITS[name], OUTPUT_DESCRIPTIONS[name])
                    for name in PlanarControllerOutput._fields)
    output_variability = Fmi2Variability.discrete
    input_errors = (ControllerInputError,)

    def make_core(self, values, t0):
        return PlanarController(PlanarControllerParams.from_mapping(values))

    def core_outputs(self, core):
        return core.last

    def advance(self, core, t, h, inputs):
        values = [inputs[name] for name, _, _, _ in INPUTS]
        for _ in range(samples_in_step(t, h, self._t0, core.params.Ts)):
            core.step(*values)
        return core.last

    def default_stop_time(self):
        return DEFAULT_STOP_TIME
