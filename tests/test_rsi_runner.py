"""The server thread's per-datagram logic (ServoCore), without sockets.

The tests feed datagrams with the IPOC growing by 4 (ms) per 4 ms cycle, as a KR C4 does; the
first ``CAL`` intervals calibrate the robot clock, and the arm holds meanwhile.
"""

import numpy as np
import pytest

from _rsi_support import rob_datagram
from smcvs.rsi import RsiCodec, RunnerOptions, SafetyLimits, ServoCore, default_config_path, load_config
from smcvs.rsi.servo_core import _Accel

PEER = ("127.0.0.1", 50000)
HOME_DEG = (0, -90, 90, 0, 90, 0)


CAL = RunnerOptions().calibration_cycles


def make_core(**kw):
    setup = {k: kw.pop(k) for k in ("q_start", "start_tolerance") if k in kw}
    codec = RsiCodec(load_config(default_config_path()))
    return ServoCore(codec, RunnerOptions(**kw), control_period=0.1, **setup), codec


def correction(codec, reply):
    return np.rad2deg(codec.parse_reply(reply).axis_correction)


def calibrate(core):
    """The first datagram and the calibration: returns (next IPOC, next time)."""
    run_cycles(core, CAL + 1, 0, 0.0)
    assert core.clock.calibrated and core.clock.cycle == 0.004
    return 4 * (CAL + 1), 0.004 * (CAL + 1)


def test_first_datagram_adopts_measured_position():
    core, codec = make_core()
    q_deg = (1.0, -89.5, 90.25, 0.0, 90.0, -2.0)
    reply = core.handle(rob_datagram(100, q_deg=q_deg, s_deg=HOME_DEG), PEER, now=0.0)
    assert core.started.is_set() and core.peer == PEER
    np.testing.assert_allclose(core.snapshot.q, np.deg2rad(q_deg))
    assert codec.parse_reply(reply).ipoc == 100
    # absolute corrections are offsets from ASPos of the first datagram: the setpoint goes to
    # the measured position, at most max_step (0.1 deg) per cycle
    corr = [correction(codec, reply)] + [
        correction(codec, core.handle(rob_datagram(104 + 4 * k, q_deg=q_deg, s_deg=HOME_DEG), PEER,
                                      0.004 * (k + 1))) for k in range(30)]
    assert np.all(np.abs(np.diff([np.zeros(6)] + corr, axis=0)) <= 0.1 + 1e-9)
    np.testing.assert_allclose(corr[-1], np.subtract(q_deg, HOME_DEG), atol=1e-7)


def test_only_increasing_ipocs_from_the_session_peer():
    core, _ = make_core()
    assert core.handle(rob_datagram(100), PEER, 0.0) is not None
    assert core.handle(rob_datagram(100), PEER, 0.004) is None  # repeated
    assert core.handle(rob_datagram(96), PEER, 0.008) is None  # stale
    assert core.handle(rob_datagram(104), ("127.0.0.1", 1), 0.008) is None  # someone else
    assert core.handle(rob_datagram(10**9), PEER, 0.008) is None  # implausible jump
    assert core.handle(rob_datagram(104), PEER, 0.008) is not None
    c = core.anomalies.counts
    assert c["stale_ipoc"] == 2 and c["foreign_sender"] == 1 and c["bad_ipoc"] == 1


def run_cycles(core, n, ipoc0, t0, q_deg=HOME_DEG, delay=0):
    replies = []
    for k in range(n):
        replies.append(core.handle(rob_datagram(ipoc0 + 4 * k, q_deg=q_deg, delay=delay), PEER,
                                   t0 + 0.004 * k))
    return replies


