"""The case study's jobs — the baseline and every instrument × case — run one after the other or side by side.

A run has several independent jobs. With ``optimiser.workers = N > 1`` the workers
can share out either

- **whole jobs** (``optimiser.parallel = "cases"``, the default): N worker processes
  each take the next job and evaluate its designs serially. No swarm is cut into
  chunks, so no per-batch round trip to a pool and no worker waiting for the slowest
  chunk; the standard fits, verifications, miss causes and part exports run side by
  side too. Used when the run has at least two jobs and no Dask executor.
- **each swarm's evaluations** (``"evaluations"``, or a single job, or ``--dask``): the
  jobs run here, one after the other, and every optimisation spreads its swarms over
  the executor.

Each worker runs numba on one thread (the workers share the cores). Before the jobs,
the workers compile the kernels between them (:mod:`cyclopt.study.warm`: in a fresh
clone each function is compiled once, not once per worker; stage ``kernels compiled or
loaded, side by side``).

The results are the same either way: each job has its own seed
(:func:`cyclopt.study.build.rng_seed_for` of its label, not of its position), its own
checkpoints, and an evaluation does not depend on where it runs (a test compares the
two modes on the quick preset). The jobs' messages reach ``echo`` as they happen,
through a queue; their stage times are merged into the run's
:class:`~cyclopt.problem.timing.StageTimer` in job order.

Ctrl-C (or SIGTERM) while jobs run side by side terminates the workers with SIGTERM,
which each running optimisation answers by writing its checkpoint
(:mod:`cyclopt.optim.interrupt`); ``--resume`` then continues every job.

The jobs are the plan's (:class:`cyclopt.study.plan.RunPlan`): its baseline, its cases, its joint
bimanual cases; nothing here reads the study configuration.

Examples
--------
>>> from cyclopt.study.config import load_preset
>>> from cyclopt.study.plan import plan_run
>>> side_by_side(plan_run(load_preset("quick")), None)
2
"""

from __future__ import annotations

import multiprocessing
import queue as _queue
import time
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path
from typing import Any, Callable

from ..data.taskspace import TaskSpace
from ..optim.evaluate import ProcessPool
from ..problem.timing import StageTimer, TimedExecutor
from .bimanual import compatibility_table, pair_designs, run_bimanual_case
from .casejobs import run_baseline, run_case
from .plan import BaselinePlan, BimanualPlan, CasePlan, RunPlan
from .warm import warm_in

__all__ = ["run_jobs", "side_by_side"]

Job = BaselinePlan | CasePlan


def side_by_side(plan: RunPlan, executor_spec: str | None) -> int:
    """How many worker processes run the plan's jobs side by side (0: one after the other, here)."""
    n_jobs = len(plan.jobs)
    if executor_spec or plan.parallel != "cases" or plan.workers < 2 or n_jobs < 2:
        return 0
    return min(plan.workers, n_jobs)


def _run_job(ts: TaskSpace, red: TaskSpace, job: Job, *, out: Path, resume: bool, executor, echo,
             timer) -> dict[str, Any]:
    if isinstance(job, BaselinePlan):
        return run_baseline(job, out=out, resume=resume, executor=executor, echo=echo, timer=timer)
    return run_case(job, ts, red, out=out, resume=resume, executor=executor, echo=echo, timer=timer)


# ---------------------------------------------------------------- in a worker
_ECHO: Any = None  # the worker's end of the message queue (set by the pool's initializer)


def _init_worker(q) -> None:
    """A case worker: its messages go to the queue ``q``, and numba runs on one thread
    (the workers share the cores; public calls with ``threads=None`` then take the
    serial loops, :func:`cyclopt.workspace._numba_loops.loop_for`)."""
    global _ECHO
    _ECHO = q
    import numba

    numba.set_num_threads(1)


def _worker_echo() -> Callable[[str], Any]:
    """This worker's ``echo``: into the parent's message queue (or nowhere, outside a run's pool)."""
    q = _ECHO
    return q.put if q is not None else (lambda s: None)


