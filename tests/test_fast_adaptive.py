"""The adaptive switching gains (Sec. 7.3; smcvs.control.adaptive) on the compiled fast path.

The compiled step formulas are the reference's own (bit for bit); the runs agree with the
reference loop up to the first *switch* that differs - a sign of ``phi`` or the sign of
``sigma - eps`` of Plestan's law (a flip of the latter moves ``u+`` by ``2 K_bar sigma Ts``,
about 2e-3 here) - and the summary metrics the claims use agree well within the claims'
tolerance (``RTOL`` = 0.25 of the committed references).
"""

import math

import numpy as np
import pytest

from smcvs.control import adaptive as A
from smcvs.control.adaptive import attach, make_adaptive_gain
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim import fast
from smcvs.sim.loop import simulate
from smcvs.study.adaptive import ADAPTIVE_PARAMS, run_adaptive

K = pytest.importorskip("smcvs.sim._fast_adaptive")
from numba import njit  # noqa: E402

RNG = np.random.default_rng(17)
STEPS = 1000
#: |u+ fast - u+ reference| before the first differing switch, relative to u+(0): the jerk
#: laws' e'' differentiates the target twice (1e-6 agreement of e'', see test_fast.py), which
#: K_bar = 1e4 integrates (measured 3.5e-4 on smc-jerk-pinv, 1e-7 on the acceleration laws)
U_RTOL = 2e-3


def test_the_compiled_step_formulas_are_the_reference_bit_for_bit():
    plestan = njit(lambda s, u, e, r, m: K.plestan_rate(s, u, e, r, m))
    huang = njit(lambda s, e, r: K.huang_rate(s, e, r))
    nxt = njit(lambda u, ts, du, lo, hi: K.next_gain(u, ts, du, lo, hi))
    vals = np.concatenate([RNG.uniform(0, 1e-2, 300), [0.0, 1e-3, math.nan, math.inf]])
    for _ in range(400):
        s, e, u = RNG.choice(vals), RNG.choice(vals), RNG.choice(vals)
        mu, r = RNG.choice([1e-4, 5e-3]), RNG.choice([1e3, 1e4])
        for got, ref in ((plestan(s, u, e, r, mu), A.plestan_rate(s, u, e, r, mu)),
                         (huang(s, e, r), A.huang_rate(s, e, r)),
                         (nxt(u, 1e-3, s - e, 1e-4, 0.7), A.next_gain(u, 1e-3, s - e, 1e-4, 0.7))):
            assert got == ref or (math.isnan(got) and math.isnan(ref))
    # the gain classes still call them: same values as the printed laws
    g = A.PlestanGain(1e-3, 0.5, 1e4)
    assert g.derivative(2e-3, 0.5, 1e-3) == 1e4 * 2e-3 * float(np.sign(1e-3))
    assert g.derivative(2e-3, g.mu, 1e-3) == g.mu
    assert A.HuangGain(1e-3, 0.5, 1e4).derivative(1e-3, 0.5, 2e-3) == 0.0


def _runs(controller, law, u0=None, steps=STEPS, mutate=None):
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": steps * 1e-3})
    out = []
    for engine in ("fast", "reference"):
        s = build_run(sc, controller)
        g = make_adaptive_gain(law, ts=sc.ts, u_plus0=u0 or sc.u_plus(controller),
                               **ADAPTIVE_PARAMS)
        attach(s.controller, g)
        if engine == "fast":
            if mutate is not None:
                mutate(g)
            # the reference's central differences for de/dt: with the closed forms (the
            # default) the tracking task's phi(0) is exactly 0 where the reference's is its
            # difference's noise, and the paths part at the first sample (tests/test_fast.py
            # covers the closed forms); the agreement asserted here is the gain's wiring
            r = fast.simulate_fast(s, derivatives="difference")
        else:
            r = simulate(s.controller, s.oracle, s.plant, sc.ts, sc.duration, belief=s.belief)
        out.append((r, g))
    return out


