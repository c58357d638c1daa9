"""`smcvs servo` with the paper's SMC: the production setup over UDP against the emulator."""

import json
import threading

import numpy as np
import pytest

from _rsi_support import free_udp_port
from smcvs.errors import ParameterError
from smcvs.rsi import (RsiEmulator, RunnerOptions, SafetyLimits, ServoRunner, default_config_path,
                       load_config)
from smcvs.scenarios import build_rsi_setup, build_run, get_scenario, scenario_from_dict
from smcvs.scenarios import servo
from smcvs.scenarios.servo import SERVO_TS, PBVSServoController
from smcvs.sim.loop import simulate
from smcvs.spatial import inv, pose_to_matrix

DURATION = 6.0
OVERRIDES = {"ts": 0.1, "duration": DURATION, "Ka": 1.0, "u_plus_pinv": 0.2}


def test_setup_rejects_laws_the_runner_cannot_integrate():
    with pytest.raises(ParameterError, match="controller"):
        build_rsi_setup("positioning", "continuous-vel")
    with pytest.raises(ParameterError, match="scenario"):
        build_rsi_setup("juggling", "smc-acc-pinv")


def test_controller_step_matches_the_simulators_first_command():
    # the same law, fed by the simulated camera at q(0) with q' = 0 -> same first command as
    # the simulator's (whose e' is exact: zero at rest, as the runner's backward Euler gives)
    setup = build_rsi_setup("positioning", "smc-acc-pinv", overrides=OVERRIDES)
    q0 = setup.q_start
    cMo = setup.pose_source.measure(q0, 0.0)
    u = setup.controller.step(q0, np.zeros(6), 0.0, cMo)
    sc = scenario_from_dict(get_scenario("positioning"), OVERRIDES)
    run = build_run(sc, "smc-acc-pinv")
    st = run.oracle.evaluate(q0, np.zeros(6), np.zeros(6), 0.0, second_order=False)
    from smcvs.control import Measurement
    ref = run.controller.command(Measurement(e=st.e, J=st.J, e_dot=np.zeros(6)))
    assert np.allclose(u, ref, atol=1e-9)


def test_smc_positioning_over_rsi_with_the_production_setup():
    setup = build_rsi_setup("positioning", "smc-acc-pinv", overrides=OVERRIDES)
    cfg = load_config(default_config_path())
    runner = ServoRunner(cfg, setup, RunnerOptions(duration=DURATION,
                                                   limits=SafetyLimits.kr6r900(max_step_deg=0.2)),
                         bind=("127.0.0.1", 0))
    emulator = RsiEmulator(cfg, target=runner.address, q0=setup.q_start, max_cycles=2500,
                           timeout=1000)
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("r", runner.run(handle_signals=False)))
    th.start()
    er = emulator.run()
    th.join(10)
    rr = out["r"]
    assert rr.started and not er.broken
    e_end = np.array(rr.task_error)
    # the simulator on the same task and gains, from rest (as the runner starts)
    sc = scenario_from_dict(get_scenario("positioning"), OVERRIDES)
    run = build_run(sc, "smc-acc-pinv")
    run.plant.qd[:] = 0.0
    sim = simulate(run.controller, run.oracle, run.plant, sc.ts, DURATION)
    e0 = np.linalg.norm(sim.e[0])
    assert np.linalg.norm(e_end) < 0.6 * e0          # it servoes toward the goal
    assert abs(np.linalg.norm(e_end) - np.linalg.norm(sim.e[-1])) < 0.25 * e0


# ---------------------------------------------------------------------------- one period source
def test_build_rsi_setup_takes_every_period_from_ts():
    for law in ("smc-acc-pinv", "smc-jerk-pinv"):
        setup = build_rsi_setup("positioning", law, ts=0.1)
        ctrl = setup.controller
        assert setup.control_period == setup.vision_period == ctrl.ts == 0.1
        assert ctrl.deriv.d1.ts == ctrl.deriv.d2.ts == 0.1
    default = build_rsi_setup("tracking", "smc-acc-pinv")
    assert default.control_period == default.vision_period == default.controller.ts == SERVO_TS["tracking"]
    assert build_rsi_setup("positioning", "smc-acc-pinv", overrides={"ts": 0.05}).controller.ts == 0.05
    split = servo.build_rsi_setup("positioning", "smc-acc-pinv", ts=0.1, vision_period=0.2)
    assert split.control_period == 0.1 and split.vision_period == 0.2
    import smcvs.scenarios
    top = smcvs.scenarios.build_rsi_setup("positioning", "smc-acc-pinv", ts=0.1, vision_period=0.2)
    assert top.control_period == top.controller.ts == 0.1 and top.vision_period == 0.2
    with pytest.raises(ParameterError, match="ts"):
        build_rsi_setup("positioning", "smc-acc-pinv", ts=0.0)


