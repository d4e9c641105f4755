"""The many-recording study's robust designs and its guarantees (issue 28 items 1 and 3).

- ``[objective.robust]`` (:class:`RobustConfig`, mm / degrees / N): the neighbourhood a sample
  must hold for the robust designs (``robust-<aggregation>`` methods of ``[cohort]
  robust_aggregations``), as :class:`cyclopt.problem.RobustOptions` (SI) of their objective.
- :func:`violation_mm`: a design's constraint violations on a full task, in mm, so every
  coverage printed can say whether the design breaks a constraint there.
- :func:`keep_better`: the study's answer is the better of the optimised design and the
  (admissible) standard under the objective the design was optimised with, on the full
  training task, and it says which won.
- :func:`violating_standard_entry`: the case study's record of a seed-style standard that broke
  a constraint on the full task, kept beside the admissible standard that replaced it.

Examples
--------
>>> RobustConfig().options().size > 1
True
>>> method_name("pooled", robust=True)
'robust-pooled'
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from ..problem import RobustOptions
from .config import FrozenModel

__all__ = ["ObjectiveConfig", "RobustConfig", "keep_better", "method_name", "violating_standard_entry",
           "violation_mm"]

#: Violation amounts below this (m) are rounding, not a broken constraint.
VIOLATION_TOL = 1e-9


class RobustConfig(FrozenModel):
    """``[objective.robust]``: a sample counts as covered only if its neighbourhood is
    (``docs/objective.md``, "Robust coverage"). The defaults are the setting that gave the
    highest held-out coverage on the leave-one-out cohort (``docs/study.md``)."""

    delta_mm: float = Field(1.0, ge=0, le=20, description="position offsets ± along x, y, z of S, mm")
    eps_deg: float = Field(0.0, ge=0, le=30, description="tip tilted ± about its own y and z axes, degrees")
    load_factor: float = Field(1.0, ge=0, le=10, description="measured tip load scaled by this")
    margin_N: float = Field(0.0, ge=0, le=100, description="tension margin required at every stencil pose, N")

    def options(self) -> RobustOptions:
        """The objective's :class:`~cyclopt.problem.RobustOptions` (SI)."""
        return RobustOptions(delta=self.delta_mm / 1000.0, eps=math.radians(self.eps_deg),
                             load_factor=self.load_factor, margin=self.margin_N)


class ObjectiveConfig(FrozenModel):
    """``[objective]`` of a many-recording study."""

    robust: RobustConfig = RobustConfig()


def method_name(aggregation: str, *, robust: bool) -> str:
    """The study's name of a method: the aggregation, or ``robust-<aggregation>``."""
    return f"robust-{aggregation}" if robust else aggregation


def violation_mm(problem, x) -> dict[str, float]:
    """The constraints vector ``x`` breaks on ``problem``'s task: ``{name: amount in mm}``
    (empty when admissible; ``bounds`` mixes mm and mrad, as the objective's amount does)."""
    if x is None:
        return {}
    v = problem.violations(np.asarray(x, float))
    return {k: 1000.0 * float(a) for k, a in v.items() if a > VIOLATION_TOL}


def keep_better(problem, x_opt, x_std) -> tuple[np.ndarray, str, float, float | None]:
    """``(x, kept, f_opt, f_std)``: the better of the optimised and the standard vector under
    ``problem`` (the objective the design was optimised with, on the full training task);
    ``kept`` is ``"optimised"`` or ``"standard"`` (a tie keeps the optimised design)."""
    f_opt = float(problem(np.asarray(x_opt, float)))
    if x_std is None:
        return np.asarray(x_opt, float), "optimised", f_opt, None
    f_std = float(problem(np.asarray(x_std, float)))
    if f_std < f_opt:
        return np.asarray(x_std, float), "standard", f_opt, f_std
    return np.asarray(x_opt, float), "optimised", f_opt, f_std


def violating_standard_entry(standard, full) -> dict | None:
    """results.json's ``violating_standard`` of a case (schema ``ViolatingStandard``), or None.

    ``standard``: :class:`cyclopt.study.build.AdmissibleStandard` (None, or a seed-style fit that
    is admissible: nothing to record); ``full``: the case's problem on the full task, which scores
    the seed-style fit as the table scores its designs (coverage %, dexterous area cm²)."""
    if standard is None or not standard.violation_mm:
        return None
    fit = standard.fit
    cov = 100.0 * float(full.coverage(fit.design)[0])
    area = float(full.workspace(fit.design, "area")[0]) * 1e4
    return {"design": fit.design.to_dict(), "task_coverage_pct": cov, "area_cm2": area,
            "violations_mm": dict(standard.violation_mm), "l_att_m": float(fit.l_att),
            "l_entry_m": float(fit.l_entry), "replaced": bool(standard.replaced), "reason": standard.reason or None}
