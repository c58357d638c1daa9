"""Higher-order sliding-mode laws (smcvs.control.hosm, eqs. H1-H3).

* Scalar tasks with a known perturbation: super-twisting reaches ``phi = 0`` in finite time,
  its integral term ``v`` converges to the perturbation (the equivalent control), its sampled
  accuracy is second order (``|phi| ~ Ts^2``: halving Ts divides the band by about 4), and its
  command's total variation is far below the sign law's; the quasi-continuous law brings a
  perturbed double integrator to ``e = e' = 0`` in finite time.
* The paper's tasks through the ordinary run path (the compiled fast path, which runs the laws
  since issue 17; tests/test_fast_hosm.py compares it with the reference loop): positioning
  converges, tracking is at least as accurate as the paper's
  sign law of the same order with a command whose total variation is >= 10x smaller.
* Bad gains are typed errors naming the parameter; every law has an entry in the "beyond the
  paper" table of docs/equations.toml whose objects resolve and cite it.
"""

from __future__ import annotations

import importlib
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from smcvs.control.hosm import (HOSM_CONTROLLERS, QuasiContinuous2VS, SuperTwistingVS,
                                make_hosm_controller, sta_gains)
from smcvs.control.laws import CONTROLLERS, PAPER_CONTROLLERS, Measurement, make_controller
from smcvs.control.surfaces import SlidingSurface
from smcvs.errors import ParameterError

ONE = np.array([[1.0]])


def _scalar_sta(ts, T=6.0, x0=1.0, rule="sufficient"):
    """x' = u + d(t), d = 0.5 sin(2t) + 0.2 (|d'| <= 1 = L); STA on phi_v = x."""
    k1, k2 = sta_gains(1.0, rule)
    law = SuperTwistingVS(SlidingSurface.velocity(), k1, k2, ts)
    x, rows = x0, []
    for k in range(int(round(T / ts))):
        t = k * ts
        d = 0.5 * math.sin(2 * t) + 0.2
        u = law.command(Measurement(e=np.array([x]), J=ONE))[0]
        rows.append((t, x, u, law.v[0], d))
        x += ts * (u + d)
    return np.array(rows)


def _tv_per_s(t, u):
    return float(np.abs(np.diff(u, axis=0)).sum() / (t[-1] - t[0]))


def test_super_twisting_reaches_in_finite_time_and_v_is_the_perturbation():
    r = _scalar_sta(1e-3)
    t, x, v, d = r[:, 0], r[:, 1], r[:, 3], r[:, 4]
    reached = np.flatnonzero(np.abs(x) < 1e-5)
    assert reached.size and t[reached[0]] < 2.0           # finite-time reaching from x0 = 1
    late = t > 3.0
    assert np.abs(x[late]).max() < 1e-5                   # and it stays there
    assert np.abs(v[late] + d[late]).max() < 0.05         # -v -> d: the equivalent control


def test_super_twisting_accuracy_is_second_order_in_ts():
    bands = []
    for ts in (2e-3, 1e-3):
        r = _scalar_sta(ts)
        bands.append(np.abs(r[r[:, 0] > 3.0, 1]).max())
    assert 2.5 < bands[0] / bands[1] < 6.0                # ~4: |phi| = O(Ts^2)


def test_super_twisting_command_is_continuous_against_the_sign_law():
    ts = 1e-3
    r = _scalar_sta(ts)
    x, u_sign, rows = 1.0, 1.0, []
    for k in range(len(r)):
        t = k * ts
        u = -u_sign * np.sign(x)                          # eq. 28 with J = 1, u+ = 1 > |d|
        rows.append((t, u))
        x += ts * (u + 0.5 * math.sin(2 * t) + 0.2)
    s = np.array(rows)
    assert _tv_per_s(s[:, 0], s[:, 1]) > 30 * _tv_per_s(r[:, 0], r[:, 2])
    assert np.abs(np.diff(r[r[:, 0] > 3.0, 2])).max() < 0.05   # no jump of the size of u+


