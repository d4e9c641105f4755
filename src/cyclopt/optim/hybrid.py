"""The hybrid global optimiser: PSwarm + annealing resampling + a particle-filter stage.

:class:`Hybrid` is an ask/tell optimiser (pycma style) for a box-bounded
minimisation. Three stages, each switchable, so the ablation is one option away
(see :data:`ABLATIONS`):

1. **PSwarm** (Vaz & Vicente 2007, as their C code v1.5 does it): a particle
   swarm whose leader is polled along ±each coordinate when the swarm did not
   improve it (``pattern_search=True``; off: a plain PSO).
2. **Annealing resampling** (``annealing=True``): each iteration every
   particle but the leader is redrawn uniformly from the box with a probability
   that falls geometrically with the run's progress (a temperature schedule).
3. **PFO** (``pfo=True``; Ji et al. 2008, particle filter with swarm move):
   for the last ``pfo_fraction`` of the budget, a weighted particle cloud is
   drawn from the final swarm and moved, weighted by the objective and
   resampled when its effective sample size drops.

All state is numpy arrays, plain scalars and the generator's bit-generator
state (:meth:`Hybrid.state_dict` / :meth:`Hybrid.from_state_dict`), so a run
can be checkpointed between any ``tell`` and the next ``ask`` and resumed
exactly. See ``docs/optimiser.md`` for the algorithm, defaults and sources.

Examples
--------
>>> import numpy as np
>>> from cyclopt.optim.testfunctions import rastrigin
>>> opt = Hybrid([(-5.12, 5.12)] * 3, rng=1, max_evals=2000)
>>> while opt.stop() is None:
...     X = opt.ask()
...     opt.tell(X, rastrigin(X))
>>> bool(opt.result.fun < 1.0), opt.result.nfev
(True, 2000)
"""

from __future__ import annotations

import logging
import math
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.optimize import OptimizeResult

from .base import ObjectiveError, check_bounds, check_setup, check_told, no_finite_value, resolve_options

__all__ = ["Hybrid", "HybridOptions", "ABLATIONS", "ObjectiveError", "check_bounds", "STAGES"]

logger = logging.getLogger("cyclopt.optim")

#: Stage codes used in the history (``history["stage"]``).
STAGES = ("pswarm", "pfo")

#: Option sets of the ablation study: each adds one stage to the previous one.
ABLATIONS: dict[str, dict[str, bool]] = {
    "pso": {"pattern_search": False, "annealing": False, "pfo": False},
    "pswarm": {"pattern_search": True, "annealing": False, "pfo": False},
    "pswarm+annealing": {"pattern_search": True, "annealing": True, "pfo": False},
    "hybrid": {"pattern_search": True, "annealing": True, "pfo": True},
}


