"""``cyclopt standard TASK``: fit the standard configuration (seed §IIc) to a task.

Units at this boundary: lengths in mm and angles in degrees on the command
line; the task file and the written design are SI (MODEL.md).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NoReturn, Optional

import numpy as np
import typer

from .. import defaults as D  # every verb's and every study's measurement defaults: one place

__all__ = ["register", "parse_range_mm"]



def _fail(msg: str) -> NoReturn:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def parse_range_mm(text: str, option: str) -> np.ndarray:
    """``"lo:hi:step"`` (mm) or ``"a,b,c"`` (mm) → values in m."""
    try:
        if ":" in text:
            lo, hi, st = (float(x) for x in text.split(":"))
            if not st > 0:
                _fail(f"{option}: step must be positive, got {st!r} mm")
            if hi < lo:
                _fail(f"{option}: inverted range {lo:g}:{hi:g} mm")
            vals = np.arange(lo, hi + 1e-9 * max(1.0, abs(hi)), st)
        else:
            vals = np.array([float(x) for x in text.split(",")])
    except ValueError:
        _fail(f"{option}: expected 'lo:hi:step' or 'a,b,c' in mm, got {text!r}")
    if vals.size == 0:
        _fail(f"{option}: empty grid {text!r}")
    return vals * 1e-3


def _grid(text: Optional[str], option: str, default_mm) -> Optional[np.ndarray]:
    """A fit grid in m: the studies' (``default_mm``) unless given; ``fine`` is fit_standard's own
    5 mm grid (None). The same default as the case study and ``cyclopt place``: one coverage figure."""
    if text is None:
        return np.asarray(default_mm, float) / 1000  # as defaults.standard_fit_options converts them
    if text.strip() == "fine":
        return None
    return parse_range_mm(text, option)


def register(app: typer.Typer) -> None:
    @app.command("standard")
    def standard_cmd(
        task: Path = typer.Argument(..., help="task-space file (.npz or .csv, SI, scaffold frame S)"),
        instrument: Optional[str] = typer.Option(None, "--instrument", help="instrument track (e.g. left)"),
        out: Optional[Path] = typer.Option(None, "--out", help="write the fitted design JSON (SI)"),
        scaffold_radius_mm: float = typer.Option(35.0, "--scaffold-radius-mm", help="R_s, mm"),
        scaffold_length_mm: float = typer.Option(D.SCAFFOLD_LENGTH_MM, "--scaffold-length-mm", help="L_s, mm"),
        tool_length_mm: float = typer.Option(D.TOOL_LENGTH_MM, "--tool-length-mm", help="L_tool, mm"),
        bend_at_mm: Optional[float] = typer.Option(None, "--bend-at-mm", help="bend a_L, mm (curved tool)"),
        bend_y_deg: float = typer.Option(0.0, "--bend-y-deg", help="ξ_y, degrees"),
        bend_z_deg: float = typer.Option(0.0, "--bend-z-deg", help="ξ_z, degrees"),
        t_min: float = typer.Option(D.TENSION_MIN_N, "--t-min", help="minimum tension, N"),
        t_max: float = typer.Option(D.TENSION_MAX_N, "--t-max", help="maximum tension, N"),
        l_att_mm: Optional[str] = typer.Option(None, "--l-att-mm", help="L_att grid 'lo:hi:step' or list, mm "
                                               "(default: the studies' and `cyclopt place`'s, "
                                               + ",".join(f"{v:g}" for v in D.STANDARD_L_ATT_MM)
                                               + "; 'fine': 10 mm to the attachment limit in 5 mm)"),
        l_entry_mm: Optional[str] = typer.Option(None, "--l-entry-mm", help="L_entry grid, mm (default: the "
                                                 "studies', " + ",".join(f"{v:g}" for v in D.STANDARD_L_ENTRY_MM)
                                                 + "; 'fine': 10 mm to L_s in 5 mm)"),
        x_front_mm: Optional[float] = typer.Option(None, "--x-front-mm", help="front feeding x, mm (default: the "
                                                   "printable band's distal end, L_s − 6.58 mm)"),
        weight_n: float = typer.Option(0.0, "--weight-n", help="weight on the tool (acts along −z), N"),
        weight_at_mm: Optional[float] = typer.Option(None, "--weight-at-mm", help="where it acts, mm "
                                                     "(default: half the tool length)"),
        loads: str = typer.Option("measured", help="coverage loads: measured or zero"),
        dexterous_deg: float = typer.Option(D.DEXTEROUS_YAW_DEG, "--dexterous-deg", help="dexterous set: yaw/pitch ± this, "
                                            "deg (the studies' default)"),
        angle_step_deg: float = typer.Option(D.ORIENTATION_STEP_DEG, "--angle-step-deg",
                                             help="orientation step, degrees"),
        step_mm: float = typer.Option(D.WORKSPACE_STEP_MM, "--step-mm", help="workspace grid step, mm"),
        measure: str = typer.Option("area", help="dexterous measure: area (plane x = task centroid) or volume"),
        method: str = typer.Option("numba", help="kernel: numba or numpy"),
        table: bool = typer.Option(False, "--table/--no-table", help="print every grid point"),
    ) -> None:
        """Fit the standard configuration: tip at the task centre with the task's mean
        yaw and pitch, then a grid search over L_att and L_entry for the best coverage,
        then the largest dexterous workspace. Prints the grid searched and the result."""
        from ..design import DesignError, save_design
        from ..statics import PointLoad
        from .. import workspace as W
        from .workspace import load_task_track

        if loads not in ("measured", "zero"):
            _fail(f"--loads must be 'measured' or 'zero', got {loads!r}")
        if measure not in ("area", "volume"):
            _fail(f"--measure must be 'area' or 'volume', got {measure!r}")
        if method not in W.WORKSPACE_METHODS:
            _fail(f"--method must be one of {', '.join(W.WORKSPACE_METHODS)}, got {method!r}")
        track = load_task_track(task, instrument)
        bend_at = None if bend_at_mm is None else bend_at_mm * 1e-3
        weights = None
        if weight_n:
            at = tool_length_mm * 0.5e-3 if weight_at_mm is None else weight_at_mm * 1e-3
            weights = PointLoad(force=(0.0, 0.0, -abs(weight_n)), at=at)
        try:
            fit = W.fit_standard(
                track, scaffold_radius=scaffold_radius_mm * 1e-3, scaffold_length=scaffold_length_mm * 1e-3,
                tool_length=tool_length_mm * 1e-3, bend_at=bend_at, bend_y=math.radians(bend_y_deg),
                bend_z=math.radians(bend_z_deg), t_min=t_min, t_max=t_max,
                l_att=_grid(l_att_mm, "--l-att-mm", D.STANDARD_L_ATT_MM),
                l_entry=_grid(l_entry_mm, "--l-entry-mm", D.STANDARD_L_ENTRY_MM),
                x_front=None if x_front_mm is None else x_front_mm * 1e-3, weights=weights, loads=loads,
                dexterous_range=math.radians(dexterous_deg), orientation_step=math.radians(angle_step_deg),
                workspace_step=step_mm * 1e-3, measure=measure, method=method,
            )
        except (W.GridError, DesignError, ValueError) as exc:
            _fail(f"{task}: {exc}")
        if table:
            typer.echo(fit.table_text())
        typer.echo(fit.summary())
        if fit.design is not None:
            from ..study.build import studied_area
            from ..study.config import WorkspaceConfig

            ws = WorkspaceConfig(step_mm=step_mm, yaw_deg=dexterous_deg, pitch_deg=dexterous_deg,
                                 orientation_step_deg=angle_step_deg)
            area = studied_area(fit.design, track, weights=(weights,) if weights else (), workspace=ws)
            typer.echo(f"  dexterous area as the studies measure it (results.json area_cm2): {area * 1e4:.3f} cm²")
        if out is not None:
            try:
                out.parent.mkdir(parents=True, exist_ok=True)
                save_design(fit.design, out)
            except OSError as exc:
                _fail(f"{out}: cannot write the design: {exc.strerror}")
            typer.echo(f"wrote {out}")
