"""The wrist-torque estimates' noise on a constructed table, for docs/planar.md ("partner").

    python -m doctools.planar_wrist

A table in its own frame under a constant push and wrist torque, the robot's wrist
applying a constant wrench, the plant's sensor-noise levels drawn from a seeded
generator; prints the mean and variance of the wrist-torque estimate of the two
primitives' difference (the classifier's and the blend's) and of the partner's wrist
observer for several R_w_tau. ``table_frame_run`` is also the tests' construction.
"""

import argparse

import numpy as np

from controller_fmu.core.planar import PlanarController, PlanarControllerParams

NOISE_STD = (0.005, 0.005, 0.5, 0.2)  # v_n (m/s), omega (rad/s), F_n (N), tau (N m): the plant's


def table_frame_run(ctrl, n, tau_h, push, robot, noise=None):
    """The table in its own frame with no motion along it (v_e = 0: the frame equations are
    then exact for forces held over a step). Over step j the human pushes push(j) across at
    his grasp and twists tau_h, the robot's wrist applies robot(j) = (F_n, tau); sample k
    gets the twist at k and the wrist reading of the step before, plus noise[k] if given
    (v_n, omega, F_n, tau). Returns the controller's wrist-torque estimates."""
    p = ctrl.params
    half, I_z = 0.5 * p.L, p.M * (p.L ** 2 + p.W ** 2) / 12.0
    v_c = omega = 0.0
    F_n = tau = 0.0
    est = []
    for k in range(n):
        d = noise[k] if noise is not None else (0.0, 0.0, 0.0, 0.0)
        out = ctrl.step(0.0, 0.0, v_c + half * omega + d[0], omega + d[1], 0.0, F_n + d[2],
                        tau + d[3])
        est.append(out.tau_h_est)
        F_h_n = push(k)
        F_n, tau = robot(k)
        v_c += p.Ts * (F_h_n + F_n) / p.M
        omega += p.Ts * (tau_h - half * F_h_n + tau + half * F_n) / I_z
    return np.array(est)


def noise_table(R_w_tau=(0.1, 0.3, 1.0, 3.0, 10.0), seed=7, n=4000, skip=1000, tau_h=3.0):
    """Rows (estimate, mean, variance) on one seeded noise sequence."""
    noise = np.random.default_rng(seed).standard_normal((n, 4)) * np.array(NOISE_STD)
    args = dict(tau_h=tau_h, push=lambda j: 10.0, robot=lambda j: (-10.0, -3.0), noise=noise)
    rows = []
    old = table_frame_run(PlanarController(PlanarControllerParams(strategy="classifier")), n,
                          **args)[skip:]
    rows.append(("primitives' difference", old.mean(), old.var()))
    for r in R_w_tau:
        est = table_frame_run(PlanarController(PlanarControllerParams(
            strategy="partner", R_w_tau=r)), n, **args)[skip:]
        rows.append((f"wrist observer, R_w_tau = {r:g}", est.mean(), est.var()))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m doctools.planar_wrist",
                                     description=__doc__.splitlines()[0])
    parser.parse_args(argv)
    print("| estimate | mean (N m) | variance (N² m²) |\n| --- | --- | --- |")
    for name, mean, var in noise_table():
        print(f"| {name} | {mean:.3f} | {var:.3g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
