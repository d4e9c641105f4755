"""Best-known references for every case of the case study (issue 11).

For the baseline and each instrument × case of a study configuration (default:
the ``full`` preset, the one ``make run`` uses), several optimisers with several
seeds search the case's design problem; the design with the best objective
on the full task-space is kept and stored:

- ``bench/bestknown/<slug>.json``: case key, coverage (%), dexterous area
  (cm²; the baseline: volume, cm³), objective value on the full task-space,
  the method and seed that found it, every run tried (method, seed,
  evaluations, its full-task value), the budget actually used, wall time,
  the command that reproduces it, and the design (SI, MODEL.md);
- ``bench/bestknown/<slug>.design.json``: that design as a design JSON file;
- ``bench/bestknown/index.json``: one line per case (what
  :func:`cyclopt.study.bestknown.load_bestknown` reads).

Methods: the project's default pipeline (:func:`optimise_verified`: optimise on
the reduced task-space from the fitted standard, with the straight-tool standard
in the first swarm as the run has it, verify on the full one, round 2 with the
missed samples) run with the hybrid optimiser (``cyclopt.optim.minimize``), with
CMA-ES (``minimize(method="cma-es")``, the preset's IPOP restarts) and as the run itself runs
it (``--portfolio-seeds``: the preset's portfolio of starts, ``--evals`` each), at
several seeds each. Runs before stop 4 started from the curved standard alone. A case
that already has a stored entry is only replaced by a better one, so runs
accumulate (``--keep`` is the default; ``--fresh`` starts over).

With ``--results out/results.json`` the bench prints, per case, the run's
optimised coverage (area / volume) next to the best known and the gap in
percentage points.

The task-space is SYNTHETIC (the generated ESD recording of the preset's
seed): every number here holds for that task only.

Run::

    nice -n 10 python bench/bestknown.py --evals 12000 --hybrid-seeds 2 --cma-seeds 1
    python bench/bestknown.py --results out/results.json --report-only
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cyclopt._atomic import atomic_write_text
from cyclopt._provenance import git_commit
from cyclopt.design import save_design
from cyclopt.report.schema import read_results_json

HERE = Path(__file__).resolve().parent
OUT = HERE / "bestknown"
#: The default run's budget per case (preset "full": max_evals × starts), for the shortfall.
DEFAULT_NOTE = "preset 'full': optimiser.max_evals per start × the number of starts (portfolio or starts)"


@dataclass
class CaseProblem:
    key: str          # "baseline" or "instrument/case name"
    slug: str
    reduced: object   # DesignProblem on the reduced task-space (optimised on)
    full_obj: object  # DesignProblem on the full task-space (selection: the run's objective)
    full: object      # the same, position weight 0 (scoring: coverage and dexterous area/volume)
    x_std: np.ndarray | None
    x_straight: np.ndarray | None  # the straight-tool standard: the run's second start (curved cases)
    measure: str      # "area" or "volume"
    seed: int         # the case's base seed (the default run's)


def build_case_problems(cfg, keys=None):
    """Every case's problems, built as ``study/casejobs.py::run_case`` / ``run_baseline`` build them.

    The one place this bench constructs problems: :func:`cyclopt.study.build.case_problems`
    and :func:`~cyclopt.study.build.build_baseline`, the calls ``run_case`` / ``run_baseline`` make.
    """
    from cyclopt.study import build as cb
    from cyclopt.study.names import case_slug

    out = []
    want = None if not keys else set(keys)
    if cfg.baseline and (want is None or "baseline" in want):
        problem, full, fit, _ = cb.build_baseline(cb.baseline_problem_plan(cfg))
        out.append(CaseProblem("baseline", "baseline", problem, full, full, cb.vector_of(fit.design, problem.space),
                               None, "volume", cb.rng_seed_for(cfg.optimiser.seed, "baseline")))
    ts = None
    for instrument in cfg.instruments:
        for case in cfg.cases:
            key = f"{instrument}/{case.name}"
            if want is not None and key not in want:
                continue
            if ts is None:
                ts = cb.load_recording(cfg.task, out_dir=Path(tempfile.mkdtemp(prefix="bestknown-")))
                red = cb.reduce_for_optimisation(ts, cfg.task.max_samples)
            p = cb.case_problems(cb.case_problem_plan(cfg, instrument, case), ts, red)
            out.append(CaseProblem(key, case_slug(instrument, case.name), p.reduced, p.full_obj, p.full, p.x_std,
                                   p.x_straight, "area", cb.rng_seed_for(cfg.optimiser.seed, key)))
    return out


def score(cp: CaseProblem, x) -> dict:
    """Coverage (%), area (cm²) or volume (cm³) and the full-task objective of vector ``x``."""
    design = cp.full.space.to_design(x)
    cov = cp.full.coverage(design)[0]
    size = cp.full.workspace(design, cp.measure)[0]
    out = {"coverage_pct": 100.0 * float(cov), "full_f": float(cp.full_obj(x))}
    out["area_cm2" if cp.measure == "area" else "volume_cm3"] = float(size) * (1e4 if cp.measure == "area" else 1e6)
    return out


def search(cp: CaseProblem, cfg, *, evals: int, runs: list[tuple[str, int]], echo) -> dict:
    """Run every (method, seed) of ``runs`` through the default pipeline; the best on the full task."""
    from cyclopt.study.plan import optimiser_plan
    from cyclopt.study.verify import optimise_verified

    tried = []
    best = None
    t0 = time.perf_counter()
    for method, k in runs:
        if method == "portfolio":  # the run's own pipeline (its portfolio of starts), at another seed and budget
            ocfg = cfg.model_copy(update={"optimiser": cfg.optimiser.model_copy(update={"workers": 1})})
        else:
            ocfg = cfg.model_copy(update={"optimiser": cfg.optimiser.model_copy(
                update={"method": method, "starts": 1, "portfolio": None, "workers": 1})})
        seed = cp.seed + 7919 * (k + 1)  # not the default run's seeds
        with tempfile.TemporaryDirectory(prefix="bestknown-ckpt-") as d:
            t = time.perf_counter()
            x, rounds, info = optimise_verified(cp.reduced, cp.full_obj, cp.x_std,
                                                plan=optimiser_plan(ocfg, max_evals=evals, rng_seed=seed),
                                                ckpt=Path(d) / "run.ckpt", resume=False, executor=None,
                                                label=f"{cp.key} [{method} #{k}]", echo=echo,
                                                extra_initial=cp.x_straight)
        s = score(cp, x)
        entry = {"method": method, "seed": seed, "max_evals": evals, "nfev": int(sum(r.nfev for _, r in rounds)),
                 "wall_s": time.perf_counter() - t, "kept_standard": info.get("kept") == "standard", **s}
        tried.append(entry)
        echo(f"  {cp.key} [{method} #{k}]: {s['coverage_pct']:.2f} % , f = {s['full_f']:.6f} "
             f"({entry['nfev']} evaluations, {entry['wall_s']:.0f} s)")
        if best is None or s["full_f"] < best[1]["full_f"]:
            best = (np.asarray(x, float), entry)
    x, e = best
    return {"x": x, "best": e, "tried": tried, "wall_s": time.perf_counter() - t0}


def import_run(cp: CaseProblem, results: dict, path: Path, echo) -> dict | None:
    """The optimised design of ``cp``'s case in a ``cyclopt run`` results.json, scored here
    like a search's run (for :func:`store`); None when the run lacks the case."""
    from cyclopt.design import Design

    if cp.key == "baseline":
        entry = results.get("baseline")
    else:
        entry = next((c for c in results.get("cases", []) if f"{c['instrument']}/{c['case']}" == cp.key), None)
    if not entry:
        return None
    design = Design.from_dict(entry["optimised"]["design"], f"{path}: {cp.key}")
    x = cp.full.space.from_design(design)
    s = score(cp, x)
    hist = entry["optimised"].get("history") or {}
    nfev = int(hist["nfev"][-1]) if hist.get("nfev") else 0
    seed = (results.get("meta", {}).get("seeds") or {}).get(cp.key)
    tried = {"method": f"cyclopt run ({path.name})", "seed": seed, "max_evals": nfev, "nfev": nfev, "wall_s": 0.0,
             "kept_standard": False, **s}
    echo(f"  {cp.key} [{path}]: {s['coverage_pct']:.2f} %, f = {s['full_f']:.6f}")
    return {"x": x, "best": tried, "tried": [tried], "wall_s": 0.0}


