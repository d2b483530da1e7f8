"""Runners (what executes one RunConfig) and the execution of one run that never raises.

A runner is an object with ``run(cfg) -> DataFrame`` (the time series of
``docs/master.md``) and ``close()``; :func:`make_runner` builds one from a name
(``"fmu"``, ``"in-process"`` or ``"package.module:function"``).
"""

import contextlib
import importlib
import io
import math
import os
import socket
import time

from ...engine.errors import ConfigError
from ...engine.reuse import MasterPlans
from ...engine.spool import SpoolRecorder
from .. import kinds
from ..inprocess import check_supported
from ..metrics import METRIC_COLUMNS
from .spec import RunConfig

MAX_STATUS = 400  # characters of a run's status (the error's one-line message)


# --------------------------------------------------------------------------- runners

class InProcessRunner:
    """Steps the pure-Python cores directly (``orchestrator.study.inprocess``), no FMI."""

    name = "in-process"

    def __init__(self, **options):
        # its runs return DataFrames: pandas is imported as the host starts, so that no
        # run's wall_time holds the import
        import pandas  # noqa: F401

        from ..inprocess import run_in_process
        self._run = run_in_process

    def run(self, cfg):
        check_supported({"system": cfg.system is not None,
                         "algorithm": cfg.algorithm != "gauss-seidel"})
        return self._run(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params,
                         step=cfg.step)

    def close(self):
        pass


class CallableRunner:
    """A plug-in run function ``module:function`` taking a RunConfig, returning a DataFrame."""

    def __init__(self, target, **options):
        module, _, attr = target.partition(":")
        if not module or not attr:
            raise ConfigError(f"runner {target!r} must look like package.module:function")
        try:
            self._fn = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"cannot load runner {target!r}: {exc}") from None
        self.name = target

    def run(self, cfg):
        return self._fn(cfg)

    def close(self):
        pass


def make_runner(kind, options=None):
    """Build a runner: one a study kind defines (``"in-process"``, ``"fmu"``, ...; see
    ``orchestrator.study.kinds``) or a plug-in ``"package.module:function"``."""
    options = dict(options or {})
    factory = kinds.runner_factory(kind)
    if factory is not None:
        return factory(**options)
    return CallableRunner(kind, **options)


