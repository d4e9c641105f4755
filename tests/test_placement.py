"""Placing a task in the scaffold (library and CLI), and registration options on every ingest path."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.workspace.placement import place_taskspace, register_taskspace, rotation_onto_x, transform_taskspace
from cyclopt.data.taskspace import TaskSpace, Track, load_taskspace, write_taskspace_csv
from cyclopt.design import Tool
from cyclopt.kinematics import tool_pose_from_tip_pose
from cyclopt.rotations import matrix_from_yaw_pitch_roll, random_rotations
from cyclopt.workspace.sets import mean_rotation
from cyclopt.workspace.standard import place_standard


def placed_task(n=60, rng=0, centre=(0.12, 0.0, 0.0), spread_deg=4.0):
    """A small task already where the standard wants it: centroid ``centre``, tip axes about +x."""
    rng = np.random.default_rng(rng)
    P = np.asarray(centre) + rng.normal(size=(n, 3)) * [0.004, 0.004, 0.004]
    P -= P.mean(axis=0) - centre
    ypr = np.radians(rng.uniform(-spread_deg, spread_deg, size=(n, 3)))
    R = matrix_from_yaw_pitch_roll(ypr)
    # Remove the residual mean so the chordal mean is exactly I.
    R = mean_rotation(R).T @ R
    F = rng.normal(size=(n, 3)) * 0.5
    return Track(np.arange(n) / 30.0, P, R, F, rng.normal(size=(n, 3)) * 0.01)


def moved(ts, Q, t):
    return transform_taskspace(ts, Q, t)


def test_recovers_a_known_rigid_move():
    """Independent reference: a placed task moved by a known (Q0, t0) comes back exactly
    when ``up`` names where S's +z went (roll fixed), and up to a roll about +x otherwise."""
    ref = TaskSpace({"left": placed_task()})
    Q0 = random_rotations(3, 1)[0]
    far = moved(ref, Q0, [0.3, -0.2, 0.05])
    back, _rep = place_taskspace(far, up=Q0 @ [0.0, 0.0, 1.0], coverage=False)
    np.testing.assert_allclose(back["left"].positions, ref["left"].positions, atol=1e-12)
    np.testing.assert_allclose(back["left"].rotations, ref["left"].rotations, atol=1e-12)
    np.testing.assert_allclose(back["left"].forces, ref["left"].forces, atol=1e-12)
    np.testing.assert_allclose(back["left"].torques, ref["left"].torques, atol=1e-12)
    # Without up: same up to a rotation about +x.
    back2, rep2 = place_taskspace(far, coverage=False)
    d = back2["left"].positions - [0.12, 0.0, 0.0]
    d0 = ref["left"].positions - [0.12, 0.0, 0.0]
    np.testing.assert_allclose(d[:, 0], d0[:, 0], atol=1e-12)
    np.testing.assert_allclose(np.hypot(d[:, 1], d[:, 2]), np.hypot(d0[:, 1], d0[:, 2]), atol=1e-12)
    # The shortest rotation: its angle is the angle between the tool axis and +x.
    axis = mean_rotation(far["left"].rotations)[:, 0]
    assert rep2.rotation_deg("left") == pytest.approx(math.degrees(math.acos(axis[0])), abs=1e-9)
    np.testing.assert_allclose(rep2.translation_mm("left"), (np.array([0.12, 0, 0]) - far["left"].centroid) * 1e3)


