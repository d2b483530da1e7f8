"""One run record for ``run``, ``batch`` and the Python API: run_id, versions, the metrics row.

A run's ``run_id`` is the SHA-256 (first 16 hex digits) of the canonical JSON of
its *identity* (:func:`run_identity`):

- ``format``: :data:`RUN_ID_FORMAT`, bumped whenever the identity changes shape;
- ``runner``: ``"fmu"`` (the FMI master) or ``"in-process"`` (the Python cores);
- ``scenario``: the scenario's resolved content (its TOML), not its name or path;
- ``controller`` and ``seed``;
- ``parameters``: every parameter value of the run, the defaults it did not
  override included (for the shipped system), the controller's two switches and
  the user's values on top, so a changed default re-runs what it changes;
- ``step`` (as asked for; ``None`` is the system's default), ``algorithm``,
  ``start_time`` and ``stop_time`` (as asked for, ``None`` is the scenario's);
- ``system``: the SHA-256 of the system file, ``None`` for the shipped one;
- ``fmus``: the SHA-256 of every FMU that replaces one of the system's
  (``--fmu ROLE=PATH``, a batch's ``[fmus]``);
- ``integration``, only when a run asks for one (``--interface``, ``--solver``,
  ``--solver-option``; ``Integration.identity()``): the FMI interfaces asked for, the
  Model Exchange solver and its options. A run that asks for none has no such key, so
  its id is the one it had before the choice existed.

The FMUs the run actually used (path, SHA-256, GUID) are recorded beside the id
(``run.json``, ``batch.json``), not in it: a rebuild of the same sources writes
new bytes (pythonfmu stamps the build time), and a batch must resume across it.
``docs/batch.md`` says the same for users.
"""

import _signal  # signal's own module: see engine/interrupts.py
import contextlib
import functools
import json
import math
import os
import sys
import time

from controller_fmu.core.table import PARAMETERS as CONTROLLER_PARAMETERS
from plant_fmu.core.table import PARAMETERS as PLANT_PARAMETERS

from ..engine.digest import sha256
from .controllers import controller_switches
from .metrics import METRIC_COLUMNS, METRIC_UNITS

RUN_ID_FORMAT = 2
RUN_ID_LENGTH = 16  # hex digits of the SHA-256 (64 bits)
KNOWN_PARAMETERS = {"plant": PLANT_PARAMETERS, "controller": CONTROLLER_PARAMETERS}
PER_RUN = ("plant.seed", "plant.scenario")  # given by the run, not by a parameter value
BASE_COLUMNS = ("run_id", "scenario", "controller", "seed", *METRIC_COLUMNS, "status")
TAIL_COLUMNS = ("wall_time",)
VERSIONED = ("phri-cosim", "fmpy", "pythonfmu", "numpy", "pandas", "pyarrow", "dask",
             "distributed", "libcosimpy", "tqdm")


def file_digest(path):
    """SHA-256 of a file, hex (computed once per process per version of the file: the
    engine's, which also keys the extraction cache by it)."""
    from ..engine.extract_cache import file_sha256

    return file_sha256(path)


def resolved_parameters(controller, params, shipped_system=True):
    """Every parameter value of a run: defaults (shipped system only), switches, ``params``."""
    defaults = {}
    if shipped_system:
        for component, table in KNOWN_PARAMETERS.items():
            for name, spec in table.items():
                if f"{component}.{name}" not in PER_RUN:
                    defaults[f"{component}.{name}"] = spec[0]
    switches = ({f"controller.{k}": v for k, v in controller_switches(controller).items()}
                if controller is not None else {})
    return {**defaults, **switches, **dict(params or {})}


def run_identity(*, runner, scenario, controller, seed, parameters, step=None,
                 algorithm="gauss-seidel", start_time=None, stop_time=None, system=None,
                 fmus=None, integration=None, input_file=None):
    """What a run_id hashes (see the module docstring); every argument is plain data
    (``input_file``: the digest of the inputs file, hashed only when there is one, so a
    run without one keeps its id)."""
    identity = {"format": RUN_ID_FORMAT, "runner": runner, "scenario": scenario,
                "controller": controller, "seed": seed, "parameters": dict(parameters),
                "step": step, "algorithm": algorithm, "start_time": start_time,
                "stop_time": stop_time, "system": system,
                "fmus": dict(sorted((fmus or {}).items()))}
    if integration is not None:
        identity["integration"] = dict(integration)
    if input_file is not None:
        identity["input_file"] = input_file
    return identity


def _canonical(identity):
    return json.dumps(identity, sort_keys=True, separators=(",", ":"), allow_nan=True)


def run_id(identity):
    """The run_id of an identity: SHA-256 of its canonical JSON, 16 hex digits."""
    return sha256(_canonical(identity).encode("utf-8")).hexdigest()[:RUN_ID_LENGTH]


