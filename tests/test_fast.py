"""The compiled fast path against the reference loop on every CPU: trajectories, stops, summaries.

The kernels' matrix products round like NumPy's BLAS on some CPUs only
(:func:`smcvs.sim.fast.blas_compatible`; False on this AMD EPYC, True on the Intel Xeon of the
README's numbers). The two paths are therefore compared by equivalence, with stated
tolerances (:func:`assert_equivalent`), and bit for bit only where that holds (the LAPACK
pseudoinverse on a BLAS-compatible machine: single tests skipped elsewhere).

Trajectories (every recorded signal: q, q', q'', e, e', phi, the command, camera and target):

* up to the first sample ``k*`` where some component of ``sign(phi)`` differs between the two
  paths (sliding-mode laws only: they switch on it), everything within :data:`ATOL` = 1e-9.
  Measured here (300 samples, every scenario x controller x modelling error) with the
  reference's central differences for ``J_s' q'`` and the target partials
  (``derivatives="difference"``, the default of ``pinv="lapack"``): at most 4.6e-13, except
  for the laws whose ``phi`` contains ``e''`` (the jerk laws, continuous-acc) on the tracking
  task: there the target's term of ``e''`` is a second central difference with ``h_t = 1e-4``
  (rounding noise / h_t^2), and the jerk laws' phi differ by 1.8e-8 (their signs, hence
  commands, agree), continuous-acc's command and q'' by 2.0e-7; the reference itself moves the
  latter by 1.7e-7 when q(0) moves by 1e-12 rad. Those three have :data:`ATOL_TARGET_DIFF` =
  1e-6. With the closed forms (``derivatives="analytic"``, the default otherwise), the fast path
  is exact where the reference differentiates numerically, so the two part by the reference's
  own error (tests/test_fast_second_order.py measures both against Richardson extrapolations:
  the closed forms agree to 1e-11, the reference's differences are off by ~1e-10 for ``J_s'
  q'`` and ~3.5e-9 for ``de/dt``): on the positioning task at most 8.6e-11 (continuous-acc's
  phi), on the tracking task 4.5e-10 (the sliding-mode laws' e') but for continuous-vel, whose
  command ``-J^+ (e / lambda + de/dt)`` and q' differ by 2.0e-9: it has
  :data:`ATOL_TARGET_PARTIAL` = 1e-8 with the closed forms. (Not the other tracking laws: a
  0.1 % wrong u+ of smc-acc-pinv, which starts on its surface, shows before k* only as 1e-9.)
  The tracking task's target starts at rest, so with the closed forms phi_a(0) and phi_j(0)
  are exactly 0 where the reference's are its differences' noise (1.8e-10): the smc-acc and
  smc-jerk runs on that task part at k* = 0 (every error case) and are checked there by the
  state at k* and the divergence bounds only; their ``pinv="lapack"`` runs (the reference's
  differences) keep the full check (k* = 300), and tests/test_fast_second_order.py checks the
  closed forms themselves.
* the camera's orientation is compared as a rotation: it starts at an angle of pi, where
  ``theta u`` and ``-theta u`` are the same rotation and the sign of the recorded one is
  decided by rounding (a 1e-12 rad change of q flips it at sample 1).
* at ``k*`` itself the state recorded before the command (q, e, phi, camera, target) is still
  within the same tolerance: a legitimate sign difference is one of two phi that agree to
  rounding and straddle 0. (A trigger on the command's sign pattern would let a bug that flips
  the command's sign at the first sample pass as "rounding": it is not used.)
* after ``k*`` the paths may part by up to about ``Ts u+`` a sample: only bounded divergence,
  :data:`DIVERGENCE`, is asserted, chosen from the reference against itself with q(0) moved by
  1e-15..1e-9 rad (largest over 300 samples: 8.0e-3 rad in q, 1.9e-2 in e, tracking
  smc-vel-transpose).
* the status, its message (the stop sample) and the number of samples are equal.

Whole-run summaries: see :func:`test_full_runs_give_the_reference_summaries`.

That this criterion tolerates what rounding alone does is tested against the reference with
q(0) moved by 1e-12 rad (sign differences at the first sample); that it catches real bugs (a
0.1 % wrong switching gain or surface gain, a flipped sign of the ``K1 e`` term of phi) is
tested by injecting them into the fast path's setup.
"""

