"""SHA-256 of short data without OpenSSL.

``hashlib`` loads OpenSSL's library (``_hashlib``), about 3.5 ms of a command-line run's
start; the interpreter's own implementation (``_sha256``) loads nothing and is as fast for
the short texts a run hashes (its identity, a scenario, the step loop's source). A whole
archive is hashed with ``hashlib`` (``extract_cache.file_sha256``), where OpenSSL is about
ten times faster.
"""


def sha256(data=b""):
    """A SHA-256 hash object of ``data`` (``hashlib.sha256``'s interface): ``_sha256``'s,
    or ``hashlib``'s where the interpreter has no ``_sha256``."""
    try:
        from _sha256 import sha256 as make
    except ImportError:  # pragma: no cover - CPython builds it by default
        from hashlib import sha256 as make
    return make(data)
