"""The claims table: each statement of the paper beside our number, judged on an ensemble.

A sliding-mode run switches on ``sign(phi)`` near ``phi = 0``, so a change of ``q(0)`` at the
rounding level (another CPU, another BLAS) moves its maxima by several per cent, and an image
pipeline's noise depends on its seed. A claim is therefore judged on an *ensemble* of runs
(:data:`ENSEMBLE` members: ``q(0)`` perturbed at the :data:`Q0_PERTURBATION` level,
:func:`perturbations`, and a different noise seed for each member where there is image noise);
its numbers are reported as median and [min, max] over the members (:class:`Number`), and its
verdict (:func:`judge`) is

``"holds"``
    every member meets the paper's threshold (the row's ``criterion``, with its tolerance);
``"does not"``
    no member does;
``"mixed"``
    some do, some do not (the ensemble straddles the threshold: the number is not robust);
``"reported"``
    the paper gives no threshold to judge against, or a quick run is too short to judge.

A deterministic claim (no switching, no noise: e.g. a continuous law, or the initial state)
is an ensemble of one. :func:`compare` sets a claims table against a reference one (the
committed ``docs/reference/*/claims.json``): every number that moved beyond its tolerance and
every verdict that changed; :func:`merge_claims` puts the rows of the parts of one
reproduction into a reference (a part added or re-run without re-running the others).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError

__all__ = ["VERDICTS", "ENSEMBLE", "QUICK_ENSEMBLE", "Q0_PERTURBATION", "Number", "Claim",
           "judge", "perturbations", "jsonable", "count_verdicts", "load_claims", "compare",
           "format_comparison", "verdict_of", "number_ok", "merge_claims"]

#: The four verdicts of a claim, in the order the summaries count them.
VERDICTS = ("holds", "does not", "mixed", "reported")
#: Members of an ensemble in the full reproduction.
ENSEMBLE = 8
#: Members of an ensemble in the quick reproduction (never fewer than 8).
QUICK_ENSEMBLE = 8
#: Scale of the q(0) perturbation of the ensemble members (rad).
Q0_PERTURBATION = 1e-9
#: Default relative tolerance of a number of a switching or noisy run, for :func:`compare`.
RTOL = 0.25


def perturbations(members: int, n: int = 6, scale: float = Q0_PERTURBATION) -> np.ndarray:
    """The ``q(0)`` offsets of an ensemble: member 0 the nominal run, the others perturbed.

    Parameters
    ----------
    members : int
        Ensemble size.
    n : int
        Joints.
    scale : float
        Each offset's entries are uniform in ``[-scale, scale]`` (rad).

    Returns
    -------
    ndarray (members, n)
        Row 0 zeros; row ``k`` drawn from ``numpy.random.default_rng(k)`` (deterministic: the
        same offsets on every machine).
    """
    out = np.zeros((members, n))
    for k in range(1, members):
        out[k] = scale * np.random.default_rng(k).uniform(-1.0, 1.0, n)
    return out


def judge(passes) -> str:
    """The verdict of an ensemble from whether each member meets the criterion.

    Parameters
    ----------
    passes : sequence of bool, or None
        One entry per member; None (or empty) when the claim is not judged.

    Returns
    -------
    str
        ``"holds"`` (every member), ``"does not"`` (none), ``"mixed"`` or ``"reported"``.
    """
    if passes is None or len(passes) == 0:
        return "reported"
    n = sum(bool(p) for p in passes)
    return "holds" if n == len(passes) else "does not" if n == 0 else "mixed"


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _fmt(x, fmt) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else \
        "inf" if math.isinf(x) else format(x, fmt)


@dataclass
class Number:
    """One number of a claim over the ensemble.

    Parameters
    ----------
    name : str
        What it is (``"max ||e_T||, smc-acc-pinv"``).
    values : sequence of float
        One value per member (member 0 the nominal run); ``inf`` for a run that stopped.
    unit : str
        Its unit as shown (the values are scaled by ``scale`` for display only).
    scale : float
        Display factor (1e3 to show metres as mm).
    fmt : str
        Display format of each value.
    rtol, atol : float
        Tolerance of :func:`compare`: the median moved when
        ``|new - ref| > rtol |ref| + atol`` (in stored units).
    """

    name: str
    values: list
    unit: str = ""
    scale: float = 1.0
    fmt: str = ".3g"
    rtol: float = RTOL
    atol: float = 0.0

    def __post_init__(self):
        self.values = [float(v) for v in self.values]

    @property
    def median(self) -> float:
        """Median of the members' values (NaN for none)."""
        v = np.asarray(self.values)
        return float(np.median(v)) if len(v) else math.nan

    @property
    def min(self) -> float:
        """Smallest member value (NaN for none)."""
        return float(np.min(self.values)) if self.values else math.nan

    @property
    def max(self) -> float:
        """Largest member value (NaN for none)."""
        return float(np.max(self.values)) if self.values else math.nan

    def text(self) -> str:
        """``name median [min, max] unit`` (one value when the ensemble has one member)."""
        s = self.scale
        unit = f" {self.unit}" if self.unit else ""
        if len(self.values) == 1:
            return f"{self.name} {_fmt(self.median * s, self.fmt)}{unit}"
        return (f"{self.name} {_fmt(self.median * s, self.fmt)} [{_fmt(self.min * s, self.fmt)}, "
                f"{_fmt(self.max * s, self.fmt)}]{unit}")

    def to_dict(self) -> dict:
        """The JSON form: name, unit, scale, median, min, max, values (null for inf or NaN),
        rtol, atol."""
        return {"name": self.name, "unit": self.unit, "scale": self.scale,
                "median": _finite(self.median), "min": _finite(self.min),
                "max": _finite(self.max), "values": [_finite(v) for v in self.values],
                "rtol": self.rtol, "atol": self.atol}


