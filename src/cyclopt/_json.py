"""Strict JSON: every JSON file or stream the tool writes goes through :func:`dumps`.

Strict means no ``NaN``, ``Infinity`` or ``-Infinity`` tokens (they are not JSON; JavaScript's
``JSON.parse`` and ``jq`` reject them). A non-finite float is written as ``null``, whose meaning is
"no finite value": a quantity that is undefined or unbounded for this input (e.g. an evaluation's
band or margin when no sample is reached, a crossing that never happens). Readers of the tool's
files treat ``null`` in a numeric field that way; ``results.json`` is written by its pydantic schema,
which makes the same conversion.

numpy scalars and arrays are written as numbers and lists.

Examples
--------
>>> dumps({"a": float("-inf"), "b": [1.5, float("nan")]})
'{"a": null, "b": [1.5, null]}'
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Callable

__all__ = ["dumps", "strict", "loads_strict", "read_finished"]


def strict(obj: Any) -> Any:
    """``obj`` with numpy values made plain and every non-finite float replaced by None (recursively)."""
    # numpy arrays and scalars by their tolist() (an array: nested lists; a scalar: the Python value),
    # so this base module does not import numpy for the command line's --help.
    if type(obj).__module__ == "numpy" and hasattr(obj, "tolist"):
        obj = obj.tolist()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`strict` ``(obj)`` with ``allow_nan=False`` (keyword arguments passed on)."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)


def _refuse(token: str) -> Any:
    raise ValueError(f"non-standard JSON token {token}")


def loads_strict(text: str | bytes) -> Any:
    """Parse JSON refusing ``NaN``/``Infinity`` tokens (what a browser or jq accepts); for tests and checks."""
    return json.loads(text, parse_constant=_refuse)


def read_finished(path: str | os.PathLike, echo: Callable[[str], Any] | None = None) -> dict | None:
    """A finished piece of a run kept in ``checkpoints/`` (``*.case.json``, a fold), or None to recompute it.

    None when the file is missing, and when it is damaged (not JSON, not an object, unreadable):
    then the piece is recomputed -- it is a cache of a result, its optimiser checkpoint continues
    the search -- and the damaged file is kept beside it as ``NAME.damaged`` (nothing is lost),
    said with a line through ``echo`` (default: stderr) naming the file.
    """
    path = Path(path)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:  # UnicodeDecodeError is a ValueError
        why = f"{type(exc).__name__}: {exc}"
    else:
        if isinstance(data, dict):
            return data
        why = f"a JSON {type(data).__name__}, not an object"
    kept = path.with_name(path.name + ".damaged")
    os.replace(path, kept)
    (echo or (lambda m: print(m, file=sys.stderr)))(
        f"note: {path}: damaged ({why[:200]}); recomputing it (the damaged file is kept as {kept.name})")
    return None
