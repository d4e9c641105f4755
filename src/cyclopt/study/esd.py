"""The default ESD design problem: the one the case study optimises, in one call.

It is built by the study layer (:func:`cyclopt.study.build.build_problem`) from
the ``full`` preset (so it lives in the study layer: it reads a preset), so a benchmark or a notebook on "the ESD objective"
measures exactly the problem ``cyclopt run`` optimises (its loads, ±5° dexterous
set, tool origin as coverage, position weight, reduced task-space).

Examples
--------
>>> problem = default_esd_problem("left", "single")    # doctest: +SKIP
>>> problem.dim                                        # doctest: +SKIP
17
"""

from __future__ import annotations

import functools
from typing import cast

from ..problem import DesignProblem
from ..statics import PointLoad
from .build import build_problem, design_space, load_recording, reduce_for_optimisation, track_of
from .config import CaseConfig, Curvature, load_preset

__all__ = ["KNIFE_WEIGHT", "INSTRUMENTS", "CASES", "default_esd_problem"]

#: The right instrument (diathermy knife) carries a 0.1 N weight on its
#: overtube (seed §IV): z is up in the ESD case, so it pulls along −z. It acts
#: at 30 mm from the tool origin, as in the case study's presets.
KNIFE_WEIGHT = PointLoad(force=(0.0, 0.0, -0.1), at=0.03)
INSTRUMENTS = ("left", "right")
CASES = ("single", "double")


@functools.lru_cache(maxsize=2)
def _default_taskspace(reduce: bool):
    # Generating and ingesting the synthetic recording takes seconds: once per process.
    cfg = load_preset("full")
    ts = load_recording(cfg.task)
    return reduce_for_optimisation(ts, cfg.task.max_samples) if reduce else ts


def default_esd_problem(
    instrument: str = "left",
    case: str = "single",
    bowel_diameter: float = 0.07,
    *,
    taskspace=None,
    reduce: bool = True,
    n_tendons: int = 6,
    space: dict | None = None,
    **options,
):
    """The design problem of an ESD case, as ``cyclopt run`` builds it (preset ``full``).

    Parameters
    ----------
    instrument : {"left", "right"}
        The left grasper (its measured loads) or the right knife (no tip load,
        :data:`KNIFE_WEIGHT` on its overtube).
    case : {"single", "double"}
        Curved tool with single (ξ_z = 0) or double curvature.
    bowel_diameter : float
        m; the scaffold radius is half of it (0.07: the seed's 70 mm case).
    taskspace : TaskSpace, optional
        Default: the preset's synthetic ESD recording.
    reduce : bool
        Reduce the task-space as the case study does (``task.max_samples``).
    n_tendons : int
    space : dict, optional
        Extra :class:`DesignSpace` fields (e.g. ``{"free": ("R_s",)}``).
    **options
        Overrides of the case study's :class:`ObjectiveOptions` (e.g. ``method="numpy"``).
    """
    if instrument not in INSTRUMENTS:
        raise ValueError(f"instrument must be one of {INSTRUMENTS}, got {instrument!r}")
    if case not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {case!r}")
    cfg = load_preset("full")
    cfg = cfg.model_copy(update={"design": cfg.design.model_copy(update={"n_tendons": n_tendons})})
    if taskspace is None:
        taskspace = _default_taskspace(reduce)
    elif reduce:
        taskspace = reduce_for_optimisation(taskspace, cfg.task.max_samples)
    case_cfg = CaseConfig(name=f"{case} curvature, {bowel_diameter * 1000:g} mm", curvature=cast(Curvature, case),
                          bowel_diameter_mm=bowel_diameter * 1000.0)
    sp = design_space(cfg, case_cfg, **(space or {}))
    problem = build_problem(cfg, instrument, case_cfg, track_of(taskspace, instrument), space=sp)
    if options:
        problem = DesignProblem(problem.space, problem.track, problem.options.model_copy(update=options))
    return problem
