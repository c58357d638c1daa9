"""``smcvs servo --camera ...``: the command-line options of a camera pose source.

:mod:`smcvs.cli.servo` uses these:

* :func:`add_camera_arguments` adds ``--camera SOURCE`` (``virtual``, a device index, a video
  file, a URL or a folder), ``--intrinsics FILE``, ``--hand-eye FILE``, ``--target FILE``,
  ``--camera-rate``, ``--camera-noise``, ``--camera-blur``, ``--camera-latency``,
  ``--camera-jitter``, ``--camera-occlude``, ``--camera-freeze``, ``--max-pose-age`` and
  ``--max-pose-jump`` to the ``servo`` parser;
* :func:`camera_setup` builds the setup with
  :func:`smcvs.scenarios.servo_camera.build_camera_setup` when ``--camera`` is given (None
  otherwise: the simulated camera of ``build_rsi_setup`` stays);
* :func:`format_camera_stats` is the block printed after the runner's report: frames grabbed
  (= poses estimated + rejected + in flight), frames missed (and, from the virtual camera,
  frozen and hidden), the longest processing, poses rejected by reason, vision calls without a
  pose by reason, and whether the camera stopped.
"""

from __future__ import annotations

__all__ = ["add_camera_arguments", "camera_setup", "format_camera_stats"]


def add_camera_arguments(parser) -> None:
    """Add the camera options to the ``servo`` parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``servo`` subparser.
    """
    g = parser.add_argument_group("camera (pose from images instead of the simulated camera)")
    g.add_argument("--camera", default=None, metavar="SOURCE",
                   help="'virtual', a device index, a video file, a URL or a folder of images")
    g.add_argument("--intrinsics", default=None, metavar="FILE",
                   help="camera file of smcvs calibrate camera (default: the paper's camera)")
    g.add_argument("--hand-eye", default=None, metavar="FILE",
                   help="cMe file of smcvs calibrate hand-eye --eye-in-hand (default: the "
                        "scenario's)")
    g.add_argument("--target", default=None, metavar="FILE",
                   help="target file (TOML; default: the paper's four dots, side 0.17 m)")
    g.add_argument("--camera-rate", type=float, default=30.0, help="virtual camera rate (Hz)")
    g.add_argument("--camera-noise", type=float, default=2.0,
                   help="virtual camera pixel noise (grey levels)")
    g.add_argument("--camera-blur", type=float, default=1.0, help="image blur (px)")
    g.add_argument("--camera-latency", type=float, default=0.0,
                   help="virtual camera latency (s)")
    g.add_argument("--camera-jitter", type=float, default=0.0,
                   help="virtual camera: random displacement of each dot's image (px)")
    g.add_argument("--camera-occlude", type=float, nargs=2, action="append", default=[],
                   metavar=("START", "END"),
                   help="virtual camera: target out of view from START to END (s since the "
                        "camera's first frame, taken when the robot connects); repeatable")
    g.add_argument("--camera-freeze", type=float, nargs=2, action="append", default=[],
                   metavar=("START", "END"),
                   help="virtual camera: no frames from START to END (s); repeatable")
    g.add_argument("--max-pose-age", type=float, default=None,
                   help="oldest pose given to the controller (s; default 2 vision periods)")
    g.add_argument("--max-pose-jump", type=float, nargs=2, default=(0.05, 0.2),
                   metavar=("M", "RAD"), help="largest accepted pose change between frames")


def camera_setup(args, ts=None, vision_period=None, start=True, overrides=None):
    """The camera servo setup from parsed options, or None without ``--camera``.

    Parameters
    ----------
    args : argparse.Namespace
        With ``scenario``, ``controller`` and the options of :func:`add_camera_arguments`.
    ts, vision_period : float, optional
        Control and vision periods (s), as for ``build_rsi_setup``.
    start : bool, optional
        Start the vision thread now (default True); ``smcvs servo`` starts it when the
        runner starts.
    overrides : dict, optional
        Scenario parameters replaced (``--config``).

    Returns
    -------
    smcvs.rsi.runner.ServoSetup or None
    """
    if getattr(args, "camera", None) is None:
        return None
    from ..scenarios.servo_camera import build_camera_setup
    return build_camera_setup(args.scenario, args.controller, args.camera,
                              intrinsics=args.intrinsics, hand_eye=args.hand_eye,
                              target=args.target, ts=ts, vision_period=vision_period,
                              overrides=overrides,
                              rate=args.camera_rate, noise_sigma=args.camera_noise,
                              blur_sigma=args.camera_blur, latency=args.camera_latency,
                              max_age=args.max_pose_age, max_jump=tuple(args.max_pose_jump),
                              start=start, jitter_sigma=getattr(args, "camera_jitter", 0.0),
                              hidden=getattr(args, "camera_occlude", ()),
                              frozen=getattr(args, "camera_freeze", ()))


def format_camera_stats(stats: dict) -> str:
    """The camera's end-of-run counts as text.

    Parameters
    ----------
    stats : dict
        :meth:`smcvs.vision.camera_pose_source.CameraPoseSource.stats`.

    Returns
    -------
    str
    """
    def by_reason(d):
        return ", ".join(f"{k} {v}" for k, v in sorted(d.items())) or "none"

    rejected = sum(stats["poses_rejected"].values())
    lines = [f"camera: frames grabbed {stats['frames_grabbed']} = poses estimated "
             f"{stats['poses_estimated']} + rejected {rejected} + in flight "
             f"{stats.get('frames_in_flight', 0)}; frames missed {stats.get('frames_missed', 0)}"
             + "".join(f", {k.replace('_', ' ')} {stats[k]}" for k in ("frames_frozen",
                                                                       "frames_hidden")
                       if k in stats)
             + (f"; longest processing {1e3 * stats['process_time_max']:.1f} ms"
                if stats.get("process_time_max") else ""),
             f"camera: poses rejected: {by_reason(stats['poses_rejected'])}; jumps accepted "
             f"{stats.get('jumps_accepted', 0)}",
             f"camera: vision steps without a pose: {by_reason(stats['measure_without_pose'])}"]
    if stats.get("camera_stopped"):
        lines.append(f"camera: stopped: {stats['camera_stopped']}")
    return "\n".join(lines)
