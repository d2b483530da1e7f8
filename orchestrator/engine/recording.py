"""Recording: the table of communication points, whole in memory or streamed to a CSV.

The master writes row k (time t_k, then the recorded variables) straight into
``Recorder.buf``, a flat ctypes array of doubles, ``width`` to a row (row-major);
``rows`` counts the rows complete so far, so after a failed run the table holds exactly
what was recorded before the failure. ``Recorder.data`` is the same memory as a 2-D
numpy array, for the readers of a whole table (numpy is imported then, not before: a
streamed run of co-simulation FMUs imports no numpy).

Two recorders:

- :class:`Recorder` preallocates the whole table (``n_steps`` + 1 rows, a last, shorter
  step to the stop time included in ``n_steps``: n whole steps then n + 2 rows); the API's
  ``RunResult.timeseries`` and a batch run host read it.
- :class:`StreamRecorder` holds one chunk of rows (``CHUNK_ROWS``): the master
  calls :meth:`StreamRecorder.flush` after each chunk of steps and the rows go to a
  :class:`CsvStream` as they are made, so the memory of a run does not grow with its
  duration except for the columns it is asked to ``keep`` (the metrics' inputs:
  8 bytes per kept column and row).

Files: ``timeseries.csv`` (a ``time`` column, then ``COMPONENT.VARIABLE``
columns), written by :func:`csv_text` with ``%.17g``, which round-trips every
double (``float(text) == value`` bit for bit), NaN as an empty field: the text
pandas' ``to_csv(float_format="%.17g")`` writes, without pandas
(tests/test_recording.py compares the bytes). ``timeseries.parquet`` only when
asked for (``parquet=True``; it needs pandas and pyarrow), units in the schema's
field metadata. Units go to run.json and to ``DataFrame.attrs["units"]``; the CSV
itself stays a plain table so every CSV reader has the same layout.
"""

import ctypes
import json
import math
import os
import sys
from array import array

from . import steploop

CSV_NAME = "timeseries.csv"
PARQUET_NAME = "timeseries.parquet"
PARTIAL_NAME = "timeseries.partial.csv"  # a failed run's rows (``--save-partial``)
CHUNK_ROWS = steploop.CHUNK  # rows a StreamRecorder holds between flushes: a loop's chunk


def have_pyarrow():
    import importlib.util  # for Parquet only, which a plain run does not ask for

    return importlib.util.find_spec("pyarrow") is not None


def csv_line(fields):
    """One row of strings as ``csv.writer(fh, lineterminator="\\n").writerow`` writes it
    (the csv module's default dialect, which pandas uses too), without importing csv: a
    field is quoted only when it holds a comma, a double quote (doubled) or a newline, and
    a row of one empty field is ``""``, so that it is no empty line."""
    if len(fields) == 1 and fields[0] == "":
        return '""\n'
    return ",".join(map(_csv_field, fields)) + "\n"


def _csv_field(text):
    if "," in text or '"' in text or "\n" in text:
        return '"' + text.replace('"', '""') + '"'
    return text


def csv_header(columns):
    """The header line, quoted as the csv module (and pandas) quote: only when needed."""
    return csv_line(list(columns))


class Rows:
    """Rows of floats without numpy: ``flat`` (a list, row-major), ``width`` to a row."""

    __slots__ = ("flat", "width")

    def __init__(self, flat, width):
        self.flat, self.width = flat, int(width)

    def __len__(self):
        return len(self.flat) // self.width if self.width else 0

    def take(self, rows):
        """The rows at the positions ``rows``, in that order."""
        w, flat = self.width, self.flat
        return Rows([v for i in rows for v in flat[i * w:(i + 1) * w]], w)


