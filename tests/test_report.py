"""The report: figure functions on synthetic results, write_report, the CLI verb, errors.

Metric tables here are synthetic (no simulation); one test recomputes two runs
of a 0.3 s scenario to cover the in-process regeneration path.
"""

import json
import os
import re

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.container import BarContainer

from orchestrator.cli import main
from orchestrator.engine.errors import ConfigError
from orchestrator.study import plots
from orchestrator.study.claims import verdict
from orchestrator.study.metrics import METRIC_COLUMNS
from orchestrator.study.report import evaluate_claims, load_metrics, write_report

CONTROLLERS = ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
SCENARIOS = ("scenario1", "scenario2")
# per controller, a value ordered as the thesis's Chapter 4 says (SIC worst, VIC+IFC best)
BASE = {"SIC": 1.0, "VIC": 0.6, "SIC+IFC": 0.8, "VIC+IFC": 0.5}


def synthetic_metrics(seeds=2, controllers=CONTROLLERS, scenarios=SCENARIOS, failed=True):
    rows = []
    for s_i, s in enumerate(scenarios):
        for c in controllers:
            for seed in range(seeds):
                f = BASE[c] * (1.0 + 0.02 * seed) * (1 + 2 * s_i)
                row = {"run_id": f"{s}-{c}-{seed}", "scenario": s, "controller": c,
                       "seed": seed}
                row.update({m: f for m in METRIC_COLUMNS})
                row["efficiency"] = 1.0 - 0.5 * f / (1 + 2 * s_i)
                row["relative_effort"] = 1.0 + f
                row.update({"status": "ok", "controller.b0": 20.0, "wall_time": 0.1})
                rows.append(row)
    if failed:
        rows.append({**rows[0], "run_id": "bad", "seed": 99, "ISE": np.nan,
                     "status": "FMUError: doStep returned fmi2Error"})
    return pd.DataFrame(rows)


def synthetic_timeseries(scale=1.0, n=21):
    t = np.linspace(0.0, 2.0, n)
    x_des = 0.5 * (1 - np.cos(np.pi * t / 2))
    return pd.DataFrame({
        "time": t, "plant.x": x_des * (1 + 0.1 * scale), "plant.v": np.gradient(x_des, t),
        "plant.v_meas": np.gradient(x_des, t), "plant.F_h": 10 * np.sin(np.pi * t),
        "plant.F_r_meas": -scale * 5 * np.sin(np.pi * t + 0.3),
        "plant.F_r_act": -scale * 5 * np.sin(np.pi * t + 0.3), "plant.x_des": x_des,
        "plant.v_des": np.gradient(x_des, t)})


def row_labels(ax):
    return [t.get_text() for t in ax.texts if t.get_rotation() == 90]


def sd_labels(ax):
    return [t.get_text() for t in ax.texts if t.get_text().startswith(plots.SD_NOTE)]


def n_bars(ax):
    return sum(len(c) for c in ax.containers if isinstance(c, BarContainer))


def write_batch(tmp_path, metrics, timeseries=True):
    d = tmp_path / "batch"
    d.mkdir()
    metrics.to_csv(d / "metrics.csv", index=False)
    if timeseries:
        (d / "timeseries").mkdir()
        for rid in metrics["run_id"]:
            synthetic_timeseries().to_csv(d / "timeseries" / f"{rid}.csv", index=False)
    return d


# ---------------------------------------------------------------------------
# figure functions

def test_figures_use_agg_canvas():
    fig = plots.plot_tracking_errors(synthetic_metrics())
    assert isinstance(fig.canvas, FigureCanvasAgg)


