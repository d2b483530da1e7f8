"""Per-run set-up against the step loop in one batch run host, both native FMUs.

    python -m benchmarks.host_setup [--fmus DIR] [--runs N] [--json PATH]

One ``FMURunner`` (what a run host builds once) runs scenario1 with VIC+IFC N times
(seeds 0..N-1) through ``execute_run``, as a host does: configuration, pre-flight, the
pooled instances (fmi2Reset), the loop, the metrics. ``Master._loop`` is timed by a
wrapper (master.py itself is not changed), so each run splits into its loop and the
rest. Three variants alternate run by run, so their differences are paired: the host as
built (the system read and pre-flight-checked once per host, a run that differs from one
before only in its seed reseeded, the master's plan kept: ``once``), the same host
made to check the system again for every run (``preflight_each_run``: a fresh
``PreflightCache``, so every run is configured whole) and made to read it again too
(``per_run``). The loop is ``Master._loop``: the C steps and the packing of the plan
for them (``steploop.Plan``, or its retargeting when kept). Medians over the runs; CPU
time of the process.
"""

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

if not __package__:  # run as a script: find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import load_average, not_available, prepare_fmus  # noqa: E402

VARIANTS = ("once", "preflight_each_run", "per_run")


def measure(fmus, runs):
    from orchestrator.engine.fmu import FMUModel
    from orchestrator.engine.master import Master
    from orchestrator.engine.preflight import PreflightCache
    from orchestrator.study.batch.runners import FMURunner, execute_run
    from orchestrator.study.batch.spec import RunConfig

    loop = []
    original = Master._loop

    def timed_loop(self, *args, **kwargs):
        t = time.process_time()
        try:
            return original(self, *args, **kwargs)
        finally:
            loop.append(time.process_time() - t)

    paths = {"plant": fmus["plant_native"], "controller": fmus["controller_native"]}
    options = {role: (str(p), FMUModel.load(p).sha256) for role, p in paths.items()}
    runner = FMURunner(system=None, fmus=options)
    figures = {v: {"run": [], "loop": []} for v in VARIANTS}
    Master._loop = timed_loop
    try:
        for k in range(2 + runs):  # two untimed warm-up runs
            for variant in VARIANTS:
                if variant == "per_run":
                    runner._loaded = None  # read and check the system again
                elif variant == "preflight_each_run" and runner._loaded is not None:
                    runner._preflight = PreflightCache()  # check it again
                cfg = RunConfig(run_id="", scenario="scenario1", scenario_source="scenario1",
                                controller="VIC+IFC", seed=k)
                t = time.process_time()
                out = execute_run(runner, cfg)
                spent = time.process_time() - t
                if out["status"] != "ok":
                    raise RuntimeError(f"run failed: {out['status']}")
                if k >= 2:
                    figures[variant]["run"].append(spent)
                    figures[variant]["loop"].append(loop[-1])
    finally:
        Master._loop = original
        runner.close()
    result = {"runs": runs}
    for variant, f in figures.items():
        run_ms = statistics.median(f["run"]) * 1e3
        loop_ms = statistics.median(f["loop"]) * 1e3
        result[variant] = {"run_ms": run_ms, "loop_ms": loop_ms, "setup_ms": run_ms - loop_ms}
    for other in VARIANTS[1:]:
        result[f"paired_ratio_once_{other}"] = statistics.median(
            a / b for a, b in zip(figures["once"]["run"], figures[other]["run"], strict=True))
    return result


def section_host_setup(ctx):
    """The bench section: ``ctx.p['host_runs']`` runs per variant, both native FMUs."""
    if "plant_native" not in ctx.fmus or "controller_native" not in ctx.fmus:
        return not_available("the native FMUs were not built (phri-cosim build needs a C "
                             "compiler on linux64)")
    return measure(ctx.fmus, ctx.p["host_runs"])


def print_host_setup(echo, r):
    echo("\n6. a batch run host: per-run set-up against the loop (both native FMUs, CPU)")
    if r.get("available") is False:
        echo(f"   not available: {r['reason']}")
        return
    print_result(r, echo)


def print_result(r, echo=print):
    for variant, label in (("once", "system read and checked once per host"),
                           ("preflight_each_run", "system read once, checked for every run"),
                           ("per_run", "system read and checked for every run")):
        f = r[variant]
        echo(f"   {label}: {f['run_ms']:.2f} ms CPU per run, of which the loop "
             f"{f['loop_ms']:.2f} ms and the rest (set-up, metrics) {f['setup_ms']:.2f} ms")
    echo(f"   paired ratios (median of {r['runs']} runs): once / checked every run "
         f"{r['paired_ratio_once_preflight_each_run']:.2f}, once / read and checked every "
         f"run {r['paired_ratio_once_per_run']:.2f}")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks.host_setup",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", metavar="DIR", help="built FMUs (default: build them)")
    parser.add_argument("--runs", type=int, default=200, help="runs per variant (default 200)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    before = load_average()
    with tempfile.TemporaryDirectory(prefix="phri-bench-host-") as tmp:
        fmus, notes = prepare_fmus(args.fmus, tmp)
        for note in notes:
            print(f"note: {note}")
        if "plant_native" not in fmus or "controller_native" not in fmus:
            print("not measured: the native FMUs were not built")
            return 1
        r = measure(fmus, args.runs)
    r["load"] = {"before": before, "after": load_average()}
    print_result(r)
    print(f"load {before} -> {r['load']['after']}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
