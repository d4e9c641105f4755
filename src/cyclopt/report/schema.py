"""The results schema: what ``cyclopt run`` writes to ``results.json``.

``results.json`` is a file boundary, so every quantity carries its unit in
its field name (``_m`` metres, ``_n`` newtons, ``_s`` seconds, ``_pct`` per
cent of task samples, ``_cm2`` / ``_cm3`` the seed's area and volume units,
``_deg`` degrees) and the top-level ``units`` dict states the convention; a
file that declares other units is rejected. Designs are MODEL.md design JSON
dicts (SI: m, rad, N). Arrays are nested lists; a value that is NaN or ±inf
inside the code (the tensions of an infeasible pose, the margin of a singular
one) is ``null`` in the file.

All models are frozen pydantic models with ``extra="forbid"``: an unknown key
is an error naming the key and where it is, e.g.
``cases[2].optimised.tension_n: unknown key``.

Examples
--------
>>> from cyclopt.report.example import example_results
>>> res = example_results(0, cases=1)
>>> Results.model_validate_json(res.to_json()) == res
True
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .._atomic import atomic_write_text
from ..design import Design, DesignError
from ..reference import seed_baseline

__all__ = [
    "SCHEMA_VERSION",
    "UNITS",
    "CASE_NAMES",
    "SEED_BASELINE_STANDARD_CM3",
    "SEED_BASELINE_OPTIMISED_CM3",
    "ResultsError",
    "Meta",
    "PaperClaim",
    "History",
    "CrossSection",
    "StandardGrid",
    "TaskData",
    "DesignResult",
    "ReducedCheck",
    "ViolatingStandard",
    "CaseResult",
    "BaselineDesign",
    "Baseline",
    "Recording",
    "StudyEntry",
    "Study",
    "Results",
    "array_to_list",
    "collect_meta",
    "validate_results",
    "load_results",
    "read_results_json",
    "save_results",
    "npz_path",
    "pretty_path",
]

SCHEMA_VERSION: Final = 1

#: The unit convention of results.json (the value of its ``units`` key).
UNITS: dict[str, str] = {
    "frame": "scaffold frame S of MODEL.md (x along the scaffold axis, distal; z up in the ESD case study)",
    "*_m": "m",
    "*_n": "N",
    "*_s": "s",
    "*_deg": "degree",
    "*_pct": "per cent of task samples",
    "*_cm2": "cm^2",
    "*_cm3": "cm^3",
    "design": "MODEL.md design JSON, SI (m, rad, N)",
    "quaternions_wxyz": "unit quaternion, scalar first (w, x, y, z)",
    "null": "NaN or infinity inside the code (e.g. tensions of an infeasible pose)",
}

#: The three ESD cases of the seed's Tables I and II, in their order.
CASE_NAMES = ("single curvature, 70 mm", "double curvature, 70 mm", "double curvature, 60 mm")
#: A case's name is free (``[[cases]] name``); the seed's three are :data:`CASE_NAMES`.
CaseName = Annotated[str, Field(min_length=1)]
Instrument = Literal["left", "right"]

#: The seed's §II-C baseline: dexterous workspace volumes, cm³.
SEED_BASELINE_STANDARD_CM3 = seed_baseline()["standard"]  # 34.23, cyclopt/reference/seed.json
SEED_BASELINE_OPTIMISED_CM3 = seed_baseline()["optimised"]  # 48.18

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Pct = Annotated[float, Field(ge=0.0, le=100.0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
Quat = tuple[Finite, Finite, Finite, Finite]
MaybeFloat = Finite | None


class ResultsError(ValueError):
    """results.json is invalid; the message names the file and the field."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _same_length(owner: str, **columns) -> int:
    lengths = {k: len(v) for k, v in columns.items() if v is not None}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"{owner}: columns must have the same length, got {lengths}")
    return next(iter(lengths.values()), 0)


