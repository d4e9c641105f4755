"""Study configuration: frozen, typed models loaded from TOML.

Units are declared in every key that carries one (``_mm``, ``_deg``, ``_N``);
they are converted to SI once, here, by the ``*_si`` properties. Unknown keys
are errors that name the key.

Examples
--------
>>> cfg = load_preset("quick")
>>> cfg.optimiser.max_evals > 0
True
>>> [c.name for c in cfg.cases][:1]
['single curvature, 70 mm']
"""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path
from dataclasses import dataclass
from typing import Annotated, Any, Generic, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .. import defaults as D
from ..optim.cmaes import CMAOptions
from ..optim.hybrid import HybridOptions
from .._atomic import atomic_write_text

__all__ = [
    "ConfigError",
    "RecordingConfig",
    "TaskConfig",
    "StudyBase",
    "INSTRUMENTS",
    "CaseConfig",
    "InstrumentConfig",
    "OptimiserConfig",
    "WorkspaceConfig",
    "StandardFitConfig",
    "DesignSpaceConfig",
    "StudyConfig",
    "ConfigFamily",
    "CASE_STUDY",
    "load_config",
    "read_config_data",
    "merge_config",
    "format_validation_error",
    "FrozenModel",
    "load_preset",
    "dump_config",
    "PRESETS",
]

PRESETS = ("full", "quick")


class ConfigError(ValueError):
    """An invalid study configuration; the message names the file and key."""


