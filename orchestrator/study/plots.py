"""Figures of the thesis's Chapters 3 and 4, drawn from results.

Every function here takes results (a metric DataFrame with one row per run, or
time-series DataFrames with ``COMPONENT.VARIABLE`` columns) and returns a
``matplotlib.figure.Figure``; none of them runs a simulation or writes a file.
Figures are built on the Agg canvas directly (no pyplot, no global state), so
they work headless and in worker threads.

Bar charts show the mean over the runs of each controller x scenario with an
error bar of one sample standard deviation (ddof = 1; none when n = 1). Only
runs whose ``status`` is ``ok`` count.

=========================  ==========================================================
function                    thesis figure
=========================  ==========================================================
``plot_trajectory``         3.1 (scenario 1), 3.2 (scenario 2): the minimum-jerk reference
``plot_tracking``           4.1: position tracking, VIC vs SIC
``plot_tracking_errors``    4.2: ISE (3.1) and ITSE (3.2)
``plot_average_forces``     4.3: average human, robot and internal force (3.3)-(3.5)
``plot_force_profiles``     4.4: human and robot force profiles, VIC vs SIC
``plot_energies``           4.5: energies E_h (3.7) and E_r (3.6)
``plot_effort_efficiency``  4.6: a) relative effort E_h / E_r, b) efficiency (3.8)
``plot_internal_force``     4.7: internal force across scenarios, actual and normalised
=========================  ==========================================================
"""

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .controllers import CONTROLLERS

CONTROLLER_ORDER = tuple(CONTROLLERS)  # SIC, VIC, SIC+IFC, VIC+IFC
CONTROLLER_COLORS = {"SIC": "#d62728", "VIC": "#1f77b4", "SIC+IFC": "#ff7f0e",
                     "VIC+IFC": "#2ca02c"}
# the partners, in a family of their own (purple, brown, grey), never a controller's colour
PARTNER_COLORS = {"human": "#762a83", "robot": "#a6611a", "internal": "#7f7f7f"}
SERIES_COLORS = (PARTNER_COLORS["human"], PARTNER_COLORS["robot"], PARTNER_COLORS["internal"],
                 "#5aae61", "#c2a5cf", "#dfc27d")
# scenarios side by side (Figure 4.7): greys with hatches, so colour keeps meaning controller
SCENARIO_COLORS = ("#404040", "#a0a0a0", "#d9d9d9", "#707070", "#c0c0c0")
SCENARIO_HATCHES = ("", "//", "..", "xx", "\\\\")
REFERENCE_COLOR = "black"  # the human's reference, waypoints, the line at 1
STYLE = Path(__file__).resolve().parent / "data" / "phri.mplstyle"

METRIC_LABELS = {
    "ISE": r"ISE (m$^2$ s)",
    "ITSE": r"ITSE (m$^2$ s$^2$)",
    "F_h_avg": r"human $\overline{|F_h|}$",
    "F_r_avg": r"robot $\overline{|F_r|}$",
    "F_int_avg": r"internal $\overline{|F_{int}|}$",
    "E_h": r"human $E_h$",
    "E_r": r"robot $E_r$",
    "relative_effort": r"$E_h\,/\,E_r$",
    "efficiency": "efficiency",
}


# ---------------------------------------------------------------------------
# helpers

def new_figure(figsize):
    """A Figure on an Agg canvas (no pyplot)."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def ok_runs(metrics):
    """The rows that count: ``status == "ok"`` (all rows when there is no status column)."""
    if "status" not in metrics.columns:
        return metrics
    return metrics[metrics["status"].astype(str) == "ok"]


def controllers_in(metrics):
    """Controller names present, in the thesis's order (unknown names last, sorted)."""
    present = set(metrics["controller"].astype(str))
    known = [c for c in CONTROLLER_ORDER if c in present]
    return known + sorted(present - set(known))


def scenarios_in(metrics):
    """Scenario names present, sorted."""
    return sorted(set(metrics["scenario"].astype(str)))


def scenario_label(name):
    """A short label for a scenario: the file stem for a path, else the name itself."""
    name = str(name)
    if os.sep in name or name.endswith(".toml"):
        return os.path.splitext(os.path.basename(name))[0]
    return name


def color_of(controller, i=0):
    return CONTROLLER_COLORS.get(controller, SERIES_COLORS[i % len(SERIES_COLORS)])


