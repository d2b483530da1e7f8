"""A per-user cache of extracted archives (``.ssp`` and ``.fmu`` files), keyed by content.

A run extracts its system (the ``.ssp``) and each FMU before anything is read. The same
archives come back run after run, so an extraction is kept in the user's cache folder
(``$PHRI_COSIM_EXTRACT_CACHE``, else ``extract/`` in the compiled step loop's cache folder,
``steploop.cache_dir``) under the SHA-256 of the archive's bytes, and a later run of the
same bytes uses it instead of extracting again. The rules (docs/security.md, "Archives"):

- the archive is screened and extracted by ``archive.safe_extract`` as always, into a
  fresh folder beside the entries (``.tmp-...``), which is renamed to its hash only when
  complete: a run never sees a half-written entry, and runs racing to make one each make
  their own and the first rename wins (the others remove theirs and use it);
- the archive is hashed again after its extraction: an archive changed meanwhile makes no
  entry, nor does an extraction that fails (an unsafe or corrupt archive, a full disk):
  then the caller extracts the archive as without the cache, into a temporary folder
  removed at exit, and a bad archive is refused there with the message it always had;
- every entry holds a manifest (``MANIFEST``) of its files with their sizes and
  modification times (and the SHA-256 of each ``.fmu`` it holds, which then is not hashed
  again); before an entry is first used in a process its tree is compared with it, and an
  entry that differs (a file changed, added, removed or truncated: by an FMU writing into
  its own folder, or by hand) is moved aside and made again, so every run starts from the
  archive's files as a fresh extraction would;
- the manifest also lists the archive's member names: an FMU of an entry is screened
  again from it (``fmu._screen_data``: its bytes, of the same SHA-256, passed
  ``archive.check_archive`` when the entry was made; its modelDescription.xml is parsed
  from the entry's file, with the same limits), without opening the archive;
- what a run derives from an entry's files (an FMU's records, an ``.ssp``'s system) is
  kept in ``KEPT`` by :func:`keep`, under the archive's SHA-256 and the version of the
  code that derived it (:func:`code_version`), and :func:`kept` gives it back only while
  that entry matches its manifest; a kept file that is not whole JSON of its form, or of
  another version, is a miss (derived again); at most ``MAX_KEPT`` are kept;
- the cache folder must belong to this user and be writable by no one else (else there is
  no cache);
- at most ``MAX_ENTRIES`` entries are kept: making a new one removes the least recently
  used ones that have not been used for ``PRUNE_AFTER_S`` seconds, and leftovers of
  extractions that died.

``PHRI_COSIM_EXTRACT_CACHE=0`` turns the cache off (every run extracts into a temporary
folder removed at exit). Removing the cache folder is always safe while no run uses it.
"""

import contextlib
import json
import os
import stat
import time

from .paths import real_file

ENV = "PHRI_COSIM_EXTRACT_CACHE"  # a folder, or 0/off/no/false: no cache
MANIFEST = ".phri-cosim-manifest.json"
MAX_ENTRIES = 64
PRUNE_AFTER_S = 3600.0  # an entry used this recently is never pruned
STALE_TMP_S = 3600.0  # an unfinished extraction this old belongs to a process that died

DIGESTS = ".digests"  # the files' digests kept between processes, a file each (file_sha256)
MAX_DIGESTS = 256
RACY_S = 2.0  # a file changed this recently may change again within its ctime's tick

KEPT = ".kept"  # what a run derives from an entry's files (keep, kept), a file each
MAX_KEPT = 256
MAX_KEPT_BYTES = 64 * 2**20

_digests = {}  # (path, size, mtime_ns, inode) -> SHA-256 hex, this process's
_checked = {}  # entry folder -> the manifest checked once in this process
_member_names = {}  # entry folder -> its archive's member names (a checked manifest's)


