"""Issue 16, readers: every case measured in the issue, each a test that failed before the fix.

Bad input ends either in a :class:`DataFormatError` naming the file (and line), or in a
task-space whose values are all finite and whose ingest counts show the repair.
The recordings are synthetic (``cyclopt.data.synth``) or the real Motive exports in
``../shared/realdata`` (skipped where absent).
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.data.ati import read_ft
from cyclopt.data.errors import DataFormatError
from cyclopt.data.motive import MotiveBody, read_motive, write_motive
from cyclopt.data.pipeline import IngestOptions, format_report, ingest
from cyclopt.data.processing import estimate_time_offset
from cyclopt.data.synth import esd_recording
from cyclopt.data.taskspace import (
    TaskSpace,
    Track,
    load_taskspace,
    read_taskspace_csv,
    save_taskspace,
    write_taskspace_csv,
)

REAL = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "motive-export"
if not REAL.exists():
    REAL = Path("/work/shared/realdata/motive-export")
DATA = Path(__file__).parent / "data"
PATHVIEWR = REAL / "pathviewr_motive_example_data.csv"
MARKERS_MM = REAL / "markers_mm_first200lines.csv"
needs_real = pytest.mark.skipif(not PATHVIEWR.exists(), reason="real Motive exports (../shared/realdata) absent")


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    return esd_recording(7, d, preset="mockup", duration=20.0)


@pytest.fixture
def copy(rec, tmp_path):
    """A fresh copy of the recording's folder (files may be damaged) and its ingest options."""
    d = tmp_path / "rec"
    shutil.copytree(rec.directory, d)
    return d


def _lines(p):
    return p.read_bytes().decode().split("\r\n")


def _write(p, lines):
    p.write_bytes("\r\n".join(lines).encode())
    return p


def _set_cell(p, line, col, value, sep=","):
    """Replace cell ``col`` (0-based) of 1-based ``line``."""
    L = _lines(p)
    c = L[line - 1].split(sep)
    c[col] = value
    L[line - 1] = sep.join(c)
    return _write(p, L)


# --------------------------------------------------------------------------- ATI

@pytest.mark.parametrize("bad", ['"NaN"', '"nan"', '"inf"', '"-Infinity"'])
def test_one_nonfinite_ati_row_is_a_counted_gap(rec, copy, bad):
    """Before: every load NaN, δ = −5.000 s "(correlation 1.00)", `lost 0, filled 0, cut 0`."""
    ft = _set_cell(copy / "ft.csv", 501, 2, bad)
    ts = ingest(copy / "take.csv", ft, rec.options, base_dir=copy)
    for tr in ts.tracks.values():
        for f in ("positions", "rotations", "forces", "torques"):
            assert np.isfinite(getattr(tr, f)).all()
    lc = ts.meta["ingest"]["load_cell"]
    assert lc["nonfinite"] == 1 and lc["filled"] + lc["cut_long_gaps"] == 1
    assert lc["samples"] == 18836  # one of the 18837 rows dropped
    assert abs(lc["time_alignment"]["offset_s"] - rec.time_offset) < 0.02
    assert "(of which 1 row with NaN/inf, dropped as lost)" in format_report(ts)


def test_ati_huge_cell_is_an_error_with_line(copy):
    ft = _set_cell(copy / "ft.csv", 301, 1, '"1e300"')
    with pytest.raises(DataFormatError, match=r"ft\.csv, line 301: column Force Y \(N\): 1e\+300 N is beyond"):
        read_ft(ft)


def test_ati_all_nan_is_an_error(copy):
    L = _lines(copy / "ft.csv")
    L[1:-1] = [",".join(['"nan"'] * 6)] * (len(L) - 2)
    with pytest.raises(DataFormatError, match=r"ft\.csv, line 2: no row has finite forces"):
        read_ft(_write(copy / "ft.csv", L))


def test_time_alignment_on_nan_is_a_named_error(rec, copy):
    t = np.arange(2000) / 120
    p = np.zeros((2000, 3))
    p[5] = np.nan
    with pytest.raises(ValueError, match="tip positions contain NaN"):
        estimate_time_offset(t, p, t, np.ones((2000, 3)))
    # Through the pipeline: a load cell that never changes has no tap to align on.
    L = _lines(copy / "ft.csv")
    L[1:-1] = [",".join(['"0.5"'] * 6)] * (len(L) - 2)
    with pytest.raises(DataFormatError, match=r"ft\.csv: time alignment .* failed: no tap.*--time-offset"):
        ingest(copy / "take.csv", _write(copy / "ft.csv", L), rec.options, base_dir=copy)


