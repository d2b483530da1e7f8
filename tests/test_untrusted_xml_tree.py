"""``untrusted_xml``'s own tree (``untrusted_xml.Element``, built in the one expat pass)
against ElementTree's, on the files phri-cosim reads and on namespaced variants of them:
the same tags, attributes, text and tails, and the same answers from the read API the
readers use (get, keys, items, len, indexing, iteration, find, findall, iterfind, iter).
The refusals and the messages of hostile and malformed documents: ``tests/test_ssp_xml.py``."""

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from orchestrator.engine import fmi2_xml, ssp, untrusted_xml
from orchestrator.study.data import SSP

ROOT = Path(__file__).resolve().parent.parent
SSD_NS = ssp.SSD_NS


def _shape(e):
    """An element's tree as plain data: tag, attributes in order, text, tail, children."""
    return (e.tag, list(e.attrib.items()), e.text, e.tail, [_shape(c) for c in e])


def _places(ours, theirs):
    """{id(our element): ElementTree's element at the same place in its tree}, and our
    elements, found through the children of each (not through ``iter``, which is tested)."""
    places, elements, stack = {}, [], [(ours, theirs)]
    while stack:
        a, b = stack.pop()
        assert len(a) == len(b) and a.tag == b.tag
        places[id(a)] = b
        elements.append(a)
        stack.extend(zip(a, b, strict=True))
    assert len(elements) == sum(1 for _ in theirs.iter())
    return places, elements


def _paths(elem):
    """Paths below ``elem`` of the kinds the readers use: each child's tag, child/grandchild
    and child/grandchild/great-grandchild tags, ``*`` steps, and tags nothing has."""
    paths = {"*", "*/*", "NoSuchTag", f"{{{SSD_NS}}}NoSuchTag"}
    for c in elem:
        paths |= {c.tag, f"{c.tag}/*", f"*/{c.tag}", f"{c.tag}/NoSuchTag"}
        for g in c:
            paths.add(f"{c.tag}/{g.tag}")
            paths |= {f"{c.tag}/{g.tag}/{x.tag}" for x in g}
    return paths


def _documents(built):
    """{name: bytes}: every FMU's modelDescription.xml of the session's build, the shipped
    SSP's SSD, examples/closed_loop.ssd, and the SSD and SSV files write_ssp writes."""
    docs = {}
    for role, path in sorted(built.items()):
        if str(path).endswith(".fmu"):
            with zipfile.ZipFile(path) as zf:
                docs[f"{role}:modelDescription.xml"] = zf.read("modelDescription.xml")
    with zipfile.ZipFile(SSP) as zf:
        docs["shipped SSD"] = zf.read(ssp.SSD_NAME)
    docs["closed_loop.ssd"] = (ROOT / "examples" / "closed_loop.ssd").read_bytes()
    return docs


@pytest.fixture(scope="module")
def documents(_built_all, tmp_path_factory):
    docs = _documents(_built_all)
    system = ssp.read_system(SSP, resolve=False)
    for comp in system.components.values():  # write_ssp without FMUs needs no resolution
        comp.parameters = comp.parameters or {"k": ssp.Parameter("k", "Real", 0.1)}
    folder = tmp_path_factory.mktemp("ssp")
    for ssv in (True, False):  # the bindings in .ssv files, and inline in the SSD
        out = folder / f"written_{ssv}.ssp"
        ssp.write_ssp(system, out, include_fmus=False, ssv=ssv)
        with zipfile.ZipFile(out) as zf:
            zf.extractall(folder / f"ssv_{ssv}")
            for name in zf.namelist():
                docs[f"written{' (ssv)' if ssv else ''} {name}"] = zf.read(name)
    docs["written folder"] = folder / "ssv_True"
    assert sum(name.endswith(".ssv") for name in docs) >= 2
    assert sum("modelDescription" in name for name in docs) >= 6
    return docs


