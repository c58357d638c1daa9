"""The runner and the emulator over UDP on loopback (bounded runs that stop by themselves).

The runner integrates, releases its threads and ages its commands in the robot's time (the
emulator's IPOC), so these verdicts hold on a busy machine; the two that measure wall-clock
latency are marked ``realtime``.
"""

import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from _rsi_support import HOME, ROS_STYLE, free_udp_port
from smcvs.rsi import (RsiEmulator, RunnerOptions, ServoRunner, ServoSetup, default_config_path,
                       load_config, parse_config)
from smcvs.rsi.testing import JointPDTestController

OFFSET = np.deg2rad([8.0, -5.0, 6.0, 10.0, -7.0, 12.0])


def run_pair(setup, options=None, config=None, runner_hook=None, **emu):
    cfg = config or load_config(default_config_path())
    runner = ServoRunner(cfg, setup, options or RunnerOptions(duration=3.5), bind=("127.0.0.1", 0))
    emulator = RsiEmulator(cfg, target=runner.address, record=True,
                           max_cycles=emu.pop("max_cycles", 1500), timeout=emu.pop("timeout", 1000), **emu)
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("r", runner.run(handle_signals=False)))
    th.start()
    if runner_hook:
        threading.Thread(target=runner_hook, args=(runner,), daemon=True).start()
    report = emulator.run()
    th.join(10)
    assert not th.is_alive()
    return out["r"], report


def test_closed_loop_joint_pd_converges_over_udp():
    goal = HOME + OFFSET
    rr, er = run_pair(ServoSetup(JointPDTestController(goal), control_period=0.1))
    assert rr.started and rr.ok and er.stopped_by_sensor and not er.broken
    np.testing.assert_allclose(np.deg2rad(er.q_deg), goal, atol=np.deg2rad(0.05))
    assert rr.cycles >= 800 and rr.control_steps >= 30 and rr.robot_cycle_ms == 4.0
    assert er.invalid.get("non_finite", 0) == 0 and er.invalid.get("out_of_range", 0) == 0
    assert rr.latency["count"] == rr.cycles
    # the emulator's arm followed a smooth path: no step beyond the correction bound, even
    # across the cycles whose reply came too late (caught up from what the arm kept)
    q = np.array(er.trajectory["setpoint"])
    assert np.max(np.abs(np.diff(q, axis=0))) <= np.deg2rad(0.1) + 1e-6


@pytest.mark.realtime
def test_reply_latency_on_loopback():
    rr, er = run_pair(ServoSetup(JointPDTestController(HOME + OFFSET), control_period=0.1),
                      RunnerOptions(duration=2.0))
    lat = rr.latency
    assert lat["median_ms"] < 1.0 and lat["late"] < 0.01 * rr.cycles, lat
    assert er.faulty < 0.01 * er.cycles + 1 and rr.control_overruns == 0


class Stalling(JointPDTestController):
    """Stops producing values after t_stall (blocks, like a hung vision/control computation)."""

    def __init__(self, goal, t_stall, mode):
        super().__init__(goal)
        self.t_stall, self.mode = t_stall, mode
        self.release = threading.Event()

    def step(self, q, qd, t, measurement=None):
        if t > self.t_stall:
            if self.mode == "block":
                self.release.wait(3.0)
            elif self.mode == "nan":
                return np.full(6, np.nan)
            else:
                raise RuntimeError("lost track of the target")
        return super().step(q, qd, t, measurement)


@pytest.mark.parametrize("mode, reason", [("block", "control stale"),
                                          ("nan", "controller returned a non-finite"),
                                          ("raise", "controller error")])
def test_stale_or_broken_control_holds_the_last_position(mode, reason):
    ctrl = Stalling(HOME + 3 * OFFSET, t_stall=0.6, mode=mode)
    rr, er = run_pair(ServoSetup(ctrl, control_period=0.1), RunnerOptions(duration=2.0))
    ctrl.release.set()
    assert any(r.startswith(reason) for _, r in rr.holds), rr.holds
    sp = np.array(er.trajectory["setpoint"])
    t = np.array(er.trajectory["t"])
    moving = np.max(np.abs(np.diff(sp[(t > 0.3) & (t < 0.6)], axis=0)))
    assert moving > 1e-4  # it was moving before the stall
    tail = sp[t > 1.5]
    assert np.all(tail == tail[0])  # ...and holds still after braking
    assert er.invalid.get("non_finite", 0) == 0 and not er.broken


