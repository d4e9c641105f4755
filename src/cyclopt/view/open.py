"""Open a design for the view: read the design, the task and (optionally) the study's case.

:func:`open_session` is what ``cyclopt view`` calls. The task is ``--task TASK`` (a task-space
file), or the study's task (``--config STUDY.toml``, read by the study layer:
:func:`cyclopt.study.build.load_study_task`), or the default synthetic ESD task of the
``full`` preset. The case (``--case``: its name, e.g. ``"double curvature, 70 mm"``, or its
slug with the instrument, ``left-double-curvature-70-mm``; inferred from a design file the
run wrote, ``out/designs/<slug>-optimised.json``) gives the design space (the fields'
bounds), the objective's options and the optimiser's reduced problem exactly as the case
study builds them. Without a case the objective's options are the study defaults that
``cyclopt evaluate`` uses, so both give the same coverage for the same design and task.

Every failure here is one of the project's named errors (a bad design file, task, configuration
or case), raised before anything is served.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from ..bimanual.design import load_bimanual
from ..bimanual.sync import synchronise
from ..data.taskspace import TaskSpace, read_taskspace
from ..design import Design, DesignError
from ..problem import DesignProblem, DesignSpace
from ..study import build
from ..study.names import case_slug
from ..study.config import CaseConfig, ConfigError, InstrumentConfig, StudyConfig, load_config, load_preset
from ..workspace import TaskFrameError, check_task_frame
from .fields import Limits
from .live import HandModel
from .session import Source, ViewSession

__all__ = ["open_session", "find_case"]


def find_case(cfg: StudyConfig, case: str | None, design_path: Path | None,
              instrument: str | None) -> tuple[CaseConfig | None, str | None]:
    """``(case, instrument)`` named by ``case`` (a case name or an ``instrument-case`` slug), or by a design file
    named after a slug; ``(None, instrument)`` when neither names one. ConfigError for a name the study lacks."""
    slugs = {case_slug(i, c.name): (c, i) for i in cfg.instruments for c in cfg.cases}
    if case is not None:
        for c in cfg.cases:
            if case == c.name:
                return c, instrument
        if case in slugs:
            c, i = slugs[case]
            if instrument is not None and instrument != i:
                raise ConfigError(f"--case {case!r} is the {i} instrument's, but --instrument says {instrument!r}")
            return c, i
        raise ConfigError(f"--case {case!r}: the study has no such case; its cases are "
                          + ", ".join(repr(c.name) for c in cfg.cases) + " (or a slug: " + ", ".join(sorted(slugs)) + ")")
    if design_path is not None:
        stem = design_path.stem
        for slug in sorted(slugs, key=len, reverse=True):  # the longest slug that names the file
            if stem == slug or stem.startswith(slug + "-"):
                c, i = slugs[slug]
                if instrument is None or instrument == i:
                    return c, i
    return None, instrument


def _task(task_path: Path | None, cfg: StudyConfig, echo) -> tuple[TaskSpace, str]:
    if task_path is not None:
        try:
            ts = read_taskspace(task_path)
        except FileNotFoundError:
            raise TaskFrameError(f"{task_path}: no such task-space file") from None
        frame = str(ts.meta.get("frame", "S"))
        if frame.startswith("recording"):
            raise TaskFrameError(f"{task_path}: the task-space is in its recording's frame, not the scaffold frame S "
                                 f"({frame}); place it first: `cyclopt place {task_path} --out placed.npz`")
        return ts, str(task_path)
    if cfg.task.synthetic:
        echo(f"making the study's synthetic task ({cfg.task.source}, seed {cfg.task.seed}): "
             "the recording is written and ingested (about 20 s)")
    ts = build.load_study_task(cfg, cfg.task, echo=echo)
    return ts, f"{cfg.task.label} (the study's task)"


def open_session(design_path: Path | None, *, task_path: Path | None = None, config_path: Path | None = None,
                 case: str | None = None, instrument: str | None = None, out_dir: Path = Path("."),
                 echo: Callable[[str], Any] = lambda s: None) -> ViewSession:
    """The :class:`ViewSession` of a design on a task (see the module docstring).

    Raises
    ------
    DesignError, DataFormatError, ConfigError, TaskFrameError
        The design file, the task, the configuration or the case cannot be used (the message names it).
    """
    cfg = load_config(config_path) if config_path is not None else load_preset("full")
    if case is not None and config_path is None:
        raise ConfigError("--case names a case of a study: give its --config STUDY.toml too")
    the_case, instrument = find_case(cfg, case, design_path, instrument) if config_path is not None else (None, instrument)
    ts, task_label = _task(task_path, cfg, echo)
    bimanual = False
    if design_path is not None:
        bd = load_bimanual(design_path, hand=instrument or "left")
        bimanual = _has_hands(design_path)
        designs: dict[str, Design] = bd.designs()
        radii = (bd.overtube_radius, bd.instrument_radius)
    else:
        designs, radii = {}, (2e-3, 1.4e-3)
    hands = list(designs) or [instrument or ("left" if "left" in ts.tracks else ts.instruments[0])]
    for h in hands:
        if h not in ts.tracks:
            raise TaskFrameError(f"{task_label}: no track for instrument {h!r} (it has {sorted(ts.tracks)})"
                                 + ("; name it with --instrument" if not bimanual else ""))
    tracks = {h: ts[h] for h in hands}

    def icfg(h: str) -> InstrumentConfig:
        return cfg.instruments.get(h, InstrumentConfig()) if config_path is not None else InstrumentConfig()

    def standard(h: str) -> Design:
        if the_case is not None:
            fit = build.fit_standard_for(build.standard_fit_plan(cfg, icfg(h)), tracks[h], the_case.scaffold_radius_si,
                                         measure="area", curvature=the_case.curvature)
        else:
            radius = designs[h].scaffold.radius if designs else build.BASELINE_RADIUS
            fit = build.fit_standard_for(build.standard_fit_plan(cfg, icfg(h)), tracks[h], radius, measure="area")
        if fit.design is None:
            raise DesignError(f"no standard configuration of the fitted grid reaches {task_label} ({h})")
        return fit.design

    if not designs:
        echo("no design given: fitting the standard configuration to the task")
        designs = {h: standard(h) for h in hands}
    for h in hands:
        check_task_frame(tracks[h], designs[h], name=f"{task_label} ({h})")

    spaces = {h: (build.design_space(cfg, the_case) if the_case is not None else DesignSpace.for_design(designs[h]))
              for h in hands}
    options = {h: build.objective_options(cfg, icfg(h), measure="area", threads=1, position_weight=0.0) for h in hands}
    models = {h: HandModel(h, tracks[h], options[h], spaces[h]) for h in hands}
    limits = {h: Limits.from_space(spaces[h]) for h in hands}
    synced = synchronise(tracks) if len(hands) > 1 else tracks
    reduced: dict[str, TaskSpace] = {}

    def optimiser(h: str, design: Design):
        """``(problem, x0, cfg, label)``: the reduced problem as the case study builds it, the design as its start."""
        if h not in reduced:
            reduced[h] = build.reduce_for_optimisation(TaskSpace({h: tracks[h]}), cfg.task.max_samples)
        red = reduced[h]
        weights = build.reduced_weights(cfg, tracks[h], red, h)
        if the_case is not None:
            space = spaces[h]
            label = f"{h}/{the_case.name}"
            problem = build.build_problem(cfg, h, the_case, build.track_of(red, h), space=space, sample_weights=weights)
            x0 = build.vector_of(design, space)
            if x0 is None:
                raise ConfigError(f"the design on screen is not in the design space of {label} (its tool, tendon "
                                  f"count, feeding layout or tension limits differ from the case's): it cannot "
                                  f"start this case's optimiser")
        else:
            space = DesignSpace.for_design(design)
            label = f"{h}/{task_label}"
            opts = build.objective_options(cfg, icfg(h), measure="area", threads=1)
            problem = DesignProblem(space, build.track_of(red, h), opts, sample_weights=weights)
            x0 = space.from_design(design)
        return problem, x0, cfg, label

    notes = []
    if config_path is not None and the_case is None:
        notes.append("no case named (--case): the fields' bounds and the optimiser use a design space that holds "
                     "the design, with the study's options")
    source = Source(design_path=design_path, task_label=task_label,
                    case=None if the_case is None else f"{hands[0]}/{the_case.name}", config_path=config_path,
                    standard=standard, optimiser=optimiser, out_dir=out_dir, notes=notes)
    return ViewSession(models, designs, limits, synced, source, radii=radii, bimanual=bimanual)


def _has_hands(path: Path) -> bool:
    """Whether the design file is a bimanual one (``hands`` at the top; it parsed already)."""
    import json

    data = json.loads(path.read_text(encoding="utf-8"))
    return isinstance(data, dict) and "hands" in data
