"""Collisions between the hands of a bimanual design, sample by sample, with violation amounts.

Geometry (docs/bimanual.md): tendon i of a hand is the segment a_i → b_i; the
tool is a chain of capsules around its axis polyline: the overtube, radius r
(the design's ``overtube_radius``), from o to the bend a_L (to the tip for a
straight tool), and for a curved tool the instrument past the bend, radius
r_i (``instrument_radius``). At each synchronised sample k (both hands at the
same time) four checks, each a *gap* that must reach a clearance:

``tendon_tendon``
    Distance between a tendon of one hand and a tendon of the other;
    must be ≥ ``clearance`` (as for one instrument, default 1 mm).
``tendon_overtube``
    Distance between a tendon of one hand and each capsule of the other hand's
    tool, minus its radius (the gap to the surface), smallest over the capsules;
    must be ≥ ``tube_clearance``.
``overtube_overtube``
    Distance between a capsule axis of one tool and one of the other, minus
    both radii; must be ≥ ``tube_clearance``.
``holes``
    Pose-independent: the arc (geodesic) distance on the scaffold cylinder
    between two feeding holes, ``sqrt((R_s Δθ)² + Δx²)`` with Δθ wrapped to
    [0, π], over every pair of holes of the scaffold (both hands, and within a
    hand); must be ≥ ``min_hole_spacing`` (a design rule: ``cyclopt.manufacturing.DEFAULT_RULES.hole_spacing``, 2 mm).

A sample *collides* when any of the first three gaps is below its clearance.
Violation amounts (m, ≥ 0), like :func:`cyclopt.problem.check_constraints`:
per element pair the largest deficit ``max(0, clearance − gap)`` over the
samples, summed over pairs; holes: summed deficit over hole pairs.

Examples
--------
>>> import numpy as np
>>> from cyclopt.design import standard_design
>>> from cyclopt.kinematics import home_pose
>>> from cyclopt.bimanual.design import BimanualDesign
>>> d = standard_design()
>>> bd = BimanualDesign.from_designs({"left": d, "right": d})
>>> p, R = home_pose(d)
>>> poses = {"left": (p[None] + [0, 0.01, 0], R[None]), "right": (p[None] - [0, 0.01, 0], R[None])}
>>> res = check_collisions(bd, poses)
>>> res.violations["holes"] > 0   # both hands feed through the same holes
True
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..manufacturing import DEFAULT_RULES
from ..problem.constraints import design_arrays, segment_distances, tool_origins
from .design import BimanualDesign

__all__ = ["KINDS", "CollisionOptions", "HandGeometry", "CollisionResult", "hand_geometry", "tool_axis_segments",
           "hole_arc_distances", "check_holes", "pair_gaps", "check_collisions"]

#: The pose-dependent checks, in the order they are reported.
KINDS = ("tendon_tendon", "tendon_overtube", "overtube_overtube")


class CollisionOptions(BaseModel):
    """Clearances of the collision checks (frozen; unknown keys are errors). SI units.

    Parameters
    ----------
    clearance : float
        m. Least distance between a tendon of one hand and one of the other.
    tube_clearance : float
        m. Least gap between a tendon and the other hand's overtube surface, and
        between the two overtubes' surfaces (0: they may not touch).
    min_hole_spacing : float
        m. Least arc distance on the scaffold between two feeding holes.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    clearance: Annotated[float, Field(ge=0, lt=0.1, allow_inf_nan=False)] = 1e-3
    tube_clearance: Annotated[float, Field(ge=0, lt=0.1, allow_inf_nan=False)] = 0.0
    # the manufacturing rules' spacing (hole diameter + edge distance: 2 mm by default), from one place
    min_hole_spacing: Annotated[float, Field(ge=0, lt=0.1, allow_inf_nan=False)] = DEFAULT_RULES.hole_spacing


@dataclass(frozen=True)
class HandGeometry:
    """One hand's segments at N poses (m, in S).

    Attributes
    ----------
    attach : (N, n, 3)
        Attachment points a_i.
    feed : (n, 3)
        Feeding points b_i.
    tube : (N, k, 2, 3)
        The tool axis as k segments (1 straight, 2 curved: o → bend → tip).
    tube_radius : (k,), optional
        m, the capsule radius of each segment (None: given to :func:`pair_gaps`).
    """

    attach: np.ndarray
    feed: np.ndarray
    tube: np.ndarray
    tube_radius: np.ndarray | None = None


