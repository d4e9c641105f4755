"""Options of the export (scaffold geometry, material rules, limits) and its errors.

All lengths in m, angles in rad (SI inside, MODEL.md); the command line and the
files written use mm and degrees. Defaults are documented in ``docs/export.md``.

Examples
--------
>>> o = ExportOptions(hole_diameter=0.0012)
>>> round(o.hole_diameter * 1e3, 3)
1.2
>>> ExportOptions(wall_thickness=-1.0)
Traceback (most recent call last):
...
pydantic_core._pydantic_core.ValidationError: 1 validation error for ExportOptions
...
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..manufacturing import DEFAULT_RULES, ManufacturingRules

__all__ = ["ManufacturingRules", "ExportOptions", "WindowSpec", "ExportError", "ExportCheckError", "Violation"]

Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class WindowSpec(_Frozen):
    """One window cut through the scaffold wall: ``x`` in [x_start, x_end] (m, along
    the scaffold axis) and the angle θ in [theta_start, theta_end] (rad, MODEL.md's θ,
    from +y toward +z). Its sides are planes through the axis (a wedge)."""

    x_start: float
    x_end: float
    theta_start: float
    theta_end: float

    @model_validator(mode="after")
    def _order(self):
        if not self.x_start < self.x_end:
            raise ValueError(f"x_start = {self.x_start!r} m must be smaller than x_end = {self.x_end!r} m")
        if not 0 < self.theta_end - self.theta_start < 2 * math.pi:
            raise ValueError("theta_end − theta_start must lie in (0, 2π) rad")
        return self


class ExportOptions(_Frozen):
    """Geometry of the printed scaffold and the rules checked before export (SI units).

    The scaffold is a tube whose **outer** surface is the design's cylinder of
    radius R_s (the feeding points b_i lie on it; the tube fills the bowel); the
    wall spans radii [R_s − wall_thickness, R_s].
    """

    # The rules' numbers come from one place, cyclopt.manufacturing (the design space and the
    # standard fit read the same defaults there).
    wall_thickness: Pos = DEFAULT_RULES.wall_thickness
    hole_diameter: Pos = DEFAULT_RULES.hole_diameter
    hole_axis: Literal["tendon", "radial"] = "tendon"
    #: Solid end rings at x ∈ [0, ring_width] and [L_s − ring_width, L_s].
    ring_width: NonNeg = 5.0e-3
    #: "auto": windows in the bays between the end rings and the bands that carry the
    #: holes, split by ``n_struts`` axial struts; "none": a closed tube; or explicit windows.
    windows: Literal["auto", "none"] | tuple[WindowSpec, ...] = "auto"
    n_struts: Annotated[int, Field(ge=2, le=64)] = 6
    strut_width: Pos = 4.0e-3
    #: Solid material kept around each hole (along x) before a window starts (auto windows).
    band_margin: NonNeg = 3.0e-3
    #: Shorter bays stay solid (auto windows).
    min_window_length: Pos = 4.0e-3
    #: Angle of the first strut's centre (auto windows), rad.
    strut_phase: float = 0.0
    # -- rules ---------------------------------------------------------------
    min_edge_distance: NonNeg = DEFAULT_RULES.min_edge_distance
    material_min_wall: Pos = DEFAULT_RULES.material_min_wall
    min_hole_diameter: Pos = DEFAULT_RULES.min_hole_diameter
    max_hole_angle: Annotated[float, Field(gt=0, lt=math.pi / 2)] = DEFAULT_RULES.max_hole_angle
    max_tendon_length: Pos | None = None
    max_peak_tension: Pos | None = None
    #: "error": any violated rule raises ExportCheckError and nothing is written;
    #: "report": the files are written and the violations are listed in the sheet and result.
    on_violation: Literal["error", "report"] = "error"
    # -- tessellation and output ----------------------------------------------
    tube_segments: Annotated[int, Field(ge=16, le=4096)] = 256
    hole_segments: Annotated[int, Field(ge=8, le=512)] = 64
    render_segments: Annotated[int, Field(ge=16, le=1024)] = 96
    #: Tensions over an even subsample of the task: at most this many samples for 6 tendons
    #: (vectorised) and ``max_task_samples_lp`` for more (one LP a sample); lengths use every sample.
    max_task_samples: Annotated[int, Field(ge=1)] = 20000
    max_task_samples_lp: Annotated[int, Field(ge=1)] = 300
    step: bool = False
    pdf: bool = False

    @property
    def rules(self) -> ManufacturingRules:
        """The manufacturing rules of these options (for the design space, the standard fit and
        the bimanual hole spacing: :class:`cyclopt.manufacturing.ManufacturingRules`)."""
        return ManufacturingRules(**{k: getattr(self, k) for k in ManufacturingRules.model_fields})


class ExportError(ValueError):
    """The export cannot be done (bad input); the message names the field or file."""


class Violation(BaseModel):
    """One violated pre-export rule: ``rule`` (e.g. ``"hole-edge-distance"``) and a message."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    rule: str
    message: str

    def __str__(self) -> str:
        return f"[{self.rule}] {self.message}"


class ExportCheckError(ExportError):
    """One or more pre-export rules are violated; ``violations`` lists them, each naming its rule."""

    def __init__(self, violations):
        self.violations = tuple(violations)
        rules = sorted({v.rule for v in self.violations})
        super().__init__(f"export checks failed ({', '.join(rules)}):\n  " +
                         "\n  ".join(str(v) for v in self.violations))

    @property
    def rules(self) -> set[str]:
        return {v.rule for v in self.violations}
