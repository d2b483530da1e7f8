"""Plant parameters: the table, the virtual human, the sensors and the actuator.

Every default lives in ``PARAMETERS`` with its unit and description;
``docs/parameters.md`` gives the reasons. All noise levels and delays can be set
to zero.
"""

import math
from dataclasses import InitVar, dataclass, fields, replace

from .errors import PlantParameterError
from .scenario import load_scenario

MAX_DELAY = 1.0  # s; bounds the delay buffers
MAX_SEED = 2**31 - 1  # the largest FMI 2.0 Integer (fmi2Integer is 32-bit)

# name: (default, unit, rule, description)
# rule: "pos" > 0, "nonneg" >= 0, "delay" in [0, MAX_DELAY], "seed" integer in [0, MAX_SEED],
# "scenario" a scenario name, path, TOML text or inline JSON waypoints.
PARAMETERS = {
    "M": (44.0, "kg", "pos", "mass of the table"),
    "Kp_h": (200.0, "N/m", "nonneg", "position gain of the virtual human's PD"),
    "Kd_h": (100.0, "N.s/m", "nonneg", "velocity gain of the virtual human's PD"),
    "F_h_max": (400.0, "N", "pos", "largest force the virtual human applies"),
    "human_delay": (0.1, "s", "delay", "reaction delay of the virtual human"),
    "act_delay": (0.025, "s", "delay", "transport delay of the robot's force actuation"),
    "act_tau": (0.03, "s", "nonneg", "time constant of the robot's force actuation lag"),
    "v_noise": (0.005, "m/s", "nonneg", "standard deviation of the velocity measurement noise"),
    "F_noise": (0.5, "N", "nonneg", "standard deviation of the wrist force-sensor noise"),
    "seed": (0, "", "seed", "seed of the noise generator"),
    "scenario": ("scenario1", "", "scenario", "the human's task: shipped name or inline waypoints"),
}


def _check(name, value, rule):
    if rule == "scenario":
        if not isinstance(value, str):
            raise PlantParameterError(
                f"plant parameter 'scenario' must be a string (a name or inline waypoints), "
                f"got {value!r}")
        return value
    if rule == "seed":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
            raise PlantParameterError(
                f"plant parameter 'seed' must be an integer in [0, 2^31-1], got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PlantParameterError(
            f"plant parameter {name!r} must be a real number, got {value!r} "
            f"of type {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise PlantParameterError(f"plant parameter {name!r} must be finite, got {value!r}")
    if rule == "pos" and value <= 0.0:
        raise PlantParameterError(f"plant parameter {name!r} must be > 0, got {value!r}")
    if rule in ("nonneg", "delay") and value < 0.0:
        raise PlantParameterError(f"plant parameter {name!r} must be >= 0, got {value!r}")
    if rule == "delay" and value > MAX_DELAY:
        raise PlantParameterError(
            f"plant parameter {name!r} must be at most {MAX_DELAY} s, got {value!r}")
    return value


@dataclass(frozen=True)
class PlantParams:
    """Validated, immutable plant definition (see ``PARAMETERS`` for units).

    ``scenario_dir`` (not a parameter) is where shipped scenario names are looked
    up; None means the package's own ``scenarios`` folder (``load_scenario``).
    ``toml_loads`` (not a parameter either) parses a scenario's TOML (``load_scenario``;
    default ``tomllib.loads``).
    """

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
    scenario: str = PARAMETERS["scenario"][0]
    scenario_dir: InitVar[str | None] = None
    toml_loads: InitVar[object] = None

    def __post_init__(self, scenario_dir, toml_loads):
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name),
                                                    PARAMETERS[f.name][2]))
        object.__setattr__(self, "_scenario_dir", scenario_dir)
        object.__setattr__(self, "_toml_loads", toml_loads)
        # resolve once, so a bad scenario fails here with its own message
        object.__setattr__(self, "resolved_scenario",
                           load_scenario(self.scenario, scenario_dir, toml_loads))

    @classmethod
    def from_mapping(cls, values, scenario_dir=None, toml_loads=None):
        """Build from a mapping of parameter names, rejecting unknown keys; shipped
        scenario names are looked up in ``scenario_dir`` (see the class docstring)."""
        return cls(scenario_dir=scenario_dir, toml_loads=toml_loads).with_values(**dict(values))

    def with_values(self, **values):
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise PlantParameterError(
                f"unknown plant parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(PARAMETERS)}")
        return replace(self, scenario_dir=self._scenario_dir, toml_loads=self._toml_loads,
                       **values)
