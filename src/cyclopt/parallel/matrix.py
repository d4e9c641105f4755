"""The case matrix: many independent optimisations, spread over workers, each checkpointed.

A study is a matrix of instruments × cases × recordings (or leave-one-out folds) ×
seeds. Each cell is one :class:`Job` — a picklable *problem factory* and the
optimiser's options — and :func:`run_matrix` runs them all and returns one
:class:`JobResult` per job, in job order.

Granularity. With a Dask cluster (``"local:N"``, ``"tcp://…"``, a ``Client`` or a
:class:`~cyclopt.parallel.DaskExecutor`) every *whole optimisation* is one task that
runs serially inside a worker: no per-batch round trip, no scheduler traffic but one
task per job, and a worker loss costs only that job's progress since its last
checkpoint. This is the right choice when there are at least as many jobs as worker
threads. With fewer jobs than workers, run the matrix serially and parallelise *inside*
each optimisation instead: ``run_matrix(jobs, "serial", ..., inner="local:N")`` passes
one shared executor to every optimisation (see ``docs/scale.md``).

Checkpoints. Job ``name`` gives the files in ``checkpoint_dir``:

* ``NAME.ckpt.npz`` — the optimiser's own checkpoint (written every k iterations);
* ``NAME.result.pkl`` — the finished :class:`JobResult` (so ``resume`` skips it);
* ``NAME.run`` — the id of the run that owns the checkpoint.

``resume=False`` starts every job afresh (earlier files of these jobs are ignored and
overwritten), but a job rescheduled *within* the same run after its worker died
resumes its own checkpoint — the ``.run`` id tells the two apart without the client
having to see the files. ``resume=True`` continues every job from its files. On a real
cluster ``checkpoint_dir`` must be a path every worker can write and read (a shared
file system).

Examples
--------
>>> from cyclopt.parallel.matrix import Job, run_matrix
>>> from cyclopt.parallel._testing import rastrigin_problem
>>> jobs = [Job(f"r{s}", rastrigin_problem, {"max_evals": 200}, seed=s) for s in (0, 1)]
>>> res = run_matrix(jobs, "serial", "/tmp/cyclopt-doctest-matrix")     # doctest: +SKIP
>>> [r.name for r in res]                                                 # doctest: +SKIP
['r0', 'r1']
"""

from __future__ import annotations

import dataclasses
import logging
import os
import pickle
import re
import socket
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._atomic import atomic_write_bytes
from .spec import ExecutorSpec, parse_executor_spec

__all__ = ["Job", "JobResult", "Problem", "run_matrix", "checkpoint_paths"]

log = logging.getLogger(__name__)

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.=+\-]*$")


class Problem(NamedTuple):
    """What a problem factory returns.

    Attributes
    ----------
    fun : callable
        ``fun(x : (D,)) -> float`` to minimise (or ``(b, D) -> (b,)`` with ``vectorized``).
    bounds : (D, 2) array_like
        Box ``[lower, upper]`` per dimension.
    periodic : (D,) bool array_like or None
        Dimensions that wrap around (angles).
    vectorized : bool
        ``fun`` takes the whole batch.
    """

    fun: Callable
    bounds: Any
    periodic: Any = None
    vectorized: bool = False


@dataclasses.dataclass(frozen=True)
class Job:
    """One independent optimisation of the matrix.

    Parameters
    ----------
    name : str
        Unique, file-name safe (letters, digits, ``_ . = + -``); names its checkpoint files.
    factory : callable
        ``factory() -> Problem`` (or a ``(fun, bounds[, periodic])`` tuple). Picklable —
        a module-level function or a ``functools.partial`` of one — and cheap to send:
        it *builds* the objective (loading the task-space) on the worker.
    options : mapping
        Keyword arguments of ``cyclopt.optim.minimize`` (``max_evals``, ``swarm_size``,
        ``pfo``, ``checkpoint_every``, …). Not ``rng``/``executor``/``checkpoint``.
    seed : int
        The optimiser's ``rng``.
    tags : mapping of str to str
        Free labels carried into the result (``instrument``, ``case``, ``recording``,
        ``fold``…) so a report can group results.
    """

    name: str
    factory: Callable[[], Any]
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    seed: int = 0
    tags: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(
                f"job name {self.name!r} must start with a letter or digit and hold only letters, digits and '_.=+-'"
            )
        if not callable(self.factory):
            raise TypeError(f"job {self.name!r}: factory must be callable, got {type(self.factory).__name__}")
        reserved = {"rng", "executor", "checkpoint", "resume", "problem_id", "periodic", "vectorized"} & set(self.options)
        if reserved:
            raise ValueError(f"job {self.name!r}: options {sorted(reserved)} are set by run_matrix, not by the job")


