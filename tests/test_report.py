"""The reproduction report (``report.html``): its content, and how a real browser renders it."""

from __future__ import annotations

import json
import re

import pytest

from smcvs.cli import main
from smcvs.errors import ParameterError
from smcvs.study.report import NOT_COVERED, figure_files, write_report


def _stored(out):
    return json.loads((out / "claims.json").read_text())


def test_quick_reproduction_ends_with_the_report(quick_reproduction):
    page = (quick_reproduction / "report.html").read_text()
    stored = _stored(quick_reproduction)
    rows = stored["claims"]
    # one table row per claim, with its verdict
    ids = re.findall(r'<tr class="(holds|fails|mixed|reported)" id="claim-([^"]+)"', page)
    assert sorted(i for _, i in ids) == sorted(r["id"] for r in rows)  # grouped by section
    assert len(set(i for _, i in ids)) == len(rows)
    verdict = {"holds": "holds", "does not": "fails", "mixed": "mixed", "reported": "reported"}
    shown = {i: cls for cls, i in ids}
    assert all(shown[r["id"]] == verdict[r["verdict"]] for r in rows)
    # the summary counts agree with claims.json
    n = [sum(r["verdict"] == v for r in rows) for v in ("holds", "does not", "mixed", "reported")]
    assert (f'<td class="holds">{n[0]}</td><td class="fails">{n[1]}</td>'
            f'<td class="mixed">{n[2]}</td><td class="reported">{n[3]}</td>'
            f'<td class="uncovered">{len(NOT_COVERED)}</td>') in page
    # sections in the paper's numbering, the parts beyond the paper last
    order = [m for m in re.findall(r'<h2 id="(sec-[0-9.]+|beyond)">', page)]
    assert order[:2] == ["sec-6.1", "sec-7.3"] and order[-2:] == ["sec-11", "beyond"]
    assert order.index("sec-9") < order.index("sec-10.2") < order.index("sec-10.3")
    # each row: headline (median [min, max]) and verdict first, the rest folded
    row = re.search(r'<tr class="\w+" id="claim-10\.2-below-0\.7mm-smc-acc-pinv">(.*?)</tr>',
                    page, re.S)[1]
    cells = re.findall(r"<td[^>]*>(.*?)</td>", row, re.S)
    assert re.search(r"max \|\|e_T\|\|, smc-acc-pinv: [0-9.]+ \[[0-9.]+, [0-9.]+\] mm", cells[1])
    assert cells[2].startswith("holds (8/8)")
    assert cells[3].startswith("<details>") and "criterion" in cells[3]
    # every figure is embedded exactly once, and nothing is fetched from elsewhere
    figs = sorted(p.name for p in (quick_reproduction / "figures").glob("*.png"))
    assert len(re.findall(r'<img src="data:image/png;base64,', page)) == len(figs)
    assert not re.search(r'(src|href)="(?!data:|#)', page)
    # the exact command of each part, the environment it ran on
    for part in stored["meta"]["parts"]:
        assert f"smcvs reproduce --parts {part} --quick --out" in page
    env = stored["meta"]["environment"]
    machine = json.loads((quick_reproduction / "timing.json").read_text())["machine"]
    assert env["packages"]["numpy"] in page and machine["cpu"] in page
    assert machine["smcvs_commit"] and machine["smcvs_commit"] in page
    # each part lists the parameters of its stored runs
    assert "runs/tracking/smc-acc-pinv" in page and "robustness/dh/smc-jerk-pinv" in page


def test_every_claim_is_tagged_with_its_part(quick_reproduction):
    rows = _stored(quick_reproduction)["claims"]
    parts = {r["part"] for r in rows}
    assert parts == {"simulation", "robustness", "experiment", "torque", "adaptive", "beyond"}
    assert {r["id"] for r in rows if r["part"] == "robustness"} >= {"10.3-ts-smc-smc-jerk-pinv"}
    assert all(r["verdict"] in ("holds", "does not", "mixed", "reported") for r in rows)


def test_figures_follow_the_paper_numbers():
    avail = ["fig02_positioning_path.png", "fig03_positioning_smc-acc-pinv.png",
             "fig04_positioning_smc-jerk-pinv.png", "fig10_robustness.png",
             "fig11_robustness.png", "torque_errors.png", "torque_ct-acc-exact.png",
             "adaptive_huang_vs_plestan.png", "ibvs_positioning_paths.png"]
    f = lambda cid, sec="": figure_files({"id": cid, "section": sec}, avail)
    assert f("9.2-straight-line", "9.2 / Fig. 2") == ["fig02_positioning_path.png"]
    assert f("x", "9.2 / Figs. 3-4") == ["fig03_positioning_smc-acc-pinv.png",
                                         "fig04_positioning_smc-jerk-pinv.png"]
    assert f("10.3-low-level-readings-smc-acc-pinv", "10.3 eq. 59") == [
        "fig10_robustness.png", "fig11_robustness.png"]
    assert f("torque-ct-acc-exact") == ["torque_ct-acc-exact.png"]
    assert f("torque-eq53-mass+20") == ["torque_errors.png"]
    assert f("adaptive-huang2008") == ["adaptive_huang_vs_plestan.png"]
    assert f("3.1-gain-bound-positioning-smc-jerk-pinv", "3.1 eqs. 13, 22") == [
        "fig04_positioning_smc-jerk-pinv.png"]
    assert f("6.1-ibvs-converges") == ["ibvs_positioning_paths.png"]
    assert f("9.2-x", "9.2 / Fig. 7") == []  # a figure that was not stored is not linked
    beyond = ["beyond_noise_errors.png", "beyond_noise_chattering.png"]
    g = lambda cid: figure_files({"id": cid, "section": "beyond / 11.2 (0.25 px)"}, beyond)
    assert g("beyond-tv-sec10-sta-acc-pinv") == ["beyond_noise_chattering.png"]
    assert g("beyond-11.2-tracking-sta-acc-pinv-model") == ["beyond_noise_errors.png"]


