"""Per-tendon numbers for the sheet and the checks: length range and peak tension over a task.

Examples
--------
>>> import numpy as np
>>> from cyclopt import standard_design, home_pose
>>> from cyclopt.data.taskspace import Track
>>> d = standard_design()
>>> p, R = home_pose(d)
>>> track = Track(times=[0.0], positions=p[None], rotations=R[None], forces=np.zeros((1, 3)))
>>> s = tendon_stats(d, track)
>>> s.n_samples, s.n_feasible
(1, 1)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..design import Design
from ..feasibility import tensions
from ..kinematics import home_pose, tendon_lengths

__all__ = ["TendonStats", "tendon_stats"]


@dataclass(frozen=True)
class TendonStats:
    """Tendon numbers of one instrument (SI units).

    Attributes
    ----------
    home_length : (n,)
        Tendon lengths at the home pose, m.
    length_min, length_max : (n,) or None
        Range over the task's samples, m (None without a task).
    peak_tension : (n,) or None
        Largest tension over the feasible samples used (L1 distribution,
        :func:`cyclopt.tensions`), N; NaN if no sample is feasible.
    n_samples, n_feasible : int
        Samples used for the tensions (the task, subsampled evenly) and those the
        tendons can hold.
    n_task : int
        Samples in the task before subsampling.
    """

    home_length: np.ndarray
    length_min: np.ndarray | None = None
    length_max: np.ndarray | None = None
    peak_tension: np.ndarray | None = None
    n_samples: int = 0
    n_feasible: int = 0
    n_task: int = 0


def tendon_stats(design: Design, track=None, *, max_samples: int = 20000, max_samples_lp: int = 300) -> TendonStats:
    """Tendon lengths at the home pose and, given a task ``track``
    (:class:`cyclopt.data.taskspace.Track`), the length range and peak tension over it.

    Lengths are over every sample. Tensions are over an even subsample of at most
    ``max_samples`` samples for 6 tendons (the vectorised analytic solution, ~15 µs a
    sample) and ``max_samples_lp`` for more (one linear program a sample, ~5 ms);
    ``n_samples`` / ``n_task`` say how many were used.
    """
    p, R = home_pose(design)
    home = tendon_lengths(design, p[None], R[None])[0]
    if track is None:
        return TendonStats(home_length=home)
    n_task = len(track)
    if n_task == 0:
        raise ValueError("task: the track has no samples")
    lengths = tendon_lengths(design, track.positions, track.rotations)
    cap = max_samples if design.n_tendons == 6 else max_samples_lp
    idx = np.unique(np.linspace(0, n_task - 1, min(n_task, cap)).round().astype(int))
    t = tensions(design, track.positions[idx], track.rotations[idx], track.forces[idx], track.torques[idx])
    ok = np.all(np.isfinite(t), axis=1)
    peak = np.max(t[ok], axis=0) if ok.any() else np.full(design.n_tendons, np.nan)
    return TendonStats(home_length=home, length_min=np.nanmin(lengths, axis=0), length_max=np.nanmax(lengths, axis=0),
                       peak_tension=peak, n_samples=int(idx.size), n_feasible=int(ok.sum()), n_task=n_task)
