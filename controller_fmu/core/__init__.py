"""Pure-Python control core of the haptic controller (no numpy, no FMI).

This package is shipped inside HapticController.fmu under a unique name, so it
must import nothing outside itself and the standard library, and only through
relative imports.

The names below are imported from their modules when first asked for (a module
``__getattr__``, PEP 562): ``import controller_fmu.core.table`` to check parameter
values runs this file, and must not import the whole controller with it.
"""

import importlib

_HOMES = {  # public name -> the module of this package that defines it
    "OUTPUT_UNITS": "controller", "ControllerOutput": "controller",
    "HapticController": "controller",
    "ControllerInputError": "errors", "ControllerParameterError": "errors",
    "ControllerStateError": "errors",
    "RULES": "fuzzy", "IntentionEstimator": "fuzzy", "memberships": "fuzzy",
    "robot_reaction_gain": "fuzzy",
    "KalmanObserver": "observer", "discrete_model": "observer",
    "steady_state_gain": "observer",
    "PARAMETERS": "table", "ControllerParams": "params",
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
