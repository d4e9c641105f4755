"""The results schema, the example results, the HTML report (static checks), the figures and the CLI."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

pytest.importorskip("plotly")
pytest.importorskip("matplotlib")

import cyclopt
from cyclopt.report import schema
from cyclopt.report.example import example_results
from cyclopt.report.html import fmt, render_report, write_report
from cyclopt.report.figures import write_figures
from cyclopt.report.schema import Results, ResultsError, load_results, save_results, validate_results

SMALL = dict(cases=2, n_samples=30, grid=5, iterations=4)


@pytest.fixture(scope="module")
def results() -> Results:
    return example_results(0, **SMALL)


def _data(res: Results) -> dict:
    return json.loads(res.to_json())


def test_round_trip_through_file(results, tmp_path):
    # arrays inline: exact; the default (arrays in results.npz, some float32): tests/test_results_npz.py
    path = save_results(results, tmp_path / "results.json", arrays=False)
    back = load_results(path)
    assert back == results
    assert back.to_json() == results.to_json()
    assert not list(tmp_path.glob(".*tmp"))  # the temporary name was renamed


def test_same_seed_same_results():
    a, b = (_data(example_results(7, cases=1, n_samples=20, grid=4, iterations=3, study=False)) for _ in range(2))
    c = _data(example_results(8, cases=1, n_samples=20, grid=4, iterations=3, study=False))
    for d in (a, b, c):
        d["meta"].pop("date")
        d["meta"].pop("timings_s")
    assert a == b
    assert a["cases"] != c["cases"]


def test_example_numbers_are_real(results):
    """The example's numbers are those cyclopt computes for its designs and task."""
    for case in results.cases:
        task = case.task
        P = np.asarray(task.positions_m)
        R = cyclopt.rotations.matrix_from_quaternion(np.asarray(task.quaternions_wxyz))
        F = np.asarray(task.forces_n)
        weights = cyclopt.PointLoad((0.0, 0.0, -0.1), case.standard.to_design().tool.bend_at / 2) \
            if case.instrument == "right" else None
        for dr in (case.standard, case.optimised):
            d = dr.to_design()
            ok = cyclopt.feasible(d, P, R, F, weights=weights, method="numpy")
            assert dr.task_coverage_pct == pytest.approx(100 * ok.mean())
            T = np.array([[np.nan if x is None else x for x in row] for row in dr.tensions_n])
            assert np.array_equal(np.all(np.isfinite(T), axis=1), ok)
            assert np.nanmin(T) >= d.tension.min - 1e-6 and np.nanmax(T) <= d.tension.max + 1e-6
            cs = dr.cross_section
            cell = (cs.y_m[1] - cs.y_m[0]) * (cs.z_m[1] - cs.z_m[0]) * 1e4
            assert dr.area_cm2 == pytest.approx(np.sum(cs.mask) * cell)
        assert case.optimised.task_coverage_pct >= case.standard.task_coverage_pct
        h = case.optimised.history
        assert all(np.diff(h.best_f) <= 0) and all(np.diff(h.nfev) >= 0)


def test_unknown_key_and_bad_field_are_named(results, tmp_path):
    data = _data(results)
    data["cases"][1]["optimised"]["tension_n"] = []
    data["cases"][0]["standard"]["task_coverage_pct"] = 120.0
    with pytest.raises(ResultsError) as err:
        validate_results(data, source="r.json")
    msg = str(err.value)
    assert "r.json" in msg
    assert "cases[1].optimised.tension_n: unknown key" in msg
    assert "cases[0].standard.task_coverage_pct" in msg


def test_bad_design_array_shapes_and_units_rejected(results):
    data = _data(results)
    data["cases"][0]["standard"]["design"]["scaffold"]["radius"] = 35.0  # mm by mistake
    with pytest.raises(ResultsError, match=r"cases\[0\]\.standard\.design.*millimetres"):
        validate_results(data)
    data = _data(results)
    data["cases"][0]["optimised"]["margin_n"] = data["cases"][0]["optimised"]["margin_n"][:-1]
    with pytest.raises(ResultsError, match="margin_n has"):
        validate_results(data)
    data = _data(results)
    data["units"]["*_m"] = "mm"
    with pytest.raises(ResultsError, match=r"units.*\*_m"):
        validate_results(data)
    data = _data(results)
    data["cases"].append(data["cases"][0])
    with pytest.raises(ResultsError, match="appears twice"):
        validate_results(data)


def test_json_syntax_error_names_line(tmp_path):
    p = tmp_path / "r.json"
    p.write_text('{\n "meta": ,\n}')
    with pytest.raises(ResultsError, match=r"r\.json: line 2, column 10"):
        load_results(p)


def test_nan_becomes_null():
    assert schema.array_to_list(np.array([[1.0, np.nan], [np.inf, 2.0]])) == [[1.0, None], [None, 2.0]]


def test_baseline_defaults_hold_the_seed_values(results):
    assert results.baseline.seed_standard_volume_cm3 == 34.23
    assert results.baseline.seed_optimised_volume_cm3 == 48.18
    assert results.baseline.seed_ratio == pytest.approx(48.18 / 34.23)


