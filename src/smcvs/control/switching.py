"""The lecture's switching functions and sliding-gain bound (Lecture 6, "Sliding Mode").

``sign(s)`` or its boundary-layer smoothing ``sat(s / Phi)`` ("Continuous Approximations of
Switching Control Laws"), and the gain ``k`` that satisfies the sliding condition for
``y^(n) = f + h u`` under bounded model errors ("Bounds on Sliding Gain"). Like
:mod:`smcvs.control.theorem`, these work for any system.
"""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from ..errors import ParameterError

__all__ = ["sat", "switching", "sliding_gain_bound"]


def sat(z):
    """Saturation ``sat(z) = clip(z, -1, 1)`` (the lecture's boundary-layer smoothing).

    Parameters
    ----------
    z : float or array_like
        Argument, typically ``s / Phi``; arrays are saturated element-wise.

    Returns
    -------
    float or ndarray
        ``z`` clipped to [-1, 1].
    """
    return np.clip(z, -1.0, 1.0)



def switching(s, phi: float | None = None):
    """``sign(s)``, or ``sat(s / phi)`` inside a boundary layer of thickness ``phi`` > 0.

    Lecture, "Continuous Approximations of Switching Control Laws": ``B(t) = {x : |s| <= Phi}``.

    Parameters
    ----------
    s : float or array_like
        Sliding variable(s); arrays are handled element-wise.
    phi : float, optional
        Boundary-layer thickness Phi (same unit as ``s``); None or 0 (the default None) gives
        the discontinuous ``sign(s)``.

    Returns
    -------
    float or ndarray
        ``sign(s)`` or ``sat(s / phi)``, in [-1, 1].
    """
    if phi is None or phi == 0:
        return np.sign(s)
    return sat(np.asarray(s, dtype=float) / phi)



def sliding_gain_bound(eta, F, H, u_hat, h_min, h_hat=None, form: str = "printed"):
    """Sliding gain that satisfies the sliding condition (lecture, "Bounds on Sliding Gain").

    For ``y^(n) = f + h u`` with ``|f^ - f| <= F``, ``|h^ - h| <= H``, ``0 < h_min <= h`` and the
    control ``u = u^ + (k/h^) sign(s)``:

    * ``form="printed"`` (the lecture's boxed result): ``k >= (H / h_min) (eta + F + H |u^|)``;
    * ``form="derived"`` (the lecture's preceding line ``k >= (h^/h)(eta + |f~| + |h~||u^|)``
      taken at its worst case ``h = h_min``): ``k >= (h^ / h_min) (eta + F + H |u^|)``.

    The two differ only by the leading factor. The printed one cannot be sufficient in general:
    with an exactly known ``h`` (``H = 0``) it asks ``k >= 0`` whatever ``F``, whereas the
    sliding condition needs ``k >= eta + F``. It is kept as the default because it is what the
    lecture prints; use ``form="derived"`` for a gain that provably satisfies the condition.

    Parameters
    ----------
    eta : float or array_like
        Reaching rate eta > 0 of the sliding condition ``(1/2) d(s^2)/dt <= -eta |s|``.
    F, H : float or array_like
        Bounds on the errors of f^ and h^ (>= 0); arrays are evaluated element-wise.
    u_hat : float or array_like
        Nominal control u^.
    h_min : float
        Lower bound of h (> 0).
    h_hat : float, optional
        Estimate h^ (> 0), required for ``form="derived"``.
    form : {"printed", "derived"}
        Which bound, see above; default ``"printed"``.

    Returns
    -------
    float or ndarray
        The minimal gain.

    Examples
    --------
    >>> float(sliding_gain_bound(0.1, 2.0, 0.5, 3.0, h_min=0.5))
    3.6
    >>> float(sliding_gain_bound(0.1, 2.0, 0.5, 3.0, h_min=0.5, h_hat=1.0, form="derived"))
    7.2
    """
    v.choice("form", form, {"printed", "derived"})
    h_min = v.positive("h_min", h_min)
    eta_a, F_a, H_a = (np.asarray(z, dtype=float) for z in (eta, F, H))
    for name, z in (("eta", eta_a), ("F", F_a), ("H", H_a)):
        if not np.all(np.isfinite(z)) or np.any(z < 0):
            raise ParameterError(name, z if z.ndim else float(z), "must be finite and >= 0")
    if np.any(eta_a <= 0):
        raise ParameterError("eta", eta, "must be > 0")
    core = eta_a + F_a + H_a * np.abs(np.asarray(u_hat, dtype=float))
    if form == "printed":
        return H_a / h_min * core
    if h_hat is None:
        raise ParameterError("h_hat", h_hat, "is required for form='derived'")
    return v.positive("h_hat", h_hat) / h_min * core

