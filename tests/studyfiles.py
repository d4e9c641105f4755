"""The tiny study configurations and task-spaces the tests write: one builder instead of near copies.

``study_toml(**tables)`` is the TOML text of a one-case study on a small task-space file (seconds to
run); each keyword replaces that top-level key of :data:`TINY` (``None`` removes it), so a test
states only what it changes::

    study_toml(name="reproduce", optimiser=dict(OPTIMISER, max_evals=90))

``home_track(rng, k)`` is a small task near the standard design's home pose (straight tool,
35 mm scaffold), and ``write_task(folder)`` writes one as the CSV the study's ``[task] path`` names.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

import cyclopt
from cyclopt.data.taskspace import TaskSpace, Track, write_taskspace_csv
from cyclopt.rotations import matrix_from_yaw_pitch_roll

#: The task table: a file beside the TOML, reduced to 40 samples for the optimisation.
TASK: dict[str, Any] = {"source": "file", "path": "task.csv", "max_samples": 40}
#: The one case: straight tool, 70 mm bowel.
CASE: dict[str, Any] = {"name": "straight, 70 mm", "curvature": "straight", "bowel_diameter_mm": 70.0}
#: A small serial budget, a checkpoint every iteration (so an interrupt always finds one).
OPTIMISER: dict[str, Any] = {"max_evals": 120, "workers": 1, "checkpoint_every": 1, "hybrid": {"swarm_size": 12}}
#: The whole tiny study: one instrument without loads, a coarse workspace grid, a 2×2 standard grid.
TINY: dict[str, Any] = {
    "name": "tiny",
    "baseline": False,
    "task": TASK,
    "cases": [CASE],
    "instruments": {"left": {"loads": "zero"}},
    "workspace": {"step_mm": 6.0},
    "standard": {"l_att_mm": [20.0, 40.0], "l_entry_mm": [40.0, 60.0]},
    "optimiser": OPTIMISER,
}


def study_toml(**tables: Any) -> str:
    """:data:`TINY` with each given top-level key replaced (``None``: left out), as TOML text."""
    data = {**TINY, **tables}
    return tomli_w.dumps({k: v for k, v in data.items() if v is not None})


def home_track(rng, k: int = 60, *, shift=(0.0, 0.0, 0.0), spread_m: float = 0.004, angle_rad: float = 0.04,
               force_n: float | None = None) -> Track:
    """``k`` samples near the standard design's home pose (straight tool, 35 mm scaffold), 30 Hz.

    Positions (k, 3) within ``±spread_m`` of home + ``shift`` (m), yaw/pitch/roll within ``±angle_rad``
    of the home orientation, forces (k, 3) uniform in ``±force_n`` N (zero when None); drawn from
    ``rng`` in that order.
    """
    p, R = cyclopt.home_pose(cyclopt.standard_design())
    P = p + np.asarray(shift) + rng.uniform(-spread_m, spread_m, (k, 3))
    Rs = R @ matrix_from_yaw_pitch_roll(rng.uniform(-angle_rad, angle_rad, (k, 3)))
    F = np.zeros((k, 3)) if force_n is None else rng.uniform(-force_n, force_n, (k, 3))
    return Track(np.arange(k) / 30.0, P, Rs, F)


def write_task(folder: Path, name: str = "task.csv", seed: int = 0, **track: Any) -> Path:
    """A :func:`home_track` (``track``: its keywords) of instrument ``left`` as ``folder/name`` (CSV)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    write_taskspace_csv(TaskSpace({"left": home_track(np.random.default_rng(seed), **track)}), path)
    return path
