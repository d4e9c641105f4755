"""The numba production kernel: feasibility and tension margin, fused per pose.

Per tip pose, in one pass and without allocating:

1. tool pose from the tip pose (MODEL.md), attachment points, unit tendon
   vectors; a zero-length tendon, an attachment outside the scaffold's
   cylinder or non-finite input makes the pose infeasible (−inf);
2. the augmented 5×(n+1) system ``[A | −w]`` with the moment rows along
   ``e1 = R_T e_y``, ``e2 = R_T e_z`` divided by the tool length (as
   :func:`cyclopt.tension.scale_system`);
3. Gaussian elimination with complete pivoting; the pose is singular when the
   fifth pivot is at most ``RANK_RTOL`` times the first (the pivots of a
   complete-pivoting LU stand in for the singular values that the NumPy
   reference uses; they agree on every non-borderline pose);
4. n = 6: null vector h and a particular solution t_p by back-substitution,
   then ``t = t_p + λ h``. With ``c = t_mid − t_p`` and ``r = (t_max − t_min)/2``
   the margin is ``r − max_{i<j} |h_j c_i − h_i c_j| / (|h_i| + |h_j|)`` (the
   min-over-pairs formula of :func:`cyclopt.tension.margin_single_redundancy`,
   written for pairs of tendons); feasibility is the division-free pair test
   ``|h_j c_i − h_i c_j| ≤ r (|h_i| + |h_j|)`` for all pairs, with early exit.
5. n > 6: the exact dual of the margin LP. The margin is
   ``r − min_{A e = β} ‖e‖_∞`` with ``β = −w − A t_mid``, and by LP duality
   ``min ‖e‖_∞ = max_z (β·z) / ‖Aᵀz‖₁``, attained at a ray z orthogonal to four
   columns of A. The kernel enumerates the C(n, 4) four-column subsets (15,
   35, 70 for n = 6, 7, 8) on the eliminated system (row operations leave the
   ratio unchanged). Every z gives a valid lower bound, so a badly
   conditioned subset can never make the result too optimistic.

:func:`pose_margin` and :func:`design_arrays` are a stable interface for
other njit code (e.g. the workspace loops); :func:`evaluate` is what
:func:`cyclopt.feasible` calls.

Examples
--------
>>> import numpy as np, cyclopt
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> z = np.zeros((1, 3))
>>> evaluate(d, p[None], R[None], z, z, np.zeros(3), np.zeros(3), want_margin=False, threads=1).tolist()
[True]
"""

from __future__ import annotations

import contextlib
import math

import numba
import numpy as np
from numba import njit, prange

from ..kinematics import MIN_TENDON_LENGTH, bend_rotation
from ..tension import RANK_RTOL

__all__ = ["evaluate", "pose_margin", "pose_margin_work", "make_work", "margins_serial", "design_arrays"]

_CHUNK = 2048  # poses per parallel task: scratch is allocated once per chunk
_INFEASIBLE = -1.0  # returned for an infeasible pose when want_margin is False
_FEASIBLE = 0.0
#: The n = 6 fast path decides a pose only when its five leading columns certify
#: ``σ5/σ1 ≥ |det A_S| / (‖A_S‖_F⁴ ‖A‖_F) > FAST_RTOL`` (≫ RANK_RTOL), so that it is
#: both accurate and certainly full rank; other poses take the complete-pivoting path.
FAST_RTOL = 1e-4


def _laplace_tables():
    """Index tables for the 21 maximal minors of the 5×7 matrix [A | β] by Laplace
    expansion along rows (0, 1): 2×2 minors of rows (0,1) and (3,4) for the 21 column
    pairs, 3×3 minors of rows (2,3,4) for the 35 column triples."""
    from itertools import combinations

    pairs = list(combinations(range(7), 2))
    triples = list(combinations(range(7), 3))
    subsets = list(combinations(range(7), 5))
    pid = {p: i for i, p in enumerate(pairs)}
    tid = {t: i for i, t in enumerate(triples)}
    t_pair = np.array([[pid[(t[1], t[2])], pid[(t[0], t[2])], pid[(t[0], t[1])]] for t in triples], np.int64)
    s_pair = np.empty((21, 10), np.int64)
    s_trip = np.empty((21, 10), np.int64)
    s_sign = np.empty((21, 10))
    for s, S in enumerate(subsets):
        for q, (a, b) in enumerate(combinations(range(5), 2)):
            rest = tuple(S[k] for k in range(5) if k not in (a, b))
            s_pair[s, q] = pid[(S[a], S[b])]
            s_trip[s, q] = tid[rest]
            s_sign[s, q] = (-1.0) ** (a + b + 1)
    sid = {S: i for i, S in enumerate(subsets)}
    # |h_k| = |det A without column k|; |g_ij| = |det [A without columns i, j | β]|
    h_sub = np.array([sid[tuple(c for c in range(6) if c != k)] for k in range(6)], np.int64)
    tendon_pairs = list(combinations(range(6), 2))
    g_i = np.array([i for i, _ in tendon_pairs], np.int64)
    g_j = np.array([j for _, j in tendon_pairs], np.int64)
    g_sub = np.array([sid[tuple(c for c in range(6) if c not in (i, j)) + (6,)] for i, j in tendon_pairs], np.int64)
    return (np.array([p[0] for p in pairs], np.int64), np.array([p[1] for p in pairs], np.int64),
            np.array([t[0] for t in triples], np.int64), np.array([t[1] for t in triples], np.int64),
            np.array([t[2] for t in triples], np.int64), t_pair, s_pair, s_trip, s_sign, h_sub, g_i, g_j, g_sub)


(_PA, _PB, _TA, _TB, _TC, _T_PAIR, _S_PAIR, _S_TRIP, _S_SIGN, _H_SUB, _G_I, _G_J, _G_SUB) = _laplace_tables()


