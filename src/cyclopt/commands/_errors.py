"""How the study verbs (run, optimise, study) turn expected failures into messages and exit codes.

- 2: bad input the user can fix (configuration, output folder, ``--dask`` value,
  an unreachable scheduler, a damaged checkpoint, a recording that cannot be read or a task
  no scaffold of the study can hold: refused before any computation);
- 3: the Dask scheduler went away during the run (resume later);
- 130: interrupted (Ctrl-C); 143: stopped by SIGTERM (a scheduler's or a
  container's stop) — handled exactly like Ctrl-C: checkpoints are kept and the
  command that continues the run is printed.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager
from typing import Iterator

import typer


class _Terminated:
    """SIGTERM → KeyboardInterrupt, so a stop request takes Ctrl-C's path (checkpoint, clean exit)."""

    def __init__(self):
        self.received = False

    def __call__(self, signum, frame):
        self.received = True
        raise KeyboardInterrupt


@contextmanager
def sigterm_as_interrupt() -> Iterator[_Terminated]:
    """Within the block, SIGTERM raises KeyboardInterrupt (restored afterwards)."""
    handler = _Terminated()
    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield handler
        return
    try:
        yield handler
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def study_errors(resume_command: str) -> Iterator[None]:
    """Map the study's expected exceptions to a message on stderr and an exit code.

    ``resume_command`` is the command line that continues the run, shown after a
    lost scheduler.
    """
    from ..parallel import DaskConnectionError, SchedulerLostError
    from ..study.casestudy import StudyInterrupted

    named: tuple[type[BaseException], ...] = (*named_errors(), DaskConnectionError)
    with sigterm_as_interrupt() as term:
        try:
            yield
        except SchedulerLostError as exc:  # before DaskConnectionError: it is one
            typer.echo(f"error: {exc}\ncontinue later with `{resume_command}`", err=True)
            raise typer.Exit(3) from None
        except named as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except StudyInterrupted as exc:
            typer.echo(f"\n{'stopped (SIGTERM)' if term.received else 'interrupted'}: {exc}", err=True)
            raise typer.Exit(143 if term.received else 130) from None
        except KeyboardInterrupt:
            # Outside the stages that checkpoint (results written, report or figures being made):
            # the same exit and the same command that continues (it rebuilds what is missing).
            typer.echo(f"\n{'stopped (SIGTERM)' if term.received else 'interrupted'}: "
                       f"continue with `{resume_command}`", err=True)
            raise typer.Exit(143 if term.received else 130) from None


def named_errors() -> tuple[type[BaseException], ...]:
    """The project's named errors: bad input or a state the user can fix (exit 2, the message says what).

    Imported when asked, so the command line's ``--help`` stays fast.
    """
    from .._atomic import DiskFullError
    from ..data.errors import DataFormatError
    from ..design import DesignError
    from ..export.options import ExportError
    from ..optim.checkpoint import CheckpointError
    from ..parallel import DaskSpecError
    from ..report.schema import ResultsError
    from ..study.config import ConfigError
    from ..study.outdir import OutDirError
    from ..workspace.coverage import TaskFrameError
    from ..workspace.grids import GridError

    return (OutDirError, ConfigError, DaskSpecError, CheckpointError, DataFormatError, DesignError, ResultsError,
            ExportError, GridError, DiskFullError, TaskFrameError)
