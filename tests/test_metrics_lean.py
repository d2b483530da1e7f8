"""The metrics without numpy are numpy's to the last bit: ``pairwise_sum`` against
``numpy.sum`` on random arrays of every length class, and ``metrics_on_lists`` against
the array formulation ``metrics_on_arrays`` (``numpy.trapezoid``, ``numpy.sum`` and the
array helpers) on random and awkward time series; ``compute_metrics`` picks one by
whether numpy is imported."""

import struct

import numpy as np
import pytest
from tools import needs_compiler

from orchestrator.study import metrics
from orchestrator.study.metrics import (
    METRIC_COLUMNS,
    compute_metrics,
    metrics_on_arrays,
    metrics_on_lists,
    pairwise_sum,
)


def _bits(x):
    return struct.pack("<d", x)


def test_pairwise_sum_is_numpys_sum_bit_for_bit():
    rng = np.random.default_rng(7)
    lengths = [*range(0, 300), 1000, 1023, 1024, 1025, 8191, 8192, 8193, 30001, 100003]
    for n in lengths:
        for scale in (1.0, 1e-3):
            a = rng.standard_normal(n) * scale * 10.0 ** rng.integers(-8, 9, n)
            assert _bits(pairwise_sum(a.tolist())) == _bits(float(np.sum(a))), n
    # where the order of the additions shows: cancellation, signed zeros, specials
    for a in ([1e16, 1.0, -1e16] * 50, [-0.0] * 9, [-0.0] * 3, [0.1] * 129,
              [1e308, 1e308, -1e308] * 3, [np.inf, -np.inf, 1.0] * 4, [np.nan] + [1.0] * 20):
        with np.errstate(over="ignore", invalid="ignore"):  # the overflow and inf - inf
            expected = float(np.sum(np.array(a)))
        assert _bits(pairwise_sum(list(a))) == _bits(expected), a[:3]
    # the test can fail: a plain left-to-right sum differs from numpy's on these
    a = (rng.standard_normal(5000) * 1e3).tolist()
    assert any(_bits(sum(a[:n])) != _bits(float(np.sum(np.array(a[:n]))))
               for n in range(200, 5000, 97))


@pytest.mark.parametrize("n", [2, 3, 7, 8, 9, 130, 1201, 4097, 30001])
def test_compute_metrics_is_the_array_formulation_bit_for_bit(n):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 0.01 + 0.5
    cols = [np.cumsum(rng.standard_normal(n)) * 0.01 for _ in range(3)]
    F_h = rng.standard_normal(n) * 5.0
    F_r = rng.standard_normal(n) * 5.0
    F_h[::7] = 0.0  # zero forces, sign changes of v inside steps, opposing partners
    F_r[::11] = -0.0
    cols[2][::5] = 0.0
    args = (t, *cols, F_h, F_r)
    ours, theirs = metrics_on_lists(*args), metrics_on_arrays(*args)
    assert list(ours) == list(METRIC_COLUMNS)
    for name in METRIC_COLUMNS:
        assert _bits(ours[name]) == _bits(theirs[name]), (name, ours[name], theirs[name])
    # lists and array inputs give the same
    assert metrics_on_lists(*(a.tolist() for a in args)) == ours


