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
                         "--algorithm": args.algorithm != "gauss-seidel"})
        result = api.run(args.scenario, args.controller, args.seed, params, step=args.step,
                         in_process=True, out=args.out, output_interval=args.output_interval,
                         record=parse_record(args.record), start_time=args.start_time,
                         stop_time=args.stop_time)
    else:
        result = api.run(args.scenario, args.controller, args.seed, params,
                         export_ssp=args.export_ssp, out=args.out, record=parse_record(args.record),
                         output_interval=args.output_interval, save_partial=args.save_partial,
                         **common)
    m, u = result.metrics, METRIC_UNITS
    print(f"{result.status}: {len(result.timeseries)} rows -> {args.out} "
          f"(ISE {m['ISE']:.4g} {u['ISE']}, F_int_avg {m['F_int_avg']:.4g} {u['F_int_avg']}, "
          f"efficiency {m['efficiency']:.4g})", file=sys.stdout)
    return 0
