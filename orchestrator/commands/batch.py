"""The ``phri-cosim batch`` verb."""

import dataclasses
import os
import sys

from ...engine.errors import ConfigError
from ...engine.integration import parse_integration
from ...engine.simulate import parse_fmu_overrides
from .run import run_batch
from .spec import load_spec, resolve_spec_path
from .summary import batch_summary, format_summary


def batch_command(args):
    """The ``phri-cosim batch`` verb (flags in docs/batch.md)."""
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
                            argv=sys.argv, echo=echo)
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
