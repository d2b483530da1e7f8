"""Plant parameters: one frozen, validated definition with units and reasons.

The table (``PARAMETERS``: default, unit, rule, description) and its rules live in
``table.py``; ``PlantParams`` holds one validated set of values and its resolved scenario.
"""

from dataclasses import InitVar, dataclass, fields, replace

from .scenario import load_scenario
from .table import MAX_DELAY, MAX_SEED, PARAMETERS, checked, refuse_unknown

__all__ = ["MAX_DELAY", "MAX_SEED", "PARAMETERS", "PlantParams"]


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
        for name, value in checked({f.name: getattr(self, f.name) for f in fields(self)}).items():
            object.__setattr__(self, name, value)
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
        refuse_unknown(values)
        return replace(self, scenario_dir=self._scenario_dir, toml_loads=self._toml_loads,
                       **values)
