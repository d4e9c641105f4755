"""The reference implementation's TP_TYPE 1/2/3 task-space files, written here from the format
(``../shared/seed/reference-implementation.md``), read into S and SI, and written back."""

from __future__ import annotations

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.data.errors import DataFormatError
from cyclopt.data.reference_taskspace import read_reference_taskspace, write_reference_taskspace
from cyclopt.data.taskspace import TaskSpace, Track, load_taskspace
from cyclopt.rotations import rot_x, rot_y, rot_z

L_S = 0.06  # the reference's scaffold length, m


def _samples(n=25, seed=0):
    """Tip positions (mm, base frame: in front of the scaffold, x > 0), angles (rad), forces (N)."""
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.uniform(5, 36, n), rng.uniform(-20, 20, n), rng.uniform(-15, 15, n)])
    ang = np.column_stack([rng.uniform(-0.2, 0.3, n), rng.uniform(-0.8, -0.6, n)])  # alpha_y, alpha_z
    f = rng.normal(scale=[0.8, 0.3, 0.6], size=(n, 3))
    return p, ang, f


def _write(path, tp, rows, header=None):
    text = (header or f"TP_TYPE {tp}") + "\n" + "\n".join(" ".join(f"{v:.10g}" for v in r) for r in rows) + "\n"
    path.write_text(text)
    return path


@pytest.mark.parametrize("tp", [1, 2, 3])
def test_each_tp_type(tmp_path, tp):
    p, ang, f = _samples()
    rows = np.column_stack([p] + ([ang] if tp >= 2 else []) + ([f] if tp == 3 else []))
    ts = read_reference_taskspace(_write(tmp_path / "task.txt", tp, rows), L_S, instrument="right")
    assert ts.instruments == ["right"]
    tr = ts["right"]
    # x_S = x + L_s, in metres; y and z unchanged.
    assert np.allclose(tr.positions, p * 1e-3 + [L_S, 0, 0], atol=1e-12)
    if tp == 1:
        assert np.array_equal(tr.rotations, np.tile(np.eye(3), (len(p), 1, 1)))
        assert "identity" in ts.meta["reference_format"]["orientation"]
    else:
        # R = R_z(α_z) R_y(α_y): its x column is the tool direction, our tip frame's x (the tool axis).
        for k in (0, 7):
            ay, az = ang[k]
            assert np.allclose(tr.rotations[k], rot_z(az) @ rot_y(ay), atol=1e-12)
            d = [math.cos(az) * math.cos(ay), math.sin(az) * math.cos(ay), -math.sin(ay)]
            assert np.allclose(tr.rotations[k][:, 0], d, atol=1e-12)
    if tp == 3:
        assert np.allclose(tr.forces, f, atol=1e-9)  # the tip force in the base frame = in S (same axes)
    else:
        assert not tr.forces.any() and "not in the file" in ts.meta["reference_format"]["loads"]
    assert not tr.torques.any() and np.array_equal(tr.times, np.arange(len(p)))
    assert ts.meta["reference_format"]["tp_type"] == tp and ts.meta["frame"] == "S"


def test_left_tool_direction_points_left_of_the_axis(tmp_path):
    # The facts' left tool has a yaw of about -40°: its direction has a -y component.
    ts = read_reference_taskspace(_write(tmp_path / "l.txt", 2, [[20, -10, 0, 0.0, math.radians(-40)]]), L_S)
    d = ts["left"].rotations[0][:, 0]
    assert d[1] < 0 and math.degrees(math.atan2(d[1], d[0])) == pytest.approx(-40)


@pytest.mark.parametrize("tp", [1, 2, 3])
def test_round_trip(tmp_path, tp):
    p, ang, f = _samples(seed=tp)
    R = np.stack([rot_z(az) @ rot_y(ay) for ay, az in ang]) if tp >= 2 else np.tile(np.eye(3), (len(p), 1, 1))
    ts = TaskSpace({"left": Track(np.arange(len(p), dtype=float), p * 1e-3 + [L_S, 0, 0], R,
                                  f if tp == 3 else np.zeros_like(f))})
    path = write_reference_taskspace(tmp_path / "w.txt", ts, tp, L_S)
    assert path.read_text().startswith(f"TP_TYPE {tp}\n")
    back = read_reference_taskspace(path, L_S)["left"]
    assert np.allclose(back.positions, ts["left"].positions, atol=1e-15)
    assert np.allclose(back.rotations, R, atol=1e-14)
    assert np.allclose(back.forces, ts["left"].forces, atol=1e-15)


def test_writer_refuses_what_the_format_cannot_hold(tmp_path):
    p, ang, f = _samples(5)
    R = np.stack([rot_z(az) @ rot_y(ay) @ rot_x(0.3) for ay, az in ang])  # with a roll
    ts = TaskSpace({"left": Track(np.arange(5.0), p * 1e-3, R, f)})
    with pytest.raises(ValueError, match="roll about the tool direction"):
        write_reference_taskspace(tmp_path / "w.txt", ts, 3, L_S)
    with pytest.raises(ValueError, match="forces"):
        write_reference_taskspace(tmp_path / "w.txt", ts, 2, L_S, lossy=False)
    # lossy: the direction survives, the roll does not.
    back = read_reference_taskspace(write_reference_taskspace(tmp_path / "w.txt", ts, 2, L_S, lossy=True),
                                    L_S)["left"]
    assert np.allclose(back.rotations[:, :, 0], R[:, :, 0], atol=1e-14) and not back.forces.any()
    two = TaskSpace({"left": ts["left"], "right": ts["left"]})
    with pytest.raises(ValueError, match="name the instrument"):
        write_reference_taskspace(tmp_path / "w.txt", two, 1, L_S, lossy=True)


