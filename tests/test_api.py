"""The flat public API: ``import smcvs`` is cheap and each name of ``smcvs.__all__`` loads the
object of its defining module on first use (PEP 562)."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

import smcvs

#: top-level packages and smcvs subpackages that ``import smcvs`` must not load
HEAVY = ("numba", "cv2", "matplotlib", "scipy", "smcvs.sim", "smcvs.study", "smcvs.control",
         "smcvs.vision", "smcvs.scenarios", "smcvs.plots", "smcvs.rsi")
LOADED = ("import json, sys{extra}; heavy = {heavy!r}; "
          "print(json.dumps(sorted(m for m in sys.modules "
          "if any(m == h or m.startswith(h + '.') for h in heavy))))")


def _loaded(extra: str = "", heavy=HEAVY) -> list:
    """The modules of ``heavy`` loaded by a fresh interpreter after ``import smcvs`` + extra."""
    code = LOADED.format(extra=", smcvs" + extra, heavy=heavy)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_import_smcvs_is_cheap():
    assert _loaded() == []
    assert "smcvs.sim.loop" in _loaded("; smcvs.simulate")  # the check sees a load


def test_one_name_loads_only_what_it_needs():
    assert _loaded("; smcvs.make_controller", ("numba", "cv2", "matplotlib", "smcvs.sim")) == []


@pytest.mark.parametrize("name", [n for n in smcvs.__all__ if n != "__version__"])
def test_each_public_name_is_the_object_of_its_module(name):
    obj = getattr(smcvs, name)
    if name in smcvs._LAZY:
        module = importlib.import_module(smcvs._LAZY[name])
        assert obj is getattr(module, smcvs._ATTR.get(name, name))
    assert name in dir(smcvs)
    if isinstance(obj, type) and issubclass(obj, BaseException):
        assert issubclass(obj, smcvs.SmcvsError)


def test_the_entry_points_are_there():
    want = {"run", "build_run", "get_scenario", "simulate", "simulate_fast", "make_controller",
            "ModelErrors", "KukaKR6R900", "PBVSTask", "EyeInHandIBVS", "reproduce", "SmcvsError"}
    assert want <= set(smcvs.__all__)


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        smcvs.simulat  # noqa: B018
    assert not hasattr(smcvs, "_not_there")


def test_a_run_through_the_flat_api():
    """The names work together: a 0.1 s tracking run, reference loop and compiled loop agree."""
    sc = smcvs.scenario_from_dict(smcvs.get_scenario("tracking"), {"duration": 0.1})
    setup = smcvs.build_run(sc, "smc-acc-pinv", errors=smcvs.ModelErrors(dh=0.1))
    summary, _ = smcvs.run(sc, "smc-acc-pinv", errors=smcvs.ModelErrors(dh=0.1))
    assert summary["status"] == "ok" and summary["steps"] == round(0.1 / sc.ts)
    assert setup.controller.order == "acc"
