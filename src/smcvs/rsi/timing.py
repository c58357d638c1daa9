"""Timing of the real-time link: the robot's clock, latency statistics, the hand-over of periodic
jobs to worker threads, scheduling priority."""

from __future__ import annotations

import gc
import logging
import os
import sys
import threading

import numpy as np

__all__ = ["LatencyStats", "RobotClock", "Trigger", "try_realtime_priority", "fast_thread_switching",
           "frozen_gc"]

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


class RobotClock:
    """The robot's time, from the IPOC of its datagrams checked against their arrival times.

    KUKA's IPOC is the controller's time stamp in milliseconds: it grows by the interpolation
    cycle (4 per datagram on a KR C4). Robot time taken from the IPOC does not depend on when
    the PC gets to read a datagram, so everything the runner integrates (the commanded
    positions, the control period, the derivatives) follows the robot's clock, not the PC's
    load, and a robot side that itself runs late (an emulator on a busy machine) is followed
    at its own pace.

    The first ``calibration`` intervals between consecutive datagrams check that reading. If
    the median IPOC interval, read in ms, is within a factor ``mismatch`` of the configured
    cycle, the IPOC is the robot's millisecond clock, whatever the arrival times say: a robot
    side that runs late (an emulator on a busy machine) or a PC that reads late makes the
    arrivals irregular, never the IPOC. Only when the IPOC disagrees with the configuration
    are the arrival times asked, as the median of the ratios ``r`` = (arrival interval) /
    (IPOC interval x 1 ms), which a few bunched or late arrivals do not move: an IPOC that
    counts too slowly for milliseconds (one per cycle: ``r`` = 4 at 4 ms) is taken as such when
    that median is ``mismatch`` or more, one that counts too fast when it is ``1 / mismatch``
    or less. Robot time then comes from the arrival times: one IPOC unit is the median ``r``
    (in ms). Otherwise (say a 12 ms controller configured as 4 ms) the IPOC is believed.
    The cycle is the median IPOC interval in those units (exactly 4 or 5 ms from a millisecond
    IPOC). A 1 ms cycle with an IPOC that counts cycles reads the same as a millisecond one.

    Parameters
    ----------
    nominal_cycle : float
        The cycle the link is configured for (s); reported beside the measured one.
    calibration : int
        Intervals measured before the clock is calibrated (default 25: 0.1 s at 4 ms).
    mismatch : float
        Factor (> 1) between the IPOC's cycle in ms and the configured cycle, and between the
        IPOC and the arrival times, beyond which the IPOC is not taken as a millisecond clock
        (default 2).

    Attributes
    ----------
    calibrated : bool
        True once ``calibration`` intervals were seen.
    cycle : float
        The robot's cycle (s): ``nominal_cycle`` until calibrated, then the measured one.
    unit : float
        Seconds per IPOC unit (1 ms unless the calibration found otherwise).
    source : str
        ``"IPOC (ms)"`` or ``"arrival times"`` once calibrated, else ``"uncalibrated"``.
    arrival_ratio : tuple of float or None
        The smallest and the median ``r`` of the calibration (None before): far from 1 means
        the datagrams do not come at the pace their IPOC says.
    """

    def __init__(self, nominal_cycle: float, calibration: int = 25, mismatch: float = 2.0):
        self.nominal_cycle = float(nominal_cycle)
        self.calibration = int(calibration)
        self.mismatch = float(mismatch)
        self.calibrated = False
        self.cycle = self.nominal_cycle
        self.unit = 1e-3
        self.source = "uncalibrated"
        self.arrival_ratio = None
        self.ipoc0 = None
        self._last = None
        self._d_ipoc: list[int] = []
        self._d_arrival: list[float] = []

    def start(self, ipoc: int, t_arrival: float) -> None:
        """Take the session's first datagram: robot time 0 at ``ipoc``.

        Parameters
        ----------
        ipoc : int
            IPOC of the first datagram of the session.
        t_arrival : float
            Its arrival time (s, any clock that the later ``update`` calls use too).
        """
        self.ipoc0 = int(ipoc)
        self._last = (int(ipoc), float(t_arrival))

    def update(self, ipoc: int, t_arrival: float) -> bool:
        """Record one more datagram (IPOC increasing); return True when this one calibrated.

        Parameters
        ----------
        ipoc : int
            Its IPOC, larger than the previous one's.
        t_arrival : float
            Its arrival time (s, same clock as :meth:`start`; a kernel time stamp is best).

        Returns
        -------
        bool
            True exactly once: at the datagram that completes the calibration.
        """
        if self._last is None:
            self.start(ipoc, t_arrival)
            return False
        last_ipoc, last_t = self._last
        self._last = (int(ipoc), float(t_arrival))
        if self.calibrated or ipoc <= last_ipoc:
            return False
        self._d_ipoc.append(int(ipoc) - last_ipoc)
        self._d_arrival.append(float(t_arrival) - last_t)
        if len(self._d_ipoc) < self.calibration:
            return False
        d_ipoc = np.array(self._d_ipoc, dtype=float)
        per_unit = np.array(self._d_arrival) / d_ipoc  # s per IPOC unit, interval by interval
        r_min, r_med = float(np.min(per_unit)) / 1e-3, float(np.median(per_unit)) / 1e-3
        self.arrival_ratio = (r_min, r_med)
        k = self.mismatch
        ipoc_cycle = float(np.median(d_ipoc)) * 1e-3
        slow = ipoc_cycle * k <= self.nominal_cycle and r_med >= k
        fast = ipoc_cycle >= k * self.nominal_cycle and r_med <= 1.0 / k
        if slow or fast:
            self.unit, self.source = max(float(np.median(per_unit)), 1e-9), "arrival times"
        else:
            self.unit, self.source = 1e-3, "IPOC (ms)"
        self.cycle = float(np.median(d_ipoc)) * self.unit
        self.calibrated = True
        return True

    def time(self, ipoc: int) -> float:
        """Robot time (s) of a datagram since the session's first one.

        Parameters
        ----------
        ipoc : int
            The datagram's IPOC.

        Returns
        -------
        float
            ``(ipoc - ipoc0) * unit``; 0 before :meth:`start`.
        """
        return 0.0 if self.ipoc0 is None else (int(ipoc) - self.ipoc0) * self.unit


