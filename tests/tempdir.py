"""The suite's temporary folder: what it may leave behind (one documented cache) and the
check that it leaves nothing else (docs/ci.md, "The suite's temporary files").

``pytest_configure`` (tests/conftest.py) points ``TMPDIR`` (this process and every child
it starts) at a fresh private folder inside the machine's temporary folder, and pytest's
own ``pytest-of-USER`` at the machine's folder as usual (pytest keeps its last three runs
there and removes older ones). At the end of the session every entry still in the private
folder is something a test, a child process or the code under test left behind: the
session fails naming them, and the folder is removed so the machine's temporary folder is
as the suite found it.

The one cache shared between runs, outside the temporary folder: the wine prefix of the
win64 tests (:func:`wine_prefix`, about 700 MB, made once per machine and user). The
engine's extraction cache (``orchestrator.engine.extract_cache``, in the user's cache
folder by default) is the session's own: ``EXTRACT_CACHE`` in the private folder, which
goes with it (the suite makes hundreds of archives; none of them stays in the user's
cache).
"""

import contextlib
import fcntl
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

PRIVATE_PREFIX = "phri-cosim-tests-"
EXTRACT_CACHE = "extract-cache"  # the session's extraction cache, in the private folder


def open_private():
    """Make the session's private temporary folder and point TMPDIR and tempfile at it;
    returns (private folder, the machine's temporary folder)."""
    machine = tempfile.gettempdir()
    os.environ.setdefault("PYTEST_DEBUG_TEMPROOT", machine)  # pytest-of-USER stays there
    private = tempfile.mkdtemp(prefix=PRIVATE_PREFIX, dir=machine)
    os.environ["TMPDIR"] = private
    tempfile.tempdir = private
    os.environ["PHRI_COSIM_EXTRACT_CACHE"] = os.path.join(private, EXTRACT_CACHE)
    return private, machine


def release():
    """Remove what this process would remove at exit anyway (the engine's FMU extractions,
    the test FMUs): a pytest-xdist worker may end without running its exit handlers."""
    import sys

    from orchestrator.engine.fmu import release_extractions

    release_extractions()
    for module in ("master_fmus", "fmu_testing"):
        if module in sys.modules and hasattr(sys.modules[module], "cleanup"):
            sys.modules[module].cleanup()


def leftovers(private):
    """Entries left in the private folder (names, sorted), after this process released
    what it would release at exit anyway (:func:`release`)."""
    release()
    try:
        return sorted(n for n in os.listdir(private) if n != EXTRACT_CACHE)
    except FileNotFoundError:
        return []


def close_private(private, machine):
    shutil.rmtree(private, ignore_errors=True)
    os.environ["TMPDIR"] = machine
    tempfile.tempdir = machine


@contextlib.contextmanager
def child_env(**extra):
    """The environment for a child process whose temporary files nobody else removes
    (Ecos's ``ecos_ssp_*``, a process that exits with os._exit): TMPDIR is a folder of its
    own, removed when the block ends. Yields the environment (``os.environ`` + ``extra``)."""
    with tempfile.TemporaryDirectory(prefix="phri-child-") as tmp:
        yield {**os.environ, **extra, "TMPDIR": tmp}


def cache_root():
    """``$XDG_CACHE_HOME/phri-cosim`` (``~/.cache/phri-cosim``), as the step loop's cache."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "phri-cosim"


def wine_prefix(env):
    """The wine prefix shared by every run on this machine: ``cache_root()/wine-prefix``,
    made (``wineboot --init``: about a minute and 700 MB) by the first run that needs it,
    under a lock so that two runs do not make it at once. Returns its path."""
    root = cache_root()
    root.mkdir(parents=True, exist_ok=True)
    prefix = root / "wine-prefix"
    with open(root / "wine-prefix.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (prefix / "system.reg").exists():
            env = {**env, "WINEPREFIX": str(prefix)}
            subprocess.run([shutil.which("wineboot") or "wineboot", "--init"], env=env,
                           capture_output=True, timeout=900)
            subprocess.run([shutil.which("wineserver") or "wineserver", "-w"], env=env,
                           capture_output=True, timeout=900)
    return prefix
