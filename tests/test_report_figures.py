"""Each report figure's plotted data equals what it claims to show.

A small synthetic batch (three seeds, two scenarios, four controllers, one failed
run) whose per-cell means and sample sds are computed here with ``statistics``,
independently of ``plots.summarize``; the figures' bar heights, error-bar extents,
line data and fill bands are read back from the matplotlib artists. The time series
change sign, so a flipped force shows. ``write_report`` is checked the same way on
the figures it saves (captured as they are saved).
"""

import math
import statistics

import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.container import BarContainer

from orchestrator.study import plots
from orchestrator.study import report as R
from orchestrator.study.metrics import METRIC_COLUMNS

CONTROLLERS = ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
SCENARIOS = ("scenario1", "scenario2")
SEEDS = (0, 1, 2)


def metric_value(metric, scenario, controller, seed):
    """Distinct for every metric, cell and seed; the seed spread differs per cell."""
    k = METRIC_COLUMNS.index(metric)
    c = CONTROLLERS.index(controller)
    s = SCENARIOS.index(scenario)
    return (1.0 + k) * (2.0 + c + 3.0 * s) + (0.1 + 0.05 * k + 0.1 * c) * seed ** 2


def batch_metrics():
    rows = [{"run_id": f"{s}-{c}-{seed}", "scenario": s, "controller": c, "seed": seed,
             "status": "ok", **{m: metric_value(m, s, c, seed) for m in METRIC_COLUMNS}}
            for s in SCENARIOS for c in CONTROLLERS for seed in SEEDS]
    # a failed run with absurd values: it must count nowhere
    rows.append({**rows[0], "run_id": "failed", "seed": 9, "status": "FMUError: boom",
                 **{m: 1e6 for m in METRIC_COLUMNS}})
    return pd.DataFrame(rows)


def expected(metric, scenario, controller):
    """(mean, sample sd) of the ok runs of one cell, from the generator, not the frame."""
    values = [metric_value(metric, scenario, controller, seed) for seed in SEEDS]
    return statistics.mean(values), statistics.stdev(values)


def bars(ax):
    """[(label, x tick labels, heights, (low, high) error extents)] per bar series."""
    ticks = {round(t, 9): lab.get_text() for t, lab in zip(ax.get_xticks(),
                                                             ax.get_xticklabels(), strict=True)}
    out = []
    for cont in ax.containers:
        if not isinstance(cont, BarContainer):
            continue
        heights = [p.get_height() for p in cont.patches]
        centres = [p.get_x() + p.get_width() / 2 for p in cont.patches]
        segments = cont.errorbar.lines[2][0].get_segments()
        assert [s[0][0] for s in segments] == pytest.approx(centres)
        extents = [(s[0][1], s[1][1]) for s in segments]
        # grouped bars sit around their tick: the nearest tick names the group
        tick_at = [ticks[min(ticks, key=lambda t, x=x: abs(t - x))] for x in centres]
        out.append((cont.get_label(), tick_at, heights, extents))
    return out


def assert_bars_show(ax, series, scenario_of, metric_of):
    """Every bar's height is the cell's mean and its error bar spans mean -/+ sd."""
    found = bars(ax)
    assert len(found) == len(series)
    for (label, groups, heights, extents), key in zip(found, series, strict=True):
        assert label.startswith("_") or label == key[0]  # a legend label or none
        assert list(groups) == list(CONTROLLERS)
        for c, h, (lo, hi) in zip(groups, heights, extents, strict=True):
            mean, sd = expected(metric_of(key), scenario_of(key), c)
            assert h == pytest.approx(mean, rel=1e-12), (key, c)
            assert (lo, hi) == pytest.approx((mean - sd, mean + sd), rel=1e-12), (key, c)


@pytest.mark.parametrize(("plot", "columns"), [
    (plots.plot_average_forces, ("F_h_avg", "F_r_avg", "F_int_avg")),  # Figure 4.3
    (plots.plot_energies, ("E_h", "E_r")),  # Figure 4.5
])
def test_grouped_bar_figures_show_mean_and_sd_of_each_metric(plot, columns):
    fig = plot(batch_metrics())
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == list(SCENARIOS)
    for ax, s in zip(axes, SCENARIOS, strict=True):
        series = [(plots.METRIC_LABELS[col], col) for col in columns]
        assert_bars_show(ax, series, scenario_of=lambda key, s=s: s,
                         metric_of=lambda key: key[1])
    assert "n = 3 per bar" in fig.get_suptitle()