def test_tracking_errors_bars_and_labels():
    fig = plots.plot_tracking_errors(synthetic_metrics())
    axes = fig.axes
    assert len(axes) == 4  # 2 scenarios x (ISE, ITSE)
    assert [n_bars(ax) for ax in axes] == [4, 4, 4, 4]
    assert [t.get_text() for t in axes[0].get_xticklabels()] == list(CONTROLLERS)
    assert axes[0].get_ylabel().startswith("ISE") and axes[1].get_ylabel().startswith("ITSE")
    # the metric heads its column once; each row is labelled with its scenario
    assert [ax.get_title() for ax in axes] == ["ISE (3.1)", "ITSE (3.2)", "", ""]
    assert row_labels(axes[0]) == ["scenario1"] and row_labels(axes[2]) == ["scenario2"]


def test_bars_are_means_of_ok_runs_with_sd_error_bars():
    m = synthetic_metrics(seeds=3)
    fig = plots.plot_tracking_errors(m)
    bars = next(c for c in fig.axes[0].containers if isinstance(c, BarContainer))
    ok = m[(m.status == "ok") & (m.scenario == "scenario1") & (m.controller == "SIC")]
    assert bars.patches[0].get_height() == pytest.approx(ok["ISE"].mean())
    # the error bar spans mean +- sd (ddof = 1)
    segments = bars.errorbar.lines[2][0].get_segments()
    lo, hi = segments[0][0][1], segments[0][1][1]
    assert hi - lo == pytest.approx(2 * ok["ISE"].std(ddof=1))


@pytest.mark.parametrize("func, series, ylabel", [
    (plots.plot_average_forces, [r"human $\overline{|F_h|}$", r"robot $\overline{|F_r|}$",
                                 r"internal $\overline{|F_{int}|}$"], "average force (N)"),
    (plots.plot_energies, [r"human $E_h$", r"robot $E_r$"], "energy (J)"),
])
def test_grouped_bar_figures(func, series, ylabel):
    fig = func(synthetic_metrics())
    assert len(fig.axes) == 2
    for ax in fig.axes:
        assert n_bars(ax) == 4 * len(series)
        assert ax.get_ylabel() == ylabel
        assert [t.get_text() for t in ax.get_legend().get_texts()] == series


def test_effort_efficiency_figure():
    fig = plots.plot_effort_efficiency(synthetic_metrics())
    assert len(fig.axes) == 4
    assert [n_bars(ax) for ax in fig.axes] == [4, 4, 4, 4]
    assert fig.axes[0].get_ylabel() == r"$E_h\,/\,E_r$"
    # the dotted line at 1 is labelled (equal effort)
    [one] = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == r"$E_h = E_r$"]
    assert list(one.get_ydata()) == [1.0, 1.0]
    assert fig.axes[1].get_ylabel() == "efficiency"
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0].startswith("a) relative effort") and titles[1].startswith("b) efficiency")
    assert titles[2:] == ["", ""]  # a) and b) head the columns once, not every row
    assert row_labels(fig.axes[0]) == ["scenario1"] and row_labels(fig.axes[2]) == ["scenario2"]


def test_every_panel_writes_its_largest_sd_once_so_tiny_seed_spreads_are_readable():
    """Not a "±0.00016" on every bar: one note per panel, its largest sd over the bars."""
    m = synthetic_metrics(seeds=3, failed=False)
    fig = plots.plot_tracking_errors(m)
    ok = m[m.scenario == "scenario1"]
    largest = ok.groupby("controller")["ISE"].std(ddof=1).max()
    assert sd_labels(fig.axes[0]) == [f"{plots.SD_NOTE}{largest:.2g}"]
    assert [len(sd_labels(ax)) for ax in fig.axes] == [1, 1, 1, 1]
    assert not [t for ax in fig.axes for t in ax.texts if t.get_text().startswith("±")]
    fig = plots.plot_average_forces(m)
    forces = ok.groupby("controller")[["F_h_avg", "F_r_avg", "F_int_avg"]].std(ddof=1)
    assert sd_labels(fig.axes[0]) == [f"{plots.SD_NOTE}{forces.to_numpy().max():.2g}"]


