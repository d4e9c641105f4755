"""Dask executor, executor specs and the case matrix, on real clusters on 127.0.0.1 (no mocks)."""

from __future__ import annotations

import functools
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from cyclopt.optim import minimize
from cyclopt.optim.evaluate import evaluate_batch
from cyclopt.parallel import (
    DaskConnectionError,
    DaskExecutor,
    DaskSpecError,
    ExecutorSpec,
    Job,
    SchedulerLostError,
    checkpoint_paths,
    connect,
    parse_dask_option,
    parse_executor_spec,
    run_matrix,
)
from cyclopt.parallel import _testing as T
from cyclopt.parallel.dask_executor import CLIENT_LOGGERS

distributed = pytest.importorskip("distributed")

BOUNDS = [(-5.12, 5.12)] * 4
EVALS = 420  # ≈ 10 swarm batches plus polls: short, but long enough to kill something mid-run


# --------------------------------------------------------------------------- specs
@pytest.mark.parametrize(
    "text, expect",
    [
        ("local:2", ExecutorSpec("local", workers=2)),
        (" local:16 ", ExecutorSpec("local", workers=16)),
        ("tcp://scheduler:8786", ExecutorSpec("address", address="tcp://scheduler:8786")),
        ("tcp://10.0.0.5:8786", ExecutorSpec("address", address="tcp://10.0.0.5:8786")),
        ("tls://[::1]:8786", ExecutorSpec("address", address="tls://[::1]:8786")),
    ],
)
def test_parse_dask_option_accepts(text, expect):
    assert parse_dask_option(text) == expect


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "empty"),
        ("local:0", "at least 1"),
        ("local:two", "whole number"),
        ("local:-1", "at least 1"),
        ("scheduler:8786", "did you mean 'tcp://scheduler:8786'"),
        ("http://scheduler:8786", "unsupported protocol 'http'"),
        ("tcp://scheduler", "tcp://HOST:PORT"),
        ("tcp://scheduler:99999", "out of range"),
        ("processes:2", "not a Dask scheduler"),
        ("serial", "not a Dask scheduler"),
    ],
)
def test_parse_dask_option_rejects_with_clear_message(text, words):
    with pytest.raises(DaskSpecError, match="expected|did you mean|out of range|at least|whole number|unsupported") as e:
        parse_dask_option(text)
    assert words in str(e.value)
    assert isinstance(e.value, ValueError)


def test_parse_executor_spec():
    assert parse_executor_spec(None) == ExecutorSpec("serial")
    assert parse_executor_spec("serial") == ExecutorSpec("serial")
    assert parse_executor_spec("processes:3") == ExecutorSpec("processes", workers=3)
    assert parse_executor_spec("local:1").is_dask
    with pytest.raises(DaskSpecError, match="'serial' or 'processes:N'"):
        parse_executor_spec("threads:2")
    with pytest.raises(DaskSpecError, match="at least 1"):
        parse_executor_spec("processes:0")


def test_importing_the_package_does_not_import_dask():
    code = "import sys, cyclopt.parallel; print('distributed' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------------- clusters
@pytest.fixture(scope="module")
def ex2():
    with connect("local:2", scatter_timeout=3) as ex:
        ex.client.wait_for_workers(2, timeout=60)
        yield ex


def _worker_pids(ex) -> list[int]:
    return sorted(ex.client.run(os.getpid).values())


def test_local_cluster_is_loopback_only_and_single_threaded(ex2):
    info = ex2.client.scheduler_info()
    assert ex2.address.startswith("tcp://127.0.0.1:")
    assert all(addr.startswith("tcp://127.0.0.1:") for addr in info["workers"])
    assert ex2.client.nthreads() and set(ex2.client.nthreads().values()) == {1}
    assert ex2.n_workers == 2
    # Every listening socket of the cluster (scheduler and nannies here, workers in their
    # processes; the scheduler's HTTP health endpoint included) is on the loopback.
    import psutil

    pids = [os.getpid(), *_worker_pids(ex2)]
    listening = [c for pid in pids for c in psutil.Process(pid).net_connections("tcp")
                 if c.status == psutil.CONN_LISTEN]
    assert len(listening) >= 3
    assert {c.laddr.ip for c in listening} == {"127.0.0.1"}