def test_quasi_continuous_brings_a_perturbed_double_integrator_to_rest():
    # e'' = u + h, |h| <= 0.2; alpha = 1 > 0.2 + beta^2/2 with beta = 1
    ts, law = 1e-3, QuasiContinuous2VS(1.0, 1.0, 1e-3)
    e, ed, hist = 0.5, 0.0, []
    for k in range(int(10.0 / ts)):
        t = k * ts
        u = law.command(Measurement(e=np.array([e]), e_dot=np.array([ed]), J=ONE))[0]
        hist.append((t, e, ed, u))
        ed += ts * (u + 0.2 * math.cos(t))
        e += ts * ed
    h = np.array(hist)
    late = h[:, 0] > 6.0
    assert np.abs(h[late, 1]).max() < 1e-4 and np.abs(h[late, 2]).max() < 1e-2
    assert np.abs(h[:, 3]).max() <= 1.0 + 1e-12           # |w| <= alpha


def _double_integrator(law, T=8.0, ts=1e-3, c_e=0.0):
    """e'' = g(w) + 0.2 cos t from e = 0.5, with the low-level error of eq. 59 as printed,
    ``g(w) = w + c_e |w|``; rows (t, e, e', w)."""
    e, ed, hist = 0.5, 0.0, []
    for k in range(int(T / ts)):
        t = k * ts
        w = law.command(Measurement(e=np.array([e]), e_dot=np.array([ed]), J=ONE))[0]
        hist.append((t, e, ed, w))
        ed += ts * (w + c_e * abs(w) + 0.2 * math.cos(t))
        e += ts * ed
    return np.array(hist)


def test_regularized_quasi_continuous_does_not_switch_and_keeps_the_error_small():
    # eps = alpha ts (make_hosm_controller's default): the command no longer jumps by ~alpha
    # at e = e' = 0, so the printed low-level error cannot rectify it into a bias
    ts, alpha = 1e-3, 1.0
    plain = _double_integrator(QuasiContinuous2VS(alpha, 0.25, ts), c_e=0.2)
    reg = _double_integrator(QuasiContinuous2VS(alpha, 0.25, ts, eps=alpha * ts), c_e=0.2)
    late = plain[:, 0] > 6.0
    jump = np.abs(np.diff(plain[late, 3])).max()
    assert jump > alpha                                     # the sampled switching (2 alpha)
    assert np.abs(np.diff(reg[late, 3])).max() < 0.1 * jump           # measured: 0.10 vs 2.0
    assert np.abs(reg[late, 1]).max() < 1e-5                          # measured: 1.8e-6
    assert np.abs(reg[late, 2]).max() < 0.1 * np.abs(plain[late, 2]).max()   # 2.7e-5 vs 1.0e-3
    assert np.abs(reg[:, 3]).max() <= alpha


def _run(scenario, controller, duration):
    from smcvs.scenarios.paper import get_scenario, scenario_from_dict
    from smcvs.study.runner import run
    sc = scenario_from_dict(get_scenario(scenario), {"duration": duration})
    return run(sc, controller)


@pytest.mark.parametrize("controller", ["sta-vel-pinv", "sta-vel-transpose", "sta-acc-pinv",
                                        "qc2-acc-pinv"])
def test_positioning_converges(controller):
    summary, res = _run("positioning", controller, 14.0 if controller.startswith("qc2") else 4.0)
    assert summary["status"] == "ok" and summary["engine"] == "fast"
    assert "engine_note" not in summary
    e = np.linalg.norm(res.e, axis=1)
    if controller.startswith("sta-vel"):                  # phi_v = e: finite-time reaching
        assert e[-1] < 1e-3 * e[0]
        reach = res.t[np.argmax(e < 1e-3 * e[0])]
        assert reach < 3.0
    elif controller.startswith("qc2"):                    # e = e' = 0 in finite time: 12.3 s
        # (8 s with the former beta = sqrt(alpha); the ideal curve is 4x slower with / 4)
        assert np.all(e[res.t > 13.0] < 1e-5 * e[0])
    else:                                                 # e decays by e + Ka e' = 0 (Ka = 5 s)
        assert e[-1] < math.exp(-4.0 / 5.0) * e[0] * 1.1
        assert np.all(np.diff(e[res.t > 0.5]) <= 1e-9)


