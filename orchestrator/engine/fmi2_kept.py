"""An FMI 2.0 FMU's model description kept between processes, with its extraction-cache
entry.

The records ``fmi2_xml.read`` derives from the modelDescription.xml of an FMU whose bytes
have an entry in the extraction cache (``extract_cache``) are kept as plain data
(``fmi2_xml.to_data``, JSON, ``extract_cache.keep``) under the archive's SHA-256 and the
version of the reader (``fmi2_xml.KEPT_VERSION``), once the bytes they were parsed from
are known to be the entry's modelDescription.xml (:func:`keep`). A later look at an FMU
of the same bytes whose entry matches its manifest builds the same records from them
(:func:`kept`) and parses nothing: its bytes passed the screen (``fmu.fmi_version_of``)
when they were derived. A kept form that is not whole, not of its form or of another
version is derived again; an FMU whose bytes have no checked entry is screened and parsed
as always.
"""

import os

from . import extract_cache, fmi2_xml

KIND = "fmi2-description"  # the extraction cache's name of a kept Description


def kept(path):
    """The ``fmi2_xml.Description`` kept for the FMU ``path``'s bytes, or None: no
    checked entry of them, no description kept, or one that is not whole."""
    try:
        data = extract_cache.kept(KIND, extract_cache.file_sha256(path),
                                  fmi2_xml.KEPT_VERSION)
    except OSError:
        return None
    if data is None:
        return None
    try:
        return fmi2_xml.from_data(data)
    except (ValueError, TypeError, IndexError, KeyError):  # not of its form: derived again
        return None


def pending(md, root, data):
    """What :func:`keep` keeps of ``md``, read from the tree ``root`` parsed from the bytes
    ``data``: ``(data, md's plain data)``, or None when nothing is to be kept (no cache,
    the reader's sources unknown, a tree that is not ``untrusted_xml``'s, or records that
    plain data does not hold exactly)."""
    from .untrusted_xml import Element

    if (fmi2_xml.KEPT_VERSION is None or type(root) is not Element
            or extract_cache.root() is None):
        return None
    try:
        return data, fmi2_xml.to_data(md)
    except TypeError:  # not held by these records exactly: parsed every time
        return None


def keep(sha256, made):
    """Keep ``made`` (:func:`pending`'s) for the FMU of SHA-256 ``sha256`` when the
    extraction cache holds a checked entry of it whose modelDescription.xml has the bytes
    it was derived from. False while there is no such entry yet (it is made when the FMU
    is extracted), True once it is settled (kept, or never: other bytes)."""
    entry = extract_cache.existing(sha256)
    if entry is None:
        return False
    data, plain = made
    try:
        with open(os.path.join(entry, "modelDescription.xml"), "rb") as fh:
            same = fh.read(len(data) + 1) == data
    except OSError:
        return True
    if same:
        extract_cache.keep(KIND, sha256, fmi2_xml.KEPT_VERSION, plain)
    return True
