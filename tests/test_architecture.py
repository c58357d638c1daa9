"""The layout rules of the source tree, checked by parsing every file under ``src/`` with
:mod:`ast` (nothing is imported):

* the layer table of ``docs/conventions.md`` (:data:`MAY_IMPORT`): which part may import which,
  for imports at module level *and* inside functions (``controllers never import sim``, ``sim
  never draws``, ``vision does not depend on control``, ``plots never simulate``);
* no import circle between parts, except those listed in :data:`KNOWN_CYCLES`;
* no file above :data:`MAX_LINES` lines, except those listed in :data:`KNOWN_LONG`;
* every exception derives from ``smcvs.errors.SmcvsError``.

Each checker is a plain function of the files it is given, and is shown to fail on a
deliberate violation (the ``*_catches_*`` tests).
"""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: Modules every part may import: exceptions, validation, crash-safe output, spatial algebra.
BASE = {"errors", "_validate", "_io", "_atomic_files", "_manifest", "spatial", "environment",
        "smcvs"}  # smcvs: the package itself (__version__)
#: part -> the other parts it may import (besides :data:`BASE`); "*" means any.
MAY_IMPORT = {
    "errors": set(),
    "_validate": {"errors"},
    "_atomic_files": {"errors"},
    "_manifest": {"errors", "_atomic_files"},
    "_io": {"errors", "_atomic_files", "_manifest", "smcvs"},  # smcvs: __version__
    "spatial": {"errors", "_validate"},
    "environment": {"errors", "_validate", "_io"},
    "runfiles": {"errors", "_io"},                   # run folders: read by study and plots
    "robot": BASE,
    "vision": BASE,                                  # not control, sim, robot
    "control": BASE,                                 # never sim, plots, study, cli
    "sim": BASE | {"robot", "vision", "control"},    # never plots (sim never draws)
    "scenarios": BASE | {"robot", "vision", "control", "sim", "rsi"},  # rsi: servo set-ups
    "rsi": BASE | {"robot", "control", "sim"},       # sim: the emulator only
    "study": BASE | {"robot", "vision", "control", "sim", "scenarios", "plots", "runfiles"},
    "plots": BASE | {"robot", "vision", "runfiles"},  # never sim, study: plots read stored runs
    "cli": {"*"},
    "__main__": {"cli"},
    "smcvs": BASE,                                   # the package: the rest is loaded lazily
}
#: Import circles between parts that are known and not yet removed, as sorted tuples.
KNOWN_CYCLES = set()
#: Longest source file (lines).
MAX_LINES = 700
#: Files above MAX_LINES, known and not yet split (path relative to src/ -> reason).
KNOWN_LONG: dict = {}

#: the builtin exception classes (``ValueError``, ``RuntimeError``, ...)
BUILTIN_EXCEPTIONS = {name for name, obj in vars(builtins).items()
                      if isinstance(obj, type) and issubclass(obj, BaseException)}


def source_files(root: Path = SRC) -> list[Path]:
    """Every ``.py`` file below ``root``, sorted."""
    return sorted(root.rglob("*.py"))


