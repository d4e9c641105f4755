"""Seed-to-seed spread of the default pipeline (issue 22): every case at several optimiser seeds.

For each instrument × case of a study preset (default ``full``, the one ``make run`` uses), the
case study's optimisation (``optimise_verified``, exactly as ``cyclopt run`` builds and runs it:
the preset's portfolio of starts, its budget, the verification round) runs once per optimiser
seed (``[optimiser] seed``; seed 0 is the default run itself). Per case the bench prints the
coverage of the full task-space (%) and the dexterous area (cm²) per seed, their median and
range, and writes ``bench/spread-results.json``, which ``cyclopt run`` reads
(:func:`cyclopt.study.bestknown.load_spread`) for the "seed to seed" column of its tables and
report when the study's task is the one measured here. Not run inside ``make run``.

(case, seed) tasks are spread over ``--workers`` processes (each case's problems are built
once per worker, as in ``bench/portfolio.py``). The task-space is SYNTHETIC (the embedded ESD
recording): every number holds for that task only.

    python bench/spread.py                      # 5 seeds (0-4), every case, full preset
    python bench/spread.py --seeds 0 1 --preset quick --out /tmp/spread.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from portfolio import optimise_case  # noqa: E402  (the benches share the case run)

OUT = HERE / "spread-results.json"


def _task(preset: str, key: str, seed: int) -> dict:
    """One case at one optimiser seed, the preset's own optimiser settings (no override)."""
    cp, x, rounds, _, wall = optimise_case(preset, key, seed, workers=1)
    design = cp.full.space.to_design(x)
    cov = cp.full.coverage(design)[0]
    area = cp.full.workspace(design, "area")[0]
    return {"case": key, "seed": seed, "coverage_pct": 100.0 * float(cov), "area_cm2": 1e4 * float(area),
            "full_f": float(cp.full_obj(x)), "nfev": int(sum(r.nfev for _, r in rounds)),
            "wall_s": wall, "x": [float(v) for v in x]}


def store_bestknown(preset: str, rows: list[dict], keys: list[str], command: str, out_dir: Path) -> None:
    """Offer each case's best run to ``bench/bestknown/`` (kept only if better than the stored entry),
    through ``bench/bestknown.py``'s own store, so the spread's runs count as searched budget."""
    import numpy as np
    from bestknown import build_case_problems, store, write_index

    from cyclopt.study.config import load_preset

    cfg = load_preset(preset)
    for cp in build_case_problems(cfg, keys):
        mine = [r for r in rows if r["case"] == cp.key]
        tried = [{"method": "portfolio", "max_evals": cfg.optimiser.max_evals, "kept_standard": False,
                  **{k: r[k] for k in ("seed", "nfev", "wall_s", "coverage_pct", "full_f", "area_cm2")}} for r in mine]
        i = int(np.argmin([r["full_f"] for r in mine]))
        store(cp, {"x": np.asarray(mine[i]["x"]), "best": tried[i], "tried": tried,
                   "wall_s": sum(r["wall_s"] for r in mine), "initial": "fitted standard (the run's pipeline)"},
              cfg, command=command, out_dir=out_dir, keep=True, echo=print)
    write_index(out_dir)


def summarise(rows: list[dict], keys: list[str]) -> dict[str, dict]:
    """Per case: the per-seed values, median, min, max and range (percentage points / cm²)."""
    out = {}
    for k in keys:
        mine = sorted((r for r in rows if r["case"] == k), key=lambda r: r["seed"])
        cov = [r["coverage_pct"] for r in mine]
        area = [r["area_cm2"] for r in mine]
        out[k] = {"seeds": [r["seed"] for r in mine], "coverage_pct": cov, "area_cm2": area,
                  "median_pct": statistics.median(cov), "min_pct": min(cov), "max_pct": max(cov),
                  "range_pp": max(cov) - min(cov), "median_cm2": statistics.median(area),
                  "min_cm2": min(area), "max_cm2": max(area), "nfev": [r["nfev"] for r in mine]}
    return out


def table(summary: dict[str, dict]) -> str:
    lines = [f"  {'case':34}{'median %':>10}{'range %':>16}{'pp':>6}{'median cm²':>12}{'range cm²':>14}  per seed %"]
    for k, s in summary.items():
        lines.append(f"  {k:34}{s['median_pct']:>10.1f}{s['min_pct']:>8.1f}–{s['max_pct']:<7.1f}{s['range_pp']:>6.1f}"
                     f"{s['median_cm2']:>12.2f}{s['min_cm2']:>7.2f}–{s['max_cm2']:<6.2f}  "
                     + " ".join(f"{c:.1f}" for c in s["coverage_pct"]))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="full", choices=["full", "quick"])
    ap.add_argument("--cases", default=None, help="';'-separated 'instrument/case name' (default: every case)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="optimiser seeds (0 = the run's)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--store-bestknown", action="store_true",
                    help="offer each case's best run to bench/bestknown/ (kept if better than the stored entry)")
    ap.add_argument("--bestknown-out", type=Path, default=HERE / "bestknown", help="the best-known folder (tests)")
    args = ap.parse_args(argv)

    from cyclopt._atomic import atomic_write_text
    from cyclopt.optim.evaluate import ProcessPool
    from cyclopt.study.bestknown import task_tag
    from cyclopt.study.config import load_preset

    base = load_preset(args.preset)
    keys = ([k.strip() for k in args.cases.split(";") if k.strip()] if args.cases else
            [f"{i}/{c.name}" for i in base.instruments for c in base.cases])
    todo = [(args.preset, k, s) for k in keys for s in args.seeds]
    rows = []
    t0 = time.perf_counter()
    with ProcessPool(args.workers) as pool:
        for f in [pool.submit(_task, *t) for t in todo]:
            r = f.result()
            rows.append(r)
            print(f"  {r['case']:34} seed {r['seed']}  {r['coverage_pct']:6.1f} %  {r['area_cm2']:5.2f} cm²  "
                  f"({r['nfev']} evaluations, {r['wall_s']:.0f} s)", flush=True)
    summary = summarise(rows, keys)
    print(f"\n% of the full task-space reached and dexterous area, optimiser seeds {args.seeds} "
          f"(preset {args.preset}; the task-space is synthetic)")
    print(table(summary))
    command = ("python bench/spread.py " + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    atomic_write_text(args.out, json.dumps({
        "preset": args.preset, "task": task_tag(base.task), "synthetic": base.task.source != "file",
        "seeds": args.seeds, "max_evals_per_start": base.optimiser.max_evals, "command": command,
        "wall_s": time.perf_counter() - t0, "cases": summary,
        "rows": [{k: v for k, v in r.items() if k != "x"} for r in rows]}, indent=1) + "\n")
    print(f"wrote {args.out}")
    if args.store_bestknown:
        store_bestknown(args.preset, rows, keys, command, args.bestknown_out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
