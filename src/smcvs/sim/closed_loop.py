"""The one skeleton of every simulated closed loop: a steppable loop, its statuses and a recorder.

Shaped like SciPy's ``OdeSolver``: a :class:`ClosedLoop` is advanced by its public
:meth:`~ClosedLoop.step` (one sample, or one server tick of the multi-rate loop) over a private
``_step`` that each loop implements; it keeps an explicit ``status`` (``'running'`` until it
ends, then one of :data:`STATUSES`), the ``reason`` and ``message`` of a stop, and counters
(``k``, the samples taken). :meth:`~ClosedLoop.run` steps until the end and times it. What is
recorded lives in a :class:`Recorder`: preallocated arrays, one row a sample, and their
truncation when a run stops early.

The loops built on it:

* :func:`smcvs.sim.loop.simulate` (kinematic plant, eqs. 7-9) and
  :func:`smcvs.sim.dynamic_loop.simulate_dynamic` (torque plant, eq. 50): one
  :class:`~smcvs.sim.loop.FixedStepLoop`, two actuations;
* :func:`smcvs.sim.multirate.simulate_multirate` (server, control and vision threads);
* :func:`smcvs.sim.integrators.simulate_controller` and
  :func:`smcvs.sim.manipulator.simulate_torque_plant` (the lecture's sampled controllers).

Every stop has a reason (:data:`STOP_REASONS`) that maps to a status; the compiled fast path
(:data:`smcvs.sim.fast.STATUS_CODES`) maps its kernel's status codes through the same table.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from ..errors import SimulationError

__all__ = ["STATUS_TABLE", "STATUSES", "FIXED_STEP_STATUSES", "STOP_REASONS", "Stop", "Recorder",
           "ClosedLoop", "state_stop", "jacobian_stop", "stop_message"]

#: How a run ends (``SimResult.status``), with what each status means.
STATUS_TABLE = {
    "ok": "the run went its full length",
    "non-finite": "the state, the command or the plant's integration became non-finite",
    "singular": "the controller's inverse met a singular J_s (SingularityError)",
    "left-workspace": "the arm reached a singular configuration or a joint speed beyond "
                      "speed_factor times its limit (the target is out of reach)",
    "tracking-lost": "the vision thread lost the dots or the pose (multi-rate loop)",
}
#: Every status, in the order of :data:`STATUS_TABLE`.
STATUSES = tuple(STATUS_TABLE)
#: The statuses of the fixed-step loops (no vision thread).
FIXED_STEP_STATUSES = STATUSES[:4]
#: Why a run stopped -> its status.
STOP_REASONS = {
    "non-finite-state": "non-finite",
    "non-finite-command": "non-finite",
    "non-finite-plant": "non-finite",
    "singular-jacobian": "singular",
    "singular-configuration": "left-workspace",
    "joint-speed": "left-workspace",
    "tracking-lost": "tracking-lost",
}


class Stop(NamedTuple):
    """Why a step ended the run.

    Parameters
    ----------
    reason : str
        A key of :data:`STOP_REASONS`.
    message : str
        What happened, with the time.
    recorded : bool, optional
        True when the stopping sample was recorded before the stop (it is kept); default False.
    """

    reason: str
    message: str
    recorded: bool = False


def stop_message(reason: str, t: float, qd=None, qd_max=None, speed_factor: float = 2.0,
                 J=None) -> str:
    """The message of a fixed-step loop's stop at ``t`` (the reference's and the fast path's).

    Parameters
    ----------
    reason : str
        ``'non-finite-state'``, ``'non-finite-command'``, ``'joint-speed'`` or
        ``'singular-configuration'``.
    t : float
        Time of the sample (s).
    qd : ndarray, shape (n,), optional
        Joint velocities (rad/s), for ``'joint-speed'``.
    qd_max : ndarray, shape (n,), optional
        Joint speed limits (rad/s), for ``'joint-speed'``.
    speed_factor : float, optional
        The multiple of ``qd_max`` exceeded, for ``'joint-speed'``; default 2.
    J : ndarray, shape (m, n), optional
        The true ``J_s``, for ``'singular-configuration'``.

    Returns
    -------
    str
        What happened, with the time (``t`` to 0.1 ms) and the numbers.
    """
    if reason == "non-finite-state":
        return f"non-finite joint state at t = {t:.4f} s"
    if reason == "non-finite-command":
        return f"non-finite command at t = {t:.4f} s"
    if reason == "joint-speed":
        j = int(np.argmax(np.abs(qd) / (speed_factor * qd_max)))
        return (f"t = {t:.4f} s: joint {j + 1} speed {abs(qd[j]):.3g} rad/s exceeds "
                f"{speed_factor:g} x its limit {qd_max[j]:.3g} rad/s (target out of reach)")
    sv = np.linalg.svd(J, compute_uv=False)
    return f"singular configuration at t = {t:.4f} s (sigma ratio {sv[-1] / sv[0]:.2e})"


def state_stop(t, q, qd, qdd, qd_max, speed_factor) -> Stop | None:
    """The stop due to the joint state at ``t``, or None.

    Parameters
    ----------
    t : float
        Time of the sample (s).
    q, qd, qdd : ndarray, shape (n,)
        Joint positions (rad), velocities (rad/s) and accelerations (rad/s^2).
    qd_max : ndarray, shape (n,), or None
        Joint speed limits (rad/s); None: no speed check.
    speed_factor : float
        Multiple of ``qd_max`` beyond which the target counts as out of reach.

    Returns
    -------
    Stop or None
        ``non-finite-state`` when the state is not finite, ``joint-speed`` when a joint is
        faster than ``speed_factor * qd_max``; None otherwise.
    """
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        return Stop("non-finite-state", stop_message("non-finite-state", t))
    if qd_max is not None and np.any(np.abs(qd) / (speed_factor * qd_max) > 1.0):
        return Stop("joint-speed", stop_message("joint-speed", t, qd, qd_max, speed_factor))
    return None


def jacobian_stop(t, J, min_sigma_ratio) -> Stop | None:
    """The stop due to a singular true ``J_s`` (the arm left its workspace), or None.

    Parameters
    ----------
    t : float
        Time of the sample (s).
    J : ndarray, shape (m, n)
        The true task Jacobian.
    min_sigma_ratio : float
        Smallest accepted ``sigma_min / sigma_max``.

    Returns
    -------
    Stop or None
        ``singular-configuration`` when ``sigma_min < min_sigma_ratio * sigma_max``.
    """
    sv = np.linalg.svd(J, compute_uv=False)
    if sv[-1] < min_sigma_ratio * sv[0]:
        return Stop("singular-configuration", stop_message("singular-configuration", t, J=J))
    return None


class Recorder:
    """Preallocated signals, one row a sample, with the truncation of a run that stopped early.

    Parameters
    ----------
    rows : int
        Rows to allocate: the most samples the run can record.
    shapes : dict of str to int, tuple or None
        Signal name -> shape of one row (an int is a vector width, ``()`` a scalar); None: the
        shape of the first value written (the array is allocated then).
    fill : float, optional
        Value of the rows not written (default NaN).

    Examples
    --------
    >>> rec = Recorder(3, {"t": (), "q": 2})
    >>> rec.append(t=0.0, q=[1.0, 2.0])
    >>> rec.truncated()["q"].shape
    (1, 2)
    """

    def __init__(self, rows: int, shapes: dict, fill: float = np.nan):
        self.capacity = int(rows)
        self.fill = fill
        self.n = 0
        self._shapes = dict(shapes)
        self._arrays = {}
        for key, shape in self._shapes.items():
            if shape is not None:
                self._arrays[key] = self._alloc(shape)

    def _alloc(self, shape) -> np.ndarray:
        shape = (int(shape),) if isinstance(shape, (int, np.integer)) else tuple(shape)
        return np.full((self.capacity, *shape), self.fill)

    def __getitem__(self, key: str) -> np.ndarray:
        """The whole preallocated array of ``key`` (rows beyond the written ones hold ``fill``)."""
        return self._arrays[key]

    def write(self, k: int, **values) -> None:
        """Write row ``k`` of the named signals (and count ``k + 1`` rows as written).

        Parameters
        ----------
        k : int
            Row index, ``0 <= k < rows``.
        **values
            Signal name -> value of that row.
        """
        for key, val in values.items():
            arr = self._arrays.get(key)
            if arr is None:
                val = np.asarray(val, dtype=float)
                arr = self._arrays[key] = self._alloc(val.shape)
            arr[k] = val
        self.n = max(self.n, k + 1)

    def append(self, **values) -> None:
        """Write the next row (``write(n, ...)``).

        Parameters
        ----------
        **values
            Signal name -> value of the new row.
        """
        self.write(self.n, **values)

    def truncated(self, k: int | None = None) -> dict:
        """The first ``k`` rows of every signal (default: the rows written).

        Parameters
        ----------
        k : int, optional
            How many rows to keep; default the number written.

        Returns
        -------
        dict of str to ndarray
            Views of the first ``k`` rows, in the order of ``shapes``.
        """
        k = self.n if k is None else int(k)
        return {key: self._arrays[key][:k] for key in self._shapes if key in self._arrays}


class ClosedLoop:
    """Base of the steppable closed loops (``OdeSolver``-like).

    A loop runs ``n_steps`` steps; a subclass implements ``_step(k)``, which takes step ``k``
    (recording it) and returns None, or returns a :class:`Stop`, and ``result()``.

    Parameters
    ----------
    n_steps : int
        Steps of a full-length run (>= 0).
    progress : callable, optional
        Called as ``progress(k, n_steps)`` after each step ``k`` with ``k % progress_every == 0``.
    progress_every : int, optional
        Default 500.

    Attributes
    ----------
    status : str
        ``'running'``, then one of :data:`STATUSES`.
    reason : str
        The key of :data:`STOP_REASONS` of a stop; empty otherwise.
    message : str
        Why the run stopped, with the time; empty for ``'ok'``.
    k : int
        Steps taken (recorded samples, counting a recorded stopping sample).
    wall_time : float
        Wall-clock time spent in :meth:`run` (s).
    """

    def __init__(self, n_steps: int, progress=None, progress_every: int = 500):
        self.n_steps = int(n_steps)
        self.k = 0
        self.status = "running" if self.n_steps > 0 else "ok"
        self.reason = ""
        self.message = ""
        self.wall_time = 0.0
        self._progress = progress
        self._every = int(progress_every)

    @property
    def counters(self) -> dict:
        """What the loop has done so far: ``{"steps": k}`` (loops add their own counts)."""
        return {"steps": self.k}

    def _step(self, k: int) -> Stop | None:
        raise NotImplementedError

    def step(self) -> str | None:
        """Take one step.

        Returns
        -------
        str or None
            The stop message when this step ended the run early, else None.

        Raises
        ------
        SimulationError
            If the loop has already finished.
        """
        if self.status != "running":
            raise SimulationError(f"the loop has finished (status {self.status!r})")
        k = self.k
        stop = self._step(k)
        if stop is not None:
            self.status = STOP_REASONS[stop.reason]
            self.reason, self.message = stop.reason, stop.message
            if stop.recorded:
                self.k += 1
            return self.message
        if self._progress is not None and k % self._every == 0:
            self._progress(k, self.n_steps)
        self.k += 1
        if self.k >= self.n_steps:
            self.status = "ok"
        return None

    def run(self):
        """Step until the run ends, then return :meth:`result`.

        Returns
        -------
        object
            What the loop's ``result()`` returns (a :class:`~smcvs.sim.loop.SimResult` for the
            visual-servoing loops).
        """
        start = time.perf_counter()
        while self.status == "running":
            self.step()
        self.wall_time = time.perf_counter() - start
        return self.result()

    def result(self):
        """The recorded run (implemented by each loop)."""
        raise NotImplementedError
