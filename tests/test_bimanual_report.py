"""The report's bimanual section: tables match the results, the 3-D view has a frame per
recorded frame with the colliding elements highlighted."""

import json
import math
import re

import numpy as np
import pytest

from cyclopt.bimanual.compat import compatibility
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.design import standard_design
from cyclopt.kinematics import home_pose
from cyclopt.problem import ObjectiveOptions
from cyclopt.report.bimanual import COLLISION_COLOUR, bimanual_section, fig_bimanual_3d
from cyclopt.report.page import Figures, fmt


def turned(design, angle):
    return design.replace(tendons=[dict(t.model_dump(), theta=float(np.mod(t.theta + angle, 2 * np.pi)))
                                   for t in design.tendons])


@pytest.fixture(scope="module")
def rep():
    d = standard_design()
    p0, R0 = home_pose(d)
    n = 24
    t = np.arange(n) / 10.0
    gap = 0.003 + 0.012 * (1 + np.sin(t * 2)) / 2  # the hands come together and part
    tr = {h: Track(t, p0 + np.column_stack([np.zeros(n), s * gap, np.zeros(n)]), np.tile(R0, (n, 1, 1)),
                   np.zeros((n, 3))) for h, s in (("left", 1), ("right", -1))}
    opts = ObjectiveOptions(method="numpy")
    return compatibility({"left": d, "right": turned(d, math.pi / 3)}, TaskSpace(tr),
                         objective={"left": opts, "right": opts}, n_frames=12)


def test_animation_frames_and_highlight(rep):
    fig = fig_bimanual_3d(rep, "t")
    fr = rep["frames"]
    assert len(fig.frames) == len(fr["sample"]) == len(fig.layout.sliders[0].steps)
    assert any(fr["collides"]) and not all(fr["collides"])
    for f, hit in zip(fig.frames, fr["collides"]):
        red = [tr for tr in f.data if tr.line.color == COLLISION_COLOUR][0]
        drawn = [v for v in red.x if v is not None]
        assert bool(drawn) == hit  # red segments exactly in the frames with a collision


def test_the_highlight_is_the_stored_flags_and_nothing_is_recomputed(rep):
    """The red elements are the run's ``frames.hits``: flags cleared in the results clear the red;
    results without the flags draw no red and say so."""
    import copy

    cleared = copy.deepcopy(rep)
    for h in cleared["frames"]["hits"].values():
        h["tendons"] = [[False] * len(row) for row in h["tendons"]]
        h["overtube"] = [False] * len(h["overtube"])
    for rp, title_has in ((cleared, None), ({**rep, "frames": {k: v for k, v in rep["frames"].items() if k != "hits"}},
                                             "not stored")):
        fig = fig_bimanual_3d(rp, "t")
        for f in fig.frames:
            red = [tr for tr in f.data if tr.line.color == COLLISION_COLOUR][0]
            assert not [v for v in red.x if v is not None]
        if title_has:
            assert title_has in fig.layout.title.text


def test_stored_flags_match_the_frames_collisions(rep):
    """A frame is flagged colliding exactly when some element of some hand is flagged."""
    fr = rep["frames"]
    any_hit = np.zeros(len(fr["sample"]), bool)
    for h in fr["hits"].values():
        any_hit |= np.asarray(h["tendons"], bool).any(axis=1) | np.asarray(h["overtube"], bool)
    assert any_hit.tolist() == fr["collides"]


def _resolve(data, path):
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        data = data[int(index)] if index else data[name]
    return data


def test_section_numbers_match_the_results(rep):
    results = {"compatibility": [{"case": "c", "optimised": rep, "standard": rep}],
               "joint": [{"case": "c", "joint": rep, "separate": rep, "standard": rep,
                          "optimiser": {"nfev": 10, "n_samples": 5, "kept": "joint optimum"}}]}
    figs = Figures()
    html = bimanual_section(results, figs)
    assert 'data-table="bimanual-compatibility"' in html and 'data-frames="1"' in html
    cells = re.findall(r'data-kind="(\w+)" data-field="([^"]+)">([^<]*)<', html)
    assert len(cells) > 20
    for kind, field, text in cells:
        assert text == fmt(_resolve({"bimanual": results}, field), kind), field
    for block in figs.blocks:  # every figure JSON parses and carries its frames
        spec = json.loads(re.search(r">(.*)</script>", block, re.S).group(1).replace("<\\/", "</"))
        assert len(spec["frames"]) == len(rep["frames"]["sample"])
    assert bimanual_section(None) == "" and bimanual_section({}) == ""


def test_report_without_bimanual_results_is_unchanged():
    from cyclopt.report.example import example_results
    from cyclopt.report.html import render_report

    page = render_report(example_results(0, cases=1, baseline=False, study=False))
    assert 'id="bimanual"' not in page


CHROMIUM = __import__("pathlib").Path("/usr/bin/chromium")


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (make browser)")
def test_time_slider_plays_in_chromium(rep, tmp_path):
    """The page with the bimanual section renders, gets its animation frames, and a slider
    step moves the instruments, with no console error."""
    sync_api = pytest.importorskip("playwright.sync_api")
    from cyclopt.report import html as H
    from cyclopt.report.example import example_results

    results = {"compatibility": [{"case": "c", "optimised": rep, "standard": rep}],
               "joint": [{"case": "c", "joint": rep, "separate": rep, "standard": rep, "optimiser": {}}]}
    res = H.validate_results(example_results(0, cases=1, baseline=False, study=False))
    object.__setattr__(res, "bimanual", results)  # what Results.bimanual will hold
    path = tmp_path / "report.html"
    path.write_text(H.render_report(res))
    errors = []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM),
                                     args=["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run"])
        try:
            page = browser.new_page(viewport={"width": 1300, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(path.as_uri())
            page.set_default_timeout(600_000)  # the bound at which a hung page fails; a busy machine is slow
            page.wait_for_function("() => window.__reportReady === true")
            page.eval_on_selector("div.plot[data-frames]", "d => d.scrollIntoView({block: 'center'})")  # drawn lazily
            page.wait_for_selector("div.plot[data-frames-added='1']")
            div = page.eval_on_selector("div.plot[data-frames-added='1']", "d => d.id")
            before = page.evaluate("id => document.getElementById(id)._fullData.find(t => t.name === 'right overtube').y", div)
            names = page.evaluate("id => document.getElementById(id)._transitionData._frames.map(f => f.name)", div)
            assert len(names) == len(rep["frames"]["sample"])
            page.evaluate("([id, n]) => Plotly.animate(id, [n], {mode: 'immediate', frame: {duration: 0, redraw: true},"
                          " transition: {duration: 0}})", [div, names[-1]])
            page.wait_for_function("([id, y]) => JSON.stringify(document.getElementById(id)._fullData"
                                   ".find(t => t.name === 'right overtube').y) !== JSON.stringify(y)", arg=[div, before])
        finally:
            browser.close()
    assert not errors, errors