@dataclass
class Claim:
    """One row of the claims table.

    Parameters
    ----------
    id : str
        Unique id (``"10.2-below-0.7mm-smc-acc-pinv"``).
    section : str
        The paper's section and figures.
    paper : str
        The paper's words.
    numbers : list of Number
        Our numbers over the ensemble; the first is the headline.
    criterion : str
        What each member must meet, with its threshold and tolerance ("" when reported).
    passes : list of bool or None
        Whether each member meets the criterion (None: not judged).
    note : str
        Context: how the number is measured, the nominal run's details.
    part : str
        The part of the reproduction (:data:`smcvs.study.reproduce.PARTS`) that produced it.
    """

    id: str
    section: str
    paper: str
    numbers: list
    criterion: str = ""
    passes: list | None = None
    note: str = ""
    part: str = ""

    @property
    def verdict(self) -> str:
        """:func:`judge` of the members' passes."""
        return judge(self.passes)

    @property
    def members(self) -> int:
        """Ensemble size: the most values any of the numbers has."""
        return max((len(n.values) for n in self.numbers), default=0)

    def ours(self) -> str:
        """The numbers as text: ``median [min, max]`` each."""
        return "; ".join(n.text() for n in self.numbers)

    def to_dict(self) -> dict:
        """The JSON row of ``claims.json``."""
        p = None if self.passes is None else [bool(x) for x in self.passes]
        return {"id": self.id, "section": self.section, "paper": self.paper,
                "ours": self.ours(), "verdict": self.verdict, "criterion": self.criterion,
                "members": self.members, "passing": None if p is None else sum(p),
                "passes": p, "note": self.note, "part": self.part,
                "numbers": [n.to_dict() for n in self.numbers]}


def jsonable(x):
    """``default=`` of :func:`json.dumps` for NumPy values (the one conversion helper).

    Parameters
    ----------
    x : object
        A value :mod:`json` cannot serialise.

    Returns
    -------
    object
        A list for an array, a Python scalar for a NumPy scalar.

    Raises
    ------
    TypeError
        For anything else.
    """
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def number_ok(n) -> bool:
    """Whether a stored number (:meth:`Number.to_dict`) has the shape the readers use.

    Parameters
    ----------
    n : object
        One entry of a row's ``numbers``.

    Returns
    -------
    bool
        True for a dict with a string ``name`` (and ``unit``) and real or null ``median``,
        ``min``, ``max``, ``rtol``, ``atol``, ``scale`` and ``values``.
    """
    real = lambda v: v is None or isinstance(v, (int, float)) and not isinstance(v, bool)
    return (isinstance(n, dict) and isinstance(n.get("name"), str)
            and isinstance(n.get("unit", ""), str)
            and all(real(n.get(k)) for k in ("median", "min", "max", "rtol", "atol"))
            and real(n.get("scale", 1.0)) and n.get("scale", 1.0) is not None
            and isinstance(n.get("values", []), list)
            and all(real(v) for v in n.get("values", [])))