def csv_text(block):
    """The rows of a 2-D float64 array (or :class:`Rows`) as CSV lines: ``%.17g``
    (shortest text that round-trips any double to the same bits), NaN as an empty
    field."""
    if isinstance(block, Rows):
        flat, n_cols = block.flat, block.width
    else:
        import numpy as np

        block = np.asarray(block, dtype=np.float64)
        if block.size == 0:
            return ""
        flat, n_cols = block.ravel().tolist(), block.shape[1]
    n_rows = len(flat) // n_cols if n_cols else 0
    if n_rows == 0:
        return ""
    line = ",".join(["%.17g"] * n_cols) + "\n"
    total = sum(flat)  # NaN when a value is NaN (or when infinities cancel): then row by row
    if total == total:
        return (line * n_rows) % tuple(flat)
    out = []
    for r in range(n_rows):
        row = flat[r * n_cols:(r + 1) * n_cols]
        if any(v != v for v in row):
            out.append(",".join("" if v != v else format(v, ".17g") for v in row) + "\n")
        else:
            out.append(line % tuple(row))
    return "".join(out)


def csv_rows(buf, width, perm, rows):
    """The rows ``rows`` (storage row indices, in that order) of the ctypes double table
    ``buf`` (``width`` doubles to a row), columns in the storage order ``perm``, as the
    UTF-8 bytes of :func:`csv_text`: formatted in C by the compiled step loop's library
    (``steploop.c``, ``phri_csv_rows``) when it is available, else by :func:`csv_text`."""
    if len(rows) == 0 or width == 0:
        return b""
    formatted = _c_csv_rows(buf, width, perm, rows)
    if formatted is not None:
        out, size = formatted
        return out[:size]
    table = memoryview(buf).cast("B").cast("d")
    flat = [table[r * width + j] for r in rows for j in perm]
    return csv_text(Rows(flat, width)).encode()


def _c_csv_rows(buf, width, perm, rows, out=None):
    """(an anonymous memory map, the bytes ``phri_csv_rows`` wrote at its start) for
    :func:`csv_rows`, or None without the compiled library; ``out``: the memory map to
    write into (room for ``len(rows)`` rows of the longest fields), else a new one. A
    memory map: its pages are zero until written, so the room for the longest fields
    costs no page that is not written (a zeroed buffer of that room took longer than the
    formatting), and its bytes go to a file without a copy (``CsvStream.write_table``)."""
    import mmap

    fn = steploop.csv_function()
    if fn is None:
        return None
    n = len(rows)
    if out is None:
        out = mmap.mmap(-1, n * (width * CSV_FIELD_MAX + 1))
    perm_q = array("q", perm)
    rows_q = rows if isinstance(rows, array) and rows.typecode == "q" else array("q", rows)
    size = fn(ctypes.addressof(buf), width, perm_q.buffer_info()[0], rows_q.buffer_info()[0],
              n, ctypes.addressof(ctypes.c_char.from_buffer(out)), len(out))
    if size < 0:  # cannot happen with the room above: a bug
        raise RuntimeError("phri_csv_rows: the output buffer is too small")
    return out, size


CSV_FIELD_MAX = 32  # bytes one field takes at most in phri_csv_rows (steploop.c's constant)
CSV_BLOCK_ROWS = 256  # rows a stream formats at once (CsvStream.write_table)


def nan_buffer(n):
    """A ctypes array of ``n`` doubles (at least one), every one NaN."""
    buf = (ctypes.c_double * max(1, int(n)))()
    if "numpy" in sys.modules:  # imported already: its fill is the fastest
        import numpy as np

        np.frombuffer(buf, dtype=np.float64).fill(np.nan)
        return buf
    buf[0] = math.nan
    addr, done, total = ctypes.addressof(buf), 1, len(buf)
    while done < total:  # doubling copies: no temporary of the table's size
        k = min(done, total - done)
        ctypes.memmove(addr + 8 * done, addr, 8 * k)
        done += k
    return buf


