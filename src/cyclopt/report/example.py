"""Example results, computed for real on small problems, to preview and test the report.

:func:`example_results` runs the whole chain at toy size: a short synthetic
trajectory per instrument, the standard configuration's L_att × L_entry grid
search, a few iterations of an elitist random search standing in for the
optimiser, workspace cross-sections and dexterous volumes on coarse grids,
and the tensions and margins along the task (``method="numpy"``). Every number
comes from :mod:`cyclopt` itself, but the sizes are tiny: these are NOT the
case study's results, and the report says so.

Examples
--------
>>> res = example_results(0, cases=1)
>>> res.cases[0].optimised.task_coverage_pct >= res.cases[0].standard.task_coverage_pct
True
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .. import feasibility, standard_design
from ..design import Design, DesignError
from ..kinematics import home_pose
from ..rotations import matrix_from_yaw_pitch_roll, quaternion_from_matrix
from ..statics import PointLoad
from .schema import CASE_NAMES, Results, array_to_list, collect_meta

__all__ = ["example_results"]

_CASES = [(inst, case) for inst in ("left", "right") for case in CASE_NAMES]
_METHOD = "numpy"


def _tool(case: str) -> dict:
    double = case.startswith("double")
    return {"bend_at": 0.07, "bend_y": float(np.deg2rad(20.0)), "bend_z": float(np.deg2rad(12.0)) if double else 0.0}


def _bowel(case: str) -> float:
    return 0.060 if case.endswith("60 mm") else 0.070


def _orientations(R_ref: np.ndarray, half_range_deg: float, k: int = 3) -> np.ndarray:
    a = np.deg2rad(np.linspace(-half_range_deg, half_range_deg, k))
    yaw, pitch = np.meshgrid(a, a, indexing="ij")
    ypr = np.stack([yaw.ravel(), pitch.ravel(), np.zeros(yaw.size)], axis=1)
    return matrix_from_yaw_pitch_roll(ypr) @ R_ref


class _Problem:
    """One instrument × case at toy size: the task, the loads, the workspace grids."""

    def __init__(self, instrument: str, case: str, rng: np.random.Generator, n_samples: int, grid: int):
        self.instrument, self.case = instrument, case
        self.radius = _bowel(case) / 2
        self.tool = _tool(case)
        nominal = standard_design(scaffold_radius=self.radius, **self.tool)
        p0, R0 = home_pose(nominal)
        s = np.linspace(0.0, 2.0 * np.pi, n_samples, endpoint=False)
        phase = rng.uniform(0, 2 * np.pi)
        amp = 0.35 * self.radius
        self.times = s / (2 * np.pi) * 20.0  # a 20 s pass
        self.positions = p0 + np.stack(
            [0.003 * np.sin(2 * s + phase), amp * np.sin(s), 0.8 * amp * np.sin(2 * s + 0.5)], axis=1
        ) + rng.normal(0, 3e-4, (n_samples, 3))
        ypr = np.stack([0.15 * np.sin(s + phase), 0.12 * np.cos(s), np.zeros_like(s)], axis=1)
        self.rotations = matrix_from_yaw_pitch_roll(ypr) @ R0
        if instrument == "left":  # grasper: tissue pulls back and down while lifting a flap
            self.forces = np.stack([-0.4 - 0.3 * np.sin(s) ** 2, 0.1 * np.sin(3 * s), -0.25 + 0.15 * np.cos(s)], axis=1)
            self.forces += rng.normal(0, 0.02, self.forces.shape)
            self.weights = None
            self.load = "measured tip loads (synthetic)"
        else:  # knife: no tip load, a 0.1 N weight on the overtube
            self.forces = np.zeros((n_samples, 3))
            self.weights = PointLoad(force=(0.0, 0.0, -0.1), at=self.tool["bend_at"] / 2)
            self.load = "0.1 N weight on the overtube"
        self.x_c = float(self.positions[:, 0].mean())
        R_ref = self.rotations[np.argmin(np.abs(ypr[:, :2]).sum(1))]
        self.R_set = _orientations(R_ref, 5.0)
        self.y = np.linspace(-self.radius, self.radius, 2 * grid + 1)
        self.z = self.y.copy()
        self.xs = self.x_c + np.linspace(-0.012, 0.012, grid)

    def coverage(self, d: Design) -> float:
        ok = feasibility.feasible(d, self.positions, self.rotations, self.forces, weights=self.weights, method=_METHOD)
        return 100.0 * float(ok.mean())

    def _dexterous(self, d: Design, pts: np.ndarray) -> np.ndarray:
        # a point is in the dexterous workspace when it is feasible at every orientation of the set
        m = len(self.R_set)
        P = np.repeat(pts, m, axis=0)
        R = np.tile(self.R_set, (len(pts), 1, 1))
        load = self.forces.mean(axis=0)
        ok = feasibility.feasible(d, P, R, load, weights=self.weights, method=_METHOD)
        return np.asarray(ok.reshape(len(pts), m).all(axis=1))

    def cross_section(self, d: Design):
        Z, Y = np.meshgrid(self.z, self.y, indexing="ij")
        inside = Y**2 + Z**2 <= self.radius**2
        pts = np.stack([np.full(Y.size, self.x_c), Y.ravel(), Z.ravel()], axis=1)
        mask = self._dexterous(d, pts).reshape(Y.shape) & inside
        cell = (self.y[1] - self.y[0]) * (self.z[1] - self.z[0])
        return mask, float(mask.sum() * cell * 1e4)

    def volume(self, d: Design):
        X, Y, Z = np.meshgrid(self.xs, self.y[::2], self.z[::2], indexing="ij")
        inside = (Y**2 + Z**2 <= self.radius**2).ravel()
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)[inside]
        ok = self._dexterous(d, pts)
        dx = self.xs[1] - self.xs[0]
        dy = 2 * (self.y[1] - self.y[0])
        return pts[ok], float(ok.sum() * dx * dy * dy * 1e6)


def _standard_fit(prob: _Problem, n: int):
    l_att = np.linspace(0.01, 0.05, n)
    l_entry = np.linspace(0.02, 0.08, n)
    cov: list[list[float | None]] = [[None] * n for _ in range(n)]
    best, best_design, best_cov = None, None, -1.0
    for i, la in enumerate(l_att):
        for j, le in enumerate(l_entry):
            if le < la:  # MODEL.md: x_front − x_back ≥ max p − min p
                continue
            try:
                d = standard_design(l_entry=float(le), l_att=float(la), scaffold_radius=prob.radius, **prob.tool)
            except DesignError:
                continue
            c = prob.coverage(d)
            cov[i][j] = c
            if c > best_cov:
                best, best_design, best_cov = (i, j), d, c
    grid = {"l_att_m": l_att.tolist(), "l_entry_m": l_entry.tolist(), "coverage_pct": cov, "best": best}
    return best_design, best_cov, grid


def _perturb(d: Design, rng: np.random.Generator, scale: float) -> Design | None:
    data = d.to_dict()
    L, p_max = data["scaffold"]["length"], data["tool"]["bend_at"] or data["tool"]["length"]
    for t in data["tendons"]:
        t["theta"] = float(t["theta"] + rng.normal(0, 0.3 * scale))
        t["feed_x"] = float(np.clip(t["feed_x"] + rng.normal(0, 0.01 * scale), 0.0, L))
        t["attach"] = float(np.clip(t["attach"] + rng.normal(0, 0.01 * scale), 0.0, p_max))
    try:
        return Design.from_dict(data)
    except DesignError:
        return None


def _random_search(prob: _Problem, start: Design, start_cov: float, rng, iterations: int, pop: int):
    best, best_f = start, 1.0 - start_cov / 100.0
    hist: dict[str, list[Any]] = {"iteration": [0], "nfev": [1], "best_f": [best_f], "stage": ["start"]}
    nfev = 1
    for it in range(1, iterations + 1):
        stage = "global" if it <= iterations // 2 else "local"
        scale = 1.0 if stage == "global" else 0.3
        for _ in range(pop):
            cand = _perturb(best, rng, scale)
            if cand is None:
                continue
            nfev += 1
            f = 1.0 - prob.coverage(cand) / 100.0
            if f < best_f:  # elitist: never worse than the standard fit it started from
                best, best_f = cand, f
        hist["iteration"].append(it)
        hist["nfev"].append(nfev)
        hist["best_f"].append(best_f)
        hist["stage"].append(stage)
    return best, hist


def _design_result(prob: _Problem, d: Design, **extra) -> dict:
    mask, area = prob.cross_section(d)
    pts, vol = prob.volume(d)
    T = feasibility.tensions(d, prob.positions, prob.rotations, prob.forces, weights=prob.weights)
    m = feasibility.tension_margin(d, prob.positions, prob.rotations, prob.forces, weights=prob.weights, method=_METHOD)
    return {
        "design": d.to_dict(),
        "task_coverage_pct": prob.coverage(d),
        "area_cm2": area,
        "dexterous_volume_cm3": vol,
        "tensions_n": array_to_list(T),
        "margin_n": array_to_list(m),
        "cross_section": {"x_m": prob.x_c, "y_m": prob.y.tolist(), "z_m": prob.z.tolist(),
                          "mask": mask.tolist(), "kind": "dexterous (±5° yaw/pitch)"},
        "workspace_points_m": array_to_list(pts),
        **extra,
    }


def _baseline(rng: np.random.Generator, grid: int, iterations: int) -> dict:
    # the mock-up simple task: a small square patch facing the scaffold, no load
    prob = _Problem("right", CASE_NAMES[0], rng, 16, grid)
    prob.tool = {"bend_at": None, "bend_y": 0.0, "bend_z": 0.0}
    nominal = standard_design(scaffold_radius=prob.radius)
    p0, R0 = home_pose(nominal)
    u = np.linspace(-0.004, 0.004, 4)
    U, V = np.meshgrid(u, u, indexing="ij")
    prob.positions = p0 + np.stack([np.zeros(U.size), U.ravel(), V.ravel()], axis=1)
    prob.rotations = np.tile(R0, (U.size, 1, 1))
    prob.forces = np.zeros((U.size, 3))
    prob.weights = None
    prob.x_c = float(p0[0])
    prob.R_set = _orientations(R0, 5.0)
    prob.xs = prob.x_c + np.linspace(-0.012, 0.012, grid)
    std, std_cov, g = _standard_fit(prob, 4)
    _, std_vol = prob.volume(std)
    best, best_vol = std, std_vol
    for _ in range(iterations):
        cand = _perturb(best, rng, 0.5)
        if cand is None or prob.coverage(cand) < 100.0:
            continue  # both must reach the full task-space
        _, v = prob.volume(cand)
        if v > best_vol:
            best, best_vol = cand, v
    return {
        "standard": {"design": std.to_dict(), "dexterous_volume_cm3": std_vol, "task_coverage_pct": std_cov, "grid": g},
        "optimised": {"design": best.to_dict(), "dexterous_volume_cm3": best_vol, "task_coverage_pct": prob.coverage(best)},
        "orientation_range_deg": 5.0,
        "task_positions_m": array_to_list(prob.positions),
    }


def example_results(rng=None, *, cases: int | None = None, n_samples: int = 60, grid: int = 8,
                    iterations: int = 8, baseline: bool = True, study: bool = True) -> Results:
    """Small but real results for every section of the report.

    Parameters
    ----------
    rng : seed or numpy Generator
        Same seed, same numbers (apart from ``meta.date`` and the timings).
    cases : int, optional
        How many of the six instrument × case pairs (default all, in Table order).
    n_samples : int
        Task samples per instrument.
    grid : int
        Workspace grid resolution (cross-section is ``(2 grid + 1)²`` points).
    iterations : int
        Random-search iterations standing in for the optimiser.
    baseline, study : bool
        Include the §II-C baseline and a toy many-recording study section.

    Returns
    -------
    Results
    """
    rng = np.random.default_rng(rng)
    t_start = time.perf_counter()
    seeds = {"example": int(rng.integers(2**31))}
    out_cases, timings = [], {}
    for inst, case in _CASES[: len(_CASES) if cases is None else cases]:
        t0 = time.perf_counter()
        prob = _Problem(inst, case, rng, n_samples, grid)
        std, std_cov, g = _standard_fit(prob, 4)
        opt, hist = _random_search(prob, std, std_cov, rng, iterations, 4)
        q = quaternion_from_matrix(prob.rotations)
        out_cases.append({
            "instrument": inst,
            "case": case,
            "bowel_diameter_m": _bowel(case),
            "task": {"positions_m": array_to_list(prob.positions), "quaternions_wxyz": array_to_list(q),
                     "forces_n": array_to_list(prob.forces), "times_s": prob.times.tolist(),
                     "n_samples_total": n_samples, "load": prob.load},
            "view_sample": 0,
            "standard": _design_result(prob, std, grid=g),
            "optimised": _design_result(prob, opt, history=hist),
        })
        timings[f"{inst}/{case}"] = time.perf_counter() - t0
    data: dict[str, Any] = {"cases": out_cases}
    if baseline:
        t0 = time.perf_counter()
        data["baseline"] = _baseline(rng, grid, iterations)
        timings["baseline"] = time.perf_counter() - t0
    if study and out_cases:
        data["study"] = _study(out_cases[0], rng, n_samples)
    timings["total"] = time.perf_counter() - t_start
    data["meta"] = collect_meta(
        synthetic=True, seeds=seeds, timings_s=timings,
        config={"example": {"n_samples": n_samples, "grid": grid, "iterations": iterations, "method": _METHOD}},
        title="Example results (toy size, not the case study)",
        notes=["EXAMPLE results from cyclopt.report.example: a short synthetic trajectory, coarse grids and a few "
               "random-search iterations in place of the optimiser. Every number is computed, but at toy size; "
               "these are not the case study's results."],
    ).model_dump()
    return Results.model_validate(data)


def _study(case: dict, rng: np.random.Generator, n_samples: int) -> dict:
    """A toy many-recording study: three perturbed repeats of the first case's task,
    scored with the standard and optimised designs already found (no refitting)."""
    inst, name = case["instrument"], case["case"]
    recs, entries = [], []
    probs = []
    for k in range(3):
        prob = _Problem(inst, name, rng, n_samples, 2)
        probs.append(prob)
        recs.append({"name": f"surgeon {'AB'[k % 2]}, repeat {k // 2 + 1}", "surgeon": "AB"[k % 2],
                     "repeat": k // 2 + 1, "n_samples": n_samples})
    for method, key in (("standard", "standard"), ("pooled", "optimised")):
        d = Design.from_dict(case[key]["design"])
        cov = [p.coverage(d) for p in probs]
        entries.append({"instrument": inst, "case": name, "method": method, "design": d.to_dict(),
                        "coverage_pct": cov, "heldout_coverage_pct": cov,
                        "pooled_coverage_pct": float(np.mean(cov))})
    return {"recordings": recs, "entries": entries}
