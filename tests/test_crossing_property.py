"""The crossing check, proven (issue 11): ``tendon_distances`` and the crossing
constraint (NumPy and numba) against an independent brute force on random
designs and poses, with near-parallel, touching and shared-attachment pairs.

The brute force builds every tendon from the kinematics module (not the
constraints module's own origin code), trims a shared pair's first ``near``
itself, and measures the distance two ways:

- ``dense``: K points along both segments, the smallest of the K² distances;
  it lies in ``[d, d + (h_1 + h_2)/2]`` for the true distance d (h = the point
  spacing: each true closest point is within h/2 of a sampled one);
- ``fine``: many points along the first segment, each with its exact distance
  to the second (the clamped projection); it lies in ``[d, d + h_1/2]``.

Derandomised and bounded (the ``ci`` profile of conftest.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cyclopt
from cyclopt.design import Design
from cyclopt.kinematics import attachment_points, home_pose, tool_pose_from_tip_pose
from cyclopt.problem import check_constraints, segment_distances, tendon_distances
from cyclopt.rotations import matrix_from_yaw_pitch_roll

MM = 1e-3


# ------------------------------------------------------------- the brute force
def _point_segment(x, q0, q1):
    """Exact distances of points ``x (K, 3)`` to segment q0→q1 (clamped projection)."""
    v = q1 - q0
    L2 = float(v @ v)
    t = np.zeros(len(x)) if L2 == 0.0 else np.clip((x - q0) @ v / L2, 0.0, 1.0)
    return np.linalg.norm(x - (q0 + t[:, None] * v), axis=1)


def brute_pair(s0, s1, q0, q1, *, k_dense=201, k_fine=2001):
    """(lower, upper) bounds on the true distance between segments s0→s1 and q0→q1."""
    s = np.linspace(0.0, 1.0, k_dense)
    A = s0 + s[:, None] * (s1 - s0)
    B = q0 + s[:, None] * (q1 - q0)
    dense = float(np.sqrt(((A[:, None] - B[None]) ** 2).sum(-1)).min())
    h1 = np.linalg.norm(s1 - s0) / (k_dense - 1)
    h2 = np.linalg.norm(q1 - q0) / (k_dense - 1)
    f = np.linspace(0.0, 1.0, k_fine)
    fine = float(_point_segment(s0 + f[:, None] * (s1 - s0), q0, q1).min())
    hf = np.linalg.norm(s1 - s0) / (k_fine - 1)
    lo = max(dense - 0.5 * (h1 + h2), fine - 0.5 * hf)
    hi = min(dense, fine)
    return lo, hi


def brute_distances(design: Design, P, R, clearance, near):
    """Per pose and pair (triu order): bounds (lo, hi) on the distance; inf where not checked."""
    o, R_T = tool_pose_from_tip_pose(design.tool, P, R)
    a = attachment_points(design, o, R_T)  # (N, n, 3)
    b = design.feeding_points
    p = design.attach
    n = design.n_tendons
    i_idx, j_idx = np.triu_indices(n, 1)
    lo = np.empty((len(P), len(i_idx)))
    hi = np.empty_like(lo)
    for k in range(len(P)):
        for q, (i, j) in enumerate(zip(i_idx, j_idx)):
            si, sj = a[k, i], a[k, j]
            if abs(p[i] - p[j]) < clearance:  # shared attachment: skip the first `near` of each
                Li, Lj = np.linalg.norm(b[i] - si), np.linalg.norm(b[j] - sj)
                if Li <= near or Lj <= near:
                    lo[k, q] = hi[k, q] = np.inf
                    continue
                si = si + near * (b[i] - si) / Li
                sj = sj + near * (b[j] - sj) / Lj
            lo[k, q], hi[k, q] = brute_pair(si, b[i], sj, b[j])
    return lo, hi


# ---------------------------------------------------------------- the designs
def _with_pair(base: Design, kind: str, delta: float, rng) -> Design:
    """Make tendons 1 and 2 of ``base`` a pair of the given kind."""
    t = [dict(x) for x in base.to_dict()["tendons"]]
    t0 = t[0]
    if kind == "parallel":  # tendon 2 = tendon 1 shifted along the axis: parallel at R_T = I
        t[1] = {"theta": t0["theta"] + delta * 1e-2, "feed_x": t0["feed_x"] - 0.01 - delta * 1e-3,
                "attach": t0["attach"] - 0.01 - delta * 1e-3}
    elif kind == "touching":  # same meridian plane, attachment and feeding order swapped: an X
        t[0] = dict(t0, feed_x=0.05)
        t[1] = {"theta": t0["theta"], "feed_x": 0.08, "attach": t0["attach"] - 0.01}
    elif kind == "shared":  # attachments closer than the clearance, different angles
        t[1] = {"theta": t0["theta"] + rng.uniform(0.05, 2.5), "feed_x": t0["feed_x"] - rng.uniform(0, 0.01),
                "attach": t0["attach"] + delta * 0.5e-3}
    d = base.to_dict()
    d["tendons"] = t
    return Design.from_dict(d)


@st.composite
def cases(draw):
    seed = draw(st.integers(0, 10_000))
    rng = np.random.default_rng(seed)
    n = draw(st.sampled_from([6, 7, 8]))
    curved = draw(st.booleans())
    kind = draw(st.sampled_from(["random", "standard", "parallel", "touching", "shared"]))
    if kind == "random":
        design = cyclopt.random_design(rng, n, curved)
    else:
        from conftest import jittered_design

        design = jittered_design(rng, n, curved)
        if kind != "standard":
            design = _with_pair(design, kind, draw(st.floats(0.0, 1.0)), rng)
    clearance = draw(st.sampled_from([0.5 * MM, 1 * MM, 3 * MM]))
    near = draw(st.sampled_from([0.0, 2 * MM, 5 * MM]))
    p0, R0 = home_pose(design)
    spread = draw(st.sampled_from([0.0, 0.5, 1.0]))
    P = p0 + rng.normal(0.0, 0.006 * spread, (2, 3))
    R = matrix_from_yaw_pitch_roll(rng.normal(0.0, 0.2 * spread, (2, 3))) @ R0
    return design, P, R, clearance, near, kind


def _check(design, P, R, clearance, near):
    dist, pairs = tendon_distances(design, P, R, clearance=clearance, near=near)
    lo, hi = brute_distances(design, P, R, clearance, near)
    unchecked = np.isinf(lo)
    assert np.array_equal(np.isinf(dist), unchecked)
    tol = 1e-12
    ok = ~unchecked
    assert np.all(dist[ok] >= lo[ok] - tol), float(np.max(lo[ok] - dist[ok]))
    assert np.all(dist[ok] <= hi[ok] + tol), float(np.max(dist[ok] - hi[ok]))
    # the constraint: the summed largest deficit per pair lies between the brute bounds
    with np.errstate(invalid="ignore"):
        d_lo = np.where(unchecked, 0.0, np.maximum(0.0, clearance - hi)).max(axis=0).sum()
        d_hi = np.where(unchecked, 0.0, np.maximum(0.0, clearance - lo)).max(axis=0).sum()
    for method in ("numpy", "numba"):
        c = check_constraints(design, P, R, clearance=clearance, near=near, method=method)["crossing"]
        assert d_lo - tol <= c <= d_hi + tol, (method, d_lo, c, d_hi)
        # admissible exactly when every checked pair keeps the clearance (outside the bracket's band)
        if np.all(lo[ok] > clearance):
            assert c == 0.0
        if np.any(hi[ok] < clearance):
            assert c > 0.0
    return dist, lo, hi


@settings(max_examples=40, deadline=None)
@given(cases())
def test_tendon_distances_and_crossing_match_brute_force(case):
    design, P, R, clearance, near, kind = case
    dist, lo, hi = _check(design, P, R, clearance, near)
    if kind == "touching" and np.allclose(P, home_pose(design)[0]):
        # at home the X pair really touches (distance 0 within the brute bracket)
        assert dist[0, 0] <= hi[0, 0] + 1e-12 and lo[0, 0] <= 1e-4


@pytest.mark.parametrize("delta", [0.0, 1e-9, 1e-6, 1e-3])
def test_near_parallel_pair_at_home(delta):
    base = cyclopt.standard_design()
    design = _with_pair(base, "parallel", delta, np.random.default_rng(0))
    p, R = home_pose(design)
    dist, lo, hi = _check(design, p[None], R[None], 1 * MM, 5 * MM)
    assert dist[0, 0] == pytest.approx(hi[0, 0], abs=5e-5)


def test_touching_pair_is_a_full_violation():
    design = _with_pair(cyclopt.standard_design(), "touching", 0.0, np.random.default_rng(0))
    p, R = home_pose(design)
    dist, lo, hi = _check(design, p[None], R[None], 1 * MM, 5 * MM)
    assert dist[0, 0] == pytest.approx(0.0, abs=1e-12)
    c = check_constraints(design, p[None], R[None], clearance=1 * MM, near=5 * MM)["crossing"]
    assert c >= 1 * MM - 1e-12


def test_shared_attachment_pair_uses_the_near_rule():
    base = cyclopt.standard_design()  # tendons 1-3 share p_front: every pair of them is "shared"
    p, R = home_pose(base)
    for near in (0.0, 2 * MM, 5 * MM):
        dist, lo, hi = _check(base, p[None], R[None], 1 * MM, near)
    # with near = 0 the shared pairs start at the common point: distance 0
    dist0, _ = tendon_distances(base, p[None], R[None], clearance=1 * MM, near=0.0)
    assert dist0[0, 0] == pytest.approx(0.0, abs=1e-12)
    # the brute bracket is tight enough to matter: well below a clearance
    lo, hi = brute_distances(base, p[None], R[None], 1 * MM, 5 * MM)
    assert np.nanmax(np.where(np.isinf(lo), np.nan, hi - lo)) < 0.05 * MM
    # sanity: the independent pair brute force agrees with segment_distances on a skew pair
    a = [np.array(v, float) for v in ([0, 0, 0], [1, 0, 0], [0.5, -1, 0.002], [0.5, 1, 0.002])]
    lo1, hi1 = brute_pair(*a)
    assert lo1 - 1e-12 <= segment_distances(*a) <= hi1 + 1e-12