def first_nonfinite(recorder, lo, hi, columns, scan=None):
    """{column index: the first of the storage rows ``lo`` to ``hi`` (counted from
    ``lo``) whose value is NaN or infinite, or None} for the storage ``columns`` of
    ``recorder``'s table. By the compiled ``phri_first_nonfinite`` (``steploop.c``) where
    it is built, else with numpy when it is imported already, else by the sum of each
    column (finite when every value is) and a look at the others. ``scan``: that compiled
    function, when the caller has it already."""
    w = recorder.width
    if not columns or hi <= lo:
        return {j: None for j in columns}
    buf = recorder.buf
    if (isinstance(buf, ctypes.Array) and buf._type_ is ctypes.c_double
            and len(buf) >= hi * w and all(0 <= j < w for j in columns)):
        if scan is None:
            from .steploop import nonfinite_function

            scan = nonfinite_function()  # compiled: one pass over the rows, no temporaries
        if scan is not None:
            n = len(columns)
            cols, first = (ctypes.c_int64 * n)(*columns), (ctypes.c_int64 * n)()
            scan(ctypes.addressof(buf), w, lo, hi, ctypes.addressof(cols), n,
                 ctypes.addressof(first))
            return {j: None if r < 0 else r for j, r in zip(columns, first, strict=True)}
    if "numpy" in sys.modules:
        import numpy as np

        flat = np.frombuffer(recorder.buf, dtype=np.float64)[lo * w:hi * w]
        with np.errstate(over="ignore", invalid="ignore"):  # inf, NaN: looked at below
            total = np.add.reduce(flat)
        if math.isfinite(total):  # every value finite, the usual case: one pass
            return dict.fromkeys(columns)
        block = flat.reshape(-1, w)
        bad = ~np.isfinite(block[:, columns])
        return {j: int(np.argmax(bad[:, k])) if bad[:, k].any() else None
                for k, j in enumerate(columns)}
    rows = memoryview(recorder.buf).cast("B").cast("d")[lo * w:hi * w]
    out = {}
    for j in columns:
        column = rows[j::w]
        out[j] = None if math.isfinite(sum(column)) else next(
            (r for r, v in enumerate(column) if not math.isfinite(v)), None)
    return out


def flat_rows(buf, n_doubles):
    """The first ``n_doubles`` of the ctypes double array ``buf`` as a list of floats."""
    return memoryview(buf).cast("B").cast("d")[:n_doubles].tolist()


