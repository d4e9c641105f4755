"""The many-recording study: aggregation semantics, folds, determinism, resume, CLI, schema."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
from typer.testing import CliRunner

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
from cyclopt.study.aggregate import TIE_WEIGHT, AggregateProblem, pool_tracks
from cyclopt.study.cohort import (
    CohortStudyConfig,
    load_study_preset,
    loo_folds,
    run_cohort_study,
    study_config_from_dict,
)
from cyclopt.study.config import ConfigError
from cyclopt.study.outdir import Keep

# ------------------------------------------------------------------ hand-built problems
DESIGN = cyclopt.standard_design()
SPACE = DesignSpace.for_design(DESIGN)
X = SPACE.from_design(DESIGN)
OPTS = ObjectiveOptions(method="numpy", grid_step=0.005, dexterous_yaw=0.0, dexterous_pitch=0.0, origin="coverage")
HEAVY = (0.0, 0.0, -500.0)  # N at the tip: no tension in 1-60 N balances it, so the sample is uncovered


def _track(n: int, n_uncovered: int) -> Track:
    p, R = cyclopt.home_pose(DESIGN)
    F = np.zeros((n, 3))
    F[:n_uncovered] = HEAVY
    return Track(np.arange(n, dtype=float), np.tile(p, (n, 1)), np.tile(R, (n, 1, 1)), F)


def _agg(uncovered: list[int], aggregation: str, floor: float = 0.8, n: int = 10) -> AggregateProblem:
    return AggregateProblem([DesignProblem(SPACE, _track(n, u), OPTS) for u in uncovered], aggregation, floor)


def test_hand_built_coverage_is_what_the_tracks_say():
    ev = _agg([0, 4], "worst").evaluate(X)
    assert ev.band == 2
    np.testing.assert_allclose(ev.coverage, [1.0, 0.6])
    assert ev.pooled_coverage == pytest.approx(0.8)


def test_worst_is_the_worst_recordings_value_and_not_below_pooled():
    agg = _agg([0, 4], "worst")
    per = [DesignProblem(SPACE, _track(10, u), OPTS)(X) for u in (0, 4)]
    u = np.array([0.0, per[1] - 1.0])  # recording 1 is in band 3 (u = 0), recording 2 in band 2
    assert agg(X) == pytest.approx(1.0 + (u.max() + TIE_WEIGHT * u.mean()) / (1 + TIE_WEIGHT))
    # the uncovered samples all in one recording: the robust value is worse than the pooled one
    assert agg(X) > _agg([0, 4], "pooled")(X)
    assert _agg([0, 4], "pooled")(X) == pytest.approx(agg.pooled(X))


def test_worst_and_pooled_rank_spread_and_concentrated_misses_oppositely():
    spread, concentrated = [2, 2], [0, 3]  # 4 misses over both vs 3 misses in one recording
    assert _agg(concentrated, "pooled")(X) < _agg(spread, "pooled")(X)  # fewer misses in all
    assert _agg(spread, "worst")(X) < _agg(concentrated, "worst")(X)    # better worst recording


def test_mean_floor_penalises_designs_below_the_floor():
    spread, concentrated = [2, 2], [0, 3]  # worst coverage 0.8 vs 0.7
    s, c = _agg(spread, "mean-floor", 0.75), _agg(concentrated, "mean-floor", 0.75)
    assert s.evaluate(X).floor_met and not c.evaluate(X).floor_met
    assert 1.0 <= s(X) < 1.5 <= c(X) < 2.0
    # a floor both meet: ordered by the mean, like pooled for equal lengths
    s, c = _agg(spread, "mean-floor", 0.5), _agg(concentrated, "mean-floor", 0.5)
    assert c(X) < s(X) < 1.5


def test_full_coverage_is_band_3_and_the_same_for_every_aggregation():
    vals = {a: _agg([0, 0], a)(X) for a in ("pooled", "worst", "mean-floor")}
    assert all(v <= 0.0 for v in vals.values())
    assert len(set(np.round(list(vals.values()), 12))) == 1
    assert vals["worst"] < _agg([0, 1], "worst")(X)  # covering all beats missing one sample


def test_swarm_call_pickle_and_violations():
    agg = _agg([1, 3], "mean-floor")
    S = np.stack([X, X + 1e-4, np.full_like(X, np.nan)])
    v = agg(S)
    assert v.shape == (3,) and v[0] == pytest.approx(agg(X)) and v[1] == pytest.approx(agg(S[1]))
    assert v[2] == 4.0  # a non-finite vector is the worst value
    assert pickle.loads(pickle.dumps(agg))(X) == pytest.approx(agg(X))
    assert agg.bounds.shape == (SPACE.dim, 2) and agg.periodic.shape == (SPACE.dim,)
    with pytest.raises(ValueError, match="aggregation"):
        _agg([0, 0], "median")
    other = DesignProblem(SPACE, _track(5, 0), OPTS.model_copy(update={"grid_step": 0.004}))
    with pytest.raises(ValueError, match="options"):
        AggregateProblem([DesignProblem(SPACE, _track(5, 0), OPTS), other], "worst")


def test_pool_tracks_keeps_every_sample_and_increasing_times():
    t = pool_tracks([_track(3, 1), _track(4, 0)])
    assert len(t) == 7 and np.all(np.diff(t.times) >= 0)
    assert np.count_nonzero(t.forces[:, 2]) == 1


# ------------------------------------------------------------------------------ folds
def test_loo_folds_hold_out_each_recording_once():
    names = ["a", "b", "c", "d"]
    folds = loo_folds(names)
    assert folds[0].name == "all" and folds[0].train == (0, 1, 2, 3) and folds[0].heldout is None
    held = [f.heldout for f in folds[1:]]
    assert sorted(held) == [0, 1, 2, 3]
    for f in folds[1:]:
        assert f.heldout not in f.train and sorted((*f.train, f.heldout)) == [0, 1, 2, 3]
    assert [f.name for f in loo_folds(names, leave_one_out=False)] == ["all"]


# ------------------------------------------------------------------------ configuration
def test_presets_load_and_defaults_are_small():
    cfg = load_study_preset("study")
    assert list(cfg.instruments) == ["left"] and [c.name for c in cfg.cases] == ["single curvature, 70 mm"]
    assert (cfg.cohort.n_surgeons, cfg.cohort.n_repeats) == (3, 2)
    assert load_study_preset("study-quick").optimiser.max_evals < cfg.optimiser.max_evals


def test_config_errors_name_the_key():
    base = load_study_preset("study-quick").model_dump()
    base["cohort"]["n_surgeon"] = 3
    with pytest.raises(ConfigError, match=r"cohort\.n_surgeon: unknown key"):
        study_config_from_dict(base, "x.toml")
    base = load_study_preset("study-quick").model_dump()
    base["cohort"].update(n_surgeons=1, n_repeats=1)
    with pytest.raises(ConfigError, match="at least 2 recordings"):
        study_config_from_dict(base)


def test_cli_bad_key_exits_2_naming_file_and_key(tmp_path):
    from cyclopt.cli import app

    bad = tmp_path / "bad.toml"
    bad.write_text("[cohort]\nn_surgeons = 2\nflor_pct = 70\n")
    r = CliRunner().invoke(app, ["study", str(bad), "--quick", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "cohort.flor_pct: unknown key" in r.output and "bad.toml" in r.output
    assert not (tmp_path / "o").exists()  # nothing started


# ---------------------------------------------------------------------- a tiny study
def _tiny() -> CohortStudyConfig:
    data = load_study_preset("study-quick").model_dump()
    data["cohort"].update(n_surgeons=2, n_repeats=2, duration_s=15.0, max_samples=40)
    data["optimiser"].update(max_evals=48, workers=1, checkpoint_every=1)
    data["optimiser"]["hybrid"]["swarm_size"] = 12
    data["workspace"].update(step_mm=4.0)
    data["standard"].update(l_att_mm=[20.0, 40.0], l_entry_mm=[35.0, 65.0])
    return study_config_from_dict(data)


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "out"
    lines = []
    # its checkpoints kept (the folds are read from them below); by default a finished study removes them
    res = run_cohort_study(_tiny(), out, echo=lines.append, report=True, keep=Keep(checkpoints=True))
    return out, res, lines


def test_tiny_study_writes_valid_results_and_report(tiny_study):
    from cyclopt.report.schema import load_results

    out, res, _ = tiny_study
    loaded = load_results(out / "results.json")
    assert loaded.study == res.study
    st = loaded.study
    assert [r.name for r in st.recordings] == ["surgeon-1/rep1", "surgeon-1/rep2", "surgeon-2/rep1", "surgeon-2/rep2"]
    assert [e.method for e in st.entries] == ["standard", "pooled", "worst", "mean-floor", "robust-pooled"]
    for e in st.entries:
        assert len(e.coverage_pct) == 4 and len(e.heldout_coverage_pct) == 4
        assert 0.0 <= e.pooled_coverage_pct <= 100.0
    assert loaded.meta.synthetic and "synthetic" in " ".join(loaded.meta.notes)
    html = (out / "report.html").read_text()
    assert 'id="study"' in html and "surgeon-2/rep2" in html
    assert (out / "config.resolved.toml").exists() and (out / "designs" / "left-single-curvature-70-mm-worst.json").exists()
    assert len(list((out / "recording").glob("surgeon-*/rep*/take.csv"))) == 4  # the real files went through ingest


def test_tiny_study_folds_and_in_sample_optimum(tiny_study):
    out, res, _ = tiny_study
    d = out / "checkpoints" / "left-single-curvature-70-mm"
    names = [r.name for r in res.study.recordings]
    for method in ("standard", "pooled", "worst", "mean-floor", "robust-pooled"):
        held = []
        for k in range(4):
            rec = json.loads((d / f"{method}.fold{k + 1}.json").read_text())
            assert rec["heldout"] not in rec["train"] and sorted([*rec["train"], rec["heldout"]]) == sorted(names)
            held.append(rec["heldout"])
            entry = next(e for e in res.study.entries if e.method == method)
            assert entry.heldout_coverage_pct[k] == pytest.approx(rec["coverage_pct"][k])
        assert sorted(held) == sorted(names)  # each recording held out exactly once
    # the optimiser starts from the standard configuration: it never ends worse on the
    # training objective; the seeds differ per fold and method
    seeds = {json.loads(p.read_text()).get("seed") for p in d.glob("*.json") if not p.name.startswith("standard")}
    assert len(seeds) == 20


def test_tiny_study_never_below_the_standard_and_flags_violations(tiny_study):
    """Issue 28 item 3, over the 20 optimisations (each its own seed) of the quick preset made tiny:
    every fold's answer scores no worse than the standard under its own objective on the full
    training recordings, and says which won; every coverage carries its design's violation."""
    out, res, _ = tiny_study
    d = out / "checkpoints" / "left-single-curvature-70-mm"
    n = 0
    for p in d.glob("*.json"):
        rec = json.loads(p.read_text())
        assert len(rec["violation_mm"]) == 4 and all(v >= 0 for v in rec["violation_mm"])
        if rec["method"] == "standard":
            assert isinstance(rec["standard_violation_mm"], dict)
            continue
        f_opt, f_std = rec["full_objective"], rec["standard_full_objective"]
        assert rec["kept"] == ("standard" if f_std is not None and f_std < f_opt else "optimised")
        n += 1
    assert n == 20
    for e in res.study.entries:
        assert e.violation_mm is not None and len(e.heldout_violation_mm) == 4
        assert (e.kept is None) == (e.method == "standard")


