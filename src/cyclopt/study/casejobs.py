"""The case study's jobs: the seed's baseline comparison and one instrument × case.

:func:`run_case` fits the standard configuration, optimises (:func:`cyclopt.study.verify.optimise_verified`),
scores both designs on the full task-space, collects the report's figure data, the convergence history,
the standard fit's grid, the miss causes, the stored best-known / spread / what-it-takes entries
(:mod:`cyclopt.study.bestknown`) and, when asked, the printable part (:func:`export_part`).
:func:`run_baseline` does the seed's §II-C comparison (dexterous volume, straight tool).
Each returns its JSON-ready entry of results.json and stores it in ``out/checkpoints/<slug>.case.json``,
which a resumed run keeps (:func:`cyclopt.study.outdir.finished_case`).

The driver (:mod:`cyclopt.study.casestudy`) runs them through :mod:`cyclopt.study.caseruns`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..data.taskspace import TaskSpace, Track
from ..design import Design, save_design
from ..diagnose import miss_causes
from ..export import ExportOptions, check_designs, export_case
from ..feasibility import tension_margin, tensions
from ..optim.hybrid import STAGES
from ..problem.timing import StageTimer, optimisation_breakdown
from ..report.schema import array_to_list
from ..rotations import quaternion_from_matrix
from ..workspace import dexterous_feasible
from .build import track_of, vector_of
from .outdir import atomic_write_json, finished_case
from .plan import BaselinePlan, CasePlan
from .robust import violating_standard_entry, violation_mm
from .seedcompare import design_extras
from .verify import check_entry, optimise_verified

__all__ = ["run_case", "run_baseline", "export_part"]


@dataclass
class _Scored:
    design: Design
    coverage_pct: float
    area_cm2: float
    volume_cm3: float | None
    min_margin: float | None


def _score(problem, design: Design, *, volume: bool = False) -> _Scored:
    """Coverage (%), dexterous area (cm²) and optionally volume (cm³) of a design on ``problem``'s task.

    The same definitions for the standard and the optimised design: a sample is
    covered when the tool is inside the scaffold and the pose is feasible with
    the sample's own load (:meth:`cyclopt.problem.DesignProblem.coverage`).
    """
    cov, min_margin, _, _ = problem.coverage(design)
    area, _ = problem.workspace(design, "area")
    vol = problem.workspace(design, "volume")[0] if volume else None
    return _Scored(design, 100.0 * float(cov), float(area) * 1e4, None if vol is None else float(vol) * 1e6,
                   float(min_margin))


def _subsample_index(n: int, k: int = 600) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, k)).round().astype(int))


def _figure_data(problem, design: Design, track: Track, idx: np.ndarray, step: float) -> dict[str, Any]:
    """Arrays for the report's figures: tensions and margins along the task, cross-section, 3-D points."""
    # the loads the coverage applies (the one rule: ObjectiveOptions.coverage_loads)
    F, T, weights = problem.options.coverage_loads(track.subset(idx))
    P, R = track.positions[idx], track.rotations[idx]
    tens = tensions(design, P, R, F, T, weights=weights)
    margin = tension_margin(design, P, R, F, T, weights=weights, threads=problem.options.threads)
    # Cross-section of the dexterous workspace in the task plane (rows z, columns y).
    r = problem.grid_radius
    ys = np.arange(-r, r + 1e-12, step)
    Y, Z = np.meshgrid(ys, ys)
    pts = np.column_stack([np.full(Y.size, problem.plane_x), Y.ravel(), Z.ravel()])
    inside = (Y.ravel() ** 2 + Z.ravel() ** 2) <= r * r
    ws_weights = problem.options.workspace_weights()
    mask = np.zeros(Y.size, bool)
    mask[inside] = dexterous_feasible(design, pts[inside], problem.orientations, weights=ws_weights)
    # A coarse 3-D dexterous workspace around the task's x-range for the 3-D view.
    step3 = max(step * 2, 0.004)
    xs = np.arange(track.positions[:, 0].min() - 0.01, track.positions[:, 0].max() + 0.01 + 1e-12, step3)
    g = np.arange(-r, r + 1e-12, step3)
    X3, Y3, Z3 = np.meshgrid(xs, g, g, indexing="ij")
    p3 = np.column_stack([X3.ravel(), Y3.ravel(), Z3.ravel()])
    p3 = p3[(p3[:, 1] ** 2 + p3[:, 2] ** 2) <= r * r]
    m3 = dexterous_feasible(design, p3, problem.orientations, weights=ws_weights)
    return {
        "tensions_n": array_to_list(tens),
        "margin_n": array_to_list(np.where(np.isfinite(margin), margin, np.nan)),
        "cross_section": {
            "x_m": float(problem.plane_x), "y_m": ys.tolist(), "z_m": ys.tolist(),
            "mask": mask.reshape(Y.shape).tolist(), "kind": "dexterous",
        },
        "workspace_points_m": p3[m3].tolist(),
    }


