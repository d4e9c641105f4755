"""From design to part: a printable scaffold, the overtube's attachment plan, a design sheet.

:func:`export_design` takes one or more instrument designs that share a
scaffold (``{"instrument": design}`` for one), checks the pre-export rules
(:mod:`cyclopt.export.checks`), and writes into ``out_dir``:

- ``scaffold.stl`` and ``scaffold.3mf``: the watertight part, **in millimetres**
  (3MF declares ``unit="millimeter"``; the STL header says ``units: mm``);
- ``holes.json`` / ``holes.csv``: every feeding hole's label (instrument:tendon),
  centre, axis, diameter;
- ``plan-<instrument>.svg`` / ``.csv`` / ``.json``: the attachment plan;
- ``scaffold.png``: a picture of the part; ``sheet.html`` (self-contained) and
  ``sheet.svg``: the design sheet;
- ``export.json``: the manifest (units, options, provenance, files, checks).

Needs the ``export`` extra (manifold3d, trimesh, networkx, lxml) and matplotlib
(the ``report`` extra) for the picture. Inside, SI units; the files use mm and degrees.

Examples
--------
>>> import tempfile
>>> from cyclopt import standard_design
>>> res = export_design({"tool": standard_design()}, tempfile.mkdtemp(),
...                     options=ExportOptions(tube_segments=64, hole_segments=16, render_segments=32))
>>> res.violations, sorted(res.files)[:3]
((), ['3mf', 'holes_csv', 'holes_json'])
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from .. import _json as strict_json
from .._atomic import atomic_path, atomic_write_bytes, atomic_write_text
from ..design import Design
from .checks import RULES, check_export
from .holes import Hole, holes_from_designs
from ..manufacturing import DEFAULT_RULES, ManufacturingRules
from .options import ExportCheckError, ExportError, ExportOptions, Violation, WindowSpec
from .plan import plan_csv, plan_dict, plan_svg
from .scaffold import Layout, analytic_volume, build_scaffold, mesh_mm, scaffold_layout
from .tendons import TendonStats, tendon_stats

__all__ = ["ManufacturingRules", "DEFAULT_RULES", "ExportOptions", "WindowSpec", "ExportError", "ExportCheckError",
           "Violation", "ExportResult",
           "RULES", "TendonStats", "export_design", "export_case", "check_designs", "slugify", "STL_HEADER"]

#: The binary STL's 80-byte header (STL has no unit field: this is where we declare it).
STL_HEADER = b"cyclopt scaffold; units: mm; frame: scaffold S (x = axis, distal)"


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_design` wrote.

    Attributes
    ----------
    out_dir : Path
    files : dict name → Path
        ``stl``, ``3mf``, ``holes_json``, ``holes_csv``, ``picture``, ``sheet_html``,
        ``sheet_svg``, ``manifest``, ``plan_svg:<instrument>``, ``plan_csv:<instrument>``,
        ``plan_json:<instrument>`` (and ``sheet_pdf`` when asked for; STEP is not implemented).
    holes : tuple of Hole
    violations : tuple of Violation
        Empty unless ``on_violation="report"`` let a violating part be written.
    volume_mm3, analytic_volume_mm3 : float
        The mesh's volume and the ideal part's (true circles).
    stats : dict instrument → TendonStats
    layout : Layout
    timings_s : dict
    preview_vertices : (V, 3), preview_faces : (F, 3)
        A coarse mesh of the part (``render_segments`` facets) in S, **in m**, for a 3-D
        view next to the workspace (e.g. plotly ``Mesh3d(x, y, z, i, j, k)``).
    """

    out_dir: Path
    files: dict
    holes: tuple
    violations: tuple
    volume_mm3: float
    analytic_volume_mm3: float
    stats: dict
    layout: Layout
    timings_s: dict = field(default_factory=dict)
    preview_vertices: np.ndarray | None = None
    preview_faces: np.ndarray | None = None

    @property
    def mesh(self) -> Path:
        """The 3MF part (mm)."""
        return self.files["3mf"]

    @property
    def sheet(self) -> Path:
        return self.files["sheet_html"]

    @property
    def picture(self) -> Path:
        return self.files["picture"]


def slugify(text: str) -> str:
    """A file-name-safe slug: ``"ESD left/knife"`` → ``"esd-left-knife"``."""
    s = re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-")
    return s or "design"


