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
``os.write`` of a complete line followed by ``fsync``, with Ctrl-C blocked
around it; on start-up a torn last line (a power cut mid-write) and duplicated
run_ids are dropped. The run function interface is small: a runner is an
object with ``run(cfg) -> DataFrame`` (the time series of ``docs/interfaces.md``) and
``close()``; :func:`make_runner` builds one from a runner name
(``"fmu"``, ``"in-process"`` or ``"package.module:function"``).
"""

from .cluster import DASK_MAX_CHUNK, dask_chunk_size, dask_pool
from .hosts import RunHost, RunnerInitError, local_pool
from .run import BatchOutcome, run_batch, runner_spec
from .runners import FMURunner, execute_run, make_runner, one_line
from .spec import BatchSpec, BatchSpecError, RunConfig, load_spec, resolve_spec_path
from .store import MetricStore, atomic_write, load_metrics
from .summary import batch_summary, format_summary, summarize

__all__ = ["DASK_MAX_CHUNK", "BatchOutcome", "BatchSpec", "BatchSpecError", "FMURunner",
           "MetricStore", "RunConfig", "RunHost", "RunnerInitError", "atomic_write",
           "batch_summary", "dask_chunk_size", "dask_pool", "execute_run",
           "format_summary", "load_metrics", "load_spec", "local_pool", "make_runner",
           "one_line", "resolve_spec_path", "run_batch", "runner_spec", "summarize"]
