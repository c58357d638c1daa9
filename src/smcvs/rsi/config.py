"""The controller's RSI Ethernet configuration (``EthernetConfig.xml``).

This is the file the KUKA controller reads for its ``ETHERNET`` RSI object (the same schema is
used by KUKA's examples and by ROS-Industrial's ``ros_rsi_ethernet.xml``)::

    <ROOT>
      <CONFIG>
        <IP_NUMBER>192.168.1.20</IP_NUMBER>  <!-- address of the external PC -->
        <PORT>49152</PORT>                   <!-- UDP port on the external PC -->
        <SENTYPE>ImFree</SENTYPE>            <!-- the PC answers with <Sen Type="ImFree"> -->
        <ONLYSEND>FALSE</ONLYSEND>           <!-- TRUE: the controller expects no answers -->
      </CONFIG>
      <SEND>     <!-- controller -> PC, inside <Rob Type="KUKA"> -->
        <ELEMENTS>
          <ELEMENT TAG="DEF_AIPos" TYPE="DOUBLE" INDX="INTERNAL" />
          <ELEMENT TAG="DiL" TYPE="LONG" INDX="1" />
        </ELEMENTS>
      </SEND>
      <RECEIVE>  <!-- PC -> controller, inside <Sen Type="..."> -->
        <ELEMENTS>
          <ELEMENT TAG="AKorr.A1" TYPE="DOUBLE" INDX="1" HOLDON="1" />
        </ELEMENTS>
      </RECEIVE>
    </ROOT>

A ``TAG`` ``"Elem.Attr"`` is the attribute ``Attr`` of the element ``<Elem>``; a plain
``"Elem"`` is the text of ``<Elem>``; ``DEF_...`` tags are the controller's built-in groups
(``DEF_AIPos`` is ``<AIPos A1=".." ... A6=".."/>``, ``DEF_Delay`` is ``<Delay D=".."/>``, ...).
``<IPOC>`` is always present in both directions and is not configured.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ParameterError
from ._xml import XmlRejected, parse_xml

__all__ = ["Field", "WireElement", "RsiConfig", "load_config", "parse_config", "TYPES",
           "BUILTINS", "default_config_path"]

#: Value types of an ELEMENT.
TYPES = ("BOOL", "STRING", "LONG", "DOUBLE")

_AXES = tuple(f"A{i}" for i in range(1, 7))
_EXT = tuple(f"E{i}" for i in range(1, 7))
_CART = ("X", "Y", "Z", "A", "B", "C")

#: The controller's built-in ``DEF_`` groups: tag -> (wire element, attributes; () = text).
BUILTINS = {
    "DEF_RIst": ("RIst", _CART),    # actual Cartesian pose (mm, deg)
    "DEF_RSol": ("RSol", _CART),    # setpoint Cartesian pose (mm, deg)
    "DEF_AIPos": ("AIPos", _AXES),  # actual axis positions (deg)
    "DEF_ASPos": ("ASPos", _AXES),  # setpoint axis positions (deg)
    "DEF_EIPos": ("EIPos", _EXT),   # actual external axis positions
    "DEF_ESPos": ("ESPos", _EXT),   # setpoint external axis positions
    "DEF_MACur": ("MACur", _AXES),  # motor currents, robot axes
    "DEF_MECur": ("MECur", _EXT),   # motor currents, external axes
    "DEF_Delay": ("Delay", ("D",)),  # number of late packets
    "DEF_EStr": ("EStr", ()),       # message text shown on the controller (PC -> controller)
}
_TECH = re.compile(r"^DEF_Tech\.([CT])([1-9])$")  # DEF_Tech.C1 -> <Tech C11=.. .. C110=..>
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_MAX_INDX = 64


@dataclass(frozen=True)
class Field:
    """One value on the wire, as one ``<ELEMENT>`` entry of ``EthernetConfig.xml`` defines it.

    Built by :func:`parse_config`; a ``DEF_`` built-in tag expands to one field per attribute
    (``DEF_AIPos`` gives six fields, ``AIPos.A1`` .. ``AIPos.A6``).

    Parameters
    ----------
    element : str
        Name of the XML element of the datagram that carries the value (``"AIPos"`` for the
        tag ``DEF_AIPos``, ``"AKorr"`` for ``AKorr.A1``).
    attribute : str or None
        Attribute of ``element`` holding the value (``"A1"``), or None when the value is the
        element's text (the tag ``"DiL"`` gives ``<DiL>5</DiL>``).
    type : str
        The ``TYPE`` of the entry, upper case: one of :data:`TYPES` (``"BOOL"``, ``"STRING"``,
        ``"LONG"``, ``"DOUBLE"``).
    holdon : bool
        The ``HOLDON`` flag (``"1"``): for a RECEIVE value the controller keeps the last
        received value when a reply is late or missing; without it the value falls back to 0.
    index : int or None
        The ``INDX`` attribute: the output channel 1..64 of the controller's ``ETHERNET`` RSI
        object, or None for ``INDX="INTERNAL"`` (the ``DEF_`` built-ins).
    tag : str
        The ``TAG`` attribute the field comes from, as written (``"DEF_AIPos"``,
        ``"AKorr.A1"``); used in error messages.
    """

    element: str
    attribute: str | None
    type: str
    holdon: bool
    index: int | None
    tag: str


@dataclass(frozen=True)
class WireElement:
    """An XML element of a datagram and the fields it carries (in configuration order).

    Parameters
    ----------
    name : str
        The element's name in the datagram (``"AIPos"``, ``"AKorr"``, ``"Stop"``).
    fields : tuple of Field
        Its values, in the order of the configuration: either one text field (``attribute``
        None) or one field per attribute, never both.
    """

    name: str
    fields: tuple[Field, ...]

    @property
    def is_text(self) -> bool:
        """True when the value is the element's text (``<DiL>5</DiL>``)."""
        return self.fields[0].attribute is None

    @property
    def attributes(self) -> tuple[str, ...]:
        """Attribute names (empty for a text element)."""
        return () if self.is_text else tuple(f.attribute for f in self.fields)


