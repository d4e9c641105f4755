"""The frozen per-run plan: the study configuration translated once, before any job runs.

:func:`plan_run` reads a :class:`~cyclopt.study.config.StudyConfig` and returns a :class:`RunPlan`: the
baseline's :class:`BaselinePlan`, one :class:`CasePlan` per instrument × case and the
:class:`BimanualPlan`. The jobs (:func:`cyclopt.study.casejobs.run_case`, ``run_baseline``,
:func:`cyclopt.study.bimanual.run_bimanual_case`, :func:`cyclopt.study.verify.optimise_verified`) take
their plan and never see the configuration; the driver (:mod:`cyclopt.study.casestudy`) is the one
that reads it.

What a job optimises with is an :class:`OptimiserPlan`: the study's name (the checkpoints' problem
ids), the job's budget and random seed (``rng_seed``: :func:`cyclopt.study.build.rng_seed_for` of the
study's ``optimiser.seed`` and the job's label), the starts of its first round as
``(method, options, rng_seed, max_evals)`` (:class:`Start`), and every method's options for the
verification rounds (which go on with a start's method; the last, full-task one is the hybrid's).

The problems are built by the functions every study and bench shares (``case_problems``,
``build_baseline``) from plan-shaped arguments (:class:`~cyclopt.study.build.CaseProblemPlan`,
:class:`~cyclopt.study.build.BaselineProblemPlan`: the design space, the objective options, the
standard's :class:`~cyclopt.study.build.StandardFitPlan`): the plan says what to build, the job builds
it on the task-space it is given. No job holds the configuration: nothing in a :class:`RunPlan` is a
``StudyConfig`` (tests/test_plan.py walks it).

Examples
--------
>>> from cyclopt.study.config import load_preset
>>> plan = plan_run(load_preset("quick"))
>>> [j.label for j in plan.jobs][:2]
['baseline', 'left/single curvature, 70 mm']
>>> plan.cases[0].optimiser.starts[0].method
'hybrid'
>>> plan.bimanual.max_evals == load_preset("quick").bimanual.max_evals
True
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..bimanual.problem import BimanualOptions
from ..optim.registry import OPTIMISERS
from ..reference import seed_cases
from .bestknown import best_known_for, seed_spread_for, task_tag, what_it_takes_for
from .build import (
    baseline_differences,
    BaselineProblemPlan,
    CaseProblemPlan,
    baseline_problem_plan,
    build_baseline,
    case_problem_plan,
    case_problems,
    design_space,
    load_label,
    objective_options,
    optimiser_options,
    rng_seed_for,
)
from .config import CaseConfig, StudyConfig, start_methods
from .names import case_label, case_slug
from .verify import OptimiserPlan, Start, first_round_evals

__all__ = ["PAPER_TABLES", "Start", "OptimiserPlan", "optimiser_plan", "CasePlan", "BaselinePlan", "JointPlan",
           "BimanualPlan", "RunPlan", "plan_run", "bimanual_plan", "joint_plan"]

#: The seed paper's Tables I and II (cyclopt/reference/seed.json, with its citation):
#: (instrument, case) → standard_pct, standard_cm2, optimised_pct, optimised_cm2,
#: measured by the seed on its unpublished recording.
PAPER_TABLES: dict[tuple[str, str], dict[str, float]] = seed_cases()


def _frozen(d: Mapping[str, Any]) -> dict[str, Any]:
    # A copy of its own (a plain dict: the plan travels to the job workers, and a mapping proxy does not pickle);
    # a plan is not changed once made, and a job copies what it puts into its result.
    return dict(d)


# ---------------------------------------------------------------- optimisation
def optimiser_plan(cfg, *, max_evals: int, rng_seed: int) -> OptimiserPlan:
    """The :class:`OptimiserPlan` of a job of ``cfg`` (a study configuration) with this budget and seed."""
    options = {m: _frozen(optimiser_options(cfg, m)) for m in OPTIMISERS}
    n1 = first_round_evals(max_evals)
    starts = tuple(Start(m, options[m], rng_seed + 1000 * k, n1) for k, m in enumerate(start_methods(cfg.optimiser)))
    return OptimiserPlan(cfg.name, int(max_evals), int(rng_seed), starts, _frozen(options))


# ---------------------------------------------------------------- the jobs
@dataclass(frozen=True)
class CasePlan:
    """One instrument × case.

    ``problems(ts_full, ts_red, fit_stage=None)`` builds its :class:`cyclopt.study.build.CaseProblems`
    (the reduced and full problems, the fitted standard configurations and their vectors) from ``build``
    (:class:`cyclopt.study.build.CaseProblemPlan`: the case's design space, objective options and standard fit).
    ``paper`` holds the seed paper's published numbers of the case (empty if it publishes none);
    ``best_known``, ``seed_spread``, ``what_it_takes`` the stored bench entries of this task
    (:mod:`cyclopt.study.bestknown`), None where there are none. ``export`` is None when no part is
    written, else ``{"task": task label, "write_violations": bool}``.
    """

    instrument: str
    case: CaseConfig
    label: str
    slug: str
    load_label: str
    standard_grid: tuple[int, int]
    build: CaseProblemPlan = field(repr=False)
    optimiser: OptimiserPlan
    figure_step_m: float
    method: str
    paper: Mapping[str, float]
    best_known: Mapping[str, Any] | None
    seed_spread: Mapping[str, Any] | None
    what_it_takes: Mapping[str, Any] | None
    export: Mapping[str, Any] | None

    def problems(self, ts_full, ts_red, **kw):
        """:func:`cyclopt.study.build.case_problems` of this case on ``ts_full`` and its reduction ``ts_red``."""
        return case_problems(self.build, ts_full, ts_red, **kw)


@dataclass(frozen=True)
class BaselinePlan:
    """The seed's §II-C comparison. ``problems()`` builds ``(problem, full, fit, track)``
    (:func:`cyclopt.study.build.build_baseline`); ``differs_from_paper`` lists what this study changes
    of the seed's set-up (empty: the paper's numbers apply)."""

    label: str
    slug: str
    build: BaselineProblemPlan = field(repr=False)
    optimiser: OptimiserPlan
    orientation_range_deg: float
    best_known: Mapping[str, Any] | None
    differs_from_paper: tuple[str, ...]

    def problems(self):
        """:func:`cyclopt.study.build.build_baseline` of this plan."""
        return build_baseline(self.build)


@dataclass(frozen=True)
class JointPlan:
    """One joint bimanual case: its case, each hand's design space (the case's), seed and slug."""

    case: CaseConfig
    label: str
    slug: str
    space: Any
    rng_seed: int


@dataclass(frozen=True)
class BimanualPlan:
    """Both instruments in one scaffold (docs/bimanual.md).

    ``enabled``: the run has a bimanual stage (``[bimanual] enabled`` and both hands studied).
    ``requested``: ``[bimanual] joint_cases``; ``joint``: those the run optimises (the ones it has), each with
    ``max_evals`` evaluations (``[bimanual] max_evals``: the one default of a joint case's budget).
    ``objectives``: each hand's objective options, as its single-hand cases have them.
    ``options``: the optimiser keywords (the study's method and its options); ``max_samples``:
    synchronised samples kept for the optimisation.
    """

    enabled: bool
    study: str
    requested: tuple[str, ...]
    joint: tuple[JointPlan, ...]
    max_evals: int
    max_samples: int
    collision: BimanualOptions
    objectives: Mapping[str, Any]
    options: Mapping[str, Any]

    def joint_case(self, name: str) -> JointPlan | None:
        """The plan of the joint case ``name`` (None when the run does not optimise it jointly)."""
        return next((j for j in self.joint if j.case.name == name), None)


@dataclass(frozen=True)
class RunPlan:
    """A whole run: the baseline (None if off), the cases in order, the bimanual stage, and how the
    jobs are shared out (``workers``, ``parallel``: the ``[optimiser]`` keys of that name)."""

    study: str
    baseline: BaselinePlan | None
    cases: tuple[CasePlan, ...]
    bimanual: BimanualPlan
    workers: int
    parallel: str

    @property
    def jobs(self) -> tuple[BaselinePlan | CasePlan, ...]:
        """The run's jobs in order: the baseline (if on), then instrument × case."""
        return ((self.baseline,) if self.baseline is not None else ()) + self.cases


# ---------------------------------------------------------------- building it
def _case_plan(cfg: StudyConfig, instrument: str, case: CaseConfig) -> CasePlan:
    label = case_label(instrument, case.name)
    o = cfg.optimiser
    tag = task_tag(cfg.task)
    takes = what_it_takes_for(tag, label)
    spread = seed_spread_for(tag, label, max_evals=o.max_evals)
    return CasePlan(
        instrument=instrument, case=case, label=label, slug=case_slug(instrument, case.name),
        load_label=load_label(cfg.instruments[instrument]),
        standard_grid=(len(cfg.standard.l_att_mm), len(cfg.standard.l_entry_mm)),
        build=case_problem_plan(cfg, instrument, case),
        optimiser=optimiser_plan(cfg, max_evals=o.max_evals, rng_seed=rng_seed_for(o.seed, label)),
        figure_step_m=cfg.workspace.step_mm / 1000.0, method=o.method,
        paper=_frozen(PAPER_TABLES.get((instrument, case.name), {})),
        best_known=best_known_for(tag, label), seed_spread=spread, what_it_takes=takes,
        export=_frozen({"task": cfg.task.label, "write_violations": cfg.export_violations}) if cfg.export_parts else None,
    )


def _baseline_plan(cfg: StudyConfig) -> BaselinePlan:
    o = cfg.optimiser
    return BaselinePlan(
        label="baseline", slug="baseline", build=baseline_problem_plan(cfg),
        optimiser=optimiser_plan(cfg, max_evals=cfg.baseline_max_evals or o.max_evals,
                                 rng_seed=rng_seed_for(o.seed, "baseline")),
        orientation_range_deg=cfg.workspace.yaw_deg, best_known=best_known_for(task_tag(cfg.task), "baseline"),
        differs_from_paper=tuple(baseline_differences(cfg)),
    )


def joint_plan(cfg: StudyConfig, case: CaseConfig) -> JointPlan:
    """The :class:`JointPlan` of ``case`` optimised for both hands of ``cfg`` (its design space, its seed)."""
    label = f"bimanual/{case.name}"
    return JointPlan(case=case, label=label, slug=case_slug("bimanual", case.name), space=design_space(cfg, case),
                     rng_seed=rng_seed_for(cfg.optimiser.seed, label))


def bimanual_plan(cfg: StudyConfig) -> BimanualPlan:
    """The bimanual stage of ``cfg``: on when ``[bimanual] enabled`` and both hands are studied."""
    b = cfg.bimanual
    hands = ("left", "right")
    on = b.enabled and all(h in cfg.instruments for h in hands)
    names = {c.name for c in cfg.cases}
    joint = tuple(joint_plan(cfg, c) for n in b.joint_cases if on and n in names for c in cfg.cases if c.name == n)
    objectives = {h: objective_options(cfg, cfg.instruments[h]) for h in hands if h in cfg.instruments}
    return BimanualPlan(enabled=on, study=cfg.name, requested=tuple(b.joint_cases), joint=joint, max_evals=b.max_evals,
                        max_samples=cfg.task.max_samples, collision=b.options(), objectives=_frozen(objectives),
                        options=_frozen(optimiser_options(cfg)))


def plan_run(cfg: StudyConfig) -> RunPlan:
    """The :class:`RunPlan` of ``cfg`` (after :func:`cyclopt.study.build.studied_config`: the hands it
    studies are those the recording has)."""
    cases = tuple(_case_plan(cfg, i, c) for i in cfg.instruments for c in cfg.cases)
    return RunPlan(study=cfg.name, baseline=_baseline_plan(cfg) if cfg.baseline else None, cases=cases,
                   bimanual=bimanual_plan(cfg), workers=cfg.optimiser.workers, parallel=cfg.optimiser.parallel)
