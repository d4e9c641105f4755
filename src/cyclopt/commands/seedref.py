"""``cyclopt evaluate --model seed-reference``: the seed's reference model on its own files.

Reads the reference's parameter file, design vector (``eaB = [...]``) and TP_TYPE
task-space file (mm, rad, N), evaluates the reference's objective
(:mod:`cyclopt.seedmodel`), converts design and task to ours (SI, frame S; the
attachments moved to the axis, reported), and returns what ``evaluate`` prints.
The JSON is strict: a value that is not a finite number is ``null`` (see
:func:`cyclopt._json.strict`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["ReferenceInputs", "load_reference_inputs", "reference_track", "format_reference"]


class ReferenceInputs:
    """The three files, read and checked: ``params``, ``design`` (ReferenceDesign), ``task``
    (ReferenceTask), and ``conversion`` (ours; None with ``conversion_error`` when the
    geometry has no counterpart in our design JSON)."""

    def __init__(self, params, design, task, conversion, conversion_error):
        self.params = params
        self.design = design
        self.task = task
        self.conversion = conversion
        self.conversion_error = conversion_error


def load_reference_inputs(params_path: Path, vector_path: Path, task_path: Path) -> ReferenceInputs:
    """Read and validate all three files before any computation.

    Raises
    ------
    DataFormatError
        Naming the file and line.
    """
    from ..design import DesignError
    from ..seedmodel import read_design_vector, read_params, read_task_file, to_design

    params = read_params(params_path)
    design = read_design_vector(vector_path, params.num_tendons, params.curved)
    task = read_task_file(task_path)
    try:
        conv, err = to_design(design, params), None
    except DesignError as exc:
        conv, err = None, str(exc)
    return ReferenceInputs(params, design, task, conv, err)


def reference_track(inputs: ReferenceInputs):
    """The task as one of our Tracks (frame S, SI): tip rotations ``R_z(α_z) R_y(α_y)``;
    TP_TYPE 3: each sample's own force; otherwise every sample once per file force (so
    our coverage counts the same (sample, force) pairs as the reference's tier 1)."""
    from ..data.taskspace import Track
    from ..seedmodel import rot_zy

    task, params = inputs.task, inputs.params
    P = task.positions + np.array([params.length_scaffold, 0.0, 0.0])
    R = rot_zy(task.angles)
    if task.forces is not None:
        F = task.forces
    else:
        K = params.force_array.shape[0]
        P, R = np.tile(P, (K, 1)), np.tile(R, (K, 1, 1))
        F = np.repeat(params.force_array, len(task), axis=0)
    return Track(np.arange(P.shape[0], dtype=float), P, R, F)


def format_reference(ref: dict, ours: dict | None, approximations: list[str], error: str | None) -> str:
    """Plain-text summary of the two evaluations."""
    tiers = {0: "geometric check failed", 1: "task-space not fully covered", 2: "task-space fully covered"}
    lines = ["reference model (the seed's, as its code computes it):",
             f"  objective:      {ref['objective']:.6g} (tier {ref['tier']}: {tiers[ref['tier']]})",
             f"  uncovered:      {ref['uncovered'] if ref['uncovered'] is not None else '- (not computed)'} of "
             f"{ref['n_samples']} samples × {ref['n_forces']} force(s)"]
    if ref["tier2_count"] is not None:
        lines.append(f"  tier-2 count:   {ref['tier2_count']}")
    for f in ref["geometry_failures"]:
        lines.append(f"  failed check:   {f}")
    if ours is None:
        lines.append(f"ours: not evaluated: {error}")
    else:
        cov = ours.get("coverage")
        lines.append("ours (our model, on the converted design):")
        lines.append(f"  band {ours['band']}, value {ours['value']:.6g}"
                     + ("" if cov is None else f", coverage {100 * cov:.2f} %"))
        if ours.get("workspace_area") is not None:
            lines.append(f"  workspace area: {ours['workspace_area'] * 1e4:.4f} cm²")
        for a in approximations:
            lines.append(f"  approximation:  {a}")
    return "\n".join(lines)
