"""Bench section 1: the per-step cost of the closed loop (scenario1, VIC+IFC, seed 0, h = 10 ms).

Variants: the in-process core loop (the floor, ``orchestrator.study.inprocess``), our
master over the two Python FMUs (Gauss-Seidel and Jacobi), our master with the native
plant, our master over both native FMUs (no Python inside either FMU), the project's C
host harness (``tests/host_harness``), and libcosim and Ecos over the same ``.ssp`` with
the Python FMUs (each in a child process: ``benchmarks/libcosim_step.py``,
``benchmarks/ecos_step.py``). They are measured
round-robin, ``repeats`` times each, and the medians are compared, so a change of load
hits all of them alike. Per step means the stepping loop alone (the master's
``Master._loop``, libcosim's ``step``; for the core loop, the run minus building the
cores); ``run_ms`` is the whole call.
"""

import contextlib
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import (
    CONTROLLER,
    ROOT,
    SCENARIO,
    SEED,
    compile_c_host,
    not_available,
    plain_c_host_env,
    reason,
)

HOST_HARNESS_SOURCE = ROOT / "tests" / "host_harness" / "fmi_harness.c"
LIBCOSIM_CHILD = Path(__file__).resolve().parent / "libcosim_step.py"
ECOS_CHILD = Path(__file__).resolve().parent / "ecos_step.py"


@contextlib.contextmanager
def _master_loop_timer():
    """Time ``Master._loop`` (the stepping loop) without touching master.py: a wrapper
    installed on the class for the duration. Yields the list the times go to, or None
    when the master has no ``_loop`` (then the run's ``elapsed_s`` is used)."""
    from orchestrator.engine import master

    original = master.Master.__dict__.get("_loop")
    if original is None:
        yield None
        return
    times = []

    def timed(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            times.append(time.perf_counter() - t)

    master.Master._loop = timed
    try:
        yield times
    finally:
        master.Master._loop = original


def _measure_in_process():
    from orchestrator.study.inprocess import build_cores, run_in_process

    t = time.perf_counter()
    build_cores(SCENARIO, CONTROLLER, SEED)
    build = time.perf_counter() - t
    t = time.perf_counter()
    df = run_in_process(SCENARIO, CONTROLLER, SEED)
    run = time.perf_counter() - t
    n = len(df) - 1
    return {"us_per_step": (run - build) / n * 1e6, "run_ms": run * 1e3,
            "setup_ms": build * 1e3, "n_steps": n}


def _measure_master(fmus, algorithm):
    import orchestrator

    with _master_loop_timer() as loops:
        t = time.perf_counter()
        res = orchestrator.run(SCENARIO, CONTROLLER, SEED, fmus=fmus, algorithm=algorithm)
        run = time.perf_counter() - t
    n = res.config["n_steps"]
    loop = loops[-1] if loops else res.elapsed_s
    return {"us_per_step": loop / n * 1e6, "run_ms": run * 1e3,
            "setup_ms": (run - loop) * 1e3, "n_steps": n, "loop_timed": bool(loops)}


def _child_available(module, package):
    import importlib.util

    # found, not imported: libcosim and Ecos run in child processes (libcosim_step.py,
    # ecos_step.py)
    if importlib.util.find_spec(module) is None:
        return f"{package} is not installed; pip install {package}"
    return None


def _exit_status(returncode):
    if returncode < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-returncode).name}"
    return f"exited with {returncode}"