class Trigger:
    """Hands a periodic job from the server thread to a worker thread, never blocking the server.

    The server calls :meth:`fire` at each tick of the job's period; a worker blocked in
    :meth:`take` gets the item. A tick that finds the worker still busy with the previous one
    (or the previous item not taken yet) is skipped and counted in ``overruns``: the worker then
    works on the next tick, and whatever it integrates must use the measured time between the
    items it got.

    Attributes
    ----------
    fired : int
        Items handed over.
    overruns : int
        Ticks skipped because the worker was busy.
    """

    def __init__(self):
        self._cv = threading.Condition()
        self._item = None
        self._busy = False
        self.fired = 0
        self.overruns = 0

    def fire(self, item) -> bool:
        """Offer ``item`` to the worker (server thread); False when skipped as an overrun.

        Parameters
        ----------
        item : object
            What the worker works on (a snapshot); not None.

        Returns
        -------
        bool
            True when handed over, False when the worker was busy (counted in ``overruns``).
        """
        with self._cv:
            if self._busy or self._item is not None:
                self.overruns += 1
                return False
            self._item = item
            self.fired += 1
            self._cv.notify()
            return True

    def take(self, timeout: float):
        """Wait up to ``timeout`` s for an item (worker thread); the worker is busy until
        :meth:`done`.

        Parameters
        ----------
        timeout : float
            Longest wait (s).

        Returns
        -------
        object or None
            The item, or None when none came in time.
        """
        with self._cv:
            if self._item is None:
                self._cv.wait(timeout)
            item, self._item = self._item, None
            self._busy = item is not None
            return item

    def done(self) -> None:
        """The worker finished the item it took: the next tick is handed over."""
        with self._cv:
            self._busy = False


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
