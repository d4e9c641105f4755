"""How fast a report opens in headless Chromium, and how many WebGL contexts it holds.

    .venv/bin/python bench/report_load.py REPORT.html [OTHER.html ...] [--width 1400] [--height 1000]

Per report (one row each, so an old and a new report print side by side): the time from navigation
to the first table visible (first animation frame with a ``table`` laid out), to first contentful
paint, to ``window.__reportReady`` (older reports: ``body[data-rendered]``), the most live WebGL contexts
seen while scrolling every 3-D figure into view, the console warnings and errors, and the time from
navigation until every 3-D figure had drawn (scrolled to in page order). Wall clock on a shared
machine: run it on a quiet one for numbers to quote.

``PROBE_JS`` (also used by tests/test_report_browser.py) counts WebGL contexts: it wraps
``HTMLCanvasElement.getContext`` and counts a context live until it is lost.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
# WebGL on SwiftShader through ANGLE with the GPU process on: with --disable-gpu Chromium composites in
# software and reads every WebGL frame back, logging "GPU stall due to ReadPixels" warnings of its own.
ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]

PROBE_JS = """
(function(){
  var made = [];
  var orig = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function(kind){
    var ctx = orig.apply(this, arguments);
    if(ctx && /webgl/.test(String(kind)) && made.indexOf(ctx) < 0){ made.push(ctx); }
    return ctx;
  };
  function live(){ return made.filter(function(c){ return !c.isContextLost(); }).length; }
  window.__gl = {made: made, live: live, maxLive: 0};
  window.__firstTable = null;
  (function tick(){
    var t = document.querySelector && document.querySelector('table');
    if(t && t.getBoundingClientRect().height > 0){ window.__firstTable = performance.now(); }
    else { requestAnimationFrame(tick); }
  })();
  setInterval(function(){ var n = live(); if(n > window.__gl.maxLive){ window.__gl.maxLive = n; } }, 25);
})();
"""

READY_JS = "() => window.__reportReady === true || document.body.getAttribute('data-rendered') === '1'"


def scroll_to_3d(page, timeout_ms: float) -> list[dict]:
    """Scroll each 3-D figure into view in page order; wait until it is drawn and live (or, for a
    report without the lazy loader, rendered); returns per figure its id, name and the live
    WebGL contexts then."""
    out = []
    ids = page.eval_on_selector_all("div.plot.plot3d", "ds => ds.map(d => d.id)")
    for fid in ids:
        page.eval_on_selector(f"#{fid}", "d => d.scrollIntoView({block: 'center'})")
        page.wait_for_function(
            """id => { const d = document.getElementById(id);
                       if(!d.hasAttribute('data-drawn') && d.getAttribute('data-rendered') === '1') return true;
                       return d.getAttribute('data-live') === '1' && !!d.querySelector('canvas'); }""",
            arg=fid, timeout=timeout_ms, polling="raf")
        out.append({"id": fid, "name": page.eval_on_selector(f"#{fid}", "d => d.dataset.figure"),
                    "live": page.evaluate("() => window.__gl.live()")})
    return out


def measure(browser, path: Path, width: int, height: int, timeout_ms: float = 600_000) -> dict:
    """One report's row; a stage that does not finish within ``timeout_ms`` leaves the rest empty and
    is named in ``stopped``."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page = browser.new_page(viewport={"width": width, "height": height})
    warnings, errors = [], []
    page.on("console", lambda m: warnings.append(m.text) if m.type == "warning" else
            errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.add_init_script(PROBE_JS)
    row: dict = {"report": str(path), "mb": path.stat().st_size / 1e6, "first_table_s": None, "fcp_s": None,
                 "ready_s": None, "all_3d_drawn_s": None, "n_3d": None, "stopped": None}
    stage = "navigation"
    try:
        page.goto(path.resolve().as_uri(), wait_until="commit", timeout=timeout_ms)
        stage = "first table"
        page.wait_for_function("() => window.__firstTable !== null", timeout=timeout_ms, polling=50)
        row["first_table_s"] = page.evaluate("() => window.__firstTable") / 1e3
        stage = "ready"
        page.wait_for_function(READY_JS, timeout=timeout_ms, polling=100)
        row["ready_s"] = page.evaluate("() => performance.now()") / 1e3
        stage = "3-D figures"
        row["n_3d"] = len(scroll_to_3d(page, timeout_ms))
        row["all_3d_drawn_s"] = page.evaluate("() => performance.now()") / 1e3
        page.wait_for_timeout(100)  # let the 25 ms sampler see the last state
    except PlaywrightTimeout:
        row["stopped"] = f"{stage}: not within {timeout_ms / 1e3:.0f} s"
    try:
        fcp = page.evaluate("() => (performance.getEntriesByName('first-contentful-paint')[0] || {}).startTime || null")
        row["fcp_s"] = None if fcp is None else fcp / 1e3
        row["max_live_webgl"] = page.evaluate("() => window.__gl.maxLive")
        row["contexts_made"] = page.evaluate("() => window.__gl.made.length")
    finally:
        page.close()
    row.update(warnings=len(warnings), errors=len(errors), warning_texts=warnings[:5], error_texts=errors[:5])
    return row


def _fmt(v, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reports", nargs="+", type=Path)
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=1000)
    ap.add_argument("--timeout", type=float, default=600, help="s per stage before a report's row stops")
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    head = (f"{'report':<40} {'MB':>6} {'first table s':>13} {'FCP s':>6} {'ready s':>8} {'max live GL':>11} "
            f"{'GL made':>7} {'3-D':>4} {'all 3-D drawn s':>15} {'warnings':>8} {'errors':>6}")
    print(f"Chromium headless (WebGL on SwiftShader), viewport {args.width}×{args.height}")
    print(head, flush=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            for path in args.reports:
                r = measure(browser, path, args.width, args.height, args.timeout * 1e3)
                print(f"{r['report'][-40:]:<40} {r['mb']:>6.1f} {_fmt(r['first_table_s'], '.2f'):>13} "
                      f"{_fmt(r['fcp_s'], '.2f'):>6} {_fmt(r['ready_s'], '.2f'):>8} {r['max_live_webgl']:>11d} "
                      f"{r['contexts_made']:>7d} {_fmt(r['n_3d'], 'd'):>4} {_fmt(r['all_3d_drawn_s'], '.2f'):>15} "
                      f"{r['warnings']:>8d} {r['errors']:>6d}", flush=True)
                if r["stopped"]:
                    print(f"    stopped at {r['stopped']}")
                for w in r["warning_texts"] + r["error_texts"]:
                    print(f"    {w[:160]}", flush=True)
        finally:
            browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
