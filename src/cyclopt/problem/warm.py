"""Compile, or load from numba's cache, what :class:`cyclopt.problem.DesignProblem`'s fast path calls
(:mod:`cyclopt.kernels.warm` says why the argument types are the run's)."""

from __future__ import annotations

import numpy as np

from ..kernels.warm import design_args, warm_coverage
from ..workspace.warm import warm_workspace_count

__all__ = ["warm_constraints", "warm_objective"]


def warm_constraints() -> None:
    """The constraint amounts and the feeding-hole deficit."""
    from ._numba_constraints import constraint_amounts, hole_deficit_kernel

    b, attach = design_args()[:2]
    o, d = np.zeros((1, 3)), np.ones((1, 3))
    constraint_amounts(attach, attach.copy(), b, 0.1, 0.1, 0.03, 0.05, True, 0.001, o, d, 0.001, 0.005, True,
                       np.empty(6))
    hole_deficit_kernel(attach.copy(), attach.copy(), attach.copy(), 0.03, 0.0015, 0.0005, 0.001, 1e-4)


def warm_objective() -> None:
    """The constraint amounts, the coverage margins and the workspace count (and the tension kernel
    they call). The types do not depend on the design's tendon count or curvature."""
    for fn in (warm_constraints, warm_coverage, warm_workspace_count):
        fn()
