"""Baseline (seed §II-C): is ×1.11 our model's optimum or the optimiser's shortfall? (issue 12, item 5)

Builds the full preset's baseline problem as the study does (mock-up task
moved onto the scaffold axis, straight 100 mm tool, dexterous volume), then

- three searches of ``--evals`` evaluations each: the study's hybrid with the
  standard in the first swarm, the hybrid from a random start, CMA-ES from
  the standard;
- a structured search: the standard family (L_att × L_entry in 5 mm) with the
  back triad turned by 0°, 20°, 40°, 60° (a staggered layout).

The mock-up task is SYNTHETIC. About 0.14 s per evaluation on one core:
``--evals 3000`` takes ~8 minutes. Usage::

    python bench/baseline.py [--evals 3000] [--family-only]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evals", type=int, default=3000)
    ap.add_argument("--family-only", action="store_true")
    args = ap.parse_args(argv)

    from functools import partial

    from cyclopt.optim import minimize
    from cyclopt.study.build import baseline_problem_plan, build_baseline, vector_of
    from cyclopt.study.config import load_preset
    from cyclopt.workspace.standard import place_standard

    cfg = load_preset("full")
    problem, full, fit, track = build_baseline(baseline_problem_plan(cfg))
    space = problem.space
    x_std = vector_of(fit.design, space)
    V_std = full.evaluate(x_std).workspace_volume * 1e6
    print(f"standard (fitted): {V_std:.2f} cm³ on the full mock-up task ({len(track)} samples; "
          f"{len(problem.track)} in the reduced set)")

    def report(name, design, seconds, nfev=None):
        e = full.evaluate_design(design, full=False)
        V = (e.workspace_volume or 0.0) * 1e6
        print(f"{name}: band {e.band}, coverage {100 * (e.coverage or 0):.2f} %, volume {V:.2f} cm³, ratio "
              f"{V / V_std:.3f}" + (f", {nfev} evaluations" if nfev else "") + f", {seconds:.0f} s; θ "
              f"{np.degrees(design.theta).round(1).tolist()}°, p {(design.attach * 1e3).round(1).tolist()} mm, "
              f"x {(design.feed_x * 1e3).round(1).tolist()} mm", flush=True)

    if not args.family_only:
        for name, run, init, seed in (("hybrid, standard in the first swarm", minimize, x_std[None], 11),
                                      ("hybrid, random start", minimize, None, 12),
                                      ("CMA-ES, from the standard", partial(minimize, method="cma-es"), x_std[None], 13)):
            t = time.perf_counter()
            res = run(problem, problem.bounds, rng=seed, max_evals=args.evals, periodic=problem.periodic,
                      initial=init, progress=False)
            report(name, space.to_design(res.x), time.perf_counter() - t, res.nfev)
    t = time.perf_counter()
    for dth in (0, 20, 40, 60):
        best = None
        for la in np.arange(0.01, 0.051, 0.005):
            for le in np.arange(0.02, 0.081, 0.005):
                if le < la:
                    continue
                d, _ = place_standard(track, la, le, scaffold_radius=0.035, scaffold_length=0.10, tool_length=0.10)
                th = d.theta.copy()
                th[3:] += math.radians(dth)
                d = d.replace(tendons=[{"theta": float(th[i]), "feed_x": float(d.feed_x[i]),
                                        "attach": float(d.attach[i])} for i in range(6)])
                e = problem.evaluate_design(d, full=False)
                if e.band == 3 and (best is None or e.workspace_volume > best[0]):
                    best = (e.workspace_volume, d)
        if best is not None:
            report(f"standard family, back triad +{dth}°", best[1], time.perf_counter() - t)
        t = time.perf_counter()


if __name__ == "__main__":
    main()
