"""Shape table, area sensitivity and the causes of small areas (issue 12, items 3-4)."""

from __future__ import annotations

import html as _html
import math
import re

import numpy as np
import pytest

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.feasibility import tension_margin
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
from cyclopt.rotations import matrix_from_yaw_pitch_roll
from cyclopt.study.seedcompare import (
    area_causes,
    area_sensitivity,
    dexterous_area_variant,
    paper_claims,
    shape_table,
)
from cyclopt.workspace import inside_scaffold, orientation_grid, plane_grid

DEG = math.pi / 180


@pytest.fixture(scope="module")
def problem():
    d = cyclopt.standard_design(x_front=0.10, l_entry=0.05, p_front=0.055, l_att=0.02)
    p, _R = cyclopt.home_pose(d)
    rng = np.random.default_rng(0)
    n = 20
    P = p + rng.normal(0, 0.002, (n, 3))
    Rs = matrix_from_yaw_pitch_roll(np.column_stack([rng.normal(0, 0.03, n), rng.normal(0, 0.03, n), np.zeros(n)]))
    track = Track(np.arange(n) * 0.01, P, Rs, np.zeros((n, 3)))
    opt = ObjectiveOptions(method="numpy", grid_step=0.004, dexterous_yaw=5 * DEG, dexterous_pitch=5 * DEG,
                           coverage_load="zero")
    return DesignProblem(DesignSpace.for_design(d), track, opt), d


def test_sensitivity_is_the_problems_area_and_shrinks_with_the_range(problem):
    prob, d = problem
    s = area_sensitivity(prob, d, ranges_deg=(0, 5, 10, 15))
    assert math.isclose(s[5], prob.workspace(d, "area")[0] * 1e4, rel_tol=1e-12)
    assert s[0] >= s[5] >= s[10] >= s[15] and s[0] > s[15]
    assert s[0] > 0


def test_variant_with_the_headline_switches_is_the_problems_area(problem):
    prob, d = problem
    a = dexterous_area_variant(d, plane_x=prob.plane_x, radius=prob.grid_radius, step=prob.options.grid_step,
                               reference=prob.reference, half_range=5 * DEG, method="numpy")
    assert math.isclose(a, prob.workspace(d, "area")[0] * 1e4, rel_tol=1e-12)


def test_pivot_at_attachments_against_a_hand_loop(problem):
    prob, d = problem
    step, half = 0.006, 10 * DEG
    R0 = prob.reference
    got = dexterous_area_variant(d, plane_x=prob.plane_x, radius=prob.grid_radius, step=step, reference=R0,
                                 half_range=half, pivot="attachments", method="numpy")
    # by hand: the tool turns about k = o + p̄ d; the straight tool's tip is then k + (L − p̄) R e_x
    Q = np.asarray(plane_grid(prob.plane_x, prob.grid_radius, step))
    O = orientation_grid(R0, half, half, 5 * DEG)
    L, pbar = d.tool.length, d.attach.mean()
    count = 0
    for q in Q:
        k = q - (L - pbar) * R0[:, 0]
        ok = True
        for R in O:
            tip = k + (L - pbar) * R[:, 0]
            m = tension_margin(d, tip[None], R[None], np.zeros((1, 3)), method="numpy")[0]
            if not (m >= 0 and inside_scaffold(d, tip[None], R[None])[0]):
                ok = False
                break
        count += ok
    assert math.isclose(got, count * step * step * 1e4, rel_tol=1e-12)
    tip_pivot = dexterous_area_variant(d, plane_x=prob.plane_x, radius=prob.grid_radius, step=step, reference=R0,
                                       half_range=half, pivot="tip", method="numpy")
    assert got != tip_pivot
    with pytest.raises(ValueError, match="pivot"):
        dexterous_area_variant(d, plane_x=0.1, radius=0.03, step=0.01, reference=R0, half_range=0.0, pivot="origin")


def test_area_causes_rows(problem):
    prob, d = problem
    rows = area_causes(prob, d, ranges_deg=(5,), step=0.006, switches=["ours", "t_min = 0 N", "all switched"])
    assert [r["switch"] for r in rows] == ["ours", "t_min = 0 N", "all switched"]
    ours = dexterous_area_variant(d, plane_x=prob.plane_x, radius=prob.grid_radius, step=0.006,
                                  reference=prob.reference, half_range=5 * DEG, method="numpy")
    assert math.isclose(rows[0]["area_cm2"][5], ours)
    # a lower tension floor can only enlarge the feasible set
    assert rows[1]["area_cm2"][5] >= rows[0]["area_cm2"][5]
    with pytest.raises(ValueError, match="unknown switch"):
        area_causes(prob, d, switches=["bigger"])


