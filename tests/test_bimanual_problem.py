"""The joint bimanual problem: vector layout, tiers, agreement with the parts, the optimiser."""

import math
import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from cyclopt.bimanual.collisions import check_collisions
from cyclopt.bimanual.problem import (
    BimanualOptions,
    BimanualProblem,
    BimanualSpace,
    optimise_bimanual,
    sample_margins,
)
from cyclopt.data.taskspace import Track
from cyclopt.design import standard_design
from cyclopt.kinematics import home_pose
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
from cyclopt.rotations import matrix_from_yaw_pitch_roll

OPTS = ObjectiveOptions(method="numpy", grid_step=0.006, dexterous_yaw=0.0, dexterous_pitch=0.0)


def turned(design, angle):
    return design.replace(tendons=[dict(t.model_dump(), theta=float(np.mod(t.theta + angle, 2 * np.pi)))
                                   for t in design.tendons])


def tracks(n=12, seed=0, gap=0.012):
    """Synchronised tracks: the left tip around +y, the right around −y of the home pose."""
    rng = np.random.default_rng(seed)
    d = standard_design()
    p0, R0 = home_pose(d)
    t = np.arange(n) / 10.0
    out = {}
    for h, s in (("left", gap), ("right", -gap)):
        P = p0 + [0, s, 0] + rng.normal(0, 0.003, (n, 3))
        R = matrix_from_yaw_pitch_roll(rng.normal(0, 0.1, (n, 3))) @ R0
        out[h] = Track(t, P, R, rng.normal(0, 0.2, (n, 3)))
    return out


def problem(tr=None, space=None, options=None):
    tr = tracks() if tr is None else tr
    sp = DesignSpace.for_design(standard_design()) if space is None else space
    probs = {h: DesignProblem(sp, tr[h], OPTS) for h in ("left", "right")}
    return BimanualProblem(BimanualSpace({h: sp for h in probs}), probs, options)


def test_space_layout_shares_the_scaffold_once():
    sp = DesignSpace(curvature="double", free=("R_s",))
    bs = BimanualSpace({"left": sp, "right": sp})
    assert bs.dim == 2 * sp.dim - 1
    assert bs.names.count("R_s") == 1
    assert "left.theta_1" in bs.names and "right.xi_z" in bs.names
    x = bs.random(0)
    parts = bs.split(x)
    assert parts["left"][sp.index("R_s")] == parts["right"][sp.index("R_s")]
    np.testing.assert_array_equal(bs.join(parts), x)
    parts["right"] = parts["right"].copy()
    parts["right"][sp.index("R_s")] += 1e-3
    with pytest.raises(ValueError, match="shared"):
        bs.join(parts)
    with pytest.raises(ValueError, match="one scaffold"):
        BimanualSpace({"left": sp, "right": DesignSpace(curvature="double", scaffold_radius=0.03)})


def test_designs_round_trip_through_the_joint_vector():
    bp = problem()
    pair = {"left": standard_design(), "right": turned(standard_design(), math.pi / 3)}
    x = bp.space.from_designs(pair)
    back = bp.space.to_designs(x)
    assert back["left"] == pair["left"]
    np.testing.assert_allclose(back["right"].theta, pair["right"].theta, atol=1e-12)


def test_hole_conflict_is_a_violation():
    bp = problem()
    ev = bp.evaluate(bp.space.from_designs({"left": standard_design(), "right": standard_design()}))
    assert ev.band == 1 and ev.violations["holes"] == pytest.approx(6 * 2e-3)
    assert 3 <= ev.value <= 4


def test_coverage_is_both_feasible_and_no_collision():
    """The joint coverage equals the parts computed independently."""
    tr = tracks(n=20, gap=0.006)
    bp = problem(tr, options=BimanualOptions(overtube_radius=2e-3))
    pair = {"left": standard_design(), "right": turned(standard_design(), math.pi / 3)}
    ev = bp.evaluate(bp.space.from_designs(pair))
    m = {h: sample_margins(pair[h], tr[h], OPTS) for h in pair}
    col = check_collisions(pair, tr, bp.options.collision_options(), overtube_radius=2e-3)
    want = (m["left"] >= 0) & (m["right"] >= 0) & ~col.collides
    assert col.collides.any(), "the test needs some colliding samples"
    assert ev.coverage == pytest.approx(want.mean())
    assert ev.n_colliding == col.n_colliding
    for h in pair:  # the per-sample margins agree with the single-hand objective's coverage
        cov, min_margin, _, _ = bp.problems[h].coverage(pair[h])
        assert ev.hand_coverage[h] == pytest.approx(cov)
        assert m[h].min() == pytest.approx(min_margin)
    if want.all():
        assert ev.band == 3
    else:
        assert ev.band == 2 and 1 <= ev.value < 2


