"""Pure-Python core of the table-plus-virtual-human plant (no numpy, no FMI).

Shipped inside TableHumanPlant.fmu under a unique name: it imports nothing
outside itself and the standard library, and only through relative imports.

The names below are imported from their modules when first asked for (a module
``__getattr__``, PEP 562): ``import plant_fmu.core.table`` to check parameter values
runs this file, and must not import the whole plant with it.
"""

import importlib

_HOMES = {  # public name -> the module of this package that defines it
    "PlantInputError": "errors", "PlantParameterError": "errors",
    "PlantStateError": "errors", "ScenarioError": "errors",
    "PARAMETERS": "table", "PlantParams": "params",
    "OUTPUT_UNITS": "plant", "PlantOutputs": "plant", "TableHumanPlant": "plant",
    "SplitMix64": "rng",
    "Scenario": "scenario", "load_scenario": "scenario", "shipped_scenarios": "scenario_text",
}

__all__ = sorted(_HOMES)


def __getattr__(name):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value  # found once
    return value


def __dir__():
    return sorted({*globals(), *_HOMES})
