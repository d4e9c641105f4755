"""The design of one CYCLOPS instrument: scaffold, tendons, tool, tension limits.

A :class:`Design` is a frozen value object that follows the design JSON of
``../shared/MODEL.md`` (SI units, unknown keys are errors). Validation names
the offending field, e.g. ``tendons[3].attach``.

Examples
--------
>>> d = standard_design()
>>> d.n_tendons
6
>>> Design.from_json(d.to_json()) == d
True
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from . import _json as strict_json
from ._atomic import atomic_write_text

__all__ = [
    "Scaffold",
    "Tendon",
    "Tool",
    "TensionLimits",
    "Design",
    "DesignError",
    "load_design",
    "save_design",
    "standard_design",
    "random_design",
]

# A length above this in a SI design file is almost surely millimetres.
_MAX_PLAUSIBLE_LENGTH = 1.0  # m
# A tendon tension above this is no CYCLOPS tendon (the seed uses 60 N); likely a unit slip.
_MAX_PLAUSIBLE_TENSION = 1000.0  # N
# More tendons than this is no design anyone builds (and a structure matrix nobody can solve fast).
_MAX_TENDONS = 64
_TWO_PI = 2.0 * math.pi


class DesignError(ValueError):
    """A design is invalid; the message names the field (and the file)."""


def _no_text_or_bool(v):
    # Lax float conversion would take "0.035" and true; numpy scalars stay welcome.
    if isinstance(v, (str, bytes, bool, np.bool_)):
        raise PydanticCustomError("not_a_number", "must be a JSON number, got {kind} {value}",
                                  {"kind": "boolean" if isinstance(v, (bool, np.bool_)) else "string",
                                   "value": ("true" if v else "false") if isinstance(v, (bool, np.bool_)) else repr(v)})
    return v


#: A float given as a number: strings ("0.035") and booleans (true) are refused, not converted;
#: NaN/inf are refused. Reusable by other configuration models (the ingest options use it).
FiniteFloat = Annotated[float, BeforeValidator(_no_text_or_bool), Field(allow_inf_nan=False)]


def _check_length(name: str, value: float, *, positive: bool = True) -> float:
    if value < 0 or (positive and value == 0):
        raise ValueError(f"{name} must be {'positive' if positive else 'non-negative'} (m), got {value!r}")
    if value > _MAX_PLAUSIBLE_LENGTH:
        raise ValueError(
            f"{name} = {value!r} m is implausibly large; design files are in metres (SI), "
            f"not millimetres: did you mean {value / 1000:g}?"
        )
    return value


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Scaffold(_Frozen):
    """Cylindrical scaffold of ``radius`` R_s and ``length`` L_s (m); S spans x ∈ [0, L_s]."""

    radius: FiniteFloat
    length: FiniteFloat

    @field_validator("radius", "length")
    @classmethod
    def _positive(cls, v, info):
        return _check_length(info.field_name, v)


class Tendon(_Frozen):
    """One tendon: feeding angle ``theta`` (rad, from +y toward +z), feeding point
    ``feed_x`` along the scaffold (m), attachment ``attach`` p_i along the overtube (m)."""

    theta: FiniteFloat
    feed_x: FiniteFloat
    attach: FiniteFloat

    @field_validator("theta")
    @classmethod
    def _angle(cls, v):
        if abs(v) > 2 * _TWO_PI:
            raise ValueError(f"theta = {v!r} rad is outside [-4π, 4π]: theta is in radians, not degrees")
        return v

    @field_validator("feed_x")
    @classmethod
    def _feed(cls, v):
        if abs(v) > _MAX_PLAUSIBLE_LENGTH:
            _check_length("feed_x", abs(v))
        return v

    @field_validator("attach")
    @classmethod
    def _attach(cls, v):
        return _check_length("attach", v, positive=False)


class Tool(_Frozen):
    """Overtube with instrument: ``length`` L_tool (m); optional single bend at
    ``bend_at`` a_L (m from the tool origin) with angles ``bend_y`` ξ_y, ``bend_z`` ξ_z (rad)."""

    length: FiniteFloat
    bend_at: FiniteFloat | None = None
    bend_y: FiniteFloat = 0.0
    bend_z: FiniteFloat = 0.0

    @field_validator("length")
    @classmethod
    def _len(cls, v):
        return _check_length("length", v)

    @field_validator("bend_y", "bend_z")
    @classmethod
    def _bend_angle(cls, v, info):
        if abs(v) > math.pi:
            raise ValueError(f"{info.field_name} = {v!r} rad is outside [-π, π]: angles are in radians")
        return v

    @model_validator(mode="after")
    def _bend(self):
        if self.bend_at is None:
            if self.bend_y != 0.0 or self.bend_z != 0.0:
                raise ValueError("bend_y/bend_z are set but bend_at is null: a straight tool has no bend angles")
        else:
            _check_length("bend_at", self.bend_at, positive=False)
            if not self.bend_at < self.length:
                raise ValueError(f"bend_at = {self.bend_at!r} m must be shorter than the tool length {self.length!r} m")
        return self

    @property
    def curved(self) -> bool:
        return self.bend_at is not None


class TensionLimits(_Frozen):
    """Tendon tension limits t_min < t_max (N)."""

    min: FiniteFloat = 1.0
    max: FiniteFloat = 60.0

    @model_validator(mode="after")
    def _order(self):
        if self.min < 0:
            raise ValueError(f"min = {self.min!r} N must be non-negative: tendons can only pull")
        if not self.min < self.max:
            raise ValueError(f"min = {self.min!r} N must be smaller than max = {self.max!r} N")
        if self.max > _MAX_PLAUSIBLE_TENSION:
            raise ValueError(f"max = {self.max!r} N is implausibly large for a tendon "
                             f"(limit {_MAX_PLAUSIBLE_TENSION:g} N); tensions are in newtons")
        return self


class Design(_Frozen):
    """A complete CYCLOPS instrument design (MODEL.md "Design JSON")."""

    scaffold: Scaffold
    tendons: tuple[Tendon, ...]
    tool: Tool
    tension: TensionLimits = TensionLimits()

    @model_validator(mode="after")
    def _consistent(self):
        n = len(self.tendons)
        if n < 6:
            raise ValueError(f"tendons: a CYCLOPS instrument needs at least 6 tendons (5 DOF + 1 redundancy), got {n}")
        if n > _MAX_TENDONS:
            raise ValueError(f"tendons: {n} tendons is more than the {_MAX_TENDONS} a design may have")
        limit = self.tool.bend_at if self.tool.curved else self.tool.length
        where = "the bend (tool.bend_at)" if self.tool.curved else "the tool tip (tool.length)"
        for i, t in enumerate(self.tendons):
            if t.attach > limit + 1e-12:
                raise ValueError(f"tendons[{i}].attach = {t.attach!r} m lies beyond {where} = {limit!r} m")
            if not -1e-12 <= t.feed_x <= self.scaffold.length + 1e-12:
                raise ValueError(
                    f"tendons[{i}].feed_x = {t.feed_x!r} m is off the scaffold, which spans x in [0, {self.scaffold.length!r}] m"
                )
        return self

    # -- array views (cheap; the kernels use these) ------------------------
    @property
    def n_tendons(self) -> int:
        return len(self.tendons)

    @property
    def theta(self) -> np.ndarray:
        """``(n,)`` feeding angles, rad."""
        return np.array([t.theta for t in self.tendons])

    @property
    def feed_x(self) -> np.ndarray:
        """``(n,)`` feeding x positions, m."""
        return np.array([t.feed_x for t in self.tendons])

    @property
    def attach(self) -> np.ndarray:
        """``(n,)`` attachment distances p_i along the overtube axis, m."""
        return np.array([t.attach for t in self.tendons])

    @property
    def feeding_points(self) -> np.ndarray:
        """``(n, 3)`` feeding points b_i in S, m."""
        th = self.theta
        r = self.scaffold.radius
        return np.stack([self.feed_x, r * np.cos(th), r * np.sin(th)], axis=1)

    # -- JSON --------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "scaffold": {"radius": self.scaffold.radius, "length": self.scaffold.length},
            "tendons": [{"theta": t.theta, "feed_x": t.feed_x, "attach": t.attach} for t in self.tendons],
            "tool": {
                "length": self.tool.length,
                "bend_at": self.tool.bend_at,
                "bend_y": self.tool.bend_y,
                "bend_z": self.tool.bend_z,
            },
            "tension": {"min": self.tension.min, "max": self.tension.max},
        }

    def to_json(self, indent: int | None = 2) -> str:
        """The design JSON of MODEL.md (SI units); floats round-trip exactly."""
        return strict_json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any, source: str = "design") -> "Design":
        """Validate a parsed design JSON; errors name ``source`` and the field."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise DesignError(_format_validation_error(exc, source)) from None

    @classmethod
    def from_json(cls, text: str, source: str = "design JSON") -> "Design":
        try:
            data = json.loads(text, object_pairs_hook=_unique_keys)
        except json.JSONDecodeError as exc:
            raise DesignError(f"{source}: line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}") from None
        except _DuplicateKey as exc:
            raise DesignError(f"{source}: invalid JSON: key {exc.args[0]!r} appears twice in one object") from None
        except RecursionError:
            raise DesignError(f"{source}: invalid JSON: nested too deeply") from None
        if not isinstance(data, dict):
            raise DesignError(f"{source}: invalid design: the top level must be a JSON object "
                              f"{{\"scaffold\": ..., \"tendons\": [...], \"tool\": ...}}, got {type(data).__name__}")
        return cls.from_dict(data, source)

    def replace(self, **changes) -> "Design":
        """A copy with top-level fields replaced (validated)."""
        data = self.to_dict()
        for key, value in changes.items():
            data[key] = value.model_dump() if isinstance(value, BaseModel) else value
        return Design.from_dict(data)


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def _format_validation_error(exc: ValidationError, source: str) -> str:
    lines = []
    for err in exc.errors():
        loc = ""
        for part in err["loc"]:
            loc += f"[{part}]" if isinstance(part, int) else (f".{part}" if loc else str(part))
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not in the design JSON of MODEL.md)"
        elif err["type"] == "finite_number":
            msg = "must be a finite number (NaN/inf given)"
        elif err["type"] == "not_a_number" and isinstance(err.get("input"), str):
            msg += " (write the number without quotes)"
        lines.append(f"{loc or '(top level)'}: {msg}")
    return f"{source}: invalid design:\n  " + "\n  ".join(lines)


