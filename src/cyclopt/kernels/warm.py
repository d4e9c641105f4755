"""Compile, or load from numba's on-disk cache, the compiled functions a run's case worker calls.

In a fresh clone every process that evaluates compiles the same kernels; two case
workers started together would each compile all of them (about 19 s each here).
:func:`warm` compiles one named group; :data:`PHASES` splits the groups so that the
workers compile different ones at the same time and then load each other's from
the cache (``cyclopt.study.caseruns`` runs phase 1 in every worker, waits, then
phase 2): a group of phase 2 calls a function phase 1 compiled, which it then loads.

The argument types are those of the run's own calls (writable C-contiguous float64
arrays, Python floats and bools, int64 counts), so the specialisations compiled here
are the ones used later; a mismatch would cost a second compile, never a different
result (the cached code of a function is the code it compiles to).

Examples
--------
>>> sorted(GROUPS) == sorted(g for phase in PHASES for g in phase)
True
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

__all__ = ["GROUPS", "PHASES", "warm", "warm_objective"]


def _design(n: int = 6):
    b = np.zeros((n, 3))
    b[:, 1] = 0.03
    attach = np.full(n, 0.01)
    return (b, attach, 0.1, 0.05, np.eye(3), True, 1.0, 60.0)


def _poses(k: int = 1):
    P = np.zeros((k, 3))
    R = np.tile(np.eye(3), (k, 1, 1))
    return P, R, np.zeros((k, 3)), np.zeros((k, 3)), np.zeros(3), np.zeros(3)


def _tension_kernel() -> None:
    from .numba_kernel import make_work, pose_margin_work

    P, R, F, T, wf, wm = _poses()
    M, perm = make_work(6)
    pose_margin_work(*_design(), P[0], R[0], F[0], T[0], wf, wm, False, M, perm)  # type: ignore[call-arg]  # numba's dynamic API


def _constraints() -> None:
    from ..problem._numba_constraints import constraint_amounts

    b, attach = _design()[:2]
    o, d = np.zeros((1, 3)), np.ones((1, 3))
    constraint_amounts(attach, attach.copy(), b, 0.1, 0.1, 0.03, 0.05, True, 0.001, o, d, 0.001, 0.005, True,
                       np.empty(6))
    from ..problem._numba_constraints import hole_deficit_kernel

    hole_deficit_kernel(attach.copy(), attach.copy(), attach.copy(), 0.03, 0.0015, 0.0005, 0.001, 1e-4)


def _block_kernel() -> None:
    from .numba_kernel import _B, _block6, _block_work

    P, R, F, T, wf, wm = _poses(_B)
    _block6(*_design(), P, R, F, T, wf, wm, True, 0, _B, *_block_work(), np.empty(_B))  # type: ignore[call-arg]  # numba's dynamic API


def _workspace_count() -> None:
    from ..workspace._numba_loops import counts_loop
    from ..workspace.evaluate import _NUMBA_CHUNK

    P, R, F, T, wf, wm = _poses()
    counts_loop(*_design(), P, R, F, T, wf, wm, True, True, 0.03, 0.1, 0.01, _NUMBA_CHUNK)  # type: ignore[call-arg]  # numba's dynamic API


def _coverage() -> None:
    from .numba_kernel import margins_serial

    P, R, F, T, wf, wm = _poses()
    margins_serial(*_design(), P, R, F, T, wf, wm, True, np.empty(1))  # type: ignore[call-arg]  # numba's dynamic API


def _public_loops() -> None:
    from ..workspace._numba_loops import positions_loop_serial, samples_loop_serial
    from ..workspace.evaluate import _NUMBA_CHUNK

    kernel = _design()
    P, R, F, T, wf, wm = _poses()
    positions_loop_serial(*kernel, P, R, F, T, wf, wm, True, False, True, 0.03, 0.1, 0.01, _NUMBA_CHUNK)
    samples_loop_serial(*kernel, P, R, F, T, wf, wm, True, True, 0.03, 0.1, 0.01)


def _collisions() -> None:
    # the bimanual collision gaps (the joint cases and the compatibility table, at the run's end)
    from ..bimanual._numba_collisions import pair_gaps_loop

    a, f, tube, r = np.zeros((1, 6, 3)), np.zeros((6, 3)), np.zeros((1, 2, 2, 3)), np.ones(2)
    pair_gaps_loop(a, f, tube, a.copy(), f.copy(), tube.copy(), r, r.copy())


#: Group name → what it compiles.
GROUPS: dict[str, tuple[Callable[[], None], ...]] = {
    "tension kernel": (_tension_kernel,),
    "constraints and block kernel": (_constraints, _block_kernel),
    "workspace count": (_workspace_count,),
    "coverage, public loops and collisions": (_coverage, _public_loops, _collisions),
}
#: Groups compiled side by side, phase after phase (the groups of phase 2 call the tension kernel).
PHASES: tuple[tuple[str, ...], ...] = (("tension kernel", "constraints and block kernel"),
                                       ("workspace count", "coverage, public loops and collisions"))


def warm_objective() -> None:
    """Compile (or load) what :class:`cyclopt.problem.DesignProblem`'s fast path calls: the
    constraint amounts, the coverage margins and the workspace count (and the tension kernel
    they call). The types do not depend on the design's tendon count or curvature."""
    for fn in (_constraints, _coverage, _workspace_count):
        fn()


def warm(group: str) -> float:
    """Compile (or load) the functions of ``group`` (:data:`GROUPS`); the seconds it took.

    Raises ``KeyError`` for an unknown group.
    """
    fns = GROUPS[group]
    t = time.perf_counter()
    for fn in fns:
        fn()
    return time.perf_counter() - t
