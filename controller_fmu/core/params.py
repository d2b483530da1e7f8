"""Controller parameters: one frozen, validated definition with units and reasons.

The table (``PARAMETERS``: default, unit, rule, description) and its rules live in
``table.py``; ``ControllerParams`` holds one validated set of values, one attribute per
row of the table. A plain class, not a dataclass: ``dataclasses`` imports ``inspect``
(with ``ast``, ``dis`` and ``tokenize``), about 10 ms of the controller FMU's first
``fmi2Instantiate`` in a host that has not imported them.
"""

from .table import MAX_TS, MIN_TS, PARAMETERS, refuse_unknown, validated

__all__ = ["MAX_TS", "MIN_TS", "PARAMETERS", "ControllerParams"]


class ControllerParams:
    """Validated, immutable controller definition (see ``PARAMETERS`` for units):
    ``ControllerParams(Kp=..., ...)``, the table's defaults for the names not given."""

    __slots__ = tuple(PARAMETERS)

    def __init__(self, **values):
        unknown = [name for name in values if name not in PARAMETERS]
        if unknown:  # as a dataclass's constructor refuses it
            raise TypeError(f"ControllerParams.__init__() got an unexpected keyword "
                            f"argument {unknown[0]!r}")
        for name, value in validated(values).items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value):
        raise AttributeError(f"ControllerParams is frozen: cannot assign to {name!r}; "
                             f"use with_values({name}=...)")

    def __delattr__(self, name):
        raise AttributeError(f"ControllerParams is frozen: cannot delete {name!r}")

    def as_dict(self):
        """{name: value} in the table's order."""
        return {name: getattr(self, name) for name in PARAMETERS}

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return self.as_dict() == other.as_dict()

    def __hash__(self):
        return hash(tuple(self.as_dict().values()))

    def __repr__(self):
        return "ControllerParams(" + ", ".join(
            f"{name}={value!r}" for name, value in self.as_dict().items()) + ")"

    def __reduce__(self):  # pickle and copy: rebuilt (and validated) from the values
        return _rebuild, (self.as_dict(),)

    @classmethod
    def from_mapping(cls, values):
        """Build from a mapping of parameter names, rejecting unknown keys."""
        return cls().with_values(**dict(values))

    def with_values(self, **values):
        """A copy with some parameters changed (validated like the constructor)."""
        refuse_unknown(values)
        return ControllerParams(**{**self.as_dict(), **values})


def _rebuild(values):
    return ControllerParams(**values)