def test_tiny_study_fits_the_cases_curved_standard_and_checks_constraints_on_the_full_recordings(tiny_study):
    """Issue 28: the cohort's standard has the case's curvature (seed §IV-C, as the case study's), the
    straight-tool fit is a second start; every optimised fold is checked against the constraints on
    its full training recordings, with a constraint round when it breaks one, recorded in the fold."""
    from cyclopt.design import Design

    out, res, lines = tiny_study
    d = out / "checkpoints" / "left-single-curvature-70-mm"
    for k in ["all"] + [f"fold{i + 1}" for i in range(4)]:
        std = json.loads((d / f"standard.{k}.json").read_text())
        tool = Design.from_dict(std["design"]).tool
        assert tool.curved and tool.bend_z == 0.0 and tool.bend_y != 0.0  # single curvature: bends about y only
        assert not Design.from_dict(std["straight_design"]).tool.curved
    n = 0
    for p in d.glob("*.json"):
        rec = json.loads(p.read_text())
        if rec["method"] == "standard":
            continue
        cr = rec["constraint_round"]
        assert set(cr) >= {"rounds", "violation_before_mm", "violation_after_mm", "added_samples", "kept"}
        if not cr["violation_before_mm"]:
            assert cr["rounds"] == 0 and cr["violation_after_mm"] == {}
        else:
            n += 1
        train = [i for i, r in enumerate(res.study.recordings) if r.name in rec["train"]]
        broken = any(rec["violation_mm"][i] > 0 for i in train)
        # the answer is admissible on its training recordings, or the record says what it still breaks
        assert broken == bool(cr["violation_after_mm"]) or rec["kept"] == "standard"
    assert sum("constraint round" in ln for ln in lines) == 2 * n  # each round says it starts and how it ended


