"""The measurement defaults every verb and every study shares (issue 26: one place).

A study's ``[workspace]``, ``[standard]`` and ``[design]`` tables default to these values
(:mod:`cyclopt.study.config`), and so do ``cyclopt workspace``, ``evaluate``, ``standard`` and
``place`` when no study is given: the same figure for the same question. Units are in the names
(file and command-line units); :func:`standard_fit_options` converts them to SI once.

Examples
--------
>>> WORKSPACE_STEP_MM, DEXTEROUS_YAW_DEG, DEXTEROUS_PITCH_DEG
(2.0, 5.0, 5.0)
>>> standard_fit_options()["workspace_step"]
0.002
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "WORKSPACE_STEP_MM", "DEXTEROUS_YAW_DEG", "DEXTEROUS_PITCH_DEG", "ORIENTATION_STEP_DEG", "POSITION_WEIGHT",
    "STANDARD_L_ATT_MM", "STANDARD_L_ENTRY_MM", "SCAFFOLD_LENGTH_MM", "TOOL_LENGTH_MM", "TENSION_MIN_N",
    "TENSION_MAX_N", "LOADS", "standard_fit_options",
]

#: Workspace grid resolution, mm.
WORKSPACE_STEP_MM = 2.0
#: The dexterous orientation set: yaw and pitch ± these about the task's mean orientation, degrees
#: (docs/casestudy.md says why ±5° and not the seed's ±15°).
DEXTEROUS_YAW_DEG = 5.0
DEXTEROUS_PITCH_DEG = 5.0
#: Step of that orientation grid, degrees.
ORIENTATION_STEP_DEG = 5.0
#: The objective's band 3: weight of reaching a grid point at some orientation vs at all.
POSITION_WEIGHT = 0.25
#: The standard configuration's fit grid (seed §II-C): L_att and L_entry candidates, mm.
STANDARD_L_ATT_MM = (10.0, 20.0, 30.0, 40.0, 50.0)
STANDARD_L_ENTRY_MM = (20.0, 35.0, 50.0, 65.0, 80.0)
#: Scaffold length and the standard (straight) tool's length, mm.
SCAFFOLD_LENGTH_MM = 100.0
TOOL_LENGTH_MM = 100.0
#: Tension limits, N (the case study's 1-60 N).
TENSION_MIN_N = 1.0
TENSION_MAX_N = 60.0
#: Which loads a task sample carries: its own measured load.
LOADS = "measured"


def standard_fit_options(*, step_mm: float = WORKSPACE_STEP_MM, yaw_deg: float = DEXTEROUS_YAW_DEG,
                         orientation_step_deg: float = ORIENTATION_STEP_DEG,
                         l_att_mm: tuple[float, ...] | list[float] = STANDARD_L_ATT_MM,
                         l_entry_mm: tuple[float, ...] | list[float] = STANDARD_L_ENTRY_MM,
                         loads: str = LOADS) -> dict[str, Any]:
    """The keyword arguments of :func:`cyclopt.workspace.standard.fit_standard` (SI) for these settings.

    The standard fit measures a dexterous set symmetric in yaw and pitch, so one angle (``yaw_deg``)
    gives both.
    """
    return {"l_att": [v / 1000 for v in l_att_mm], "l_entry": [v / 1000 for v in l_entry_mm],
            "dexterous_range": math.radians(yaw_deg), "orientation_step": math.radians(orientation_step_deg),
            "workspace_step": step_mm / 1000, "loads": loads}
