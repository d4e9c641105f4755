"""Compile, or load from numba's cache, the workspace loops with the run's argument types
(:mod:`cyclopt.kernels.warm` says why the types matter)."""

from __future__ import annotations

from ..kernels.warm import design_args, pose_args

__all__ = ["warm_workspace_count", "warm_public_loops"]


def warm_workspace_count() -> None:
    """The objective's workspace count."""
    from ._numba_loops import counts_loop
    from .evaluate import _NUMBA_CHUNK

    P, R, F, T, wf, wm = pose_args()
    counts_loop(*design_args(), P, R, F, T, wf, wm, True, True, 0.03, 0.1, 0.01, _NUMBA_CHUNK)  # type: ignore[call-arg]  # numba's dynamic API


def warm_public_loops() -> None:
    """The serial position and sample loops of :func:`cyclopt.workspace.workspace` and the coverage."""
    from ._numba_loops import positions_loop_serial, samples_loop_serial
    from .evaluate import _NUMBA_CHUNK

    kernel = design_args()
    P, R, F, T, wf, wm = pose_args()
    positions_loop_serial(*kernel, P, R, F, T, wf, wm, True, False, True, 0.03, 0.1, 0.01, _NUMBA_CHUNK)
    samples_loop_serial(*kernel, P, R, F, T, wf, wm, True, True, 0.03, 0.1, 0.01)