def test_internal_force_figure_actual_and_normalised():
    m = synthetic_metrics()
    fig = plots.plot_internal_force(m)
    a, b = fig.axes
    assert n_bars(a) == n_bars(b) == 8  # 4 controllers x 2 scenarios
    assert "internal force (N)" in a.get_ylabel() and "normalised" in b.get_ylabel()
    runs, refs = plots.normalised_internal_force(m)
    assert refs == {"scenario1": "SIC", "scenario2": "SIC"}
    sic = runs[runs.controller == "SIC"].groupby("scenario")["F_int_norm"].mean()
    assert np.allclose(sic, 1.0)


def test_subset_of_controllers_and_one_seed():
    m = synthetic_metrics(seeds=1, controllers=("VIC", "SIC"), failed=False)
    fig = plots.plot_tracking_errors(m)
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["SIC", "VIC"]
    assert n_bars(fig.axes[0]) == 2
    plots.plot_internal_force(m)  # n = 1: no sd, still drawn


def test_time_series_figures():
    series = {(s, c): synthetic_timeseries(1.0 if c == "SIC" else 0.5)
              for s in SCENARIOS for c in ("SIC", "VIC")}
    fig = plots.plot_tracking(series)
    assert len(fig.axes) == 4
    top = fig.axes[0]
    assert [ln.get_label() for ln in top.get_lines()] == [r"desired $x_{des}$", "SIC", "VIC"]
    assert top.get_ylabel() == "position (m)"
    fig = plots.plot_force_profiles(series)
    assert len(fig.axes) == 4
    assert fig.axes[0].get_title() == "scenario1, SIC"
    # one legend below the panels (none inside, where it could cover a trace), naming the
    # robot's actual force as the caption does
    assert all(ax.get_legend() is None for ax in fig.axes)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [
        r"internal $F_{int}$ (2.40)", r"human $F_h$", r"robot $F_r$ (actual)"]
    fig = plots.plot_trajectory(series[("scenario1", "SIC")], "scenario1", [(0, 0), (2, 1)])
    assert [ax.get_ylabel() for ax in fig.axes] == ["position (m)", "velocity (m/s)"]
    assert [t.get_text() for t in fig.axes[1].get_legend().get_texts()] == [r"$v_{des}$"]


# ---------------------------------------------------------------------------
# write_report and the CLI

