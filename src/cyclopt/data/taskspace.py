"""The task-space: per instrument, a sequence of tip poses with their loads, in S.

A :class:`Track` is one instrument's recording after processing: times, tip
positions, tip rotations, and the external load on the tip (force and torque
that the environment applies to the tool, in S, SI). A :class:`TaskSpace`
maps instrument names (``"left"``, ``"right"``) to tracks and carries
JSON-serialisable metadata (sources, units found, rates, gaps filled, samples
dropped, registration).

Two file formats (``docs/data.md``):

- ``.npz`` (lossless, :func:`save_taskspace` / :func:`load_taskspace`): one
  NumPy archive, no pickles; a JSON header (format name, version, units,
  instruments, metadata) in the ``header`` entry and float64 arrays
  ``<instrument>.times|positions|rotations|forces|torques``.
- ``.csv`` (plain, for other tools, :func:`write_taskspace_csv` /
  :func:`read_taskspace_csv`): ``#`` comment lines (format, version, frame,
  the metadata as JSON), then one row per sample with the units in the column
  names: ``instrument,time (s),x (m),y (m),z (m),qw,qx,qy,qz,fx (N),fy (N),
  fz (N),tx (N-m),ty (N-m),tz (N-m)``. Quaternions are scalar-first.

Examples
--------
>>> import numpy as np
>>> t = Track(times=np.arange(3.0), positions=np.zeros((3, 3)) + [0.12, 0, 0],
...           rotations=np.tile(np.eye(3), (3, 1, 1)), forces=np.zeros((3, 3)))
>>> len(t)
3
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _json as strict_json
from .._atomic import atomic_write_bytes
from ..rotations import matrix_from_quaternion, quaternion_from_matrix
from .errors import DataFormatError

__all__ = [
    "Track",
    "TaskSpace",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "UNITS",
    "save_taskspace",
    "load_taskspace",
    "write_taskspace_csv",
    "read_taskspace_csv",
    "read_taskspace",
    "jsonable",
    "KNOWN_INSTRUMENTS",
]

FORMAT_NAME = "cyclopt-taskspace"
FORMAT_VERSION = 1
#: Units of the arrays in a TaskSpace and in its files.
UNITS = {"times": "s", "positions": "m", "rotations": "1 (rotation matrix, tip frame in S)",
         "forces": "N (external load on the tip, in S)", "torques": "N*m (about the tip, in S)"}
_FIELDS = ("times", "positions", "rotations", "forces", "torques")


def _as(name, value, shape_tail, n=None):
    a = np.ascontiguousarray(np.asarray(value, dtype=float))
    if a.shape[1:] != shape_tail or (n is not None and a.shape[0] != n):
        want = ("N",) + shape_tail if n is None else (n,) + shape_tail
        raise ValueError(f"Track.{name}: expected shape {want}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Track:
    """One instrument's tip trajectory with loads, in the scaffold frame S.

    Attributes
    ----------
    times : (N,)
        Seconds, non-decreasing.
    positions : (N, 3)
        Tip positions, m.
    rotations : (N, 3, 3)
        Tip rotations R_tip.
    forces : (N, 3)
        External force on the tip, N.
    torques : (N, 3)
        External torque on the tip, N·m (zeros if not measured).
    """

    times: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    forces: np.ndarray
    # None (the default) becomes zeros in __post_init__, so after construction it is always an array.
    torques: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self):
        times = _as("times", np.asarray(self.times, dtype=float)[:, None], (1,))[:, 0]
        n = times.shape[0]
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", _as("positions", self.positions, (3,), n))
        object.__setattr__(self, "rotations", _as("rotations", self.rotations, (3, 3), n))
        object.__setattr__(self, "forces", _as("forces", self.forces, (3,), n))
        tau = np.zeros((n, 3)) if self.torques is None else self.torques
        object.__setattr__(self, "torques", _as("torques", tau, (3,), n))
        if n and np.any(np.diff(times) < 0):
            i = int(np.flatnonzero(np.diff(times) < 0)[0]) + 1
            raise ValueError(f"Track.times goes backwards at sample {i} ({times[i - 1]} s → {times[i]} s)")

    def __len__(self) -> int:
        return self.times.shape[0]

    def subset(self, index) -> "Track":
        """The samples at ``index`` (mask or integer indices), as a new Track."""
        return Track(self.times[index], self.positions[index], self.rotations[index],
                     self.forces[index], self.torques[index])

    @property
    def centroid(self) -> np.ndarray:
        """``(3,)`` mean tip position, m."""
        return self.positions.mean(axis=0)


@dataclass(frozen=True, eq=False)
class TaskSpace:
    """Tracks per instrument plus metadata (JSON-serialisable dict)."""

    tracks: dict[str, Track]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, instrument: str) -> Track:
        try:
            return self.tracks[instrument]
        except KeyError:
            raise KeyError(f"no instrument {instrument!r} in the task-space; it has {sorted(self.tracks)}") from None

    @property
    def instruments(self) -> list[str]:
        return list(self.tracks)

    @property
    def n_samples(self) -> int:
        """Total number of samples over all instruments."""
        return sum(len(t) for t in self.tracks.values())

    def save(self, path) -> Path:
        """Write to ``path``: ``.npz`` (lossless) or ``.csv`` (plain). See :func:`save_taskspace`."""
        path = Path(path)
        if path.suffix.lower() == ".csv":
            return write_taskspace_csv(self, path)
        return save_taskspace(self, path)

    @classmethod
    def load(cls, path) -> "TaskSpace":
        """Read a ``.npz`` or ``.csv`` task-space file (by extension)."""
        return read_taskspace(path)

    def subset(self, indices: dict[str, Any], meta: dict | None = None) -> "TaskSpace":
        """A new TaskSpace with ``tracks[k].subset(indices[k])`` (instruments not in ``indices`` are kept)."""
        tracks = {k: (t.subset(indices[k]) if k in indices else t) for k, t in self.tracks.items()}
        return TaskSpace(tracks, dict(self.meta) if meta is None else meta)


# --------------------------------------------------------------------------- JSON

def jsonable(obj):
    """``obj`` with numpy scalars/arrays, paths and tuples turned into JSON types.

    Non-finite floats become ``None`` (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


# --------------------------------------------------------------------------- NPZ

def save_taskspace(taskspace: TaskSpace, path) -> Path:
    """Save losslessly as a NumPy ``.npz`` archive (format ``cyclopt-taskspace`` v1).

    The archive holds a JSON ``header`` (format, version, units, instrument
    order, metadata) and, per instrument ``k``, float64 arrays ``k.times (N,)``,
    ``k.positions (N, 3)``, ``k.rotations (N, 3, 3)``, ``k.forces (N, 3)``,
    ``k.torques (N, 3)``. No pickles. Written to a temporary name, then renamed.

    Examples
    --------
    >>> import tempfile, numpy as np
    >>> t = Track(np.arange(2.0), np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)), np.ones((2, 3)))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     ts = load_taskspace(save_taskspace(TaskSpace({"left": t}, {"note": "x"}), d + "/t.npz"))
    >>> ts.meta["note"], ts["left"].forces.tolist()
    ('x', [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    """
    header = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "units": UNITS,
              "instruments": list(taskspace.tracks), "meta": jsonable(taskspace.meta)}
    # Any: numpy's stub for savez has a typed allow_pickle keyword that **arrays would otherwise clash with.
    arrays: dict[str, Any] = {"header": np.array(strict_json.dumps(header))}
    for name, track in taskspace.tracks.items():
        if "." in name or not name:
            raise ValueError(f"instrument name {name!r} must be non-empty and contain no '.'")
        for f in _FIELDS:
            arrays[f"{name}.{f}"] = np.asarray(getattr(track, f), dtype=np.float64)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(Path(path), buf.getvalue())


