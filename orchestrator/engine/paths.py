"""Paths on a run's path as ``str``, handled by ``os`` and ``os.path`` (as FMPy does), and
a ``pathlib.Path`` only where a caller asks for one.

``pathlib`` imports ``urllib.parse`` (with ``ipaddress``) and ``fnmatch``: a few
milliseconds of a command-line run that needs none of them (docs/performance.md, "The
run path's standard-library imports"). Every function of the engine that takes a path
takes a ``str`` or any ``os.PathLike`` (``os.fspath``). A public attribute that has been
a ``Path`` stays one: :class:`PathAttribute` keeps the ``str`` and gives the ``Path``
when the attribute is read, importing ``pathlib`` then.
"""

import os

MAX_REAL = 1024  # real paths kept (real_file); more: forgotten, worked out again
_reals = {}  # (path, device, inode, size, mtime_ns) -> os.path.realpath(path), this process's


def real_file(path):
    """``(os.path.realpath(path), os.stat(path))`` of the file ``path``. The real path is
    worked out (an ``lstat`` of every part of it) once per process per path, device,
    inode, size and modification time, and used again while a ``stat`` of it finds that
    same file there (of a file with hard links, the real path known is kept while it
    still names the file, also when ``path`` leads to another of its links now). Raises
    ``OSError`` as ``os.stat`` does."""
    path = os.fspath(path)
    st = os.stat(path)
    name = (path, st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    real = _reals.get(name)
    if real is not None:
        if real == path:  # the stat above is of it
            return real, st
        try:
            again = os.stat(real)
        except OSError:
            again = None
        if again is not None and (again.st_dev, again.st_ino, again.st_size,
                                  again.st_mtime_ns) == name[1:]:
            return real, st
    if len(_reals) >= MAX_REAL:
        _reals.clear()
    real = _reals[name] = os.path.realpath(path)
    return real, st


def as_path(path):
    """``pathlib.Path(path)``, importing pathlib when first asked."""
    from pathlib import Path

    return Path(path)


class PathAttribute:
    """A public attribute read as a ``pathlib.Path`` (or None) and kept as the ``str``
    attribute ``name`` of the instance, which the engine reads itself. Set with a ``str``,
    an ``os.PathLike`` or None."""

    def __init__(self, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__.get(self.name)
        return None if value is None else as_path(value)

    def __set__(self, obj, value):
        obj.__dict__[self.name] = None if value is None else os.fspath(value)


# the bytes a file URI leaves as they are (urllib.parse.quote_from_bytes's always-safe
# characters, and "/")
_URI_SAFE = frozenset(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.-~/")
_URI_BYTE = tuple(chr(b) if b in _URI_SAFE else f"%{b:02X}" for b in range(256))


def pure(path):
    """``str(pathlib.PurePath(path))`` on POSIX, without pathlib: empty and ``.`` parts
    dropped, a leading ``//`` (exactly two) kept, ``..`` kept."""
    path = os.fspath(path)
    if os.name == "nt":
        return str(as_path(path))
    root = ("//" if path.startswith("//") and not path.startswith("///")
            else "/" if path.startswith("/") else "")
    return root + "/".join(p for p in path.split("/") if p and p != ".") or "."


def file_uri(path):
    """The ``file:`` URI of the absolute ``path``, as ``pathlib.Path(path).as_uri()``
    writes it (on POSIX without importing pathlib); ``ValueError`` for a relative path."""
    path = os.fspath(path)
    if os.name == "nt":  # drive letters and UNC shares: pathlib's own rules
        return as_path(path).as_uri()
    if not path.startswith("/"):
        raise ValueError("relative path can't be expressed as a file URI")
    return "file://" + "".join(_URI_BYTE[b] for b in os.fsencode(pure(path)))
