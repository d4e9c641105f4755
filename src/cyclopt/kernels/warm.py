"""Compile, or load from numba's on-disk cache, the kernels of this layer, with the run's argument types.

The argument types are those of the run's own calls (writable C-contiguous float64
arrays, Python floats and bools, int64 counts), so the specialisations compiled here
are the ones used later; a mismatch would cost a second compile, never a different
result (the cached code of a function is the code it compiles to). The layers above
warm their own kernels with the same arguments (:func:`design_args`, :func:`pose_args`):
``workspace.warm``, ``problem.warm``; ``study.warm`` groups them for a run's workers.

Examples
--------
>>> len(design_args()), [a.shape for a in pose_args(2)[:2]]
(8, [(2, 3), (2, 3, 3)])
"""

from __future__ import annotations

import numpy as np

__all__ = ["design_args", "pose_args", "warm_tension_kernel", "warm_block_kernel", "warm_coverage"]


def design_args(n: int = 6) -> tuple:
    """A kernel's design arguments as the run passes them: ``(b (n, 3), attach (n,), tool length, bend,
    R_bend (3, 3), straight, t_min, t_max)``."""
    b = np.zeros((n, 3))
    b[:, 1] = 0.03
    attach = np.full(n, 0.01)
    return (b, attach, 0.1, 0.05, np.eye(3), True, 1.0, 60.0)


def pose_args(k: int = 1) -> tuple:
    """``k`` poses' arguments: ``(P (k, 3), R (k, 3, 3), F (k, 3), T (k, 3), weight force (3,), weight moment (3,))``."""
    P = np.zeros((k, 3))
    R = np.tile(np.eye(3), (k, 1, 1))
    return P, R, np.zeros((k, 3)), np.zeros((k, 3)), np.zeros(3), np.zeros(3)


def warm_tension_kernel() -> None:
    """The per-pose tension margin every other kernel calls."""
    from .numba_kernel import make_work, pose_margin_work

    P, R, F, T, wf, wm = pose_args()
    M, perm = make_work(6)
    pose_margin_work(*design_args(), P[0], R[0], F[0], T[0], wf, wm, False, M, perm)  # type: ignore[call-arg]  # numba's dynamic API


def warm_block_kernel() -> None:
    """The six-tendon block kernel."""
    from .numba_kernel import _B, _block6, _block_work

    P, R, F, T, wf, wm = pose_args(_B)
    _block6(*design_args(), P, R, F, T, wf, wm, True, 0, _B, *_block_work(), np.empty(_B))  # type: ignore[call-arg]  # numba's dynamic API


def warm_coverage() -> None:
    """The serial margins of a task's samples (coverage)."""
    from .numba_kernel import margins_serial

    P, R, F, T, wf, wm = pose_args()
    margins_serial(*design_args(), P, R, F, T, wf, wm, True, np.empty(1))  # type: ignore[call-arg]  # numba's dynamic API