def file_sha256(path):
    """SHA-256 (hex) of the file ``path``, computed once per process per version of the
    file (its size, modification time and inode), or known from a checked manifest, or
    from the cache folder's ``DIGESTS``: a file's digest is kept there (in a file of its
    own, named by the hash of the file's real path: a run reads the one it needs) with its
    size, modification time, inode and change time (``st_ctime_ns``, which every write and
    every change of the other three moves, and no one can set back), only when its change
    time was ``RACY_S`` old when it was hashed and the file did not change while it was
    read, and used only while all four match; at most ``MAX_DIGESTS`` are kept."""
    real, st = real_file(path)
    key = (real, st.st_size, st.st_mtime_ns, st.st_ino)
    known = _digests.get(key)
    if known is not None:
        return known
    version = [st.st_size, st.st_mtime_ns, st.st_ino, st.st_ctime_ns]
    base = root()
    stored = _stored_digest(base, real) if base is not None else None
    if isinstance(stored, list) and len(stored) == 5 and stored[:4] == version \
            and isinstance(stored[4], str):
        _digests[key] = stored[4]
        return stored[4]
    import hashlib  # OpenSSL's: faster for a whole archive

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(2**20), b""):
            h.update(chunk)
    _digests[key] = digest = h.hexdigest()
    after = os.stat(path)
    if (base is not None and time.time() - st.st_ctime > RACY_S
            and [after.st_size, after.st_mtime_ns, after.st_ino, after.st_ctime_ns] == version):
        _store_digest(base, real, [*version, digest])
    return digest


def _digest_file(base, real):
    from .digest import sha256

    return os.path.join(base, DIGESTS, sha256(os.fsencode(real)).hexdigest()[:32] + ".json")


def _stored_digest(base, real):
    """[size, mtime_ns, inode, ctime_ns, digest] kept for the file ``real``, or None."""
    try:
        with open(_digest_file(base, real), encoding="utf-8") as fh:
            kept = json.load(fh)
    except (OSError, ValueError):
        return None
    return kept.get("version") if isinstance(kept, dict) and kept.get("path") == real else None


def _store_digest(base, real, value):
    """Keep ``real``'s digest (``value``: [size, mtime_ns, inode, ctime_ns, digest]); the
    oldest go beyond ``MAX_DIGESTS``."""
    if private_folder(os.path.join(base, DIGESTS)) is not None:
        _write_bounded(_digest_file(base, real), json.dumps({"path": real, "version": value}),
                       MAX_DIGESTS)


def _write_bounded(path, text, most):
    """:func:`write_file` of ``path``, in a folder of at most ``most`` ``.json`` files: the
    oldest (by modification time) go beyond it. True if it was written."""
    if not write_file(path, text):
        return False
    folder = os.path.dirname(path)
    try:
        names = [n for n in os.listdir(folder) if n.endswith(".json")]
    except OSError:
        return True
    if len(names) <= most:
        return True
    aged = []
    for name in names:
        with contextlib.suppress(OSError):
            aged.append((os.stat(os.path.join(folder, name)).st_mtime_ns, name))
    for _, name in sorted(aged)[:max(0, len(aged) - most)]:
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(folder, name))
    return True


def code_version(fmt, module_file, *siblings):
    """The version of the code that derives a kept form, for :func:`keep` and :func:`kept`:
    ``[fmt, [path, size, mtime_ns], ...]`` of ``module_file`` (a module's ``__file__``) and
    of the files ``siblings`` in its folder, as they are when it is called (at the import
    of the module that derives the data: the code that runs), or None where one cannot be
    found (then nothing is kept). These are what Python's own bytecode cache compares (the
    size and the whole seconds), so a kept form is stale whenever that bytecode is."""
    folder = os.path.dirname(os.path.abspath(module_file))
    version = [fmt]
    for path in (os.path.abspath(module_file),
                 *(os.path.join(folder, name) for name in siblings)):
        try:
            st = os.stat(path)
        except OSError:
            return None
        version.append([path, st.st_size, st.st_mtime_ns])
    return version


def _kept_file(base, kind, sha256):
    return os.path.join(base, KEPT, f"{kind}-{sha256}.json")


def kept(kind, sha256, version):
    """The data :func:`keep` kept as ``kind`` for the archive of SHA-256 ``sha256`` and
    this ``version`` of the code that derived it, or None: no such data, another version,
    a file that is not whole JSON of that form or larger than ``MAX_KEPT_BYTES`` (then it
    is derived again), or no entry of that archive that matches its manifest (only data
    derived from a checked entry is used)."""
    base = root()
    if version is None or base is None or existing(sha256) is None:
        return None
    try:
        with open(_kept_file(base, kind, sha256), "rb") as fh:
            if os.fstat(fh.fileno()).st_size > MAX_KEPT_BYTES:
                return None
            found = json.loads(fh.read())
    except (OSError, ValueError, RecursionError):  # RecursionError: nested too deep
        return None
    if (isinstance(found, dict) and found.get("kind") == kind
            and found.get("sha256") == sha256 and found.get("version") == version):
        return found.get("data")
    return None


