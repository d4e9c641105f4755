"""The timing API (issue 17): per-term times that survive a process pool; stage dicts."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.optim import minimize
from cyclopt.optim.evaluate import ProcessPool, evaluate_batch
from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
from cyclopt.study.esd import default_esd_problem
from cyclopt.study.build import as_space_design
from cyclopt.problem.timing import (
    StageTimer,
    TimedExecutor,
    format_breakdown,
    optimisation_breakdown,
)


@pytest.fixture(scope="module")
def problem():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    rng = np.random.default_rng(0)
    P = p + rng.normal(0, 0.003, (20, 3))
    track = Track(np.arange(20) * 0.01, P, np.repeat(R[None], 20, axis=0), np.zeros((20, 3)))
    return DesignProblem(DesignSpace.for_design(d), track, ObjectiveOptions(grid_step=0.006, dexterous_yaw=0.0,
                                                                            dexterous_pitch=0.0))


def _swarm(problem, n=12):
    x0 = problem.space.from_design(cyclopt.standard_design())
    rng = np.random.default_rng(1)
    return np.vstack([x0 + rng.normal(0, 1e-3, (n // 2, problem.dim)), problem.space.random(rng, n - n // 2)])


def test_problem_accumulates_per_term_times(problem):
    problem.reset_times()
    X = _swarm(problem)
    evs = problem.evaluate(X)
    t = problem.times
    assert t["evaluations"] == len(X)
    for k in ("constraints", "coverage", "workspace", "total"):
        assert t[k] == pytest.approx(sum(e.times[k] for e in evs))
    assert t["total"] >= t["constraints"] + t["coverage"] + t["workspace"] - 1e-9
    assert {e.band for e in evs} >= {1, 3}  # the swarm reaches the terms


def test_timed_executor_serial_keeps_values_and_counts(problem):
    X = _swarm(problem)
    ex = TimedExecutor()
    f, _ = evaluate_batch(problem, X, ex)
    assert np.array_equal(f, problem(X))
    s = ex.take()
    assert s["evaluations"] == len(X) and s["maps"] == 1 and s["coverage"] > 0
    assert ex.take()["evaluations"] == 0  # take() resets


def test_timed_executor_brings_times_back_from_a_process_pool(problem):
    X = _swarm(problem, 16)
    problem.reset_times()
    with TimedExecutor(ProcessPool(2)) as ex:
        assert ex.n_workers == 2
        f, _ = evaluate_batch(problem, X, ex)
        s = ex.take()
    assert np.array_equal(f, problem(X))
    assert s["evaluations"] == len(X) and s["maps"] == 1
    assert s["total"] > 0 and s["task_time"] >= s["total"] * 0.5
    assert s["evaluate_wall"] > 0


def test_breakdown_of_an_optimisation_and_stage_dict(problem):
    ex = TimedExecutor()
    timer = StageTimer()
    with timer.stage("case/optimisation") as st:
        res = minimize(problem, problem.bounds, rng=0, max_evals=84, periodic=problem.periodic, executor=ex,
                       progress=False)
    b = optimisation_breakdown(ex.take(), st.elapsed)
    assert b["evaluations"] + b["memo_hits"] == res.nfev == 84  # the fixture's memory may answer some
    assert b["wall_s"] >= b["evaluate_wall_s"] > 0
    parts = b["constraints_s"] + b["coverage_s"] + b["workspace_s"] + b["objective_other_s"]
    assert parts <= b["evaluate_wall_s"] * 1.01 + 1e-6
    timer.record("case/optimisation", b)
    with timer.stage("case/verification"):
        problem(res.x)
    d = timer.as_dict()
    assert list(d) == ["case/optimisation", "case/verification"]
    assert d["case/optimisation"]["wall_s"] == pytest.approx(st.elapsed)
    json.dumps(d)  # storable in results.json
    text = format_breakdown(d)
    assert "case/optimisation" in text and f"{b['evaluations']} evaluations" in text


def test_call_remembers_revisits_bounded_and_the_values_are_the_evaluations(problem, monkeypatch):
    import pickle

    from cyclopt.problem import objective

    p = pickle.loads(pickle.dumps(problem))  # a copy starts with an empty memory
    monkeypatch.setattr(objective, "MEMO_SIZE", 4)
    X = _swarm(p, 6)
    p.reset_times()
    first = [p(x) for x in X]
    assert p.times["evaluations"] == 6 and p.times["memo_hits"] == 0
    again = [p(x) for x in X[-4:]]  # the last four are remembered
    assert again == first[-4:] == [p.evaluate(x).value for x in X[-4:]]
    assert p.times["memo_hits"] == 4
    p(X[0])  # forgotten (the memory holds four): evaluated again
    assert p.times["memo_hits"] == 4


def test_busy_time_is_the_union_of_spans_across_merged_timers():
    import time

    a, b = StageTimer(), StageTimer()
    with a.stage("x/optimisation"):
        time.sleep(0.05)
        with b.stage("y/optimisation"):  # inside a's: the union is a's alone
            time.sleep(0.02)
    with b.stage("y/scores"):  # not an optimisation
        time.sleep(0.02)
    a.merge(b.as_dict(), b.spans())
    assert a.busy_s("/optimisation") == pytest.approx(a.as_dict()["x/optimisation"]["wall_s"], abs=2e-3)
    assert a.busy_s("/scores") == pytest.approx(b.as_dict()["y/scores"]["wall_s"], abs=2e-3)
    assert "spans" not in json.dumps(a.as_dict())  # the spans stay out of results.json
    # disjoint and overlapping intervals, in any order
    t = StageTimer()
    t.merge({}, {"p/optimisation": [(5.0, 6.0), (0.0, 2.0)], "q/optimisation": [(1.0, 3.0), (5.5, 5.7)]})
    assert t.busy_s("/optimisation") == pytest.approx(4.0)
    assert t.busy_s("/nothing") == 0.0


def test_every_warm_up_group_compiles_the_signature_the_run_uses():
    """:mod:`cyclopt.study.warm`: each group runs; afterwards the objective's own calls add
    no second specialisation (the warm-up's argument types are the run's)."""
    from cyclopt.kernels import numba_kernel as nk
    from cyclopt.study.warm import GROUPS, PHASES, warm
    from cyclopt.workspace import _numba_loops as nl

    assert [g for phase in PHASES for g in phase] == list(GROUPS)
    for group in GROUPS:
        assert warm(group) >= 0.0
    with pytest.raises(KeyError):
        warm("no such group")
    from cyclopt.bimanual._numba_collisions import pair_gaps_loop
    from cyclopt.bimanual.collisions import hand_geometry, pair_gaps

    watched = (nk.pose_margin_work, nk.margins_serial, nk._block6, nl.counts_loop, pair_gaps_loop)
    before = [len(f.signatures) for f in watched]
    p = default_esd_problem("left", "single")
    x = p.space.from_design(as_space_design(cyclopt.standard_design(), p.space))
    p.evaluate(x)
    d = cyclopt.standard_design()
    P, R = cyclopt.home_pose(d)
    g = hand_geometry(d, P[None], R[None], overtube_radius=0.002)
    pair_gaps(g, g, method="numba")
    assert [len(f.signatures) for f in watched] == before
