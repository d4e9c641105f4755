"""Plausibility limits and checks shared by the readers: text decoding, finite values, sane sizes.

Every reader calls these at its boundary so that a non-finite or implausible
value stops with a :class:`~cyclopt.data.errors.DataFormatError` naming the
file (and line, where there is one), instead of travelling on into a
task-space (issue 16, ``docs/data.md`` "What is refused, what is repaired").

The limits are deliberately loose: they catch unit slips and corrupt cells,
not unusual but real recordings.

Examples
--------
>>> import numpy as np
>>> first_implausible(np.array([[0.1, 0.2], [np.inf, 0.0], [1e300, 0.0]]), 100.0)
(1, 0)
>>> first_implausible(np.zeros((3, 2)), 100.0) is None
True
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..rotations import nearest_rotations, rotation_deviation
from .errors import DataFormatError

__all__ = [
    "MAX_COORDINATE_M",
    "MAX_FORCE_N",
    "MAX_RATE_HZ",
    "MAX_TIME_S",
    "MAX_TIP_EXTENT_M",
    "MAX_TORQUE_NM",
    "MIN_ROOM_EXTENT_M",
    "ROTATION_REPAIR_LIMIT",
    "ROTATION_TOLERANCE",
    "TaskSpaceError",
    "check_taskspace",
    "first_implausible",
    "read_text",
]

#: No tracker's capture volume has a coordinate beyond this (m): a larger one is a unit slip
#: (millimetres labelled metres) or a corrupt cell.
MAX_COORDINATE_M = 100.0
#: An instrument tip does not move over more than this (m, bounding-box diagonal) in a room.
MAX_TIP_EXTENT_M = 20.0
#: A length-unit label other than metres, with every position within this of the origin (m),
#: means the values are metres (a Millimeters label on metre-sized numbers).
MIN_ROOM_EXTENT_M = 0.02
#: No load cell on a surgical instrument reads beyond these.
MAX_FORCE_N = 1e4
MAX_TORQUE_NM = 1e3
#: Times (s) beyond ~11.6 days, and sample rates beyond 1 MHz, are corrupt cells or headers.
MAX_TIME_S = 1e6
MAX_RATE_HZ = 1e6
#: A tip rotation R is accepted as it is when max |R Rᵀ − I| and |det R − 1| are within this:
#: float64 round trips (quaternion → matrix, CSV's 17 digits) stay below 1e-12.
ROTATION_TOLERANCE = 1e-6
#: With ``rotations="repair"``, a rotation off by more than the tolerance but within this is
#: projected onto the nearest rotation (and counted); beyond it, it is refused in any mode: a
#: matrix that far from SO(3) (a rotation scaled by 2 is off by 3) is a corrupt value, not drift.
#: The same figure as the JIGSAWS reader's default (its files carry 6-7 digits).
ROTATION_REPAIR_LIMIT = 1e-2


def read_text(path, *, strict: bool) -> str:
    """The text of ``path``: UTF-8 (a BOM allowed) or UTF-16 with a BOM.

    Parameters
    ----------
    path : path-like
    strict : bool
        True: a byte that is not UTF-8 is a :class:`DataFormatError` naming the
        file, the line and the byte. False: such bytes become U+FFFD (the
        readers for vendor exports, whose take names may be in a Windows code
        page; a damaged number then fails as "not a number" with its line).

    Raises
    ------
    DataFormatError
        Undecodable text (strict), NUL bytes (a binary file, or UTF-16 without a BOM).
    """
    path = Path(path)
    raw = path.read_bytes()
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise DataFormatError(path, None, f"UTF-16 text (it starts with a UTF-16 BOM) that does not decode: "
                                  f"{exc.reason} at byte {exc.start}") from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise DataFormatError(path, raw[:nul].count(b"\n") + 1, f"NUL byte at offset {nul}: a binary file, "
                              "or UTF-16 text without a byte-order mark; save it as UTF-8 text")
    if not strict:
        return raw.decode("utf-8-sig", errors="replace")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataFormatError(path, raw[: exc.start].count(b"\n") + 1,
                              f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
                              "save the file as UTF-8") from None


def first_implausible(values: np.ndarray, limit: float):
    """``(row, column)`` of the first entry of ``values (N, k)`` that is ±inf or beyond ``±limit``; None if none.

    NaN entries are not reported (the readers treat them as missing samples).
    """
    v = np.asarray(values, float)
    if v.ndim == 1:
        v = v[:, None]
    with np.errstate(invalid="ignore"):
        bad = np.isinf(v) | (np.abs(v) > limit)
    if not bad.any():
        return None
    i = int(np.flatnonzero(bad.any(axis=1))[0])
    return i, int(np.flatnonzero(bad[i])[0])


class TaskSpaceError(DataFormatError):
    """A task-space that cannot be used: the message names the file, the instrument and the first bad sample.

    Attributes ``instrument`` (str or None) and ``sample`` (0-based index or None) say where.
    """

    def __init__(self, path, message: str, *, instrument: str | None = None, sample: int | None = None,
                 line: int | None = None):
        self.instrument = instrument
        self.sample = sample
        super().__init__(path, line, message)


def _where(name: str, tr, i: int) -> str:
    return f"instrument {name!r}, sample {i} (t = {float(tr.times[i]):.6g} s)"


def check_taskspace(taskspace, *, source=None, instruments=None, rotations: str = "repair",
                    tolerance: float = ROTATION_TOLERANCE, repair_limit: float = ROTATION_REPAIR_LIMIT):
    """Validate a task-space before any use; the one check every reader and every verb calls.

    Checks, per instrument: at least one sample; times, positions, rotations,
    forces and torques finite; coordinates within ±:data:`MAX_COORDINATE_M`,
    forces within :data:`MAX_FORCE_N`, torques within :data:`MAX_TORQUE_NM`
    (beyond: a unit slip or a corrupt cell); every tip rotation proper
    (``det R > 0``) and orthonormal within ``tolerance``. Whether the task
    sits where a scaffold can hold it is a separate check
    (:func:`cyclopt.workspace.check_task_frame`, the study's load-time check),
    because it needs the scaffold.

    Parameters
    ----------
    taskspace : TaskSpace
    source : path-like or str, optional
        The file (or description) the task-space came from, named in every message.
    instruments : sequence of str, optional
        The instruments that will be used: each must be present with ≥ 1 sample
        (default: every track of the task-space, and at least one track).
    rotations : {"repair", "refuse"}
        A rotation off by more than ``tolerance``: ``"repair"`` projects it onto
        the nearest rotation (SVD) when it is off by at most ``repair_limit``
        and counts it in ``meta["validation"]["rotations_repaired"]``;
        ``"refuse"`` raises. A reflection (det < 0), and a matrix off by more than
        ``repair_limit`` (e.g. a rotation scaled by 2), are refused in both modes.
    tolerance, repair_limit : float
        On ``max(max |R Rᵀ − I|, |det R − 1|)``.

    Returns
    -------
    TaskSpace
        ``taskspace`` itself when nothing was repaired, else a new one with the
        repaired rotations (shape (N, 3, 3) per track) and the counts in ``meta``.

    Raises
    ------
    TaskSpaceError
        A :class:`DataFormatError` naming ``source``, the instrument and the
        first bad sample (index and time).

    Examples
    --------
    >>> import numpy as np
    >>> from cyclopt.data.taskspace import TaskSpace, Track
    >>> R = np.tile(np.eye(3), (2, 1, 1)); R[1] = np.diag([1.0, 1.0, -1.0])
    >>> ts = TaskSpace({"left": Track(np.arange(2.0), np.zeros((2, 3)), R, np.zeros((2, 3)))})
    >>> try:
    ...     check_taskspace(ts, source="task.npz")
    ... except TaskSpaceError as exc:
    ...     print(exc)
    task.npz: instrument 'left', sample 1 (t = 1 s): tip rotation is a reflection (det -1), not a rotation
    """
    if rotations not in ("repair", "refuse"):
        raise ValueError(f"rotations must be 'repair' or 'refuse', got {rotations!r}")
    if not (0 < tolerance <= repair_limit):
        raise ValueError(f"need 0 < tolerance ≤ repair_limit, got {tolerance!r}, {repair_limit!r}")
    names = list(taskspace.tracks) if instruments is None else list(instruments)
    if not names:
        raise TaskSpaceError(source, "the task-space has no instruments: an empty task")
    for name in names:
        if name not in taskspace.tracks:
            raise TaskSpaceError(source, f"no track for instrument {name!r} (the task-space has "
                                 f"{sorted(taskspace.tracks)})", instrument=name)
        if len(taskspace.tracks[name]) == 0:
            raise TaskSpaceError(source, f"instrument {name!r} has no samples: an empty task", instrument=name)
    limits = {"positions": MAX_COORDINATE_M, "forces": MAX_FORCE_N, "torques": MAX_TORQUE_NM, "times": MAX_TIME_S}
    units = {"positions": "m", "forces": "N", "torques": "N·m", "times": "s"}
    repaired: dict[str, int] = {}
    new_tracks = dict(taskspace.tracks)
    for name, tr in taskspace.tracks.items():
        for fld in ("times", "positions", "rotations", "forces", "torques"):
            a = getattr(tr, fld).reshape(len(tr), -1)
            ok = np.isfinite(a).all(axis=1)
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise TaskSpaceError(source, f"instrument {name!r}, sample {i}: {fld} not finite "
                                     f"({int((~ok).sum())} such samples)", instrument=name, sample=i)
            if fld in limits:
                big = np.abs(a).max(axis=1) > limits[fld]
                if big.any():
                    i = int(np.flatnonzero(big)[0])
                    v = float(np.abs(a[i]).max())
                    unit = (f"; millimetres given as metres? (that would be {v / 1000:g} m; write a CSV with "
                            "'x (mm)' columns, or convert)" if fld == "positions" else "")
                    raise TaskSpaceError(source, f"{_where(name, tr, i)}: {fld} reach {v:g} {units[fld]}, beyond the "
                                         f"plausible ±{limits[fld]:g} {units[fld]}: a corrupt value or a wrong unit"
                                         + unit, instrument=name, sample=i)
        if len(tr) == 0:
            continue
        err, det = rotation_deviation(tr.rotations)
        refl = det <= 0
        if refl.any():
            i = int(np.flatnonzero(refl)[0])
            raise TaskSpaceError(source, f"{_where(name, tr, i)}: tip rotation is a reflection (det {det[i]:.3g}), "
                                 "not a rotation", instrument=name, sample=i)
        dev = np.maximum(err, np.abs(det - 1.0))
        off = dev > tolerance
        if not off.any():
            continue
        limit = tolerance if rotations == "refuse" else repair_limit
        bad = dev > limit
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            how = (f"with rotations='refuse', anything beyond {tolerance:g}" if rotations == "refuse"
                   else f"beyond {repair_limit:g} it is a corrupt value, not drift to repair")
            raise TaskSpaceError(source, f"{_where(name, tr, i)}: tip rotation is not orthonormal (max |R Rᵀ − I|, "
                                 f"|det − 1| = {dev[i]:.3g}; {how}; {int(bad.sum())} such samples)",
                                 instrument=name, sample=i)
        R = np.array(tr.rotations)
        R[off] = nearest_rotations(R[off])
        # dataclasses.replace, not the classes: this module is below taskspace (no import cycle).
        new_tracks[name] = dataclasses.replace(tr, rotations=R)
        repaired[name] = int(off.sum())
    if not repaired:
        return taskspace
    meta = dict(taskspace.meta)
    meta["validation"] = {"rotations_repaired": repaired, "rotation_tolerance": tolerance,
                          "rotation_repair_limit": repair_limit}
    return dataclasses.replace(taskspace, tracks=new_tracks, meta=meta)
