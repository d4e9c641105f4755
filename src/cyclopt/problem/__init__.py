"""The design problem: design space (vector ↔ Design), constraints with
violation amounts, and the tiered objective any optimiser can minimise.

Examples
--------
>>> from cyclopt.problem import DesignSpace
>>> DesignSpace(n_tendons=7, curvature="double").dim
21
"""

from .constraints import CONSTRAINTS, check_constraints, segment_distances, tendon_distances, tool_origins
from .objective import (
    BAND_COVERED,
    BAND_UNCOVERED,
    BAND_VIOLATED,
    DesignProblem,
    Evaluation,
    ObjectiveOptions,
)
from .robust import RobustOptions
from .space import EXTRA_PARAMETERS, DesignSpace, Parameter

__all__ = [
    "BAND_COVERED",
    "BAND_UNCOVERED",
    "BAND_VIOLATED",
    "CONSTRAINTS",
    "DesignProblem",
    "DesignSpace",
    "EXTRA_PARAMETERS",
    "Evaluation",
    "ObjectiveOptions",
    "Parameter",
    "RobustOptions",
    "check_constraints",
    "segment_distances",
    "tendon_distances",
    "tool_origins",
]