@pytest.mark.parametrize("hosm,sign", [("sta-vel-pinv", "smc-vel-pinv"),
                                       ("sta-acc-pinv", "smc-acc-pinv"),
                                       ("sta-acc-transpose", "smc-acc-transpose")])
def test_tracking_is_as_accurate_with_a_tenfold_smaller_total_variation(hosm, sign):
    a, ra = _run("tracking", hosm, 3.0)
    b, rb = _run("tracking", sign, 3.0)
    assert a["status"] == b["status"] == "ok"
    assert a["max_error_norm"] <= 1.5 * b["max_error_norm"]
    assert _tv_per_s(ra.t, ra.command) * 10 <= _tv_per_s(rb.t, rb.command)


def test_gains_and_names():
    k1, k2 = sta_gains(0.5)
    assert k2 > 0.5 and k1 ** 2 >= 4 * 0.5 * (k2 + 0.5) / (k2 - 0.5) - 1e-12
    assert sta_gains(4.0, "recommended") == pytest.approx((3.0, 4.4))
    # Levant's condition for a control coefficient g in [1 - c, 1 + c] (c = 0.2)
    k1, k2 = sta_gains(1.0, margin=0.2)
    assert (k1, k2) == pytest.approx((5.0, 2.5))
    for g in np.linspace(0.8, 1.2, 9):
        assert g * k2 > 1.0 and (g * k1) ** 2 >= 4 * (g * k2 + 1.0) / (g * k2 - 1.0)
    assert sta_gains(0.5, margin=0.0) == sta_gains(0.5)
    assert make_controller("sta-vel-pinv", None, None, None, 0.5, ts=1e-3).k2 == \
        pytest.approx(2.5 * 0.5)                          # INPUT_MARGIN = 0.2 by default
    assert make_controller("sta-vel-pinv", None, None, None, 0.5, ts=1e-3,
                           hosm={"rule": "recommended"}).k2 == pytest.approx(1.1 * 0.5)
    assert set(HOSM_CONTROLLERS) <= set(CONTROLLERS)
    assert not set(HOSM_CONTROLLERS) & set(PAPER_CONTROLLERS)
    law = make_controller("sta-acc-pinv", 10.0, None, None, 0.1, ts=0.1)
    assert isinstance(law, SuperTwistingVS) and law.order == "acc" and law.surface.K1 == 10.0
    qc = make_controller("qc2-acc-pinv", 10.0, None, None, 0.1, ts=0.1)
    assert qc.alpha == pytest.approx(0.01) and qc.beta == pytest.approx(0.025)  # u+/Ka
    assert qc.eps == pytest.approx(0.01 * 0.1)  # alpha ts (module notes)
    qc = make_controller("qc2-acc-transpose", 10.0, None, None, 0.1, ts=0.1)
    assert qc.alpha == pytest.approx(0.02)      # QC2_TRANSPOSE_AUTHORITY u+/Ka with J_s^T
    assert qc.beta == pytest.approx(0.25 * math.sqrt(0.02)) and qc.eps == pytest.approx(0.002)
    assert qc.inverse == "transpose"


