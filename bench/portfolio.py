"""Ablation: the method of each start (``[optimiser] portfolio``) at equal budget, several seeds.

For each case and optimiser seed, the case study's optimisation (``optimise_verified``:
starts, verification round, standard kept if nothing beats it; both standards in the
first swarm) runs once per variant, built by the study layer exactly as ``cyclopt run``
builds it, with the run's budget:

- ``hybrid×3``: three hybrid starts (the seed's method; the default before issue 11's portfolio);
- ``hybrid+cma×2``: one hybrid start and two CMA-ES starts with IPOP restarts;
- ``cma×3``: three CMA-ES starts with IPOP restarts.

Each (case, seed, variant) is one task, evaluated serially, tasks spread over
``--workers`` processes. Prints the % of the full task-space reached per seed and
the median per variant, writes ``bench/portfolio-results.json``. The task-space is
SYNTHETIC (the embedded ESD recording).

    python bench/portfolio.py --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

VARIANTS = {
    "hybrid×3": {"portfolio": ["hybrid", "hybrid", "hybrid"], "cma_es": {"restarts": 0}},
    "hybrid+cma×2": {"portfolio": ["hybrid", "cma-es", "cma-es"], "cma_es": {"restarts": 9}},
    "cma×3": {"portfolio": ["cma-es", "cma-es", "cma-es"], "cma_es": {"restarts": 9}},
}


@functools.lru_cache(maxsize=None)
def _case(preset: str, key: str):
    """The case's problems and standards (study layer), once per worker process and case:
    every seed and variant of a case shares them."""
    from cyclopt.study import build
    from cyclopt.study.config import load_preset

    base = load_preset(preset)
    ts = build.load_recording(base.task)
    red = build.reduce_for_optimisation(ts, base.task.max_samples)
    instrument, name = key.split("/", 1)
    return build.case_problems(build.case_problem_plan(base, instrument, next(c for c in base.cases if c.name == name)), ts, red)


def optimise_case(preset: str, key: str, seed: int, **optimiser):
    """One case's optimisation as the case study runs it (``optimise_verified``), at optimiser seed
    ``seed`` with the preset's budget and ``optimiser`` overrides; ``(cp, x, rounds, info, wall_s)``.
    The one run both this bench and ``bench/spread.py`` time."""
    from cyclopt.study import build
    from cyclopt.study.plan import optimiser_plan
    from cyclopt.study.verify import optimise_verified
    from cyclopt.study.config import load_preset

    base = load_preset(preset)
    o = base.optimiser
    if "cma_es" in optimiser:  # [optimiser.cma-es]: the preset's table with the variant's keys
        optimiser = {**optimiser, "cma_es": o.cma_es.model_copy(update=optimiser["cma_es"])}
    cfg = base.model_copy(update={"optimiser": o.model_copy(update={"seed": seed, **optimiser})})
    cp = _case(preset, key)
    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-case-") as d:
        x, rounds, info = optimise_verified(
            cp.reduced, cp.full_obj, cp.x_std,
            plan=optimiser_plan(cfg, max_evals=base.optimiser.max_evals, rng_seed=build.rng_seed_for(seed, key)),
            ckpt=Path(d) / "c.ckpt", resume=False, executor=None, label=key,
            echo=lambda s: None, extra_initial=cp.x_straight)
    return cp, x, rounds, info, time.perf_counter() - t


def _task(preset: str, key: str, seed: int, variant: str) -> dict:
    cp, x, rounds, info, wall = optimise_case(preset, key, seed, **VARIANTS[variant])
    cov = cp.full.coverage(cp.full.space.to_design(x))[0]
    return {"case": key, "seed": seed, "variant": variant, "coverage_pct": 100.0 * float(cov),
            "full_f": float(cp.full_obj(x)), "nfev": int(sum(r.nfev for _, r in rounds)),
            "best_start": info["best_start"], "wall_s": wall}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="full", choices=["full", "quick"])
    ap.add_argument("--cases", default=None, help="';'-separated 'instrument/case name' (default: every case)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="optimiser seeds ([optimiser] seed)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(HERE / "portfolio-results.json"))
    args = ap.parse_args(argv)

    from cyclopt._atomic import atomic_write_text
    from cyclopt.optim.evaluate import ProcessPool
    from cyclopt.study.config import load_preset

    base = load_preset(args.preset)
    keys = ([k.strip() for k in args.cases.split(";") if k.strip()] if args.cases else
            [f"{i}/{c.name}" for i in base.instruments for c in base.cases])
    todo = [(args.preset, k, s, v) for k in keys for s in args.seeds for v in args.variants]
    rows = []
    with ProcessPool(args.workers) as pool:
        futures = [pool.submit(_task, *t) for t in todo]
        for f in futures:
            r = f.result()
            rows.append(r)
            print(f"  {r['case']:34} seed {r['seed']}  {r['variant']:14} {r['coverage_pct']:6.1f} %  "
                  f"({r['nfev']} evaluations, best start {r['best_start'] + 1}, {r['wall_s']:.0f} s)", flush=True)
    print(f"\n% of the full task-space reached (synthetic ESD task, preset {args.preset}, "
          f"{base.optimiser.max_evals} evaluations per case), median over seeds {args.seeds} [min–max]")
    print(f"  {'case':34}" + "".join(f"{v:>22}" for v in args.variants))
    for k in keys:
        cells = []
        for v in args.variants:
            vals = [r["coverage_pct"] for r in rows if r["case"] == k and r["variant"] == v]
            cells.append(f"{statistics.median(vals):7.1f} [{min(vals):.1f}–{max(vals):.1f}]")
        print(f"  {k:34}" + "".join(f"{c:>22}" for c in cells))
    atomic_write_text(Path(args.out), json.dumps({"preset": args.preset, "seeds": args.seeds, "variants": VARIANTS,
                                                  "command": "python bench/portfolio.py " + " ".join(argv or []),
                                                  "synthetic": True, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
