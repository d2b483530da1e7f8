"""The communication grid of a run: n whole steps on t0 + k h, then, when the stop time is
not a whole number of steps, one last, shorter step to it (``orchestrator.engine.master``,
docs/master.md "The stop time"); the pre-flight check's "stop time" rule reads the same."""

import math

from .errors import ConfigError
from .interfaces import MODEL_EXCHANGE

MAX_STEPS = 10_000_000  # communication steps of one run (a day at 10 ms is 8.64e6)
WHOLE = 1e-9  # relative: a ratio (stop - start) / h this close to an integer is whole


def too_many_steps(n, step):
    """The message for a run of more than ``MAX_STEPS`` steps (None when within it)."""
    if n <= MAX_STEPS:
        return None
    count = f"{n}" if n < 10**15 else f"about {float(n):.3g}"  # not 300 digits
    return (f"{count} steps of {step:g} s, more than the limit of {MAX_STEPS} steps; give a "
            "larger step or a shorter run")


def step_grid(start, stop, step):
    """(n, last): ``n`` whole steps of ``step`` on the grid t0 + k h, then one last, shorter
    step of ``last`` s to ``stop`` (0.0 when ``stop`` is a whole number of steps).

    A ratio (stop - start) / h within ``WHOLE`` (relative) of an integer n is n whole steps,
    ending at t0 + n h; otherwise n = floor((stop - start) / h) and the remainder
    ``stop - (t0 + n h)`` is the last step, as ``fmpy.simulate_fmu`` ends a run at its stop
    time. A run shorter than one step is n = 0 whole steps and that one step of
    ``stop - start`` (fmpy takes it too). At most ``MAX_STEPS`` steps: a run's time and
    its recording are bounded before anything is allocated (a stop time of 1e9 s or a step
    of 1e-9 s is refused, not attempted).
    """
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0.0):
        raise ConfigError(f"communication step must be a finite number > 0, got {step!r}")
    if stop is None or not math.isfinite(stop):
        raise ConfigError(f"stop time must be a finite number, got {stop!r}")
    if not math.isfinite(start):
        raise ConfigError(f"start time must be a finite number, got {start!r}")
    if not stop > start:
        raise ConfigError(f"the run from {start} s to {stop} s: the stop time must be after "
                          "the start time; give a later --stop-time")
    n, last = whole_steps(start, stop, step)
    if too_many_steps(n + (last > 0.0), step):
        raise ConfigError(too_many_steps(n + (last > 0.0), step))
    return n, last


def whole_steps(start, stop, step):
    """(n, last) of :func:`step_grid` without its checks (finite numbers, ``step`` > 0)."""
    ratio = (stop - start) / step
    n = round(ratio)
    if abs(ratio - n) <= WHOLE * max(1.0, abs(ratio)):
        return int(n), 0.0
    n = math.floor(ratio)
    return int(n), stop - (start + n * step)


def n_steps(start, stop, step):
    """The number of whole steps of :func:`step_grid` (the last, shorter step not counted)."""
    return step_grid(start, stop, step)[0]


def fixed_step_components(models, interfaces):
    """The Co-Simulation components that cannot take a step of another size
    (``canHandleVariableCommunicationStepSize`` not true)."""
    return [n for n, m in models.items() if interfaces.get(n) != MODEL_EXCHANGE
            and not getattr(getattr(m.md, "coSimulation", None),
                            "canHandleVariableCommunicationStepSize", False)]
