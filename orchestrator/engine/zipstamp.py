"""Reproducible zip members: one time, one mode, one creator system for every archive we write.

The FMUs ``phri-cosim build`` writes (``orchestrator.fmukit.reproducible``) and the SSP
archives ``phri-cosim run --export-ssp`` and ``write_ssp`` write stamp every member with
:func:`member_info`, so the same content gives the same bytes (docs/interop.md,
"Reproducible builds"):

- the time is :func:`build_epoch`: the ``SOURCE_DATE_EPOCH`` environment variable (seconds
  since 1970, the convention of reproducible-builds.org) when set, else ``FIXED_EPOCH``,
  1980-01-01T00:00:00Z, the earliest time a zip member can carry;
- the permission bits are 0644, the creator system unix, the compression deflate.
"""

import os
import time

from .errors import ConfigError

FIXED_EPOCH = 315532800  # 1980-01-01T00:00:00Z: the zip format's earliest date


class ReproducibleError(ConfigError):
    """A bad ``SOURCE_DATE_EPOCH``, or an archive that cannot be normalised."""


def build_epoch(environ=None):
    """Seconds since 1970 stamped into an archive: ``SOURCE_DATE_EPOCH`` or ``FIXED_EPOCH``."""
    value = (os.environ if environ is None else environ).get("SOURCE_DATE_EPOCH", "").strip()
    if not value:
        return FIXED_EPOCH
    try:
        epoch = int(value)
    except ValueError:
        raise ReproducibleError(f"SOURCE_DATE_EPOCH={value!r} is not a whole number of seconds "
                                "since 1970; unset it or give e.g. "
                                "SOURCE_DATE_EPOCH=$(git log -1 --format=%ct)") from None
    return max(epoch, FIXED_EPOCH)  # a zip member cannot be dated before 1980


def member_info(name, epoch):
    """The ``ZipInfo`` of member ``name``: time ``epoch`` (UTC), mode 0644, unix, deflated."""
    import zipfile  # an archive is being written: not on a run's path

    info = zipfile.ZipInfo(name, time.gmtime(epoch)[:6])
    info.compress_type = zipfile.ZIP_DEFLATED
    info.create_system = 3  # unix, whatever the writing system
    info.external_attr = 0o100644 << 16
    return info