def test_centre_pose_is_what_the_standard_wants():
    tr = placed_task(rng=4)
    Q = matrix_from_yaw_pitch_roll([0.7, 0.4, -0.3])
    far = moved(TaskSpace({"left": tr}), Q, [-0.05, 0.08, 0.02])
    out, rep = place_taskspace(far, centroid=(0.115, 0.002, -0.001), coverage=False)
    _, info = place_standard(out["left"], 0.03, 0.05)
    np.testing.assert_allclose(info["centre"], [0.115, 0.002, -0.001], atol=1e-12)
    np.testing.assert_allclose(info["centre_rotation"][:, 0], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rep.axis_after["left"], [1.0, 0.0, 0.0], atol=1e-12)
    # Rigid: distances between samples and relative rotations are kept.
    a, b = far["left"], out["left"]
    np.testing.assert_allclose(np.linalg.norm(a.positions[1:] - a.positions[0], axis=1),
                               np.linalg.norm(b.positions[1:] - b.positions[0], axis=1), atol=1e-12)
    np.testing.assert_allclose(a.rotations[0].T @ a.rotations[5], b.rotations[0].T @ b.rotations[5], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(a.forces, axis=1), np.linalg.norm(b.forces, axis=1), atol=1e-12)
    # Provenance.
    rec = out.meta["placement"][-1]
    assert out.meta["frame"] == "S" and rec["reference"] == "all"
    np.testing.assert_allclose(rec["instruments"]["left"]["rotation"], rep.transforms["left"][0])
    again, _ = place_taskspace(out, coverage=False)
    assert len(again.meta["placement"]) == 2
    assert again.meta["placement"][1]["instruments"]["left"]["rotation_deg"] == pytest.approx(0.0, abs=1e-6)


def test_curved_tool_aligns_the_overtube_axis():
    tool = Tool(length=0.10, bend_at=0.07, bend_y=math.radians(30), bend_z=0.0)
    tr = placed_task(rng=2)
    far = moved(TaskSpace({"left": tr}), matrix_from_yaw_pitch_roll([0.2, 0.1, 0.0]), [0.0, 0.01, 0.0])
    out, _rep = place_taskspace(far, bend_at=0.07, bend_y=math.radians(30), coverage=False)
    t = out["left"]
    _, R_T = tool_pose_from_tip_pose(tool, t.centroid[None], mean_rotation(t.rotations)[None])
    np.testing.assert_allclose(R_T[0][:, 0], [1.0, 0.0, 0.0], atol=1e-12)
    # The tip axis is then bent 30° away from +x.
    assert math.degrees(math.acos(mean_rotation(t.rotations)[0, 0])) == pytest.approx(30.0, abs=1e-9)


def test_joint_instrument_and_each():
    left = placed_task(rng=1, centre=(0.12, 0.01, 0.0))
    right = placed_task(rng=2, centre=(0.12, -0.01, 0.0))
    ts = moved(TaskSpace({"left": left, "right": right}), matrix_from_yaw_pitch_roll([0.3, 0.0, 0.2]), [0, 0, 0.1])
    joint, rep = place_taskspace(ts, coverage=False)
    gap0 = ts["left"].centroid - ts["right"].centroid
    gap1 = joint["left"].centroid - joint["right"].centroid
    assert np.linalg.norm(gap1) == pytest.approx(np.linalg.norm(gap0), abs=1e-12)
    allp = np.concatenate([joint["left"].positions, joint["right"].positions])
    np.testing.assert_allclose(allp.mean(axis=0), [0.12, 0.0, 0.0], atol=1e-12)
    by_left, rep = place_taskspace(ts, instrument="left", coverage=False)
    np.testing.assert_allclose(by_left["left"].centroid, [0.12, 0.0, 0.0], atol=1e-12)
    assert rep.reference == "left"
    each, rep = place_taskspace(ts, each=True, coverage=False)
    for k in ("left", "right"):
        np.testing.assert_allclose(each[k].centroid, [0.12, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(mean_rotation(each[k].rotations)[:, 0], [1, 0, 0], atol=1e-12)
    with pytest.raises(KeyError, match="no instrument 'middle'"):
        place_taskspace(ts, instrument="middle", coverage=False)
    with pytest.raises(ValueError, match="not both"):
        place_taskspace(ts, instrument="left", each=True, coverage=False)


def test_rotation_onto_x_cases():
    for d in ([1, 0, 0], [-1, 0, 0], [0, 1, 0], [0.3, -0.4, 0.86]):
        Q = rotation_onto_x(d)
        np.testing.assert_allclose(Q @ (np.asarray(d) / np.linalg.norm(d)), [1, 0, 0], atol=1e-12)
        np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-12)
        assert np.linalg.det(Q) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="parallel"):
        rotation_onto_x([0, 0, 1], up=[0, 0, -1])


