"""Motive CSV exports of every format version the reader accepts, written here from the format.

Each export is produced by ``write_motive(version=...)`` (with or without rigid-body markers,
markers, a TimeCode column) or edited from one to a variant the writer does not make; the
reader must give back the same poses, in SI, whatever the layout. See docs/data.md ("Motive
CSV: the versions") for where each layout detail comes from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cyclopt.data.errors import DataFormatError
from cyclopt.data.motive import MOTIVE_VERSIONS, MotiveBody, read_motive, write_motive

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "realdata" / "motive-export"


def _bodies(n=30, seed=0, names=("RH Tool", "Reference")):
    rng = np.random.default_rng(seed)
    out = []
    for k, name in enumerate(names):
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q *= np.sign(q[:, :1])
        p = np.array([0.1 * k, 1.0, -0.5]) + 0.01 * rng.normal(size=(n, 3))
        p[3 + k] = np.nan  # one occluded sample each
        out.append(MotiveBody(name, p, q))
    return out


def _check(take, bodies, n, unit_tol=1e-6):
    assert len(take) == n
    for b in bodies:
        rb = take.rigid_body(b.name)
        ok = np.isfinite(b.positions).all(axis=1)
        assert np.array_equal(rb.valid, ok)
        assert np.allclose(rb.positions[ok], b.positions[ok], atol=unit_tol)
        assert np.allclose(rb.quaternions[ok], b.quaternions[ok], atol=2e-6)
        assert rb.mean_marker_error is not None and np.allclose(rb.mean_marker_error[ok], 2e-4, atol=unit_tol)


@pytest.mark.parametrize("version", sorted(MOTIVE_VERSIONS))
@pytest.mark.parametrize("unit", ["Meters", "Millimeters"])
def test_every_version_reads_back(tmp_path, version, unit):
    n, bodies = 30, _bodies()
    t = np.arange(n) / 131.0
    p = write_motive(tmp_path / "take.csv", t, bodies, version=version, length_unit=unit, frames=np.arange(n) + 7)
    lines = p.read_text().splitlines()
    prof = MOTIVE_VERSIONS[version]
    # The layout is what the version writes: labels or not, Parent row or not, the time label.
    assert lines[2].startswith(",Type," if prof.labels else ",,Rigid Body")
    assert (lines[5].startswith(",Parent,")) is prof.parent
    axis_row = lines[7 if prof.parent else 6]
    assert axis_row.startswith(f"Frame,{prof.time},")
    take = read_motive(p)
    assert take.header["Format Version"] == version and take.frame_rate == pytest.approx(131.0)
    assert take.frames[0] == 7 and take.first_data_line == (9 if prof.parent else 8)
    _check(take, bodies, n, 1e-6 if unit == "Meters" else 1e-3 * 1e-3)


@pytest.mark.parametrize("version", ["1.2", "1.21", "1.23", "1.25"])
def test_markers_rigid_body_markers_and_timecode(tmp_path, version):
    n, bodies = 25, _bodies(25, seed=1)
    rng = np.random.default_rng(2)
    rbm = {"RH Tool": bodies[0].positions[:, None, :] + 0.03 * rng.normal(size=(1, 3, 3))}
    mk = {"Unlabeled 1001": 1.5 + 0.01 * rng.normal(size=(n, 3)), "Phantom:Marker 2": np.full((n, 3), 0.2)}
    mk["Unlabeled 1001"][4:9] = np.nan
    t = np.arange(n) / 120
    p = write_motive(tmp_path / "take.csv", t, bodies, version=version, rigid_body_markers=rbm, markers=mk,
                     timecode=version == "1.25")
    text = p.read_text()
    assert "Rigid Body Marker" in text and "Marker Quality" in text and ("TimeCode" in text) is (version == "1.25")
    take = read_motive(p)
    _check(take, bodies, n)
    assert set(take.markers) == {"RH Tool:Marker1", "RH Tool:Marker2", "RH Tool:Marker3", *mk}
    assert take.marker_types["RH Tool:Marker1"] == "Rigid Body Marker" and take.marker_types["Unlabeled 1001"] == "Marker"
    assert np.allclose(take.markers["RH Tool:Marker2"][0], rbm["RH Tool"][0, 1], atol=1e-6)
    m = take.markers["Unlabeled 1001"]
    assert np.isnan(m[4:9]).all() and np.allclose(m[10], mk["Unlabeled 1001"][10], atol=1e-6)


def _lines(p):
    return p.read_bytes().decode().split("\r\n")


def _put(p, lines):
    p.write_bytes("\r\n".join(lines).encode())
    return p


def test_seed_like_121_take_one_instrument(tmp_path):
    """The seed's raw take as the issue describes it: 1.21, 131 Hz, 'RH Tool' and 'Reference', no labels, 'Time'."""
    n, bodies = 40, _bodies(40, seed=3)
    p = write_motive(tmp_path / "raw.csv", np.arange(n) / 131.0, bodies, version="1.21", length_unit="Millimeters")
    lines = _lines(p)
    assert lines[2].startswith(",,Rigid Body,") and lines[3].startswith(",,RH Tool,") and lines[6].startswith("Frame,Time,X")
    take = read_motive(p)
    assert list(take.rigid_bodies) == ["RH Tool", "Reference"] and take.frame_rate == pytest.approx(131.0)
    _check(take, bodies, n, 1e-6)


