"""The planar study's figures and metric table, from in-process runs of the planar cores.

:func:`make_figures` (``python -m doctools.planar_figures --out docs/figures/planar
[--seeds 10]`` from a checkout; ``--sensitivity`` prints the blend's parameter table of
``docs/planar.md`` instead) runs every strategy on every planar scenario for
``--seeds`` noise seeds, writes ``metrics.csv`` (one row per run) and ``summary.csv``
(mean and standard deviation per strategy and scenario), and draws, for seed 0 of each
run: the top view (the table's outline at intervals, both grasp points' paths, the
reference), the force/torque profiles, the metric bars, and one GIF per strategy.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from controller_fmu.core.planar import STRATEGIES  # noqa: E402

from ..figure_output import save, tick  # noqa: E402
from .inprocess import run_planar_in_process  # noqa: E402
from .metrics import (  # noqa: E402
    PLANAR_METRIC_COLUMNS,
    SUCCESS,
    planar_metrics_from_timeseries,
)

SCENARIOS = ("straight", "lateral", "rotate", "corridor", "pivot", "diagonal_turn", "turn180",
             "slalom", "stop_reverse")  # the shipped planar scenarios, in display order
L_TABLE, W_TABLE = 2.0, 1.0  # the default table
COLOURS = {"per-axis": "tab:red", "caster": "tab:blue", "classifier": "tab:green",
           "blend": "tab:purple", "partner": "tab:orange"}
BARS = ("path_dev", "final_pos_err", "F_h_avg", "tau_int_avg", "E_h", "efficiency")


def outline(x, y, theta, L=L_TABLE, W=W_TABLE):
    """Corners of the table (closed polygon) at pose (x, y, theta)."""
    c, s = np.cos(theta), np.sin(theta)
    local = np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2],
                      [-L / 2, -W / 2]])
    return x + local[:, 0] * c - local[:, 1] * s, y + local[:, 0] * s + local[:, 1] * c


def run_all(seeds, scenarios=SCENARIOS, strategies=STRATEGIES):
    """Every (scenario, strategy, seed): (metrics DataFrame, {(scenario, strategy): seed-0 run})."""
    rows, runs = [], {}
    for scenario in scenarios:
        for strategy in strategies:
            for seed in range(seeds):
                df = run_planar_in_process(scenario, strategy, seed)
                m = planar_metrics_from_timeseries(df, L_TABLE)
                rows.append({"scenario": scenario, "strategy": strategy, "seed": seed, **m})
                if seed == 0:
                    runs[(scenario, strategy)] = df
    return pd.DataFrame(rows), runs


def _top_view(ax, df, colour, every=1.0):
    t = df["time"].to_numpy()
    marks = np.searchsorted(t, np.arange(0.0, t[-1] + 1e-9, every))
    ref = df.iloc[marks]
    for _, r in ref.iterrows():
        ax.plot(*outline(r["plant.x_des"], r["plant.y_des"], r["plant.theta_des"]),
                color="0.75", lw=0.8, ls="--")
    for _, r in df.iloc[marks].iterrows():
        ax.plot(*outline(r["plant.x"], r["plant.y"], r["plant.theta"]), color=colour, lw=0.9)
    ax.plot(df["plant.xh"], df["plant.yh"], color=colour, lw=1.5, label="human grasp")
    ax.plot(df["plant.xr"], df["plant.yr"], color=colour, lw=1.5, ls=":", label="robot grasp")
    ax.plot(df["plant.x_des"], df["plant.y_des"], color="k", lw=0.8, label="reference centre")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)


def top_views(runs, out, scenarios=SCENARIOS, strategies=STRATEGIES):
    """One figure per scenario: a top view per strategy (clipped to the reference's box)."""
    paths = []
    for scenario in scenarios:
        fig, axes = plt.subplots(1, len(strategies), figsize=(4.2 * len(strategies), 4.2),
                                 squeeze=False)
        axes = axes[0]
        for ax, strategy in zip(axes, strategies, strict=True):
            if (scenario, strategy) not in runs:  # no run to draw (a failed batch run)
                ax.set_title(f"{scenario}: {strategy} (no run)")
                continue
            df = runs[(scenario, strategy)]
            _top_view(ax, df, COLOURS[strategy])
            x0, x1 = df["plant.x_des"].min() - 2.0, df["plant.x_des"].max() + 2.0
            y0, y1 = df["plant.y_des"].min() - 2.0, df["plant.y_des"].max() + 2.0
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_title(f"{scenario}: {strategy}")
            ax.set_xlabel("x (m)")
        axes[0].set_ylabel("y (m)")
        axes[0].legend(loc="upper left", fontsize=7)
        fig.tight_layout()
        path = save(fig, out / f"top_{scenario}.png", 110)
        plt.close(fig)
        paths.append(path)
    return paths


def profiles(runs, out, scenarios=SCENARIOS, strategies=STRATEGIES):
    """Human force magnitude, robot lateral force and the heading error over time."""
    fig, axes = plt.subplots(3, len(scenarios), figsize=(max(2.9 * len(scenarios), 4.5), 7.5),
                             sharex="col", squeeze=False)
    for j, scenario in enumerate(scenarios):
        for strategy in strategies:
            if (scenario, strategy) not in runs:
                continue
            df = runs[(scenario, strategy)]
            t, c = df["time"], COLOURS[strategy]
            axes[0, j].plot(t, np.hypot(df["plant.F_h_x"], df["plant.F_h_y"]), color=c,
                            lw=0.9, label=strategy)
            axes[1, j].plot(t, df["controller.F_r_n_cmd"], color=c, lw=0.9)
            axes[2, j].plot(t, np.degrees(df["plant.theta"] - df["plant.theta_des"]), color=c,
                            lw=0.9)
        axes[0, j].set_title(scenario)
        axes[2, j].set_xlabel("t (s)")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
        axes[2, j].set_ylim(-90, 90)
        axes[0, j].set_ylim(0, 420)
    axes[0, 0].set_ylabel("|F_h| (N)")
    axes[1, 0].set_ylabel("robot lateral force (N)")
    axes[2, 0].set_ylabel("heading error (deg)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    path = save(fig, out / "profiles.png", 110)
    plt.close(fig)
    return path


def metric_bars(summary, out, scenarios=SCENARIOS, strategies=STRATEGIES):
    """Mean +- standard deviation over the seeds of the main metrics (log scale where wide)."""
    fig, axes = plt.subplots(2, 3, figsize=(16, 7))
    width = 0.8 / len(strategies)
    x = np.arange(len(scenarios))
    for ax, metric in zip(axes.flat, BARS, strict=True):
        for i, strategy in enumerate(strategies):
            rows = summary.loc[strategy]
            mean = [rows.loc[s, (metric, "mean")] for s in scenarios]
            std = [rows.loc[s, (metric, "std")] for s in scenarios]
            ax.bar(x + i * width, mean, width, yerr=std, color=COLOURS[strategy], label=strategy)
        ax.set_xticks(x + width * (len(strategies) - 1) / 2, scenarios, rotation=20)
        ax.set_title(metric)
        if metric in ("path_dev", "final_pos_err"):
            ax.axhline(SUCCESS[metric], color="k", lw=0.8, ls="--")
        if metric not in ("efficiency",):
            ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    path = save(fig, out / "metric_bars.png", 110)
    plt.close(fig)
    return path


def animation(df, path, colour, title, fps=10, every=0.2):
    """A GIF of one run: the table, the reference outline and both grasp points.

    The axes, ticks and grid are drawn once and each frame draws only what moves on a copy
    of them (blitting), about ten times faster than redrawing the whole figure per frame."""
    from PIL import Image

    t = df["time"].to_numpy()
    frames = np.searchsorted(t, np.arange(0.0, t[-1] + 1e-9, every))
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.set_aspect("equal")
    ax.set_xlim(df["plant.x_des"].min() - 2.0, df["plant.x_des"].max() + 2.0)
    ax.set_ylim(df["plant.y_des"].min() - 2.0, df["plant.y_des"].max() + 2.0)
    ax.grid(alpha=0.3)
    ref, = ax.plot([], [], color="0.6", ls="--", lw=1, animated=True)
    body, = ax.plot([], [], color=colour, lw=2, animated=True)
    human, = ax.plot([], [], "o", color="k", ms=6, animated=True)
    robot, = ax.plot([], [], "s", color=colour, ms=6, animated=True)
    label = ax.set_title(title)
    label.set_animated(True)
    canvas = fig.canvas
    canvas.draw()  # the still parts, once
    still = canvas.copy_from_bbox(fig.bbox)
    columns = ("plant.x_des", "plant.y_des", "plant.theta_des", "plant.x", "plant.y",
               "plant.theta", "plant.xh", "plant.yh", "plant.xr", "plant.yr", "time")
    rows = df[list(columns)].to_numpy()[frames]
    images = []
    for x_des, y_des, th_des, x, y, th, xh, yh, xr, yr, time in rows:
        ref.set_data(*outline(x_des, y_des, th_des))
        body.set_data(*outline(x, y, th))
        human.set_data([xh], [yh])
        robot.set_data([xr], [yr])
        label.set_text(f"{title}  t = {time:.1f} s")
        canvas.restore_region(still)
        for artist in (ref, body, human, robot, label):
            fig.draw_artist(artist)
        images.append(Image.frombuffer("RGBA", canvas.get_width_height(),
                                       bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1))
    plt.close(fig)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps),
                   loop=0)
    tick(Path(path).name)
    return path


