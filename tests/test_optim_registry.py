"""The optimiser registry and the one driver: every method, same seed same result, exact resume
after SIGKILL, damaged checkpoints named with their remedy, mostly-failed runs not a success."""

import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from cyclopt.optim import (OPTIMISERS, CheckpointError, CMAES, CMAOptions, Hybrid, HybridOptions, get_optimiser,
                           load_checkpoint, minimize, previous_path)
from cyclopt.optim.testfunctions import rastrigin

BOUNDS = [(-5.12, 5.12)] * 4
METHODS = sorted(OPTIMISERS)


def assert_same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit and a.stop == b.stop
    assert a.n_failed == b.n_failed
    for k in a.history:
        np.testing.assert_array_equal(a.history[k], b.history[k])


def test_registry_lists_both_methods_with_their_options():
    assert METHODS == ["cma-es", "hybrid"]
    assert OPTIMISERS["hybrid"].solver is Hybrid and OPTIMISERS["hybrid"].options is HybridOptions
    assert OPTIMISERS["cma-es"].solver is CMAES and OPTIMISERS["cma-es"].options is CMAOptions
    with pytest.raises(ValueError, match="unknown optimiser method 'nelder-mead'; known: cma-es, hybrid"):
        get_optimiser("nelder-mead")
    with pytest.raises(ValueError, match="unknown optimiser"):
        minimize(rastrigin, BOUNDS, method="cma", max_evals=10)
    with pytest.raises(TypeError, match="CMAOptions"):
        minimize(rastrigin, BOUNDS, method="cma-es", options=HybridOptions(), max_evals=10)
    with pytest.raises(TypeError):  # the registry is read-only
        OPTIMISERS["x"] = OPTIMISERS["hybrid"]


@pytest.mark.parametrize("method", METHODS)
def test_each_method_via_the_registry_same_seed_same_result(method):
    a = minimize(rastrigin, BOUNDS, method=method, rng=4, max_evals=400, vectorized=True, progress=False)
    b = minimize(rastrigin, BOUNDS, method=method, rng=4, max_evals=400, vectorized=False, progress=False)
    assert a.method == method and a.stage == ("cma-es" if method == "cma-es" else a.stage)
    assert a.nfev <= 400 and a.success
    assert_same(a, b)
    c = minimize(rastrigin, BOUNDS, method=method, rng=5, max_evals=400, vectorized=True, progress=False)
    assert not np.array_equal(a.x, c.x)
    # the same as driving the registry's ask/tell class by hand
    opt = OPTIMISERS[method].solver(BOUNDS, rng=4, max_evals=400)
    while opt.stop() is None:
        X = opt.ask()
        opt.tell(X, rastrigin(X))
    assert_same(opt.result, a)


@pytest.mark.parametrize("method", METHODS)
def test_callback_and_progress_work_alike(method, capsys):
    seen = []

    def cb(r):
        seen.append((r.nit, r.nfev))
        return r.nit == 5

    res = minimize(rastrigin, BOUNDS, method=method, rng=1, max_evals=10_000, vectorized=True, callback=cb,
                   progress=True, progress_desc="demo")
    assert res.stop == "callback" and res.nit == 5 and [s[0] for s in seen] == [1, 2, 3, 4, 5]
    assert "demo" in capsys.readouterr().err


CHILD = textwrap.dedent(
    """
    import sys, time
    from cyclopt.optim import minimize
    from cyclopt.optim.testfunctions import rastrigin

    def slow(x):
        time.sleep(0.002)
        return rastrigin(x)

    res = minimize(slow, [(-5.12, 5.12)] * 4, method=sys.argv[2], rng=21, max_evals=1200, problem_id="kill",
                   checkpoint=sys.argv[1], checkpoint_every=1, resume=True, progress=False)
    print(res.nfev)
    """
)


@pytest.mark.parametrize("method", METHODS)
def test_sigkill_mid_run_then_resume_gives_the_uninterrupted_result(tmp_path, method):
    kw = dict(method=method, rng=21, max_evals=1200, problem_id="kill", progress=False)
    ref = minimize(rastrigin, BOUNDS, **kw)
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    ckpt = tmp_path / "run.ckpt.npz"
    for _attempt in range(2):  # kill, resume in a new process, kill again
        proc = subprocess.Popen([sys.executable, str(script), str(ckpt), method], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        start = ckpt.stat().st_mtime_ns if ckpt.exists() else None
        t0 = time.monotonic()
        while (not ckpt.exists() or ckpt.stat().st_mtime_ns == start) and time.monotonic() - t0 < 60:
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == -signal.SIGKILL, err.decode()
        saved = load_checkpoint(ckpt)
        assert 0 < saved.nfev < 1200 and saved.method == method, "the child was not killed mid-run"
    res = minimize(rastrigin, BOUNDS, checkpoint=ckpt, resume=True, **kw)
    assert_same(res, ref)


# ------------------------------------------------------------ damaged checkpoints
def _damage(path, how):
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "emptied":
        path.write_bytes(b"")
    elif how == "bit-flipped":  # one bit inside the stored data: the zip CRC catches it
        i = len(data) // 3
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:])
    elif how == "bad-json":  # a well-formed zip whose metadata is not JSON
        np.savez(path, __meta__=np.array("{not json"))