def test_moves_with_fresh_commands_and_holds_when_control_goes_stale():
    core, codec = make_core()
    run_cycles(core, 1, 0, 0.0)
    assert core.holding == "calibrating the robot clock"
    ipoc, t = calibrate(core)
    assert core.holding == "waiting for the first control command"
    core.accel = _Accel(np.full(6, 1.0), stamp=t)
    replies = run_cycles(core, 50, ipoc, t)  # 0.2 s of robot time < stale_after = 0.3 s
    moved = correction(codec, replies[-1])
    assert np.all(moved > 0.01) and core.holding is None
    # the command ages in robot time (the IPOC), whatever the PC's clock says
    replies = run_cycles(core, 200, ipoc + 200, 0.0 * t)
    assert core.holding == "control stale"
    last = [correction(codec, r) for r in replies[-5:]]
    for c in last[1:]:
        np.testing.assert_array_equal(c, last[0])  # at rest: the position is held
    assert any(reason == "control stale" for _, reason in core.holds)


def test_hold_request_from_the_control_thread():
    core, codec = make_core()
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.full(6, 1.0), stamp=t)
    core.hold_request = "controller returned a non-finite or mis-shaped command"
    replies = run_cycles(core, 20, ipoc, t)
    np.testing.assert_allclose(correction(codec, replies[-1]), 0.0, atol=1e-9)
    assert core.holding.startswith("controller returned")


def test_implausible_measurement_holds_and_is_not_published():
    core, codec = make_core()
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.full(6, 1.0), stamp=t)
    run_cycles(core, 10, ipoc, t)
    snap = core.snapshot
    jump = (30, -90, 90, 0, 90, 0)
    reply = core.handle(rob_datagram(ipoc + 40, q_deg=jump), PEER, t + 0.04)
    assert reply is not None and core.snapshot is snap
    assert core.holding == "implausible robot datagram" and core.anomalies.counts["out_of_range"] == 1
    far = core.handle(rob_datagram(ipoc + 44, q_deg=(0, -90, 90, 0, 500, 0)), PEER, t + 0.044)
    assert far is not None and core.anomalies.counts["out_of_range"] == 2
    assert core.snapshot is snap


def test_clean_stop_sends_stop_then_finishes():
    core, codec = make_core(stop_cycles=5)
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.full(6, 2.0), stamp=t)
    run_cycles(core, 20, ipoc, t)
    core.request_stop("test")
    stops = []
    k = 0
    while not core.finished and k < 500:
        r = core.handle(rob_datagram(ipoc + 80 + 4 * k), PEER, t + 0.08 + 0.004 * k)
        stops.append(codec.parse_reply(r).stop)
        k += 1
    assert core.finished and core.finish_reason == "test"
    assert stops[-5:] == [True] * 5 and stops[0] is False  # brakes first, then Stop
    assert core.handle(rob_datagram(10_000), PEER, 9.0) is None


def test_refuses_to_start_away_from_the_scenario_start():
    core, _ = make_core(q_start=np.deg2rad([10, -90, 90, 0, 90, 0]))
    assert core.handle(rob_datagram(0), PEER, 0.0) is None
    assert core.finished and not core.started.is_set()
    assert core.anomalies.counts["start_mismatch"] == 1


def test_relative_corrections_add_up_exactly():
    core, codec = make_core(correction_mode="relative")
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.array([0.3, -0.2, 0.1, 0.05, -0.4, 0.25]), stamp=t)
    replies = run_cycles(core, 70, ipoc, t)
    total = sum(correction(codec, r) for r in replies)
    commanded = np.rad2deg(core.integrator.q) - np.array(HOME_DEG)
    np.testing.assert_allclose(total, commanded, atol=1e-7)


def test_max_cycles_ends_the_run_cleanly():
    core, _ = make_core(max_cycles=10, stop_cycles=3)
    run_cycles(core, 30, 0, 0.0)
    assert core.finished and core.finish_reason == "max_cycles reached"


def test_limits_are_enforced_on_the_wire():
    core, codec = make_core(limits=SafetyLimits.kr6r900(max_step_deg=0.2, qdd_max=100.0))
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.full(6, 100.0), stamp=t)
    replies = run_cycles(core, 60, ipoc, t)
    corr = np.array([correction(codec, r) for r in replies])
    assert np.all(np.abs(np.diff(corr, axis=0)) <= 0.2 + 1e-6)


