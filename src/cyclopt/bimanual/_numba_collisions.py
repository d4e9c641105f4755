"""Compiled :func:`cyclopt.bimanual.collisions.pair_gaps`: the same gaps, one loop per
sample without temporaries (chosen by ``method="numba"``; tests check it agrees with
the NumPy reference). Reuses the crossing check's compiled segment distance."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..problem._numba_constraints import _segment_distance


@njit(cache=True)
def _dist(p0, p1, q0, q1):
    return _segment_distance(p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], q0[0], q0[1], q0[2], q1[0], q1[1], q1[2])


@njit(cache=True)
def pair_gaps_loop(attach_a, feed_a, tube_a, attach_b, feed_b, tube_b, radius_a, radius_b):
    """attach (N, n, 3), feed (n, 3), tube (N, k, 2, 3), radius (k,) per hand → tt (N, na, nb),
    to (N, na + nb, 1), oo (N, ka, kb) (the layout of the NumPy reference)."""
    N = attach_a.shape[0]
    na, nb = feed_a.shape[0], feed_b.shape[0]
    ka, kb = tube_a.shape[1], tube_b.shape[1]
    tt = np.empty((N, na, nb))
    to = np.empty((N, na + nb, 1))
    oo = np.empty((N, ka, kb))
    for s in range(N):
        for i in range(na):
            for j in range(nb):
                tt[s, i, j] = _dist(attach_a[s, i], feed_a[i], attach_b[s, j], feed_b[j])
            best = np.inf
            for q in range(kb):
                d = _dist(attach_a[s, i], feed_a[i], tube_b[s, q, 0], tube_b[s, q, 1]) - radius_b[q]
                if d < best:
                    best = d
            to[s, i, 0] = best
        for j in range(nb):
            best = np.inf
            for p in range(ka):
                d = _dist(attach_b[s, j], feed_b[j], tube_a[s, p, 0], tube_a[s, p, 1]) - radius_a[p]
                if d < best:
                    best = d
            to[s, na + j, 0] = best
        for p in range(ka):
            for q in range(kb):
                oo[s, p, q] = (_dist(tube_a[s, p, 0], tube_a[s, p, 1], tube_b[s, q, 0], tube_b[s, q, 1])
                               - radius_a[p] - radius_b[q])
    return tt, to, oo
