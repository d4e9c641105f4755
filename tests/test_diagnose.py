"""Miss causes (issue 11): every uncovered sample gets exactly one cause, the
counts add up to the coverage's uncovered count on the case-study problems,
and each cause is the right one on constructed poses."""

from __future__ import annotations

import numpy as np
import pytest

import cyclopt
from cyclopt.data.taskspace import Track
from cyclopt.design import DesignError
from cyclopt.diagnose import (ATTACHMENT_OUTSIDE, CAUSES, COVERED, ORIGIN_AXIAL, ORIGIN_RADIAL, RANK_DEFICIENT,
                              TENSION_MAX, TENSION_MIN, TENSION_MIN_MAX, binding_constraints, closest_tensions,
                              miss_causes)
from cyclopt.problem import ObjectiveOptions
from cyclopt.statics import equilibrium_system


@pytest.fixture(scope="module")
def esd():
    from cyclopt.data.synth import default_taskspace

    # The generator before issue 22: its axial tools give the standard design tension-limited misses to
    # compare; on the new default (triangulating tools) the misses are geometric (origin outside).
    ts = default_taskspace(0, preset="esd-legacy", duration=12.0)
    # every 6th sample keeps the test fast and still spans the whole task
    return {k: ts[k].subset(np.arange(0, len(ts[k]), 6)) for k in ts.instruments}


def _case_problems(esd):
    """The case study's full-task problems, built as study/casejobs.py::run_case builds them."""
    from cyclopt.study.build import build_problem
    from cyclopt.study.config import load_preset

    cfg = load_preset("full")
    for inst in ("left", "right"):
        for case in cfg.cases:
            problem = build_problem(cfg, inst, case, esd[inst], position_weight=0.0)
            yield inst, case, problem.space, problem


def _designs(space, radius, rng, k=2):
    """The standard configuration at the case's radius and k random buildable designs of the space."""
    out = [cyclopt.standard_design(scaffold_radius=radius)]
    while len(out) < k + 1:
        try:
            out.append(space.to_design(space.random(rng)))
        except DesignError:
            continue
    return out


def test_counts_add_up_to_the_uncovered_count_on_every_case_problem(esd):
    rng = np.random.default_rng(0)
    seen = set()
    for inst, case, space, problem in _case_problems(esd):
        for d in _designs(space, case.scaffold_radius_si, rng):
            cov, _, _, n_cov = problem.coverage(d)
            rep = miss_causes(d, problem.track, problem.options, binding=False)
            K = len(problem.track)
            assert rep.n_uncovered == K - n_cov, (inst, case.name)
            assert sum(rep.counts.values()) == K
            assert rep.counts["covered"] == n_cov
            # the same samples, not just the same number
            assert np.array_equal(rep.codes == COVERED, rep.margin >= 0.0)
            seen.update(c for c, v in rep.counts.items() if v)
    # the designs exercise more than one cause
    assert {"covered", "origin_radial"} <= seen and seen & {"tension_min", "tension_max", "tension_min_max"}


def test_lp_margin_of_tension_misses_matches_the_kernel(esd):
    from cyclopt.study.build import objective_options as _objective_options
    from cyclopt.study.config import load_preset

    cfg = load_preset("full")
    opt = _objective_options(cfg, cfg.instruments["left"])
    d = cyclopt.standard_design(scaffold_radius=0.035)
    rep = miss_causes(d, esd["left"], opt, binding=False)
    k = np.flatnonzero(rep.codes >= TENSION_MIN)
    assert k.size > 10
    tr = esd["left"]
    m, t, lo, hi = closest_tensions(d, tr.positions[k], tr.rotations[k], tr.forces[k], tr.torques[k])
    np.testing.assert_allclose(m, rep.margin[k], atol=1e-6, rtol=1e-6)
    # the distribution solves the equilibrium and sits |s| beyond the limits it names
    A, w = equilibrium_system(d, tr.positions[k], tr.rotations[k], tr.forces[k], tr.torques[k])
    np.testing.assert_allclose(np.einsum("nij,nj->ni", A, t), -w, atol=1e-7)
    assert np.all(t >= d.tension.min + m[:, None] - 1e-6) and np.all(t <= d.tension.max - m[:, None] + 1e-6)
    np.testing.assert_allclose(t[lo], np.broadcast_to(d.tension.min + m[:, None], t.shape)[lo], atol=1e-5)
    assert np.all(lo.any(axis=1) | hi.any(axis=1))
    # codes follow the limits
    assert np.all((rep.codes[k] == TENSION_MIN) == (lo.any(1) & ~hi.any(1)))
    assert np.all((rep.codes[k] == TENSION_MAX) == (~lo.any(1) & hi.any(1)))


def _track(P, R, F=None):
    P = np.atleast_2d(P)
    R = np.broadcast_to(R, (P.shape[0], 3, 3))
    F = np.zeros_like(P) if F is None else np.broadcast_to(F, P.shape)
    return Track(np.arange(P.shape[0], dtype=float), P, R, F)


