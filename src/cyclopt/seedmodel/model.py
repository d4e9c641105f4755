"""The seed's reference model, exactly as the facts file states it, with switches
toward our physics (for the ladder, ``bench/seedladder.py``).

All in SI and the reference's base frame (x along the scaffold axis, distal;
the scaffold spans x ∈ [−L_s, 0]; z up). ``R(a) = R_z(a_z) R_y(a_y)``.

The reference (``Variant()``, every switch at its reference value):

- attachments ``a_i = (a_x,i, r_t cos e_i, r_t sin e_i)`` in the tool frame, feeding
  points ``B_i = (B_x,i, R_s cos e_i, R_s sin e_i)``;
- a task pose (p, α) placed by subtracting angles: ``β = α − γ``, tool rotation
  ``R(β)``, bend point ``p_b = p − L_d R(α) e_x``, origin ``o = p_b − R(β)(bend, 0, 0)``,
  ``L_d = (r_ee_x − bend) / (R(γ) e_x)_x`` (straight: ``o = p − R(α)(r_ee_x, 0, 0)``);
- structure column ``[û_i ; (a_i × û_i)_y ; (a_i × û_i)_z]`` with a_i NOT rotated, the
  base-frame x moment row dropped; load ``w = W + [f ; (f × r_ee)_y ; (f × r_ee)_z]``,
  ``r_ee = (r_ee_x, 0, 0)`` not rotated; ``A t = −w``;
- n = 6: ``t_1..5 = M + N t_6`` over the first five columns, feasible iff the interval of
  t_6 is not empty, singular A₅ infeasible (no rank test); n > 6: the LP min Σt (HiGHS).

The switches of :class:`Variant` (each one difference to our model, MODEL.md):
``moments="rotated"`` uses ``(R a_i) × û_i``; ``load="true"`` the load's true moment about
o, ``(p_tip − o) × f`` (and ``(R s) × f_k`` for point loads); ``attach_radius=0`` puts the
attachments on the axis; ``rows="tool"`` drops the moment about the tool axis instead of the
base-frame x moment (rows along ``R e_y``, ``R e_z``: MODEL.md; with the attachments on the
axis the tendons cannot hold that moment, so the two go together in the ladder); the tool pose (rigid placement) and the
"tool inside the scaffold" test are given from outside (:func:`tool_poses`'s ``rigid``,
:func:`inside_scaffold`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..rotations import rot_y, rot_z
from .params import ReferenceParams
from .vector import ReferenceDesign

__all__ = ["Variant", "REFERENCE", "ReferenceLoads", "rot_zy", "angles_from_rotations", "tool_poses",
           "attachment_vectors", "feeding_points", "equilibrium", "feasible", "tensions",
           "geometry_failures", "tier2_count", "inside_scaffold", "ReferenceEvaluation", "evaluate",
           "TIER_GEOMETRY"]

#: The flat objective value of a design failing a geometric check.
TIER_GEOMETRY = -1.5
#: The tier-2 orientations φ = (φ_y, φ_z): (0, 0), (±10°, 0), (0, ±10°).
TIER2_ANGLES = np.radians([[0.0, 0.0], [10.0, 0.0], [-10.0, 0.0], [0.0, 10.0], [0.0, -10.0]])


class Variant(BaseModel):
    """Which of the reference's choices are kept (the defaults) or switched to ours."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    moments: Literal["reference", "rotated"] = "reference"
    load: Literal["reference", "true"] = "reference"
    attach_radius: float | None = Field(default=None, ge=0.0)  # None: the parameter file's r_t
    rows: Literal["base", "tool"] = "base"


REFERENCE = Variant()


@dataclass(frozen=True)
class ReferenceLoads:
    """The loads of a pose set, base frame, SI.

    Attributes
    ----------
    tip_forces : (N, 3)
        Tip force of each pose, N.
    tip_torques : (N, 3) or None
        Tip torque, N·m: used by ``Variant(load="true")`` only (the reference has none).
    point_forces : tuple of ((3,) force N, tool-frame x m)
        Loads on the tool axis at a tool-frame x (e.g. a weight), applied at every pose.
    """

    tip_forces: np.ndarray
    point_forces: tuple[tuple[tuple[float, float, float], float], ...] = field(default=())
    tip_torques: np.ndarray | None = None  # (N, 3) N·m; only the true load (the reference has none)


