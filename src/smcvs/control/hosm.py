"""Higher-order sliding-mode visual-servoing laws on the paper's sliding variables (beyond it).

The paper's laws (eqs. 12, 21; 27-28, 33-34) apply ``sign(phi)`` to the command itself: the
command switches at the sampling rate with amplitude ``u+`` (the chattering of eq. 41). Two
families of higher-order sliding modes give a continuous (or almost everywhere continuous)
command with the same structure ``u = -(1/c) J_s^# w`` (``#`` = ``+`` or ``T``, ``c`` the
scalar of ``L_g phi = c J_s``: 1 for ``phi_v = e``, ``Ka`` for ``phi_a = e + Ka e'``, eqs. 25,
31), component-wise on ``phi``:

* **Super-twisting** (Levant 1993, Int. J. Control 58(6):1247-1263), on ``phi_v`` with a joint
  velocity command (``sta-vel-*``) or on ``phi_a`` with a joint acceleration command
  (``sta-acc-*``)::

      w = k1 |phi|^(1/2) sign(phi) - v,     v' = -k2 sign(phi)                          (H1)

  With the pseudoinverse, ``phi' = p - w`` where ``p = L_f phi`` (eq. 22: ``de/dt`` for
  ``phi_v``; ``e' + Ka (J_s' q' + de'/dt)`` for ``phi_a``). If ``|p'| <= L`` component-wise,
  ``phi = phi' = 0`` is reached in finite time (second-order sliding) under Levant's
  sufficient condition ``k2 > L``, ``k1^2 >= 4 L (k2 + L) / (k2 - L)`` (Levant 1993; 1998,
  Automatica 34(3):379-384, with the control gain exactly 1; for a coefficient ``g in [Km,
  KM]``, ``phi' = p - g w``, the same for ``g k1``, ``g k2``, bounded over ``g``).
  ``sta_gains`` gives that choice (``rule='sufficient'``, ``k2 = 2 L / Km``) or Levant's
  recommended ``k1 = 1.5 sqrt(L)``,
  ``k2 = 1.1 L`` (``rule='recommended'``, Levant 1998; not covered by the sufficient
  condition, the usual practice). The command is continuous: ``v`` is an integral, and
  ``|phi|^(1/2) sign(phi)`` is continuous. Sampled at ``Ts`` (``v`` by forward Euler), the
  accuracy is ``|phi| = O(Ts^2)``, ``|phi'| = O(Ts)`` (Levant 1993) instead of the ``O(Ts)``
  band of eq. 41. With the transpose ``phi' = p - J_s J_s^T w``: a positive-definite coupling,
  the scalar conditions are then heuristics (as eq. 13's ``eig_min`` for the sign law).

* **Quasi-continuous second-order SMC** (Levant 2005, IEEE Trans. Autom. Control
  50(11):1812-1816), on ``phi_v = e`` with a joint acceleration command (``qc2-acc-*``:
  ``e`` has relative degree 2 with respect to ``q''``, ``e'' = J_s q'' + J_s' q' + de'/dt``,
  eq. 4)::

      w = alpha (e' + beta |e|^(1/2) sign(e)) / (|e'| + beta |e|^(1/2) + eps),
      q''_c = -J_s^# w                                                                  (H2)

  with ``eps = 0`` (Levant's law) continuous everywhere except at ``e = e' = 0``; ``|w| <=
  alpha``. ``e = e' = 0`` is reached in finite time for ``alpha`` large enough given ``beta``
  (Levant 2005, Theorem 1; no closed form): on the ideal curve ``e' = -beta |e|^(1/2)
  sign(e)``, ``e'' = beta^2 / 2``, so ``alpha > C + beta^2 / 2`` with ``|J_s' q' + de'/dt| <=
  C`` is necessary. With an input coefficient ``g`` (``e'' = g w + ...``, ``g in [Km, KM]``,
  Levant 2005's setting) it reads ``Km alpha > C + beta^2 / 2``. ``eps > 0`` is the
  regularized form (a small constant in the denominator, a boundary layer: the law is then
  continuous everywhere and ``e = e' = 0`` is kept only up to a band that shrinks with
  ``eps``): the defaults of
  :func:`make_hosm_controller` take ``eps = alpha Ts``, the size of ``|e'|`` that the sampled
  law cannot resolve anyway (its accuracy is ``|e| = O(Ts^2)``, ``|e'| = O(alpha Ts)``,
  Levant 2005), so the accuracy order is kept, and ``beta^2 = alpha / 16`` (below).

* **Implicit super-twisting** (Brogliato, Polyakov & Efimov 2020, IEEE Trans. Autom. Control
  65(8):3707-3713), the same H1 on the same ``phi`` discretized by implicit Euler instead of
  sampled (``ista-vel-*``, ``ista-acc-*``). With ``h = Ts`` and the set-valued
  ``s in Sgn(phi_{k+1})``, the law chooses the next ``phi`` of the nominal ``phi' = -w``::

      phi_{k+1} = phi_k + h (-k1 |phi_{k+1}|^(1/2) s + v_{k+1}),  v_{k+1} = v_k - h k2 s   (H3)

  solved in closed form per component: ``z = phi_k + h v_k``; if ``|z| <= h^2 k2`` then
  ``phi_{k+1} = 0`` and ``s = z / (h^2 k2)``; otherwise ``s = sign(z)`` and
  ``|phi_{k+1}|^(1/2) = (-h k1 + (h^2 k1^2 + 4 (|z| - h^2 k2))^(1/2)) / 2``; the command is
  ``w_k = (phi_k - phi_{k+1}) / h = k1 |phi_{k+1}|^(1/2) s - v_{k+1}``. The sampled H1
  chatters at ``O(Ts^2)`` in ``phi`` (its ``sqrt`` has an infinite slope at 0); H3 does not
  (Brogliato et al. 2020: no numerical chattering). With a constant perturbation ``p`` and
  exact measurements the sampled loop settles in finite steps, exactly, at ``phi = h p`` (the
  law predicts the nominal ``phi' = -w``, the perturbation acts over the step; ``-v`` is then
  the equivalent control ``p``) and the command is constant (tests/test_hosm.py).

The laws keep state (``v`` of H1 and H3; none for H2) and need the sampling time ``ts`` of their
calls; ``reset()`` clears it. Names and gains: :data:`HOSM_CONTROLLERS`,
:func:`make_hosm_controller`. The compiled fast path (:mod:`smcvs.sim.fast`) runs both laws with
the same operations (``smcvs.sim._fast_hosm``), reading the gains and ``v`` from the objects.

**Gain choices, and why** (issue 16; measured by :mod:`smcvs.study.beyond`, never per seed).
The defaults follow the rule of the paper's switching gain: the paper takes ``u+`` as the
bound of the perturbation ``||L_f phi||`` (Sec. 3, eqs. 13, 22), so the super-twisting law
takes ``L = u+`` and Levant's *sufficient* condition with equality for a control
coefficient within ``1 +- c``, ``c =`` :data:`INPUT_MARGIN` ``= 0.2`` (``k2 = 2L/0.8 =
2.5 L``, ``k1 = sqrt(4 L (2 (1.2/0.8) + 1)) / 0.8 = 5 sqrt(L)``; :func:`sta_gains`), and the
quasi-continuous law the authority of the paper's acceleration law, ``alpha = u+/Ka`` with
``J_s^+`` and :data:`QC2_TRANSPOSE_AUTHORITY` ``= 2`` times it with ``J_s^T``, with
``beta = sqrt(alpha) / 4`` and ``eps = alpha Ts``.

*Why the input margin* ``c = 0.2`` (issue 16, the robustness must-hold). The first default
was Levant's condition for ``phi' = p - w`` exactly (``c = 0``: ``k2 = 2L``, ``k1 = sqrt(12
L)``). The Sec. 10.3 errors act on the control coefficient: the low-level error of eqs.
59-60 executes ``(1 +- c_e)`` times the command (``c_e = 0.2``), and with ``J_s^T`` the
coefficient is ``J_s J_s^T`` itself, whose smallest eigenvalue falls to 0.015 on the Sec. 10
task (t = 11-13 s). There, in the law's own coordinates, the perturbation ``(J_s
J_s^T)^{-1} p`` changes at up to 4.4 per s^2 against ``k2 = 2 u+ = 4`` (``sta-vel-transpose``,
error-free run): the integral cannot follow it, and ``max ||e||`` is set by that passage, which
the low-level errors lengthen (x3.5, x9.7). The condition written for a coefficient in
``[1 - c, 1 + c]`` with ``c`` the paper's own low-level error bound is the rule, the same for
every law, error and task. Measured (member 0, fast path; ratio to the error-free run, worst
error): ``sta-vel-transpose`` x9.7 -> x1.12, ``sta-vel-pinv`` x2.68 -> x2.30, ``sta-acc-*``
and ``ista-acc-*`` unchanged within x1.23; the Sec. 10 total variation about doubles
(``sta-vel-transpose`` 468 -> 1.03e3 per s against the sign law's 2.96e4). The cost on the
Sec. 11 twin (tracking, 0.25 px, 8 seeds, observer): ``sta-acc-pinv``'s total variation
1.36 -> 2.68 per s (the sign law's 1.2), ``ista-acc-pinv``'s 0.83 -> 1.10, at the same
accuracy (max ``|e_T,i|`` 6.0-8.8 mm -> 6.1-8.5 mm).

*Why ``beta^2 = alpha / 16`` and ``eps = alpha Ts``* (issue 16, the robustness must-hold).
With ``eps = 0`` and ``beta = sqrt(alpha)`` (the first default) ``qc2-acc-pinv`` lost the
x3 robustness of Sec. 10.3 by far (ensemble of 8: low-level x3.4e3 [3.55, 2.2e4], camera
x86 [85, 88]). Two causes, each one of the law's two parameters:

* *the sampled discontinuity at* ``e = e' = 0``. The steady state lives there, so the
  sampled command switches with amplitude ``alpha`` as the sign law's does; the printed
  low-level error of eq. 59, ``u + c_e p o |u|``, rectifies that switching into a bias of
  order ``c_e alpha`` (the mechanism that makes the paper's ``smc-acc-transpose`` lose its
  sliding mode under the same error, x450). ``eps = alpha Ts`` removes the switching: on the
  nominal run, member 0, 15 s, reference loop: low-level x2.2e4 -> x1.7, the Sec. 10
  total variation 9.9e3 -> 4.1e3 per s; the camera error stays (x88 -> x128);
* *the margin of the necessary condition* ``Km alpha > C + beta^2 / 2``. Under the camera
  error the believed ``J_s`` differs from the true one by a rotation (0.35 rad about three
  axes), so ``e'' = -J_s J_B^+ w + ...`` couples the components: every component sees the
  others' ``w`` (each up to ``alpha``) as a perturbation, a lower effective ``Km``. With
  ``beta^2 = alpha`` the ideal curve takes half of ``alpha`` and the loop settles on a
  14 Hz orbit of 0.2 mm (x94). The ratio falls with ``beta``: x94 (``beta = sqrt(alpha)``),
  x4.0 (``/2``), x2.3 (``/4``), and x6.7e4 for ``2 sqrt(alpha)`` (5 s runs, ``eps = 0``).
  ``beta^2 = alpha / 16`` leaves ``alpha (1 - 1/32)`` to the perturbation and the input
  errors: the necessary condition then holds down to ``Km = 1/32 + C/alpha``.
  With both: every Sec. 10.3 error within x1.55 on ``qc2-acc-pinv`` (member 0, 15 s), and
  the Sec. 10 total variation 493 per s (the sign law's: 3.1e4).

  *Why twice the authority with* ``J_s^T`` (:data:`QC2_TRANSPOSE_AUTHORITY`). With ``alpha =
  u+/Ka`` ``qc2-acc-transpose`` lost the x3 under the gain reading of the low-level error,
  x3.47 on every member. Its error-free run already leaves the origin at t = 11-13 s (2.7 mm
  in ``e_x``), where ``eig_min(J_s J_s^T)`` is 0.015: the authority ``alpha eig_min = 0.075``
  of ``J_s^T`` in that direction falls short, and a per-joint gain of 0.8 lowers it further
  (9.3 mm). The shape of the curve does
  not restore it (``|w| <= alpha``): ten combinations of ``beta`` in ``[1/8, 1] sqrt(alpha)``
  and ``eps`` in ``[0, 1] alpha Ts`` gave x3.5 to x16 on member 0 (the first rule x12.8). A
  larger authority does, and only with ``J_s^T``: on ``qc2-acc-pinv`` ``alpha = 2 u+/Ka``
  breaks the camera error (x5.5; x6.2 with ``2.5 u+/Ka``), so the factor is the inverse's,
  as the paper's own ``u+`` is (Sec. 10: 0.5 with ``J_s^+``, 2 with ``J_s^T``). Measured on
  ``qc2-acc-transpose`` (member 0, Sec. 10 task, 15 s, fast path; worst ratio over the six
  errors, the error-free max ``||e||``, the total variation against the sign law's 8.2e4 per
  s): factor 1: x3.47 (gain reading), 2.67 mm, 5.6e3 per s; 1.25: x3.50, 0.62 mm; 1.5: x2.73,
  0.26 mm; **2: x1.92 (gain reading; camera x1.18), 0.10 mm, 6.4e3 per s (x12.9 below the
  sign law's)**; 3: x1.66 (low-level), 0.043 mm, 8.2e3 per s; 4: x4.1 (low-level), x3.35
  (camera). 2 is the smallest of these with a margin to x3 (members 0-7: x1.91 to x1.97).

Two alternatives were measured and not adopted:

* Levant's *recommended* ``k1 = 1.5 sqrt(L)``, ``k2 = 1.1 L`` (outside the sufficient
  condition) halves the noisy twin's total variation (0.25 px, tracking, 6 seeds, 30 s:
  8.9 -> 3.9 per s with the backward-Euler derivative, 2.1 -> 0.8 with the model one) but on
  the Sec. 10 task loses the x3 robustness under the camera error of Sec. 10.3
  (``sta-vel-pinv`` x3.9, ``sta-vel-transpose`` x3.3, 4 s runs) -- as the theory warns;
* ``alpha = 2 u+/Ka`` (Levant's necessary ``alpha > C + beta^2/2`` with ``beta^2 = alpha`` and
  ``C <= u+/Ka`` from the paper's bound; measured with the first ``beta = sqrt(alpha)``,
  ``eps = 0``) doubles the Sec. 10 total variation (1.15e4 -> 2.31e4 per s) and leaves the
  camera error at x86 (x94 before): ``alpha``'s size is not the matter, ``beta^2``'s share
  of it is (above).

On the Sec. 11 twin (``smcvs.study.beyond``, 0.25 px, the observer; median [min, max]
over seeds 0-2 / 3-7, one setting for every seed; measured with the first gain rules,
before ``INPUT_MARGIN`` and the regularized H2: the current figures are the reproduction's
``beyond-tv-twin-*`` rows) two things limit H3's ``x10``, measured one at a time. In its inner band ``|z| <= h^2 k2`` (2e-3 per component with the defaults),
where the steady state lives, H3 is the deadbeat ``w_k = phi_k / h``: a fixed gain ``1/h``
on ``phi`` whatever ``k1``, ``k2`` (outside the band ``(1 - |phi_{k+1}|/|z|)/h``, lower for
lower gains).

* *The processing delay* (one control period, 0.1 s): the deadbeat acts on a sample that
  does not yet hold its last command, and the loop keeps an oscillation of about 6 control
  steps (the roots of ``z^2 - z + 1``): on the noise-free positioning twin 16 direction
  changes per joint in the last 5 s and a TV of 0.28 /s there, as over the whole run (so
  the steady-window TV gives the same x4.1; the reaching motion is not what it counts). The
  same runs with ``delay = 0``: TV 0.0066 /s, x350; at 0.25 px x37.8 [35.1, 38.4] /
  x36.9 [35.8, 38.5]. Predicting the observer's ``e``, ``e'`` to the control instant through
  the joints (``e + J_s (q(t) - q_k)``, ``J_s q'(t) + d``; first measured on the reference
  loop, now the observer's default, eq. O3 of :mod:`smcvs.control.observer`) gives the same: x37.3 [35.0, 37.6] / x36.7 [36.2, 38.5] at e_T
  ratio 0.23 / 0.15 (the sign law's TV doubles, 1.16 -> 2.4 /s, when it sees the current
  ``phi``; against its delayed TV H3's 0.064 /s is still x18).
* *The noise of the target-rate estimate* ``d`` on the tracking twin: ``Ka`` = 10 multiplies
  it in ``phi_a = e + Ka e'``, and there the delay is not the limit (``delay = 0``, seed 0:
  x2.54, H3's TV unchanged at 0.82 /s). A slower observer lowers that noise but ``d`` then
  lags the circle: ``(q_e, q_d)`` = (1e-6, 1e-6), the default, x1.42 [1.41, 1.42] /
  x1.47 [1.41, 1.52]; (1e-8, 1e-8) x2.56 [2.51, 2.64] / x2.63 [2.59, 2.74] at a steady e_T
  of 8 mm; (1e-9, 1e-10) x3.48 [3.27, 3.48] / x3.35 [3.13, 3.49] at 33 mm; (1e-10, 1e-11)
  x3.5 at 70 mm (seeds 0-2): no setting reaches x10 (with the delay compensated as above,
  (1e-9, 1e-10) reaches x10.6 [10.3, 10.6] on seeds 0-2, at 33 mm: three times the paper's
  tracking bound). Smaller gains do (a narrower band: the noise then lives outside it, at a
  lower gain): ``L = 0.002`` x10.7 [10.2, 10.7] / x10.7 [10.1, 10.9], but e_T ratio up to
  1.54 / 1.53 (over the 1.5 of the criterion on one seed of each set); ``L = 0.003`` with
  the observer at (1e-8, 1e-8) x17.5 [16.7, 17.6] / x17.0 [16.4, 18.2] at e_T ratio 1.01 /
  0.97, but the paper's tracking bound then fails on every seed 0-7 (whole-run max
  ``|e_T,i|`` 12 [11, 14] mm > 10 mm) and, with the 30 % Jacobian error, ``|e_R,i|`` is
  25 [16, 50] mrad (bound 20): no seed meets the three claims, 8 of 8 with the defaults.
  Those gains sit 10-15x below the perturbation rate H3 meets on the noise-free tracking
  twin (``|v'|`` up to 0.03 in 1 s means), outside Levant's condition: the smaller TV is
  bought with the law's authority. Not adopted. The velocity-level H3 has no such limit:
  ``phi_v = e`` takes no derivative and no ``Ka``, and ``ista-vel-pinv`` + observer cuts
  ``smc-vel-pinv``'s TV on the tracking twin x20.7 [20.2, 21.5] at 0.27 of its error (8
  seeds, 0.25 px, the row ``beyond-tv-twin-tracking-ista-vel-pinv-observer``; x16.8 at 0.30
  with the observer's noise per component, before eq. O4).

The sampled H1 gains nothing from a slower observer (``sta-acc-pinv`` x0.86 -> x1.08 on the
tracking twin: its ``sqrt`` has an infinite slope at 0). The quasi-continuous law is
discontinuous at ``e = e' = 0``, where the steady state lives, so there its sampled command
switches with amplitude ``alpha`` as the sign law's does (x1.4 to x3 smaller variation only;
x2.1 -> x3.0 with the slower observers).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_matrix, choice, nonnegative, positive
from ..errors import ParameterError
from .inverses import make_inverse
from .registry import kinematic_table
from .surfaces import SlidingSurface

__all__ = ["SuperTwistingVS", "ImplicitSuperTwistingVS", "QuasiContinuous2VS", "sta_gains",
           "HOSM_CONTROLLERS", "make_hosm_controller", "INPUT_MARGIN",
           "QC2_TRANSPOSE_AUTHORITY"]

#: The relative error of the control coefficient the super-twisting gains are sized for
#: (:func:`sta_gains`' ``margin``): the low-level error of Sec. 10.3 (eqs. 59-60, ``c_e`` =
#: 20 %: the executed command is within ``(1 +- 0.2)`` of the commanded one).
INPUT_MARGIN = 0.2

#: The factor of ``qc2-acc-transpose``'s default authority over ``qc2-acc-pinv``'s (``alpha =
#: 2 u+/Ka`` with ``J_s^T``, ``u+/Ka`` with ``J_s^+``): the module notes say why.
QC2_TRANSPOSE_AUTHORITY = 2.0

#: Controller names -> (family, order of the command, inverse) of the families 'sta' and
#: 'qc2', read from :data:`smcvs.control.registry.REGISTRY` (the order is the command's, vel:
#: q', acc: q'', as in :data:`smcvs.control.laws.CONTROLLERS`).
HOSM_CONTROLLERS = {n: v for n, v in kinematic_table().items()
                    if v[0] in ("sta", "ista", "qc2")}


def sta_gains(L: float, rule: str = "sufficient", margin: float = 0.0) -> tuple[float, float]:
    """Super-twisting gains ``(k1, k2)`` of eq. H1 for a perturbation with ``|p'| <= L``.

    Parameters
    ----------
    L : float
        Bound (> 0) of the derivative of the perturbation ``p = L_f phi``, (units of phi)/s^2.
    rule : {'sufficient', 'recommended'}
        ``'sufficient'`` (default): Levant's sufficient condition for a control coefficient
        ``g in [Km, KM] = [1 - margin, 1 + margin]`` (``phi' = p - g w``):
        ``Km k2 > L``, ``k1^2 >= 4 L (KM k2 + L) / (Km^2 (Km k2 - L))`` (the condition with
        ``g = 1`` for the gains ``g k1``, ``g k2``, bounded over ``g in [Km, KM]``), taken with
        ``k2 = 2 L / Km`` and equality: ``k1 = sqrt(4 L (2 KM/Km + 1)) / Km``; with ``margin =
        0``, ``k2 = 2 L``, ``k1 = sqrt(12 L)``. ``'recommended'``: ``k1 = 1.5 sqrt(L)``,
        ``k2 = 1.1 L`` (Levant 1998; ``margin`` must be 0).
    margin : float
        Relative bound ``c`` (0 <= c < 1) of the error of the control coefficient (default 0).

    Returns
    -------
    tuple of float
        ``(k1, k2)``.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``L`` is not a finite number > 0, ``rule`` is unknown or ``margin`` is not in
        [0, 1) (or not 0 with ``'recommended'``).
    """
    L = positive("L", L)
    choice("rule", rule, ("sufficient", "recommended"))
    margin = nonnegative("margin", margin)
    if margin >= 1.0 or (rule == "recommended" and margin != 0.0):
        raise ParameterError("margin", margin, "must be in [0, 1) (0 with rule='recommended')")
    if rule == "recommended":
        return 1.5 * math.sqrt(L), 1.1 * L
    km, kM = 1.0 - margin, 1.0 + margin
    k2 = 2.0 * L / km
    return math.sqrt(4.0 * L * (kM * k2 + L) / (km ** 2 * (km * k2 - L))), k2


class _HOSMBase:
    """Shared parts: the inverse, the ``1/c`` factor, the measurement checks."""

    needs_second_order = False

    def __init__(self, surface: SlidingSurface, ts: float, inverse: str, **inverse_options):
        self.surface = surface
        self.ts = positive("ts", ts)
        self.inverse = inverse
        self.inverse_option = make_inverse(inverse, **inverse_options)
        # no ``u_plus_schedule`` hook: an adaptive switching gain cannot be attached
        # (smcvs.control.adaptive.attach refuses the law instead of ignoring the gain)

    def phi(self, m) -> np.ndarray:
        """The sliding variable ``phi_v`` or ``phi_a`` at this measurement (eqs. 23, 29).

        Parameters
        ----------
        m : smcvs.control.laws.Measurement
            This step's measurement (``e_dot`` for ``phi_a``).

        Returns
        -------
        ndarray, shape (m,)
            The constraint vector.
        """
        return self.surface.phi(m.e, m.e_dot, m.e_ddot)

    def _apply(self, m, w) -> np.ndarray:
        J = as_matrix("J", m.J, (m.e.shape[0], None))
        return -(1.0 / self.surface.lg_scale) * (self.inverse_option(J) @ w)


class _TwistingBase(_HOSMBase):
    """Shared parts of eqs. H1 and H3: the surface check, the gains, the integral ``v``."""

    def __init__(self, surface: SlidingSurface, k1: float, k2: float, ts: float,
                 inverse: str = "pinv", **inverse_options):
        if surface.order not in ("vel", "acc"):
            raise ParameterError("surface", surface.order, "super-twisting is built on phi_v "
                                 "(velocity command) or phi_a (acceleration command)")
        super().__init__(surface, ts, inverse, **inverse_options)
        self.k1, self.k2 = positive("k1", k1), positive("k2", k2)
        self.order = surface.order
        self.v = None

    def reset(self):
        """Clear the integral term ``v`` (the next command starts from ``v = 0``)."""
        self.v = None


class SuperTwistingVS(_TwistingBase):
    """Super-twisting law (eq. H1) on ``phi_v`` (velocity command) or ``phi_a`` (acceleration).

    ``u = -(1/c) J_s^# (k1 |phi|^(1/2) sign(phi) - v)``, ``v_{k+1} = v_k - Ts k2 sign(phi_k)``
    (``c = 1`` or ``Ka``, eqs. 25, 31; the structure of eqs. 21/28/34 with ``sign(phi) u+``
    replaced by the super-twisting term).

    Parameters
    ----------
    surface : SlidingSurface
        ``SlidingSurface.velocity()`` or ``SlidingSurface.acceleration(Ka)``.
    k1, k2 : float
        Gains (> 0) of eq. H1 (:func:`sta_gains`).
    ts : float
        Time (s, > 0) between successive calls of :meth:`command` (the control period).
    inverse : str
        ``'pinv'``, ``'transpose'`` or a regularised option of
        :func:`smcvs.control.inverses.make_inverse`.
    **inverse_options
        Options of that inverse.

    Raises
    ------
    smcvs.errors.ParameterError
        When a gain or ``ts`` is not a finite number > 0, or the surface is the jerk one.
    """

    def command(self, m) -> np.ndarray:
        """Commanded joint velocity (``phi_v``) or acceleration (``phi_a``); advances ``v``.

        Parameters
        ----------
        m : smcvs.control.laws.Measurement
            This step's measurement: ``e``, ``J`` (and ``e_dot`` for ``phi_a``).

        Returns
        -------
        ndarray, shape (n,)
            The command (rad/s or rad/s^2).

        Raises
        ------
        smcvs.errors.ParameterError
            When a needed field is missing or ``J`` has the wrong shape.
        smcvs.errors.SingularityError
            With ``inverse='pinv'`` when ``J`` loses rank.
        """
        phi = self.phi(m)
        if self.v is None or self.v.shape != phi.shape:
            self.v = np.zeros_like(phi)
        s = np.sign(phi)
        w = self.k1 * np.sqrt(np.abs(phi)) * s - self.v
        u = self._apply(m, w)
        self.v = self.v - self.ts * self.k2 * s
        return u


class ImplicitSuperTwistingVS(_TwistingBase):
    """Implicitly discretized super-twisting law (eq. H3) on ``phi_v`` or ``phi_a``.

    The gains and the structure of :class:`SuperTwistingVS`; the term ``k1 |phi|^(1/2)
    sign(phi)`` and the integral's sign are evaluated at the next ``phi`` of the nominal
    ``phi' = -w`` (implicit Euler, Brogliato, Polyakov & Efimov 2020), which removes the
    sampled law's numerical chattering. Deliberately not a subclass of
    :class:`SuperTwistingVS` (both share ``_TwistingBase``): code that handles the sampled law
    must not take this one for it.

    Parameters
    ----------
    surface : SlidingSurface
        ``SlidingSurface.velocity()`` or ``SlidingSurface.acceleration(Ka)``.
    k1, k2 : float
        Gains (> 0) of eq. H3 (:func:`sta_gains`).
    ts : float
        The control period ``h`` (s, > 0) between successive calls of :meth:`command`.
    inverse : str
        ``'pinv'``, ``'transpose'`` or a regularised option.
    **inverse_options
        Options of that inverse.

    Raises
    ------
    smcvs.errors.ParameterError
        When a gain or ``ts`` is not a finite number > 0, or the surface is the jerk one.
    """

    def step(self, phi) -> tuple[np.ndarray, np.ndarray]:
        """Eq. H3 for one sample: ``(w_k, phi_{k+1})``; advances ``v``.

        Parameters
        ----------
        phi : ndarray, shape (m,)
            The sliding variable at this sample.

        Returns
        -------
        w : ndarray, shape (m,)
            ``(phi_k - phi_{k+1}) / h``.
        phi_next : ndarray, shape (m,)
            The nominal next ``phi`` the command aims at.
        """
        if self.v is None or self.v.shape != phi.shape:
            self.v = np.zeros_like(phi)
        h = self.ts
        z = phi + h * self.v
        band = h * h * self.k2
        inside = np.abs(z) <= band
        s = np.where(inside, z / band, np.sign(z))
        root = 0.5 * (-h * self.k1 + np.sqrt(h * h * self.k1 ** 2
                                             + 4.0 * np.maximum(np.abs(z) - band, 0.0)))
        phi_next = np.where(inside, 0.0, np.sign(z) * root * root)
        self.v = self.v - h * self.k2 * s
        return (phi - phi_next) / h, phi_next

    def command(self, m) -> np.ndarray:
        """Commanded joint velocity (``phi_v``) or acceleration (``phi_a``); advances ``v``.

        Parameters
        ----------
        m : smcvs.control.laws.Measurement
            This step's measurement: ``e``, ``J`` (and ``e_dot`` for ``phi_a``).

        Returns
        -------
        ndarray, shape (n,)
            The command (rad/s or rad/s^2).

        Raises
        ------
        smcvs.errors.ParameterError
            When a needed field is missing or ``J`` has the wrong shape.
        smcvs.errors.SingularityError
            With ``inverse='pinv'`` when ``J`` loses rank.
        """
        w, _ = self.step(self.phi(m))
        return self._apply(m, w)


class QuasiContinuous2VS(_HOSMBase):
    """Quasi-continuous second-order law (eq. H2) on ``phi_v = e`` with an acceleration command.

    ``q''_c = -J_s^# alpha (e' + beta |e|^(1/2) sign e) / (|e'| + beta |e|^(1/2) + eps)``,
    component-wise (``0`` where the denominator is 0: ``e = e' = 0`` with ``eps = 0``).

    Parameters
    ----------
    alpha : float
        Magnitude bound (> 0) of ``w`` (units of e / s^2).
    beta : float
        Coefficient (> 0) of the ideal curve ``e' = -beta |e|^(1/2) sign e``, (units of e)^(1/2)/s.
    ts : float
        Control period (s, > 0); the law keeps no state, it is stored for the record.
    inverse : str
        Inverse option, as :class:`SuperTwistingVS`.
    eps : float
        Regularization (>= 0, units of e / s) of the denominator (eq. H2); 0 (default) is
        Levant's discontinuous law, :func:`make_hosm_controller` takes ``alpha ts``.
    **inverse_options
        Options of that inverse.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``alpha``, ``beta`` or ``ts`` is not a finite number > 0, or ``eps`` not a finite
        number >= 0.
    """

    def __init__(self, alpha: float, beta: float, ts: float, inverse: str = "pinv",
                 eps: float = 0.0, **inverse_options):
        super().__init__(SlidingSurface.velocity(), ts, inverse, **inverse_options)
        self.alpha, self.beta = positive("alpha", alpha), positive("beta", beta)
        self.eps = nonnegative("eps", eps)
        self.order = "acc"

    def reset(self):
        """Nothing to clear (the law is static)."""

    def command(self, m) -> np.ndarray:
        """Commanded joint acceleration (eq. H2).

        Parameters
        ----------
        m : smcvs.control.laws.Measurement
            This step's measurement: ``e``, ``e_dot`` and ``J``.

        Returns
        -------
        ndarray, shape (n,)
            Joint accelerations (rad/s^2).

        Raises
        ------
        smcvs.errors.ParameterError
            When ``e_dot`` is missing or ``J`` has the wrong shape.
        smcvs.errors.SingularityError
            With ``inverse='pinv'`` when ``J`` loses rank.
        """
        m.require("e_dot")
        e, ed = m.e, m.e_dot
        r = self.beta * np.sqrt(np.abs(e))
        num = ed + r * np.sign(e)
        den = np.abs(ed) + r + self.eps
        w = self.alpha * np.divide(num, den, out=np.zeros_like(num), where=den > 0)
        return self._apply(m, w)


def make_hosm_controller(name: str, Ka: float | None, u_plus: float, ts: float,
                         inverse: str | None = None, L: float | None = None,
                         rule: str = "sufficient", margin: float | None = None,
                         alpha: float | None = None,
                         beta: float | None = None, eps: float | None = None,
                         **inverse_options):
    """Build a named law of :data:`HOSM_CONTROLLERS` from a scenario's gains.

    Defaults (stated, not tuned per run): super-twisting ``L = u+`` -- the paper's ``u+``
    bounds ``||L_f phi||_1`` (eq. 22) and, on its tasks, also the perturbation's derivative:
    on the Sec. 10 tracking task ``max |p'|`` is 0.14 (``phi_v``) and 0.18 (``phi_a``) against
    ``u+ = 0.5``; on the Sec. 9 positioning task 0 and 0.08 against ``u+ = 1`` (measured along
    the paper's runs) -- and ``(k1, k2) = sta_gains(L, rule, margin)`` with the input margin
    ``margin =`` :data:`INPUT_MARGIN` (0.2, the low-level error bound of Sec. 10.3, eqs.
    59-60; 0 with ``rule='recommended'``). Quasi-continuous: the
    command authority of the paper's acceleration law, ``alpha = u+ / Ka`` (eq. 34:
    ``|q''| = u+/Ka`` per unit of ``J_s^+``), times :data:`QC2_TRANSPOSE_AUTHORITY` (2) with
    ``J_s^T``, ``beta = sqrt(alpha) / 4`` and the
    regularization ``eps = alpha ts`` (the module notes say why).

    Parameters
    ----------
    name : str
        One of :data:`HOSM_CONTROLLERS`.
    Ka : float
        ``Ka`` (s, > 0) of ``phi_a`` (eq. 29): used by ``sta-acc-*`` and by the default
        ``alpha`` of ``qc2-acc-*``; may be None for ``sta-vel-*``.
    u_plus : float
        The scenario's switching gain ``u+`` (> 0), the scale of the defaults.
    ts : float
        Control period (s, > 0).
    inverse : str, optional
        Override the name's inverse.
    L : float, optional
        Super-twisting: bound of ``|p'|`` (default ``u_plus``).
    rule : {'sufficient', 'recommended'}
        Super-twisting gain rule of :func:`sta_gains`.
    margin : float, optional
        Super-twisting: the control coefficient's relative error bound of :func:`sta_gains`
        (default :data:`INPUT_MARGIN`, 0 with ``rule='recommended'``).
    alpha, beta : float, optional
        Quasi-continuous gains (defaults above).
    eps : float, optional
        Quasi-continuous regularization (>= 0; default ``alpha ts``).
    **inverse_options
        Options of the inverse.

    Returns
    -------
    SuperTwistingVS, ImplicitSuperTwistingVS or QuasiContinuous2VS

    Raises
    ------
    smcvs.errors.ParameterError
        Unknown name, or a gain that is not a finite number > 0.
    """
    family, order, inv = HOSM_CONTROLLERS[choice("controller", name, HOSM_CONTROLLERS)]
    inv = inverse or inv
    u_plus = positive("u_plus", u_plus)
    if family in ("sta", "ista"):
        if margin is None:
            margin = INPUT_MARGIN if rule == "sufficient" else 0.0
        k1, k2 = sta_gains(u_plus if L is None else L, rule, margin)
        surface = SlidingSurface.velocity() if order == "vel" else SlidingSurface.acceleration(Ka)
        law = SuperTwistingVS if family == "sta" else ImplicitSuperTwistingVS
        return law(surface, k1, k2, ts, inv, **inverse_options)
    if alpha is None:
        a = (u_plus / positive("Ka", Ka)) * (QC2_TRANSPOSE_AUTHORITY if inv == "transpose"
                                              else 1.0)
    else:
        a = positive("alpha", alpha)
    b = 0.25 * math.sqrt(a) if beta is None else positive("beta", beta)
    ep = a * positive("ts", ts) if eps is None else nonnegative("eps", eps)
    return QuasiContinuous2VS(a, b, ts, inv, eps=ep, **inverse_options)