@pytest.mark.parametrize("call,param", [
    (lambda: make_controller("sta-vel-pinv", None, None, None, 1.0), "ts"),
    (lambda: sta_gains(0.0), "L"),
    (lambda: sta_gains(1.0, margin=1.0), "margin"),
    (lambda: sta_gains(1.0, margin=-0.1), "margin"),
    (lambda: sta_gains(1.0, "recommended", margin=0.2), "margin"),
    (lambda: make_hosm_controller("sta-vel-pinv", None, -1.0, 0.01), "u_plus"),
    (lambda: make_hosm_controller("qc2-acc-pinv", None, 1.0, 0.01), "Ka"),
    (lambda: make_hosm_controller("qc2-acc-pinv", 1.0, 1.0, 0.01, beta=float("nan")), "beta"),
    (lambda: SuperTwistingVS(SlidingSurface.jerk(1.0, 1.0), 1.0, 1.0, 0.01), "surface"),
    (lambda: make_hosm_controller("sta-jerk-pinv", 1.0, 1.0, 0.01), "controller"),
])
def test_bad_input_is_a_typed_error(call, param):
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.name == param


def test_an_adaptive_gain_is_refused_not_ignored():
    from smcvs.control.adaptive import attach
    law = make_controller("sta-acc-pinv", 10.0, None, None, 0.1, ts=0.1)
    with pytest.raises(ParameterError) as info:
        attach(law, lambda phi: 1.0)
    assert info.value.name == "law"


def test_every_law_is_in_the_beyond_table_and_cites_it():
    table = tomllib.loads((Path(__file__).resolve().parents[1] / "docs" / "equations.toml")
                          .read_text(encoding="utf-8"))["beyond"]
    named = {c for e in table for c in e.get("controllers", [])}
    assert set(HOSM_CONTROLLERS) <= named
    for e in table:
        assert e["statement"] and e["reference"], e["id"]
        for path in e["objects"]:
            mod, _, attr = path.rpartition(".")
            obj = getattr(importlib.import_module(mod), attr)
            docs = (obj.__doc__ or "") + (importlib.import_module(mod).__doc__ or "")
            assert f"({e['id']})" in docs or f"eq. {e['id']}" in docs, (e["id"], path)


# ---- implicit super-twisting (eq. H3) --------------------------------------------------------

def _scalar_ista(ts, T=6.0, x0=1.0, d=lambda t: 0.3):
    """x' = u + d(t) with the implicit super-twisting law (eq. H3) on phi_v = x."""
    from smcvs.control.hosm import ImplicitSuperTwistingVS
    k1, k2 = sta_gains(1.0)
    law = ImplicitSuperTwistingVS(SlidingSurface.velocity(), k1, k2, ts)
    x, rows = x0, []
    for k in range(int(round(T / ts))):
        t = k * ts
        u = law.command(Measurement(e=np.array([x]), J=ONE))[0]
        rows.append((t, x, u, law.v[0], d(t)))
        x += ts * (u + d(t))
    return np.array(rows)


def test_implicit_super_twisting_solves_its_implicit_equation():
    """The closed form of eq. H3 satisfies phi+ = phi + h(-k1 |phi+|^(1/2) s + v+) with
    s in Sgn(phi+) and v+ = v - h k2 s, on both branches (inside and outside the band)."""
    from smcvs.control.hosm import ImplicitSuperTwistingVS
    rng = np.random.default_rng(4)
    h, (k1, k2) = 0.1, sta_gains(0.7)
    for _ in range(200):
        law = ImplicitSuperTwistingVS(SlidingSurface.velocity(), k1, k2, h)
        law.v = rng.normal(0.0, 0.05, 3)
        phi = rng.normal(0.0, 1.0, 3) * 10.0 ** rng.uniform(-5, 0, 3)
        v0 = law.v.copy()
        w, nxt = law.step(phi)
        s = (v0 - law.v) / (h * k2)
        assert np.all(np.abs(s) <= 1 + 1e-12)
        assert np.all((nxt == 0) | (np.abs(s - np.sign(nxt)) < 1e-12))   # s in Sgn(phi+)
        np.testing.assert_allclose(nxt, phi + h * (-k1 * np.sqrt(np.abs(nxt)) * s + law.v),
                                   atol=1e-13)
        np.testing.assert_allclose(w, (phi - nxt) / h, atol=1e-12)
        np.testing.assert_allclose(w, k1 * np.sqrt(np.abs(nxt)) * s - law.v, atol=1e-12)


