"""OptiTrack Motive CSV export (format versions 1.1 and 1.2-1.25, docs/data.md): reader and writer.

Layout (1-based rows; ``../shared/realdata/README.md``)::

    1  Format Version,1.23,Take Name,...,Export Frame Rate,120.0,...,Rotation Type,Quaternion,Length Units,Meters,...
    2  (empty)
    3  ,Type,Rigid Body,Rigid Body,...,Marker,...
    4  ,Name,Grasper,Grasper,...
    5  ,ID,1,1,...
    6  ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,...
    7  Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,...
    8+ data; an occluded sample is a row of empty cells for that asset

Reading converts once, at this boundary: lengths to metres, quaternions from
Motive's ``(X, Y, Z, W)`` to scalar-first ``(w, x, y, z)``, Euler exports
(degrees) to quaternions. Coordinates stay in Motive's world frame (Y up by
default); registration into S happens later (:mod:`cyclopt.data.pipeline`).

Examples
--------
>>> import numpy as np, tempfile, os
>>> d = tempfile.mkdtemp()
>>> t = np.arange(3) / 120
>>> body = MotiveBody("Tool", np.zeros((3, 3)) + [0.1, 0.2, 0.3], np.tile([1.0, 0, 0, 0], (3, 1)))
>>> path = write_motive(os.path.join(d, "take.csv"), t, [body])
>>> take = read_motive(path)
>>> take.rigid_body("Tool").positions[0].tolist()
[0.1, 0.2, 0.3]
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_text
from .checks import MAX_COORDINATE_M, MAX_RATE_HZ, MAX_TIME_S, MIN_ROOM_EXTENT_M, first_implausible, read_text
from .errors import DataFormatError

__all__ = ["RigidBody", "MotiveTake", "MotiveBody", "MotiveLayout", "MOTIVE_VERSIONS", "TIME_LABELS",
           "read_motive", "write_motive", "LENGTH_UNITS"]

#: Motive's length units → metres.
LENGTH_UNITS = {"meters": 1.0, "centimeters": 0.01, "millimeters": 0.001}
_EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
#: The second cell of the axis row: Motive 1.22+ writes ``Time (Seconds)``, 1.21 and earlier ``Time``.
TIME_LABELS = ("Time (Seconds)", "Time")
_ROW_LABELS = ("Type", "Name", "ID", "Parent")
#: Unlabelled description rows, by their count (Motive 1.21 writes no 'Type'/'Name'/'ID' labels).
_UNLABELLED_ROWS = {4: ("Type", "Name", "ID", "quantity"), 5: ("Type", "Name", "ID", "Parent", "quantity")}
_ASSET_TYPES = ("Rigid Body", "Rigid Body Marker", "Marker", "Bone", "Bone Marker")
_MAX_HEADER_LINES = 40


@dataclass(frozen=True, eq=False)
class RigidBody:
    """One rigid body of a take, in Motive's world frame, SI.

    Attributes
    ----------
    name, asset_id : str
    positions : (N, 3)
        Pivot-point positions, m; NaN where occluded.
    quaternions : (N, 4)
        Scalar-first unit quaternions; NaN where occluded.
    mean_marker_error : (N,) or None
        m, NaN where occluded.
    valid : (N,) bool
        Sample tracked (every pose cell present).
    """

    name: str
    asset_id: str
    positions: np.ndarray
    quaternions: np.ndarray
    mean_marker_error: np.ndarray | None
    valid: np.ndarray
    columns: tuple[int, ...] = ()


@dataclass(frozen=True, eq=False)
class MotiveTake:
    """A parsed Motive export.

    Attributes
    ----------
    path : Path
    header : dict
        Row-1 key/value pairs, as strings.
    frame_rate : float
        Export frame rate, Hz.
    length_unit : str
        As written (``Meters``...); arrays are in metres regardless.
    rotation_type : str
        ``Quaternion`` or an Euler order such as ``XYZ``.
    frames : (N,) int
    times : (N,)
        Seconds, Motive's clock.
    rigid_bodies : dict[str, RigidBody]
    markers : dict[str, (N, 3) ndarray]
        Marker and rigid-body-marker positions, m, NaN where occluded.
    first_data_line : int
        1-based line of the first data row (line of sample i is ``first_data_line + i``).
    """

    path: Path
    header: dict
    frame_rate: float
    length_unit: str
    rotation_type: str
    frames: np.ndarray
    times: np.ndarray
    rigid_bodies: dict
    markers: dict
    first_data_line: int
    marker_types: dict = field(default_factory=dict)
    #: 1-based line that names the assets (the Name row; format 1.1: the rigidbodycount row), for messages.
    names_line: int | None = 4

    def rigid_body(self, name: str) -> RigidBody:
        """The rigid body called ``name``; the error lists the ones present."""
        try:
            return self.rigid_bodies[name]
        except KeyError:
            have = ", ".join(repr(n) for n in self.rigid_bodies) or "none"
            raise DataFormatError(self.path, self.names_line,
                                  f"no rigid body named {name!r}; the file has: {have}") from None

    def __len__(self) -> int:
        return self.frames.shape[0]


def _split(line: str) -> list[str]:
    # Motive quotes only asset IDs and never puts commas inside a field.
    return [c[1:-1] if len(c) >= 2 and c[0] == '"' and c[-1] == '"' else c for c in line.split(",")]


def _euler_to_quaternion(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic rotations in ``order`` (e.g. ``XYZ``: R = R_x R_y R_z), degrees → (w, x, y, z)."""
    from scipy.spatial.transform import Rotation

    ok = np.all(np.isfinite(angles_deg), axis=1)
    q = np.full((angles_deg.shape[0], 4), np.nan)
    if np.any(ok):
        xyzw = Rotation.from_euler(order.upper(), angles_deg[ok], degrees=True).as_quat()
        q[ok] = xyzw[:, [3, 0, 1, 2]]
    return q