def test_netft_nan_row_counted_and_nan_sequence_refused(tmp_path):
    text = (DATA / "netft_small.csv").read_text().splitlines()
    p = tmp_path / "n.csv"
    clean = read_ft(DATA / "netft_small.csv")
    bad = list(text)
    bad[8] = bad[8].replace('"1000000"', '"nan"', 1)
    p.write_text("\n".join(bad) + "\n")
    log = read_ft(p)
    assert log.nonfinite == 1 and len(log) == len(clean) - 1 and np.isfinite(log.forces).all()
    assert log.info["nonfinite_lines"] == [9]
    bad = list(text)
    bad[9] = bad[9].replace('"102"', '"nan"', 1)
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(DataFormatError, match=r"n\.csv, line 10: RDT Sequence 'nan' is not an integer"):
        read_ft(p)
    bad = [x for x in text if x.strip()]
    c = bad[-1].split(",")
    c[1] = '"99999999"'
    bad[-1] = ",".join(c)
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(DataFormatError, match=rf"n\.csv, line {len(bad)}: RDT sequence jumps"):
        read_ft(p)


@pytest.mark.parametrize("edit,pattern", [
    (lambda h: h.replace("Frequency = 1000", "Frequency = inf"), "is not a sample rate"),
    (lambda h: h.replace("Frequency = 1000", "Frequency = nan"), "is not a sample rate"),
    (lambda h: h.replace("Averaging Level = 1", "Averaging Level = inf"), "Averaging Level = 'inf' is not a number"),
])
def test_ati_header_numbers(copy, edit, pattern):
    L = _lines(copy / "ft.csv")
    L[0] = edit(L[0])
    with pytest.raises(DataFormatError, match=r"ft\.csv, line 1: .*" + pattern):
        read_ft(_write(copy / "ft.csv", L))


# --------------------------------------------------------------------------- Motive

def test_motive_huge_cell_is_an_error(copy):
    take = _set_cell(copy / "take.csv", 40, 6, "1e300")
    with pytest.raises(DataFormatError, match=r"take\.csv, line 40: column 7 \(.* Position X\): '1e300' .*beyond any "
                                              r"capture volume"):
        read_motive(take)


def test_motive_inf_cell_is_an_error_nan_cell_an_occlusion(copy):
    before = read_motive(copy / "take.csv")
    name = next(iter(before.rigid_bodies))
    take = _set_cell(copy / "take.csv", 40, 7, "inf")
    with pytest.raises(DataFormatError, match=r"take\.csv, line 40: column 8"):
        read_motive(take)
    take = _set_cell(copy / "take.csv", 40, 7, "nan")
    after = read_motive(take)
    assert after.rigid_bodies[name].valid.sum() == before.rigid_bodies[name].valid.sum() - 1
    assert not after.rigid_bodies[name].valid[40 - after.first_data_line]


def test_motive_non_unit_quaternion_is_an_error(copy):
    take = _set_cell(copy / "take.csv", 50, 2, "7.5")
    with pytest.raises(DataFormatError, match=r"take\.csv, line 50: rigid body .* is not a unit quaternion"):
        read_motive(take)


def test_motive_millimeters_label_on_metre_values(tmp_path):
    n = 50
    t = np.arange(n) / 120
    p = np.column_stack([0.3 + 0.01 * np.sin(t), np.full(n, 1.1), np.full(n, -0.4)])  # metres, room-like
    b = MotiveBody("Tool", p, np.tile([1.0, 0, 0, 0], (n, 1)))
    path = write_motive(tmp_path / "take.csv", t, [b], length_unit="Meters")
    L = _lines(path)
    L[0] = L[0].replace("Length Units,Meters", "Length Units,Millimeters")
    _write(path, L)
    with pytest.raises(DataFormatError, match=r"take\.csv, line 1: Length Units is 'Millimeters', but every tracked "
                                              r"position lies within 1\.1 mm .* look like metres"):
        read_motive(path)


@needs_real
def test_real_export_relabelled(tmp_path):
    p = tmp_path / "pv.csv"
    p.write_bytes(PATHVIEWR.read_bytes().replace(b"Length Units,Meters", b"Length Units,Millimeters", 1))
    with pytest.raises(DataFormatError, match="look like metres"):
        read_motive(p)
    p.write_bytes(MARKERS_MM.read_bytes().replace(b"Length Units,Millimeters", b"Length Units,Meters", 1))
    with pytest.raises(DataFormatError, match=r"pv\.csv, line 8: .*beyond any capture volume .*millimetres labelled"):
        read_motive(p)
    assert read_motive(MARKERS_MM).length_unit == "Millimeters"  # the honest mm export still reads


