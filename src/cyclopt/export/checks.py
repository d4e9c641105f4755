"""Rules checked before a scaffold is exported; each violation names its rule.

Rules (see ``docs/export.md``):

- ``wall-too-thin``: wall, end rings or struts thinner than ``material_min_wall``;
- ``hole-too-small``: hole diameter below ``min_hole_diameter``;
- ``hole-too-oblique``: a hole's axis more than ``max_hole_angle`` from the wall's
  normal (or never reaching the inner surface);
- ``hole-outside-tube``: a hole's edge closer than ``min_edge_distance`` to an end of the tube;
- ``hole-edge-distance``: two holes closer than ``min_edge_distance`` within the wall (the
  distance between the stretches of their axes that their edges span, minus both radii:
  a lower bound on the gap);
- ``hole-in-window``: a hole within ``min_edge_distance`` of a window (through a strut's edge or a window);
- ``tendon-too-long``: a tendon longer than ``max_tendon_length`` (over the task, else at home);
- ``tension-over-limit``: a peak tension over the task above ``max_peak_tension``.

Examples
--------
>>> from cyclopt import standard_design
>>> from cyclopt.export.options import ExportOptions
>>> from cyclopt.export.holes import holes_from_designs
>>> from cyclopt.export.scaffold import scaffold_layout
>>> d, o = standard_design(), ExportOptions()
>>> holes = holes_from_designs({"tool": d}, o)
>>> layout = scaffold_layout(d.scaffold.radius, d.scaffold.length, holes, o)
>>> check_export(layout, holes, o, {})
[]
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from ..problem.constraints import segment_distances
from .holes import Hole
from .options import ExportOptions, Violation
from .scaffold import Layout
from .tendons import TendonStats

__all__ = ["check_export", "RULES"]

RULES = ("wall-too-thin", "hole-too-small", "hole-too-oblique", "hole-outside-tube", "hole-edge-distance",
         "hole-in-window", "tendon-too-long", "tension-over-limit")


def _mm(v: float) -> str:
    return f"{v * 1e3:.3g} mm"


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi




def check_export(layout: Layout, holes: list[Hole], options: ExportOptions,
                 stats: Mapping[str, TendonStats]) -> list[Violation]:
    """All violated rules (empty when the part can be printed as designed).

    Parameters
    ----------
    layout : Layout
    holes : list of Hole
    options : ExportOptions
    stats : mapping instrument → TendonStats
    """
    o = options
    out: list[Violation] = []
    add = lambda rule, msg: out.append(Violation(rule=rule, message=msg))  # noqa: E731
    # -- material -------------------------------------------------------------
    if o.wall_thickness < o.material_min_wall:
        add("wall-too-thin", f"wall_thickness {_mm(o.wall_thickness)} < material_min_wall {_mm(o.material_min_wall)}")
    if o.wall_thickness >= layout.radius:
        add("wall-too-thin", f"wall_thickness {_mm(o.wall_thickness)} ≥ scaffold radius {_mm(layout.radius)}: no bore")
    if layout.windows:
        if 0 < o.ring_width < o.material_min_wall:
            add("wall-too-thin", f"ring_width {_mm(o.ring_width)} < material_min_wall {_mm(o.material_min_wall)}")
        ws = sorted(layout.windows, key=lambda w: (w.x_start, w.theta_start))
        for k, wa in enumerate(ws):
            for wb in ws[k + 1:]:
                if min(wa.x_end, wb.x_end) <= max(wa.x_start, wb.x_start):
                    continue
                gap = _wrap(wb.theta_start - wa.theta_end) % (2 * math.pi)
                gap = min(gap, _wrap(wa.theta_start - wb.theta_end) % (2 * math.pi))
                if gap * layout.inner_radius < o.material_min_wall:
                    add("wall-too-thin", f"the strut between windows at θ {math.degrees(wa.theta_end):.1f}° and "
                        f"{math.degrees(wb.theta_start):.1f}° is {_mm(gap * layout.inner_radius)} wide at the bore "
                        f"< material_min_wall {_mm(o.material_min_wall)}")
    if o.hole_diameter < o.min_hole_diameter:
        add("hole-too-small", f"hole_diameter {_mm(o.hole_diameter)} < min_hole_diameter {_mm(o.min_hole_diameter)}")
    # -- each hole ------------------------------------------------------------
    e = o.min_edge_distance
    for h in holes:
        if h.inner is None or h.angle_from_radial > o.max_hole_angle:
            add("hole-too-oblique", f"hole {h.label}: axis {math.degrees(h.angle_from_radial):.1f}° from the wall's "
                f"normal > max_hole_angle {math.degrees(o.max_hole_angle):.1f}°"
                + ("" if h.inner is not None else " (it never reaches the inner surface)"))
            continue
        lo, hi = h.x_extent(layout.inner_radius)
        if lo < e or hi > layout.length - e:
            excess = max(e - lo, hi - (layout.length - e))
            add("hole-outside-tube", f"hole {h.label}: spans x {lo * 1e3:.2f}..{hi * 1e3:.2f} mm; its edge must stay "
                f"{_mm(e)} inside the tube x ∈ [0, {layout.length * 1e3:.2f}] mm ({excess * 1e3:.2f} mm too far "
                f"{'proximal' if e - lo >= hi - (layout.length - e) else 'distal'}"
                + (", an open slot in the tube's end" if lo < 0 or hi > layout.length else "") + ")")
        t0, t1 = h.theta_extent(layout.inner_radius)
        margin_th = e / layout.inner_radius  # the edge distance as an arc at the bore (the smaller radius)
        for w in layout.windows:
            if lo - e >= w.x_end or hi + e <= w.x_start:
                continue
            # angular overlap on the circle
            c_w = 0.5 * (w.theta_start + w.theta_end)
            half_w = 0.5 * (w.theta_end - w.theta_start) + margin_th
            c_h, half_h = 0.5 * (t0 + t1), 0.5 * (t1 - t0)
            if abs(_wrap(c_h - c_w)) < half_w + half_h:
                add("hole-in-window", f"hole {h.label} (θ {math.degrees(h.theta):.1f}°, x {h.centre[0] * 1e3:.2f} mm) "
                    f"is within {_mm(e)} of the window x {w.x_start * 1e3:.2f}..{w.x_end * 1e3:.2f} mm, "
                    f"θ {math.degrees(w.theta_start):.1f}..{math.degrees(w.theta_end):.1f}°")
                break
    # -- pairs of holes -------------------------------------------------------
    good = [h for h in holes if h.inner is not None]
    segments = [h.wall_segment(layout.inner_radius) for h in good]
    for i, a in enumerate(good):
        for j in range(i + 1, len(good)):
            b = good[j]
            # a lower bound: every point of a hole's wall is within its radius of its segment
            d = float(segment_distances(*segments[i], *segments[j])) - a.radius - b.radius
            if d < e:
                add("hole-edge-distance", f"holes {a.label} and {b.label}: edges {_mm(max(d, 0.0))} apart"
                    + (" (they overlap)" if d < 0 else "") + f" < min_edge_distance {_mm(e)}")
    # -- tendons over the task -----------------------------------------------
    for name, s in stats.items():
        if o.max_tendon_length is not None:
            longest = s.length_max if s.length_max is not None else s.home_length
            where = "over the task" if s.length_max is not None else "at the home pose"
            for t in np.flatnonzero(longest > o.max_tendon_length):
                add("tendon-too-long", f"tendon {name}:{t + 1}: {_mm(float(longest[t]))} {where} > "
                    f"max_tendon_length {_mm(o.max_tendon_length)}")
        if o.max_peak_tension is not None and s.peak_tension is not None:
            for t in np.flatnonzero(np.nan_to_num(s.peak_tension, nan=-np.inf) > o.max_peak_tension):
                add("tension-over-limit", f"tendon {name}:{t + 1}: peak tension {s.peak_tension[t]:.3g} N over the "
                    f"task > max_peak_tension {o.max_peak_tension:.3g} N")
    return out