def store(cp: CaseProblem, res: dict, cfg, *, command: str, out_dir: Path, keep: bool, echo) -> dict:
    """Write ``<slug>.json`` and ``<slug>.design.json`` unless a stored entry is at least as good."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{cp.slug}.json"
    old = json.loads(path.read_text()) if keep and path.exists() else None
    e = res["best"]
    if old is not None and old["full_f"] <= e["full_f"]:
        echo(f"  {cp.key}: the stored best ({old['coverage_pct']:.2f} %, f = {old['full_f']:.6f}) is kept")
        old.setdefault("later_runs", []).append({"command": command, "tried": res["tried"]})
        old["budget"]["evaluations_all_sessions"] = old["budget"]["evaluations_used"] + sum(
            t["nfev"] for run in old.get("earlier_runs", []) + old["later_runs"] for t in run["tried"])
        old["budget"]["ratio_all_sessions_to_default"] = (old["budget"]["evaluations_all_sessions"]
                                                          / old["budget"]["default_run_evaluations"])
        atomic_write_text(path, json.dumps(old, indent=1) + "\n")
        return old
    design = cp.full.space.to_design(res["x"])
    from cyclopt.study.bestknown import task_tag
    from cyclopt.study.config import start_methods

    n_starts = len(start_methods(cfg.optimiser))
    n_default = cfg.optimiser.max_evals * n_starts if cp.key != "baseline" else \
        (cfg.baseline_max_evals or cfg.optimiser.max_evals) * n_starts
    used = sum(t["nfev"] for t in res["tried"])
    entry = {
        "case": cp.key, "slug": cp.slug, "synthetic": cfg.task.source != "file",
        "task": {"tag": task_tag(cfg.task), "source": cfg.task.source, "seed": cfg.task.seed,
                 "max_samples": cfg.task.max_samples,
                 "full_samples": len(cp.full.track), "reduced_samples": len(cp.reduced.track)},
        "coverage_pct": e["coverage_pct"], "full_f": e["full_f"],
        **({"area_cm2": e["area_cm2"]} if cp.measure == "area" else {"volume_cm3": e["volume_cm3"]}),
        "method": e["method"], "seed": e["seed"], "initial": res.get("initial", "fitted standard"),
        "budget": {"evaluations_used": used, "per_run_max_evals": e["max_evals"], "runs": len(res["tried"]),
                   "default_run_evaluations": n_default, "ratio_to_default": used / n_default,
                   "issue_target_ratio": 20.0, "note": DEFAULT_NOTE},
        "wall_s": res["wall_s"], "tried": res["tried"], "command": command, "git_commit": git_commit(HERE),
        "design_file": f"{cp.slug}.design.json", "design": design.to_dict(),
    }
    if old is not None:  # an earlier, worse entry: keep the record of what it searched
        entry["earlier_runs"] = (old.get("earlier_runs", []) + [{"command": old["command"], "tried": old["tried"]}]
                                 + old.get("later_runs", []))
        entry["budget"]["evaluations_all_sessions"] = used + sum(t["nfev"] for run in entry["earlier_runs"]
                                                                 for t in run["tried"])
        entry["budget"]["ratio_all_sessions_to_default"] = entry["budget"]["evaluations_all_sessions"] / n_default
    save_design(design, out_dir / f"{cp.slug}.design.json")
    atomic_write_text(path, json.dumps(entry, indent=1) + "\n")
    return entry


def write_index(out_dir: Path) -> dict:
    index = {}
    for p in sorted(out_dir.glob("*.json")):
        if p.name == "index.json" or p.name.endswith(".design.json"):
            continue
        e = json.loads(p.read_text())
        index[e["case"]] = {k: e.get(k) for k in ("coverage_pct", "area_cm2", "volume_cm3", "full_f", "method",
                                                   "seed", "synthetic", "command", "design_file")}
        index[e["case"]]["file"] = p.name
        index[e["case"]]["task_tag"] = e["task"].get("tag")
        index[e["case"]]["evaluations_used"] = e["budget"]["evaluations_used"]
        index[e["case"]]["ratio_to_default"] = e["budget"]["ratio_to_default"]
        index[e["case"]]["evaluations_all_sessions"] = e["budget"].get("evaluations_all_sessions",
                                                                       e["budget"]["evaluations_used"])
    atomic_write_text(out_dir / "index.json", json.dumps(index, indent=1) + "\n")
    return index


def gap_table(index: dict, results_path: Path | None) -> str:
    """Per case: best known vs the run's optimised design (coverage %, area cm² / volume cm³) and the gap (pp)."""
    run = {}
    if results_path is not None:
        r = read_results_json(results_path)
        if "tables" in r:  # the seed's published numbers (/work/shared/seed/results.json layout)
            for inst, cases in r["tables"].items():
                for name, v in cases.items():
                    if isinstance(v, dict):
                        run[f"{inst}/{name}"] = (v.get("optimised_pct"), v.get("optimised_cm2"))
            if "baseline_dexterous_volume_cm3" in r:
                run["baseline"] = (None, r["baseline_dexterous_volume_cm3"].get("optimised"))
        elif r.get("baseline"):
            b = r["baseline"]["optimised"]
            run["baseline"] = (b.get("task_coverage_pct"), b.get("dexterous_volume_cm3"))
        for c in r.get("cases", []):
            run[f"{c['instrument']}/{c['case']}"] = (c["optimised"]["task_coverage_pct"], c["optimised"]["area_cm2"])
    lines = [f"{'case':34}{'best known %':>13}{'size':>9}{'this run %':>12}{'size':>9}{'gap (pp)':>10}  method"]
    for key, e in index.items():
        size = e.get("area_cm2") if e.get("area_cm2") is not None else e.get("volume_cm3")
        unit = "cm²" if e.get("area_cm2") is not None else "cm³"
        rc, rs = run.get(key, (None, None))
        gap = "" if rc is None else f"{e['coverage_pct'] - rc:+.2f}"
        lines.append(f"{key:34}{e['coverage_pct']:>13.2f}{size:>6.2f} {unit}"
                     f"{'' if rc is None else format(rc, '.2f'):>12}{'' if rs is None else format(rs, '.2f'):>9}"
                     f"{gap:>10}  {e['method']} (seed {e['seed']}; {e['evaluations_all_sessions']} evaluations searched, "
                     f"{e['evaluations_all_sessions'] / max(e['evaluations_used'] / e['ratio_to_default'], 1):.2f}× "
                     "the default run's)")
    lines.append("gap = best known − this run (percentage points of the task); task-space: synthetic")
    return "\n".join(lines)


