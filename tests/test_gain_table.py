"""The shipped steady-state observer gains (controller_fmu/core/gains.py): current, exact,
and used only for the model they were computed for."""

import pytest

from controller_fmu.core import observer
from controller_fmu.core.controller import HapticController
from controller_fmu.core.params import ControllerParams
from doctools import gain_table


def _inputs(p):
    return observer.model_inputs(p.M, p.Ts, p.R_v, p.R_w, p.W_x, p.W_v)


def test_the_shipped_table_is_current():
    assert gain_table.main([]) == 0, "run python -m doctools.gain_table --write"


def test_the_shipped_gain_is_the_iterations_result_to_the_bit():
    p = ControllerParams()
    K, P_prior, P_post, iterations = observer.steady_state_gain(*_inputs(p))
    shipped = observer.GAINS[observer.gain_key(*_inputs(p))]
    fresh = (tuple(K), tuple(map(tuple, P_prior)), tuple(map(tuple, P_post)), iterations)
    assert repr(shipped) == repr(fresh)  # repr: -0.0 and 0.0 differ too
    assert iterations > 100  # what the table saves


@pytest.fixture
def no_iteration(monkeypatch):
    """steady_state_gain counted, the process's cache back to the shipped table."""
    calls = []
    real = observer.steady_state_gain

    def counted(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(observer, "steady_state_gain", counted)
    monkeypatch.setattr(observer, "_GAIN_CACHE", dict(observer.GAINS))
    return calls


def test_a_default_controller_takes_the_shipped_gain_without_iterating(no_iteration):
    c = HapticController(ControllerParams())
    assert no_iteration == []
    expected = observer.GAINS[observer.gain_key(*_inputs(ControllerParams()))]
    assert tuple(c.observer.K) == expected[0]
    assert c.observer.iterations == expected[3]


def test_other_parameters_iterate_and_never_take_the_default_gain(no_iteration):
    p = ControllerParams(R_v=4e-5)
    c = HapticController(p)
    assert len(no_iteration) == 1  # not in the table: iterated
    default = observer.GAINS[observer.gain_key(*_inputs(ControllerParams()))]
    assert tuple(c.observer.K) != default[0]
    HapticController(p)
    assert len(no_iteration) == 1  # then cached in the process


def test_a_full_cache_keeps_the_shipped_gains(no_iteration, monkeypatch):
    monkeypatch.setattr(observer, "_GAIN_CACHE_SIZE", 2)
    for r_v in (3e-5, 4e-5, 5e-5):
        HapticController(ControllerParams(R_v=r_v))
    assert len(no_iteration) == 3
    HapticController(ControllerParams())
    assert len(no_iteration) == 3  # the cache was cleared, the shipped gain kept
