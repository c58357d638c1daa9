"""The figure process of ``smcvs run`` (smcvs.plots.background).

* A figure drawn through the forked process is the same file as one drawn in-process, and is
  on disk when ``draw`` returns; the drawing happened in another process.
* An error in the child comes back as FigureError with the child's traceback; the process
  keeps serving.
* Without fork (``SMCVS_INLINE_FIGURES=1``) or with the child gone, figures are drawn in the
  calling process: nothing is lost.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from smcvs.plots.background import FigureError, FigureProcess


def _sig(n=400):
    t = np.linspace(0.0, 2.0, n)
    e = np.stack([np.sin(t + k) * 1e-3 for k in range(6)], axis=1)
    return {"t": t, "e": e, "qd": np.cos(t)[:, None] * np.ones((1, 6)), "phi": e * 2}


def test_forked_figure_equals_the_in_process_one(tmp_path):
    from smcvs.plots.figures import run_figure
    with FigureProcess() as fp:
        assert fp.forked
        pid = fp.draw("os", "getpid")
        assert pid != os.getpid()
        fp.draw("smcvs.plots.figures", "run_figure", _sig(), "t", tmp_path / "a.png")
        assert (tmp_path / "a.png").stat().st_size > 0
    run_figure(_sig(), "t", tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_child_errors_are_raised_with_their_traceback(tmp_path):
    with FigureProcess() as fp:
        with pytest.raises(FigureError, match="KeyError"):
            fp.draw("smcvs.plots.figures", "run_figure", {"t": np.zeros(3)}, "t",
                    tmp_path / "x.png")
        assert not (tmp_path / "x.png").exists()
        fp.draw("smcvs.plots.figures", "run_figure", _sig(), "t", tmp_path / "y.png")
        assert (tmp_path / "y.png").exists()                  # still serving


def test_inline_without_fork_and_when_the_child_is_gone(tmp_path, monkeypatch):
    monkeypatch.setenv("SMCVS_INLINE_FIGURES", "1")
    with FigureProcess() as fp:
        assert not fp.forked
        assert fp.draw("os", "getpid") == os.getpid()
    monkeypatch.delenv("SMCVS_INLINE_FIGURES")
    fp = FigureProcess()
    fp._proc.kill()
    fp._proc.join()
    fp.draw("smcvs.plots.figures", "run_figure", _sig(), "t", tmp_path / "z.png")
    assert (tmp_path / "z.png").exists() and not fp.forked
    fp.close()


def test_no_fork_off_linux(monkeypatch):
    """macOS and Windows draw in-process (a forked child must not use Accelerate there)."""
    monkeypatch.setattr("sys.platform", "darwin")
    with FigureProcess() as fp:
        assert not fp.forked
