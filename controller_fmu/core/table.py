"""Controller parameters: the table of defaults, units and reasons, and the rules a value obeys.

Every default lives in ``PARAMETERS`` below, with its unit and a one-line
description; ``docs/parameters.md`` gives the reasoning and the figures behind
each. The FMU shell registers one FMI parameter per entry, so names, units and
descriptions are the same in Python, in the modelDescription.xml and in the docs.

``validated`` applies the rules to a mapping without building a ``ControllerParams``
(``params.py``, which applies the same rules): a caller that only checks values, such
as the orchestrator before it instantiates an FMU, imports no ``dataclasses``.
"""

import math

from .errors import ControllerParameterError

# name: (default, unit, rule, description)
# rule: "pos" > 0, "nonneg" >= 0, "real" any finite number, "bool" a Boolean,
# "period" in [MIN_TS, MAX_TS].
MIN_TS = 1e-4  # s; a faster controller is no haptic controller, and its observer gain
MAX_TS = 1.0  # s;  iteration and per-step sub-sampling in the FMU grow as 1/Ts
PARAMETERS = {
    "Ts": (0.01, "s", "period", "sampling period of the discrete controller"),
    "M": (44.0, "kg", "pos", "table mass used by the observer and predictor model"),
    "R_v": (2.5e-5, "m2/s2", "pos", "measurement noise variance of the velocity (2.10)"),
    "R_w": (1.0, "N2", "pos", "variance of the human-force random walk per step (2.8)"),
    "W_x": (0.0, "m/N", "real", "effect of the state noise on the position, W_d[0] (2.11)"),
    "W_v": (0.0, "m/(s.N)", "real", "effect of the state noise on the velocity, W_d[1] (2.11)"),
    "Kp": (1200.0, "N.s/m", "nonneg", "proportional gain of the impedance law (2.32)"),
    "Ki": (0.0, "N/m", "nonneg", "integral gain of the impedance law (2.32)"),
    "b0": (-20.0, "N.s/m", "real", "nominal damping of the impedance law (2.35)"),
    "variable_impedance": (False, "", "bool", "VIC: vary the damping with the intention (2.35)"),
    "internal_force_control": (False, "", "bool", "add the internal force controller (2.45)"),
    "K_RRG_low": (5.0, "N.s/m", "nonneg", "robot reaction gain when the robot agrees (Table 2.2)"),
    "K_RRG_high": (40.0, "N.s/m", "nonneg", "robot reaction gain when it disagrees (Table 2.2)"),
    "v_scale": (0.2, "m/s", "pos", "velocity at which 'positive'/'negative' are fully true"),
    "dF_scale": (90.0, "N/s", "pos", "force rate at which 'positive'/'negative' are fully true"),
    "tau_dF": (0.06, "s", "nonneg", "time constant of the low-pass filter on dF_h_est"),
    "kp_ifc": (1.6, "1", "nonneg", "proportional gain of the internal force controller (2.42)"),
    "ki_ifc": (1.7, "1/s", "nonneg", "integral gain of the internal force controller (2.42)"),
    "ifc_reset": (True, "", "bool", "restart the IFC integral when a conflict ends (2.42)"),
    "F_max": (150.0, "N", "pos", "saturation of the force command"),
    "dF_max": (2000.0, "N/s", "pos", "rate limit of the force command"),
    "b_min": (-80.0, "N.s/m", "real", "lower bound of the variable damping"),
    "b_max": (80.0, "N.s/m", "real", "upper bound of the variable damping"),
}


def check(name, value, rule):
    if rule == "bool":
        if not isinstance(value, bool):
            raise ControllerParameterError(
                f"controller parameter {name!r} must be a Boolean (true/false), "
                f"got {value!r} of type {type(value).__name__}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ControllerParameterError(
            f"controller parameter {name!r} must be a real number, "
            f"got {value!r} of type {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ControllerParameterError(
            f"controller parameter {name!r} must be finite, got {value!r}; "
            f"give a finite number (unit {PARAMETERS[name][1] or '1'})")
    if rule == "pos" and value <= 0.0:
        raise ControllerParameterError(
            f"controller parameter {name!r} must be > 0, got {value!r}")
    if rule == "period" and not MIN_TS <= value <= MAX_TS:
        raise ControllerParameterError(
            f"controller parameter {name!r} must be in [{MIN_TS:g}, {MAX_TS:g}] s, "
            f"got {value!r}")
    if rule == "nonneg" and value < 0.0:
        raise ControllerParameterError(
            f"controller parameter {name!r} must be >= 0, got {value!r}")
    return value


def refuse_unknown(values):
    """Raise ControllerParameterError if ``values`` names a parameter not in the table."""
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise ControllerParameterError(
            f"unknown controller parameter(s) {', '.join(map(repr, unknown))}; "
            f"known: {', '.join(PARAMETERS)}")


def validated(values):
    """Every parameter, ``values`` over the defaults, each checked by its rule in the table's
    order, then the bounds between them: {name: value}. Raises ControllerParameterError
    naming the first value that breaks a rule (an unknown name first)."""
    refuse_unknown(values)
    out = {name: check(name, values.get(name, default), rule)
           for name, (default, _, rule, _) in PARAMETERS.items()}
    if not out["b_min"] <= out["b0"] <= out["b_max"]:
        raise ControllerParameterError(
            f"controller damping bounds must satisfy b_min <= b0 <= b_max, got "
            f"b_min={out['b_min']}, b0={out['b0']}, b_max={out['b_max']}; widen the bounds")
    if out["K_RRG_low"] > out["K_RRG_high"]:
        raise ControllerParameterError(
            f"K_RRG_low ({out['K_RRG_low']}) must not exceed K_RRG_high ({out['K_RRG_high']}): "
            "the robot reacts harder when it disagrees (Table 2.2)")
    return out
