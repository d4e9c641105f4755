"""The many-recording study's robust designs and its guarantees (issue 28 items 1 and 3).

- ``[objective.robust]`` (:class:`RobustConfig`, mm / degrees / N): the neighbourhood a sample
  must hold for the robust designs (``robust-<aggregation>`` methods of ``[cohort]
  robust_aggregations``), as :class:`cyclopt.problem.RobustOptions` (SI) of their objective.
- :func:`violation_mm`: a design's constraint violations on a full task, in mm, so every
  coverage printed can say whether the design breaks a constraint there.
- :func:`keep_better`: the study's answer is the better of the optimised design and the
  (admissible) standard under the objective the design was optimised with, on the full
  training task, and it says which won.
- :func:`constraint_round`: a fold's optimised design checked against the constraints on the full
  training recordings (the optimiser sees the reduced ones only) and, when it breaks one, optimised
  again on the reduced sets grown with the samples where it breaks them.
- :func:`violating_standard_entry`: the case study's record of a seed-style standard that broke
  a constraint on the full task, kept beside the admissible standard that replaced it.

Examples
--------
>>> RobustConfig().options().size > 1
True
>>> method_name("pooled", robust=True)
'robust-pooled'
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from ..problem import RobustOptions
from .config import FrozenModel

__all__ = ["CONSTRAINT_ROUND", "ObjectiveConfig", "RobustConfig", "constraint_round", "keep_better", "method_name",
           "violating_samples", "violating_standard_entry", "violation_mm"]

#: Violation amounts below this (m) are rounding, not a broken constraint.
VIOLATION_TOL = 1e-9
#: Share of ``optimiser.max_evals`` a fold's full-task constraint round may spend (on top of the
#: optimisation's own budget; only folds whose design breaks a constraint on the full task pay it).
CONSTRAINT_ROUND = 0.25
#: Rounds at most (each grows the sets again with the samples the last design breaks).
CONSTRAINT_ROUNDS = 2
#: Violating samples added to each training recording's reduced set per round, at most.
MAX_ADDED = 60


class RobustConfig(FrozenModel):
    """``[objective.robust]``: a sample counts as covered only if its neighbourhood is
    (``docs/objective.md``, "Robust coverage"). The defaults are the setting that gave the
    highest held-out coverage on the leave-one-out cohort (``docs/study.md``)."""

    delta_mm: float = Field(1.0, ge=0, le=20, description="position offsets ± along x, y, z of S, mm")
    eps_deg: float = Field(0.0, ge=0, le=30, description="tip tilted ± about its own y and z axes, degrees")
    load_factor: float = Field(1.0, ge=0, le=10, description="measured tip load scaled by this")
    margin_N: float = Field(0.0, ge=0, le=100, description="tension margin required at every stencil pose, N")

    def options(self) -> RobustOptions:
        """The objective's :class:`~cyclopt.problem.RobustOptions` (SI)."""
        return RobustOptions(delta=self.delta_mm / 1000.0, eps=math.radians(self.eps_deg),
                             load_factor=self.load_factor, margin=self.margin_N)


class ObjectiveConfig(FrozenModel):
    """``[objective]`` of a many-recording study."""

    robust: RobustConfig = RobustConfig()


def method_name(aggregation: str, *, robust: bool) -> str:
    """The study's name of a method: the aggregation, or ``robust-<aggregation>``."""
    return f"robust-{aggregation}" if robust else aggregation


def violation_mm(problem, x) -> dict[str, float]:
    """The constraints vector ``x`` breaks on ``problem``'s task: ``{name: amount in mm}``
    (empty when admissible; ``bounds`` mixes mm and mrad, as the objective's amount does)."""
    if x is None:
        return {}
    v = problem.violations(np.asarray(x, float))
    return {k: 1000.0 * float(a) for k, a in v.items() if a > VIOLATION_TOL}


def keep_better(problem, x_opt, x_std) -> tuple[np.ndarray, str, float, float | None]:
    """``(x, kept, f_opt, f_std)``: the better of the optimised and the standard vector under
    ``problem`` (the objective the design was optimised with, on the full training task);
    ``kept`` is ``"optimised"`` or ``"standard"`` (a tie keeps the optimised design)."""
    f_opt = float(problem(np.asarray(x_opt, float)))
    if x_std is None:
        return np.asarray(x_opt, float), "optimised", f_opt, None
    f_std = float(problem(np.asarray(x_std, float)))
    if f_std < f_opt:
        return np.asarray(x_std, float), "standard", f_opt, f_std
    return np.asarray(x_opt, float), "optimised", f_opt, f_std


def violating_standard_entry(standard, full) -> dict | None:
    """results.json's ``violating_standard`` of a case (schema ``ViolatingStandard``), or None.

    ``standard``: :class:`cyclopt.study.build.AdmissibleStandard` (None, or a seed-style fit that
    is admissible: nothing to record); ``full``: the case's problem on the full task, which scores
    the seed-style fit as the table scores its designs (coverage %, dexterous area cm²)."""
    if standard is None or not standard.violation_mm:
        return None
    fit = standard.fit
    cov = 100.0 * float(full.coverage(fit.design)[0])
    area = float(full.workspace(fit.design, "area")[0]) * 1e4
    return {"design": fit.design.to_dict(), "task_coverage_pct": cov, "area_cm2": area,
            "violations_mm": dict(standard.violation_mm), "l_att_m": float(fit.l_att),
            "l_entry_m": float(fit.l_entry), "replaced": bool(standard.replaced), "reason": standard.reason or None}


