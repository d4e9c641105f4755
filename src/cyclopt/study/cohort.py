"""The many-recording study: a cohort of (synthetic) surgeons × repeats, designs
optimised to the whole set with a choice of aggregation, and leave-one-recording-out
validation. ``cyclopt study`` runs it (``docs/study.md``).

``run_cohort_study(config, out)``:

1. the cohort: :func:`cyclopt.data.synth.cohort_recordings` writes one Motive CSV
   + ATI CSV per recording into ``out/recording/<surgeon>/rep<k>/``; each is
   ingested through the real pipeline (one TaskSpace per recording, kept there as
   ``taskspace.npz``) and reduced for optimisation;
2. per instrument × case and per *fold* — ``all`` (every recording) and, for
   leave-one-recording-out, ``fold<k>`` (every recording but k):

   - the standard configuration fitted to the fold's recordings pooled (its
     L_att × L_entry grid search, on the full tracks);
   - for each aggregation (``pooled``, ``worst``, ``mean-floor``: see
     :mod:`cyclopt.study.aggregate`) the design optimised to the fold's reduced
     recordings, the fold's standard configuration in the first swarm;

3. every design is scored on every full (unreduced) recording; the ``all`` fit
   gives the in-sample coverage per recording, fold k's design the held-out
   coverage of recording k;
4. ``out/results.json`` (its ``study`` section), the designs, ``report.html``.

Each optimisation is one job of :func:`cyclopt.parallel.run_matrix` with its own
seed (``rng_seed_for(optimiser.seed, "instrument/case/method/fold")``) and checkpoint
(``out/checkpoints/jobs/``); a finished fold is stored as JSON
(``out/checkpoints/<instrument-case>/<method>.<fold>.json``, written atomically), so
``resume=True`` skips it. A study that finishes removes ``out/checkpoints/`` after its
results and report are written, unless ``Keep(checkpoints=True)``.

The cohort is synthetic: every number of this study depends on the synthetic
generator's model of surgeons (``docs/data.md``), not on recorded procedures.

Examples
--------
>>> cfg = load_study_preset("study-quick")
>>> cfg.cohort.n_surgeons * cfg.cohort.n_repeats
4
>>> [f.name for f in loo_folds(["a", "b", "c"])]
['all', 'fold1', 'fold2', 'fold3']
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from ..data.pipeline import ingest
from ..data.synth import cohort_profiles, cohort_recordings
from ..data.taskspace import TaskSpace, load_taskspace, save_taskspace
from ..design import Design, save_design
from ..optim.checkpoint import CheckpointMismatch
from ..parallel import Job, Problem, make_executor, parse_dask_option, run_matrix
from ..problem import DesignProblem
from ..report.figures import _plt, _save, figures_dir
from ..report.schema import Results, collect_meta, save_results
from .aggregate import AGGREGATIONS, AggregateProblem, Aggregation, pool_tracks
from .config import (
    CaseConfig,
    ConfigError,
    ConfigFamily,
    FrozenModel,
    InstrumentConfig,
    RecordingConfig,
    StudyBase,
    dump_config,
)
from .build import (
    admissible_standard_for,
    design_space,
    fit_standard_for,
    load_study_task,
    objective_options,
    optimiser_options,
    reduce_for_optimisation,
    rng_seed_for,
    standard_fit_plan,
    studied_config,
    vector_of,
)
from .casestudy import StudyInterrupted
from .names import case_slug
from .outdir import (
    RESULTS_NAME,
    Keep,
    atomic_write_json,
    finish_out_dir,
    prepare_out_dir,
    read_finished,
    read_manifest,
    run_lock,
    write_manifest,
)
from .robust import CONSTRAINT_ROUND, ObjectiveConfig, constraint_round, keep_better, method_name, violation_mm

__all__ = [
    "STUDY_PRESETS",
    "CohortConfig",
    "CohortRecording",
    "CohortStudyConfig",
    "Fold",
    "aggregate_problem",
    "format_study_tables",
    "COHORT_STUDY",
    "load_study_config",
    "load_study_preset",
    "loo_folds",
    "make_cohort",
    "run_cohort_study",
    "study_config_from_dict",
]

STUDY_PRESETS = ("study", "study-quick")


# ============================================================== configuration
class CohortConfig(FrozenModel):
    """The ``[cohort]`` section: who is recorded, how often, and how designs are fitted to them."""

    n_surgeons: int = Field(3, ge=1, le=50, description="synthetic surgeons (cohort_profiles)")
    n_repeats: int = Field(2, ge=1, le=20, description="recordings per surgeon")
    duration_s: float = Field(30.0, ge=10.0, le=600.0, description="length of each recording, s")
    seed: int = Field(0, description="seed of the cohort (profiles and recordings)")
    aggregations: list[Literal["pooled", "worst", "mean-floor"]] = Field(
        default_factory=lambda: list(AGGREGATIONS), description="how a design is optimised to several recordings")
    floor_pct: float = Field(80.0, ge=0.0, le=100.0,
                             description="mean-floor: least coverage of every recording before the penalty, %")
    max_samples: int = Field(150, gt=0, description="samples per recording kept for optimisation (reduced)")
    leave_one_out: bool = Field(True, description="leave-one-recording-out validation (one fold per recording)")
    robust_aggregations: list[Literal["pooled", "worst", "mean-floor"]] = Field(
        default_factory=list, description="aggregations also optimised with the robust coverage of "
        "[objective.robust] (methods robust-<aggregation>)")

    @model_validator(mode="after")
    def _checks(self):
        if self.n_surgeons * self.n_repeats < 2:
            raise ValueError("a study needs at least 2 recordings (n_surgeons × n_repeats ≥ 2)")
        if len(set(self.aggregations)) != len(self.aggregations):
            raise ValueError(f"aggregations must not repeat, got {self.aggregations}")
        if len(set(self.robust_aggregations)) != len(self.robust_aggregations):
            raise ValueError(f"robust_aggregations must not repeat, got {self.robust_aggregations}")
        return self


class CohortStudyConfig(StudyBase):
    """A many-recording study: the recordings (or a synthetic cohort), the cases and
    instruments, design space and optimiser.

    The keys are those of :class:`~cyclopt.study.config.StudyBase` plus
    ``[[recordings]]`` — each a recording table as ``[task]`` of a case study
    (``source = "file"`` with ``path``, ``source = "recording"`` with ``motive``/``ft``,
    or a synthetic one; relative paths are relative to the TOML) — or, when no
    recordings are named, the synthetic ``[cohort]``.
    """

    name: str = Field("cohort", min_length=1)
    cases: list[CaseConfig] = Field(default_factory=lambda: [
        CaseConfig(name="single curvature, 70 mm", curvature="single", bowel_diameter_mm=70.0)], min_length=1)
    instruments: dict[str, InstrumentConfig] = Field(default_factory=lambda: {"left": InstrumentConfig()},
                                                     min_length=1)
    cohort: CohortConfig = CohortConfig()
    objective: ObjectiveConfig = ObjectiveConfig()
    recordings: list[RecordingConfig] = Field(
        default_factory=list, description="the recordings studied (none: the synthetic [cohort])")

    @model_validator(mode="after")
    def _recordings(self):
        if self.recordings:
            if len(self.recordings) < 2:
                raise ValueError("recordings: a study needs at least 2 recordings")
            labels = [r.label for r in self.recordings]
            if len(set(labels)) != len(labels):
                raise ValueError(f"recordings: names must be unique (set name = '...'), got {labels}")
        return self

    @property
    def synthetic(self) -> bool:
        return not self.recordings or all(r.synthetic for r in self.recordings)


#: The cohort study's configuration family (``cyclopt study``; presets ``study``, ``study-quick``): the one loader
#: of :class:`cyclopt.study.config.ConfigFamily`, as the case study's.
COHORT_STUDY: ConfigFamily[CohortStudyConfig] = ConfigFamily(CohortStudyConfig, STUDY_PRESETS, "study preset")
#: :meth:`~cyclopt.study.config.ConfigFamily.from_dict` of the cohort study.
study_config_from_dict = COHORT_STUDY.from_dict
#: The packaged study presets: ``study`` (default) and ``study-quick`` (CI).
load_study_preset = COHORT_STUDY.preset
#: A cohort study TOML; keys the file lacks come from ``base`` (a preset) if given: ``load_study_config(path, base=None)``.
load_study_config = COHORT_STUDY.load


def _config_key(cfg: CohortStudyConfig) -> str:
    """A digest of everything that changes the results (not the worker count)."""
    data = cfg.model_dump()
    data["optimiser"].pop("workers", None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


# ===================================================================== cohort
@dataclass(frozen=True)
class CohortRecording:
    """One recording of the cohort: its name, who and which repeat, the ingested task-space."""

    name: str
    surgeon: str
    repeat: int
    directory: Path
    taskspace: TaskSpace


def make_cohort(cohort: CohortConfig, out_dir: str | os.PathLike, *, reuse: bool = False,
                echo: Callable[[str], Any] | None = None) -> list[CohortRecording]:
    """Generate the cohort's recordings as files and ingest each through the real pipeline.

    Parameters
    ----------
    cohort : CohortConfig
    out_dir : path
        Gets ``<surgeon>/rep<k>/`` per recording (Motive ``take.csv``, ATI ``ft.csv``,
        pivot takes, ``ingest.json``, and the ingested ``taskspace.npz``) and ``index.json``.
    reuse : bool
        Load ``taskspace.npz`` files already there (a resumed run) instead of regenerating.

    Returns
    -------
    list of CohortRecording
        Surgeon-major order (surgeon-1/rep1, surgeon-1/rep2, surgeon-2/rep1, ...);
        deterministic for ``cohort.seed``. The recordings are synthetic.
    """
    echo = echo or (lambda s: None)
    out = Path(out_dir)
    names = [p.name for p in cohort_profiles(0, cohort.n_surgeons)]  # names only (surgeon-1, ...)
    expected = [(s, k + 1, out / s / f"rep{k + 1}") for s in names for k in range(cohort.n_repeats)]
    marker = out / "cohort.json"
    key = cohort.model_dump(include={"n_surgeons", "n_repeats", "duration_s", "seed"})
    if reuse and marker.exists() and json.loads(marker.read_text()) == key \
            and all((d / "taskspace.npz").exists() for _, _, d in expected):
        echo(f"cohort: {len(expected)} recordings ingested earlier, kept ({out})")
        return [CohortRecording(f"{s}/rep{k}", s, k, d, load_taskspace(d / "taskspace.npz")) for s, k, d in expected]
    t0 = time.perf_counter()
    echo(f"cohort: {cohort.n_surgeons} synthetic surgeons × {cohort.n_repeats} repeats, {cohort.duration_s:g} s each "
         f"(seed {cohort.seed}) → Motive + ATI files in {out}")
    recs = cohort_recordings(cohort.seed, out, n_surgeons=cohort.n_surgeons, n_repeats=cohort.n_repeats,
                             preset="esd", duration=cohort.duration_s)
    result = []
    for (s, k, d), rec in zip(expected, recs):
        ts = ingest(rec.motive, rec.ft, rec.options)
        meta = dict(ts.meta)
        prof = rec.truth.meta["profile"]
        meta["synthetic"] = {"cohort_seed": cohort.seed, "surgeon": s, "repeat": k, "profile": prof}
        ts = TaskSpace(ts.tracks, meta)
        save_taskspace(ts, d / "taskspace.npz")
        result.append(CohortRecording(f"{s}/rep{k}", s, k, d, ts))
        echo(f"  {s}/rep{k}: ingested, {', '.join(f'{n} {len(ts[n])} samples' for n in ts.instruments)}")
    atomic_write_json(marker, key)
    echo(f"cohort: ready ({time.perf_counter() - t0:.1f} s)")
    return result


def load_recordings(cfg: "CohortStudyConfig", out_dir: str | os.PathLike, *, reuse: bool = False,
                    echo: Callable[[str], Any] | None = None) -> list[CohortRecording]:
    """The study's recordings: the ``[[recordings]]`` named (each through
    :func:`cyclopt.study.build.load_recording`), else the synthetic ``[cohort]``."""
    if not cfg.recordings:
        return make_cohort(cfg.cohort, out_dir, reuse=reuse, echo=echo)
    echo = echo or (lambda s: None)
    out = Path(out_dir)
    recs = []
    seen: dict[str, str] = {}
    for k, rc in enumerate(cfg.recordings):
        d = out / f"rec{k + 1}"
        ts = load_study_task(cfg, rc, out_dir=d if rc.synthetic else None, echo=echo)
        # The same recording twice (under two names, or as .csv and .npz) would make a "held-out"
        # score an in-sample one: refused, by the content of the tracks the study uses.
        used = [i for i in sorted(cfg.instruments) if i in ts.instruments]
        digest = recording_digest(ts, used)
        if digest in seen:
            raise ConfigError(f"recordings[{k}] ({rc.label!r}) is the same recording as {seen[digest]} "
                              f"(identical {', '.join(used)} samples, sha256 {digest[:12]}): "
                              "a study needs distinct recordings; remove one")
        seen[digest] = f"recordings[{k}] ({rc.label!r})"
        recs.append(CohortRecording(rc.label, rc.label, 1, d, ts))
        echo(f"  {rc.label}: {', '.join(f'{n} {len(ts[n])} samples' for n in ts.instruments)}")
    return recs


def recording_digest(ts: TaskSpace, instruments: Sequence[str]) -> str:
    """sha256 of the samples (times, positions, rotations, forces, torques) of ``instruments`` in ``ts``."""
    h = hashlib.sha256()
    for name in instruments:
        t = ts[name]
        h.update(name.encode() + b"\0")
        for a in (t.times, t.positions, t.rotations, t.forces, t.torques):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Fold:
    """A training set of the study: ``all`` recordings, or all but ``heldout`` (leave-one-out)."""

    name: str
    train: tuple[int, ...]
    heldout: int | None


def loo_folds(recordings: Sequence[Any], *, leave_one_out: bool = True) -> list[Fold]:
    """The in-sample fold ``all`` and, with ``leave_one_out``, one fold per recording.

    Fold ``fold<k+1>`` trains on every recording but k and holds k out; every
    recording is held out exactly once.
    """
    n = len(recordings)
    folds = [Fold("all", tuple(range(n)), None)]
    if leave_one_out:
        folds += [Fold(f"fold{k + 1}", tuple(i for i in range(n) if i != k), k) for k in range(n)]
    return folds


# ==================================================================== problems
def aggregate_problem(space, options, tracks, aggregation: Aggregation, floor: float) -> AggregateProblem:
    """An :class:`AggregateProblem` over ``tracks`` (one DesignProblem per track)."""
    return AggregateProblem([DesignProblem(space, t, options) for t in tracks], aggregation, floor)


def _job_problem(space, options, tracks, aggregation: Aggregation, floor: float):
    """Job factory (module level, so a Dask worker can unpickle it): builds the problem where it runs."""
    agg = aggregate_problem(space, options, tracks, aggregation, floor)
    return Problem(agg, agg.bounds, agg.periodic, False)


class _Scorer:
    """Coverage of a design on every full recording, and its area on all of them pooled."""

    def __init__(self, space, options, tracks):
        self.problems = [DesignProblem(space, t, options) for t in tracks]
        self.pooled = DesignProblem(space, pool_tracks(tracks), options)
        self.space = space

    def __call__(self, design) -> dict[str, Any]:
        cov = [100.0 * float(p.coverage(design)[0]) for p in self.problems]
        pooled = 100.0 * float(self.pooled.coverage(design)[0])
        area, _ = self.pooled.workspace(design, "area")
        # A coverage is only worth printing with whether the design breaks a constraint on that
        # recording (a crossing on the full task the reduced one did not show): total, mm.
        x = vector_of(design, self.space)
        viol = [float(sum(violation_mm(p, x).values())) for p in self.problems]
        return {"coverage_pct": cov, "pooled_coverage_pct": pooled, "area_cm2": float(area) * 1e4,
                "violation_mm": viol}


# ====================================================================== runner
def _fold_path(out: Path, instrument: str, case: str, method: str, fold: str) -> Path:
    return out / "checkpoints" / case_slug(instrument, case) / f"{method}.{fold}.json"


def _load_fold(path: Path, key: str) -> dict | None:
    data = read_finished(path)
    if data is None:
        return None
    if data.get("config_key") != key:
        raise ConfigError(f"{path}: this fold was computed with another configuration; "
                          "start afresh with --force (or resume with the configuration it was made with)")
    return data


def _record(fold: Fold, method: str, design, scores: dict, names: list[str], key: str, **extra) -> dict[str, Any]:
    cov = scores["coverage_pct"]
    train = [cov[i] for i in fold.train]
    rec = {
        "method": method, "fold": fold.name, "train": [names[i] for i in fold.train],
        "heldout": None if fold.heldout is None else names[fold.heldout],
        "design": design.to_dict(), "coverage_pct": cov, "pooled_coverage_pct": scores["pooled_coverage_pct"],
        "area_cm2": scores["area_cm2"], "train_mean_pct": float(np.mean(train)), "train_worst_pct": float(np.min(train)),
        "heldout_coverage_pct": None if fold.heldout is None else cov[fold.heldout], "config_key": key,
        "violation_mm": scores["violation_mm"],
        "heldout_violation_mm": None if fold.heldout is None else scores["violation_mm"][fold.heldout],
    }
    rec.update(extra)
    return rec


class _Progress:
    """Prints progress inside a serial job (the minimize callback) at most every ``every`` s.

    The rate (hence the time left) is measured from the first iteration on, so the
    start-up of the first one (worker processes, kernels loading) does not distort it.
    """

    def __init__(self, echo, label: str, max_evals: int, every: float = 10.0):
        self.echo, self.label, self.max_evals, self.every = echo, label, max_evals, every
        self.first: tuple[float, int] | None = None  # (time, nfev) of the first iteration
        self.last = time.perf_counter()

    def __call__(self, res) -> None:
        now = time.perf_counter()
        if self.first is None:
            self.first = (now, res.nfev)
        if now - self.last < self.every:
            return
        self.last = now
        t1, n1 = self.first
        rate = (res.nfev - n1) / max(now - t1, 1e-9)
        left = f", about {max(self.max_evals - res.nfev, 0) / rate:.0f} s left in this job" if rate > 0 else ""
        self.echo(f"    {self.label}: {res.nfev}/{self.max_evals} evaluations, best {res.fun:.5g}, "
                  f"stage {res.stage}{left}")


def run_cohort_study(cfg: CohortStudyConfig, out: str | os.PathLike = "out-study", *, resume: bool = False,
                     force: bool = False, dask: str | None = None, echo: Callable[[str], Any] | None = None,
                     command: str | None = None, report: bool = True,
                     on_fold: Callable[[dict], Any] | None = None, resume_hint: str | None = None,
                     manifest: dict[str, Any] | None = None, keep: Keep | None = None):
    """Run the many-recording study; write ``out/``.

    One live run per folder (``out/.cyclopt.lock``); ``manifest`` and ``resume_hint``
    go to ``out/run.json`` as in :func:`cyclopt.study.casestudy.run_study`.

    Parameters
    ----------
    cfg : CohortStudyConfig
    out : path
        Output folder; refused if it holds results, unless ``resume`` or ``force``.
    resume : bool
        Continue an interrupted run: finished folds are kept, the others continue
        from their checkpoints.
    force : bool
        Delete a previous run's results and start afresh.
    dask : str, optional
        ``"local:N"`` or ``"tcp://host:port"``: every optimisation is one task on the
        Dask cluster (``out/checkpoints`` must then be on a file system all workers
        share). Without it the optimisations run one after another here, each
        evaluating its swarm on ``cfg.optimiser.workers`` local processes.
    echo : callable, optional
        Progress lines (default: print).
    on_fold : callable, optional
        Called with each finished fold's record (a dict) as it is stored.
    keep : Keep, optional
        What the finished study keeps beyond its results (default: no checkpoints, no pretty copy;
        the cohort's recordings in ``out/recording/`` are always kept: a resume reads them back).

    Returns
    -------
    cyclopt.report.schema.Results
        With the ``study`` section; also written to ``out/results.json``.

    Raises
    ------
    StudyInterrupted
        On Ctrl-C; checkpoints are kept for ``resume=True``.
    """
    command = command or " ".join(["cyclopt", *sys.argv[1:]])
    echo = echo or (lambda s: print(s, flush=True))
    # Recordings read from files are loaded and checked before anything is written to ``out``
    # (no lock, no run.json on a bad recording); synthetic ones are generated into out/recording.
    preloaded = None
    if cfg.recordings and not any(r.synthetic for r in cfg.recordings):
        preloaded = load_recordings(cfg, Path(out) / "recording", echo=echo)
        studied_config(cfg, {r.name: r.taskspace for r in preloaded})  # a required hand missing: refused here
    with run_lock(out, command):
        return _run_cohort_study(cfg, Path(out), resume=resume, force=force, dask=dask, echo=echo, command=command,
                                 report=report, on_fold=on_fold, resume_hint=resume_hint, manifest=manifest,
                                 preloaded=preloaded, keep=keep or Keep())


def _run_cohort_study(cfg, out: Path, *, resume, force, dask, echo, command, report, on_fold, resume_hint,
                      manifest, preloaded, keep: Keep):
    if dask is not None:
        parse_dask_option(dask)  # a bad spec fails before any work
    if resume:
        keep = keep.resumed(read_manifest(out))
    out = prepare_out_dir(out, resume=resume, force=force)
    hint = resume_hint or f"cyclopt study --resume --out {out}"
    write_manifest(out, **(manifest or {}), resume=hint, finished=False, keep=keep.as_dict())
    t_start = time.perf_counter()
    key = _config_key(cfg)
    dump_config(cfg, out / "config.resolved.toml")
    timings: dict[str, float] = {}
    seeds: dict[str, int] = {"cohort": cfg.cohort.seed, "optimiser": cfg.optimiser.seed}
    robust_methods = {method_name(a, robust=True): a for a in cfg.cohort.robust_aggregations}
    methods = ["standard", *cfg.cohort.aggregations, *robust_methods]
    try:
        t = time.perf_counter()
        cohort = preloaded or load_recordings(cfg, out / "recording", reuse=resume, echo=echo)
        # A hand the recordings lack is skipped (with a note), as in the case study.
        cfg = studied_config(cfg, {r.name: r.taskspace for r in cohort}, echo)
        names = [r.name for r in cohort]
        reduced = [reduce_for_optimisation(r.taskspace, cfg.cohort.max_samples, "cohort.max_samples") for r in cohort]
        timings["cohort"] = time.perf_counter() - t
        folds = loo_folds(cohort, leave_one_out=cfg.cohort.leave_one_out)
        records: dict[tuple[str, str, str, str], dict] = {}
        jobs, job_info = [], {}
        scorers = {}
        n_total = len(cfg.instruments) * len(cfg.cases) * len(folds) * len(methods)

        def store(rec: dict, path: Path, inst: str, case: str) -> None:
            atomic_write_json(path, rec)
            records[(inst, case, rec["method"], rec["fold"])] = rec
            msg = (f"[{len(records)}/{n_total}] {inst}/{case}/{rec['method']}/{rec['fold']}: "
                   f"training mean {rec['train_mean_pct']:.1f} %, worst {rec['train_worst_pct']:.1f} %")
            if rec["heldout"] is not None:
                msg += f"; held out {rec['heldout']}: {rec['heldout_coverage_pct']:.1f} %"
            else:
                msg += f"; all pooled {rec['pooled_coverage_pct']:.1f} %, area {rec['area_cm2']:.2f} cm²"
            echo(msg + f"  ({time.perf_counter() - t_start:.0f} s)")
            if on_fold is not None:
                on_fold(rec)

        # -- the standard configuration per fold (also the optimisers' first-swarm point) ----------
        t = time.perf_counter()
        for inst, icfg in cfg.instruments.items():
            for case in cfg.cases:
                space = design_space(cfg, case)
                options = objective_options(cfg, icfg)
                scorer = scorers[(inst, case.name)] = _Scorer(space, options, [r.taskspace[inst] for r in cohort])
                for fold in folds:
                    path = _fold_path(out, inst, case.name, "standard", fold.name)
                    rec = _load_fold(path, key) if resume else None
                    if rec is not None:
                        records[(inst, case.name, "standard", fold.name)] = rec
                        echo(f"{inst}/{case.name}/standard/{fold.name}: finished earlier, kept")
                    else:
                        echo(f"{inst}/{case.name}/standard/{fold.name}: fitting the standard configuration to "
                             f"{len(fold.train)} recordings pooled")
                        tf = time.perf_counter()
                        track = pool_tracks([cohort[i].taskspace[inst] for i in fold.train])
                        # The seed's §IV-C standard: the case's curvature, as the case study fits it; the
                        # straight-tool fit (another basin) joins the first swarm as a second start.
                        std_plan = standard_fit_plan(cfg, icfg)
                        fit = fit_standard_for(std_plan, track, case.scaffold_radius_si, measure="area",
                                               curvature=case.curvature)
                        extra = _admissible_standard(std_plan, fit, track, space, options, case.scaffold_radius_si,
                                                     scorer, echo, f"{inst}/{case.name}/standard/{fold.name}",
                                                     curvature=case.curvature)
                        if case.curvature != "straight":
                            straight = fit_standard_for(std_plan, track, case.scaffold_radius_si, measure="area")
                            extra["straight_design"] = straight.design.to_dict()
                        store(_record(fold, "standard", fit.design, scorer(fit.design), names, key,
                                      l_att_m=fit.l_att, l_entry_m=fit.l_entry, wall_time_s=time.perf_counter() - tf,
                                      **extra),
                              path, inst, case.name)
                    # -- the optimisations of this fold, as jobs --------------------------------------
                    # The optimisers' start and the candidate they must beat: the standard, or the
                    # standard fitted among admissible designs when it breaks a constraint on the
                    # fold's full task (none: no such standard on the grid).
                    std_rec = records[(inst, case.name, "standard", fold.name)]
                    cand = std_rec["admissible_design"] if "admissible_design" in std_rec else std_rec["design"]
                    x_std = None if cand is None else vector_of(Design.from_dict(cand), space)
                    sd = std_rec.get("straight_design")
                    x_straight = None if sd is None else vector_of(Design.from_dict(sd), space)
                    starts = [x for x in (x_std, x_straight) if x is not None]
                    full_train = [cohort[i].taskspace[inst] for i in fold.train]
                    for method in [*cfg.cohort.aggregations, *robust_methods]:
                        agg = robust_methods.get(method, method)
                        opts = options if method not in robust_methods else options.model_copy(
                            update={"robust": cfg.objective.robust.options()})
                        label = f"{inst}/{case.name}/{method}/{fold.name}"
                        seed = seeds[label] = rng_seed_for(cfg.optimiser.seed, label)
                        path = _fold_path(out, inst, case.name, method, fold.name)
                        rec = _load_fold(path, key) if resume else None
                        if rec is not None:
                            records[(inst, case.name, method, fold.name)] = rec
                            echo(f"{label}: finished earlier, kept")
                            continue
                        red_train = [reduced[i][inst] for i in fold.train]
                        jobs.append(_make_job(cfg, space, opts, red_train, agg,
                                              seed, f"{case_slug(inst, case.name)}.{method}.{fold.name}",
                                              np.vstack(starts) if starts else None,
                                              label, echo if dask is None else None))
                        floor = cfg.cohort.floor_pct / 100.0
                        judge = functools.partial(_judge, space, opts, full_train, agg, floor, x_std)
                        # The optimiser saw the reduced recordings only: a constraint round on the full ones.
                        fix = functools.partial(
                            constraint_round, functools.partial(aggregate_problem, space, opts, aggregation=agg,
                                                                floor=floor),
                            red_train, full_train, x_std=x_std, seed=seed + 7, echo=echo, label=label,
                            max_evals=int(round(CONSTRAINT_ROUND * cfg.optimiser.max_evals)),
                            minimize_options=optimiser_options(cfg))
                        job_info[jobs[-1].name] = (inst, case.name, method, fold, path, seed, judge, fix)
        timings["standard fits"] = time.perf_counter() - t

        # -- run the optimisations ---------------------------------------------------------------
        t = time.perf_counter()
        if jobs:
            _run_jobs(cfg, jobs, job_info, out, resume, dask, echo, scorers, names, key, store)
        timings["optimisations"] = time.perf_counter() - t
    except KeyboardInterrupt:
        raise StudyInterrupted(f"finished folds and checkpoints kept in {out / 'checkpoints'}: "
                               f"continue with `{hint}`") from None

    # -- assemble the results -----------------------------------------------------------------
    designs = out / "designs"
    (designs / "folds").mkdir(parents=True, exist_ok=True)
    entries, notes = [], []
    for inst in cfg.instruments:
        for case in cfg.cases:
            slug = case_slug(inst, case.name)
            areas = []
            for method in methods:
                full = records[(inst, case.name, method, "all")]
                held = held_v = held_kept = None
                if cfg.cohort.leave_one_out:
                    fr = [records[(inst, case.name, method, f.name)] for f in folds[1:]]
                    held = [r["heldout_coverage_pct"] for r in fr]
                    held_v = [r["heldout_violation_mm"] for r in fr]
                    held_kept = None if method == "standard" else [r["kept"] for r in fr]
                entries.append({"instrument": inst, "case": case.name, "method": method, "design": full["design"],
                                "coverage_pct": full["coverage_pct"], "heldout_coverage_pct": held,
                                "pooled_coverage_pct": full["pooled_coverage_pct"],
                                "violation_mm": full["violation_mm"], "heldout_violation_mm": held_v,
                                "kept": full.get("kept"), "heldout_kept": held_kept})
                if method == "standard":
                    for f in folds:
                        r = records[(inst, case.name, method, f.name)]
                        if r["standard_violation_mm"]:
                            what = ", ".join(f"{k} by {a:.2f} mm" for k, a in r["standard_violation_mm"].items())
                            adm = r.get("admissible_coverage_pct")
                            tail = ("no admissible standard on the grid" if adm is None else
                                    f"the standard fitted among admissible designs ({np.mean(adm):.1f} % mean over "
                                    "the recordings) was the optimisers' start and the candidate they had to beat")
                            notes.append(f"{inst}, {case.name}, fold {f.name}: the standard configuration breaks "
                                         f"{what} on the fold's full recordings; {tail}.")
                for f in folds if method != "standard" else []:
                    cr = records[(inst, case.name, method, f.name)].get("constraint_round") or {}
                    if cr.get("violation_before_mm"):
                        after = cr["violation_after_mm"]
                        notes.append(
                            f"{inst}, {case.name}, {method}, fold {f.name}: the optimised design broke "
                            + ", ".join(f"{k} by {a:.2f} mm" for k, a in cr["violation_before_mm"].items())
                            + f" on the full training recordings; {cr['rounds']} constraint round(s) (+"
                            f"{cr['added_samples']} samples) left it "
                            + ("admissible" if not after else "breaking " + ", ".join(
                                f"{k} by {a:.2f} mm" for k, a in after.items())) + ".")
                areas.append(f"{method} {full['area_cm2']:.2f}")
                save_design(Design.from_dict(full["design"]), designs / f"{slug}-{method}.json")
                for f in folds[1:]:
                    save_design(Design.from_dict(records[(inst, case.name, method, f.name)]["design"]),
                                designs / "folds" / f"{slug}-{method}-{f.name}.json")
            notes.append(f"{inst}, {case.name}: dexterous workspace area in the plane of all recordings pooled "
                         f"(cm², designs fitted to all recordings): " + ", ".join(areas) + ".")
    recordings = [{"name": r.name, "surgeon": r.surgeon, "repeat": r.repeat,
                   "n_samples": int(sum(len(r.taskspace[i]) for i in cfg.instruments))} for r in cohort]
    timings["total"] = time.perf_counter() - t_start
    c = cfg.cohort
    if cfg.recordings:
        files = [Path(p).name for r in cfg.recordings for p in (r.path, r.motive, r.ft) if p]
        kind = "synthetic recordings" if cfg.synthetic else "recordings"
        title = f"CYCLOPS many-recording study ({len(cohort)} {kind}: {', '.join(names)})"
        origin = (f"The recordings: {', '.join(f'{r.label} ({r.source})' for r in cfg.recordings)}"
                  + ("; all synthetic, so every number here depends on the generator." if cfg.synthetic else "."))
        task_label = f"{len(cohort)} {kind}"
    else:
        files = []
        title = f"CYCLOPS many-recording study (synthetic cohort: {c.n_surgeons} surgeons × {c.n_repeats} repeats)"
        origin = (f"The cohort is synthetic: {c.n_surgeons} generated surgeon profiles × {c.n_repeats} repeats of "
                  f"{c.duration_s:g} s each (cyclopt.data.synth.cohort_recordings, seed {c.seed}), not recordings of "
                  "real procedures; every number here depends on that generator.")
        task_label = f"synthetic cohort of {len(cohort)} recordings"
    meta = collect_meta(
        seeds=seeds, timings_s=timings, config=cfg.model_dump(), synthetic=cfg.synthetic,
        command=command, title=title, task_label=task_label,
        task_files=files,
        notes=[origin,
               (f"Aggregations: pooled (all samples in one track), worst (worst recording first), mean-floor (mean "
               f"coverage, penalised below a floor of {c.floor_pct:g} % on any recording); standard: the standard "
               "configuration (the case's curvature, seed §IV-C) fitted to the recordings pooled, or among "
               "admissible designs where it breaks a constraint. Held out: fold k fitted to every recording but k, "
               "scored on k."), *notes],
    )
    results = Results(meta=meta, study={"recordings": recordings, "entries": entries})
    save_results(results, out / RESULTS_NAME, pretty=keep.pretty_results)
    if report:
        from ..report import write_report  # plotly, an optional extra: imported only to write the report

        figs = write_study_figures(results, figures_dir(out))
        write_report(results, out, figures=figs)
    write_manifest(out, finished=True)
    finish_out_dir(out, keep, echo)  # only now: an interrupted study keeps its checkpoints for --resume
    return results


def _judge(space, options, tracks, aggregation, floor, x_std, x):
    """:func:`~cyclopt.study.robust.keep_better` of ``x`` and ``x_std`` on the full ``tracks``."""
    return keep_better(aggregate_problem(space, options, tracks, aggregation, floor), x, x_std)


def _admissible_standard(std_plan, fit, track, space, options, radius, scorer, echo, label, *,
                         curvature: str | None = None) -> dict[str, Any]:
    """The fold record's keys on the standard's constraints on the fold's full task ``track``:
    ``standard_violation_mm`` ({constraint: mm}, empty when admissible) and, when it breaks one,
    ``admissible_design`` (the standard fitted among the grid's admissible designs; None when the
    grid has none) with its scores (:func:`cyclopt.study.build.admissible_standard_for`)."""
    std = admissible_standard_for(std_plan, track, radius, DesignProblem(space, track, options), measure="area",
                                  curvature=curvature, fit=fit, echo=echo, label=label)
    if not std.violation_mm:
        return {"standard_violation_mm": {}}
    if std.admissible is None:
        return {"standard_violation_mm": std.violation_mm, "admissible_design": None}
    adm = std.admissible
    sc = scorer(adm.design)
    return {"standard_violation_mm": std.violation_mm, "admissible_design": adm.design.to_dict(),
            "admissible_coverage_pct": sc["coverage_pct"], "admissible_l_att_m": adm.l_att,
            "admissible_l_entry_m": adm.l_entry}


def _make_job(cfg, space, options, tracks, method, seed, name, starts, label, echo):
    """One optimisation job; ``starts`` ((k, D) or None): the standards placed in its first swarm."""
    o = cfg.optimiser
    opts = {"max_evals": o.max_evals, **optimiser_options(cfg)}
    if starts is not None:
        opts["initial"] = np.atleast_2d(np.asarray(starts, float))
    if echo is not None:  # local runs only: a closure does not travel to a Dask worker
        opts["callback"] = _Progress(echo, label, o.max_evals)
    factory = functools.partial(_job_problem, space, options, tracks, method, cfg.cohort.floor_pct / 100.0)
    return Job(name, factory, opts, seed=seed, tags={"label": label})


def _run_jobs(cfg, jobs, job_info, out, resume, dask, echo, scorers, names, key, store):
    def on_result(r):
        inst, case, method, fold, path, seed, judge, fix = job_info[r.name]
        scorer = scorers[(inst, case)]
        # A design that breaks a constraint on the full training recordings (a pose the reduction
        # dropped) gets a constraint round; then never below the standard: the answer is the better
        # of the two under the objective it was optimised with, on the full training recordings, and
        # the record says which won.
        x1, cround = fix(r.x)
        x, kept, f_opt, f_std = judge(x1)
        if kept == "standard":
            echo(f"{inst}/{case}/{method}/{fold.name}: the optimised design scores {f_opt:.5g} on the full training "
                 f"recordings, the standard {f_std:.5g}: the standard is kept")
        design = scorer.space.to_design(x)
        store(_record(fold, method, design, scorer(design), names, key, seed=seed, nfev=r.nfev, nit=r.nit,
                      optimiser=r.result.method, success=bool(r.result.success),
                      objective=r.fun, stop=r.stop, wall_time_s=r.wall_s, kept=kept, full_objective=f_opt,
                      standard_full_objective=f_std, constraint_round=cround), path, inst, case)

    ckdir = out / "checkpoints" / "jobs"
    try:
        if dask is not None:
            echo(f"optimisations: {len(jobs)} jobs on Dask ({dask}), one task each, checkpoints in {ckdir}")
            run_matrix(jobs, dask, ckdir, resume, on_result=on_result)
            return
        w = cfg.optimiser.workers
        echo(f"optimisations: {len(jobs)} jobs one after another, "
             + (f"each evaluating its swarm on {w} local processes" if w > 1 else "serial"))
        # One pool shared by every job, from the one executor factory (None: serial).
        pool = make_executor(f"processes:{w}" if w > 1 else None)
        try:
            for j in jobs:
                echo(f"{j.tags['label']}: optimising, {j.options['max_evals']} evaluations, seed {j.seed}")
                run_matrix([j], "serial", ckdir, resume, inner=pool, on_result=on_result)
        finally:
            if pool is not None:
                pool.shutdown()
    except CheckpointMismatch as exc:
        raise ConfigError(f"{exc}; start afresh with --force") from None


# ===================================================================== output
def write_study_figures(results, out_dir: str | os.PathLike) -> list[Path]:
    """Static PNG + SVG per instrument × case: in-sample and held-out coverage per recording and method."""
    st = results.study
    if st is None:
        return []
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple[str, str], list] = {}
    for e in st.entries:
        groups.setdefault((e.instrument, e.case), []).append(e)
    paths = []
    names = [r.name for r in st.recordings]
    for (inst, case), entries in groups.items():
        fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(names) + 2), 3.6))
        width = 0.8 / len(entries)
        x = np.arange(len(names))
        for k, e in enumerate(entries):
            pos = x - 0.4 + width * (k + 0.5)
            bars = ax.bar(pos, e.coverage_pct, width, label=f"{e.method} (in-sample)", alpha=0.8)
            if e.heldout_coverage_pct is not None:
                ax.plot(pos, e.heldout_coverage_pct, "D", color=bars.patches[0].get_facecolor(), mec="k",
                        label=f"{e.method} (held out)")
        ax.set_xticks(x, names, rotation=30, ha="right")
        ax.set_ylim(0, 105)
        ax.set_ylabel("task-space reached (%)")
        ax.set_title(f"{inst}, {case}: coverage per recording ({results.meta.task_label or 'recordings'})")
        ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.32), frameon=False)
        fig.tight_layout()
        try:
            paths += _save(fig, out, "study-" + case_slug(inst, case))
        finally:
            plt.close(fig)
    return paths


def format_study_tables(results) -> str:
    """Terminal summary: per instrument × case and method, in-sample and held-out coverage."""
    st = results.study
    lines = []
    groups: dict[tuple[str, str], list] = {}
    for e in st.entries:
        groups.setdefault((e.instrument, e.case), []).append(e)
    names = [r.name for r in st.recordings]
    for (inst, case), entries in groups.items():
        lines.append(f"{inst}, {case}: task-space reached, %   [{results.meta.task_label or f'{len(names)} recordings'}]")
        lines.append(f"  {'method':15}{'in-sample':>10}{'':>8}{'':>8}{'held out':>10}{'':>8}  kept (all / folds)")
        lines.append(f"  {'':15}{'pooled':>10}{'mean':>8}{'worst':>8}{'mean':>10}{'worst':>8}")
        flagged = False
        for e in entries:
            h = e.heldout_coverage_pct
            hm = "—" if h is None else f"{np.mean(h):.1f}"
            hw = "—" if h is None else f"{np.min(h):.1f}"
            kept = "" if e.kept is None else f"  {e.kept}" + (
                "" if not e.heldout_kept else f" / standard in {e.heldout_kept.count('standard')} of {len(e.heldout_kept)}")
            flag = "!" if _violates(e.violation_mm) else " "
            hflag = "!" if _violates(e.heldout_violation_mm) else " "
            flagged |= flag == "!" or hflag == "!"
            lines.append(f"  {e.method:15}{e.pooled_coverage_pct:>9.1f}{flag}{np.mean(e.coverage_pct):>8.1f}"
                         f"{np.min(e.coverage_pct):>8.1f}{hm:>9}{hflag}{hw:>8}{kept}")
        lines.append("  per recording (in-sample / held out):")
        for r_i, n in enumerate(names):
            cells = "  ".join(
                f"{e.method} {e.coverage_pct[r_i]:.1f}{_flag(e.violation_mm, r_i)}/"
                + ("—" if e.heldout_coverage_pct is None
                   else f"{e.heldout_coverage_pct[r_i]:.1f}{_flag(e.heldout_violation_mm, r_i)}")
                for e in entries)
            lines.append(f"    {n:16} {cells}")
        if flagged:
            lines.append("  ! the design breaks a constraint on that full recording (results.json: violation_mm, "
                         "heldout_violation_mm): its coverage is not an admissible design's")
        lines.append("")
    return "\n".join(lines)


def _violates(v) -> bool:
    return bool(v) and max(v) > 0.0


def _flag(v, i: int) -> str:
    """"!" when the design breaks a constraint on recording ``i`` (``v``: mm per recording)."""
    return "!" if v is not None and v[i] > 0.0 else ""
