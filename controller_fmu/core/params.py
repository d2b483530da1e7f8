"""Controller parameters: one frozen, validated definition with units and reasons.

Every default lives in ``PARAMETERS`` below, with its unit and a one-line
description; ``docs/parameters.md`` gives the reasoning and the figures behind
each. The FMU shell registers one FMI parameter per entry, so names, units and
descriptions are the same in Python, in the modelDescription.xml and in the docs.
"""

import math
from dataclasses import dataclass, fields, replace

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


def _check(name, value, rule):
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


@dataclass(frozen=True)
class ControllerParams:
    """Validated, immutable controller definition (see ``PARAMETERS`` for units)."""

    Ts: float = PARAMETERS["Ts"][0]
    M: float = PARAMETERS["M"][0]
    R_v: float = PARAMETERS["R_v"][0]
    R_w: float = PARAMETERS["R_w"][0]
    W_x: float = PARAMETERS["W_x"][0]
    W_v: float = PARAMETERS["W_v"][0]
    Kp: float = PARAMETERS["Kp"][0]
    Ki: float = PARAMETERS["Ki"][0]
    b0: float = PARAMETERS["b0"][0]
    variable_impedance: bool = PARAMETERS["variable_impedance"][0]
    internal_force_control: bool = PARAMETERS["internal_force_control"][0]
    K_RRG_low: float = PARAMETERS["K_RRG_low"][0]
    K_RRG_high: float = PARAMETERS["K_RRG_high"][0]
    v_scale: float = PARAMETERS["v_scale"][0]
    dF_scale: float = PARAMETERS["dF_scale"][0]
    tau_dF: float = PARAMETERS["tau_dF"][0]
    kp_ifc: float = PARAMETERS["kp_ifc"][0]
    ki_ifc: float = PARAMETERS["ki_ifc"][0]
    ifc_reset: bool = PARAMETERS["ifc_reset"][0]
    F_max: float = PARAMETERS["F_max"][0]
    dF_max: float = PARAMETERS["dF_max"][0]
    b_min: float = PARAMETERS["b_min"][0]
    b_max: float = PARAMETERS["b_max"][0]

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name),
                                                    PARAMETERS[f.name][2]))
        if not self.b_min <= self.b0 <= self.b_max:
            raise ControllerParameterError(
                f"controller damping bounds must satisfy b_min <= b0 <= b_max, got "
                f"b_min={self.b_min}, b0={self.b0}, b_max={self.b_max}; widen the bounds")
        if self.K_RRG_low > self.K_RRG_high:
            raise ControllerParameterError(
                f"K_RRG_low ({self.K_RRG_low}) must not exceed K_RRG_high ({self.K_RRG_high}): "
                "the robot reacts harder when it disagrees (Table 2.2)")

    @classmethod
    def from_mapping(cls, values):
        """Build from a mapping of parameter names, rejecting unknown keys."""
        return cls().with_values(**dict(values))

    def with_values(self, **values):
        """A copy with some parameters changed (validated like the constructor)."""
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise ControllerParameterError(
                f"unknown controller parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(PARAMETERS)}")
        return replace(self, **values)
