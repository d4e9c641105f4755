"""Checkpoints of an ask/tell optimiser run (any method of the registry): atomic, versioned, fingerprinted.

Format (``.npz``, read with ``allow_pickle=False`` so loading never runs code):

* one entry per state array (``x``, ``v``, ``y``, ``fy``, ... for the hybrid —
  see :meth:`Hybrid.state_dict`; ``told_u``, ``told_f``, ... for CMA-ES, see
  :meth:`~cyclopt.optim.cmaes.CMAES.state_dict`), stored bit-exactly;
* ``__meta__``: a JSON string with ``format`` (``"cyclopt.optim.checkpoint"``),
  ``version`` (:data:`FORMAT_VERSION`), ``method`` (the registry name; absent
  in checkpoints written before the registry: ``"hybrid"``), ``fingerprint``
  (problem id, dimension, bounds, periodic mask, budgets, options) and ``state``
  (the scalars, the bit-generator state — its 128-bit integers survive JSON —
  and the history).

A checkpoint is written to a temporary file in the same directory, flushed,
fsync'ed and moved over the old one with :func:`os.replace`, so a run killed at
any moment leaves either the previous checkpoint or the new one, never half of
one. The checkpoint it replaces is kept as ``<name>.prev`` (a hard link, so no
copy), the way out when the newest one was damaged afterwards: a file that
cannot be read (truncated, emptied, bit-flipped) raises :class:`CheckpointError`
naming the file and the remedies.

Examples
--------
>>> import tempfile, os
>>> from cyclopt.optim.hybrid import Hybrid
>>> opt = Hybrid([(0, 1)] * 2, rng=0, max_evals=100)
>>> path = os.path.join(tempfile.mkdtemp(), "run.ckpt.npz")
>>> save_checkpoint(path, opt, problem_id="demo")
>>> read_checkpoint(path)[1]["__method__"]
'hybrid'

Restoring an optimiser from a checkpoint is the registry's job
(:func:`cyclopt.optim.registry.load_checkpoint`): the ``method`` the file names picks the class.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_path

__all__ = ["FORMAT", "FORMAT_VERSION", "CheckpointError", "CheckpointMismatch", "previous_path", "save_checkpoint",
           "read_checkpoint", "differences", "remedy"]

FORMAT = "cyclopt.optim.checkpoint"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A file is not a readable checkpoint of this format/version (damaged, or another file).

    The message names the file and the remedies: start afresh (``--force`` for
    the CLI, ``resume=False`` in Python), or resume from the previous
    checkpoint, kept as :func:`previous_path`.

    Attributes
    ----------
    path : Path or None
        The file that could not be used.
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        super().__init__(message)
        self.path = None if path is None else Path(path)


def previous_path(path: str | os.PathLike) -> Path:
    """Where the checkpoint before ``path``'s current one is kept: ``<path>.prev``.

    Examples
    --------
    >>> previous_path("out/run.ckpt.npz").name
    'run.ckpt.npz.prev'
    """
    path = Path(path)
    return path.with_name(path.name + ".prev")


def remedy(path: Path) -> str:
    """What to do about an unusable checkpoint: start afresh, or resume from the previous one."""
    prev = previous_path(path)
    keep = (f"resume from the previous checkpoint: move {prev} to {path} and resume again"
            if prev.exists() and prev.resolve() != path.resolve() else "no previous checkpoint is kept")
    return f"start afresh with --force (Python: resume=False), or {keep}"


class CheckpointMismatch(CheckpointError):
    """The checkpoint belongs to a different problem or different settings; the message says what differs."""


def save_checkpoint(path, solver, problem_id: str | None = None) -> None:
    """Write ``solver``'s whole state to ``path`` atomically (temp file + ``os.replace``).

    The file it replaces is kept as :func:`previous_path` (``<path>.prev``).

    Parameters
    ----------
    path : str or Path
        Destination (conventionally ``*.npz``).
    solver : Hybrid or CMAES
        Any optimiser of :data:`cyclopt.optim.OPTIMISERS`.
    problem_id : str, optional
        User-supplied identity of the problem, checked on resume.
    """
    path = Path(path)
    state = solver.state_dict()
    arrays: dict[str, Any] = {k: v for k, v in state.items() if isinstance(v, np.ndarray)}
    scalars = {k: v for k, v in state.items() if not isinstance(v, np.ndarray)}
    meta = {"format": FORMAT, "version": FORMAT_VERSION, "method": solver.method,
            "fingerprint": solver.fingerprint(problem_id), "state": scalars}
    buf = io.BytesIO()
    # Not strict JSON on purpose: this string lives inside the .npz and must round-trip the solver's
    # state exactly, where ±inf is a real value (e.g. no best value yet); no browser or jq reads it.
    np.savez(buf, __meta__=np.array(json.dumps(meta)), **arrays)
    # fsync: a checkpoint is what a long run resumes from, so it must survive a power cut, not only a
    # killed process; unique: a job run twice at once (Dask) writes a temporary file of its own.
    with atomic_path(path, unique=True, fsync=True) as tmp:
        tmp.write_bytes(buf.getvalue())
        if path.exists():
            _keep_previous(path)


def _keep_previous(path: Path) -> None:
    """Make ``<path>.prev`` the current ``path`` (a hard link; a copy where links are not supported)."""
    with atomic_path(previous_path(path), unique=True) as tmp:
        try:
            os.link(path, tmp)
        except OSError:  # a file system without hard links (some network/FUSE mounts): copy instead
            shutil.copyfile(path, tmp)


def read_checkpoint(path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read ``(fingerprint, state)`` from a checkpoint file (no code is executed).

    ``state["__method__"]`` is the registry name of the optimiser that wrote it.

    Raises
    ------
    CheckpointError
        The file is damaged (truncated, emptied, bit-flipped) or not a
        checkpoint of this format and version; the message names the file and
        the remedies.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["__meta__"]))
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        # JSONDecodeError is a ValueError; "Bad CRC-32" and "File is not a zip file" are BadZipFile.
        raise CheckpointError(f"{path}: not a readable checkpoint, damaged or another file "
                              f"({type(exc).__name__}: {exc}); {remedy(path)}", path) from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{path}: format {found!r}, expected {FORMAT!r}; {remedy(path)}", path)
    if meta.get("version") != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {meta.get('version')}, this cyclopt reads "
                              f"{FORMAT_VERSION}; {remedy(path)}", path)
    try:
        state = {**meta["state"], **arrays, "__method__": meta.get("method", "hybrid")}
        return meta["fingerprint"], state
    except (KeyError, TypeError) as exc:
        raise CheckpointError(f"{path}: checkpoint metadata incomplete ({exc}); {remedy(path)}", path) from exc


def differences(found: dict, expect: dict, prefix: str = "") -> list[str]:
    """Each difference between a checkpoint's fingerprint ``found`` and this run's ``expect``, one line each."""
    out = []
    for key in sorted(set(found) | set(expect)):
        a, b = found.get(key, "<missing>"), expect.get(key, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, prefix + key + ".")
        elif a != b:
            out.append(f"{prefix}{key}: checkpoint has {a!r}, this run has {b!r}")
    return out
