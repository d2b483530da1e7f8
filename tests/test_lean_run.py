"""The lean run path: the CSV written without pandas (the same bytes pandas wrote), the rows
streamed to the file as they are made (the same file and metrics as the in-memory table),
and a ``phri-cosim run`` that imports neither pandas nor matplotlib."""

import gc
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import orchestrator
from orchestrator.engine.errors import FMUError
from orchestrator.engine.recording import (
    csv_header,
    csv_text,
    read_timeseries,
    write_csv_records,
)
from orchestrator.study.metrics import (
    METRIC_COLUMNS,
    METRIC_INPUTS,
    compute_metrics,
    metrics_from_timeseries,
)

ROOT = Path(__file__).resolve().parent.parent


def _nasty_table(rows=600, cols=7, seed=3):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((rows, cols)) * 10.0 ** rng.integers(-310, 308, (rows, cols))
    a[3, 2] = np.nan
    a[4, :] = np.nan
    a[5, 0], a[5, 1], a[5, 2], a[5, 3] = -0.0, np.inf, -np.inf, 5e-324
    a[6, :] = (1.0, 2.0, 0.1, 1 / 3, 1e16, 123456789012345678.0, -2.5)
    return a


def test_csv_text_is_the_bytes_pandas_wrote_and_reads_back_bit_exact():
    a = _nasty_table()
    columns = ["time", "plant.x", "a,b", 'q"uote', "plant.v", "c", "d"]
    text = csv_header(columns) + csv_text(a)
    assert text == pd.DataFrame(a, columns=columns).to_csv(index=False, float_format="%.17g")
    back = pd.read_csv(__import__("io").StringIO(text)).to_numpy()
    finite = ~np.isnan(a)
    assert np.array_equal(np.isnan(back), ~finite)
    assert np.array_equal(back[finite].view(np.int64), a[finite].view(np.int64))  # -0.0 too


def test_metric_records_are_the_text_pandas_wrote(tmp_path):
    rows = [{"run_id": "abc", "scenario": "scenario1", "controller": "VIC+IFC", "seed": 3,
             "ISE": 0.044880123456789, "ITSE": float("nan"), "E_r": 1e-300, "E_h": 12.0,
             "status": "failed, at t = 1", "controller.b0": 22, "flag": True,
             "none": None, "big": 1e16}]
    write_csv_records(tmp_path / "m.csv", rows)
    assert (tmp_path / "m.csv").read_text() == pd.DataFrame(rows).to_csv(index=False)


@pytest.fixture(scope="module")
def native(native_plant_fmu, native_controller_fmu):
    return {"plant": native_plant_fmu, "controller": native_controller_fmu}