def summarize(metrics, columns, by=("scenario", "controller")):
    """Mean, sd (ddof = 1) and n of ``columns`` over the ok runs, grouped by ``by``.

    Returns a DataFrame indexed by ``by`` with columns ``(column, stat)``,
    stat in ``mean``, ``sd``, ``n``.
    """
    runs = ok_runs(metrics)
    grouped = runs.groupby(list(by), sort=False)[list(columns)]
    out = pd.concat({"mean": grouped.mean(), "sd": grouped.std(ddof=1),
                     "n": grouped.count()}, axis=1)
    return out.swaplevel(axis=1).sort_index(axis=1)


def _stat(summary, scenario, controller, column, stat):
    try:
        value = summary.loc[(scenario, controller), (column, stat)]
    except KeyError:
        return math.nan
    return float(value)


def _grouped_bars(ax, groups, series, means, sds, colors, labels, ylabel, hatches=None):
    """Bars at ``groups`` (x tick labels), one bar per entry of ``series`` in each group.

    ``means[s][g]``, ``sds[s][g]``: values for series s, group g (NaN: no bar).
    """
    n_series = len(series)
    width = 0.8 / n_series
    x = np.arange(len(groups))
    for i, s in enumerate(series):
        m = np.array([means[s][g] for g in groups], dtype=float)
        e = np.array([sds[s][g] for g in groups], dtype=float)
        xs = x + (i - (n_series - 1) / 2) * width
        ax.bar(xs, np.where(np.isfinite(m), m, 0.0), width,
               yerr=np.where(np.isfinite(e), e, 0.0), capsize=3, color=colors[i],
               label=labels[i], error_kw={"elinewidth": 1.0, "ecolor": "black"},
               hatch=hatches[i] if hatches else None, edgecolor="white" if hatches else None)
    _sd_note(ax, [sds[s][g] for s in series for g in groups])
    ax.set_xticks(x, [str(g) for g in groups])
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)


SD_NOTE = "sd ≤ "  # the start of a panel's one sd note


def _sd_note(ax, sds):
    """The panel's largest seed-to-seed sd, once, in its corner ("sd ≤ 0.00016"): spreads
    are often far below a line width, so an error bar that cannot be seen is still read;
    each bar's own sd is in index.md's table."""
    finite = [float(e) for e in sds if np.isfinite(e)]
    if finite:
        ax.text(0.99, 0.98, f"{SD_NOTE}{max(finite):.2g}", transform=ax.transAxes,
                ha="right", va="top", fontsize="x-small", color="#333333")
    ax.margins(y=0.12)


def _row_label(ax, text):
    """A facet's name, bold and rotated, left of the row's first axes."""
    import textwrap

    ax.annotate("\n".join(textwrap.wrap(text, 34)), (0, 0.5), xycoords="axes fraction",
                xytext=(-48, 0), textcoords="offset points", rotation=90, ha="right",
                va="center", fontweight="bold", fontsize="medium")


def _controller_bars(ax, summary, scenario, controllers, column, ylabel):
    """One bar per controller (the controller's colour) for one metric and scenario."""
    x = np.arange(len(controllers))
    m = np.array([_stat(summary, scenario, c, column, "mean") for c in controllers])
    e = np.array([_stat(summary, scenario, c, column, "sd") for c in controllers])
    ax.bar(x, np.where(np.isfinite(m), m, 0.0), 0.6, yerr=np.where(np.isfinite(e), e, 0.0),
           capsize=4, color=[color_of(c, i) for i, c in enumerate(controllers)],
           error_kw={"elinewidth": 1.0, "ecolor": "black"})
    _sd_note(ax, e)
    ax.set_xticks(x, controllers)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)


def _n_note(summary, column):
    n = summary[(column, "n")] if (column, "n") in summary.columns else pd.Series(dtype=float)
    if n.empty:
        return "no runs"
    lo, hi = int(n.min()), int(n.max())
    runs = f"n = {lo}" if lo == hi else f"n = {lo}-{hi}"
    return f"mean over seeds, error bars ± 1 sd ({runs} per bar)"


# ---------------------------------------------------------------------------
# Chapter 3

