"""``cyclopt export DESIGN.json --out DIR``: the printable scaffold, attachment plan and design sheet.

DESIGN.json is one instrument's design or a bimanual design (``hands``: one scaffold
carrying every hand's holes, one attachment plan per overtube). A design that breaks
a rule exits 2 naming the rule and by how much; ``--repair`` exports the nearest
printable design instead (feeding points moved inward) and says what it moved and,
with ``--task``, the coverage it costs.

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
        design_file: Path = typer.Argument(..., help="design JSON (SI units, MODEL.md): one instrument, or a "
                                           "bimanual design (hands) for one scaffold with every hand's holes"),
        out: Path = typer.Option(..., "--out", help="output folder (created)"),
        task: Optional[Path] = typer.Option(None, "--task", help="task-space file (.npz/.csv): tendon length "
                                            "range and peak tension over it"),
        instrument: Optional[str] = typer.Option(None, "--instrument", help="instrument of the task-space "
                                                 "(one-instrument design; a bimanual design uses its hands' names)"),
        name: str = typer.Option("instrument", "--name", help="the instrument's name in labels and files "
                                 "(one-instrument design)"),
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
        repair: bool = typer.Option(False, "--repair", help="export the nearest printable design: feeding points "
                                    "moved inward until every hole's edge is inside the tube (written to "
                                    "DIR/design-repaired.json; with --task, the coverage it costs)"),
        step: bool = typer.Option(False, "--step", help="also write STEP (needs the 'step' extra)"),
        pdf: bool = typer.Option(False, "--pdf", help="also print the sheet to PDF (needs chromium: make browser)"),
        case: Optional[str] = typer.Option(None, "--case", help="case name for the sheet's provenance"),
    ) -> None:
        """Export a design as a printable scaffold (3MF, STL in mm), hole labels, the overtube's
        attachment plan (SVG, CSV) and a one-page design sheet (HTML, SVG)."""
        from pydantic import ValidationError

        from ..bimanual.design import BimanualDesign, load_bimanual, save_bimanual
        from ..design import DesignError, save_design
        from ..export import ExportCheckError, ExportError, ExportOptions, export_design

        try:
            bim = load_bimanual(design_file, hand=name)
        except DesignError as exc:
            _fail(str(exc))
        bimanual = "hands" in _top_keys(design_file)
        designs = bim.designs()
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
        tracks = _tracks(task, instrument, designs, bimanual)
        moves: list = []
        if repair:
            from ..export.repair import repair_design

            try:
                repaired, moves = repair_design(designs, options)
            except ValueError as exc:
                _fail(f"{design_file}: --repair: {exc}")
            if moves:
                for m in moves:
                    typer.echo(f"repair: {m}")
                if tracks is not None:
                    for hand in designs:
                        if tracks.get(hand) is not None and any(m.instrument == hand for m in moves):
                            before, after = _coverage(designs[hand], tracks[hand]), _coverage(repaired[hand],
                                                                                              tracks[hand])
                            typer.echo(f"repair: {hand}: task coverage {before:.2f} % → {after:.2f} % "
                                       f"({after - before:+.2f} points)")
                designs = repaired
            else:
                typer.echo("repair: nothing to move (every hole's edge is inside the tube)")
        provenance = {"design": str(design_file), "task": str(task) if task else "none",
                      "instrument": instrument or "", "case": case or ""}
        if moves:
            provenance["repaired"] = "; ".join(map(str, moves))
        try:
            res = export_design(designs, out, options=options, provenance=provenance, task=tracks)
        except ExportCheckError as exc:
            hint = ""
            if "hole-outside-tube" in exc.rules and not repair:
                hint = ("\n  --repair exports the nearest printable design (the feeding points moved inward)")
            _fail(f"{design_file}: {exc}{hint}")
        except ExportError as exc:
            _fail(f"{design_file}: {exc}")
        if moves:
            target = out / "design-repaired.json"
            if bimanual:
                save_bimanual(BimanualDesign(bim.scaffold, designs, bim.overtube_radius, bim.instrument_radius),
                              target)
            else:
                save_design(designs[name], target)
            typer.echo(f"  repaired   {target}")
        for v in res.violations:
            typer.echo(f"warning: {v}", err=True)
        typer.echo(f"exported {design_file} to {out}/ ({len(res.holes)} holes, {len(res.layout.windows)} windows, "
                   f"{res.volume_mm3 / 1e3:.3f} cm³, {res.timings_s['total']:.2f} s)")
        keys = ["3mf", "stl", "sheet_html", "sheet_svg", "picture", "holes_csv"] + [f"plan_svg:{h}" for h in designs]
        for key in keys:
            typer.echo(f"  {key:<10} {res.files[key]}")


def _top_keys(path: Path) -> set:
    """The design JSON's top-level keys (it parsed already: load_bimanual read it)."""
    import json

    data = json.loads(path.read_text())
    return set(data) if isinstance(data, dict) else set()


def _tracks(task: Optional[Path], instrument: Optional[str], designs: dict, bimanual: bool):
    """The task's track per design (None without --task): the --instrument's track for one
    instrument, each hand's own track for a bimanual design."""
    if task is None:
        return None
    from .workspace import load_task_track

    if not bimanual:
        (hand,) = designs
        return {hand: load_task_track(task, instrument)}
    if instrument is not None:
        _fail("--instrument: a bimanual design takes each hand's track from the task-space (its hands' names)")
    return {hand: load_task_track(task, hand) for hand in designs}


def _coverage(design, track) -> float:
    """Task coverage, % (the seed's measure; every sample with its own load)."""
    from ..workspace import task_coverage

    return float(task_coverage(design, track, check_frame=False).percent)
