"""The summary metrics equal their straightforward NumPy formulas, float for float."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from smcvs.robot import KukaKR6R900
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim.fast import simulate_fast
from smcvs.study.metrics import path_deviation, summarize


def _plain(result):
    """The metrics as np.linalg.norm and row-wise maxima give them (the former code)."""
    e = result.e
    en = np.linalg.norm(e, axis=1)
    quarter = max(1, len(result.t) // 4)
    mx = (lambda x: float(np.max(x)) if len(x) else math.nan)
    return {
        "max_error_norm": mx(en),
        "max_translation_error": mx(np.linalg.norm(e[:, :3], axis=1)),
        "max_rotation_error": mx(np.linalg.norm(e[:, 3:], axis=1)),
        "max_abs_translation_component": mx(np.abs(e[:, :3]).max(axis=1)) if len(e) else math.nan,
        "initial_error_norm": float(en[0]) if len(en) else math.nan,
        "final_error_norm": float(en[-1]) if len(en) else math.nan,
        "phi_band": mx(np.abs(result.phi[-quarter:]).max(axis=1)) if len(e) else math.nan,
        "max_joint_speed": mx(np.abs(result.qd).max(axis=1)) if len(e) else math.nan,
    }


def _same(a, b):
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) \
        or (a == b and type(a) is type(b))


@pytest.mark.parametrize("task,controller,ts", [("positioning", "smc-acc-pinv", 1e-3),
                                                ("tracking", "smc-jerk-transpose", 1e-3),
                                                ("tracking", "sta-vel-pinv", 1e-4)])
def test_summary_metrics_equal_the_plain_formulas_on_runs(task, controller, ts):
    robot = KukaKR6R900()
    setup = build_run(scenario_from_dict(get_scenario(task), {"ts": ts, "duration": 1.0}),
                      controller, robot=robot)
    r = simulate_fast(setup)
    got = summarize(r, setup, robot)
    for k, v in _plain(r).items():
        assert _same(got[k], v), (k, got[k], v)
    P = r.camera[:, :3]
    ab = P[-1] - P[0]
    s = np.clip((P - P[0]) @ ab / float(ab @ ab), 0.0, 1.0)
    assert path_deviation(P) == float(np.linalg.norm(P - (P[0] + s[:, None] * ab), axis=1).max())


@pytest.mark.parametrize("rows", [0, 1, 2, 7, 1000])
@pytest.mark.parametrize("nan", [False, True])
@pytest.mark.parametrize("width", [6, 8])
def test_summary_metrics_on_short_and_nonfinite_records(rows, nan, width):
    """No samples, one sample and a NaN in the error give what the plain formulas give, for
    a PBVS error (6) and an IBVS one (8 point coordinates)."""
    robot = KukaKR6R900()
    setup = build_run(get_scenario("positioning"), "smc-acc-pinv", robot=robot)
    rng = np.random.default_rng(rows)
    arrays = {k: rng.standard_normal((rows, 6)) * 0.3 for k in ("phi", "q", "qd", "camera")}
    arrays["e"] = rng.standard_normal((rows, width)) * 0.3
    if nan and rows:
        arrays["e"][rows // 2, 4] = np.nan
        arrays["phi"][-1, 0] = np.inf
    r = SimpleNamespace(t=np.arange(rows) * 1e-3, status="ok", message="", wall_time=0.0,
                        extra={}, **arrays)
    got = summarize(r, setup, robot)
    for k, v in _plain(r).items():
        assert _same(got[k], v), (k, got[k], v)


@pytest.mark.parametrize("width", range(1, 12))
def test_sum_of_squares_is_numpys_row_reduction(width):
    """The column-order sum equals NumPy's row reduction for every width the summaries meet
    (PBVS 3 and 6, IBVS 5 and 8): if another NumPy build summed short rows otherwise, this
    says so."""
    from smcvs.study.metrics import _sum_of_squares
    rng = np.random.default_rng(width)
    x = rng.standard_normal((20000, width)) * rng.uniform(1e-6, 10.0, size=(20000, 1))
    assert np.array_equal(_sum_of_squares(x), np.add.reduce(x * x, axis=1))
    assert np.array_equal(np.sqrt(_sum_of_squares(x)), np.linalg.norm(x, axis=1))
    if width > 3:
        assert np.array_equal(_sum_of_squares(x, 3), np.add.reduce(x[:, 3:] * x[:, 3:], axis=1))
