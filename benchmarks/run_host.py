"""What the run host of ``run`` and ``simulate`` (``orchestrator.engine.watchdog``: the work in
a forked child) adds to a run, against the same run in the command's own process
(``PHRI_COSIM_FORK=0``).

    python -m benchmarks.run_host [--fmus DIR] [--pairs N] [--forks N] [--json PATH]

Three figures:

- ``fork_ms``: the host alone, in a process that has imported what a run imports: fork a
  host that ends at once, relay its (empty) output, reap it; the median over ``--forks``.
- ``cli_*``: ``phri-cosim run`` of both native FMUs (scenario1, VIC+IFC, seed 0, 12 s at
  h = 10 ms) as whole processes, with and without the host, in alternating pairs after one
  untimed warm-up of each: the median wall time of each and the median of the pairs'
  differences. The start-up of the interpreter is in both.
- ``spool_*``: the host records into its spool (a file mapping) instead of private
  memory: the same run through the Python API in this process (``stream=True``, as the
  command line runs it), the master's own time (``RunResult.elapsed_s``) with and without
  a spool, in alternating pairs (``--spool-pairs``): the medians and the median of the
  pairs' differences.

Without ``--fmus`` the FMUs are built first (``phri-cosim build``, about 40 s).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if not __package__:  # run as a script: find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import load_average  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def fork_ms(n, workdir):
    """Median ms of forking a host that exits at once and waiting for it, from a process
    that imported what a run imports (the host is forked after them; numpy is not)."""
    import orchestrator.engine.master  # noqa: F401
    import orchestrator.study.api  # noqa: F401
    from orchestrator.engine import watchdog

    times = []
    for i in range(n):
        watch = watchdog.Watch(out=os.path.join(workdir, f"f{i}"), verb="run", what="none")
        t = time.perf_counter()
        code = watchdog.host(watch)
        if code is None:  # the host: nothing to do
            watchdog.exit_if_host(0)
        times.append((time.perf_counter() - t) * 1e3)
        assert code == 0
    return statistics.median(times)


def spool_pairs(fmus, n, workdir):
    """(median ms with a spool, without, median paired difference) of the master's time."""
    import orchestrator
    from orchestrator.engine import spool

    kw = {"fmus": {k: str(v) for k, v in fmus.items()}, "stream": True}
    orchestrator.run("scenario1", "VIC+IFC", 0, out=os.path.join(workdir, "warm"), **kw)
    times = {True: [], False: []}
    for _ in range(n):
        for use in (True, False):
            spool.use(os.path.join(workdir, "rows.f64") if use else None)
            try:
                r = orchestrator.run("scenario1", "VIC+IFC", 0,
                                     out=os.path.join(workdir, "spooled"), **kw)
            finally:
                spool.use(None)
            times[use].append(r.elapsed_s * 1e3)
    return (statistics.median(times[True]), statistics.median(times[False]),
            statistics.median(a - b for a, b in zip(times[True], times[False], strict=True)))


def cli_run(fmus, out, fork):
    env = {**os.environ, "PHRI_COSIM_FORK": "1" if fork else "0", "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", "--scenario", "scenario1",
           "--controller", "VIC+IFC", "--fmu", f"plant={fmus['plant']}", "--fmu",
           f"controller={fmus['controller']}", "--out", str(out), "--force"]
    t = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    return time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus", help="folder of TableHumanPlantNative.fmu and "
                                   "HapticControllerNative.fmu (default: build them)")
    ap.add_argument("--pairs", type=int, default=10)
    ap.add_argument("--forks", type=int, default=50)
    ap.add_argument("--spool-pairs", type=int, default=30)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="phri-bench-host-") as work:
        d = Path(args.fmus) if args.fmus else None
        if d is None:
            from orchestrator.fmukit.build import build_fmus

            d = Path(work) / "fmus"
            build_fmus(d)
        fmus = {"plant": d / "TableHumanPlantNative.fmu",
                "controller": d / "HapticControllerNative.fmu"}
        result = {"load_average": load_average(), "fork_ms": fork_ms(args.forks, work)}
        out = Path(work) / "out"
        cli_run(fmus, out, True)  # warm-up: bytecode, page cache, the compiled step loop
        cli_run(fmus, out, False)
        walls = {True: [], False: []}
        for _ in range(args.pairs):
            for fork in (True, False):
                walls[fork].append(cli_run(fmus, out, fork))
        with_spool, without, added = spool_pairs(fmus, args.spool_pairs, work)
        result.update({
            "pairs": args.pairs,
            "cli_wall_s_host": statistics.median(walls[True]),
            "cli_wall_s_in_process": statistics.median(walls[False]),
            "cli_added_ms": 1e3 * statistics.median(
                a - b for a, b in zip(walls[True], walls[False], strict=True)),
            "spool_pairs": args.spool_pairs,
            "spool_master_ms": with_spool, "memory_master_ms": without,
            "spool_added_ms": added,
        })
    for key, value in result.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