def tool_axis_segments(design, tip_positions, tip_rotations) -> np.ndarray:
    """The tool axis polyline as segments ``(N, k, 2, 3)``: o → tip (straight) or
    o → o + a_L d → tip (curved). ``design``: Design or arrays dict."""
    g = design if isinstance(design, dict) else design_arrays(design)
    P = np.asarray(tip_positions, float)
    o, d = tool_origins(g, P, tip_rotations)
    if g["bend_at"] is None:
        return np.stack([o, P], axis=1)[:, None]
    bend = o + g["bend_at"] * d
    return np.stack([np.stack([o, bend], axis=1), np.stack([bend, P], axis=1)], axis=1)


def hand_geometry(design, tip_positions, tip_rotations, overtube_radius: float | None = None,
                  instrument_radius: float | None = None) -> HandGeometry:
    """Segments of one hand (``design``: Design or arrays dict) at tip poses ``(N, 3)``, ``(N, 3, 3)``;
    with ``overtube_radius`` (m) the capsule radii too: the overtube's, and for a curved tool
    ``instrument_radius`` past the bend (default: the overtube's)."""
    g = design if isinstance(design, dict) else design_arrays(design)
    P = np.asarray(tip_positions, float)
    o, d = tool_origins(g, P, tip_rotations)
    th = np.asarray(g["theta"], float)
    b = np.stack([np.asarray(g["feed_x"], float), g["R_s"] * np.cos(th), g["R_s"] * np.sin(th)], axis=1)
    a = o[:, None, :] + np.asarray(g["attach"], float)[None, :, None] * d[:, None, :]
    tube = tool_axis_segments(g, P, tip_rotations)
    radii = None
    if overtube_radius is not None:
        r_i = overtube_radius if instrument_radius is None else instrument_radius
        radii = np.array([overtube_radius, r_i][: tube.shape[1]], dtype=float)
    return HandGeometry(a, b, tube, radii)


def hole_arc_distances(feed_x, theta, radius: float) -> np.ndarray:
    """Arc (geodesic) distances on the cylinder of ``radius`` between every pair of holes.

    Parameters
    ----------
    feed_x, theta : (H,)
        m, rad.

    Returns
    -------
    (H, H)
        m; ``sqrt((R Δθ)² + Δx²)``, Δθ wrapped to [0, π]; the diagonal is inf.
    """
    x = np.asarray(feed_x, float)
    th = np.asarray(theta, float)
    dth = np.abs(np.mod(th[:, None] - th[None, :] + math.pi, 2 * math.pi) - math.pi)
    dist = np.hypot(radius * dth, x[:, None] - x[None, :])
    np.fill_diagonal(dist, np.inf)
    return dist


def check_holes(hands: Mapping[str, Any], radius: float, min_spacing: float) -> dict[str, Any]:
    """Feeding-hole spacing of all hands in one scaffold.

    Parameters
    ----------
    hands : mapping of str to Design or arrays dict
    radius : float
        m, scaffold radius.
    min_spacing : float
        m.

    Returns
    -------
    dict
        ``violation`` (m, summed deficit over pairs), ``min_spacing_m`` (smallest
        arc distance), ``conflicts``: a list of ``{"a": [hand, tendon], "b": [hand,
        tendon], "distance_m"}`` for every pair closer than ``min_spacing``
        (tendons 1-based), nearest first.
    """
    labels, xs, ths = [], [], []
    for name, d in hands.items():
        g = d if isinstance(d, dict) else design_arrays(d)
        for i, (x, t) in enumerate(zip(np.asarray(g["feed_x"], float), np.asarray(g["theta"], float))):
            labels.append((name, i + 1))
            xs.append(x)
            ths.append(t)
    dist = hole_arc_distances(xs, ths, radius)
    ia, ib = np.triu_indices(len(labels), 1)
    dd = dist[ia, ib]
    bad = np.flatnonzero(dd < min_spacing)
    bad = bad[np.argsort(dd[bad], kind="stable")]
    conflicts = [{"a": list(labels[ia[k]]), "b": list(labels[ib[k]]), "distance_m": float(dd[k])} for k in bad]
    return {"violation": float(np.sum(np.maximum(0.0, min_spacing - dd))),
            "min_spacing_m": float(dd.min()) if dd.size else math.inf, "conflicts": conflicts}


