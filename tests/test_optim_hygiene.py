"""Process hygiene: SIGTERM behaves like Ctrl-C (checkpoint, the same interruption, exact resume),
no orphaned pool workers after SIGTERM or SIGKILL of the parent, damaged checkpoints exit 2.

The runs are real subprocesses; every wait polls for the event it needs (never a fixed sleep).
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

psutil = pytest.importorskip("psutil")

from cyclopt.optim import CheckpointError, Interrupted, interrupt_signals, load_checkpoint, minimize  # noqa: E402
from cyclopt.optim.testfunctions import rastrigin  # noqa: E402

BOUNDS = [(-5.12, 5.12)] * 4

CHILD = textwrap.dedent(
    """
    import json, os, sys
    from cyclopt.optim import ProcessPool, minimize
    from cyclopt.parallel._testing import SlowRastrigin

    def main():
        ckpt, method, pids, workers = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
        pool = ProcessPool(workers) if workers else None

        def tell_pids(r):  # once running: the worker pids, for the test to watch
            if r.nit == 2:
                with open(pids + ".tmp", "w") as fh:
                    json.dump({"workers": pool.worker_pids() if pool else []}, fh)
                os.replace(pids + ".tmp", pids)

        try:
            res = minimize(SlowRastrigin(0.004), [(-5.12, 5.12)] * 4, method=method, rng=9, max_evals=4000,
                           executor=pool, checkpoint=ckpt, checkpoint_every=1000, resume=True, problem_id="term",
                           callback=tell_pids, progress=False)
        except KeyboardInterrupt as exc:  # what the study layer does: a clean exit with the resume hint
            print(f"{type(exc).__name__}: {exc}; resume with --resume", flush=True)
            sys.exit(130)
        finally:
            if pool is not None:
                pool.shutdown()
        print("finished", res.nfev)

    if __name__ == "__main__":  # spawned workers import this file too
        main()
    """
)


def _wait_for(pred, timeout=60.0, what="the event"):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = pred()
        if v:
            return v
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def _start(tmp_path, method, workers):
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    ck, pids = tmp_path / "run.ckpt.npz", tmp_path / "pids.json"
    proc = subprocess.Popen([sys.executable, str(script), str(ck), method, str(pids), str(workers)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: pids.exists() or proc.poll() is not None, what="the child to start")
    assert proc.poll() is None, proc.communicate()
    workers_pids = json.loads(pids.read_text())["workers"]
    assert len(workers_pids) == workers
    family = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]  # workers + resource tracker
    assert set(workers_pids) <= set(family)
    return proc, ck, workers_pids, family


@pytest.mark.parametrize("method, workers", [("hybrid", 2), ("cma-es", 0)])
def test_sigterm_checkpoints_raises_interrupted_and_resume_is_exact(tmp_path, method, workers):
    proc, ck, wpids, family = _start(tmp_path, method, workers)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err  # before: killed by SIGTERM (-15), no checkpoint, workers left running
    assert "Interrupted: interrupted by SIGTERM; resume with --resume" in out
    saved = load_checkpoint(ck)
    assert 0 < saved.nfev < 4000 and saved.method == method
    _wait_for(lambda: all(_gone(p) for p in family), timeout=15, what="the workers to exit")
    ref = minimize(rastrigin, BOUNDS, method=method, rng=9, max_evals=4000, problem_id="term", progress=False)
    res = minimize(rastrigin, BOUNDS, method=method, rng=9, max_evals=4000, problem_id="term", progress=False,
                   checkpoint=ck, resume=True)
    np.testing.assert_array_equal(res.x, ref.x)
    assert res.fun == ref.fun and res.nfev == ref.nfev and res.nit == ref.nit


def test_sigkill_of_the_parent_leaves_no_worker_behind(tmp_path):
    proc, ck, wpids, family = _start(tmp_path, "hybrid", 2)
    assert len(family) >= 2
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    # before: the workers and the resource tracker stayed alive (ppid 1)
    _wait_for(lambda: all(_gone(p) for p in family), timeout=15, what="the orphaned workers to exit")


def test_interrupt_signals_turns_sigterm_into_interrupted_and_defers_in_critical_sections():
    before = signal.getsignal(signal.SIGTERM)
    with interrupt_signals() as guard:
        with pytest.raises(Interrupted) as e:
            os.kill(os.getpid(), signal.SIGTERM)
            _wait_for(lambda: False, timeout=5, what="the signal")
        assert e.value.signal_name == "SIGTERM" and isinstance(e.value, KeyboardInterrupt)
        done = []
        with pytest.raises(Interrupted):
            with guard.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the signal arrives here and must wait for the block's end
                done.append(True)
        assert done == [True]
    assert signal.getsignal(signal.SIGTERM) is before


def test_damaged_checkpoint_exits_2_with_the_file_named(tmp_path):
    import typer

    from cyclopt.commands._errors import study_errors

    ck = tmp_path / "run.ckpt.npz"
    minimize(rastrigin, BOUNDS, rng=1, max_evals=200, checkpoint=ck, progress=False)
    ck.write_bytes(ck.read_bytes()[:100])
    with pytest.raises(typer.Exit) as e:
        with study_errors("cyclopt run --resume --out x"):
            minimize(rastrigin, BOUNDS, rng=1, max_evals=200, checkpoint=ck, resume=True)
    assert e.value.exit_code == 2
    with pytest.raises(CheckpointError, match="run.ckpt.npz: not a readable checkpoint"):
        minimize(rastrigin, BOUNDS, rng=1, max_evals=200, checkpoint=ck, resume=True)