def write_csv(path, columns, block):
    """Write a whole table (a 2-D array, columns in ``columns`` order) as CSV."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(csv_header(columns))
        fh.write(csv_text(block))


def _field(value):
    """One field of a record line, as pandas' ``to_csv`` writes it (floats by ``repr``,
    NaN and None empty)."""
    if value is None or (isinstance(value, float) and value != value):
        return ""
    if isinstance(value, float):
        return repr(float(value))
    return str(value)


def write_csv_records(path, rows):
    """Write dicts (the keys of the first are the columns) as a CSV table, the text pandas'
    ``DataFrame(rows).to_csv(index=False)`` writes for rows of the same keys."""
    columns = list(rows[0]) if rows else []
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(csv_line(columns))
        for row in rows:
            fh.write(csv_line([_field(row.get(c)) for c in columns]))


class Recorder:
    """Rows of recorded values; ``columns`` is the storage order, ``order`` the output order."""

    streaming = False
    _data = None

    def __init__(self, columns, n_rows, units=None, order=None):
        self.columns = list(columns)
        self.order = list(order) if order is not None else list(columns)
        if sorted(self.order) != sorted(self.columns):
            raise ValueError("recording order must be a permutation of the columns")
        self.width = len(self.columns)
        self.capacity = int(n_rows)  # rows the storage holds
        self.buf = self._table(self.capacity, self.width)
        self.rows = 0
        self.base = 0  # the absolute row index of data[0] (a StreamRecorder moves it)
        self.units = dict(units or {})

    def _table(self, n_rows, n_columns):
        """The table's storage, a flat ctypes double array of ``n_rows`` x ``n_columns``,
        NaN (``orchestrator.engine.spool`` keeps it in a file mapping)."""
        return nan_buffer(n_rows * n_columns)

    @property
    def data(self):
        """The table as a 2-D float64 numpy array (the storage itself, not a copy)."""
        if self._data is None:
            import numpy as np

            flat = np.frombuffer(self.buf, dtype=np.float64)
            self._data = flat[:self.capacity * self.width].reshape(self.capacity, self.width)
        return self._data

    @data.setter
    def data(self, table):  # a recovered table (``spool.SpoolRecorder.recover``)
        self._data = table

    def permutation(self):
        """Storage column index of each output column."""
        return [self.columns.index(c) for c in self.order]

    def table(self):
        """The rows recorded so far, columns in output order (a float64 array)."""
        block = self.data[: self.rows]
        perm = self.permutation()
        return block if perm == list(range(len(perm))) else block[:, perm]

    def column(self, name):
        """One column of the rows recorded so far (a view)."""
        return self.data[: self.rows, self.columns.index(name)]

    def frame(self):
        """The rows recorded so far as a DataFrame (columns in output order)."""
        import pandas as pd

        df = pd.DataFrame(self.data[: self.rows], columns=self.columns)
        if self.order != self.columns:
            df = df[self.order]
        df.attrs["units"] = {c: self.units.get(c, "") for c in self.order}
        return df


def kept(first, n, every, final_row=None):
    """The positions in a block of ``n`` rows (absolute rows ``first``, ``first + 1``, ...)
    that ``--output-interval`` keeps: the rows ``i`` with ``i % every == 0``, and the row
    ``final_row`` (the row at the stop time after a last, shorter step, which lies off the
    interval's grid; None: none)."""
    idx = array("q", range((-first) % every, n, every))
    if final_row is not None and first <= final_row < first + n and final_row % every:
        idx.append(final_row - first)
    return idx


def every_row(df, every, final_row=None):
    """The rows of ``df`` (from row 0 of a run) that ``--output-interval`` keeps (``kept``);
    the units kept."""
    if every <= 1:
        return df
    units = df.attrs.get("units", {})
    df = df.iloc[kept(0, len(df), every, final_row)].reset_index(drop=True)
    df.attrs["units"] = units
    return df


class CsvStream:
    """A timeseries CSV written as rows come: the header at once, then each block; keeps
    only the absolute rows ``i`` with ``i % every == 0`` (``--output-interval``), and the
    row ``final_row`` at the stop time after a last, shorter step (``kept``)."""

    def __init__(self, path, columns, every=1, final_row=None):
        self.path = os.fspath(path)
        self.columns = list(columns)
        self.every = int(every)
        self.final_row = final_row
        self.rows = 0  # rows written
        self._room = None  # the C formatter's buffer (write_table)
        self._fh = open(self.path, "wb")  # noqa: SIM115
        self._fh.write(csv_header(self.columns).encode())
        self._fh.flush()

    def write(self, block, first):
        """``block``: rows ``first``, ``first + 1``, ... (output column order; a 2-D
        array or :class:`Rows`)."""
        if self.every > 1:
            idx = kept(first, len(block), self.every, self.final_row)
            block = block.take(idx) if isinstance(block, Rows) else block[idx]
        self._write(csv_text(block).encode(), len(block))

    def write_table(self, buf, n, width, perm, first):
        """The first ``n`` rows of the ctypes table ``buf`` (``width`` doubles to a row,
        the storage order; ``perm``: the storage column of each output column), absolute
        rows ``first``, ``first + 1``, ...: the bytes :meth:`write` writes for them. In C,
        ``CSV_BLOCK_ROWS`` rows at a time into one buffer kept for the stream (the same
        few pages written over, whatever the chunk's length)."""
        idx = kept(first, n, self.every, self.final_row) if self.every > 1 \
            else array("q", range(n))
        if not len(idx) or not width or steploop.csv_function() is None:
            self._write(csv_rows(buf, width, perm, idx), len(idx))
            return
        room = CSV_BLOCK_ROWS * (width * CSV_FIELD_MAX + 1)
        if self._room is None or len(self._room) < room:
            import mmap

            self._release_room()
            self._room = mmap.mmap(-1, room)
        with memoryview(self._room) as view:
            for lo in range(0, len(idx), CSV_BLOCK_ROWS):
                _, size = _c_csv_rows(buf, width, perm, idx[lo:lo + CSV_BLOCK_ROWS],
                                      self._room)
                self._fh.write(view[:size])
        self._write(b"", len(idx))

    def _release_room(self):
        if self._room is not None:
            self._room.close()
            self._room = None

    def _write(self, data, n_rows):
        self._fh.write(data)
        self._fh.flush()  # in the file, not in this process: a crash after it keeps them
        self.rows += n_rows

    def close(self):
        self._release_room()
        if not self._fh.closed:
            self._fh.close()


class StreamRecorder(Recorder):
    """A recorder of one chunk of rows, handed to ``sink`` (a :class:`CsvStream`) at each
    :meth:`flush`; the columns ``keep`` stay in memory whole (:meth:`column`)."""

    streaming = True

    def __init__(self, columns, n_rows, units=None, order=None, *, sink, keep=(),
                 chunk=CHUNK_ROWS):
        super().__init__(columns, min(int(n_rows), int(chunk) + 1), units=units, order=order)
        self.n_rows = int(n_rows)
        self.sink = sink
        self._perm = self.permutation()
        self._keep = {c: array("d") for c in keep if c in self.columns}

    def flush(self):
        """Hand the rows recorded since the last flush to the sink; row 0 of the storage
        is then the next row to be recorded."""
        n = self.rows - self.base
        if n <= 0:
            return
        w = self.width
        table = memoryview(self.buf).cast("B").cast("d")[:n * w]
        for name, parts in self._keep.items():
            parts.frombytes(table[self.columns.index(name)::w].tobytes())
        write_table = getattr(self.sink, "write_table", None)
        if write_table is not None:
            write_table(self.buf, n, w, self._perm, self.base)
        else:  # a sink of Rows
            flat = table.tolist()
            perm = self._perm
            if perm != list(range(w)):
                flat = [flat[r + j] for r in range(0, n * w, w) for j in perm]
            self.sink.write(Rows(flat, w), self.base)
        self.base = self.rows

    def column(self, name):
        """A kept column, every row recorded so far (an ``array('d')``, which numpy reads
        as a float64 array)."""
        parts = self._keep.get(name)
        if parts is None:
            raise KeyError(f"{name!r} is not kept in memory by this recorder")
        return array("d", parts)

    def table(self):
        raise RuntimeError("a streamed recording is in its file, not in memory")

    def frame(self):
        raise RuntimeError("a streamed recording is in its file, not in memory: read the CSV")


def units_of(df):
    return dict(df.attrs.get("units", {}))


def write_parquet(df, path):
    """``df`` as Parquet, the units in the schema's field metadata (pandas and pyarrow)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    units = units_of(df)
    table = pa.Table.from_pandas(df, preserve_index=False)
    fields = [f.with_metadata({"unit": units.get(f.name, "")}) for f in table.schema]
    schema = pa.schema(fields, metadata={b"phri-cosim": json.dumps({"units": units}).encode()})
    pq.write_table(table.cast(schema), path)


def write_timeseries(df, out_dir, parquet=False):
    """Write ``df`` as CSV (and as Parquet with ``parquet``); returns the file names."""
    os.makedirs(out_dir, exist_ok=True)
    write_csv(os.path.join(out_dir, CSV_NAME), [str(c) for c in df.columns],
              df.to_numpy(dtype=float))
    files = [CSV_NAME]
    if parquet:
        write_parquet(df, os.path.join(out_dir, PARQUET_NAME))
        files.append(PARQUET_NAME)
    return files


def read_timeseries(path):
    """A timeseries.csv or timeseries.parquet back as a DataFrame (pandas reads the CSV
    numbers back to the same bits)."""
    import pandas as pd

    if os.path.splitext(os.fspath(path))[1] == ".parquet":
        return pd.read_parquet(path)
    return pd.read_csv(path)