def _radii(g: HandGeometry, radius) -> np.ndarray:
    if radius is not None:
        return np.full(g.tube.shape[1], float(radius))
    if g.tube_radius is None:
        raise ValueError("pair_gaps: give radius, or geometries with tube_radius (hand_geometry(..., overtube_radius))")
    return np.asarray(g.tube_radius, float)


def pair_gaps(ga: HandGeometry, gb: HandGeometry, radius: float | None = None,
              method: str = "numpy") -> dict[str, np.ndarray]:
    """Gaps (m) between the elements of two hands at each of their N synchronised samples.

    ``radius`` (m): one capsule radius for every tool segment; None: each geometry's
    ``tube_radius``.

    ``method``: "numpy" (the reference, vectorised) or "numba" (a compiled loop, the
    same numbers, several times faster).

    Returns
    -------
    dict
        ``tendon_tendon`` ``(N, n_a, n_b)``; ``tendon_overtube`` ``(N, n_a + n_b, 1)``:
        first the tendons of a against b's tool (the smallest gap over b's capsules),
        then b's tendons against a's tool; ``overtube_overtube`` ``(N, k_a, k_b)``.
    """
    N = ga.attach.shape[0]
    if gb.attach.shape[0] != N:
        raise ValueError(f"pair_gaps: the hands have {N} and {gb.attach.shape[0]} samples; synchronise them first")
    if method == "numba":
        from ._numba_collisions import pair_gaps_loop

        c = np.ascontiguousarray
        tt, to, oo = pair_gaps_loop(c(ga.attach, float), c(ga.feed, float), c(ga.tube, float), c(gb.attach, float),
                                    c(gb.feed, float), c(gb.tube, float), _radii(ga, radius), _radii(gb, radius))
        return {"tendon_tendon": tt, "tendon_overtube": to, "overtube_overtube": oo}
    if method != "numpy":
        raise ValueError(f"method must be 'numpy' or 'numba', got {method!r}")
    ra, rb = _radii(ga, radius), _radii(gb, radius)
    fa = np.broadcast_to(ga.feed[None], ga.attach.shape)
    fb = np.broadcast_to(gb.feed[None], gb.attach.shape)
    tt = segment_distances(ga.attach[:, :, None], fa[:, :, None], gb.attach[:, None, :], fb[:, None, :])
    a_vs_b = segment_distances(ga.attach[:, :, None], fa[:, :, None], gb.tube[:, None, :, 0], gb.tube[:, None, :, 1])
    b_vs_a = segment_distances(gb.attach[:, :, None], fb[:, :, None], ga.tube[:, None, :, 0], ga.tube[:, None, :, 1])
    to = np.concatenate([(a_vs_b - rb).min(axis=2, keepdims=True), (b_vs_a - ra).min(axis=2, keepdims=True)], axis=1)
    oo = segment_distances(ga.tube[:, :, None, 0], ga.tube[:, :, None, 1], gb.tube[:, None, :, 0],
                           gb.tube[:, None, :, 1]) - ra[None, :, None] - rb[None, None, :]
    return {"tendon_tendon": tt, "tendon_overtube": to, "overtube_overtube": oo}


@dataclass
class CollisionResult:
    """Collision checks of a bimanual design over N synchronised samples.

    Attributes
    ----------
    collides : (N,) bool
        A tendon or overtube gap below its clearance at that sample.
    min_gap : dict of str to (N,)
        Per kind of :data:`KINDS`, the smallest gap (m) at each sample.
    deficit : (N,)
        m, the largest clearance deficit at each sample (0 where nothing collides).
    violations : dict of str to float
        m, per kind and ``"holes"`` (see the module docstring).
    holes : dict
        :func:`check_holes`'s result.
    worst : dict
        The smallest gap relative to its clearance: ``kind``, ``sample``,
        ``gap_m``, ``clearance_m``, ``hands`` and ``elements`` (which tendons/tools).
    """

    collides: np.ndarray
    min_gap: dict[str, np.ndarray]
    deficit: np.ndarray
    violations: dict[str, float]
    holes: dict[str, Any]
    worst: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.collides.size)

    @property
    def n_colliding(self) -> int:
        return int(self.collides.sum())


def _clearances(opt: CollisionOptions) -> dict[str, float]:
    return {"tendon_tendon": opt.clearance, "tendon_overtube": opt.tube_clearance,
            "overtube_overtube": opt.tube_clearance}


