"""The levers (issue 11): what it takes to reach a target share of the task.

For each case of a study configuration, each *lever* (a change to the design
space or the clearance rule, named in the seed's discussion) is optimised with
the case study's own pipeline (:func:`cyclopt.study.verify.optimise_verified`:
reduced task-space from the fitted standard, verified on the full one) at one
budget, next to the unchanged problem at the same budget ("none"). The answer
per case is the first lever, in the configuration's order (list the smallest
changes first), whose design reaches ``target_pct`` of the full task-space —
"7 tendons: 99.4 %" — or "none found within the limits: best 91.2 % (…)".

Levers (all optional, combined within one lever):

``n_tendons``
    More tendons (7, 8): each adds (θ_i, p_i, x_i).
``free_radius``
    The scaffold radius as a design variable in ``[0.5, 1] ×`` the bowel radius.
``tool_length_mm``
    The tool-length range ``[lo, hi]`` (mm; the attachments and the bend are
    bounded by ``hi``).
``feed``
    ``"per_tendon"``: every tendon its own feeding x (the standard shares one x
    per triad).
``attach``
    ``"shared"``: one attachment point per triad (p_front for tendons 1-3, p_back
    for 4-6), as in the standard configuration, instead of the seed's p_1..p_6.
``clearance_mm``, ``near_mm
    The crossing rule (docs/misses.md: the smallest distance between tendons; the
    unchecked length next to a shared attachment).

Budgets here are small and stated in the output; the task-space of the
default study is synthetic.

Examples
--------
>>> cfg = ExploreConfig(levers=[Lever(name="7 tendons", n_tendons=7)], evals=100)
>>> [lv.name for lv in cfg.levers]
['7 tendons']
"""

from __future__ import annotations

import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np
from pydantic import Field, ValidationError

from ..design import Design
from ..problem import DesignProblem
from . import build as cb
from .bestknown import task_tag
from .names import case_label
from .config import PRESETS, ConfigError, FrozenModel, format_validation_error, load_config, load_preset
from .plan import optimiser_plan
from .verify import optimise_verified

__all__ = ["Lever", "ExploreConfig", "load_explore_config", "run_explore", "format_explore", "what_it_takes"]


class Lever(FrozenModel):
    """One change to a case's design problem (unset fields: as in the study)."""

    name: str
    n_tendons: int | None = Field(None, ge=6, le=12)
    free_radius: bool = False
    # a list, not a tuple: TOML arrays are lists, and the strict models refuse a list for a tuple
    tool_length_mm: list[float] | None = Field(None, min_length=2, max_length=2,
                                               description="[min, max] of the tool length, mm")
    feed: Literal["shared", "per_tendon"] | None = None
    attach: Literal["per_tendon", "shared"] | None = None
    clearance_mm: float | None = Field(None, ge=0, lt=100)
    near_mm: float | None = Field(None, ge=0, lt=100)


class ExploreConfig(FrozenModel):
    """``cyclopt explore`` configuration (TOML; unknown keys are errors)."""

    study: str = Field("full", description="study preset name or TOML path the cases come from")
    cases: list[str] | None = Field(None, description="case keys 'instrument/case name' (default: all)")
    target_pct: float = Field(99.0, gt=0, le=100)
    evals: int = Field(3000, gt=0, description="evaluations per lever and seed")
    seeds: int = Field(1, ge=1, le=10)
    method: Literal["hybrid", "cma-es"] = "hybrid"
    levers: list[Lever] = Field(min_length=1)


