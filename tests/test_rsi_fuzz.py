"""Fuzzing the RSI parsers: 100,000+ random and mutated datagrams never crash and never move the arm.

The datagrams go straight into the runner's per-datagram logic (ServoCore.handle, which parses
with RsiCodec) and into the emulator's reply validation (EmulatorCore.offer_reply), not through
the network. A seeded mutation fuzzer produces the bulk; Hypothesis checks round trips.
"""

import random
import xml.etree.ElementTree as ET

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from _rsi_support import HOME, rob_datagram
from smcvs.rsi import (EmulatorCore, RsiCodec, RunnerOptions, ServoCore, default_config_path,
                       load_config)
from smcvs.rsi.messages import MESSAGE_ERRORS, RsiMessageError
from smcvs.rsi.servo_core import _Accel

CONFIG = load_config(default_config_path())
PEER = ("127.0.0.1", 50000)
NASTY_NUMBERS = [b"nan", b"NaN", b"inf", b"-inf", b"1e309", b"-1e309", b"", b"abc", b"1e12",
                 b"-0", b"0x1F", b"1_000", b" 1", b"1 ", b"\xef\xbc\x91", b"9" * 400, b"1e-999",
                 b"+", b".", b"-.5e", b"1.0.0", b"\x00", b"&#49;", b"&amp;"]
INJECTIONS = [b'<!DOCTYPE Rob [<!ENTITY a "xxxxxxxxxx"><!ENTITY b "&a;&a;&a;&a;&a;&a;">]>',
              b'<!DOCTYPE Rob SYSTEM "http://127.0.0.1:1/x.dtd">', b"<?xml version='1.0'?>",
              b"<!-- comment -->", b"<![CDATA[<IPOC>1</IPOC>]]>", b"<?pi data?>", b"\xef\xbb\xbf",
              b"<Foo/>", b'<Delay D="1"/>', b"<IPOC>5</IPOC>", b"<IPOC></IPOC>", b"<IPOC>-4</IPOC>",
              b"<AIPos/>", b"<Rob>", b"</Rob>", b"&unknown;", b"<a><b><c><d><e>x</e></d></c></b></a>"]


def mutate(rng: random.Random, data: bytes) -> bytes:
    """One random mutation of ``data``."""
    op = rng.randrange(12)
    if op == 0:  # random bytes
        return bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 300)))
    if op == 1:  # truncated
        return data[: rng.randrange(len(data) + 1)]
    if op == 2:  # bit flips
        b = bytearray(data)
        for _ in range(rng.randrange(1, 6)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b)
    if op == 3:  # a value replaced by a nasty one
        parts = data.split(b'"')
        if len(parts) > 2:
            i = rng.randrange(1, len(parts) - 1, 2)
            parts[i] = rng.choice(NASTY_NUMBERS)
        return b'"'.join(parts)
    if op == 4:  # injected markup somewhere
        i = rng.randrange(len(data) + 1)
        return data[:i] + rng.choice(INJECTIONS) + data[i:]
    if op == 5:  # a byte range deleted or duplicated
        i, j = sorted(rng.randrange(len(data) + 1) for _ in range(2))
        return data[:i] + data[j:] if rng.random() < 0.5 else data[:j] + data[i:j] + data[j:]
    if op == 6:  # oversized
        return data + b" " * rng.randrange(8000, 70000)
    if op == 7:  # other encodings
        return data.decode("latin-1").encode(rng.choice(["utf-16", "utf-16-be", "utf-32"]))
    if op == 8:  # IPOC games
        return data.replace(b"<IPOC>", b"<IPOC>" + rng.choice([b"", b"-", b"x", b"99999999999999999999999", b" "]))
    if op == 9:  # entity bomb prefix
        return INJECTIONS[0] + data
    if op == 10:  # deep nesting
        n = rng.randrange(2, 50)
        return b"<Rob>" + b"<a>" * n + b"</a>" * n + data
    return data  # unchanged (valid)


