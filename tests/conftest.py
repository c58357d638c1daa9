"""Fixtures shared by several test modules, and the test tiers (markers).

The markers are registered in pyproject.toml (``--strict-markers``). ``realtime`` and ``slow``
are written at the tests they concern (they leave the default run); the two descriptive tiers
``docs`` and ``e2e`` are given here by module and by fixture, so that ``-m docs`` or
``-m e2e`` (or ``-m "not e2e"``) selects them without each file repeating the mark.
"""

import pytest

#: module file name -> marker of every test in it
MODULE_TIERS = {"test_docs.py": "docs", "test_docstrings.py": "docs", "test_cli.py": "e2e",
                "test_reproduce.py": "e2e"}
#: fixture -> marker of every test that uses it (directly or through another fixture)
FIXTURE_TIERS = {"quick_reproduction": "e2e"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        marks = {MODULE_TIERS.get(item.path.name)}
        marks |= {m for f, m in FIXTURE_TIERS.items() if f in item.fixturenames}
        for mark in sorted(marks - {None}):
            item.add_marker(mark)


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``smcvs reproduce --quick`` run per test session (about a minute on 2 cores)."""
    from smcvs.cli import main

    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out
