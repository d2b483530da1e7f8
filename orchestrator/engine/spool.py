"""Rows that outlive their process: a recording kept in a shared file mapping.

A process that may die in an FMU's native code (a segfault, or killed past
``--run-timeout``) records into a file mapping instead of its private memory: the
master writes each row in place and the row count after each step, and the rows live
in the page cache, not in the dead process, so the parent reads back every complete
row. Two users: a batch's run host (``orchestrator.study.batch.hosts``) and the forked
run host of ``run`` and ``simulate`` (``orchestrator.engine.watchdog``), which sets the
process's spool with :func:`use`; the master and the run's writers then record there
(:func:`recorder_factory`, :func:`stream_recorder`) and say how the rows are written out
(:func:`describe`).

Layout of ``PATH`` (or of the file :func:`use` names for the table: the run host's is a
memory file, ``memfd_create``, whose pages never go to disk): ``HEAD`` float64 slots (the
rows recorded so far, and the absolute row of the table's first row, which moves on in a
streamed recording), then the table (row-major, the recorder's storage order).
``PATH.json``: the columns, output order, units, rows of the whole run and of the table,
and for a streamed recording the CSV it writes the flushed rows to and the ``every`` it
keeps. ``PATH.out.json`` (:func:`describe`): the header and ``every`` of the rows as the
verb writes them.
"""

import contextlib
import ctypes
import json
import mmap
import os

from .recording import CHUNK_ROWS, Recorder, StreamRecorder, csv_header, csv_text

HEAD = 2  # float64 slots before the table: rows, base

_current = None  # this process's spool (a path), set by a run host
_table = None  # where its table is, when not at the path (a memory file's /proc path)


def use(path, table=None):
    """Record this process's runs into ``path`` (None: into memory, the default);
    ``table``: the file the table goes to instead (its metadata stays at ``path``)."""
    global _current, _table
    _current = None if path is None else os.fspath(path)
    _table = None if path is None or table is None else os.fspath(table)


def current():
    return _current


def recorder_factory(default=Recorder):
    """The master's recorder: a :class:`SpoolRecorder` when this process has a spool and
    no other recorder was asked for, else ``default``."""
    path = _current
    if path is None or default is not Recorder:
        return default
    table = _table
    return lambda *a, **k: SpoolRecorder(path, *a, table=table, **k)


def stream_recorder(columns, n_rows, units=None, order=None, *, sink, keep=(),
                    chunk=CHUNK_ROWS):
    """A :class:`~orchestrator.engine.recording.StreamRecorder`, its chunk in this
    process's spool when it has one."""
    if _current is None:
        return StreamRecorder(columns, n_rows, units=units, order=order, sink=sink,
                              keep=keep, chunk=chunk)
    return SpoolStreamRecorder(_current, columns, n_rows, units=units, order=order,
                               sink=sink, keep=keep, chunk=chunk, table=_table)


def describe(header, every=1):
    """The rows as the verb writes them: its column names (in the recorder's output
    order) and one row kept in ``every``; a no-op without a spool."""
    if _current is None:
        return
    with open(f"{_current}.out.json", "w", encoding="utf-8") as fh:
        json.dump({"header": [str(h) for h in header], "every": int(every)}, fh)


class _Spooled:
    """A recorder whose table, row count and base are in the file mapping ``path``."""

    path = None
    table_path = None  # the table's file, when not ``path``

    def _table(self, n_rows, n_columns):
        """The file mapping: ``HEAD`` doubles (rows, base), then the table (zeros)."""
        size = 8 * (HEAD + n_rows * n_columns)
        with open(self.table_path or self.path, "w+b") as fh:
            fh.truncate(size)
            self._mm = mmap.mmap(fh.fileno(), size)
        self._head = (ctypes.c_double * HEAD).from_buffer(self._mm)
        self.rows_slot = self._head  # the compiled step loop updates ``rows`` through it
        return (ctypes.c_double * max(1, n_rows * n_columns)).from_buffer(
            self._mm, 8 * HEAD) if n_rows * n_columns else (ctypes.c_double * 1)()

    @property
    def rows(self):
        return int(self._head[0])

    @rows.setter
    def rows(self, value):
        self._head[0] = value

    @property
    def base(self):
        return int(self._head[1])

    @base.setter
    def base(self, value):
        self._head[1] = value

    def _write_meta(self, n_rows, **more):
        meta = {"columns": self.columns, "order": self.order, "units": self.units,
                "n_rows": int(n_rows), "capacity": self.capacity, **more}
        with open(f"{self.path}.json", "w", encoding="utf-8") as fh:
            json.dump(meta, fh)

    @staticmethod
    def remove(path):
        for p in (path, f"{path}.json", f"{path}.out.json"):
            with contextlib.suppress(OSError):
                os.unlink(p)


