"""The whole chain without hardware (issue 15, item 6): the RSI emulator, the virtual camera
(30 Hz, 2 grey levels of noise, blur 1 px, 0.5 px dot jitter for positioning) rendering the Sec. 11 target as
seen from the emulated arm at each capture, the vision thread (detection, pose), and the servo
with ``smc-acc-pinv`` at the paper's Ts = 100 ms, all in one process on loopback.

The reference is the Sec. 11 twin (``smcvs.sim.multirate``) over the same duration with the
same image noise: exact projections plus 0.5 px of centroid noise (``centroid_noise``, the
pose estimated from them), an ensemble of TWIN_SEEDS draws; its true error. At 0.5 px the
rotation of the 0.17 m square seen frontally at 0.5 m is poorly observed (about 10 mrad per
frame): over 12 draws the twin's error at 15 s is 5-44 mm and 19-62 mrad (from 120 mm /
52 mrad), and the cell's must not exceed the twin's largest (plus a tolerance). Without the
jitter the twin reaches 17 mm / 7 mrad at 20 s and tracks within 4 mm / 1.3 mrad (the paper's
< 5 mm / 2 mrad, Sec. 11.2, needs its whole run: the error's time constant is Ka = 10 s).

* Positioning from the paper's q(0) (Sec. 11.1 viii) for 15 s (not the twin's 60 s, to keep
  the test short): the error at 5, 10 and 15 s after the first command at most the twin's
  largest + TOL of the initial error (120 mm, 52 mrad), and the translation error at 15 s
  below half the initial one.
* Tracking (Sec. 11.1 ix, the target on its 8.5 cm circle) for 12 s, without the jitter (at
  0.5 px the twin's tracking error is noise-bound, 16-30 mm): between 1 s and the first fault
  the error within the twin's largest (exact vision: 4.0 mm, 1.4 mrad) + 3 mm / 3 mrad and
  below the paper's 10 mm / 10 mrad (Sec. 11.2); from 0.5 s after the last fault below that +
  the target's travel while the arm held and restarted from rest (8.5 mm/s x (the held time +
  RESTART)), and coming down again.
* Faults in the tracking run: the target out of view during [5, 6) s of camera time, the
  camera frozen (no frames) during [8, 9) s. The first occluded frame makes the arm hold at
  the runner's next control step: from that frame's capture to the first held control step
  takes at most Ts (the control period) + one RSI cycle (the control uses the vision sample
  of the cycle before, Sec. 11.1 ii) + the frame's latency (0 here) + its processing time
  (measured). A frozen camera holds once the newest pose is max_age (2 vision periods) old.
* Accounting: every frame grabbed is a pose estimated or a rejection counted by reason (none
  in flight once the vision thread is closed); every control tick taken is a control step or
  a held tick counted by reason.

Wall-clock dependent (marked realtime as well as e2e): 60 s on the loaded 2-core machine (the
emulated robot ran at about 0.65x the wall clock there; the cell runs on its time).
"""

import threading
import time

import numpy as np
import pytest

from smcvs.rsi import (RsiEmulator, RunnerOptions, SafetyLimits, ServoRunner,
                       default_config_path, load_config)
from smcvs.scenarios.experiment import build_experiment, build_task, experiment_from_dict, get_experiment
from smcvs.scenarios.servo_camera import build_camera_setup
from smcvs.sim.multirate import simulate_multirate

pytestmark = [pytest.mark.e2e, pytest.mark.realtime]

CYCLE = 0.004
TS = 0.1
POS_T = 15.5  # the checks at 5, 10, 15 s after the first command
POS_CHECK = (5.0, 10.0, 15.0)
TOL_T, TOL_R = 0.10, 0.10  # of the initial error (120 mm, 52 mrad), beyond the twin's range
TRACK_T = 12.0
PAPER_TRACK = 0.010  # m and rad: "below 0.01 m or radians" (Sec. 11.2)
TWIN_TRACK_TOL = 0.003  # m and rad beyond the twin's largest tracking error
RESTART = 1.0  # s of the target's travel while the arm accelerates again after a hold
HIDDEN, FROZEN = (5.0, 6.0), (8.0, 9.0)
JITTER = 0.5
TWIN_SEEDS = 12


