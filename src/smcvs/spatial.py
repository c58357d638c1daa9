"""Spatial maths: homogeneous transforms, the paper's compact pose, theta-u, twist transforms, and
the rate ``J' q'`` of a Jacobian along a joint motion.

Conventions (docs/conventions.md sec. 3): ``aMb`` is the 4x4 pose of frame b in frame a; the compact
pose ``[x, y, z, a, b, g]`` is a translation plus ``R = Rx(a) @ Ry(b) @ Rz(g)`` (ViSP's
``vpRxyzVector``, SciPy's ``Rotation.from_euler("XYZ", [a, b, g])``); twists are ``[v; w]``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "cross", "skew", "unskew", "rotx", "roty", "rotz", "transform", "transl", "inv", "pose_to_matrix",
    "matrix_to_pose", "thetau", "thetau_to_rotation", "twist_transform", "sinc", "rate_step",
    "rate_points", "jacobian_rate",
]


def cross(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (cheaper than ``numpy.cross`` for single vectors).

    Parameters
    ----------
    a : array_like, shape (3,)
        Left factor.
    b : array_like, shape (3,)
        Right factor.

    Returns
    -------
    ndarray, shape (3,)
        ``a x b``.
    """
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def skew(v) -> np.ndarray:
    """Skew-symmetric matrix ``[v]x`` with ``[v]x @ w = v x w``.

    Parameters
    ----------
    v : array_like, shape (3,)
        Vector whose cross-product matrix is built.

    Returns
    -------
    ndarray, shape (3, 3)
        ``[[0, -v_z, v_y], [v_z, 0, -v_x], [-v_y, v_x, 0]]``.
    """
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unskew(S) -> np.ndarray:
    """Vector of the antisymmetric part of ``S`` (inverse of :func:`skew`).

    Parameters
    ----------
    S : array_like, shape (3, 3)
        Any 3x3 matrix; only its antisymmetric part ``(S - S^T) / 2`` is used.

    Returns
    -------
    ndarray, shape (3,)
        ``v`` with ``[v]x = (S - S^T) / 2``.
    """
    S = np.asarray(S, dtype=float)
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def rotx(a: float) -> np.ndarray:
    """Rotation of ``a`` rad about x.

    Parameters
    ----------
    a : float
        Rotation angle (rad), positive counter-clockwise seen from +x.

    Returns
    -------
    ndarray, shape (3, 3)
        ``Rx(a)``.
    """
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def roty(a: float) -> np.ndarray:
    """Rotation of ``a`` rad about y.

    Parameters
    ----------
    a : float
        Rotation angle (rad), positive counter-clockwise seen from +y.

    Returns
    -------
    ndarray, shape (3, 3)
        ``Ry(a)``.
    """
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotz(a: float) -> np.ndarray:
    """Rotation of ``a`` rad about z.

    Parameters
    ----------
    a : float
        Rotation angle (rad), positive counter-clockwise seen from +z.

    Returns
    -------
    ndarray, shape (3, 3)
        ``Rz(a)``.
    """
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform(R=None, t=None) -> np.ndarray:
    """Homogeneous transform from a rotation ``R`` (3x3) and a translation ``t`` (3).

    Parameters
    ----------
    R : array_like, shape (3, 3), optional
        Rotation block ``aRb``; identity when omitted. Not checked for orthonormality.
    t : array_like, shape (3,), optional
        Translation ``atb`` (m); zero when omitted.

    Returns
    -------
    ndarray, shape (4, 4)
        ``[[R, t], [0, 0, 0, 1]]``.
    """
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def transl(x: float, y: float, z: float) -> np.ndarray:
    """Pure translation transform.

    Parameters
    ----------
    x, y, z : float
        Translation components (m).

    Returns
    -------
    ndarray, shape (4, 4)
        ``Trans(x, y, z)`` with an identity rotation.
    """
    return transform(t=(x, y, z))


