"""Run hosts: long-lived child processes that build a runner once and run one
configuration at a time, and the local pool that drives them."""

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import deque
from multiprocessing.connection import Connection, wait

from ...engine.errors import ConfigError
from .runners import SpoolRecorder, _encode_timeseries, _failure, execute_run, make_runner, one_line

HOST_START_TIMEOUT = 300.0  # s a run host may take to import and build its runner
MAX_WORKERS = 512  # run hosts of a local pool
# runs a local pool's host holds at once: the one it runs and the next, waiting in its
# pipe, so that it never waits for the parent between two runs (about a fifth of a
# native run's wall time when it did)
HOST_DEPTH = 2


class RunnerInitError(ConfigError):
    """A run host could not build its runner (missing FMU, bad plug-in): the batch stops."""



HOST_TMP_ENV = "PHRI_COSIM_HOST_TMP"


def _host_main(fd):
    """Entry point of a run host child process (see :class:`RunHost`)."""
    try:
        _serve(fd)
    finally:
        # its own temp folder, also when the parent was killed (-9) and cannot
        _remove_own_tmp()


def _serve(fd):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    conn = Connection(fd)
    try:
        _, kind, options = conn.recv()
    except EOFError:
        return
    try:
        runner = make_runner(kind, options)
    except BaseException as exc:
        conn.send(("init-error", one_line(exc)))
        return
    conn.send(("ready", os.getpid()))
    try:
        while True:
            try:
                msg = conn.recv()
            except EOFError:
                break
            if msg[0] == "stop":
                break
            result = execute_run(runner, msg[1], msg[2], msg[3] if len(msg) > 3 else None)
            if getattr(runner, "poisoned", False):
                conn.send(("done", result, "retire"))  # and exit: the parent starts another
                break
            conn.send(("done", result))
    finally:
        runner.close()


def _remove_own_tmp():
    tmp = os.environ.get(HOST_TMP_ENV)
    if tmp and os.path.basename(tmp).startswith("phri-host-"):
        shutil.rmtree(tmp, ignore_errors=True)


def _describe_exit(proc):
    try:
        code = proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = proc.wait()
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class RunHost:
    """A child process that builds a runner once and runs configurations on request, one
    at a time, in the order they are sent (``queue``: the first is running; a pool sends
    the next before the first is done, ``HOST_DEPTH``).

    Started with ``subprocess`` (not ``multiprocessing``), so it also works
    inside daemonic Dask worker processes; it sits in its own session so a
    terminal's Ctrl-C reaches only the parent, which then stops the hosts.
    """

    def __init__(self, runner_spec, stderr=None):
        parent_sock, child_sock = socket.socketpair()
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env.setdefault(var, "1")
        # a temp folder of its own (the FMUs it extracts), removed however the host ends:
        # a killed or crashed host cannot clean up after itself
        self._tmp = tempfile.mkdtemp(prefix="phri-host-")
        env["TMPDIR"] = env[HOST_TMP_ENV] = self._tmp
        fd = child_sock.fileno()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", f"from orchestrator.study.batch.hosts import _host_main; "
                                       f"_host_main({fd})"],
                pass_fds=(fd,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=stderr, env=env, start_new_session=True)
        finally:
            child_sock.close()
        self.conn = Connection(parent_sock.detach())
        self.conn.send(("init", *runner_spec))
        self.state = "starting"
        self.started = time.monotonic()
        self.queue = deque()  # (cfg, ts_format, timeout) sent to it: the first is running
        self._orphans = []  # sent to it after the run it retired on: never to be run by it
        self.deadline = None  # when the running one times out (None: no timeout)
        self._spool_dir = None

    @property
    def cfg(self):
        """The configuration running now (None: none)."""
        return self.queue[0][0] if self.queue else None

    @property
    def ts_format(self):
        return self.queue[0][1] if self.queue else None

    def take_unstarted(self):
        """The configurations sent to this host after the running one, which it will not
        run now that it is dead or retired (they go back to the pool's queue)."""
        rest = self._orphans + [cfg for cfg, _, _ in list(self.queue)[1:]]
        self._orphans = []
        while len(self.queue) > 1:
            self.queue.pop()
        return rest

    @property
    def spool(self):
        """The file the host's FMU runner records into (when time series are kept)."""
        if self._spool_dir is None:
            self._spool_dir = tempfile.mkdtemp(prefix="phri-spool-")
        return os.path.join(self._spool_dir, "run.f64")

    def submit(self, cfg, ts_format=None, timeout=None):
        """Send one configuration; it runs after those sent before it."""
        self.queue.append((cfg, ts_format, timeout))
        if len(self.queue) == 1:
            self._start_clock()
        self.state = "busy"
        if ts_format:
            self.conn.send(("run", cfg, ts_format, self.spool))
        else:
            self.conn.send(("run", cfg, ts_format))

    def _start_clock(self):
        timeout = self.queue[0][2]
        self.deadline = time.monotonic() + timeout if timeout else None

    def _recover(self, result):
        """Attach the rows the dead host's run recorded (its spool) to ``result``."""
        if self.ts_format and self._spool_dir is not None:
            df = SpoolRecorder.recover(self.spool)
            self._remove_spool()  # a dead host is not closed: its spool goes with its run
            if df is not None:
                with contextlib.suppress(Exception):
                    result["timeseries"], result["ts_format"] = _encode_timeseries(
                        df, self.ts_format)
                    result["partial"] = True
        return result

    def handle(self, msg):
        """Process one message; returns the run's result dict for 'done', else None."""
        if msg[0] == "ready":
            self.state = "idle"
            return None
        if msg[0] == "init-error":
            self.kill()
            raise RunnerInitError(f"run host could not start its runner: {msg[1]}")
        if msg[0] == "done":
            self.queue.popleft()
            if len(msg) > 2 and msg[2] == "retire":  # it saw fmi2Fatal and exits
                self._orphans += [cfg for cfg, _, _ in self.queue]  # for take_unstarted
                self.queue.clear()
                self.state = "idle"  # stopped politely: it exits by itself
                self.close()
            elif self.queue:  # the next one runs from now on
                self._start_clock()
            else:
                self.state, self.deadline = "idle", None
            return msg[1]
        raise RuntimeError(f"run host sent an unknown message {msg[0]!r}")

    def died(self):
        """The host's pipe closed: the result for the run it was running."""
        why = _describe_exit(self.proc)
        self.state = "dead"
        self._remove_tmp()
        if not self.queue:
            raise RunnerInitError(f"run host exited during start-up ({why}); "
                                  "see its stderr for the cause")
        return self._recover(_failure(f"worker crashed: {why}"))

    def timed_out(self, timeout):
        self.kill()
        return self._recover(_failure(
            f"timeout: run exceeded --run-timeout {timeout:g} s; worker killed",
            wall_time=float(timeout)))

    def wait_ready(self):
        while self.state == "starting":
            if not self.conn.poll(HOST_START_TIMEOUT):
                self.kill()
                raise RunnerInitError(f"run host did not start within {HOST_START_TIMEOUT:g} s")
            try:
                self.handle(self.conn.recv())
            except EOFError:
                self.died()

    def run(self, cfg, ts_format=None, timeout=None):
        """Blocking: run one configuration; a timeout or a crash leaves the host dead."""
        self.wait_ready()
        self.submit(cfg, ts_format, timeout)
        if not self.conn.poll(timeout):
            return self.timed_out(timeout)
        try:
            return self.handle(self.conn.recv())
        except (EOFError, OSError):
            return self.died()

    def kill(self):
        """Kill the process (the configurations sent stay in ``queue``)."""
        self.state = "dead"
        with contextlib.suppress(OSError):
            self.proc.kill()
        self.proc.wait()
        self.conn.close()
        self._remove_tmp()

    def _remove_tmp(self):
        if self._tmp is not None and self.proc.poll() is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def close(self):
        """Stop politely if idle, kill if busy."""
        if self.state in ("idle", "starting"):
            try:
                self.conn.send(("stop",))
                self.proc.wait(timeout=5.0)
            except (OSError, subprocess.TimeoutExpired):
                pass
        if self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.proc.kill()
            self.proc.wait()
        self.state = "dead"
        with contextlib.suppress(OSError):
            self.conn.close()
        self._remove_tmp()
        self._remove_spool()

    def _remove_spool(self):
        if self._spool_dir is not None:
            shutil.rmtree(self._spool_dir, ignore_errors=True)
            self._spool_dir = None