@dataclasses.dataclass
class JobResult:
    """The outcome of one :class:`Job`.

    Attributes
    ----------
    name, seed, tags
        Copied from the job.
    x : (D,) ndarray
        Best point found.
    fun : float
        Its value.
    nfev, nit : int
        Evaluations and iterations (the whole run, resumed parts included).
    stop : str
        The optimiser's stop reason.
    wall_s : float
        Seconds of the last (possibly resumed) attempt.
    resumed : bool
        Whether this attempt continued from a checkpoint.
    worker : str
        ``host:pid`` that ran it.
    result : scipy.optimize.OptimizeResult
        The optimiser's full result (history included).
    """

    name: str
    seed: int
    tags: dict[str, str]
    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    stop: str | None
    wall_s: float
    resumed: bool
    worker: str
    result: Any = None


def checkpoint_paths(checkpoint_dir: str | os.PathLike, name: str) -> dict[str, Path]:
    """The files of job ``name``: ``checkpoint``, ``result``, ``run``."""
    d = Path(checkpoint_dir)
    return {"checkpoint": d / f"{name}.ckpt.npz", "result": d / f"{name}.result.pkl", "run": d / f"{name}.run"}


def _as_problem(obj: Any, name: str) -> Problem:
    if isinstance(obj, Problem):
        return obj
    if isinstance(obj, tuple) and 2 <= len(obj) <= 4:
        return Problem(*obj)
    raise TypeError(f"job {name!r}: the factory must return a Problem or (fun, bounds[, periodic]); got {type(obj).__name__}")


def _minimize(problem: Problem, job: Job, checkpoint: Path, resume: bool, executor: Any):
    """Call the optimiser. The one place that knows ``cyclopt.optim.minimize``'s signature."""
    from cyclopt.optim import minimize

    return minimize(
        problem.fun, problem.bounds, periodic=problem.periodic, vectorized=problem.vectorized,
        rng=job.seed, executor=executor, checkpoint=checkpoint, resume=resume, problem_id=job.name,
        progress=False, **dict(job.options),
    )


def previous_path(path: Path) -> Path:
    """The optimiser's kept previous checkpoint (:func:`cyclopt.optim.checkpoint.previous_path`)."""
    from cyclopt.optim.checkpoint import previous_path as prev

    return prev(path)


def run_job(job: Job, checkpoint_dir: str, run_id: str, resume: bool, executor: Any = None) -> JobResult:
    """Run one job to the end (in this process); the task a worker runs.

    Resumes from the job's checkpoint if ``resume`` is true, or if the checkpoint belongs
    to this same ``run_id`` (a rerun after a worker died); otherwise starts afresh.
    """
    paths = checkpoint_paths(checkpoint_dir, job.name)
    Path(checkpoint_dir).mkdir(parents=True, exist_ok=True)
    owner = paths["run"].read_text().strip() if paths["run"].exists() else None
    if (resume or owner == run_id) and paths["result"].exists():
        try:
            with open(paths["result"], "rb") as fh:
                done = pickle.load(fh)
        except (pickle.UnpicklingError, EOFError, ValueError, AttributeError, ImportError, IndexError) as exc:
            from cyclopt.optim.checkpoint import CheckpointError

            raise CheckpointError(
                f"{paths['result']}: damaged result of job {job.name!r} ({type(exc).__name__}: {exc}); start afresh "
                f"with --force, or delete this file to rerun the job from its checkpoint", paths["result"]) from exc
        if isinstance(done, JobResult) and done.name == job.name:
            return done
    if not resume and owner != run_id:
        for p in (paths["checkpoint"], previous_path(paths["checkpoint"]), paths["result"]):
            p.unlink(missing_ok=True)
        atomic_write_bytes(paths["run"], run_id.encode(), unique=True)  # a job may run twice at once (Dask)
    cont = paths["checkpoint"].exists()
    problem = _as_problem(job.factory(), job.name)
    t0 = time.perf_counter()
    res = _minimize(problem, job, paths["checkpoint"], cont, executor)
    out = JobResult(
        name=job.name, seed=job.seed, tags=dict(job.tags), x=np.asarray(res.x, float), fun=float(res.fun),
        nfev=int(res.nfev), nit=int(res.nit), stop=res.get("stop"), wall_s=time.perf_counter() - t0,
        resumed=cont, worker=f"{socket.gethostname()}:{os.getpid()}", result=res,
    )
    atomic_write_bytes(paths["result"], pickle.dumps(out), unique=True)
    return out


