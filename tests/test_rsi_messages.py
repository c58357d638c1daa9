"""RSI datagrams: format, units, digits, and rejection of malformed input."""

import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from _rsi_support import HOME, kuka_config, rob_datagram, ros_config
from smcvs.errors import ParameterError
from smcvs.rsi import RsiCodec, RsiMessageError, default_config_path, load_config


@pytest.fixture()
def codec():
    return RsiCodec(load_config(default_config_path()))


def test_state_roundtrip_in_radians_and_metres(codec):
    q = np.deg2rad([10.5, -80.25, 95.125, -3.0, 45.0, 170.0])
    pose = np.array([0.455, -0.01, 0.9, np.pi / 2, 0.1, -0.2])
    data = codec.build_state(4208163816, q=q, q_setpoint=HOME, pose=pose, pose_setpoint=pose, delay=7)
    st = codec.parse_state(data)
    assert st.ipoc == 4208163816 and st.delay == 7 and st.robot_type == "KUKA"
    np.testing.assert_allclose(st.q, q, atol=np.deg2rad(5e-5))
    np.testing.assert_allclose(st.q_setpoint, HOME, atol=1e-9)
    np.testing.assert_allclose(st.pose, pose, atol=1e-6)
    assert st.values["AIPos"]["A1"] == 10.5  # raw wire value in degrees
    assert st.values["RIst"]["X"] == 455.0  # millimetres


def test_reply_is_degrees_with_enough_digits(codec):
    # A 4 ms step of a 0.01 deg/s motion is 4e-5 deg: it must survive with many digits.
    step = np.deg2rad(np.full(6, 4e-5))
    reply = codec.build_reply(99, axis_correction=step)
    root = ET.fromstring(reply)
    assert root.tag == "Sen" and root.attrib == {"Type": "ImFree"}
    values = [float(root.find("AKorr").attrib[f"A{i}"]) for i in range(1, 7)]
    np.testing.assert_allclose(values, 4e-5, rtol=1e-3)
    assert root.find("IPOC").text == "99" and root.find("Stop").text == "0"
    assert [c.tag for c in root] == ["AKorr", "Stop", "IPOC"]  # configured order, IPOC last
    back = codec.parse_reply(reply)
    np.testing.assert_allclose(back.axis_correction, step, rtol=1e-3)
    assert b"e-" not in reply  # fixed-point, never exponent notation


def test_reply_refuses_non_finite(codec):
    with pytest.raises(RsiMessageError) as info:
        codec.build_reply(1, axis_correction=[0, 0, np.nan, 0, 0, 0])
    assert info.value.kind == "non_finite"
    with pytest.raises(RsiMessageError):
        codec.build_reply(-1, axis_correction=np.zeros(6))


def test_ros_simulator_datagram_and_ros_reply_shape():
    """Interoperability with kuka_rsi_hw_interface: its datagram shape and its AK reply."""
    codec = RsiCodec(ros_config())
    # The ROS simulator writes <Rob TYPE="KUKA"> with str(float) values and no Delay spacing.
    ros = (b'<Rob TYPE="KUKA"><RIst X="0.0" Y="0.0" Z="0.0" A="0.0" B="0.0" C="0.0" />'
           b'<RSol X="0.0" Y="0.0" Z="0.0" A="0.0" B="0.0" C="0.0" />'
           b'<AIPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="90.0" A6="0.0" />'
           b'<ASPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="90.0" A6="0.0" />'
           b'<Delay D="0" /><IPOC>0</IPOC></Rob>')
    st = codec.parse_state(ros)
    np.testing.assert_allclose(st.q, HOME)
    reply = codec.build_reply(st.ipoc, axis_correction=np.deg2rad([1, 2, 3, 4, 5, 6]))
    root = ET.fromstring(reply)  # what a tinyxml/ElementTree reader sees
    assert root.attrib["Type"] == "ImFree"
    ak = root.find("AK").attrib
    assert [float(ak[f"A{i}"]) for i in range(1, 7)] == pytest.approx([1, 2, 3, 4, 5, 6])
    assert int(root.find("IPOC").text) == 0


