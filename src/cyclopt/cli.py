"""The ``cyclopt`` command line. Each verb lives in :mod:`cyclopt.commands`.

A verb module defines ``register(app: typer.Typer) -> None``; this file only
collects them, so a verb's code stays next to the part of the system it drives.
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="cyclopt",
    help="Design CYCLOPS cable-driven surgical robots to fit a recorded surgical task-space.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

@app.callback(invoke_without_command=True)
def _root(
    version: bool = typer.Option(False, "--version", help="Print the version and exit.", is_eager=True),
) -> None:
    """Design CYCLOPS cable-driven surgical robots to fit a recorded surgical task-space."""
    if version:
        from . import __version__

        typer.echo(f"cyclopt {__version__}")
        raise typer.Exit()


# Order is the order shown in --help.
VERBS = ["run", "synth", "ingest", "place", "standard", "optimise", "evaluate", "workspace", "report", "study", "bench",
         "export", "explore", "view"]


def _register_all() -> None:
    # Verb modules import their heavy dependencies inside the command, so --help stays fast.
    for verb in VERBS:
        importlib.import_module(f"cyclopt.commands.{verb}").register(app)


_register_all()


def run(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``) in this process; returns the exit code.

    A backstop for the project's named errors a verb did not map itself (e.g. a full disk while
    writing its output): ``error: MESSAGE`` on stderr and exit 2, never a traceback.
    """
    import sys

    try:
        app(args=argv, prog_name="cyclopt", standalone_mode=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except Exception as exc:
        from .commands._errors import named_errors

        if not isinstance(exc, named_errors()):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def main() -> None:
    raise SystemExit(run())


if __name__ == "__main__":
    main()