@needs_real
def test_semicolon_motive_says_separator(tmp_path):
    p = tmp_path / "semi.csv"
    p.write_bytes(PATHVIEWR.read_bytes().replace(b",", b";"))
    with pytest.raises(DataFormatError, match=r"semi\.csv, line 1: fields are separated by semicolons"):
        read_motive(p)


@pytest.mark.parametrize("col,value,pattern", [
    (1, "1e300", r"'1e300' is an implausible Time \(Seconds\) cell"),
    (1, "inf", r"'inf' is not a finite Time \(Seconds\) cell"),
    (0, "nan", r"'nan' is not a finite Frame cell"),
])
def test_motive_frame_and_time_cells(copy, col, value, pattern):
    take = _set_cell(copy / "take.csv", 30, col, value)
    with pytest.raises(DataFormatError, match=r"take\.csv, line 30: " + pattern):
        read_motive(take)


def test_motive_frame_rate_nan(copy):
    L = _lines(copy / "take.csv")
    L[0] = L[0].replace("Export Frame Rate,120.000000", "Export Frame Rate,nan")
    with pytest.raises(DataFormatError, match=r"take\.csv, line 1: Export Frame Rate 'nan' is not a frame rate"):
        read_motive(_write(copy / "take.csv", L))


def test_time_jump_at_the_end_is_an_error_not_a_huge_grid(rec, copy):
    L = _lines(copy / "take.csv")
    while not L[-1]:
        L.pop()
    L[-1] = ",".join([L[-1].split(",")[0], "90000.0"] + L[-1].split(",")[2:])
    with pytest.raises(DataFormatError, match=r"take\.csv, line \d+: time jumps from .* to 90000 s"):
        ingest(_write(copy / "take.csv", L + [""]), None, rec.options, base_dir=copy)


def test_tip_path_longer_than_the_room(tmp_path):
    n = 200
    t = np.arange(n) / 120
    p = np.column_stack([np.linspace(-15, 15, n), np.zeros(n), np.zeros(n)])  # 30 m in 1.7 s
    path = write_motive(tmp_path / "take.csv", t, [MotiveBody("left", p, np.tile([1.0, 0, 0, 0], (n, 1)))])
    opts = IngestOptions(instruments={"left": {"rigid_body": "left"}})
    with pytest.raises(DataFormatError, match=r"take\.csv: instrument 'left': the tip moves over 30 m .* more than a room"):
        ingest(path, None, opts)


@needs_real
def test_real_export_ingests_finite(tmp_path):
    opts = IngestOptions(instruments={"left": {"rigid_body": "device02"}, "right": {"rigid_body": "device03"}})
    ts = ingest(PATHVIEWR, None, opts)
    assert ts.n_samples > 0
    for tr in ts.tracks.values():
        assert all(np.isfinite(getattr(tr, f)).all() for f in ("times", "positions", "rotations"))


# --------------------------------------------------------------------------- ingest options

@pytest.mark.parametrize("change,pattern", [
    ({"instruments": {"left": {"rigid_body": "x", "tip_offset": ["0.01", 0, 0]}}}, "must be a JSON number"),
    ({"instruments": {"left": {"rigid_body": "x", "tip_offset": [0, 0, 200]}}}, "millimetres given as metres"),
    ({"instruments": {}}, "at least one instrument"),
    ({"time_offset": True}, "must be a JSON number"),
    ({"time_offset": float("nan")}, "finite"),
    ({"load_cell": {"rotation": [0, 0, 0, 0]}}, "not a unit quaternion"),
])
def test_ingest_options_strict(tmp_path, change, pattern):
    import json

    from cyclopt.data.pipeline import load_options

    p = tmp_path / "ingest.json"
    p.write_text(json.dumps(change))
    with pytest.raises(DataFormatError, match=r"ingest\.json: .*" + pattern):
        load_options(p)


# --------------------------------------------------------------------------- task-space CSV (--from-csv)

HEAD = "instrument,time (s),x (m),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N),fz (N),tx (N-m),ty (N-m),tz (N-m)\n"


def _row(t, inst="left", x="0.12"):
    return f"{inst},{t},{x},0,0,1,0,0,0,0.5,0,0,0,0,0\n"


