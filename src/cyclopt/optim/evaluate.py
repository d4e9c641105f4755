"""Evaluating a batch of points: serial, through any ``map``-like executor, or vectorised.

The optimiser never calls the objective itself; it asks for a batch ``X : (B, D)``
and is told the values. This module is the plumbing in between, with one small
protocol for executors:

*an executor is anything with* ``.map(fn, iterable)`` *that returns the results
in order* — ``concurrent.futures.ProcessPoolExecutor`` / ``ThreadPoolExecutor``,
``multiprocessing.Pool``, :class:`ProcessPool` below, or a Dask adapter.

To keep the per-task overhead small next to the evaluation time, the batch is cut
into contiguous chunks of rows — by default one chunk per worker — and each task
evaluates a whole chunk. The number of workers is read from the executor's
``n_workers`` attribute (then ``_max_workers``, ``_processes``; else
``os.cpu_count()``). The values only depend on the rows, never on the chunking,
so the result is the same whatever the executor and the number of workers.

A point *fails* if the objective raises, or returns NaN or -inf for it; a failed
point gets the value +inf (the worst), is counted and logged, and the run goes on.
With ``vectorized=True`` a call that raises fails all rows of its chunk.

Examples
--------
>>> import numpy as np
>>> from cyclopt.optim.testfunctions import rastrigin
>>> f, n_failed = evaluate_batch(rastrigin, np.zeros((3, 2)))
>>> f.tolist(), n_failed
([0.0, 0.0, 0.0], 0)
"""

from __future__ import annotations

import logging
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Iterable, Protocol

import numpy as np

__all__ = ["Executor", "evaluate_batch", "ProcessPool", "n_workers_of", "terminate_executor"]

logger = logging.getLogger("cyclopt.optim")

#: How many failure messages a chunk reports back (the count is always exact).
_MAX_MESSAGES = 3


class Executor(Protocol):
    """What :func:`evaluate_batch` needs from an executor: an ordered ``map``."""

    def map(self, fn: Callable, iterable: Iterable, /) -> Iterable: ...  # pragma: no cover


def n_workers_of(executor: Any) -> int:
    """Number of workers of ``executor`` (``n_workers``, ``_max_workers``, ``_processes``, else CPUs)."""
    for name in ("n_workers", "_max_workers", "_processes"):
        n = getattr(executor, name, None)
        if isinstance(n, int) and n > 0:
            return n
    return os.cpu_count() or 1


class _ChunkEvaluator:
    """Picklable task: evaluate ``fun`` on a chunk of rows (one task per chunk)."""

    def __init__(self, fun: Callable, vectorized: bool):
        self.fun = fun
        self.vectorized = vectorized

    def __call__(self, chunk: np.ndarray) -> tuple[np.ndarray, list[str]]:
        return _evaluate_rows(self.fun, chunk, self.vectorized)


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _evaluate_rows(fun: Callable, X: np.ndarray, vectorized: bool) -> tuple[np.ndarray, list[str]]:
    """Values of ``fun`` on the rows of ``X`` (NaN where it failed) and failure messages."""
    b = X.shape[0]
    messages: list[str] = []
    if vectorized:
        try:
            f = np.asarray(fun(X), dtype=float)
        except Exception as exc:  # a point failing is data, not a crash (see module doc)
            return np.full(b, np.nan), [f"{_describe(exc)} (whole chunk of {b} rows)"]
        if f.shape != (b,):
            raise ValueError(f"vectorized objective returned shape {f.shape} for a batch of shape {X.shape}; expected ({b},)")
        return f, messages
    f = np.empty(b)
    for i in range(b):
        try:
            f[i] = float(fun(X[i]))
        except Exception as exc:  # noqa: BLE001 -- a failing point is counted, not fatal
            f[i] = np.nan
            if len(messages) < _MAX_MESSAGES:
                messages.append(_describe(exc))
    return f, messages


