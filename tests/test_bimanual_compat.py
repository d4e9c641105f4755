"""Compatibility report and the study-level bimanual functions."""

import json
import math

import numpy as np
import pytest

from cyclopt.study.bimanual import compatibility_table, reduce_synchronised
from cyclopt.study.plan import bimanual_plan, joint_plan
from cyclopt.bimanual.collisions import check_collisions
from cyclopt.bimanual.compat import compatibility
from cyclopt.bimanual.problem import sample_margins
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.design import standard_design
from cyclopt.kinematics import home_pose
from cyclopt.problem import ObjectiveOptions
from cyclopt.rotations import matrix_from_yaw_pitch_roll

OPTS = ObjectiveOptions(method="numpy")


def turned(design, angle):
    return design.replace(tendons=[dict(t.model_dump(), theta=float(np.mod(t.theta + angle, 2 * np.pi)))
                                   for t in design.tendons])


def recording(n=30, seed=0, rate_right=None):
    rng = np.random.default_rng(seed)
    d = standard_design()
    p0, R0 = home_pose(d)
    out = {}
    for h, s, rate in (("left", 0.006, 10.0), ("right", -0.006, rate_right or 10.0)):
        t = np.arange(n) / rate
        P = p0 + [0, s, 0] + 0.004 * np.column_stack([np.sin(t), np.cos(2 * t), np.sin(3 * t)])
        R = matrix_from_yaw_pitch_roll(rng.normal(0, 0.1, (n, 3))) @ R0
        out[h] = Track(t, P, R, rng.normal(0, 0.2, (n, 3)))
    return TaskSpace(out)


def test_report_agrees_with_the_checks_and_is_json():
    ts = recording()
    pair = {"left": standard_design(), "right": turned(standard_design(), math.pi / 3)}
    rep = compatibility(pair, ts, objective={"left": OPTS, "right": OPTS}, n_frames=10)
    json.dumps(rep)  # JSON-ready
    col = check_collisions(pair, ts.tracks, overtube_radius=rep["overtube_radius_m"])
    assert rep["collisions"]["n_samples"] == col.n_colliding
    assert rep["collisions"]["share"] == pytest.approx(col.n_colliding / len(ts["left"]))
    assert rep["holes"]["n_conflicts"] == 0
    assert rep["compatible"] == (col.n_colliding == 0)
    m = {h: sample_margins(pair[h], ts[h], OPTS) for h in pair}
    joint = (m["left"] >= 0) & (m["right"] >= 0) & ~col.collides
    assert rep["coverage"]["joint_pct"] == pytest.approx(100 * joint.mean())
    w = rep["worst"]
    assert w["gap_m"] == pytest.approx(col.min_gap[w["kind"]][w["sample"]])
    assert w["time_s"] == pytest.approx(ts["left"].times[w["sample"]])
    f = rep["frames"]
    assert len(f["sample"]) == len(f["collides"]) == len(f["positions_m"]["right"])
    assert all(col.collides[k] == c for k, c in zip(f["sample"], f["collides"]))


def test_report_synchronises_tracks_of_other_rates():
    ts = recording(n=40, rate_right=12.0)
    rep = compatibility({"left": standard_design(), "right": turned(standard_design(), 1.0)}, ts, n_frames=0)
    assert rep["n_samples"] < 40  # left's times within the right's span
    assert "frames" not in rep


def test_standard_pair_reports_its_hole_conflicts():
    rep = compatibility({"left": standard_design(), "right": standard_design()}, recording(), n_frames=0)
    assert rep["holes"]["n_conflicts"] == 6 and not rep["compatible"]
    assert rep["holes"]["min_spacing_m"] == 0.0


def test_compatibility_table_groups_case_results():
    from cyclopt.study.config import load_preset

    cfg = load_preset("full")
    ts = recording()
    d = standard_design()
    cases = [{"instrument": h, "case": "c", "bowel_diameter_m": 0.07,
              "standard": {"design": d.to_dict()},
              "optimised": {"design": (d if h == "left" else turned(d, 1.0)).to_dict()}} for h in ("left", "right")]
    cases.append({"instrument": "left", "case": "lonely", "standard": {"design": d.to_dict()},
                  "optimised": {"design": d.to_dict()}})
    rows = compatibility_table(bimanual_plan(cfg), ts, cases, n_frames=0)
    assert [r["case"] for r in rows] == ["c"]
    assert rows[0]["standard"]["holes"]["n_conflicts"] == 6
    assert rows[0]["optimised"]["holes"]["n_conflicts"] == 0
    assert set(rows[0]["optimised"]["coverage"]["hand_pct"]) == {"left", "right"}


