"""Benchmark: cost per design of the bimanual objective vs the two single-instrument objectives.

The default ESD case "double curvature, 70 mm" of the full preset on the
SYNTHETIC ESD recording (cyclopt.data.synth.default_taskspace): the joint
problem on the synchronised recording reduced to ``max_samples`` synchronised
samples (cyclopt.study.bimanual.build_bimanual_problem), and the case study's
two single-instrument problems on their own reduced tracks (the same
max_samples each, cyclopt.study.build.reduce_for_optimisation). One core
(numba threads = 1, as the case study's workers).

Designs: 40 perturbations (σ = 0.2 % of each range) of the standard pair (the right hand turned 60° so
the holes do not coincide; a late-stage swarm, mostly bands 2-3) and 40
random vectors in the box (mostly band 1). For each, the bimanual objective of
the joint vector and the two single objectives of its two halves: mean ms
per design, bands reached, and where the bimanual time goes.

With ``--compare N``, also the end-to-end comparison of docs/bimanual.md:
each hand optimised alone with its case-study problem (N evaluations, seed 1,
the fitted standard in the first swarm), then the joint case
(:func:`cyclopt.study.bimanual.run_bimanual_case`, N evaluations), and the
standard / separate / joint pairs' collisions and coverage on the full
synchronised recording, with the wall times.

Run: .venv/bin/python bench/bimanual.py [--max-samples 400] [--repeat 2] [--compare 3000 [--verify]]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max-samples", type=int, default=None, help="default: the preset's task.max_samples")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--n", type=int, default=40, help="designs per swarm")
    ap.add_argument("--compare", type=int, default=0, metavar="N",
                    help="also optimise each hand alone and both jointly with N evaluations each, and compare")
    ap.add_argument("--verify", action="store_true", help="--compare with round 2 (run_bimanual_case(verify=True))")
    args = ap.parse_args()

    from cyclopt.study.bimanual import _pair_vector, _rotated, build_bimanual_problem
    from cyclopt.data.synth import default_taskspace
    from cyclopt.kernels.numba_kernel import numba_threads
    from cyclopt.problem import DesignProblem
    from cyclopt.study.build import fit_standard_for, objective_options, reduce_for_optimisation, standard_fit_plan
    from cyclopt.study.config import load_preset
    from cyclopt.study.plan import bimanual_plan, joint_plan

    cfg = load_preset("full")
    case = next(c for c in cfg.cases if c.curvature == "double" and c.bowel_diameter_mm == 70.0)
    max_samples = args.max_samples or cfg.task.max_samples
    t0 = time.perf_counter()
    ts = default_taskspace(cfg.task.seed)
    joint, _ = build_bimanual_problem(bimanual_plan(cfg), joint_plan(cfg, case), ts, max_samples=max_samples)
    red = reduce_for_optimisation(ts, max_samples)
    single = {h: DesignProblem(joint.space.spaces[h], red[h], objective_options(cfg, cfg.instruments[h]))
              for h in joint.hands}
    std = {h: fit_standard_for(standard_fit_plan(cfg, cfg.instruments[h]), ts[h], case.bowel_diameter_mm / 2000.0,
                               measure="area").design
           for h in joint.hands}
    x_std = _rotated(joint, _pair_vector(joint, std), "right", math.pi / 3)
    print(f"case {case.name!r} (synthetic ESD recording): joint D = {joint.dim}, "
          f"{joint.n_samples} synchronised samples; single: "
          + ", ".join(f"{h} D = {p.dim}, {len(p.track)} samples" for h, p in single.items())
          + f"; set-up {time.perf_counter() - t0:.1f} s")
    rng = np.random.default_rng(0)
    span = joint.space.upper - joint.space.lower
    swarms = {
        "perturbed standard pair": np.clip(x_std + rng.normal(0, 0.002, (args.n, joint.dim)) * span,
                                           joint.space.lower, joint.space.upper),
        "random in the box": joint.space.random(rng, args.n),
    }
    with numba_threads(1):
        joint(x_std)  # warm up (numba caches)
        for h, p in single.items():
            p(joint.space.split(x_std)[h])
        for label, X in swarms.items():
            parts = [joint.space.split(x) for x in X]
            best_j = best_s = math.inf
            for _ in range(args.repeat):
                t = time.perf_counter()
                evs = [joint.evaluate(x) for x in X]
                best_j = min(best_j, time.perf_counter() - t)
                t = time.perf_counter()
                sevs = [[single[h].evaluate(pp[h]) for h in single] for pp in parts]
                best_s = min(best_s, time.perf_counter() - t)
            bands = np.bincount([e.band for e in evs], minlength=4)[1:]
            sb = np.bincount([e.band for row in sevs for e in row], minlength=4)[1:]
            split = {k: np.mean([e.times.get(k, 0.0) for e in evs]) * 1e3
                     for k in ("constraints", "coverage", "collisions", "workspace")}
            n = X.shape[0]
            print(f"\n{label} ({n} designs)")
            print(f"  bimanual objective        {best_j / n * 1e3:7.1f} ms/design   bands 1/2/3: {bands.tolist()}")
            print(f"  two single objectives     {best_s / n * 1e3:7.1f} ms/design   bands 1/2/3 (both hands): {sb.tolist()}")
            print(f"  ratio                     {best_j / best_s:7.2f}")
            print("  bimanual time split, ms:  " + ", ".join(f"{k} {v:.1f}" for k, v in split.items()))
            cov = [e.coverage for e in evs if e.coverage is not None]
            if cov:
                print(f"  joint coverage of the admissible: mean {100 * np.mean(cov):.1f} %, "
                      f"colliding samples mean {np.mean([e.n_colliding for e in evs if e.n_colliding is not None]):.0f}")

    if args.compare:
        compare(cfg, ts, case, std, args.compare, args.verify)


def compare(cfg, ts, case, std, budget, verify=False):
    from cyclopt.study.bimanual import run_bimanual_case
    from cyclopt.study.plan import bimanual_plan, joint_plan
    from cyclopt.optim import minimize
    from cyclopt.problem import DesignProblem
    from cyclopt.study.build import design_space, objective_options, reduce_for_optimisation, vector_of

    red = reduce_for_optimisation(ts, cfg.task.max_samples)
    space = design_space(cfg, case)
    sep = {}
    for h in ("left", "right"):
        p = DesignProblem(space, red[h], objective_options(cfg, cfg.instruments[h]))
        t = time.perf_counter()
        res = minimize(p, p.bounds, rng=1, max_evals=budget, periodic=p.periodic,
                       initial=vector_of(std[h], space)[None], swarm_size=cfg.optimiser.hybrid.swarm_size)
        sep[h] = space.to_design(res.x)
        print(f"\n{h} alone: {budget} evaluations, best {res.fun:.4f}, {time.perf_counter() - t:.0f} s")
    t = time.perf_counter()
    out = run_bimanual_case(bimanual_plan(cfg), joint_plan(cfg, case), ts, separate=sep, standard=std, max_evals=budget,
                            n_frames=0, verify=verify)
    print(f"joint: {budget} evaluations, {time.perf_counter() - t:.0f} s wall (build, optimise, score)")
    print(f"\n{'pair':22}{'holes':>6}{'colliding':>11}{'%':>6}{'t-t':>7}{'t-o':>7}{'o-o':>7}"
          f"{'left %':>8}{'right %':>8}{'both %':>8}")
    for key, label in (("standard", "standard pair"), ("separate", "separately optimised"),
                       ("joint", "jointly optimised")):
        r = out[key]
        c, k = r["collisions"], r["collisions"]["by_kind"]
        cov = r["coverage"]
        print(f"{label:22}{r['holes']['n_conflicts']:>6}{c['n_samples']:>11}{100 * c['share']:>6.1f}"
              f"{k['tendon_tendon']['n_samples']:>7}{k['tendon_overtube']['n_samples']:>7}"
              f"{k['overtube_overtube']['n_samples']:>7}{cov['hand_pct']['left']:>8.1f}"
              f"{cov['hand_pct']['right']:>8.1f}{cov['joint_pct']:>8.1f}")
    print(f"synchronised samples: {out['joint']['n_samples']}; recorded tips closer than the sum of their radii: "
          f"{out['joint']['collisions']['unavoidable_samples']}")


if __name__ == "__main__":
    main()