def evaluate_batch(
    fun: Callable,
    X,
    executor: Executor | None = None,
    vectorized: bool = False,
    chunksize: int | None = None,
    *,
    errors: list[str] | None = None,
) -> tuple[np.ndarray, int]:
    """Evaluate ``fun`` on every row of ``X``.

    Parameters
    ----------
    fun : callable
        ``fun(x : (D,)) -> float``, or with ``vectorized=True``
        ``fun(X : (b, D)) -> (b,)``. Must be picklable when the executor uses
        processes (a module-level function or a picklable callable object).
    X : (B, D) array_like
        The points, one per row.
    executor : object with ``.map(fn, iterable)``, optional
        Runs one task per chunk of rows; None evaluates in this process.
    vectorized : bool
        ``fun`` takes a whole (chunk of the) batch.
    chunksize : int, optional
        Rows per task; default ``ceil(B / n_workers)`` (one chunk per worker).
        Ignored without an executor.
    errors : list of str, optional
        If given, messages of the first failures are appended to it.

    Returns
    -------
    f : (B,) ndarray
        The values; +inf where the point failed.
    n_failed : int
        How many points failed (raised, or returned NaN or -inf).

    Examples
    --------
    >>> import numpy as np
    >>> from cyclopt.optim.testfunctions import ackley
    >>> f, _ = evaluate_batch(ackley, np.zeros((4, 3)), vectorized=True)
    >>> bool(np.all(np.abs(f) < 1e-12))
    True
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    b = X.shape[0]
    if b == 0:
        return np.empty(0), 0
    if executor is None:
        f, messages = _evaluate_rows(fun, X, vectorized)
    else:
        if chunksize is None:
            chunksize = math.ceil(b / n_workers_of(executor))
        if chunksize < 1:
            raise ValueError(f"chunksize must be >= 1, got {chunksize}")
        chunks = [X[i : i + chunksize] for i in range(0, b, chunksize)]
        parts = list(executor.map(_ChunkEvaluator(fun, vectorized), chunks))
        f = np.concatenate([p[0] for p in parts])
        messages = [m for p in parts for m in p[1]]
    bad = np.isnan(f) | (f == -np.inf)
    n_failed = int(np.count_nonzero(bad))
    if n_failed:
        f = np.where(bad, np.inf, f)
        first = messages[0] if messages else "returned NaN or -inf"
        logger.warning("%d of %d evaluations failed (first: %s); counted as +inf", n_failed, b, first)
        if errors is not None:
            errors.extend(messages or ["returned NaN or -inf"])
    return f, n_failed


def _parent_watch(parent_pid: int, interval: float = 0.5) -> None:
    """Worker initializer: exit when the parent process dies, and leave Ctrl-C to the parent.

    * Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` — the kernel kills the worker
      as soon as its parent goes (even by SIGKILL). (Strictly it fires when the
      parent *thread* that started the worker ends; :class:`ProcessPool` starts
      its workers from the thread that first maps, normally the main thread.)
    * Everywhere: a daemon thread polling ``os.getppid()`` every ``interval`` s
      (a parent that died re-parents the worker).
    * SIGINT is ignored: Ctrl-C reaches the whole process group, and the parent
      decides (it terminates its workers when interrupted).
    """
    import signal
    import sys
    import threading
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            logger.debug("prctl(PR_SET_PDEATHSIG) failed (errno %d); the watchdog thread remains",
                         ctypes.get_errno())
    if os.getppid() != parent_pid:  # the parent died before we got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="cyclopt-parent-watch", daemon=True).start()


def _worker_init(parent_pid: int, initializer: Callable | None, initargs: tuple) -> None:
    """Worker initializer of :class:`ProcessPool`: :func:`_parent_watch`, then the caller's own."""
    _parent_watch(parent_pid)
    if initializer is not None:
        initializer(*initargs)


def terminate_executor(pool: ProcessPoolExecutor, grace: float = 2.0) -> None:
    """Terminate a :class:`~concurrent.futures.ProcessPoolExecutor`'s workers now and close it.

    SIGTERM first (a worker running :func:`~cyclopt.optim.minimize` writes its
    checkpoint), SIGKILL for those still alive after ``grace`` s; then
    ``shutdown(wait=False, cancel_futures=True)``. Running tasks are lost.
    (Reads the executor's private ``_processes``, as CPython 3.8-3.13 have it;
    3.14 adds ``terminate_workers()``.)
    """
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(grace)
    pool.shutdown(wait=False, cancel_futures=True)


class ProcessPool:
    """A process pool with the ``.map(fn, iterable)`` protocol and a known worker count.

    A thin wrapper over :class:`concurrent.futures.ProcessPoolExecutor` that
    starts workers with ``spawn`` by default (safe next to numba/Dask threads)
    and leaves no orphans:

    * workers exit by themselves when this process dies, even by SIGKILL
      (:func:`_parent_watch`: ``PR_SET_PDEATHSIG`` on Linux, plus a thread
      polling the parent's pid everywhere);
    * a ``map`` interrupted by Ctrl-C or SIGTERM (any ``BaseException``, e.g.
      :class:`~cyclopt.optim.interrupt.Interrupted`) terminates the workers
      at once, without waiting for their running tasks, and re-raises; the pool
      is then closed.

    Parameters
    ----------
    n_workers : int
        Number of worker processes.
    mp_context : str
        ``"spawn"`` (default), ``"forkserver"`` or ``"fork"``.
    initializer : callable, optional
        Also run ``initializer(*initargs)`` in each worker when it starts (e.g. to
        hand it a ``multiprocessing.Queue``, which can only travel this way).
    initargs : tuple

    Examples
    --------
    >>> import numpy as np
    >>> from cyclopt.optim.testfunctions import rastrigin
    >>> with ProcessPool(2) as pool:                      # doctest: +SKIP
    ...     f, _ = evaluate_batch(rastrigin, np.zeros((8, 3)), pool)
    """

    def __init__(self, n_workers: int, mp_context: str = "spawn", *, initializer: Callable | None = None,
                 initargs: tuple = ()):
        import multiprocessing

        if int(n_workers) < 1:
            raise ValueError(f"n_workers must be >= 1, got {n_workers}")
        self.n_workers = int(n_workers)
        self._pool = ProcessPoolExecutor(self.n_workers, mp_context=multiprocessing.get_context(mp_context),
                                         initializer=_worker_init, initargs=(os.getpid(), initializer, initargs))

    def submit(self, fn: Callable, /, *args, **kwargs):
        """Schedule ``fn(*args, **kwargs)`` in a worker; a :class:`concurrent.futures.Future`.

        Unlike :meth:`map` this does not wait: a caller waiting on the futures terminates
        the pool itself when interrupted (:meth:`terminate`).
        """
        return self._pool.submit(fn, *args, **kwargs)

    def map(self, fn: Callable, iterable: Iterable) -> list:
        """Apply ``fn`` to every item, in worker processes; results in order.

        An interruption while waiting terminates the workers (see the class doc).
        """
        try:
            return list(self._pool.map(fn, iterable))
        except BaseException as exc:
            if not isinstance(exc, Exception):  # KeyboardInterrupt, Interrupted, SystemExit
                self.terminate()
            raise

    def worker_pids(self) -> list[int]:
        """Process ids of the running workers (empty before the first ``map``)."""
        procs = getattr(self._pool, "_processes", None) or {}
        return sorted(p.pid for p in list(procs.values()) if p.pid is not None and p.is_alive())

    def terminate(self) -> None:
        """Kill the workers now (SIGTERM, then SIGKILL after 2 s) and close the pool; running tasks are lost."""
        terminate_executor(self._pool)

    def shutdown(self, wait: bool = True) -> None:
        """Stop the workers (after their running tasks)."""
        self._pool.shutdown(wait=wait, cancel_futures=True)

    def __enter__(self) -> "ProcessPool":
        return self

    def __exit__(self, et, ev, tb) -> None:
        if ev is not None and not isinstance(ev, Exception):
            self.terminate()
        else:
            self.shutdown()