def _header_rows(path: Path, lines: list[str]) -> dict[str, int]:
    """0-based line index of each column-description row: ``Type``, ``Name``, ``ID``, ``Parent``, ``quantity``, ``axis``.

    Labelled rows (``,Type,...``; Motive 1.22 and later) are found by their label, the quantity row
    (``,,Rotation,...``) is the one unlabelled row among them. Without labels (``,,Rigid Body,...``;
    Motive 1.21 and earlier) the rows are taken in order: Type, Name, ID, [Parent,] quantity.
    A missing or unexpected row is named by the line where it belongs.
    """
    desc: list[tuple[int, list[str]]] = []
    axis = None
    i = 1
    while i < min(len(lines), _MAX_HEADER_LINES):
        cells = _split(lines[i])
        if cells and cells[0] == "Frame":
            axis = i
            break
        if all(c.strip() == "" for c in cells):  # the empty row 2 (or a blank line)
            i += 1
            continue
        if cells[0] != "":
            raise DataFormatError(path, i + 1, f"unexpected header row starting with {cells[0]!r}: the rows that "
                                  "describe the columns start with an empty cell (',Type,...', ',Name,...', "
                                  "',ID,...', ',,Position,...') and the column row with 'Frame'")
        desc.append((i, cells))
        i += 1
    if axis is None:
        at = desc[-1][0] + 2 if desc else min(len(lines), 3)
        trunc = " (the file ends there: truncated?)" if at >= len(lines) else ""
        raise DataFormatError(path, min(at, len(lines)), f"missing header row 'Frame,Time (Seconds),...'{trunc}")
    first_at = desc[0][0] + 1 if desc else axis + 1
    labelled = {c[1]: k for k, c in desc if len(c) > 1 and c[1] in _ROW_LABELS}
    unlabelled = [k for k, c in desc if not (len(c) > 1 and c[1] in _ROW_LABELS)]
    rows: dict[str, int] = {}
    if labelled:
        rows.update(labelled)
        if len(unlabelled) > 1:
            raise DataFormatError(path, unlabelled[1] + 1, "a second header row without a label: rows 3-6 are "
                                  "',Type,...', ',Name,...', ',ID,...', [',Parent,...',] and one ',,Position,...'")
        if unlabelled:
            rows["quantity"] = unlabelled[0]
        for key in ("Type", "Name"):
            if key not in rows:
                raise DataFormatError(path, first_at, f"missing header row ',{key},...'")
    else:
        order = _UNLABELLED_ROWS.get(len(unlabelled))
        if order is None:
            raise DataFormatError(path, first_at, "missing header row ',Type,...': the rows before 'Frame,...' have "
                                  f"no labels and there are {len(unlabelled)} of them; expected 4 (Type, Name, ID, "
                                  "quantity; Motive 1.21) or 5 (with Parent)")
        rows.update(zip(order, unlabelled))
    types = [c for c in _split(lines[rows["Type"]])[2:] if c]
    if types and not any(t in _ASSET_TYPES for t in types):
        raise DataFormatError(path, rows["Type"] + 1, f"expected the asset types ({', '.join(_ASSET_TYPES)}) in the "
                              f"Type row, got {sorted(set(types))[:4]}")
    rows["axis"] = axis
    return rows


