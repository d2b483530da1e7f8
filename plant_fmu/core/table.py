"""Plant parameters (the table, the virtual human, the sensors and the actuator): their
defaults, units and reasons, and the rules a value obeys.

Every default lives in ``PARAMETERS`` with its unit and description;
``docs/parameters.md`` gives the reasons. All noise levels and delays can be set
to zero.

``validated`` applies the rules to a mapping, the scenario's included, without building
a ``PlantParams`` (``params.py``, which applies the same rules): a caller that only
checks values, such as the orchestrator before it instantiates an FMU, imports no
``dataclasses``.
"""

import math

from .errors import PlantParameterError
from .scenario_text import read_scenario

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


def check(name, value, rule):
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


def refuse_unknown(values):
    """Raise PlantParameterError if ``values`` names a parameter not in the table."""
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise PlantParameterError(
            f"unknown plant parameter(s) {', '.join(map(repr, unknown))}; "
            f"known: {', '.join(PARAMETERS)}")


def checked(values):
    """Every parameter, ``values`` over the defaults, each checked by its rule in the
    table's order (the scenario only as a string): {name: value}."""
    return {name: check(name, values.get(name, default), rule)
            for name, (default, _, rule, _) in PARAMETERS.items()}


def validated(values, scenario_dir=None, toml_loads=None, read=None):
    """``checked(values)`` after refusing unknown names, with its scenario read and checked
    as ``PlantParams`` resolves it (``scenario_text.read_scenario``; ``scenario_dir`` and
    ``toml_loads`` as there; ``read``: what reads the scenario value instead, called with
    it alone, for a caller that keeps what it read). Raises PlantParameterError or
    ScenarioError naming the first bad value."""
    refuse_unknown(values)
    out = checked(values)
    if read is None:
        read_scenario(out["scenario"], scenario_dir, toml_loads)
    else:
        read(out["scenario"])
    return out