_SEED_MARK = "\x00seed\x00"


def run_ids_over_seeds(identity, seeds):
    """``[run_id({**identity, "seed": s}) for s in seeds]`` with the JSON encoded once: the
    seed's place in the canonical text is filled in per seed (a batch expands millions)."""
    template = _canonical({**identity, "seed": _SEED_MARK})
    mark = json.dumps(_SEED_MARK)
    if template.count(mark) != 1:  # the mark also stands elsewhere: encode each one
        return [run_id({**identity, "seed": s}) for s in seeds]
    head, tail = (part.encode("utf-8") for part in template.split(mark))
    return [sha256(head + json.dumps(s).encode() + tail).hexdigest()[:RUN_ID_LENGTH]
            for s in seeds]


def metrics_row(run_id, scenario, controller, seed, metrics, status, params=(),
                columns=METRIC_COLUMNS, **extra):
    """One row of metrics.csv: the base columns (the metrics ``columns``: the study's),
    ``params`` (address -> value), ``extra``."""
    row = {"run_id": run_id, "scenario": scenario, "controller": controller, "seed": seed}
    row.update({k: metrics.get(k, float("nan")) for k in columns})
    row["status"] = status
    row.update(dict(params))
    row.update(extra)
    return row


def metric_units(units=METRIC_UNITS):
    """{column: unit} of metrics.csv's metric columns (what ``metrics.units.json`` holds);
    ``units``: the study's metric units."""
    return {"wall_time": "s", **units}


