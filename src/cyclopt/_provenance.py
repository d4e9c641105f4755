"""Where a result came from: the git commit of the source and the versions that computed it.

A base module, so that every layer that records provenance (the report schema's ``meta``,
``cyclopt export``'s design sheet, the benchmarks) asks one function the same question.

Examples
--------
>>> sorted(versions())
['cyclopt_version', 'numpy_version', 'python_version']
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

__all__ = ["__version__", "git_commit", "versions"]

#: The package version (``cyclopt.__version__`` re-exports it; pyproject.toml says the same).
__version__ = "0.1.0"


def git_commit(where: str | Path | None = None) -> str | None:
    """``git rev-parse HEAD`` of the checkout holding ``where`` (default: this package's source);
    None outside a git checkout or without git."""
    cwd = Path(where) if where is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, cwd=cwd)
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


def versions() -> dict[str, str]:
    """This package's, the interpreter's and numpy's versions."""
    import numpy as np

    return {"cyclopt_version": __version__, "python_version": platform.python_version(),
            "numpy_version": np.__version__}
