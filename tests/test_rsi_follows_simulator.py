"""Over RSI the positioning run follows the simulator in time (issue 13, must-hold).

The default command ``smcvs servo --scenario positioning --controller smc-acc-pinv`` (its
default period, 20 ms) drives ``smcvs rsi-emulator`` with a 4 ms and with a 5 ms cycle, the
axis positions echoed rounded to 0.01 deg (``--precision 2``); the servo is not told the
robot's cycle (it keeps ``--cycle-ms 4``: the robot clock measures it). The joint distance of
the emulated arm to the goal at 5, 10 and 20 s must be within 10 % of the initial distance of
the simulator's: ``smcvs.sim.loop.simulate`` of the same scenario and law at the same period,
from rest as the servo starts.

Why the verdict does not depend on the machine's load: everything the runner integrates is in
the robot's time, read from the IPOC (the emulator's IPOC counts its cycles in ms, and its arm
moves one cycle per datagram even when it runs slower than the wall clock); the control and
vision steps are released on that time grid and integrate the time that really passed; a reply
that misses its cycle is caught up from what the arm kept. What load changes (late replies,
the command's latency of a cycle or two, an overrun) moves the distances by a fraction of a
degree, against a tolerance of 4.3 deg. Both links run at once (about 21 s of robot time each).
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from _rsi_support import free_udp_port
from smcvs.rsi import default_config_path
from smcvs.scenarios import build_run, get_scenario, scenario_from_dict
from smcvs.scenarios.paper import refine_q0
from smcvs.scenarios.servo import SERVO_TS, build_rsi_setup
from smcvs.sim.loop import simulate

CHECK_T = (5.0, 10.0, 20.0)
DURATION = 20.5
TOLERANCE = 0.10  # of the simulator's initial joint distance to the goal


def simulator_distances(ts):
    """The simulator's joint distance to the goal (deg) at t = 0 and CHECK_T, and the goal."""
    sc = scenario_from_dict(get_scenario("positioning"), {"ts": ts, "duration": DURATION})
    run = build_run(sc, "smc-acc-pinv")
    run.plant.qd[:] = 0.0  # from rest, as on the robot (Sec. 9.1 vii starts on the surface)
    sim = simulate(run.controller, run.oracle, run.plant, ts, DURATION)
    assert sim.status == "ok"
    goal = refine_q0(run.oracle, sim.q[-1])  # Newton on e(q) = 0 from where the run ended
    assert np.linalg.norm(run.oracle.evaluate(goal, np.zeros(6), np.zeros(6), 0.0).e) < 1e-10
    dist = np.rad2deg(np.linalg.norm(sim.q - goal, axis=1))
    return [float(np.interp(t, sim.t, dist)) for t in (0.0, *CHECK_T)], goal


def start_link(tmp_path, cycle_ms, q0_deg):
    cfg = str(default_config_path())
    port = str(free_udp_port())
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    servo = subprocess.Popen(
        [sys.executable, "-m", "smcvs.cli", "servo", "--rsi-config", cfg, "--scenario", "positioning",
         "--controller", "smc-acc-pinv", "--port", port, "--duration", str(DURATION), "--wait", "60",
         "--stats-json", str(tmp_path / f"servo{cycle_ms}.json"), "--log-level", "WARNING"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    first = servo.stdout.readline()  # "listening on ...": the runner's robot time starts with
    assert "listening on" in first, first  # the emulator's first datagram, as its trajectory
    emulator = subprocess.Popen(
        [sys.executable, "-m", "smcvs.cli", "rsi-emulator", "--rsi-config", cfg, "--port", port,
         "--cycle-ms", str(cycle_ms), "--precision", "2", "--q0-deg", *[f"{v:.6f}" for v in q0_deg],
         "--timeout", "1000000", "--max-cycles", str(int(DURATION * 1000 / cycle_ms) + 2000),
         "--record", "--stats-json", str(tmp_path / f"emu{cycle_ms}.json"), "--log-level", "ERROR"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    return servo, emulator


def test_positioning_over_rsi_follows_the_simulator_in_time(tmp_path):
    setup = build_rsi_setup("positioning", "smc-acc-pinv")
    assert setup.control_period == SERVO_TS["positioning"] == 0.02
    q0_deg = np.rad2deg(setup.q_start)
    links = {}
    for cycle_ms in (4, 5):
        links[cycle_ms] = start_link(tmp_path, cycle_ms, q0_deg)
    sim, goal = simulator_distances(SERVO_TS["positioning"])  # while the links run
    rows = []
    for cycle_ms, (servo, emulator) in links.items():
        out, err = servo.communicate(timeout=300)
        emu_out, emu_err = emulator.communicate(timeout=60)
        assert servo.returncode == 0, (out, err[-3000:])
        assert "stopped by the sensor" in emu_out, (emu_out, emu_err[-3000:])
        rep = json.loads((tmp_path / f"servo{cycle_ms}.json").read_text())
        assert rep["ok"] and rep["robot_clock"] == "IPOC (ms)"
        assert rep["robot_cycle_ms"] == pytest.approx(cycle_ms)  # measured, not configured (4)
        assert rep["control_period"]["median_ms"] == pytest.approx(20.0)
        for key in ("control_overruns", "vision_overruns", "lost_replies", "hold_counts"):
            assert key in rep  # printed at the end of the run too:
        assert "overruns: control" in out and "stale control" in out and "late replies" in out
        traj = json.loads((tmp_path / f"emu{cycle_ms}.json").read_text())["trajectory"]
        t, q = np.array(traj["t"]), np.array(traj["q"])
        assert np.allclose(np.round(rep["q_measured_deg"], 2), rep["q_measured_deg"], atol=1e-9)
        dist = np.rad2deg(np.linalg.norm(q - goal, axis=1))
        got = [float(np.interp(x, t, dist)) for x in (0.0, *CHECK_T)]
        rows.append((cycle_ms, got, rep))
    report = "\n".join(f"{c} ms: distance to the goal (deg) at 0/5/10/20 s "
                       f"{' '.join(f'{v:.3f}' for v in got)}; simulator "
                       f"{' '.join(f'{v:.3f}' for v in sim)}; overruns {r['control_overruns']}, "
                       f"lost replies {r['lost_replies']}, holds {r['hold_counts']}"
                       for c, got, r in rows)
    print(report)
    for cycle_ms, got, _ in rows:
        assert abs(got[0] - sim[0]) < 0.01, report  # the same start
        for k, t_check in enumerate(CHECK_T, start=1):
            assert abs(got[k] - sim[k]) <= TOLERANCE * sim[0], (cycle_ms, t_check, report)