def test_60k_datagrams_into_the_runner_never_crash_and_never_move_a_holding_arm():
    rng = random.Random(20180705)
    nrng = np.random.default_rng(20180705)
    pc = RsiCodec(CONFIG)
    # core_hold has no control commands: the arm must never move whatever it receives.
    core_hold = ServoCore(pc, RunnerOptions(), control_period=0.1)
    # core_move has fresh commands every cycle: its output must stay finite and bounded.
    opts = RunnerOptions()
    core_move = ServoCore(pc, opts, control_period=0.1)
    ipoc, t = 1000, 0.0
    held = None
    prev_move = None
    q_deg = np.array([0.0, -90.0, 90.0, 0.0, 90.0, 0.0])
    n, answered, rejected = 60_000, 0, 0
    for k in range(n):
        ipoc += 4
        t += 0.004
        q_deg = q_deg + nrng.uniform(-0.05, 0.05, 6) * (k % 3 == 0)
        base = rob_datagram(ipoc, q_deg=q_deg, s_deg=(0, -90, 90, 0, 90, 0))
        data = base if k < 3 else mutate(rng, base)
        core_move.accel = _Accel(np.array(rng.choice([[1e3] * 6, [-2.0] * 6, [0.3, -0.1, 0, 0, 0.2, 0]])), t)
        for core in (core_hold, core_move):
            reply = core.handle(data, PEER if rng.random() > 0.001 else ("10.0.0.1", 1), t)
            if reply is None:
                rejected += core is core_hold
                continue
            answered += core is core_hold
            root = ET.fromstring(reply)  # always well-formed for an independent reader
            assert root.tag == "Sen" and int(root.find("IPOC").text) > 0
            corr = pc.parse_reply(reply).axis_correction
            assert np.all(np.isfinite(corr))
            if core is core_hold:
                if held is None:
                    held = corr
                np.testing.assert_array_equal(corr, held)
            else:
                q_cmd = np.deg2rad([0, -90, 90, 0, 90, 0]) + corr
                assert np.all(q_cmd >= opts.limits.q_min - 1e-9) and np.all(q_cmd <= opts.limits.q_max + 1e-9)
                if prev_move is not None:
                    assert np.all(np.abs(corr - prev_move) <= opts.limits.max_step + 1e-9)
                prev_move = corr
    counts = core_hold.anomalies.counts
    assert answered > 1000 and rejected > 20_000
    assert counts["forbidden_dtd"] > 100 and counts["oversized"] > 100 and counts["not_xml"] > 1000
    assert set(counts) <= set(MESSAGE_ERRORS) | {"stale_ipoc", "foreign_sender", "out_of_range",
                                                 "unexpected_element", "bad_ipoc", "lost_reply"}


def test_40k_replies_into_the_emulator_never_crash_and_never_exceed_its_limits():
    rng = random.Random(11)
    nrng = np.random.default_rng(11)
    pc = RsiCodec(CONFIG)
    emu = EmulatorCore(RsiCodec(CONFIG, strict=True))
    accepted = 0
    for k in range(40_000):
        emu.next_datagram()
        st_ipoc = emu.ipoc
        corr = [np.zeros(6), np.deg2rad(nrng.uniform(-0.5, 0.5, 6)) + (emu.setpoint - HOME),
                np.deg2rad(nrng.uniform(-200, 200, 6))][rng.randrange(3)]
        data = pc.build_reply(st_ipoc, axis_correction=corr, stop=False)
        if k % 5:
            data = mutate(rng, data)
        before = emu.setpoint.copy()
        ok = emu.offer_reply(data)
        if ok:
            accepted += 1
            assert np.all(emu.setpoint >= emu.q_lo) and np.all(emu.setpoint <= emu.q_hi)
            assert np.all(np.abs(emu.setpoint - before) <= emu.qd_max * emu.cycle * 1.001)
        else:
            np.testing.assert_array_equal(emu.setpoint, before)
        emu.stopped_by_sensor = False  # a mutated Stop=1 must not end the fuzz run
        emu.end_cycle()
        assert np.all(np.isfinite(emu.q))
    assert accepted > 1000 and sum(emu.invalid.values()) > 10_000


finite = st.floats(min_value=-170.0, max_value=170.0, allow_nan=False, width=64)


@settings(max_examples=300, deadline=None)
@given(q=st.lists(finite, min_size=6, max_size=6), ipoc=st.integers(0, (1 << 64) - 1),
       delay=st.integers(0, 10**6))
def test_state_roundtrip_property(q, ipoc, delay):
    codec = RsiCodec(CONFIG, state_decimals=6)
    st_ = codec.parse_state(codec.build_state(ipoc, q=np.deg2rad(q), q_setpoint=np.deg2rad(q),
                                              pose=np.zeros(6), pose_setpoint=np.zeros(6), delay=delay))
    assert st_.ipoc == ipoc and st_.delay == delay
    np.testing.assert_allclose(np.rad2deg(st_.q), q, atol=6e-7)


@settings(max_examples=300, deadline=None)
@given(corr=st.lists(st.floats(min_value=-1e3, max_value=1e3, allow_nan=False), min_size=6, max_size=6),
       ipoc=st.integers(0, (1 << 64) - 1), stop=st.booleans())
def test_reply_roundtrip_property(corr, ipoc, stop):
    codec = RsiCodec(CONFIG)
    back = codec.parse_reply(codec.build_reply(ipoc, axis_correction_deg=corr, stop=stop))
    assert back.ipoc == ipoc and back.stop == stop
    np.testing.assert_allclose(np.rad2deg(back.axis_correction), corr, atol=6e-9)


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=600))
def test_arbitrary_bytes_raise_only_message_errors(data):
    codec = RsiCodec(CONFIG)
    for parse in (codec.parse_state, codec.parse_reply):
        try:
            parse(data)
        except RsiMessageError as exc:
            assert exc.kind in MESSAGE_ERRORS
