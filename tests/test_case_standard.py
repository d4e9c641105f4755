"""The case study fits an admissible standard (issue 28 item 3): when the seed-style standard fit
breaks a constraint on the full task, the standard is fitted again among admissible designs, that
one is the optimiser's start and the table's standard, and the violating fit is recorded and flagged.

The tiny case: the right knife, double curvature 60 mm, on 12 s of the default synthetic ESD task
(every 4th sample), the quick preset's 5 × 5 standard grid. Its seed-style standard crosses two
tendons by about 0.6 mm at some poses, as on the full default task (0.68 mm)."""

from __future__ import annotations

import numpy as np
import pytest

from cyclopt.data.synth import default_taskspace
from cyclopt.data.taskspace import TaskSpace
from cyclopt.study.build import (
    admissible_standard_for,
    case_problem_plan,
    case_problems,
    fit_standard_for,
    reduce_for_optimisation,
    standard_fit_plan,
)
from cyclopt.study.config import load_preset
from cyclopt.study.robust import violation_mm

CASE = "double curvature, 60 mm"


@pytest.fixture(scope="module")
def tiny():
    cfg = load_preset("quick")
    cfg = cfg.model_copy(update={
        "optimiser": cfg.optimiser.model_copy(update={
            "max_evals": 40, "workers": 1, "hybrid": cfg.optimiser.hybrid.model_copy(update={"swarm_size": 8})}),
        "workspace": cfg.workspace.model_copy(update={"step_mm": 4.0})})
    ts = default_taskspace(0, preset="esd", duration=12.0)
    ts = TaskSpace({k: ts[k].subset(np.arange(0, len(ts[k]), 4)) for k in ts.instruments}, ts.meta)
    red = reduce_for_optimisation(ts, 40)
    case = next(c for c in cfg.cases if c.name == CASE)
    return cfg, ts, red, case


def test_a_violating_standard_is_fitted_again_among_admissible_designs(tiny):
    cfg, ts, red, case = tiny
    lines = []
    cp = case_problems(case_problem_plan(cfg, "right", case), ts, red, echo=lines.append)
    std = cp.standard
    assert std.violation_mm and std.violation_mm["crossing"] > 0.1  # the seed-style fit breaks the rule
    assert violation_mm(cp.full, cp.x_std) == {}  # the standard used (the start) is admissible
    assert std.replaced and cp.fit is std.admissible and cp.fit is not std.fit
    assert (cp.fit.l_att, cp.fit.l_entry) != (std.fit.l_att, std.fit.l_entry)
    assert np.array_equal(cp.x_std, cp.full.space.from_design(cp.fit.design).clip(cp.full.space.lower,
                                                                                 cp.full.space.upper))
    assert any("breaks crossing by" in ln for ln in lines) and any("admissible standard L_att" in ln for ln in lines)
    # an admissible seed-style fit is kept as it is (the left grasper on the same task)
    left = case_problems(case_problem_plan(cfg, "left", case), ts, red)
    assert left.standard.violation_mm == {} and not left.standard.replaced and left.fit is left.standard.fit


def test_no_admissible_design_on_the_grid_keeps_the_fit_and_says_why(tiny):
    cfg, ts, red, case = tiny
    cp = case_problems(case_problem_plan(cfg, "right", case), ts, red)
    bad = (cp.standard.fit.l_att, cp.standard.fit.l_entry)
    # a grid of the violating point alone: nothing admissible to fit
    one = cfg.model_copy(update={"standard": cfg.standard.model_copy(
        update={"l_att_mm": [1000 * bad[0]], "l_entry_mm": [1000 * bad[1]]})})
    track = ts["right"]
    std = admissible_standard_for(standard_fit_plan(one, one.instruments["right"]), track, case.scaffold_radius_si, cp.full,
                                  curvature=case.curvature)
    assert std.violation_mm and std.admissible is None and not std.replaced and std.used is std.fit
    assert "no point" in std.reason
    fit = fit_standard_for(standard_fit_plan(one, one.instruments["right"]), track, case.scaffold_radius_si, measure="area",
                           curvature=case.curvature)
    assert admissible_standard_for(standard_fit_plan(one, one.instruments["right"]), track, case.scaffold_radius_si, cp.full,
                                   fit=fit).fit is fit  # a fit the caller has is not fitted again


def test_run_case_starts_from_the_admissible_standard_and_records_the_violating_fit(tiny, tmp_path):
    from cyclopt.report import write_report
    from cyclopt.report.example import example_results
    from cyclopt.report.schema import CaseResult
    from cyclopt.report.text import format_tables
    from cyclopt.study.casejobs import run_case
    from cyclopt.study.plan import plan_run

    cfg, ts, red, case = tiny
    lines = []
    plan = next(p for p in plan_run(cfg).cases if p.label == f"right/{CASE}")
    r = run_case(plan, ts, red, out=tmp_path, resume=False, executor=None, echo=lines.append)
    v = r["violating_standard"]
    assert v["replaced"] and v["violations_mm"]["crossing"] > 0.1 and 0.0 <= v["task_coverage_pct"] <= 100.0
    assert r["standard"]["violations_mm"] == {}  # the table's standard is admissible
    assert r["standard"]["design"] != v["design"]
    assert r["optimised"]["task_coverage_pct"] >= r["standard"]["task_coverage_pct"] - 1e-9  # never below it
    for k in ("_rng_seed", "_optimiser"):
        r.pop(k)
    c = CaseResult.model_validate(r)
    res = example_results(0, cases=1, baseline=False, study=False)
    res = res.model_copy(update={"cases": [c]})
    text = format_tables(res)
    row = next(ln for ln in text.splitlines() if ln.strip().startswith("right") and CASE in ln)
    assert f"{c.standard.task_coverage_pct:.1f}*" in row
    assert (f"* right, {CASE}: the seed-style standard fit (L_att {1000 * v['l_att_m']:.0f} mm, "
            f"L_entry {1000 * v['l_entry_m']:.0f} mm: {v['task_coverage_pct']:.1f} %") in text
    assert f"breaks crossing by {v['violations_mm']['crossing']:.2f} mm on the full task; the standard shown" in text
    html = write_report(res, tmp_path / "report").read_text()
    assert 'data-flag="refit"' in html and "fitted among admissible designs" in html


def test_old_results_without_the_field_still_load():
    from cyclopt.report.example import example_results
    from cyclopt.report.schema import CaseResult

    c = example_results(0, cases=1, baseline=False, study=False).cases[0]
    data = c.model_dump(exclude_none=True)
    assert "violating_standard" not in data
    assert CaseResult.model_validate(data).violating_standard is None