def load_taskspace(path, *, rotations: str = "repair") -> TaskSpace:
    """Load a task-space saved by :func:`save_taskspace`.

    Raises :class:`DataFormatError` (naming the file) for a file that is not
    a cyclopt task-space, a newer format version, or missing arrays, and
    (:func:`cyclopt.data.checks.check_taskspace`, with ``rotations``) for an
    empty track, a non-finite or implausible value, or a tip rotation that is
    not one (naming the instrument and the sample).
    """
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except Exception as exc:  # zipfile/ValueError: not an npz at all
        raise DataFormatError(path, None, f"not a cyclopt task-space .npz file ({exc})") from None
    try:
        return _load_npz(path, z, rotations)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:  # a damaged member
        raise DataFormatError(path, None, f"damaged .npz archive ({type(exc).__name__}: {exc})") from None


def _load_npz(path, z, rotations: str) -> TaskSpace:
    with z:
        if "header" not in z.files:
            raise DataFormatError(path, None, "no 'header' entry: not a cyclopt task-space .npz file")
        try:
            header = json.loads(str(z["header"]))
        except json.JSONDecodeError as exc:
            raise DataFormatError(path, None, f"header is not valid JSON ({exc})") from None
        if header.get("format") != FORMAT_NAME:
            raise DataFormatError(path, None, f"format is {header.get('format')!r}, expected {FORMAT_NAME!r}")
        if not isinstance(header.get("version"), int) or header["version"] > FORMAT_VERSION:
            raise DataFormatError(path, None, f"format version {header.get('version')!r} is not supported "
                                  f"(this cyclopt reads versions up to {FORMAT_VERSION})")
        tracks = {}
        for name in header.get("instruments", []):
            missing = [f"{name}.{f}" for f in _FIELDS if f"{name}.{f}" not in z.files]
            if missing:
                raise DataFormatError(path, None, f"missing arrays {missing}")
            try:
                tracks[name] = Track(*(z[f"{name}.{f}"] for f in _FIELDS))
            except ValueError as exc:
                raise DataFormatError(path, None, f"instrument {name!r}: {exc}") from None
    from .checks import check_taskspace

    return check_taskspace(TaskSpace(tracks, header.get("meta", {})), source=path, rotations=rotations)


