"""Global optimisation: the hybrid PSwarm + annealing + particle-filter optimiser, and CMA-ES.

Independent of the CYCLOPS problem. The ask/tell objects are :class:`Hybrid`
and :class:`CMAES`, registered by name in :data:`OPTIMISERS`; :func:`minimize`
is the one driver for both (``method="hybrid"`` or ``"cma-es"``); evaluation
(serial, any ``.map`` executor, vectorised) lives in :mod:`.evaluate`;
SIGTERM-as-Ctrl-C in :mod:`.interrupt`; standard test functions in
:mod:`.testfunctions`. See ``docs/optimiser.md``.

Examples
--------
>>> from cyclopt.optim import minimize
>>> from cyclopt.optim.testfunctions import ackley
>>> res = minimize(ackley, [(-32.768, 32.768)] * 2, rng=0, max_evals=2000, vectorized=True)
>>> bool(res.fun < 1e-3)
True
"""

from .base import AskTell, ObjectiveError, check_bounds
from .checkpoint import CheckpointError, CheckpointMismatch, previous_path, save_checkpoint
from .evaluate import ProcessPool, evaluate_batch
from .hybrid import ABLATIONS, STAGES, Hybrid, HybridOptions
from .cmaes import CMAES, CMAOptions
from .interrupt import Interrupted, interrupt_signals
from .registry import OPTIMISERS, Optimiser, get_optimiser, load_checkpoint, make_options
from .minimize import minimize

__all__ = [
    "ABLATIONS",
    "AskTell",
    "CMAES",
    "CMAOptions",
    "OPTIMISERS",
    "STAGES",
    "CheckpointError",
    "CheckpointMismatch",
    "Hybrid",
    "HybridOptions",
    "Interrupted",
    "ObjectiveError",
    "Optimiser",
    "ProcessPool",
    "get_optimiser",
    "interrupt_signals",
    "make_options",
    "previous_path",
    "check_bounds",
    "evaluate_batch",
    "load_checkpoint",
    "minimize",
    "save_checkpoint",
]
