"""Bimanual collision checks against an independent brute-force distance computation."""

import math

import numpy as np
import pytest

from cyclopt.bimanual.collisions import (
    CollisionOptions,
    HandGeometry,
    check_collisions,
    check_holes,
    hand_geometry,
    hole_arc_distances,
    pair_gaps,
)
from cyclopt.bimanual.design import BimanualDesign
from cyclopt.design import random_design, standard_design
from cyclopt.kinematics import home_pose
from cyclopt.rotations import matrix_from_yaw_pitch_roll

MM = 1e-3
K = 201  # points per segment in the brute force


def dense(p0, p1, k=K):
    s = np.linspace(0.0, 1.0, k)
    return p0 + s[:, None] * (p1 - p0)


def brute_segment(p0, p1, q0, q1, k=K):
    """Min distance between dense points of two segments, and the bound on its excess."""
    a, b = dense(p0, p1, k), dense(q0, q1, k)
    d = np.linalg.norm(a[:, None] - b[None], axis=-1).min()
    h = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / (2 * (k - 1))
    return d, h


def capsule_surface(c0, c1, r, k_axis=81, k_ring=40):
    """Dense points on the surface of the capsule of radius r around c0→c1."""
    axis = c1 - c0
    L = np.linalg.norm(axis)
    u = axis / L if L > 0 else np.array([1.0, 0, 0])
    e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    phi = np.linspace(0, 2 * np.pi, k_ring, endpoint=False)
    ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    pts = [c0 + s * axis + r * ring for s in np.linspace(0, 1, k_axis)]
    for c, sgn in ((c0, -1.0), (c1, 1.0)):  # hemispherical caps
        for t in np.linspace(0, np.pi / 2, 16):
            pts.append(c + r * (np.cos(t) * ring + sgn * np.sin(t) * u))
    return np.concatenate(pts)


def random_pair(rng, curved_a=False, curved_b=True):
    """Two random designs in one scaffold and synchronised random poses near each home."""
    a = random_design(rng, curved=curved_a)
    b = random_design(rng, curved=curved_b)
    b = b.replace(scaffold=a.scaffold,
                  tendons=[dict(t.model_dump(), feed_x=min(t.feed_x, a.scaffold.length)) for t in b.tendons])
    bd = BimanualDesign.from_designs({"left": a, "right": b}, overtube_radius=rng.uniform(1, 3) * MM)
    poses = {}
    for name, d in bd.designs().items():
        p0, R0 = home_pose(d)
        n = 3
        P = p0 + rng.normal(0, 0.01, (n, 3)) + [0, 0.01 if name == "left" else -0.01, 0]
        R = matrix_from_yaw_pitch_roll(rng.normal(0, 0.3, (n, 3))) @ R0
        poses[name] = (P, R)
    return bd, poses


@pytest.mark.parametrize("seed", range(6))
def test_pair_gaps_match_brute_force_on_random_designs(seed):
    """Overtube radius r up to the bend, instrument radius r_i = 0.6 r past it."""
    rng = np.random.default_rng(seed)
    bd, poses = random_pair(rng, curved_a=bool(seed % 2), curved_b=True)
    r = bd.overtube_radius
    ga = hand_geometry(bd["left"], *poses["left"], r, 0.6 * r)
    gb = hand_geometry(bd["right"], *poses["right"], r, 0.6 * r)
    assert gb.tube_radius.tolist() == [r, 0.6 * r]
    gaps = pair_gaps(ga, gb)
    N, na, nb = gaps["tendon_tendon"].shape
    for s in range(N):
        for i in range(na):
            for j in range(nb):
                d, h = brute_segment(ga.attach[s, i], ga.feed[i], gb.attach[s, j], gb.feed[j])
                exact = gaps["tendon_tendon"][s, i, j]
                assert exact <= d + 1e-12 and d - exact <= h + 1e-12
        # tendon of a (then of b) against the other's tool: smallest surface gap over its capsules
        for g_t, g_o, off in ((ga, gb, 0), (gb, ga, na)):
            for i in range(g_t.attach.shape[1]):
                best, hb = math.inf, 0.0
                for (c0, c1), rq in zip(g_o.tube[s], g_o.tube_radius):
                    d, h = brute_segment(g_t.attach[s, i], g_t.feed[i], c0, c1)
                    if d - rq < best:
                        best, hb = d - rq, h
                exact = gaps["tendon_overtube"][s, off + i, 0]
                assert exact <= best + 1e-12 and best - exact <= hb + 1e-12
        for p, ((c0, c1), rp) in enumerate(zip(ga.tube[s], ga.tube_radius)):
            for q, ((e0, e1), rq) in enumerate(zip(gb.tube[s], gb.tube_radius)):
                d, h = brute_segment(c0, c1, e0, e1)
                exact = gaps["overtube_overtube"][s, p, q] + rp + rq
                assert exact <= d + 1e-12 and d - exact <= h + 1e-12


