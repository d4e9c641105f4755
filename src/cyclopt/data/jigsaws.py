"""Reader for the JIGSAWS kinematics layout (da Vinci recordings) → :class:`TaskSpace`.

JIGSAWS (Gao et al., "JHU-ISI Gesture and Skill Assessment Working Set
(JIGSAWS)", M2CAI 2014) ships, per trial, a whitespace-separated text file
with one line per 30 Hz frame and 76 columns (1-based):

======  ==========================================================
1-19    master tool manipulator left (MTML)
20-38   master tool manipulator right (MTMR)
39-57   patient-side manipulator 1 (PSM1, "slave left")
58-76   patient-side manipulator 2 (PSM2, "slave right")
======  ==========================================================

Each 19-column block is: tip position x, y, z (3, m), tip rotation matrix
(9, row-major), tip linear velocity (3), tip angular velocity (3), gripper
angle (1). Only positions and rotations are used; velocities and the gripper
angle are checked to be numbers and otherwise ignored. JIGSAWS has no force
or torque data: every load of the task-space is zero, and ``meta`` says so.

The instrument (tool) axis of our tip frame (MODEL.md: the tip frame's x
axis) is one column of the JIGSAWS rotation, chosen by ``axis_column``
(``"+z"`` by default: the approach axis of the da Vinci tool-tip frame; check
it on your data). The other two axes follow cyclically so the frame stays
right-handed. The positions stay in the recording's frame (the camera or
robot base frame, not S): place the task in the scaffold with
:func:`cyclopt.workspace.placement.place_taskspace` (``cyclopt place`` or
``cyclopt ingest --jigsaws ... --place``).

Examples
--------
>>> import tempfile, pathlib, numpy as np
>>> row = " ".join(["0"] * 38 + (["0.01", "0.02", "0.03"] + "1 0 0 0 1 0 0 0 1".split() + ["0"] * 7) * 2)
>>> p = pathlib.Path(tempfile.mkdtemp()) / "Suturing_B001.txt"
>>> _ = p.write_text((row + "\\n") * 4)
>>> ts = read_jigsaws(p)
>>> sorted(ts.tracks), len(ts["left"]), ts["left"].times.tolist()[:2]
(['left', 'right'], 4, [0.0, 0.03333333333333333])
>>> ts["left"].rotations[0][:, 0].tolist()  # tip x axis = JIGSAWS z column
[0.0, 0.0, 1.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..rotations import nearest_rotations as _nearest_rotations
from .checks import MAX_COORDINATE_M, first_implausible, read_text
from .errors import DataFormatError
from .taskspace import TaskSpace, Track, jsonable

__all__ = [
    "JIGSAWS_COLUMNS",
    "JIGSAWS_RATE_HZ",
    "MANIPULATORS",
    "axis_permutation",
    "format_jigsaws_report",
    "parse_manipulators",
    "read_jigsaws",
]

#: Columns per frame in a JIGSAWS kinematics file.
JIGSAWS_COLUMNS = 76
#: Frame rate of the JIGSAWS kinematics, Hz.
JIGSAWS_RATE_HZ = 30.0
#: Manipulator name → first (1-based) column of its 19-column block.
MANIPULATORS = {"mtml": 1, "mtmr": 20, "psm1": 39, "psm2": 58}
_ALIASES = {"left": "psm1", "right": "psm2", "slave-left": "psm1", "slave-right": "psm2",
            "master-left": "mtml", "master-right": "mtmr"}
_BLOCK = 19


@dataclass(frozen=True)
class _Manip:
    track: str
    name: str
    first: int  # 1-based first column


def parse_manipulators(spec) -> dict[str, str]:
    """Normalise a manipulator choice to ``{track name: manipulator}``.

    ``spec`` is a mapping (``{"left": "psm1"}``), a sequence of names
    (``["psm1", "psm2"]``: PSM1 → track ``left``, PSM2 → ``right``, MTML →
    ``mtml``...) or a string ``"psm1,psm2"`` / ``"left=psm1,right=psm2"``.
    ``left``/``right`` alone mean PSM1/PSM2.

    Examples
    --------
    >>> parse_manipulators("psm2")
    {'right': 'psm2'}
    >>> parse_manipulators("tool=psm1")
    {'tool': 'psm1'}
    """
    default_track = {"psm1": "left", "psm2": "right", "mtml": "mtml", "mtmr": "mtmr"}
    if isinstance(spec, str):
        items = [s.strip() for s in spec.split(",") if s.strip()]
    elif isinstance(spec, dict):
        items = [f"{k}={v}" for k, v in spec.items()]
    else:
        items = [str(s) for s in spec]
    if not items:
        raise ValueError("manipulators: choose at least one of psm1, psm2, mtml, mtmr")
    out: dict[str, str] = {}
    for it in items:
        track, _, name = it.partition("=") if "=" in it else ("", "", it)
        key = name.strip().lower()
        key = _ALIASES.get(key, key)
        if key not in MANIPULATORS:
            raise ValueError(f"manipulators: unknown manipulator {name!r} (known: psm1 = left = columns 39-57, "
                             f"psm2 = right = columns 58-76, mtml = 1-19, mtmr = 20-38)")
        track = track.strip() or default_track[key]
        if not track or "." in track:
            raise ValueError(f"manipulators: track name {track!r} must be non-empty and contain no '.'")
        if track in out:
            raise ValueError(f"manipulators: track {track!r} given twice")
        out[track] = key
    return out


def axis_permutation(axis_column: str) -> np.ndarray:
    """The fixed rotation ``P (3, 3)`` with ``R_tip = R_jigsaws @ P``.

    ``axis_column`` (``"+x"``, ``"-x"``, ``"+y"``, ``"-y"``, ``"+z"``, ``"-z"``)
    names the column of the JIGSAWS rotation that is the instrument axis
    (our tip x). The next column (cyclically) becomes our y; for a negative
    axis our z is negated too, so ``det P = +1``.

    Examples
    --------
    >>> axis_permutation("+z").astype(int).tolist()
    [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
    >>> round(float(np.linalg.det(axis_permutation("-y"))), 12)
    1.0
    """
    s = str(axis_column).strip().lower()
    sign = -1.0 if s.startswith("-") else 1.0
    s = s.lstrip("+-")
    if s not in ("x", "y", "z"):
        raise ValueError(f"axis_column must be one of +x, -x, +y, -y, +z, -z, got {axis_column!r}")
    k = "xyz".index(s)
    P = np.zeros((3, 3))
    P[k, 0] = sign
    P[(k + 1) % 3, 1] = 1.0
    P[(k + 2) % 3, 2] = sign
    return P


def read_jigsaws(path, *, manipulators="psm1,psm2", axis_column: str = "+z", subsample: int = 1,
                 rate: float = JIGSAWS_RATE_HZ, rotation_tolerance: float = 1e-2,
                 bad_rotations: str = "orthonormalise") -> TaskSpace:
    """Read a JIGSAWS kinematics file into a :class:`TaskSpace` (recording frame, zero loads).

    Parameters
    ----------
    path : path-like
        The ``.txt`` kinematics file (76 whitespace-separated numbers per line).
    manipulators : str, sequence or dict
        Which manipulators become which tracks (:func:`parse_manipulators`);
        default PSM1 → ``left`` (columns 39-57), PSM2 → ``right`` (58-76).
    axis_column : str
        The column of the JIGSAWS rotation that is the instrument axis (:func:`axis_permutation`).
    subsample : int
        Keep every ``subsample``-th frame (1: all).
    rate : float
        Frame rate, Hz (JIGSAWS: 30); sample ``i`` (0-based, before subsampling) is at ``i / rate`` s.
    rotation_tolerance : float
        A rotation ``R`` counts as non-orthonormal when ``max |RᵀR − I| >
        rotation_tolerance`` or ``det R`` differs from 1 by more than it.
    bad_rotations : {"orthonormalise", "refuse"}
        What to do with a non-orthonormal one: replace it by the nearest
        rotation (SVD; counted in ``meta``), or raise. Every rotation is
        projected onto the nearest rotation anyway (the file's 6-7 digits are
        not exactly orthonormal); one whose determinant is ≤ 0.5 (a reflection
        or a degenerate matrix) is always refused.

    Returns
    -------
    TaskSpace
        Positions (m) and tip rotations in the recording's frame, zero forces
        and torques, ``meta["jigsaws"]`` with the file, columns, counts,
        rotation statistics, and ``meta["loads"]`` saying there are none.

    Raises
    ------
    DataFormatError
        Naming the file and line: a wrong number of columns, a non-numeric
        or non-finite cell, a non-orthonormal rotation (with ``"refuse"``, or
        a reflection), an empty file.
    """
    path = Path(path)
    if bad_rotations not in ("orthonormalise", "refuse"):
        raise ValueError(f"bad_rotations must be 'orthonormalise' or 'refuse', got {bad_rotations!r}")
    if int(subsample) != subsample or subsample < 1:
        raise ValueError(f"subsample must be a positive integer, got {subsample!r}")
    subsample = int(subsample)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
    if not (math.isfinite(rotation_tolerance) and rotation_tolerance > 0):
        raise ValueError(f"rotation_tolerance must be positive, got {rotation_tolerance!r}")
    chosen = [_Manip(t, m, MANIPULATORS[m]) for t, m in parse_manipulators(manipulators).items()]
    P = axis_permutation(axis_column)

    text = read_text(path, strict=True)  # a binary or non-UTF-8 file: named, with the line and the byte
    rows, line_no = [], []
    raw = text.splitlines()
    for i, line in enumerate(raw, start=1):
        cells = line.split()
        if not cells:
            continue
        if len(cells) != JIGSAWS_COLUMNS:
            raise DataFormatError(path, i, f"{len(cells)} columns, a JIGSAWS kinematics frame has {JIGSAWS_COLUMNS}")
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            j = next(j for j, c in enumerate(cells) if not _is_float(c))
            raise DataFormatError(path, i, f"column {j + 1}: {cells[j]!r} is not a number") from None
        rows.append(vals)
        line_no.append(i)
    if not rows:
        raise DataFormatError(path, None, "no data lines: not a JIGSAWS kinematics file (76 numbers per line)")
    a = np.array(rows)
    lines_at = np.array(line_no)
    bad = ~np.isfinite(a)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        cell = raw[lines_at[r] - 1].split()[c]
        raise DataFormatError(path, int(lines_at[r]), f"column {c + 1}: {cell!r} is not finite")

    for m in chosen:
        # The Motive reader's limit: a position beyond any capture volume is a corrupt cell or a unit slip.
        c0 = m.first - 1
        far = first_implausible(a[:, c0:c0 + 3], MAX_COORDINATE_M)
        if far is not None:
            r, c = far
            raise DataFormatError(path, int(lines_at[r]), f"{m.name} column {c0 + c + 1}: position "
                                  f"{a[r, c0 + c]:.6g} m is beyond any plausible workspace ({MAX_COORDINATE_M:g} m "
                                  "from the origin): a corrupt cell, or not metres")
    frames = np.arange(len(a))
    keep = frames[::subsample]
    tracks, per = {}, {}
    for m in chosen:
        c0 = m.first - 1
        pos = a[:, c0:c0 + 3]
        Rj = a[:, c0 + 3:c0 + 12].reshape(-1, 3, 3)  # row-major
        dev = np.abs(np.einsum("nki,nkj->nij", Rj, Rj) - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(Rj)
        dev = np.maximum(dev, np.abs(det - 1.0))
        flip = det <= 0.5
        if flip.any():
            r = int(np.flatnonzero(flip)[0])
            raise DataFormatError(path, int(lines_at[r]), f"{m.name} (columns {m.first + 3}-{m.first + 11}): rotation "
                                  f"has determinant {det[r]:.4g}, not a rotation (a reflection or degenerate)")
        out_tol = dev > rotation_tolerance
        if out_tol.any() and bad_rotations == "refuse":
            r = int(np.flatnonzero(out_tol)[0])
            raise DataFormatError(path, int(lines_at[r]), f"{m.name} (columns {m.first + 3}-{m.first + 11}): rotation "
                                  f"is not orthonormal (max |RᵀR − I|, |det − 1| = {dev[r]:.3g} > tolerance "
                                  f"{rotation_tolerance:g}); use bad_rotations='orthonormalise' to project it")
        R = _nearest_rotations(Rj) @ P
        tracks[m.track] = Track(keep / rate, pos[keep], R[keep], np.zeros((len(keep), 3)), np.zeros((len(keep), 3)))
        per[m.track] = {"manipulator": m.name, "columns": [m.first, m.first + _BLOCK - 1],
                        "frames_read": len(a), "kept": len(keep),
                        "rotations_orthonormalised": int(out_tol[keep].sum()),
                        "rotations_orthonormalised_all_frames": int(out_tol.sum()),
                        "max_rotation_deviation": float(dev.max()),
                        "loads": "none in JIGSAWS: zeros"}
    meta = {
        "sources": {"jigsaws": str(path)},
        "format": "JIGSAWS kinematics (Gao et al., M2CAI 2014)",
        "frame": "recording (JIGSAWS camera/robot frame, not S): place it in the scaffold before use",
        "rate_hz": rate / subsample,
        "loads": "none: JIGSAWS has no force data; every force and torque is zero",
        "jigsaws": {"file": str(path), "frames": len(a), "subsample": subsample, "rate_hz": rate,
                    "axis_column": axis_column, "axis_permutation": P.tolist(),
                    "rotation_tolerance": rotation_tolerance, "bad_rotations": bad_rotations,
                    "length_unit": "m", "instruments": per},
    }
    from .checks import check_taskspace

    # Positions implausible for any room (a 1e308 cell) are refused here, as in the other readers.
    return check_taskspace(TaskSpace(tracks, jsonable(meta)), source=path)


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def format_jigsaws_report(taskspace: TaskSpace) -> str:
    """A plain-text table of what :func:`read_jigsaws` read and kept (from ``meta["jigsaws"]``)."""
    j = taskspace.meta.get("jigsaws", {})
    inst = j.get("instruments", {})
    rows = [("", *inst.keys())]
    for label, k in (("manipulator", "manipulator"), ("frames read", "frames_read"), ("kept", "kept"),
                     ("rotations orthonormalised", "rotations_orthonormalised"),
                     ("max rotation deviation", "max_rotation_deviation"), ("loads", "loads")):
        rows.append((label, *[(f"{inst[n][k]:.2g}" if isinstance(inst[n][k], float) else str(inst[n][k]))
                              for n in inst]))
    rows.append(("columns (1-based)", *[f"{inst[n]['columns'][0]}-{inst[n]['columns'][1]}" for n in inst]))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in rows]
    out.append(f"JIGSAWS {j.get('file')}: {j.get('frames')} frames at {j.get('rate_hz'):g} Hz, every "
               f"{j.get('subsample')} kept; instrument axis = column {j.get('axis_column')} of R; "
               f"positions in the recording's frame (not S)")
    return "\n".join(out)
