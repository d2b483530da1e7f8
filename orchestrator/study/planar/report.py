"""``phri-cosim report DIR`` for a planar batch: top views, profiles, metric bars, GIFs.

``orchestrator.study.report.write_report`` hands a planar batch directory
(``batch.json`` says ``study = "planar"``, or ``metrics.csv`` has the planar
columns: ``orchestrator.study.planar.kind``) to :func:`write_planar_report`.
From ``metrics.csv`` (the ok rows) it
writes ``summary.csv`` (mean, std, n per strategy x scenario) and the metric bars;
for one run per strategy x scenario (seed 0, else the lowest seed) it draws the top
views and the force/heading profiles and, for one scenario (``corridor`` when the
batch has it), a GIF per strategy. Those runs' time series are read from
``DIR/timeseries`` (``batch --save-timeseries``) or recomputed with the planar
in-process runner, which the FMU runs equal bit for bit; ``index.md`` says which.
``index.md`` also names, per scenario, the best and the worst strategy by the
position and heading errors, from the batch's own means.
"""

import os
from pathlib import Path

import numpy as np
import pandas as pd

from controller_fmu.core.planar import STRATEGIES
from plant_fmu.core.planar.scenario import load_planar_scenario

from ...engine.errors import ConfigError
from ...engine.lazylog import Logger
from ..report import _batch_fixed, _batch_spec, representative_runs, run_params
from . import figures
from .inprocess import run_planar_in_process
from .metrics import PLANAR_METRIC_COLUMNS

log = Logger(__name__)

TIMESERIES_COLUMNS = ("time", "plant.x", "plant.y", "plant.theta", "plant.x_des",
                      "plant.y_des", "plant.theta_des", "plant.xh", "plant.yh", "plant.xr",
                      "plant.yr", "plant.F_h_x", "plant.F_h_y", "controller.F_r_n_cmd")
TABLE = ("ISE", "ISE_theta", "F_h_avg", "tau_h_avg", "F_int_avg", "tau_int_avg", "E_h",
         "efficiency", "final_pos_err", "final_theta_err", "path_dev", "success")
RANDOM = "random-"  # the label prefix of the generated tasks (random:SEED)
GIF_SCENARIO = "corridor"  # the scenario with both a translation and a turn


def _sources(batch_dir):
    """{CSV scenario label: loadable source} from batch.json's resolved scenarios."""
    out = {}
    for source in _batch_spec(batch_dir).get("scenarios") or []:
        try:
            out.setdefault(load_planar_scenario(str(source)).name, str(source))
        except (ValueError, OSError):
            continue
    return out


def _read_saved(batch_dir, run_id):
    base = os.path.join(batch_dir, "timeseries", str(run_id))
    for ext, reader in ((".parquet", pd.read_parquet), (".csv", pd.read_csv)):
        if os.path.isfile(base + ext):
            try:
                df = reader(base + ext)
            except Exception as exc:  # a torn or foreign file: recompute instead
                log.warning("cannot read %s (%s); recomputing the run", base + ext, exc)
                return None
            if all(c in df.columns for c in TIMESERIES_COLUMNS):
                return df
            log.warning("%s lacks planar columns; recomputing the run", base + ext)
    return None


def collect_series(batch_dir, metrics, scenarios, strategies):
    """({(scenario, strategy): time series}, provenance rows) for one run per pair."""
    fixed, sources = _batch_fixed(batch_dir), _sources(batch_dir)
    pairs = [(s, c) for s in scenarios for c in strategies]
    series, provenance = {}, []
    for (scenario, strategy), row in representative_runs(metrics, pairs).items():
        entry = {"scenario": scenario, "strategy": strategy, "seed": int(row["seed"]),
                 "run_id": str(row["run_id"]), "note": ""}
        df = _read_saved(batch_dir, row["run_id"])
        if df is not None:
            entry["source"] = "saved"
        else:
            try:
                df = run_planar_in_process(sources.get(scenario, scenario), strategy,
                                           int(row["seed"]), run_params(row, fixed))
                entry["source"] = "recomputed"
            except (ValueError, RuntimeError) as exc:
                entry["source"], entry["note"] = "failed", str(exc).splitlines()[0]
                log.warning("cannot recompute run %s: %s", row["run_id"], exc)
        if df is not None:
            series[(scenario, strategy)] = df
        provenance.append(entry)
    return series, provenance


def summarise(runs, scenarios, strategies):
    """Mean and std per (strategy, scenario), every pair present (NaN when it has no run)."""
    table = runs.rename(columns={"controller": "strategy"})
    summary = figures.summarise(table)
    full = pd.MultiIndex.from_product([strategies, scenarios], names=["strategy", "scenario"])
    summary = summary.reindex(full)
    counts = table.groupby(["strategy", "scenario"]).size().reindex(full).fillna(0)
    summary[("n", "")] = counts.astype(int)
    return summary


