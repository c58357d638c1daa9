"""Torque-level control of the tracking task on the dynamic KR6 R900 (Sec. 7.4).

Runs are shortened to 1 s (Ts = 1 ms, 5 plant sub-steps a period instead of 10) to keep the
suite fast; the full 15 s runs are in ``smcvs.study.torque.torque_study``. Gravity, Coriolis
and friction are always in the plant and never in eqs. 53/57.
"""

import ast
import inspect

import numpy as np
import pytest

import smcvs.control.torque as torque_module
from smcvs.control.laws import make_controller
from smcvs.control.torque import ComputedTorqueVS, SmcTorque, computed_torque, smc_torque
from smcvs.errors import ParameterError
from smcvs.robot.dynamics import RobotDynamics
from smcvs.scenarios.paper import get_scenario, make_oracle, scenario_from_dict
from smcvs.sim.dynamic_loop import DynamicsBelief, simulate_dynamic
from smcvs.sim.dynamic_plant import DynamicPlant
from smcvs.sim.model_errors import ModelErrors
from smcvs.sim.loop import STATUSES
from smcvs.study.runner import run
from smcvs.study.torque import (TORQUE_CONTROLLERS, build_torque_run, run_torque,
                                sliding_metrics, torque_metrics)

SC = scenario_from_dict(get_scenario("tracking"), {"duration": 1.0})
FAST = {"substeps": 5}


def _kept(summary):
    return summary["status"] == "ok" and summary["sliding"]["sliding_kept"]


def test_eq53_tracks_with_gravity_coriolis_friction_unknown():
    setup = build_torque_run(SC, "smc-torque-pinv", **FAST)
    assert setup.dynamics_belief.nle(setup.q0, np.zeros(6)) is None    # nothing but M_hat
    s, r = run_torque(SC, "smc-torque-pinv", **FAST)
    assert _kept(s)
    # the sliding mode holds inside 2 Ts u+ and the error is bounded by that band
    assert s["sliding"]["phi_max_after_reach"] <= 2 * SC.ts * 15.0
    assert s["max_error_norm"] < 2 * SC.ts * 15.0 and s["max_translation_error"] < 1e-2
    assert s["sliding"]["needed_gain_max"] < 15.0
    assert r.extra["tau"].shape == (1000, 6) and np.all(np.isfinite(r.extra["tau"]))
    # the torque is switching only: it must hold the arm against gravity (~140 N m on A2)
    assert s["torque"]["max_abs_torque_joint"][1] > 140.0
    assert s["torque"]["torque_chattering"] > 100.0
    np.testing.assert_allclose(r.extra["u_plus"], 15.0)


@pytest.mark.parametrize("mass_error", [0.2, -0.2])
def test_eq53_with_inertia_off_by_20_percent(mass_error):
    s, _ = run_torque(SC, "smc-torque-pinv", mass_error=mass_error, **FAST)
    assert _kept(s)
    assert s["sliding"]["gamma"] == pytest.approx(1.0 + mass_error)
    assert s["sliding"]["band"] == pytest.approx(2 * SC.ts * 15.0 * (1 + mass_error))
    assert s["max_error_norm"] < 0.03


def test_computed_torque_acc_smc_converges_like_the_kinematic_plant():
    s, r = run_torque(SC, "smc-acc-pinv-computed-torque", **FAST)
    k, _ = run(SC, "smc-acc-pinv")
    assert _kept(s)
    assert s["sliding"]["band"] == pytest.approx(2 * SC.ts * 0.5)      # the paper's u+ = 0.5
    assert s["max_error_norm"] < 2.0 * k["max_error_norm"]
    assert s["max_error_norm"] < 3e-4


def test_computed_torque_jerk_and_eq57_without_static_friction():
    # the jerk law through computed torque: sliding briefly lost in the first 0.3 s (the wrist's
    # static friction changes within a period while n_hat is held), kept afterwards
    s, _ = run_torque(SC, "smc-jerk-pinv-computed-torque", **FAST)
    assert s["status"] == "ok" and s["sliding"]["kept_second_half"]
    assert s["max_error_norm"] < 2e-3
    s, r = run_torque(SC, "smc-torque-rate-pinv", plant_friction="viscous", **FAST)
    assert _kept(s) and s["max_error_norm"] < 5e-3
    # eq. 57 is integrated: small torque steps, the holding torque at the start
    assert s["torque"]["torque_chattering"] < 1.0
    setup = build_torque_run(SC, "smc-torque-rate-pinv", plant_friction="viscous")
    np.testing.assert_allclose(r.extra["tau"][0], setup.law.tau, atol=1.0)   # tau0 + Ts tau'
    assert abs(setup.law.tau[1]) > 100.0                 # G(q0) on A2


def test_too_small_gain_loses_sliding_and_stops_with_a_status():
    """u+ = 0.05 cannot hold the arm up: it falls, sliding is lost; with a tight speed check
    the loop stops with 'left-workspace' and consistent, truncated records."""
    s, _ = run_torque(SC, "smc-torque-pinv", u_plus=0.05, **FAST)
    assert s["status"] == "ok" and not s["sliding"]["sliding_kept"] and s["max_error_norm"] > 0.1
    setup = build_torque_run(SC, "smc-torque-pinv", u_plus=0.05, **FAST)
    r = simulate_dynamic(setup.law, setup.oracle, setup.plant, SC.ts, SC.duration,
                         speed_factor=0.05)
    assert r.status == "left-workspace" and r.status in STATUSES and "speed" in r.message
    assert 0 < len(r.t) < 1000
    assert r.extra["tau"].shape[0] == len(r.t) == r.extra["u_plus"].shape[0] == r.e.shape[0]


