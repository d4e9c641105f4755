"""Tension distribution: the readable reference solvers.

All functions take equilibrium systems ``A (N, 5, n)``, ``w (N, 5)`` (from
:func:`cyclopt.statics.equilibrium_system`) and tension limits, and decide
``A t = −w`` with ``t_min ≤ t ≤ t_max``:

- :func:`single_redundancy` — the seed's analytic solution for n = 6: the null
  vector h of A and a particular solution t_p, so ``t = t_p + λ h``.
- :func:`feasible_single_redundancy`, :func:`margin_single_redundancy` — exact
  feasibility and tension margin from the λ intervals (n = 6).
- :func:`margin_dual_enumeration` — exact margin for any n by enumerating the
  vertices of the dual LP (C(n, 4) of them: 15, 35, 70 for n = 6, 7, 8).
- :func:`margin_lp` — the margin by one HiGHS linear program per pose (any n).
- :func:`distribute` — tensions for an objective ("l1", "max", "l2", "minnorm").

The numba kernels in :mod:`cyclopt.kernels` compute the same from poses
directly; tests check they agree with these.

Row scaling: the two moment rows are divided by a length (the tool length)
before any rank decision, so that A's entries are all O(1). Scaling rows of
``A t = −w`` changes neither feasibility nor tensions.

Examples
--------
>>> import numpy as np
>>> from cyclopt.design import standard_design
>>> from cyclopt.kinematics import home_pose
>>> from cyclopt.statics import equilibrium_system
>>> d = standard_design()
>>> p, R = home_pose(d)
>>> A, w = equilibrium_system(d, p[None], R[None], np.zeros(3))
>>> bool(feasible_single_redundancy(A, w, 1.0, 60.0)[0])
True
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "RANK_RTOL",
    "OBJECTIVES",
    "scale_system",
    "single_redundancy",
    "feasible_single_redundancy",
    "margin_single_redundancy",
    "margin_dual_enumeration",
    "margin_lp",
    "feasible_lp",
    "distribute",
]

#: A is rank-deficient when σ_5 / σ_1 falls below this (after row scaling).
RANK_RTOL = 1e-9
#: |h_i| below this (h of unit norm) counts as zero: the tendon's tension is fixed.
NULL_ATOL = 1e-12
OBJECTIVES = ("l1", "max", "l2", "minnorm")


def scale_system(A, w, length: float):
    """Divide the two moment rows of ``A`` and ``w`` by ``length`` (m): O(1) entries."""
    A = np.array(A, dtype=float, copy=True)
    w = np.array(w, dtype=float, copy=True)
    A[..., 3:, :] /= length
    w[..., 3:] /= length
    return A, w


def _finite_rows(A, w):
    return np.all(np.isfinite(A), axis=(-2, -1)) & np.all(np.isfinite(w), axis=-1)


def single_redundancy(A, w):
    """Null vector and particular solution of ``A t = −w`` for n = 6.

    Parameters
    ----------
    A : (N, 5, 6)
    w : (N, 5)

    Returns
    -------
    t_p : (N, 6)
        The minimum-norm solution ``−A⁺ w``.
    h : (N, 6)
        Unit null vector of A (sign arbitrary).
    ok : (N,)
        False where A is rank-deficient or the input is not finite.
    """
    A = np.asarray(A, dtype=float)
    w = np.asarray(w, dtype=float)
    if A.shape[-2:] != (5, 6):
        raise ValueError(f"single_redundancy needs A of shape (N, 5, 6), got {A.shape}")
    ok = _finite_rows(A, w)
    A_safe = np.where(ok[:, None, None], A, np.eye(5, 6))
    w_safe = np.where(ok[:, None], w, 0.0)
    U, s, Vt = np.linalg.svd(A_safe, full_matrices=True)
    ok &= s[:, 4] > RANK_RTOL * s[:, 0]
    h = Vt[:, 5, :]
    s_inv = np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), 0.0)
    t_p = -np.einsum("nji,nj,nkj,nk->ni", Vt[:, :5, :], s_inv, U, w_safe)
    return t_p, h, ok


def _lambda_intervals(t_p, h, t_min, t_max):
    """Per tendon, the λ interval on which ``t_min ≤ t_p + λ h ≤ t_max``."""
    flat = np.abs(h) <= NULL_ATOL
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (t_min - t_p) / h
        b = (t_max - t_p) / h
    lo = np.where(h > 0, a, b)
    hi = np.where(h > 0, b, a)
    fixed_ok = (t_p >= t_min) & (t_p <= t_max)
    lo = np.where(flat, np.where(fixed_ok, -np.inf, np.inf), lo)
    hi = np.where(flat, np.where(fixed_ok, np.inf, -np.inf), hi)
    return lo, hi


def feasible_single_redundancy(A, w, t_min: float, t_max: float) -> np.ndarray:
    """Exact feasibility for n = 6: the tendons' λ intervals meet. ``→ (N,)`` bool."""
    t_p, h, ok = single_redundancy(A, w)
    lo, hi = _lambda_intervals(t_p, h, t_min, t_max)
    return ok & (lo.max(axis=1) <= hi.min(axis=1))


