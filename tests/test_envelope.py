"""The min-max envelope that figures draw long signals with (smcvs.plots.envelope)."""

import numpy as np
import pytest

from smcvs.errors import ParameterError
from smcvs.plots.envelope import envelope


def _chattering(n=15001, m=6, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 15.0, n)
    y = np.sin(t[:, None] * np.arange(1, m + 1)) + 5e-2 * np.sign(rng.standard_normal((n, m)))
    return t, y


@pytest.mark.parametrize("n", [2003, 15001, 150000])
def test_the_envelope_keeps_every_columns_band_ends_and_time_order(n):
    t, y = _chattering(n)
    te, ye = envelope(t, y, bins=1000)
    assert te.shape[0] == ye.shape[0] <= 2 * 1000 + 2 + n // 1000
    assert np.all(np.diff(te) >= 0)
    np.testing.assert_array_equal(ye.max(axis=0), y.max(axis=0))
    np.testing.assert_array_equal(ye.min(axis=0), y.min(axis=0))
    assert te[0] == t[0] and te[-1] == t[-1]
    np.testing.assert_array_equal(ye[0], y[0])
    np.testing.assert_array_equal(ye[-1], y[-1])
    # every drawn point is a sample of its column at the time or within the bin around it
    per = n // 1000
    for j in (0, 5):
        for k in (1, 500, 1999):
            b = (k - 1) // 2
            assert ye[k, j] in y[b * per:(b + 1) * per, j]


def test_the_band_of_each_bin_is_the_samples_band():
    t, y = _chattering(10000)
    te, ye = envelope(t, y, bins=100)
    body = y.reshape(100, 100, -1)
    pairs = ye[1:201].reshape(100, 2, -1)
    np.testing.assert_array_equal(pairs.max(axis=1), body.max(axis=1))
    np.testing.assert_array_equal(pairs.min(axis=1), body.min(axis=1))


def test_short_signals_and_1d_signals():
    t, y = _chattering(500)
    te, ye = envelope(t, y)
    assert te is t and ye is y
    t, y = _chattering(20000, m=1)
    te, ye = envelope(t, y[:, 0])
    assert ye.ndim == 1 and ye.max() == y.max() and ye.min() == y.min()


def test_bad_input_names_the_parameter():
    t, y = _chattering(5000)
    with pytest.raises(ParameterError, match="bins"):
        envelope(t, y, bins=0)
    with pytest.raises(ParameterError, match="y"):
        envelope(t, y[:-1])
