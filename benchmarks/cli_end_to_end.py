"""One ``phri-cosim run`` from the command line against Ecos's CLI on the same system, as
whole processes: wall time, CPU time and peak RSS, in alternating pairs.

    python -m benchmarks.cli_end_to_end [--fmus DIR] [--pairs N] [--baseline CHECKOUT]
                                        [--json PATH]

For each FMU set (both native FMUs; both Python FMUs) the configured system (scenario1,
VIC+IFC, seed 0) is exported once as an ``.ssp`` (``orchestrator.run(export_ssp=...)``).
Once the ``.ssp`` is as old as a user's system file (``RACY_S``: else the extraction cache
hashes it again every run) and after one untimed warm-up of each (our bytecode compiled,
the files cached), the pairs run back to back: ``phri-cosim run --system SSP --out DIR``
(CSV only, streamed; the console script as pip writes it, ``CONSOLE_SCRIPT``, the
checkout by PYTHONPATH) and ``ecos simulate --path SSP`` (the ``ecos`` binary of PyPI
``ecospy``, which writes its CSV into its working directory), both to 12 s with h = 10 ms.
Each figure is taken by ``os.wait4`` on the child: wall from start to exit, user + system
CPU, ``ru_maxrss`` and the minor page faults (GNU time's, when it is there). The ratio of
a pair is ours / Ecos's; the figure reported is the median over the pairs.
``--baseline CHECKOUT`` times another checkout's run of the same system in every round
too: a before/after ratio paired in one session. Each pair also times ``python -c pass``
and ``python -S -c pass`` of the same interpreter: what its start costs, and how much of
it is its site-packages (which depends on how phri-cosim is installed there,
``install_mode``), and the interpreter importing only the standard library's modules that
our run imports (``stdlib_imports``): the floor of any run of ours in this interpreter,
against Ecos's whole run. ``--durations`` adds the peak RSS of our run against its
duration (12 s and 300 s, the scenario held at its end after 12 s) and Ecos's at the same
durations.
"""

import argparse
import json
import os
import shutil
import stat
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if not __package__:  # run as a script: find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import load_average, not_available, prepare_fmus  # noqa: E402
from orchestrator.engine.extract_cache import RACY_S  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STEP = 0.01
FMU_SETS = {  # set -> system role -> the role of the bench's FMUs (benchmarks.bench.Context)
    "native": {"plant": "plant_native", "controller": "controller_native"},
    "python": {"plant": "plant", "controller": "controller"},
}


GNU_TIME = "/usr/bin/time"  # forks from a small process: the child's peak RSS is its own


def timed(cmd, cwd, env=None):
    """Run ``cmd`` to its end: {wall_s, cpu_s, rss_mb, faults}; raises on a non-zero exit.

    The peak RSS and the minor page faults (``faults``: pages first touched, or copied
    after a fork, by the command and the children it waited for) come from GNU time
    (``%M``, ``%R``) when it is installed: a child forked from this process would count
    this process's pages it had before its ``exec``, so ``os.wait4``'s ``ru_maxrss`` and
    ``ru_minflt`` are only the fallback (then upper bounds)."""
    gnu = os.access(GNU_TIME, os.X_OK)
    with tempfile.TemporaryFile() as err, tempfile.NamedTemporaryFile("r") as rss:
        full = [GNU_TIME, "-f", "%M %R", "-o", rss.name, *cmd] if gnu else list(cmd)
        t = time.perf_counter()
        proc = subprocess.Popen(full, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"{' '.join(map(str, cmd))} exited {proc.returncode}: "
                               f"{err.read().decode(errors='replace')[-2000:]}")
        peak_kb, faults = ((int(x) for x in rss.read().split()[-2:]) if gnu
                           else (usage.ru_maxrss, usage.ru_minflt))
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "rss_mb": peak_kb / 1024,
            "faults": faults}


def first_touch_us(pages=4096):
    """What this machine charges for a page first touched (µs): a fresh anonymous mapping
    of ``pages`` pages written once per page, against writing them again."""
    import mmap

    size = mmap.PAGESIZE
    area = mmap.mmap(-1, pages * size)
    try:
        costs = []
        for _ in range(2):
            t = time.perf_counter()
            for i in range(0, pages * size, size):
                area[i] = 1
            costs.append(time.perf_counter() - t)
    finally:
        area.close()
    return max(costs[0] - costs[1], 0.0) / pages * 1e6


