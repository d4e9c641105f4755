"""The closest-to-feasible tensions (issue 17): the analytic n = 6 solution of
the margin LP and the HiGHS reference give the same margins (to 1e-7 N), the
same tensions (1e-6 N) and exactly the same binding limits — on random
designs and poses (near and far from feasible), on synthetic systems, on
degenerate ones, and as miss-cause counts on the synthetic ESD task."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import jittered_design, sample_poses
from hypothesis import given
from hypothesis import strategies as st

import cyclopt
from cyclopt.design import DesignError, random_design
from cyclopt.diagnose import DUAL_ATOL, closest_tensions, closest_tensions_system, miss_causes
from cyclopt.statics import equilibrium_system
from cyclopt.tension import margin_single_redundancy, scale_system

MARGIN_ATOL = 1e-7  # N; HiGHS's primal/dual feasibility tolerance is 1e-7 on O(1…100) data
TENSION_ATOL = 1e-6


def _agree(a, b, *, margin_atol=MARGIN_ATOL, tension_atol=TENSION_ATOL):
    (ma, ta, la, ha), (mb, tb, lb, hb) = a, b
    np.testing.assert_array_equal(np.isfinite(ma), np.isfinite(mb))
    fin = np.isfinite(ma)
    np.testing.assert_allclose(ma[fin], mb[fin], rtol=0, atol=margin_atol)
    np.testing.assert_allclose(ta[fin], tb[fin], rtol=0, atol=tension_atol)
    np.testing.assert_array_equal(la, lb)
    np.testing.assert_array_equal(ha, hb)


def _both(design, P, R, F, T):
    return (closest_tensions(design, P, R, F, T, method="analytic"),
            closest_tensions(design, P, R, F, T, method="lp"))


@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.5, 1.0, 3.0]), curved=st.booleans())
def test_analytic_matches_lp_on_random_designs_and_poses(seed, spread, curved):
    rng = np.random.default_rng(seed)
    d = jittered_design(rng, 6, curved) if seed % 2 else random_design(rng, 6, curved)
    P, R, F, T = sample_poses(rng, d, 40, spread=spread)
    F = F * rng.choice([1.0, 20.0, 200.0], size=(40, 1))  # some loads far beyond what the limits allow
    a, b = _both(d, P, R, F, T)
    _agree(a, b)
    assert np.any(a[0][np.isfinite(a[0])] < 0)


def test_analytic_matches_lp_on_random_systems_far_from_feasible():
    rng = np.random.default_rng(3)
    N = 400
    A = rng.normal(size=(N, 5, 6))
    w = rng.normal(size=(N, 5)) * rng.choice([0.1, 10.0, 1e3, 1e5], size=(N, 1))
    a = closest_tensions_system(A, w, 1.0, 60.0, method="analytic")
    b = closest_tensions_system(A, w, 1.0, 60.0, method="lp")
    # margins far below zero: compare relative to the load's size
    scale = np.maximum(1.0, np.abs(a[0]))[:, None]
    _agree((a[0] / scale[:, 0], a[1] / scale, a[2], a[3]), (b[0] / scale[:, 0], b[1] / scale, b[2], b[3]))
    assert np.mean(a[0] < -1e3) > 0.2
    # the margin is the kernel's exact one (margin_single_redundancy)
    np.testing.assert_allclose(a[0], margin_single_redundancy(A, w, 1.0, 60.0), rtol=1e-12, atol=1e-9)
    # a generic optimum binds exactly two limits
    assert np.all(a[2].sum(1) + a[3].sum(1) == 2)


def test_singular_and_non_finite_systems():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    A, w = equilibrium_system(d, p[None], R[None], np.zeros(3))
    A, w = scale_system(A, w, d.tool.length)
    A = np.concatenate([A, A, A])
    w = np.concatenate([w, w, w])
    A[1, :, 5] = A[1, :, 4]  # three equal columns: rank 4
    A[1, :, 3] = A[1, :, 4]
    w[2, 0] = np.nan
    a = closest_tensions_system(A, w, 1.0, 60.0, method="analytic")
    b = closest_tensions_system(A, w, 1.0, 60.0, method="lp")
    _agree(a, b)
    assert np.isfinite(a[0][0]) and np.all(a[0][1:] == -np.inf) and np.all(np.isnan(a[1][1:]))


def _system_with_null_vector(rng, h):
    """A random full-rank A (5, 6) whose null space is spanned by h."""
    h = np.asarray(h, float) / np.linalg.norm(h)
    M = rng.normal(size=(5, 6))
    return M - np.outer(M @ h, h)


def test_degenerate_flat_tendon_plateau():
    """h_6 = 0: tendon 6's tension is fixed; where it lies out of its limits the
    margin is a plateau and only tendon 6's limit binds (multiplier 1)."""
    rng = np.random.default_rng(7)
    h = np.array([1.0, -1.0, 1.0, -1.0, 0.5, 0.0])
    A = np.stack([_system_with_null_vector(rng, h) for _ in range(6)])
    t_fix = np.array([70.0, -5.0, 45.0, 90.0, 0.0, 30.0])  # tendon 6's tension, any λ
    t0 = np.column_stack([np.full((6, 5), 30.0), t_fix])
    t0[5, :5] = [-2.0, 10.0, 20.0, 25.0, 15.0]  # the others: at best tendons 1, 2 at t_min + 3 N
    w = -np.einsum("nij,nj->ni", A, t0)
    m, t, lo, hi = closest_tensions_system(A, w, 1.0, 60.0, method="analytic")
    np.testing.assert_allclose(t[:, 5], t_fix, atol=1e-9)
    np.testing.assert_allclose(m[:5], [-10.0, -6.0, 15.0, -30.0, -1.0], atol=1e-9)
    assert lo[1, 5] and lo[4, 5] and hi[0, 5] and hi[2, 5] and hi[3, 5]
    assert np.all(lo[:5].sum(1) + hi[:5].sum(1) == 1)
    # tendon 6 at 30 N is no bound: the other tendons decide, as with no flat tendon
    np.testing.assert_allclose(m[5], 3.0, atol=1e-9)
    assert lo[5, 0] and lo[5, 1] and lo[5].sum() == 2 and not hi[5].any()
    # the LP names the same limits and the same margin (its t on the plateau may differ)
    ml, tl, lol, hil = closest_tensions_system(A, w, 1.0, 60.0, method="lp")
    np.testing.assert_allclose(m, ml, atol=MARGIN_ATOL)
    np.testing.assert_array_equal(lo, lol)
    np.testing.assert_array_equal(hi, hil)


