"""The metrics without numpy are numpy's to the last bit: ``pairwise_sum`` against
``numpy.sum`` on random arrays of every length class, and ``metrics_on_lists`` against
the array formulation ``metrics_on_arrays`` (``numpy.trapezoid``, ``numpy.sum`` and the
array helpers) on random and awkward time series; ``compute_metrics`` picks one by
whether numpy is imported."""

import struct

import numpy as np
import pytest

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
        assert _bits(pairwise_sum(list(a))) == _bits(float(np.sum(np.array(a)))), a[:3]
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
    assert compute_metrics(*args) == 2
    monkeypatch.delitem(__import__("sys").modules, "numpy")
    assert compute_metrics(*args) == 1
    assert used == ["arrays", "lists"]
