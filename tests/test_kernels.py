"""The numba kernel, the NumPy reference and the per-pose LP agree."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import jittered_design, sample_poses

import cyclopt
from cyclopt import tension as T_
from cyclopt.kernels import numba_kernel as nk
from cyclopt.rotations import rot_x
from cyclopt.statics import equilibrium_system

CONFIGS = [(6, False), (6, True), (7, False), (7, True), (8, False), (8, True)]
TOL = 1e-7  # N


def _cases(seed, per_design, designs_per_config, per_design_redundant=None):
    rng = np.random.default_rng(seed)
    for n, curved in CONFIGS:
        for _ in range(designs_per_config):
            d = jittered_design(rng, n, curved)
            k = per_design if n == 6 or per_design_redundant is None else per_design_redundant
            yield (n, curved), d, sample_poses(rng, d, k)


def test_numba_agrees_with_numpy_on_100k_poses():
    total = feas = near = 0
    # n = 6: 2 configs × 4 designs × 12,500; n = 7, 8: 4 configs × 4 designs × 1,500 → 124,000 poses
    for (n, curved), d, (P, R, F, Tq) in _cases(1, 12_500, 4, 1_500):
        mn = cyclopt.tension_margin(d, P, R, F, Tq, method="numba")
        mr = cyclopt.tension_margin(d, P, R, F, Tq, method="numpy")
        fn = cyclopt.feasible(d, P, R, F, Tq, method="numba")
        fr = cyclopt.feasible(d, P, R, F, Tq, method="numpy")
        assert np.array_equal(np.isneginf(mn), np.isneginf(mr)), (n, curved)
        fin = np.isfinite(mr)
        np.testing.assert_allclose(mn[fin], mr[fin], rtol=0, atol=TOL, err_msg=f"n={n} curved={curved}")
        clear = np.abs(mr) >= TOL
        assert np.array_equal(fn[clear], fr[clear]) and np.array_equal(fn[clear], mr[clear] >= 0)
        near += int(np.sum(~clear & fin))
        total += len(P)
        feas += int(fr.sum())
    assert total >= 100_000
    assert 0.2 <= feas / total <= 0.8, feas / total
    assert near <= total * 1e-4  # poses too close to the edge to call (counted, excluded above)


def test_numba_agrees_with_per_pose_lp():
    # 6 configs × 2 designs × 250 = 3,000 poses (the LP takes ~1 ms each)
    n_feas = 0
    for (n, curved), d, (P, R, F, Tq) in _cases(2, 250, 2):
        mn = cyclopt.tension_margin(d, P, R, F, Tq, method="numba")
        ml = cyclopt.tension_margin(d, P, R, F, Tq, method="lp")
        assert np.array_equal(np.isneginf(mn), np.isneginf(ml))
        fin = np.isfinite(ml)
        np.testing.assert_allclose(mn[fin], ml[fin], rtol=0, atol=1e-6, err_msg=f"n={n} curved={curved}")
        n_feas += int(np.sum(ml >= 0))
    assert n_feas > 300


def test_single_pose_interface_matches_batch():
    rng = np.random.default_rng(3)
    for n, curved in CONFIGS:
        d = jittered_design(rng, n, curved)
        P, R, F, Tq = sample_poses(rng, d, 200)
        args = nk.design_arrays(d)
        z = np.zeros(3)
        batch = cyclopt.tension_margin(d, P, R, F, Tq)
        single = np.array([nk.pose_margin(*args, P[k], R[k], F[k], Tq[k], z, z, True) for k in range(len(P))])
        assert np.array_equal(np.isneginf(single), np.isneginf(batch))
        fin = np.isfinite(batch)
        np.testing.assert_allclose(single[fin], batch[fin], atol=1e-9)  # scalar vs SIMD path: round-off only
        flags = np.array([nk.pose_margin(*args, P[k], R[k], F[k], Tq[k], z, z, False) for k in range(len(P))])
        assert np.array_equal(flags >= 0, batch >= 0)


def test_near_singular_poses_take_the_exact_path():
    # attachments nearly coincide: A is close to rank 3, the fast path must hand over
    rng = np.random.default_rng(4)
    base = cyclopt.standard_design().to_dict()
    for i, t in enumerate(base["tendons"]):
        t["attach"] = 0.05 + 1e-6 * i
    d = cyclopt.Design.from_dict(base)
    P, R, F, Tq = sample_poses(rng, d, 2000)
    F *= 1e-6
    Tq *= 0
    mn = cyclopt.tension_margin(d, P, R, F, Tq)
    mr = cyclopt.tension_margin(d, P, R, F, Tq, method="numpy")
    assert np.array_equal(np.isneginf(mn), np.isneginf(mr))
    fin = np.isfinite(mr)
    np.testing.assert_allclose(mn[fin], mr[fin], atol=1e-6)


def test_tensions_satisfy_equilibrium_and_limits():
    rng = np.random.default_rng(5)
    for n, curved in CONFIGS:
        d = jittered_design(rng, n, curved)
        P, R, F, Tq = sample_poses(rng, d, 60 if n > 6 else 400)
        A, w = equilibrium_system(d, P, R, F, Tq)
        A, w = T_.scale_system(A, w, d.tool.length)
        feas = cyclopt.feasible(d, P, R, F, Tq)
        sums = {}
        for obj in T_.OBJECTIVES:
            t = cyclopt.tensions(d, P, R, F, Tq, objective=obj)
            ok = np.all(np.isfinite(t), axis=1)
            if obj == "minnorm":
                assert not np.any(ok & ~feas)
            else:
                assert np.array_equal(ok, feas), obj
            res = np.einsum("nij,nj->ni", A[ok], t[ok]) + w[ok]
            scale = np.linalg.norm(A[ok], axis=(1, 2)) * np.linalg.norm(t[ok], axis=1) + np.linalg.norm(w[ok], axis=1)
            assert np.all(np.linalg.norm(res, axis=1) <= 1e-9 * scale), obj
            assert np.all(t[ok] >= d.tension.min) and np.all(t[ok] <= d.tension.max)
            sums[obj] = np.where(feas, np.nansum(t, axis=1), np.nan)
        f = feas
        assert np.all(sums["l1"][f] <= sums["l2"][f] + 1e-6) and np.all(sums["l2"][f] <= sums["max"][f] + 1e-6)


def test_invariant_to_e1_e2_choice():
    # reference math: rotating (e1, e2) about d rotates the two moment rows of A and w
    rng = np.random.default_rng(6)
    d = jittered_design(rng, 6, False)
    P, R, F, Tq = sample_poses(rng, d, 3000)
    A, w = T_.scale_system(*equilibrium_system(d, P, R, F, Tq), d.tool.length)
    m0 = T_.margin_single_redundancy(A, w, 1.0, 60.0)
    for phi in (0.3, 1.7, -2.5):
        G = np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])
        A2, w2 = A.copy(), w.copy()
        A2[:, 3:] = np.einsum("ij,njk->nik", G, A[:, 3:])
        w2[:, 3:] = w[:, 3:] @ G.T
        m1 = T_.margin_single_redundancy(A2, w2, 1.0, 60.0)
        np.testing.assert_allclose(m1[np.isfinite(m0)], m0[np.isfinite(m0)], atol=1e-9)
        assert np.array_equal(T_.feasible_single_redundancy(A2, w2, 1.0, 60.0), m0 >= 0)
    # kernel: for a straight tool, rolling the tip about d only turns e1, e2
    for n in (6, 7):
        d = jittered_design(rng, n, False)
        P, R, F, Tq = sample_poses(rng, d, 2000)
        m0 = cyclopt.tension_margin(d, P, R, F, Tq)
        m1 = cyclopt.tension_margin(d, P, R @ rot_x(0.9), F, Tq)
        np.testing.assert_allclose(m1[np.isfinite(m0)], m0[np.isfinite(m0)], atol=1e-9)
        assert np.array_equal(np.isneginf(m0), np.isneginf(m1))


@pytest.mark.parametrize("n,curved", CONFIGS)
def test_invariant_to_tendon_order(n, curved):
    rng = np.random.default_rng(7 + n)
    d = jittered_design(rng, n, curved)
    perm = rng.permutation(n)
    data = d.to_dict()
    data["tendons"] = [data["tendons"][i] for i in perm]
    d2 = cyclopt.Design.from_dict(data)
    P, R, F, Tq = sample_poses(rng, d, 3000)
    for method in ("numba", "numpy"):
        m1 = cyclopt.tension_margin(d, P, R, F, Tq, method=method)
        m2 = cyclopt.tension_margin(d2, P, R, F, Tq, method=method)
        fin = np.isfinite(m1)
        assert np.array_equal(fin, np.isfinite(m2))
        np.testing.assert_allclose(m2[fin], m1[fin], atol=1e-9)


def test_standard_home_pose_and_zero_length_tendon():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    z = np.zeros((1, 3))
    for method in ("numba", "numpy", "lp"):
        assert cyclopt.feasible(d, p[None], R[None], z, method=method)[0], method
    # minnorm's t = −A⁺w is 0 under zero load: below t_min, so it rejects the home pose
    assert not cyclopt.feasible(d, p[None], R[None], z, method="minnorm")[0]
    for obj in ("l1", "max", "l2"):
        t = cyclopt.tensions(d, p[None], R[None], z, objective=obj)[0]
        assert np.all((t >= 1.0) & (t <= 60.0)), obj
    # put tendon 0's attachment on its feeding point: zero length
    b0 = d.feeding_points[0]
    o = b0 - d.attach[0] * np.array([1.0, 0, 0])
    tip, Rt = cyclopt.tip_pose_from_tool_pose(d.tool, o[None], np.eye(3)[None])
    assert cyclopt.tendon_lengths(d, tip, Rt)[0, 0] < 1e-12
    for method in ("numba", "numpy", "lp", "minnorm"):
        assert not cyclopt.feasible(d, tip, Rt, z, method=method)[0], method
    assert cyclopt.tension_margin(d, tip, Rt, z)[0] == -np.inf


def test_minnorm_never_accepts_what_exact_rejects():
    rng = np.random.default_rng(8)
    for n, curved in CONFIGS[:4]:
        d = jittered_design(rng, n, curved)
        P, R, F, Tq = sample_poses(rng, d, 1500)
        exact = cyclopt.feasible(d, P, R, F, Tq)
        mn = cyclopt.feasible(d, P, R, F, Tq, method="minnorm")
        assert not np.any(mn & ~exact)
        # loads whose min-norm tensions are the projection of 30 N onto range(Aᵀ): often inside
        A, _ = T_.scale_system(*equilibrium_system(d, P, R, F, Tq), d.tool.length)
        ok = T_.rank_ok(A)
        t_mn = np.einsum("nij,nj->ni", np.linalg.pinv(A[ok]), np.einsum("nij,j->ni", A[ok], np.full(n, 30.0)))
        w = -np.einsum("nij,nj->ni", A[ok], t_mn)
        acc = np.all(np.isfinite(T_.distribute(A[ok], w, 1.0, 60.0, "minnorm")), axis=1)
        assert acc.sum() > 100
        assert np.all(T_.margin_dual_enumeration(A[ok][acc], w[acc], 1.0, 60.0) >= -1e-9)


def test_degenerate_and_nan_poses_are_infeasible_without_warnings():
    rng = np.random.default_rng(9)
    base = cyclopt.standard_design().to_dict()
    for t in base["tendons"]:
        t["attach"] = 0.05  # one attachment point: rank(A) = 3 at every pose
    singular = cyclopt.Design.from_dict(base)
    d = cyclopt.standard_design()
    P, R, F, Tq = sample_poses(rng, d, 50)
    P[0, 1] = np.nan
    R[1, 0, 0] = np.inf
    F[2, 2] = np.nan
    Tq[3, 0] = -np.inf
    P[4] = [0.05, 0.2, 0.0]  # far outside the scaffold
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for method in ("numba", "numpy", "lp", "minnorm"):
            f = cyclopt.feasible(d, P, R, F, Tq, method=method)
            assert not np.any(f[:5]), method
            assert not np.any(cyclopt.feasible(singular, P, R, F, Tq, method=method)), method
        for method in ("numba", "numpy", "lp"):
            m = cyclopt.tension_margin(singular, P, R, F, Tq, method=method)
            assert np.all(m == -np.inf), method
            assert np.all(cyclopt.tension_margin(d, P, R, F, Tq, method=method)[:5] == -np.inf)
        t = cyclopt.tensions(d, P[:5], R[:5], F[:5], Tq[:5])
        assert np.all(np.isnan(t))


def test_same_results_for_any_thread_count():
    rng = np.random.default_rng(10)
    for n in (6, 7):
        d = jittered_design(rng, n, True)
        P, R, F, Tq = sample_poses(rng, d, 20_000 if n == 6 else 3000)
        m1 = cyclopt.tension_margin(d, P, R, F, Tq, threads=1)
        m2 = cyclopt.tension_margin(d, P, R, F, Tq)
        np.testing.assert_array_equal(m1, m2)
        import numba

        assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS  # restored


def test_weights_as_point_loads():
    # a point load at the tip of a straight tool is the same as a tip force
    rng = np.random.default_rng(11)
    d = jittered_design(rng, 6, False)
    P, R, F, Tq = sample_poses(rng, d, 2000)
    f = np.array([0.1, -0.2, -0.3])
    w = cyclopt.PointLoad(force=tuple(f), at=d.tool.length)
    for method in ("numba", "numpy"):
        a = cyclopt.tension_margin(d, P, R, np.zeros(3), Tq, weights=w, method=method)
        b = cyclopt.tension_margin(d, P, R, f, Tq, method=method)
        fin = np.isfinite(b)
        np.testing.assert_allclose(a[fin], b[fin], atol=1e-9)


def test_bad_threads_argument():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    with pytest.raises(ValueError, match="threads"):
        cyclopt.feasible(d, p[None], R[None], np.zeros(3), threads=0)


@pytest.mark.parametrize("curved", [False, True])
def test_one_thread_runs_the_serial_loop_with_the_parallel_wrappers_numbers(curved):
    # threads=1 calls margins_serial directly (no parallel wrapper to compile); the numbers must be
    # the wrapper's, bit for bit, margins and feasibility alike, also for read-only inputs.
    rng = np.random.default_rng(7)
    d = cyclopt.random_design(rng, curved=curved)
    P, R, F, T = sample_poses(8, d, 1000, spread=1.5)
    for a in (P, R, F, T):
        a.setflags(write=False)
    wf, wm = np.zeros(3), np.zeros(3)
    for want in (True, False):
        one = nk.evaluate(d, P, R, F, T, wf, wm, want_margin=want, threads=1)
        par = nk.evaluate(d, P, R, F, T, wf, wm, want_margin=want, threads=None)
        assert np.array_equal(one, par)
    assert 0 < np.count_nonzero(nk.evaluate(d, P, R, F, T, wf, wm, threads=1)) < len(P)
