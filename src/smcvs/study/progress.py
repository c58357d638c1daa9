"""A plain-text progress bar for sweeps: runs done, failed, remaining and the time left.

On a terminal the line is redrawn in place; otherwise (a log file, a CI job) one line is written
at most every ``interval`` seconds and at the end. No dependency beyond the standard library.
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Count finished runs and show them on a stream.

    Parameters
    ----------
    total : int
        Runs in the sweep.
    ok, failed : int
        Runs already stored before this session (they count as done).
    stream : file, optional
        Default ``sys.stderr``.
    enabled : bool
        False shows nothing.
    interval : float
        Minimum seconds between two lines when the stream is not a terminal.

    Notes
    -----
    The estimated time left is the wall time of this session divided by the runs it finished,
    times the runs remaining: it already accounts for the parallelism.
    """

    def __init__(self, total: int, ok: int = 0, failed: int = 0, stream=None,
                 enabled: bool = True, interval: float = 10.0):
        self.total, self.ok, self.failed = total, ok, failed
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.interval = interval
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start = time.monotonic()
        self._finished_here = 0
        self._last_line = -float("inf")

    @property
    def remaining(self) -> int:
        """Runs neither done nor failed."""
        return self.total - self.ok - self.failed

    def add(self, status: str) -> None:
        """Count one finished run (``"ok"`` or ``"failed"``) and redraw.

        Parameters
        ----------
        status : str
            The stored status of the run: ``"ok"`` counts as done, anything else as failed.
        """
        if status == "ok":
            self.ok += 1
        else:
            self.failed += 1
        self._finished_here += 1
        self.refresh()

    def eta(self) -> float | None:
        """Estimated seconds left, or None before the first run of this session finishes."""
        if self._finished_here == 0:
            return None
        return (time.monotonic() - self._start) / self._finished_here * self.remaining

    def line(self) -> str:
        """The progress line, e.g. ``[#####-----] 12/24 done, 1 failed, 11 left, ETA 1m05s``."""
        width = 24
        finished = self.ok + self.failed
        filled = width * finished // self.total if self.total else width
        eta = self.eta()
        return (f"[{'#' * filled}{'-' * (width - filled)}] {finished}/{self.total} done "
                f"({self.ok} ok, {self.failed} failed), {self.remaining} left, "
                f"ETA {_duration(eta) if eta is not None else '--'}")

    def refresh(self, force: bool = False) -> None:
        """Redraw (on a terminal) or write a line if ``interval`` has passed (elsewhere).

        Parameters
        ----------
        force : bool
            Write the line even if ``interval`` has not passed since the last one (used at
            the end of a sweep). Nothing is written when the bar is disabled.
        """
        if not self.enabled:
            return
        now = time.monotonic()
        if self._tty:
            self.stream.write("\r" + self.line() + "\033[K")
        elif force or now - self._last_line >= self.interval:
            self.stream.write(self.line() + "\n")
        else:
            return
        self._last_line = now
        self.stream.flush()

    def close(self) -> None:
        """Write the final state and end the line."""
        if not self.enabled:
            return
        if self._tty:
            self.refresh()
            self.stream.write("\n")
            self.stream.flush()
        else:
            self.refresh(force=True)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")
