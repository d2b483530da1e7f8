"""What the bench's sections share: the measured configuration, the targets, small helpers.

Every section takes the bench context (``benchmarks.bench.Context``): the profile's
numbers in ``ctx.p``, the FMUs in ``ctx.fmus``, a work directory, the C compiler.
"""

import os
import subprocess
from pathlib import Path

SCENARIO, CONTROLLER, SEED = "scenario1", "VIC+IFC", 0
CONTROLLERS = ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
ROOT = Path(__file__).resolve().parent.parent  # the source checkout

# the bench's targets (docs/performance.md, "Targets")
TARGET_STEP_RATIO = 3.0  # master over the Python FMUs / in-process floor, per step
TARGET_P99_US = 100.0  # controller FMU p99 from the C harness
TARGET_NATIVE_P99_US = 2.0  # HapticControllerNative.fmu p99 from the C harness
TARGET_NATIVE_STEP_RATIO = 0.5  # master over both native FMUs / in-process floor, per step
TARGET_RUNS, TARGET_SECONDS = 10_000, 600.0
TARGET_NATIVE_SECONDS = 60.0  # the 10,000 runs through both native FMUs
TARGET_NATIVE_QUIET_SECONDS = 15.0  # the same, set-up under the loop, a quiet machine
TARGET_EFFICIENCY = 0.85
FLAT_FRACTION = 0.10  # "flat": RSS grows by less than this fraction over TARGET_RUNS runs
MIN_MEMORY_RUNS = 600  # fewer runs may not reach the plateau (measured: 250-420 runs)
TARGET_CLI_WALL_NATIVE = 1.0  # phri-cosim run / Ecos's CLI, wall, both native FMUs
TARGET_CLI_RSS_MB = 40.0  # peak RSS of that run
TARGET_CLI_WALL_PYTHON = 1.2  # the same ratio with the Python FMUs
TARGET_DURATION_RSS_MB = 10.0  # a 300 s run's peak RSS over a 12 s run's
TARGET_INSTANTIATE_MS = 50.0  # fmi2Instantiate of a Python FMU, first in a process


def load_average():
    """The 1, 5 and 15 minute load averages, or None where the system has none."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on Linux
        return None


def percentiles(values_us):
    import numpy as np

    a = np.asarray(values_us, dtype=float)
    return {"n": int(a.size), "p50_us": float(np.percentile(a, 50)),
            "p99_us": float(np.percentile(a, 99)), "p999_us": float(np.percentile(a, 99.9)),
            "max_us": float(a.max()), "mean_us": float(a.mean())}


def not_available(reason):
    """The entry of a figure that was not measured, with why."""
    return {"available": False, "reason": reason}


def reason(exc, limit=300):
    """The first line of an exception, as the reason a figure was not measured."""
    return f"{type(exc).__name__}: {exc}".splitlines()[0][:limit]


def fmu_info(path):
    import zipfile

    from orchestrator.engine.fmu import file_sha256

    info = {"path": str(path), "sha256": file_sha256(path)}
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    info["loader_shim"] = any(n.startswith("binaries/linux64/") and n.endswith("_pythonfmu.so")
                              for n in names)
    return info


def compile_c_host(ctx, source, name):
    """Compile a C host against fmpy's FMI 2.0 headers, once per bench run.

    Returns (path, None), or (None, why) when there is no compiler or it fails.
    """
    if name in ctx.executables:
        return ctx.executables[name], None
    if ctx.compiler is None:
        return None, "no C compiler (set $CC, or install cc/gcc/clang)"
    if not Path(source).is_file():
        return None, f"{source} not found (run the bench from a source checkout)"
    import fmpy

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    exe = ctx.workdir / name
    cmd = [ctx.compiler, "-O2", "-std=gnu11", f"-I{headers}", str(source), "-o", str(exe), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        return None, f"compiling {Path(source).name} failed: {proc.stderr.strip()[:300]}"
    ctx.executables[name] = exe
    return exe, None


def plain_c_host_env(*drop):
    """The environment for a plain C host: no PYTHONPATH, no LD_PRELOAD (and ``drop``)."""
    gone = {"PYTHONPATH", "LD_PRELOAD", *drop}
    return {k: v for k, v in os.environ.items() if k not in gone}


def prepare_fmus(fmu_dir, workdir):
    """role -> path of the FMUs to measure, and notes (what is missing and why)."""
    from orchestrator.engine.errors import ConfigError

    notes = []
    if fmu_dir is None:
        from orchestrator.fmukit.build import build_fmus

        out = Path(workdir) / "fmus"
        built = {k: Path(v) for k, v in build_fmus(out).items()}
        fmus = {"plant": built["plant"], "controller": built["controller"]}
        for role, name in (("plant_native", "TableHumanPlantNative.fmu"),
                           ("controller_native", "HapticControllerNative.fmu")):
            if role in built:
                fmus[role] = built[role]
            else:
                notes.append(f"{name} was not built (phri-cosim build needs a C compiler on "
                             "linux64)")
        return fmus, notes
    d = Path(fmu_dir)
    fmus = {}
    for role, name in (("plant", "TableHumanPlant.fmu"), ("controller", "HapticController.fmu"),
                       ("plant_native", "TableHumanPlantNative.fmu"),
                       ("controller_native", "HapticControllerNative.fmu")):
        if (d / name).is_file():
            fmus[role] = d / name
        elif not role.endswith("_native"):
            raise ConfigError(f"--fmus {fmu_dir}: no {name} there; run phri-cosim build "
                              f"--out {fmu_dir}, or leave --fmus out to build into a "
                              "temporary directory")
        else:
            notes.append(f"no {name} in {fmu_dir}")
    return fmus, notes
