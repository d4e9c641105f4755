"""Evaluate batches on a Dask cluster through the ``executor.map`` interface.

:class:`DaskExecutor` has the one method the optimiser needs, ``map(fn, iterable)``,
returning the results in input order, so it plugs into
``cyclopt.optim.minimize(..., executor=...)`` unchanged. Three things make it fit an
optimiser that evaluates one swarm batch at a time:

* **Chunking.** A batch of rows is grouped into about ``n_workers × chunks_per_worker``
  tasks, so the scheduler's per-task cost (≈1 ms) stays small next to the evaluations
  in a task. (If the caller already chunked the batch, each item is one chunk and this
  adds nothing.)
* **Scatter once.** The callable — typically an objective that holds the whole
  task-space — is scattered to every worker (``broadcast=True``) the first time it is
  seen and the future is reused while the caller passes the same object (or a
  ``functools.partial``/bound method of the same objects). Tasks then carry only their
  rows.
* **Faults.** A worker that dies mid-batch is handled by the scheduler, which reruns its
  tasks elsewhere; a task that exhausts the scheduler's ``allowed-failures`` (a
  ``KilledWorker``), or whose scattered input was lost, is resubmitted (``resubmits``
  times) after re-scattering. Results are gathered by chunk index, so order and content
  do not depend on which worker ran what. Losing the *scheduler* cannot be recovered
  from inside a run: :class:`SchedulerLostError` stops it, naming the address, and the
  optimiser's last checkpoint is where ``--resume`` continues.

``dask.distributed`` is imported only when a cluster is used (the ``cyclopt[dask]`` extra).

Examples
--------
>>> from cyclopt.parallel import connect
>>> with connect("local:2") as ex:          # doctest: +SKIP
...     list(ex.map(abs, [-1, -2, 3]))
[1, 2, 3]
"""

from __future__ import annotations

import concurrent.futures
import functools
import logging
import math
import time
import types
import uuid
from collections.abc import Callable, Iterable
from typing import Any

from .spec import ExecutorSpec, parse_dask_option

__all__ = ["DaskConnectionError", "DaskExecutor", "SchedulerLostError", "connect"]

log = logging.getLogger(__name__)


class DaskConnectionError(ConnectionError):
    """The Dask scheduler could not be reached."""

    def __init__(self, message: str, address: str | None = None):
        super().__init__(message)
        self.address = address


class SchedulerLostError(DaskConnectionError):
    """The connection to the Dask scheduler was lost in the middle of a run.

    The run cannot go on (the scheduler held the task state); the message names the
    address and says to resume from the last checkpoint with ``--resume``.
    """


#: Loggers of the client side of ``distributed`` whose messages :class:`DaskExecutor` demotes to DEBUG
#: while it is open: when the scheduler goes away they print pages of tracebacks (CommClosedError,
#: reconnect attempts) although the run already stops with one clear :class:`SchedulerLostError`.
CLIENT_LOGGERS = ("distributed.client", "distributed.batched", "distributed.core", "distributed.comm",
                  "distributed.comm.core", "distributed.comm.tcp", "distributed.utils")


