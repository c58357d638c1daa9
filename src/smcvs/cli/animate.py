"""The ``smcvs animate`` subcommand: a GIF or MP4 of a stored run (nothing is re-simulated).

``smcvs animate DIR`` reads the run stored in ``DIR`` (``summary.json`` + ``signals.npz``, as
``smcvs run`` and ``smcvs reproduce`` write them) and writes ``DIR/animation.gif``: the
KR6 R900 as a stick model of its DH frames, the camera frame and frustum, the target and its
markers, the camera's path so far, and an inset of the image plane with the marker paths
(:mod:`smcvs.plots.animation`). Defaults: 120 frames (6 s at 20 fps), 640x480 pixels.

:mod:`smcvs.cli` calls :func:`register`; its ``main`` maps a
:class:`~smcvs.errors.ParameterError` (a bad option, a run that cannot be drawn, MP4 without
ffmpeg) to exit status 2.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``animate`` subcommand to an argparse ``subparsers`` object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The new subparser; its ``func`` default is :func:`run`.
    """
    from ..plots.animation_defaults import DEFAULT_DURATION, DEFAULT_FPS, DEFAULT_SIZE

    size = "x".join(str(v) for v in DEFAULT_SIZE)
    p = subparsers.add_parser(
        "animate", help="GIF/MP4 of a stored run (arm, camera, target, image plane)",
        description="Animate a stored eye-in-hand run (smcvs run / reproduce): the KR6 R900 "
                    "stick model, camera frame and frustum, target markers, camera path and "
                    "an image-plane inset. Stored samples are read; nothing is re-simulated. "
                    f"Default: {round(DEFAULT_DURATION * DEFAULT_FPS)} frames "
                    f"({DEFAULT_DURATION:g} s at {DEFAULT_FPS:g} fps), {size} pixels, GIF.")
    p.add_argument("dir", metavar="DIR", help="run directory (summary.json + signals.npz)")
    p.add_argument("--out", metavar="FILE", help="output file (default DIR/animation.gif)")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS,
                   help=f"frames per second (default {DEFAULT_FPS:g}; GIF at most 50)")
    n = p.add_mutually_exclusive_group()
    n.add_argument("--duration", type=float, default=DEFAULT_DURATION, metavar="S",
                   help=f"length of the video in seconds (default {DEFAULT_DURATION:g})")
    n.add_argument("--frames", type=int, metavar="N",
                   help="number of frames (instead of --duration)")
    p.add_argument("--size", default=size, metavar="WxH", help=f"pixels (default {size})")
    p.add_argument("--format", dest="fmt", choices=("gif", "mp4"),
                   help="default: from the --out suffix, else gif; mp4 needs ffmpeg")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Handle ``smcvs animate``: write the file and print what was written.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (``dir``, ``out``, ``fps``, ``duration``, ``frames``, ``size``,
        ``fmt``).

    Returns
    -------
    int
        0 on success, 1 when the file cannot be written (a bad option raises
        :class:`~smcvs.errors.ParameterError`: exit status 2).
    """
    from ..plots.animation import animate

    tty = sys.stderr.isatty()

    def progress(i, n):  # every frame on a terminal, else at each quarter
        if tty or i == n or i % max(1, n // 4) == 0:
            print(f"{chr(13) if tty else ''}animate: frame {i}/{n}", file=sys.stderr, flush=True,
                  end="\n" if i == n or not tty else "")

    try:
        res = animate(args.dir, args.out, fps=args.fps, duration=args.duration,
                      frames=args.frames, size=args.size, fmt=args.fmt, progress=progress)
    except OSError as exc:  # e.g. an output directory that cannot be written
        print(f"smcvs animate: failed: {exc}", file=sys.stderr)
        return 1
    if res["note"]:
        print(f"animate: {res['note']}", file=sys.stderr)
    print(f"{res['path']}: {res['format']}, {res['frames']} frames at {res['fps']:g} fps, "
          f"{res['width']}x{res['height']} px, {res['bytes'] / 1e6:.2f} MB")
    return 0