def _namespaced_variants(ssd):
    """The SSD ``ssd`` (bytes with the prefixes ssd, ssc, ssv, osp) with other prefixes, and
    with the SSD namespace as the default namespace (no prefix on its elements)."""
    other = ssd
    for prefix, new in ((b"ssd", b"d"), (b"ssc", b"cmn"), (b"ssv", b"pv"), (b"osp", b"o")):
        other = other.replace(b"<" + prefix + b":", b"<" + new + b":").replace(
            b"</" + prefix + b":", b"</" + new + b":").replace(
            b"xmlns:" + prefix + b"=", b"xmlns:" + new + b"=")
    default = ssd.replace(b"<ssd:", b"<").replace(b"</ssd:", b"</").replace(
        b"xmlns:ssd=", b"xmlns=")
    assert other != ssd and default != ssd and b"<ssd:" not in default
    return {"other prefixes": other, "default namespace": default}


MIXED = [
    # text, tails, whitespace and CDATA around comments and processing instructions
    b'<?xml version="1.0"?>\n<!-- before --><a>\n  <b> x </b>  <!-- c -->\n  tail '
    b"<![CDATA[ <raw> & ]]>\n  <?pi data?>more<c/><![CDATA[]]></a>\n<!-- after -->\n",
    # character references, attribute-value normalisation, entities of XML itself
    b'<a v="1&#10;2&#9;3\n4" w="&lt;&amp;&gt;&quot;&apos;">&#233;&#x1F600;&amp;</a>',
    # namespaced attributes, xml:lang, a default namespace changed on a child, DTD defaults
    b'<!DOCTYPE r [<!ATTLIST r d CDATA "dv">]><r xmlns="urn:a" xmlns:p="urn:p" p:x="1" y="2"'
    b' xml:lang="en"><p:c p:y="3" z="4"/><n xmlns="urn:b"><m/></n><u xmlns=""/></r>',
    "<?xml version='1.0' encoding='UTF-16'?><a b='\u00e9'>\u20ac</a>".encode("utf-16"),
    "<?xml version='1.0' encoding='ISO-8859-1'?><a b='\xe9'>\xfc</a>".encode("latin-1"),
    b"<?xml version='1.0' encoding='cp1252'?><a>\x80</a>",  # an encoding Python decodes
]


def _check_like_elementtree(data):
    ours, theirs = untrusted_xml.parse_xml_bytes(data, "doc"), ET.fromstring(data)
    assert isinstance(ours, untrusted_xml.Element)
    assert _shape(ours) == _shape(theirs)
    places, elements = _places(ours, theirs)
    tags = {e.tag for e in theirs.iter()}
    for a in elements:
        b = places[id(a)]
        assert list(a.keys()) == list(b.keys()) and list(a.items()) == list(b.items())
        for key in [*b.keys(), "no-such-attribute"]:
            assert a.get(key) == b.get(key) and a.get(key, "d") == b.get(key, "d")
        assert [places[id(c)] for c in a] == list(b)
        assert [places[id(a[i])] for i in range(-len(b), len(b))] == [b[i] for i in
                                                                       range(-len(b), len(b))]
        for path in _paths(b):
            found = a.findall(path)
            assert [places[id(x)] for x in found] == b.findall(path), path
            assert [places[id(x)] for x in a.iterfind(path)] == list(b.iterfind(path)), path
            first = a.find(path)
            assert (None if first is None else places[id(first)]) is b.find(path), path
        for tag in [None, "*", *tags]:
            assert [places[id(x)] for x in a.iter(tag)] == list(b.iter(tag)), tag
    return ours


def test_every_file_we_read_gives_elementtrees_tree_and_answers(documents):
    for name, data in documents.items():
        if isinstance(data, Path):
            continue
        try:
            _check_like_elementtree(data)
        except AssertionError as exc:
            raise AssertionError(f"{name}: {exc}") from None


