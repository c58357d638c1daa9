"""The multi-rate loop and the digital twin of Sec. 11 (smcvs.sim.multirate, scenarios.experiment,
study.experiment): timing, filter and derivatives, convergence, the Jacobian error, IBVS and
eye-to-hand, input checks."""

import json
import math

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.scenarios.experiment import (EXPERIMENTS, build_experiment, experiment_from_dict,
                                        get_experiment)
from smcvs.sim.camera_tasks import ScreenCircleTarget
from smcvs.sim.model_errors import ModelErrors
from smcvs.sim.multirate import Timing, simulate_multirate
from smcvs.spatial import thetau
from smcvs.study.experiment import reproduce_experiments, run_experiment

FAST = {"vision": "exact"}  # analytic dot projections: the timing logic without images


def _run(name, controller="smc-acc-pinv", errors=None, record_server=False, **over):
    sc = experiment_from_dict(get_experiment(name), over)
    st = build_experiment(sc, controller, errors=errors)
    return sc, simulate_multirate(st.controller, st.task, st.q0, sc.duration, st.timing,
                                  st.vision, st.errors, sc.filter_pole, qd0=st.qd0,
                                  record_server=record_server)


# --- timing -----------------------------------------------------------------------------------
def test_control_command_changes_only_every_ts_and_is_double_integrated():
    sc, r = _run("experiment-positioning", duration=2.0, record_server=True, **FAST)
    x = r.extra
    ts, dt = sc.ts, sc.server_period
    np.testing.assert_allclose(np.diff(r.t), ts, atol=1e-12)
    # the held command is piecewise constant and changes only at control ticks
    change = np.flatnonzero(np.any(np.diff(x["server_u"], axis=0) != 0.0, axis=1)) + 1
    assert len(change) > 5
    ticks = np.round(x["server_t"][change] / dt).astype(int)
    assert np.all(ticks % int(round(ts / dt)) == 0)
    # double integration at the server period (semi-implicit Euler) and ideal axes
    qc = np.vstack((sc.q0, x["server_q_c"]))
    vel = np.diff(qc, axis=0) / dt
    np.testing.assert_allclose(np.diff(vel, axis=0) / dt, x["server_u"][1:], atol=1e-6)
    np.testing.assert_allclose(x["server_q"], x["server_q_c"], atol=1e-15)


@pytest.mark.parametrize("delay, vision, age", [(0.0, 0.1, 0.0), (0.1, 0.1, 0.1),
                                                (0.05, 0.1, 0.1), (0.2, 0.1, 0.2),
                                                (0.03, 0.02, 0.04)])
def test_vision_sample_lags_by_the_delay(delay, vision, age):
    sc, r = _run("experiment-positioning", duration=2.0, delay=delay, vision_period=vision,
                 **FAST)
    # the first control step with a measurement waits for the first vision result
    assert r.t[0] == pytest.approx(math.ceil((delay - 1e-9) / sc.ts) * sc.ts)
    np.testing.assert_allclose(r.extra["sample_age"], age, atol=1e-9)
    # exact vision: the measured (raw) error is the true error at capture time
    lag = int(round(age / sc.ts))
    if age / sc.ts == lag and lag > 0:
        np.testing.assert_allclose(r.extra["e_raw"][lag:], r.extra["e_true"][:-lag], atol=1e-12)


def test_axis_lag_delays_the_true_joints():
    sc, r = _run("experiment-positioning", duration=2.0, axis_tau=0.05, record_server=True,
                 **FAST)
    x = r.extra
    gap = np.abs(x["server_q"] - x["server_q_c"]).max()
    assert 1e-7 < gap < 1e-2
    a = 1.0 - math.exp(-sc.server_period / 0.05)
    q_prev = np.vstack((sc.q0, x["server_q"][:-1]))
    np.testing.assert_allclose(x["server_q"], q_prev + a * (x["server_q_c"] - q_prev), atol=1e-14)


