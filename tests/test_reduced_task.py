"""The reduced task stands for the full one (issue 22 item 7): representation weights, the weighted
objective, and the optimised design's full-task coverage within GAP_POINTS of the objective's prediction."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cyclopt
from cyclopt.data.reduce import representation
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
from cyclopt.rotations import matrix_from_yaw_pitch_roll

DEG = math.pi / 180
QUICK = dict(dexterous_yaw=5 * DEG, dexterous_pitch=5 * DEG, grid_step=0.004, threads=1, origin="coverage")


def _track(n=3000, seed=0):
    """Samples about the standard design's home pose (±12 mm, ±10°), small loads: some reachable, some not."""
    d = cyclopt.standard_design()
    rng = np.random.default_rng(seed)
    p, R = cyclopt.home_pose(d)
    P = p + rng.uniform(-0.012, 0.012, (n, 3))
    Rs = R @ matrix_from_yaw_pitch_roll(rng.uniform(-10 * DEG, 10 * DEG, (n, 3)))
    return d, Track(np.arange(n) * 0.01, P, Rs, rng.normal(0, 0.3, (n, 3)))


def test_weights_sum_to_the_full_count_and_each_kept_sample_stands_for_itself():
    from cyclopt.study.build import reduce_for_optimisation, representation_weights

    _, tr = _track()
    red = reduce_for_optimisation(TaskSpace({"left": tr}), 150)
    kept = red["left"]
    assert 0 < len(kept) <= 150
    owner, w = representation(tr, kept)
    assert w.sum() == len(tr) and w.dtype.kind == "i"
    assert np.all(w >= 1)
    np.testing.assert_array_equal(np.bincount(owner, minlength=len(kept)), w)
    np.testing.assert_array_equal(representation_weights(tr, red, "left"), w)
    # each kept sample is its own representative (it is a sample of the full track, distance 0)
    idx = np.searchsorted(tr.times, kept.times)
    np.testing.assert_array_equal(owner[idx], np.arange(len(kept)))


def test_weighted_objective_estimates_the_full_coverage_and_both_paths_agree():
    from cyclopt.study.build import reduce_for_optimisation

    d, tr = _track()
    red = reduce_for_optimisation(TaskSpace({"left": tr}), 150)["left"]
    _, w = representation(tr, red)
    space = DesignSpace.for_design(d)
    opts = ObjectiveOptions(**QUICK)
    weighted = DesignProblem(space, red, opts, sample_weights=w)
    plain = DesignProblem(space, red, opts)
    ones = DesignProblem(space, red, opts, sample_weights=np.ones(len(red), np.int64))
    full = DesignProblem(space, tr, opts)
    x = space.from_design(d)
    ev_w, ev_p, ev_1, ev_f = (p.evaluate(x) for p in (weighted, plain, ones, full))
    assert ev_f.band == 2 and 0.2 < ev_f.coverage < 0.95  # a task this design half reaches
    # weights of one: the plain objective, to the bit
    assert (ev_1.value, ev_1.coverage, ev_1.miss) == (ev_p.value, ev_p.coverage, ev_p.miss)
    # the weighted share is Σ w·covered / N, and the reference path gives the same numbers
    m = plain.coverage(d)
    ref = weighted.evaluate(x, reference=True)
    assert (ref.value, ref.coverage, ref.miss) == (ev_w.value, ev_w.coverage, ev_w.miss)
    covered = np.ones(len(red), bool)
    from cyclopt.study.verify import missed_samples

    covered[missed_samples(plain, d)] = False
    assert ev_w.coverage == pytest.approx(w[covered].sum() / len(tr))
    assert m[3] == int(covered.sum())
    # band 2 counts uncovered full-task samples: the value is on the full objective's scale
    assert 1.0 <= ev_w.value < 2.0
    n_unc = len(tr) - int(w[covered].sum())
    assert ev_w.value == pytest.approx(1 + (n_unc + 0.5 * ev_w.miss) / (len(tr) + 1))
    # the weighted estimate is closer to the full coverage than the plain share
    assert abs(ev_w.coverage - ev_f.coverage) < abs(ev_p.coverage - ev_f.coverage)


