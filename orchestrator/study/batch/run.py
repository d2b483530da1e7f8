"""Run (or resume) a batch: hand the runs still to do to an executor and record each result.

``DIR/metrics.csv`` gets one row per finished run, fsynced in groups (:mod:`.store`);
``DIR/batch.json`` records the spec, the runner, the FMUs, the versions, the units
and every invocation, and is rewritten (atomically) at the start and at the end of
each invocation, also when it is interrupted (Ctrl-C or SIGTERM), so that its
counts always agree with ``metrics.csv``.
"""

import contextlib
import dataclasses
import json
import os
import time
from collections import Counter
from dataclasses import dataclass, field

from ...engine import outdir
from ...engine.errors import ConfigError
from ...engine.lazylog import Logger
from ...engine.watchdog import check_timeout
from .. import kinds
from ..progress import Progress
from ..record import (
    RUN_ID_FORMAT,
    RUN_ID_LENGTH,
    metric_units,
    metrics_row,
    package_versions,
    utc_now,
)
from .cluster import dask_pool
from .hosts import MAX_WORKERS, local_pool
from .spec import BatchSpec, load_spec, resolve_spec_path
from .store import MetricStore, atomic_write

log = Logger(__name__)

TIMESERIES_FORMATS = ("parquet", "csv")
UNITS_FILE = "metrics.units.json"


@dataclass(frozen=True)
class BatchOptions:
    """How to run a batch (the ``phri-cosim batch`` flags)."""

    runner: str = "fmu"  # "fmu", "in-process" or "package.module:function"
    workers: int | None = None  # local run hosts (default: the usable cores)
    scheduler: str | None = None  # address of a Dask scheduler
    dask_local: bool = False  # start a Dask LocalCluster of `workers` processes
    retry_failed: bool = False
    run_timeout: float | None = None  # s per run; the run host is killed past it
    save_timeseries: bool = False
    timeseries_format: str = "parquet"  # "parquet" (pyarrow) or "csv"
    progress: str = "auto"  # see orchestrator.study.progress.Progress

    def check(self):
        w = self.workers
        if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 1):
            raise ConfigError(f"--workers must be an integer >= 1, got {w!r}")
        if w is not None and w > MAX_WORKERS:
            raise ConfigError(f"--workers {w} is more than the limit of {MAX_WORKERS} run "
                              "hosts (each is a process); give at most the number of cores")
        check_timeout(self.run_timeout)
        if self.scheduler and self.dask_local:
            raise ConfigError("--scheduler and --dask-local exclude each other; give one")
        if self.scheduler and w is not None:
            raise ConfigError("--workers does not apply to --scheduler (the cluster's workers "
                              "run the batch); drop --workers")
        if self.timeseries_format not in TIMESERIES_FORMATS:
            raise ConfigError(f"--format must be one of {', '.join(TIMESERIES_FORMATS)}, "
                              f"got {self.timeseries_format!r}")
        if self.progress is True or self.progress is False or self.progress is None:
            # True/False/None as the API has always taken them
            return dataclasses.replace(self, progress={True: "auto", False: "off",
                                                       None: "auto"}[self.progress])
        return self

    @property
    def executor(self):
        if self.scheduler:
            return {"kind": "dask", "scheduler": self.scheduler}
        kind = "dask-local" if self.dask_local else "local"
        return {"kind": kind, "workers": self.workers or len(os.sched_getaffinity(0))}


@dataclass
class BatchOutcome:
    """What :func:`run_batch` did: counts for this invocation and the whole batch."""

    out_dir: str
    total: int  # runs in the spec
    skipped: int  # already finished before this invocation
    ran: int = 0
    ok: int = 0
    failed: int = 0
    interrupted: bool = False
    interrupt: BaseException | None = None  # the KeyboardInterrupt (or SIGTERM) that stopped it
    elapsed: float = 0.0
    failures: Counter = field(default_factory=Counter)
    hosts: Counter = field(default_factory=Counter)  # runs per run-host process
    partial: int = 0  # failed runs whose rows were kept (timeseries/RUN_ID.partial.EXT)
    run_ids: frozenset = frozenset()  # every run of the spec

    @property
    def rate(self):
        return self.ran / self.elapsed if self.elapsed > 0 else float("nan")


def runner_spec(runner, spec, ship=False):
    """(kind, options) sent to every run host (picklable), and the FMUs for batch.json:
    the spec's study kind prepares its own runners; a plug-in runner gets no options."""
    kind = kinds.get(spec.study)
    if runner in kind.runners:
        return kind.runner_spec(runner, spec, ship)
    return (runner, {}), {}