def rot_zy(angles) -> np.ndarray:
    """``R(a) = R_z(a_z) R_y(a_y)``: ``angles (..., 2)`` = (a_y, a_z) rad → ``(..., 3, 3)``."""
    a = np.asarray(angles, dtype=float)
    return rot_z(a[..., 1]) @ rot_y(a[..., 0])


def angles_from_rotations(R) -> np.ndarray:
    """(α_y, α_z) with ``R(α) e_x = R e_x`` (the roll about the tool direction is lost):
    ``(N, 3, 3)`` → ``(N, 2)`` rad."""
    d = np.asarray(R, dtype=float)[..., :, 0]
    return np.stack([np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1])), np.arctan2(d[..., 1], d[..., 0])],
                    axis=-1)


def _distal_length(rd: ReferenceDesign) -> float:
    assert rd.bend is not None
    dx = float(rot_zy([rd.gamma_y, rd.gamma_z])[:, 0][0])
    return (rd.r_ee_x - rd.bend) / dx


def tool_poses(rd: ReferenceDesign, positions, angles, *, rigid: bool = False):
    """Tool origin and rotation for task poses (p, α), the reference's placement.

    Parameters
    ----------
    positions : (N, 3)
        Tip positions, m, base frame.
    angles : (N, 2)
        (α_y, α_z), rad.
    rigid : bool
        False: the reference's ``β = α − γ``. True: the rigid inverse ``R(α) R(γ)ᵀ``
        (the distal part then points along R(α) e_x, as the bend point's placement assumes).

    Returns
    -------
    origins : (N, 3)
    rotations : (N, 3, 3)
    """
    p = np.asarray(positions, dtype=float)
    alpha = np.asarray(angles, dtype=float)
    Ra = rot_zy(alpha)
    if not rd.curved:
        return p - rd.r_ee_x * Ra[..., :, 0], Ra
    assert rd.bend is not None
    gamma = np.array([rd.gamma_y, rd.gamma_z])
    p_b = p - _distal_length(rd) * Ra[..., :, 0]
    R = Ra @ rot_zy(gamma).T if rigid else rot_zy(alpha - gamma)
    return p_b - rd.bend * R[..., :, 0], R


def attachment_vectors(rd: ReferenceDesign, radius: float) -> np.ndarray:
    """``(n, 3)`` tool-frame attachments ``(a_x,i, r cos e_i, r sin e_i)``, m."""
    return np.stack([rd.a_x, radius * np.cos(rd.e), radius * np.sin(rd.e)], axis=1)


def feeding_points(rd: ReferenceDesign, params: ReferenceParams) -> np.ndarray:
    """``(n, 3)`` base-frame feeding points ``(B_x,i, R_s cos e_i, R_s sin e_i)``, m."""
    r = params.radius_scaffold
    return np.stack([rd.B_x, r * np.cos(rd.e), r * np.sin(rd.e)], axis=1)


def _rows(R, m, tool_rows: bool):
    # The two moment rows kept: base y, z (the reference) or the tool frame's y, z (the
    # moment about the tool axis dropped, MODEL.md).
    if tool_rows:
        return np.stack([np.einsum("...k,...k->...", R[..., :, 1], m), np.einsum("...k,...k->...", R[..., :, 2], m)],
                        axis=-1)
    return m[..., 1:3]