@pytest.mark.parametrize("text, line, pattern", [
    ("TP_TYPE 4\n1 2 3\n", 1, "expected 'TP_TYPE 1', 'TP_TYPE 2' or 'TP_TYPE 3', got 'TP_TYPE 4'"),
    ("1 2 3\n4 5 6\n", 1, "expected 'TP_TYPE 1'"),
    ("TP_TYPE\n1 2 3\n", 1, "expected 'TP_TYPE 1'"),
    ("", 1, "empty file"),
    ("TP_TYPE 2\n20 1 2 0.1 0.2\n21 1 2 0.1\n", 3, r"TP_TYPE 2 lines hold 5 numbers \(x y z alpha_y alpha_z\), this one 4"),
    ("TP_TYPE 1\n20 1 2\n\n21 1 2 3\n", 4, "hold 3 numbers"),
    ("TP_TYPE 3\n20 1 2 0.1 0.2 0 0 -0.1\n20 1 2 0.1 0.2 0 abc -0.1\n", 3, r"column 7 \(f_y \(N\)\): 'abc' is not a number"),
    ("TP_TYPE 2\n20 1 2 0.1 nan\n", 2, r"column 5 \(alpha_z \(rad\)\): 'nan' is not a finite number"),
    ("TP_TYPE 2\n20 1 2 10 40\n", 2, "degrees where radians belong"),
    ("TP_TYPE 3\n20 1 2 0 0 0 0 -2e4\n", 2, "beyond 10 kN"),
    ("TP_TYPE 1\n2e5 0 0\n", 2, "beyond any scaffold"),
    ("TP_TYPE 1\n", 2, "no samples"),
    ("TP_TYPE 1\n0.02 0.001 0\n0.021 0.002 0.001\n", 2, "look like metres"),
])
def test_malformed_files_name_the_line(tmp_path, text, line, pattern):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=pattern) as e:
        read_reference_taskspace(path, L_S)
    assert e.value.line == line and "bad.txt" in str(e.value)


def test_tips_at_one_point_are_read_and_the_seed_model_reads_the_same_numbers(tmp_path):
    # A tilt grid about one pose: no extent, so nothing says metres; both readers share one parser.
    from cyclopt.seedmodel import read_task_file

    path = tmp_path / "tilts.txt"
    path.write_text("TP_TYPE 2\n20 1 2 0.1 0.2\n20 1 2 -0.3 0.4\n")
    ts = read_reference_taskspace(path, L_S)
    raw = read_task_file(path)
    assert len(ts["left"].positions) == 2 == len(raw)
    assert np.allclose(ts["left"].positions - [L_S, 0, 0], raw.positions, rtol=0, atol=1e-15)
    assert raw.angles.tolist() == [[0.1, 0.2], [-0.3, 0.4]]


def test_scaffold_length_in_metres():
    with pytest.raises(ValueError, match="millimetres given as metres"):
        read_reference_taskspace("unused.txt", 60.0)


def test_cli_from_reference(tmp_path):
    p, ang, f = _samples()
    src = _write(tmp_path / "right.txt", 3, np.column_stack([p, ang, f]))
    out = tmp_path / "task.npz"
    r = CliRunner().invoke(app, ["ingest", "--from-reference", str(src), "--scaffold-length-mm", "60",
                                 "--instrument", "right", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "TP_TYPE 3" in r.output and "as the right instrument" in r.output
    ts = load_taskspace(out)
    assert ts.instruments == ["right"] and np.allclose(ts["right"].positions, p * 1e-3 + [0.06, 0, 0])
    assert np.allclose(ts["right"].forces, f, atol=1e-9)


@pytest.mark.parametrize("args, pattern", [
    (["--from-reference", "F"], "needs --scaffold-length-mm"),
    (["--from-reference", "F", "--scaffold-length-mm", "60", "--instrument", "middle"], "left or right"),
    (["--from-reference", "F", "--scaffold-length-mm", "60", "--ft", "ft.csv"], "only for --motive"),
    (["--from-reference", "F", "--scaffold-length-mm", "60", "--motive", "m.csv"], "give one of"),
    (["--from-csv", "F", "--scaffold-length-mm", "60"], "only for --from-reference"),
    (["--from-reference", "BAD", "--scaffold-length-mm", "60"], "line 1: expected 'TP_TYPE 1'"),
    (["--from-reference", "F", "--scaffold-length-mm", "60000"], "a scaffold length in mm, in (0, 1000]"),
    (["--from-reference", "F", "--scaffold-length-mm", "nan"], "a scaffold length in mm"),
])
def test_cli_from_reference_refusals(tmp_path, args, pattern):
    good = _write(tmp_path / "F", 1, [[20, 1, 2], [25, 3, 4]])
    bad = tmp_path / "BAD"
    bad.write_text("TP_TYPE 9\n")
    args = [str(good) if a == "F" else str(bad) if a == "BAD" else a for a in args]
    r = CliRunner().invoke(app, ["ingest", *args, "--out", str(tmp_path / "o.npz")])
    assert r.exit_code == 2, r.output
    assert pattern in r.output and "Traceback" not in r.output and not (tmp_path / "o.npz").exists()