def local_pool(todo, runner_spec, workers, timeout=None, ts_format=None, stderr=None):
    """Run configs on ``workers`` run hosts; yields (cfg, result) as runs finish. Each host
    holds up to ``HOST_DEPTH`` runs; those a dead or retired host had not started go back
    to the front of the queue."""
    queue = deque(todo)
    hosts = [RunHost(runner_spec, stderr) for _ in range(max(1, min(workers, len(queue))))]

    def feed():
        for h in hosts:
            while h.state in ("idle", "busy") and len(h.queue) < HOST_DEPTH and queue:
                h.submit(queue.popleft(), ts_format, timeout)

    try:
        while True:
            feed()
            active = [h for h in hosts if h.state in ("starting", "busy")]
            if not active:
                return
            deadlines = [h.deadline for h in active if h.deadline is not None]
            starting = [h.started + HOST_START_TIMEOUT for h in active if h.state == "starting"]
            limit = min(deadlines + starting, default=None)
            ready = wait([h.conn for h in active],
                         None if limit is None else max(0.0, limit - time.monotonic()))
            finished = []
            for i, h in enumerate(hosts):
                if h not in active:
                    continue
                cfg = h.cfg
                if h.conn in ready:
                    try:
                        result = h.handle(h.conn.recv())
                    except (EOFError, OSError):
                        result = h.died()
                    if result is not None:
                        finished.append((cfg, result))
                elif (h.deadline is not None and time.monotonic() >= h.deadline
                      and not h.conn.poll(0)):
                    finished.append((cfg, h.timed_out(timeout)))
                elif h.state == "starting" and time.monotonic() >= h.started + HOST_START_TIMEOUT:
                    h.kill()
                    raise RunnerInitError(f"run host did not start within {HOST_START_TIMEOUT:g} s")
                if h.state == "dead":
                    queue.extendleft(reversed(h.take_unstarted()))
                    if queue:
                        hosts[i] = RunHost(runner_spec, stderr)
            # top the hosts up before the caller records these results (CSV row)
            feed()
            yield from finished
    finally:
        for h in hosts:
            h.close()


