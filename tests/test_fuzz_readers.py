"""Fuzz every reader (issue 16): mutated real and synthetic files end in a named error or in a
task-space whose every value is finite and whose ingest counts account for the change.

Mutations: a cell replaced by NaN / inf / huge / text / empty / a decimal comma; a row dropped,
duplicated or swapped; the file truncated; re-encoded (UTF-16 with and without BOM, Latin-1);
separators changed. Hypothesis runs under the deterministic ``ci`` profile of ``conftest.py``
(``derandomize=True``) with the example counts below, so the set takes well under a minute on
one core. The synthetic recording is ``cyclopt.data.synth.esd_recording(7, preset="mockup",
duration=20)``; the real files are ``../shared/realdata/motive-export`` (skipped where absent).
"""

import functools
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cyclopt.data.ati import read_ft
from cyclopt.data.errors import DataFormatError
from cyclopt.data.motive import read_motive
from cyclopt.data.pipeline import IngestOptions, ingest
from cyclopt.data.synth import esd_recording
from cyclopt.data.taskspace import read_taskspace_csv, write_taskspace_csv

REAL = Path("/work/shared/realdata/motive-export")
_rel = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "motive-export"
if _rel.exists():
    REAL = _rel
PATHVIEWR = REAL / "pathviewr_motive_example_data.csv"
DATA = Path(__file__).parent / "data"
needs_real = pytest.mark.skipif(not PATHVIEWR.exists(), reason="real Motive exports (../shared/realdata) absent")

VALUES = ["nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e400", "abc", "", " ", "1,5", "0x10", "--1"]
ENCODINGS = ["utf-16", "utf-16-le", "latin-1", "utf-8-sig"]


@functools.cache
def _recording():
    d = Path(tempfile.mkdtemp(prefix="cyclopt-fuzz-"))
    rec = esd_recording(7, d, preset="mockup", duration=20.0)
    return rec, ingest(rec.motive, rec.ft, rec.options)


@st.composite
def mutations(draw, n_lines, first_data, quoted=False):
    """A list of 1-2 edits on a file of ``n_lines`` lines (data from ``first_data``)."""
    ops = []
    for _ in range(draw(st.integers(1, 2))):
        data_line = st.integers(first_data, n_lines - 1)
        line = draw(st.one_of(st.integers(0, first_data + 3), data_line, data_line, data_line))
        kind = draw(st.sampled_from(["cell", "cell", "cell", "drop", "dup", "swap", "truncate", "encode", "sep"]))
        if kind == "cell":
            ops.append(("cell", line, draw(st.integers(0, 12)), draw(st.sampled_from(VALUES))))
        elif kind == "swap":
            ops.append(("swap", line, draw(st.integers(first_data, n_lines - 1))))
        elif kind == "truncate":
            ops.append(("truncate", draw(st.floats(0.0, 1.0))))
        elif kind == "encode":
            ops.append(("encode", draw(st.sampled_from(ENCODINGS))))
        elif kind == "sep":
            ops.append(("sep", draw(st.sampled_from([";", "\t"]))))
        else:
            ops.append((kind, line))
    return ops


def apply(raw: bytes, ops, quoted=False) -> bytes:
    text = raw.decode("utf-8")
    nl = "\r\n" if "\r\n" in text else "\n"
    lines = text.split(nl)
    enc, cut = "utf-8", None
    for op in ops:
        k = op[0]
        if k == "cell" and op[1] < len(lines):
            c = lines[op[1]].split(",")
            if op[2] < len(c):
                c[op[2]] = f'"{op[3]}"' if quoted and c[op[2]].startswith('"') else op[3]
                lines[op[1]] = ",".join(c)
        elif k == "drop" and op[1] < len(lines):
            del lines[op[1]]
        elif k == "dup" and op[1] < len(lines):
            lines.insert(op[1], lines[op[1]])
        elif k == "swap" and max(op[1], op[2]) < len(lines):
            lines[op[1]], lines[op[2]] = lines[op[2]], lines[op[1]]
        elif k == "truncate":
            cut = op[1]
        elif k == "encode":
            enc = op[1]
            if enc == "latin-1":
                lines[0] = lines[0] + ",Take Notes,Café"
        elif k == "sep":
            lines = [ln.replace(",", op[1]) for ln in lines]
    out = nl.join(lines).encode(enc)
    if cut is not None:
        out = out[: int(cut * len(out))]
    return out


def _only(ops, *kinds):
    return all(o[0] in kinds for o in ops)


def _assert_finite(ts):
    assert ts.n_samples >= 0
    for name, tr in ts.tracks.items():
        for f in ("times", "positions", "rotations", "forces", "torques"):
            assert np.isfinite(getattr(tr, f)).all(), (name, f)
        if len(tr):  # and plausible: within a room (plus a registration), loads within a load cell's range
            assert np.abs(tr.positions).max() <= 200.0 and np.abs(tr.forces).max() <= 1e4, name


