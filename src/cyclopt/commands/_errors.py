"""How the study verbs (run, optimise, study) turn expected failures into messages and exit codes.

- 2: bad input the user can fix (configuration, output folder, ``--dask`` value,
  an unreachable scheduler, a damaged or mismatched checkpoint);
- 3: the Dask scheduler went away during the run (resume later);
- 130: interrupted (Ctrl-C); checkpoints are kept for ``--resume``.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import typer


@contextmanager
def study_errors(resume_command: str) -> Iterator[None]:
    """Map the study's expected exceptions to a message on stderr and an exit code.

    ``resume_command`` is the command line that continues the run, shown after a
    lost scheduler.
    """
    from ..optim.checkpoint import CheckpointError
    from ..parallel import DaskConnectionError, DaskSpecError, SchedulerLostError
    from ..study.casestudy import StudyInterrupted
    from ..study.config import ConfigError
    from ..study.outdir import OutDirError

    try:
        yield
    except SchedulerLostError as exc:  # before DaskConnectionError: it is one
        typer.echo(f"error: {exc}\ncontinue later with `{resume_command}`", err=True)
        raise typer.Exit(3)
    except (OutDirError, ConfigError, DaskSpecError, DaskConnectionError, CheckpointError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2)
    except StudyInterrupted as exc:
        typer.echo(f"\n{exc}", err=True)
        raise typer.Exit(130)
