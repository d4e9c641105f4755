"""Compiled tendon-crossing deficits: the same computation as
:func:`cyclopt.problem.constraints.tendon_distances` + the deficit reduction,
fused per pose without temporaries (chosen by ``method="numba"``; tests check
it agrees with the NumPy reference)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _segment_distance(p0x, p0y, p0z, p1x, p1y, p1z, q0x, q0y, q0z, q1x, q1y, q1z):
    # Ericson §5.1.9, the same branches as the NumPy reference.
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    d2x, d2y, d2z = q1x - q0x, q1y - q0y, q1z - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    scale = max(max(a, e), 1e-300)
    eps = 1e-24 * scale
    p_pt = a <= eps
    q_pt = e <= eps
    if p_pt and q_pt:
        s = 0.0
        t = 0.0
    elif p_pt:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    elif q_pt:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    else:
        denom = a * e - b * b
        if denom <= 1e-12 * a * e:
            s = 0.0
        else:
            s = min(max((b * f - c * e) / denom, 0.0), 1.0)
        t = (b * s + f) / e
        if t < 0.0:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        elif t > 1.0:
            t = 1.0
            s = min(max((b - c) / a, 0.0), 1.0)
    dx = p0x + s * d1x - (q0x + t * d2x)
    dy = p0y + s * d1y - (q0y + t * d2y)
    dz = p0z + s * d1z - (q0z + t * d2z)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def crossing_deficits(o, d, b, attach, clearance, near):
    """Per tendon pair (triu order), the largest ``max(0, clearance − distance)`` over poses.

    o, d : (N, 3) tool origins and axes; b : (n, 3) feeding points; attach : (n,).
    """
    N = o.shape[0]
    n = attach.shape[0]
    P = n * (n - 1) // 2
    out = np.zeros(P)
    start = np.empty((n, 3))
    length = np.empty(n)
    for k in range(N):
        for i in range(n):
            ax = o[k, 0] + attach[i] * d[k, 0]
            ay = o[k, 1] + attach[i] * d[k, 1]
            az = o[k, 2] + attach[i] * d[k, 2]
            vx, vy, vz = b[i, 0] - ax, b[i, 1] - ay, b[i, 2] - az
            L = math.sqrt(vx * vx + vy * vy + vz * vz)
            length[i] = L
            start[i, 0], start[i, 1], start[i, 2] = ax, ay, az
        q = 0
        for i in range(n):
            for j in range(i + 1, n):
                shared = abs(attach[i] - attach[j]) < clearance
                if shared:
                    if length[i] <= near or length[j] <= near:
                        q += 1
                        continue
                    si = near / length[i]
                    sj = near / length[j]
                else:
                    si = 0.0
                    sj = 0.0
                pix = start[i, 0] + si * (b[i, 0] - start[i, 0])
                piy = start[i, 1] + si * (b[i, 1] - start[i, 1])
                piz = start[i, 2] + si * (b[i, 2] - start[i, 2])
                pjx = start[j, 0] + sj * (b[j, 0] - start[j, 0])
                pjy = start[j, 1] + sj * (b[j, 1] - start[j, 1])
                pjz = start[j, 2] + sj * (b[j, 2] - start[j, 2])
                dist = _segment_distance(pix, piy, piz, b[i, 0], b[i, 1], b[i, 2],
                                         pjx, pjy, pjz, b[j, 0], b[j, 1], b[j, 2])
                deficit = clearance - dist
                if deficit > out[q]:
                    out[q] = deficit
                q += 1
    return out


# -- the whole constraint check in one call (the objective's fast path) -------------------
#: Longest array :func:`pairwise_sum` takes (NumPy's block: no recursion below it).
PAIRWISE_BLOCK = 128


@njit(cache=True)
def pairwise_sum(a, lo, n):
    """``numpy.sum`` of ``a[lo:lo+n]``, ``n ≤ 128``, in NumPy's own summation order
    (eight accumulators), so that results are bitwise NumPy's (tested). Not recursive:
    numba's cache of recursive functions is unreliable."""
    if n > PAIRWISE_BLOCK:
        raise ValueError("pairwise_sum: at most 128 elements")
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - (n % 8)
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, inline="always")
def _pos(v):
    # np.maximum(0.0, v) and max(0.0, v) for finite v (+0.0 for v = -0.0)
    return v if v > 0.0 else 0.0


