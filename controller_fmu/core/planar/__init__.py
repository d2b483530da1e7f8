"""The planar controller: the 1D haptic controller per channel, and five strategies.

per-axis, caster, classifier, blend and partner (``STRATEGIES``; docs/planar.md).

A sub-package of the 1D core: it runs ``HapticController`` by relative import and
ships inside HapticController2D.fmu with it.
"""

from .controller import INPUTS, OUTPUT_UNITS, PlanarController, PlanarControllerOutput
from .params import PARAMETERS, STRATEGIES, PlanarControllerParams

__all__ = ["INPUTS", "OUTPUT_UNITS", "PARAMETERS", "STRATEGIES", "PlanarController",
           "PlanarControllerOutput", "PlanarControllerParams"]