def test_reduce_synchronised_keeps_closest_approach_and_budget():
    ts = recording(n=400)
    tr = ts.tracks
    idx = reduce_synchronised(tr, 60)
    assert idx.size <= 60 and np.all(np.diff(idx) > 0)
    closest = int(np.argmin(np.linalg.norm(tr["left"].positions - tr["right"].positions, axis=1)))
    assert closest in idx


def test_run_bimanual_case_writes_compares_and_resumes(tmp_path):
    from cyclopt.study.bimanual import run_bimanual_case
    from cyclopt.bimanual.design import load_bimanual
    from cyclopt.study.config import CaseConfig, load_preset

    cfg = load_preset("quick")
    ts = recording(n=40)
    case = CaseConfig(name="double curvature, 70 mm", curvature="double", bowel_diameter_mm=70.0)
    d = standard_design()
    std = {"left": d, "right": d}
    sep = {"left": d, "right": turned(d, 1.0)}
    msgs = []
    plan, jp = bimanual_plan(cfg), joint_plan(cfg, case)
    res = run_bimanual_case(plan, jp, ts, separate=sep, standard=std, max_evals=40, out=tmp_path,
                            echo=msgs.append, n_frames=5, max_samples=15, verify=True)
    json.dumps(res)
    assert set(res) >= {"joint", "separate", "standard", "joint_design", "optimiser"}
    o = res["optimiser"]
    assert o["n_samples"] <= 15 and o["rounds"] in (1, 2)
    assert o["nfev"] == (40 if o["rounds"] == 2 else 30) and o["added_samples"] <= 120
    assert res["standard"]["summary"]["hole_conflicts"] == 6
    joint = load_bimanual(tmp_path / "designs" / "bimanual-double-curvature-70-mm-joint.json")
    assert joint.to_dict() == res["joint_design"]
    # the kept joint design is never worse on the full recording than the separate pair it started from
    from cyclopt.study.bimanual import _pair_vector, build_bimanual_problem

    _, full = build_bimanual_problem(plan, jp, ts, max_samples=15)
    assert full(full.space.from_designs(joint)) <= full(_pair_vector(full, sep)) + 1e-12
    again = run_bimanual_case(plan, jp, ts, separate=sep, standard=std, max_evals=40, out=tmp_path, resume=True,
                              echo=msgs.append)
    assert again == res and "finished earlier" in msgs[-1]


def test_run_bimanual_assembles_the_report_entry(tmp_path):
    from cyclopt.study.bimanual import run_bimanual
    from cyclopt.report.bimanual import bimanual_section
    from cyclopt.report.page import Figures
    from cyclopt.study.config import load_preset

    cfg = load_preset("quick")
    cfg = cfg.model_copy(update={"task": cfg.task.model_copy(update={"max_samples": 12})})
    ts = recording(n=30)
    d = standard_design()
    name = cfg.cases[0].name
    cases = [{"instrument": h, "case": name, "bowel_diameter_m": 0.07, "standard": {"design": d.to_dict()},
              "optimised": {"design": (d if h == "left" else turned(d, 1.0)).to_dict()}} for h in ("left", "right")]
    from cyclopt.study.config import BimanualConfig

    bcfg = BimanualConfig(joint_cases=[name, "not a case"], max_evals=30, overtube_radius_mm=1.5)
    res = run_bimanual(bimanual_plan(cfg.model_copy(update={"bimanual": bcfg})), ts, cases, out=tmp_path,
                       echo=lambda s: None)
    assert res["options"]["overtube_radius"] == 0.0015
    json.dumps(res)
    assert len(res["compatibility"]) == 1 and len(res["joint"]) == 1
    html = bimanual_section(res, Figures())
    assert "Joint design" in html and "Are the separately designed" in html
