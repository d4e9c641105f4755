"""The design's numbers as editable fields, with their bounds, in the units a person reads.

A field is one number of a :class:`~cyclopt.design.Design`: a tendon's feeding angle θ (°),
feeding point x (mm) or attachment p (mm); the tool's length, bend position a_L (mm) and
bend angles ξ_y, ξ_z (°); the tension limits (N); the tendon count. Its key names it the
way the design JSON does (``tendons.2.theta``, ``tool.bend_at``, ``tension.max``,
``n_tendons``). :func:`apply_changes` parses what a person typed, refuses text and values
outside the bounds with a :class:`FieldError` that names the field and the bound, and
returns the new, validated design. Conversion to SI happens here, once (MODEL.md).

The bounds come from a :class:`Limits` (the study's design space, or one that holds the
design, :meth:`Limits.from_space`), tightened by the design itself where the model
requires it: an attachment lies before the bend (or the tip), the bend at least
``min_distal_length`` before the tip, t_min < t_max.

Examples
--------
>>> from cyclopt import standard_design
>>> d = standard_design()
>>> lim = Limits.from_space_of(d)
>>> f = {x.key: x for x in fields_of(d, lim)}
>>> f["tendons.0.theta"].value, f["tendons.0.theta"].upper, f["tendons.0.theta"].unit
(90.0, 360.0, '°')
>>> round(apply_changes(d, {"tendons.0.theta": "120"}, lim).tendons[0].theta, 6)
2.094395
>>> apply_changes(d, {"tendons.0.theta": "400"}, lim)
Traceback (most recent call last):
...
cyclopt.view.fields.FieldError: tendons.0.theta: θ1 = 400 ° is outside its bounds [0, 360] °
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping

from ..design import Design, DesignError

__all__ = ["Field", "FieldError", "Limits", "fields_of", "apply_changes", "MAX_TENDONS"]

#: The most tendons the view adds (Design allows 64; nobody drags 64 points).
MAX_TENDONS = 12
_TENSION_MAX = 1000.0  # N, Design's plausibility limit


class FieldError(ValueError):
    """A field's input is refused: ``key`` names the field, the message says why (and the bound)."""

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"{key}: {message}")


@dataclass(frozen=True)
class Limits:
    """The box every field is kept in (SI units: m, rad, N).

    Attributes
    ----------
    feed_x : (2,) float
        m, the feeding points' band (the manufacturing rules' printable band in a study's space).
    attach_max : float
        m, the largest attachment distance p the space allows.
    tool_length : (2,) float
        m.
    bend_angle : float
        rad, |ξ_y|, |ξ_z| ≤ this.
    min_distal_length : float
        m, the bend at least this far before the tip.
    n_tendons : (2,) int
    """

    feed_x: tuple[float, float]
    attach_max: float
    tool_length: tuple[float, float]
    bend_angle: float
    min_distal_length: float
    n_tendons: tuple[int, int] = (6, MAX_TENDONS)

    @classmethod
    def from_space(cls, space, *, n_max: int | None = None) -> "Limits":
        """The limits of a :class:`~cyclopt.problem.DesignSpace` (its feeding band, tool limits, bend angle)."""
        table = {p.name: p for p in space.parameters}
        feeds = [p for name, p in table.items() if name.startswith("x_")]
        lo = min(p.lower for p in feeds)
        hi = max(p.upper for p in feeds)
        return cls(feed_x=(lo, hi), attach_max=float(space.tool_length[1]), tool_length=tuple(space.tool_length),
                   bend_angle=float(space.bend_angle), min_distal_length=float(space.min_distal_length),
                   n_tendons=(6, max(space.n_tendons, n_max or MAX_TENDONS)))

    @classmethod
    def from_space_of(cls, design: Design) -> "Limits":
        """The limits of the space that holds ``design`` (:meth:`DesignSpace.for_design`)."""
        from ..problem import DesignSpace

        return cls.from_space(DesignSpace.for_design(design))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Field:
    """One editable number: ``key``, ``label``, ``unit``, ``value`` and ``[lower, upper]`` in that unit
    (``value`` None: not set, e.g. a straight tool's bend); ``integer`` for the tendon count."""

    key: str
    label: str
    unit: str
    value: float | None
    lower: float
    upper: float
    group: str
    integer: bool = False
    optional: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _deg(v: float) -> float:
    return math.degrees(v)