@pytest.mark.parametrize("body,line,pattern", [
    ("", 1, "no data rows after the header: an empty task-space"),
    (_row(0) + _row(0.01, x="nan"), 3, r"column 3 \('x \(m\)'\): 'nan' is not a finite number"),
    (_row(0) + _row(0.01, x="inf"), 3, r".*'inf' is not a finite number"),
    (_row(0) + _row(0.01, x="1e300"), 3, r".*'1e300' is implausibly large \(\|value\| > 100 m\)"),
    (_row(0) + _row(0.01) + _row(0.01), 4, r"instrument 'left' has a second sample at 0\.01 s \(line 3 has the first\)"),
    (_row(0) + _row(0.01, inst="middle"), 3, r"instrument 'middle' is not one of \['left', 'right'\]"),
    (_row(0).replace(",1,0,0,0,", ",3,0,0,0,"), 2, "quaternion .* has norm 3"),
    (_row(0).rstrip("\n") + ",7\n", 2, "row has 16 cells, the header has 15"),
])
def test_from_csv_refuses(tmp_path, body, line, pattern):
    p = tmp_path / "ts.csv"
    p.write_text(HEAD + body)
    with pytest.raises(DataFormatError, match=rf"ts\.csv, line {line}: " + pattern):
        read_taskspace_csv(p)


def test_from_csv_version_and_instrument_set(tmp_path):
    tr = Track(np.arange(3.0), np.zeros((3, 3)) + 0.1, np.tile(np.eye(3), (3, 1, 1)), np.zeros((3, 3)))
    p = write_taskspace_csv(TaskSpace({"left": tr, "psm1": tr}), tmp_path / "ts.csv")
    with pytest.raises(DataFormatError, match="instrument 'psm1' is not one of"):
        read_taskspace_csv(p)
    assert read_taskspace_csv(p, instruments=None).instruments == ["left", "psm1"]
    assert read_taskspace_csv(p, instruments={"left", "psm1"}).n_samples == 6
    p.write_text(p.read_text().replace("csv, version 1", "csv, version 2"))
    with pytest.raises(DataFormatError, match=r"ts\.csv, line 1: cyclopt-taskspace csv version '2' is not supported"):
        read_taskspace_csv(p, instruments=None)


def test_from_csv_non_utf8_names_the_file(tmp_path):
    p = tmp_path / "latin.csv"
    p.write_bytes((HEAD + _row(0)).encode() + b"# caf\xe9\n")
    with pytest.raises(DataFormatError, match=r"latin\.csv, line 3: not UTF-8 text \(byte 0xe9"):
        read_taskspace_csv(p)
    p.write_bytes((HEAD + _row(0)).encode("utf-16"))  # with a BOM: read
    assert read_taskspace_csv(p).n_samples == 1
    p.write_bytes((HEAD + _row(0)).encode("utf-16-le"))  # without: named
    with pytest.raises(DataFormatError, match=r"latin\.csv, line 1: NUL byte"):
        read_taskspace_csv(p)


@pytest.mark.parametrize("body", ["", _row(0) + _row(0.01, x="nan"), _row(0) + _row(0) , "garbage\xff"])
def test_cli_from_csv_exit_2_naming_the_file(tmp_path, body):
    from cyclopt.cli import app

    p = tmp_path / "bad-ts.csv"
    p.write_bytes((HEAD + body).encode("latin-1"))
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(p), "--out", str(tmp_path / "o.npz")])
    assert r.exit_code == 2, r.output
    assert "bad-ts.csv" in r.output
    assert not (tmp_path / "o.npz").exists()


def test_npz_with_nan_is_refused(tmp_path):
    tr = Track(np.arange(2.0), np.array([[0.1, 0, 0], [np.nan, 0, 0]]), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)))
    p = save_taskspace(TaskSpace({"left": tr}), tmp_path / "t.npz")
    with pytest.raises(DataFormatError, match=r"t\.npz: instrument 'left', sample 1: positions not finite"):
        load_taskspace(p)


def test_instrument_with_no_sample_left_is_an_error(rec, copy):
    opts = rec.options.model_copy(update={"trim": (1000.0, None)})
    with pytest.raises(DataFormatError, match=r"take\.csv: instrument 'left' .*no sample left .* trimmed\): an empty track"):
        ingest(copy / "take.csv", copy / "ft.csv", opts, base_dir=copy)


def test_pivot_calibration_on_an_occluded_take_names_the_file(rec, copy):
    pivot = copy / "pivot_left.csv"
    L = _lines(pivot)
    width = len(L[7].split(","))
    L[7:] = [",".join(c.split(",")[:2] + [""] * (width - 2)) for c in L[7:] if c]  # every sample occluded
    _write(pivot, L + [""])
    with pytest.raises(DataFormatError, match=r"pivot_left\.csv: pivot calibration of .*at least 3 tracked samples"):
        ingest(copy / "take.csv", copy / "ft.csv", rec.options, base_dir=copy)