def test_coverage_before_and_after():
    """A task moved behind the scaffold: the standard cannot be placed before, covers it after."""
    tr = placed_task(n=40, rng=3, spread_deg=2.0)
    far = moved(TaskSpace({"left": tr}), matrix_from_yaw_pitch_roll([2.5, 0.3, 0.0]), [-0.3, 0.1, 0.0])
    out, rep = place_taskspace(far, l_att=[0.02, 0.03], l_entry=[0.04, 0.05], method="numpy")
    before, note = rep.coverage_before["left"]
    assert before is None and "behind the scaffold" in note
    after, _ = rep.coverage_after["left"]
    assert after is not None and after > 50.0
    assert "coverage of the standard configuration: before n/a" in rep.summary()
    assert out.meta["placement"][0]["instruments"]["left"]["standard_coverage_after_pct"] == pytest.approx(after)


# ------------------------------------------------------------------ CLI

def _csv_task(tmp_path, Q=None, t=(0.0, 0.0, 0.0)):
    ts = TaskSpace({"left": placed_task(rng=7)}, {"note": "test"})
    if Q is not None:
        ts = moved(ts, Q, t)
    return write_taskspace_csv(ts, tmp_path / "task.csv"), ts


def test_ingest_from_csv_honours_view_axis_and_centroid(tmp_path):
    """Failed before: ``ingest --from-csv`` ignored --view-axis and --centroid (output = input)."""
    from cyclopt.cli import app

    # A task recorded in a tracker frame whose -z is S's x and +y is up.
    src, ts = _csv_task(tmp_path)
    R_ws = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # rows: S axes in the tracker
    reg_inv = R_ws.T  # S → tracker
    tracker = moved(ts, reg_inv, [0.5, 1.0, -0.2])
    write_taskspace_csv(tracker, src)
    out = tmp_path / "reg.npz"
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--view-axis", "-z", "--centroid", "120,0,0",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    got = load_taskspace(out)
    np.testing.assert_allclose(got["left"].positions, ts["left"].positions, atol=1e-12)
    np.testing.assert_allclose(got["left"].rotations, ts["left"].rotations, atol=1e-9)
    np.testing.assert_allclose(got["left"].forces, ts["left"].forces, atol=1e-12)
    assert got.meta["registration"]["method"] == "view-axis" and got.meta["note"] == "test"
    # The same through the library.
    lib = register_taskspace(tracker, view_axis="-z", centroid=(0.12, 0, 0))
    np.testing.assert_allclose(lib["left"].positions, ts["left"].positions, atol=1e-12)


def test_ingest_refuses_registration_options_it_cannot_use(tmp_path):
    """Failed before: --centroid alone (and Motive-only options) were silently ignored for --from-csv."""
    from cyclopt.cli import app

    src, _ = _csv_task(tmp_path)
    out = tmp_path / "x.npz"
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--centroid", "120,0,0", "--out", str(out)])
    assert r.exit_code == 2 and "--centroid needs --view-axis (registration) or --place" in r.output
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--time-offset", "0.1", "--out", str(out)])
    assert r.exit_code == 2 and "--time-offset: only for --motive input" in r.output
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--motive", str(src), "--out", str(out)])
    assert r.exit_code == 2 and "give one of" in r.output
    assert not out.exists()


def test_ingest_from_npz_with_place_and_trim(tmp_path):
    from cyclopt.cli import app

    _, ts = _csv_task(tmp_path, matrix_from_yaw_pitch_roll([0.4, -0.3, 0.1]), (0.02, 0.03, 0.04))
    src = ts.save(tmp_path / "in.npz")
    out = tmp_path / "placed.csv"
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--place", "--centroid", "110,1,2",
                                 "--trim-start", "0.5", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "rotated" in r.output and "coverage of the standard configuration: before" in r.output
    from cyclopt.data.taskspace import read_taskspace_csv

    got = read_taskspace_csv(out)
    assert got["left"].times.min() >= 0.5 - 1e-9 and len(got["left"]) == int(np.sum(ts["left"].times >= 0.5 - 1e-9))
    np.testing.assert_allclose(got["left"].centroid, [0.110, 0.001, 0.002], atol=1e-12)
    assert got.meta["placement"][0]["reference"] == "all" and got.meta["trim_start_s"] == 0.5