def plot_trajectory(timeseries, scenario="", waypoints=None, title=None, note=""):
    """Figures 3.1 / 3.2: the human's minimum-jerk reference x_des(t) and v_des(t).

    ``timeseries`` needs ``time``, ``plant.x_des`` and ``plant.v_des``;
    ``waypoints`` (optional ``[(t, x), ...]``) are marked on the position panel.
    """
    fig = new_figure((7.0, 4.8))
    ax_x, ax_v = fig.subplots(2, 1, sharex=True)
    t = timeseries["time"]
    ax_x.plot(t, timeseries["plant.x_des"], color=REFERENCE_COLOR, lw=1.6,
              label=r"$x_{des}$")
    if waypoints:
        wt, wx = zip(*waypoints, strict=True)
        ax_x.plot(wt, wx, "o", color=REFERENCE_COLOR, mfc="white", ms=5, label="waypoints")
    ax_x.set_ylabel("position (m)")
    ax_x.legend(loc="best", fontsize="small")
    ax_v.plot(t, timeseries["plant.v_des"], color=REFERENCE_COLOR, lw=1.4, label=r"$v_{des}$")
    ax_v.axhline(0.0, color="grey", lw=0.6)
    ax_v.legend(loc="best", fontsize="small")
    ax_v.set_ylabel("velocity (m/s)")
    ax_v.set_xlabel("time (s)")
    for ax in (ax_x, ax_v):
        ax.grid(alpha=0.3)
    fig.suptitle((title or f"Minimum-jerk reference trajectory: {scenario_label(scenario)}")
                 + _note(note))
    return fig


# ---------------------------------------------------------------------------
# Chapter 4: time series

def _ts_grid(n_scenarios, rows, sharey=False):
    """(fig, axes[row][col]) for time-series figures, one column per scenario."""
    fig = new_figure((5.2 * n_scenarios + 0.6, 2.6 * rows + 0.6))
    axes = fig.subplots(rows, n_scenarios, squeeze=False, sharex="col",
                        sharey="col" if sharey else False)
    return fig, axes


def _note(note):
    return f"\n({note})" if note else ""


def plot_tracking(series_by_run, scenarios=None, controllers=("SIC", "VIC"), note=""):
    """Figure 4.1: table position x(t) under SIC and VIC against the reference x_des(t).

    ``series_by_run`` maps ``(scenario, controller)`` to a time-series DataFrame
    (``time``, ``plant.x``, ``plant.x_des``). One column per scenario: the top
    row is the position, the bottom row the tracking error x - x_des.
    """
    if scenarios is None:
        scenarios = sorted({s for s, _ in series_by_run})
    fig, axes = _ts_grid(len(scenarios), 2)
    for j, s in enumerate(scenarios):
        ax_x, ax_e = axes[0][j], axes[1][j]
        ref_drawn = False
        for i, c in enumerate(controllers):
            df = series_by_run.get((s, c))
            if df is None:
                continue
            if not ref_drawn:
                ax_x.plot(df["time"], df["plant.x_des"], color=REFERENCE_COLOR, lw=1.2,
                          ls="--", label=r"desired $x_{des}$")
                ref_drawn = True
            ax_x.plot(df["time"], df["plant.x"], color=color_of(c, i), lw=1.2, label=c)
            ax_e.plot(df["time"], df["plant.x"] - df["plant.x_des"], color=color_of(c, i),
                      lw=1.0, label=c)
        ax_x.set_title(scenario_label(s))
        ax_x.set_ylabel("position (m)")
        ax_e.set_ylabel(r"$x - x_{des}$ (m)")
        ax_e.axhline(0.0, color="grey", lw=0.6)
        ax_e.set_xlabel("time (s)")
        ax_x.legend(loc="best", fontsize="small")
        for ax in (ax_x, ax_e):
            ax.grid(alpha=0.3)
    fig.suptitle("Position tracking: " + " vs ".join(controllers) + _note(note))
    return fig


