"""Controller parameters: one frozen, validated definition with units and reasons.

The table (``PARAMETERS``: default, unit, rule, description) and its rules live in
``table.py``; ``ControllerParams`` holds one validated set of values.
"""

from dataclasses import dataclass, fields, replace

from .table import MAX_TS, MIN_TS, PARAMETERS, refuse_unknown, validated

__all__ = ["MAX_TS", "MIN_TS", "PARAMETERS", "ControllerParams"]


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
        checked = validated({f.name: getattr(self, f.name) for f in fields(self)})
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, values):
        """Build from a mapping of parameter names, rejecting unknown keys."""
        return cls().with_values(**dict(values))

    def with_values(self, **values):
        """A copy with some parameters changed (validated like the constructor)."""
        refuse_unknown(values)
        return replace(self, **values)