def equilibrium(rd: ReferenceDesign, params: ReferenceParams, origins, rotations, tips, loads: ReferenceLoads | None,
                variant: Variant = REFERENCE):
    """The 5×n structure matrices and the 5-row loads, ``A t = −w``.

    Parameters
    ----------
    origins : (N, 3)
        Tool reference points o, m.
    rotations : (N, 3, 3)
        Tool rotations.
    tips : (N, 3)
        Tip positions, m (used by ``variant.load == "true"`` only).
    loads : ReferenceLoads or None
        None: zero load (only the file's external wrench W).

    Returns
    -------
    A : (N, 5, n)
    w : (N, 5)
    """
    o = np.asarray(origins, dtype=float)
    R = np.asarray(rotations, dtype=float)
    radius = params.radius_tool if variant.attach_radius is None else variant.attach_radius
    on_axis = variant.rows == "tool"
    a = attachment_vectors(rd, radius)                                    # (n, 3) tool frame
    Ra = np.einsum("...jk,ik->...ij", R, a)                               # (N, n, 3) rotated
    l = feeding_points(rd, params)[None] - (Ra + o[..., None, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        u = l / np.linalg.norm(l, axis=-1, keepdims=True)
    arm = Ra if variant.moments == "rotated" else np.broadcast_to(a, u.shape)
    m = np.cross(arm, u)                                                  # (N, n, 3)
    N, n = u.shape[0], u.shape[1]
    A = np.empty((N, 5, n))
    A[:, 0:3, :] = np.swapaxes(u, 1, 2)
    A[:, 3:5, :] = np.swapaxes(_rows(R[:, None], m, on_axis), 1, 2)
    W = np.asarray(params.external_wrench, dtype=float)
    F = np.broadcast_to(W[0:3], (N, 3)).copy()
    M = np.broadcast_to(W[3:6], (N, 3)).copy()
    if loads is not None:
        f = np.asarray(loads.tip_forces, dtype=float)
        F += f
        if variant.load == "true":
            M += np.cross(np.asarray(tips, dtype=float) - o, f)
            if loads.tip_torques is not None:
                M += np.asarray(loads.tip_torques, dtype=float)
        else:
            M += np.cross(f, np.array([rd.r_ee_x, 0.0, 0.0]))
        for force, s in loads.point_forces:
            fk = np.asarray(force, dtype=float)
            F += fk
            if variant.load == "true":
                M += np.cross(s * R[..., :, 0], fk)
            else:
                M += np.cross(fk, np.array([s, 0.0, 0.0]))
    w = np.concatenate([F, _rows(R, M, on_axis)], axis=-1)
    return A, w


def _interval_solve(A5, rhs):
    # Batched solve; an exactly singular A5 anywhere in the batch makes numpy raise, and
    # then each pose is solved alone so that only the singular ones become NaN.
    try:
        return np.linalg.solve(A5, rhs)
    except np.linalg.LinAlgError:
        out = np.full(rhs.shape, np.nan)
        for k in range(A5.shape[0]):
            try:
                out[k] = np.linalg.solve(A5[k], rhs[k])
            except np.linalg.LinAlgError:  # exactly singular: the reference's NaN
                pass
        return out


def _interval_feasible(A, w, t_min, t_max):
    # t_1..5 = M + N t_6 with M = −A5⁻¹ w, N = −A5⁻¹ a6; a singular A5 (NaN) is infeasible.
    ok = np.zeros(A.shape[0], dtype=bool)
    idx = np.flatnonzero(np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(w), axis=1))
    if idx.size == 0:
        return ok
    rhs = -np.stack([w[idx], A[idx, :, 5]], axis=-1)               # (m, 5, 2)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        sol = _interval_solve(A[idx, :, :5], rhs)
        Mv, Nv = sol[..., 0], sol[..., 1]
        a, b = (t_min - Mv) / Nv, (t_max - Mv) / Nv
        flat = Nv == 0.0
        lo = np.where(flat, np.where((Mv >= t_min) & (Mv <= t_max), -np.inf, np.inf), np.minimum(a, b))
        hi = np.where(flat, np.where((Mv >= t_min) & (Mv <= t_max), np.inf, -np.inf), np.maximum(a, b))
        lo = np.maximum(lo.max(axis=1), t_min)
        hi = np.minimum(hi.min(axis=1), t_max)
        ok[idx] = np.all(np.isfinite(sol), axis=(1, 2)) & (lo <= hi)
    return ok


def _lp_tensions(A, w, t_min, t_max):
    from scipy.optimize import linprog

    N_poses, _, n = A.shape
    t = np.full((N_poses, n), np.nan)
    finite = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(w), axis=1)
    for k in np.flatnonzero(finite):
        res = linprog(np.ones(n), A_eq=A[k], b_eq=-w[k], bounds=[(t_min, t_max)] * n, method="highs")
        if res.status == 0:
            t[k] = res.x
    return t