@dataclass(frozen=True)
class RsiConfig:
    """A parsed ``EthernetConfig.xml``.

    Parameters
    ----------
    ip : str
        ``CONFIG/IP_NUMBER``: the external PC's address (where the controller sends its
        datagrams, and where the servo runner listens by default).
    port : int
        ``CONFIG/PORT``: the external PC's UDP port, 1..65535.
    sentype : str
        ``CONFIG/SENTYPE``: the ``Type`` attribute of the PC's ``<Sen>`` replies (a plain
        name of at most 64 characters, e.g. ``"ImFree"``).
    onlysend : bool
        ``CONFIG/ONLYSEND`` is ``TRUE``: the controller expects no answer, so nothing can be
        commanded (the servo runner refuses such a configuration).
    send : tuple of WireElement
        The ``SEND`` section: what the controller sends every cycle (inside
        ``<Rob Type="KUKA">``), in configuration order.
    receive : tuple of WireElement
        The ``RECEIVE`` section: what the controller expects back every cycle (inside
        ``<Sen Type=SENTYPE>``), in configuration order.
    source : str
        Where it was read from (the file path given to :func:`load_config`), for error
        messages; default ``"<string>"``.
    """

    ip: str
    port: int
    sentype: str
    onlysend: bool
    send: tuple[WireElement, ...]
    receive: tuple[WireElement, ...]
    source: str = "<string>"

    def send_element(self, name: str) -> WireElement | None:
        """The SEND element called ``name`` (or None).

        Parameters
        ----------
        name : str
            Element name in the controller's datagram, e.g. ``"AIPos"`` (from ``DEF_AIPos``)
            or ``"RIst"``.

        Returns
        -------
        WireElement or None
            The element, or None when the configuration does not send it.
        """
        return next((e for e in self.send if e.name == name), None)

    def receive_element(self, name: str) -> WireElement | None:
        """The RECEIVE element called ``name`` (or None).

        Parameters
        ----------
        name : str
            Element name in the PC's reply, e.g. ``"AKorr"`` or ``"Stop"``.

        Returns
        -------
        WireElement or None
            The element, or None when the controller does not expect it.
        """
        return next((e for e in self.receive if e.name == name), None)

    def receive_group(self, attributes: tuple[str, ...]) -> list[WireElement]:
        """RECEIVE elements whose DOUBLE attributes are exactly ``attributes`` (e.g. A1..A6).

        Parameters
        ----------
        attributes : tuple of str
            The attribute names, in configuration order: ``("A1", ..., "A6")`` finds the
            axis-correction group (``AKorr``), ``("X", "Y", "Z", "A", "B", "C")`` the Cartesian
            one (``RKorr``).

        Returns
        -------
        list of WireElement
            Every attribute element with exactly these attributes, all of type ``DOUBLE``
            (empty when none is configured).
        """
        return [e for e in self.receive if not e.is_text and e.attributes == tuple(attributes)
                and all(f.type == "DOUBLE" for f in e.fields)]


