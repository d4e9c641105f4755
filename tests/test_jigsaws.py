"""The JIGSAWS kinematics reader, on files these tests write in that layout (no dataset shipped)."""

import numpy as np
import pytest
import scipy.linalg
from typer.testing import CliRunner

from cyclopt.data.errors import DataFormatError
from cyclopt.data.jigsaws import axis_permutation, parse_manipulators, read_jigsaws
from cyclopt.data.taskspace import load_taskspace
from cyclopt.rotations import random_rotations

# 1-based first column of each 19-column block, as the JIGSAWS readme lists them.
BLOCKS = {"mtml": 1, "mtmr": 20, "psm1": 39, "psm2": 58}


def jigsaws_frames(n, rng):
    """``(n, 76)`` frames: random positions (m) and rotations per block, velocities, gripper angle."""
    rng = np.random.default_rng(rng)
    a = rng.normal(size=(n, 76)) * 0.1
    truth = {}
    for name, c in BLOCKS.items():
        p = np.array([0.01, -0.03, 0.12]) + 0.02 * rng.normal(size=(n, 3))
        R = random_rotations(rng, n)
        a[:, c - 1:c + 2] = p
        a[:, c + 2:c + 11] = R.reshape(n, 9)  # row-major
        truth[name] = (p, R)
    return a, truth


def write_frames(path, a, fmt="%.8f"):
    np.savetxt(path, a, fmt=fmt, delimiter="    ")  # JIGSAWS: runs of spaces
    return path


@pytest.fixture
def recording(tmp_path):
    a, truth = jigsaws_frames(40, 1)
    return write_frames(tmp_path / "Suturing_B001.txt", a), a, truth


def test_positions_rotations_times_and_zero_loads(recording):
    path, _a, truth = recording
    ts = read_jigsaws(path, axis_column="+x")
    assert ts.instruments == ["left", "right"]
    for track, manip in (("left", "psm1"), ("right", "psm2")):
        t = ts[track]
        p, R = truth[manip]
        np.testing.assert_allclose(t.positions, p, atol=1e-8)
        np.testing.assert_allclose(t.rotations, R, atol=1e-7)
        np.testing.assert_allclose(t.times, np.arange(40) / 30.0)
        assert not t.forces.any() and not t.torques.any()
    assert "no force data" in ts.meta["loads"]
    j = ts.meta["jigsaws"]["instruments"]["left"]
    assert j["columns"] == [39, 57] and j["frames_read"] == 40 and j["rotations_orthonormalised"] == 0


@pytest.mark.parametrize("axis", ["+x", "-x", "+y", "-y", "+z", "-z"])
def test_axis_column_is_the_tip_x_axis(recording, axis):
    path, _, truth = recording
    ts = read_jigsaws(path, axis_column=axis, manipulators="psm1")
    R = truth["psm1"][1]
    k = "xyz".index(axis[1])
    sign = -1.0 if axis[0] == "-" else 1.0
    Rt = ts["left"].rotations
    np.testing.assert_allclose(Rt[:, :, 0], sign * R[:, :, k], atol=1e-7)
    np.testing.assert_allclose(np.linalg.det(Rt), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(axis_permutation(axis)), 1.0)


def test_choose_manipulators(recording):
    path, _, truth = recording
    ts = read_jigsaws(path, manipulators="psm2")
    assert ts.instruments == ["right"]
    ts = read_jigsaws(path, manipulators={"tool": "psm2", "cam": "mtml"})
    assert ts.instruments == ["tool", "cam"]
    np.testing.assert_allclose(ts["tool"].positions, truth["psm2"][0], atol=1e-8)
    np.testing.assert_allclose(ts["cam"].positions, truth["mtml"][0], atol=1e-8)
    assert parse_manipulators("left,right") == {"left": "psm1", "right": "psm2"}
    with pytest.raises(ValueError, match="unknown manipulator 'psm3'"):
        read_jigsaws(path, manipulators="psm3")
    with pytest.raises(ValueError, match="given twice"):
        parse_manipulators("a=psm1,a=psm2")


