"""Camera tasks of the multi-rate loop: what the camera sees, the feature, and the controller's J_s.

The fixed-step loop (:mod:`smcvs.sim.loop`) gets exact task quantities from an oracle; the
multi-rate loop (:mod:`smcvs.sim.multirate`) instead *measures* the feature from the camera
(Sec. 2: image processing, coordinate transformation, pose estimation), so a task here provides

* ``cMo(q, t)`` -- the true pose of the object (marker) frame in the camera frame, from which
  the image is rendered;
* ``feature(cMo, uv, camera)`` -- the feature built from a pose estimate and the dot pixels;
* ``error(feature)`` -- ``e = s - s_ref`` (eq. 23);
* ``model(errors)`` -- the controller's ``J_s(q_reading, feature)`` (eq. 3) from its own
  kinematic model with the modelling errors of :mod:`smcvs.sim.model_errors` applied as in
  :class:`~smcvs.sim.model_errors.ModelBelief` (joint reading eq. 64, DH lengths eq. 63, camera
  mounting eq. 62, then the signed Jacobian error of Sec. 11.3);
* ``poses(q, t)`` -- ``cMo`` and the frame whose path is recorded (the camera for eye-in-hand,
  the marker frame for eye-to-hand) in one forward-kinematics pass, and ``desired_pose(t)``,
  that frame's goal;
* ``target_rate(cMo, t)`` -- the feed-forward ``de/dt`` of a known target motion.

Three tasks: :class:`EyeInHandPBVS` (eq. 58, the paper's experiments), :class:`EyeInHandIBVS`
(four image points, Sec. 6.1) and :class:`EyeToHandPBVS` (static camera, markers on the
flange, Sec. 2 / Fig. 1).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_transform
from ..errors import ParameterError
from ..spatial import inv
from ..vision.eye_to_hand import EyeToHand
from ..vision.ibvs import FeaturePoints
from ..vision.pbvs import FeaturePBVS, PBVSTask

__all__ = ["EyeInHandPBVS", "EyeInHandIBVS", "EyeToHandPBVS", "ScreenCircleTarget"]


class _CameraTask:
    """What every camera task shares: the true ``cMo`` from :meth:`poses`, the feed-forward of a
    known target motion and the controller's ``J_s`` under the modelling errors.

    A task provides ``poses(q, t)``, ``feature``, ``error``, ``m``, ``kind``, ``target`` (None
    for a still goal), ``errors_supported`` and ``_model_jacobian(errors)``: the
    controller's ``J_s(q_hat, feature)`` of its own kinematic model, before the Jacobian error.
    """

    target = None

    def cMo(self, q, t: float) -> np.ndarray:
        """True pose of the object (marker) frame O in the camera frame C at ``(q, t)``.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).
        t : float
            Time (s) at which the target pose is taken.

        Returns
        -------
        ndarray, shape (4, 4)
            ``cMo``, from which the image is rendered (the first pose of :meth:`poses`).
        """
        return self.poses(q, t)[0]

    def target_rate(self, cMo, t: float, h: float = 1e-3) -> np.ndarray:
        """Feed-forward ``de/dt`` of the displayed target's known motion at the measured pose.

        The object's displacement ``inv(F_M_O(t)) F_M_O(t +- h)`` (known to whoever displays
        it) is applied to the measured ``cMo``; central difference of the error in time.

        Parameters
        ----------
        cMo : ndarray, shape (4, 4)
            Measured (estimated) pose of the object frame O in the camera frame C.
        t : float
            Time (s) of the measurement.
        h : float, optional
            Half-width (s) of the central difference in time, default 1e-3.

        Returns
        -------
        ndarray, shape (m,)
            ``de/dt`` (the term of eq. 2 due to the target motion); zeros for a still target
            (or a still goal, as in the eye-to-hand task).
        """
        if self.target is None or not self.target.moving:
            return np.zeros(self.m)
        fMo = self.target.pose(t)
        iM = inv(fMo)
        ep = self.error(self.feature(cMo @ iM @ self.target.pose(t + h)))
        em = self.error(self.feature(cMo @ iM @ self.target.pose(t - h)))
        return (ep - em) / (2.0 * h)

    def model(self, errors):
        """The controller's ``J_s(q_reading, feature)``: its own kinematic model at the joint
        reading ``q_hat`` (eq. 64), then the Jacobian error of Sec. 11.3.

        Parameters
        ----------
        errors : ModelErrors
            Modelling errors of the controller's model; each active one must be in
            ``errors_supported`` (the low-level ones are accepted here and applied by the loop
            to the command).

        Returns
        -------
        callable
            ``jacobian(q, feature) -> ndarray (m, n)``: the controller's ``J_s`` at the true
            joint positions ``q`` (rad) and the latest measured ``feature``.

        Raises
        ------
        ParameterError
            If an active error is not modelled for this task (e.g. ``target-motion``).
        """
        for name in errors.active():
            if name not in self.errors_supported:
                raise ParameterError("error", name, f"is not modelled for the {self.kind} task "
                                     f"(supported: {', '.join(self.errors_supported)})")
        model_jacobian = self._model_jacobian(errors)

        def jacobian(q, feature):
            return errors.corrupt_jacobian(model_jacobian(errors.model_q(q), feature))
        return jacobian


class _PBVSFeature:
    """The PBVS feature of a task: ``s = [c*t_c, thetau]`` of ``C*_M_C = c*M_o inv(cMo)``
    (``c*M_o = desired_cMo``, the object as the desired camera sees it), ``s_ref = 0``."""

    m = 6

    def feature(self, cMo, uv=None, camera=None) -> FeaturePBVS:
        """The PBVS feature of eq. 58 from a pose of the object in the camera.

        Parameters
        ----------
        cMo : ndarray, shape (4, 4)
            Pose of the object frame O in the camera frame C (estimated, or true); not
            validated.
        uv : ndarray, shape (4, 2), optional
            Dot pixels; unused (PBVS needs only the pose), accepted for the common task
            interface.
        camera : CameraParameters, optional
            Unused, as ``uv``.

        Returns
        -------
        FeaturePBVS
            The feature of ``C*_M_C = c*M_o inv(cMo)``.
        """
        return FeaturePBVS(self.desired_cMo @ inv(cMo), check=False)

    def error(self, feature) -> np.ndarray:
        """Task error ``e = s - s_ref`` with ``s_ref = 0`` (eq. 23).

        Parameters
        ----------
        feature : FeaturePBVS
            The feature from :meth:`feature`.

        Returns
        -------
        ndarray, shape (6,)
            ``[c*t_c (m), thetau (rad)]``.
        """
        return feature.error()


class _EyeInHand(_CameraTask):
    """Shared part of the eye-in-hand tasks: a robot with a camera at ``cMe``, a target
    ``F_M_O(t)`` and the desired object pose ``C*_M_O`` in the desired camera frame."""

    errors_supported = ("jacobian", "joint", "dh", "camera-translation", "camera-rotation",
                        "low-level", "low-level-gain")

    def __init__(self, robot, cMe, target, csMo):
        self.robot = robot
        self.pbvs = PBVSTask(robot, cMe)
        self.target = target
        self.csMo = as_transform("csMo", csMo)
        self.oMcs = inv(self.csMo)
        self.desired_cMo = self.csMo  # the object as the desired camera sees it

    def camera_pose(self, q) -> np.ndarray:
        """``F_M_C(q)``.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the camera frame C in the base/world frame F.
        """
        return self.pbvs.camera_pose(q)

    def moving_pose(self, q) -> np.ndarray:
        """The frame whose path is recorded: the camera.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            ``F_M_C(q)``.
        """
        return self.camera_pose(q)

    def desired_pose(self, t: float) -> np.ndarray:
        """``F_M_C*(t) = F_M_O(t) inv(C*_M_O)``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (4, 4)
            Desired camera pose in F at ``t`` (it moves with the target).
        """
        return self.target.pose(t) @ self.oMcs

    def poses(self, q, t: float):
        """``(cMo, F_M_C)``: the true object pose in the camera and the recorded frame, with one
        forward-kinematics pass.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).
        t : float
            Time (s) at which the target pose is taken.

        Returns
        -------
        cMo : ndarray, shape (4, 4)
            True pose of the object frame O in the camera frame C.
        fMc : ndarray, shape (4, 4)
            Camera pose in F (the recorded frame).
        """
        fMc = self.camera_pose(q)
        return inv(fMc) @ self.target.pose(t), fMc

    def _model_jacobian(self, errors):
        """``J_s = L_s cVe_hat eJe_hat(q_hat)`` (eq. 3) of the controller's model: the DH lengths
        of eq. 63 and the camera mounting of eq. 62; ``L_s`` is the measured feature's."""
        task = PBVSTask(errors.model_robot(self.robot), errors.model_cMe(self.pbvs.cMe))
        return lambda q_hat, feature: task.jacobian(q_hat, feature=feature)


