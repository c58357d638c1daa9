"""The defaults of :mod:`smcvs.plots.animation`, in a module of their own so that the command
line's help (``smcvs animate``) reads them without importing Matplotlib."""

__all__ = ["DEFAULT_FPS", "DEFAULT_DURATION", "DEFAULT_SIZE", "FORMATS"]

#: Frames per second of the video (20: 5 GIF centiseconds per frame, exact).
DEFAULT_FPS = 20.0
#: Length of the video (s); with the default fps, 120 frames.
DEFAULT_DURATION = 6.0
#: Frame size ``(width, height)`` in pixels.
DEFAULT_SIZE = (640, 480)
#: Output formats.
FORMATS = ("gif", "mp4")