def default_config_path() -> Path:
    """The sample ``EthernetConfig.xml`` shipped with smcvs (loopback, port 49152)."""
    return Path(__file__).resolve().parent.parent / "data" / "EthernetConfig.xml"


def load_config(path) -> RsiConfig:
    """Read an ``EthernetConfig.xml`` file.

    Parameters
    ----------
    path : str or Path
        The file, e.g. :func:`default_config_path`, or a copy of the one the controller
        itself reads (in its ``Config/User/Common/SensorInterface`` folder).

    Returns
    -------
    RsiConfig
        The parsed configuration, with ``source`` set to ``path``.

    Raises
    ------
    ParameterError
        Naming the file, or the offending entry and its value.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ParameterError("rsi_config", str(path), "file not found") from None
    except OSError as exc:
        raise ParameterError("rsi_config", str(path), f"cannot be read ({exc.strerror})") from None
    return parse_config(data, source=str(path))


def parse_config(data, source: str = "<string>") -> RsiConfig:
    """Parse the text of an ``EthernetConfig.xml`` (bytes or str); see :func:`load_config`.

    Parameters
    ----------
    data : bytes or str
        The XML document (at most 1 MiB, 8 levels deep, 4096 elements; no DTD).
    source : str
        Name of the document in error messages and in the result's ``source``.

    Returns
    -------
    RsiConfig
        The ``CONFIG`` values and the ``SEND`` / ``RECEIVE`` elements, grouped by XML element.

    Raises
    ------
    ParameterError
        Naming the offending entry (``"<source>: CONFIG/PORT"``, ``"<source>:
        RECEIVE/ELEMENT[3] TAG"``, ...) and its value: not XML, no ``<ROOT>`` or ``<CONFIG>``,
        a missing or invalid ``IP_NUMBER``/``PORT``/``SENTYPE``, a ``PROTOCOL`` other than
        UDP, an unknown ``TYPE`` or ``DEF_`` tag, a bad ``INDX`` or ``HOLDON``, a value
        configured twice, or an element carrying both text and attributes.
    """
    try:
        root = parse_xml(data, max_bytes=1 << 20, max_depth=8, max_elements=4096)
    except XmlRejected as exc:
        raise ParameterError("rsi_config", source, f"not a valid EthernetConfig.xml ({exc})") from None
    if root.tag != "ROOT":
        raise ParameterError(f"{source}: root element", root.tag, "must be <ROOT>")
    cfg = root.find("CONFIG")
    if cfg is None:
        raise ParameterError(f"{source}: CONFIG", None, "missing <CONFIG> section")

    def text(name: str, required: bool = True) -> str | None:
        node = cfg.find(name)
        if node is None or not node.text:
            if required:
                raise ParameterError(f"{source}: CONFIG/{name}", None, "missing")
            return None
        return node.text

    ip = text("IP_NUMBER")
    port_text = text("PORT")
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise ParameterError(f"{source}: CONFIG/PORT", port_text, "must be an integer 1..65535")
    sentype = text("SENTYPE")
    if not _NAME.match(sentype) or len(sentype) > 64:
        raise ParameterError(f"{source}: CONFIG/SENTYPE", sentype,
                             "must be a plain name (letters, digits, _ or -)")
    onlysend_text = (text("ONLYSEND", required=False) or "FALSE").upper()
    if onlysend_text not in ("TRUE", "FALSE"):
        raise ParameterError(f"{source}: CONFIG/ONLYSEND", onlysend_text, "must be TRUE or FALSE")
    protocol = (text("PROTOCOL", required=False) or "UDP").upper()
    if protocol != "UDP":
        raise ParameterError(f"{source}: CONFIG/PROTOCOL", protocol, "only UDP is supported")
    return RsiConfig(ip=ip, port=port, sentype=sentype, onlysend=onlysend_text == "TRUE",
                     send=_section(root, "SEND", source), receive=_section(root, "RECEIVE", source),
                     source=source)


def _section(root, name: str, source: str) -> tuple[WireElement, ...]:
    section = root.find(name)
    elements = section.find("ELEMENTS") if section is not None else None
    if elements is None:
        return ()
    groups: dict[str, list[Field]] = {}
    for i, node in enumerate(elements.children, start=1):
        if node.tag != "ELEMENT":
            continue
        where = f"{source}: {name}/ELEMENT[{i}]"
        for field in _fields(node, where):
            fields = groups.setdefault(field.element, [])
            if fields and (fields[0].attribute is None) != (field.attribute is None):
                raise ParameterError(f"{where} TAG", field.tag,
                                     f"<{field.element}> cannot carry both text and attributes")
            if any(f.attribute == field.attribute for f in fields):
                raise ParameterError(f"{where} TAG", field.tag, "configured twice")
            fields.append(field)
    return tuple(WireElement(el, tuple(fs)) for el, fs in groups.items())


def _fields(node, where: str) -> list[Field]:
    tag = node.attrib.get("TAG", "")
    typ = node.attrib.get("TYPE", "").upper()
    if not tag:
        raise ParameterError(f"{where} TAG", tag, "missing")
    if typ not in TYPES:
        raise ParameterError(f"{where} TYPE", node.attrib.get("TYPE"), f"must be one of {list(TYPES)}")
    indx_text = node.attrib.get("INDX", "INTERNAL")
    if indx_text.upper() == "INTERNAL":
        index = None
    else:
        try:
            index = int(indx_text)
        except ValueError:
            index = 0
        if not 1 <= index <= _MAX_INDX:
            raise ParameterError(f"{where} INDX", indx_text, f"must be INTERNAL or 1..{_MAX_INDX}")
    holdon_text = node.attrib.get("HOLDON", "0")
    if holdon_text not in ("0", "1"):
        raise ParameterError(f"{where} HOLDON", holdon_text, "must be 0 or 1")
    holdon = holdon_text == "1"

    if tag.startswith("DEF_"):
        tech = _TECH.match(tag)
        if tech:
            kind, n = tech.groups()
            element, attributes = "Tech", tuple(f"{kind}{n}{k}" for k in range(1, 11))
        elif tag in BUILTINS:
            element, attributes = BUILTINS[tag]
        else:
            raise ParameterError(f"{where} TAG", tag,
                                 f"unknown built-in; known: {sorted(BUILTINS)} and DEF_Tech.C1..T9")
        if not attributes:
            return [Field(element, None, typ, holdon, index, tag)]
        return [Field(element, a, typ, holdon, index, tag) for a in attributes]

    parts = tag.split(".")
    if len(parts) > 2 or not all(_NAME.match(p) for p in parts):
        raise ParameterError(f"{where} TAG", tag, "must be 'Element' or 'Element.Attribute' (XML names)")
    if parts[0] in ("IPOC", "Rob", "Sen"):
        raise ParameterError(f"{where} TAG", tag, "is implicit in every datagram; remove it")
    return [Field(parts[0], parts[1] if len(parts) == 2 else None, typ, holdon, index, tag)]