def _describe(kind: str, index: tuple[int, ...], a: str, b: str, n_a: int) -> dict[str, Any]:
    if kind == "tendon_tendon":
        return {"hands": [a, b], "elements": [f"{a} tendon {index[0] + 1}", f"{b} tendon {index[1] + 1}"]}
    if kind == "tendon_overtube":
        i = index[0]
        if i < n_a:
            return {"hands": [a, b], "elements": [f"{a} tendon {i + 1}", f"{b} overtube"]}
        return {"hands": [b, a], "elements": [f"{b} tendon {i - n_a + 1}", f"{a} overtube"]}
    return {"hands": [a, b], "elements": [f"{a} overtube", f"{b} overtube"]}


def check_collisions(design: BimanualDesign | Mapping[str, Any], poses: Mapping[str, Any],
                     options: CollisionOptions | None = None, *,
                     overtube_radius: float | None = None, instrument_radius: float | None = None,
                     method: str = "numpy") -> CollisionResult:
    """Every collision check of a bimanual design at synchronised tip poses.

    Parameters
    ----------
    design : BimanualDesign, or a mapping of hand → Design or arrays dict
        (then ``overtube_radius`` is needed and the scaffold radius is the first hand's).
    poses : mapping of hand → (tip_positions (N, 3), tip_rotations (N, 3, 3)) or Track
        The same N for every hand, sample k of each at the same time.
    options : CollisionOptions, optional
    overtube_radius, instrument_radius : float, optional
        m; default the design's (the instrument past the bend: the overtube's when None).
    method : {"numpy", "numba"}
        :func:`pair_gaps`'s implementation.

    Returns
    -------
    CollisionResult
    """
    opt = CollisionOptions() if options is None else options
    if isinstance(design, BimanualDesign):
        hands = design.designs()
        radius = design.overtube_radius if overtube_radius is None else float(overtube_radius)
        if instrument_radius is None:
            instrument_radius = design.instrument_radius
        R_s = design.scaffold.radius
    else:
        hands = dict(design)
        if overtube_radius is None:
            raise ValueError("check_collisions: overtube_radius is needed when the design is a mapping of hands")
        radius = float(overtube_radius)
        first = next(iter(hands.values()))
        R_s = first["R_s"] if isinstance(first, dict) else first.scaffold.radius
    names = list(hands)
    missing = [h for h in names if h not in poses]
    if missing:
        raise KeyError(f"check_collisions: no poses for hands {missing}; given {list(poses)}")
    geo = {}
    for h in names:
        pr = poses[h]
        P, R = (pr.positions, pr.rotations) if hasattr(pr, "positions") else pr
        geo[h] = hand_geometry(hands[h], P, R, radius, instrument_radius)
    Ns = {h: g.attach.shape[0] for h, g in geo.items()}
    if len(set(Ns.values())) != 1:
        raise ValueError(f"check_collisions: the hands have different numbers of samples {Ns}; synchronise them first")
    N = next(iter(Ns.values()))
    clear = _clearances(opt)
    min_gap = {k: np.full(N, np.inf) for k in KINDS}
    deficit = np.zeros(N)
    violations = {k: 0.0 for k in KINDS}
    worst: dict[str, Any] = {"kind": None, "sample": None, "gap_m": math.inf, "clearance_m": None, "slack_m": math.inf}
    for a, b in itertools.combinations(names, 2):
        gaps = pair_gaps(geo[a], geo[b], None, method)
        for kind, g in gaps.items():
            flat = g.reshape(N, -1)
            if flat.shape[1] == 0 or N == 0:
                continue
            min_gap[kind] = np.minimum(min_gap[kind], flat.min(axis=1))
            d = np.maximum(0.0, clear[kind] - flat)
            deficit = np.maximum(deficit, d.max(axis=1))
            violations[kind] += float(d.max(axis=0).sum())
            k = int(np.argmin(flat))
            slack = float(flat.flat[k]) - clear[kind]
            if slack < worst["slack_m"]:
                s, e = np.unravel_index(k, flat.shape)
                idx = np.unravel_index(e, g.shape[1:])
                worst = {"kind": kind, "sample": int(s), "gap_m": float(flat.flat[k]), "clearance_m": clear[kind],
                         "slack_m": slack, **_describe(kind, tuple(int(i) for i in idx), a, b, geo[a].attach.shape[1])}
    collides = deficit > 0.0
    holes = check_holes(hands, R_s, opt.min_hole_spacing)
    violations["holes"] = holes["violation"]
    return CollisionResult(collides, min_gap, deficit, violations, holes, worst)