def design_arrays(design):
    """Unpack a :class:`~cyclopt.design.Design` for :func:`pose_margin`.

    Stable interface. Returns ``(feed (n,3), attach (n,), tool_length,
    bend_at, Rb (3,3), curved, tmin, tmax)``: contiguous, writable float64 arrays
    (copies), floats and a bool. ``bend_at`` is 0.0 and ``Rb`` the identity for a straight tool.
    """
    tool = design.tool
    # Writable copies: a Design's arrays are read-only, and read-only arguments would make numba
    # compile second specialisations of the kernels (the objective passes writable ones).
    return (
        np.array(design.feeding_points, dtype=np.float64, order="C"),
        np.array(design.attach, dtype=np.float64, order="C"),
        float(tool.length),
        float(tool.bend_at) if tool.curved else 0.0,
        np.array(bend_rotation(tool), dtype=np.float64, order="C"),
        bool(tool.curved),
        float(design.tension.min),
        float(design.tension.max),
    )


@njit(cache=True)
def make_work(n):
    """Scratch for :func:`pose_margin_work`: ``(M (11, n+1), perm (n,) int64)``. Stable interface."""
    return np.empty((11, n + 1)), np.empty(n, np.int64)


@njit(cache=True)
def _full_rank(M, perm, n, det):
    """σ5/σ1 > RANK_RTOL for the A kept in ``M[5:10, :n]``, exactly as the NumPy reference decides.

    Cheap sufficient test first: with S the five pivot columns,
    ``σ5(A)/σ1(A) ≥ |det A_S| / (‖A_S‖_F⁴ ‖A‖_F)``. Only when that bound is
    inconclusive (near-singular poses) are the singular values computed.
    """
    fro2 = 0.0
    for j in range(n):
        fro2 += M[10, j]
    s2 = 0.0
    for k in range(5):
        s2 += M[10, perm[k]]
    if det > RANK_RTOL * s2 * s2 * math.sqrt(fro2):
        return True
    A = np.empty((5, n))
    for i in range(5):
        for j in range(n):
            A[i, j] = M[5 + i, j]
    sv = np.linalg.svd(A)[1]
    return sv[4] > RANK_RTOL * sv[0]