def test_a_missed_reply_is_caught_up_within_max_step():
    """Delay grows when a reply missed its cycle: the arm kept the correction before it. The
    commanded trajectory goes on in robot time, and the next reply catches up with it from the
    correction the arm kept, never by more than max_step in one cycle."""
    core, codec = make_core(limits=SafetyLimits.kr6r900(max_step_deg=0.05, qdd_max=100.0))
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.full(6, 0.5), stamp=t)  # slow: 0.5 rad/s^2
    corr = [correction(codec, r) for r in run_cycles(core, 30, ipoc, t)]
    kept = corr[-2]  # the last reply was lost: the next datagram reports Delay = 1
    nxt = correction(codec, core.handle(rob_datagram(ipoc + 120, delay=1), PEER, t + 0.12))
    trajectory = np.rad2deg(core.integrator.q) - np.array(HOME_DEG)
    np.testing.assert_allclose(nxt, trajectory, atol=1e-7)  # caught up at once ...
    assert np.all(np.abs(nxt - kept) <= 0.05 + 1e-9)  # ... within max_step of what the arm kept
    assert core.lost_replies == 1 and core.anomalies.counts["lost_reply"] == 1

    # at full speed (the integrator's speed bound is max_step per cycle) the arm stays one
    # step behind until the command slows down, then catches up
    core.accel = _Accel(np.full(6, 100.0), stamp=t + 0.12)
    corr = [correction(codec, r) for r in run_cycles(core, 30, ipoc + 124, t + 0.124, delay=1)]
    kept = corr[-2]
    nxt = correction(codec, core.handle(rob_datagram(ipoc + 244, delay=2), PEER, t + 0.244))
    assert np.all(np.abs(nxt - kept) <= 0.05 + 1e-9) and core.catch_up >= 1
    core.hold_request = "test"  # brake to rest
    corr = [correction(codec, r) for r in run_cycles(core, 100, ipoc + 248, t + 0.248, delay=2)]
    assert np.all(np.abs(np.diff(corr, axis=0)) <= 0.05 + 1e-9)
    trajectory = np.rad2deg(core.integrator.q) - np.array(HOME_DEG)
    np.testing.assert_allclose(corr[-1], trajectory, atol=1e-7)


def test_relative_mode_recovers_a_lost_increment():
    core, codec = make_core(correction_mode="relative")
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.full(6, 0.5), stamp=t)
    applied = sum(correction(codec, r) for r in run_cycles(core, 40, ipoc, t)[:-1])  # last one lost
    for k, delay in enumerate([1, 1, 1, 1]):
        applied = applied + correction(codec, core.handle(rob_datagram(ipoc + 160 + 4 * k, delay=delay),
                                                          PEER, t + 0.16 + 0.004 * k))
    commanded = np.rad2deg(core.integrator.q) - np.array(HOME_DEG)
    np.testing.assert_allclose(applied, commanded, atol=1e-7)


def test_datagrams_lost_on_the_way_advance_the_trajectory_by_their_cycles():
    """Two robot cycles between two datagrams (one never arrived): the commanded trajectory
    advances by both, as the robot's time did."""
    a, b = make_core(), make_core()
    for core, _ in (a, b):
        ipoc, t = calibrate(core)
        core.accel = _Accel(np.full(6, 0.5), stamp=t)
        run_cycles(core, 20, ipoc, t)
    run_cycles(a[0], 2, ipoc + 80, t + 0.08)
    b[0].handle(rob_datagram(ipoc + 84, delay=1), PEER, t + 0.084)  # ipoc + 80 was lost
    np.testing.assert_allclose(a[0].integrator.q, b[0].integrator.q, atol=1e-12)