class EyeInHandPBVS(_PBVSFeature, _EyeInHand):
    """The paper's PBVS task (eq. 58): ``s = [c*t_c, thetau(c*R_c)]`` from ``C*_M_C``.

    The feature is formed from the estimated ``cMo`` as ``C*_M_C = C*_M_O inv(cMo)``;
    ``s_ref = 0``.

    Parameters
    ----------
    robot : DHRobot
        The true arm (``fkine``, ``jacobe``); the controller's model is derived from it by
        :meth:`model`.
    cMe : ndarray (4, 4)
        Camera mounting: pose of the end effector in the camera frame (Sec. 11.1 iv).
    target : object
        ``pose(t) -> F_M_O`` and ``moving``.
    csMo : ndarray (4, 4)
        Desired pose of the object in the desired camera frame.

    Notes
    -----
    The controller's ``J_s = L_s cVe_hat eJe_hat(q_hat)`` (:meth:`model`, eq. 3) takes the joint
    reading ``q_hat`` of eq. 64, the DH lengths of eq. 63 and the camera mounting of eq. 62,
    then the Jacobian error of Sec. 11.3; ``L_s`` is the measured feature's.
    """

    kind = "pbvs-eye-in-hand"


class EyeInHandIBVS(_EyeInHand):
    """IBVS with the four dots as image points (Sec. 6.1; Chaumette & Hutchinson 2006).

    ``s = [x_1, y_1, ..., x_4, y_4]`` in normalized coordinates from the measured pixels;
    ``s_ref`` is the projection of the dots at the desired pose ``C*_M_O``. ``L_s`` uses the
    current depths ``Z_i`` of the pose estimate.

    Parameters
    ----------
    robot, cMe, target, csMo
        As :class:`EyeInHandPBVS`.
    points : ndarray (4, 3)
        Dot centres in the object frame (m), in model order (e.g. ``MarkerTarget.points``).

    Notes
    -----
    The controller's ``J_s = L_s cVe eJe`` (:meth:`model`, eq. 3) uses the point interaction
    matrix of the measured feature (current depths of the pose estimate); ``cVe`` and ``eJe``
    come from the controller's model (eqs. 62-64). No Jacobian error: ``jacobian`` is not in
    ``errors_supported`` for IBVS.
    """

    kind = "ibvs-eye-in-hand"
    errors_supported = ("joint", "dh", "camera-translation", "camera-rotation", "low-level",
                        "low-level-gain")

    def __init__(self, robot, cMe, target, csMo, points):
        super().__init__(robot, cMe, target, csMo)
        self.points = np.asarray(points, dtype=float)
        self.m = 2 * self.points.shape[0]
        self.s_ref = FeaturePoints.from_pose(self.points, self.csMo).s

    def feature(self, cMo, uv=None, camera=None) -> FeaturePoints:
        """The point feature: normalized coordinates of the dots, depths from ``cMo``.

        Parameters
        ----------
        cMo : ndarray, shape (4, 4)
            Pose of the object frame O in the camera frame C (the pose estimate); it gives the
            depths ``Z_i`` of the dots and, without ``uv``, their coordinates too.
        uv : ndarray, shape (N, 2), optional
            Measured dot pixels, in the order of ``points``; None: the exact projections at
            ``cMo``.
        camera : CameraParameters, optional
            Intrinsics that convert ``uv`` to normalized coordinates; required with ``uv``.

        Returns
        -------
        FeaturePoints
            ``s = [x_1, y_1, ..., x_N, y_N]`` with the depths of ``cMo``.

        Raises
        ------
        ParameterError
            If a dot is at or behind the camera plane at ``cMo``, or ``uv`` comes without
            ``camera``.
        """
        cP = self.points @ cMo[:3, :3].T + cMo[:3, 3]
        if np.any(cP[:, 2] <= 0.0):
            raise ParameterError("cMo", cMo, "a dot is behind the camera")
        if uv is not None and camera is None:
            raise ParameterError("camera", camera, "is required with uv (pixels need intrinsics)")
        if uv is None:
            return FeaturePoints(cP[:, 0] / cP[:, 2], cP[:, 1] / cP[:, 2], cP[:, 2])
        return FeaturePoints.from_pixels(uv, camera, cP[:, 2])

    def error(self, feature) -> np.ndarray:
        """Task error ``e = s - s_ref`` (eq. 23), ``s_ref`` the dots at the desired pose.

        Parameters
        ----------
        feature : FeaturePoints
            The feature from :meth:`feature`.

        Returns
        -------
        ndarray, shape (m,)
            Error of the normalized coordinates, stacked ``[x_1, y_1, ..., x_N, y_N]``
            (``m = 2N``: 8 for the four dots).
        """
        return feature.error(self.s_ref)


