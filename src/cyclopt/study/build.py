"""One way from a configuration to a design problem, a standard fit and an optimisation.

Every entry point (``cyclopt run``/``optimise``, ``cyclopt study``, the
benchmarks, ``evaluate``/``standard``/``workspace`` and the Python API) builds
its problems here, so a configuration means the same thing everywhere:

- :func:`load_recording`: a ``[task]`` or ``[[recordings]]`` table → a TaskSpace
  (synthetic recording, task-space file, or Motive + ATI recording ingested);
- :func:`design_space`, :func:`objective_options`, :func:`build_problem`:
  configuration + instrument + case + track → :class:`~cyclopt.problem.DesignProblem`
  (units converted and loads chosen once, here);
- :func:`fit_standard_for`: the standard configuration fitted with the study's settings;
- :func:`optimise`: the one optimiser call (the method named by the configuration,
  through :func:`cyclopt.optim.minimize`).

Examples
--------
>>> import numpy as np
>>> from cyclopt.study.config import load_preset
>>> cfg = load_preset("quick")
>>> space = design_space(cfg, cfg.cases[0])
>>> space.curvature, round(space.bowel_diameter, 3)
('single', 0.07)
>>> objective_options(cfg, cfg.instruments["right"]).coverage_load
'weight'
"""

from __future__ import annotations

import contextlib
import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, cast

import numpy as np

from .._provenance import __version__
from ..data import reduce_taskspace
from ..data.checks import check_taskspace
from ..data.jigsaws import read_jigsaws
from ..data.pipeline import IngestOptions, format_report, ingest, load_options
from ..data.reduce import ReductionError, representation
from ..data.synth import Preset, default_taskspace, esd_recording
from ..data.taskspace import TaskSpace, Track, read_taskspace
from ..design import Design
from ..optim import minimize
from ..problem import DesignProblem, DesignSpace, ObjectiveOptions
from ..reference import seed_reference
from ..statics import PointLoad
from ..workspace.coverage import TaskFrameError, check_task_frame, task_reach_problem
from ..workspace.grids import GridError
from ..workspace.placement import place_taskspace
from ..workspace.standard import fit_standard
from .bestknown import SYNTHETIC_ESD_GENERATION
from .config import CaseConfig, ConfigError, InstrumentConfig, RecordingConfig, StudyBase, WorkspaceConfig
from .names import case_label
from .robust import violation_mm

__all__ = [
    "load_recording",
    "regeneration",
    "SYNTH_PRESETS",
    "load_study_task",
    "check_study_task",
    "studied_config",
    "reduce_for_optimisation",
    "point_loads",
    "load_label",
    "objective_options",
    "design_space",
    "build_problem",
    "case_problems",
    "CaseProblems",
    "CaseProblemPlan",
    "case_problem_plan",
    "StandardFitPlan",
    "standard_fit_plan",
    "fit_standard_for",
    "AdmissibleStandard",
    "admissible_standard_for",
    "studied_area",
    "baseline_track",
    "build_baseline",
    "BaselineProblemPlan",
    "baseline_problem_plan",
    "sample_weights_for",
    "as_space_design",
    "vector_of",
    "rng_seed_for",
    "optimise",
    "STANDARD_TOOL_LENGTH",
]

#: A synthetic ``[task]`` source → the ``cyclopt synth`` preset that generates it.
SYNTH_PRESETS = {"synthetic-esd": "esd", "synthetic-esd-legacy": "esd-legacy", "synthetic-mockup": "mockup"}

#: m. The standard configuration's tool (seed §II-C).
STANDARD_TOOL_LENGTH = 0.10


# ------------------------------------------------------------------ task-space
def load_recording(rc: RecordingConfig, *, out_dir: Path | None = None,
                   echo: Callable[[str], Any] | None = None) -> TaskSpace:
    """The task-space a ``[task]`` / ``[[recordings]]`` table names.

    Parameters
    ----------
    rc : RecordingConfig
    out_dir : path, optional
        Where a synthetic recording's Motive and ATI files are written (kept as evidence).
    echo : callable, optional
        Progress lines.

    Returns
    -------
    TaskSpace
        With ``meta["provenance"]``: the source and the file names (or the seed).
    """
    echo = echo or (lambda s: None)
    if rc.source == "file":
        echo(f"task-space: {rc.path}")
        ts = read_taskspace(rc.path)
    elif rc.source == "recording":
        opts = load_options(rc.ingest_options) if rc.ingest_options else IngestOptions()
        echo(f"task-space: recording {rc.motive}" + (f" + {rc.ft}" if rc.ft else "") + " → ingest")
        base = Path(rc.ingest_options).parent if rc.ingest_options else None
        ts = ingest(rc.motive, rc.ft, opts, base_dir=base)
        echo(format_report(ts))
    elif rc.source == "jigsaws":
        echo(f"task-space: JIGSAWS kinematics {rc.path} (no loads recorded: zero loads)")
        kw: dict[str, Any] = {k: v for k, v in (("manipulators", rc.manipulators), ("axis_column", rc.axis_column),
                                ("subsample", rc.subsample)) if v is not None}
        ts = read_jigsaws(rc.path, **kw)
    else:
        preset = cast(Preset, SYNTH_PRESETS[rc.source])
        echo(f"task-space: synthetic {preset} recording (seed {rc.seed}) → Motive + ATI files → ingest")
        ts = default_taskspace(rc.seed, preset=preset, duration=rc.duration_s, out_dir=out_dir)
    if rc.place != "none":
        ts, report = place_taskspace(ts, each=rc.place == "each", coverage=False)
        echo(report.summary())
    files = [p for p in (rc.path, rc.motive, rc.ft) if p]
    prov = {"source": rc.source, "label": rc.label, "synthetic": rc.synthetic, "files": files}
    if rc.synthetic:
        prov["seed"] = rc.seed
    return TaskSpace(ts.tracks, dict(ts.meta, provenance=prov))


