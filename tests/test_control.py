import numpy as np
import pytest

from smcvs.control import (ContinuousVS, DerivativeEstimator, LowPassIIR, Measurement,
                           SlidingModeVS, SlidingSurface, adjugate_saturated, chattering_band, dls,
                           gain_bound_pinv, gain_bound_transpose, make_controller, make_inverse,
                           pinv, sliding_mode_action, tsvd)
from smcvs.errors import ParameterError, SingularityError

RNG = np.random.default_rng(3)
J = RNG.normal(size=(6, 6))


def singular_pair(eps):
    """A 6x6 matrix with smallest singular value eps, and its SVD pieces."""
    U, _, Vt = np.linalg.svd(RNG.normal(size=(6, 6)))
    S = np.array([3.0, 2.0, 1.5, 1.0, 0.5, eps])
    return (U * S) @ Vt


def test_regular_inverses_equal_the_pseudoinverse_away_from_singularities():
    P = np.linalg.pinv(J)
    assert np.allclose(pinv(J), P)
    assert np.allclose(adjugate_saturated(J, eps=1e12), P, atol=1e-9)
    assert np.allclose(tsvd(J, tol=1e-6), P)
    assert np.allclose(dls(J, 1e-6), P, atol=1e-6)


@pytest.mark.parametrize("eps", [0.0, 1e-14, 1e-9, 1e-5])
def test_inverses_at_and_near_a_singular_configuration(eps):
    Js = singular_pair(eps)
    if eps < 1e-9:
        with pytest.raises(SingularityError):
            pinv(Js)
    lam, tol, sat = 0.05, 1e-3, 1e4
    assert np.linalg.norm(dls(Js, lam), 2) <= 1 / (2 * lam) + 1e-9
    assert np.linalg.norm(tsvd(Js, tol), 2) <= 1 / tol + 1e-9
    A = adjugate_saturated(Js, sat)
    assert np.all(np.isfinite(A))
    # eq. 49: magnitude saturated at eps * ||J^T adj(J J^T)||, direction of the pseudoinverse
    s = np.linalg.svd(Js, compute_uv=False) ** 2
    adj_norm = np.linalg.norm(Js, 2) * max(np.prod(np.delete(s, i)) for i in range(6))
    assert np.linalg.norm(A, 2) <= sat * adj_norm * (1 + 1e-9)
    if eps >= 1e-9:  # (below, J J^T's eigenvalues are not resolved in float64)
        P = np.linalg.pinv(Js)
        assert np.allclose(A / np.linalg.norm(A), P / np.linalg.norm(P), atol=1e-6)


def test_make_inverse_rejects_unknown_kind_and_bad_options():
    with pytest.raises(ParameterError, match="inverse"):
        make_inverse("cholesky")
    with pytest.raises(ParameterError, match="damping"):
        make_inverse("dls", damping=-1)


def test_theorem1_gain_bounds_and_band():
    Lg = RNG.normal(size=(3, 4))
    Lf = np.array([0.3, -0.2, 0.1])
    lam = np.linalg.eigvalsh(Lg @ Lg.T)[0]
    assert np.isclose(gain_bound_transpose(Lf, Lg), 0.6 / lam)
    assert np.isclose(gain_bound_pinv(Lf), 0.6)
    assert np.allclose(chattering_band(1e-3, 0.5, 6), 5e-4)
    with pytest.raises(ParameterError, match="ts"):
        chattering_band(-1e-3, 0.5)


@pytest.mark.parametrize("inverse,margin", [("pinv", 1.2), ("transpose", 1.2)])
def test_theorem1_reaches_the_surface_in_finite_time_on_a_linear_system(inverse, margin):
    # x' = f + g u with a bounded unknown drift f: phi = x must reach 0 and stay in the band.
    rng = np.random.default_rng(0)
    g = rng.normal(size=(3, 3)) + 2 * np.eye(3)
    x = np.array([1.0, -0.5, 0.8])
    ts = 1e-4
    f_max = 0.5
    bound = (np.sqrt(3) * f_max / np.linalg.eigvalsh(g @ g.T)[0] if inverse == "transpose"
             else 3 * f_max)
    u_plus = margin * bound
    reached = None
    for k in range(200000):
        f = f_max / np.sqrt(3) * np.array([np.sin(k * ts), np.cos(2 * k * ts), 1.0])
        x = x + ts * (f + g @ sliding_mode_action(g, x, u_plus, inverse))
        if reached is None and np.abs(x).max() < 50 * ts * u_plus:
            reached = k * ts
            break
    assert reached is not None and reached < 20.0