def json_number(value):
    """A float for JSON: NaN and infinities become None."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def utc_now():
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


_SEPARATORS = frozenset("-_.")


def _normalised(name):
    """A distribution name as a wheel's ``.dist-info`` folder spells it (PEP 427, 503):
    ``re.sub(r"[-_.]+", "_", name).lower()``, without compiling that pattern in every run."""
    if not any(c in _SEPARATORS for c in name):
        return name.lower()
    out, run = [], False
    for c in name:
        if c in _SEPARATORS:
            if not run:
                out.append("_")
            run = True
        else:
            out.append(c)
            run = False
    return "".join(out).lower()


UNLISTED = "*"  # in a listing: an entry of sys.path that is not a folder (an egg, a zip)


@functools.cache
def _dist_info_versions():
    """{normalised name: version} of the ``NAME-VERSION.dist-info`` and ``.egg-info``
    folders on sys.path, the first one of a name winning, as ``importlib.metadata`` finds
    them, and ``UNLISTED`` when an entry of sys.path is a file, whose distributions only
    ``importlib.metadata`` can list (the listing kept between processes while those
    folders do not change: ``startup_cache.dist_info_versions``)."""
    from .startup_cache import dist_info_versions

    return dist_info_versions(list(sys.path), _scan_dist_info)


def _scan_dist_info(entries):
    found = {}
    for entry in entries:
        try:
            names = os.listdir(entry or ".")
        except FileNotFoundError:  # nothing there, nothing installed there
            continue
        except OSError:
            found[UNLISTED] = None
            continue
        for folder in names:
            if folder.endswith(".dist-info"):
                name, sep, version = folder[:-len(".dist-info")].partition("-")
                if sep and version:
                    found.setdefault(_normalised(name), version)
            elif folder.endswith(".egg-info"):
                name = _normalised(folder[:-len(".egg-info")].partition("-")[0])
                if name not in found:
                    found[name] = _egg_info_version(os.path.join(entry or ".", folder))
    return found


def _egg_info_version(path):
    """The ``Version`` of an ``.egg-info`` (a folder with ``PKG-INFO``, or that file itself,
    as setuptools writes them for a source tree), or None."""
    try:
        with open(os.path.join(path, "PKG-INFO") if os.path.isdir(path) else path,
                  encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("Version:"):
                    return line.split(":", 1)[1].strip() or None
                if not line.strip():  # the end of the headers
                    break
    except OSError:
        pass
    return None


def dist_version(dist):
    """The installed version of distribution ``dist``, or None: read from the name of its
    ``.dist-info`` folder (a listing of sys.path, not importlib.metadata's parse of every
    METADATA file). importlib.metadata is asked only when an entry of sys.path is a file
    (an egg, a zip) or an ``.egg-info`` had no version: not for a distribution that is not
    installed, which it would look for in every folder again after importing itself (about
    20-40 ms of a run here, when an optional package is missing)."""
    listing = _dist_info_versions()
    name = _normalised(dist)
    version = listing.get(name)
    if version is not None:
        return version
    if name not in listing and UNLISTED not in listing:  # not installed
        return None
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


_prefetched = None  # (pid, the git status process or None) of prefetch_versions
_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GIT_TIMEOUT_S = 5.0


def prefetch_versions():
    """Start the checkout's ``git status`` (a process, in a source checkout) for a run
    that writes run.json at its end, so that it runs while the FMUs load and step; the
    next :func:`package_versions` of this process reads its output. (A process started
    now, not a thread: a thread would take the interpreter's lock from the run.)"""
    global _prefetched
    drop_prefetched()
    _prefetched = (os.getpid(), _start_git_status())


def drop_prefetched():
    """End and reap the process :func:`prefetch_versions` started, for a run that writes
    no run.json after all (its configuration was refused)."""
    global _prefetched
    pending, _prefetched = _prefetched, None
    if pending is not None and pending[0] == os.getpid() and pending[1] is not None:
        pending[1].close()


def package_versions():
    """Python, platform, the versions of the packages a result depends on, and the git
    commit of a source checkout (with whether its code is modified)."""
    global _prefetched
    pending, _prefetched = _prefetched, None
    if pending is not None and pending[0] == os.getpid():  # not a fork's copy of it
        return _package_versions(pending[1])
    return _package_versions(_start_git_status())


class _Piped:
    """A process with its stdout on a pipe and its stderr on /dev/null, started by
    ``os.posix_spawnp``: what run.json's ``git status`` needs of ``subprocess.Popen``,
    without importing ``subprocess`` (and its ``selectors``, ``signal`` and ``threading``
    set-up) on a run's path."""

    def __init__(self, argv):
        read, write = os.pipe()  # both close-on-exec: the child keeps only its stdout
        try:
            self.pid = os.posix_spawnp(argv[0], argv, os.environ, file_actions=[
                (os.POSIX_SPAWN_DUP2, write, 1),
                (os.POSIX_SPAWN_OPEN, 2, os.devnull, os.O_WRONLY, 0)])
        except BaseException:
            os.close(read)
            raise
        finally:
            os.close(write)
        self._stdout = read
        self.returncode = None

    def output(self, timeout):
        """Its whole stdout as text once it has closed it, the process reaped
        (``returncode``); None if that takes more than ``timeout`` s: it is then killed.
        Either way the process is reaped and the pipe closed."""
        import select

        chunks, deadline = [], time.monotonic() + timeout
        try:
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([self._stdout], [], [], left)[0]:
                    return None
                chunk = os.read(self._stdout, 65536)
                if not chunk:
                    self._reap()
                    return b"".join(chunks).decode("utf-8", "replace")
                chunks.append(chunk)
        finally:
            self.close()

    def close(self):
        """Kill it unless it has been reaped, reap it, close the pipe (again: nothing)."""
        if self.returncode is None:
            with contextlib.suppress(OSError):
                os.kill(self.pid, _signal.SIGKILL)  # as Popen.kill
            self._reap()
        if self._stdout is not None:
            os.close(self._stdout)
            self._stdout = None

    def _reap(self):
        try:
            _, status = os.waitpid(self.pid, 0)
        except ChildProcessError:  # reaped already elsewhere
            self.returncode = -1
        else:
            self.returncode = os.waitstatus_to_exitcode(status)


def _start_git_status():
    """The ``git status`` process of a source checkout (None: not one, or no git): one
    git, the commit on its "# branch.oid" line, a change on any other line. Without
    optional locks: a plain ``git status`` may refresh the index under ``.git/index.lock``,
    and a run that ends it early (a refused configuration, the timeout, Ctrl-C) would leave
    that lock in the user's checkout, where every later git command then fails."""
    if not os.path.exists(os.path.join(_ROOT, ".git")):  # a directory, or a worktree's file
        return None
    try:
        return _Piped(["git", "--no-optional-locks", "-C", _ROOT, "status",
                       "--porcelain=v2", "--branch",
                       "--", "orchestrator", "controller_fmu", "plant_fmu"])
    except OSError:
        return None


def _git_of(proc):
    """run.json's ``git`` from the output of :func:`_start_git_status`'s process, or None."""
    try:
        stdout = proc.output(GIT_TIMEOUT_S)
    except OSError:
        return None
    if stdout is None:  # timed out
        return None
    lines = stdout.splitlines()
    oid = [line.split()[2] for line in lines if line.startswith("# branch.oid ")]
    if proc.returncode == 0 and oid and oid[0] != "(initial)":
        return {"commit": oid[0], "dirty": any(not line.startswith("#") for line in lines)}
    return None


def _package_versions(git_status):
    from .startup_cache import platform_string

    # platform.python_version(): the first word of sys.version
    out = {"python": sys.version.split()[0], "platform": platform_string()}
    for dist in VERSIONED:
        out[dist] = dist_version(dist)
    if git_status is not None:
        git = _git_of(git_status)
        if git is not None:
            out["git"] = git
    out["executable"] = sys.executable
    return out