class HybridOptions(BaseModel):
    """Options of :class:`Hybrid` (frozen; unknown keys are errors).

    Defaults are PSwarm v1.5's where PSwarm has the option (``pswarm.c``:
    swarm 42, cognitive/social 0.5, inertia 0.9 → 0.4, velocity limit 0.5 ×
    range, initial mesh min(range)/5, ×2 / ×0.5, tolerance 1e-5).

    Examples
    --------
    >>> HybridOptions(pfo=False).swarm_size
    42
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    swarm_size: int = Field(42, ge=2, description="particles (PSwarm: 42)")
    cognitive: float = Field(0.5, ge=0, description="weight of the particle's own best (PSwarm mu)")
    social: float = Field(0.5, ge=0, description="weight of the leader (PSwarm nu)")
    inertia_start: float = Field(0.9, ge=0, description="inertia at the start (PSwarm iweight)")
    inertia_end: float = Field(0.4, ge=0, description="inertia at the end of the swarm stage (PSwarm fweight)")
    max_velocity: float = Field(0.5, gt=0, description="velocity limit, fraction of each range (PSwarm maxvfactor)")
    initial_mesh: float | None = Field(None, gt=0, description="initial poll step; None: min(range)/5 as PSwarm")
    poll_scale: Literal["range", "unit"] = Field(
        "range", description="poll directions ±e_i scaled by range_i / min(range) ('range'), or PSwarm's plain ±I "
                             "('unit'); identical on boxes whose ranges are equal")
    mesh_expand: float = Field(2.0, ge=1, description="mesh expansion factor (PSwarm idelta)")
    mesh_contract: float = Field(0.5, gt=0, lt=1, description="mesh contraction factor (PSwarm ddelta)")
    tol: float = Field(1e-5, gt=0, description="mesh-size and velocity tolerance for stopping")
    pattern_search: bool = Field(True, description="poll the leader (PSwarm); off: plain PSO")
    annealing: bool = Field(True, description="redraw particles uniformly with a falling probability")
    anneal_start: float = Field(0.05, ge=0, le=1, description="redraw probability per particle at the start")
    anneal_end: float = Field(0.001, gt=0, le=1, description="redraw probability at the end of the swarm stage")
    pfo: bool = Field(True, description="finish with the particle-filter stage")
    pfo_fraction: float = Field(0.2, gt=0, lt=1, description="share of the budget given to the PFO stage")
    pfo_ess: float = Field(0.5, gt=0, le=1, description="resample when ESS < pfo_ess × particles")
    pfo_resampling: Literal["systematic", "residual"] = "systematic"
    pfo_selection: float = Field(1.0, gt=0, description="weight update exp(-selection (f - min f) / std f)")

    @model_validator(mode="after")
    def _check(self) -> "HybridOptions":
        if self.annealing and self.anneal_end > self.anneal_start > 0:
            raise ValueError(f"anneal_end ({self.anneal_end}) must not exceed anneal_start ({self.anneal_start})")
        return self


def _systematic(w: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: one uniform, ``n`` evenly spaced pointers into the CDF."""
    cdf = np.cumsum(w)
    cdf[-1] = 1.0
    u = (rng.random() + np.arange(n)) / n
    return np.searchsorted(cdf, u, side="right").astype(np.int64)