def test_cli_place(tmp_path):
    from cyclopt.cli import app

    Q = matrix_from_yaw_pitch_roll([0.5, 0.2, 0.0])
    _, ts = _csv_task(tmp_path, Q, (0.01, -0.02, 0.0))
    src = ts.save(tmp_path / "far.npz")
    out = tmp_path / "placed.npz"
    r = CliRunner().invoke(app, ["place", str(src), "--out", str(out), "--centroid-mm", "125,0,0",
                                 "--bowel-diameter-mm", "60"])
    assert r.exit_code == 0, r.output
    angle = math.degrees(math.acos(mean_rotation(ts["left"].rotations)[0, 0]))
    assert f"rotated {angle:.2f}°" in r.output
    assert "coverage of the standard configuration: before" in r.output and "radius 30 mm" in r.output
    got = load_taskspace(out)
    np.testing.assert_allclose(got["left"].centroid, [0.125, 0.0, 0.0], atol=1e-12)
    assert got.meta["placement"][0]["bowel_diameter_m"] == pytest.approx(0.06)
    r = CliRunner().invoke(app, ["place", str(src), "--out", str(out), "--roll-step-deg", "60"])
    assert r.exit_code == 0 and "roll about the axis searched for left: 2 rolls, 0..60°" in r.output, r.output
    assert load_taskspace(out).meta["placement"][0]["roll_search"]["left"]["roll_deg"] == pytest.approx([0, 60])
    r = CliRunner().invoke(app, ["place", str(src), "--out", str(out), "--roll-step-deg", "10", "--up-axis", "+z"])
    assert r.exit_code == 2 and "give up or roll_step, not both" in r.output
    r = CliRunner().invoke(app, ["place", str(src), "--out", str(out), "--instrument", "right", "--no-coverage"])
    assert r.exit_code == 2 and "no instrument 'right'" in r.output
    r = CliRunner().invoke(app, ["place", str(src), "--out", str(out), "--centroid-mm", "1,2"])
    assert r.exit_code == 2 and "--centroid-mm must be three" in r.output
    r = CliRunner().invoke(app, ["place", str(tmp_path / "nope.npz"), "--out", str(out)])
    assert r.exit_code == 2 and "no such task-space file" in r.output


