"""Parallel and distributed execution: Dask executor, executor specs, the case matrix.

Two granularities (see ``docs/scale.md``):

* *inside* one optimisation — :class:`DaskExecutor` (``connect("local:N")`` or
  ``connect("tcp://host:8786")``) passed as ``executor=`` evaluates each swarm batch on
  the cluster;
* *across* optimisations — :func:`run_matrix` runs whole independent optimisations
  (instrument × case × recording × seed) as tasks, each with its own checkpoint.

Dask is imported only when used (the ``cyclopt[dask]`` extra).
"""

from .dask_executor import DaskConnectionError, DaskExecutor, SchedulerLostError, connect
from .matrix import Job, JobResult, Problem, checkpoint_paths, make_executor, run_job, run_matrix
from .spec import DaskSpecError, ExecutorSpec, parse_dask_option, parse_executor_spec

__all__ = [
    "DaskConnectionError",
    "DaskExecutor",
    "DaskSpecError",
    "ExecutorSpec",
    "Job",
    "JobResult",
    "Problem",
    "SchedulerLostError",
    "checkpoint_paths",
    "connect",
    "make_executor",
    "parse_dask_option",
    "parse_executor_spec",
    "run_job",
    "run_matrix",
]
