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
from . import kinds
from .parameters import parse_params


def run_command(args):
    kind = kinds.get(args.study)
    params, fmus = parse_params(args.param), parse_fmu_overrides(args.fmu)
    given = {"--system": args.system, "--algorithm": args.algorithm != "gauss-seidel",
             "--step": args.step, "--start-time": args.start_time,
             "--stop-time": args.stop_time, "--record": args.record,
             "--output-interval": args.output_interval, "--interface": args.interface,
             "--solver": args.solver, "--solver-option": args.solver_option,
             "--check": args.check, "--export-ssp": args.export_ssp,
             "--save-partial": args.save_partial}
    refused = [flag for flag in kind.refuses if given[flag] not in (None, False, [], ())]
    if refused:
        raise ConfigError(f"{refused[0]} does not apply to --study {kind.name}: "
                          f"{kind.refuses[refused[0]]}")
    request = kinds.RunRequest(
        scenario=args.scenario, controller=args.controller, seed=args.seed,
        params=params, fmus=fmus,
        in_process=args.in_process, out=args.out, system=args.system,
        algorithm=args.algorithm, step=args.step, start_time=args.start_time,
        stop_time=args.stop_time, record=parse_record(args.record),
        output_interval=args.output_interval,
        integration=parse_integration(args.interface, args.solver, args.solver_option),
        check=args.check, export_ssp=args.export_ssp, save_partial=args.save_partial)
    line = kind.run(request)
    if line:
        print(line, file=sys.stdout)
    return 0
