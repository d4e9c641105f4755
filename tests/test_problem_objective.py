"""The tiered objective: bands, ordering, diagnostics, swarm, pickle, options."""

import math
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from pydantic import ValidationError
from hypothesis import given, settings
from hypothesis import strategies as st

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.problem import (
    BAND_COVERED,
    BAND_UNCOVERED,
    BAND_VIOLATED,
    DesignProblem,
    DesignSpace,
    ObjectiveOptions,
)
from cyclopt.problem.objective import value_covered, value_uncovered, value_violated
from cyclopt.rotations import matrix_from_yaw_pitch_roll

DEG = math.pi / 180
# A small, quick objective: ±5° in 5° steps (9 orientations), 4 mm grid.
QUICK = dict(dexterous_yaw=5 * DEG, dexterous_pitch=5 * DEG, grid_step=0.004, threads=1)


def task_track(design, n=40, heavy=0, seed=0):
    """Samples within ±4 mm and ±5° of the design's home pose with small loads,
    plus ``heavy`` samples at the home pose carrying a 200 N load (infeasible)."""
    rng = np.random.default_rng(seed)
    p, R = cyclopt.home_pose(design)
    P = p + rng.uniform(-0.004, 0.004, (n, 3))
    Rs = R @ matrix_from_yaw_pitch_roll(rng.uniform(-5 * DEG, 5 * DEG, (n, 3)))
    F = rng.normal(0, 0.2, (n, 3))
    if heavy:
        P = np.vstack([P, np.tile(p, (heavy, 1))])
        Rs = np.vstack([Rs, np.tile(R, (heavy, 1, 1))])
        F = np.vstack([F, np.tile([0.0, 0.0, -200.0], (heavy, 1))])
    return Track(np.arange(len(P)) * 0.01, P, Rs, F)


@pytest.fixture(scope="module")
def standard():
    return cyclopt.standard_design()


@pytest.fixture(scope="module")
def problem(standard):
    return DesignProblem(DesignSpace.for_design(standard), task_track(standard), ObjectiveOptions(**QUICK))


def test_standard_design_covering_the_task_is_in_the_best_band(problem, standard):
    x = problem.space.from_design(standard)
    ev = problem.evaluate(x)
    assert ev.band == BAND_COVERED
    assert ev.coverage == 1.0 and ev.min_margin > 0
    assert ev.workspace_area > 0 and -1 < ev.value < 0
    assert ev.workspace == pytest.approx(ev.workspace_area / (math.pi * 0.035**2))
    assert ev.value == value_covered(ev.workspace)
    assert ev.total_violation == 0.0 and set(ev.violations) >= {"crossing", "x_distance", "origin"}
    assert set(ev.times) == {"constraints", "coverage", "workspace", "total"}
    assert problem(x) == ev.value


def test_crossing_design_is_in_the_worst_band(problem):
    crossing = cyclopt.standard_design(p_front=0.02, l_att=-0.04)
    ev = problem.evaluate(problem.space.from_design(crossing))
    assert ev.band == BAND_VIOLATED and ev.violations["crossing"] > 0
    assert 3 < ev.value <= 4 and ev.value == value_violated(ev.total_violation)
    assert ev.coverage is None and ev.workspace is None  # later terms are skipped
    assert ev.times["coverage"] == 0.0 and ev.times["workspace"] == 0.0


def test_uncovered_task_is_in_the_middle_band(standard):
    track = task_track(standard, n=40, heavy=3)
    pr = DesignProblem(DesignSpace.for_design(standard), track, ObjectiveOptions(**QUICK))
    ev = pr.evaluate(pr.space.from_design(standard))
    assert ev.band == BAND_UNCOVERED
    assert ev.coverage == pytest.approx(40 / 43)
    assert 0 < ev.miss < 1 and ev.min_margin < 0
    assert ev.value == value_uncovered(43, 40, ev.miss) and 1 <= ev.value <= 2
    assert ev.workspace is None and ev.times["workspace"] == 0.0  # skipped outside band 3
    full = pr.evaluate(pr.space.from_design(standard), full=True)
    assert full.value == ev.value and full.workspace_area > 0 and full.workspace_volume > 0
    # the load option decides which loads coverage uses
    zero = DesignProblem(pr.space, track, ObjectiveOptions(coverage_load="zero", **QUICK))
    assert zero.evaluate(zero.space.from_design(standard)).band == BAND_COVERED


