"""Our FMI 3.0 FMUs in a host that is not ours in Python: a plain C FMI 3.0 co-simulation host
(tests/host_harness/fmi3_host.c, compiled here against fmpy's FMI 3.0 headers) runs the
closed loop of HapticControllerNative3 and TableHumanPlantNative3, bit for bit the master's
all-FMI 2.0 run of the same system."""

import struct
import subprocess
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from tools import need

import orchestrator
from orchestrator.fmukit.native import fmi2_headers
from orchestrator.fmukit.native_fmi3 import PLATFORM

HERE = Path(__file__).resolve().parent
STOP, H = 12.0, 0.01


@pytest.fixture(scope="module")
def built(tmp_path_factory, native_fmus):
    """The C FMI 3.0 host, compiled here, and the native FMUs of the session's build
    (tests/conftest.py)."""
    cc = need("cc", "the test compiles the host")
    out = tmp_path_factory.mktemp("hosts3")
    host = out / "fmi3_host"
    subprocess.run([cc, "-O2", "-std=c11", "-D_POSIX_C_SOURCE=200809L", f"-I{fmi2_headers()}",
                    str(HERE / "host_harness" / "fmi3_host.c"), "-o", str(host), "-ldl"],
                   check=True, capture_output=True, text=True)
    return {"host": host, "cc": cc, "out": out, **native_fmus}


def _fmu(path, tmp):
    md = read_model_description(str(path))
    ident = md.coSimulation.modelIdentifier
    lib = Path(extract(str(path), str(tmp / ident))) / "binaries" / PLATFORM / f"{ident}.so"
    return md, ident, lib, {v.name: v.valueReference for v in md.modelVariables}


def _hex_floats(line):
    return [float.fromhex(x) for x in line.split(",")]


def test_c_fmi3_host_closed_loop_equals_the_master_all_fmi2_run(built, tmp_path):
    ref = orchestrator.run("scenario1", "VIC+IFC", seed=3,
                           fmus={"plant": built["plant2"], "controller": built["controller2"]})
    assert ref.config["order"] == ["controller", "plant"]  # the host steps A, then B
    cm, cident, clib, cvr = _fmu(built["controller3"], tmp_path)
    pm, pident, plib, pv = _fmu(built["plant3"], tmp_path)
    columns = [c for c in ref.timeseries.columns if c != "time"]
    specs = [f"A>B:{cvr['F_r_cmd']}:{pv['F_r']}", f"B>A:{pv['v_meas']}:{cvr['v_meas']}",
             f"B>A:{pv['F_r_meas']}:{cvr['F_r_meas']}",
             f"B.s:{pv['scenario']}=scenario1", f"B.i:{pv['seed']}=3",
             f"A.b:{cvr['variable_impedance']}=1", f"A.b:{cvr['internal_force_control']}=1"]
    for col in columns:
        comp, _, var = col.partition(".")
        specs.append(f"A.o:{cvr[var]}" if comp == "controller" else f"B.o:{pv[var]}")
    out = tmp_path / "host.csv"
    proc = subprocess.run([str(built["host"]), str(clib), cident,
                           cm.guid,
                           str(plib), pident, pm.guid, repr(STOP), repr(H), str(out), *specs],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = [_hex_floats(line) for line in out.read_text().splitlines()]
    assert len(rows) == len(ref.timeseries) == round(STOP / H) + 1
    expected = ref.timeseries[["time", *columns]].to_numpy()
    for k in (1, 100, len(rows) - 1):  # a row's bits, then all of them
        assert struct.pack(f"{len(rows[k])}d", *rows[k]) == expected[k].tobytes(), k
    assert [list(r) for r in expected] == rows


def test_host_is_plain_c_without_python(built):
    readelf = need("readelf", "the test reads the host's dynamic section")
    dynamic = subprocess.run([readelf, "-d", str(built["host"])], capture_output=True,
                             text=True, check=True).stdout
    assert "python" not in dynamic.lower()
