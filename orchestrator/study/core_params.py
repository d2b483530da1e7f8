"""The cores' parameter rules applied before a run, so a bad value is one clean error.

The shipped FMUs check their parameters themselves (the cores' ``ControllerParams`` and
``PlantParams``), but only once they are instantiated: the refusal then arrives as three
FMU log lines and an ``fmi2Discard`` from the first ``fmi2DoStep``. Checking the bound
values against the same rules after the pre-flight check, before any FMU is instantiated,
gives one :class:`ConfigError` (exit code 2) with the core's own message.

Only components whose FMU is one of ours (by model identifier) are checked: a third-party
FMU may use the same variable names with other meanings.
"""

from controller_fmu.core.params import PARAMETERS as CONTROLLER_TABLE
from controller_fmu.core.params import ControllerParams
from plant_fmu.core.params import PARAMETERS as PLANT_TABLE
from plant_fmu.core.params import PlantParams

from . import startup_cache
from .errors import translate_core_errors

# model identifier -> (the core's parameter table, the class that validates a mapping)
OUR_FMUS = {
    "HapticController": (CONTROLLER_TABLE, ControllerParams),
    "TableHumanPlant": (PLANT_TABLE, PlantParams),
    "TableHumanPlantNative": (PLANT_TABLE, PlantParams),
}


@translate_core_errors
def check_core_parameters(models, start_values):
    """Validate each of our FMUs' bound parameter values with its core's rules.

    ``models``: {component: FMUModel}; ``start_values``: {component: {variable: value}}
    (the pre-flight report's typed values). Raises the core's error as a ConfigError.
    """
    for name, model in models.items():
        known = OUR_FMUS.get(getattr(model, "model_identifier", None))
        if known is None:
            continue
        table, params_class = known
        values = {k: v for k, v in (start_values.get(name) or {}).items() if k in table}
        if params_class is PlantParams:  # its scenario's TOML parsed once per text
            params_class.from_mapping(values, toml_loads=startup_cache.toml_loads)
        else:
            params_class.from_mapping(values)