def regeneration(rc: RecordingConfig, kept: bool) -> dict[str, Any] | None:
    """What regenerates a synthetic recording (``rc`` a ``[task]`` table), for run.json and results.json:
    the generator, its generation, seed and duration, the cyclopt version, the command that writes the same
    files, and whether they were kept in ``out/recording/``. None for a recording read from files (the files are the user's)."""
    if not rc.synthetic:
        return None
    preset = SYNTH_PRESETS[rc.source]
    words = ["cyclopt", "synth", preset, "--seed", str(rc.seed)]
    if rc.duration_s is not None:
        words += ["--duration", repr(float(rc.duration_s))]
    return {"source": rc.source, "generator": f"{esd_recording.__module__}.{esd_recording.__qualname__}",
            "generation": SYNTHETIC_ESD_GENERATION if rc.source == "synthetic-esd" else None,
            "seed": rc.seed, "duration_s": rc.duration_s, "cyclopt_version": __version__, "kept": kept,
            "regenerate": " ".join(words + ["--out", "recording"])}


def _place_hint(rc: RecordingConfig) -> str:
    """The command (or configuration key) that puts ``rc``'s task into the scaffold frame."""
    if rc.source == "file" and rc.path:
        p = Path(rc.path)
        placed = p.with_name(p.stem + "-placed.npz")
        return (f"fix: `cyclopt place {p} --out {placed}` (add --each to place each instrument on its own), then "
                f"name {placed} as the path in the configuration; or set place = 'each' in its table")
    if rc.source == "recording":
        return ("fix: register the recording to the scaffold with `cyclopt ingest --motive ... --place` and name the "
                "task-space it writes (source = 'file'), or check the ingest options' registration")
    return "fix: set place = 'each' (or 'together') in the recording's table, as `cyclopt place` does"


def _source_of(rc: RecordingConfig) -> str:
    files = [p for p in (rc.path, rc.motive) if p]
    return files[0] if files else rc.label


def check_study_task(cfg: StudyBase, ts: TaskSpace, rc: RecordingConfig) -> list[str]:
    """Refuse, before any computation, a task-space that no scaffold of the study can hold.

    Checked (docs/configuration.md "What is refused at load"): at least one of the
    configuration's instruments has a track; each such track is a valid task-space
    (:func:`cyclopt.data.checks.check_taskspace`: samples, finite and plausible values,
    rotations); the task is not left in its recording's frame (``meta["frame"]``, a
    JIGSAWS file read without placement); positions in metres in S, not behind the scaffold,
    loads plausible (:func:`cyclopt.workspace.check_task_frame`); and each instrument's tip
    centroid within reach of the scaffold of at least one case
    (:func:`cyclopt.workspace.task_reach_problem`, the longest tool of ``[design]``).

    Parameters
    ----------
    cfg : StudyConfig or CohortStudyConfig
    ts : TaskSpace
        As :func:`load_recording` returns it (placed, if the table says so).
    rc : RecordingConfig
        Where it came from (named in the messages, with the command that fixes it).

    Returns
    -------
    list of str
        The configuration's instruments the task-space has, in the configuration's order.

    Raises
    ------
    ConfigError
        None of the configuration's instruments is in the task-space.
    TaskSpaceError
        An empty track or a bad value (names the file, instrument and sample).
    TaskFrameError
        A task no scaffold of the study can hold; the message ends with the fix.
    """
    src = _source_of(rc)
    present = [k for k in cfg.instruments if k in ts.tracks]
    if not present:
        raise ConfigError(f"{src}: the task-space has instruments {sorted(ts.tracks)}, none of the configuration's "
                          f"[instruments] ({', '.join(cfg.instruments)}); name the ones it holds")
    check_taskspace(ts, source=src, instruments=present)
    hint = _place_hint(rc)
    frame = str(ts.meta.get("frame", "S"))
    if frame.startswith("recording"):
        raise TaskFrameError(f"{src}: the task-space is in its recording's frame, not the scaffold frame S "
                             f"({frame}); {hint}")
    length, tool = cfg.design.scaffold_length_mm / 1000.0, cfg.design.tool_length_max_mm / 1000.0
    for inst in present:
        track = ts[inst]
        name = f"{src}, instrument {inst!r}"
        try:
            check_task_frame(track, name=name)
        except TaskFrameError as exc:
            fix = ("fix: convert the task-space to SI (metres, newtons), e.g. a CSV whose columns name their unit, "
                   "'x (mm)', read by `cyclopt ingest --from-csv`" if exc.kind == "units" else hint)
            raise TaskFrameError(f"{exc}; {fix}", exc.kind) from None
        problems = [task_reach_problem(track, radius=c.scaffold_radius_si, scaffold_length=length, tool_length=tool)
                    for c in cfg.cases]
        if all(problems):
            raise TaskFrameError(f"{name}: no scaffold of the study can hold this task: {problems[0]}"
                                 + (f" (and likewise in the other {len(problems) - 1} cases)" if len(problems) > 1
                                    else "") + f"; is it placed in the scaffold frame S? {hint}")
    return present