from __future__ import annotations

import copy
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from smcvs.control.laws import PAPER_CONTROLLERS as CONTROLLERS
from smcvs.robot import KukaKR6R900
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim import fast
from smcvs.sim.model_errors import ERROR_NAMES, ModelErrors
from smcvs.sim.loop import simulate
from smcvs.spatial import thetau_to_rotation
from smcvs.study.metrics import summarize

SHORT = 300
SIGNALS = ("q", "qd", "qdd", "e", "phi", "command", "camera", "target", "e_dot")
#: recorded before the command of the sample is applied (q', q'', e' and the command are after)
STATE = ("q", "e", "phi", "camera", "target")
#: trajectories up to the first sign difference (see the module notes)
ATOL = 1e-9
#: ... for the laws with e'' in phi on the tracking task (e'' differentiates the target twice)
ATOL_TARGET_DIFF = 1e-6
TARGET_DIFF = {("tracking", c) for c in ("continuous-acc", "smc-jerk-pinv", "smc-jerk-transpose")}
#: ... for continuous-vel on the tracking task with the closed-form de/dt (module notes)
ATOL_TARGET_PARTIAL = 1e-8
TARGET_PARTIAL = {("tracking", "continuous-vel")}
#: after the first sign difference of a 300-sample run: |fast - reference| bounds of q (rad)
#: and e (m and rad), 5 x the reference's own spread under rounding-level changes of q(0)
DIVERGENCE = {"q": 0.05, "e": 0.1}
#: one non-zero magnitude per error (Sec. 10.3 / Fig. 12 values)
MAGNITUDES = {"low-level": 0.2, "low-level-gain": 0.2, "target-motion": 0.2,
              "camera-translation": 0.02, "camera-rotation": 0.2, "dh": 0.1, "joint": 0.1,
              "jacobian": 0.1}
COMBINED = {"low-level": 0.2, "target-motion": 0.2, "camera-translation": 0.02,
            "camera-rotation": 0.2, "dh": 0.1, "joint": 0.1, "jacobian": 0.05}
ERROR_CASES = [{}] + [{k: v} for k, v in MAGNITUDES.items()] + [COMBINED]
assert set(MAGNITUDES) == set(ERROR_NAMES)

bit_exact = pytest.mark.skipif(
    not fast.blas_compatible(),
    reason="bit for bit only where the kernels' products round like NumPy's BLAS "
           "(fast.blas_compatible() is False on this CPU); the tolerance tests still run")


def _short(name, ts=None):
    over = {"duration": SHORT * get_scenario(name).ts}
    if ts is not None:
        over = {"ts": ts, "duration": SHORT * ts}
    return scenario_from_dict(get_scenario(name), over)


def _setup(scenario, controller, errors=None, target_motion="given", dq0=None):
    s = build_run(scenario, controller, errors=ModelErrors.from_mapping(errors or {}),
                  target_motion=target_motion)
    if dq0 is not None:  # a rounding-level change of q(0), after the start on the surface
        s.plant.q = s.plant.q + dq0
    return s


def _reference(scenario, controller, errors=None, target_motion="given", dq0=None):
    s = _setup(scenario, controller, errors, target_motion, dq0)
    return simulate(s.controller, s.oracle, s.plant, scenario.ts, scenario.duration,
                    belief=s.belief), s


def _fast(scenario, controller, errors=None, target_motion="given", *, mutate=None, **kw):
    s = _setup(scenario, controller, errors, target_motion)
    if mutate is not None:  # a deliberate bug in what the fast path is given
        mutate(s)
    return fast.simulate_fast(s, scenario.ts, scenario.duration, **kw), s


#: short references computed so far, by (scenario, controller, errors items, target motion)
_REFERENCES: dict = {}


def _compute_short_reference(job):
    name, controller, errors_items, target_motion = job
    return _reference(_short(name), controller, dict(errors_items), target_motion)[0]


def _short_reference(name, controller, errors_items=(), target_motion="given"):
    """The reference of a short run, computed once per module (several tests compare to it)."""
    job = (name, controller, errors_items, target_motion)
    if job not in _REFERENCES:
        _REFERENCES[job] = _compute_short_reference(job)
    return _REFERENCES[job]


