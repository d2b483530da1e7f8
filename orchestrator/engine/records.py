"""Records: classes of named fields, with the ``__init__``, ``__repr__``, ``__eq__`` (and,
frozen, ``__setattr__``, ``__delattr__`` and ``__hash__``) that ``dataclasses.dataclass``
writes for them, made without generating and compiling that code.

``dataclass`` compiles its methods for every class, about 0.5 ms a class here: the
fifteen classes of the engine and the study on a run's path cost a command-line run
several milliseconds before any work. A record's methods are shared functions that read
the class's field list instead. What the engine's and the study's classes use of
dataclasses is kept, and what they do not use is not offered:

- fields are the class's own annotations in order, a class attribute is a default and
  ``field(default_factory=f)`` a default made per instance; a field without a default
  after one with is a ``TypeError``, as in a dataclass; no inheritance of fields,
  ``ClassVar``, ``InitVar``, ``kw_only`` or ``order``;
- ``__init__`` takes the fields positionally or by name and calls ``__post_init__``
  when the class has one; a missing, repeated or unknown argument is a ``TypeError``;
- ``repr`` is ``Name(field=value, ...)``; ``==`` compares the fields' tuple with a record
  of the same class (else ``NotImplemented``); a mutable record is unhashable, a frozen
  one hashes its fields' tuple and refuses assignment with
  ``dataclasses.FrozenInstanceError``;
- :func:`replace` is ``dataclasses.replace``; :func:`fields` the field names.
"""

_MISSING = object()


class _Factory:
    __slots__ = ("make",)

    def __init__(self, make):
        self.make = make


def field(*, default_factory):
    """A field whose default is ``default_factory()``, called for each instance."""
    return _Factory(default_factory)


def fields(obj_or_class):
    """The names of a record's fields, in order."""
    return obj_or_class.__record_fields__


def replace(obj, /, **changes):
    """A new record of ``obj``'s class with ``changes`` (``__init__`` and
    ``__post_init__`` run), as ``dataclasses.replace``."""
    for name in obj.__record_fields__:
        changes.setdefault(name, getattr(obj, name))
    return obj.__class__(**changes)


def record(cls=None, /, *, frozen=False):
    """Make ``cls`` a record (see the module docstring); ``@record`` or
    ``@record(frozen=True)``."""
    if cls is None:
        return lambda c: _make(c, frozen)
    return _make(cls, frozen)


def _make(cls, frozen):
    if any(hasattr(base, "__record_fields__") for base in cls.__mro__[1:]):
        raise TypeError(f"record {cls.__name__}: fields are not inherited")
    names = tuple(cls.__dict__.get("__annotations__", {}))
    defaults = []  # (name, value or _Factory or _MISSING)
    seen_default = False
    for name in names:
        value = cls.__dict__.get(name, _MISSING)
        if isinstance(value, _Factory):
            delattr(cls, name)  # as a dataclass: no class attribute for a factory's field
        if value is _MISSING and seen_default:
            raise TypeError(f"non-default argument {name!r} follows default argument")
        seen_default = seen_default or value is not _MISSING
        defaults.append((name, value))
    cls.__record_fields__ = names
    cls.__record_defaults__ = tuple(defaults)
    cls.__match_args__ = names
    cls.__init__ = _init_frozen if frozen else _init
    cls.__repr__ = _repr
    cls.__eq__ = _eq
    if frozen:
        cls.__setattr__ = _frozen_setattr
        cls.__delattr__ = _frozen_delattr
        cls.__hash__ = _hash
    else:
        cls.__hash__ = None
    return cls


def _values(self, args, kwargs):
    spec = self.__record_defaults__
    if len(args) > len(spec):
        raise TypeError(f"{type(self).__name__}.__init__() takes {len(spec) + 1} positional "
                        f"arguments but {len(args) + 1} were given")
    out = []
    for i, (name, default) in enumerate(spec):
        if i < len(args):
            if name in kwargs:
                raise TypeError(f"{type(self).__name__}.__init__() got multiple values for "
                                f"argument {name!r}")
            out.append((name, args[i]))
        elif name in kwargs:
            out.append((name, kwargs.pop(name)))
        elif default is _MISSING:
            raise TypeError(f"{type(self).__name__}.__init__() missing 1 required "
                            f"positional argument: {name!r}")
        else:
            out.append((name, default.make() if isinstance(default, _Factory) else default))
    if kwargs:
        raise TypeError(f"{type(self).__name__}.__init__() got an unexpected keyword "
                        f"argument {next(iter(kwargs))!r}")
    return out


def _init(self, *args, **kwargs):
    for name, value in _values(self, args, dict(kwargs)):
        setattr(self, name, value)
    post = getattr(self, "__post_init__", None)
    if post is not None:
        post()


def _init_frozen(self, *args, **kwargs):
    for name, value in _values(self, args, dict(kwargs)):
        object.__setattr__(self, name, value)
    post = getattr(self, "__post_init__", None)
    if post is not None:
        post()


_repr_running = set()


def _repr(self):
    key = id(self)
    if key in _repr_running:  # a record holding itself: "...", as a dataclass's repr
        return "..."
    _repr_running.add(key)
    try:
        inner = ", ".join(f"{n}={getattr(self, n)!r}" for n in self.__record_fields__)
    finally:
        _repr_running.discard(key)
    return f"{type(self).__qualname__}({inner})"


def _astuple(self):
    return tuple(getattr(self, n) for n in self.__record_fields__)


def _eq(self, other):
    if other.__class__ is self.__class__:
        return _astuple(self) == _astuple(other)
    return NotImplemented


def _hash(self):
    return hash(_astuple(self))


def _frozen_setattr(self, name, value):
    import dataclasses  # its error class, which callers catch

    raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")


def _frozen_delattr(self, name):
    import dataclasses

    raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")