def test_a_fold_that_breaks_a_constraint_on_its_full_recordings_gets_a_constraint_round(tmp_path):
    """The right knife, double curvature 70 mm, 20 samples kept per recording: fold 2's optimised
    design is admissible on the reduced recordings but crosses two tendons on the full ones. The
    constraint round grows the sets with those poses; the fold ends admissible (or, were none found,
    its coverage would be flagged: violation_mm), and its record says what was broken before and after."""
    data = _tiny().model_dump()
    data["cohort"].update(max_samples=20, aggregations=["pooled"], robust_aggregations=[])
    data["cases"] = [{"name": "double curvature, 70 mm", "curvature": "double", "bowel_diameter_mm": 70.0}]
    data["instruments"] = {"right": {"loads": "zero", "weight_N": 0.1, "weight_at_mm": 30.0}}
    out, lines = tmp_path / "out", []
    res = run_cohort_study(study_config_from_dict(data), out, echo=lines.append, report=False,
                           keep=Keep(checkpoints=True))
    d = out / "checkpoints" / "right-double-curvature-70-mm"
    names = [r.name for r in res.study.recordings]
    rounds = 0
    for p in d.glob("pooled.*.json"):
        rec = json.loads(p.read_text())
        cr = rec["constraint_round"]
        train = [names.index(n) for n in rec["train"]]
        if cr["violation_before_mm"]:
            rounds += 1
            assert cr["rounds"] >= 1 and cr["added_samples"] > 0
            still = bool(cr["violation_after_mm"])
            # admissible on every full training recording, or flagged there
            assert still == any(rec["violation_mm"][i] > 0 for i in train) or rec["kept"] == "standard"
    assert rounds >= 1, "the case no longer has a fold whose design breaks a constraint on the full recordings"
    assert any("constraint round" in ln for ln in lines)
    assert sum("constraint round(s)" in n for n in res.meta.notes) == rounds  # results.json says so too