@njit(cache=True, inline="always")
def _d2(a, b, c, d):
    return a * d - b * c


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _fast6(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, p, R, f, tau, wf, wm, want_margin, M):
    """n = 6 fast path: fixed column order with row pivoting, no allocation, few branches.

    Returns the result, or NaN when it cannot decide accurately (the five leading
    columns are not certifiably well conditioned): the caller then takes the
    complete-pivoting path with the exact rank test. −inf for degenerate poses.
    """
    s = 0.0
    for a in range(3):
        s += p[a] + f[a] + tau[a] + R[a, 0] + R[a, 1] + R[a, 2]
    if not (s - s) == 0.0:
        return -math.inf
    if curved:
        r00 = R[0, 0] * Rb[0, 0] + R[0, 1] * Rb[0, 1] + R[0, 2] * Rb[0, 2]
        r10 = R[1, 0] * Rb[0, 0] + R[1, 1] * Rb[0, 1] + R[1, 2] * Rb[0, 2]
        r20 = R[2, 0] * Rb[0, 0] + R[2, 1] * Rb[0, 1] + R[2, 2] * Rb[0, 2]
        r01 = R[0, 0] * Rb[1, 0] + R[0, 1] * Rb[1, 1] + R[0, 2] * Rb[1, 2]
        r11 = R[1, 0] * Rb[1, 0] + R[1, 1] * Rb[1, 1] + R[1, 2] * Rb[1, 2]
        r21 = R[2, 0] * Rb[1, 0] + R[2, 1] * Rb[1, 1] + R[2, 2] * Rb[1, 2]
        r02 = R[0, 0] * Rb[2, 0] + R[0, 1] * Rb[2, 1] + R[0, 2] * Rb[2, 2]
        r12 = R[1, 0] * Rb[2, 0] + R[1, 1] * Rb[2, 1] + R[1, 2] * Rb[2, 2]
        r22 = R[2, 0] * Rb[2, 0] + R[2, 1] * Rb[2, 1] + R[2, 2] * Rb[2, 2]
        rest = tool_length - bend_at
        ox = p[0] - bend_at * r00 - rest * R[0, 0]
        oy = p[1] - bend_at * r10 - rest * R[1, 0]
        oz = p[2] - bend_at * r20 - rest * R[2, 0]
    else:
        r00, r10, r20 = R[0, 0], R[1, 0], R[2, 0]
        r01, r11, r21 = R[0, 1], R[1, 1], R[2, 1]
        r02, r12, r22 = R[0, 2], R[1, 2], R[2, 2]
        ox = p[0] - tool_length * r00
        oy = p[1] - tool_length * r10
        oz = p[2] - tool_length * r20
    inv_len = 1.0 / tool_length
    rs2 = feed[0, 1] * feed[0, 1] + feed[0, 2] * feed[0, 2]
    tmid = 0.5 * (tmax + tmin)
    r = 0.5 * (tmax - tmin)
    bad = False
    mom2 = 0.0  # Σ of the squared moment-row entries: ‖A‖_F² = 6 + mom2
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    s4 = 0.0
    c5 = 0.0
    for i in range(6):
        pi = attach[i]
        ay = oy + pi * r10
        az = oz + pi * r20
        vx = feed[i, 0] - (ox + pi * r00)
        vy = feed[i, 1] - ay
        vz = feed[i, 2] - az
        ln = math.sqrt(vx * vx + vy * vy + vz * vz)
        bad |= (ay * ay + az * az >= rs2) | (ln <= MIN_TENDON_LENGTH)
        il = 1.0 / ln
        ux = vx * il
        uy = vy * il
        uz = vz * il
        q = pi * inv_len
        m3 = -q * (r02 * ux + r12 * uy + r22 * uz)
        m4 = q * (r01 * ux + r11 * uy + r21 * uz)
        M[0, i] = ux
        M[1, i] = uy
        M[2, i] = uz
        M[3, i] = m3
        M[4, i] = m4
        s0 += ux
        s1 += uy
        s2 += uz
        s3 += m3
        s4 += m4
        c5 = m3 * m3 + m4 * m4
        mom2 += c5
    if bad:
        return -math.inf
    # β = −w − A t_mid, so that t = t_mid + e with A e = β
    lx = p[0] - ox
    ly = p[1] - oy
    lz = p[2] - oz
    Mx = ly * f[2] - lz * f[1] + tau[0] + (r10 * wm[2] - r20 * wm[1])
    My = lz * f[0] - lx * f[2] + tau[1] + (r20 * wm[0] - r00 * wm[2])
    Mz = lx * f[1] - ly * f[0] + tau[2] + (r00 * wm[1] - r10 * wm[0])
    M[0, 6] = -(f[0] + wf[0]) - tmid * s0
    M[1, 6] = -(f[1] + wf[1]) - tmid * s1
    M[2, 6] = -(f[2] + wf[2]) - tmid * s2
    M[3, 6] = -(r01 * Mx + r11 * My + r21 * Mz) * inv_len - tmid * s3
    M[4, 6] = -(r02 * Mx + r12 * My + r22 * Mz) * inv_len - tmid * s4
    # LU with row pivoting on columns 0..4; column 5 is the free one
    det = 1.0
    for k in range(5):
        piv = k
        best = abs(M[k, k])
        for i in range(k + 1, 5):
            v = abs(M[i, k])
            if v > best:
                best = v
                piv = i
        det *= best
        for j in range(k, 7):  # unconditional swap (a no-op when piv == k)
            a0 = M[k, j]
            M[k, j] = M[piv, j]
            M[piv, j] = a0
        ip = 1.0 / M[k, k]
        for i in range(k + 1, 5):
            fac = M[i, k] * ip
            for j in range(k + 1, 7):
                M[i, j] -= fac * M[k, j]
    # certified rank: σ5/σ1 ≥ |det A_S| / (‖A_S‖_F⁴ ‖A‖_F), S = columns 0..4
    fro2 = 6.0 + mom2
    s2S = fro2 - 1.0 - c5
    if not det > FAST_RTOL * s2S * s2S * math.sqrt(fro2):
        return math.nan
    # back-substitution: h (h5 = 1) and e (e5 = 0)
    h4 = -M[4, 5] / M[4, 4]
    e4 = M[4, 6] / M[4, 4]
    h3 = -(M[3, 5] + M[3, 4] * h4) / M[3, 3]
    e3 = (M[3, 6] - M[3, 4] * e4) / M[3, 3]
    h2 = -(M[2, 5] + M[2, 4] * h4 + M[2, 3] * h3) / M[2, 2]
    e2 = (M[2, 6] - M[2, 4] * e4 - M[2, 3] * e3) / M[2, 2]
    h1 = -(M[1, 5] + M[1, 4] * h4 + M[1, 3] * h3 + M[1, 2] * h2) / M[1, 1]
    e1 = (M[1, 6] - M[1, 4] * e4 - M[1, 3] * e3 - M[1, 2] * e2) / M[1, 1]
    h0 = -(M[0, 5] + M[0, 4] * h4 + M[0, 3] * h3 + M[0, 2] * h2 + M[0, 1] * h1) / M[0, 0]
    e0 = (M[0, 6] - M[0, 4] * e4 - M[0, 3] * e3 - M[0, 2] * e2 - M[0, 1] * e1) / M[0, 0]
    hs = (h0, h1, h2, h3, h4, 1.0)
    es = (e0, e1, e2, e3, e4, 0.0)
    if not want_margin:
        for i in range(6):
            hi = hs[i]
            ei = es[i]
            ahi = abs(hi)
            for j in range(i + 1, 6):
                hj = hs[j]
                if abs(hj * ei - hi * es[j]) > r * (ahi + abs(hj)):
                    return _INFEASIBLE
        return _FEASIBLE
    worst = 0.0
    for i in range(6):
        hi = hs[i]
        ei = es[i]
        ahi = abs(hi)
        for j in range(i + 1, 6):
            hj = hs[j]
            v = abs(hj * ei - hi * es[j]) / (ahi + abs(hj))
            worst = v if v > worst else worst  # NaN (0/0, both h zero) is skipped
    return r - worst