def _stage_name(code, method: str = "hybrid") -> str:
    if method == "cma-es":
        return "cma-es" if not code else f"cma-es (restart {int(code)})"
    if method != "hybrid":
        return method
    try:
        return STAGES[int(code)]
    except (ValueError, IndexError):
        return str(code)


def _history(rounds, method: str = "hybrid") -> dict[str, Any]:
    """Convergence of all starts and rounds, one after the other (iterations and
    evaluations accumulate; a later start's or round's stage is suffixed with its tag)."""
    out: dict[str, Any] = {"objective": "tiered objective (lower is better; see docs/objective.md)",
           "iteration": [], "nfev": [], "best_f": [], "stage": []}
    it0 = nf0 = 0
    for tag, res in rounds:
        h = res.history
        out["iteration"] += [it0 + int(v) for v in np.asarray(h["nit"]).tolist()]
        out["nfev"] += [nf0 + int(v) for v in np.asarray(h["nfev"]).tolist()]
        out["best_f"] += [float(v) for v in np.asarray(h["best_f"]).tolist()]
        m = res.get("method", method)
        out["stage"] += [_stage_name(v, m) + (f" ({tag})" if tag else "") for v in np.asarray(h["stage"]).tolist()]
        it0, nf0 = out["iteration"][-1] if out["iteration"] else 0, out["nfev"][-1] if out["nfev"] else 0
    return out


def _grid_entry(fit) -> dict[str, Any]:
    t = fit.table
    l_att = sorted(set(t["l_att"]))
    l_entry = sorted(set(t["l_entry"]))
    cov: list[list[float | None]] = [[None] * len(l_entry) for _ in l_att]
    for la, le, c in zip(t["l_att"], t["l_entry"], t["coverage"]):
        cov[l_att.index(la)][l_entry.index(le)] = None if not np.isfinite(c) else float(c)
    best = None
    if fit.design is not None:
        la, le = fit.l_att, fit.l_entry
        best = (l_att.index(la), l_entry.index(le))
    return {"l_att_m": l_att, "l_entry_m": l_entry, "coverage_pct": cov, "best": best}