def test_map_equals_builtin_map(ex2):
    xs = list(range(-7, 30))
    assert ex2.map(abs, xs) == list(map(abs, xs))
    for cs in (1, 3, 100):
        assert ex2.map(abs, xs, chunksize=cs) == list(map(abs, xs))
    assert ex2.map(pow, [2, 3, 4], [3, 2, 1]) == [8, 9, 4]
    assert ex2.map(abs, []) == []
    # Spread over both workers, and in order even so.
    out = ex2.map(T.pid_and_square, range(8), [0.05] * 8, chunksize=1)
    assert [v for _, v in out] == [x * x for x in range(8)]
    assert len({p for p, _ in out}) == 2


def test_map_reraises_the_functions_own_error(ex2):
    with pytest.raises(ValueError, match="bad point 3"):
        ex2.map(T.fail_on, [1.0, 2.0, 3.0, 4.0], chunksize=1)
    assert ex2.map(T.fail_on, [1.0, 2.0]) == [1.0, 2.0]  # still usable


def test_evaluate_batch_chunks_one_task_per_worker(ex2):
    X = np.random.default_rng(1).uniform(-5, 5, (42, 4))
    before = ex2.stats["tasks"]
    f, n_failed = evaluate_batch(T.rastrigin, X, ex2)
    assert n_failed == 0
    np.testing.assert_array_equal(f, [T.rastrigin(x) for x in X])
    assert ex2.stats["tasks"] - before == 2  # 42 rows → 2 chunks of 21, not 42 tasks


def _deserialised(ex) -> int:
    return sum(ex.client.run(T.deserialised).values())


def test_objective_is_scattered_once_not_sent_with_every_task(ex2, monkeypatch):
    # The fixture's 3 s scatter limit is for the fault tests; here a busy machine must not abandon a
    # slow (not stalled) broadcast, whose retry would deliver a second copy (seen in CI under load).
    monkeypatch.setattr(ex2, "scatter_timeout", 300.0)
    obj = T.CountingObjective(payload_bytes=2_000_000)  # stands in for a task-space
    X = np.random.default_rng(0).uniform(-5, 5, (42, 4))
    base, scatters = _deserialised(ex2), ex2.stats["scatters"]
    for _ in range(4):  # 4 batches, each through a fresh chunk-evaluator wrapper
        f, _ = evaluate_batch(obj, X, ex2, chunksize=3)  # 14 tasks per batch
    np.testing.assert_array_equal(f, [T.rastrigin(x) for x in X])
    assert ex2.stats["scatters"] - scatters == 1
    assert _deserialised(ex2) - base <= 2  # once per worker, for 56 tasks
    # Control: without scattering the objective travels with the tasks of every batch
    # (Dask's batched messages may share one copy between a few tasks, never between batches).
    with DaskExecutor(ex2.client, scatter=False) as plain:
        base = _deserialised(ex2)
        for _ in range(4):
            evaluate_batch(obj, X, plain, chunksize=3)
        assert _deserialised(ex2) - base >= 4
    assert ex2.client.status == "running"  # a wrapped client is left open
    # A different objective object is scattered anew.
    other = T.CountingObjective(payload_bytes=10)
    evaluate_batch(other, X, ex2)
    assert ex2.stats["scatters"] - scatters == 2


@pytest.fixture(scope="module")
def serial_result():
    return minimize(T.rastrigin, BOUNDS, rng=7, max_evals=EVALS, progress=False)


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit and a.stop == b.stop
    for k in a.history:
        np.testing.assert_array_equal(a.history[k], b.history[k])


def test_same_seed_same_result_serial_one_and_two_workers(ex2, serial_result):
    two = minimize(T.rastrigin, BOUNDS, rng=7, max_evals=EVALS, executor=ex2, progress=False)
    _same(two, serial_result)
    with connect("local:1") as ex1:
        one = minimize(T.rastrigin, BOUNDS, rng=7, max_evals=EVALS, executor=ex1, progress=False)
    _same(one, serial_result)
    other = minimize(T.rastrigin, BOUNDS, rng=8, max_evals=EVALS, executor=ex2, progress=False)
    assert not np.array_equal(other.x, serial_result.x)  # the comparison can fail


def _kill_later(pid: int, delay: float) -> threading.Thread:
    """SIGKILL ``pid`` after ``delay`` s; ``thread.killed_at`` is the time it was done."""

    def kill():
        time.sleep(delay)
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:  # already gone (the test failed and cleaned up)
            return
        th.killed_at = time.time()

    th = threading.Thread(target=kill, daemon=True)
    th.killed_at = None
    th.start()
    return th


