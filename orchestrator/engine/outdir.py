"""One guard for every output folder: a lock, and a refusal to write over another verb's results.

Every verb that writes a folder (``run``, ``simulate``, ``batch``, ``report``, ``tune``)
claims it first with :func:`claim`:

- ``DIR/.phri-cosim.lock`` is a ``flock`` held while the verb writes; a second verb of
  any kind on the same folder is refused at once (it names the verb holding it), so two
  verbs never interleave their writes and no row is lost;
- ``DIR/.phri-cosim.owner`` names the verb whose results the folder holds; a folder
  holding another verb's results (also one written before the owner file existed, known
  by its record file: ``batch.json``, ``run.json``, ``study.db``, ``index.md``) is
  refused unless ``force`` is given, naming what is there. The same verb again is
  normal: a batch or a tune resumes, a run or a report replaces its own files.

A verb claims a folder once and may claim it again in the same process (a tune's
folder and the batches it runs are different folders; a run claimed by the command
line and again by the library is one claim).
"""

import contextlib
import fcntl
import json
import os
from _thread import allocate_lock  # threading.Lock, without importing threading

from .errors import ConfigError

LOCK_NAME = ".phri-cosim.lock"
OWNER_NAME = ".phri-cosim.owner"
# the record file each verb leaves, for folders written before the owner file existed
RECORD_FILES = (("batch.json", "batch"), ("study.db", "tune"), ("run.json", "run"),
                ("index.md", "report"))
SAME_RESULTS = {"run": "run", "simulate": "run"}  # verbs whose results are one kind

_held = {}  # real path -> [open lock file, verb, claims]
_held_lock = allocate_lock()


def _kind(verb):
    return SAME_RESULTS.get(verb, verb)


def owner(path):
    """The verb whose results ``path`` holds (None: none), and the files that say so."""
    try:
        with open(os.path.join(path, OWNER_NAME), encoding="utf-8") as fh:
            verb = json.load(fh).get("verb")
        if isinstance(verb, str):
            return verb, [OWNER_NAME]
    except (OSError, ValueError, AttributeError):
        pass
    for name, verb in RECORD_FILES:
        if os.path.isfile(os.path.join(path, name)):
            return verb, [name]
    return None, []


def _describe(path):
    try:
        names = sorted(n for n in os.listdir(path) if n not in (LOCK_NAME, OWNER_NAME))
    except OSError:
        return ""
    shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
    return f" ({shown})" if shown else ""


@contextlib.contextmanager
def claim(path, verb, *, force=False, flag="--out"):
    """Hold ``path`` for ``verb`` while the block runs (see the module's docstring).

    Raises ``ConfigError`` when another verb holds the folder, or when it holds another
    verb's results and ``force`` is false."""
    path = os.fspath(path)
    try:
        path.encode("utf-8")
    except UnicodeEncodeError:  # bytes of another encoding: the writers need UTF-8 names
        raise ConfigError(f"{flag} {path!r} is not a UTF-8 name; give a folder whose name is "
                          "UTF-8") from None
    if os.path.exists(path) and not os.path.isdir(path):
        raise ConfigError(f"{flag} {path!r} is not a directory; give a folder")
    created = not os.path.exists(path)
    os.makedirs(path, exist_ok=True)
    key = os.path.realpath(path)
    with _held_lock:
        held = _held.get(key)
        if held is not None:
            held[2] += 1
    if held is not None:
        if _kind(held[1]) != _kind(verb):
            with _held_lock:
                held[2] -= 1
            raise ConfigError(f"{flag} {path!r} is being written by phri-cosim {held[1]} in "
                              "this process; give another folder")
        try:
            yield path
        finally:
            with _held_lock:
                held[2] -= 1
        return
    lock = open(os.path.join(path, LOCK_NAME), "a+")  # noqa: SIM115 (held to the end)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        other, _ = owner(path)
        who = f"phri-cosim {other}" if other else "another phri-cosim verb"
        raise ConfigError(f"{flag} {path!r} is being written by {who} right now; wait for it "
                          "to finish or give another folder") from None
    try:
        there, _ = owner(path)
        if there is not None and _kind(there) != _kind(verb) and not force:
            raise ConfigError(f"{flag} {path!r} holds the results of phri-cosim {there}"
                              f"{_describe(path)}; phri-cosim {verb} "
                              "would overwrite or mix with them: give another folder, or "
                              "--force to write there anyway")
        if there is None or _kind(there) != _kind(verb) or there != verb:
            _write_owner(path, verb)
        with _held_lock:
            _held[key] = [lock, verb, 1]
        try:
            yield path
        except BaseException:
            if created:  # a verb that failed before writing anything leaves no folder
                _remove_if_bare(path)
            raise
        finally:
            with _held_lock:
                del _held[key]
    finally:
        lock.close()


def _remove_if_bare(path):
    """Remove ``path`` if it holds nothing but the guard's own files."""
    try:
        if set(os.listdir(path)) <= {LOCK_NAME, OWNER_NAME}:
            for name in (LOCK_NAME, OWNER_NAME):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(os.path.join(path, name))
            os.rmdir(path)
    except OSError:
        pass


def _write_owner(path, verb):
    target = os.path.join(path, OWNER_NAME)
    tmp = f"{target}.tmp{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump({"verb": verb}, fh)
            fh.write("\n")
        os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
