"""The output folder of a run: refuse to overwrite results, atomic writes, keep what matters.

Every file is written to a temporary name in the same folder and renamed, so
an interrupted run never leaves a half-written file behind. Checkpoints live
in ``out/checkpoints/`` and are what ``--resume`` continues from; a run that
finishes removes them once its results and report are written, unless asked
to keep them (:class:`Keep`, :func:`finish_out_dir`). An interrupted or failed
run keeps them.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import socket
import sys
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterator

from .. import _json as strict_json
from .._atomic import atomic_write_text
from .._json import read_finished

__all__ = ["OutDirError", "prepare_out_dir", "atomic_write_text", "atomic_write_json", "RESULTS_NAME",
           "LOCK_NAME", "MANIFEST_NAME", "run_lock", "read_manifest", "write_manifest", "read_finished", "Keep",
           "finish_out_dir", "finished_case"]

RESULTS_NAME = "results.json"
#: What a run writes beside results.json (cyclopt.report.schema: the arrays, the --pretty-results copy).
RESULTS_EXTRA = ("results.npz", "results.pretty.json")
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
        for name in (RESULTS_NAME, *RESULTS_EXTRA, "report.html", "config.resolved.toml", MANIFEST_NAME):
            (out / name).unlink(missing_ok=True)
        for name in ("checkpoints", "designs", "figures", "recording", "export"):
            shutil.rmtree(out / name, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    ckpt.mkdir(exist_ok=True)
    return out


def atomic_write_json(path: str | os.PathLike, data: Any) -> Path:
    return atomic_write_text(path, strict_json.dumps(data, indent=1) + "\n")


def finished_case(out: str | os.PathLike, slug: str, label: str, *, resume: bool,
                  echo) -> tuple[Path, dict | None]:
    """A job's finished result: ``(out/checkpoints/<slug>.case.json, what it holds)``.

    What it holds is returned only on ``resume`` (the job then says "finished earlier, kept" through
    ``echo`` and is not run again); otherwise, or when there is none (or it is damaged,
    :func:`cyclopt._json.read_finished`), None: the job runs and writes its result to that path.
    ``out/checkpoints/`` is created if missing.
    """
    ckpt = Path(out) / "checkpoints"
    ckpt.mkdir(parents=True, exist_ok=True)
    done = ckpt / f"{slug}.case.json"
    kept = read_finished(done, echo) if resume else None
    if kept is not None:
        echo(f"{label}: finished earlier, kept ({done.name})")
    return done, kept


# ------------------------------------------------------- what a finished run keeps
@dataclass(frozen=True)
class Keep:
    """What a finished run keeps in ``out/`` beyond its results (the ``--keep-*`` and ``--pretty-results`` flags).

    Stored in ``run.json`` (key ``keep``), so a resumed run keeps what the run it continues asked for
    (:meth:`resumed`).
    """

    #: ``out/checkpoints/`` (removed by default once results.json and the report are written).
    checkpoints: bool = False
    #: A synthetic recording's Motive and ATI files in ``out/recording/`` (regenerable from its seed, so by
    #: default written to a temporary folder only; a recording read from files is never copied into out/).
    recording: bool = False
    #: ``results.pretty.json``: the results indented, arrays inline, beside the compact results.json.
    pretty_results: bool = False

    def as_dict(self) -> dict[str, bool]:
        return asdict(self)

    def resumed(self, manifest: dict | None) -> "Keep":
        """This, or'ed with what the run being resumed asked for (its ``run.json``)."""
        prev = (manifest or {}).get("keep")
        if not isinstance(prev, dict):
            return self
        return Keep(**{k: bool(v or prev.get(k, False)) for k, v in self.as_dict().items()})


def finish_out_dir(out: str | os.PathLike, keep: Keep, echo=None) -> None:
    """After a run finished (results.json and the report written, ``run.json`` says finished): remove
    ``out/checkpoints/`` unless ``keep.checkpoints``. A crash before this leaves a finished run whose
    checkpoints are still there, which ``--resume`` handles as a finished run."""
    ckpt = Path(out) / "checkpoints"
    if keep.checkpoints or not ckpt.is_dir():
        return
    shutil.rmtree(ckpt)
    if echo is not None:
        echo(f"removed {ckpt} (the run finished; --keep-checkpoints keeps them)")