def plot_force_profiles(series_by_run, scenarios=None, controllers=("SIC", "VIC"), note=""):
    """Figure 4.4: human force F_h(t) and robot force F_r(t), one row per controller.

    The robot's force is its actual force on the table (``plant.F_r_act``); the
    shaded band is the internal force of (2.40) (the smaller of two opposing
    forces), the conflict that Figure 4.3 averages.
    """
    from .metrics import internal_force

    if scenarios is None:
        scenarios = sorted({s for s, _ in series_by_run})
    fig, axes = _ts_grid(len(scenarios), len(controllers), sharey=True)
    for j, s in enumerate(scenarios):
        for i, c in enumerate(controllers):
            ax = axes[i][j]
            df = series_by_run.get((s, c))
            if df is not None:
                t = df["time"]
                F_int = internal_force(df["plant.F_h"], df["plant.F_r_act"])
                # signed, as the forces: the conflict lies on the human's side of zero
                ax.fill_between(t, 0.0, F_int, color=PARTNER_COLORS["internal"], alpha=0.45,
                                lw=0, label=r"internal $F_{int}$ (2.40)")
                ax.plot(t, df["plant.F_h"], color=PARTNER_COLORS["human"], lw=1.1,
                        label=r"human $F_h$")
                ax.plot(t, df["plant.F_r_act"], color=PARTNER_COLORS["robot"], lw=1.1,
                        label=r"robot $F_r$ (actual)")
            ax.axhline(0.0, color="grey", lw=0.6)
            ax.set_title(f"{scenario_label(s)}, {c}")
            ax.set_ylabel("force (N)")
            ax.grid(alpha=0.3)
            if i == len(controllers) - 1:
                ax.set_xlabel("time (s)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:  # below the panels: a legend inside one would cover a trace
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles),
                   fontsize="small")
    fig.suptitle("Force profiles of the human and the robot: " + " vs ".join(controllers)
                 + _note(note))
    return fig


# ---------------------------------------------------------------------------
# Chapter 4: metric bars

def _metric_pairs(metrics, columns, ylabels, titles, suptitle, count_column):
    """Per scenario a row of two axes, one metric each, controllers on x.

    ``titles`` head the two columns (top row); each row is labelled with its scenario
    on the left. The run count in the title is that of ``count_column``.
    Returns (figure, axes).
    """
    runs = ok_runs(metrics)
    scenarios, controllers = scenarios_in(runs), controllers_in(runs)
    summary = summarize(runs, list(columns))
    fig = new_figure((9.0, 2.9 * len(scenarios) + 0.6))
    axes = fig.subplots(len(scenarios), 2, squeeze=False)
    for i, s in enumerate(scenarios):
        for j, col in enumerate(columns):
            _controller_bars(axes[i][j], summary, s, controllers, col, ylabels[j])
            if i == 0:
                axes[i][j].set_title(titles[j], fontweight="bold")
        _row_label(axes[i][0], scenario_label(s))
    fig.suptitle(f"{suptitle}, {_n_note(summary, count_column)}")
    return fig, axes


def plot_tracking_errors(metrics):
    """Figure 4.2: ISE (3.1) and ITSE (3.2) per controller; one row per scenario."""
    fig, _ = _metric_pairs(metrics, ("ISE", "ITSE"), (METRIC_LABELS["ISE"], METRIC_LABELS["ITSE"]),
                           ("ISE (3.1)", "ITSE (3.2)"), "Tracking error indices", "ISE")
    return fig


def _series_by_controller(metrics, columns, title, ylabel):
    """Per scenario an axis; controllers on x, one bar per column in each group."""
    runs = ok_runs(metrics)
    scenarios, controllers = scenarios_in(runs), controllers_in(runs)
    summary = summarize(runs, columns)
    fig = new_figure((8.5, 2.9 * len(scenarios) + 0.6))
    axes = fig.subplots(len(scenarios), 1, squeeze=False)
    for i, s in enumerate(scenarios):
        ax = axes[i][0]
        means = {col: {c: _stat(summary, s, c, col, "mean") for c in controllers}
                 for col in columns}
        sds = {col: {c: _stat(summary, s, c, col, "sd") for c in controllers} for col in columns}
        _grouped_bars(ax, controllers, columns, means, sds, SERIES_COLORS[:len(columns)],
                      [METRIC_LABELS.get(col, col) for col in columns], ylabel)
        ax.set_title(scenario_label(s))
        ax.legend(loc="best", fontsize="small", ncols=len(columns))
    fig.suptitle(f"{title}, {_n_note(summary, columns[0])}")
    return fig


def plot_average_forces(metrics):
    """Figure 4.3: average |F_h|, |F_r| and |F_int| over the task, (3.3)-(3.5)."""
    return _series_by_controller(metrics, ["F_h_avg", "F_r_avg", "F_int_avg"],
                                 "Average forces", "average force (N)")