def test_iir_filter_and_backward_euler_are_used():
    sc, r = _run("experiment-positioning", duration=3.0, **FAST)
    p, ts = sc.filter_pole, sc.vision_period
    assert p == 0.4
    e, raw, ed = r.e, r.extra["e_raw"], r.e_dot
    np.testing.assert_allclose(e[0], raw[0])
    np.testing.assert_allclose(e[1:], p * e[:-1] + (1 - p) * raw[1:], atol=1e-14)
    np.testing.assert_allclose(ed[0], 0.0)
    np.testing.assert_allclose(ed[1:], (e[1:] - e[:-1]) / ts, atol=1e-12)
    np.testing.assert_allclose(r.phi, e + sc.Ka * ed, atol=1e-12)  # phi_a of eq. 29


# --- conditions of Sec. 11.1 ---------------------------------------------------------------
def test_initial_conditions_follow_sec_11_1():
    sc = get_experiment("experiment-positioning")
    assert sc.q0 == (2.67, -1.80, 2.14, 0.79, -1.44, -0.97)
    assert sc.cMe == pytest.approx((0, 0.07, -0.05, 0, 0, -math.pi / 2))
    assert (sc.Ka, sc.u_plus, sc.ts, sc.server_period, sc.filter_pole) == \
        (10.0, 0.1, 0.1, 0.004, 0.4)
    assert sc.camera == (710.1, 709.8, 310.0, 247.0, 640, 480) and sc.marker_side == 0.17
    # positioning: the true initial feature is the printed s(0) (reading C*_M_C)
    st = build_experiment(sc, "smc-acc-pinv")
    s0 = st.task.feature(st.task.cMo(st.q0, 0.0)).s
    np.testing.assert_allclose(s0, sc.s0, atol=1e-12)
    # tracking: the camera starts at its desired pose, C*_M_O = [0, 0, 0.5, 0, 0, 0]
    tr = build_experiment(get_experiment("experiment-tracking"), "smc-acc-pinv")
    np.testing.assert_allclose(tr.task.feature(tr.task.cMo(tr.q0, 0.0)).s, 0.0, atol=1e-12)
    cMo = tr.task.cMo(tr.q0, 0.0)
    np.testing.assert_allclose(cMo[:3, 3], [0, 0, 0.5], atol=1e-12)


def test_object_offset_reading_keeps_the_target_in_view():
    sc = experiment_from_dict(get_experiment("experiment-positioning"),
                              {"s0_reading": "object-offset"})
    st = build_experiment(sc, "smc-acc-pinv")
    cMo = st.task.cMo(st.q0, 0.0)
    np.testing.assert_allclose(cMo[:3, 3], [0.111, 0.006, 0.545], atol=1e-12)
    uv = st.vision.camera.project_object(st.vision.markers.points, cMo)
    assert uv[:, 0].min() > 100 and uv[:, 0].max() < 600


def test_circle_target_trapezoidal_profile():
    tgt = ScreenCircleTarget(np.eye(4), 0.085, 0.1, 1.0, stop=20.0)
    assert tgt.angle(0.0) == 0.0
    assert tgt.angle(0.05) == pytest.approx(0.5 * 0.05 ** 2)
    h = 1e-4
    for t, w in ((0.05, 0.05), (5.0, 0.1), (19.95, 0.05), (25.0, 0.0)):
        assert (tgt.angle(t + h) - tgt.angle(t - h)) / (2 * h) == pytest.approx(w, abs=1e-6)
    centre = np.array([-0.085, 0.0, 0.0])
    for t in (0.0, 3.0, 17.0):
        p = tgt.pose(t)
        assert np.linalg.norm(p[:3, 3] - centre) == pytest.approx(0.085)
        np.testing.assert_allclose(p[:3, :3], np.eye(3))  # the markers translate on the screen
    assert tgt.angle(30.0) == pytest.approx(0.1 * (20.0 - 0.1))