def inv(T) -> np.ndarray:
    """Inverse of a homogeneous transform, ``[R^T, -R^T t]``.

    Parameters
    ----------
    T : array_like, shape (4, 4)
        Homogeneous transform ``aMb`` with an orthonormal rotation block (not checked).

    Returns
    -------
    ndarray, shape (4, 4)
        ``bMa``.
    """
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def pose_to_matrix(p) -> np.ndarray:
    """Compact pose ``[x, y, z, a, b, g]`` to ``aMb`` with ``R = Rx(a) Ry(b) Rz(g)``.

    Parameters
    ----------
    p : array_like, shape (6,)
        The paper's compact pose: translation ``x, y, z`` (m) and angles ``a, b, g`` (rad)
        of ``Rx(a) @ Ry(b) @ Rz(g)`` (SciPy's ``Rotation.from_euler("XYZ", [a, b, g])``).

    Returns
    -------
    ndarray, shape (4, 4)
        The homogeneous transform ``aMb``.
    """
    x, y, z, a, b, g = (float(v) for v in p)
    return transform(rotx(a) @ roty(b) @ rotz(g), (x, y, z))


def matrix_to_pose(T) -> np.ndarray:
    """Inverse of :func:`pose_to_matrix`: ``[x, y, z, a, b, g]`` with ``b`` in [-pi/2, pi/2].

    At gimbal lock (``|b| = pi/2``) ``g`` is set to 0 and ``a`` absorbs the whole rotation.

    Parameters
    ----------
    T : array_like, shape (4, 4)
        Homogeneous transform ``aMb`` with an orthonormal rotation block.

    Returns
    -------
    ndarray, shape (6,)
        Compact pose ``[x, y, z, a, b, g]`` (m, rad), ``a`` and ``g`` in [-pi, pi].
    """
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    # R = Rx(a) Ry(b) Rz(g): R[0,2] = sin b, R[1,2] = -sin a cos b, R[2,2] = cos a cos b,
    # R[0,0] = cos b cos g, R[0,1] = -cos b sin g.
    sb = min(1.0, max(-1.0, R[0, 2]))
    b = math.asin(sb)
    if abs(sb) < 1.0 - 1e-12:
        a = math.atan2(-R[1, 2], R[2, 2])
        g = math.atan2(-R[0, 1], R[0, 0])
    else:  # gimbal lock
        g = 0.0
        a = math.atan2(R[2, 1], R[1, 1])
    return np.array([T[0, 3], T[1, 3], T[2, 3], a, b, g])


def sinc(x: float) -> float:
    """Unnormalised sinc, ``sin(x)/x``, with its series near 0.

    Parameters
    ----------
    x : float
        Argument (rad); for ``|x| < 1e-4`` the series ``1 - x^2/6`` is used.

    Returns
    -------
    float
        ``sin(x) / x`` (1 at ``x = 0``).
    """
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


def thetau(R) -> np.ndarray:
    """Angle-axis vector ``theta*u`` of a rotation matrix, ``theta`` in [0, pi].

    Stable near ``theta = 0`` (series of sinc) and near ``theta = pi`` (axis from the symmetric
    part of ``R``, sign from its antisymmetric part).

    Parameters
    ----------
    R : array_like, shape (3, 3)
        Rotation matrix (orthonormal, det +1; not checked).

    Returns
    -------
    ndarray, shape (3,)
        ``theta * u`` with ``|u| = 1`` and ``theta`` (rad) in [0, pi]; the rotation part of the
        PBVS feature ``[c*t_c, theta u]``.
    """
    R = np.asarray(R, dtype=float)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    w = unskew(R)  # = sin(theta) u
    s = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    theta = math.atan2(s, c)
    if c > -0.9:  # theta < ~2.69 rad: w / sinc(theta) is well conditioned
        return w / sinc(theta)
    # Near pi: u u^T = (R + R^T - 2 c I) / (2 (1 - c)); take the largest diagonal entry.
    B = (0.5 * (R + R.T) - c * np.eye(3)) / (1.0 - c)
    k = int(np.argmax(np.diag(B)))
    u = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
    if u @ w < 0.0:
        u = -u
    u /= np.linalg.norm(u)
    return theta * u


def thetau_to_rotation(tu) -> np.ndarray:
    """Rotation matrix of an angle-axis vector ``theta*u`` (Rodrigues' formula).

    Parameters
    ----------
    tu : array_like, shape (3,)
        Angle-axis vector ``theta * u`` (rad); inverse of :func:`thetau`.

    Returns
    -------
    ndarray, shape (3, 3)
        ``I + sin(theta)/theta [tu]x + (1 - cos(theta))/theta^2 [tu]x^2`` (its second-order
        series below ``theta = 1e-8``).
    """
    tu = np.asarray(tu, dtype=float)
    theta = math.sqrt(tu @ tu)
    K = skew(tu)
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return (np.eye(3) + (math.sin(theta) / theta) * K
            + ((1.0 - math.cos(theta)) / theta ** 2) * K @ K)


