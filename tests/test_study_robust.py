"""The study's robust designs and guarantees (issue 28 items 1 and 3): the configuration,
never below the standard, designs that break a constraint flagged wherever their coverage is printed."""

import math

import numpy as np
import pytest

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
from cyclopt.study.aggregate import AggregateProblem
from cyclopt.study.cohort import _Scorer, format_study_tables, load_study_preset, study_config_from_dict
from cyclopt.study.config import ConfigError
from cyclopt.study.robust import keep_better, violation_mm

DESIGN = cyclopt.standard_design()
SPACE = DesignSpace.for_design(DESIGN)
X_STD = SPACE.from_design(DESIGN)
OPTS = ObjectiveOptions(method="numpy", grid_step=0.006, dexterous_yaw=0.0, dexterous_pitch=0.0, origin="coverage")


def _track(n=6, seed=0):
    rng = np.random.default_rng(seed)
    p, R = cyclopt.home_pose(DESIGN)
    return Track(np.arange(n, dtype=float), p + rng.uniform(-0.002, 0.002, (n, 3)), np.tile(R, (n, 1, 1)),
                 np.zeros((n, 3)))


def _config(**objective):
    data = load_study_preset("study-quick").model_dump()
    data["objective"] = {"robust": objective}
    return study_config_from_dict(data, "test.toml")


def test_robust_configuration_is_validated_at_load():
    cfg = _config(delta_mm=1.5, eps_deg=3.0, load_factor=1.2, margin_N=2.0)
    o = cfg.objective.robust.options()
    assert o.delta == pytest.approx(0.0015) and o.eps == pytest.approx(math.radians(3.0))
    assert o.load_factor == 1.2 and o.margin == 2.0 and o.size == 12
    with pytest.raises(ConfigError, match=r"(?s)test.toml.*objective.robust.delta_mm"):
        _config(delta_mm=-1.0)
    with pytest.raises(ConfigError, match=r"objective.robust.delta: unknown key"):
        _config(delta=1.0)
    with pytest.raises(ConfigError, match="objective.robust.margin_N"):
        _config(margin_N=math.nan)
    data = load_study_preset("study-quick").model_dump()
    data["cohort"]["robust_aggregations"] = ["pooled", "pooled"]
    with pytest.raises(ConfigError, match="robust_aggregations must not repeat"):
        study_config_from_dict(data)


def test_never_below_the_standard_over_seeds():
    """Property over optimiser seeds: without the standard in its swarm a tiny random search
    ends below it; the study's answer (keep_better) never does, and says which won."""
    from cyclopt.optim import minimize

    agg = AggregateProblem([DesignProblem(SPACE, _track(seed=s), OPTS) for s in (0, 1)], "pooled")
    f_std = float(agg(X_STD))
    kept = []
    for seed in range(6):
        res = minimize(agg, agg.bounds, rng=seed, max_evals=24, periodic=agg.periodic, swarm_size=8,
                       pattern_search=False, annealing=False, pfo=False)
        x, which, f_opt, f_s = keep_better(agg, res.x, X_STD)
        assert f_s == f_std and float(agg(x)) == min(f_opt, f_std) <= f_std
        assert which == ("standard" if f_std < f_opt else "optimised")
        kept.append(which)
    assert "standard" in kept  # the rule mattered in this property, not only held by luck


def _broken():
    """The standard with tendon 2's feeding point on tendon 1's: two holes in one place (and crossing)."""
    x = X_STD.copy()
    x[SPACE.names.index("theta_2")] = x[SPACE.names.index("theta_1")]
    return x


def test_violation_mm_names_the_broken_constraints():
    pr = DesignProblem(SPACE, _track(), OPTS)
    assert violation_mm(pr, X_STD) == {}
    v = violation_mm(pr, _broken())
    assert v and all(a > 0 for a in v.values()) and "holes" in v


def test_a_constraint_violating_design_is_flagged_in_scores_and_tables():
    from cyclopt.report.example import example_results

    scorer = _Scorer(SPACE, OPTS, [_track(seed=0), _track(seed=1)])
    ok, bad = scorer(DESIGN), scorer(SPACE.to_design(_broken()))
    assert ok["violation_mm"] == [0.0, 0.0]
    assert min(bad["violation_mm"]) > 0
    res = example_results(0, cases=1, baseline=False, study=True)
    st = res.study
    k = len(st.recordings)
    e0 = st.entries[0].model_copy(update={"violation_mm": [0.0] * k, "heldout_violation_mm": [0.0] * k})
    e1 = st.entries[1].model_copy(update={"violation_mm": [0.0] + [1.5] * (k - 1), "heldout_violation_mm": [0.0] * k})
    clean = format_study_tables(res.model_copy(update={"study": st.model_copy(update={"entries": [e0]})}))
    assert "!" not in clean
    text = format_study_tables(res.model_copy(update={"study": st.model_copy(update={"entries": [e0, e1]})}))
    assert "breaks a constraint" in text
    row = next(ln for ln in text.splitlines() if ln.strip().startswith(st.recordings[1].name))
    assert f"{e1.method} {e1.coverage_pct[1]:.1f}!/" in row and f"{e0.method} {e0.coverage_pct[1]:.1f}/" in row