def test_vision_thread_feeds_the_controller_and_stale_vision_holds():
    seen = []

    class UsesVision(JointPDTestController):
        def step(self, q, qd, t, measurement=None):
            seen.append(measurement)
            return super().step(q, qd, t)

    def camera(q, t):  # a pose source that loses the target after 1 s
        return None if t > 1.0 else {"t": t, "q": q}

    setup = ServoSetup(UsesVision(HOME + OFFSET), pose_source=camera, control_period=0.05,
                       vision_period=0.05)
    rr, _ = run_pair(setup, RunnerOptions(duration=2.0))
    assert rr.vision_samples >= 10 and any(isinstance(m, dict) for m in seen)
    assert any(r == "vision stale" for _, r in rr.holds)


def test_stop_request_brakes_and_ends_rsi_cleanly():
    def stop_soon(runner):
        time.sleep(1.0)
        runner.request_stop("operator")

    rr, er = run_pair(ServoSetup(JointPDTestController(HOME + 3 * OFFSET)), RunnerOptions(duration=10.0),
                      runner_hook=stop_soon)
    assert rr.stop_reason == "operator" and er.stopped_by_sensor
    sp = np.array(er.trajectory["setpoint"])
    steps = np.max(np.abs(np.diff(sp, axis=0)), axis=1)
    assert steps.max() > 1e-3 and steps[-1] < 1e-4  # it moved, and was at rest when Stop came


@pytest.mark.realtime
def test_independent_controller_side_reading_the_same_config(tmp_path):
    """A minimal controller side written only with ElementTree and sockets (no smcvs codec),
    in the format of KUKA's RSI and of ROS-Industrial's kuka_rsi_hw_interface."""
    port = free_udp_port()
    path = tmp_path / "ros_rsi_ethernet.xml"
    path.write_bytes(ROS_STYLE.replace(b"<PORT>49152</PORT>", b"<PORT>%d</PORT>" % port))
    cfg_root = ET.parse(path).getroot()
    ip = cfg_root.find("CONFIG/IP_NUMBER").text
    sentype = cfg_root.find("CONFIG/SENTYPE").text
    recv_tags = [e.get("TAG") for e in cfg_root.iter("ELEMENT") if e.get("TAG").startswith("AK.")]
    assert recv_tags == [f"AK.A{i}" for i in range(1, 7)]

    goal = HOME + OFFSET
    runner = ServoRunner(load_config(path), ServoSetup(JointPDTestController(goal)),
                         RunnerOptions(duration=2.5))
    th = threading.Thread(target=runner.run, kwargs={"handle_signals": False})
    th.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.004)
    start = np.rad2deg(HOME)
    pos = start.copy()
    ipoc, answered, late = 7_000_000, 0, 0
    t_end = time.monotonic() + 4.0
    while time.monotonic() < t_end and th.is_alive():
        ipoc += 4
        ax = " ".join(f'A{i + 1}="{v:.4f}"' for i, v in enumerate(pos))
        st = " ".join(f'A{i + 1}="{v:.4f}"' for i, v in enumerate(start))
        msg = (f'<Rob Type="KUKA"><RIst X="0" Y="0" Z="0" A="0" B="0" C="0"/>'
               f'<RSol X="0" Y="0" Z="0" A="0" B="0" C="0"/><AIPos {ax}/><ASPos {st}/>'
               f'<Delay D="0"/><IPOC>{ipoc}</IPOC></Rob>')
        t0 = time.monotonic()
        sock.sendto(msg.encode(), (ip, port))
        root = None
        while root is None and time.monotonic() - t0 < 0.004:
            try:
                data, _ = sock.recvfrom(2048)
            except socket.timeout:
                break
            reply = ET.fromstring(data)
            assert reply.tag == "Sen" and reply.get("Type") == sentype
            if int(reply.find("IPOC").text) == ipoc:
                root = reply
            else:  # the answer to an earlier cycle: late, ignored as the controller does
                assert int(reply.find("IPOC").text) < ipoc
                late += 1
        if root is None:
            continue
        ak = root.find("AK")
        corr = np.array([float(ak.get(f"A{i}")) for i in range(1, 7)])
        pos = start + corr  # RSI_ON(#ABSOLUTE): offsets from the start position
        answered += 1
        time.sleep(max(0.0, 0.004 - (time.monotonic() - t0)))
    th.join(5)
    assert answered > 300 and late < 0.05 * answered
    np.testing.assert_allclose(np.deg2rad(pos), goal, atol=np.deg2rad(0.3))


