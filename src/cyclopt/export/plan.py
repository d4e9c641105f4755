"""The overtube's attachment plan: where each tendon attaches, the bend, as SVG and a table.

Distances are measured along the overtube axis from the tool origin o
(MODEL.md: ``a_i = o + p_i d``); the files use mm and degrees.

Examples
--------
>>> from cyclopt import standard_design
>>> rows = plan_rows(standard_design())
>>> rows[0]["tendon"], rows[0]["attach_mm"]
(1, 60.0)
>>> svg = plan_svg(standard_design(), "tool")
>>> svg.startswith("<svg") and "60.00 mm" in svg
True
"""

from __future__ import annotations

import html
import math

import numpy as np

from ..design import Design
from ..kinematics import bend_rotation

__all__ = ["plan_rows", "plan_dict", "plan_csv", "plan_svg"]


def plan_rows(design: Design) -> list[dict]:
    """One row per tendon: ``tendon`` (1-based), ``attach_mm`` (from the tool origin),
    ``theta_deg`` and ``feed_x_mm`` (where it feeds on the scaffold)."""
    return [{"tendon": i + 1, "attach_mm": round(t.attach * 1e3, 6), "theta_deg": round(math.degrees(t.theta), 6),
             "feed_x_mm": round(t.feed_x * 1e3, 6)} for i, t in enumerate(design.tendons)]


def plan_dict(design: Design) -> dict:
    """The plan as a JSON-ready dict (mm, degrees)."""
    tool = design.tool
    return {
        "units": {"length": "mm", "angle": "deg"},
        "tool_length_mm": tool.length * 1e3,
        "bend_at_mm": None if tool.bend_at is None else tool.bend_at * 1e3,
        "bend_y_deg": math.degrees(tool.bend_y),
        "bend_z_deg": math.degrees(tool.bend_z),
        "attachments": plan_rows(design),
    }


def plan_csv(design: Design) -> str:
    """The tendon table as CSV (mm, degrees), with the bend in ``#`` comment lines."""
    tool = design.tool
    lines = [f"# tool_length_mm,{tool.length * 1e3:.6g}"]
    if tool.bend_at is not None:
        lines += [f"# bend_at_mm,{tool.bend_at * 1e3:.6g}", f"# bend_y_deg,{math.degrees(tool.bend_y):.6g}",
                  f"# bend_z_deg,{math.degrees(tool.bend_z):.6g}"]
    lines.append("tendon,attach_mm,theta_deg,feed_x_mm")
    lines += [f"{r['tendon']},{r['attach_mm']:.4f},{r['theta_deg']:.4f},{r['feed_x_mm']:.4f}" for r in plan_rows(design)]
    return "\n".join(lines) + "\n"


def _arrow_line(x0, x1, y, text):
    e = html.escape(text)
    line = (f'<line x1="{x0:.2f}" y1="{y:.2f}" x2="{x1:.2f}" y2="{y:.2f}" stroke="#333" stroke-width="0.8" '
            f'marker-start="url(#a0)" marker-end="url(#a1)"/>')
    if 5.5 * len(text) + 8 > abs(x1 - x0):  # too short to centre its text: start it at the line's start
        return line + f'<text x="{min(x0, x1) + 2:.2f}" y="{y - 3:.2f}" font-size="10">{e}</text>'
    return line + f'<text x="{(x0 + x1) / 2:.2f}" y="{y - 3:.2f}" font-size="10" text-anchor="middle">{e}</text>'