def _shared_scaffold(designs: Mapping[str, Design]):
    if not designs:
        raise ExportError("designs: no design given")
    names = list(designs)
    for n in names:
        if not isinstance(designs[n], Design):
            raise ExportError(f"designs[{n!r}]: expected a cyclopt.Design, got {type(designs[n]).__name__}")
    first = designs[names[0]].scaffold
    for n in names[1:]:
        s = designs[n].scaffold
        for f in ("radius", "length"):
            if getattr(s, f) != getattr(first, f):
                raise ExportError(f"designs[{n!r}].scaffold.{f} = {getattr(s, f)!r} m differs from "
                                  f"designs[{names[0]!r}].scaffold.{f} = {getattr(first, f)!r} m: instruments "
                                  f"exported together must share one scaffold")
    return first


def _tracks(designs: Mapping[str, Design], task):
    from ..data.taskspace import TaskSpace

    if task is None:
        return {n: None for n in designs}
    if isinstance(task, TaskSpace):
        if len(designs) == 1 and len(task.instruments) == 1:
            return {next(iter(designs)): task[task.instruments[0]]}
        missing = [n for n in designs if n not in task.instruments]
        if missing:
            raise ExportError(f"task: the task-space has instruments {task.instruments}, not {missing}: "
                              f"name the designs after them or pass a mapping instrument → track")
        return {n: task[n] for n in designs}
    if isinstance(task, Mapping):
        unknown = set(task) - set(designs)
        if unknown:
            raise ExportError(f"task: instruments {sorted(unknown)} have no design (designs: {list(designs)})")
        return {n: task.get(n) for n in designs}
    if len(designs) != 1:
        raise ExportError(f"task: one track given for {len(designs)} instruments {list(designs)}: "
                          f"pass a mapping instrument → track")
    return {next(iter(designs)): task}


def check_designs(designs: Mapping[str, Design], *, options: ExportOptions = ExportOptions(), task=None):
    """Run the pre-export checks only: ``(layout, holes, stats, violations)``.

    ``task`` is None, a :class:`~cyclopt.data.taskspace.Track` (one instrument), a
    mapping instrument → Track, or a :class:`~cyclopt.data.taskspace.TaskSpace` whose
    instruments are the designs' names (or one design and one instrument).
    """
    scaffold = _shared_scaffold(designs)
    holes = holes_from_designs(designs, options)
    layout = scaffold_layout(scaffold.radius, scaffold.length, holes, options)
    tracks = _tracks(designs, task)
    stats = {n: tendon_stats(designs[n], tracks[n], max_samples=options.max_task_samples,
                             max_samples_lp=options.max_task_samples_lp) for n in designs}
    if options.max_peak_tension is not None and all(t is None for t in tracks.values()):
        raise ExportError("options.max_peak_tension: the peak tension over a task needs a task (task=None given)")
    return layout, holes, stats, check_export(layout, holes, options, stats)


def _hole_records(holes: list[Hole]) -> list[dict]:
    return [{"label": h.label, "instrument": h.instrument, "tendon": h.tendon,
             "theta_deg": math.degrees(h.theta), "feed_x_mm": float(h.centre[0]) * 1e3,
             "centre_mm": [float(v) * 1e3 for v in h.centre], "axis": [float(v) for v in h.axis],
             "diameter_mm": 2e3 * h.radius, "angle_from_radial_deg": math.degrees(h.angle_from_radial),
             "depth_mm": h.depth * 1e3 if math.isfinite(h.depth) else None} for h in holes]


def _holes_csv(records: list[dict]) -> str:
    lines = ["label,instrument,tendon,theta_deg,feed_x_mm,centre_x_mm,centre_y_mm,centre_z_mm,axis_x,axis_y,axis_z,"
             "diameter_mm,angle_from_radial_deg"]
    for r in records:
        c, a = r["centre_mm"], r["axis"]
        lines.append(f"{r['label']},{r['instrument']},{r['tendon']},{r['theta_deg']:.4f},{r['feed_x_mm']:.4f},"
                     f"{c[0]:.4f},{c[1]:.4f},{c[2]:.4f},{a[0]:.6f},{a[1]:.6f},{a[2]:.6f},{r['diameter_mm']:.4f},"
                     f"{r['angle_from_radial_deg']:.3f}")
    return "\n".join(lines) + "\n"


