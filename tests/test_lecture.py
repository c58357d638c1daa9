"""Tests of the Lecture 6 sliding-mode examples (smcvs.scenarios.lecture*, smcvs.study.lecture, the
integrators, the two-link arm, the robust inverse dynamics, plots, CLI)."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from smcvs.cli.lecture import register
from smcvs.errors import ParameterError, SimulationError
from smcvs.control.inverse_dynamics import RobustInverseDynamics, robust_inverse_dynamics
from smcvs.control.switching import sliding_gain_bound
from smcvs.robot.two_link import TwoLinkArm
from smcvs.scenarios.lecture import (RotationParams, SecondOrderParams, UnderwaterParams,
                                     rotation_field, sine_trajectory, underwater_bounds,
                                     underwater_terms)
from smcvs.scenarios.lecture_arms import KR6Params, TwoLinkParams, sinusoid_joint_trajectory
from smcvs.sim.integrators import simulate_controller
from smcvs.sim.manipulator import ManipulatorPlant
from smcvs.sim.phase_portrait import phase_portrait
from smcvs.study.lecture import (run_gain_bound, run_kr6, run_second_order, run_two_link,
                                 run_underwater, sign_changes)
from smcvs.study.lecture_result import LectureResult


# ---------------------------------------------------------------- integration helpers

def test_rk4_is_fourth_order_and_zoh_holds_control():
    # x' = -x integrated through simulate_controller with a zero control: error ~ dt^4
    plant = lambda x, t, u: -x + u  # noqa: E731
    errs = []
    for dt in (0.1, 0.05):
        sim = simulate_controller(plant, lambda x, t: 0.0, [1.0], tf=1.0, dt=dt)
        errs.append(abs(sim.x[0, -1, 0] - math.exp(-1.0)))
    assert 12.0 < errs[0] / errs[1] < 20.0
    # the control is sampled at the step start and held: x' = u with u = t_k gives x = sum t_k dt
    sim = simulate_controller(lambda x, t, u: np.array([u]), lambda x, t: t, [0.0], 1.0, 0.25)
    assert sim.x[0, -1, 0] == pytest.approx(0.25 * (0 + 0.25 + 0.5 + 0.75))
    assert sim.u.shape == (1, 5) and sim.t[-1] == pytest.approx(1.0)


def test_simulate_controller_shapes_and_errors():
    sim = simulate_controller(lambda x, t, u: (x[1], u), lambda x, t: -x[0] - x[1],
                                [[1, 0], [0, 1]], tf=0.5, dt=0.1)
    x_sol, u_sol, t = sim                       # unpacks like the lecture's helper
    assert x_sol.shape == (2, 6, 2) and u_sol.shape == (2, 6) and t.shape == (6,)
    with pytest.raises(ParameterError, match="dt"):
        simulate_controller(lambda x, t, u: x, lambda x, t: 0.0, [1.0], tf=1.0, dt=-1e-3)
    with pytest.raises(ParameterError, match="method"):
        simulate_controller(lambda x, t, u: x, lambda x, t: 0.0, [1.0], 1.0, 0.1, method="x")
    with pytest.raises(SimulationError):
        simulate_controller(lambda x, t, u: x, lambda x, t: np.nan, [1.0], 1.0, 0.1)


def test_phase_portrait_arrays_and_validation():
    pp = phase_portrait(lambda x, t: (x[1], -x[0] - x[1]), [2, 1], n_grid=7, tf=1.0, dt=0.01)
    assert pp.U.shape == (7, 7) and pp.trajectories.shape == (16, 101, 2)
    # rows of U follow y: at grid point (x_i, y_j) the field is (y_j, -x_i - y_j)
    assert pp.U[3, 0] == pytest.approx(pp.y[3]) and pp.V[0, 6] == pytest.approx(-2.0 + 1.0)
    # point-wise evaluation gives the same portrait
    pq = phase_portrait(lambda x, t: (x[1], -x[0] - x[1]), [2, 1], n_grid=7, tf=1.0, dt=0.01,
                          vectorized=False)
    np.testing.assert_allclose(pq.trajectories, pp.trajectories)
    with pytest.raises(ParameterError, match=r"x_range\[1\]"):
        phase_portrait(lambda x, t: x, [1, 0])


# ---------------------------------------------------------------- phi'' = -sign(phi + phi') + delta

def _rotation(delta, tf=20.0):
    return phase_portrait(rotation_field(1.0, delta), (4.0, 3.0), tf=tf, dt=1e-3)


def test_rotation_converges_with_small_disturbance():
    pp = _rotation(0.2)
    assert np.all(pp.final_norms() < 0.01)


def test_rotation_does_not_converge_with_large_disturbance():
    pp = _rotation(1.1, tf=10.0)
    assert np.all(pp.final_norms() > 1.0)
    # phi' never decreases (phi'' >= delta - 1 off the line, -phi' > 0 while sliding)
    dphi = pp.trajectories[:, :, 1]
    ok = np.isfinite(dphi[:, 1:]) & np.isfinite(dphi[:, :-1])
    assert np.all(np.diff(dphi, axis=1)[ok] > -2e-3)
    assert np.nanmin(dphi[:, -1]) > 0.3                 # every trajectory ends moving away


# ---------------------------------------------------------------- the underwater vehicle

@pytest.fixture(scope="module")
def underwater():
    return run_underwater()


def test_boundary_layer_precision_after_reaching(underwater):
    bl = underwater.summary["boundary_layer"]
    assert bl["t_reach"] < 1.0
    assert bl["layer_invariant"]                       # |s| <= Phi once inside
    assert bl["envelope_holds"]                        # |y~| within the exact envelope
    assert bl["epsilon"] == pytest.approx(0.05)        # Phi / lambda^(n-1), n = 2
    assert bl["precision_holds_settled"] and bl["max_abs_e_settled"] <= 0.05
    assert bl["derivative_bound_holds_settled"]        # |y~'| <= 2 lambda eps
    # recompute from the arrays: after reaching + 5/lambda s, |y~| <= Phi/lambda
    t, e = underwater.arrays["boundary_t"], underwater.arrays["boundary_e"]
    assert np.max(np.abs(e[t >= bl["t_reach"] + 5.0])) <= 0.05
    # smooth: the saturated term (almost) never switches sign
    assert bl["switching_sign_changes_after_reach"] < 20


def test_switching_controller_tracks_but_chatters(underwater):
    sw = underwater.summary["switching"]
    assert sw["max_abs_e_settled"] < 0.02
    assert sw["switching_sign_changes_after_reach"] > 1000
    t, us = underwater.arrays["switching_t"], underwater.arrays["switching_u_s"]
    after = t > 5.0
    assert sign_changes(us[after]) > 100 * (t[-1] - 5.0)   # > 100 switchings per second
    assert sw["u_total_variation_per_s"] > 100 * underwater.summary["boundary_layer"][
        "u_total_variation_per_s"]


def test_lecture_code_u_hat_form_also_converges(underwater):
    other = underwater.summary["other_u_hat_form_lecture-code"]
    assert other["switching"]["max_abs_e_settled"] < 0.02
    assert other["boundary_layer"]["precision_holds_settled"]


def test_consistent_u_hat_has_minus_lambda_term():
    p = UnderwaterParams()
    x, t = np.array([0.3, 0.2]), 0.7
    s, u_hat, f_hat, h_hat = underwater_terms(p, x, t)
    yd, dyd, ddyd = sine_trajectory(t)
    expected = (ddyd - p.lam * (x[1] - dyd) - f_hat) / h_hat
    assert u_hat == pytest.approx(expected)
    assert s == pytest.approx((dyd - x[1]) + p.lam * (yd - x[0]))


# ---------------------------------------------------------------- gain bound

def test_gain_bound_against_hand_computation():
    # (H/h_min)(eta + F + H|u|) = (0.5/0.5)(0.1 + 2 + 0.5*3) = 3.6
    assert sliding_gain_bound(0.1, 2.0, 0.5, -3.0, h_min=0.5) == pytest.approx(3.6)
    # derived: (h_hat/h_min)(...) = (1/0.5)*3.6
    assert sliding_gain_bound(0.1, 2.0, 0.5, 3.0, 0.5, h_hat=1.0, form="derived") \
        == pytest.approx(7.2)
    # vectorised
    np.testing.assert_allclose(sliding_gain_bound(1.0, [0.0, 1.0], 0.2, [0.0, 5.0], 0.4),
                               [0.5, 1.5])
    # the printed form's flaw: with h known exactly it asks nothing whatever F
    assert sliding_gain_bound(0.1, 5.0, 0.0, 3.0, 0.5) == 0.0
    assert sliding_gain_bound(0.1, 5.0, 0.0, 3.0, 1.0, h_hat=1.0, form="derived") \
        == pytest.approx(5.1)
    with pytest.raises(ParameterError, match="h_min"):
        sliding_gain_bound(0.1, 1.0, 0.1, 1.0, h_min=0.0)
    with pytest.raises(ParameterError, match="h_hat"):
        sliding_gain_bound(0.1, 1.0, 0.1, 1.0, 0.5, form="derived")
    with pytest.raises(ParameterError, match="F"):
        sliding_gain_bound(0.1, -1.0, 0.1, 1.0, 0.5)


def test_underwater_bounds_by_hand():
    p = UnderwaterParams()
    b = underwater_bounds(p, 0.0)
    # at y' = 0 only c g / m differs: f_hat = -5 g; worst corner c = 5.4, m = 0.7
    assert float(b["F"]) == pytest.approx(abs(-5.0 * 9.81 + 5.4 * 9.81 / 0.7))
    assert b["h_min"] == pytest.approx(1 / 1.7) and b["H"] == pytest.approx(1 / 0.7 - 1.0)


def test_gain_bound_along_underwater_trajectory():
    r = run_gain_bound()
    s = r.summary
    # the worst-case bounds exceed the lecture's k = 15 everywhere; the exact requirement of the
    # actual plant is below it everywhere (why the lecture's controller still converges)
    assert s["k_printed"]["min"] > 15.0 and s["k_derived"]["min"] > s["k_printed"]["max"]
    assert s["k_exact"]["fraction_of_time_k_satisfies"] == 1.0
    assert np.all(r.arrays["k_exact"] <= r.arrays["k_true"] + 1e-12)


# ---------------------------------------------------------------- second-order example

def test_second_order_sliding_controller():
    p = SecondOrderParams(tf=6.0)
    r = run_second_order(SecondOrderParams(tf=6.0, portrait_tf=4.0, portrait_dt=5e-3))
    for case in ("constant", "varying"):
        c = r.summary["trajectory"][case]
        assert c["t_reach"] <= c["t_reach_bound"] + p.dt      # finite-time reaching, |s0|/eta
        assert c["final_abs_y"] < 0.05
    assert r.summary["portrait"]["n_escaped"] == 0
    # k >= 0.5 y'^2 + eta for |y'| <= sqrt((10 - 0.1)/0.5)
    assert r.summary["portrait"]["dy_limit_for_guarantee"] == pytest.approx(math.sqrt(19.8))
    with pytest.raises(ParameterError, match="a_true"):
        SecondOrderParams(a_true=2.5)


# ---------------------------------------------------------------- manipulator

def test_two_link_dynamics_conserve_energy():
    arm = TwoLinkArm(fv1=0.0, fv2=0.0)
    M = arm.M([0.3, 0.8])
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)

    def energy(x):
        q, qd = x[:2], x[2:]
        pot = arm.g0 * ((arm.m1 * arm.lc1 + arm.m2 * arm.l1) * math.sin(q[0])
                        + arm.m2 * arm.lc2 * math.sin(q[0] + q[1]))
        return 0.5 * qd @ arm.M(q) @ qd + pot
    sim = simulate_controller(ManipulatorPlant(arm), lambda x, t: np.zeros(2),
                                [0.3, 0.8, 1.0, -2.0], tf=2.0, dt=1e-3)
    E = np.array([energy(x) for x in sim.x[0]])
    assert np.ptp(E) < 1e-6 * max(1.0, abs(E[0]))


def test_two_link_robust_controller_converges_with_parametric_error():
    r = run_two_link(TwoLinkParams(tf=4.0))
    s = r.summary
    assert s["model"]["m2"] != s["arm"]["m2"] and s["model"]["fv1"] == 0.0
    for name in ("switching", "smoothed"):
        assert s[name]["max_err_norm_last_1s"] < 1e-2
    assert s["smoothed"]["err_within_bound_last_1s"]               # ||q~|| <= eps/lambda_min
    assert s["smoothed"]["rho_satisfies_requirement_fraction"] == 1.0
    assert s["computed-torque"]["max_err_norm_last_1s"] > 10 * s["smoothed"][
        "max_err_norm_last_1s"]
    assert min(s["switching"]["sign_changes_s_last_1s"]) > 100     # the unsmoothed law chatters
    assert max(s["smoothed"]["sign_changes_s_last_1s"]) < 10



def test_kr6_robust_inverse_dynamics_with_parametric_error_and_disturbance():
    """The same law on the six-joint KR6 R900 model: 20 % light links, payload 25 % low,
    friction unknown, delta(t) on every joint; a shortened 2 s run."""
    p = KR6Params(tf=2.0)
    r = run_kr6(p)
    s = r.summary
    assert s["model"] == {"mass_scale": 0.8, "payload_kg": 4.5, "friction_scale": 0.0}
    assert np.abs(p.disturbance()(0.3)).max() > 1.0
    for name in ("switching", "smoothed"):
        assert s[name]["max_err_norm_last_1s"] < 1e-2
    assert s["smoothed"]["err_within_bound_last_1s"]               # ||q~|| <= eps/lambda_min
    assert s["smoothed"]["rho_satisfies_requirement_fraction"] == 1.0
    assert s["smoothed"]["rho_required_max"] < p.rho
    assert s["computed-torque"]["max_err_norm_last_1s"] > 10 * s["smoothed"][
        "max_err_norm_last_1s"]
    assert min(s["switching"]["sign_changes_s_last_1s"]) > 50      # the unsmoothed law chatters
    assert max(s["smoothed"]["sign_changes_s_last_1s"]) < 10
    assert r.arrays["smoothed_u"].shape == (2001, 6)


def test_kr6_payload_unknown_breaks_the_sliding_condition():
    """With the 6 kg payload unknown, sym(M^-1 M_hat) is indefinite: no rho satisfies
    rho lambda_min(sym B) >= ||w|| + eta (documented in KR6Params)."""
    true, model = KR6Params(model_payload=0.0).models()
    q = np.array(KR6Params().q_center)
    B = np.linalg.solve(true.M(q), model.M(q))
    assert np.linalg.eigvalsh(0.5 * (B + B.T)).min() < 0.0
    true, model = KR6Params().models()
    B = np.linalg.solve(true.M(q), model.M(q))
    assert np.linalg.eigvalsh(0.5 * (B + B.T)).min() > 0.5

def test_robust_inverse_dynamics_takes_any_model():
    class OneDof:                       # duck-typed model: M(q), nle(q, qd)
        def M(self, q):
            return np.array([[2.0]])

        def nle(self, q, qd):
            return np.array([3.0 * math.sin(q[0]) + 0.5 * qd[0]])

    model = OneDof()
    traj = sinusoid_joint_trajectory([0.0], [0.5], 1.0)
    ctrl = RobustInverseDynamics(model, traj, [4.0], rho=5.0, epsilon=0.02)
    plant = ManipulatorPlant(model, disturbance=lambda t: [0.5 * math.sin(5 * t)])
    sim = simulate_controller(plant, ctrl, [0.3, 0.0], tf=3.0, dt=1e-3)
    e = np.array([traj(t)[0][0] for t in sim.t]) - sim.x[0, :, 0]
    assert np.max(np.abs(e[sim.t > 2.0])) < 0.02 / 4.0 + 1e-9
    u, s, v_s = robust_inverse_dynamics(model, np.zeros(1), np.zeros(1), np.ones(1),
                                          np.zeros(1), np.zeros(1), np.eye(1), 2.0)
    assert s == pytest.approx([1.0]) and v_s == pytest.approx([2.0])
    assert u == pytest.approx([2.0 * 2.0])
    with pytest.raises(ParameterError, match="Lambda"):
        RobustInverseDynamics(model, traj, [-1.0], rho=1.0)


# ---------------------------------------------------------------- parameters, results, CLI

def test_overrides_and_result_roundtrip(tmp_path):
    p = RotationParams.from_overrides({"deltas": "0.2,1.1", "tf": "3"})
    assert p.deltas == (0.2, 1.1) and p.tf == 3.0
    with pytest.raises(ParameterError, match="x_range"):
        RotationParams.from_overrides({"x_range": "1"})
    with pytest.raises(ParameterError, match="nope"):
        UnderwaterParams.from_overrides({"nope": "1"})
    with pytest.raises(ParameterError, match="m1"):
        UnderwaterParams(m1=2.0)
    res = LectureResult("rotation", {"a": 1}, {"b": np.float64(2.0)}, {"z": np.arange(3)})
    res.save(tmp_path)
    back = LectureResult.load(tmp_path, "rotation")
    assert back.summary == {"b": 2.0} and np.array_equal(back.arrays["z"], np.arange(3))


def test_lecture_result_pair_is_checked_on_load(tmp_path):
    """The JSON records its archive's SHA-256: a new JSON beside an old, truncated or garbage
    archive is refused with a ParameterError naming the file, never loaded as a pair."""
    old = LectureResult("rotation", {"a": 1}, {"b": 1.0}, {"z": np.arange(3)})
    new = LectureResult("rotation", {"a": 2}, {"b": 2.0}, {"z": np.arange(4)})
    old.save(tmp_path / "old")
    new.save(tmp_path)
    npz = tmp_path / "rotation.npz"
    # a kill between the two writes of a later save: the old archive beside a new JSON
    npz.write_bytes((tmp_path / "old" / "rotation.npz").read_bytes())
    with pytest.raises(ParameterError, match="rotation.npz.*SHA-256"):
        LectureResult.load(tmp_path, "rotation")
    new.save(tmp_path)
    npz.write_bytes(npz.read_bytes()[:20])
    with pytest.raises(ParameterError, match="rotation.npz"):
        LectureResult.load(tmp_path, "rotation")
    (tmp_path / "rotation.json").write_bytes(b"\xff\xfe")
    with pytest.raises(ParameterError, match="rotation.json"):
        LectureResult.load(tmp_path, "rotation")
    # no temporary file is left behind by a save
    new.save(tmp_path)
    assert sorted(f.name for f in tmp_path.iterdir() if f.is_file()) == [
        "rotation.json", "rotation.npz"]


def _cli(argv):
    parser = argparse.ArgumentParser(prog="smcvs")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_runs_into_tmp_dir(tmp_path, capsys):
    rc = _cli(["lecture", "rotation", "--out", str(tmp_path), "--tf", "2",
               "--set", "deltas=0.2,1.1", "--set", "n_grid=6", "--dt", "0.01"])
    assert rc == 0
    names = {f.name for f in tmp_path.iterdir()}
    assert {"rotation.json", "rotation.npz", "rotation_delta_0.2.png",
            "rotation_delta_1.1.png"} <= names
    meta = json.loads((tmp_path / "rotation.json").read_text())
    assert meta["params"]["deltas"] == [0.2, 1.1] and meta["params"]["tf"] == 2.0
    assert (tmp_path / "rotation_delta_0.2.png").read_bytes()[:4] == b"\x89PNG"
    assert _cli(["lecture", "--list"]) == 0
    assert "two-link" in capsys.readouterr().out


@pytest.mark.parametrize("argv, name", [
    (["lecture", "nosuch", "--out", "X"], "name='nosuch'"),
    (["lecture", "underwater", "--out", "X", "--set", "k=-1"], "k=-1"),
    (["lecture", "underwater", "--out", "X", "--dt", "0"], "dt=0"),
    (["lecture", "two-link", "--out", "X", "--set", "rho=0"], "rho=0"),
    (["lecture", "rotation", "--out", "X", "--set", "foo=1"], "foo="),
    (["lecture", "rotation"], "--out"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, name):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    assert _cli(argv) == 2
    err = capsys.readouterr().err
    assert name in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())