def test_report_is_self_contained_and_escaped(results, tmp_path):
    data = _data(results)
    data["meta"]["title"] = "<script>alert('x')</script> & co"
    data["meta"]["notes"] = ['<img src="http://example.com/x.png">']
    html = render_report(data)
    assert "<script>alert('x')</script>" not in html
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; co" in html
    assert '<img src="http://example.com' not in html
    # no external resources: no script src, no stylesheet links, no web fonts
    assert not re.search(r"<script[^>]*\ssrc=", html)
    assert "<link" not in html and "@font-face" not in html and "@import" not in html
    assert "Plotly" in html  # the bundle is inline
    assert "Synthetic task-space" in html
    path = write_report(results, tmp_path)
    assert path == tmp_path / "report.html" and path.stat().st_size > 1_000_000
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]


def test_table_cells_carry_their_field(results):
    html = render_report(results)
    cells = re.findall(r'data-kind="(\w+)" data-field="([^"]+)">([^<]*)<', html)
    fields = {f for _, f, _ in cells}
    for i in range(len(results.cases)):
        for d in ("standard", "optimised"):
            for attr in ("task_coverage_pct", "area_cm2", "seed_coverage_pct", "seed_area_cm2"):
                assert f"cases[{i}].{d}.{attr}" in fields
    assert "baseline.standard.dexterous_volume_cm3" in fields
    c0 = results.cases[0].standard.task_coverage_pct
    assert ("pct", "cases[0].standard.task_coverage_pct", fmt(c0, "pct")) in cells


def test_fmt():
    assert fmt(12.345, "pct") == "12.3"
    assert fmt(None, "pct") == "—"
    assert fmt(0.0355, "mm") == "35.5"
    assert fmt(np.pi / 2, "deg") == "90.0"


def test_figures_png_and_svg(results, tmp_path):
    paths = write_figures(results, tmp_path)
    names = {p.name for p in paths}
    for stem in ("tables", "baseline", "cross_sections", "tensions", "convergence"):
        assert {f"{stem}.png", f"{stem}.svg"} <= names
    for p in paths:
        head = p.read_bytes()[:8]
        if p.suffix == ".png":
            assert head == b"\x89PNG\r\n\x1a\n"
        else:
            assert b"<svg" in p.read_bytes()[:400] or head.startswith(b"<?xml")
        assert p.stat().st_size > 5_000
    assert not list(tmp_path.glob(".*tmp*"))


def test_cli_report(results, tmp_path):
    from typer.testing import CliRunner

    from cyclopt.cli import app

    save_results(results, tmp_path / "results.json")
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["report", str(tmp_path / "results.json"), "--out", str(out), "--no-figures"])
    assert r.exit_code == 0, r.output
    assert (out / "report.html").exists()
    bad = _data(results)
    bad["cases"][0]["instrument"] = "middle"
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    r = CliRunner().invoke(app, ["report", str(tmp_path / "bad.json")])
    assert r.exit_code == 2
    assert "cases[0].instrument" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["report", "--help"])
    assert r.exit_code == 0 and "RESULTS" in r.output


def test_the_stored_seed_spread_is_rendered_and_matched_to_its_task(results):
    """bench/spread.py's stored spread (issue 22) reaches the report through results.json, and only for
    the task and budget it was measured with."""
    from cyclopt.study.bestknown import load_spread, task_tag
    from cyclopt.study.bestknown import seed_spread_for
    from cyclopt.study.config import load_preset

    data = _data(results)
    spread = {"seeds": [0, 1, 2], "coverage_pct": [61.6, 61.2, 85.5], "median_pct": 61.6, "min_pct": 61.2,
              "max_pct": 85.5, "range_pp": 24.3, "source": "bench/spread-results.json (test)"}
    data["cases"][0]["seed_spread"] = spread
    html = render_report(validate_results(data))
    assert 'id="seed-spread"' in html and "61.2–85.5" in html and "24.3" in html
    assert 'id="seed-spread"' not in render_report(results)  # nothing stored: no section
    stored = load_spread()
    if stored is None:
        pytest.skip("no bench/spread-results.json in this checkout")
    cfg = load_preset("full")
    key = next(iter(stored["cases"]))
    if stored["task"] == task_tag(cfg.task):
        got = seed_spread_for(task_tag(cfg.task), key, max_evals=cfg.optimiser.max_evals)
        assert got is not None and got["median_pct"] == stored["cases"][key]["median_pct"]
    other = cfg.model_copy(update={"task": cfg.task.model_copy(update={"seed": 7})})
    # another recording: not this task's spread
    assert seed_spread_for(task_tag(other.task), key, max_evals=other.optimiser.max_evals) is None


