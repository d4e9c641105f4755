"""CMA-ES (the ``cma`` package) as an ask/tell optimiser for :func:`cyclopt.optim.minimize`.

The benchmark (``bench/optimisers.py``, README) found CMA-ES better than the
seed's hybrid on the ESD design objective, so studies can choose it
(``minimize(..., method="cma-es")``, ``[optimiser] method = "cma-es"``).
:class:`CMAES` has the same ask/tell interface as
:class:`~cyclopt.optim.hybrid.Hybrid`, so the one :func:`~cyclopt.optim.minimize`
loop runs both, with the same evaluation, checkpoints, callbacks and progress.

* The search runs in the unit cube (every parameter scaled by its range, so one
  step size suits angles and lengths); ``periodic`` dimensions are searched as
  bounded ones (their whole period lies in the box).
* ``initial`` points are evaluated in the first generation (injected into it,
  at most ``popsize``); the first one is also the start of the search.
* ``cma`` draws from numpy's global generator. :class:`CMAES` keeps a private
  ``RandomState`` and swaps it in only around the calls into ``cma``, so the
  objective may use ``np.random`` without changing the run, and the caller's
  global state is left as it was.
* **State without pickles.** ``cma``'s strategy object is not plain data. The
  state (:meth:`CMAES.state_dict`) is the seed plus the log of every generation
  told so far (points in the unit cube and their values); loading replays the
  log through a fresh strategy (``ask`` then ``tell``, no objective calls),
  which rebuilds it bit-exactly — checked: every replayed ``ask`` must return the
  logged points, else :class:`~cyclopt.optim.checkpoint.CheckpointError`.
  The log costs ``8 (D + 1)`` bytes per evaluation (≈ 3 MB for 20 000
  evaluations of 20 parameters) and replaying it milliseconds per generation.

Examples
--------
>>> from cyclopt.optim.testfunctions import ackley
>>> opt = CMAES([(-5, 5)] * 3, rng=1, max_evals=1500)
>>> while opt.stop() is None:
...     X = opt.ask()
...     opt.tell(X, ackley(X))
>>> bool(opt.result.fun < 1e-3), opt.result.nfev <= 1500, opt.stop().startswith("cma: ")
(True, True, True)
"""

from __future__ import annotations

import logging
import math
from typing import Any, Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import OptimizeResult

from .base import check_setup, check_told, no_finite_value, resolve_options

__all__ = ["CMAES", "CMAOptions"]

logger = logging.getLogger("cyclopt.optim")

_HISTORY = ("nit", "nfev", "best_f", "mesh", "stage")