@njit(cache=True)
def pose_margin_work(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, p, R, f, tau, wf, wm,
                     want_margin, M, perm):
    """:func:`pose_margin` with caller-owned scratch ``M, perm = make_work(n)`` (no allocation).

    Stable interface; the fastest way to call the kernel from njit loops.
    """
    n = attach.shape[0]
    if n == 6:
        v = _fast6(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, p, R, f, tau, wf, wm, want_margin, M)
        if not math.isnan(v):
            return v
    # -- non-finite input is infeasible (a sum of finite values stays finite here)
    s = 0.0
    for a in range(3):
        s += p[a] + f[a] + tau[a]
        for b in range(3):
            s += R[a, b]
    if not math.isfinite(s):
        return -math.inf

    # -- tool pose: R_T = R_tip R_bᵀ, o from the tip position
    if curved:
        r00 = R[0, 0] * Rb[0, 0] + R[0, 1] * Rb[0, 1] + R[0, 2] * Rb[0, 2]
        r10 = R[1, 0] * Rb[0, 0] + R[1, 1] * Rb[0, 1] + R[1, 2] * Rb[0, 2]
        r20 = R[2, 0] * Rb[0, 0] + R[2, 1] * Rb[0, 1] + R[2, 2] * Rb[0, 2]
        r01 = R[0, 0] * Rb[1, 0] + R[0, 1] * Rb[1, 1] + R[0, 2] * Rb[1, 2]
        r11 = R[1, 0] * Rb[1, 0] + R[1, 1] * Rb[1, 1] + R[1, 2] * Rb[1, 2]
        r21 = R[2, 0] * Rb[1, 0] + R[2, 1] * Rb[1, 1] + R[2, 2] * Rb[1, 2]
        r02 = R[0, 0] * Rb[2, 0] + R[0, 1] * Rb[2, 1] + R[0, 2] * Rb[2, 2]
        r12 = R[1, 0] * Rb[2, 0] + R[1, 1] * Rb[2, 1] + R[1, 2] * Rb[2, 2]
        r22 = R[2, 0] * Rb[2, 0] + R[2, 1] * Rb[2, 1] + R[2, 2] * Rb[2, 2]
        rest = tool_length - bend_at
        ox = p[0] - bend_at * r00 - rest * R[0, 0]
        oy = p[1] - bend_at * r10 - rest * R[1, 0]
        oz = p[2] - bend_at * r20 - rest * R[2, 0]
    else:
        r00, r10, r20 = R[0, 0], R[1, 0], R[2, 0]
        r01, r11, r21 = R[0, 1], R[1, 1], R[2, 1]
        r02, r12, r22 = R[0, 2], R[1, 2], R[2, 2]
        ox = p[0] - tool_length * r00
        oy = p[1] - tool_length * r10
        oz = p[2] - tool_length * r20
    inv_len = 1.0 / tool_length
    rs2 = feed[0, 1] * feed[0, 1] + feed[0, 2] * feed[0, 2]  # scaffold radius², from b_0

    # -- columns of A (moment rows scaled by 1/tool_length)
    for i in range(n):
        pi = attach[i]
        ax = ox + pi * r00
        ay = oy + pi * r10
        az = oz + pi * r20
        if ay * ay + az * az >= rs2:  # attachment on or outside the scaffold wall
            return -math.inf
        vx = feed[i, 0] - ax
        vy = feed[i, 1] - ay
        vz = feed[i, 2] - az
        ln = math.sqrt(vx * vx + vy * vy + vz * vz)
        if not ln > MIN_TENDON_LENGTH:
            return -math.inf
        il = 1.0 / ln
        ux = vx * il
        uy = vy * il
        uz = vz * il
        q = pi * inv_len
        M[0, i] = ux
        M[1, i] = uy
        M[2, i] = uz
        # e1·(d × u) = −e2·u,  e2·(d × u) = e1·u
        M[3, i] = -q * (r02 * ux + r12 * uy + r22 * uz)
        M[4, i] = q * (r01 * ux + r11 * uy + r21 * uz)
        perm[i] = i
    # -- right-hand side −w: w = [F ; e1·M/L ; e2·M/L] about o
    Fx = f[0] + wf[0]
    Fy = f[1] + wf[1]
    Fz = f[2] + wf[2]
    lx = p[0] - ox
    ly = p[1] - oy
    lz = p[2] - oz
    Mx = ly * f[2] - lz * f[1] + tau[0] + (r10 * wm[2] - r20 * wm[1])
    My = lz * f[0] - lx * f[2] + tau[1] + (r20 * wm[0] - r00 * wm[2])
    Mz = lx * f[1] - ly * f[0] + tau[2] + (r00 * wm[1] - r10 * wm[0])
    M[0, n] = -Fx
    M[1, n] = -Fy
    M[2, n] = -Fz
    M[3, n] = -(r01 * Mx + r11 * My + r21 * Mz) * inv_len
    M[4, n] = -(r02 * Mx + r12 * My + r22 * Mz) * inv_len

    # keep A (rows 5..9) and its squared column norms (row 10) for the rank decision
    for j in range(n):
        c = 0.0
        for i in range(5):
            v = M[i, j]
            M[5 + i, j] = v
            c += v * v
        M[10, j] = c

    # -- Gaussian elimination with complete pivoting (columns permuted via perm)
    det = 1.0
    for k in range(5):
        best = -1.0
        bi = k
        bj = k
        for i in range(k, 5):
            for j in range(k, n):
                v = abs(M[i, perm[j]])
                if v > best:
                    best = v
                    bi = i
                    bj = j
        if not best > 0.0:
            return -math.inf  # rank(A) < 5 exactly
        det *= best
        if bi != k:
            for j in range(n + 1):
                tmp = M[k, j]
                M[k, j] = M[bi, j]
                M[bi, j] = tmp
        if bj != k:
            tmpi = perm[k]
            perm[k] = perm[bj]
            perm[bj] = tmpi
        pc = perm[k]
        ipiv = 1.0 / M[k, pc]
        for i in range(k + 1, 5):
            fac = M[i, pc] * ipiv
            if fac != 0.0:
                for j in range(k + 1, n):
                    cj = perm[j]
                    M[i, cj] -= fac * M[k, cj]
                M[i, n] -= fac * M[k, n]
            M[i, pc] = 0.0
    if not _full_rank(M, perm, n, det):
        return -math.inf

    r = 0.5 * (tmax - tmin)
    tmid = 0.5 * (tmax + tmin)
    if n == 6:
        return _single_redundancy(M, perm, r, tmid, want_margin)
    return _dual_enumeration(M, n, r, tmid, want_margin)


