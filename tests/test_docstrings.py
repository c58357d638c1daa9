"""Every public function, class and method of smcvs has a NumPy-style docstring that documents
each of its parameters (numpydoc's validation, as python-control's ``test_docstrings.py`` does).

Public means: defined in a module whose dotted path has no part starting with ``_``, listed in
the module's ``__all__`` (or, without one, not starting with ``_``), and for methods of a public
class, not starting with ``_``. A class documents its constructor's parameters in its own
docstring (numpydoc convention). Select a subpackage with ``-k``, e.g.
``pytest tests/test_docstrings.py -k smcvs.control``.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")

import smcvs  # noqa: E402

#: The numpydoc checks this test enforces: no docstring (GL08), a parameter left undocumented
#: (PR01), a documented parameter that does not exist (PR02).
CHECKS = ("GL08", "PR01", "PR02")


def public_objects():
    """Yield the dotted names of smcvs's public functions, classes and methods."""
    for info in pkgutil.walk_packages(smcvs.__path__, "smcvs."):
        if any(part.startswith("_") for part in info.name.split(".")[1:]):
            continue
        mod = importlib.import_module(info.name)
        names = getattr(mod, "__all__", None)
        if names is None:
            names = [n for n in vars(mod) if not n.startswith("_")]
        for name in names:
            obj = getattr(mod, name, None)
            if obj is None or getattr(obj, "__module__", None) != info.name:
                continue
            if inspect.isclass(obj):
                yield f"{info.name}.{name}"
                for attr, value in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    if inspect.isfunction(value) or isinstance(
                            value, (staticmethod, classmethod, property)):
                        yield f"{info.name}.{name}.{attr}"
            elif inspect.isfunction(obj):
                yield f"{info.name}.{name}"


OBJECTS = sorted(set(public_objects()))


def test_objects_found():
    # the walk must see the whole package, not an empty corner of it
    assert len(OBJECTS) > 400
    assert "smcvs.control.laws.make_controller" in OBJECTS


@pytest.mark.parametrize("name", OBJECTS)
def test_docstring(name):
    result = numpydoc_validate.validate(name)
    errors = [f"{code}: {msg}" for code, msg in result["errors"] if code in CHECKS]
    assert not errors, f"{name}:\n  " + "\n  ".join(errors)
