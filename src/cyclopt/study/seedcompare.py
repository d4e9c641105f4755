"""The seed's comparison on the seed's terms (issue 12): shape table, area sensitivity, causes of small areas.

- :func:`shape_table`: each qualitative claim of the seed's case study, the
  seed's numbers, ours, whether it holds for ours, and why.
- :func:`area_sensitivity`: a design's dexterous cross-section area (cm²) for
  an orientation set of ±5°, ±10°, ±15° yaw and pitch (the headline tables use
  the study's ``[workspace] yaw_deg``, ±5° in the presets).
- :func:`dexterous_area_variant` and :func:`area_causes`: the same area with
  one modelling choice switched at a time (tension floor, tool-origin rule,
  load, the point the tool pivots about, the plane, the orientation set's
  reference), to find why our areas are smaller than the seed's;
  ``bench/areas.py`` prints the table.

The task-space is synthetic (docs/data.md): every number these functions
give for the case study depends on it.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> problem = DesignProblem(DesignSpace.for_design(d), Track(np.zeros(1), p[None], R[None], np.zeros((1, 3))),
...                         ObjectiveOptions(method="numpy", grid_step=0.005, dexterous_yaw=0.0, dexterous_pitch=0.0))
>>> s = area_sensitivity(problem, d, ranges_deg=(0, 15))
>>> s[0] > s[15]
True
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..data.taskspace import Track
from ..design import Design
from ..feasibility import tension_margin
from ..kinematics import bend_rotation, tip_pose_from_tool_pose, tool_pose_from_tip_pose
from ..problem import DesignProblem
from ..reference import seed_reference
from ..report.schema import CASE_NAMES, load_results, validate_results
from ..rotations import matrix_from_quaternion, yaw_pitch_roll_from_matrix
from ..statics import PointLoad
from ..workspace import dexterous_feasible, inside_scaffold, mean_rotation, orientation_grid, plane_grid, task_coverage

__all__ = [
    "CAUSE_SWITCHES",
    "SENSITIVITY_RANGES_DEG",
    "area_causes",
    "area_sensitivity",
    "causes_entry",
    "dexterous_area_variant",
    "paper_claims",
    "design_extras",
    "sensitivity_entry",
    "shape_table",
    "shape_table_markdown",
]

#: ± yaw and pitch ranges of the sensitivity table, degrees.
SENSITIVITY_RANGES_DEG = (5, 10, 15)


# ------------------------------------------------------------------ areas
def area_sensitivity(problem, design: Design, ranges_deg: Iterable[float] = SENSITIVITY_RANGES_DEG) -> dict:
    """Dexterous cross-section area of ``design`` for several orientation ranges.

    The problem's own definition (:meth:`cyclopt.problem.DesignProblem.workspace`
    with ``position_weight = 0``: plane, grid, load, tool-origin rule, the
    set about the task's mean orientation) with only the ± yaw/pitch range
    changed (the orientation step stays the problem's).

    Parameters
    ----------
    problem : cyclopt.problem.DesignProblem
    design : Design
    ranges_deg : iterable of float
        ± yaw and pitch, degrees.

    Returns
    -------
    dict
        ``range_deg → area`` in cm² (keys as given, e.g. ``{5: 2.1, 10: 0.4, 15: 0.0}``).
    """
    out = {}
    for r in ranges_deg:
        opt = problem.options.model_copy(update={"dexterous_yaw": math.radians(r), "dexterous_pitch": math.radians(r),
                                                 "position_weight": 0.0})
        p = DesignProblem(problem.space, problem.track, opt)
        out[r] = float(p.workspace(design, "area")[0]) * 1e4
    return out


def _orientation_set(reference, half_range: float, step: float) -> np.ndarray:
    return orientation_grid(reference, half_range, half_range, step)


def dexterous_area_variant(design: Design, *, plane_x: float, radius: float, step: float, reference,
                           half_range: float, orientation_step: float = math.radians(5),
                           weights: list[PointLoad] | None = None, inside: bool = True, pivot: str = "tip",
                           method: str = "numba") -> float:
    """Dexterous cross-section area (cm²) with the modelling choices as arguments.

    A grid position q of the plane ``x = plane_x`` (disc of ``radius``, ``step``)
    counts when, for every orientation R of the yaw × pitch grid of
    ± ``half_range`` about ``reference``, the pose is feasible with zero tip
    load plus ``weights`` (and, with ``inside``, the tool inside the scaffold).

    ``pivot="tip"`` (the project's definition, MODEL.md): the tip stays at q and
    the tool turns about it, so a 100 mm tool's origin swings by 100 mm × angle.
    ``pivot="attachments"``: q is the tip position at ``reference``; the tool
    turns about its attachment centroid (the point the tendons hold), so the
    tip moves and the overtube's attachments barely do.

    Parameters
    ----------
    design : Design
    plane_x, radius, step : float
        m.
    reference : (3, 3)
        Centre of the orientation set (tip rotation).
    half_range, orientation_step : float
        rad.
    weights : list of PointLoad, optional
    inside : bool
        The tool-origin rule (:func:`cyclopt.workspace.inside_scaffold`).
    pivot : {"tip", "attachments"}

    Returns
    -------
    float
        cm².
    """
    Q = np.asarray(plane_grid(plane_x, radius, step))
    O = _orientation_set(reference, half_range, orientation_step)
    if pivot == "tip":
        ok = dexterous_feasible(design, Q, O, weights=weights, method=method, inside_scaffold=inside)
        return float(ok.sum()) * step * step * 1e4
    if pivot != "attachments":
        raise ValueError(f"pivot must be 'tip' or 'attachments', got {pivot!r}")
    tool = design.tool
    R0 = np.asarray(reference, float)
    o0, RT0 = tool_pose_from_tip_pose(tool, Q, np.broadcast_to(R0, (len(Q), 3, 3)))
    pbar = float(design.attach.mean())
    k = o0 + pbar * RT0[:, :, 0]  # (M, 3) the pivot: attachment centroid at the reference
    Rb = bend_rotation(tool)
    M, K = len(Q), len(O)
    RT = np.einsum("kij,lj->kil", O, Rb)  # R_T = R_tip R_bᵀ, (K, 3, 3)
    RT_all = np.broadcast_to(RT, (M, K, 3, 3)).reshape(-1, 3, 3)
    o_all = (k[:, None, :] - pbar * RT[None, :, :, 0]).reshape(-1, 3)
    P, R = tip_pose_from_tool_pose(tool, o_all, RT_all)
    zeros = np.zeros((len(P), 3))
    m = tension_margin(design, P, R, zeros, zeros, weights=weights, method=method, threads=1)
    ok = m >= 0.0
    if inside:
        ok &= inside_scaffold(design, P, R)
    covered = np.asarray(ok.reshape(M, K).all(axis=1))
    return float(covered.sum()) * step * step * 1e4


#: The switches of :func:`area_causes`, in order: name → what changes.
CAUSE_SWITCHES = {
    "ours": "the headline definition: tip pivots, set about the task's mean orientation, plane at the task "
            "centroid, t_min as designed, the tool-origin rule, the case's load",
    "t_min = 0 N": "tension floor 0 N instead of 1 N",
    "no tool-origin rule": "tool origin and attachments may lie outside the scaffold",
    "zero load": "no weight on the overtube (the right knife's 0.1 N dropped)",
    "pivot at attachments": "the tool turns about its attachment centroid, not its tip",
    "best plane": "the largest cross-section over planes x = task centroid ± 20 mm (5 mm steps)",
    "set about the tool's home": "orientation set about the tip rotation with the overtube along the "
                                 "scaffold axis (R_T = I), not the task's mean orientation",
    "all switched": "every switch above at once",
}


def area_causes(problem, design: Design, ranges_deg: Iterable[float] = (0, 5, 10, 15), *,
                step: float | None = None, switches: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """The dexterous cross-section area with each modelling choice switched, one at a time.

    Parameters
    ----------
    problem : cyclopt.problem.DesignProblem
        Gives the task (plane, mean orientation), the bowel radius of the grid,
        the orientation step and the load (its ``workspace_load`` weights).
    design : Design
    ranges_deg : iterable of float
        ± yaw and pitch of the orientation set, degrees (0: constant orientation).
    step : float, optional
        Grid step, m (default the problem's).
    switches : iterable of str, optional
        Names of :data:`CAUSE_SWITCHES` (default all).

    Returns
    -------
    list of dict
        One per switch: ``switch``, ``detail``, ``area_cm2`` (``range_deg → cm²``).
    """
    opt = problem.options
    step = opt.grid_step if step is None else float(step)
    weights = opt.workspace_weights()
    base = {"plane_x": problem.plane_x, "radius": problem.grid_radius, "step": step, "reference": problem.reference,
                "orientation_step": opt.orientation_step, "weights": weights, "inside": True, "pivot": "tip",
                "method": opt.method}
    home = bend_rotation(design.tool)
    names = list(CAUSE_SWITCHES) if switches is None else list(switches)
    rows = []
    for name in names:
        if name not in CAUSE_SWITCHES:
            raise ValueError(f"unknown switch {name!r}; one of {list(CAUSE_SWITCHES)}")
        d, kw = design, dict(base)
        planes: Any = [0.0]  # a list or an array of plane offsets, m
        every = name == "all switched"
        if name == "t_min = 0 N" or every:
            d = d.replace(tension={"min": 0.0, "max": d.tension.max})
        if name == "no tool-origin rule" or every:
            kw["inside"] = False
        if name == "zero load" or every:
            kw["weights"] = None
        if name == "pivot at attachments" or every:
            kw["pivot"] = "attachments"
        if name == "best plane" or every:
            planes = np.arange(-0.02, 0.02 + 1e-12, 0.005)
        if name == "set about the tool's home" or every:
            kw["reference"] = home
        areas = {}
        for r in ranges_deg:
            vals = []
            for dx in planes:
                kw2 = dict(kw, plane_x=base["plane_x"] + float(dx), half_range=math.radians(r))
                vals.append(dexterous_area_variant(d, **kw2))
            areas[r] = max(vals)
        rows.append({"switch": name, "detail": CAUSE_SWITCHES[name], "area_cm2": areas})
    return rows


# ------------------------------------------------------------- shape table
def _case(results, instrument: str, case: str):
    for c in results.cases:
        if c.instrument == instrument and c.case == case:
            return c
    return None


def _fmt(v, unit="%"):
    return "—" if v is None else (f"{v:.1f} %" if unit == "%" else f"{v:.2f} {unit}")


def _task_track(c) -> Track | None:
    t = c.task
    if t is None or t.quaternions_wxyz is None or t.forces_n is None:
        return None
    P = np.asarray(t.positions_m, float)
    R = matrix_from_quaternion(np.asarray(t.quaternions_wxyz, float))
    F = np.asarray(t.forces_n, float)
    times = np.asarray(t.times_s, float) if t.times_s is not None else np.arange(len(P), dtype=float)
    return Track(times, P, R, F)


def _mean_yaw_pitch_deg(c) -> tuple[float, float] | None:
    tr = _task_track(c)
    if tr is None:
        return None
    ypr = np.degrees(yaw_pitch_roll_from_matrix(mean_rotation(tr.rotations)))
    return float(ypr[0]), float(ypr[1])


def _load_sensitivity(c, extreme_force) -> dict[str, float] | None:
    """Coverage (%) of the case's optimised design on its stored task samples under other loads."""
    tr = _task_track(c)
    if tr is None:
        return None
    d = c.optimised.to_design()
    F = tr.forces
    variants = {"measured": F, "zero": np.zeros_like(F), "reversed": -F,
                "seed's extreme force": np.broadcast_to(np.asarray(extreme_force, float), F.shape).copy()}
    out = {}
    for name, f in variants.items():
        t2 = Track(tr.times, tr.positions, tr.rotations, f)
        # one thread: the report is built while the static figures render in a second process
        out[name] = float(task_coverage(d, t2, loads="measured", check_frame=False, threads=1).percent)
    return out


def shape_table(results) -> list[dict[str, Any]]:
    """Each qualitative claim of the seed's case study, checked on our results.

    Parameters
    ----------
    results : cyclopt.report.schema.Results or dict
        A ``cyclopt run`` result (results.json).

    Returns
    -------
    list of dict
        One per claim (a)–(f) of issue 12: ``id``, ``claim``, ``seed`` (the
        seed's numbers, text), ``ours`` (text), ``holds`` (True, False, or None
        when our results lack what the claim needs) and ``why``.
    """
    res = validate_results(results)
    ref = seed_reference()
    tabs = ref["tables"]
    rows = []

    def row(id_, claim, seed, ours, holds, why):
        rows.append({"id": id_, "claim": claim, "seed": seed, "ours": ours, "holds": holds, "why": why})

    pairs = [(i, k) for i in ("right", "left") for k in CASE_NAMES]
    have = [(i, k, _case(res, i, k)) for i, k in pairs]
    have = [(i, k, c) for i, k, c in have if c is not None]

    # (a) optimised % >= standard %
    fails = [f"{i}/{k}" for i, k, c in have if c.optimised.task_coverage_pct < c.standard.task_coverage_pct - 1e-9]
    paper_ok = all(tabs[i][k]["optimised_pct"] >= tabs[i][k]["standard_pct"] for i, k in pairs)
    order = " (cases in the order right single 70 mm, double 70 mm, double 60 mm, then left the same)"
    row("a", "the optimised design reaches at least as much of the task as the standard, in all six cases" + order,
        f"{'holds' if paper_ok else 'fails'}: optimised − standard = "
        + ", ".join(f"{tabs[i][k]['optimised_pct'] - tabs[i][k]['standard_pct']:+.1f}" for i, k in pairs) + " pts",
        f"{len(have) - len(fails)}/{len(have)} cases; optimised − standard = "
        + ", ".join(f"{c.optimised.task_coverage_pct - c.standard.task_coverage_pct:+.1f}" for _, _, c in have)
        + " pts",
        None if len(have) < 6 else not fails,
        "by construction for ours: the standard's vector is in the first swarm and the kept design is never "
        "worse on the full task" + (f"; fails in {fails}" if fails else ""))

    # (b) optimised area < standard area
    smaller = [(i, k) for i, k, c in have if c.optimised.area_cm2 < c.standard.area_cm2]
    row("b", "the optimised design's dexterous area is smaller than the standard's in all six cases "
             "(the optimisation customises the workspace to the task)" + order,
        "holds: optimised / standard area = "
        + ", ".join(f"{tabs[i][k]['optimised_cm2'] / tabs[i][k]['standard_cm2']:.2f}" for i, k in pairs),
        f"{len(smaller)}/{len(have)} cases; optimised / standard area = "
        + ", ".join("—" if c.standard.area_cm2 == 0 else f"{c.optimised.area_cm2 / c.standard.area_cm2:.2f}"
                    for _, _, c in have),
        None if len(have) < 6 else len(smaller) == 6,
        ("not smaller in " + ", ".join(f"{i}/{k}" for i, k, c in have if (i, k) not in smaller) + "; "
         if len(smaller) < len(have) else "")
        + "our objective ranks by coverage first and maximises the dexterous area only once the whole task is "
          "reached, so below full coverage the area is a by-product of the search for reach, free to move "
          "either way")

    # (c) standard double >> standard single (70 mm)
    parts_s, parts_o, diffs = [], [], []
    for i in ("right", "left"):
        s, d = tabs[i]["single curvature, 70 mm"], tabs[i]["double curvature, 70 mm"]
        parts_s.append(f"{i} {s['standard_pct']:.1f} → {d['standard_pct']:.1f} %")
        cs, cd = _case(res, i, "single curvature, 70 mm"), _case(res, i, "double curvature, 70 mm")
        if cs is not None and cd is not None:
            parts_o.append(f"{i} {cs.standard.task_coverage_pct:.1f} → {cd.standard.task_coverage_pct:.1f} %")
            diffs.append(cd.standard.task_coverage_pct - cs.standard.task_coverage_pct)
    angles = []
    for i in ("right", "left"):
        c = _case(res, i, "double curvature, 70 mm")
        ang = None if c is None else _mean_yaw_pitch_deg(c)
        if ang is not None:
            angles.append(f"{i} yaw {ang[0]:.1f}°, pitch {ang[1]:.1f}°")
    row("c", "the standard with double curvature reaches far more than with single curvature (70 mm); "
             "'far': ≥ 20 percentage points for both instruments",
        "holds: " + "; ".join(parts_s), "; ".join(parts_o) or "—",
        None if len(diffs) < 2 else all(v >= 20.0 for v in diffs),
        "the standards differ by their bend (the seed's §IV-C standard: single matches the pitch seen from "
        "the tip, double both angles), which matters as much as the task's mean orientation departs from the "
        "scaffold axis; ours: " + ("; ".join(angles) + " (synthetic task)" if angles else "—")
        + ("; double − single standard: " + ", ".join(f"{v:+.1f}" for v in diffs) + " pts" if diffs else ""))

    # (d) right optimised does better at 60 mm than at 70 mm
    s60, s70 = tabs["right"]["double curvature, 60 mm"], tabs["right"]["double curvature, 70 mm"]
    c60, c70 = _case(res, "right", "double curvature, 60 mm"), _case(res, "right", "double curvature, 70 mm")
    holds = None if c60 is None or c70 is None else c60.optimised.task_coverage_pct > c70.optimised.task_coverage_pct
    row("d", "the right instrument's optimised design does better in the 60 mm bowel than in the 70 mm one "
             "(double curvature)",
        f"holds: {s60['optimised_pct']:.1f} % (60 mm) vs {s70['optimised_pct']:.1f} % (70 mm); its standard "
        f"does worse ({s60['standard_pct']:.1f} vs {s70['standard_pct']:.1f} %)",
        "—" if holds is None else f"{c60.optimised.task_coverage_pct:.1f} % (60 mm) vs "
                                  f"{c70.optimised.task_coverage_pct:.1f} % (70 mm); standard "
                                  f"{c60.standard.task_coverage_pct:.1f} vs {c70.standard.task_coverage_pct:.1f} %",
        holds,
        "not measured here; a hypothesis: a narrower scaffold puts the feeding points closer to the "
        "overtube (steeper tendons, more lateral force per newton), which helps a weight-only load, "
        "while a task near the wall loses room")

    # (e) baseline ratio 1.41 with both reaching the whole task
    sb = ref["baseline_dexterous_volume_cm3"]
    b = res.baseline
    if b is None:
        row("e", "baseline: optimised / standard dexterous volume 1.41, both reaching the whole task",
            f"{sb['optimised']:.2f} / {sb['standard']:.2f} cm³ = {sb['optimised'] / sb['standard']:.2f}", "—", None,
            "no baseline in these results")
    else:
        full = (b.standard.task_coverage_pct or 0) >= 100 - 1e-9 and (b.optimised.task_coverage_pct or 0) >= 100 - 1e-9
        row("e", "baseline: the optimised design's dexterous volume is clearly larger (seed: ×1.41), both reaching "
                 "the whole task; 'clearly': ×1.2 or more",
            f"{sb['optimised']:.2f} / {sb['standard']:.2f} cm³ = {sb['optimised'] / sb['standard']:.2f}, both 100 %",
            f"{b.optimised.dexterous_volume_cm3:.2f} / {b.standard.dexterous_volume_cm3:.2f} cm³ = {b.ratio:.2f}; "
            f"reached {_fmt(b.standard.task_coverage_pct)} / {_fmt(b.optimised.task_coverage_pct)}",
            bool(full and b.ratio >= 1.2),
            ("both reach the mock-up task; " if full else "not both reach the mock-up task; ")
            + "the ratio depends on the optimiser's budget and on the dexterous set ("
            + ("—" if b.orientation_range_deg is None else f"±{b.orientation_range_deg:g}°")
            + " about the task's mean orientation here); docs/casestudy.md discusses it")

    # (f) the left single-curvature optimum holds only for specific forces
    c = _case(res, "left", "single curvature, 70 mm")
    ext = ref["extreme_pose_external_force_N"]
    sens = None if c is None else _load_sensitivity(c, ext)
    if sens is None:
        row("f", "the left single-curvature optimum holds only for the measured forces", f"extreme pose force "
            f"{ext} N", "—", None, "the results hold no task samples with forces for this case")
    else:
        drop = {k: v for k, v in sens.items() if k != "measured" and v < sens["measured"] - 1e-9}
        row("f", "the left single-curvature optimum holds only for specific forces (other loads lose reach)",
            f"its optimum reaches 100 % with the measured loads; extreme pose force {np.round(ext, 2).tolist()} N",
            "reached with measured loads " + f"{sens['measured']:.1f} %; "
            + ", ".join(f"{k} {v:.1f} %" for k, v in sens.items() if k != "measured")
            + " (the stored task samples)",
            bool(drop),
            "each sample re-evaluated with no load, its load reversed, and the seed's extreme-pose force "
            "applied at every sample (in S): "
            + ("reach drops with " + ", ".join(drop) if drop else "reach does not drop: the design carries them all"))
    return rows


# ------------------------------------------------------ results.json entries
def sensitivity_entry(problem, design: Design, ranges_deg: Iterable[float] = SENSITIVITY_RANGES_DEG) -> dict[str, float]:
    """:func:`area_sensitivity` as results.json's ``area_sensitivity_cm2`` (keys: degrees as text)."""
    return {format(k, "g"): v for k, v in area_sensitivity(problem, design, ranges_deg).items()}


def causes_entry(problem, design: Design, ranges_deg: Iterable[float] = (0, 5, 10, 15), **kw) -> list[dict]:
    """:func:`area_causes` as results.json's ``area_causes`` (keys: degrees as text)."""
    return [dict(r, area_cm2={format(k, "g"): v for k, v in r["area_cm2"].items()})
            for r in area_causes(problem, design, ranges_deg, **kw)]


def design_extras(problem, design: Design, *, causes: bool = False) -> dict[str, Any]:
    """The optional results.json fields of one design: ``area_sensitivity_cm2`` and,
    with ``causes``, ``area_causes`` (a few seconds at a 2 mm grid; the standard's)."""
    out: dict[str, Any] = {"area_sensitivity_cm2": sensitivity_entry(problem, design)}
    if causes:
        out["area_causes"] = causes_entry(problem, design)
    return out


def paper_claims(results) -> list[dict[str, Any]]:
    """:func:`shape_table` as results.json's ``paper_claims`` (computed by the run, rendered by the report)."""
    return shape_table(results)


def shape_table_markdown(results) -> str:
    """:func:`shape_table` as a Markdown table (docs/casestudy.md)."""
    word = {True: "holds", False: "does not hold", None: "n/a"}
    lines = ["| | claim | seed | ours | verdict | why |", "|---|---|---|---|---|---|"]
    for r in shape_table(results):
        cells = [f"({r['id']})", r["claim"], r["seed"], r["ours"], f"**{word[r['holds']]}**", r["why"]]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m cyclopt.study.seedcompare OUT/results.json``: print the shape table (Markdown)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m cyclopt.study.seedcompare", description=main.__doc__)
    ap.add_argument("results", help="a run's results.json")
    args = ap.parse_args(argv)
    print(shape_table_markdown(load_results(args.results)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
