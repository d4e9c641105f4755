"""Results of the real size, generated fast, for the report's browser test and ``bench/report_load.py``.

``cyclopt run`` with the full preset writes six cases, the baseline and the bimanual section, with
about 16k synchronised samples per hand: per design the miss causes of every sample
(``misses.codes``, ``misses.times_s``), and 600 task rows for the tension and load strips. This module
makes results of that shape in a few seconds: the designs, coverages, grids and histories of
:func:`cyclopt.report.example.example_results` (small, computed), and the per-sample arrays
*synthesised* at full size (a smooth trajectory, bursts of missed samples, smooth tensions, the
bimanual frames with collision flags). The numbers are not a study's; the sizes are.

Examples
--------
>>> res = full_size_results(0, n_samples=2000)
>>> len(res.cases), len(res.cases[0].optimised.misses["codes"])
(6, 2000)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .example import example_results
from .schema import Results

__all__ = ["full_size_results", "FULL_SAMPLES", "SHOWN_ROWS", "PART_FILES"]

#: Synchronised samples per hand of the full preset's synthetic recording.
FULL_SAMPLES = 16_000
#: Task rows the run keeps for the strips (study/casejobs.py ``_subsample_index``).
SHOWN_ROWS = 600
#: The printable part's files of an optimised design, as the run lists them.
PART_FILES = {"3mf": "part.3mf", "stl": "part.stl", "sheet_html": "sheet.html", "picture": "picture.png",
              "holes_csv": "holes.csv", "plan_svg:attachments": "plan-attachments.svg"}
_CAUSES = 8  # covered + seven causes (cyclopt.diagnose.CAUSES)


def _even(n: int, k: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, k)).round().astype(int))


def _stretch(values, n: int) -> np.ndarray:
    """``values`` (m, ...) interpolated along their rows to ``n`` rows."""
    v = np.asarray(values, float)
    s = np.linspace(0, len(v) - 1, n)
    flat = v.reshape(len(v), -1)
    out = np.column_stack([np.interp(s, np.arange(len(v)), flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((n,) + v.shape[1:])


def _codes(rng: np.random.Generator, n: int, miss_share: float) -> np.ndarray:
    """Per-sample causes: covered, with bursts of one cause each (as a recording's misses come)."""
    codes = np.zeros(n, int)
    k = 0
    while k < n:
        if rng.random() < miss_share:
            length = int(rng.integers(5, 400))
            codes[k:k + length] = int(rng.integers(1, _CAUSES))
            k += length
        else:
            k += int(rng.integers(50, 900))
    return codes


def _misses(rng, codes: np.ndarray, times: np.ndarray, positions: np.ndarray) -> dict[str, Any]:
    from ..diagnose import CAUSES

    n = codes.size
    counts = {c: int(np.sum(codes == i)) for i, c in enumerate(CAUSES)}
    missed = np.flatnonzero(codes != 0)
    if missed.size > 400:
        missed = missed[_even(missed.size, 400)]
    idx = np.union1d(_even(n, 800), missed)
    pairs = [{"pair": [int(a), int(a) + 1], "shared": bool(a % 2), "distance_m": float(rng.uniform(1e-3, 3e-3)),
              "slack_m": float(rng.uniform(-1e-4, 2e-3)), "sample": int(rng.integers(n)),
              "time_s": float(times[int(rng.integers(n))]), "binding": bool(a == 0)} for a in range(5)]
    return {"n_samples": n, "n_uncovered": int(np.sum(codes != 0)), "counts": counts,
            "percent": {c: 100.0 * v / n for c, v in counts.items()}, "cause_names": list(CAUSES),
            "binding": {"clearance_m": 1e-3, "near_m": 2e-3, "x_distance_slack_m": 4e-4, "pairs": pairs},
            "codes": codes.tolist(), "times_s": [round(float(t), 6) for t in times],
            "view": {"index": idx.tolist(), "positions_m": np.round(positions[idx], 7).tolist()}}


def _tensions(rng, t: np.ndarray, n_tendons: int, lo: float, hi: float, infeasible: np.ndarray):
    phase = rng.uniform(0, 2 * np.pi, n_tendons)
    T = lo + (hi - lo) * (0.3 + 0.25 * np.sin(t[:, None] / 7.0 + phase) + 0.05 * rng.standard_normal((t.size, n_tendons)))
    T = np.clip(T, lo, hi)
    T[infeasible] = np.nan
    margin = np.where(infeasible, -rng.uniform(0.1, 5.0, t.size), rng.uniform(0.1, 20.0, t.size))
    return [[None if np.isnan(x) else float(x) for x in row] for row in T], margin.tolist()


def _full_case(rng, c: dict[str, Any], n: int, shown: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Replace a case's per-sample arrays by full-size ones; returns the full positions, quaternions, times."""
    task = c["task"]
    times = np.arange(n) / 120.0  # the synthetic recording's 120 Hz
    P = _stretch(task["positions_m"], n) + rng.normal(0, 2e-4, (n, 3))
    Q = _stretch(task["quaternions_wxyz"], n)
    Q /= np.linalg.norm(Q, axis=1, keepdims=True)
    F = _stretch(task["forces_n"], n) + rng.normal(0, 0.02, (n, 3))
    rows = _even(n, shown)
    c["task"] = dict(task, positions_m=P[rows].tolist(), quaternions_wxyz=Q[rows].tolist(), forces_n=F[rows].tolist(),
                     times_s=times[rows].tolist(), n_samples_total=n)
    c["view_sample"] = len(rows) // 2
    for lab, share in (("standard", 0.35), ("optimised", 0.12)):
        d = c[lab]
        codes = _codes(rng, n, share)
        d["misses"] = _misses(rng, codes, times, P)
        tens = d["design"]["tension"]
        n_t = len(d["design"]["tendons"])
        d["tensions_n"], d["margin_n"] = _tensions(rng, times[rows], n_t, tens["min"], tens["max"], codes[rows] >= 5)
        # the run's coarse 3-D dexterous workspace (~2-4k points)
        m = int(rng.integers(2000, 4000))
        r = np.sqrt(rng.uniform(0, 1, m)) * 0.8 * c["bowel_diameter_m"] / 2
        phi = rng.uniform(0, 2 * np.pi, m)
        x = rng.uniform(P[:, 0].min() - 0.01, P[:, 0].max() + 0.01, m)
        d["workspace_points_m"] = np.column_stack([x, r * np.cos(phi), r * np.sin(phi)]).round(6).tolist()
    return P, Q, times


def _compat_report(rng, designs: dict, n: int, frames: dict | None) -> dict[str, Any]:
    kinds = ("tendon_tendon", "tendon_overtube", "overtube_overtube")
    counts = {k: int(rng.integers(0, n // 10)) for k in kinds}
    by_kind = {k: {"n_samples": counts[k], "share": counts[k] / n, "min_gap_m": float(rng.uniform(-1e-3, 2e-3))}
               for k in kinds}
    hit = sum(counts.values())
    rep = {"hands": ["left", "right"], "n_samples": n, "overtube_radius_m": 0.002, "instrument_radius_m": 0.0014,
           "clearances_m": {"tendon_tendon": 1e-3, "tube": 0.0, "min_hole_spacing": 2e-3},
           "holes": {"n_conflicts": int(rng.integers(0, 3)), "min_spacing_m": 1.8e-3, "conflicts": []},
           "collisions": {"n_samples": hit, "share": hit / n, "by_kind": by_kind,
                          "unavoidable_samples": int(rng.integers(0, n // 50))},
           "worst": {"kind": "tendon_tendon", "sample": 10, "time_s": 12.5, "gap_m": -4e-4, "clearance_m": 1e-3,
                     "elements": ["left tendon 2", "right tendon 5"]},
           "violations_m": {}, "compatible": False, "designs": designs,
           "coverage": {"hand_pct": {"left": float(rng.uniform(70, 99)), "right": float(rng.uniform(70, 99))},
                        "joint_without_collisions_pct": float(rng.uniform(60, 90)),
                        "joint_pct": float(rng.uniform(40, 80))}}
    if frames is not None:
        rep["frames"] = frames
    return rep


def _frames(rng, hands: dict, designs: dict, n_frames: int) -> dict[str, Any]:
    P = {h: v[0] for h, v in hands.items()}
    n = len(next(iter(P.values())))
    idx = _even(n, n_frames)
    collides = rng.random(idx.size) < 0.3
    hits = {}
    for h, d in designs.items():
        tendons = (rng.random((idx.size, len(d["tendons"]))) < 0.3) & collides[:, None]
        hits[h] = {"tendons": tendons.tolist(), "overtube": ((rng.random(idx.size) < 0.2) & collides).tolist()}
    times = next(iter(hands.values()))[2]
    return {"sample": idx.tolist(), "times_s": times[idx].tolist(),
            "positions_m": {h: v[0][idx].tolist() for h, v in hands.items()},
            "quaternions_wxyz": {h: v[1][idx].tolist() for h, v in hands.items()},
            "collides": collides.tolist(), "hits": hits}


def _write_parts(out: Path, cases: list[dict]) -> None:
    """Placeholder part files (the links must resolve) and the cases' ``export`` entries."""
    for i, c in enumerate(cases):
        files = {}
        for kind, name in PART_FILES.items():
            rel = Path("export") / f"case{i}" / name
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            (out / rel).write_text(f"placeholder {kind} of case {i} (cyclopt.report.fullsize)\n")
            files[kind] = rel.as_posix()
        c["optimised"]["export"] = {"files": files, "violations": [], "written": True, "volume_mm3": 1234.5}


def full_size_results(rng=0, *, n_samples: int = FULL_SAMPLES, shown: int = SHOWN_ROWS, n_frames: int = 60,
                      out: str | os.PathLike | None = None) -> Results:
    """Results of the full preset's size: 6 cases (12 designs, ``n_samples`` per design's miss
    causes, ``shown`` task rows), the baseline and a bimanual section (3 compatibility rows, one
    joint case with two animated 3-D views of ``n_frames`` frames).

    ``out``: a folder where placeholder part files are written and linked from the cases (the
    results are not saved; call :func:`cyclopt.report.save_results`)."""
    base = example_results(rng, n_samples=40, grid=6, iterations=3, study=False)
    data = base.model_dump()
    gen = np.random.default_rng(rng)
    full = {}
    for c in data["cases"]:
        full[(c["instrument"], c["case"])] = _full_case(gen, c, n_samples, shown)
    compat, joint = [], []
    names = list(dict.fromkeys(c["case"] for c in data["cases"]))
    for name in names:
        if ("left", name) not in full or ("right", name) not in full:
            continue
        by = {h: next(c for c in data["cases"] if c["instrument"] == h and c["case"] == name) for h in ("left", "right")}
        row: dict[str, Any] = {"case": name}
        for kind in ("optimised", "standard"):
            row[kind] = _compat_report(gen, {h: by[h][kind]["design"] for h in by}, n_samples, None)
        compat.append(row)
        if name == "double curvature, 70 mm":
            hands = {h: full[(h, name)] for h in by}
            jc: dict[str, Any] = {"case": name, "optimiser": {"nfev": 3000, "n_samples": 400, "kept": "joint optimum"}}
            for kind, src in (("joint", "optimised"), ("separate", "optimised"), ("standard", "standard")):
                designs = {h: by[h][src]["design"] for h in by}
                frames = _frames(gen, hands, designs, n_frames) if kind != "standard" else None
                jc[kind] = _compat_report(gen, designs, n_samples, frames)
            joint.append(jc)
    data["bimanual"] = {"compatibility": compat, "joint": joint}
    if out is not None:
        _write_parts(Path(out), data["cases"])
    data["meta"]["title"] = "Full-size synthetic results (the report's size test; not a case study)"
    data["meta"]["notes"] = [f"GENERATED by cyclopt.report.fullsize: the designs of the toy example, per-sample arrays "
                             f"synthesised at the full preset's size ({n_samples} samples per hand). Not a study."]
    data["meta"]["task_summary"] = {"samples": {"left": n_samples, "right": n_samples},
                                    "impossible_poses": {"hands": ["left", "right"], "n_impossible": 12,
                                                         "n_synchronised": n_samples, "share": 12 / n_samples,
                                                         "min_gap_m": -0.0004, "worst_time_s": 33.2}}
    return Results.model_validate(data)
