"""Compiled loops over (position × orientation × load) for the workspaces.

Imported only when ``method="numba"`` is asked for; built on the single-pose
kernel :func:`cyclopt.kernels.numba_kernel.pose_margin`.

Speed-ups, each of which returns exactly the brute-force answer:

- early exit: a position stops at its first infeasible combination ("all"
  mode) or its first feasible orientation ("any" mode) unless margins are
  wanted;
- the orientation that decided the previous position (in grid order, a
  neighbour) is tried first: a position's failing orientation usually fails
  its neighbours too. Positions are split into contiguous chunks, one thread
  each, so the heuristic state is per thread and the result is deterministic;
- the scaffold test (tool origin and attachments inside the scaffold) runs
  before the tension kernel and costs a few flops.

Each loop has a serial twin (``*_serial``, :func:`loop_for`): the same Python
function compiled without ``parallel``, so ``prange`` is ``range`` and the chunks
run in order on the calling thread. The results are the same (each chunk's
numbers do not depend on the thread that computes them, and the counts are
integer sums; tested). The two differ in cost: a parallel loop takes 3-4× longer
to compile (the parfor machinery), but its code runs about 1.4× faster even on
one thread (``bench/objective.py``, last table). So the public functions take
the twin on one thread (a run's case worker calls them a few times per case:
compile-bound), and the objective's hot workspace count keeps ``counts_loop``.
"""

from __future__ import annotations

import hashlib
import os
import types
from pathlib import Path

import numpy as np
from numba import config as _numba_config
from numba import get_num_threads, njit, prange

from ..kernels import numba_kernel as _kernel
from ..kernels.numba_kernel import make_work, pose_margin_work


def _drop_stale_cache() -> None:
    """numba's on-disk cache of these loops is keyed on this file only, but the loops
    compile the tension kernel in: when ``numba_kernel.py`` changes, drop our cache
    so the loops are rebuilt with the new kernel instead of silently using the old one."""
    try:
        stamp = hashlib.sha256(Path(_kernel.__file__).read_bytes()).hexdigest()
    except OSError:  # pragma: no cover - the kernel's source is not readable
        return
    here = Path(__file__).resolve()
    dirs = [here.parent / "__pycache__"]
    if _numba_config.CACHE_DIR:  # type: ignore[attr-defined]  # numba's dynamic API
        dirs.append(Path(_numba_config.CACHE_DIR))  # type: ignore[attr-defined]  # numba's dynamic API
    for d in dirs:
        mark = d / f"{here.stem}.kernel-sha256"
        try:
            if mark.is_file() and mark.read_text() == stamp:
                continue
            for f in d.rglob(f"{here.stem}.*.nb*") if d.is_dir() else ():
                f.unlink(missing_ok=True)
            d.mkdir(parents=True, exist_ok=True)
            tmp = mark.with_name(f".{mark.name}.{os.getpid()}")
            tmp.write_text(stamp)
            os.replace(tmp, mark)
        except OSError:  # a read-only install: numba then does not cache here either
            pass


_drop_stale_cache()

__all__ = ["positions_loop", "samples_loop", "counts_loop", "positions_loop_serial", "samples_loop_serial",
           "counts_loop_serial", "loop_for"]


@njit(cache=True, inline="always")
def _outside(p, R, L, aL, Rb, curved, radius, length, pmax):
    """True when the tool origin or its farthest attachment is outside the scaffold."""
    if curved:
        # d = (R Rbᵀ) e_x = R (Rb row 0)
        d0 = R[0, 0] * Rb[0, 0] + R[0, 1] * Rb[0, 1] + R[0, 2] * Rb[0, 2]
        d1 = R[1, 0] * Rb[0, 0] + R[1, 1] * Rb[0, 1] + R[1, 2] * Rb[0, 2]
        d2 = R[2, 0] * Rb[0, 0] + R[2, 1] * Rb[0, 1] + R[2, 2] * Rb[0, 2]
        o0 = p[0] - aL * d0 - (L - aL) * R[0, 0]
        o1 = p[1] - aL * d1 - (L - aL) * R[1, 0]
        o2 = p[2] - aL * d2 - (L - aL) * R[2, 0]
    else:
        d0, d1, d2 = R[0, 0], R[1, 0], R[2, 0]
        o0 = p[0] - L * d0
        o1 = p[1] - L * d1
        o2 = p[2] - L * d2
    if o0 < 0.0 or o0 > length:
        return True
    r2 = radius * radius
    # On the wall counts as outside, as in the tension kernel's attachment test.
    if o1 * o1 + o2 * o2 >= r2:
        return True
    a1 = o1 + pmax * d1
    a2 = o2 + pmax * d2
    return a1 * a1 + a2 * a2 >= r2


