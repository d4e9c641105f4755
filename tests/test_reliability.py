"""Reliability: the run lock under a race, strict JSON, named errors on every failure path (issue 29, 24.4)."""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
from pathlib import Path



# -------------------------------------------------------------------------- lock
def _racer(out: str, barrier, held, errors, rounds: int) -> None:
    from cyclopt.study.outdir import OutDirError, run_lock

    sys.stderr = open(os.devnull, "w")  # the takeover notes of a racer are not the test's output
    for _ in range(rounds):
        barrier.wait()
        try:
            with run_lock(out, "racer"):
                with held.get_lock():
                    held.value += 1
                barrier.wait()  # every racer has tried before the holder lets go
        except OutDirError:
            barrier.wait()
        except Exception as exc:  # anything else is a failure of the lock, reported to the test
            errors.put(repr(exc))
            barrier.wait()
        barrier.wait()  # the holder has let go; the parent reads the count of this round
        barrier.wait()  # ... and has reset it


def test_many_processes_racing_for_the_lock_give_exactly_one_holder_per_round(tmp_path):
    ctx = mp.get_context("fork")
    n, rounds = 6, 25
    barrier = ctx.Barrier(n + 1, timeout=60)
    held = ctx.Value("i", 0)
    errors = ctx.Queue()
    out = str(tmp_path / "out")
    procs = [ctx.Process(target=_racer, args=(out, barrier, held, errors, rounds)) for _ in range(n)]
    for p in procs:
        p.start()
    counts = []
    try:
        for _ in range(rounds):
            barrier.wait()  # start together
            barrier.wait()  # all have tried
            barrier.wait()  # holders released
            counts.append(held.value)
            held.value = 0
            barrier.wait()
    finally:
        for p in procs:
            p.join(timeout=60)
            if p.is_alive():
                p.kill()
    errs = []
    while not errors.empty():
        errs.append(errors.get())
    assert not errs, errs
    assert counts == [1] * rounds, counts
    assert not (Path(out) / ".cyclopt.lock").exists()