@pytest.mark.parametrize("loop", ["c", "python"])
def test_streamed_run_writes_the_file_and_metrics_of_the_in_memory_run(tmp_path, native,
                                                                       monkeypatch, loop):
    """Several chunks of rows (8 500 steps, chunks of 4 096) and a row kept in five, so
    the chunk boundaries fall inside the decimation."""
    if loop == "python":
        monkeypatch.setenv("PHRI_COSIM_STEP_LOOP", "python")
    kw = {"fmus": native, "step": 0.002, "output_interval": 0.01}
    whole = orchestrator.run("scenario2", "VIC+IFC", 4, out=tmp_path / "whole", **kw)
    streamed = orchestrator.run("scenario2", "VIC+IFC", 4, out=tmp_path / "stream", stream=True,
                                **kw)
    assert whole.config["loop"] == streamed.config["loop"] == loop
    assert whole.config["n_steps"] == 8500  # 17 s: three chunks of steps
    a = (tmp_path / "whole" / "timeseries.csv").read_bytes()
    assert a == (tmp_path / "stream" / "timeseries.csv").read_bytes()
    assert whole.rows == streamed.rows == 1701
    assert not (tmp_path / "stream" / "timeseries.csv.part").exists()
    # the metrics: of every communication point, bit for bit the same
    assert list(whole.metrics) == list(METRIC_COLUMNS)
    for name in METRIC_COLUMNS:
        x, y = whole.metrics[name], streamed.metrics[name]
        assert math.isfinite(x) and np.float64(x).tobytes() == np.float64(y).tobytes(), name
    assert (tmp_path / "whole" / "metrics.csv").read_bytes() == \
        (tmp_path / "stream" / "metrics.csv").read_bytes()
    # the same as the metrics of the whole DataFrame, as they were computed before
    full = orchestrator.run("scenario2", "VIC+IFC", 4, fmus=native, step=0.002)
    assert full.metrics == whole.metrics == metrics_from_timeseries(full.timeseries)
    series = full.timeseries  # as the metrics were computed before: a pandas Series each
    assert full.metrics == compute_metrics(series["time"], *(series[f"plant.{n}"]
                                                             for n in METRIC_INPUTS))
    assert np.array_equal(full.timeseries.to_numpy()[::5], whole.timeseries.to_numpy())
    # the streamed result's table is read back from its file, to the same bits
    assert np.array_equal(streamed.timeseries.to_numpy(), whole.timeseries.to_numpy())
    assert streamed.units == whole.units == streamed.timeseries.attrs["units"]
    record = json.loads((tmp_path / "stream" / "run.json").read_text())
    assert record["rows"] == 1701
    assert record["files"] == ["timeseries.csv", "metrics.csv", "metrics.units.json", "run.json"]
    assert record["output"] == {"timeseries": "csv", "parquet": False, "streamed": True}
    assert json.loads((tmp_path / "whole" / "run.json").read_text())["output"]["streamed"] \
        is False


def test_parquet_only_when_asked(tmp_path, native):
    plain = orchestrator.run("scenario1", "SIC", 0, fmus=native, out=tmp_path / "a",
                             stream=True)
    assert not (tmp_path / "a" / "timeseries.parquet").exists()
    pytest.importorskip("pyarrow")
    orchestrator.run("scenario1", "SIC", 0, fmus=native, out=tmp_path / "b", stream=True,
                     parquet=True)
    back = read_timeseries(tmp_path / "b" / "timeseries.parquet")
    assert np.array_equal(back.to_numpy(), plain.timeseries.to_numpy())
    record = json.loads((tmp_path / "b" / "run.json").read_text())
    assert record["files"][:2] == ["timeseries.csv", "timeseries.parquet"]
    assert record["output"]["parquet"] is True


# what a native run imports no longer, and must not again: each was gone from its path by a
# change of its own (see test_a_warm_native_run_imports_none_of_what_it_does_without)
DONE_WITHOUT = ("dataclasses", "inspect", "logging", "typing", "subprocess", "csv",
                "traceback", "tomllib", "signal", "threading", "defusedxml",
                # the SSD and modelDescription.xml read into untrusted_xml's own tree
                "xml", "xml.etree", "xml.etree.ElementTree",
                # paths as str through os.path (engine/paths.py); setuptools' editable
                # finder imports these at the interpreter's start, hence the probe's -S
                "pathlib", "urllib.parse", "ipaddress", "fnmatch", "importlib.util",
                # the interfaces decided without the Model Exchange stepping (interfaces.py)
                "orchestrator.engine.model_exchange",
                # argparse's strings not looked up through gettext (cli.as_program)
                "locale",
                # the finalizer of an extraction outside the cache made only for one
                "weakref")

PROBE = """
import json, sys
before = set(sys.modules)  # the interpreter's and site's (and a coverage hook's)
from orchestrator.cli import as_program, main
as_program()  # as the console script does
code = main(sys.argv[1:])
added = set(sys.modules) - before
top = {m.split(".")[0] for m in sys.modules}
heavy = sorted(top & {"pandas", "pyarrow", "matplotlib"})
# a co-simulation run needs none of them (multiprocessing, pickle and socket came with the
# clean-up of temporary extractions, which the extraction cache makes unnecessary; difflib
# is for the "did you mean" of a name not found)
lean = sorted(top & {"numpy", "fmpy", "lxml", "multiprocessing", "pickle", "socket", "difflib"})
print(json.dumps({"code": code, "heavy": heavy, "metadata": "importlib.metadata" in sys.modules,
                  "lean": lean, "added": sorted(added), "before": sorted(before)}))
"""