def test_namespaced_ssds_give_elementtrees_tree_and_the_same_system(documents, tmp_path):
    ssd = documents["written SystemStructure.ssd"]
    reference = ssp.parse_ssd(_write(tmp_path / "ref.ssd", ssd), resolve=False)
    assert reference.components and reference.connections
    for name, variant in _namespaced_variants(ssd).items():
        _check_like_elementtree(variant)
        system = ssp.parse_ssd(_write(tmp_path / f"{name}.ssd", variant), resolve=False)
        assert system.components == reference.components, name
        assert system.connections == reference.connections, name
        assert system.experiment == reference.experiment, name


def _write(path, data):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("data", MIXED)
def test_text_whitespace_cdata_references_and_namespaces_are_elementtrees(data):
    _check_like_elementtree(data)


def test_the_fmi2_reader_reads_the_same_description_from_both_trees(documents):
    """fmi2_xml.read from our tree and from ElementTree's: the same records."""
    def plain(x, seen):
        if isinstance(x, fmi2_xml._Record):
            if id(x) in seen:  # a variable referenced again (derivative, dependencies)
                return ("ref", x.name)
            seen.add(id(x))
            return {k: plain(v, seen) for k, v in vars(x).items()}
        if isinstance(x, list):
            return [plain(v, seen) for v in x]
        return x

    read = [name for name, data in documents.items()
            if isinstance(data, bytes) and b'fmiVersion="2.0"' in data]
    assert len(read) >= 4
    for name in read:
        data = documents[name]
        ours = fmi2_xml.read(untrusted_xml.parse_xml_bytes(data, name))
        theirs = fmi2_xml.read(ET.fromstring(data))
        assert plain(ours, set()) == plain(theirs, set()), name
        assert ours.modelVariables, name


def test_a_deep_document_is_built_and_walked_without_recursion():
    depth = 30_000  # deeper than Python's recursion limit
    data = b"<a>" * depth + b"x" + b"</a>" * depth
    root = untrusted_xml.parse_xml_bytes(data, "doc")
    walked = list(root.iter("a"))
    assert len(walked) == depth and walked[-1].text == "x" and len(walked[-1]) == 0
    assert root.find("a/a/a") is walked[3]


@pytest.mark.parametrize("path", ["", ".", "./a", "a//b", "//a", "a/", "a[@x]", "a[1]",
                                  "{*}a", "{u}*", "@x", "a*", "{u"])
def test_other_elementpath_syntax_is_refused_not_misread(path):
    root = untrusted_xml.parse_xml_bytes(b"<r><a x='1'><b/></a></r>", "doc")
    for method in (root.find, root.findall, root.iterfind):
        with pytest.raises(ValueError, match="is not supported"):
            method(path)


def test_a_run_reads_its_xml_without_elementtree(documents, tmp_path):
    """parse_ssd and parse_xml_bytes in a fresh interpreter import no xml package (the
    run's own guard: tests/test_lean_run.py)."""
    ssd = documents["written folder"] / ssp.SSD_NAME  # its bindings in .ssv files
    code = ("import json, sys\n"
            "before = set(sys.modules)\n"
            "from orchestrator.engine import ssp, untrusted_xml\n"
            f"s = ssp.parse_ssd({str(ssd)!r}, resolve=False)\n"
            f"r = untrusted_xml.parse_xml_bytes({documents['shipped SSD']!r}, 'doc')\n"
            "print(json.dumps([{c: sorted(v.parameters) for c, v in s.components.items()}, r.tag,"
            " sorted(m for m in set(sys.modules) - before if m.startswith('xml'))]))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    parameters, tag, xml_modules = json.loads(proc.stdout)
    here = ssp.parse_ssd(ssd, resolve=False)
    assert parameters == {c: sorted(v.parameters) for c, v in here.components.items()}
    assert len(parameters) >= 2 and all(parameters.values())  # read from the .ssv files
    assert tag == f"{{{SSD_NS}}}SystemStructureDescription"
    assert xml_modules == []
