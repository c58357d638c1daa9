"""Two small Sphinx directives for the smcvs documentation.

``.. smcvs-automodules:: PACKAGE``
    The package's docstring, then every public submodule of it (names not starting with
    ``_``, found on disk with :mod:`pkgutil`, so a new module appears without editing the
    docs) with ``automodule`` and ``:members:``. Option ``:modules-only:`` leaves out the
    subpackages (used for the top-level ``smcvs`` page).

``.. smcvs-equation-map::``
    The equation map, generated from ``docs/equations.toml``: one row an equation, with the
    implementing objects as cross-references or the reason it is not implemented, and the
    counts (all equations, and those of the method's sections, ``method_sections``). The
    statements are typeset (``:math:``, MathJax): an entry's ``latex`` field, or its plain-text
    ``statement`` converted by :func:`eqlatex.to_latex`.
"""

from __future__ import annotations

import importlib
import pkgutil
import tomllib
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

from eqlatex import to_latex

EQUATIONS = Path(__file__).resolve().parents[1] / "equations.toml"


def load_equations(path: Path = EQUATIONS) -> dict:
    """The parsed equation map (``paper``, ``method_sections``, ``equation`` sorted by number)."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["equation"] = sorted(data.get("equation", []), key=lambda e: e["number"])
    return data


def public_submodules(package: str, modules_only: bool = False) -> list[str]:
    """Dotted names of the public submodules of ``package``, sorted."""
    pkg = importlib.import_module(package)
    names = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("_") or (modules_only and info.ispkg):
            continue
        names.append(f"{package}.{info.name}")
    return sorted(names)


class AutoModules(SphinxDirective):
    required_arguments = 1
    option_spec = {"modules-only": directives.flag}

    def run(self):
        package = self.arguments[0]
        lines = [f".. automodule:: {package}", ""]
        for name in public_submodules(package, "modules-only" in self.options):
            mod = importlib.import_module(name)
            self.env.note_dependency(mod.__file__)
            lines += [name, "-" * len(name), "", f".. automodule:: {name}",
                      "   :members:", "   :show-inheritance:", ""]
        content = StringList(lines, source=self.get_source_info()[0])
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(self.state, content, node)
        return node.children


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


class EquationMap(SphinxDirective):
    has_content = False

    def run(self):
        self.env.note_dependency(str(EQUATIONS))
        data = load_equations()
        eqs = data["equation"]
        method = set(data.get("method_sections", ()))

        def count(entries):
            done = sum(e["status"] == "implemented" for e in entries)
            return f"{done} implemented, {len(entries) - done} not implemented"

        core = [e for e in eqs if int(str(e["section"]).split(".")[0]) in method]
        lines = [
            f"{len(eqs)} equations (eqs. {eqs[0]['number']}-{eqs[-1]['number']}): {count(eqs)}; "
            f"of them, the {len(core)} of the method (Secs. "
            f"{min(method)}-{max(method)}): {count(core)}.", "",
            ".. list-table::", "   :header-rows: 1", "   :widths: 6 6 38 50", "   :class: eqmap", "",
            "   * - Eq.", "     - Sec.", "     - Statement", "     - Implemented by",
        ]
        for e in eqs:
            lines += [f"   * - {e['number']}", f"     - {e['section']}",
                      f"     - :math:`{e.get('latex') or to_latex(e['statement'])}`"]
            if e["status"] == "implemented":
                cell = ", ".join(f":py:obj:`{p}`" for p in e["objects"])
                cell += f" — {_cell(e['how'])}" if e.get("how") else ""
            else:
                cell = f"*not implemented*: {_cell(e['reason'])}"
            if e.get("see"):
                cell += " See " + ", ".join(f":py:obj:`{p}`" for p in e["see"]) + "."
            lines.append(f"     - {cell}")
        content = StringList(lines, source=self.get_source_info()[0])
        node = nodes.container()
        node.document = self.state.document
        self.state.nested_parse(content, self.content_offset, node)
        return node.children


def setup(app):
    app.add_directive("smcvs-automodules", AutoModules)
    app.add_directive("smcvs-equation-map", EquationMap)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
