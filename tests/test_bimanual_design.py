"""Bimanual design JSON and track synchronisation."""

import json

import numpy as np
import pytest

from cyclopt.bimanual.design import (
    DEFAULT_INSTRUMENT_RADIUS,
    DEFAULT_OVERTUBE_RADIUS,
    BimanualDesign,
    load_bimanual,
    save_bimanual,
)
from cyclopt.bimanual.sync import resample_track, synchronise
from cyclopt.data.taskspace import Track
from cyclopt.design import DesignError, save_design, standard_design
from cyclopt.rotations import matrix_from_quaternion, quaternion_from_matrix, rot_z


def pair():
    return BimanualDesign.from_designs({"left": standard_design(), "right": standard_design(x_front=0.08, l_entry=0.05)})


def test_json_round_trip(tmp_path):
    bd = pair()
    path = save_bimanual(bd, tmp_path / "b.json")
    back = load_bimanual(path)
    assert back == bd
    assert back.designs()["right"] == standard_design(x_front=0.08, l_entry=0.05)
    data = json.loads(path.read_text())
    assert set(data) == {"scaffold", "overtube_radius", "instrument_radius", "hands"}
    assert "scaffold" not in data["hands"]["left"]  # stored once
    assert data["overtube_radius"] == DEFAULT_OVERTUBE_RADIUS
    assert data["instrument_radius"] == DEFAULT_INSTRUMENT_RADIUS
    del data["instrument_radius"]  # optional: the default
    assert BimanualDesign.from_dict(data) == bd
    data["instrument_radius"] = "thin"
    with pytest.raises(DesignError, match="instrument_radius: must be a number"):
        BimanualDesign.from_dict(data)


def test_single_instrument_file_is_accepted_unchanged(tmp_path):
    d = standard_design()
    path = save_design(d, tmp_path / "d.json")
    bd = load_bimanual(path, hand="right")
    assert bd.hands == ("right",)
    assert bd["right"] == d


def test_errors_name_the_hand_and_field(tmp_path):
    data = pair().to_dict()
    data["hands"]["right"]["tendons"][2]["attach"] = 0.5  # beyond the tool
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(DesignError, match=r"(?s)bad.json: hands.right.*tendons\[2\]\.attach"):
        load_bimanual(tmp_path / "bad.json")
    data = pair().to_dict()
    data["colour"] = "red"
    with pytest.raises(DesignError, match="colour: unknown key"):
        BimanualDesign.from_dict(data)
    data = pair().to_dict()
    data["hands"]["left"]["scaffold"] = data["scaffold"]
    with pytest.raises(DesignError, match="hands.left.scaffold: unknown key"):
        BimanualDesign.from_dict(data)


def test_hands_must_share_the_scaffold():
    with pytest.raises(DesignError, match="hands.right.scaffold"):
        BimanualDesign.from_designs({"left": standard_design(), "right": standard_design(scaffold_radius=0.03)})
    with pytest.raises(DesignError, match="overtube_radius"):
        BimanualDesign.from_designs({"left": standard_design()}, overtube_radius=0.05)


def _track(times, rng):
    t = np.asarray(times, float)
    P = np.column_stack([0.1 + 0.01 * t, 0.002 * t, -0.003 * t])
    R = rot_z(0.2 * t)
    F = np.column_stack([t, -t, 2 * t])
    return Track(t, P, R, F, 0.01 * F)


def test_synchronise_resamples_linear_motion_exactly():
    rng = np.random.default_rng(0)
    a = _track(np.arange(0.0, 5.0, 1 / 120), rng)
    b = _track(np.arange(0.013, 5.2, 1 / 100), rng)
    s = synchronise({"left": a, "right": b})
    np.testing.assert_array_equal(s["left"].times, s["right"].times)
    t = s["right"].times
    assert t[0] >= 0.013 and t[-1] <= a.times[-1]
    ref = _track(t, rng)
    np.testing.assert_allclose(s["right"].positions, ref.positions, atol=1e-12)
    np.testing.assert_allclose(s["right"].forces, ref.forces, atol=1e-12)
    # rotation about a fixed axis at a constant rate: slerp is exact
    np.testing.assert_allclose(s["right"].rotations, ref.rotations, atol=1e-9)


def test_synchronise_keeps_equal_times_unchanged():
    rng = np.random.default_rng(1)
    a = _track(np.arange(10.0), rng)
    b = _track(np.arange(10.0), rng)
    s = synchronise({"left": a, "right": b})
    assert s["left"] is a and s["right"] is b


def test_synchronise_refuses_disjoint_spans_and_extrapolation():
    rng = np.random.default_rng(2)
    with pytest.raises(ValueError, match="do not overlap"):
        synchronise({"left": _track(np.arange(3.0), rng), "right": _track(np.arange(5.0, 8.0), rng)})
    with pytest.raises(ValueError, match="span"):
        resample_track(_track(np.arange(3.0), rng), [3.5])


def test_slerp_takes_the_shortest_arc():
    q = quaternion_from_matrix(np.stack([rot_z(0.0), rot_z(np.pi * 0.9)]))
    q[1] *= -1  # same rotation, other hemisphere
    tr = Track(np.array([0.0, 1.0]), np.zeros((2, 3)), matrix_from_quaternion(q), np.zeros((2, 3)))
    mid = resample_track(tr, [0.5]).rotations[0]
    np.testing.assert_allclose(mid, rot_z(np.pi * 0.45), atol=1e-12)


def test_synchronise_does_not_bridge_long_gaps():
    rng = np.random.default_rng(3)
    a = _track(np.arange(0.0, 2.0, 0.01), rng)
    t = np.arange(0.0, 2.0, 0.01)
    b = _track(t[(t < 0.5) | (t > 0.9)], rng)  # 0.4 s occlusion of the right hand
    s = synchronise({"left": a, "right": b}, max_gap=0.1)
    kept = s["left"].times
    assert not np.any((kept > 0.5 + 1e-9) & (kept < 0.9 - 1e-9))
    assert len(kept) == len(b)
    s = synchronise({"left": a, "right": b}, max_gap=1.0)
    assert len(s["left"]) == len(a)
