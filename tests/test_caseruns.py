"""The case study's jobs side by side (optimiser.parallel = "cases") give the results of one after the other."""

from __future__ import annotations

import pytest

from cyclopt.problem.timing import StageTimer
from cyclopt.report.schema import load_results
from cyclopt.study.caseruns import side_by_side
from cyclopt.study.plan import BaselinePlan, plan_run
from cyclopt.study.casestudy import run_study
from cyclopt.study.config import ConfigError, config_from_dict, load_config, load_preset

from test_casestudy import TINY, _cli, interrupt_once_checkpointed

# Two jobs (the baseline and one case), two workers.
TWO_JOBS = TINY.format(evals=300, baseline="true").replace("workers = 1", "workers = 2")


def _config(tmp_path, parallel: str):
    path = tmp_path / f"{parallel}.toml"
    path.write_text(TWO_JOBS + f'parallel = "{parallel}"\n')
    return path, load_config(path, base=load_preset("quick"))


def test_jobs_and_when_they_run_side_by_side():
    quick = load_preset("quick")
    plan = plan_run(quick)
    jobs = plan.jobs
    assert isinstance(jobs[0], BaselinePlan) and jobs[0].label == "baseline"
    assert [j.label for j in jobs[1:]] == [f"{i}/{c.name}" for i in quick.instruments for c in quick.cases]
    assert side_by_side(plan, None) == 2
    alone = quick.model_copy(update={"baseline": False, "instruments": {"left": quick.instruments["left"]},
                                     "cases": quick.cases[:1]})
    assert side_by_side(plan_run(alone), None) == 0          # one job: its swarms use the workers instead
    assert side_by_side(plan, "local:2") == 0  # Dask evaluates the swarms
    one = quick.model_copy(update={"optimiser": quick.optimiser.model_copy(update={"workers": 1})})
    assert side_by_side(plan_run(one), None) == 0
    ev = quick.model_copy(update={"optimiser": quick.optimiser.model_copy(update={"parallel": "evaluations"})})
    assert side_by_side(plan_run(ev), None) == 0
    with pytest.raises(ConfigError, match="parallel"):
        config_from_dict({**quick.model_dump(), "optimiser": {**quick.optimiser.model_dump(), "parallel": "threads"}})


def test_stage_timer_merge_adds_a_workers_stages_in_order():
    a, b = StageTimer(), StageTimer()
    a.record("x/optimisation", {"wall_s": 2.0, "evaluations": 10})
    b.record("x/optimisation", {"wall_s": 1.0, "evaluations": 10})
    b.record("y/fit", {"wall_s": 0.5})
    a.merge(b.as_dict())
    d = a.as_dict()
    assert list(d) == ["x/optimisation", "y/fit"]
    assert d["x/optimisation"]["wall_s"] == 3.0 and d["x/optimisation"]["evaluations"] == 20
    assert d["x/optimisation"]["per_evaluation_ms"] == pytest.approx(150.0)


@pytest.fixture(scope="module")
def cases_run(tmp_path_factory):
    """The two-job run with its jobs side by side: ``(config path, echo lines, results)``, shared by the
    tests that compare against it (one run instead of one per test)."""
    tmp = tmp_path_factory.mktemp("cases")
    path, cfg = _config(tmp, "cases")
    lines: list[str] = []
    return path, lines, run_study(cfg, tmp / "a", echo=lines.append, report=False)


def _same(a, b):
    assert a.baseline.optimised.design == b.baseline.optimised.design
    assert a.baseline.optimised.dexterous_volume_cm3 == b.baseline.optimised.dexterous_volume_cm3
    for ca, cb in zip(a.cases, b.cases, strict=True):
        assert ca.optimised.design == cb.optimised.design
        assert ca.optimised.task_coverage_pct == cb.optimised.task_coverage_pct
        assert ca.optimised.area_cm2 == cb.optimised.area_cm2
        assert ca.standard.design == cb.standard.design
        assert ca.optimised.misses == cb.optimised.misses


