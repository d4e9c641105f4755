"""Synchronise the hands' tracks in time: the two instruments at the same instants.

The collision checks compare the hands sample by sample, so every hand's track
must have the same times. :func:`synchronise` returns tracks on one common time
base: unchanged when the times already agree, otherwise every track resampled
at the reference times inside the span they all cover (positions, forces and
torques linearly, rotations by slerp on the shortest arc).

Examples
--------
>>> import numpy as np
>>> from cyclopt.data.taskspace import Track
>>> R = np.tile(np.eye(3), (3, 1, 1))
>>> a = Track(np.array([0.0, 1.0, 2.0]), np.zeros((3, 3)), R, np.zeros((3, 3)))
>>> b = Track(np.array([0.5, 1.5, 2.5]), np.ones((3, 3)), R, np.zeros((3, 3)))
>>> s = synchronise({"left": a, "right": b})
>>> s["left"].times.tolist(), s["right"].times.tolist()
([1.0, 2.0], [1.0, 2.0])
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..data.taskspace import TaskSpace, Track
from ..rotations import matrix_from_quaternion, quaternion_from_matrix, quaternion_slerp

__all__ = ["synchronise", "resample_track", "synchronised_taskspace", "same_times"]


def same_times(tracks: Mapping[str, Track], atol: float = 1e-9) -> bool:
    """Whether every track has the same times (same length, equal to ``atol`` s)."""
    ts = [np.asarray(t.times) for t in tracks.values()]
    return all(t.shape == ts[0].shape and np.allclose(t, ts[0], rtol=0.0, atol=atol) for t in ts[1:])


def resample_track(track: Track, times) -> Track:
    """``track`` at ``times`` (within its span): linear in position and load, slerp in rotation.

    Parameters
    ----------
    track : Track
        Times must be strictly increasing where it is interpolated.
    times : (M,)
        s, inside ``[track.times[0], track.times[-1]]``.

    Returns
    -------
    Track
        M samples.

    Raises
    ------
    ValueError
        A time outside the track's span (no extrapolation).
    """
    t = np.asarray(track.times, float)
    g = np.asarray(times, float)
    if t.size == 0:
        raise ValueError("resample_track: the track has no samples")
    if g.size and (g.min() < t[0] - 1e-12 or g.max() > t[-1] + 1e-12):
        raise ValueError(f"resample_track: times {g.min()}..{g.max()} s leave the track's span {t[0]}..{t[-1]} s")
    if t.size == 1:
        idx = np.zeros(g.size, int)
        return Track(g, track.positions[idx], track.rotations[idx], track.forces[idx], track.torques[idx])
    hi = np.clip(np.searchsorted(t, g, side="right"), 1, t.size - 1)
    lo = hi - 1
    span = t[hi] - t[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(span > 0, (g - t[lo]) / span, 0.0)
    u = np.clip(u, 0.0, 1.0)

    def lin(a):
        return a[lo] + u[:, None] * (a[hi] - a[lo])

    q = quaternion_from_matrix(track.rotations)
    R = matrix_from_quaternion(quaternion_slerp(q[lo], q[hi], u))
    return Track(g, lin(track.positions), R, lin(track.forces), lin(track.torques))


def _bridged_gap(track: Track, g: np.ndarray) -> np.ndarray:
    """``(M,)`` s: length of the interval between the track's samples around each time of ``g`` (0 at a sample)."""
    t = np.asarray(track.times, float)
    if t.size < 2:
        return np.zeros(g.size)
    hi = np.clip(np.searchsorted(t, g, side="right"), 1, t.size - 1)
    gap = t[hi] - t[hi - 1]
    on = np.isclose(t[hi - 1], g, rtol=0, atol=1e-9) | np.isclose(t[hi], g, rtol=0, atol=1e-9)
    return np.where(on, 0.0, gap)


def synchronise(tracks: Mapping[str, Track], reference: str | None = None, *, atol: float = 1e-9,
                max_gap: float = 0.1) -> dict[str, Track]:
    """The tracks on one time base.

    Parameters
    ----------
    tracks : mapping of str to Track
        One per hand.
    reference : str, optional
        The hand whose times are kept (default: the first). Its samples outside
        the span every track covers are dropped; the others are resampled there.
    atol : float
        s. Times this close count as equal (then nothing is resampled).
    max_gap : float
        s. A reference time that falls where another track misses more than this
        (its samples around it are more than ``max_gap`` + its median interval apart,
        e.g. an occlusion) is dropped, not interpolated across.

    Returns
    -------
    dict of str to Track
        Same keys, same number of samples, same times.

    Raises
    ------
    ValueError
        No tracks, or spans that do not overlap.
    """
    tracks = dict(tracks)
    if not tracks:
        raise ValueError("synchronise: no tracks")
    if same_times(tracks, atol):
        return tracks
    ref = next(iter(tracks)) if reference is None else reference
    if ref not in tracks:
        raise KeyError(f"synchronise: no hand {ref!r}; the tracks are {list(tracks)}")
    lo = max(float(t.times[0]) for t in tracks.values() if len(t))
    hi = min(float(t.times[-1]) for t in tracks.values() if len(t))
    if any(len(t) == 0 for t in tracks.values()) or lo > hi:
        spans = {k: (float(t.times[0]), float(t.times[-1])) if len(t) else None for k, t in tracks.items()}
        raise ValueError(f"synchronise: the tracks' time spans do not overlap ({spans} s)")
    g = np.asarray(tracks[ref].times, float)
    g = g[(g >= lo) & (g <= hi)]
    keep = np.ones(g.size, bool)
    for k, t in tracks.items():
        if k != ref:
            dt = float(np.median(np.diff(t.times))) if len(t) > 1 else 0.0
            keep &= _bridged_gap(t, g) - dt <= max_gap + 1e-9  # time without samples, as data.processing
    g = g[keep]
    return {k: resample_track(t, g) for k, t in tracks.items()}


def synchronised_taskspace(taskspace: TaskSpace, hands=None, reference: str | None = None, *,
                           max_gap: float = 0.1) -> TaskSpace:
    """A TaskSpace whose ``hands`` (default: all instruments) share one time base (see :func:`synchronise`)."""
    hands = list(taskspace.instruments if hands is None else hands)
    synced = synchronise({h: taskspace[h] for h in hands}, reference, max_gap=max_gap)
    meta = dict(taskspace.meta)
    meta["synchronised"] = {"hands": hands, "reference": reference or hands[0], "n_samples": len(synced[hands[0]])}
    return TaskSpace(synced, meta)