class FMURunner:
    """Runs through the FMI master (``orchestrator.study.api.configure`` + ``master.Master``).

    One runner lives in each run host. The FMUs are the files the batch pinned
    at start (their SHA-256 is checked here, once); each is extracted once per
    process (``orchestrator.engine.fmu`` caches by hash) and its instances are reused:
    at the end of a run an instance is terminated and ``fmi2Reset`` instead of
    freed, and the next run takes it from :class:`_InstancePool` instead of
    instantiating. An instance that failed is freed (or, after fmi2Fatal,
    abandoned) and replaced by a fresh one.
    """

    name = "fmu"

    @classmethod
    def prepare(cls, spec, ship=False):
        """Parent side: resolve the system's FMUs once -> (host options, batch.json 'fmus')."""
        ref = spec.scenario_refs[0]
        first = RunConfig(run_id="", scenario=ref.label, scenario_source=ref.source,
                          controller=spec.controllers[0], seed=spec.seeds[0], params={},
                          step=spec.step, algorithm=spec.algorithm, system=spec.system)
        try:
            report = cls._configure(first, system=spec.system, fmus=dict(spec.fmus))[1]
        except ImportError as exc:
            raise ConfigError(f"the FMU runner is unavailable ({exc}); use --in-process") from None
        except (ConfigError, OSError) as exc:
            raise ConfigError(f"the FMU runner cannot set up the system: {exc}") from None
        report.raise_for_errors()  # an unreadable FMU fails here, named, once
        models = report.models
        fmus = {name: {"path": str(m.path), "sha256": m.sha256,
                       "model_identifier": m.model_identifier, "guid": m.guid}
                for name, m in models.items()}
        options = {"system": spec.system,
                   "fmus": {name: (info["path"], info["sha256"]) for name, info in fmus.items()}}
        if ship:  # remote Dask workers may not see our files: send the bytes
            options["fmu_bytes"] = {name: m.path.read_bytes() for name, m in models.items()}
        return options, fmus

    def __init__(self, system=None, fmus=None, fmu_bytes=None):
        # numpy for the metrics, imported as the host starts so that no run's wall_time
        # holds the import; pandas only when a run builds a DataFrame (execute_run)
        import numpy  # noqa: F401

        from ...engine.fmu import FMUModel

        self._system = system
        self._tmp = None
        paths = {}
        for role, (path, sha256) in (fmus or {}).items():
            if fmu_bytes and role in fmu_bytes:
                import tempfile
                self._tmp = self._tmp or tempfile.mkdtemp(prefix="phri-batch-fmus-")
                path = os.path.join(self._tmp, os.path.basename(path))
                with open(path, "wb") as fh:
                    fh.write(fmu_bytes[role])
            if FMUModel.load(path).sha256 != sha256:
                raise ConfigError(f"FMU {path!r} ({role}) changed since the batch started "
                                  f"(SHA-256 {sha256[:12]}...); rerun the batch")
            paths[role] = path
        self._fmus = paths
        self._loaded = None  # the system as read once (load_system), copied for each run
        self._preflight = None  # what the pre-flight found about it (PreflightCache)
        self.pool = _InstancePool()
        self._plans = MasterPlans()  # the master's layout, calls and packed loop, kept
        self._configured = {}  # a run's configuration without its seed -> _Reseedable
        self.spool_path = None  # set by the run host: record into a recoverable file
        self.poisoned = False  # an FMU returned fmi2Fatal: the host must not run again

    def _system_source(self):
        """The system file this runner's runs configure (default: the shipped one)."""
        from ..data import SSP as DEFAULT_SYSTEM

        return self._system if self._system is not None else DEFAULT_SYSTEM

    @staticmethod
    def _configure(cfg, system, fmus, loaded=None, preflight_cache=None):
        """(system, pre-flight report, step, start, stop) of one run: what the master needs.
        ``loaded``: the system as ``load_system`` read it (a run host reads it once);
        ``preflight_cache``: the host's ``PreflightCache`` (the system checked once)."""
        from ..api import configure

        configured = configure(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params,
                               system=system, fmus=fmus, algorithm=cfg.algorithm,
                               step=cfg.step, integration=cfg.integration, loaded=loaded,
                               preflight_cache=preflight_cache)
        return (configured.system, configured.report, configured.step, configured.start,
                configured.stop)

    def _configure_run(self, cfg):
        """:meth:`_configure` of a host's run. A run that differs from one configured
        before in its seed alone takes that one's configured system and report with its own
        seed bound and checked (:class:`_Reseedable`): the rest of the configuration and
        the pre-flight are the same for every seed. A seed the plant refuses, and every
        run that cannot be reseeded, are configured whole (the error reported as always)."""
        key = _seedless_key(cfg)
        hit = self._configured.get(key) if key is not None else None
        if hit is not None and hit.loaded is self._loaded and hit.preflight is self._preflight:
            got = hit.reseeded(cfg.seed)
            if got is not None:
                return got
        got = self._configure(cfg, self._system, self._fmus, self._loaded, self._preflight)
        keep = None if key is None else _Reseedable.of(got, self._loaded, self._preflight)
        if keep is not None:
            if len(self._configured) >= MAX_CONFIGURED:
                self._configured.pop(next(iter(self._configured)))
            self._configured[key] = keep
        return got

    def run(self, cfg):
        """The run's time series as a DataFrame (so are a failure's ``partial`` rows)."""
        try:
            return self.run_table(cfg).frame()
        except Exception as exc:
            if isinstance(getattr(exc, "partial", None), RunTable):
                exc.partial = exc.partial.frame()
            raise

    def run_table(self, cfg):
        """The run's recorded rows as a :class:`RunTable` (no DataFrame built); so are a
        failure's ``partial`` rows."""
        from ...engine.integration import master_kwargs
        from ...engine.master import Master

        if self._loaded is None:  # the archive extracted, the SSD parsed and checked once
            from ...engine.preflight import PreflightCache
            from ...engine.simulate import load_system

            self._loaded = load_system(self._system_source(), self._fmus)
            self._preflight = PreflightCache()
        system, report, step, start, stop = self._configure_run(cfg)
        report.raise_for_errors()
        spool = self.spool_path
        master = Master(
            system, report.models, report.start_values, algorithm=cfg.algorithm,
            step=step, start=start, stop=stop,
            order=report.order, instance_factory=self.pool.factory, plans=self._plans,
            recorder_factory=None if spool is None else
            (lambda *a, **k: SpoolRecorder(spool, *a, **k)), **master_kwargs(cfg.integration))
        result = master.run()
        if result.error is not None:
            if getattr(result.error, "status", None) == "fmi2Fatal":
                self.poisoned = True  # FMI 2.0: every instance of that FMU may be corrupt
            result.error.partial = RunTable(result.recorder)
            raise result.error
        if not result.complete:
            exc = RuntimeError(f"the master stopped after {result.steps_done} of "
                               f"{result.n_steps} steps")
            exc.partial = RunTable(result.recorder)
            raise exc
        return RunTable(result.recorder)

    def close(self):
        self.pool.close()
        if self._tmp:
            import shutil
            shutil.rmtree(self._tmp, ignore_errors=True)


