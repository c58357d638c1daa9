"""The documentation: the equation map against the paper, its object paths, and the build.

* The map (``docs/equations.toml``) lists exactly the numbered equations of Secs. 3-7 of the
  paper (the method), and beyond them every other numbered equation, each in its section. The
  expected numbers are parsed from the paper's text, read from the folder named by the
  environment variable ``SMCVS_PAPER_DIR`` (the text is not shipped with the repository;
  ``python3 dev.py test`` sets it to ``../shared/paper`` when that folder exists). Unset, the
  lists written here are the fallback and the cross-check with the text is skipped, saying so.
  Nothing here, nor in the docs build, reads outside the repository otherwise.
* Every dotted path of the map imports, and each implementing object's docstring (or that of
  its class or module) cites its equation ("eq. 33", "eqs. 33-35", "(33)", ...).
* ``python -m sphinx -W --keep-going -b html docs OUT`` exits 0: warnings are errors.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MAP = DOCS / "equations.toml"
#: The paper's text file inside ``$SMCVS_PAPER_DIR``.
PAPER_FILE = "munoz-benavent-2018-smc-visual-servoing.txt"
PAPER_ENV = "SMCVS_PAPER_DIR"


def _paper_path() -> Path | None:
    folder = os.environ.get(PAPER_ENV)
    return Path(folder) / PAPER_FILE if folder else None


PAPER = _paper_path()
SECTIONS = (3, 4, 5, 6, 7)
#: Fallback only (the paper's text absent): eqs. 10-22 (Sec. 3), 23-41 (Sec. 4), 42-47 (Sec. 5),
#: none in Sec. 6, 48-57 (Sec. 7).
EXPECTED_FALLBACK = tuple(range(10, 58))
#: Fallback only: every numbered equation of the paper (Sec. 2: 1-9, Sec. 8: 58, Sec. 10: 59-64).
ALL_FALLBACK = tuple(range(1, 65))


def load_map() -> list[dict]:
    return tomllib.loads(MAP.read_text(encoding="utf-8"))["equation"]


def paper_equations(text: str) -> dict[int, int]:
    """``{equation number: top-level section}`` of every numbered equation of the paper's text.

    Sections are the lines ``N. TITLE IN CAPITALS``; an equation number is a ``\\tag{N}`` or a
    ``(N)`` ending a line (the extraction prints display equations either way).
    """
    heads = [(m.start(), int(m.group(1)))
             for m in re.finditer(r"(?m)^(\d+)\. [A-Z][A-Z ,\-]+$", text)]
    assert heads, "no section headings found in the paper's text"
    found: dict[int, int] = {}
    for m in re.finditer(r"\\tag\{(\d+)\}|\((\d+)\)[ \t]*(?:\$\$)?[ \t]*$", text, re.M):
        n = int(m.group(1) or m.group(2))
        before = [sec for pos, sec in heads if pos <= m.start()]
        if before:
            found.setdefault(n, before[-1])
    return found


def _skip_reason() -> str | None:
    """Why the paper's text cannot be read (``None`` when it can)."""
    if PAPER is None:
        return (f"{PAPER_ENV} is not set: the equation map is not cross-checked against the "
                f"paper's text (set it to the folder holding {PAPER_FILE})")
    if not PAPER.is_file():
        return f"{PAPER_ENV}={os.environ[PAPER_ENV]} has no {PAPER_FILE}: not cross-checked"
    return None


def expected_numbers() -> tuple[int, ...]:
    """The equation numbers of Secs. 3-7."""
    if _skip_reason():
        return EXPECTED_FALLBACK
    found = paper_equations(PAPER.read_text(encoding="utf-8"))
    return tuple(sorted(n for n, sec in found.items() if sec in SECTIONS))


_CITE = re.compile(r"\beqs?(?:\.\s*|\s+)\(?\s*(\d+(?:\s*\)?\s*(?:[-\u2013/,&]|and|or|to)\s*\(?\s*\d+)*)",
                   re.IGNORECASE)


