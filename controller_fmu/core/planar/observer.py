"""The human's wrist torque from the table's angular momentum about the human's grasp.

Across the table the robot measures its grasp's lateral velocity v_n and the yaw rate
omega, and its own wrist (F_n, tau). In the table's turning frame (docs/planar.md) the
centre's lateral velocity v_c = v_n - (L/2) omega obeys, and the yaw,

    M v_c'    = F_h,n + F_n - M omega v_e
    I_z omega' = tau_h - (L/2) F_h,n + tau + (L/2) F_n.

The human's lateral force F_h,n enters both; it cancels in (L/2) times the first plus
the second, the rate of the angular momentum about the human's grasp,

    H = I_z omega + (L/2) M v_c = (I_z - M (L/2)^2) omega + (L/2) M v_n,
    H' = tau_h + u,   u = tau + L F_n - (L/2) M omega v_e,

u the robot's moment about the human's grasp (its force acts a length L away), known
from the wrist reading. So H is a one-dimensional channel driven by the wrist torque
alone, and the thesis's observer (2.7)-(2.22) estimates tau_h on it as it estimates
the human force along the table: written in s = H / J with J = I_z + M (L/2)^2 (the
table's inertia about the human's grasp), J s' = tau_h + u is (2.2)-(2.3) with mass J,
the wrist torque a random walk (2.8) of variance R_w_tau per step (that of a wrist,
not of an arm's force), and the measurement s with the variance (2.10)

    R_s = ((L/2)^2 M^2 R_v + (I_z - M (L/2)^2)^2 R_omega) / J^2

(independent velocity and yaw-rate noise). Unlike the difference of two observers'
estimates, the wrist torque's estimate is then free of the lateral push whatever the
push does, and its bandwidth is the wrist's, set by R_w_tau alone.
"""

from ..observer import KalmanObserver


class WristObserver:
    """The thesis's observer (2.16)-(2.22) on the angular momentum about the human's grasp."""

    def __init__(self, M, I_z, half, Ts, R_v, R_omega, R_w_tau):
        self.M, self.half = M, half
        self.a_omega = I_z - M * half * half  # H = a_omega omega + a_v v_n
        self.a_v = half * M
        self.J = J = I_z + M * half * half
        R_s = (self.a_v * self.a_v * R_v + self.a_omega * self.a_omega * R_omega) / (J * J)
        self.R_s = R_s
        self.observer = KalmanObserver(J, Ts, R_s, R_w_tau)

    def reset(self):
        self.observer.reset()

    def measurement(self, v_n, omega):
        """s = H / J from the grasp's lateral velocity and the yaw rate."""
        return (self.a_omega * omega + self.a_v * v_n) / self.J

    def robot_moment(self, v_e, omega, F_n, tau):
        """u: the robot's moment about the human's grasp, with the frame's transport term."""
        return tau + 2.0 * self.half * F_n - self.half * self.M * omega * v_e

    def update(self, v_e, v_n, omega, F_n, tau):
        """One sample: the estimated wrist torque (2.22) from the grasp twist and wrench."""
        return self.observer.update(self.measurement(v_n, omega),
                                    self.robot_moment(v_e, omega, F_n, tau))[2]

    def get_state(self):
        return list(self.observer.x_post)

    def set_state(self, state):
        self.observer.x_post = [float(v) for v in state]
