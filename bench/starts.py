"""Ablation: which standard configurations the optimiser's first swarm holds.

For each case asked for and each optimiser seed, the case study's optimisation
(``optimise_verified``: starts, verification round, standard kept if nothing beats
it) is run twice at equal budget, built by the study layer exactly as ``cyclopt
run`` builds it:

- ``curved``: the first swarm holds the seed's curved standard only;
- ``both``: it also holds the straight-tool standard (the default since issue 11);
- ``seed-style`` (``--variants``): as ``both``, but with the seed-style standard fit where it breaks
  a constraint on the full task and the study uses the one fitted among admissible designs instead
  (issue 28; the case's ``both`` otherwise).

Prints the % of the full task-space reached per seed and the median per variant.
The task-space is SYNTHETIC (the embedded ESD recording).

    python bench/starts.py --cases "left/double curvature, 70 mm;right/single curvature, 70 mm" --seeds 0 1 2
    python bench/starts.py --preset quick --cases "right/double curvature, 60 mm" --variants both seed-style
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="full", choices=["full", "quick"])
    ap.add_argument("--cases", default="left/double curvature, 70 mm;right/single curvature, 70 mm",
                    help="';'-separated 'instrument/case name'")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="optimiser seeds ([optimiser] seed)")
    ap.add_argument("--variants", nargs="+", default=["curved", "both"], choices=["curved", "both", "seed-style"])
    args = ap.parse_args(argv)

    from cyclopt.optim.evaluate import ProcessPool
    from cyclopt.study import build
    from cyclopt.study.plan import optimiser_plan
    from cyclopt.study.verify import optimise_verified
    from cyclopt.study.config import load_preset

    base = load_preset(args.preset)
    ts = build.load_recording(base.task)
    red = build.reduce_for_optimisation(ts, base.task.max_samples)
    pool = ProcessPool(base.optimiser.workers) if base.optimiser.workers > 1 else None
    rows = []
    try:
        for key in [k.strip() for k in args.cases.split(";") if k.strip()]:
            instrument, name = key.split("/", 1)
            case = next(c for c in base.cases if c.name == name)
            cp = build.case_problems(build.case_problem_plan(base, instrument, case), ts, red)
            reduced, full_obj, full, space = cp.reduced, cp.full_obj, cp.full, cp.reduced.space
            x_curved, x_straight = cp.x_std, cp.x_straight
            # the seed-style fit, which the study replaces when it breaks a constraint on the full task
            x_seed = build.vector_of(cp.standard.fit.design, space) if cp.standard is not None else x_curved
            starts = {"curved": (x_curved, None), "both": (x_curved, x_straight), "seed-style": (x_seed, x_straight)}
            for seed in args.seeds:
                cfg = base.model_copy(update={"optimiser": base.optimiser.model_copy(update={"seed": seed})})
                for variant in args.variants:
                    x_std, extra = starts[variant]
                    t = time.perf_counter()
                    with tempfile.TemporaryDirectory() as d:
                        x, _, _ = optimise_verified(
                            reduced, full_obj, x_std,
                            plan=optimiser_plan(cfg, max_evals=cfg.optimiser.max_evals,
                                                rng_seed=build.rng_seed_for(seed, key)),
                            ckpt=Path(d) / "c.ckpt", resume=False, executor=pool,
                            label=key, echo=lambda s: None, extra_initial=extra)
                    cov = 100.0 * float(full.coverage(space.to_design(x))[0])
                    rows.append((key, variant, seed, cov))
                    print(f"{key:34} {variant:7} seed {seed}: {cov:6.1f} %  ({time.perf_counter() - t:.0f} s)",
                          flush=True)
    finally:
        if pool is not None:
            pool.shutdown()
    print("\nmedian % of the task-space reached (synthetic), per case and variant:")
    for key in dict.fromkeys(r[0] for r in rows):
        cells = []
        for variant in args.variants:
            v = [r[3] for r in rows if r[0] == key and r[1] == variant]
            cells.append(f"{variant} {statistics.median(v):.1f} [{min(v):.1f}, {max(v):.1f}]")
        print(f"  {key:34} " + "   ".join(cells))


if __name__ == "__main__":
    main()