def test_same_seed_same_study_and_resume_skips_finished_folds(tiny_study, tmp_path):
    from cyclopt.study.casestudy import StudyInterrupted

    _, ref, _ = tiny_study
    out = tmp_path / "out"
    done = []

    def stop_after_six(rec):
        done.append((rec["method"], rec["fold"]))
        if len(done) == 6:
            raise KeyboardInterrupt

    with pytest.raises(StudyInterrupted, match="--resume"):
        run_cohort_study(_tiny(), out, echo=lambda s: None, on_fold=stop_after_six, report=False)
    assert not (out / "results.json").exists()
    lines = []
    res = run_cohort_study(_tiny(), out, resume=True, echo=lines.append, report=False)
    kept = [ln for ln in lines if "finished earlier, kept" in ln]
    assert len(kept) == 6 and all(f"/{m}/{f}:" in " ".join(kept) for m, f in done)
    assert res.study == ref.study  # same seed → same designs and numbers, interrupted or not
    assert not (out / "checkpoints").exists()  # finished: removed (kept by the interrupted run until now)


@pytest.mark.slow
def test_cli_quick_study_end_to_end(tmp_path):
    """`cyclopt study --quick` as a user runs it (about 20 s here); a second run into the same folder refuses."""
    from cyclopt.cli import app
    from cyclopt.report.schema import load_results

    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["study", "--quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "held out" in r.output and "mean-floor" in r.output
    res = load_results(out / "results.json")
    assert len(res.study.recordings) == 4 and len(res.study.entries) == 5
    assert (out / "report.html").exists() and list((out / "figures").glob("study-*.png"))
    r = CliRunner().invoke(app, ["study", "--quick", "--out", str(out)])
    assert r.exit_code == 2 and "--resume" in r.output


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_results(tiny_study, tmp_path):
    """Every optimisation as one task on a real LocalCluster (127.0.0.1): same study."""
    pytest.importorskip("distributed")
    _, ref, _ = tiny_study
    res = run_cohort_study(_tiny(), tmp_path / "out", dask="local:2", echo=lambda s: None, report=False)
    assert res.study == ref.study
