"""The adaptive switching gains of :mod:`smcvs.control.adaptive` on the compiled fast path.

:func:`adaptive_gain` is one call of :meth:`smcvs.control.adaptive.AdaptiveGain.__call__`:
``sigma = ||phi||_inf``, the gain used is the state ``u+_k``, ``eps = c u+_k Ts`` (or the fixed
``eps``), then ``u+_{k+1} = clip(u+_k + Ts du+/dt, u_min, u_max)``, with ``du+/dt`` and the
clipping compiled from the reference's own functions (:func:`~smcvs.control.adaptive.plestan_rate`,
:func:`~smcvs.control.adaptive.huang_rate`, :func:`~smcvs.control.adaptive.next_gain`). The state
lives in the workspace slot ``V_ADAPT`` (``[u+ next, u+ used, sigma, eps]``) and the parameters in
``fp`` (``F_RATE`` .. ``F_MU``); :func:`smcvs.sim.fast.fast_model` reads them from the gain object.
"""

from __future__ import annotations

import math

from numba import njit

from ..control import adaptive as _adaptive
from ._fast_layout import ADAPT_PLESTAN, F_BANDF, F_EPS, F_MU, F_RATE, F_TS, F_UMAX, F_UMIN, \
    I_ADAPT, V_ADAPT

_shared = njit(cache=True, inline="always")
plestan_rate = _shared(_adaptive.plestan_rate)
huang_rate = _shared(_adaptive.huang_rate)
next_gain = _shared(_adaptive.next_gain)

#: The reference's functions compiled here (part of the fast path's cache digest).
SHARED_FORMULAS = (_adaptive.plestan_rate, _adaptive.huang_rate, _adaptive.next_gain)


@njit(cache=True, inline="always")
def adaptive_gain(ip, fp, V, phi):
    """The gain of this step from the constraint vector ``V[phi]``; advances the state.

    Returns ``u+_k`` (also in ``V[V_ADAPT, 1]``; ``sigma`` and ``eps`` in ``V[V_ADAPT, 2:4]``).
    ``sigma`` is NaN when a ``phi_i`` is (as :func:`numpy.max`).
    """
    sigma = 0.0
    for i in range(6):
        a = abs(V[phi, i])
        if a > sigma or math.isnan(a):
            sigma = a
            if math.isnan(a):
                break
    u = V[V_ADAPT, 0]
    ts = fp[F_TS]
    eps = fp[F_EPS]
    if math.isnan(eps):
        eps = fp[F_BANDF] * u * ts
    if ip[I_ADAPT] == ADAPT_PLESTAN:
        du = plestan_rate(sigma, u, eps, fp[F_RATE], fp[F_MU])
    else:
        du = huang_rate(sigma, eps, fp[F_RATE])
    V[V_ADAPT, 1] = u
    V[V_ADAPT, 2] = sigma
    V[V_ADAPT, 3] = eps
    V[V_ADAPT, 0] = next_gain(u, ts, du, fp[F_UMIN], fp[F_UMAX])
    return u
