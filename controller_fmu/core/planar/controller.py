"""The planar haptic controller: five answers to the translate-or-rotate ambiguity.

The robot measures, in its own frame (e along the table, n across it) at its grasp,
the grasp velocity (v_e, v_n), the yaw rate omega and its wrist force/torque
(F_e, F_n, tau); it knows its heading theta. Each sample it commands a force along
e and n (and a torque), sent in the world frame:

    F_r = F_r,e e + F_r,n n,   e = (cos theta, sin theta), n = (-sin theta, cos theta).

Along e every strategy runs the 1D controller of the thesis (``HapticController``:
observer (2.22), predictor (2.23), fuzzy VIC (Tables 2.1-2.2, (2.35)), IFC (2.45))
on (v_e, F_e). Across the table they differ:

- ``per-axis``: a second 1D controller on (v_n, F_n) with the effective mass across
  the table at the grasp, m_n = 1 / (1/M + (L/2)^2/I_z), and the nominal damping
  b0_lat (0: the rotation about the human's grasp, which the lateral damping at the
  far end drives, is damped by the human's wrist alone).
- ``caster``: a virtual nonholonomic constraint at the robot's grasp (after Arai,
  Takubo et al.): F_r,n = -B_lat v_n and tau_r = -b_yaw omega, so the grasp rolls
  along e and turns freely about itself like a caster; a lateral push at the
  human's end rotates the table about the robot.
- ``classifier``: two 1D controllers, one per motion primitive, each with the
  thesis's observer, VIC and IFC: *translation* on the centre's lateral motion
  (v_c,n = v_n - (L/2) omega, mass M, force F_n) and *rotation* about the centre,
  written at the robot's grasp (v_s = (L/2) omega, force F_s = F_n + tau/(L/2),
  mass I_z/(L/2)^2). Their observers give the human's lateral force F_h,n and the
  human's moment about the centre over L/2, F_h,s; together they give the human's
  wrist torque, tau_h = (L/2)(F_h,s + F_h,n) (the moment of F_h about the centre is
  -(L/2) F_h,n). A push that turns the table one way with a wrist torque the same
  way means "rotate"; a wrist torque against the turn the push makes means
  "translate, keep the heading":

      z = sign(-F_h,n) tau_h / tau_cls,   p_raw = (1 + clip(z, -1, 1)) / 2,
      p_rot += (Ts/T_cls) w (p_raw - p_rot),  w = min(1, |F_h,n|/F_cls + |tau_h|/tau_cls),

  and F_r,n = (1 - p_rot) F_translation + p_rot F_rotation. The estimators run in
  every strategy (their decision is an output), only the classifier acts on it.
- ``blend``: the classifier's degree p_rot blends two modes of the robot's lateral
  force, and the robot shares the human's wrist torque about the human's grasp:

      F_r,n = (1 - p_rot) k_mirror F_h,n + p_rot F_per-axis + k_wrist tau_h / L

  'translate' mirrors the human's lateral force (the two ends push the same way and
  their moments about the centre cancel), 'rotate' is the per-axis controller (it
  reads the motion of its grasp as a push to amplify), and a lateral force tau_h / L
  at the robot's grasp is a moment tau_h about the human's; 'translate' also damps the
  yaw, tau_r = -(1 - p_rot) b_rot omega (the heading is to be kept). With ``moment_ifc`` the
  IFC (2.41)-(2.43) also acts on the moment about the centre (``wrench``).
- ``partner``: the robot's end does what a second carrier's would, from the intent the
  human's wrench shows. The table is rigid, so both ends move alike along e, and across it
  the robot's end is displaced by the human's displacement plus L times the turn. A human
  whose arm is a PD of stiffness K_h and whose wrist one of K_th (the same time constant)
  pushes F_h,n = K_h dn_h and twists tau_h = K_th dtheta; a partner at the robot's end
  with the same arm would push K_h (dn_h + L dtheta):

      F_r,e = F_h,e (the axial observer's estimate),   F_r,n = F_h,n + rho L tau_h,

  rho the arm-to-wrist stiffness ratio K_h/K_th (10 1/m^2 for the virtual human). F_h,n is
  the translation observer's; tau_h, which rho L amplifies, is the thesis's observer on the
  angular momentum about the human's grasp, which F_h,n does not drive, with a wrist's
  random walk R_w_tau (``observer.WristObserver``), not the two primitives' difference.
  The robot's wrist acts too. The wrist term's moment about the human's grasp,
  rho L^2 tau_h, is given as the pair (F_w, -kappa F_w), F_w = rho L^2 tau_h / (L - kappa),
  kappa = k_pair (h - I_z/(M h)) (``wrench.hand_still_lever``): with k_pair = 1 it turns the
  table about the human's grasp without accelerating it, so his arm does not answer the
  estimate's noise.
  And in a turn about the robot's own grasp, where its force can do no work, its wrist adds
  k_pivot times the human's moment about that grasp, -L F_h,n:

      F_r,n = F_h,n + F_w,
      tau_r = -b_partner omega - kappa F_w - g k_pivot L mean(F_h,n),
      g = (h mean(omega))^2 / ((h mean(omega))^2 + mean(v_n)^2 + v_pivot^2),

  mean() a first-order low-pass of time constant T_cls, g the evidence that the
  instantaneous centre of rotation is on the normal through the robot's grasp.
"""

