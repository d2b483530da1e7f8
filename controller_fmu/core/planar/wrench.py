"""Planar grasp wrenches: their manipulation and internal parts, the effective mass, and the
hand-still lever of a lateral force at the robot's grasp.

Coordinates at the table's centre, where its inertia is diagonal (M along e and n,
I_z about the centre). A partner's wrench at its grasp (F, tau) has the centre
components

    human:  (F_h . e, F_h . n, T_h = tau_h - (L/2) F_h . n),
    robot:  (F_r . e, F_r . n, T_r = tau_r + (L/2) F_r . n).

Decomposition (after Donner, Endo and Buss, "Physically plausible wrench
decomposition for multi-effector object manipulation": an internal wrench must do
no work on the object, and internal forces between two point grasps lie on the line
joining them): the internal wrench is the pair that cancels in both the force along
the grasp line and the moment about the centre,

    f_int = (2.40) on (F_h . e, F_r . e),     T_int = (2.40) on (T_h, T_r),

where (2.40) of (q_h, q_r) is q_h if q_h q_r <= 0 and |q_h| <= |q_r|, -q_r if
q_h q_r <= 0 and |q_h| > |q_r|, else 0. The human's internal wrench is
(f_int e, T_int), the robot's its opposite: the pair sums to zero, so it moves
nothing, and the manipulation parts (2.38)-(2.39), F_h - f_int e, F_r + f_int e and
T_h - T_int, T_r + T_int, sum to the net wrench. Opposite lateral forces are never
internal: at the two ends of the table they make a couple about the centre, which
turns it. Along the axis (theta = 0, no lateral force, no torque) f_int is (2.40) on
the forces and T_int = 0. The robot-responsible form (2.41), q_int = -q_r when
q_h q_r <= 0, is the planar IFC's input (``robot_internal_wrench``).
"""


def internal_part(q_h, q_r):
    """(2.40) on one coordinate: the smaller of two opposing parts, signed as the human's."""
    if q_h * q_r <= 0.0:
        return q_h if abs(q_h) <= abs(q_r) else -q_r
    return 0.0


def robot_internal_part(q_h, q_r):
    """(2.41) on one coordinate: the robot is responsible for any conflict."""
    return -q_r if q_h * q_r <= 0.0 else 0.0


def centre_moment(F_n, tau, half, at_robot):
    """Moment about the centre of a grasp wrench (F_n across the table, wrist torque tau)
    at the robot's grasp (+L/2 along e) or at the human's (-L/2)."""
    return tau + half * F_n if at_robot else tau - half * F_n


def internal_wrench(f_h_e, T_h, f_r_e, T_r):
    """(f_int, T_int): the internal squeeze along the grasp line and the internal moment
    about the centre, (2.40) on each."""
    return internal_part(f_h_e, f_r_e), internal_part(T_h, T_r)


def robot_internal_wrench(f_h_e, T_h, f_r_e, T_r):
    """(f_int, T_int) with the robot responsible for every conflict, (2.41) on each."""
    return robot_internal_part(f_h_e, f_r_e), robot_internal_part(T_h, T_r)


def lateral_effective_mass(M, I_z, half):
    """Effective mass across the table at a grasp ``half`` from the centre: the inverse
    of the grasp's lateral mobility, 1 / (1/M + half^2 / I_z)."""
    return 1.0 / (1.0 / M + half * half / I_z)


def hand_still_lever(M, I_z, half):
    """kappa = half - I_z / (M half): a lateral force F at the robot's grasp with a wrist
    torque -kappa F turns the table about the human's grasp and leaves that grasp
    unaccelerated (its lateral acceleration F/M - half (half F - kappa F)/I_z is zero: the
    line of action passes through the centre of percussion for a pivot at the human's
    hand, I_z/(M half) from the centre)."""
    return half - I_z / (M * half)
