"""The optimiser registry: every method :func:`cyclopt.optim.minimize` can run, by name.

Each entry is an ask/tell class (the contract of :class:`cyclopt.optim.base.AskTell`:
``ask() -> X``, ``tell(X, f, n_failed=)``, ``stop()``, ``request_stop()``, ``result``,
``nit``, ``nfev``, ``best_f``, ``mesh_size``, ``stage``, ``fingerprint()``, ``state_dict()`` /
``from_state_dict()``) and its options model (a frozen pydantic model). The one
driver loop, checkpoint format and progress work for any of them; restoring a checkpoint
(:func:`load_checkpoint`) is dispatched here, by the method the checkpoint names.

============  ==============================================  =================
name          class                                           options
============  ==============================================  =================
``hybrid``    :class:`~cyclopt.optim.hybrid.Hybrid`           :class:`~cyclopt.optim.hybrid.HybridOptions`
``cma-es``    :class:`~cyclopt.optim.cmaes.CMAES`             :class:`~cyclopt.optim.cmaes.CMAOptions`
============  ==============================================  =================

Examples
--------
>>> sorted(OPTIMISERS)
['cma-es', 'hybrid']
>>> get_optimiser("cma-es").options().sigma0
0.3
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from pydantic import BaseModel

from .checkpoint import CheckpointError, CheckpointMismatch, differences, read_checkpoint, remedy
from .cmaes import CMAES, CMAOptions
from .hybrid import Hybrid, HybridOptions

__all__ = ["OPTIMISERS", "Optimiser", "get_optimiser", "make_options", "load_checkpoint"]


@dataclass(frozen=True)
class Optimiser:
    """One registry entry.

    Attributes
    ----------
    name : str
        The ``method`` string (also stored in checkpoints).
    solver : type
        The ask/tell class; ``solver(bounds, rng=, max_evals=, max_iter=, periodic=, initial=, options=)``.
    options : type of pydantic.BaseModel
        Its options model (frozen, ``extra="forbid"``).
    description : str
    """

    name: str
    solver: type[Any]
    options: type[BaseModel]
    description: str


#: name → :class:`Optimiser` (read-only).
OPTIMISERS: Mapping[str, Optimiser] = MappingProxyType({
    "hybrid": Optimiser("hybrid", Hybrid, HybridOptions, "PSwarm + annealing resampling + particle filter (the seed's)"),
    "cma-es": Optimiser("cma-es", CMAES, CMAOptions, "CMA-ES (the cma package), ask/tell in the unit cube"),
})


def get_optimiser(method: str) -> Optimiser:
    """The registry entry of ``method``; ``ValueError`` naming the known ones otherwise.

    Examples
    --------
    >>> get_optimiser("hybrid").solver.__name__
    'Hybrid'
    """
    try:
        return OPTIMISERS[method]
    except (KeyError, TypeError):
        raise ValueError(f"unknown optimiser method {method!r}; known: {', '.join(sorted(OPTIMISERS))}") from None


def make_options(method: str, options: BaseModel | Mapping[str, Any] | None = None, **kwargs: Any) -> BaseModel:
    """``method``'s options from a model or a mapping, updated by ``kwargs``; unknown keys are errors.

    Examples
    --------
    >>> make_options("cma-es", popsize=12).popsize
    12
    """
    entry = get_optimiser(method)
    if options is None:
        base: dict[str, Any] = {}
    elif isinstance(options, entry.options):
        base = options.model_dump()
    elif isinstance(options, BaseModel):
        raise TypeError(f"options for method {method!r} must be {entry.options.__name__}, "
                        f"got {type(options).__name__}")
    else:
        base = dict(options)
    return entry.options(**{**base, **kwargs})


def load_checkpoint(path, expect: dict[str, Any] | None = None, method: str | None = None):
    """Load the optimiser saved in ``path`` (:mod:`cyclopt.optim.checkpoint`), refusing one from a
    different problem: the checkpoint's ``method`` names its class in :data:`OPTIMISERS`.

    Parameters
    ----------
    path : str or Path
    expect : dict, optional
        The fingerprint of this run (:meth:`Hybrid.fingerprint`); every
        difference is listed in the error.
    method : str, optional
        The registry name this run uses; a checkpoint of another method is refused.

    Returns
    -------
    Hybrid or CMAES

    Raises
    ------
    CheckpointMismatch
        The fingerprints differ.
    CheckpointError
        The file is not a checkpoint of this format and version.

    Examples
    --------
    >>> import tempfile, os
    >>> from cyclopt.optim.checkpoint import save_checkpoint
    >>> opt = Hybrid([(0, 1)] * 2, rng=0, max_evals=100)
    >>> path = os.path.join(tempfile.mkdtemp(), "run.ckpt.npz")
    >>> save_checkpoint(path, opt, problem_id="demo")
    >>> load_checkpoint(path, expect=opt.fingerprint("demo")).nfev
    0
    """
    fingerprint, state = read_checkpoint(path)
    found = state.pop("__method__")
    diffs = [] if method is None or found == method else [f"method: checkpoint has {found!r}, this run has {method!r}"]
    if expect is not None:
        diffs += differences(fingerprint, json.loads(json.dumps(expect)))
    if diffs:
        raise CheckpointMismatch(f"{path} is a checkpoint of a different problem or run:\n  " + "\n  ".join(diffs),
                                 path)
    if found not in OPTIMISERS:
        raise CheckpointError(f"{path}: written by optimiser {found!r}, unknown here (known: "
                              f"{', '.join(sorted(OPTIMISERS))}); {remedy(Path(path))}", path)
    try:
        return OPTIMISERS[found].solver.from_state_dict(state)
    except (KeyError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path}: the saved state cannot be restored ({type(exc).__name__}: {exc}); "
                              f"{remedy(Path(path))}", path) from exc
