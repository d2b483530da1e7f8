"""``untrusted_xml.parse_xml_bytes``: a document that declares no entity is read in one
expat pass into the tree defusedxml's parser builds (and ElementTree's C parser); every
entity declaration and external reference is refused as defusedxml refuses it, and a
malformed document gets defusedxml's message. The tree's read API against ElementTree's:
``tests/test_untrusted_xml_tree.py``."""

import xml.etree.ElementTree as ET
import zipfile

import pytest
from defusedxml import DefusedXmlException
from defusedxml import ElementTree as DefusedET

from orchestrator.engine import ssp, untrusted_xml
from orchestrator.engine.errors import SystemDescriptionError
from orchestrator.study.data import SSP


def _defused(data):
    return DefusedET.fromstring(data, forbid_dtd=False, forbid_entities=True,
                                forbid_external=True)


def _shape(e):
    """An element's tree as plain data: tag, attributes in order, text, tail, children."""
    return (e.tag, list(e.attrib.items()), e.text, e.tail, [_shape(c) for c in e])


def _shipped_documents():
    with zipfile.ZipFile(SSP) as zf:
        docs = [zf.read(ssp.SSD_NAME)]
        for name in zf.namelist():
            if name.endswith(".fmu"):
                with zf.open(name) as fh, zipfile.ZipFile(fh) as fmu:
                    docs.append(fmu.read("modelDescription.xml"))
    return docs


ORDINARY = [
    b'<?xml version="1.0" encoding="UTF-8"?>\n<a x="1" b="2">t<!-- c --><b>&lt;&#233;</b>'
    b"tail<![CDATA[<raw>]]></a>",
    '<?xml version="1.0" encoding="ISO-8859-1"?><a n="\xe9"/>'.encode("latin-1"),
    b'<!DOCTYPE a [<!ELEMENT a ANY>]><a xmlns="urn:x" xmlns:p="urn:p"><p:b p:c="d"/></a>',
    b"<?pi data?><a>\n  <b/>\n</a>",
]


@pytest.mark.parametrize("data", [*ORDINARY, *_shipped_documents()])
def test_the_tree_is_defusedxmls(data):
    assert untrusted_xml._tree(data) is not None
    ours = untrusted_xml.parse_xml_bytes(data, "doc")
    assert isinstance(ours, untrusted_xml.Element)  # not defusedxml's (an ET element)
    assert _shape(ours) == _shape(_defused(data)) == _shape(ET.fromstring(data))


HOSTILE = [
    b'<!DOCTYPE a [<!ENTITY e "x">]><a>&e;</a>',  # an internal entity
    b'<!DOCTYPE a [<!ENTITY e "x">]><a/>',  # declared, never used
    b'<!DOCTYPE a [<!ENTITY % p "x">]><a/>',  # a parameter entity
    b'<!DOCTYPE a [<!ENTITY e SYSTEM "file:///etc/hostname">]><a>&e;</a>',  # external
    b'<!DOCTYPE a [<!NOTATION n SYSTEM "x"><!ENTITY e SYSTEM "y" NDATA n>]><a/>',  # unparsed
]


@pytest.mark.parametrize("data", HOSTILE)
def test_entities_and_external_references_are_refused_as_defusedxml_refuses_them(data):
    assert untrusted_xml._tree(data) is None
    with pytest.raises(DefusedXmlException) as defused:
        _defused(data)
    with pytest.raises(SystemDescriptionError, match="declares XML entities") as ours:
        untrusted_xml.parse_xml_bytes(data, "doc")
    assert f"{type(defused.value).__name__}: {defused.value}" in str(ours.value)


@pytest.mark.parametrize("data", [b"<a><b></a>", b"<a>&undefined;</a>", b"<p:a/>", b"",
                                  b"<a/><b/>",
                                  # an entity a DTD expat does not read might define: expat
                                  # lets it pass, ElementTree's parsers do not
                                  b'<!DOCTYPE a SYSTEM "a.dtd"><a>&e;</a>'])
def test_a_malformed_document_gets_defusedxmls_message(data):
    assert untrusted_xml._tree(data) is None
    with pytest.raises(ET.ParseError) as defused:
        _defused(data)
    with pytest.raises(SystemDescriptionError) as ours:
        untrusted_xml.parse_xml_bytes(data, "doc")
    assert str(ours.value) == f"doc: not well-formed XML ({defused.value})"


def test_an_unknown_encoding_gets_defusedxmls_message():
    data = b'<?xml version="1.0" encoding="no-such-codec"?><a/>'
    assert untrusted_xml._tree(data) is None
    with pytest.raises(LookupError) as defused:
        _defused(data)
    with pytest.raises(SystemDescriptionError) as ours:
        untrusted_xml.parse_xml_bytes(data, "doc")
    assert str(ours.value) == f"doc: not well-formed XML ({defused.value})"
