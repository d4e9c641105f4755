"""Poses no surgeon can make: the two recorded instruments passing through each other.

A recording of two instruments is only physically possible if, at every
synchronised sample, the instruments keep at least the sum of their radii
between their axes. :func:`impossible_poses` counts the samples where they do
not, over the whole instrument, not only the tips: each instrument is a
capsule (radius ``instrument_radius``, default 1.4 mm as in
:mod:`cyclopt.bimanual`) around the segment from its tip back along its tool
axis (``d = R_tip e_x``) to the scaffold's distal plane ``x = distal_plane_x``
(default 100 mm, the case study's scaffold length), at most ``max_length``
(default 100 mm) long. Behind that plane each instrument runs inside its own
overtube in the scaffold, where a design's geometry (checked by
:mod:`cyclopt.bimanual.collisions`) decides; in front of it nothing a design
chooses can separate two shafts that the recording puts in the same place.
A tip proximal of the plane has a capsule of length 0 (its tip sphere).

Synchronised samples are the instants every instrument's track has (times
equal within ``atol``): for an ingested Motive take the tracker's frame grid
minus each instrument's cut gaps. The bimanual code passes its own
synchronised tracks (:func:`cyclopt.bimanual.sync.synchronise`).

Examples
--------
>>> import numpy as np
>>> from cyclopt.data.taskspace import Track
>>> R = np.tile(np.eye(3), (2, 1, 1))
>>> a = Track(np.arange(2.0), [[0.12, 0.0, 0.0], [0.12, 0.0, 0.0]], R, np.zeros((2, 3)))
>>> b = Track(np.arange(2.0), [[0.12, 0.002, 0.0], [0.12, 0.010, 0.0]], R, np.zeros((2, 3)))
>>> rep = impossible_poses({"left": a, "right": b})
>>> rep.n_impossible, rep.n_synchronised, round(rep.min_gap_m * 1e3, 3)
(1, 2, -0.8)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .taskspace import TaskSpace, Track

__all__ = ["DEFAULT_INSTRUMENT_RADIUS", "DEFAULT_DISTAL_PLANE_X", "DEFAULT_MAX_SHAFT", "ContactReport",
           "impossible_poses", "instrument_segments", "segment_distances"]

#: Instrument radius, m (the same default as :mod:`cyclopt.bimanual`).
DEFAULT_INSTRUMENT_RADIUS = 1.4e-3
#: The scaffold's distal plane in S (its length; the case study's 100 mm), m.
DEFAULT_DISTAL_PLANE_X = 0.10
#: Longest shaft checked behind a tip, m.
DEFAULT_MAX_SHAFT = 0.10


def segment_distances(p0, p1, q0, q1) -> np.ndarray:
    """Shortest distance between segments p0→p1 and q0→q1, batched.

    Robust for parallel, collinear, touching and zero-length segments
    (Ericson, *Real-Time Collision Detection*, §5.1.9, vectorised).

    Parameters
    ----------
    p0, p1, q0, q1 : (..., 3)
        Segment end points (broadcast together).

    Returns
    -------
    d : (...)
    """
    p0, p1, q0, q1 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (p0, p1, q0, q1)))
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("...k,...k->...", d1, d1)
    e = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    c = np.einsum("...k,...k->...", d1, r)
    b = np.einsum("...k,...k->...", d1, d2)
    scale = np.maximum(np.maximum(a, e), 1e-300)
    eps = 1e-24 * scale  # squared lengths below this are points
    p_pt = a <= eps
    q_pt = e <= eps
    a_s = np.where(p_pt, 1.0, a)
    e_s = np.where(q_pt, 1.0, e)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0.0, 1.0))
        t = (b * s + f) / e_s
        s = np.where(t < 0.0, np.clip(-c / a_s, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a_s, 0.0, 1.0), s))
        t = np.clip(t, 0.0, 1.0)
    # degenerate cases: one or both segments are points
    s = np.where(p_pt, 0.0, np.where(q_pt, np.clip(-c / a_s, 0.0, 1.0), s))
    t = np.where(q_pt, 0.0, np.where(p_pt, np.clip(f / e_s, 0.0, 1.0), t))
    diff = (p0 + s[..., None] * d1) - (q0 + t[..., None] * d2)
    return np.sqrt(np.einsum("...k,...k->...", diff, diff))


def instrument_segments(positions, rotations, *, distal_plane_x: float = DEFAULT_DISTAL_PLANE_X,
                        max_length: float = DEFAULT_MAX_SHAFT) -> tuple[np.ndarray, np.ndarray]:
    """The checked part of each instrument's axis: from the tip back along ``−R_tip e_x``.

    Parameters
    ----------
    positions : (N, 3)
        Tip positions, m in S.
    rotations : (N, 3, 3)
        Tip rotations (the tool axis is the first column).
    distal_plane_x, max_length : float
        m: the segment stops at ``x = distal_plane_x`` or after ``max_length``, whichever comes first.

    Returns
    -------
    tips, backs : (N, 3), (N, 3)
    """
    p = np.asarray(positions, float)
    d = np.asarray(rotations, float)[:, :, 0]
    dx = d[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        to_plane = np.where(dx > 1e-12, (p[:, 0] - distal_plane_x) / np.where(dx > 1e-12, dx, 1.0), np.inf)
    length = np.clip(to_plane, 0.0, max_length)
    return p, p - length[:, None] * d


@dataclass(frozen=True)
class ContactReport:
    """What :func:`impossible_poses` found (SI units).

    ``impossible``: (N,) bool per synchronised sample; ``gap``: (N,) m, axis
    distance minus the sum of the radii (negative: the instruments overlap);
    ``times``: (N,) s.
    """

    hands: tuple[str, ...]
    n_synchronised: int
    n_impossible: int
    min_gap_m: float
    worst_sample: int | None
    worst_time_s: float | None
    min_tip_distance_m: float
    instrument_radius_m: dict[str, float]
    distal_plane_x_m: float
    max_length_m: float
    impossible: np.ndarray = field(repr=False)
    gap: np.ndarray = field(repr=False)
    times: np.ndarray = field(repr=False)

    @property
    def share(self) -> float:
        """Fraction of the synchronised samples that are impossible (nan when there are none)."""
        return self.n_impossible / self.n_synchronised if self.n_synchronised else math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no per-sample arrays; ``None`` for what does not exist)."""
        fin = (lambda v: None if v is None or not math.isfinite(v) else float(v))  # noqa: E731
        return {"hands": list(self.hands), "n_synchronised": self.n_synchronised, "n_impossible": self.n_impossible,
                "share": fin(self.share), "min_gap_m": fin(self.min_gap_m), "worst_sample": self.worst_sample,
                "worst_time_s": fin(self.worst_time_s), "min_tip_distance_m": fin(self.min_tip_distance_m),
                "instrument_radius_m": dict(self.instrument_radius_m), "distal_plane_x_m": self.distal_plane_x_m,
                "max_length_m": self.max_length_m,
                "test": "instrument axes (tip back along the tool axis to the distal plane) closer than the "
                        "sum of the instrument radii"}