class EyeToHandPBVS(_PBVSFeature, _CameraTask):
    """A static camera watching markers carried by the flange, PBVS feature (Sec. 2, Fig. 1).

    ``s = [c*t_c, thetau]`` from ``C*_M_C = c*M_o inv(cMo)`` where ``c*M_o`` is the desired
    marker pose in the static camera (the object frame plays the fixed frame; see
    :mod:`smcvs.vision.eye_to_hand`), ``s_ref = 0``, and ``J_s = -L_s cV_F J_O(q)``.

    Parameters
    ----------
    robot : DHRobot
        The true arm (``fkine``, ``jacob0``); the controller's model is derived from it by
        :meth:`model`.
    fMc : ndarray (4, 4)
        Pose of the static camera in F.
    eMo : ndarray (4, 4)
        Pose of the marker frame on the flange.
    cdMo : ndarray (4, 4)
        Desired pose of the markers in the camera.

    Notes
    -----
    The controller's ``J_s = -L_s cV_F J_O(q_hat)`` (:meth:`model`) takes ``J_O`` from its DH
    lengths (eq. 63) at the joint reading ``q_hat`` (eq. 64), then the Jacobian error of
    Sec. 11.3; the camera pose ``F_M_C`` and the marker mounting ``eMo`` are known exactly (no
    camera-mounting errors in this configuration).
    """

    kind = "pbvs-eye-to-hand"
    errors_supported = ("jacobian", "joint", "dh", "low-level", "low-level-gain")

    def __init__(self, robot, fMc, eMo, cdMo):
        self.robot = robot
        self.eth = EyeToHand(robot, fMc, eMo)
        self.cdMo = as_transform("cdMo", cdMo)
        self.desired_cMo = self.cdMo

    def camera_pose(self, q) -> np.ndarray:
        """Pose ``F_M_C`` of the static camera, whatever the configuration.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions (rad); unused (the camera does not move with the arm).

        Returns
        -------
        ndarray, shape (4, 4)
            The camera pose in F given at construction.
        """
        return self.eth.fMc

    def moving_pose(self, q) -> np.ndarray:
        """The frame whose path is recorded: the marker frame ``F_M_O(q)``.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the marker frame O in F.
        """
        return self.eth.fMo(q)

    def desired_pose(self, t: float) -> np.ndarray:
        """Desired marker pose in F, ``F_M_C c*M_o``.

        Parameters
        ----------
        t : float
            Time (s); unused (the goal is still).

        Returns
        -------
        ndarray, shape (4, 4)
            Desired pose of the marker frame O in F.
        """
        return self.eth.fMc @ self.cdMo

    def poses(self, q, t: float):
        """``(cMo, F_M_O)`` with one forward-kinematics pass.

        Parameters
        ----------
        q : array_like, shape (n,)
            True joint positions (rad).
        t : float
            Time (s); unused.

        Returns
        -------
        cMo : ndarray, shape (4, 4)
            True pose of the marker frame O in the camera frame C.
        fMo : ndarray, shape (4, 4)
            Pose of O in F (the recorded frame).
        """
        fMo = self.eth.fMo(q)
        return self.eth.cMf @ fMo, fMo

    def _model_jacobian(self, errors):
        """``J_s = -L_s cV_F J_O(q_hat)`` (eq. 3 for a static camera) of the controller's model:
        ``J_O`` from its DH lengths (eq. 63); ``F_M_C`` and ``eMo`` are taken as known exactly."""
        eth = EyeToHand(errors.model_robot(self.robot), self.eth.fMc, self.eth.eMo)
        return lambda q_hat, feature: eth.jacobian(feature, q_hat)


