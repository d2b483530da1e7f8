"""The loader shim in the built FMUs (orchestrator/fmukit/shim), and the build without it.

The shimmed FMUs also run in Python hosts: the rest of the suite (fmpy master,
libcosim, batches, validation) loads them through the shim, which then uses the
host's interpreter instead of loading a second one.
"""

import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest
import pythonfmu
from fmpy.validation import validate_fmu
from tools import need, needs

from orchestrator.fmukit.shim import libpython, platform_supported

pytestmark = [pytest.mark.skipif(not platform_supported(), reason="the shim is for linux64 only"),
              needs("cc", why="the shim is compiled with the system C compiler")]
PYTHONFMU_BINARY = (Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64"
                    / "libpythonfmu-export.so")
IDENTIFIERS = {"plant": "TableHumanPlant", "controller": "HapticController"}


@pytest.mark.parametrize("role", IDENTIFIERS)
def test_the_linux64_binary_is_the_shim_and_pythonfmus_sits_beside_it(built_fmus, role,
                                                                      tmp_path):
    identifier = IDENTIFIERS[role]
    with zipfile.ZipFile(built_fmus[role]) as zf:
        shim = zf.read(f"binaries/linux64/{identifier}.so")
        inner = zf.read(f"binaries/linux64/{identifier}_pythonfmu.so")
        names = zf.namelist()
    assert inner == PYTHONFMU_BINARY.read_bytes()
    assert f"binaries/win64/{identifier}.dll" in names  # untouched
    lib, _ = libpython()
    assert f"phri-cosim libpython: {lib}".encode() in shim
    assert f"phri-cosim inner binary: {identifier}_pythonfmu.so".encode() in shim
    assert b"_Py_NoneStruct" not in shim  # it needs no Python symbol to load
    nm = need("nm", why="the shim's undefined symbols are listed with `nm -D`")
    path = tmp_path / "shim.so"
    path.write_bytes(shim)
    undefined = subprocess.run([nm, "-D", "--undefined-only", str(path)],
                               capture_output=True, text=True, check=True).stdout.split()
    assert [s for s in undefined if s.startswith(("Py", "_Py"))] == []


PYTHON_HOST = textwrap.dedent("""
    import sys
    from fmpy import simulate_fmu
    result = simulate_fmu(sys.argv[1], stop_time=0.5, output=["F_r_cmd"])
    maps = open("/proc/self/maps").read().split("\\n")
    libs = {line.split()[-1] for line in maps if "libpython" in line}
    print(len(result), len(libs))
""")


def test_in_a_python_host_the_shim_uses_the_hosts_interpreter(built_fmus):
    """$PHRI_COSIM_LIBPYTHON points nowhere, yet the FMU runs: it is never consulted."""
    env = {**os.environ, "PHRI_COSIM_LIBPYTHON": "/nonexistent/libpython3.so"}
    proc = subprocess.run([sys.executable, "-c", PYTHON_HOST, built_fmus["controller"]],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    rows, libpythons = map(int, proc.stdout.split())
    assert rows == 51
    assert libpythons <= 1  # no second interpreter mapped (0: a statically linked python)


def test_build_without_a_compiler_makes_plain_pythonfmu_fmus_and_says_so(tmp_path):
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc")}
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "build", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "note: no C compiler found" in proc.stderr
    assert "no TableHumanPlantNative.fmu" in proc.stderr
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == [
        "HapticController.fmu", "HapticController2D.fmu", "TableHumanPlant.fmu",
        "TableHumanPlant2D.fmu"]
    for identifier in IDENTIFIERS.values():
        fmu = tmp_path / f"{identifier}.fmu"
        with zipfile.ZipFile(fmu) as zf:
            assert zf.read(f"binaries/linux64/{identifier}.so") == PYTHONFMU_BINARY.read_bytes()
            assert f"binaries/linux64/{identifier}_pythonfmu.so" not in zf.namelist()
        assert validate_fmu(str(fmu)) == []


def test_build_without_a_shared_libpython_keeps_pythonfmus_binary(tmp_path, monkeypatch):
    import orchestrator.fmukit.shim as shim
    from orchestrator.fmukit.build import _build

    def static_python():
        raise shim.ShimError("this Python has no shared libpython (a test)")

    monkeypatch.setattr(shim, "libpython", static_python)
    paths, notes = _build(tmp_path)
    assert sorted(paths) == ["controller", "controller2d", "controller_native",
                             "controller_native3", "plant", "plant2d", "plant_native",
                             "plant_native3"]
    shim_notes = [n for n in notes if "x86_64-w64-mingw32-gcc" not in n]  # win64: optional
    assert len(shim_notes) == 4 and all("could not be built: this Python has no shared "
                                        "libpython" in n for n in shim_notes)
    with zipfile.ZipFile(paths["controller"]) as zf:
        assert "binaries/linux64/HapticController_pythonfmu.so" not in zf.namelist()
