"""``minimize``: any optimiser of the registry as one function call (scipy.optimize style).

One loop over an ask/tell optimiser (:data:`cyclopt.optim.OPTIMISERS`:
``"hybrid"``, ``"cma-es"``) with evaluation (:mod:`cyclopt.optim.evaluate`),
checkpointing (:mod:`cyclopt.optim.checkpoint`), a progress bar, a callback,
and signal handling (:mod:`cyclopt.optim.interrupt`: SIGTERM like Ctrl-C).

Examples
--------
>>> from cyclopt.optim import minimize
>>> from cyclopt.optim.testfunctions import rastrigin
>>> res = minimize(rastrigin, [(-5.12, 5.12)] * 2, rng=3, max_evals=3000, vectorized=True)
>>> bool(res.fun < 1e-6), res.nfev, res.stop
(True, 3000, 'max_evals')
>>> res = minimize(rastrigin, [(-5.12, 5.12)] * 2, method="cma-es", rng=3, max_evals=600, vectorized=True)
>>> res.nfev, res.stage
(600, 'cma-es')
"""

from __future__ import annotations

import logging
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel
from scipy.optimize import OptimizeResult

from .base import ObjectiveError
from .checkpoint import save_checkpoint
from .evaluate import evaluate_batch
from .interrupt import interrupt_signals
from .registry import get_optimiser, load_checkpoint, make_options

__all__ = ["minimize", "FAILURE_LIMIT"]

logger = logging.getLogger("cyclopt.optim")

#: Default share of failed evaluations (raised, NaN, -inf) above which a run is not a success.
FAILURE_LIMIT = 0.5


def _progress_bar(enabled: bool | None, total: int | None, initial: int, desc: str):
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="eval", dynamic_ncols=True, leave=False)