def cited_equations(doc: str) -> set[int]:
    """Equation numbers a docstring cites: ``eq. 33``, ``Eqs. 33-35``, ``eqs. 27, 33 and 39``,
    ``eq. 53/57``, ``eq. (3)``, or a bare ``(33)``."""
    out: set[int] = set()
    for m in _CITE.finditer(doc or ""):
        tokens = re.findall(r"\d+|[-\u2013]|to", m.group(1))
        prev, rng = None, False
        for tok in tokens:
            if tok in ("-", "\u2013", "to"):
                rng = True
                continue
            n = int(tok)
            if rng and prev is not None and prev < n <= prev + 30:
                out.update(range(prev, n + 1))
            out.add(n)
            prev, rng = n, False
    out.update(int(n) for n in re.findall(r"\((\d+)\)", doc or ""))
    return out


def resolve(path: str):
    """``(object, [docstrings of the object, its enclosing classes and its module])``."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            module = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        break
    else:
        raise ImportError(path)
    obj, chain = module, []
    for name in parts[i:]:
        chain.append(obj)
        obj = getattr(obj, name)
    docs = [inspect.getdoc(obj) or ""] + [inspect.getdoc(c) or "" for c in chain[1:]]
    docs.append(inspect.getdoc(module) or "")
    return obj, docs


def test_paper_parser_finds_every_equation():
    if _skip_reason():
        pytest.skip(_skip_reason() + "; the map is checked against the fallback list")
    found = paper_equations(PAPER.read_text(encoding="utf-8"))
    assert sorted(found) == list(range(1, 65))          # eqs. 1-64, each once
    assert [n for n, s in found.items() if s == 2] == list(range(1, 10))
    assert expected_numbers() == EXPECTED_FALLBACK      # the fallback list is the text's


def _section(entry) -> int:
    return int(str(entry["section"]).split(".")[0])


def test_map_covers_exactly_the_equations_of_secs_3_to_7():
    entries = load_map()
    numbers = [e["number"] for e in entries]
    assert len(numbers) == len(set(numbers)), "an equation is listed twice"
    method = sorted(e["number"] for e in entries if _section(e) in SECTIONS)
    expected = expected_numbers()
    assert method == list(expected), (
        f"missing {sorted(set(expected) - set(method))}, extra {sorted(set(method) - set(expected))}")
    assert tomllib.loads(MAP.read_text(encoding="utf-8"))["method_sections"] == list(SECTIONS)


def test_map_covers_every_equation_of_the_paper_in_its_section():
    entries = load_map()
    if _skip_reason():
        assert sorted(e["number"] for e in entries) == list(ALL_FALLBACK)
        pytest.skip(_skip_reason() + " (sections)")
    found = paper_equations(PAPER.read_text(encoding="utf-8"))
    assert sorted(e["number"] for e in entries) == sorted(found)
    wrong = {e["number"]: (e["section"], found[e["number"]]) for e in entries
             if _section(e) != found[e["number"]]}
    assert not wrong, f"eq.: (section in the map, section in the paper): {wrong}"


def test_every_entry_is_complete():
    for e in load_map():
        where = f"eq. {e['number']}"
        assert e.get("section") and e.get("statement"), where
        assert e["status"] in ("implemented", "not implemented"), where
        if e["status"] == "implemented":
            assert e.get("objects"), f"{where}: implemented by nothing"
        else:
            assert e.get("reason") and not e.get("objects"), f"{where}: say why not implemented"


@pytest.mark.parametrize("entry", load_map(), ids=lambda e: f"eq{e['number']}")
def test_paths_resolve_and_cite_the_equation(entry):
    n = entry["number"]
    for path in entry.get("objects", []):
        assert path.startswith("smcvs."), path
        _, docs = resolve(path)
        cited = set().union(*(cited_equations(d) for d in docs))
        assert n in cited, f"eq. {n}: neither {path} nor its class or module cites it"
    for path in entry.get("see", []):
        resolve(path)


def test_citation_parser():
    assert cited_equations("eqs. 27, 33 and 39") == {27, 33, 39}
    assert cited_equations("Eqs. 59-64, and (22)") == {22, 59, 60, 61, 62, 63, 64}
    assert cited_equations("eq. 53/57; eq. (3); eqs. 10\u201311") == {3, 10, 11, 53, 57}
    assert 41 not in cited_equations("eq41 and Sec. 4.1")


@pytest.fixture(scope="module")
def docs_build(tmp_path_factory):
    """One Sphinx build per session: ``(process, wall time in s, html directory)``."""
    html = tmp_path_factory.mktemp("docs") / "html"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(DOCS), str(html)],
        cwd=ROOT, capture_output=True, text=True, timeout=300)  # a hang guard
    return proc, time.perf_counter() - t0, html


def test_docs_build_without_warnings(docs_build):
    proc, _, html = docs_build
    assert proc.returncode == 0, f"sphinx failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-8000:]}"
    assert (html / "equations.html").exists() and (html / "kuka.html").exists()
    assert "RSI_MOVECORR" in (html / "kuka.html").read_text(encoding="utf-8")  # README included


def test_docs_typeset_the_equations_offline(docs_build):
    """The equation map and the tutorials carry math for MathJax, which is loaded from the
    build's own _static folder (the vendored file), never from the network."""
    proc, _, html = docs_build
    assert proc.returncode == 0
    assert (html / "_static" / "mathjax" / "tex-svg-full.js").stat().st_size > 1_000_000
    for page in ("equations.html", "tutorials/positioning-tracking.html", "tutorials/torque.html"):
        text = (html / page).read_text(encoding="utf-8")
        scripts = [s.split("?")[0] for s in re.findall(r'<script[^>]*src="([^"]+)"', text)]
        assert any(s.endswith("_static/mathjax/tex-svg-full.js") for s in scripts), scripts
        assert not [s for s in scripts if "//" in s], f"{page} loads a script from the network"
        assert text.count('class="math') >= (64 if page == "equations.html" else 2), page


