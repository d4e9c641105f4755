"""Benchmark: what one edit in ``cyclopt view`` costs, on the full default task, single-threaded.

The view is opened as ``cyclopt view DESIGN`` opens it (:func:`cyclopt.view.open.open_session`:
the default synthetic ESD task of the ``full`` preset, ~16k samples per hand; SYNTHETIC, times
depend on it). ``--edits`` single-field edits (a feeding angle, feeding x or attachment moved a
little, as a drag does) are each evaluated on the full task, and timed (CPU ms,
``time.process_time``, best of ``--repeat``; NUMBA_NUM_THREADS=1):

- ``view``: the live numbers the budget is about: coverage with the cause of every missed sample
  (:func:`cyclopt.diagnose.miss_causes`) and the dexterous area (the plane's grid);
- ``+constraints``: the same plus the constraint amounts (the crossing check over every pose),
  which the page also shows after every edit;
- ``state``: the server's whole answer to an edit (the above, the fields, JSON-ready);
- ``evaluate``: the obvious method, what a designer ran before the view: ``cyclopt evaluate``'s
  path (the design's problem built, ``evaluate_design(full=True)`` with area and volume, and
  ``miss_causes`` with the binding pairs);
- ``objective``: the case study's objective on the reduced task (the case's problem as every
  study builds it, :func:`cyclopt.study.build.build_problem`; ``problem(x)``, what the optimiser
  calls), for the same edited designs: the yardstick the issue names.

Printed: median and 90th percentile per column, the ratios, and whether the budget (``view`` ≤ 50 ms)
is met. The view's numbers are checked equal to the objective's full-task terms on each design.

Run: NUMBA_NUM_THREADS=1 .venv/bin/python bench/view.py [--design F] [--edits 30] [--repeat 3] [--task TASK.npz]
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported: the budget is single-threaded

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DESIGN = ROOT / "bench" / "bestknown" / "left-double-curvature-70-mm.design.json"
CASE = "double curvature, 70 mm"
BUDGET_MS = 50.0


def _edits(session, n: int, seed: int = 0) -> list:
    """``n`` designs, each the previous with one thing moved a little, as a drag does: a feeding angle (± 5°), an
    attachment (± 1 mm) or a row of feeding points (± 2 mm; the case's space shares x_front, x_back), within the bounds."""
    from cyclopt.view.fields import FieldError, apply_changes

    rng = np.random.default_rng(seed)
    d = session.design["left"]
    out = []
    lim = session.limits["left"]
    while len(out) < n:
        i = int(rng.integers(d.n_tendons))
        kind = ("theta", "feed_x", "attach")[int(rng.integers(3))]
        t = d.tendons[i]
        if kind == "theta":
            changes = {f"tendons.{i}.theta": (math.degrees(t.theta) + rng.uniform(-5, 5)) % 360.0}
        elif kind == "attach":
            changes = {f"tendons.{i}.attach": t.attach * 1e3 + rng.uniform(-1, 1)}
        else:
            row = range(0, 3) if i < 3 else range(3, 6)
            step = rng.uniform(-2, 2)
            changes = {f"tendons.{j}.feed_x": d.tendons[j].feed_x * 1e3 + step for j in row}
        try:
            d = apply_changes(d, changes, lim)
        except FieldError:
            continue  # a step out of its bounds: the page refuses it too
        out.append(d)
    return out


def _times(d, x, session, model, objective, repeat: int) -> dict[str, float]:
    """CPU ms of each column for one edited design ``d`` (``x``: its vector in the case's space)."""
    from cyclopt.diagnose import miss_causes
    from cyclopt.problem import DesignProblem, DesignSpace

    def evaluate_cli():
        problem = DesignProblem(DesignSpace.for_design(d), model.track, model.options)
        problem.evaluate_design(d, full=True)
        miss_causes(d, model.track, model.options)

    return {
        "view": _best(lambda: (miss_causes(d, model.track, model.options, binding=False), model.area_mask(d)), repeat),
        "+constraints": _best(lambda: model.evaluate(d, rules=False), repeat),
        "state": _best(lambda: session.state({"left": d}), repeat),
        "evaluate": _best(evaluate_cli, 1),
        # evaluate(x): what problem(x) computes, without its memory of recent vectors answering the repeats
        "objective": _best(lambda: objective.evaluate(x).value, repeat),
    }


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return 1e3 * best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", type=Path, default=DEFAULT_DESIGN)
    ap.add_argument("--task", type=Path, default=None, help="task-space file (default: the default synthetic task)")
    ap.add_argument("--edits", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    import numba

    from cyclopt.data.taskspace import TaskSpace
    from cyclopt.study import build
    from cyclopt.study.config import load_preset
    from cyclopt.view.open import open_session

    t0 = time.perf_counter()
    session = open_session(args.design, task_path=args.task, echo=print)
    model = session.models["left"]
    print(f"task: {session.source.task_label}, {model.n_samples} samples (left), opened in "
          f"{time.perf_counter() - t0:.1f} s; numba threads: {numba.get_num_threads()}")
    cfg = load_preset("full")
    case = next(c for c in cfg.cases if c.name == CASE)
    red = build.reduce_for_optimisation(TaskSpace({"left": model.track}), cfg.task.max_samples)
    space = build.design_space(cfg, case)
    objective = build.build_problem(cfg, "left", case, build.track_of(red, "left"), space=space,
                                    sample_weights=build.reduced_weights(cfg, model.track, red, "left"))
    designs = _edits(session, args.edits)
    session.state()  # compile / load every kernel once, outside the timings
    model.evaluate(designs[0], rules=False)
    cols: dict[str, list[float]] = {k: [] for k in ("view", "+constraints", "state", "evaluate", "objective")}
    for d in designs:
        x = build.vector_of(d, space)
        assert x is not None, "an edited design left the case's space"
        for k, v in _times(d, x, session, model, objective, args.repeat).items():
            cols[k].append(v)
        # the view's numbers are the objective's full-task terms
        ev = model.evaluate(d, rules=False)
        assert ev["n_covered"] == model.problem.coverage(d)[3]
        assert math.isclose(ev["area_cm2"], model.problem.workspace(d, "area")[0] * 1e4, rel_tol=1e-12)

    med = {k: float(np.median(v)) for k, v in cols.items()}
    p90 = {k: float(np.percentile(v, 90)) for k, v in cols.items()}
    print(f"\none edit re-evaluated, {len(designs)} edits, CPU ms (best of {args.repeat}), 1 thread")
    print(f"{'':<14}{'median':>9}{'p90':>9}   what")
    what = {"view": f"coverage + miss causes + dexterous area, full task ({model.n_samples} samples)",
            "+constraints": "the same + constraint amounts (crossing over every pose)",
            "state": "the server's whole answer to an edit",
            "evaluate": "cyclopt evaluate's path (problem built, area + volume, misses + binding pairs)",
            "objective": f"case study objective on the reduced task ({len(red['left'])} samples), left/{CASE}"}
    for k in cols:
        print(f"{k:<14}{med[k]:>9.2f}{p90[k]:>9.2f}   {what[k]}")
    print(f"\nratios (median): view / objective = {med['view'] / med['objective']:.2f}; "
          f"evaluate / view = {med['evaluate'] / med['view']:.1f}")
    if med["view"] <= BUDGET_MS:
        print(f"budget: view {med['view']:.1f} ms ≤ {BUDGET_MS:g} ms: met (p90 {p90['view']:.1f} ms)")
    else:
        print(f"budget: view {med['view']:.1f} ms > {BUDGET_MS:g} ms: NOT met, by {med['view'] - BUDGET_MS:.1f} ms")


if __name__ == "__main__":
    main()
