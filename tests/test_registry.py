"""The one controller registry (``smcvs.control.registry``) and every table read from it."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from smcvs.control import registry
from smcvs.control.laws import CONTROLLERS, PAPER_CONTROLLERS, controller_order, make_controller
from smcvs.errors import ParameterError

ROOT = Path(__file__).resolve().parents[1]
GAINS = dict(Ka=0.4, Kj1=0.8, Kj2=0.4, u_plus=0.5)


def _equation_objects() -> dict[int, list[str]]:
    eqs = tomllib.loads((ROOT / "docs" / "equations.toml").read_text(encoding="utf-8"))
    return {e["number"]: e.get("objects", []) for e in eqs["equation"]}


@pytest.mark.parametrize("name", registry.names(plant="kinematic"))
def test_kinematic_entry_matches_the_built_law(name):
    spec = registry.get(name)
    law = make_controller(name, **GAINS, ts=0.001)  # ts: the higher-order laws keep state
    assert law.order == spec.order == controller_order(name)
    assert law.inverse_option.kind == spec.inverse
    assert type(law).__name__ == {"smc": "SlidingModeVS", "continuous": "ContinuousVS",
                                  "sta": "SuperTwistingVS", "ista": "ImplicitSuperTwistingVS",
                                  "qc2": "QuasiContinuous2VS"}[spec.family]
    if spec.family != "continuous":  # the surface of a sliding law is its error equation
        assert law.surface.order == spec.level
    assert spec.resolve_builder() is make_controller


@pytest.mark.parametrize("name", registry.names())
def test_equation_numbers_are_those_of_the_equation_map(name):
    """Each equation the registry names is mapped (docs/equations.toml) to an object of the
    builder's module."""
    spec = registry.get(name)
    if spec.kinematic_law:  # computed torque: the kinematic law's equation, then eq. 50
        kin = registry.get(spec.kinematic_law)
        assert spec.equations == kin.equations + ("50",)
        spec = kin
    module = spec.builder.split(":")[0]
    if spec.family in ("sta", "ista", "qc2"):  # beyond the paper: the [[beyond]] table (H1-H3)
        eqs = tomllib.loads((ROOT / "docs" / "equations.toml").read_text(encoding="utf-8"))
        entry = {e["id"]: e for e in eqs["beyond"]}[spec.equations[0]]
        assert name in entry["controllers"]
        assert any(o.startswith("smcvs.control.hosm") for o in entry["objects"])
        return
    objects = _equation_objects()
    first = int(spec.equations[0])
    assert any(o.startswith(module) for o in objects[first]), (first, objects[first])


def test_torque_entries_build_their_laws():
    from smcvs.control.torque import ComputedTorqueVS, SmcTorque, SmcTorqueRate
    built = {n: registry.get(n).resolve_builder() for n in registry.names(plant="torque")}
    assert built == {"smc-torque-pinv": SmcTorque, "smc-torque-rate-pinv": SmcTorqueRate,
                     "smc-acc-pinv-computed-torque": ComputedTorqueVS,
                     "smc-jerk-pinv-computed-torque": ComputedTorqueVS}
    for n in registry.names(family="computed-torque"):
        kin = registry.get(registry.get(n).kinematic_law)
        assert kin.plant == "kinematic" and kin.order == registry.get(n).order


def test_tables_are_read_from_the_registry():
    from smcvs.scenarios.servo import SERVO_CONTROLLERS
    from smcvs.study.spec import DEFAULT_REGISTRY
    from smcvs.study.torque import TORQUE_CONTROLLERS
    kin = [n for n, s in registry.REGISTRY.items() if s.plant == "kinematic"]
    assert list(CONTROLLERS) == kin and len(kin) == 18  # the paper's 8, 10 higher-order laws
    assert list(PAPER_CONTROLLERS) == [n for n in kin if registry.get(n).family
                                       in registry.PAPER_FAMILIES] and len(PAPER_CONTROLLERS) == 8
    assert DEFAULT_REGISTRY.controllers == frozenset(kin)
    assert list(TORQUE_CONTROLLERS) == [n for n in registry.REGISTRY if n not in kin]
    assert TORQUE_CONTROLLERS["smc-torque-pinv"][:2] == ("eq53", None)
    assert TORQUE_CONTROLLERS["smc-jerk-pinv-computed-torque"][:2] == ("ct", "smc-jerk-pinv")
    assert SERVO_CONTROLLERS == ("smc-acc-pinv", "smc-acc-transpose", "smc-jerk-pinv",
                                 "smc-jerk-transpose", "continuous-acc", "sta-acc-pinv",
                                 "sta-acc-transpose", "ista-acc-pinv", "ista-acc-transpose",
                                 "qc2-acc-pinv", "qc2-acc-transpose")


def test_cli_offers_exactly_the_registry(capsys):
    from smcvs.cli import main
    assert main(["run", "tracking", "--controller", "smc-acc-pinv-typo", "--out", "x"]) == 2
    err = capsys.readouterr().err
    assert "must be one of " + ", ".join(registry.REGISTRY) in err


def test_unknown_name_is_a_parameter_error():
    with pytest.raises(ParameterError, match="controller"):
        registry.get("smc-snap-pinv")
    with pytest.raises(ParameterError, match="plant"):
        registry.ControllerSpec("x", "smc", "acc", "acc", "pinv", "hydraulic", "m:f", ("1",),
                                "", "")


def test_docs_page_shows_the_generated_table():
    page = (ROOT / "docs" / "controllers.md").read_text(encoding="utf-8")
    start = "<!-- generated: controller_table() -->\n"
    table = page.split(start, 1)[1].split("<!-- end generated -->", 1)[0]
    assert table == registry.controller_table(), (
        "docs/controllers.md is stale: paste smcvs.control.registry.controller_table() "
        "between its <!-- generated --> markers")