# --- runs ----------------------------------------------------------------------------------
def test_twin_positioning_converges_with_smc(tmp_path):
    summary, r = run_experiment("experiment-positioning", "smc-acc-pinv", out=tmp_path)
    assert r.status == "ok" and summary["vision_frames"] == 600
    et = r.extra["e_true"]
    assert np.linalg.norm(et[-1]) < 0.1 * np.linalg.norm(et[0])
    assert summary["true"]["steady_max_abs_translation_component"] < 0.01
    assert summary["true"]["steady_max_abs_rotation_component"] < 0.02
    # the path of a PBVS camera: close to the straight line C(0) -> C*
    assert summary["path_deviation"] < 0.1 * np.linalg.norm(r.target[-1] - r.camera[0, :3])
    # files: summary with the core fields, signals, figures
    saved = json.loads((tmp_path / "summary.json").read_text())
    core = {"controller", "scenario", "ts", "duration", "errors", "status", "message", "steps",
            "simulated_time", "max_error_norm", "max_translation_error", "max_rotation_error",
            "max_abs_translation_component", "initial_error_norm", "final_error_norm",
            "phi_band", "chattering_band_eq41", "path_deviation", "joint_limits_respected",
            "joint_speed_limits_respected", "max_joint_speed", "wall_time", "parameters"}
    assert core <= set(saved)
    with np.load(tmp_path / "signals.npz") as z:
        assert {"t", "e", "phi", "command", "camera", "uv", "e_true", "pose_error"} <= set(z.files)
        assert z["uv"].shape[1:] == (4, 2)
    assert (tmp_path / "run.png").is_file() and (tmp_path / "paths.png").is_file()


def test_summary_matches_the_core_summary_fields():
    from smcvs.scenarios.paper import get_scenario, scenario_from_dict
    from smcvs.study.runner import run
    core, _ = run(scenario_from_dict(get_scenario("positioning"), {"duration": 0.01}),
                  "smc-acc-pinv")
    ours, _ = run_experiment("experiment-positioning", "smc-acc-pinv",
                             overrides={"duration": 0.5, **FAST})
    assert set(core) <= set(ours)


def test_jacobian_error_run_completes():
    errs = ModelErrors(jacobian=0.3)
    summary, r = run_experiment("experiment-tracking", "smc-acc-pinv", errors=errs,
                                overrides={"duration": 6.0, "image_scale": 0.5})
    assert r.status == "ok" and summary["errors"] == {"jacobian": 0.3}
    assert summary["max_abs_translation_component"] < 0.02
    # the controller's J_s really is corrupted
    st = build_experiment(get_experiment("experiment-tracking"), "smc-acc-pinv", errors=errs)
    feat = st.task.feature(st.task.cMo(st.q0, 0.0))
    J_true = st.task.model(ModelErrors())(st.q0, feat)
    assert not np.allclose(st.task.model(errs)(st.q0, feat), J_true)
    # ... and so is the continuous law's run, with the dict form of the errors
    s2, r2 = run_experiment("experiment-tracking", "continuous-vel", errors={"jacobian": 0.3},
                            overrides={"duration": 3.0, **FAST})
    assert r2.status == "ok" and s2["errors"] == {"jacobian": 0.3}