class CMAOptions(BaseModel):
    """Options of :class:`CMAES` (frozen; unknown keys are errors).

    Examples
    --------
    >>> CMAOptions().sigma0
    0.3
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    sigma0: float = Field(0.3, gt=0, le=1, description="initial step size, fraction of every parameter's range")
    popsize: int | None = Field(None, ge=2, description="points per generation; None: CMA-ES's 4 + 3 ln D")
    restarts: int = Field(0, ge=0, le=50, description="IPOP restarts: when CMA-ES stops by its own criteria with "
                                                      "budget left, start again (new seed, larger population)")
    incpopsize: float = Field(2.0, ge=1.0, le=10.0, description="population factor of each restart")


class CMAES:
    """Ask/tell CMA-ES on a box (``cma`` package), with plain-data state.

    Parameters
    ----------
    bounds : (D, 2) array_like or scipy.optimize.Bounds
    rng : int, numpy.random.Generator or None
        Seed source; the same seed gives the same run.
    max_evals, max_iter : int, optional
        Budgets (``max_evals`` met exactly: a last partial generation is
        evaluated but not told to the strategy).
    periodic : (D,) bool array_like, optional
        Accepted for interface compatibility; searched as bounded dimensions.
    initial : (k, D) array_like, optional
        Evaluated in the first generation (k ≤ popsize); row 0 is the start.
    options : CMAOptions, optional
    **kwargs
        :class:`CMAOptions` fields.

    Examples
    --------
    >>> opt = CMAES([(0, 1)] * 4, rng=0, max_evals=100, popsize=10)
    >>> opt.ask().shape
    (10, 4)
    """

    #: Name in :data:`cyclopt.optim.OPTIMISERS` and in checkpoints.
    method = "cma-es"

    def __init__(self, bounds, *, rng=None, max_evals: int | None = None, max_iter: int | None = None,
                 periodic=None, initial=None, options: CMAOptions | None = None, **kwargs: Any):
        self.options = options = resolve_options(CMAOptions, options, kwargs)
        setup = check_setup(bounds, periodic=periodic, max_evals=max_evals, max_iter=max_iter, initial=initial,
                            capacity=lambda d: options.popsize or 4 + int(3 * math.log(d)),
                            capacity_name="population size")
        self.lower, self.upper, self.periodic = setup.lower, setup.upper, setup.periodic
        self.max_evals, self.max_iter, self.initial = setup.max_evals, setup.max_iter, setup.initial
        self.popsize = options.popsize or 4 + int(3 * math.log(self.dimension))
        self.seed = int(np.random.default_rng(rng).integers(1, 2**31 - 1))
        self._fresh()

    # ------------------------------------------------------------------ state
    @property
    def dimension(self) -> int:
        return self.lower.size

    @property
    def span(self) -> np.ndarray:
        return self.upper - self.lower

    def _fresh(self) -> None:
        """A new run at generation 0 (no generation told)."""
        d = self.dimension
        u0 = np.full(d, 0.5) if self.initial is None else self._to_unit(self.initial[0])
        self.restart = 0
        self.restart_after: list[int] = []  # told generations when each restart began
        self._strategy(0)
        self._U: np.ndarray | None = None  # the pending generation (unit cube), asked, not told
        self._told_U: list[np.ndarray] = []
        self._told_f: list[np.ndarray] = []
        self.nit = 0
        self.nfev = 0
        self.n_failed = 0
        self.n_finite = 0
        self.best_x = self.lower + u0 * self.span
        self.best_f = math.inf
        self.stop_reason: str | None = None
        self.history: dict[str, list] = {k: [] for k in _HISTORY}

    def _strategy(self, r: int) -> None:
        """The CMA-ES strategy of restart ``r`` (0: the first run): from the first initial point
        (else the box's centre), seed ``seed + r``, population ``popsize · incpopsize^r``; the
        initial points are injected into restart 0 only."""
        import cma

        u0 = np.full(self.dimension, 0.5) if self.initial is None else self._to_unit(self.initial[0])
        seed = 1 + (self.seed - 1 + r) % (2**31 - 2)
        self.current_popsize = int(round(self.popsize * self.options.incpopsize ** r))
        self._np_state = np.random.RandomState(seed).get_state()
        opts = {"bounds": [0.0, 1.0], "popsize": self.current_popsize, "seed": seed, "verbose": -9,
                "maxfevals": np.inf, "maxiter": np.inf, "verb_log": 0, "verb_disp": 0}
        self._es = self._in_own_rng(lambda: cma.CMAEvolutionStrategy(u0, self.options.sigma0, opts))
        if r == 0 and self.initial is not None:
            self._es.inject([self._to_unit(x) for x in self.initial], force=True)

    def _to_unit(self, x: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(x, float) - self.lower) / self.span, 0.0, 1.0)

    def _in_own_rng(self, fn: Callable[[], Any]) -> Any:
        """Call ``fn`` with this run's random state as numpy's global one, then put the caller's back."""
        saved = np.random.get_state()
        np.random.set_state(self._np_state)
        try:
            return fn()
        finally:
            self._np_state = np.random.get_state()
            np.random.set_state(saved)

    # --------------------------------------------------------------- ask/tell
    def ask(self) -> np.ndarray:
        """The next generation, shape ``(B, D)``; asking again before :meth:`tell` gives the same.

        The last one is cut so that ``nfev`` never exceeds ``max_evals``.
        """
        if self.stop_reason is not None:
            raise RuntimeError(f"the optimiser has stopped ({self.stop_reason}); read .result")
        if self._U is None:
            self._U = np.asarray(self._in_own_rng(self._es.ask), dtype=float)
        U = self._U
        if self.max_evals is not None:
            U = U[: self.max_evals - self.nfev]
        return self.lower + np.clip(U, 0.0, 1.0) * self.span

    def tell(self, X, f, *, n_failed: int = 0) -> None:
        """Give the values of the batch from :meth:`ask` (NaN and -inf count as failures, +inf)."""
        X, f, bad = check_told(self.ask(), X, f)
        self.n_failed += int(bad.sum()) + int(n_failed)
        self.nfev += f.size
        self.n_finite += int(np.isfinite(f).sum())
        if self.nit == 0 and self.n_finite == 0:
            raise no_finite_value(f.size, self.n_failed)
        k = int(np.argmin(f))
        if f[k] < self.best_f:
            self.best_f, self.best_x = float(f[k]), X[k].copy()
        U = self._U
        assert U is not None  # set by the ask() above
        if f.size == U.shape[0]:
            self._tell_es(U, f)
            self._told_U.append(U)
            self._told_f.append(f.copy())
        self._U = None
        self.nit += 1
        h = self.history
        h["nit"].append(self.nit)
        h["nfev"].append(self.nfev)
        h["best_f"].append(self.best_f)
        h["mesh"].append(float(self._es.sigma))
        h["stage"].append(self.restart)
        if self.max_evals is not None and self.nfev >= self.max_evals:
            self.stop_reason = "max_evals"
        elif self.max_iter is not None and self.nit >= self.max_iter:
            self.stop_reason = "max_iter"
        else:
            reasons = self._es.stop()
            if reasons and self.restart < self.options.restarts:
                self._restart()
            elif reasons:
                self.stop_reason = "cma: " + ", ".join(sorted(reasons))

    def _restart(self) -> None:
        self.restart += 1
        self.restart_after.append(len(self._told_U))
        self._strategy(self.restart)

    def _tell_es(self, U: np.ndarray, f: np.ndarray) -> None:
        finite = np.isfinite(f)
        worst = float(np.max(f[finite])) + 1.0 if np.any(finite) else 1e300
        self._in_own_rng(lambda: self._es.tell(list(U), np.where(finite, f, worst).tolist()))

    def stop(self) -> str | None:
        """Why it stopped (``"max_evals"``, ``"max_iter"``, ``"callback"``, ``"cma: <criteria>"``) or None."""
        return self.stop_reason

    def request_stop(self, reason: str = "callback") -> None:
        """Stop now; the result is the best so far."""
        if self.stop_reason is None:
            self.stop_reason = reason
            self._U = None

    @property
    def stage(self) -> str:
        return "cma-es" if self.restart == 0 else f"cma-es (restart {self.restart})"

    @property
    def mesh_size(self) -> float:
        """The step size σ (unit-cube scale)."""
        return float(self._es.sigma)

    @property
    def result(self) -> OptimizeResult:
        """``x, fun, nfev, nit, n_failed, stop, success, message, stage, history``
        (history keys ``nit, nfev, best_f, mesh`` = σ, ``stage`` = 0)."""
        reason = self.stop_reason
        return OptimizeResult(
            x=self.best_x.copy(), fun=self.best_f, nfev=self.nfev, nit=self.nit, n_failed=self.n_failed, stop=reason,
            success=reason in ("max_evals", "max_iter") or (reason or "").startswith("cma"),
            message="running" if reason is None else f"stopped: {reason}", stage="cma-es",
            history={k: np.asarray(v) for k, v in self.history.items()},
        )

    # -------------------------------------------------------------- state I/O
    def fingerprint(self, problem_id: str | None = None) -> dict[str, Any]:
        """What identifies the problem and run settings (compared on resume)."""
        return {
            "problem_id": problem_id, "dimension": self.dimension, "lower": self.lower.tolist(),
            "upper": self.upper.tolist(), "periodic": self.periodic.tolist(), "max_evals": self.max_evals,
            "max_iter": self.max_iter, "options": self.options.model_dump(),
            "initial": None if self.initial is None else self.initial.tolist(),
        }

    def state_dict(self) -> dict[str, Any]:
        """Plain data: arrays (``told_u : (n, D)``, ``told_f : (n,)``, ``best_x``, bounds) and JSON-able scalars.

        Between :meth:`ask` and :meth:`tell` it is the state before the ask (the
        pending generation is drawn again, identically, after loading).
        """
        d = self.dimension
        return {
            "told_u": np.concatenate(self._told_U) if self._told_U else np.zeros((0, d)),
            "told_f": np.concatenate(self._told_f) if self._told_f else np.zeros(0),
            "best_x": self.best_x.copy(), "lower": self.lower.copy(), "upper": self.upper.copy(),
            "periodic": self.periodic.copy(),
            "seed": self.seed, "nit": self.nit, "nfev": self.nfev, "n_failed": self.n_failed,
            "n_finite": self.n_finite, "best_f": self.best_f, "stop_reason": self.stop_reason,
            "max_evals": self.max_evals, "max_iter": self.max_iter, "options": self.options.model_dump(),
            "initial": None if self.initial is None else self.initial.tolist(),
            "history": {k: list(v) for k, v in self.history.items()},
            "restart_after": list(self.restart_after),
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> "CMAES":
        """Rebuild from :meth:`state_dict` by replaying the told generations (see the module doc).

        Raises
        ------
        ValueError
            The replay does not reproduce the logged points (another ``cma``
            version, or a damaged log).
        """
        self = cls.__new__(cls)
        self.options = CMAOptions(**state["options"])
        self.lower = np.asarray(state["lower"], float).copy()
        self.upper = np.asarray(state["upper"], float).copy()
        self.periodic = np.asarray(state["periodic"], bool).copy()
        self.max_evals, self.max_iter = state["max_evals"], state["max_iter"]
        self.popsize = self.options.popsize or 4 + int(3 * math.log(self.lower.size))
        init = state.get("initial")
        self.initial = None if init is None else np.asarray(init, dtype=float)
        self.seed = int(state["seed"])
        self._fresh()
        told_u = np.asarray(state["told_u"], float).reshape(-1, self.lower.size)
        told_f = np.asarray(state["told_f"], float).reshape(-1)
        restarts = [int(g) for g in state.get("restart_after", [])]
        if told_f.shape[0] != told_u.shape[0]:
            raise ValueError(f"the CMA-ES log holds {told_u.shape[0]} points and {told_f.shape[0]} values")
        row = g = 0
        while row < told_u.shape[0]:
            if self.restart < len(restarts) and g == restarts[self.restart]:
                self._restart()  # records g again (len(self._told_U) == g)
                continue
            p = self.current_popsize
            U = np.asarray(self._in_own_rng(self._es.ask), dtype=float)
            if row + p > told_u.shape[0] or not np.array_equal(U, told_u[row:row + p]):
                import cma

                raise ValueError(f"replaying the CMA-ES log diverged at generation {g + 1} (cma {cma.__version__}); "
                                 "the checkpoint was written by another cma version or is damaged")
            self._tell_es(U, told_f[row:row + p])
            self._told_U.append(U)
            self._told_f.append(told_f[row:row + p].copy())
            row += p
            g += 1
        if self.restart < len(restarts):  # a restart right after the last told generation
            self._restart()
        self.best_x = np.asarray(state["best_x"], float).copy()
        for k in ("nit", "nfev", "n_failed", "n_finite", "best_f", "stop_reason"):
            setattr(self, k, state[k])
        self.history = {k: list(state["history"][k]) for k in _HISTORY}
        return self
