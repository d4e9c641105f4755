"""Reduce a task-space to a representative subset for optimisation, and measure what that costs.

:func:`reduce_taskspace` bins each instrument's samples into pose-space
voxels (tip position cells of ``voxel`` m × yaw/pitch/roll cells of
``angle_bin`` rad) and keeps, per voxel, the sample with the largest load
(the hardest one to hold there); it also keeps the extremes (min/max of each
position coordinate and each angle) and the ``load_fraction`` highest-load
samples overall. :func:`coverage_error` compares the coverage a predicate
gives on the full and on the reduced task-space, so the reduction's error is
measured, not assumed.

Examples
--------
>>> import numpy as np
>>> from cyclopt.data.taskspace import Track, TaskSpace
>>> rng = np.random.default_rng(0)
>>> n = 2000
>>> tr = Track(np.arange(n) / 120, 0.12 + 0.01 * rng.standard_normal((n, 3)), np.tile(np.eye(3), (n, 1, 1)),
...            rng.standard_normal((n, 3)))
>>> red = reduce_taskspace(TaskSpace({"left": tr}), voxel=0.005)
>>> len(red["left"]) < n
True
>>> cmp = coverage_error(TaskSpace({"left": tr}), red, lambda p, R, f, tau: p[:, 0] < 0.13)
>>> abs(cmp["left"].error) < 0.2
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..rotations import yaw_pitch_roll_from_matrix
from .taskspace import TaskSpace, Track

__all__ = ["reduce_track", "reduce_taskspace", "representation", "coverage_error", "CoverageComparison",
           "ReductionError"]


class ReductionError(ValueError):
    """A sample budget below what the reduction always keeps; ``minimum`` is the least it can honour."""

    def __init__(self, message: str, minimum: int):
        super().__init__(message)
        self.minimum = minimum


def reduce_track(track: Track, *, voxel: float = 0.002, angle_bin: float = np.radians(10.0),
                 load_fraction: float = 0.01, keep_extremes: bool = True, max_keep: int | None = None):
    """Indices of a representative subset of ``track`` and, for every sample, its representative.

    ``max_keep``: at most this many samples; over it, the extremes are kept and then the
    highest-load samples of the rest (voxel representatives and top loads) up to ``max_keep``;
    :class:`ReductionError` (naming the minimum) when the extremes alone exceed it.

    Returns
    -------
    keep : (K,) int
        Sorted sample indices kept.
    representative : (N,) int
        For each sample, the kept sample of its voxel (for mismatch analysis).
    """
    n = len(track)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    ypr = yaw_pitch_roll_from_matrix(track.rotations)
    cells = np.column_stack([np.floor(track.positions / voxel), np.floor(ypr / angle_bin)]).astype(np.int64)
    _, inv = np.unique(cells, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    load = np.linalg.norm(track.forces, axis=1) + np.linalg.norm(track.torques, axis=1) * 10.0  # N, N·m at 0.1 m
    order = np.lexsort((-load, inv))  # by voxel, highest load first
    first = np.ones(n, bool)
    first[1:] = inv[order][1:] != inv[order][:-1]
    rep_of_voxel = np.empty(inv.max() + 1, np.int64)
    rep_of_voxel[inv[order][first]] = order[first]
    keep = set(order[first].tolist())
    extremes: set[int] = set()
    if keep_extremes:
        for a in (track.positions, ypr, track.forces):
            extremes.update(np.argmin(a, axis=0).tolist())
            extremes.update(np.argmax(a, axis=0).tolist())
        keep |= extremes
    if load_fraction > 0:
        k = max(1, int(np.ceil(load_fraction * n)))
        keep.update(np.argsort(-load)[:k].tolist())
    if max_keep is not None and len(keep) > max_keep:
        # over the budget: the extremes, then the hardest (highest-load) of the others, up to max_keep
        if len(extremes) > max_keep:
            raise ReductionError(f"at most {max_keep} samples asked, but the reduction always keeps each "
                                 f"coordinate's, angle's and force's extremes: {len(extremes)} samples", len(extremes))
        rest = sorted(keep - extremes, key=lambda i: (-load[i], i))
        keep = extremes | set(rest[:max_keep - len(extremes)])
    return np.array(sorted(keep), np.int64), rep_of_voxel[inv]


def reduce_taskspace(taskspace: TaskSpace, *, voxel: float = 0.002, angle_bin: float = np.radians(10.0),
                     load_fraction: float = 0.01, keep_extremes: bool = True,
                     max_keep: int | None = None) -> TaskSpace:
    """A reduced copy of ``taskspace`` (see the module text); ``meta["reduction"]`` records how.

    Parameters
    ----------
    voxel : float
        Position cell size, m.
    angle_bin : float
        Yaw/pitch/roll cell size, rad.
    load_fraction : float
        Fraction of highest-load samples always kept.
    keep_extremes : bool
        Keep each coordinate's, angle's and force component's min and max sample.
    max_keep : int, optional
        At most this many samples per instrument (:func:`reduce_track`).
    """
    idx, counts = {}, {}
    for name, tr in taskspace.tracks.items():
        try:
            keep, _ = reduce_track(tr, voxel=voxel, angle_bin=angle_bin, load_fraction=load_fraction,
                                   keep_extremes=keep_extremes, max_keep=max_keep)
        except ReductionError as exc:
            raise ReductionError(f"{name}: {exc}", exc.minimum) from None
        idx[name] = keep
        counts[name] = {"before": len(tr), "after": int(keep.size)}
    meta = dict(taskspace.meta)
    meta["reduction"] = {"method": "pose-space voxels, max-load representative, extremes, top loads",
                         "voxel_m": voxel, "angle_bin_rad": float(angle_bin), "load_fraction": load_fraction,
                         "keep_extremes": keep_extremes, "counts": counts}
    if max_keep is not None:
        meta["reduction"]["max_keep"] = max_keep
    return taskspace.subset(idx, meta)


def _pose_features(track: Track, voxel: float, angle_bin: float) -> np.ndarray:
    """``(N, 12)`` pose features in cell units: the tip position / ``voxel`` and the rotation
    matrix / ``angle_bin`` (the chordal distance between two rotations is ≈ √2 × their angle for
    small angles; no wrap-around, unlike yaw/pitch/roll)."""
    return np.column_stack([track.positions / voxel, track.rotations.reshape(-1, 9) / (np.sqrt(2.0) * angle_bin)])


def representation(full: Track, kept: Track, *, voxel: float = 0.002,
                   angle_bin: float = np.radians(10.0)) -> tuple[np.ndarray, np.ndarray]:
    """Which kept sample stands for each full-task sample, and how many each stands for.

    Every sample of ``full`` is represented by its nearest sample of ``kept`` in pose
    space (tip position in ``voxel`` cells, orientation in ``angle_bin`` cells, the
    reduction's own scales; ties go to the lower index), so a kept sample's weight is the
    number of full-task samples in its Voronoi cell: the weights sum to ``len(full)`` and
    ``Σ weight · covered / len(full)`` estimates the full task's coverage from the kept
    samples alone.

    Parameters
    ----------
    full : Track
        ``N`` samples.
    kept : Track
        ``K`` samples (normally a subset of ``full``; any track works).
    voxel : float
        m, the position scale.
    angle_bin : float
        rad, the orientation scale.

    Returns
    -------
    owner : (N,) int
        Index into ``kept`` of each full sample's representative.
    weights : (K,) int
        Full samples each kept sample represents (≥ 1 for a kept sample that is in ``full``).
    """
    from scipy.spatial import cKDTree

    if len(kept) == 0:
        raise ValueError("representation: the kept track has no samples")
    f_kept = _pose_features(kept, voxel, angle_bin)
    f_full = _pose_features(full, voxel, angle_bin)
    _, owner = cKDTree(f_kept).query(f_full, k=1)
    owner = np.asarray(owner, np.int64).reshape(-1)
    return owner, np.bincount(owner, minlength=len(kept)).astype(np.int64)


@dataclass(frozen=True)
class CoverageComparison:
    """Coverage (fraction of samples the predicate accepts) of the full and reduced sets;
    ``error`` = reduced − full; ``mismatch``: fraction of full samples whose verdict differs
    from their voxel representative's (None if the reduced set did not come from these voxels)."""

    full: float
    reduced: float
    error: float
    mismatch: float | None
    n_full: int
    n_reduced: int


def coverage_error(full: TaskSpace, reduced: TaskSpace, predicate: Callable, *, voxel: float | None = None,
                   angle_bin: float = np.radians(10.0)) -> dict[str, CoverageComparison]:
    """Measure what a reduction costs, per instrument, with any feasibility predicate.

    Parameters
    ----------
    full, reduced : TaskSpace
    predicate : callable
        ``predicate(positions (N, 3), rotations (N, 3, 3), forces (N, 3), torques (N, 3)) -> (N,) bool``,
        e.g. ``lambda p, R, f, t: cyclopt.feasible(design, p, R, f, t)``.
    voxel : float, optional
        If given (the value used to reduce), also the per-sample mismatch against
        each sample's voxel representative.
    """
    out = {}
    for name, tf in full.tracks.items():
        tr = reduced[name]
        ok_full = np.asarray(predicate(tf.positions, tf.rotations, tf.forces, tf.torques), bool)
        ok_red = np.asarray(predicate(tr.positions, tr.rotations, tr.forces, tr.torques), bool)
        mismatch = None
        if voxel is not None and len(tf):
            _, rep = reduce_track(tf, voxel=voxel, angle_bin=angle_bin, load_fraction=0, keep_extremes=False)
            mismatch = float(np.mean(ok_full != ok_full[rep]))
        cf = float(ok_full.mean()) if len(tf) else float("nan")
        cr = float(ok_red.mean()) if len(tr) else float("nan")
        out[name] = CoverageComparison(cf, cr, cr - cf, mismatch, len(tf), len(tr))
    return out
