"""Derivative estimation for e' and e'' (Secs. 7.1 and 11.1 vii).

The paper's experiments low-pass the pose-estimation signal with a discrete first-order IIR
filter (pole 0.4) and then differentiate it by backward Euler. Both pieces are reusable,
stateful, allocation-light objects with ``reset()`` and ``update(x) -> y``.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_vector, positive
from ..errors import ParameterError

__all__ = ["LowPassIIR", "BackwardEuler", "DerivativeEstimator"]


class LowPassIIR:
    """First-order low-pass IIR filter ``y_k = p y_{k-1} + (1 - p) x_k`` (unit DC gain).

    Parameters
    ----------
    pole : float
        Pole ``p`` in [0, 1); 0 is no filtering. Sec. 11.1 vii uses 0.4.

    Notes
    -----
    The filter starts at its first input (no start-up transient from zero).
    """

    def __init__(self, pole: float = 0.4):
        p = float(pole)
        if not (0.0 <= p < 1.0):
            raise ParameterError("pole", pole, "must be in [0, 1)")
        self.pole = p
        self._y = None

    def reset(self):
        """Forget the filter state: the next :meth:`update` restarts at its input."""
        self._y = None

    def update(self, x) -> np.ndarray:
        """Filter one sample.

        Parameters
        ----------
        x : array_like, shape (m,)
            New input sample ``x_k``; its length must stay the same between resets.

        Returns
        -------
        ndarray, shape (m,)
            Filtered output ``y_k`` (a copy of the state; ``y_0 = x_0``).
        """
        x = as_vector("x", x)
        if self._y is None:
            self._y = x.copy()
        else:
            self._y *= self.pole
            self._y += (1.0 - self.pole) * x
        return self._y.copy()


class BackwardEuler:
    """Backward-Euler derivative ``(x_k - x_{k-1}) / Ts``; returns zero at the first sample.

    Parameters
    ----------
    ts : float
        Sampling time ``Ts`` (s, > 0) between successive calls of :meth:`update`.
    """

    def __init__(self, ts: float):
        self.ts = positive("ts", ts)
        self._prev = None

    def reset(self):
        """Forget the previous sample: the next :meth:`update` returns zero."""
        self._prev = None

    def update(self, x) -> np.ndarray:
        """Differentiate one sample.

        Parameters
        ----------
        x : array_like, shape (m,)
            New sample ``x_k``; its length must stay the same between resets.

        Returns
        -------
        ndarray, shape (m,)
            ``(x_k - x_{k-1}) / Ts``, or zeros at the first sample after construction or
            :meth:`reset`.
        """
        x = as_vector("x", x)
        d = np.zeros_like(x) if self._prev is None else (x - self._prev) / self.ts
        self._prev = x.copy()
        return d


class DerivativeEstimator:
    """e, e' and e'' from samples of e: optional IIR filter, then backward Euler twice.

    :meth:`update` returns the tuple ``(e_filtered, e_dot, e_ddot)``.

    Parameters
    ----------
    ts : float
        Sampling time (s, > 0) between successive samples of ``e``.
    pole : float, optional
        Pole of :class:`LowPassIIR` applied to ``e`` first (Sec. 11.1 vii uses 0.4);
        ``None`` (default) or 0 for no filter.
    """

    def __init__(self, ts: float, pole: float | None = None):
        self.filter = LowPassIIR(pole) if pole else None
        self.d1 = BackwardEuler(ts)
        self.d2 = BackwardEuler(ts)

    def reset(self):
        """Reset the filter and both differentiators (the next sample starts afresh)."""
        for part in (self.filter, self.d1, self.d2):
            if part is not None:
                part.reset()

    def update(self, e):
        """Process one sample of the task error.

        Parameters
        ----------
        e : array_like, shape (m,)
            Sample ``e_k`` of the task error (e.g. from pose estimation).

        Returns
        -------
        e_filtered : ndarray, shape (m,)
            ``e_k`` after the low-pass filter (``e_k`` itself without one).
        e_dot : ndarray, shape (m,)
            Backward-Euler derivative of ``e_filtered``; zero at the first sample.
        e_ddot : ndarray, shape (m,)
            Backward-Euler derivative of ``e_dot``; zero at the first sample, and at the
            second it is ``e_dot_1 / Ts`` (the first ``e_dot`` was taken as zero).
        """
        ef = self.filter.update(e) if self.filter is not None else as_vector("e", e)
        ed = self.d1.update(ef)
        edd = self.d2.update(ed)
        return ef, ed, edd
