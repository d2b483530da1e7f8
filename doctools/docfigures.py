"""Figures behind docs/parameters.md: ``python -m doctools.docfigures docs/figures``.

Each function takes nothing but its parameters, runs the in-process reference
runner and returns a matplotlib Figure; ``main`` writes them as PNG files.
"""

import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from controller_fmu.core import ControllerParams, KalmanObserver  # noqa: E402
from orchestrator.study.inprocess import run_in_process  # noqa: E402

# R_v = 1 mm read as 1e-3 (m/s)^2 and R_w / R_v = 100: the thesis's numbers taken literally in SI
THESIS_LITERAL = {"controller.R_v": 1e-3, "controller.R_w": 0.1}


def observer_gain_rows(settings):
    """[(label, K_x, K_v, K_F)] for observer settings {label: (R_v, R_w)}."""
    p = ControllerParams()
    rows = []
    for label, (R_v, R_w) in settings.items():
        K = KalmanObserver(p.M, p.Ts, R_v, R_w).K
        rows.append((label, *K))
    return rows


def observer_figure(scenario="scenario2", controller="VIC", seed=0):
    """Estimated vs true human force for the thesis's literal noise ratio and our defaults."""
    p = ControllerParams()
    cases = {
        f"thesis literal (R_v={THESIS_LITERAL['controller.R_v']:g}, "
        f"R_w={THESIS_LITERAL['controller.R_w']:g})": THESIS_LITERAL,
        f"default (R_v={p.R_v:g}, R_w={p.R_w:g})": {},
    }
    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 6), sharex=True)
    for ax, (label, params) in zip(axes, cases.items(), strict=True):
        df = run_in_process(scenario, controller, seed, params)
        ax.plot(df["time"], df["plant.F_h"], "k", lw=1.2, label="true human force F_h")
        ax.plot(df["time"], df["controller.F_h_est"], "C1", lw=0.9, label="estimate F_h_est")
        ax.set_ylabel("force (N)")
        ax.set_title(label, fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Kalman observer of the human force, {scenario}, {controller}, seed {seed}")
    fig.tight_layout()
    return fig


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = argv[0] if argv else os.path.join("docs", "figures")
    os.makedirs(out, exist_ok=True)
    fig = observer_figure()
    path = os.path.join(out, "observer.png")
    fig.savefig(path, dpi=90)
    plt.close(fig)
    print(path)
    p = ControllerParams()
    for label, *K in observer_gain_rows({"thesis literal": (1e-3, 0.1),
                                          "default": (p.R_v, p.R_w)}):
        print(f"{label:16s} K = [{K[0]:.4g}, {K[1]:.4g}, {K[2]:.4g}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
