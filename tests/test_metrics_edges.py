"""The metrics of (3.1)-(3.8) (orchestrator.study.metrics) at their edges: the shortest
record, a record that does not start at t = 0, an error with both x and x_des moving,
small energies, forces on the same side, each with the value worked out by hand."""

import numpy as np
import pytest

from orchestrator.study.metrics import compute_metrics, internal_force


def test_two_points_are_enough_and_one_is_not():
    m = compute_metrics([0.0, 0.5], [0.0, 0.0], [1.0, 1.0], [0.0, 2.0], [0.0, 4.0], [0.0, 2.0])
    assert m["ISE"] == pytest.approx(0.5)  # (1 - 0)^2 over 0.5 s
    assert m["F_h_avg"] == pytest.approx(4.0) and m["F_r_avg"] == pytest.approx(2.0)
    assert m["E_h"] == pytest.approx(4.0 * 0.5 * 2.0 / 2)  # F held, |v| from 0 to 2 linearly
    with pytest.raises(ValueError, match="metrics need at least two recorded time points"):
        compute_metrics([0.0], [0.0], [0.0], [0.0], [0.0], [0.0])


def test_the_error_is_the_difference_of_the_reference_and_the_position():
    t = np.linspace(0.0, 2.0, 201)
    m = compute_metrics(t, 0.5 + 0 * t, 1.5 + 0 * t, 0 * t, 0 * t, 0 * t)
    assert m["ISE"] == pytest.approx(1.0 * 2.0, rel=1e-12)  # (1.5 - 0.5)^2 over 2 s
    assert m["ITSE"] == pytest.approx(1.0 * 2.0 ** 2 / 2, rel=1e-12)


def test_a_record_that_starts_late_averages_over_its_own_span():
    t = np.linspace(5.0, 7.0, 21)
    F = np.full_like(t, 3.0)
    m = compute_metrics(t, 0 * t, 0 * t, 0 * t, F, -F)
    assert m["F_h_avg"] == pytest.approx(3.0, rel=1e-12)
    assert m["F_int_avg"] == pytest.approx(3.0, rel=1e-12)
    assert m["ITSE"] == 0.0


def test_small_energies_still_give_efficiency_and_relative_effort():
    t = np.linspace(0.0, 1.0, 11)
    v = np.full_like(t, 0.1)
    m = compute_metrics(t, 0 * t, 0 * t, v, np.full_like(t, 0.2), np.full_like(t, 0.4))
    assert m["E_h"] == pytest.approx(0.02) and m["E_r"] == pytest.approx(0.04)
    assert m["efficiency"] == pytest.approx(1.0)  # both push the same way
    assert m["relative_effort"] == pytest.approx(0.5)
    m = compute_metrics(t, 0 * t, 0 * t, 0 * t, 0 * t, 0 * t)
    assert np.isnan(m["efficiency"]) and np.isnan(m["relative_effort"])


def test_forces_on_the_same_side_have_no_internal_force():
    np.testing.assert_array_equal(internal_force([0.5, -0.5, 3.0], [0.5, -0.25, 1.0]),
                                  [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(internal_force([0.5, -3.0, 2.0], [-0.25, 1.0, -2.0]),
                                  [0.25, -1.0, 2.0])