def test_bad_parameters_rejected():
    with pytest.raises(ParameterError):
        run_torque(SC, "smc-acc-pinv")                        # not a torque controller
    with pytest.raises(ParameterError):
        build_torque_run(SC, "smc-torque-pinv", plant_friction="dry")
    with pytest.raises(ParameterError):
        build_torque_run(SC, "smc-torque-rate-pinv", tau0="gravity")
    with pytest.raises(ParameterError):
        build_torque_run(SC, "smc-torque-pinv", errors=ModelErrors(low_level=0.1))
    dyn = RobotDynamics.from_dh()
    with pytest.raises(ParameterError):
        DynamicsBelief(dyn, mass_error=-1.0)
    with pytest.raises(ParameterError):
        DynamicsBelief(dyn, mass_error=1.5, pattern="joint")
    with pytest.raises(ParameterError):
        DynamicsBelief(dyn, nle="coriolis")
    with pytest.raises(ParameterError):
        DynamicsBelief("not a model")
    oracle = make_oracle(SC)
    plant = DynamicPlant(dyn, SC.q0, dt=2e-3)
    with pytest.raises(ParameterError):                       # the torque period must be Ts
        simulate_dynamic(SmcTorque(0.4, 15.0), oracle, plant, 1e-3, 0.01)
    with pytest.raises(ParameterError):
        ComputedTorqueVS(make_controller("smc-vel-pinv", 0.4, 1.9, 0.4, 0.5))
    with pytest.raises(ParameterError):
        ComputedTorqueVS(make_controller("smc-jerk-pinv", 0.4, 1.9, 0.4, 0.5))   # needs ts
    assert set(TORQUE_CONTROLLERS) >= {"smc-torque-pinv", "smc-torque-rate-pinv",
                                       "smc-acc-pinv-computed-torque"}


def test_dynamics_belief_patterns():
    dyn = RobotDynamics.from_dh()
    q = np.array(SC.q0)
    M = dyn.M(q)
    np.testing.assert_allclose(DynamicsBelief(dyn, 0.2).M(q), 1.2 * M)
    Mj = DynamicsBelief(dyn, 0.2, "joint").M(q)
    p = np.array([-1, 1, -1, -1, -1, 1])
    np.testing.assert_allclose(np.diag(Mj), np.diag(M) * (1 + 0.2 * p))
    assert np.linalg.eigvalsh(Mj).min() > 0 and np.allclose(Mj, Mj.T)
    qd = np.full(6, 0.1)
    np.testing.assert_allclose(DynamicsBelief(dyn, nle="full").nle(q, qd), dyn.nle(q, qd))
    np.testing.assert_allclose(DynamicsBelief(dyn, nle="rigid").nle(q, qd),
                               dyn.nle(q, qd) - dyn.friction(qd))
    np.testing.assert_allclose(DynamicsBelief(dyn, nle="gravity").nle(q, qd), dyn.gravity(q))


def test_computed_torque_formulas_and_eq53_equivalence():
    """tau = M q''_c + n; with n = 0 and the acceleration SMC it is eq. 53 itself."""
    rng = np.random.default_rng(3)
    J, A = rng.normal(size=(6, 6)), rng.normal(size=(6, 6))
    M = A @ A.T + 6 * np.eye(6)
    e, ed = rng.normal(size=6), rng.normal(size=6)
    acc = make_controller("smc-acc-pinv", 0.4, 1.9, 0.4, 0.5)
    from smcvs.control.laws import Measurement
    m = Measurement(e=e, J=J, e_dot=ed)
    np.testing.assert_allclose(ComputedTorqueVS(acc).torque(m, M), smc_torque(e, ed, J, M, 0.4, 0.5))
    np.testing.assert_allclose(computed_torque(np.ones(6), M, np.arange(6.0)),
                               M @ np.ones(6) + np.arange(6.0))
    # the transpose option: M J^T, i.e. L_g phi u = -J J^T sign(phi) u+ as the kinematic law
    tau = smc_torque(e, ed, J, M, 0.4, 0.5, inverse="transpose")
    np.testing.assert_allclose(J @ np.linalg.solve(M, tau) * 0.4,
                               -J @ J.T @ np.sign(e + 0.4 * ed) * 0.5)


def test_metrics_helpers():
    t = np.arange(100) * 1e-3
    phi = np.zeros((100, 6))
    phi[::2, 0], phi[1::2, 0] = 2.5e-4, -2.5e-4       # steps of Ts u+: switching, no drift
    m = sliding_metrics(t, phi, 0.5, 1e-3)
    assert m["sliding_kept"] and m["t_reach"] == 0.0 and m["band"] == pytest.approx(1e-3)
    assert m["needed_gain_max"] == pytest.approx(0.0, abs=1e-9)
    phi[60, 1] = 5e-3
    m = sliding_metrics(t, phi, 0.5, 1e-3)
    assert not m["sliding_kept"] and m["t_last_exit"] == pytest.approx(0.06)
    tau = np.zeros((8, 2))
    tau[::2] = 1.0
    tm = torque_metrics(tau, 1e-3)
    assert tm["max_abs_torque"] == 1.0 and tm["torque_chattering"] == 1.0


def test_control_torque_does_not_import_sim():
    tree = ast.parse(inspect.getsource(torque_module))
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not any(part in ("sim", "study", "plots") for nm in names for part in nm.split("."))
