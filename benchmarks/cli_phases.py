"""Where one ``phri-cosim run`` of an exported system spends its time, phase by phase, in
fresh processes (the run in the process itself, ``PHRI_COSIM_FORK=0``):

    python -m benchmarks.cli_phases --system SSP [--runs N] [--baseline CHECKOUT]
                                    [--json PATH]

For each of ``N`` child processes (median reported): the interpreter's start (``python -c
pass`` and ``python -S -c pass``, timed as whole processes), importing
``orchestrator.cli``, importing the modules of the run path (``orchestrator.study.api``
and ``orchestrator.engine.master`` with what they import), then ``orchestrator.cli.main``
with its parts: ``configure`` (the system read, the scenario, the pre-flight check),
``Master.run`` (instantiation, the steps, the CSV), ``metrics_of`` and ``RunResult.write``
(metrics.csv, run.json), after ``cli.as_program`` as the console script does; and the
time the garbage collector took in all of these (``gc.callbacks``).
Wall-clock figures (``time.perf_counter``); on a loaded machine compare medians of
several runs. ``--baseline CHECKOUT`` runs another checkout's process
after ours in every round: its phases beside ours and the paired ratio, ours / its.
Benchmarks print figures; nothing is asserted.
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

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import gc, json, sys, time
T = time.perf_counter
collections = {"gc_s": 0.0, "collections": 0, "since": 0.0}

def count(phase, info):  # the time the collector takes, in all the phases below
    if phase == "start":
        collections["since"] = T()
    else:
        collections["gc_s"] += T() - collections["since"]
        collections["collections"] += 1

gc.callbacks.append(count)
t0 = T()
import orchestrator.cli as cli
t_cli = T() - t0
getattr(cli, "as_program", lambda: None)()  # what the console script does first
t1 = T()
import orchestrator.engine.master as M
import orchestrator.study.api as api
t_imp = T() - t1
parts = {}

def timed(owner, name, label):
    f = getattr(owner, name)

    def wrapper(*a, **k):
        t = T()
        try:
            return f(*a, **k)
        finally:
            parts[label] = parts.get(label, 0.0) + T() - t
    setattr(owner, name, wrapper)

timed(api, "configure", "configure")
timed(api, "metrics_of", "metrics_of")
timed(M.Master, "run", "Master.run")
timed(api.RunResult, "write", "RunResult.write")
t2 = T()
code = cli.main(sys.argv[1:])
t_main = T() - t2
print(json.dumps({"code": code, "cli_import_s": t_cli, "run_path_imports_s": t_imp,
                  "main_s": t_main, "modules": len(sys.modules), "gc_s": collections["gc_s"],
                  "collections": collections["collections"], **parts}))
"""


def _whole(cmd, env):
    t = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def _env(root):
    env = {**os.environ, "PHRI_COSIM_FORK": "0", "PYTHONPATH": os.pathsep.join(
        [str(root), *filter(None, [os.environ.get("PYTHONPATH")])])}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # the bytecode written once, as installed
    return env


def _medians(rows):
    keys = [k for k in rows[0] if k != "code"]
    return {k: statistics.median(r[k] for r in rows) for k in keys}


def measure(system, runs=9, workdir=None, baseline=None):
    """{phase: median seconds} over ``runs`` fresh processes (see the module docstring).
    ``baseline``: another checkout's root, whose process runs after ours in every round
    (``baseline``: its medians; ``ratio_to_baseline``: the median of ours / its, paired).
    The processes run in a temporary folder, so each imports its own checkout."""
    roots = [ROOT, *([Path(baseline).resolve()] if baseline else [])]
    envs = [_env(root) for root in roots]
    with tempfile.TemporaryDirectory(prefix="phri-bench-phases-", dir=workdir) as tmp:
        cmds = [[sys.executable, "-c", CHILD, "run", "--system", str(Path(system).resolve()),
                 "--scenario", "scenario1", "--controller", "VIC+IFC", "--out",
                 str(Path(tmp) / f"out{i}")] for i in range(len(roots))]
        for cmd, env in zip(cmds, envs, strict=True):  # warm-up
            subprocess.run(cmd, env=env, check=True, capture_output=True, cwd=tmp)
        rows = [[] for _ in roots]
        for _ in range(runs):
            for cmd, env, got in zip(cmds, envs, rows, strict=True):
                proc = subprocess.run(cmd, env=env, check=True, capture_output=True,
                                      text=True, cwd=tmp)
                row = json.loads(proc.stdout.strip().splitlines()[-1])
                row["rest"] = row["main_s"] - sum(row.get(k, 0.0) for k in PARTS)
                row["python_start_s"] = _whole([sys.executable, "-c", "pass"], env)
                row["python_start_no_site_s"] = _whole([sys.executable, "-S", "-c", "pass"],
                                                       env)
                got.append(row)
    out = {"runs": runs, **_medians(rows[0])}
    if baseline:
        out["baseline"] = {"checkout": str(roots[1]), **_medians(rows[1])}
        out["ratio_to_baseline"] = {
            k: statistics.median(a[k] / b[k] for a, b in zip(rows[0], rows[1], strict=True))
            for k in out["baseline"] if k != "checkout"
            and all(b.get(k, 0) > 0 and k in a for a, b in zip(rows[0], rows[1], strict=True))}
    return out


PARTS = ("configure", "Master.run", "metrics_of", "RunResult.write")


def _ms(r):
    return {k: v * 1e3 for k, v in r.items() if k.endswith("_s") or k in (*PARTS, "rest")}


def print_phases(echo, r):
    ms = _ms(r)
    base = _ms(r["baseline"]) if "baseline" in r else None
    ratio = r.get("ratio_to_baseline", {})

    def line(label, key, note=""):
        text = f"  {label:24s}{ms.get(key, 0.0):6.1f} ms"
        if base is not None:
            paired = f"{ratio[key]:.2f}" if key in ratio else "  - "
            text += f"  {base.get(key, 0.0):6.1f} ms  {paired}"
        echo(text + note)

    echo(f"median of {r['runs']} processes, {r['modules']:.0f} modules imported"
         + (f"; then the baseline {r['baseline']['checkout']} and ours / its, paired:"
            if base is not None else ":"))
    line("interpreter start", "python_start_s",
         f" (python -S: {ms['python_start_no_site_s']:.1f} ms)")
    line("import orchestrator.cli", "cli_import_s")
    line("the run path's imports", "run_path_imports_s")
    line("main", "main_s", ":")
    for k in PARTS:
        line(f"  {k}", k)
    line("  the rest", "rest", " (flags, the study kind, --out, the summary; and imports "
         "done on the way)")
    line("collecting garbage", "gc_s", f" in all of the above ({r['collections']:.0f} "
         "collections)")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks.cli_phases",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--system", required=True, metavar="SSP",
                        help="the exported system (benchmarks.cli_end_to_end.export)")
    parser.add_argument("--runs", type=int, default=9, help="processes (default 9)")
    parser.add_argument("--baseline", metavar="CHECKOUT",
                        help="another checkout's root, run after ours in every round "
                             "(its phases and ours / its, paired)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    r = measure(args.system, args.runs, baseline=args.baseline)
    print_phases(print, r)
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