# --------------------------------------------------------------------------- CSV

_CSV_COLUMNS = ["instrument", "time (s)", "x (m)", "y (m)", "z (m)", "qw", "qx", "qy", "qz",
                "fx (N)", "fy (N)", "fz (N)", "tx (N-m)", "ty (N-m)", "tz (N-m)"]
_UNIT_FACTORS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "force": {"n": 1.0, "mn": 1e-3},
    "torque": {"n-m": 1.0, "nm": 1.0, "n*m": 1.0, "n·m": 1.0, "n.m": 1.0, "n-mm": 1e-3, "nmm": 1e-3,
               "n*mm": 1e-3, "n·mm": 1e-3, "mn-m": 1e-3, "mnm": 1e-3},
}
_CSV_KINDS = {"time": "time", "x": "length", "y": "length", "z": "length", "fx": "force", "fy": "force",
              "fz": "force", "tx": "torque", "ty": "torque", "tz": "torque"}


def write_taskspace_csv(taskspace: TaskSpace, path) -> Path:
    """Export as a plain CSV (one row per sample, units in the column names).

    Lines starting with ``#`` carry the format name and version, the frame
    (``S``) and the metadata as one line of JSON; other tools can skip them
    (``pandas.read_csv(path, comment="#")``). Numbers are written with 17
    significant digits, so positions, quaternions and loads read back exactly;
    rotations go through a quaternion (error ~1e-16).
    """
    out = io.StringIO()
    out.write(f"# {FORMAT_NAME} csv, version {FORMAT_VERSION}\n")
    out.write("# frame: S (scaffold frame); quaternion scalar-first (w, x, y, z), tip frame in S; "
              "force/torque: external load on the tip, in S, torque about the tip\n")
    out.write("# meta: " + strict_json.dumps(jsonable(taskspace.meta)) + "\n")
    w = csv.writer(out, lineterminator="\n")
    w.writerow(_CSV_COLUMNS)
    for name, t in taskspace.tracks.items():
        q = quaternion_from_matrix(t.rotations) if len(t) else np.zeros((0, 4))
        block = np.column_stack([t.times, t.positions, q, t.forces, t.torques])
        for row in block:
            out.write(name + "," + ",".join(repr(float(v)) for v in row) + "\n")
    return atomic_write_bytes(Path(path), out.getvalue().encode())


