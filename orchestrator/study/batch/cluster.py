"""Runs on a Dask cluster: each Dask worker process keeps its own run hosts."""

import logging
import math
import os
import shutil
import tempfile
import threading

from ...engine.errors import ConfigError
from .hosts import RunHost, RunnerInitError
from .runners import _failure, one_line
from .store import _sigint_ignored

DASK_MAX_CHUNK = 16  # runs per Dask task at most (see dask_chunk_size)
DASK_CHUNKS_PER_WORKER = 4  # tasks per worker at least, for load balance

# hosts kept by each Dask worker process, shared by its threads
_DASK_HOSTS = {"idle": [], "lock": threading.Lock(), "atexit": False}


def _dask_run(cfg, runner_spec, timeout, ts_format):
    """The Dask task: run one configuration on one of this worker process's run hosts."""
    pool = _DASK_HOSTS
    with pool["lock"]:
        if not pool["atexit"]:
            import atexit
            atexit.register(_close_dask_hosts)
            pool["atexit"] = True
        host = next((h for h in pool["idle"] if h.spec == runner_spec), None)
        if host is not None:
            pool["idle"].remove(host)
    if host is None:
        host = RunHost(runner_spec)
        host.spec = runner_spec
    try:
        result = host.run(cfg, ts_format, timeout)
    except BaseException:
        host.close()
        raise
    if host.state == "idle":
        with pool["lock"]:
            pool["idle"].append(host)
    else:
        host.close()
    return result


def _dask_run_chunk(cfgs, runner_spec, timeout, ts_format):
    """The Dask task: a few configurations, one after the other (see :func:`dask_pool`)."""
    return [_dask_run(cfg, runner_spec, timeout, ts_format) for cfg in cfgs]


def dask_chunk_size(n_runs, n_workers):
    """Runs per Dask task: a task costs the Dask worker and the scheduler several ms of
    CPU, a sizeable part of a 40 ms run on 2 cores (one-run tasks: 27.5 runs/s, chunks:
    31.8 runs/s, 300 runs at 2 workers), so runs go in chunks of up to
    ``DASK_MAX_CHUNK``, at least ``DASK_CHUNKS_PER_WORKER`` tasks per worker."""
    per = math.ceil(n_runs / max(1, n_workers * DASK_CHUNKS_PER_WORKER))
    return max(1, min(DASK_MAX_CHUNK, per))


def _close_dask_hosts():
    with _DASK_HOSTS["lock"]:
        hosts, _DASK_HOSTS["idle"] = _DASK_HOSTS["idle"], []
    for h in hosts:
        h.close()


def dask_pool(todo, runner_spec, timeout=None, ts_format=None, scheduler=None, workers=None):
    """Run configs as Dask tasks; yields (cfg, result) as runs finish.

    Each task runs a chunk of configurations (:func:`dask_chunk_size`) on the worker's run
    host, one after the other, each with its own timeout and crash handling; a Dask
    worker that dies fails only its chunk's runs.

    ``scheduler``: address of a running scheduler; else a LocalCluster with
    ``workers`` single-threaded worker processes is started and closed here.
    """
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("--scheduler/--dask-local need dask[distributed]: "
                          "pip install 'phri-cosim[dask]'") from None
    if logging.getLogger().getEffectiveLevel() > logging.INFO:
        logging.getLogger("distributed").setLevel(logging.WARNING)  # its INFO chatter
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except OSError as exc:
            raise ConfigError(f"cannot reach Dask scheduler {scheduler!r}: {exc}") from None
    else:
        # the workers' scratch space in a directory of this batch, removed when it ends
        # (Dask's default, TMPDIR/dask-scratch-space, would stay behind)
        scratch = tempfile.mkdtemp(prefix="phri-dask-")
        import dask

        # the workers inherit it: a terminal's Ctrl-C is ours alone
        try:
            with _sigint_ignored(), dask.config.set({"temporary-directory": scratch}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       silence_logs=logging.ERROR, local_directory=scratch)
        except BaseException:
            shutil.rmtree(scratch, ignore_errors=True)
            raise
        client = Client(cluster)
    futures = {}
    try:
        # one scattered item (a list would be scattered element by element)
        spec_future = client.scatter([runner_spec], broadcast=True)[0]
        token = os.urandom(4).hex()  # task keys unique to this invocation
        todo = list(todo)
        n_workers = len(client.scheduler_info().get("workers", {})) or workers or 1
        chunk = dask_chunk_size(len(todo), n_workers)
        for i in range(0, len(todo), chunk):
            cfgs = todo[i:i + chunk]
            key = f"phri-runs-{cfgs[0].run_id}-{len(cfgs)}-{token}"
            fut = client.submit(_dask_run_chunk, cfgs, spec_future, timeout, ts_format,
                                key=key, pure=False)
            futures[fut] = cfgs
        for fut in as_completed(futures):
            cfgs = futures.pop(fut)
            try:
                results = fut.result()
            except RunnerInitError:
                raise
            except Exception as exc:  # KilledWorker: the Dask worker itself died
                results = [_failure(f"dask: {one_line(exc)}") for _ in cfgs]
            fut.release()
            yield from zip(cfgs, results, strict=True)
    finally:
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
            shutil.rmtree(scratch, ignore_errors=True)

