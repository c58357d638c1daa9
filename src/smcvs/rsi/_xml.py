"""A small, safe XML reader for RSI datagrams and configuration files.

RSI messages come from the network, so the reader refuses everything an RSI document never
needs and an attacker could abuse: document type declarations, entity declarations (the
"billion laughs" expansion), external entities, and documents that are too large, too deep or
have too many elements. It is built directly on :mod:`pyexpat` so that these checks hold
whatever the document's encoding (a byte search alone would miss a UTF-16 ``<!DOCTYPE``).

The result is a minimal tree of :class:`Node` (tag, attributes, text, children); RSI documents
are flat, so nothing more is needed.
"""

from __future__ import annotations

from xml.parsers import expat

from ..errors import SmcvsError

__all__ = ["Node", "XmlRejected", "parse_xml"]


class XmlRejected(SmcvsError, ValueError):
    """The document is not acceptable. ``kind`` is a short machine-readable reason."""

    def __init__(self, kind: str, detail: str):
        self.kind = kind
        self.detail = detail
        super().__init__(f"{kind}: {detail}")


class Node:
    """One XML element: ``tag``, ``attrib`` (dict of str), ``text`` (stripped str), ``children``."""

    __slots__ = ("tag", "attrib", "text", "children")

    def __init__(self, tag: str, attrib: dict):
        self.tag = tag
        self.attrib = attrib
        self.text = ""
        self.children: list[Node] = []

    def find(self, tag: str) -> "Node | None":
        """First direct child named ``tag`` (or None)."""
        for child in self.children:
            if child.tag == tag:
                return child
        return None

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return f"Node({self.tag!r}, {self.attrib!r}, text={self.text!r}, {len(self.children)} children)"


_FORBIDDEN_BYTES = (b"<!DOCTYPE", b"<!ENTITY", b"<!doctype", b"<!entity")


def _refuse(kind: str, detail: str):
    def handler(*_args):
        raise XmlRejected(kind, detail)
    return handler


def parse_xml(data: bytes, *, max_bytes: int = 65536, max_depth: int = 8,
              max_elements: int = 512, max_text: int = 4096) -> Node:
    """Parse ``data`` and return its root :class:`Node`.

    Parameters
    ----------
    data : bytes
        The whole document (str is encoded as UTF-8).
    max_bytes, max_depth, max_elements, max_text : int
        Limits on the document size, the nesting depth, the number of elements and the length
        of any text content or attribute value.

    Raises
    ------
    XmlRejected
        With ``kind`` one of ``empty``, ``oversized``, ``forbidden_dtd``, ``not_xml``,
        ``too_deep``, ``too_many_elements``, ``too_long``.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    if not data:
        raise XmlRejected("empty", "empty document")
    if len(data) > max_bytes:
        raise XmlRejected("oversized", f"{len(data)} bytes > {max_bytes}")
    if b"<!" in data and any(pat in data for pat in _FORBIDDEN_BYTES):
        raise XmlRejected("forbidden_dtd", "DOCTYPE/ENTITY declarations are not allowed")

    parser = expat.ParserCreate()
    parser.buffer_text = True
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    # Whatever the encoding, any declaration aborts the parse before it takes effect.
    parser.StartDoctypeDeclHandler = _refuse("forbidden_dtd", "DOCTYPE declaration")
    parser.EntityDeclHandler = _refuse("forbidden_dtd", "ENTITY declaration")
    parser.UnparsedEntityDeclHandler = _refuse("forbidden_dtd", "unparsed ENTITY declaration")
    parser.NotationDeclHandler = _refuse("forbidden_dtd", "NOTATION declaration")
    parser.ExternalEntityRefHandler = _refuse("forbidden_dtd", "external entity reference")

    stack: list[Node] = []
    result: list[Node] = []
    count = [0]

    def start(tag, attrib):
        count[0] += 1
        if count[0] > max_elements:
            raise XmlRejected("too_many_elements", f"more than {max_elements} elements")
        if len(stack) >= max_depth:
            raise XmlRejected("too_deep", f"nesting deeper than {max_depth}")
        for value in attrib.values():
            if len(value) > max_text:
                raise XmlRejected("too_long", f"attribute value longer than {max_text}")
        node = Node(tag, attrib)
        if stack:
            stack[-1].children.append(node)
        else:
            result.append(node)
        stack.append(node)

    def end(_tag):
        node = stack.pop()
        node.text = node.text.strip()

    def text(chunk):
        if stack:
            node = stack[-1]
            if len(node.text) + len(chunk) > max_text:
                raise XmlRejected("too_long", f"text longer than {max_text}")
            node.text += chunk

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text
    try:
        parser.Parse(data, True)
    except XmlRejected:
        raise
    except expat.ExpatError as exc:
        raise XmlRejected("not_xml", str(exc)) from None
    except (ValueError, TypeError, UnicodeError, RecursionError, MemoryError) as exc:
        raise XmlRejected("not_xml", f"{type(exc).__name__}: {exc}") from None
    if not result:
        raise XmlRejected("not_xml", "no root element")
    return result[0]
