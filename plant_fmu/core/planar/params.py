"""Parameters of the planar plant: the 1D plant's, plus the table's shape and the wrist.

The 1D parameters keep their names, units and defaults (``plant_fmu.core.params``)
and their checks; the planar ones are the table's dimensions, the virtual human's
wrist torque, and the noise of the channels the 1D plant does not have.
"""

import math
from dataclasses import InitVar, dataclass, fields, replace

from ..errors import PlantParameterError
from ..table import PARAMETERS as PARAMETERS_1D
from ..table import check as _check
from .scenario import load_planar_scenario

PARAMETERS = {
    **{k: v for k, v in PARAMETERS_1D.items() if k != "scenario"},
    "L": (2.0, "m", "pos", "length of the table, between the two grasp points"),
    "W": (1.0, "m", "pos", "width of the table (sets the yaw inertia only)"),
    "Kp_th_h": (20.0, "N.m/rad", "nonneg", "heading gain of the virtual human's wrist torque"),
    "Kd_th_h": (10.0, "N.m.s/rad", "nonneg", "yaw-rate gain of the virtual human's wrist torque"),
    "tau_h_max": (15.0, "N.m", "nonneg", "largest wrist torque the virtual human applies"),
    "w_noise": (0.005, "rad/s", "nonneg", "standard deviation of the yaw-rate measurement noise"),
    "tau_noise": (0.2, "N.m", "nonneg", "standard deviation of the wrist torque-sensor noise"),
    "lateral_noise": (1.0, "1", "nonneg",
                      "scale of the noise on the lateral and yaw channels (0: only axial noise)"),
    "scenario": ("straight", "", "scenario", "the human's task: planar or 1D scenario"),
}


@dataclass(frozen=True)
class PlanarPlantParams:
    """Validated, immutable planar plant definition (see ``PARAMETERS`` for units)."""

    M: float = PARAMETERS["M"][0]
    Kp_h: float = PARAMETERS["Kp_h"][0]
    Kd_h: float = PARAMETERS["Kd_h"][0]
    F_h_max: float = PARAMETERS["F_h_max"][0]
    human_delay: float = PARAMETERS["human_delay"][0]
    act_delay: float = PARAMETERS["act_delay"][0]
    act_tau: float = PARAMETERS["act_tau"][0]
    v_noise: float = PARAMETERS["v_noise"][0]
    F_noise: float = PARAMETERS["F_noise"][0]
    seed: int = PARAMETERS["seed"][0]
    L: float = PARAMETERS["L"][0]
    W: float = PARAMETERS["W"][0]
    Kp_th_h: float = PARAMETERS["Kp_th_h"][0]
    Kd_th_h: float = PARAMETERS["Kd_th_h"][0]
    tau_h_max: float = PARAMETERS["tau_h_max"][0]
    w_noise: float = PARAMETERS["w_noise"][0]
    tau_noise: float = PARAMETERS["tau_noise"][0]
    lateral_noise: float = PARAMETERS["lateral_noise"][0]
    scenario: str = PARAMETERS["scenario"][0]
    core_dir: InitVar[str | None] = None  # where shipped scenarios are (load_planar_scenario)

    def __post_init__(self, core_dir):
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name),
                                                    PARAMETERS[f.name][2]))
        object.__setattr__(self, "_core_dir", core_dir)
        object.__setattr__(self, "resolved_scenario",
                           load_planar_scenario(self.scenario, core_dir))
        # yaw inertia of a uniform L x W plate about its centre
        object.__setattr__(self, "I_z", self.M * (self.L * self.L + self.W * self.W) / 12.0)
        if not math.isfinite(self.I_z):
            raise PlantParameterError(f"yaw inertia M (L^2 + W^2)/12 = {self.I_z} is not finite")

    @classmethod
    def from_mapping(cls, values, core_dir=None):
        """Build from a mapping of parameter names, rejecting unknown keys; shipped
        scenario names are looked up in the core package at ``core_dir``."""
        return cls(core_dir=core_dir).with_values(**dict(values))

    def with_values(self, **values):
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise PlantParameterError(
                f"unknown planar plant parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(PARAMETERS)}")
        return replace(self, core_dir=self._core_dir, **values)
