"""``phri-cosim report DIR --out DIR``: the thesis's figures and an index page from a batch.

Input is a batch directory as the batch engine writes it:

- ``DIR/metrics.csv`` — one row per run (``run_id, scenario, controller, seed``,
  the metrics of (3.1)-(3.8), ``status``, swept ``COMPONENT.VARIABLE``
  parameters, wall time). Only rows with ``status == "ok"`` count.
- ``DIR/timeseries/RUN_ID.csv`` or ``RUN_ID.parquet`` (optional, ``--save-timeseries``).
- ``DIR/batch.json`` (optional): its ``spec.fixed`` table is reused when a run
  has to be recomputed.

Output in ``--out``: one PNG per figure (Figures 3.1, 3.2, 4.1-4.7),
``summary.csv`` (flat: ``scenario``, the grid's parameters, ``controller``, then
``METRIC_mean``, ``METRIC_sd``, ``METRIC_n``) and ``index.md``, which embeds the
figures, the metric table (mean ± sd) and the Chapter 4 orderings with their verdicts.
A grid batch is reported per grid point (``orchestrator.study.grid``).

The bar figures (4.2, 4.3, 4.5-4.7) and the table come from ``metrics.csv``
alone. The time-series figures (3.1, 3.2, 4.1, 4.4) need one run per controller
x scenario (seed 0, or the lowest seed the batch has). When the batch saved no
time series for that run, :func:`regenerate_timeseries` recomputes it with the
in-process reference runner — the only place the report simulates anything —
and ``index.md`` lists every run so recomputed.
"""

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.errors import ConfigError
from ..engine.lazylog import Logger
from . import figure_output, grid, kinds, plots
from .parameters import parse_value

log = Logger(__name__)

ID_COLUMNS = ("run_id", "scenario", "controller", "seed", "status")
REQUIRED_METRICS = ("ISE", "ITSE", "F_r_avg", "F_h_avg", "F_int_avg", "E_r", "E_h", "efficiency")
PARAM_PREFIXES = ("plant.", "controller.")
TIMESERIES_COLUMNS = ("time", "plant.x", "plant.x_des", "plant.v", "plant.v_des", "plant.F_h",
                      "plant.F_r_act")
TABLE_COLUMNS = ("ISE", "ITSE", "F_h_avg", "F_r_avg", "F_int_avg", "E_h", "E_r",
                 "relative_effort", "efficiency")
DPI = 120


# ---------------------------------------------------------------------------
# reading the batch

def load_metrics(batch_dir):
    """All rows of ``batch_dir/metrics.csv``, checked; raises ConfigError when unusable."""
    path = os.path.join(batch_dir, "metrics.csv")
    if not os.path.isdir(batch_dir):
        raise ConfigError(f"batch directory {batch_dir!r} does not exist; "
                          "give the --out directory of a `phri-cosim batch` run")
    if not os.path.isfile(path):
        raise ConfigError(f"{path!r} not found; run `phri-cosim batch SPEC.toml "
                          f"--out {batch_dir}` first")
    try:
        metrics = pd.read_csv(path, dtype={"run_id": str})
    except pd.errors.EmptyDataError:
        raise ConfigError(f"{path!r} is empty; the batch has recorded no run yet") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path!r} is not a readable CSV file: {exc}") from None
    missing = [c for c in ID_COLUMNS + REQUIRED_METRICS if c not in metrics.columns]
    if missing:
        raise ConfigError(f"{path!r} lacks column(s) {', '.join(missing)}; expected "
                          "the batch engine's metric CSV (docs/interfaces.md, 'Output files')")
    if metrics.empty:
        raise ConfigError(f"{path!r} has a header but no rows; the batch has "
                          "recorded no run yet")
    metrics["scenario"] = metrics["scenario"].astype(str)
    metrics["controller"] = metrics["controller"].astype(str)
    metrics["status"] = metrics["status"].fillna("").astype(str)
    if "relative_effort" not in metrics.columns:
        with np.errstate(divide="ignore", invalid="ignore"):
            metrics["relative_effort"] = metrics["E_h"] / metrics["E_r"]
    n_ok = int((metrics["status"] == "ok").sum())
    if n_ok == 0:
        raise ConfigError(f"{path!r} has {len(metrics)} run(s) and none with status "
                          f"'ok' (first status: {metrics['status'].iloc[0]!r}); fix the "
                          "failing runs and rerun the batch with --retry-failed")
    return metrics