def test_each_cause_on_constructed_poses():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    assert miss_causes(d, _track(p, R)).codes.tolist() == [COVERED]
    # origin radially outside
    assert miss_causes(d, _track(p + [0, 0.04, 0], R)).codes.tolist() == [ORIGIN_RADIAL]
    # origin axially outside (proximal of the scaffold), radially inside
    assert miss_causes(d, _track(p - [0.2, 0, 0], R)).codes.tolist() == [ORIGIN_AXIAL]
    # origin inside near the wall, tool tilted toward it: the far attachment (60 mm) leaves the wall
    tilt = cyclopt.rotations.rot_z(np.radians(30.0))
    o = np.array([0.03, 0.0, 0.0]) + np.array([0.0, 0.01, 0.0])
    tip = o + d.tool.length * tilt[:, 0]
    assert miss_causes(d, _track(tip, tilt)).codes.tolist() == [ATTACHMENT_OUTSIDE]
    # a pulling load beyond what 60 N tendons hold: t_max binds
    big = miss_causes(d, _track(p, R, F=[-500.0, 0.0, 0.0]))
    assert big.codes[0] in (TENSION_MAX, TENSION_MIN_MAX) and big.at_max[0].any()
    # every attachment at the tool origin: no moment rows, rank(A) ≤ 3
    flat = d.replace(tendons=[{"theta": t.theta, "feed_x": t.feed_x, "attach": 0.0} for t in d.tendons])
    p0, R0 = cyclopt.home_pose(flat)
    assert miss_causes(flat, _track(p0, R0)).codes.tolist() == [RANK_DEFICIENT]


def test_report_dict_and_text():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    rep = miss_causes(d, _track(np.stack([p, p + [0, 0.04, 0]]), R))
    out = rep.to_dict()
    assert out["codes"] == [0, 1] and out["counts"]["origin_radial"] == 1 and out["cause_names"] == list(CAUSES)
    assert abs(sum(out["percent"].values()) - 100.0) < 1e-9
    assert "tool origin outside the scaffold (radially)" in rep.format()
    import json

    json.dumps(out)  # JSON-ready


def test_binding_constraints_finds_the_closest_pair():
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    opt = ObjectiveOptions(clearance=1e-3, near=5e-3)
    b = binding_constraints(d, _track(p, R), opt)
    from cyclopt.problem.constraints import tendon_distances

    dist, pairs = tendon_distances(d, p[None], R[None], clearance=1e-3, near=5e-3)
    assert b["pairs"][0]["distance_m"] == pytest.approx(dist.min())
    q = int(np.argmin(dist[0]))
    assert b["pairs"][0]["pair"] in ([int(pairs[q, 0]) + 1, int(pairs[q, 1]) + 1],)
    assert b["n_binding"] == 0  # the standard at home keeps millimetres of clearance
    # a huge clearance makes every pair bind
    b2 = binding_constraints(d, _track(p, R), ObjectiveOptions(clearance=0.05, near=5e-3))
    assert b2["n_binding"] == 15 and all(e["slack_m"] < 0 for e in b2["pairs"])


def test_evaluate_cli_prints_and_carries_misses(tmp_path):
    import json

    from typer.testing import CliRunner

    from cyclopt.cli import app
    from cyclopt.data.taskspace import TaskSpace

    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    P = np.stack([p, p + [0, 0.04, 0], p - [0.2, 0, 0], p])
    # 190 N: beyond what 1-60 N tendons hold, below the 200 N the task check calls implausible
    F = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [-190.0, 0, 0]])
    TaskSpace({"left": Track(np.arange(4.0), P, np.broadcast_to(R, (4, 3, 3)), F)}).save(tmp_path / "t.npz")
    cyclopt.save_design(d, tmp_path / "d.json")
    args = ["evaluate", str(tmp_path / "d.json"), str(tmp_path / "t.npz"), "--method", "numpy", "--step-mm", "8",
            "--yaw-deg", "0", "--pitch-deg", "0", "--clearance-mm", "0.5"]
    r = CliRunner().invoke(app, [*args, "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    m = out["misses"]
    assert m["codes"][:3] == [COVERED, ORIGIN_RADIAL, ORIGIN_AXIAL] and m["codes"][3] in (TENSION_MAX, TENSION_MIN_MAX)
    assert m["n_uncovered"] == 3 and m["binding"]["clearance_m"] == pytest.approx(5e-4)
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0 and "miss causes (3 of 4 samples uncovered)" in r.output and "tendons 1-2" in r.output


def test_misses_report_section(tmp_path):
    from types import SimpleNamespace

    from cyclopt.report.page import Figures
    from cyclopt.report.misses import case_misses, render_misses_page

    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    P = np.stack([p, p + [0, 0.04, 0], p - [0.2, 0, 0], p, p])
    F = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [-500.0, 0, 0], [0, 0, 0]])
    rep = miss_causes(d, Track(np.arange(5.0), P, np.broadcast_to(R, (5, 3, 3)), F)).to_dict()
    assert rep["times_s"] == [0.0, 1.0, 2.0, 3.0, 4.0] and rep["view"]["index"] == [0, 1, 2, 3, 4]
    case = SimpleNamespace(standard=SimpleNamespace(misses=rep), optimised=SimpleNamespace(misses=rep))
    figs = Figures()
    html = case_misses(0, case, figs)
    assert 'data-cause="origin_radial">1<' in html and "uncovered, all causes" in html
    assert len(figs.blocks) == 2 and "case0-miss-strip" in html and "case0-miss-3d" in html
    # a case without miss data adds nothing (results written before issue 11)
    empty = SimpleNamespace(standard=SimpleNamespace(misses=None), optimised=SimpleNamespace(misses=None))
    assert case_misses(0, empty, figs) == ""
    page = render_misses_page({"optimised": rep}, title="t")
    assert page.startswith("<!DOCTYPE html>") and "Closest tendon pairs" in page
