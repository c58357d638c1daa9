"""The compiled torque-level loop (Sec. 7.4; smcvs.sim.fast_dynamic) against the Python reference.

1. The rigid-body kernels (``smcvs.sim._fast_dynamics``) against Pinocchio over random states:
   ``crba``, ``nonLinearEffects``, ``computeGeneralizedGravity``, ``aba`` and the friction.
2. Every case of the torque study (eqs. 53, 57, computed torque, inertia errors, the adaptive
   gain, friction variants, ``tau0``) on a short run: the same status and length, and every
   recorded signal equal within tight tolerances up to the first sample where a sign of
   ``phi`` differs (``M`` and ``n`` are not Pinocchio's bit for bit, so an SMC may part there;
   measured: no sign differs in 300 or 1000 samples of any case).
3. The summary numbers the claims use (``smcvs.study.torque._rows``) from ``run_torque`` with
   both engines agree far inside the committed reference's tolerance (``RTOL`` = 0.25).
4. The speed stop, the fall-back and a deliberate error the criterion
   must catch.
"""

import numpy as np
import pinocchio as pin
import pytest

from smcvs.robot.dynamics import RobotDynamics, load_parameters
from smcvs.scenarios.paper import get_scenario, scenario_from_dict
from smcvs.sim.dynamic_loop import DynamicsBelief, simulate_dynamic
from smcvs.sim.dynamic_plant import DynamicPlant
from smcvs.sim.fast import Unsupported
from smcvs.study.torque import CASES, build_torque_run, run_torque

FD = pytest.importorskip("smcvs.sim._fast_dynamics")
from numba import njit  # noqa: E402

from smcvs.sim import fast_dynamic as F  # noqa: E402

RNG = np.random.default_rng(53)
SHORT = 300
#: |fast - reference| before the first sign difference: joint state and task error are
#: rounding-level (measured <= 1e-14); q'', tau and the command carry the rounding of M and n
#: (~1e-14 relative) times the switching torque (~100 N m) and through the adaptive gain's
#: K_bar = 1e4 (measured <= 3e-8); phi of eq. 57 holds e'' (the target differentiated twice,
#: measured 2e-8)
ATOL = {"q": 1e-10, "qd": 1e-9, "e": 1e-10, "camera": 1e-10, "target": 0.0, "e_dot": 1e-9,
        "phi": 1e-6, "qdd": 1e-5, "command": 1e-5, "tau": 1e-5, "u_plus": 1e-7}


@njit(cache=True)
def _kernels(D, b, q, qd, tau):
    W = FD.new_dyn_workspace()
    M = np.zeros((6, 6))
    n, g = np.zeros(6), np.zeros(6)
    FD.frames(D, b, q, W)
    FD.crba(D, b, W, M)
    FD.bias(D, b, qd, W, True, n)
    FD.bias(D, b, qd, W, False, g)
    x = np.empty(6)
    for i in range(6):
        x[i] = tau[i] - FD.friction(D, b, qd, i) - n[i]
    A = M.copy()
    FD.cholesky_solve(A, x)
    fr = np.array([FD.friction(D, b, qd, i) for i in range(6)])
    sl = np.array([FD.friction_slope(D, b, qd, i) for i in range(6)])
    return M, n, g, x, fr, sl


@pytest.mark.parametrize("payload", [True, False])
def test_rigid_body_kernels_equal_pinocchio(payload):
    params = load_parameters() if payload else load_parameters().with_payload(0.0)
    dyn = RobotDynamics.from_dh(params=params)
    D = F.dynamics_arrays(dyn)[None]
    m, d = dyn.model, dyn.model.createData()
    worst = 0.0
    for _ in range(200):
        q, qd = RNG.uniform(-np.pi, np.pi, 6), RNG.uniform(-3.0, 3.0, 6)
        tau = RNG.uniform(-100.0, 100.0, 6)
        M, n, g, qdd, fr, sl = _kernels(D, 0, q, qd, tau)
        refs = (dyn.M(q), pin.nonLinearEffects(m, d, q, qd).copy(),
                pin.computeGeneralizedGravity(m, d, q).copy(),
                dyn.forward_dynamics(q, qd, tau), dyn.friction(qd), dyn._friction_slope(qd))
        for got, ref in zip((M, n, g, qdd, fr, sl), refs):
            err = np.abs(got - ref).max() / max(1.0, np.abs(ref).max())
            worst = max(worst, err)
    assert worst < 1e-10           # measured 5e-15
    # and the rnea identity M qdd + n = tau - friction that the plant integrates
    q, qd, a = RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6)
    M, n, *_ = _kernels(D, 0, q, qd, np.zeros(6))
    np.testing.assert_allclose(M @ a + n, pin.rnea(m, d, q, qd, a), rtol=0, atol=1e-10)


def test_a_model_other_than_a_revolute_chain_is_unsupported():
    model = pin.buildSampleModelManipulator()
    with pytest.raises(Unsupported):
        F.dynamics_arrays(RobotDynamics(model))


def _pair(sc, controller, options, mutate=None):
    opts = dict(options)
    mass = opts.pop("mass_error", 0.0)
    out = []
    for fast in (True, False):
        s = build_torque_run(sc, controller, mass_error=mass, **opts)
        dbel = s.dynamics_belief
        if fast and mutate is not None:
            dbel = mutate(s)
        sim = F.simulate_dynamic_fast if fast else simulate_dynamic
        out.append(sim(s.law, s.oracle, s.plant, sc.ts, sc.duration, dynamics_belief=dbel,
                       belief=s.belief, qdd0=s.qdd0))
    return out


def _signals(r):
    sig = {k: getattr(r, k) for k in ("q", "qd", "qdd", "e", "phi", "command", "camera",
                                      "target", "e_dot")}
    sig.update(tau=r.extra["tau"], u_plus=r.extra["u_plus"])
    return sig