def test_bad_weights_are_refused():
    d, tr = _track(50)
    space = DesignSpace.for_design(d)
    for bad in (np.ones(49, np.int64), np.ones(50), -np.ones(50, np.int64), np.zeros(50, np.int64)):
        with pytest.raises(ValueError, match="sample_weights"):
            DesignProblem(space, tr, ObjectiveOptions(**QUICK), sample_weights=bad)


def _verified(tmp_path, tag, evals=240, weighted=True):
    from cyclopt.study.build import reduce_for_optimisation
    from cyclopt.study.plan import optimiser_plan
    from cyclopt.study.verify import optimise_verified
    from cyclopt.study.config import config_from_dict, load_preset

    d, tr = _track()
    red = reduce_for_optimisation(TaskSpace({"left": tr}), 150)["left"]
    _, w = representation(tr, red)
    space = DesignSpace.for_design(d)
    opts = ObjectiveOptions(**QUICK)
    reduced = DesignProblem(space, red, opts, sample_weights=w if weighted else None)
    full = DesignProblem(space, tr, opts)
    base = load_preset("quick").model_dump()
    base["optimiser"].update(max_evals=evals, workers=1, checkpoint_every=1)
    base["optimiser"]["hybrid"]["swarm_size"] = 12
    cfg = config_from_dict(base)
    said: list[str] = []
    x, rounds, info = optimise_verified(reduced, full, space.from_design(d),
                                        plan=optimiser_plan(cfg, max_evals=evals, rng_seed=7), ckpt=tmp_path / f"{tag}.ckpt",
                                        resume=False, executor=None, label="tiny",
                                        echo=said.append)
    return x, info, full, said


def test_optimised_design_is_within_the_gap_bound_and_the_result_is_deterministic(tmp_path):
    from cyclopt.study.verify import GAP_POINTS

    x, info, full, said = _verified(tmp_path, "a")
    check = info["check"]
    # the full coverage is the design's own, measured here again
    assert check["full_coverage_pct"] == pytest.approx(100 * full.evaluate(x).coverage)
    assert check["full_samples"] == len(full.track)
    # round 1 alone misses the bound on this task (weighted but too few samples) ...
    assert abs(info["gap_points_round1"]) > GAP_POINTS
    # ... the verification rounds grow the set until it holds
    assert check["rounds"] >= 2 and check["added_samples"] > 0
    assert abs(check["gap_points"]) <= GAP_POINTS
    assert any("the objective predicted" in s for s in said)
    x2, info2, _, _ = _verified(tmp_path, "b")
    np.testing.assert_array_equal(x, x2)
    assert info2["check"] == check


def test_unweighted_ranking_the_default_also_ends_within_the_gap_bound(tmp_path):
    """``[task] reduced_weights = "none"`` (the default): each kept sample counts once, and the grown
    rounds and the last full-task round still bring the kept design within the bound."""
    from cyclopt.study.build import reduced_weights
    from cyclopt.study.verify import GAP_POINTS
    from cyclopt.study.config import load_preset

    cfg = load_preset("quick")
    assert cfg.task.reduced_weights == "none"
    _, tr = _track()
    red = TaskSpace({"left": tr.subset(np.arange(0, len(tr), 20))})
    assert reduced_weights(cfg, tr, red, "left") is None
    w_cfg = cfg.model_copy(update={"task": cfg.task.model_copy(update={"reduced_weights": "representation"})})
    assert reduced_weights(w_cfg, tr, red, "left").sum() == len(tr)
    x, info, full, _ = _verified(tmp_path, "plain", weighted=False)
    assert abs(info["check"]["gap_points"]) <= GAP_POINTS
    assert info["check"]["full_coverage_pct"] == pytest.approx(100 * full.evaluate(x).coverage)