def _kill_when(pid: int, ready, timeout: float = 120.0) -> threading.Thread:
    """SIGKILL ``pid`` as soon as ``ready()`` is true (polled every 10 ms): wait for the event, not a guess."""

    def kill():
        t0 = time.monotonic()
        while not ready():
            if time.monotonic() - t0 > timeout:
                return
            time.sleep(0.01)
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            return
        th.killed_at = time.time()

    th = threading.Thread(target=kill, daemon=True)
    th.killed_at = None
    th.start()
    return th


def _running_workers(ex) -> set[str]:
    """Addresses of the workers the scheduler lists as running (asks the scheduler only, never a worker)."""
    return {a for a, w in ex.client.scheduler_info(n_workers=-1)["workers"].items() if w.get("status") == "running"}


def _wait_for_workers(ex, n, old, timeout: float = 300.0):
    """The workers' PIDs once the scheduler lists ``n`` running workers and they are not the ``old`` PIDs.

    Waits on the scheduler's state: a worker the nanny is restarting is absent from it (or not
    running), so no connection is made to a worker that is going away; a restarted worker has a new
    address. Only then are the (registered, running) workers asked their PID.
    """
    from distributed.comm import CommClosedError

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        running = _running_workers(ex)
        if len(running) == n:
            try:
                pids = sorted(ex.client.run(os.getpid, workers=sorted(running)).values())
            except (CommClosedError, OSError):  # it left between the two questions: ask the scheduler again
                pids = []
            if len(pids) == n and pids != old:
                return pids
        time.sleep(0.2)
    raise AssertionError(f"the nanny did not restart the killed worker within {timeout:g} s "
                         f"(scheduler lists {sorted(_running_workers(ex))})")


def test_killed_worker_changes_nothing_and_loses_no_evaluation(ex2, serial_result):
    # Executor level: every item comes back, in order, although one worker died mid-map.
    pids = _worker_pids(ex2)
    th = _kill_later(pids[0], 0.4)
    out = ex2.map(T.pid_and_square, range(30), [0.05] * 30, chunksize=1)
    done = time.time()
    th.join()
    assert th.killed_at < done  # the worker died during the map
    assert [v for _, v in out] == [x * x for x in range(30)]
    assert pids[0] not in {p for p, _ in out}  # its results were lost with it and recomputed
    pids = _wait_for_workers(ex2, 2, pids)
    # Optimiser level: same result as the uninterrupted serial run, no evaluation lost.
    slow = T.SlowRastrigin(delay=0.004)
    th = _kill_later(pids[1], 0.6)
    res = minimize(slow, BOUNDS, rng=7, max_evals=EVALS, executor=ex2, progress=False)
    done = time.time()
    th.join()
    assert th.killed_at < done and pids[1] not in _worker_pids(ex2)
    assert res.n_failed == 0 and res.nfev == EVALS
    _same(res, serial_result)


# ---------------------------------------------------------------- scheduler lost
class _Cluster:
    """A scheduler and one worker as separate processes (so the scheduler can be killed)."""

    def __init__(self, tmp_path):
        sf = tmp_path / "scheduler.json"
        quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sf)], **quiet)
        deadline = time.time() + 60
        while not sf.exists() or not sf.read_text().strip():
            assert time.time() < deadline and self.scheduler.poll() is None, "scheduler did not start"
            time.sleep(0.05)
        time.sleep(0.05)
        self.address = json.loads(sf.read_text())["address"]
        self.worker = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", self.address, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--host", "127.0.0.1"], **quiet)

    def close(self):
        for p in (self.worker, self.scheduler):
            if p.poll() is None:
                p.kill()
            p.wait()


@pytest.fixture
def cluster(tmp_path):
    c = _Cluster(tmp_path)
    yield c
    c.close()


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture
def dask_log():
    """Every record the ``distributed`` loggers hand to their handlers (what a user would see)."""
    h = _Collect()
    lg = logging.getLogger("distributed")
    lg.addHandler(h)
    yield h.records
    lg.removeHandler(h)


