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


# ------------------------------------------------------------------ the CLI, end to end
TINY = """
baseline = false
tension_min_N = 1.0
tension_max_N = 60.0
[task]
source = "synthetic-esd"
seed = 3
duration_s = 20.0
max_samples = 60
[[cases]]
name = "single curvature, 70 mm"
curvature = "single"
bowel_diameter_mm = 70.0
[instruments.left]
loads = "measured"
[workspace]
step_mm = 5.0
[standard]
l_att_mm = [20.0, 40.0]
l_entry_mm = [40.0, 60.0]
[optimiser]
max_evals = 100000
swarm_size = 12
workers = 2
checkpoint_every = 1
"""


def _absolute_pythonpath() -> str:
    """``PYTHONPATH`` with absolute entries (the tests run with ``PYTHONPATH=src``; the CLI runs elsewhere)."""
    import cyclopt

    src = os.path.dirname(os.path.dirname(os.path.abspath(cyclopt.__file__)))
    rest = [os.path.abspath(p) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return os.pathsep.join([src, *rest])


@pytest.mark.slow
def test_cli_sigterm_exits_143_with_the_resume_hint_and_leaves_no_worker(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=_absolute_pythonpath())  # this checkout's src
    proc = subprocess.Popen([sys.executable, "-m", "cyclopt.cli", "run", "--quick", "--config", str(cfg), "--out",
                             str(out), "--no-report"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    ckpt = out / "checkpoints" / "left-single-curvature-70-mm.ckpt"
    _wait_for(lambda: ckpt.exists() or proc.poll() is not None, timeout=300, what="the first checkpoint")
    assert proc.poll() is None, proc.communicate()[0]
    family = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    assert len(family) >= 2  # the two pool workers (and the resource tracker)
    proc.send_signal(signal.SIGTERM)  # what a scheduler or a container stop sends, to the main process only
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 143, text  # the CLI's code for SIGTERM; before: -15, no hint, workers left running
    assert "--resume" in text and "Traceback" not in text
    _wait_for(lambda: all(_gone(p) for p in family), timeout=15, what="the workers to exit")
    # A damaged checkpoint: exit 2, the file and the way out named, no traceback.
    ckpt.write_bytes(ckpt.read_bytes()[:64])
    r = subprocess.run([sys.executable, "-m", "cyclopt.cli", "run", "--quick", "--config", str(cfg), "--out",
                        str(out), "--no-report", "--resume"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 2, r.stdout + r.stderr
    assert str(ckpt) in r.stderr and "--force" in r.stderr and "Traceback" not in r.stderr


def test_a_handler_installed_before_decides_first():
    """The CLI installs its own SIGTERM handler (to exit 143); minimize's guard calls it, deferring still works."""
    seen = []

    class Mine(KeyboardInterrupt):
        pass

    def cli_handler(signum, frame):
        seen.append(signum)
        raise Mine

    old = signal.signal(signal.SIGTERM, cli_handler)
    try:
        with interrupt_signals() as guard:
            with pytest.raises(Mine):
                with guard.deferred():
                    os.kill(os.getpid(), signal.SIGTERM)
                    time.sleep(0.05)
                    assert seen == []  # not yet: the block runs to its end
            assert seen == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is cli_handler
    finally:
        signal.signal(signal.SIGTERM, old)
