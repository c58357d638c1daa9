"""The measured pose noise of the Sec. 11 twin's camera: the joint Kalman observer's default
measurement noise (:mod:`smcvs.control.observer`, eqs. O1 and O4), used by
:meth:`smcvs.scenarios.experiment.ExperimentScenario.derivative_kwargs` (and importable from
:mod:`smcvs.scenarios.experiment`). Pose error ``e`` in m and rad.
"""

from __future__ import annotations

import numpy as np

__all__ = ["OBSERVER_POSE_NOISE", "OBSERVER_POSE_STD", "OBSERVER_POSE_CORRELATION",
           "OBSERVER_POSE_COVARIANCE", "OBSERVER_POINT_NOISE"]

#: The observer's ``r`` on the PBVS tasks: the standard deviation of each component of the
#: measured ``e`` (m, rad) on still frames of the twin at 0.25 px of centroid noise (the
#: square of 0.17 m at 0.5 m, Fu = 710 px): 3 mm across and 0.4 mm along the optical axis,
#: 6 mrad of tilt and 0.7 mrad about the axis (measured: ``e_raw - e_true`` of a still
#: positioning run, 3.1-3.3 / 0.38 mm and 6.1-6.4 / 0.74 mrad); a fixed choice at every noise
#: level. On the IBVS task one value for the normalized coordinates, 0.25 px / 710 px.
OBSERVER_POSE_NOISE = (3e-3, 3e-3, 0.4e-3, 6e-3, 6e-3, 0.7e-3)
#: The same pose noise as a covariance, the observer's default ``R`` on the PBVS tasks (eq. O4
#: of :mod:`smcvs.control.observer`): the components are not independent. A planar target's
#: IPPE pose trades a lateral translation for a tilt (the image of the square moves the same
#: either way), so ``e_x`` and ``e_theta_y``, ``e_y`` and ``e_theta_x`` are correlated at
#: -/+0.9996 and their well-measured combinations (``e_x`` + 0.51 m ``e_theta_y``: where the
#: square's centre is) have a noise of 0.08 mm, 40 x below each component's. Measured as
#: ``OBSERVER_POSE_NOISE`` was, at 0.25 px (``e_raw - e_true`` over the last 30 s of the
#: positioning twin, noise seeds 100-115, 4,784 frames): the standard deviations
#: :data:`OBSERVER_POSE_STD`, the correlations :data:`OBSERVER_POSE_CORRELATION` (the others
#: below 0.06 in magnitude, set to 0). The ratio of the pair (0.51 m) is the target's distance:
#: for another geometry, measure again (``derivative_options = {R = ...}``, or ``r`` for
#: independent components).
OBSERVER_POSE_STD = (3.17e-3, 3.04e-3, 0.374e-3, 5.92e-3, 6.17e-3, 0.717e-3)
OBSERVER_POSE_CORRELATION = {(0, 4): -0.9996, (1, 3): 0.9996}


def _pose_covariance() -> tuple:
    c = np.eye(6)
    for (i, j), rho in OBSERVER_POSE_CORRELATION.items():
        c[i, j] = c[j, i] = rho
    d = np.diag(OBSERVER_POSE_STD)
    return tuple(map(tuple, d @ c @ d))


#: :data:`OBSERVER_POSE_STD` and :data:`OBSERVER_POSE_CORRELATION` as a 6 x 6 covariance.
OBSERVER_POSE_COVARIANCE = _pose_covariance()
OBSERVER_POINT_NOISE = 0.25 / 710.0
