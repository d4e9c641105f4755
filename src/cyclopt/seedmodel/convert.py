"""Conversion between the reference's design and our design JSON (``cyclopt.design``).

Frames: the reference's base frame has the scaffold at x ∈ [−L_s, 0]; ours (S) at
[0, L_s]: ``x_S = x + L_s``. The reference measures attachments about a tool
reference point; ours from the tool origin (p_i ≥ 0): ``p_i = a_x,i − origin_x`` with
``origin_x`` the tool-frame x of our origin (an explicit, reported parameter; the
conversions are exact inverses for the same ``origin_x``).

What does not carry over, reported in :attr:`Conversion.approximations`:

- the reference's attachments lie on the overtube surface at radius r_t; ours are on
  the axis: converted with radius 0;
- the bends: ours is ``R_y(ξ_y) R_z(ξ_z)``, the reference's ``R_z(γ_z) R_y(γ_y)``; the
  conversion keeps the distal direction in the tool frame (so the tip position is the
  same); with both angles non-zero the two rotations differ by a roll about the distal axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..design import Design
from .params import ReferenceParams
from .vector import ReferenceDesign

__all__ = ["Conversion", "to_design", "from_design", "params_for_design", "bend_ours_from_reference",
           "bend_reference_from_ours"]


@dataclass(frozen=True)
class Conversion:
    """A converted design and what the conversion changed.

    Attributes
    ----------
    design : Design or ReferenceDesign
    origin_x : float
        Tool-frame x (reference) of our tool origin, m.
    approximations : list of str
        What the target cannot represent and how it was replaced (empty: exact).
    """

    design: object
    origin_x: float
    approximations: list[str] = field(default_factory=list)


def bend_ours_from_reference(gamma_y: float, gamma_z: float) -> tuple[float, float]:
    """(ξ_y, ξ_z) with ``R_y(ξ_y) R_z(ξ_z) e_x = R_z(γ_z) R_y(γ_y) e_x``."""
    xi_z = math.asin(math.sin(gamma_z) * math.cos(gamma_y))
    xi_y = math.atan2(math.sin(gamma_y), math.cos(gamma_z) * math.cos(gamma_y))
    return xi_y, xi_z


def bend_reference_from_ours(xi_y: float, xi_z: float) -> tuple[float, float]:
    """(γ_y, γ_z) with ``R_z(γ_z) R_y(γ_y) e_x = R_y(ξ_y) R_z(ξ_z) e_x``."""
    gamma_y = math.asin(math.sin(xi_y) * math.cos(xi_z))
    gamma_z = math.atan2(math.sin(xi_z), math.cos(xi_y) * math.cos(xi_z))
    return gamma_y, gamma_z


def _roll_note(a: float, b: float) -> list[str]:
    if a != 0.0 and b != 0.0:
        return ["double bend: the distal direction is kept, but R_y(ξ_y)R_z(ξ_z) and R_z(γ_z)R_y(γ_y) "
                "differ by a roll about the distal axis"]
    return []


def to_design(rd: ReferenceDesign, params: ReferenceParams, origin_x: float | None = None) -> Conversion:
    """Our :class:`Design` for a reference design (attachments put on the axis).

    ``origin_x`` defaults to ``min a_x`` (the most proximal attachment at p = 0).

    Raises
    ------
    DesignError
        Where the geometry has no counterpart in ours (e.g. an attachment beyond the bend,
        a feeding point off the scaffold), naming the field.
    """
    ox = float(np.min(rd.a_x)) if origin_x is None else float(origin_x)
    tendons = [{"theta": float(e), "feed_x": float(b + params.length_scaffold), "attach": float(a - ox)}
               for e, a, b in zip(rd.e, rd.a_x, rd.B_x)]
    approx = []
    if params.radius_tool > 0:
        approx.append(f"attachments on the overtube surface (radius {params.radius_tool * 1e3:g} mm) moved to "
                      f"the axis (radius 0): our model has no off-axis attachments")
    if rd.curved:
        assert rd.bend is not None
        xi_y, xi_z = bend_ours_from_reference(rd.gamma_y, rd.gamma_z)
        dx = math.cos(rd.gamma_y) * math.cos(rd.gamma_z)
        bend_at = rd.bend - ox
        tool: dict[str, float | None] = {"length": bend_at + (rd.r_ee_x - rd.bend) / dx, "bend_at": bend_at,
                                         "bend_y": xi_y, "bend_z": xi_z}
        approx += _roll_note(rd.gamma_y, rd.gamma_z)
    else:
        tool = {"length": rd.r_ee_x - ox, "bend_at": None, "bend_y": 0.0, "bend_z": 0.0}
    d = Design.from_dict({"scaffold": {"radius": params.radius_scaffold, "length": params.length_scaffold},
                          "tendons": tendons, "tool": tool,
                          "tension": {"min": params.min_tension, "max": params.max_tension}},
                         source="reference design converted to ours")
    return Conversion(d, ox, approx)


def from_design(design: Design, origin_x: float | None = None) -> Conversion:
    """The reference design for one of ours (exact but for the bend's roll, see the module).

    ``origin_x`` defaults to ``−(min p + max p)/2`` (the attachments centred on the
    reference point, as the reference's ±20 mm ranges suggest).

    Raises
    ------
    ValueError
        Tendons 1-3 (or 4-6) not fed at one shared x, as the reference's vector requires.
    """
    p = design.attach
    ox = -(float(np.min(p)) + float(np.max(p))) / 2 if origin_x is None else float(origin_x)
    fx = design.feed_x
    if fx[0] != fx[1] or fx[0] != fx[2] or fx[3] != fx[4] or fx[3] != fx[5]:
        raise ValueError("design: the reference's design vector needs tendons 1-3 (and 4-6) fed at one shared x")
    L_s = design.scaffold.length
    tool = design.tool
    approx: list[str] = []
    if tool.curved:
        assert tool.bend_at is not None
        gy, gz = bend_reference_from_ours(tool.bend_y, tool.bend_z)
        bend = tool.bend_at + ox
        r_ee = bend + (tool.length - tool.bend_at) * math.cos(gy) * math.cos(gz)
        rd = ReferenceDesign(design.theta, p + ox, fx - L_s, r_ee, gy, gz, bend)
        approx += _roll_note(tool.bend_y, tool.bend_z)
    else:
        rd = ReferenceDesign(design.theta, p + ox, fx - L_s, tool.length + ox)
    return Conversion(rd, ox, approx)


def params_for_design(design: Design, forces=((0.0, 0.0, 0.0),), radius_tool: float = 1.75e-3) -> ReferenceParams:
    """Reference parameters matching one of our designs (scaffold, tendon count, tensions)."""
    return ReferenceParams(radius_tool=radius_tool, radius_scaffold=design.scaffold.radius,
                           length_scaffold=design.scaffold.length, num_tendons=design.n_tendons,
                           curved=design.tool.curved, min_tension=design.tension.min,
                           max_tension=design.tension.max,
                           forces=tuple(tuple(float(x) for x in f) for f in np.atleast_2d(forces)))