# --------------------------------------------------------------------------- meta
class Meta(_Model):
    """Provenance: versions, date, seeds, timings and the resolved configuration."""

    schema_version: Literal[1] = SCHEMA_VERSION
    cyclopt_version: str
    python_version: str
    numpy_version: str
    git_commit: str | None = None
    date: str = Field(description="ISO 8601 date-time of the run, e.g. 2025-01-31T12:00:00+00:00")
    seeds: dict[str, int] = Field(default_factory=dict, description="name → integer seed, e.g. 'left/single curvature, 70 mm'")
    timings_s: dict[str, NonNeg] = Field(default_factory=dict, description="stage → wall time, s")
    config: dict[str, Any] = Field(default_factory=dict, description="the fully resolved configuration")
    synthetic: bool = Field(description="true when the task-space is synthetic (generated, not recorded)")
    command: str | None = Field(None, description="the command line that produced the results")
    title: str | None = Field(None, description="a title for the report")
    task_label: str | None = Field(None, description="what the task-space is: 'synthetic ESD recording (seed 0)', "
                                                     "a file name, ...")
    task_files: list[str] = Field(default_factory=list, description="the files the task-space was read from")
    task_summary: dict[str, Any] | None = Field(
        None, description="the full task-space: samples per instrument and its impossible poses (the recorded "
                          "instruments closer than their radii allow at a synchronised sample; "
                          "cyclopt.data.contact.ContactReport.to_dict)")
    breakdown: dict[str, Any] = Field(
        default_factory=dict, description="where the run's time went: per stage and case, s (cyclopt.problem.timing)")
    recording: dict[str, Any] | None = Field(
        None, description="what regenerates the synthetic recording (generator, generation, seed, duration_s, "
                          "cyclopt_version, the `cyclopt synth` command, kept: whether out/recording/ holds it; "
                          "cyclopt.study.build.regeneration); null for a recording read from files")
    notes: list[str] = Field(default_factory=list, description="free-text remarks shown in the report")

    @field_validator("date")
    @classmethod
    def _iso(cls, v):
        try:
            _dt.datetime.fromisoformat(v)
        except ValueError:
            raise ValueError(f"date = {v!r} is not an ISO 8601 date-time") from None
        return v


# ------------------------------------------------------------------- figures data
class History(_Model):
    """Optimiser convergence, one row per logged iteration (columns of equal length).

    ``best_f`` is the best objective value so far (lower is better), ``nfev``
    the cumulative number of objective evaluations, ``stage`` the optimiser
    stage that produced the row (e.g. "global", "local").
    """

    objective: str = Field("1 - coverage fraction", description="what f is (lower is better)")
    iteration: list[int]
    nfev: list[int]
    best_f: list[Finite]
    stage: list[str]

    @model_validator(mode="after")
    def _columns(self):
        _same_length("history", iteration=self.iteration, nfev=self.nfev, best_f=self.best_f, stage=self.stage)
        return self


class CrossSection(_Model):
    """Workspace cross-section in the plane x = ``x_m`` (perpendicular to the axis).

    ``mask[j][i]`` is true when the tip position ``(x_m, y_m[i], z_m[j])`` is in
    the workspace (rows are z, columns are y: an image with z up).
    """

    x_m: Finite
    y_m: list[Finite]
    z_m: list[Finite]
    mask: list[list[bool]]
    kind: str = Field("dexterous", description="which workspace: 'dexterous' or 'constant orientation'")

    @model_validator(mode="after")
    def _shape(self):
        if len(self.mask) != len(self.z_m) or any(len(r) != len(self.y_m) for r in self.mask):
            shape = (len(self.mask), sorted({len(r) for r in self.mask}))
            raise ValueError(f"mask must have shape (len(z_m), len(y_m)) = ({len(self.z_m)}, {len(self.y_m)}), got {shape}")
        return self


