"""``cyclopt export DESIGN.json --out DIR``: the printable scaffold, attachment plan and design sheet.

Units at this boundary: lengths in mm, angles in degrees, tensions in N on the
command line; the design and task files are SI (MODEL.md); the mesh files are in mm.
Exit status 2 on bad input or a violated export rule (the message names the rule).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NoReturn, Optional

import typer

__all__ = ["register"]


def _fail(msg: str) -> NoReturn:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export_cmd(
        design_file: Path = typer.Argument(..., help="design JSON (SI units, MODEL.md), one instrument"),
        out: Path = typer.Option(..., "--out", help="output folder (created)"),
        task: Optional[Path] = typer.Option(None, "--task", help="task-space file (.npz/.csv): tendon length "
                                            "range and peak tension over it"),
        instrument: Optional[str] = typer.Option(None, "--instrument", help="instrument of the task-space"),
        name: str = typer.Option("instrument", "--name", help="the instrument's name in labels and files"),
        wall_mm: float = typer.Option(1.5, "--wall-mm", help="wall thickness, mm"),
        hole_mm: float = typer.Option(1.0, "--hole-mm", help="feeding hole diameter, mm"),
        hole_axis: str = typer.Option("tendon", "--hole-axis", help="hole axes: tendon (at the home pose) or radial"),
        windows: str = typer.Option("auto", "--windows", help="auto (struts and windows) or none (closed tube)"),
        n_struts: int = typer.Option(6, "--struts", help="struts around the tube (auto windows)"),
        strut_mm: float = typer.Option(4.0, "--strut-mm", help="strut width, mm"),
        ring_mm: float = typer.Option(5.0, "--ring-mm", help="end ring width, mm"),
        band_mm: float = typer.Option(3.0, "--band-mm", help="solid margin around each hole before a window, mm"),
        min_edge_mm: float = typer.Option(1.0, "--min-edge-mm", help="rule: minimum hole edge distance, mm"),
        min_wall_mm: float = typer.Option(0.5, "--min-wall-mm", help="rule: the material's minimum wall, mm"),
        min_hole_mm: float = typer.Option(0.5, "--min-hole-mm", help="rule: the smallest printable hole, mm"),
        max_hole_angle_deg: float = typer.Option(70.0, "--max-hole-angle-deg",
                                                 help="rule: largest hole angle from the wall's normal, degrees"),
        max_tendon_mm: Optional[float] = typer.Option(None, "--max-tendon-mm", help="rule: longest tendon, mm"),
        max_tension_n: Optional[float] = typer.Option(None, "--max-tension-n",
                                                      help="rule: largest peak tension over the task, N"),
        report_violations: bool = typer.Option(False, "--report-violations",
                                               help="write the part even when a rule is violated (listed on the sheet)"),
        step: bool = typer.Option(False, "--step", help="also write STEP (needs the 'step' extra)"),
        pdf: bool = typer.Option(False, "--pdf", help="also print the sheet to PDF (needs chromium: make browser)"),
        case: Optional[str] = typer.Option(None, "--case", help="case name for the sheet's provenance"),
    ) -> None:
        """Export a design as a printable scaffold (3MF, STL in mm), hole labels, the overtube's
        attachment plan (SVG, CSV) and a one-page design sheet (HTML, SVG)."""
        from pydantic import ValidationError

        from ..design import DesignError, load_design
        from ..export import ExportError, ExportOptions, export_design

        try:
            design = load_design(design_file)
        except DesignError as exc:
            _fail(str(exc))
        try:
            options = ExportOptions(
                wall_thickness=wall_mm * 1e-3, hole_diameter=hole_mm * 1e-3, hole_axis=hole_axis, windows=windows,
                n_struts=n_struts, strut_width=strut_mm * 1e-3, ring_width=ring_mm * 1e-3, band_margin=band_mm * 1e-3,
                min_edge_distance=min_edge_mm * 1e-3, material_min_wall=min_wall_mm * 1e-3,
                min_hole_diameter=min_hole_mm * 1e-3, max_hole_angle=math.radians(max_hole_angle_deg),
                max_tendon_length=None if max_tendon_mm is None else max_tendon_mm * 1e-3,
                max_peak_tension=max_tension_n, on_violation="report" if report_violations else "error",
                step=step, pdf=pdf)
        except ValidationError as exc:
            err = exc.errors()[0]
            _fail(f"option {'.'.join(str(p) for p in err['loc'])}: {err['msg']}")
        track = None
        if task is not None:
            from .workspace import load_task_track

            track = load_task_track(task, instrument)
        provenance = {"design": str(design_file), "task": str(task) if task else "none",
                      "instrument": instrument or "", "case": case or ""}
        try:
            res = export_design({name: design}, out, options=options, provenance=provenance, task=track)
        except ExportError as exc:
            _fail(f"{design_file}: {exc}")
        for v in res.violations:
            typer.echo(f"warning: {v}", err=True)
        typer.echo(f"exported {design_file} to {out}/ ({len(res.holes)} holes, {len(res.layout.windows)} windows, "
                   f"{res.volume_mm3 / 1e3:.3f} cm³, {res.timings_s['total']:.2f} s)")
        for key in ("3mf", "stl", "sheet_html", "sheet_svg", "picture", "holes_csv"):
            typer.echo(f"  {key:<10} {res.files[key]}")