def _common(tracks: Mapping[str, Track], atol: float) -> dict[str, np.ndarray]:
    """Per track, the indices of the instants every track has (times within ``atol``)."""
    names = list(tracks)
    ts = [np.asarray(tracks[h].times, float) for h in names]
    if all(t.shape == ts[0].shape and np.allclose(t, ts[0], rtol=0.0, atol=atol) for t in ts[1:]):
        return {h: np.arange(ts[0].size) for h in names}
    ref = ts[0]
    keep = np.ones(ref.size, bool)
    nearest = {}
    for h, t in zip(names, ts):
        if t.size == 0:
            return {h2: np.zeros(0, int) for h2 in names}
        j = np.clip(np.searchsorted(t, ref), 1, max(t.size - 1, 1))
        j = np.where(np.abs(t[j - 1] - ref) <= np.abs(t[np.minimum(j, t.size - 1)] - ref), j - 1,
                     np.minimum(j, t.size - 1))
        keep &= np.abs(t[j] - ref) <= atol
        nearest[h] = j
    return {h: nearest[h][keep] for h in names}


def impossible_poses(taskspace: TaskSpace | Mapping[str, Track], hands=None, *,
                     instrument_radius: float | Mapping[str, float] = DEFAULT_INSTRUMENT_RADIUS,
                     distal_plane_x: float = DEFAULT_DISTAL_PLANE_X, max_length: float = DEFAULT_MAX_SHAFT,
                     atol: float = 1e-6) -> ContactReport:
    """Count the synchronised samples where two instruments come closer than their radii allow.

    Parameters
    ----------
    taskspace : TaskSpace or mapping of hand → Track
        Tracks in S (tip poses).
    hands : sequence of str, optional
        The instruments to check (default: all). With fewer than two there is
        nothing to check: 0 of 0.
    instrument_radius : float or mapping of hand → float
        m.
    distal_plane_x, max_length : float
        m; see :func:`instrument_segments`.
    atol : float
        s; times this close are the same instant.

    Returns
    -------
    ContactReport
    """
    src = taskspace.tracks if isinstance(taskspace, TaskSpace) else dict(taskspace)
    names = tuple(src if hands is None else hands)
    missing = [h for h in names if h not in src]
    if missing:
        raise KeyError(f"impossible_poses: no track for {missing}; the tracks are {sorted(src)}")
    radii = {h: float(instrument_radius[h] if isinstance(instrument_radius, Mapping) else instrument_radius)
             for h in names}
    for h, r in radii.items():
        if not (math.isfinite(r) and r >= 0):
            raise ValueError(f"impossible_poses: instrument radius of {h!r} must be finite and ≥ 0, got {r}")
    if not (math.isfinite(max_length) and max_length >= 0):
        raise ValueError(f"impossible_poses: max_length must be finite and ≥ 0, got {max_length}")
    empty = np.zeros(0)
    if len(names) < 2:
        return ContactReport(names, 0, 0, math.nan, None, None, math.nan, radii, float(distal_plane_x),
                             float(max_length), np.zeros(0, bool), empty, empty)
    idx = _common({h: src[h] for h in names}, atol)
    n = len(idx[names[0]])
    segs = {h: instrument_segments(src[h].positions[idx[h]], src[h].rotations[idx[h]],
                                   distal_plane_x=distal_plane_x, max_length=max_length) for h in names}
    gap = np.full(n, np.inf)
    tip_d = np.full(n, np.inf)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            a, b = segs[names[i]], segs[names[j]]
            d = segment_distances(a[0], a[1], b[0], b[1])
            gap = np.minimum(gap, d - radii[names[i]] - radii[names[j]])
            tip_d = np.minimum(tip_d, np.linalg.norm(a[0] - b[0], axis=1))
    bad = gap < 0.0
    times = np.asarray(src[names[0]].times, float)[idx[names[0]]]
    w = int(np.argmin(gap)) if n else None
    return ContactReport(names, n, int(bad.sum()), float(gap[w]) if w is not None else math.nan, w,
                         float(times[w]) if w is not None else None,
                         float(tip_d.min()) if n else math.nan, radii, float(distal_plane_x), float(max_length),
                         bad, gap, times)
