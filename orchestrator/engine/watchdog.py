"""The run host of ``run`` and ``simulate``: a crashing, hanging or killed FMU is an FMU
error of the verb, with its ``run.json`` and its rows.

An FMU's native code that crashes takes its process with it, and one that spins defers
SIGTERM forever. So on POSIX ``run`` (of the FMUs) and ``simulate`` do their work in a
child forked from the command line once its flags are read: no new interpreter, the
child already has everything imported (``python benchmarks/bench_run_host.py`` measures
what the fork adds to a run). This process only watches it:

- the child records into a spool (``orchestrator.engine.spool``: a file mapping in its own
  temporary folder), so that the rows outlive it, and notes which FMI call of which FMU
  runs (:func:`note`, in memory shared with this process);
- a child killed by a signal (SIGSEGV, SIGABRT, ...: an FMU's native code failed) is an
  FMU error, exit 3: ``DIR/run.json`` says ``crashed ... SIGSEGV``, naming the FMU and the
  call, and with ``--save-partial`` the rows recorded before it go to
  ``DIR/timeseries.partial.csv``;
- with ``--run-timeout S`` the child is killed past S seconds (SIGKILL, which no FMU code
  can defer): an FMU error too, ``run.json`` ``timeout``, the rows kept the same way;
- Ctrl-C and SIGTERM are passed on to the child, which stops at its next step and writes
  ``run.json`` ``interrupted`` itself (exit 130/143); a second one kills it (a run stuck
  in an FMU's C code): ``run.json`` ``interrupted``, the rows kept the same way;
- what the child prints comes out of this process (through pipes), on the same streams;
- the child's temporary folder is removed whatever happened, and on Linux the child dies
  with this process (``timeout -s KILL`` on the command line ends both).

Without ``os.fork`` (Windows), or with ``PHRI_COSIM_FORK=0``, the work runs in this
process as it did before: a crashing FMU then ends the verb, and ``--run-timeout`` is
refused.
"""

import _signal  # signal's own module: see engine/interrupts.py
import codecs
import contextlib
import ctypes
import io
import json
import math
import mmap
import os
import select
import struct
import sys
import time

from . import interrupts, outdir
from .errors import ConfigError, FMUError
from .records import record

FORK_ENV = "PHRI_COSIM_FORK"  # "0": no run host, the work runs in the command's process
MAX_RUN_TIMEOUT = 1e6  # s; the waits take milliseconds in a C int
NOTE_BYTES = 4096  # the shared note of the call running now
POLL_S = 0.5  # s between looks at a silent child

_board = None  # the shared note, in the run host only


@record(frozen=True)
class Watch:
    """What the watching process needs to record a run host that died.

    ``out``: the verb's output folder; ``verb``: run or simulate; ``what``: the FMUs or
    system the run steps, for a message when the host noted no call; ``stale``: the
    verb's output files, removed with a failure (the host may have died before it did);
    ``timeout``: ``--run-timeout`` (s) or None; ``save_partial``: keep the rows as
    ``timeseries.partial.csv``; ``force``: the verb's ``--force``."""

    out: str
    verb: str
    what: str
    stale: tuple = ()
    timeout: float | None = None
    save_partial: bool = False
    force: bool = False


def check_timeout(t):
    """``--run-timeout``: None, or a finite number of seconds in (0, 1e6]."""
    if t is None:
        return None
    if not (isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)
            and t > 0):
        raise ConfigError(f"--run-timeout must be a finite number of seconds > 0, got {t!r}")
    if t > MAX_RUN_TIMEOUT:
        raise ConfigError(f"--run-timeout {t:g} s is more than the limit of "
                          f"{MAX_RUN_TIMEOUT:g} s (11.6 days); give less, or no timeout")
    return t


def can_fork():
    """True where the run host can be forked: POSIX, not ``PHRI_COSIM_FORK=0``, and the
    main thread (the only one that can set the signal handlers the watching needs)."""
    return (hasattr(os, "fork") and os.environ.get(FORK_ENV, "1").strip() != "0"
            and interrupts.in_main_thread())


def in_host():
    """True in a run host (it does the work; it does not fork another)."""
    return _board is not None