def test_report_of_a_partial_reproduction_lists_what_was_not_run(tmp_path):
    meta = {"quick": True, "version": "0", "wall_time": 1.0, "parts": ["torque"],
            "part_times": {"torque": 1.0}}
    rows = [{"id": "torque-ct-acc-exact", "section": "7.4", "paper": "a <b>", "ours": "1 & 2",
             "holds": True, "note": "", "part": "torque"}]
    (tmp_path / "claims.json").write_text(json.dumps({"meta": meta, "claims": rows}))
    page = write_report(tmp_path).read_text()
    assert "a &lt;b&gt;" in page and "1 &amp; 2" in page  # text is escaped
    assert "smcvs reproduce --parts robustness --quick --out" in page
    assert f'<td class="uncovered">{len(NOT_COVERED) + 5}</td>' in page  # five parts not run
    assert "records no environment" in page


def test_bad_folders_name_the_parameter(tmp_path, capsys):
    with pytest.raises(ParameterError, match="out.*no claims.json"):
        write_report(tmp_path)
    (tmp_path / "claims.json").write_text("{not json")
    with pytest.raises(ParameterError, match="unreadable claims.json"):
        write_report(tmp_path)
    with pytest.raises(ParameterError, match="not a folder"):
        write_report(tmp_path / "missing")
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_report_command_rewrites_the_page(quick_reproduction, tmp_path):
    import shutil
    out = tmp_path / "copy"
    shutil.copytree(quick_reproduction, out)
    (out / "report.html").unlink()
    assert main(["report", str(out)]) == 0
    assert (out / "report.html").read_text() == (quick_reproduction / "report.html").read_text(
    ).replace(str(quick_reproduction), str(out))


def test_report_renders_in_headless_chromium(quick_reproduction, tmp_path):
    """Chromium (Debian's package) loads the page offline: no console error, no request to
    anywhere, every image decoded, one claims-table row per claim; a screenshot is taken."""
    from _browser import ARGS, chromium
    sync_api = pytest.importorskip("playwright.sync_api")
    exe = chromium()
    page_path = quick_reproduction / "report.html"
    claims = _stored(quick_reproduction)["claims"]
    n_figs = len(list((quick_reproduction / "figures").glob("*.png")))
    problems, requests = [], []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: m.type == "error" and problems.append(m.text))
            page.on("pageerror", lambda e: problems.append(str(e)))

            def route(r):
                url = r.request.url
                if url.startswith(("file:", "data:")):
                    r.continue_()
                else:
                    requests.append(url)
                    r.abort()
            page.route("**/*", route)
            page.goto(page_path.as_uri(), wait_until="load")
            images = page.evaluate(
                "Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth])")
            rows = page.evaluate(
                "Array.from(document.querySelectorAll('tr[id^=\"claim-\"]')).map(r => r.id)")
            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot), full_page=False)
        finally:
            browser.close()
    assert problems == [], problems
    assert requests == [], requests
    assert len(images) == n_figs > 20
    assert all(complete and width > 0 for _, complete, width in images), images
    assert sorted(rows) == sorted(f"claim-{c['id']}" for c in claims)
    assert len(set(rows)) == len(claims)
    from PIL import Image
    with Image.open(shot) as im:
        assert im.size == (1280, 900)
        lo, hi = im.convert("L").getextrema()
        assert hi - lo > 100  # the page drew something, not a blank screen


def test_run_figure_layouts_follow_the_paper(tmp_path):
    import numpy as np

    from smcvs.plots.figures import run_figure
    t = np.linspace(0, 1, 50)
    sig = {"t": t, "e": np.outer(t, np.ones(6)), "qd": np.outer(t, np.ones(6)),
           "qdd": np.outer(t, np.ones(6)), "phi": np.outer(t, np.ones(6))}
    assert run_figure(sig, "Fig. 8", tmp_path / "f8.png", "jerk", layout="tracking").stat().st_size
    assert run_figure(sig, "Fig. 3", tmp_path / "f3.png").stat().st_size
    with pytest.raises(ParameterError, match="layout"):
        run_figure(sig, "x", tmp_path / "x.png", layout="grid")
