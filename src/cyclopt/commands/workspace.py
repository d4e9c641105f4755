"""``cyclopt workspace DESIGN.json``: workspace volume, cross-section area and task coverage.

Units at this boundary: lengths in mm, angles in degrees, forces in N, torques
in N·mm on the command line; the design and task files are SI (MODEL.md).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NoReturn, Optional

import numpy as np
import typer

from .. import defaults as D  # every verb's and every study's measurement defaults: one place

__all__ = ["register", "parse_triple", "build_wrenches", "load_task_track"]


KINDS = ("dexterous", "maximal", "constant", "reachable")
LOADS = ("zero", "constant", "box", "task")
REGIONS = ("reach", "scaffold", "front", "plane")


def _fail(msg: str) -> NoReturn:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def parse_triple(text: str, option: str, n: int = 3) -> np.ndarray:
    """``"1,2,3"`` → array; a clear error naming the option otherwise."""
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        _fail(f"{option}: expected {n} comma-separated numbers, got {text!r}")
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        _fail(f"{option}: expected {n} finite comma-separated numbers, got {text!r}")
    return np.array(vals)


def load_task_track(path: Path, instrument: Optional[str]):
    """Read a task-space file (.npz / .csv) and pick the instrument's track; errors → exit 2."""
    from ..data.taskspace import read_taskspace
    from ..workspace import task_track

    try:
        ts = read_taskspace(path)
    except FileNotFoundError:
        _fail(f"{path}: no such task-space file")
    except ValueError as exc:  # DataFormatError is a ValueError naming the file
        _fail(str(exc))
    frame = str(ts.meta.get("frame", "S"))
    if frame.startswith("recording"):  # as `ingest --jigsaws` without --place writes it
        _fail(f"{path}: the task-space is in its recording's frame, not the scaffold frame S ({frame}); "
              f"place it first: `cyclopt place {path} --out placed.npz`")
    try:
        return task_track(ts, instrument)
    except (KeyError, ValueError) as exc:
        _fail(f"{path}: {exc.args[0] if exc.args else exc}")


def read_orientations(path: Path) -> np.ndarray:
    """An explicit orientation list: ``.npy`` of ``(K, 3, 3)`` rotations, or text with one
    ``yaw_deg, pitch_deg[, roll_deg]`` per line (``#`` comments), MODEL.md's angles."""
    from ..rotations import check_rotations, matrix_from_yaw_pitch_roll

    if path.suffix.lower() == ".npy":
        try:
            R = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            _fail(f"{path}: cannot read orientations: {exc}")
        if R.ndim != 3 or R.shape[1:] != (3, 3) or R.shape[0] == 0:
            _fail(f"{path}: expected a (K, 3, 3) array of rotations, got shape {R.shape}")
        try:
            return check_rotations(R, str(path))
        except ValueError as exc:
            _fail(str(exc))
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        _fail(f"{path}: cannot read orientations: {exc.strerror}")
    ypr = []
    for i, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        try:
            vals = [float(x) for x in text.replace(";", ",").split(",")]
        except ValueError:
            _fail(f"{path}, line {i}: expected 'yaw_deg, pitch_deg[, roll_deg]', got {line!r}")
        if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
            _fail(f"{path}, line {i}: expected 2 or 3 finite angles in degrees, got {line!r}")
        if max(abs(v) for v in vals) > 180:
            _fail(f"{path}, line {i}: angle beyond ±180°: angles are in degrees")
        ypr.append(vals + [0.0] * (3 - len(vals)))
    if not ypr:
        _fail(f"{path}: no orientations in the file")
    return matrix_from_yaw_pitch_roll(np.radians(ypr))


