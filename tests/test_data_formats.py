"""TaskSpace files (NPZ lossless, plain CSV) and the recording readers (Motive, ATI), with their errors."""

from pathlib import Path

import numpy as np
import pytest

from cyclopt.data.ati import read_ati_daq, read_ati_netft, read_ft, write_ati_daq
from cyclopt.data.errors import DataFormatError
from cyclopt.data.motive import MotiveBody, read_motive, write_motive
from cyclopt.data.taskspace import TaskSpace, Track, load_taskspace, read_taskspace_csv, save_taskspace, write_taskspace_csv
from cyclopt.rotations import random_rotations

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "realdata" / "motive-export"
DATA = Path(__file__).parent / "data"


def _ts(rng=0, n=50):
    rng = np.random.default_rng(rng)
    tr = {k: Track(np.sort(rng.uniform(0, 10, n)), rng.normal(0.12, 0.01, (n, 3)), random_rotations(rng, n),
                   rng.normal(0, 1, (n, 3)), rng.normal(0, 0.01, (n, 3))) for k in ("left", "right")}
    return TaskSpace(tr, {"note": "test", "nested": {"a": [1, 2.5]}})


# --------------------------------------------------------------------------- TaskSpace files

def test_npz_round_trip_is_bit_exact(tmp_path):
    ts = _ts()
    back = load_taskspace(save_taskspace(ts, tmp_path / "t.npz"))
    assert back.meta == ts.meta and back.instruments == ts.instruments
    for k in ts.tracks:
        for f in ("times", "positions", "rotations", "forces", "torques"):
            assert np.array_equal(getattr(back[k], f), getattr(ts[k], f)), f
    assert not list(tmp_path.glob(".*.tmp"))