def _attach_limit(design: Design, lim: Limits) -> float:
    tool = design.tool
    return min(lim.attach_max, tool.length if tool.bend_at is None else tool.bend_at)


def _bounds(design: Design, lim: Limits) -> dict[str, tuple[float, float]]:
    """Per field kind, ``(lower, upper)`` in display units for ``design``."""
    tool = design.tool
    p_max = float(design.attach.max())
    tl_lo = max(lim.tool_length[0], p_max, (tool.bend_at or 0.0) + lim.min_distal_length)
    bend_lo = p_max
    bend_hi = tool.length - lim.min_distal_length
    return {
        "theta": (0.0, 360.0),
        "feed_x": (lim.feed_x[0] * 1e3, lim.feed_x[1] * 1e3),
        "attach": (0.0, _attach_limit(design, lim) * 1e3),
        "tool.length": (tl_lo * 1e3, lim.tool_length[1] * 1e3),
        "tool.bend_at": (bend_lo * 1e3, bend_hi * 1e3),
        "tool.bend_y": (-_deg(lim.bend_angle), _deg(lim.bend_angle)),
        "tool.bend_z": (-_deg(lim.bend_angle), _deg(lim.bend_angle)),
        "tension.min": (0.0, design.tension.max),
        "tension.max": (design.tension.min, _TENSION_MAX),
        "n_tendons": (float(lim.n_tendons[0]), float(lim.n_tendons[1])),
    }


def fields_of(design: Design, lim: Limits) -> list[Field]:
    """Every editable field of ``design`` with its bounds, tendon by tendon, then tool, tensions, count."""
    b = _bounds(design, lim)
    out = []
    for i, t in enumerate(design.tendons):
        g = f"tendon {i + 1}"
        out.append(Field(f"tendons.{i}.theta", f"θ{i + 1}", "°", round(_deg(t.theta) % 360.0, 9), *b["theta"], g))
        out.append(Field(f"tendons.{i}.feed_x", f"x{i + 1}", "mm", t.feed_x * 1e3, *b["feed_x"], g))
        out.append(Field(f"tendons.{i}.attach", f"p{i + 1}", "mm", t.attach * 1e3, *b["attach"], g))
    tool = design.tool
    out.append(Field("tool.length", "L_tool", "mm", tool.length * 1e3, *b["tool.length"], "tool"))
    out.append(Field("tool.bend_at", "a_L (bend)", "mm", None if tool.bend_at is None else tool.bend_at * 1e3,
                     *b["tool.bend_at"], "tool", optional=True))
    if tool.curved:
        out.append(Field("tool.bend_y", "ξ_y", "°", _deg(tool.bend_y), *b["tool.bend_y"], "tool"))
        out.append(Field("tool.bend_z", "ξ_z", "°", _deg(tool.bend_z), *b["tool.bend_z"], "tool"))
    out.append(Field("tension.min", "t_min", "N", design.tension.min, *b["tension.min"], "tensions"))
    out.append(Field("tension.max", "t_max", "N", design.tension.max, *b["tension.max"], "tensions"))
    out.append(Field("n_tendons", "tendons", "", float(design.n_tendons), *b["n_tendons"], "count", integer=True))
    return out


