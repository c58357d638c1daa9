"""The torque and adaptive-gain figures (smcvs.plots.torque) draw long runs as their min-max
envelope: every line has at most 2 DRAW_BINS + 2 points and the same extremes as the signal."""

from __future__ import annotations

import numpy as np
import pytest

import smcvs.plots.torque as pt
from smcvs.plots.envelope import DRAW_BINS


@pytest.fixture
def captured(monkeypatch):
    figs = []
    real = pt._save

    def keep(fig, path, dpi=110):
        figs.append(fig)
        return real(fig, path, dpi=dpi)
    monkeypatch.setattr(pt, "_save", keep)
    return figs


def _run(n=15000, ts=1e-3, seed=0):
    rng = np.random.default_rng(seed)
    t = ts * np.arange(n)
    chatter = np.where(np.arange(n) % 2, 1.0, -1.0)[:, None]
    e = 1e-3 * np.exp(-t)[:, None] * np.ones(6) + 1e-5 * chatter
    phi = 1e-4 * chatter * rng.uniform(0.5, 1.0, (n, 6))
    tau = 10.0 * np.sin(t)[:, None] + 3.0 * chatter * rng.uniform(0.5, 1.0, (n, 6))
    return {"t": t, "e": e, "phi": phi, "tau": tau, "u_plus": 0.1 + 0.01 * np.sin(t),
            "eps": 4e-4 * (1.1 + np.sin(t))}


def _lines(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines() if len(ln.get_xdata()) > 2]


def test_torque_run_figure_draws_the_envelope(tmp_path, captured):
    a = _run()
    path = pt.torque_run_figure(a, "run", tmp_path / "f" / "run.png", band=2e-4)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = _lines(captured[-1])
    assert lines and all(len(ln.get_xdata()) <= 2 * DRAW_BINS + 2 for ln in lines)
    # the torque panel keeps the chattering band: its extremes are the signal's
    drawn = np.concatenate([np.asarray(ln.get_ydata()) for ln in captured[-1].axes[4].get_lines()])
    assert drawn.max() == a["tau"].max() and drawn.min() == a["tau"].min()


def test_gain_and_comparison_figures_draw_the_envelope(tmp_path, captured):
    a, b = _run(seed=1), _run(seed=2)
    b.pop("eps")
    pt.gain_history_figure({"adaptive": a, "fixed": b}, "gains", tmp_path / "g.png")
    pt.error_comparison_figure({"a": a, "b": b}, "errors", tmp_path / "c.png")
    for fig in captured:
        assert all(len(ln.get_xdata()) <= 2 * DRAW_BINS + 2 for ln in fig.axes[0].get_lines())
    pn = np.abs(a["phi"]).max(axis=1)
    top = captured[0].axes[1].get_lines()[0]
    assert np.max(top.get_ydata()) == pn.max()
