"""Feasibility-kernel speed: poses per second, side by side, in one run.

    .venv/bin/python bench/kernel.py [--n-poses 2000000] [--lp-poses 300]

Rows: numba (1 thread, all threads), NumPy reference, per-pose HiGHS LP, for
n = 6 and a straight tool (standard design, poses around home), plus numba for
n = 7. Reports the best of a few repeats (wall clock; the machine may be shared).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import jittered_design, sample_poses  # noqa: E402

import cyclopt  # noqa: E402


def _rate(fn, n, repeats):
    fn()  # warm-up / compile
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return n / best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-poses", type=int, default=2_000_000)
    ap.add_argument("--lp-poses", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    d6 = cyclopt.standard_design()
    P, R, F, T = sample_poses(rng, d6, a.n_poses)
    nt = numba.config.NUMBA_NUM_THREADS
    rows = []
    for label, mode in (("feasible", False), ("margin", True)):
        fn = cyclopt.tension_margin if mode else cyclopt.feasible
        rows.append((f"numba {label}, 1 thread",
                     _rate(lambda fn=fn: fn(d6, P, R, F, T, threads=1), a.n_poses, a.repeats)))
        rows.append((f"numba {label}, {nt} threads",
                     _rate(lambda fn=fn: fn(d6, P, R, F, T, threads=nt), a.n_poses, a.repeats)))
    k = min(a.n_poses, 200_000)
    rows.append(("numpy reference feasible",
                 _rate(lambda: cyclopt.feasible(d6, P[:k], R[:k], F[:k], T[:k], method="numpy"), k, a.repeats)))
    m = a.lp_poses
    rows.append(("HiGHS LP per pose", _rate(lambda: cyclopt.feasible(d6, P[:m], R[:m], F[:m], T[:m], method="lp"), m, 1)))
    d7 = jittered_design(1, 7, False)
    P7, R7, F7, T7 = sample_poses(rng, d7, 200_000)
    rows.append((f"numba n=7 feasible, {nt} threads", _rate(lambda: cyclopt.feasible(d7, P7, R7, F7, T7), 200_000, a.repeats)))
    rows.append((f"numba n=7 margin, {nt} threads",
                 _rate(lambda: cyclopt.tension_margin(d7, P7, R7, F7, T7), 200_000, a.repeats)))
    lp = dict(rows)["HiGHS LP per pose"]
    feas = cyclopt.feasible(d6, P[:100_000], R[:100_000], F[:100_000], T[:100_000]).mean()
    print(f"n = 6 straight (standard design), {a.n_poses:,} poses, {100 * feas:.0f}% feasible; {nt} numba threads")
    print(f"{'method':40s} {'poses/s':>14s} {'× LP':>10s}")
    for name, r in rows:
        print(f"{name:40s} {r:14,.0f} {r / lp:10,.0f}")


if __name__ == "__main__":
    main()