def _prefetch(pool, jobs):
    """Compute the short references of ``jobs`` (argument tuples of :func:`_short_reference`)
    in the worker processes of ``pool``."""
    jobs = [(n, c, e, t) for n, c, e, t in jobs if (n, c, e, t) not in _REFERENCES]
    for job, result in zip(jobs, pool.map(_compute_short_reference, jobs)):
        _REFERENCES[job] = result


@pytest.fixture(scope="module")
def pool():
    """Two worker processes for the reference runs (the fast path runs in this one)."""
    with ProcessPoolExecutor(max_workers=2) as ex:
        yield ex


def _key(errors):
    return tuple(sorted((errors or {}).items()))


def _unit(seed):
    v = np.random.default_rng(seed).standard_normal(6)
    return v / np.linalg.norm(v)


def assert_equivalent(got, ref, controller, *, atol=ATOL, divergence=DIVERGENCE) -> int:
    """Assert the trajectory criterion of the module notes; return ``k*`` (the number of
    samples when no sign of phi differs)."""
    assert got.status == ref.status and got.message == ref.message, \
        (got.status, got.message, ref.status, ref.message)
    assert len(got.t) == len(ref.t) and np.array_equal(got.t, ref.t)
    n = len(ref.t)
    k = n
    if controller.startswith("smc"):
        differs = np.flatnonzero(np.any(np.sign(got.phi) != np.sign(ref.phi), axis=1))
        k = int(differs[0]) if len(differs) else n
    for name in SIGNALS:
        x, y = getattr(got, name), getattr(ref, name)
        assert x.shape == y.shape, name
        if name == "camera":  # theta u as a rotation (module notes)
            x, y = _as_rotations(x), _as_rotations(y)
        upto = k + 1 if name in STATE else k  # the state at k* still agrees
        a, b = x[:upto], y[:upto]
        fin = np.isfinite(a) & np.isfinite(b)
        assert np.array_equal(a[~fin], b[~fin], equal_nan=True), name  # inf and nan alike
        err = np.abs(a[fin] - b[fin]).max(initial=0.0)
        assert err <= atol, f"{name}: max |fast - reference| = {err:.3g} before sample {upto}"
    for name, bound in divergence.items():
        gap = np.abs(getattr(got, name)[k:] - getattr(ref, name)[k:]).max(initial=0.0)
        assert gap <= bound, f"{name}: |fast - reference| = {gap:.3g} after sample {k}"
    return k


def _as_rotations(camera):
    """``[t, theta u]`` rows as ``[t, R (9 entries)]`` (NaN rows stay NaN)."""
    rows = [np.concatenate((c[:3], thetau_to_rotation(c[3:]).ravel())) if np.all(np.isfinite(c))
            else np.full(12, np.nan) for c in camera]
    return np.array(rows).reshape(len(camera), 12)


def _atol(scenario, controller, derivatives="analytic"):
    """The tolerance of a run (module notes); ``derivatives`` as the fast path's (its default
    is ``'analytic'`` but with ``pinv='lapack'``)."""
    if (scenario, controller) in TARGET_DIFF:
        return ATOL_TARGET_DIFF
    if (scenario, controller) in TARGET_PARTIAL and derivatives == "analytic":
        return ATOL_TARGET_PARTIAL
    return ATOL


# --- equivalence on every machine -------------------------------------------------------------

@pytest.mark.parametrize("scenario", ["positioning", "tracking"])
@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_short_runs_are_equivalent_to_the_reference(scenario, controller, pool):
    sc = _short(scenario)
    _prefetch(pool, [(scenario, controller, _key(errors), "given") for errors in ERROR_CASES])
    for errors in ERROR_CASES:
        ref = _short_reference(scenario, controller, _key(errors))
        for pinv in ("lu", "lapack"):
            got, _ = _fast(sc, controller, errors, pinv=pinv)
            assert got.extra["engine"] == "fast"
            try:
                derivatives = "difference" if pinv == "lapack" else "analytic"
                assert_equivalent(got, ref, controller,
                                  atol=_atol(scenario, controller, derivatives))
            except AssertionError as exc:
                raise AssertionError(f"errors {errors}, pinv {pinv}: {exc}") from None