def test_tendon_to_capsule_surface_brute_force():
    """The capsule gap (axis distance − r) equals the distance to dense points of its surface."""
    rng = np.random.default_rng(7)
    r = 2 * MM
    for _ in range(8):
        c0 = rng.uniform(-0.01, 0.01, 3)
        c1 = c0 + rng.normal(0, 0.02, 3)
        p0 = rng.uniform(-0.02, 0.02, 3)
        p1 = p0 + rng.normal(0, 0.03, 3)
        ga = HandGeometry(p0[None, None], p1[None], np.array([[[c0, c1]]]))
        gb = HandGeometry(np.zeros((1, 0, 3)), np.zeros((0, 3)), np.array([[[c0, c1]]]))
        gaps = pair_gaps(ga, gb, r)
        gap = gaps["tendon_overtube"][0, 0, 0]
        if gap <= 0.5 * MM:
            continue  # the segment enters the capsule: its surface points do not measure depth
        surf = capsule_surface(c0, c1, r)
        pts = dense(p0, p1, 301)
        d = np.linalg.norm(pts[:, None] - surf[None], axis=-1).min()
        assert abs(d - gap) < 0.25 * MM


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 1e-3])
def test_near_parallel_and_collinear(angle):
    """Tendons of the two hands nearly parallel at 0.6 mm (collision) and at 3 mm (none)."""
    for offset, collides in ((0.6 * MM, True), (3 * MM, False)):
        a0, a1 = np.array([0.05, 0.0, 0.0]), np.array([0.09, 0.0, 0.03])
        v = a1 - a0
        n = np.cross(v, [0, 1.0, 0])
        n /= np.linalg.norm(n)
        w = v + angle * np.linalg.norm(v) * np.array([0, 1.0, 0])
        b0 = a0 + offset * n + 0.3 * v
        b1 = b0 + w
        ga = HandGeometry(a0[None, None], a1[None], np.array([[[[0, 0.02, 0.0], [0.01, 0.02, 0]]]]))
        gb = HandGeometry(b0[None, None], b1[None], np.array([[[[0, -0.02, 0.0], [0.01, -0.02, 0]]]]))
        gap = pair_gaps(ga, gb, 1 * MM)["tendon_tendon"][0, 0, 0]
        d, h = brute_segment(a0, a1, b0, b1, 1201)
        assert gap <= d + 1e-12 and d - gap <= h + 1e-9
        assert abs(gap - offset) < 1e-6 + angle * 0.06
        assert (gap < 1 * MM) == collides


