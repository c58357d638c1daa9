"""The layout rules of the source tree, checked by parsing every file under ``src/`` with
:mod:`ast` (nothing is imported): every exception derives from ``smcvs.errors.SmcvsError``."""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: the builtin exception classes (``ValueError``, ``RuntimeError``, ...)
BUILTIN_EXCEPTIONS = {name for name, obj in vars(builtins).items()
                      if isinstance(obj, type) and issubclass(obj, BaseException)}


def source_files(root: Path = SRC) -> list[Path]:
    """Every ``.py`` file below ``root``, sorted."""
    return sorted(root.rglob("*.py"))


def _base_name(node: ast.expr) -> str:
    if isinstance(node, ast.Attribute):
        return node.attr
    return node.id if isinstance(node, ast.Name) else ""


def exception_violations(files) -> list[str]:
    """Classes that derive from a builtin exception without ``SmcvsError`` in their bases
    (followed by simple name across ``files``), as ``path:line Name``."""
    classes = {}
    for path in files:
        for node in ast.walk(ast.parse(Path(path).read_text(), str(path))):
            if isinstance(node, ast.ClassDef):
                classes[node.name] = (path, node.lineno, [_base_name(b) for b in node.bases])

    def chain(name, seen=()):
        if name in seen or name not in classes:
            return {name}
        out = {name}
        for base in classes[name][2]:
            out |= chain(base, seen + (name,))
        return out

    bad = []
    for name, (path, line, _) in sorted(classes.items()):
        ancestors = chain(name)
        if name != "SmcvsError" and ancestors & BUILTIN_EXCEPTIONS and "SmcvsError" not in ancestors:
            bad.append(f"{path}:{line} {name}")
    return bad


def test_every_exception_derives_from_smcvs_error():
    assert exception_violations(source_files()) == []


def test_exception_check_catches_a_plain_value_error(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from smcvs.errors import SmcvsError\n"
                   "class Good(SmcvsError, ValueError):\n    pass\n"
                   "class Child(Good):\n    pass\n"
                   "class Plain(ValueError):\n    pass\n"
                   "class Grandchild(Plain):\n    pass\n")
    found = exception_violations([bad])
    assert [v.split()[-1] for v in found] == ["Grandchild", "Plain"]
