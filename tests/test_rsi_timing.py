"""The robot clock (time from the IPOC, checked against arrival times) and the job hand-over."""

import threading

import numpy as np
import pytest

from smcvs.rsi.timing import RobotClock, Trigger


def feed(clock, ipocs, arrivals):
    done = [clock.update(i, a) for i, a in zip(ipocs, arrivals)]
    return done


@pytest.mark.parametrize("cycle_ms", [4, 5, 12])
def test_a_millisecond_ipoc_gives_the_cycle_exactly(cycle_ms):
    clock = RobotClock(0.004)
    n = 40
    ipocs = 7_000_000 + cycle_ms * np.arange(n)
    arrivals = 1000.0 + cycle_ms * 1e-3 * np.arange(n) + np.random.default_rng(1).normal(0, 2e-5, n)
    done = feed(clock, ipocs, arrivals)
    assert done.count(True) == 1 and done.index(True) == clock.calibration  # the 25th interval
    assert clock.source == "IPOC (ms)" and clock.cycle == cycle_ms * 1e-3
    assert clock.time(ipocs[-1]) == pytest.approx((n - 1) * cycle_ms * 1e-3, abs=1e-12)


def test_late_arrivals_do_not_bend_a_millisecond_ipoc():
    """A busy PC (or robot side) reads many datagrams late: the IPOC still says 4 ms."""
    rng = np.random.default_rng(2)
    clock = RobotClock(0.004)
    n = 40
    # 60 % of the intervals stretched by 2-20 ms: the robot side sends late and re-anchors its
    # clock (as smcvs's emulator does when the machine is busy), the IPOC still counts 4 ms
    intervals = 0.004 + np.where(rng.random(n) < 0.6, rng.uniform(0.002, 0.02, n), 0.0)
    arrivals = np.concatenate([[0.0], np.cumsum(intervals[1:])])
    feed(clock, 4 * np.arange(n), arrivals)
    assert np.median(np.diff(arrivals)) > 0.0045  # the arrival times alone would say otherwise
    assert clock.source == "IPOC (ms)" and clock.cycle == 0.004


def test_an_ipoc_that_counts_cycles_falls_back_to_the_arrival_times():
    clock = RobotClock(0.004)
    n = 40
    arrivals = 0.005 * np.arange(n) + np.random.default_rng(3).normal(0, 3e-5, n)
    feed(clock, 100 + np.arange(n), arrivals)
    assert clock.source == "arrival times"
    assert clock.cycle == pytest.approx(0.005, rel=0.01) and clock.unit == pytest.approx(0.005, rel=0.01)
    assert clock.time(100 + 200) == pytest.approx(200 * clock.unit)


def test_before_calibration_and_repeated_ipocs():
    clock = RobotClock(0.004)
    assert clock.time(123) == 0.0 and not clock.calibrated and clock.cycle == 0.004
    clock.start(1000, 0.0)
    assert not clock.update(1000, 0.004)  # not increasing: ignored
    assert clock.time(1040) == pytest.approx(0.04)


def test_trigger_hands_over_and_counts_overruns():
    trig = Trigger()
    assert trig.take(0.0) is None
    assert trig.fire("a") and not trig.fire("b")  # "a" not taken yet: "b" is an overrun
    assert trig.take(0.0) == "a"
    assert not trig.fire("c")  # the worker is busy with "a"
    trig.done()
    assert trig.fire("d") and trig.take(0.0) == "d"
    trig.done()
    assert trig.fired == 2 and trig.overruns == 2


def test_trigger_wakes_a_waiting_worker():
    trig = Trigger()
    got = []
    th = threading.Thread(target=lambda: got.append(trig.take(5.0)))
    th.start()
    while not th.is_alive():
        pass
    threading.Event().wait(0.05)
    trig.fire(42)
    th.join(5.0)
    assert got == [42]


def test_a_robot_side_late_on_every_cycle_keeps_the_millisecond_ipoc():
    """On a very busy machine the emulator sends every datagram 2-7 ms late (and re-anchors):
    its arm still moves one 4 ms cycle per datagram, and so must the runner's command."""
    clock = RobotClock(0.004)
    intervals = 0.004 + np.random.default_rng(4).uniform(0.002, 0.007, 40)
    feed(clock, 4 * np.arange(40), np.concatenate([[0.0], np.cumsum(intervals[1:])]))
    assert clock.source == "IPOC (ms)" and clock.cycle == 0.004
    assert clock.arrival_ratio[0] > 1.4


def test_an_ipoc_in_microseconds_falls_back_to_the_arrival_times():
    clock = RobotClock(0.004)
    feed(clock, 4000 * np.arange(40), 0.004 * np.arange(40))
    assert clock.source == "arrival times" and clock.cycle == pytest.approx(0.004)
    assert clock.unit == pytest.approx(1e-6)


def test_a_robot_that_keeps_falling_behind_keeps_the_millisecond_ipoc():
    """Even if every datagram came 2 cycles late or worse (a robot side at a third of its
    speed), an IPOC that agrees with the configured cycle is the robot's clock."""
    clock = RobotClock(0.004)
    intervals = 0.004 + np.random.default_rng(5).uniform(0.008, 0.03, 40)
    feed(clock, 4 * np.arange(40), np.concatenate([[0.0], np.cumsum(intervals[1:])]))
    assert clock.arrival_ratio[0] > 2.0
    assert clock.source == "IPOC (ms)" and clock.cycle == 0.004


def test_a_12_ms_controller_configured_as_4_ms_is_believed():
    clock = RobotClock(0.004)
    feed(clock, 12 * np.arange(40), 0.012 * np.arange(40))
    assert clock.source == "IPOC (ms)" and clock.cycle == 0.012


def test_a_counting_ipoc_with_jittery_arrivals():
    """The emulator sends a cycle up to a quarter late without re-anchoring: intervals of 3 to
    5 ms; a counting IPOC is still recognised (smallest ratio 3 >= 2)."""
    clock = RobotClock(0.004)
    late = np.random.default_rng(6).uniform(0.0, 0.001, 40)
    feed(clock, np.arange(40), 0.004 * np.arange(40) + late)
    assert clock.source == "arrival times" and clock.cycle == pytest.approx(0.004, rel=0.1)