class StandardGrid(_Model):
    """The standard configuration's fit: task coverage on a grid of L_att × L_entry.

    ``coverage_pct[i][j]`` belongs to ``l_att_m[i]``, ``l_entry_m[j]``; null
    where that grid point is not a valid design. ``best`` is the chosen (i, j).
    """

    l_att_m: list[Finite]
    l_entry_m: list[Finite]
    coverage_pct: list[list[Pct | None]]
    best: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _shape(self):
        if len(self.coverage_pct) != len(self.l_att_m) or any(len(r) != len(self.l_entry_m) for r in self.coverage_pct):
            raise ValueError(
                f"coverage_pct must have shape (len(l_att_m), len(l_entry_m)) = ({len(self.l_att_m)}, {len(self.l_entry_m)})"
            )
        if self.best is not None and not (0 <= self.best[0] < len(self.l_att_m) and 0 <= self.best[1] < len(self.l_entry_m)):
            raise ValueError(f"best = {self.best} is outside the grid")
        return self


class TaskData(_Model):
    """The task samples of one instrument (possibly subsampled for size), in S.

    ``n_samples_total`` is the number of samples the coverage was computed on;
    the arrays may hold a subsample of them (the same rows for every array,
    here and in the per-design ``tensions_n`` / ``margin_n``).
    """

    positions_m: list[Vec3] = Field(description="(N, 3) tip positions, m")
    quaternions_wxyz: list[Quat] | None = Field(None, description="(N, 4) tip orientations, scalar first")
    forces_n: list[Vec3] | None = Field(None, description="(N, 3) measured tip force in S, N")
    times_s: list[Finite] | None = Field(None, description="(N,) sample times, s")
    n_samples_total: int | None = Field(None, ge=0)
    load: str | None = Field(None, description="the load model, e.g. 'measured tip loads' or '0.1 N weight on the overtube'")

    @model_validator(mode="after")
    def _columns(self):
        n = _same_length(
            "task", positions_m=self.positions_m, quaternions_wxyz=self.quaternions_wxyz,
            forces_n=self.forces_n, times_s=self.times_s,
        )
        if self.n_samples_total is not None and self.n_samples_total < n:
            raise ValueError(f"n_samples_total = {self.n_samples_total} is smaller than the {n} samples stored")
        return self

    @property
    def n(self) -> int:
        return len(self.positions_m)


# ----------------------------------------------------------------------- designs
class _HasDesign(_Model):
    design: dict[str, Any] = Field(description="MODEL.md design JSON (SI)")

    @field_validator("design")
    @classmethod
    def _valid_design(cls, v):
        try:
            Design.from_dict(v, source="design")
        except DesignError as exc:
            raise ValueError(str(exc).replace("\n", " ")) from None
        return v

    def to_design(self) -> Design:
        """The :class:`cyclopt.Design` this entry holds."""
        return Design.from_dict(self.design)


class PartExport(_Model):
    """The printable part of a design (``cyclopt export``): files relative to the results folder."""

    files: dict[str, str] = Field(description="kind (stl, 3mf, sheet_html, picture, ...) → path relative to out/")
    violations: list[str] = Field(default_factory=list, description="pre-export rules the part breaks (reported, not fatal)")
    written: bool = Field(True, description="whether the part's files were written: a part that breaks a rule is "
                                            "not, unless export_violations asks")
    volume_mm3: NonNeg | None = Field(None, description="the part's mesh volume, mm³")
    preview_vertices_m: list[Vec3] | None = Field(None, description="(V, 3) coarse mesh of the part in S, m, for the 3-D view")
    preview_faces: list[tuple[int, int, int]] | None = Field(None, description="(F, 3) triangles of the preview mesh")


class AreaCause(_Model):
    """The dexterous area with one modelling choice switched (cyclopt.study.seedcompare.area_causes)."""

    switch: str
    detail: str
    area_cm2: dict[str, NonNeg] = Field(description="± yaw/pitch range in degrees (as text) → cm²")