def _check_jobs(jobs: Sequence[Job]) -> list[Job]:
    jobs = list(jobs)
    for j in jobs:
        if not isinstance(j, Job):
            raise TypeError(f"run_matrix takes Job objects, got {type(j).__name__}")
    seen: set[str] = set()
    for j in jobs:
        if j.name.lower() in seen:  # case-insensitive: they share files on some file systems
            raise ValueError(f"job names must be unique; {j.name!r} appears twice")
        seen.add(j.name.lower())
    return jobs


def run_matrix(jobs: Sequence[Job], executor: str | ExecutorSpec | Any = None,
               checkpoint_dir: str | os.PathLike = "checkpoints", resume: bool = False, *,
               inner: str | Any = None, on_result: Callable[[JobResult], None] | None = None,
               resubmits: int = 2) -> list[JobResult]:
    """Run independent optimisations; results in job order.

    Parameters
    ----------
    jobs : sequence of Job
    executor : None, str, ExecutorSpec, distributed.Client or DaskExecutor
        Where the *jobs* run — an explicit choice, never a fallback:
        ``None``/``"serial"`` one after another here; ``"processes:N"`` N local
        processes; ``"local:N"`` a LocalCluster that is started and closed here;
        ``"tcp://HOST:PORT"`` a running scheduler; a Client/DaskExecutor is used and
        left open. On Dask each job is one task running serially in a worker.
    checkpoint_dir : path
        Where every job keeps its checkpoint and result (shared by all workers).
    resume : bool
        Continue from the files in ``checkpoint_dir`` (finished jobs are not rerun).
    inner : None, str or executor, optional
        Parallelism *inside* each optimisation (``"processes:N"``, ``"local:N"``,
        ``"tcp://…"`` or an executor object), only with a serial matrix.
    on_result : callable, optional
        Called with each JobResult as it arrives (in completion order), e.g. for progress.
    resubmits : int
        Dask/process pool: times a job is resubmitted after its worker died beyond what the
        scheduler reschedules itself; it resumes from its own checkpoint.

    Returns
    -------
    list of JobResult

    Raises
    ------
    SchedulerLostError
        The Dask scheduler went away; rerun with ``resume=True`` to continue.
    """
    jobs = _check_jobs(jobs)
    ckdir = Path(checkpoint_dir)
    ckdir.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex
    spec = None
    if executor is None or isinstance(executor, str):
        spec = parse_executor_spec(executor)
    elif isinstance(executor, ExecutorSpec):
        spec = executor
    if inner is not None and not (spec is not None and spec.kind == "serial"):
        raise ValueError("inner= (parallelism inside each optimisation) needs a serial matrix: executor='serial'")
    if not jobs:
        return []
    if spec is not None and spec.kind == "serial":
        return _run_serial(jobs, ckdir, run_id, resume, inner, on_result)
    if spec is not None and spec.kind == "processes":
        return _run_processes(jobs, ckdir, run_id, resume, spec.workers, on_result, resubmits)
    from .dask_executor import DaskExecutor, connect

    if spec is not None:  # a Dask spec: we start (local) or connect (tcp), and close it after
        with connect(spec) as ex:
            return _run_dask(ex, jobs, ckdir, run_id, resume, on_result, resubmits)
    if isinstance(executor, DaskExecutor):
        return _run_dask(executor, jobs, ckdir, run_id, resume, on_result, resubmits)
    distributed: Any
    try:
        import distributed
    except ImportError:  # pragma: no cover
        distributed = None
    if distributed is not None and isinstance(executor, distributed.Client):
        return _run_dask(DaskExecutor(executor), jobs, ckdir, run_id, resume, on_result, resubmits)
    raise TypeError(
        f"executor must be None, 'serial', 'processes:N', 'local:N', 'tcp://HOST:PORT', a distributed.Client "
        f"or a DaskExecutor; got {type(executor).__name__}"
    )