def test_the_report_flags_violating_designs_and_the_standard_winning(tmp_path):
    from cyclopt.report import write_report
    from cyclopt.report.example import example_results

    res = example_results(0, cases=1, baseline=False, study=True)
    st = res.study
    k = len(st.recordings)
    e1 = st.entries[1].model_copy(update={"violation_mm": [0.0] + [1.5] * (k - 1), "heldout_violation_mm": [0.0] * k,
                                          "kept": "optimised", "heldout_kept": ["standard"] + ["optimised"] * (k - 1)})
    entries = [st.entries[0], e1, *st.entries[2:]]
    path = write_report(res.model_copy(update={"study": st.model_copy(update={"entries": entries})}), tmp_path)
    html = path.read_text()
    assert 'data-flags="study"' in html
    assert f"breaks a constraint on the full recording {st.recordings[1].name} (1.50 mm)" in html
    assert "is the answer for fold 1." in html
    clean = write_report(res, tmp_path / "clean").read_text()
    assert 'data-flags="study"' not in clean


def test_a_constraint_violating_standard_of_the_case_study_is_flagged(tmp_path):
    """The right knife's double-curvature 60 mm standard breaks the clearance on the full default
    task (issue 28): Tables I-II (text and report) say so and by how much."""
    from cyclopt.report import write_report
    from cyclopt.report.example import example_results
    from cyclopt.report.text import format_tables

    res = example_results(0, cases=1, baseline=False, study=False)
    c = res.cases[0]
    bad = c.model_copy(update={"standard": c.standard.model_copy(update={"violations_mm": {"crossing": 0.96}}),
                               "optimised": c.optimised.model_copy(update={"violations_mm": {}})})
    flagged = res.model_copy(update={"cases": [bad]})
    text = format_tables(flagged)
    assert f"! {c.instrument}, {c.case}, standard: breaks crossing by 0.96 mm on the full task" in text
    row = next(ln for ln in text.splitlines() if ln.strip().startswith(c.instrument) and c.case in ln)
    assert f"{c.standard.task_coverage_pct:.1f}!" in row and "optimised: breaks" not in text
    assert "!" not in format_tables(res)
    html = write_report(flagged, tmp_path).read_text()
    assert 'data-flags="cases"' in html and "breaks crossing by 0.96 mm on the full task" in html


def _crossing_case():
    """Tendon 2's feeding point 0.4 rad from tendon 1's: the two cross at a few of 200 poses near home
    (not at the others). Two recordings; the reduced ones hold only poses where they do not cross."""
    from functools import partial

    from conftest import sample_poses

    from cyclopt.study.cohort import aggregate_problem
    from cyclopt.study.robust import violating_samples

    P, R, _, _ = sample_poses(0, DESIGN, 200, spread=1.0)
    full = Track(np.arange(200, dtype=float), P, R, np.zeros((200, 3)))
    x = X_STD.copy()
    x[SPACE.names.index("theta_2")] = x[SPACE.names.index("theta_1")] + 0.4
    fulls = [full.subset(np.arange(0, 100)), full.subset(np.arange(100, 200))]
    make = partial(aggregate_problem, SPACE, OPTS, aggregation="pooled", floor=0.8)
    reds = []
    for f, p in zip(fulls, make(fulls).problems):
        ok = np.setdiff1d(np.arange(len(f)), violating_samples(p, x))
        reds.append(f.subset(ok[::5]))
    return make, reds, fulls, x


def test_violating_samples_are_the_poses_where_tendons_cross():
    from cyclopt.problem import tendon_distances
    from cyclopt.study.robust import violating_samples

    _, _, fulls, x = _crossing_case()
    for f in fulls:
        pr = DesignProblem(SPACE, f, OPTS)
        dist, _ = tendon_distances(SPACE.arrays(x), f.positions, f.rotations)
        want = np.flatnonzero(np.min(dist, axis=1) < OPTS.clearance)
        np.testing.assert_array_equal(violating_samples(pr, x), want)
        assert violating_samples(pr, X_STD).size == 0
    assert sum(violating_samples(DesignProblem(SPACE, f, OPTS), x).size for f in fulls) > 0


def test_constraint_round_ends_admissible_on_the_full_recordings():
    """A design admissible on the reduced recordings breaks the crossing rule on the full ones: the
    round grows the sets with those poses and ends with an admissible design, and says so."""
    from cyclopt.study.robust import constraint_round

    make, reds, fulls, x = _crossing_case()
    assert violation_mm(make(reds).pooled, x) == {} and violation_mm(make(fulls).pooled, x)["crossing"] > 0
    lines = []
    xb, info = constraint_round(make, reds, fulls, x, None, max_evals=100, seed=0,
                                minimize_options={"swarm_size": 10}, echo=lines.append, label="t")
    assert info["rounds"] >= 1 and info["added_samples"] > 0 and info["evaluations"] > 0
    assert info["violation_before_mm"]["crossing"] > 0 and info["violation_after_mm"] == {}
    assert violation_mm(make(fulls).pooled, xb) == {} and info["kept"] == "round"
    assert float(make(fulls)(xb)) < float(make(fulls)(x))  # better on the fold's own objective
    assert "constraint round" in lines[0] and "admissible" in lines[-1]
    # an admissible design: no round, unchanged
    x0, info0 = constraint_round(make, reds, fulls, X_STD, None, max_evals=100, seed=0, minimize_options={})
    assert info0["rounds"] == 0 and info0["violation_before_mm"] == {} and np.array_equal(x0, X_STD)


def test_constraint_round_without_an_admissible_design_says_what_is_still_broken():
    """No budget to search: the design stays as it is and the record says it still breaks the rule
    (the fold's scores then flag it, violation_mm)."""
    from cyclopt.study.robust import constraint_round

    make, reds, fulls, x = _crossing_case()
    xb, info = constraint_round(make, reds, fulls, x, None, max_evals=0, seed=0, minimize_options={})
    assert np.array_equal(xb, x) and info["rounds"] == 0
    assert info["violation_after_mm"] == info["violation_before_mm"] and info["violation_after_mm"]["crossing"] > 0