def _first_sign_difference(a, b):
    d = np.flatnonzero(np.any(np.sign(a.phi) != np.sign(b.phi), axis=1))
    return int(d[0]) if len(d) else len(a.t)


def _short():
    return scenario_from_dict(get_scenario("tracking"), {"duration": SHORT * 1e-3})


@pytest.mark.parametrize("name,controller,options", CASES, ids=[c[0] for c in CASES])
def test_every_torque_case_agrees_with_the_reference_loop(name, controller, options):
    a, b = _pair(_short(), controller, options)
    assert (a.status, a.message, a.reason) == (b.status, b.message, b.reason) == ("ok", "", "")
    assert np.array_equal(a.t, b.t) and a.extra["engine"] == "fast"
    assert a.extra["dynamics_belief"] == b.extra["dynamics_belief"]
    k = _first_sign_difference(a, b)
    assert k >= SHORT // 2            # measured: the whole run
    ga, gb = _signals(a), _signals(b)
    for key, tol in ATOL.items():
        assert ga[key].shape == gb[key].shape, key
        err = np.abs(ga[key][:k] - gb[key][:k]).max(initial=0.0)
        assert err <= tol, f"{name}: {key}: max |fast - reference| = {err:.3g} (k* = {k})"


def test_the_criterion_catches_an_inertia_error_of_a_tenth_of_a_percent():
    def wrong(s):
        return DynamicsBelief(s.dynamics_belief.model, 1e-3)
    a, b = _pair(_short(), "smc-torque-pinv", {}, mutate=wrong)
    k = _first_sign_difference(a, b)
    worst = max(np.abs(a.extra["tau"][:k] - b.extra["tau"][:k]).max(),
                np.abs(a.q[:k] - b.q[:k]).max() * 1e5)
    assert worst > 10 * ATOL["tau"]


#: the numbers of the claims (study.torque._rows / _describe) from each engine's summary
def _numbers(s):
    sl, tq = s["sliding"], s["torque"]
    return {"max_error_norm": s["max_error_norm"], "max_translation_error":
            s["max_translation_error"], "phi_band": s["phi_band"],
            "phi_max_after_reach": sl.get("phi_max_after_reach"),
            "torque_chattering": tq["torque_chattering"],
            "max_abs_torque": tq["max_abs_torque"]}


@pytest.mark.parametrize("name,controller,options",
                         [c for c in CASES if c[0] in ("eq53-gravity-unknown", "eq53-adaptive",
                                                       "eq57-no-coulomb", "ct-acc-exact")],
                         ids=lambda x: x if isinstance(x, str) else "")
def test_run_torque_numbers_agree_with_the_reference_engine(name, controller, options):
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 1.0})
    opts = dict(options)
    mass = opts.pop("mass_error", 0.0)
    sf, rf = run_torque(sc, controller, mass_error=mass, **opts)
    sr, rr = run_torque(sc, controller, mass_error=mass, engine="reference", **opts)
    assert (sf["engine"], sr["engine"]) == ("fast", "reference")
    assert sf["status"] == sr["status"]
    assert sf["sliding"]["sliding_kept"] == sr["sliding"]["sliding_kept"]
    nf, nr = _numbers(sf), _numbers(sr)
    for key in nr:
        # the claims' tolerance is 0.25 relative; measured agreement ~1e-12 over 1 s
        assert nf[key] == pytest.approx(nr[key], rel=1e-3), key


def test_stops_agree_with_the_reference():
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 1.0})
    # u+ = 0.05 cannot hold the arm up: with a tight speed check both stop at the same sample
    runs = []
    for sim in (F.simulate_dynamic_fast, simulate_dynamic):
        s = build_torque_run(sc, "smc-torque-pinv", u_plus=0.05, substeps=5)
        runs.append(sim(s.law, s.oracle, s.plant, sc.ts, sc.duration, speed_factor=0.05))
    a, b = runs
    assert a.status == b.status == "left-workspace" and a.message == b.message
    assert 0 < len(a.t) == len(b.t) < 1000 and a.extra["tau"].shape == (len(a.t), 6)


def test_unsupported_runs_fall_back_to_the_reference():
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 0.02})
    s = build_torque_run(sc, "smc-torque-pinv")
    rk4 = DynamicPlant(s.plant.dynamics, s.q0, dt=sc.ts, method="rk4")
    ok, why = F.supported_dynamic(s.law, s.oracle, rk4)
    assert not ok and "semi-implicit" in why
    with pytest.raises(Unsupported):
        F.simulate_dynamic_fast(s.law, s.oracle, rk4, sc.ts, sc.duration)
    s2, _ = run_torque(sc, "smc-torque-pinv", engine="reference")
    assert s2["engine"] == "reference" and "engine_note" not in s2


def test_summary_limit_flags_see_a_single_sample_outside():
    """summarize checks the joint and speed limits over all rows in one call (the per-row loop
    cost as much as the compiled torque loop); one sample outside must still turn them False."""
    from smcvs.study.metrics import summarize
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 0.05})
    s = build_torque_run(sc, "smc-torque-pinv")
    r = F.simulate_dynamic_fast(s.law, s.oracle, s.plant, sc.ts, sc.duration,
                                dynamics_belief=s.dynamics_belief)
    robot = s.oracle.task.robot
    ok = summarize(r, s, robot)
    assert ok["joint_limits_respected"] and ok["joint_speed_limits_respected"]
    r.q[17, 2] = robot.qlim[1][2] + 1e-9
    r.qd[23, 4] = -1.000001 * robot.qd_max[4]
    bad = summarize(r, s, robot)
    assert not bad["joint_limits_respected"] and not bad["joint_speed_limits_respected"]