def feasible(A, w, t_min: float, t_max: float, *, method: str = "auto") -> np.ndarray:
    """The reference's verdict: ``(N, 5, n)``, ``(N, 5)`` → ``(N,)`` bool.

    ``method="auto"``: the interval test for n = 6, the LP for n > 6; ``"lp"``: the LP for any n.
    """
    A = np.asarray(A, dtype=float)
    w = np.asarray(w, dtype=float)
    if method == "auto" and A.shape[2] == 6:
        return _interval_feasible(A, w, t_min, t_max)
    if method not in ("auto", "lp"):
        raise ValueError(f"method must be 'auto' or 'lp', got {method!r}")
    return np.all(np.isfinite(_lp_tensions(A, w, t_min, t_max)), axis=1)


def tensions(A, w, t_min: float, t_max: float) -> np.ndarray:
    """The LP's tensions (min Σt within the limits), ``(N, n)`` N; NaN rows where infeasible."""
    return _lp_tensions(np.asarray(A, float), np.asarray(w, float), t_min, t_max)


def geometry_failures(rd: ReferenceDesign) -> list[str]:
    """The reference's geometric checks that fail (empty: all pass)."""
    out = []
    a, B = rd.a_x, rd.B_x
    if np.any((a[:, None] < a[None, :]) & (B[:, None] > B[None, :])):
        out.append("crossing (axial order: a_x,i < a_x,j but B_x,i > B_x,j)")
    if np.any(a >= rd.r_ee_x):
        out.append("attachment at or beyond the tip (a_x ≥ r_ee_x)")
    if rd.curved:
        assert rd.bend is not None
        if rd.bend - np.max(a) < 5e-3:
            out.append("bend closer than 5 mm to the last attachment")
        if rd.bend > rd.r_ee_x:
            out.append("bend beyond the tip")
    if abs(B[0] - B[3]) < np.max(a[:6]) - np.min(a[:6]):
        out.append("span: |B_x,front − B_x,back| < max a_x − min a_x")
    return out


def inside_scaffold(rd: ReferenceDesign, params: ReferenceParams, origins, rotations, proximal: float) -> np.ndarray:
    """Our "tool inside the scaffold" test (workspace.inside_scaffold) in this frame:
    the tool's proximal end ``o + proximal·d`` with ``−L_s ≤ x ≤ 0`` and radially inside,
    and the most distal attachment on the axis radially inside R_s → ``(N,)`` bool."""
    o = np.asarray(origins, float)
    d = np.asarray(rotations, float)[..., :, 0]
    r2 = params.radius_scaffold ** 2
    q = o + proximal * d
    a = o + float(np.max(rd.a_x)) * d
    with np.errstate(invalid="ignore"):
        return ((q[:, 0] >= -params.length_scaffold) & (q[:, 0] <= 0.0) & (q[:, 1] ** 2 + q[:, 2] ** 2 < r2)
                & (a[:, 1] ** 2 + a[:, 2] ** 2 < r2))


def tier2_grid(rd: ReferenceDesign, params: ReferenceParams) -> np.ndarray:
    """The tier-2 positions of the tool reference point, ``(M, 3)`` m."""
    c = rd.B_x - rd.a_x
    step = params.length_scaffold / 10
    nx = int(math.floor((c.max() - c.min()) / step + 1e-9)) + 1
    xs = c.min() + step * np.arange(nx)
    r = params.radius_scaffold
    ys = -r + (2 * r / 10) * np.arange(11)
    Y, Z = np.meshgrid(ys, ys, indexing="ij")
    keep = Y ** 2 + Z ** 2 <= r ** 2 * (1 + 1e-12)
    yz = np.stack([Y[keep], Z[keep]], axis=1)
    return np.concatenate([np.repeat(xs, yz.shape[0])[:, None], np.tile(yz, (nx, 1))], axis=1)


