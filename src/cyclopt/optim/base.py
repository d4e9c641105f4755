"""The ask/tell contract every optimiser of the registry keeps, and the checks their constructors share.

An optimiser is a class with ``method`` (its registry name), a constructor
``(bounds, *, rng=, max_evals=, max_iter=, periodic=, initial=, options=, **option_fields)``,
and :class:`AskTell`'s methods: :func:`cyclopt.optim.minimize` (the one driver loop), the
checkpoints and the progress work for any of them. :func:`check_setup` validates what every
constructor takes (bounds, periodic mask, budgets, initial points); :func:`resolve_options`
builds its options model from ``options=`` and keyword fields.

Examples
--------
>>> s = check_setup([(0, 1), (-2, 2)], periodic=None, max_evals=10, max_iter=None, initial=[[0.5, 0.0]],
...                 capacity=lambda d: 4, capacity_name="swarm size")
>>> s.upper.tolist(), s.periodic.tolist(), s.initial.shape
([1.0, 2.0], [False, False], (1, 2))
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Protocol, TypeVar

import numpy as np
from pydantic import BaseModel

__all__ = ["ObjectiveError", "AskTell", "Setup", "check_bounds", "check_setup", "check_told", "no_finite_value",
           "resolve_options"]


class ObjectiveError(RuntimeError):
    """The objective failed (raised or gave NaN) on every point of the first batch."""


class AskTell(Protocol):
    """What the driver loop, the checkpoints and the progress use of an optimiser."""

    method: str
    nit: int
    nfev: int
    best_f: float

    def ask(self) -> np.ndarray:
        """The next batch, ``(k, D)``."""
        ...

    def tell(self, X: np.ndarray, f: np.ndarray, n_failed: int = 0) -> None:
        """The batch's values ``f (k,)`` (inf for a failed point)."""
        ...

    def stop(self) -> bool: ...

    def request_stop(self, reason: str = ...) -> None: ...

    def fingerprint(self, problem_id: str | None = None) -> dict[str, Any]: ...

    def state_dict(self) -> dict[str, Any]: ...


def check_bounds(bounds) -> tuple[np.ndarray, np.ndarray]:
    """Validate box bounds and return ``(lower, upper)``.

    Parameters
    ----------
    bounds : (D, 2) array_like or scipy.optimize.Bounds
        Rows ``(lower, upper)``, finite, ``lower < upper``.

    Returns
    -------
    lower, upper : (D,) ndarray

    Raises
    ------
    ValueError
        Naming the first bad dimension.

    Examples
    --------
    >>> check_bounds([(0, 1), (-2, 2)])[1].tolist()
    [1.0, 2.0]
    """
    if hasattr(bounds, "lb") and hasattr(bounds, "ub"):
        lower = np.atleast_1d(np.asarray(bounds.lb, dtype=float))
        upper = np.atleast_1d(np.asarray(bounds.ub, dtype=float))
        lower, upper = np.broadcast_arrays(lower, upper)
    else:
        b = np.asarray(bounds, dtype=float)
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
            raise ValueError(f"bounds must be a (D, 2) sequence of (lower, upper) pairs, got shape {b.shape}")
        lower, upper = b[:, 0], b[:, 1]
    for i, (lo, hi) in enumerate(zip(lower, upper)):
        if math.isnan(lo) or math.isnan(hi):
            raise ValueError(f"bounds[{i}] is NaN: ({lo}, {hi})")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"bounds[{i}] must be finite, got ({lo}, {hi})")
        if lo >= hi:
            raise ValueError(f"bounds[{i}]: lower {lo} >= upper {hi}")
    return lower.astype(float).copy(), upper.astype(float).copy()


@dataclass(frozen=True, eq=False)
class Setup:
    """A constructor's validated arguments: ``lower, upper, periodic`` (D,), budgets, ``initial`` (k, D) or None."""

    lower: np.ndarray
    upper: np.ndarray
    periodic: np.ndarray
    max_evals: int | None
    max_iter: int | None
    initial: np.ndarray | None


def check_setup(bounds, *, periodic, max_evals, max_iter, initial, capacity: Callable[[int], int],
                capacity_name: str) -> Setup:
    """Validate an optimiser's constructor arguments (``ValueError`` naming the argument).

    ``capacity(D)`` is the most initial points the first batch holds (the swarm or population
    size), ``capacity_name`` its name in the error.
    """
    lower, upper = check_bounds(bounds)
    d = lower.size
    per = np.zeros(d, bool) if periodic is None else np.asarray(periodic, dtype=bool).copy()
    if per.shape != (d,):
        raise ValueError(f"periodic must have shape ({d},), got {per.shape}")
    for name, value in (("max_evals", max_evals), ("max_iter", max_iter)):
        if value is not None and (int(value) != value or value < 1):
            raise ValueError(f"{name} must be a positive integer or None, got {value!r}")
    init = None
    if initial is not None:
        init = np.atleast_2d(np.asarray(initial, dtype=float))
        if init.ndim != 2 or init.shape[1] != d:
            raise ValueError(f"initial must have shape (k, {d}), got {np.shape(initial)}")
        if init.shape[0] > capacity(d):
            raise ValueError(f"initial has {init.shape[0]} points, more than the {capacity_name} {capacity(d)}")
        if not np.all(np.isfinite(init)):
            raise ValueError("initial points must be finite")
    return Setup(lower, upper, per, None if max_evals is None else int(max_evals),
                 None if max_iter is None else int(max_iter), init)


def check_told(expected: np.ndarray, X, f) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What every ``tell(X, f)`` checks first (``ValueError`` otherwise): ``X`` (k, D) is exactly the
    batch ``expected`` that :meth:`AskTell.ask` gave, ``f`` holds one value per row.

    Returns ``(X, f, bad)``: ``X`` and ``f`` as float arrays, ``f`` (k,) with its NaN and −inf set to
    +inf, and ``bad`` (k,) where they were (they count as failed evaluations).
    """
    X = np.asarray(X, dtype=float)
    if X.shape != expected.shape or not np.array_equal(X, expected):
        raise ValueError(f"tell() needs exactly the batch from ask() (shape {expected.shape}), got shape {X.shape}")
    f = np.asarray(f, dtype=float).reshape(-1)
    if f.shape != (X.shape[0],):
        raise ValueError(f"f must have shape ({X.shape[0]},), got {f.shape}")
    bad = np.isnan(f) | (f == -np.inf)
    return X, np.where(bad, np.inf, f), bad


def no_finite_value(batch: int, n_failed: int) -> ObjectiveError:
    """The error an optimiser raises when no value of its first batch (``batch`` points, ``n_failed``
    of them raised or were NaN/−inf) is finite: the objective fails everywhere."""
    return ObjectiveError(f"no finite objective value among the {batch} points of the first batch "
                          f"({n_failed} raised or returned NaN/-inf, the rest +inf); the objective fails everywhere")


M = TypeVar("M", bound=BaseModel)


def resolve_options(model: type[M], options: M | None, fields: dict[str, Any]) -> M:
    """``options`` (default: the model's defaults) updated by the keyword ``fields``; unknown keys are errors."""
    if options is None:
        return model(**fields)
    if fields:
        return model(**{**options.model_dump(), **fields})
    return options