def test_cli_run_imports_neither_pandas_nor_matplotlib(tmp_path, native):
    """``import orchestrator.cli`` plus everything a ``run`` of the FMUs imports, measured
    in a fresh interpreter after the run. The run's work in this process
    (``PHRI_COSIM_FORK=0``): with a run host the work, and its imports, are the forked
    child's, which the probe cannot see."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]), "PHRI_COSIM_FORK": "0"}
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, "run", "--scenario", "scenario1", "--controller",
         "VIC+IFC", "--fmu", f"plant={native['plant']}", "--fmu",
         f"controller={native['controller']}", "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    probe = json.loads(proc.stdout.strip().splitlines()[-1])
    del probe["added"], probe["before"]
    assert probe == {"code": 0, "heavy": [], "metadata": False, "lean": []}, proc.stderr
    assert (out / "timeseries.csv").is_file() and not (out / "timeseries.parquet").exists()
    # and the Parquet opt-in does import them: the probe sees what is imported
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, "run", "--scenario", "scenario1", "--controller",
         "VIC+IFC", "--fmu", f"plant={native['plant']}", "--fmu",
         f"controller={native['controller']}", "--out", str(out), "--parquet"],
        capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "pandas" in json.loads(proc.stdout.strip().splitlines()[-1])["heavy"]


def test_a_warm_native_run_imports_none_of_what_it_does_without(tmp_path, native):
    """A ``run`` of the native FMUs imports none of ``DONE_WITHOUT`` (each costs its start:
    the cores' parameter checks without dataclasses, so without inspect; loggers that
    import logging for a record to show; no NamedTuple of typing; run.json's git status by
    posix_spawn; the CSV quoted without csv; traceback for a bug's report only; ``_signal``,
    not signal's enums, for the handlers; ``_thread``'s locks, and the main thread known
    without threading while no thread was started; defusedxml's parser only for an XML
    document that declares an entity or is malformed, and no ElementTree (nor the ``xml``
    package): the SSD and the modelDescription.xml files are read by one pass of
    ``pyexpat`` into ``untrusted_xml``'s own tree; paths as ``str`` through
    ``os.path``, so no pathlib with its urllib.parse, ipaddress and fnmatch, and no
    importlib.util for fmpy's logger library). Measured in an interpreter started with
    ``-S``,
    in the second of two runs with one start-up cache: the first parses the scenario's TOML
    (tomllib, which imports typing) and asks ``platform`` (which runs uname through
    subprocess), the second finds both kept; the first shows that the probe sees them."""
    # -S: no site-packages .pth is run (setuptools' editable finder imports pathlib and
    # the rest before the probe's first line, which would hide them); the checkout and
    # this process's import path (its site-packages, and what their .pth files added) by
    # PYTHONPATH instead
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")]),
         *(p for p in sys.path if p and os.path.isdir(p))]),
        "PHRI_COSIM_FORK": "0", "PHRI_COSIM_EXTRACT_CACHE": str(tmp_path / "cache")}
    probes = []
    for n in (1, 2):
        proc = subprocess.run(
            [sys.executable, "-S", "-c", PROBE, "run", "--scenario", "scenario1", "--controller",
             "VIC+IFC", "--fmu", f"plant={native['plant']}", "--fmu",
             f"controller={native['controller']}", "--out", str(tmp_path / f"run{n}")],
            capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        probes.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        assert probes[-1]["code"] == 0, proc.stderr  # the run itself, not only the probe
    cold, warm = (set(p["added"]) for p in probes)
    assert {"tomllib", "typing", "subprocess"} <= cold  # what a cold start-up cache costs
    assert sorted(warm & set(DONE_WITHOUT)) == []
    assert "pathlib" not in probes[1]["before"]  # the probe would see pathlib imported
    assert not any(m.startswith(("controller_fmu.core.controller", "plant_fmu.core.plant",
                                 "controller_fmu.core.params", "plant_fmu.core.params"))
                   for m in warm)  # the cores' tables only, not the controller and plant


@pytest.mark.parametrize("fmu_set", ["native", "python"])
def test_a_cli_run_of_co_simulation_fmus_imports_no_numpy_fmpy_or_lxml(tmp_path, native,
                                                                       built_fmus, fmu_set):
    """The whole ``run`` of co-simulation FMUs (native; Python, through pythonfmu), the
    compiled step loop, the streamed CSV, the metrics and run.json, in this process: the
    engine's own FMI 2.0 binding and modelDescription reader, the table in ctypes memory
    and the metrics without numpy. A Model Exchange component (``--interface``) brings
    numpy and fmpy back, as the probe shows."""
    fmus = native if fmu_set == "native" else built_fmus
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]), "PHRI_COSIM_FORK": "0"}
    args = [sys.executable, "-c", PROBE, "run", "--scenario", "scenario2", "--controller",
            "SIC", "--seed", "3", "--fmu", f"plant={fmus['plant']}", "--fmu",
            f"controller={fmus['controller']}"]
    proc = subprocess.run([*args, "--out", str(tmp_path / "cs")], capture_output=True,
                          text=True, env=env, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    probe = json.loads(proc.stdout.strip().splitlines()[-1])
    assert probe["code"] == 0 and probe["lean"] == [] and probe["heavy"] == [], probe
    assert (tmp_path / "cs" / "metrics.csv").is_file()
    if fmu_set == "native":  # the plant as Model Exchange: numpy and fmpy are imported
        proc = subprocess.run([*args, "--out", str(tmp_path / "me"), "--interface",
                               "plant=ModelExchange"], capture_output=True, text=True,
                              env=env, timeout=300, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert {"numpy", "fmpy"} <= set(json.loads(proc.stdout.strip().splitlines()[-1])["lean"])


def test_versions_read_from_dist_info_folders_are_importlib_metadatas(tmp_path, monkeypatch):
    """run.json's package versions, read from the ``.dist-info`` folder names, are the
    versions ``importlib.metadata`` gives, also for a name spelled otherwise."""
    from importlib import metadata

    from orchestrator.study import record

    for dist in record.VERSIONED:
        try:
            expected = metadata.version(dist)
        except metadata.PackageNotFoundError:
            expected = None
        assert record.dist_version(dist) == expected, dist
    (tmp_path / "My_Odd_Pkg-1.2.3rc1.dist-info").mkdir()
    (tmp_path / "My_Odd_Pkg-1.2.3rc1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: My.Odd-Pkg\nVersion: 1.2.3rc1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    record._dist_info_versions.cache_clear()
    try:
        assert record.dist_version("my.odd-pkg") == metadata.version("my.odd-pkg") == "1.2.3rc1"
        assert record.dist_version("no-such-distribution-here") is None
    finally:
        record._dist_info_versions.cache_clear()


def test_other_installs_are_importlib_metadatas_and_a_missing_one_does_not_import_it(
        tmp_path, monkeypatch):
    """A source tree's ``.egg-info`` (setuptools' develop and editable builds write one) is
    read from its PKG-INFO, ahead of a ``.dist-info`` later on sys.path, as
    ``importlib.metadata`` does; a distribution in a zip on sys.path is asked of
    ``importlib.metadata``; and one that is not installed is None without importing
    ``importlib.metadata`` (a fresh interpreter: it would cost a run 20-40 ms)."""
    import zipfile
    from importlib import metadata

    from orchestrator.study import record

    tree, later = tmp_path / "tree", tmp_path / "later"
    (tree / "egg_pkg.egg-info").mkdir(parents=True)
    (tree / "egg_pkg.egg-info" / "PKG-INFO").write_text(
        "Metadata-Version: 2.1\nName: egg-pkg\nVersion: 4.5.6\n\nVersion: not this\n")
    (later / "egg_pkg-0.1.dist-info").mkdir(parents=True)
    (later / "egg_pkg-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: egg-pkg\nVersion: 0.1\n")
    with zipfile.ZipFile(tmp_path / "zipped.zip", "w") as zf:
        zf.writestr("zip_pkg-7.8.dist-info/METADATA",
                    "Metadata-Version: 2.1\nName: zip-pkg\nVersion: 7.8\n")
    for entry in (tmp_path / "zipped.zip", later, tree):  # tree first, then later, the zip
        monkeypatch.syspath_prepend(str(entry))
    record._dist_info_versions.cache_clear()
    try:
        assert record.dist_version("egg-pkg") == metadata.version("egg-pkg") == "4.5.6"
        assert record.dist_version("zip-pkg") == metadata.version("zip-pkg") == "7.8"
        assert record.dist_version("no-such-distribution-here") is None
    finally:
        record._dist_info_versions.cache_clear()
    probe = ("import sys\nfrom orchestrator.study import record\n"
             "assert record.dist_version('no-such-distribution-here') is None\n"
             "assert record.dist_version('phri-cosim')\n"
             "print('importlib.metadata' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT),
                               "PHRI_COSIM_EXTRACT_CACHE": str(tmp_path / "cache")})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False"]


@pytest.mark.parametrize("name", ["phri-cosim", "My.Odd-Pkg", "a__b", "-a-", "_", "..x..",
                                  "zope.interface", "A-_.-B", "plain", "", "ÜBER--straße"])
def test_a_distribution_name_is_normalised_as_the_pattern_does(name):
    import re

    from orchestrator.study import record

    assert record._normalised(name) == re.sub(r"[-_.]+", "_", name).lower()


def test_the_recorded_commit_and_dirty_flag_are_gits(tmp_path):
    """run.json's ``git`` from one ``git status --porcelain=v2 --branch``: the commit
    ``git rev-parse HEAD`` names, dirty when ``git status --porcelain`` lists a change."""
    from orchestrator.study.record import package_versions

    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")

    def git(*args):
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True,
                              text=True, timeout=30).stdout
    paths = ("--", "orchestrator", "controller_fmu", "plant_fmu")
    recorded = package_versions()["git"]
    assert recorded == {"commit": git("rev-parse", "HEAD").strip(),
                        "dirty": bool(git("status", "--porcelain", *paths).strip())}
    if not recorded["dirty"]:  # a clean checkout: an untracked file makes it dirty
        probe = ROOT / "plant_fmu" / f"untracked-{os.getpid()}.tmp"
        probe.write_text("x")
        try:
            assert package_versions()["git"]["dirty"] is True
        finally:
            probe.unlink()


@pytest.mark.parametrize("loop", ["c", "python"])
def test_a_stop_time_off_the_grid_streams_the_row_at_the_stop_time(tmp_path, native,
                                                                    monkeypatch, loop):
    """8.205 s in steps of 2 ms: 4102 steps (two chunks), then a last one of 1 ms (Ts / 10:
    the controller refuses a step that is no integer fraction or multiple of its period); a
    row kept in five, and the row at the stop time, streamed as the in-memory run keeps
    them."""
    if loop == "python":
        monkeypatch.setenv("PHRI_COSIM_STEP_LOOP", "python")
    kw = {"fmus": native, "step": 0.002, "output_interval": 0.01, "stop_time": 8.205}
    whole = orchestrator.run("scenario2", "VIC+IFC", 4, out=tmp_path / "whole", **kw)
    streamed = orchestrator.run("scenario2", "VIC+IFC", 4, out=tmp_path / "stream", stream=True,
                                **kw)
    assert whole.complete and streamed.complete, (whole.error, streamed.error)
    assert whole.config["loop"] == streamed.config["loop"] == loop
    assert whole.config["n_steps"] == whole.config["steps_done"] == 4103
    assert whole.rows == streamed.rows == 4100 // 5 + 1 + 1
    assert (tmp_path / "whole" / "timeseries.csv").read_bytes() == \
        (tmp_path / "stream" / "timeseries.csv").read_bytes()
    t = whole.timeseries["time"]
    assert t.iloc[-1] == 8.205 and t.iloc[-2] == 4100 * 0.002
    assert (tmp_path / "whole" / "metrics.csv").read_bytes() == \
        (tmp_path / "stream" / "metrics.csv").read_bytes()


def test_the_controller_refuses_a_last_step_that_is_no_fraction_of_its_period(native):
    """0.3051 s in steps of 2 ms: the last step of 1.1 ms is neither an integer multiple nor
    an integer fraction of Ts = 10 ms; the controller refuses it (0.305 s runs)."""
    with pytest.raises(FMUError, match=r"fmi2DoStep at t = 0\.304 s: .*neither an integer "
                                       r"multiple nor an integer fraction"):
        orchestrator.run("scenario2", "VIC+IFC", 4, fmus=native, step=0.002, stop_time=0.3051)
    ok = orchestrator.run("scenario2", "VIC+IFC", 4, fmus=native, step=0.002, stop_time=0.305)
    assert ok.complete and ok.config["n_steps"] == 153
    assert ok.timeseries["time"].iloc[-1] == 0.305



def test_a_run_shorter_than_one_step_keeps_the_controllers_rule(native):
    """A run shorter than one step is one step of stop - start (as fmpy takes it); the
    controller still refuses a step that is no integer fraction of Ts = 10 ms: 1.1 ms is
    refused, row 0 kept; 1 ms (Ts / 10) runs."""
    with pytest.raises(FMUError, match=r"fmi2DoStep at t = 0 s: .*neither an integer "
                                       r"multiple nor an integer fraction"):
        orchestrator.run("scenario2", "VIC+IFC", 4, fmus=native, step=0.002, stop_time=0.0011)
    # the error's traceback is a reference cycle that holds the run's extracted system
    # folder until the next collection (two such errors in a row outlive a short session)
    gc.collect()
    ok = orchestrator.run("scenario2", "VIC+IFC", 4, fmus=native, step=0.002, stop_time=0.001)
    assert ok.complete and ok.config["n_steps"] == 1
    assert ok.timeseries["time"].tolist() == [0.0, 0.001]


def test_the_table_scans_and_fills_the_same_with_and_without_numpy(monkeypatch):
    """``first_nonfinite`` and ``nan_buffer`` take numpy when it is imported (a batch host)
    and the standard library when not (a command-line run), and ``first_nonfinite`` the
    compiled scan before either where it is built: the same answers."""
    import types

    from orchestrator.engine import recording, steploop

    rng = np.random.default_rng(5)
    rec = recording.Recorder([f"c{j}" for j in range(6)], 300)
    table = np.frombuffer(rec.buf, dtype=np.float64).reshape(300, 6)
    table[:] = rng.standard_normal((300, 6))
    table[17, 2], table[5, 2], table[250, 4] = np.nan, np.inf, -np.inf
    table[40, 5], table[41, 5] = 1e308, 1e308  # the column's sum overflows: no value is bad
    cases = [(0, 300), (6, 300), (0, 5), (100, 260), (250, 251), (7, 7)]
    compiled = [recording.first_nonfinite(rec, lo, hi, [0, 2, 4, 5]) for lo, hi in cases]
    if steploop.nonfinite_function() is None and os.environ.get("CI"):
        pytest.fail("the compiled scan is not built (no C compiler?)")
    monkeypatch.setattr(steploop, "nonfinite_function", lambda: None)
    with_numpy = [recording.first_nonfinite(rec, lo, hi, [0, 2, 4, 5]) for lo, hi in cases]
    assert compiled == with_numpy
    nan_numpy = bytes(recording.nan_buffer(1000))
    assert with_numpy[0] == {0: None, 2: 5, 4: 250, 5: None}
    assert with_numpy[1] == {0: None, 2: 11, 4: 244, 5: None}
    monkeypatch.setattr(recording, "sys", types.SimpleNamespace(modules={}))
    assert [recording.first_nonfinite(rec, lo, hi, [0, 2, 4, 5]) for lo, hi in cases] == \
        with_numpy
    assert bytes(recording.nan_buffer(1000)) == nan_numpy == struct_nan() * 1000


def struct_nan():
    import struct

    return struct.pack("d", math.nan)


def test_prefetched_versions_are_the_versions(monkeypatch):
    """``prefetch_versions`` computes run.json's versions in a thread: the next
    ``package_versions`` gets exactly what it computes itself; a forked child (which does
    not have the thread) and a second call compute their own."""
    from orchestrator.study import record

    direct = record.package_versions()
    record.prefetch_versions()
    assert record._prefetched is not None
    assert record.package_versions() == direct
    assert record._prefetched is None
    record.prefetch_versions()
    monkeypatch.setattr(record, "_prefetched", (-1, record._prefetched[1], ["not this"]))
    assert record.package_versions() == direct  # another process's prefetch: not used


def test_the_compiled_scan_names_only_the_columns_asked_for(monkeypatch):
    """A NaN or infinity in a column not asked for makes the compiled scan search, and it
    still answers None for every column asked for; signalling and negative NaNs, both
    infinities and the largest finite values are told apart, as numpy tells them."""
    import struct as st

    from orchestrator.engine import recording, steploop

    if steploop.nonfinite_function() is None:
        pytest.skip("the compiled library is not available (no C compiler)")
    rec = recording.Recorder([f"c{j}" for j in range(5)], 40)
    table = np.frombuffer(rec.buf, dtype=np.float64).reshape(40, 5)
    table[:] = 1.0
    table[3, 1] = np.nan
    assert recording.first_nonfinite(rec, 0, 40, [0, 2, 3, 4]) == dict.fromkeys([0, 2, 3, 4])
    snan = st.unpack("<d", st.pack("<Q", 0x7FF0000000000001))[0]
    negnan = st.unpack("<d", st.pack("<Q", 0xFFF8000000000000))[0]
    table[9, 0], table[12, 2], table[30, 3] = snan, negnan, -np.inf
    table[:, 4] = np.finfo(float).max
    table[1, 4] = -np.finfo(float).max
    compiled = recording.first_nonfinite(rec, 2, 40, [0, 1, 2, 3, 4])
    monkeypatch.setattr(steploop, "nonfinite_function", lambda: None)
    assert compiled == recording.first_nonfinite(rec, 2, 40, [0, 1, 2, 3, 4]) == \
        {0: 7, 1: 1, 2: 10, 3: 28, 4: None}


def test_the_csv_lines_are_the_csv_modules():
    """``recording.csv_line`` (no csv import on a run's path) writes what
    ``csv.writer(lineterminator="\\n").writerow`` writes, quoting included, for fields of
    every character that matters to it and for the one-empty-field row."""
    import csv
    import io
    import random

    from orchestrator.engine.recording import csv_line

    def by_csv(fields):
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(fields)
        return buf.getvalue()

    rnd = random.Random(7)
    alphabet = ['a', 'Z', '0', '.', ' ', ',', '"', '\n', '\r', '\t', "'", ';', 'é', '']
    rows = [[], [""], ["", ""], ['"'], [","], ["a\nb"], ["a\rb"], [" x "]]
    rows += [["".join(rnd.choice(alphabet) for _ in range(rnd.randrange(0, 6)))
              for _ in range(rnd.randrange(1, 5))] for _ in range(3000)]
    for fields in rows:
        assert csv_line(fields) == by_csv(fields), fields


def test_the_command_lines_log_lines_are_as_logging_set_up_writes_them(tmp_path, native):
    """The loggers import logging only for a record to show (``engine.lazylog``); the
    command line's set-up (``WARNING name: message`` on stderr) is done before the first:
    the pre-flight's warnings and the FMU's own error message keep their form, debug
    records appear with ``-v`` only, and a run without a record imports no logging."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]), "PHRI_COSIM_FORK": "0"}
    run = ["run", "--scenario", "scenario1", "--controller", "VIC", "--fmu",
           f"plant={native['plant']}", "--fmu", f"controller={native['controller']}"]

    def phri(*args):
        return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args],
                              capture_output=True, text=True, env=env, timeout=300,
                              cwd=tmp_path)

    proc = phri(*run, "--out", str(tmp_path / "a"), "--step", "0.003")
    assert proc.returncode == 3, proc.stderr
    lines = proc.stderr.splitlines()
    for role in ("plant", "controller"):
        assert any(line.startswith(f"WARNING orchestrator.study.api: pre-flight: {role}: "
                                   "communication step: h = 0.003 s") for line in lines), lines
    assert any(line.startswith("ERROR orchestrator.engine.fmu.controller: [fmi2Error] ")
               for line in lines), lines
    quiet = phri(*run, "--out", str(tmp_path / "b"))
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
    loud = phri("-v", *run, "--out", str(tmp_path / "c"))
    assert loud.returncode == 0, loud.stderr
    assert "DEBUG orchestrator.engine.master: step loop: " in loud.stderr


