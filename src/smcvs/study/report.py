"""The reproduction report: one self-contained HTML page from a stored ``smcvs reproduce`` folder.

``write_report(out)`` reads what :func:`smcvs.study.reproduce.reproduce` stored in ``out``
(``claims.json``, ``timing.json``, ``figures/*.png``, the runs' ``summary.json``) and writes
``out/report.html``: a summary table (holds / does not / mixed / reported / not yet covered),
then one section per section of the paper in its numbering (:data:`PAPER_ORDER`: 6.1, 7.3, 7.4,
8, 9, 10.1, 10.2, 10.3, 11; the parts beyond the paper last) with, for each claim, the headline
number (median [min, max] over the ensemble) and the verdict first, the paper's words, the
criterion and the notes folded in ``<details>``, and its figure beside it (embedded as PNG data,
so the page works offline and can be mailed as one file); then, for each part of the
reproduction, the exact command that re-creates it and the parameters of every stored run behind
it; and the versions of smcvs and its dependencies and the machine the reproduction ran on.

:func:`results_markdown` renders the claims table of a stored ``claims.json`` as Markdown (the
generated ``docs/results.md``).

Nothing is re-computed: the page shows the stored numbers. The page has no script and no
external reference.
"""

from __future__ import annotations

import base64
import html
import json
import platform
import re
import sys
from pathlib import Path

from .. import _io
from ..errors import ParameterError
from .claims import VERDICTS, count_verdicts, number_ok as _number_ok, verdict_of

from ._report_sections import _FIGURE_OWNER, _VERDICT, NOT_COVERED, PAPER_ORDER, SECTIONS

