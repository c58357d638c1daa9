"""Modelling errors of Sec. 10.3: the printed patterns, and only the controller's model moves."""

import numpy as np
import pytest

import smcvs
from smcvs.errors import ParameterError
from smcvs.scenarios import build_run, get_scenario, scenario_from_dict
from smcvs.sim.model_errors import ERROR_NAMES, ModelErrors, P_JOINT, parse_error
from smcvs.sim.loop import simulate
from smcvs.spatial import matrix_to_pose, pose_to_matrix


def test_low_level_readings_eq59_60():
    u = np.array([1.0, -2.0, 3.0, -4.0, 5.0, -6.0])
    hook = ModelErrors(low_level=0.2).lowlevel()
    assert np.allclose(hook(u), u + 0.2 * P_JOINT * np.abs(u))
    assert np.allclose(hook(u), [0.8, -1.6, 2.4, -4.8, 4.0, -4.8])
    gain = ModelErrors(low_level_gain=0.2).lowlevel()
    assert np.allclose(gain(u), [0.8, -2.4, 2.4, -3.2, 4.0, -7.2])
    assert ModelErrors().lowlevel() is None


def test_target_motion_eq61():
    x = np.array([0.1, -0.1, 0.2, -0.2, 0.3, -0.3])
    assert np.allclose(ModelErrors(target_motion=0.4).corrupt_target_motion(x),
                       x + 0.4 * P_JOINT * np.abs(x))


def test_camera_eq62_and_dh_eq63_and_joint_eq64():
    err = ModelErrors(camera_translation=0.05, camera_rotation=0.35, dh=0.2, joint=0.175)
    cMe = pose_to_matrix([0, 0.07, -0.05, 0, 0, -np.pi / 2])
    p = matrix_to_pose(err.model_cMe(cMe))
    assert np.allclose(p, [0.05, 0.07 - 0.05, -0.05 + 0.05, 0.35, -0.35, -np.pi / 2 - 0.35])
    robot = smcvs.KukaKR6R900()
    m = err.model_robot(robot)
    assert np.allclose(m.d, [-0.48, 0, 0, -0.504, 0, -0.064])
    assert np.allclose(m.a, [0.02, -0.364, -0.042, 0, 0, 0])
    assert np.allclose(m.alpha, robot.alpha) and np.allclose(robot.d[0], -0.4)  # truth intact
    assert np.allclose(err.model_q(np.zeros(6)), 0.175 * P_JOINT)


def test_jacobian_error_pattern():
    J = np.arange(36.0).reshape(6, 6) - 10
    Jh = ModelErrors(jacobian=0.3).corrupt_jacobian(J)
    assert np.allclose(Jh, J + 0.3 * np.outer(P_JOINT, P_JOINT) * np.abs(J))


class ZeroController:
    order = "acc"
    needs_second_order = True

    def command(self, m):
        self.seen.append(m.J.copy())
        return np.zeros(6)

    def phi(self, m):
        return m.e


@pytest.mark.parametrize("name", list(ERROR_NAMES))
def test_each_error_changes_only_the_controllers_model(name):
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 0.3})
    runs = []
    for errors in (ModelErrors(), ModelErrors.from_mapping({name: 0.2})):
        setup = build_run(sc, "smc-acc-pinv", errors=errors)
        setup.plant.qd[:] = 0.05  # a moving arm, so that velocity-dependent terms matter
        ctrl = ZeroController()
        ctrl.seen = []
        res = simulate(ctrl, setup.oracle, setup.plant, sc.ts, sc.duration, belief=setup.belief)
        runs.append((res, ctrl.seen))
    (a, seen_a), (b, seen_b) = runs
    assert np.array_equal(a.q, b.q) and np.array_equal(a.e, b.e)  # the plant and e are exact
    if name not in ("low-level", "low-level-gain", "target-motion"):
        assert not np.allclose(seen_a[-1], seen_b[-1])  # but the controller's J_s moved


def test_errors_are_recorded_and_parsed():
    assert parse_error("low-level=20%") == ("low-level", pytest.approx(0.2))
    assert parse_error("joint=0.175") == ("joint", 0.175)
    for bad in ("low-level", "snow=0.1", "dh=abc"):
        with pytest.raises(ParameterError, match="--error"):
            parse_error(bad)
    with pytest.raises(ParameterError, match="dh"):
        ModelErrors(dh=-0.1)
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 0.01})
    setup = build_run(sc, "continuous-vel", errors=ModelErrors(dh=0.1, joint=0.1))
    assert setup.parameters["errors"] == {"dh": 0.1, "joint": 0.1}


def test_continuous_law_is_hurt_and_smc_pinv_is_not():
    # Sec. 10.3 in miniature (4 s of the tracking task): continuous-vel grows by >2 orders under
    # a 20 % DH error ... at 4 s it already exceeds 100x its ideal error; the J+ SMC stays close.
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 4.0})
    out = {}
    for c in ("continuous-vel", "smc-acc-pinv"):
        for tag, err in (("ideal", ModelErrors()), ("dh", ModelErrors(dh=0.2))):
            s = build_run(sc, c, errors=err)
            r = simulate(s.controller, s.oracle, s.plant, sc.ts, sc.duration, belief=s.belief)
            out[c, tag] = np.linalg.norm(r.e, axis=1).max()
    assert out["continuous-vel", "dh"] > 100 * out["continuous-vel", "ideal"]
    assert out["smc-acc-pinv", "dh"] < 3 * out["smc-acc-pinv", "ideal"]