def test_a_lazy_loggers_records_are_the_records_of_loggings_logger(caplog):
    """Once logging is imported (here by pytest), ``lazylog.Logger(name)`` passes every
    record to ``logging.getLogger(name)``, at its level, with its caller's function and
    line, as a logger of logging would."""
    import logging

    from orchestrator.engine.lazylog import Logger

    log = Logger("orchestrator.lazy_test")

    def caller():
        log.debug("d %s", 1)
        log.info("i")
        log.warning("w %d", 2)
        log.log(logging.ERROR, "e")
        log.critical("c")
        return caller.__code__.co_firstlineno

    with caplog.at_level(logging.DEBUG, logger="orchestrator.lazy_test"):
        first = caller()
    got = [(r.name, r.levelno, r.getMessage(), r.funcName, r.lineno - first)
           for r in caplog.records]
    assert got == [("orchestrator.lazy_test", logging.DEBUG, "d 1", "caller", 1),
                   ("orchestrator.lazy_test", logging.INFO, "i", "caller", 2),
                   ("orchestrator.lazy_test", logging.WARNING, "w 2", "caller", 3),
                   ("orchestrator.lazy_test", logging.ERROR, "e", "caller", 4),
                   ("orchestrator.lazy_test", logging.CRITICAL, "c", "caller", 5)]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="orchestrator.lazy_test"):
        caller()
    assert [r.levelno for r in caplog.records] == [logging.WARNING, logging.ERROR,
                                                   logging.CRITICAL]


def test_the_main_thread_is_known_with_and_without_threading():
    """``interrupts.in_main_thread``: True here, False in a thread; and in a process that
    has not imported ``threading``, True without importing it."""
    import threading

    from orchestrator.engine import interrupts

    assert interrupts.in_main_thread()
    seen = []
    worker = threading.Thread(target=lambda: seen.append(interrupts.in_main_thread()))
    worker.start()
    worker.join()
    assert seen == [False]
    code = ("import sys; from orchestrator.engine import interrupts; "
            "print(interrupts.in_main_thread(), 'threading' in sys.modules)")
    proc = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.split() == ["True", "False"], proc.stderr
