"""Whether the fast path's products round like NumPy's on this machine (:func:`blas_compatible`).

The kernels (:mod:`smcvs.sim._fast_blas`) write the 4x4 and 6x6 products, ``A @ x``, ``A.T @ x``
and the dot product in the order of OpenBLAS's kernels on some CPUs; where that holds the fast
path gives the reference's floats bit for bit (tests/test_fast.py's ``bit_exact`` tests run
there and skip elsewhere). Re-exported by :mod:`smcvs.sim.fast`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import _fast_kernels as K

__all__ = ["blas_compatible"]

_BLAS_OK = None


def blas_compatible(trials: int = 200, seed: int = 0) -> bool:
    """True when the kernels' products round exactly like NumPy's ``@`` on this machine.

    The fast path then gives the reference's trajectories to the last bit, up to the inverse
    (bit for bit with ``pinv='lapack'``). Otherwise an SMC that starts exactly on its sliding
    surface (``phi(0)`` is rounding noise) may pick other signs at the first step, and the two
    paths part by about ``Ts u+``.

    The answer of the first call is cached for the process; later calls return it whatever
    their arguments.

    Parameters
    ----------
    trials : int, optional
        Number of random operand sets tried for each kernel product (4x4 and 6x6 matrix
        products, ``A @ x``, ``A.T @ x``, dot product, ``x ** 2``); default 200.
    seed : int, optional
        Seed of the random operands (standard normal), default 0.

    Returns
    -------
    bool
        True when every product matched NumPy's bit for bit.
    """
    global _BLAS_OK
    if _BLAS_OK is not None:
        return _BLAS_OK
    rng = np.random.default_rng(seed)
    ok = True
    M4, M6, V = np.zeros((3, 4, 4)), np.zeros((3, 6, 6)), np.zeros((3, 6))
    for _ in range(trials):
        M4[0], M4[1] = rng.standard_normal((4, 4)), rng.standard_normal((4, 4))
        M6[0], M6[1], V[0] = rng.standard_normal((6, 6)), rng.standard_normal((6, 6)), \
            rng.standard_normal(6)
        K.mm4(M4, 0, 1, 2)
        ok &= np.array_equal(M4[2], M4[0] @ M4[1])
        K.mm6(M6, 0, 1, 2)
        ok &= np.array_equal(M6[2], M6[0] @ M6[1])
        K.gemv6(M6, 0, V, 0, 1)
        ok &= np.array_equal(V[1], M6[0] @ V[0])
        K.gemv6_t(M6, 0, V, 0, 2)
        ok &= np.array_equal(V[2], M6[0].T @ V[0])
        ok &= K.dot6(V, 0, 0) == V[0] @ V[0]
        ok &= _pow_probe(V[0, 0], np.array([2.0])) == np.float64(V[0, 0]) ** 2
    _BLAS_OK = bool(ok)
    return _BLAS_OK


@njit(cache=True)
def _pow_probe(x, two):
    return x ** two[0]