# ------------------------------------------------------------------ lock
def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _holder(path: Path) -> dict | None:
    try:
        h = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return h if isinstance(h, dict) else None


def _pid(h: dict | None) -> int:
    try:
        return int((h or {}).get("pid", 0))
    except (TypeError, ValueError):
        return 0


def _in_use(out: Path, h: dict | None) -> OutDirError:
    who = f"PID {h.get('pid')}: {h.get('command', '?')}" if h else "a process that has not yet written its PID"
    return OutDirError(f"{out} is in use by a live run ({who}); "
                       "wait for it to finish, or stop it (Ctrl-C keeps its checkpoints) and --resume")


def _legacy_holder_alive(h: dict | None) -> bool:
    """A holder named in the file that lives on this host (and is not us) although no OS lock is held.

    A lock file written by a version of cyclopt without the OS lock, or a reused PID: the holder is
    not *provably* gone, so the folder is refused rather than taken over.
    """
    if h is None:
        return False
    return h.get("host") == socket.gethostname() and _pid(h) != os.getpid() and _alive(_pid(h))


#: Lock files this process holds (path → open descriptor carrying the ``flock``).
_HELD: dict[Path, int] = {}


def _try_flock(path: Path) -> int | None:
    """An open descriptor of ``path`` holding its exclusive ``flock``, or None if another holds it.

    The descriptor is checked to still name the file at ``path`` (a holder that finished unlinks the
    file while holding the lock; a descriptor of the unlinked file proves nothing), else it retries.
    """
    while True:
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the file was replaced or removed under us: lock the one that is there now


def check_not_locked(out: Path) -> None:
    """Raise OutDirError if a live run holds ``out`` (a stale lock of a dead process is left for the taker)."""
    path = Path(out) / LOCK_NAME
    if path.resolve() in _HELD or not path.exists():
        return
    h = _holder(path)
    fd = _try_flock(path)
    if fd is None:
        raise _in_use(Path(out), h)
    try:
        if _legacy_holder_alive(h):
            raise _in_use(Path(out), h)
    finally:
        os.close(fd)


@contextmanager
def run_lock(out: str | os.PathLike, command: str | None = None) -> Iterator[Path]:
    """Hold ``out/.cyclopt.lock`` for the duration of a run.

    The lock is an OS lock (``fcntl.flock``, exclusive) on that file, held on an open descriptor for
    the run's life, so two processes entering at the same moment cannot both hold it, and the OS
    releases it when the holder dies however it dies. The file also names the holder (PID, host,
    command) for the message that refuses a second run or resume into the same folder. A lock file
    whose OS lock is free belongs to a holder that is gone (kill -9, a crash) and is taken over, with
    a line on stderr saying so -- unless it names a live process on this host (a lock of an older
    cyclopt, or a reused PID: not provably gone, so refused).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    key = path.resolve()
    if key in _HELD:
        raise OutDirError(f"{out}: this process holds its lock already (a run inside a run)")
    me = {"pid": os.getpid(), "host": socket.gethostname(), "command": command or " ".join(sys.argv)}
    fd = _try_flock(path)
    if fd is None:
        raise _in_use(out, _holder(path))
    try:
        h = _holder(path)
        if _legacy_holder_alive(h):
            raise _in_use(out, h)
        if h is not None:
            print(f"note: {path}: taking over the lock of a run that is gone (PID {h.get('pid', '?')})",
                  file=sys.stderr)
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
    except BaseException:
        os.close(fd)
        raise
    _HELD[key] = fd
    try:
        yield path
    finally:
        # Unlinked while still locked, so nobody can lock this file after us (see _try_flock).
        _HELD.pop(key, None)
        try:
            path.unlink(missing_ok=True)
        finally:
            os.close(fd)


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
