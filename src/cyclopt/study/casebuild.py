"""The case study's problem-building helpers, for code outside ``run_case`` (issue 11).

``bench/bestknown.py``, ``bench/misses.py`` and :mod:`cyclopt.study.explore` build
each case's problems exactly as ``study/casestudy.py::run_case`` does. This module
is the one place they get those helpers from: the study layer's ``build`` module
when it exists (main after the build_problem refactor), else the case study's own
private helpers (this branch's base). After the merge, the second branch can go.

Examples
--------
>>> from cyclopt.study.config import load_preset
>>> cfg = load_preset("quick")
>>> case_space(cfg, "single", 0.07).curvature
'single'
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any, Callable

__all__ = ["HAS_BUILD", "load_task_space", "case_space", "case_options", "fit_standard", "vector_of", "seed_for"]

#: Whether the study layer's build module (``cyclopt.study.build``) is there.
HAS_BUILD = importlib.util.find_spec("cyclopt.study.build") is not None


def load_task_space(cfg, out_dir: Path, echo: Callable[[str], Any] | None = None):
    """The study's task-space (``cfg.task``), as ``run_study`` loads it."""
    echo = echo or (lambda s: None)
    if HAS_BUILD:
        from .build import load_recording

        return load_recording(cfg.task, out_dir=out_dir, echo=echo)
    from .casestudy import load_task

    return load_task(cfg, out_dir, echo)


def case_space(cfg, curvature: str, bowel_diameter: float, **extra):
    """The case's :class:`~cyclopt.problem.DesignSpace` (bowel diameter in m)."""
    if HAS_BUILD:
        from .build import design_space

        return design_space(cfg, curvature=curvature, bowel_diameter=bowel_diameter, **extra)
    from .casestudy import _space

    return _space(cfg, curvature, bowel_diameter, **extra)


def case_options(cfg, icfg, *, measure: str = "area"):
    """The instrument's :class:`~cyclopt.problem.ObjectiveOptions` in the study."""
    if HAS_BUILD:
        from .build import objective_options

        return objective_options(cfg, icfg, measure=measure)
    from .casestudy import _objective_options

    return _objective_options(cfg, icfg, measure=measure)


def fit_standard(cfg, track, icfg, radius: float, *, measure: str, tool_length: float = 0.10):
    """The standard configuration fitted to ``track`` with the study's grid."""
    if HAS_BUILD:
        from .build import fit_standard_for

        return fit_standard_for(cfg, track, icfg, radius, measure=measure, tool_length=tool_length)
    from .casestudy import _standard_fit

    return _standard_fit(cfg, track, icfg, radius, measure=measure, tool_length=tool_length)


def vector_of(design, space):
    """``design`` as a vector of ``space`` (clipped), or None."""
    if HAS_BUILD:
        from .build import vector_of as f
    else:
        from .casestudy import _vector_of as f
    return f(design, space)


def seed_for(base: int, label: str) -> int:
    """The study's stable per-task seed."""
    if HAS_BUILD:
        from .build import seed_for as f
    else:
        from .casestudy import _seed_for as f
    return f(base, label)
