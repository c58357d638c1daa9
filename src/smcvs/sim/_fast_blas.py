"""Fused multiply-add and the small products of the fast path, in the rounding of NumPy's BLAS.

Rounding like the reference
---------------------------
The SMC starts *on* its sliding surface (Sec. 9.1 vii): ``phi(0)`` is rounding noise, so
``sign(phi(0))``, and the whole trajectory, is decided by the last bits of ``e``, ``e'``, ``e''``.
To give the same trajectories the kernels round like NumPy. NumPy sends every ``@`` to OpenBLAS,
whose small kernels on x86-64 with FMA compute

* matrix and dot products as one FMA chain along ``k`` (:func:`mm4`, :func:`mm6`, :func:`dot6`);
* ``A @ x`` for a C-ordered 6x6 ``A`` (``dgemv_t``) as ``((p0+p2)+(p1+p3)) + fma(a4,x4,p5)``
  with ``pk = a_k x_k`` (:func:`gemv6`), and ``A.T @ x`` (``dgemv_n``) as in :func:`gemv6_t`.

:func:`smcvs.sim.fast.blas_compatible` checks these against NumPy at run time. Everything else
keeps the reference's order of operations (no fast-math: LLVM neither reorders nor contracts).
``x ** 2`` on a NumPy scalar is libm's ``pow`` (not always correctly rounded): :func:`thetau`
calls ``pow`` with a run-time exponent (``fp[F_TWO]``) so that LLVM keeps the call.
"""

from __future__ import annotations


from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["fma", "mm4", "mm4h", "mm3", "mm6", "dot6", "gemv6", "gemv6_t", "square"]