@njit(cache=True, parallel=True)
def positions_loop(feed, attach, L, aL, Rb, curved, tmin, tmax, P, Rots, F, T, wf, wm,
                   mode_any, want_margin, check_inside, radius, length, pmax, chunk):
    """For each position m: reduce over orientations k ("all": min, "any": max) of
    the min over loads l of the pose margin. Returns ``(values (M,), evaluations (M,))``;
    without ``want_margin`` only the sign of a value is meaningful."""
    M = P.shape[0]
    K = Rots.shape[0]
    NL = F.shape[0]
    out = np.empty(M)
    evals = np.zeros(M, np.int64)
    n_chunks = (M + chunk - 1) // chunk
    for c in prange(n_chunks):
        first = 0  # the orientation that decided the previous position
        work, perm = make_work(attach.shape[0])
        stop = min(M, (c + 1) * chunk)
        for m in range(c * chunk, stop):
            p = P[m]
            best = -np.inf if mode_any else np.inf
            cnt = 0
            for kk in range(K):
                if kk == 0:
                    k = first
                else:
                    k = kk - 1 if kk - 1 < first else kk
                R = Rots[k]
                mk = np.inf
                if check_inside and _outside(p, R, L, aL, Rb, curved, radius, length, pmax):
                    mk = -np.inf
                else:
                    for l in range(NL):
                        cnt += 1
                        v = pose_margin_work(feed, attach, L, aL, Rb, curved, tmin, tmax, p, R, F[l], T[l],
                                             wf, wm, want_margin, work, perm)
                        if v < mk:
                            mk = v
                        if mk < 0.0 and not want_margin:
                            break
                if mode_any:
                    if mk > best:
                        best = mk
                    if best >= 0.0 and not want_margin:
                        first = k
                        break
                else:
                    if mk < best:
                        best = mk
                    if best < 0.0 and not want_margin:
                        first = k
                        break
            out[m] = best
            evals[m] = cnt
    return out, evals


