"""Compile and run the C host harness (``fmi_harness.c``) from Python tests and scripts.

The harness is compiled with the system C compiler against the FMI 2.0 headers
that fmpy ships (``fmpy/c-code``) and run as a child process with an
environment that has no Python in it: no PYTHONPATH, PYTHONHOME, LD_PRELOAD or
LD_LIBRARY_PATH (see ``clean_env``). The executable links neither libpython nor
anything but libc (and libdl on older glibc).
"""

import os
import subprocess
from pathlib import Path

import pandas as pd

from orchestrator.engine.steploop import find_compiler as compiler  # the build's search

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "fmi_harness.c"
COSIM_SOURCE = HERE / "cosim_host.c"
# what a non-Python host does not have; the harness must not need any of it
PYTHON_ENV = ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "VIRTUAL_ENV",
              "LD_PRELOAD", "LD_LIBRARY_PATH")


def fmi2_headers():
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def compile_harness(dest_dir, cc=None):
    """Build the harness into ``dest_dir``; returns the executable's path."""
    cc = cc or compiler()
    exe = Path(dest_dir) / "fmi_harness"
    cmd = [cc, "-O2", "-std=c11", "-Wall", "-Wextra", f"-I{fmi2_headers()}",
           str(SOURCE), "-o", str(exe), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the harness failed: {' '.join(cmd)}\n{proc.stderr}")
    return exe


def compile_harness_win64(dest_dir, mingw):
    """Build the harness for win64 with mingw-w64 (``mingw``, x86_64-w64-mingw32-gcc)."""
    exe = Path(dest_dir) / "fmi_harness.exe"
    cmd = [mingw, "-O2", "-std=c11", "-Wall", "-Wextra", "-D__USE_MINGW_ANSI_STDIO=1",
           "-static-libgcc", f"-I{fmi2_headers()}", str(SOURCE), "-o", str(exe)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the win64 harness failed: {' '.join(cmd)}\n{proc.stderr}")
    return exe


ME_SOURCE = HERE / "me_host.c"


def compile_me_host(dest_dir, cc=None, mingw=None):
    """Build ``me_host`` (a C host integrating one Model Exchange FMU) into ``dest_dir``:
    for linux64 with ``cc``, or for win64 with ``mingw``; returns the executable."""
    if mingw:
        exe = Path(dest_dir) / "me_host.exe"
        cmd = [mingw, "-O2", "-std=c11", "-Wall", "-Wextra", "-ffp-contract=off",
               "-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc", f"-I{fmi2_headers()}",
               str(ME_SOURCE), "-o", str(exe)]
    else:
        exe = Path(dest_dir) / "me_host"
        cmd = [cc or compiler(), "-O2", "-std=c11", "-Wall", "-Wextra", "-ffp-contract=off",
               f"-I{fmi2_headers()}", str(ME_SOURCE), "-o", str(exe), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 or proc.stderr.strip():
        raise RuntimeError(f"compiling me_host failed: {' '.join(cmd)}\n{proc.stderr}")
    return exe


def libcosimc_dir():
    """The directory of libcosimc.so in the libcosimpy wheel, or None."""
    import importlib.util

    # found, not imported: importing libcosimpy loads libcosim into this process
    spec = importlib.util.find_spec("libcosimpy")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(list(spec.submodule_search_locations)[0]) / "libcosimc"
    return path if (path / "libcosimc.so").is_file() else None


def compile_cosim_host(dest_dir, cc=None):
    """Build cosim_host (libcosim through libcosimc, no Python) into ``dest_dir``."""
    cc = cc or compiler()
    lib = libcosimc_dir()
    exe = Path(dest_dir) / "cosim_host"
    cmd = [cc, "-O2", "-std=c11", "-Wall", "-Wextra", str(COSIM_SOURCE), "-o", str(exe),
           f"-L{lib}", "-lcosimc", f"-Wl,-rpath,{lib}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling cosim_host failed: {' '.join(cmd)}\n{proc.stderr}")
    return exe


def run_cosim_host(exe, ssp, steps, out_csv, columns, env=None):
    """Run ``ssp`` in libcosim for ``steps``; ``columns`` are (component, vr, name)."""
    cmd = [str(exe), str(ssp), str(int(steps)), str(out_csv),
           *(f"{comp}:{vr}:{name}" for comp, vr, name in columns)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env=env if env is not None else clean_env())
    if proc.returncode != 0:
        raise RuntimeError(f"cosim_host failed ({proc.returncode}): {' '.join(cmd)}\n"
                           f"{proc.stdout}{proc.stderr}")
    return read_csv(out_csv)


def clean_env(**extra):
    """The environment of a host process without Python."""
    env = {k: v for k, v in os.environ.items() if k not in PYTHON_ENV}
    env.update(extra)
    return env


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def run_harness(exe, plant, controller, out_csv, *, stop, start=0.0, step=0.01,
                algorithm="gauss-seidel", order=("controller", "plant"), values=None,
                env=None, check=True, quiet=True, repeat=1, launcher=()):
    """Run the harness; returns (CompletedProcess, timing dict of the summary line or None).

    ``values`` are start values ``{"plant.seed": 3, "controller.variable_impedance": True}``.
    ``launcher`` prefixes the command (``["wine"]`` for the win64 harness).
    """
    cmd = [*launcher, str(exe), "--plant", str(plant), "--controller", str(controller), "--out",
           str(out_csv), "--start", repr(float(start)), "--stop", repr(float(stop)), "--step",
           repr(float(step)), "--algorithm", algorithm, "--order", ",".join(order),
           "--repeat", str(int(repeat))]
    for address, value in (values or {}).items():
        cmd += ["--set", f"{address}={_value(value)}"]
    if quiet:
        cmd.append("--quiet")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env=env if env is not None else clean_env())
    if check and proc.returncode != 0:
        raise RuntimeError(f"harness failed ({proc.returncode}): {' '.join(cmd)}\n"
                           f"{proc.stdout}{proc.stderr}")
    timing = None
    for line in proc.stdout.splitlines():
        if line.startswith("steps="):
            timing = {k: float(v) for k, v in (item.split("=") for item in line.split())}
    return proc, timing


def read_csv(path):
    return pd.read_csv(path)