def test_the_robot_cycle_is_measured_not_assumed():
    """A 5 ms robot (IPOC + 5 per datagram) with the runner configured for 4 ms: the runner
    integrates 5 ms per cycle, so a constant acceleration gives a t^2 / 2 of robot time."""
    core, codec = make_core()
    for k in range(CAL + 1):
        core.handle(rob_datagram(5 * k), PEER, 0.005 * k)
    assert core.clock.calibrated and core.clock.source == "IPOC (ms)"
    assert core.clock.cycle == pytest.approx(0.005) and core.integrator.cycle == pytest.approx(0.005)
    t0 = core.snapshot.t
    core.accel = _Accel(np.full(6, 0.2), stamp=t0)
    n = 40
    for k in range(1, n + 1):
        reply = core.handle(rob_datagram(5 * (CAL + k)), PEER, t0 + 0.005 * k)
    T = n * 0.005
    assert core.snapshot.t - t0 == pytest.approx(T)
    np.testing.assert_allclose(np.deg2rad(correction(codec, reply)), 0.5 * 0.2 * T ** 2, rtol=1e-6)


def test_releases_follow_the_robot_time_grid_and_count_overruns():
    core, _ = make_core()
    assert core.control_period == 0.1 and core.vision_period == 0.1
    ipoc, t = calibrate(core)
    got = {"vision": [], "control": []}
    for k in range(200):  # 0.8 s; the workers take every item at once
        core.handle(rob_datagram(ipoc + 4 * k), PEER, t + 0.004 * k)
        core.dispatch()
        for name, trig in (("vision", core.vision_trigger), ("control", core.control_trigger)):
            snap = trig.take(0.0)
            if snap is not None:
                got[name].append(snap.t)
                trig.done()
    tv, tc = np.array(got["vision"]), np.array(got["control"])
    np.testing.assert_allclose(np.diff(tv), 0.1, atol=1e-9)
    np.testing.assert_allclose(np.diff(tc), 0.1, atol=1e-9)
    np.testing.assert_allclose(tc - tv[: len(tc)], 0.004, atol=1e-9)  # control one cycle after vision
    assert core.control_trigger.overruns == 0
    # a worker that does not take its item: every later tick is skipped and counted
    for k in range(200, 260):
        core.handle(rob_datagram(ipoc + 4 * k), PEER, t + 0.004 * k)
        core.dispatch()
    t_end = core.snapshot.t
    for trig, last in ((core.vision_trigger, tv[-1]), (core.control_trigger, tc[-1])):
        ticks = int(np.floor((t_end - last) / 0.1 + 1e-9))  # grid points after the last taken
        assert ticks >= 2 and trig.overruns == ticks - 1


def test_reports_of_the_core_stay_in_robot_time_whatever_the_pc_clock():
    """The same datagrams handled at irregular PC times (a loaded machine) give the same
    corrections: nothing in the server depends on when the PC got to read them."""
    out = []
    rng = np.random.default_rng(0)
    for jitter in (0.0, 1.0):
        core, codec = make_core()
        now = 0.0
        replies = []
        for k in range(CAL + 101):
            now += 0.004 + jitter * rng.exponential(0.004)
            if k == CAL + 1:
                core.accel = _Accel(np.array([0.3, -0.2, 0.1, 0.05, -0.4, 0.25]), stamp=core.snapshot.t)
            replies.append(core.handle(rob_datagram(4 * k), PEER, now))
        out.append([correction(codec, r) for r in replies])
    np.testing.assert_array_equal(out[0], out[1])


def test_relative_mode_stops_cleanly_too():
    core, codec = make_core(correction_mode="relative", stop_cycles=3)
    ipoc, t = calibrate(core)
    core.accel = _Accel(np.array([0.3, -0.2, 0.1, 0.05, -0.4, 0.25]), stamp=t)
    run_cycles(core, 30, ipoc, t)
    core.request_stop("test")
    k = 0
    while not core.finished and k < 500:
        core.handle(rob_datagram(ipoc + 120 + 4 * k), PEER, t + 0.12 + 0.004 * k)
        k += 1
    assert core.finished and core.stop_sent == 3
