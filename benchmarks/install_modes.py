"""One ``phri-cosim run`` of an exported system in two virtual environments, which differ
in how phri-cosim is installed there, as whole processes, in alternating rounds.

    python -m benchmarks.install_modes --venv A --venv B --system SSP [--rounds N]

Each venv's own console script (``VENV/bin/phri-cosim``, as pip wrote it) runs ``run
--system SSP --scenario scenario1 --controller VIC+IFC --out DIR``, and each round also
times ``VENV/bin/python -c pass``: the interpreter's start with that venv's ``.pth``
files. The order of the two alternates by round; one untimed warm-up each first. PYTHONPATH
is removed, so each venv runs the code its install points to (make both point to one
checkout: ``pip install --no-deps -e CHECKOUT`` in one, the same with ``--config-settings
editable_mode=compat`` in the other, and a ``.pth`` naming one shared site-packages in
each for the dependencies). Figures by ``os.wait4`` (``cli_end_to_end.timed``): medians of
wall and CPU, and the median of the rounds' paired ratios B / A.
"""

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

if not __package__:  # run as a script: find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.cli_end_to_end import timed  # noqa: E402
from benchmarks.common import load_average  # noqa: E402


def _mode(venv):
    """``cli_end_to_end.install_mode`` as that venv's interpreter sees it."""
    import subprocess

    code = ("import sys; sys.path.insert(0, sys.argv[1]); "
            "from benchmarks.cli_end_to_end import install_mode; print(install_mode())")
    out = subprocess.run([str(Path(venv) / "bin" / "python"), "-c", code,
                          str(Path(__file__).resolve().parent.parent)],
                         capture_output=True, text=True, env=_env(), check=False)
    return out.stdout.strip() or f"unknown ({out.stderr.strip()[-200:]})"


def _env():
    """This environment without PYTHONPATH, and without PYTHONDONTWRITEBYTECODE: the
    warm-up writes the bytecode, as an install has it."""
    return {k: v for k, v in os.environ.items()
            if k not in ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE")}


def measure(venvs, system, rounds, workdir):
    """{'rounds', 'venvs': [{venv, install, run_wall_s, run_cpu_s, start_wall_s,
    start_cpu_s}, ...], 'ratio_run_cpu_s', ...}: medians, and the paired ratios B / A."""
    env = _env()
    cmds = []
    for i, venv in enumerate(venvs):
        out = Path(workdir) / f"out{i}"
        cmds.append({
            "run": [str(Path(venv) / "bin" / "phri-cosim"), "run", "--system", str(system),
                    "--scenario", "scenario1", "--controller", "VIC+IFC", "--out", str(out),
                    "--force"],
            "start": [str(Path(venv) / "bin" / "python"), "-c", "pass"]})
    times = [{"run": [], "start": []} for _ in venvs]
    for c in cmds:  # warm-up: bytecode, page cache
        for key in ("run", "start"):
            timed(c[key], workdir, env)
    order = list(range(len(venvs)))
    for r in range(rounds):
        for i in (order if r % 2 == 0 else order[::-1]):
            for key in ("run", "start"):
                times[i][key].append(timed(cmds[i][key], workdir, env))
    result = {"rounds": rounds, "venvs": [
        {"venv": str(v), "install": _mode(v), **{
            f"{key}_{m}": statistics.median(t[m] for t in times[i][key])
            for key in ("run", "start") for m in ("wall_s", "cpu_s")}}
        for i, v in enumerate(venvs)]}
    a, b = times
    for key in ("run", "start"):
        for m in ("wall_s", "cpu_s"):
            result[f"ratio_{key}_{m}"] = statistics.median(
                y[m] / x[m] for x, y in zip(a[key], b[key], strict=True))
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks.install_modes",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--venv", action="append", required=True,
                        help="a virtual environment with phri-cosim installed (twice: A, B)")
    parser.add_argument("--system", required=True,
                        help="the exported system (benchmarks.cli_end_to_end.export)")
    parser.add_argument("--rounds", type=int, default=25)
    args = parser.parse_args(argv)
    if len(args.venv) != 2:
        parser.error("give --venv twice")
    before = load_average()
    with tempfile.TemporaryDirectory() as work:
        r = measure(args.venv, args.system, args.rounds, work)
    for f in r["venvs"]:
        print(f"{f['venv']} ({f['install']}): run {f['run_wall_s'] * 1e3:.1f} ms wall, "
              f"{f['run_cpu_s'] * 1e3:.1f} ms CPU; python -c pass {f['start_wall_s'] * 1e3:.1f} "
              f"ms wall, {f['start_cpu_s'] * 1e3:.1f} ms CPU")
    print(f"B / A, median of {r['rounds']} paired rounds: run wall {r['ratio_run_wall_s']:.3f}, "
          f"CPU {r['ratio_run_cpu_s']:.3f}; python -c pass wall {r['ratio_start_wall_s']:.3f}, "
          f"CPU {r['ratio_start_cpu_s']:.3f}")
    print(f"load average {before} -> {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