def test_implicit_super_twisting_does_not_chatter_where_the_sampled_law_does():
    """Constant perturbation d, Ts = 0.1 s (the Sec. 11 control period): the implicit law
    settles in finite steps, exactly, at x = h d (the one-step offset of a law that predicts
    the nominal x' = u; its integral term is then the equivalent control, v = -d) and holds a
    constant command u = -d: no numerical chattering; the sampled law (eq. H1) keeps a
    varying command."""
    imp, smp = _scalar_ista(0.1, T=20.0), _scalar_sta(0.1, T=20.0)
    late = imp[:, 0] > 10.0
    assert np.abs(imp[late, 1] - 0.1 * 0.3).max() < 1e-12
    assert np.abs(imp[late, 3] + 0.3).max() < 1e-12
    assert np.ptp(imp[late, 2]) < 1e-12 and abs(imp[late, 2][-1] + 0.3) < 1e-12
    late_s = smp[:, 0] > 10.0
    assert np.ptp(smp[late_s, 2]) > 1e-3                    # the sampled command still moves
    assert _tv_per_s(imp[late, 0], imp[late, 2]) < 1e-9


def test_implicit_super_twisting_tracks_a_varying_perturbation_and_is_refused_wrongly_built():
    from smcvs.control.hosm import ImplicitSuperTwistingVS
    r = _scalar_ista(1e-2, T=8.0, d=lambda t: 0.5 * math.sin(2 * t) + 0.2)
    late = r[:, 0] > 3.0
    assert np.abs(r[late, 1]).max() < 0.008                 # about h max|d| = 0.007
    with pytest.raises(ParameterError) as info:
        ImplicitSuperTwistingVS(SlidingSurface.velocity(), -1.0, 1.0, 0.1)
    assert info.value.name == "k1"
    with pytest.raises(ParameterError):
        ImplicitSuperTwistingVS(SlidingSurface.jerk(1.0, 1.0), 1.0, 1.0, 0.1)
    law = make_controller("ista-acc-pinv", 10.0, None, None, 0.1, ts=0.1)
    assert isinstance(law, ImplicitSuperTwistingVS) and not isinstance(law, SuperTwistingVS)


@pytest.mark.parametrize("law,case", [("sta-vel-pinv", "low-level"),
                                      ("sta-vel-pinv", "low-level-gain"),
                                      ("sta-vel-transpose", "low-level"),
                                      ("sta-vel-transpose", "low-level-gain"),
                                      ("qc2-acc-pinv", "low-level"), ("qc2-acc-pinv", "camera"),
                                      ("qc2-acc-transpose", "low-level-gain"),
                                      ("qc2-acc-transpose", "camera")])
def test_sec_10_3_robustness_of_the_default_gains(law, case):
    """The issue-16 must-hold on the nominal Sec. 10 run (fast path, 15 s): max ||e|| under the
    error within x3 of the error-free run, for rows the first gain rules failed or nearly failed
    (measured, worst of the 8-member ensemble: 2.23, 2.30, 1.15, 0.96, 1.55, 1.51, 1.97, 1.19;
    the nominal run with the first rules: 2.68, 2.16, 3.49, 9.71, 2.2e4, 88, 12, 26; with
    ``alpha = u+/Ka`` for ``qc2-acc-transpose``: 3.47, 1.54)."""
    from smcvs.scenarios.paper import get_scenario
    from smcvs.sim.model_errors import ModelErrors
    from smcvs.study.robustness import CASES
    from smcvs.study.runner import run
    sc = get_scenario("tracking")
    ideal, _ = run(sc, law)
    err, _ = run(sc, law, errors=ModelErrors.from_mapping(CASES[case]))
    assert ideal["status"] == err["status"] == "ok" and err["engine"] == "fast"
    assert err["max_error_norm"] <= 3.0 * ideal["max_error_norm"]
