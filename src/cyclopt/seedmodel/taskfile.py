"""The reference's task-space text file (``TP_TYPE 1/2/3``), read as it is.

Its own small parser, for this model only: the raw base-frame arrays (the
reference's frame: x along the scaffold axis, scaffold x ∈ [−L_s, 0]). The
``readers`` work converts these files to a :class:`~cyclopt.data.TaskSpace` for
ingest; one parser could later serve both (docs/seedmodel.md).

- ``TP_TYPE 1``: ``x y z`` (mm); the orientation is taken as α = (0, 0) (a choice:
  the facts file gives none).
- ``TP_TYPE 2``: ``x y z α_y α_z`` (mm, rad); tip rotation ``R_z(α_z) R_y(α_y)``.
- ``TP_TYPE 3``: as 2, plus ``f_x f_y f_z`` (N): the sample's own tip force.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_text
from ..data.errors import DataFormatError

__all__ = ["ReferenceTask", "read_task_file", "format_task_file"]

_MM = 1e-3
_COLUMNS = {1: 3, 2: 5, 3: 8}


@dataclass(frozen=True, eq=False)
class ReferenceTask:
    """A reference task-space in SI, base frame.

    Attributes
    ----------
    tp_type : int
    positions : (N, 3)
        Tip positions, m.
    angles : (N, 2)
        (α_y, α_z), rad.
    forces : (N, 3) or None
        Per-sample tip forces, N (TP_TYPE 3 only).
    """

    tp_type: int
    positions: np.ndarray
    angles: np.ndarray
    forces: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.positions.shape[0])


def read_task_file(path: str | os.PathLike) -> ReferenceTask:
    """Read a ``TP_TYPE k`` file.

    Raises
    ------
    DataFormatError
        Naming the file and line (bad header, wrong column count, not a number, no samples).
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except OSError as exc:
        raise DataFormatError(path, None, f"cannot read the task-space file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise DataFormatError(path, None, "not a UTF-8 text file") from None
    first = next((i for i, s in enumerate(lines) if s.strip()), None)
    if first is None:
        raise DataFormatError(path, 1, "empty file: expected 'TP_TYPE k' (k = 1, 2 or 3)")
    head = lines[first].split()
    if len(head) != 2 or head[0] != "TP_TYPE" or head[1] not in ("1", "2", "3"):
        raise DataFormatError(path, first + 1, f"expected 'TP_TYPE k' with k = 1, 2 or 3, got {lines[first].strip()!r}")
    k = int(head[1])
    ncol = _COLUMNS[k]
    rows = []
    for i in range(first + 1, len(lines)):
        words = lines[i].split()
        if not words:
            continue
        if len(words) != ncol:
            raise DataFormatError(path, i + 1, f"TP_TYPE {k} needs {ncol} numbers a line, got {len(words)}")
        row = []
        for c, w in enumerate(words):
            try:
                x = float(w)
            except ValueError:
                raise DataFormatError(path, i + 1, f"column {c + 1}: {w!r} is not a number") from None
            if not math.isfinite(x):
                raise DataFormatError(path, i + 1, f"column {c + 1}: {w!r} is not finite")
            row.append(x)
        rows.append(row)
    if not rows:
        raise DataFormatError(path, first + 1, "no samples after the TP_TYPE line")
    a = np.array(rows)
    angles = a[:, 3:5].copy() if k >= 2 else np.zeros((a.shape[0], 2))
    return ReferenceTask(k, a[:, 0:3] * _MM, angles, a[:, 5:8].copy() if k == 3 else None)


def format_task_file(task: ReferenceTask) -> str:
    """The file text (mm, rad, N) of ``task``; floats written exactly (repr)."""
    out = [f"TP_TYPE {task.tp_type}"]
    for s in range(len(task)):
        row = [x / _MM for x in task.positions[s]]
        if task.tp_type >= 2:
            row += list(task.angles[s])
        if task.tp_type == 3:
            assert task.forces is not None
            row += list(task.forces[s])
        out.append(" ".join(repr(float(x)) for x in row))
    return "\n".join(out) + "\n"


def write_task_file(task: ReferenceTask, path: str | os.PathLike) -> Path:
    """Write :func:`format_task_file` atomically."""
    return atomic_write_text(path, format_task_file(task))