def test_weight_option_reaches_coverage_and_workspace(standard):
    track = task_track(standard)
    space = DesignSpace.for_design(standard)
    heavy = cyclopt.PointLoad(force=(0.0, 0.0, -300.0), at=0.05)
    pr = DesignProblem(space, track, ObjectiveOptions(weights=(heavy,), **QUICK))
    ev = pr.evaluate(space.from_design(standard), full=True)
    assert ev.coverage == 0.0 and ev.band == BAND_UNCOVERED and ev.workspace_area == 0.0
    # "zero" loads ignore the weight everywhere
    pr0 = DesignProblem(space, track, ObjectiveOptions(weights=(heavy,), coverage_load="zero",
                                                       workspace_load="zero", **QUICK))
    assert pr0.evaluate(space.from_design(standard)).band == BAND_COVERED


def test_measures_and_position_weight(standard):
    track = task_track(standard)
    space = DesignSpace.for_design(standard)
    x = space.from_design(standard)
    area = DesignProblem(space, track, ObjectiveOptions(**QUICK)).evaluate(x)
    vol = DesignProblem(space, track, ObjectiveOptions(measure="volume", **QUICK)).evaluate(x)
    assert vol.workspace == pytest.approx(vol.workspace_volume / (math.pi * 0.035**2 * 0.10))
    assert vol.workspace_volume > 0 and vol.workspace_area is None
    anyw = DesignProblem(space, track, ObjectiveOptions(position_weight=1.0, **QUICK)).evaluate(x)
    half = DesignProblem(space, track, ObjectiveOptions(position_weight=0.5, **QUICK)).evaluate(x)
    # reaching a point at some orientation is easier than at all of them
    assert anyw.workspace_area > area.workspace_area
    assert half.workspace_area == pytest.approx(0.5 * (anyw.workspace_area + area.workspace_area))
    assert anyw.value < area.value


def sample_designs(space, standard, n_random=30, n_near=30, seed=0):
    """Random vectors (mostly band 1) and perturbations of the standard design
    (bands 2 and 3)."""
    rng = np.random.default_rng(seed)
    x0 = space.from_design(standard)
    span = space.upper - space.lower
    near = x0 + rng.normal(0, 1, (n_near, space.dim)) * span * rng.choice([0.002, 0.01, 0.03], (n_near, 1))
    return np.vstack([space.random(rng, n_random), near, x0])


def test_band_ordering_on_real_designs(standard):
    track = task_track(standard, n=30, heavy=0, seed=3)
    space = DesignSpace.for_design(standard)
    pr = DesignProblem(space, track, ObjectiveOptions(**QUICK))
    X = sample_designs(space, standard)
    evs = pr.evaluate(X)
    bands = np.array([e.band for e in evs])
    values = np.array([e.value for e in evs])
    assert set(bands.tolist()) == {1, 2, 3}, bands  # the sample spans all bands
    for better, worse in ((3, 2), (3, 1), (2, 1)):
        assert values[bands == better].max() < values[bands == worse].min()
    # within band 1 the order is the total violation's
    v1 = np.array([e.total_violation for e in evs])[bands == 1]
    assert np.all(np.diff(values[bands == 1][np.argsort(v1)]) >= 0)
    # within band 2, by coverage first
    c2 = np.array([e.coverage for e in evs])[bands == 2]
    order = np.argsort(-c2, kind="stable")
    assert np.all(np.diff(values[bands == 2][order]) >= -1e-15) or len(set(c2)) < len(c2)
    for i in range(len(c2)):
        for j in range(len(c2)):
            if c2[i] > c2[j]:
                assert values[bands == 2][i] < values[bands == 2][j]


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0, 1e6, allow_nan=False, exclude_min=True),  # band 1 total violation
    st.integers(1, 2000), st.data(),
    st.floats(0, 1e6, allow_nan=False),  # band 3 workspace
)
def test_band_values_are_strictly_ordered(violation, K, data, workspace):
    j = data.draw(st.integers(0, K - 1))
    miss = data.draw(st.floats(0, 1))
    f1, f2, f3 = value_violated(violation), value_uncovered(K, j, miss), value_covered(workspace)
    assert f3 < f2 < f1
    assert -1 < f3 <= 0 and 1 <= f2 < 2 and 3 <= f1 <= 4
    assert value_violated(math.inf) == value_violated(math.nan) == 4.0
    # band 2 is lexicographic: one more covered sample beats any miss distance
    if j + 1 < K:
        assert value_uncovered(K, j + 1, 1.0) < value_uncovered(K, j, 0.0)
    # near misses beat far misses; more workspace and less violation are better (monotone)
    assert value_uncovered(K, j, miss / 2) <= f2
    assert value_covered(2 * workspace) <= f3
    assert value_violated(violation / 2) <= f1
    if 1e-6 < violation < 1e2:
        assert value_violated(violation / 2) < f1
    if 1e-6 < workspace < 1e2:
        assert value_covered(2 * workspace) < f3
    if miss > 1e-6:
        assert value_uncovered(K, j, miss / 2) < f2