def _first_switch(a, ga, b, gb):
    ha, hb = ga.history, gb.history
    flip = np.any(np.sign(a.phi) != np.sign(b.phi), axis=1)
    flip |= np.sign(ha["sigma"] - ha["eps"]) != np.sign(hb["sigma"] - hb["eps"])
    d = np.flatnonzero(flip)
    return int(d[0]) if len(d) else len(a.t)


@pytest.mark.parametrize("controller,law,u0", [
    ("smc-acc-pinv", "plestan2010", None), ("smc-acc-transpose", "plestan2010", None),
    ("smc-jerk-pinv", "plestan2010", None), ("smc-jerk-transpose", "plestan2010", None),
    ("smc-acc-pinv", "huang2008", 0.05)])
def test_adaptive_runs_agree_with_the_reference_loop(controller, law, u0):
    (a, ga), (b, gb) = _runs(controller, law, u0)
    assert a.status == b.status == "ok" and a.extra["engine"] == "fast"
    ha, hb = ga.history, gb.history
    assert all(len(h["u_plus"]) == STEPS for h in (ha, hb))
    k = _first_switch(a, ga, b, gb)
    assert k > 50          # measured 214 (jerk-pinv) to the whole run
    u0 = hb["u_plus"][0]
    assert np.array_equal(ha["u_plus"][:1], hb["u_plus"][:1])
    assert np.abs(ha["u_plus"][:k] - hb["u_plus"][:k]).max() <= U_RTOL * u0
    assert np.abs(a.q[:k] - b.q[:k]).max() <= 1e-6
    assert np.abs(ha["sigma"][:k] - np.abs(a.phi[:k]).max(axis=1)).max() == 0.0
    # the gain object is left as the reference loop leaves it
    assert ga.last == ha["u_plus"][-1] and abs(ga.value - gb.value) <= 0.05 * u0
    # over the whole run the gain's statistics (what the claims read) agree within ~2.5 x
    # the reference's own spread under q(0) moved by 1e-15..1e-9 rad (measured, 1 s runs:
    # median 1.5 %, max 1.9 %, min 4.2 % at most over the four laws)
    for f, rel in ((np.median, 0.05), (np.max, 0.05), (np.min, 0.1)):
        assert f(ha["u_plus"][100:]) == pytest.approx(f(hb["u_plus"][100:]), rel=rel)


def test_the_criterion_catches_a_wrong_adaptation_rate():
    def wrong(g):
        g.rate *= 1.01
    (a, ga), (b, gb) = _runs("smc-acc-pinv", "plestan2010", mutate=wrong)
    k = _first_switch(a, ga, b, gb)
    assert np.abs(ga.history["u_plus"][:k] - gb.history["u_plus"][:k]).max() > U_RTOL * 0.5


def test_run_adaptive_runs_compiled_and_its_summary_matches_the_reference():
    sc = scenario_from_dict(get_scenario("tracking"), {"duration": 1.5})
    sf, rf, gf = run_adaptive(sc, "smc-acc-pinv", "plestan2010")
    sr, rr, gr = run_adaptive(sc, "smc-acc-pinv", "plestan2010", engine="reference")
    assert (sf["engine"], sr["engine"]) == ("fast", "reference")
    assert np.array_equal(rf.extra["u_plus"], gf.history["u_plus"])
    for key in ("phi_band", "chattering_amplitude", "u_plus_median_after", "phi_max_after",
                "u_plus_final"):
        assert sf["gain_metrics"][key] == pytest.approx(sr["gain_metrics"][key], rel=0.05), key
    assert sf["max_error_norm"] == pytest.approx(sr["max_error_norm"], rel=0.02)


def test_a_user_schedule_is_still_unsupported():
    s = build_run(scenario_from_dict(get_scenario("tracking"), {"duration": 0.01}),
                  "smc-acc-pinv")
    s.controller.u_plus_schedule = lambda phi: 1.0
    ok, why = fast.supported(s)
    assert not ok and "switching gain" in why