def test_kuka_style_other_elements_pass_through():
    codec = RsiCodec(kuka_config())
    extra = {"EStr": "hello <robot> & co", "Tech.T21": 1.25, "DiO": 125}
    reply = codec.build_reply(5, axis_correction=np.zeros(6), extra=extra)
    back = codec.parse_reply(reply)
    assert back.values["EStr"] == "hello <robot> & co"
    assert back.values["Tech"]["T21"] == 1.25 and back.values["Tech"]["T210"] == 0.0
    assert back.values["DiO"] == 125
    state = codec.build_state(6, q=HOME, q_setpoint=HOME, extra={"DiL": 3, "Digout.o2": True,
                                                                  "Source1": -2.5})
    st = codec.parse_state(state)
    assert st.values["DiL"] == 3 and st.values["Digout"] == {"o1": False, "o2": True}
    assert st.values["Source1"] == -2.5 and len(st.values["Tech"]) == 10


BAD_STATES = {
    "empty": b"",
    "oversized": b"<Rob>" + b" " * 9000 + b"</Rob>",
    "not_xml": rob_datagram(5)[:-20],  # truncated
    "wrong_root": b"<Sen Type='ImFree'><IPOC>1</IPOC></Sen>",
    "missing_ipoc": rob_datagram(5).replace(b"<IPOC>5</IPOC>", b""),
    "bad_ipoc": rob_datagram("12a"),
    "missing_element": rob_datagram(5).replace(b'<Delay D="0"/>', b""),
    "duplicate_element": rob_datagram(5, extra='<Delay D="1"/>'),
    "bad_value": rob_datagram(5).replace(b'A1="0.0000"', b'A1="zero"', 1),
    "non_finite": rob_datagram(5).replace(b'A1="0.0000"', b'A1="NaN"', 1),
    "out_of_range": rob_datagram(5).replace(b'A1="0.0000"', b'A1="1e12"', 1),
}


@pytest.mark.parametrize("kind", sorted(BAD_STATES))
def test_malformed_state_is_rejected_with_its_kind(codec, kind):
    with pytest.raises(RsiMessageError) as info:
        codec.parse_state(BAD_STATES[kind])
    assert info.value.kind == kind


def test_rob_type_must_be_kuka(codec):
    """KUKA's controllers send <Rob Type="KUKA"> whatever SENTYPE is (SENTYPE types the PC's
    reply); ROS-Industrial's kuka_rsi_simulator writes TYPE="KUKA". Anything else is refused."""
    good = rob_datagram(5)
    assert codec.parse_state(good).robot_type == "KUKA"
    assert codec.parse_state(good.replace(b'Type="KUKA"', b'TYPE="KUKA"')).robot_type == "KUKA"
    for bad in (b'Type="ImFree"', b'Type="kuka"', b'Type=""', b"", b'Type="KUKA" TYPE="ABB"'):
        with pytest.raises(RsiMessageError) as info:
            codec.parse_state(good.replace(b'Type="KUKA"', bad))
        assert info.value.kind == "wrong_type"
    other = RsiCodec(codec.config, robot_type="KR C5")
    assert other.parse_state(good.replace(b'Type="KUKA"', b'Type="KR C5"')).robot_type == "KR C5"
    anything = RsiCodec(codec.config, robot_type=None)
    assert anything.parse_state(good.replace(b' Type="KUKA"', b"")).robot_type is None
    with pytest.raises(ParameterError):
        RsiCodec(codec.config, robot_type="")


@pytest.mark.parametrize("digits", ["\uff11", "\u0661", "\u0967", "\U0001d7cf", "1\uff10"])
def test_non_ascii_digits_are_not_numbers(codec, digits):
    """Python's float() and \\d accept full-width, Arabic-Indic, Devanagari and mathematical
    digits; no controller writes them, and none may parse as a number."""
    assert float(digits) > 0  # what a naive parser would accept
    raw = digits.encode("utf-8")
    for data in (rob_datagram(5).replace(b'A1="0.0000"', b'A1="' + raw + b'"', 1),
                 rob_datagram(5).replace(b'D="0"', b'D="' + raw + b'"'),
                 rob_datagram(5).replace(b"<IPOC>5</IPOC>", b"<IPOC>" + raw + b"</IPOC>")):
        with pytest.raises(RsiMessageError) as info:
            codec.parse_state(data)
        assert info.value.kind in ("bad_value", "bad_ipoc")