def ecos_binary(workdir):
    """The ``ecos`` executable of ecospy (its wheel leaves out the execute bit: a copy)."""
    import ecospy

    exe = Path(workdir) / "ecos"
    shutil.copy2(Path(ecospy.__file__).parent / "binaries" / "ecos", exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


# what pip writes for the console script ``phri-cosim`` (pyproject.toml's entry point): the
# command a user types, with the checkout taken from PYTHONPATH, so a baseline checkout
# runs the same way
CONSOLE_SCRIPT = """#!{python}
import sys
from orchestrator.cli import run_cli
if __name__ == '__main__':
    sys.exit(run_cli())
"""


def console_script(workdir):
    """``phri-cosim``'s console script for this interpreter, written into ``workdir``."""
    path = Path(workdir) / "phri-cosim"
    path.write_text(CONSOLE_SCRIPT.format(python=sys.executable), encoding="utf-8")
    path.chmod(0o755)
    return path


def commands(workdir, ssp, ecos, stop):
    ours_out = Path(workdir) / "ours"
    ecos_dir = Path(workdir) / "ecos_out"
    ecos_dir.mkdir(exist_ok=True)
    ours = [str(console_script(workdir)), "run", "--system", str(ssp),
            "--scenario", "scenario1", "--controller", "VIC+IFC", "--out", str(ours_out)]
    if stop != 12.0:
        ours += ["--stop-time", repr(stop)]
    theirs = [str(ecos), "simulate", "--path", str(ssp), "--stepSize", repr(STEP),
              "--stopTime", repr(stop), "--parameterSet", "default", "--noParallel",
              "-l", "warn"]
    return ours, theirs, ecos_dir


def install_mode():
    """How this interpreter's site-packages holds phri-cosim, which decides what its start
    costs before a line of ours runs (the runs measured here take the checkout's code by
    PYTHONPATH whatever it is): setuptools' default editable install puts an import
    finder in a ``.pth`` that every start of the interpreter executes (about 20 ms here);
    ``pip install -e . --config-settings editable_mode=compat`` a plain path ``.pth``;
    ``pip install .`` the packages themselves."""
    import site

    dirs = [d for d in {*site.getsitepackages(), site.getusersitepackages()}
            if os.path.isdir(d)]
    for d in dirs:
        names = os.listdir(d)
        if any(n.startswith("__editable___phri_cosim") and n.endswith("_finder.py")
               for n in names):
            return "editable install with setuptools' import finder (pip install -e .)"
        if any(n.startswith("__editable__.phri_cosim") and n.endswith(".pth") for n in names):
            return "editable install by a path .pth (editable_mode=compat or strict)"
        if any(n.lower().startswith("phri_cosim-") and n.endswith(".dist-info") for n in names):
            return "installed (pip install .)"
    return "not installed in this interpreter (the checkout by PYTHONPATH only)"


def _checkout_env(root):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(root), *filter(None, [os.environ.get("PYTHONPATH")])])}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # the warm-up writes the bytecode, as installed
    return env


def measure_pairs(workdir, ssp, ecos, pairs, stop=12.0, baseline=None):
    """The pairs of one system; with ``baseline`` (another checkout's root) its run of the
    same system too, in every round beside ours (``baseline_*``, ``ratio_to_baseline_*``:
    ours / the baseline's, paired)."""
    env = _checkout_env(ROOT)
    ours_cmd, ecos_cmd, ecos_dir = commands(workdir, ssp, ecos, stop)
    # Ecos extracts the SSP into TMPDIR/ecos_ssp_* and never removes it: into ecos_dir
    ecos_env = {**os.environ, "TMPDIR": str(ecos_dir)}
    base_env = _checkout_env(baseline) if baseline else None
    base_cmd = [*ours_cmd[:-1], str(Path(workdir) / "baseline")] if baseline else None
    # a system file as a user has it: old enough for the extraction cache to keep its
    # digest (a file changed in the last RACY_S seconds is hashed again by every run)
    time.sleep(max(0.0, RACY_S + 0.5 - (time.time() - os.stat(ssp).st_ctime)))
    timed(ours_cmd, workdir, env)  # warm-up: bytecode, page cache, the kept digest
    timed(ecos_cmd, ecos_dir, ecos_env)
    if baseline:
        timed(base_cmd, workdir, base_env)
    ours, theirs, start, bare, base, floor = [], [], [], [], [], []
    floor_cmd = None
    for i in range(pairs):
        ours.append(timed(ours_cmd, workdir, env))
        theirs.append(timed(ecos_cmd, ecos_dir, ecos_env))
        if baseline:
            base.append(timed(base_cmd, workdir, base_env))
        # this interpreter starting and ending, with its site-packages and without
        start.append(timed([sys.executable, "-c", "pass"], workdir, env))
        bare.append(timed([sys.executable, "-S", "-c", "pass"], workdir, env))
        if i == 0:  # a run after the first pair: the SSP's digest is kept by then
            floor_cmd = [sys.executable, "-c",
                         "import " + ", ".join(stdlib_imports(ours_cmd, workdir, env))]
        floor.append(timed(floor_cmd, workdir, env))
    out = {"pairs": pairs, "stop_time": stop, "install": install_mode(),
           "floor_modules": len(floor_cmd[-1].split(","))}
    out["first_touch_us"] = first_touch_us()
    for key in ("wall_s", "cpu_s", "rss_mb", "faults"):
        out[f"ours_{key}"] = statistics.median(r[key] for r in ours)
        out[f"ecos_{key}"] = statistics.median(r[key] for r in theirs)
        out[f"ratio_{key}"] = statistics.median(a[key] / b[key]
                                                for a, b in zip(ours, theirs, strict=True))
    out["python_start_wall_s"] = statistics.median(r["wall_s"] for r in start)
    out["python_start_no_site_wall_s"] = statistics.median(r["wall_s"] for r in bare)
    out["python_floor_wall_s"] = statistics.median(r["wall_s"] for r in floor)
    out["floor_ratio_wall_s"] = statistics.median(
        a["wall_s"] / b["wall_s"] for a, b in zip(floor, theirs, strict=True))
    if baseline:
        out["baseline"] = str(baseline)
        for key in ("wall_s", "cpu_s", "rss_mb"):
            out[f"baseline_{key}"] = statistics.median(r[key] for r in base)
            out[f"baseline_ratio_{key}"] = statistics.median(
                a[key] / b[key] for a, b in zip(base, theirs, strict=True))
            out[f"ratio_to_baseline_{key}"] = statistics.median(
                a[key] / b[key] for a, b in zip(ours, base, strict=True))
    return out