def twist_transform(aMb) -> np.ndarray:
    """Twist transform ``aVb`` (6x6) mapping a twist ``[v; w]`` expressed in b to frame a.

    ``aVb = [[aRb, [atb]x aRb], [0, aRb]]`` (ViSP's ``vpVelocityTwistMatrix``).

    Parameters
    ----------
    aMb : array_like, shape (4, 4)
        Pose of frame b in frame a, e.g. ``cMe`` to obtain ``cVe`` of ``J_s = L_s cVe eJe``.

    Returns
    -------
    ndarray, shape (6, 6)
        ``aVb``, with ``[v_a; w_a] = aVb @ [v_b; w_b]``.
    """
    aMb = np.asarray(aMb, dtype=float)
    R = aMb[:3, :3]
    V = np.zeros((6, 6))
    V[:3, :3] = R
    V[3:, 3:] = R
    V[:3, 3:] = skew(aMb[:3, 3]) @ R
    return V


# The scalar formulas below are plain Python on purpose: the reference path calls them on floats
# or NumPy arrays, and the compiled fast path (smcvs.sim._fast_kernels) compiles these same
# functions with Numba and calls them element by element. Both evaluate the same IEEE operations
# in the same order (no fast-math, no contraction), so they give the same floats.

def rate_step(h: float, nrm: float):
    """Step ``d = h / |q'|`` of the central difference along ``q'`` and its denominator ``2 d``.

    Parameters
    ----------
    h : float
        Length (rad) of the joint-space step.
    nrm : float
        ``|q'|`` (rad/s), > 0.

    Returns
    -------
    d : float
        The time-like step (s).
    den : float
        ``2 d``.
    """
    d = h / nrm
    return d, 2.0 * d


def rate_points(q, qd, d):
    """The two points ``q + d q'`` and ``q - d q'`` of the central difference.

    Parameters
    ----------
    q, qd : float or ndarray
        Joint positions (rad) and velocities (rad/s) (element-wise).
    d : float
        The step of :func:`rate_step` (s).

    Returns
    -------
    tuple
        ``(q + d q', q - d q')``.
    """
    return q + d * qd, q - d * qd


def jacobian_rate(jacobian, q, qd, h: float = 1e-6) -> np.ndarray:
    """``J' q'`` by a central difference of ``J`` along ``q'`` (eq. 4; used by eq. 46).

    ``(J(q + d q') - J(q - d q')) q' / (2 d)`` with ``d = h / |q'|``: a joint-space step of
    length ``h``, truncation error O(h^2). The one implementation of this difference, used by
    the kinematic PBVS task, the controller's belief under modelling errors and the multi-rate
    loop; the compiled fast path calls the same :func:`rate_step` and :func:`rate_points`.

    Parameters
    ----------
    jacobian : callable
        ``jacobian(q) -> ndarray (m, n)``: the Jacobian (e.g. ``J_s``) at joint positions
        ``q``, with everything else (target, feature) held fixed.
    q : array_like, shape (n,)
        Joint positions (rad).
    qd : array_like, shape (n,)
        Joint velocities ``q'`` (rad/s): the direction of the difference.
    h : float, optional
        Length (rad) of the joint-space step, default 1e-6.

    Returns
    -------
    ndarray, shape (m,)
        ``J' q'``; zeros (of the Jacobian's row count) when ``q' = 0``.

    Examples
    --------
    >>> import numpy as np
    >>> J = lambda q: np.array([[np.cos(q[0]), 0.0]])        # d/dt J = [[-sin(q0) q0', 0]]
    >>> bool(np.allclose(jacobian_rate(J, [0.3, 0.0], [2.0, 1.0]), [-np.sin(0.3) * 4.0]))
    True
    """
    qd = np.asarray(qd, dtype=float)
    q = np.asarray(q, dtype=float)
    nrm = float(np.linalg.norm(qd))
    if nrm == 0.0:
        return np.zeros(np.shape(jacobian(q))[0])
    d, den = rate_step(h, nrm)
    qp, qm = rate_points(q, qd, d)
    return (jacobian(qp) - jacobian(qm)) @ qd / den