class _StubJerkLaw:
    """A jerk 'law' that returns k * ones at its k-th call and records what it was given."""

    order = "jerk"

    def __init__(self):
        self.calls = []

    def command(self, m):
        self.calls.append(m)
        return np.full(6, float(len(self.calls)))


def _cmo_for(csMo, translation):
    """cMo whose PBVS error is [translation, 0] (C*_M_C a pure translation)."""
    csMc = np.eye(4)
    csMc[:3, 3] = translation
    return inv(csMc) @ csMo


def test_controller_integrates_and_differentiates_the_time_that_passed():
    """Steps 0.1 s apart, then one 0.2 s later (an overrun): the jerk is integrated over the
    elapsed time, not Ts; e' is the error's difference over the time between the samples."""
    sc = scenario_from_dict(get_scenario("positioning"), {})
    run = build_run(sc, "smc-jerk-pinv")
    law = _StubJerkLaw()
    csMo = pose_to_matrix(sc.csMo)
    ctrl = PBVSServoController(law, run.oracle.task, csMo, ts=0.1, pole=0.0)
    q = run.q0
    v = np.array([0.02, -0.01, 0.03])  # m/s: e(t) = [v t, 0]
    out = [ctrl.step(q, np.zeros(6), t, _cmo_for(csMo, v * t)) for t in (0.0, 0.1, 0.3)]
    np.testing.assert_allclose(out[0], 0.0)
    np.testing.assert_allclose(out[1], 0.1 * 1.0)  # qdd = 0 + 0.1 u_1
    np.testing.assert_allclose(out[2], 0.1 * 1.0 + 0.2 * 2.0)  # + 0.2 u_2 (not 0.1 u_2)
    np.testing.assert_allclose(law.calls[2].e_dot[:3], v, atol=1e-12)  # (e_3 - e_2) / 0.2
    # a vision sample seen again does not update the derivatives
    again = ctrl.step(q, np.zeros(6), 0.4, _cmo_for(csMo, v * 0.3), t_measurement=0.3)
    np.testing.assert_allclose(law.calls[3].e_dot[:3], v, atol=1e-12)
    np.testing.assert_allclose(again, out[2] + 0.1 * 3.0)
    with pytest.raises(ParameterError, match="t"):
        ctrl.step(q, np.zeros(6), 0.4, _cmo_for(csMo, v * 0.4))  # time did not advance


def test_measured_joint_acceleration_uses_the_elapsed_time():
    setup = build_rsi_setup("positioning", "continuous-acc", ts=0.1)
    ctrl, q0 = setup.controller, setup.q_start
    seen = []
    law = ctrl.controller
    orig = law.command
    law.command = lambda m: seen.append(m) or orig(m)
    cMo = setup.pose_source.measure(q0, 0.0)
    ctrl.step(q0, np.zeros(6), 0.0, cMo)
    ctrl.step(q0, np.full(6, 0.03), 0.3, cMo, t_measurement=0.2)
    np.testing.assert_allclose(seen[1].q_ddot, 0.03 / 0.3)
    assert seen[1].Jdot_qdot is not None  # continuous-acc needs J_s' q' (eq. 46); the SMC does not


def _wait_bound(port, timeout=60.0):
    """Until something listens on the UDP port (binding it fails)."""
    import socket
    import time
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return
        time.sleep(0.02)
    raise AssertionError(f"nothing listens on {port}")


def _servo_and_emulator(tmp_path, capsys, *servo_args, cycles=5000):
    """`smcvs servo ...` (the CLI's own entry point, in a thread) against the emulator."""
    from smcvs.cli import main
    port = free_udp_port()
    q0 = build_rsi_setup("positioning", "smc-acc-pinv").q_start
    out = {}
    argv = ["servo", "--rsi-config", str(default_config_path()), "--scenario", "positioning",
            "--port", str(port), "--wait", "60", "--stats-json", str(tmp_path / "servo.json"),
            "--log-level", "WARNING", *servo_args]
    th = threading.Thread(target=lambda: out.setdefault("code", main(argv)))
    th.start()
    _wait_bound(port)
    cfg = load_config(default_config_path())
    RsiEmulator(cfg, target=("127.0.0.1", port), q0=q0, max_cycles=cycles, timeout=10**6).run()
    th.join(60)
    assert not th.is_alive()
    captured = capsys.readouterr()
    rep = json.loads((tmp_path / "servo.json").read_text())
    return out["code"], captured.out, captured.err, rep


