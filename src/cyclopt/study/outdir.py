"""The output folder of a run: refuse to overwrite results, atomic writes.

Every file is written to a temporary name in the same folder and renamed, so
an interrupted run never leaves a half-written file behind. Checkpoints live
in ``out/checkpoints/`` and are what ``--resume`` continues from.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .._atomic import atomic_write_text

__all__ = ["OutDirError", "prepare_out_dir", "atomic_write_text", "atomic_write_json", "RESULTS_NAME",
           "LOCK_NAME", "MANIFEST_NAME", "run_lock", "read_manifest", "write_manifest"]

RESULTS_NAME = "results.json"
#: One live run per folder: holds the PID, host and command of the run that uses it.
LOCK_NAME = ".cyclopt.lock"
#: What was run into the folder (verb, preset, configuration file, executor, the resume command, finished).
MANIFEST_NAME = "run.json"


class OutDirError(RuntimeError):
    """The output folder cannot be used as asked (e.g. it holds results already)."""


def prepare_out_dir(out: str | os.PathLike, *, resume: bool = False, force: bool = False) -> Path:
    """Make ``out`` ready for a run.

    - empty or missing: created;
    - holds results or checkpoints: refused unless ``force`` (everything of a
      previous run is removed: results, designs, figures, checkpoints) or
      ``resume`` (checkpoints and finished cases are kept and continued).
    """
    out = Path(out)
    check_not_locked(out)
    if resume and force:
        raise OutDirError("--resume and --force exclude each other: resume continues a run, force starts afresh")
    ckpt = out / "checkpoints"
    has_results = (out / RESULTS_NAME).exists()
    has_ckpt = ckpt.is_dir() and any(ckpt.iterdir())
    if (has_results or has_ckpt) and not (resume or force):
        what = "results" if has_results else "checkpoints of an interrupted run"
        raise OutDirError(
            f"{out} already holds {what}; use --resume to continue it or --force to start afresh "
            "(which deletes the previous results)"
        )
    if force:
        for name in (RESULTS_NAME, "report.html", "config.resolved.toml", MANIFEST_NAME):
            (out / name).unlink(missing_ok=True)
        for name in ("checkpoints", "designs", "figures", "recording", "export"):
            shutil.rmtree(out / name, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    ckpt.mkdir(exist_ok=True)
    return out


def atomic_write_json(path: str | os.PathLike, data: Any) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


# ------------------------------------------------------------------ lock
def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _holder(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def check_not_locked(out: Path) -> None:
    """Raise OutDirError if a live run holds ``out`` (a stale lock of a dead process is left for the taker)."""
    h = _holder(out / LOCK_NAME)
    if h and h.get("host") == socket.gethostname() and h.get("pid") != os.getpid() and _alive(int(h.get("pid", 0))):
        raise OutDirError(f"{out} is in use by a live run (PID {h['pid']}: {h.get('command', '?')}); "
                          "wait for it to finish, or stop it (Ctrl-C keeps its checkpoints) and --resume")


@contextmanager
def run_lock(out: str | os.PathLike, command: str | None = None) -> Iterator[Path]:
    """Hold ``out/.cyclopt.lock`` for the duration of a run.

    A second run or resume into the same folder is refused with the holder's PID
    and command while the holder lives; a lock left by a dead process (kill -9,
    a crash) is taken over, with a line on stderr saying so.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    me = {"pid": os.getpid(), "host": socket.gethostname(), "command": command or " ".join(sys.argv)}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            h = _holder(path)
            if h and h.get("host") == socket.gethostname() and _alive(int(h.get("pid", 0))) \
                    and h.get("pid") != os.getpid():
                raise OutDirError(f"{out} is in use by a live run (PID {h['pid']}: {h.get('command', '?')}); "
                                  "wait for it to finish, or stop it (Ctrl-C keeps its checkpoints) and --resume") \
                    from None
            print(f"note: {path}: taking over the lock of a run that is gone "
                  f"(PID {h.get('pid') if h else '?'})", file=sys.stderr)
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    try:
        yield path
    finally:
        h = _holder(path)
        if h is not None and h.get("pid") == os.getpid():
            path.unlink(missing_ok=True)


# -------------------------------------------------------------- manifest
def read_manifest(out: str | os.PathLike) -> dict | None:
    """``out/run.json`` (what was run there), or None if the folder has none."""
    path = Path(out) / MANIFEST_NAME
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise OutDirError(f"{path}: damaged ({exc}); start afresh with --force") from None


def write_manifest(out: str | os.PathLike, **fields: Any) -> Path:
    """Merge ``fields`` into ``out/run.json`` (atomically)."""
    data = read_manifest(out) or {}
    data.update(fields)
    return atomic_write_json(Path(out) / MANIFEST_NAME, data)
