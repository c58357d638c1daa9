"""A virtual camera: the target rendered as seen from the arm's joints, at a camera's rate.

It plugs in where a real camera does (a :class:`~smcvs.vision.frames.FrameSource`), so the
vision chain (detection, pose, filter) and the servo can run without hardware against the RSI
emulator or a simulator. Frame ``k`` is captured at ``t_k = t0 + k / rate``: the joints are
read then (``joints(t_k)``, e.g. the emulator's measured positions), the camera pose is
``F_M_C = camera_pose(q)`` (e.g. :meth:`smcvs.vision.pbvs.PBVSTask.camera_pose`, that is
``F_M_E(q) inv(cMe)``), the target's ``F_M_O`` is given (fixed, or a function of time such as
``smcvs.sim.targets.EllipsoidalTarget.pose``), and the image of ``cMo = inv(F_M_C) F_M_O`` is
rendered by the twin's renderers: :func:`~smcvs.vision.markers.render_image` for the paper's
dots (exact discs; with a distorted camera, a dot texture through
:func:`~smcvs.vision.planar_render.render_planar`), ``render_planar`` for an ArUco marker. The
image model: Gaussian blur, additive grey-level noise, and for dots a positional jitter
(pixels).

Time. With ``clock=None`` (simulated time, the default) frames are produced on demand with
their nominal times: ``Frame.t = t_k`` and ``Frame.t_available = t_k + latency``. With a
``clock`` (``time.monotonic`` against the emulator, or a fake clock in tests) the camera waits
(``sleep``) until ``t_k`` to read the joints, renders, and waits until ``t_k + latency``
before returning the frame: a consumer that falls behind gets the next frame whose capture
time has not passed, and the frames it missed are counted in :attr:`VirtualCamera.frames_missed`
(a real camera's driver drops them the same way).

Faults, for the servo's hold checks. ``hidden`` intervals (s since frame 0's capture) render
the background only: the target has left the view (or is occluded), each frame of them is
rejected by the detection. ``frozen`` intervals deliver no frame at all (a camera or driver
that hangs): ``read`` skips the frames whose capture time falls inside (counted in
:attr:`VirtualCamera.frames_frozen`) and, with a clock, blocks until the first one after.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from .._validate import as_transform, nonnegative, positive
from ..errors import ParameterError
from ..spatial import inv
from .aruco import ArucoTarget
from .calibration import Board, board_texture
from .camera import CameraParameters
from .frames import Frame, FrameSource
from .markers import MarkerTarget, render_image
from .planar_render import render_planar

__all__ = ["VirtualCamera", "CAMERA_RATES"]

#: Typical camera rates (Hz).
CAMERA_RATES = (30.0, 60.0)


def _dots_texture(target: MarkerTarget, texels_per_radius: int = 16):
    """The four dots as a printed texture (for cameras with distortion)."""
    r = target.dot_radius
    texel = r / texels_per_radius
    half = target.side / 2 + 2 * r
    n = int(math.ceil(2 * half / texel))
    tex = np.full((n, n), 220, np.uint8)
    shift = 4
    for x, y, _ in target.points:
        c = ((x + half) / texel - 0.5, (y + half) / texel - 0.5)
        cv2.circle(tex, (int(round(c[0] * (1 << shift))), int(round(c[1] * (1 << shift)))),
                   int(round(r / texel * (1 << shift))), 30, -1, cv2.LINE_AA, shift)
    return tex, texel, (-half, -half)


class VirtualCamera(FrameSource):
    """Frames rendered from ``q(t)`` at ``rate`` with noise, blur and latency.

    Parameters
    ----------
    camera : CameraParameters
        Intrinsics, resolution and distortion of the simulated camera.
    target : MarkerTarget, ArucoTarget or Board
        What is rendered (a calibration board: for the hand-eye capture).
    joints : callable
        ``joints(t) -> q`` (6,), the arm's joint positions at capture time ``t`` (s).
    camera_pose : callable
        ``camera_pose(q) -> F_M_C`` (4x4).
    target_pose : array_like (4, 4) or callable
        ``F_M_O``, fixed or ``target_pose(t)``.
    rate : float, optional
        Frames per second (default 30).
    latency : float, optional
        Capture-to-delivery delay (s), >= 0 (default 0).
    noise_sigma, blur_sigma : float, optional
        Grey-level noise and blur (pixels) of the images (default 2 and 1).
    jitter_sigma : float, optional
        Dots only: random displacement of each dot's image (pixels), default 0.
    seed : int, optional
        Seed of the image noise (default 0: runs are repeatable).
    t0 : float, optional
        Capture time of frame 0 (s); default 0 (or the clock's first reading).
    n_frames : int, optional
        Stop after this many frames (default: never; close it).
    hidden, frozen : sequence of (float, float), optional
        Intervals ``[start, end)`` (s since frame 0's capture time) during which the target is
        out of view (background-only images) or the camera delivers no frame (see the module
        notes). Default none.
    clock, sleep : callable, optional
        Real-time mode (see the module notes): ``clock() -> s`` and ``sleep(s)`` (default
        ``time.sleep`` when a clock is given).

    Attributes
    ----------
    last_q, last_cMo : ndarray
        Joints and true target pose of the last frame (for tests and logs).
    frames_missed : int
        Real-time mode: frames whose capture time passed while the consumer was busy.
    frames_frozen, frames_hidden : int
        Frames not delivered in a ``frozen`` interval; frames delivered without the target in
        a ``hidden`` one.
    """

    def __init__(self, camera, target, joints, camera_pose, target_pose, *, rate: float = 30.0,
                 latency: float = 0.0, noise_sigma: float = 2.0, blur_sigma: float = 1.0,
                 jitter_sigma: float = 0.0, seed: int = 0, t0: float | None = None,
                 n_frames: int | None = None, clock=None, sleep=None, hidden=(), frozen=()):
        super().__init__()
        if not isinstance(camera, CameraParameters):
            raise ParameterError("camera", camera, "must be a CameraParameters")
        if not isinstance(target, (MarkerTarget, ArucoTarget, Board)):
            raise ParameterError("target", target,
                                 "must be a MarkerTarget, an ArucoTarget or a Board")
        for name, f in (("joints", joints), ("camera_pose", camera_pose)):
            if not callable(f):
                raise ParameterError(name, f, "must be callable")
        if not callable(target_pose):
            fixed = as_transform("target_pose", target_pose)
            target_pose = lambda t: fixed  # noqa: E731
        self.camera, self.target = camera, target
        self.joints, self.camera_pose, self.target_pose = joints, camera_pose, target_pose
        self.rate = positive("rate", rate)
        self.latency = nonnegative("latency", latency)
        self.noise_sigma = nonnegative("noise_sigma", noise_sigma)
        self.blur_sigma = nonnegative("blur_sigma", blur_sigma)
        self.jitter_sigma = nonnegative("jitter_sigma", jitter_sigma)
        if n_frames is not None and (isinstance(n_frames, bool) or not isinstance(
                n_frames, (int, np.integer)) or n_frames < 0):
            raise ParameterError("n_frames", n_frames, "must be an integer >= 0")
        self.n_frames = n_frames
        self.clock = clock
        self.sleep = (time.sleep if sleep is None else sleep) if clock is not None else None
        self.t0 = None if t0 is None else float(t0)
        self.rng = np.random.default_rng(seed)
        self.name = f"virtual camera {self.rate:g} Hz"
        self.frames_missed = 0
        self.frames_frozen = self.frames_hidden = 0
        self.hidden = _intervals("hidden", hidden)
        self.frozen = _intervals("frozen", frozen)
        self._k = 0
        self.last_q = self.last_cMo = None
        if isinstance(target, ArucoTarget):
            self._texture = target.texture()
        elif isinstance(target, Board):
            self._texture = board_texture(target)
        elif camera.has_distortion:
            self._texture = _dots_texture(target)
        else:
            self._texture = None
        if self._texture is not None and self.jitter_sigma > 0:
            raise ParameterError("jitter_sigma", jitter_sigma,
                                 "applies to the dots of a distortion-free camera only")

    def _wait(self, t: float) -> None:
        now = self.clock()
        if t > now:
            self.sleep(t - now)

    def _read(self) -> Frame | None:
        if self.n_frames is not None and self.frames_read >= self.n_frames:
            return None
        if self.t0 is None:
            self.t0 = float(self.clock()) if self.clock is not None else 0.0
        k = self._k
        t = self.t0 + k / self.rate
        if self.clock is not None:
            now = float(self.clock())
            if now > t:  # frames captured while nobody read: gone, as with a real driver
                late = int(math.ceil((now - t) * self.rate - 1e-9))
                if late > 0:
                    self.frames_missed += late
                    k += late
                    t = self.t0 + k / self.rate
        for a, b in self.frozen:  # no frame captured in [t0 + a, t0 + b)
            if self.t0 + a <= t < self.t0 + b:
                k2 = int(math.ceil(b * self.rate - 1e-9))
                self.frames_frozen += max(0, k2 - k)
                k = max(k, k2)
                t = self.t0 + k / self.rate
        if self.clock is not None:
            self._wait(t)
        q = np.asarray(self.joints(t), dtype=float)
        cMo = inv(as_transform("camera_pose(q)", self.camera_pose(q))) @ as_transform(
            "target_pose(t)", self.target_pose(t))
        if any(self.t0 + a <= t < self.t0 + b for a, b in self.hidden):
            self.frames_hidden += 1
            image = self.background()
        else:
            image = self.render(cMo)
        t_avail = t + self.latency
        if self.clock is not None:
            self._wait(t_avail)
        self._k = k + 1
        self.last_q, self.last_cMo = q, cMo
        return Frame(image, t, self.frames_read, t_avail)

    def background(self) -> np.ndarray:
        """An image without the target (the scene's background, blur-free, with the noise).

        Returns
        -------
        ndarray (H, W) uint8
        """
        bg = 220.0 if isinstance(self.target, MarkerTarget) else 255.0
        h, w = self.camera.height, self.camera.width
        img = np.full((h, w), bg) + self.noise_sigma * self.rng.standard_normal((h, w))
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def render(self, cMo) -> np.ndarray:
        """The image of the target at pose ``cMo`` with this camera's image model.

        Parameters
        ----------
        cMo : ndarray (4, 4)
            Pose of the target in the camera frame.

        Returns
        -------
        ndarray (H, W) uint8
        """
        if self._texture is None:
            return render_image(self.camera, cMo, self.target, blur_sigma=self.blur_sigma,
                                noise_sigma=self.noise_sigma, jitter_sigma=self.jitter_sigma,
                                rng=self.rng)
        tex, texel, origin = self._texture
        bg = 220.0 if isinstance(self.target, MarkerTarget) else 255.0
        return render_planar(self.camera, cMo, tex, texel, origin, background=bg,
                             blur_sigma=self.blur_sigma, noise_sigma=self.noise_sigma,
                             rng=self.rng)


def _intervals(name: str, value) -> tuple:
    """``((start, end), ...)`` with finite 0 <= start < end (s)."""
    out = []
    try:
        pairs = [tuple(float(x) for x in ab) for ab in value]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a sequence of (start, end) pairs (s)") from None
    for ab in pairs:
        if len(ab) != 2 or not all(math.isfinite(x) for x in ab) or not 0.0 <= ab[0] < ab[1]:
            raise ParameterError(name, value, "needs pairs 0 <= start < end (s)")
        out.append(ab)
    return tuple(out)
