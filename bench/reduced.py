"""Benchmark: does the reduced task the optimiser sees stand for the full task? (issue 22 item 7)

For every case of a finished run (``--run OUT``: its ``config.resolved.toml`` and
``designs/*-optimised.json``), the optimised design is evaluated, with the study's own
problems (:func:`cyclopt.study.build.case_problems`), on

- the reduced task as every sample counting 1 (the objective before issue 22, "plain"),
- the reduced task with each kept sample weighted by the full-task samples it stands for
  (:func:`cyclopt.data.reduce.representation`, "weighted"),
- the full task ("full"),

and the gaps (points, full − prediction) between each prediction and the full coverage are printed, with the
cost of one coverage term on each task (fast path, one thread, best of ``--repeat``), and,
for a run that stored it (issue 22 item 7), the run's own ``reduced_check``: the prediction
of the objective the design was really optimised on (after the verification rounds).
The task-space is the run's (SYNTHETIC for the presets).

``--ranking CASE --preset quick --seeds 11,12``: instead, round 1 of one case (0.75 × the
preset's ``max_evals``, the case study's first swarm) once per seed on the unweighted and on
the weighted reduced objective, and the full-task coverage each reaches.

Run: .venv/bin/python bench/reduced.py --run out-quick [--only "right/double curvature, 60 mm"]
     .venv/bin/python bench/reduced.py --ranking "left/single curvature, 70 mm" --preset quick --seeds 11,12
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path



def _coverage_ms(problem, x, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        ev = problem.evaluate(x)
        best = min(best, ev.times["coverage"])
    return 1e3 * best


def _ranking(label: str, preset: str, seeds: list[int], evals: int | None = None) -> int:
    import numpy as np

    from cyclopt.problem import DesignProblem
    from cyclopt.study import build
    from cyclopt.study.verify import FIRST_ROUND
    from cyclopt.study.config import load_preset

    cfg = load_preset(preset)
    instrument, name = label.split("/", 1)
    case = next(c for c in cfg.cases if c.name == name)
    ts = build.load_recording(cfg.task, out_dir=None, echo=lambda s: None)
    red = build.reduce_for_optimisation(ts, cfg.task.max_samples)
    cp = build.case_problems(build.case_problem_plan(cfg, instrument, case), ts, red)
    plain = DesignProblem(cp.reduced.space, cp.reduced.track, cp.reduced.options)
    init = np.vstack([x for x in (cp.x_std, cp.x_straight) if x is not None])
    n1 = evals or int(round(cfg.optimiser.max_evals * FIRST_ROUND))
    print(f"{label}, preset {preset}, round 1 only ({n1} evaluations, {cfg.optimiser.method}); task: {cfg.task.label}")
    for seed in seeds:
        for kind, p in (("plain", plain), ("weighted", cp.reduced)):
            t = time.perf_counter()
            res = build.optimise(p, init, cfg=cfg, max_evals=n1, rng_seed=seed, checkpoint=None, resume=False,
                                 executor=None, label=kind, echo=lambda s: None)
            print(f"  seed {seed:3d} {kind:8s}: predicted {100 * p.evaluate(res.x).coverage:6.2f} %, full "
                  f"{100 * cp.full_obj.evaluate(res.x).coverage:6.2f} %  ({time.perf_counter() - t:.0f} s)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="a finished run's output folder")
    ap.add_argument("--ranking", default="", help="a case label: compare the plain and weighted rankings")
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--seeds", default="11,12")
    ap.add_argument("--evals", type=int, default=None, help="--ranking: round 1's budget (default 0.75 × max_evals)")
    ap.add_argument("--only", default="", help="';'-separated case labels")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    if args.ranking:
        return _ranking(args.ranking, args.preset, [int(v) for v in args.seeds.split(",")], args.evals)
    if args.run is None:
        ap.error("give --run OUT or --ranking CASE")

    from cyclopt.design import load_design
    from cyclopt.problem import DesignProblem
    from cyclopt.study import build
    from cyclopt.study.names import case_slug
    from cyclopt.study.config import load_config

    cfg = load_config(args.run / "config.resolved.toml")
    only = {s for s in args.only.split(";") if s}
    ts = build.load_recording(cfg.task, out_dir=None, echo=lambda s: None)
    red = build.reduce_for_optimisation(ts, cfg.task.max_samples)
    print(f"task: {cfg.task.label}; reduced to max {cfg.task.max_samples} samples per instrument")
    print(f"{'case':34s} {'K':>4s} {'N':>6s} {'plain %':>8s} {'weighted %':>10s} {'full %':>8s} "
          f"{'gap plain':>9s} {'gap wtd':>8s} {'cov ms K':>8s} {'cov ms N':>8s}")
    for instrument in cfg.instruments:
        for case in cfg.cases:
            label = f"{instrument}/{case.name}"
            if only and label not in only:
                continue
            path = args.run / "designs" / f"{case_slug(instrument, case.name)}-optimised.json"
            if not path.exists():
                continue
            cp = build.case_problems(build.case_problem_plan(cfg, instrument, case), ts, red)
            d = load_design(path)
            x = cp.reduced.space.from_design(d)
            plain = DesignProblem(cp.reduced.space, cp.reduced.track, cp.reduced.options)
            c_plain = 100 * plain.evaluate(x).coverage
            c_w = 100 * cp.reduced.evaluate(x).coverage
            c_full = 100 * cp.full_obj.evaluate(x).coverage
            ms_k = _coverage_ms(cp.reduced, x, args.repeat)
            ms_n = _coverage_ms(cp.full_obj, x, args.repeat)
            print(f"{label:34s} {len(cp.reduced.track):4d} {len(cp.full_obj.track):6d} {c_plain:8.2f} {c_w:10.2f} "
                  f"{c_full:8.2f} {c_full - c_plain:+9.2f} {c_full - c_w:+8.2f} {ms_k:8.2f} {ms_n:8.2f}")
    from cyclopt.report.schema import load_results

    if (args.run / "results.json").exists():
        res = load_results(args.run / "results.json")
        rows = [("baseline", res.baseline.reduced_check)] if res.baseline is not None else []
        rows += [(f"{c.instrument}/{c.case}", c.reduced_check) for c in res.cases]
        if any(rc is not None for _, rc in rows):
            print("\nthe run's own check (results.json reduced_check):")
            print(f"{'case':34s} {'kept':>6s} {'rounds':>6s} {'predicted %':>11s} {'full %':>8s} {'gap':>7s}")
            for label, rc in rows:
                if rc is not None and (not only or label in only):
                    print(f"{label:34s} {rc.kept_samples:6d} {rc.rounds:6d} {rc.predicted_coverage_pct:11.2f} "
                          f"{rc.full_coverage_pct:8.2f} {rc.gap_points:+7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
