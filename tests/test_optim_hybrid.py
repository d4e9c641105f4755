"""Unit tests of the hybrid optimiser's parts: poll, mesh rules, bounds, annealing, PFO."""

import numpy as np
import pytest

from cyclopt.optim import ABLATIONS, Hybrid, HybridOptions, check_bounds, minimize
from cyclopt.optim.hybrid import _residual, _systematic
from cyclopt.optim.testfunctions import rastrigin


def sphere(X):
    X = np.asarray(X, float)
    return np.sum((X - 0.3) ** 2, axis=-1)


def run(opt, fun):
    while opt.stop() is None:
        X = opt.ask()
        opt.tell(X, fun(X))
    return opt.result


def advance_to_poll(opt, fun=sphere):
    """Tell the first swarm batch, then a batch of +inf so that the leader does not improve."""
    X = opt.ask()
    opt.tell(X, fun(X))
    X = opt.ask()
    opt.tell(X, np.full(len(X), np.inf))
    assert opt.phase == "poll"


# ------------------------------------------------------------------ poll / mesh
def test_poll_directions_are_plus_minus_identity():
    opt = Hybrid([(0, 1)] * 3, rng=0)
    D = opt.poll_directions()
    assert D.shape == (6, 3)
    np.testing.assert_array_equal(D[:3], np.eye(3))
    np.testing.assert_array_equal(D[3:], -np.eye(3))


def test_initial_mesh_from_bounds_as_pswarm():
    opt = Hybrid([(0, 10), (-1, 1), (0, 5)], rng=0)
    assert opt.delta == pytest.approx(2.0 / 5.0)  # min range / 5
    assert np.allclose(opt.vmax, 0.5 * np.array([10, 2, 5]))


def test_poll_batch_is_leader_plus_mesh_times_directions_inside_box():
    opt = Hybrid([(-10, 10)] * 4, rng=1, swarm_size=8)
    advance_to_poll(opt)
    P = opt.ask()
    leader = opt.y[opt.gbest]
    assert P.shape == (8, 4)  # all 2D points, one batch (leader well inside)
    np.testing.assert_allclose(P, leader + opt.delta * opt.poll_directions())


def test_poll_skips_points_outside_bounds():
    opt = Hybrid([(0, 1)] * 2, rng=0, swarm_size=4, initial_mesh=0.4)
    opt.tell(opt.ask(), np.array([0.0, 1.0, 2.0, 3.0]))
    opt.y[opt.gbest] = [0.1, 0.5]  # the -e0 poll point (-0.3, 0.5) is outside
    opt.tell(opt.ask(), np.full(4, np.inf))
    P = opt.ask()
    assert P.shape == (3, 2)
    assert np.all(P >= 0) and np.all(P <= 1)
    np.testing.assert_array_equal(opt.poll_dirs, [0, 1, 3])


def test_mesh_contracts_on_failure_and_expands_after_repeated_success():
    opt = Hybrid([(-10, 10)] * 2, rng=3, swarm_size=6)
    advance_to_poll(opt)
    d0 = opt.delta
    P = opt.ask()
    opt.tell(P, np.full(len(P), 1e9))  # poll failure
    assert opt.delta == pytest.approx(0.5 * d0)
    assert opt.last_success == -1
    # Next poll: succeed twice in direction 2 (-e0): first keeps, second doubles.
    for expected_factor in (1.0, 2.0):
        opt.tell(opt.ask(), np.full(opt.ask().shape[0], np.inf))  # swarm: no improvement
        assert opt.phase == "poll"
        d = opt.delta
        P = opt.ask()
        f = np.full(len(P), 1e9)
        k = int(np.flatnonzero(opt.poll_dirs == 2)[0])
        f[k] = opt.fy[opt.gbest] - 1.0
        leader_before = opt.y[opt.gbest].copy()
        opt.tell(P, f)
        assert opt.delta == pytest.approx(expected_factor * d)
        assert opt.last_success == 2
        np.testing.assert_allclose(opt.y[opt.gbest], leader_before - d * np.array([1.0, 0.0]))


def test_search_success_skips_poll_and_grows_mesh_up_to_initial():
    opt = Hybrid([(-10, 10)] * 2, rng=0, swarm_size=6)
    opt.tell(opt.ask(), sphere(opt.ask()))
    opt.delta = 0.25 * opt.delta0
    X = opt.ask()
    opt.tell(X, np.full(len(X), -1e3))  # every particle improves: the leader too
    assert opt.phase == "swarm"
    assert opt.delta == pytest.approx(0.5 * opt.delta0)