class DesignResult(_HasDesign):
    """One design (standard or optimised) evaluated on one case."""

    task_coverage_pct: Pct = Field(description="task samples feasible with their own loads, %")
    area_cm2: NonNeg = Field(description="workspace cross-section area in the task plane, cm²")
    dexterous_volume_cm3: NonNeg | None = Field(None, description="dexterous workspace volume, cm³")
    seed_coverage_pct: Pct | None = Field(None, description="the seed's Table I/II value, %")
    seed_area_cm2: NonNeg | None = Field(None, description="the seed's Table I/II value, cm²")
    area_sensitivity_cm2: dict[str, NonNeg] | None = Field(
        None, description="dexterous cross-section area per ± yaw/pitch range (key: degrees), cm² (seedcompare.area_sensitivity)")
    area_causes: list[AreaCause] | None = Field(None, description="the area with one modelling choice switched at a time")
    tensions_n: list[list[MaybeFloat]] | None = Field(
        None, description="(N, n) tensions along the task, N; null rows where infeasible")
    margin_n: list[MaybeFloat] | None = Field(None, description="(N,) tension margin along the task, N; null = singular")
    cross_section: CrossSection | None = None
    workspace_points_m: list[Vec3] | None = Field(None, description="(M, 3) tip positions in the workspace, for the 3-D view")
    history: History | None = None
    grid: StandardGrid | None = Field(None, description="the standard fit's grid search (standard only)")
    wall_time_s: NonNeg | None = None
    export: PartExport | None = Field(None, description="the printable part (optimised designs of cyclopt run)")
    violations_mm: dict[str, NonNeg] | None = Field(
        None, description="constraints the design breaks on the full task, mm (empty: admissible; issue 28)")
    misses: dict[str, Any] | None = Field(
        None, description="why each task sample is missed: counts by cause and a cause code per sample "
                          "(cyclopt.diagnose.MissReport.to_dict; docs/misses.md)")

    @model_validator(mode="after")
    def _shapes(self):
        if self.tensions_n is not None:
            n = len(self.design.get("tendons", []))
            bad = [i for i, row in enumerate(self.tensions_n) if len(row) != n]
            if bad:
                raise ValueError(f"tensions_n[{bad[0]}] has {len(self.tensions_n[bad[0]])} values; the design has {n} tendons")
        if self.tensions_n is not None and self.margin_n is not None and len(self.tensions_n) != len(self.margin_n):
            raise ValueError(f"tensions_n has {len(self.tensions_n)} rows but margin_n has {len(self.margin_n)}")
        return self


class ReducedCheck(_Model):
    """Whether the reduced task the optimiser saw stood for the full one (issue 22 item 7): the
    optimised design's coverage as the objective it was optimised on predicted it (each kept sample
    weighted by the full-task samples it stands for) and as the full task gives it."""

    predicted_coverage_pct: Pct = Field(description="the objective's (weighted, reduced-task) coverage, %")
    full_coverage_pct: Pct = Field(description="coverage of the full task, %")
    gap_points: Finite = Field(description="full − predicted, percentage points")
    kept_samples: int = Field(ge=1, description="samples of the objective's task (after the verification rounds)")
    full_samples: int = Field(ge=1, description="samples of the full task")
    rounds: int = Field(ge=1, description="optimisation rounds (1 + verification rounds that grew the set)")
    added_samples: int = Field(ge=0, description="full-task samples the verification rounds added")
    bound_points: NonNeg = Field(description="the bound |gap| is checked against, points")

    @property
    def holds(self) -> bool:
        return abs(self.gap_points) <= self.bound_points + 1e-9