def test_swarm_and_single_agree(problem, standard):
    X = sample_designs(problem.space, standard, n_random=5, n_near=8, seed=7)
    swarm = problem(X)
    assert swarm.shape == (len(X),)
    single = np.array([problem(x) for x in X])
    assert np.array_equal(swarm, single)
    with pytest.raises(ValueError, match="shape"):
        problem(np.zeros((3, problem.dim + 1)))


def test_non_finite_vector_is_the_worst_value(problem):
    x = problem.space.center()
    x[2] = np.nan
    ev = problem.evaluate(x)
    assert ev.value == 4.0 and ev.band == BAND_VIOLATED


def test_out_of_bounds_is_a_violation(problem, standard):
    x = problem.space.from_design(standard)
    i = problem.space.index("L_tool")
    x[i] = problem.space.upper[i] + 0.01
    ev = problem.evaluate(x)
    assert ev.band == BAND_VIOLATED and ev.violations["bounds"] == pytest.approx(0.01)
    # a θ outside [0, 2π) is not: it is the same angle
    x = problem.space.from_design(standard)
    x[0] += 4 * math.pi
    assert problem(x) == problem(problem.space.from_design(standard))


def _call(problem, x):
    return problem(x)


def test_pickle_round_trip_and_process_pool(standard):
    # the NumPy method keeps the workers from compiling the numba kernels (tens of seconds)
    problem = DesignProblem(DesignSpace.for_design(standard), task_track(standard, n=10),
                            ObjectiveOptions(method="numpy", **dict(QUICK, grid_step=0.006)))
    X = sample_designs(problem.space, standard, n_random=2, n_near=3, seed=11)
    clone = pickle.loads(pickle.dumps(problem))
    assert np.array_equal(clone(X), problem(X))
    # spawn, not fork: numba's OpenMP threading layer aborts a forked child
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        got = list(pool.map(_call, [problem] * len(X), X))
    assert np.array_equal(np.array(got), problem(X))