def param_columns(metrics):
    """The ``COMPONENT.VARIABLE`` parameter columns of a metric CSV."""
    return [c for c in metrics.columns if str(c).startswith(PARAM_PREFIXES)]


def swept_columns(metrics):
    """Parameter columns with more than one value among the ok runs (a grid)."""
    runs = plots.ok_runs(metrics)
    return [c for c in param_columns(runs) if runs[c].nunique(dropna=False) > 1]


def _batch_spec(batch_dir):
    """``spec`` of ``batch.json`` (the batch engine's record of the spec), or {}."""
    path = os.path.join(batch_dir, "batch.json")
    try:
        with open(path, encoding="utf-8") as fh:
            info = json.load(fh)
    except (OSError, ValueError):
        return {}
    spec = info.get("spec") if isinstance(info, dict) else None
    return spec if isinstance(spec, dict) else {}


def _batch_fixed(batch_dir):
    """``spec.fixed`` of ``batch.json`` (parameters every run shares), or {}."""
    fixed = _batch_spec(batch_dir).get("fixed")
    return dict(fixed) if isinstance(fixed, dict) else {}


def scenario_sources(batch_dir):
    """{CSV scenario label: loadable source} from ``batch.json``'s resolved ``spec.scenarios``.

    The metric CSV names a scenario by its ``name``; a scenario read from a file
    can only be reloaded through the file's path, which batch.json records.
    """
    from plant_fmu.core.scenario import load_scenario

    out = {}
    for source in _batch_spec(batch_dir).get("scenarios") or []:
        try:
            out.setdefault(load_scenario(str(source)).name, str(source))
        except (ValueError, OSError):
            continue
    return out


def _python_value(value):
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return parse_value(str(value))


def run_params(row, fixed=None):
    """The C.V parameters of one metric row (NaN cells dropped), over ``fixed``."""
    params = dict(fixed or {})
    for col, value in row.items():
        if str(col).startswith(PARAM_PREFIXES) and not (
                isinstance(value, float) and math.isnan(value)):
            params[str(col)] = _python_value(value)
    return params


def representative_runs(metrics, pairs, seed=0):
    """For each (scenario, controller): the ok row with ``seed`` (else the lowest seed)."""
    runs = plots.ok_runs(metrics)
    chosen = {}
    for s, c in pairs:
        rows = runs[(runs["scenario"] == s) & (runs["controller"] == c)]
        if rows.empty:
            continue
        exact = rows[rows["seed"] == seed]
        rows = exact if not exact.empty else rows.sort_values("seed")
        chosen[(s, c)] = rows.iloc[0]
    return chosen


def read_timeseries(batch_dir, run_id):
    """The saved time series of ``run_id`` under ``batch_dir/timeseries/``, or None."""
    base = os.path.join(batch_dir, "timeseries", str(run_id))
    for ext, reader in ((".parquet", pd.read_parquet), (".csv", pd.read_csv),
                        (".csv.gz", pd.read_csv)):
        if os.path.isfile(base + ext):
            try:
                df = reader(base + ext)
            except ImportError as exc:
                raise ConfigError(f"reading {base + ext!r} needs pyarrow "
                                  f"(pip install pyarrow): {exc}") from None
            except Exception as exc:  # a torn or foreign file: fall back to recomputing
                log.warning("cannot read %s (%s); recomputing the run", base + ext, exc)
                return None
            missing = [c for c in TIMESERIES_COLUMNS if c not in df.columns]
            if missing:
                log.warning("%s lacks %s; recomputing the run", base + ext, ", ".join(missing))
                return None
            return df
    return None