def module_name(path: Path, root: Path) -> tuple[str, bool]:
    """``(dotted module name, is a package __init__)`` of a file below ``root``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    is_pkg = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_pkg else parts), is_pkg


def imports(path: Path, root: Path) -> list[tuple[int, str]]:
    """``(line, absolute dotted target)`` of every import in the file, at any depth (module
    level, functions, ``try`` blocks); ``from X import a`` gives ``X.a`` (a module or a name)."""
    mod, is_pkg = module_name(path, root)
    package = mod.split(".") if is_pkg else mod.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            out += [(node.lineno, f"{prefix}.{a.name}") for a in node.names]
    return out


def part_of(dotted: str, top: str = "smcvs") -> str | None:
    """The part (first sub-name) of a dotted smcvs name; ``None`` outside the package, ``top``
    for the package itself (``smcvs.__version__``)."""
    names = dotted.split(".")
    if names[0] != top:
        return None
    return names[1] if len(names) > 1 and not names[1].startswith("__v") else top


def _part_of_target(target: str, root: Path, top: str) -> str | None:
    part = part_of(target, top)
    if part in (None, top):
        return part
    # "from smcvs import __version__" or "from . import x" where x is not a module of the package
    sub = root / top / part
    return part if sub.is_dir() or sub.with_suffix(".py").exists() else top


def import_graph(files, root: Path = SRC, top: str = "smcvs") -> dict:
    """``{(part, imported part): [(file, line, target), ...]}`` across parts."""
    edges: dict = {}
    for path in files:
        mod, _ = module_name(path, root)
        src = part_of(mod, top)
        if src is None:
            continue
        for line, target in imports(path, root):
            dst = _part_of_target(target, root, top)
            if dst is not None and dst != src:
                edges.setdefault((src, dst), []).append((str(path.relative_to(root)), line, target))
    return edges


def layer_violations(files, root: Path = SRC, may_import=None) -> list[str]:
    """Imports that the layer table does not allow, as ``file:line part -> part (target)``."""
    may_import = MAY_IMPORT if may_import is None else may_import
    bad = []
    for (src, dst), where in sorted(import_graph(files, root).items()):
        allowed = may_import.get(src, set())
        if "*" in allowed or dst in allowed:
            continue
        bad += [f"{f}:{line} {src} -> {dst} ({target})" for f, line, target in where]
    return bad


def cycles(files, root: Path = SRC) -> set[tuple]:
    """The import circles between parts: each strongly connected set of parts (more than one
    part), as a sorted tuple (Tarjan's algorithm)."""
    graph: dict = {}
    for src, dst in import_graph(files, root):
        graph.setdefault(src, set()).add(dst)
        graph.setdefault(dst, set())
    index, low, stack, on, found = {}, {}, [], set(), set()

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.add(tuple(sorted(comp)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def long_files(files, root: Path = SRC, limit: int = MAX_LINES) -> dict:
    """``{path relative to root: line count}`` of the files above ``limit`` lines."""
    out = {}
    for path in files:
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > limit:
            out[str(path.relative_to(root))] = n
    return out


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


# --- the rules on the real tree -------------------------------------------------------------

def test_every_part_is_in_the_layer_table():
    parts = {part_of(module_name(p, SRC)[0]) for p in source_files()}
    assert parts - set(MAY_IMPORT) == set(), "add the new part to MAY_IMPORT (and the docs)"


def test_imports_follow_the_layer_table():
    assert layer_violations(source_files()) == []


def test_no_import_circle_between_parts():
    assert cycles(source_files()) == KNOWN_CYCLES


def test_no_file_above_700_lines():
    long = long_files(source_files())
    assert set(long) == set(KNOWN_LONG), long


def test_every_exception_derives_from_smcvs_error():
    assert exception_violations(source_files()) == []


# --- the checkers fail on deliberate violations ---------------------------------------------

def _tree(tmp_path, files: dict) -> Path:
    root = tmp_path / "src"
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    for d in [p for p in root.rglob("*") if p.is_dir()]:
        (d / "__init__.py").touch()
    return root


def test_layer_check_catches_a_controller_importing_the_simulator(tmp_path):
    root = _tree(tmp_path, {
        "smcvs/control/laws.py": "import numpy\nfrom ..errors import SmcvsError\n",
        "smcvs/control/bad.py": "def f():\n    from ..sim.loop import simulate  # hidden in a function\n",
        "smcvs/sim/loop.py": "from smcvs.control import laws\n",
        "smcvs/errors.py": "",
    })
    found = layer_violations(source_files(root), root)
    assert found == ["smcvs/control/bad.py:2 control -> sim (smcvs.sim.loop.simulate)"]


def test_layer_check_catches_vision_importing_control_and_sim_importing_plots(tmp_path):
    root = _tree(tmp_path, {
        "smcvs/vision/pbvs.py": "from smcvs.control.derivatives import jacobian_rate\n",
        "smcvs/sim/loop.py": "try:\n    from .. import plots\nexcept ImportError:\n    pass\n",
        "smcvs/plots/figures.py": "",
        "smcvs/control/derivatives.py": "",
    })
    found = layer_violations(source_files(root), root)
    assert [f.split(" (")[0] for f in found] == ["smcvs/sim/loop.py:2 sim -> plots",
                                                 "smcvs/vision/pbvs.py:1 vision -> control"]


def test_cycle_check_catches_a_circle(tmp_path):
    root = _tree(tmp_path, {
        "smcvs/sim/a.py": "from ..scenarios import b\n",
        "smcvs/scenarios/b.py": "from ..study import c\n",
        "smcvs/study/c.py": "def f():\n    import smcvs.sim.a\n",
        "smcvs/robot/d.py": "",
    })
    assert cycles(source_files(root), root) == {("scenarios", "sim", "study")}


def test_size_check_catches_a_long_file(tmp_path):
    root = _tree(tmp_path, {"smcvs/sim/big.py": "x = 1\n" * 701, "smcvs/sim/ok.py": "x = 1\n" * 700})
    assert long_files(source_files(root), root) == {"smcvs/sim/big.py": 701}


def test_exception_check_catches_a_plain_value_error(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from smcvs.errors import SmcvsError\n"
                   "class Good(SmcvsError, ValueError):\n    pass\n"
                   "class Child(Good):\n    pass\n"
                   "class Plain(ValueError):\n    pass\n"
                   "class Grandchild(Plain):\n    pass\n")
    found = exception_violations([bad])
    assert [v.split()[-1] for v in found] == ["Grandchild", "Plain"]
