"""The ``phri-cosim batch`` verb: ``orchestrator.study.batch`` (flags in docs/batch.md)."""

import dataclasses
import os
import sys

from ..engine.errors import ConfigError
from .flags import add_force_flag, add_integration_flags


def add_parser(subparsers):
    p = subparsers.add_parser("batch",
                              help="run a batch spec (scenarios x controllers x grid x seeds)",
                              description="Run or resume a batch: DIR/metrics.csv (one row per "
                                          "run), DIR/batch.json, DIR/metrics.units.json "
                                          "(docs/batch.md).")
    p.add_argument("spec", metavar="SPEC", help="batch spec TOML file, or a shipped spec name "
                                                "('default')")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (resumable)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local run hosts, or Dask workers with --dask-local (default: the "
                        "usable cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on the Dask cluster at ADDRESS (tcp://host:8786)")
    p.add_argument("--dask-local", action="store_true",
                   help="start a Dask LocalCluster of --workers worker processes")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the runs recorded as failed")
    p.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="seconds a run may take before its host is killed (default: none)")
    p.add_argument("--save-timeseries", action="store_true",
                   help="keep every run's time series in DIR/timeseries/RUN_ID.EXT")
    p.add_argument("--format", choices=["parquet", "csv"], default="parquet",
                   help="format of the saved time series (default parquet)")
    p.add_argument("--fmu", action="append", default=[], metavar="ROLE=PATH",
                   help="replace a component's FMU for the whole batch (repeatable); also "
                        "the spec's [fmus] table")
    p.add_argument("--in-process", action="store_true",
                   help="step the Python cores directly instead of the FMUs")
    p.add_argument("--runner", metavar="MODULE:FUNCTION",
                   help="a plug-in run function taking a RunConfig and returning the time "
                        "series (docs/batch.md), importable by the run hosts")
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress lines")
    add_force_flag(p)
    add_integration_flags(p)  # replace the spec's [integration] table when given
    p.set_defaults(handler=main)
    return p


def main(args):
    """The ``phri-cosim batch`` verb (flags in docs/batch.md)."""
    from ..engine.integration import parse_integration
    from ..engine.simulate import parse_fmu_overrides
    from ..study.batch.run import run_batch
    from ..study.batch.spec import load_spec, resolve_spec_path
    from ..study.batch.summary import batch_summary, format_summary

    if args.in_process and args.runner:
        raise ConfigError("--in-process and --runner exclude each other; give one")
    runner = "in-process" if args.in_process else (args.runner or "fmu")
    spec_file = resolve_spec_path(args.spec)
    spec = load_spec(spec_file)

    def echo(text):
        print(text, file=sys.stderr, flush=True)

    if args.fmu:
        spec = spec.with_fmus(parse_fmu_overrides(args.fmu))
    integration = parse_integration(args.interface, args.solver, args.solver_option)
    if integration is not None:
        spec = dataclasses.replace(spec, integration=integration)
    outcome = None
    try:
        outcome = run_batch(spec, args.out, runner=runner, workers=args.workers,
                            scheduler=args.scheduler, dask_local=args.dask_local,
                            retry_failed=args.retry_failed, run_timeout=args.run_timeout,
                            save_timeseries=args.save_timeseries,
                            timeseries_format=args.format,
                            progress="off" if args.quiet else "auto", spec_file=spec_file,
                            argv=sys.argv, echo=echo, force=args.force)
    finally:
        if outcome is not None:
            table = batch_summary(args.out, outcome.run_ids, spec.grid, spec.summary_metrics,
                                  spec.names)
            print(format_summary(table, spec.summary_metrics))
            done = outcome.skipped + outcome.ok + outcome.failed
            echo(f"\nran {outcome.ran} runs in {outcome.elapsed:.1f} s "
                 f"({outcome.rate:.2f} runs/s): {outcome.ok} ok, {outcome.failed} failed; "
                 f"{done}/{outcome.total} finished -> {os.path.join(args.out, 'metrics.csv')}")
            for status, n in outcome.failures.most_common(5):
                echo(f"  {n} x {status}")
    if outcome.interrupted:
        echo(f"interrupted: {outcome.ran} runs finished and kept; rerun the same command to "
             "resume")
        raise outcome.interrupt
    return 0
