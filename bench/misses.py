"""Why the case study's designs miss task samples (issue 11): a table per case.

For each instrument × case of a study configuration (default: preset
``full``), the fitted standard configuration and, where ``bench/bestknown/``
holds one, the best-known design: the cause of every missed sample
(:func:`cyclopt.diagnose.miss_causes`) on the full task-space, counts and %,
and the closest tendon pairs. The task-space is SYNTHETIC.

Run: ``nice -n 10 python bench/misses.py [--cases KEY ...] [--html out/misses.html] [--time-closest]``

``--time-closest`` also times :func:`cyclopt.diagnose.closest_tensions` on each
report's tension misses, HiGHS (``method="lp"``, one LP per sample, the method
before issue 17) against the analytic n = 6 solution (``"analytic"``, the
default), on the same samples, and checks that they name the same limits.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _bench_bestknown():
    spec = importlib.util.spec_from_file_location("bestknown_bench", HERE / "bestknown.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bestknown_bench"] = mod
    spec.loader.exec_module(mod)
    return mod


def origin_scan(track, radius: float, length: float, curvature: str, *, a_min: float = 0.03, every: int = 4):
    """Best share of samples whose tool origin lies inside the scaffold, over a grid of tools.

    L_tool 40…140 mm (5 mm), bend a_L ≥ ``a_min`` (5 mm steps, ≤ L_tool − 1 mm),
    ξ_y in ±60° (5°), ξ_z in ±60° (10°) for double curvature. Depends on the tool
    only (not the tendons): an upper bound on what the origin rule allows.
    Returns ``(share, (L_mm, a_L_mm, xi_y_deg, xi_z_deg))``.
    """
    import numpy as np

    from cyclopt.rotations import rot_y, rot_z

    P, R = track.positions[::every], track.rotations[::every]
    best = (0.0, None)
    for L in np.arange(0.04, 0.14 + 1e-9, 0.005):
        for aL in np.arange(a_min, L - 0.001 + 1e-9, 0.005):
            for xy in np.radians(np.arange(-60, 61, 5)):
                for xz in (np.radians(np.arange(-60, 61, 10)) if curvature == "double" else [0.0]):
                    RT = R @ (rot_y(xy) @ rot_z(xz)).T
                    o = P - aL * RT[:, :, 0] - (L - aL) * R[:, :, 0]
                    ok = (o[:, 1] ** 2 + o[:, 2] ** 2 < radius ** 2) & (o[:, 0] >= 0) & (o[:, 0] <= length)
                    if ok.mean() > best[0]:
                        best = (float(ok.mean()), (round(L * 1e3), round(aL * 1e3), round(float(np.degrees(xy))),
                                                   round(float(np.degrees(xz)))))
    return best


def time_closest(design, track, options, rep):
    """``(n, seconds LP, seconds analytic)`` of closest_tensions on ``rep``'s tension misses (same samples)."""
    import time

    import numpy as np

    from cyclopt.diagnose import TENSION_MIN, closest_tensions, coverage_loads

    k = np.flatnonzero(rep.codes >= TENSION_MIN)
    F, T, weights = coverage_loads(track, options)
    args = (design, track.positions[k], track.rotations[k], F[k], T[k])
    out, secs = {}, {}
    for method in ("lp", "analytic"):
        t0 = time.perf_counter()
        out[method] = closest_tensions(*args, weights=weights, method=method)
        secs[method] = time.perf_counter() - t0
    (m1, _, lo1, hi1), (m2, _, lo2, hi2) = out["lp"], out["analytic"]
    if not (np.array_equal(lo1, lo2) and np.array_equal(hi1, hi2) and np.allclose(m1, m2, rtol=0, atol=1e-6)):
        raise AssertionError("closest_tensions: the LP and the analytic solution disagree")
    return int(k.size), secs["lp"], secs["analytic"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="full")
    ap.add_argument("--cases", nargs="*")
    ap.add_argument("--html", type=Path, help="write a page with every case's miss section")
    ap.add_argument("--origin-scan", action="store_true",
                    help="also scan tools for the best share of samples with the origin inside (bend ≥ 30 mm)")
    ap.add_argument("--time-closest", action="store_true",
                    help="time closest_tensions on the tension misses: HiGHS LP vs the analytic n = 6 solution")
    args = ap.parse_args(argv)
    from cyclopt._atomic import atomic_write_text
    from cyclopt.design import load_design
    from cyclopt.diagnose import CAUSES, miss_causes
    from cyclopt.study.bestknown import bestknown_dir, load_bestknown
    from cyclopt.study.config import PRESETS, load_config, load_preset

    cfg = load_preset(args.preset) if args.preset in PRESETS else load_config(args.preset)
    cfg = cfg.model_copy(update={"baseline": False})
    bk = load_bestknown(missing_ok=True)
    bench = _bench_bestknown()
    sections = []
    tot = [0, 0.0, 0.0]
    for cp in bench.build_case_problems(cfg, args.cases):
        designs = {"standard": cp.full.space.to_design(cp.x_std)} if cp.x_std is not None else {}
        if cp.key in bk:
            designs["best known"] = load_design(bestknown_dir() / bk[cp.key]["design_file"])
        reps = {lab: miss_causes(d, cp.full.track, cp.full.options) for lab, d in designs.items()}
        print(f"\n== {cp.key} ({len(cp.full.track)} samples, synthetic task-space)")
        head = f"  {'cause':20}" + "".join(f"{lab:>22}" for lab in reps)
        print(head)
        for c in CAUSES:
            if any(r.counts[c] for r in reps.values()):
                print(f"  {c:20}" + "".join(f"{r.counts[c]:>12} {r.percent[c]:6.2f} % " for r in reps.values()))
        for lab, r in reps.items():
            top = r.binding["pairs"][0]
            print(f"  {lab}: closest pair {top['pair']} {1e3 * top['distance_m']:.3f} mm at t = {top['time_s']:.2f} s"
                  f" (slack {1e3 * top['slack_m']:+.3f} mm); tendons at t_min / t_max in tension misses: "
                  f"{r.tendon_limits()}")
        if args.time_closest:
            for lab, r in reps.items():
                n, t_lp, t_an = time_closest(designs[lab], cp.full.track, cp.full.options, r)
                tot[0] += n
                tot[1] += t_lp
                tot[2] += t_an
                print(f"  {lab}: closest_tensions on {n} tension misses: LP {t_lp:.3f} s, analytic {t_an:.4f} s "
                      f"(x{t_lp / max(t_an, 1e-12):.0f}), same limits")
        sections.append((cp.key, {lab: r.to_dict() for lab, r in reps.items()}))
        if args.origin_scan:
            sp = cp.full.space
            share, tool = origin_scan(cp.full.track, sp.scaffold_radius or sp.bowel_diameter / 2, sp.scaffold_length,
                                      sp.curvature)
            print(f"  origin scan (tool only, bend ≥ 30 mm, every 4th sample): {100 * share:.2f} % with the origin "
                  f"inside, e.g. L_tool, a_L (mm), ξ_y, ξ_z (°) = {tool}")
    if args.time_closest:
        print(f"\nclosest_tensions, all cases: {tot[0]} tension misses, LP {tot[1]:.2f} s, analytic {tot[2]:.3f} s "
              f"(x{tot[1] / max(tot[2], 1e-12):.0f})")
    if args.html:
        from cyclopt.report.html import CSS, LOADER, _Figures
        from cyclopt.report.misses import misses_section

        import plotly.offline

        figs = _Figures()
        body = "".join(f"<h2>{k}</h2>" + misses_section(m, figs, f"c{i}") for i, (k, m) in enumerate(sections))
        atomic_write_text(args.html, f"<!DOCTYPE html><html><head><meta charset='utf-8'><style>{CSS}</style>"
                          f"<script>{plotly.offline.get_plotlyjs()}</script></head><body><main class='wrap'>"
                          f"<h1>Miss causes (synthetic task-space)</h1>{body}</main>{figs.template_block()}"
                          f"{''.join(figs.blocks)}<script>{LOADER}</script></body></html>\n")
        print(f"wrote {args.html}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