def _measure_child(label, child, job):
    """One JSON line of figures from a child process (``child``): a crash there, at exit
    included, raises this variant's error with the child's message. The child's TMPDIR
    is a folder of its own, removed afterwards: Ecos extracts the SSP into
    ``TMPDIR/ecos_ssp_*`` and never removes it, and a crashed child cannot."""
    with tempfile.TemporaryDirectory(prefix="phri-bench-child-") as tmp:
        proc = subprocess.run([sys.executable, str(child)], input=json.dumps(job),
                              capture_output=True, text=True, timeout=600,
                              env={**os.environ, "TMPDIR": tmp})
    if proc.returncode != 0:
        tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
        printed = " after printing its figures" if proc.stdout.strip() else ""
        raise RuntimeError(f"the {label} child process {_exit_status(proc.returncode)}"
                           f"{printed}: {tail or 'no message'}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def measure_libcosim(ssp, n_steps, columns, child=LIBCOSIM_CHILD):
    """libcosim's figures from a child process (``child``, ``libcosim_step.py``)."""
    return _measure_child("libcosim", child,
                          {"ssp": str(ssp), "n_steps": n_steps, "columns": columns})


def measure_ecos(ssp, n_steps, step_s, child=ECOS_CHILD):
    """Ecos's figures from a child process (``child``, ``ecos_step.py``)."""
    out = _measure_child("Ecos", child, {"ssp": str(ssp), "n_steps": n_steps, "step_s": step_s})
    out["note"] = "step(n) in one call, no listener (libcosim records every output)"
    return out


def _host_harness(ctx, plant_fmu):
    """The project's C host harness over (plant_fmu, our controller): its us_per_step."""
    if not HOST_HARNESS_SOURCE.is_file():
        return not_available("tests/host_harness/fmi_harness.c is not in this checkout yet")
    exe, why = compile_c_host(ctx, HOST_HARNESS_SOURCE, "fmi_harness")
    if exe is None:
        return not_available(why)
    out = ctx.workdir / "harness.csv"
    cmd = [str(exe), "--plant", str(plant_fmu), "--controller", str(ctx.fmus["controller"]),
           "--stop", "12", "--step", "0.01", "--algorithm", "gauss-seidel",
           "--set", "controller.variable_impedance=true",
           "--set", "controller.internal_force_control=true",
           "--set", f"plant.seed={SEED}", "--out", str(out), "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=plain_c_host_env(),
                          timeout=300)
    if proc.returncode != 0:
        return not_available(f"fmi_harness exited with {proc.returncode}: "
                             f"{(proc.stderr or proc.stdout).strip()[:300]}")
    fields = dict(kv.split("=", 1) for line in proc.stdout.splitlines()
                  for kv in line.split() if "=" in kv)
    try:
        steps, loop_s = int(fields["steps"]), float(fields["loop_s"])
        init_s = float(fields.get("init_s", "nan"))
    except (KeyError, ValueError):
        return not_available(f"fmi_harness printed no timing line: {proc.stdout.strip()[:200]}")
    return {"us_per_step": loop_s / steps * 1e6, "run_ms": (init_s + loop_s) * 1e3,
            "setup_ms": init_s * 1e3, "n_steps": steps,
            "note": "the harness writes a CSV row per step inside its timed loop"}


def _variants(ctx):
    """name -> a call returning one sample, and name -> why for the variants not run."""
    variants = {
        "in_process": _measure_in_process,
        "master_python_fmus_gauss_seidel": lambda: _measure_master(ctx.pair, "gauss-seidel"),
        "master_python_fmus_jacobi": lambda: _measure_master(ctx.pair, "jacobi"),
    }
    skipped = {}
    if "plant_native" in ctx.fmus:
        native = {"plant": str(ctx.fmus["plant_native"]), "controller": ctx.pair["controller"]}
        variants["master_native_plant_gauss_seidel"] = lambda: _measure_master(
            native, "gauss-seidel")
    else:
        skipped["master_native_plant_gauss_seidel"] = not_available(
            "no TableHumanPlantNative.fmu (phri-cosim build makes it when a C compiler is found)")
    if "plant_native" in ctx.fmus and "controller_native" in ctx.fmus:
        both = {"plant": str(ctx.fmus["plant_native"]),
                "controller": str(ctx.fmus["controller_native"])}
        variants["master_native_fmus_gauss_seidel"] = lambda: _measure_master(
            both, "gauss-seidel")
    else:
        skipped["master_native_fmus_gauss_seidel"] = not_available(
            "no TableHumanPlantNative.fmu or HapticControllerNative.fmu (phri-cosim build "
            "makes them when a C compiler is found)")
    why_lc = _child_available("libcosimpy", "libcosimpy")
    why_ecos = _child_available("ecospy", "ecospy")
    if why_lc is None or why_ecos is None:
        import orchestrator

        ssp = ctx.ssp()
        ref = orchestrator.run(system=ssp, algorithm="jacobi")
        columns = [c for c in ref.timeseries.columns if c != "time"]
        n = ref.config["n_steps"]
    if why_lc is None:
        variants["libcosim"] = lambda: measure_libcosim(ssp, n, columns)
    else:
        skipped["libcosim"] = not_available(why_lc)
    if why_ecos is None:
        variants["ecos"] = lambda: measure_ecos(ssp, n, 0.01)
    else:
        skipped["ecos"] = not_available(why_ecos)
    variants["c_host_harness_python_fmus"] = lambda: _host_harness(ctx, ctx.fmus["plant"])
    if "plant_native" in ctx.fmus:
        variants["c_host_harness_native_plant"] = lambda: _host_harness(
            ctx, ctx.fmus["plant_native"])
    return variants, skipped


def section_step_cost(ctx):
    p = ctx.p
    variants, skipped = _variants(ctx)
    samples = {name: [] for name in variants}
    rounds = []  # per repeat {variant: us_per_step}, for ratios of neighbouring runs
    errors = {}
    # one untimed round first: the first core build of a process pays for the Riccati
    # iteration (then cached), which would be subtracted from a run that did not pay it
    for fn in variants.values():
        with contextlib.suppress(Exception):
            fn()
    for _ in range(p["repeats"]):
        rounds.append({})
        for name, fn in variants.items():
            if name in errors:
                continue
            try:
                r = fn()
            except Exception as exc:  # a variant that breaks is reported, the rest go on
                errors[name] = reason(exc)
                continue
            if r.get("available") is False:
                errors[name] = r["reason"]
                continue
            samples[name].append(r)
            rounds[-1][name] = r["us_per_step"]
    out = {"scenario": SCENARIO, "controller": CONTROLLER, "seed": SEED, "step_s": 0.01,
           "repeats": p["repeats"],
           "statistic": "us_per_step: median over the repeats (min_us_per_step: the minimum); "
                        "ratios: median over the repeats of the ratio within each repeat",
           "variants": {}}
    for name in variants:
        if name in errors:
            out["variants"][name] = not_available(errors[name])
            continue
        rows = samples[name]
        entry = {"available": True,
                 "us_per_step": statistics.median(r["us_per_step"] for r in rows),
                 "min_us_per_step": min(r["us_per_step"] for r in rows),
                 "run_ms": statistics.median(r["run_ms"] for r in rows),
                 "setup_ms": statistics.median(r["setup_ms"] for r in rows),
                 "n_steps": rows[0]["n_steps"],
                 "samples_us_per_step": [round(r["us_per_step"], 3) for r in rows]}
        if "note" in rows[0]:
            entry["note"] = rows[0]["note"]
        if "loop_timed" in rows[0]:
            entry["loop_timed"] = rows[0]["loop_timed"]
        out["variants"][name] = entry
    out["variants"].update(skipped)

    def paired(a, b):
        """Median over the repeats of a/b, each ratio from runs seconds apart (a burst of
        load from another process then moves both)."""
        values = [r[a] / r[b] for r in rounds if a in r and b in r and r[b] > 0]
        return statistics.median(values) if values else None

    out["ratios"] = {f"{a} / {b}": paired(a, b) for a, b in (
        ("master_python_fmus_gauss_seidel", "in_process"),
        ("master_python_fmus_jacobi", "in_process"),
        ("master_native_plant_gauss_seidel", "in_process"),
        ("master_native_fmus_gauss_seidel", "in_process"),
        ("libcosim", "master_python_fmus_jacobi"),
        ("ecos", "master_python_fmus_jacobi"),
        ("ecos", "libcosim"),
        ("libcosim", "master_python_fmus_gauss_seidel"),
        ("master_python_fmus_gauss_seidel", "master_native_plant_gauss_seidel"),
        ("c_host_harness_python_fmus", "in_process"),
        ("c_host_harness_native_plant", "in_process"))}
    return out


def print_step_cost(echo, sc):
    echo(f"\n1. per-step cost, {sc['scenario']} {sc['controller']}, h = 10 ms "
         f"({sc['statistic']}, {sc['repeats']} repeats)")
    floor = sc["variants"].get("in_process", {}).get("us_per_step")
    for name, v in sc["variants"].items():
        if not v.get("available"):
            echo(f"   {name:38s} not available: {v['reason']}")
            continue
        rel = f"{v['us_per_step'] / floor:6.2f} x floor" if floor else ""
        echo(f"   {name:38s} {v['us_per_step']:9.2f} us/step  {rel}   run {v['run_ms']:8.1f} ms")
    for k, r in sc["ratios"].items():
        if r is not None:
            echo(f"   ratio {k:42s} {r:6.2f}")
