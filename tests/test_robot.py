import numpy as np
import pytest

import smcvs
from smcvs.errors import ParameterError
from smcvs.spatial import matrix_to_pose, pose_to_matrix, thetau

ROBOT = smcvs.KukaKR6R900()


def _pose_error(T, p):
    T_ref = pose_to_matrix(p)
    dt = np.linalg.norm(T[:3, 3] - T_ref[:3, 3])
    dr = np.linalg.norm(thetau(T_ref[:3, :3].T @ T[:3, :3]))
    return dt, dr


def test_fk_matches_the_papers_positioning_test_vector():
    # Sec. 9.1 iii; q printed to 0.01 rad, so about 5 mm / 4 mrad (docs/conventions.md sec. 4)
    T = ROBOT.fkine([0, -0.82, 0.79, -0.35, -1.57, -2.09])
    dt, dr = _pose_error(T, [0.755, 0.027, 0.564, -2.7923, -0.0250, 2.1038])
    assert dt <= 6e-3 and dr <= 5e-3


def test_fk_matches_the_papers_tracking_test_vector():
    # Sec. 10.1 ii: about 0.3 mm / 1 mrad
    T = ROBOT.fkine([0, 0.17, -1.22, 0, -0.52, -1.57])
    dt, dr = _pose_error(T, [0.652, 0, 0.63, np.pi, 0, np.pi / 2])
    assert dt <= 5e-4 and dr <= 2e-3


def test_home_posture_and_limits_convention():
    # With the offsets, KUKA's home A2 = -90 deg, A3 = +90 deg: the upper arm is vertical
    # (hanging from the ceiling) and the forearm horizontal.
    q = np.array([0, -np.pi / 2, np.pi / 2, 0, 0, 0])
    T = ROBOT.fkine_all(q)
    upper = T[2][:3, 3] - T[1][:3, 3]  # axis 2 -> axis 3
    assert np.allclose(upper, [0, 0, -0.455], atol=1e-12)  # hangs straight down
    fore = T[4][:3, 3] - T[3][:3, 3]  # forearm, axis 3 offset -> wrist centre
    assert np.allclose(fore, [0.420, 0, 0], atol=1e-12)  # horizontal, pointing forward
    assert ROBOT.within_limits(q)
    assert ROBOT.within_limits([0, -0.82, 0.79, -0.35, -1.57, -2.09])
    assert not ROBOT.within_limits([0, 1.0, 0, 0, 0, 0])  # A2 upper limit is +45 deg
    assert ROBOT.within_speed_limits(np.deg2rad([359, 0, 0, 0, 0, 0]))
    assert not ROBOT.within_speed_limits(np.deg2rad([0, 301, 0, 0, 0, 0]))


def _fd(f, q, h=1e-6):
    cols = []
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = h
        cols.append((f(q + dq) - f(q - dq)) / (2 * h))
    return np.stack(cols, axis=-1)


def _twist_fd(q, h=1e-6):
    """Finite-difference geometric Jacobian in the world frame."""
    T0 = ROBOT.fkine(q)
    J = np.empty((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        Tp, Tm = ROBOT.fkine(q + dq), ROBOT.fkine(q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T0[:3, :3].T
        J[3:, i] = [dR[2, 1], dR[0, 2], dR[1, 0]]
    return J


@pytest.mark.parametrize("seed", range(25))
def test_jacobians_match_finite_differences(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.5, 2.5, 6)
    qd = rng.normal(size=6)
    J0 = ROBOT.jacob0(q)
    assert np.allclose(J0, _twist_fd(q), atol=1e-6)
    R = ROBOT.fkine(q)[:3, :3]
    Je = ROBOT.jacobe(q)
    assert np.allclose(Je[:3], R.T @ J0[:3]) and np.allclose(Je[3:], R.T @ J0[3:])
    h = 1e-6
    assert np.allclose(ROBOT.jacob0_dot(q, qd),
                       (ROBOT.jacob0(q + h * qd) - ROBOT.jacob0(q - h * qd)) / (2 * h), atol=1e-6)
    assert np.allclose(ROBOT.jacobe_dot(q, qd),
                       (ROBOT.jacobe(q + h * qd) - ROBOT.jacobe(q - h * qd)) / (2 * h), atol=1e-6)


def test_fk_and_jacobe_agree_with_the_robotics_toolbox():
    rtb = pytest.importorskip("roboticstoolbox")
    from spatialmath import SE3
    from smcvs.robot.kuka import BASE_HEIGHT, DH_A, DH_ALPHA, DH_D, DH_OFFSET
    links = [rtb.RevoluteDH(d=DH_D[i], a=DH_A[i], alpha=DH_ALPHA[i], offset=DH_OFFSET[i])
             for i in range(6)]
    ref = rtb.DHRobot(links, base=SE3(0, 0, BASE_HEIGHT))
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-3, 3, 6)
        assert np.allclose(ref.fkine(q).A, ROBOT.fkine(q), atol=1e-12)
        assert np.allclose(ref.jacobe(q), ROBOT.jacobe(q), atol=1e-12)
        assert np.allclose(ref.jacob0(q), ROBOT.jacob0(q), atol=1e-12)


@pytest.mark.parametrize("bad", [[0, 0, 0], [0, 0, 0, 0, 0, np.nan], "abc", [[0] * 6]])
def test_bad_q_is_rejected_with_the_parameter_name(bad):
    with pytest.raises(ParameterError, match="q"):
        ROBOT.fkine(bad)


def test_limit_checks_of_a_recorded_run_equal_the_row_by_row_checks():
    rng = np.random.default_rng(3)
    lo, hi = ROBOT.qlim
    q = rng.uniform(lo, hi, size=(200, 6))
    qd = rng.uniform(-0.9, 0.9, size=(200, 6)) * ROBOT.qd_max
    assert ROBOT.within_limits(q) and ROBOT.within_speed_limits(qd)
    for k, j in ((17, 1), (199, 5)):
        bad_q, bad_qd = q.copy(), qd.copy()
        bad_q[k, j] = hi[j] + 1e-9
        bad_qd[k, j] = -1.0001 * ROBOT.qd_max[j]
        assert not ROBOT.within_limits(bad_q)
        assert not ROBOT.within_speed_limits(bad_qd)
        assert ROBOT.within_limits(bad_q) == all(ROBOT.within_limits(r) for r in bad_q)
    q[5, 2] = np.nan
    assert not ROBOT.within_limits(q)
