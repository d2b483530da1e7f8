"""Parameters of the planar controller: the 1D controller's, plus the strategy's.

Every 1D parameter keeps its name, unit, default and check; it sets each 1D
controller the planar one runs (the axial channel always, and the lateral or
yaw channel as the strategy says). The planar parameters choose the strategy and
give the table's dimensions (the robot's model of it), the caster's damping, the
classifier's scales, the blend's shares and the partner's gains.
"""

from dataclasses import dataclass, fields, replace

from ..errors import ControllerParameterError
from ..params import ControllerParams
from ..table import PARAMETERS as PARAMETERS_1D
from ..table import check as _check_1d
from .wrench import hand_still_lever

STRATEGIES = ("per-axis", "caster", "classifier", "blend", "partner")
PARAMETERS = {
    "strategy": ("per-axis", "", "choice",
                 "planar strategy: per-axis, caster, classifier, blend or partner"),
    **PARAMETERS_1D,
    "L": (2.0, "m", "pos", "table length between the grasps (the robot's model)"),
    "W": (1.0, "m", "pos", "table width (the robot's model of the yaw inertia)"),
    "B_lat": (150.0, "N.s/m", "nonneg", "caster: lateral damping at the robot's grasp"),
    "b_yaw": (0.0, "N.m.s/rad", "nonneg", "caster: yaw damping about the robot's grasp"),
    "F_cls": (10.0, "N", "pos", "classifier: lateral human force that is full evidence"),
    "tau_cls": (2.0, "N.m", "pos", "classifier: human wrist torque that is full evidence"),
    "T_cls": (0.3, "s", "pos", "classifier: time constant of the decision"),
    "b0_lat": (0.0, "N.s/m", "real",
               "per-axis, blend: nominal damping (2.35) of the 1D controller across the table"),
    "k_mirror": (1.0, "1", "nonneg", "blend: share of the human's lateral force the robot "
                 "adds in 'translate' (1: equal shares)"),
    "k_wrist": (1.0, "1", "nonneg", "blend: share of the human's wrist torque the robot adds "
                "about the human's grasp (1: equal shares)"),
    "b_rot": (20.0, "N.m.s/rad", "nonneg", "blend: yaw damping in 'translate' (the thesis's "
              "b0 at the half-length lever, b0 (L/2)^2)"),
    "rho_partner": (5.0, "1/m2", "nonneg", "partner: lateral force per unit of wrist torque "
                    "and length, rho L tau_h (the human's arm-to-wrist stiffness ratio, "
                    "Kp_h/Kp_th = 10 for the virtual human, lowered for the estimate's noise)"),
    "b_partner": (0.0, "N.m.s/rad", "nonneg", "partner: yaw damping of the robot's wrist"),
    "k_pair": (1.0, "1", "nonneg", "partner: share of the hand-still pair in the wrist term, a "
               "robot wrist torque -k_pair kappa F_w with kappa = L/2 - I_z/(M L/2) (1: the pair "
               "that turns the table about the human's grasp without pushing his hand)"),
    "k_pivot": (1.0, "1", "nonneg", "partner: share of the human's moment about the robot's "
                "grasp the robot's wrist adds when the table turns about that grasp"),
    "v_pivot": (0.02, "m/s", "pos", "partner: lateral grasp speed that halves the pivot "
                "evidence of a turn at h omega = v_pivot"),
    "R_omega": (2.5e-5, "rad2/s2", "pos", "partner: measurement noise variance of the yaw rate "
                "in the wrist-torque observer (as R_v (2.10) for the velocity)"),
    "R_w_tau": (3.0, "N2.m2", "pos", "partner: variance of the human wrist-torque random "
                "walk per step in its observer (R_w (2.8) is the arm force's)"),
    "moment_ifc": (False, "", "bool", "blend: the IFC (2.41)-(2.43) on the moment about the "
                   "centre too"),
}