@pytest.mark.parametrize("controller", ["continuous-vel", "continuous-acc"])
def test_estimated_target_motion_eqs_44_47(controller):
    sc = _short("tracking")
    for errors in ({}, COMBINED):
        ref = _short_reference("tracking", controller, _key(errors), "estimate")
        got, _ = _fast(sc, controller, errors, target_motion="estimate")
        assert_equivalent(got, ref, controller, atol=_atol("tracking", controller))


@pytest.mark.parametrize("scenario", ["positioning", "tracking"])
def test_a_camera_offset_from_the_flange_gives_the_reference(scenario):
    # cMe with a translation: cVe has a non-zero [t]x R block (Sec. 11.1 iv style mounting)
    sc = scenario_from_dict(_short(scenario), {"cMe": (0.0, 0.07, -0.05, 0.1, 0.0, -np.pi / 2)})
    for controller in ("smc-jerk-pinv", "smc-acc-transpose", "continuous-acc"):
        ref, _ = _reference(sc, controller, {"camera-rotation": 0.2})
        got, _ = _fast(sc, controller, {"camera-rotation": 0.2})
        assert_equivalent(got, ref, controller, atol=_atol(scenario, controller))


# --- the criterion itself: it tolerates rounding and catches bugs ------------------------------

#: the sliding-mode laws that start on their surface (phi(0) is rounding noise)
ON_SURFACE = ["smc-acc-pinv", "smc-acc-transpose", "smc-jerk-pinv", "smc-jerk-transpose"]


def _moved_reference(job):
    scenario, controller, errors = job
    return _reference(_short(scenario), controller, errors, dq0=1e-12 * _unit(0))[0]


@pytest.mark.parametrize("scenario", ["positioning", "tracking"])
def test_the_criterion_accepts_what_rounding_alone_does(scenario, pool):
    """The reference against itself with q(0) moved by 1e-12 rad (an order above the fast
    path's own difference after 300 samples here), for every sliding-mode law and
    continuous-acc, without and with the combined errors: the criterion holds. Where a law starts
    on its surface (phi(0) is rounding noise) the signs part at the first sample, so the
    relaxed branch (the state at k*, the divergence bounds, equal statuses) is exercised: in at
    least 4 of those 8 runs (all 8 here)."""
    cases = [(scenario, c, e) for c in ON_SURFACE + ["smc-vel-pinv", "smc-vel-transpose",
                                                     "continuous-acc"] for e in ({}, COMBINED)]
    _prefetch(pool, [(scenario, c, _key(e), "given") for _, c, e in cases])
    parted = 0
    for (_, controller, errors), moved in zip(cases, pool.map(_moved_reference, cases)):
        ref = _short_reference(scenario, controller, _key(errors))
        try:
            k = assert_equivalent(moved, ref, controller, atol=_atol(scenario, controller,
                                                                         "difference"))
        except AssertionError as exc:
            raise AssertionError(f"{controller}, errors {errors}: {exc}") from None
        parted += controller in ON_SURFACE and k < len(ref.t)
    assert parted >= 4, parted


def _scale_u_plus(factor):
    def mutate(s):
        s.controller.u_plus = s.controller.u_plus * factor
    return mutate


def _surface_gain(factor):
    def mutate(s):
        surface = copy.copy(s.controller.surface)
        object.__setattr__(surface, "K1", surface.K1 * factor)
        s.controller.surface = surface
    return mutate


@pytest.mark.parametrize("scenario, controller, bug", [
    ("tracking", "smc-acc-pinv", _scale_u_plus(1.001)),       # 0.1 % wrong switching gain
    ("positioning", "smc-jerk-pinv", _scale_u_plus(1.001)),   # ... on a start on the surface
    ("positioning", "smc-acc-transpose", _surface_gain(-1.0)),  # phi = e' - Ka e
    ("tracking", "smc-jerk-transpose", _surface_gain(-1.0)),  # phi = e'' - Kj1 e' + Kj2 e
    ("positioning", "continuous-acc", _surface_gain(1.001)),  # 0.1 % wrong Ka
    ("tracking", "continuous-acc", _surface_gain(-1.0)),      # under the looser tolerance
    ("positioning", "continuous-vel", _surface_gain(1.001)),
], ids=["u+-smc-acc", "u+-on-surface", "sign-K1-acc", "sign-K1-jerk", "Ka-continuous-acc",
        "sign-Ka-continuous-acc-tracking", "lambda-continuous-vel"])