def note(call, components=(), **more):
    """In a run host: the FMI call running now (``call``; None: none) of ``components``
    (``[(name, FMU file name)]``), and ``more`` (``start``, ``step``: the step loop's);
    read by the watching process when the host dies. Elsewhere a no-op."""
    board = _board
    if board is None:
        return
    record = {"call": call, "components": [list(c) for c in components][:8], **more}
    data = json.dumps(record).encode("utf-8")[:NOTE_BYTES - 4]
    board[4:4 + len(data)] = data
    board[0:4] = struct.pack("<I", len(data))


def _read_note(board):
    try:
        (n,) = struct.unpack("<I", board[0:4])
        return json.loads(board[4:4 + n].decode("utf-8")) if n else None
    except (ValueError, struct.error, UnicodeDecodeError):
        return None


def exit_if_host(code):
    """In a run host: end it with ``code``, its output flushed (the work is done); the
    watching process goes on. Elsewhere a no-op."""
    if _board is None:
        return
    logging = sys.modules.get("logging")  # not imported: no handler (engine.lazylog)
    for handler in logging.getLogger().handlers if logging else ():
        with contextlib.suppress(Exception):
            handler.flush()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code if isinstance(code, int) and 0 <= code < 256 else 70)


def host(watch):
    """Fork the run host. In the host: returns None (the caller does the work, and the
    command line ends it with :func:`exit_if_host`). Here: waits for it and returns its
    exit code; raises ``FMUError`` when it crashed or timed out and ``Interrupted`` when a
    second signal killed it, after writing ``watch.out/run.json``."""
    tmp = _mkdtemp("phri-host-")
    board = mmap.mmap(-1, NOTE_BYTES)  # shared (MAP_SHARED | MAP_ANONYMOUS) with the child
    table = _memory_file()
    pipes = [os.pipe(), os.pipe()]  # the child's stdout and stderr
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()  # else the child would write this process's buffers again
    parent = os.getpid()
    mask = _signal.pthread_sigmask(_signal.SIG_BLOCK, interrupts.SIGNALS)
    try:
        pid = os.fork()
    except BaseException:
        _signal.pthread_sigmask(_signal.SIG_SETMASK, mask)
        for r, w in pipes:
            os.close(r)
            os.close(w)
        board.close()
        _close_memory_file(table)
        _remove_dir(tmp)
        raise
    if pid == 0:
        try:
            _become_host(tmp, board, pipes, parent, table)
        except BaseException:  # the host could not start: say so, never return twice
            os.write(2, b"phri-cosim: the run host could not start\n")
            os._exit(70)
        finally:
            _signal.pthread_sigmask(_signal.SIG_SETMASK, mask)
        return None
    for _, w in pipes:
        os.close(w)
    try:
        return _watch(pid, watch, mask, [r for r, _ in pipes], board,
                      (os.path.join(tmp, "rows.f64"), table and table[1]))
    finally:
        board.close()
        _close_memory_file(table)
        _remove_dir(tmp)


def _mkdtemp(prefix):
    """``tempfile.mkdtemp(prefix=prefix)`` without importing ``tempfile`` (which imports
    ``random`` and ``shutil`` with ``bz2`` and ``lzma``) on a run's path: a new folder,
    mode 0o700, in the first of ``$TMPDIR``, ``$TEMP``, ``$TMP`` and ``/tmp`` that takes
    it; ``tempfile``'s own search when none does."""
    for base in (*(os.environ.get(k) for k in ("TMPDIR", "TEMP", "TMP")), "/tmp"):
        if not base:
            continue
        path = os.path.join(os.path.abspath(base), prefix + os.urandom(6).hex())
        try:
            os.mkdir(path, 0o700)
            return path
        except FileExistsError:
            continue
        except OSError:
            break
    import tempfile

    return tempfile.mkdtemp(prefix=prefix)


def _remove_dir(path):
    """Remove the host's folder: its files (the spool's descriptions; its table is in
    memory) one by one, and ``shutil.rmtree`` only for a folder in it (an FMU extracted
    outside the extraction cache)."""
    try:
        with os.scandir(path) as it:
            entries = list(it)
        for entry in entries:
            if entry.is_dir(follow_symlinks=False):
                raise IsADirectoryError(entry.path)
            os.unlink(entry.path)
        os.rmdir(path)
    except OSError:
        import shutil

        shutil.rmtree(path, ignore_errors=True)