def plot_energies(metrics):
    """Figure 4.5: the energies (efforts) E_h (3.7) and E_r (3.6)."""
    return _series_by_controller(metrics, ["E_h", "E_r"], "Energy spent by each partner",
                                 "energy (J)")


def plot_effort_efficiency(metrics):
    """Figure 4.6: a) relative effort E_h / E_r, b) efficiency (3.8); one row per scenario."""
    fig, axes = _metric_pairs(
        metrics, ("relative_effort", "efficiency"),
        (METRIC_LABELS["relative_effort"], METRIC_LABELS["efficiency"]),
        (r"a) relative effort of the human, $E_h\,/\,E_r$", "b) efficiency (3.8)"),
        "Relative effort and efficiency", "efficiency")
    for row in axes:
        row[0].axhline(1.0, color=REFERENCE_COLOR, lw=0.8, ls=":", label=r"$E_h = E_r$")
        row[0].legend(loc="upper left", fontsize="x-small", frameon=False)
        row[1].set_ylim(0.0, 1.05)
    return fig


def normalised_internal_force(metrics, reference="SIC"):
    """Each ok run's F_int_avg divided by the mean F_int_avg of ``reference`` in its scenario.

    Falls back to the controller with the highest mean when ``reference`` is
    absent from a scenario. Returns (runs with a ``F_int_norm`` column, the
    reference used per scenario).
    """
    runs = ok_runs(metrics).copy()
    means = runs.groupby(["scenario", "controller"])["F_int_avg"].mean()
    refs, norm = {}, pd.Series(np.nan, index=runs.index)
    for s in scenarios_in(runs):
        per = means.loc[s]
        ref = reference if reference in per.index else str(per.idxmax())
        refs[s] = ref
        mask = runs["scenario"].astype(str) == s
        norm[mask] = runs.loc[mask, "F_int_avg"] / float(per[ref])
    runs["F_int_norm"] = norm
    return runs, refs


def plot_internal_force(metrics, reference="SIC"):
    """Figure 4.7: average internal force per controller, scenarios side by side.

    a) actual values (N); b) normalised by the mean internal force of
    ``reference`` (SIC) in the same scenario, so that the relative reductions of
    VIC and IFC can be compared across scenarios.
    """
    runs, refs = normalised_internal_force(metrics, reference)
    scenarios, controllers = scenarios_in(runs), controllers_in(runs)
    summary = summarize(runs, ["F_int_avg", "F_int_norm"])
    fig = new_figure((10.0, 4.0 + 0.25 * math.ceil(len(scenarios) / 3)))
    axes = fig.subplots(1, 2)
    labels = [scenario_label(s) for s in scenarios]
    colors = [SCENARIO_COLORS[i % len(SCENARIO_COLORS)] for i in range(len(scenarios))]
    hatches = [SCENARIO_HATCHES[i % len(SCENARIO_HATCHES)] for i in range(len(scenarios))]
    for ax, col, ylabel in ((axes[0], "F_int_avg", "average internal force (N)"),
                            (axes[1], "F_int_norm", "normalised internal force")):
        means = {s: {c: _stat(summary, s, c, col, "mean") for c in controllers}
                 for s in scenarios}
        sds = {s: {c: _stat(summary, s, c, col, "sd") for c in controllers} for s in scenarios}
        _grouped_bars(ax, controllers, scenarios, means, sds, colors, labels, ylabel, hatches)
    handles, names = axes[0].get_legend_handles_labels()  # one legend, below both panels
    fig.legend(handles, names, loc="outside lower center", fontsize="small",
               ncols=min(len(names), 3))
    axes[0].set_title("a) actual")
    ref_names = sorted(set(refs.values()))
    axes[1].set_title(f"b) normalised to {'/'.join(ref_names)} of the same scenario")
    axes[1].axhline(1.0, color=REFERENCE_COLOR, lw=0.8, ls=":")
    axes[1].annotate(f"= {'/'.join(ref_names)}", (1.0, 1.0), xycoords=("axes fraction", "data"),
                     xytext=(-2, 2), textcoords="offset points", ha="right", va="bottom",
                     fontsize="x-small")
    fig.suptitle(f"Internal force across scenarios, {_n_note(summary, 'F_int_avg')}")
    return fig