def test_no_poll_without_pattern_search():
    opt = Hybrid([(-10, 10)] * 2, rng=0, swarm_size=6, **ABLATIONS["pso"])
    opt.tell(opt.ask(), sphere(opt.ask()))
    X = opt.ask()
    opt.tell(X, np.full(len(X), np.inf))
    assert opt.phase == "swarm"


# ------------------------------------------------------------------ bounds
def test_positions_stay_in_bounds_and_are_projected():
    opt = Hybrid([(-1, 2)] * 3, rng=5, swarm_size=10, max_evals=600)
    while opt.stop() is None:
        X = opt.ask()
        assert np.all(X >= -1) and np.all(X <= 2)
        opt.tell(X, np.sum((X - 5.0) ** 2, axis=1))  # optimum outside: particles pile up on the bound
    assert np.allclose(opt.result.x, 2.0)


def test_periodic_dimension_wraps_and_finds_optimum_across_the_seam():
    period = 2 * np.pi

    def f(X):
        X = np.atleast_2d(X)
        d0 = (X[:, 0] - 0.05 + np.pi) % period - np.pi  # optimum at 0.05 rad, next to the seam at 0
        return d0**2 + (X[:, 1] - 0.5) ** 2

    opt = Hybrid([(0, period), (0, 1)], rng=2, periodic=[True, False], swarm_size=10, max_evals=1500)
    np.testing.assert_allclose(opt._project(np.array([[period + 0.1, 1.5], [-0.1, -0.5]])),
                               [[0.1, 1.0], [period - 0.1, 0.0]])
    np.testing.assert_allclose(opt._diff(np.array([0.1, 0.0]), np.array([period - 0.1, 0.0])), [0.2, 0.0])
    res = run(opt, f)
    assert res.fun < 1e-6


@pytest.mark.parametrize(
    "bounds, match",
    [([(0, 1), (1, 1)], r"bounds\[1\]: lower 1.0 >= upper 1.0"),
     ([(0, 1), (2, 1)], r"bounds\[1\]"),
     ([(0, np.nan)], r"bounds\[0\] is NaN"),
     ([(0, np.inf)], r"bounds\[0\] must be finite"),
     ([[0, 1, 2]], r"\(D, 2\)")],
)
def test_bad_bounds_name_the_dimension(bounds, match):
    with pytest.raises(ValueError, match=match):
        check_bounds(bounds)
    with pytest.raises(ValueError, match=match):
        minimize(sphere, bounds, max_evals=10)


@pytest.mark.parametrize("budget", [0, -5, 2.5])
def test_bad_budget(budget):
    with pytest.raises(ValueError, match="max_evals"):
        minimize(sphere, [(0, 1)], max_evals=budget)


def test_unknown_option_is_an_error():
    with pytest.raises(ValueError, match="swarmsize"):
        minimize(sphere, [(0, 1)], max_evals=10, swarmsize=3)


# ------------------------------------------------------------------ annealing
def test_annealing_never_redraws_the_leader_and_redraws_others():
    opt = Hybrid([(-5, 5)] * 3, rng=0, swarm_size=12, anneal_start=1.0, anneal_end=1.0, pfo=False)
    opt.tell(opt.ask(), sphere(opt.ask()))
    for _ in range(5):
        g = opt.gbest
        leader_x, leader_y = opt.x[g].copy(), opt.y[g].copy()
        X = opt.ask()
        f = sphere(X)
        opt.tell(X, f)
        if opt.phase == "poll":
            P = opt.ask()
            opt.tell(P, sphere(P))
        g2 = opt.gbest
        # probability 1: every other particle is a fresh uniform draw with no memory
        others = np.arange(12) != g2
        assert np.all(np.isinf(opt.fy[others]))
        assert np.all(opt.v[others] == 0)
        assert np.isfinite(opt.fy[g2])
        if g2 == g:
            assert not np.array_equal(opt.x[g], leader_x) or np.array_equal(opt.y[g], leader_y)


def test_resample_probability_schedule():
    opt = Hybrid([(0, 1)], rng=0, max_evals=1000, anneal_start=0.1, anneal_end=0.001, pfo=False)
    assert opt.resample_probability() == pytest.approx(0.1)
    opt.nfev = 500
    assert opt.resample_probability() == pytest.approx(0.1 * 0.01**0.5)
    opt.nfev = 1000
    assert opt.resample_probability() == pytest.approx(0.001)
    assert Hybrid([(0, 1)], rng=0, annealing=False).resample_probability() == 0.0