def run_batch(spec, out_dir, *, spec_file=None, argv=None, echo=None, force=False, **options):
    """Run (or resume) a batch; returns a :class:`BatchOutcome`.

    ``spec``: a :class:`BatchSpec`, a path or a shipped spec name. ``options``:
    the fields of :class:`BatchOptions`. ``echo``: a print function for the log
    lines (default: none). ``force``: write into a folder holding another verb's
    results (``orchestrator.engine.outdir``; a folder being written is always refused).
    """
    if not isinstance(spec, BatchSpec):
        spec_file = spec_file or resolve_spec_path(spec)
        spec = load_spec(spec)
    try:
        opts = BatchOptions(**options).check()
    except TypeError as exc:
        names = ", ".join(f.name for f in dataclasses.fields(BatchOptions))
        raise ConfigError(f"run_batch: {exc}; options: {names}") from None
    opts = dataclasses.replace(opts, runner=spec.runner_kind(opts.runner))  # the study's runner
    host_spec, fmus = runner_spec(opts.runner, spec, ship=bool(opts.scheduler))
    with outdir.claim(out_dir, "batch", force=force):
        batch = _Batch(spec, out_dir, opts, fmus, echo or (lambda *a, **k: None))
        return batch.execute(host_spec, spec_file, argv)