def test_ingest_motive_place_and_refusals(tmp_path):
    """Motive path: --place moves the ingested task; --centroid/--up-axis alone were ignored before, now refused."""
    from cyclopt.cli import app

    r = CliRunner().invoke(app, ["synth", "mockup", "--out", str(tmp_path), "--seed", "2", "--duration", "10"])
    assert r.exit_code == 0, r.output
    base = ["ingest", "--motive", str(tmp_path / "take.csv"), "--ft", str(tmp_path / "ft.csv"),
            "--options", str(tmp_path / "ingest.json")]
    out = tmp_path / "placed.npz"
    r = CliRunner().invoke(app, base + ["--place", "--centroid", "118,0,0", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "kept" in r.output and "placement (transform from all" in r.output
    ts = load_taskspace(out)
    allp = np.concatenate([t.positions for t in ts.tracks.values()])
    np.testing.assert_allclose(allp.mean(axis=0), [0.118, 0.0, 0.0], atol=1e-12)
    assert "ingest" in ts.meta and ts.meta["placement"][0]["reference"] == "all"
    for extra, msg in ((["--centroid", "120,0,0"], "--centroid needs --view-axis"),
                       (["--up-axis", "+y"], "--up-axis needs --view-axis"),
                       (["--subsample", "3"], "--subsample: only for --jigsaws input")):
        r = CliRunner().invoke(app, base + extra + ["--out", str(tmp_path / "x.npz")])
        assert r.exit_code == 2 and msg in r.output, r.output


def test_roll_search_is_at_least_the_shortest_rotation_and_3_fold_symmetric():
    """Roll 0 is in the search, so it cannot do worse; the standard's triads repeat every 120°."""
    tr = placed_task(n=40, rng=5, spread_deg=5.0)
    P = tr.positions.copy()
    P[:, 1] = (P[:, 1] - P[:, 1].mean()) * 7.5  # elongated across the axis: the roll matters
    tr = Track(tr.times, P, tr.rotations, tr.forces)
    ts = moved(TaskSpace({"left": tr}), matrix_from_yaw_pitch_roll([0.4, 0.3, 0.2]), [0.0, 0.05, 0.0])
    fit = {"l_att": [0.02, 0.03], "l_entry": [0.04, 0.05], "method": "numpy"}
    _, plain = place_taskspace(ts, **fit)
    out, rep = place_taskspace(ts, roll_step=math.radians(30), **fit)
    table = rep.roll_search["left"]
    assert table["roll_deg"] == pytest.approx([0.0, 30.0, 60.0, 90.0])
    assert table["mean_coverage_pct"][0] == pytest.approx(plain.coverage_after["left"][0])
    assert rep.coverage_after["left"][0] == pytest.approx(max(table["mean_coverage_pct"]))
    assert rep.coverage_after["left"][0] >= plain.coverage_after["left"][0]
    assert max(table["mean_coverage_pct"]) > min(table["mean_coverage_pct"]) + 5  # not a flat table
    np.testing.assert_allclose(out["left"].centroid, [0.12, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rep.axis_after["left"], [1.0, 0.0, 0.0], atol=1e-12)
    assert "roll about the axis searched" in rep.summary() and "roll_search" in out.meta["placement"][0]
    # Symmetry (an independent check of the search range): rolling the placed task by 120° about
    # the axis through the target changes no coverage.
    a = 2 * math.pi / 3
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    c = np.array([0.12, 0.0, 0.0])
    turned = moved(out, Rx, c - Rx @ c)
    from cyclopt.workspace.placement import standard_coverage

    assert standard_coverage(turned["left"], scaffold_radius=0.035, **fit)[0] == pytest.approx(
        rep.coverage_after["left"][0])
    with pytest.raises(ValueError, match="not both"):
        place_taskspace(ts, up="+z", roll_step=0.1, coverage=False)
    # Off the axis the symmetry is lost: the whole turn is searched.
    _, rep = place_taskspace(ts, centroid=(0.12, 0.01, 0.0), roll_step=math.radians(90), coverage=False, **fit)
    assert rep.roll_search["left"]["roll_deg"] == pytest.approx([0.0, 90.0, 180.0, 270.0])


def _two_hands_apart(tmp_path, apart=0.09):
    """Two hands whose tasks sit ``apart`` m from each other (as on a da Vinci recording): one
    transform for both puts each half that distance off the scaffold axis, outside a 70 mm bowel."""
    left = placed_task(rng=11, centre=(0.12, 0.5 * apart, 0.0))
    right = placed_task(rng=12, centre=(0.12, -0.5 * apart, 0.0))
    return TaskSpace({"left": left, "right": right}).save(tmp_path / "two.npz")


def test_ingest_place_warns_when_one_transform_leaves_a_hand_outside(tmp_path):
    """Issue 28 item 4: --place pooled both hands under one transform without a word."""
    from cyclopt.cli import app

    src = _two_hands_apart(tmp_path)
    out = tmp_path / "placed.npz"
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--place", "--out", str(out)])
    assert r.exit_code == 0, r.output
    for hand in ("left", "right"):
        assert f"warning: one transform for all hands leaves {hand}'s task 45.0 mm off the scaffold axis" in r.output
    assert "--place-each" in r.output
    # hands close together: no warning
    near = TaskSpace({"left": placed_task(rng=11, centre=(0.12, 0.002, 0.0)),
                      "right": placed_task(rng=12, centre=(0.12, -0.002, 0.0))}).save(tmp_path / "near.npz")
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(near), "--place", "--out", str(out)])
    assert r.exit_code == 0 and "warning" not in r.output, r.output


def test_ingest_place_each_puts_every_hand_on_the_axis(tmp_path):
    from cyclopt.cli import app

    src = _two_hands_apart(tmp_path)
    out = tmp_path / "each.npz"
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--place-each", "--centroid", "115,0,0",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "placement (transform from each" in r.output and "warning" not in r.output
    got = load_taskspace(out)
    for hand in ("left", "right"):
        np.testing.assert_allclose(got[hand].centroid, [0.115, 0.0, 0.0], atol=1e-12)
    assert got.meta["placement"][0]["reference"] == "each"
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(src), "--place", "--place-each", "--out", str(out)])
    assert r.exit_code == 2 and "give --place or --place-each, not both" in r.output