@pytest.mark.parametrize("how", ["truncated", "emptied", "bit-flipped", "bad-json"])
def test_damaged_checkpoint_is_a_named_error_with_the_remedy_and_the_previous_is_kept(tmp_path, how):
    ck = tmp_path / "run.ckpt.npz"
    kw = dict(rng=2, max_evals=300, swarm_size=10, progress=False, checkpoint=ck, checkpoint_every=1)
    def stop_at_6(r):
        if r.nit == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        minimize(rastrigin, BOUNDS, callback=stop_at_6, **kw)
    prev = previous_path(ck)
    assert prev.exists() and 5 <= load_checkpoint(prev).nit <= load_checkpoint(ck).nit  # the one before is kept
    _damage(ck, how)
    with pytest.raises(CheckpointError) as e:
        minimize(rastrigin, BOUNDS, resume=True, **kw)
    msg = str(e.value)
    assert str(ck) in msg and "--force" in msg and f"move {prev} to {ck}" in msg
    assert e.value.path == ck
    # the way out the message gives: the previous checkpoint resumes, to the uninterrupted result
    prev.replace(ck)
    res = minimize(rastrigin, BOUNDS, resume=True, **kw)
    assert_same(res, minimize(rastrigin, BOUNDS, **{**kw, "checkpoint": None}))


def test_damaged_cma_log_is_a_checkpoint_error(tmp_path):
    ck = tmp_path / "c.npz"
    minimize(rastrigin, BOUNDS, method="cma-es", rng=1, max_evals=200, checkpoint=ck, progress=False)
    with np.load(ck, allow_pickle=False) as z:
        parts = {k: z[k] for k in z.files}
    parts["told_u"] = parts["told_u"].copy()
    parts["told_u"][3, 1] += 1e-9  # the replay no longer reproduces the run
    np.savez(ck, **parts)
    with pytest.raises(CheckpointError, match="diverged at generation 1"):
        minimize(rastrigin, BOUNDS, method="cma-es", rng=1, max_evals=200, checkpoint=ck, resume=True)


# -------------------------------------------------------------- failing objectives
def _mostly_fails(X):
    X = np.atleast_2d(X)
    f = rastrigin(X)
    scattered = np.mod(np.sum(X, axis=1) * 1e4, 1.0) < 0.9  # fails on ~90 % of points, everywhere
    return np.where(scattered, np.nan, f)


@pytest.mark.parametrize("method", METHODS)
def test_a_run_whose_evaluations_mostly_failed_is_not_a_success(method, caplog):
    big = {"popsize": 24} if method == "cma-es" else {}  # so that the first batch has a finite value
    res = minimize(_mostly_fails, BOUNDS, method=method, rng=1, max_evals=600, vectorized=True, progress=False, **big)
    assert res.n_failed > 0.5 * res.nfev
    assert not res.success
    assert "evaluations failed" in res.message and "not trustworthy" in res.message
    assert any("evaluations failed" in r.getMessage() for r in caplog.records)
    # below the limit it is a success (and the limit is a parameter)
    ok = minimize(_mostly_fails, BOUNDS, method=method, rng=1, max_evals=600, vectorized=True, progress=False,
                  failure_limit=1.0, **big)
    assert ok.success and ok.n_failed == res.n_failed


def test_checkpoint_written_before_the_registry_loads_as_hybrid(tmp_path):
    import json

    ck = tmp_path / "old.npz"
    kw = dict(rng=3, max_evals=200, swarm_size=10, progress=False)
    ref = minimize(rastrigin, BOUNDS, **kw)
    def interrupt_at_4(r):
        if r.nit == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        minimize(rastrigin, BOUNDS, checkpoint=ck, callback=interrupt_at_4, **kw)
    with np.load(ck, allow_pickle=False) as z:
        parts = {k: z[k] for k in z.files}
    meta = json.loads(str(parts["__meta__"]))
    del meta["method"]  # the format as version 1 wrote it before the registry
    parts["__meta__"] = np.array(json.dumps(meta))
    np.savez(ck, **parts)
    assert load_checkpoint(ck).method == "hybrid"
    assert_same(minimize(rastrigin, BOUNDS, checkpoint=ck, resume=True, **kw), ref)