__all__ = ["SECTIONS", "PAPER_ORDER", "NOT_COVERED", "environment", "figure_files", "section_of",
           "write_report", "results_markdown"]

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1200px;
padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;width:100%;margin:.8em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.3em .5em;vertical-align:top;text-align:left}
th{background:#f0f0f0}td.verdict{font-weight:bold;white-space:nowrap}
.holds{background:#e3f4e3}.fails{background:#fbe3e3}.reported{background:#eef0f7}
.mixed{background:#fdf0d8}td.fig img{max-width:360px}td.num{font-family:monospace}
.uncovered{background:#fff6db}
figure{margin:1em 0;text-align:center}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.85em;color:#555}
pre,code{background:#f6f6f6;font-size:.85em}pre{padding:.6em;overflow-x:auto}
details{margin:.5em 0}summary{cursor:pointer;font-weight:bold}
.summary td,.summary th{font-size:1.05em;text-align:center}
"""


def environment() -> dict:
    """Describe the software and the machine a reproduction runs on.

    Returns
    -------
    dict
        ``python`` (version string), ``platform`` (OS and architecture), ``cpu`` (model name,
        from ``/proc/cpuinfo`` where present), ``cores`` (logical CPUs), ``smcvs_commit``
        (the git commit of the source tree, where it is a checkout), ``lock`` (in a checkout:
        whether the installed versions are those of ``requirements/run.txt``, else the
        differing ones) and ``packages``: the installed versions of smcvs and of every runtime
        dependency, direct or indirect (:func:`smcvs.environment.installed_versions`).
    """
    import os

    from ..environment import RUN_LOCK, installed_versions, lock_differences, read_lock

    packages = installed_versions()
    try:
        lock = read_lock(RUN_LOCK)
    except (OSError, ValueError) as exc:
        locked = f"no lock file ({exc.__class__.__name__})"
    else:
        diff = lock_differences(installed_versions(lock), lock)
        locked = (f"requirements/run.txt: all {len(lock)} as locked" if not diff else
                  f"requirements/run.txt: {len(diff)} of {len(lock)} differ: " + ", ".join(
                      f"{k} {d['installed']} (locked {d['locked']})" for k, d in diff.items()))
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"python": sys.version.split()[0], "platform": platform.platform(), "cpu": cpu,
            "cores": os.cpu_count(), "smcvs_commit": _commit(), "lock": locked,
            "packages": packages}


def _commit() -> str:
    """The git commit of the smcvs source tree (``+ local changes`` when dirty), if any."""
    import subprocess
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        if rev.returncode != 0:
            return "not a git checkout"
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--", "."],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (no git)"
    return rev.stdout.strip() + (" + local changes" if dirty else "")


def figure_files(claim: dict, available) -> list[str]:
    """The figure files (names in ``figures/``) that show a claim.

    A claim's ``section`` field names the paper's figures (``"Fig. 2"``, ``"Figs. 10-11"``),
    which map to our ``figNN_*.png``; claims without a paper figure map by their id
    (``torque-<case>`` -> ``torque_<case>.png``, ``adaptive-<law>`` -> ``adaptive_<law>.png``,
    ``6.1-ibvs-*`` -> ``ibvs_*``, ``8-eye-to-hand-*`` -> ``eye_to_hand_*``, ``beyond-tv-*``
    -> ``beyond_noise_chattering.png``, other ``beyond-*`` -> ``beyond_noise_errors.png``, the
    eq. 59 readings -> Figs. 10-11, the Sec. 3.1 gain bound -> that run's time-series figure).

    Parameters
    ----------
    claim : dict
        One row of ``claims.json`` (keys ``id`` and ``section`` are used).
    available : iterable of str
        The file names present in the reproduction's ``figures/`` folder.

    Returns
    -------
    list of str
        The matching file names, sorted; empty when no stored figure shows the claim.
    """
    names = sorted(available)
    cid, section = claim["id"], claim.get("section", "")
    nums = set()
    for a, b in re.findall(r"Figs?\.\s*(\d+)(?:\s*-\s*(\d+))?", section):
        nums.update(range(int(a), int(b or a) + 1))
    if cid.startswith("10.3-low-level-readings"):
        nums.update((10, 11))
    picked = {n for n in names for k in nums if n.startswith(f"fig{k:02d}_")}
    m = re.match(r"3\.1-gain-bound-(positioning|tracking)-(.+)$", cid)
    if m:
        picked.update(n for n in names if re.match(rf"fig\d\d_{m[1]}_{re.escape(m[2])}\.png$", n))
    if cid.startswith("torque-"):
        own = f"torque_{cid[len('torque-'):]}.png"
        picked.add(own if own in names else "torque_errors.png")
    if cid.startswith("adaptive-"):
        law = cid[len("adaptive-"):]
        picked.add("adaptive_huang_vs_plestan.png" if law == "huang2008" else f"adaptive_{law}.png")
    if cid.startswith("6.1-ibvs"):
        picked.update(n for n in names if n.startswith("ibvs_"))
    if cid.startswith("8-eye-to-hand"):
        picked.update(n for n in names if n.startswith("eye_to_hand_"))
    if cid.startswith("beyond-"):
        picked.add("beyond_noise_chattering.png" if cid.startswith("beyond-tv-")
                   else "beyond_noise_errors.png")
    return sorted(p for p in picked if p in names)


def _part_of(claim: dict) -> str:
    if "part" in claim:
        return claim["part"]
    cid = claim["id"]
    for prefix, part in (("torque-", "torque"), ("adaptive-", "adaptive"), ("beyond-", "beyond"),
                         ("10.3-", "robustness"),
                         ("11.", "experiment"), ("6.1-", "experiment"), ("8-", "experiment")):
        if cid.startswith(prefix):
            return part
    return "simulation"


def _owner(fig: str) -> str:
    for pattern, part in _FIGURE_OWNER:
        if re.match(pattern, fig):
            return part
    return "other"


def _img(data: bytes) -> str:
    return f"data:image/png;base64,{base64.b64encode(data).decode('ascii')}"


_PNG = b"\x89PNG\r\n\x1a\n"
_TEXT_FIELDS = ("id", "section", "paper", "ours")


def _bad(field: str, value, reason: str):
    return ParameterError(f"claims.json {field}", value, reason)


def _check_claims(stored) -> tuple[list, dict]:
    """The claims and meta of a parsed ``claims.json``, with every field the page uses checked."""
    if not isinstance(stored, dict):
        raise _bad("top level", type(stored).__name__, "must be an object with claims and meta")
    rows, meta = stored.get("claims"), stored.get("meta")
    if not isinstance(rows, list):
        raise _bad("claims", type(rows).__name__, "must be a list of claim objects")
    if not isinstance(meta, dict):
        raise _bad("meta", type(meta).__name__, "must be an object")
    seen = set()
    for i, r in enumerate(rows):
        if not isinstance(r, dict):
            raise _bad(f"claims[{i}]", r, "must be an object")
        for key in _TEXT_FIELDS:
            if not isinstance(r.get(key), str):
                raise _bad(f"claims[{i}].{key}", r.get(key), "must be a string")
        for key in ("note", "part"):
            if key in r and not isinstance(r[key], str):
                raise _bad(f"claims[{i}].{key}", r[key], "must be a string")
        if not r["id"] or r["id"] in seen:
            raise _bad(f"claims[{i}].id", r["id"], "must be a unique, non-empty string")
        seen.add(r["id"])
        if "verdict" in r:
            if r["verdict"] not in VERDICTS:
                raise _bad(f"claims[{i}].verdict", r["verdict"],
                           "must be one of " + ", ".join(VERDICTS))
        elif "holds" not in r or r["holds"] not in (True, False, None) or \
                isinstance(r["holds"], (int, float)) and not isinstance(r["holds"], bool):
            raise _bad(f"claims[{i}].holds", r.get("holds"), "must be true, false or null "
                       "(or give a verdict)")
        for key in ("criterion",):
            if key in r and not isinstance(r[key], str):
                raise _bad(f"claims[{i}].{key}", r[key], "must be a string")
        if "numbers" in r and not (isinstance(r["numbers"], list) and all(
                _number_ok(n) for n in r["numbers"])):
            raise _bad(f"claims[{i}].numbers", r["numbers"], "must be a list of numbers (name, "
                       "unit, scale, median, min, max, values)")
        if "passes" in r and r["passes"] is not None and not (
                isinstance(r["passes"], list) and all(isinstance(x, bool) for x in r["passes"])):
            raise _bad(f"claims[{i}].passes", r["passes"], "must be null or a list of booleans")
        for key in ("members", "passing"):
            if key in r and r[key] is not None and (not isinstance(r[key], int)
                                                    or isinstance(r[key], bool)):
                raise _bad(f"claims[{i}].{key}", r[key], "must be an integer or null")
    num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    checks = {"quick": lambda v: isinstance(v, bool), "wall_time": num,
              "version": lambda v: isinstance(v, (str, int, float)),
              "parts": lambda v: isinstance(v, list) and all(isinstance(p, str) for p in v),
              "part_times": lambda v: isinstance(v, dict) and all(num(x) for x in v.values()),
              "durations": lambda v: isinstance(v, dict),
              "environment": lambda v: isinstance(v, dict) and isinstance(
                  v.get("packages", {}), dict)}
    for key, ok in checks.items():
        if key in meta and not ok(meta[key]):
            raise _bad(f"meta.{key}", meta[key], "has the wrong type")
    return rows, meta


def _load(out: Path):
    """Read and check a reproduction folder: claims, figures (name -> PNG bytes), the
    manifest (or None) and the figures left out with why."""
    try:
        got = _io.read_files(out, ["claims.json"], name="out", require_manifest=False,
                             what="reproduction folder")
    except ParameterError as exc:
        if "has no claims.json" in str(exc) or "does not list it" in str(exc):
            raise ParameterError("out", str(out), "holds no claims.json (run smcvs reproduce "
                                 "--out there first)") from None
        raise
    manifest = got[None]
    try:
        stored = json.loads(got["claims.json"].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ParameterError("out", str(out), f"has an unreadable claims.json: {exc}") from None
    rows, meta = _check_claims(stored)
    figures, skipped = {}, []
    if manifest is not None:  # only the figures the manifest lists, checked against it
        names = [f for f in manifest["files"] if f.startswith("figures/") and f.endswith(".png")
                 and f.count("/") == 1]
        data = _io.read_files(out, names, name="out", what="reproduction folder")
        candidates = {f.split("/", 1)[1]: data[f] for f in names}
    else:  # real files inside the folder only: no symbolic link, nothing outside it
        candidates = {}
        fig_dir = out / "figures"
        inside = fig_dir.is_dir() and not fig_dir.is_symlink() and \
            fig_dir.resolve().parent == out.resolve()
        for p in sorted(fig_dir.glob("*.png")) if inside else []:
            if p.is_symlink() or not p.is_file():
                skipped.append(f"{p.name} (a symbolic link or not a regular file)")
                continue
            try:
                candidates[p.name] = p.read_bytes()
            except OSError as exc:
                skipped.append(f"{p.name} ({exc.strerror})")
    for fname, blob in candidates.items():
        if blob.startswith(_PNG):
            figures[fname] = blob
        else:
            skipped.append(f"{fname} (not a PNG image)")
    return rows, meta, figures, manifest, skipped


def _anchor(name: str) -> str:
    return "fig-" + re.sub(r"[^A-Za-z0-9_-]", "-", name)


def _runs(out: Path, folders, manifest=None) -> list[tuple[str, dict]]:
    from .runner import load_summary, parse_summary

    found = []
    for folder in folders:
        if manifest is not None:  # the run folders the manifest lists, each checked
            dirs = [out / f for f in manifest["folders"] if f == folder or
                    f.startswith(folder + "/")]
        else:
            dirs = [p.parent for p in sorted((out / folder).glob("**/summary.json"))
                    if not p.is_symlink() and out.resolve() in p.resolve().parents]
        for d in sorted(dirs):
            rel = str(d.relative_to(out))
            if (d / _io.MANIFEST).exists() or manifest is not None:
                found.append((rel, load_summary(d)))  # checked against its manifest
                continue
            try:
                data = (d / "summary.json").read_bytes()
            except OSError as exc:
                raise ParameterError(f"{rel}/summary.json", str(out), f"cannot be read: "
                                     f"{exc.strerror}") from None
            found.append((rel, parse_summary(data, f"{rel}/summary.json")))
    return found


def _command(part: str, meta: dict, out: Path) -> str:
    quick = " --quick" if meta.get("quick") else ""
    return f"smcvs reproduce --parts {part}{quick} --out {_io.display_path(out)}"


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _headline(r) -> str:
    nums = r.get("numbers") or []
    if not nums:
        return r["ours"]
    n = nums[0]
    g = lambda x: "nan" if x is None else f"{x * n.get('scale', 1.0):.3g}"
    unit = f" {n['unit']}" if n.get("unit") else ""
    if len(n.get("values", [])) <= 1:
        return f"{n['name']}: {g(n.get('median'))}{unit}"
    return f"{n['name']}: {g(n.get('median'))} [{g(n.get('min'))}, {g(n.get('max'))}]{unit}"


def _claim_table(rows, figs_of, fig_data, shown) -> list[str]:
    """One row a claim: headline number and verdict first, the rest folded; each figure
    embedded (once, in the first row that shows it) beside its row, linked from the others."""
    h = ["<table><tr><th>id</th><th>our number: median [min, max] over the ensemble</th>"
         "<th>verdict</th><th>the paper, the criterion, every number</th><th>figure</th></tr>"]
    for r in rows:
        v = verdict_of(r)
        label, cls = _VERDICT[v]
        if r.get("passes") is not None and r.get("members"):
            label += f" ({r.get('passing', sum(bool(x) for x in r['passes']))}/{r['members']})"
        cells = []
        for f in figs_of[r["id"]]:
            if f in shown:
                cells.append(f'<a href="#{_anchor(f)}">{_e(f)}</a>')
            else:
                shown.add(f)
                cells.append(f'<figure id="{_anchor(f)}"><img src="{_img(fig_data[f])}" '
                             f'alt="{_e(f)}"><figcaption>{_e(f)}</figcaption></figure>')
        details = (f"<p><b>{_e(r['section'])}</b>: &ldquo;{_e(r['paper'])}&rdquo;</p>"
                   f"<p><b>criterion</b>: {_e(r.get('criterion') or 'none (reported)')}</p>"
                   f"<p><b>we get</b>: {_e(r['ours'])}</p>")
        if r.get("passes") is not None:
            details += ("<p><b>members meeting it</b>: "
                        + _e(" ".join("yes" if x else "no" for x in r["passes"])) + "</p>")
        if r.get("note"):
            details += f"<p><b>note</b>: {_e(r['note'])}</p>"
        h.append(f'<tr class="{cls}" id="claim-{_e(r["id"])}"><td><code>{_e(r["id"])}</code></td>'
                 f'<td class="num">{_e(_headline(r))}</td><td class="verdict">{_e(label)}</td>'
                 f"<td><details><summary>{_e(r['section'])}: criterion and notes</summary>"
                 f"{details}</details></td><td class=\"fig\">{' '.join(cells) or '-'}</td></tr>")
    h.append("</table>")
    return h


def _run_table(runs) -> list[str]:
    if not runs:
        return ["<p>No stored runs.</p>"]
    keys = ("scenario", "controller", "ts", "duration", "errors", "status", "engine")
    h = [f"<details><summary>Parameters of the {len(runs)} stored runs behind these numbers"
         "</summary><table><tr><th>run folder</th>"
         + "".join(f"<th>{k}</th>" for k in keys) + "<th>all parameters</th></tr>"]
    for path, s in runs:
        cells = "".join(f"<td>{_e(json.dumps(s.get(k)) if isinstance(s.get(k), dict) else s.get(k, ''))}</td>"
                        for k in keys)
        params = json.dumps(s.get("parameters", {}), indent=1, sort_keys=True)
        h.append(f"<tr><td><code>{_e(path)}</code></td>{cells}"
                 f"<td><details><summary>json</summary><pre>{_e(params)}</pre></details></td></tr>")
    h.append("</table></details>")
    return h


def _timing(out: Path, meta: dict, manifest) -> dict:
    """``timing.json`` of the folder (wall times, the machine), or the legacy fields of meta."""
    t = {k: meta[k] for k in ("wall_time", "part_times") if k in meta}
    try:
        got = _io.read_files(out, ["timing.json"], name="out", require_manifest=False,
                             what="reproduction folder")
        data = json.loads(got["timing.json"].decode("utf-8"))
    except (ParameterError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return t
    if isinstance(data, dict):
        num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
        if num(data.get("wall_time")):
            t["wall_time"] = data["wall_time"]
        if isinstance(data.get("part_times"), dict) and all(
                num(x) for x in data["part_times"].values()):
            t["part_times"] = data["part_times"]
        if isinstance(data.get("machine"), dict):
            t["machine"] = data["machine"]
    return t


def section_of(claim: dict) -> str:
    """The anchor of the report section (:data:`PAPER_ORDER`) that shows a claim.

    Parameters
    ----------
    claim : dict
        A row of ``claims.json`` (its ``id`` is used).

    Returns
    -------
    str
        The anchor, e.g. ``"sec-10.2"``; ``"beyond"`` for the parts beyond the paper.
    """
    for anchor, _, test in PAPER_ORDER:
        if test(claim["id"]):
            return anchor
    return PAPER_ORDER[-1][0]


def write_report(out) -> Path:
    """Write ``out/report.html`` from a stored reproduction folder.

    Sections follow the paper's numbering (:data:`PAPER_ORDER`), the parts beyond the paper
    last; each row shows its headline number (median [min, max] over the ensemble) and verdict
    first, the paper's words, the criterion and the notes folded (``<details>``), its figure
    beside it.

    Parameters
    ----------
    out : str or pathlib.Path
        A folder written by ``smcvs reproduce --out``: it must hold ``claims.json``; the
        figures (``figures/*.png``), ``timing.json`` and the runs' ``summary.json`` files are
        shown where present.

    Returns
    -------
    pathlib.Path
        The path of the written ``report.html``.

    Raises
    ------
    ParameterError
        If ``out`` is not a folder or holds no readable ``claims.json``.
    """
    out = Path(out)
    if not out.is_dir():
        raise ParameterError("out", str(out), "is not a folder")
    rows, meta, fig_data, manifest, skipped = _load(out)
    timing = _timing(out, meta, manifest)
    available = sorted(fig_data)
    figs_of = {r["id"]: figure_files(r, available) for r in rows}
    by_part: dict[str, list] = {}
    by_sec: dict[str, list] = {}
    for r in rows:
        by_part.setdefault(_part_of(r), []).append(r)
        by_sec.setdefault(section_of(r), []).append(r)
    ran = meta.get("parts", list(by_part))
    not_run = [p for p in SECTIONS if p not in ran]
    n = count_verdicts(rows)
    n_unc = len(NOT_COVERED) + len(not_run)
    env = meta.get("environment")
    quick = meta.get("quick", False)
    ensemble = meta.get("ensemble") or {}
    part_times = timing.get("part_times", {})

    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         '<meta name="viewport" content="width=device-width, initial-scale=1">',
         "<title>smcvs reproduction report</title>", f"<style>{_CSS}</style></head><body>",
         "<h1>smcvs: reproduction of Mu&ntilde;oz-Benavent et al. 2018, &ldquo;Sliding mode "
         "control for robust and smooth reference tracking in robot visual servoing&rdquo;</h1>",
         f"<p>Generated from <code>{_e(_io.display_path(out))}</code> by <code>smcvs reproduce"
         f"{' --quick' if quick else ''}</code> (smcvs {_e(meta.get('version', '?'))}, "
         f"{timing.get('wall_time', 0):.0f} s"
         + (": " + ", ".join(f"{_e(k)} {v:.0f} s" for k, v in part_times.items())
            if part_times else "") + ")."
         + (" <strong>Quick run</strong>: shortened durations "
            + _e(json.dumps(meta.get("durations", {}))) + "; claims that need the full "
            "length are reported, not judged." if quick else "") + "</p>",
         '<h2 id="summary">Summary</h2><table class="summary"><tr><th>holds</th>'
         "<th>does not</th><th>mixed</th><th>reported (no verdict)</th><th>not yet covered</th>"
         "<th>all claims</th></tr>",
         f'<tr><td class="holds">{n["holds"]}</td><td class="fails">{n["does not"]}</td>'
         f'<td class="mixed">{n["mixed"]}</td><td class="reported">{n["reported"]}</td>'
         f'<td class="uncovered">{n_unc}</td><td>{len(rows)}</td></tr></table>',
         "<p>Every number of a switching or noisy run comes from an ensemble"
         + (f" of {_e(ensemble.get('members'))} runs (q(0) perturbed at the "
            f"{_e(ensemble.get('q0_perturbation'))} rad level, one pixel-noise seed a member "
            "where there is image noise)" if ensemble else "")
         + ", shown as median [min, max]. A claim <em>holds</em> when every member meets the "
         "stated criterion (its threshold and tolerance are in the row), <em>does not</em> when "
         "none does, <em>mixed</em> when some do, and is <em>reported</em> when the paper gives "
         "no number to judge against (or a quick run is too short to judge). Nothing is tuned "
         "toward the paper.</p>",
         "<table><tr><th>section</th><th>claims</th><th>holds</th><th>does not</th>"
         "<th>mixed</th><th>reported</th></tr>"]
    for anchor, title, _ in PAPER_ORDER:
        srow = by_sec.get(anchor, [])
        if not srow:
            continue
        c = count_verdicts(srow)
        h.append(f'<tr><td><a href="#{anchor}">{_e(title)}</a></td><td>{len(srow)}</td>'
                 + "".join(f"<td>{c[v]}</td>" for v in VERDICTS) + "</tr>")
    h.append("</table>")
    shown: set = set()
    for anchor, title, _ in PAPER_ORDER:
        srow = by_sec.get(anchor, [])
        if not srow:
            continue
        h.append(f'<h2 id="{anchor}">{_e(title)}</h2>')
        h += _claim_table(srow, figs_of, fig_data, shown)
    h.append('<h2 id="parts">The parts of the reproduction: commands, times, stored runs</h2>')
    for part, (title, folders) in SECTIONS.items():
        h.append(f'<h3 id="part-{part}">{_e(title)}</h3>')
        if part in not_run:
            h.append(f"<p class='uncovered'>Not run in this reproduction. Run it with "
                     f"<code>{_e(_command(part, meta, out))}</code>.</p>")
            continue
        prow = by_part.get(part, [])
        c = count_verdicts(prow)
        t = part_times.get(part)
        h.append(f"<p>{len(prow)} claims: " + ", ".join(f"{c[v]} {v}" for v in VERDICTS)
                 + (f"; {t:.0f} s" if t is not None else "") + ".</p>")
        for f in available:
            if _owner(f) == part and f not in shown:
                shown.add(f)
                h.append(f'<figure id="{_anchor(f)}"><img src="{_img(fig_data[f])}" '
                         f'alt="{_e(f)}"><figcaption>{_e(f)}</figcaption></figure>')
        h.append(f"<p>Re-create this part: <code>{_e(_command(part, meta, out))}</code></p>")
        h += _run_table(_runs(out, folders, manifest))
    rest = [f for f in available if f not in shown]
    if rest:
        h.append('<h2 id="part-other">Other figures</h2>')
        for f in rest:
            h.append(f'<figure id="{_anchor(f)}"><img src="{_img(fig_data[f])}" alt="{_e(f)}">'
                     f"<figcaption>{_e(f)}</figcaption></figure>")
    if skipped:
        h.append("<p>Not embedded (only PNG files inside the folder are): "
                 + ", ".join(_e(s) for s in skipped) + "</p>")
    h.append('<h2 id="not-covered">Not yet covered</h2><table class="uncovered"><tr>'
             "<th>section</th><th>the paper says</th><th>why not here</th></tr>")
    for sec, what, why in NOT_COVERED:
        h.append(f"<tr><td>{_e(sec)}</td><td>{_e(what)}</td><td>{_e(why)}</td></tr>")
    for part in not_run:
        h.append(f"<tr><td>{_e(SECTIONS[part][0])}</td><td>(every claim of this part)</td>"
                 f"<td>not run: <code>{_e(_command(part, meta, out))}</code></td></tr>")
    h.append("</table>")
    h.append('<h2 id="environment">Software and machine</h2>')
    if env is None:
        env = environment()
        h.append("<p>claims.json records no environment; these are the versions of the machine "
                 "that wrote this report.</p>")
    env = {**timing.get("machine", {}), **env}
    h.append("<table>" + "".join(
        f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in env.items() if k != "packages")
        + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>"
                  for k, v in (env.get("packages") or {}).items()) + "</table>")
    h.append("</body></html>")
    with _io.folder_transaction(out, "reproduction", update=True, name="out") as stage:
        _io.write_text(stage / "report.html", "\n".join(h) + "\n")
    return out / "report.html"


def results_markdown(stored: dict, source: str) -> str:
    """The claims table of a parsed ``claims.json`` as a Markdown page (``docs/results.md``).

    Parameters
    ----------
    stored : dict
        ``{"meta", "claims"}`` as :func:`smcvs.study.reproduce.reproduce` writes them.
    source : str
        How the page names the file it was generated from.

    Returns
    -------
    str
        The page: counts of each verdict, the ensemble, then one table a section of the
        paper (:data:`PAPER_ORDER`) with id, headline number (median [min, max]), members
        meeting the criterion, verdict and criterion. Deterministic: the same input gives the
        same bytes.
    """
    rows, meta = _check_claims(stored)
    n = count_verdicts(rows)
    ens = meta.get("ensemble") or {}
    pk = (meta.get("environment") or {}).get("packages") or {}
    cell = lambda x: str(x).replace("|", "\\|").replace("\n", " ")
    lines = ["# Results: the paper's claims against our numbers", "",
             f"<!-- generated by `smcvs report {source} --markdown docs/results.md` from "
             f"`{source}/claims.json`; do not edit by hand -->", "",
             f"Generated from the committed {'quick' if meta.get('quick') else 'full'} reference "
             f"`{source}/claims.json` (smcvs {meta.get('version', '?')}"
             + (", " + ", ".join(f"{k} {pk[k]}" for k in ("numpy", "scipy", "numba",
                                                         "opencv-python-headless") if k in pk)
                if pk else "") + ").", "",
             f"**{len(rows)} claims: {n['holds']} hold, {n['does not']} do not, {n['mixed']} "
             f"mixed, {n['reported']} reported.**", ""]
    if ens:
        lines += [f"Every number of a switching or noisy run is an ensemble statistic: "
                  f"{ens.get('members')} runs with q(0) perturbed at the "
                  f"{ens.get('q0_perturbation')} rad level (and pixel-noise seeds "
                  f"0-{int(ens.get('members', 1)) - 1} for the Sec. 11 twin), shown as median "
                  "[min, max]. A claim holds when every member meets the criterion, does not "
                  "when none does, and is mixed otherwise; `members` counts the members that "
                  "meet it.", ""]
    by_sec: dict = {}
    for r in rows:
        by_sec.setdefault(section_of(r), []).append(r)
    for anchor, title, _ in PAPER_ORDER:
        srow = by_sec.get(anchor)
        if not srow:
            continue
        lines += [f"## {title}", "", "| id | our number: median [min, max] | members | verdict "
                  "| criterion |", "|---|---|---|---|---|"]
        for r in srow:
            m = "-" if r.get("passes") is None else f"{r.get('passing')}/{r.get('members')}"
            lines.append(f"| `{r['id']}` | {cell(_headline(r))} | {m} | {verdict_of(r)} | "
                         f"{cell(r.get('criterion') or 'reported')} |")
        lines.append("")
    return "\n".join(lines)[:-1] + "\n" if lines[-1] == "" else "\n".join(lines) + "\n"
