"""The kernels a run's case worker calls, in groups the workers compile side by side.

In a fresh clone every process that evaluates compiles the same kernels; two case
workers started together would each compile all of them (about 19 s each here).
:func:`warm` compiles one named group; :data:`PHASES` splits the groups so that the
workers compile different ones at the same time and then load each other's from
the cache (``cyclopt.study.caseruns`` runs phase 1 in every worker, waits, then
phase 2): a group of phase 2 calls a function phase 1 compiled, which it then loads.
Each layer warms its own kernels (``kernels.warm``, ``workspace.warm``, ``problem.warm``);
this module, above them all, only groups them.

Examples
--------
>>> sorted(GROUPS) == sorted(g for phase in PHASES for g in phase)
True
"""

from __future__ import annotations

import time
from concurrent.futures import wait
from typing import Callable

import numpy as np

from ..kernels.warm import warm_block_kernel, warm_coverage, warm_tension_kernel
from ..problem.warm import warm_constraints
from ..workspace.warm import warm_public_loops, warm_workspace_count

__all__ = ["GROUPS", "PHASES", "warm", "warm_in"]


def _collisions() -> None:
    # the bimanual collision gaps (the joint cases and the compatibility table, at the run's end)
    from ..bimanual._numba_collisions import pair_gaps_loop

    a, f, tube, r = np.zeros((1, 6, 3)), np.zeros((6, 3)), np.zeros((1, 2, 2, 3)), np.ones(2)
    pair_gaps_loop(a, f, tube, a.copy(), f.copy(), tube.copy(), r, r.copy())


#: Group name → what it compiles.
GROUPS: dict[str, tuple[Callable[[], None], ...]] = {
    "tension kernel": (warm_tension_kernel,),
    "constraints and block kernel": (warm_constraints, warm_block_kernel),
    "workspace count": (warm_workspace_count,),
    "coverage, public loops and collisions": (warm_coverage, warm_public_loops, _collisions),
}
#: Groups compiled side by side, phase after phase (the groups of phase 2 call the tension kernel).
PHASES: tuple[tuple[str, ...], ...] = (("tension kernel", "constraints and block kernel"),
                                       ("workspace count", "coverage, public loops and collisions"))


def warm(group: str) -> float:
    """Compile (or load) the functions of ``group`` (:data:`GROUPS`); the seconds it took.

    Raises ``KeyError`` for an unknown group.
    """
    fns = GROUPS[group]
    t = time.perf_counter()
    for fn in fns:
        fn()
    return time.perf_counter() - t


def warm_in(pool) -> float:
    """Compile (or load) every group in ``pool``'s workers (an executor with ``submit``): each
    phase's groups at the same time, then the next phase, which loads what the first compiled from
    numba's cache. The wall seconds it took; a worker's error is raised here."""
    t = time.perf_counter()
    for phase in PHASES:
        futures = [pool.submit(warm, group) for group in phase]
        wait(futures)  # the whole phase, also when one group fails
        for f in futures:
            f.result()
    return time.perf_counter() - t
