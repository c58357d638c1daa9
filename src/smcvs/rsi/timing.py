"""Timing of the real-time link: latency statistics, periodic threads, scheduling priority."""

from __future__ import annotations

import gc
import logging
import os
import sys
import threading
import time

import numpy as np

__all__ = ["LatencyStats", "Periodic", "try_realtime_priority", "fast_thread_switching", "frozen_gc"]

log = logging.getLogger("smcvs.rsi")


class LatencyStats:
    """Per-cycle latencies (s) in a preallocated ring, with exact count, maximum and late count.

    Parameters
    ----------
    late_after : float
        A sample above this (s) counts as late.
    capacity : int
        Samples kept for the percentiles (the most recent ones; 2**18 is 17 minutes at 4 ms).
    """

    def __init__(self, late_after: float, capacity: int = 1 << 18):
        self.late_after = float(late_after)
        # np.full writes every page now: first-touch page faults must not happen in the loop.
        self._buf = np.full(int(capacity), 0.0)
        self.count = 0
        self.late = 0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        """Record one sample.

        Parameters
        ----------
        seconds : float
            The latency (s); it counts as late above ``late_after``.
        """
        self._buf[self.count % self._buf.shape[0]] = seconds
        self.count += 1
        if seconds > self.max:
            self.max = seconds
        if seconds > self.late_after:
            self.late += 1

    def samples(self) -> np.ndarray:
        """The kept samples (oldest first when the ring has not wrapped)."""
        n = min(self.count, self._buf.shape[0])
        return self._buf[:n].copy()

    def summary(self) -> dict:
        """``count``, ``late``, ``late_after_ms``, ``median_ms``, ``p99_ms``, ``max_ms``."""
        s = self.samples()
        pct = (lambda p: float(np.percentile(s, p)) * 1e3) if s.size else (lambda p: float("nan"))
        return {"count": self.count, "late": self.late, "late_after_ms": self.late_after * 1e3,
                "median_ms": pct(50), "p99_ms": pct(99), "p999_ms": pct(99.9),
                "max_ms": self.max * 1e3 if self.count else float("nan")}


class Periodic:
    """Sleep until the next multiple of ``period`` after ``start``; counts overruns.

    ``wait()`` returns False when ``stop`` is set (so loops end promptly).

    Parameters
    ----------
    period : float
        The period (s).
    stop : threading.Event
        Set to end the loop: :meth:`wait` then returns False at once.
    start : float, optional
        Time of the first tick on the ``time.monotonic()`` clock; default now.
    """

    def __init__(self, period: float, stop: threading.Event, start: float | None = None):
        self.period = float(period)
        self.stop = stop
        self.next = time.monotonic() if start is None else start
        self.overruns = 0

    def wait(self) -> bool:
        """Sleep until the next tick; False when ``stop`` is (or gets) set.

        A tick already past (the loop's work took longer than the period) counts one
        overrun, and the ticks missed are skipped: the loop stays on the original grid.

        Returns
        -------
        bool
            True at the next tick, False as soon as ``stop`` is set.
        """
        self.next += self.period
        now = time.monotonic()
        if now > self.next:
            missed = int((now - self.next) / self.period) + 1
            self.overruns += 1
            self.next += missed * self.period
        return not self.stop.wait(max(0.0, self.next - time.monotonic()))


def try_realtime_priority(priority: int) -> bool:
    """Give the calling thread SCHED_FIFO ``priority`` if the system allows it (Linux, with
    CAP_SYS_NICE or an rtprio limit); return whether it worked.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority, 1..99 on Linux (the runner uses 80 for the server thread, 70
        for control, 60 for vision; the emulator 85).

    Returns
    -------
    bool
        True if the scheduler accepted it; False when not permitted or not supported (the
        thread keeps its normal scheduling).
    """
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return True
    except (OSError, ValueError):
        return False


_lock = threading.Lock()
_users = {"switch": 0, "gc": 0}
_saved_interval = [None]


class fast_thread_switching:
    """Context manager lowering the interpreter's thread switch interval.

    CPython lets a busy thread keep the GIL for ``sys.getswitchinterval()`` (5 ms by default),
    longer than an RSI cycle; the server thread must get it back within a fraction of that.
    Nested or concurrent uses (a runner and an emulator in one process) restore the original
    interval when the last one exits.

    Parameters
    ----------
    interval : float
        Switch interval to use inside the block (s, default 0.2 ms); the current interval is
        kept if it is already shorter.
    """

    def __init__(self, interval: float = 2e-4):
        self.interval = interval

    def __enter__(self):
        with _lock:
            if _users["switch"] == 0:
                _saved_interval[0] = sys.getswitchinterval()
            _users["switch"] += 1
            sys.setswitchinterval(min(sys.getswitchinterval(), self.interval))
        return self

    def __exit__(self, *exc):
        with _lock:
            _users["switch"] -= 1
            if _users["switch"] == 0:
                sys.setswitchinterval(_saved_interval[0])
        return False


class frozen_gc:
    """Context manager that moves every object alive at entry out of the garbage collector's
    reach (``gc.freeze``), so that a full collection during the run scans only new objects.

    Without it a generation-2 collection walks the whole heap (numpy, scipy, ...) and stalls
    the interpreter for several milliseconds, longer than an RSI cycle. The last of nested or
    concurrent uses unfreezes.
    """

    def __enter__(self):
        with _lock:
            first = _users["gc"] == 0
            _users["gc"] += 1
        if first:
            gc.collect()
        gc.freeze()
        return self

    def __exit__(self, *exc):
        with _lock:
            _users["gc"] -= 1
            if _users["gc"] == 0:
                gc.unfreeze()
        return False