@njit(cache=True)
def constraint_amounts(attach, feed_x, b, L_tool, L_s, R_s, bend_at, curved, min_distal, o, d,
                       clearance, near, with_origin, out):
    """The amounts of :func:`cyclopt.problem.constraints.check_constraints` in one call,
    with the same floating-point operations in the same order (bitwise equal; tested).

    attach, feed_x : (n,); b : (n, 3) feeding points; o, d : (N, 3) tool origins and axes
    (from :func:`~cyclopt.problem.constraints.tool_origins`); ``out (6,)`` receives
    attachments, bend, feeding, x_distance, origin (0 unless ``with_origin``), crossing.
    """
    n = attach.shape[0]
    tmp = np.empty(max(n, n * (n - 1) // 2))
    limit = bend_at if curved else L_tool
    for i in range(n):
        tmp[i] = _pos(-attach[i]) + _pos(attach[i] - limit)
    out[0] = pairwise_sum(tmp, 0, n)
    if curved:
        out[1] = _pos(-bend_at) + _pos(bend_at - (L_tool - min_distal))
    else:
        out[1] = 0.0
    for i in range(n):
        tmp[i] = _pos(-feed_x[i]) + _pos(feed_x[i] - L_s)
    out[2] = pairwise_sum(tmp, 0, n)
    x_front = min(feed_x[0], min(feed_x[1], feed_x[2]))
    x_back = max(feed_x[3], max(feed_x[4], feed_x[5]))
    p_max = attach[0]
    p_min = attach[0]
    for i in range(1, n):
        if attach[i] > p_max:
            p_max = attach[i]
        if attach[i] < p_min:
            p_min = attach[i]
    out[3] = _pos((p_max - p_min) - (x_front - x_back))
    out[4] = 0.0
    if with_origin:
        worst = -np.inf
        for k in range(o.shape[0]):
            radial = math.hypot(o[k, 1], o[k, 2])
            v = _pos(radial - R_s) + _pos(-o[k, 0]) + _pos(o[k, 0] - L_s)
            if v > worst:
                worst = v
        out[4] = worst
    deficits = crossing_deficits(o, d, b, attach, clearance, near)
    out[5] = pairwise_sum(deficits, 0, deficits.shape[0])


@njit(cache=True)
def hole_deficit_kernel(theta, feed_x, attach, R, wall, radius, min_edge, pad):
    """The ``holes`` constraint (:func:`cyclopt.problem.constraints.hole_deficit`), compiled:
    the same stretches, pair filter and sum, m."""
    n = theta.shape[0]
    bx = np.empty(n)
    by = np.empty(n)
    bz = np.empty(n)
    sx = np.empty((n, 3))
    ex = np.empty((n, 3))
    reach = np.empty(n)
    x_o = 0.0
    for i in range(n):
        x_o += feed_x[i] - attach[i]
    x_o /= n
    for i in range(n):
        c, s = math.cos(theta[i]), math.sin(theta[i])
        bx[i], by[i], bz[i] = feed_x[i], R * c, R * s
        ux, uy, uz = bx[i] - (x_o + attach[i]), by[i], bz[i]
        norm = max(math.sqrt(ux * ux + uy * uy + uz * uz), 1e-300)
        ux, uy, uz = ux / norm, uy / norm, uz / norm
        dot = uy * c + uz * s
        cos_a = min(max(dot, 1e-6), 1.0)
        tan_a = math.sqrt(1.0 - cos_a * cos_a) / cos_a
        A = uy * uy + uz * uz
        B = R * dot
        disc = max(B * B - A * (R * R - (R - wall) ** 2), 0.0)
        depth = (B - math.sqrt(disc)) / max(A, 1e-300) if A > 0 else math.inf
        depth = min(depth, 1.0)
        ext = radius * tan_a + pad
        sx[i, 0], sx[i, 1], sx[i, 2] = bx[i] + ext * ux, by[i] + ext * uy, bz[i] + ext * uz
        back = depth + ext
        ex[i, 0], ex[i, 1], ex[i, 2] = bx[i] - back * ux, by[i] - back * uy, bz[i] - back * uz
        reach[i] = max(ext, back)
    need = min_edge + 2 * radius
    total = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy, dz = bx[i] - bx[j], by[i] - by[j], bz[i] - bz[j]
            if math.sqrt(dx * dx + dy * dy + dz * dz) >= reach[i] + reach[j] + need:
                continue
            gap = _segment_distance(sx[i, 0], sx[i, 1], sx[i, 2], ex[i, 0], ex[i, 1], ex[i, 2],
                                    sx[j, 0], sx[j, 1], sx[j, 2], ex[j, 0], ex[j, 1], ex[j, 2]) - 2 * radius
            if gap < min_edge:
                total += min_edge - gap
    return total