def margin_single_redundancy(A, w, t_min: float, t_max: float) -> np.ndarray:
    """Exact tension margin for n = 6, N. ``→ (N,)``; −inf where A is singular.

    Every tendon gives a rising line ``α_i + β_i λ`` and a falling line
    ``γ_i − δ_i λ`` (its distances to t_min and t_max); the margin is the
    maximum over λ of their lower envelope, which equals the minimum over all
    (rising, falling) pairs of the value where the two lines cross,
    ``(α_r δ_f + β_r γ_f) / (β_r + δ_f)``, and over the flat lines' constants.
    """
    t_p, h, ok = single_redundancy(A, w)
    flat = np.abs(h) <= NULL_ATOL
    pos = h > 0
    alpha = np.where(pos, t_p - t_min, t_max - t_p)  # rising lines
    gamma = np.where(pos, t_max - t_p, t_p - t_min)  # falling lines
    beta = np.abs(h)
    big = np.inf
    a = np.where(flat, big, alpha)[:, :, None]
    g = np.where(flat, big, gamma)[:, None, :]
    b = np.where(flat, 1.0, beta)[:, :, None]
    dl = np.where(flat, 1.0, beta)[:, None, :]
    with np.errstate(invalid="ignore"):
        pair = (a * dl + b * g) / (b + dl)
    pair = np.where(np.isnan(pair), big, pair)
    const = np.where(flat, np.minimum(t_p - t_min, t_max - t_p), big)
    margin = np.minimum(pair.min(axis=(1, 2)), const.min(axis=1))
    return np.where(ok, margin, -np.inf)


def rank_ok(A) -> np.ndarray:
    """``(N,)`` bool: A ``(N, 5, n)`` is finite and σ5/σ1 > RANK_RTOL."""
    A = np.asarray(A, dtype=float)
    ok = np.all(np.isfinite(A), axis=(-2, -1))
    s = np.linalg.svd(np.where(ok[:, None, None], A, np.eye(*A.shape[-2:])), compute_uv=False)
    return ok & (s[:, 4] > RANK_RTOL * s[:, 0])


def margin_dual_enumeration(A, w, t_min: float, t_max: float) -> np.ndarray:
    """Exact tension margin for any n ≥ 5 by LP duality, N. ``→ (N,)``; −inf where singular.

    With ``t = t_mid + e`` and ``r = (t_max − t_min)/2`` the margin is
    ``r − min {‖e‖_∞ : A e = β}``, ``β = −w − A t_mid``. Its dual is
    ``max {β·z : ‖Aᵀz‖₁ ≤ 1}``, a polytope whose vertices lie on the rays
    z ⊥ four columns of A. So::

        margin = r − max over 4-column subsets Q of |β·z_Q| / Σ_i |a_i·z_Q|

    Any z gives a valid bound (weak duality), so an ill-conditioned subset can
    only be too pessimistic, never too optimistic; the maximum is exact.
    """
    from itertools import combinations

    A = np.asarray(A, dtype=float)
    w = np.asarray(w, dtype=float)
    N, _, n = A.shape
    ok = rank_ok(A) & np.all(np.isfinite(w), axis=-1)
    A_safe = np.where(ok[:, None, None], A, np.eye(5, n))
    r = 0.5 * (t_max - t_min)
    beta = np.where(ok[:, None], -w, 0.0) - 0.5 * (t_max + t_min) * A_safe.sum(axis=2)
    best = np.zeros(N)
    for Q in combinations(range(n), 4):
        U = np.linalg.svd(A_safe[:, :, list(Q)], full_matrices=True)[0]
        z = U[:, :, 4]  # unit vector orthogonal to the four columns
        num = np.abs(np.einsum("nk,nk->n", beta, z))
        den = np.abs(np.einsum("nki,nk->ni", A_safe, z)).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            best = np.maximum(best, np.where(den > 0, num / den, 0.0))
    return np.where(ok, r - best, -np.inf)


def _linprog(c, A_eq, b_eq, A_ub=None, b_ub=None, bounds=None):
    from scipy.optimize import linprog

    return linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")