@njit(cache=True, inline="always")
def _single_redundancy(M, perm, r, tmid, want_margin):
    # back-substitution: null vector h (free variable = 1) and t_p (free variable = 0)
    fc = perm[5]
    h5 = 1.0
    c0 = M[0, fc]
    c1 = M[1, fc]
    c2 = M[2, fc]
    c3 = M[3, fc]
    c4 = M[4, fc]
    p0, p1, p2, p3, p4 = perm[0], perm[1], perm[2], perm[3], perm[4]
    h4 = -c4 / M[4, p4]
    t4 = M[4, 6] / M[4, p4]
    h3 = -(c3 + M[3, p4] * h4) / M[3, p3]
    t3 = (M[3, 6] - M[3, p4] * t4) / M[3, p3]
    h2 = -(c2 + M[2, p4] * h4 + M[2, p3] * h3) / M[2, p2]
    t2 = (M[2, 6] - M[2, p4] * t4 - M[2, p3] * t3) / M[2, p2]
    h1 = -(c1 + M[1, p4] * h4 + M[1, p3] * h3 + M[1, p2] * h2) / M[1, p1]
    t1 = (M[1, 6] - M[1, p4] * t4 - M[1, p3] * t3 - M[1, p2] * t2) / M[1, p1]
    h0 = -(c0 + M[0, p4] * h4 + M[0, p3] * h3 + M[0, p2] * h2 + M[0, p1] * h1) / M[0, p0]
    t0 = (M[0, 6] - M[0, p4] * t4 - M[0, p3] * t3 - M[0, p2] * t2 - M[0, p1] * t1) / M[0, p0]
    # c = t_mid − t_p in pivot order (the order does not matter: all pairs are used)
    hs = (h0, h1, h2, h3, h4, h5)
    cs = (tmid - t0, tmid - t1, tmid - t2, tmid - t3, tmid - t4, tmid)
    if not want_margin:
        for i in range(6):
            hi = hs[i]
            ci = cs[i]
            ahi = abs(hi)
            for j in range(i + 1, 6):
                hj = hs[j]
                if abs(hj * ci - hi * cs[j]) > r * (ahi + abs(hj)):
                    return _INFEASIBLE
        return _FEASIBLE
    worst = 0.0
    for i in range(6):
        hi = hs[i]
        ci = cs[i]
        ahi = abs(hi)
        for j in range(i + 1, 6):
            hj = hs[j]
            den = ahi + abs(hj)
            if den > 0.0:
                v = abs(hj * ci - hi * cs[j]) / den
                if v > worst:
                    worst = v
    return r - worst


@njit(cache=True)
def _dual_enumeration(M, n, r, tmid, want_margin):
    # β = −w − A t_mid on the eliminated system (upper trapezoidal U, rhs in column n)
    b0 = M[0, n]
    b1 = M[1, n]
    b2 = M[2, n]
    b3 = M[3, n]
    b4 = M[4, n]
    for j in range(n):
        b0 -= M[0, j] * tmid
        b1 -= M[1, j] * tmid
        b2 -= M[2, j] * tmid
        b3 -= M[3, j] * tmid
        b4 -= M[4, j] * tmid
    best = 0.0
    for q0 in range(n):
        for q1 in range(q0 + 1, n):
            for q2 in range(q1 + 1, n):
                for q3 in range(q2 + 1, n):
                    # z ⊥ columns q0..q3: z_r = (−1)^r det(X without row r), X = A[:, Q] (5×4),
                    # by Laplace expansion over the 2×2 minors of columns (q0,q1) and (q2,q3).
                    # m[a][b] = minor of rows a<b for columns (q0,q1); n[a][b] for (q2,q3).
                    a00, a01, a02, a03 = M[0, q0], M[0, q1], M[0, q2], M[0, q3]
                    a10, a11, a12, a13 = M[1, q0], M[1, q1], M[1, q2], M[1, q3]
                    a20, a21, a22, a23 = M[2, q0], M[2, q1], M[2, q2], M[2, q3]
                    a30, a31, a32, a33 = M[3, q0], M[3, q1], M[3, q2], M[3, q3]
                    a40, a41, a42, a43 = M[4, q0], M[4, q1], M[4, q2], M[4, q3]
                    m01 = _d2(a00, a01, a10, a11)
                    m02 = _d2(a00, a01, a20, a21)
                    m03 = _d2(a00, a01, a30, a31)
                    m04 = _d2(a00, a01, a40, a41)
                    m12 = _d2(a10, a11, a20, a21)
                    m13 = _d2(a10, a11, a30, a31)
                    m14 = _d2(a10, a11, a40, a41)
                    m23 = _d2(a20, a21, a30, a31)
                    m24 = _d2(a20, a21, a40, a41)
                    m34 = _d2(a30, a31, a40, a41)
                    k01 = _d2(a02, a03, a12, a13)
                    k02 = _d2(a02, a03, a22, a23)
                    k03 = _d2(a02, a03, a32, a33)
                    k04 = _d2(a02, a03, a42, a43)
                    k12 = _d2(a12, a13, a22, a23)
                    k13 = _d2(a12, a13, a32, a33)
                    k14 = _d2(a12, a13, a42, a43)
                    k23 = _d2(a22, a23, a32, a33)
                    k24 = _d2(a22, a23, a42, a43)
                    k34 = _d2(a32, a33, a42, a43)
                    # det of rows (a<b<c<d) = m_ab k_cd − m_ac k_bd + m_ad k_bc + m_bc k_ad − m_bd k_ac + m_cd k_ab
                    d1234 = m12 * k34 - m13 * k24 + m14 * k23 + m23 * k14 - m24 * k13 + m34 * k12
                    d0234 = m02 * k34 - m03 * k24 + m04 * k23 + m23 * k04 - m24 * k03 + m34 * k02
                    d0134 = m01 * k34 - m03 * k14 + m04 * k13 + m13 * k04 - m14 * k03 + m34 * k01
                    d0124 = m01 * k24 - m02 * k14 + m04 * k12 + m12 * k04 - m14 * k02 + m24 * k01
                    d0123 = m01 * k23 - m02 * k13 + m03 * k12 + m12 * k03 - m13 * k02 + m23 * k01
                    z0 = d1234
                    z1 = -d0234
                    z2 = d0134
                    z3 = -d0124
                    z4 = d0123
                    num = abs(b0 * z0 + b1 * z1 + b2 * z2 + b3 * z3 + b4 * z4)
                    den = 0.0
                    for j in range(n):
                        if j != q0 and j != q1 and j != q2 and j != q3:
                            den += abs(M[0, j] * z0 + M[1, j] * z1 + M[2, j] * z2 + M[3, j] * z3 + M[4, j] * z4)
                    if not den > 0.0:
                        continue  # rank(A_Q) < 4 (z = 0), or Aᵀz = 0 (cannot happen at rank 5)
                    if want_margin:
                        v = num / den
                        if v > best:
                            best = v
                    elif num > r * den:
                        return _INFEASIBLE
    if want_margin:
        return r - best
    return _FEASIBLE