def plan_svg(design: Design, instrument: str = "instrument", *, scale: float = 5.0) -> str:
    """A dimensioned drawing of the overtube (top view x–y and side view x–z of the tool frame T).

    ``scale`` is pixels per mm. Attachment groups (tendons sharing a p_i) get one
    dimension line each from the tool origin; the bend gets its position and angles.
    """
    tool = design.tool
    L = tool.length * 1e3
    aL = tool.bend_at * 1e3 if tool.bend_at is not None else L  # straight: no bend, aL unused
    tip_dir = bend_rotation(tool) @ np.array([1.0, 0.0, 0.0])
    groups: dict[float, list[int]] = {}
    for i, t in enumerate(design.tendons):
        groups.setdefault(round(t.attach * 1e3, 3), []).append(i + 1)
    ml, mt = 40.0, 30.0
    n_dim = len(groups) + (1 if tool.curved else 0) + 1
    # room above/below each view's axis for the bent part (image y grows downward)
    rise = [(L - aL) * tip_dir[k] * scale if tool.curved else 0.0 for k in (1, 2)]
    above = [max(0.0, r) for r in rise]
    below = [max(0.0, -r) for r in rise]
    top_y = mt + 14 * n_dim + 30 + above[0]
    side_y = top_y + below[0] + 50 + above[1]
    notes_y = side_y + below[1] + 40
    width = ml + scale * max(L, aL + (L - aL) * max(tip_dir[0], 0.0) if tool.curved else L) + 120
    height = notes_y + 40
    X = lambda mm: ml + mm * scale  # noqa: E731
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
             f'viewBox="0 0 {width:.0f} {height:.0f}" font-family="sans-serif">',
             '<defs><marker id="a1" markerWidth="8" markerHeight="8" refX="7" refY="4" orient="auto">'
             '<path d="M0,1 L7,4 L0,7" fill="none" stroke="#333"/></marker>'
             '<marker id="a0" markerWidth="8" markerHeight="8" refX="1" refY="4" orient="auto">'
             '<path d="M8,1 L1,4 L8,7" fill="none" stroke="#333"/></marker></defs>',
             f'<text x="{ml}" y="16" font-size="12" font-weight="bold">Attachment plan: {html.escape(instrument)} '
             f'(distances along the overtube from the tool origin o, mm)</text>']
    # dimension lines, stacked above the top view
    y = mt + 8
    for p, tendons in sorted(groups.items()):
        parts.append(_arrow_line(X(0), X(p), y, f"{p:.2f} mm (tendon {', '.join(map(str, tendons))})"))
        y += 14
    if tool.curved:
        parts.append(_arrow_line(X(0), X(aL), y, f"bend at {aL:.2f} mm"))
        y += 14
    straight_end = aL if tool.curved else L
    if tool.curved:
        parts.append(_arrow_line(X(aL), X(aL + (L - aL) * tip_dir[0]), y,
                                 f"bend → tip {L - aL:.2f} mm"))
    else:
        parts.append(_arrow_line(X(0), X(L), y, f"tool length {L:.2f} mm"))
    for p in groups:
        parts.append(f'<line x1="{X(p):.2f}" y1="{mt:.2f}" x2="{X(p):.2f}" y2="{side_y + 10:.2f}" stroke="#bbb" '
                     f'stroke-dasharray="2,2" stroke-width="0.6"/>')
    for label, yc, k in (("top view (x–y of T)", top_y, 1), ("side view (x–z of T)", side_y, 2)):
        parts.append(f'<text x="4" y="{yc - 18 - above[k - 1]:.2f}" font-size="10" fill="#555">{label}</text>')
        parts.append(f'<line x1="{X(0):.2f}" y1="{yc:.2f}" x2="{X(straight_end):.2f}" y2="{yc:.2f}" stroke="#2a6fb0" '
                     f'stroke-width="4" stroke-linecap="round"/>')
        if tool.curved:
            # image y grows downward: the tool's +y / +z is drawn upward
            ex = X(aL + (L - aL) * tip_dir[0])
            ey = yc - (L - aL) * tip_dir[k] * scale
            parts.append(f'<line x1="{X(aL):.2f}" y1="{yc:.2f}" x2="{ex:.2f}" y2="{ey:.2f}" stroke="#2a6fb0" '
                         f'stroke-width="4" stroke-linecap="round"/>')
            parts.append(f'<circle cx="{X(aL):.2f}" cy="{yc:.2f}" r="4" fill="#fff" stroke="#c0392b" stroke-width="1.5"/>')
        parts.append(f'<circle cx="{X(0):.2f}" cy="{yc:.2f}" r="3" fill="#333"/>'
                     f'<text x="{X(0) - 4:.2f}" y="{yc + 16:.2f}" font-size="10">o</text>')
        for p, tendons in groups.items():
            parts.append(f'<circle cx="{X(p):.2f}" cy="{yc:.2f}" r="4.5" fill="#f39c12" stroke="#333"/>'
                         f'<text x="{X(p):.2f}" y="{yc + 18:.2f}" font-size="9" text-anchor="middle">'
                         f'{",".join(map(str, tendons))}</text>')
    notes = [f"tool length L_tool = {L:.2f} mm"]
    if tool.curved:
        notes.append(f"bend at a_L = {aL:.2f} mm; ξ_y = {math.degrees(tool.bend_y):.2f}°, "
                     f"ξ_z = {math.degrees(tool.bend_z):.2f}° (R_b = R_y(ξ_y) R_z(ξ_z))")
        notes.append(f"bend → tip {L - aL:.2f} mm along the tool (its dimension line shows the x projection)")
    else:
        notes.append("straight tool (no bend)")
    for j, text in enumerate(notes):
        parts.append(f'<text x="{ml}" y="{notes_y + 14 * j:.2f}" font-size="10">{html.escape(text)}</text>')
    parts.append("</svg>")
    return "\n".join(parts)
