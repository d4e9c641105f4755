"""cyclopt: design CYCLOPS cable-driven surgical robots to fit a recorded task-space.

The conventions (frames, units, the 5×n structure matrix, the tool model, the
design JSON) are those of MODEL.md; see ``docs/model.md``.

Examples
--------
>>> import numpy as np, cyclopt
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> bool(cyclopt.tension_margin(d, p[None], R[None], np.zeros(3))[0] > 0)
True
"""

from .design import Design, DesignError, load_design, random_design, save_design, standard_design
from .feasibility import feasible, tension_margin, tensions
from .kinematics import home_pose, tendon_lengths, tip_pose_from_tool_pose, tool_pose_from_tip_pose
from ._provenance import __version__ as __version__  # one place for the version
from .statics import PointLoad, equilibrium_system, structure_matrices

__all__ = [
    "Design",
    "DesignError",
    "PointLoad",
    "equilibrium_system",
    "feasible",
    "home_pose",
    "load_design",
    "random_design",
    "save_design",
    "standard_design",
    "structure_matrices",
    "tendon_lengths",
    "tension_margin",
    "tensions",
    "tip_pose_from_tool_pose",
    "tool_pose_from_tip_pose",
]
