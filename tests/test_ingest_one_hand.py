"""One-instrument recordings, any rigid-body names, and registration to a tracked reference body.

The take is written here (Motive 1.21 layout, 131 Hz, bodies 'RH Tool' and 'Reference', as the
issue describes the seed's raw take) from a known scene: the tool's tip poses in S and the
reference body's pose in the tracker's world, so the ingested task can be checked exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.data.motive import MotiveBody, write_motive
from cyclopt.data.pipeline import IngestOptions, ingest
from cyclopt.data.processing import registration_from_reference
from cyclopt.data.taskspace import load_taskspace
from cyclopt.rotations import matrix_from_quaternion, quaternion_from_matrix, rot_x, rot_y, rot_z

R_REF = rot_z(0.4) @ rot_x(-1.2)          # the reference body in the world (Y up)
P_REF = np.array([0.25, 1.1, -0.4])       # m
OFFSET = np.array([0.01, -0.02, 0.05])    # S's origin in the reference body's frame, m
R_OFF = rot_y(0.3)                         # S's axes in the reference body's frame
Q_OFF = quaternion_from_matrix(R_OFF)


def _scene(n=200, rate=131.0):
    """Tip poses in S and the world poses of 'RH Tool' and 'Reference' that produce them."""
    t = np.arange(n) / rate
    p_s = np.column_stack([0.12 + 0.01 * np.sin(t), 0.005 * np.cos(2 * t), -0.004 + 0.002 * t])
    R_s = np.stack([rot_z(0.2 * np.sin(k / 30)) @ rot_y(0.1) for k in range(n)])
    R_wb = R_REF @ R_OFF
    p_w = (p_s @ R_OFF.T + OFFSET) @ R_REF.T + P_REF
    R_w = R_wb @ R_s
    tool = MotiveBody("RH Tool", p_w, quaternion_from_matrix(R_w))
    ref = MotiveBody("Reference", np.tile(P_REF, (n, 1)), np.tile(quaternion_from_matrix(R_REF), (n, 1)))
    return t, p_s, R_s, [tool, ref]


@pytest.fixture()
def take(tmp_path):
    t, p_s, R_s, bodies = _scene()
    path = write_motive(tmp_path / "raw take.csv", t, bodies, version="1.21", length_unit="Millimeters")
    return path, p_s, R_s


def test_registration_from_reference_places_s_in_the_body_frame():
    reg = registration_from_reference("Ref", P_REF[None], quaternion_from_matrix(R_REF)[None], OFFSET, Q_OFF)
    # S's origin is the body-frame point OFFSET; S's x axis is R_OFF e_x in the body frame.
    origin_w = R_REF @ OFFSET + P_REF
    assert np.allclose(reg.points(origin_w), 0.0, atol=1e-12)
    x_w = R_REF @ R_OFF[:, 0]
    assert np.allclose(reg.vectors(x_w), [1.0, 0.0, 0.0], atol=1e-12)
    assert reg.params["body_motion_max_m"] == 0.0 and reg.params["samples"] == 1
    with pytest.raises(ValueError, match="never tracked"):
        registration_from_reference("Ref", np.full((2, 3), np.nan), np.full((2, 4), np.nan))


def test_reference_motion_is_reported():
    rng = np.random.default_rng(0)
    P = P_REF + 1e-3 * rng.normal(size=(50, 3))
    q = np.tile(quaternion_from_matrix(R_REF), (50, 1))
    q[7] = quaternion_from_matrix(R_REF @ rot_x(np.radians(2.0)))
    reg = registration_from_reference("Ref", P, q)
    assert 1e-3 < reg.params["body_motion_max_m"] < 5e-3
    assert reg.params["body_rotation_max_deg"] == pytest.approx(2.0, abs=0.1)


def test_cli_one_instrument_with_spaces_and_reference(tmp_path, take):
    path, p_s, R_s = take
    out = tmp_path / "task.npz"
    r = CliRunner().invoke(app, ["ingest", "--motive", str(path), "--rigid-body", "right=RH Tool",
                                 "--register-to", "Reference", "--reference-offset-mm",
                                 ",".join(f"{1e3 * v:g}" for v in OFFSET),
                                 "--reference-rotation", ",".join(f"{v:.15g}" for v in Q_OFF), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "reference body 'Reference'" in r.output and "right" in r.output
    ts = load_taskspace(out)
    assert ts.instruments == ["right"] and ts.meta["registration"]["method"] == "reference body"
    tr = ts["right"]
    assert len(tr) == len(p_s)
    # mm with 3 decimals in the file: 1 µm; rotations from 6-decimal quaternions.
    assert np.abs(tr.positions - p_s).max() < 5e-6
    assert np.abs(tr.rotations - R_s).max() < 1e-5
    assert not tr.forces.any() and ts.meta["ingest"]["instruments"]["right"]["loads"] == "not measured: zeros"
    # The npz round trip keeps the one track.
    again = load_taskspace(ts.save(tmp_path / "again.npz"))
    assert again.instruments == ["right"] and np.array_equal(again["right"].positions, tr.positions)


def test_place_one_instrument(tmp_path, take):
    path, _, _ = take
    out = tmp_path / "task.npz"
    r = CliRunner().invoke(app, ["ingest", "--motive", str(path), "--rigid-body", "right=RH Tool",
                                 "--register-to", "Reference", "--out", str(out)])
    assert r.exit_code == 0, r.output
    placed = tmp_path / "placed.npz"
    r = CliRunner().invoke(app, ["place", str(out), "--out", str(placed), "--no-coverage"])
    assert r.exit_code == 0, r.output
    ts = load_taskspace(placed)
    assert ts.instruments == ["right"] and ts.meta["frame"] == "S"
    assert np.allclose(ts["right"].positions.mean(axis=0), [0.12, 0.0, 0.0], atol=1e-9)
    r = CliRunner().invoke(app, ["place", str(out), "--out", str(placed), "--instrument", "left", "--no-coverage"])
    assert r.exit_code == 2 and "left" in r.output


def test_old_flags_with_spaces_and_one_side(tmp_path, take):
    path, p_s, _ = take
    out = tmp_path / "t.npz"
    r = CliRunner().invoke(app, ["ingest", "--motive", str(path), "--rigid-body-left", "RH Tool", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "note: no registration" in r.output
    ts = load_taskspace(out)
    assert ts.instruments == ["left"] and ts.meta["ingest"]["instruments"]["left"]["rigid_body"] == "RH Tool"
    # No registration: the tips stay in Motive's world (mm → m).
    world = (p_s @ R_OFF.T + OFFSET) @ R_REF.T + P_REF
    assert np.abs(ts["left"].positions - world).max() < 5e-6


def test_pipeline_one_instrument_with_its_load_cell_and_reference(take):
    path, p_s, _ = take
    opts = IngestOptions.model_validate({
        "instruments": {"right": {"rigid_body": "RH Tool"}},
        "registration": {"reference": "Reference", "reference_offset": OFFSET.tolist(),
                         "reference_rotation": Q_OFF.tolist()}})
    ts = ingest(path, None, opts)
    assert ts.instruments == ["right"] and np.abs(ts["right"].positions - p_s).max() < 5e-6
    with pytest.raises(ValueError, match="one of rotation\\+translation, view_axis or reference"):
        ingest(path, None, IngestOptions.model_validate({
            "instruments": {"right": {"rigid_body": "RH Tool"}},
            "registration": {"reference": "Reference", "view_axis": "+x"}}))


@pytest.mark.parametrize("args, pattern", [
    (["--rigid-body", "RH Tool"], "SIDE=NAME"),
    (["--rigid-body", "middle=RH Tool"], "SIDE=NAME"),
    (["--rigid-body", "right="], "SIDE=NAME"),
    (["--rigid-body", "right=RH Tool", "--rigid-body", "right=X"], "given twice"),
    (["--rigid-body", "right=RH Tool", "--rigid-body-right", "X"], "disagree"),
    (["--rigid-body", "right=RH Tool", "--reference-offset-mm", "1,2,3"], "needs --register-to"),
    (["--rigid-body", "right=RH Tool", "--register-to", "Nope"], "no rigid body named 'Nope'"),
    (["--rigid-body", "right=RH Tool", "--register-to", "Reference", "--view-axis", "-z"], "not both"),
    (["--rigid-body", "right=RH Tool", "--register-to", "Reference", "--reference-rotation", "1,0,0"],
     "four comma-separated"),
    (["--rigid-body", "right=RH Tool", "--register-to", "Reference", "--reference-rotation", "3,0,0,0"],
     "not a unit quaternion"),
    (["--rigid-body", "right=RH Tool", "--ft", "ft.csv"], "load cell .* on the left instrument, which is not ingested"),
    (["--rigid-body", "right=RH Tool", "--load-cell-on", "middle"], "--load-cell-on must be left or right"),
    (["--rigid-body", "left=Nope"], "no rigid body named 'Nope'; the file has: 'RH Tool', 'Reference'"),
])
def test_cli_refusals(tmp_path, take, args, pattern):
    import re

    path, _, _ = take
    r = CliRunner().invoke(app, ["ingest", "--motive", str(path), *args, "--out", str(tmp_path / "x.npz")])
    assert r.exit_code == 2, r.output
    assert re.search(pattern, r.output), r.output
    assert "Traceback" not in r.output and not (tmp_path / "x.npz").exists()


def test_rotation_matrices_stay_rotations(take):
    # The registration composes the body's mean rotation with the offset rotation: still proper.
    path, _, _ = take
    ts = ingest(path, None, {"instruments": {"right": {"rigid_body": "RH Tool"}},
                             "registration": {"reference": "Reference", "reference_rotation": list(Q_OFF)}})
    R = np.asarray(ts.meta["registration"]["rotation"])
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(R, (R_REF @ R_OFF).T, atol=1e-5)
    assert np.allclose(matrix_from_quaternion(Q_OFF), R_OFF)


@pytest.mark.slow
def test_place_one_instrument_with_standard_coverage(take):
    """The coverage fit before/after placement runs on a one-track task (about 2 min on 2 cores: numba)."""
    from cyclopt.workspace.placement import place_taskspace

    path, _, _ = take
    ts = ingest(path, None, {"instruments": {"right": {"rigid_body": "RH Tool"}},
                             "registration": {"reference": "Reference"}})
    placed, report = place_taskspace(ts)
    assert placed.instruments == ["right"]
    assert "right: coverage of the standard configuration" in report.summary()


@pytest.mark.parametrize("version", ["1.1", "1.2", "1.21", "1.22", "1.23", "1.24", "1.25"])
def test_cli_reads_every_motive_version(tmp_path, version):
    """`cyclopt ingest --motive` on a one-instrument take of each format version, names with spaces."""
    t, p_s, _, bodies = _scene(60)
    unit = "Meters" if version == "1.1" else "Millimeters"
    path = write_motive(tmp_path / f"take {version}.csv", t, bodies, version=version, length_unit=unit,
                        timecode=version == "1.24")
    out = tmp_path / "task.npz"
    r = CliRunner().invoke(app, ["ingest", "--motive", str(path), "--rigid-body", "right=RH Tool",
                                 "--register-to", "Reference", "--reference-offset-mm",
                                 ",".join(f"{1e3 * v:g}" for v in OFFSET),
                                 "--reference-rotation", ",".join(f"{v:.15g}" for v in Q_OFF), "--out", str(out)])
    assert r.exit_code == 0, r.output
    ts = load_taskspace(out)
    assert ts.instruments == ["right"] and ts.meta["tracker"]["format_version"] == version
    assert np.abs(ts["right"].positions - p_s).max() < 5e-6