def test_lost_scheduler_stops_with_clear_message_and_resume_continues(cluster, tmp_path, serial_result, dask_log):
    ck = tmp_path / "run.ckpt.npz"
    slow = T.SlowRastrigin(delay=0.006)
    with connect(cluster.address, timeout=10) as ex:
        ex.client.wait_for_workers(1, timeout=60)
        assert ex.map(abs, [-1, 2]) == [1, 2]
        # Kill the scheduler once the run has written its first checkpoint (not after a fixed
        # delay: on a loaded machine the first checkpoint landed after 2.6 s).
        th = _kill_when(cluster.scheduler.pid, ck.exists)
        t0 = time.time()
        with pytest.raises(SchedulerLostError) as e:
            minimize(slow, BOUNDS, rng=7, max_evals=EVALS, executor=ex, checkpoint=ck, checkpoint_every=1,
                     progress=False)
        assert th.killed_at is not None and th.killed_at - t0 < 60
        assert time.time() - th.killed_at < 20
    msg = str(e.value)
    assert cluster.address in msg and "resume with --resume" in msg
    # One clear message, not pages of tracebacks: the client side's logs (CommClosedError,
    # reconnect attempts) are demoted to DEBUG while the executor is open.
    noisy = [f"{r.name} {r.levelname}: {r.getMessage()[:80]}" for r in dask_log if r.name in CLIENT_LOGGERS]
    assert noisy == []
    assert e.value.address == cluster.address
    assert ck.exists()  # progress up to the last iteration is kept
    # --resume: continue from the checkpoint (here serially) to the uninterrupted result.
    res = minimize(T.rastrigin, BOUNDS, rng=7, max_evals=EVALS, checkpoint=ck, resume=True, progress=False)
    _same(res, serial_result)


def test_connect_to_nothing_fails_clearly():
    import socket

    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(DaskConnectionError, match=f"tcp://127.0.0.1:{port}"):
        connect(f"tcp://127.0.0.1:{port}", timeout=1)


# -------------------------------------------------------------------- the matrix
def _jobs(n=3, evals=300):
    return [Job(f"rast-s{s}", T.rastrigin_problem, {"max_evals": evals, "checkpoint_every": 1}, seed=s,
                tags={"case": "rastrigin", "seed": str(s)}) for s in range(n)]


def test_matrix_same_results_serial_processes_and_dask(ex2, tmp_path):
    serial = run_matrix(_jobs(), "serial", tmp_path / "serial")
    assert [r.name for r in serial] == ["rast-s0", "rast-s1", "rast-s2"]
    assert len({r.fun for r in serial}) == 3  # different seeds, different runs
    for r in serial:
        ref = minimize(T.rastrigin, [(-5.12, 5.12)] * 4, rng=r.seed, max_evals=300, progress=False)
        _same(r.result, ref)
        assert r.tags["case"] == "rastrigin" and not r.resumed
        assert checkpoint_paths(tmp_path / "serial", r.name)["checkpoint"].exists()
    dask = run_matrix(_jobs(), ex2, tmp_path / "dask")
    procs = run_matrix(_jobs(), "processes:2", tmp_path / "procs")
    for a, b, c in zip(serial, dask, procs):
        _same(a.result, b.result)
        _same(a.result, c.result)
    assert len({r.worker for r in dask}) >= 1 and all(r.worker != serial[0].worker for r in dask)


def test_matrix_resume_skips_finished_jobs_and_fresh_run_redoes_them(tmp_path):
    jobs = _jobs(2, evals=200)
    first = run_matrix(jobs, None, tmp_path)
    again = run_matrix(jobs, None, tmp_path, resume=True)
    assert [r.wall_s for r in again] == [r.wall_s for r in first]  # read back, not rerun
    fresh = run_matrix(jobs, None, tmp_path, resume=False)
    assert all(not r.resumed for r in fresh)
    assert [r.wall_s for r in fresh] != [r.wall_s for r in first]
    for a, b in zip(first, fresh):
        _same(a.result, b.result)


