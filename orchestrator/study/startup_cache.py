"""What a run would work out again at every start, kept between processes in the user's
cache folder: the extraction cache's (``extract_cache.root``, ``~/.cache/phri-cosim/extract``
by default, with its owner and mode checks, docs/security.md), in dot-names it does not
prune. ``PHRI_COSIM_EXTRACT_CACHE=off`` turns this off too; then everything is worked out
as before, every time.

- :func:`toml_loads` is ``tomllib.loads`` for the scenario loader of the plant's core
  (``load_scenario(..., toml_loads=toml_loads)``), so that a run does not import
  ``tomllib`` (with ``typing`` and ``datetime``) to parse a scenario file it parsed
  before: the table of a TOML text is looked up by the text's SHA-256 in ``.toml/``, else
  parsed by ``tomllib`` and written there. Only tables that JSON holds exactly are kept
  (strings, integers, floats, booleans, arrays, tables: a float's ``repr`` round-trips);
  one with a date, a time or a NaN is parsed every time. Bad TOML is never kept:
  ``tomllib``'s error is raised as without the cache.
- :func:`platform_string` is ``platform.platform()`` for run.json, which imports
  ``platform`` and runs ``uname -p`` in a child process: kept in ``.platform.json`` under
  what it is made of (``os.uname()`` but the host name, the C library's version, the
  interpreter).
- :func:`dist_info_versions` is run.json's listing of the ``NAME-VERSION.dist-info``
  and ``.egg-info`` folders on ``sys.path`` (``record.dist_version``): kept in
  ``.dist-info-2.json`` under the directories it lists, each by its absolute path,
  device, inode and modification time (which a folder made, removed or renamed in it
  moves: an install, an upgrade, an uninstall), so a run lists the hundreds of names of
  ``site-packages`` only after one of them changed. A listing is kept only when every
  directory's modification time was ``RACY_S`` old when it was read (a change within the
  same tick of the clock could not be told apart).
"""

import contextlib
import json
import os
import stat
import sys

from ..engine import extract_cache

SUBDIR = ".toml"
PLATFORM_FILE = ".platform.json"
DIST_INFO_FILE = ".dist-info-2.json"  # "-2": also names the .egg-info folders
RACY_S = extract_cache.RACY_S
_memo = {}  # text -> its table as JSON, this process's (a batch host configures them often)


def _folder(sub=None):
    base = extract_cache.root()  # None: off, or not safely this user's
    if base is None or sub is None:
        return base
    return extract_cache.private_folder(os.path.join(base, sub))


def toml_loads(text):
    """The table of TOML ``text`` (a fresh copy each call), as ``tomllib.loads(text)``."""
    known = _memo.get(text)
    if known is not None:
        return json.loads(known)
    from ..engine.digest import sha256

    digest = sha256(text.encode("utf-8")).hexdigest()
    folder = _folder(SUBDIR)
    path = os.path.join(folder, digest + ".json") if folder is not None else None
    if path is not None:
        try:
            with open(path, encoding="utf-8") as fh:
                entry = json.load(fh)
            if isinstance(entry, dict) and entry.get("sha256") == digest and "table" in entry:
                _memo[text] = json.dumps(entry["table"])
                return entry["table"]
        except (OSError, ValueError):
            pass
    import tomllib

    table = tomllib.loads(text)  # bad TOML raises here, as without the cache
    try:
        dumped = json.dumps(table)
    except (TypeError, ValueError):  # a date or time: not kept
        return table
    if json.loads(dumped) != table:  # not held exactly (a NaN never equals itself)
        return table
    _memo[text] = dumped
    if path is not None:
        extract_cache.write_file(path, f'{{"sha256": "{digest}", "table": {dumped}}}\n')
    return table


def _platform_key():
    u = os.uname()
    libc = ""
    with contextlib.suppress(AttributeError, ValueError, OSError):
        libc = os.confstr("CS_GNU_LIBC_VERSION") or ""
    return "|".join([u.sysname, u.release, u.version, u.machine, libc, sys.executable,
                     sys.version])


def platform_string():
    """``platform.platform()``, from ``.platform.json`` when it holds this machine's."""
    if not hasattr(os, "uname"):
        import platform

        return platform.platform()
    key = _platform_key()
    base = _folder()
    path = os.path.join(base, PLATFORM_FILE) if base is not None else None
    known = {}
    if path is not None:
        try:
            with open(path, encoding="utf-8") as fh:
                known = json.load(fh)
            if isinstance(known, dict) and isinstance(known.get(key), str):
                return known[key]
        except (OSError, ValueError):
            known = {}
    import platform

    value = platform.platform()
    if path is not None:
        known = {k: v for k, v in known.items() if isinstance(v, str)} if isinstance(
            known, dict) else {}
        known[key] = value
        extract_cache.write_file(path, json.dumps(dict(list(known.items())[-8:])) + "\n")
    return value


def _directory_key(entry):
    """[absolute path, device, inode, modification time] of the ``sys.path`` entry
    ``entry`` when it is a directory, else None (a zip file, a missing entry)."""
    path = os.path.abspath(entry or ".")
    try:
        st = os.stat(path)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode):
        return None
    return [path, st.st_dev, st.st_ino, st.st_mtime_ns]


def dist_info_versions(entries, scan):
    """``scan(entries)`` (a ``{name: version}`` listing of the directories ``entries``),
    from ``.dist-info.json`` when it was made from these same directories as they are now
    (see the module docstring)."""
    key = [_directory_key(entry) for entry in entries]
    base = _folder()
    path = os.path.join(base, DIST_INFO_FILE) if base is not None else None
    if path is not None:
        try:
            with open(path, encoding="utf-8") as fh:
                known = json.load(fh)
            if isinstance(known, dict) and known.get("key") == key \
                    and isinstance(known.get("versions"), dict):
                return known["versions"]
        except (OSError, ValueError):
            pass
    import time

    now = time.time_ns()
    versions = scan(entries)
    if path is not None and all(k is None or now - k[3] > RACY_S * 1e9 for k in key) \
            and key == [_directory_key(entry) for entry in entries]:
        extract_cache.write_file(path, json.dumps({"key": key, "versions": versions}) + "\n")
    return versions