@njit(cache=True, parallel=True)
def samples_loop(feed, attach, L, aL, Rb, curved, tmin, tmax, P, Rots, F, T, wf, wm,
                 want_margin, check_inside, radius, length, pmax):
    """One pose per sample, each with its own load: ``(N,)`` margins (−inf outside the scaffold)."""
    N = P.shape[0]
    out = np.empty(N)
    chunk = 256
    for c in prange((N + chunk - 1) // chunk):
        work, perm = make_work(attach.shape[0])
        for i in range(c * chunk, min(N, (c + 1) * chunk)):
            if check_inside and _outside(P[i], Rots[i], L, aL, Rb, curved, radius, length, pmax):
                out[i] = -np.inf
            else:
                out[i] = pose_margin_work(feed, attach, L, aL, Rb, curved, tmin, tmax, P[i], Rots[i], F[i], T[i],
                                          wf, wm, want_margin, work, perm)
    return out


@njit(cache=True, inline="always")
def _holds(feed, attach, L, aL, Rb, curved, tmin, tmax, p, R, F, T, wf, wm, no_margin, work, perm):
    """Feasible under every load ``l`` at pose (p, R). ``no_margin`` is a False of type bool
    (not the literal False, which would compile the kernel a second time)."""
    for l in range(F.shape[0]):
        if pose_margin_work(feed, attach, L, aL, Rb, curved, tmin, tmax, p, R, F[l], T[l], wf, wm, no_margin,
                            work, perm) < 0.0:
            return False
    return True


@njit(cache=True, parallel=True)
def counts_loop(feed, attach, L, aL, Rb, curved, tmin, tmax, P, Rots, F, T, wf, wm,
                want_all, want_any, radius, length, pmax, chunk):
    """How many positions are feasible at every orientation ("all", the dexterous
    count) and at some orientation ("any"): ``(n_all, n_any)``, the counts of
    ``positions_loop(...) >= 0`` in the two modes with the scaffold test on and no
    margins (the objective's workspace term). A count not asked for is 0.

    Same decisions, less work:

    - every orientation's scaffold test (a few flops) runs before any tension-kernel
      call, so a position with some orientation outside the scaffold costs no kernel
      call in "all" mode, and those orientations none in "any" mode;
    - each (position, orientation) is evaluated at most once for both counts: "any"
      uses what "all" found (a position dexterous is reachable; an orientation that
      failed is not tried again).
    """
    M = P.shape[0]
    K = Rots.shape[0]
    n_chunks = (M + chunk - 1) // chunk
    counts = np.zeros((n_chunks, 2), np.int64)
    no_margin = want_all and not want_all
    for c in prange(n_chunks):
        first_all = 0  # the orientation that decided the previous position, tried first
        first_any = 0
        work, perm = make_work(attach.shape[0])
        state = np.zeros(K, np.int8)  # 0 not tried, 1 holds, 2 fails, 3 outside the scaffold
        stop = min(M, (c + 1) * chunk)
        n_all = 0
        n_any = 0
        for m in range(c * chunk, stop):
            p = P[m]
            outside = 0
            for k in range(K):
                if _outside(p, Rots[k], L, aL, Rb, curved, radius, length, pmax):
                    state[k] = 3
                    outside += 1
                else:
                    state[k] = 0
            if outside == K:
                continue
            every = outside == 0
            if want_all and every:
                for kk in range(K):
                    k = first_all if kk == 0 else (kk - 1 if kk - 1 < first_all else kk)
                    if _holds(feed, attach, L, aL, Rb, curved, tmin, tmax, p, Rots[k], F, T, wf, wm, no_margin, work, perm):
                        state[k] = 1
                    else:
                        state[k] = 2
                        every = False
                        first_all = k
                        break
                if every:
                    n_all += 1
            if want_any:
                some = False
                for k in range(K):
                    if state[k] == 1:
                        some = True
                        break
                if not some:
                    for kk in range(K):
                        k = first_any if kk == 0 else (kk - 1 if kk - 1 < first_any else kk)
                        if state[k] != 0:
                            continue
                        if _holds(feed, attach, L, aL, Rb, curved, tmin, tmax, p, Rots[k], F, T, wf, wm, no_margin, work, perm):
                            state[k] = 1
                            some = True
                            first_any = k
                            break
                        state[k] = 2
                if some:
                    n_any += 1
        counts[c, 0] = n_all
        counts[c, 1] = n_any
    return counts[:, 0].sum(), counts[:, 1].sum()


def _serial_twin(loop, name: str):
    """``loop``'s Python function compiled again without ``parallel``, under its own name
    (numba's on-disk cache is keyed on the qualified name and line, so the twins do not
    share, or overwrite, each other's cache entries)."""
    f = loop.py_func
    code = f.__code__.replace(co_name=name, co_qualname=name)
    g = types.FunctionType(code, f.__globals__, name, f.__defaults__, f.__closure__)
    g.__qualname__ = name
    g.__module__ = f.__module__
    g.__doc__ = f"Serial twin of :func:`{loop.__name__}` (same results, one thread): see the module's docstring."
    return njit(cache=True)(g)


counts_loop_serial = _serial_twin(counts_loop, "counts_loop_serial")
positions_loop_serial = _serial_twin(positions_loop, "positions_loop_serial")
samples_loop_serial = _serial_twin(samples_loop, "samples_loop_serial")
_TWINS = {counts_loop: counts_loop_serial, positions_loop: positions_loop_serial, samples_loop: samples_loop_serial}


def loop_for(loop, threads: int | None):
    """``loop`` itself, or its serial twin when it would run on one thread: ``threads == 1``,
    or ``threads`` None and numba's current count 1 (a run's case worker). The same results.

    Examples
    --------
    >>> loop_for(counts_loop, 1) is counts_loop_serial
    True
    >>> loop_for(counts_loop, 2) is counts_loop
    True
    """
    if threads is None:
        threads = get_num_threads()
    return _TWINS[loop] if threads == 1 else loop
