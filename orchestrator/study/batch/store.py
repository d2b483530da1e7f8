"""``metrics.csv``: one whole-line write per run, fsynced in groups, repaired on start-up;
atomic file writes."""

import contextlib
import csv
import io
import math
import os
import signal
import threading
import time

from ...engine import interrupts
from ...engine.errors import ConfigError
from ..record import BASE_COLUMNS, TAIL_COLUMNS

# s between two fsyncs of metrics.csv: a row is written (and survives the process being
# killed) at once; only a power cut can lose the rows of the last interval, which a
# resume runs again. An fsync per row cost more than a native run (about 2 ms each).
SYNC_INTERVAL = 0.25


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _csv_line(values):
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _fsync_dir(path):
    fd = os.open(path or ".", os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _decoded(raw, path):
    """The text of metrics.csv; one that is not UTF-8 (our rows always are) was changed by
    something else and is refused untouched, naming the line."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{path!r} line {line} is not UTF-8 text (byte {exc.start}): the "
                          "file was changed by something other than phri-cosim; fix or remove "
                          "that line, or use another --out") from None


def atomic_write(path, data):
    """Write bytes or text to ``path`` via a fsynced temporary file and a rename."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # a full disk, a signal: no temporary file left behind
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(os.path.dirname(path))


class MetricStore:
    """``metrics.csv``: read what is there, repair it, then append one row per run, the
    rows fsynced together at most every ``sync_interval`` seconds and at :meth:`close`."""

    def __init__(self, path, parameter_columns=(), base_columns=BASE_COLUMNS,
                 sync_interval=SYNC_INTERVAL):
        self.path = path
        self.sync_interval = float(sync_interval)
        self._synced = -math.inf  # time.monotonic() of the last fsync (the first row: at once)
        self._unsynced = False
        self.parameter_columns = list(parameter_columns)
        self.base_columns = tuple(base_columns)  # the study's: ids, its metrics, status
        self.columns = None
        self.rows = {}  # run_id -> row dict, what the file holds
        self.repaired = []  # what open() fixed, for the log
        self._fd = None

    def open(self, drop=None):
        """Repair the file, drop the rows for which ``drop(row)`` is true, open for appending."""
        header, rows, rewrite = None, [], False
        if os.path.exists(self.path):
            with open(self.path, "rb") as fh:
                raw = fh.read()
            if raw and not raw.endswith(b"\n"):
                cut = raw.rfind(b"\n") + 1
                self.repaired.append(f"dropped a torn last line ({len(raw) - cut} bytes)")
                raw = raw[:cut]
                with open(self.path, "r+b") as fh:
                    fh.truncate(cut)
                    os.fsync(fh.fileno())
            lines = list(csv.reader(io.StringIO(_decoded(raw, self.path), newline="")))
            if lines:
                header = lines[0]
                for n, values in enumerate(lines[1:], start=2):
                    if len(values) != len(header):
                        self.repaired.append(f"dropped malformed line {n}")
                        rewrite = True
                        continue
                    rows.append(dict(zip(header, values, strict=True)))
        by_id = {}
        for row in rows:
            if row.get("run_id") in by_id:
                self.repaired.append(f"dropped a duplicate row of run {row['run_id']}")
                rewrite = True
            by_id[row.get("run_id")] = row
        if drop is not None:
            dropped = [rid for rid, row in by_id.items() if drop(row)]
            for rid in dropped:
                del by_id[rid]
            rewrite = rewrite or bool(dropped)
        columns = self._merge_columns(header)
        if header != columns:
            rewrite = True
        self.columns, self.rows = columns, by_id
        if rewrite or header is None:
            text = _csv_line(columns) + "".join(
                _csv_line([row.get(c, "") for c in columns]) for row in by_id.values())
            atomic_write(self.path, text)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        return self

    def _merge_columns(self, header):
        middle = []
        for c in (header or []) + self.parameter_columns:
            if c not in self.base_columns and c not in TAIL_COLUMNS and c not in middle:
                middle.append(c)
        return list(self.base_columns) + middle + list(TAIL_COLUMNS)

    def append(self, row):
        """Append one row: a single write of the whole line, an fsync when the last was
        ``sync_interval`` s ago or more, and count it; Ctrl-C and SIGTERM wait until all
        three are done, so the file and ``rows`` (what batch.json counts) always agree."""
        line = _csv_line([_fmt(row.get(c)) for c in self.columns]).encode("utf-8")
        with _interrupts_blocked():
            view = memoryview(line)
            while view:
                view = view[os.write(self._fd, view):]
            self._unsynced = True
            if time.monotonic() - self._synced >= self.sync_interval:
                self.sync()
            self.rows[row["run_id"]] = {c: _fmt(row.get(c)) for c in self.columns}

    def sync(self):
        """fsync the rows written since the last one."""
        if self._fd is not None and self._unsynced:
            os.fsync(self._fd)
            self._unsynced = False
        self._synced = time.monotonic()

    def close(self):
        if self._fd is not None:
            self.sync()
            os.close(self._fd)
            self._fd = None


@contextlib.contextmanager
def _sigint_ignored():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def _interrupts_blocked():
    """Ctrl-C and SIGTERM wait until the block is done, then act as they would have.

    Masking the signals in this thread is not enough: a signal sent to the process is
    delivered to any thread that does not mask it (a library's worker threads), and
    Python then runs the handler in the main thread at its next bytecode, in the middle
    of the block (``orchestrator.engine.interrupts``)."""
    try:
        with interrupts.deferred() as pending:
            yield
    finally:
        pending.deliver()


def load_metrics(out_dir):
    """``DIR/metrics.csv`` as a DataFrame (what ``report`` reads)."""
    import pandas as pd
    return pd.read_csv(os.path.join(out_dir, "metrics.csv"), dtype={"run_id": str})