@pytest.mark.parametrize(("plot", "columns"), [
    (plots.plot_tracking_errors, ("ISE", "ITSE")),  # Figure 4.2
    (plots.plot_effort_efficiency, ("relative_effort", "efficiency")),  # Figure 4.6
])
def test_paired_bar_figures_show_mean_and_sd_of_each_metric(plot, columns):
    fig = plot(batch_metrics())
    axes = fig.axes
    assert len(axes) == 2 * len(SCENARIOS)
    for i, s in enumerate(SCENARIOS):
        for j, col in enumerate(columns):
            ax = axes[2 * i + j]
            row_label = [t.get_text() for t in axes[2 * i].texts if t.get_rotation() == 90]
            assert row_label == [s]  # each row is labelled with its scenario
            assert_bars_show(ax, [("", col)], scenario_of=lambda key, s=s: s,
                             metric_of=lambda key: key[1])


def test_internal_force_figure_shows_actual_and_normalised_means():
    """Figure 4.7: a) F_int_avg; b) each run's F_int_avg / mean SIC F_int_avg of its scenario."""
    fig = plots.plot_internal_force(batch_metrics())
    ax_a, ax_b = fig.axes[:2]
    assert_bars_show(ax_a, [(s, s) for s in SCENARIOS], scenario_of=lambda key: key[1],
                     metric_of=lambda key: "F_int_avg")
    found = bars(ax_b)
    assert [f[0] for f in found] == list(SCENARIOS)
    for (_, groups, heights, extents), s in zip(found, SCENARIOS, strict=True):
        ref = expected("F_int_avg", s, "SIC")[0]
        for c, h, (lo, hi) in zip(groups, heights, extents, strict=True):
            mean, sd = expected("F_int_avg", s, c)
            assert h == pytest.approx(mean / ref, rel=1e-12)
            assert (lo, hi) == pytest.approx(((mean - sd) / ref, (mean + sd) / ref), rel=1e-12)
    assert heights[0] == pytest.approx(1.0)  # SIC normalised to itself


# -- time-series figures ---------------------------------------------------------------

def timeseries(scale):
    """Forces that change sign and oppose each other part of the time."""
    t = np.linspace(0.0, 2.0, 41)
    x_des = 0.3 * (1 - np.cos(np.pi * t / 2))
    return pd.DataFrame({
        "time": t, "plant.x_des": x_des, "plant.x": x_des + 0.01 * scale * np.sin(3 * t),
        "plant.v": np.gradient(x_des, t), "plant.v_des": np.gradient(x_des, t),
        "plant.v_meas": np.gradient(x_des, t),
        "plant.F_h": 10.0 * np.sin(np.pi * t) + scale,
        "plant.F_r_act": -4.0 * scale * np.cos(np.pi * t),
        "plant.F_r_meas": 999.0 + 0 * t})


def internal_by_hand(F_h, F_r):
    """F_int of (2.40), signed: the smaller magnitude when the forces oppose, else 0, on the
    human's side of zero (the axis is signed, so the band is too)."""
    return [math.copysign(min(abs(h), abs(r)), h) if h * r <= 0 else 0.0
            for h, r in zip(F_h, F_r, strict=True)]


def line(ax, label):
    [ln] = [ln for ln in ax.lines if ln.get_label() == label]
    return np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)


def band_top(ax, t):
    """The far edge of the fill band (from zero) at each time of ``t``, signed."""
    [band] = [c for c in ax.collections if isinstance(c, PolyCollection)]
    v = band.get_paths()[0].vertices
    edges = [v[np.isclose(v[:, 0], tk), 1] for tk in t]
    return [e[np.argmax(np.abs(e))] for e in edges]


def check_force_profiles(fig, series, scenarios, controllers):
    """Figure 4.4: one axis per (controller row, scenario column) with F_h, F_r, |F_int|."""
    axes = fig.axes
    for j, s in enumerate(scenarios):
        for i, c in enumerate(controllers):
            ax = axes[i * len(scenarios) + j]
            assert ax.get_title() == f"{s}, {c}"
            df = series[(s, c)]
            t, F_h = line(ax, r"human $F_h$")
            assert t.tolist() == df["time"].tolist()
            assert F_h.tolist() == df["plant.F_h"].tolist()
            _, F_r = line(ax, r"robot $F_r$ (actual)")
            assert F_r.tolist() == df["plant.F_r_act"].tolist()  # the actual force, its sign
            assert band_top(ax, t) == pytest.approx(
                internal_by_hand(df["plant.F_h"], df["plant.F_r_act"]), abs=1e-12)