class FrozenModel(BaseModel):
    """Frozen, strict configuration: unknown keys, strings or booleans given as
    numbers, and non-finite numbers are all errors that name the key."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


#: Sane upper bounds (anything past them is a typo, not a study).
MAX_EVALS = 100_000_000
MAX_TENSION_N = 1000.0

TaskSource = Literal["synthetic-esd", "synthetic-esd-legacy", "synthetic-mockup", "file", "recording", "jigsaws"]


def _check_file(path: str | None, key: str) -> None:
    if path is not None and not Path(path).is_file():
        raise ValueError(f"{key}: file not found: {path}")


class RecordingConfig(FrozenModel):
    """Where one recording (a task-space) comes from.

    - ``synthetic-esd`` / ``synthetic-mockup``: the synthetic recording of ``seed``
      (Motive CSV + ATI CSV written and read back through the real pipeline);
      ``synthetic-esd-legacy``: the ESD generator before issue 22 (axial tools, shafts that pass
      through each other), kept to reproduce earlier results;
    - ``file``: a task-space file, ``.npz`` (lossless) or ``.csv`` (cyclopt's plain format);
    - ``recording``: a Motive CSV export (``motive``) and optionally an ATI F/T log
      (``ft``), ingested with the options of ``ingest_options`` (a JSON file as
      written by ``cyclopt synth``; default: the pipeline's defaults).

    Relative paths are relative to the TOML file that names them.
    """

    source: TaskSource = "synthetic-esd"
    name: str | None = Field(None, min_length=1, description="label in tables and the report (default: file name)")
    path: str | None = Field(None, description="task-space file (.npz or .csv) when source = 'file'")
    motive: str | None = Field(None, description="Motive CSV export when source = 'recording'")
    ft: str | None = Field(None, description="ATI F/T log when source = 'recording' (optional)")
    ingest_options: str | None = Field(None, description="ingest options JSON when source = 'recording'")
    seed: int = Field(0, ge=0, description="seed of a synthetic recording")
    duration_s: float | None = Field(None, gt=0, le=3600, description="length of a synthetic recording, s")
    manipulators: str | None = Field(None, description="JIGSAWS: manipulators → instruments, e.g. 'psm1,psm2'")
    axis_column: str | None = Field(None, description="JIGSAWS: the rotation's column along the tool, e.g. '+z'")
    subsample: int | None = Field(None, ge=1, le=1000, description="JIGSAWS: keep every k-th 30 Hz frame")
    place: Literal["none", "together", "each"] = Field(
        "none", description="move the task so its centroid and mean tool axis sit where the standard configuration "
                            "wants them (cyclopt place): both instruments together, each on its own, or not at all; "
                            "in a study every recording's centroid then sits on the axis, so the study measures "
                            "shape and orientation, not position (docs/configuration.md)")

    @model_validator(mode="after")
    def _sources(self):
        keys = ("path", "motive", "ft", "ingest_options", "manipulators", "axis_column", "subsample")
        given = {k for k in keys if getattr(self, k) is not None}
        if self.place != "none":
            given.add("place")
        allowed = {"file": {"path", "place"}, "recording": {"motive", "ft", "ingest_options"},
                   "jigsaws": {"path", "manipulators", "axis_column", "subsample", "place"}}.get(self.source, set())
        if given - allowed:
            raise ValueError(f"source = {self.source!r} takes no {', '.join(sorted(given - allowed))}")
        if self.source == "jigsaws":
            if not self.path:
                raise ValueError("source = 'jigsaws' needs path = '<JIGSAWS kinematics .txt>'")
            if self.place == "none":
                raise ValueError("source = 'jigsaws': a JIGSAWS file is in the recording's frame; say where it goes "
                                 "in the scaffold with place = 'together' or 'each'")
            _check_file(self.path, "path")
        if self.source == "file":
            if not self.path:
                raise ValueError("source = 'file' needs path = '<task-space .npz or .csv>'")
            if Path(self.path).suffix.lower() not in (".npz", ".csv"):
                raise ValueError(f"path: a task-space file is .npz or .csv, got {self.path!r}")
            _check_file(self.path, "path")
        if self.source == "recording":
            if not self.motive:
                raise ValueError("source = 'recording' needs motive = '<Motive CSV>' (and optionally ft = '<ATI log>')")
            for key in ("motive", "ft", "ingest_options"):
                _check_file(getattr(self, key), key)
        return self

    @property
    def synthetic(self) -> bool:
        return self.source.startswith("synthetic")

    @property
    def label(self) -> str:
        """What the data is, for titles and tables: "synthetic ESD recording (seed 0)", "suture.csv", ..."""
        if self.name:
            return self.name
        if self.source in ("file", "jigsaws"):
            return Path(self.path or "").name
        if self.source == "recording":
            return Path(self.motive or "").name + (f" + {Path(self.ft).name}" if self.ft else "")
        kind = {"synthetic-esd": "ESD", "synthetic-esd-legacy": "ESD (legacy generator)"}.get(self.source, "mock-up")
        return f"synthetic {kind} recording (seed {self.seed})"


class TaskConfig(RecordingConfig):
    """The task-space of a case study: a recording, and how far it is reduced for optimisation."""

    max_samples: int = Field(300, gt=0, le=100_000, description="samples kept per instrument after reduction")
    reduced_weights: Literal["none", "representation"] = Field(
        "none", description="how the optimiser counts the kept samples: 'none' (each counts 1, the ranking that "
        "reaches more of the task, measured in docs/objective.md) or 'representation' (each weighted by the "
        "full-task samples it stands for: an estimate of the full coverage)")


Curvature = Literal["straight", "single", "double"]


class CaseConfig(FrozenModel):
    """One case of a study (the seed's Tables I and II have three); the name is free."""

    name: str = Field(min_length=1)
    curvature: Curvature
    bowel_diameter_mm: float = Field(gt=0, le=200)

    @property
    def scaffold_radius_si(self) -> float:
        return self.bowel_diameter_mm / 2000.0


class InstrumentConfig(FrozenModel):
    """Loads an instrument must carry along the task."""

    loads: Literal["measured", "zero"] = "measured"
    weight_N: float = Field(0.0, ge=0, le=100, description="weight on the overtube, N (acts along −z)")
    weight_at_mm: float = Field(0.0, ge=0, le=1000, description="axial position of the weight from the tool origin, mm")


class HybridTable(HybridOptions):
    """``[optimiser.hybrid]``: the hybrid's own options (:class:`cyclopt.optim.hybrid.HybridOptions`, its
    fields, bounds and defaults), read as strictly as every study key (no number as a string, no inf)."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


class CMATable(CMAOptions):
    """``[optimiser.cma-es]``: CMA-ES's own options (:class:`cyclopt.optim.cmaes.CMAOptions`), read strictly."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


#: The flat ``[optimiser]`` keys of before issue 26, and where each is now (refused with that message).
MOVED_OPTIMISER_KEYS = {"swarm_size": "[optimiser.hybrid] swarm_size", "pattern_search": "[optimiser.hybrid] pattern_search",
                        "annealing": "[optimiser.hybrid] annealing", "pfo": "[optimiser.hybrid] pfo",
                        "cma_restarts": "[optimiser.cma-es] restarts"}


class OptimiserConfig(FrozenModel):
    """``[optimiser]``: the run's optimisation (method, budget, seed, starts, workers, checkpoints) and,
    in a table per method, that method's own options (``[optimiser.hybrid]``, ``[optimiser.cma-es]``)."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False, populate_by_name=True)

    method: Literal["hybrid", "cma-es"] = Field(
        "hybrid", description="the seed's hybrid (PSwarm + annealing + PFO) or CMA-ES (bench/optimisers.py)")
    max_evals: int = Field(gt=0, le=MAX_EVALS)
    seed: int = Field(0, ge=0)
    starts: int = Field(1, ge=1, le=20, description="independent optimiser runs per case (different seeds); "
                                                    "the best on the full task-space is kept")
    portfolio: list[Literal["hybrid", "cma-es"]] | None = Field(
        None, min_length=1, max_length=20,
        description="the method of each start, in order (replaces method × starts), e.g. "
                    "[\"hybrid\", \"cma-es\", \"cma-es\"] (docs/optimiser.md)")
    hybrid: HybridTable = Field(default_factory=HybridTable, description="the hybrid's options (docs/optimiser.md)")
    cma_es: CMATable = Field(default_factory=CMATable, alias="cma-es",
                             description="CMA-ES's options, e.g. restarts = 9 (IPOP restarts; docs/optimiser.md)")
    workers: int = Field(2, ge=1, le=256, description="local worker processes (1 = serial)")
    parallel: Literal["cases", "evaluations"] = Field(
        "cases", description="what the workers share out: whole cases (each evaluated serially in its worker; "
                             "the default when a run has two or more) or each swarm's evaluations "
                             "(docs/performance.md); the results are the same")
    checkpoint_every: int = Field(5, ge=1, le=1_000_000, description="iterations between checkpoints")
    checkpoint_interval_s: float = Field(0.0, ge=0, le=3600, description="least seconds between two periodic "
                                                                           "checkpoints (Ctrl-C and the end always write one)")

    @model_validator(mode="before")
    @classmethod
    def _moved_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for old, new in MOVED_OPTIMISER_KEYS.items():
                if old in data:
                    raise ValueError(f"{old} is now {new}: each method's options are in its own table "
                                     "(docs/configuration.md)")
            if isinstance(data.get("cma_es"), dict) and isinstance(data.get("cma-es"), dict):
                # A file's [optimiser.cma-es] merged onto a preset's dump (field name cma_es): one table, the file's keys win.
                data = {**data, "cma-es": {**data["cma_es"], **data["cma-es"]}}
                del data["cma_es"]
        return data

    @model_validator(mode="after")
    def _one_way_to_the_starts(self):
        if self.portfolio and self.starts != 1:
            raise ValueError(f"set either portfolio (the method of each start) or starts (= {self.starts}), "
                             "not both: a portfolio's length is its number of starts")
        return self

    def method_options(self, method: str) -> dict[str, Any]:
        """``method``'s own options (its table), as the keywords its option model takes."""
        return (self.hybrid if method == "hybrid" else self.cma_es).model_dump()


def start_methods(o: OptimiserConfig) -> list[str]:
    """The method of each start of a case's optimisation: ``portfolio``, else ``starts`` × ``method``."""
    return list(o.portfolio) if o.portfolio else [o.method] * o.starts


class WorkspaceConfig(FrozenModel):
    """How workspaces are measured. The defaults are :mod:`cyclopt.defaults`, every verb's defaults
    too (``cyclopt standard``, ``workspace``, ``evaluate``, ``place``): one place."""

    step_mm: float = Field(D.WORKSPACE_STEP_MM, ge=0.25, le=50)
    yaw_deg: float = Field(D.DEXTEROUS_YAW_DEG, ge=0, le=90)
    pitch_deg: float = Field(D.DEXTEROUS_PITCH_DEG, ge=0, le=90)
    orientation_step_deg: float = Field(D.ORIENTATION_STEP_DEG, ge=0.5, le=90)
    position_weight: float = Field(
        D.POSITION_WEIGHT, ge=0, le=1,
        description="objective's band 3: weight of reaching a grid point at some orientation vs at all "
                    "(0 = dexterous only, the seed's measure); the reported area is always the dexterous one",
    )


class StandardFitConfig(FrozenModel):
    l_att_mm: list[Annotated[float, Field(gt=0, le=500)]] = Field(
        default_factory=lambda: list(D.STANDARD_L_ATT_MM), min_length=1)
    l_entry_mm: list[Annotated[float, Field(gt=0, le=500)]] = Field(
        default_factory=lambda: list(D.STANDARD_L_ENTRY_MM), min_length=1)


class DesignSpaceConfig(FrozenModel):
    n_tendons: int = Field(6, ge=6, le=8)
    scaffold_length_mm: float = Field(D.SCAFFOLD_LENGTH_MM, gt=0, le=1000)
    tool_length_min_mm: float = Field(40.0, gt=0, le=1000)
    tool_length_max_mm: float = Field(140.0, gt=0, le=1000)
    feed: Literal["shared", "per_tendon"] = Field(
        "shared", description="feeding x: one per triad (the seed's x_front, x_back) or one per tendon")
    attach: Literal["per_tendon", "shared"] = Field(
        "per_tendon", description="attachment points: one per tendon (the seed's p_1..p_6) or one per triad "
                                  "(p_front, p_back, as the standard configuration)")

    @model_validator(mode="after")
    def _order(self):
        if not self.tool_length_min_mm < self.tool_length_max_mm:
            raise ValueError("tool_length_min_mm must be smaller than tool_length_max_mm")
        return self


INSTRUMENTS = ("left", "right")


class StudyBase(FrozenModel):
    """What every study says: tensions, cases, instruments, design space, workspace, standard fit, optimiser."""

    name: str = Field("esd", min_length=1)
    tension_min_N: float = Field(D.TENSION_MIN_N, ge=0, le=MAX_TENSION_N)
    tension_max_N: float = Field(D.TENSION_MAX_N, gt=0, le=MAX_TENSION_N)
    cases: list[CaseConfig] = Field(min_length=1)
    instruments: dict[str, InstrumentConfig] = Field(min_length=1)
    missing_instrument: Literal["skip", "error"] = Field(
        "skip", description="an instrument of [instruments] the recording has no track for (a one-instrument "
                            "take): skip its cases with a printed note, or refuse the study at load")
    design: DesignSpaceConfig = DesignSpaceConfig()
    workspace: WorkspaceConfig = WorkspaceConfig()
    standard: StandardFitConfig = StandardFitConfig()
    optimiser: OptimiserConfig

    @model_validator(mode="after")
    def _checks(self):
        if not self.tension_min_N < self.tension_max_N:
            raise ValueError("tension_min_N must be smaller than tension_max_N")
        names = [c.name for c in self.cases]
        if len(set(names)) != len(names):
            raise ValueError(f"case names must be unique, got {names}")
        for key in self.instruments:
            if key not in INSTRUMENTS:
                raise ValueError(f"instruments: unknown instrument {key!r} (expected 'left' or 'right')")
        return self


class BimanualConfig(FrozenModel):
    """The ``[bimanual]`` table: both instruments in one scaffold (docs/bimanual.md).

    Parameters
    ----------
    enabled : bool
        Run the compatibility table and the joint cases.
    joint_cases : list of str
        Case names (``[[cases]] name``) optimised jointly.
    max_evals : int
        Budget per joint case.
    overtube_radius_mm, instrument_radius_mm : float
        Capsule radii of the overtube and of the instrument past a curved tool's bend (assumptions).
    clearance_mm, tube_clearance_mm, min_hole_spacing_mm : float
        Tendon–tendon clearance, least gap to a tool's surface, least feeding-hole arc distance.

    Examples
    --------
    >>> BimanualConfig(overtube_radius_mm=2.5).options().overtube_radius
    0.0025
    """

    enabled: bool = True
    joint_cases: list[str] = Field(default_factory=lambda: ["double curvature, 70 mm"])
    max_evals: int = Field(3000, ge=1, le=MAX_EVALS)
    overtube_radius_mm: float = Field(2.0, gt=0, lt=50)
    instrument_radius_mm: float = Field(1.4, gt=0, lt=50)
    clearance_mm: float = Field(1.0, ge=0, lt=100)
    tube_clearance_mm: float = Field(0.0, ge=0, lt=100)
    min_hole_spacing_mm: float = Field(2.0, ge=0, lt=100)

    def options(self):
        """The SI :class:`cyclopt.bimanual.problem.BimanualOptions`."""
        from ..bimanual.problem import BimanualOptions

        return BimanualOptions(overtube_radius=self.overtube_radius_mm / 1000.0,
                               instrument_radius=self.instrument_radius_mm / 1000.0,
                               clearance=self.clearance_mm / 1000.0, tube_clearance=self.tube_clearance_mm / 1000.0,
                               min_hole_spacing=self.min_hole_spacing_mm / 1000.0)


class StudyConfig(StudyBase):
    """A case study: one task-space, its cases and instruments, and optionally the seed's baseline."""

    task: TaskConfig = TaskConfig()
    baseline: bool = Field(True, description="run the seed's §II-C mock-up comparison first")
    baseline_max_evals: int | None = Field(None, gt=0, le=MAX_EVALS)
    bimanual: BimanualConfig = BimanualConfig()
    export_parts: bool = Field(True, description="write each optimised design's printable part, attachment plan "
                                                 "and design sheet to out/export/ (needs the 'export' extra)")
    export_violations: bool = Field(False, description="also write the part of a design that breaks a printing "
                                                       "rule (listed on its sheet); by default only what can be made "
                                                       "is written and the broken rules are reported")


def format_validation_error(exc: ValidationError, source: str) -> str:
    """One line per invalid field: ``optimiser.max_evalz: unknown key``, under ``source``."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        lines.append(f"{loc}: {msg}")
    return f"{source}: invalid configuration:\n  " + "\n  ".join(lines)


#: Keys that hold file paths, resolved against the TOML file's folder when relative.
PATH_KEYS = ("path", "motive", "ft", "ingest_options")


def resolve_paths(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """``data`` with the relative paths of ``[task]`` and ``[[recordings]]`` made absolute against ``base_dir``."""

    def fix(table):
        if not isinstance(table, dict):
            return table
        return {k: (str((base_dir / v).resolve()) if k in PATH_KEYS and isinstance(v, str) else v)
                for k, v in table.items()}

    out = dict(data)
    if "task" in out:
        out["task"] = fix(out["task"])
    if isinstance(out.get("recordings"), list):
        out["recordings"] = [fix(r) for r in out["recordings"]]
    return out


def read_config_data(path: str | os.PathLike, base: BaseModel | None = None) -> dict[str, Any]:
    """Parse a TOML file into a dict, with the keys it lacks filled from ``base`` (a preset).

    A file that says ``resolved = true`` (as :func:`dump_config` writes ``out/config.resolved.toml``)
    gives every key of its run: nothing is filled from ``base``, a key it lacks is unset (None),
    so it reproduces that run whatever the preset. Relative paths in ``[task]`` and ``[[recordings]]`` are made absolute against
    the file's folder. Raises ``ConfigError`` naming the file when it cannot be
    read, decoded or parsed.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {exc.start}): a study configuration is TOML") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    complete = data.pop(RESOLVED_KEY, False)
    if not isinstance(complete, bool):
        raise ConfigError(f"{path}: invalid configuration:\n  {RESOLVED_KEY}: must be true or false "
                          f"(true: the file gives every key, so no preset fills it)")
    data = resolve_paths(data, path.resolve().parent)
    return merge_config(base.model_dump(), data) if base is not None and not complete else data


#: Tables a file gives whole, not merged into the preset's (instruments named are the ones studied).
_REPLACED = {"instruments"}


def merge_config(base: dict, override: dict, top: bool = True) -> dict:
    """``override`` over ``base``, tables merged key by key (except the ones given whole)."""
    out = dict(base)
    for k, v in override.items():
        merge = isinstance(v, dict) and isinstance(out.get(k), dict) and not (top and k in _REPLACED)
        out[k] = merge_config(out[k], v, top=False) if merge else v
    return out


M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True)
class ConfigFamily(Generic[M]):
    """One family of study configuration (the case study's :class:`StudyConfig`, the cohort study's
    ``CohortStudyConfig``): its model and packaged presets, and the one way a file, a dict or a preset
    becomes a validated configuration of it (:func:`read_config_data`: a file's keys over a preset's,
    ``resolved = true``, relative paths; :func:`format_validation_error`: one line per invalid key).

    ``what`` names the presets in the refusal of an unknown one (``"preset"``, ``"study preset"``).
    """

    model: type[M]
    presets: tuple[str, ...]
    what: str = "preset"

    def from_dict(self, data: dict[str, Any], source: str = "configuration") -> M:
        """``data`` validated by the family's model; ``ConfigError`` naming ``source`` and each invalid key."""
        try:
            return self.model.model_validate(data)
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc, source)) from None

    def preset(self, name: str) -> M:
        """The packaged preset ``name`` (``cyclopt/presets/NAME.toml``)."""
        if name not in self.presets:
            raise ConfigError(f"unknown {self.what} {name!r}; presets are {self.presets}")
        text = resources.files("cyclopt.presets").joinpath(f"{name}.toml").read_text()
        return self.from_dict(tomllib.loads(text), f"preset {name!r}")

    def load(self, path: str | os.PathLike, base: M | None = None) -> M:
        """Read a study TOML; keys the file lacks come from ``base`` (a preset) if given. Unknown keys are
        errors naming the file and the key (``optimiser.max_evalz: unknown key``)."""
        return self.from_dict(read_config_data(path, base), str(path))

    def from_preset(self, preset: str, path: str | os.PathLike | None = None) -> M:
        """The preset ``preset`` with the study TOML ``path`` over it (the preset alone without ``path``): what
        a study verb runs (``cyclopt run``, ``cyclopt study``)."""
        base = self.preset(preset)
        return self.load(path, base=base) if path else base


