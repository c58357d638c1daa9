"""RSI datagrams: the controller's ``<Rob Type="KUKA">`` state and the PC's ``<Sen Type="...">`` reply.

Every interpolation cycle the controller sends, for the configuration of
:mod:`smcvs.rsi.config` (attribute order as configured, values in the controller's units)::

    <Rob Type="KUKA">
      <RIst X="455.0000" Y="0.0000" Z="-230.0000" A="180.0000" B="0.0000" C="180.0000"/>
      <AIPos A1="0.0000" A2="-90.0000" A3="90.0000" A4="0.0000" A5="90.0000" A6="0.0000"/>
      <ASPos A1="0.0000" A2="-90.0000" A3="90.0000" A4="0.0000" A5="90.0000" A6="0.0000"/>
      <Delay D="0"/>
      <IPOC>4208163816</IPOC>
    </Rob>

and the PC must answer within the cycle, echoing the IPOC::

    <Sen Type="ImFree"><AKorr A1="0.00000000" ... A6="0.00000000"/><IPOC>4208163816</IPOC></Sen>

Units. On the wire, axis angles (``AIPos``, ``ASPos``, axis corrections ``A1..A6``) are degrees,
Cartesian positions (``RIst``, ``RSol``, ``RKorr`` X Y Z) millimetres and their angles A B C
degrees (KUKA's A about z, B about y, C about x). The typed accessors of this module work in
radians and metres; raw wire values are available as well. Other configured elements
(external axes, currents, digital I/O, Tech parameters) are passed through in wire units.

Robustness. :class:`RsiCodec` never raises anything but :class:`RsiMessageError` on bad input
(its ``kind`` says what was wrong) and never returns a non-finite number.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..errors import ParameterError, SmcvsError
from ._xml import XmlRejected, parse_xml
from .config import RsiConfig, WireElement

__all__ = ["RsiCodec", "RobotState", "SensorReply", "RsiMessageError", "MESSAGE_ERRORS",
           "AXES", "CARTESIAN", "MAX_DATAGRAM", "ROBOT_TYPE"]

#: Attributes of an axis group (AIPos, ASPos, AKorr) and of a Cartesian group (RIst, RKorr).
AXES = ("A1", "A2", "A3", "A4", "A5", "A6")
CARTESIAN = ("X", "Y", "Z", "A", "B", "C")
#: Largest datagram accepted (real ones are a few hundred bytes; the ROS driver reads 1024).
MAX_DATAGRAM = 8192
#: Largest magnitude accepted for any DOUBLE or LONG value on the wire.
MAX_MAGNITUDE = 1e9

#: Every ``RsiMessageError.kind`` (used as counter names).
MESSAGE_ERRORS = ("empty", "oversized", "forbidden_dtd", "not_xml", "too_deep", "too_many_elements",
                  "too_long", "wrong_root", "wrong_type", "missing_ipoc", "bad_ipoc",
                  "missing_element", "duplicate_element", "unexpected_element", "bad_value",
                  "non_finite", "out_of_range")

# ASCII digits only (re.ASCII): Python's \d and float() also take full-width and other
# Unicode digits ("\uff11" parses as 1), which no controller writes. fullmatch, not "$",
# so that a trailing newline is refused too.
_DOUBLE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,3})?", re.ASCII)
_LONG = re.compile(r"[+-]?\d{1,19}", re.ASCII)
_IPOC = re.compile(r"\d{1,20}", re.ASCII)
#: The ``Type`` of the controller's ``<Rob>`` root: always ``KUKA`` on KUKA's controllers (the
#: configurable ``SENTYPE`` is the type of the PC's reply, not of the controller's datagram).
ROBOT_TYPE = "KUKA"
_NONFINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
_DEG = math.pi / 180.0


class RsiMessageError(SmcvsError, ValueError):
    """A datagram is malformed or unacceptable.

    Both arguments are kept as attributes of the same name; the message is
    ``"<kind>: <detail>"``.

    Parameters
    ----------
    kind : str
        What was wrong, one of :data:`~smcvs.rsi.messages.MESSAGE_ERRORS` (``"not_xml"``,
        ``"bad_ipoc"``, ``"missing_element"``, ...); the runner and the emulator count
        anomalies by it.
    detail : str
        Human-readable detail; only its first 200 characters are kept, so that a hostile
        datagram cannot flood the log.
    """

    def __init__(self, kind: str, detail: str):
        self.kind = kind
        self.detail = detail[:200]
        super().__init__(f"{kind}: {self.detail}")


@dataclass(frozen=True)
class RobotState:
    """One parsed controller datagram (``<Rob Type="KUKA">``).

    Returned by :meth:`RsiCodec.parse_state`; the properties convert the other standard groups
    to radians and metres.

    Parameters
    ----------
    ipoc : int
        The ``<IPOC>`` cycle counter (a non-negative 64-bit integer; it grows by the cycle in
        ms), which the reply must echo.
    values : dict
        Raw wire values of every configured SEND element: ``{element: {attribute: value}}``
        for attribute elements or ``{element: value}`` for text elements (float for DOUBLE,
        int for LONG, bool for BOOL, str for STRING), in the controller's units (deg, mm).
    robot_type : str or None
        The ``Type`` attribute of ``<Rob>`` (``"KUKA"``), None when absent.
    unexpected : tuple of str
        Elements (``"Elem"``) or attributes (``"Elem.Attr"``) present in the datagram but not
        configured; ignored unless the codec is strict (at most 32 kept).
    q : ndarray (6,) or None
        The measured axis positions ``AIPos`` A1..A6, converted to radians; None when
        ``DEF_AIPos`` is not configured.
    """

    ipoc: int
    values: dict
    robot_type: str | None = None
    unexpected: tuple = ()
    q: np.ndarray | None = None

    @property
    def q_setpoint(self) -> np.ndarray | None:
        """``ASPos`` in radians."""
        return _angles(self.values.get("ASPos"), AXES)

    @property
    def pose(self) -> np.ndarray | None:
        """``RIst`` as ``[x, y, z, a, b, c]`` in metres and radians (KUKA's A B C)."""
        return _pose(self.values.get("RIst"))

    @property
    def pose_setpoint(self) -> np.ndarray | None:
        """``RSol`` as ``[x, y, z, a, b, c]`` in metres and radians."""
        return _pose(self.values.get("RSol"))

    @property
    def delay(self) -> int | None:
        """``Delay D``: late packets counted by the controller."""
        return _scalar(self.values.get("Delay"), "D")


@dataclass(frozen=True)
class SensorReply:
    """One parsed PC reply (as the controller or the emulator sees it).

    Returned by :meth:`RsiCodec.parse_reply`.

    Parameters
    ----------
    ipoc : int
        The echoed ``<IPOC>``: the cycle counter of the controller datagram being answered.
    values : dict
        Raw wire values of every configured RECEIVE element, as in :class:`RobotState`
        (corrections in deg and mm).
    unexpected : tuple of str
        Elements or attributes present but not configured (a strict codec rejects them
        instead).
    axis_correction : ndarray (6,) or None
        The axis-correction group (``AKorr``/``AK`` A1..A6) converted to radians; None when
        the configuration has no such group.
    cartesian_correction : ndarray (6,) or None
        The Cartesian-correction group (``RKorr`` X Y Z A B C) as ``[x, y, z, a, b, c]`` in
        metres and radians; None when not configured.
    stop : bool or None
        The ``Stop`` element (``1`` asks the controller to end ``RSI_MOVECORR``), None when
        the configuration has no BOOL text element ``Stop``.
    """

    ipoc: int
    values: dict
    unexpected: tuple = ()
    axis_correction: np.ndarray | None = None
    cartesian_correction: np.ndarray | None = None
    stop: bool | None = None


@dataclass
class _Layout:
    elements: tuple[WireElement, ...]
    by_name: dict = field(default_factory=dict)

    def __post_init__(self):
        self.by_name = {e.name: e for e in self.elements}


def _group_name(groups: list[WireElement], what: str, chosen: str | None) -> str | None:
    names = [g.name for g in groups]
    if chosen is not None:
        if chosen not in names:
            raise ParameterError(what, chosen, f"is not a configured RECEIVE group; found {names}")
        return chosen
    if len(names) > 1:
        raise ParameterError(what, names, "several candidate groups: choose one")
    return names[0] if names else None


class RsiCodec:
    """Reads and writes the datagrams of one :class:`~smcvs.rsi.config.RsiConfig`.

    Parameters
    ----------
    config : RsiConfig
        The link's configuration: which elements each datagram carries, in which order and
        with which types, and the ``SENTYPE`` of the replies.
    decimals : int
        Digits after the decimal point written for DOUBLE values in replies (default 8:
        1e-8 deg, so a 4 ms step of a 0.01 deg/s motion, 4e-5 deg, keeps 4 significant digits).
    state_decimals : int
        Digits written for DOUBLE values of controller datagrams (the controller's RSI
        ``Precision``; used by the emulator).
    strict : bool
        Reject (kind ``unexpected_element``) datagrams with unconfigured elements or attributes
        instead of ignoring them. The emulator is strict with replies.
    axis_element, cartesian_element : str, optional
        Which RECEIVE group carries the axis (A1..A6) or Cartesian (X..C) correction; found
        automatically when there is one candidate (``AKorr``, ``AK``, ``RKorr``, ...).
    robot_type : str or None
        The ``Type`` a controller datagram's ``<Rob>`` must carry (attribute ``Type``, or
        ``TYPE`` as some emulators write it); default :data:`ROBOT_TYPE` (``"KUKA"``, what KUKA's
        controllers send whatever the configuration). None accepts any type, or none.

    Examples
    --------
    >>> from smcvs.rsi import RsiCodec, load_config, default_config_path
    >>> codec = RsiCodec(load_config(default_config_path()))
    >>> reply = codec.build_reply(42, axis_correction=[0.0] * 6)
    >>> codec.parse_reply(reply).ipoc
    42
    """

    def __init__(self, config: RsiConfig, decimals: int = 8, state_decimals: int = 4,
                 strict: bool = False, axis_element: str | None = None,
                 cartesian_element: str | None = None, robot_type: str | None = ROBOT_TYPE):
        if robot_type is not None and (not isinstance(robot_type, str) or not robot_type):
            raise ParameterError("robot_type", robot_type, "must be a non-empty string or None")
        self.robot_type = robot_type
        for name, value in (("decimals", decimals), ("state_decimals", state_decimals)):
            if not isinstance(value, int) or not 0 <= value <= 15:
                raise ParameterError(name, value, "must be an integer 0..15")
        self.config = config
        self.decimals = decimals
        self.state_decimals = state_decimals
        self.strict = bool(strict)
        self._send = _Layout(config.send)
        self._receive = _Layout(config.receive)
        self.axis_element = _group_name(config.receive_group(AXES), "axis_element", axis_element)
        self.cartesian_element = _group_name(config.receive_group(CARTESIAN), "cartesian_element",
                                             cartesian_element)
        stop = config.receive_element("Stop")
        self.stop_element = "Stop" if stop is not None and stop.is_text and \
            stop.fields[0].type == "BOOL" else None
        self._sen_open = f"<Sen Type={quoteattr(config.sentype)}>"

    # ------------------------------------------------------------------ controller -> PC
    def parse_state(self, data: bytes) -> RobotState:
        """Parse a controller datagram (``<Rob>``); raises :class:`RsiMessageError`.

        Parameters
        ----------
        data : bytes
            One UDP payload from the controller (at most :data:`~smcvs.rsi.messages.MAX_DATAGRAM` bytes).

        Returns
        -------
        RobotState
            The IPOC, the configured values and ``q`` (``AIPos`` in rad).

        Raises
        ------
        RsiMessageError
            For anything but a well-formed ``<Rob>`` of the codec's ``robot_type`` (kind
            ``wrong_type``, also when the attribute is missing) with one valid ``<IPOC>`` and
            every configured SEND element with finite values of the configured types (ASCII
            digits only); with ``strict``, also for unconfigured elements or attributes.
        """
        root = self._root(data, "Rob")
        typ = _robot_type(root.attrib)
        if self.robot_type is not None and typ != self.robot_type:
            raise RsiMessageError("wrong_type", f"Rob Type={typ!r}, expected {self.robot_type!r}")
        values, unexpected, ipoc = self._read(root, self._send)
        return RobotState(ipoc=ipoc, values=values, robot_type=typ, unexpected=unexpected,
                          q=_angles(values.get("AIPos"), AXES))

    def build_state(self, ipoc: int, q=None, q_setpoint=None, pose=None, pose_setpoint=None,
                    delay: int = 0, extra: dict | None = None) -> bytes:
        """Write a controller datagram (used by the emulator and by tests).

        Only the configured SEND elements are written, in configuration order, with
        ``state_decimals`` digits; configured values that are not given are written as 0 (an
        empty text for STRING).

        Parameters
        ----------
        ipoc : int
            The cycle counter ``<IPOC>`` (non-negative, below 2**64).
        q : array_like (6,), optional
            Actual axis positions (rad), written as ``AIPos`` A1..A6 in degrees.
        q_setpoint : array_like (6,), optional
            Setpoint axis positions (rad), written as ``ASPos`` in degrees.
        pose : array_like (6,), optional
            Actual flange pose ``[x y z a b c]`` (m, rad; KUKA's A about z, B about y, C about
            x), written as ``RIst`` in mm and degrees.
        pose_setpoint : array_like (6,), optional
            Setpoint pose, same convention, written as ``RSol``.
        delay : int
            Late or missing replies counted by the controller so far, written as
            ``Delay D``.
        extra : dict, optional
            Other configured values by TAG-like key (``"DiL"``, ``"Digout.o1"``) in wire
            units.

        Returns
        -------
        bytes
            The ASCII datagram ``<Rob Type="KUKA">...<IPOC>ipoc</IPOC></Rob>``.

        Raises
        ------
        RsiMessageError
            ``bad_ipoc`` for an invalid ``ipoc``, ``bad_value`` for a vector that does not
            have 6 entries, ``non_finite`` or ``out_of_range`` for a value that cannot be
            written.
        """
        wire = {}
        if q is not None:
            wire["AIPos"] = _to_deg(q)
        if q_setpoint is not None:
            wire["ASPos"] = _to_deg(q_setpoint)
        if pose is not None:
            wire["RIst"] = _to_wire_pose(pose)
        if pose_setpoint is not None:
            wire["RSol"] = _to_wire_pose(pose_setpoint)
        wire["Delay"] = {"D": int(delay)}
        body = self._write(self._send, wire, extra, self.state_decimals)
        return f'<Rob Type="KUKA">{body}<IPOC>{_ipoc_text(ipoc)}</IPOC></Rob>'.encode("ascii")

    # ------------------------------------------------------------------ PC -> controller
    def build_reply(self, ipoc: int, axis_correction=None, cartesian_correction=None,
                    stop: bool = False, extra: dict | None = None,
                    axis_correction_deg=None) -> bytes:
        """Write the PC's reply.

        Parameters
        ----------
        ipoc : int
            The IPOC of the datagram being answered.
        axis_correction : array_like (6,), optional
            Axis correction in radians (written in degrees).
        cartesian_correction : array_like (6,), optional
            ``[x y z a b c]`` correction in metres and radians (written in mm and degrees).
        stop : bool
            Value of the ``Stop`` element, when configured.
        extra : dict, optional
            Other configured values by key (``"DiO"``, ``"Tech.T21"``, ``"EStr"``), wire units.
        axis_correction_deg : array_like (6,), optional
            The axis correction already in degrees (written as is; overrides
            ``axis_correction``). The runner uses it to keep relative corrections exact.

        Returns
        -------
        bytes
            The ASCII datagram ``<Sen Type="SENTYPE">...<IPOC>ipoc</IPOC></Sen>`` with every
            configured RECEIVE element (values not given written as 0, or an empty text for
            STRING).

        Raises
        ------
        RsiMessageError
            ``non_finite`` if a value is NaN or infinite (nothing is written).
        """
        wire = {}
        if axis_correction_deg is not None and self.axis_element:
            wire[self.axis_element] = _six(axis_correction_deg, AXES)
        elif axis_correction is not None and self.axis_element:
            wire[self.axis_element] = _to_deg(axis_correction)
        if cartesian_correction is not None and self.cartesian_element:
            wire[self.cartesian_element] = _to_wire_pose(cartesian_correction)
        if self.stop_element:
            wire[self.stop_element] = bool(stop)
        body = self._write(self._receive, wire, extra, self.decimals)
        return f"{self._sen_open}{body}<IPOC>{_ipoc_text(ipoc)}</IPOC></Sen>".encode("ascii")

    def parse_reply(self, data: bytes) -> SensorReply:
        """Parse a PC reply (``<Sen Type=SENTYPE>``); raises :class:`RsiMessageError`.

        Parameters
        ----------
        data : bytes
            One UDP payload from the PC (at most :data:`~smcvs.rsi.messages.MAX_DATAGRAM` bytes).

        Returns
        -------
        SensorReply
            The echoed IPOC, the configured values and the typed corrections.

        Raises
        ------
        RsiMessageError
            ``wrong_type`` when the ``Type`` attribute is not the configured ``SENTYPE``, and
            the same checks as :meth:`parse_state` for the RECEIVE elements.
        """
        root = self._root(data, "Sen")
        typ = root.attrib.get("Type")
        if typ != self.config.sentype:
            raise RsiMessageError("wrong_type", f"Sen Type={typ!r}, expected {self.config.sentype!r}")
        values, unexpected, ipoc = self._read(root, self._receive)
        axis = _angles(values.get(self.axis_element), AXES) if self.axis_element else None
        cart = _pose(values.get(self.cartesian_element)) if self.cartesian_element else None
        stop = values.get(self.stop_element) if self.stop_element else None
        return SensorReply(ipoc=ipoc, values=values, unexpected=unexpected,
                           axis_correction=axis, cartesian_correction=cart, stop=stop)

    # ------------------------------------------------------------------ internals
    def _root(self, data, tag: str):
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise RsiMessageError("not_xml", f"expected bytes, got {type(data).__name__}")
        data = bytes(data)
        if len(data) > MAX_DATAGRAM:
            raise RsiMessageError("oversized", f"{len(data)} bytes > {MAX_DATAGRAM}")
        try:
            root = parse_xml(data, max_bytes=MAX_DATAGRAM, max_depth=3, max_elements=128,
                             max_text=256)
        except XmlRejected as exc:
            raise RsiMessageError(exc.kind, exc.detail) from None
        if root.tag != tag:
            raise RsiMessageError("wrong_root", f"<{root.tag}>, expected <{tag}>")
        return root

    def _read(self, root, layout: _Layout):
        values: dict = {}
        unexpected: list[str] = []
        ipoc = None
        for node in root.children:
            name = node.tag
            if name == "IPOC":
                if ipoc is not None:
                    raise RsiMessageError("duplicate_element", "<IPOC> twice")
                ipoc = _parse_ipoc(node)
                continue
            spec = layout.by_name.get(name)
            if spec is None:
                unexpected.append(name)
                continue
            if name in values:
                raise RsiMessageError("duplicate_element", f"<{name}> twice")
            if node.children:
                raise RsiMessageError("unexpected_element", f"<{name}> has child elements")
            if spec.is_text:
                values[name] = _parse_value(node.text, spec.fields[0].type, name)
                unexpected.extend(f"{name}.{a}" for a in node.attrib)
            else:
                attrib = node.attrib
                group = {}
                for f in spec.fields:
                    if f.attribute not in attrib:
                        raise RsiMessageError("missing_element", f"<{name} {f.attribute}=...> missing")
                    group[f.attribute] = _parse_value(attrib[f.attribute], f.type,
                                                      f"{name}.{f.attribute}")
                if len(attrib) != len(group):
                    unexpected.extend(f"{name}.{a}" for a in attrib if a not in group)
                values[name] = group
        if ipoc is None:
            raise RsiMessageError("missing_ipoc", "no <IPOC>")
        missing = [e.name for e in layout.elements if e.name not in values]
        if missing:
            raise RsiMessageError("missing_element", f"configured elements missing: {missing[:8]}")
        if unexpected and self.strict:
            raise RsiMessageError("unexpected_element", f"not configured: {unexpected[:8]}")
        return values, tuple(unexpected[:32]), ipoc

    def _write(self, layout: _Layout, wire: dict, extra: dict | None, decimals: int) -> str:
        extra = extra or {}
        parts = []
        for el in layout.elements:
            given = wire.get(el.name)
            if el.is_text:
                f = el.fields[0]
                value = given if given is not None else extra.get(el.name)
                parts.append(f"<{el.name}>{_format(value, f.type, decimals, el.name, text=True)}</{el.name}>")
                continue
            attrs = []
            for f in el.fields:
                value = given.get(f.attribute) if given is not None else None
                if value is None:
                    value = extra.get(f"{el.name}.{f.attribute}")
                attrs.append(f'{f.attribute}="{_format(value, f.type, decimals, f"{el.name}.{f.attribute}")}"')
            parts.append(f"<{el.name} {' '.join(attrs)} />")
        return "".join(parts)


# ---------------------------------------------------------------------- value helpers
def _robot_type(attrib: dict) -> str | None:
    """The ``Type`` of ``<Rob>``; KUKA writes ``Type``, some emulators (ROS-Industrial's
    kuka_rsi_simulator) ``TYPE``. Both present and different: refused."""
    a, b = attrib.get("Type"), attrib.get("TYPE")
    if a is not None and b is not None and a != b:
        raise RsiMessageError("wrong_type", f"Rob Type={a!r} and TYPE={b!r} disagree")
    return a if a is not None else b


def _parse_ipoc(node) -> int:
    text = node.text
    if node.attrib or node.children or not _IPOC.fullmatch(text):
        raise RsiMessageError("bad_ipoc", f"IPOC {text[:32]!r} is not a non-negative integer")
    value = int(text)
    if value >= 1 << 64:
        raise RsiMessageError("bad_ipoc", "IPOC does not fit 64 bits")
    return value


def _ipoc_text(ipoc) -> str:
    if isinstance(ipoc, bool) or not isinstance(ipoc, (int, np.integer)) or not 0 <= ipoc < 1 << 64:
        raise RsiMessageError("bad_ipoc", f"IPOC {ipoc!r} is not a 64-bit non-negative integer")
    return str(int(ipoc))


def _parse_value(text: str, typ: str, where: str):
    if typ == "DOUBLE":
        if _DOUBLE.fullmatch(text) is None:
            if text.strip().lower() in _NONFINITE:
                raise RsiMessageError("non_finite", f"{where}={text!r}")
            raise RsiMessageError("bad_value", f"{where}={text[:32]!r} is not a number")
        value = float(text)
        if not math.isfinite(value):
            raise RsiMessageError("non_finite", f"{where}={text[:32]!r}")
        if abs(value) > MAX_MAGNITUDE:
            raise RsiMessageError("out_of_range", f"{where}={text[:32]!r}")
        return value
    if typ == "LONG":
        if not _LONG.fullmatch(text):
            raise RsiMessageError("bad_value", f"{where}={text[:32]!r} is not an integer")
        value = int(text)
        if abs(value) > MAX_MAGNITUDE * 10:
            raise RsiMessageError("out_of_range", f"{where}={text[:32]!r}")
        return value
    if typ == "BOOL":
        upper = text.upper()
        if upper in ("1", "TRUE"):
            return True
        if upper in ("0", "FALSE"):
            return False
        raise RsiMessageError("bad_value", f"{where}={text[:32]!r} is not a BOOL")
    return text  # STRING


def _format(value, typ: str, decimals: int, where: str, text: bool = False) -> str:
    if typ == "DOUBLE":
        x = 0.0 if value is None else float(value)
        if not math.isfinite(x) or abs(x) > MAX_MAGNITUDE:
            raise RsiMessageError("non_finite" if not math.isfinite(x) else "out_of_range",
                                  f"refusing to write {where}={x!r}")
        out = f"{x:.{decimals}f}"
        return "0" + out[2:] if out.startswith("-0") and float(out) == 0.0 else out
    if typ == "LONG":
        return str(int(value or 0))
    if typ == "BOOL":
        return "1" if value else "0"
    s = "" if value is None else str(value)
    return escape(s) if text else escape(s, {'"': "&quot;"})


def _six(values, names) -> dict:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (6,):
        raise RsiMessageError("bad_value", f"expected 6 values, got {arr.shape}")
    return dict(zip(names, (float(v) for v in arr)))


def _to_deg(q) -> dict:
    arr = np.asarray(q, dtype=float).reshape(-1)
    if arr.shape != (6,):
        raise RsiMessageError("bad_value", f"expected 6 axis values, got {arr.shape}")
    return dict(zip(AXES, (float(v) for v in np.rad2deg(arr))))


def _to_wire_pose(p) -> dict:
    arr = np.asarray(p, dtype=float).reshape(-1)
    if arr.shape != (6,):
        raise RsiMessageError("bad_value", f"expected 6 pose values, got {arr.shape}")
    wire = np.concatenate([arr[:3] * 1000.0, np.rad2deg(arr[3:])])
    return dict(zip(CARTESIAN, (float(v) for v in wire)))


def _angles(group, names) -> np.ndarray | None:
    if not isinstance(group, dict):
        return None
    try:
        return np.array([group[n] * _DEG for n in names])
    except (KeyError, TypeError):
        return None


def _pose(group) -> np.ndarray | None:
    if not isinstance(group, dict) or not all(n in group for n in CARTESIAN):
        return None
    v = np.array([group[n] for n in CARTESIAN], dtype=float)
    return np.concatenate([v[:3] / 1000.0, v[3:] * _DEG])


def _scalar(group, name):
    if isinstance(group, dict):
        return group.get(name)
    return None