def load_design(path: str | os.PathLike) -> Design:
    """Read a design JSON file (SI units).

    Raises
    ------
    DesignError
        Naming the file and the field, e.g. ``d.json: tendons[2].attach: ...``.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DesignError(f"{path}: cannot read design: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise DesignError(f"{path}: line {line}: not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset "
                          f"{exc.start}); a design file is JSON text") from None
    return Design.from_json(text, source=str(path))


def save_design(design: Design, path: str | os.PathLike) -> Path:
    """Write the design JSON atomically (temporary name, then rename)."""
    return atomic_write_text(path, design.to_json() + "\n")


def standard_design(
    x_front: float = 0.09,
    l_entry: float = 0.06,
    p_front: float = 0.06,
    l_att: float = 0.04,
    tool_length: float = 0.10,
    scaffold_radius: float = 0.035,
    scaffold_length: float = 0.10,
    *,
    bend_at: float | None = None,
    bend_y: float = 0.0,
    bend_z: float = 0.0,
    t_min: float = 1.0,
    t_max: float = 60.0,
) -> Design:
    """The seed's standard configuration (§IIc, MODEL.md).

    Tendons 1-3 feed at ``x_front`` and attach at ``p_front``; tendons 4-6 feed
    at ``x_front - l_entry`` and attach at ``p_front - l_att``; each triad at
    θ = 90°, 210°, 330°. All lengths in m.

    Examples
    --------
    >>> d = standard_design(x_front=0.08, l_entry=0.05)
    >>> [round(float(x), 3) for x in d.feed_x]
    [0.08, 0.08, 0.08, 0.03, 0.03, 0.03]
    """
    thetas = np.deg2rad([90.0, 210.0, 330.0])
    x_back = x_front - l_entry
    p_back = p_front - l_att
    tendons = [{"theta": float(th), "feed_x": x_front, "attach": p_front} for th in thetas]
    tendons += [{"theta": float(th), "feed_x": x_back, "attach": p_back} for th in thetas]
    return Design.from_dict(
        {
            "scaffold": {"radius": scaffold_radius, "length": scaffold_length},
            "tendons": tendons,
            "tool": {"length": tool_length, "bend_at": bend_at, "bend_y": bend_y, "bend_z": bend_z},
            "tension": {"min": t_min, "max": t_max},
        },
        source="standard_design",
    )


def random_design(rng=None, n_tendons: int = 6, curved: bool = False) -> Design:
    """A random valid design around the ESD size (for tests and benchmarks).

    Parameters
    ----------
    rng : seed or numpy Generator
    n_tendons : int, ≥ 6
    curved : bool
        With a bend (both angles up to ±60°).
    """
    rng = np.random.default_rng(rng)
    radius = rng.uniform(0.025, 0.04)
    length = rng.uniform(0.08, 0.12)
    tool_length = rng.uniform(0.06, 0.12)
    bend_at = rng.uniform(0.5, 0.85) * tool_length if curved else None
    p_max = bend_at if curved else tool_length
    tendons = [
        {
            "theta": float(rng.uniform(0, _TWO_PI)),
            "feed_x": float(rng.uniform(0, length)),
            "attach": float(rng.uniform(0, p_max)),
        }
        for _ in range(n_tendons)
    ]
    tool = {"length": tool_length, "bend_at": bend_at,
            "bend_y": float(rng.uniform(-1, 1)) if curved else 0.0,
            "bend_z": float(rng.uniform(-1, 1)) if curved else 0.0}
    return Design.from_dict({"scaffold": {"radius": radius, "length": length}, "tendons": tendons, "tool": tool})
