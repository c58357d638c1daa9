"""The fast path's closed-form second-order terms (``smcvs.sim._fast_rates``, eq. 4) against
independent references: Richardson-extrapolated central differences of the reference path's own
functions (``PBVSTask.jacobian``, ``ModelBelief.jacobian``, ``PBVSTask.feature`` at
``TaskOracle.desired_pose(t)``, ``DHRobot.jacobe``, ``interaction_thetau``).

Richardson's table (steps ``h0 / 2^k``, three or four levels) removes the truncation terms up
to ``h^4`` or ``h^6``; what is left is rounding, ``~eps / h`` (``eps / h^2`` for the second
difference in t): about 1e-12 relative in q and 1e-11 in t here. Measured at the random
configurations below (every modelling error of Sec. 10.3, both tasks), the closed forms agree
with it to at most 1.6e-12 relative for ``J_s' q'`` (truth and belief), 2.3e-12 for ``de/dt``
and 2.7e-11 for ``de'/dt = 2 l_qt q' + l_tt`` (asserted: :data:`RTOL` = 1e-9), while the
reference's central differences (``derivatives="difference"``: steps 1e-6 rad and ``h_t`` =
1e-4 s) are off by up to 8.4e-10 (``J_s' q'``: rounding, ``eps |J| / 1e-6``), 1.8e-9 (``de/dt``:
truncation, ``h_t^2 / 6 |d^3e/dt^3|``) and 6.8e-7 (``de'/dt``: the second difference's rounding,
``eps |e| / h_t^2``). The closed forms are the more accurate; the reference's error is what
tests/test_fast.py's equivalence tolerances absorb.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcvs.scenarios.paper import build_run, get_scenario
from smcvs.sim import _fast_kernels as K
from smcvs.sim import _fast_rates as R
from smcvs.sim import _fast_target as T
from smcvs.sim import fast
from smcvs.sim.model_errors import ModelBelief, ModelErrors
from smcvs.sim.targets import ellipsoidal_compact_pose
from smcvs.spatial import inv
from smcvs.vision.pbvs import interaction_thetau

#: closed form vs Richardson, norm-wise relative (measured: <= 1e-11)
RTOL = 1e-9
#: one non-zero magnitude per error of the belief (Sec. 10.3 / Fig. 12 values) and all at once
ERRORS = [{}, {"camera-translation": 0.02}, {"camera-rotation": 0.2}, {"dh": 0.1},
          {"joint": 0.1}, {"jacobian": 0.1},
          {"camera-translation": 0.02, "camera-rotation": 0.2, "dh": 0.1, "joint": 0.1,
           "jacobian": 0.05, "target-motion": 0.2}]


def richardson(f, h0, second=False, levels=4):
    """``f'(0)`` (``f''(0)`` with ``second``) by central differences at ``h0 / 2^k``,
    Richardson-extrapolated (even error series in h)."""
    f0 = f(0.0) if second else None
    table = []
    for k in range(levels):
        h = h0 / 2 ** k
        d = (f(h) - 2 * f0 + f(-h)) / h ** 2 if second else (f(h) - f(-h)) / (2 * h)
        row = [np.asarray(d, dtype=float)]
        for j in range(1, k + 1):
            row.append(row[j - 1] + (row[j - 1] - table[k - 1][j - 1]) / (4 ** j - 1))
        table.append(row)
    return table[-1][-1]


def rel(a, b, floor=0.0):
    """``max |a - b| / max(max |b|, floor)``."""
    return float(np.max(np.abs(np.asarray(a) - b)) / max(np.max(np.abs(b)), floor))


def kernel_state(setup, q, qd, qdd, t, derivatives):
    """The fast path's oracle and belief at ``(q, q', q'', t)``: the workspace's vectors."""
    m = fast.fast_model(setup, 1e-3, derivatives=derivatives)
    M3, M4, M6, V = K.new_workspace(m.mats, m.cve, m.jepp, m.vecs)
    V[K.V_Q], V[K.V_QD], V[K.V_QDD] = q, qd, qdd
    K.oracle_eval(t, m.ip, m.fp, m.dh, M3, M4, M6, V)
    K.belief_eval(m.ip, m.fp, m.dh, M3, M4, M6, V)
    return {k: V[getattr(K, "V_" + k)].copy() for k in ("JDQ", "DEDT", "DDEDT", "JDQB")}


