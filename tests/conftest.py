"""Shared fixtures (the FMUs, built once per test session), the CI skip rule and the
temporary-folder check (tests/tempdir.py)."""

import os
import signal

import pytest
import tempdir
from tools import MISSING_TOOL, compiler, on_ci

_TMP = {}  # "private", "machine": the session's temporary folders (tests/tempdir.py)
_LIBCOSIM_WORKERS = []  # the pytest-xdist workers libcosim was loaded into


def pytest_configure(config):
    """Every test and child process writes its temporary files into one private folder."""
    if not hasattr(config, "workerinput"):
        _TMP["private"], _TMP["machine"] = tempdir.open_private()

def _signal_state():
    return ({s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)},
            signal.pthread_sigmask(signal.SIG_BLOCK, []))


@pytest.fixture(autouse=True)
def _signals_as_found():
    """A test that leaves SIGINT's or SIGTERM's handler, or the main thread's signal mask,
    changed fails here (and they are put back): the next test in this process, whichever
    it is, would see them (a Ctrl-C ignored, a KeyboardInterrupt never raised)."""
    before = _signal_state()
    yield
    after = _signal_state()
    if after != before:
        for s, handler in before[0].items():
            signal.signal(s, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, before[1])
        pytest.fail(f"the test changed the signal handlers or mask: {before} -> {after}; "
                    "restore them where they are changed", pytrace=False)