class ViolatingStandard(_HasDesign):
    """The seed-style standard fit (the L_att × L_entry grid's best) when it breaks a constraint on
    the full task (issue 28 item 3). With ``replaced`` the case's ``standard`` is the standard fitted
    among the grid's admissible designs (the optimiser's start and the candidate it must beat);
    without, the grid had no admissible design (``reason``) and ``standard`` is this fit, flagged."""

    task_coverage_pct: Pct = Field(description="task samples feasible with their own loads, %")
    area_cm2: NonNeg = Field(description="workspace cross-section area in the task plane, cm²")
    violations_mm: dict[str, NonNeg] = Field(description="constraints it breaks on the full task, mm")
    l_att_m: Finite
    l_entry_m: Finite
    replaced: bool = Field(True, description="whether an admissible standard stands in for it in the tables")
    reason: str | None = Field(None, description="why no admissible standard was found (replaced false)")


class CaseResult(_Model):
    """One instrument × case of the ESD study (a cell pair of Tables I and II)."""

    instrument: Instrument
    case: CaseName
    bowel_diameter_m: Annotated[float, Field(gt=0.0, lt=1.0)]
    task: TaskData | None = None
    view_sample: int | None = Field(None, ge=0, description="task sample (row of task) at which the 3-D view draws the robot")
    standard: DesignResult
    optimised: DesignResult
    best_known: dict[str, Any] | None = Field(
        None, description="the best design known for this case (bench/bestknown: coverage_pct, area_cm2, method, "
                          "evaluations_used, command), beside this run's")
    seed_spread: dict[str, Any] | None = Field(
        None, description="the default pipeline at several optimiser seeds (bench/spread.py, not run by the run): "
                          "seeds, coverage_pct per seed, median_pct, min_pct, max_pct, range_pp, source")
    what_it_takes: dict[str, Any] | None = Field(
        None, description="what it takes to reach target_pct of the task (cyclopt explore): the answer and each "
                          "lever's coverage_pct at evals_per_lever evaluations")
    reduced_check: ReducedCheck | None = Field(
        None, description="the optimised design's full-task coverage against the objective's prediction")
    violating_standard: ViolatingStandard | None = Field(
        None, description="the seed-style standard fit, when it breaks a constraint on the full task; "
                          "standard is then the one fitted among admissible designs (issue 28)")

    @model_validator(mode="after")
    def _rows(self):
        n = self.task.n if self.task is not None else None
        for label, dr in (("standard", self.standard), ("optimised", self.optimised)):
            for name in ("tensions_n", "margin_n"):
                arr = getattr(dr, name)
                if arr is None:
                    continue
                if n is None:
                    raise ValueError(f"{label}.{name} is given but the case has no task samples (task)")
                if len(arr) != n:
                    raise ValueError(f"{label}.{name} has {len(arr)} rows; task has {n} samples")
        if self.view_sample is not None and (n is None or self.view_sample >= n):
            raise ValueError(f"view_sample = {self.view_sample} is not a row of task ({n} samples)")
        return self

    @property
    def label(self) -> str:
        return f"{self.instrument}, {self.case}"


class BaselineDesign(_HasDesign):
    """One design of the §II-C baseline (the mock-up simple task)."""

    dexterous_volume_cm3: NonNeg
    task_coverage_pct: Pct | None = None
    grid: StandardGrid | None = None


class Baseline(_Model):
    """The seed's §II-C comparison: standard vs optimised under the same size limits."""

    standard: BaselineDesign
    optimised: BaselineDesign
    seed_standard_volume_cm3: NonNeg | None = SEED_BASELINE_STANDARD_CM3
    seed_optimised_volume_cm3: NonNeg | None = SEED_BASELINE_OPTIMISED_CM3
    differs_from_seed: list[str] = Field(
        default_factory=list, description="what the study's configuration changes of the seed's §II-C set-up "
        "(tendon count, tensions, layout); when any, the baseline is the study's own and the seed columns are null")
    orientation_range_deg: NonNeg | None = Field(None, description="± yaw/pitch range of the dexterous workspace, degrees")
    task_positions_m: list[Vec3] | None = Field(None, description="(N, 3) the mock-up task, m")
    best_known: dict[str, Any] | None = Field(
        None, description="the best baseline design known (bench/bestknown: volume_cm3, method, evaluations_used, command)")
    reduced_check: ReducedCheck | None = Field(
        None, description="the optimised design's full-task coverage against the objective's prediction")

    @property
    def ratio(self) -> float:
        s = self.standard.dexterous_volume_cm3
        return self.optimised.dexterous_volume_cm3 / s if s > 0 else math.inf

    @property
    def seed_ratio(self) -> float | None:
        s, o = self.seed_standard_volume_cm3, self.seed_optimised_volume_cm3
        return None if s is None or o is None or s == 0 else o / s