class ScreenCircleTarget:
    """The target of the tracking experiment (Sec. 11.1 ix): markers displayed on a screen,
    moving on a circle in the screen plane with a trapezoidal angular-velocity profile.

    ``F_M_O(t) = F_M_O(0) Trans(r (cos th - 1), r sin th, 0)``: the object frame translates in
    its own x-y plane (the screen), starting at ``F_M_O(0)``; the circle's centre is at
    ``-r x_O(0)``. ``th(t)`` starts at rest, accelerates at ``accel`` to ``speed``, cruises, and
    (when ``stop`` is given) decelerates at ``accel`` to rest at ``t = stop``.

    Parameters
    ----------
    fMo0 : ndarray (4, 4)
        Object pose at t = 0.
    radius : float
        Circle radius (m), 0.085 in the paper.
    speed : float
        Nominal angular velocity (rad/s), 0.1.
    accel : float
        Angular acceleration of the ramps (rad/s^2), 1.
    stop : float, optional
        End of the deceleration ramp (s); ``None``: cruise for ever.
    """

    moving = True

    def __init__(self, fMo0, radius: float = 0.085, speed: float = 0.1, accel: float = 1.0,
                 stop: float | None = None):
        from .._validate import positive
        self.fMo0 = as_transform("fMo0", fMo0)
        self.radius = positive("circle_radius", radius)
        self.speed = positive("circle_speed", speed)
        self.accel = positive("circle_accel", accel)
        self.t_ramp = self.speed / self.accel
        if stop is not None:
            stop = positive("circle_stop", stop)
            if stop < 2 * self.t_ramp:
                raise ParameterError("circle_stop", stop, f"must be >= two ramps "
                                     f"({2 * self.t_ramp:g} s)")
        self.stop = stop

    def angle(self, t: float) -> float:
        """``th(t)`` of the trapezoidal velocity profile (rad).

        Parameters
        ----------
        t : float
            Time (s); ``th = 0`` for ``t <= 0``, and ``th`` stays at its final value after
            ``stop``.

        Returns
        -------
        float
            Angle travelled on the circle since ``t = 0`` (rad).
        """
        a, w, ta = self.accel, self.speed, self.t_ramp
        if t <= 0.0:
            return 0.0
        if self.stop is not None and t >= self.stop - ta:
            t0 = self.stop - ta
            base = 0.5 * a * ta * ta + w * (t0 - ta)
            tau = min(t, self.stop) - t0
            return base + w * tau - 0.5 * a * tau * tau
        if t < ta:
            return 0.5 * a * t * t
        return 0.5 * a * ta * ta + w * (t - ta)

    def pose(self, t: float) -> np.ndarray:
        """``F_M_O(t) = F_M_O(0) Trans(r (cos th - 1), r sin th, 0)``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (4, 4)
            Pose of the object (marker) frame O in F; its orientation stays that of
            ``fMo0``.
        """
        th = self.angle(t)
        T = np.eye(4)
        T[0, 3] = self.radius * (np.cos(th) - 1.0)
        T[1, 3] = self.radius * np.sin(th)
        return self.fMo0 @ T

    def describe(self) -> dict:
        """The target's parameters, for the record of a run.

        Returns
        -------
        dict
            ``kind`` (``'screen-circle'``), ``section`` of the paper, ``radius`` (m),
            ``speed`` (rad/s), ``accel`` (rad/s^2) and ``stop`` (s or None).
        """
        return {"kind": "screen-circle", "section": "11.1 ix", "radius": self.radius,
                "speed": self.speed, "accel": self.accel, "stop": self.stop}