@njit(cache=True)
def pose_margin(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, p, R, f, tau, wf, wm, want_margin):
    """Tension margin (N) of one tip pose, or a feasibility flag; njit, stable interface.

    Parameters
    ----------
    feed : (n, 3) float64
        Feeding points b_i in S, m (``design_arrays(design)[0]``).
    attach : (n,) float64
        Attachment distances p_i, m.
    tool_length, bend_at : float
        m; ``bend_at`` is ignored for a straight tool.
    Rb : (3, 3) float64
        Bend rotation (identity for a straight tool).
    curved : bool
    tmin, tmax : float
        Tension limits, N.
    p : (3,), R : (3, 3)
        Tip position (m) and rotation in S.
    f, tau : (3,)
        External tip force (N) and torque (N·m) in S.
    wf, wm : (3,)
        Point loads on the axis, from :func:`cyclopt.statics.weight_terms`:
        force sum, and ``Σ at_k force_k`` (their moment about o is ``d × wm``).
    want_margin : bool

    Returns
    -------
    float
        With ``want_margin``: the margin in N (negative when infeasible). Otherwise
        0.0 when feasible and −1.0 when not (the kernel may exit early). −inf for a
        singular or degenerate pose or non-finite input, in both modes.

    Allocates a small scratch per call; :func:`pose_margin_work` does not.
    """
    M, perm = make_work(attach.shape[0])
    return pose_margin_work(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, p, R, f, tau, wf, wm,
                            want_margin, M, perm)