def _job_in_worker(ts: TaskSpace, red: TaskSpace, job: Job, out: Path,
                   resume: bool) -> tuple[dict[str, Any], dict[str, dict[str, Any]], float, dict[str, Any]]:
    """Run ``job`` here, evaluating serially: ``(result, stage times, wall s, stage spans)``."""
    echo = _worker_echo()
    timer = StageTimer()
    t = time.perf_counter()
    result = _run_job(ts, red, job, out=out, resume=resume, executor=TimedExecutor(None), echo=echo, timer=timer)
    return result, timer.as_dict(), time.perf_counter() - t, timer.spans()


# ---------------------------------------------------------------- the driver
def run_jobs(plan: RunPlan, ts: TaskSpace, red: TaskSpace, *, out: Path, resume: bool,
             executor, echo: Callable[[str], Any], timer, executor_spec: str | None = None
             ) -> tuple[list[dict[str, Any]], dict[str, float], dict[str, Any] | None]:
    """Run the plan's jobs: their results in job order, each job's wall time (s) by label, and the
    bimanual parts computed side by side (None when the jobs ran here).

    ``executor`` (the run's evaluation executor) is used only when the jobs run here,
    one after the other (:func:`side_by_side` is 0). Side by side, the bimanual joint
    optimisations and compatibility table run in the workers too (for
    ``run_bimanual(computed=...)``).
    """
    n = side_by_side(plan, executor_spec)
    results: list[dict[str, Any]] = []
    walls: dict[str, float] = {}
    if n == 0:
        for job in plan.jobs:
            t = time.perf_counter()
            results.append(_run_job(ts, red, job, out=out, resume=resume, executor=executor, echo=echo, timer=timer))
            walls[job.label] = time.perf_counter() - t
        return results, walls, None
    return _run_side_by_side(plan, ts, red, n, out=out, resume=resume, echo=echo, timer=timer)


def _drain(q, echo) -> None:
    while True:
        try:
            echo(q.get_nowait())
        except (_queue.Empty, OSError, ValueError):  # empty, or closed by a terminated worker
            return


def _joint_in_worker(plan: BimanualPlan, ts: TaskSpace, name: str, per_hand: dict[str, dict[str, Any]], out: Path,
                     resume: bool) -> tuple[dict[str, Any], dict[str, dict[str, Any]], float, dict[str, Any]]:
    """One joint bimanual case (:func:`cyclopt.study.bimanual.run_bimanual_case`), evaluated serially."""
    echo = _worker_echo()
    t = time.perf_counter()
    joint = plan.joint_case(name)
    assert joint is not None  # only the plan's joint cases are submitted
    sep, std = pair_designs(name, per_hand)
    result = run_bimanual_case(plan, joint, ts, separate=sep, standard=std, out=out, resume=resume, executor=None,
                               echo=echo)
    wall = time.perf_counter() - t
    return result, {f"bimanual/{name} (joint)": {"wall_s": wall}}, wall, {}


def _compatibility_in_worker(plan: BimanualPlan, ts: TaskSpace, cases: list[dict[str, Any]]
                             ) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]], float, dict[str, Any]]:
    """The bimanual compatibility table of the finished cases (:func:`cyclopt.study.bimanual.compatibility_table`)."""
    t = time.perf_counter()
    table = compatibility_table(plan, ts, cases)
    wall = time.perf_counter() - t
    return table, {"bimanual/compatibility": {"wall_s": wall}}, wall, {}


def _warm_workers(pool, timer) -> None:
    """Compile the kernels once between the workers (:mod:`cyclopt.study.warm`): each phase's
    groups at the same time, one per worker, then the next phase, which loads what the first
    compiled from numba's cache. A fresh clone compiles each function once instead of once per
    worker; with a warm cache this only loads them (what the jobs would do anyway)."""
    timer.record("kernels compiled or loaded, side by side", {"wall_s": warm_in(pool)})