def test_surfaces_from_time_constants():
    s = SlidingSurface.from_time_constants(0.4, 0.2)
    assert np.isclose(s.K1, 0.6) and np.isclose(s.K2, 0.08)
    assert np.allclose(sorted(s.time_constants()), [0.2, 0.4])
    e, ed, edd = np.ones(6), 2 * np.ones(6), 3 * np.ones(6)
    assert np.allclose(s.phi(e, ed, edd), 1 + 0.6 * 2 + 0.08 * 3)
    assert np.allclose(SlidingSurface.acceleration(5).phi(e, ed), 11)
    with pytest.raises(ParameterError, match="Ka"):
        SlidingSurface.acceleration(0.0)
    with pytest.raises(ParameterError, match="e_dot"):
        SlidingSurface.acceleration(1.0).phi(e)


def test_smc_laws_are_the_printed_equations():
    e, ed, edd = RNG.normal(size=6), RNG.normal(size=6), RNG.normal(size=6)
    m = Measurement(e=e, J=J, e_dot=ed, e_ddot=edd)
    Ka, Kj1, Kj2, up = 0.4, 1.9, 0.4, 0.5
    P = np.linalg.pinv(J)
    assert np.allclose(make_controller("smc-vel-pinv", Ka, Kj1, Kj2, up).command(m),
                       -P @ np.sign(e) * up)                                      # eq. 28
    assert np.allclose(make_controller("smc-acc-transpose", Ka, Kj1, Kj2, up).command(m),
                       -J.T @ np.sign(e + Ka * ed) * up / Ka)                     # eq. 33
    assert np.allclose(make_controller("smc-acc-pinv", Ka, Kj1, Kj2, up).command(m),
                       -P @ np.sign(e + Ka * ed) * up / Ka)                       # eq. 34
    assert np.allclose(make_controller("smc-jerk-transpose", Ka, Kj1, Kj2, up).command(m),
                       -J.T @ np.sign(e + Kj1 * ed + Kj2 * edd) * up / Kj2)       # eq. 39
    assert np.allclose(make_controller("smc-jerk-pinv", Ka, Kj1, Kj2, up).command(m),
                       -P @ np.sign(e + Kj1 * ed + Kj2 * edd) * up / Kj2)         # eq. 40


def test_continuous_laws_and_target_motion_estimates():
    e, ed, edd = RNG.normal(size=6), RNG.normal(size=6), RNG.normal(size=6)
    qd, qdd, dedt, ddedt, jdq = (RNG.normal(size=6) for _ in range(5))
    P = np.linalg.pinv(J)
    m = Measurement(e=e, J=J, e_dot=ed, e_ddot=edd, q_dot=qd, q_ddot=qdd, de_dt=dedt,
                    dde_dt=ddedt, Jdot_qdot=jdq)
    assert np.allclose(ContinuousVS("vel", Ka=0.4).command(m), -P @ (e / 0.4 + dedt))  # eq. 43
    assert np.allclose(ContinuousVS("acc", Kj1=1.9, Kj2=0.4).command(m),
                       -P @ (e / 0.4 + 1.9 / 0.4 * ed + jdq + ddedt))               # eq. 46
    est = ContinuousVS("vel", Ka=0.4, target_motion="estimate").command(m)        # eq. 44
    assert np.allclose(est, -P @ (e / 0.4 + ed - J @ qd))
    est = ContinuousVS("acc", Kj1=1.9, Kj2=0.4, target_motion="estimate").command(m)  # eq. 47
    assert np.allclose(est, -P @ (e / 0.4 + 1.9 / 0.4 * ed + jdq + edd - J @ qdd - jdq))
    with pytest.raises(ParameterError, match="de_dt"):
        ContinuousVS("vel", Ka=0.4).command(Measurement(e=e, J=J))


