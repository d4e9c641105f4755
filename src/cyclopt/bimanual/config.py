"""The ``[bimanual]`` table of a study configuration (units in the key names, SI inside).

For the lead to add to :class:`cyclopt.study.config.StudyConfig` as
``bimanual: BimanualConfig = BimanualConfig()``; :func:`cyclopt.bimanual.case.run_bimanual`
takes it.

Examples
--------
>>> cfg = BimanualConfig(overtube_radius_mm=2.5)
>>> cfg.options().overtube_radius
0.0025
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from .problem import BimanualOptions

__all__ = ["BimanualConfig"]


class BimanualConfig(BaseModel):
    """Both instruments in one scaffold (docs/bimanual.md); frozen, unknown keys are errors.

    Parameters
    ----------
    enabled : bool
        Run the compatibility table and the joint cases.
    joint_cases : list of str
        Case names (``[[cases]] name``) optimised jointly.
    max_evals : int
        Budget per joint case.
    overtube_radius_mm, instrument_radius_mm : float
        Capsule radii of the overtube and of the instrument past a curved tool's bend (assumptions).
    clearance_mm, tube_clearance_mm, min_hole_spacing_mm : float
        Tendon–tendon clearance, least gap to a tool's surface, least feeding-hole arc distance.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = True
    joint_cases: list[str] = Field(default_factory=lambda: ["double curvature, 70 mm"])
    max_evals: Annotated[int, Field(ge=1)] = 3000
    overtube_radius_mm: Annotated[float, Field(gt=0, lt=50)] = 2.0
    instrument_radius_mm: Annotated[float, Field(gt=0, lt=50)] = 1.4
    clearance_mm: Annotated[float, Field(ge=0, lt=100)] = 1.0
    tube_clearance_mm: Annotated[float, Field(ge=0, lt=100)] = 0.0
    min_hole_spacing_mm: Annotated[float, Field(ge=0, lt=100)] = 2.0

    def options(self) -> BimanualOptions:
        """The SI :class:`BimanualOptions`."""
        return BimanualOptions(overtube_radius=self.overtube_radius_mm / 1000.0,
                               instrument_radius=self.instrument_radius_mm / 1000.0,
                               clearance=self.clearance_mm / 1000.0, tube_clearance=self.tube_clearance_mm / 1000.0,
                               min_hole_spacing=self.min_hole_spacing_mm / 1000.0)