def all_runs(entry: dict) -> list[dict]:
    """Every run a stored entry records: this session's, earlier and later sessions'."""
    return list(entry["tried"]) + [t for run in entry.get("earlier_runs", []) + entry.get("later_runs", [])
                                   for t in run["tried"]]


def spread_table(out_dir: Path, results_path: Path | None) -> str:
    """Per case, the spread of every long search run stored (coverage %, on the full task):
    how many, their median and best, and how many reached more than this run (``results_path``).
    Puts a gap in context: a best known reached by one run in twenty is luck, not a target a
    default budget can be held to."""
    run = {}
    if results_path is not None:
        r = read_results_json(results_path)
        for c in r.get("cases", []):
            run[f"{c['instrument']}/{c['case']}"] = c["optimised"]["task_coverage_pct"]
    lines = [f"{'case':34}{'runs':>6}{'median %':>10}{'best %':>8}{'this run %':>12}{'runs above it':>15}"]
    for p in sorted(out_dir.glob("*.json")):
        if p.name == "index.json" or p.name.endswith(".design.json"):
            continue
        e = json.loads(p.read_text())
        if e["case"] == "baseline":
            continue  # every baseline design reaches 100 % of the mock-up task: the volume decides
        cov = np.array([t["coverage_pct"] for t in all_runs(e) if not str(t["method"]).startswith("cyclopt run")])
        if cov.size == 0:
            continue
        mine = run.get(e["case"])
        above = "" if mine is None else f"{int(np.sum(cov > mine + 1e-9))} of {cov.size}"
        lines.append(f"{e['case']:34}{cov.size:>6}{np.median(cov):>10.1f}{cov.max():>8.1f}"
                     f"{'' if mine is None else format(mine, '.1f'):>12}{above:>15}")
    lines.append("runs: the stored long-search runs (hybrid, CMA-ES and the default pipeline, several budgets), "
                 "the run's own imports left out")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="full", help="study preset or TOML file (default: full, as make run)")
    ap.add_argument("--cases", nargs="*", help="case keys ('baseline', 'left/single curvature, 70 mm', ...)")
    ap.add_argument("--evals", type=int, default=4000, help="evaluation budget per run (default 4000)")
    ap.add_argument("--hybrid-seeds", type=int, default=2, help="hybrid runs per case")
    ap.add_argument("--cma-seeds", type=int, default=1, help="CMA-ES runs (restarts) per case")
    ap.add_argument("--portfolio-seeds", type=int, default=0,
                    help="runs of the default pipeline itself (the preset's portfolio of starts, --evals per start)")
    ap.add_argument("--seed-offset", type=int, default=0, help="first run index (new seeds for a later session)")
    ap.add_argument("--initial", type=Path, help="a design JSON to start from instead of the fitted standard "
                    "(in the case's space: same n, curvature and tension limits)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--fresh", action="store_true", help="replace stored entries even if better")
    ap.add_argument("--results", type=Path, help="a results.json (cyclopt run's, or the seed's "
                    "/work/shared/seed/results.json layout) to print the gap against")
    ap.add_argument("--report-only", action="store_true", help="only print the table of stored entries")
    ap.add_argument("--import-results", type=Path, metavar="RESULTS_JSON",
                    help="offer the optimised designs of a `cyclopt run` results.json (same preset and task) as "
                         "candidates, rescored here; a better one replaces the stored entry")
    args = ap.parse_args(argv)
    from cyclopt.study.config import PRESETS, load_config, load_preset

    echo = lambda s: print(s, flush=True)  # noqa: E731
    if args.import_results is not None or not args.report_only:
        cfg = load_preset(args.preset) if args.preset in PRESETS else load_config(args.preset)
        command = "python bench/bestknown.py " + " ".join(shlex.quote(a) for a in (argv if argv is not None
                                                                                   else sys.argv[1:]))
    if args.import_results is not None:
        results = json.loads(args.import_results.read_text())
        for cp in build_case_problems(cfg, args.cases):
            res = import_run(cp, results, args.import_results, echo)
            if res is not None:
                res["initial"] = "the run's own (fitted standard)"
                store(cp, res, cfg, command=command, out_dir=args.out, keep=True, echo=echo)
        print(gap_table(write_index(args.out), args.results))
        return 0
    if not args.report_only:
        runs = [("hybrid", args.seed_offset + k) for k in range(args.hybrid_seeds)]
        runs += [("cma-es", args.seed_offset + k) for k in range(args.cma_seeds)]
        runs += [("portfolio", args.seed_offset + k) for k in range(args.portfolio_seeds)]
        t0 = time.perf_counter()
        for cp in build_case_problems(cfg, args.cases):
            echo(f"{cp.key}: {cp.reduced.dim} parameters, {len(cp.reduced.track)} / {len(cp.full.track)} samples; "
                 f"runs {runs}, {args.evals} evaluations each")
            if args.initial is not None:
                from cyclopt.design import load_design
                from cyclopt.study.build import vector_of

                cp.x_std = vector_of(load_design(args.initial), cp.full.space)
                if cp.x_std is None:
                    raise SystemExit(f"{args.initial}: not a design of {cp.key}'s space")
                echo(f"  starting from {args.initial} instead of the fitted standard")
            if cp.x_std is not None:
                s = score(cp, cp.x_std)
                echo(f"  standard: {s['coverage_pct']:.2f} %, f = {s['full_f']:.6f}")
            res = search(cp, cfg, evals=args.evals, runs=runs, echo=echo)
            res["initial"] = str(args.initial) if args.initial is not None else "fitted standard"
            store(cp, res, cfg, command=command, out_dir=args.out, keep=not args.fresh, echo=echo)
            write_index(args.out)
        echo(f"total wall time {time.perf_counter() - t0:.0f} s")
    print(gap_table(write_index(args.out), args.results))
    print()
    print(spread_table(args.out, args.results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
