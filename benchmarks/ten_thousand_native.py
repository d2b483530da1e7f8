"""10,000 runs of scenario1 through both native FMUs at 2 local workers, measured whole:
the ``ten_thousand_native`` figure of ``phri-cosim bench --ten-thousand`` without the rest
of that profile (whose 10,000 runs through the Python FMUs take minutes).

    python -m benchmarks.ten_thousand_native [--fmus DIR] [--json PATH]

Builds the FMUs into a temporary directory unless ``--fmus DIR`` names built ones, runs
the batch (``benchmarks.batch_throughput``'s spec and measurement) and prints the figure
against the target (``benchmarks.common.TARGET_NATIVE_SECONDS``).
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

if not __package__:  # run as a script: find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.batch_throughput import _ten_thousand_native  # noqa: E402
from benchmarks.bench import Context, _fmu_dir_env  # noqa: E402
from benchmarks.common import (  # noqa: E402
    TARGET_NATIVE_QUIET_SECONDS,
    TARGET_NATIVE_SECONDS,
    TARGET_RUNS,
    load_average,
    prepare_fmus,  # noqa: E402
)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks.ten_thousand_native",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", metavar="DIR", help="built FMUs (default: build them)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="phri-bench-10k-") as tmp:
        fmus, notes = prepare_fmus(args.fmus, tmp)
        for note in notes:
            print(f"note: {note}")
        ctx = Context("full", tmp, fmus, print)
        before = load_average()
        with _fmu_dir_env(fmus):
            r = _ten_thousand_native(ctx, ten_thousand=True)
    r["load"] = {"before": before, "after": load_average()}
    if "seconds" not in r:
        print(f"not measured: {r.get('reason', r)}")
        return 1
    b = r["batch"]
    met = r["seconds"] <= TARGET_NATIVE_SECONDS
    print(f"{TARGET_RUNS:,} runs through both native FMUs, 2 local workers: "
          f"{r['seconds']:.1f} s ({r['runs_per_s']:.1f} runs/s; {b['ok']} ok, {b['failed']} "
          f"failed; run in the worker {b['run_wall_time_ms_median']:.1f} ms median; load "
          f"{before} -> {r['load']['after']}); target <= {TARGET_NATIVE_SECONDS:g} s: "
          f"{'met' if met else 'not met'}; <= {TARGET_NATIVE_QUIET_SECONDS:g} s on a quiet "
          f"machine: {'met' if r['seconds'] <= TARGET_NATIVE_QUIET_SECONDS else 'not met'}"
          " (the load says how quiet it was)")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