def _assert_accounted(ts):
    """The ingest table adds up: kept + cut + outside + trimmed = grid; kept = track length."""
    for name, m in ts.meta["ingest"]["instruments"].items():
        assert m["kept"] + m["cut_long_gaps"] + m["outside_load_cell"] + m["trimmed"] == m["grid"], (name, m)
        assert m["kept"] == len(ts[name])
        assert m["filled"] <= m["grid"] and m["occluded"] <= m["read"]


def _named(exc, *names):
    assert isinstance(exc, DataFormatError)
    assert any(n in str(exc) for n in names), str(exc)


# --------------------------------------------------------------------------- synthetic take + ATI log


@settings(max_examples=40)
@given(data=st.data())
def test_fuzz_motive_take_through_ingest(data):
    rec, clean = _recording()
    raw = rec.motive.read_bytes()
    n = raw.count(b"\n")
    ops = data.draw(mutations(n, 7))
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        shutil.copytree(rec.directory, d / "r")
        take = d / "r" / "take.csv"
        take.write_bytes(apply(raw, ops))
        try:
            ts = ingest(take, d / "r" / "ft.csv", rec.options, base_dir=d / "r")
        except DataFormatError as exc:
            _named(exc, "take.csv", "ft.csv")
            return
    _assert_finite(ts)
    _assert_accounted(ts)
    m0 = {k: v for k, v in clean.meta["ingest"]["instruments"].items()}
    m1 = ts.meta["ingest"]["instruments"]
    data_rows = [o for o in ops if len(o) > 1 and isinstance(o[1], int) and 7 <= o[1] < n - 1]
    if _only(ops, "dup", "swap") and data_rows and any(o[0] == "dup" or o[1] != o[2] for o in data_rows):
        pytest.fail(f"a duplicated or reordered data row passed silently: {ops}")
    if len(ops) == 1 and ops[0][0] == "drop" and 8 <= ops[0][1] < n - 2:
        for k in m1:  # one interior frame fewer, reported as missing and filled
            assert m1[k]["read"] == m0[k]["read"] - 1 and m1[k]["missing_frames"] == 1
    if len(ops) == 1 and ops[0][0] == "cell" and ops[0][3] in ("", "nan", "NaN") and ops[0][1] >= 7 and ops[0][2] >= 2:
        for k in m1:  # at most one more occluded sample per instrument, and the table says so
            assert m0[k]["occluded"] <= m1[k]["occluded"] <= m0[k]["occluded"] + 1
        assert sum(m1[k]["occluded"] for k in m1) <= sum(m0[k]["occluded"] for k in m0) + 1


@settings(max_examples=40)
@given(data=st.data())
def test_fuzz_ati_log_through_ingest(data):
    rec, clean = _recording()
    raw = rec.ft.read_bytes()
    n = raw.count(b"\n")
    ops = data.draw(mutations(n, 1, quoted=True))
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        shutil.copytree(rec.directory, d / "r")
        ft = d / "r" / "ft.csv"
        ft.write_bytes(apply(raw, ops, quoted=True))
        try:
            ts = ingest(d / "r" / "take.csv", ft, rec.options, base_dir=d / "r")
        except DataFormatError as exc:
            _named(exc, "take.csv", "ft.csv")
            return
    _assert_finite(ts)
    _assert_accounted(ts)
    lc0, lc = clean.meta["ingest"]["load_cell"], ts.meta["ingest"]["load_cell"]
    if (len(ops) == 1 and ops[0][0] == "cell" and ops[0][1] >= 1 and ops[0][2] < 6
            and ops[0][3] in ("nan", "NaN", "inf", "-inf", "1e400")):
        # the row is dropped, counted, and its gap filled or cut
        assert lc["nonfinite"] == 1 and lc["samples"] == lc0["samples"] - 1
        if 1 < ops[0][1] < n - 1:
            assert lc["filled"] + lc["cut_long_gaps"] == 1
    if len(ops) == 1 and ops[0][0] in ("drop", "dup") and 1 <= ops[0][1] < n:
        # a DAQ log has no time column: a dropped or doubled row cannot be seen, only counted
        assert lc["samples"] == lc0["samples"] + (1 if ops[0][0] == "dup" else -1)


# --------------------------------------------------------------------------- real Motive export, Net F/T


@needs_real
@settings(max_examples=40)
@given(data=st.data())
def test_fuzz_real_motive_export(data):
    raw = PATHVIEWR.read_bytes()
    n = raw.count(b"\n")
    ops = data.draw(mutations(n, 7))
    opts = IngestOptions(instruments={"left": {"rigid_body": "device02"}, "right": {"rigid_body": "device05"}})
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "pathviewr.csv"
        p.write_bytes(apply(raw, ops))
        try:
            take = read_motive(p)
            ts = ingest(p, None, opts)
        except DataFormatError as exc:
            _named(exc, "pathviewr.csv")
            return
    for b in take.rigid_bodies.values():
        assert np.isfinite(b.positions[b.valid]).all() and np.isfinite(b.quaternions[b.valid]).all()
        assert np.all(np.abs(b.positions[b.valid]) <= 100.0)
    _assert_finite(ts)
    _assert_accounted(ts)