def load_study_task(cfg: StudyBase, rc: RecordingConfig, *, out_dir: Path | None = None,
                    echo: Callable[[str], Any] | None = None) -> TaskSpace:
    """:func:`load_recording`, then :func:`check_study_task`: the task-space of a study, refused before any
    computation if it cannot be used (the errors of both)."""
    ts = load_recording(rc, out_dir=out_dir, echo=echo)
    check_study_task(cfg, ts, rc)
    return ts


def studied_config(cfg, tasks: dict[str, TaskSpace], echo: Callable[[str], Any] | None = None):
    """``cfg`` with ``instruments`` cut to those every task-space of ``tasks`` (label → TaskSpace) has.

    A hand the recording does not hold (a one-instrument Motive take) is skipped with
    a printed note (``echo``): its cases are not run, and with one hand left there is
    no bimanual stage. With ``missing_instrument = "error"`` it is a :class:`ConfigError`
    instead, naming the recording. :func:`check_study_task` has refused a task holding none.
    """
    keep = {k: v for k, v in cfg.instruments.items() if all(k in ts.tracks for ts in tasks.values())}
    if len(keep) == len(cfg.instruments):
        return cfg
    missing = [k for k in cfg.instruments if k not in keep]
    lacking = [label for label, ts in tasks.items() if any(k not in ts.tracks for k in missing)]
    if not keep or cfg.missing_instrument == "error":
        raise ConfigError(f"{', '.join(lacking)}: no track for instrument {', '.join(map(repr, missing))} of "
                          f"[instruments]" + (" (missing_instrument = 'error')" if keep else "")
                          + "; name only the instruments the recordings hold, or set missing_instrument = 'skip'")
    if echo is not None:
        echo(f"note: {', '.join(lacking)} has no track for {', '.join(missing)}: "
             f"{'its' if len(missing) == 1 else 'their'} cases are skipped; the study runs {', '.join(keep)} only "
             "(missing_instrument = 'skip')")
    return cfg.model_copy(update={"instruments": keep})


def reduce_for_optimisation(ts: TaskSpace, max_samples: int, key: str = "task.max_samples") -> TaskSpace:
    """Reduce with pose-space voxels, coarsening the voxel until every track fits ``max_samples``.

    When the coarsest voxel still keeps more (the extremes and the 1 % highest loads are always
    kept: about 180 samples of the default task), the extremes and then the highest-load samples
    are kept up to ``max_samples``: it is honoured. Below the extremes alone (at most 18 per
    instrument), ``ConfigError`` names ``key`` and the minimum (before issue 26 it was silently raised).
    """
    voxel = last = 0.002
    for _ in range(30):
        red = reduce_taskspace(ts, voxel=voxel, angle_bin=math.radians(10.0) * voxel / 0.002)
        if all(len(t) <= max_samples for t in red.tracks.values()):
            return red
        last, voxel = voxel, voxel * 1.25
    voxel = last  # the coarsest voxel tried
    try:
        return reduce_taskspace(ts, voxel=voxel, angle_bin=math.radians(10.0) * voxel / 0.002, max_keep=max_samples)
    except ReductionError as exc:
        raise ConfigError(f"{key} = {max_samples}: below what the reduction can keep ({exc}); "
                          f"set {key} to at least {exc.minimum}") from None


def reduced_weights(cfg, full: Track, reduced: TaskSpace, instrument: str) -> np.ndarray | None:
    """The weights the reduced problem of ``cfg`` (a StudyConfig) counts its samples with, as ``[task] reduced_weights`` says:
    None (each kept sample counts 1) or :func:`representation_weights`."""
    return sample_weights_for(cfg.task.reduced_weights, full, reduced, instrument)


def sample_weights_for(mode: str, full: Track, reduced: TaskSpace, instrument: str) -> np.ndarray | None:
    """:func:`reduced_weights` by its ``[task] reduced_weights`` value (``"none"`` or ``"representation"``)."""
    return representation_weights(full, reduced, instrument) if mode == "representation" else None


def representation_weights(full: Track, reduced: TaskSpace, instrument: str) -> np.ndarray:
    """``(K,)`` int: how many samples of ``full`` each of ``reduced[instrument]``'s samples stands for
    (:func:`cyclopt.data.reduce.representation` at the reduction's own voxel and angle bin); they sum
    to ``len(full)``, so the objective's weighted coverage estimates the full task's."""
    how = reduced.meta.get("reduction", {})
    _, w = representation(full, track_of(reduced, instrument), voxel=float(how.get("voxel_m", 0.002)),
                          angle_bin=float(how.get("angle_bin_rad", math.radians(10.0))))
    return w


def track_of(ts: TaskSpace, instrument: str, source: str = "task-space") -> Track:
    """``ts[instrument]``, or a ConfigError naming the instruments the task-space has."""
    if instrument not in ts.tracks:
        raise ConfigError(f"{source}: no track for instrument {instrument!r} (it has {sorted(ts.tracks)}); "
                          "name only the instruments the recording holds in [instruments]")
    return ts[instrument]


