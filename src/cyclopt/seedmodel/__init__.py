"""The seed's reference model (its 2017 C++ optimiser's statics and objective), as an
evaluator option, with readers for its three files and conversion to our designs.

Implemented from the facts in ``../shared/seed/reference-implementation.md`` (the
reference's code is unlicensed and is not copied). Layer: beside ``workspace``;
imports only base, ``data`` (errors), ``design`` and ``rotations`` below it.
See docs/seedmodel.md.
"""

from .convert import Conversion, from_design, params_for_design, to_design
from .model import (REFERENCE, TIER_GEOMETRY, ReferenceEvaluation, ReferenceLoads, Variant, angles_from_rotations,
                    equilibrium, evaluate, feasible, geometry_failures, inside_scaffold, rot_zy, tensions,
                    tier2_count, tool_poses)
from .params import ReferenceParams, format_params, read_params
from .taskfile import ReferenceTask, format_task_file, read_task_file, write_task_file
from .vector import (ReferenceDesign, format_design_vector, parse_design_vector, read_design_vector,
                     vector_length, write_design_vector)

__all__ = [
    "Conversion", "from_design", "params_for_design", "to_design",
    "REFERENCE", "TIER_GEOMETRY", "ReferenceEvaluation", "ReferenceLoads", "Variant", "angles_from_rotations",
    "equilibrium", "evaluate", "feasible", "geometry_failures", "inside_scaffold", "rot_zy", "tensions",
    "tier2_count", "tool_poses",
    "ReferenceParams", "format_params", "read_params",
    "ReferenceTask", "format_task_file", "read_task_file", "write_task_file",
    "ReferenceDesign", "format_design_vector", "parse_design_vector", "read_design_vector", "vector_length",
    "write_design_vector",
]
