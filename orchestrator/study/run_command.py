"""``phri-cosim run``: one scenario with one controller, through the FMUs or in process.

Without ``--in-process`` the FMUs of the system (default: the shipped
``table_transport.ssp``) are stepped by the master; ``--check`` only prints the
pre-flight table; ``--export-ssp PATH`` writes the configured system (FMUs
included) and, without ``--out``, stops there. ``--out DIR`` receives
``timeseries.csv`` (+ ``timeseries.parquet`` with pyarrow), ``metrics.csv`` and
``run.json``. A failing FMU leaves ``DIR/FAILED`` (the error) and ``run.json``
(``"complete": false``), the rows recorded before the failure only with
``--save-partial`` (``timeseries.partial.csv``), and exits with status 3.
"""

import sys

from ..engine.errors import ConfigError
from ..engine.integration import parse_integration
from ..engine.simulate import parse_fmu_overrides, parse_record
from .inprocess import check_supported
from .metrics import METRIC_UNITS
from .parameters import parse_params


def run_command(args):
    from . import api

    params = parse_params(args.param)
    fmus = parse_fmu_overrides(args.fmu)
    if args.study == "planar":
        return _run_planar(args, params, fmus)
    integration = parse_integration(args.interface, args.solver, args.solver_option)
    common = {"system": args.system, "fmus": fmus, "algorithm": args.algorithm,
              "step": args.step, "start_time": args.start_time, "stop_time": args.stop_time}
    if integration is not None:
        if args.in_process:
            raise ConfigError("--interface, --solver and --solver-option apply to FMU runs "
                              "only: the in-process runner steps the Python cores without "
                              "FMI; drop --in-process or them")
        common["integration"] = integration
    if args.in_process and (args.check or args.export_ssp):
        raise ConfigError("--check and --export-ssp apply to the FMU system; drop --in-process")
    if args.check:
        report = api.check(args.scenario, args.controller, args.seed, params, **common)
        print(report.table())
        report.raise_for_errors()
        return 0
    if args.out is None:
        if args.export_ssp is None:
            raise ConfigError("phri-cosim run needs --out DIR (or --check, or --export-ssp PATH)")
        cfg = api.configure(args.scenario, args.controller, args.seed, params, **common)
        cfg.report.raise_for_errors()
        api.export_configured(cfg, args.export_ssp)
        print(f"wrote {args.export_ssp}")
        return 0
    if args.in_process:
        check_supported({"--system": args.system, "--fmu": bool(fmus),
                         "--algorithm": args.algorithm != "gauss-seidel",
                         "--input-file": args.input_file})
        result = api.run(args.scenario, args.controller, args.seed, params, step=args.step,
                         in_process=True, out=args.out, output_interval=args.output_interval,
                         record=parse_record(args.record), start_time=args.start_time,
                         stop_time=args.stop_time)
    else:
        result = api.run(args.scenario, args.controller, args.seed, params,
                         export_ssp=args.export_ssp, out=args.out, record=parse_record(args.record),
                         output_interval=args.output_interval, save_partial=args.save_partial,
                         input_file=args.input_file, **common)
    m, u = result.metrics, METRIC_UNITS
    print(f"{result.status}: {len(result.timeseries)} rows -> {args.out} "
          f"(ISE {m['ISE']:.4g} {u['ISE']}, F_int_avg {m['F_int_avg']:.4g} {u['F_int_avg']}, "
          f"efficiency {m['efficiency']:.4g})", file=sys.stdout)
    return 0


# the flags of a 1D run that a planar one does not take, and why
PLANAR_REFUSES = {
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


def _run_planar(args, params, fmus):
    from .planar.metrics import PLANAR_METRIC_UNITS
    from .planar.run import run_planar

    given = {"--system": args.system, "--algorithm": args.algorithm != "gauss-seidel",
             "--step": args.step, "--start-time": args.start_time,
             "--stop-time": args.stop_time, "--record": args.record,
             "--output-interval": args.output_interval, "--interface": args.interface,
             "--solver": args.solver, "--solver-option": args.solver_option,
             "--check": args.check, "--export-ssp": args.export_ssp,
             "--save-partial": args.save_partial, "--input-file": args.input_file}
    bad = [flag for flag, value in given.items() if value not in (None, False, [], ())]
    if bad:
        raise ConfigError(f"{bad[0]} does not apply to --study planar: "
                          f"{PLANAR_REFUSES[bad[0]]}")
    if args.out is None:
        raise ConfigError("phri-cosim run --study planar needs --out DIR")
    if args.in_process and fmus:
        raise ConfigError("--fmu needs the FMU runner; drop --in-process")
    run_id, metrics, series = run_planar(args.scenario, args.controller, args.seed, params,
                                         fmus=fmus, in_process=args.in_process, out=args.out)
    u = PLANAR_METRIC_UNITS
    print(f"ok: {len(series)} rows -> {args.out} (run_id {run_id}, ISE {metrics['ISE']:.4g} "
          f"{u['ISE']}, ISE_theta {metrics['ISE_theta']:.4g} {u['ISE_theta']}, efficiency "
          f"{metrics['efficiency']:.4g})")
    return 0