def keep(kind, sha256, version, data):
    """Keep ``data`` (JSON: what ``version`` of some code derived from the files of the
    entry of the archive of SHA-256 ``sha256``) for :func:`kept`, when that entry exists
    and matches its manifest; at most ``MAX_KEPT`` are kept (the oldest go) and none over
    ``MAX_KEPT_BYTES``. True if it was kept."""
    base = root()
    if version is None or base is None or existing(sha256) is None:
        return False
    try:
        text = json.dumps({"kind": kind, "sha256": sha256, "version": version, "data": data},
                          separators=(",", ":"))
    except (TypeError, ValueError):
        return False
    if len(text) > MAX_KEPT_BYTES or private_folder(os.path.join(base, KEPT)) is None:
        return False
    return _write_bounded(_kept_file(base, kind, sha256), text, MAX_KEPT)


def write_file(path, text):
    """Write ``text`` to the cache file ``path`` atomically (a racing process reads the old
    or the new file whole); True if it was written. A cache may fail to keep something: an
    error leaves no file behind and is not raised."""
    tmp = f"{path}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
        return True
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        return False


_roots = {}  # the environment root() read -> the folder it chose, this process's


def root():
    """The cache folder, or None (turned off, not creatable, or not safely this user's).
    Chosen once per process for the same environment; its owner and mode are checked
    (one ``stat``) at every call, and a folder gone since is made again."""
    env = (os.environ.get(ENV), os.environ.get("PHRI_COSIM_CACHE"),
           os.environ.get("XDG_CACHE_HOME"), os.environ.get("HOME"))
    known = _roots.get(env)
    if known is not None:
        try:
            if _safe(os.stat(known)):
                return known
        except OSError:
            pass
    chosen = _choose()
    if chosen is not None:
        _roots[env] = chosen
    return chosen


def _safe(st):
    return st.st_uid == os.getuid() and not st.st_mode & 0o022 and stat.S_ISDIR(st.st_mode)


def _choose():
    chosen = os.environ.get(ENV, "").strip()
    if chosen.lower() in ("0", "off", "no", "false") or not hasattr(os, "getuid"):
        return None  # off, or no owner to check (Windows)
    if not chosen:
        from .steploop import cache_folder

        base = cache_folder()
        if base is None:
            return None
        chosen = os.path.join(base, "extract")
    return private_folder(chosen)


def private_folder(path):
    """``path``, made (mode 0700) if missing, when it is a directory of this user that
    no one else may write to; else None (another user could plant or change entries)."""
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.stat(path)
    except OSError:
        return None
    return path if _safe(st) else None


def _usable(entry):
    """Whether the cache's ``entry`` matches its manifest: checked once per process."""
    if entry in _checked or _valid(entry):
        _checked[entry] = True
        return True
    return False


def existing(sha256):
    """The cache's entry of the archive of SHA-256 ``sha256`` if there is one that matches
    its manifest, else None (nothing is extracted)."""
    base = root()
    if base is None:
        return None
    entry = os.path.join(base, sha256)
    return entry if _usable(entry) else None


def member_names(entry):
    """The member names of the archive ``entry`` (a checked entry) was extracted from, as
    ``ZipFile.namelist()`` gave them when it was made (None for an entry not checked)."""
    return _member_names.get(entry)


def extracted(archive, sha256):
    """The folder holding ``archive`` (of SHA-256 ``sha256``) extracted, from the cache
    (made now when missing or not matching its manifest), or None: no cache, the archive
    changed while it was extracted, or its extraction failed (an unsafe or corrupt
    archive, a full disk). Then the caller extracts it as without the cache, and a bad
    archive is refused there, with the message it always had."""
    base = root()
    if base is None:
        return None
    entry = os.path.join(base, sha256)
    if _usable(entry):
        _touch(entry)
        return entry
    if os.path.lexists(entry):  # an entry that does not match its manifest: aside, again
        _discard(base, entry)
    from .errors import SystemDescriptionError

    try:
        made = _make(base, archive, sha256)
    except (SystemDescriptionError, OSError):
        # the caller extracts it as without the cache: a bad archive is refused there with
        # the same message, and one the cache's folder could not hold (a full disk) runs
        return None
    if made is not None and _valid(made):  # its .fmu digests become known
        _checked[made] = True
        return made
    return None