def _parse_column(path, line, col: str):
    """``'x (mm)'`` → ``('x', factor)``; quaternion columns have no unit."""
    col = col.strip()
    name, unit = col, None
    if "(" in col and col.endswith(")"):
        name, unit = col[: col.index("(")].strip(), col[col.index("(") + 1: -1].strip()
    elif "[" in col and col.endswith("]"):
        name, unit = col[: col.index("[")].strip(), col[col.index("[") + 1: -1].strip()
    key = name.lower()
    if key in ("qw", "qx", "qy", "qz", "instrument"):
        return key, 1.0
    if key not in _CSV_KINDS:
        return key, None  # unknown column: reported, ignored
    kind = _CSV_KINDS[key]
    if unit is None:
        raise DataFormatError(path, line, f"column {col!r} has no unit; write e.g. '{name} ({next(iter(_UNIT_FACTORS[kind]))})'")
    factor = _UNIT_FACTORS[kind].get(unit.lower().replace(" ", ""))
    if factor is None:
        raise DataFormatError(path, line, f"column {col!r}: unknown {kind} unit {unit!r} "
                              f"(known: {', '.join(_UNIT_FACTORS[kind])})")
    return key, factor


#: Instrument names a task-space CSV may use unless the caller names others.
KNOWN_INSTRUMENTS = ("left", "right")
#: Per-column magnitude limits of the CSV reader (SI): beyond them a cell is corrupt or in the wrong unit.
_CSV_LIMITS = {"time": 1e6, "x": 100.0, "y": 100.0, "z": 100.0, "qw": 1e6, "qx": 1e6, "qy": 1e6, "qz": 1e6,
               "fx": 1e4, "fy": 1e4, "fz": 1e4, "tx": 1e3, "ty": 1e3, "tz": 1e3}
_CSV_SI = {"time": "s", "x": "m", "y": "m", "z": "m", "fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"}