def test_junk_does_not_keep_a_dead_session_alive(caplog):
    """After the robot stops, junk every 10 ms (and valid-looking datagrams from another
    sender) must not keep the session alive; the log says what came."""
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stop = threading.Event()

    def spam(runner):
        from _rsi_support import rob_datagram
        while not runner.core.started.is_set() and not stop.is_set():
            time.sleep(0.01)
        k = 0
        while not stop.is_set():
            k += 1
            payload = rob_datagram(10**9 + 4 * k) if k % 5 == 0 else b"junk"
            junk.sendto(payload, runner.address)
            time.sleep(0.01)

    caplog.set_level(logging.WARNING, logger="smcvs.rsi")
    t0 = time.monotonic()
    try:
        rr, er = run_pair(ServoSetup(JointPDTestController(HOME + OFFSET)),
                          RunnerOptions(idle_timeout=0.5), runner_hook=spam, max_cycles=200)
        waited = time.monotonic() - t0
    finally:
        stop.set()
        junk.close()
    assert er.stop_reason == "max_cycles reached"  # the robot stopped sending
    assert rr.stop_reason == "robot stopped sending valid datagrams" and not rr.ok
    assert rr.anomalies["not_xml"] >= 20 and rr.anomalies["foreign_sender"] >= 5
    msg = [r.getMessage() for r in caplog.records if "no valid robot datagram" in r.getMessage()]
    assert msg and "invalid datagrams received meanwhile" in msg[0], msg
    assert waited < 30


def test_a_robot_that_never_comes_ends_the_wait_even_with_junk():
    runner = ServoRunner(load_config(default_config_path()), ServoSetup(JointPDTestController(HOME)),
                         RunnerOptions(wait_timeout=0.5), bind=("127.0.0.1", 0))
    stop = threading.Event()

    def spam():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set():
                s.sendto(b"<Rob Type='ImFree'/>", runner.address)
                time.sleep(0.01)

    th = threading.Thread(target=spam, daemon=True)
    th.start()
    try:
        rr = runner.run(handle_signals=False)
    finally:
        stop.set()
    assert not rr.started and rr.stop_reason == "no robot datagram within wait_timeout"
    assert rr.anomalies["wrong_type"] >= 10


def run_cli(*args, timeout=30):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "smcvs.cli.servo", *args], capture_output=True,
                          text=True, timeout=timeout, env=env)


