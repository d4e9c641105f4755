"""The main job: the seed's baseline comparison and the ESD case study.

``run_study(config, out)``:

1. the task-space: the synthetic ESD recording is generated (Motive CSV +
   ATI CSV, in a temporary folder, or kept in ``out/recording/`` with
   ``Keep(recording=True)``; ``meta.recording`` says how to regenerate it)
   and ingested through the real pipeline, then reduced for optimisation;
2. the baseline (seed §II-C): the mock-up simple task; the standard
   configuration with its L_att × L_entry grid search vs the optimised design
   under the same size limits (same scaffold, same tool length, straight
   tool), compared by dexterous workspace volume;
3. the ESD case study (seed §IV-V): per instrument × case the fitted standard
   configuration and the optimised design, with % of the task-space reached
   (every sample with its own load) and the dexterous cross-section area;
4. ``out/results.json`` (schema :mod:`cyclopt.report.schema`), every design
   as design JSON, ``report.html`` and the static figures.

Every optimisation checkpoints into ``out/checkpoints/``; a finished case is
stored there too, so ``resume=True`` skips it and continues the rest. A run
that finishes removes them after results.json and the report are written
(``Keep(checkpoints=True)`` keeps them; :func:`cyclopt.study.outdir.finish_out_dir`).

The optimiser's first swarm contains the fitted standard configuration's
vector, so the optimised design is never worse than the standard on the
objective (coverage first); the final numbers are recomputed on the full,
unreduced task-space.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..data.pipeline import format_impossible
from ..data.taskspace import TaskSpace, Track
from ..design import Design, save_design
from ..reference import seed_cases
from .build import (
    baseline_differences,
    build_baseline,
    case_problems,
    load_label,
    load_study_task,
    optimise,
    reduce_for_optimisation,
    regeneration,
    seed_for,
    studied_config,
    track_of,
    vector_of,
)
from .config import CaseConfig, StudyConfig, dump_config, start_methods
from .names import case_slug
from .outdir import (
    RESULTS_NAME,
    Keep,
    atomic_write_json,
    finish_out_dir,
    prepare_out_dir,
    read_finished,
    read_manifest,
    run_lock,
    write_manifest,
)
from .robust import violating_standard_entry, violation_mm

__all__ = ["run_study", "StudyInterrupted", "case_slug", "format_tables", "SEED_TABLES"]

#: The seed's Tables I and II (cyclopt/reference/seed.json, with its citation):
#: (instrument, case) → standard_pct, standard_cm2, optimised_pct, optimised_cm2,
#: measured by the seed on its unpublished recording.
SEED_TABLES: dict[tuple[str, str], dict[str, float]] = seed_cases()


class StudyInterrupted(RuntimeError):
    """The run was interrupted (Ctrl-C); checkpoints are kept for ``--resume``."""


# ---------------------------------------------------------------- evaluation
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
    import cyclopt

    from ..report.schema import array_to_list
    from ..workspace import dexterous_feasible

    weights = list(problem.options.weights) or None
    measured = problem.options.coverage_load == "measured"
    F = track.forces[idx] if measured else np.zeros((idx.size, 3))
    T = track.torques[idx] if measured else np.zeros((idx.size, 3))
    P, R = track.positions[idx], track.rotations[idx]
    tens = cyclopt.tensions(design, P, R, F, T, weights=weights)
    margin = cyclopt.tension_margin(design, P, R, F, T, weights=weights, threads=problem.options.threads)
    # Cross-section of the dexterous workspace in the task plane (rows z, columns y).
    r = problem.grid_radius
    ys = np.arange(-r, r + 1e-12, step)
    Y, Z = np.meshgrid(ys, ys)
    pts = np.column_stack([np.full(Y.size, problem.plane_x), Y.ravel(), Z.ravel()])
    inside = (Y.ravel() ** 2 + Z.ravel() ** 2) <= r * r
    ws_weights = list(problem.options.weights) if problem.options.workspace_load != "zero" and problem.options.weights else None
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
    from ..optim.hybrid import STAGES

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


# -------------------------------------------------------------- optimisation
#: Share of the budget of the first round; the rest goes to the verification rounds, if needed.
FIRST_ROUND = 0.75
#: Share of the rest (1 − FIRST_ROUND) kept for the last round on the full task (see optimise_verified),
#: and the most evaluations it gets: a full-task evaluation costs ~100× a reduced one (docs/objective.md).
FULL_ROUND = 0.2
FULL_ROUND_MAX = 300
#: Shares of what is left of the rest for each verification round that grows the set; budget a round
#: does not need is not spent.
GROW_ROUNDS = (0.75, 0.25)
#: Most full-task samples added to the optimisation set in each verification round.
MAX_ADDED = 120
#: Points. The optimised design's full-task coverage must be within this of the prediction of the
#: objective it was optimised on; the rounds go on (budget left) until it is.
GAP_POINTS = 0.5


def _prediction(problem, full, x) -> dict[str, Any]:
    """What the objective ``problem`` predicts for ``x`` against what the full task gives: coverage %
    (the weighted share, :class:`cyclopt.problem.DesignProblem` ``sample_weights``), the gap in points
    (full − predicted) and the sizes of the two tasks."""
    pred = 100.0 * float(problem.evaluate(x).coverage or 0.0)
    fullc = 100.0 * float(full.evaluate(x).coverage or 0.0)
    return {"predicted_coverage_pct": pred, "full_coverage_pct": fullc, "gap_points": fullc - pred,
            "kept_samples": len(problem.track), "full_samples": len(full.track)}


def _disagreeing(problem, full, design: Design) -> np.ndarray:
    """Indices of the full task's samples whose verdict for ``design`` (covered or not) differs from
    that of the kept sample that stands for them in ``problem``: what makes the prediction wrong."""
    from ..data.reduce import representation

    owner, _ = representation(full.track, problem.track)
    miss_full = np.zeros(len(full.track), bool)
    miss_full[_missed_samples(full, design)] = True
    miss_kept = np.zeros(len(problem.track), bool)
    miss_kept[_missed_samples(problem, design)] = True
    return np.flatnonzero(miss_full != miss_kept[owner])


def _grown(problem, full, add: np.ndarray):
    """``problem`` with the full-task samples ``add`` joined to its task, re-weighted if it was weighted."""
    from ..data.reduce import representation
    from ..problem import DesignProblem

    track = _merge_tracks(problem.track, full.track.subset(add))
    w = None if problem.sample_weights is None else representation(full.track, track)[1]
    return DesignProblem(problem.space, track, problem.options, sample_weights=w)


def optimise_verified(reduced, full, x_std, *, cfg: StudyConfig, max_evals: int, seed: int, ckpt: Path,
                      resume: bool, executor, label: str, echo, extra_initial=None):
    """Optimise on the reduced task-space, then verify on the full one.

    Round 1 optimises on ``reduced`` (the standard's vector, and ``extra_initial`` — the straight-tool
    standard — in the first swarm), once per start with different seeds and each start's method
    (:func:`cyclopt.study.config.start_methods`: ``portfolio``, else ``starts`` × ``method``);
    the start whose best design scores best on the full task-space goes on.
    A verification round follows (constraint generation, an active set that grows) when that design
    scores worse on the full task-space than on the reduced one (samples the reduction dropped are
    missed), or when its full-task coverage is more than :data:`GAP_POINTS` from the coverage the
    objective predicted: up to :data:`MAX_ADDED` of the full-task samples whose verdict differs from
    their representative's join the set, the weights are recomputed, and the optimisation continues
    from the best design with that start's method. Rounds repeat (:data:`GROW_ROUNDS`) while the
    gap is over :data:`GAP_POINTS`. The design kept is the one with the best objective value on the
    full task-space; ``info["check"]`` is what the objective it was optimised on predicted for it
    (:func:`_prediction`).

    Returns ``(x, rounds, info)``: ``rounds`` lists ``(tag, OptimizeResult)`` of
    every start and round, in the order they ran.
    """
    rows = [x for x in (x_std, extra_initial) if x is not None]
    init = np.vstack(rows) if rows else None
    n1 = max(1, int(round(max_evals * FIRST_ROUND)))
    rounds, f_fulls = [], []
    for k, method in enumerate(start_methods(cfg.optimiser)):
        # Each start has its own seed and checkpoint; start 0 keeps the plain names.
        tag = "" if k == 0 else f".s{k}"
        res = optimise(reduced, init, cfg=cfg, max_evals=n1, seed=seed + 1000 * k,
                        checkpoint=ckpt.with_name(ckpt.stem + tag + ckpt.suffix), resume=resume,
                        executor=executor, label=label + ("" if k == 0 else f" (start {k + 1})"), echo=echo,
                        method=method)
        rounds.append(("" if k == 0 else f"start {k + 1}", res))
        f_fulls.append(float(full(res.x)))
    best = int(np.argmin(f_fulls))
    res1 = rounds[best][1]
    f_red = float(res1.fun)
    f_full = f_fulls[best]
    best_x, best_f = np.asarray(res1.x), f_full
    check = _prediction(reduced, full, best_x)
    info: dict[str, Any] = {"rounds": 1, "starts": len(rounds), "best_start": best, "reduced_f": f_red, "full_f": f_full,
            "added_samples": 0, "gap_points_round1": check["gap_points"]}
    problem, x_cur, f_cur_red, f_cur_full = reduced, best_x, f_red, f_full
    rest = max_evals - n1
    full_budget = min(FULL_ROUND_MAX, int(round(rest * FULL_ROUND)))
    grow_budget = rest - int(round(rest * FULL_ROUND))
    for r, share in enumerate(GROW_ROUNDS, start=2):
        budget = int(round(grow_budget * share))
        off = abs(_prediction(problem, full, x_cur)["gap_points"]) > GAP_POINTS
        worse = r == 2 and f_cur_full > f_cur_red + 1e-12
        if budget <= 0 or not (off or worse):
            break
        add = _disagreeing(problem, full, problem.space.to_design(x_cur))
        if not add.size:
            break
        pick = add[np.unique(np.linspace(0, add.size - 1, min(MAX_ADDED, add.size)).round().astype(int))]
        problem = _grown(problem, full, pick)
        echo(f"  {label}: the best design's verdict differs from its representative's at {add.size} full-task "
             f"samples; round {r} adds {pick.size} of them ({len(problem.track)} samples)")
        start = np.vstack([x_cur] + ([] if x_std is None else [x_std]))
        res = optimise(problem, start, cfg=cfg, max_evals=budget, seed=seed + r - 1,
                       checkpoint=ckpt.with_name(ckpt.stem + f".r{r}" + ckpt.suffix), resume=resume,
                       executor=executor, label=label + f" (round {r})", echo=echo, method=res1["method"])
        rounds.append((f"round {r}", res))
        x_cur, f_cur_red, f_cur_full = np.asarray(res.x), float(res.fun), float(full(res.x))
        info.update(rounds=len(rounds) - len(start_methods(cfg.optimiser)) + 1,
                    added_samples=info["added_samples"] + int(pick.size), **{f"full_f_round{r}": f_cur_full})
        if f_cur_full < best_f:
            best_x, best_f = x_cur, f_cur_full
            check = _prediction(problem, full, best_x)
    if x_std is not None and float(full(x_std)) < best_f:
        check = _prediction(reduced, full, x_std)  # the standard is kept below: round 1 predicted it
    info["gap_points_grown"] = check["gap_points"]
    if abs(check["gap_points"]) > GAP_POINTS and full_budget > 0:
        # The reduced set still does not stand for the full task at this design (an optimiser finds the
        # designs whose kept samples happen to be reachable, so their prediction is biased upwards): the
        # last round optimises on the full task itself, from the best design and the standard, so the
        # design kept is scored by the objective it was optimised on. It costs ~100× a reduced evaluation
        # (docs/objective.md), hence a small share of the budget.
        echo(f"  {label}: the prediction is {check['gap_points']:+.2f} points off the full task; the last "
             f"round ({full_budget} evaluations) optimises on the full task ({len(full.track)} samples)")
        start = np.vstack([best_x] + ([] if x_std is None else [x_std]))
        t = time.perf_counter()
        # Always the hybrid: its first swarm evaluates the start rows as they are, so its best is never
        # worse than the best design so far and the design kept is this round's (a CMA-ES start samples
        # around its mean and, in 300 evaluations, can end worse: measured on the full preset, right
        # double 70 and 60 mm kept the grown round's design 10.6 and 22.6 points off its prediction).
        res = optimise(full, start, cfg=cfg, max_evals=full_budget, seed=seed + 10,
                       checkpoint=ckpt.with_name(ckpt.stem + ".full" + ckpt.suffix), resume=resume,
                       executor=executor, label=label + " (full task)", echo=echo, method="hybrid")
        rounds.append(("full task", res))
        info.update(rounds=info["rounds"] + 1, full_round_s=time.perf_counter() - t, full_round_evals=int(res.nfev))
        if float(res.fun) <= best_f:
            best_x, best_f = np.asarray(res.x), float(res.fun)
            check = _prediction(full, full, best_x)
    if x_std is not None:
        f_std = float(full(x_std))
        info["standard_full_f"] = f_std
        if f_std < best_f:
            # Nothing the optimiser found beats the standard on the full task-space: say so, keep it.
            echo(f"  {label}: no optimised design beat the standard configuration on the full task-space; "
                 "the standard is kept as the result")
            best_x, best_f = np.asarray(x_std), f_std
            info["kept"] = "standard"
            check = _prediction(reduced, full, best_x)  # the standard was in round 1's first swarm
    info["kept_full_f"] = best_f
    check.update(rounds=info["rounds"], added_samples=info["added_samples"], bound_points=GAP_POINTS)
    info["check"] = check
    echo(f"  {label}: the objective predicted {check['predicted_coverage_pct']:.2f} % of the full task, the full "
         f"task gives {check['full_coverage_pct']:.2f} % (gap {check['gap_points']:+.2f} points; "
         f"{check['kept_samples']} samples standing for {check['full_samples']})")
    return best_x, rounds, info


def _check_entry(check: dict[str, Any]) -> dict[str, Any]:
    """``info["check"]`` of :func:`optimise_verified` as results.json stores it (schema ``ReducedCheck``)."""
    keys = ("predicted_coverage_pct", "full_coverage_pct", "gap_points", "kept_samples", "full_samples", "rounds",
            "added_samples", "bound_points")
    return {k: check[k] for k in keys}


def _missed_samples(problem, design: Design) -> np.ndarray:
    """Indices of ``problem``'s task samples that ``design`` does not cover."""
    import cyclopt

    from ..workspace import inside_scaffold

    tr = problem.track
    measured = problem.options.coverage_load == "measured"
    F = tr.forces if measured else np.zeros_like(tr.positions)
    T = tr.torques if measured else np.zeros_like(tr.positions)
    weights = list(problem.options.weights) if problem.options.coverage_load != "zero" and problem.options.weights else None
    ok = inside_scaffold(design, tr.positions, tr.rotations)
    m = np.full(len(tr), -np.inf)
    if np.any(ok):
        m[ok] = cyclopt.tension_margin(design, tr.positions[ok], tr.rotations[ok], F[ok], T[ok], weights=weights,
                                       threads=problem.options.threads)
    return np.flatnonzero(m < 0)


