"""The report at full size in a real browser: Debian's headless Chromium driven by Playwright.

The report is built from results of the full preset's size (:mod:`cyclopt.report.fullsize`: six cases,
the baseline, the bimanual section, 16k samples per hand) with its static figures, and opened once
through file:// at 1400 px; every network request outside file:// and data: counts as a failure.
One page serves every check: no console error or warning; every link resolves to a file; no element
runs out of its container; every table number is results.json's as the report formats it; every
2-D figure drew when scrolled to; every 3-D figure, scrolled to, has a live WebGL context and drew
(its canvas has many colours), while no more than ``MAX_LIVE_3D`` contexts are ever alive. It waits
on the page's own conditions (``window.__reportReady``, ``data-drawn``, ``data-live``), never on a
fixed time; the deadlines are only the bound at which a hung page fails. A screenshot of the top of
the report is kept (pytest's tmp dir, and ``$CYCLOPT_ARTEFACTS`` when set).
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from report_load import ARGS, PROBE_JS, READY_JS  # noqa: E402

CHROMIUM = Path("/usr/bin/chromium")
DEADLINE_MS = 1_200_000  # a hung page fails here; a busy machine is slow, not stopped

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
    from cyclopt.report.figures import figures_dir, write_figures
    from cyclopt.report.fullsize import FULL_SAMPLES, full_size_results
    from cyclopt.report.html import write_report
    from cyclopt.report.schema import PaperClaim, save_results
    from cyclopt.study.seedcompare import paper_claims

    out = tmp_path_factory.mktemp("report")
    res = full_size_results(0, out=out)
    res = res.model_copy(update={"paper_claims": [PaperClaim(**r) for r in paper_claims(res)]})
    assert len(res.cases) == 6 and res.baseline is not None and res.bimanual["joint"]
    assert len(res.cases[0].optimised.misses["codes"]) == FULL_SAMPLES
    save_results(res, out / "results.json")
    figures = write_figures(res, figures_dir(out))
    return write_report(res, out, figures=figures), json.loads((out / "results.json").read_text())


def _frame(page):
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def _colours(page, fid: str) -> int:
    from matplotlib.image import imread

    png = page.locator(f"#{fid} .gl-container canvas").first.screenshot()
    return len(np.unique(imread(io.BytesIO(png))[..., :3].reshape(-1, 3), axis=0))


OVERFLOW_JS = """() => {
  const bad = [];
  document.querySelectorAll('main *').forEach(el => {
    if (el.closest('.plot')) return;  // plotly's own layers
    const p = el.parentElement;
    if (!p || getComputedStyle(p).overflowX !== 'visible') return;  // clipped or scrolls inside its box
    const r = el.getBoundingClientRect(), q = p.getBoundingClientRect();
    if (r.width > 0 && (r.right > q.right + 1 || r.left < q.left - 1))
      bad.push(`${el.tagName}.${el.className} in ${p.tagName}.${p.className}: ${r.left}-${r.right} vs ${q.left}-${q.right}`);
  });
  if (document.documentElement.scrollWidth > window.innerWidth) bad.push('the page scrolls sideways');
  return bad;
}"""


def test_full_size_report_in_chromium(report):
    sync_api = pytest.importorskip("playwright.sync_api")
    from cyclopt.report.page import MAX_LIVE_3D, fmt

    path, data = report
    messages, failed, external = [], [], []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.set_default_timeout(DEADLINE_MS)
            page.on("console", lambda m: messages.append(f"{m.type}: {m.text}") if m.type in ("error", "warning")
                    else None)
            page.on("pageerror", lambda e: messages.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: failed.append(f"{r.url}: {r.failure}"))
            page.on("request", lambda r: None if r.url.startswith(("file://", "data:")) else external.append(r.url))
            page.add_init_script(PROBE_JS)
            page.goto(path.as_uri())
            page.wait_for_function(READY_JS, polling=100)

            shot = path.parent / "report-top.png"
            page.screenshot(path=str(shot))  # the first screen, as a user sees it
            if os.environ.get("CYCLOPT_ARTEFACTS"):
                dest = Path(os.environ["CYCLOPT_ARTEFACTS"])
                dest.mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, dest / "report-top.png")

            # every link and image source is a file that exists
            refs = page.eval_on_selector_all("a[href], img[src], script[src]",
                                             "els => els.map(e => e.getAttribute('href') || e.getAttribute('src'))")
            files = [r for r in refs if not r.startswith(("#", "data:"))]
            assert len(files) >= 6 * 6 + 5, files  # six parts' files, the static figures' SVGs
            for ref in files:
                url = urlparse(ref)
                assert not url.scheme and not url.netloc, ref
                assert (path.parent / unquote(url.path)).is_file(), ref

            assert page.evaluate(OVERFLOW_JS) == []

            # every number in the page is the number in results.json, as the report formats it
            cells = page.eval_on_selector_all(
                "[data-field]", "els => els.map(e => [e.dataset.field, e.dataset.kind, e.textContent.trim()])")
            assert len(cells) > 200
            for field, kind, text in cells:
                if kind:
                    assert text == fmt(_resolve(data, field), kind), field

            # 2-D figures draw (SVG) when scrolled to; 3-D ones get a live context and draw
            plots = page.eval_on_selector_all("div.plot", "ds => ds.map(d => [d.id, d.dataset.figure, "
                                                           "d.classList.contains('plot3d')])")
            names = {n for _, n, _ in plots}
            for want in ("summary", "baseline-volumes", "case5-3d", "case5-tensions", "case5-miss-strip",
                         "case5-miss-3d", "bimanual0-joint-3d"):
                assert want in names
            n3d = 0
            for fid, name, is3d in plots:
                page.eval_on_selector(f"#{fid}", "d => d.scrollIntoView({block: 'center'})")
                page.wait_for_function("id => document.getElementById(id).dataset.drawn === '1'", arg=fid, polling=100)
                if not is3d:
                    svg = page.eval_on_selector(f"#{fid}", "d => d.querySelectorAll('.main-svg g.trace, "
                                                           ".main-svg g.hm image, .main-svg g.barlayer path').length")
                    assert svg > 0, name
                    continue
                n3d += 1
                page.wait_for_function("id => document.getElementById(id).dataset.live === '1'", arg=fid, polling=100)
                assert page.evaluate("""id => window.__gl.made.some(gl => !gl.isContextLost() &&
                    document.getElementById(id).contains(gl.canvas))""", fid), f"{name}: no live WebGL context"
                for _ in range(600):  # frames until the scene is on the canvas (bounded: a blank one fails)
                    if _colours(page, fid) > 50:
                        break
                    _frame(page)
                else:
                    pytest.fail(f"3-D figure {name} stayed blank")
                assert page.evaluate("() => window.__gl.live()") <= MAX_LIVE_3D, name
            assert n3d == 14  # six cases' views, six miss views, two bimanual animations
            assert 0 < page.evaluate("() => window.__gl.maxLive") <= MAX_LIVE_3D
            _frame(page)
        finally:
            browser.close()
    assert not messages, messages
    assert not failed, failed
    assert not external, external
