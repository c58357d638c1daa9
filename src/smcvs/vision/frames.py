"""Frame sources behind one interface: a camera, a video, a folder of images (and a virtual one).

The vision thread of Sec. 11.1 ii takes images from a camera at its own rate. Here every source
is a :class:`FrameSource`: iterate it (or call :meth:`FrameSource.read`) for :class:`Frame`
objects, each with the grey image, its index and its *capture* timestamp ``t`` (s), then
:meth:`FrameSource.close` it (or use it as a context manager). The sources:

* :class:`VideoSource`: ``cv2.VideoCapture`` on a device index (``0``), a video file or a
  stream URL (``rtsp://``, ``http://``). A file's timestamps are the stream's
  (``CAP_PROP_POS_MSEC``, or ``index / fps``); a live camera's are the host clock read when
  the frame was grabbed (``time.monotonic`` unless a clock is given).
* :class:`FolderSource`: the images of a folder in natural name order (``img2`` before
  ``img10``), timestamped ``index / rate``.
* :class:`~smcvs.vision.virtual_camera.VirtualCamera`: images rendered from the joints of an
  emulated or real arm (a camera for tests without hardware).

Errors: :class:`FrameSourceError` (cannot open, cannot decode, read after close) names the
source; bad arguments raise :class:`~smcvs.errors.ParameterError`. The end of a file or folder
ends the iteration (``read`` returns None); a live camera that stops delivering raises
:class:`FrameSourceError`, it never ends silently.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .._validate import positive
from ..errors import ParameterError, SmcvsError

__all__ = ["Frame", "FrameSource", "FrameSourceError", "VideoSource", "FolderSource",
           "open_source", "IMAGE_SUFFIXES"]

#: Image file suffixes a :class:`FolderSource` reads.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


class FrameSourceError(SmcvsError, RuntimeError):
    """A frame source cannot be opened or read; ``source`` names it.

    Parameters
    ----------
    source : str
        The device, file, URL or folder.
    message : str
        What went wrong.
    """

    def __init__(self, source: str, message: str):
        self.source = str(source)
        super().__init__(f"{source}: {message}")


@dataclass(frozen=True)
class Frame:
    """One image and when it was taken.

    Parameters
    ----------
    image : ndarray, shape (H, W), dtype uint8
        The grey image.
    t : float
        Capture time (s) on the source's clock.
    index : int
        0-based number of the frame in its source.
    t_available : float
        When the frame could be used (s, same clock): ``t`` plus the source's latency
        (a virtual camera's ``latency``; equal to ``t`` for the other sources).
    """

    image: np.ndarray
    t: float
    index: int
    t_available: float


class FrameSource:
    """Base class: ``read() -> Frame | None``, iteration, ``close()``, context manager.

    Subclasses implement :meth:`_read`; the base counts frames and refuses reads after
    :meth:`close`.
    """

    name = "source"

    def __init__(self):
        self._closed = False
        self.frames_read = 0

    def read(self) -> Frame | None:
        """The next frame, or None at the end of a file or folder.

        Raises
        ------
        FrameSourceError
            If the source is closed or a frame cannot be read.
        """
        if self._closed:
            raise FrameSourceError(self.name, "read after close()")
        frame = self._read()
        if frame is not None:
            self.frames_read += 1
        return frame

    def _read(self) -> Frame | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def __iter__(self):
        while True:
            frame = self.read()
            if frame is None:
                return
            yield frame

    def close(self) -> None:
        """Release the device or file (idempotent)."""
        self._closed = True

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _grey(image) -> np.ndarray:
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(image, code)
    if image.dtype == np.uint16:  # 16-bit camera images: the top 8 bits
        image = (image >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise ParameterError("image", f"dtype {image.dtype}", "must be 8- or 16-bit")
    return np.ascontiguousarray(image)


class VideoSource(FrameSource):
    """Frames of ``cv2.VideoCapture``: a device index, a video file or a stream URL.

    Parameters
    ----------
    source : int or str
        Device index (``0``, or a string of digits), video file path, or URL.
    clock : callable, optional
        ``clock() -> s`` for live sources' timestamps (default ``time.monotonic``).
    timestamps : {'auto', 'stream', 'clock'}, optional
        ``'stream'``: the container's times (files), ``'clock'``: the host clock at grab
        (devices, URLs); ``'auto'`` (default) picks by the kind of source.
    width, height, fps : optional
        Requested capture settings for a device (``CAP_PROP_*``; the driver may ignore
        them: the frames say what was delivered).

    Raises
    ------
    FrameSourceError
        If OpenCV cannot open the source (missing file, no such device, no codec).
    """

    def __init__(self, source, *, clock=None, timestamps: str = "auto", width=None,
                 height=None, fps=None):
        super().__init__()
        if isinstance(source, bool) or not isinstance(source, (int, np.integer, str, Path)):
            raise ParameterError("source", source, "must be a device index, a file or a URL")
        if isinstance(source, str) and source.isdigit():
            source = int(source)
        self.live = isinstance(source, (int, np.integer)) or "://" in str(source)
        self.name = f"camera {source}" if isinstance(source, (int, np.integer)) else str(source)
        if timestamps not in ("auto", "stream", "clock"):
            raise ParameterError("timestamps", timestamps, "must be 'auto', 'stream' or 'clock'")
        self.use_clock = timestamps == "clock" or (timestamps == "auto" and self.live)
        self.clock = time.monotonic if clock is None else clock
        if not self.live and not Path(source).is_file():
            raise FrameSourceError(self.name, "no such video file")
        self._cap = cv2.VideoCapture(int(source) if isinstance(source, (int, np.integer))
                                     else str(source))
        if not self._cap.isOpened():
            self._cap.release()
            raise FrameSourceError(self.name, "cv2.VideoCapture could not open it")
        for prop, value in ((cv2.CAP_PROP_FRAME_WIDTH, width), (cv2.CAP_PROP_FRAME_HEIGHT, height),
                            (cv2.CAP_PROP_FPS, fps)):
            if value is not None:
                self._cap.set(prop, float(positive("capture setting", value)))
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._t_prev = None

    def _read(self) -> Frame | None:
        ok = self._cap.grab()
        t_clock = self.clock()
        if not ok:
            if self.live:
                raise FrameSourceError(self.name, f"no frame after {self.frames_read} "
                                       "(camera stopped or unplugged)")
            return None
        ok, image = self._cap.retrieve()
        if not ok or image is None:
            raise FrameSourceError(self.name, f"frame {self.frames_read} could not be decoded")
        k = self.frames_read
        if self.use_clock:
            t = float(t_clock)
        else:
            ms = self._cap.get(cv2.CAP_PROP_POS_MSEC)
            t = ms / 1000.0 if ms > 0 or k == 0 else float("nan")
            if not np.isfinite(t) or (self._t_prev is not None and t <= self._t_prev):
                t = k / self.fps if self.fps > 0 else float(k)
        self._t_prev = t
        return Frame(_grey(image), t, k, t)

    def close(self) -> None:
        """Release the ``cv2.VideoCapture`` (idempotent)."""
        if not self._closed:
            self._cap.release()
        super().close()


def _natural_key(path: Path):
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", path.name)]


class FolderSource(FrameSource):
    """The images of a folder (or an explicit list of files) as frames at a fixed rate.

    Parameters
    ----------
    folder : str or Path or sequence of paths
        A folder (its files with a suffix of :data:`IMAGE_SUFFIXES`, natural name order) or
        the image files themselves, in the given order.
    rate : float, optional
        Frames per second: frame ``k`` is stamped ``k / rate`` (default 30).

    Raises
    ------
    FrameSourceError
        If the folder does not exist or holds no image, or an image cannot be decoded (when
        it is read).
    ParameterError
        If ``rate`` is not > 0.
    """

    def __init__(self, folder, rate: float = 30.0):
        super().__init__()
        self.rate = positive("rate", rate)
        if isinstance(folder, (str, Path)):
            folder = Path(folder)
            self.name = str(folder)
            if not folder.is_dir():
                raise FrameSourceError(self.name, "no such folder")
            files = sorted((p for p in folder.iterdir()
                            if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
                           key=_natural_key)
        else:
            files = [Path(p) for p in folder]
            self.name = f"{len(files)} image file(s)"
        if not files:
            raise FrameSourceError(self.name, f"no image ({', '.join(IMAGE_SUFFIXES)})")
        self.files = files

    def _read(self) -> Frame | None:
        k = self.frames_read
        if k >= len(self.files):
            return None
        path = self.files[k]
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise FrameSourceError(str(path), "not a readable image")
        try:
            grey = _grey(image)
        except ParameterError as exc:
            raise FrameSourceError(str(path), exc.reason) from None
        t = k / self.rate
        return Frame(grey, t, k, t)


def open_source(spec, rate: float = 30.0) -> FrameSource:
    """A source from a command-line text: a folder, a video file, a device index or a URL.

    Parameters
    ----------
    spec : str
        ``'0'`` (device), ``'video.avi'``, ``'rtsp://...'`` or a folder of images.
    rate : float, optional
        Frame rate of a folder (default 30).

    Returns
    -------
    FrameSource

    Raises
    ------
    FrameSourceError
        If it cannot be opened.
    """
    text = str(spec)
    if Path(text).is_dir():
        return FolderSource(text, rate)
    return VideoSource(text)