# ------------------------------------------------------------------------- study
class Recording(_Model):
    """One recording of the many-recording study (issue 8)."""

    name: str
    surgeon: str | None = None
    repeat: int | None = None
    n_samples: int | None = Field(None, ge=0)


class StudyEntry(_HasDesign):
    """One way of fitting a design to the recordings (the standard fit or an aggregation).

    ``coverage_pct[k]`` is the in-sample coverage of recording k (the order of
    :attr:`Study.recordings`); ``heldout_coverage_pct[k]`` is the coverage of
    recording k by the design fitted to all the other recordings (fold k).
    """

    instrument: Instrument
    case: CaseName
    method: str = Field(description="'standard', 'pooled', 'worst', 'mean-floor', ...")
    coverage_pct: list[Pct]
    heldout_coverage_pct: list[Pct] | None = None
    pooled_coverage_pct: Pct | None = Field(None, description="in-sample coverage of all samples pooled, %")
    violation_mm: list[Annotated[float, Field(ge=0)]] | None = Field(
        None, description="total constraint violation of the design on each full recording, mm (0: admissible)")
    heldout_violation_mm: list[Annotated[float, Field(ge=0)]] | None = Field(
        None, description="the same for fold k's design on recording k, mm")
    kept: Literal["optimised", "standard"] | None = Field(
        None, description="which won under the design's own objective on the full training recordings")
    heldout_kept: list[Literal["optimised", "standard"]] | None = None


class Study(_Model):
    """The many-recording study: per-recording and leave-one-recording-out coverage."""

    recordings: list[Recording]
    entries: list[StudyEntry]

    @model_validator(mode="after")
    def _lengths(self):
        k = len(self.recordings)
        for i, e in enumerate(self.entries):
            if len(e.coverage_pct) != k:
                raise ValueError(f"entries[{i}].coverage_pct has {len(e.coverage_pct)} values for {k} recordings")
            if e.heldout_coverage_pct is not None and len(e.heldout_coverage_pct) != k:
                raise ValueError(f"entries[{i}].heldout_coverage_pct has {len(e.heldout_coverage_pct)} values for {k} folds")
        return self


class PaperClaim(_Model):
    """One qualitative claim of the seed paper's case study checked on the run's results
    (``cyclopt.study.seedcompare.shape_table``, computed by the run)."""

    id: str = Field(description="the claim's letter, (a)-(f) of issue 12")
    claim: str
    seed: str = Field(description="the seed paper's numbers, as text")
    ours: str = Field(description="this run's numbers, as text")
    holds: bool | None = Field(description="whether the claim holds for ours (null: the results lack what it needs)")
    why: str


