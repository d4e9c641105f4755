"""Robust coverage (issue 28 item 1): a sample counts only if its neighbourhood is covered."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions, RobustOptions
from cyclopt.problem.robust import robust_margins, stencil
from cyclopt.rotations import matrix_from_yaw_pitch_roll

DEG = math.pi / 180
QUICK = dict(dexterous_yaw=5 * DEG, dexterous_pitch=5 * DEG, grid_step=0.006, threads=1)


def _track(design, n=25, seed=0, spread=0.012, force=2.0):
    """Samples spread far enough around the home pose that some are near the edge of reach."""
    rng = np.random.default_rng(seed)
    p, R = cyclopt.home_pose(design)
    P = p + rng.uniform(-spread, spread, (n, 3))
    Rs = R @ matrix_from_yaw_pitch_roll(rng.uniform(-12 * DEG, 12 * DEG, (n, 3)))
    return Track(np.arange(n) * 0.01, P, Rs, rng.normal(0, force, (n, 3)))


def _designs(space, design, n=8, seed=1):
    rng = np.random.default_rng(seed)
    x0 = space.from_design(design)
    span = space.upper - space.lower
    return np.vstack([x0, x0 + rng.normal(0, 0.01, (n, space.dim)) * span])


def test_stencil_poses_are_the_neighbourhood():
    P = np.array([[0.05, 0.0, 0.0], [0.06, 0.01, 0.0]])
    R = np.tile(np.eye(3), (2, 1, 1))
    F = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, -1.0]])
    st = stencil(P, R, F, F, RobustOptions(delta=0.002, eps=5 * DEG, load_factor=2.0))
    assert st.size == 12 and st.positions.shape == (24, 3)
    pk = st.positions.reshape(2, 12, 3)
    assert np.array_equal(pk[:, 0], P)  # the sample itself first
    dist = np.linalg.norm(pk - P[:, None], axis=2)
    assert np.allclose(dist[:, 1:7], 0.002) and np.allclose(dist[:, 7:], 0.0)
    Rk = st.rotations.reshape(2, 12, 3, 3)
    tilt = np.degrees(np.arccos(np.clip(Rk[:, :, 0, 0], -1, 1)))  # tool axis vs the sample's
    assert np.allclose(tilt[:, 7:11], 5.0) and np.allclose(tilt[:, :7], 0.0)
    Fk = st.forces.reshape(2, 12, 3)
    assert np.array_equal(Fk[:, 11], 2.0 * F) and np.array_equal(Fk[:, 5], F)


def test_robust_margins_fold_to_the_least_less_the_margin():
    m = np.array([3.0, 1.0, -np.inf, 5.0, 4.0, 2.5])
    assert robust_margins(m, 3, 0.5).tolist() == [-np.inf, 2.0]
    assert robust_margins(m, 1, 0.0) is not None and np.array_equal(robust_margins(m, 1, 0.0), m)


def test_options_are_validated():
    with pytest.raises(ValidationError):
        RobustOptions(delta=-0.001)
    with pytest.raises(ValidationError):
        RobustOptions(eps=math.inf)
    with pytest.raises(ValidationError, match="Extra inputs"):
        RobustOptions(delta_mm=1.0)
    assert RobustOptions().size == 1


@pytest.mark.parametrize("robust", [
    RobustOptions(delta=0.002, eps=3 * DEG, load_factor=1.5, margin=2.0),
    RobustOptions(margin=5.0),
    RobustOptions(delta=0.003),
])
@pytest.mark.parametrize("curvature", ["straight", "double"])
def test_fast_path_agrees_with_the_reference(robust, curvature):
    kw = {} if curvature == "straight" else dict(bend_at=0.08, bend_y=0.05, bend_z=-0.05)
    d = cyclopt.standard_design(**kw)
    space = DesignSpace.for_design(d)
    pr = DesignProblem(space, _track(d), ObjectiveOptions(**QUICK, robust=robust, origin="coverage"))
    X = _designs(space, d)
    n_cov = 0
    for x in X:
        a, b = pr.evaluate(x), pr.evaluate(x, reference=True)
        assert a.band == b.band and a.coverage == b.coverage and a.min_margin == pytest.approx(b.min_margin, abs=1e-9)
        assert a.value == pytest.approx(b.value, rel=1e-12, abs=1e-12)
        n_cov += a.coverage is not None
    assert n_cov > 0  # the coverage term is reached


def test_robust_coverage_is_never_above_the_nominal_and_can_be_below():
    d = cyclopt.standard_design()
    space = DesignSpace.for_design(d)
    tr = _track(d, n=40, seed=2)
    nominal = DesignProblem(space, tr, ObjectiveOptions(**QUICK, origin="coverage"))
    robust = DesignProblem(space, tr, ObjectiveOptions(**QUICK, origin="coverage",
                                                       robust=RobustOptions(delta=0.003, eps=5 * DEG, margin=3.0)))
    same = DesignProblem(space, tr, ObjectiveOptions(**QUICK, origin="coverage", robust=RobustOptions()))
    lower = 0
    for x in _designs(space, d, n=10):
        cn, cr, cs = nominal.evaluate(x), robust.evaluate(x), same.evaluate(x)
        if cn.coverage is None:
            continue
        assert cr.coverage <= cn.coverage  # the sample itself is in its stencil
        assert cs.coverage == cn.coverage and cs.value == cn.value  # the all-zero stencil is the nominal term
        lower += cr.coverage < cn.coverage
    assert lower > 0


def test_a_margin_the_design_cannot_give_uncovers_every_sample():
    d = cyclopt.standard_design()
    space = DesignSpace.for_design(d)
    tr = _track(d, n=10, spread=0.002, force=0.1)
    x = space.from_design(d)
    ev = DesignProblem(space, tr, ObjectiveOptions(**QUICK, origin="coverage")).evaluate(x)
    assert ev.coverage > 0.5
    # the margin is at most (t_max − t_min)/2 = 29.5 N: asking for 30 N leaves nothing covered
    ev = DesignProblem(space, tr, ObjectiveOptions(**QUICK, origin="coverage",
                                                   robust=RobustOptions(margin=30.0))).evaluate(x)
    assert ev.coverage == 0.0 and ev.band == 2
