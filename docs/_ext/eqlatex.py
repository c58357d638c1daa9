"""Plain-text equations of ``docs/equations.toml`` (Unicode: ``q̈_c = −K_a⁻¹ J_s⁺ sign(φ) u⁺``)
as LaTeX for MathJax (``\\ddot{q}_{c} = -K_{a}^{-1} J_{s}^{+} \\operatorname{sign}(\\varphi)
u^{+}``). An entry's ``latex`` field, when present, is used as it is."""

from __future__ import annotations

import re
import unicodedata

#: combining accents (after NFD decomposition: ė is e + U+0307) -> LaTeX accent
ACCENTS = {"\u0307": r"\dot", "\u0308": r"\ddot", "\u20db": r"\dddot", "\u0304": r"\bar"}
#: single characters -> LaTeX
SYMBOLS = {
    "φ": r"\varphi ", "Φ": r"\Phi ", "θ": r"\theta ", "τ": r"\tau ", "λ": r"\lambda ",
    "ε": r"\varepsilon ", "Δ": r"\Delta ", "Σ": r"\sum ", "∂": r"\partial ", "‖": r"\| ",
    "≤": r"\le ", "≥": r"\ge ", "∘": r"\circ ", "−": "-", "…": r"\dots ", "|": r"\vert ",
    "{": r"\{", "}": r"\}", "♯": r"^{\sharp}", "ᵀ": "^{T}", "⁺": "^{+}", "²": "^{2}",
    "₁": "_{1}", "₂": "_{2}", "*": "^{*}", "\x00": r" \mid ", "\x01": "^{-1}",
}
#: function names set upright
OPERATORS = ("sign", "adjoint", "sat", "det")


def to_latex(text: str) -> str:
    """The LaTeX form of one plain-text equation (see the module notes).

    Parameters
    ----------
    text : str
        The ``statement`` of an entry of the equation map.

    Returns
    -------
    str
        LaTeX math (without delimiters).
    """
    text = unicodedata.normalize("NFD", text).replace(" | ", "\x00").replace("⁻¹", "\x01")
    out, i = [], 0
    while i < len(text):
        ch = text[i]
        nxt = text[i + 1] if i + 1 < len(text) else ""
        if nxt in ACCENTS:  # base letter + combining accent
            out.append(f"{ACCENTS[nxt]}{{{SYMBOLS.get(ch, ch).strip()}}}")
            i += 2
            continue
        out.append(SYMBOLS.get(ch, ch))
        i += 1
    tex = "".join(out)
    tex = tex.replace("eig_min", r"\lambda_{\min}").replace("_ref", r"_{\mathrm{ref}}")
    tex = re.sub(r"\b(%s)\(" % "|".join(OPERATORS), r"\\operatorname{\1}(", tex)
    # subscripts of more than one character: K_j1 -> K_{j1}, d_cv -> d_{cv}
    tex = re.sub(r"_([A-Za-z0-9]{2,})", r"_{\1}", tex)
    tex = re.sub(r"_([A-Za-z0-9])(?![A-Za-z0-9{])", r"_{\1}", tex)
    # numbers side by side in a vector: [-1 1 -1] keeps its gaps
    tex = re.sub(r"(?<=\d)\s+(?=-?\d)", r"\\;", tex)
    return re.sub(r"  +", " ", tex).strip()
