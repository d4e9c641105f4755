"""Geometric constraints of a design, each with a violation amount (m).

A design is admissible when every amount is zero. Amounts, not yes/no, so
that an optimiser can rank two inadmissible designs (seed §IV-D.2 i-ii and
what the geometry itself demands):

``attachments``
    Σ_i distance of p_i outside [0, a_L] (curved tool) or [0, L_tool].
``bend``
    Curved tool: distance of a_L outside [0, L_tool − min_distal_length].
``feeding``
    Σ_i distance of x_i outside the scaffold [0, L_s].
``x_distance``
    ``max(0, (max p_i − min p_i) − (x_front − x_back))`` with x_front the
    smallest feeding x of tendons 1-3 and x_back the largest of 4-6.
``origin``
    Largest distance, over the task poses, of the tool origin o outside the
    scaffold cylinder (radially beyond R_s, or axially outside [0, L_s]).
``holes``
    The manufacturing rules' hole spacing (:mod:`cyclopt.manufacturing`): Σ over pairs of
    feeding holes of ``max(0, min_edge_distance − gap)``, the gap between two holes within
    the wall measured as :func:`cyclopt.export` measures it (the distance between the stretches
    of their axes that their edges span, minus both radii), with each stretch padded by
    :data:`HOLE_PAD` so the constraint is the stricter of the two. The hole axes are the
    tendons' directions at the home pose. 0 without rules (``printable=None``).
``crossing``
    Σ over tendon pairs of the largest clearance deficit
    ``max(0, clearance − d_ij)`` over the task poses, d_ij being the distance
    between the segments a_i→b_i and a_j→b_j.

"Near a shared attachment": two tendons share an attachment point when
their attachments are less than ``clearance`` apart along the axis
(|p_i − p_j| < clearance; the seed's standard configuration attaches three
tendons at one point). For such a pair the parts of both segments within
``near`` (default 5 mm) of their attachment points are ignored: each segment
is measured from ``a_i + near u_i`` to ``b_i``. A pair where either tendon is
shorter than ``near`` is not checked. Away from that ball the two tendons
must keep the clearance like any other pair; so two tendons from one point
must open at an angle of at least about ``2 asin(clearance / (2 near))``
(11.5° by default).

Examples
--------
>>> import numpy as np
>>> segment_distances(np.array([0., 0, 0]), np.array([1., 0, 0]),
...                   np.array([0.5, -1, 1]), np.array([0.5, 1, 1])).item()
1.0
"""

from __future__ import annotations

import numpy as np

from ..data.contact import segment_distances
from ..design import Design
from ..manufacturing import DEFAULT_RULES, ManufacturingRules
from ..rotations import rot_y, rot_z

__all__ = [
    "CONSTRAINTS",
    "HOLE_PAD",
    "hole_gaps",
    "segment_distances",
    "design_arrays",
    "tool_origins",
    "tendon_distances",
    "check_constraints",
]

#: The constraint names, in the order they are reported.
CONSTRAINTS = ("bounds", "attachments", "bend", "feeding", "x_distance", "origin", "crossing", "holes")


def design_arrays(design: Design) -> dict:
    """A :class:`Design` as the arrays dict that :meth:`DesignSpace.arrays` returns."""
    tool = design.tool
    return {
        "theta": design.theta,
        "feed_x": design.feed_x,
        "attach": design.attach,
        "R_s": design.scaffold.radius,
        "L_s": design.scaffold.length,
        "L_tool": tool.length,
        "bend_at": tool.bend_at,
        "xi_y": tool.bend_y,
        "xi_z": tool.bend_z,
    }


def _as_arrays(design) -> dict:
    return design_arrays(design) if isinstance(design, Design) else design


def tool_origins(design, tip_positions, tip_rotations):
    """Tool origins o ``(N, 3)`` and axes d ``(N, 3)`` for tip poses; works for
    any numbers, buildable design or not (``design``: Design or arrays dict)."""
    g = _as_arrays(design)
    p = np.asarray(tip_positions, dtype=float)
    R_tip = np.asarray(tip_rotations, dtype=float)
    if g["bend_at"] is None:
        d = R_tip[:, :, 0]
        return p - g["L_tool"] * d, d
    R_b = rot_y(g["xi_y"]) @ rot_z(g["xi_z"])
    R_T = R_tip @ R_b.T
    d = R_T[:, :, 0]
    o = p - g["bend_at"] * d - (g["L_tool"] - g["bend_at"]) * R_tip[:, :, 0]
    return o, d


def _pairs(n: int):
    i, j = np.triu_indices(n, k=1)
    return i, j