def test_subsample(recording):
    path, _, truth = recording
    ts = read_jigsaws(path, subsample=4)
    assert len(ts["left"]) == 10
    np.testing.assert_allclose(ts["left"].times, np.arange(0, 40, 4) / 30.0)
    np.testing.assert_allclose(ts["left"].positions, truth["psm1"][0][::4], atol=1e-8)
    assert ts.meta["rate_hz"] == pytest.approx(7.5)
    with pytest.raises(ValueError, match="subsample"):
        read_jigsaws(path, subsample=0)


def _lines(path):
    return path.read_text().splitlines()


def test_wrong_column_count_names_file_and_line(recording, tmp_path):
    path, _, _ = recording
    lines = _lines(path)
    lines.insert(3, "")  # a blank line is skipped but counted
    lines[7] = " ".join(lines[7].split()[:75])
    p = tmp_path / "short.txt"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=r"short\.txt, line 8: 75 columns, a JIGSAWS kinematics frame has 76"):
        read_jigsaws(p)


@pytest.mark.parametrize("cell, msg", [("abc", "'abc' is not a number"), ("nan", "'nan' is not finite"),
                                       ("-inf", "'-inf' is not finite")])
def test_bad_cell_names_line_and_column(recording, tmp_path, cell, msg):
    path, _, _ = recording
    lines = _lines(path)
    cells = lines[5].split()
    cells[44] = cell
    lines[5] = " ".join(cells)
    p = tmp_path / "bad.txt"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"bad\.txt, line 6: column 45: {msg}"):
        read_jigsaws(p)


def test_empty_file(tmp_path):
    p = tmp_path / "empty.txt"
    p.write_text("\n\n")
    with pytest.raises(DataFormatError, match="empty.txt: no data lines"):
        read_jigsaws(p)


def test_non_orthonormal_rotation_refused_or_projected(recording, tmp_path):
    _path, a, truth = recording
    a = a.copy()
    c = BLOCKS["psm1"] + 2  # 0-based first rotation column
    R_bad = truth["psm1"][1][9] * 1.05  # scaled: |RᵀR − I| ≈ 0.1
    a[9, c:c + 9] = R_bad.reshape(9)
    p = write_frames(tmp_path / "skew.txt", a)
    with pytest.raises(DataFormatError,
                       match=r"skew\.txt, line 10: psm1 \(columns 42-50\): rotation is not orthonormal"):
        read_jigsaws(p, bad_rotations="refuse")
    ts = read_jigsaws(p, axis_column="+x")
    info = ts.meta["jigsaws"]["instruments"]["left"]
    assert info["rotations_orthonormalised"] == 1 and info["max_rotation_deviation"] > 0.05
    # Independent reference: the orthogonal polar factor is the nearest rotation.
    u, _ = scipy.linalg.polar(R_bad)
    np.testing.assert_allclose(ts["left"].rotations[9], u, atol=1e-9)
    assert ts.meta["jigsaws"]["instruments"]["right"]["rotations_orthonormalised"] == 0


def test_reflection_always_refused(recording, tmp_path):
    _path, a, truth = recording
    a = a.copy()
    c = BLOCKS["psm2"] + 2
    a[2, c:c + 9] = (-truth["psm2"][1][2]).reshape(9)
    p = write_frames(tmp_path / "mirror.txt", a)
    with pytest.raises(DataFormatError, match=r"mirror\.txt, line 3: psm2 .*determinant -1"):
        read_jigsaws(p)


def test_six_digit_file_reads(tmp_path):
    """JIGSAWS-like precision (%.6f) is within the default tolerance."""
    a, truth = jigsaws_frames(20, 5)
    p = write_frames(tmp_path / "six.txt", a, fmt="%.6f")
    ts = read_jigsaws(p, axis_column="+x")
    assert ts.meta["jigsaws"]["instruments"]["left"]["rotations_orthonormalised"] == 0
    np.testing.assert_allclose(ts["left"].rotations, truth["psm1"][1], atol=5e-6)


