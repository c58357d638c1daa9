"""Adaptive switching gains ``u+(t)`` for any sliding-mode law (Sec. 7.3, fourth option).

Sec. 7.3 leaves the adaptive switching gain as further work and points to [51-56]. Two laws
from that literature are implemented, both for the scalar gain ``u+`` of the paper's laws
(eqs. 21, 27-28, 33-34, 39-40, 53, 57) and both driven by the size of the constraint vector,
``sigma = ||phi||_inf = max_i |phi_i|`` (sliding holds when *every* constraint is inside the
band):

``plestan2010``
    Plestan, Shtessel, Bregeault & Poznyak, "New methodologies for adaptive sliding mode
    control", Int. J. Control 83(9):1907-1919, 2010, Algorithm 2 (eq. 16 of that paper; the
    line of work of [55], Taleb, Plestan & Bououlid 2015)::

        du+/dt = K_bar sigma sign(sigma - eps(t))   if u+ > mu
        du+/dt = mu                                 if u+ <= mu

    The gain rises while sliding is lost (``sigma > eps``) and falls while it holds, so it
    settles near the smallest gain the disturbance ``L_f phi`` allows (no overestimation).
    ``eps(t) = c u+(t) Ts`` is the sampled-time choice of that paper (its eq. 31,
    ``eps = 2 Gamma_M u+ Ts``, and ``eps = 4 u+ Ts`` in its experiments): one Euler step of a
    law whose input gain is at most ``Gamma_M`` moves ``phi`` by at most ``2 Gamma_M u+ Ts``.
    With ``J_s^+`` the input gain is exactly 1 (``L_g phi u = -sign(phi) u+``), so the default
    ``c = 4`` (``Gamma_M = 2``) leaves a factor 2 of margin; with ``J_s^T`` the input matrix is
    ``J_s J_s^T`` and ``c`` must be ``2 max_i sum_j |(J_s J_s^T)_ij|`` or more. A fixed
    ``epsilon`` may be given instead.
``huang2008``
    Huang, Kuo & Chang, "Adaptive sliding-mode control for nonlinear systems with uncertain
    parameters", IEEE Trans. SMC-B 38(2):534-539, 2008 (the law reviewed as Theorem 1 / eq. 5
    of Plestan et al. 2010)::

        du+/dt = K_bar sigma

    The gain only grows: it is the overestimating reference. In sampled time ``sigma`` never
    vanishes (it chatters in a band ~ ``Ts u+``), so the original law grows without end;
    ``epsilon`` (a dead zone: no growth while ``sigma <= eps``, default ``eps(t) = c u+ Ts`` as
    above) is the usual remedy and is our addition (``band_factor=0, epsilon=0`` gives the
    printed law).

Discretisation: the gain used at sample ``k`` is ``u+_k``; then
``u+_{k+1} = clip(u+_k + Ts du+/dt(sigma_k, u+_k), u_min, u_max)`` (forward Euler, the law's
own ``Ts``). ``u_max`` is a safety cap (not in the papers; default ``inf``).

A gain is a callable ``phi -> u+`` evaluated once per control step: attach it with
:func:`attach` to any law with a ``u_plus_schedule`` hook
(:class:`smcvs.control.laws.SlidingModeVS`, :class:`smcvs.control.torque.SmcTorque`,
:class:`~smcvs.control.torque.SmcTorqueRate`), velocity, acceleration or jerk, with the
pseudoinverse or the transpose. It records its history (``history``: gain used, ``sigma`` and
``eps`` at each step).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_vector, choice, nonnegative, positive
from ..errors import ParameterError

__all__ = ["AdaptiveGain", "PlestanGain", "HuangGain", "ADAPTIVE_GAINS", "make_adaptive_gain",
           "attach", "plestan_rate", "huang_rate", "next_gain"]


# The scalar formulas of one step, plain Python on floats: the gains below call them and the
# compiled fast path (smcvs.sim._fast_adaptive) compiles them, one source for both paths.
def plestan_rate(sigma: float, u_plus: float, eps: float, rate: float, mu: float) -> float:
    """``du+/dt`` of Plestan et al. 2010, Algorithm 2: ``mu`` while ``u+ <= mu``, else
    ``K_bar sigma sign(sigma - eps)`` (``sign`` as :func:`numpy.sign`, NaN kept).

    Parameters
    ----------
    sigma : float
        ``||phi||_inf`` at this step (units of ``phi``).
    u_plus : float
        Gain ``u+`` used at this step.
    eps : float
        Band ``eps`` of this step.
    rate : float
        Adaptation gain ``K_bar``.
    mu : float
        The law's floor.

    Returns
    -------
    float
        Rate of change of the gain (units of u+ per s).
    """
    if u_plus <= mu:
        return mu
    d = sigma - eps
    sgn = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else (0.0 if d == 0.0 else d))
    return rate * sigma * sgn


def huang_rate(sigma: float, eps: float, rate: float) -> float:
    """``du+/dt`` of Huang et al. 2008 with the dead zone: ``K_bar sigma`` while
    ``sigma > eps``, else 0.

    Parameters
    ----------
    sigma : float
        ``||phi||_inf`` at this step (units of ``phi``).
    eps : float
        Dead zone of this step.
    rate : float
        Adaptation gain ``K_bar``.

    Returns
    -------
    float
        Rate of change of the gain (units of u+ per s), >= 0.
    """
    return rate * sigma if sigma > eps else 0.0


def next_gain(u_plus: float, ts: float, du: float, u_min: float, u_max: float) -> float:
    """``clip(u+ + Ts du, u_min, u_max)`` (forward Euler; ``min(max(.))`` as Python's).

    Parameters
    ----------
    u_plus : float
        Gain used at this step.
    ts : float
        Control period (s).
    du : float
        ``du+/dt`` of the law at this step.
    u_min, u_max : float
        The clipping bounds.

    Returns
    -------
    float
        The gain of the next step.
    """
    nxt = u_plus + ts * du
    lo = u_min if u_min > nxt else nxt
    return u_max if u_max < lo else lo


class AdaptiveGain:
    """Base of the adaptive switching gains: state, clipping, history.

    Parameters
    ----------
    ts : float
        Control period (s) of the law the gain is attached to (> 0).
    u_plus0 : float
        Initial gain ``u+(0)`` (> 0), e.g. the fixed gain of Sec. 10.1 iv.
    rate : float
        Adaptation gain ``K_bar`` (> 0), in (units of u+) / (units of phi) / s.
    band_factor : float
        ``c`` of ``eps(t) = c u+(t) Ts`` (>= 0).
    epsilon : float, optional
        Fixed band instead (>= 0); overrides ``band_factor``.
    u_min, u_max : float
        Clipping of the gain (``0 < u_min <= u_plus0 <= u_max``; ``u_max`` may be inf).
    """

    name = "adaptive"

    def __init__(self, ts: float, u_plus0: float, rate: float, band_factor: float = 4.0,
                 epsilon: float | None = None, u_min: float | None = None,
                 u_max: float = math.inf):
        self.ts = positive("ts", ts)
        self.u_plus0 = positive("u_plus0", u_plus0)
        self.rate = positive("rate", rate)
        self.band_factor = nonnegative("band_factor", band_factor)
        self.epsilon = None if epsilon is None else nonnegative("epsilon", epsilon)
        self.u_min = 1e-3 * self.u_plus0 if u_min is None else positive("u_min", u_min)
        try:
            u_max = float(u_max)
        except (TypeError, ValueError):
            raise ParameterError("u_max", u_max, "must be a number") from None
        if math.isnan(u_max) or u_max <= 0:
            raise ParameterError("u_max", u_max, "must be > 0 (inf allowed)")
        self.u_max = u_max
        if not self.u_min <= self.u_plus0 <= self.u_max:
            raise ParameterError("u_plus0", u_plus0,
                                 f"must lie in [u_min, u_max] = [{self.u_min:g}, {self.u_max:g}]")
        self.reset()

    # --- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to ``u+(0)`` with an empty history."""
        self.value = self.u_plus0
        self.last = self.u_plus0
        self._hist: list[tuple[float, float, float]] = []

    @property
    def history(self) -> dict:
        """``{"u_plus", "sigma", "eps"}`` arrays, one entry per call (the gain *used*)."""
        h = np.array(self._hist, dtype=float).reshape(-1, 3)
        return {"u_plus": h[:, 0], "sigma": h[:, 1], "eps": h[:, 2]}

    def band(self, u_plus: float | None = None) -> float:
        """The band ``eps`` the law compares ``sigma`` with at gain ``u_plus``.

        Parameters
        ----------
        u_plus : float, optional
            Gain at which ``eps(t) = c u+ Ts`` is evaluated; default the current gain
            ``value``. Ignored when a fixed ``epsilon`` was given.

        Returns
        -------
        float
            ``epsilon`` if set, else ``band_factor * u_plus * ts`` (units of ``phi``).
        """
        if self.epsilon is not None:
            return self.epsilon
        return self.band_factor * (self.value if u_plus is None else u_plus) * self.ts

    def describe(self) -> dict:
        """Parameters as a JSON-friendly dict."""
        return {"law": self.name, "ts": self.ts, "u_plus0": self.u_plus0, "rate": self.rate,
                "band_factor": self.band_factor, "epsilon": self.epsilon, "u_min": self.u_min,
                "u_max": None if math.isinf(self.u_max) else self.u_max}

    # --- one step ---------------------------------------------------------------------------
    def derivative(self, sigma: float, u_plus: float, eps: float) -> float:
        """``du+/dt`` of the law (subclasses).

        Parameters
        ----------
        sigma : float
            ``||phi||_inf`` at this step (units of ``phi``).
        u_plus : float
            Gain ``u+`` used at this step.
        eps : float
            Band ``eps`` of this step (:meth:`band`).

        Returns
        -------
        float
            Rate of change of the gain (units of u+ per s).

        Raises
        ------
        NotImplementedError
            Always, in this base class.
        """
        raise NotImplementedError

    def __call__(self, phi) -> float:
        """Gain for this step; advance the state by one period."""
        phi = as_vector("phi", phi)
        sigma = float(np.max(np.abs(phi))) if phi.size else 0.0
        u = self.value
        eps = self.band(u)
        self._hist.append((u, sigma, eps))
        self.last = u
        self.value = next_gain(u, self.ts, self.derivative(sigma, u, eps), self.u_min,
                               self.u_max)
        return u


class PlestanGain(AdaptiveGain):
    """Plestan et al. 2010, Algorithm 2: ``du+/dt = K_bar sigma sign(sigma - eps)`` for
    ``u+ > mu``, ``du+/dt = mu`` otherwise (see the module notes).

    Parameters
    ----------
    ts : float
        Control period (s) of the law the gain is attached to (> 0).
    u_plus0 : float
        Initial gain ``u+(0)`` (> 0).
    rate : float
        Adaptation gain ``K_bar`` (> 0).
    mu : float, optional
        The small floor of the law (> 0, <= ``u_plus0``); default ``u_min`` (which defaults
        to ``1e-3 u_plus0``).
    **kw
        ``band_factor``, ``epsilon``, ``u_min``, ``u_max`` as in :class:`AdaptiveGain`; the
        band must not be 0.

    Raises
    ------
    smcvs.errors.ParameterError
        When the band ``eps`` is 0 (the gain could only grow), ``mu > u_plus0``, or an
        argument of :class:`AdaptiveGain` is invalid.
    """

    name = "plestan2010"

    def __init__(self, ts: float, u_plus0: float, rate: float, mu: float | None = None, **kw):
        super().__init__(ts, u_plus0, rate, **kw)
        if self.band() == 0.0:
            raise ParameterError("epsilon" if self.epsilon is not None else "band_factor", 0.0,
                                 "must be > 0: with eps = 0 the gain could only grow")
        self.mu = self.u_min if mu is None else positive("mu", mu)
        if self.mu > self.u_plus0:
            raise ParameterError("mu", mu, f"must be <= u_plus0 = {self.u_plus0:g}")

    def derivative(self, sigma, u_plus, eps):
        """``du+/dt`` of Algorithm 2: ``K_bar sigma sign(sigma - eps)`` above ``mu``, else ``mu``.

        Parameters
        ----------
        sigma : float
            ``||phi||_inf`` at this step (units of ``phi``).
        u_plus : float
            Gain ``u+`` used at this step.
        eps : float
            Band ``eps`` of this step.

        Returns
        -------
        float
            Rate of change of the gain (units of u+ per s): positive while sliding is lost
            (``sigma > eps``), negative while it holds.
        """
        return plestan_rate(sigma, u_plus, eps, self.rate, self.mu)

    def describe(self) -> dict:
        """Parameters as a JSON-friendly dict, with ``mu`` added to those of the base class.

        Returns
        -------
        dict
            ``law``, ``ts``, ``u_plus0``, ``rate``, ``band_factor``, ``epsilon``, ``u_min``,
            ``u_max`` (None for inf) and ``mu``.
        """
        return {**super().describe(), "mu": self.mu}


class HuangGain(AdaptiveGain):
    """Huang, Kuo & Chang 2008: ``du+/dt = K_bar sigma`` while ``sigma > eps`` (dead zone ours),
    0 otherwise; never decreases (see the module notes).

    Parameters
    ----------
    ts : float
        Control period (s) of the law the gain is attached to (> 0).
    u_plus0 : float
        Initial gain ``u+(0)`` (> 0).
    rate : float
        Adaptation gain ``K_bar`` (> 0).
    band_factor : float
        ``c`` of the dead zone ``eps(t) = c u+(t) Ts`` (>= 0, default 4); 0 together with
        ``epsilon=0`` gives the printed law without dead zone.
    epsilon : float, optional
        Fixed dead zone instead (>= 0); overrides ``band_factor``.
    u_min, u_max : float
        Clipping of the gain (``0 < u_min <= u_plus0 <= u_max``; defaults ``1e-3 u_plus0``
        and inf).
    """

    name = "huang2008"

    def derivative(self, sigma, u_plus, eps):
        """``du+/dt = K_bar sigma`` outside the dead zone, 0 inside it.

        Parameters
        ----------
        sigma : float
            ``||phi||_inf`` at this step (units of ``phi``).
        u_plus : float
            Gain ``u+`` used at this step (unused by this law).
        eps : float
            Dead zone of this step: no growth while ``sigma <= eps``.

        Returns
        -------
        float
            Rate of change of the gain (units of u+ per s), >= 0.
        """
        return huang_rate(sigma, eps, self.rate)


#: Names accepted by :func:`make_adaptive_gain`.
ADAPTIVE_GAINS = {"plestan2010": PlestanGain, "huang2008": HuangGain}


def make_adaptive_gain(name: str, *, ts: float, u_plus0: float, **params) -> AdaptiveGain:
    """Build a named adaptive gain.

    Parameters
    ----------
    name : {'plestan2010', 'huang2008'}
        The law: :class:`PlestanGain` or :class:`HuangGain` (keys of :data:`ADAPTIVE_GAINS`).
    ts : float
        Control period of the law (s).
    u_plus0 : float
        Initial gain (typically the scenario's fixed gain, Sec. 10.1 iv).
    **params
        ``rate`` (required), ``band_factor``, ``epsilon``, ``u_min``, ``u_max``, and ``mu``
        (plestan2010 only).

    Returns
    -------
    AdaptiveGain
        The gain, ready for :func:`attach`.

    Raises
    ------
    smcvs.errors.ParameterError
        When ``name`` is unknown, ``rate`` is missing, ``mu`` is given to huang2008, or a
        parameter is invalid or unknown.

    Examples
    --------
    >>> g = make_adaptive_gain("plestan2010", ts=1e-3, u_plus0=0.5, rate=2e4)
    >>> g([1e-4, -2e-4]) == 0.5 and g.value < 0.5     # inside eps = 4 u+ Ts: decreases
    True
    """
    cls = ADAPTIVE_GAINS[choice("adaptive", name, ADAPTIVE_GAINS)]
    if "rate" not in params:
        raise ParameterError("rate", None, "is required (the adaptation gain K_bar)")
    if cls is HuangGain and "mu" in params:
        raise ParameterError("mu", params["mu"], "is a parameter of plestan2010 only")
    try:
        return cls(ts, u_plus0, **params)
    except TypeError as exc:
        raise ParameterError("adaptive", params, str(exc)) from None


def attach(law, gain: AdaptiveGain):
    """Install ``gain`` as the ``u_plus_schedule`` of ``law`` (or of the law a wrapper drives,
    e.g. :class:`smcvs.control.torque.ComputedTorqueVS`); return ``law``.

    Parameters
    ----------
    law : object
        A sliding-mode law with a ``u_plus_schedule`` attribute
        (:class:`smcvs.control.laws.SlidingModeVS`, :class:`smcvs.control.torque.SmcTorque`,
        :class:`smcvs.control.torque.SmcTorqueRate`), or a wrapper whose ``law`` attribute is
        one.
    gain : AdaptiveGain
        The gain, or any callable ``phi -> u+`` evaluated once per control step.

    Returns
    -------
    object
        ``law`` itself (modified in place).

    Raises
    ------
    smcvs.errors.ParameterError
        When neither ``law`` nor ``law.law`` has a ``u_plus_schedule`` hook, or ``gain`` is
        not callable.
    """
    target = law if hasattr(law, "u_plus_schedule") else getattr(law, "law", None)
    if target is None or not hasattr(target, "u_plus_schedule"):
        raise ParameterError("law", law, "has no u_plus_schedule hook (not a sliding-mode law)")
    if not callable(gain):
        raise ParameterError("gain", gain, "must be callable phi -> u+")
    target.u_plus_schedule = gain
    return law
