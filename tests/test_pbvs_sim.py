"""PBVS feature, task oracle and the closed loop against independent references."""

import numpy as np
import pytest

import smcvs
from smcvs.errors import ParameterError
from smcvs.scenarios import build_run, get_scenario, scenario_from_dict
from smcvs.sim.loop import simulate
from smcvs.sim.oracle import TaskOracle
from smcvs.sim.targets import EllipsoidalTarget
from smcvs.spatial import pose_to_matrix
from smcvs.vision import FeaturePBVS, PBVSTask

ROBOT = smcvs.KukaKR6R900()
FMCS = pose_to_matrix([0.624, 0.001, 0.377, np.pi, 0, np.pi / 2])


def _fd_jac(f, q, h=1e-6):
    return np.column_stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(len(q))])


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("cme", [[0, 0, 0, 0, 0, 0], [0, 0.07, -0.05, 0, 0, -np.pi / 2]])
def test_task_jacobian_matches_finite_differences(seed, cme):
    rng = np.random.default_rng(seed)
    task = PBVSTask(ROBOT, pose_to_matrix(cme))
    q = np.array([0, -0.82, 0.79, -0.35, -1.57, -2.09]) + rng.uniform(-0.5, 0.5, 6)
    J = task.jacobian(q, FMCS)
    Jn = _fd_jac(lambda x: task.feature(x, FMCS).s, q)
    assert np.allclose(J, Jn, atol=1e-6)


def test_interaction_matrix_sign_of_the_thetau_block():
    # s' = L_s [v; w] for a camera twist in C: check against a finite camera motion
    csMc = pose_to_matrix([0.1, -0.2, 0.3, 0.5, -0.4, 0.9])
    f = FeaturePBVS(csMc)
    xi = np.array([0.1, 0.2, -0.1, 0.3, -0.2, 0.25])
    h = 1e-6
    from smcvs.spatial import thetau_to_rotation, transform
    dM = transform(thetau_to_rotation(h * xi[3:]), h * xi[:3])
    fp = FeaturePBVS(csMc @ dM)
    assert np.allclose((fp.s - f.s) / h, f.interaction() @ xi, atol=1e-5)


def test_jdot_qdot_matches_second_derivative_of_s():
    task = PBVSTask(ROBOT)
    q = np.array([0, -0.82, 0.79, -0.35, -1.57, -2.09])
    qd = np.array([0.1, -0.2, 0.15, 0.3, -0.1, 0.2])
    h = 1e-4
    s = lambda x: task.feature(x, FMCS).s
    d2 = (s(q + h * qd) - 2 * s(q) + s(q - h * qd)) / h ** 2
    assert np.allclose(task.jdot_qdot(q, qd, FMCS), d2, atol=1e-5)


def test_oracle_derivatives_along_a_trajectory_with_a_moving_target():
    oracle = TaskOracle(PBVSTask(ROBOT), EllipsoidalTarget(), pose_to_matrix([0, 0, 0.5, 0, 0, 0]))
    q0 = np.array([0, 0.17, -1.22, 0, -0.52, -1.57])
    qd0 = np.array([0.05, -0.1, 0.08, 0.02, -0.03, 0.04])
    qdd = np.array([0.2, 0.1, -0.1, 0.05, 0.1, -0.2])
    t0 = 2.0
    traj = lambda t: q0 + qd0 * (t - t0) + 0.5 * qdd * (t - t0) ** 2
    e = lambda t: oracle.evaluate(traj(t), qd0, qdd, t, second_order=False).e
    st = oracle.evaluate(q0, qd0, qdd, t0)
    h = 1e-3
    assert np.allclose(st.e_dot, (e(t0 + h) - e(t0 - h)) / (2 * h), atol=1e-6)
    assert np.allclose(st.e_ddot, (e(t0 + h) - 2 * e(t0) + e(t0 - h)) / h ** 2, atol=1e-5)
    # the frozen-joint partial is the target motion alone
    ef = lambda t: oracle.evaluate(q0, qd0, qdd, t, second_order=False).e
    assert np.allclose(st.de_dt, (ef(t0 + h) - ef(t0 - h)) / (2 * h), atol=1e-7)