def test_cli_servo_ts_runs_controller_vision_and_derivatives_at_ts(tmp_path, capsys):
    """Issue 13: `smcvs servo --ts 0.1` used to leave the controller at the scenario's 1 ms
    (6,296 vision samples in 6.5 s). Now 2 s of robot time at 0.1 s: about 20 of each."""
    code, out, err, rep = _servo_and_emulator(
        tmp_path, capsys, "--controller", "smc-jerk-pinv", "--ts", "0.1", "--duration", "2.0")
    assert code == 0, (out, err[-3000:])
    assert "Ts = 0.1 s, vision 0.1 s" in out
    assert rep["setup"]["controller_ts"] == rep["setup"]["control_period"] == 0.1
    assert rep["setup"]["vision_period"] == 0.1
    assert rep["control_period"]["median_ms"] == pytest.approx(100.0)
    assert 17 <= rep["vision_samples"] <= 21 and 16 <= rep["control_steps"] <= 20, rep
    assert "overruns: control" in out and "holds:" in out and "late replies:" in out


def test_cli_servo_exits_1_when_the_robot_stops_sending(tmp_path, capsys):
    code, out, err, rep = _servo_and_emulator(
        tmp_path, capsys, "--controller", "smc-acc-pinv", "--idle-timeout", "0.5", cycles=150)
    assert code == 1 and "the run failed: robot stopped sending" in err, (out, err[-2000:])
    assert "stop: robot stopped sending" in out and "Traceback" not in err
    assert rep["ok"] is False and rep["stop_reason"] == "robot stopped sending"


def test_the_experiment_scenarios_keep_the_papers_100_ms():
    """Sec. 11.1: Ts = vision period = 100 ms, Ka = 10, u+ = 0.1, pole 0.4, q(0) of item viii."""
    from smcvs.scenarios.experiment import build_task, get_experiment
    setup = servo.build_rsi_setup("experiment-positioning", "smc-acc-pinv")
    ctrl = setup.controller
    assert setup.control_period == setup.vision_period == ctrl.ts == 0.1
    assert ctrl.pole == 0.4 and ctrl.controller.u_plus == 0.1
    np.testing.assert_allclose(setup.q_start, [2.67, -1.80, 2.14, 0.79, -1.44, -0.97])
    # the first command is the law's at the true error of the twin's task (e' = 0 at rest)
    sc = get_experiment("experiment-positioning")
    task = build_task(sc)
    q0 = setup.q_start
    feat = task.feature(task.cMo(q0, 0.0))
    from smcvs.control import Measurement, make_controller
    law = make_controller("smc-acc-pinv", sc.Ka, sc.Kj1, sc.Kj2, sc.u_plus)
    ref = law.command(Measurement(e=task.error(feat), J=task.pbvs.jacobian(q0, feature=feat),
                                  e_dot=np.zeros(6)))
    np.testing.assert_allclose(ctrl.step(q0, np.zeros(6), 0.0, setup.pose_source.measure(q0, 0.0)),
                               ref, atol=1e-12)
    np.testing.assert_allclose(setup.task_error(q0), task.error(feat), atol=1e-12)
    tracking = servo.build_rsi_setup("experiment-tracking", "smc-acc-pinv", ts=0.02)
    assert tracking.control_period == tracking.controller.ts == 0.02
    assert np.linalg.norm(tracking.task_error(tracking.q_start)) < 1e-9  # starts on the target


class _StubAccLaw:
    order = "acc"

    def __init__(self):
        self.calls = []

    def command(self, m):
        self.calls.append(m)
        return np.zeros(6)


@pytest.mark.parametrize("predict", [True, False])
def test_the_observer_carries_a_sample_seen_again_by_the_joints(predict):
    """Eq. O3 on the real-arm servo: a step that sees the previous sample again gets the
    observer's ``e`` carried on by ``J_s (q - q_k)`` and ``e' = J_s q'`` of its own joints
    (``predict=False``: the sample's estimate unchanged)."""
    sc = scenario_from_dict(get_scenario("positioning"), {})
    run = build_run(sc, "smc-acc-pinv")
    law = _StubAccLaw()
    csMo = pose_to_matrix(sc.csMo)
    ctrl = PBVSServoController(law, run.oracle.task, csMo, ts=0.1, pole=0.0,
                               derivative="observer",
                               derivative_options={"r": 1e-3, "q_e": 1e-6, "predict": predict})
    q0, qd = run.q0, np.array([0.05, -0.03, 0.02, 0.04, -0.02, 0.01])
    cMo = _cmo_for(csMo, np.array([0.02, -0.01, 0.03]))
    ctrl.step(q0, np.zeros(6), 0.0, cMo)
    q1 = q0 + 0.1 * qd
    ctrl.step(q1, qd, 0.1, cMo, t_measurement=0.0)
    first, again = law.calls
    if predict:
        np.testing.assert_allclose(again.e, first.e + again.J @ (q1 - q0), atol=1e-12)
        np.testing.assert_allclose(again.e_dot, again.J @ qd, atol=1e-12)
        assert np.abs(again.e - first.e).max() > 1e-3
    else:
        np.testing.assert_array_equal(again.e, first.e)