# ------------------------------------------------------------------- problem
def point_loads(icfg: InstrumentConfig) -> tuple[PointLoad, ...]:
    """The loads on the tool's axis that always act (the knife's weight), SI."""
    if icfg.weight_N <= 0:
        return ()
    return (PointLoad(force=(0.0, 0.0, -icfg.weight_N), at=icfg.weight_at_mm / 1000.0),)


def load_label(icfg: InstrumentConfig) -> str:
    parts = ["measured tip loads" if icfg.loads == "measured" else "no tip load"]
    if icfg.weight_N > 0:
        parts.append(f"{icfg.weight_N:g} N weight on the overtube at {icfg.weight_at_mm:g} mm")
    return " + ".join(parts)


def objective_options(cfg: StudyBase, icfg: InstrumentConfig, *, measure: str = "area", threads: int | None = 1,
                      position_weight: float | None = None):
    """The :class:`~cyclopt.problem.ObjectiveOptions` of a study's instrument (SI)."""
    ws = cfg.workspace
    return ObjectiveOptions(
        coverage_load="measured" if icfg.loads == "measured" else ("weight" if icfg.weight_N > 0 else "zero"),
        weights=point_loads(icfg),
        workspace_load="weight" if icfg.weight_N > 0 else "zero",
        measure=measure,
        grid_step=ws.step_mm / 1000.0,
        dexterous_yaw=math.radians(ws.yaw_deg),
        dexterous_pitch=math.radians(ws.pitch_deg),
        orientation_step=math.radians(ws.orientation_step_deg),
        position_weight=ws.position_weight if position_weight is None else position_weight,
        # A tool origin outside the scaffold makes that sample uncovered, for the
        # standard and the optimised design alike, instead of disqualifying the design.
        origin="coverage",
        method="numba",
        threads=threads,
    )


def design_space(cfg: StudyBase, case: CaseConfig | None = None, *, curvature: str | None = None,
                 bowel_diameter: float | None = None, **extra):
    """The :class:`~cyclopt.problem.DesignSpace` of a case (or of ``curvature`` and ``bowel_diameter``, m)."""
    if case is not None:
        curvature = case.curvature if curvature is None else curvature
        bowel_diameter = case.bowel_diameter_mm / 1000.0 if bowel_diameter is None else bowel_diameter
    if curvature is None or bowel_diameter is None:
        raise ValueError("design_space: give a case, or both curvature and bowel_diameter")
    d = cfg.design
    return DesignSpace(**{
        "n_tendons": d.n_tendons,
        "curvature": curvature,
        "bowel_diameter": bowel_diameter,
        "scaffold_length": d.scaffold_length_mm / 1000.0,
        "tool_length": (d.tool_length_min_mm / 1000.0, d.tool_length_max_mm / 1000.0),
        "tension": (cfg.tension_min_N, cfg.tension_max_N),
        "feed": d.feed,
        "attach": d.attach,
        **extra,
    })


def build_problem(cfg: StudyBase, instrument: str, case: CaseConfig, track: Track, *, measure: str = "area",
                  position_weight: float | None = None, space=None, sample_weights=None):
    """The design problem of ``instrument`` in ``case`` over ``track``: the one place a study builds it.

    Parameters
    ----------
    cfg : StudyConfig or CohortStudyConfig
    instrument : str
        A key of ``cfg.instruments``.
    case : CaseConfig
    track : Track
        The task samples (positions (n, 3) m, rotations (n, 3, 3), loads N, N·m).
    measure : {"area", "volume"}
    position_weight : float, optional
        Override of ``cfg.workspace.position_weight`` (0: the pure dexterous measure used for scoring).
    space : DesignSpace, optional
        Default :func:`design_space` of the case.
    sample_weights : (n,) int, optional
        Full-task samples each sample of ``track`` stands for (:func:`representation_weights`).
    """
    if instrument not in cfg.instruments:
        raise ConfigError(f"instrument {instrument!r} is not in the configuration's [instruments]")
    options = objective_options(cfg, cfg.instruments[instrument], measure=measure, position_weight=position_weight)
    return DesignProblem(space if space is not None else design_space(cfg, case), track, options,
                         sample_weights=sample_weights)


def case_report_problem(cfg: StudyBase, track: Track, *, instrument: str | None = None, case: str | None = None,
                        measure: str = "area"):
    """The problem a study's report measures a design of ``instrument`` in ``case`` on: the study's
    options over the whole ``track`` (no position weighting), as ``case_problems``' ``full``.

    ``instrument`` and ``case`` (a ``[[cases]] name``) may be left out when the study has one.
    Returns ``(problem, instrument, CaseConfig)``; ``ConfigError`` naming the choices otherwise.
    """
    if instrument is None:
        if len(cfg.instruments) != 1:
            raise ConfigError(f"the study has instruments {sorted(cfg.instruments)}: say which with --instrument")
        instrument = next(iter(cfg.instruments))
    if instrument not in cfg.instruments:
        raise ConfigError(f"instrument {instrument!r} is not in the study's [instruments] ({sorted(cfg.instruments)})")
    names = [c.name for c in cfg.cases]
    if case is None:
        if len(names) != 1:
            raise ConfigError(f"the study has cases {names}: say which with --case")
        case = names[0]
    if case not in names:
        raise ConfigError(f"case {case!r} is not in the study's [[cases]] ({names})")
    ccfg = cfg.cases[names.index(case)]
    return build_problem(cfg, instrument, ccfg, track, measure=measure, position_weight=0.0), instrument, ccfg


