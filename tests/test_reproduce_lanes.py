"""Parts of ``smcvs reproduce`` run at the same time (smcvs.study.reproduce, ``lanes``).

* Two parts in two forked lanes give the same claims.json bytes as one after the other.
* A part's error reaches the caller as the same exception (type, parameter, value); a part
  whose process dies is an error, not a missing row.
"""

from __future__ import annotations

import os

import pytest

from smcvs.errors import ParameterError
from smcvs.study import reproduce as R


@pytest.mark.slow
def test_two_lanes_give_the_same_claims_as_one(tmp_path):
    quiet = lambda msg: None
    R.reproduce(tmp_path / "one", quick=True, parts=("adaptive", "beyond"), lanes=1, log=quiet)
    R.reproduce(tmp_path / "two", quick=True, parts=("adaptive", "beyond"), lanes=2, log=quiet)
    a = (tmp_path / "one" / "claims.json").read_bytes()
    assert a == (tmp_path / "two" / "claims.json").read_bytes()


def test_a_lane_error_is_raised_as_itself_and_a_dead_lane_is_an_error(tmp_path, monkeypatch):
    def boom(name, out, quick, workers, log):
        if name == "torque":
            raise ParameterError("gains.Ka", -1.0, "must be > 0")
        if name == "adaptive":
            os._exit(3)
        return [], {}
    monkeypatch.setattr(R, "_part", boom)
    with pytest.raises(ParameterError) as info:
        R._run_parts(tmp_path, True, 1, lambda m: None, ("torque", "experiment"), 2)
    assert (info.value.name, info.value.value) == ("gains.Ka", -1.0)
    with pytest.raises(RuntimeError, match="adaptive.*exit code 3"):
        R._run_parts(tmp_path, True, 1, lambda m: None, ("adaptive", "experiment"), 2)
    done = R._run_parts(tmp_path, True, 1, lambda m: None, ("experiment", "beyond"), 2)
    assert set(done) == {"experiment", "beyond"}
    with pytest.raises(ParameterError) as info:
        R._run_parts(tmp_path, True, 1, lambda m: None, ("beyond",), 0)
    assert info.value.name == "lanes"


def test_lanes_default_to_one_off_linux(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(R, "_timed_part",
                        lambda name, *a: seen.append(os.getpid()) or ([], 0.0, {}))
    monkeypatch.setattr("sys.platform", "darwin")
    R._run_parts(tmp_path, True, 1, lambda m: None, ("experiment", "beyond"), None)
    assert seen == [os.getpid(), os.getpid()]                 # in this process, one by one