# ----------------------------------------------------------------------- results
class Results(_Model):
    """Everything ``cyclopt run`` found: the top level of results.json."""

    units: dict[str, str] = Field(default_factory=lambda: dict(UNITS))
    meta: Meta
    baseline: Baseline | None = None
    cases: list[CaseResult] = Field(default_factory=list)
    study: Study | None = None
    bimanual: dict[str, Any] | None = Field(
        None, description="both instruments in one scaffold: compatibility table and joint cases (docs/bimanual.md)")
    paper_claims: list[PaperClaim] | None = Field(
        None, description="the seed paper's claims checked on these results, computed by the run (null: not measured)")

    @field_validator("units")
    @classmethod
    def _units(cls, v):
        if v != UNITS:
            diff = sorted(k for k in set(v) | set(UNITS) if v.get(k) != UNITS.get(k))
            raise ValueError(
                f"the file declares units that differ from cyclopt's results convention at keys {diff}; "
                "results.json must use the units of cyclopt.report.schema.UNITS"
            )
        return v

    @model_validator(mode="after")
    def _unique_cases(self):
        seen = set()
        for i, c in enumerate(self.cases):
            key = (c.instrument, c.case)
            if key in seen:
                raise ValueError(f"cases[{i}]: instrument {c.instrument!r}, case {c.case!r} appears twice")
            seen.add(key)
        return self

    def case(self, instrument: str, case: str) -> CaseResult:
        """The result of one instrument × case."""
        for c in self.cases:
            if c.instrument == instrument and c.case == case:
                return c
        raise KeyError(f"no case ({instrument!r}, {case!r}) in the results")

    def to_json(self, indent: int | None = 1) -> str:
        """results.json text (SI and the units of :data:`UNITS`)."""
        return self.model_dump_json(indent=indent)


def _format_validation_error(exc: ValidationError, source: str) -> str:
    lines = []
    for err in exc.errors():
        loc = ""
        for part in err["loc"]:
            if isinstance(part, int):
                loc += f"[{part}]"
            else:
                loc += f".{part}" if loc else str(part)
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not in the results schema, see docs/report.md)"
        elif err["type"] == "missing":
            msg = "required field is missing"
        elif err["type"] == "finite_number":
            msg = "must be a finite number (NaN/inf given; write null where a value is undefined)"
        lines.append(f"{loc or '(top level)'}: {msg}")
    if len(lines) > 12:
        lines = lines[:12] + [f"... and {len(lines) - 12} more errors"]
    return f"{source}: invalid results:\n  " + "\n  ".join(lines)


def array_to_list(a) -> list:
    """A numpy array as nested lists for results.json, NaN and ±inf as None (null).

    Examples
    --------
    >>> import numpy as np
    >>> array_to_list(np.array([1.0, np.nan]))
    [1.0, None]
    """
    import numpy as np

    arr = np.asarray(a)
    if arr.dtype == bool:
        return arr.tolist()
    arr = arr.astype(float)
    return _nan_to_none(arr.tolist())


def collect_meta(*, synthetic: bool, config: dict | None = None, seeds: dict | None = None,
                 timings_s: dict | None = None, command: str | None = None, **extra) -> Meta:
    """A :class:`Meta` with this interpreter's versions, the git commit (if any) and the date now."""
    from .._provenance import git_commit, versions

    return Meta(
        **versions(), git_commit=git_commit(), date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        seeds=seeds or {}, timings_s=timings_s or {}, config=config or {}, synthetic=synthetic,
        command=command, **extra,
    )


def _nan_to_none(obj):
    # json.loads with allow NaN would give float('nan'); the schema wants null.
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, list):
        return [_nan_to_none(x) for x in obj]
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    return obj


def validate_results(data: Any, source: str = "results") -> Results:
    """Validate parsed results (a dict or a :class:`Results`); errors name ``source`` and the field."""
    if isinstance(data, Results):
        return data
    try:
        return Results.model_validate(data)
    except ValidationError as exc:
        raise ResultsError(_format_validation_error(exc, source)) from None


#: results.json's key that names its array file: {"file": name beside it, "sha256": hex, "arrays": count}.
NPZ_KEY = "npz"


def npz_path(path: str | os.PathLike) -> Path:
    """The array file written beside a results file: ``results.json`` → ``results.npz``."""
    path = Path(path)
    return path.with_name(path.name.removesuffix(".json") + ".npz")


