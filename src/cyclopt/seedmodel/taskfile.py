"""The reference's task-space text file (``TP_TYPE 1/2/3``), read as it is.

The raw base-frame arrays (the reference's frame: x along the scaffold axis,
scaffold x ∈ [−L_s, 0]) for this model, read through the format's one parser,
:func:`cyclopt.data.reference_taskspace.read_reference_table`, which ingest's
TaskSpace reader uses too.

- ``TP_TYPE 1``: ``x y z`` (mm); the orientation is taken as α = (0, 0) (a choice:
  the facts file gives none).
- ``TP_TYPE 2``: ``x y z α_y α_z`` (mm, rad); tip rotation ``R_z(α_z) R_y(α_y)``.
- ``TP_TYPE 3``: as 2, plus ``f_x f_y f_z`` (N): the sample's own tip force.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_text
from ..data.reference_taskspace import read_reference_table

__all__ = ["ReferenceTask", "read_task_file", "format_task_file"]

_MM = 1e-3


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
    """Read a ``TP_TYPE k`` file through the format's one parser (:func:`cyclopt.data.read_reference_table`).

    Raises
    ------
    DataFormatError
        Naming the file and line (bad header, wrong column count, not a finite number, a value beyond
        its plausible range, metres where millimetres belong, no samples).
    """
    k, a, _ = read_reference_table(path)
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