def test_a_trailing_newline_is_not_part_of_a_number(codec):
    with pytest.raises(RsiMessageError):
        codec.parse_state(rob_datagram(5).replace(b'A1="0.0000"', b'A1="0.0000&#10;"', 1))
    with pytest.raises(RsiMessageError):
        codec.parse_state(rob_datagram(5).replace(b"<IPOC>5</IPOC>", b"<IPOC>5&#10;x</IPOC>"))


def test_negative_and_huge_ipoc(codec):
    for ipoc in ("-1", "+7", "0x10", str(1 << 64), "1.5", ""):
        with pytest.raises(RsiMessageError) as info:
            codec.parse_state(rob_datagram(ipoc))
        assert info.value.kind in ("bad_ipoc", "missing_ipoc")


def test_unexpected_elements_lenient_or_strict(codec):
    data = rob_datagram(5, extra='<Foo x="1"/>').replace(b'<Delay D="0"/>', b'<Delay D="0" E="2"/>')
    assert set(codec.parse_state(data).unexpected) == {"Foo", "Delay.E"}
    strict = RsiCodec(codec.config, strict=True)
    with pytest.raises(RsiMessageError) as info:
        strict.parse_state(data)
    assert info.value.kind == "unexpected_element"


def test_reply_checks_sentype_and_elements(codec):
    good = codec.build_reply(3, axis_correction=np.zeros(6))
    assert codec.parse_reply(good).ipoc == 3
    for bad, kind in [(good.replace(b"ImFree", b"Other"), "wrong_type"),
                      (good.replace(b"<Stop>0</Stop>", b""), "missing_element"),
                      (good.replace(b'A3="0.00000000"', b'A3="inf"'), "non_finite"),
                      (good.replace(b"<Stop>0</Stop>", b"<Stop>maybe</Stop>"), "bad_value")]:
        with pytest.raises(RsiMessageError) as info:
            codec.parse_reply(bad)
        assert info.value.kind == kind


def test_billion_laughs_and_external_entities_are_refused_fast(codec):
    lol = b"".join(b'<!ENTITY l%d "&l%d;&l%d;&l%d;&l%d;&l%d;&l%d;&l%d;&l%d;&l%d;&l%d;">' % ((i,) + (i - 1,) * 10)
                   for i in range(1, 10))
    bomb = b'<?xml version="1.0"?><!DOCTYPE Rob [<!ENTITY l0 "lol">' + lol + b']><Rob><IPOC>&l9;</IPOC></Rob>'
    external = b'<!DOCTYPE Rob [<!ENTITY x SYSTEM "file:///etc/passwd">]><Rob><IPOC>&x;</IPOC></Rob>'
    utf16 = '<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE Rob [<!ENTITY a "1">]><Rob><IPOC>&a;</IPOC></Rob>'
    for doc in (bomb, external, utf16.encode("utf-16")):
        t = time.perf_counter()
        with pytest.raises(RsiMessageError) as info:
            codec.parse_state(doc)
        assert time.perf_counter() - t < 0.05
        assert info.value.kind == "forbidden_dtd"


def test_undeclared_entity_is_not_xml(codec):
    with pytest.raises(RsiMessageError) as info:
        codec.parse_state(rob_datagram("&a;"))
    assert info.value.kind == "not_xml"


def test_codec_needs_a_unique_axis_group():
    from smcvs.errors import ParameterError
    cfg = ros_config()
    with pytest.raises(ParameterError):
        RsiCodec(cfg, axis_element="AKorr")
    assert RsiCodec(cfg).axis_element == "AK"