def test_every_statement_has_a_latex_form():
    """Each entry's LaTeX (its ``latex`` field or the converted statement) is plain ASCII TeX
    with balanced braces: no Unicode symbol is left unconverted."""
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from eqlatex import to_latex
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    for e in load_map():
        tex = e.get("latex") or to_latex(e["statement"])
        assert tex.isascii(), (e["number"], tex)
        depth = 0
        for ch in re.sub(r"\\[{}]", "", tex):
            depth += {"{": 1, "}": -1}.get(ch, 0)
            assert depth >= 0, (e["number"], tex)
        assert depth == 0, (e["number"], tex)
    assert to_latex("q̈_c = −K_a⁻¹ J_s⁺ sign(e + K_a ė) u⁺") == (
        r"\ddot{q}_{c} = -K_{a}^{-1} J_{s}^{+} \operatorname{sign}(e + K_{a} \dot{e}) u^{+}")


@pytest.mark.realtime
def test_docs_build_takes_under_90_s(docs_build):
    """Wall-clock: the build's time against 90 s (a loaded machine may miss it)."""
    proc, elapsed, _ = docs_build
    assert proc.returncode == 0
    assert elapsed < 90, f"the docs build took {elapsed:.0f} s"


def _python_blocks():
    for page in sorted(DOCS.rglob("*.md")):
        if "_build" in page.parts:
            continue
        text = page.read_text(encoding="utf-8")
        for k, m in enumerate(re.finditer(r"(?ms)^```python\n(.*?)^```", text)):
            yield pytest.param(m.group(1), id=f"{page.relative_to(DOCS)}#{k}")
    # the README's example (docs/kuka.md's servo example needs a camera and a KUKA: it is a
    # code-block directive, not a ```python fence)
    readme = (DOCS.parent / "README.md").read_text(encoding="utf-8")
    first = re.search(r"(?ms)^```python\n(.*?)^```", readme).group(1)
    yield pytest.param(first, id="README.md#0")


@pytest.mark.parametrize("code", list(_python_blocks()))
def test_python_examples_of_the_docs_run(code, tmp_path, monkeypatch):
    """Every Python example of the pages runs as printed (its output is quoted from a run)."""
    monkeypatch.chdir(tmp_path)
    printed = []

    def capture(*args, **kwargs):
        printed.append(" ".join(map(str, args)))
    exec(compile(code, "<docs example>", "exec"), {"__name__": "__docs__", "print": capture})
    # where a print line quotes its output in a comment (``print(...)  # 0.0128``), it holds
    quoted = re.findall(r"^print\(.*\)\s*#\s*(\S+)\s*$", code, re.M)
    for want, got in zip(quoted, printed):
        assert want in got, (want, got)