@pytest.fixture(scope="module")
def example():
    from cyclopt.report.example import example_results

    return example_results(0)


def test_shape_table_rows(example):
    rows = shape_table(example)
    assert [r["id"] for r in rows] == list("abcdef")
    for r in rows:
        assert set(r) == {"id", "claim", "seed", "ours", "holds", "why"}
        assert r["holds"] in (True, False, None) and r["why"]
    assert "48.9 → 95.2" in rows[2]["seed"] and "28.4 → 96.3" in rows[2]["seed"]
    assert "1.41" in rows[4]["seed"]
    # (a) is recomputed from the numbers: make one optimised design reach less than its standard
    data = example.model_dump()
    c = data["cases"][0]
    c["optimised"]["task_coverage_pct"] = max(0.0, c["standard"]["task_coverage_pct"] - 1.0)
    bad = shape_table(data)
    assert bad[0]["holds"] is False and f"{c['instrument']}/{c['case']}" in bad[0]["why"]
    # (b): optimised areas halved → holds
    for c in data["cases"]:
        c["optimised"]["area_cm2"] = 0.5 * c["standard"]["area_cm2"]
        c["standard"]["area_cm2"] = max(c["standard"]["area_cm2"], 0.1)
    assert shape_table(data)[1]["holds"] is True


def test_shape_table_without_cases(example):
    data = example.model_dump()
    data["cases"] = []
    rows = shape_table(data)
    assert all(r["holds"] is None for r in rows if r["id"] in "abcdf")


def test_report_has_the_seed_sections(example, problem):
    from cyclopt.report.html import render_report
    from cyclopt.study.seedcompare import causes_entry, sensitivity_entry

    prob, d = problem
    sens = sensitivity_entry(prob, d)
    assert set(sens) == {"5", "10", "15"}
    causes = causes_entry(prob, d, ranges_deg=(0, 5), step=0.008, switches=["ours", "pivot at attachments"])
    data = example.model_dump()
    for c in data["cases"]:
        c["standard"]["area_sensitivity_cm2"] = sens
        c["optimised"]["area_sensitivity_cm2"] = sens
        c["standard"]["area_causes"] = causes
    data["paper_claims"] = paper_claims(data)  # what the run stores
    html = render_report(data)
    assert 'id="shape"' in html and "does not hold" in html and "28.4 → 96.3" in html
    assert 'id="sensitivity"' in html and "±15°" in html and f"{sens['5']:.2f}" in html
    assert 'id="causes"' in html and "pivot at attachments" in html
    # without the optional entries, the shape table says "not measured" and nothing else is there
    html2 = render_report(example)
    assert 'id="shape"' in html2 and 'data-claims="not-measured"' in html2 and "does not hold" not in html2
    assert 'id="sensitivity"' not in html2 and 'id="causes"' not in html2


def test_the_report_renders_the_stored_claims_as_the_model_computes_them(example):
    """The shape table's cells are shape_table's rows (the numbers the report computed while rendering,
    before the run stored them), and the report does not recompute them: changed stored text shows."""
    from cyclopt.report.html import render_report

    data = example.model_dump()
    rows = paper_claims(data)
    data["paper_claims"] = rows
    html = render_report(data)
    table = re.search(r'<table class="data shape">.*?</table>', html, re.S).group(0)
    cells = [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", table, re.S)]
    word = {True: "holds", False: "does not hold", None: "n/a"}
    want = [v for r in rows for v in (f"({r['id']})", r["claim"], r["seed"], r["ours"], word[r["holds"]], r["why"])]
    assert cells == [_html.escape(w, quote=True) for w in want]
    data["paper_claims"][0] = dict(rows[0], ours="stored text")
    assert "stored text" in render_report(data)


def test_markdown_command(example, tmp_path, capsys):
    from cyclopt.report.schema import save_results
    from cyclopt.study.seedcompare import main

    p = save_results(example, tmp_path / "results.json")
    assert main([str(p)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| | claim") and len(out) == 2 + 6 and out[2].startswith("| (a)")
