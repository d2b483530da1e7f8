"""The thesis's study, the table carried along a line, as a study kind (``1d``).

Its parts live in the study package itself: the spec
(:class:`~orchestrator.study.batch.spec.BatchSpec`), the runners
(:mod:`orchestrator.study.batch.runners`), the metrics (3.1)-(3.8)
(:mod:`orchestrator.study.metrics`), the report (:mod:`orchestrator.study.report`)
and the one-run API (:mod:`orchestrator.study.api`). This module names them for the
registry (:mod:`orchestrator.study.kinds`).
"""

from ..engine.errors import ConfigError
from .kinds import StudyKind
from .metrics import METRIC_UNITS, metrics_from_timeseries

RUNNERS = "orchestrator.study.batch.runners"


def runner_spec(runner, spec, ship=False):
    """(runner, options) sent to every run host (picklable), and the FMUs for batch.json."""
    from .batch.runners import FMURunner
    from .batch.spec import BatchSpecError
    from .inprocess import check_supported

    if runner == "in-process":
        check_supported({"the spec's 'system'": spec.system is not None,
                         "the spec's 'algorithm'": spec.algorithm != "gauss-seidel",
                         "[fmus] and --fmu": bool(spec.fmus)}, error=BatchSpecError)
        return ("in-process", {}), {}
    options, fmus = FMURunner.prepare(spec, ship=ship)
    return ("fmu", options), fmus


def run(request):
    """One run of a :class:`~orchestrator.study.kinds.RunRequest`; returns the line that
    ``phri-cosim run`` prints (``--check`` prints the pre-flight table itself)."""
    from . import api

    common = {"system": request.system, "fmus": request.fmus, "algorithm": request.algorithm,
              "step": request.step, "start_time": request.start_time,
              "stop_time": request.stop_time}
    if request.integration is not None:
        if request.in_process:
            raise ConfigError("--interface, --solver and --solver-option apply to FMU runs "
                              "only: the in-process runner steps the Python cores without "
                              "FMI; drop --in-process or them")
        common["integration"] = request.integration
    if request.in_process and (request.check or request.export_ssp):
        raise ConfigError("--check and --export-ssp apply to the FMU system; drop --in-process")
    args = (request.scenario, request.controller, request.seed, request.params)
    if request.check:
        report = api.check(*args, **common)
        print(report.table())
        report.raise_for_errors()
        return None
    if request.out is None:
        if request.export_ssp is None:
            raise ConfigError("phri-cosim run needs --out DIR (or --check, or --export-ssp PATH)")
        cfg = api.configure(*args, **common)
        cfg.report.raise_for_errors()
        api.export_configured(cfg, request.export_ssp)
        return f"wrote {request.export_ssp}"
    output = {"out": request.out, "record": request.record,
              "output_interval": request.output_interval, "parquet": request.parquet}
    if request.in_process:
        from .inprocess import check_supported

        check_supported({"--system": request.system, "--fmu": bool(request.fmus),
                         "--algorithm": request.algorithm != "gauss-seidel",
                         "--input-file": request.input_file})
        result = api.run(*args, step=request.step, in_process=True,
                         start_time=request.start_time, stop_time=request.stop_time, **output)
    else:
        result = api.run(*args, export_ssp=request.export_ssp, save_partial=request.save_partial,
                         input_file=request.input_file, stream=True, **output, **common)
    m, u = result.metrics, METRIC_UNITS
    return (f"{result.status}: {result.rows} rows -> {request.out} "
            f"(ISE {m['ISE']:.4g} {u['ISE']}, F_int_avg {m['F_int_avg']:.4g} {u['F_int_avg']}, "
            f"efficiency {m['efficiency']:.4g})")


def _write_report(batch_dir, out_dir, metrics):
    from .report import write_line_report
    return write_line_report(batch_dir, out_dir, metrics)


KIND = StudyKind(
    name="1d",
    description="the table along a line: the thesis's scenarios and controllers",
    spec="orchestrator.study.batch.spec:BatchSpec",  # imported by a batch, not by a run
    runners={"fmu": f"{RUNNERS}:FMURunner", "in-process": f"{RUNNERS}:InProcessRunner"},
    runner_spec=runner_spec,
    run_metrics=lambda df, cfg: metrics_from_timeseries(df),
    metrics_read_tables=True,  # metrics_from_timeseries reads columns and to_numpy
    write_report=_write_report,
    run=run,
)