def test_degenerate_three_lines_and_cap_rules():
    """Three lines through the optimum: one dual vertex (two limits) is named,
    as HiGHS names one; the cap (all tensions mid-range): nothing is named."""
    rng = np.random.default_rng(11)
    h = np.array([1.0, 1.0, -1.0, 0.3, -0.3, 0.2])
    A = _system_with_null_vector(rng, h)[None]
    hn = h / np.linalg.norm(h)
    # t at λ = 0: tendons 1 and 2 both 5 N below t_min and tendon 3 5 N below too (rising 1, 2, falling 3)
    t0 = np.array([-4.0, -4.0, -4.0, 30.0, 30.0, 30.0]) - 0.0 * hn
    w = -A[0] @ t0
    m, t, lo, hi = closest_tensions_system(A, w[None], 1.0, 60.0, method="analytic")
    np.testing.assert_allclose(m, -5.0, atol=1e-9)
    assert lo[0, 2] and lo[0].sum() == 2 and not hi.any()
    ml, _, lol, hil = closest_tensions_system(A, w[None], 1.0, 60.0, method="lp")
    np.testing.assert_allclose(ml, -5.0, atol=MARGIN_ATOL)
    assert lol[0, 2] and lol[0].sum() + hil[0].sum() == 2  # one of the two vertices
    # the cap: t = 30.5 N everywhere is on the line
    w_mid = -A[0] @ np.full(6, 30.5)
    m, t, lo, hi = closest_tensions_system(A, w_mid[None], 1.0, 60.0, method="analytic")
    np.testing.assert_allclose(m, 29.5, atol=1e-9)
    assert not lo.any() and not hi.any()


