"""The printable scaffold: a tube with end rings, struts/windows and feeding holes.

The solid is built with manifold3d's booleans (``tube − windows − holes``), never
with hand-written mesh code, then handed to trimesh for checks and file I/O.
Inside this module lengths are in m in the scaffold frame S; :func:`mesh_mm`
gives the trimesh in millimetres, the unit of the files.

Examples
--------
>>> from cyclopt import standard_design
>>> from cyclopt.export.options import ExportOptions
>>> from cyclopt.export.holes import holes_from_designs
>>> d, o = standard_design(), ExportOptions(tube_segments=64, hole_segments=16)
>>> holes = holes_from_designs({"tool": d}, o)
>>> layout = scaffold_layout(d.scaffold.radius, d.scaffold.length, holes, o)
>>> solid = build_scaffold(layout, holes, o)
>>> mesh_mm(solid).is_watertight
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .holes import Hole, perpendicular_basis
from .options import ExportError, ExportOptions, WindowSpec

__all__ = ["Layout", "scaffold_layout", "build_scaffold", "mesh_mm", "analytic_volume",
           "S_FROM_BUILD", "BUILD_FROM_S"]

# manifold3d extrudes along z; we build with the scaffold axis along z:
# build (X, Y, Z) = S (y, z, x). A cyclic permutation: a proper rotation.
BUILD_FROM_S = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
S_FROM_BUILD = BUILD_FROM_S.T


@dataclass(frozen=True)
class Layout:
    """The tube and its windows (m, rad).

    Attributes
    ----------
    radius, length, wall : float
        Outer radius R_s, length L_s, wall thickness.
    windows : tuple of WindowSpec
    bands : tuple of (x_start, x_end)
        Solid circumferential bands (end rings and the bands carrying holes).
    """

    radius: float
    length: float
    wall: float
    windows: tuple[WindowSpec, ...]
    bands: tuple[tuple[float, float], ...]

    @property
    def inner_radius(self) -> float:
        return self.radius - self.wall


def _merge(intervals):
    out = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def scaffold_layout(radius: float, length: float, holes: list[Hole], options: ExportOptions) -> Layout:
    """Where the windows go. ``"auto"``: solid end rings, a solid band around every
    hole (its x-extent ± ``band_margin``), and in each remaining bay at least
    ``min_window_length`` long, ``n_struts`` windows between struts of arc width
    ``strut_width`` (at the outer surface)."""
    wall = options.wall_thickness
    rw = options.ring_width
    bands = [(0.0, min(rw, length)), (max(0.0, length - rw), length)]
    for h in holes:
        lo, hi = h.x_extent(radius - wall) if h.inner is not None else (h.centre[0], h.centre[0])
        bands.append((max(0.0, lo - options.band_margin), min(length, hi + options.band_margin)))
    bands = _merge(bands)
    if options.windows == "none":
        return Layout(radius, length, wall, (), tuple(bands))
    if options.windows != "auto":
        return Layout(radius, length, wall, tuple(options.windows), tuple(bands))
    n = options.n_struts
    pitch = 2 * math.pi / n
    gap = pitch - options.strut_width / radius
    if gap <= 0:
        raise ExportError(f"options: {n} struts of strut_width {options.strut_width * 1e3:.3g} mm fill the "
                          f"circumference 2π·{radius * 1e3:.3g} mm: no room for windows (use windows='none')")
    windows = []
    for (_, a), (b, _) in zip(bands[:-1], bands[1:]):
        if b - a < options.min_window_length:
            continue
        for k in range(n):
            c = options.strut_phase + (k + 0.5) * pitch
            windows.append(WindowSpec(x_start=a, x_end=b, theta_start=c - gap / 2, theta_end=c + gap / 2))
    return Layout(radius, length, wall, tuple(windows), tuple(bands))


def _transform(R_build: np.ndarray, t_build: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.hstack([R_build, t_build[:, None]]))


def _hole_solid(hole: Hole, layout: Layout, options: ExportOptions):
    """A cylinder along the hole's axis that pierces the wall and ends clear of it."""
    import manifold3d as m3d

    r = hole.radius
    u = hole.axis
    tan_a = math.tan(min(hole.angle_from_radial, math.radians(85.0)))
    extra = r * tan_a + r + 0.5 * layout.wall
    depth = hole.depth if math.isfinite(hole.depth) else 2 * layout.wall
    start = hole.centre - (depth + extra) * u  # inside the bore
    height = depth + 2 * extra
    e1, e2 = perpendicular_basis(u)  # a right-handed frame with z along u
    R_local_to_S = np.stack([e1, e2, u], axis=1)
    cyl = m3d.Manifold.cylinder(height, r, r, options.hole_segments)
    return cyl.transform(_transform(BUILD_FROM_S @ R_local_to_S, BUILD_FROM_S @ start))