def test_header_variants_not_written_by_the_writer(tmp_path):
    n, bodies = 20, _bodies(20, seed=4)
    base = write_motive(tmp_path / "a.csv", np.arange(n) / 100, bodies)
    # 1.25-style labelled rows with a Parent row, written by hand from a 1.23 file.
    lines = _lines(base)
    lines.insert(5, ",Parent," + ",".join([""] * 16))
    lines[0] = lines[0].replace("1.23", "1.25")
    take = read_motive(_put(tmp_path / "b.csv", lines))
    _check(take, bodies, n)
    assert take.first_data_line == 9
    # Unlabelled rows with a Parent row (5 description rows).
    lines = _lines(base)
    lines.insert(5, ",," + ",".join(["RH Tool"] * 8 + ["Reference"] * 8))
    for k in (2, 3, 4):
        c = lines[k].split(",")
        lines[k] = ",".join(["", ""] + c[2:])
    _check(read_motive(_put(tmp_path / "c.csv", lines)), bodies, n)
    # Rigid bodies and their error column labelled 'Error Per Marker' with the axis cell 'Error'.
    lines = _lines(base)
    lines[5] = lines[5].replace("Mean Marker Error", "Error Per Marker")
    c = lines[6].split(",")
    c[9] = "Error"
    lines[6] = ",".join(c)
    _check(read_motive(_put(tmp_path / "d.csv", lines)), bodies, n)


def test_markers_only_export_without_rigid_bodies(tmp_path):
    n = 12
    mk = {"Wing:cmc": np.tile([0.1, 0.2, 0.3], (n, 1)), "Wing:elbow": np.tile([0.0, 0.5, 0.0], (n, 1))}
    p = write_motive(tmp_path / "m.csv", np.arange(n) / 30, [], markers=mk, version="1.21", length_unit="Millimeters")
    take = read_motive(p)
    assert take.rigid_bodies == {} and np.allclose(take.markers["Wing:cmc"], 0.1 * np.array([1, 2, 3]))
    with pytest.raises(DataFormatError, match="no rigid body named 'RH Tool'; the file has: none"):
        take.rigid_body("RH Tool")