def test_a_tiny_slope_names_one_limit_as_the_lp_does():
    """A pair whose one slope is ~1e-10 of the other: that line's multiplier is below DUAL_ATOL."""
    rng = np.random.default_rng(5)
    h = np.array([1.0, -1.0, 1.0, -1.0, 1.0, 3e-10])
    A = _system_with_null_vector(rng, h)[None]
    t0 = np.array([30.0, 30.0, 30.0, 30.0, 30.0, -20.0])
    w = -A[0] @ t0
    m, t, lo, hi = closest_tensions_system(A, w[None], 1.0, 60.0, method="analytic")
    assert lo[0, 5] and lo[0].sum() + hi[0].sum() == 1 and DUAL_ATOL > 1e-10
    ml, tl, lol, hil = closest_tensions_system(A, w[None], 1.0, 60.0, method="lp")
    np.testing.assert_allclose(m, ml, atol=MARGIN_ATOL)
    np.testing.assert_array_equal(lo, lol)
    np.testing.assert_array_equal(hi, hil)
    # a near-plateau: the optimal t is not unique to round-off, but both are optimal
    for tt in (t, tl):
        np.testing.assert_allclose(A[0] @ tt[0], -w, atol=1e-8)
        assert np.all(tt >= 1.0 + m[0] - 1e-6) and np.all(tt <= 60.0 - m[0] + 1e-6)


def test_method_rules():
    rng = np.random.default_rng(2)
    d7 = jittered_design(rng, 7)
    P, R, F, T = sample_poses(rng, d7, 5)
    with pytest.raises(ValueError, match="n = 6"):
        closest_tensions(d7, P, R, F, T, method="analytic")
    with pytest.raises(ValueError, match="method must be one of"):
        closest_tensions(d7, P, R, F, T, method="highs")
    auto = closest_tensions(d7, P, R, F, T)  # auto → lp for n = 7
    lp = closest_tensions(d7, P, R, F, T, method="lp")
    for x, y in zip(auto, lp):
        np.testing.assert_array_equal(x, y)


@pytest.fixture(scope="module")
def esd():
    from cyclopt.data.synth import default_taskspace

    # The generator before issue 22: its axial tools give the standard design tension-limited misses to
    # compare; on the new default (triangulating tools) the misses are geometric (origin outside).
    ts = default_taskspace(0, preset="esd-legacy", duration=12.0)
    return {k: ts[k].subset(np.arange(0, len(ts[k]), 3)) for k in ts.instruments}


def test_miss_cause_counts_are_the_same_under_both_methods_on_the_esd_task(esd):
    from cyclopt.study.build import build_problem
    from cyclopt.study.config import load_preset

    cfg = load_preset("full")
    rng = np.random.default_rng(0)
    n_tense = 0
    for inst in ("left", "right"):
        for case in cfg.cases:
            problem = build_problem(cfg, inst, case, esd[inst], position_weight=0.0)
            designs = [cyclopt.standard_design(scaffold_radius=case.scaffold_radius_si), jittered_design(rng, 6)]
            while len(designs) < 3:
                try:
                    designs.append(problem.space.to_design(problem.space.random(rng)))
                except DesignError:
                    continue
            n_tense += _same_causes(designs, problem)
    assert n_tense > 200


def _same_causes(designs, problem):
    n_tense = 0
    for d in designs:
        a = miss_causes(d, problem.track, problem.options, binding=False)
        b = miss_causes(d, problem.track, problem.options, binding=False, closest_method="lp")
        assert a.counts == b.counts, (a.counts, b.counts)
        np.testing.assert_array_equal(a.codes, b.codes)
        np.testing.assert_array_equal(a.at_min, b.at_min)
        np.testing.assert_array_equal(a.at_max, b.at_max)
        k = a.codes >= 5
        n_tense += int(k.sum())
        np.testing.assert_allclose(a.tensions[k], b.tensions[k], atol=TENSION_ATOL)
    return n_tense
