"""Task-space coverage: which samples of a recorded task a design can hold.

Each sample is checked at its own tip pose with its own measured load (MODEL.md
"Task-space coverage"), optionally plus point loads (the tool's weight) and
with the tool inside the scaffold. The per-sample margins show where and when
along the task the design comes close to its limits.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> tr = Track(np.arange(2.0), np.array([p, p]), np.array([R, R]), np.array([[0, 0, 0], [0, 0, -150.0]]))
>>> res = task_coverage(d, tr, method="numpy")
>>> res.percent, res.feasible.tolist()
(50.0, [True, False])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..data.taskspace import Track
from ..design import Design
from ..feasibility import tension_margin
from ..statics import PointLoad, weight_terms
from .evaluate import _attachments_inside_wall, inside_scaffold as _inside, writable
from .grids import GridError

__all__ = ["CoverageResult", "task_coverage", "check_task_frame", "task_reach_problem", "TaskFrameError"]

#: A task sample farther than this from the scaffold's origin (m) is implausible in metres.
_MAX_PLAUSIBLE_DISTANCE = 1.0
#: A tip force above this (N) is implausible for flexible endoscopy.
_MAX_PLAUSIBLE_FORCE = 200.0


class TaskFrameError(GridError):
    """The task-space is not plausibly in the scaffold frame S in SI units.

    ``kind`` says which, so a caller can name the fix: ``"units"`` (positions or
    forces not in SI), ``"frame"`` (not placed in S), ``"empty"``, ``"values"`` (non-finite).
    """

    def __init__(self, message: str, kind: str = "frame"):
        self.kind = kind
        super().__init__(message)


def check_task_frame(track: Track, design: Design | None = None, name: str = "task-space") -> None:
    """Reject a task-space in the wrong frame or units, saying what looks wrong.

    Raises :class:`TaskFrameError` when the track is empty or non-finite, when
    positions are implausibly far (> 1 m: millimetres given where metres are
    expected), when every sample lies behind the scaffold (x < 0), when forces
    are implausibly large (> 200 N: N·mm or mN mix-ups), or (with a design)
    when every sample is farther from the scaffold's axis than the tool can reach.
    """
    P = np.asarray(track.positions)
    if P.shape[0] == 0:
        raise TaskFrameError(f"{name}: the track has no samples", "empty")
    if not np.all(np.isfinite(P)):
        i = int(np.flatnonzero(~np.all(np.isfinite(P), axis=1))[0])
        raise TaskFrameError(f"{name}: sample {i} has a non-finite tip position", "values")
    far = float(np.abs(P).max())
    if far > _MAX_PLAUSIBLE_DISTANCE:
        raise TaskFrameError(
            f"{name}: tip positions reach {far:g} m from the scaffold origin, which is implausible; "
            f"positions must be in metres (SI) in the scaffold frame S: were they given in millimetres "
            f"(that would be {far / 1000:g} m)?", "units"
        )
    if np.all(P[:, 0] < 0):
        raise TaskFrameError(
            f"{name}: every sample is behind the scaffold (x from {P[:, 0].min():.4g} to {P[:, 0].max():.4g} m < 0); "
            f"the task-space must be in the scaffold frame S, whose x axis points distally from the scaffold's "
            f"proximal end: is it in the tracker's frame, or is x flipped?"
        )
    F = np.asarray(track.forces)
    fmax = float(np.linalg.norm(F, axis=1).max()) if F.size else 0.0
    if not math.isfinite(fmax) or fmax > _MAX_PLAUSIBLE_FORCE:
        raise TaskFrameError(
            f"{name}: tip forces reach {fmax:g} N, implausible for flexible endoscopy; forces must be in N (SI)", "units"
        )
    if design is not None:
        reach = design.scaffold.radius + design.tool.length
        r = np.hypot(P[:, 1], P[:, 2])
        if np.all(r > reach):
            raise TaskFrameError(
                f"{name}: every sample is at least {r.min():.4g} m from the scaffold axis, beyond what the tool "
                f"can reach ({reach:.4g} m = R_s + L_tool): is the task-space registered to the scaffold frame S?"
            )
        if np.all(P[:, 0] > design.scaffold.length + design.tool.length):
            raise TaskFrameError(
                f"{name}: every sample is beyond x = {design.scaffold.length + design.tool.length:.4g} m "
                f"(L_s + L_tool), out of the tool's reach: is the task-space registered to the scaffold frame S?"
            )


def task_reach_problem(track: Track, *, radius: float, scaffold_length: float, tool_length: float) -> str | None:
    """Why no tool can reach the task's tip centroid from inside the scaffold, or None if one can.

    A tool's origin lies inside the scaffold (x ∈ [0, L_s], ≤ R_s from the axis)
    and its tip at most ``tool_length`` from the origin, straight or bent; so a
    centroid farther than ``tool_length`` from the scaffold's cylinder is out of
    every design's reach, whatever the tendons.

    Parameters
    ----------
    track : Track
        Positions (N, 3) m in S.
    radius, scaffold_length, tool_length : float
        R_s, L_s and the longest tool, m.
    """
    c = np.asarray(track.positions).mean(axis=0)
    r = float(np.hypot(c[1], c[2]))
    dx = max(-float(c[0]), float(c[0]) - scaffold_length, 0.0)
    dist = math.hypot(max(r - radius, 0.0), dx)
    if dist <= tool_length:
        return None
    return (f"the tip centroid ({c[0] * 1e3:.4g}, {c[1] * 1e3:.4g}, {c[2] * 1e3:.4g}) mm is {dist * 1e3:.4g} mm "
            f"from the scaffold (R_s {radius * 1e3:.4g} mm, L_s {scaffold_length * 1e3:.4g} mm), beyond the "
            f"longest tool ({tool_length * 1e3:.4g} mm)")


@dataclass(frozen=True, eq=False)
class CoverageResult:
    """Coverage of one track.

    Attributes
    ----------
    percent : float
        Feasible samples, % of all samples.
    feasible : (N,) bool
    margins : (N,) float
        Tension margin of each sample under its own load, N (−inf: singular or
        tool outside the scaffold).
    inside : (N,) bool
        Whether the tool lies inside the scaffold at each sample (all True when
        the check is off).
    times : (N,)
        The samples' times, s.
    """

    percent: float
    feasible: np.ndarray
    margins: np.ndarray
    inside: np.ndarray
    times: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.feasible.shape[0])

    @property
    def n_feasible(self) -> int:
        return int(np.count_nonzero(self.feasible))

    @property
    def min_margin(self) -> float:
        """Smallest margin along the task, N."""
        return float(self.margins.min()) if self.margins.size else math.nan

    @property
    def worst_sample(self) -> int:
        """Index of the sample with the smallest margin."""
        return int(np.argmin(self.margins))

    def summary(self) -> str:
        s = f"coverage {self.percent:.2f} % ({self.n_feasible}/{self.n_samples} samples)"
        if self.n_samples:
            k = self.worst_sample
            s += f", min margin {self.margins[k]:.3g} N at sample {k} (t = {self.times[k]:.3f} s)"
            out = self.n_samples - int(self.inside.sum())
            if out:
                s += f", {out} samples with the tool outside the scaffold"
        return s


def task_coverage(design: Design, track: Track, *, weights: PointLoad | list[PointLoad] | None = None,
                  loads: str = "measured", method: str = "numba", threads: int | None = None,
                  inside_scaffold: bool = True, check_frame: bool = True) -> CoverageResult:
    """Percentage of task samples feasible, each with its own measured load.

    Parameters
    ----------
    design : Design
    track : Track
        One instrument's task-space in S (SI).
    weights : PointLoad or list of PointLoad, optional
        Point loads on the tool applied at every sample (e.g. its weight).
    loads : {"measured", "zero"}
        Use each sample's measured tip force and torque, or none.
    method : {"numba", "numpy"}
    threads : int, optional
        numba threads (default: numba's current setting); 1 runs the serial loop.
    inside_scaffold : bool
        Also require the tool inside the scaffold at each sample.
    check_frame : bool
        Run :func:`check_task_frame` first.

    Returns
    -------
    CoverageResult
    """
    if not isinstance(track, Track):
        raise TypeError(f"track must be a cyclopt.data.taskspace.Track, got {type(track).__name__}")
    if method not in ("numba", "numpy"):
        raise ValueError(f"method must be 'numba' or 'numpy', got {method!r}")
    if loads not in ("measured", "zero"):
        raise ValueError(f"loads must be 'measured' or 'zero', got {loads!r}")
    if check_frame:
        check_task_frame(track, design)
    P = writable(track.positions)
    R = writable(track.rotations)
    if loads == "measured":
        F, T = writable(track.forces), writable(track.torques)
    else:
        F, T = np.zeros_like(P), np.zeros_like(P)
    inside = _inside(design, P, R) if inside_scaffold else np.ones(len(P), bool)
    if method == "numba":
        from ..kernels.numba_kernel import design_arrays, numba_threads
        from ._numba_loops import loop_for, samples_loop

        wf, wm = weight_terms(weights)
        with numba_threads(threads):
            margins = loop_for(samples_loop, threads)(
                *design_arrays(design), P, R, F, T, writable(wf), writable(wm), True, bool(inside_scaffold),
                float(design.scaffold.radius), float(design.scaffold.length), float(np.max(design.attach)))
    else:
        margins = np.full(len(P), -np.inf)
        ok = inside & _attachments_inside_wall(design, P, R)
        if np.any(ok):
            margins[ok] = tension_margin(design, P[ok], R[ok], F[ok], T[ok], weights=weights, method="numpy")
    feasible = margins >= 0.0
    n = len(P)
    return CoverageResult(percent=float(100.0 * np.count_nonzero(feasible) / n) if n else 0.0, feasible=feasible,
                          margins=margins, inside=inside, times=np.asarray(track.times))
