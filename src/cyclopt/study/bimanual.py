"""The bimanual case of the study: compatibility table and joint optimisation, from a StudyConfig.

What ``cyclopt run`` calls (docs/bimanual.md):

- :func:`compatibility_table` — for every case, the separately optimised left +
  right designs and the two standard configurations put into one scaffold
  (:func:`~cyclopt.bimanual.compat.compatibility`);
- :func:`build_bimanual_problem` — the joint problem of one case on the
  synchronised recording (reduced for optimisation, and the full one);
- :func:`run_bimanual_case` — optimise it from the standard pair (and the
  separate pair) and compare joint vs separate in coverage and collisions.

The task-space of the default run is SYNTHETIC (cyclopt.data.synth): every
number these functions produce depends on it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..bimanual.compat import compatibility
from ..bimanual.design import save_bimanual
from ..bimanual.problem import BimanualProblem, BimanualSpace, optimise_bimanual
from ..bimanual.sync import synchronise
from ..data.reduce import reduce_track
from ..data.taskspace import TaskSpace, Track, jsonable
from ..design import Design
from ..problem import DesignProblem
from .build import vector_of
from .outdir import atomic_write_json, finished_case
from .plan import BimanualPlan, JointPlan
from .verify import first_round_evals, pick_added

__all__ = ["HANDS", "run_bimanual", "reduce_synchronised", "build_bimanual_problem", "compatibility_table",
           "run_bimanual_case"]

HANDS = ("left", "right")


def reduce_synchronised(tracks: Mapping[str, Track], max_samples: int, *, voxel: float = 0.002,
                        approach_fraction: float = 0.01) -> np.ndarray:
    """Indices of a representative subset of synchronised tracks (the same for every hand).

    The union over hands of :func:`cyclopt.data.reduce.reduce_track`'s samples, plus
    the ``approach_fraction`` of samples where the tips are closest (where the
    tools are likeliest to collide) and the extremes of the tip-to-tip vector;
    the voxel is coarsened (×1.25) until at most ``max_samples`` remain.

    Returns
    -------
    (K,) int, sorted.
    """
    names = list(tracks)
    P = [tracks[h].positions for h in names]
    n = P[0].shape[0]
    extra = set()
    if len(names) >= 2 and n:
        rel = P[1] - P[0]
        dist = np.linalg.norm(rel, axis=1)
        k = max(1, int(math.ceil(approach_fraction * n)))
        extra.update(np.argsort(dist, kind="stable")[:k].tolist())
        extra.update(np.argmin(rel, axis=0).tolist())
        extra.update(np.argmax(rel, axis=0).tolist())
    v = voxel
    for _ in range(40):
        keep = set(extra)
        for h in names:
            idx, _ = reduce_track(tracks[h], voxel=v, angle_bin=math.radians(10.0) * v / 0.002)
            keep.update(idx.tolist())
        if len(keep) <= max_samples:
            break
        v *= 1.25
    out = np.array(sorted(keep), dtype=int)
    if out.size > max_samples:  # the extremes alone exceed the budget: evenly thinned
        out = out[np.unique(np.linspace(0, out.size - 1, max_samples).round().astype(int))]
    return out


def build_bimanual_problem(plan: BimanualPlan, joint: JointPlan, taskspace: TaskSpace, *,
                           hands: Sequence[str] = HANDS, max_samples: int | None = None):
    """The joint problem of one case: ``(reduced, full)`` :class:`BimanualProblem`
    (``reduced.index``: the reduced samples' indices in ``full``).

    Parameters
    ----------
    plan : cyclopt.study.plan.BimanualPlan
        Each hand's objective options (its loads, as the case study has them), the collision options.
    joint : cyclopt.study.plan.JointPlan
        The case: its design space (curvature and bowel diameter).
    taskspace : TaskSpace
        The full recording (a track per hand); synchronised here.
    hands : sequence of str
    max_samples : int, optional
        Synchronised samples kept for optimisation (default ``plan.max_samples``: ``[task] max_samples``).
    """
    options = plan.collision
    synced = synchronise({h: taskspace[h] for h in hands})
    idx = reduce_synchronised(synced, max_samples or plan.max_samples)
    space = joint.space
    objectives = plan.objectives
    bspace = BimanualSpace({h: space for h in hands})
    reduced = BimanualProblem(bspace, {h: DesignProblem(space, synced[h].subset(idx), objectives[h]) for h in hands},
                              options)
    full = BimanualProblem(bspace, {h: DesignProblem(space, synced[h], objectives[h]) for h in hands}, options)
    reduced.index = idx
    return reduced, full


def _pair_vector(problem: BimanualProblem, designs: Mapping[str, Design]) -> np.ndarray | None:
    parts = {}
    for h in problem.hands:
        v = vector_of(designs[h], problem.space.spaces[h])
        if v is None:
            return None
        parts[h] = v
    try:
        return problem.space.join(parts)
    except ValueError:
        return None


def _rotated(problem: BimanualProblem, x: np.ndarray, hand: str, angle: float) -> np.ndarray:
    """``x`` with every feeding angle of ``hand`` turned by ``angle`` (rad)."""
    y = np.array(x, copy=True)
    for i, name in enumerate(problem.names):
        if name.startswith(f"{hand}.theta_"):
            y[i] = np.mod(y[i] + angle, 2 * np.pi)
    return y


def _summary(rep: dict[str, Any]) -> dict[str, Any]:
    cov = rep.get("coverage", {})
    return {"joint_coverage_pct": cov.get("joint_pct"), "hand_coverage_pct": cov.get("hand_pct"),
            "hole_conflicts": rep["holes"]["n_conflicts"], "collision_samples": rep["collisions"]["n_samples"],
            "collision_share": rep["collisions"]["share"], "worst_gap_m": rep["worst"].get("gap_m"),
            "compatible": rep["compatible"]}


def compatibility_table(plan: BimanualPlan, taskspace: TaskSpace, cases: Sequence[Mapping[str, Any]], *,
                        n_frames: int = 0) -> list[dict[str, Any]]:
    """Compatibility of the separately optimised and the standard pairs, per case.

    Parameters
    ----------
    plan : cyclopt.study.plan.BimanualPlan
        The collision options and each hand's objective options.
    taskspace : TaskSpace
        The full recording.
    cases : sequence of dict
        :func:`cyclopt.study.casejobs.run_case` results (``instrument``, ``case``,
        ``standard.design``, ``optimised.design``); grouped by ``case``.
    n_frames : int
        Animation frames per pair.

    Returns
    -------
    list of dict
        Per case with both hands: ``case``, ``bowel_diameter_m``, ``optimised`` and
        ``standard`` (each a :func:`compatibility` report).
    """
    options, objectives = plan.collision, plan.objectives
    rows = []
    for name, per in hands_by_case(cases).items():
        if not all(h in per for h in HANDS):
            continue
        row = {"case": name, "bowel_diameter_m": per[HANDS[0]].get("bowel_diameter_m")}
        optimised, standard = pair_designs(name, per)
        for kind, designs in (("optimised", optimised), ("standard", standard)):
            row[kind] = compatibility(designs, taskspace, options=options.collision_options(),
                                      overtube_radius=options.overtube_radius,
                                      instrument_radius=options.instrument_radius, objective=objectives,
                                      n_frames=n_frames)
        rows.append(row)
    return rows


def run_bimanual_case(plan: BimanualPlan, joint_plan: JointPlan, taskspace: TaskSpace, *,
                      separate: Mapping[str, Design], standard: Mapping[str, Design], max_evals: int | None = None,
                      out: str | Path | None = None, resume: bool = False, executor=None,
                      echo: Callable[[str], Any] | None = None, n_frames: int = 60, max_samples: int | None = None,
                      verify: bool = False) -> dict[str, Any]:
    """Optimise both hands jointly for one case; compare with the separately optimised pair.

    Parameters
    ----------
    plan : cyclopt.study.plan.BimanualPlan
        The run's bimanual stage: objective and collision options, the optimiser's method and options,
        the budget.
    joint_plan : cyclopt.study.plan.JointPlan
        The case (e.g. double curvature, 70 mm): its design space, seed and slug.
    taskspace : TaskSpace
        The full recording.
    separate, standard : mapping of hand → Design
        The case study's optimised and standard designs of this case.
    max_evals : int, optional
        Budget of the joint optimisation (default ``plan.max_evals``: ``[bimanual] max_evals``;
        see docs/bimanual.md for the measured cost per evaluation).
    out : path, optional
        Run folder: checkpoint ``checkpoints/bimanual-<case>.ckpt``, the finished
        result ``checkpoints/bimanual-<case>.case.json`` (kept on ``resume``) and
        ``designs/bimanual-<case>-joint.json``.
    resume, executor
        As the case study.
    verify : bool
        Spend the last quarter of the budget on a second round with up to
        :data:`cyclopt.study.verify.MAX_ADDED` full-recording samples the first round's design misses
        (the case study's budget split and pick, :mod:`cyclopt.study.verify`). Off by default: in the one
        comparison made (docs/bimanual.md) it did not pay at 3000 evaluations.

    Returns
    -------
    dict
        JSON-ready: ``case``, ``bowel_diameter_m``, ``joint``, ``separate``,
        ``standard`` (:func:`compatibility` reports on the full recording, each
        with ``summary``), ``joint_design`` (bimanual design JSON),
        ``optimiser`` {``nfev``, ``best_f``, ``stop``, ``wall_time_s``,
        ``n_samples``, ``start``}.
    """
    echo = echo or (lambda s: print(s, flush=True))
    options, case, slug = plan.collision, joint_plan.case, joint_plan.slug
    done: Path | None = None
    ckpt: Path | None = None
    if out is not None:
        out = Path(out)
        done, kept = finished_case(out, slug, joint_plan.label, resume=resume, echo=echo)
        ckpt = out / "checkpoints" / f"{slug}.ckpt"
        if kept is not None:
            return kept
    t0 = time.perf_counter()
    reduced, full = build_bimanual_problem(plan, joint_plan, taskspace, max_samples=max_samples)
    starts, labels = [], []
    x_std = _pair_vector(reduced, standard)
    if x_std is not None:
        starts += [x_std, _rotated(reduced, x_std, HANDS[1], math.pi / 3)]
        labels += ["standard pair", "standard pair, right hand turned 60°"]
    x_sep = _pair_vector(reduced, separate)
    if x_sep is not None:
        starts.append(x_sep)
        labels.append("separately optimised pair")
    budget = int(max_evals if max_evals is not None else plan.max_evals)
    seed = joint_plan.rng_seed
    n1 = first_round_evals(budget) if verify else budget
    echo(f"bimanual/{case.name}: joint optimisation, {reduced.dim} parameters, {reduced.n_samples} synchronised "
         f"samples, {budget} evaluations, seed {seed}")
    # the method and its own options as every study optimisation gets them (build.optimiser_options)
    kw = dict(plan.options, progress=None, executor=executor, resume=resume)
    pid = f"{plan.study}/{joint_plan.label}/{plan.options['method']}"
    res = optimise_bimanual(reduced, starts or None, max_evals=n1, rng=seed, checkpoint=ckpt, problem_id=pid, **kw)
    cands = [("joint optimum", np.asarray(res.x))] + list(zip(labels, starts))
    rounds = [res]
    added = 0
    if verify and budget - n1 > 0 and res.fun < 3.0:  # round 1 found an admissible design
        # Round 2 (as the case study's optimise_verified): the full-recording samples the
        # round-1 design misses but the reduction dropped join the set; continue from it.
        missed = np.flatnonzero(~full.covered(full.space.to_designs(res.x)))
        missed = np.setdiff1d(missed, reduced.index)
        if missed.size:
            pick = pick_added(missed)
            second = full.subset(np.union1d(reduced.index, pick))
            added = int(pick.size)
            echo(f"bimanual/{case.name}: round 2 adds {added} of the {missed.size} full-recording samples the "
                 "round-1 design misses")
            ck2 = None if ckpt is None else ckpt.with_name(ckpt.stem + ".r2" + ckpt.suffix)
            res2 = optimise_bimanual(second, [res.x] + starts, max_evals=budget - n1, rng=seed + 1, checkpoint=ck2,
                                     problem_id=pid + "/r2", **kw)
            rounds.append(res2)
            cands.insert(1, ("joint optimum (round 2)", np.asarray(res2.x)))
    # Keep the best of the optimised joint vectors and the starts on the full recording.
    f_full = [float(full(x)) for _, x in cands]
    best = int(np.argmin(f_full))
    joint = full.space.to_bimanual(cands[best][1], options.overtube_radius, options.instrument_radius)
    copt, ov, oi = options.collision_options(), options.overtube_radius, options.instrument_radius
    objectives = plan.objectives
    reps = {"joint": compatibility(joint, taskspace, options=copt, objective=objectives, n_frames=n_frames),
            "separate": compatibility(separate, taskspace, options=copt, overtube_radius=ov, instrument_radius=oi,
                                      objective=objectives,
                                      n_frames=n_frames),
            "standard": compatibility(standard, taskspace, options=copt, overtube_radius=ov, instrument_radius=oi,
                                      objective=objectives,
                                      n_frames=n_frames)}
    for r in reps.values():
        r["summary"] = _summary(r)
    result = {
        "case": case.name, "bowel_diameter_m": case.bowel_diameter_mm / 1000.0, **reps,
        "joint_design": joint.to_dict(),
        "optimiser": {"nfev": int(sum(r.nfev for r in rounds)), "rounds": len(rounds), "added_samples": added,
                      "best_f": float(res.fun), "stop": str(rounds[-1].stop),
                      "wall_time_s": time.perf_counter() - t0, "n_samples": reduced.n_samples,
                      "kept": cands[best][0], "full_f": f_full[best], "seed": seed},
    }
    result = jsonable(result)
    if out is not None:
        (out / "designs").mkdir(exist_ok=True)
        save_bimanual(joint, out / "designs" / f"{slug}-joint.json")
        assert done is not None  # set above whenever out is
        atomic_write_json(done, result)
    s_j, s_s = reps["joint"]["summary"], reps["separate"]["summary"]
    echo(f"bimanual/{case.name}: separate pair {s_s['joint_coverage_pct']:.1f} % covered, "
         f"{s_s['collision_samples']} colliding samples, {s_s['hole_conflicts']} hole conflicts → joint "
         f"{s_j['joint_coverage_pct']:.1f} %, {s_j['collision_samples']}, {s_j['hole_conflicts']} "
         f"({time.perf_counter() - t0:.0f} s)")
    return result


def run_bimanual(plan: BimanualPlan, taskspace: TaskSpace, cases: Sequence[Mapping[str, Any]], *,
                 out: str | Path | None = None, resume: bool = False, executor=None,
                 echo: Callable[[str], Any] | None = None, computed: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Everything bimanual for ``cyclopt run``, in one call after the cases: the results'
    ``bimanual`` entry that :func:`cyclopt.report.bimanual.bimanual_section` shows.

    Parameters
    ----------
    plan : cyclopt.study.plan.BimanualPlan
        The joint cases (``[bimanual] joint_cases`` the run has; the others are skipped with a line),
        their budget, the collision options.
    taskspace : TaskSpace
        The full recording.
    cases : sequence of dict
        :func:`cyclopt.study.casejobs.run_case` results (both instruments of a case needed).
    out, resume, executor, echo
        As :func:`run_bimanual_case`.
    computed : dict, optional
        Parts already computed elsewhere (a run's worker processes, with the same
        arguments): ``"compatibility"`` (the table) and ``"joint"`` ({case name: result
        of :func:`run_bimanual_case`}); the rest is computed here.

    Returns
    -------
    dict
        ``{"compatibility": compatibility_table(...), "joint": [run_bimanual_case(...), ...],
        "options": BimanualOptions as a dict (SI)}``.
    """
    echo = echo or (lambda s: print(s, flush=True))
    computed = computed or {}
    echo("bimanual: both instruments of each case in one scaffold (compatibility)")
    table = computed["compatibility"] if "compatibility" in computed else compatibility_table(plan, taskspace, cases)
    for row in table:
        o, s = row["optimised"], row["standard"]
        echo(f"  {row['case']}: optimised pair {o['collisions']['n_samples']} colliding samples "
             f"({100 * o['collisions']['share']:.1f} %), {o['holes']['n_conflicts']} hole conflicts; "
             f"standard pair {s['collisions']['n_samples']} ({100 * s['collisions']['share']:.1f} %), "
             f"{s['holes']['n_conflicts']}")
    by_case = hands_by_case(cases)
    joint = []
    done = computed.get("joint", {})
    for name in plan.requested:
        per = by_case.get(name, {})
        jp = plan.joint_case(name)
        if jp is None or not all(h in per for h in HANDS):
            echo(f"bimanual: case {name!r} not run for both instruments; no joint design")
            continue
        if name in done:
            joint.append(done[name])
            continue
        sep, std = pair_designs(name, per)
        joint.append(run_bimanual_case(plan, jp, taskspace, separate=sep, standard=std, out=out, resume=resume,
                                       executor=executor, echo=echo))
    return {"compatibility": table, "joint": joint, "options": plan.collision.model_dump()}


def hands_by_case(cases: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Mapping[str, Any]]]:
    """``{case name: {instrument: run_case result}}`` of :func:`cyclopt.study.casejobs.run_case` results."""
    by_case: dict[str, dict[str, Mapping[str, Any]]] = {}
    for c in cases:
        by_case.setdefault(c["case"], {})[c["instrument"]] = c
    return by_case


def pair_designs(name: str, per_hand: Mapping[str, Mapping[str, Any]]) -> tuple[dict[str, Design], dict[str, Design]]:
    """``(optimised, standard)`` designs per hand of case ``name`` from its two
    :func:`cyclopt.study.casejobs.run_case` results (``per_hand["left"]``, ``["right"]``)."""
    sep = {h: Design.from_dict(per_hand[h]["optimised"]["design"], f"cases[{name}].{h}.optimised") for h in HANDS}
    std = {h: Design.from_dict(per_hand[h]["standard"]["design"], f"cases[{name}].{h}.standard") for h in HANDS}
    return sep, std