def load_explore_config(path, *, evals: int | None = None, cases: list[str] | None = None) -> ExploreConfig:
    """Read an explore TOML; ``evals`` and ``cases`` (command-line overrides) replace the
    file's and are validated with it. Errors name the file and the key."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:  # a binary file: found by the harness (a traceback before)
        raise ConfigError(f"{p}: not a UTF-8 text file (byte {exc.start}): an explore configuration is TOML") \
            from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML: {exc}") from None
    if evals is not None:
        data["evals"] = evals
    if cases:
        data["cases"] = list(cases)
    study = data.get("study")
    if isinstance(study, str) and study.endswith(".toml") and not Path(study).is_absolute():
        data["study"] = str((p.parent / study).resolve())
    try:
        return ExploreConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(p))) from None


def _study_config(name: str):
    return load_preset(name) if name in PRESETS else load_config(name)


def _extend(design, n: int):
    """``design`` with tendons added up to ``n`` (between the triads' angles, at the back triad's x and p)."""
    if design.n_tendons >= n:
        return design
    d = design.to_dict()
    k = n - design.n_tendons
    th0 = float(design.theta[3])
    for j in range(k):
        d["tendons"].append({"theta": float(np.mod(th0 + np.pi / 3 + 2 * np.pi * j / 3, 2 * np.pi)),
                             "feed_x": float(design.feed_x[3]), "attach": float(design.attach[3])})
    return Design.from_dict(d, source="extended standard")


def _lever_problems(cfg, lever: Lever, case, instrument, full_track, red_track):
    design = cfg.design
    upd: dict[str, Any] = {}
    if lever.n_tendons is not None:
        upd["n_tendons"] = lever.n_tendons
    if lever.tool_length_mm is not None:
        upd["tool_length_min_mm"], upd["tool_length_max_mm"] = lever.tool_length_mm
    lcfg = cfg.model_copy(update={"design": design.model_copy(update=upd)}) if upd else cfg
    extra: dict[str, Any] = {}
    if lever.free_radius:
        extra["free"] = ("R_s",)
    if lever.feed is not None:
        extra["feed"] = lever.feed
    if lever.attach is not None:
        extra["attach"] = lever.attach
    space = cb.design_space(lcfg, case, **extra)
    options = cb.objective_options(lcfg, cfg.instruments[instrument])
    rule = {}
    if lever.clearance_mm is not None:
        rule["clearance"] = lever.clearance_mm / 1000.0
    if lever.near_mm is not None:
        rule["near"] = lever.near_mm / 1000.0
    if rule:
        options = options.model_copy(update=rule)
    return (lcfg, DesignProblem(space, red_track, options), DesignProblem(space, full_track, options),
            DesignProblem(space, full_track, options.model_copy(update={"position_weight": 0.0})))


def what_it_takes(rows: list[dict], target_pct: float) -> str:
    """The answer line: no change needed (the unchanged problem reaches the target), else the first
    lever (config order) reaching it, else the best found."""
    base = [r for r in rows if r["lever"] == "none"]
    if base and base[0]["coverage_pct"] >= target_pct:
        return f"no change needed: {base[0]['coverage_pct']:.1f} %"
    for r in rows:
        if r["lever"] != "none" and r["coverage_pct"] >= target_pct:
            return f"{r['lever']}: {r['coverage_pct']:.1f} %"
    best = max(rows, key=lambda r: r["coverage_pct"])
    return f"none found within the limits: best {best['coverage_pct']:.1f} % ({best['lever']})"


def run_explore(ecfg: ExploreConfig, *, echo: Callable[[str], Any] | None = None) -> dict[str, Any]:
    """Optimise every lever of every case; ``{"cases": [{"case", "rows", "answer"}], ...}`` (JSON-ready)."""
    echo = echo or (lambda s: print(s, flush=True))
    cfg = _study_config(ecfg.study)
    keys = [case_label(i, c.name) for i in cfg.instruments for c in cfg.cases]
    want = keys if ecfg.cases is None else ecfg.cases
    unknown = [k for k in want if k not in keys]
    if unknown:  # before the first computation
        raise ConfigError(f"explore: unknown case {unknown[0]!r}; the study has {keys}")
    t_all = time.perf_counter()
    # Refused here, before any optimisation, if no scaffold of the study can hold it.
    ts = cb.load_study_task(cfg, cfg.task, out_dir=Path(tempfile.mkdtemp(prefix="explore-")), echo=echo)
    cfg = cb.studied_config(cfg, {cfg.task.label: ts}, echo)  # a hand the recording lacks: skipped, with a note
    red = cb.reduce_for_optimisation(ts, cfg.task.max_samples)
    levers = [Lever(name="none")] + list(ecfg.levers)
    out_cases = []
    for instrument in cfg.instruments:
        for case in cfg.cases:
            key = case_label(instrument, case.name)
            if key not in want:
                continue
            fit = cb.fit_standard_for(cb.standard_fit_plan(cfg, cfg.instruments[instrument]), ts[instrument],
                                      case.scaffold_radius_si, measure="area", curvature=case.curvature)
            rows = []
            for lever in levers:
                lcfg, reduced, full_obj, full = _lever_problems(cfg, lever, case, instrument, ts[instrument],
                                                                red[instrument])
                std = _extend(fit.design, reduced.space.n_tendons) if fit.design is not None else None
                x0 = cb.vector_of(std, reduced.space) if std is not None else None
                ocfg = lcfg.model_copy(update={"optimiser": lcfg.optimiser.model_copy(
                    update={"method": ecfg.method, "starts": ecfg.seeds, "workers": 1})})
                t = time.perf_counter()
                with tempfile.TemporaryDirectory(prefix="explore-ckpt-") as d:
                    x, rounds, info = optimise_verified(
                        reduced, full_obj, x0,
                        plan=optimiser_plan(ocfg, max_evals=ecfg.evals,
                                            rng_seed=cb.rng_seed_for(cfg.optimiser.seed, f"explore/{key}/{lever.name}")),
                        ckpt=Path(d) / "l.ckpt", resume=False, executor=None, label=f"{key} [{lever.name}]",
                        echo=lambda s: None)
                design = full.space.to_design(x)
                cov = 100.0 * float(full.coverage(design)[0])
                area = float(full.workspace(design, "area")[0]) * 1e4
                ev = full.evaluate(x)
                row = {"lever": lever.name, "lever_spec": lever.model_dump(exclude_none=True),
                       "coverage_pct": cov, "area_cm2": area, "band": int(ev.band),
                       "nfev": int(sum(r.nfev for _, r in rounds)), "wall_s": time.perf_counter() - t,
                       "dim": reduced.dim, "design": design.to_dict()}
                rows.append(row)
                echo(f"{key} [{lever.name}]: {cov:.1f} % of the task, {area:.2f} cm² "
                     f"({row['nfev']} evaluations, {row['wall_s']:.0f} s)")
            out_cases.append({"case": key, "rows": rows, "answer": what_it_takes(rows, ecfg.target_pct)})
    return {"target_pct": ecfg.target_pct, "evals_per_lever": ecfg.evals, "seeds": ecfg.seeds,
            "method": ecfg.method, "study": ecfg.study, "synthetic": cfg.task.source != "file",
            "task_tag": task_tag(cfg.task),
            "wall_s": time.perf_counter() - t_all, "cases": out_cases, "config": ecfg.model_dump()}


def format_explore(result: dict[str, Any]) -> str:
    """The per-case table and the answer line, as terminal text."""
    lines = [f"What it takes to reach {result['target_pct']:g} % of the task "
             f"({result['method']}, {result['evals_per_lever']} evaluations × {result['seeds']} start(s) per lever"
             + ("; task-space: synthetic" if result.get("synthetic") else "") + ")"]
    for c in result["cases"]:
        lines.append(f"\n{c['case']}")
        base = next(r for r in c["rows"] if r["lever"] == "none")
        for r in c["rows"]:
            lines.append(f"  {r['lever']:<40}{r['coverage_pct']:>7.1f} %{r['area_cm2']:>8.2f} cm²"
                         f"{r['coverage_pct'] - base['coverage_pct']:>+8.1f} pp   ({r['dim']} parameters)")
        lines.append(f"  → {c['answer']}")
    return "\n".join(lines)
