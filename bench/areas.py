"""Why our dexterous areas are smaller than the seed's: switch one modelling choice at a time.

For each instrument × case of a study preset (default ``full``; its synthetic
ESD task-space, seed 0), the standard configuration is fitted as the case
study fits it (the seed's §IV-C standard with the case's curvature), and its
dexterous cross-section area is measured (cm², the seed's Table II
quantity) with the headline definition and with each switch of
:data:`cyclopt.study.seedcompare.CAUSE_SWITCHES`, for orientation sets of
±0° (constant orientation at the task's mean), ±5°, ±10° and ±15° yaw and
pitch in 5° steps. The seed's standard areas are printed beside them.

THE TASK-SPACE IS SYNTHETIC: every area depends on it. Usage::

    python bench/areas.py [--preset full] [--step-mm 2] [--case left/single] [--optimised DIR]

``--optimised DIR`` also measures the optimised designs of a finished run
(``DIR/designs/*-optimised.json``).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="full")
    ap.add_argument("--step-mm", type=float, default=None, help="grid step (default: the preset's)")
    ap.add_argument("--case", action="append", default=None,
                    help="instrument/curvature-prefix filter, e.g. 'left/single' or 'right/double curvature, 60'")
    ap.add_argument("--ranges", default="0,5,10,15", help="± yaw/pitch ranges, degrees")
    ap.add_argument("--optimised", default=None, help="a run's output folder: also measure its optimised designs")
    args = ap.parse_args(argv)

    from pathlib import Path

    from cyclopt.data.synth import default_taskspace
    from cyclopt.design import load_design
    from cyclopt.problem import DesignProblem
    from cyclopt.reference import seed_case
    from cyclopt.study.build import design_space, fit_standard_for, objective_options, standard_fit_plan
    from cyclopt.study.names import case_slug
    from cyclopt.study.config import load_preset
    from cyclopt.study.seedcompare import CAUSE_SWITCHES, area_causes

    cfg = load_preset(args.preset)
    ranges = [float(v) for v in args.ranges.split(",")]
    step = (args.step_mm if args.step_mm is not None else cfg.workspace.step_mm) / 1000.0
    t0 = time.perf_counter()
    ts = default_taskspace(cfg.task.seed, preset="esd", duration=cfg.task.duration_s)
    print(f"preset {cfg.name}: synthetic ESD task-space (seed {cfg.task.seed}), grid {step * 1e3:g} mm, "
          f"orientation step {cfg.workspace.orientation_step_deg:g}°; areas in cm² (bore of a 70 mm scaffold: "
          f"{math.pi * 3.5 ** 2:.1f} cm²)")
    for name, detail in CAUSE_SWITCHES.items():
        print(f"  {name:26} {detail}")
    for instrument, icfg in cfg.instruments.items():
        for case in cfg.cases:
            label = f"{instrument}/{case.name}"
            if args.case and not any(label.startswith(f) for f in args.case):
                continue
            t = time.perf_counter()
            fit = fit_standard_for(standard_fit_plan(cfg, icfg), ts[instrument], case.scaffold_radius_si, measure="area",
                                curvature=case.curvature)
            space = design_space(cfg, case)
            opt = objective_options(cfg, icfg, threads=None).model_copy(update={"position_weight": 0.0})
            prob = DesignProblem(space, ts[instrument], opt)
            designs = [("standard", fit.design)]
            if args.optimised:
                p = Path(args.optimised) / "designs" / f"{case_slug(instrument, case.name)}-optimised.json"
                designs.append(("optimised", load_design(p)))
            seed = seed_case(instrument, case.name)
            for kind, design in designs:
                rows = area_causes(prob, design, ranges, step=step)
                print(f"\n{label}, {kind} (seed's {kind}: {seed[kind + '_cm2']:.2f} cm², "
                      f"{seed[kind + '_pct']:.1f} % of its task)")
                if kind == "standard":
                    straight = fit_standard_for(standard_fit_plan(cfg, icfg), ts[instrument], case.scaffold_radius_si,
                                                measure="area")
                    print(f"  the straight-tool standard instead (the project's former default): coverage "
                          f"{straight.coverage.percent:.1f} %, area {straight.workspace:.2f} cm², overtube tilt "
                          f"{math.degrees(straight.options['overtube_tilt']):.2f}°")
                    tilt = math.degrees(fit.options["overtube_tilt"])
                    print(f"  fit: L_att {fit.l_att * 1e3:g} mm, L_entry {fit.l_entry * 1e3:g} mm, bend "
                          f"ξ_y {math.degrees(fit.options['bend_y']):.2f}°, ξ_z {math.degrees(fit.options['bend_z']):.2f}°, "
                          f"overtube tilt {tilt:.2f}°, coverage {fit.coverage.percent:.1f} %")
                print(f"  {'switch':26}" + "".join(f"{'±' + format(r, 'g') + '°':>9}" for r in ranges))
                for r in rows:
                    print(f"  {r['switch']:26}" + "".join(f"{r['area_cm2'][k]:9.2f}" for k in ranges))
            print(f"  ({time.perf_counter() - t:.0f} s)")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
