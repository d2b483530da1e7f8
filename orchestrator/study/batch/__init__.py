"""``phri-cosim batch``: scenario x controller x grid x seed sweeps to a metric CSV.

A batch spec (TOML, see ``docs/batch.md``) expands to one
:class:`RunConfig` per run. Each run's ``run_id`` is a hash of its full
configuration (the scenario's content, the controller, the seed, every
parameter value including the defaults it did not override, the step, the
algorithm, the system and the runner), so re-running a batch skips what is
already in ``DIR/metrics.csv`` and a changed default re-runs what it changes.

Runs execute in *run hosts*: long-lived child processes that build their runner
once (the FMU runner extracts the FMUs once and resets the instances between
runs) and run one configuration at a time. A host that exceeds ``--run-timeout``
is killed and replaced; a host that dies is replaced; either way the run is
recorded with a status saying so and the batch goes on. Hosts are driven by a
local pool (the default, ``--workers N``) or by the worker processes of a Dask
cluster (``--scheduler ADDRESS`` or ``--dask-local``), each Dask worker keeping
its own hosts.

Only the parent process writes ``DIR/metrics.csv``. Each row is one
``os.write`` of a complete line, with Ctrl-C blocked around it, the file
fsynced at most every 0.25 s and at the end; on start-up a torn last line
(a power cut mid-write) and duplicated run_ids are dropped. The run function
interface is small: a runner is an object with ``run(cfg) -> DataFrame`` (the
time series of ``docs/interfaces.md``) and ``close()``; :func:`make_runner`
builds one from a runner name (``"fmu"``, ``"in-process"`` or
``"package.module:function"``).
"""

import importlib

_WHERE = {  # name -> the submodule that defines it, imported on first use (PEP 562), so
    # that importing one submodule (a run of the FMUs needs the runners) costs only it
    "DASK_MAX_CHUNK": "cluster", "dask_chunk_size": "cluster", "dask_pool": "cluster",
    "RunHost": "hosts", "RunnerInitError": "hosts", "local_pool": "hosts",
    "BatchOutcome": "run", "run_batch": "run", "runner_spec": "run",
    "FMURunner": "runners", "execute_run": "runners", "make_runner": "runners",
    "one_line": "runners",
    "BatchSpec": "spec", "BatchSpecError": "spec", "RunConfig": "spec", "load_spec": "spec",
    "resolve_spec_path": "spec",
    "MetricStore": "store", "atomic_write": "store", "load_metrics": "store",
    "batch_summary": "summary", "format_summary": "summary", "summarize": "summary",
}

__all__ = sorted(_WHERE)


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