MAX_CONFIGURED = 64  # seedless configurations a host keeps (scenarios x controllers x grid)


def _seedless_key(cfg):
    """What a run's configuration depends on but its seed (None: not kept). A scenario
    file counts with its size and modification time."""
    if cfg.seed is None:
        return None
    stamp = None
    try:  # os.access first: a shipped scenario's name is no file, and a stat raising for
        # it cost more than the rest of the key
        if os.access(cfg.scenario_source, os.F_OK):
            st = os.stat(cfg.scenario_source)
            stamp = (st.st_size, st.st_mtime_ns)
    except (OSError, TypeError, ValueError):
        stamp = None
    key = (cfg.scenario_source, stamp, cfg.controller,
           tuple(sorted((k, type(v).__name__, v) for k, v in (cfg.params or {}).items())),
           cfg.step, cfg.algorithm, cfg.integration)
    try:
        hash(key)
    except TypeError:
        return None
    return key


class _Reseedable:
    """A run's configuration (system, report, step, start, stop) that another seed can
    be given: the plant's ``seed`` binding checked (``coerce_value``, as the pre-flight
    checks it) and set in a copy of the system and of the report's start values, in
    place, so that every binding keeps its position; all else is the same for every
    seed (the pre-flight's checks name bindings, not their values)."""

    __slots__ = ("configured", "var", "loaded", "preflight")

    def __init__(self, configured, var, loaded, preflight):
        self.configured, self.var = configured, var
        self.loaded, self.preflight = loaded, preflight

    @classmethod
    def of(cls, configured, loaded, preflight):
        from ..api import PLANT

        system, report = configured[0], configured[1]
        model = report.models.get(PLANT)
        comp = system.components.get(PLANT)
        if (report.errors or model is None or comp is None or "seed" not in comp.parameters
                or "seed" not in report.start_values.get(PLANT, {})):
            return None
        var = model.variable("seed")
        if var is None:
            return None
        # copies: the run that was configured uses the originals
        report = _copy_report(report)
        return cls((system.copy(), report, *configured[2:]), var, loaded, preflight)

    def reseeded(self, seed):
        """The configuration with ``seed``, or None when the plant refuses it."""
        from ...engine.fmu import coerce_value
        from ..api import PLANT

        try:
            value = coerce_value(self.var, seed, f"{PLANT}.seed")
        except ConfigError:
            return None  # configured whole: the pre-flight reports it
        system, report, step, start, stop = self.configured
        # copies of the kept configuration's path to the seed alone: the rest is shared,
        # only read by the run (the master reads its system and start values)
        system = system.with_binding(PLANT, "seed", value)
        report = _copy_report(report, only=PLANT)
        report.start_values[PLANT]["seed"] = value
        return system, report, step, start, stop


