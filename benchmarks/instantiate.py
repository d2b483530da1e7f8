"""``fmi2Instantiate`` of the Python FMUs: the first instance in a fresh process, and a
second one in the same process.

    python -m benchmarks.instantiate [--fmus DIR] [--processes N] [--json PATH]

Each of N fresh interpreters loads HapticController.fmu and TableHumanPlant.fmu with the
engine (``FMUModel``, extracted before the clock starts), then times
``FMUInstance.instantiate()`` (``fmi2Instantiate``: pythonfmu starts its interpreter
state, imports the slave and builds the Python object) of the first instance of each
FMU, then of a second instance of it. Wall time per call (``time.perf_counter``) and the
process's CPU time (``time.process_time``, what a loaded machine disturbs less); the
medians over the processes are reported. The first instance in a process pays for
importing the slave's modules; a second one reuses them.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

if not __package__:  # run as a script: find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import ROOT, load_average, not_available, prepare_fmus  # noqa: E402

ROLES = ("controller", "plant")

CHILD = r"""
import json, sys, time
from orchestrator.engine.fmu import FMUInstance, FMUModel
out = {}
for role, path in json.loads(sys.argv[1]).items():
    model = FMUModel.load(path)
    model.unzipdir  # extracted before the clock starts
    times = []
    for k in range(2):
        inst = FMUInstance(model, f"{role}{k}", logging_on=False)
        t, c = time.perf_counter(), time.process_time()
        inst.instantiate()
        times.append((time.perf_counter() - t, time.process_time() - c))
        inst.close()
    out[role] = times
print(json.dumps(out))
"""


def measure(fmus, processes):
    """{role: {first_ms, second_ms, ...}} over ``processes`` fresh interpreters."""
    paths = {role: str(fmus[role]) for role in ROLES if role in fmus}
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # the warm-up writes the bytecode, as installed
    runs = []
    for _ in range(processes + 1):  # the first one untimed: bytecode, page cache
        proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(paths)], env=env,
                              capture_output=True, text=True, timeout=300)
        if proc.returncode != 0:
            raise RuntimeError(f"the instantiation child exited {proc.returncode}: "
                               f"{proc.stderr[-1500:]}")
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    runs = runs[1:]
    out = {"processes": processes}
    for role in paths:
        first = [r[role][0][0] * 1e3 for r in runs]
        second = [r[role][1][0] * 1e3 for r in runs]
        out[role] = {"first_ms": statistics.median(first), "first_ms_min": min(first),
                     "first_ms_max": max(first), "second_ms": statistics.median(second),
                     "first_cpu_ms": statistics.median(r[role][0][1] * 1e3 for r in runs),
                     "second_cpu_ms": statistics.median(r[role][1][1] * 1e3 for r in runs)}
    return out


def section_instantiate(ctx):
    """The bench section: ``ctx.p['instantiate_processes']`` fresh processes."""
    try:
        return measure(ctx.fmus, ctx.p["instantiate_processes"])
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        return not_available(str(exc).splitlines()[0][:300])


def print_instantiate(echo, r):
    echo("\n7. fmi2Instantiate of the Python FMUs (fresh process; wall ms, median)")
    if r.get("available") is False:
        echo(f"   not available: {r['reason']}")
        return
    for role in ROLES:
        if role in r:
            f = r[role]
            echo(f"   {role:10s} first instance {f['first_ms']:6.1f} ms (min "
                 f"{f['first_ms_min']:.1f}, max {f['first_ms_max']:.1f}; CPU "
                 f"{f['first_cpu_ms']:.1f} ms), second in the same process "
                 f"{f['second_ms']:6.1f} ms (CPU {f['second_cpu_ms']:.1f})  "
                 f"[{r['processes']} processes]")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks.instantiate",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", metavar="DIR", help="built FMUs (default: build them)")
    parser.add_argument("--processes", type=int, default=9,
                        help="fresh processes (default 9)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    before = load_average()
    with tempfile.TemporaryDirectory(prefix="phri-bench-inst-") as tmp:
        fmus, _ = prepare_fmus(args.fmus, tmp)
        r = measure(fmus, args.processes)
    r["load"] = {"before": before, "after": load_average()}
    print_instantiate(print, r)
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
