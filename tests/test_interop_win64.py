"""Must-show: the win64 DLLs of both native FMUs really run. The C host harness
(tests/host_harness/fmi_harness.c), cross-compiled with mingw-w64, runs
TableHumanPlantNative.fmu and HapticControllerNative.fmu in closed loop under wine
(a private WINEPREFIX) and gives the linux64 harness's rows.
The plant's Model Exchange interface runs there too: tests/host_harness/me_host.c, a C
host with its own RK4 and the FMI 2.0 event protocol, gives the same bytes under wine as
on linux64, and the Python plant's values.

Bit for bit (the CSV text of 17 significant digits, line ends aside) with the plant's
sensor noise off. With the noise on the plant's Box-Muller draws call log() and cos()
of mingw's C runtime (msvcrt), which differ from glibc's in the last bit for some
arguments: a wrist-force sample then differs by one ulp and the controller's outputs
that depend on it by a few; the test asserts those rows to 1e-12 and prints how many
values differ.

Needs x86_64-w64-mingw32-gcc and wine (Debian gcc-mingw-w64-x86-64-win32, wine64,
wine; `make debian-packages` installs them and `make test` runs it first). It skips when
either is missing, except under CI=true, where it fails.
"""

import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from host_harness.harness import (
    clean_env,
    compile_harness,
    compile_harness_win64,
    compile_me_host,
    compiler,
    read_csv,
    run_harness,
)
from tempdir import wine_prefix
from tools import MISSING_TOOL

from orchestrator.study.controllers import controller_switches

MINGW = shutil.which("x86_64-w64-mingw32-gcc")
WINE = shutil.which("wine") or shutil.which("wine64")
MISSING = [name for name, path in (("x86_64-w64-mingw32-gcc", MINGW), ("wine", WINE))
           if path is None] + (["cc"] if compiler() is None else [])


@pytest.fixture(scope="module")
def hosts(tmp_path_factory, native_plant_fmu, native_controller_fmu):
    if MISSING:
        pytest.skip(f"{MISSING_TOOL}{' and '.join(MISSING)} (Debian packages "
                    "gcc-mingw-w64-x86-64-win32 wine64 wine; `make test` installs them)")
    tmp = tmp_path_factory.mktemp("win64")
    dirs = {}
    for role, path in (("plant", native_plant_fmu), ("controller", native_controller_fmu)):
        dirs[role] = tmp / role
        with zipfile.ZipFile(path) as zf:
            dll = [n for n in zf.namelist() if n.startswith("binaries/win64/")]
            assert dll == [f"binaries/win64/{zf.filename.rsplit('/', 1)[-1][:-4]}.dll"], dll
            zf.extractall(dirs[role])
    # one wine prefix per machine, in the user cache (tests/tempdir.py); wine's own
    # temporary folder (its server socket, wine-XXXXXX) inside this test's folder
    (tmp / "winetmp").mkdir()
    env = clean_env(WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=", DISPLAY="",
                    TMPDIR=str(tmp / "winetmp"))
    env["WINEPREFIX"] = str(wine_prefix(env))
    yield {"linux": compile_harness(tmp), "win64": compile_harness_win64(tmp, MINGW),
           "dirs": dirs, "env": env, "tmp": tmp}
    subprocess.run([shutil.which("wineserver") or "wineserver", "-k"], env=env,
                   capture_output=True, timeout=60)  # no server left running on its socket


def run_both(hosts, name, values):
    rows = {}
    for platform in ("linux", "win64"):
        out = hosts["tmp"] / f"{name}-{platform}.csv"
        proc, _ = run_harness(hosts[platform], hosts["dirs"]["plant"],
                              hosts["dirs"]["controller"], out, stop=12.0, values=values,
                              env=hosts["env"] if platform == "win64" else None,
                              launcher=[WINE] if platform == "win64" else ())
        text = out.read_bytes().replace(b"\r\n", b"\n")
        rows[platform] = (text, read_csv(out))
    return rows


@pytest.mark.parametrize(("controller", "scenario"), [
    ("SIC", "scenario1"), ("VIC", "scenario2"), ("SIC+IFC", "scenario2"),
    ("VIC+IFC", "scenario1")])
def test_win64_closed_loop_equals_linux64_bit_for_bit_without_noise(hosts, controller,
                                                                     scenario):
    values = {f"controller.{k}": v for k, v in controller_switches(controller).items()}
    values.update({"plant.scenario": scenario, "plant.F_noise": 0.0, "plant.v_noise": 0.0})
    rows = run_both(hosts, f"{controller}-{scenario}", values)
    (linux_text, linux), (win_text, _) = rows["linux"], rows["win64"]
    assert len(linux) == 1201 and np.ptp(linux["plant.x"]) > 0.1
    assert win_text == linux_text


