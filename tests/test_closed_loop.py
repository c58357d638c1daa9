"""The loop skeleton (smcvs.sim.closed_loop): stepping, statuses, stop reasons, the recorder."""

import numpy as np
import pytest

from smcvs.errors import SimulationError
from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict
from smcvs.sim import fast
from smcvs.sim.closed_loop import (FIXED_STEP_STATUSES, STATUSES, STOP_REASONS, ClosedLoop,
                                   Recorder, Stop)
from smcvs.sim.model_errors import LowLevelError, ModelErrors
from smcvs.sim.integrators import SampledLoop, OdePlant, simulate_controller
from smcvs.sim.loop import FixedStepLoop, KinematicActuation, simulate
from smcvs.sim.multirate import MULTIRATE_STATUSES


def _short(name="positioning", steps=40):
    return scenario_from_dict(get_scenario(name), {"duration": steps * get_scenario(name).ts})


def test_one_status_table():
    assert set(STOP_REASONS.values()) <= set(STATUSES) and "ok" in STATUSES
    assert FIXED_STEP_STATUSES == STATUSES[:4] and "tracking-lost" not in FIXED_STEP_STATUSES
    assert MULTIRATE_STATUSES == STATUSES
    # the compiled kernel's codes go through the same reasons to the same statuses
    for code, reason in fast.STOP_REASON_CODES.items():
        assert fast.STATUS_CODES[code] == (STOP_REASONS[reason] if reason else "ok")
    assert set(fast.STOP_REASON_CODES.values()) - {""} <= set(STOP_REASONS)


def test_stepping_by_hand_is_simulate():
    sc = _short("tracking")
    s = build_run(sc, "smc-jerk-pinv", errors=ModelErrors(joint=0.1))
    ref = simulate(s.controller, s.oracle, s.plant, sc.ts, sc.duration, belief=s.belief)
    s = build_run(sc, "smc-jerk-pinv", errors=ModelErrors(joint=0.1))
    loop = FixedStepLoop(KinematicActuation(s.controller, s.plant, sc.ts), s.oracle, sc.ts,
                         sc.duration, s.belief)
    assert loop.status == "running" and loop.counters == {"steps": 0}
    for k in range(10):
        assert loop.step() is None
    assert loop.k == 10 and loop.status == "running"
    while loop.status == "running":
        loop.step()
    assert loop.status == "ok" and loop.reason == "" and loop.k == loop.n_steps == 40
    got = loop.result()
    for key, val in ref.arrays().items():
        assert np.array_equal(getattr(got, key), val), key
    with pytest.raises(SimulationError, match="finished"):
        loop.step()


def test_a_stop_keeps_the_samples_before_it_and_names_its_reason():
    sc = scenario_from_dict(get_scenario("positioning"), {"duration": 0.01, "u_plus_pinv": 1e308})
    s = build_run(sc, "smc-vel-pinv")
    ref = simulate(s.controller, s.oracle, s.plant, sc.ts, sc.duration)
    assert ref.status == "non-finite" and ref.reason == "non-finite-command"
    assert len(ref.t) == 0 and ref.q.shape == (0, 6)
    got = fast.simulate_fast(build_run(sc, "smc-vel-pinv"))
    assert (got.status, got.reason, got.message) == (ref.status, ref.reason, ref.message)


def test_recorder_preallocates_truncates_and_shapes_lazily():
    rec = Recorder(4, {"t": (), "q": 2, "uv": (4, 2), "u": None})
    rec.append(t=0.0, q=[1.0, 2.0], uv=np.ones((4, 2)), u=3.0)
    rec.write(1, t=0.1, q=[3.0, 4.0], uv=np.zeros((4, 2)), u=4.0)
    out = rec.truncated()
    assert rec.n == 2 and out["t"].shape == (2,) and out["q"].shape == (2, 2)
    assert out["uv"].shape == (2, 4, 2) and out["u"].shape == (2,)
    assert np.isnan(rec["q"][2:]).all() and rec.truncated(1)["q"].tolist() == [[1.0, 2.0]]


def test_sampled_loop_stops_on_a_non_finite_control():
    t = np.linspace(0.0, 1.0, 11)
    loop = SampledLoop(OdePlant(lambda x, t, u: -x + u, [1.0]), lambda x, tt: np.nan, t)
    with pytest.raises(SimulationError, match="non-finite state or control"):
        loop.run()                                # result() raises for a stopped run
    assert loop.status == "non-finite" and loop.reason == "non-finite-command" and loop.k == 0
    with pytest.raises(SimulationError):
        simulate_controller(lambda x, t, u: x, lambda x, t: np.nan, [1.0], 1.0, 0.1)


def test_a_subclass_runs_on_the_skeleton():
    class Count(ClosedLoop):
        def __init__(self, n, stop_at):
            super().__init__(n)
            self.stop_at, self.seen = stop_at, []

        def _step(self, k):
            self.seen.append(k)
            return Stop("tracking-lost", f"lost at {k}", recorded=True) if k == self.stop_at \
                else None

        def result(self):
            return self.seen

    assert Count(5, None).run() == [0, 1, 2, 3, 4]
    c = Count(5, 2)
    assert c.run() == [0, 1, 2] and c.status == "tracking-lost" and c.k == 3
    assert Count(0, None).status == "ok"


def test_the_fast_path_reads_the_inverse_and_the_low_level_error_as_attributes():
    sc = _short()
    s = build_run(sc, "smc-acc-pinv", errors=ModelErrors(low_level=0.2, low_level_gain=0.1))
    assert s.controller.inverse_option.kind == "pinv"
    assert isinstance(s.plant.lowlevel, LowLevelError)
    assert (s.plant.lowlevel.c_e, s.plant.lowlevel.c_g) == (0.2, 0.1)
    model = fast.fast_model(s, sc.ts)
    assert model.rcond == s.controller.inverse_option.rcond == 1e-10
    from smcvs.control.laws import make_controller
    s.controller = make_controller("smc-acc-pinv", sc.Ka, sc.Kj1, sc.Kj2, 1.0, rcond=1e-3)
    assert fast.fast_model(s, sc.ts).rcond == 1e-3
    s.plant.lowlevel = lambda u: 1.1 * u          # a user's hook: the reference loop only
    ok, why = fast.supported(s)
    assert not ok and "low-level hook" in why
