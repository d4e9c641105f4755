"""CMA-ES as an ask/tell optimiser run by ``minimize``: reproducible, budget exact, exact resume, no pickles."""

import numpy as np
import pytest

from cyclopt.optim import CMAES, minimize, save_checkpoint, load_checkpoint
from cyclopt.optim.checkpoint import CheckpointMismatch
from cyclopt.optim.evaluate import ProcessPool
from cyclopt.optim.testfunctions import rastrigin, rosenbrock

BOUNDS = [(-5.0, 5.0)] * 4
CMA = dict(method="cma-es", vectorized=True, progress=False)


def assert_same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit and a.stop == b.stop
    for k in a.history:
        np.testing.assert_array_equal(a.history[k], b.history[k])


def test_same_seed_same_result_and_budget_met_exactly():
    a = minimize(rosenbrock, BOUNDS, rng=3, max_evals=777, **CMA)
    b = minimize(rosenbrock, BOUNDS, rng=3, max_evals=777, **CMA)
    assert a.nfev == 777 and a.stop == "max_evals" and a.method == "cma-es" and a.success
    assert_same(a, b)
    assert a.fun == a.history["best_f"][-1]
    c = minimize(rosenbrock, BOUNDS, rng=4, max_evals=777, **CMA)
    assert not np.array_equal(a.x, c.x)


def test_global_numpy_random_state_is_left_alone_and_does_not_steer_the_run():
    ref = minimize(rastrigin, BOUNDS, rng=1, max_evals=300, **CMA)

    def noisy_user(X):  # an objective that draws from the global generator must not change the run
        np.random.random(5)
        return rastrigin(X)

    np.random.seed(123)
    res = minimize(noisy_user, BOUNDS, rng=1, max_evals=300, **CMA)
    after = np.random.get_state()[1].copy()
    assert_same(res, ref)
    np.random.seed(123)
    np.random.random(5 * res.nit)  # only the objective's draws moved the global state
    np.testing.assert_array_equal(np.random.get_state()[1], after)


def test_initial_points_are_evaluated_first():
    x0 = np.zeros((1, 4))
    res = minimize(rastrigin, BOUNDS, rng=1, max_evals=200, initial=x0, sigma0=0.3, **CMA)
    assert res.fun == 0.0  # the injected optimum is evaluated in the first generation
    assert res.history["best_f"][0] == 0.0
    with pytest.raises(ValueError, match="population size"):
        minimize(rastrigin, BOUNDS, rng=1, max_evals=200, initial=np.zeros((50, 4)), **CMA)


def test_state_round_trip_at_every_generation_continues_exactly(tmp_path):
    ref = CMAES(BOUNDS, rng=3, max_evals=500)
    while ref.stop() is None:
        X = ref.ask()
        ref.tell(X, rastrigin(X))
    opt = CMAES(BOUNDS, rng=3, max_evals=500)
    path = tmp_path / "c.npz"
    n = 0
    while opt.stop() is None:
        if n % 2:
            opt.ask()  # saving between ask and tell saves the state before the ask
        save_checkpoint(path, opt, "p")
        opt = load_checkpoint(path, expect=opt.fingerprint("p"), method="cma-es")
        X = opt.ask()
        opt.tell(X, rastrigin(X))
        n += 1
    assert n > 10
    assert_same(opt.result, ref.result)
    with np.load(path, allow_pickle=False) as z:  # plain arrays and JSON, nothing pickled
        assert {"told_u", "told_f", "__meta__"} <= set(z.files)


def test_interrupt_and_resume_give_the_uninterrupted_result(tmp_path):
    ref = minimize(rastrigin, BOUNDS, rng=5, max_evals=600, **CMA)
    ck = tmp_path / "c.npz"

    def stop_at_7(r):
        if r.nit == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        minimize(rastrigin, BOUNDS, rng=5, max_evals=600, checkpoint=ck, checkpoint_every=3, callback=stop_at_7,
                 **CMA)
    assert load_checkpoint(ck).nit == 7  # the state at the interruption, not the last periodic one
    res = minimize(rastrigin, BOUNDS, rng=5, max_evals=600, checkpoint=ck, resume=True, **CMA)
    assert_same(res, ref)
    with pytest.raises(CheckpointMismatch, match="max_evals"):
        minimize(rastrigin, BOUNDS, rng=5, max_evals=601, checkpoint=ck, resume=True, **CMA)
    with pytest.raises(CheckpointMismatch, match="method: checkpoint has 'cma-es', this run has 'hybrid'"):
        minimize(rastrigin, BOUNDS, rng=5, max_evals=600, checkpoint=ck, resume=True, vectorized=True)