def test_cli_ingest_jigsaws(recording, tmp_path):
    from cyclopt.cli import app

    path, _, truth = recording
    out = tmp_path / "task.npz"
    r = CliRunner().invoke(app, ["ingest", "--jigsaws", str(path), "--manipulators", "psm1", "--axis-column", "-y",
                                 "--subsample", "2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "none in JIGSAWS: zeros" in r.output and "not in the scaffold frame S" in r.output
    ts = load_taskspace(out)
    assert ts.instruments == ["left"] and len(ts["left"]) == 20
    np.testing.assert_allclose(ts["left"].rotations[:, :, 0], -truth["psm1"][1][::2, :, 1], atol=1e-7)
    # Options of another input path are refused, not ignored.
    r = CliRunner().invoke(app, ["ingest", "--jigsaws", str(path), "--cutoff", "10", "--out", str(out)])
    assert r.exit_code == 2 and "--cutoff: only for --motive input" in r.output
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(out), "--subsample", "2", "--out", str(out)])
    assert r.exit_code == 2 and "--subsample: only for --jigsaws input" in r.output
    r = CliRunner().invoke(app, ["ingest", "--jigsaws", str(path), "--axis-column", "w", "--out", str(out)])
    assert r.exit_code == 2 and "axis_column must be one of" in r.output


