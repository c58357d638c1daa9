"""Animation of a stored eye-in-hand run: the arm, its camera and the target, and the image.

:func:`animate` reads a run directory written by ``smcvs run`` or ``smcvs reproduce``
(``summary.json`` with its ``"parameters"``, and ``signals.npz``) and writes a GIF (Pillow) or
an MP4 (ffmpeg). Nothing is simulated again; each frame is drawn from the stored samples:

* the KR6 R900 as a stick model through its DH frames ``F_M_0 .. F_M_6`` (forward kinematics
  of the stored ``q``; from frame ``i-1`` the stick goes ``d_i`` along ``z_{i-1}``, then
  ``a_i`` along ``x_i``), with a small triad (x red, y green, z blue) at each frame;
* the camera frame ``F_M_C = F_M_E(q) eMc`` and its frustum (cut at the target's depth), the
  camera's path so far and the desired camera's path so far (the stored ``target`` signal);
* the target, the four markers of the run's marker model at
  ``F_M_O = F_M_C inv(C*_M_C) C*_M_O``: ``C*_M_C`` is the stored true PBVS error
  ``e = [c*t_c, thetau(c*R_c)]`` (eq. 58) and ``C*_M_O`` the run's parameter. The positioning
  task has ``C*_M_O = I`` (its object is the desired camera pose, docs/conventions.md sec. 4), which
  would put the markers in the camera's centre at the goal: its target is drawn
  :data:`AHEAD` = 0.5 m along the desired camera's optical axis instead (as in Sec. 10.1 iii),
  and the title says so;
* an inset of the image plane with the markers' pinhole projections along the run so far
  (:class:`smcvs.vision.camera.CameraParameters`) and their desired positions (crosses).

Drawable runs are eye-in-hand PBVS runs: the paper's positioning and tracking tasks (every
kinematic and torque controller, with or without modelling errors: the stored ``q``, camera
and ``e`` are the true ones), drawn with the simulation camera and the 0.1 m square of
Sec. 9.1 (i, iv); and the Sec. 11 twin's ``experiment-*`` runs, drawn with their own camera
and markers and their stored true error ``e_true``. Other runs (IBVS, eye-to-hand, lecture
results) are refused with a :class:`~smcvs.errors.ParameterError`.

Frames sample the stored samples evenly, first and last included. Defaults: 120 frames
(6 s at 20 fps, a whole number of GIF centiseconds per frame), 640x480 pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from PIL import Image

from .._validate import positive
from ..errors import ParameterError
from ..robot import KukaKR6R900
from ..spatial import inv, pose_to_matrix, thetau_to_rotation, transl
from ..vision.camera import CameraParameters
from ..vision.markers import MarkerTarget
from .animation_defaults import DEFAULT_DURATION, DEFAULT_FPS, DEFAULT_SIZE, FORMATS

__all__ = ["RunScene", "load_scene", "frame_indices", "frame_geometry", "animate",
           "DEFAULT_FPS", "DEFAULT_DURATION", "DEFAULT_SIZE", "FORMATS", "AHEAD"]

#: Upper bound of frames x width x height of a GIF (its frames are held in memory as
#: one byte per pixel until the file is written): 400 MB, e.g. 1300 frames of 640x480.
MAX_GIF_PIXELS = 4e8
#: Where the target is drawn when the run's ``C*_M_O`` does not put it in front of the desired
#: camera (the positioning task of Sec. 9.1, ``C*_M_O = I``): this far along C*'s optical axis (m),
#: as in the tracking task (Sec. 10.1 iii).
AHEAD = 0.5
_DPI = 100.0
_MARKER_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")
_AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


@dataclass(frozen=True)
class RunScene:
    """What an animation draws, read from one stored run (one row per stored sample).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    q : ndarray, shape (N, 6)
        Joint positions of the true arm (rad).
    camera_path : ndarray, shape (N, 3)
        Stored camera positions ``F_t_C`` (m).
    desired_path : ndarray, shape (N, 3)
        Stored desired camera positions ``F_t_C*`` (m).
    cMo : ndarray, shape (N, 4, 4)
        Target pose in the camera frame, ``inv(C*_M_C) C*_M_O``.
    uv : ndarray, shape (N, 4, 2)
        Pixel coordinates of the four markers (NaN where a marker is behind the camera).
    uv_desired : ndarray, shape (4, 2)
        The markers' pixels at the desired pose ``C*_M_O``.
    error_norm : ndarray, shape (N,)
        ``||e||`` of the stored true error.
    eMc : ndarray, shape (4, 4)
        Pose of the camera in the flange frame.
    robot : smcvs.robot.DHRobot
        The true arm (the KR6 R900 of Table I).
    camera : smcvs.vision.camera.CameraParameters
        Intrinsics used for the image-plane inset.
    markers : smcvs.vision.markers.MarkerTarget
        The marker model.
    label : str
        ``"scenario: controller"`` (plus the status of a run that stopped early).
    """

    t: np.ndarray
    q: np.ndarray
    camera_path: np.ndarray
    desired_path: np.ndarray
    cMo: np.ndarray
    uv: np.ndarray
    uv_desired: np.ndarray
    error_norm: np.ndarray
    eMc: np.ndarray
    robot: object
    camera: CameraParameters
    markers: MarkerTarget
    label: str


def _project(camera: CameraParameters, cP: np.ndarray) -> np.ndarray:
    """Pixels of points ``cP`` (..., 3) in the camera frame; NaN for points behind it."""
    uv = np.full(cP.shape[:-1] + (2,), np.nan)
    ahead = cP[..., 2] > 0
    if ahead.any():
        uv[ahead] = camera.normalized_to_pixel(cP[ahead][:, :2] / cP[ahead][:, 2:])
    return uv


def _hint(path: Path) -> str:
    found = [p.parent for pat in ("*/summary.json", "*/*/summary.json", "*/*/*/summary.json")
             for p in sorted(path.glob(pat))]
    return f"; runs below it: {', '.join(str(p) for p in found[:3])}" if found else ""


def load_scene(run_dir) -> RunScene:
    """Read a stored run and derive the poses and projections an animation draws.

    Parameters
    ----------
    run_dir : str or path
        A run directory with ``summary.json`` (its ``"parameters"``) and ``signals.npz``.

    Returns
    -------
    RunScene
        The stored signals with the target poses and the markers' pixels.

    Raises
    ------
    ParameterError
        If ``run_dir`` holds no stored run, or a run that cannot be drawn (not an eye-in-hand
        PBVS run, signals missing, a camera signal that the arm's kinematics do not explain).
    """
    path = Path(run_dir)
    if not path.is_dir():
        raise ParameterError("run_dir", str(run_dir), "is not a directory")
    if not (path / "summary.json").is_file() or not (path / "signals.npz").is_file():
        raise ParameterError("run_dir", str(run_dir), "holds no stored run (summary.json and "
                             "signals.npz of smcvs run / reproduce)" + _hint(path))
    from ..runfiles import load_run  # reads and checks files; simulates nothing

    summary, sig = load_run(path)
    try:
        return _scene(summary, sig, run_dir)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        # a summary.json or signals.npz of the right files but not of the right shape
        raise ParameterError("run_dir", str(run_dir), "holds a run that cannot be drawn: "
                             f"{type(exc).__name__}: {exc}") from None


def _scene(summary: dict, sig: dict, run_dir) -> RunScene:
    params = summary.get("parameters")
    sc = params.get("scenario") if isinstance(params, dict) else None
    if not isinstance(sc, dict) or "csMo" not in sc or "cMe" not in sc:
        raise ParameterError("parameters.scenario", sc, "has no camera mounting cMe and "
                             "target pose csMo: not an eye-in-hand visual-servoing run")
    task = sc.get("task", "pbvs-eye-in-hand")
    if task != "pbvs-eye-in-hand":
        raise ParameterError("parameters.scenario.task", task, "cannot be drawn: smcvs animate "
                             "draws eye-in-hand PBVS runs (positioning, tracking, experiment-*)")
    twin = "task" in sc  # the Sec. 11 twin stores the controller's (measured) e and e_true
    e_key = "e_true" if twin else "e"
    missing = [k for k in ("t", "q", "camera", "target", e_key) if k not in sig]
    if missing:
        raise ParameterError("signals.npz", sorted(sig), f"lacks {missing}")
    if len(sig["t"]) == 0:
        raise ParameterError("run_dir", str(run_dir), "has no stored samples")
    n = len(sig["t"])
    for key, width in (("q", 6), ("camera", 6), ("target", 3), (e_key, 6)):
        a = sig[key]
        if a.dtype.kind not in "iuf" or a.ndim != 2 or a.shape[0] != n or a.shape[1] < width \
                or not np.all(np.isfinite(a)):
            raise ParameterError(f"signals.npz {key}", f"shape {a.shape}, dtype {a.dtype}",
                                 f"must be {n} finite rows of {width} numbers (one a sample)")
    if sig["t"].dtype.kind not in "iuf" or sig["t"].ndim != 1:
        raise ParameterError("signals.npz t", f"shape {sig['t'].shape}", "must be a 1-D time "
                             "vector")
    if twin:
        camera = CameraParameters(*sc["camera"][:4], int(sc["camera"][4]), int(sc["camera"][5]))
        if sc.get("image_scale", 1.0) != 1.0:
            camera = camera.scaled(sc["image_scale"])
        markers = MarkerTarget(sc["marker_side"], sc.get("dot_radius"))
    else:  # Sec. 9.1 i and iv
        camera, markers = CameraParameters.paper_simulation(), MarkerTarget.paper_simulation()
    robot = KukaKR6R900()
    eMc = inv(pose_to_matrix(sc["cMe"]))
    q, e = sig["q"], sig[e_key]
    for k in np.unique(np.linspace(0, len(q) - 1, 50).round().astype(int)):
        gap = np.linalg.norm((robot.fkine(q[k]) @ eMc)[:3, 3] - sig["camera"][k, :3])
        if not gap < 1e-6:
            raise ParameterError("signals.camera", sig["camera"][k, :3].tolist(),
                                 f"is {gap:.3g} m from the KR6 R900's camera at the stored q "
                                 f"(t = {sig['t'][k]:.3f} s): not a run of this arm and camera")
    csMo = pose_to_matrix(sc["csMo"])
    label = f"{summary.get('scenario', '?')}: {summary.get('controller', '?')}"
    if csMo[2, 3] <= 0:  # the positioning task's object is the desired camera itself
        csMo = transl(0.0, 0.0, AHEAD) @ csMo
        label += f", target drawn {AHEAD:g} m ahead of C*"
    cMo = np.empty((len(q), 4, 4))
    for k, ek in enumerate(e):  # C_M_O = inv(C*_M_C) C*_M_O
        csMc = np.eye(4)
        csMc[:3, :3], csMc[:3, 3] = thetau_to_rotation(ek[3:]), ek[:3]
        cMo[k] = inv(csMc) @ csMo
    pts = np.c_[markers.points, np.ones(4)]
    uv = _project(camera, np.einsum("nij,pj->npi", cMo[:, :3], pts))
    if summary.get("status", "ok") != "ok":
        label += f" ({summary['status']})"
    return RunScene(sig["t"], q, sig["camera"][:, :3], sig["target"], cMo, uv,
                    _project(camera, (csMo @ pts.T).T[:, :3]), np.linalg.norm(e, axis=1),
                    eMc, robot, camera, markers, label)


def frame_indices(n_samples: int, n_frames: int) -> np.ndarray:
    """Indices of the stored samples shown by each frame: evenly spread, first and last included.

    Parameters
    ----------
    n_samples : int
        Number of stored samples (>= 1).
    n_frames : int
        Number of frames (>= 1, at most ``n_samples``).

    Returns
    -------
    ndarray of int, shape (n_frames,)
        Strictly increasing sample indices (``[n_samples - 1]`` for a single frame).
    """
    if n_frames == 1:
        return np.array([n_samples - 1])
    return np.linspace(0, n_samples - 1, n_frames).round().astype(int)


def frame_geometry(scene: RunScene, k: int) -> dict:
    """The 3D geometry of sample ``k``, in the world frame F (m).

    Parameters
    ----------
    scene : RunScene
        What :func:`load_scene` returned.
    k : int
        Index of a stored sample.

    Returns
    -------
    dict
        ``frames`` (7, 4, 4): DH frames ``F_M_0 .. F_M_6``; ``stick`` (13, 3): the stick
        polyline (each frame origin and the point ``d_i`` along ``z_{i-1}`` between them);
        ``fMc`` (4, 4): the camera; ``frustum`` (8, 2, 3): its edges; ``fMo`` (4, 4): the
        target; ``markers`` (4, 3): the marker centres; ``uv`` (4, 2): their pixels.
    """
    robot = scene.robot
    T = robot.fkine_all(scene.q[k])
    stick = [T[0, :3, 3]]
    for i in range(robot.n):
        stick += [T[i, :3, 3] + robot.d[i] * T[i, :3, 2], T[i + 1, :3, 3]]
    fMc = T[-1] @ robot.tool @ scene.eMc
    fMo = fMc @ scene.cMo[k]
    depth = scene.cMo[k, 2, 3] if scene.cMo[k, 2, 3] > 0 else 0.2
    w, h = scene.camera.width - 0.5, scene.camera.height - 0.5
    corners = scene.camera.back_project([[-0.5, -0.5], [w, -0.5], [w, h], [-0.5, h]], depth)
    corners = corners @ fMc[:3, :3].T + fMc[:3, 3]
    apex = fMc[:3, 3]
    frustum = [(apex, c) for c in corners] + [(corners[i], corners[(i + 1) % 4])
                                              for i in range(4)]
    return {"frames": T, "stick": np.array(stick), "fMc": fMc, "frustum": np.array(frustum),
            "fMo": fMo, "markers": scene.markers.points @ fMo[:3, :3].T + fMo[:3, 3],
            "uv": scene.uv[k]}


def _triads(frames, length: float) -> tuple[np.ndarray, list]:
    segs = [(T[:3, 3], T[:3, 3] + length * T[:3, j]) for T in frames for j in range(3)]
    return np.array(segs), list(_AXIS_COLORS) * len(frames)


class _GifWriter(animation.AbstractMovieWriter):
    """Pillow GIF writer holding each frame as a 128-colour palette image (one byte a pixel).

    Parameters
    ----------
    fps : float
        Frames per second (the GIF stores whole centiseconds per frame).
    """

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi=dpi)
        self._images = []

    def grab_frame(self, **savefig_kwargs):
        self.fig.canvas.draw()  # at the figure's dpi, which _figure sets to _DPI
        rgba = np.asarray(self.fig.canvas.buffer_rgba())
        img = Image.fromarray(rgba[..., :3].copy())
        self._images.append(img.quantize(128, method=Image.Quantize.FASTOCTREE,
                                          dither=Image.Dither.NONE))

    def finish(self):
        if not self._images:  # interrupted before the first frame
            return
        self._images[0].save(self.outfile, save_all=True, append_images=self._images[1:],
                             duration=round(1000.0 / self.fps), loop=0)


def _format(fmt, out):
    suffix = Path(out).suffix.lower().lstrip(".") if out is not None else ""
    if fmt is None:
        fmt = suffix if suffix in FORMATS else "gif"
        if out is not None and suffix not in FORMATS:
            raise ParameterError("out", str(out), "must end in .gif or .mp4 (or give the format)")
    if fmt not in FORMATS:
        raise ParameterError("format", fmt, f"must be one of {list(FORMATS)}")
    if out is not None and suffix != fmt:
        raise ParameterError("out", str(out), f"does not end in .{fmt} (format {fmt})")
    if fmt == "mp4" and not animation.FFMpegWriter.isAvailable():
        raise ParameterError("format", fmt, "needs ffmpeg, which is not on this machine's PATH; "
                             "install ffmpeg or use the gif format")
    return fmt


def _size(size) -> tuple[int, int]:
    if isinstance(size, str):
        parts = size.lower().split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise ParameterError("size", size, "must be WIDTHxHEIGHT in pixels, e.g. 640x480")
        size = tuple(int(p) for p in parts)
    try:
        w, h = size
    except (TypeError, ValueError):
        raise ParameterError("size", size, "must be (width, height) in pixels") from None
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 32 <= v <= 4096:
            raise ParameterError("size", size, "width and height must be integers in [32, 4096]")
    return int(w), int(h)


def _n_frames(frames, duration, fps) -> int:
    if frames is None:
        duration = positive("duration", duration)
        frames = round(duration * fps)
        if frames < 1:
            raise ParameterError("duration", duration, f"gives no frame at {fps:g} fps")
    elif isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
        raise ParameterError("frames", frames, "must be an integer >= 1")
    return int(frames)


def animate(run_dir, out=None, *, fps: float = DEFAULT_FPS, duration: float = DEFAULT_DURATION,
            frames: int | None = None, size=DEFAULT_SIZE, fmt: str | None = None,
            progress=None) -> dict:
    """Write a GIF or MP4 of a stored run (nothing is simulated).

    Parameters
    ----------
    run_dir : str or path
        A run directory (``summary.json`` + ``signals.npz``), e.g. ``DIR/runs/tracking/
        smc-acc-pinv`` of ``smcvs reproduce``.
    out : str or path, optional
        Output file; default ``run_dir/animation.gif`` (``.mp4`` for ``fmt='mp4'``).
    fps : float, optional
        Frames per second of the video, > 0 (GIF: at most 50, delays are whole centiseconds).
    duration : float, optional
        Length of the video (s); ``round(duration * fps)`` frames. Ignored when ``frames`` is
        given.
    frames : int, optional
        Number of frames, >= 1. More frames than stored samples are reduced to one per sample.
    size : (int, int) or str, optional
        Frame size ``(width, height)`` or ``"WIDTHxHEIGHT"`` in pixels, each in [32, 4096]
        (even for an MP4).
    fmt : {'gif', 'mp4'}, optional
        Default: from the suffix of ``out``, else ``'gif'``. MP4 needs ffmpeg on the PATH.
    progress : callable, optional
        Called as ``progress(i, n)`` after each of the ``n`` frames.

    Returns
    -------
    dict
        ``path``, ``format``, ``frames`` (written), ``fps``, ``width``, ``height``, ``bytes``
        and ``note`` (why fewer frames than asked, or "").

    Raises
    ------
    ParameterError
        A bad option, no ffmpeg for MP4, or a run directory that cannot be drawn (see
        :func:`load_scene`).
    """
    fps = positive("fps", fps)
    fmt = _format(fmt, out)
    if fmt == "gif" and fps > 50:
        raise ParameterError("fps", fps, "must be <= 50 for a GIF (delays of whole "
                             "centiseconds, at least 2)")
    width, height = _size(size)
    if fmt == "mp4" and (width % 2 or height % 2):
        raise ParameterError("size", size, "width and height must be even for an MP4 (h264)")
    n = _n_frames(frames, duration, fps)
    if fmt == "gif" and n * width * height > MAX_GIF_PIXELS:
        raise ParameterError("frames", n, f"x {width}x{height} pixels exceeds the GIF budget of "
                             f"{MAX_GIF_PIXELS:.0e} pixels; fewer frames or a smaller size")
    from .. import _io

    out = Path(run_dir) / f"animation.{fmt}" if out is None else Path(out)
    _io.check_out_file(out)  # before any drawing
    scene = load_scene(run_dir)
    note = ""
    if n > len(scene.t):
        note = f"{n} frames asked, {len(scene.t)} stored samples: one frame per sample"
        n = len(scene.t)
    idx = frame_indices(len(scene.t), n)
    fig, update = _figure(scene, idx, width, height)
    writer = _GifWriter(fps=fps) if fmt == "gif" else animation.FFMpegWriter(fps, "h264")

    def write(path):
        with writer.saving(fig, str(path), _DPI):
            for i, k in enumerate(idx):
                update(k)
                writer.grab_frame()
                if progress is not None:
                    progress(i + 1, n)

    if out.parent.absolute() == Path(run_dir).absolute():
        # into the run folder: added to its manifest (and removed when the run is replaced)
        with _io.folder_transaction(run_dir, "run", update=True, name="run_dir") as stage:
            write(stage / out.name)
    else:
        with _io.atomic_path(out) as tmp:
            write(tmp)
    return {"path": out, "format": fmt, "frames": n, "fps": fps, "width": width,
            "height": height, "bytes": out.stat().st_size, "note": note}


def _figure(scene: RunScene, idx, width: int, height: int):
    """The figure and ``update(k)``, which redraws it for sample ``k``."""
    fig = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    fs = max(5.0, 8.0 * min(width / 640, height / 480))
    ax = fig.add_axes((-0.03, 0.0, 0.66, 0.92), projection="3d")
    geo = [frame_geometry(scene, k) for k in idx]
    pts = np.vstack([g["stick"] for g in geo] + [g["markers"] for g in geo]
                    + [scene.camera_path, scene.desired_path])
    mid, half = (pts.max(0) + pts.min(0)) / 2, (pts.max(0) - pts.min(0)).max() / 2 + 0.05
    ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half),
           zlim=(mid[2] - half, mid[2] + half))
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=18, azim=-60)
    ax.set_xlabel("x (m)", fontsize=fs, labelpad=-6)
    ax.set_ylabel("y (m)", fontsize=fs, labelpad=-6)
    ax.set_zlabel("z (m)", fontsize=fs, labelpad=-6)
    ax.tick_params(labelsize=fs * 0.8, pad=-2)
    base = scene.robot.base[:3, 3]  # the ceiling mount (docs/conventions.md sec. 4)
    plate = base + 0.15 * np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [-1, -1, 0]])
    ax.plot(*plate.T, color="0.6", lw=1)
    stick, = ax.plot([], [], [], "-o", color="0.25", lw=2.5, ms=3, label="KR6 R900 (DH)")
    first = geo[0]["frustum"]  # placeholder segments, replaced by update()
    triads = ax.add_collection3d(Line3DCollection(first, lw=1), autolim=False)
    cam_axes = ax.add_collection3d(Line3DCollection(first, lw=2), autolim=False)
    frustum = ax.add_collection3d(Line3DCollection(first, lw=0.8, colors="0.45"),
                                  autolim=False)
    path, = ax.plot([], [], [], color="tab:red", lw=1.2, label="camera path")
    desired, = ax.plot([], [], [], "--", color="tab:cyan", lw=1, label="desired camera path")
    square, = ax.plot([], [], [], color="k", lw=1)
    dots = [ax.plot([], [], [], "o", color=c, ms=4)[0] for c in _MARKER_COLORS]
    fig.legend(handles=[stick, path, desired, dots[0]], labels=[
        "KR6 R900 (DH frames)", "camera path", "desired camera path", "markers (x: desired)"],
        loc="lower right", fontsize=fs * 0.85, frameon=False)
    title = fig.text(0.01, 0.985, scene.label, fontsize=fs * 1.1, va="top")
    clock = fig.text(0.01, 0.94, "", fontsize=fs, va="top")
    # inset: the image plane (u right, v down)
    cam = scene.camera
    inset = fig.add_axes((0.7, 0.48, 0.28, 0.4))
    inset.set(xlim=(-0.5, cam.width - 0.5), ylim=(cam.height - 0.5, -0.5), aspect="equal")
    inset.set_title("image plane (px)", fontsize=fs)
    inset.tick_params(labelsize=fs * 0.8)
    for c, (u, v) in zip(_MARKER_COLORS, scene.uv_desired):
        inset.plot(u, v, "x", color=c, ms=5)
    tracks = [inset.plot([], [], "-", color=c, lw=1)[0] for c in _MARKER_COLORS]
    now = [inset.plot([], [], "o", color=c, ms=3)[0] for c in _MARKER_COLORS]
    triad_len = 0.25 * half / 2

    def update(k):
        g = frame_geometry(scene, k)
        stick.set_data_3d(*g["stick"].T)
        segs, colors = _triads(g["frames"], triad_len)
        triads.set_segments(segs)
        triads.set_color(colors)
        segs, colors = _triads([g["fMc"]], 2 * triad_len)
        cam_axes.set_segments(segs)
        cam_axes.set_color(colors)
        frustum.set_segments(g["frustum"])
        path.set_data_3d(*scene.camera_path[:k + 1].T)
        desired.set_data_3d(*scene.desired_path[:k + 1].T)
        square.set_data_3d(*g["markers"][[0, 1, 2, 3, 0]].T)
        for j in range(4):
            dots[j].set_data_3d(*g["markers"][j:j + 1].T)
            tracks[j].set_data(scene.uv[:k + 1, j, 0], scene.uv[:k + 1, j, 1])
            now[j].set_data(g["uv"][j:j + 1, 0], g["uv"][j:j + 1, 1])
        clock.set_text(f"t = {scene.t[k]:.2f} s   ||e|| = {scene.error_norm[k]:.2e}")

    return fig, update