import math
from typing import NamedTuple

from ..controller import MAX_ABS_FORCE, MAX_ABS_VELOCITY, HapticController
from ..errors import ControllerInputError, ControllerStateError
from .observer import WristObserver
from .params import PlanarControllerParams
from .wrench import centre_moment, lateral_effective_mass, robot_internal_part


class PlanarControllerOutput(NamedTuple):
    F_r_x: float
    F_r_y: float
    tau_r: float
    F_r_e_cmd: float
    F_r_n_cmd: float
    F_h_e_est: float
    F_h_n_est: float
    tau_h_est: float
    p_rot: float
    T_int_est: float
    T_ifc: float
    K_HIG: float
    b: float
    F_int_est: float
    F_ifc: float


OUTPUT_UNITS = {"F_r_x": "N", "F_r_y": "N", "tau_r": "N.m", "F_r_e_cmd": "N", "F_r_n_cmd": "N",
                "F_h_e_est": "N", "F_h_n_est": "N", "tau_h_est": "N.m", "p_rot": "1",
                "T_int_est": "N.m", "T_ifc": "N.m",
                "K_HIG": "1", "b": "N.s/m", "F_int_est": "N", "F_ifc": "N"}
INPUTS = ("theta_meas", "vr_e_meas", "vr_n_meas", "omega_meas", "F_r_e_meas", "F_r_n_meas",
          "tau_r_meas")
MAX_ABS_ANGLE = 1e4  # rad
MAX_ABS_RATE = 1e3  # rad/s
_STATE_KEYS = ("axial", "lateral", "translation", "rotation", "wrist", "pivot", "p_rot",
               "T_int_prev", "T_ifc_integral", "last")
_isfinite = math.isfinite
_cos, _sin = math.cos, math.sin


def _clip(value, limit):
    return -limit if value < -limit else (limit if value > limit else value)