def read_taskspace_csv(path, *, instrument: str = "left", instruments=KNOWN_INSTRUMENTS) -> TaskSpace:
    """Read the plain task-space CSV (ours, or another tool's with the same columns).

    Columns are found by name, in any order, with their units: ``time (s|ms)``,
    ``x y z (m|mm|cm)``, ``qw qx qy qz`` (scalar-first; normalised on reading),
    ``fx fy fz (N)``, optional ``tx ty tz (N-m|N-mm)`` (zeros if absent), optional
    ``instrument`` (else every row belongs to ``instrument``). ``#`` lines are
    comments; ``# meta: {json}`` restores the metadata.

    Parameters
    ----------
    path : path-like
    instrument : str
        The instrument of every row when there is no ``instrument`` column.
    instruments : collection of str or None
        The names an ``instrument`` column may hold (default ``left``, ``right``;
        pass the set a study names, or None for any).

    Raises :class:`DataFormatError` with the file and line for text that is
    not UTF-8, an unknown format version, a missing header or column, an
    unknown unit, no data rows, a short or long row, a non-numeric, NaN,
    infinite or implausibly large cell (beyond 100 m, 10 kN, 1 kN·m, 10⁶ s),
    an instrument name not in ``instruments``, a repeated time (a duplicated
    row) or time going backwards within an instrument, a zero or non-unit
    quaternion (norm off 1 by more than 10 %).
    """
    from .checks import read_text

    path = Path(path)
    text = read_text(path, strict=True)
    lines = text.splitlines()
    meta: dict = {}
    header_line = None
    for i, line in enumerate(lines, start=1):
        if line.startswith("#"):
            if line.lstrip("# ").startswith(FORMAT_NAME):
                head = line.lstrip("# ")[len(FORMAT_NAME):].strip()
                ver = head.split("version", 1)[1].strip() if "version" in head else None
                if ver != str(FORMAT_VERSION):
                    raise DataFormatError(path, i, f"{FORMAT_NAME} csv version {ver!r} is not supported "
                                          f"(this cyclopt reads version {FORMAT_VERSION})")
            if line.startswith("# meta:"):
                try:
                    meta = json.loads(line[len("# meta:"):])
                except json.JSONDecodeError as exc:
                    raise DataFormatError(path, i, f"meta line is not valid JSON ({exc})") from None
            continue
        if line.strip():
            header_line = i
            break
    if header_line is None:
        raise DataFormatError(path, None, "no header row (expected columns " + ",".join(_CSV_COLUMNS) + ")")
    cols = next(csv.reader([lines[header_line - 1]]))
    parsed = [_parse_column(path, header_line, c) for c in cols]
    index = {k: (j, f) for j, (k, f) in enumerate(parsed) if f is not None}
    required = ["time", "x", "y", "z", "qw", "qx", "qy", "qz", "fx", "fy", "fz"]
    missing = [k for k in required if k not in index]
    if missing:
        raise DataFormatError(path, header_line, f"missing column(s) {missing}; header is {cols}")
    rows: dict[str, list] = {}
    numeric = [k for k in required + ["tx", "ty", "tz"] if k in index]
    for i in range(header_line, len(lines)):
        line = lines[i]
        if not line.strip() or line.startswith("#"):
            continue
        cells = line.split(",")
        if len(cells) != len(cols):
            what = "truncated file: " if i == len(lines) - 1 and not text.endswith("\n") and len(cells) < len(cols) else ""
            raise DataFormatError(path, i + 1, f"{what}row has {len(cells)} cells, the header has {len(cols)}")
        name = cells[index["instrument"][0]].strip() if "instrument" in index else instrument
        if "instrument" in index and instruments is not None and name not in instruments:
            raise DataFormatError(path, i + 1, f"instrument {name!r} is not one of {sorted(instruments)}")
        vals = []
        for k in numeric:
            j, f = index[k]
            try:
                v = float(cells[j]) * f
            except ValueError:
                raise DataFormatError(path, i + 1, f"column {j + 1} ({cols[j]!r}): {cells[j]!r} is not a number") from None
            if not math.isfinite(v):
                raise DataFormatError(path, i + 1, f"column {j + 1} ({cols[j]!r}): {cells[j]!r} is not a finite "
                                      "number (a task-space has no missing samples: drop the row)")
            if abs(v) > _CSV_LIMITS[k]:
                raise DataFormatError(path, i + 1, f"column {j + 1} ({cols[j]!r}): {cells[j]!r} is implausibly large "
                                      f"(|value| > {_CSV_LIMITS[k]:g} {_CSV_SI.get(k, '')}): a corrupt cell or a wrong unit")
            vals.append(v)
        rows.setdefault(name, []).append((i + 1, vals))
    if not rows:
        raise DataFormatError(path, header_line, "no data rows after the header: an empty task-space")
    tracks = {}
    for name, rs in rows.items():
        a = np.array([v for _, v in rs])
        t = a[:, 0]
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            ln = rs[back[0] + 1][0]
            raise DataFormatError(path, ln, f"time goes backwards for instrument {name!r} "
                                  f"({t[back[0]]:.6g} s → {t[back[0] + 1]:.6g} s)")
        same = np.flatnonzero(np.diff(t) == 0)
        if same.size:
            raise DataFormatError(path, rs[same[0] + 1][0], f"instrument {name!r} has a second sample at "
                                  f"{t[same[0]]:.6g} s (line {rs[same[0]][0]} has the first): a duplicated row?")
        q = a[:, 4:8]
        norm = np.linalg.norm(q, axis=1)
        if np.any(norm < 1e-9):
            ln = rs[int(np.flatnonzero(norm < 1e-9)[0])][0]
            raise DataFormatError(path, ln, "zero quaternion")
        off = np.flatnonzero(np.abs(norm - 1.0) > 0.1)
        if off.size:
            raise DataFormatError(path, rs[int(off[0])][0], f"quaternion (qw, qx, qy, qz) has norm {norm[off[0]]:.6g}, "
                                  "not 1 (within 10 %): a corrupt cell?")
        tau = a[:, 11:14] if a.shape[1] >= 14 else np.zeros((len(a), 3))
        tracks[name] = Track(t, a[:, 1:4], matrix_from_quaternion(q), a[:, 8:11], tau)
    ignored = [c for c, (k, f) in zip(cols, parsed) if f is None]
    if ignored:
        meta = dict(meta)
        meta.setdefault("csv_ignored_columns", ignored)
    from .checks import check_taskspace

    return check_taskspace(TaskSpace(tracks, meta), source=path)


def read_taskspace(path, *, rotations: str = "repair") -> TaskSpace:
    """Read a task-space file, ``.npz`` or ``.csv`` by extension, validated
    (:func:`cyclopt.data.checks.check_taskspace`; ``rotations``: ``"repair"`` or ``"refuse"``
    a rotation off by more than the tolerance; the CSV's quaternions are normalised on reading)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return read_taskspace_csv(path)
    return load_taskspace(path, rotations=rotations)