def test_cli_ingest_jigsaws_place(recording, tmp_path):
    from cyclopt.cli import app

    path, _, _ = recording
    out = tmp_path / "placed.npz"
    r = CliRunner().invoke(app, ["ingest", "--jigsaws", str(path), "--place", "--centroid", "115,0,0",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "placement" in r.output and "coverage of the standard configuration" in r.output
    ts = load_taskspace(out)
    allp = np.concatenate([t.positions for t in ts.tracks.values()])
    np.testing.assert_allclose(allp.mean(axis=0), [0.115, 0.0, 0.0], atol=1e-12)
    assert ts.meta["frame"] == "S" and len(ts.meta["placement"]) == 1


def esd_in_jigsaws_layout(path, camera_ypr=(2.0, -0.6, 1.1), camera_offset=(0.02, -0.05, 0.15)):
    """The synthetic ESD task (legacy generator, seed 0, 120 Hz → 30 Hz, loads dropped) written in the JIGSAWS
    layout in a made-up camera frame; returns ``(path, {track: original Track at 30 Hz})``."""
    from cyclopt.data.synth import default_taskspace
    from cyclopt.data.taskspace import Track
    from cyclopt.rotations import matrix_from_yaw_pitch_roll

    ts = default_taskspace(0, preset="esd-legacy")  # the task docs/data.md's placement numbers were measured on
    n = min(len(t) for t in ts.tracks.values())
    idx = np.arange(0, n, 4)
    Q0, t0 = matrix_from_yaw_pitch_roll(list(camera_ypr)), np.asarray(camera_offset)
    P = axis_permutation("+z")
    a = np.zeros((len(idx), 76))
    orig = {}
    for name, c in (("left", 39), ("right", 58)):
        tr = ts[name]
        a[:, c - 1:c + 2] = tr.positions[idx] @ Q0.T + t0
        a[:, c + 2:c + 11] = (Q0 @ tr.rotations[idx] @ P.T).reshape(-1, 9)
        orig[name] = Track(tr.times[idx], tr.positions[idx], tr.rotations[idx], np.zeros((len(idx), 3)))
    np.savetxt(path, a, fmt="%.6f", delimiter="    ")
    return path, orig


def test_esd_roundtrip_geometry(tmp_path):
    """Camera frame → read → place: the task comes back rigidly (distances, relative rotations kept)."""
    from cyclopt.workspace.placement import place_taskspace

    path, orig = esd_in_jigsaws_layout(tmp_path / "esd.txt")
    ts = read_jigsaws(path)
    placed, _rep = place_taskspace(ts, coverage=False)
    for k in ("left", "right"):
        a, b = orig[k], placed[k]
        np.testing.assert_allclose(np.linalg.norm(b.positions - b.positions[0], axis=1),
                                   np.linalg.norm(a.positions - a.positions[0], axis=1), atol=1e-5)
        np.testing.assert_allclose(np.einsum("ji,njk->nik", b.rotations[0], b.rotations),
                                   np.einsum("ji,njk->nik", a.rotations[0], a.rotations), atol=1e-5)
    allp = np.concatenate([placed[k].positions for k in placed.tracks])
    np.testing.assert_allclose(allp.mean(axis=0), [0.12, 0.0, 0.0], atol=1e-12)


@pytest.mark.slow
def test_esd_roundtrip_coverage(tmp_path):
    """The numbers in docs/data.md (placement section): ``pytest -m slow -s tests/test_jigsaws.py -k coverage``."""
    from cyclopt.workspace.placement import place_taskspace, standard_coverage

    path, orig = esd_in_jigsaws_layout(tmp_path / "esd.txt")
    ts = read_jigsaws(path)
    _pooled, rp = place_taskspace(ts)
    _each, re_ = place_taskspace(ts, each=True)
    _, rr = place_taskspace(ts, each=True, roll_step=np.radians(10))
    for k in ("left", "right"):
        print(f"{k}: each, roll searched in 10° steps: {rr.coverage_after[k][0]:.1f} % at "
              f"{rr.roll_search[k]['chosen_roll_deg']:.0f}° (range {min(rr.roll_search[k]['mean_coverage_pct']):.1f}"
              f"..{max(rr.roll_search[k]['mean_coverage_pct']):.1f} %)")
        assert rr.coverage_after[k][0] >= re_.coverage_after[k][0] - 1e-9
    for k in ("left", "right"):
        o = standard_coverage(orig[k], scaffold_radius=0.035)[0]
        print(f"{k}: original {o:.1f} %, camera frame {rp.coverage_before[k][0]}, pooled "
              f"{rp.coverage_after[k][0]:.1f} % (rotated {rp.rotation_deg(k):.1f}°), "
              f"each {re_.coverage_after[k][0]:.1f} %")
        assert rp.coverage_before[k][0] is None and rp.coverage_after[k][0] > 0


def test_cli_ingest_jigsaws_registration(recording, tmp_path):
    """--view-axis/--up-axis/--centroid are honoured for JIGSAWS input (the same registration as Motive's)."""
    from cyclopt.cli import app
    from cyclopt.data.processing import registration_from_view

    path, _, truth = recording
    out = tmp_path / "reg.npz"
    r = CliRunner().invoke(app, ["ingest", "--jigsaws", str(path), "--view-axis", "+z", "--up-axis", "-y",
                                 "--centroid", "110,0,0", "--out", str(out)])
    assert r.exit_code == 0, r.output
    ts = load_taskspace(out)
    allp = np.concatenate([truth["psm1"][0], truth["psm2"][0]])
    reg = registration_from_view("+z", allp.mean(axis=0), [0.11, 0.0, 0.0], "-y")
    np.testing.assert_allclose(ts["left"].positions, reg.points(truth["psm1"][0]), atol=1e-8)
    assert ts.meta["registration"]["method"] == "view-axis" and ts.meta["frame"] == "S"


def test_an_implausible_position_is_refused_like_the_motive_reader(recording, tmp_path):
    """1e308 m used to be accepted (and placed at ~1e307 m); the Motive reader's 100 m limit applies."""
    from cyclopt.data.checks import MAX_COORDINATE_M

    _, a, _ = recording
    a = a.copy()
    a[4, BLOCKS["psm2"] - 1 + 1] = 1e308
    p = write_frames(tmp_path / "far.txt", a, fmt="%.8g")
    with pytest.raises(DataFormatError, match=rf"far\.txt, line 5: psm2 column 59: position 1e\+308 m is beyond "
                                              rf"any plausible workspace \({MAX_COORDINATE_M:g} m"):
        read_jigsaws(p)


def test_a_binary_file_given_to_ingest_jigsaws_is_named(tmp_path):
    from cyclopt.cli import app

    p = tmp_path / "kinematics.txt"
    p.write_bytes(b"0.1 0.2\n\x82\x83\xff binary\n")
    r = CliRunner().invoke(app, ["ingest", "--jigsaws", str(p), "--out", str(tmp_path / "t.npz")])
    assert r.exit_code == 2, r.output
    assert f"{p}, line 2: not UTF-8 text (byte 0x82 at offset 8)" in r.output
    assert not (tmp_path / "t.npz").exists()