def tier2_count(rd: ReferenceDesign, params: ReferenceParams, variant: Variant = REFERENCE) -> int:
    """Grid positions of the tool reference point feasible at zero load at all 5 rotations."""
    P = tier2_grid(rd, params)
    ok = np.ones(P.shape[0], dtype=bool)
    for phi in TIER2_ANGLES:
        R = np.broadcast_to(rot_zy(phi), (P.shape[0], 3, 3))
        A, w = equilibrium(rd, params, P, R, P, None, variant)
        idx = np.flatnonzero(ok)
        ok[idx] = feasible(A[idx], w[idx], params.min_tension, params.max_tension)
    return int(ok.sum())


@dataclass
class ReferenceEvaluation:
    """The reference's objective and its parts.

    Attributes
    ----------
    objective : float
        Maximised: −1.5 (a geometric check fails), −(infeasible fraction) (tier 1),
        or tier-2 count / 1000 (every task point feasible).
    tier : int
        0 geometry failed, 1 some point infeasible, 2 all feasible.
    uncovered : int or None
        Infeasible (point, force) pairs; None when a geometric check failed (not computed).
    n_samples, n_forces : int
        Task points and forces per point (1 for TP_TYPE 3).
    tier2 : int or None
        The tier-2 count (None unless tier 2 or asked for).
    failures : list of str
        The geometric checks that failed.
    covered : (N,) bool or None
        Per task point: feasible for every force.
    """

    objective: float
    tier: int
    uncovered: int | None
    n_samples: int
    n_forces: int
    tier2: int | None
    failures: list[str]
    covered: np.ndarray | None = None

    def to_dict(self) -> dict:
        """JSON-ready (no NaN: absent values are null)."""
        return {"objective": self.objective, "tier": self.tier, "uncovered": self.uncovered,
                "n_samples": self.n_samples, "n_forces": self.n_forces, "tier2_count": self.tier2,
                "geometry_failures": list(self.failures),
                "coverage": None if self.covered is None else float(np.mean(self.covered))}


def evaluate(rd: ReferenceDesign, params: ReferenceParams, positions, angles, forces=None, *,
             variant: Variant = REFERENCE, always_tier2: bool = False) -> ReferenceEvaluation:
    """The reference's objective for a task (positions (N, 3) m, angles (N, 2) rad, base frame).

    ``forces``: ``(N, 3)`` per-sample tip forces (TP_TYPE 3), or None for the file's K forces
    (a point counts when feasible under each).
    """
    if rd.n_tendons != params.num_tendons or rd.curved != params.curved:
        raise ValueError(f"design has {rd.n_tendons} tendons ({'curved' if rd.curved else 'straight'}); "
                         f"the parameter file says {params.num_tendons} ({'curved' if params.curved else 'straight'})")
    p = np.asarray(positions, float)
    N = p.shape[0]
    force_sets = [np.asarray(forces, float)] if forces is not None else [
        np.broadcast_to(f, (N, 3)) for f in params.force_array]
    failures = geometry_failures(rd)
    if failures and not always_tier2:
        return ReferenceEvaluation(TIER_GEOMETRY, 0, None, N, len(force_sets), None, failures)
    o, R = tool_poses(rd, p, angles)
    covered = np.ones(N, dtype=bool)
    bad = 0
    for f in force_sets:
        A, w = equilibrium(rd, params, o, R, p, ReferenceLoads(f), variant)
        ok = feasible(A, w, params.min_tension, params.max_tension)
        bad += int(np.count_nonzero(~ok))
        covered &= ok
    t2 = tier2_count(rd, params, variant) if (bad == 0 or always_tier2) else None
    if failures:
        return ReferenceEvaluation(TIER_GEOMETRY, 0, bad, N, len(force_sets), t2, failures, covered)
    if bad:
        return ReferenceEvaluation(-bad / (N * len(force_sets)), 1, bad, N, len(force_sets), t2, failures, covered)
    assert t2 is not None
    return ReferenceEvaluation(t2 / 1000, 2, 0, N, len(force_sets), t2, failures, covered)
