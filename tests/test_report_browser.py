"""The report in a real browser: Debian's headless Chromium driven by Playwright.

Opens report.html through file://, with every network request outside
file:// and data: counted as a failure, and checks: no console errors, no
failed requests, every figure drawn, every table number equal to
results.json as the report formats it. The screenshot is kept in
test-artifacts/report.png.
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (make browser)"),
]


def _resolve(data, path: str):
    """The value at a results.json path such as ``cases[0].standard.design.tendons[2].theta``."""
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        data = data[int(index)] if index else data[name]
    return data


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from cyclopt.report.example import example_results
    from cyclopt.report.figures import write_figures
    from cyclopt.report.html import write_report
    from cyclopt.report.schema import save_results

    out = tmp_path_factory.mktemp("report")
    res = example_results(3, cases=2, n_samples=40, grid=6, iterations=4)
    save_results(res, out / "results.json")
    figures = write_figures(res, out)
    return write_report(res, out, figures=figures), json.loads((out / "results.json").read_text())


def test_report_in_chromium(report):
    sync_api = pytest.importorskip("playwright.sync_api")
    from matplotlib.image import imread

    from cyclopt.report.html import fmt

    path, data = report
    errors, failed, external = [], [], []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("requestfailed", lambda r: failed.append(f"{r.url}: {r.failure}"))
            page.on("request", lambda r: None if r.url.startswith(("file://", "data:")) else external.append(r.url))
            page.goto(path.as_uri())
            page.wait_for_selector("body[data-rendered='1']", timeout=60_000)

            # every plotly figure rendered, with plotted traces
            plots = page.eval_on_selector_all("div.plot", """divs => divs.map(d => ({
                id: d.id, name: d.dataset.figure, rendered: d.dataset.rendered === '1',
                ntraces: (d._fullData || []).filter(t => t.visible !== false).length,
                svg: d.querySelectorAll('.main-svg g.trace, .main-svg g.hm image, .main-svg g.barlayer path').length,
                gl: Array.from(d.querySelectorAll('.gl-container canvas')).filter(c => c.width > 0 && c.height > 0).length,
                is3d: !!(d._fullLayout && d._fullLayout.scene)}))""")
            assert plots, "the report has no figures"
            for p in plots:
                assert p["rendered"] and p["ntraces"] > 0, p
                assert (p["gl"] > 0) if p["is3d"] else (p["svg"] > 0), p
            names = {p["name"] for p in plots}
            for want in ("summary", "baseline-volumes", "case0-3d", "case0-cross-sections", "case0-tensions",
                         "case0-loads", "case0-convergence", "case0-standard-grid"):
                assert want in names
            # a WebGL canvas is 'non-empty' when the drawn scene has many colours, not one clear colour
            for p in (p for p in plots if p["is3d"]):
                box = page.evaluate("""id => { const c = document.querySelector('#' + id + ' .gl-container canvas');
                    const r = c.getBoundingClientRect();
                    return {x: r.left + scrollX, y: r.top + scrollY, width: r.width, height: r.height}; }""", p["id"])
                png = page.screenshot(clip=box, full_page=True)
                img = imread(io.BytesIO(png))[..., :3]
                assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50, f"3-D figure {p['id']} looks blank"

            # static figures embedded as images, all decoded
            imgs = page.eval_on_selector_all("img.static", "ims => ims.map(i => [i.complete, i.naturalWidth])")
            assert len(imgs) >= 4 and all(ok and w > 0 for ok, w in imgs), imgs

            # every number in the page is the number in results.json, as the report formats it
            cells = page.eval_on_selector_all(
                "[data-field]", "els => els.map(e => [e.dataset.field, e.dataset.kind, e.textContent.trim()])")
            assert len(cells) > 50
            for field, kind, text in cells:
                assert text == fmt(_resolve(data, field), kind), field
            shown = {f for f, _, _ in cells}
            for i in range(len(data["cases"])):
                for d in ("standard", "optimised"):
                    assert {f"cases[{i}].{d}.task_coverage_pct", f"cases[{i}].{d}.area_cm2"} <= shown

            ARTIFACTS.mkdir(exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "report.png"), full_page=True)
        finally:
            browser.close()
    assert not errors, errors
    assert not failed, failed
    assert not external, external