class _ToDebug(logging.Filter):
    """Treat a record as DEBUG: dropped unless its logger is enabled for DEBUG (then shown as DEBUG)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno > logging.DEBUG:
            record.levelno, record.levelname = logging.DEBUG, "DEBUG"
        return logging.getLogger(record.name).isEnabledFor(logging.DEBUG)


_QUIET = _ToDebug()
_quiet_users = 0


def _quiet_client_logs(on: bool) -> None:
    """Install (``on``) or remove the DEBUG demotion on :data:`CLIENT_LOGGERS`; reference-counted."""
    global _quiet_users
    _quiet_users += 1 if on else -1
    if on and _quiet_users == 1:
        for name in CLIENT_LOGGERS:
            logging.getLogger(name).addFilter(_QUIET)
    elif not on and _quiet_users == 0:
        for name in CLIENT_LOGGERS:
            logging.getLogger(name).removeFilter(_QUIET)


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "Dask execution needs the optional dependency 'distributed'; install cyclopt[dask]"
        ) from exc
    return distributed


def _apply_chunk(fn: Callable, chunk: list[tuple]) -> list:
    """Run on a worker: ``fn`` over one chunk of argument tuples."""
    return [fn(*args) for args in chunk]


def _identity(fn: Callable) -> tuple:
    """A key that is equal for the same callable built again from the same objects.

    ``functools.partial(f, big)``, ``obj.method`` or a small wrapper object whose
    attributes are the same objects, made afresh for every batch, still maps to the
    same key, so the large objects inside are scattered once. (As for any read-only
    input: mutating the objective in place between batches is not detected.)
    """
    if isinstance(fn, functools.partial):
        return ("partial", _identity(fn.func), tuple(id(a) for a in fn.args),
                tuple(sorted((k, id(v)) for k, v in fn.keywords.items())))
    if isinstance(fn, types.MethodType):
        return ("method", id(fn.__func__), id(fn.__self__))
    if isinstance(fn, (types.FunctionType, types.BuiltinFunctionType, type)):
        return ("object", id(fn))
    attrs = getattr(fn, "__dict__", None)
    if isinstance(attrs, dict):
        # A wrapper object rebuilt per batch around the same objective (e.g. the
        # optimiser's chunk evaluator) is the same callable: compare its attributes.
        return ("attrs", id(type(fn)), tuple(sorted((k, id(v)) for k, v in attrs.items())))
    return ("object", id(fn))


class DaskExecutor:
    """A ``map``-style executor on a ``dask.distributed.Client``.

    Parameters
    ----------
    client : distributed.Client
        A connected client. Use :func:`connect` to make one from a spec string.
    chunks_per_worker : int, default 2
        Tasks per worker thread in one ``map`` call when ``chunksize`` is not given.
        2 leaves room to balance uneven chunks while keeping task count ≈ 2 × workers.
    scatter : bool, default True
        Scatter the callable once (broadcast) and reuse it; ``False`` ships it inside
        every task (only useful to measure what scattering saves).
    resubmits : int, default 2
        How many times a chunk is resubmitted after a ``KilledWorker`` or lost input,
        on top of the scheduler's own rescheduling. A chunk that keeps killing workers
        (a segfault, out of memory) then raises.
    scatter_timeout : float, default 10
        Seconds a scatter may take before it is abandoned and retried without broadcast.
    retries : int, default 0
        Dask ``retries`` for exceptions raised by ``fn`` itself. 0 because objectives
        are deterministic: an exception would repeat; it is re-raised as ``map`` does.
    close_client : bool, default False
        Close ``client`` in :meth:`close`. :func:`connect` sets it for the clients it
        makes; a client you pass in stays yours.
    owned : sequence, optional
        Objects with ``close()`` (a LocalCluster) closed by :meth:`close`.

    Attributes
    ----------
    stats : dict
        Counters: ``maps``, ``tasks``, ``items``, ``scatters``, ``resubmitted``.
    """

    def __init__(self, client, *, chunks_per_worker: int = 2, scatter: bool = True,
                 resubmits: int = 2, retries: int = 0, scatter_timeout: float = 10.0,
                 close_client: bool = False, owned: Iterable[Any] = ()):
        if chunks_per_worker < 1:
            raise ValueError(f"chunks_per_worker must be ≥ 1, got {chunks_per_worker}")
        self.client = client
        self.chunks_per_worker = int(chunks_per_worker)
        self.scatter = bool(scatter)
        self.resubmits = int(resubmits)
        self.retries = int(retries)
        self.scatter_timeout = float(scatter_timeout)
        self._owned = list(owned)
        self._close_client = bool(close_client)
        # Kept for messages: after a loss the client no longer knows the address.
        self._address = getattr(client.scheduler, "address", None) or "the Dask scheduler"
        self._fn_key: tuple | None = None
        self._fn_obj: Callable | None = None  # keeps the ids in _fn_key valid
        self._fn_future: Any = None
        self.stats = dict(maps=0, tasks=0, items=0, scatters=0, resubmitted=0)
        self._closed = False
        self.quiet = False
        self._set_quiet(True)

    def _set_quiet(self, on: bool) -> None:
        if on != self.quiet:
            self.quiet = on
            _quiet_client_logs(on)

    # -- information -------------------------------------------------------------
    @property
    def address(self) -> str:
        """The scheduler's address, e.g. ``tcp://127.0.0.1:8786``."""
        return self._address

    @property
    def n_workers(self) -> int:
        """Worker threads currently connected (the parallelism a batch can use)."""
        with self._guard("asking for the workers"):
            return int(sum(self.client.nthreads().values()))

    # concurrent.futures.ProcessPoolExecutor exposes this; chunking code often reads it.
    @property
    def _max_workers(self) -> int:
        return max(1, self.n_workers)

    def __repr__(self) -> str:
        state = "closed" if self._closed else self.address
        return f"DaskExecutor({state})"

    # -- errors ------------------------------------------------------------------
    def _lost(self, doing: str, cause: BaseException | None = None) -> SchedulerLostError:
        first = str(cause).strip().splitlines()[0] if cause is not None and str(cause).strip() else ""
        why = f" ({type(cause).__name__}: {first})" if first else ""
        return SchedulerLostError(
            f"lost the connection to the Dask scheduler at {self.address} while {doing}{why}. "
            "The run is stopped; start the scheduler again (or pick another with --dask) and "
            "resume with --resume from the last checkpoint.",
            address=self.address,
        )

    def _connected(self) -> bool:
        return self.client.status == "running"

    def _still_connected(self, grace: float = 5.0) -> bool:
        """After a communication error: whether the client is still connected once it has had
        ``grace`` s to notice. A call to a scheduler that just died can fail before the client's
        status changes, and that error is the scheduler's loss, not another fault."""
        deadline = time.monotonic() + grace
        while self._connected():
            if time.monotonic() >= deadline:
                return True
            time.sleep(0.05)
        return False

    class _GuardCtx:
        def __init__(self, ex: "DaskExecutor", doing: str):
            self.ex, self.doing = ex, doing

        def __enter__(self):
            if not self.ex._connected():
                raise self.ex._lost(self.doing)
            return self

        def __exit__(self, et, ev, tb):
            if ev is None or isinstance(ev, SchedulerLostError):
                return False
            comm_errors = (OSError, TimeoutError)
            try:
                from distributed.comm.core import CommClosedError

                comm_errors = comm_errors + (CommClosedError,)
            except ImportError:  # pragma: no cover
                pass
            if isinstance(ev, comm_errors + (concurrent.futures.CancelledError,)) and not self.ex._still_connected():
                raise self.ex._lost(self.doing, ev) from ev
            return False

    def _guard(self, doing: str) -> "DaskExecutor._GuardCtx":
        return DaskExecutor._GuardCtx(self, doing)

    # -- scattering --------------------------------------------------------------
    def _remote(self, fn: Callable, *, force: bool = False):
        """The callable as tasks should receive it: a scattered future, reused."""
        if not self.scatter:
            return fn
        key = _identity(fn)
        fresh = self._fn_future is None or key != self._fn_key
        # Scattered data cannot be recomputed: if every worker holding it died, send it again.
        lost = not fresh and self._fn_future.status != "finished"
        if fresh or force or lost:
            self._forget_fn()
            with self._guard("sending the objective to the workers"):
                self._fn_future = self._scatter(fn, broadcast=fresh and not (force or lost))
            self._fn_key, self._fn_obj = key, fn
            self.stats["scatters"] += 1
        return self._fn_future

    def _scatter(self, fn: Callable, broadcast: bool):
        """Scatter with a time limit. A new callable is broadcast to every worker up front;
        after a fault one copy is sent and workers fetch it from each other on demand,
        because replicating onto a cluster that is still losing or restarting workers can
        stall. A stalled broadcast is abandoned after ``scatter_timeout`` s and retried
        that way too."""
        # Client.scatter has no overall time limit; Client.sync(..., callback_timeout) adds one.
        # A worker that dies while receiving the data closes its stream (CommClosedError,
        # an OSError): that is a fault to retry too, as long as the scheduler is there.
        for bc in ((True, False, False, False) if broadcast else (False, False, False)):
            try:
                return self.client.sync(self.client._scatter, fn, broadcast=bc, hash=False,
                                        callback_timeout=self.scatter_timeout)
            except (TimeoutError, OSError) as exc:
                if not self._connected():
                    raise
                log.warning("sending the objective to the workers failed (%s, broadcast=%s); retrying",
                            type(exc).__name__, bc)
                time.sleep(0.2)
        raise TimeoutError(f"could not send the objective to the workers of {self.address} "
                           f"(time limit {self.scatter_timeout:g} s per try); is the cluster healthy?")

    def _forget_fn(self) -> None:
        fut, self._fn_future, self._fn_key, self._fn_obj = self._fn_future, None, None, None
        if fut is not None and self._connected():
            try:
                fut.release()
            except Exception:  # releasing is housekeeping; a failure here changes no result
                log.debug("could not release a scattered callable", exc_info=True)

    # -- the executor interface ----------------------------------------------------
    def map(self, fn: Callable, *iterables: Iterable, chunksize: int | None = None) -> list:
        """``[fn(*args) for args in zip(*iterables)]``, evaluated on the cluster, in order.

        Parameters
        ----------
        fn : callable
            Must be picklable (cloudpickle); it is scattered once and reused.
        *iterables
            As for builtin ``map``; consumed eagerly.
        chunksize : int, optional
            Items per task. Default: ``ceil(len / (n_workers × chunks_per_worker))``.

        Returns
        -------
        list
            The results in input order (a list, so it is also an iterator's source).

        Raises
        ------
        SchedulerLostError
            The scheduler went away during the call.
        Exception
            Whatever ``fn`` raised for an item (the first failing chunk's exception).
        """
        if self._closed:
            raise RuntimeError("this DaskExecutor is closed")
        items = list(zip(*iterables))
        if not items:
            return []
        if chunksize is None:
            slots = max(1, self.n_workers) * self.chunks_per_worker
            chunksize = math.ceil(len(items) / slots)
        elif chunksize < 1:
            raise ValueError(f"chunksize must be ≥ 1, got {chunksize}")
        chunks = [items[i : i + chunksize] for i in range(0, len(items), chunksize)]
        self.stats["maps"] += 1
        self.stats["items"] += len(items)
        out = self._run_chunks(fn, chunks)
        return [r for part in out for r in part]

    def _run_chunks(self, fn: Callable, chunks: list[list[tuple]]) -> list[list]:
        distributed = _import_distributed()
        from distributed import KilledWorker

        results: list[list | None] = [None] * len(chunks)
        pending = list(range(len(chunks)))
        batch = uuid.uuid4().hex[:12]
        force_scatter = False
        for attempt in range(self.resubmits + 1):
            fn_ref = self._remote(fn, force=force_scatter)
            with self._guard("submitting evaluations"):
                futures = {
                    i: self.client.submit(
                        _apply_chunk, fn_ref, chunks[i], key=f"cyclopt-eval-{batch}-{i}-{attempt}",
                        pure=False, retries=self.retries,
                    )
                    for i in pending
                }
            self.stats["tasks"] += len(futures)
            # Fast path, one round trip: gather everything; any failure falls through to
            # the careful path below, which waits for all and sorts the failures out.
            try:
                with self._guard("gathering results"):
                    got = self.client.gather(list(futures.values()))
            except SchedulerLostError:
                raise
            except Exception:
                pass
            else:
                for i, r in zip(pending, got):
                    results[i] = r
                for f in futures.values():
                    f.release()
                return results  # type: ignore[return-value]
            with self._guard("waiting for evaluations"), self.client.as_current():
                try:
                    distributed.wait(list(futures.values()))
                except concurrent.futures.CancelledError:
                    # Raised for cancelled futures; sorted out below: a lost scheduler
                    # stops the run, a lost input (the scattered callable) is resubmitted.
                    if not self._connected():
                        raise
            if not self._connected():
                done = sum(f.status == "finished" for f in futures.values())
                raise self._lost(f"waiting for evaluations ({done} of {len(futures)} tasks of this batch had finished)")
            try:
                finished = [i for i, f in futures.items() if f.status == "finished"]
                if finished:
                    with self._guard("gathering results"):
                        got = self.client.gather([futures[i] for i in finished])
                    for i, r in zip(finished, got):
                        results[i] = r
                done = set(finished)
                retry: list[int] = []
                for i in pending:
                    if i in done:
                        continue
                    f = futures[i]
                    if f.status == "error":
                        if not isinstance(f.exception(), KilledWorker):
                            f.result()  # re-raises fn's own exception with its traceback
                    else:  # cancelled or lost: its input (the scattered callable) went away
                        force_scatter = True
                    retry.append(i)
            finally:
                for f in futures.values():
                    f.release()
            if not retry:
                return results  # type: ignore[return-value]
            if attempt < self.resubmits:
                log.warning("resubmitting %d of %d evaluation tasks after a worker failure", len(retry), len(chunks))
                self.stats["resubmitted"] += len(retry)
            pending = retry
        raise RuntimeError(
            f"{len(pending)} evaluation task(s) failed {self.resubmits + 1} times because the worker running "
            f"them died (KilledWorker) or their input was lost; an evaluation that crashes its worker "
            f"(segfault, out of memory) is the usual cause"
        )

    def submit(self, fn: Callable, *args, **kwargs):
        """Submit one call; returns a ``distributed.Future`` (``.result()`` like concurrent.futures)."""
        with self._guard("submitting a task"):
            return self.client.submit(fn, *args, pure=False, **kwargs)

    # -- lifetime ----------------------------------------------------------------
    def close(self) -> None:
        """Close what this executor opened (its client, a LocalCluster). Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._forget_fn()
        if self._close_client:
            try:
                self.client.close(timeout=5)
            except Exception:  # the scheduler may already be gone; closing must not mask the real error
                log.debug("client close failed", exc_info=True)
        for obj in reversed(self._owned):
            try:
                obj.close(timeout=10)
            except Exception:
                log.debug("closing %r failed", obj, exc_info=True)
        self._set_quiet(False)

    def __del__(self):  # an executor dropped without close() must not keep the logs quiet
        try:
            self._set_quiet(False)
        except Exception:  # interpreter shutdown: logging may be gone
            pass

    def __enter__(self) -> "DaskExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __getstate__(self):
        raise TypeError("a DaskExecutor holds a live connection and cannot be pickled; pass the spec string instead")


def connect(spec: str | ExecutorSpec | Any, *, timeout: float = 30.0, dashboard: bool = False,
            chunks_per_worker: int = 2, scatter: bool = True, resubmits: int = 2,
            scatter_timeout: float = 10.0, silence_logs: int = logging.WARNING, **cluster_kwargs) -> DaskExecutor:
    """Open a :class:`DaskExecutor` from a ``--dask`` spec (or wrap a ``Client``).

    Parameters
    ----------
    spec : str, ExecutorSpec or distributed.Client
        ``"tcp://HOST:PORT"`` connects to a running scheduler (closing the executor closes
        only the client). ``"local:N"`` starts a LocalCluster on 127.0.0.1 with N worker
        processes of one thread each, no dashboard unless ``dashboard=True`` (then on
        127.0.0.1 only); closing the executor shuts it down. A ``Client`` is wrapped as is
        and not closed.
    timeout : float
        Seconds to wait for the scheduler to answer.
    dashboard : bool
        Serve the LocalCluster dashboard on 127.0.0.1 (random port; see ``ex.client.dashboard_link``).
    **cluster_kwargs
        Passed to ``LocalCluster`` (e.g. ``memory_limit``).

    Returns
    -------
    DaskExecutor
        A context manager.

    Raises
    ------
    DaskConnectionError
        The scheduler at the address did not answer within ``timeout``.
    """
    distributed = _import_distributed()
    opts: dict[str, Any] = dict(chunks_per_worker=chunks_per_worker, scatter=scatter, resubmits=resubmits,
                scatter_timeout=scatter_timeout)
    if isinstance(spec, distributed.Client):
        return DaskExecutor(spec, **opts)
    if isinstance(spec, str):
        spec = parse_dask_option(spec)
    if not isinstance(spec, ExecutorSpec) or not spec.is_dask:
        raise ValueError(f"connect() needs a Dask spec ('tcp://HOST:PORT' or 'local:N'), got {spec!r}")
    if spec.kind == "local":
        # The scheduler always serves HTTP (health, metrics; the dashboard if asked for):
        # keep it on the loopback, on a free port rather than 8787 (which may be taken).
        scheduler_kwargs = {"dashboard": bool(dashboard), "dashboard_address": "127.0.0.1:0",
                            **cluster_kwargs.pop("scheduler_kwargs", {})}
        # Dask's nannies set MALLOC_TRIM_THRESHOLD_=65536 in workers; with the many NumPy
        # temporaries of an objective that made evaluations ~1.4x slower than in this
        # process (bench/scale.py). Nannies read this once, at creation, restarts included.
        import dask

        environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()
                   if k != "MALLOC_TRIM_THRESHOLD_"}
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
            cluster = distributed.LocalCluster(
                n_workers=spec.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, scheduler_kwargs=scheduler_kwargs, silence_logs=silence_logs,
                **cluster_kwargs,
            )
        try:
            client = distributed.Client(cluster, timeout=timeout, set_as_default=False)
        except BaseException:
            cluster.close()
            raise
        return DaskExecutor(client, close_client=True, owned=[cluster], **opts)
    try:
        client = distributed.Client(spec.address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise DaskConnectionError(
            f"cannot reach the Dask scheduler at {spec.address} within {timeout:g} s ({exc}); "
            "is `dask scheduler` running there and the port open?", address=spec.address
        ) from None
    return DaskExecutor(client, close_client=True, **opts)