def test_npz_rejects_other_files(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(DataFormatError, match="x.npz.*header"):
        load_taskspace(p)
    (tmp_path / "y.npz").write_text("hello")
    with pytest.raises(DataFormatError, match="y.npz"):
        load_taskspace(tmp_path / "y.npz")


def test_csv_round_trip(tmp_path):
    ts = _ts()
    p = write_taskspace_csv(ts, tmp_path / "t.csv")
    head = p.read_text().splitlines()
    assert head[3].startswith("instrument,time (s),x (m)") and "tz (N-m)" in head[3]
    back = read_taskspace_csv(p)
    assert back.meta == ts.meta
    for k in ts.tracks:
        assert np.array_equal(back[k].times, ts[k].times)
        assert np.array_equal(back[k].positions, ts[k].positions)
        assert np.allclose(back[k].rotations, ts[k].rotations, atol=1e-14)
        assert np.array_equal(back[k].forces, ts[k].forces)


def test_csv_other_units_and_order(tmp_path):
    p = tmp_path / "other.csv"
    p.write_text("time (ms),qw,qx,qy,qz,x (mm),y (mm),z (mm),fx (N),fy (N),fz (N),tx (N-mm),ty (N-mm),tz (N-mm)\n"
                 "0,1,0,0,0,120,5,-3,0.5,0,-1,10,0,0\n10,1,0,0,0,121,5,-3,0.5,0,-1,10,0,0\n")
    ts = read_taskspace_csv(p, instrument="right")
    assert ts.instruments == ["right"]
    assert np.allclose(ts["right"].positions[0], [0.12, 0.005, -0.003])
    assert np.allclose(ts["right"].times, [0, 0.01]) and np.allclose(ts["right"].torques[0], [0.01, 0, 0])


@pytest.mark.parametrize("text, line, pattern", [
    ("time (s),x (m),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N)\n0,0,0,0,1,0,0,0,0,0\n", 1, r"missing column.*fz"),
    ("time (s),x (furlong),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N),fz (N)\n", 1, "unknown length unit 'furlong'"),
    ("time (s),x (m),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N),fz (N)\n0,0,0,0,1,0,0,0,0,0,0\n1,0,abc,0,1,0,0,0,0,0,0\n", 3,
     r"column 3 \('y \(m\)'\): 'abc' is not a number"),
    ("time (s),x (m),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N),fz (N)\n1,0,0,0,1,0,0,0,0,0,0\n0.5,0,0,0,1,0,0,0,0,0,0\n", 3,
     "time goes backwards"),
    ("time (s),x (m),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N),fz (N)\n1,0,0,0,1,0,0,0,0,0,0\n2,0,0,0,1", 3, "truncated file"),
])
def test_csv_errors_name_file_and_line(tmp_path, text, line, pattern):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(DataFormatError, match=f"bad.csv, line {line}: .*{pattern}") as e:
        read_taskspace_csv(p)
    assert e.value.line == line


# --------------------------------------------------------------------------- Motive, real exports

@pytest.mark.skipif(not (REAL / "pathviewr_motive_example_data.csv").exists(),
                    reason="real Motive exports not present in ../shared/realdata/motive-export/")
def test_real_motive_rigid_bodies():
    take = read_motive(REAL / "pathviewr_motive_example_data.csv")
    assert take.header["Format Version"] == "1.23" and take.frame_rate == 100.0 and take.length_unit == "Meters"
    assert list(take.rigid_bodies) == ["device02", "device03", "device05"]
    assert take.frames[0] == 72210 and take.times[0] == pytest.approx(722.1)  # frames need not start at 0
    assert len(take) == 934
    b = take.rigid_body("device02")
    # Row 8: X,Y,Z,W = 0.134648,-0.97705,-0.111668,0.121543 → scalar-first
    q = np.array([0.121543, 0.134648, -0.97705, -0.111668])
    assert np.allclose(b.quaternions[0], q / np.linalg.norm(q))
    assert np.allclose(b.positions[0], [0.142319, 0.160392, 2.000101])
    assert b.mean_marker_error[0] == pytest.approx(0.000113)
    # Occluded samples are empty cells: device05 is missing on 186 rows, device02 on one.
    assert (~take.rigid_body("device05").valid).sum() == 934 - 748
    assert (~b.valid).sum() == 1 and np.isnan(b.positions[~b.valid]).all()
    with pytest.raises(DataFormatError, match="no rigid body named 'grasper'; the file has: 'device02', 'device03', 'device05'"):
        take.rigid_body("grasper")


@pytest.mark.skipif(not (REAL / "markers_mm_first200lines.csv").exists(),
                    reason="real Motive exports not present in ../shared/realdata/motive-export/")
def test_real_motive_markers_in_mm():
    take = read_motive(REAL / "markers_mm_first200lines.csv")
    assert take.length_unit == "Millimeters" and take.frame_rate == 30.0 and take.frames[0] == 0
    assert take.rigid_bodies == {} and len(take.markers) == 11 and len(take) == 193
    m = take.markers["Ard_her_20-317L_4jt7wing:cmc"]
    assert np.allclose(m[0], [0.107554214, 0.208315002, -0.003679659])  # mm → m


# --------------------------------------------------------------------------- Motive, synthetic and errors

def _take(tmp_path, n=20, **kw):
    t = np.arange(n) / 120
    q = np.tile([0.9, 0.1, 0.2, 0.3], (n, 1)) / np.linalg.norm([0.9, 0.1, 0.2, 0.3])
    b = MotiveBody("Tool", np.tile([0.1, 0.2, 0.3], (n, 1)), q)
    return write_motive(tmp_path / "take.csv", t, [b], frames=np.arange(n) + 500, **kw)


def test_motive_write_read_mm(tmp_path):
    p = _take(tmp_path, length_unit="Millimeters")
    take = read_motive(p)
    assert take.frames[0] == 500 and take.length_unit == "Millimeters"
    assert np.allclose(take.rigid_body("Tool").positions, [0.1, 0.2, 0.3])


def test_motive_euler(tmp_path):
    from scipy.spatial.transform import Rotation

    p = _take(tmp_path)
    lines = p.read_bytes().decode().split("\r\n")
    lines[0] = lines[0].replace("Rotation Type,Quaternion", "Rotation Type,XYZ")
    lines[5] = lines[5].replace("Rotation,Rotation,Rotation,Rotation,", "Rotation,Rotation,Rotation,")
    lines[6] = lines[6].replace("X,Y,Z,W,", "X,Y,Z,", 1)
    for i in range(7, len(lines) - 1):
        c = lines[i].split(",")
        lines[i] = ",".join(c[:2] + ["10", "20", "30"] + c[6:])
    p.write_bytes("\r\n".join(lines).encode())
    q = read_motive(p).rigid_body("Tool").quaternions[0]
    xyzw = Rotation.from_euler("XYZ", [10, 20, 30], degrees=True).as_quat()
    assert np.allclose(np.abs(q @ xyzw[[3, 0, 1, 2]]), 1.0)


def _edit(p, fn):
    lines = p.read_bytes().decode().split("\r\n")
    fn(lines)
    p.write_bytes("\r\n".join(lines).encode())
    return p


@pytest.mark.parametrize("edit, line, pattern", [
    (lambda L: L.__setitem__(0, L[0].replace("Meters", "Inches")), 1, "unknown length unit 'Inches'"),
    (lambda L: L.__setitem__(0, L[0].replace("1.23", "2.0")), 1, "version '2.0' is not supported"),
    (lambda L: L.__setitem__(0, "Hello"), 1, "not a Motive CSV"),
    (lambda L: L.__delitem__(slice(6, None)), None, "missing header row 'Frame,Time"),
    (lambda L: L.__setitem__(12, L[12].replace("0.100000", "0.1x", 1)), 13,
     r"column 7 \(Tool Position X\): '0.1x' is not a number"),
    (lambda L: L.__setitem__(12, L[12].replace(",0.041667,", ",0.001,", 1)), 13, "time goes backwards"),
    (lambda L: L.__setitem__(slice(-2, None), [L[-2][:20]]), 27, "truncated file"),
    (lambda L: L.__setitem__(10, L[10][:30] + "\r\n"), 11, "row has"),
])
def test_motive_errors(tmp_path, edit, line, pattern):
    p = _edit(_take(tmp_path), edit)
    with pytest.raises(DataFormatError, match=pattern) as e:
        read_motive(p)
    assert "take.csv" in str(e.value)
    if line is not None:
        assert f"line {line}:" in str(e.value)


# --------------------------------------------------------------------------- ATI

def test_daq_round_trip_and_units(tmp_path):
    f = np.array([[-1.66, 0.09, -1.16], [0.1, 0.2, 0.3]])
    tau = np.array([[0.01, 0.0, -0.002], [0.0, 0.001, 0.0]])
    p = write_ati_daq(tmp_path / "ft.csv", f, tau, frequency=1000, averaging=4)
    log = read_ft(p)
    assert log.format == "ati-daq" and log.units == {"force": "N", "torque": "N-mm"}
    assert log.rate == 250.0 and np.allclose(log.times, [0, 0.004])
    assert np.allclose(log.forces, f) and np.allclose(log.torques, tau)


def test_daq_semicolon_decimal_comma_and_skipped_line():
    log = read_ati_daq(DATA / "daq_semicolon.csv")
    assert np.allclose(log.forces[0], [-1.66, 0.09, -1.16])
    assert np.allclose(log.torques[0], [0.0105, 0, -0.002])
    assert log.rate == 500.0 and log.info["skipped_samples"] == 50
    assert log.times[0] == pytest.approx(0.1) and "Skipped 50 samples" in log.info["note"]


@pytest.mark.parametrize("edit, line, pattern", [
    (lambda L: L.__setitem__(0, L[0].replace("(N-mm)", "(furlong-oz)")), 1, "unknown torque unit 'furlong-oz'"),
    (lambda L: L.__setitem__(0, L[0].replace('"Frequency = 1000",', "")), 1, "no 'Frequency"),
    (lambda L: L.__setitem__(0, L[0].replace("Force X (N)", "Fuerza X")), 1, "expected 'Force X"),
    (lambda L: L.__setitem__(2, L[2].replace('"0.200000"', '"x"')), 3, r"column 2 \(Force Y \(N\)\): 'x' is not a number"),
    (lambda L: L.__setitem__(slice(-2, None), ['"0.1","0.2"']), 3, "truncated file"),
    (lambda L: L.__setitem__(slice(0, None), []), 1, "no column header"),
])
def test_daq_errors(tmp_path, edit, line, pattern):
    p = write_ati_daq(tmp_path / "ft.csv", [[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]], np.zeros((2, 3)))
    p = _edit(p, edit)
    with pytest.raises(DataFormatError, match=f"ft.csv, line {line}: .*{pattern}"):
        read_ati_daq(p)


def test_netft_counts_and_lost_packets():
    log = read_ft(DATA / "netft_small.csv")
    assert log.format == "ati-netft" and log.lost == 2  # sequence 102 → 105
    assert np.allclose(log.times, [0, 0.001, 0.004, 0.005])
    assert np.allclose(log.forces[0], [1.0, -2.0, 0.5]) and np.allclose(log.torques[0], [0.001, 0, -0.003])
    assert log.info["values"] == "counts"


def test_netft_errors(tmp_path):
    text = (DATA / "netft_small.csv").read_text()
    p = tmp_path / "n.csv"
    p.write_text(text.replace('"0x0","105"', '"0x0","100"'))
    with pytest.raises(DataFormatError, match=r"n.csv, line 11: RDT sequence does not increase"):
        read_ati_netft(p)
    p.write_text(text.replace("Force Units: N", "Force Units: stone"))
    with pytest.raises(DataFormatError, match="n.csv, line 4: unknown force unit 'stone'"):
        read_ati_netft(p)
    p.write_text(text.replace('"1100000"', '"1.1e6x"'))
    with pytest.raises(DataFormatError, match=r"n.csv, line 10: column 2 \(Fx\)"):
        read_ati_netft(p)