def verdicts(summary, scenarios, strategies):
    """Per scenario: (best, worst, score) strategy by the relative pose error, from the means.

    ISE is in m² s and ISE_theta in rad² s, which cannot be added; each is divided by its
    mean over the strategies of the scenario, and the two dimensionless ratios are summed
    (``score``: 2.0 is the average strategy; lower is better)."""
    out = {}
    for s in scenarios:
        ise = {c: summary.loc[(c, s), ("ISE", "mean")] for c in strategies}
        theta = {c: summary.loc[(c, s), ("ISE_theta", "mean")] for c in strategies}
        ok = [c for c in strategies if np.isfinite(ise[c]) and np.isfinite(theta[c])]
        if not ok:
            continue
        ise_ref = float(np.mean([ise[c] for c in ok]))
        theta_ref = float(np.mean([theta[c] for c in ok]))
        score = {c: (ise[c] / ise_ref if ise_ref > 0 else 0.0)
                 + (theta[c] / theta_ref if theta_ref > 0 else 0.0) for c in ok}
        out[s] = (min(score, key=score.get), max(score, key=score.get), score)
    return out


def _fmt(mean, sd):
    if not np.isfinite(mean):
        return "-"
    return f"{mean:.3g} ± {sd:.2g}" if np.isfinite(sd) else f"{mean:.3g}"


def write_planar_report(batch_dir, out_dir, metrics):
    """Write the planar report into ``out_dir``; return the path of its ``index.md``.

    ``metrics``: the batch's metric rows (``report.load_metrics``)."""
    missing = [c for c in PLANAR_METRIC_COLUMNS if c not in metrics.columns]
    if missing:
        raise ConfigError(f"{os.path.join(batch_dir, 'metrics.csv')!r} lacks the planar "
                          f"column(s) {', '.join(missing)}; expected a planar batch's CSV")
    runs = metrics[metrics["status"] == "ok"]
    if runs.empty:
        raise ConfigError(f"{batch_dir!r}: no run of the batch finished ok; nothing to report")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    present = list(dict.fromkeys(runs["scenario"]))
    randoms = sorted((s for s in present if str(s).startswith(RANDOM)),
                     key=lambda s: int(s[len(RANDOM):]) if s[len(RANDOM):].isdigit() else -1)
    scenarios = [s for s in figures.SCENARIOS if s in present] + [
        s for s in present if s not in figures.SCENARIOS and s not in randoms]
    names = set(runs["controller"])
    strategies = [c for c in STRATEGIES if c in names]
    if not strategies:
        raise ConfigError(f"{batch_dir!r}: the ok runs name no planar strategy "
                          f"({', '.join(STRATEGIES)}) in their 'controller' column")
    runs = runs[runs["controller"].isin(strategies)]
    summary = summarise(runs, scenarios + randoms, strategies)
    summary.to_csv(out / "summary.csv")
    series, provenance = collect_series(batch_dir, metrics, scenarios, strategies)

    drawn = []  # (title, file name, caption)
    tops = [s for s in scenarios if any((s, c) in series for c in strategies)]
    for path in figures.top_views(series, out, tops, strategies):
        drawn.append((f"Top view, {path.stem[4:]}", path.name,
                      "The table's outline every second (solid; the reference's dashed), "
                      "the human's grasp (solid line), the robot's (dotted), the reference "
                      "centre (black)."))
    if tops:
        path = figures.profiles(series, out, tops, strategies)
        drawn.append(("Force and heading profiles", path.name,
                      "|F_h| of the human, the robot's lateral force command and the heading "
                      "error over time, one run per strategy."))
    if scenarios:
        path = figures.metric_bars(summary, out, scenarios, strategies)
        drawn.append(("Metrics", path.name, "Mean ± standard deviation over the seeds "
                      "(log scale except the efficiency; dashed: the success limits)."))
    gif_scenario = GIF_SCENARIO if GIF_SCENARIO in tops else (tops[0] if tops else None)
    gifs = []
    for strategy in strategies:
        if (gif_scenario, strategy) in series:
            gif = out / f"{gif_scenario}_{strategy}.gif"
            figures.animation(series[(gif_scenario, strategy)], gif,
                              figures.COLOURS[strategy], f"{gif_scenario}: {strategy}")
            gifs.append(gif.name)

    text = _page(batch_dir, metrics, summary, scenarios, strategies, drawn, gifs, provenance)
    text += _success_page(runs, scenarios, randoms, strategies)
    index = out / "index.md"
    index.write_text(text, encoding="utf-8")
    return str(index)


def effort_comparison(runs, scenarios, strategies):
    """Per scenario and strategy: (success rate, mean F_h_avg, the lowest mean F_h_avg among
    the other strategies that succeed on every run of the scenario, or NaN)."""
    table = runs.groupby(["scenario", "controller"])[["success", "F_h_avg"]].mean()
    out = {}
    for s in scenarios:
        for c in strategies:
            if (s, c) not in table.index:
                continue
            rate, effort = table.loc[(s, c)]
            others = [table.loc[(s, o), "F_h_avg"] for o in strategies
                      if o != c and (s, o) in table.index and table.loc[(s, o), "success"] == 1.0]
            out[(s, c)] = (float(rate), float(effort), min(others) if others else float("nan"))
    return out