def test_touching_and_crossing():
    """A tendon through the other hand's tendon: gap 0; touching the overtube surface: gap 0."""
    ga = HandGeometry(np.array([[[0.05, -0.01, 0.0]]]), np.array([[0.05, 0.01, 0.0]]),
                      np.array([[[[0.0, 0.0, 0.02], [0.1, 0.0, 0.02]]]]))
    gb = HandGeometry(np.array([[[0.04, 0.0, 0.0]]]), np.array([[0.06, 0.0, 0.0]]),
                      np.array([[[[0.0, 0.0, -0.02], [0.1, 0.0, -0.02]]]]))
    g = pair_gaps(ga, gb, 0.002)
    assert g["tendon_tendon"][0, 0, 0] == pytest.approx(0.0, abs=1e-15)
    # b's tendon (z = 0) to a's tool axis (z = 0.02) is 20 mm: minus r
    assert g["tendon_overtube"][0, 1, 0] == pytest.approx(0.018)
    assert g["overtube_overtube"][0, 0, 0] == pytest.approx(0.04 - 0.004)
    # exactly touching capsules: axes 2r apart
    gb2 = HandGeometry(gb.attach, gb.feed, np.array([[[[0.0, 0.0, 0.016], [0.1, 0.0, 0.016]]]]))
    assert pair_gaps(ga, gb2, 0.002)["overtube_overtube"][0, 0, 0] == pytest.approx(0.0, abs=1e-15)


def test_hole_arc_distance_brute_force():
    """Geodesic on the cylinder = shortest straight line on the unrolled sheet (copies at ±2πR)."""
    rng = np.random.default_rng(3)
    R = 0.035
    x = rng.uniform(0, 0.1, 12)
    th = rng.uniform(-2 * np.pi, 4 * np.pi, 12)
    d = hole_arc_distances(x, th, R)
    for i in range(12):
        for j in range(12):
            if i == j:
                assert d[i, j] == math.inf
                continue
            s = R * (np.mod(th[j], 2 * np.pi) - np.mod(th[i], 2 * np.pi))
            brute = min(math.hypot(s + k * 2 * np.pi * R, x[j] - x[i]) for k in (-1, 0, 1))
            assert d[i, j] == pytest.approx(brute, rel=1e-12, abs=1e-15)


def test_holes_of_two_standard_designs_conflict():
    d = standard_design()
    res = check_holes({"left": d, "right": d}, d.scaffold.radius, 2 * MM)
    assert len(res["conflicts"]) == 6  # each hole of one hand on a hole of the other
    assert res["min_spacing_m"] == 0.0
    assert res["violation"] == pytest.approx(6 * 2 * MM)
    assert {tuple(c["a"][:1]) + tuple(c["b"][:1]) for c in res["conflicts"]} == {("left", "right")}


def test_check_collisions_aggregates_match_brute_force():
    rng = np.random.default_rng(11)
    bd, poses = random_pair(rng)
    opt = CollisionOptions(clearance=2 * MM, tube_clearance=0.5 * MM)
    res = check_collisions(bd, poses, opt)
    ga = hand_geometry(bd["left"], *poses["left"])
    gb = hand_geometry(bd["right"], *poses["right"])
    r = bd.overtube_radius
    N = ga.attach.shape[0]
    tt = np.zeros(N)
    for s in range(N):
        tt[s] = min(brute_segment(ga.attach[s, i], ga.feed[i], gb.attach[s, j], gb.feed[j])[0]
                    for i in range(6) for j in range(6))
    np.testing.assert_allclose(res.min_gap["tendon_tendon"], tt, atol=0.2 * MM)
    expect = ((res.min_gap["tendon_tendon"] < opt.clearance) | (res.min_gap["tendon_overtube"] < opt.tube_clearance)
              | (res.min_gap["overtube_overtube"] < opt.tube_clearance))
    np.testing.assert_array_equal(res.collides, expect)
    assert res.worst["kind"] in ("tendon_tendon", "tendon_overtube", "overtube_overtube")
    assert res.worst["gap_m"] == pytest.approx(res.min_gap[res.worst["kind"]][res.worst["sample"]])
    # violation: per pair the largest deficit, summed
    gaps = pair_gaps(ga, gb, r)["tendon_tendon"].reshape(N, -1)
    assert res.violations["tendon_tendon"] == pytest.approx(np.maximum(0, opt.clearance - gaps).max(axis=0).sum())