def _copy_report(report, only=None):
    """A copy of a pre-flight report to hand a run: its own checks list and start values
    (of the component ``only`` when given, the others' shared; the models are shared:
    the host's)."""
    dup = object.__new__(type(report))  # copy.copy without its __reduce_ex__ round trip
    dup.__dict__.update(report.__dict__)
    report = dup
    report.checks = list(report.checks)
    if only is None:
        report.start_values = {n: dict(v) for n, v in report.start_values.items()}
    else:
        report.start_values = dict(report.start_values)
        report.start_values[only] = dict(report.start_values[only])
    return report


class RunTable:
    """A run's recorded rows as a batch host's metrics read them, without a DataFrame:
    ``columns`` (the output order) and ``to_numpy``, the values the run's DataFrame has
    (row by row in memory, where the DataFrame's are column by column: the metrics'
    element-wise operations give the same bits on either, and they sum only the arrays
    those make); :meth:`frame` the DataFrame itself, built when the series is saved."""

    __slots__ = ("recorder",)

    def __init__(self, recorder):
        self.recorder = recorder

    @property
    def columns(self):
        return self.recorder.order

    def to_numpy(self, dtype=float):
        import numpy as np

        rec = self.recorder
        if (not rec.streaming and rec.order == rec.columns and rec._data is None
                and len(rec.buf) >= rec.rows * rec.width):
            # stored in output order, no table set in its place (a recovered one): the
            # recorded rows are the table's storage itself
            table = np.frombuffer(rec.buf, dtype=np.float64, count=rec.rows * rec.width)
            return np.asarray(table.reshape(rec.rows, rec.width), dtype=dtype)
        return np.asarray(rec.table(), dtype=dtype)

    def frame(self):
        return self.recorder.frame()


class _InstancePool:
    """Keeps reset FMU instances between runs: the master's ``instance_factory``.

    ``Master.run`` takes its instances from :meth:`factory` and closes them at the
    end; closing a pooled instance terminates and resets it (fmi2Reset) and keeps
    it for the next run of the same component and FMU (a run host runs one
    simulation at a time).
    """

    def __init__(self):
        self.free = {}  # (component, sha256) -> [instance]
        self.instantiated = 0
        self.reused = 0
        self._classes = {}  # the engine's instance class -> its pooled subclass

    def _instance_class(self, model):
        from ...engine.fmi3 import instance_class

        base = instance_class(model)  # FMUInstance, or FMU3Instance for an FMI 3.0 FMU
        if base in self._classes:
            return self._classes[base]
        pool = self

        class PooledFMUInstance(base):
            def instantiate(self):
                if self.state == "reset":
                    self.state = "instantiated"
                    pool.reused += 1
                    return
                super().instantiate()
                pool.instantiated += 1

            def close(self):  # end of a run: terminate and reset, keep for the next run
                if self.state == "instantiated" and pool.recycle(self):
                    return
                super().close()

            def dispose(self):
                if self.state == "reset":
                    self.state = "instantiated"
                super().close()

        self._classes[base] = PooledFMUInstance
        return PooledFMUInstance

    def factory(self, model, name, logging_on=True):
        free = self.free.get((name, model.sha256))
        if free:
            return free.pop()
        return self._instance_class(model)(model, name, logging_on=logging_on)

    def recycle(self, inst):
        f = inst.raw
        if f("fmi2Terminate")(inst.component) > 1 or f("fmi2Reset")(inst.component) > 1:
            inst.state = "error"  # freed by the caller
            return False
        inst.state = "reset"
        inst.time = None
        inst.messages.clear()
        self.free.setdefault((inst.name, inst.model.sha256), []).append(inst)
        return True

    def close(self):
        for instances in self.free.values():
            for inst in instances:
                inst.dispose()
        self.free.clear()


# --------------------------------------------------------------------------- run hosts

def one_line(exc):
    """An exception as the one-line status of metrics.csv: 'Type: first line'.

    A first line that ends with ':' only announces a list (a PreflightError's
    failed checks), so the list is kept, joined on that line."""
    text = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
    if len(text) > 1 and text[0].endswith(":"):
        text = [" ".join(text)]
    msg = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    return _clip(msg)


