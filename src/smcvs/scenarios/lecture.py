"""The sliding-mode examples of Lecture 6 ("Uncertainty, Sliding Mode, and Robust Control"): data.

Each example of the lecture is a parameter set (a frozen dataclass, the lecture's numbers as
defaults) with the builders of its plant and controller; :mod:`smcvs.study.lecture` runs them
(``run_*``, ``EXAMPLES``) into a :class:`~smcvs.study.lecture_result.LectureResult` that
:mod:`smcvs.plots.lecture` draws. The manipulator examples (``two-link``, ``kr6``) are in
:mod:`smcvs.scenarios.lecture_arms`. Nothing here simulates or draws.

``rotation``
    phi'' = -sign(k phi + phi') + delta, phase portraits for delta = 0, 0.2, 1.1 (lecture, first
    section and "Imaging now somebody have added the disturbance torque").
``second-order``
    y'' + a(t) y'^2 cos 3y = u with 1 <= a <= 2, nominal model, sliding controller, phase portrait
    and trajectory (lecture, "Robust Control via Sliding Mode").
``gain-bound``
    ``k >= (H/h_min)(eta + F + H|u_hat|)`` ("Bounds on Sliding Gain") evaluated along the underwater
    vehicle trajectory and compared with the lecture's k = 15.
``underwater``
    ``m y'' + b y'|y'| + c g = u`` tracking y_d = sin t: switching controller, its chattering,
    the boundary-layer version (Phi = 0.05) and the precision ``|y~| <= Phi/lambda^(n-1)``
    ("Chattering", "Continuous Approximations of Switching Control Laws").

Sign conventions
----------------
The lecture defines the tracking error as ``y~ = y_d - y`` and ``s = (d/dt + lambda)^(n-1) y~``;
this module uses that definition everywhere (the lecture's code uses ``y - y_d``, i.e. ``-s``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from itertools import product
from typing import Callable

import numpy as np

from .. import _validate as v
from ..control.switching import switching
from ..errors import ParameterError

__all__ = [
    "LectureParams", "RotationParams", "rotation_field", "SecondOrderParams",
    "second_order_plant", "second_order_controller", "sine_trajectory", "UnderwaterParams",
    "underwater_plant", "underwater_terms", "underwater_controller", "underwater_bounds",
    "GainBoundParams",
]


class LectureParams:
    """Mixin of the examples' parameter sets: validation, a JSON-friendly dict and
    ``KEY=VALUE`` overrides."""

    #: fields that must be > 0 / >= 0 / finite (tuples are checked element-wise)
    _positive: tuple = ()
    _nonnegative: tuple = ()

    def __post_init__(self):
        for f_ in fields(self):
            val = getattr(self, f_.name)
            vals = val if isinstance(val, tuple) else (val,)
            for i, x in enumerate(vals):
                name = f_.name if not isinstance(val, tuple) else f"{f_.name}[{i}]"
                if isinstance(x, str):
                    continue
                if f_.name in self._positive:
                    v.positive(name, x)
                elif f_.name in self._nonnegative:
                    v.nonnegative(name, x)
                else:
                    v.finite(name, x)
        if hasattr(self, "dt") and self.dt > self.tf:
            raise ParameterError("dt", self.dt, f"must be <= tf={self.tf}")
        self._check()

    def _check(self):
        """Cross-field checks of a concrete parameter set."""

    def to_dict(self) -> dict:
        """Parameters as a JSON-friendly dict (tuples become lists)."""
        return {k: (list(x) if isinstance(x, tuple) else x) for k, x in asdict(self).items()}

    @classmethod
    def from_overrides(cls, overrides: dict[str, str] | None = None):
        """Defaults with string overrides (``{"k": "20", "deltas": "0.2,1.1"}``) applied.

        Parameters
        ----------
        overrides : dict of str to str, optional
            ``{field: text}``: numbers, or comma-separated numbers for tuple fields.

        Returns
        -------
        LectureParams
            The parameter set (of the class it is called on).

        Raises
        ------
        ParameterError
            On an unknown key, a value that does not parse, or a value failing validation.
        """
        overrides = overrides or {}
        defaults = cls()
        kw = {}
        names = {f_.name for f_ in fields(cls)}
        for key, text in overrides.items():
            if key not in names:
                raise ParameterError(key, text, f"is not a parameter of this example; "
                                                f"known: {sorted(names)}")
            cur = getattr(defaults, key)
            try:
                if isinstance(cur, tuple):
                    kw[key] = tuple(float(p) for p in str(text).split(",") if p.strip())
                elif isinstance(cur, str):
                    kw[key] = str(text)
                else:
                    kw[key] = float(text)
            except ValueError:
                raise ParameterError(key, text, "must be a number (or comma-separated numbers)") \
                    from None
            if isinstance(cur, tuple) and len(kw[key]) != len(cur) and key not in cls._free_len:
                raise ParameterError(key, text, f"must have {len(cur)} comma-separated numbers")
        return cls(**kw)

    _free_len: tuple = ()



def rotation_field(k: float = 1.0, delta: float = 0.0) -> Callable:
    """Closed-loop field of phi'' = -sign(k phi + phi') + delta (lecture, first section).

    Returns ``f(x, t) -> (phi', phi'')`` (column-wise). On the line ``s = k phi + phi' = 0``
    the switching keeps the state sliding where ``-(1 + delta) < k phi' < 1 - delta``. For
    ``|delta| < 1`` that segment contains the origin, which the state then reaches along
    phi' = -k phi. For ``delta > 1`` it does not: off the line phi'' >= delta - 1 > 0 and on the
    segment (phi' < 0) the sliding motion has phi'' = -k phi' > 0, so phi' never decreases, the
    state leaves the segment at phi' = (1 - delta)/k and the angle cannot converge.

    Parameters
    ----------
    k : float, optional
        Slope k > 0 of the switching line s = k phi + phi' (1/s). Default 1, the lecture's.
    delta : float, optional
        Constant disturbance torque delta (normalised, rad/s^2). Default 0.

    Returns
    -------
    callable
        ``f(x, t)`` returning ``(phi', phi'')`` for a state ``x = (phi, phi')``, also for
        column-stacked states of shape ``(2, k)``.

    Raises
    ------
    ParameterError
        If ``k`` is not positive or ``delta`` is not finite.
    """
    k = v.positive("k", k)
    delta = v.finite("delta", delta)

    def f(x, t):
        phi, dphi = x[0], x[1]
        return dphi, -np.sign(k * phi + dphi) + delta
    return f



@dataclass(frozen=True)
class RotationParams(LectureParams):
    """Parameters of the ``rotation`` example (lecture's values as defaults).

    ``x_range`` is (4, 3) for every delta (the lecture's second call prints ``[-4, 4]``,
    read as a half-width typo). ``tol`` is the final-state norm counted as converged.

    Parameters
    ----------
    k : float, optional
        Slope k > 0 of the switching line s = k phi + phi' (1/s). Default 1.
    deltas : tuple of float, optional
        The disturbances delta, one phase portrait each (any number, at least one). Default
        ``(0, 0.2, 1.1)``.
    x_range : tuple of 2 floats, optional
        Half-widths (phi in rad, phi' in rad/s), both > 0, of the portrait's box. Default
        ``(4, 3)``.
    tf : float, optional
        Duration of each trajectory (s), > 0. Default 20.
    dt : float, optional
        Fixed RK4 step (s), > 0 and <= ``tf``. Default 1e-3.
    n_grid : float, optional
        Field grid points per axis, an integer >= 2. Default 25.
    n_per_side : float, optional
        Initial conditions per side of the box, an integer >= 1. Default 4.
    tol : float, optional
        A trajectory counts as converged when its final-state norm is below this (> 0).
        Default 0.05.

    Raises
    ------
    ParameterError
        If a value is out of range, an integer field is not a whole number or ``deltas`` is
        empty.
    """

    k: float = 1.0
    deltas: tuple = (0.0, 0.2, 1.1)
    x_range: tuple = (4.0, 3.0)
    tf: float = 20.0
    dt: float = 1e-3
    n_grid: float = 25
    n_per_side: float = 4
    tol: float = 0.05
    _positive = ("k", "x_range", "tf", "dt", "n_grid", "n_per_side", "tol")
    _free_len = ("deltas",)

    def _check(self):
        for name, low in (("n_grid", 2), ("n_per_side", 1)):
            val = getattr(self, name)
            if int(val) != val or val < low:
                raise ParameterError(name, val, f"must be an integer >= {low}")
        if not self.deltas:
            raise ParameterError("deltas", self.deltas, "must hold at least one value")



@dataclass(frozen=True)
class SecondOrderParams(LectureParams):
    """Parameters of the ``second-order`` example (lecture, "Robust Control via Sliding Mode").

    The nominal model is f^ = -a_hat y'^2 cos 3y with a_hat = (a_min + a_max)/2 = 1.5, so
    ``F = max(a_max - a_hat, a_hat - a_min) y'^2 |cos 3y| = 0.5 y'^2 |cos 3y|``. The lecture
    simulates a constant ``a_true = 1.2``; the example also runs a time-varying
    ``a(t) = a_hat + a_amp sin(a_freq t)`` spanning the whole interval.

    Parameters
    ----------
    a_min, a_max : float, optional
        Bounds 0 < a_min <= a_max of the uncertain coefficient a(t). Defaults 1 and 2.
    a_hat : float, optional
        The nominal model's a, in [a_min, a_max]. Default 1.5.
    a_true : float, optional
        The constant a of the plant in the portrait and the ``constant`` trajectory, in
        [a_min, a_max]. Default 1.2, the lecture's.
    a_amp : float, optional
        Amplitude (>= 0) of the ``varying`` trajectory's a(t); a_hat +- a_amp must stay in
        [a_min, a_max]. Default 0.5.
    a_freq : float, optional
        Angular frequency (> 0) of a(t) (rad/s). Default 2.
    lam : float, optional
        Surface slope lambda > 0 of s = y' + lambda y (1/s). Default 1.
    k : float, optional
        Switching gain k > 0 of u = u^ - k sign(s). Default 10.
    eta : float, optional
        Reaching rate eta > 0 of the sliding condition, used to report where k >= F + eta
        guarantees it. Default 0.1.
    y0, dy0 : float, optional
        Initial state y(0), y'(0) of the trajectories. Defaults 1 and 1.
    x_range : tuple of 2 floats, optional
        Half-widths (y, y') of the portrait's box, both > 0. Default ``(5, 6)``.
    tf : float, optional
        Duration of the trajectories (s), > 0. Default 10.
    dt : float, optional
        Fixed step and sampling period of the trajectories (s), > 0 and <= ``tf``.
        Default 1e-3.
    portrait_tf : float, optional
        Duration of the portrait's trajectories (s), > 0. Default 10.
    portrait_dt : float, optional
        Fixed step of the portrait's trajectories (s), > 0. Default 2e-3.
    tol : float, optional
        Final-state norm below which a portrait trajectory counts as converged (> 0).
        Default 0.05.

    Raises
    ------
    ParameterError
        If a value is out of range or the a-interval conditions above fail.
    """

    a_min: float = 1.0
    a_max: float = 2.0
    a_hat: float = 1.5
    a_true: float = 1.2
    a_amp: float = 0.5
    a_freq: float = 2.0
    lam: float = 1.0
    k: float = 10.0
    eta: float = 0.1
    y0: float = 1.0
    dy0: float = 1.0
    x_range: tuple = (5.0, 6.0)
    tf: float = 10.0
    dt: float = 1e-3
    portrait_tf: float = 10.0
    portrait_dt: float = 2e-3
    tol: float = 0.05
    _positive = ("a_min", "a_max", "a_hat", "a_true", "a_freq", "lam", "k", "eta", "x_range",
                 "tf", "dt", "portrait_tf", "portrait_dt", "tol")
    _nonnegative = ("a_amp",)

    def _check(self):
        if not self.a_min <= self.a_max:
            raise ParameterError("a_max", self.a_max, f"must be >= a_min={self.a_min}")
        for name in ("a_hat", "a_true"):
            val = getattr(self, name)
            if not self.a_min <= val <= self.a_max:
                raise ParameterError(name, val, f"must lie in [a_min, a_max]=[{self.a_min}, "
                                                f"{self.a_max}]")
        if self.a_hat - self.a_amp < self.a_min - 1e-12 or \
                self.a_hat + self.a_amp > self.a_max + 1e-12:
            raise ParameterError("a_amp", self.a_amp, "a_hat +- a_amp must stay in [a_min, a_max]")

    def F(self, y, dy):
        """Bound ``|f^ - f| <= F(y, y')`` of the nominal-model error.

        Parameters
        ----------
        y : float or array_like
            Position y.
        dy : float or array_like
            Velocity y', broadcast against ``y``.

        Returns
        -------
        float or ndarray
            ``max(a_max - a_hat, a_hat - a_min) y'^2 |cos 3y|``.
        """
        half = max(self.a_max - self.a_hat, self.a_hat - self.a_min)
        return half * np.asarray(dy) ** 2 * np.abs(np.cos(3.0 * np.asarray(y)))



def second_order_plant(a: float | Callable = 1.2) -> Callable:
    """Plant y'' = -a(t) y'^2 cos 3y + u as ``plant(x, t, u)``; ``a`` is a number or ``a(t)``.

    Parameters
    ----------
    a : float or callable, optional
        The coefficient: a constant, or a function ``a(t)`` of time (s). Default 1.2, the
        lecture's ``a_true``.

    Returns
    -------
    callable
        ``plant(x, t, u)`` returning ``(y', y'')`` for the state ``x = (y, y')``
        (column-wise on stacked states).
    """
    a_of_t = a if callable(a) else (lambda t, a=float(a): a)

    def plant(x, t, u):
        y, dy = x[0], x[1]
        return dy, -a_of_t(t) * dy ** 2 * np.cos(3.0 * y) + u
    return plant



def second_order_controller(p: SecondOrderParams) -> Callable:
    """Sliding controller of the lecture's second-order example, ``control(x, t)``.

    ``s = y' + lambda y`` (regulation, y_d = 0), ``u^ = -f^ - lambda y' = a_hat y'^2 cos 3y -
    lambda y'`` and ``u = u^ - k sign(s)``, exactly the lecture's code. (The lecture's printed
    ``s' = a y'^2 cos 3y + u - lambda y'`` has its signs flipped; with the plant as written
    s' = -a y'^2 cos 3y + u + lambda y', which is what ``u^`` cancels.) The sliding condition
    holds wherever ``k >= F(y, y') + eta``.

    Parameters
    ----------
    p : SecondOrderParams
        The example's parameters; ``a_hat``, ``lam`` and ``k`` are used.

    Returns
    -------
    callable
        ``control(x, t)`` returning u for the state ``x = (y, y')`` (column-wise on stacked
        states).
    """
    def control(x, t):
        y, dy = x[0], x[1]
        s = dy + p.lam * y
        u_hat = p.a_hat * dy ** 2 * np.cos(3.0 * y) - p.lam * dy
        return u_hat - p.k * np.sign(s)
    return control



def sine_trajectory(t):
    """Desired trajectory of the underwater example: ``(y_d, y_d', y_d'') = (sin t, cos t, -sin t)``.

    Parameters
    ----------
    t : float or array_like
        Time(s) (s).

    Returns
    -------
    tuple of 3 floats or ndarrays
        ``(sin t, cos t, -sin t)``, shaped like ``t``.
    """
    return np.sin(t), np.cos(t), -np.sin(t)



@dataclass(frozen=True)
class UnderwaterParams(LectureParams):
    """Underwater vehicle ``m y'' + b y'|y'| + c g = u`` (lecture, "Bounds on Sliding Gain").

    True parameters ``m = m0 + m1 sin t``, ``b = b0 + b1 sin t``, ``c = c0 + c1 sin t``; guesses
    ``m_hat, b_hat, c_hat``; surface s = y~' + lam y~ (n = 2), gain ``k``, reaching rate ``eta``,
    boundary layer ``Phi``; y_d = sin t. Values from docs/conventions.md sec. 5 (the lecture's code).

    ``u_hat_form`` selects the nominal control: ``"consistent"`` (default) is the lecture's
    formula u^ = h^-1 (-f^ + y_d'' + lam y~'), i.e. a term -lam (y' - y_d'); ``"lecture-code"``
    is the lecture's code, which uses +lam (y' - y_d') (docs/conventions.md sec. 5).

    Parameters
    ----------
    m0, m1 : float, optional
        True mass m(t) = m0 + m1 sin t, with m0 > 0 and 0 <= m1 < m0. Defaults 1.2 and 0.5.
    b0, b1 : float, optional
        True drag coefficient b(t) = b0 + b1 sin t (b0 > 0, b1 >= 0). Defaults 1.9 and 0.5.
    c0, c1 : float, optional
        True coefficient c(t) = c0 + c1 sin t of the c g term (c0 > 0, c1 >= 0). Defaults 5.2
        and 0.2.
    g : float, optional
        Gravitational acceleration (m/s^2), > 0. Default 9.81.
    m_hat, b_hat, c_hat : float, optional
        The controller's guesses of m, b and c, > 0. Defaults 1, 2 and 5.
    lam : float, optional
        Surface slope lambda > 0 of s = y~' + lambda y~ (1/s). Default 1.
    k : float, optional
        Switching gain k > 0 of u = u^ + (k/h^) sign(s). Default 15.
    eta : float, optional
        Reaching rate eta > 0 of the sliding condition (reaching-time bound ``|s(0)|/eta`` and
        the gain bounds). Default 0.1.
    Phi : float, optional
        Boundary-layer thickness Phi > 0 of the smoothed law, in units of s. Default 0.05.
    y0, dy0 : float, optional
        Initial state y(0), y'(0). Defaults -1 and 0.
    tf : float, optional
        Simulated duration (s), > 0. Default 15.
    dt : float, optional
        Fixed RK4 step and sampling period (s), > 0 and <= ``tf``. Default 1e-3.
    settle : float, optional
        The "settled" statistics start this many time constants 1/lambda after the surface
        (or the boundary layer) is reached (>= 0). Default 5.
    u_hat_form : {"consistent", "lecture-code"}, optional
        The sign of the lambda term of the nominal control, see above. Default
        ``"consistent"``.

    Raises
    ------
    ParameterError
        If a value is out of range, ``m1 >= m0`` or ``u_hat_form`` is unknown.
    """

    m0: float = 1.2
    m1: float = 0.5
    b0: float = 1.9
    b1: float = 0.5
    c0: float = 5.2
    c1: float = 0.2
    g: float = 9.81
    m_hat: float = 1.0
    b_hat: float = 2.0
    c_hat: float = 5.0
    lam: float = 1.0
    k: float = 15.0
    eta: float = 0.1
    Phi: float = 0.05
    y0: float = -1.0
    dy0: float = 0.0
    tf: float = 15.0
    dt: float = 1e-3
    settle: float = 5.0
    u_hat_form: str = "consistent"
    _positive = ("m0", "b0", "c0", "g", "m_hat", "b_hat", "c_hat", "lam", "k", "eta", "Phi",
                 "tf", "dt")
    _nonnegative = ("m1", "b1", "c1", "settle")

    def _check(self):
        if self.m1 >= self.m0:
            raise ParameterError("m1", self.m1, f"must be < m0={self.m0} (mass stays > 0)")
        v.choice("u_hat_form", self.u_hat_form, {"consistent", "lecture-code"})

    def true_params(self, t):
        """``(m, b, c)`` at time ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).

        Returns
        -------
        tuple of 3 floats or ndarrays
            ``(m0 + m1 sin t, b0 + b1 sin t, c0 + c1 sin t)``, shaped like ``t``.
        """
        st = np.sin(t)
        return self.m0 + self.m1 * st, self.b0 + self.b1 * st, self.c0 + self.c1 * st



def underwater_plant(p: UnderwaterParams) -> Callable:
    """``plant(x, t, u)``: ``y'' = (-b y'|y'| - c g + u)/m`` with the time-varying m, b, c.

    (The lecture's printed reformulation ``(b/m) y'|y'| - (b/c) g`` has typos; its code, used
    here, is right.)

    Parameters
    ----------
    p : UnderwaterParams
        The true parameters ``m0, m1, b0, b1, c0, c1`` and ``g`` are used.

    Returns
    -------
    callable
        ``plant(x, t, u)`` returning ``(y', y'')`` for the state ``x = (y, y')``.
    """
    def plant(x, t, u):
        y, dy = x[0], x[1]
        m, b, c = p.true_params(t)
        return dy, (-b * dy * np.abs(dy) - c * p.g + u) / m
    return plant



def underwater_terms(p: UnderwaterParams, x, t):
    """The sliding variable, the nominal control and the nominal model at ``(x, t)``.

    Parameters
    ----------
    p : UnderwaterParams
        The guesses ``m_hat, b_hat, c_hat``, ``g``, ``lam`` and ``u_hat_form`` are used.
    x : array_like, shape (2,) or (2, N)
        State ``(y, y')``; columns are handled element-wise.
    t : float or array_like, shape (N,)
        Time(s) (s).

    Returns
    -------
    s : float or ndarray
        ``y~' + lam y~`` with ``y~ = y_d - y``.
    u_hat : float or ndarray
        ``h^-1 (-f^ + y_d'' +- lam y~')`` (the sign per ``u_hat_form``).
    f_hat : float or ndarray
        The nominal ``f^ = (-b^ y'|y'| - c^ g) / m^``.
    h_hat : float
        ``1 / m^``.
    """
    y, dy = x[0], x[1]
    yd, dyd, ddyd = sine_trajectory(t)
    e, de = yd - y, dyd - dy                      # y~ = y_d - y and its derivative
    s = de + p.lam * e
    f_hat = (-p.b_hat * dy * np.abs(dy) - p.c_hat * p.g) / p.m_hat
    h_hat = 1.0 / p.m_hat
    lam_term = p.lam * de if p.u_hat_form == "consistent" else -p.lam * de
    u_hat = (-f_hat + ddyd + lam_term) / h_hat
    return s, u_hat, f_hat, h_hat



def underwater_controller(p: UnderwaterParams, Phi: float | None = None) -> Callable:
    """Sliding controller of the underwater vehicle, ``control(x, t)``.

    ``u = u^ + (k/h^) sign(s)`` (switching) or ``u = u^ + (k/h^) sat(s/Phi)`` (boundary layer,
    ``Phi`` > 0), with s = y~' + lam y~, y~ = y_d - y and
    ``u^ = h^-1 (-f^ + y_d'' + lam y~')`` (lecture, "Sliding mode for N-Dimensional Companion
    Form"). With ``p.u_hat_form == "consistent"`` (default) the lambda term is
    ``-lam (y' - y_d')``, consistent with the lecture's definition of y~; the lecture's code
    writes ``+lam (y' - y_d')`` (``u_hat_form="lecture-code"``). Both converge because k = 15
    dominates (docs/conventions.md sec. 5). The code's ``-k m_hat sign(y - y_d + ...)`` equals
    ``(k/h^) sign(s)`` here.

    Parameters
    ----------
    p : UnderwaterParams
        The guesses ``m_hat, b_hat, c_hat``, ``g``, ``lam``, ``k`` and ``u_hat_form`` are
        used.
    Phi : float, optional
        Boundary-layer thickness (> 0, units of s); None (the default) gives the switching
        law. ``p.Phi`` is not used here.

    Returns
    -------
    callable
        ``control(x, t)`` returning u for the state ``x = (y, y')`` at time ``t`` (s).

    Raises
    ------
    ParameterError
        If ``Phi`` is given and not positive.
    """
    if Phi is not None:
        Phi = v.positive("Phi", Phi)

    def control(x, t):
        s, u_hat, _, h_hat = underwater_terms(p, x, t)
        return u_hat + p.k / h_hat * switching(s, Phi)
    return control



def underwater_bounds(p: UnderwaterParams, dy):
    """Model-error bounds of the underwater vehicle over the parameter box.

    The box is ``m in [m0 - m1, m0 + m1]``, ``b in [b0 - b1, b0 + b1]``, ``c in [c0 - c1, c0 + c1]``
    (everything the sine variation reaches, treated as independent). ``f`` is monotone in b, c
    and 1/m, so the extremes of ``|f^ - f|`` and ``|h^ - h|`` sit at the box corners.

    Parameters
    ----------
    p : UnderwaterParams
    dy : float or array_like
        Velocity y'.

    Returns
    -------
    dict
        ``F`` (array like ``dy``) with ``|f^ - f| <= F``, ``H`` with ``|h^ - h| <= H``, ``h_min``,
        ``h_max`` and ``h_hat``. These use the lecture's guesses (not the box midpoints the
        lecture's derivation assumes).
    """
    dy = np.asarray(dy, dtype=float)
    f_hat = (-p.b_hat * dy * np.abs(dy) - p.c_hat * p.g) / p.m_hat
    F = np.zeros_like(dy)
    for m, b, c in product((p.m0 - p.m1, p.m0 + p.m1), (p.b0 - p.b1, p.b0 + p.b1),
                           (p.c0 - p.c1, p.c0 + p.c1)):
        F = np.maximum(F, np.abs(f_hat - (-b * dy * np.abs(dy) - c * p.g) / m))
    h_hat = 1.0 / p.m_hat
    h_min, h_max = 1.0 / (p.m0 + p.m1), 1.0 / (p.m0 - p.m1)
    return {"F": F, "H": max(abs(h_hat - h_min), abs(h_hat - h_max)), "h_min": h_min,
            "h_max": h_max, "h_hat": h_hat}



@dataclass(frozen=True)
class GainBoundParams(UnderwaterParams):
    """Parameters of the ``gain-bound`` example: the underwater vehicle's (same fields).

    See :class:`UnderwaterParams` for the model; ``Phi`` and ``settle`` are not used by this
    example.

    Parameters
    ----------
    m0, m1 : float, optional
        True mass m(t) = m0 + m1 sin t, with m0 > 0 and 0 <= m1 < m0. Defaults 1.2 and 0.5.
    b0, b1 : float, optional
        True drag coefficient b(t) = b0 + b1 sin t (b0 > 0, b1 >= 0). Defaults 1.9 and 0.5.
    c0, c1 : float, optional
        True coefficient c(t) = c0 + c1 sin t of the c g term (c0 > 0, c1 >= 0). Defaults 5.2
        and 0.2.
    g : float, optional
        Gravitational acceleration (m/s^2), > 0. Default 9.81.
    m_hat, b_hat, c_hat : float, optional
        The controller's guesses of m, b and c, > 0. Defaults 1, 2 and 5.
    lam : float, optional
        Surface slope lambda > 0 of s = y~' + lambda y~ (1/s). Default 1.
    k : float, optional
        Switching gain k > 0 of u = u^ + (k/h^) sign(s). Default 15.
    eta : float, optional
        Reaching rate eta > 0 of the sliding condition (reaching-time bound ``|s(0)|/eta`` and
        the gain bounds). Default 0.1.
    Phi : float, optional
        Boundary-layer thickness Phi > 0 of the smoothed law, in units of s. Default 0.05.
    y0, dy0 : float, optional
        Initial state y(0), y'(0). Defaults -1 and 0.
    tf : float, optional
        Simulated duration (s), > 0. Default 15.
    dt : float, optional
        Fixed RK4 step and sampling period (s), > 0 and <= ``tf``. Default 1e-3.
    settle : float, optional
        The "settled" statistics start this many time constants 1/lambda after the surface
        (or the boundary layer) is reached (>= 0). Default 5.
    u_hat_form : {"consistent", "lecture-code"}, optional
        The sign of the lambda term of the nominal control, see above. Default
        ``"consistent"``.

    Raises
    ------
    ParameterError
        If a value is out of range, ``m1 >= m0`` or ``u_hat_form`` is unknown.
    """