def _rows(designs, holes, stats):
    by = {(h.instrument, h.tendon): h for h in holes}
    rows = []
    mm = lambda a, i: None if a is None else float(a[i]) * 1e3  # noqa: E731
    for n, d in designs.items():
        s = stats[n]
        for i, t in enumerate(d.tendons):
            h = by[(str(n), i + 1)]
            rows.append({"instrument": n, "tendon": i + 1, "theta_deg": math.degrees(t.theta),
                         "feed_x_mm": t.feed_x * 1e3, "attach_mm": t.attach * 1e3,
                         "hole_angle_deg": math.degrees(h.angle_from_radial),
                         "home_length_mm": mm(s.home_length, i), "length_min_mm": mm(s.length_min, i),
                         "length_max_mm": mm(s.length_max, i),
                         "peak_tension_N": None if s.peak_tension is None else float(s.peak_tension[i])})
    return rows


def _sheet_numbers(designs, layout, holes, stats, options, vol, ideal) -> list[tuple[str, str]]:
    """The sheet's (name, value) lines, mm / cm³ / degrees / N."""
    struts = f" ({options.n_struts} struts of {options.strut_width * 1e3:.1f} mm)" \
        if options.windows == "auto" and layout.windows else ""
    numbers = [("scaffold radius R_s (outer)", f"{layout.radius * 1e3:.2f} mm"),
               ("scaffold length L_s", f"{layout.length * 1e3:.2f} mm"),
               ("wall thickness", f"{layout.wall * 1e3:.2f} mm"),
               ("hole diameter", f"{options.hole_diameter * 1e3:.2f} mm ({options.hole_axis} axes)"),
               ("windows", f"{len(layout.windows)}{struts}"),
               ("part volume", f"{vol / 1e3:.3f} cm³ (mesh; ideal {ideal / 1e3:.3f} cm³)"),
               ("feeding holes", f"{len(holes)}")]
    for n, d in designs.items():
        t = d.tool
        numbers.append((f"{n}: tool", f"L_tool {t.length * 1e3:.2f} mm" + (
            f", bend at {t.bend_at * 1e3:.2f} mm, ξ_y {math.degrees(t.bend_y):.2f}°, ξ_z {math.degrees(t.bend_z):.2f}°"
            if t.curved else ", straight")))
        numbers.append((f"{n}: tension limits", f"{d.tension.min:g}–{d.tension.max:g} N"))
        s = stats[n]
        if s.n_task:
            numbers.append((f"{n}: task samples", f"{s.n_task} (lengths); {s.n_samples} used for tensions, "
                                                  f"{s.n_feasible} of them feasible"))
    return numbers


def _stl_bytes(mesh) -> bytes:
    data = bytearray(mesh.export(file_type="stl"))
    data[:80] = STL_HEADER.ljust(80, b" ")[:80]
    return bytes(data)


def _check_step_available() -> None:
    try:
        import build123d  # noqa: F401
    except ImportError:
        raise ExportError("STEP export needs the 'step' extra (build123d): pip install 'cyclopt[step]'; "
                          "or export without --step") from None
    raise ExportError("STEP export: build123d is installed, but the B-rep writer is not implemented yet "
                      "(the mesh files are the supported output)")


