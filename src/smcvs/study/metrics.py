"""Summary metrics of a run (the fields of ``summary.json``)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["path_deviation", "summarize"]


def path_deviation(points) -> float:
    """Largest distance (m) of a 3-D path from the straight segment between its end points.

    For PBVS the ideal camera path is that straight line (Sec. 9.2, Fig. 2): this measures how
    far a run strays from it.

    Parameters
    ----------
    points : array_like (N, 3)
        The path's positions (m), in order, e.g. the camera positions ``result.camera[:, :3]``.

    Returns
    -------
    float
        The largest distance of a point from the segment joining the first and last points
        (m); 0 for fewer than two points, the largest distance from the start when both ends
        coincide.
    """
    P = np.asarray(points, dtype=float)
    if len(P) < 2:
        return 0.0
    a, b = P[0], P[-1]
    ab = b - a
    L2 = float(ab @ ab)
    if L2 == 0.0:
        return float(np.linalg.norm(P - a, axis=1).max())
    s = np.clip((P - a) @ ab / L2, 0.0, 1.0)
    return math.sqrt(float(_sum_of_squares(P - (a + s[:, None] * ab)).max()))


def _sum_of_squares(x, start: int = 0, stop: int | None = None) -> np.ndarray:
    """``sum_j x[:, j]^2`` over the columns ``start:stop`` of an ``(N, m)`` array: the floats
    of ``np.add.reduce(x * x, axis=1)``, and so of the squared ``np.linalg.norm(x, axis=1)``.

    NumPy adds a row of fewer than 8 entries in order (its pairwise sum starts at 8), so for
    such rows the columns are added in order here, about 4x faster on long runs because it never
    reduces along the short axis; wider rows (IBVS: 8 point coordinates) are left to NumPy."""
    stop = x.shape[1] if stop is None else stop
    if stop - start >= 8:
        y = x[:, start:stop]
        return np.add.reduce(y * y, axis=1)
    s = x[:, start] * x[:, start]
    for j in range(start + 1, stop):
        s += x[:, j] * x[:, j]
    return s


def _max_norm(sq) -> float:
    """``max_k sqrt(sq_k)``, as ``sqrt(max_k sq_k)`` (the same float: the square root is
    correctly rounded and monotone); NaN for no samples or when one is NaN."""
    return math.sqrt(float(np.max(sq))) if len(sq) else math.nan


def _abs_max(x) -> float:
    """``max |x|`` over every entry (the max of the rows' max); NaN for no samples."""
    return float(np.abs(x).max()) if len(x) else math.nan


def summarize(result, setup, robot) -> dict:
    """The run's ``summary.json`` content.

    Parameters
    ----------
    result : SimResult
        The recorded run (:class:`smcvs.sim.loop.SimResult`), one row a sample.
    setup : RunSetup
        What the run was built from (:class:`smcvs.scenarios.paper.RunSetup`, or a setup with
        the same ``scenario``, ``controller_name`` and ``parameters``): the scenario's
        ``ts``, ``duration`` and name, and ``parameters["u_plus"]`` for the eq. 41 band.
    robot : KukaKR6R900
        The true robot, for the joint position and speed limits
        (``within_limits``, ``within_speed_limits``).

    Returns
    -------
    dict
        JSON-ready fields: the run's identity (``controller``, ``scenario``, ``ts``,
        ``duration``, ``errors``, ``status``, ``message``), its length (``steps``,
        ``simulated_time``), the error metrics below, the eq. 41 chattering band
        ``ts * u_plus`` of an SMC (None for a continuous law), the limit checks, the largest
        joint speed, ``wall_time`` and ``parameters``.

    Notes
    -----
    ``max_error_norm`` is the max over time of ``||e||`` (6-vector, mixed m and rad, as in
    Figs. 10-12); ``max_translation_error`` / ``max_rotation_error`` the max norms of its
    translation / rotation halves; ``phi_band`` the max over components of ``max |phi_i|``
    over the last quarter of the run; ``path_deviation`` the largest distance of the camera
    from the segment joining its first and last positions; ``engine`` the loop that produced
    the run (``result.extra["engine"]``, ``"reference"`` when unset).
    """
    sc = setup.scenario
    e = result.e
    # ||e|| and its halves from the squared sums (the floats of np.linalg.norm(..., axis=1))
    st = _sum_of_squares(e, 0, 3) if len(e) else np.zeros(0)
    sr = _sum_of_squares(e, 3) if len(e) else np.zeros(0)
    s6 = _sum_of_squares(e) if len(e) else np.zeros(0)
    quarter = max(1, len(result.t) // 4)
    # one vectorised check of every sample (a loop over 15,000 rows took 0.7 s of `smcvs run`)
    q_ok = robot.within_limits(result.q) if len(result.q) else True
    qd_ok = robot.within_speed_limits(result.qd) if len(result.qd) else True
    out = {
        "controller": setup.controller_name,
        "scenario": sc.name,
        "ts": sc.ts,
        "duration": sc.duration,
        "errors": setup.parameters.get("errors", {}),
        "status": result.status,
        "message": result.message,
        "steps": int(len(result.t)),
        "simulated_time": float(len(result.t) * sc.ts),
        "max_error_norm": _max_norm(s6),
        "max_translation_error": _max_norm(st),
        "max_rotation_error": _max_norm(sr),
        "max_abs_translation_component": _abs_max(e[:, :3]),
        "initial_error_norm": math.sqrt(s6[0]) if len(s6) else math.nan,
        "final_error_norm": math.sqrt(s6[-1]) if len(s6) else math.nan,
        "phi_band": _abs_max(result.phi[-quarter:]) if len(e) else math.nan,
        "chattering_band_eq41": sc.ts * setup.parameters["u_plus"]
        if setup.controller_name.startswith("smc") else None,
        "path_deviation": path_deviation(result.camera[:, :3]),
        "joint_limits_respected": q_ok,
        "joint_speed_limits_respected": qd_ok,
        "max_joint_speed": _abs_max(result.qd) if len(e) else math.nan,
        "wall_time": result.wall_time,
        "engine": result.extra.get("engine", "reference"),
        "parameters": setup.parameters,
    }
    return out
