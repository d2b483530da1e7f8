"""Untrusted XML (SSD, SSV, FMUs' modelDescription.xml) parsed with defusedxml's refusals.

Entity declarations are what entity-expansion ("billion laughs") and external entity
(XXE) attacks need; SSP and FMI files never need them, so any is refused, as is a file
larger than ``MAX_XML_BYTES``. See docs/security.md.

A document is read in one pass of expat (``pyexpat``, in C) that refuses what defusedxml
refuses and builds a tree of :class:`Element`: the part of ElementTree's read API the
readers use, without importing ElementTree. A document that pass refuses or finds
malformed goes to defusedxml, which refuses it with its own message.
"""

import os

from .errors import SystemDescriptionError
from .paths import pure

MAX_XML_BYTES = 16 * 2**20


class Element:
    """One element as ElementTree gives it: ``tag`` (``{uri}local`` in a namespace),
    ``attrib`` (a dict in document order), ``text``, ``tail`` and the children (``len``,
    iteration, indexing). ``find``, ``findall`` and ``iterfind`` take a path of tags
    separated by ``/``, each a tag or ``*``; ``iter`` walks the subtree in document order."""

    __slots__ = ("tag", "attrib", "text", "tail", "_children")

    def __init__(self, tag, attrib):
        self.tag = tag
        self.attrib = attrib
        self.text = self.tail = None
        self._children = []

    def __repr__(self):
        return f"<Element {self.tag!r} at {id(self):#x}>"

    def __len__(self):
        return len(self._children)

    def __iter__(self):
        return iter(self._children)

    def __getitem__(self, index):
        return self._children[index]

    def get(self, key, default=None):
        return self.attrib.get(key, default)

    def keys(self):
        return self.attrib.keys()

    def items(self):
        return self.attrib.items()

    def findall(self, path):
        """The elements at ``path`` below this one, in document order."""
        found = [self]
        for tag in _steps(path):
            if tag == "*":
                found = [c for e in found for c in e._children]
            else:
                found = [c for e in found for c in e._children if c.tag == tag]
        return found

    def iterfind(self, path):
        return iter(self.findall(path))

    def find(self, path):
        """The first element at ``path``, or None."""
        steps = _steps(path)
        if len(steps) == 1 and steps[0] != "*":
            tag = steps[0]
            for c in self._children:
                if c.tag == tag:
                    return c
            return None
        found = self.findall(path)
        return found[0] if found else None

    def iter(self, tag=None):
        """This element and every one below it, in document order; those of ``tag`` only
        when it is given (``*`` or None: all)."""
        if tag == "*":
            tag = None
        stack = [iter((self,))]
        while stack:
            for e in stack[-1]:
                if tag is None or e.tag == tag:
                    yield e
                if e._children:
                    stack.append(iter(e._children))
                    break
            else:
                stack.pop()


_PATHS = {}  # path -> its steps


def _steps(path):
    """The tags of a path ``a/b``, ``{uri}a/{uri}b`` or ``*``; ValueError for any other
    ElementPath syntax (none of our readers uses it)."""
    steps = _PATHS.get(path)
    if steps is not None:
        return steps
    steps, i = [], 0
    while True:
        j = i  # where the local name starts
        if path.startswith("{", i):
            j = path.find("}", i) + 1
            if j == 0 or path[i + 1:j - 1] in ("", "*"):
                j = -1
        k = path.find("/", j) if j >= 0 else -1
        local = path[j:] if k < 0 else path[j:k]
        if j < 0 or local in ("", ".", "..") or any(c in local for c in "[]@()={}") or (
                "*" in local and (local != "*" or j != i)):
            raise ValueError(f"untrusted_xml.Element: path {path!r} is not supported (tags "
                             "separated by '/', or '*')")
        steps.append(path[i:] if k < 0 else path[i:k])
        if k < 0:
            break
        i = k + 1
    _PATHS[path] = steps
    return steps


class _Refused(Exception):
    """What the fast pass leaves to defusedxml: an entity declaration, an external
    reference, an entity that expat skipped."""


def _refuse(*args):
    raise _Refused


def _tree(data):
    """The root :class:`Element` of ``data``, or None when ``data`` is malformed, declares
    an entity (parsed or not) or refers to an external one: one pass of expat with the
    handlers defusedxml's parser refuses these with (``forbid_entities``,
    ``forbid_external``), building the tree ElementTree's parser builds (comments and
    processing instructions left out, names with a namespace as ``{uri}local``)."""
    import pyexpat  # xml.parsers.expat's module itself, without the xml package

    parser = pyexpat.ParserCreate(None, "}")
    parser.EntityDeclHandler = parser.UnparsedEntityDeclHandler = _refuse
    parser.ExternalEntityRefHandler = _refuse
    # an undefined entity that expat lets pass (a DTD it does not read may define it):
    # ElementTree's parser raises "undefined entity"; defusedxml's says so
    parser.SkippedEntityHandler = _refuse
    parser.buffer_text = True
    names = {}  # expat's name -> ElementTree's
    stack, chunks = [], []
    state = [None, False]  # the last element started or ended; whether chunks are its tail

    def flush():
        last = state[0]
        if last is not None:
            if state[1]:
                last.tail = "".join(chunks)
            else:
                last.text = "".join(chunks)
        chunks.clear()

    def start(name, attrib):
        if chunks:
            flush()
        tag = names.get(name)
        if tag is None:
            tag = names[name] = "{" + name if "}" in name else name
        for key in attrib:
            if "}" in key:
                attrib = {"{" + k if "}" in k else k: v for k, v in attrib.items()}
                break
        elem = Element(tag, attrib)
        if stack:
            stack[-1]._children.append(elem)
        stack.append(elem)
        state[0], state[1] = elem, False

    def end(name):
        if chunks:
            flush()
        state[0], state[1] = stack.pop(), True

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chunks.append
    try:
        parser.Parse(data, True)
    except (_Refused, pyexpat.ExpatError, LookupError, UnicodeError, ValueError, TypeError):
        return None
    return state[0]


def parse_xml_bytes(data, where):
    """Parse untrusted XML: no DTD entities, no external references (defusedxml).

    A document :func:`_tree` reads is returned as its :class:`Element` tree; every other
    one goes to defusedxml's parser, which refuses it as before, with the same message
    (and which imports ElementTree: an error path).
    """
    root = _tree(data)
    if root is not None:
        return root
    from xml.etree.ElementTree import ParseError

    from defusedxml import DefusedXmlException  # with its own, pure-Python ElementTree
    from defusedxml import ElementTree as DefusedET

    try:
        return DefusedET.fromstring(data, forbid_dtd=False, forbid_entities=True,
                                    forbid_external=True)
    except DefusedXmlException as exc:
        raise SystemDescriptionError(
            f"{where}: declares XML entities (DTD), which are refused: entity expansion and "
            f"external references are not allowed ({type(exc).__name__}: {exc})") from None
    except ParseError as exc:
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