def test_process_pool_gives_the_serial_result():
    serial = minimize(rastrigin, BOUNDS, rng=2, max_evals=120, method="cma-es", progress=False)
    with ProcessPool(2) as pool:
        par = minimize(rastrigin, BOUNDS, rng=2, max_evals=120, executor=pool, method="cma-es", progress=False)
    assert_same(serial, par)


def test_the_deprecated_alias_is_gone():
    import cyclopt.optim as optim
    import cyclopt.optim.cmaes as cmaes

    assert not hasattr(optim, "minimize_cma") and not hasattr(cmaes, "minimize_cma")  # minimize(method=...) only


def test_bad_input():
    with pytest.raises(ValueError, match="max_evals"):
        minimize(rastrigin, BOUNDS, max_evals=0, method="cma-es")
    with pytest.raises(ValueError):
        minimize(rastrigin, [(1.0, 0.0)], max_evals=10, method="cma-es")
    with pytest.raises(ValueError, match="swarm_size"):  # a hybrid option is an error for CMA-ES
        minimize(rastrigin, BOUNDS, max_evals=10, method="cma-es", swarm_size=10)


def test_ipop_restarts_use_the_budget_grow_the_population_and_resume_exactly():
    from cyclopt.optim.cmaes import CMAES
    from cyclopt.optim.testfunctions import rastrigin

    def run(opt, snap_at=()):
        snaps = {}
        while opt.stop() is None:
            X = opt.ask()
            opt.tell(X, rastrigin(X))
            if opt.nit in snap_at:
                snaps[opt.nit] = opt.state_dict()
        return opt, snaps

    plain, _ = run(CMAES([(-5.12, 5.12)] * 4, rng=3, max_evals=20000))
    assert plain.stop().startswith("cma: ") and plain.result.nfev < 20000  # stops early by its own criteria
    opt, snaps = run(CMAES([(-5.12, 5.12)] * 4, rng=3, max_evals=20000, restarts=5), snap_at=(150, 155, 156, 300))
    assert opt.result.nfev == 20000 and opt.stop() == "max_evals"
    assert opt.restart == 5 and opt.restart_after == sorted(opt.restart_after) and opt.restart_after[0] > 0
    assert opt.current_popsize == opt.popsize * 2 ** 5
    assert opt.result.fun <= plain.result.fun
    assert np.array_equal(opt.history["stage"][:opt.restart_after[0]], np.zeros(opt.restart_after[0]))
    # Resumed from before, at and after a restart: the same run to the bit.
    for nit, state in snaps.items():
        again, _ = run(CMAES.from_state_dict(state))
        assert again.result.fun == opt.result.fun and np.array_equal(again.result.x, opt.result.x), nit
        assert again.restart_after == opt.restart_after and again.result.nfev == opt.result.nfev


def test_restarts_survive_a_checkpoint_file_and_ctrl_c(tmp_path):
    from cyclopt.optim import minimize
    from cyclopt.optim.testfunctions import rastrigin

    kw = dict(method="cma-es", rng=3, max_evals=6000, restarts=4, vectorized=True, progress=False)
    ref = minimize(rastrigin, [(-5.12, 5.12)] * 4, **kw)
    calls = {"n": 0}

    def cut(X):
        calls["n"] += 1
        if calls["n"] == 200:  # after the first restarts (generation 200 of 6000 evaluations)
            raise KeyboardInterrupt
        return rastrigin(X)

    with pytest.raises(KeyboardInterrupt):
        minimize(cut, [(-5.12, 5.12)] * 4, checkpoint=tmp_path / "c.npz", checkpoint_every=7, **kw)
    res = minimize(rastrigin, [(-5.12, 5.12)] * 4, checkpoint=tmp_path / "c.npz", resume=True, **kw)
    assert res.fun == ref.fun and np.array_equal(res.x, ref.x) and res.nfev == ref.nfev == 6000