def _residual(w: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Residual resampling: floor(n w) copies each, the rest drawn multinomially."""
    counts = np.floor(n * w).astype(np.int64)
    rest = n - int(counts.sum())
    if rest > 0:
        r = n * w - counts
        r /= r.sum()
        counts += rng.multinomial(rest, r)
    return np.repeat(np.arange(len(w)), counts).astype(np.int64)


_RESAMPLERS = {"systematic": _systematic, "residual": _residual}

# State entries that are arrays (saved as such); the rest are JSON-able scalars.
_ARRAYS = ("x", "v", "y", "fy", "fx", "active", "w", "pending", "poll_dirs", "best_x", "lower", "upper", "periodic")
_SCALARS = (
    "gbest", "delta", "delta0", "last_success", "nit", "nfev", "n_failed", "n_finite", "phase", "stage",
    "best_f", "maxnormv", "stop_reason", "pfo_resamples", "ess", "sigma",
)
_HISTORY = ("nit", "nfev", "best_f", "mesh", "kernel", "stage", "n_active", "ess")


class Hybrid:
    """Ask/tell hybrid optimiser (PSwarm + annealing resampling + PFO) on a box.

    Parameters
    ----------
    bounds : (D, 2) array_like or scipy.optimize.Bounds
        Finite box ``[lower, upper]``.
    rng : int, numpy.random.Generator or None
        Source of randomness; the same seed gives the same run.
    max_evals : int, optional
        Evaluation budget (the last batch is cut to fit it exactly).
    max_iter : int, optional
        Iteration budget.
    periodic : (D,) bool array_like, optional
        Dimensions that wrap around (angles): positions wrap instead of being
        projected, and differences are taken the short way round.
    initial : (k, D) array_like, optional
        Points placed in the first swarm (k ≤ swarm size), e.g. a known good
        design; the rest of the swarm is drawn uniformly as usual. Points
        outside the box are projected (wrapped in periodic dimensions).
    **options
        :class:`HybridOptions` fields, or ``options=HybridOptions(...)``.

    Examples
    --------
    >>> from cyclopt.optim.testfunctions import ackley
    >>> opt = Hybrid([(-5, 5)] * 2, rng=0, max_evals=500, pfo=False)
    >>> X = opt.ask(); X.shape
    (42, 2)
    >>> opt.tell(X, ackley(X)); opt.result.nfev
    42
    """

    #: Name in :data:`cyclopt.optim.OPTIMISERS` and in checkpoints.
    method = "hybrid"

    def __init__(self, bounds, *, rng=None, max_evals: int | None = None, max_iter: int | None = None,
                 periodic=None, initial=None, options: HybridOptions | None = None, **kwargs: Any):
        self.options = options = resolve_options(HybridOptions, options, kwargs)
        setup = check_setup(bounds, periodic=periodic, max_evals=max_evals, max_iter=max_iter, initial=initial,
                            capacity=lambda d: options.swarm_size, capacity_name="swarm size")
        self.lower, self.upper, self.periodic = setup.lower, setup.upper, setup.periodic
        self.range = self.upper - self.lower
        self.max_evals, self.max_iter, self.initial = setup.max_evals, setup.max_iter, setup.initial
        self.rng = np.random.default_rng(rng)
        self._init_state()

    # ------------------------------------------------------------------ setup
    @property
    def dimension(self) -> int:
        return self.lower.size

    def _init_state(self) -> None:
        o, d, s = self.options, self.dimension, self.options.swarm_size
        self.vmax = o.max_velocity * self.range
        # PSwarm: delta0 = min(range) / 5, unless that is below 2 sqrt(tol).
        if o.initial_mesh is not None:
            self.delta0 = float(o.initial_mesh)
        else:
            mind = float(self.range.min())
            self.delta0 = 2.0 * o.tol**0.25 if mind < 2.0 * math.sqrt(o.tol) else mind / 5.0
        self.x = self.lower + self.rng.random((s, d)) * self.range
        if self.initial is not None:
            # Drawn first either way, so the rest of the run's random stream is unchanged.
            self.x[: self.initial.shape[0]] = self._project(self.initial)
        self.v = np.zeros((s, d))
        self.y = self.x.copy()
        self.fy = np.full(s, np.inf)
        self.fx = np.full(s, np.inf)
        self.active = np.ones(s, bool)
        self.w = np.full(s, 1.0 / s)
        self.gbest = 0
        self.delta = self.delta0
        self.last_success = -1  # index of the last successful poll direction, -1 none
        self.nit = 0
        self.nfev = 0
        self.n_failed = 0
        self.n_finite = 0
        self.stage = "pswarm"
        self.best_x = self.x[0].copy()
        self.best_f = math.inf
        self.maxnormv = math.inf
        self.stop_reason: str | None = None
        self.pfo_resamples = 0
        self.ess = float(s)
        self.sigma = 0.0
        self.poll_dirs = np.zeros(0, np.int64)
        self.history: dict[str, list] = {k: [] for k in _HISTORY}
        self._set_swarm_pending()

    # --------------------------------------------------------------- geometry
    def _diff(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``a - b``, the short way round in periodic dimensions."""
        d = a - b
        if self.periodic.any():
            r = self.range
            d = np.where(self.periodic, d - r * np.round(d / r), d)
        return d

    def _project(self, X: np.ndarray) -> np.ndarray:
        """Clip onto the box; wrap periodic dimensions into ``[lower, upper)``."""
        clipped = np.clip(X, self.lower, self.upper)
        if self.periodic.any():
            wrapped = self.lower + np.mod(X - self.lower, self.range)
            clipped = np.where(self.periodic, wrapped, clipped)
        return clipped

    def poll_directions(self) -> np.ndarray:
        """The poll basis, shape ``(2D, D)``: PSwarm's ``[+I, -I]``, with each
        coordinate scaled by ``range_i / min(range)`` unless ``poll_scale="unit"``.

        Scaling makes the poll step the same fraction of every parameter's range
        (the initial step is ``range_i / 5`` in each dimension) instead of the
        narrowest range's; on a box with equal ranges it is PSwarm's basis.
        """
        if self.options.poll_scale == "range":
            basis = np.diag(self.range / self.range.min())
        else:
            basis = np.eye(self.dimension)
        return np.vstack([basis, -basis])

    # ---------------------------------------------------------- budget/stage
    def _progress(self) -> float:
        """Fraction of the swarm stage's budget used, in [0, 1] (drives inertia and annealing)."""
        frac = 1.0 - self.options.pfo_fraction if self.options.pfo else 1.0
        p = 0.0
        if self.max_evals is not None:
            p = max(p, self.nfev / (frac * self.max_evals))
        if self.max_iter is not None:
            p = max(p, self.nit / (frac * self.max_iter))
        return min(p, 1.0)

    def inertia(self) -> float:
        """Current inertia weight: linear from ``inertia_start`` to ``inertia_end``."""
        if self.stage == "pfo":
            return self.options.inertia_end
        o = self.options
        return o.inertia_start - (o.inertia_start - o.inertia_end) * self._progress()

    def resample_probability(self) -> float:
        """Annealing redraw probability ``p0 (p1/p0)^s`` at progress ``s`` (0 if off or in PFO)."""
        o = self.options
        if not o.annealing or self.stage != "pswarm" or o.anneal_start == 0:
            return 0.0
        return o.anneal_start * (o.anneal_end / o.anneal_start) ** self._progress()

    # ------------------------------------------------------------- ask / tell
    def _set_swarm_pending(self) -> None:
        self.phase = "swarm"
        self.pending = self.x[self.active].copy() if self.stage == "pswarm" else self.x.copy()

    def ask(self) -> np.ndarray:
        """The next batch of points to evaluate.

        Returns
        -------
        X : (B, D) ndarray
            Asking again before :meth:`tell` returns the same batch. The last
            batch is cut so that ``nfev`` never exceeds ``max_evals``.
        """
        if self.stop_reason is not None:
            raise RuntimeError(f"the optimiser has stopped ({self.stop_reason}); read .result")
        X = self.pending
        if self.max_evals is not None:
            X = X[: self.max_evals - self.nfev]
        return X.copy()

    def tell(self, X, f, *, n_failed: int = 0) -> None:
        """Give the values of the batch returned by :meth:`ask`.

        Parameters
        ----------
        X : (B, D) array_like
            Exactly the batch from :meth:`ask`.
        f : (B,) array_like
            Objective values. NaN and -inf (and, for bookkeeping, the
            ``n_failed`` values already mapped to +inf by the caller) count as
            failures and are replaced by +inf.
        n_failed : int
            Failures among ``f`` that the caller already set to +inf.

        Raises
        ------
        ObjectiveError
            If no value of the first batch is finite.
        """
        X, f, bad = check_told(self.ask(), X, f)
        if bad.any():
            logger.warning("%d of %d objective values were NaN or -inf; counted as +inf", int(bad.sum()), f.size)
        self.n_failed += int(bad.sum()) + int(n_failed)
        self.nfev += f.size
        self.n_finite += int(np.isfinite(f).sum())
        if self.nit == 0 and self.phase == "swarm" and self.n_finite == 0:
            raise no_finite_value(f.size, self.n_failed)
        self._prev_best = self.best_f  # transient: only used inside this tell
        if f.size:
            i = int(np.argmin(f))
            if f[i] < self.best_f:
                self.best_f, self.best_x = float(f[i]), X[i].copy()
        # Rows cut off by the budget count as not evaluated (+inf, never an improvement).
        full = np.full(self.pending.shape[0], np.inf)
        full[: f.size] = f
        if self.phase == "poll":
            self._tell_poll(full)
        elif self.stage == "pfo":
            self._tell_pfo(full)
        else:
            self._tell_swarm(full)
        if self.stop_reason is None and self.max_evals is not None and self.nfev >= self.max_evals:
            self._stop("max_evals")

    # ---------------------------------------------------------------- PSwarm
    def _tell_swarm(self, f: np.ndarray) -> None:
        idx = np.flatnonzero(self.active)
        self.fx[idx] = f
        success = False
        # Same order and tie rules as pswarm.c (search step).
        for i in idx:
            if self.fy[i] > self.fx[i]:
                self.fy[i] = self.fx[i]
                self.y[i] = self.x[i]
                if self.fy[self.gbest] > self.fy[i] or self.gbest == i:
                    self.gbest = int(i)
                    success = True
                    self.last_success = -1
        if self._budget_left() == 0:
            self.nit += 1
            self._record()
            return
        if not self.options.pattern_search:
            self._end_iteration()
            return
        if success:
            self._search_success()
            self._end_iteration()
        elif self.delta >= self.options.tol:
            self._start_poll()
        else:
            self._end_iteration()

    def _search_success(self) -> None:
        """PSwarm after a successful search step: grow the mesh back toward delta0, keep it >= 2 tol."""
        if self.delta < self.delta0:
            self.delta *= self.options.mesh_expand
        if self.delta < self.options.tol:
            self.delta = 2.0 * self.options.tol  # allow at least one more poll

    def _leader(self) -> np.ndarray:
        """The polled point: the leader's best (swarm stage) or the global best (PFO stage)."""
        return self.y[self.gbest] if self.stage == "pswarm" else self.best_x

    def _start_poll(self) -> None:
        P = self._leader() + self.delta * self.poll_directions()
        if self.periodic.any():
            P = self._project(P) if self.periodic.all() else np.where(self.periodic, self._project(P), P)
        inside = np.all((P >= self.lower) | self.periodic, axis=1) & np.all((P <= self.upper) | self.periodic, axis=1)
        self.poll_dirs = np.flatnonzero(inside).astype(np.int64)
        self.pending = P[inside]
        self.phase = "poll"
        if self.pending.shape[0] == 0:  # no poll point in the box: an unsuccessful poll
            self._tell_poll(np.empty(0))

    def _tell_poll(self, f: np.ndarray) -> None:
        g = self.gbest
        leader_f = self.fy[g] if self.stage == "pswarm" else self._prev_best
        if f.size and leader_f > f.min():
            k = int(np.argmin(f))  # complete poll: the best point, first on ties (pswarm.c)
            if self.stage == "pswarm":
                self.y[g] = self.pending[k]
                self.fy[g] = f[k]
            direction = int(self.poll_dirs[k])
            if self.last_success == direction:
                self.delta *= self.options.mesh_expand
            else:
                self.last_success = direction
        else:
            self.delta *= self.options.mesh_contract
            self.last_success = -1
        self.poll_dirs = np.zeros(0, np.int64)
        if self._budget_left() == 0:
            self.nit += 1
            self._record()
            self.pending = np.zeros((0, self.dimension))
            return
        if self.stage == "pfo":
            self._pfo_move()
        else:
            self._end_iteration()

    def _budget_left(self) -> float:
        return math.inf if self.max_evals is None else self.max_evals - self.nfev

    def _velocity_step(self, leader: np.ndarray, inertia: float) -> None:
        o, s, d = self.options, self.options.swarm_size, self.dimension
        r = self.rng.random((2, s, d))  # always the full draw: the stream does not depend on activity
        v = (inertia * self.v + o.cognitive * r[0] * self._diff(self.y, self.x)
             + o.social * r[1] * self._diff(leader, self.x))
        v = np.clip(v, -self.vmax, self.vmax)
        act = self.active
        self.v[act] = v[act]
        self.x[act] = self._project(self.x[act] + self.v[act])

    def _end_iteration(self) -> None:
        o = self.options
        self._velocity_step(self.y[self.gbest], self.inertia())
        vnorm = np.linalg.norm(self.v, axis=1)
        others = self.active.copy()
        others[self.gbest] = False
        if o.pattern_search:
            # Retire particles whose best is within delta0 of the leader's and which are slow (pswarm.c).
            near = np.linalg.norm(self._diff(self.y, self.y[self.gbest]), axis=1) < self.delta0
            retire = others & near & (vnorm < self.delta0)
            self.active[retire] = False
            others &= ~retire
        self.maxnormv = float(max(vnorm[self.gbest], vnorm[others].max(initial=0.0)))
        if o.annealing:
            self._anneal()
        self.nit += 1
        self._record()
        reason = self._check_stop()
        if reason is not None:
            if o.pfo and reason != "max_iter":
                self._enter_pfo()
                return
            self._stop(reason)
            return
        if o.pfo and self._swarm_stage_over():
            self._enter_pfo()
            return
        self._set_swarm_pending()

    def _anneal(self) -> None:
        s = self.options.swarm_size
        p = self.resample_probability()
        u = self.rng.random(s)  # always drawn, so the stream does not depend on p
        redraw = u < p
        redraw[self.gbest] = False  # the leader is never resampled
        k = int(redraw.sum())
        if k:
            self.x[redraw] = self.lower + self.rng.random((k, self.dimension)) * self.range
            self.v[redraw] = 0.0
            self.y[redraw] = self.x[redraw]
            self.fy[redraw] = np.inf
            self.active[redraw] = True  # a retired particle comes back as a fresh explorer

    def _check_stop(self) -> str | None:
        o = self.options
        if self.max_iter is not None and self.nit >= self.max_iter:
            return "max_iter"
        if o.pattern_search:
            if self.maxnormv < o.tol and self.delta < o.tol:
                return "tolerance"
            if self.active.sum() <= 1 and self.delta < o.tol:
                return "single_particle"
        elif self.maxnormv < o.tol:
            return "tolerance"
        return None

    def _swarm_stage_over(self) -> bool:
        frac = 1.0 - self.options.pfo_fraction
        if self.max_evals is not None and self.nfev >= frac * self.max_evals:
            return True
        return self.max_iter is not None and self.nit >= frac * self.max_iter

    # ------------------------------------------------------------------- PFO
    def _bandwidth(self, P: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Kernel width per dimension: Silverman's factor × the weighted spread of ``P`` (floored at tol)."""
        n, d = P.shape
        h = (4.0 / (n * (d + 2))) ** (1.0 / (d + 4))
        dev = self._diff(P, self.best_x)
        mean = w @ dev
        std = np.sqrt(np.maximum(w @ (dev - mean) ** 2, 0.0))
        return np.maximum(h * std, self.options.tol)

    def _weights_from(self, f: np.ndarray) -> np.ndarray:
        """Boltzmann likelihood ``exp(-selection (f - min f) / std f)``; 0 where f is not finite."""
        ok = np.isfinite(f)
        lik = np.zeros(f.size)
        if ok.any():
            fo = f[ok]
            scale = float(np.std(fo))
            scale = scale if scale > 0 else 1.0
            lik[ok] = np.exp(-self.options.pfo_selection * (fo - fo.min()) / scale)
        return lik

    def _enter_pfo(self) -> None:
        s = self.options.swarm_size
        ok = np.isfinite(self.fy)
        cand, fc = self.y[ok], self.fy[ok]
        w = self._weights_from(fc)
        w /= w.sum()
        idx = _RESAMPLERS[self.options.pfo_resampling](w, s, self.rng)
        sigma = self._bandwidth(cand, w)
        self.sigma = float(sigma.max())
        self.x = self._project(cand[idx] + sigma * self.rng.standard_normal((s, self.dimension)))
        self.v = np.zeros_like(self.x)
        self.y = self.x.copy()
        self.fy = np.full(s, np.inf)
        self.fx = np.full(s, np.inf)
        self.active = np.ones(s, bool)
        self.w = np.full(s, 1.0 / s)
        self.ess = float(s)
        self.stage = "pfo"
        self._set_swarm_pending()

    def _tell_pfo(self, f: np.ndarray) -> None:
        s = self.options.swarm_size
        self.fx = f.copy()
        better = f < self.fy
        self.fy[better] = f[better]
        self.y[better] = self.x[better]
        w = self.w * self._weights_from(f)
        total = w.sum()
        self.w = w / total if total > 0 else np.full(s, 1.0 / s)
        self.ess = float(1.0 / np.sum(self.w**2))
        if self._budget_left() == 0:
            self.nit += 1
            self._record()
            return
        if self.options.pattern_search:
            # The pattern search goes on in this stage: poll the global best when the cloud did not improve it.
            if f.size and f.min() < self._prev_best:
                self._search_success()
            elif self.delta >= self.options.tol:
                self._start_poll()
                return
        self._pfo_move()

    def _pfo_move(self) -> None:
        s = self.options.swarm_size
        if self.ess < self.options.pfo_ess * s:
            idx = _RESAMPLERS[self.options.pfo_resampling](self.w, s, self.rng)
            for name in ("x", "v", "y", "fy", "fx"):
                setattr(self, name, getattr(self, name)[idx].copy())
            self.w = np.full(s, 1.0 / s)
            self.pfo_resamples += 1
        # Swarm move toward the global best plus a regularising Gaussian kernel.
        self._velocity_step(self.best_x, self.options.inertia_end)
        sigma = self._bandwidth(self.x, self.w)
        self.sigma = float(sigma.max())
        self.x = self._project(self.x + sigma * self.rng.standard_normal(self.x.shape))
        self.maxnormv = float(np.linalg.norm(self.v, axis=1).max())
        self.nit += 1
        self._record()
        if self.max_iter is not None and self.nit >= self.max_iter:
            self._stop("max_iter")
        elif (self.sigma <= self.options.tol and self.maxnormv < self.options.tol
              and (self.delta < self.options.tol or not self.options.pattern_search)):
            self._stop("tolerance")
        else:
            self._set_swarm_pending()

    # ------------------------------------------------------------ bookkeeping
    def _record(self) -> None:
        h = self.history
        h["nit"].append(self.nit)
        h["nfev"].append(self.nfev)
        h["best_f"].append(self.best_f)
        h["mesh"].append(self.delta)
        h["kernel"].append(self.sigma)
        h["stage"].append(STAGES.index(self.stage))
        h["n_active"].append(int(self.active.sum()))
        h["ess"].append(self.ess)

    def _stop(self, reason: str) -> None:
        self.stop_reason = reason
        self.phase = "stopped"
        self.pending = np.zeros((0, self.dimension))

    def stop(self) -> str | None:
        """Why the optimiser stopped (``"max_evals"``, ``"max_iter"``, ``"tolerance"``,
        ``"single_particle"``, ``"callback"``), or None while it runs."""
        return self.stop_reason

    def request_stop(self, reason: str = "callback") -> None:
        """Stop now (e.g. a callback asked for it); the result is the best so far."""
        if self.stop_reason is None:
            self._stop(reason)

    @property
    def mesh_size(self) -> float:
        """Poll step (swarm stage; PFO stage with pattern search) or kernel width (PFO without)."""
        return self.delta if self.stage == "pswarm" or self.options.pattern_search else self.sigma

    @property
    def result(self) -> OptimizeResult:
        """Best point so far as a :class:`scipy.optimize.OptimizeResult`.

        Fields: ``x``, ``fun``, ``nfev``, ``nit``, ``n_failed``, ``stop``,
        ``success``, ``message``, ``stage``, ``history`` (dict of per-iteration
        arrays ``nit, nfev, best_f, mesh, kernel, stage, n_active, ess``; ``stage``
        indexes :data:`STAGES`).
        """
        reason = self.stop_reason
        messages = {
            None: "running",
            "max_evals": "evaluation budget used",
            "max_iter": "iteration budget used",
            "tolerance": "mesh size and velocities below tolerance",
            "single_particle": "one particle left and mesh size below tolerance",
            "callback": "stopped by the callback",
        }
        return OptimizeResult(
            x=self.best_x.copy(), fun=self.best_f, nfev=self.nfev, nit=self.nit, n_failed=self.n_failed,
            stop=reason, success=reason in ("max_evals", "max_iter", "tolerance", "single_particle"),
            message=messages.get(reason, str(reason)), stage=self.stage,
            history={k: np.asarray(v) for k, v in self.history.items()},
        )

    # ------------------------------------------------------------- state I/O
    def fingerprint(self, problem_id: str | None = None) -> dict[str, Any]:
        """What identifies the problem and run settings (compared on resume)."""
        return {
            "problem_id": problem_id,
            "dimension": self.dimension,
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "periodic": self.periodic.tolist(),
            "max_evals": self.max_evals,
            "max_iter": self.max_iter,
            "options": self.options.model_dump(),
            "initial": None if self.initial is None else self.initial.tolist(),
        }

    def state_dict(self) -> dict[str, Any]:
        """The whole state: numpy arrays, JSON-able scalars, the bit-generator state.

        Returns
        -------
        state : dict
            Arrays under their names; scalars; ``"rng"`` (bit-generator state
            dict); ``"history"`` (dict of lists); ``"options"``, ``"max_evals"``,
            ``"max_iter"``.
        """
        st: dict[str, Any] = {k: np.array(getattr(self, k), copy=True) for k in _ARRAYS}
        for k in _SCALARS:
            val = getattr(self, k)
            st[k] = val.item() if isinstance(val, np.generic) else val
        st["rng"] = self.rng.bit_generator.state
        st["history"] = {k: list(v) for k, v in self.history.items()}
        st["options"] = self.options.model_dump()
        st["max_evals"] = self.max_evals
        st["max_iter"] = self.max_iter
        st["initial"] = None if self.initial is None else self.initial.tolist()
        return st

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> "Hybrid":
        """Rebuild an optimiser from :meth:`state_dict`; it continues exactly where it was."""
        self = cls.__new__(cls)
        self.options = HybridOptions(**state["options"])
        self.lower = np.asarray(state["lower"], float).copy()
        self.upper = np.asarray(state["upper"], float).copy()
        self.range = self.upper - self.lower
        self.periodic = np.asarray(state["periodic"], bool).copy()
        self.vmax = self.options.max_velocity * self.range
        self.max_evals = state["max_evals"]
        self.max_iter = state["max_iter"]
        init = state.get("initial")
        self.initial = None if init is None else np.asarray(init, dtype=float)
        for k in _ARRAYS:
            setattr(self, k, np.array(state[k], copy=True))
        self.active = self.active.astype(bool)
        self.poll_dirs = self.poll_dirs.astype(np.int64)
        self.pending = self.pending.reshape(-1, self.lower.size)
        for k in _SCALARS:
            setattr(self, k, state[k])
        rs = state["rng"]
        bitgen = getattr(np.random, rs["bit_generator"])()
        bitgen.state = rs
        self.rng = np.random.Generator(bitgen)
        self.history = {k: list(state["history"][k]) for k in _HISTORY}
        return self