def read(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def figure_refs(index_text):
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", index_text)


def test_write_report_with_saved_timeseries(tmp_path):
    batch = write_batch(tmp_path, synthetic_metrics())
    out = tmp_path / "out"
    text = read(write_report(str(batch), str(out)))
    pngs = sorted(f for f in os.listdir(out) if f.endswith(".png"))
    assert len(pngs) == 9  # 3.1, 3.2, 4.1-4.7
    refs = figure_refs(text)
    assert sorted(refs) == pngs  # every figure file is embedded, nothing dangling
    for number in ("3.1", "3.2", "4.1", "4.2", "4.3", "4.4", "4.5", "4.6", "4.7"):
        assert f"Figure {number}" in text
    assert "recomputed" not in text and "saved" in text
    # metric table: one row per controller x scenario, mean ± sd, failed run not counted
    table = [ln for ln in text.splitlines()
             if ln.startswith("| scenario1 | SIC |") and "±" in ln]
    assert len(table) == 1 and "| 2 |" in table[0]
    assert "1 failed" in text and "FMUError" in text
    assert os.path.isfile(out / "summary.csv")
    # the claims that do not hold on the mean, listed once per verdict, linked to claims.md
    listed = re.findall(r"^- \[`([^`]+)`\]\(([^)]+)\), ", text, re.M)
    table = text[text.index("| claim | figure | statement |"):]
    assert listed and len(listed) == table.count("**does not hold**")
    for cid, _ in listed:
        [row] = [ln for ln in table.splitlines() if ln.startswith(f"| `{cid}` |")]
        assert "**does not hold**" in row
    assert all(os.path.normpath(out / link).endswith(os.path.join("docs", "claims.md"))
               and os.path.isfile(os.path.normpath(out / link)) for _, link in listed)


def test_write_report_recomputes_missing_timeseries(tmp_path):
    # a scenario file, named "short" in the CSV; batch.json records its resolved path
    scenario = tmp_path / "short.toml"
    scenario.write_text('name = "short"\nduration = 0.3\nwaypoints = [[0.0, 0.0], [0.3, 0.05]]\n')
    m = synthetic_metrics(seeds=1, controllers=("SIC", "VIC"), scenarios=("short",),
                          failed=False)
    batch = write_batch(tmp_path, m, timeseries=False)
    (batch / "batch.json").write_text(json.dumps(
        {"spec": {"scenarios": [str(scenario)], "fixed": {"controller.b0": 20.0}}}))
    out = tmp_path / "out"
    text = read(write_report(str(batch), str(out)))
    assert "Recomputed by this report" in text and "run_in_process" in text
    assert text.count("| recomputed |") == 2
    pngs = sorted(f for f in os.listdir(out) if f.endswith(".png"))
    assert "fig4_1_tracking.png" in pngs and "fig4_4_force_profiles.png" in pngs
    assert sorted(figure_refs(text)) == pngs


def test_hex_run_ids_stay_strings(tmp_path):
    m = synthetic_metrics(seeds=1, failed=False)
    m["run_id"] = [f"{i:04d}e{i:011d}" for i in range(len(m))]  # float-looking hex ids
    batch = write_batch(tmp_path, m, timeseries=True)
    text = read(write_report(str(batch), str(tmp_path / "out")))
    assert text.count("| saved |") == 4 and "`0000e00000000000`" in text


def test_unrecomputable_run_skips_time_series_figures(tmp_path):
    m = synthetic_metrics(seeds=1, scenarios=("no_such_scenario",), failed=False)
    batch = write_batch(tmp_path, m, timeseries=False)
    out = tmp_path / "out"
    text = read(write_report(str(batch), str(out)))
    pngs = sorted(f for f in os.listdir(out) if f.endswith(".png"))
    assert "fig4_1_tracking.png" not in pngs and "fig4_2_ise_itse.png" in pngs
    assert sorted(figure_refs(text)) == pngs
    assert "failed: " in text and "Not drawn" in text


def test_cli_report(tmp_path, capsys):
    batch = write_batch(tmp_path, synthetic_metrics(), timeseries=True)
    out = tmp_path / "out"
    assert main(["report", str(batch), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out / "index.md")


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_cli_report_format_and_progress(tmp_path, capsys, fmt):
    """--format pdf|svg: every figure in that format, linked from index.md, no PNG; the
    progress names each figure on stderr; two reports of one batch give the same bytes."""
    batch = write_batch(tmp_path, synthetic_metrics(), timeseries=True)
    files = {}
    for out in (tmp_path / "a", tmp_path / "b"):
        assert main(["report", str(batch), "--out", str(out), "--format", fmt]) == 0
        files[out.name] = sorted(f for f in os.listdir(out) if f.endswith(f".{fmt}"))
        assert len(files[out.name]) == 9
        assert not [f for f in os.listdir(out) if f.endswith(".png")]
        assert sorted(figure_refs(read(out / "index.md"))) == files[out.name]
    err = capsys.readouterr().err
    assert "report: 9 files done" in err and f"fig4_7_internal_force.{fmt}" in err
    for name in files["a"]:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_cli_report_dpi(tmp_path):
    from PIL import Image

    batch = write_batch(tmp_path, synthetic_metrics(), timeseries=True)
    sizes = {}
    for dpi in (60, 120):
        out = tmp_path / f"d{dpi}"
        assert main(["report", str(batch), "--out", str(out), "--dpi", str(dpi),
                     "--quiet"]) == 0
        with Image.open(out / "fig4_2_ise_itse.png") as im:
            sizes[dpi] = im.size
    assert sizes[120][0] == pytest.approx(2 * sizes[60][0], rel=0.05)
    assert main(["report", str(batch), "--out", str(tmp_path / "x"), "--dpi", "0"]) == 2


def test_claims_on_ordered_data():
    """Synthetic metrics scale with BASE per controller, so the orderings are known."""
    from orchestrator.study.claims import CLAIMS

    results = evaluate_claims(synthetic_metrics(seeds=3))
    by = {(r["id"], r["scenario"]): r for r in results}
    assert verdict(by[("4.2-ise-vic", "scenario1")]) == "holds (3/3 seeds)"
    assert verdict(by[("4.3-fint-lowest-vic-ifc", "scenario2")]) == "holds (3/3 seeds)"
    assert verdict(by[("4.5-eh-vic-ifc-slightly", "scenario1")]).startswith("**does not hold**")
    # every per-scenario claim is reported for every scenario, failing ones included
    per = [c for c in CLAIMS if not c.cross]
    assert {(c.id, s) for c in per for s in SCENARIOS} <= set(by)
    # no time series given: the two time-series claims are n/a, not dropped
    assert by[("4.1-overshoot", "scenario1")]["mean"] is None


def test_cross_scenario_claims_for_any_scenario_names():
    """Scenarios named by file, not scenario1/2: pairs come from peak reference speed."""
    m = synthetic_metrics(seeds=2, scenarios=("slow", "fast", "medium"))
    results = evaluate_claims(m, speeds={"slow": 0.3, "fast": 1.2, "medium": 0.7})
    pairs = {r["scenario"] for r in results if "->" in r["scenario"]}
    assert pairs == {"slow -> fast", "slow -> medium", "medium -> fast"}
    r = next(r for r in results if r["id"] == "4.7-fint-harder-SIC"
             and r["scenario"] == "slow -> fast")
    # synthetic F_int grows with the scenario's position in the list (1 + 2 s_i): slow < fast
    assert r["mean"] is True and r["held"] == r["total"] == 2


# ---------------------------------------------------------------------------
# errors

def test_missing_directory_and_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_metrics(str(tmp_path / "nope"))
    with pytest.raises(ConfigError, match="metrics.csv.*not found.*phri-cosim batch"):
        write_report(str(tmp_path), str(tmp_path / "out"))


@pytest.mark.parametrize("content, match", [
    ("", "is empty"),
    (",".join(synthetic_metrics().columns) + "\n", "no rows"),
    ("run_id,scenario\nx,scenario1\n", "lacks column.*controller"),
])
def test_bad_metrics_csv(tmp_path, content, match):
    (tmp_path / "metrics.csv").write_text(content)
    with pytest.raises(ConfigError, match=match):
        write_report(str(tmp_path), str(tmp_path / "out"))


def test_no_ok_runs(tmp_path):
    m = synthetic_metrics(seeds=1, failed=False)
    m["status"] = "timeout after 5 s"
    m.to_csv(tmp_path / "metrics.csv", index=False)
    with pytest.raises(ConfigError, match="none with status 'ok'.*--retry-failed"):
        load_metrics(str(tmp_path))


def test_cli_empty_metrics_exit_2(tmp_path, capsys):
    (tmp_path / "metrics.csv").write_text("")
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "is empty" in capsys.readouterr().err


def test_reductions_read_as_signed_percentages():
    """'−22.2 % (SIC → VIC)', not a bare difference in the metric's unit ('SIC -> VIC -22.16')."""
    from orchestrator.study.claims import _change

    assert _change(100.0, 77.84) == "\u221222.2 %"
    assert _change(-10.0, -5.0) == "+50.0 %"  # relative to the magnitude before
    assert _change(0.0, 2.0) == "+2 (from 0)"