def read_motive(path) -> MotiveTake:
    """Read a Motive CSV export (format 1.2x, any header variant, or the row-typed 1.1) into SI arrays.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    MotiveTake

    Raises
    ------
    DataFormatError
        With the file and line: not a Motive export or an unsupported version,
        an unknown length unit or rotation type, a missing header row, a
        truncated file or short row, a non-numeric cell (naming the asset and
        column), frames or times going backwards.
    """
    path = Path(path)
    text = read_text(path, strict=False)
    lines = text.splitlines()
    if lines and lines[0].split(",")[0].strip().lower() in _LEGACY_ROWS:
        return _read_legacy(path, lines)
    if not lines or not lines[0].startswith("Format Version"):
        raise DataFormatError(path, 1, "not a Motive CSV export: line 1 must start with 'Format Version' (format "
                              "1.2x) or with a row type such as 'info' or 'comment' (format 1.1)")
    for sep, label in ((";", "semicolons"), ("\t", "tabs")):
        if lines[0].count(sep) > lines[0].count(","):
            raise DataFormatError(path, 1, f"fields are separated by {label} ({sep!r}), Motive exports use commas: "
                                  "the file was re-saved with another separator (a spreadsheet's locale?); "
                                  "export it again from Motive or convert the separator to ','")
    first = _split(lines[0])
    header = {first[i].strip(): first[i + 1].strip() for i in range(0, len(first) - 1, 2)}
    version = header.get("Format Version", "")
    if not re.fullmatch(r"1\.2\d*", version):
        raise DataFormatError(path, 1, f"Motive CSV format version {version!r} is not supported (expected 1.2x, "
                              "or the row-typed format 1.1)")
    unit = header.get("Length Units")
    if unit is None:
        raise DataFormatError(path, 1, "header has no 'Length Units'")
    if unit.lower() not in LENGTH_UNITS:
        raise DataFormatError(path, 1, f"unknown length unit {unit!r} (known: Meters, Centimeters, Millimeters)")
    scale = LENGTH_UNITS[unit.lower()]
    rot_type = header.get("Rotation Type", "Quaternion")
    if rot_type != "Quaternion" and rot_type.upper() not in _EULER_ORDERS:
        raise DataFormatError(path, 1, f"unknown rotation type {rot_type!r} (known: Quaternion, "
                              + ", ".join(_EULER_ORDERS) + ")")
    rate_text = header.get("Export Frame Rate") or header.get("Capture Frame Rate")
    try:
        if rate_text is None:
            raise TypeError("no frame rate in the header")
        rate = float(rate_text)
    except (TypeError, ValueError):
        raise DataFormatError(path, 1, f"Export Frame Rate {rate_text!r} is not a number") from None
    if not 0 < rate <= MAX_RATE_HZ:
        raise DataFormatError(path, 1, f"Export Frame Rate {rate_text!r} is not a frame rate (0 < rate ≤ {MAX_RATE_HZ:g} Hz)")

    rows = _header_rows(path, lines)
    types = _split(lines[rows["Type"]])
    names = _split(lines[rows["Name"]])
    ids = _split(lines[rows["ID"]]) if "ID" in rows else [""] * len(types)
    quants = _split(lines[rows["quantity"]]) if "quantity" in rows else [""] * len(types)
    axes = _split(lines[rows["axis"]])
    width = len(axes)
    time_label = axes[1] if len(axes) > 1 else ""
    if len(axes) < 2 or time_label not in TIME_LABELS:
        raise DataFormatError(path, rows["axis"] + 1, "expected 'Frame,Time (Seconds)' or 'Frame,Time' to start the "
                              f"row, got {axes[:2]}")

    def cell(row, j):
        return row[j] if j < len(row) else ""

    # Group columns per asset; columns without a type and a name (Motive 3's optional TimeCode) are not ours.
    assets: dict[tuple, dict] = {}
    for j in range(2, width):
        typ, name = cell(types, j), cell(names, j)
        if not typ and not name:
            continue
        a = assets.setdefault((typ, name), {"id": cell(ids, j), "cols": {}})
        a["cols"][(cell(quants, j), cell(axes, j))] = j
    used = [0, 1] + sorted(j for a in assets.values() for j in a["cols"].values())

    first_data = rows["axis"] + 1  # 0-based index of first data line
    data_lines = lines[first_data:]
    while data_lines and not data_lines[-1].strip():
        data_lines.pop()
    if not data_lines:
        raise DataFormatError(path, first_data + 1, "no data rows after the header (truncated file?)")
    n = len(data_lines)
    table = []
    for k, line in enumerate(data_lines):
        c = line.split(",")
        if len(c) != width:
            ln = first_data + k + 1
            if k == n - 1 and not text.endswith(("\n", "\r")):
                raise DataFormatError(path, ln, f"truncated file: last row has {len(c)} of {width} cells")
            raise DataFormatError(path, ln, f"row has {len(c)} cells, the header has {width}")
        table.append(c)
    arr = np.array(table, dtype=object)[:, used]
    # Vectorised number parsing of the columns read; on failure find the offending cell for the message.
    numbers = np.full((n, width), np.nan)
    try:
        numbers[:, used] = np.where(arr == "", "nan", arr).astype(float)
    except ValueError:
        for k, row in enumerate(table):
            for j in used:
                v = row[j]
                if v != "":
                    try:
                        float(v)
                    except ValueError:
                        what = "Frame" if j == 0 else time_label if j == 1 else \
                            f"{cell(names, j)} {cell(quants, j)} {cell(axes, j)}".strip()
                        raise DataFormatError(path, first_data + k + 1,
                                              f"column {j + 1} ({what}): {v!r} is not a number") from None
        raise
    frames_f, times = numbers[:, 0], numbers[:, 1]
    for j_, (arr_, label, lim) in enumerate(((frames_f, "Frame", 2.0**53), (times, time_label, MAX_TIME_S))):
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(~np.isfinite(arr_) | (np.abs(arr_) > lim))
        if bad.size:
            v = table[bad[0]][j_]
            what = ("empty" if v == "" else f"{v!r} is not a finite" if not np.isfinite(arr_[bad[0]])
                    else f"{v!r} is an implausible")
            raise DataFormatError(path, first_data + bad[0] + 1, f"{what} {label} cell" +
                                  ("" if v == "" or not np.isfinite(arr_[bad[0]]) else f" (|value| > {lim:g})"))
    d = np.diff(frames_f)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0]) + 1
        raise DataFormatError(path, first_data + k + 1,
                              f"frame number does not increase ({int(frames_f[k - 1])} → {int(frames_f[k])})")
    d = np.diff(times)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0]) + 1
        raise DataFormatError(path, first_data + k + 1, f"time goes backwards ({times[k - 1]} s → {times[k]} s)")

    def what_col(j):
        return f"{cell(names, j)} {cell(quants, j)} {cell(axes, j)}".strip()

    def check_coords(values, cols_, asset):
        # ±inf or a coordinate beyond any capture volume: a corrupt cell or a unit slip, not an occlusion.
        bad = first_implausible(values, MAX_COORDINATE_M)
        if bad is not None:
            i_, j_ = bad
            raise DataFormatError(path, first_data + i_ + 1, f"column {cols_[j_] + 1} ({what_col(cols_[j_])}): "
                                  f"{table[i_][cols_[j_]]!r} {unit} is {values[i_, j_]:.6g} m from the origin, "
                                  f"beyond any capture volume ({MAX_COORDINATE_M:g} m): a corrupt cell, or "
                                  f"Length Units {unit!r} wrong (millimetres labelled {unit}?)")

    bodies, markers, marker_types = {}, {}, {}
    for (typ, name), a in assets.items():
        cols = a["cols"]
        pos_cols = [cols.get(("Position", ax)) for ax in "XYZ"]
        if typ in ("Rigid Body", "Bone"):
            if rot_type == "Quaternion":
                rc = [cols.get(("Rotation", ax)) for ax in "XYZW"]
            else:
                rc = [cols.get(("Rotation", ax)) for ax in "XYZ"]
            if None in rc or None in pos_cols:
                raise DataFormatError(path, rows["axis"] + 1, f"rigid body {name!r} lacks Rotation/Position columns")
            pos = numbers[:, pos_cols] * scale
            check_coords(pos, pos_cols, name)
            if rot_type == "Quaternion":
                xyzw = numbers[:, rc]
                with np.errstate(invalid="ignore", over="ignore"):
                    norm = np.linalg.norm(xyzw, axis=1)
                    off = np.flatnonzero(np.isinf(xyzw).any(axis=1) | (np.abs(norm - 1.0) > 0.05))
                if off.size:
                    i_ = int(off[0])
                    raise DataFormatError(path, first_data + i_ + 1, f"rigid body {name!r}: rotation "
                                          f"{[table[i_][c] for c in rc]} (X, Y, Z, W) is not a unit quaternion "
                                          f"(norm {norm[i_]:.6g}): a corrupt cell")
                q = xyzw[:, [3, 0, 1, 2]]
                with np.errstate(invalid="ignore"):
                    q = q / np.linalg.norm(q, axis=1, keepdims=True)
            else:
                ang = numbers[:, rc]
                bad = first_implausible(ang, 720.0)
                if bad is not None:
                    raise DataFormatError(path, first_data + bad[0] + 1, f"column {rc[bad[1]] + 1} "
                                          f"({what_col(rc[bad[1]])}): {table[bad[0]][rc[bad[1]]]!r} is not an "
                                          "angle in degrees (|angle| ≤ 720)")
                q = _euler_to_quaternion(ang, rot_type)
            valid = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(q), axis=1)
            pos[~valid] = np.nan
            q[~valid] = np.nan
            # 'Mean Marker Error' (1.22+), 'Error Per Marker' (older exports), whatever the axis cell says.
            mce = next((j for (qty, _), j in cols.items() if "error" in qty.lower()), None)
            err = None if mce is None else numbers[:, mce] * scale
            bodies[name] = RigidBody(name, a["id"], pos, q, err, valid, tuple(sorted(cols.values())))
        elif None not in pos_cols:
            markers[name] = numbers[:, pos_cols] * scale
            check_coords(markers[name], pos_cols, name)
            marker_types[name] = typ
    if scale != 1.0:
        tracked = [b.positions[b.valid] for b in bodies.values()] + [m[np.isfinite(m).all(axis=1)] for m in markers.values()]
        tracked = [p for p in tracked if len(p)]
        if tracked:
            reach = max(float(np.abs(p).max()) for p in tracked)
            if reach < MIN_ROOM_EXTENT_M:
                raise DataFormatError(path, 1, f"Length Units is {unit!r}, but every tracked position lies within "
                                      f"{1e3 * reach:.3g} mm of the origin (no capture volume is that small): the "
                                      "values look like metres; fix 'Length Units' in line 1 (Meters)")
    return MotiveTake(path, header, rate, unit, rot_type, frames_f.astype(np.int64), times, bodies, markers,
                      first_data + 1, marker_types, rows["Name"] + 1)