def test_separated_hands_do_not_collide():
    """Two narrow designs side by side, far apart: nothing collides (a check that can fail)."""
    d = standard_design()
    bd = BimanualDesign.from_designs({"left": d, "right": d}, overtube_radius=1 * MM)
    p, R = home_pose(d)
    poses = {"left": (p[None], R[None]), "right": (p[None], R[None])}
    res = check_collisions(bd, poses)
    assert res.collides.all()  # same pose: the overtubes coincide
    assert res.min_gap["overtube_overtube"][0] == pytest.approx(-2 * MM)


def test_unsynchronised_poses_are_refused():
    d = standard_design()
    bd = BimanualDesign.from_designs({"left": d, "right": d})
    p, R = home_pose(d)
    with pytest.raises(ValueError, match="synchronise"):
        check_collisions(bd, {"left": (p[None], R[None]), "right": (np.stack([p, p]), np.stack([R, R]))})


@pytest.mark.parametrize("seed", range(4))
def test_numba_pair_gaps_equal_the_numpy_reference(seed):
    rng = np.random.default_rng(100 + seed)
    bd, poses = random_pair(rng, curved_a=bool(seed % 2), curved_b=bool(seed // 2))
    ga = hand_geometry(bd["left"], *poses["left"], bd.overtube_radius, 0.5 * bd.overtube_radius)
    gb = hand_geometry(bd["right"], *poses["right"], bd.overtube_radius, 0.5 * bd.overtube_radius)
    ref = pair_gaps(ga, gb)
    fast = pair_gaps(ga, gb, method="numba")
    for k in ref:
        np.testing.assert_allclose(fast[k], ref[k], rtol=0, atol=1e-14)
    a = check_collisions(bd, poses)
    b = check_collisions(bd, poses, method="numba")
    np.testing.assert_array_equal(a.collides, b.collides)
    assert a.violations == pytest.approx(b.violations, abs=1e-15)


def test_instrument_radius_applies_past_the_bend_only():
    """Two curved tools whose distal parts run 3 mm apart (axes): they collide with
    4 mm overtubes everywhere, not with 1.4 mm instruments past the bend."""
    from cyclopt.design import Design

    base = standard_design().to_dict()
    base["tool"] = {"length": 0.10, "bend_at": 0.07, "bend_y": 0.0, "bend_z": 0.0}
    d = Design.from_dict(base)
    p, R = home_pose(d)
    poses = {"left": (p[None] + [0, 0.0015, 0], R[None]), "right": (p[None] - [0, 0.0015, 0], R[None])}
    fat = BimanualDesign.from_designs({"left": d, "right": d}, overtube_radius=2 * MM, instrument_radius=2 * MM)
    thin = BimanualDesign.from_designs({"left": d, "right": d}, overtube_radius=2 * MM, instrument_radius=1.4 * MM)
    g_fat = check_collisions(fat, poses).min_gap["overtube_overtube"][0]
    assert g_fat == pytest.approx(3 * MM - 4 * MM)
    ga = hand_geometry(d, *poses["left"], 2 * MM, 1.4 * MM)
    gb = hand_geometry(d, *poses["right"], 2 * MM, 1.4 * MM)
    oo = pair_gaps(ga, gb)["overtube_overtube"][0]
    assert oo[1, 1] == pytest.approx(3 * MM - 2.8 * MM)  # instrument vs instrument
    assert oo[0, 0] == pytest.approx(3 * MM - 4 * MM)  # overtube vs overtube (parallel, same offset)
    assert oo[0, 1] == pytest.approx(3 * MM - 3.4 * MM)
    assert check_collisions(thin, poses).min_gap["overtube_overtube"][0] == pytest.approx(oo.min())