def test_inertia_falls_linearly():
    opt = Hybrid([(0, 1)], rng=0, max_evals=1000, pfo=False)
    assert opt.inertia() == pytest.approx(0.9)
    opt.nfev = 250
    assert opt.inertia() == pytest.approx(0.9 - 0.5 * 0.25)
    opt.nfev = 1000
    assert opt.inertia() == pytest.approx(0.4)


# ------------------------------------------------------------------ retirement
def test_particles_collapsed_on_the_leader_are_retired():
    opt = Hybrid([(-5, 5)] * 2, rng=0, swarm_size=6, annealing=False, pfo=False)
    X = opt.ask()
    f = np.arange(6.0)
    opt.tell(X, f)  # leader is particle 0
    assert opt.phase == "swarm" and opt.gbest == 0
    # the step above already ran; now place particle 3's best on the leader with zero velocity
    opt.y[3] = opt.y[0]
    opt.v[3] = 0.0
    opt.x[3] = opt.y[0]
    opt.pending = opt.x[opt.active].copy()
    X = opt.ask()
    opt.tell(X, np.full(len(X), np.inf))
    if opt.phase == "poll":
        P = opt.ask()
        opt.tell(P, np.full(len(P), np.inf))
    assert not opt.active[3]
    assert opt.active[0]
    assert opt.ask().shape[0] == int(opt.active.sum())


# ------------------------------------------------------------------ PFO
@pytest.mark.parametrize("resampler", [_systematic, _residual])
def test_resampling_preserves_count_and_follows_weights(resampler):
    rng = np.random.default_rng(0)
    w = np.array([0.5, 0.25, 0.25, 0.0])
    idx = resampler(w, 40, rng)
    assert idx.shape == (40,)
    counts = np.bincount(idx, minlength=4)
    assert counts[3] == 0
    np.testing.assert_array_equal(counts[:3], [20, 10, 10])  # both are exact for these weights


def test_pfo_stage_keeps_particle_count_weights_normalised():
    opt = Hybrid([(-5, 5)] * 3, rng=4, swarm_size=16, max_evals=1500, pfo_fraction=0.5)
    seen_pfo = False
    while opt.stop() is None:
        X = opt.ask()
        opt.tell(X, rastrigin(X))
        if opt.stage == "pfo" and opt.stop() is None:
            seen_pfo = True
            if opt.phase == "swarm":  # poll batches of 2D points also happen in this stage
                assert opt.ask().shape[0] in (16, 1500 - opt.nfev)
            assert opt.x.shape == (16, 3) and opt.w.shape == (16,)
            assert opt.w.sum() == pytest.approx(1.0)
            assert 1.0 <= opt.ess <= 16 + 1e-9
    assert seen_pfo and opt.pfo_resamples > 0
    h = opt.result.history
    assert set(np.unique(h["stage"])) == {0, 1}
    first_pfo = int(np.argmax(h["stage"] == 1))
    # switched after the swarm stage's share of the budget, or when PSwarm converged (mesh < tol)
    assert h["nfev"][first_pfo - 1] >= 0.5 * 1500 or h["mesh"][first_pfo - 1] < opt.options.tol
    assert np.all(np.diff(h["best_f"]) <= 0)


def test_pfo_weights_favour_lower_objective():
    opt = Hybrid([(0, 1)], rng=0)
    lik = opt._weights_from(np.array([0.0, 1.0, 2.0, np.inf]))
    assert lik[0] == 1.0 and lik[0] > lik[1] > lik[2] > 0 and lik[3] == 0