#: First cells of the row-typed format 1.1 (every row says what it is).
_LEGACY_ROWS = ("comment", "righthanded", "lefthanded", "info", "rigidbody", "frame")
#: Per tracked rigid body in a format-1.1 frame row: ID, x, y, z, qx, qy, qz, qw, yaw, pitch, roll.
_LEGACY_BODY = 11
#: Per marker in a format-1.1 frame row: x, y, z, id, name.
_LEGACY_MARKER = 5


def _read_legacy(path: Path, lines: list[str]) -> MotiveTake:
    """The row-typed format 1.1 (Motive 1.x before the columnar 1.2 layout); metres, right-handed.

    Rows: ``comment,...``; ``righthanded`` / ``lefthanded``; ``info,version,1.1``,
    ``info,framecount,N``, ``info,rigidbodycount,K`` followed by K definition rows
    ``rigidbody,NAME,ID,M,x1,y1,z1,...``; then per frame ``frame,INDEX,TIME,K',`` K' tracked bodies
    of ``ID,x,y,z,qx,qy,qz,qw,yaw,pitch,roll``, ``M',`` M' markers of ``x,y,z,id,name``; after a
    frame, optional ``rigidbody,...`` rows of per-body detail (not read). A body missing from a
    frame (or written with '#' cells) is occluded there. Layout as read by public parsers of the
    format (docs/data.md), not from OptiTrack documentation.
    """
    info: dict[str, str] = {}
    defs: dict[str, str] = {}  # ID -> name
    defs_line = None
    frames: list[int] = []
    times: list[float] = []
    poses: list[tuple[int, dict]] = []
    mk: list[dict] = []
    i = 0
    while i < len(lines):
        cells = [c.strip() for c in lines[i].split(",")]
        kind = cells[0].lower()
        ln = i + 1
        if kind == "lefthanded":
            raise DataFormatError(path, ln, "left-handed coordinates: export the take right-handed (the reader does "
                                  "not mirror a frame)")
        if kind == "info" and len(cells) > 2:
            info[cells[1].lower()] = cells[2]
            if cells[1].lower() == "rigidbodycount" and not frames:
                defs_line = ln
                try:
                    k_defs = int(cells[2])
                except ValueError:
                    raise DataFormatError(path, ln, f"rigidbodycount {cells[2]!r} is not a whole number") from None
                for k in range(k_defs):
                    if i + 1 + k >= len(lines):
                        raise DataFormatError(path, len(lines), f"the file ends inside the {k_defs} rigid-body "
                                              "definitions (truncated?)")
                    d = [c.strip() for c in lines[i + 1 + k].split(",")]
                    if d[0].lower() != "rigidbody" or len(d) < 3:
                        raise DataFormatError(path, i + 2 + k, f"expected rigid-body definition {k + 1} of {k_defs} "
                                              "('rigidbody,NAME,ID,...')")
                    defs[d[2]] = d[1]
                i += k_defs
        elif kind == "frame":
            try:
                frame, t, nb = int(cells[1]), float(cells[2]), int(cells[3])
            except (IndexError, ValueError):
                raise DataFormatError(path, ln, "frame row must start 'frame,INDEX,TIME,BODIES'") from None
            row: dict[str, np.ndarray] = {}
            j = 4
            for _ in range(nb):
                entry = cells[j:j + _LEGACY_BODY]
                if len(entry) < _LEGACY_BODY:
                    raise DataFormatError(path, ln, f"frame {frame}: {nb} rigid bodies announced, the row ends "
                                          f"after {(j - 4) // _LEGACY_BODY}")
                j += _LEGACY_BODY
                if any("#" in c for c in entry):  # an untracked body, as the format marks it
                    continue
                if entry[0] not in defs:
                    raise DataFormatError(path, ln, f"frame {frame}: rigid body ID {entry[0]!r} is not defined "
                                          f"(defined: {', '.join(defs) or 'none'})")
                try:
                    row[defs[entry[0]]] = np.array([float(c) for c in entry[1:8]])
                except ValueError:
                    raise DataFormatError(path, ln, f"frame {frame}: rigid body {defs[entry[0]]!r} has a cell that "
                                          f"is not a number: {entry[1:8]}") from None
            markers_here: dict[str, np.ndarray] = {}
            if j < len(cells) and cells[j] != "":
                try:
                    nm = int(cells[j])
                except ValueError:
                    raise DataFormatError(path, ln, f"frame {frame}: marker count {cells[j]!r} is not a whole "
                                          "number") from None
                for k in range(nm):
                    m = cells[j + 1 + _LEGACY_MARKER * k: j + 1 + _LEGACY_MARKER * (k + 1)]
                    if len(m) < _LEGACY_MARKER:
                        raise DataFormatError(path, ln, f"frame {frame}: {nm} markers announced, the row ends "
                                              f"after {k}")
                    if any("#" in c for c in m[:3]):
                        continue
                    try:
                        markers_here[m[4] or f"marker {m[3]}"] = np.array([float(c) for c in m[:3]])
                    except ValueError:
                        raise DataFormatError(path, ln, f"frame {frame}: marker {m[4]!r}: {m[:3]} are not "
                                              "numbers") from None
            frames.append(frame)
            times.append(t)
            poses.append((ln, row))
            mk.append(markers_here)
        elif kind not in _LEGACY_ROWS and kind != "":
            raise DataFormatError(path, ln, f"unknown row type {cells[0]!r} in a format-1.1 file (known: "
                                  f"{', '.join(_LEGACY_ROWS)})")
        i += 1
    version = info.get("version")
    if version is None or not re.fullmatch(r"1\.1\d*", version):
        raise DataFormatError(path, 1, f"row-typed Motive export of format version {version!r}: only 1.1 is known "
                              "(an 'info,version,1.1' row)")
    if not frames:
        raise DataFormatError(path, len(lines), "no frame rows (truncated file?)")
    fr = np.asarray(frames, np.int64)
    tm = np.asarray(times, float)
    for arr_, label in ((fr, "frame number does not increase"), (tm, "time goes backwards")):
        bad = np.flatnonzero(np.diff(arr_) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataFormatError(path, poses[k][0], f"{label} ({arr_[k - 1]} → {arr_[k]})")
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = float((fr[-1] - fr[0]) / (tm[-1] - tm[0])) if len(fr) > 1 else 0.0
    if not 0 < rate <= MAX_RATE_HZ:
        raise DataFormatError(path, poses[0][0], "cannot tell the frame rate from the frame numbers and times "
                              "(one frame, or times that do not advance with the frames)")
    n = len(fr)
    bodies = {}
    for aid, name in defs.items():
        pq = np.full((n, 7), np.nan)
        for k, (_, row) in enumerate(poses):
            if name in row:
                pq[k] = row[name]
        bad = first_implausible(pq[:, :3], MAX_COORDINATE_M)
        if bad is not None:
            raise DataFormatError(path, poses[bad[0]][0], f"rigid body {name!r}: a position "
                                  f"{pq[bad[0], bad[1]]:.6g} m from the origin, beyond any capture volume")
        with np.errstate(invalid="ignore"):
            norm = np.linalg.norm(pq[:, 3:], axis=1)
        off = np.flatnonzero(np.abs(norm - 1.0) > 0.05)
        if off.size:
            raise DataFormatError(path, poses[int(off[0])][0], f"rigid body {name!r}: rotation (qx, qy, qz, qw) "
                                  f"{pq[off[0], 3:].tolist()} is not a unit quaternion")
        q = pq[:, [6, 3, 4, 5]] / norm[:, None]
        valid = np.isfinite(pq).all(axis=1)
        bodies[name] = RigidBody(name, aid, pq[:, :3].copy(), q, None, valid)
    names = sorted({m for row in mk for m in row})
    markers = {}
    for mname in names:
        a = np.full((n, 3), np.nan)
        for k, row in enumerate(mk):
            if mname in row:
                a[k] = row[mname]
        markers[mname] = a
    header = {"Format Version": version, **{k: v for k, v in info.items() if k != "version"}}
    return MotiveTake(path, header, rate, "Meters", "Quaternion", fr, tm, bodies, markers, poses[0][0],
                      {m: "Marker" for m in markers}, defs_line)


def _write_legacy(path: Path, times, bodies, frames, markers) -> Path:
    """Format 1.1 (row-typed), metres, right-handed: see :func:`_read_legacy` for the layout."""
    out = ["comment,written by cyclopt (format 1.1 layout)", "righthanded", "info,version,1.1",
           f"info,framecount,{len(times)}", f"info,rigidbodycount,{len(bodies)}"]
    for k, b in enumerate(bodies):
        out.append(f"rigidbody,{b.name},{b.asset_id or k + 1},0")
    for i in range(len(times)):
        cells = ["frame", str(int(frames[i])), f"{times[i]:.6f}"]
        tracked = []
        for k, b in enumerate(bodies):
            p, q = np.asarray(b.positions[i], float), np.asarray(b.quaternions[i], float)
            if np.all(np.isfinite(p)) and np.all(np.isfinite(q)):
                # yaw, pitch, roll are written as zeros: the reader takes the quaternion.
                tracked.append([str(b.asset_id or k + 1)] + [f"{v:.6f}" for v in (*p, q[1], q[2], q[3], q[0])]
                               + ["0", "0", "0"])
        cells.append(str(len(tracked)))
        for t_ in tracked:
            cells += t_
        here = [(name, pos[i]) for name, pos in (markers or {}).items() if np.all(np.isfinite(pos[i]))]
        cells.append(str(len(here)))
        for k, (name, pos) in enumerate(here):
            cells += [f"{v:.6f}" for v in pos] + [str(k + 1), name]
        out.append(",".join(cells))
    return atomic_write_text(path, "\r\n".join(out) + "\r\n", newline="")


@dataclass(frozen=True, eq=False)
class MotiveBody:
    """A rigid body to write: ``positions (N, 3)`` m, ``quaternions (N, 4)`` scalar-first,
    NaN rows (or ``valid`` False) for occluded samples, optional ``mean_marker_error (N,)`` m."""

    name: str
    positions: np.ndarray
    quaternions: np.ndarray
    mean_marker_error: np.ndarray | None = None
    asset_id: str = ""


#: What each format version writes differently (``write_motive(version=...)``); see docs/data.md for the sources.
@dataclass(frozen=True)
class MotiveLayout:
    """What one format version writes: ``labels`` ('Type'/'Name'/'ID' in the second cell of rows 3-5),
    ``parent`` (a ',Parent,...' row, Motive 3.x), ``time`` (the time column's label), ``error`` (the
    rigid-body error column's quantity)."""

    labels: bool
    parent: bool
    time: str
    error: str


MOTIVE_VERSIONS = {
    "1.2": MotiveLayout(False, False, "Time", "Error Per Marker"),
    "1.21": MotiveLayout(False, False, "Time", "Mean Marker Error"),
    "1.22": MotiveLayout(True, False, "Time (Seconds)", "Mean Marker Error"),
    "1.23": MotiveLayout(True, False, "Time (Seconds)", "Mean Marker Error"),
    "1.24": MotiveLayout(True, False, "Time (Seconds)", "Mean Marker Error"),
    "1.25": MotiveLayout(True, True, "Time (Seconds)", "Mean Marker Error"),
}


def _marker_block(name, typ, aid, pos, scale, quality):
    """Header cells and values of one marker's columns (X, Y, Z [, Marker Quality])."""
    k = 4 if quality else 3
    head = ([typ] * k, [name] * k, [aid] * k, ["Position"] * 3 + ["Marker Quality"] * (k - 3), list("XYZ") + [""] * (k - 3))
    vals = np.asarray(pos, float) * scale
    if quality:
        vals = np.column_stack([vals, np.where(np.isfinite(vals).all(axis=1), 1.0, np.nan)])
    return head, vals


def write_motive(path, times, bodies, *, frames=None, length_unit: str = "Meters", take_name: str = "take",
                 capture_start: str = "2024-01-01 09.00.00.000 AM", frame_rate: float | None = None,
                 version: str = "1.23", rigid_body_markers: dict | None = None, markers: dict | None = None,
                 timecode: bool = False) -> Path:
    """Write rigid bodies as a Motive CSV export (quaternions, Y-up world, CRLF), by default format 1.23.

    Parameters
    ----------
    path : path-like
    times : (N,)
        Seconds.
    bodies : list of MotiveBody
    frames : (N,) int, optional
        Frame numbers (default ``round(times * frame_rate)``).
    length_unit : ``Meters`` or ``Millimeters`` (or ``Centimeters``)
    frame_rate : float, optional
        Default from the median time step.
    version : str
        Format version, one of :data:`MOTIVE_VERSIONS` (``1.21``: unlabelled header rows and ``Time``;
        ``1.25``: a ``Parent`` row and Motive 3's header keys; ...) or ``1.1`` (the row-typed layout,
        metres, no rigid-body markers).
    rigid_body_markers : dict, optional
        ``{body name: (N, M, 3) m}``: each body's solved marker positions, written after the body as
        ``Rigid Body Marker`` columns with a ``Marker Quality`` column each.
    markers : dict, optional
        ``{marker name: (N, 3) m}``: reconstructed markers (``Marker`` columns), NaN where occluded.
    timecode : bool
        A ``TimeCode`` column after the time (an option of Motive 3 exports).

    The default output (1.23, no markers) is byte-identical to what earlier versions wrote. The file
    goes to a temporary name, then is renamed into place.
    """
    if version not in MOTIVE_VERSIONS and version != "1.1":
        raise ValueError(f"version {version!r}: known Motive format versions are 1.1, {', '.join(MOTIVE_VERSIONS)}")
    path = Path(path)
    times = np.asarray(times, dtype=float)
    if frame_rate is None:
        frame_rate = float(1.0 / np.median(np.diff(times))) if len(times) > 1 else 120.0
    if frames is None:
        frames = np.rint(times * frame_rate).astype(np.int64)
    if version == "1.1":
        if length_unit != "Meters" or rigid_body_markers or timecode:
            raise ValueError("format 1.1 is written in metres, without rigid-body markers or a TimeCode")
        return _write_legacy(path, times, bodies, frames, markers)
    prof = MOTIVE_VERSIONS[version]
    scale = 1.0 / LENGTH_UNITS[length_unit.lower()]
    n = len(times)
    hdr = ["Format Version", version, "Take Name", take_name, "Take Notes", "", "Capture Frame Rate",
           f"{frame_rate:.6f}", "Export Frame Rate", f"{frame_rate:.6f}", "Capture Start Time", capture_start]
    if prof.parent:
        hdr += ["Capture Start Frame", str(int(frames[0]) if n else 0)]
    hdr += ["Total Frames in Take", str(n), "Total Exported Frames", str(n), "Rotation Type", "Quaternion",
            "Length Units", length_unit, "Coordinate Space", "Global"]
    lead = ["Frame", prof.time] + (["TimeCode"] if timecode else [])
    pad = [""] * (len(lead) - 2)
    labels = ("Type", "Name", "ID", "Parent") if prof.labels else ("", "", "", "")
    typ, nam, ids, par = ["", labels[0]] + pad, ["", labels[1]] + pad, ["", labels[2]] + pad, ["", labels[3]] + pad
    qty, ax = ["", ""] + pad, list(lead)
    prec = 6 if scale == 1.0 else 4 if scale == 100.0 else 3
    blocks, fmts = [], []
    extra_m = dict(rigid_body_markers or {})
    for k, b in enumerate(bodies):
        aid = b.asset_id or str(k + 1)
        typ += ["Rigid Body"] * 8
        nam += [b.name] * 8
        ids += [aid] * 8
        par += [""] * 8
        qty += ["Rotation"] * 4 + ["Position"] * 3 + [prof.error]
        ax += ["X", "Y", "Z", "W", "X", "Y", "Z", ""]
        q = np.asarray(b.quaternions, dtype=float)
        p = np.asarray(b.positions, dtype=float) * scale
        e = (np.full(n, 0.0002) if b.mean_marker_error is None else np.asarray(b.mean_marker_error)) * scale
        blocks.append(np.column_stack([q[:, 1], q[:, 2], q[:, 3], q[:, 0], p, e]))
        fmts.append(["{:.6f}"] * 4 + [f"{{:.{prec}f}}"] * 4)
        rbm = extra_m.pop(b.name, None)
        for m in range(0 if rbm is None else np.asarray(rbm).shape[1]):
            head, vals = _marker_block(f"{b.name}:Marker{m + 1}", "Rigid Body Marker", f"{aid}:{m + 1}",
                                       np.asarray(rbm)[:, m], scale, True)
            for col, h in zip((typ, nam, ids, qty, ax), head):
                col += h
            par += [b.name] * 4
            blocks.append(vals)
            fmts.append([f"{{:.{prec}f}}"] * 3 + ["{:.6f}"])
    if extra_m:
        raise ValueError(f"rigid_body_markers for {sorted(extra_m)}: no such body")
    for k, (name, pos) in enumerate((markers or {}).items()):
        head, vals = _marker_block(name, "Marker", f"M{k + 1}", pos, scale, False)
        for col, h in zip((typ, nam, ids, qty, ax), head):
            col += h
        par += [""] * 3
        blocks.append(vals)
        fmts.append([f"{{:.{prec}f}}"] * 3)
    desc = [typ, nam, ids] + ([par] if prof.parent else []) + [qty]
    out = [",".join(hdr), ""] + [",".join(r) for r in desc] + [",".join(ax)]
    for i in range(n):
        cells = [str(int(frames[i])), f"{times[i]:.6f}"]
        if timecode:
            cells.append(_timecode(times[i], frame_rate))
        for blk, fmt in zip(blocks, fmts):
            row = blk[i]
            # A body's error column or a marker's quality is written only with its pose.
            if not np.all(np.isfinite(row[: 7 if len(fmt) == 8 else 3])):
                cells += [""] * len(fmt)
            else:
                cells += [f.format(v) for f, v in zip(fmt, row)]
        out.append(",".join(cells))
    atomic_write_text(path, "\r\n".join(out) + "\r\n", newline="")
    return path


def _timecode(t: float, rate: float) -> str:
    """SMPTE-like ``hh:mm:ss:ff.ss`` (hours from the take's start) as Motive 3 writes in its TimeCode column."""
    whole = int(t)
    frame = (t - whole) * rate
    return f"{whole // 3600:02d}:{whole // 60 % 60:02d}:{whole % 60:02d}:{int(frame):02d}.{int(100 * (frame % 1)):02d}"