def twin_errors(name, duration, seeds=TWIN_SEEDS, **extra):
    """The Sec. 11 twin's true error norms (m, rad), one row per seed: t, |e_T|, |e_R|."""
    out = []
    for seed in range(seeds):
        sc = experiment_from_dict(get_experiment(name), {
            "duration": duration, "vision": "exact", "centroid_noise": JITTER, "seed": seed,
            **extra})
        st = build_experiment(sc, "smc-acc-pinv")
        r = simulate_multirate(st.controller, st.task, st.q0, sc.duration, st.timing,
                               st.vision, filter_pole=sc.filter_pole, qd0=st.qd0)
        assert r.status == "ok"
        e = np.asarray(r.extra["e_true"])
        out.append((np.asarray(r.t), np.linalg.norm(e[:, :3], axis=1),
                    np.linalg.norm(e[:, 3:], axis=1)))
    return out


class RobotTime:
    """The emulated robot's time (its cycles x cycle), as the cell's one clock: the camera
    captures, the target moves and the pose ages on it, whatever the machine's load does to
    the emulator's pace."""

    def __init__(self):
        self.emu = None

    def __call__(self):
        return 0.0 if self.emu is None else self.emu.core.cycles * CYCLE

    def sleep(self, dt):
        end = self() + dt
        while self() < end:
            time.sleep(0.0005)


def run_cell(scenario, duration, jitter=JITTER, **camera):
    """Emulator + virtual camera + servo; returns what the test needs."""
    clock = RobotTime()

    def joints(t):  # the emulated arm at the capture instant
        return q_start if clock.emu is None else clock.emu.core.q

    setup = build_camera_setup(scenario, "smc-acc-pinv", rate=30.0, noise_sigma=2.0,
                               blur_sigma=1.0, jitter_sigma=jitter, joints=joints, start=False,
                               clock=clock, sleep=clock.sleep, **camera)
    q_start = np.array(setup.q_start)
    src = setup.pose_source
    frames_log = []
    process = src.process

    def logged_process(frame):
        out = process(frame)
        frames_log.append((frame.t, out is not None))
        return out

    src.process = logged_process
    cfg = load_config(default_config_path())
    runner = ServoRunner(cfg, setup, RunnerOptions(
        duration=duration, limits=SafetyLimits.kr6r900(max_step_deg=0.1)), bind=("127.0.0.1", 0))
    emulator = RsiEmulator(cfg, target=runner.address, q0=q_start, timeout=1000, record=True,
                           max_cycles=int(duration / CYCLE) + 1500)
    clock.emu = emulator
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("r", runner.run(handle_signals=False)))
    th.start()
    src.start()
    wall = time.monotonic()
    er = emulator.run()
    wall = time.monotonic() - wall
    th.join(15)
    src.close()
    traj = er.trajectory
    # robot time: the IPOC of the runner = the emulator's cycles x cycle, the camera's clock
    return dict(setup=setup, src=src, rr=out["r"], er=er, stats=src.stats(), frames=frames_log,
                t=np.array(traj["t"]), q=np.array(traj["q"]), t0_camera=src.frames.t0,
                wall=wall)


def _accounting(cell):
    s, rr = cell["stats"], cell["rr"]
    assert s["frames_in_flight"] == 0
    assert s["frames_grabbed"] == s["poses_estimated"] + sum(s["poses_rejected"].values())
    assert s["frames_grabbed"] == cell["src"].frames.frames_read == len(cell["frames"])
    assert rr.started and rr.ok and rr.vision_errors == 0, rr.format()
    # every control tick taken: a step or a held tick; skipped ticks are overruns
    ticks = rr.control_steps + sum(rr.control_held.values())
    expected = (cell["t"][-1] - CYCLE) / TS
    assert abs(ticks + rr.control_overruns - expected) <= 3, (ticks, rr.control_overruns, expected)


