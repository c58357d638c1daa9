"""The reproduction report: one self-contained HTML page from a stored ``smcvs reproduce`` folder.

``write_report(out)`` reads what :func:`smcvs.study.reproduce.reproduce` stored in ``out``
(``claims.json``, ``figures/*.png``, the runs' ``summary.json``) and writes ``out/report.html``:
a summary table (claims reproduced / not reproduced / reported / not yet covered), then one
block per part of the paper (Secs. 7.3, 7.4, 9-10.2, 10.3, 11) with, for each claim, the
paper's words, our number, the verdict and a link to its figure; the figures themselves
(embedded as PNG data, so the page works offline and can be mailed as one file); the exact
command that re-creates the part; the parameters of every stored run behind it; and the
versions of smcvs and its dependencies and the machine the reproduction ran on.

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

__all__ = ["SECTIONS", "NOT_COVERED", "environment", "figure_files", "write_report"]

#: The reproduction's parts in the paper's order: part name -> (title, stored-run folders).
SECTIONS = {
    "adaptive": ("Sec. 7.3 - switching-gain selection: adaptive gains (beyond the paper)",
                 ("runs/adaptive",)),
    "torque": ("Sec. 7.4 - adaptation to dynamic robot control (torque-level laws)",
               ("runs/torque",)),
    "simulation": ("Secs. 9-10.2 - simulated positioning and tracking tasks "
                   "(with the Sec. 3.1 gain bound and the Sec. 5.3 equivalence)",
                   ("runs/positioning", "runs/tracking")),
    "robustness": ("Sec. 10.3 - robustness against modelling errors and the sampling time",
                   ("robustness",)),
    "experiment": ("Sec. 11 - the experiments, on the digital twin (multi-rate, noisy vision)",
                   ("runs/experiment-positioning", "runs/experiment-tracking",
                    "runs/ibvs-positioning", "runs/eye-to-hand-positioning")),
}

#: Statements of the paper that no claim of the reproduction judges, with why and where
#: else (if anywhere) they are checked. Each counts as "not yet covered".
NOT_COVERED = (
    ("3.2", "higher-order invariance: the sliding mode of the higher-order surface keeps the "
            "original constraint phi = 0",
     "a property of the surfaces, checked by the unit tests (tests/test_control.py), not a "
     "number of a run"),
    ("6.2 / 11.3", "the proposed SMC is smoother than earlier SMCs for VS because it yields "
                   "continuous joint velocities",
     "qualitative in the paper; the comparison laws of refs. [25-36] are not implemented"),
    ("6.4", "low computational cost",
     "measured by the benchmarks (python3 dev.py bench, benchmarks/results.json), not by "
     "the reproduction"),
    ("11.1 ii", "the server thread runs at 4 ms as the robot requires",
     "needs a real KUKA controller; the RSI link is tested against an emulator and its "
     "timing by benchmarks/bench_rsi.py (issue 5: this machine's scheduler stalls)"),
    ("11.2-11.3", "the numbers of the real robot, camera and marker screen (Figs. 14-18)",
     "reproduced on the digital twin of Sec. 11 only; no camera or robot is attached here"),
)

#: Which part owns a figure, by file-name pattern (figures of no part go to "other").
_FIGURE_OWNER = (
    (r"fig(0[2-9])_|tracking_error_norm", "simulation"),
    (r"fig1[0-2]_", "robustness"),
    (r"fig1[3-8]_|ibvs_|eye_to_hand_", "experiment"),
    (r"torque_", "torque"),
    (r"adaptive_", "adaptive"),
)

_VERDICT = {True: ("yes", "holds"), False: ("no", "fails"), None: ("reported", "reported")}

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1200px;
padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;width:100%;margin:.8em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.3em .5em;vertical-align:top;text-align:left}
th{background:#f0f0f0}td.verdict{font-weight:bold;white-space:nowrap}
.holds{background:#e3f4e3}.fails{background:#fbe3e3}.reported{background:#eef0f7}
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
    ``6.1-ibvs-*`` -> ``ibvs_*``, ``8-eye-to-hand-*`` -> ``eye_to_hand_*``, the eq. 59 readings
    -> Figs. 10-11, the Sec. 3.1 gain bound -> that run's time-series figure).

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
    return sorted(p for p in picked if p in names)


def _part_of(claim: dict) -> str:
    if "part" in claim:
        return claim["part"]
    cid = claim["id"]
    for prefix, part in (("torque-", "torque"), ("adaptive-", "adaptive"), ("10.3-", "robustness"),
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
        if "holds" not in r or r["holds"] not in (True, False, None) or \
                isinstance(r["holds"], (int, float)) and not isinstance(r["holds"], bool):
            raise _bad(f"claims[{i}].holds", r.get("holds"), "must be true, false or null")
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


def _claim_table(rows, figs_of) -> list[str]:
    h = ["<table><tr><th>id</th><th>section</th><th>the paper says</th><th>we get</th>"
         "<th>verdict</th><th>note</th><th>figure</th></tr>"]
    for r in rows:
        label, cls = _VERDICT[r["holds"]]
        links = " ".join(f'<a href="#{_anchor(f)}">{_e(f)}</a>' for f in figs_of[r["id"]]) or "-"
        h.append(f'<tr class="{cls}" id="claim-{_e(r["id"])}"><td><code>{_e(r["id"])}</code></td>'
                 f"<td>{_e(r['section'])}</td><td>{_e(r['paper'])}</td><td>{_e(r['ours'])}</td>"
                 f'<td class="verdict">{label}</td><td>{_e(r.get("note", ""))}</td>'
                 f"<td>{links}</td></tr>")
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


def write_report(out) -> Path:
    """Write ``out/report.html`` from a stored reproduction folder.

    Parameters
    ----------
    out : str or pathlib.Path
        A folder written by ``smcvs reproduce --out``: it must hold ``claims.json``; the
        figures (``figures/*.png``) and the runs' ``summary.json`` files are shown where present.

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
    available = sorted(fig_data)
    figs_of = {r["id"]: figure_files(r, available) for r in rows}
    by_part: dict[str, list] = {}
    for r in rows:
        by_part.setdefault(_part_of(r), []).append(r)
    ran = meta.get("parts", list(by_part))
    not_run = [p for p in SECTIONS if p not in ran]
    n_hold = sum(r["holds"] is True for r in rows)
    n_fail = sum(r["holds"] is False for r in rows)
    n_rep = sum(r["holds"] is None for r in rows)
    n_unc = len(NOT_COVERED) + len(not_run)
    env = meta.get("environment")
    quick = meta.get("quick", False)

    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         '<meta name="viewport" content="width=device-width, initial-scale=1">',
         "<title>smcvs reproduction report</title>", f"<style>{_CSS}</style></head><body>",
         "<h1>smcvs: reproduction of Mu&ntilde;oz-Benavent et al. 2018, &ldquo;Sliding mode "
         "control for robust and smooth reference tracking in robot visual servoing&rdquo;</h1>",
         f"<p>Generated from <code>{_e(_io.display_path(out))}</code> by <code>smcvs reproduce"
         f"{' --quick' if quick else ''}</code> (smcvs {_e(meta.get('version', '?'))}, "
         f"{meta.get('wall_time', 0):.0f} s"
         + (": " + ", ".join(f"{_e(k)} {v:.0f} s" for k, v in meta.get("part_times", {}).items())
            if meta.get("part_times") else "") + ")."
         + (" <strong>Quick run</strong>: shortened durations "
            + _e(json.dumps(meta.get("durations", {}))) + "; claims that need the full "
            "length are reported, not judged." if quick else "") + "</p>",
         '<h2 id="summary">Summary</h2><table class="summary"><tr><th>claims reproduced</th>'
         "<th>not reproduced</th><th>reported (no verdict)</th><th>not yet covered</th>"
         "<th>all claims</th></tr>",
         f'<tr><td class="holds">{n_hold}</td><td class="fails">{n_fail}</td>'
         f'<td class="reported">{n_rep}</td><td class="uncovered">{n_unc}</td>'
         f"<td>{len(rows)}</td></tr></table>",
         "<p>A claim is <em>reproduced</em> when our number meets the stated criterion (see each "
         "row's note), <em>not reproduced</em> when it does not, and <em>reported</em> when the "
         "paper gives no number to judge against (or a quick run is too short to judge). Nothing "
         "is tuned toward the paper.</p>",
         "<table><tr><th>part</th><th>claims</th><th>yes</th><th>no</th><th>reported</th>"
         "<th>time (s)</th></tr>"]
    for part, (title, _) in SECTIONS.items():
        prow = by_part.get(part, [])
        t = meta.get("part_times", {}).get(part)
        h.append(f'<tr><td><a href="#part-{part}">{_e(title)}</a></td><td>{len(prow)}</td>'
                 f"<td>{sum(r['holds'] is True for r in prow)}</td>"
                 f"<td>{sum(r['holds'] is False for r in prow)}</td>"
                 f"<td>{sum(r['holds'] is None for r in prow)}</td>"
                 f"<td>{'not run' if part in not_run else (f'{t:.0f}' if t is not None else '-')}"
                 "</td></tr>")
    h.append("</table>")
    shown = set()
    for part, (title, folders) in SECTIONS.items():
        h.append(f'<h2 id="part-{part}">{_e(title)}</h2>')
        if part in not_run:
            h.append(f"<p class='uncovered'>Not run in this reproduction. Run it with "
                     f"<code>{_e(_command(part, meta, out))}</code>.</p>")
            continue
        prow = by_part.get(part, [])
        h += _claim_table(prow, figs_of)
        figs = [f for r in prow for f in figs_of[r["id"]]]
        figs += [f for f in available if _owner(f) == part]
        for f in dict.fromkeys(figs):
            if f in shown:
                continue
            shown.add(f)
            h.append(f'<figure id="{_anchor(f)}"><img src="{_img(fig_data[f])}" alt="{_e(f)}">'
                     f"<figcaption>{_e(f)}</figcaption></figure>")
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
    h.append("<table>" + "".join(
        f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in env.items() if k != "packages")
        + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>"
                  for k, v in env.get("packages", {}).items()) + "</table>")
    h.append("</body></html>")
    with _io.folder_transaction(out, "reproduction", update=True, name="out") as stage:
        _io.write_text(stage / "report.html", "\n".join(h) + "\n")
    return out / "report.html"
