"""The higher-order sliding-mode laws (eqs. H1, H2) on the compiled fast path.

1. The plain kernels of ``smcvs.sim._fast_hosm`` against :mod:`smcvs.control.hosm`, call by call:
   ``w`` and the super-twisting ``v`` bit for bit (the same IEEE operations in the same order,
   ``sign(0) = 0``, eq. H2's 0 where the denominator is 0), the command ``-(1/c) J^# w`` to
   rounding (the product's order of summation differs from BLAS).
2. The six laws in the kinematic fast path (:func:`smcvs.sim.fast.simulate_fast`) against the
   reference loop on the Sec. 10 tracking task: trajectories over a short window, the
   summary metrics of a full run, under Sec. 10.3 errors; the STA's ``v`` left in the law
   object as the reference leaves it; a wrongly wired law (``k1``/``k2`` swapped) is caught.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcvs.control.hosm import ImplicitSuperTwistingVS, QuasiContinuous2VS, SuperTwistingVS
from smcvs.control.inverses import pinv
from smcvs.control.laws import Measurement
from smcvs.control.surfaces import SlidingSurface
from smcvs.sim import _fast_hosm as H

RNG = np.random.default_rng(17)


def _vectors(n_steps, m=6):
    """Random vectors with exact zeros (+0 and -0) mixed in, one row per call."""
    x = RNG.standard_normal((n_steps, m)) * 10.0 ** RNG.uniform(-8, 0, (n_steps, m))
    x[RNG.random((n_steps, m)) < 0.15] = 0.0
    x[RNG.random((n_steps, m)) < 0.1] = -0.0
    return x


def test_sign_is_numpy_sign():
    for x in (-2.5, -0.0, 0.0, 1e-300, -1e-300, 3.0, np.inf, -np.inf):
        assert H.sign(x) == np.sign(x) and np.signbit(H.sign(x)) == np.signbit(np.sign(x))
    assert np.isnan(H.sign(np.nan))


def test_the_kernels_have_their_cache_stamp():
    """A change of this module or of what it calls recompiles it (its own stamp) and the
    kinematic kernels that call it (their digest lists it)."""
    from pathlib import Path

    from smcvs.sim import _fast_cache, _fast_kernels, _fast_linalg
    assert H in _fast_kernels._MODULES and _fast_linalg in H._MODULES
    stamp = Path(H.run_one._cache.cache_path) / "_fast_hosm.sources.sha256"
    if stamp.exists():  # (no stamp where the cache is not writable)
        assert stamp.read_text() == _fast_cache.sources_digest(H)


@pytest.mark.parametrize("order", ["vel", "acc"])
@pytest.mark.parametrize("inverse", ["pinv", "transpose"])
def test_super_twisting_kernel_is_the_law_call_by_call(order, inverse):
    surface = SlidingSurface.velocity() if order == "vel" else SlidingSurface.acceleration(0.7)
    law = SuperTwistingVS(surface, 1.3, 0.45, 2e-3, inverse)
    e, ed = _vectors(40), _vectors(40)
    v, w, u = np.zeros(6), np.zeros(6), np.zeros(6)
    for k in range(40):
        J = RNG.standard_normal((6, 6)) + 3 * np.eye(6)
        m = Measurement(e=e[k], J=J, e_dot=ed[k])
        phi = law.phi(m)
        ref = law.command(m)
        v_before = v.copy()
        H.sta_w(phi, v, law.k1, law.k2, law.ts, w)
        assert np.array_equal(w, law.k1 * np.sqrt(np.abs(phi)) * np.sign(phi) - v_before)
        assert np.array_equal(v, law.v)                      # bit for bit, every call
        Jinv = pinv(J) if inverse == "pinv" else np.ascontiguousarray(J.T)
        H.hosm_apply(Jinv, w, surface.lg_scale, u)
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("inverse", ["pinv", "transpose"])
def test_implicit_super_twisting_kernel_is_the_law_call_by_call(inverse):
    """Eq. H3: ``w`` and ``v`` bit for bit with ``ImplicitSuperTwistingVS.step``, inside the
    band ``|phi + h v| <= h^2 k2`` (phi_next = 0) and outside."""
    h = 1e-3
    law = ImplicitSuperTwistingVS(SlidingSurface.acceleration(0.7), 1.3, 0.45, h, inverse)
    e, ed = _vectors(80), _vectors(80)
    e[:40] *= 1e-7          # many samples inside the band (h^2 k2 = 4.5e-7)
    v, w, u = np.zeros(6), np.zeros(6), np.zeros(6)
    inside = 0
    for k in range(80):
        J = RNG.standard_normal((6, 6)) + 3 * np.eye(6)
        m = Measurement(e=e[k], J=J, e_dot=ed[k])
        phi = law.phi(m)
        inside += int(np.sum(np.abs(phi + h * v) <= h * h * law.k2))
        ref = law.command(m)
        H.ista_w(phi, v, law.k1, law.k2, h, h * h * law.k1 ** 2, h * h * law.k2, w)
        assert np.array_equal(v, law.v)
        Jinv = pinv(J) if inverse == "pinv" else np.ascontiguousarray(J.T)
        H.hosm_apply(Jinv, w, 0.7, u)
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert 20 < inside < 6 * 80 - 20


def test_super_twisting_w_is_eq_H1_bit_for_bit():
    phi, v0 = _vectors(1)[0], RNG.standard_normal(6)
    k1, k2, ts = 2.1, 0.7, 1e-3
    v, w = v0.copy(), np.zeros(6)
    H.sta_w(phi, v, k1, k2, ts, w)
    s = np.sign(phi)
    assert np.array_equal(w, k1 * np.sqrt(np.abs(phi)) * s - v0)
    assert np.array_equal(v, v0 - ts * k2 * s)
    assert np.all(v[phi == 0.0] == v0[phi == 0.0])          # sign(0) = 0: v holds


@pytest.mark.parametrize("inverse", ["pinv", "transpose"])
@pytest.mark.parametrize("eps", [0.0, 0.9e-3])
def test_quasi_continuous_kernel_is_the_law_call_by_call(inverse, eps):
    law = QuasiContinuous2VS(0.9, 0.6, 1e-3, inverse, eps=eps)
    e, ed = _vectors(60), _vectors(60)
    e[:5, :3] = 0.0
    ed[:5, :3] = 0.0                          # e = e' = 0: w = 0 (den = 0 with eps = 0)
    w, u = np.zeros(6), np.zeros(6)
    for k in range(60):
        J = RNG.standard_normal((6, 6)) + 3 * np.eye(6)
        m = Measurement(e=e[k], J=J, e_dot=ed[k])
        ref = law.command(m)
        H.qc2_w(e[k], ed[k], law.alpha, law.beta, law.eps, w)
        r = law.beta * np.sqrt(np.abs(e[k]))
        num, den = ed[k] + r * np.sign(e[k]), np.abs(ed[k]) + r + eps
        expect = law.alpha * np.divide(num, den, out=np.zeros(6), where=den > 0)
        assert np.array_equal(w, expect)
        if k < 5:
            assert np.all(w[:3] == 0.0)
        assert np.all(np.abs(w) <= law.alpha)
        Jinv = pinv(J) if inverse == "pinv" else np.ascontiguousarray(J.T)
        H.hosm_apply(Jinv, w, 1.0, u)
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


# --- the six laws in the kinematic fast path against the reference loop ----------------------
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

from smcvs.control.hosm import HOSM_CONTROLLERS  # noqa: E402
from smcvs.robot import KukaKR6R900  # noqa: E402
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict  # noqa: E402
from smcvs.sim import fast  # noqa: E402
from smcvs.sim.loop import simulate  # noqa: E402
from smcvs.sim.model_errors import ModelErrors  # noqa: E402
from smcvs.study.metrics import summarize  # noqa: E402

LAWS = sorted(HOSM_CONTROLLERS)
assert len(LAWS) == 10
SIGNALS = ("q", "qd", "qdd", "e", "phi", "command", "camera", "target", "e_dot")
#: Sec. 10.3 errors (Figs. 10-11 magnitudes) and every error combined (Fig. 12, with J)
ERRORS = {"ideal": {}, "low-level": {"low-level": 0.2},
          "camera": {"camera-translation": 0.05, "camera-rotation": 0.35},
          "combined": {"low-level": 0.2, "target-motion": 0.2, "camera-translation": 0.02,
                       "camera-rotation": 0.2, "dh": 0.1, "joint": 0.1, "jacobian": 0.05}}
#: Super-twisting, 300 samples of the Sec. 10 task, |fast - reference| per signal. Measured on
#: this AMD EPYC (4 error cases x 4 laws, LU and LAPACK inverses): q 2.0e-12, e 9.6e-13,
#: camera 9.6e-13, phi 5.5e-10, q' 2.9e-9, e' 2.5e-9, command and q'' 5.2e-6 (sta-acc-pinv:
#: the command is k1 |phi|^(1/2) of a phi at the rounding level, whose slope is infinite at 0;
#: the integral v, from sign(phi), is bit for bit the reference's). Bounds: 20x those.
STA_ATOL = {"q": 5e-11, "e": 5e-11, "camera": 5e-11, "target": 1e-14, "phi": 1e-8, "qd": 1e-7,
            "e_dot": 1e-7, "command": 1e-4, "qdd": 1e-4}
#: Implicit super-twisting (eq. H3), measured the same way: with J^+ at most q 1.2e-14, e 6e-15,
#: phi 7.7e-13, q' 2.9e-12, command and q'' 4.8e-9 (bounds: 20x); with J^T the paths part
#: further under the low-level and the combined errors (q 1.7e-7, e 3.8e-7, phi 1.6e-5, q'
#: 2.7e-4, e' 5.9e-4, command 2.3e-2; ideal: q 3.9e-14, command 2.8e-8): there the reference
#: itself moves as much or more (q 1.3e-6, command 0.15) when q(0) moves by 1e-12 rad, and the
#: bounds are 10x the fast path's largest.
ISTA_ATOL = {"pinv": {"q": 5e-13, "e": 5e-13, "camera": 5e-13, "target": 1e-14, "phi": 2e-11,
                      "qd": 1e-10, "e_dot": 1e-10, "command": 1e-7, "qdd": 1e-7},
             "transpose": {"q": 5e-6, "e": 5e-6, "camera": 5e-6, "target": 1e-14, "phi": 2e-4,
                           "qd": 5e-3, "e_dot": 1e-2, "command": 0.3, "qdd": 0.3}}
#: Quasi-continuous: the law is discontinuous at e = e' = 0, where the Sec. 10 run starts and
#: stays (tracking), so rounding grows by about x10 every 10 samples: 50 samples agree to
#: 1.3e-7 (every signal, worst over the error cases: command of qc2-acc-pinv), then the paths
#: part. The reference itself, q(0) moved by 1e-12 rad, parts at once (k = 0) and differs by
#: up to 1e-3 rad in q over 300 samples; the fast path by 1.0e-4.
QC2_WINDOW, QC2_ATOL = 50, 2e-6
QC2_DIVERGENCE = {"q": 5e-3, "e": 5e-3}
SHORT = 300
#: the reference's central differences for the target partials (``derivatives``): these
#: tolerances were measured with them. With the closed forms (the default) the laws see the
#: exact de/dt, which differs from the reference's by its truncation (~2e-9 relative; q moves
#: by 2.4e-10 in 300 samples of ista-acc-pinv, over the 5e-13 above), and phi(0) of the
#: tracking task is exactly 0 where the reference's is that truncation's noise, so the STA's
#: v (from sign(phi)) is no longer the reference's bit for bit; tests/test_fast.py and
#: tests/test_fast_second_order.py cover the closed forms.
DERIV = "difference"


def _sc(n=SHORT):
    return scenario_from_dict(get_scenario("tracking"), {"duration": n * 1e-3})


def _setup(sc, law, errors):
    return build_run(sc, law, errors=ModelErrors.from_mapping(ERRORS[errors]))


def _reference_run(job):
    law, errors, n, *seed = job
    sc = _sc(n) if n else get_scenario("tracking")
    s = _setup(sc, law, errors)
    if seed:  # q(0) moved by 1e-15 rad in a random direction
        d = np.random.default_rng(seed[0]).standard_normal(6)
        s.plant.q = s.plant.q + 1e-15 * d / np.linalg.norm(d)
    res = simulate(s.controller, s.oracle, s.plant, sc.ts, sc.duration, belief=s.belief)
    return res, getattr(s.controller, "v", None), (summarize(res, s, KukaKR6R900()) if not n
                                                   else None)


@pytest.fixture(scope="module")
def references():
    """The reference runs (computed once, in two worker processes): short windows of every
    law x error case, full runs of every law (ideal) and, of two laws, under two errors."""
    jobs = [(law, err, SHORT) for law in LAWS for err in ERRORS]
    jobs += [(law, "ideal", 0) for law in LAWS]
    with ProcessPoolExecutor(max_workers=2) as ex:
        return dict(zip(jobs, ex.map(_reference_run, jobs)))


def _twisting(law):
    """Whether the law is a super-twisting one (eq. H1 or H3: it keeps ``v``)."""
    return law.split("-")[0] in ("sta", "ista")


def _compare_short(got, ref, law):
    assert got.status == ref.status == "ok" and np.array_equal(got.t, ref.t)
    if _twisting(law):
        atol = STA_ATOL if law.startswith("sta") else ISTA_ATOL[law.rsplit("-", 1)[1]]
        for name in SIGNALS:
            err = np.abs(getattr(got, name) - getattr(ref, name)).max()
            assert err <= atol[name], f"{name}: |fast - reference| = {err:.3g}"
        return
    for name in SIGNALS:
        err = np.abs(getattr(got, name)[:QC2_WINDOW] - getattr(ref, name)[:QC2_WINDOW]).max()
        assert err <= QC2_ATOL, f"{name}: |fast - reference| = {err:.3g} (first {QC2_WINDOW})"
    for name, bound in QC2_DIVERGENCE.items():
        gap = np.abs(getattr(got, name) - getattr(ref, name)).max()
        assert gap <= bound, f"{name}: |fast - reference| = {gap:.3g} over {SHORT} samples"


@pytest.mark.parametrize("law", LAWS)
def test_short_runs_follow_the_reference(law, references):
    for errors in ERRORS:
        ref, v_ref, _ = references[(law, errors, SHORT)]
        for pinv in (("lu", "lapack") if law.endswith("pinv") else ("lu",)):
            s = _setup(_sc(), law, errors)
            assert fast.supported(s) == (True, "")
            got = fast.simulate_fast(s, pinv=pinv, derivatives=DERIV)
            assert got.extra["engine"] == "fast"
            try:
                _compare_short(got, ref, law)
            except AssertionError as exc:
                raise AssertionError(f"errors {errors}, pinv {pinv}: {exc}") from None
            if law.startswith("sta"):   # v is left in the law as the reference leaves it
                assert np.array_equal(s.controller.v, v_ref), errors   # (from sign(phi))
            elif law.startswith("ista"):  # v of eq. H3 moves with phi / (h k2) in the band
                tol = 1e3 * ISTA_ATOL[law.rsplit("-", 1)[1]]["phi"]
                assert np.abs(s.controller.v - v_ref).max() <= tol, errors


def _swap(a, b):
    def mutate(law):
        x, y = getattr(law, a), getattr(law, b)
        setattr(law, a, y)
        setattr(law, b, x)
    return mutate


def _scale(name, f):
    def mutate(law):
        setattr(law, name, getattr(law, name) * f)
    return mutate


@pytest.mark.parametrize("law,mutate", [
    ("sta-acc-pinv", _swap("k1", "k2")), ("sta-vel-transpose", _swap("k1", "k2")),
    ("sta-acc-pinv", _scale("k1", 1.001)), ("sta-vel-pinv", _scale("k2", 1.001)),
    ("sta-acc-transpose", _scale("ts", 1.001)),
    ("qc2-acc-pinv", _swap("alpha", "beta")), ("qc2-acc-transpose", _scale("alpha", 1.001)),
    ("qc2-acc-pinv", _scale("beta", 1.001))])
def test_a_wrongly_wired_law_is_caught(law, mutate, references):
    """The criterion catches a law given the wrong gains (k1 and k2 swapped, 0.1 % off, the
    wrong period of v): the fast path reads them from the law object it is given. (The
    implicit law's k1 acts only outside its band |phi + h v| <= h^2 k2, where this run never
    goes: a 0.1 % k1 leaves it unchanged; the call-by-call test covers k1 outside the band.)"""
    ref = references[(law, "ideal", SHORT)][0]
    s = _setup(_sc(), law, "ideal")
    mutate(s.controller)
    with pytest.raises(AssertionError):
        _compare_short(fast.simulate_fast(s, derivatives=DERIV), ref, law)


@pytest.mark.parametrize("law,mutate", [
    ("ista-acc-pinv", _scale("k1", 1.001)), ("ista-acc-pinv", _scale("k2", 1.001)),
    ("ista-vel-pinv", _swap("k1", "k2")), ("ista-vel-transpose", _scale("k1", 1.001))])
def test_a_wrongly_wired_implicit_law_is_caught(law, mutate):
    """On the Sec. 10 tracking task the implicit law (eq. H3) stays inside its band
    ``|phi + h v| <= h^2 k2``, where it is ``w = phi / h`` whatever the gains: its gains are
    checked on the positioning task (Sec. 9), which starts far outside it. The unmutated law
    agrees there within the tracking tolerances."""
    sc = scenario_from_dict(get_scenario("positioning"), {"duration": SHORT * 1e-3})
    r = _setup(sc, law, "ideal")
    ref = simulate(r.controller, r.oracle, r.plant, sc.ts, sc.duration, belief=r.belief)
    _compare_short(fast.simulate_fast(_setup(sc, law, "ideal"), derivatives=DERIV), ref, law)
    s = _setup(sc, law, "ideal")
    mutate(s.controller)
    with pytest.raises(AssertionError):
        _compare_short(fast.simulate_fast(s, derivatives=DERIV), ref, law)


def test_super_twisting_state_is_read_and_left_as_the_reference():
    """A law called before (``v`` not 0) continues from its ``v`` on both paths; a batch run
    leaves ``v`` too; ``reset()`` starts from 0 again."""
    sc = _sc(100)
    a, b, c = (_setup(sc, "sta-acc-pinv", "ideal") for _ in range(3))
    v0 = np.linspace(-1e-3, 2e-3, 6)
    for s in (a, b, c):
        s.controller.v = v0.copy()
    ref = simulate(a.controller, a.oracle, a.plant, sc.ts, sc.duration, belief=a.belief)
    got = fast.simulate_fast(b, derivatives=DERIV)
    for name in SIGNALS:
        err = np.abs(getattr(got, name) - getattr(ref, name)).max()
        assert err <= STA_ATOL[name], name
    assert np.array_equal(b.controller.v, a.controller.v)
    assert not np.array_equal(b.controller.v, v0)
    (batch,) = fast.simulate_batch([c], derivatives=DERIV)
    assert batch.extra["engine"] == "fast" and np.array_equal(c.controller.v, a.controller.v)
    c.controller.reset()
    fresh = _setup(sc, "sta-acc-pinv", "ideal")
    fast.simulate_fast(c, derivatives=DERIV)
    fast.simulate_fast(fresh, derivatives=DERIV)
    assert np.array_equal(c.controller.v, fresh.controller.v)


def test_other_inverses_are_still_unsupported():
    s = build_run(_sc(), "sta-acc-pinv")
    s.controller.inverse_option = type(s.controller.inverse_option)("dls")
    ok, why = fast.supported(s)
    assert not ok and "inverse 'dls'" in why
    (res,) = fast.simulate_batch([s])
    assert res.extra["engine"] == "reference"


@pytest.mark.parametrize("law", LAWS)
def test_beyond_paper_jobs_run_on_the_fast_path(law):
    from smcvs.study.beyond import _paper_job
    for errors in ({}, ERRORS["low-level"], ERRORS["camera"]):
        r = _paper_job({"kind": "sec10", "task": "tracking", "law": law, "member": 1,
                        "duration": 0.2, "case": "x", "errors": errors})
        assert r["engine"] == "fast" and r["status"] == "ok"


METRICS = ("max_error_norm", "max_translation_error", "max_rotation_error",
           "max_abs_translation_component", "final_error_norm", "phi_band", "path_deviation",
           "max_joint_speed")
#: Super-twisting (H1 and H3), full 15 s runs: relative |fast - reference| of every summary
#: metric, measured at most 8.4e-5 (ideal; 1.6e-4 under the low-level error of Sec. 10.3,
#: 2.2e-7 under the camera error; H3: 1.2e-4, 1.4e-5); the reference itself moves by up to 7e-2
#: (H1) when q(0) moves by 1e-15 rad.
STA_SUMMARY_RTOL = 1e-3
#: The same with the closed-form derivatives (the default), where the laws see the exact de/dt
#: and the reference its central differences. With the input-margin gains of
#: smcvs.control.hosm.sta_gains (k1 = 5 sqrt(L), k2 = 2.5 L; 1.2e-4 with the former
#: k1 = sqrt(12 L), k2 = 2 L) measured: sta-acc-transpose's final error 0.11 (one sample of
#: its chattering), translation 2.3e-2, max error 7.6e-3; sta-acc-pinv 3.5e-3; the others 0.
#: The difference path itself, q(0) moved by 1e-15 rad (3 draws), moves the same law's final
#: error by up to 0.11, its max error by 3.2e-2.
STA_CLOSED_FORM_RTOL = 0.15
#: The same under the Sec. 10.3 errors (slow test): with the input-margin gains
#: ista-acc-transpose's final error under the camera error is 3.2e-3 apart, and the
#: difference path itself moves it by 3.2e-3 when q(0) moves by 1e-15 rad (3 draws; the
#: sampled sta-acc-transpose there by up to 0.17, its max error by 3.1e-2).
STA_ERRORS_RTOL = 1e-2
#: |fast - reference| of the implicit law's final v after a full ideal run (measured 2.2e-13
#: .. 8.1e-10, |v| up to 0.79)
ISTA_V_ATOL = 1e-6
#: Quasi-continuous, full runs: chaotic at e = e' = 0 (the reference itself, q(0) moved by
#: 1e-15 rad, moves its final error by 38 %, its max error by 2-100 %): the fast path's max error,
#: steady band (phi_band) and final error within a factor 2 of the reference's (measured: at
#: most x1.5, the final error of qc2-acc-transpose).
QC2_FACTOR = 2.0


def _full_fast(law, errors):
    s = _setup(get_scenario("tracking"), law, errors)
    res = fast.simulate_fast(s, derivatives=DERIV)
    assert res.extra["engine"] == "fast"
    return summarize(res, s, KukaKR6R900()), s


def _check_summary(law, got, ref, sta_rtol=STA_SUMMARY_RTOL):
    assert got["status"] == ref["status"] == "ok" and got["steps"] == ref["steps"]
    for k in ("joint_limits_respected", "joint_speed_limits_respected"):
        assert got[k] == ref[k], k
    assert abs(got["initial_error_norm"] - ref["initial_error_norm"]) <= 1e-12
    if _twisting(law):
        for k in METRICS:
            assert got[k] == pytest.approx(ref[k], rel=sta_rtol, abs=1e-12), \
                (k, got[k], ref[k])
    else:
        for k in ("max_error_norm", "phi_band", "final_error_norm"):
            assert ref[k] / QC2_FACTOR <= got[k] <= QC2_FACTOR * ref[k], (k, got[k], ref[k])


@pytest.mark.parametrize("law", LAWS)
def test_full_runs_give_the_reference_summaries(law, references):
    ref, v_ref, summary = references[(law, "ideal", 0)]
    got, s = _full_fast(law, "ideal")
    _check_summary(law, got, summary)
    if law.startswith("sta"):   # sign(phi) agrees all along: v is still the reference's
        assert np.abs(s.controller.v - v_ref).max() <= 1e-12
    elif law.startswith("ista"):
        assert np.abs(s.controller.v - v_ref).max() <= ISTA_V_ATOL


@pytest.mark.parametrize("law", LAWS)
def test_full_runs_with_the_closed_forms_give_the_reference_summaries(law, references):
    """The default the reproduction runs (``derivatives="analytic"``: exact ``de/dt``, where
    the reference differentiates) meets the same summary criterion as the differences:
    measured, super-twisting at most 0.11 relative (STA_CLOSED_FORM_RTOL; H3 2e-6), v
    within 4 ts k2 (H1) and 1e-6 (H3); quasi-continuous within x1.35 (with the first qc2 gains)."""
    ref, v_ref, summary = references[(law, "ideal", 0)]
    s = _setup(get_scenario("tracking"), law, "ideal")
    res = fast.simulate_fast(s)
    assert res.extra["engine"] == "fast"
    _check_summary(law, summarize(res, s, KukaKR6R900()), summary, STA_CLOSED_FORM_RTOL)
    if law.startswith("sta"):  # v moves by ts k2 a sign(phi): measured 4 decisions apart
        c = s.controller       # (sta-acc-transpose; 0 on the others)
        assert np.abs(c.v - v_ref).max() <= 10 * c.ts * c.k2 + ISTA_V_ATOL
    elif _twisting(law):
        assert np.abs(s.controller.v - v_ref).max() <= ISTA_V_ATOL


@pytest.mark.slow
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("errors", ["low-level", "camera"])
def test_full_runs_under_sec_10_3_errors(law, errors):
    """Full runs under the low-level and the camera errors (Figs. 10-11 magnitudes).

    Super-twisting: as the ideal runs. Quasi-continuous: a single run is not reproducible even
    by the reference itself (qc2-acc-pinv under the low-level error: max error 0.088 in the
    nominal reference run, 1e-4 with q(0) moved by 1e-15 rad, 8.5e-5 on the fast path), so the
    fast run's max error and steady band must lie within the range of a reference ensemble
    (q(0) and two 1e-15 rad moves), widened by x2.
    """
    got, _ = _full_fast(law, errors)
    if _twisting(law):  # STA_ERRORS_RTOL: the path's own sensitivity under these errors
        _check_summary(law, got, _reference_run((law, errors, 0))[2], STA_ERRORS_RTOL)
        return
    with ProcessPoolExecutor(max_workers=2) as ex:
        refs = [r[2] for r in ex.map(_reference_run, [(law, errors, 0), (law, errors, 0, 1),
                                                      (law, errors, 0, 2)])]
    assert got["status"] == "ok" and all(r["status"] == "ok" for r in refs)
    for k in ("max_error_norm", "phi_band"):
        lo, hi = min(r[k] for r in refs), max(r[k] for r in refs)
        assert lo / 2 <= got[k] <= 2 * hi, (k, got[k], lo, hi)