def studied_workspace(design: Design, track: Track, measure: str = "area", *, weights: tuple[PointLoad, ...] = (),
                      workspace=None) -> float:
    """The dexterous cross-section area (m², ``measure="area"``) or volume (m³, ``"volume"``) of
    ``design`` as the studies measure it.

    The objective's grid: the disc of the scaffold's radius (the bowel, as in every case), in
    the plane x = the task's centroid for the area; the orientation set of ``workspace`` (a
    :class:`~cyclopt.study.config.WorkspaceConfig`, default :mod:`cyclopt.defaults`: ±5° in 5°
    steps, 2 mm grid) about the task's mean orientation, ``weights`` acting: the ``area_cm2``
    of results.json, and what ``cyclopt evaluate`` gives. The verbs ``standard`` and
    ``workspace --task`` print it next to their own measures.
    """
    ws = workspace or WorkspaceConfig()
    options = ObjectiveOptions(
        weights=tuple(weights), workspace_load="weight" if weights else "zero", measure=measure,
        grid_step=ws.step_mm / 1000.0, dexterous_yaw=math.radians(ws.yaw_deg),
        dexterous_pitch=math.radians(ws.pitch_deg), orientation_step=math.radians(ws.orientation_step_deg),
        position_weight=0.0, origin="coverage")
    space = DesignSpace.for_design(design, bowel_diameter=2.0 * design.scaffold.radius)
    return float(DesignProblem(space, track, options).workspace(design, measure)[0])


def studied_area(design: Design, track: Track, *, weights: tuple[PointLoad, ...] = (), workspace=None) -> float:
    """:func:`studied_workspace`'s area, m²."""
    return studied_workspace(design, track, "area", weights=weights, workspace=workspace)


@dataclass(frozen=True)
class StandardFitPlan:
    """What a study fits the standard configuration with, for one instrument (SI; :func:`standard_fit_plan`).

    Attributes
    ----------
    l_att, l_entry : tuple of float
        The grid, m (``[standard] l_att_mm``, ``l_entry_mm``).
    t_min, t_max : float
        Tension limits, N.
    weights : tuple of PointLoad
        The loads on the tool's axis that always act (:func:`point_loads`).
    loads : {"measured", "zero"}
        The tip loads counted for coverage.
    dexterous_range, orientation_step : float
        rad (``[workspace] yaw_deg``, ``orientation_step_deg``).
    workspace_step : float
        m (``[workspace] step_mm``).
    scaffold_length, tool_length : float
        m (``[design] scaffold_length_mm``; the standard's tool, seed §II-C).
    """

    l_att: tuple[float, ...]
    l_entry: tuple[float, ...]
    t_min: float
    t_max: float
    weights: tuple[PointLoad, ...]
    loads: str
    dexterous_range: float
    orientation_step: float
    workspace_step: float
    scaffold_length: float
    tool_length: float = STANDARD_TOOL_LENGTH


def standard_fit_plan(cfg: StudyBase, icfg: InstrumentConfig, *,
                      tool_length: float = STANDARD_TOOL_LENGTH) -> StandardFitPlan:
    """The :class:`StandardFitPlan` of ``cfg`` (a study configuration) for an instrument's loads ``icfg``."""
    ws = cfg.workspace
    return StandardFitPlan(
        l_att=tuple(v / 1000.0 for v in cfg.standard.l_att_mm), l_entry=tuple(v / 1000.0 for v in cfg.standard.l_entry_mm),
        t_min=cfg.tension_min_N, t_max=cfg.tension_max_N, weights=point_loads(icfg), loads=icfg.loads,
        dexterous_range=math.radians(ws.yaw_deg), orientation_step=math.radians(ws.orientation_step_deg),
        workspace_step=ws.step_mm / 1000.0, scaffold_length=cfg.design.scaffold_length_mm / 1000.0,
        tool_length=tool_length)


def fit_standard_for(plan: StandardFitPlan, track: Track, radius: float, *, measure: str,
                     curvature: str | None = None, admissible=None):
    """The standard configuration fitted to ``track`` in a scaffold of ``radius`` (m) as ``plan`` says
    (:func:`standard_fit_plan`: the study's grid, tensions and workspace settings).

    ``admissible``: :func:`cyclopt.workspace.standard.fit_standard`'s filter (the fit restricted
    to designs it passes).
    ``curvature`` (a case's ``straight``/``single``/``double``): the seed's §IV-C standard for
    curved tools, the bend set from the task's mean orientation; None: the straight tool."""
    p = plan
    return fit_standard(
        track, scaffold_radius=radius, scaffold_length=p.scaffold_length, tool_length=p.tool_length,
        t_min=p.t_min, t_max=p.t_max, l_att=list(p.l_att), l_entry=list(p.l_entry),
        weights=list(p.weights) or None, loads=p.loads, dexterous_range=p.dexterous_range,
        orientation_step=p.orientation_step, workspace_step=p.workspace_step, measure=measure,
        curvature=curvature, admissible=admissible,
    )


