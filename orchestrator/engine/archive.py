"""Untrusted archives (``.ssp`` and ``.fmu`` files), checked before and while they are read.

``check_archive`` decides from the central directory alone: no absolute names, no
``..``, no links or special files, no file/directory clashes, a bounded number of
members and bytes, no zip bomb (a per-member and, above ``MIN_BOMB_BYTES``, a
whole-archive compression ratio). ``safe_extract`` extracts what passed into a folder
and checks again, member by member, that what it writes resolves inside that folder;
a corrupt member is refused and the partial extraction removed. See docs/security.md.
"""

import os
import stat
import zipfile
import zlib
from pathlib import Path

from .errors import SystemDescriptionError

MAX_ARCHIVE_MEMBERS = 10_000
MAX_ARCHIVE_BYTES = 2 * 2**30
MAX_COMPRESSION_RATIO = 200
MIN_BOMB_BYTES = 64 * 2**20  # the whole-archive ratio applies above this size


def _member_problem(info):
    name = info.filename
    if "\x00" in name:
        return "contains a NUL byte"
    norm = name.replace("\\", "/")
    if norm.startswith("/") or (len(norm) > 1 and norm[1] == ":"):
        return "is an absolute path"
    if any(part == ".." for part in norm.split("/")):
        return "contains '..'"
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        return "is a symbolic link"
    if stat.S_IFMT(mode) and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        return "is not a regular file or directory"
    return None


def _open_zip(archive):
    try:
        return zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as exc:
        raise SystemDescriptionError(f"{archive}: not a readable zip archive ({exc})") from None


def check_archive(zf, archive):
    """The members of open zip ``zf`` if it is safe to extract (else SystemDescriptionError).

    Everything is decided from the central directory, before a byte is written:
    absolute paths, ``..`` components, links and special files, duplicate names
    (case-insensitive), a member whose name is also a directory of other members,
    more than ``MAX_ARCHIVE_MEMBERS`` members, more than ``MAX_ARCHIVE_BYTES``
    uncompressed, and zip bombs: one member above 1 MiB, or the whole archive
    above ``MIN_BOMB_BYTES``, expanding more than ``MAX_COMPRESSION_RATIO`` times.
    The declared sizes are binding: zipfile stops reading a member at its declared
    size and checks its CRC, so a member cannot expand beyond what is checked here.
    """
    infos = zf.infolist()
    if len(infos) > MAX_ARCHIVE_MEMBERS:
        raise SystemDescriptionError(
            f"{archive}: {len(infos)} members, more than the limit of {MAX_ARCHIVE_MEMBERS}")
    total = compressed = 0
    seen, files, dirs = set(), {}, set()
    for info in infos:
        problem = _member_problem(info)
        if problem:
            raise SystemDescriptionError(
                f"{archive}: refusing to extract member {info.filename!r}: it {problem}")
        norm = info.filename.replace("\\", "/")
        key = norm.rstrip("/").lower()
        if key in seen:
            raise SystemDescriptionError(
                f"{archive}: duplicate member {info.filename!r}")
        seen.add(key)
        parts = [p for p in key.split("/") if p not in ("", ".")]
        dirs.update("/".join(parts[:i]) for i in range(1, len(parts)))
        if not info.is_dir():
            files["/".join(parts)] = info.filename
        total += info.file_size
        compressed += info.compress_size
        if info.compress_size and info.file_size / info.compress_size > MAX_COMPRESSION_RATIO \
                and info.file_size > 2**20:
            raise SystemDescriptionError(
                f"{archive}: member {info.filename!r} expands {info.file_size} bytes from "
                f"{info.compress_size} (ratio above {MAX_COMPRESSION_RATIO}): refusing")
    for key in sorted(dirs & set(files)):
        child = next(i.filename for i in infos
                     if i.filename.replace("\\", "/").lower().startswith(key + "/"))
        raise SystemDescriptionError(
            f"{archive}: member {child!r} cannot be extracted: {files[key]!r} is a file")
    if total > MAX_ARCHIVE_BYTES:
        raise SystemDescriptionError(
            f"{archive}: {total} bytes uncompressed, more than the limit of "
            f"{MAX_ARCHIVE_BYTES}")
    if total > MIN_BOMB_BYTES and total > MAX_COMPRESSION_RATIO * max(compressed, 1):
        raise SystemDescriptionError(
            f"{archive}: the archive expands to {total} bytes from {compressed} (ratio above "
            f"{MAX_COMPRESSION_RATIO}): refusing")
    return infos


def read_member(zf, info, archive, limit=None):
    """The bytes of one member (a corrupt member is a SystemDescriptionError)."""
    if limit is not None and info.file_size > limit:
        raise SystemDescriptionError(
            f"{archive}: member {info.filename!r} is {info.file_size} bytes, more than the "
            f"limit of {limit}")
    try:
        return zf.read(info)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError,
            RuntimeError) as exc:
        raise SystemDescriptionError(
            f"{archive}: member {info.filename!r} is corrupt ({exc})") from None


def safe_extract(archive, dest):
    """Extract a zip archive into ``dest``, refusing unsafe or oversized content.

    What is refused is listed in ``check_archive``; a member whose data is corrupt
    (bad CRC, truncated or undecodable stream) is refused while extracting, and then
    everything extracted so far is removed again. Nothing is written outside ``dest``.
    """
    import shutil  # not on the path of a run whose archives are in the extraction cache

    archive = Path(archive)
    dest = Path(dest)
    with _open_zip(archive) as zf:
        infos = check_archive(zf, archive)
        created = not dest.exists()
        dest.mkdir(parents=True, exist_ok=True)
        root = dest.resolve()
        before = set(os.listdir(root))
        try:
            for info in infos:
                target = (root / info.filename.replace("\\", "/")).resolve()
                if root != target and root not in target.parents:
                    raise SystemDescriptionError(
                        f"{archive}: member {info.filename!r} would land outside {dest}")
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                try:
                    with zf.open(info) as src, open(target, "wb") as out:
                        shutil.copyfileobj(src, out, 2**20)
                except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError,
                        RuntimeError) as exc:
                    raise SystemDescriptionError(
                        f"{archive}: member {info.filename!r} is corrupt ({exc})") from None
                except OSError as exc:
                    raise SystemDescriptionError(
                        f"{archive}: member {info.filename!r} cannot be extracted to {dest} "
                        f"({exc.strerror or exc})") from None
        except BaseException:
            if created:
                shutil.rmtree(dest, ignore_errors=True)
            else:  # only what this extraction added
                for name in set(os.listdir(root)) - before:
                    entry = root / name
                    if entry.is_dir() and not entry.is_symlink():
                        shutil.rmtree(entry, ignore_errors=True)
                    else:
                        entry.unlink(missing_ok=True)
            raise
    return dest