def test_tracking_starts_exactly_on_target():
    run = build_run(get_scenario("tracking"), "smc-jerk-pinv")
    assert np.abs(run.q0 - np.array([0, 0.17, -1.22, 0, -0.52, -1.57])).max() < 1e-3
    st = run.oracle.evaluate(run.q0, run.plant.qd, run.plant.qdd, 0.0)
    assert np.linalg.norm(st.e) < 1e-12 and np.abs(run.plant.qd).max() < 1e-8


def test_positioning_starts_on_the_sliding_surface():
    for c in ("smc-acc-pinv", "smc-jerk-pinv"):
        run = build_run(get_scenario("positioning"), c)
        st = run.oracle.evaluate(run.q0, run.plant.qd, run.plant.qdd, 0.0)
        phi = run.controller.phi(smcvs.control.Measurement(e=st.e, J=st.J, e_dot=st.e_dot,
                                                           e_ddot=st.e_ddot))
        assert np.abs(phi).max() < 1e-9


def _run(scn, ctrl, **over):
    scenario = scenario_from_dict(get_scenario(scn), over)
    r = build_run(scenario, ctrl)
    return simulate(r.controller, r.oracle, r.plant, scenario.ts, scenario.duration), r


def test_positioning_pinv_converges_along_a_straight_line():
    res, _ = _run("positioning", "smc-acc-pinv")
    en = np.linalg.norm(res.e, axis=1)
    assert res.status == "ok" and en[-1] < 1e-2 * en[0]
    from smcvs.study.metrics import path_deviation
    assert path_deviation(res.camera[:, :3]) < 1e-3
    # steady chattering band vs eq. 41 (Ts u+ = 1e-3): within the drift term of one step
    band = np.abs(res.phi[-len(res.t) // 4:]).max()
    assert 0.5e-3 <= band <= 2e-3


@pytest.mark.parametrize("ctrl", ["smc-acc-pinv", "smc-jerk-pinv"])
def test_tracking_pinv_translation_error_below_0_7_mm(ctrl):
    res, _ = _run("tracking", ctrl)
    assert res.status == "ok"
    assert np.linalg.norm(res.e[:, :3], axis=1).max() < 7e-4


def test_sliding_and_continuous_are_equivalent_in_the_sliding_phase():
    a, _ = _run("positioning", "smc-acc-pinv", duration=2.0)
    b, _ = _run("positioning", "continuous-vel", duration=2.0)
    rel = np.linalg.norm(a.qd - b.qd, axis=1).max() / np.linalg.norm(b.qd, axis=1).max()
    assert rel < 0.05


def test_run_stops_with_a_clear_status_on_non_finite_commands():
    scenario = scenario_from_dict(get_scenario("positioning"), {"duration": 0.1})
    r = build_run(scenario, "smc-acc-pinv")
    r.plant.lowlevel = lambda u: u * np.nan
    res = simulate(r.controller, r.oracle, r.plant, scenario.ts, scenario.duration)
    assert res.status == "non-finite" and "t =" in res.message


def test_run_stops_when_the_target_leaves_the_workspace():
    # docs/conventions.md sec. 4: the moving target leaves the arm's workspace after about 17 s
    res, _ = _run("tracking", "smc-acc-pinv", duration=25.0, ts=2e-3)
    assert res.status == "left-workspace" and "out of reach" in res.message
    assert 16.0 < res.t[-1] < 20.0


@pytest.mark.parametrize("over,name", [({"ts": 0.0}, "ts"), ({"ts": -1e-3}, "ts"),
                                       ({"Ka": 0.0}, "Ka"), ({"u_plus_pinv": -1}, "u_plus_pinv"),
                                       ({"q0": [0, 1, 2]}, "q0"),
                                       ({"q0": [0, 0, 0, 0, 0, float("nan")]}, "q0"),
                                       ({"duration": float("nan")}, "duration"),
                                       ({"Kj3": 1.0}, "Kj3")])
def test_bad_scenario_values_are_rejected_naming_the_parameter(over, name):
    with pytest.raises(ParameterError) as info:
        scenario_from_dict(get_scenario("positioning"), over)
    assert info.value.name == name