# ------------------------------------------------------------------ interface
def test_ask_is_idempotent_and_tell_checks_the_batch():
    opt = Hybrid([(0, 1)] * 2, rng=0, swarm_size=5)
    np.testing.assert_array_equal(opt.ask(), opt.ask())
    with pytest.raises(ValueError, match="exactly the batch"):
        opt.tell(opt.ask()[:3], np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        opt.tell(opt.ask(), np.zeros(4))


def test_budget_is_met_exactly_and_history_is_consistent():
    res = minimize(rastrigin, [(-5.12, 5.12)] * 4, rng=0, max_evals=1001, vectorized=True)
    assert res.nfev == 1001 and res.stop == "max_evals" and res.success
    h = res.history
    assert len(h["nfev"]) == res.nit
    assert h["nfev"][-1] == 1001
    assert np.all(np.diff(h["nfev"]) > 0)
    assert h["best_f"][-1] == res.fun
    assert rastrigin(res.x) == res.fun


def test_ask_tell_equals_minimize():
    bounds = [(-5.12, 5.12)] * 5
    res = minimize(rastrigin, bounds, rng=11, max_evals=1500, vectorized=True)
    opt = Hybrid(bounds, rng=11, max_evals=1500)
    r2 = run(opt, rastrigin)
    assert r2.fun == res.fun and r2.nfev == res.nfev and r2.nit == res.nit
    np.testing.assert_array_equal(r2.x, res.x)


@pytest.mark.parametrize("variant", list(ABLATIONS))
def test_same_seed_same_result_and_other_seed_differs(variant):
    kw = dict(rng=7, max_evals=800, vectorized=True, **ABLATIONS[variant])
    a = minimize(rastrigin, [(-5.12, 5.12)] * 3, **kw)
    b = minimize(rastrigin, [(-5.12, 5.12)] * 3, **kw)
    c = minimize(rastrigin, [(-5.12, 5.12)] * 3, **{**kw, "rng": 8})
    np.testing.assert_array_equal(a.x, b.x)
    for k in a.history:
        np.testing.assert_array_equal(a.history[k], b.history[k])
    assert not np.array_equal(a.x, c.x)


def test_generator_accepted():
    a = minimize(rastrigin, [(-1, 1)] * 2, rng=np.random.default_rng(3), max_evals=200, vectorized=True)
    b = minimize(rastrigin, [(-1, 1)] * 2, rng=3, max_evals=200, vectorized=True)
    np.testing.assert_array_equal(a.x, b.x)


def test_tolerance_stop_without_pfo():
    res = minimize(sphere, [(-1, 1)] * 2, rng=0, max_evals=None, max_iter=100000, pfo=False, annealing=False,
                   vectorized=True)
    assert res.stop in ("tolerance", "single_particle")
    assert res.fun < 1e-8


def test_callback_can_stop():
    seen = []

    def cb(r):
        seen.append(r.nit)
        return r.nit >= 3

    res = minimize(sphere, [(-1, 1)] * 2, rng=0, max_evals=5000, vectorized=True, callback=cb)
    assert res.stop == "callback" and res.nit == 3 and seen == [1, 2, 3] and not res.success


def test_options_object():
    o = HybridOptions(swarm_size=10, pfo=False)
    opt = Hybrid([(0, 1)], options=o, annealing=False)
    assert opt.options.swarm_size == 10 and not opt.options.annealing and not opt.options.pfo


def test_initial_points_enter_the_first_swarm_and_are_kept_on_resume(tmp_path):
    from cyclopt.optim import minimize
    from cyclopt.optim.hybrid import Hybrid
    from cyclopt.optim.testfunctions import rastrigin

    x0 = np.array([[0.01, -0.02, 0.03]])
    opt = Hybrid([(-5.0, 5.0)] * 3, rng=4, max_evals=300, initial=x0)
    X = opt.ask()
    np.testing.assert_array_equal(X[0], x0[0])
    # Only the first row differs from a run without initial points: the random stream is unchanged.
    plain = Hybrid([(-5.0, 5.0)] * 3, rng=4, max_evals=300).ask()
    np.testing.assert_array_equal(X[1:], plain[1:])
    # The best value is never worse than the initial point's.
    res = minimize(rastrigin, [(-5.0, 5.0)] * 3, rng=4, max_evals=300, vectorized=True, initial=x0,
                   checkpoint=tmp_path / "c.npz")
    assert res.fun <= float(rastrigin(x0)[0])
    again = minimize(rastrigin, [(-5.0, 5.0)] * 3, rng=4, max_evals=300, vectorized=True, initial=x0,
                     checkpoint=tmp_path / "c.npz", resume=True)
    assert again.fun == res.fun
    with pytest.raises(ValueError, match="initial must have shape"):
        Hybrid([(-5.0, 5.0)] * 3, initial=np.zeros((1, 2)))


def test_poll_basis_is_scaled_by_the_ranges():
    opt = Hybrid([(0.0, 1.0), (0.0, 4.0), (-1.0, 1.0)], rng=0, max_evals=100)
    D = opt.poll_directions()
    np.testing.assert_allclose(D[:3], np.diag([1.0, 4.0, 2.0]))
    np.testing.assert_allclose(D[3:], -np.diag([1.0, 4.0, 2.0]))
    unit = Hybrid([(0.0, 1.0), (0.0, 4.0), (-1.0, 1.0)], rng=0, max_evals=100, poll_scale="unit")
    np.testing.assert_array_equal(unit.poll_directions(), np.vstack([np.eye(3), -np.eye(3)]))
    # On a box with equal ranges both are PSwarm's [+I, -I].
    cube = Hybrid([(-5.0, 5.0)] * 3, rng=0, max_evals=100)
    np.testing.assert_array_equal(cube.poll_directions(), np.vstack([np.eye(3), -np.eye(3)]))