def test_the_criterion_catches_a_wrong_gain_or_sign(scenario, controller, bug):
    """Bugs injected into the fast path's setup fail the criterion. Its limit: on the tracking
    task continuous-acc keeps ``|e|`` below 8e-6, so a 0.1 % error of Ka moves its command by
    only 2.8e-7, no more than rounding alone (1.7e-7) and under the 1e-6 of that case (a 1 %
    error: 1.5e-6, caught; the flipped sign: 1.3e-3)."""
    sc = _short(scenario)
    ref = _short_reference(scenario, controller)
    for derivatives in ("analytic", "difference"):  # the correct path passes
        assert_equivalent(_fast(sc, controller, derivatives=derivatives)[0], ref, controller,
                          atol=_atol(scenario, controller, derivatives))
    # the bugs with the reference's differences: the closed forms make phi(0) of the tracking
    # task, which starts on its surface, exactly 0 where the reference's is its differences'
    # noise (1.8e-10 for smc-acc), so the runs part at k* = 0 and the criterion sees only the
    # state there (the divergence bounds then, which a 0.1 % error does not exceed)
    got, _ = _fast(sc, controller, mutate=bug, derivatives="difference")
    with pytest.raises(AssertionError, match=r"max \|fast - reference\|"):
        assert_equivalent(got, ref, controller, atol=_atol(scenario, controller, "difference"))


# --- bit for bit where the BLAS rounds alike ----------------------------------------------------

def _assert_identical(a, b):
    assert a.status == b.status and a.message == b.message
    assert np.array_equal(a.t, b.t)
    for k in SIGNALS:
        assert np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True), k


@bit_exact
@pytest.mark.parametrize("scenario, controller", [
    ("positioning", "smc-jerk-transpose"), ("positioning", "continuous-acc"),
    ("tracking", "smc-jerk-pinv"), ("tracking", "smc-acc-transpose")])
def test_lapack_pseudoinverse_gives_the_reference_bit_for_bit(scenario, controller):
    sc = _short(scenario)
    errors = COMBINED if controller.startswith("smc-jerk") else {}
    ref = _short_reference(scenario, controller, _key(errors))
    _assert_identical(_fast(sc, controller, errors, pinv="lapack")[0], ref)
    # the Jacobi SVD takes the closed forms (its default), the reference differentiates: the
    # module's tolerance of the pair
    jac, _ = _fast(sc, controller, errors, pinv="jacobi")
    assert_equivalent(jac, ref, controller, atol=_atol(scenario, controller))


@bit_exact
@pytest.mark.parametrize("scenario", ["positioning", "tracking"])
def test_a_camera_offset_gives_the_reference_bit_for_bit(scenario):
    sc = scenario_from_dict(_short(scenario), {"cMe": (0.0, 0.07, -0.05, 0.1, 0.0, -np.pi / 2)})
    for controller in ("smc-jerk-pinv", "smc-acc-transpose", "continuous-acc"):
        ref, _ = _reference(sc, controller, {"camera-rotation": 0.2})
        _assert_identical(_fast(sc, controller, {"camera-rotation": 0.2}, pinv="lapack")[0], ref)


def test_the_jacobi_pseudoinverse_is_equivalent_too():
    for scenario, controller in (("positioning", "smc-jerk-transpose"),
                                 ("tracking", "smc-jerk-pinv"), ("tracking", "smc-acc-pinv")):
        errors = COMBINED if controller.startswith("smc-jerk") else {}
        ref = _short_reference(scenario, controller, _key(errors))
        got, _ = _fast(_short(scenario), controller, errors, pinv="jacobi")
        assert_equivalent(got, ref, controller, atol=_atol(scenario, controller))


# --- whole runs ---------------------------------------------------------------------------------

#: full-length comparisons: (scenario, controller, errors)
FULL = [("positioning", "smc-acc-transpose", {}), ("positioning", "smc-jerk-pinv", {}),
        ("tracking", "smc-jerk-transpose", {}), ("tracking", "continuous-acc", {})]