def test_side_by_side_gives_the_results_of_one_after_the_other(tmp_path, cases_run):
    _, lines, a = cases_run
    _, evals = _config(tmp_path, "evaluations")
    b = run_study(evals, tmp_path / "b", echo=lambda s: None, report=False)
    _same(a, b)
    # The workers' messages reached echo, and their stage times the breakdown.
    assert any("side by side in 2 worker processes" in s for s in lines)
    assert any(s.startswith("baseline: standard") for s in lines)
    assert any(s.startswith("left/single curvature, 70 mm: standard") for s in lines)
    bd = a.meta.breakdown
    assert bd["baseline/optimisation"]["evaluations"] > 0
    assert bd["left/single curvature, 70 mm/optimisation"]["evaluations"] > 0
    assert bd["all jobs, 2 side by side"]["evaluations"] == (bd["baseline/optimisation"]["evaluations"]
                                                             + bd["left/single curvature, 70 mm/optimisation"]["evaluations"])
    assert bd["kernels compiled or loaded, side by side"]["wall_s"] > 0
    # The optimisations' union of wall time: at least the longer one, at most both together.
    side = bd["optimisations, 2 side by side"]
    walls = [bd[k]["wall_s"] for k in ("baseline/optimisation", "left/single curvature, 70 mm/optimisation")]
    assert side["evaluations"] == bd["all jobs, 2 side by side"]["evaluations"]
    assert max(walls) * 0.999 <= side["wall_s"] <= sum(walls) * 1.001
    assert side["per_evaluation_ms"] == pytest.approx(1e3 * side["wall_s"] / side["evaluations"])


def test_ctrl_c_while_jobs_run_side_by_side_keeps_checkpoints_and_resume_is_exact(tmp_path, cases_run):
    cfg_path, _, ref = cases_run
    out = tmp_path / "out"
    interrupt_once_checkpointed(cfg_path, out, "left-single-curvature-70-mm.ckpt", cwd=tmp_path)
    resumed = _cli("run", "--quick", "--config", str(cfg_path), "--out", str(out), "--no-report", "--resume",
                   cwd=tmp_path)
    text, _ = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, text
    _same(load_results(out / "results.json"), ref)


BOTH_HANDS = (TINY.format(evals=150, baseline="false").replace("workers = 1", "workers = 2")
              .replace('[instruments.left]\nloads = "measured"\n',
                       '[instruments.left]\nloads = "measured"\n[instruments.right]\nloads = "zero"\n')
              + '[bimanual]\njoint_cases = ["single curvature, 70 mm"]\nmax_evals = 60\n')


def _timeless(v):
    """``v`` without its wall times (they differ run to run by nature)."""
    if isinstance(v, dict):
        return {k: _timeless(x) for k, x in v.items() if k != "wall_time_s"}
    if isinstance(v, list):
        return [_timeless(x) for x in v]
    return v


def test_bimanual_parts_side_by_side_are_those_of_one_after_the_other(tmp_path):
    runs = {}
    for parallel in ("cases", "evaluations"):
        path = tmp_path / f"{parallel}.toml"
        text = BOTH_HANDS.replace("checkpoint_every = 1\n", f'checkpoint_every = 1\nparallel = "{parallel}"\n')
        path.write_text(text)
        runs[parallel] = run_study(load_config(path, base=load_preset("quick")), tmp_path / parallel,
                                   echo=lambda s: None, report=False)
    a, b = runs["cases"], runs["evaluations"]
    assert [c.optimised.design for c in a.cases] == [c.optimised.design for c in b.cases]
    assert a.bimanual["joint"] and a.bimanual["compatibility"]
    assert _timeless(a.bimanual) == _timeless(b.bimanual)
    assert "bimanual/single curvature, 70 mm (joint)" in a.meta.breakdown


def test_a_portfolio_runs_each_start_with_its_method(tmp_path):
    from cyclopt.study.config import start_methods

    quick = load_preset("quick")
    assert start_methods(quick.optimiser) == ["hybrid"] * quick.optimiser.starts
    path = tmp_path / "p.toml"
    path.write_text(TINY.format(evals=200, baseline="false")
                    + 'portfolio = ["hybrid", "cma-es"]\ncma-es.restarts = 3\n')
    cfg = load_config(path, base=load_preset("quick"))
    assert start_methods(cfg.optimiser) == ["hybrid", "cma-es"]
    res = run_study(cfg, tmp_path / "out", echo=lambda s: None, report=False)
    stages = set(res.cases[0].optimised.history.stage)
    assert any(s.startswith("cma-es") and s.endswith("(start 2)") for s in stages), stages
    assert any(not s.startswith("cma-es") for s in stages)
    with pytest.raises(ConfigError, match="portfolio"):
        config_from_dict({**quick.model_dump(), "optimiser": {**quick.optimiser.model_dump(), "portfolio": ["de"]}})
    with pytest.raises(ConfigError, match="either portfolio"):
        config_from_dict({**quick.model_dump(),
                          "optimiser": {**quick.optimiser.model_dump(), "portfolio": ["hybrid"], "starts": 3}})