def saved_timeseries(batch_dir, metrics, skip=()):
    """{run_id: time series} of every ok run whose series the batch saved (not in ``skip``):
    the time-series claims are then checked on every seed, not only on the figures' runs."""
    out = {}
    if not os.path.isdir(os.path.join(batch_dir, "timeseries")):
        return out
    for run_id in plots.ok_runs(metrics)["run_id"].astype(str):
        if run_id in skip:
            continue
        df = read_timeseries(batch_dir, run_id)
        if df is not None:
            out[run_id] = df
    return out


def regenerate_timeseries(row, fixed=None, scenario_source=None, population=False):
    """Recompute one batch run's time series in process: THE ONE PLACE THE REPORT SIMULATES.

    Used only for the few runs the time-series figures need when the batch kept
    no time series. Runs ``orchestrator.study.inprocess.run_in_process`` with the
    run's scenario (``scenario_source`` when the CSV's label is not loadable by
    itself), controller, seed and parameters (``fixed`` from batch.json
    overridden by the row's parameter columns, and the seed's virtual human when the
    batch drew one per seed, ``human_population``). The in-process runner is the
    reference implementation the FMU loop is tested against, so the curves match
    the batch's runs up to the FMU-vs-in-process tolerance.
    """
    from .inprocess import run_in_process

    scenario = scenario_source or str(row["scenario"])
    params = run_params(row, fixed)
    if population:  # the batch drew a virtual human per seed: draw the same one again
        from .population import with_human

        params = with_human(params, int(row["seed"]))
    return run_in_process(scenario, str(row["controller"]), int(row["seed"]), params)


def collect_timeseries(batch_dir, metrics, pairs, seed=0):
    """Time series for ``pairs``: saved ones when present, else recomputed.

    Returns ``(series_by_run, provenance)``; provenance is a list of dicts
    (scenario, controller, seed, run_id, source in {"saved", "recomputed",
    "failed"}, note).
    """
    fixed = _batch_fixed(batch_dir)
    population = bool(_batch_spec(batch_dir).get("human_population"))
    sources = scenario_sources(batch_dir)
    series, provenance = {}, []
    for key, row in representative_runs(metrics, pairs, seed).items():
        entry = {"scenario": key[0], "controller": key[1], "seed": int(row["seed"]),
                 "run_id": str(row["run_id"]), "note": ""}
        df = read_timeseries(batch_dir, row["run_id"])
        if df is not None:
            entry["source"] = "saved"
        else:
            try:
                df = regenerate_timeseries(row, fixed, sources.get(key[0]), population)
                entry["source"] = "recomputed"
            except (ValueError, RuntimeError) as exc:  # ConfigError, core parameter errors
                entry["source"], entry["note"] = "failed", str(exc).splitlines()[0]
                log.warning("cannot recompute run %s: %s", row["run_id"], exc)
        if df is not None:
            series[key] = df
        provenance.append(entry)
    return series, provenance


# ---------------------------------------------------------------------------
# the claim catalogue (orchestrator/study/claims.py)

def scenario_speeds(batch_dir, scenarios):
    """{scenario: complexity of its reference (``claims.jerk_cost``)} for those the report can
    load; the cross-scenario claims order scenarios by it."""
    from .claims import jerk_cost

    sources = scenario_sources(batch_dir)
    speeds = {}
    for s in scenarios:
        try:
            speeds[s] = jerk_cost(sources.get(s, s))
        except (ValueError, OSError):
            log.warning("scenario %s cannot be loaded: its cross-scenario claims are skipped", s)
    return speeds


def evaluate_claims(metrics, speeds=None, series_by_run_id=None):
    """Every claim of the catalogue on the ok runs (see ``claims.evaluate``).

    ``series_by_run_id``: time series the report has, for the time-series claims.
    """
    from . import claims

    runs = plots.ok_runs(metrics)
    if series_by_run_id:
        runs = claims.add_timeseries_metrics(runs, series_by_run_id)
    if speeds is None:
        speeds = {}
        for s in plots.scenarios_in(runs):
            try:
                speeds[s] = claims.jerk_cost(s)
            except (ValueError, OSError):
                continue
    return claims.evaluate(runs, speeds)


def _claims_table(results):
    from . import claims

    return claims.markdown(results)


# ---------------------------------------------------------------------------
# the page