def tendon_distances(design, tip_positions, tip_rotations, *, clearance: float = 1e-3, near: float = 5e-3):
    """Distances between every pair of tendon segments at every tip pose.

    Parameters
    ----------
    design : Design or arrays dict (:meth:`DesignSpace.arrays`)
    tip_positions : (N, 3)
    tip_rotations : (N, 3, 3)
    clearance : float
        m. Pairs with |p_i − p_j| < clearance share an attachment point.
    near : float
        m. For such pairs, the first ``near`` of each segment is ignored.

    Returns
    -------
    d : (N, P)
        m, ``P = n(n − 1)/2`` pairs in ``numpy.triu_indices(n, 1)`` order;
        ``inf`` for a shared pair where a tendon is shorter than ``near``.
    pairs : (P, 2) int
    """
    g = _as_arrays(design)
    o, d = tool_origins(g, tip_positions, tip_rotations)
    th = g["theta"]
    b = np.stack([g["feed_x"], g["R_s"] * np.cos(th), g["R_s"] * np.sin(th)], axis=1)  # (n, 3)
    p = g["attach"]
    a = o[:, None, :] + p[None, :, None] * d[:, None, :]  # (N, n, 3)
    v = b[None] - a
    length = np.linalg.norm(v, axis=-1)  # (N, n)
    i, j = _pairs(p.size)
    shared = np.abs(p[i] - p[j]) < clearance  # (P,)
    start = a
    if np.any(shared):
        with np.errstate(invalid="ignore", divide="ignore"):
            u = v / length[..., None]
        start = np.where((length > near)[..., None], a + near * u, b[None])
    s_i = np.where(shared[None, :, None], start[:, i], a[:, i])
    s_j = np.where(shared[None, :, None], start[:, j], a[:, j])
    dist = segment_distances(s_i, b[i][None], s_j, b[j][None])
    short = shared[None, :] & ((length[:, i] <= near) | (length[:, j] <= near))
    dist = np.where(short, np.inf, dist)
    return dist, np.stack([i, j], axis=1)


def check_constraints(
    design,
    tip_positions,
    tip_rotations,
    *,
    clearance: float = 1e-3,
    near: float = 5e-3,
    min_distal_length: float = 1e-3,
    method: str = "numpy",
    printable: ManufacturingRules | None = DEFAULT_RULES,
) -> dict[str, float]:
    """Violation amount (m, ≥ 0) of each constraint; all zero when admissible.

    Parameters
    ----------
    design : Design or arrays dict (:meth:`DesignSpace.arrays`, may be unbuildable)
    tip_positions : (N, 3)
        Task poses (tip positions in S, m) at which the pose-dependent
        constraints (origin, crossing) are checked.
    tip_rotations : (N, 3, 3)
    clearance, near : float
        See :func:`tendon_distances`.
    min_distal_length : float
        m. The bend must be at least this far before the tip.
    method : {"numpy", "numba"}
        The crossing check's implementation: the NumPy reference
        (:func:`tendon_distances`) or a compiled loop (same numbers, ~10× faster).
    printable : ManufacturingRules or None
        The rules of the ``holes`` constraint (None: not checked).

    Returns
    -------
    dict
        One entry per name of :data:`CONSTRAINTS` except "bounds" (which
        the design space adds), m.

    Examples
    --------
    >>> import cyclopt
    >>> d = cyclopt.standard_design()
    >>> p, R = cyclopt.home_pose(d)
    >>> sum(check_constraints(d, p[None], R[None]).values())
    0.0
    """
    g = _as_arrays(design)
    p = np.asarray(g["attach"], dtype=float)
    fx = np.asarray(g["feed_x"], dtype=float)
    L, L_s, R_s = g["L_tool"], g["L_s"], g["R_s"]
    out: dict[str, float] = {}
    limit = L if g["bend_at"] is None else g["bend_at"]
    out["attachments"] = float(np.sum(np.maximum(0.0, -p) + np.maximum(0.0, p - limit)))
    if g["bend_at"] is None:
        out["bend"] = 0.0
    else:
        a_L = g["bend_at"]
        out["bend"] = float(max(0.0, -a_L) + max(0.0, a_L - (L - min_distal_length)))
    out["feeding"] = float(np.sum(np.maximum(0.0, -fx) + np.maximum(0.0, fx - L_s)))
    # reported last (CONSTRAINTS' order: the objective sums the amounts in that order)
    holes = hole_deficit(g, printable, method="numba" if method == "numba" else "numpy")
    x_front, x_back = float(np.min(fx[0:3])), float(np.max(fx[3:6]))
    out["x_distance"] = float(max(0.0, (p.max() - p.min()) - (x_front - x_back)))
    pos = np.asarray(tip_positions, dtype=float)
    if pos.shape[0] == 0:
        out["origin"] = 0.0
        out["crossing"] = 0.0
        out["holes"] = holes
        return out
    o, d = tool_origins(g, pos, tip_rotations)
    radial = np.hypot(o[:, 1], o[:, 2])
    outside = np.maximum(0.0, radial - R_s) + np.maximum(0.0, -o[:, 0]) + np.maximum(0.0, o[:, 0] - L_s)
    out["origin"] = float(outside.max())
    if method == "numba":
        from ._numba_constraints import crossing_deficits

        th = np.asarray(g["theta"], dtype=float)
        b = np.ascontiguousarray(np.stack([fx, R_s * np.cos(th), R_s * np.sin(th)], axis=1))
        out["crossing"] = float(crossing_deficits(np.ascontiguousarray(o), np.ascontiguousarray(d), b,
                                                  np.ascontiguousarray(p), float(clearance), float(near)).sum())
    elif method == "numpy":
        dist, _ = tendon_distances(g, pos, tip_rotations, clearance=clearance, near=near)
        deficit = np.maximum(0.0, clearance - dist)  # inf distances give 0
        out["crossing"] = float(deficit.max(axis=0).sum())
    else:
        raise ValueError(f"method must be 'numpy' or 'numba', got {method!r}")
    out["holes"] = holes
    return out


