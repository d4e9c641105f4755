"""``cyclopt view`` in a real browser: Debian's headless Chromium driven by Playwright.

The app is started from the command line (a subprocess on a free port, its printed address
read), on a short synthetic ESD recording that went through the real pipeline. Checked: the page
loads with no console error, no failed request and nothing fetched from elsewhere; the 3-D scene
renders (a canvas that is not blank); editing a field changes the coverage to the value
``cyclopt evaluate`` gives for the saved design; text and out-of-bounds input are refused in
place with the bound named; dragging a feeding point and an attachment edits the design; undo
takes it back; play moves along the recording; save writes a valid design JSON; "optimise from here" runs and can be cancelled.
The screenshot is kept in test-artifacts/view.png.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from _view_server import DESIGN, ROOT, Server, make_small_task  # noqa: E402  # after the skips

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = ROOT / "test-artifacts"
#: ms. Failure bounds only (every wait is on a condition); the shared 2-core machine renders WebGL in software.
WAIT = 180_000

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (make browser)"),
]


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    task = make_small_task(tmp_path_factory)
    out = tmp_path_factory.mktemp("view-out")
    srv = Server(str(DESIGN), "--task", str(task), "--out", str(out))
    yield srv, task, out
    srv.stop()


def _settled(page, rev: int) -> None:
    """Wait until the page drew a state after revision ``rev`` and no request is in flight."""
    page.wait_for_function(f"Number(document.body.dataset.rev) > {rev} && document.body.dataset.pending === '0'",
                           timeout=WAIT)


def _rev(page) -> int:
    return int(page.evaluate("document.body.dataset.rev"))


def _coverage(page) -> float:
    return float(page.get_attribute("#coverage-left", "data-value"))


def _field(page, key: str):
    return page.locator(f'#fields input[data-key="{key}"]')


def _evaluate(design: Path, task: Path) -> dict:
    code = "from cyclopt.cli import main; main()"
    r = subprocess.run([sys.executable, "-c", code, "evaluate", str(design), str(task), "--instrument", "left", "--json"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _drag(page, selector: str, dx: float, dy: float) -> None:
    box = page.locator(selector).bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=8)
    page.mouse.up()


def test_view_in_chromium(served, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    from matplotlib.image import imread

    from cyclopt.design import load_design

    srv, task, out = served
    errors, failed, external = [], [], []
    origin = srv.url.rstrip("/")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 1050})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("requestfailed", lambda r: failed.append(f"{r.url}: {r.failure}"))
            page.on("request", lambda r: None if r.url.startswith(origin) else external.append(r.url))
            page.goto(srv.url)
            page.wait_for_function("document.body.dataset.ready !== '0' && document.body.dataset.pending === '0'",
                                   timeout=WAIT)
            assert page.evaluate("document.body.dataset.ready") == "1", page.evaluate("document.body.dataset.lastError")
            page.wait_for_selector("#view3d[data-rendered='1']", timeout=WAIT)
            page.wait_for_selector("#rules li", timeout=WAIT)  # the slower details arrived

            # the 3-D scene: a WebGL canvas with a picture on it, not a blank one
            assert page.eval_on_selector_all("#view3d canvas", "cs => cs.filter(c => c.width > 0 && c.height > 0).length") > 0
            shot = tmp_path / "scene.png"
            page.locator("#view3d").screenshot(path=str(shot))
            img = imread(str(shot))[..., :3]
            colours = np.unique((img.reshape(-1, 3) * 255).round().astype(int), axis=0)
            assert img.std() > 0.02 and len(colours) > 50, (img.std(), len(colours))

            # an edit changes the coverage to what `cyclopt evaluate` gives for the saved design
            before = _coverage(page)
            rev = _rev(page)
            _field(page, "tension.max").fill("15")
            _field(page, "tension.max").press("Enter")
            _settled(page, rev)
            after = _coverage(page)
            assert after < before - 1.0, (before, after)
            saved = tmp_path / "edited.json"
            page.fill("#save-path", str(saved))
            page.click("#save")
            page.wait_for_function("document.getElementById('file-status').dataset.saved", timeout=WAIT)
            assert load_design(saved).tension.max == 15.0  # a valid design JSON, the edit in it
            ev = _evaluate(saved, task)
            m = ev["misses"]
            assert after == pytest.approx(100.0 * m["counts"]["covered"] / m["n_samples"], abs=1e-9)
            assert after == pytest.approx(100.0 * ev["coverage"], abs=1e-9)

            # bad input is refused in place, with the bound named; nothing changes
            rev = _rev(page)
            for text, expect in (("abc", "expected a number, got 'abc'"), ("400", "outside its bounds [0, 360] °")):
                _field(page, "tendons.0.theta").fill(text)
                _field(page, "tendons.0.theta").press("Enter")
                page.wait_for_function(f"document.getElementById('err-tendons-0-theta').textContent.includes({json.dumps(expect)})",
                                       timeout=WAIT)
                assert "invalid" in _field(page, "tendons.0.theta").get_attribute("class")
            assert _rev(page) == rev and _coverage(page) == after

            # dragging a feeding point along the scaffold and an attachment along the overtube edits the design
            state = json.loads(srv.request("GET", "/api/state")[1])["design"]["left"]
            rev = _rev(page)
            _drag(page, "#feed-3", -40, 25)
            _settled(page, rev)
            moved = json.loads(srv.request("GET", "/api/state")[1])["design"]["left"]
            assert moved["tendons"][3]["feed_x"] < state["tendons"][3]["feed_x"] - 0.005
            assert moved["tendons"][3]["theta"] != state["tendons"][3]["theta"]
            assert float(_field(page, "tendons.3.feed_x").input_value()) == pytest.approx(moved["tendons"][3]["feed_x"] * 1e3,
                                                                                          abs=1e-3)
            rev = _rev(page)
            _drag(page, "#attach-0", -30, 0)
            _settled(page, rev)
            moved2 = json.loads(srv.request("GET", "/api/state")[1])["design"]["left"]
            assert moved2["tendons"][0]["attach"] < moved["tendons"][0]["attach"] - 0.002
            rev = _rev(page)
            page.click("#undo")
            _settled(page, rev)
            assert json.loads(srv.request("GET", "/api/state")[1])["design"]["left"] == moved

            # play moves the selected sample along the recording; pressing it again stops
            k0 = int(page.input_value("#slider"))
            page.click("#play")
            page.wait_for_function(f"Number(document.getElementById('slider').value) !== {k0} && "
                                   "document.getElementById('time').textContent.includes('sample ' + "
                                   "document.getElementById('slider').value)", timeout=WAIT)
            page.click("#play")
            assert page.text_content("#play") == "▶"

            # optimise from here runs in the background and can be cancelled
            page.fill("#evals", "100000")
            page.click("#optimise")
            page.wait_for_function("document.getElementById('opt-status').dataset.state === 'running' && "
                                   "Number(document.getElementById('opt-status').dataset.nfev) > 0", timeout=WAIT)
            page.click("#cancel")
            page.wait_for_function("document.getElementById('opt-status').dataset.state === 'cancelled'", timeout=WAIT)
            assert int(page.get_attribute("#opt-status", "data-nfev")) < 100_000
            assert page.is_disabled("#cancel") and not page.is_disabled("#optimise")

            ARTIFACTS.mkdir(exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "view.png"), full_page=True)
        finally:
            browser.close()
    # the browser logs each refused input's 422 answer as a failed resource: exactly the two refusals above
    refused = [e for e in errors if "status of 422" in e]
    assert len(refused) == 2, errors
    assert not [e for e in errors if e not in refused], errors
    assert not failed, failed
    assert not external, external
