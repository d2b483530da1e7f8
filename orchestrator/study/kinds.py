"""The study kinds: what a study is made of, in one registry.

A *study kind* is one experiment the batch, report and run machinery can carry out:
the thesis's table along a line (``1d``, :mod:`orchestrator.study.line`) and the
table in the plane (``planar``, :mod:`orchestrator.study.planar.kind`). Each kind
gives a :class:`StudyKind`: its batch spec class (with its metric columns, units and
summary metrics), its runners, its per-run metrics, its report writer and how one run
is carried out. The generic code asks this registry and never tests a kind's name.

A new kind is new files plus one line in :data:`KINDS`: a module defining
``KIND = StudyKind(...)``. The modules are imported on first use, so a run host of a
1D batch never imports the planar study, and no file of the generic machinery imports
a kind (no import circle).
"""

import importlib
from collections.abc import Callable

from ..engine.errors import ConfigError
from ..engine.records import field, record

KINDS = {  # name -> the module whose KIND describes it, in display order
    "1d": "orchestrator.study.line",
    "planar": "orchestrator.study.planar.kind",
}
DEFAULT = "1d"  # a spec, batch or run without a `study`


@record(frozen=True)
class RunRequest:
    """One ``phri-cosim run`` (or ``orchestrator`` API) run, whichever its study.

    A field a kind does not take keeps its default (the kind's ``refuses`` names the
    flags it does not take).
    """

    scenario: str
    controller: str
    seed: int = 0
    params: dict = field(default_factory=dict)
    fmus: dict = field(default_factory=dict)
    in_process: bool = False
    out: str | None = None
    system: str | None = None
    algorithm: str = "gauss-seidel"
    step: float | None = None
    start_time: float | None = None
    stop_time: float | None = None
    record: tuple | None = None
    output_interval: float | None = None
    integration: object = None  # orchestrator.engine.integration.Integration
    input_file: str | None = None  # a CSV of the system's unconnected inputs
    check: bool = False
    export_ssp: str | None = None
    save_partial: bool = False
    parquet: bool = False  # timeseries.parquet too (pandas and pyarrow)


@record(frozen=True)
class StudyKind:
    """What one study kind is made of.

    ``spec``: its :class:`~orchestrator.study.batch.spec.BatchSpec` subclass (``spec_class``),
    which also holds its metric columns, units and summary metrics.
    ``runners``: runner name -> factory ``(**options) -> runner`` for the run hosts.
    ``spec`` and a runner may be given as ``"module:name"``, imported on first use (so
    ``phri-cosim run`` does not import the batch machinery).
    ``runner_spec``: ``(runner, spec, ship) -> ((runner, options), fmus)``, the
    parent side of a batch. ``run_metrics``: ``(timeseries, cfg) -> {metric: value}``;
    ``metrics_read_tables``: it reads no more of the time series than ``columns`` and
    ``to_numpy(dtype=float)``, so a batch host hands it the recorded table
    (``batch.runners.RunTable``) and builds a DataFrame only to save the series.
    ``write_report``: ``(batch_dir, out_dir, metrics) -> index.md path``.
    ``run``: ``(RunRequest) -> summary line`` for ``phri-cosim run --study NAME``.
    ``refuses``: flag of ``phri-cosim run`` -> why a run of this kind does not take it.
    ``recognises``: ``(metrics.csv header) -> bool``, for a batch directory whose
    ``batch.json`` names no study (written before studies were recorded).
    ``listing``: ``(topic) -> rows`` for ``phri-cosim list scenarios|controllers`` (rows as
    the 1D table's, without the study column), or None: the generic listing only.
    """

    name: str
    description: str
    spec: type | str
    runners: dict
    runner_spec: Callable
    run_metrics: Callable
    write_report: Callable
    run: Callable
    refuses: dict = field(default_factory=dict)
    recognises: Callable = staticmethod(lambda header: False)
    listing: Callable | None = None
    metrics_read_tables: bool = False

    @property
    def spec_class(self):
        """The spec class (``spec``, imported when given as ``"module:name"``)."""
        return resolve(self.spec)

    def runner(self, name):
        """The factory of runner ``name`` (imported when given as ``"module:name"``), or
        None."""
        factory = self.runners.get(name)
        return None if factory is None else resolve(factory)

    @property
    def metric_columns(self):
        return self.spec_class.metric_columns

    @property
    def metric_units(self):
        return self.spec_class.metric_units

    @property
    def summary_metrics(self):
        return self.spec_class.summary_metrics


def resolve(ref):
    """``ref`` itself, or the object a ``"module:name"`` string names."""
    if not isinstance(ref, str):
        return ref
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(module), name)


def names():
    """The registered kinds' names, the default first."""
    return tuple(KINDS)


def get(name=None, where="study"):
    """The :class:`StudyKind` called ``name`` (the default kind for None)."""
    name = DEFAULT if name is None else name
    if name not in KINDS:
        raise ConfigError(f"{where}: unknown study {name!r}; studies: "
                          f"{', '.join(map(repr, KINDS))}")
    return importlib.import_module(KINDS[name]).KIND


def runner_factory(runner):
    """The factory of a runner name any kind defines, or None (kinds in registry order,
    so the default kind's runners never load another kind)."""
    for name in KINDS:
        factory = get(name).runner(runner)
        if factory is not None:
            return factory
    return None


def owner_of_runner(runner):
    """The kind whose runner ``runner`` is, or None."""
    return next((get(n) for n in KINDS if runner in get(n).runners), None)


def of_batch(study, header):
    """The kind of a batch directory: the ``study`` its batch.json records, else the kind
    whose :attr:`StudyKind.recognises` its metrics.csv ``header``, else the default."""
    if study is not None:
        return get(study, where="batch.json")
    return next((get(n) for n in KINDS if get(n).recognises(header)), get(DEFAULT))
