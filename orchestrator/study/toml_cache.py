"""Parsed scenario TOML kept between processes, so that a run does not import ``tomllib``
(with ``typing`` and ``datetime``, about 5-10 ms of a command line's start) to parse a
scenario file it parsed before.

:func:`loads` is ``tomllib.loads`` for the scenario loader of the plant's core
(``load_scenario(..., toml_loads=loads)``): the table of a TOML text is looked up by the
text's SHA-256 in ``.toml/`` of the extraction cache's folder (``extract_cache.root``,
``~/.cache/phri-cosim/extract`` by default, with its owner and mode checks,
docs/security.md), else parsed by ``tomllib`` and written there. Only tables that JSON
holds exactly are kept (strings, integers, floats, booleans, arrays, tables: a float's
``repr`` round-trips); one with a date, a time or a NaN is parsed every time. Bad TOML is never
kept: ``tomllib``'s error is raised as without the cache. ``PHRI_COSIM_EXTRACT_CACHE=off``
turns this cache off too.
"""

import contextlib
import hashlib
import json
import os

SUBDIR = ".toml"  # in the extraction cache's folder, which does not prune it
_memo = {}  # text -> table, this process's (a batch host configures the same scenarios)


def _folder():
    from ..engine import extract_cache

    base = extract_cache.root()  # None: off, or not safely this user's
    if base is None:
        return None
    folder = os.path.join(base, SUBDIR)
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        st = os.stat(folder)
    except OSError:
        return None
    if st.st_uid != os.getuid() or st.st_mode & 0o022:
        return None
    return folder


def loads(text):
    """The table of TOML ``text`` (a fresh copy each call), as ``tomllib.loads(text)``."""
    known = _memo.get(text)
    if known is not None:
        return json.loads(known)
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    folder = _folder()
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
        dumped = json.dumps(table, allow_nan=True)
    except (TypeError, ValueError):  # a date or time: not kept
        return table
    if json.loads(dumped) != table:  # not held exactly (a NaN never equals itself)
        return table
    _memo[text] = dumped
    if path is not None:
        tmp = f"{path}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
        try:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(f'{{"sha256": "{digest}", "table": {dumped}}}\n')
            os.replace(tmp, path)  # atomic: a racing process reads a whole entry or none
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return table