@settings(max_examples=40)
@given(data=st.data())
def test_fuzz_netft(data):
    raw = (DATA / "netft_small.csv").read_bytes().replace(b"\r\n", b"\n")
    n = raw.count(b"\n")
    clean = read_ft(DATA / "netft_small.csv")
    ops = data.draw(mutations(n, 8, quoted=True))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "netft.csv"
        p.write_bytes(apply(raw, ops, quoted=True))
        try:
            log = read_ft(p)
        except DataFormatError as exc:
            _named(exc, "netft.csv")
            return
    assert np.isfinite(log.times).all() and np.isfinite(log.forces).all() and np.isfinite(log.torques).all()
    assert np.all(np.diff(log.times) > 0)
    if _only(ops, "dup", "swap") and any(o[0] == "dup" or o[1] != o[2] for o in ops if o[1] >= 8):
        pytest.fail(f"a duplicated or reordered Net F/T row passed silently: {ops}")
    if len(ops) == 1 and ops[0][0] == "cell" and ops[0][1] >= 8 and 3 <= ops[0][2] <= 8 and ops[0][3] in ("nan", "inf"):
        assert log.nonfinite == 1 and len(log) == len(clean) - 1


# --------------------------------------------------------------------------- task-space CSV (ingest --from-csv)


@functools.cache
def _small_csv() -> bytes:
    _, ts = _recording()
    sub = ts.subset({k: np.arange(0, len(t), 40) for k, t in ts.tracks.items()})
    with tempfile.TemporaryDirectory() as d:
        return write_taskspace_csv(sub, Path(d) / "ts.csv").read_bytes()


@settings(max_examples=60)
@given(data=st.data())
def test_fuzz_taskspace_csv(data):
    raw = _small_csv()
    n = raw.count(b"\n")
    clean = sum(1 for ln in raw.decode().splitlines()[4:] if ln.strip())
    ops = data.draw(mutations(n, 4))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "ts.csv"
        p.write_bytes(apply(raw, ops))
        try:
            ts = read_taskspace_csv(p)
        except DataFormatError as exc:
            _named(exc, "ts.csv")
            return
    _assert_finite(ts)
    assert ts.n_samples > 0 and set(ts.instruments) <= {"left", "right"}
    for tr in ts.tracks.values():
        assert np.all(np.diff(tr.times) > 0)
    if _only(ops, "dup") and any(o[1] >= 4 for o in ops):
        pytest.fail(f"a duplicated row passed silently: {ops}")
    if len(ops) == 1 and ops[0][0] == "drop" and 4 <= ops[0][1] < n:
        assert ts.n_samples == clean - 1


@settings(max_examples=15)
@given(data=st.data())
def test_fuzz_cli_from_csv_exit_codes(data):
    """At the CLI: exit 0 with a file written, or exit 2 naming the file; never a traceback."""
    from cyclopt.cli import app

    raw = _small_csv()
    ops = data.draw(mutations(raw.count(b"\n"), 4))
    with tempfile.TemporaryDirectory() as d:
        p, out = Path(d) / "in-ts.csv", Path(d) / "out.npz"
        p.write_bytes(apply(raw, ops))
        r = CliRunner().invoke(app, ["ingest", "--from-csv", str(p), "--out", str(out)])
        assert r.exit_code in (0, 2), (ops, r.output, r.exception)
        if r.exit_code == 2:
            assert "in-ts.csv" in r.output and not out.exists()
        else:
            assert out.exists()


# --------------------------------------------------------------------------- task-space .npz


@functools.cache
def _small_npz() -> bytes:
    from cyclopt.data.taskspace import save_taskspace

    _, ts = _recording()
    sub = ts.subset({k: np.arange(0, len(t), 40) for k, t in ts.tracks.items()})
    with tempfile.TemporaryDirectory() as d:
        return save_taskspace(sub, Path(d) / "ts.npz").read_bytes()


@settings(max_examples=40)
@given(kind=st.sampled_from(["flip", "truncate", "zero"]), where=st.floats(0.0, 1.0), byte=st.integers(0, 255))
def test_fuzz_taskspace_npz(kind, where, byte):
    from cyclopt.data.taskspace import load_taskspace

    raw = bytearray(_small_npz())
    k = min(int(where * len(raw)), len(raw) - 1)
    if kind == "flip":
        raw[k] ^= byte or 1
    elif kind == "zero":
        raw[k: k + 64] = bytes(len(raw[k: k + 64]))
    else:
        raw = raw[:k]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "fuzzed.npz"
        p.write_bytes(bytes(raw))
        try:
            ts = load_taskspace(p)
        except DataFormatError as exc:
            _named(exc, "fuzzed.npz")
            return
    _assert_finite(ts)