@pytest.mark.parametrize("edit, line, pattern", [
    # A labelled file that lost its Type row: named at line 3, where it belongs (not at line 8).
    (lambda L: L.__delitem__(2), 3, r"missing header row ',Type,\.\.\.'"),
    # An unlabelled (1.21) file with a row missing: three description rows cannot be told apart.
    (lambda L: (L.__delitem__(4), L.__setitem__(2, L[2].replace(",Type,", ",,")),
                L.__setitem__(3, L[3].replace(",Name,", ",,"))), 3, "missing header row ',Type,...'.*there are 3"),
    (lambda L: L.__setitem__(3, "Name,RH Tool"), 4, "unexpected header row starting with 'Name'"),
    (lambda L: L.__setitem__(6, L[6].replace("Frame,Time (Seconds)", "Frame,Seconds")), 7, "expected 'Frame,Time"),
    (lambda L: L.__setitem__(2, L[2].replace("Rigid Body", "Rigid Bdy")), 3, "asset types"),
    (lambda L: L.__setitem__(0, L[0].replace("1.23", "1.3")), 1, "version '1.3' is not supported"),
    (lambda L: L.__setitem__(5, ",,Rotation,Rotation"), 7, "lacks Rotation/Position"),
])
def test_malformed_headers_name_the_line(tmp_path, edit, line, pattern):
    n = 10
    p = write_motive(tmp_path / "take.csv", np.arange(n) / 120, _bodies(n))
    lines = _lines(p)
    edit(lines)
    with pytest.raises(DataFormatError, match=pattern) as e:
        read_motive(_put(p, lines))
    assert f"take.csv, line {line}:" in str(e.value)


def test_timecode_column_is_not_read_as_a_number(tmp_path):
    n, bodies = 15, _bodies(15)
    p = write_motive(tmp_path / "t.csv", np.arange(n) / 120, bodies, version="1.24", timecode=True)
    assert _lines(p)[7].split(",")[2].count(":") == 3
    _check(read_motive(p), bodies, n)


@pytest.mark.skipif(not (REAL / "pathviewr_motive_example_data.csv").exists(),
                    reason="real Motive exports not present in ../shared/realdata/motive-export/")
def test_real_123_exports_read_as_before():
    take = read_motive(REAL / "pathviewr_motive_example_data.csv")
    assert list(take.rigid_bodies) == ["device02", "device03", "device05"] and len(take) == 934
    assert (~take.rigid_body("device05").valid).sum() == 186
    assert take.rigid_body("device02").mean_marker_error[0] == pytest.approx(0.000113)
    m = read_motive(REAL / "markers_mm_first200lines.csv")
    assert len(m.markers) == 11 and len(m) == 193


# --------------------------------------------------------------------------- the row-typed format 1.1

def test_format_11_round_trip(tmp_path):
    n, bodies = 30, _bodies(30, seed=5)
    mk = {"Unlabeled 3": np.tile([0.3, 1.2, -0.1], (n, 1))}
    mk["Unlabeled 3"][10:12] = np.nan
    p = write_motive(tmp_path / "old.csv", np.arange(n) / 100, bodies, version="1.1", markers=mk,
                     frames=np.arange(n) + 40)
    assert _lines(p)[2] == "info,version,1.1"
    take = read_motive(p)
    assert take.header["Format Version"] == "1.1" and take.frame_rate == pytest.approx(100.0)
    assert take.frames[0] == 40 and take.length_unit == "Meters"
    for b in bodies:
        rb = take.rigid_body(b.name)
        ok = np.isfinite(b.positions).all(axis=1)
        assert np.array_equal(rb.valid, ok) and np.allclose(rb.positions[ok], b.positions[ok], atol=1e-6)
        assert np.allclose(rb.quaternions[ok], b.quaternions[ok], atol=2e-6)
    m = take.markers["Unlabeled 3"]
    assert np.isnan(m[10:12]).all() and np.allclose(m[0], mk["Unlabeled 3"][0])


