"""Checkpoint and resume: exact continuation, SIGKILL of a real process, Ctrl-C, refusal."""

import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from cyclopt.optim import CheckpointError, CheckpointMismatch, Hybrid, load_checkpoint, minimize, save_checkpoint
from cyclopt.optim.testfunctions import rastrigin

BOUNDS = [(-5.12, 5.12)] * 4
KW = dict(rng=21, max_evals=1500, swarm_size=12, problem_id="kill-test")


def assert_same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit and a.stop == b.stop
    assert a.n_failed == b.n_failed
    for k in a.history:
        np.testing.assert_array_equal(a.history[k], b.history[k])


def test_state_dict_round_trip_at_every_step_continues_exactly(tmp_path):
    ref = Hybrid(BOUNDS, rng=3, max_evals=700, swarm_size=10)
    while ref.stop() is None:
        X = ref.ask()
        ref.tell(X, rastrigin(X))
    opt = Hybrid(BOUNDS, rng=3, max_evals=700, swarm_size=10)
    path = tmp_path / "c.npz"
    phases = set()
    while opt.stop() is None:
        save_checkpoint(path, opt, "p")  # between any tell and ask, in either phase and stage
        opt = load_checkpoint(path, expect=opt.fingerprint("p"))
        phases.add((opt.phase, opt.stage))
        X = opt.ask()
        opt.tell(X, rastrigin(X))
    assert {("swarm", "pswarm"), ("poll", "pswarm"), ("swarm", "pfo")} <= phases
    assert_same(opt.result, ref.result)


CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from cyclopt.optim import minimize
    from cyclopt.optim.testfunctions import rastrigin

    def slow(x):
        time.sleep(0.002)
        return rastrigin(x)

    res = minimize(slow, [(-5.12, 5.12)] * 4, rng=21, max_evals=1500, swarm_size=12, problem_id="kill-test",
                   checkpoint=sys.argv[1], checkpoint_every=1, resume=True)
    print(res.nfev)
    """
)


def test_sigkill_mid_run_then_resume_gives_the_uninterrupted_result(tmp_path):
    ref = minimize(rastrigin, BOUNDS, **KW)
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    ckpt = tmp_path / "run.ckpt.npz"
    rng = np.random.default_rng()
    for _attempt in range(2):  # kill, resume in a new process, kill again
        proc = subprocess.Popen([sys.executable, str(script), str(ckpt)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        start = ckpt.stat().st_mtime_ns if ckpt.exists() else None
        t0 = time.monotonic()
        while (not ckpt.exists() or ckpt.stat().st_mtime_ns == start) and time.monotonic() - t0 < 60:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 0.4))
        proc.send_signal(signal.SIGKILL)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == -signal.SIGKILL, err.decode()
        nfev_at_kill = load_checkpoint(ckpt).nfev
        assert 0 < nfev_at_kill < KW["max_evals"], "the child was not killed mid-run"
    res = minimize(rastrigin, BOUNDS, checkpoint=ckpt, resume=True, **KW)
    assert_same(res, ref)
    # resuming a finished run returns the same result at once
    assert_same(minimize(rastrigin, BOUNDS, checkpoint=ckpt, resume=True, **KW), ref)


def test_ctrl_c_writes_checkpoint_and_resume_is_exact(tmp_path):
    ref = minimize(rastrigin, BOUNDS, **KW)
    calls = {"n": 0}

    def interrupted(x):
        calls["n"] += 1
        if calls["n"] == 777:
            raise KeyboardInterrupt
        return rastrigin(x)

    ckpt = tmp_path / "c.npz"
    with pytest.raises(KeyboardInterrupt):
        minimize(interrupted, BOUNDS, checkpoint=ckpt, checkpoint_every=1000, **KW)
    saved = load_checkpoint(ckpt)
    assert 0 < saved.nfev < 777
    res = minimize(rastrigin, BOUNDS, checkpoint=ckpt, resume=True, **KW)
    assert_same(res, ref)


def test_checkpoint_of_another_problem_is_refused_with_what_differs(tmp_path):
    ckpt = tmp_path / "c.npz"
    minimize(rastrigin, BOUNDS, checkpoint=ckpt, **{**KW, "max_evals": 100})
    with pytest.raises(CheckpointMismatch) as e:
        minimize(rastrigin, [(-5.12, 5.12)] * 3 + [(-1, 1)], checkpoint=ckpt, resume=True,
                 **{**KW, "max_evals": 100, "pfo": False, "problem_id": "other"})
    msg = str(e.value)
    assert "lower" in msg and "upper" in msg and "options.pfo" in msg and "problem_id" in msg
    assert "max_evals" not in msg and "dimension" not in msg


def test_not_a_checkpoint(tmp_path):
    p = tmp_path / "junk.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(p)
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path / "other.npz")


def test_resume_without_file_starts_fresh_and_resume_needs_path(tmp_path):
    ref = minimize(rastrigin, BOUNDS, **{**KW, "max_evals": 300})
    res = minimize(rastrigin, BOUNDS, checkpoint=tmp_path / "new.npz", resume=True, **{**KW, "max_evals": 300})
    assert_same(res, ref)
    assert (tmp_path / "new.npz").exists()
    with pytest.raises(ValueError, match="checkpoint path"):
        minimize(rastrigin, BOUNDS, resume=True, max_evals=10)


def test_checkpoint_interval_spaces_periodic_checkpoints_and_changes_no_result(tmp_path, monkeypatch):
    import importlib

    minimize_module = importlib.import_module("cyclopt.optim.minimize")

    saves = []
    real = minimize_module.save_checkpoint
    monkeypatch.setattr(minimize_module, "save_checkpoint", lambda *a, **k: (saves.append(1), real(*a, **k))[1])
    every = minimize(rastrigin, BOUNDS, checkpoint=tmp_path / "a.npz", checkpoint_every=1, **KW)
    n_every = len(saves)
    saves.clear()
    spaced = minimize(rastrigin, BOUNDS, checkpoint=tmp_path / "b.npz", checkpoint_every=1,
                      checkpoint_interval=3600.0, **KW)
    assert len(saves) == 1 < n_every  # only the final one
    assert_same(spaced, every)
    with pytest.raises(ValueError, match="checkpoint_interval"):
        minimize(rastrigin, BOUNDS, checkpoint_interval=-1.0, **KW)