def test_compute_metrics_keeps_specials_and_refusals():
    t = [0.0, 0.01, 0.02, 0.03]
    nan = float("nan")
    args = (t, [0.0, nan, 0.1, 0.2], [0.0, 0.1, 0.2, 0.3], [0.0, 1.0, -1.0, float("inf")],
            [1.0, -2.0, 3.0, 0.0], [0.0, 2.0, -3.0, 4.0])
    ours, theirs = metrics_on_lists(*args), metrics_on_arrays(*args)
    for name in METRIC_COLUMNS:
        assert _bits(ours[name]) == _bits(theirs[name]), name
    for f in (metrics_on_lists, metrics_on_arrays):
        with pytest.raises(ValueError, match="at least two"):
            f([0.0], [0.0], [0.0], [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="one length"):
        metrics_on_lists(t, t, t, t, t, t[:3])


def test_compute_metrics_uses_the_lists_when_numpy_is_not_imported(monkeypatch):
    args = ([0.0, 0.01, 0.02], [0.0, 0.1, 0.2], [0.0, 0.2, 0.1], [0.0, 1.0, -1.0],
            [1.0, -2.0, 3.0], [0.5, 2.0, -3.0])
    used = []
    monkeypatch.setattr(metrics, "metrics_on_lists", lambda *a: used.append("lists") or 1)
    monkeypatch.setattr(metrics, "metrics_on_arrays", lambda *a: used.append("arrays") or 2)
    monkeypatch.setattr(metrics, "c_sums_function", lambda: None)  # metrics.c not built
    assert compute_metrics(*args) == 2
    monkeypatch.delitem(__import__("sys").modules, "numpy")
    assert compute_metrics(*args) == 1
    assert used == ["arrays", "lists"]


@needs_compiler
def test_compute_metrics_uses_c_when_numpy_is_not_imported_and_it_is_built(monkeypatch):
    args = ([0.0, 0.01, 0.02], [0.0, 0.1, 0.2], [0.0, 0.2, 0.1], [0.0, 1.0, -1.0],
            [1.0, -2.0, 3.0], [0.5, 2.0, -3.0])
    expected = metrics_on_arrays(*(np.array(a) for a in args))
    monkeypatch.delitem(__import__("sys").modules, "numpy")
    monkeypatch.setattr(metrics, "metrics_on_lists", lambda *a: pytest.fail("the lists ran"))
    called = []
    real = metrics.metrics_in_c
    monkeypatch.setattr(metrics, "metrics_in_c",
                        lambda *a, **k: called.append(1) or real(*a, **k))
    got = compute_metrics(*args)
    assert called == [1]
    assert {k: _bits(v) for k, v in got.items()} == {k: _bits(v) for k, v in expected.items()}


def _c(*args):
    fn = metrics.c_sums_function()
    assert fn is not None, "metrics.c was not built"
    return metrics.metrics_in_c(*args, sums=fn)


def _trial_columns(rng, n, trial):
    """Times and the five columns x, x_des, v, F_h, F_r of ``n`` points for the metrics'
    bit-for-bit tests: trial 0 random, 1 with zeros and signed zeros (ties of |F_h| <= |F_r|,
    F_h F_r <= 0), 2 partners that never oppose and a v that never changes sign, 3 equal
    magnitudes."""
    t = np.cumsum(rng.uniform(0.001, 0.02, n)) + rng.uniform(0.0, 5.0)
    cols = [rng.standard_normal(n) * 10.0 ** rng.integers(-3, 4) for _ in range(5)]
    if trial == 1:
        for c in cols:
            c[rng.random(n) < 0.3] = 0.0
        cols[4][::3] = -0.0
    if trial == 2:
        cols[3], cols[4], cols[2] = np.abs(cols[3]), np.abs(cols[4]), np.abs(cols[2])
    if trial == 3:
        cols[4] = -cols[3]
    return t, cols


@needs_compiler
@pytest.mark.parametrize("n", [2, 3, 7, 8, 9, 129, 130, 1201, 4097, 30001])
def test_metrics_in_c_are_the_lists_and_the_arrays_bit_for_bit(n):
    rng = np.random.default_rng(200 + n)
    for trial in range(4):
        t, cols = _trial_columns(rng, n, trial)
        args = (t, *cols)
        ours = _c(*(a.tolist() for a in args))
        lists, arrays = metrics_on_lists(*args), metrics_on_arrays(*args)
        assert list(ours) == list(METRIC_COLUMNS)
        for name in METRIC_COLUMNS:
            assert _bits(ours[name]) == _bits(lists[name]) == _bits(arrays[name]), \
                (n, trial, name)


@needs_compiler
def test_metrics_in_c_keep_specials_and_refusals():
    t = [0.0, 0.01, 0.02, 0.03]
    nan, inf = float("nan"), float("inf")
    for args in ((t, [0.0, nan, 0.1, 0.2], [0.0, 0.1, 0.2, 0.3], [0.0, 1.0, -1.0, inf],
                  [1.0, -2.0, 3.0, 0.0], [0.0, 2.0, -3.0, 4.0]),
                 (t, [0.0] * 4, [0.0] * 4, [0.0, inf, -inf, 0.0], [inf, -inf, 1.0, nan],
                  [-inf, inf, -0.0, 1e308])):
        ours, theirs = _c(*args), metrics_on_lists(*args)
        for name in METRIC_COLUMNS:
            assert _bits(ours[name]) == _bits(theirs[name]), name
    with pytest.raises(ValueError, match="at least two"):
        _c([0.0], [0.0], [0.0], [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="one length"):
        _c(t, t, t, t, t, t[:3])


def _composed(t, x, x_des, v, F_h, F_r):
    """The metrics as the definitions compose them, one numpy call each (the array
    formulation before it was packed into one block and one reduction)."""
    err2 = (x_des - x) ** 2
    speed = metrics.abs_velocity_integrals(t, v)
    E_r = float(np.sum(np.abs(F_r[1:]) * speed))
    E_h = float(np.sum(np.abs(F_h[1:]) * speed))
    E_total = float(np.sum(np.abs(F_r[1:] + F_h[1:]) * speed))
    return {
        "ISE": float(np.trapezoid(err2, t)),
        "ITSE": float(np.trapezoid((t - t[0]) * err2, t)),
        "F_r_avg": metrics._held_average(np.abs(F_r), t),
        "F_h_avg": metrics._held_average(np.abs(F_h), t),
        "F_int_avg": metrics._held_average(np.abs(metrics.internal_force(F_h, F_r)), t),
        "E_r": E_r, "E_h": E_h,
        "efficiency": E_total / (E_r + E_h) if E_r + E_h > 0.0 else float("nan"),
        "relative_effort": E_h / E_r if E_r > 0.0 else float("nan"),
        "F_int_avg_241": metrics._held_average(
            np.abs(metrics.internal_force_241(F_h, F_r)), t),
    }


@pytest.mark.parametrize("n", [2, 3, 8, 9, 129, 1201, 4097, 12001])
def test_metrics_on_arrays_is_the_composed_definitions_bit_for_bit(n):
    rng = np.random.default_rng(100 + n)
    for trial in range(4):
        t, cols = _trial_columns(rng, n, trial)
        table = np.column_stack([t, *cols])  # strided columns, as a run's table gives them
        args = tuple(table[:, j] for j in range(6))
        ours, theirs = metrics_on_arrays(*args), _composed(*args)
        assert list(ours) == list(METRIC_COLUMNS)
        for name in METRIC_COLUMNS:
            assert _bits(ours[name]) == _bits(theirs[name]), (n, trial, name)


def _table(n, seed):
    """A recorded table's columns (time, x, F_h, x_des, v, F_r, in another order than the
    metrics read them) with zero forces, signed zeros and sign changes of v in steps."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01 + 0.5
    x, x_des, v = (np.cumsum(rng.standard_normal(n)) * 0.01 for _ in range(3))
    F_h = rng.standard_normal(n) * 5.0 * 10.0 ** rng.integers(-3, 4, n)
    F_r = rng.standard_normal(n) * 5.0
    F_h[::7] = 0.0
    F_r[::11] = -0.0
    v[::5] = 0.0
    return np.column_stack([t, x, F_h, x_des, v, F_r]), [0, 1, 3, 4, 2, 5]


def _compiled(table, where):
    sums = metrics._compiled_sums(table, where)
    if sums is None:
        pytest.skip("the compiled library is not available (no C compiler)")
    t = where[0]
    return metrics._from_sums(sums, float(table[-1, t] - table[0, t]))


@pytest.mark.parametrize("n", [2, 3, 7, 8, 9, 16, 17, 128, 129, 130, 257, 1201, 8193, 30001])
def test_the_compiled_sums_give_the_array_metrics_bit_for_bit(n):
    """``phri_metric_sums`` (metrics.c), from a row-major recorded table and from a
    column-major one (a DataFrame's), gives metrics_on_arrays' metrics to the last bit."""
    table, where = _table(n, n)
    theirs = metrics_on_arrays(*(table[:, j] for j in where))
    for layout in (np.ascontiguousarray(table), np.asfortranarray(table)):
        ours = _compiled(layout, where)
        assert list(ours) == list(METRIC_COLUMNS)
        for name in METRIC_COLUMNS:
            assert _bits(ours[name]) == _bits(theirs[name]), (n, name, ours[name], theirs[name])


def test_the_compiled_sums_keep_specials():
    nan, inf = float("nan"), float("inf")
    table = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                      [0.01, nan, -2.0, 0.1, 1.0, 2.0],
                      [0.02, 0.1, 3.0, 0.2, -1.0, -3.0],
                      [0.03, 0.2, 0.0, 0.3, inf, 4.0],
                      [0.04, 0.2, -0.0, 0.3, -inf, -0.0]])
    where = [0, 1, 3, 4, 2, 5]
    theirs = metrics_on_arrays(*(table[:, j] for j in where))
    with np.errstate(invalid="ignore"):
        ours = _compiled(table, where)
    for name in METRIC_COLUMNS:
        assert _bits(ours[name]) == _bits(theirs[name]), name


def test_metrics_from_timeseries_takes_the_compiled_sums_and_falls_back(monkeypatch):
    """A recorded table's metrics come from the compiled sums where the library is
    there, else from the arrays: the same bits either way."""
    table, where = _table(1201, 5)
    names = ["time", "plant.x", "plant.F_h", "plant.x_des", "plant.v", "plant.F_r_act"]

    class Recorded:  # what metrics_from_timeseries reads of a batch host's table
        columns = names

        @staticmethod
        def to_numpy(dtype=float):
            return table

    calls = []
    real = metrics.c_sums_function
    monkeypatch.setattr(metrics, "c_sums_function", lambda: calls.append(1) or real())
    compiled = metrics.metrics_from_timeseries(Recorded())
    assert calls
    monkeypatch.setattr(metrics, "c_sums_function", lambda: None)
    arrays = metrics.metrics_from_timeseries(Recorded())
    assert {k: _bits(v) for k, v in compiled.items()} == {k: _bits(v) for k, v in arrays.items()}
    assert arrays == metrics_on_arrays(*(table[:, j] for j in where))