class _Batch:
    """One invocation of a batch in ``out_dir`` (which the caller has locked)."""

    def __init__(self, spec, out_dir, opts, fmus, echo):
        self.spec, self.out_dir, self.opts, self.fmus, self.echo = spec, out_dir, opts, fmus, echo
        self.runs = spec.runs(opts.runner)
        self.meta_path = os.path.join(out_dir, "batch.json")
        self.meta = self._read_meta()
        ids = {r.run_id for r in self.runs}
        self.store = MetricStore(os.path.join(out_dir, "metrics.csv"), spec.parameter_columns,
                                 spec.base_columns)
        self.store.open(drop=(lambda row: row.get("status") != "ok" and row.get("run_id") in ids)
                        if opts.retry_failed else None)
        for note in self.store.repaired:
            log.warning("%s: %s", self.store.path, note)
            echo(f"metrics.csv: {note}")
        self.todo = [r for r in self.runs if r.run_id not in self.store.rows]
        if self.changed_fmus:
            kept = len(self.runs) - len(self.todo)
            note = (f"the FMUs of {', '.join(self.changed_fmus)} changed since the last "
                    f"invocation (another SHA-256; builds are reproducible, so their sources "
                    f"changed): the {kept} runs already in metrics.csv are kept as they are, "
                    f"made with the old FMUs, and only the {len(self.todo)} others run with "
                    f"the new ones. To rerun all with the new FMUs use another --out")
            log.warning("%s: %s", out_dir, note)
            echo(f"note: {note}")
        self.outcome = BatchOutcome(out_dir=out_dir, total=len(self.runs),
                                    skipped=len(self.runs) - len(self.todo),
                                    run_ids=frozenset(ids))
        self.ts_format = opts.timeseries_format if opts.save_timeseries else None
        if self.ts_format == "parquet":
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise ConfigError("--format parquet needs pyarrow (pip install pyarrow); or "
                                  "give --format csv") from None
        if self.ts_format:
            os.makedirs(os.path.join(out_dir, "timeseries"), exist_ok=True)

    def _read_meta(self):
        meta = {}
        if os.path.exists(self.meta_path):
            try:
                with open(self.meta_path, encoding="utf-8") as fh:
                    meta = json.load(fh)
            except (OSError, ValueError):
                meta = {}
        if meta.get("runner") not in (None, self.opts.runner):
            raise ConfigError(f"{self.out_dir!r} holds a batch run with the {meta['runner']!r} "
                              f"runner, this one uses {self.opts.runner!r}; use another --out")
        old = meta.get("fmus") or {}
        changed = [role for role, info in self.fmus.items()
                   if role in old and old[role].get("sha256") != info.get("sha256")]
        self.changed_fmus = changed
        return meta

    def write_meta(self):
        statuses = Counter("ok" if self.store.rows.get(r.run_id, {}).get("status") == "ok" else
                           "failed" if r.run_id in self.store.rows else "pending"
                           for r in self.runs)
        self.meta["runs"] = {"total": len(self.runs), "ok": statuses["ok"],
                             "failed": statuses["failed"], "pending": statuses["pending"]}
        self.meta["updated"] = utc_now()
        atomic_write(self.meta_path, json.dumps(self.meta, indent=2, default=str) + "\n")

    def execute(self, host_spec, spec_file, argv):
        opts, outcome, executor = self.opts, self.outcome, self.opts.executor
        invocation = {"started": utc_now(), "finished": None, "argv": argv,
                      "executor": executor, "run_timeout": opts.run_timeout,
                      "retry_failed": opts.retry_failed, "save_timeseries": self.ts_format,
                      "to_run": len(self.todo), "fmus": self.fmus}
        self.meta.update({
            "format": 1, "spec": self.spec.to_dict(),
            "spec_file": spec_file and os.path.abspath(spec_file), "runner": opts.runner,
            "versions": package_versions(), "fmus": self.fmus, "columns": self.store.columns,
            "units": metric_units(self.spec.metric_units), "run_id": {
                "format": RUN_ID_FORMAT, "hash": f"sha256, first {RUN_ID_LENGTH} hex"}})
        self.meta.setdefault("invocations", []).append(invocation)
        atomic_write(os.path.join(self.out_dir, UNITS_FILE),
                     json.dumps(metric_units(self.spec.metric_units), indent=2) + "\n")
        self.write_meta()
        workers = executor.get("workers")
        self.echo(f"batch: {len(self.runs)} runs, {outcome.skipped} already finished, "
                  f"{len(self.todo)} to run ({opts.runner} runner, {executor['kind']} executor"
                  + (f", {min(workers, max(1, len(self.todo)))} workers)"
                     if executor["kind"] == "local" else ")"))
        progress = Progress(len(self.todo), "batch", mode=opts.progress)
        start = time.perf_counter()
        results = log_fh = None
        try:
            if self.todo and executor["kind"] == "local":
                log_fh = open(os.path.join(self.out_dir, "workers.log"), "ab")  # noqa: SIM115
                results = local_pool(self.todo, host_spec, workers, opts.run_timeout,
                                     self.ts_format, stderr=log_fh)
            elif self.todo:
                results = dask_pool(self.todo, host_spec, opts.run_timeout, self.ts_format,
                                    scheduler=opts.scheduler, workers=workers)
            for cfg, result in results or ():
                self.record(cfg, result)
                progress.update(result["status"] == "ok")
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM through the CLI's handler
            outcome.interrupted, outcome.interrupt = True, exc
        finally:
            if results is not None:
                results.close()  # stops the run hosts / the Dask client
            if log_fh is not None:
                log_fh.close()
            progress.close()
            outcome.elapsed = time.perf_counter() - start
            self.store.close()
            invocation.update(finished=utc_now(), ran=outcome.ran, ok=outcome.ok,
                              failed=outcome.failed, interrupted=outcome.interrupted,
                              partial_timeseries=outcome.partial,
                              elapsed_s=round(outcome.elapsed, 3))
            self.write_meta()
        return outcome

    def record(self, cfg, result):
        """Write one finished run: its time series (if kept), then its metrics row."""
        if result.get("timeseries") is not None:
            # a failed run's rows go to RUN_ID.partial.EXT; a run that later succeeds
            # (--retry-failed) replaces its partial series with the complete one
            ts_dir = os.path.join(self.out_dir, "timeseries")
            stem = f"{cfg.run_id}.partial" if result.get("partial") else cfg.run_id
            atomic_write(os.path.join(ts_dir, f"{stem}.{result['ts_format']}"),
                         result["timeseries"])
            if not result.get("partial"):
                for ext in TIMESERIES_FORMATS:
                    with contextlib.suppress(OSError):
                        os.unlink(os.path.join(ts_dir, f"{cfg.run_id}.partial.{ext}"))
        params = {a: cfg.params.get(a) for a in self.spec.parameter_columns}
        self.store.append(metrics_row(cfg.run_id, cfg.scenario, cfg.controller, cfg.seed,
                                      result["metrics"], result["status"], params,
                                      columns=self.spec.metric_columns,
                                      wall_time=result["wall_time"]))
        outcome = self.outcome
        outcome.ran += 1
        if result.get("host"):
            outcome.hosts[result["host"]] += 1
        if result["status"] == "ok":
            outcome.ok += 1
        else:
            outcome.failed += 1
            outcome.failures[result["status"]] += 1
        outcome.partial += bool(result.get("partial"))
