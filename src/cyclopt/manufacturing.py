"""The manufacturing rules of the printed scaffold, as design constraints (base layer).

One place for the numbers that decide whether a design can be made: the hole
diameter, the wall thickness, the minimum distance of a hole's edge from the
tube's ends and from another hole, the material's minimum wall and the largest
hole angle. :class:`cyclopt.export.ExportOptions` takes its defaults from here
and hands them back as :meth:`ExportOptions.rules`; the design space
(:class:`cyclopt.problem.DesignSpace`, ``feed_x`` bounds), the standard fit
(:func:`cyclopt.workspace.place_standard`, ``x_front``) and the bimanual
problem (hole spacing) read them from here, so that the layers below
``export`` need not import it. SI units (m, rad).

The printable band
------------------
A feeding hole of radius r whose axis leans α from the wall's normal, through a
wall of thickness w, has edges (on the outer and the inner surface) at most
``r / cos α + w tan α`` from its centre b_i along the scaffold axis (the outer
edge is an ellipse of semi-axis r / cos α; the axis leaves the wall w tan α
further on). With α at most ``max_hole_angle`` (a hole more oblique breaks the
``hole-too-oblique`` rule anyway) a feeding point at least

    edge_margin = min_edge_distance + r / cos(max_hole_angle) + w tan(max_hole_angle)

inside either end of the tube keeps its hole's edges ``min_edge_distance``
inside, whatever the design's hole angles: the band ``[edge_margin,
L_s − edge_margin]`` is printable by construction (6.58 mm for the defaults:
1 mm hole, 1.5 mm wall, 1 mm edge distance, 70°). It is conservative: the
standard design's holes (15.9°) would need 1.95 mm.

Examples
--------
>>> rules = ManufacturingRules()
>>> round(rules.edge_margin * 1e3, 2), round(rules.hole_spacing * 1e3, 2)
(6.58, 2.0)
>>> [round(v * 1e3, 2) for v in rules.feed_band(0.10)]
[6.58, 93.42]
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ManufacturingRules", "DEFAULT_RULES"]

_Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
_NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class ManufacturingRules(BaseModel):
    """The rules a printable scaffold obeys (frozen; SI units).

    Parameters
    ----------
    wall_thickness : float
        m, the tube's wall (radii [R_s − wall, R_s]).
    hole_diameter : float
        m, every feeding hole's diameter.
    min_edge_distance : float
        m, the least distance of a hole's edge from an end of the tube, a window or another hole.
    material_min_wall : float
        m, the thinnest wall the material prints.
    min_hole_diameter : float
        m, the smallest hole it prints.
    max_hole_angle : float
        rad, the largest angle of a hole's axis from the wall's normal.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    wall_thickness: _Pos = 1.5e-3
    hole_diameter: _Pos = 1.0e-3
    min_edge_distance: _NonNeg = 1.0e-3
    material_min_wall: _Pos = 0.5e-3
    min_hole_diameter: _Pos = 0.5e-3
    max_hole_angle: Annotated[float, Field(gt=0, lt=math.pi / 2)] = math.radians(70.0)

    @property
    def edge_margin(self) -> float:
        """m: how far inside either end of the tube a feeding point must lie (module docstring)."""
        a = self.max_hole_angle
        r = self.hole_diameter / 2
        return self.min_edge_distance + r / math.cos(a) + self.wall_thickness * math.tan(a)

    @property
    def hole_spacing(self) -> float:
        """m: the least distance between two feeding points on the outer surface (centre to
        centre: one hole diameter plus the edge distance between their edges)."""
        return self.hole_diameter + self.min_edge_distance

    def feed_band(self, scaffold_length: float) -> tuple[float, float]:
        """``(lower, upper)`` m: the printable band of feeding x on a tube of length ``scaffold_length``.

        Raises
        ------
        ValueError
            When the tube is too short to hold a hole at all (the band is empty).
        """
        e = self.edge_margin
        if not scaffold_length > 2 * e:
            raise ValueError(f"scaffold length {scaffold_length * 1e3:.3g} mm leaves no printable band for the "
                             f"feeding holes: each needs {e * 1e3:.3g} mm from either end (manufacturing rules)")
        return e, scaffold_length - e


#: The default rules (ExportOptions' defaults; starting values for a laser-powder-bed steel part).
DEFAULT_RULES = ManufacturingRules()