METRICS = ("max_error_norm", "max_translation_error", "max_rotation_error",
           "max_abs_translation_component", "initial_error_norm", "final_error_norm",
           "phi_band", "path_deviation", "max_joint_speed")
#: Relative spread (max - min) / reference of each summary metric of the FULL runs when q(0)
#: moves by 1e-15, 1e-12 and 1e-9 rad (3 random directions each, 10 runs), measured with
#: ``python3 tests/fast_tolerances.py full`` on this AMD EPYC. None: the metric is rounding
#: noise itself (the tracking task starts with e = 0), compared in absolute terms only.
SPREAD = {
    ("positioning", "smc-acc-transpose"): {
        "max_error_norm": 1.8e-9, "max_translation_error": 2.4e-9, "max_rotation_error": 2.1e-9,
        "max_abs_translation_component": 2.4e-9, "initial_error_norm": 1.8e-9,
        "final_error_norm": 1.0e-1, "phi_band": 8.1e-2, "path_deviation": 3.0e-2,
        "max_joint_speed": 6.3e-3},
    ("positioning", "smc-jerk-pinv"): {
        "max_error_norm": 9.9e-10, "max_translation_error": 6.2e-9, "max_rotation_error": 1.3e-9,
        "max_abs_translation_component": 6.4e-9, "initial_error_norm": 9.9e-10,
        "final_error_norm": 1.1e-4, "phi_band": 8.5e-6, "path_deviation": 6.8e-4,
        "max_joint_speed": 5.7e-6},
    ("tracking", "smc-jerk-transpose"): {
        "max_error_norm": 5.3e-2, "max_translation_error": 4.7e-2, "max_rotation_error": 4.8e-2,
        "max_abs_translation_component": 4.7e-2, "initial_error_norm": None,
        "final_error_norm": 1.1e-1, "phi_band": 1.6e-2, "path_deviation": 2.9e-4,
        "max_joint_speed": 8.7e-4},
    ("tracking", "continuous-acc"): {
        "max_error_norm": 2.0e-6, "max_translation_error": 1.9e-6, "max_rotation_error": 1.4e-5,
        "max_abs_translation_component": 1.4e-6, "initial_error_norm": None,
        "final_error_norm": 2.4e-6, "phi_band": 1.2e-4, "path_deviation": 5.7e-10,
        "max_joint_speed": 2.2e-9},
}
#: absolute tolerance of every metric (for those near 0: the tracking task's initial error)
SUMMARY_ATOL = 1e-12


def summary_rtol(spread):
    """Twice the spread, rounded up to 1, 2 or 5 x 10^k, and at least 1e-6 (0: absolute only)."""
    if spread is None:
        return 0.0
    x = max(2.0 * spread, 1e-6)
    k = np.floor(np.log10(x))
    return float(min(m * 10.0 ** k for m in (1, 2, 5, 10) if m * 10.0 ** k >= x * (1 - 1e-12)))


def _reference_summary(job):
    name, controller, errors = job
    result, setup = _reference(get_scenario(name), controller, errors)
    return summarize(result, setup, KukaKR6R900()), result


@pytest.fixture(scope="module")
def full_references(pool):
    return list(pool.map(_reference_summary, FULL))


def test_full_runs_give_the_reference_summaries(full_references):
    """Full-length runs: statuses, lengths and the joint-limit verdicts equal; every summary
    metric within ``summary_rtol(SPREAD)`` relative (and :data:`SUMMARY_ATOL` absolute).

    The reference itself moves by up to 10 % (final error and phi band of the positioning SMC
    with J^T, the tracking jerk SMC's max error by 5 %) when q(0) moves by 1e-15 rad: a
    machine whose rounding makes one sign of phi differ may legitimately land anywhere in that
    spread, so the tolerance is twice it. Here (no sign differs) the fast path is much closer:
    at most 2.8e-8 relative for the sliding-mode runs, 3.1e-5 (phi band) and 9.1e-7 (max error)
    for continuous-acc on the tracking task. Such loose bounds catch gross bugs only: a 1 %
    error of u+ or of K1 puts the positioning runs' and continuous-acc's summaries outside them
    (the tracking jerk SMC's: 10 %), a flipped sign every run's; the trajectory tests above
    catch 0.1 %.
    """
    for (name, controller, errors), (ref, _) in zip(FULL, full_references):
        got, setup = _fast(get_scenario(name), controller, errors)
        s = summarize(got, setup, KukaKR6R900())
        assert s["status"] == ref["status"] == "ok" and s["steps"] == ref["steps"]
        for k in ("joint_limits_respected", "joint_speed_limits_respected"):
            assert s[k] == ref[k], (name, controller, k)
        for k in METRICS:
            rtol = summary_rtol(SPREAD[name, controller][k])
            assert s[k] == pytest.approx(ref[k], rel=rtol, abs=SUMMARY_ATOL), \
                (name, controller, k, s[k], ref[k], rtol)


