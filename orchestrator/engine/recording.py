"""Recording: the table of communication points, whole in memory or streamed to a CSV.

The master writes row k (time t_k, then the recorded variables) straight into
``Recorder.data``; ``rows`` counts the rows complete so far, so after a failed
run the table holds exactly what was recorded before the failure.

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

import csv
import importlib.util
import io
import json
from pathlib import Path

import numpy as np

CSV_NAME = "timeseries.csv"
PARQUET_NAME = "timeseries.parquet"
PARTIAL_NAME = "timeseries.partial.csv"  # a failed run's rows (``--save-partial``)
CHUNK_ROWS = 4096  # rows a StreamRecorder holds between flushes (the step loop's chunk)


def have_pyarrow():
    return importlib.util.find_spec("pyarrow") is not None


def csv_header(columns):
    """The header line, quoted as the csv module (and pandas) quote: only when needed."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(columns)
    return buf.getvalue()


def csv_text(block):
    """The rows of a 2-D float64 array as CSV lines: ``%.17g`` (shortest text that
    round-trips any double to the same bits), NaN as an empty field."""
    block = np.asarray(block, dtype=np.float64)
    if block.size == 0:
        return ""
    n_rows, n_cols = block.shape
    nan_rows = np.isnan(block).any(axis=1)
    line = ",".join(["%.17g"] * n_cols) + "\n"
    if not nan_rows.any():
        return (line * n_rows) % tuple(block.ravel().tolist())
    out = []
    for row, has_nan in zip(block.tolist(), nan_rows.tolist(), strict=True):
        if has_nan:
            out.append(",".join("" if v != v else format(v, ".17g") for v in row) + "\n")
        else:
            out.append(line % tuple(row))
    return "".join(out)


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
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_field(row.get(c)) for c in columns])


class Recorder:
    """Rows of recorded values; ``columns`` is the storage order, ``order`` the output order."""

    streaming = False

    def __init__(self, columns, n_rows, units=None, order=None):
        self.columns = list(columns)
        self.order = list(order) if order is not None else list(columns)
        if sorted(self.order) != sorted(self.columns):
            raise ValueError("recording order must be a permutation of the columns")
        self.data = self._table(int(n_rows), len(self.columns))
        self.rows = 0
        self.base = 0  # the absolute row index of data[0] (a StreamRecorder moves it)
        self.units = dict(units or {})

    def _table(self, n_rows, n_columns):
        """The table's storage (``orchestrator.engine.spool`` keeps it in a file mapping)."""
        return np.full((n_rows, n_columns), np.nan)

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
    idx = np.arange((-first) % every, n, every)
    if final_row is not None and first <= final_row < first + n and final_row % every:
        idx = np.append(idx, final_row - first)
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
        self.path = Path(path)
        self.columns = list(columns)
        self.every = int(every)
        self.final_row = final_row
        self.rows = 0  # rows written
        self._fh = open(self.path, "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._fh.write(csv_header(self.columns))
        self._fh.flush()

    def write(self, block, first):
        """``block``: rows ``first``, ``first + 1``, ... (output column order)."""
        if self.every > 1:
            block = block[kept(first, len(block), self.every, self.final_row)]
        self._fh.write(csv_text(block))
        self._fh.flush()  # in the file, not in this process: a crash after it keeps them
        self.rows += len(block)

    def close(self):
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
        self._keep = {c: [] for c in keep if c in self.columns}

    def flush(self):
        """Hand the rows recorded since the last flush to the sink; data[0] is then the
        next row to be recorded."""
        n = self.rows - self.base
        if n <= 0:
            return
        block = self.data[:n]
        for name, parts in self._keep.items():
            parts.append(block[:, self.columns.index(name)].copy())
        self.sink.write(block[:, self._perm], self.base)
        self.base = self.rows

    def column(self, name):
        parts = self._keep.get(name)
        if parts is None:
            raise KeyError(f"{name!r} is not kept in memory by this recorder")
        return np.concatenate(parts) if parts else np.empty(0)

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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / CSV_NAME, [str(c) for c in df.columns], df.to_numpy(dtype=np.float64))
    files = [CSV_NAME]
    if parquet:
        write_parquet(df, out / PARQUET_NAME)
        files.append(PARQUET_NAME)
    return files


def read_timeseries(path):
    """A timeseries.csv or timeseries.parquet back as a DataFrame (pandas reads the CSV
    numbers back to the same bits)."""
    import pandas as pd

    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    return pd.read_csv(path)