def _memory_file():
    """(fd, path) of a file in memory for the spool's table (Linux: ``memfd_create``; its
    pages are neither written to disk nor lost with the child, this process holds it), or
    None: the table then goes to a file in the host's temporary folder."""
    if not hasattr(os, "memfd_create") or not os.path.isdir("/proc/self/fd"):
        return None
    try:
        fd = os.memfd_create("phri-cosim-spool")
    except OSError:
        return None
    return fd, f"/proc/self/fd/{fd}"


def _close_memory_file(table):
    if table is not None:
        with contextlib.suppress(OSError):
            os.close(table[0])


def _become_host(tmp, board, pipes, parent, table):
    global _board
    from . import spool  # numpy: not imported by the command line before it forks

    for r, _ in pipes:
        os.close(r)
    os.setpgid(0, 0)  # a terminal's Ctrl-C reaches the parent only, which passes it on
    _die_with_parent(parent)
    os.environ["TMPDIR"] = tmp  # the FMUs it extracts, and its children's
    if "tempfile" in sys.modules:  # else its first gettempdir() finds $TMPDIR
        sys.modules["tempfile"].tempdir = tmp
    spool.use(os.path.join(tmp, "rows.f64"), table and table[1])
    old = (sys.stdout, sys.stderr)
    sys.stdout, sys.stderr = (_text_pipe(w) for _, w in pipes)
    logging = sys.modules.get("logging")  # not imported: no handler yet (engine.lazylog)
    for handler in logging.getLogger().handlers if logging else ():  # the command line's
        if isinstance(handler, logging.StreamHandler) and handler.stream in old:  # log lines
            handler.setStream(sys.stderr if handler.stream is old[1] else sys.stdout)
    _board = board


def _text_pipe(fd):
    return io.TextIOWrapper(io.FileIO(fd, "w"), encoding="utf-8", errors="backslashreplace",
                            line_buffering=True, write_through=True)


def _die_with_parent(parent):
    """Linux: the host gets SIGKILL when the watching process dies (prctl)."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, _signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it died before the prctl
        os._exit(70)


def _watch(pid, watch, mask, fds, board, spool_at):
    signals = []

    def forward(signum, frame):
        signals.append(signum)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signum if len(signals) == 1 else _signal.SIGKILL)

    old = {s: _signal.signal(s, forward) for s in interrupts.SIGNALS}
    with contextlib.suppress(OSError):
        os.setpgid(pid, pid)
    _signal.pthread_sigmask(_signal.SIG_SETMASK, mask)
    deadline = None if watch.timeout is None else time.monotonic() + watch.timeout
    status = None
    try:
        status = _relay_until_exit(pid, fds, deadline)
        if status is None:  # past the deadline
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, _signal.SIGKILL)
            status = os.waitpid(pid, 0)[1]
            if os.waitstatus_to_exitcode(status) >= 0:  # it ended just then, by itself
                return os.waitstatus_to_exitcode(status)
            _fail(watch, board, spool_at, "timeout",
                  f"timeout: the run exceeded --run-timeout {watch.timeout:g} s; its run host "
                  "was killed", signum=_signal.SIGKILL)
    finally:
        for s, handler in old.items():
            _signal.signal(s, handler)
        for fd in fds:
            with contextlib.suppress(OSError):
                os.close(fd)
        if status is None:  # this process is failing: the host goes with it
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, _signal.SIGKILL)
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    if code >= 0:
        return code
    name = _signal_name(-code)
    if len(signals) > 1 or (signals and -code == signals[0]):
        first = _signal_name(signals[0])
        _fail(watch, board, spool_at, "interrupted",
              f"interrupted ({first}): the run host did not stop at the first signal and "
              "was killed", interrupted=signals[0], signum=-code)
    why = ("not by phri-cosim: the system's out-of-memory killer or another process"
           if -code == _signal.SIGKILL else "an FMU's native code failed")
    _fail(watch, board, spool_at, "crashed",
          f"crashed: the run host was killed by {name} ({why})", signum=-code)


def _signal_name(signum):
    try:
        return interrupts.signal_name(signum)
    except ValueError:
        return f"signal {signum}"


def _relay_until_exit(pid, fds, deadline):
    """Copy the host's output to this process's streams until it ends; its wait status,
    or None once past ``deadline`` (it still runs)."""
    streams = dict(zip(fds, ("stdout", "stderr"), strict=True))
    decoders = {fd: codecs.getincrementaldecoder("utf-8")("replace") for fd in fds}
    live = list(fds)
    while True:
        wait = POLL_S
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0:
                return None
            wait = min(wait, POLL_S)
        if live:
            ready = select.select(live, [], [], wait)[0]
            for fd in ready:
                data = os.read(fd, 1 << 16)
                if not data:
                    live.remove(fd)
                _emit(streams[fd], decoders[fd].decode(data, final=not data))
            if ready and live:
                continue
        if not live and deadline is None:  # its pipes closed: it ends now
            return os.waitpid(pid, 0)[1]
        got, status = os.waitpid(pid, os.WNOHANG)
        if got:
            _drain(live, streams, decoders)
            return status
        if not live:
            time.sleep(min(wait, 0.001))


def _drain(live, streams, decoders):
    """What the dead host's pipes still hold (a grandchild may keep them open)."""
    for fd in live:
        os.set_blocking(fd, False)
        with contextlib.suppress(OSError):
            while data := os.read(fd, 1 << 16):
                _emit(streams[fd], decoders[fd].decode(data))