def _run_side_by_side(plan: RunPlan, ts, red, n, *, out, resume, echo, timer):
    """The jobs in ``n`` workers; as soon as both hands of a joint bimanual case are done its joint
    optimisation becomes a job too, and the compatibility table one when every case is done.
    Returns ``(results, walls, bimanual parts for run_bimanual(computed=...))``."""
    jobs = plan.jobs
    echo(f"running the {len(jobs)} jobs side by side in {n} worker processes (optimiser.parallel = \"cases\")")
    q = multiprocessing.get_context("spawn").Queue()
    pool = ProcessPool(n, initializer=_init_worker, initargs=(q,))
    t0 = time.perf_counter()
    _warm_workers(pool, timer)
    tasks: dict[Any, tuple[str, str]] = {}
    finished: dict[tuple[str, str], tuple[Any, dict[str, dict[str, Any]], float, dict[str, Any]]] = {}
    # At most n tasks in flight, so that a task that becomes ready later (a joint bimanual case, the
    # compatibility table) goes before the case jobs still waiting: it is last to become ready, and the
    # run ends with it otherwise. The case jobs go in job order: the baseline, the longest, first.
    ready: list[tuple[tuple[str, str], Callable, tuple]] = [
        (("job", job.label), _job_in_worker, (ts, red, job, out, resume)) for job in jobs]
    joint_left = [j.case.name for j in plan.bimanual.joint]
    compat_wanted = plan.bimanual.enabled
    try:
        while ready or len(finished) < len(tasks):
            while ready and len(tasks) - len(finished) < n:
                key, fn, args = ready.pop(0)
                tasks[pool.submit(fn, *args)] = key
            running = [f for f, key in tasks.items() if key not in finished]
            done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, echo)
            for f in done:
                finished[tasks[f]] = f.result()  # a job's error is raised here (the others are then terminated)
            results = {label: finished[("job", label)][0] for kind, label in finished if kind == "job"}
            for name in list(joint_left):
                hands = {h: results.get(f"{h}/{name}") for h in ("left", "right")}
                if all(v is not None for v in hands.values()):
                    ready.insert(0, (("joint", name), _joint_in_worker, (plan.bimanual, ts, name, hands, out, resume)))
                    joint_left.remove(name)
            if compat_wanted and len(results) == len(jobs):
                cases = [results[j.label] for j in jobs if isinstance(j, CasePlan)]
                ready.insert(0, (("compatibility", ""), _compatibility_in_worker, (plan.bimanual, ts, cases)))
                compat_wanted = False
    except BaseException:
        pool.terminate()  # SIGTERM: running optimisations write their checkpoints
        _drain(q, echo)
        raise
    pool.shutdown()
    _drain(q, echo)
    out_results, walls, evaluations, optimised = [], {}, 0, 0
    for job in jobs:
        result, stages, wall, spans = finished[("job", job.label)]
        timer.merge(stages, spans)
        evaluations += sum(int(v.get("evaluations", 0)) for v in stages.values())
        optimised += sum(int(v.get("evaluations", 0)) for k, v in stages.items() if k.endswith("/optimisation"))
        out_results.append(result)
        walls[job.label] = wall
    parts: dict[str, Any] = {"joint": {}}
    for (kind, name), (value, stages, _, spans) in finished.items():
        if kind == "joint":
            parts["joint"][name] = value
        elif kind == "compatibility":
            parts["compatibility"] = value
        if kind != "job":
            timer.merge(stages, spans)
    # The run's throughput: every job's evaluations over the wall time of the whole phase
    # (which also holds the fits, verifications, miss causes, exports and the bimanual parts) ...
    timer.record(f"all jobs, {n} side by side", {"wall_s": time.perf_counter() - t0, "evaluations": evaluations})
    # ... and over the wall time during which some job was optimising (the union of the jobs'
    # optimisation spans, workers side by side): the wall time per evaluation with n workers.
    timer.record(f"optimisations, {n} side by side", {"wall_s": timer.busy_s("/optimisation"),
                                                      "evaluations": optimised})
    return out_results, walls, parts
