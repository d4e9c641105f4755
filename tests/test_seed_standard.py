"""The seed's §IV-C standard for curved cases (issue 12, item 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cyclopt.data.taskspace import Track
from cyclopt.manufacturing import DEFAULT_RULES
from cyclopt.kinematics import tip_pose_from_tool_pose, tool_pose_from_tip_pose
from cyclopt.rotations import matrix_from_yaw_pitch_roll, yaw_pitch_roll_from_matrix
from cyclopt.workspace import fit_standard, mean_rotation, place_standard
from cyclopt.workspace.standard import BEND_GAP, standard_bend

DEG = math.pi / 180
YAW, PITCH, ROLL = 8 * DEG, -6 * DEG, 20 * DEG


def task(rng, n=60, spread=0.0, centre=(0.11, 0.004, -0.003)):
    P = np.asarray(centre) + rng.normal(0, 0.003, (n, 3))
    ypr = np.column_stack([YAW + rng.normal(0, spread, n), PITCH + rng.normal(0, spread, n),
                           ROLL + rng.normal(0, spread, n)])
    return Track(np.arange(n) * 0.01, P, matrix_from_yaw_pitch_roll(ypr), np.zeros((n, 3)))


def centre_tool_pose(design, track):
    """The overtube pose that puts the tip at the task centroid with the task's mean rotation."""
    c = track.positions.mean(axis=0)
    R = mean_rotation(track.rotations)
    o, R_T = tool_pose_from_tip_pose(design.tool, c[None], R[None])
    return c, R, o[0], R_T[0]


@pytest.mark.parametrize("curvature", ["single", "double"])
def test_tip_at_centroid_with_the_mean_yaw_and_pitch(curvature):
    tr = task(np.random.default_rng(0))  # every sample has the same rotation: the mean is known exactly
    d, info = place_standard(tr, 0.02, 0.05, curvature=curvature)
    assert d.tool.curved
    assert (d.tool.bend_z == 0.0) if curvature == "single" else (d.tool.bend_z != 0.0)
    c, _R, o, R_T = centre_tool_pose(d, tr)
    p_tip, R_tip = tip_pose_from_tool_pose(d.tool, o[None], R_T[None])
    np.testing.assert_allclose(p_tip[0], c, atol=1e-12)
    ypr = yaw_pitch_roll_from_matrix(R_tip[0])
    np.testing.assert_allclose(ypr[:2], [YAW, PITCH], atol=1e-9)  # the task's mean yaw and pitch
    # the overtube keeps the standard layout: triads at 90/210/330°, the front at the printable band's
    # distal end (the seed's rim less the manufacturing rules' edge margin), the attachment centroid
    # in the plane of the feeding centroid
    np.testing.assert_allclose(np.degrees(d.theta) % 360, [90, 210, 330] * 2, atol=1e-9)
    x_f = 0.10 - DEFAULT_RULES.edge_margin
    assert np.allclose(d.feed_x[:3], x_f) and np.allclose(d.feed_x[3:], x_f - 0.05)
    a = o + d.attach[:, None] * R_T[:, 0]
    assert info["balanced"]
    assert math.isclose(a[:, 0].mean(), d.feed_x.mean(), abs_tol=1e-9)
    # the bend just past the front attachment
    assert math.isclose(d.tool.bend_at, d.attach.max() + BEND_GAP, abs_tol=1e-9)


def test_double_keeps_the_overtube_on_the_scaffold_axis_direction():
    tr = task(np.random.default_rng(1))
    d, info = place_standard(tr, 0.02, 0.05, curvature="double")
    _, _, _, R_T = centre_tool_pose(d, tr)
    np.testing.assert_allclose(R_T[:, 0], [1.0, 0.0, 0.0], atol=1e-12)  # axis parallel; roll free
    assert info["overtube_tilt"] < 1e-6


def test_single_matches_the_pitch_and_leaves_the_least_tilt():
    tr = task(np.random.default_rng(2))
    R = mean_rotation(tr.rotations)
    d, info = place_standard(tr, 0.02, 0.05, curvature="single")
    _, _, _, R_T = centre_tool_pose(d, tr)
    tilt = math.acos(R_T[0, 0])
    assert math.isclose(tilt, info["overtube_tilt"], abs_tol=1e-9)
    # brute force over the single bend angle: ours is the least tilt
    xs = np.linspace(-0.5, 0.5, 20001)
    a = R[0]  # scaffold axis seen from the tip
    tilts = np.arccos(np.clip(np.cos(xs) * a[0] + np.sin(xs) * a[2], -1, 1))
    assert tilt <= tilts.min() + 1e-9
    assert math.isclose(d.tool.bend_y, xs[np.argmin(tilts)], abs_tol=1e-4)
    # what one bend about y cannot undo: the yaw seen from the tip
    assert math.isclose(tilt, math.asin(abs(a[1])), abs_tol=1e-9)
    # and a straight tool pointing along the mean tilts by the whole angle of the mean direction
    ds, info_s = place_standard(tr, 0.02, 0.05)
    assert not ds.tool.curved and info_s["overtube_tilt"] > tilt
    assert math.isclose(info_s["overtube_tilt"], math.acos(R[0, 0]), abs_tol=1e-9)


def test_standard_bend_without_roll_is_yaw_and_pitch():
    R = matrix_from_yaw_pitch_roll(np.array([[0.0, PITCH, 0.0]]))[0]
    np.testing.assert_allclose(standard_bend(R, "single"), [PITCH, 0.0], atol=1e-12)
    np.testing.assert_allclose(standard_bend(R, "double"), [PITCH, 0.0], atol=1e-12)
    R = matrix_from_yaw_pitch_roll(np.array([[YAW, 0.0, 0.0]]))[0]
    np.testing.assert_allclose(standard_bend(R, "double"), [0.0, YAW], atol=1e-12)
    np.testing.assert_allclose(standard_bend(R, "single"), [0.0, 0.0], atol=1e-12)  # yaw: out of reach
    with pytest.raises(ValueError, match="single"):
        standard_bend(R, "triple")


def test_single_and_double_standards_differ_and_straight_is_the_default():
    tr = task(np.random.default_rng(3), spread=2 * DEG)
    kw = {"l_att": [0.01, 0.02], "l_entry": [0.03, 0.05], "dexterous_range": 5 * DEG, "workspace_step": 0.004,
              "method": "numpy"}
    straight = fit_standard(tr, **kw)
    single = fit_standard(tr, curvature="single", **kw)
    double = fit_standard(tr, curvature="double", **kw)
    assert not straight.design.tool.curved and straight.options["curvature"] == "straight"
    assert single.design.tool.bend_z == 0.0 and double.design.tool.bend_z != 0.0
    assert single.design != double.design
    assert double.options["overtube_tilt"] < single.options["overtube_tilt"] < straight.options["overtube_tilt"]
    with pytest.raises(ValueError, match="curvature must be"):
        fit_standard(tr, curvature="curly", **kw)
    with pytest.raises(ValueError, match="do not pass bend_y"):
        place_standard(tr, 0.02, 0.05, curvature="single", bend_y=0.1)
