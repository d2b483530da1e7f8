"""``phri-cosim run``: one scenario with one controller, through the FMUs or in process.

Without ``--in-process`` the FMUs of the system (default: the shipped
``table_transport.ssp``) are stepped by the master; ``--check`` only prints the
pre-flight table; ``--export-ssp PATH`` writes the configured system (FMUs
included) and, without ``--out``, stops there. ``--out DIR`` receives
``timeseries.csv`` (written as the run goes, a chunk of rows at a time; with
``--parquet`` also ``timeseries.parquet``), ``metrics.csv`` and ``run.json``. A
failing FMU leaves ``DIR/FAILED`` (the error) and ``run.json``
(``"complete": false``), the rows recorded before the failure only with
``--save-partial`` (``timeseries.partial.csv``), and exits with status 3.
"""

import sys

from ..engine import outdir
from ..engine.errors import ConfigError
from ..study import kinds
from .flags import add_force_flag, add_simulation_flags, watched


def add_parser(subparsers):
    p = subparsers.add_parser("run", help="run one scenario with one controller (the table study)",
                              description="Run one scenario with one controller through the "
                                          "FMUs (or the Python cores with --in-process); writes "
                                          "DIR/timeseries.csv, DIR/metrics.csv and DIR/run.json.")
    p.add_argument("--system", metavar="SSP",
                   help="SSP archive or SSD file (default: the shipped table_transport.ssp)")
    p.add_argument("--scenario", required=True,
                   help="shipped scenario name (phri-cosim list scenarios) or TOML file")
    p.add_argument("--controller", required=True,
                   help="SIC, VIC, SIC+IFC or VIC+IFC; with --study planar the strategy: "
                        "per-axis, caster or classifier")
    p.add_argument("--seed", type=int, default=0, help="noise seed (plant.seed), default 0")
    p.add_argument("--study", choices=kinds.names(), default=kinds.DEFAULT,
                   help="the table along a line (default) or in the plane (docs/planar.md: "
                        "the shipped planar system, its planar scenarios and strategies)")
    add_simulation_flags(p)
    p.add_argument("--in-process", action="store_true",
                   help="step the pure-Python cores directly (the reference runner), no FMI")
    p.add_argument("--check", action="store_true", help="only run the pre-flight check")
    p.add_argument("--export-ssp", metavar="PATH", help="write the configured system as an .ssp")
    p.add_argument("--parquet", action="store_true",
                   help="also write DIR/timeseries.parquet (needs pandas and pyarrow; "
                        "default: the CSV only)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (required unless --check or --export-ssp)")
    add_force_flag(p)
    p.set_defaults(handler=main)
    return p


def main(args):
    """The run of the study kind ``--study`` names (``orchestrator.study.kinds``): the
    flags that kind refuses are refused here, by name, before anything runs."""
    from ..engine.integration import parse_integration
    from ..engine.simulate import parse_fmu_overrides, parse_record
    from ..study.parameters import parse_params

    kind = kinds.get(args.study)
    params, fmus = parse_params(args.param), parse_fmu_overrides(args.fmu)
    given = {"--system": args.system, "--algorithm": args.algorithm != "gauss-seidel",
             "--step": args.step, "--start-time": args.start_time,
             "--stop-time": args.stop_time, "--record": args.record,
             "--output-interval": args.output_interval, "--interface": args.interface,
             "--solver": args.solver, "--solver-option": args.solver_option,
             "--check": args.check, "--export-ssp": args.export_ssp,
             "--save-partial": args.save_partial, "--input-file": args.input_file}
    refused = [flag for flag in kind.refuses if given[flag] not in (None, False, [], ())]
    if refused:
        raise ConfigError(f"{refused[0]} does not apply to --study {kind.name}: "
                          f"{kind.refuses[refused[0]]}")
    code = watched(args, "run", _run_files())
    if code is not None:
        return code
    request = kinds.RunRequest(
        scenario=args.scenario, controller=args.controller, seed=args.seed,
        params=params, fmus=fmus,
        in_process=args.in_process, out=args.out, system=args.system,
        algorithm=args.algorithm, step=args.step, start_time=args.start_time,
        stop_time=args.stop_time, record=parse_record(args.record),
        output_interval=args.output_interval,
        integration=parse_integration(args.interface, args.solver, args.solver_option),
        check=args.check, export_ssp=args.export_ssp, save_partial=args.save_partial,
        input_file=args.input_file, parquet=args.parquet)
    if args.out is not None and not args.check:
        with outdir.claim(args.out, "run", force=args.force):
            line = kind.run(request)
    else:
        line = kind.run(request)
    if line:
        print(line, file=sys.stdout)
    return 0


def _run_files():
    """What a run writes into --out (removed when its run host dies), and the rows it
    streams there as it runs."""
    from ..study import api

    return (*api.OUTPUT_FILES, api.FAILED_NAME, api.PARTIAL_NAME, api.STREAM_NAME)