def references(setup, q, qd, t):
    """Richardson references of ``J_s' q'`` (truth and belief) and of the target partials."""
    oracle, belief = setup.oracle, setup.belief
    task = oracle.task
    fmcs = oracle.desired_pose(t)
    # a joint step of 0.005 rad: the belief's |J| (Jacobian error) has a kink where an entry
    # of J crosses 0, which the steps must not straddle (0.02 rad does at one configuration)
    h = 0.005 / np.linalg.norm(qd)
    out = {"JDQ": richardson(lambda s: task.jacobian(q + s * qd, fmcs) @ qd, h)}
    model = isinstance(belief, ModelBelief)  # else the ideal belief: the truth's own
    out["JDQB"] = out["JDQ"] if not model else richardson(
        lambda s: belief.jacobian(q + s * qd, fmcs) @ qd, h)
    if oracle.target.moving:
        feat = lambda s: task.feature(q, oracle.desired_pose(t + s)).s  # noqa: E731
        # steps 0.08 / 2^k s, three levels: the second difference's rounding, eps |s| / h^2,
        # is then ~1e-11 relative (smaller steps: 1e-9 at h0 = 0.02, four levels)
        out["DEDT"] = richardson(feat, 0.08, levels=3)
        l_tt = richardson(feat, 0.08, second=True, levels=3)
        l_qt = richardson(lambda s: task.jacobian(q, oracle.desired_pose(t + s)) @ qd, 0.08,
                          levels=3)
        out["DDEDT"] = 2.0 * l_qt + l_tt
    return out


def _configurations(name, n, seed):
    rng = np.random.default_rng(seed)
    q0 = build_run(get_scenario(name), "smc-jerk-pinv").plant.q
    return [(q0 + 0.3 * rng.standard_normal(6), rng.standard_normal(6),
             rng.standard_normal(6), float(rng.uniform(0.0, 10.0))) for _ in range(n)]


@pytest.mark.parametrize("name", ["positioning", "tracking"])
@pytest.mark.parametrize("errors", ERRORS, ids=lambda e: "+".join(e) or "none")
def test_closed_forms_match_richardson_differences_of_the_reference(name, errors):
    setup = build_run(get_scenario(name), "smc-jerk-pinv", errors=ModelErrors.from_mapping(errors))
    worst = {}
    for q, qd, qdd, t in _configurations(name, 3, seed=len(errors)):
        got = kernel_state(setup, q, qd, qdd, t, "analytic")
        ref = references(setup, q, qd, t)
        for k, r in ref.items():
            worst[k] = max(worst.get(k, 0.0), rel(got[k], r))
        if not setup.oracle.target.moving:
            assert np.all(got["DEDT"] == 0.0) and np.all(got["DDEDT"] == 0.0)
    assert max(worst.values()) < RTOL, worst


@pytest.mark.parametrize("name", ["positioning", "tracking"])
def test_the_closed_forms_are_closer_than_the_references_differences(name):
    """Where the two disagree, the closed form is the accurate one (module notes)."""
    errors = ERRORS[-1]
    setup = build_run(get_scenario(name), "smc-jerk-pinv", errors=ModelErrors.from_mapping(errors))
    worst = {"analytic": {}, "difference": {}}
    for q, qd, qdd, t in _configurations(name, 4, seed=7):
        ref = references(setup, q, qd, t)
        for how in worst:
            got = kernel_state(setup, q, qd, qdd, t, how)
            for k, r in ref.items():
                worst[how][k] = max(worst[how].get(k, 0.0), rel(got[k], r))
    for k in worst["analytic"]:
        assert worst["analytic"][k] < worst["difference"][k] / 10, (k, worst)
    assert worst["difference"]["JDQ"] > 1e-11   # the reference's rounding, eps |J| / 1e-6


def test_the_chain_rate_is_the_derivative_of_eje():
    """``eJe q'`` and ``eJe' q'`` (and the matrix ``eJe'``) of the chain recursion against
    ``DHRobot.jacobe`` and its Richardson derivative along q'."""
    setup = build_run(get_scenario("positioning"), "smc-jerk-pinv")
    m = fast.fast_model(setup, 1e-3)
    robot = setup.oracle.task.robot
    for q, qd, _, _ in _configurations("positioning", 3, seed=3):
        M3, M4, M6, V = K.new_workspace(m.mats, m.cve, m.jepp, m.vecs)
        V[K.V_Q], V[K.V_QD] = q, qd
        K.kinematics(V, K.V_Q, m.dh, K.DH_TRUE, M4, M6, K.M4_FMC, K.M6_EJE, True, True)
        R.chain_rates(V, K.V_QD, M4, K.V_NU, K.V_NUD)
        R.chain_jacobian_rate(V, K.V_QD, M4, M6, K.M6_EJED)
        np.testing.assert_allclose(V[K.V_NU], robot.jacobe(q) @ qd, rtol=0, atol=1e-14)
        h = 0.02 / np.linalg.norm(qd)
        jd = richardson(lambda s: robot.jacobe(q + s * qd), h)
        assert rel(V[K.V_NUD], jd @ qd) < 1e-11
        assert rel(M6[K.M6_EJED], jd) < 1e-11