def export_design(designs: Mapping[str, Design], out_dir, *, options: ExportOptions = ExportOptions(),
                  provenance: dict | None = None, task=None, title: str | None = None) -> ExportResult:
    """Check and export one scaffold carrying the instruments of ``designs``.

    Parameters
    ----------
    designs : mapping instrument name → Design
        ``{"instrument": design}`` for one; every design must share scaffold radius and length.
    out_dir : path
        Created if missing; existing files of the same names are replaced atomically.
    options : ExportOptions
    provenance : dict, optional
        Shown on the sheet and stored in the manifest, e.g. ``{"task": ..., "case": ...,
        "commit": ...}``; ``commit`` is filled from git when missing.
    task : Track, mapping instrument → Track, or TaskSpace, optional
        For the tendon length range and peak tension over the task (and their checks).
    title : str, optional

    Returns
    -------
    ExportResult

    Raises
    ------
    ExportCheckError
        A rule is violated (with ``options.on_violation="error"``); nothing is written.
    ExportError
        Bad input (e.g. designs with different scaffolds), naming the field.
    """
    t_start = time.perf_counter()
    timings = {}
    layout, holes, stats, violations = check_designs(designs, options=options, task=task)
    timings["checks"] = time.perf_counter() - t_start
    if violations and options.on_violation == "error":
        raise ExportCheckError(violations)
    if options.step:  # before anything is written
        _check_step_available()
    if options.pdf:
        _chromium()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    prov = dict(provenance or {})
    if "commit" not in prov:
        from .._provenance import git_commit

        prov["commit"] = git_commit() or "unknown (no git)"
    t0 = time.perf_counter()
    solid = build_scaffold(layout, holes, options)
    mesh = mesh_mm(solid)
    timings["mesh"] = time.perf_counter() - t0
    if not mesh.is_watertight:
        raise ExportError("the scaffold mesh is not watertight (manifold3d returned an open mesh); please report this")
    files: dict[str, Path] = {}
    t0 = time.perf_counter()
    files["stl"] = atomic_write_bytes(out / "scaffold.stl", _stl_bytes(mesh))
    import trimesh

    files["3mf"] = atomic_write_bytes(out / "scaffold.3mf", trimesh.exchange.threemf.export_3MF(mesh))
    records = _hole_records(holes)
    files["holes_json"] = atomic_write_text(out / "holes.json", strict_json.dumps(
        {"units": {"length": "mm", "angle": "deg"}, "frame": "scaffold S (MODEL.md)",
         "centre": "the feeding point b_i, on the outer surface (radius R_s)",
         "axis": "unit, outward" + (" (tendon direction at the home pose)" if options.hole_axis == "tendon"
                                    else " (radial)"), "holes": records}, indent=2) + "\n")
    files["holes_csv"] = atomic_write_text(out / "holes.csv", _holes_csv(records))
    plans = {}
    for n, d in designs.items():
        slug = slugify(n)
        plans[n] = plan_svg(d, str(n))
        files[f"plan_svg:{n}"] = atomic_write_text(out / f"plan-{slug}.svg", plans[n] + "\n")
        files[f"plan_csv:{n}"] = atomic_write_text(out / f"plan-{slug}.csv", plan_csv(d))
        files[f"plan_json:{n}"] = atomic_write_text(out / f"plan-{slug}.json", strict_json.dumps(plan_dict(d), indent=2) + "\n")
    timings["files"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    from .render import render_png

    preview = mesh_mm(build_scaffold(layout, holes, options, segments=options.render_segments))
    picture = render_png(preview,
                         [(h.label, h.centre * 1e3 * [1.0, 1.06, 1.06]) for h in holes] if len(holes) <= 24 else [],
                         title=f"R_s {layout.radius * 1e3:.1f} mm, L_s {layout.length * 1e3:.1f} mm, wall "
                               f"{layout.wall * 1e3:.1f} mm, {len(holes)} feeding holes (labels: instrument:tendon)")
    files["picture"] = atomic_write_bytes(out / "scaffold.png", picture)
    timings["picture"] = time.perf_counter() - t0
    vol = float(mesh.volume)
    ideal = analytic_volume(layout, holes) * 1e9
    numbers = _sheet_numbers(designs, layout, holes, stats, options, vol, ideal)
    notes = ["Lengths in mm, angles in degrees; frame S of MODEL.md (x along the scaffold axis, distally).",
             "θ from +y toward +z; feed x along the scaffold; attach p along the overtube from the tool origin.",
             "Tendon length ranges are over all the task's samples, peak tensions (L1 distribution) over the "
             "feasible samples of those used for tensions; '–' without a task.",
             "The hole centre is b_i on the outer surface; its axis follows the tendon at the home pose "
             "(tool on the scaffold axis)." if options.hole_axis == "tendon" else "Hole axes are radial."]
    rel = {k: p.name for k, p in files.items()}
    rel["sheet_svg"] = "sheet.svg"
    content = {"title": title or f"CYCLOPS scaffold: {', '.join(map(str, designs))}", "numbers": numbers,
               "rows": _rows(designs, holes, stats), "provenance": prov,
               "violations": [str(v) for v in violations], "picture_png": picture, "plans": plans,
               "notes": notes, "files": rel}
    from .sheet import sheet_html, sheet_svg

    files["sheet_html"] = atomic_write_text(out / "sheet.html", sheet_html(content))
    files["sheet_svg"] = atomic_write_text(out / "sheet.svg", sheet_svg(content))
    if options.pdf:
        files["sheet_pdf"] = _print_pdf(files["sheet_html"], out / "sheet.pdf")
    timings["total"] = time.perf_counter() - t_start
    # A hole whose edge crosses an end of the tube (only with on_violation="report") is an open
    # slot, not a hole through the wall: it adds no handle to the part, so it is not counted as one.
    slots = [h.label for h in holes if h.inner is not None and _open_slot(h, layout)]
    manifest = {
        "units": {"mesh": "mm", "length": "mm", "angle": "deg", "tension": "N"},
        "instruments": list(map(str, designs)),
        "designs": {str(n): d.to_dict() for n, d in designs.items()},
        "designs_units": "SI (MODEL.md design JSON)",
        "options": json.loads(options.model_dump_json()), "options_units": "SI (m, rad)",
        "provenance": prov,
        "violations": [v.model_dump() for v in violations],
        "mesh": {"volume_mm3": vol, "analytic_volume_mm3": ideal, "watertight": bool(mesh.is_watertight),
                 "faces": int(len(mesh.faces)), "genus": int(solid.genus()),
                 "windows": len(layout.windows), "holes": len(holes) - len(slots), "open_slots": slots,
                 "genus_expected": 1 + len(holes) - len(slots) + len(layout.windows)},
        "files": {k: p.name for k, p in files.items()},
        "timings_s": timings,
    }
    files["manifest"] = atomic_write_text(out / "export.json", strict_json.dumps(manifest, indent=2) + "\n")
    return ExportResult(out_dir=out, files=files, holes=tuple(holes), violations=tuple(violations), volume_mm3=vol,
                        analytic_volume_mm3=ideal, stats=stats, layout=layout, timings_s=timings,
                        preview_vertices=preview.vertices * 1e-3, preview_faces=np.asarray(preview.faces))


def _open_slot(hole: Hole, layout: Layout) -> bool:
    lo, hi = hole.x_extent(layout.inner_radius)
    return lo < 0.0 or hi > layout.length


#: Where the sheet's PDF printer looks for chromium (Debian's package: ``make browser``).
CHROMIUM_CANDIDATES = ("chromium", "chromium-browser", "google-chrome")


def _chromium() -> str:
    import shutil

    for name in CHROMIUM_CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    raise ExportError(f"the PDF sheet needs chromium ({' or '.join(CHROMIUM_CANDIDATES)} on PATH; "
                      f"`make browser` installs Debian's); or export without --pdf")


def _print_pdf(html_path: Path, pdf_path: Path) -> Path:
    """Print the sheet with headless chromium (``--print-to-pdf``), atomically."""
    import subprocess

    exe = _chromium()
    with atomic_path(pdf_path, suffix=".pdf") as tmp:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-pdf-header-footer",
               f"--print-to-pdf={tmp}", html_path.resolve().as_uri()]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except subprocess.TimeoutExpired:
            raise ExportError(f"{exe}: printing {html_path} to PDF took over 120 s") from None
        if run.returncode != 0 or not tmp.exists() or tmp.stat().st_size == 0:
            raise ExportError(f"{exe} could not print {html_path} to PDF (exit {run.returncode}): "
                              f"{run.stderr.strip()[-400:]}")
    return pdf_path


def export_case(designs: Mapping[str, Design], out_dir, *, slug: str | None = None, task=None,
                provenance: dict | None = None, options: ExportOptions = ExportOptions(),
                title: str | None = None) -> ExportResult:
    """Export into ``out_dir/export/<slug>/`` (for ``make run``: ``out/export/<case>/``).

    Same as :func:`export_design`. ``slug`` (passed through :func:`slugify`) defaults to
    ``provenance["case"]``, else the instrument names. The result's ``mesh``, ``sheet``
    and ``picture`` give the paths the report links.
    """
    if slug is None:
        slug = (provenance or {}).get("case") or "-".join(map(str, designs))
    return export_design(designs, Path(out_dir) / "export" / slugify(slug), options=options,
                         provenance=provenance, task=task, title=title)