# pytest.importorskip's reason: a Python package of the test extra that is not installed
MISSING_MODULE = "could not import "


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI=true a skip for a missing tool or test package is a failure.

    CI installs both (the Makefile's install step: BUILD_PACKAGES, TEST_PACKAGES and the test
    extra), so such a skip there means a test silently did not run.
    """
    report = yield
    if report.skipped and not hasattr(report, "wasxfail") and on_ci():
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(
            report.longrepr)
        reason = reason.removeprefix("Skipped: ")
        if reason.startswith((MISSING_TOOL, MISSING_MODULE)):
            report.outcome = "failed"
            report.longrepr = (f"CI=true and the test skipped: {reason}. `make test` installs "
                               "it (TEST_PACKAGES in the Makefile, or the test extra).")
    return report


def pytest_sessionfinish(session, exitstatus):
    if hasattr(session.config, "workerinput"):  # a pytest-xdist worker (`make test`: -n 2)
        tempdir.release()  # a worker may end without its exit handlers
        session.config.workeroutput["libcosim_loaded"] = _libcosim_loaded()
        return
    _check_libcosim(session)
    _check_temporary_folder(session)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """A pytest-xdist worker ended: remember whether libcosim was loaded into it."""
    if getattr(node, "workeroutput", {}).get("libcosim_loaded"):
        _LIBCOSIM_WORKERS.append(node.gateway.id)


def _check_temporary_folder(session):
    """The suite leaves the machine's temporary folder as it found it: the private folder
    goes, whatever is in it. What a test, a child or the code under test left there is
    named and fails the session (``PHRI_STRICT_TMP=0`` only names it: to see the rest of
    a run while a leftover is being hunted; docs/ci.md, "The suite's temporary files")."""
    if "private" not in _TMP:
        return
    left = tempdir.leftovers(_TMP["private"])
    tempdir.close_private(_TMP.pop("private"), _TMP["machine"])
    if left:
        shown = ", ".join(left[:20]) + (f" and {len(left) - 20} more" if len(left) > 20 else "")
        print(f"\nthe tests left {len(left)} entries in the temporary folder ({shown}); "
              "remove what a test makes, or make it under tmp_path (tests/tempdir.py)")
        if os.environ.get("PHRI_STRICT_TMP", "1") != "0":
            session.exitstatus = 1


def _libcosim_loaded():
    try:
        with open("/proc/self/maps") as fh:
            return "libcosimc" in fh.read()
    except OSError:
        return False


def _check_libcosim(session):
    """libcosim runs only in child processes: libcosimpy, fmpy and pythonfmu FMUs in one
    process could abort at exit (docs/interop.md), which would fail a run whose every test
    passed. A test that loads libcosim into the pytest process (or one of its xdist
    workers) fails the session here, named."""
    where = (["the pytest process"] if _libcosim_loaded() else []) + [
        f"pytest-xdist worker {w}" for w in _LIBCOSIM_WORKERS]
    if where:
        print(f"\nlibcosim (libcosimc.so) was loaded into {', '.join(where)}: run it through "
              "tests/host_libcosim.py in a child process instead")
        session.exitstatus = 1


@pytest.fixture(scope="session")
def _built_all(request, tmp_path_factory):
    """Everything ``build_fmus`` builds here, once per run: {'plant', 'controller', ...}.

    Under pytest-xdist (`make test`) the workers share one build: the first to need it
    builds into the run's common folder under a lock, the others wait and take its FMUs
    (``fmus.json``), so the 15-30 s build is not repeated per worker."""
    import fcntl
    import json

    from orchestrator.fmukit.build import build_fmus

    if not hasattr(request.config, "workerinput"):
        out = tmp_path_factory.mktemp("fmus")
        return {role: str(path) for role, path in build_fmus(out).items()}
    shared = tmp_path_factory.getbasetemp().parent  # pytest-N, above every worker's folder
    with open(shared / "fmus.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        record = shared / "fmus.json"
        if not record.is_file():
            built = {role: str(path) for role, path in build_fmus(shared / "fmus").items()}
            record.write_text(json.dumps(built))
        return json.loads(record.read_text())


@pytest.fixture(scope="session")
def built_fmus(_built_all):
    """HapticController.fmu and TableHumanPlant.fmu, built once into a temporary directory.

    Returns {'plant': path, 'controller': path} (paths as strings).
    """
    return {role: _built_all[role] for role in ("plant", "controller")}


@pytest.fixture(scope="session")
def native_plant_fmu(_built_all):
    """TableHumanPlantNative.fmu from the same build (skips without a C compiler)."""
    if "plant_native" not in _built_all:
        from orchestrator.fmukit.shim import platform_supported

        if not platform_supported():
            pytest.skip("the native plant is built for linux64 only")
        if compiler() is None:
            pytest.skip(f"{MISSING_TOOL}cc (Debian package gcc): phri-cosim build made no "
                        "TableHumanPlantNative.fmu")
        pytest.fail("phri-cosim build made no TableHumanPlantNative.fmu although a C "
                    f"compiler ({compiler()}) is on PATH")
    return _built_all["plant_native"]


@pytest.fixture(scope="session")
def native_controller_fmu(_built_all):
    """HapticControllerNative.fmu from the same build (skips without a C compiler)."""
    if "controller_native" not in _built_all:
        if compiler() is None:
            pytest.skip(f"{MISSING_TOOL}cc (Debian package gcc): phri-cosim build made no "
                        "HapticControllerNative.fmu")
        pytest.fail("phri-cosim build made no HapticControllerNative.fmu although a C "
                    f"compiler ({compiler()}) is on PATH")
    return _built_all["controller_native"]


@pytest.fixture(scope="session")
def planar_fmus(_built_all):
    """TableHumanPlant2D.fmu and HapticController2D.fmu from the same build:
    {'plant': path, 'controller': path}."""
    return {"plant": _built_all["plant2d"], "controller": _built_all["controller2d"]}


@pytest.fixture(scope="session")
def native_fmus(_built_all):
    """The native FMUs of the session's build, FMI 2.0 and their FMI 3.0 twins:
    {'plant2', 'controller2', 'plant3', 'controller3'} (Paths), not compiled again."""
    from pathlib import Path

    if compiler() is None:
        pytest.skip(f"{MISSING_TOOL}cc (Debian package gcc): phri-cosim build made no "
                    "native FMUs")
    keys = {"plant2": "plant_native", "controller2": "controller_native",
            "plant3": "plant_native3", "controller3": "controller_native3"}
    missing = [key for key in keys.values() if key not in _built_all]
    if missing:
        pytest.fail(f"phri-cosim build made no {', '.join(missing)} although a C compiler "
                    f"({compiler()}) is on PATH")
    return {mine: Path(_built_all[key]) for mine, key in keys.items()}


@pytest.fixture
def extract_cache_folder(tmp_path, monkeypatch):
    """A fresh extraction cache folder of this test (``PHRI_COSIM_EXTRACT_CACHE``), nothing
    of it known to this process yet: the engine's and the start-up cache's memos emptied."""
    from orchestrator.engine import extract_cache, fmu
    from orchestrator.study import startup_cache

    folder = tmp_path / "cache"
    monkeypatch.setenv(extract_cache.ENV, str(folder))
    for name in ("_checked", "_digests", "_member_names"):
        monkeypatch.setattr(extract_cache, name, {})
    monkeypatch.setattr(startup_cache, "_memo", {})
    monkeypatch.setattr(fmu, "_extracted", {})
    return folder