@pytest.mark.parametrize("theta", [0.0, 1e-9, 1e-4, 0.1, 0.2499, 0.2501, 1.0, 2.5, 3.1])
def test_the_interaction_rate_on_both_sides_of_the_series(theta):
    """``L_thetau x`` and ``L_thetau'[a] b`` of ``ltheta``/``ltheta_rate`` against
    ``interaction_thetau`` and its Richardson derivative along ``a``, for angles on both sides
    of :data:`~smcvs.sim._fast_rates.THETA_SERIES` and near pi."""
    rng = np.random.default_rng(int(theta * 1000))
    u = rng.standard_normal(3)
    v = theta * u / np.linalg.norm(u)
    a, b, x = rng.standard_normal((3, 3))
    f, g = R.ltheta_coefficients(*v)
    np.testing.assert_allclose(R.ltheta(*v, f, *x), interaction_thetau(v) @ x, rtol=0,
                               atol=1e-15 * np.linalg.norm(x))
    if theta <= 1e-4:  # the reference's (1 - sinc / sinc^2) is rounding noise there (2e-10
        # relative in its derivative at 1e-4): the first order in v of L = I + [v]x / 2 +
        # [v]x^2 / 12 + O(theta^4), off by ~theta^2 / 360
        ref = 0.5 * np.cross(a, b) + (np.cross(a, np.cross(v, b))
                                      + np.cross(v, np.cross(a, b))) / 12.0
    else:
        h = min(0.01, theta / 10)
        ref = richardson(lambda s: interaction_thetau(v + s * a) @ b, h)
    assert rel(R.ltheta_rate(*v, f, g, *a, *b), ref) < 1e-10


def test_the_target_twist_is_the_derivative_of_the_desired_pose():
    """``[v*; w*]`` and its rate (``target_twist``) against Richardson differences of
    ``inv(F_M_C*(t)) F_M_C*(t + s)`` (the body twist of ``C*``), and the compact pose's rates
    against those of ``ellipsoidal_compact_pose``."""
    setup = build_run(get_scenario("tracking"), "smc-jerk-pinv")
    oracle = setup.oracle
    m = fast.fast_model(setup, 1e-3)
    M3, M4, M6, V = K.new_workspace(m.mats, m.cve, m.jepp, m.vecs)

    def twist(t0, s):  # the body twist of C* at t0 + s, from a derivative of the pose at t0 + s
        A = oracle.desired_pose(t0 + s)
        dA = richardson(lambda r: oracle.desired_pose(t0 + s + r), 0.08)
        X = inv(A) @ dA
        return np.array([X[0, 3], X[1, 3], X[2, 3], X[2, 1], X[0, 2], X[1, 0]])

    for t in (0.0, 0.3, 2.0, 7.5):
        T.desired_pose(m.ip, t, M3, M4, K.M4_FMCS)
        np.testing.assert_array_equal(M4[K.M4_FMCS], oracle.desired_pose(t))
        T.target_twist(t, M4, V, K.V_TW, K.V_TWD)
        # relative to 0.01 (m/s, rad/s and their rates) at t = 0, where the motion starts at rest
        assert rel(V[K.V_TW], twist(t, 0.0), 0.01) < 1e-11
        # (a difference of differences: its rounding, eps / (0.02 * 0.01), ~1e-11 here)
        assert rel(V[K.V_TWD], richardson(lambda s: twist(t, s), 0.08, levels=3), 0.01) < 2e-9
        d1, d2 = T.ellipsoidal_compact_rates(t)
        f = lambda s: np.array(ellipsoidal_compact_pose(t + s))  # noqa: E731
        assert rel(d1, richardson(f, 0.08), 0.01) < 1e-11
        assert rel(d2, richardson(f, 0.08, second=True, levels=3), 0.01) < 1e-10


def test_the_option_is_checked_and_follows_the_pseudoinverse():
    setup = build_run(get_scenario("tracking"), "smc-jerk-pinv")
    assert fast.fast_model(setup, 1e-3).ip[K.I_DERIV] == K.ANALYTIC
    assert fast.fast_model(setup, 1e-3, pinv="lapack").ip[K.I_DERIV] == K.DIFFERENCE
    assert fast.fast_model(setup, 1e-3, pinv="lapack",
                           derivatives="analytic").ip[K.I_DERIV] == K.ANALYTIC
    assert fast.fast_model(setup, 1e-3, derivatives="difference").ip[K.I_DERIV] == K.DIFFERENCE
    with pytest.raises(Exception, match="derivatives"):
        fast.fast_model(setup, 1e-3, derivatives="spline")