def test_cli_servo_and_emulator_end_to_end_with_ctrl_c(tmp_path):
    port = str(free_udp_port())
    cfg = str(default_config_path())
    servo = subprocess.Popen([sys.executable, "-m", "smcvs.cli.servo", "servo", "--rsi-config", cfg,
                              "--controller", "test-joint-pd", "--goal-deg", "5", "-85", "85", "5", "85", "5",
                              "--port", port, "--duration", "20", "--wait", "20",
                              "--stats-json", str(tmp_path / "servo.json"), "--log-level", "WARNING"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    emu = subprocess.Popen([sys.executable, "-m", "smcvs.cli.servo", "rsi-emulator", "--rsi-config", cfg,
                            "--port", port, "--max-cycles", "5000", "--log-level", "WARNING",
                            "--stats-json", str(tmp_path / "emu.json")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.5)
    servo.send_signal(signal.SIGINT)  # Ctrl-C: brake, Stop = 1, exit
    out, err = servo.communicate(timeout=30)
    emu_out, emu_err = emu.communicate(timeout=30)
    assert servo.returncode == 0, err
    assert emu.returncode == 0, emu_err
    assert "stop: interrupted" in out and "reply latency: median" in out
    assert "stopped by the sensor" in emu_out
    assert (tmp_path / "servo.json").exists() and (tmp_path / "emu.json").exists()


@pytest.mark.parametrize("args, needle", [
    (["servo", "--rsi-config", "/nonexistent.xml", "--controller", "test-joint-pd"], "rsi_config"),
    (["servo", "--rsi-config", str(default_config_path()), "--controller", "test-joint-pd"], "goal-deg"),
    (["servo", "--rsi-config", str(default_config_path()), "--controller", "test-joint-sweep",
      "--max-step-deg", "-1"], "max_step_deg"),
    (["servo", "--rsi-config", str(default_config_path()), "--controller", "test-joint-sweep",
      "--cycle-ms", "0"], "cycle-ms"),
    (["servo", "--rsi-config", str(default_config_path()), "--controller", "test-joint-sweep",
      "--bind", "not-an-ip"], "bind"),
    (["servo", "--rsi-config", str(default_config_path()), "--scenario", "experiment-positioning",
      "--controller", "smc-acc-pinv", "--config", "/nonexistent.toml"], "--config"),
    (["servo", "--rsi-config", str(default_config_path()), "--controller", "test-joint-sweep",
      "--config", str(Path(__file__).parent.parent / "pyproject.toml")], "config"),
    (["rsi-emulator", "--rsi-config", str(default_config_path()), "--q0-deg", "0", "0", "0", "0", "500", "0"], "q0"),
    (["rsi-emulator", "--rsi-config", str(default_config_path()), "--timeout", "0"], "timeout"),
])
def test_cli_bad_input_exits_2_naming_the_parameter(args, needle):
    res = run_cli(*args)
    assert res.returncode == 2, res.stderr
    assert needle in res.stderr and "Traceback" not in res.stderr


def test_cli_paper_controller_needs_the_scenario_hook():
    import smcvs.scenarios as sc
    if hasattr(sc, "build_rsi_setup"):
        pytest.skip("the scenario hook exists: covered by test_rsi_closed_loop_smc")
    res = run_cli("servo", "--rsi-config", str(default_config_path()), "--scenario", "paper-positioning",
                  "--controller", "smc-acc-pinv")
    assert res.returncode == 2 and "build_rsi_setup" in res.stderr


def test_runner_refuses_configs_it_cannot_drive():
    from smcvs.errors import ParameterError
    setup = ServoSetup(JointPDTestController(HOME))
    no_axes = ROS_STYLE.replace(b"AK.", b"RKorr.").replace(b"RKorr.A1", b"RKorr.X").replace(
        b"RKorr.A2", b"RKorr.Y").replace(b"RKorr.A3", b"RKorr.Z").replace(b"RKorr.A4", b"RKorr.A").replace(
        b"RKorr.A5", b"RKorr.B").replace(b"RKorr.A6", b"RKorr.C")
    partial = ROS_STYLE.replace(b'<ELEMENT TAG="DEF_AIPos" TYPE="DOUBLE" INDX="INTERNAL" />',
                                b'<ELEMENT TAG="AIPos.A1" TYPE="DOUBLE" INDX="9" />')
    for bad in (no_axes, partial, ROS_STYLE.replace(b"DEF_AIPos", b"DEF_EIPos"),
                ROS_STYLE.replace(b"<ONLYSEND>FALSE", b"<ONLYSEND>TRUE")):
        with pytest.raises(ParameterError):
            ServoRunner(parse_config(bad), setup, bind=("127.0.0.1", 0))


def test_an_ipoc_that_counts_cycles_is_timed_by_the_arrivals():
    """A robot side whose IPOC grows by 1 per 4 ms cycle: the runner does not take that for a
    1 ms cycle; it times the robot by the arrivals (and says so in the report)."""
    rr, er = run_pair(ServoSetup(JointPDTestController(HOME + OFFSET), control_period=0.1),
                      RunnerOptions(duration=1.0), ipoc_step=1, max_cycles=600)
    assert rr.started and rr.robot_clock == "arrival times"
    assert rr.robot_cycle_ms >= 3.9 and rr.control_steps >= 3