# ------------------------------------------------------------- full size (issue 24)
def test_minmax_keeps_peaks_dips_and_gaps():
    from cyclopt.report.downsample import MAX_POINTS, minmax

    rng = np.random.default_rng(1)
    x = np.arange(16_000) / 120.0
    y = rng.normal(size=x.size)
    y[1234], y[9876] = 50.0, -50.0
    y[4000:4010] = np.nan  # infeasible samples
    xs, ys = minmax(x, y)
    assert len(xs) <= MAX_POINTS and np.all(np.diff(xs) >= 0)
    assert np.nanmax(ys) == 50.0 and np.nanmin(ys) == -50.0
    gap = np.flatnonzero(np.isnan(ys))
    assert gap.size == 1 and xs[gap[0]] == x[4000]  # the gap is kept where it is
    small = np.arange(100.0)
    assert np.array_equal(minmax(small, small)[1], small)  # a short trace is drawn as it is


def test_category_runs_are_exact_for_short_strips_and_keep_every_miss_when_binned():
    from cyclopt.report.downsample import category_runs

    t = np.arange(10.0)
    codes = np.array([0, 0, 2, 2, 2, 0, 5, 0, 0, 0])
    runs = category_runs(t, codes)
    assert runs == {0: [(0.0, 2.0), (5.0, 6.0), (7.0, 10.0)], 2: [(2.0, 5.0)], 5: [(6.0, 7.0)]}
    long = np.zeros(16_000, int)
    long[[17, 8000, 15999]] = 3  # single missed samples
    r = category_runs(np.arange(16_000) / 120.0, long, max_bins=1000)
    assert len(r[3]) == 3 and len(r[0]) <= 4
    assert all(a <= s / 120.0 < b for (a, b), s in zip(r[3], (17, 8000, 15999)))


def test_full_size_strips_are_downsampled_and_3d_views_one_scene_each(tmp_path):
    """At the full preset's size the per-sample strips hold at most the stated points per trace, and
    no figure uses more than one WebGL scene or any WebGL 2-D trace."""
    from cyclopt.report.downsample import MAX_BINS, MAX_POINTS
    from cyclopt.report.fullsize import full_size_results

    res = full_size_results(0, n_samples=16_000, shown=3000)
    html = render_report(res)
    specs = {}
    for fid, body in re.findall(r'<script type="application/json" id="(fig\d+)-data">(.*?)</script>', html, re.S):
        specs[fid] = json.loads(body.replace("<\\/", "</"))
    names = dict(re.findall(r'id="(fig\d+)" data-figure="([^"]+)"', html))
    assert len(specs) == len(names) > 40

    def n_points(v):
        if isinstance(v, dict):  # plotly's typed array: base64 of dtype
            return len(base64.b64decode(v["bdata"])) // np.dtype(v["dtype"]).itemsize
        return len(v)

    for fid, spec in specs.items():
        assert not [t for t in spec["data"] if t["type"] in ("scattergl", "heatmapgl")], names[fid]
        assert sum(k.startswith("scene") for k in spec["layout"]) <= 1, names[fid]
        if names[fid].endswith(("-tensions", "-loads")):
            assert max(n_points(t["x"]) for t in spec["data"]) <= MAX_POINTS, names[fid]
        if names[fid].endswith("-miss-strip"):
            assert max(len(t["x"]) for t in spec["data"]) <= 3 * MAX_BINS, names[fid]
    assert '<div class="tscroll"><table' in html and "<table" not in html.replace('<div class="tscroll"><table', "")


def test_links_are_relative_to_the_report_and_plotly_can_be_a_file(results, tmp_path):
    from typer.testing import CliRunner

    from cyclopt.cli import app
    from cyclopt.report.page import PLOTLY_FILE

    data = _data(results)
    data["cases"][0]["optimised"]["export"] = {"files": {"stl": "export/case0/part.stl"}, "violations": []}
    run = tmp_path / "run"
    save_results(data, run / "results.json")
    # as `cyclopt run` writes it: the report beside results.json, the figures in figures/
    r = CliRunner().invoke(app, ["report", str(run / "results.json")])
    assert r.exit_code == 0, r.output
    html = (run / "report.html").read_text()
    assert 'href="figures/tables.svg"' in html and (run / "figures" / "tables.svg").is_file()
    assert 'href="export/case0/part.stl"' in html
    # elsewhere: the part's link goes back to the results' folder; plotly.js in a file beside the page
    other = tmp_path / "elsewhere"
    r = CliRunner().invoke(app, ["report", str(run / "results.json"), "--out", str(other), "--plotly-js", "file"])
    assert r.exit_code == 0, r.output
    html2 = (other / "report.html").read_text()
    assert 'href="../run/export/case0/part.stl"' in html2 and 'href="figures/tables.svg"' in html2
    assert f'<script type="text/javascript" src="{PLOTLY_FILE}"></script>' in html2
    assert (other / PLOTLY_FILE).stat().st_size > 1_000_000
    assert len(html2) < len(html) - 1_000_000  # the bundle is not inlined as well
    r = CliRunner().invoke(app, ["report", str(run / "results.json"), "--plotly-js", "cdn"])
    assert r.exit_code == 2 and "inline, file" in r.output