def summarise(metrics):
    """Mean and standard deviation per (strategy, scenario)."""
    return metrics.groupby(["strategy", "scenario"])[list(PLANAR_METRIC_COLUMNS)].agg(
        ["mean", "std"])


BLEND_VARIANTS = {  # the blend's parameters one at a time (docs/planar.md, "Results")
    "as shipped": {}, "k_mirror = 0.5": {"controller.k_mirror": 0.5},
    "k_mirror = 1.5": {"controller.k_mirror": 1.5}, "k_wrist = 0": {"controller.k_wrist": 0.0},
    "k_wrist = 3": {"controller.k_wrist": 3.0}, "b_rot = 0": {"controller.b_rot": 0.0},
    "b_rot = 50": {"controller.b_rot": 50.0}, "moment_ifc": {"controller.moment_ifc": True},
}


def blend_sensitivity(seeds=2, scenarios=SCENARIOS):
    """A markdown table: per variant of the blend's parameters, the runs that succeed, the
    median and largest path deviation and the mean human force over scenarios x seeds."""
    lines = ["| blend variant | success | path_dev median (m) | path_dev max (m) | "
             "F_h_avg mean (N) |", "| --- | --- | --- | --- | --- |"]
    for name, params in BLEND_VARIANTS.items():
        rows = [planar_metrics_from_timeseries(
            run_planar_in_process(s, "blend", seed, params), L_TABLE)
            for s in scenarios for seed in range(seeds)]
        dev = [r["path_dev"] for r in rows]
        lines.append(f"| {name} | {int(sum(r['success'] for r in rows))}/{len(rows)} | "
                     f"{np.median(dev):.3g} | {max(dev):.3g} | "
                     f"{np.mean([r['F_h_avg'] for r in rows]):.3g} |")
    return "\n".join(lines)


def make_figures(out, seeds=10, gif_scenario="corridor"):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics, runs = run_all(seeds)
    metrics.to_csv(out / "metrics.csv", index=False)
    summary = summarise(metrics)
    summary.to_csv(out / "summary.csv")
    paths = top_views(runs, out) + [profiles(runs, out), metric_bars(summary, out)]
    for strategy in STRATEGIES:
        gif = out / f"{gif_scenario}_{strategy}.gif"
        paths.append(animation(runs[(gif_scenario, strategy)], gif, COLOURS[strategy],
                               f"{gif_scenario}: {strategy}"))
    return metrics, summary, paths