def test_unknown_controller_and_bad_gain():
    with pytest.raises(ParameterError, match="controller"):
        make_controller("smc-snap-pinv", 1, 1, 1, 1)
    with pytest.raises(ParameterError, match="u_plus"):
        make_controller("smc-acc-pinv", 1, 1, 1, -1)


def test_lowpass_and_backward_euler():
    f = LowPassIIR(0.4)
    y = [f.update([1.0])[0] for _ in range(3)]
    assert np.isclose(y[0], 1.0)
    f.reset()
    f.update([0.0])
    assert np.isclose(f.update([1.0])[0], 0.6)  # y = 0.4*0 + 0.6*1
    d = DerivativeEstimator(0.1)
    out = [d.update([0.5 * (0.1 * k) ** 2]) for k in range(5)]
    assert np.isclose(out[-1][1][0], (0.5 * 0.16 - 0.5 * 0.09) / 0.1)
    assert np.isclose(out[-1][2][0], 1.0)  # second difference of t^2/2
    with pytest.raises(ParameterError, match="pole"):
        LowPassIIR(1.0)


def test_pinv_of_a_zero_jacobian_is_a_clean_singularity_error():
    import warnings

    from smcvs.control.inverses import pinv
    from smcvs.errors import SingularityError
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 RuntimeWarning on the way to the error
        with pytest.raises(SingularityError, match="sigma_min/sigma_max = 0 <"):
            pinv(np.zeros((6, 6)))


def test_make_controller_refuses_bad_values_even_of_unused_gains():
    from smcvs.control import make_controller
    assert make_controller("smc-jerk-pinv", Ka=None, Kj1=1.9, Kj2=0.4, u_plus=1.0).order == "jerk"
    assert make_controller("smc-vel-pinv", Ka=None, Kj1=None, Kj2=None, u_plus=1.0)
    assert make_controller("continuous-vel", Ka=0.4, Kj1=None, Kj2=None, u_plus=None)
    with pytest.raises(ParameterError, match="invalid Ka=0.0.*smc-jerk-pinv does not use Ka"):
        make_controller("smc-jerk-pinv", Ka=0.0, Kj1=1.9, Kj2=0.4, u_plus=1.0)
    with pytest.raises(ParameterError, match="invalid Ka=nan"):
        make_controller("smc-vel-pinv", Ka=float("nan"), Kj1=1, Kj2=1, u_plus=1.0)
    with pytest.raises(ParameterError, match="invalid u_plus=True"):
        make_controller("continuous-acc", Ka=1, Kj1=1, Kj2=1, u_plus=True)
    with pytest.raises(ParameterError, match="Ka"):
        make_controller("smc-acc-pinv", Ka=0.0, Kj1=1.9, Kj2=0.4, u_plus=1.0)
    with pytest.raises(ParameterError, match="Kj2"):
        make_controller("smc-jerk-pinv", Ka=0.4, Kj1=1.9, Kj2=-1.0, u_plus=1.0)


def test_jacobian_rate_matches_the_analytic_derivative():
    from smcvs.spatial import jacobian_rate
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 3))

    def J(q):  # J_ij(q) = A_ij sin(q_j) q_0
        return A * np.sin(q) * q[0]

    def Jdot_qd(q, qd):  # d/dt of J along q' = qd, times qd
        dJ = A * (np.cos(q) * qd * q[0] + np.sin(q) * qd[0])
        return dJ @ qd
    for _ in range(5):
        q, qd = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(jacobian_rate(J, q, qd), Jdot_qd(q, qd), rtol=1e-6, atol=1e-9)
    assert np.array_equal(jacobian_rate(J, q, np.zeros(3)), np.zeros(4))
