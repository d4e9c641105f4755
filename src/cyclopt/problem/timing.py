"""Where a run's time goes: per-term objective times that survive a process pool, and stages.

Three pieces, for ``run_study`` and the benchmark:

- :class:`DesignProblem` accumulates, per object, the seconds of each of its
  evaluations in ``constraints``, ``coverage``, ``workspace`` and ``total``
  (:attr:`DesignProblem.times`, :meth:`DesignProblem.reset_times`). A process
  pool evaluates *copies* of the problem, whose accumulators the parent never sees;
- :class:`TimedExecutor` wraps any executor with the ``.map`` protocol (or none:
  serial) and brings those times back: each task reports the time its copy of
  the problem spent, and the wall time of every ``map`` is measured in the
  parent, so that the executor's own overhead shows;
- :class:`StageTimer` collects wall times of named stages (and per-case
  sub-stages) into a JSON-ready dict; :func:`optimisation_breakdown` splits an
  optimisation's wall time into the objective's terms, the executor's overhead
  and the optimiser's own; :func:`format_breakdown` prints a stage dict.

The values an executor returns do not change: only the times travel with them.

Examples
--------
>>> from cyclopt.problem.timing import StageTimer, TimedExecutor, optimisation_breakdown
>>> from cyclopt.optim.testfunctions import rastrigin
>>> from cyclopt.optim import minimize
>>> ex = TimedExecutor()                       # serial; TimedExecutor(ProcessPool(2)) for two workers
>>> timer = StageTimer()
>>> with timer.stage("case/optimisation") as st:
...     res = minimize(rastrigin, [(-5.12, 5.12)] * 2, rng=0, max_evals=200, executor=ex)
>>> b = optimisation_breakdown(ex.take(), st.elapsed)
>>> b["evaluations"]
200
>>> timer.record("case/optimisation", b)
>>> sorted(timer.as_dict()["case/optimisation"])[:3]
['constraints_s', 'coverage_s', 'evaluate_wall_s']
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from typing import Any

__all__ = ["TERMS", "StageTimer", "TimedExecutor", "format_breakdown", "optimisation_breakdown"]

#: The objective's terms, as :attr:`DesignProblem.times` names them.
TERMS = ("constraints", "coverage", "workspace")
_KEYS = ("evaluations", "constraints", "coverage", "workspace", "total", "memo_hits")


def _problem_of(fn) -> Any:
    """The object whose ``times`` a task accumulates: ``fn.fun`` (the optimiser's chunk task), else ``fn``."""
    for cand in (getattr(fn, "fun", None), fn):
        if cand is not None and hasattr(cand, "reset_times") and hasattr(cand, "times"):
            return cand
    return None


class _TimedTask:
    """Picklable wrapper of a task: returns ``(result, seconds, times of the problem's copy)``."""

    def __init__(self, fn: Callable):
        self.fn = fn

    def __call__(self, item):
        prob = _problem_of(self.fn)
        before = prob.times if prob is not None else None
        t = time.perf_counter()
        result = self.fn(item)
        dt = time.perf_counter() - t
        if prob is None:  # a plain function: count the rows, no per-term times
            n = len(item) if hasattr(item, "__len__") else 1
            return result, dt, {k: (n if k == "evaluations" else 0.0) for k in _KEYS}
        after = prob.times
        return result, dt, {k: after.get(k, 0) - before.get(k, 0) for k in _KEYS}


class TimedExecutor:
    """An executor (``.map(fn, iterable)``) that also measures what its tasks cost.

    Parameters
    ----------
    executor : object with ``.map``, optional
        E.g. :class:`cyclopt.optim.evaluate.ProcessPool`, a Dask adapter; None runs
        the tasks here, serially (one worker).

    Attributes
    ----------
    n_workers : int
        The wrapped executor's (1 when serial), so chunking is unchanged.

    Notes
    -----
    :meth:`take` returns and resets the totals since the last call: ``maps``,
    ``evaluate_wall`` (s, wall time of the ``map`` calls, in this process),
    ``task_time`` (s, summed over tasks, measured in the workers) and, from the
    problem copies, ``evaluations`` and the seconds per term and ``total``.
    """

    def __init__(self, executor=None):
        from ..optim.evaluate import n_workers_of

        self.executor = executor
        self.n_workers = 1 if executor is None else n_workers_of(executor)
        self._stats = self._zero()

    @staticmethod
    def _zero() -> dict[str, float]:
        return {"maps": 0, "evaluate_wall": 0.0, "task_time": 0.0, **{k: 0 if k == "evaluations" else 0.0 for k in _KEYS}}

    def map(self, fn: Callable, iterable: Iterable) -> list:
        """``executor.map(fn, iterable)`` (in order), with the times recorded."""
        task = _TimedTask(fn)
        t = time.perf_counter()
        if self.executor is None:
            parts = [task(item) for item in iterable]
        else:
            parts = list(self.executor.map(task, iterable))
        s = self._stats
        s["evaluate_wall"] += time.perf_counter() - t
        s["maps"] += 1
        out = []
        for result, dt, times in parts:
            out.append(result)
            s["task_time"] += dt
            if times is not None:
                for k in _KEYS:
                    s[k] += times[k]
        return out

    def take(self) -> dict[str, float]:
        """The totals since the last :meth:`take` (see the class notes); resets them."""
        s, self._stats = self._stats, self._zero()
        s["n_workers"] = self.n_workers
        return s

    def shutdown(self, wait: bool = True) -> None:
        """Shut the wrapped executor down (``shutdown`` or ``close``, whichever it has)."""
        ex = self.executor
        if ex is not None and hasattr(ex, "shutdown"):
            ex.shutdown(wait=wait)
        elif ex is not None and hasattr(ex, "close"):
            ex.close()

    def __enter__(self) -> TimedExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()


def optimisation_breakdown(stats: dict[str, float], wall_s: float) -> dict[str, float | None]:
    """Split an optimisation's wall time ``wall_s`` by :meth:`TimedExecutor.take`'s ``stats``.

    Returns
    -------
    dict
        ``wall_s``; ``evaluations`` (evaluated; ``memo_hits`` more calls were
        answered from the problem's memory); ``constraints_s``, ``coverage_s``,
        ``workspace_s`` and ``objective_other_s`` (the rest of the objective's
        time: design building, bookkeeping), summed over workers (CPU-like
        seconds); ``evaluate_wall_s`` (wall time waiting for evaluations);
        ``executor_overhead_s`` = ``evaluate_wall_s − task_time / n_workers``
        (sending, pickling, waiting for the slowest worker; ≈ 0 when serial);
        ``optimiser_s`` = ``wall_s − evaluate_wall_s`` (the optimiser itself,
        checkpoints, progress); ``per_evaluation_ms`` = wall ms per evaluation.
    """
    n = int(stats.get("evaluations", 0))
    terms = {f"{k}_s": float(stats.get(k, 0.0)) for k in TERMS}
    total = float(stats.get("total", 0.0))
    ew = float(stats.get("evaluate_wall", 0.0))
    workers = max(1, int(stats.get("n_workers", 1)))
    out: dict[str, float | None] = {
        "wall_s": float(wall_s),
        "evaluations": n,
        "memo_hits": int(stats.get("memo_hits", 0)),
        **terms,
        "objective_other_s": max(0.0, total - sum(terms.values())),
        "evaluate_wall_s": ew,
        "executor_overhead_s": max(0.0, ew - float(stats.get("task_time", 0.0)) / workers),
        "optimiser_s": max(0.0, float(wall_s) - ew),
        "per_evaluation_ms": 1e3 * float(wall_s) / n if n else None,
    }
    return out


class _Elapsed:
    elapsed: float = 0.0


class StageTimer:
    """Wall times of named stages, accumulated; a dict for ``results.json``.

    Names may contain ``/`` (e.g. ``"left/single curvature, 70 mm/standard fit"``);
    :meth:`as_dict` keeps them flat, in first-use order.
    """

    def __init__(self):
        self._stages: dict[str, dict[str, Any]] = {}
        self._timed: set[str] = set()  # stages whose wall_s comes from stage()
        # (start, end) of every stage() block on the system-wide monotonic clock, so that the
        # spans of several processes can be laid side by side (busy_s)
        self._spans: dict[str, list[tuple[float, float]]] = {}

    @contextmanager
    def stage(self, name: str):
        """Time the enclosed block into ``name`` (adds up when repeated); yields an
        object whose ``elapsed`` (s) is set on exit."""
        box = _Elapsed()
        t = time.perf_counter()
        m = time.monotonic()
        try:
            yield box
        finally:
            box.elapsed = time.perf_counter() - t
            self._spans.setdefault(name, []).append((m, time.monotonic()))
            self._timed.add(name)
            entry = self._stages.setdefault(name, {"wall_s": 0.0})
            entry["wall_s"] = entry.get("wall_s", 0.0) + box.elapsed

    def record(self, name: str, values: dict[str, Any]) -> None:
        """Store ``values`` (e.g. :func:`optimisation_breakdown`) under ``name``; numbers add
        up over repeated records (``per_evaluation_ms`` is recomputed). A stage timed with
        :meth:`stage` keeps that ``wall_s``."""
        self._add(name, values, keep_wall=name in self._timed)

    def merge(self, stages: dict[str, dict[str, Any]], spans: dict[str, list[tuple[float, float]]] | None = None
              ) -> None:
        """Add another timer's :meth:`as_dict` (e.g. a worker process's), stage by stage,
        in the order given: numbers add up, ``wall_s`` included; ``spans`` (its :meth:`spans`)
        join this timer's."""
        for name, values in stages.items():
            self._add(name, values, keep_wall=False)
            self._timed.add(name)
        for name, got in (spans or {}).items():
            self._spans.setdefault(name, []).extend(got)

    def spans(self) -> dict[str, list[tuple[float, float]]]:
        """``{stage: [(start, end), ...]}``: every :meth:`stage` block, ``time.monotonic()`` s."""
        return {k: list(v) for k, v in self._spans.items()}

    def busy_s(self, suffix: str) -> float:
        """Wall seconds during which at least one stage named ``…suffix`` ran, in this
        process or in a merged one (the union of their spans).

        Examples
        --------
        >>> t = StageTimer()
        >>> t.merge({}, {"a/optimisation": [(0.0, 2.0)], "b/optimisation": [(1.0, 3.0), (5.0, 6.0)]})
        >>> t.busy_s("/optimisation")
        4.0
        """
        spans = sorted(s for name, got in self._spans.items() if name.endswith(suffix) for s in got)
        total, end = 0.0, -math.inf
        for a, b in spans:
            if a > end:
                total += b - a
                end = b
            elif b > end:
                total += b - end
                end = b
        return total

    def _add(self, name: str, values: dict[str, Any], *, keep_wall: bool) -> None:
        entry = self._stages.setdefault(name, {})
        for k, v in values.items():
            if k == "wall_s" and keep_wall:
                continue
            if isinstance(v, (int, float)) and isinstance(entry.get(k), (int, float)) and k != "per_evaluation_ms":
                entry[k] = entry[k] + v
            else:
                entry[k] = v
        if entry.get("evaluations"):
            entry["per_evaluation_ms"] = 1e3 * entry.get("wall_s", 0.0) / entry["evaluations"]

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{stage: {"wall_s": ..., ...}}`` (JSON-ready)."""
        return {k: dict(v) for k, v in self._stages.items()}


def format_breakdown(stages: dict[str, dict[str, Any]]) -> str:
    """Terminal text of a :meth:`StageTimer.as_dict` dict: one line per stage, the
    optimisation's split below it."""
    lines = ["Time per stage (wall s; objective terms summed over workers)"]
    for name, v in stages.items():
        line = f"  {name:<52}{v.get('wall_s', 0.0):>9.1f} s"
        if "evaluations" in v:
            per = v.get("per_evaluation_ms")
            line += f"   {v['evaluations']} evaluations" + (f", {per:.2f} ms each" if per else "")
            if v.get("memo_hits"):
                line += f" (+{v['memo_hits']} revisits answered from memory)"
        lines.append(line)
        parts = [f"{k[:-2]} {v[k]:.1f}" for k in ("constraints_s", "coverage_s", "workspace_s", "objective_other_s",
                                                   "executor_overhead_s", "optimiser_s") if k in v]
        if parts:
            lines.append("      " + ", ".join(parts) + " s")
    return "\n".join(lines)
