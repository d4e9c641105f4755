"""Benchmark: one optimisation, serial and on 1 and 2 local Dask workers, in one run.

The same ``cyclopt.optim.minimize`` run (same seed, same budget) is timed

* serially in this process (``executor=None``);
* on a Dask LocalCluster on 127.0.0.1 with 1 and with 2 single-threaded worker
  processes (``cyclopt.parallel.connect("local:N")``);

for two objectives:

* ``esd``  — the project's objective for the default ESD case
  (``cyclopt.study.esd.default_esd_problem()``), whose cost
  per design varies a lot with the design (cheap for infeasible designs, dearer for
  designs that reach the workspace terms);
* ``busy`` — Rastrigin plus CPU-bound NumPy work calibrated here to ~20 ms per
  evaluation (the issue's "realistic cost"), so the Dask overhead can be read against a
  known evaluation time.

Columns: wall time; evaluations per second; speed-up over serial; tasks sent; overhead
per task = (wall_k − wall_serial / k) · k / tasks_k, i.e. worker time per task not spent
evaluating (for k = 1: (wall_1 − wall_serial) / tasks); and whether the result is
bit-identical to the serial run (it must be). Worker start-up and the first evaluation on
each worker (imports, numba compilation) are excluded: a warm-up batch runs first.

Run: .venv/bin/python bench/scale.py [--evals 420] [--objective both|esd|busy] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from cyclopt.optim import minimize
from cyclopt.parallel import connect
from cyclopt.parallel._testing import BusyRastrigin


def calibrate_busy(target_s: float) -> BusyRastrigin:
    """Pick ``reps`` so one evaluation takes about ``target_s`` on this machine."""
    probe = BusyRastrigin(reps=200)
    x = np.zeros(4)
    probe(x)
    per_rep = min(_time(probe, x) for _ in range(3)) / probe.reps
    return BusyRastrigin(reps=max(1, round(target_s / per_rep)))


def _time(f, x) -> float:
    t = time.perf_counter()
    f(x)
    return time.perf_counter() - t


def objectives(which: str):
    out = []
    if which in ("both", "esd"):
        from cyclopt.study.esd import default_esd_problem  # a missing one fails the benchmark, never skips

        t = time.perf_counter()
        p = default_esd_problem()
        print(f"esd: default_esd_problem() built in {time.perf_counter() - t:.1f} s, D = {p.dim}")
        out.append(("esd", p, np.asarray(p.bounds), np.asarray(p.periodic)))
    if which in ("both", "busy"):
        f = calibrate_busy(0.020)
        out.append(("busy-20ms", f, np.array([(-5.12, 5.12)] * 8), None))
    return out


def run(fun, bounds, periodic, evals, executor):
    t = time.perf_counter()
    res = minimize(fun, bounds, periodic=periodic, rng=1, max_evals=evals, executor=executor, progress=False)
    return time.perf_counter() - t, res


def same(a, b) -> bool:
    return bool(np.array_equal(a.x, b.x) and a.fun == b.fun and a.nfev == b.nfev
                and all(np.array_equal(a.history[k], b.history[k]) for k in a.history))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evals", type=int, default=420, help="evaluation budget per run (default 420)")
    ap.add_argument("--objective", choices=("both", "esd", "busy"), default="both")
    ap.add_argument("--workers", default="1,2", help="comma-separated Dask worker counts (default 1,2)")
    args = ap.parse_args()
    counts = [int(k) for k in args.workers.split(",")]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
          f"budget {args.evals} evaluations per run, seed 1")
    rows = []
    for name, fun, bounds, periodic in objectives(args.objective):
        run(fun, bounds, periodic, 42, None)  # warm-up here (numba compilation, caches)
        wall_s, ref = run(fun, bounds, periodic, args.evals, None)
        per_eval = wall_s / ref.nfev
        rows.append((name, "serial", wall_s, ref.nfev / wall_s, 1.0, 0, float("nan"), True, per_eval))
        for k in counts:
            with connect(f"local:{k}") as ex:
                ex.client.wait_for_workers(k, timeout=120)
                ex.map(fun, [np.mean(bounds, axis=1)] * (2 * k), chunksize=1)  # warm-up every worker
                tasks0 = ex.stats["tasks"]
                wall, res = run(fun, bounds, periodic, args.evals, ex)
                tasks = ex.stats["tasks"] - tasks0
            overhead = (wall - wall_s / k) * k / tasks
            rows.append((name, f"dask local:{k}", wall, res.nfev / wall, wall_s / wall, tasks, overhead,
                         same(res, ref), per_eval))
    print()
    print(f"{'objective':<10} {'executor':<14} {'wall s':>8} {'evals/s':>9} {'speed-up':>9} {'tasks':>6} "
          f"{'overhead/task ms':>17} {'same result':>12} {'serial ms/eval':>15}")
    for name, ex, wall, eps, sp, tasks, ov, ok, pe in rows:
        ov_s = "-" if np.isnan(ov) else f"{ov * 1e3:.1f}"
        print(f"{name:<10} {ex:<14} {wall:8.2f} {eps:9.1f} {sp:8.2f}x {tasks:6d} {ov_s:>17} "
              f"{'yes' if ok else 'NO':>12} {pe * 1e3:15.2f}")


if __name__ == "__main__":
    main()
