"""Fixtures shared by several test modules."""

import pytest


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``smcvs reproduce --quick`` run per test session (about a minute on 2 cores)."""
    from smcvs.cli import main

    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out
