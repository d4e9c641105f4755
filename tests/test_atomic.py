"""cyclopt._atomic: one atomic writer; its unique mode for writers that race on one file."""

from __future__ import annotations

import threading

import pytest

from cyclopt._atomic import atomic_path, atomic_write_bytes


def _two_writers(path, unique: bool):
    """Two writers of ``path`` at once (threads of one process, so one PID): both are half-way through
    their temporary files at the same moment, then both finish and rename. Returns what each read
    back, whether ``path`` existed while both were half-way, their temporary paths, and any error."""
    payloads = {"a": b"a" * 200_000, "b": b"b" * 300_000}
    halfway: list[bool] = []
    barrier = threading.Barrier(2, action=lambda: halfway.append(path.exists()))
    tmps, read, errors = {}, {}, {}

    def write(key):
        data = payloads[key]
        try:
            with atomic_path(path, unique=unique) as tmp:
                tmps[key] = tmp
                with open(tmp, "wb") as fh:
                    fh.write(data[: len(data) // 2])
                    fh.flush()
                    barrier.wait(timeout=60)  # a failure bound only: both threads reach it at once
                    fh.write(data[len(data) // 2:])
                barrier.wait(timeout=60)
            read[key] = path.read_bytes()
        except Exception as exc:  # noqa: BLE001 (the test reports it)
            errors[key] = exc
            barrier.abort()

    threads = [threading.Thread(target=write, args=(k,)) for k in payloads]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return payloads, read, halfway, tmps, errors


def test_two_writers_at_once_each_rename_a_whole_file(tmp_path):
    path = tmp_path / "job.result.pkl"
    payloads, read, halfway, tmps, errors = _two_writers(path, unique=True)
    assert not errors
    assert halfway == [False, False]  # nobody sees the file while both are written, nor before a rename
    assert tmps["a"] != tmps["b"] and all(p.name.startswith(".job.result.pkl.") for p in tmps.values())
    assert set(read) == {"a", "b"} and all(r in payloads.values() for r in read.values())  # whole files only
    assert path.read_bytes() in payloads.values()
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left


def test_the_fixed_temporary_name_is_shared_by_two_writers(tmp_path):
    # why unique= exists: with the fixed .NAME.tmp both writers write one file (so the check above could fail)
    path = tmp_path / "job.result.pkl"
    payloads, read, _, tmps, errors = _two_writers(path, unique=False)
    assert tmps["a"] == tmps["b"]
    assert errors or any(r not in payloads.values() for r in read.values())


def test_fsync_and_unique_write_the_data(tmp_path):
    path = tmp_path / "sub" / "c.bin"
    with atomic_path(path, unique=True, fsync=True) as tmp:
        tmp.write_bytes(b"xyz")
    assert path.read_bytes() == b"xyz"
    atomic_write_bytes(path, b"second", unique=True)
    assert path.read_bytes() == b"second" and [p.name for p in path.parent.iterdir()] == ["c.bin"]


def test_a_failed_unique_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "d.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(path, unique=True) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["d.txt"]