_B = 32  # poses per block of the n = 6 SIMD path; a compile-time constant so LLVM can vectorise


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _block6(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, P, Rs, F, T, wf, wm, want_margin,
            k0, N, Q, X, m01, m34, m3, D, acc, out):
    """n = 6 SIMD path for poses ``k0 .. k0+_B-1`` (the tail repeats pose N−1).

    Cofactors instead of elimination: ``|h_k| = |det A_{−k}|`` and the pair
    quantities ``|h_j e_i − h_i e_j| = |det [A_{−i,−j} | β]|`` are the 21 maximal
    minors of the 5×7 matrix ``[A | β]``, ``β = −w − A t_mid``. Each stage is a
    table loop around a branch-free loop over the block's poses on flat scratch
    arrays (constant offsets), which LLVM vectorises. Writes NaN where the pose
    needs the pivoting path (not certifiably well conditioned), −inf where it is
    degenerate.
    """
    inv_len = 1.0 / tool_length
    rs2 = feed[0, 1] * feed[0, 1] + feed[0, 2] * feed[0, 2]
    r = 0.5 * (tmax - tmin)
    tmid = 0.5 * (tmax + tmin)
    rest = tool_length - bend_at
    last = N - 1
    # stage 1a: tool frame; Q rows 0..8 = R_T (column-major), 9..11 = o, 12 = finiteness (0 or NaN)
    for b in range(_B):
        k = min(k0 + b, last)
        s = 0.0
        for a in range(3):
            s += P[k, a] + F[k, a] + T[k, a] + Rs[k, a, 0] + Rs[k, a, 1] + Rs[k, a, 2]
        Q[12 * _B + b] = s - s
        if curved:
            for a in range(3):
                d_a = Rs[k, a, 0] * Rb[0, 0] + Rs[k, a, 1] * Rb[0, 1] + Rs[k, a, 2] * Rb[0, 2]
                Q[a * _B + b] = d_a
                Q[(3 + a) * _B + b] = Rs[k, a, 0] * Rb[1, 0] + Rs[k, a, 1] * Rb[1, 1] + Rs[k, a, 2] * Rb[1, 2]
                Q[(6 + a) * _B + b] = Rs[k, a, 0] * Rb[2, 0] + Rs[k, a, 1] * Rb[2, 1] + Rs[k, a, 2] * Rb[2, 2]
                Q[(9 + a) * _B + b] = P[k, a] - bend_at * d_a - rest * Rs[k, a, 0]
        else:
            for a in range(3):
                Q[a * _B + b] = Rs[k, a, 0]
                Q[(3 + a) * _B + b] = Rs[k, a, 1]
                Q[(6 + a) * _B + b] = Rs[k, a, 2]
                Q[(9 + a) * _B + b] = P[k, a] - tool_length * Rs[k, a, 0]
    # stage 1b: columns of A (X[(row*7 + col)*_B + b]); bad tendons flagged in acc row 0
    for b in range(_B):
        acc[b] = 0.0
    for i in range(6):
        pi = attach[i]
        q = pi * inv_len
        bx = feed[i, 0]
        by = feed[i, 1]
        bz = feed[i, 2]
        for b in range(_B):
            ay = Q[10 * _B + b] + pi * Q[1 * _B + b]
            az = Q[11 * _B + b] + pi * Q[2 * _B + b]
            vx = bx - (Q[9 * _B + b] + pi * Q[b])
            vy = by - ay
            vz = bz - az
            ln = math.sqrt(vx * vx + vy * vy + vz * vz)
            bad = (ay * ay + az * az >= rs2) | (ln <= MIN_TENDON_LENGTH)
            acc[b] += 1.0 if bad else 0.0
            il = 1.0 / ln
            ux = vx * il
            uy = vy * il
            uz = vz * il
            X[(0 * 7 + i) * _B + b] = ux
            X[(1 * 7 + i) * _B + b] = uy
            X[(2 * 7 + i) * _B + b] = uz
            X[(3 * 7 + i) * _B + b] = -q * (Q[6 * _B + b] * ux + Q[7 * _B + b] * uy + Q[8 * _B + b] * uz)
            X[(4 * 7 + i) * _B + b] = q * (Q[3 * _B + b] * ux + Q[4 * _B + b] * uy + Q[5 * _B + b] * uz)
    # stage 1c: β = −w − A t_mid into column 6 (t = t_mid + e with A e = β)
    for b in range(_B):
        k = min(k0 + b, last)
        fx = F[k, 0]
        fy = F[k, 1]
        fz = F[k, 2]
        d0 = Q[b]
        d1 = Q[_B + b]
        d2 = Q[2 * _B + b]
        lx = P[k, 0] - Q[9 * _B + b]
        ly = P[k, 1] - Q[10 * _B + b]
        lz = P[k, 2] - Q[11 * _B + b]
        Mx = ly * fz - lz * fy + T[k, 0] + (d1 * wm[2] - d2 * wm[1])
        My = lz * fx - lx * fz + T[k, 1] + (d2 * wm[0] - d0 * wm[2])
        Mz = lx * fy - ly * fx + T[k, 2] + (d0 * wm[1] - d1 * wm[0])
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        s4 = 0.0
        for i in range(6):
            s0 += X[(0 * 7 + i) * _B + b]
            s1 += X[(1 * 7 + i) * _B + b]
            s2 += X[(2 * 7 + i) * _B + b]
            s3 += X[(3 * 7 + i) * _B + b]
            s4 += X[(4 * 7 + i) * _B + b]
        X[(0 * 7 + 6) * _B + b] = -(fx + wf[0]) - tmid * s0
        X[(1 * 7 + 6) * _B + b] = -(fy + wf[1]) - tmid * s1
        X[(2 * 7 + 6) * _B + b] = -(fz + wf[2]) - tmid * s2
        X[(3 * 7 + 6) * _B + b] = -(Q[3 * _B + b] * Mx + Q[4 * _B + b] * My + Q[5 * _B + b] * Mz) * inv_len - tmid * s3
        X[(4 * 7 + 6) * _B + b] = -(Q[6 * _B + b] * Mx + Q[7 * _B + b] * My + Q[8 * _B + b] * Mz) * inv_len - tmid * s4
    # stage 2: 2×2 minors of rows (0,1) and (3,4) for the 21 column pairs, 3×3 of rows (2,3,4) for the 35 triples
    for pp in range(21):
        ca = (_PA[pp] & 7) * _B  # the masks prove indices ≥ 0: no wraparound, contiguous SIMD loads
        cb = (_PB[pp] & 7) * _B
        for b in range(_B):
            m01[pp * _B + b] = X[ca + b] * X[7 * _B + cb + b] - X[cb + b] * X[7 * _B + ca + b]
            m34[pp * _B + b] = X[21 * _B + ca + b] * X[28 * _B + cb + b] - X[21 * _B + cb + b] * X[28 * _B + ca + b]
    for t in range(35):
        ca = (14 + (_TA[t] & 7)) * _B
        cb = (14 + (_TB[t] & 7)) * _B
        cc = (14 + (_TC[t] & 7)) * _B
        pa = (_T_PAIR[t, 0] & 31) * _B
        pb = (_T_PAIR[t, 1] & 31) * _B
        pc = (_T_PAIR[t, 2] & 31) * _B
        for b in range(_B):
            m3[t * _B + b] = X[ca + b] * m34[pa + b] - X[cb + b] * m34[pb + b] + X[cc + b] * m34[pc + b]
    # stage 3: the 21 maximal minors by Laplace expansion along rows (0, 1); absolute values suffice
    for s in range(21):
        o = s * _B
        for b in range(_B):
            v = 0.0
            for qq in range(10):
                v += _S_SIGN[s, qq] * (m01[(_S_PAIR[s, qq] & 31) * _B + b] * m3[(_S_TRIP[s, qq] & 63) * _B + b])
            D[o + b] = abs(v)
    # stage 4: ‖h‖² (acc row 1), ‖A‖_F² (row 2), pair test or margin (row 3)
    for b in range(_B):
        acc[_B + b] = 0.0
        acc[2 * _B + b] = 0.0
        acc[3 * _B + b] = 0.0 if want_margin else -math.inf
    for kk in range(6):
        hs = (_H_SUB[kk] & 31) * _B
        for b in range(_B):
            acc[_B + b] += D[hs + b] * D[hs + b]
    for rr in range(5):
        for i in range(6):
            o = (rr * 7 + i) * _B
            for b in range(_B):
                acc[2 * _B + b] += X[o + b] * X[o + b]
    for qq in range(15):
        gi = (_H_SUB[_G_I[qq]] & 31) * _B
        gj = (_H_SUB[_G_J[qq]] & 31) * _B
        gs = (_G_SUB[qq] & 31) * _B
        if want_margin:
            for b in range(_B):
                v = D[gs + b] / (D[gi + b] + D[gj + b])
                w = acc[3 * _B + b]
                acc[3 * _B + b] = v if v > w else w  # 0/0 (both h zero) is NaN: skipped
        else:
            for b in range(_B):
                v = D[gs + b] - r * (D[gi + b] + D[gj + b])
                w = acc[3 * _B + b]
                acc[3 * _B + b] = v if v > w else w
    fast2 = FAST_RTOL * FAST_RTOL
    nb = min(_B, N - k0)
    for b in range(nb):
        na2 = acc[2 * _B + b]
        na4 = na2 * na2
        certain = acc[_B + b] > fast2 * na4 * na4 * na2
        if want_margin:
            val = r - acc[3 * _B + b]
        else:
            val = _FEASIBLE if acc[3 * _B + b] <= 0.0 else _INFEASIBLE
        ok = (acc[b] == 0.0) & (Q[12 * _B + b] == 0.0)
        out[k0 + b] = (val if certain else math.nan) if ok else -math.inf


