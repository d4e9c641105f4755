""""Optimise from here": the study's optimiser on the study's reduced problem, in a background thread.

:class:`OptimiseJob` runs :func:`cyclopt.study.build.optimise` (the one optimiser call of every
study, so the method, its options and the seed rule are the configuration's) from the design
on screen, with a callback after each iteration that records the progress and the best
design so far (evaluated on the full task by the hand's :class:`~cyclopt.view.live.HandModel`,
so the number shown is the full task's, not the reduced one's) and stops the run when
:meth:`OptimiseJob.cancel` was called. The optimiser stops between iterations: a cancel takes
effect after the iteration in flight (a swarm of a few dozen evaluations on the reduced task).
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..design import Design

__all__ = ["OptimiseJob"]


class OptimiseJob:
    """One optimisation of one hand from a start vector.

    Parameters
    ----------
    problem : DesignProblem
        The study's reduced problem of the hand (:func:`cyclopt.study.build.build_problem`).
    x0 : (D,) array
        The design on screen as a vector of ``problem.space``.
    cfg : StudyBase
        The configuration whose optimiser runs.
    max_evals : int
    seed : int
    label : str
    evaluate_full : callable Design → dict
        The full task's live numbers of a design (``coverage_pct``, ``area_cm2`` are kept).
    hand : str, optional
        The instrument it optimises (the view commits the best design to it).
    """

    def __init__(self, problem, x0: np.ndarray, *, cfg, max_evals: int, seed: int, label: str,
                 evaluate_full: Callable[[Design], dict[str, Any]], hand: str | None = None):
        self.hand = hand
        self.problem = problem
        self.x0 = np.asarray(x0, float)
        self.cfg = cfg
        self.max_evals = int(max_evals)
        self.seed = int(seed)
        self.label = label
        self._evaluate_full = evaluate_full
        self._cancel = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.state = "ready"
        self.message = ""
        self.nfev = 0
        self.best_value = float(problem(self.x0))
        self.start_value = self.best_value
        self.best_design: Design = problem.space.to_design(self.x0)
        self.best_numbers = self._numbers(self.best_design)
        self.log: list[str] = []
        self.history: list[tuple[int, float]] = [(0, self.best_value)]
        self.started = self.finished = 0.0

    def _numbers(self, design: Design) -> dict[str, Any]:
        ev = self._evaluate_full(design)
        return {"coverage_pct": ev["coverage_pct"], "area_cm2": ev["area_cm2"]}

    def start(self) -> "OptimiseJob":
        self.state = "running"
        self.started = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=f"cyclopt-view-optimise-{self.label}", daemon=True)
        self._thread.start()
        return self

    def cancel(self) -> None:
        """Stop after the iteration in flight (the best design so far is kept)."""
        self._cancel.set()

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the run to end; True when it has."""
        if self._thread is not None:
            self._thread.join(timeout)
            return not self._thread.is_alive()
        return True

    @property
    def running(self) -> bool:
        return self.state == "running"

    def _callback(self, res) -> bool:
        with self._lock:
            self.nfev = int(res.nfev)
            f = float(res.fun)
            if f < self.best_value:
                self.best_value = f
                self.best_design = self.problem.space.to_design(np.asarray(res.x, float))
                self.best_numbers = self._numbers(self.best_design)
                self.history.append((self.nfev, f))
        return self._cancel.is_set()

    def _run(self) -> None:
        from ..study.build import optimise

        try:
            with tempfile.TemporaryDirectory(prefix="cyclopt-view-") as tmp:
                res = optimise(self.problem, self.x0[None, :], cfg=self.cfg, max_evals=self.max_evals, rng_seed=self.seed,
                               checkpoint=Path(tmp) / "view.ckpt", resume=False, executor=None, label=self.label,
                               echo=self.log.append, callback=self._callback)
            self._callback(res)
            with self._lock:
                self.state = "cancelled" if self._cancel.is_set() else "done"
                self.message = str(res.message)
        except Exception as exc:  # shown on the page: the server must outlive a failed run
            with self._lock:
                self.state = "failed"
                self.message = f"{type(exc).__name__}: {exc}"
        finally:
            self.finished = time.monotonic()

    def status(self) -> dict[str, Any]:
        """JSON-ready progress: ``state`` (running, done, cancelled, failed), ``nfev`` of ``max_evals``,
        the best value (the objective on the reduced task) and the best design with its full-task numbers."""
        with self._lock:
            end = self.finished or time.monotonic()
            return {"state": self.state, "label": self.label, "nfev": self.nfev, "max_evals": self.max_evals,
                    "progress": min(1.0, self.nfev / max(self.max_evals, 1)), "start_value": self.start_value,
                    "best_value": self.best_value, "best": self.best_numbers, "best_design": self.best_design.to_dict(),
                    "improved": self.best_value < self.start_value, "message": self.message,
                    "elapsed_s": end - self.started if self.started else 0.0, "log": self.log[-5:]}