def make_executor(spec: str | ExecutorSpec | None):
    """The evaluation executor ``spec`` names, for ``executor=`` of an optimisation: the one factory.

    ``None`` or ``"serial"``: None (evaluated here); ``"processes:N"``: a local
    :class:`cyclopt.optim.evaluate.ProcessPool` of N workers (closed with ``shutdown()``);
    ``"local:N"`` or ``"tcp://HOST:PORT"``: a :class:`DaskExecutor` (closed with ``close()``). The
    caller closes it (:meth:`cyclopt.problem.timing.TimedExecutor.shutdown` does either).

    >>> make_executor("serial") is None
    True
    """
    s = spec if isinstance(spec, ExecutorSpec) else parse_executor_spec(spec)
    if s.kind == "serial":
        return None
    if s.kind == "processes":
        from cyclopt.optim.evaluate import ProcessPool

        return ProcessPool(s.workers or 1)  # the spec parser always sets a count for "processes"
    from .dask_executor import connect

    return connect(s)


def _inner_executor(inner: Any):
    """An executor for evaluations inside each optimisation, and how to close it (None: we must not)."""
    if inner is None:
        return None, None
    if not isinstance(inner, (str, ExecutorSpec)):
        return inner, None
    ex = make_executor(inner)
    if ex is None:
        return None, None
    return ex, (ex.shutdown if hasattr(ex, "shutdown") else ex.close)


def _run_serial(jobs, ckdir, run_id, resume, inner, on_result):
    ex, close = _inner_executor(inner)
    try:
        out = []
        for job in jobs:
            r = run_job(job, str(ckdir), run_id, resume, ex)
            if on_result:
                on_result(r)
            out.append(r)
        return out
    finally:
        if close:
            close()


def _run_processes(jobs, ckdir, run_id, resume, n, on_result, resubmits) -> list[JobResult]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    from cyclopt.optim.evaluate import _parent_watch, terminate_executor

    results: dict[int, JobResult] = {}
    todo = list(range(len(jobs)))
    for _attempt in range(resubmits + 1):
        broken = False
        # Workers exit by themselves if this process dies (no orphans writing checkpoints).
        with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"), initializer=_parent_watch,
                                 initargs=(os.getpid(),)) as pool:
            try:
                futs = {pool.submit(run_job, jobs[i], str(ckdir), run_id, resume): i for i in todo}
                for f in as_completed(futs):
                    try:
                        r = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    results[futs[f]] = r
                    if on_result:
                        on_result(r)
            except BaseException as exc:
                if not isinstance(exc, Exception):  # Ctrl-C / SIGTERM: stop the jobs now, not after they finish
                    terminate_executor(pool)
                raise
        todo = [i for i in todo if i not in results]
        if not broken or not todo:
            break
        # A worker process died: the pool is unusable. Start a new one; the jobs resume
        # from their checkpoints (same run id).
        log.warning("a worker process died; restarting %d job(s) from their checkpoints", len(todo))
    if todo:
        raise RuntimeError(f"{len(todo)} job(s) failed {resubmits + 1} times because their worker process died: "
                           + ", ".join(jobs[i].name for i in todo))
    return [results[i] for i in range(len(jobs))]


def _run_dask(ex, jobs, ckdir, run_id, resume, on_result, resubmits) -> list[JobResult]:
    from distributed import KilledWorker, as_completed

    client = ex.client
    results: dict[int, JobResult] = {}
    todo = list(range(len(jobs)))
    for attempt in range(resubmits + 1):
        with ex._guard("submitting the jobs"):
            futs = {
                client.submit(run_job, jobs[i], str(ckdir), run_id, resume,
                              key=f"cyclopt-job-{jobs[i].name}-{run_id[:8]}-{attempt}", pure=False): i
                for i in todo
            }
        killed = []
        try:
            with ex._guard("waiting for the jobs"), client.as_current():
                for f in as_completed(list(futs)):
                    i = futs[f]
                    if f.status == "finished":
                        results[i] = r = f.result()
                        if on_result:
                            on_result(r)
                    elif f.status == "error" and not isinstance(f.exception(), KilledWorker):
                        f.result()  # the job's own error, with its traceback
                    elif not ex._connected():
                        raise ex._lost(f"waiting for the jobs ({len(results)} of {len(jobs)} finished)")
                    else:
                        killed.append(i)
            if not ex._connected() and len(results) < len(jobs):
                raise ex._lost(f"waiting for the jobs ({len(results)} of {len(jobs)} finished)")
        finally:
            for f in futs:
                f.release()
        todo = [i for i in todo if i not in results]
        if not todo:
            break
        log.warning("resubmitting %d job(s) whose workers died; they resume from their checkpoints", len(todo))
    if todo:
        raise RuntimeError(f"{len(todo)} job(s) kept killing their workers (KilledWorker): "
                           + ", ".join(jobs[i].name for i in todo))
    return [results[i] for i in range(len(jobs))]