def stdlib_imports(ours_cmd, workdir, env):
    """The standard library's modules that one run of ``ours_cmd`` (``SCRIPT run ...``) has
    imported when it ends, in the order it imported them: those of ``sys.modules`` after
    its ``main`` (the work in the command's process, ``PHRI_COSIM_FORK=0``) that are the
    interpreter's own (built in, frozen, or files of its ``stdlib`` and ``platstdlib``
    folder), not phri-cosim's, a site-package's or an FMU's."""
    probe = f"""import sys
from orchestrator.cli import main
main({ours_cmd[1:]!r})
modules = list(sys.modules.items())
import sysconfig
home = sysconfig.get_path("stdlib") + "/"
own = []
for name, module in modules:
    spec = getattr(module, "__spec__", None)
    origin = spec and spec.origin
    if spec and spec.name == name and (origin in ("built-in", "frozen") or
                                       (origin or "").startswith(home)):
        own.append(name)
print(" ".join(own))
"""
    proc = subprocess.run([sys.executable, "-c", probe], cwd=workdir, capture_output=True,
                          env={**env, "PHRI_COSIM_FORK": "0"}, text=True, check=True)
    return [name for name in proc.stdout.splitlines()[-1].split()
            if name not in sys.builtin_module_names]


def export(fmus, fmu_set, path):
    """The configured system over ``fmus`` (bench role -> path) of ``fmu_set``, as an .ssp."""
    import orchestrator

    chosen = {role: str(fmus[key]) for role, key in FMU_SETS[fmu_set].items()}
    orchestrator.run("scenario1", "VIC+IFC", 0, fmus=chosen, export_ssp=path)
    return path