def _success_page(runs, scenarios, randoms, strategies):
    """The success section: criteria, per strategy x scenario, and the random tasks."""
    lines = ["", "## Success", "",
             "A run succeeds when the final pose error is at most 0.10 m and 0.10 rad, the "
             "peak deviation from the intended path (`path_dev`, docs/planar.md) at most "
             "0.25 m, and it did not diverge. Human effort is F_h_avg (3.4); 'best other' is "
             "the lowest mean F_h_avg among the other strategies that succeed on every run of "
             "the scenario.", ""]
    if scenarios:
        lines += ["| scenario | strategy | success rate | path_dev (m) | final (m, rad) | "
                  "F_h_avg (N) | best other F_h_avg (N) |", "| --- | --- | --- | --- | --- | "
                  "--- | --- |"]
        compare = effort_comparison(runs, scenarios, strategies)
        means = runs.groupby(["scenario", "controller"])[
            ["path_dev", "final_pos_err", "final_theta_err"]].mean()
        for (s, c), (rate, effort, best) in compare.items():
            m = means.loc[(s, c)]
            lines.append(f"| {s} | {c} | {rate:.0%} | {m['path_dev']:.3g} | "
                         f"{m['final_pos_err']:.3g}, {m['final_theta_err']:.3g} | {effort:.3g} | "
                         f"{'-' if not np.isfinite(best) else f'{best:.3g}'} |")
    if randoms:
        rand = runs[runs["scenario"].isin(randoms)]
        lines += ["", f"### Random tasks ({len(randoms)} generated, `random:SEED`)", "",
                  "| strategy | runs | success | diverged | path_dev median (m) | "
                  "path_dev max (m) | F_h_avg mean (N) | failing tasks |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for c in strategies:
            r = rand[rand["controller"] == c]
            if r.empty:
                continue
            failing = sorted(set(r.loc[r["success"] != 1.0, "scenario"]),
                             key=lambda s: int(s[len(RANDOM):]) if s[len(RANDOM):].isdigit()
                             else -1)
            shown = ", ".join(failing[:12]) + (" ..." if len(failing) > 12 else "")
            lines.append(f"| {c} | {len(r)} | {r['success'].mean():.0%} | "
                         f"{int(r['diverged'].sum())} | {r['path_dev'].median():.3g} | "
                         f"{r['path_dev'].max():.3g} | {r['F_h_avg'].mean():.3g} | "
                         f"{shown or '-'} |")
    return "\n".join(lines) + "\n"


def _page(batch_dir, metrics, summary, scenarios, strategies, drawn, gifs, provenance):
    ok = int((metrics["status"] == "ok").sum())
    lines = ["# Planar study report", "",
             f"Batch `{batch_dir}`: {len(metrics)} runs, {ok} ok. Strategies: "
             f"{', '.join(strategies)}; scenarios: {', '.join(scenarios)}. Metrics as defined "
             "in docs/planar.md; mean ± standard deviation over the ok runs (seeds); "
             "`summary.csv` has the numbers.", "",
             "## Which strategy resolves the ambiguity where", "",
             "Best and worst strategy per scenario by the relative pose error "
             "ISE / mean ISE + ISE_theta / mean ISE_theta (each over the scenario's "
             "strategies, so metres and radians are not added; 2.0 is the average "
             "strategy), from this batch's means:", "",
             "| scenario | best | worst | relative pose error per strategy |",
             "| --- | --- | --- | --- |"]
    for s, (best, worst, score) in verdicts(summary, scenarios, strategies).items():
        each = ", ".join(f"{c} {v:.2f}" for c, v in score.items())
        lines.append(f"| {s} | {best} | {worst} | {each} |")
    lines += ["", "## Metrics", "",
              "| scenario | strategy | n | " + " | ".join(TABLE) + " |",
              "| --- | --- | --- | " + " | ".join("---" for _ in TABLE) + " |"]
    for s in scenarios:
        for c in strategies:
            row = summary.loc[(c, s)]
            cells = [_fmt(row[(m, "mean")], row[(m, "std")]) for m in TABLE]
            lines.append(f"| {s} | {c} | {int(row[('n', '')])} | " + " | ".join(cells) + " |")
    lines += ["", "## Figures", ""]
    for title, name, caption in drawn:
        lines += [f"### {title}", "", f"![{title}]({name})", "", caption, ""]
    if gifs:
        lines += ["### Animations", "", " ".join(f"![{g}]({g})" for g in gifs), ""]
    lines += ["## Runs behind the time-series figures", "",
              "| scenario | strategy | seed | run_id | series | note |",
              "| --- | --- | --- | --- | --- | --- |"]
    for p in provenance:
        lines.append(f"| {p['scenario']} | {p['strategy']} | {p['seed']} | {p['run_id']} | "
                     f"{p['source']} | {p['note']} |")
    failed = metrics[metrics["status"] != "ok"]
    if not failed.empty:
        lines += ["", "## Failed runs", "", "| run_id | scenario | strategy | seed | status |",
                  "| --- | --- | --- | --- | --- |"]
        for _, r in failed.iterrows():
            lines.append(f"| {r['run_id']} | {r['scenario']} | {r['controller']} | "
                         f"{r['seed']} | {r['status']} |")
    return "\n".join(lines) + "\n"
