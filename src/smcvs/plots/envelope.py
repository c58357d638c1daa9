"""Min-max envelope of long signals for drawing: what a line plot of N >> pixels shows.

A 15 s run at 1 kHz has 15,000 samples a line, drawn on an axes about 500 px wide: Agg then
strokes ~30 segments a pixel column. :func:`envelope` keeps, in each of ``bins`` equal runs of
samples, the smallest and the largest value of every column, in the order they occur, plus the
first and the last sample. The drawn band (the chattering of a sliding-mode command, the peaks
of an error) is the same as the full line's at any resolution below ``bins`` pixel columns;
only the stored signals are data, the figure is a picture of them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["envelope", "DRAW_BINS"]

#: bins of the drawn envelope: 1,200 points a line, more bins than the pixel columns of a
#: figure panel (a 10 in figure at 110 dpi is 1,100 px wide, a panel under 550 px)
DRAW_BINS = 600


def envelope(t, y, bins: int = DRAW_BINS):
    """Decimate ``(t, y)`` to the min-max envelope of ``bins`` runs of samples.

    Parameters
    ----------
    t : array_like, shape (N,)
        The sample times (s), increasing.
    y : array_like, shape (N,) or (N, m)
        The samples, one column a line.
    bins : int, optional
        How many runs of samples (default :data:`DRAW_BINS`). Signals with at most
        ``2 * bins + 2`` samples are returned unchanged.

    Returns
    -------
    t_out : ndarray, shape (K,)
        The first sample time, then two times a bin (the bin's first and last sample times),
        then the last sample time.
    y_out : ndarray, shape (K,) or (K, m)
        At those times: the first sample, each bin's extreme values of each column in the order
        they occur in the bin, the last sample. ``y_out.max(axis=0)`` and ``y_out.min(axis=0)``
        equal those of ``y``.
    """
    t = np.asarray(t)
    y = np.asarray(y)
    n = t.shape[0]
    if bins < 1:
        from ..errors import ParameterError
        raise ParameterError("bins", bins, "must be a positive integer")
    if y.shape[0] != n:
        from ..errors import ParameterError
        raise ParameterError("y", y.shape, f"must have as many rows as t has samples ({n})")
    if n <= 2 * bins + 2:
        return t, y
    flat = y.ndim == 1
    y2 = y[:, None] if flat else y.reshape(n, -1)
    per = n // bins
    body = y2[: per * bins].reshape(bins, per, -1)
    imin, imax = body.argmin(axis=1), body.argmax(axis=1)
    lo = np.take_along_axis(body, imin[:, None, :], axis=1)[:, 0, :]
    hi = np.take_along_axis(body, imax[:, None, :], axis=1)[:, 0, :]
    min_first = imin <= imax
    first = np.where(min_first, lo, hi)
    second = np.where(min_first, hi, lo)
    pairs = np.stack([first, second], axis=1).reshape(2 * bins, -1)
    tb = t[: per * bins].reshape(bins, per)
    tpairs = np.stack([tb[:, 0], tb[:, -1]], axis=1).reshape(-1)
    rest = y2[per * bins:]
    t_out = np.concatenate([t[:1], tpairs, t[per * bins:], t[-1:]])
    y_out = np.concatenate([y2[:1], pairs, rest, y2[-1:]])
    if rest.shape[0]:  # the remainder is kept whole; the last sample is already in it
        t_out, y_out = t_out[:-1], y_out[:-1]
    return t_out, (y_out[:, 0] if flat else y_out.reshape((-1,) + y.shape[1:]))
