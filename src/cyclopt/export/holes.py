"""Where the feeding holes go: one per tendon, centred on b_i, axis along the tendon.

A hole's centre is the feeding point b_i on the scaffold's outer surface
(radius R_s); its axis is the tendon's direction u_i = (b_i − a_i)/‖b_i − a_i‖
at the instrument's home pose (:func:`cyclopt.home_pose`), or the radial
direction. The axis points outward; it crosses the inner surface (radius
R_s − wall) at ``inner``.

Examples
--------
>>> from cyclopt import standard_design
>>> from cyclopt.export.options import ExportOptions
>>> holes = holes_from_designs({"tool": standard_design()}, ExportOptions())
>>> len(holes), holes[0].label
(6, 'tool:1')
>>> round(float(np.degrees(holes[0].angle_from_radial)), 1)
15.9
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..design import Design
from ..kinematics import home_pose, tendon_vectors, tool_pose_from_tip_pose
from .options import ExportOptions

__all__ = ["Hole", "holes_from_designs", "hole_axes", "inner_crossing", "perpendicular_basis"]


@dataclass(frozen=True)
class Hole:
    """One feeding hole (SI units, scaffold frame S).

    Attributes
    ----------
    instrument : str
    tendon : int
        Tendon number, 1-based (the design's order).
    centre : (3,)
        b_i on the outer surface, m.
    axis : (3,)
        Unit direction, outward.
    inner : (3,) or None
        Where the axis crosses the inner surface; None if it never does (grazing).
    radius : float
        Hole radius, m.
    angle_from_radial : float
        Angle between the axis and the outward normal at b_i, rad.
    """

    instrument: str
    tendon: int
    centre: np.ndarray
    axis: np.ndarray
    inner: np.ndarray | None
    radius: float
    angle_from_radial: float

    @property
    def label(self) -> str:
        return f"{self.instrument}:{self.tendon}"

    @property
    def theta(self) -> float:
        return math.atan2(self.centre[2], self.centre[1])

    @property
    def depth(self) -> float:
        """Length of the axis inside the wall, m (inf when it never reaches the inner surface)."""
        return math.inf if self.inner is None else float(np.linalg.norm(self.centre - self.inner))

    @property
    def outer_radius(self) -> float:
        return float(np.hypot(self.centre[1], self.centre[2]))

    def boundary_loops(self, inner_radius: float, n: int = 72) -> np.ndarray:
        """The hole's edges on the outer and inner surfaces, ``(2, n, 3)`` m: where each of
        ``n`` lines of the hole's cylinder crosses radius R_s and ``inner_radius``
        (the exact intersection curves, sampled). NaN where a line misses a surface."""
        e1, e2 = perpendicular_basis(self.axis)
        phi = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        p0 = self.centre + self.radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        u = self.axis
        a = float(u[1:] @ u[1:])
        out = np.full((2, n, 3), np.nan)
        depth = self.depth if math.isfinite(self.depth) else 0.0
        for j, (rho, s_ref) in enumerate(((self.outer_radius, 0.0), (inner_radius, -depth))):
            b = 2 * p0[:, 1:] @ u[1:]
            c = np.einsum("ij,ij->i", p0[:, 1:], p0[:, 1:]) - rho**2
            disc = b * b - 4 * a * c
            ok = (disc >= 0) & (a > 0)
            sq = np.sqrt(np.where(ok, disc, 0.0))
            with np.errstate(invalid="ignore", divide="ignore"):
                roots = np.stack([(-b - sq) / (2 * a), (-b + sq) / (2 * a)], axis=1)
            pick = np.take_along_axis(roots, np.argmin(np.abs(roots - s_ref), axis=1)[:, None], axis=1)[:, 0]
            out[j, ok] = p0[ok] + pick[ok, None] * u
        return out

    def wall_segment(self, inner_radius: float) -> tuple[np.ndarray, np.ndarray]:
        """The stretch of the axis that the hole's edges span, ``(start (3,), end (3,))``, m:
        every point of the hole's wall lies within ``radius`` of it."""
        loops = self.boundary_loops(inner_radius).reshape(-1, 3)
        s = (loops - self.centre) @ self.axis
        s = s[np.isfinite(s)]
        return self.centre + s.min() * self.axis, self.centre + s.max() * self.axis

    def x_extent(self, inner_radius: float) -> tuple[float, float]:
        """``(x_min, x_max)`` of the hole's edges on both surfaces, m."""
        x = self.boundary_loops(inner_radius)[..., 0]
        return float(np.nanmin(x)), float(np.nanmax(x))

    def theta_extent(self, inner_radius: float) -> tuple[float, float]:
        """``(θ_min, θ_max)`` (rad, unwrapped around ``theta``) of the hole's edges on both surfaces."""
        p = self.boundary_loops(inner_radius).reshape(-1, 3)
        th = self.theta + np.angle(np.exp(1j * (np.arctan2(p[:, 2], p[:, 1]) - self.theta)))
        return float(np.nanmin(th)), float(np.nanmax(th))


def perpendicular_basis(axis) -> tuple[np.ndarray, np.ndarray]:
    """Unit ``e1, e2`` with ``(e1, e2, axis)`` right-handed and orthonormal."""
    u = np.asarray(axis, dtype=float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, u)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def hole_axes(design: Design, mode: str = "tendon") -> np.ndarray:
    """Unit outward hole axes ``(n, 3)``: the tendon directions u_i at the home pose
    (``mode="tendon"``) or the radial directions (``mode="radial"``)."""
    if mode == "radial":
        th = design.theta
        return np.stack([np.zeros_like(th), np.cos(th), np.sin(th)], axis=1)
    if mode != "tendon":
        raise ValueError(f"hole_axis must be 'tendon' or 'radial', got {mode!r}")
    p, R = home_pose(design)
    o, R_T = tool_pose_from_tip_pose(design.tool, p[None], R[None])
    u, _ = tendon_vectors(design, o, R_T)
    return u[0]


def inner_crossing(centre, axis, inner_radius: float):
    """Where the line ``centre − s·axis`` (s > 0) first reaches radius ``inner_radius``
    about the x axis; ``(point (3,), s)`` or ``(None, inf)`` if it never does."""
    c, u = np.asarray(centre, float)[1:], np.asarray(axis, float)[1:]
    a = float(u @ u)
    b = float(c @ u)
    disc = b * b - a * (float(c @ c) - inner_radius**2)
    if a <= 0 or b <= 0 or disc < 0:
        return None, math.inf
    s = (b - math.sqrt(disc)) / a
    return np.asarray(centre, float) - s * np.asarray(axis, float), s


def holes_from_designs(designs: Mapping[str, Design], options: ExportOptions) -> list[Hole]:
    """The feeding holes of every instrument, in instrument then tendon order."""
    holes = []
    for name, design in designs.items():
        R = design.scaffold.radius
        r_in = R - options.wall_thickness
        axes = hole_axes(design, options.hole_axis)
        b = design.feeding_points
        for i in range(design.n_tendons):
            u = axes[i]
            normal = np.array([0.0, math.cos(design.tendons[i].theta), math.sin(design.tendons[i].theta)])
            cos_a = float(np.clip(u @ normal, -1.0, 1.0)) if np.all(np.isfinite(u)) else -1.0
            inner, _ = inner_crossing(b[i], u, r_in) if np.all(np.isfinite(u)) else (None, math.inf)
            holes.append(Hole(instrument=str(name), tendon=i + 1, centre=b[i].copy(), axis=u,
                              inner=inner, radius=options.hole_diameter / 2, angle_from_radial=math.acos(cos_a)))
    return holes