@pytest.mark.parametrize("name", ["ibvs-positioning", "eye-to-hand-positioning"])
def test_ibvs_and_eye_to_hand_positioning_converge(name):
    fast = {"ts": 0.005, "server_period": 0.005, "vision_period": 0.005, "duration": 25.0}
    summary, r = run_experiment(name, "smc-acc-pinv", overrides=fast)
    assert r.status == "ok", r.message
    assert summary["final_error_norm"] < 1e-2 * summary["initial_error_norm"]
    en = np.linalg.norm(r.e, axis=1)
    assert en[len(en) // 2] < 0.3 * en[0]
    if name == "ibvs-positioning":
        assert r.e.shape[1] == 8
        np.testing.assert_allclose(r.extra["uv"][-1], r.extra["uv_desired"], atol=6.0)
    else:  # the recorded path is the marker frame's; it reaches its goal in front of the camera
        np.testing.assert_allclose(r.camera[-1, :3], r.target[-1], atol=2e-3)


def test_image_pipeline_gives_a_pose_error_and_dot_paths():
    summary, r = run_experiment("experiment-tracking", "smc-acc-pinv",
                                overrides={"duration": 2.0})
    pe = r.extra["pose_error"]
    assert len(pe) == 20 and np.all(pe[:, 0] < 2e-3) and np.all(pe[:, 1] < 0.02)
    assert np.any(pe > 0)
    assert summary["min_dot_border_distance_px"] > 50


def test_quick_reproduction_rows(tmp_path):
    rows = [r.to_dict() for r in reproduce_experiments(tmp_path, quick=True, workers=2,
                                                        log=lambda m: None, members=2)]
    ids = {r["id"] for r in rows}
    assert {"11.2-positioning-goal", "11.2-tracking-below-1cm", "11.3-smc-robust",
            "11.3-continuous-vel-grows", "6.1-ibvs-converges", "8-eye-to-hand-converges"} <= ids
    for r in rows:
        assert {"id", "section", "paper", "ours", "verdict", "criterion", "note"} <= set(r)
        assert r["verdict"] in ("holds", "does not", "mixed", "reported")
        assert r["members"] == 2
    for f in ("fig14_positioning_smc", "fig15_positioning_paths", "fig16_tracking_smc",
              "fig17_tracking_path", "fig18_tracking_jacobian_error"):
        assert (tmp_path / "figures" / f"{f}.png").is_file()


# --- bad inputs --------------------------------------------------------------------------------
@pytest.mark.parametrize("kw", [{"server": 0.0}, {"control": -0.1}, {"vision": 0.0},
                                {"delay": -0.01}, {"axis_tau": -1.0}, {"control": 0.01}])
def test_bad_timing_rejected(kw):
    base = {"server": 0.004, "control": 0.1, "vision": 0.1}
    base.update(kw)
    with pytest.raises(ParameterError):
        Timing(**base)


@pytest.mark.parametrize("over", [{"ts": 0.0}, {"ts": -0.1}, {"server_period": 0.0},
                                  {"vision_period": -1.0}, {"ts": 0.0999}, {"duration": 0.0},
                                  {"filter_pole": 1.0}, {"vision": "camera"}, {"nope": 1},
                                  {"noise_sigma": -1.0}, {"s0_reading": "other"},
                                  {"dot_radius": 0.1}])
def test_bad_overrides_rejected(over):
    with pytest.raises(ParameterError):
        run_experiment("experiment-positioning", "smc-acc-pinv", overrides=over)


def test_unknown_scenario_controller_and_unsupported_errors_rejected():
    with pytest.raises(ParameterError):
        get_experiment("experiment-nope")
    with pytest.raises(ParameterError):
        run_experiment("positioning", "smc-acc-pinv")  # a core scenario, not a twin one
    with pytest.raises(ParameterError):
        run_experiment("experiment-tracking", "smc-nope")
    with pytest.raises(ParameterError):
        run_experiment("experiment-tracking", "smc-acc-pinv", errors={"nope": 0.1})
    with pytest.raises(ParameterError):
        run_experiment("experiment-tracking", "continuous-vel", errors={"target-motion": 0.4})
    with pytest.raises(ParameterError):  # the 6x6 sign pattern does not fit 8 features
        run_experiment("ibvs-positioning", "smc-acc-pinv", errors={"jacobian": 0.3})
    with pytest.raises(ParameterError):
        run_experiment("eye-to-hand-positioning", "smc-acc-pinv",
                       errors={"camera-rotation": 0.1})
    assert set(EXPERIMENTS) == {"experiment-positioning", "experiment-tracking",
                                "ibvs-positioning", "eye-to-hand-positioning"}


def test_tracking_lost_is_reported_not_raised():
    # a far too large dot radius at this distance: the left dots touch the border at once
    summary, r = run_experiment("experiment-positioning", "smc-acc-pinv",
                                overrides={"dot_radius": 0.012, "duration": 1.0})
    assert r.status == "tracking-lost" and "vision" in r.message
    assert summary["status"] == "tracking-lost"
    # exact vision also needs the dots inside the image: centred under C*, one dot of the
    # IBVS target is beyond the border of the image seen from q(0)
    summary, r = run_experiment("ibvs-positioning", "smc-acc-pinv",
                                overrides={"csMo": (0, 0, 0.5, 0, 0, 0), "duration": 0.1})
    assert r.status == "tracking-lost" and "outside the image" in r.message


def test_recorded_camera_is_the_true_pose():
    sc, r = _run("experiment-positioning", duration=1.0, **FAST)
    st = build_experiment(sc, "smc-acc-pinv")
    fMc = st.task.camera_pose(r.q[0])
    np.testing.assert_allclose(r.camera[0, :3], fMc[:3, 3])
    np.testing.assert_allclose(r.camera[0, 3:], thetau(fMc[:3, :3]))