#: The case study's configuration family (``cyclopt run`` / ``optimise``; presets ``full``, ``quick``).
CASE_STUDY: ConfigFamily[StudyConfig] = ConfigFamily(StudyConfig, PRESETS)
#: :meth:`ConfigFamily.from_dict` of the case study.
config_from_dict = CASE_STUDY.from_dict
#: :meth:`ConfigFamily.load` of the case study: ``load_config(path, base=None)``.
load_config = CASE_STUDY.load
#: :meth:`ConfigFamily.preset` of the case study: ``full`` (the default study) and ``quick`` (minutes, used in CI).
load_preset = CASE_STUDY.preset


#: The top-level key of a fully resolved configuration file (:func:`dump_config`, :func:`read_config_data`).
RESOLVED_KEY = "resolved"


def _unset_keys(data: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose value is None (TOML has no null, so a resolved file leaves them out)."""
    if isinstance(data, dict):
        return [k for key, v in data.items() for k in ([prefix + key] if v is None else _unset_keys(v, prefix + key + "."))]
    if isinstance(data, list):
        return [k for i, v in enumerate(data) for k in _unset_keys(v, f"{prefix[:-1]}[{i}].")]
    return []


def dump_config(cfg: StudyBase, path: str | os.PathLike) -> Path:
    """Write the fully resolved configuration as TOML, atomically: every key with its value, and
    ``resolved = true`` so that loading it fills nothing from a preset (its unset keys stay unset)."""
    import tomli_w

    unset = _unset_keys(cfg.model_dump(by_alias=True))
    data = {RESOLVED_KEY: True, **cfg.model_dump(exclude_none=True, by_alias=True)}
    header = ("# cyclopt study configuration, fully resolved (units in the key names): `cyclopt optimise` of this\n"
              "# file reproduces the run; no preset fills it (resolved = true).\n")
    if unset:
        header += "# unset (no value; TOML has no null): " + ", ".join(unset) + "\n"
    return atomic_write_text(path, header + tomli_w.dumps(data))