def test_summary_tolerances():
    assert [summary_rtol(x) for x in (None, 0.0, 1.8e-9, 3e-7, 5.3e-2, 1.0e-1, 1.2e-4)] == \
        [0.0, 1e-6, 1e-6, 1e-6, 0.2, 0.2, 0.0005]
    assert set(SPREAD) == {(n, c) for n, c, _ in FULL}
    assert all(set(v) == set(METRICS) for v in SPREAD.values())


@bit_exact
def test_full_runs_with_lapack_give_the_reference_summaries_exactly(full_references):
    for (name, controller, errors), (ref, _) in zip(FULL, full_references):
        got, setup = _fast(get_scenario(name), controller, errors, pinv="lapack")
        exact = summarize(got, setup, KukaKR6R900())
        for k in METRICS + ("status", "steps", "joint_limits_respected",
                            "joint_speed_limits_respected"):
            assert exact[k] == ref[k], (name, controller, k)


# --- stops ------------------------------------------------------------------------------------

def test_leaving_the_workspace_stops_both_paths_at_the_same_sample():
    # the moving target goes out of reach after about 17 s (docs/conventions.md sec. 4)
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 25.0, "ts": 2e-3})
    ref, _ = _reference(sc, "smc-acc-pinv")
    assert ref.status == "left-workspace" and 17.0 < ref.t[-1] < 18.5
    # near the boundary J_s is ill-conditioned: the inverse's rounding grows, the stop does not
    for pinv in ("lu", "lapack"):
        got, _ = _fast(sc, "smc-acc-pinv", pinv=pinv, derivatives="difference")
        assert got.status == ref.status and got.message == ref.message
        assert len(got.t) == len(ref.t)
        assert np.abs(got.q - ref.q).max() < 1e-6
    # with the closed forms the SMC parts from the reference at its first samples (phi(0) is
    # exactly 0, the reference's its differences' noise): the same stop sample, q within 5 x
    # the reference's own spread there (q(0) moved by 1e-15 rad: the same stop, the joint
    # speed in the message 18.9 rad/s for 14.5, |dq| up to 7.2e-4 rad in the last samples;
    # the closed forms: 15.1 rad/s, 1.5e-4 rad)
    got, _ = _fast(sc, "smc-acc-pinv")
    assert got.status == ref.status and len(got.t) == len(ref.t)
    assert got.message.split(":")[0] == ref.message.split(":")[0]
    assert np.abs(got.q - ref.q).max() < 3.6e-3
    if fast.blas_compatible():
        _assert_identical(_fast(sc, "smc-acc-pinv", pinv="lapack")[0], ref)


