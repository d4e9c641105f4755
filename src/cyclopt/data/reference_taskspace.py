"""The seed's reference implementation's task-space text files (``TP_TYPE 1/2/3``): reader and writer.

Format (``../shared/seed/reference-implementation.md``): first line ``TP_TYPE k``, then one
sample per line, whitespace-separated:

- k = 1: ``x y z`` (mm);
- k = 2: ``x y z α_y α_z`` (angles in rad); tip rotation ``R = R_z(α_z) R_y(α_y)`` (no roll), tool
  direction ``R e_x``;
- k = 3: as 2, plus ``f_x f_y f_z``, the sample's tip force in N in the base frame (the external
  load on the tip; it replaces the reference's file-wide end-effector force).

The base frame has x along the scaffold axis pointing distally, the scaffold at x ∈ [−L_s, 0] and
z up; MODEL.md's S has the scaffold at x ∈ [0, L_s] with the same axes, so ``p_S = p + (L_s, 0, 0)``
and rotations and forces are unchanged. Our tip frame's x is the tool axis pointing distally
(MODEL.md), which is the reference's tool direction ``R e_x``, so ``R_tip = R_z(α_z) R_y(α_y)``.

TP_TYPE 1 has no orientation: every tip rotation is taken as the identity (the tool along the
scaffold axis), and ``meta["reference_format"]["orientation"]`` says so. TP_TYPE 1 and 2 have no
per-sample force: forces are zero (the reference applies its parameter file's end-effector
forces; add the load in the study). The files have no time: sample i is at ``i`` seconds
(``meta`` says so). Torques are zero in every type.

Examples
--------
>>> import tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "right.txt")
>>> _ = open(p, "w").write("TP_TYPE 2\\n20 1.5 -3 0.1 0.7\\n")
>>> ts = read_reference_taskspace(p, scaffold_length=0.06, instrument="right")
>>> (ts["right"].positions[0] * 1e3).round(9).tolist()
[80.0, 1.5, -3.0]
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_text
from ..rotations import rot_y, rot_z
from .checks import MAX_FORCE_N, check_taskspace, read_text
from .errors import DataFormatError
from .taskspace import TaskSpace, Track

__all__ = ["read_reference_table", "read_reference_taskspace", "write_reference_taskspace", "format_reference_report",
           "TP_COLUMNS"]

#: Numbers per sample line for each TP_TYPE, and what they are.
TP_COLUMNS = {1: ("x (mm)", "y (mm)", "z (mm)"),
              2: ("x (mm)", "y (mm)", "z (mm)", "alpha_y (rad)", "alpha_z (rad)"),
              3: ("x (mm)", "y (mm)", "z (mm)", "alpha_y (rad)", "alpha_z (rad)", "f_x (N)", "f_y (N)", "f_z (N)")}
#: A task whose tips move but fit in a box this small (bounding-box diagonal, in the file's "mm") is in metres.
_MIN_EXTENT_MM = 1.0
#: Beyond this a coordinate is not millimetres in front of a scaffold (10 m).
_MAX_COORD_MM = 1e4
_MAX_SCAFFOLD_M = 1.0


def _tip_rotations(alpha_y: np.ndarray, alpha_z: np.ndarray) -> np.ndarray:
    """``R_z(α_z) R_y(α_y)`` for each sample: ``(N,)`` angles → ``(N, 3, 3)``."""
    return np.stack([rot_z(az) @ rot_y(ay) for ay, az in zip(alpha_y, alpha_z)]) if len(alpha_y) else \
        np.zeros((0, 3, 3))


def read_reference_table(path) -> tuple[int, np.ndarray, tuple[int, int]]:
    """The numbers of a ``TP_TYPE 1/2/3`` file as written (mm, rad, N), checked line by line.

    The one parser of the format: :func:`read_reference_taskspace` (ingest) and the seed's
    reference model (:func:`cyclopt.seedmodel.read_task_file`) both read through it.

    Returns
    -------
    tp_type : int
    table : (N, 3 | 5 | 8) float
        One row per sample, the columns of :data:`TP_COLUMNS`.
    lines : (int, int)
        The file's line numbers (1-based) of the first and last sample.

    Raises
    ------
    DataFormatError
        As :func:`read_reference_taskspace`.
    """
    path = Path(path)
    lines = read_text(path, strict=True).splitlines()
    first = next((k for k, line in enumerate(lines) if line.strip()), None)
    if first is None:
        raise DataFormatError(path, 1, "empty file: expected 'TP_TYPE 1', 'TP_TYPE 2' or 'TP_TYPE 3'")
    head = lines[first].split()
    if len(head) != 2 or head[0] != "TP_TYPE" or head[1] not in ("1", "2", "3"):
        raise DataFormatError(path, first + 1, f"expected 'TP_TYPE 1', 'TP_TYPE 2' or 'TP_TYPE 3', got "
                              f"{lines[first].strip()[:40]!r}")
    tp = int(head[1])
    names = TP_COLUMNS[tp]
    rows, where = [], []
    for k in range(first + 1, len(lines)):
        cells = lines[k].split()
        if not cells:
            continue
        if len(cells) != len(names):
            raise DataFormatError(path, k + 1, f"TP_TYPE {tp} lines hold {len(names)} numbers "
                                  f"({' '.join(n.split(' ')[0] for n in names)}), this one {len(cells)}")
        vals = []
        for j, c in enumerate(cells):
            try:
                v = float(c)
            except ValueError:
                raise DataFormatError(path, k + 1, f"column {j + 1} ({names[j]}): {c!r} is not a number") from None
            if not math.isfinite(v):
                raise DataFormatError(path, k + 1, f"column {j + 1} ({names[j]}): {c!r} is not a finite number")
            limit, why = ((_MAX_COORD_MM, "mm: beyond any scaffold (10 m)") if j < 3 else
                          (2 * math.pi, "rad: beyond ±2π (degrees where radians belong?)") if j < 5 else
                          (MAX_FORCE_N, "N: beyond 10 kN"))
            if abs(v) > limit:
                raise DataFormatError(path, k + 1, f"column {j + 1} ({names[j]}): {c} {why}")
            vals.append(v)
        rows.append(vals)
        where.append(k + 1)
    if not rows:
        raise DataFormatError(path, first + 2, f"no samples after 'TP_TYPE {tp}' (truncated file?)")
    a = np.asarray(rows, float)
    p_mm = a[:, :3]
    if len(a) > 1:
        extent = float(np.linalg.norm(p_mm.max(axis=0) - p_mm.min(axis=0)))
        # Tips all at one point (a tilt grid about one pose) say nothing about the unit; a task that
        # moves, but by less than a millimetre, was written in metres.
        if 0 < extent < _MIN_EXTENT_MM:
            raise DataFormatError(path, where[0], f"the {len(a)} tip positions fit in {extent:.3g} mm: the file's "
                                  "lengths are millimetres; these look like metres")
    return tp, a, (where[0], where[-1])


def read_reference_taskspace(path, scaffold_length: float, *, instrument: str = "left") -> TaskSpace:
    """Read a ``TP_TYPE 1/2/3`` task-space file into a one-track :class:`TaskSpace` in S, SI.

    Parameters
    ----------
    path : path-like
    scaffold_length : float
        L_s, m: the base frame's scaffold spans x ∈ [−L_s, 0], S's x ∈ [0, L_s].
    instrument : str
        The track's name (``left`` or ``right``).

    Returns
    -------
    TaskSpace
        One track: positions ``(N, 3)`` m in S, rotations ``(N, 3, 3)`` (identity for TP_TYPE 1),
        forces ``(N, 3)`` N (zeros unless TP_TYPE 3), torques zeros, times ``arange(N)`` s.

    Raises
    ------
    DataFormatError
        Naming the file and line: a first line that is not ``TP_TYPE 1``, ``2`` or ``3``; a sample
        line with the wrong count of numbers, a cell that is not a finite number (naming the
        column), an angle beyond ±2π (degrees?), a force beyond 10 kN, a coordinate beyond 10 m; a
        file without samples; a task whose tips move but fit in 1 mm (metres written where mm belong).
    ValueError
        ``scaffold_length`` not in (0, 1] m.
    """
    path = Path(path)
    if not (isinstance(scaffold_length, (int, float)) and math.isfinite(scaffold_length)
            and 0 < scaffold_length <= _MAX_SCAFFOLD_M):
        raise ValueError(f"scaffold length {scaffold_length!r} m must be in (0, {_MAX_SCAFFOLD_M:g}] m "
                         "(millimetres given as metres?)")
    tp, a, lines_read = read_reference_table(path)
    p_mm = a[:, :3]
    p_s = p_mm * 1e-3 + np.array([scaffold_length, 0.0, 0.0])
    n = len(a)
    R = _tip_rotations(a[:, 3], a[:, 4]) if tp >= 2 else np.tile(np.eye(3), (n, 1, 1))
    f = a[:, 5:8].copy() if tp == 3 else np.zeros((n, 3))
    meta = {"frame": "S", "sources": {"reference_taskspace": str(path)},
            "reference_format": {
                "tp_type": tp, "scaffold_length_m": float(scaffold_length), "instrument": instrument,
                "samples": n, "lines": list(lines_read),
                "transform": "p_S = p_base + (L_s, 0, 0); rotations and forces unchanged (same axes)",
                "orientation": ("not in the file (TP_TYPE 1): every tip rotation set to the identity, the tool "
                                "along the scaffold axis" if tp == 1 else "R_tip = R_z(alpha_z) R_y(alpha_y), no roll"),
                "loads": ("per-sample tip force from the file (N, base frame = S axes); torques zero" if tp == 3 else
                          "not in the file: zeros (the reference applies its parameter file's end-effector forces)"),
                "times": "none in the file: sample i at i s"}}
    # The one validation every reader ends with (docs/data.md "Every task-space validated in one place").
    return check_taskspace(TaskSpace({instrument: Track(np.arange(n, dtype=float), p_s, R, f)}, meta), source=path)


def write_reference_taskspace(path, taskspace: TaskSpace, tp_type: int, scaffold_length: float, *,
                              instrument: str | None = None, lossy: bool = False) -> Path:
    """Write one track as a ``TP_TYPE 1/2/3`` file (mm, rad, the reference's base frame).

    Parameters
    ----------
    path : path-like
    taskspace : TaskSpace
    tp_type : 1, 2 or 3
    scaffold_length : float
        L_s, m: ``p_base = p_S − (L_s, 0, 0)``.
    instrument : str, optional
        The track to write (default: the only one).
    lossy : bool
        The format holds no roll about the tool direction, no torque, and (TP_TYPE 1/2) no force
        and (TP_TYPE 1) no orientation. By default a track that has them is refused; with
        ``lossy=True`` they are dropped.

    Returns
    -------
    Path
        Written to a temporary name, then renamed. Numbers with 17 significant digits, so a
        roll-free track reads back to rounding.
    """
    if tp_type not in TP_COLUMNS:
        raise ValueError(f"tp_type must be 1, 2 or 3, got {tp_type!r}")
    if instrument is None:
        if len(taskspace.tracks) != 1:
            raise ValueError(f"the task-space has {len(taskspace.tracks)} tracks ({', '.join(taskspace.tracks)}); "
                             "name the instrument to write")
        instrument = next(iter(taskspace.tracks))
    tr = taskspace[instrument]
    d = tr.rotations[:, :, 0]
    alpha_z = np.arctan2(d[:, 1], d[:, 0])
    alpha_y = np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    if not lossy:
        lost = []
        if tp_type >= 2:
            back = _tip_rotations(alpha_y, alpha_z)
            if np.abs(back - tr.rotations).max(initial=0.0) > 1e-9:
                lost.append("a roll about the tool direction")
        elif np.abs(tr.rotations - np.eye(3)).max(initial=0.0) > 1e-12:
            lost.append("orientations")
        if tp_type < 3 and np.any(tr.forces):
            lost.append("forces")
        if np.any(tr.torques):
            lost.append("torques")
        if lost:
            raise ValueError(f"TP_TYPE {tp_type} cannot hold the track's {', '.join(lost)}; "
                             "pass lossy=True to drop them")
    p = (tr.positions - np.array([scaffold_length, 0.0, 0.0])) * 1e3
    cols = [p] + ([alpha_y[:, None], alpha_z[:, None]] if tp_type >= 2 else []) + ([tr.forces] if tp_type == 3 else [])
    table = np.column_stack(cols)
    body = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in table)
    return atomic_write_text(Path(path), f"TP_TYPE {tp_type}\n{body}\n")


def format_reference_report(taskspace: TaskSpace) -> str:
    """What :func:`read_reference_taskspace` read, from ``meta["reference_format"]`` (plain text)."""
    m = taskspace.meta["reference_format"]
    tr = taskspace[m["instrument"]]
    lo, hi = tr.positions.min(axis=0) * 1e3, tr.positions.max(axis=0) * 1e3
    return "\n".join([
        f"read {m['samples']} samples (TP_TYPE {m['tp_type']}, lines {m['lines'][0]}-{m['lines'][1]}) as the "
        f"{m['instrument']} instrument; scaffold length {1e3 * m['scaffold_length_m']:g} mm: x_S = x + L_s",
        "tips in S (mm): " + ", ".join(f"{a} {l:.1f}..{h:.1f}" for a, l, h in zip("xyz", lo, hi)),
        f"orientation: {m['orientation']}",
        f"loads: {m['loads']}",
        f"times: {m['times']}"])
