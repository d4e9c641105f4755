"""The ladder from the seed's reference model to ours (issue 23), one difference at a time.

For the standard and the optimised design of every case of a case-study run, on
that run's full task-space (SYNTHETIC unless the run's configuration names a
recording), the task coverage and the workspace measure after each step:

0. ``reference``: the seed's reference model as its code computes it
   (:mod:`cyclopt.seedmodel`): attachments on the overtube surface (r_t = 1.75 mm),
   placement by subtracting angles (roll of the task lost), moment column
   ``a_i × û_i`` with a_i unrotated, load moment ``f × r_ee`` unrotated, base-frame
   x moment row dropped; workspace = its tier-2 count (tool reference point on its
   grid, 5 orientations ±10°, zero load);
1. ``moments``: ``(R a_i) × û_i``;
2. ``load``: the load's true moment about o, ``(p_tip − o) × f`` (plus the measured
   tip torque, and ``(R s) × f`` for the weight on the overtube);
3. ``on axis``: attachments on the axis (radius 0), the moment about the tool axis
   dropped instead of the base-frame x moment (MODEL.md's 5 rows);
4. ``rigid``: the tool pose by our rigid inverse of the tool geometry (the task's
   full rotation, roll included) instead of β = α − γ;
5. ``inside``: the tool inside the scaffold (our origin rule, attachments inside the wall);
6. ``clearance``: our design constraints (3-D tendon clearance 1 mm, ...) instead of
   the reference's geometric checks (axial order, 5 mm bend rule, span);
7. ``orientations``: our workspace (dexterous area in the plane of the task centroid,
   our orientation set about the task's mean orientation, the case's load): the
   design's own evaluation, as results.json reports it.

Coverage is computed at every step, also where a geometric check fails (the
reference would then score −1.5 and not look at the task: the ``checks`` column says
so). The design is converted with :func:`cyclopt.seedmodel.from_design` (exact but the
attachment radius, which step 3 removes).

Run: ``PYTHONPATH=src python bench/seedladder.py --results RUN/results.json
[--out bench/seedladder-results.json] [--every K]``. The JSON it writes is what
docs/casestudy.md's table shows and what the report includes when the file lies
beside results.json (``seedladder.json``, written too) — the report renders it,
computes nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

STEPS = [
    ("reference", "the seed's reference model (its code's statics, placement, checks, tier-2 count)"),
    ("moments", "moment column (R a_i) × û_i (attachment vector rotated)"),
    ("load", "load moment (p_tip − o) × f, rotated, with the tip torque and the weight's moment"),
    ("on axis", "attachments on the axis; the moment about the tool axis dropped (MODEL.md rows)"),
    ("rigid", "rigid placement of the bend (our inverse kinematics, the task's roll kept)"),
    ("inside", "tool inside the scaffold (origin rule, attachments inside the wall)"),
    ("clearance", "our constraints (3-D tendon clearance) instead of axial order, 5 mm bend, span"),
    ("orientations", "our workspace: dexterous area, our orientation set, the case's load (= ours)"),
]


def ladder(design, track, weights, measured: bool, problem):
    """The ladder rows for one design on one track (SI inside; the rows in % and cm²/counts)."""
    from cyclopt import seedmodel as sm
    from cyclopt.kinematics import attachments_inside, tool_pose_from_tip_pose
    from cyclopt.problem.constraints import check_constraints
    from cyclopt.workspace import inside_scaffold

    conv = sm.from_design(design)
    rd, ox = conv.design, conv.origin_x
    par = sm.params_for_design(design)  # r_t = 1.75 mm, the reference's
    L = design.scaffold.length
    shift = np.array([L, 0.0, 0.0])
    P = track.positions - shift
    F = track.forces if measured else np.zeros_like(P)
    T = track.torques if measured else None
    # Our PointLoad acts at `at` from our origin, which sits at tool-frame x = origin_x.
    point = tuple((w.force, w.at + ox) for w in weights)
    loads = sm.ReferenceLoads(F, point, T)
    o_sub, R_sub = sm.tool_poses(rd, P, sm.angles_from_rotations(track.rotations))
    o_ours, R_ours = tool_pose_from_tip_pose(design.tool, track.positions, track.rotations)
    o_rig = o_ours - shift - ox * R_ours[:, :, 0]
    inside = (inside_scaffold(design, track.positions, track.rotations)
              & attachments_inside(design, track.positions, track.rotations))
    ref_checks = sm.geometry_failures(rd)
    viol = check_constraints(design, track.positions, track.rotations, method="numba")
    # With origin="coverage" (the studies') a tool origin outside the scaffold only misses
    # that sample (step 5), it does not disqualify the design.
    skip = {"origin"} if problem.options.origin == "coverage" else set()
    our_checks = [f"{k} {v * 1e3:.3g} mm" for k, v in viol.items() if v > 0 and k not in skip]
    variants = [sm.Variant(), sm.Variant(moments="rotated"), sm.Variant(moments="rotated", load="true"),
                sm.Variant(moments="rotated", load="true", attach_radius=0.0, rows="tool")]
    rows = []
    for k, (name, _) in enumerate(STEPS[:-1]):
        v = variants[min(k, 3)]
        o, R = (o_sub, R_sub) if k < 4 else (o_rig, R_ours)
        A, w = sm.equilibrium(rd, par, o, R, P, loads, v)
        ok = sm.feasible(A, w, design.tension.min, design.tension.max)
        if k >= 5:
            ok &= inside
        checks = ref_checks if k < 6 else our_checks
        rows.append({"step": name, "coverage_pct": 100.0 * float(ok.mean()), "tier2_count": sm.tier2_count(rd, par, v),
                     "area_cm2": None, "checks_failed": checks})
    ev = problem.evaluate_design(design)
    rows.append({"step": STEPS[-1][0], "coverage_pct": None if ev.coverage is None else 100.0 * ev.coverage,
                 "tier2_count": None,
                 "area_cm2": None if ev.workspace_area is None else ev.workspace_area * 1e4,
                 "checks_failed": [] if ev.band != 1 else [f"{k} {v * 1e3:.3g} mm" for k, v in
                                                           ev.violations.items() if v > 0]})
    return rows, conv


def run(results_path: Path, every: int = 1, echo=print):
    from cyclopt.study.build import build_problem, load_recording, point_loads, track_of
    from cyclopt.study.config import load_config
    from cyclopt.design import Design
    from cyclopt.report.schema import read_results_json

    results = read_results_json(results_path)
    run_dir = results_path.parent
    cfg = load_config(run_dir / "config.resolved.toml")
    echo(f"task-space of {run_dir} (synthetic: {cfg.task.synthetic}) ...")
    ts = load_recording(cfg.task)
    cases = {c.name: c for c in cfg.cases}
    table = []
    for entry in results["cases"]:
        inst, cname = entry["instrument"], entry["case"]
        icfg = cfg.instruments[inst]
        track = track_of(ts, inst)
        if every > 1:
            track = track.subset(np.arange(0, len(track), every))
        problem = build_problem(cfg, inst, cases[cname], track, position_weight=0.0)
        for which in ("standard", "optimised"):
            design = Design.from_dict(entry[which]["design"], f"{results_path}: {inst}/{cname}/{which}")
            t0 = time.perf_counter()
            rows, conv = ladder(design, track, point_loads(icfg), icfg.loads == "measured", problem)
            table.append({"instrument": inst, "case": cname, "design": which, "n_samples": len(track),
                          "results_coverage_pct": entry[which].get("task_coverage_pct"),
                          "results_area_cm2": entry[which].get("area_cm2"),
                          "origin_x_mm": conv.origin_x * 1e3, "approximations": conv.approximations,
                          "steps": rows})
            echo(f"{inst}/{cname}/{which} ({time.perf_counter() - t0:.1f} s): " + ", ".join(
                f"{r['step']} {_pct(r['coverage_pct'])}" for r in rows))
    return {"schema": "cyclopt-seedladder", "version": 1,
            "units": {"coverage_pct": "% of task samples", "area_cm2": "cm^2", "tier2_count": "grid positions "
                      "(the reference's tier 2; its objective is count/1000)", "origin_x_mm": "mm"},
            "null": "not computed at this step (tier-2 count: steps 0-6 only; area: step 7 only)",
            "synthetic": bool(cfg.task.synthetic), "results": str(results_path),
            "steps": [{"step": s, "what": w} for s, w in STEPS], "every": every, "rows": table}


def _pct(x):
    return "-" if x is None else f"{x:.1f} %"


def markdown(data) -> str:
    """The table of docs/casestudy.md: coverage % (tier-2 count) per step, area cm² at the last."""
    head = ["instrument / case / design"] + [s["step"] for s in data["steps"]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in data["rows"]:
        cells = [f"{r['instrument']} / {r['case']} / {r['design']}"]
        for s in r["steps"]:
            c = _pct(s["coverage_pct"])
            if s["tier2_count"] is not None:
                c += f" ({s['tier2_count']})"
            if s["area_cm2"] is not None:
                c += f", {s['area_cm2']:.2f} cm²"
            if s["checks_failed"]:
                c += " ✗"
            cells.append(c)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    from cyclopt._atomic import atomic_write_text

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=ROOT / "out" / "results.json",
                    help="results.json of a `cyclopt run` (its config.resolved.toml beside it; default: out/, "
                    "where `cyclopt run` writes)")
    ap.add_argument("--out", type=Path, default=HERE / "seedladder-results.json")
    ap.add_argument("--every", type=int, default=1, help="use every K-th task sample (1: all)")
    args = ap.parse_args(argv)
    if not args.results.is_file():
        sys.exit(f"error: {args.results}: no such results.json (run `cyclopt run --quick --out DIR` first)")
    data = run(args.results, args.every)
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    atomic_write_text(args.out, text)
    atomic_write_text(args.results.parent / "seedladder.json", text)
    print(markdown(data))
    print(f"wrote {args.out} and {args.results.parent / 'seedladder.json'}")


if __name__ == "__main__":
    main()