def test_non_finite_commands_and_states_stop_both_paths_alike():
    # a switching gain so large that the command overflows at once
    sc = scenario_from_dict(get_scenario("positioning"), {"duration": 0.01, "u_plus_pinv": 1e308})
    ref, _ = _reference(sc, "smc-vel-pinv")
    got, _ = _fast(sc, "smc-vel-pinv")
    assert ref.status == "non-finite" and "command" in ref.message
    assert_equivalent(got, ref, "smc-vel-pinv")
    # a finite command that the low-level error (eq. 59) turns into an infinite joint speed:
    # the state is non-finite at the next sample
    base = scenario_from_dict(get_scenario("positioning"), {"duration": 0.01})
    u1 = np.abs(_reference(base, "smc-vel-pinv")[0].command[0])  # u+ = 1
    from smcvs.sim.model_errors import P_JOINT
    grow = P_JOINT * np.sign(_reference(base, "smc-vel-pinv")[0].command[0]) > 0
    # joints where u + c_e p |u| = (1 + c_e) u: the largest command is 1e308 (finite), and
    # c_e makes (1 + c_e) u overflow on a growing joint
    ce = 3.0 * u1.max() / u1[grow].max()
    sc = scenario_from_dict(base, {"u_plus_pinv": 1e308 / u1.max()})
    ref, _ = _reference(sc, "smc-vel-pinv", {"low-level": ce})
    assert ref.status == "non-finite" and "joint state" in ref.message and len(ref.t) == 1
    for pinv in ("lu", "lapack"):
        got, _ = _fast(sc, "smc-vel-pinv", {"low-level": ce}, pinv=pinv)
        assert np.array_equal(np.isfinite(got.qd), np.isfinite(ref.qd))
        # commands of about 1e308: the relative tolerance of the inverse, 1e-12
        assert_equivalent(got, ref, "smc-vel-pinv", atol=1e-12 * 1e308)


def test_a_singular_jacobian_stops_the_pinv_law_alike():
    # with DH_e = 100 % (eq. 63) the controller's arm has a2 = 0: its J_s has lost rank while
    # the true one has not
    sc = _short("positioning")
    for controller in ("smc-acc-pinv", "continuous-vel"):
        ref, _ = _reference(sc, controller, {"dh": 1.0})
        got, _ = _fast(sc, controller, {"dh": 1.0})
        assert ref.status == "singular"
        assert_equivalent(got, ref, controller)


# --- batches, fallbacks, the runner --------------------------------------------------------------

def test_batch_equals_single_runs():
    """The batch and the single runs use the same kernels: bit for bit on any CPU."""
    jobs = [("positioning", "smc-acc-transpose", {}), ("tracking", "smc-jerk-pinv", COMBINED),
            ("positioning", "continuous-acc", {"joint": 0.1}), ("tracking", "smc-vel-pinv", {}),
            ("positioning", "smc-jerk-transpose", {"dh": 0.1})]
    setups = [build_run(_short(n), c, errors=ModelErrors.from_mapping(e)) for n, c, e in jobs]
    singles = [fast.simulate_fast(build_run(_short(n), c, errors=ModelErrors.from_mapping(e)))
               for n, c, e in jobs]
    # two chunks, runs of different lengths
    batch = fast.simulate_batch(setups, max_rows=2 * SHORT)
    for a, b in zip(batch, singles):
        _assert_identical(a, b)
    lens = fast.simulate_batch(setups[:2], duration=[SHORT * 1e-3, 0.5 * SHORT * 1e-3],
                               reduce=lambda r, s: len(r.t))
    assert lens == [SHORT, SHORT // 2]


def test_unsupported_setups_are_named_and_fall_back():
    s = build_run(_short("positioning"), "smc-acc-pinv")
    s.controller.u_plus_schedule = lambda phi: 1.0
    ok, why = fast.supported(s)
    assert not ok and "switching gain" in why
    with pytest.raises(fast.Unsupported):
        fast.simulate_fast(s)
    (res,) = fast.simulate_batch([s])
    assert res.extra["engine"] == "reference" and res.status == "ok"


def test_runner_uses_the_fast_engine_and_falls_back():
    from smcvs.study.runner import run
    sc = _short("tracking")
    s_fast, r_fast = run(sc, "smc-acc-pinv")
    s_ref, r_ref = run(sc, "smc-acc-pinv", engine="reference")
    assert s_fast["engine"] == "fast" and s_ref["engine"] == "reference"
    assert_equivalent(r_fast, r_ref, "smc-acc-pinv", atol=_atol("tracking", "smc-acc-pinv"))
    # the SMC starts on its surface, so the runs part at the first samples (phi(0) is exactly 0
    # with the closed forms, the reference's differences' noise there): the reference itself
    # moves this metric by up to 1.7e-7 relative when q(0) moves by 1e-15 rad (the fast path:
    # 1.7e-8; 1.7e-15 with derivatives="difference")
    assert s_fast["max_error_norm"] == pytest.approx(s_ref["max_error_norm"], rel=5e-7)