def test_matrix_job_survives_its_worker_being_killed(ex2, tmp_path):
    jobs = [Job(f"slow-s{s}", _slow_problem, {"max_evals": 420, "checkpoint_every": 1}, seed=s) for s in range(2)]
    pids = _worker_pids(ex2)
    # Kill a worker once both jobs have checkpointed (polled, not a fixed delay), so the
    # job it was running has something to resume from.
    ck = [checkpoint_paths(tmp_path / "kill", j.name)["checkpoint"] for j in jobs]
    th = _kill_when(pids[0], lambda: all(p.exists() for p in ck))
    res = run_matrix(jobs, ex2, tmp_path / "kill")
    th.join()
    assert th.killed_at is not None
    ref = run_matrix([Job(j.name, T.rastrigin_problem, j.options, seed=j.seed) for j in jobs], "serial",
                     tmp_path / "ref")
    for a, b in zip(res, ref):
        _same(a.result, b.result)
    assert any(r.resumed for r in res)  # the killed job continued from its own checkpoint
    # Whether the nanny brings the killed worker back is Dask's business, not the tool's: on a busy
    # machine its restart can outlast the nanny's own timeout (it then closes). Only the scheduler's
    # state is asked: the job finished on what remained.
    assert _running_workers(ex2), "no worker left registered"


# A picklable factory by reference to an importable module (workers and a separate
# scheduler process cannot import this test module).
_slow_problem = functools.partial(T.rastrigin_problem, 4, 0.005)


def test_matrix_lost_scheduler_then_resume(cluster, tmp_path):
    jobs = [Job(f"m{s}", _slow_problem, {"max_evals": 420, "checkpoint_every": 1}, seed=s) for s in range(2)]
    with connect(cluster.address, timeout=10) as ex:
        ex.client.wait_for_workers(1, timeout=60)
        th = _kill_when(cluster.scheduler.pid, checkpoint_paths(tmp_path, "m0")["checkpoint"].exists)
        with pytest.raises(SchedulerLostError, match="resume with --resume"):
            run_matrix(jobs, ex, tmp_path)
        assert th.killed_at is not None
    cluster.close()  # the orphaned worker too: it would go on writing checkpoints
    assert checkpoint_paths(tmp_path, "m0")["checkpoint"].exists()
    # Resume (serially here; same values without the sleep, same fingerprint).
    fast = [Job(j.name, T.rastrigin_problem, j.options, seed=j.seed) for j in jobs]
    res = run_matrix(fast, "serial", tmp_path, resume=True)
    assert res[0].resumed
    ref = run_matrix(fast, "serial", tmp_path / "ref")
    for a, b in zip(res, ref):
        _same(a.result, b.result)


def test_matrix_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="unique"):
        run_matrix([Job("a", T.rastrigin_problem), Job("A", T.rastrigin_problem)], None, tmp_path)
    with pytest.raises(ValueError, match="job name"):
        Job("../etc", T.rastrigin_problem)
    with pytest.raises(ValueError, match="set by run_matrix"):
        Job("a", T.rastrigin_problem, {"rng": 3})
    with pytest.raises(DaskSpecError):
        run_matrix([Job("a", T.rastrigin_problem)], "local:0", tmp_path)
    with pytest.raises(ValueError, match="serial matrix"):
        run_matrix([Job("a", T.rastrigin_problem)], "processes:2", tmp_path, inner="processes:2")
    with pytest.raises(TypeError, match="executor must be"):
        run_matrix([Job("a", T.rastrigin_problem)], 3, tmp_path)


def test_matrix_damaged_job_result_is_a_checkpoint_error_naming_the_file(tmp_path):
    from cyclopt.optim.checkpoint import CheckpointError

    jobs = _jobs(1, evals=100)
    run_matrix(jobs, None, tmp_path)
    res = checkpoint_paths(tmp_path, jobs[0].name)["result"]
    res.write_bytes(res.read_bytes()[:40])  # truncated
    with pytest.raises(CheckpointError, match="damaged result of job 'rast-s0'.*--force") as e:
        run_matrix(jobs, None, tmp_path, resume=True)
    assert e.value.path == res
    res.unlink()  # the way out it names: the job reruns from its checkpoint, to the same result
    again = run_matrix(jobs, None, tmp_path, resume=True)
    ref = minimize(T.rastrigin, [(-5.12, 5.12)] * 4, rng=0, max_evals=100, progress=False)
    _same(again[0].result, ref)


def test_matrix_runs_any_registry_method(tmp_path):
    jobs = [Job("cma", T.rastrigin_problem, {"max_evals": 150, "method": "cma-es", "popsize": 10}, seed=3)]
    got = run_matrix(jobs, None, tmp_path)[0]
    ref = minimize(T.rastrigin, [(-5.12, 5.12)] * 4, method="cma-es", popsize=10, rng=3, max_evals=150,
                   progress=False)
    assert got.result.method == "cma-es"
    _same(got.result, ref)