def build_wrenches(load: str, force_n: Optional[str], torque_nmm: Optional[str], box_n: Optional[str],
                   weight_n: float, weight_at_mm: Optional[float], design, track):
    """The WrenchSet the options describe (SI inside)."""
    from ..statics import PointLoad
    from ..workspace import WrenchSet

    weights: tuple[PointLoad, ...] = ()
    if weight_n:
        at = design.tool.length / 2 if weight_at_mm is None else weight_at_mm * 1e-3
        weights = (PointLoad(force=(0.0, 0.0, -abs(weight_n)), at=at),)
    if load == "zero":
        return WrenchSet.zero().with_weights(weights)
    if load == "constant":
        f = parse_triple(force_n, "--force-n") if force_n else np.zeros(3)
        t = parse_triple(torque_nmm, "--torque-nmm") * 1e-3 if torque_nmm else np.zeros(3)
        return WrenchSet.constant(f, t, weights)
    if load == "box":
        if not box_n:
            _fail("--load box needs --force-box-n 'fx_lo,fy_lo,fz_lo,fx_hi,fy_hi,fz_hi' (N)")
        b = parse_triple(box_n, "--force-box-n", 6)
        return WrenchSet.box(b[:3], b[3:], weights=weights)
    if track is None:
        _fail("--load task needs --task TASK")
    return WrenchSet.samples(track.forces, track.torques, weights)


