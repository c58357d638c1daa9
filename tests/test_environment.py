"""The pinned environment (requirements/*.txt) against pyproject.toml, and smcvs.environment."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

from smcvs.environment import (RUN_LOCK, canonical_name, installed_versions, lock_differences,
                               read_lock, runtime_closure)

ROOT = Path(__file__).resolve().parents[1]
TEST_LOCK = ROOT / "requirements" / "test.txt"
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
#: tools of the lock files' own making, not packages smcvs uses
NOT_LOCKED = {"pip", "setuptools", "wheel"}


def _requirements(group=None):
    specs = PROJECT["dependencies"] if group is None \
        else PROJECT["optional-dependencies"][group]
    return [Requirement(s) for s in specs]


def test_the_run_lock_pins_every_runtime_dependency_within_its_range():
    run = read_lock(RUN_LOCK)
    for req in _requirements():
        name = canonical_name(req.name)
        assert name in run, f"{req.name} (pyproject.toml) is not in requirements/run.txt"
        assert req.specifier.contains(run[name], prereleases=True), \
            f"run.txt pins {name}=={run[name]}, outside pyproject.toml's {req}"
        for extra in req.extras:  # dask[distributed]: the extra's packages too
            assert extra in run, f"{req}: {extra} is not in requirements/run.txt"


def test_the_test_lock_is_the_run_lock_plus_the_test_tools_within_their_ranges():
    run, test = read_lock(RUN_LOCK), read_lock(TEST_LOCK)
    changed = {k: (v, test.get(k)) for k, v in run.items() if test.get(k) != v}
    assert not changed, f"test.txt must pin the runtime packages as run.txt: {changed}"
    for req in _requirements() + _requirements("test"):
        name = canonical_name(req.name)
        assert name in test, f"{req.name} (pyproject.toml) is not in requirements/test.txt"
        assert req.specifier.contains(test[name], prereleases=True), \
            f"test.txt pins {name}=={test[name]}, outside pyproject.toml's {req}"
    # no test or docs tool in the light install
    for tool in ("sphinx", "playwright", "roboticstoolbox-python", "pytest", "hypothesis",
                 "numpydoc", "myst-parser"):
        assert tool in test and tool not in run, tool
    assert not (set(run) | set(test)) & NOT_LOCKED


@pytest.mark.skipif(not (Path(sys.prefix).resolve() == (ROOT / ".venv").resolve()
                          and (ROOT / ".venv" / ".smcvs-test-installed").exists()),
                    reason="not the environment `python3 dev.py test` installs")
def test_this_environment_is_the_locked_one():
    """In the environment ``python3 dev.py test`` installs (CI's): every package of both locks
    at its locked version, and the run lock is exactly smcvs's runtime closure (nothing
    missing, nothing extra)."""
    run = read_lock(RUN_LOCK)
    assert set(runtime_closure()) == set(run)
    assert lock_differences(installed_versions(run), run) == {}
    test = read_lock(TEST_LOCK)
    assert lock_differences(installed_versions(test), test) == {}


def test_installed_versions_and_lock_differences():
    v = installed_versions(["numpy", "Jinja2", "no-such-package-xyz"])
    assert list(v) == ["jinja2", "no-such-package-xyz", "numpy"]
    assert v["no-such-package-xyz"] == "not installed"
    import numpy
    assert v["numpy"] == numpy.__version__
    assert list(installed_versions())[0] == "smcvs"
    diff = lock_differences({"numpy": "1.0", "scipy": "2"}, {"numpy": "1.0", "scipy": "1",
                                                             "pin": "3"})
    assert diff == {"pin": {"locked": "3", "installed": "not installed"},
                    "scipy": {"locked": "1", "installed": "2"}}
    assert canonical_name("opencv_python.Headless") == "opencv-python-headless"


def test_read_lock_rejects_anything_but_exact_pins(tmp_path):
    good = tmp_path / "good.txt"
    good.write_text("# comment\n\nNumPy==2.4.6  # trailing\nopencv_python_headless==5.1.0.95\n")
    assert read_lock(good) == {"numpy": "2.4.6", "opencv-python-headless": "5.1.0.95"}
    for line in ("numpy>=2", "numpy", "numpy==2 ; python_version<'3'", "-e ."):
        bad = tmp_path / "bad.txt"
        bad.write_text(line + "\n")
        with pytest.raises(ValueError, match="exact pin"):
            read_lock(bad)


def test_the_report_environment_records_the_versions_and_the_lock():
    from smcvs.study.report import environment
    env = environment()
    assert env["packages"]["numpy"] == installed_versions(["numpy"])["numpy"]
    assert "opencv-python-headless" in env["packages"] and "distributed" in env["packages"]
    assert env["lock"] == f"requirements/run.txt: all {len(read_lock(RUN_LOCK))} as locked"