def violating_samples(problem, x) -> np.ndarray:
    """Indices of ``problem``'s task samples at which vector ``x`` breaks a pose-dependent
    constraint: two tendons closer than the clearance, or (when ``options.origin`` makes it a
    constraint) the tool origin outside the scaffold. The other constraints do not depend on the
    pose: a reduced task shows them as the full one does."""
    from ..problem import tendon_distances, tool_origins

    tr, o = problem.track, problem.options
    g = problem.space.arrays(np.asarray(x, float))
    dist, _ = tendon_distances(g, tr.positions, tr.rotations, clearance=o.clearance, near=o.near)
    bad = np.max(np.maximum(0.0, o.clearance - dist), axis=1) > VIOLATION_TOL  # (N,)
    if o.origin != "coverage":
        org, _ = tool_origins(g, tr.positions, tr.rotations)
        out = (np.maximum(0.0, np.hypot(org[:, 1], org[:, 2]) - g["R_s"]) + np.maximum(0.0, -org[:, 0])
               + np.maximum(0.0, org[:, 0] - g["L_s"]))
        bad |= out > VIOLATION_TOL
    return np.flatnonzero(bad)


def constraint_round(make_problem, reduced, full, x, x_std, *, max_evals: int, seed: int, minimize_options: dict,
                     echo=None, label: str = "") -> tuple[np.ndarray, dict]:
    """A fold's full-task constraint round (the cohort's ``optimise_verified``, for constraints).

    Parameters
    ----------
    make_problem : callable
        ``make_problem(tracks) -> AggregateProblem`` with the fold's objective (aggregation, robust option).
    reduced, full : sequence of Track
        The training recordings as the optimiser saw them (reduced) and in full.
    x, x_std : (D,) arrays
        The optimised design and the (admissible) standard (None: none), rows of each round's first swarm.
    max_evals : int
        Evaluations of the whole round (split over at most :data:`CONSTRAINT_ROUNDS` rounds).
    minimize_options : dict
        :func:`cyclopt.optim.minimize` keywords (the study's method and its options).

    Returns
    -------
    (x, info)
        The better design under the fold's objective on the full recordings (an admissible design
        always beats one that breaks a constraint: band 1), and ``info``: ``rounds`` (0: the design was
        admissible), ``violation_before_mm`` / ``violation_after_mm`` ({constraint: mm} on the full
        training recordings, pooled), ``added_samples``, ``evaluations``, ``kept`` (``"round"`` or
        ``"optimised"``).
    """
    from ..optim import minimize
    from .aggregate import pool_tracks

    echo = echo or (lambda s: None)
    x = np.asarray(x, float)
    judge = make_problem(full)
    before = violation_mm(judge.pooled, x)
    info: dict = {"rounds": 0, "violation_before_mm": before, "violation_after_mm": before, "added_samples": 0,
                  "evaluations": 0, "kept": "optimised"}
    if not before or max_evals <= 0:
        return x, info
    what = ", ".join(f"{k} by {a:.2f} mm" for k, a in before.items())
    echo(f"{label}: the optimised design breaks {what} on the full training recordings; constraint round")
    tracks = list(reduced)
    best_x, best_f = x, float(judge(x))
    cur = x
    per_round = max(1, max_evals // CONSTRAINT_ROUNDS)
    seen = [np.zeros(len(f), bool) for f in full]  # samples added so far, per recording
    for r in range(CONSTRAINT_ROUNDS):
        added = 0
        for k, (t, f) in enumerate(zip(tracks, full)):
            idx = violating_samples(judge.problems[k], cur)
            idx = idx[~seen[k][idx]]
            if idx.size:
                pick = idx[np.unique(np.linspace(0, idx.size - 1, min(MAX_ADDED, idx.size)).round().astype(int))]
                seen[k][pick] = True
                tracks[k] = pool_tracks([t, f.subset(pick)])
                added += int(pick.size)
        if not added:
            break
        problem = make_problem(tracks)
        start = np.vstack([cur] + ([] if x_std is None else [np.asarray(x_std, float)]))
        res = minimize(problem, problem.bounds, rng=seed + r, max_evals=per_round, periodic=problem.periodic,
                       initial=start, **minimize_options)
        cur = np.asarray(res.x, float)
        f_cur = float(judge(cur))
        info.update(rounds=r + 1, added_samples=info["added_samples"] + added,
                    evaluations=info["evaluations"] + int(res.nfev))
        if f_cur < best_f:
            best_x, best_f = cur, f_cur
            info["kept"] = "round"
        if not violation_mm(judge.pooled, cur):
            break
    info["violation_after_mm"] = violation_mm(judge.pooled, best_x)
    after = info["violation_after_mm"]
    echo(f"{label}: after {info['rounds']} constraint round(s) (+{info['added_samples']} samples): "
         + ("admissible" if not after else "still breaks " + ", ".join(f"{k} by {a:.2f} mm" for k, a in after.items()))
         + f" on the full training recordings; kept: {info['kept']}")
    return best_x, info