def register(app: typer.Typer) -> None:
    @app.command("workspace")
    def workspace_cmd(
        design_file: Path = typer.Argument(..., help="design JSON (SI units, MODEL.md)"),
        kind: str = typer.Option("dexterous", help=f"workspace: {', '.join(KINDS)}"),
        region: str = typer.Option("reach", help="grid: 'reach' (where the tool fits in the scaffold for the "
                                   "orientation set), 'scaffold' (cylinder and the region in front), "
                                   "'front' (only in front), 'plane' (the plane x = x_c only)"),
        step_mm: float = typer.Option(D.WORKSPACE_STEP_MM, "--step-mm", help="grid resolution, mm"),
        x_mm: Optional[float] = typer.Option(None, "--x-mm", help="cross-section plane x_c, mm "
                                             "(default: task centroid x, else the design's home tip x)"),
        yaw_deg: float = typer.Option(D.DEXTEROUS_YAW_DEG, "--yaw-deg", help="orientation set: yaw ± this, degrees "
                                      "(the studies' default)"),
        pitch_deg: float = typer.Option(D.DEXTEROUS_PITCH_DEG, "--pitch-deg", help="orientation set: pitch ± this, degrees"),
        angle_step_deg: float = typer.Option(D.ORIENTATION_STEP_DEG, "--angle-step-deg",
                                             help="orientation grid step, degrees"),
        orientations: Optional[Path] = typer.Option(None, "--orientations", help="explicit orientation list "
                                                    "instead of the grid: .npy (K,3,3) or text lines "
                                                    "'yaw_deg, pitch_deg[, roll_deg]'"),
        load: str = typer.Option("zero", help=f"tip loads: {', '.join(LOADS)} (task: every measured load)"),
        force_n: Optional[str] = typer.Option(None, "--force-n", help="constant tip force 'fx,fy,fz', N"),
        torque_nmm: Optional[str] = typer.Option(None, "--torque-nmm", help="constant tip torque, N·mm"),
        force_box_n: Optional[str] = typer.Option(None, "--force-box-n", help="force box 'lo x3,hi x3', N"),
        weight_n: float = typer.Option(0.0, "--weight-n", help="weight on the tool (acts along −z), N"),
        weight_at_mm: Optional[float] = typer.Option(None, "--weight-at-mm",
                                                     help="where the weight acts from the tool origin, mm "
                                                     "(default: half the tool length)"),
        task: Optional[Path] = typer.Option(None, "--task", help="task-space file (.npz/.csv): coverage, "
                                            "reference orientation and x_c"),
        instrument: Optional[str] = typer.Option(None, "--instrument", help="instrument of the task-space"),
        adaptive: bool = typer.Option(True, "--adaptive/--full", help="coarse-to-fine (default) or every node"),
        margins: bool = typer.Option(False, "--margins/--no-margins", help="also compute per-node margins"),
        method: str = typer.Option("numba", help="kernel: numba or numpy"),
        out: Optional[Path] = typer.Option(None, "--out", help="write the mask, margins and grid (.npz)"),
    ) -> None:
        """Workspace of a design: volume (cm³), cross-section area (cm²) at x = x_c and,
        with --task, the task coverage (%) with each sample's own load."""
        from ..design import DesignError, load_design
        from ..kinematics import home_pose
        from .. import workspace as W

        if kind not in KINDS:
            _fail(f"--kind must be one of {', '.join(KINDS)}, got {kind!r}")
        if load not in LOADS:
            _fail(f"--load must be one of {', '.join(LOADS)}, got {load!r}")
        if region not in REGIONS:
            _fail(f"--region must be one of {', '.join(REGIONS)}, got {region!r}")
        if method not in W.WORKSPACE_METHODS:
            _fail(f"--method must be one of {', '.join(W.WORKSPACE_METHODS)}, got {method!r}")
        try:
            design = load_design(design_file)
        except DesignError as exc:
            _fail(str(exc))
        track = load_task_track(task, instrument) if task is not None else None
        try:
            if track is not None:
                W.check_task_frame(track, design, name=str(task))
                reference = W.mean_rotation(track.rotations)
                x_c = float(track.positions[:, 0].mean())
            else:
                p_home, _ = home_pose(design)
                reference = np.eye(3)
                x_c = float(p_home[0])
            if x_mm is not None:
                x_c = x_mm * 1e-3
            step = step_mm * 1e-3
            if orientations is not None:
                O = read_orientations(orientations)
                if kind == "constant" and len(O) != 1:
                    _fail(f"{orientations}: --kind constant takes one orientation, the file has {len(O)}")
            elif kind == "constant":
                O = reference[None]
            else:
                O = W.orientation_grid(reference, math.radians(yaw_deg), math.radians(pitch_deg),
                                       math.radians(angle_step_deg))
            wrenches = build_wrenches(load, force_n, torque_nmm, force_box_n, weight_n, weight_at_mm, design, track)
            reach_kind = "dexterous" if kind == "dexterous" else "maximal"
            if region == "reach":
                grid = W.reach_region(design, O, step, kind=reach_kind)
            elif region == "scaffold":
                grid = W.scaffold_grid(design, step)
            elif region == "front":
                grid = W.front_grid(design, step)
            else:
                grid = W.reach_region(design, O, step, kind=reach_kind, x_c=x_c)
            kw: dict[str, Any] = dict(margins=margins, adaptive=adaptive, method=method)
            ws = W.workspace(design, grid, O, wrenches, kind="constant-orientation" if kind == "constant" else kind,
                             **kw)
            typer.echo(ws.summary())
            if grid.dims == 3:
                typer.echo(f"volume: {ws.volume_cm3:.4f} cm³")
                try:
                    area = ws.cross_section_cm2(x_c)
                except W.GridError:
                    plane = W.reach_region(design, O, step, kind=reach_kind, x_c=x_c)
                    area = W.workspace(design, plane, O, wrenches, kind=ws.kind, **kw).area_cm2
            else:
                area = ws.area_cm2
            typer.echo(f"area at x = {x_c * 1e3:.2f} mm: {area:.4f} cm²")
            if track is not None:
                cov = W.task_coverage(design, track, weights=list(wrenches.weights) or None, method=method,
                                      check_frame=False)
                typer.echo(cov.summary())
                if kind == "dexterous" and load in ("zero", "task") and orientations is None:
                    from ..study.build import studied_workspace
                    from ..study.config import WorkspaceConfig

                    wsc = WorkspaceConfig(step_mm=step_mm, yaw_deg=yaw_deg, pitch_deg=pitch_deg,
                                          orientation_step_deg=angle_step_deg)
                    w = tuple(wrenches.weights)
                    a = studied_workspace(design, track, "area", weights=w, workspace=wsc)
                    typer.echo(f"dexterous area as the studies measure it (results.json area_cm2): {a * 1e4:.3f} cm²")
                    if grid.dims == 3:
                        v = studied_workspace(design, track, "volume", weights=w, workspace=wsc)
                        # this verb's volume counts every grid point the tool reaches (--region); the
                        # studies' grid is the bowel's disc only, so theirs can be smaller
                        typer.echo(f"dexterous volume as the studies and `cyclopt evaluate --measure volume` measure "
                                   f"it (the objective's grid, the bowel's disc; this verb's above: --region "
                                   f"{region}): {v * 1e6:.4f} cm³")
            if out is not None:
                ws.save(out)
                typer.echo(f"wrote {out}")
        except OSError as exc:
            _fail(f"{out}: cannot write: {exc.strerror}")
        except (W.GridError, ValueError) as exc:
            _fail(str(exc))