LEGACY = """comment,a take
righthanded
info,version,1.1
info,framecount,3
info,rigidbodycount,2
rigidbody,RH Tool,1,3,0.01,0,0,0,0.01,0,0,0,0.01
rigidbody,Reference,2,0
frame,0,0.000000,2,1,0.1,1.0,0.2,0,0,0,1,0,0,0,2,0.5,1.0,0.0,0,0,0.7071068,0.7071068,0,0,0,1,0.3,1.2,-0.1,7,Unlabeled 7
rigidbody,0,0.000000,RH Tool,1,0,3
frame,1,0.008333,1,2,0.5,1.0,0.0,0,0,0.7071068,0.7071068,0,0,0,0
frame,2,0.016667,2,1,0.1,1.0,0.3,0,0,0,1,0,0,0,2,#,#,#,#,#,#,#,#,#,#,0
"""


def test_format_11_written_by_hand(tmp_path):
    p = tmp_path / "hand.csv"
    p.write_text(LEGACY)
    take = read_motive(p)
    tool, ref = take.rigid_body("RH Tool"), take.rigid_body("Reference")
    assert tool.valid.tolist() == [True, False, True] and ref.valid.tolist() == [True, True, False]
    assert np.allclose(tool.positions[2], [0.1, 1.0, 0.3]) and np.allclose(tool.quaternions[0], [1, 0, 0, 0])
    assert np.allclose(ref.quaternions[1], [0.7071068, 0, 0, 0.7071068], atol=1e-6)  # (qx..qw) → scalar first
    assert take.frame_rate == pytest.approx(120.0, rel=1e-3) and take.first_data_line == 8
    assert np.allclose(take.markers["Unlabeled 7"][0], [0.3, 1.2, -0.1]) and np.isnan(take.markers["Unlabeled 7"][1]).all()


@pytest.mark.parametrize("edit, line, pattern", [
    (lambda s: s.replace("frame,1,0.008333,1,2,", "frame,1,0.008333,1,9,"), 10, "rigid body ID '9' is not defined"),
    (lambda s: s.replace("righthanded", "lefthanded"), 2, "left-handed"),
    (lambda s: s.replace("comment,a take", "comment,a take\nmarkerset,x"), 2, "unknown row type 'markerset'"),
    (lambda s: s.replace("rigidbody,Reference,2,0\n", ""), 7, "expected rigid-body definition 2 of 2"),
    (lambda s: s.replace("frame,2,0.016667,2,1,0.1,1.0,0.3", "frame,2,0.016667,2,1,0.1,1.0,abc"), 11, "not a number"),
    (lambda s: s.replace("frame,2,0.016667", "frame,2,0.001"), 11, "time goes backwards"),
    (lambda s: s.replace("info,version,1.1", "info,version,1.0"), 1, "only 1.1 is known"),
    (lambda s: s.replace("frame,1,0.008333,1,2,0.5,1.0,0.0,0,0,0.7071068,0.7071068,0,0,0,0",
                         "frame,1,0.008333,2,2,0.5,1.0,0.0,0,0,0.7071068,0.7071068,0,0,0,0"), 10, "2 rigid bodies announced"),
])
def test_format_11_errors_name_the_line(tmp_path, edit, line, pattern):
    p = tmp_path / "bad.csv"
    p.write_text(edit(LEGACY))
    with pytest.raises(DataFormatError, match=pattern) as e:
        read_motive(p)
    assert e.value.line == line


def test_missing_body_is_named_at_the_line_that_names_the_assets(tmp_path):
    p = tmp_path / "hand.csv"
    p.write_text(LEGACY)
    with pytest.raises(DataFormatError, match="no rigid body named 'LH Tool'; the file has: 'RH Tool', 'Reference'") as e:
        read_motive(p).rigid_body("LH Tool")
    assert e.value.line == 5
    q = write_motive(tmp_path / "n.csv", np.arange(5) / 100, _bodies(5), version="1.25")
    with pytest.raises(DataFormatError) as e:
        read_motive(q).rigid_body("LH Tool")
    assert e.value.line == 4
