"""Rigid-body dynamics of a DH chain (eq. 50) computed with Pinocchio.

The joint-space model of Sec. 7.4 is

    tau = M(q) qdd + H(q, qd) qd + F_v qd + F_s(qd) + G(q) + J(q)^T F_ee          (eq. 50)

with ``F_s = F_c * tanh(qd / coulomb_width)`` (a smoothed static/Coulomb friction) and ``F_ee``
the wrench **exerted by the end effector on the environment**. The paper writes ``J_s^T F_ee``;
physically the map is the transpose of the robot's geometric Jacobian of the tool frame, which
is what is used here: ``F_ee = [f; m]`` (N, N m) is expressed in the world frame F, with the
moment taken about the tool-frame origin, matching the rows ``[v; w]`` of
:meth:`smcvs.robot.dh.DHRobot.jacob0`. A load pushing *on* the robot with wrench ``w`` is
``F_ee = -w``.

The Pinocchio model reproduces the DH chain exactly: joint i is a revolute joint about
``z_{i-1}`` placed at ``A_1 ... A_{i-1}`` (the base ``F_M_0`` and the joint offsets are folded
into the placements, so Pinocchio's ``q`` is the DH ``q``), link i is attached to DH frame i,
and an operational frame ``"tool"`` sits at ``0M_n @ tool``. Gravity is a vector in the world
frame F (default ``[0, 0, -9.81]``: F is z-up, the KR6 R900 hangs from the ceiling).

Following Pinocchio's Model/Data split, a :class:`RobotDynamics` holds one immutable
``pinocchio.Model`` and one ``pinocchio.Data`` workspace reused by every call.

The KR6 R900's inertial parameters are **estimates** (none are public); they live in
``smcvs/data/kr6r900_inertia.toml`` and are loaded by
:func:`smcvs.robot.inertia.load_parameters` (:mod:`smcvs.robot.inertia`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validate import as_vector, positive
from ..errors import ParameterError
from .dh import DHRobot
# the inertial parameters stay importable from here (smcvs.robot.dynamics.load_parameters)
from .inertia import DEFAULT_PARAMETERS, DynamicParameters, RigidBody, load_parameters  # noqa: F401
from .kuka import KukaKR6R900

__all__ = ["RobotDynamics", "build_pinocchio_model", "GRAVITY"]

#: Default gravity in the world frame F (z-up), m/s^2.
GRAVITY = np.array([0.0, 0.0, -9.81])


def _se3(T: np.ndarray) -> pin.SE3:
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _dh_rest(robot: DHRobot, i: int) -> np.ndarray:
    """``Tz(d_i) Tx(a_i) Rx(alpha_i)``: DH frame i seen from the frame of joint i (after Rz)."""
    return robot.link_transform(i, -robot.offset[i])


def _rz(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def build_pinocchio_model(robot: DHRobot, params: DynamicParameters,
                          gravity=GRAVITY) -> tuple[pin.Model, int]:
    """A ``pinocchio.Model`` reproducing the DH chain ``robot`` with the inertias ``params``.

    Joint i (``RZ``) sits at ``base @ A_1 ... A_{i-1} @ Rz(offset_i)``, so its angle is ``q_i``;
    link i's inertia is moved from DH frame i into the joint frame by ``Tz Tx Rx``; the payload
    is merged into the last link through ``tool``. Frames ``"link1"`` .. ``"link<n>"`` are the DH
    frames 1..n and ``"tool"`` is ``0M_n @ tool``.

    Parameters
    ----------
    robot : DHRobot
        The kinematic chain: DH table, joint offsets, ``base``, ``tool``, and the joint and
        speed limits (copied into the model when set).
    params : DynamicParameters
        Link inertias (one per joint of ``robot``), armature and payload; the friction
        coefficients are not part of the model (see :class:`RobotDynamics`).
    gravity : array_like, shape (3,), optional
        Gravity in the world frame F (m/s^2); default :data:`GRAVITY`, ``[0, 0, -9.81]``.

    Returns
    -------
    model : pinocchio.Model
        The chain with revolute ``RZ`` joints ``"joint1"`` .. ``"joint<n>"``.
    tool_frame : int
        Index of the operational frame ``"tool"`` (``0M_n @ tool``).

    Raises
    ------
    smcvs.errors.ParameterError
        When ``robot`` is not a :class:`~smcvs.robot.dh.DHRobot`, ``params`` has another number
        of links, or ``gravity`` is not a finite 3-vector.
    """
    if not isinstance(robot, DHRobot):
        raise ParameterError("robot", robot, "must be a DHRobot")
    if params.n != robot.n:
        raise ParameterError("params", params.name, f"has {params.n} links, robot has {robot.n}")
    model = pin.Model()
    model.name = robot.name
    parent, placement = 0, robot.base
    for i in range(robot.n):
        jid = model.addJoint(parent, pin.JointModelRZ(), _se3(placement @ _rz(robot.offset[i])),
                             f"joint{i + 1}")
        rest = _dh_rest(robot, i)
        body = _se3(rest).act(params.links[i].to_pinocchio())
        if i == robot.n - 1 and params.payload.mass > 0:
            body = body + _se3(rest @ robot.tool).act(params.payload.to_pinocchio())
        model.appendBodyToJoint(jid, body, pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{i + 1}", jid, _se3(rest), pin.FrameType.BODY))
        parent, placement = jid, rest
    tool = model.addFrame(pin.Frame("tool", parent, _se3(placement @ robot.tool),
                                    pin.FrameType.OP_FRAME))
    model.armature = params.armature.copy()
    if robot.qlim is not None:
        model.lowerPositionLimit = robot.qlim[0].copy()
        model.upperPositionLimit = robot.qlim[1].copy()
    if robot.qd_max is not None:
        model.velocityLimit = robot.qd_max.copy()
    model.gravity = pin.Motion(as_vector("gravity", gravity, 3), np.zeros(3))
    return model, tool


class RobotDynamics:
    """Joint-space dynamics of eq. 50 on a Pinocchio model (immutable model, reused workspace).

    Parameters
    ----------
    model : pinocchio.Model
        Revolute chain with ``nq == nv == n`` (gravity, armature already set in the model).
    tool_frame : int or str
        Frame whose Jacobian maps ``F_ee`` (index or name in ``model``).
    viscous, coulomb : array_like, shape (n,)
        F_v (N m s/rad) and the static friction levels of F_s (N m).
    coulomb_width : float
        ``F_s = coulomb * tanh(qd / coulomb_width)`` (rad/s, > 0).

    Notes
    -----
    Build it with :meth:`from_dh` (the KR6 R900 with the packaged estimates by default) or
    :meth:`from_urdf`. Arrays returned are fresh; the Pinocchio workspace is reused.

    Examples
    --------
    >>> from smcvs.robot.dynamics import RobotDynamics
    >>> dyn = RobotDynamics.from_dh()
    >>> dyn.M([0, -1.57, 1.57, 0, 0, 0]).shape
    (6, 6)
    """

    def __init__(self, model: pin.Model, tool_frame=None, viscous=None, coulomb=None,
                 coulomb_width: float = 0.01):
        if not isinstance(model, pin.Model):
            raise ParameterError("model", model, "must be a pinocchio.Model")
        if model.nq != model.nv:
            raise ParameterError("model", model.name, "must have nq == nv (revolute joints)")
        n = model.nv
        self._model = model
        self._data = model.createData()
        if tool_frame is None:
            tool_frame = model.nframes - 1
        if isinstance(tool_frame, str):
            if not model.existFrame(tool_frame):
                raise ParameterError("tool_frame", tool_frame, "is not a frame of the model")
            tool_frame = model.getFrameId(tool_frame)
        if not 0 <= int(tool_frame) < model.nframes:
            raise ParameterError("tool_frame", tool_frame, f"must be in [0, {model.nframes})")
        self._tool = int(tool_frame)
        self._fv = np.zeros(n) if viscous is None else as_vector("viscous", viscous, n)
        self._fc = np.zeros(n) if coulomb is None else as_vector("coulomb", coulomb, n)
        if np.any(self._fv < 0) or np.any(self._fc < 0):
            raise ParameterError("friction", (self._fv, self._fc), "must be >= 0")
        self._width = positive("coulomb_width", coulomb_width)

    # ---- construction ---------------------------------------------------------------------
    @classmethod
    def from_dh(cls, robot: DHRobot | None = None, params: DynamicParameters | None = None, *,
                gravity=GRAVITY, friction: bool = True) -> "RobotDynamics":
        """Dynamics of a DH chain (default: the KR6 R900 with the packaged estimates).

        Parameters
        ----------
        robot : DHRobot, optional
            The kinematic chain; default :func:`~smcvs.robot.kuka.KukaKR6R900`.
        params : DynamicParameters, optional
            Default :func:`load_parameters` (KR6 R900 estimates, 6 kg payload).
        gravity : array_like, shape (3,)
            Gravity in the world frame F (m/s^2); default :data:`GRAVITY`.
        friction : bool
            False drops F_v and F_s (default True: keep those of ``params``).

        Returns
        -------
        RobotDynamics
            The dynamics with the tool frame of ``robot`` carrying ``F_ee``.
        """
        robot = KukaKR6R900() if robot is None else robot
        params = load_parameters() if params is None else params
        if not friction:
            params = params.without_friction()
        model, tool = build_pinocchio_model(robot, params, gravity)
        return cls(model, tool, params.viscous, params.coulomb, params.coulomb_width)

    @classmethod
    def from_urdf(cls, path, tool_frame: str | None = None, *, viscous=None, coulomb=None,
                  coulomb_width: float = 0.01, gravity=GRAVITY) -> "RobotDynamics":
        """Dynamics from a URDF file (your own inertial data).

        The URDF's joint zero and axis signs define ``q``; they need not match the DH ``q`` of
        :func:`~smcvs.robot.kuka.KukaKR6R900`. Friction defaults to the URDF's
        ``<dynamics damping friction>``.

        Parameters
        ----------
        path : str or Path
            The URDF file.
        tool_frame : str, optional
            Name of the frame whose Jacobian maps ``F_ee``; default the model's last frame.
        viscous, coulomb : array_like, shape (n,), optional
            F_v (N m s/rad) and the static friction levels of F_s (N m); default the URDF's
            ``damping`` and ``friction``.
        coulomb_width : float
            Velocity scale (rad/s, > 0) of ``F_s = coulomb * tanh(qd / coulomb_width)``;
            default 0.01.
        gravity : array_like, shape (3,)
            Gravity in the world frame of the URDF (m/s^2); default :data:`GRAVITY`.

        Returns
        -------
        RobotDynamics
            The dynamics of the URDF's chain.

        Raises
        ------
        smcvs.errors.ParameterError
            When the file cannot be read as a URDF, or an argument is invalid.
        """
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError, OSError) as exc:
            raise ParameterError("path", path, f"not a readable URDF ({exc})") from None
        model.gravity = pin.Motion(as_vector("gravity", gravity, 3), np.zeros(3))
        viscous = np.array(model.damping) if viscous is None else viscous
        coulomb = np.array(model.friction) if coulomb is None else coulomb
        return cls(model, tool_frame, viscous, coulomb, coulomb_width)

    # ---- properties -----------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return self._model.nv

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (treat as read-only)."""
        return self._model

    @property
    def gravity_vector(self) -> np.ndarray:
        """Gravity in the world frame F (m/s^2)."""
        return np.array(self._model.gravity.linear)

    @property
    def tool_frame(self) -> int:
        """Index of the frame that carries ``F_ee``."""
        return self._tool

    @property
    def viscous(self) -> np.ndarray:
        """F_v diagonal (N m s/rad)."""
        return self._fv.copy()

    @property
    def coulomb(self) -> np.ndarray:
        """Static friction levels (N m)."""
        return self._fc.copy()

    @property
    def coulomb_width(self) -> float:
        """tanh smoothing velocity of F_s (rad/s)."""
        return self._width

    # ---- checks ---------------------------------------------------------------------------
    def _v(self, name, x):
        return as_vector(name, x, self._model.nv)

    def _wrench_torque(self, q, f_ee):
        if f_ee is None:
            return 0.0
        return self._jacobian(q).T @ as_vector("f_ee", f_ee, 6)

    # ---- unchecked kernels (package-internal: the plant's hot loop, no input checks) --------
    def _mass(self, q, out=None):
        M = pin.crba(self._model, self._data, q)
        out = np.empty_like(M) if out is None else out
        np.copyto(out, np.triu(M))          # Pinocchio may fill only the upper triangle
        out += np.triu(M, 1).T
        return out

    def _bias(self, q, qd):
        """``H qd + G`` (no friction)."""
        return pin.nonLinearEffects(self._model, self._data, q, qd)

    def _aba(self, q, qd, tau):
        """qdd = M^-1 (tau - H qd - G) (no friction, no wrench)."""
        return pin.aba(self._model, self._data, q, qd, tau)

    def _friction(self, qd):
        return self._fv * qd + self._fc * np.tanh(qd / self._width)

    def _friction_slope(self, qd):
        """Diagonal of d(friction)/d(qd)."""
        t = np.tanh(qd / self._width)
        return self._fv + (self._fc / self._width) * (1.0 - t * t)

    def _jacobian(self, q):
        return pin.computeFrameJacobian(self._model, self._data, q, self._tool,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)

    # ---- eq. 50 terms -----------------------------------------------------------------------
    def M(self, q, out=None) -> np.ndarray:
        """Inertia matrix M(q) of eq. 50 (n x n, symmetric, includes the armature).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        out : ndarray, shape (n, n), optional
            float64 array that receives the result without a new allocation.

        Returns
        -------
        ndarray, shape (n, n)
            ``M(q)`` (``out`` itself when given).
        """
        return self._mass(self._v("q", q), out)

    def gravity(self, q) -> np.ndarray:
        """Gravity torques G(q) of eq. 50.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (n,)
            ``G(q)`` (N m), the torques that hold the arm still against gravity.
        """
        return pin.computeGeneralizedGravity(self._model, self._data, self._v("q", q))

    def coriolis(self, q, qd) -> np.ndarray:
        """Centrifugal and Coriolis torques ``H(q, qd) qd`` of eq. 50.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (n,)
            ``H(q, qd) qd`` (N m).
        """
        q, qd = self._v("q", q), self._v("qd", qd)
        return self._bias(q, qd) - pin.computeGeneralizedGravity(self._model, self._data, q)

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """A matrix H(q, qd) with ``H qd`` = :meth:`coriolis` and ``Mdot - 2H`` skew-symmetric.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (n, n)
            Pinocchio's Coriolis matrix (N m s/rad).
        """
        return pin.computeCoriolisMatrix(self._model, self._data, self._v("q", q),
                                         self._v("qd", qd)).copy()

    def friction(self, qd) -> np.ndarray:
        """``F_v qd + F_s(qd)`` with ``F_s = F_c tanh(qd / coulomb_width)`` (eq. 50).

        Parameters
        ----------
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (n,)
            Friction torques of eq. 50 (N m), each of the sign of ``qd_i``.
        """
        return self._friction(self._v("qd", qd))

    def nle(self, q, qd) -> np.ndarray:
        """Non-linear effects ``H qd + F_v qd + F_s + G`` (eq. 50 without M qdd and F_ee).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (n,)
            The torques (N m), e.g. the ``n`` of
            :func:`smcvs.control.torque.computed_torque`.
        """
        q, qd = self._v("q", q), self._v("qd", qd)
        return self._bias(q, qd) + self._friction(qd)

    def Mdot(self, q, qd) -> np.ndarray:
        """Time derivative of M(q) along qd: ``Mdot = H + H^T`` (appears in eq. 54).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        ndarray, shape (n, n)
            ``dM/dt`` (kg m^2/s), with ``H`` of :meth:`coriolis_matrix`.
        """
        H = pin.computeCoriolisMatrix(self._model, self._data, self._v("q", q), self._v("qd", qd))
        return H + H.T

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6 x n, rows ``[v; w]``, world frame) of the tool frame.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (6, n)
            Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian: velocity of the tool-frame
            origin and angular velocity, in F (equals :meth:`smcvs.robot.dh.DHRobot.jacob0`
            for a model built by :meth:`from_dh`).
        """
        return self._jacobian(self._v("q", q)).copy()

    def fkine(self, q) -> np.ndarray:
        """Pose ``F_M_tool`` (4 x 4) from the Pinocchio model.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            Homogeneous transform of the tool frame in the world frame F.
        """
        pin.framesForwardKinematics(self._model, self._data, self._v("q", q))
        return self._data.oMf[self._tool].homogeneous.copy()

    def inverse_dynamics(self, q, qd, qdd, f_ee=None) -> np.ndarray:
        """Joint torques of eq. 50 for the motion (q, qd, qdd) and the wrench ``f_ee``.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (n,)
            Joint angles (rad), velocities (rad/s) and accelerations (rad/s^2).
        f_ee : array_like, shape (6,), optional
            Wrench ``[f; m]`` exerted by the tool on the environment (world frame, about the
            tool-frame origin).

        Returns
        -------
        ndarray, shape (n,)
            ``tau`` (N m), friction and the wrench term ``J^T F_ee`` included.
        """
        q, qd, qdd = self._v("q", q), self._v("qd", qd), self._v("qdd", qdd)
        tau = pin.rnea(self._model, self._data, q, qd, qdd) + self._friction(qd)
        return tau + self._wrench_torque(q, f_ee)

    def forward_dynamics(self, q, qd, tau, f_ee=None) -> np.ndarray:
        """Joint accelerations solving eq. 50 for qdd (articulated-body algorithm).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).
        tau : array_like, shape (n,)
            Applied joint torques (N m).
        f_ee : array_like, shape (6,), optional
            Wrench ``[f; m]`` exerted by the tool on the environment (world frame, about the
            tool-frame origin); none by default.

        Returns
        -------
        ndarray, shape (n,)
            ``qdd = M^-1 (tau - H qd - F_v qd - F_s - G - J^T F_ee)`` (rad/s^2).
        """
        q, qd, tau = self._v("q", q), self._v("qd", qd), self._v("tau", tau)
        rhs = tau - self._friction(qd) - self._wrench_torque(q, f_ee)
        return pin.aba(self._model, self._data, q, qd, rhs).copy()

    # ---- energy -----------------------------------------------------------------------------
    def kinetic_energy(self, q, qd) -> float:
        """``qd^T M qd / 2`` (J), armature included.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        float
            Kinetic energy (J).
        """
        qd = self._v("qd", qd)
        return 0.5 * float(qd @ self._mass(self._v("q", q)) @ qd)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy ``-sum m_i g^T c_i`` (J, zero at the world origin).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).

        Returns
        -------
        float
            Potential energy (J), ``c_i`` the link centres of mass in F.
        """
        return float(pin.computePotentialEnergy(self._model, self._data, self._v("q", q)))

    def energy(self, q, qd) -> float:
        """Kinetic plus potential energy (J).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad).
        qd : array_like, shape (n,)
            Joint velocities (rad/s).

        Returns
        -------
        float
            :meth:`kinetic_energy` + :meth:`potential_energy` (J).
        """
        return self.kinetic_energy(q, qd) + self.potential_energy(q)