def margin_lp(A, w, t_min: float, t_max: float) -> np.ndarray:
    """Tension margin by one HiGHS LP per pose (any n): ``max s`` subject to
    ``A t = −w``, ``t_min + s ≤ t ≤ t_max − s``. ``→ (N,)``, −inf if singular
    or not finite.

    This is how established cable-robot toolboxes decide feasibility (one
    solver call per pose); it is the slow, trusted reference.
    """
    A = np.asarray(A, dtype=float)
    w = np.asarray(w, dtype=float)
    N, _, n = A.shape
    out = np.full(N, -np.inf)
    ok = _finite_rows(A, w)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    eye = np.eye(n)
    A_ub = np.block([[-eye, np.ones((n, 1))], [eye, np.ones((n, 1))]])
    b_ub = np.concatenate([np.full(n, -t_min), np.full(n, t_max)])
    bounds = [(None, None)] * n + [(None, (t_max - t_min) / 2)]
    for k in np.flatnonzero(ok):
        s = np.linalg.svd(A[k], compute_uv=False)
        if s[4] <= RANK_RTOL * s[0]:
            continue
        A_eq = np.hstack([A[k], np.zeros((5, 1))])
        res = _linprog(c, A_eq, -w[k], A_ub, b_ub, bounds)
        if res.status == 0:
            out[k] = res.x[-1]
        elif res.status == 2:  # the equalities alone are inconsistent: cannot happen at full rank
            out[k] = -np.inf
    return out


def feasible_lp(A, w, t_min: float, t_max: float) -> np.ndarray:
    """Feasibility by a per-pose HiGHS LP (any n). ``→ (N,)`` bool."""
    return margin_lp(A, w, t_min, t_max) >= 0.0


def distribute(A, w, t_min: float, t_max: float, objective: str = "l1") -> np.ndarray:
    """Tensions ``(N, n)`` solving ``A t = −w`` within the limits, NaN rows where infeasible.

    Parameters
    ----------
    objective : {"l1", "max", "l2", "minnorm"}
        ``l1`` minimises Σt (the default, the least-effort solution); ``max``
        maximises Σt (the seed's stated ``max 1ᵀt``, stiffest); ``l2``
        minimises ‖t‖₂ within the limits; ``minnorm`` is ``−A⁺ w`` without
        limits, reported only where it happens to lie within them.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    A = np.asarray(A, dtype=float)
    w = np.asarray(w, dtype=float)
    N, _, n = A.shape
    out = np.full((N, n), np.nan)
    ok = _finite_rows(A, w)
    if objective == "minnorm":
        for k in np.flatnonzero(ok):
            s = np.linalg.svd(A[k], compute_uv=False)
            if s[4] <= RANK_RTOL * s[0]:
                continue
            t = -np.linalg.pinv(A[k]) @ w[k]
            if np.all(t >= t_min) and np.all(t <= t_max):
                out[k] = t
        return out
    if n == 6:
        t_p, h, ok6 = single_redundancy(A, w)
        lo, hi = _lambda_intervals(t_p, h, t_min, t_max)
        lo_m, hi_m = lo.max(axis=1), hi.min(axis=1)
        feas = ok6 & (lo_m <= hi_m)
        sh = h.sum(axis=1)
        if objective == "l2":
            lam = np.clip(-np.sum(t_p * h, axis=1), lo_m, hi_m)  # h has unit norm
        else:
            # Σt = Σt_p + λ Σh is linear in λ: the optimum is an interval end.
            want_low = (sh > 0) if objective == "l1" else (sh < 0)
            lam = np.where(want_low, lo_m, hi_m)
            lam = np.where(np.isfinite(lam), lam, np.where(np.isfinite(lo_m), lo_m, hi_m))
        t = t_p + lam[:, None] * h
        # Clip round-off at the interval ends so the result lies within the limits exactly.
        t = np.clip(t, t_min, t_max)
        out[feas] = t[feas]
        return out
    return _distribute_general(A, w, t_min, t_max, objective, ok)


def _distribute_general(A, w, t_min, t_max, objective, ok):
    from scipy.optimize import minimize

    N, _, n = A.shape
    out = np.full((N, n), np.nan)
    for k in np.flatnonzero(ok):
        s = np.linalg.svd(A[k], compute_uv=False)
        if s[4] <= RANK_RTOL * s[0]:
            continue
        if objective in ("l1", "max"):
            c = np.ones(n) if objective == "l1" else -np.ones(n)
            res = _linprog(c, A[k], -w[k], bounds=[(t_min, t_max)] * n)
            if res.status == 0:
                out[k] = np.clip(res.x, t_min, t_max)
            continue
        # l2: start from the L1 solution, then SLSQP on the equality-constrained QP.
        res = _linprog(np.ones(n), A[k], -w[k], bounds=[(t_min, t_max)] * n)
        if res.status != 0:
            continue
        Ak, wk = A[k], w[k]
        qp = minimize(
            lambda t: t @ t,
            res.x,
            jac=lambda t: 2 * t,
            method="SLSQP",
            bounds=[(t_min, t_max)] * n,
            constraints=[{"type": "eq", "fun": lambda t, Ak=Ak, wk=wk: Ak @ t + wk, "jac": lambda t, Ak=Ak: Ak}],
            options={"ftol": 1e-14, "maxiter": 200},
        )
        out[k] = np.clip(qp.x if qp.success else res.x, t_min, t_max)
    return out