def test_numpy_and_numba_methods_agree(standard):
    track = task_track(standard, n=12, heavy=1)
    space = DesignSpace.for_design(standard)
    X = sample_designs(space, standard, n_random=2, n_near=4, seed=5)
    opts = dict(QUICK, grid_step=0.006)
    a = DesignProblem(space, track, ObjectiveOptions(method="numpy", **opts)).evaluate(X, full=True)
    b = DesignProblem(space, track, ObjectiveOptions(method="numba", **opts)).evaluate(X, full=True)
    for ea, eb in zip(a, b):
        assert ea.band == eb.band and ea.coverage == eb.coverage
        assert ea.workspace_area == eb.workspace_area
        assert ea.value == pytest.approx(eb.value, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("n, curvature", [(7, "straight"), (8, "double"), (6, "single")])
def test_other_spaces_evaluate(n, curvature, standard):
    space = DesignSpace(n_tendons=n, curvature=curvature)
    pr = DesignProblem(space, task_track(standard, n=10), ObjectiveOptions(**QUICK))
    values = pr(space.random(0, 6))
    assert values.shape == (6,) and np.all((values > -1) & (values <= 4))


def test_options_are_frozen_and_strict():
    with pytest.raises(Exception, match="Extra inputs"):
        ObjectiveOptions(grid=0.002)
    with pytest.raises(ValidationError):
        ObjectiveOptions(position_weight=2)
    o = ObjectiveOptions()
    with pytest.raises(ValidationError, match="frozen"):
        o.grid_step = 0.1


def test_default_esd_problem():
    synth = pytest.importorskip("cyclopt.data.synth")
    data = pytest.importorskip("cyclopt.data")
    if not hasattr(data, "reduce_taskspace") or not hasattr(synth, "default_taskspace"):
        pytest.skip("cyclopt.data.synth.default_taskspace / reduce_taskspace not there yet")
    from cyclopt.study.esd import KNIFE_WEIGHT, default_esd_problem

    left = default_esd_problem("left", "single", method="numba", threads=1)
    right = default_esd_problem("right", "double", method="numba", threads=1)
    assert left.dim == 17 and right.dim == 18
    assert right.options.weights == (KNIFE_WEIGHT,) and left.options.weights == ()
    assert left.space.bowel_diameter == 0.07 and left.space.tension == (1.0, 60.0)
    values = left(left.space.random(0, 4))
    assert values.shape == (4,)
    with pytest.raises(ValueError, match="instrument"):
        default_esd_problem("middle")


def test_origin_option_moves_the_tool_outside_into_coverage(standard):
    # one sample 50 mm off-axis: the tool origin leaves the 35 mm scaffold there
    track = task_track(standard, n=20)
    P = track.positions.copy()
    P[0, 1] += 0.05
    track = Track(track.times, P, track.rotations, track.forces)
    space = DesignSpace.for_design(standard)
    x = space.from_design(standard)
    strict = DesignProblem(space, track, ObjectiveOptions(**QUICK)).evaluate(x)
    assert strict.band == BAND_VIOLATED and 0.01 < strict.violations["origin"] < 0.02
    loose = DesignProblem(space, track, ObjectiveOptions(origin="coverage", **QUICK)).evaluate(x)
    assert loose.band == BAND_UNCOVERED and loose.coverage == pytest.approx(19 / 20)


@pytest.mark.parametrize("method", ["numba", "numpy"])
def test_coverage_matches_the_workspace_module(method, standard):
    from cyclopt.workspace import task_coverage

    weight = cyclopt.PointLoad(force=(0.0, 0.0, -0.5), at=0.05)
    track = task_track(standard, n=30, heavy=2, seed=9)
    P = track.positions.copy()
    P[:5, 1] += 0.03  # some samples with the tool leaving the scaffold
    track = Track(track.times, P, track.rotations, track.forces)
    for seed in range(4):
        d = standard if seed == 0 else cyclopt.random_design(seed)
        space = DesignSpace.for_design(d)
        pr = DesignProblem(space, track, ObjectiveOptions(weights=(weight,), method=method, **QUICK))
        cov, min_margin, _, n_cov = pr.coverage(d)
        ref = task_coverage(d, track, weights=[weight], method=method, check_frame=False)
        assert n_cov == ref.n_feasible and cov == pytest.approx(ref.percent / 100)
        assert min_margin == pytest.approx(ref.min_margin, rel=1e-9, abs=1e-12) or (
            min_margin == ref.min_margin == -np.inf)


def test_one_rule_for_which_loads_apply():
    """ObjectiveOptions.coverage_loads / workspace_weights: the rule every coverage and workspace
    test takes (the objective, the miss causes, the verification, the figures, the view)."""
    rng = np.random.default_rng(4)
    n = 5
    tr = Track(np.arange(n) * 0.01, rng.normal(0, 0.01, (n, 3)), np.tile(np.eye(3), (n, 1, 1)),
               rng.normal(0, 1, (n, 3)), rng.normal(0, 0.01, (n, 3)))
    w = (cyclopt.PointLoad(force=(0.0, 0.0, -0.1), at=0.03),)
    F, T, weights = ObjectiveOptions(coverage_load="measured", weights=w).coverage_loads(tr)
    assert np.array_equal(F, tr.forces) and np.array_equal(T, tr.torques) and weights == list(w)
    F, T, weights = ObjectiveOptions(coverage_load="weight", weights=w).coverage_loads(tr)
    assert not F.any() and not T.any() and F.shape == (n, 3) and weights == list(w)
    F, T, weights = ObjectiveOptions(coverage_load="zero", weights=w).coverage_loads(tr)
    assert not F.any() and not T.any() and weights is None  # zero means no weight either
    assert ObjectiveOptions(coverage_load="measured").coverage_loads(tr)[2] is None  # no point loads: None
    assert ObjectiveOptions(workspace_load="zero", weights=w).workspace_weights() is None
    assert ObjectiveOptions(workspace_load="peak", weights=w).workspace_weights() == list(w)