@njit(cache=True)
def _block_work():
    return (np.empty(18 * _B), np.empty(35 * _B), np.empty(21 * _B), np.empty(21 * _B), np.empty(35 * _B),
            np.empty(21 * _B), np.empty(4 * _B))


@njit(cache=True)
def margins_serial(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, P, Rs, F, T, wf, wm, want_margin,
                   out):
    """:func:`pose_margin` for a batch ``P (N,3), Rs (N,3,3), F (N,3), T (N,3)`` into ``out (N,)``,
    serially, for njit callers that parallelise themselves. Stable interface."""
    N = P.shape[0]
    M, perm = make_work(attach.shape[0])
    if attach.shape[0] != 6:
        for k in range(N):
            out[k] = pose_margin_work(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax,
                                      P[k], Rs[k], F[k], T[k], wf, wm, want_margin, M, perm)
        return
    Q, X, m01, m34, m3, D, acc = _block_work()
    for k0 in range(0, N, _B):
        _block6(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, P, Rs, F, T, wf, wm, want_margin,
                k0, N, Q, X, m01, m34, m3, D, acc, out)
        for k in range(k0, min(N, k0 + _B)):
            if math.isnan(out[k]):  # not certifiably well conditioned: pivoting path, exact rank test
                out[k] = pose_margin_work(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax,
                                          P[k], Rs[k], F[k], T[k], wf, wm, want_margin, M, perm)


@njit(cache=True, parallel=True)
def _batch(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, P, Rs, F, T, wf, wm, want_margin, out):
    N = P.shape[0]
    n_chunks = (N + _CHUNK - 1) // _CHUNK
    for c in prange(n_chunks):
        lo = c * _CHUNK
        hi = min(N, lo + _CHUNK)
        margins_serial(feed, attach, tool_length, bend_at, Rb, curved, tmin, tmax, P[lo:hi], Rs[lo:hi], F[lo:hi],
                       T[lo:hi], wf, wm, want_margin, out[lo:hi])


def evaluate(design, positions, rotations, forces, torques, w_force, w_moment, *, want_margin: bool = False,
             threads: int | None = None):
    """Feasibility ``(N,)`` bool, or the tension margin ``(N,)`` float (N) with ``want_margin``.

    Parameters
    ----------
    design : Design
    positions : (N, 3)
        Tip positions in S, m.
    rotations : (N, 3, 3)
        Tip rotations in S.
    forces, torques : (N, 3)
        Tip loads in S, N and N·m.
    w_force, w_moment : (3,)
        From :func:`cyclopt.statics.weight_terms`.
    want_margin : bool
    threads : int, optional
        numba threads for this call (default: numba's current setting); 1 runs the
        serial loop :func:`margins_serial` directly.
    """
    P = np.ascontiguousarray(positions, dtype=np.float64)
    Rs = np.ascontiguousarray(rotations, dtype=np.float64)
    F = np.ascontiguousarray(forces, dtype=np.float64)
    T = np.ascontiguousarray(torques, dtype=np.float64)
    wf = np.ascontiguousarray(w_force, dtype=np.float64).reshape(3)
    wm = np.ascontiguousarray(w_moment, dtype=np.float64).reshape(3)
    N = P.shape[0]
    if P.shape != (N, 3) or Rs.shape != (N, 3, 3) or F.shape != (N, 3) or T.shape != (N, 3):
        raise ValueError(
            f"numba kernel: shapes positions {P.shape}, rotations {Rs.shape}, forces {F.shape}, torques {T.shape} "
            f"must be (N,3), (N,3,3), (N,3), (N,3)"
        )
    out = np.empty(N)
    args = design_arrays(design)
    if threads == 1:
        # One thread: the serial loop itself (the same per-pose numbers; _batch runs it on chunks).
        # With writable arrays it is the specialisation the objective's fast path compiles, so a
        # process that evaluates serially (a run's case worker) never compiles the parallel wrapper.
        P, Rs, F, T, wf, wm = (a if a.flags.writeable else a.copy() for a in (P, Rs, F, T, wf, wm))
        margins_serial(*args, P, Rs, F, T, wf, wm, bool(want_margin), out)  # type: ignore[call-arg]  # numba's dynamic API
    else:
        with numba_threads(threads):
            _batch(*args, P, Rs, F, T, wf, wm, bool(want_margin), out)  # type: ignore[call-arg]  # numba's dynamic API
    return out if want_margin else out >= 0.0


@contextlib.contextmanager
def numba_threads(threads: int | None):
    """Run the enclosed numba parallel loops on ``threads`` threads (None: leave as is).

    Raises ``ValueError`` outside ``1..NUMBA_NUM_THREADS``; the previous count is restored.
    """
    if threads is None:
        yield
        return
    threads = int(threads)
    if not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:  # type: ignore[attr-defined]  # numba's dynamic API
        raise ValueError(f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")  # type: ignore[attr-defined]  # numba's dynamic API
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        yield
    finally:
        numba.set_num_threads(previous)