def measure(fmus, workdir, pairs, sets=tuple(FMU_SETS), long_stop=None, echo=None,
            baseline=None):
    """{'sets': {set: figures or not available}} and, with ``long_stop``, the native set
    again to ``long_stop`` s (``'native_long'``): peak RSS against duration."""
    result = {"sets": {}}
    try:
        ecos = ecos_binary(workdir)
    except (ImportError, OSError) as exc:
        return not_available(f"Ecos's CLI not found (PyPI ecospy, the test extra): {exc}")
    for fmu_set in sets:
        missing = [key for key in FMU_SETS[fmu_set].values() if key not in fmus]
        if missing:
            result["sets"][fmu_set] = not_available(
                f"{', '.join(missing)} not built (phri-cosim build needs a C compiler)")
            continue
        work = Path(workdir) / fmu_set
        work.mkdir(exist_ok=True)
        ssp = export(fmus, fmu_set, work / "system.ssp")
        r = result["sets"][fmu_set] = measure_pairs(work, ssp, ecos, pairs, baseline=baseline)
        if echo:
            print_set(echo, fmu_set, r)
        if long_stop and fmu_set == "native":
            long = result["native_long"] = measure_pairs(work, ssp, ecos, max(1, pairs // 2),
                                                         stop=long_stop)
            if echo:
                print_long(echo, r, long)
    return result


def print_set(echo, fmu_set, r):
    echo(f"   {fmu_set} FMUs, scenario1 end to end, median of {r['pairs']} pairs: ours "
         f"{r['ours_wall_s']:.3f} s wall, {r['ours_cpu_s']:.3f} s CPU, {r['ours_rss_mb']:.1f} MB "
         f"peak; Ecos {r['ecos_wall_s']:.3f} s, {r['ecos_cpu_s']:.3f} s, {r['ecos_rss_mb']:.1f} "
         f"MB; ratios wall {r['ratio_wall_s']:.2f}, CPU {r['ratio_cpu_s']:.2f}, RSS "
         f"{r['ratio_rss_mb']:.2f}")
    if "baseline" in r:
        echo(f"   the baseline checkout ({r['baseline']}) in the same rounds: "
             f"{r['baseline_wall_s']:.3f} s wall, {r['baseline_cpu_s']:.3f} s CPU, "
             f"{r['baseline_rss_mb']:.1f} MB; its ratios to Ecos wall "
             f"{r['baseline_ratio_wall_s']:.2f}, CPU {r['baseline_ratio_cpu_s']:.2f}; "
             f"ours / the baseline's: wall {r['ratio_to_baseline_wall_s']:.2f}, CPU "
             f"{r['ratio_to_baseline_cpu_s']:.2f}")
    if "python_start_wall_s" in r:
        echo(f"   of which the interpreter's start: python -c pass "
             f"{r['python_start_wall_s']:.3f} s, python -S -c pass "
             f"{r['python_start_no_site_wall_s']:.3f} s; phri-cosim is {r['install']}")
    if "python_floor_wall_s" in r:
        echo(f"   the interpreter importing only the {r['floor_modules']} standard-library "
             f"modules our run imports: {r['python_floor_wall_s']:.3f} s wall, "
             f"{r['floor_ratio_wall_s']:.2f} of Ecos's run")
    if "ours_faults" in r:
        echo(f"   minor page faults: ours {r['ours_faults']:.0f}, Ecos {r['ecos_faults']:.0f}; "
             f"a page first touched costs {r['first_touch_us']:.2f} µs here")


def print_long(echo, short, long):
    echo(f"   native FMUs, {long['stop_time']:g} s: ours {long['ours_rss_mb']:.1f} MB peak "
         f"({long['ours_rss_mb'] - short['ours_rss_mb']:+.1f} MB over {short['stop_time']:g} s),"
         f" {long['ours_wall_s']:.3f} s wall; Ecos {long['ecos_rss_mb']:.1f} MB "
         f"({long['ecos_rss_mb'] - short['ecos_rss_mb']:+.1f} MB), {long['ecos_wall_s']:.3f} s")


def section_end_to_end(ctx):
    """The bench section: ``ctx.p['e2e_pairs']`` pairs per FMU set, the native set again to
    ``ctx.p['e2e_long_s']`` s."""
    work = ctx.workdir / "end_to_end"
    work.mkdir(exist_ok=True)
    return measure(ctx.fmus, work, ctx.p["e2e_pairs"], long_stop=ctx.p["e2e_long_s"])


def print_end_to_end(echo, r):
    echo("\n5. phri-cosim run end to end against Ecos's CLI (whole processes, paired)")
    if r.get("available") is False:
        echo(f"   not available: {r['reason']}")
        return
    for fmu_set, figures in r["sets"].items():
        if figures.get("available") is False:
            echo(f"   {fmu_set} FMUs: not available: {figures['reason']}")
        else:
            print_set(echo, fmu_set, figures)
    if "native_long" in r:
        print_long(echo, r["sets"]["native"], r["native_long"])


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks.cli_end_to_end",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", metavar="DIR", help="built FMUs (default: build them)")
    parser.add_argument("--pairs", type=int, default=7, help="alternating pairs (default 7)")
    parser.add_argument("--sets", default="native,python",
                        help="FMU sets, comma-separated (default native,python)")
    parser.add_argument("--durations", action="store_true",
                        help="also peak RSS against duration (12 s and 300 s)")
    parser.add_argument("--baseline", metavar="CHECKOUT",
                        help="another checkout's root (e.g. the commit before a change, "
                             "from git worktree or git archive): its run of the same "
                             "system is timed in the same rounds, paired with ours")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    before = load_average()
    with tempfile.TemporaryDirectory(prefix="phri-bench-cli-") as tmp:
        fmus, notes = prepare_fmus(args.fmus, tmp)
        for note in notes:
            print(f"note: {note}")
        result = measure(fmus, tmp, args.pairs, sets=args.sets.split(","),
                         long_stop=300.0 if args.durations else None, echo=print,
                         baseline=Path(args.baseline).resolve() if args.baseline else None)
    if result.get("available") is False:
        print(f"not measured: {result['reason']}")
        return 1
    result["load"] = {"before": before}
    result["load"]["after"] = load_average()
    print(f"load average {result['load']['before']} -> {result['load']['after']}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