def run_case(plan: CasePlan, ts_full: TaskSpace, ts_red: TaskSpace, *, out: Path, resume: bool, executor, echo,
             timer=None) -> dict[str, Any]:
    """One instrument × case (``plan``, :class:`cyclopt.study.plan.CasePlan`): standard fit, optimisation,
    verification, scores, misses, export.

    ``timer`` (a :class:`cyclopt.problem.timing.StageTimer`) collects where the time
    went; ``executor`` may be a :class:`cyclopt.problem.timing.TimedExecutor`, whose
    per-term times then go into the optimisation's breakdown.
    """
    timer = timer or StageTimer()

    label, slug, instrument, case = plan.label, plan.slug, plan.instrument, plan.case
    done, kept = finished_case(out, slug, label, resume=resume, echo=echo)
    if kept is not None:
        return kept
    t0 = time.perf_counter()
    echo(f"{label}: fitting the standard configuration ({plan.standard_grid[0]}×{plan.standard_grid[1]} grid)")
    track = track_of(ts_full, instrument)
    # The seed's §IV-C standard (the case's curvature, bend from the task's mean orientation) and the
    # straight-tool one, whose basin differs: both join the first swarm.
    cp = plan.problems(ts_full, ts_red, fit_stage=lambda: timer.stage(f"{label}/standard fit"),
                       echo=echo)  # a standard that breaks a constraint on the full task: refitted (issue 28)
    problem, full_obj, full, fit = cp.reduced, cp.full_obj, cp.full, cp.fit
    space, x_std, x_straight = problem.space, cp.x_std, cp.x_straight
    _take(executor)
    with timer.stage(f"{label}/optimisation") as st:
        x_best, rounds, info = optimise_verified(
            problem, full_obj, x_std, plan=plan.optimiser,
            ckpt=out / "checkpoints" / f"{slug}.ckpt", resume=resume, executor=executor, label=label, echo=echo,
            extra_initial=x_straight)
    _record_optimisation(timer, f"{label}/optimisation", executor, st.elapsed, full_obj)
    d_opt = space.to_design(x_best)
    with timer.stage(f"{label}/scores, misses and figure data"):
        s_std = _score(full, fit.design)
        s_opt = _score(full, d_opt)
        idx = _subsample_index(len(track))
        step = plan.figure_step_m
        task = {
            "positions_m": track.positions[idx].tolist(),
            "quaternions_wxyz": quaternion_from_matrix(track.rotations[idx]).tolist(),
            "forces_n": track.forces[idx].tolist(),
            "times_s": track.times[idx].tolist(),
            "n_samples_total": len(track),
            "load": plan.load_label,
        }
        paper = plan.paper

        def entry(s: _Scored, **extra):
            e = {"design": s.design.to_dict(), "task_coverage_pct": s.coverage_pct, "area_cm2": s.area_cm2,
                 "violations_mm": violation_mm(full, vector_of(s.design, space))}  # flagged wherever printed
            e.update(_figure_data(full, s.design, track, idx, step))
            e["misses"] = miss_causes(s.design, track, full.options).to_dict(view=400)
            e.update(extra)
            return e

        result = {
            "instrument": instrument, "case": case.name, "bowel_diameter_m": case.bowel_diameter_mm / 1000.0,
            "task": task, "view_sample": int(len(idx) // 2),
            "standard": entry(s_std, grid=_grid_entry(fit), seed_coverage_pct=paper.get("standard_pct"),
                              seed_area_cm2=paper.get("standard_cm2"), **design_extras(full, s_std.design, causes=True)),
            "optimised": entry(s_opt, history=_history(rounds, plan.method), wall_time_s=time.perf_counter() - t0,
                               seed_coverage_pct=paper.get("optimised_pct"),
                               seed_area_cm2=paper.get("optimised_cm2"), **design_extras(full, s_opt.design)),
            "reduced_check": check_entry(info["check"]),
            "_rng_seed": plan.optimiser.rng_seed,
            "_optimiser": {"nfev": [int(r.nfev) for _, r in rounds], "stop": [str(r.stop) for _, r in rounds], **info},
        }
        refit = violating_standard_entry(cp.standard, full)  # the seed-style fit the admissible one replaced
        if refit is not None:
            result["violating_standard"] = refit
    if plan.best_known is not None:
        result["best_known"] = dict(plan.best_known)
    if plan.seed_spread is not None:
        result["seed_spread"] = dict(plan.seed_spread)
    if plan.what_it_takes is not None:
        takes = dict(plan.what_it_takes)  # its answer may be extended below: the plan's stays as it is
        best_lever = max((r["coverage_pct"] for r in takes["levers"]), default=0.0)
        if s_opt.coverage_pct > best_lever + 0.05:
            # The explore table is a smaller, single-method search: say when this run did better unchanged.
            takes["answer"] += (f"; this run reaches {s_opt.coverage_pct:.1f} % with no change (its search is "
                                f"larger than the explore's {takes['evals_per_lever']} evaluations × "
                                f"{takes['seeds']} start(s) per lever)")
        result["what_it_takes"] = takes
    if plan.export is not None:
        write_violations = bool(plan.export["write_violations"])
        with timer.stage(f"{label}/export"):
            result["optimised"]["export"] = export_part(out, slug, {instrument: d_opt}, track,
                                                        {"task": plan.export["task"], "case": case.name,
                                                         "instrument": instrument, "design": "optimised"},
                                                        write_violations=write_violations)
            for v in result["optimised"]["export"]["violations"]:
                echo(f"  {label}: the optimised part breaks a printing rule: {v}"
                     + ("" if write_violations else " (no mesh written; export_violations = true writes it)"))
    save_design(fit.design, _designs(out) / f"{slug}-standard.json")
    save_design(d_opt, _designs(out) / f"{slug}-optimised.json")
    atomic_write_json(done, result)
    echo(f"{label}: standard {s_std.coverage_pct:.1f} % / {s_std.area_cm2:.2f} cm²  →  "
         f"optimised {s_opt.coverage_pct:.1f} % / {s_opt.area_cm2:.2f} cm²  ({time.perf_counter() - t0:.0f} s)")
    return result


def _take(executor) -> dict[str, float] | None:
    """The per-term times a TimedExecutor collected since the last call (None for another executor)."""
    return executor.take() if hasattr(executor, "take") else None


def _record_optimisation(timer, name: str, executor, wall_s: float, full_obj) -> None:
    """Split an optimisation's wall time into objective terms, executor and optimiser (issue 17)."""
    stats = _take(executor)
    if stats is not None:
        timer.record(name, optimisation_breakdown(stats, wall_s))
    timer.record(f"{name} (verification on the full task, inside it)",
                 {"wall_s": float(full_obj.times.get("total", 0.0))})


def export_part(out: Path, slug: str, designs: dict[str, Design], track: Track | None,
                provenance: dict[str, Any], *, write_violations: bool = False) -> dict[str, Any]:
    """Write the printable part of ``designs`` to ``out/export/<slug>/``; the schema's ``PartExport``.

    The rules are checked first: a design that breaks one is reported (``violations``, the
    console and the report say which rule) and no part is written for it, so everything in
    ``out/export/`` can be made; ``write_violations`` writes it anyway, listed on its sheet."""
    options = ExportOptions(on_violation="report")
    if not write_violations:
        *_, violations = check_designs(designs, options=options, task=track)
        if violations:
            return {"files": {}, "violations": [str(v) for v in violations], "volume_mm3": None,
                    "written": False}
    r = export_case(designs, out, slug=slug, task=track, provenance=provenance, options=options,
                    title=f"{provenance.get('instrument', '')} · {provenance.get('case', '')}")
    assert r.preview_vertices is not None and r.preview_faces is not None  # export_case always sets the preview
    return {"files": {k: str(Path(v).relative_to(out)) for k, v in r.files.items()},
            "violations": [str(v) for v in r.violations], "volume_mm3": float(r.volume_mm3), "written": True,
            "preview_vertices_m": array_to_list(np.round(r.preview_vertices, 6)),
            "preview_faces": np.asarray(r.preview_faces, int).tolist()}


def _designs(out: Path) -> Path:
    p = out / "designs"
    p.mkdir(exist_ok=True)
    return p


def _paper_columns(differs: Sequence[str]) -> dict[str, Any]:
    """The baseline's paper columns (results.json ``seed_*``): the seed paper's volumes when the set-up
    is the paper's (``differs`` empty), else none and what differs (the baseline is then the study's
    own, issue 26)."""
    if not differs:
        return {}
    return {"seed_standard_volume_cm3": None, "seed_optimised_volume_cm3": None, "differs_from_seed": list(differs)}


def run_baseline(plan: BaselinePlan, *, out: Path, resume: bool, executor, echo, timer=None) -> dict[str, Any]:
    """The seed's §II-C comparison on the mock-up simple task (dexterous volume, straight tool);
    ``plan``: :class:`cyclopt.study.plan.BaselinePlan`."""
    timer = timer or StageTimer()

    done, kept = finished_case(out, plan.slug, plan.label, resume=resume, echo=echo)
    if kept is not None:
        return kept
    t0 = time.perf_counter()
    echo("baseline (seed §II-C): mock-up simple task, standard vs optimised, dexterous volume")
    with timer.stage("baseline/standard fit"):
        # Same size limits: same scaffold, the standard's tool length, straight tool; the seed's measure.
        problem, full, fit, track = plan.problems()
    space = problem.space
    x_std = vector_of(fit.design, space)
    _take(executor)
    with timer.stage("baseline/optimisation") as st:
        x_best, _, info = optimise_verified(
            problem, full, x_std, plan=plan.optimiser,
            ckpt=out / "checkpoints" / "baseline.ckpt", resume=resume, executor=executor, label="baseline", echo=echo)
    _record_optimisation(timer, "baseline/optimisation", executor, st.elapsed, full)
    d_opt = space.to_design(x_best)
    with timer.stage("baseline/scores"):
        s_std = _score(full, fit.design, volume=True)
        s_opt = _score(full, d_opt, volume=True)
    result = {
        "standard": {"design": fit.design.to_dict(), "dexterous_volume_cm3": s_std.volume_cm3,
                     "task_coverage_pct": s_std.coverage_pct, "grid": _grid_entry(fit)},
        "optimised": {"design": d_opt.to_dict(), "dexterous_volume_cm3": s_opt.volume_cm3,
                      "task_coverage_pct": s_opt.coverage_pct},
        "orientation_range_deg": plan.orientation_range_deg,
        "reduced_check": check_entry(info["check"]),
        "task_positions_m": track.positions[_subsample_index(len(track), 400)].tolist(),
        **({"best_known": dict(plan.best_known)} if plan.best_known is not None else {}),
        **_paper_columns(plan.differs_from_paper),
        "_rng_seed": plan.optimiser.rng_seed,
        "_wall_time_s": time.perf_counter() - t0,
    }
    save_design(fit.design, _designs(out) / "baseline-standard.json")
    save_design(d_opt, _designs(out) / "baseline-optimised.json")
    atomic_write_json(done, result)
    echo(f"baseline: standard {s_std.volume_cm3:.2f} cm³ ({s_std.coverage_pct:.0f} % of the task) → optimised "
         f"{s_opt.volume_cm3:.2f} cm³ ({s_opt.coverage_pct:.0f} %)")
    return result