#: m: each hole's axis stretch is padded by this at both ends in the ``holes`` constraint, so
#: that it is stricter than the export's check, which follows the exact edge curves (the
#: cylinder's curvature moves them by ≈ r² / (2 R cos α), 0.01 mm at 70°).
HOLE_PAD = 1e-4


def _hole_stretches(g, rules: ManufacturingRules):
    """Each hole's padded axis stretch ``(start (n, 3), end (n, 3))`` and centre b ``(n, 3)``, m."""
    th = np.asarray(g["theta"], dtype=float)
    fx = np.asarray(g["feed_x"], dtype=float)
    p = np.asarray(g["attach"], dtype=float)
    R, w, r = float(g["R_s"]), rules.wall_thickness, rules.hole_diameter / 2
    c, s = np.cos(th), np.sin(th)
    b = np.stack([fx, R * c, R * s], axis=1)
    u = b.copy()
    u[:, 0] -= fx.mean() - p.mean() + p  # b − a, a on the axis at the home pose
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    dot = u[:, 1] * c + u[:, 2] * s  # cos α: the axis against the wall's normal
    cos_a = np.clip(dot, 1e-6, 1.0)
    tan_a = np.sqrt(1.0 - cos_a**2) / cos_a
    # where b − s u reaches the inner surface: A s² − 2 B s + R² − (R − w)² = 0, B = b_yz · u_yz = R cos α
    A = u[:, 1] ** 2 + u[:, 2] ** 2
    B = R * dot
    disc = np.maximum(B * B - A * (R * R - (R - w) ** 2), 0.0)
    depth = np.where(A > 0, (B - np.sqrt(disc)) / np.maximum(A, 1e-300), np.inf)
    depth = np.minimum(depth, 1.0)  # a grazing hole: a long stretch, so it collides with its neighbours
    ext = r * tan_a + HOLE_PAD
    return b + ext[:, None] * u, b - (depth + ext)[:, None] * u, b


def hole_gaps(g, rules: ManufacturingRules) -> np.ndarray:
    """Gaps between every pair of feeding holes within the wall, ``(n (n − 1) / 2,)`` m (pairs in
    ``np.triu_indices(n, 1)`` order; negative when they cut each other).

    ``g`` is :func:`design_arrays`' form. A hole is centred on b_i, its axis the tendon's
    direction at the home pose (tool on the scaffold axis, the attachment centroid at the
    feeding centroid's x: :func:`cyclopt.home_pose`; the attachments lie on the axis since they
    are before any bend), and it spans the stretch of its axis from ``HOLE_PAD + r tan α`` outside
    b_i to ``HOLE_PAD + r tan α`` past the inner surface (radius R_s − wall).
    """
    start, end, _ = _hole_stretches(g, rules)
    i, j = np.triu_indices(len(start), 1)
    return segment_distances(start[i], end[i], start[j], end[j]) - rules.hole_diameter


def hole_deficit(g, rules: ManufacturingRules | None, method: str = "numpy") -> float:
    """The ``holes`` constraint, m: Σ over hole pairs of ``max(0, min_edge_distance − gap)``
    (:func:`hole_gaps`; pairs whose stretches cannot come that close are not measured).
    ``method="numba"``: the compiled loop (about 50× faster for six tendons)."""
    if rules is None:
        return 0.0
    if method == "numba":
        from ._numba_constraints import hole_deficit_kernel

        return float(hole_deficit_kernel(np.ascontiguousarray(g["theta"], dtype=float),
                                         np.ascontiguousarray(g["feed_x"], dtype=float),
                                         np.ascontiguousarray(g["attach"], dtype=float), float(g["R_s"]),
                                         rules.wall_thickness, rules.hole_diameter / 2, rules.min_edge_distance,
                                         HOLE_PAD))
    start, end, b = _hole_stretches(g, rules)
    reach = np.maximum(np.linalg.norm(start - b, axis=1), np.linalg.norm(end - b, axis=1))
    i, j = np.triu_indices(len(b), 1)
    need = rules.min_edge_distance + rules.hole_diameter
    near = np.linalg.norm(b[i] - b[j], axis=1) < reach[i] + reach[j] + need
    if not near.any():
        return 0.0
    i, j = i[near], j[near]
    gaps = segment_distances(start[i], end[i], start[j], end[j]) - rules.hole_diameter
    return float(np.sum(np.maximum(0.0, rules.min_edge_distance - gaps)))