def _check(name, value, rule):
    if rule == "choice":
        if value not in STRATEGIES:
            raise ControllerParameterError(
                f"controller parameter 'strategy' must be one of {', '.join(STRATEGIES)}, "
                f"got {value!r}")
        return value
    return _check_1d(name, value, rule)


@dataclass(frozen=True)
class PlanarControllerParams:
    """Validated, immutable planar controller definition (see ``PARAMETERS``)."""

    strategy: str = PARAMETERS["strategy"][0]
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
    ifc_reset: bool = PARAMETERS["ifc_reset"][0]
    K_RRG_low: float = PARAMETERS["K_RRG_low"][0]
    K_RRG_high: float = PARAMETERS["K_RRG_high"][0]
    v_scale: float = PARAMETERS["v_scale"][0]
    dF_scale: float = PARAMETERS["dF_scale"][0]
    tau_dF: float = PARAMETERS["tau_dF"][0]
    kp_ifc: float = PARAMETERS["kp_ifc"][0]
    ki_ifc: float = PARAMETERS["ki_ifc"][0]
    F_max: float = PARAMETERS["F_max"][0]
    dF_max: float = PARAMETERS["dF_max"][0]
    b_min: float = PARAMETERS["b_min"][0]
    b_max: float = PARAMETERS["b_max"][0]
    L: float = PARAMETERS["L"][0]
    W: float = PARAMETERS["W"][0]
    B_lat: float = PARAMETERS["B_lat"][0]
    b_yaw: float = PARAMETERS["b_yaw"][0]
    F_cls: float = PARAMETERS["F_cls"][0]
    tau_cls: float = PARAMETERS["tau_cls"][0]
    T_cls: float = PARAMETERS["T_cls"][0]
    b0_lat: float = PARAMETERS["b0_lat"][0]
    k_mirror: float = PARAMETERS["k_mirror"][0]
    k_wrist: float = PARAMETERS["k_wrist"][0]
    b_rot: float = PARAMETERS["b_rot"][0]
    rho_partner: float = PARAMETERS["rho_partner"][0]
    b_partner: float = PARAMETERS["b_partner"][0]
    k_pair: float = PARAMETERS["k_pair"][0]
    k_pivot: float = PARAMETERS["k_pivot"][0]
    v_pivot: float = PARAMETERS["v_pivot"][0]
    R_omega: float = PARAMETERS["R_omega"][0]
    R_w_tau: float = PARAMETERS["R_w_tau"][0]
    moment_ifc: bool = PARAMETERS["moment_ifc"][0]

    def __post_init__(self):
        missing = sorted(set(PARAMETERS) - {f.name for f in fields(self)})
        if missing:  # a 1D parameter added without its planar field
            raise ControllerParameterError(f"planar controller lacks fields {missing}")
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name),
                                                    PARAMETERS[f.name][2]))
        if self.L - self.pair_lever() <= 0.0:
            raise ControllerParameterError(
                f"controller parameter 'k_pair' = {self.k_pair!r} makes the pair's lever about "
                f"the human's grasp, L - k_pair kappa, non-positive for this table "
                f"(L = {self.L:g} m, W = {self.W:g} m); use a smaller k_pair")
        # the 1D definition every channel starts from (checks b0, K_RRG bounds too)
        object.__setattr__(self, "axial", ControllerParams(
            **{name: getattr(self, name) for name in PARAMETERS_1D}))

    def pair_lever(self):
        """k_pair kappa: the partner's wrist torque per unit of its wrist-term force."""
        half = 0.5 * self.L
        return self.k_pair * hand_still_lever(self.M, self.M * (self.L ** 2 + self.W ** 2) / 12.0,
                                              half)

    @classmethod
    def from_mapping(cls, values):
        """Build from a mapping of parameter names, rejecting unknown keys."""
        return cls().with_values(**dict(values))

    def with_values(self, **values):
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise ControllerParameterError(
                f"unknown planar controller parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(PARAMETERS)}")
        return replace(self, **values)