@dataclass(frozen=True)
class AdmissibleStandard:
    """The standard a study uses: the seed-style fit, or the fit among admissible designs when the
    seed-style one breaks a constraint on the full task (issue 28 item 3).

    Attributes
    ----------
    fit : StandardFit
        The seed-style fit (every grid point counts).
    violation_mm : dict
        ``{constraint: mm}`` that ``fit`` breaks on the full task (empty: admissible).
    admissible : StandardFit or None
        The fit restricted to the grid's admissible designs, when ``fit`` breaks one; None when
        ``fit`` is admissible or the grid has no admissible design (``reason`` says why).
    reason : str
    """

    fit: Any
    violation_mm: dict[str, float]
    admissible: Any = None
    reason: str = ""

    @property
    def used(self):
        """The standard the study starts from and must beat: the admissible fit where there is one."""
        return self.admissible if self.admissible is not None else self.fit

    @property
    def replaced(self) -> bool:
        """Whether the seed-style fit broke a constraint and an admissible standard stands in for it."""
        return self.admissible is not None


def admissible_standard_for(plan: StandardFitPlan, track: Track, radius: float, checker, *,
                            measure: str = "area", curvature: str | None = None, fit=None,
                            echo: Callable[[str], Any] | None = None, label: str = "standard") -> AdmissibleStandard:
    """:func:`fit_standard_for` of ``plan`` on ``track``, checked against the constraints of ``checker`` (a
    :class:`~cyclopt.problem.DesignProblem` on the full task, whose space the designs are put in);
    when the fit breaks one, the standard is fitted again among the grid's admissible designs.

    The one helper of the case study (:func:`case_problems`) and the cohort study. ``fit``: the
    seed-style fit when the caller has it already. Amounts in mm (``bounds`` mixes mm and mrad).
    """
    echo = echo or (lambda s: None)
    space = checker.space
    if fit is None:
        fit = fit_standard_for(plan, track, radius, measure=measure, curvature=curvature)
    v = violation_mm(checker, vector_of(fit.design, space))
    if not v:
        return AdmissibleStandard(fit, {})
    what = ", ".join(f"{k} by {a:.2f} mm" for k, a in v.items())
    echo(f"{label}: the fitted standard breaks {what} on the full task; fitting the standard among "
         "admissible designs")

    def admissible(design) -> str:
        w = violation_mm(checker, vector_of(design, space))
        return "" if not w else "breaks " + ", ".join(f"{k} by {a:.2f} mm" for k, a in w.items()) + " on the task"

    try:
        adm = fit_standard_for(plan, track, radius, measure=measure, curvature=curvature, admissible=admissible)
    except GridError as exc:
        echo(f"{label}: no admissible standard on the grid ({exc})")
        return AdmissibleStandard(fit, v, None, str(exc))
    echo(f"{label}: admissible standard L_att {1000 * adm.l_att:.0f} mm, L_entry {1000 * adm.l_entry:.0f} mm, "
         f"{adm.coverage.percent:.1f} % of the task (the fitted one: {fit.coverage.percent:.1f} %)")
    return AdmissibleStandard(fit, v, adm)


#: m. The baseline comparison's scaffold radius and tool (seed §II-C: the standard's size limits).
BASELINE_RADIUS = 0.035
BASELINE_TOOL_LENGTH = STANDARD_TOOL_LENGTH


def baseline_track(recording_seed: int, duration_s: float | None = None) -> Track:
    """The seed's §II-C mock-up simple task, "placed conveniently for the standard configuration":
    the synthetic mock-up recording of ``recording_seed`` (a study's ``[task] seed``) with its centroid
    moved onto the scaffold axis (its x and orientations kept). ``meta`` is not kept; ``track.positions`` (n, 3) m."""
    raw = default_taskspace(recording_seed, preset="mockup", duration=duration_s)["left"]
    shift = np.array([0.0, -raw.positions[:, 1].mean(), -raw.positions[:, 2].mean()])
    return Track(raw.times, raw.positions + shift, raw.rotations, raw.forces, raw.torques)


def baseline_differences(cfg: StudyBase) -> list[str]:
    """What ``cfg`` changes of the seed's §II-C baseline set-up (six tendons in the standard's
    layout, the seed's tension limits), one phrase each; empty when the baseline is the seed's.

    A baseline with any of them is the study's own: its numbers are not the seed's to compare with.

    Examples
    --------
    >>> from cyclopt.study.config import load_preset
    >>> cfg = load_preset("quick")
    >>> baseline_differences(cfg)
    []
    >>> baseline_differences(cfg.model_copy(update={"design": cfg.design.model_copy(update={"n_tendons": 7})}))
    ['7 tendons (the seed: 6)']
    """
    paper_t = seed_reference()["tension_N"]
    out = []
    if cfg.design.n_tendons != 6:
        out.append(f"{cfg.design.n_tendons} tendons (the seed: 6)")
    if (cfg.tension_min_N, cfg.tension_max_N) != (paper_t["min"], paper_t["max"]):
        out.append(f"tensions {cfg.tension_min_N:g}-{cfg.tension_max_N:g} N (the seed: {paper_t['min']:g}-{paper_t['max']:g} N)")
    if cfg.design.feed != "shared":
        out.append("feeding x per tendon (the seed: one per triad)")
    if cfg.design.attach != "per_tendon":
        out.append("attachment points per triad (the seed: one per tendon)")
    return out


@dataclass(frozen=True)
class BaselineProblemPlan:
    """What the baseline comparison builds its problems from (:func:`baseline_problem_plan`, :func:`build_baseline`).

    ``recording_seed``, ``duration_s``: the mock-up recording (the study's ``[task] seed`` and
    ``duration_s``); ``max_samples``, ``reduced_weights``: its reduction (``[task]``); ``standard``: the
    standard's fit (no tip load); ``space``, ``options``: the straight tool of the standard's length in the
    standard's scaffold, the seed's measure (dexterous volume, no position weighting).
    """

    recording_seed: int
    duration_s: float | None
    max_samples: int
    reduced_weights: str
    standard: StandardFitPlan
    space: Any
    options: Any


