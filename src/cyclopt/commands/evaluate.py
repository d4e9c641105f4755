"""``cyclopt evaluate DESIGN.json TASK``: the tiered objective's value and diagnostics.

Units at this boundary: lengths in mm, angles in degrees, forces in N on the
command line; the design and task files are SI (MODEL.md). The output gives
areas in cm², volumes in cm³, violations in mm. With ``--misses`` (the
default) it also gives the cause of every uncovered sample and the binding
tendon pairs (:mod:`cyclopt.diagnose`; ``--json`` key ``misses``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NoReturn, Optional

import typer

from .. import _json as strict_json
from .. import defaults as D  # every verb's and every study's measurement defaults: one place

__all__ = ["register", "format_evaluation"]



def _fail(msg: str) -> NoReturn:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


BAND_NAMES = {1: "constraints violated", 2: "task-space not fully covered", 3: "task-space fully covered"}


def format_evaluation(ev, problem) -> str:
    """A human-readable table of an :class:`~cyclopt.problem.Evaluation` (mm, cm², cm³, ms)."""
    lines = [f"band:           {ev.band} ({BAND_NAMES[ev.band]})", f"value:          {ev.value:.6g}"]
    if ev.coverage is not None:
        k = len(problem.track)
        lines.append(f"coverage:       {100 * ev.coverage:.2f} % of {k} samples "
                     f"(min tension margin {ev.min_margin:.3g} N)")
    if ev.miss is not None:
        lines.append(f"miss:           {ev.miss:.4f} (mean normalised miss of the uncovered samples)")
    plane = problem.plane_x * 1e3
    if ev.workspace_area is not None:
        lines.append(f"workspace area: {ev.workspace_area * 1e4:.4f} cm² (dexterous, plane x = {plane:.2f} mm)")
    if ev.workspace_volume is not None:
        lines.append(f"workspace vol.: {ev.workspace_volume * 1e6:.4f} cm³ (dexterous)")
    if ev.workspace is not None:
        lines.append(f"normalised W:   {ev.workspace:.5f} ({problem.options.measure} / scaffold's)")
    lines.append("violations (mm; 0 = met):")
    for name, amount in ev.violations.items():
        lines.append(f"  {name:<12} {amount * 1e3:.4g}")
    lines.append("time (ms): " + ", ".join(f"{k} {v * 1e3:.2f}" for k, v in ev.times.items()))
    return "\n".join(lines)


def _emit_reference(inputs, ours, as_json: bool) -> None:
    """Evaluate the reference model and print it beside ``ours`` (our evaluation, or None)."""
    from ..seedmodel import evaluate as reference_evaluate
    from .seedref import format_reference

    task = inputs.task
    ref = reference_evaluate(inputs.design, inputs.params, task.positions, task.angles, task.forces).to_dict()
    approx = [] if inputs.conversion is None else list(inputs.conversion.approximations)
    if as_json:
        out = {"model": "seed-reference",
               "units": "reference: counts and the reference's objective; ours: SI (MODEL.md)",
               "null": "not computed (e.g. uncovered after a failed geometric check) or not finite",
               "reference": ref,
               "ours": None if ours is None else {**ours, "approximations": approx,
                                                   "origin_x": inputs.conversion.origin_x,
                                                   "design": inputs.conversion.design.to_dict()},
               "ours_error": inputs.conversion_error}
        typer.echo(strict_json.dumps(out, indent=2))
    else:
        typer.echo(format_reference(ref, ours, approx, inputs.conversion_error))


def _study_problem(config: Path, case: Optional[str], instrument: Optional[str], measure: str, design, track):
    """The report's problem of ``config``'s case for this track, the design with the study's tension
    limits (the run's designs have them), and the header line that says whose options these are."""
    from ..design import DesignError
    from ..study.build import case_report_problem
    from ..study.config import ConfigError, load_config, load_preset

    try:
        cfg = load_config(config, base=load_preset("full"))
        problem, instrument, ccase = case_report_problem(cfg, track, instrument=instrument, case=case,
                                                         measure=measure)
    except (ConfigError, ValueError) as exc:
        _fail(str(exc))
    note = ""
    limits = (cfg.tension_min_N, cfg.tension_max_N)
    if (design.tension.min, design.tension.max) != limits:
        try:
            design = design.replace(tension={"min": limits[0], "max": limits[1]})
        except DesignError as exc:
            _fail(f"{config}: {exc}")
        note = f"; the study's tensions {limits[0]:g}-{limits[1]:g} N"
    return problem, design, f" — the report's measure: the options of {config}, case {ccase.name!r}, {instrument}{note}"


def register(app: typer.Typer) -> None:
    @app.command("evaluate")
    def evaluate_cmd(
        design_file: Path = typer.Argument(..., help="design JSON (SI units, MODEL.md); with --model "
                                           "seed-reference: the reference's TP_TYPE task-space file"),
        task: Optional[Path] = typer.Argument(None, help="task-space file (.npz or .csv); use a reduced one "
                                              "for speed"),
        model: str = typer.Option("ours", "--model", help="ours, or seed-reference: the seed's reference "
                                  "model on its own files (--params, --design-vector; docs/seedmodel.md)"),
        params_file: Optional[Path] = typer.Option(None, "--params", help="seed-reference: the reference's "
                                                   "parameter file (input.txt; mm, N, deg)"),
        vector_file: Optional[Path] = typer.Option(None, "--design-vector", help="seed-reference: a file "
                                                   "with the reference's 'eaB = [...];' (mm, rad)"),
        save_design_file: Optional[Path] = typer.Option(None, "--save-design", help="seed-reference: write the "
                                                        "converted design JSON (ours, SI) to this file"),
        instrument: Optional[str] = typer.Option(None, "--instrument",
                                                 help="instrument of the task-space (left, right)"),
        measure: str = typer.Option("area", help="band-3 measure: area (cross-section) or volume"),
        step_mm: float = typer.Option(D.WORKSPACE_STEP_MM, "--step-mm", help="workspace grid resolution, mm"),
        x_mm: Optional[float] = typer.Option(None, "--x-mm", help="cross-section plane x_c, mm "
                                             "(default: the task centroid's x)"),
        yaw_deg: float = typer.Option(D.DEXTEROUS_YAW_DEG, "--yaw-deg", help="dexterous set: yaw ± this, degrees "
                                      "(the studies' default)"),
        pitch_deg: float = typer.Option(D.DEXTEROUS_PITCH_DEG, "--pitch-deg", help="dexterous set: pitch ± this, degrees"),
        angle_step_deg: float = typer.Option(D.ORIENTATION_STEP_DEG, "--angle-step-deg",
                                             help="orientation grid step, degrees"),
        origin: str = typer.Option("coverage", "--origin", help="a tool origin outside the scaffold at a task "
                                   "pose: 'coverage' (that sample is missed, as in the studies) or 'constraint' "
                                   "(the design is violated, band 1)"),
        position_weight: float = typer.Option(0.0, "--position-weight",
                                              help="0: dexterous workspace; 1: reachable at some orientation"),
        coverage_load: str = typer.Option("measured", "--coverage-load",
                                          help="coverage loads: measured, zero or weight"),
        workspace_load: str = typer.Option("weight", "--workspace-load",
                                           help="workspace load: weight, zero or peak (largest measured)"),
        weight_n: float = typer.Option(0.0, "--weight-n", help="weight on the overtube (acts along −z), N "
                                       "(the seed's right knife: 0.1)"),
        weight_at_mm: Optional[float] = typer.Option(None, "--weight-at-mm",
                                                     help="where the weight acts from the tool origin, mm "
                                                     "(default: half the tool length)"),
        tension_n: Optional[str] = typer.Option(None, "--tension-n",
                                                help="tension limits 'min,max', N (default: the design's)"),
        clearance_mm: float = typer.Option(1.0, "--clearance-mm", help="minimum distance between tendons, mm"),
        near_mm: float = typer.Option(5.0, "--near-mm", help="ignored length near a shared attachment, mm"),
        bowel_mm: Optional[float] = typer.Option(None, "--bowel-mm",
                                                 help="bowel diameter, mm: the workspace grid's disc "
                                                 "(default: the scaffold's diameter, as in the studies)"),
        method: str = typer.Option("numba", help="kernel: numba or numpy"),
        as_json: bool = typer.Option(False, "--json", help="print the diagnostics as JSON (SI units)"),
        misses: bool = typer.Option(True, "--misses/--no-misses",
                                    help="why each uncovered sample is missed, and the binding tendon pairs"),
        config: Optional[Path] = typer.Option(None, "--config", help="study TOML (e.g. out/config.resolved.toml): "
                                              "every measurement option from the study, so the numbers are the "
                                              "report's (keys it lacks: the full preset's)"),
        case: Optional[str] = typer.Option(None, "--case", help="with --config: the case ([[cases]] name; "
                                           "default: the study's only one)"),
    ) -> None:
        """Score a design against a task-space with the tiered objective: band,
        value, coverage, dexterous workspace, constraint violations and timings."""
        from pydantic import ValidationError

        from ..design import DesignError, load_design
        from ..problem import DesignProblem, DesignSpace, ObjectiveOptions
        from ..statics import PointLoad
        from .workspace import load_task_track

        inputs = None
        if model == "seed-reference":
            from ..data.errors import DataFormatError
            from .seedref import load_reference_inputs, reference_track

            if params_file is None or vector_file is None:
                _fail("--model seed-reference needs --params INPUT.txt and --design-vector EAB.txt")
            if task is not None:
                _fail("--model seed-reference takes one file argument: the reference's task-space file")
            task = design_file
            try:
                inputs = load_reference_inputs(params_file, vector_file, task)
            except DataFormatError as exc:
                _fail(str(exc))
            misses = False
            design = inputs.conversion.design if inputs.conversion is not None else None
            if save_design_file is not None:
                if design is None:
                    _fail(f"--save-design: the design cannot be converted to ours: {inputs.conversion_error}")
                from ..design import save_design

                save_design(design, save_design_file)
        elif save_design_file is not None:
            _fail("--save-design is for --model seed-reference")
        elif model != "ours":
            _fail(f"--model: expected 'ours' or 'seed-reference', got {model!r}")
        else:
            if task is None:
                _fail("expected two arguments: DESIGN.json TASK")
            try:
                design = load_design(design_file)
            except DesignError as exc:
                _fail(str(exc))
        if inputs is not None and design is None:
            _emit_reference(inputs, None, as_json)
            return
        assert design is not None
        if tension_n is not None:
            try:
                t = [float(v) for v in tension_n.split(",")]
                if len(t) != 2:
                    raise ValueError
                design = design.replace(tension={"min": t[0], "max": t[1]})
            except ValueError:
                _fail(f"--tension-n: expected 'min,max' in N with 0 ≤ min < max, got {tension_n!r}")
            except DesignError as exc:
                _fail(f"--tension-n: {exc}")
        track = reference_track(inputs) if inputs is not None else load_task_track(task, instrument)
        if inputs is None:
            from ..workspace import TaskFrameError, check_task_frame

            try:  # before any computation: a task no tool of this design can reach is a mistake, not a 0 %
                check_task_frame(track, design, name=str(task))
            except TaskFrameError as exc:
                _fail(f"{exc}; place it with `cyclopt place {task} --out placed.npz`")
        header = ""
        if config is not None:
            if inputs is not None:
                _fail("--config is for --model ours")
            own = {"--step-mm": (step_mm, D.WORKSPACE_STEP_MM), "--x-mm": (x_mm, None),
                   "--yaw-deg": (yaw_deg, D.DEXTEROUS_YAW_DEG), "--pitch-deg": (pitch_deg, D.DEXTEROUS_PITCH_DEG),
                   "--angle-step-deg": (angle_step_deg, D.ORIENTATION_STEP_DEG), "--origin": (origin, "coverage"),
                   "--position-weight": (position_weight, 0.0), "--coverage-load": (coverage_load, "measured"),
                   "--workspace-load": (workspace_load, "weight"), "--weight-n": (weight_n, 0.0),
                   "--weight-at-mm": (weight_at_mm, None), "--tension-n": (tension_n, None),
                   "--clearance-mm": (clearance_mm, 1.0), "--near-mm": (near_mm, 5.0), "--bowel-mm": (bowel_mm, None),
                   "--method": (method, "numba")}
            given = [name for name, (value, default) in own.items() if value != default]
            if given:
                _fail(f"{', '.join(given)}: with --config the study sets every measurement option; leave them out")
            problem, design, header = _study_problem(config, case, instrument, measure, design, track)
        else:
            if case is not None:
                _fail("--case needs --config STUDY.toml")
            weights: tuple[PointLoad, ...] = ()
            if weight_n:
                at = design.tool.length / 2 if weight_at_mm is None else weight_at_mm * 1e-3
                weights = (PointLoad(force=(0.0, 0.0, -abs(weight_n)), at=at),)
            try:
                # the studies' bowel is the scaffold's diameter (a case's scaffold radius is half its bowel)
                bowel = 2.0 * design.scaffold.radius if bowel_mm is None else bowel_mm * 1e-3
                space = DesignSpace.for_design(design, bowel_diameter=bowel)
                options = ObjectiveOptions(
                    measure=measure, grid_step=step_mm * 1e-3, plane_x=None if x_mm is None else x_mm * 1e-3,
                    dexterous_yaw=math.radians(yaw_deg), dexterous_pitch=math.radians(pitch_deg),
                    orientation_step=math.radians(angle_step_deg), position_weight=position_weight,
                    coverage_load=coverage_load, workspace_load=workspace_load, weights=weights,
                    clearance=clearance_mm * 1e-3, near=near_mm * 1e-3, method=method, origin=origin,
                )
            except ValidationError as exc:
                err = exc.errors()[0]
                _fail(f"option {'.'.join(str(p) for p in err['loc'])}: {err['msg']}")
            try:
                problem = DesignProblem(space, track, options)
            except ValueError as exc:
                _fail(str(exc))
        options = problem.options
        try:
            ev = problem.evaluate_design(design, full=True)
        except ValueError as exc:
            _fail(str(exc))
        if inputs is not None:
            _emit_reference(inputs, ev.to_dict(), as_json)
            return
        report = None
        if misses:
            from ..diagnose import miss_causes

            report = miss_causes(design, track, options)
        if as_json:
            out = ev.to_dict()
            if report is not None:
                out["misses"] = report.to_dict()
            typer.echo(strict_json.dumps(out, indent=2))
        else:
            typer.echo(f"{design_file} on {task}" + (f" ({instrument})" if instrument else "") + header)
            typer.echo(format_evaluation(ev, problem))
            if report is not None:
                typer.echo(report.format())
