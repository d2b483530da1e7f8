"""What the FMI 2.0 and FMI 3.0 runtime smoke tests (``runtime_smoke``, ``runtime_smoke3``)
share: how many steps they take, and how two runs of those steps are compared."""

import math

SMOKE_STEPS = 10


def reset_difference(outputs, before, after):
    """The first output that differs between two runs of the same steps, as words, or ""."""
    for k, (a, b) in enumerate(zip(before, after, strict=True)):
        for v, x, y in zip(outputs, a, b, strict=True):
            if x != y and not (math.isnan(x) and math.isnan(y)):
                return f"{v.name} = {y!r} instead of {x!r} after step {k + 1}"
    return ""
