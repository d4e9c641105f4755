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

__all__ = ["Hole", "holes_from_designs", "hole_axes", "inner_crossing"]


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

    def x_extent(self) -> tuple[float, float]:
        """``(x_min, x_max)`` of the hole's material boundary within the wall, m."""
        ends = [self.centre] if self.inner is None else [self.centre, self.inner]
        xs = [float(p[0]) for p in ends]
        grow = self.radius * math.sqrt(max(0.0, 1.0 - float(self.axis[0]) ** 2))
        return min(xs) - grow, max(xs) + grow

    def theta_extent(self, inner_radius: float) -> tuple[float, float]:
        """``(θ_min, θ_max)`` (rad, unwrapped around ``theta``) covered by the hole in the wall."""
        ends = [self.centre] if self.inner is None else [self.centre, self.inner]
        th = [self.theta + _wrap(math.atan2(p[2], p[1]) - self.theta) for p in ends]
        grow = self.radius / inner_radius
        return min(th) - grow, max(th) + grow


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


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