def test_the_emulated_cell_positions_tracks_and_holds():
    # ---- positioning from the paper's q(0), against the twin over the same 20 s
    twin = twin_errors("experiment-positioning", POS_T)
    cell = run_cell("experiment-positioning", POS_T)
    _accounting(cell)
    rr, s = cell["rr"], cell["stats"]
    err = np.array([cell["setup"].task_error(q) for q in cell["q"]])
    eT, eR = np.linalg.norm(err[:, :3], axis=1), np.linalg.norm(err[:, 3:], axis=1)
    e0 = (twin[0][1][0], twin[0][2][0])
    # the twin's t = 0 is its first control step; the cell's first command comes after the
    # robot clock's calibration (0.1 s) and the first pose: compare from there
    t_first = next(t for t, r in rr.holds if r == "resumed")
    assert t_first < 0.5, rr.holds
    rows = []
    for tc in POS_CHECK:
        got = (np.interp(tc + t_first, cell["t"], eT), np.interp(tc + t_first, cell["t"], eR))
        tw = np.array([(np.interp(tc, t, a), np.interp(tc, t, b)) for t, a, b in twin])
        rows.append((tc, got, tw.min(axis=0), tw.max(axis=0)))
    report = "; ".join(f"t={tc:g}s cell {1e3 * g[0]:.1f} mm {1e3 * g[1]:.1f} mrad, twin "
                       f"{1e3 * lo[0]:.1f}-{1e3 * hi[0]:.1f} mm {1e3 * lo[1]:.1f}-{1e3 * hi[1]:.1f}"
                       " mrad" for tc, g, lo, hi in rows)
    print(f"positioning ({cell['wall']:.1f} s of wall time, first command at {t_first:.3f} s):",
          report, "|", rr.format().replace("\n", " | "), "|", s)
    assert eT[0] == pytest.approx(e0[0], rel=0.02) and eR[0] == pytest.approx(e0[1], rel=0.05)
    for tc, got, lo, hi in rows:
        for k, tol in enumerate((TOL_T, TOL_R)):
            assert got[k] <= hi[k] + tol * e0[k], report  # lower is no failure
    assert rows[-1][1][0] < 0.5 * e0[0], report
    assert sum(s["poses_rejected"].values()) <= 0.01 * s["frames_grabbed"], s
    assert rr.control_held.get("no pose", 0) == 0, rr.control_held

    # ---- tracking, with the target out of view and then the camera frozen
    cell = run_cell("experiment-tracking", TRACK_T, jitter=0.0, hidden=[HIDDEN], frozen=[FROZEN])
    _accounting(cell)
    rr, s, src = cell["rr"], cell["stats"], cell["src"]
    print(f"tracking ({cell['wall']:.1f} s of wall time):", rr.format().replace("\n", " | "), "|", s)
    task = build_task(get_experiment("experiment-tracking"))
    t_target = cell["t"] - cell["t0_camera"]
    err = np.array([task.error(task.feature(task.cMo(q, tt))) for q, tt in zip(cell["q"], t_target)])
    eT, eR = np.linalg.norm(err[:, :3], axis=1), np.linalg.norm(err[:, 3:], axis=1)
    # without the jitter (0.5 px makes the tracking error noise-bound: 16-30 mm in the twin)
    # the twin tracks within 4 mm / 1.3 mrad: the cell must stay below the paper's 10 mm /
    # 10 mrad (Sec. 11.2) before the faults; after them the target has moved on while the arm
    # held and restarted from rest: its travel (0.1 rad/s x 8.5 cm, Sec. 11.1 ix) over the
    # time held plus RESTART is added, and the error must come down again
    twin = twin_errors("experiment-tracking", TRACK_T, seeds=1, centroid_noise=0.0,
                       circle_stop=get_experiment("experiment-tracking").duration)
    tw_t, tw_T, tw_R = twin[0]
    print(f"twin tracking error after 1 s: max {1e3 * tw_T[tw_t > 1].max():.1f} mm, "
          f"{1e3 * tw_R[tw_t > 1].max():.1f} mrad")
    held = TS * rr.control_held.get("no pose", 0)
    v_target = 0.1 * 0.085
    for name, w, extra in (("1 s to the occlusion", (t_target > 1.0) & (t_target < HIDDEN[0]), 0.0),
                           ("after the faults", t_target > FROZEN[1] + 0.5,
                            v_target * (held + RESTART))):
        got = (eT[w].max(), eR[w].max())
        print(f"tracking error {name}: max {1e3 * got[0]:.1f} mm, {1e3 * got[1]:.1f} mrad "
              f"(bound {1e3 * (PAPER_TRACK + extra):.1f} mm, {1e3 * PAPER_TRACK:.1f} mrad)")
        assert w.sum() > 100 and got[0] <= PAPER_TRACK + extra and got[1] <= PAPER_TRACK
        if not extra:  # and near the twin's own
            assert got[0] <= tw_T[tw_t > 1].max() + TWIN_TRACK_TOL
            assert got[1] <= tw_R[tw_t > 1].max() + TWIN_TRACK_TOL
    last = t_target > t_target[-1] - 1.0
    print(f"tracking error in the last second: max {1e3 * eT[last].max():.1f} mm")
    assert eT[last].max() < eT[t_target > FROZEN[1] + 0.5].max()

    # every hidden frame is rejected, every other one accepted
    hidden = [(t, acc) for t, acc in cell["frames"]
              if HIDDEN[0] <= t - cell["t0_camera"] < HIDDEN[1]]
    assert len(hidden) == s["frames_hidden"] >= 20 and not any(acc for _, acc in hidden)
    assert sum(s["poses_rejected"].values()) == s["frames_hidden"], s
    assert 20 <= s["frames_frozen"] <= 30 and s["measure_without_pose"].get("stale", 0) >= 1
    # the holds: first after the occlusion, then after the freeze
    holds = [(t, r) for t, r in rr.holds if r == "no pose"]
    assert len(holds) == 2, rr.holds
    t_occluded = hidden[0][0]
    bound = TS + CYCLE + src.frames.latency + s["process_time_max"]
    delay = holds[0][0] - t_occluded
    print(f"hold after the occlusion: {1e3 * delay:.1f} ms after the first occluded frame's "
          f"capture (bound {1e3 * bound:.1f} ms: Ts + cycle + latency + processing "
          f"{1e3 * s['process_time_max']:.1f} ms)")
    assert 0.0 < delay <= bound
    t_frozen = cell["t0_camera"] + FROZEN[0]
    delay = holds[1][0] - t_frozen
    print(f"hold after the freeze: {1e3 * delay:.1f} ms after its start (bound: max_age "
          f"{1e3 * src.max_age:.0f} ms + Ts + cycle)")
    assert 0.0 < delay <= src.max_age + TS + CYCLE + 0.04
    # while held the arm is at rest: the commanded trajectory stops within the braking time
    resumed = [t for t, r in rr.holds if r == "resumed" and t > holds[0][0]]
    assert resumed and resumed[0] > cell["t0_camera"] + HIDDEN[1]
    still = (cell["t"] > holds[0][0] + 0.5) & (cell["t"] < cell["t0_camera"] + HIDDEN[1])
    qd = np.linalg.norm(np.diff(cell["q"], axis=0), axis=1) / CYCLE
    assert still[1:].sum() > 50 and qd[still[1:]].max() < 1e-3