def _merge_tracks(a: Track, b: Track) -> Track:
    order = np.argsort(np.concatenate([a.times, b.times]), kind="stable")

    def cat(x, y):
        return np.concatenate([x, y])[order]

    return Track(cat(a.times, b.times), cat(a.positions, b.positions), cat(a.rotations, b.rotations),
                 cat(a.forces, b.forces), cat(a.torques, b.torques))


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


def run_case(cfg: StudyConfig, ts_full: TaskSpace, ts_red: TaskSpace, instrument: str, case: CaseConfig, *,
             out: Path, resume: bool, executor, echo, timer=None) -> dict[str, Any]:
    """One instrument × case: standard fit, optimisation, verification, scores, misses, export.

    ``timer`` (a :class:`cyclopt.problem.timing.StageTimer`) collects where the time
    went; ``executor`` may be a :class:`cyclopt.problem.timing.TimedExecutor`, whose
    per-term times then go into the optimisation's breakdown.
    """
    from ..problem.timing import StageTimer
    from ..rotations import quaternion_from_matrix

    timer = timer or StageTimer()

    label = f"{instrument}/{case.name}"
    slug = case_slug(instrument, case.name)
    done = out / "checkpoints" / f"{slug}.case.json"
    kept = read_finished(done, echo) if resume else None
    if kept is not None:
        echo(f"{label}: finished earlier, kept ({done.name})")
        return kept
    t0 = time.perf_counter()
    icfg = cfg.instruments[instrument]
    echo(f"{label}: fitting the standard configuration ({len(cfg.standard.l_att_mm)}×{len(cfg.standard.l_entry_mm)} grid)")
    track = track_of(ts_full, instrument)
    # The seed's §IV-C standard (the case's curvature, bend from the task's mean orientation) and the
    # straight-tool one, whose basin differs: both join the first swarm.
    cp = case_problems(cfg, instrument, case, ts_full, ts_red, fit_stage=lambda: timer.stage(f"{label}/standard fit"),
                       echo=echo)  # a standard that breaks a constraint on the full task: refitted (issue 28)
    problem, full_obj, full, fit = cp.reduced, cp.full_obj, cp.full, cp.fit
    space, x_std, x_straight = problem.space, cp.x_std, cp.x_straight
    seed = seed_for(cfg.optimiser.seed, label)
    _take(executor)
    with timer.stage(f"{label}/optimisation") as st:
        x_best, rounds, info = optimise_verified(
            problem, full_obj, x_std, cfg=cfg, max_evals=cfg.optimiser.max_evals, seed=seed,
            ckpt=out / "checkpoints" / f"{slug}.ckpt", resume=resume, executor=executor, label=label, echo=echo,
            extra_initial=x_straight)
    _record_optimisation(timer, f"{label}/optimisation", executor, st.elapsed, full_obj)
    d_opt = space.to_design(x_best)
    with timer.stage(f"{label}/scores, misses and figure data"):
        s_std = _score(full, fit.design)
        s_opt = _score(full, d_opt)
        idx = _subsample_index(len(track))
        step = cfg.workspace.step_mm / 1000.0
        task = {
            "positions_m": track.positions[idx].tolist(),
            "quaternions_wxyz": quaternion_from_matrix(track.rotations[idx]).tolist(),
            "forces_n": track.forces[idx].tolist(),
            "times_s": track.times[idx].tolist(),
            "n_samples_total": len(track),
            "load": load_label(icfg),
        }
        seedvals = SEED_TABLES.get((instrument, case.name), {})
        from .seedcompare import seed_extras  # area sensitivity and causes (issue 12)

        def entry(s: _Scored, **extra):
            from ..diagnose import miss_causes

            e = {"design": s.design.to_dict(), "task_coverage_pct": s.coverage_pct, "area_cm2": s.area_cm2,
                 "violations_mm": violation_mm(full, vector_of(s.design, space))}  # flagged wherever printed
            e.update(_figure_data(full, s.design, track, idx, step))
            e["misses"] = miss_causes(s.design, track, full.options).to_dict(view=400)
            e.update(extra)
            return e

        result = {
            "instrument": instrument, "case": case.name, "bowel_diameter_m": case.bowel_diameter_mm / 1000.0,
            "task": task, "view_sample": int(len(idx) // 2),
            "standard": entry(s_std, grid=_grid_entry(fit), seed_coverage_pct=seedvals.get("standard_pct"),
                              seed_area_cm2=seedvals.get("standard_cm2"), **seed_extras(full, s_std.design, causes=True)),
            "optimised": entry(s_opt, history=_history(rounds, cfg.optimiser.method), wall_time_s=time.perf_counter() - t0,
                               seed_coverage_pct=seedvals.get("optimised_pct"),
                               seed_area_cm2=seedvals.get("optimised_cm2"), **seed_extras(full, s_opt.design)),
            "reduced_check": _check_entry(info["check"]),
            "_seed": seed,
            "_optimiser": {"nfev": [int(r.nfev) for _, r in rounds], "stop": [str(r.stop) for _, r in rounds], **info},
        }
        refit = violating_standard_entry(cp.standard, full)  # the seed-style fit the admissible one replaced
        if refit is not None:
            result["violating_standard"] = refit
    known = best_known_for(cfg, label)
    if known is not None:
        result["best_known"] = known
    spread = seed_spread_for(cfg, label)
    if spread is not None:
        result["seed_spread"] = spread
    takes = what_it_takes_for(cfg, label)
    if takes is not None:
        best_lever = max((r["coverage_pct"] for r in takes["levers"]), default=0.0)
        if s_opt.coverage_pct > best_lever + 0.05:
            # The explore table is a smaller, single-method search: say when this run did better unchanged.
            takes["answer"] += (f"; this run reaches {s_opt.coverage_pct:.1f} % with no change (its search is "
                                f"larger than the explore's {takes['evals_per_lever']} evaluations × "
                                f"{takes['seeds']} start(s) per lever)")
        result["what_it_takes"] = takes
    if cfg.export_parts:
        with timer.stage(f"{label}/export"):
            result["optimised"]["export"] = export_part(out, slug, {instrument: d_opt}, track,
                                                        {"task": cfg.task.label, "case": case.name,
                                                         "instrument": instrument, "design": "optimised"},
                                                        write_violations=cfg.export_violations)
            for v in result["optimised"]["export"]["violations"]:
                echo(f"  {label}: the optimised part breaks a printing rule: {v}"
                     + ("" if cfg.export_violations else " (no mesh written; export_violations = true writes it)"))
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
    from ..problem.timing import optimisation_breakdown

    stats = _take(executor)
    if stats is not None:
        timer.record(name, optimisation_breakdown(stats, wall_s))
    timer.record(f"{name} (verification on the full task, inside it)",
                 {"wall_s": float(full_obj.times.get("total", 0.0))})


def best_known_for(cfg: StudyConfig, key: str) -> dict[str, Any] | None:
    """The stored best-known design of a case (``bench/bestknown``), when this study's task is the one
    it was found on (the default synthetic ESD recording, seed 0); None otherwise."""
    from .bestknown import load_bestknown, task_tag

    tag = task_tag(cfg.task)
    entry = load_bestknown(missing_ok=True).get(key)
    if entry is None or entry.get("task_tag") != tag:
        return None
    keep = ("coverage_pct", "area_cm2", "volume_cm3", "method", "seed", "evaluations_used", "ratio_to_default",
            "command", "design_file")
    return {k: entry[k] for k in keep if k in entry} | {"source": f"bench/bestknown ({tag})"}


def seed_spread_for(cfg: StudyConfig, key: str) -> dict[str, Any] | None:
    """The stored seed-to-seed spread of a case (``bench/spread-results.json``, ``python bench/spread.py``),
    when this study's task and preset budget are the ones it was measured with; None otherwise."""
    from .bestknown import load_spread, task_tag

    data = load_spread()
    if data is None or data["task"] != task_tag(cfg.task) or data.get("max_evals_per_start") != cfg.optimiser.max_evals:
        return None
    entry = data["cases"].get(key)
    if entry is None:
        return None
    keep = ("seeds", "coverage_pct", "median_pct", "min_pct", "max_pct", "range_pp")
    return {k: entry[k] for k in keep} | {"source": f"bench/spread-results.json ({data['command']}; {data['task']})"}


def what_it_takes_for(cfg: StudyConfig, key: str) -> dict[str, Any] | None:
    """The stored "what it takes to reach the target" of a case (``cyclopt explore``, results in
    ``bench/explore-results/``), when this study's task is the one they were measured on; None otherwise."""
    from .bestknown import bestknown_dir, task_tag

    path = bestknown_dir().parent / "explore-results" / f"{key.split('/', 1)[0]}.json"
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    if data.get("task_tag") != task_tag(cfg.task):
        return None
    case = next((c for c in data["cases"] if c["case"] == key), None)
    if case is None:
        return None
    return {"answer": case["answer"], "target_pct": data["target_pct"], "evals_per_lever": data["evals_per_lever"],
            "seeds": data["seeds"], "method": data["method"],
            "levers": [{"lever": r["lever"], "coverage_pct": r["coverage_pct"]} for r in case["rows"]],
            "source": f"bench/explore-results/{path.name} (cyclopt explore; {data['task_tag']})"}


def export_part(out: Path, slug: str, designs: dict[str, Design], track: Track | None,
                provenance: dict[str, Any], *, write_violations: bool = False) -> dict[str, Any]:
    """Write the printable part of ``designs`` to ``out/export/<slug>/``; the schema's ``PartExport``.

    The rules are checked first: a design that breaks one is reported (``violations``, the
    console and the report say which rule) and no part is written for it, so everything in
    ``out/export/`` can be made; ``write_violations`` writes it anyway, listed on its sheet."""
    from ..export import ExportOptions, check_designs, export_case
    from ..report.schema import array_to_list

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


def _check_export_extra(cfg: StudyConfig) -> None:
    import importlib.util

    from .config import ConfigError

    missing = [m for m in ("trimesh", "manifold3d") if importlib.util.find_spec(m) is None]
    if cfg.export_parts and missing:
        raise ConfigError(f"export_parts = true needs the 'export' extra ({', '.join(missing)} not installed): "
                          "pip install 'cyclopt[export]', or set export_parts = false")


def _designs(out: Path) -> Path:
    p = out / "designs"
    p.mkdir(exist_ok=True)
    return p


def _seed_columns(cfg: StudyConfig) -> dict[str, Any]:
    """The baseline's seed columns: the seed's volumes when the set-up is the seed's, else none and
    what differs (the baseline is then the study's own, issue 26)."""
    differs = baseline_differences(cfg)
    if not differs:
        return {}
    return {"seed_standard_volume_cm3": None, "seed_optimised_volume_cm3": None, "differs_from_seed": differs}


def run_baseline(cfg: StudyConfig, *, out: Path, resume: bool, executor, echo, timer=None) -> dict[str, Any]:
    """The seed's §II-C comparison on the mock-up simple task (dexterous volume, straight tool)."""
    from ..problem.timing import StageTimer

    timer = timer or StageTimer()

    done = out / "checkpoints" / "baseline.case.json"
    kept = read_finished(done, echo) if resume else None
    if kept is not None:
        echo("baseline: finished earlier, kept")
        return kept
    t0 = time.perf_counter()
    echo("baseline (seed §II-C): mock-up simple task, standard vs optimised, dexterous volume")
    with timer.stage("baseline/standard fit"):
        # Same size limits: same scaffold, the standard's tool length, straight tool; the seed's measure.
        problem, full, fit, track = build_baseline(cfg)
    space = problem.space
    x_std = vector_of(fit.design, space)
    seed = seed_for(cfg.optimiser.seed, "baseline")
    _take(executor)
    with timer.stage("baseline/optimisation") as st:
        x_best, _, info = optimise_verified(
            problem, full, x_std, cfg=cfg, max_evals=cfg.baseline_max_evals or cfg.optimiser.max_evals, seed=seed,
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
        "orientation_range_deg": cfg.workspace.yaw_deg,
        "reduced_check": _check_entry(info["check"]),
        "task_positions_m": track.positions[_subsample_index(len(track), 400)].tolist(),
        **({"best_known": known} if (known := best_known_for(cfg, "baseline")) is not None else {}),
        **_seed_columns(cfg),
        "_seed": seed,
        "_wall_time_s": time.perf_counter() - t0,
    }
    save_design(fit.design, _designs(out) / "baseline-standard.json")
    save_design(d_opt, _designs(out) / "baseline-optimised.json")
    atomic_write_json(done, result)
    echo(f"baseline: standard {s_std.volume_cm3:.2f} cm³ ({s_std.coverage_pct:.0f} % of the task) → optimised "
         f"{s_opt.volume_cm3:.2f} cm³ ({s_opt.coverage_pct:.0f} %)")
    return result


# --------------------------------------------------------------------- tables
def study_title(cfg: StudyConfig) -> str:
    """The report's title: what was studied, on which data (never a fixed "synthetic ESD")."""
    what = "ESD case study" if cfg.name.startswith("esd") else f"case study “{cfg.name}”"
    return f"CYCLOPS {what} on the {cfg.task.label}" if cfg.task.synthetic else f"CYCLOPS {what} on {cfg.task.label}"


def format_tables(results) -> str:
    """The seed's Tables I and II (and the baseline) as terminal text."""
    lines = []
    def cell(v, fmt):
        return "—" if v is None else format(v, fmt)

    if results.baseline is not None:
        b = results.baseline
        title = ("Baseline (seed §II-C)" if not b.differs_from_seed else
                 "Baseline, this study's own set-up (" + "; ".join(b.differs_from_seed) + "): not the seed's")
        lines += [
            f"{title}, dexterous workspace volume, cm³   [mock-up task: synthetic]",
            f"  {'':12}{'ours':>10}{'seed':>10}",
            f"  {'standard':12}{b.standard.dexterous_volume_cm3:>10.2f}{cell(b.seed_standard_volume_cm3, '.2f'):>10}",
            f"  {'optimised':12}{b.optimised.dexterous_volume_cm3:>10.2f}{cell(b.seed_optimised_volume_cm3, '.2f'):>10}",
            f"  {'ratio':12}{b.ratio:>10.2f}{cell(b.seed_ratio, '.2f'):>10}",
            "",
        ]

    task = results.meta.task_label or ("synthetic" if results.meta.synthetic else "recorded")

    for title, key, seed_key, fmt in (
        ("Table I: task-space reached, %", "task_coverage_pct", "seed_coverage_pct", ".1f"),
        ("Table II: workspace cross-section area, cm²", "area_cm2", "seed_area_cm2", ".2f"),
    ):
        lines.append(f"{title}   [task-space: {task}]")
        lines.append(f"  {'instrument':10} {'case':26}{'standard':>10}{'optimised':>11}{'seed std':>10}{'seed opt':>10}")
        for c in results.cases:
            fs, fo = ("!" if d.violations_mm else " " for d in (c.standard, c.optimised))
            fs = "*" if fs == " " and c.violating_standard is not None else fs  # refitted: lines below
            lines.append(
                f"  {c.instrument:10} {c.case:26}{getattr(c.standard, key):>9{fmt}}{fs}{getattr(c.optimised, key):>10{fmt}}"
                f"{fo}{cell(getattr(c.standard, seed_key), fmt):>10}{cell(getattr(c.optimised, seed_key), fmt):>10}"
            )
        lines.append("")
    from ..report.flags import case_flag_lines

    lines += case_flag_lines(results.cases)
    lines.append("Seed columns: the seed's published values (Tables I-II, arXiv:1712.03720), measured on its "
                 "unpublished recording; '—' where it publishes none.")
    known = [c for c in results.cases if c.best_known]
    if known:
        lines += ["", f"Best known vs this run, % of the task-space reached   [task-space: {task}]",
                  f"  {'instrument':10} {'case':26}{'this run':>10}{'best known':>12}{'gap, pts':>10}  method, evaluations"]
        for c in known:
            bk = c.best_known
            gap = bk["coverage_pct"] - c.optimised.task_coverage_pct
            lines.append(f"  {c.instrument:10} {c.case:26}{c.optimised.task_coverage_pct:>10.1f}{bk['coverage_pct']:>12.1f}"
                         f"{gap:>10.1f}  {bk.get('method', '?')}, {bk.get('evaluations_used', '?')}")
        lines.append("Best known: the best design of the long searches in bench/bestknown/ (python bench/bestknown.py); "
                     "a negative gap means this run found better.")
    takes = [c for c in results.cases if c.what_it_takes]
    if takes:
        t0 = takes[0].what_it_takes
        lines += ["", f"What it takes to reach {t0['target_pct']:g} % (cyclopt explore, {t0['evals_per_lever']} "
                      f"evaluations × {t0['seeds']} start(s) per lever, bench/explore-results/; synthetic task)"]
        lines += [f"  {c.instrument:10} {c.case:26}{c.what_it_takes['answer']}" for c in takes]
    return "\n".join(lines)


# ------------------------------------------------------------------------ run
def _when_done(future):
    """An iterable over ``future``'s result (a list of paths), waiting for it only when iterated."""
    yield from future.result()


def _make_executor(cfg: StudyConfig, executor_spec: str | None):
    if executor_spec:
        from ..parallel import connect

        return connect(executor_spec)
    if cfg.optimiser.workers > 1:
        from ..optim.evaluate import ProcessPool

        return ProcessPool(cfg.optimiser.workers)
    return None


def task_summary_of(ts: TaskSpace, scaffold_length: float) -> dict[str, Any]:
    """results.json's ``meta.task_summary``: samples per instrument and the impossible poses
    (:func:`cyclopt.data.contact.impossible_poses`, instruments checked back to the scaffold's
    distal plane ``x = scaffold_length``, m)."""
    from ..data.contact import impossible_poses

    return {"samples": {k: len(ts[k]) for k in ts.instruments},
            "impossible_poses": impossible_poses(ts, distal_plane_x=scaffold_length).to_dict()}


def run_study(cfg: StudyConfig, out: str | Path = "out", *, resume: bool = False, force: bool = False,
              executor_spec: str | None = None, echo: Callable[[str], Any] | None = None,
              command: str | None = None, report: bool = True, resume_hint: str | None = None,
              manifest: dict[str, Any] | None = None, keep: Keep | None = None, plotly_js: str = "inline"):
    """Run the baseline comparison and the ESD case study; write ``out/``.

    One live run per folder: ``out/.cyclopt.lock`` is held while it runs
    (:func:`cyclopt.study.outdir.run_lock`). ``manifest`` (what the command line
    ran: verb, preset, configuration file, executor) goes to ``out/run.json`` with
    ``resume_hint``, the command that continues the run, also printed on Ctrl-C.

    Parameters
    ----------
    cfg : StudyConfig
    out : path
        Output folder; refused if it holds results, unless ``resume`` or ``force``.
    resume : bool
        Continue an interrupted run from its checkpoints.
    force : bool
        Delete a previous run's results and start afresh.
    executor_spec : str, optional
        ``"local:N"`` or ``"tcp://host:port"`` (Dask), else local processes per ``cfg.optimiser.workers``.
    keep : Keep, optional
        What the finished run keeps beyond its results (default: no checkpoints, no synthetic
        recording, no pretty copy); a resumed run also keeps what the run it continues asked for.
    plotly_js : {"inline", "file"}
        The report's plotly.js: inside report.html, or plotly.min.js beside it.

    Returns
    -------
    cyclopt.report.schema.Results
    """
    command = command or " ".join(["cyclopt", *sys.argv[1:]])
    echo = echo or (lambda s: print(s, flush=True))
    # A recording read from files is loaded and checked before anything is written to ``out``
    # (no lock, no run.json, no deleted results on bad input); a synthetic one is generated
    # (into out/recording when kept), so it is checked once it is made.
    task = None
    if not cfg.task.synthetic:
        task = load_study_task(cfg, cfg.task, echo=echo)
        studied_config(cfg, {cfg.task.label: task})  # a hand the configuration requires: refused here
    with run_lock(out, command):
        return _run_study(cfg, Path(out), resume=resume, force=force, executor_spec=executor_spec, echo=echo,
                          command=command, report=report, resume_hint=resume_hint, manifest=manifest, task=task,
                          keep=keep or Keep(), plotly_js=plotly_js)


def _run_study(cfg: StudyConfig, out: Path, *, resume: bool, force: bool, executor_spec: str | None, echo,
               command: str, report: bool, resume_hint: str | None, manifest: dict[str, Any] | None,
               task: TaskSpace | None, keep: Keep, plotly_js: str = "inline"):
    from ..report.schema import Results, collect_meta, load_results, save_results

    _check_export_extra(cfg)
    if resume:
        keep = keep.resumed(read_manifest(out))
    out = prepare_out_dir(out, resume=resume, force=force)
    hint = resume_hint or f"cyclopt run --resume --out {out}"
    recording = regeneration(cfg.task, keep.recording)
    write_manifest(out, **(manifest or {}), resume=hint, finished=False, keep=keep.as_dict(), recording=recording)
    t0 = time.perf_counter()
    dump_config(cfg, out / "config.resolved.toml")
    timings: dict[str, float] = {}
    from ..problem.timing import StageTimer, TimedExecutor

    timer = StageTimer()
    executor = TimedExecutor(_make_executor(cfg, executor_spec))
    try:
        t = time.perf_counter()
        with timer.stage("task-space preparation"):
            # A synthetic recording is regenerable from its seed (``recording``): written to out/ only when kept.
            ts = task if task is not None else load_study_task(
                cfg, cfg.task, out_dir=out / "recording" if keep.recording else None, echo=echo)
            # A hand the recording lacks is skipped (with a note): its cases, and the bimanual stage.
            cfg = studied_config(cfg, {cfg.task.label: ts}, echo)
            red = reduce_for_optimisation(ts, cfg.task.max_samples)
        counts = {k: f"{len(ts[k])} → {len(red[k])}" for k in ts.instruments}
        echo(f"task-space: samples per instrument (full → reduced for optimisation): {counts}")
        task_summary = task_summary_of(ts, cfg.design.scaffold_length_mm * 1e-3)
        echo(format_impossible(task_summary["impossible_poses"]))
        timings["task-space"] = time.perf_counter() - t
        from .caseruns import bimanual_on, case_jobs, run_jobs

        jobs = case_jobs(cfg)
        done, walls, bimanual_parts = run_jobs(cfg, ts, red, jobs, out=out, resume=resume, executor=executor,
                                               echo=echo, timer=timer, executor_spec=executor_spec)
        timings.update(walls)
        baseline = done[0] if cfg.baseline else None
        cases = done[1:] if cfg.baseline else done
        bimanual = None
        if bimanual_on(cfg):
            from .bimanual import run_bimanual

            t = time.perf_counter()
            with timer.stage("bimanual"):
                bimanual = run_bimanual(cfg, ts, cases, out=out, resume=resume, executor=executor, echo=echo,
                                        config=cfg.bimanual, computed=bimanual_parts)
            timings["bimanual"] = time.perf_counter() - t
    except KeyboardInterrupt:
        raise StudyInterrupted(f"checkpoints kept in {out / 'checkpoints'}: "
                               f"continue with `{hint}`") from None
    finally:
        executor.shutdown()
    timings["total"] = time.perf_counter() - t0
    seeds = {"task": cfg.task.seed, "optimiser": cfg.optimiser.seed}
    if baseline is not None:
        seeds["baseline"] = baseline.pop("_seed")
        baseline.pop("_wall_time_s", None)
    for c in cases:
        seeds[f"{c['instrument']}/{c['case']}"] = c.pop("_seed")
        c.pop("_optimiser", None)
    meta = collect_meta(
        seeds=seeds, timings_s=timings, config=cfg.model_dump(), synthetic=cfg.task.synthetic,
        command=command,
        title=study_title(cfg), task_label=cfg.task.label,
        task_files=[Path(p).name for p in (cfg.task.path, cfg.task.motive, cfg.task.ft) if p],
        task_summary=task_summary,
        recording=recording,
        breakdown=timer.as_dict(),
        # The report states that the task-space is synthetic from ``synthetic`` itself.
    )
    results = Results(meta=meta, baseline=baseline, cases=cases, bimanual=bimanual)
    if results.cases:  # the seed paper's claims checked here, so the report only renders them
        from ..report.schema import PaperClaim
        from .seedcompare import paper_claims

        results = results.model_copy(update={"paper_claims": [PaperClaim(**r) for r in paper_claims(results)]})
    save_results(results, out / RESULTS_NAME, pretty=keep.pretty_results)
    # What the file holds (float32 arrays as float32): the report is then the one `cyclopt report` makes.
    results = load_results(out / RESULTS_NAME)
    if report:
        from ..report import write_figures, write_report
        from ..report.figures import figures_dir

        with timer.stage("figures and report"):
            if cfg.optimiser.workers > 1:
                # The static figures (matplotlib) in a second process while the HTML report is built;
                # the report reads them last (its static section), so it waits only if they are not done.
                from ..optim.evaluate import ProcessPool

                with ProcessPool(1) as pool:
                    later = pool.submit(write_figures, results, figures_dir(out))
                    write_report(results, out, figures=_when_done(later), plotly_js_mode=plotly_js)
            else:
                write_report(results, out, figures=write_figures(results, figures_dir(out)), plotly_js_mode=plotly_js)
        # The report's own time is known only once it is written: results.json gets it too.
        meta = meta.model_copy(update={"breakdown": timer.as_dict()})
        results = results.model_copy(update={"meta": meta})
        save_results(results, out / RESULTS_NAME, pretty=keep.pretty_results)
    write_manifest(out, finished=True)
    finish_out_dir(out, keep, echo)  # only now: an interrupted run keeps its checkpoints for --resume
    return results