def _valid(entry):
    """Whether ``entry``'s tree holds exactly the files its manifest lists, with their
    sizes and modification times; the digests it records for its ``.fmu`` files become
    known."""
    try:
        with open(os.path.join(entry, MANIFEST), encoding="utf-8") as fh:
            manifest = json.load(fh)
        files = manifest["files"]
        digests = manifest.get("digests", {})
        names = manifest["names"]  # an entry made before they were recorded: made again
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            return False
        found = _tree(entry)
        if found.keys() != files.keys():
            return False
        for rel, (size, mtime_ns) in files.items():
            st = found[rel]
            if st is None or st.st_size != size or st.st_mtime_ns != mtime_ns:
                return False
        # its tree is regular files in folders (no link: that would be no match above), so
        # the real path of a file in it is the entry's real path joined with its own
        real_entry = os.path.realpath(entry) if digests else entry
        seen = [((os.path.join(real_entry, rel), found[rel].st_size,
                  found[rel].st_mtime_ns, found[rel].st_ino), digest)
                for rel, digest in digests.items()]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    _digests.update(seen)
    _member_names[entry] = frozenset(names)
    return True


def _tree(folder):
    """{path relative to ``folder``: its lstat, None for what is not a regular file} of
    everything under ``folder`` but the manifest and the folders themselves."""
    out = {}
    stack = [""]
    while stack:
        rel_dir = stack.pop()
        with os.scandir(os.path.join(folder, rel_dir)) as it:
            for e in it:
                rel = os.path.join(rel_dir, e.name) if rel_dir else e.name
                if e.is_dir(follow_symlinks=False):
                    stack.append(rel)
                elif rel != MANIFEST:
                    st = e.stat(follow_symlinks=False)
                    out[rel] = st if stat.S_ISREG(st.st_mode) else None
    return out


def _touch(entry):
    with contextlib.suppress(OSError):
        os.utime(entry)  # its last use, for pruning


def _make(base, archive, sha256):
    """Extract ``archive`` into a fresh folder and rename it to ``base/sha256``; the entry
    (this one or a racing process's), or None when the archive changed meanwhile."""
    from .archive import safe_extract

    _prune(base)
    tmp = os.path.join(base, f".tmp-{sha256[:16]}-{os.getpid()}-{os.urandom(4).hex()}")
    try:
        safe_extract(archive, tmp)
        files, digests = {}, {}
        for rel, st in _tree(tmp).items():
            if st is None:  # safe_extract writes regular files only
                return None
            files[rel] = [st.st_size, st.st_mtime_ns]
            if rel.lower().endswith(".fmu"):
                digests[rel] = file_sha256(os.path.join(tmp, rel))
        import zipfile  # a cache miss: safe_extract has imported it

        with zipfile.ZipFile(archive) as zf:
            names = zf.namelist()
        with open(os.path.join(tmp, MANIFEST), "w", encoding="utf-8") as fh:
            json.dump({"archive_sha256": sha256, "files": files, "digests": digests,
                       "names": names}, fh)
        _digests.pop(_key_of(archive), None)
        if file_sha256(archive) != sha256:  # changed while it was extracted: no entry
            return None
        try:
            os.rename(tmp, os.path.join(base, sha256))
        except OSError:  # a racing process made it first: use theirs if it is whole
            entry = os.path.join(base, sha256)
            return entry if _valid(entry) else None
        return os.path.join(base, sha256)
    finally:
        if os.path.lexists(tmp):
            _remove(tmp)


def _key_of(path):
    try:
        real, st = real_file(path)
    except OSError:
        return None
    return (real, st.st_size, st.st_mtime_ns, st.st_ino)


def _remove(path):
    import shutil

    shutil.rmtree(path, ignore_errors=True)


def _discard(base, entry):
    """Move ``entry`` aside (atomically: no run finds it half removed) and remove it."""
    aside = os.path.join(base, f".tmp-discarded-{os.getpid()}-{os.urandom(4).hex()}")
    try:
        os.rename(entry, aside)
    except OSError:
        return
    _remove(aside)


def _prune(base):
    """Keep at most ``MAX_ENTRIES - 1`` entries before a new one (the least recently used
    go, unless used within ``PRUNE_AFTER_S``), and remove extractions that died."""
    now = time.time()
    try:
        names = os.listdir(base)
    except OSError:
        return
    entries = []
    for name in names:
        path = os.path.join(base, name)
        try:
            mtime = os.lstat(path).st_mtime
        except OSError:
            continue
        if name.startswith(".tmp-"):
            if now - mtime > STALE_TMP_S:
                _remove(path)
        elif not name.startswith("."):  # a dot-name is no entry (DIGESTS, startup_cache's)
            entries.append((mtime, path))
    entries.sort()
    for mtime, path in entries[:max(0, len(entries) - (MAX_ENTRIES - 1))]:
        if now - mtime > PRUNE_AFTER_S:
            _discard(base, path)
