"""Atomic file writes: write to a temporary name in the same folder, then rename.

An interrupted write leaves the old file (or none), never a half-written one.

Examples
--------
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
>>> _ = atomic_write_text(p, "hello")
>>> p.read_text()
'hello'
"""

from __future__ import annotations

import errno
import os
import secrets
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "DiskFullError"]

#: The errors of a write that ran out of room: no space, a file-size limit (``ulimit -f``), a quota.
_FULL = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT}


class DiskFullError(OSError):
    """A file could not be written for lack of room; the message names the file and the space needed."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def _full(path: Path, tmp: Path, exc: OSError, needed: int | None) -> DiskFullError:
    try:
        written = tmp.stat().st_size
    except OSError:
        written = 0
    try:
        free = f"{shutil.disk_usage(path.parent).free} bytes free there"
    except OSError:
        free = "free space unknown"
    need = f"{needed} bytes needed" if needed is not None else f"more than the {written} bytes written needed"
    err = DiskFullError(f"{path}: cannot write it, {os.strerror(exc.errno or 0).lower()} ({need}, {free}); "
                        "free some space (or raise the file-size limit) and run again: the previous file, "
                        "if any, is left as it was")
    err.errno, err.filename = exc.errno, str(path)  # one-argument OSError: str() is the message alone
    return err


@contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str = "", needed: int | None = None, unique: bool = False,
                fsync: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success it is renamed to ``path``.

    ``suffix`` is appended to the temporary name for writers that choose the
    format by extension (e.g. ``".npz"``, ``".png"``). On an exception the
    temporary file is removed and the exception propagates; a write that ran out of
    room (ENOSPC, EFBIG, EDQUOT) becomes a :class:`DiskFullError` naming ``path`` and
    the space needed (``needed`` bytes when the caller knows it).

    ``unique``: a temporary name of its own (the PID and a random part) instead of the fixed
    ``.NAME.tmp``, for writers that may race on one ``path`` (a Dask job run twice at once, on a
    worker thought lost): each renames a whole file of its own, so a reader sees one or the other,
    never half of one. ``fsync``: the temporary file's data is on disk before the rename (a
    checkpoint that must survive a power cut, not only a killed process).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tag = f".{os.getpid()}.{secrets.token_hex(4)}" if unique else ""
    tmp = path.with_name(f".{path.name}{tag}.tmp{suffix}")
    try:
        yield tmp
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if exc.errno in _FULL and not isinstance(exc, DiskFullError):
            err = _full(path, tmp, exc, needed)
            tmp.unlink(missing_ok=True)
            raise err from None
        tmp.unlink(missing_ok=True)
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike, text: str, *, newline: str | None = None,
                      encoding: str = "utf-8", unique: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path. ``unique``: as :func:`atomic_path`'s."""
    with atomic_path(path, needed=len(text.encode(encoding, "replace")), unique=unique) as tmp:
        with open(tmp, "w", encoding=encoding, newline=newline) as fh:
            fh.write(text)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, unique: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path. ``unique``: as :func:`atomic_path`'s."""
    with atomic_path(path, needed=len(data), unique=unique) as tmp:
        tmp.write_bytes(data)
    return Path(path)
