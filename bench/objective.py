"""Benchmark: the objective the case study really evaluates, per case, and its executors.

Every problem is built by the study layer exactly as the run builds it
(``cyclopt.study.build``: ``build_problem`` on the reduced task-space of the
preset; ``build_baseline`` for the baseline's mock-up task, straight tool and
volume measure). The designs evaluated are the swarms of
a short optimisation from the fitted standard configuration's vector (the run's
seed and first swarm), recorded once, so every column times the same vectors.
The task-space is SYNTHETIC (the embedded ESD recording); times depend on it.

Printed side by side, in one run (compare ratios: the machine may be shared):

- ``ref 1T``: the reference path (``evaluate(reference=True)``: the public term
  methods, the code before issue 17), serial, one thread, CPU ms per design
  (``time.process_time``, best of ``--repeat`` per swarm, interleaved with the next);
- ``fast 1T``: the fast path (what a run uses), serial, one thread, CPU ms;
- ``pool2``: the fast path in a process pool of 2 (the run's executor,
  ``cyclopt.optim.evaluate.ProcessPool``), wall ms per design (best of ``--repeat``);
- ``timed``: the fast path serial through ``TimedExecutor``, wall ms (the timing
  API's overhead; compare with ``fast 1T`` only on a quiet machine);
- ``side2``: the run's default since issue 17 (``optimiser.parallel = "cases"``):
  whole swarms spread over the 2 workers, each evaluated serially, wall ms per
  design of the two streams together (two cases side by side);
- ratios ref/fast, fast/pool2 and fast/side2, and the fast path's split per term;
- one change on its own: the workspace term of the band-3 designs with the loop
  before issue 17 (``positions_loop``) and with the fast path's ``counts_loop``, and
  ``counts_loop``'s serial twin (why the objective keeps the parallel loop on one thread);
- with ``--run out/results.json`` (a run of the same preset): the run's own wall time
  per evaluation, per job (serial on its worker) and for all optimisations side by
  side (the union of their wall time over every evaluation), next to ``fast 1T``
  (the bench's designs are the first ``--evals`` of each case's optimisation, not the
  run's own, so the two are the same objective on similar, not equal, designs).

The fast path's values are checked equal to the reference's on every vector.

Run: .venv/bin/python bench/objective.py [--preset quick|full] [--evals 600] [--only "baseline;left/single curvature, 70 mm"]
     .venv/bin/python bench/objective.py --preset quick --evals 3000 --run out-quick/results.json
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np


def _problems(cfg, ts, red, only):
    """``(label, reduced problem, standard vector, seed)`` per case, built by the study layer as the run builds them."""
    from cyclopt.study import build

    if cfg.baseline and (not only or "baseline" in only):
        problem, _, fit, _ = build.build_baseline(build.baseline_problem_plan(cfg))
        yield "baseline", problem, build.vector_of(fit.design, problem.space), build.rng_seed_for(cfg.optimiser.seed,
                                                                                           "baseline")
    for instrument, icfg in cfg.instruments.items():
        for case in cfg.cases:
            label = f"{instrument}/{case.name}"
            if only and label not in only:
                continue
            fit = build.fit_standard_for(build.standard_fit_plan(cfg, icfg), ts[instrument], case.scaffold_radius_si,
                                         measure="area", curvature=case.curvature)
            problem = build.build_problem(cfg, instrument, case, red[instrument])
            x_std = build.vector_of(fit.design, problem.space) if fit.design is not None else None
            yield label, problem, x_std, build.rng_seed_for(cfg.optimiser.seed, label)


def _record(problem, x_std, seed, cfg, n_evals):
    """The swarms ``[(S, D), ...]`` a short optimisation (the run's options) asks for."""
    from cyclopt.optim import minimize

    batches = []

    class Recorder:
        n_workers = 1

        def map(self, fn, chunks):
            chunks = list(chunks)
            batches.append(np.vstack(chunks))
            return [fn(c) for c in chunks]

    o = cfg.optimiser
    minimize(problem, problem.bounds, rng=seed, max_evals=n_evals, periodic=problem.periodic, executor=Recorder(),
             initial=None if x_std is None else x_std[None], options=o.method_options("hybrid"), progress=False)
    return batches


def _serial_pair(problem, batches, repeat):
    """CPU seconds (``time.process_time``: robust when other processes share the cores) of
    the reference and the fast path, serial: per swarm the best of ``repeat``, the two
    paths interleaved so that both see the same machine."""
    t_ref = t_fast = 0.0
    v_ref, v_fast = [], []
    for X in batches:
        best = {True: math.inf, False: math.inf}
        got = {}
        for _ in range(repeat):
            for reference in (True, False):
                t = time.process_time()
                got[reference] = np.array([problem.evaluate(x, reference=reference).value for x in X])
                best[reference] = min(best[reference], time.process_time() - t)
        v_ref.append(got[True])
        v_fast.append(got[False])
        t_ref += best[True]
        t_fast += best[False]
    return t_ref, t_fast, v_ref, v_fast


def _through(problem, batches, executor, repeat=1):
    """Wall seconds of ``evaluate_batch`` through ``executor``, per swarm the best of ``repeat``."""
    from cyclopt.optim.evaluate import evaluate_batch

    values = []
    total = 0.0
    for X in batches:
        best = math.inf
        for _ in range(repeat):
            problem._memo.clear()  # time evaluations, not the problem's memory of earlier ones
            t = time.perf_counter()
            f = evaluate_batch(problem, X, executor)[0]
            best = min(best, time.perf_counter() - t)
        values.append(f)
        total += best
    return total, values


class _SwarmTask:
    """Picklable: evaluate a whole swarm serially (what a case worker does)."""

    def __init__(self, problem):
        self.problem = problem

    def __call__(self, X):
        return np.array([self.problem(x) for x in X])


def _side_by_side(problem, batches, pool):
    """Wall seconds for all swarms with whole swarms spread over the pool's workers, each
    evaluated serially: the run's default (``optimiser.parallel = "cases"``: two jobs at once,
    each serial), per design the wall time of the two streams together."""
    t = time.perf_counter()
    values = pool.map(_SwarmTask(problem), batches)
    return time.perf_counter() - t, values


def _workspace_change(problem, batches, reference):
    """``(designs, old, new, twin)``: seconds of the workspace term on the band-3 designs with
    the loop before issue 17 (``positions_loop`` through the public method), the fast path's
    ``counts_loop``, and ``counts_loop``'s serial twin on one thread (its counts checked equal)."""
    designs = []
    for X, V in zip(batches, reference):
        for x, v in zip(X, V):
            if v <= 0.0:
                designs.append(x)
    if not designs:
        return 0, 0.0, 0.0, 0.0
    from cyclopt.kernels.numba_kernel import numba_threads
    from cyclopt.workspace._numba_loops import counts_loop, counts_loop_serial
    from cyclopt.workspace.evaluate import _NUMBA_CHUNK

    t_old = t_new = t_twin = 0.0
    WF, WT, wf, wm = problem._ws_arrays
    grid = problem._plane if problem.options.measure == "area" else problem._volume_grid()
    a_w = problem.options.position_weight
    for i, x in enumerate(designs):
        _, frame = problem._fast_violations(x)
        design = problem._design_of(frame[0])
        t = time.perf_counter()
        a = problem.workspace(design)
        t_old += time.perf_counter() - t
        t = time.perf_counter()
        b = problem._fast_workspace(design, problem.options.measure, frame)
        t_new += time.perf_counter() - t
        if a != b:
            raise SystemExit("counts_loop disagrees with positions_loop")
        g, args = frame[0], frame[3]
        loop_args = (*args, grid, problem._O, WF, WT, wf, wm, a_w < 1.0, a_w > 0.0, float(g["R_s"]), float(g["L_s"]),
                     float(np.max(g["attach"])), _NUMBA_CHUNK)
        if i == 0:
            counts_loop_serial(*loop_args)  # compile (or load) outside the timing
        with numba_threads(1):
            t = time.perf_counter()
            twin = counts_loop_serial(*loop_args)
            t_twin += time.perf_counter() - t
            if twin != counts_loop(*loop_args):
                raise SystemExit("counts_loop_serial disagrees with counts_loop")
    return len(designs), t_old, t_new, t_twin


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="full", choices=["full", "quick"])
    ap.add_argument("--evals", type=int, default=600, help="evaluations of the recorded optimisation per case")
    ap.add_argument("--only", default="", help="';'-separated labels (baseline;left/single curvature, 70 mm;...)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3, help="best of this many per swarm")
    ap.add_argument("--run", metavar="RESULTS_JSON",
                    help="a `cyclopt run` results.json of the same preset: print its wall time per evaluation "
                         "(each job on its worker, and all optimisations side by side) next to this bench's "
                         "single-threaded cost per design")
    args = ap.parse_args()
    run_stages = _run_stages(args.run) if args.run else None

    from cyclopt.optim.evaluate import ProcessPool
    from cyclopt.problem.timing import TimedExecutor
    from cyclopt.study import build
    from cyclopt.study.config import load_preset

    cfg = load_preset(args.preset)
    only = [s.strip() for s in args.only.split(";") if s.strip()] if args.only else []
    t0 = time.perf_counter()
    ts = build.load_recording(cfg.task)
    red = build.reduce_for_optimisation(ts, cfg.task.max_samples)
    print(f"preset {args.preset!r}: task-space (synthetic) {time.perf_counter() - t0:.1f} s; "
          f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} CPUs")
    print(f"{'case':<32}{'designs':>8}{'bands 1/2/3':>14}{'ref 1T':>9}{'fast 1T':>9}{'pool2':>8}{'timed':>8}"
          f"{'side2':>8}{'ref/fast':>9}{'fast/pool2':>11}{'fast/side2':>10}   fast path per term (ms/design): "
          "constraints, coverage, workspace")
    pool = ProcessPool(args.workers)
    ws_lines = []
    fast_1t: dict[str, float] = {}
    try:
        for label, problem, x_std, seed in _problems(cfg, ts, red, only):
            batches = _record(problem, x_std, seed, cfg, args.evals)
            n = sum(len(X) for X in batches)
            _through(problem, batches[:1], pool)  # warm the workers (imports, numba caches)
            t_ref, t_fast, v_ref, v_fast = _serial_pair(problem, batches, args.repeat)
            problem.reset_times()
            for X in batches:
                problem(X)
            terms = problem.times  # the fast path's split per term (wall s)
            t_pool, v_pool = _through(problem, batches, pool, args.repeat)
            t_timed, v_timed = _through(problem, batches, TimedExecutor(), args.repeat)
            t_side, v_side = _side_by_side(problem, batches, pool)
            for vs in (v_fast, v_pool, v_timed, v_side):
                if not all(np.array_equal(a, b) for a, b in zip(v_ref, vs)):
                    raise SystemExit(f"{label}: the fast path's values differ from the reference path's")
            bands = np.bincount([3 if v <= 0 else (2 if v < 3 else 1) for V in v_ref for v in V], minlength=4)[1:]
            ms = [1e3 * t / n for t in (t_ref, t_fast, t_pool, t_timed, t_side)]
            fast_1t[label] = ms[1]
            print(f"{label:<32}{n:>8}{'/'.join(map(str, bands)):>14}{ms[0]:>9.3f}{ms[1]:>9.3f}"
                  f"{ms[2]:>8.3f}{ms[3]:>8.3f}{ms[4]:>8.3f}{t_ref / t_fast:>8.2f}×{t_fast / t_pool:>10.2f}×"
                  f"{t_fast / t_side:>10.2f}×   "
                  + ", ".join(f"{1e3 * terms[k] / max(1, terms['evaluations']):.3f}"
                              for k in ("constraints", "coverage", "workspace")), flush=True)
            n3, t_old, t_new, t_twin = _workspace_change(problem, batches, v_ref)
            if n3:
                ws_lines.append(f"{label:<32}{n3:>8}{1e3 * t_old / n3:>12.2f}{1e3 * t_new / n3:>12.2f}"
                                f"{t_old / t_new:>9.2f}×{1e3 * t_twin / n3:>12.2f}{t_twin / t_new:>10.2f}×")
    finally:
        pool.shutdown()
    print("\nworkspace term of the band-3 designs, ms per design (one thread): positions_loop (before) vs counts_loop "
          "(fast path), and counts_loop's serial twin (compiled without parallel) vs counts_loop")
    print(f"{'case':<32}{'designs':>8}{'positions':>12}{'count':>12}{'ratio':>10}{'twin':>12}{'twin/count':>11}")
    print("\n".join(ws_lines) if ws_lines else "  (no band-3 design in the recorded swarms)")
    if run_stages is not None:
        print(_run_comparison(args.run, run_stages, fast_1t))
    print(f"load average at the end {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"wall {time.perf_counter() - t0:.0f} s")


def _run_stages(path):
    """The time breakdown of a run's results.json (``meta.breakdown``)."""
    import json
    from pathlib import Path

    r = json.loads(Path(path).read_text())
    stages = (r.get("meta") or {}).get("breakdown")
    if not stages:
        raise SystemExit(f"{path}: no time breakdown (meta.breakdown) in this results.json")
    return stages


def _run_comparison(path, stages, fast_1t) -> str:
    """The run's wall ms per evaluation next to this bench's single-threaded CPU ms per design
    (issue 17: with two workers, the first must not exceed the second)."""
    lines = [f"\nthe run's own evaluations ({path}) vs this bench's single-threaded cost per design",
             f"{'case':<32}{'evaluations':>12}{'run ms/eval':>13}{'fast 1T':>9}{'ratio':>8}"
             "   (run: wall of the job's optimisation on its worker, serial)"]
    n_all = t_bench = 0.0
    for label, ms in fast_1t.items():
        st = stages.get(f"{label}/optimisation")
        if not st or not st.get("evaluations"):
            continue
        n = st["evaluations"]
        n_all += n
        t_bench += n * ms
        lines.append(f"{label:<32}{n:>12}{st['per_evaluation_ms']:>13.3f}{ms:>9.3f}{st['per_evaluation_ms'] / ms:>7.2f}×")
    side = next((v for k, v in stages.items() if k.startswith("optimisations, ") and k.endswith("side by side")), None)
    missing = [k[:-len("/optimisation")] for k, v in stages.items()
               if k.endswith("/optimisation") and v.get("evaluations") and k[:-len("/optimisation")] not in fast_1t]
    if side and missing:
        lines.append(f"(all optimisations side by side: needs every case of the run in this bench; missing {missing})")
    elif side and n_all:
        per = 1e3 * side["wall_s"] / side["evaluations"]
        bench = t_bench / n_all
        lines.append(f"{'all, workers side by side':<32}{side['evaluations']:>12}{per:>13.3f}{bench:>9.3f}"
                     f"{per / bench:>7.2f}×   (run: union of the optimisations' wall time; bench: weighted by the "
                     "run's evaluations per case)")
        lines.append("criterion (issue 17): run ≤ fast 1T, i.e. ratio ≤ 1: " + ("met" if per <= bench else "NOT met"))
    return "\n".join(lines)


if __name__ == "__main__":
    main()
