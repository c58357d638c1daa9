"""``smcvs calibrate hand-eye --capture DIR``: record hand-eye pairs over RSI.

The servo runner (:class:`smcvs.rsi.ServoRunner`) answers the robot; a
:class:`~smcvs.scenarios.handeye_capture.HandEyeCapture` is its controller (a PD law through
the postures, or zero corrections) and its pose source (captures when the arm is still). The
run stops when every posture (or ``--count`` captures) is done, at ``--duration``, or on
Ctrl-C; the pairs are written to ``DIR/pairs.json`` with their images. Printed: the capture's
counts (pairs, views without the board by reason) after the runner's report.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..scenarios.handeye_capture import HandEyeCapture, capture_postures

__all__ = ["capture_pairs"]


def capture_pairs(args) -> Path:
    """Run the capture of ``args`` (see :mod:`smcvs.cli.calibrate`); return the pairs file.

    Parameters
    ----------
    args : argparse.Namespace
        ``capture`` (the folder), ``rsi_config``, ``camera``, ``camera_rate``, ``intrinsics``,
        ``board``, ``postures``, ``every``, ``count``, ``bind``, ``port``, ``duration``,
        ``wait``, ``mode``.

    Returns
    -------
    Path
        ``DIR/pairs.json``.

    Raises
    ------
    ParameterError
        If an option is missing or invalid, or fewer than 3 pairs were captured.
    """
    import time

    from ..robot import KukaKR6R900
    from ..rsi import RunnerOptions, ServoRunner, ServoSetup, load_config
    from ..scenarios.experiment import get_experiment
    from ..spatial import inv, pose_to_matrix, transl
    from ..vision.calibration import parse_board, read_intrinsics
    from ..vision.frames import open_source
    from ..vision.virtual_camera import VirtualCamera

    if args.mode != "eye-in-hand":
        raise ParameterError("--capture", args.capture, "captures eye-in-hand pairs only")
    for name in ("rsi_config", "camera", "intrinsics", "board"):
        if not getattr(args, name, None):
            raise ParameterError(f"--{name.replace('_', '-')}", None, "is needed with --capture")
    if args.postures not in ("auto", "none"):
        raise ParameterError("--postures", args.postures, "must be 'auto' or 'none'")
    if args.count < 3:
        raise ParameterError("--count", args.count, "must be >= 3")
    config = load_config(args.rsi_config)
    camera = read_intrinsics(args.intrinsics)
    board = parse_board(args.board)
    robot = KukaKR6R900()
    holder = {}
    if args.camera == "virtual":
        cMe = pose_to_matrix(get_experiment("experiment-positioning").cMe)

        def camera_pose(q):
            return robot.fkine(q) @ inv(cMe)

        def board_in_cell(t):  # fixed 0.5 m in front of the camera at the first frame
            if "fMo" not in holder:
                nx, ny, s = board.cols, board.rows, board.square
                holder["fMo"] = camera_pose(joints(t)) @ transl(-(nx - 1) * s / 2,
                                                                 -(ny - 1) * s / 2, 0.5)
            return holder["fMo"]

        def joints(t):
            cap = holder.get("capture")
            q = None if cap is None else cap.last_q
            return holder.get("q0") if q is None else q

        frames = VirtualCamera(camera, board, joints, camera_pose, board_in_cell,
                               rate=args.camera_rate, noise_sigma=2.0, blur_sigma=0.7,
                               clock=time.monotonic)
    else:
        frames = open_source(args.camera, rate=args.camera_rate)
    try:
        capture = _CliCapture(robot, frames, camera, board, None, args.capture,
                              every=args.every, auto=args.postures == "auto", count=args.count)
        holder["capture"] = capture
        setup = ServoSetup(capture, pose_source=capture, control_period=0.02,
                           vision_period=0.1, name="hand-eye capture")
        bind = None
        if args.bind is not None or args.port is not None:
            bind = (args.bind or config.ip, config.port if args.port is None else args.port)
        # the capture's vision samples only report progress (the PD law does not use them)
        # and a capture blocks the vision thread for a few frames: no "vision stale" holds
        runner = ServoRunner(config, setup, RunnerOptions(duration=args.duration,
                                                          wait_timeout=args.wait,
                                                          vision_stale_after=5.0), bind=bind)
        print(f"smcvs calibrate: capturing on {runner.address[0]}:{runner.address[1]} into "
              f"{args.capture}; waiting for the robot, Ctrl-C to stop", flush=True)

        def stop_when_done():
            while not capture.done.wait(0.2):
                if runner.core.finished:
                    return
            runner.request_stop("capture done")

        threading.Thread(target=stop_when_done, daemon=True).start()
        report = runner.run()
    finally:
        frames.close()
    print(report.format(), flush=True)
    path = capture.write()
    print(f"captured {len(capture.pairs)} pair(s); views without the board: "
          + (", ".join(f"{k} {v}" for k, v in sorted(capture.rejected.items())) or "none")
          + f"; wrote {path}", flush=True)
    if len(capture.pairs) < 3:
        raise ParameterError("--capture", args.capture,
                             f"only {len(capture.pairs)} pair(s) captured (3 needed)")
    return path


class _CliCapture(HandEyeCapture):
    """A :class:`HandEyeCapture` whose postures (``auto``) are made around the posture the
    runner adopts, which stops after ``count`` captures without postures, and which keeps the
    last measured joints (``last_q``) for a virtual camera."""

    def __init__(self, *args, auto: bool, count: int, **kwargs):
        super().__init__(*args, **kwargs)
        self.auto, self.count, self.last_q = auto, int(count), None

    def reset(self, q0, t0) -> None:
        """Start of a session: the postures around ``q0`` (``auto``), else hold at ``q0``.

        Parameters
        ----------
        q0 : array_like (6,)
            The adopted start posture (rad).
        t0 : float
            Its robot time (s).
        """
        if self.auto:
            self.postures = capture_postures(q0)
            self._goal = self.postures[0]
        super().reset(q0, t0)

    def measure(self, q, t):
        """As :meth:`HandEyeCapture.measure`; keeps ``q`` and counts the captures.

        Parameters
        ----------
        q : array_like (6,)
            Measured joints (rad).
        t : float
            Robot time (s).

        Returns
        -------
        dict
        """
        self.last_q = np.array(q, dtype=float)
        out = super().measure(q, t)
        if self.postures is None and len(self.pairs) >= self.count:
            self.done.set()
        return out
