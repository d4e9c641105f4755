"""The objective's fast path gives exactly the reference path's numbers (issue 17).

Every case of the quick study, built as ``run_case`` builds it (plus the
baseline's straight-tool volume problem and option variants), on random design
vectors in the box and around the fitted standard configuration, so that all
three bands occur: value, band and every diagnostic must be equal to the bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cyclopt.problem import DesignProblem
from cyclopt.problem._numba_constraints import pairwise_sum
from cyclopt.study import build as cs
from cyclopt.study.config import load_preset

FIELDS = ("value", "band", "total_violation", "coverage", "min_margin", "miss", "workspace", "workspace_area",
          "workspace_volume")


def _same(a, b) -> bool:
    return all(getattr(a, k) == getattr(b, k) for k in FIELDS) and a.violations == b.violations


@pytest.fixture(scope="module")
def study():
    from cyclopt.data.synth import default_taskspace

    cfg = load_preset("quick")
    # The generator before issue 22: its standard designs cover some samples, so band 3 (the workspace)
    # occurs; on the new default's 12 s the standards cover none (measured: bands 1 and 2 only, all equal).
    ts = default_taskspace(cfg.task.seed, preset="esd-legacy", duration=12.0)
    red = cs.reduce_for_optimisation(ts, 60)
    return cfg, ts, red


def _case_problems(cfg, ts, red):
    for inst, icfg in cfg.instruments.items():
        for case in cfg.cases:
            space = cs.design_space(cfg, case)
            problem = DesignProblem(space, red[inst], cs.objective_options(cfg, icfg))
            fit = cs.fit_standard_for(cs.standard_fit_plan(cfg, icfg), red[inst], case.scaffold_radius_si, measure="area")
            yield f"{inst}/{case.name}", problem, cs.vector_of(fit.design, space)


def _vectors(problem, x_std, rng, n_random=40, n_near=60):
    X = [problem.space.random(rng, n_random)]
    if x_std is not None:
        span = problem.space.upper - problem.space.lower
        for scale in (0.002, 0.01, 0.05):
            X.append(x_std + rng.normal(0.0, scale, (n_near // 3, problem.dim)) * span)
        X.append(x_std[None])
    return np.vstack(X)


def _check(problem, X, full=False):
    bands = []
    for x in X:
        fast = problem.evaluate(x, full=full)
        ref = problem.evaluate(x, full=full, reference=True)
        assert _same(fast, ref), (x.tolist(), fast, ref)
        bands.append(fast.band)
    return bands


def test_fast_path_equals_reference_on_every_case(study):
    cfg, ts, red = study
    rng = np.random.default_rng(17)
    bands = []
    for _, problem, x_std in _case_problems(cfg, ts, red):
        bands += _check(problem, _vectors(problem, x_std, rng, 20, 30))
        # and on the samples the standard covers, so that band 3 (the workspace) occurs
        tr = problem.track
        design = problem.space.to_design(x_std)
        from cyclopt.feasibility import tension_margin

        F = tr.forces if problem.options.coverage_load == "measured" else np.zeros_like(tr.forces)
        T = tr.torques if problem.options.coverage_load == "measured" else np.zeros_like(tr.torques)
        m = tension_margin(design, tr.positions, tr.rotations, F, T, weights=list(problem.options.weights) or None)
        if np.count_nonzero(m >= 0) >= 3:
            covered = DesignProblem(problem.space, tr.subset(np.flatnonzero(m >= 0)), problem.options)
            bands += _check(covered, _vectors(covered, x_std, rng, 4, 12))
    # the test must exercise every band
    assert set(bands) == {1, 2, 3}, np.bincount(bands)


def test_fast_path_equals_reference_for_option_variants(study):
    cfg, ts, red = study
    rng = np.random.default_rng(3)
    _, problem, x_std = next(_case_problems(cfg, ts, red))
    X = _vectors(problem, x_std, rng, 20, 30)
    for update in ({"origin": "constraint"}, {"position_weight": 0.5}, {"measure": "volume"},
                   {"coverage_load": "zero", "workspace_load": "peak"}):
        variant = DesignProblem(problem.space, problem.track, problem.options.model_copy(update=update))
        _check(variant, X, full=True)


def test_fast_path_equals_reference_for_the_baseline(study):
    cfg, _, red = study
    from cyclopt.study.config import InstrumentConfig

    space = cs.design_space(cfg, curvature="straight", bowel_diameter=0.07, fixed={"L_tool": 0.10})
    options = cs.objective_options(cfg, InstrumentConfig(loads="zero"), measure="volume")
    track = red["left"]
    track = type(track)(track.times, track.positions - np.array([0.0, *track.positions[:, 1:].mean(axis=0)]),
                        track.rotations, track.forces, track.torques)
    problem = DesignProblem(space, track, options.model_copy(update={"position_weight": 0.0}))
    fit = cs.fit_standard_for(cs.standard_fit_plan(cfg, InstrumentConfig(loads="zero")), track, 0.035, measure="volume")
    bands = _check(problem, _vectors(problem, cs.vector_of(fit.design, space), np.random.default_rng(5)))
    assert 1 in bands and len(set(bands)) >= 2, np.bincount(bands)


def test_fast_path_on_more_tendons():
    """n = 7 and 8: the sums have 7 / 8 terms (NumPy's pairwise order matters at 8)."""
    from cyclopt.data.taskspace import Track
    from cyclopt.problem import DesignSpace, ObjectiveOptions
    from cyclopt.rotations import random_rotations

    rng = np.random.default_rng(8)
    K = 30
    P = np.column_stack([rng.uniform(0.11, 0.14, K), rng.uniform(-0.01, 0.01, K), rng.uniform(-0.01, 0.01, K)])
    R = random_rotations(rng, K)
    track = Track(np.arange(K) * 0.01, P, R, rng.normal(0, 0.3, (K, 3)))
    for n in (7, 8):
        space = DesignSpace(n_tendons=n, curvature="double")
        problem = DesignProblem(space, track, ObjectiveOptions(grid_step=0.006, origin="constraint"))
        _check(problem, space.random(rng, 60))


@pytest.mark.parametrize("n", list(range(129)))
def test_pairwise_sum_is_numpys(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        a = rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8, n)
        a[rng.random(n) < 0.3] = 0.0
        assert pairwise_sum(a, 0, n) == np.sum(a)
    b = np.concatenate([[math.pi], a])
    assert pairwise_sum(b, 1, n) == np.sum(a)