class SpoolRecorder(_Spooled, Recorder):
    """The whole table in the file mapping ``path`` (see the module's docstring)."""

    def __init__(self, path, columns, n_rows, units=None, order=None, *, table=None):
        self.path, self.table_path = os.fspath(path), table
        super().__init__(columns, n_rows, units=units, order=order)
        self._write_meta(n_rows)

    @staticmethod
    def recover(path):
        """The rows a dead run left in ``path`` as a DataFrame (storage order as
        recorded, output order as asked), or None."""
        got = _read(path)
        if got is None or got[0].get("stream"):
            return None
        meta, block = got
        rec = Recorder(meta["columns"], 0, units=meta["units"], order=meta["order"])
        rec.data, rec.rows = block, len(block)
        return rec.frame()


class SpoolStreamRecorder(_Spooled, StreamRecorder):
    """A streamed recording whose current chunk is in the file mapping ``path``; the
    flushed chunks are in its sink's CSV (flushed to the file at each chunk)."""

    def __init__(self, path, columns, n_rows, units=None, order=None, *, sink, keep=(),
                 chunk=CHUNK_ROWS, table=None):
        self.path, self.table_path = os.fspath(path), table
        super().__init__(columns, n_rows, units=units, order=order, sink=sink, keep=keep,
                         chunk=chunk)
        self._write_meta(n_rows, stream=str(sink.path), every=int(sink.every))


def _read(path, table=None):
    """(meta, the table's recorded rows in storage order) of the spool ``path`` (its table
    in ``table`` when given), or None."""
    import numpy as np  # a dead run's rows: numpy only then

    try:
        with open(f"{path}.json", encoding="utf-8") as fh:
            meta = json.load(fh)
        width = len(meta["columns"])
        mm = np.memmap(table or path, dtype=np.float64, mode="r")
        rows, base = int(mm[0]), int(mm[1])
        n = rows - base
        if not (0 <= base <= rows <= meta["n_rows"] and n <= meta["capacity"]
                and mm.size >= HEAD + n * width):
            return None
        meta["rows"], meta["base"] = rows, base
        block = np.array(mm[HEAD:HEAD + n * width]).reshape(n, width)
        del mm
        return meta, block
    except (OSError, ValueError, KeyError, TypeError):
        return None


def recover_csv(path, table=None):
    """What a dead run left in the spool ``path`` as the verb would have written it:
    ``(CSV text, rows, rows recorded)`` (the rows after ``every``; the rows recorded:
    of every communication point, the master's count), or None when it holds nothing
    readable. A streamed recording's flushed rows are read from its CSV."""
    got = _read(path, table)
    if got is None:
        return None
    meta, block = got
    out = {}
    with contextlib.suppress(OSError, ValueError), open(f"{path}.out.json",
                                                        encoding="utf-8") as fh:
        out = json.load(fh)
    perm = [meta["columns"].index(c) for c in meta["order"]]
    block = block[:, perm]
    every = max(1, int(out.get("every", meta.get("every", 1))))
    base = meta["base"]
    first = (-base) % every  # the first row of the table kept: absolute rows k*every
    lines = []
    if meta.get("stream"):
        try:
            with open(meta["stream"], "rb") as fh:
                text = fh.read().decode("utf-8")
        except (OSError, UnicodeDecodeError):
            return None
        header, _, body = text.partition("\n")
        complete = body.split("\n")[:-1]  # what follows the last newline is cut off
        expected = -(-base // every)
        lines = complete[:expected]
        if len(lines) < expected:  # the flushed rows are not all there: keep those only
            block = block[:0]
        header = header + "\n" if header else csv_header(meta["order"])
    else:
        header = csv_header(out.get("header") or meta["order"])
    kept = block[first::every]
    rows = len(lines) + len(kept)
    body = "".join(line + "\n" for line in lines) + csv_text(kept)
    return header + body, rows, meta["rows"]