def test_band_three_is_the_mean_workspace_of_the_hands():
    """Hands 24 mm apart at a few well-inside poses: all covered, value from both workspaces."""
    d = standard_design()
    p0, R0 = home_pose(d)
    tr = {h: Track(np.arange(3.0), p0 + [0, s, 0] + np.zeros((3, 3)), np.tile(R0, (3, 1, 1)), np.zeros((3, 3)))
          for h, s in (("left", 0.012), ("right", -0.012))}
    bp = problem(tr)
    pair = {"left": d, "right": turned(d, math.pi / 3)}
    ev = bp.evaluate(bp.space.from_designs(pair))
    assert ev.band == 3 and ev.n_colliding == 0 and ev.coverage == 1.0
    w = [bp.problems[h].workspace(pair[h])[1] for h in pair]
    assert ev.workspace == pytest.approx(np.mean(w))
    assert ev.value == pytest.approx(-ev.workspace / (1 + ev.workspace))


def test_colliding_samples_rank_below_clear_ones():
    """Same feasibility, more collisions: a worse value (band 2 is ordered by uncovered samples)."""
    pair = {"left": standard_design(), "right": turned(standard_design(), math.pi / 3)}
    near = problem(tracks(n=16, gap=0.004))
    far = problem(tracks(n=16, gap=0.004), options=BimanualOptions(overtube_radius=1e-4, clearance=0.0))
    x = near.space.from_designs(pair)
    e_near, e_far = near.evaluate(x), far.evaluate(x)
    assert e_near.n_colliding > e_far.n_colliding
    assert e_near.value > e_far.value


def test_problem_is_picklable_and_vectorised():
    bp = problem()
    bp2 = pickle.loads(pickle.dumps(bp))
    X = bp.space.random(1, size=3)
    np.testing.assert_array_equal(bp(X), bp2(X))
    with pytest.raises(ValueError, match="shape"):
        bp(np.zeros(3))


def test_unsynchronised_problems_are_refused():
    tr = tracks()
    sp = DesignSpace.for_design(standard_design())
    right = tr["right"].subset(np.arange(len(tr["right"]) - 1))
    with pytest.raises(ValueError, match="synchronise"):
        BimanualProblem(BimanualSpace({"left": sp, "right": sp}),
                        {"left": DesignProblem(sp, tr["left"], OPTS), "right": DesignProblem(sp, right, OPTS)})


def test_optimise_bimanual_from_the_standard_pair(tmp_path):
    """The optimiser, its checkpoint and an executor work on the joint problem; the result is
    never worse than the start; serial and threaded runs agree."""
    bp = problem(tracks(n=8, gap=0.01))
    start = {"left": standard_design(), "right": turned(standard_design(), math.pi / 3)}
    f0 = bp(bp.space.from_designs(start))
    ck = tmp_path / "b.ckpt"
    res = optimise_bimanual(bp, [start], max_evals=60, rng=1, checkpoint=ck, swarm_size=10, problem_id="t")
    assert ck.exists() and res.nfev == 60 and res.fun <= f0
    with ThreadPoolExecutor(2) as ex:
        res2 = optimise_bimanual(bp, [start], max_evals=60, rng=1, executor=ex, swarm_size=10)
    assert res2.fun == res.fun
    np.testing.assert_array_equal(res2.x, res.x)
    res3 = optimise_bimanual(bp, [start], max_evals=60, rng=1, checkpoint=ck, resume=True, swarm_size=10,
                             problem_id="t")
    assert res3.fun == res.fun


def test_covered_and_subset_agree_with_evaluate():
    tr = tracks(n=20, gap=0.006)
    bp = problem(tr)
    pair = {"left": standard_design(), "right": turned(standard_design(), math.pi / 3)}
    x = bp.space.from_designs(pair)
    ok = bp.covered(pair)
    assert ok.mean() == pytest.approx(bp.evaluate(x).coverage)
    assert ok.any() and not ok.all()
    idx = [0, 3, 5, 8, 11, 19]
    sub = bp.subset(idx)
    assert sub.n_samples == 6 and sub.evaluate(x).coverage == pytest.approx(ok[idx].mean())
