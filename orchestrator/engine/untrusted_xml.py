"""Untrusted XML (SSD, SSV, FMUs' modelDescription.xml) parsed with defusedxml's refusals.

Entity declarations are what entity-expansion ("billion laughs") and external entity
(XXE) attacks need; SSP and FMI files never need them, so any is refused, as is a file
larger than ``MAX_XML_BYTES``. See docs/security.md.
"""

import contextlib
import os
import xml.etree.ElementTree as ET

from .errors import SystemDescriptionError
from .paths import pure

MAX_XML_BYTES = 16 * 2**20


class _Refused(Exception):
    """An entity declaration or an external reference met by :func:`_declares_none`."""


def _refuse(*args):
    raise _Refused


def _declares_none(data):
    """True when ``data`` is well-formed XML that declares no entity (parsed or not) and
    refers to no external entity: expat in C with only the handlers defusedxml's parser
    refuses these with (``forbid_entities``, ``forbid_external``) and no handler per
    element."""
    import pyexpat  # xml.parsers.expat's module itself, which ElementTree's C parser loaded

    parser = pyexpat.ParserCreate()
    parser.EntityDeclHandler = parser.UnparsedEntityDeclHandler = _refuse
    parser.ExternalEntityRefHandler = _refuse
    try:
        parser.Parse(data, True)
    except (_Refused, pyexpat.ExpatError, LookupError, UnicodeError, ValueError, TypeError):
        return False
    return True


def parse_xml_bytes(data, where):
    """Parse untrusted XML: no DTD entities, no external references (defusedxml).

    Entity declarations are what entity-expansion ("billion laughs") and external
    entity (XXE) attacks need; SSP and FMI files never need them, so any is refused.

    A document that :func:`_declares_none` is then parsed by ElementTree's parser in C
    (defusedxml's calls Python for every element, several times slower); every other
    one, and one the C parser refuses, by defusedxml's, which refuses it as before, with
    the same message.
    """
    if _declares_none(data):
        with contextlib.suppress(ET.ParseError, LookupError, UnicodeError, ValueError):
            return ET.fromstring(data)
    from defusedxml import DefusedXmlException  # with its own, pure-Python ElementTree
    from defusedxml import ElementTree as DefusedET

    try:
        return DefusedET.fromstring(data, forbid_dtd=False, forbid_entities=True,
                                    forbid_external=True)
    except DefusedXmlException as exc:
        raise SystemDescriptionError(
            f"{where}: declares XML entities (DTD), which are refused: entity expansion and "
            f"external references are not allowed ({type(exc).__name__}: {exc})") from None
    except ET.ParseError as exc:
        raise SystemDescriptionError(f"{where}: not well-formed XML ({exc})") from None
    except (LookupError, UnicodeError, ValueError) as exc:  # e.g. encoding="no-such-codec"
        raise SystemDescriptionError(f"{where}: not well-formed XML ({exc})") from None


def parse_xml_file(path):
    """:func:`parse_xml_bytes` of the file ``path``, at most ``MAX_XML_BYTES`` of it."""
    path = pure(path)
    try:
        size = os.stat(path).st_size
        if size > MAX_XML_BYTES:
            raise SystemDescriptionError(f"{path}: {size} bytes, more than {MAX_XML_BYTES}")
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise SystemDescriptionError(f"cannot read {path}: {exc.strerror}") from None
    return parse_xml_bytes(data, str(path))