def _parse(key: str, raw: Any, optional: bool) -> float | None:
    """A number from what was typed (str) or sent (number); text, booleans and non-finite values are refused."""
    if isinstance(raw, bool):
        raise FieldError(key, f"expected a number, got {str(raw).lower()}")
    if raw is None or (isinstance(raw, str) and raw.strip().lower() in ("", "none", "null", "straight")):
        if optional:
            return None
        raise FieldError(key, "a number is needed")
    if isinstance(raw, (int, float)):
        v = float(raw)
    elif isinstance(raw, str):
        try:
            v = float(raw.strip().replace(",", ".") if raw.count(",") == 1 and "." not in raw else raw.strip())
        except ValueError:
            raise FieldError(key, f"expected a number, got {raw.strip()!r}") from None
    else:
        raise FieldError(key, f"expected a number, got {type(raw).__name__}")
    if not math.isfinite(v):
        raise FieldError(key, f"expected a finite number, got {raw!r}")
    return v


def _check(key: str, label: str, unit: str, v: float, lo: float, hi: float) -> None:
    # a hair of slack: a value shown rounded must be accepted back as typed
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    if not lo - tol <= v <= hi + tol:
        u = f" {unit}" if unit else ""
        raise FieldError(key, f"{label} = {v:g}{u} is outside its bounds [{lo:.6g}, {hi:.6g}]{u}")


def _resize(data: dict[str, Any], n: int) -> None:
    """Add tendons (spread between the last ones' angles, at the mean feed and the smallest attachment) or drop the last."""
    tendons = data["tendons"]
    while len(tendons) > n:
        tendons.pop()
    while len(tendons) < n:
        th = sorted(t["theta"] % (2 * math.pi) for t in tendons)
        gaps = [(th[(i + 1) % len(th)] - th[i]) % (2 * math.pi) or 2 * math.pi for i in range(len(th))]
        i = max(range(len(gaps)), key=gaps.__getitem__)  # the middle of the widest angular gap
        theta = (th[i] + gaps[i] / 2) % (2 * math.pi)
        feed = sum(t["feed_x"] for t in tendons) / len(tendons)
        tendons.append({"theta": theta, "feed_x": feed, "attach": min(t["attach"] for t in tendons)})


def apply_changes(design: Design, changes: Mapping[str, Any], lim: Limits) -> Design:
    """``design`` with ``changes`` (field key → typed value, display units) applied, validated.

    Raises
    ------
    FieldError
        A key that is no field, text, a value outside its bounds (the message names them), or a
        design the model refuses (the message is :class:`~cyclopt.design.DesignError`'s).
    """
    fields = {f.key: f for f in fields_of(design, lim)}
    data = design.to_dict()
    b = _bounds(design, lim)
    for key, raw in changes.items():
        if key not in fields:
            raise FieldError(key, f"no such field (fields: tendons.I.theta|feed_x|attach, tool.*, tension.*, "
                                  f"n_tendons; this design has {design.n_tendons} tendons)")
        f = fields[key]
        v = _parse(key, raw, f.optional)
        parts = key.split(".")
        if key == "n_tendons":
            assert v is not None
            if v != round(v):
                raise FieldError(key, f"the tendon count must be a whole number, got {v:g}")
            _check(key, f.label, f.unit, v, f.lower, f.upper)
            _resize(data, int(round(v)))
            continue
        if v is None:  # tool.bend_at cleared: a straight tool
            data["tool"].update(bend_at=None, bend_y=0.0, bend_z=0.0)
            continue
        if parts[0] == "tendons":
            kind = parts[2]
            lo, hi = b[kind]
            if kind == "theta":
                v = v % 360.0 if -1e-9 <= v <= 360.0 + 1e-9 else v
            _check(key, f.label, f.unit, v, lo, hi)
            data["tendons"][int(parts[1])][kind] = math.radians(v) if kind == "theta" else v * 1e-3
        else:
            lo, hi = b[key]
            _check(key, f.label, f.unit, v, lo, hi)
            if parts[0] == "tool":
                data["tool"][parts[1]] = math.radians(v) if parts[1] in ("bend_y", "bend_z") else v * 1e-3
            else:
                data["tension"][parts[1]] = v
    try:
        return Design.from_dict(data, source="edit")
    except DesignError as exc:
        key = next(iter(changes), "design")
        raise FieldError(key, str(exc)) from None