def baseline_problem_plan(cfg) -> BaselineProblemPlan:
    """The :class:`BaselineProblemPlan` of ``cfg`` (a StudyConfig)."""
    icfg = InstrumentConfig(loads="zero")
    return BaselineProblemPlan(
        recording_seed=cfg.task.seed, duration_s=cfg.task.duration_s, max_samples=cfg.task.max_samples,
        reduced_weights=cfg.task.reduced_weights,
        standard=standard_fit_plan(cfg, icfg, tool_length=BASELINE_TOOL_LENGTH),
        space=design_space(cfg, curvature="straight", bowel_diameter=2 * BASELINE_RADIUS,
                           fixed={"L_tool": BASELINE_TOOL_LENGTH}),
        options=objective_options(cfg, icfg, measure="volume", position_weight=0.0))


def build_baseline(plan: BaselineProblemPlan, track: Track | None = None):
    """The baseline comparison's problems, as the case study builds them: ``(problem, full, fit, track)``.

    ``plan``: :func:`baseline_problem_plan`. ``problem`` over the reduced mock-up task, ``full`` over all of
    it (both the seed's measure: dexterous volume, no position weighting; straight tool of the standard's
    length in the standard's scaffold), ``fit`` the standard configuration's grid search (volume measure).
    """
    track = baseline_track(plan.recording_seed, plan.duration_s) if track is None else track
    red_ts = reduce_for_optimisation(TaskSpace({"left": track}), plan.max_samples)
    fit = fit_standard_for(plan.standard, track, BASELINE_RADIUS, measure="volume")
    reduced = DesignProblem(plan.space, red_ts["left"], plan.options,
                            sample_weights=sample_weights_for(plan.reduced_weights, track, red_ts, "left"))
    return reduced, DesignProblem(plan.space, track, plan.options), fit, track


def as_space_design(design: Design, space) -> Design:
    """The standard design in the space's tool model (a straight tool is a curved
    one with zero bend placed just past the last attachment)."""
    if space.curvature == "straight" or design.tool.curved:
        return design
    bend_at = min(float(design.attach.max()) + 1e-3, design.tool.length - max(space.min_distal_length, 1e-3))
    return design.replace(tool={"length": design.tool.length, "bend_at": bend_at, "bend_y": 0.0, "bend_z": 0.0})


def vector_of(design: Design, space) -> np.ndarray | None:
    """``design`` as a vector of ``space`` (clipped to its bounds), or None if it has no such form."""
    try:
        x = np.asarray(space.from_design(as_space_design(design, space)), dtype=float)
    except (ValueError, KeyError):
        return None
    return np.clip(x, space.lower, space.upper)


@dataclass(frozen=True)
class CaseProblems:
    """One instrument × case as the case study builds it (:func:`case_problems`).

    Attributes
    ----------
    reduced : DesignProblem
        On the reduced task-space: what the optimiser runs on.
    full_obj : DesignProblem
        The run's objective on the full task-space (start selection, verification).
    full : DesignProblem
        The same with position weight 0: the pure dexterous measure the results report.
    fit : StandardFit
        The standard configuration with the case's curvature (seed §IV-C), fitted among admissible
        designs when the seed-style fit breaks a constraint on the full task (``standard``): the
        first swarm's start and the candidate the optimised design must beat.
    straight : StandardFit or None
        The straight-tool standard (curved cases only): the first swarm's second start.
    x_std, x_straight : (D,) or None
        Their vectors in the case's space (None when not representable).
    standard : AdmissibleStandard or None
        The seed-style fit, what it breaks on the full task, and the admissible one.
    """

    reduced: Any
    full_obj: Any
    full: Any
    fit: Any
    straight: Any
    x_std: np.ndarray | None
    x_straight: np.ndarray | None
    standard: AdmissibleStandard | None = None


@dataclass(frozen=True)
class CaseProblemPlan:
    """What one instrument × case builds its problems from (:func:`case_problem_plan`, :func:`case_problems`).

    Attributes
    ----------
    instrument : str
        The track it runs on.
    label : str
        ``instrument/case``, in the lines a refitted standard prints.
    curvature : {"straight", "single", "double"}
        The case's tool (the standard's too, seed §IV-C).
    radius : float
        The scaffold's radius, m.
    space : DesignSpace
        The case's design space.
    options, full_options : ObjectiveOptions
        The study's objective (the optimiser's), and the same with position weight 0 (the pure
        dexterous measure the results report).
    reduced_weights : {"none", "representation"}
        ``[task] reduced_weights``: how the reduced problem counts its samples.
    standard : StandardFitPlan
        The standard's fit.
    """

    instrument: str
    label: str
    curvature: str
    radius: float
    space: Any
    options: Any
    full_options: Any
    reduced_weights: str
    standard: StandardFitPlan


