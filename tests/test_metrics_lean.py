"""The metrics without numpy are numpy's to the last bit: ``pairwise_sum`` against
``numpy.sum`` on random arrays of every length class, and ``compute_metrics`` against the
array formulation it replaced (``numpy.trapezoid``, ``numpy.sum`` and the array helpers
of ``orchestrator.study.metrics``) on random and awkward time series."""

import struct

import numpy as np
import pytest

from orchestrator.study.metrics import (
    METRIC_COLUMNS,
    abs_velocity_integrals,
    compute_metrics,
    internal_force,
    internal_force_241,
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


def _numpy_reference(time, x, x_des, v, F_h, F_r):
    """The metrics as they were computed on arrays (numpy)."""
    t, x, x_des, v, F_h, F_r = (np.asarray(c, dtype=float) for c in (time, x, x_des, v, F_h,
                                                                      F_r))

    def held(y):
        return float(np.sum(y[1:] * np.diff(t))) / float(t[-1] - t[0])

    err2 = (x_des - x) ** 2
    speed = abs_velocity_integrals(t, v)
    E_r = float(np.sum(np.abs(F_r[1:]) * speed))
    E_h = float(np.sum(np.abs(F_h[1:]) * speed))
    E_total = float(np.sum(np.abs(F_r[1:] + F_h[1:]) * speed))
    return {
        "ISE": float(np.trapezoid(err2, t)), "ITSE": float(np.trapezoid((t - t[0]) * err2, t)),
        "F_r_avg": held(np.abs(F_r)), "F_h_avg": held(np.abs(F_h)),
        "F_int_avg": held(np.abs(internal_force(F_h, F_r))), "E_r": E_r, "E_h": E_h,
        "efficiency": E_total / (E_r + E_h) if E_r + E_h > 0.0 else float("nan"),
        "relative_effort": E_h / E_r if E_r > 0.0 else float("nan"),
        "F_int_avg_241": held(np.abs(internal_force_241(F_h, F_r))),
    }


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
    ours, theirs = compute_metrics(*args), _numpy_reference(*args)
    assert list(ours) == list(METRIC_COLUMNS)
    for name in METRIC_COLUMNS:
        assert _bits(ours[name]) == _bits(theirs[name]), (name, ours[name], theirs[name])
    # lists, pandas-like and array inputs give the same
    assert compute_metrics(*(a.tolist() for a in args)) == ours


def test_compute_metrics_keeps_specials_and_refusals():
    t = [0.0, 0.01, 0.02, 0.03]
    nan = float("nan")
    args = (t, [0.0, nan, 0.1, 0.2], [0.0, 0.1, 0.2, 0.3], [0.0, 1.0, -1.0, float("inf")],
            [1.0, -2.0, 3.0, 0.0], [0.0, 2.0, -3.0, 4.0])
    ours, theirs = compute_metrics(*args), _numpy_reference(*args)
    for name in METRIC_COLUMNS:
        assert _bits(ours[name]) == _bits(theirs[name]), name
    with pytest.raises(ValueError, match="at least two"):
        compute_metrics([0.0], [0.0], [0.0], [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="one length"):
        compute_metrics(t, t, t, t, t, t[:3])
