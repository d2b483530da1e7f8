"""``phri-cosim run --study planar``: one planar run, through the FMUs or in process.

The run is a one-run planar batch's (``orchestrator.study.planar.batch``): the same
validation of the scenario, strategy and parameters, the same ``run_id``, runner and
metrics, so a batch of the same configuration finds it under the same id. It is
written as ``phri-cosim run`` writes a 1D run: ``DIR/timeseries.csv`` (and
``.parquet`` with ``--parquet``), ``DIR/metrics.csv`` (the planar metric columns),
``DIR/metrics.units.json`` and ``DIR/run.json``; a failed run leaves ``DIR/FAILED``
and ``run.json`` only.
"""

import json
import os
import time
from pathlib import Path

from ...engine import outdir
from ...engine.errors import ConfigError
from ...engine.recording import write_timeseries
from ..batch.runners import make_runner, one_line
from ..batch.spec import check_parameter
from ..record import json_number, metric_units, metrics_row, package_versions, utc_now
from .batch import PlanarBatchSpec, planar_run_metrics, planar_runner_spec
from .inprocess import build_planar_cores
from .metrics import PLANAR_METRIC_UNITS

FILES = ("timeseries.csv", "timeseries.parquet", "metrics.csv", "metrics.units.json",
         "FAILED", "run.json")


SET_BY = {"plant.seed": "--seed", "plant.scenario": "--scenario",
          "controller.strategy": "--controller"}  # what a run's own arguments set


def planar_run_config(scenario, strategy, seed=0, params=None, fmus=None, in_process=False):
    """(spec, RunConfig, runner kind) of one planar run; a ``ConfigError`` names a bad
    input (a refused parameter value included: the cores are built once first)."""
    for address, value in dict(params or {}).items():
        if address in SET_BY:
            raise ConfigError(f"--param {address}: a planar run sets it with "
                              f"{SET_BY[address]}")
        check_parameter(address, value, f"--param {address}", True,
                        PlanarBatchSpec.known_parameters, {})
    spec = PlanarBatchSpec.from_dict(
        {"study": "planar", "scenarios": [scenario], "strategies": [strategy],
         "seeds": [seed], "fixed": dict(params or {}), "fmus": dict(fmus or {})},
        where="phri-cosim run --study planar", base_dir=os.getcwd())
    kind = spec.runner_kind("in-process" if in_process else "fmu")
    (cfg,) = spec.runs(kind)
    # the cores first: a value they refuse is bad input (a ConfigError), not a failed run
    build_planar_cores(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params)
    return spec, cfg, kind


def run_planar(scenario, strategy, seed=0, params=None, *, fmus=None, in_process=False,
               out=None, parquet=False):
    """Run one planar configuration; returns (run_id, metrics, time series).

    ``strategy``: per-axis, caster or classifier; ``params``: planar
    ``COMPONENT.VARIABLE`` values; ``fmus``: ``{"plant": path}`` to swap an FMU. Bad
    input raises a ``ConfigError`` before anything runs. With ``out`` the run is written
    there (module docstring), a failed one too, before its error (an ``FMUError``) is
    raised.
    """
    spec, cfg, kind = planar_run_config(scenario, strategy, seed, params, fmus, in_process)
    (kind, options), fmu_info = planar_runner_spec(kind, spec)
    runner = make_runner(kind, options)
    start = time.perf_counter()
    series, error, metrics = None, None, {}
    try:
        series = runner.run(cfg)
        metrics = {k: float(v) for k, v in planar_run_metrics(series, cfg).items()}
    except Exception as exc:  # written down first, raised below
        error = exc
    finally:
        runner.close()
    status = "ok" if error is None else one_line(error)
    if out is not None:
        record = {"run_id": cfg.run_id, "study": spec.study, "runner": kind, "status": status,
                  "complete": error is None, "rows": 0 if series is None else len(series),
                  "config": {"scenario": cfg.scenario, "scenario_source": cfg.scenario_source,
                             "strategy": cfg.controller, "seed": cfg.seed,
                             "params": cfg.params},
                  "fmus": fmu_info, "metrics": {k: json_number(v) for k, v in metrics.items()},
                  "metric_units": metric_units(PLANAR_METRIC_UNITS),
                  "versions": package_versions(), "elapsed_s": time.perf_counter() - start,
                  "created": utc_now()}
        row = metrics_row(cfg.run_id, cfg.scenario, cfg.controller, cfg.seed, metrics, status,
                          {a: cfg.params.get(a) for a in spec.parameter_columns},
                          columns=spec.metric_columns)
        _write(Path(out), record, row, series, parquet)
    if error is not None:
        raise error
    return cfg.run_id, metrics, series


def _write(out, record, row, series, parquet=False):
    with outdir.claim(out, "run"):  # the API's guard (held already under the command line)
        _write_files(out, record, row, series, parquet)


def _write_files(out, record, row, series, parquet=False):
    import pandas as pd

    for stale in FILES:
        (out / stale).unlink(missing_ok=True)
    if series is not None:
        files = (write_timeseries(series, out, parquet=parquet)
                 + ["metrics.csv", "metrics.units.json"])
        pd.DataFrame([row]).to_csv(out / "metrics.csv", index=False)
        (out / "metrics.units.json").write_text(json.dumps(record["metric_units"], indent=2)
                                                + "\n")
    else:
        (out / "FAILED").write_text(f"{record['status']}\n")
        files = ["FAILED"]
    record["files"] = files + ["run.json"]
    (out / "run.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