class PlanarController:
    """Discrete planar controller with period ``params.Ts`` (see the module docstring)."""

    def __init__(self, params=None):
        self.params = p = params if params is not None else PlanarControllerParams()
        self.half = 0.5 * p.L
        self.axial = HapticController(p.axial)
        I_z = p.M * (p.L * p.L + p.W * p.W) / 12.0
        # per-axis (and blend's 'rotate'): the 1D controller across, at the grasp's
        # effective mass (the inverse of its lateral mobility)
        self.m_lat = lateral_effective_mass(p.M, I_z, self.half)
        self.lateral = HapticController(p.axial.with_values(M=self.m_lat, b0=p.b0_lat))
        self.translation = HapticController(p.axial)
        # the rotation observer at m_rot sees R_v (M/m_rot)^2: in momentum and force units it is
        # then the translation observer's filter, so the wrist torque, a difference of their
        # two estimates, is the true torque through one filter, not a difference of two lags
        m_rot = I_z / (self.half * self.half)
        self.rotation = HapticController(
            p.axial.with_values(M=m_rot, R_v=p.R_v * (p.M / m_rot) ** 2))
        # the partner's wrist torque: the thesis's observer on the angular momentum about the
        # human's grasp (which the human's lateral force does not drive), a wrist's random walk
        self.wrist = WristObserver(p.M, I_z, self.half, p.Ts, p.R_v, p.R_omega, p.R_w_tau)
        self.rate_cls = min(1.0, p.Ts / p.T_cls)
        self.kappa = p.pair_lever()  # the partner's pair: k_pair times the hand-still lever
        self.reset()

    def reset(self):
        for c in (self.axial, self.lateral, self.translation, self.rotation, self.wrist):
            c.reset()
        self.p_rot = 0.5  # no evidence yet
        self.pivot = [0.0, 0.0, 0.0]  # the partner's low-passed v_n, omega and F_h,n
        self.T_int_prev = self.T_ifc_integral = 0.0
        a = self.axial.last
        self.last = PlanarControllerOutput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.p_rot,
                                           0.0, 0.0, a.K_HIG, a.b, a.F_int_est, a.F_ifc)

    def _check_inputs(self, values):
        limits = (MAX_ABS_ANGLE, MAX_ABS_VELOCITY, MAX_ABS_VELOCITY, MAX_ABS_RATE,
                  MAX_ABS_FORCE, MAX_ABS_FORCE, MAX_ABS_FORCE)
        for name, value, limit in zip(INPUTS, values, limits, strict=True):
            if not (_isfinite(value) and abs(value) <= limit):
                raise ControllerInputError(
                    f"controller input {name} must be finite and within +-{limit:g}, got "
                    f"{value!r}; check the sensor connection and its units")

    def step(self, theta, v_e, v_n, omega, F_e, F_n, tau):
        """One sample with the heading, the measured grasp twist and the wrist wrench."""
        self._check_inputs((theta, v_e, v_n, omega, F_e, F_n, tau))
        p = self.params
        half = self.half
        a = self.axial.step(v_e, F_e)  # the thesis's controller along the table
        # the two primitives' observers, VIC and IFC (their commands act in the classifier
        # only; their estimates are the evidence of the classifier and the blend); across
        # the turning table d(v . n)/dt = a . n - omega v . e: the frame's
        # transport acceleration enters each lateral channel as a known force
        tr = self.translation.step(v_n - half * omega, F_n - p.M * omega * v_e)
        ro = self.rotation.step(half * omega, F_n + tau / half)
        F_h_n = tr.F_h_est
        tau_h = half * (ro.F_h_est + F_h_n)
        turn = -F_h_n if abs(F_h_n) > 1e-3 * p.F_cls else tau_h
        z = (1.0 if turn > 0.0 else -1.0 if turn < 0.0 else 0.0) * tau_h / p.tau_cls
        p_raw = 0.5 * (1.0 + _clip(z, 1.0))
        weight = min(1.0, abs(F_h_n) / p.F_cls + abs(tau_h) / p.tau_cls)
        self.p_rot += self.rate_cls * weight * (p_raw - self.p_rot)

        tau_cmd = T_int = T_ifc = 0.0
        if p.strategy == "per-axis":
            F_n_cmd = self.lateral.step(v_n, F_n - self.m_lat * omega * v_e).F_r_cmd
        elif p.strategy == "blend":
            F_rot = self.lateral.step(v_n, F_n - self.m_lat * omega * v_e).F_r_cmd
            F_n_cmd = ((1.0 - self.p_rot) * p.k_mirror * F_h_n + self.p_rot * F_rot
                       + p.k_wrist * tau_h / p.L)
            if p.moment_ifc:  # (2.41) on the moments about the centre, then (2.42)-(2.43)
                T_h = centre_moment(F_h_n, tau_h, half, at_robot=False)
                T_int = robot_internal_part(T_h, centre_moment(F_n, tau, half, at_robot=True))
                if T_int != 0.0 or not p.ifc_reset:
                    self.T_ifc_integral += 0.5 * p.Ts * (T_int + self.T_int_prev)
                else:
                    self.T_ifc_integral = 0.0
                T_ifc = p.kp_ifc * T_int + p.ki_ifc * self.T_ifc_integral
                tau_cmd = _clip(T_ifc, p.F_max * half)
            F_n_cmd = _clip(F_n_cmd, p.F_max)
            # 'translate' holds the heading: yaw damping
            tau_cmd = _clip(tau_cmd - (1.0 - self.p_rot) * p.b_rot * omega, p.F_max * half)
        elif p.strategy == "partner":  # the robot's end as a second carrier's
            tau_h = self.wrist.update(v_e, v_n, omega, F_n, tau)
            # the wrist term's moment about the human's grasp, rho L^2 tau_h, as the pair
            # (F_w, -kappa F_w), whose moment about that grasp is (L - kappa) F_w
            F_w = p.rho_partner * p.L * p.L * tau_h / (p.L - self.kappa)
            F_n_cmd = _clip(F_h_n + F_w, p.F_max)
            tau_cmd = _clip(-p.b_partner * omega - self.kappa * F_w
                            - self._pivot_share(v_n, omega, F_h_n), p.F_max * half)
        elif p.strategy == "caster":
            F_n_cmd = _clip(-p.B_lat * v_n, p.F_max)
            tau_cmd = _clip(-p.b_yaw * omega, p.F_max * half)
        else:  # classifier
            F_n_cmd = (1.0 - self.p_rot) * tr.F_r_cmd + self.p_rot * ro.F_r_cmd
        # along the table the partner mirrors the human's force (the thesis's observer (2.22))
        F_e_cmd = _clip(a.F_h_est, p.F_max) if p.strategy == "partner" else a.F_r_cmd
        c, s = _cos(theta), _sin(theta)
        self.last = out = PlanarControllerOutput(
            F_e_cmd * c - F_n_cmd * s, F_e_cmd * s + F_n_cmd * c, tau_cmd, F_e_cmd, F_n_cmd,
            a.F_h_est, F_h_n, tau_h, self.p_rot, T_int, T_ifc, a.K_HIG, a.b, a.F_int_est,
            a.F_ifc)
        self.T_int_prev = T_int
        return out

    def _pivot_share(self, v_n, omega, F_h_n):
        """The partner's wrist share of a turn about the robot's grasp: k_pivot times the
        human's moment about that grasp, -L F_h,n (low-passed), weighted by the evidence g
        that the instantaneous centre of rotation is at the grasp (v_n small beside h omega)."""
        p, f, r = self.params, self.pivot, self.rate_cls
        f[0] += r * (v_n - f[0])
        f[1] += r * (omega - f[1])
        f[2] += r * (F_h_n - f[2])
        turn = (self.half * f[1]) ** 2
        g = turn / (turn + f[0] * f[0] + p.v_pivot * p.v_pivot)
        return g * p.k_pivot * p.L * f[2]

    def get_state(self):
        """The whole run state as plain JSON-serialisable values."""
        return {"axial": self.axial.get_state(), "lateral": self.lateral.get_state(),
                "translation": self.translation.get_state(),
                "rotation": self.rotation.get_state(), "wrist": self.wrist.get_state(),
                "pivot": list(self.pivot), "p_rot": self.p_rot,
                "T_int_prev": self.T_int_prev, "T_ifc_integral": self.T_ifc_integral,
                "last": list(self.last)}

    def set_state(self, state):
        if not isinstance(state, dict) or set(state) != set(_STATE_KEYS):
            raise ControllerStateError(f"planar controller state must have exactly the keys "
                                       f"{sorted(_STATE_KEYS)}, got {sorted(state)}")
        if (len(state["last"]) != len(PlanarControllerOutput._fields)
                or len(state["wrist"]) != 3 or len(state["pivot"]) != 3):
            raise ControllerStateError("planar controller state has wrong vector sizes")
        for name in ("axial", "lateral", "translation", "rotation"):
            getattr(self, name).set_state(state[name])
        self.wrist.set_state(state["wrist"])
        self.pivot = [float(v) for v in state["pivot"]]
        self.p_rot = float(state["p_rot"])
        self.T_int_prev = float(state["T_int_prev"])
        self.T_ifc_integral = float(state["T_ifc_integral"])
        self.last = PlanarControllerOutput(*(float(v) for v in state["last"]))