@intrinsic
def fma(typingctx, a, b, c):
    """``a*b + c`` rounded once (LLVM's ``llvm.fma.f64``: the FMA instruction)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(dbl, [dbl] * 3),
                                            "llvm.fma.f64")
        vals = [context.cast(builder, v, t, types.float64) for v, t in zip(args, signature.args)]
        return builder.call(fn, vals)

    return sig, codegen


@njit(cache=True, inline="always")
def mm4(M, a, b, c):
    """``M[c] = M[a] @ M[b]`` (4x4; one FMA chain along k per entry; ``c`` not ``a`` or ``b``)."""
    for i in range(4):
        x0, x1, x2, x3 = M[a, i, 0], M[a, i, 1], M[a, i, 2], M[a, i, 3]
        for j in range(4):
            M[c, i, j] = fma(x3, M[b, 3, j], fma(x2, M[b, 2, j], fma(x1, M[b, 1, j],
                             fma(x0, M[b, 0, j], 0.0))))


@njit(cache=True, inline="always")
def mm4h(M, a, b, c):
    """:func:`mm4` for homogeneous transforms (bottom rows exactly ``[0, 0, 0, 1]``, checked when
    the model is built): the bottom row of the product is exactly ``[0, 0, 0, 1]``."""
    for i in range(3):
        x0, x1, x2, x3 = M[a, i, 0], M[a, i, 1], M[a, i, 2], M[a, i, 3]
        for j in range(4):
            M[c, i, j] = fma(x3, M[b, 3, j], fma(x2, M[b, 2, j], fma(x1, M[b, 1, j],
                             fma(x0, M[b, 0, j], 0.0))))
    M[c, 3, 0] = 0.0
    M[c, 3, 1] = 0.0
    M[c, 3, 2] = 0.0
    M[c, 3, 3] = 1.0


@njit(cache=True, inline="always")
def mm3(M, a, b, c):
    """``M[c] = M[a] @ M[b]`` (3x3)."""
    for i in range(3):
        x0, x1, x2 = M[a, i, 0], M[a, i, 1], M[a, i, 2]
        for j in range(3):
            M[c, i, j] = fma(x2, M[b, 2, j], fma(x1, M[b, 1, j], fma(x0, M[b, 0, j], 0.0)))


@njit(cache=True, inline="always")
def mm6(M, a, b, c):
    """``M[c] = M[a] @ M[b]`` (6x6)."""
    for i in range(6):
        x0, x1, x2 = M[a, i, 0], M[a, i, 1], M[a, i, 2]
        x3, x4, x5 = M[a, i, 3], M[a, i, 4], M[a, i, 5]
        for j in range(6):
            M[c, i, j] = fma(x5, M[b, 5, j], fma(x4, M[b, 4, j], fma(x3, M[b, 3, j], fma(
                x2, M[b, 2, j], fma(x1, M[b, 1, j], fma(x0, M[b, 0, j], 0.0))))))


@njit(cache=True, inline="always")
def dot6(V, x, y):
    """``V[x] @ V[y]`` (one FMA chain: OpenBLAS's ddot on short vectors)."""
    acc = 0.0
    for i in range(6):
        acc = fma(V[x, i], V[y, i], acc)
    return acc


@njit(cache=True, inline="always")
def gemv6(M, a, V, x, y):
    """``V[y] = M[a] @ V[x]`` for a C-ordered 6x6 matrix (OpenBLAS ``dgemv_t``'s rounding)."""
    x0, x1, x2, x3, x4, x5 = V[x, 0], V[x, 1], V[x, 2], V[x, 3], V[x, 4], V[x, 5]
    for i in range(6):
        V[y, i] = ((M[a, i, 0] * x0 + M[a, i, 2] * x2) + (M[a, i, 1] * x1 + M[a, i, 3] * x3)) \
            + fma(M[a, i, 4], x4, M[a, i, 5] * x5)


@njit(cache=True, inline="always")
def gemv6_t(M, a, V, x, y):
    """``V[y] = M[a].T @ V[x]`` (OpenBLAS ``dgemv_n``'s rounding)."""
    x0, x1, x2, x3, x4, x5 = V[x, 0], V[x, 1], V[x, 2], V[x, 3], V[x, 4], V[x, 5]
    for j in range(4):
        V[y, j] = fma(M[a, 3, j], x3, fma(M[a, 2, j], x2, fma(M[a, 0, j], x0, M[a, 1, j] * x1))) \
            + fma(M[a, 4, j], x4, M[a, 5, j] * x5)
    for j in range(4, 6):
        V[y, j] = fma(M[a, 5, j], x5, fma(M[a, 4, j], x4, fma(M[a, 3, j], x3, fma(
            M[a, 2, j], x2, fma(M[a, 1, j], x1, fma(M[a, 0, j], x0, 0.0))))))



@intrinsic
def _bits(typingctx, x):
    """The IEEE-754 bits of a float64, as an int64 (a bit cast, no call)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 of IEEE-754 bits ``b`` (int64; a bit cast)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


@njit(cache=True, inline="always")
def square(x, two):
    """``x ** 2`` as NumPy computes it for a scalar: libm's ``pow(x, 2)``. That is the correctly
    rounded ``x * x`` except (glibc: error < 0.52 ulp) when ``x^2`` lies within 0.02 ulp of a
    rounding tie; there, and at powers of two or outside the normal range, call ``pow``.

    The power of two and the ulp ``2^(E - 1075)`` of ``p = x * x`` (biased exponent ``E``) come
    from the bits of ``p``, as ``math.frexp`` would give them (``p = m 2^e``, ``m = 0.5`` iff
    the mantissa bits are zero, ``ulp = 2^(e - 53)``, ``e = E - 1022``), without its call."""
    p = x * x
    if not 1e-290 < p < 1e290:
        return x ** two
    err = fma(x, x, -p)  # x^2 = p + err exactly
    b = _bits(p)
    ulp = _from_bits(((b >> 52) - 52) << 52)  # p > 0: no sign bit; 2^(E - 1075) is normal
    if (b & 0xFFFFFFFFFFFFF) == 0 or abs(err) > 0.46 * ulp:
        return x ** two
    return p