def pretty_path(path: str | os.PathLike) -> Path:
    """The indented, self-contained copy ``--pretty-results`` asks for: ``results.json`` → ``results.pretty.json``."""
    path = Path(path)
    return path.with_name(path.name.removesuffix(".json") + ".pretty.json")


def read_results_json(path: str | os.PathLike) -> Any:
    """results.json parsed, with the arrays of its ``.npz`` put back (not validated; :func:`load_results` is).

    A file without an ``npz`` key (older files, hand-written ones, the ``--pretty-results`` copy) holds its
    arrays inline and is returned as parsed.

    Raises
    ------
    ResultsError
        Naming the file (and the line and column of a JSON syntax error), or the array file: missing,
        damaged, or not the one this results.json was written with.
    """
    from .arrays import ArraysError, join_arrays, read_npz

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultsError(f"{path}: cannot read results: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ResultsError(f"{path}: not a results.json (not UTF-8 text: byte {exc.start} is "
                           f"{exc.object[exc.start:exc.start + 1]!r})") from None
    try:
        data = json.loads(text, parse_constant=lambda c: None)
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}") from None
    if not (isinstance(data, dict) and NPZ_KEY in data):
        return data
    ref = data.pop(NPZ_KEY)
    if not (isinstance(ref, dict) and isinstance(ref.get("file"), str) and isinstance(ref.get("sha256"), str)
            and Path(ref["file"]).name == ref["file"]):
        raise ResultsError(f"{path}: {NPZ_KEY}: must be {{\"file\": a file name beside it, \"sha256\": its hash}}, "
                           f"got {str(ref)[:120]}")
    try:
        return join_arrays(data, read_npz(path.parent / ref["file"], ref["sha256"], owner=str(path)), source=str(path))
    except ArraysError as exc:
        raise ResultsError(str(exc)) from None


def load_results(path: str | os.PathLike) -> Results:
    """Read and validate a results.json (and the ``.npz`` of its arrays, if it names one).

    Raises
    ------
    ResultsError
        Naming the file and the field (or the line and column of a JSON syntax error), or the array file.
    """
    return validate_results(read_results_json(path), source=str(Path(path)))


def save_results(results: Results | dict, path: str | os.PathLike, *, pretty: bool = False,
                 arrays: bool = True) -> Path:
    """Validate and write results.json atomically (temporary name, then rename).

    The file is compact (no indentation). With ``arrays`` (default) its large per-sample arrays go to
    a compressed ``.npz`` beside it (:func:`npz_path`; :mod:`cyclopt.report.arrays` says which and in
    which dtype), written first and named in the JSON with its SHA-256; ``arrays=False`` keeps them
    inline. ``pretty`` also writes :func:`pretty_path`: the same results indented, arrays inline (a
    stale copy of an earlier save is removed otherwise). A ``.npz`` the JSON does not name is left alone.
    """
    from .. import _json as strict_json
    from .arrays import join_arrays, split_arrays, write_npz

    res = validate_results(_nan_to_none(results) if isinstance(results, dict) else results)
    path = Path(path)
    tree = json.loads(res.to_json(indent=None))  # the JSON the schema writes (NaN and ±inf as null)
    npz = npz_path(path)
    found: dict[str, Any] = {}
    if arrays:
        tree, found = split_arrays(tree)
    if found:
        tree[NPZ_KEY] = {"file": npz.name, "sha256": write_npz(npz, found), "arrays": len(found)}
    atomic_write_text(path, strict_json.dumps(tree, separators=(",", ":"), ensure_ascii=False) + "\n")
    if pretty:
        # What the pair holds (float32 arrays as float32), so both copies load to the same Results.
        full = join_arrays({k: v for k, v in tree.items() if k != NPZ_KEY}, found)
        atomic_write_text(pretty_path(path), strict_json.dumps(full, indent=1, ensure_ascii=False) + "\n")
    else:
        pretty_path(path).unlink(missing_ok=True)
    return path