def _clip(msg):
    msg = " ".join(msg.split())
    return msg if len(msg) <= MAX_STATUS else msg[:MAX_STATUS - 3] + "..."


def _nan_metrics(columns=METRIC_COLUMNS):
    return {k: float("nan") for k in columns}


def study_metrics(cfg):
    """(metrics function df -> dict, metric columns, whether it reads a ``RunTable``) of
    the study a run belongs to."""
    kind = kinds.get(getattr(cfg, "study", None))
    columns = _METRIC_COLUMNS.get(kind.spec)
    if columns is None:  # the kind's spec class, imported and read once per process
        columns = _METRIC_COLUMNS[kind.spec] = kind.metric_columns
    return (lambda df: kind.run_metrics(df, cfg)), columns, kind.metrics_read_tables


_METRIC_COLUMNS = {}  # a study kind's spec (its "module:Class" or the class) -> its columns


def _encode_timeseries(df, fmt):
    """The bytes of a run's series (a DataFrame or a :class:`RunTable`) as ``fmt``."""
    if isinstance(df, RunTable):
        df = df.frame()
    buf = io.BytesIO()
    if fmt == "parquet":
        try:
            df.to_parquet(buf, index=False)
            return buf.getvalue(), "parquet"
        except ImportError:
            buf = io.BytesIO()
    buf.write(df.to_csv(index=False, lineterminator="\n").encode("utf-8"))
    return buf.getvalue(), "csv"


def execute_run(runner, cfg, ts_format=None, spool=None):
    """Run one configuration in this process; never raises for a failing run.

    Returns a dict: ``metrics``, ``status`` ('ok' or the error's one-line
    message; non-finite metrics are a failure), ``wall_time`` (s), and the time
    series encoded as ``ts_format`` (``timeseries``, ``ts_format``) when asked:
    for a failed run, the rows recorded before the failure (``partial`` True)
    when the runner attached them to its exception (``exc.partial``). ``spool``:
    a file the FMU runner records into, so that the parent can recover the rows
    of a run whose process died or was killed (:class:`SpoolRecorder`).
    """
    compute, columns, tables = study_metrics(cfg)
    # a runner that can hand out the recorded table, for metrics that read one: no
    # DataFrame (no pandas) unless the series is saved
    tables = tables and hasattr(runner, "run_table")
    run = runner.run_table if tables else runner.run
    if ts_format or not tables:
        import pandas  # noqa: F401  before the clock: no run's wall_time holds the import
    start = time.perf_counter()
    metrics, status, ts, fmt, partial = None, "ok", None, None, False  # None: NaN metrics
    if spool is not None and hasattr(runner, "spool_path"):
        SpoolRecorder.remove(spool)  # what a crash of this run leaves is this run's
        runner.spool_path = spool
    try:
        df = run(cfg)
        metrics = {k: float(v) for k, v in compute(df).items()}
        bad = [k for k in columns if not math.isfinite(metrics[k])]
        if bad:
            status = f"non-finite metric(s): {', '.join(bad)}"
        if ts_format:
            ts, fmt = _encode_timeseries(df, ts_format)
    except Exception as exc:  # a failing run is data, not a crash of the batch
        status = one_line(exc)
        rows = getattr(exc, "partial", None)
        if ts_format and rows is not None:  # what was recorded before the failure
            with contextlib.suppress(Exception):
                ts, fmt = _encode_timeseries(rows, ts_format)
                partial = True
    wall_time = time.perf_counter() - start
    return {"metrics": _nan_metrics(columns) if metrics is None else metrics,
            "status": status, "wall_time": wall_time, "timeseries": ts, "ts_format": fmt,
            "partial": partial,
            "host": f"{socket.gethostname()}:{os.getpid()}"}


def _failure(status, wall_time=float("nan")):
    return {"metrics": _nan_metrics(), "status": _clip(status), "wall_time": wall_time,
            "timeseries": None, "ts_format": None, "partial": False, "host": None}
