"""The cores' parameter rules applied before a run, so a bad value is one clean error.

The shipped FMUs check their parameters themselves (the cores' ``ControllerParams`` and
``PlantParams``, by the rules of their ``table`` modules), but only once they are
instantiated: the refusal then arrives as three
FMU log lines and an ``fmi2Discard`` from the first ``fmi2DoStep``. Checking the bound
values against the same rules after the pre-flight check, before any FMU is instantiated,
gives one :class:`ConfigError` (exit code 2) with the core's own message. The rules are
applied by the tables' ``validated``, which builds no parameter object (and so imports no
``dataclasses``).

Only components whose FMU is one of ours (by model identifier) are checked: a third-party
FMU may use the same variable names with other meanings.

:func:`read_scenario` is the run's one reader of a scenario value: the configuration (its
duration), this check and the run's id read a name or a text once per process.
"""

import functools
import os

from controller_fmu.core import table as controller_table
from plant_fmu.core import table as plant_table

from . import startup_cache
from .errors import translate_core_errors

# model identifier -> the core's table module (its PARAMETERS and validated)
OUR_FMUS = {
    "HapticController": controller_table,
    "TableHumanPlant": plant_table,
    "TableHumanPlantNative": plant_table,
}


@translate_core_errors
def check_core_parameters(models, start_values):
    """Validate each of our FMUs' bound parameter values with its core's rules.

    ``models``: {component: FMUModel}; ``start_values``: {component: {variable: value}}
    (the pre-flight report's typed values). Raises the core's error as a ConfigError.
    """
    for name, model in models.items():
        table = OUR_FMUS.get(getattr(model, "model_identifier", None))
        if table is None:
            continue
        values = {k: v for k, v in (start_values.get(name) or {}).items()
                  if k in table.PARAMETERS}
        if table is plant_table:  # its scenario read as the configuration read it
            table.validated(values, read=read_scenario)
        else:
            table.validated(values)


def read_scenario(scenario):
    """(name, description, waypoints, duration) of a scenario value
    (``plant_fmu.core.scenario_text.read_scenario``, its TOML parsed once per text:
    ``startup_cache.toml_loads``); a name or a text is read once per process (a batch
    host configures the same scenarios over and over), a file path every time."""
    if isinstance(scenario, str) and not os.path.isfile(scenario):
        return _text_scenario(scenario)
    from plant_fmu.core.scenario_text import read_scenario as read

    return read(scenario, toml_loads=startup_cache.toml_loads)


@functools.lru_cache(maxsize=256)
def _text_scenario(scenario):
    from plant_fmu.core.scenario_text import read_scenario as read

    return read(scenario, toml_loads=startup_cache.toml_loads)  # a tuple: shared