def _fmt(mean, sd):
    if not np.isfinite(mean):
        return "–"
    if not np.isfinite(sd):
        return f"{mean:.3g}"
    return f"{mean:.3g} ± {sd:.2g}"


def metric_table(summary, scenarios, controllers):
    """Markdown table: mean ± sd per controller x scenario."""
    head = "| scenario | controller | n | " + " | ".join(TABLE_COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (3 + len(TABLE_COLUMNS))]
    for s in scenarios:
        for c in controllers:
            if (s, c) not in summary.index:
                continue
            r = summary.loc[(s, c)]
            cells = [_fmt(r[(m, "mean")], r[(m, "sd")]) for m in TABLE_COLUMNS]
            lines.append(f"| {plots.scenario_label(s)} | {c} | {int(r[('ISE', 'n')])} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def _safe(name):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "scenario"


def _save(fig, out_dir, filename):
    """Save ``fig`` in the report's format (``figure_output``); returns the file's name."""
    return figure_output.save(fig, os.path.join(out_dir, filename), DPI).name


def _timeseries_controllers(controllers):
    """Figures 4.1 and 4.4 compare SIC and VIC; without them, the first two present."""
    pick = [c for c in ("SIC", "VIC") if c in controllers]
    return tuple(pick) if pick else tuple(controllers[:2])


def write_report(batch_dir, out_dir, output=None):
    """The report of a batch of any study kind into ``out_dir``; returns index.md's path.

    Raises ConfigError when ``batch_dir`` has no usable ``metrics.csv``. The batch's
    kind (``orchestrator.study.kinds.of_batch``) writes it: the 1D study
    :func:`write_line_report`, the planar one ``orchestrator.study.planar.report``.
    ``output``: a ``figure_output.FigureOutput`` (format, dpi, progress); default PNG.
    """
    metrics = load_metrics(batch_dir)
    kind = kinds.of_batch(_batch_spec(batch_dir).get("study"), list(metrics.columns))
    import matplotlib.style

    # one style for every figure of every kind (orchestrator/study/data/phri.mplstyle)
    with figure_output.writing(output), matplotlib.style.context(plots.STYLE):
        return kind.write_report(batch_dir, out_dir, metrics)


def write_line_report(batch_dir, out_dir, metrics):
    """Write the 1D study's figures, ``summary.csv`` and ``index.md`` into ``out_dir``
    from the batch's ``metrics`` (:func:`load_metrics`); return index.md's path."""
    os.makedirs(out_dir, exist_ok=True)
    runs = plots.ok_runs(metrics)
    # a grid batch: bars, table and claims per (scenario, grid point); time series at one point
    swept = grid.swept_parameters(runs, param_columns(runs))
    points = grid.grid_points(runs, swept)
    ts_runs = grid.runs_at(runs, points[0])
    ts_note = f"grid point 1 of {len(points)}: {grid.point_text(points[0])}" if swept else ""
    grid.flat_summary(runs, TABLE_COLUMNS, ["scenario", *swept, "controller"],
                      plots.CONTROLLER_ORDER).to_csv(
        os.path.join(out_dir, "summary.csv"), index=False)
    unfaceted = runs
    runs = grid.facet_runs(runs, swept, plots.scenario_label)
    scenarios, controllers = plots.scenarios_in(runs), plots.controllers_in(runs)
    summary = plots.summarize(runs, list(TABLE_COLUMNS))

    sources = scenario_sources(batch_dir)
    ts_controllers = _timeseries_controllers(controllers)
    ts_scenarios = plots.scenarios_in(ts_runs)
    pairs = [(s, c) for s in ts_scenarios for c in ts_controllers]
    series, provenance = collect_timeseries(batch_dir, ts_runs, pairs)

    figures = []  # (thesis number, title, filename or None, caption)

    for k, s in enumerate(ts_scenarios, start=1):
        number = f"3.{k}" if k <= 2 else f"3.{k} (extra scenario)"
        df = next((series[(s, c)] for c in ts_controllers if (s, c) in series), None)
        filename = None
        if df is not None:
            waypoints = _waypoints(sources.get(s, s))
            filename = _save(plots.plot_trajectory(df, s, waypoints, note=ts_note), out_dir,
                             f"fig3_{k}_trajectory_{_safe(plots.scenario_label(s))}.png")
        figures.append((number, f"minimum-jerk reference, {plots.scenario_label(s)}",
                        filename, "The human's reference position and velocity; dots are the "
                        "scenario's waypoints."))

    have_ts = [s for s in ts_scenarios if any((s, c) in series for c in ts_controllers)]
    vs = " vs ".join(ts_controllers)
    if have_ts:
        fn41 = _save(plots.plot_tracking(series, have_ts, ts_controllers, note=ts_note), out_dir,
                     "fig4_1_tracking.png")
    else:
        fn41 = None
    figures.append(("4.1", f"Position tracking, {vs}", fn41,
                    "Table position against the human's reference (top) and the tracking "
                    "error (bottom), one run per controller (seed "
                    f"{_seeds(provenance)}{', ' + ts_note if ts_note else ''})."))
    figures.append(("4.2", "ISE and ITSE", _save(plots.plot_tracking_errors(runs), out_dir,
                                                 "fig4_2_ise_itse.png"),
                    "Integral of the squared (3.1) and time-weighted squared (3.2) position "
                    "error."))
    figures.append(("4.3", "Average forces", _save(plots.plot_average_forces(runs), out_dir,
                                                   "fig4_3_average_forces.png"),
                    "Average |F_h| (3.4), |F_r| (3.3) and internal force |F_int| (3.5)."))
    fn44 = (_save(plots.plot_force_profiles(series, have_ts, ts_controllers, note=ts_note),
                  out_dir, "fig4_4_force_profiles.png") if have_ts else None)
    figures.append(("4.4", f"Force profiles, {vs}", fn44,
                    "Human force F_h and the robot's actual force F_r on the table; the "
                    "grey band is the internal force |F_int| of (2.40)"
                    + (f"; {ts_note}." if ts_note else ".")))
    figures.append(("4.5", "Energies", _save(plots.plot_energies(runs), out_dir,
                                             "fig4_5_energies.png"),
                    "Energy spent by the human E_h (3.7) and the robot E_r (3.6)."))
    figures.append(("4.6", "Relative effort and efficiency",
                    _save(plots.plot_effort_efficiency(runs), out_dir,
                          "fig4_6_effort_efficiency.png"),
                    "a) E_h / E_r (below 1: the robot does more of the work); b) efficiency "
                    "(3.8)."))
    figures.append(("4.7", "Internal force across scenarios",
                    _save(plots.plot_internal_force(runs), out_dir,
                          "fig4_7_internal_force.png"),
                    "a) average internal force; b) the same normalised by SIC's mean in the "
                    "same scenario (SIC = 1)."))

    lead_pairs = [(s, c) for s in ts_scenarios for c in controllers]
    more = [pair for pair in lead_pairs if pair not in series]
    extra, extra_provenance = collect_timeseries(batch_dir, ts_runs, more) if more else ({}, [])
    leading = leadership_section({**series, **extra}, ts_scenarios, controllers, ts_note,
                                 extra_provenance)

    run_ids = {p["run_id"]: key for key in series for p in provenance
               if (p["scenario"], p["controller"]) == key}
    series_by_id = {rid: series[key] for rid, key in run_ids.items()}
    series_by_id.update(saved_timeseries(batch_dir, unfaceted, skip=series_by_id))
    speeds = scenario_speeds(batch_dir, plots.scenarios_in(unfaceted))
    if swept:
        results = _grid_claims(unfaceted, points, speeds, series_by_id)
    else:
        results = evaluate_claims(runs, speeds, series_by_id)
    text = _page(batch_dir, metrics, runs, summary, scenarios, controllers, figures,
                 provenance, results, grid_lines=grid.grid_section(swept, points, ts_note),
                 leading=leading, out_dir=out_dir)
    path = os.path.join(out_dir, "index.md")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


def _grid_claims(runs, points, speeds, series_by_run_id):
    """The claims of a grid batch, evaluated within each grid point: a per-scenario result is
    labelled with its facet (as the bars are), a cross-scenario one with its grid point."""
    out = []
    for k, point in enumerate(points, start=1):
        label = grid.point_label(point, k, len(points))
        for r in evaluate_claims(grid.runs_at(runs, point), speeds, series_by_run_id):
            if "->" in r["scenario"]:
                out.append({**r, "scenario": f"{r['scenario']} ({label})"})
            else:
                out.append({**r, "scenario": f"{plots.scenario_label(r['scenario'])}, {label}"})
    return out


def _waypoints(scenario):
    """The scenario's waypoints for Figure 3.x markers, or None if it cannot be loaded."""
    try:
        from plant_fmu.core.scenario import load_scenario

        return [tuple(p) for p in load_scenario(scenario).waypoints]
    except (ValueError, OSError):
        return None


def _seeds(provenance):
    seeds = sorted({p["seed"] for p in provenance})
    return ", ".join(map(str, seeds)) if seeds else "–"


def leadership_section(series, scenarios, controllers, note="", provenance=()):
    """Markdown lines: each partner's driving and braking work and the table's lead per phase
    (``orchestrator.study.leadership``), one run per scenario x controller."""
    from .leadership import follow_lag_from_timeseries, leadership_from_timeseries

    head = ["scenario", "controller", "W_h drive", "W_h brake", "W_r drive", "W_r brake",
            "min human net per transport", "max robot net per transport", "lead acc",
            "lead dec", "lead hold", "mean lead acc", "mean lead dec", "mean lead hold",
            "follow lag s"]
    lines = ["## Who leads: work split and lead per phase", "",
             "One run per scenario x controller (the runs listed above"
             + (f"; {note}" if note else "") + "). Driving (braking) work: the sum of a "
             "partner's positive (negative) work F v over the steps, J. The human leads by "
             "the energy condition of docs/who-leads.md when the robot's net work is at most "
             "zero in every transport (a move and the hold after it). Lead: d (x - x_des), d the "
             "move's direction, in m; positive means the table is ahead of the human's "
             "reference. Largest and mean lead in the accelerate, decelerate and hold phases. "
             "Follow lag: the delay of the part of the robot's force that copies the human's, "
             "its damping taken out (positive: the robot follows).",
             ""]
    if provenance:
        lines += ["Runs not listed above, for this table only:", ""]
        lines += [f"- {plots.scenario_label(p['scenario'])} {p['controller']} seed {p['seed']} "
                  f"`{p['run_id']}`: {p['source']}" + (f" ({p['note']})" if p["note"] else "")
                  for p in provenance]
        lines.append("")
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for s in scenarios:
        for c in controllers:
            if (s, c) not in series:
                continue
            m = leadership_from_timeseries(series[(s, c)])
            cells = [f"{m[k]:.1f}" for k in ("W_h_drive", "W_h_brake", "W_r_drive",
                                              "W_r_brake")]
            cells += [f"{m['W_h_net_min']:+.1f}", f"{m['W_r_net_max']:+.1f}"]
            cells += [f"{m[k]:+.3f}" for k in ("lead_acc", "lead_dec", "lead_hold",
                                                "lead_acc_mean", "lead_dec_mean",
                                                "lead_hold_mean")]
            cells.append(f"{follow_lag_from_timeseries(series[(s, c)])[0]:+.2f}")
            lines.append(f"| {plots.scenario_label(s)} | {c} | " + " | ".join(cells) + " |")
    return lines + [""]


def _page(batch_dir, metrics, runs, summary, scenarios, controllers, figures, provenance,
          claims, grid_lines=(), leading=(), out_dir=None):
    n_failed = len(metrics) - len(runs)
    out = ["# phri-cosim report", "",
           f"Batch: `{os.path.abspath(batch_dir)}` — {len(metrics)} run(s), {len(runs)} ok, "
           f"{n_failed} failed. Scenarios: "
           f"{', '.join(map(plots.scenario_label, plots.scenarios_in(metrics)))}; "
           f"controllers: {', '.join(controllers)}.", "",
           "Bars are the mean over the ok runs of each controller × scenario"
           + (" × grid point" if grid_lines else "") + "; error bars are one sample standard "
           "deviation over seeds, too small to see in some panels: each panel's corner gives "
           "its largest sd, and the metric table below every one.", ""]
    out += list(grid_lines)
    if n_failed:
        bad = metrics[metrics["status"] != "ok"]
        out += ["Failed runs (not counted):", ""]
        out += [f"- `{r.run_id}` {r.scenario} {r.controller} seed {r.seed}: {r.status}"
                for r in bad.head(20).itertuples()]
        if len(bad) > 20:
            out.append(f"- … and {len(bad) - 20} more")
        out.append("")

    out += ["## Time series used by Figures 3.1, 3.2, 4.1 and 4.4", ""]
    recomputed = [p for p in provenance if p["source"] == "recomputed"]
    if recomputed:
        out += ["**Recomputed by this report.** The batch kept no time series for these runs, "
                "so the report re-ran them in process with "
                "`orchestrator.study.inprocess.run_in_process(scenario, controller, seed, params)` "
                "(the run's own scenario, controller, seed and parameters). This is the only "
                "computation the report does; every bar and table entry comes from "
                "`metrics.csv`.", ""]
    elif provenance and all(p["source"] == "saved" for p in provenance):
        out += ["All from the batch's saved time series (`timeseries/`); the report computed "
                "nothing.", ""]
    out += ["| scenario | controller | seed | run_id | source |", "| --- | --- | --- | --- | --- |"]
    for p in provenance:
        source = p["source"] + (f": {p['note']}" if p["note"] else "")
        out.append(f"| {plots.scenario_label(p['scenario'])} | {p['controller']} | {p['seed']} "
                   f"| `{p['run_id']}` | {source} |")
    out.append("")

    out += ["## Figures", ""]
    for number, title, filename, caption in figures:
        out.append(f"### Figure {number}: {title}")
        out.append("")
        if filename:
            out += [f"![Figure {number}: {title}]({filename})", "", caption, ""]
        else:
            out += ["*Not drawn: no time series available for this figure (see above).*", ""]

    out += ["## Metrics (mean ± sd over seeds)", "",
            metric_table(summary, scenarios, controllers), "",
            "Units: ISE m²·s, ITSE m²·s², forces N, energies J; relative_effort = E_h / E_r "
            "and efficiency (3.8) are ratios.", ""]
    out += list(leading)
    from .claims import summary_counts

    everywhere, on_mean, total = summary_counts(claims)
    out += ["## The claims of Chapters 4 and 5", "",
            "Every claim of the catalogue (`orchestrator/study/claims.py`, docs/claims.md), "
            "checked on the means and, in brackets, seed by seed (runs of the same seed "
            "paired). Cross-scenario claims (Figure 4.7) compare each pair of scenarios, the "
            "less complex first (the integrated squared jerk of the reference, "
            "docs/claims.md). The time-series claims (overshoot, force lag, agreement and the "
            "internal force of (2.41)) use every run whose time series the batch saved, and "
            "the runs listed above. "
            f"Holding on the mean: {on_mean} of {total}; on the mean and every seed: "
            f"{everywhere} of {total}.", ""]
    out += _failing_claims(claims, out_dir)
    out += [_claims_table(claims), ""]
    return "\n".join(out)


CLAIMS_DOC = Path(__file__).resolve().parents[2] / "docs" / "claims.md"


def _failing_claims(claims, out_dir):
    """The short list of claims that do not hold on the mean, each linked to docs/claims.md
    (where the catalogue quotes it and says why it may not hold with this model)."""
    failing = [r for r in claims if r["mean"] is not None and not r["mean"]]
    if not failing:
        return []
    target = (os.path.relpath(CLAIMS_DOC, os.path.abspath(out_dir)) if CLAIMS_DOC.is_file()
              and out_dir else None)
    lines = [f"Not holding on the mean ({len(failing)}):", ""]
    for r in failing:
        name = f"[`{r['id']}`]({target})" if target else f"`{r['id']}` (docs/claims.md)"
        lines.append(f"- {name}, {plots.scenario_label(r['scenario'])}: {r['statement']} "
                     f"({r['detail']})")
    return lines + [""]