def test_win64_closed_loop_with_noise_equals_linux64_to_1e12(hosts):
    values = {f"controller.{k}": v for k, v in controller_switches("VIC+IFC").items()}
    values["plant.seed"] = 3
    rows = run_both(hosts, "noise", values)
    linux, win = rows["linux"][1].to_numpy(), rows["win64"][1].to_numpy()
    assert linux.shape == win.shape == (1201, 17)
    gap = float(np.abs(linux - win).max())
    differ = int((linux != win).sum())
    print(f"\nwin64 (wine) vs linux64 harness, VIC+IFC scenario1 seed 3, noise on: {differ} of "
          f"{linux.size} values differ (mingw's log/cos), max abs difference {gap:.3g}")
    assert gap <= 1e-12


def test_wine_runs_no_linux_binary(hosts):
    """The win64 run really loads the DLLs: with them removed, the harness cannot start."""
    broken = hosts["tmp"] / "nodll"
    shutil.copytree(hosts["dirs"]["controller"], broken)
    shutil.rmtree(broken / "binaries" / "win64")
    proc = subprocess.run([WINE, str(hosts["win64"]), "--plant", str(hosts["dirs"]["plant"]),
                           "--controller", str(broken), "--stop", "0.1", "--out",
                           str(hosts["tmp"] / "x.csv"), "--quiet"], capture_output=True,
                          text=True, timeout=120, env=hosts["env"])
    assert proc.returncode == 2
    assert "cannot load" in proc.stderr and "HapticControllerNative.dll" in proc.stderr


# -- the plant as Model Exchange (tests/host_harness/me_host.c) --------------------------

ME_STEPS, ME_STEP = 400, 0.01


def me_input(k):
    """me_host's input (no libm, so both builds feed the same doubles)."""
    return 40.0 * ((k % 50) / 25.0 - 1.0) + (15.0 if (k // 7) % 2 else -15.0)


def run_me_host(hosts, platform, reals):
    """me_host over the unpacked native plant as Model Exchange: rows of x, v, v_meas,
    F_h, F_r_meas, F_r_act after each step."""
    from fmpy import read_model_description

    md = read_model_description(str(hosts["dirs"]["plant"] / "modelDescription.xml"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = ["x", "v", "v_meas", "F_h", "F_r_meas", "F_r_act"]
    exe = compile_me_host(hosts["tmp"], mingw=MINGW if platform == "win64" else None)
    out = hosts["tmp"] / f"me-{platform}.csv"
    cmd = [str(exe), str(hosts["dirs"]["plant"]), md.modelExchange.modelIdentifier, md.guid,
           "--steps", str(ME_STEPS), "--step", repr(ME_STEP), "--input", str(vr["F_r"]),
           "--outputs", ",".join(str(vr[o]) for o in outputs), "--out", str(out),
           "--real", f"{vr['Ts']}={ME_STEP!r}",
           *(a for name, value in reals.items() for a in ("--real", f"{vr[name]}={value!r}"))]
    if platform == "win64":
        cmd = [WINE, *cmd]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env=hosts["env"] if platform == "win64" else clean_env())
    assert proc.returncode == 0, proc.stderr
    text = out.read_bytes().replace(b"\r\n", b"\n")
    return text, np.loadtxt(out, delimiter=",", ndmin=2), outputs


def test_the_plant_as_model_exchange_on_win64_equals_linux64_and_the_python_plant(hosts):
    """A C host integrates the plant's ME interface with RK4: under wine (the win64 DLL)
    bit for bit what the linux64 build gives, with the noise off; both equal the Python
    plant to 1e-9 (RK4 is exact on the table's parabola between samples)."""
    from plant_fmu.core import PlantParams, TableHumanPlant

    quiet = {"v_noise": 0.0, "F_noise": 0.0}
    linux_text, linux, outputs = run_me_host(hosts, "linux", quiet)
    win_text, _, _ = run_me_host(hosts, "win64", quiet)
    assert linux.shape == (ME_STEPS, 1 + len(outputs)) and np.ptp(linux[:, 1]) > 0.1
    assert win_text == linux_text
    plant = TableHumanPlant(PlantParams(**quiet))
    reference = np.array([plant.step(k * ME_STEP, ME_STEP, me_input(k)) for k in range(ME_STEPS)])
    columns = [list(plant.outputs._fields).index(o) for o in outputs]
    gap = float(np.abs(linux[:, 1:] - reference[:, columns]).max())
    print(f"\nme_host (RK4) over the plant's ME interface: win64 == linux64 byte for byte; "
          f"max |linux64 - Python plant| = {gap:.3g}")
    assert gap <= 1e-9
