"""The verification round: optimise on the reduced task-space, then check (and correct) on the full one.

The case study optimises on a task-space reduced for speed (:func:`cyclopt.study.build.reduce_for_optimisation`)
and scores on the full one. :func:`optimise_verified` runs the rounds: the first on the reduced set, then
rounds that grow the set with the full-task samples the prediction gets wrong (constraint generation), and a
last small round on the full task when the prediction is still off. The budget split (:data:`FIRST_ROUND`,
:data:`GROW_ROUNDS`, :data:`FULL_ROUND`) and the pick of the added samples (:func:`pick_added`, at most
:data:`MAX_ADDED`) are shared with the bimanual case's ``verify=True`` round
(:func:`cyclopt.study.bimanual.run_bimanual_case`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..data.reduce import representation
from ..data.taskspace import Track
from ..design import Design
from ..feasibility import tension_margin
from ..problem import DesignProblem
from ..workspace import inside_scaffold
from .build import run_optimiser

__all__ = ["Start", "OptimiserPlan", "FIRST_ROUND", "FULL_ROUND", "FULL_ROUND_MAX", "GROW_ROUNDS", "MAX_ADDED", "GAP_POINTS",
           "optimise_verified", "check_entry", "missed_samples", "first_round_evals", "pick_added"]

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


@dataclass(frozen=True)
class Start:
    """One start of a job's first round: ``method`` with its ``options`` (the keywords of
    :func:`cyclopt.optim.minimize`, ``method`` among them), its own ``rng_seed`` and budget."""

    method: str
    options: Mapping[str, Any]
    rng_seed: int
    max_evals: int


@dataclass(frozen=True)
class OptimiserPlan:
    """How one job optimises (see the module notes).

    Attributes
    ----------
    study : str
        The study's name: the prefix of every checkpoint's problem id.
    max_evals : int
        The job's whole budget (first round, verification rounds and the full-task round).
    rng_seed : int
        The job's random seed; start ``k`` has ``rng_seed + 1000 k``, the rounds after it their offsets.
    starts : tuple of Start
        The first round, in order (``optimiser.portfolio``, else ``starts`` × ``method``).
    options : mapping of method → mapping
        Every method's :func:`cyclopt.optim.minimize` keywords, for the rounds after the first.
    """

    study: str
    max_evals: int
    rng_seed: int
    starts: tuple[Start, ...]
    options: Mapping[str, Mapping[str, Any]]


def first_round_evals(max_evals: int) -> int:
    """Evaluations of the first round out of ``max_evals`` (:data:`FIRST_ROUND` of it, at least one)."""
    return max(1, int(round(max_evals * FIRST_ROUND)))


def pick_added(candidates: np.ndarray, max_added: int = MAX_ADDED) -> np.ndarray:
    """At most ``max_added`` of the (K,) sample indices ``candidates``, evenly spread over them (in order):
    the full-task samples a verification round joins to the optimisation set."""
    return candidates[np.unique(np.linspace(0, candidates.size - 1, min(max_added, candidates.size)).round().astype(int))]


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
    owner, _ = representation(full.track, problem.track)
    miss_full = np.zeros(len(full.track), bool)
    miss_full[missed_samples(full, design)] = True
    miss_kept = np.zeros(len(problem.track), bool)
    miss_kept[missed_samples(problem, design)] = True
    return np.flatnonzero(miss_full != miss_kept[owner])


def _grown(problem, full, add: np.ndarray):
    """``problem`` with the full-task samples ``add`` joined to its task, re-weighted if it was weighted."""
    track = _merge_tracks(problem.track, full.track.subset(add))
    w = None if problem.sample_weights is None else representation(full.track, track)[1]
    return DesignProblem(problem.space, track, problem.options, sample_weights=w)


def optimise_verified(reduced, full, x_std, *, plan: OptimiserPlan, ckpt: Path, resume: bool, executor, label: str,
                      echo, extra_initial=None):
    """Optimise on the reduced task-space, then verify on the full one.

    Round 1 optimises on ``reduced`` (the standard's vector, and ``extra_initial`` — the straight-tool
    standard — in the first swarm), once per start of ``plan`` (:class:`OptimiserPlan`: each start's
    method, options, seed and budget; ``portfolio``, else ``starts`` × ``method``);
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
    max_evals, seed = plan.max_evals, plan.rng_seed
    n1 = first_round_evals(max_evals)
    rounds, f_fulls = [], []
    for k, first in enumerate(plan.starts):
        # Each start has its own seed and checkpoint; start 0 keeps the plain names.
        tag = "" if k == 0 else f".s{k}"
        res = run_optimiser(reduced, init, first.options, study=plan.study, max_evals=first.max_evals,
                            rng_seed=first.rng_seed, checkpoint=ckpt.with_name(ckpt.stem + tag + ckpt.suffix),
                            resume=resume, executor=executor, label=label + ("" if k == 0 else f" (start {k + 1})"),
                            echo=echo)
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
        pick = pick_added(add)
        problem = _grown(problem, full, pick)
        echo(f"  {label}: the best design's verdict differs from its representative's at {add.size} full-task "
             f"samples; round {r} adds {pick.size} of them ({len(problem.track)} samples)")
        start = np.vstack([x_cur] + ([] if x_std is None else [x_std]))
        res = run_optimiser(problem, start, plan.options[res1["method"]], study=plan.study, max_evals=budget,
                            rng_seed=seed + r - 1, checkpoint=ckpt.with_name(ckpt.stem + f".r{r}" + ckpt.suffix),
                            resume=resume, executor=executor, label=label + f" (round {r})", echo=echo)
        rounds.append((f"round {r}", res))
        x_cur, f_cur_red, f_cur_full = np.asarray(res.x), float(res.fun), float(full(res.x))
        info.update(rounds=len(rounds) - len(plan.starts) + 1,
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
        res = run_optimiser(full, start, plan.options["hybrid"], study=plan.study, max_evals=full_budget,
                            rng_seed=seed + 10, checkpoint=ckpt.with_name(ckpt.stem + ".full" + ckpt.suffix),
                            resume=resume, executor=executor, label=label + " (full task)", echo=echo)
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


def check_entry(check: dict[str, Any]) -> dict[str, Any]:
    """``info["check"]`` of :func:`optimise_verified` as results.json stores it (schema ``ReducedCheck``)."""
    keys = ("predicted_coverage_pct", "full_coverage_pct", "gap_points", "kept_samples", "full_samples", "rounds",
            "added_samples", "bound_points")
    return {k: check[k] for k in keys}


def missed_samples(problem, design: Design) -> np.ndarray:
    """Indices of ``problem``'s task samples that ``design`` does not cover."""
    tr = problem.track
    F, T, weights = problem.options.coverage_loads(tr)
    ok = inside_scaffold(design, tr.positions, tr.rotations)
    m = np.full(len(tr), -np.inf)
    if np.any(ok):
        m[ok] = tension_margin(design, tr.positions[ok], tr.rotations[ok], F[ok], T[ok], weights=weights,
                                       threads=problem.options.threads)
    return np.flatnonzero(m < 0)


def _merge_tracks(a: Track, b: Track) -> Track:
    order = np.argsort(np.concatenate([a.times, b.times]), kind="stable")

    def cat(x, y):
        return np.concatenate([x, y])[order]

    return Track(cat(a.times, b.times), cat(a.positions, b.positions), cat(a.rotations, b.rotations),
                 cat(a.forces, b.forces), cat(a.torques, b.torques))


