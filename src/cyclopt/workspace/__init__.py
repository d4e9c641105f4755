"""Workspace analysis: wrench-feasible, dexterous, maximal and reachable workspaces,
task-space coverage, and the standard configuration fit.

Definitions are MODEL.md's ("Workspaces"); choices it leaves open are in
``docs/workspace.md``. All positions in S, SI units; volumes are reported in
cm³ and areas in cm² (the units the seed reports).
"""

from .adaptive import Refinement, refine
from .analysis import (
    Workspace,
    constant_orientation_workspace,
    dexterous_area,
    dexterous_volume,
    dexterous_workspace,
    load_workspace,
    maximal_workspace,
    reach_region,
    reachable_workspace,
    workspace,
)
from .coverage import CoverageResult, TaskFrameError, check_task_frame, task_coverage, task_reach_problem
from .evaluate import (
    WORKSPACE_METHODS,
    dexterous_feasible,
    dexterous_margin,
    evaluate_positions,
    inside_scaffold,
    maximal_feasible,
    maximal_margin,
)
from .grids import (
    Grid,
    GridError,
    box_grid,
    cylinder_grid,
    estimate_grid_bytes,
    front_grid,
    plane_grid,
    scaffold_grid,
)
from .standard import StandardFit, default_standard_grid, fit_standard, place_standard, task_track
from .sets import WrenchSet, check_orientations, mean_rotation, mean_yaw_pitch_roll, orientation_grid

__all__ = [
    "CoverageResult",
    "Refinement",
    "StandardFit",
    "default_standard_grid",
    "fit_standard",
    "place_standard",
    "task_track",
    "TaskFrameError",
    "Workspace",
    "check_task_frame",
    "task_reach_problem",
    "constant_orientation_workspace",
    "dexterous_area",
    "dexterous_volume",
    "dexterous_workspace",
    "load_workspace",
    "maximal_workspace",
    "reach_region",
    "reachable_workspace",
    "refine",
    "task_coverage",
    "workspace",
    "WORKSPACE_METHODS",
    "Grid",
    "GridError",
    "WrenchSet",
    "box_grid",
    "check_orientations",
    "cylinder_grid",
    "dexterous_feasible",
    "dexterous_margin",
    "estimate_grid_bytes",
    "evaluate_positions",
    "front_grid",
    "inside_scaffold",
    "maximal_feasible",
    "maximal_margin",
    "mean_rotation",
    "mean_yaw_pitch_roll",
    "orientation_grid",
    "plane_grid",
    "scaffold_grid",
]