def test_force_profiles_plot_the_signed_forces_and_the_internal_band():
    series = {(s, c): timeseries(1.0 + i + 2 * k) for k, s in enumerate(SCENARIOS)
              for i, c in enumerate(("SIC", "VIC"))}
    assert any(np.diff(np.sign(df["plant.F_r_act"])).any() for df in series.values())
    fig = plots.plot_force_profiles(series, list(SCENARIOS), ("SIC", "VIC"))
    check_force_profiles(fig, series, SCENARIOS, ("SIC", "VIC"))


def test_tracking_plots_position_reference_and_error():
    """Figure 4.1: x_des once, x per controller, and x - x_des below it."""
    series = {(s, c): timeseries(1.0 + i + 2 * k) for k, s in enumerate(SCENARIOS)
              for i, c in enumerate(("SIC", "VIC"))}
    fig = plots.plot_tracking(series, list(SCENARIOS), ("SIC", "VIC"))
    top, bottom = fig.axes[:2], fig.axes[2:]
    for j, s in enumerate(SCENARIOS):
        _, ref = line(top[j], r"desired $x_{des}$")
        assert ref.tolist() == series[(s, "SIC")]["plant.x_des"].tolist()
        for c in ("SIC", "VIC"):
            df = series[(s, c)]
            assert line(top[j], c)[1].tolist() == df["plant.x"].tolist()
            assert line(bottom[j], c)[1] == pytest.approx(
                (df["plant.x"] - df["plant.x_des"]).to_numpy(), abs=1e-15)


def test_trajectory_plots_the_reference_and_the_waypoints():
    df = timeseries(1.0)
    fig = plots.plot_trajectory(df, "scenario1", waypoints=[(0.0, 0.0), (2.0, 0.6)])
    ax_x, ax_v = fig.axes
    assert line(ax_x, r"$x_{des}$")[1].tolist() == df["plant.x_des"].tolist()
    assert line(ax_x, "waypoints")[0].tolist() == [0.0, 2.0]
    assert line(ax_x, "waypoints")[1].tolist() == [0.0, 0.6]
    assert line(ax_v, r"$v_{des}$")[1].tolist() == df["plant.v_des"].tolist()


# -- the figures write_report saves -------------------------------------------------------

def test_write_report_saves_figures_of_the_ok_runs_and_the_seed_0_series(tmp_path,
                                                                          monkeypatch):
    batch = tmp_path / "batch"
    (batch / "timeseries").mkdir(parents=True)
    metrics = batch_metrics()
    metrics.to_csv(batch / "metrics.csv", index=False)
    saved_series = {}
    for n, row in enumerate(metrics.itertuples()):
        df = timeseries(1.0 + 0.5 * n)
        df.to_csv(batch / "timeseries" / f"{row.run_id}.csv", index=False)
        saved_series[row.run_id] = pd.read_csv(batch / "timeseries" / f"{row.run_id}.csv")
    figures = {}
    save = R._save

    def capture(fig, out_dir, filename):
        figures[filename] = fig
        return save(fig, out_dir, filename)

    monkeypatch.setattr(R, "_save", capture)
    R.write_report(str(batch), str(tmp_path / "out"))
    for filename, columns in (("fig4_3_average_forces.png", ("F_h_avg", "F_r_avg", "F_int_avg")),
                              ("fig4_5_energies.png", ("E_h", "E_r"))):
        for ax, s in zip(figures[filename].axes, SCENARIOS, strict=True):
            assert_bars_show(ax, [(plots.METRIC_LABELS[c], c) for c in columns],
                             scenario_of=lambda key, s=s: s, metric_of=lambda key: key[1])
    series = {(s, c): saved_series[f"{s}-{c}-0"] for s in SCENARIOS for c in ("SIC", "VIC")}
    check_force_profiles(figures["fig4_4_force_profiles.png"], series, SCENARIOS,
                         ("SIC", "VIC"))
