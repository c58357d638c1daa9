"""``A x = b`` for the small square systems of a run's start, in an order no BLAS decides.

NumPy's ``pinv`` and ``solve`` call LAPACK, whose BLAS kernels OpenBLAS picks per CPU at run
time (Haswell, Zen, SkylakeX, ...); they sum in different orders, so ``J_s^+ v`` differs in its
last bits from one CPU to another. The start of a run on its sliding surface (Sec. 9.1 vii,
:func:`smcvs.scenarios.paper.initial_state`) and the refinement of the printed ``q(0)``
(:func:`~smcvs.scenarios.paper.refine_q0`) are such products, and a sliding-mode run
amplifies a last-bit change of its start into a different switching pattern: measured with
``OPENBLAS_CORETYPE=SkylakeX`` against this AMD EPYC's default kernels, ``q'(0)`` differed by
1e-16 rad/s and three claims of ``smcvs reproduce`` changed their verdict. :func:`solve` is
Gaussian elimination with partial pivoting in Python floats: IEEE double operations in a fixed
order, so the start, and with it every compiled run (whose kernels call no BLAS), is the same
under each of OpenBLAS's FMA kernels (Haswell, Zen, SkylakeX; tests/test_exact_solve.py). Its
inputs ``J_s``, ``e`` still come from NumPy's products, which OpenBLAS's kernels without FMA
(Sandybridge, Prescott) round otherwise.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector
from ..errors import ParameterError, SingularityError

__all__ = ["solve", "PIVOT_RCOND"]

#: a pivot below this times the largest entry of ``A`` in magnitude counts as singular
PIVOT_RCOND = 1e-13


def solve(A, b, name: str = "A") -> np.ndarray:
    """``x = A^-1 b`` by Gaussian elimination with partial pivoting, in Python floats.

    For a square nonsingular ``A`` this is the ``pinv(A) @ b`` of the paper's formulas,
    computed in an order that does not depend on the CPU or the BLAS (module notes).

    Parameters
    ----------
    A : array_like, shape (n, n)
        The matrix (finite).
    b : array_like, shape (n,)
        The right-hand side (finite).
    name : str, optional
        The matrix's name in the error message (e.g. ``"J_s at q(0)"``).

    Returns
    -------
    numpy.ndarray, shape (n,)

    Raises
    ------
    ParameterError
        If the shapes do not match or an entry is not finite.
    SingularityError
        If a pivot is below :data:`PIVOT_RCOND` times the largest entry of ``A``.
    """
    A = as_matrix(name, A, (None, None))
    n = A.shape[0]
    if A.shape != (n, n):
        raise ParameterError(name, A.shape, "must be a square matrix")
    b = as_vector("b", b, n)
    M = [[float(v) for v in row] + [float(b[i])] for i, row in enumerate(A.tolist())]
    scale = max((abs(v) for row in M for v in row[:n]), default=0.0)
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(M[r][c]))
        if not abs(M[p][c]) > PIVOT_RCOND * scale:
            raise SingularityError(f"{name} is singular: pivot {M[p][c]:.3g} in column {c}, "
                                   f"largest entry {scale:.3g}")
        M[c], M[p] = M[p], M[c]
        for r in range(c + 1, n):
            f = M[r][c] / M[c][c]
            if f != 0.0:
                row, top = M[r], M[c]
                for k in range(c, n + 1):
                    row[k] = row[k] - f * top[k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = M[r][n]
        for k in range(r + 1, n):
            s = s - M[r][k] * x[k]
        x[r] = s / M[r][r]
    return np.array(x)