def _window_solid(w: WindowSpec, layout: Layout):
    import manifold3d as m3d

    span = w.theta_end - w.theta_start
    k = max(2, int(math.ceil(span / math.radians(5.0))))
    rr = 1.5 * layout.radius / math.cos(span / k / 2)  # chords stay outside the tube
    angles = np.linspace(w.theta_start, w.theta_end, k + 1)
    pts = [(0.0, 0.0)] + [(rr * math.cos(a), rr * math.sin(a)) for a in angles]
    cs = m3d.CrossSection([np.array(pts)])
    solid = m3d.Manifold.extrude(cs, w.x_end - w.x_start)
    # build X, Y = S y, z already; the extrusion's z is S x.
    return solid.translate((0.0, 0.0, w.x_start))


def build_scaffold(layout: Layout, holes: list[Hole], options: ExportOptions, *, segments: int | None = None,
                   with_holes: bool = True):
    """The scaffold solid, a ``manifold3d.Manifold`` in the build frame (m).

    Parameters
    ----------
    layout : Layout
    holes : list of Hole
    options : ExportOptions
    segments : int, optional
        Facets around the tube (default ``options.tube_segments``).
    with_holes : bool
        False gives the tube with its windows only (for checks and tests).
    """
    import manifold3d as m3d

    n = segments or options.tube_segments
    R, L = layout.radius, layout.length
    outer = m3d.Manifold.cylinder(L, R, R, n)
    bore = m3d.Manifold.cylinder(L + 2 * layout.wall, layout.inner_radius, layout.inner_radius, n)
    cutters = [bore.translate((0.0, 0.0, -layout.wall))]
    cutters += [_window_solid(w, layout) for w in layout.windows]
    if with_holes:
        cutters += [_hole_solid(h, layout, options) for h in holes]
    solid = m3d.Manifold.batch_boolean([outer, *cutters], m3d.OpType.Subtract)
    if solid.status() != m3d.Error.NoError:
        raise RuntimeError(f"manifold3d boolean failed: {solid.status()}")
    return solid


def mesh_mm(solid):
    """The solid as a ``trimesh.Trimesh`` in the scaffold frame S, in millimetres."""
    import trimesh

    mesh = solid.to_mesh64()
    v = np.asarray(mesh.vert_properties)[:, :3] @ S_FROM_BUILD.T * 1e3
    return trimesh.Trimesh(v, np.asarray(mesh.tri_verts, dtype=np.int64), process=True)


def analytic_volume(layout: Layout, holes: list[Hole] | None = None) -> float:
    """Volume of the ideal part (true circles), m³: tube − windows − holes, each hole
    ``π r² · depth`` (exact for a flat wall; the wall's curvature is neglected).
    Assumes the windows and holes do not overlap each other (the checks ensure it)."""
    R, r = layout.radius, layout.inner_radius
    v = math.pi * (R**2 - r**2) * layout.length
    for w in layout.windows:
        x0, x1 = max(0.0, w.x_start), min(layout.length, w.x_end)
        if x1 > x0:
            v -= 0.5 * (w.theta_end - w.theta_start) * (R**2 - r**2) * (x1 - x0)
    for h in holes or ():
        v -= math.pi * h.radius**2 * h.depth
    return v