def minimize(
    fun: Callable,
    bounds,
    *,
    method: str = "hybrid",
    rng=None,
    max_evals: int | None = 20_000,
    max_iter: int | None = None,
    periodic=None,
    initial=None,
    executor=None,
    vectorized: bool = False,
    chunksize: int | None = None,
    checkpoint: str | os.PathLike | None = None,
    checkpoint_every: int = 10,
    checkpoint_interval: float = 0.0,
    resume: bool = False,
    problem_id: str | None = None,
    progress: bool | None = None,
    progress_desc: str | None = None,
    callback: Callable[[OptimizeResult], Any] | None = None,
    failure_limit: float = FAILURE_LIMIT,
    options: BaseModel | dict | None = None,
    **kwargs: Any,
) -> OptimizeResult:
    """Minimise ``fun`` over a box with an optimiser of the registry.

    Parameters
    ----------
    fun : callable
        ``fun(x : (D,)) -> float``; with ``vectorized=True``
        ``fun(X : (B, D)) -> (B,)``. Raising, NaN or -inf for a point counts
        as +inf (logged, counted in ``n_failed``).
    bounds : (D, 2) array_like or scipy.optimize.Bounds
    method : str
        A name in :data:`cyclopt.optim.OPTIMISERS`: ``"hybrid"`` (default,
        the seed's PSwarm + annealing + PFO) or ``"cma-es"``.
    rng : int, Generator or None
        Same seed, same result, whatever ``executor`` and its worker count.
        Ignored when resuming (the checkpoint holds the generator state).
    max_evals, max_iter : int or None
        Budgets; ``max_evals`` is met exactly.
    periodic : (D,) bool array_like, optional
        Wrap-around dimensions (angles); CMA-ES searches them as bounded.
    initial : (k, D) array_like, optional
        Known points evaluated first (hybrid: placed in the first swarm; CMA-ES:
        injected into the first generation, row 0 is the start).
    executor : object with ``.map(fn, iterable)``, optional
        ``concurrent.futures`` executor, ``multiprocessing.Pool``,
        :class:`~cyclopt.optim.evaluate.ProcessPool`, a Dask adapter...; None
        evaluates serially here.
    vectorized : bool
        ``fun`` takes the whole batch (or, with an executor, a chunk of it).
    chunksize : int, optional
        Rows per executor task (default: one chunk per worker).
    checkpoint : path, optional
        Checkpoint file (:mod:`cyclopt.optim.checkpoint`, the same format for
        every method); written atomically every ``checkpoint_every``
        iterations (but at most once per ``checkpoint_interval`` seconds), at
        the end, and on interruption; the one it replaces is kept as
        ``<checkpoint>.prev``.
    checkpoint_interval : float
        s. Least time between two periodic checkpoints (0: every
        ``checkpoint_every`` iterations): a CMA-ES checkpoint holds its whole
        log, so writing it every few generations costs time; the result never
        depends on it.
    resume : bool
        Continue from ``checkpoint`` if it exists (refused if it is of a
        different problem: method, bounds, options, budgets or ``problem_id`` differ).
    problem_id : str, optional
        Identity of the problem, stored in and checked against the checkpoint.
    progress : bool or None
        Progress bar (best value, evaluations, mesh size / step size, stage);
        None: on only when stderr is a terminal.
    progress_desc : str, optional
        Label of the progress bar (default: ``method``).
    callback : callable, optional
        ``callback(intermediate_result)`` after each iteration; returning True
        stops the run (``stop == "callback"``).
    failure_limit : float
        If more than this share of the evaluations failed (raised, NaN, -inf),
        the result has ``success=False`` and a message saying so (+inf is a
        legal value, not a failure).
    options : pydantic model or dict, optional
        The method's options (:class:`~cyclopt.optim.hybrid.HybridOptions`,
        :class:`~cyclopt.optim.cmaes.CMAOptions`).
    **kwargs
        Fields of the method's options, e.g. ``pfo=False``, ``swarm_size=30``
        (hybrid), ``sigma0=0.2`` (CMA-ES); a field of another method is an error.

    Returns
    -------
    OptimizeResult
        ``x, fun, nfev, nit, n_failed, stop, success, message, stage, method, history``.

    Raises
    ------
    Interrupted
        SIGINT (Ctrl-C) or SIGTERM arrived (main thread only; a
        ``KeyboardInterrupt``); the checkpoint, if any, was written first. A
        plain ``KeyboardInterrupt`` (raised by ``fun`` or ``callback``) is
        handled alike.
    ObjectiveError
        The objective failed on every point of the first batch.
    CheckpointMismatch
        ``resume`` with a checkpoint of another problem.
    CheckpointError
        ``resume`` with a damaged checkpoint (the message names the file and
        the remedies).
    """
    if checkpoint_every < 1:
        raise ValueError(f"checkpoint_every must be >= 1, got {checkpoint_every}")
    if not checkpoint_interval >= 0.0:
        raise ValueError(f"checkpoint_interval must be >= 0 s, got {checkpoint_interval}")
    if not 0.0 <= failure_limit <= 1.0:
        raise ValueError(f"failure_limit must be in [0, 1], got {failure_limit}")
    entry = get_optimiser(method)
    opts = make_options(method, options, **kwargs)
    solver = entry.solver(bounds, rng=rng, max_evals=max_evals, max_iter=max_iter, periodic=periodic,
                          initial=initial, options=opts)
    path = Path(checkpoint) if checkpoint is not None else None
    if resume and path is None:
        raise ValueError("resume=True needs a checkpoint path")
    if resume and path is not None and path.exists():
        solver = load_checkpoint(path, expect=solver.fingerprint(problem_id), method=method)
        logger.info("resumed %s at iteration %d, %d evaluations", path, solver.nit, solver.nfev)
    elif path is not None and path.exists() and not resume:
        logger.info("overwriting checkpoint %s (resume=False)", path)

    bar = _progress_bar(progress, solver.max_evals, solver.nfev, progress_desc or method)
    errors: list[str] = []
    last_saved = solver.nit
    saved_at = time.monotonic()
    try:
        with interrupt_signals() as guard:
            try:
                while solver.stop() is None:
                    # ask() leaves state_dict() as it was: an interruption before tell() saves a consistent state.
                    X = solver.ask()
                    f, n_failed = evaluate_batch(fun, X, executor, vectorized, chunksize, errors=errors)
                    nit = solver.nit
                    with guard.deferred():
                        try:
                            solver.tell(X, f, n_failed=n_failed)
                        except ObjectiveError as exc:
                            first = f" First failure: {errors[0]}" if errors else ""
                            raise ObjectiveError(f"{exc}.{first}") from None
                    if bar is not None:
                        bar.update(X.shape[0])
                        bar.set_postfix(best=f"{solver.best_f:.6g}", mesh=f"{solver.mesh_size:.3g}",
                                        stage=solver.stage, refresh=False)
                    if solver.nit > nit:
                        if callback is not None and callback(solver.result) is True:
                            solver.request_stop("callback")
                        if (path is not None and solver.nit - last_saved >= checkpoint_every
                                and time.monotonic() - saved_at >= checkpoint_interval):
                            with guard.deferred():
                                save_checkpoint(path, solver, problem_id)
                            last_saved, saved_at = solver.nit, time.monotonic()
                if path is not None:
                    with guard.deferred():
                        save_checkpoint(path, solver, problem_id)
            except KeyboardInterrupt as exc:
                if path is not None:
                    with guard.deferred():
                        save_checkpoint(path, solver, problem_id)
                    logger.warning("%s: checkpoint written to %s at %d evaluations; resume with resume=True",
                                   str(exc) or "interrupted", path, solver.nfev)
                raise
    finally:
        if bar is not None:
            bar.close()
    return _finish(solver.result, method, failure_limit, errors)


def _finish(res: OptimizeResult, method: str, failure_limit: float, errors: list[str]) -> OptimizeResult:
    """Add ``method``; a run whose evaluations mostly failed is not a success, and says so."""
    res.method = method
    if res.n_failed:
        share = res.n_failed / max(res.nfev, 1)
        first = f"; first failure: {errors[0]}" if errors else ""
        if share > failure_limit:
            res.success = False
            res.message = (f"{res.n_failed} of {res.nfev} evaluations failed ({100 * share:.1f} %, more than "
                           f"{100 * failure_limit:g} %) and counted as +inf{first}; the result is not trustworthy "
                           f"(was: {res.message})")
            logger.error("%s", res.message)
        else:
            logger.warning("%d of %d evaluations failed and counted as +inf%s", res.n_failed, res.nfev, first)
    return res
