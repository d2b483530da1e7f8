"""The CSV formatter in C (``steploop.c``, ``phri_csv_rows``) writes the bytes of the Python
one (``recording.csv_text``, ``%.17g``, NaN empty), for every kind of double, in any row
order and column permutation, whatever the process's locale."""

import ctypes
import locale
import math
import os
import random
import shutil
import struct
import subprocess

import pytest
from tools import MISSING_TOOL

from orchestrator.engine import recording, steploop


def _c_formatter():
    fn = steploop.csv_function()
    if fn is None:
        pytest.skip(f"no compiled step loop here: {steploop.run_function()[1]}")
    return fn


def _doubles(n, seed):
    """Random bit patterns (every exponent, subnormals, NaNs with payloads and signs) and
    the values where formatting goes wrong first."""
    rng = random.Random(seed)
    special = [0.0, -0.0, math.inf, -math.inf, math.nan, -math.nan, 5e-324, -5e-324,
               2.2250738585072014e-308, 1.7976931348623157e308, 0.1, 1 / 3, 1e16, 1e17,
               123456789012345678.0, 1e-5, 1e-4, 9.999999999999999e-5, 0.0001, 1e15, 1e16 - 1,
               # 18 significant digits ending in 5: "%.17g" rounds a tie (half to even)
               1 + 2**-17, 1 + 3 * 2**-17, 2**-17, 3 * 2**-18, 100000000000000005.0 * 2**-10,
               2.0**63, -(2.0**63), 2.0**53 + 2, 0.5, 1.5, 2.5, 1e22, 1e23]
    values = special * 3
    for _ in range(n):
        values.append(struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0])
        values.append(rng.uniform(-1e3, 1e3))
        values.append(rng.choice([1, -1]) * 10.0 ** rng.uniform(-320, 308))
        # few significant bits: exact decimal expansions, ties at the 17th digit among them
        values.append(rng.getrandbits(rng.randint(1, 53)) * 2.0 ** rng.randint(-70, 70))
    rng.shuffle(values)
    return values


def _table(values, width):
    rows = len(values) // width
    buf = (ctypes.c_double * (rows * width))(*values[:rows * width])
    return buf, rows


def _python_bytes(buf, width, perm, rows):
    table = memoryview(buf).cast("B").cast("d")
    flat = [table[r * width + j] for r in rows for j in perm]
    return recording.csv_text(recording.Rows(flat, width)).encode()


@pytest.mark.parametrize("width", [1, 3, 16])
def test_the_c_formatter_writes_the_python_formatters_bytes(width):
    fn = _c_formatter()
    assert fn is not None
    buf, n = _table(_doubles(6000, seed=width), width)
    rng = random.Random(width)
    perm = list(range(width))
    rng.shuffle(perm)
    rows = [r for r in range(n) if rng.random() < 0.8]
    rng.shuffle(rows)  # any order, repeats allowed
    rows += rows[:7]
    c_bytes = recording.csv_rows(buf, width, perm, rows)
    assert c_bytes == _python_bytes(buf, width, perm, rows)
    assert c_bytes.count(b"\n") == len(rows)
    # a NaN is an empty field, never "nan" or "-nan"
    assert b"nan" not in c_bytes and b",," in c_bytes or width == 1


def test_ties_round_half_to_even_as_python_does():
    _c_formatter()
    values = [1 + 2**-17, 1 + 3 * 2**-17]  # 1.00000762939453125, 1.00002288818359375
    buf, n = _table(values, 1)
    text = recording.csv_rows(buf, 1, [0], range(n)).decode()
    expected = "".join(format(v, ".17g") + "\n" for v in values)  # what Python writes
    assert text == expected == "1.0000076293945312\n1.0000228881835938\n"


