"""The measurement noise of a still camera's pose, as the joint Kalman observer's ``R``.

The observer of :mod:`smcvs.control.observer` (``derivative = "observer"``, eqs. O1-O4) needs
the covariance ``R`` of the measured PBVS error ``e`` (eq. 58: ``[c*t_c, thetau(c*R_c)]`` of
``C*_M_C = C*_M_O inv(C_M_O)``). The defaults of :mod:`smcvs.scenarios.observer_noise` were
measured on the Sec. 11 twin's camera; a real cell's camera, lens, lighting and target differ,
and its ``R`` is measured the same way: with the robot and the target still, the spread of
``e`` over many frames.

:func:`measure_pose_noise` takes the poses ``C_M_O`` of those frames (from
:func:`smcvs.vision.offline.poses_from_frames` or a pose CSV) and the task's desired pose
``C*_M_O`` and returns a :class:`PoseNoise`: the sample mean and covariance of ``e``, the
standard deviations and correlations, and a check that nothing moved (the spread of
successive differences, which a slow drift leaves out, beside the spread about the mean).
``PoseNoise.to_toml()`` is a ``--config`` file for ``smcvs run`` and ``smcvs servo``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..spatial import inv
from .pbvs import FeaturePBVS

__all__ = ["PoseNoise", "measure_pose_noise", "pose_errors", "MIN_POSES", "DRIFT_RATIO",
           "OUTLIER_SIGMAS", "E_NAMES"]

#: Fewest accepted poses :func:`measure_pose_noise` takes: with ``n`` samples a standard
#: deviation's relative standard error is about ``1 / sqrt(2 (n - 1))`` (10 % at 50).
MIN_POSES = 50
#: A component whose spread about the mean exceeds ``DRIFT_RATIO`` times the spread of its
#: successive differences (over sqrt 2) did not stay still: the two agree for white noise
#: (ratio 1 +- ~2 / sqrt(n)), a drift or a slow motion adds to the first only.
DRIFT_RATIO = 1.5
#: A pose whose ``e`` is more than ``OUTLIER_SIGMAS`` robust standard deviations (1.4826 x the
#: median absolute deviation) from the median in some component is an outlier: a wrong
#: detection or the other solution of a planar target's pose (IPPE's flip). Gaussian noise
#: puts one there in about 10^9 samples.
OUTLIER_SIGMAS = 6.0
#: The components of ``e`` (eq. 58), in order: translation (m), then ``thetau`` (rad).
E_NAMES = ("e_x", "e_y", "e_z", "e_thetaux", "e_thetauy", "e_thetauz")


def pose_errors(cMo, csMo) -> np.ndarray:
    """The PBVS error ``e`` (eq. 58) of each pose: ``thetau`` and ``t`` of ``C*_M_O inv(C_M_O)``.

    Parameters
    ----------
    cMo : array_like, shape (n, 4, 4)
        Measured object poses in the camera frame.
    csMo : array_like, shape (4, 4)
        The task's desired object pose in the desired camera frame.

    Returns
    -------
    ndarray, shape (n, 6)
        ``[c*t_c (m), thetau (rad)]`` per pose, as :class:`smcvs.vision.pbvs.FeaturePBVS`
        computes it in the servo loop (:class:`smcvs.scenarios.servo.PBVSServoController`).

    Raises
    ------
    smcvs.errors.ParameterError
        If a shape is wrong or a pose is not a finite homogeneous transform.
    """
    cMo = np.asarray(cMo, dtype=float)
    if cMo.ndim != 3 or cMo.shape[1:] != (4, 4):
        raise ParameterError("cMo", f"shape {cMo.shape}", "must be (n, 4, 4) poses")
    csMo = np.asarray(csMo, dtype=float)
    if csMo.shape != (4, 4) or not np.all(np.isfinite(csMo)):
        raise ParameterError("csMo", csMo.tolist(), "must be a finite 4 x 4 transform")
    out = np.empty((len(cMo), 6))
    for k, M in enumerate(cMo):
        if not np.all(np.isfinite(M)):
            raise ParameterError("cMo", f"pose {k}", "is not finite")
        out[k] = FeaturePBVS(csMo @ inv(M)).error()
    return out


@dataclass(frozen=True)
class PoseNoise:
    """The measured noise of ``e`` (m, rad), from :func:`measure_pose_noise`.

    Parameters
    ----------
    n : int
        Poses used.
    mean : ndarray (6,)
        Mean ``e``: where the still camera is (not noise).
    R : ndarray (6, 6)
        Sample covariance of ``e`` (``ddof = 1``): the observer's ``R`` (eq. O4).
    std : ndarray (6,)
        Standard deviations ``sqrt(diag R)``.
    correlation : ndarray (6, 6)
        ``R`` scaled to unit diagonal.
    std_successive : ndarray (6,)
        ``sqrt(mean(diff(e)^2) / 2)``: the same standard deviations for white noise, blind to
        a slow drift.
    drifting : tuple of str
        The components whose ``std / std_successive > DRIFT_RATIO`` (the camera or the target
        moved, or the noise is not white): empty when the recording was still.
    outliers : tuple of int
        Positions (in the poses given) more than :data:`OUTLIER_SIGMAS` robust standard
        deviations from the median: kept in ``R`` (nothing is dropped silently), reported so
        that the recording can be checked and cut.
    """

    n: int
    mean: np.ndarray
    R: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    std_successive: np.ndarray
    drifting: tuple
    outliers: tuple = ()

    def to_toml(self, comment: str = "") -> str:
        """The scenario overrides ``derivative = "observer"`` and ``derivative_options.R``.

        Only top-level keys (``R`` in an inline table), so that the text can be put before
        another overrides file's (``smcvs calibrate pose-noise --config``).

        Parameters
        ----------
        comment : str, optional
            Lines put first, each as a TOML comment (the source of the measurement).

        Returns
        -------
        str
            TOML text for ``smcvs run --config`` and ``smcvs servo --config``; ``R`` is
            written with ``repr`` (read back exactly).
        """
        lines = [f"# {c}" for c in comment.splitlines()]
        lines.append(f"# pose noise of e (eq. 58) from {self.n} poses, std (m, rad): "
                     + ", ".join(f"{n} {s:.3g}" for n, s in zip(E_NAMES, self.std)))
        strong = [(i, j, self.correlation[i, j]) for i in range(6) for j in range(i + 1, 6)
                  if abs(self.correlation[i, j]) >= 0.5]
        if strong:
            lines.append("# correlations of 0.5 or more: " + ", ".join(
                f"{E_NAMES[i]}/{E_NAMES[j]} {c:+.4f}" for i, j, c in strong))
        if self.drifting:
            lines.append("# WARNING: not still (spread about the mean > "
                         f"{DRIFT_RATIO} x that of successive differences): "
                         + ", ".join(self.drifting))
        if self.outliers:
            lines.append(f"# WARNING: {len(self.outliers)} outlier pose(s) (over "
                         f"{OUTLIER_SIGMAS:g} robust sigmas), kept in R: positions "
                         + ", ".join(map(str, self.outliers[:20]))
                         + (", ..." if len(self.outliers) > 20 else ""))
        lines += ['derivative = "observer"', "derivative_options = { R = ["]
        lines += ["    [" + ", ".join(repr(float(v)) for v in row) + "]," for row in self.R]
        lines.append("] }")
        return "\n".join(lines) + "\n"


def measure_pose_noise(cMo, csMo) -> PoseNoise:
    """The noise of the measured PBVS error ``e`` over poses of a still camera and target.

    Parameters
    ----------
    cMo : array_like, shape (n, 4, 4)
        Object poses in the camera frame, in capture order (the drift check uses the order),
        at least :data:`MIN_POSES` of them.
    csMo : array_like, shape (4, 4)
        The desired object pose of the task whose observer gets ``R``; ``e`` (and so ``R``)
        depends on it, since ``C*_M_C = C*_M_O inv(C_M_O)`` rotates the camera's noise.

    Returns
    -------
    PoseNoise

    Raises
    ------
    smcvs.errors.ParameterError
        If there are fewer than :data:`MIN_POSES` poses, a pose is malformed, or the
        covariance is not positive definite (poses that do not vary: the observer needs a
        symmetric positive-definite ``R``).
    """
    e = pose_errors(cMo, csMo)
    n = len(e)
    if n < MIN_POSES:
        raise ParameterError("cMo", f"{n} poses", f"needs at least {MIN_POSES} poses of a "
                             "still camera and target")
    mean = e.mean(axis=0)
    R = np.cov(e, rowvar=False, ddof=1)
    R = 0.5 * (R + R.T)
    lam = np.linalg.eigvalsh(R)
    if not lam[0] > 1e-12 * max(lam[-1], np.finfo(float).tiny):
        raise ParameterError("cMo", f"{n} poses", "the covariance of e is not positive "
                             f"definite (eigenvalues {lam.tolist()}): the poses do not vary "
                             "in every direction (identical or rounded poses?)")
    std = np.sqrt(np.diag(R))
    corr = R / np.outer(std, std)
    np.fill_diagonal(corr, 1.0)
    std_succ = np.sqrt(np.mean(np.diff(e, axis=0) ** 2, axis=0) / 2.0)
    drifting = tuple(name for name, a, b in zip(E_NAMES, std, std_succ) if a > DRIFT_RATIO * b)
    med = np.median(e, axis=0)
    robust = 1.4826 * np.median(np.abs(e - med), axis=0)
    far = np.abs(e - med) > OUTLIER_SIGMAS * np.maximum(robust, np.finfo(float).tiny)
    outliers = tuple(int(k) for k in np.flatnonzero(far.any(axis=1)))
    return PoseNoise(n=n, mean=mean, R=R, std=std, correlation=corr, std_successive=std_succ,
                     drifting=drifting, outliers=outliers)
