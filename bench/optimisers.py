"""Benchmark: the hybrid optimiser, its ablations and peers at equal evaluation budgets.

For each test function (Rastrigin, Ackley, Griewank, Rosenbrock) in 15 and 18
dimensions and each seed, every optimiser gets exactly the same number of
objective evaluations (``--budget``). Printed: median and interquartile range
of the final best value, and of the evaluations needed to reach a target
(with the number of seeds that reached it).

Optimisers
----------
hybrid, pswarm+annealing, pswarm, pso(ablation)
    ``cyclopt.optim.minimize`` with the options of ``ABLATIONS``.
pso (Clerc-Kennedy)
    A plain constricted PSO (inertia 0.7298, c1 = c2 = 1.49618, no pattern
    search, no annealing, no PFO): the usual PSO, not PSwarm's coefficients.
DE
    ``scipy.optimize.differential_evolution`` (defaults: best1bin, popsize 15,
    ``polish=False``), budget-matched: ``maxiter`` from the budget, and a
    counting wrapper that stops it the moment the budget is used.
CMA-ES
    ``cma`` (defaults, x0 uniform in the box, sigma0 = 0.3 × range,
    ``bounds``), budget via ``maxfevals`` and the same counting wrapper.

ESD objective
-------------
The case study's default problem (``cyclopt.study.esd.default_esd_problem()``) is added to
the table; if it cannot be imported or built the benchmark fails (``--no-esd`` leaves it out).

Run ``python bench/optimisers.py`` (a few minutes); ``--help`` for flags.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from cyclopt.optim import ABLATIONS, minimize
from cyclopt.optim.testfunctions import TEST_FUNCTIONS, test_bounds

#: "Reached" targets per function (the global minimum is 0 for all four).
TARGETS = {"rastrigin": 1.0, "ackley": 1e-3, "griewank": 1e-2, "rosenbrock": 10.0, "esd": None}


class BudgetExhausted(Exception):
    pass


class Counted:
    """Counts evaluations, records best-so-far and when the target was first met; stops at the budget."""

    def __init__(self, fun, budget, target):
        self.fun, self.budget, self.target = fun, budget, target
        self.n, self.best, self.hit = 0, np.inf, None

    def __call__(self, x):
        if self.n >= self.budget:
            raise BudgetExhausted
        self.n += 1
        f = float(self.fun(np.asarray(x, float)))
        if f < self.best:
            self.best = f
        if self.hit is None and self.target is not None and f <= self.target:
            self.hit = self.n
        return f


def evals_to_target(history, target):
    if target is None:
        return None
    ok = np.flatnonzero(history["best_f"] <= target)
    return int(history["nfev"][ok[0]]) if ok.size else None


def run_cyclopt(fun, bounds, budget, seed, target, periodic=None, **options):
    # Test functions are vectorised (same values as row by row, just faster); a problem object is not.
    vec = fun in [tf.fun for tf in TEST_FUNCTIONS.values()]
    res = minimize(fun, bounds, rng=seed, max_evals=budget, vectorized=vec, periodic=periodic, progress=False,
                   **options)
    return res.fun, evals_to_target(res.history, target), res.nfev


def run_de(fun, bounds, budget, seed, target, periodic=None):
    from scipy.optimize import differential_evolution

    c = Counted(fun, budget, target)
    d = len(bounds)
    popsize = 15
    maxiter = max(1, budget // (popsize * d))  # DE stops itself near the budget, the wrapper exactly at it
    try:
        differential_evolution(c, bounds, maxiter=maxiter, popsize=popsize, polish=False, tol=0, rng=seed)
    except BudgetExhausted:
        pass
    return c.best, c.hit, c.n


def run_cma(fun, bounds, budget, seed, target, periodic=None):
    import cma

    b = np.asarray(bounds, float)
    rng = np.random.default_rng(seed)
    x0 = b[:, 0] + rng.random(len(b)) * (b[:, 1] - b[:, 0])
    sigma0 = 0.3 * float(np.mean(b[:, 1] - b[:, 0]))
    c = Counted(fun, budget, target)
    es = cma.CMAEvolutionStrategy(x0, sigma0, {"bounds": [b[:, 0].tolist(), b[:, 1].tolist()],
                                               "maxfevals": budget, "seed": seed + 1, "verbose": -9})
    try:
        while not es.stop():
            X = es.ask()
            es.tell(X, [c(x) for x in X])
    except BudgetExhausted:
        pass
    return c.best, c.hit, c.n


PLAIN_PSO = dict(pattern_search=False, annealing=False, pfo=False, inertia_start=0.7298, inertia_end=0.7298,
                 cognitive=1.49618, social=1.49618)

OPTIMISERS = {
    "hybrid": lambda f, b, n, s, t, p: run_cyclopt(f, b, n, s, t, p, **ABLATIONS["hybrid"]),
    "pswarm+anneal": lambda f, b, n, s, t, p: run_cyclopt(f, b, n, s, t, p, **ABLATIONS["pswarm+annealing"]),
    "pswarm": lambda f, b, n, s, t, p: run_cyclopt(f, b, n, s, t, p, **ABLATIONS["pswarm"]),
    "pso(ablation)": lambda f, b, n, s, t, p: run_cyclopt(f, b, n, s, t, p, **ABLATIONS["pso"]),
    "pso(CK)": lambda f, b, n, s, t, p: run_cyclopt(f, b, n, s, t, p, **PLAIN_PSO),
    "DE": run_de,
    "CMA-ES": run_cma,
}


def problems(dims, names, esd=True):
    for name in names:
        for d in dims:
            tf = TEST_FUNCTIONS[name]
            yield f"{name}-{d}", tf.fun, test_bounds(name, d), TARGETS[name], None
    if not esd:
        return
    # ---- the ESD objective: the default case (left grasper, single curvature, 70 mm) -----------
    # cyclopt.study.esd.default_esd_problem(): a callable problem(x : (D,)) -> float with .bounds (D, 2)
    # and .periodic (D,) bool. A missing or failing one is an error, never a silent skip (--no-esd skips it).
    from cyclopt.study.esd import default_esd_problem

    p = default_esd_problem(threads=1)
    bounds, periodic = np.asarray(p.bounds, float), np.asarray(p.periodic, bool)
    yield "esd", p, bounds, TARGETS["esd"], periodic


def fmt_q(values):
    v = np.asarray(values, float)
    q1, med, q3 = np.percentile(v, [25, 50, 75], method="inverted_cdf")
    return f"{med:9.3g} [{q1:.3g}, {q3:.3g}]"


def fmt_hits(hits, budget):
    h = np.array([np.inf if x is None else x for x in hits], float)
    k = int(np.isfinite(h).sum())
    med = np.percentile(h, 50, method="inverted_cdf")
    q1, q3 = np.percentile(h, [25, 75], method="inverted_cdf")
    s = lambda x: ">B" if not np.isfinite(x) else f"{x:.0f}"  # noqa: E731
    return f"{s(med):>6} [{s(q1)}, {s(q3)}] {k}/{len(h)}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget", type=int, default=10_000, help="evaluations per run (default 10000)")
    ap.add_argument("--seeds", type=int, default=10, help="seeds per cell (default 10)")
    ap.add_argument("--dims", type=int, nargs="+", default=[15, 18])
    ap.add_argument("--functions", nargs="*", default=list(TEST_FUNCTIONS), choices=list(TEST_FUNCTIONS),
                    help="test functions (give none, i.e. a bare --functions, for the ESD objective alone)")
    ap.add_argument("--no-esd", action="store_true", help="leave out the ESD objective")
    ap.add_argument("--optimisers", nargs="+", default=list(OPTIMISERS), choices=list(OPTIMISERS))
    args = ap.parse_args(argv)
    t_all = time.perf_counter()
    print(f"budget {args.budget} evaluations, {args.seeds} seeds; final value: median [IQR]; "
          f"evals to target: median [IQR] reached/seeds ('>B': not within the budget)")
    for label, fun, bounds, target, periodic in problems(args.dims, args.functions, esd=not args.no_esd):
        print(f"\n== {label} (target f <= {target}) ==")
        print(f"{'optimiser':<15}{'final f':>28}   {'evals to target':<26}{'ratio to hybrid':>16}{'time/run':>10}")
        meds = {}
        for name in args.optimisers:
            finals, hits = [], []
            t0 = time.perf_counter()
            for seed in range(args.seeds):
                f, hit, n = OPTIMISERS[name](fun, bounds, args.budget, seed, target, periodic)
                assert n <= args.budget, (name, n)
                finals.append(f)
                hits.append(hit)
            dt = (time.perf_counter() - t0) / args.seeds
            meds[name] = float(np.median(finals))
            ref = meds.get("hybrid")
            ratio = f"{meds[name] / ref:.3g}" if ref not in (None, 0.0) else "-"
            print(f"{name:<15}{fmt_q(finals):>28}   {fmt_hits(hits, args.budget):<26}{ratio:>16}{dt:>9.2f}s",
                  flush=True)
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