def _decimal_comma_locale(tmp_path, monkeypatch):
    """The name of a locale with a decimal comma: the system's, or else de_DE.UTF-8 built
    with glibc's localedef into ``tmp_path`` (found through LOCPATH), so that the test does
    not depend on the locales a machine happens to have generated."""
    for name in ("de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8", "fr_FR.utf8"):
        try:
            locale.setlocale(locale.LC_NUMERIC, name)
            return name
        except locale.Error:
            continue
    localedef = shutil.which("localedef")
    if localedef is None or not os.path.isfile("/usr/share/i18n/locales/de_DE"):
        pytest.skip(f"{MISSING_TOOL}localedef and the de_DE locale source (Debian package "
                    "locales): no locale with a decimal comma to test under")
    built = subprocess.run([localedef, "-i", "de_DE", "-f", "UTF-8",
                            str(tmp_path / "de_DE.UTF-8")], capture_output=True, text=True)
    if built.returncode not in (0, 1):  # 1: built, with warnings
        pytest.skip(f"localedef could not build de_DE.UTF-8: {built.stderr.strip()}")
    monkeypatch.setenv("LOCPATH", str(tmp_path))
    return "de_DE.UTF-8"


def test_the_c_formatter_ignores_the_process_locale(tmp_path, monkeypatch):
    """A locale with a decimal comma set as the process's numeric locale, as an FMU's code
    might: the fields keep their decimal point."""
    _c_formatter()
    previous = locale.setlocale(locale.LC_NUMERIC)
    try:
        locale.setlocale(locale.LC_NUMERIC, _decimal_comma_locale(tmp_path, monkeypatch))
        assert locale.localeconv()["decimal_point"] == ","
        # the last two are outside the integer path's range: snprintf formats them
        values = [0.5, -1.25e-7, 1.5e-300, -3.25e300]
        buf, n = _table(values, 4)
        expected = ",".join(format(v, ".17g") for v in values) + "\n"  # what Python writes
        assert "." in expected and recording.csv_rows(buf, 4, range(4), range(n)) == \
            expected.encode()
    finally:
        locale.setlocale(locale.LC_NUMERIC, previous)


def test_without_the_compiled_library_the_python_formatter_writes(monkeypatch):
    monkeypatch.setenv(steploop.ENV, "python")
    assert steploop.csv_function() is None
    buf, n = _table([1.0, math.nan, 0.1, -0.0], 2)
    assert recording.csv_rows(buf, 2, [1, 0], range(n)) == b",1\n-0,0.10000000000000001\n"


def test_a_stream_writes_the_kept_rows_in_output_order(tmp_path):
    """``CsvStream.write_table`` (a chunk of a streamed recording: the decimation, the row
    at the stop time, the column permutation) against ``CsvStream.write`` of the same rows."""
    values = _doubles(400, seed=9)
    width = 4
    buf, n = _table(values, width)
    perm = [2, 0, 3, 1]
    final = next(r for r in (n + 38, n + 37) if r % 3)  # off the interval's grid
    a = recording.CsvStream(tmp_path / "a.csv", ["t", "x", "y", "z"], every=3, final_row=final)
    b = recording.CsvStream(tmp_path / "b.csv", ["t", "x", "y", "z"], every=3, final_row=final)
    table = memoryview(buf).cast("B").cast("d")
    half = n // 2
    for first, count in ((0, half), (half, n - half)):
        chunk = (ctypes.c_double * (count * width))(*table[first * width:(first + count) * width])
        a.write_table(chunk, count, width, perm, first + 40)
        flat = [chunk[r * width + j] for r in range(count) for j in perm]
        b.write(recording.Rows(flat, width), first + 40)
    a.close()
    b.close()
    assert a.rows == b.rows == len(range(40 + (-40) % 3, n + 40, 3)) + 1
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_stream_of_every_row_writes_the_formatters_bytes(tmp_path):
    """``CsvStream.write_table`` of every row (the C formatter's output written from its
    memory map, a block of rows at a time) appends exactly ``csv_rows``' bytes of each
    chunk after the header."""
    values = _doubles(300, seed=11)
    width = 3
    buf, n = _table(values, width)
    assert n - 7 > recording.CSV_BLOCK_ROWS  # the second chunk takes more than one block
    perm = [1, 2, 0]
    s = recording.CsvStream(tmp_path / "s.csv", ["a", "b", "c"])
    table = memoryview(buf).cast("B").cast("d")
    expected = b"a,b,c\n"
    for first, count in ((0, 7), (7, n - 7)):
        chunk = (ctypes.c_double * (count * width))(*table[first * width:(first + count) * width])
        s.write_table(chunk, count, width, perm, first)
        expected += _python_bytes(chunk, width, perm, range(count))
    s.close()
    assert s.rows == n
    assert (tmp_path / "s.csv").read_bytes() == expected