def case_problem_plan(cfg, instrument: str, case: CaseConfig) -> CaseProblemPlan:
    """The :class:`CaseProblemPlan` of ``instrument`` in ``case`` of ``cfg`` (a StudyConfig)."""
    if instrument not in cfg.instruments:
        raise ConfigError(f"instrument {instrument!r} is not in the configuration's [instruments]")
    icfg = cfg.instruments[instrument]
    return CaseProblemPlan(
        instrument=instrument, label=case_label(instrument, case.name), curvature=case.curvature,
        radius=case.scaffold_radius_si, space=design_space(cfg, case), options=objective_options(cfg, icfg),
        full_options=objective_options(cfg, icfg, position_weight=0.0), reduced_weights=cfg.task.reduced_weights,
        standard=standard_fit_plan(cfg, icfg))


def case_problems(plan: CaseProblemPlan, ts_full: TaskSpace, ts_red: TaskSpace, *,
                  fit_stage: Callable[[], Any] | None = None,
                  echo: Callable[[str], Any] | None = None) -> CaseProblems:
    """The problems and standards of one instrument × case (``plan``: :func:`case_problem_plan`), built as
    every study and bench builds them.

    ``fit_stage`` (e.g. ``lambda: timer.stage("…/standard fit")``) gives a context manager the
    standard fits run in, to time them; ``echo`` gets the lines saying a fitted standard broke a
    constraint and was fitted again among admissible designs."""
    stage = fit_stage or contextlib.nullcontext
    instrument, radius, space = plan.instrument, plan.radius, plan.space
    track = track_of(ts_full, instrument)
    reduced = DesignProblem(space, track_of(ts_red, instrument), plan.options,
                            sample_weights=sample_weights_for(plan.reduced_weights, track, ts_red, instrument))
    full_obj = DesignProblem(space, track, plan.options)
    full = DesignProblem(space, track, plan.full_options)
    with stage():
        # The seed's standard, or the one fitted among admissible designs when it breaks a constraint
        # on the full task (issue 28 item 3): a start that is itself inadmissible keeps the swarm there.
        standard = admissible_standard_for(plan.standard, track, radius, full, measure="area",
                                           curvature=plan.curvature, echo=echo, label=plan.label)
    fit = standard.used
    straight = None
    if plan.curvature != "straight":
        with stage():
            straight = fit_standard_for(plan.standard, track, radius, measure="area")

    def vec(f):
        return vector_of(f.design, space) if f is not None and f.design is not None else None

    return CaseProblems(reduced, full_obj, full, fit, straight, vec(fit), vec(straight), standard)


def rng_seed_for(base: int, label: str) -> int:
    """A stable per-task random seed (a job's ``rng_seed``) from the study's ``[optimiser] seed`` and a label
    (independent of order). Named ``seed_for`` before issue 26: "seed" alone also means the seed paper."""
    digest = hashlib.sha256(f"{base}/{label}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


# -------------------------------------------------------------- optimisation
def optimiser_options(cfg: StudyBase, method: str | None = None) -> dict[str, Any]:
    """The optimiser keywords a configuration sets (the method and its own options), for
    :func:`cyclopt.optim.minimize` (and :func:`cyclopt.parallel.run_matrix` jobs); ``method``
    (a start's, :func:`cyclopt.study.config.start_methods`) replaces ``optimiser.method``."""
    o = cfg.optimiser
    method = method or o.method
    opts: dict[str, Any] = {"method": method, "checkpoint_every": o.checkpoint_every,
                            "checkpoint_interval": o.checkpoint_interval_s}
    opts.update(o.method_options(method))  # its own table, validated by its option model
    return opts


def optimise(problem, initial, *, cfg: StudyBase, max_evals: int, rng_seed: int, checkpoint: Path | None,
             resume: bool, executor, label: str, echo, callback=None, method: str | None = None):
    """Run the configuration's optimiser (or ``method``) on ``problem``: :func:`run_optimiser` with the
    keywords the configuration sets (:func:`optimiser_options`)."""
    return run_optimiser(problem, initial, optimiser_options(cfg, method), study=cfg.name, max_evals=max_evals,
                         rng_seed=rng_seed, checkpoint=checkpoint, resume=resume, executor=executor, label=label,
                         echo=echo, callback=callback)


def run_optimiser(problem, initial, options: Mapping[str, Any], *, study: str, max_evals: int, rng_seed: int,
                  checkpoint: Path | None, resume: bool, executor, label: str, echo, callback=None):
    """The one optimiser call of every study: :func:`cyclopt.optim.minimize` on ``problem`` with
    ``options`` (its keywords, ``method`` among them; a plan's, :mod:`cyclopt.study.plan`).

    ``initial`` (k, D) joins the first batch; the checkpoint's problem id is ``study/label/method``.
    A run whose evaluations mostly failed is not a success (``res.success`` False); it is
    reported here, and the caller keeps the standard configuration if nothing better was found.
    The result carries ``res.method``.
    """
    opts = dict(options)
    method = opts["method"]
    echo(f"  optimising {label} ({method}): {problem.dim} parameters, {len(problem.track)} task "
         f"samples, {max_evals} evaluations, seed {rng_seed}")
    res = minimize(
        problem, problem.bounds, rng=rng_seed, max_evals=max_evals, periodic=problem.periodic,
        executor=executor, checkpoint=checkpoint, resume=resume,
        problem_id=f"{study}/{label}/{method}", progress=None, progress_desc=label,
        initial=initial, callback=callback, **opts,
    )
    res["method"] = method
    if not res.success:
        echo(f"  warning: {label}: the optimiser did not succeed: {res.message}")
    return res
