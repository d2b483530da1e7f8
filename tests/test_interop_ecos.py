"""Ecos (PyPI ecospy: a C++ co-simulation engine that reads SSP) runs our exported .ssp
unchanged and equals our Jacobi run: through ecospy to 1e-9, through its ``ecos``
command-line binary to the 6 decimals its CSV prints. Python FMUs and the native ones.

How Ecos lines up with us: its fixed-step algorithm steps every instance from t_k and
then transfers outputs to inputs, our Jacobi master (as libcosim). Row 0 is the outputs
after initialisation, row k+1 the outputs after step k; Ecos's time is a running sum
of steps (17 s = 16.999999999999858 after 1700 steps of 0.01 s), ours t0 + k h, so
time agrees to 1e-12. Ecos applies ONE named parameter set at initialisation: every
set our writer emits is named ``default`` (``orchestrator.engine.ssp.PARAMETER_SET``).

Ecos runs in child processes (``host_ecos.py``; the ``ecos`` binary), as libcosim does
in its tests: a native engine that aborts at exit cannot take the test run with it.
"""

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from tempdir import child_env

import orchestrator
from orchestrator.engine.ssp import PARAMETER_SET

ecospy = pytest.importorskip("ecospy")
HOST = Path(__file__).with_name("host_ecos.py")
CSV_DECIMALS = 6  # the ecos binary writes its CSV with printf %f


def ecos_binary(tmp_path):
    """The ``ecos`` executable ecospy ships (its wheel installs it without the execute bit,
    so a copy is made executable)."""
    src = Path(ecospy.__file__).parent / "binaries" / "ecos"
    exe = tmp_path / "ecos"
    shutil.copy2(src, exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def run_ecospy(tmp_path, ssp, columns, n, step, parameter_set=True):
    out = tmp_path / ("ecos.csv" if parameter_set else "ecos_no_set.csv")
    cmd = [sys.executable, str(HOST), str(ssp), str(n), repr(step), str(out), *columns]
    if not parameter_set:
        cmd.append("--no-parameter-set")
    with child_env(PYTHONPATH=os.pathsep.join(sys.path)) as env:  # Ecos's ecos_ssp_* go
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    cost = float(next(line.split()[1] for line in proc.stdout.splitlines()
                      if line.startswith("ECOS_US_PER_STEP")))
    return pd.read_csv(out), cost


def run_ecos_cli(tmp_path, ssp, n, step):
    work = tmp_path / "ecos_cli"
    work.mkdir()
    proc = subprocess.run([str(ecos_binary(tmp_path)), "simulate", "--path", str(ssp),
                           "--stepSize", repr(step), "--stopTime", repr(n * step),
                           "--parameterSet", PARAMETER_SET, "--noParallel", "-l", "warn"],
                          cwd=work, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "TMPDIR": str(work)})  # its ecos_ssp_* here
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (csv,) = work.glob("*.csv")
    df = pd.read_csv(csv, skipinitialspace=True)
    df.columns = [c.split("[")[0].replace("::", ".", 1) for c in df.columns]
    return df


def check_against_ours(tmp_path, ours, ssp):
    df = ours.timeseries
    columns = [c for c in df.columns if c != "time"]
    n = len(df) - 1
    step = float(df["time"].iloc[1] - df["time"].iloc[0])
    ec, cost = run_ecospy(tmp_path, ssp, columns, n, step)
    assert ec.shape == df.shape
    np.testing.assert_allclose(ec["time"], df["time"], rtol=0, atol=1e-12)
    gap = float(np.abs(ec[columns].to_numpy() - df[columns].to_numpy()).max())

    cli = run_ecos_cli(tmp_path, ssp, n, step)
    assert list(cli["iterations"]) == list(range(n + 1))
    np.testing.assert_allclose(cli["time"], df["time"], rtol=0, atol=10.0 ** -CSV_DECIMALS)
    values = cli[columns].to_numpy()
    gap_cli = float(np.abs(values - df[columns].to_numpy()).max())
    # %f rounds to 6 decimals: half a unit of the last place, plus Ecos's own difference
    # from us (its time is a running sum: a value on a rounding boundary may go either way)
    bound = 0.5 * 10.0 ** -CSV_DECIMALS + 1e-9
    excess = np.abs(values - df[columns].to_numpy()) - bound
    worst = np.unravel_index(np.argmax(excess), excess.shape)
    assert excess.max() <= 0, (columns[worst[1]], worst[0], values[worst],
                               df[columns].to_numpy()[worst])
    return gap, gap_cli, cost, columns, n, step


def test_ecos_runs_the_exported_ssp_equal_to_our_jacobi_run(tmp_path, built_fmus):
    ssp = tmp_path / "system.ssp"
    ours = orchestrator.run("scenario2", "VIC+IFC", 4, {"controller.b0": 25.0},
                            algorithm="jacobi", fmus=built_fmus, export_ssp=ssp)
    gap, gap_cli, cost, columns, n, step = check_against_ours(tmp_path, ours, ssp)
    print(f"\nEcos, pythonfmu FMUs, scenario2 VIC+IFC jacobi: max |ecospy - ours| = {gap:.3g}, "
          f"max |ecos CLI CSV - ours| = {gap_cli:.3g}; Ecos {cost:.1f} us/step")
    assert gap <= 1e-9
    # the bindings matter: without the named parameter set Ecos applies none of them
    plain, _ = run_ecospy(tmp_path, ssp, columns, n, step, parameter_set=False)
    assert np.abs(plain[columns].to_numpy() - ours.timeseries[columns].to_numpy()).max() > 1e-3


@pytest.mark.parametrize("native_controller", [False, True])
def test_ecos_runs_the_native_fmus_equal_to_our_jacobi_run(tmp_path, built_fmus,
                                                           native_plant_fmu,
                                                           native_controller_fmu,
                                                           native_controller):
    ssp = tmp_path / "native.ssp"
    fmus = {**built_fmus, "plant": native_plant_fmu}
    if native_controller:
        fmus["controller"] = native_controller_fmu
    ours = orchestrator.run("scenario1", "SIC+IFC", 2, algorithm="jacobi", fmus=fmus,
                            export_ssp=ssp)
    gap, gap_cli, cost, *_ = check_against_ours(tmp_path, ours, ssp)
    which = "native controller" if native_controller else "pythonfmu controller"
    print(f"\nEcos, native plant + {which}: max |ecospy - ours| = {gap:.3g}, "
          f"max |ecos CLI CSV - ours| = {gap_cli:.3g}; Ecos {cost:.1f} us/step")
    assert gap <= 1e-9