def _emit(name, text):
    if not text:
        return
    stream = getattr(sys, name)
    with contextlib.suppress(Exception):  # a closed or broken stream loses the text only
        stream.write(text)
        stream.flush()


def _where(board, recorded):
    """Where the host was, from its note: (text 'in CALL of FMU ...', the call, the
    components, the time of the step it was in or None), or None when it noted no call."""
    got = _read_note(board)
    if not got or not got.get("call"):
        return None
    components = got.get("components") or ()
    fmus = " or ".join(f"{name!r} ({fmu})" for name, fmu in components)
    what = f"{got['call']} of FMU {fmus}" if fmus else got["call"]
    start, step = got.get("start"), got.get("step")
    if start is not None and step is not None and recorded:
        t = start + (recorded - 1) * step  # the master's t_k = t0 + k h
        return f"in the step from t = {t:.9g} s: {what}", got["call"], components, t
    return f"in {what}", got["call"], components, None


def _fail(watch, board, spool_at, kind, status, interrupted=None, signum=None):
    """Record the dead host's run in ``watch.out`` (run.json, FAILED, the partial rows with
    ``save_partial``), then raise its error (``kind``: crashed, timeout or interrupted;
    ``signum``: the signal that ended the host)."""
    from . import spool
    from .recording import PARTIAL_NAME

    recovered = spool.recover_csv(*spool_at)
    text, rows, recorded = recovered if recovered is not None else (None, 0, 0)
    found = _where(board, recorded)
    call, components, t = (None, (), None) if found is None else found[1:]
    status = f"{status} {found[0]}" if found is not None else f"{status}; FMUs: {watch.what}"
    component = components[0][0] if len(components) == 1 else None
    files = ["FAILED"]
    with contextlib.suppress(OSError, ConfigError), outdir.claim(watch.out, watch.verb,
                                                                 force=watch.force):
        for name in watch.stale:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(os.path.join(watch.out, name))
        with open(os.path.join(watch.out, "FAILED"), "w", encoding="utf-8") as fh:
            fh.write(status + "\n")
        if watch.save_partial and text is not None:
            _write_atomic(os.path.join(watch.out, PARTIAL_NAME), text)
            files.append(PARTIAL_NAME)
        record = {"status": status, "complete": False, "rows": rows,
                  "error": {"type": "Interrupted" if interrupted else "FMUError",
                            "message": status, "component": component, "call": call,
                            "time": t, "status": kind,
                            "signal": None if signum is None else _signal_name(signum)},
                  "files": [*files, "run.json"]}
        _write_atomic(os.path.join(watch.out, "run.json"),
                      json.dumps(record, indent=2) + "\n")
    if interrupted is not None:
        raise interrupts.Interrupted(interrupted)
    raise FMUError(status, component=component, call=call, time=t)


def _write_atomic(path, text):
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
