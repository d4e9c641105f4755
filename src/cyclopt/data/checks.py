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

from pathlib import Path

import numpy as np

from .errors import DataFormatError

__all__ = [
    "MAX_COORDINATE_M",
    "MAX_FORCE_N",
    "MAX_RATE_HZ",
    "MAX_TIME_S",
    "MAX_TIP_EXTENT_M",
    "MAX_TORQUE_NM",
    "MIN_ROOM_EXTENT_M",
    "check_taskspace_finite",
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


def check_taskspace_finite(taskspace, path=None) -> None:
    """Raise :class:`DataFormatError` naming the instrument, field and sample if any value is not finite.

    Parameters
    ----------
    taskspace : TaskSpace
    path : path-like, optional
        The file the task-space came from (for the message).
    """
    for name, tr in taskspace.tracks.items():
        for field in ("times", "positions", "rotations", "forces", "torques"):
            a = getattr(tr, field).reshape(len(tr), -1)
            ok = np.isfinite(a).all(axis=1)
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise DataFormatError(path, None, f"instrument {name!r}: {field} of sample {i} is not finite "
                                      f"({int((~ok).sum())} such samples)")
