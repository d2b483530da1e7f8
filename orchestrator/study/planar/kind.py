"""The planar study (the table in the plane, ``docs/planar.md``) as a study kind.

Its spec, runners and metrics are in :mod:`orchestrator.study.planar.batch`, its
one-run path in :mod:`orchestrator.study.planar.run`, its report in
:mod:`orchestrator.study.planar.report` (imported only when a report is written).
"""

from ..kinds import StudyKind
from .batch import (
    PlanarBatchSpec,
    PlanarFMURunner,
    PlanarInProcessRunner,
    planar_run_metrics,
    planar_runner_spec,
)
from .metrics import PLANAR_METRIC_UNITS

# the flags of a 1D run that a planar one does not take, and why
REFUSES = {
    "--system": "it runs the shipped planar system; swap its FMUs with --fmu",
    "--algorithm": "it runs Gauss-Seidel, controller first",
    "--step": "the planar cores step at the controller period controller.Ts",
    "--start-time": "it runs the whole scenario",
    "--stop-time": "it runs the whole scenario",
    "--record": "it records every output",
    "--output-interval": "it records every communication point",
    "--interface": "the planar FMUs are co-simulation FMUs",
    "--solver": "the planar FMUs are co-simulation FMUs",
    "--solver-option": "the planar FMUs are co-simulation FMUs",
    "--check": "not for a planar run",
    "--export-ssp": "the planar system is orchestrator/study/data/planar_table.ssp",
    "--save-partial": "not for a planar run",
    "--input-file": "the planar FMUs' inputs are all connected",
}


def run(request):
    """One planar run of a :class:`~orchestrator.study.kinds.RunRequest`; returns the
    line ``phri-cosim run`` prints."""
    from ...engine.errors import ConfigError
    from .run import run_planar

    if request.out is None:
        raise ConfigError("phri-cosim run --study planar needs --out DIR")
    if request.in_process and request.fmus:
        raise ConfigError("--fmu needs the FMU runner; drop --in-process")
    run_id, metrics, series = run_planar(request.scenario, request.controller, request.seed,
                                         request.params, fmus=request.fmus,
                                         in_process=request.in_process, out=request.out,
                                         parquet=request.parquet)
    u = PLANAR_METRIC_UNITS
    return (f"ok: {len(series)} rows -> {request.out} (run_id {run_id}, ISE "
            f"{metrics['ISE']:.4g} {u['ISE']}, ISE_theta {metrics['ISE_theta']:.4g} "
            f"{u['ISE_theta']}, efficiency {metrics['efficiency']:.4g})")


def _write_report(batch_dir, out_dir, metrics):
    from .report import write_planar_report
    return write_planar_report(batch_dir, out_dir, metrics)


def _listing(topic):
    """This kind's rows of ``phri-cosim list scenarios|controllers``."""
    if topic == "scenarios":
        from plant_fmu.core.planar.scenario import load_planar_scenario, shipped_planar_scenarios

        return [(name, f"{s.duration:g}", str(len(s.waypoints)), s.description or "")
                for name in shipped_planar_scenarios()
                for s in [load_planar_scenario(name)]]
    if topic == "controllers":
        from controller_fmu.core.planar.params import STRATEGIES

        return [(name, "(a strategy)", "") for name in STRATEGIES]
    return []


KIND = StudyKind(
    name="planar",
    description="the table in the plane: planar scenarios and strategies (docs/planar.md)",
    spec=PlanarBatchSpec,
    runners={"planar-fmu": PlanarFMURunner, "planar-in-process": PlanarInProcessRunner},
    runner_spec=planar_runner_spec,
    run_metrics=planar_run_metrics,
    write_report=_write_report,
    run=run,
    refuses=REFUSES,
    recognises=lambda header: "ISE_theta" in header,
    listing=_listing,
)
