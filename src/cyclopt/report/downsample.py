"""Per-sample series thinned for display; results.json keeps every sample.

A recording has ~16k samples per hand; plotted as they are, the report's strips are megabytes of
figure data and seconds of drawing each. The rules (docs/report.md):

- :func:`minmax`: a line trace of more than ``max_points`` (2000) points is cut into
  ``max_points // 3`` bins of consecutive samples; each bin keeps its smallest and largest finite
  value (at their own times, in time order), and a bin holding a non-finite value (an infeasible
  sample) ends with a gap, so a peak, a dip or a gap is never lost.
- :func:`category_runs`: a strip of per-sample categories (a miss cause per sample) is cut into at
  most ``max_bins`` (1000) bins of consecutive samples; a bin is drawn in every category that occurs
  in it, and neighbouring bins of one category merge into one segment. With fewer samples than
  bins, each sample is its own bin: the strip is exact.

Examples
--------
>>> import numpy as np
>>> x = np.arange(10_000.0); y = np.sin(x / 500); y[5000] = 9.0
>>> xs, ys = minmax(x, y)
>>> len(xs) <= 2000, float(np.nanmax(ys))
(True, 9.0)
>>> runs = category_runs(np.arange(6.0), np.array([0, 0, 3, 3, 0, 0]), max_bins=1000)
>>> runs[3]
[(2.0, 4.0)]
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_POINTS", "MAX_BINS", "minmax", "category_runs"]

#: Points per line trace at most (:func:`minmax`).
MAX_POINTS = 2000
#: Bins per category strip at most (:func:`category_runs`).
MAX_BINS = 1000


def minmax(x, y, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``x``, ``y`` (N,) thinned to at most ``max_points`` points (min and max per bin, gaps kept).

    Returns
    -------
    x, y : (M,) float arrays, M ≤ max_points (the input itself when N ≤ max_points).
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    n = y.size
    if n <= max_points:
        return x, y
    n_bins = max(max_points // 3, 1)
    edges = np.linspace(0, n, n_bins + 1).round().astype(int)
    xs: list[float] = []
    ys: list[float] = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        seg = y[a:b]
        ok = np.isfinite(seg)
        if ok.any():
            vals = np.where(ok, seg, np.inf)
            lo = int(np.argmin(vals))
            hi = int(np.argmax(np.where(ok, seg, -np.inf)))
            for k in sorted({lo, hi}):
                xs.append(float(x[a + k]))
                ys.append(float(seg[k]))
        if not ok.all():
            xs.append(float(x[a + int(np.flatnonzero(~ok)[0])]))
            ys.append(float("nan"))
    return np.asarray(xs), np.asarray(ys)


def category_runs(t, codes, max_bins: int = MAX_BINS) -> dict[int, list[tuple[float, float]]]:
    """Segments ``(t_start, t_end)`` per category of a per-sample strip.

    Parameters
    ----------
    t : (N,) sample times, increasing
    codes : (N,) int category per sample
    max_bins : int

    Returns
    -------
    dict
        ``code → [(t_start, t_end), ...]`` for the codes that occur; a bin spans from its first
        sample's time to the next bin's (the last bin to one sample step past the last sample).
    """
    t = np.asarray(t, float)
    codes = np.asarray(codes, int)
    n = codes.size
    if n == 0:
        return {}
    edges = np.unique(np.linspace(0, n, min(n, max_bins) + 1).round().astype(int))
    step = float(np.median(np.diff(t))) if n > 1 else 1.0
    bounds = np.append(t[edges[:-1]], t[-1] + step)  # (bins + 1,) bin start times and the end
    out: dict[int, list[tuple[float, float]]] = {}
    for c in np.unique(codes):
        hit = np.add.reduceat((codes == c).astype(int), edges[:-1]) > 0  # (bins,)
        # runs of consecutive bins holding the category
        d = np.diff(np.concatenate([[0], hit.astype(int), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        out[int(c)] = [(float(bounds[s]), float(bounds[e])) for s, e in zip(starts, ends)]
    return out
