"""Reproducible FMU archives: one checkout, one set of bytes (docs/interop.md).

Every archive ``phri-cosim build`` writes goes through :func:`normalize` as its last step:

- the members are written in a fixed order (``modelDescription.xml`` first, then the rest
  sorted by name), each stamped by ``orchestrator.engine.zipstamp.member_info`` (one fixed
  time, permission bits 0644, creator system unix, deflated), as the SSP archives are;
- ``generationDateAndTime`` in ``modelDescription.xml`` is :func:`build_time` of
  ``zipstamp.build_epoch``: the ``SOURCE_DATE_EPOCH`` environment variable (seconds since
  1970, the convention of reproducible-builds.org) when set, else ``FIXED_EPOCH``,
  1980-01-01T00:00:00Z, the earliest time a zip member can carry. The zip members carry
  the same time;
- the pythonfmu FMUs' GUID (pythonfmu draws a new ``uuid1`` per build) is replaced by one
  derived from the content (:func:`content_guid`): a UUID-5 of the SHA-256 over every
  member's name and bytes, the description's GUID and date blanked out. The native FMUs
  already derive theirs from their sources (``orchestrator.fmukit.native.guid_of``) and
  compile it into the binary: :func:`normalize` keeps it (``derive_guid=False``).

Two builds of one source thus give byte-identical FMUs, so a batch that records the FMUs'
SHA-256 sees the same FMUs after a rebuild, and a changed SHA-256 means changed sources.
"""

import hashlib
import os
import re
import time
import uuid
import zipfile
from pathlib import Path

from ..engine.zipstamp import FIXED_EPOCH, ReproducibleError, build_epoch, member_info

__all__ = ["FIXED_EPOCH", "ReproducibleError", "build_epoch", "build_time", "content_guid",
           "normalize"]
DESCRIPTION = "modelDescription.xml"
_GUID = re.compile(rb'(\sguid=")([^"]*)(")')
_DATE = re.compile(rb'(\sgenerationDateAndTime=")([^"]*)(")')


def build_time(epoch):
    """``generationDateAndTime`` of ``epoch`` (UTC, ISO 8601 with a Z)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(epoch))


def content_guid(members):
    """The GUID of an FMU whose members are ``{name: bytes}``: the same content, the same GUID.

    The description enters with its GUID and generation date blanked, so neither feeds back.
    """
    digest = hashlib.sha256()
    for name in sorted(members):
        data = members[name]
        if name == DESCRIPTION:
            data = _DATE.sub(rb"\1\3", _GUID.sub(rb"\1\3", data))
        digest.update(f"{name}\0{len(data)}\0".encode())
        digest.update(data)
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "phri-cosim:" + digest.hexdigest())) + "}"


def _set(pattern, data, value):
    new, count = pattern.subn(lambda m: m.group(1) + value.encode() + m.group(3), data, count=1)
    return new if count else data


def normalize(path, derive_guid=True, epoch=None):
    """Rewrite the FMU at ``path`` in place as described in the module docstring; returns
    its GUID. ``derive_guid``: replace the GUID by :func:`content_guid` (pythonfmu FMUs)."""
    path = Path(path)
    epoch = build_epoch() if epoch is None else epoch
    with zipfile.ZipFile(path) as src:
        members = {info.filename: src.read(info) for info in src.infolist()
                   if not info.is_dir()}
    if DESCRIPTION not in members:
        raise ReproducibleError(f"{path.name} has no {DESCRIPTION}: not an FMU")
    description = _set(_DATE, members[DESCRIPTION], build_time(epoch))
    if derive_guid:
        description = _set(_GUID, description, content_guid(members))
    members[DESCRIPTION] = description
    guid = _GUID.search(description)
    order = [DESCRIPTION] + sorted(name for name in members if name != DESCRIPTION)
    partial = path.with_suffix(".fmu.partial")
    with zipfile.ZipFile(partial, "w") as dst:
        for name in order:
            dst.writestr(member_info(name, epoch), members[name])
    os.replace(partial, path)
    return guid.group(2).decode() if guid else None