def verdict_of(row: dict) -> str:
    """The verdict of a stored row (``verdict``, or the legacy ``holds`` true/false/null).

    Parameters
    ----------
    row : dict
        A row of a stored ``claims.json``.

    Returns
    -------
    str
        One of :data:`VERDICTS`.
    """
    if "verdict" in row:
        return row["verdict"]
    return {True: "holds", False: "does not", None: "reported"}[row.get("holds")]


def count_verdicts(rows) -> dict:
    """``{verdict: count}`` over claim rows, every verdict present.

    Parameters
    ----------
    rows : iterable of dict or Claim
        Stored rows or :class:`Claim` objects.

    Returns
    -------
    dict
        Count of each of :data:`VERDICTS`, in that order.
    """
    n = dict.fromkeys(VERDICTS, 0)
    for r in rows:
        n[r.verdict if isinstance(r, Claim) else verdict_of(r)] += 1
    return n


def load_claims(path, name: str = "--compare") -> dict:
    """Read a ``claims.json`` (or a folder holding one) as a reference.

    Parameters
    ----------
    path : str or Path
        The file, or a reproduction folder (``claims.json`` inside).
    name : str
        The option named in the error.

    Returns
    -------
    dict
        ``{"meta": ..., "claims": [...]}`` as stored.

    Raises
    ------
    ParameterError
        If the file is missing, unreadable, or not a claims table (no ``claims`` list of rows
        with ``id`` and a verdict).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "claims.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError(name, str(path), "no such reference claims.json") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ParameterError(name, str(path), f"unreadable reference: {exc}") from None
    rows = data.get("claims") if isinstance(data, dict) else None
    if not isinstance(rows, list) or not all(
            isinstance(r, dict) and isinstance(r.get("id"), str)
            and (r["verdict"] in VERDICTS if "verdict" in r else
                 r.get("holds", 0) is None or isinstance(r.get("holds"), bool))
            and isinstance(r.get("numbers", []), list)
            and all(number_ok(n) for n in r.get("numbers", []))
            for r in rows):
        raise ParameterError(name, str(path), "is not a claims table (a 'claims' list of rows "
                             "with an id and a verdict)")
    if not isinstance(data.get("meta", {}), dict):
        raise ParameterError(name, str(path), "has a 'meta' that is not an object")
    return data


def _moved(new: dict, ref: dict) -> bool:
    a, b = new.get("median"), ref.get("median")
    if a is None or b is None:
        return (a is None) != (b is None)
    return abs(a - b) > ref.get("rtol", RTOL) * abs(b) + ref.get("atol", 0.0)


def compare(new: dict, ref: dict) -> dict:
    """Set a claims table against a reference.

    Parameters
    ----------
    new, ref : dict
        Parsed ``claims.json`` contents (``{"meta", "claims"}``).

    Returns
    -------
    dict
        ``verdicts``: ``[(id, ref verdict, new verdict)]`` for every row whose verdict changed
        (a row of a part that ran but is missing from one side counts, with verdict
        ``"absent"``); ``numbers``: ``[(id, name, ref median, new median, rtol, atol)]`` for
        every number whose median moved beyond the reference row's tolerance;
        ``compared``: rows compared; ``warnings``: differences of the setting (quick against
        full, other parts) that make the comparison partial.
    """
    warnings = []
    nm, rm = new.get("meta", {}), ref.get("meta", {})
    if nm.get("quick") != rm.get("quick"):
        warnings.append(f"the reference is a {'quick' if rm.get('quick') else 'full'} "
                        f"reproduction, this one {'quick' if nm.get('quick') else 'full'}")
    parts = set(nm.get("parts") or []) & set(rm.get("parts") or []) or None
    pick = lambda rows: {r["id"]: r for r in rows
                         if parts is None or r.get("part", "") in parts or not r.get("part")}
    N, R = pick(new["claims"]), pick(ref["claims"])
    if parts is not None and set(nm.get("parts") or []) != set(rm.get("parts") or []):
        warnings.append("only the parts both ran are compared: " + ", ".join(sorted(parts)))
    verdicts, numbers = [], []
    for cid in list(R) + [c for c in N if c not in R]:
        a = verdict_of(R[cid]) if cid in R else "absent"
        b = verdict_of(N[cid]) if cid in N else "absent"
        if a != b:
            verdicts.append((cid, a, b))
        if cid in R and cid in N:
            rn = {n["name"]: n for n in R[cid].get("numbers", [])}
            for n in N[cid].get("numbers", []):
                r = rn.get(n["name"])
                if r is not None and _moved(n, r):
                    numbers.append((cid, n["name"], r.get("median"), n.get("median"),
                                    r.get("rtol", RTOL), r.get("atol", 0.0)))
    return {"verdicts": verdicts, "numbers": numbers, "compared": len(set(N) & set(R)),
            "warnings": warnings}


def format_comparison(result: dict, ref_name: str) -> list[str]:
    """The lines :func:`compare`'s result prints (one a changed verdict or a moved number).

    Parameters
    ----------
    result : dict
        What :func:`compare` returned.
    ref_name : str
        How the lines name the reference.

    Returns
    -------
    list of str
        A summary line, the warnings, then one line a changed verdict and a moved number.
    """
    g = lambda x: "none" if x is None else f"{x:.4g}"
    lines = [f"compare with {ref_name}: {result['compared']} claims compared, "
             f"{len(result['verdicts'])} verdicts changed, {len(result['numbers'])} numbers "
             "moved beyond their tolerance"]
    lines += [f"  note: {w}" for w in result["warnings"]]
    lines += [f"  verdict changed: {cid}: {a} -> {b}" for cid, a, b in result["verdicts"]]
    lines += [f"  number moved: {cid}: {name}: median {g(a)} -> {g(b)} (tolerance "
              f"{rt:g} x |ref| + {at:g})" for cid, name, a, b, rt, at in result["numbers"]]
    return lines


def merge_claims(ref: dict, new: dict) -> dict:
    """A claims table with ``new``'s parts put into ``ref`` (a reference updated part by part).

    The rows of ``ref`` produced by a part that ``new`` ran are replaced by ``new``'s; the
    other parts' rows are kept as they are. So a committed reference gains a new part, or one
    part is re-run, without re-running the others (``smcvs report DIR --merge-into REF``).

    Parameters
    ----------
    ref, new : dict
        Parsed ``claims.json`` contents (``{"meta", "claims"}``, :func:`load_claims`), both
        quick or both full.

    Returns
    -------
    dict
        ``{"meta", "claims"}``: ``ref``'s meta with ``parts`` the union (``ref``'s order, then
        ``new``'s other parts), the rows grouped by part in that order.

    Raises
    ------
    ParameterError
        If one is quick and the other full, or ``new`` names no parts.
    """
    rm, nm = ref.get("meta", {}), new.get("meta", {})
    if bool(rm.get("quick")) != bool(nm.get("quick")):
        raise ParameterError("--merge-into", "quick" if rm.get("quick") else "full",
                             "cannot take the rows of a "
                             + ("quick" if nm.get("quick") else "full") + " reproduction")
    nparts = list(nm.get("parts") or [])
    if not nparts:
        raise ParameterError("DIR", nparts, "names no parts in its claims.json meta")
    parts = list(rm.get("parts") or []) + [p for p in nparts if p not in (rm.get("parts") or [])]
    kept = [r for r in ref["claims"] if r.get("part", "") not in nparts]
    rows = kept + [r for r in new["claims"] if r.get("part", "") in nparts]
    order = {p: i for i, p in enumerate(parts)}
    rows = sorted(rows, key=lambda r: order.get(r.get("part", ""), -1))  # stable in a part
    return {"meta": {**rm, "parts": parts}, "claims": rows}
