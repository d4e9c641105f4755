"""A bimanual design: one scaffold, one instrument design per hand, the overtube radius.

Both instruments of the CYCLOPS sit in one scaffold; each overtube has its own
tendons, all feeding through the same cylinder. A :class:`BimanualDesign`
holds the shared :class:`~cyclopt.design.Scaffold` once and one
:class:`~cyclopt.design.Design` per hand (each with that scaffold), plus the
radii the collision checks need: the tool is a capsule of the overtube's outer
radius around its axis from o to the bend (to the tip when straight), and past
the bend of a curved tool a capsule of the instrument's radius.

JSON form (SI units, unknown keys are errors)::

    {"scaffold": {"radius": 0.035, "length": 0.10},
     "overtube_radius": 0.002, "instrument_radius": 0.0014,
     "hands": {"left":  {"tendons": [...], "tool": {...}, "tension": {...}},
               "right": {"tendons": [...], "tool": {...}, "tension": {...}}}}

Each hand is a design JSON of MODEL.md without its ``scaffold`` (it is the
shared one). :func:`load_bimanual` also reads a single-instrument design file
unchanged (one hand, named by ``hand``).

Examples
--------
>>> from cyclopt.design import standard_design
>>> bd = BimanualDesign.from_designs({"left": standard_design(), "right": standard_design(x_front=0.08)})
>>> sorted(bd.designs())
['left', 'right']
>>> BimanualDesign.from_json(bd.to_json()) == bd
True
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import _json as strict_json
from .._atomic import atomic_write_text
from ..design import Design, DesignError, Scaffold

__all__ = ["DEFAULT_OVERTUBE_RADIUS", "DEFAULT_INSTRUMENT_RADIUS", "BimanualDesign", "load_bimanual", "save_bimanual"]

#: m. Outer radius of an overtube (4 mm outer diameter). An ASSUMPTION, not a
#: number from the seed: the seed's instruments (a flexible grasper and a
#: diathermy knife) are standard flexible endoscopic instruments that pass a
#: 2.8 mm working channel, so their shafts are under 2.8 mm across; an overtube
#: around one with a ~0.6 mm wall is about 4 mm across. See docs/bimanual.md.
DEFAULT_OVERTUBE_RADIUS = 2.0e-3
#: m. Radius of the instrument past the bend of a curved tool (2.8 mm across:
#: the largest shaft a 2.8 mm working channel passes; an upper bound, an ASSUMPTION).
DEFAULT_INSTRUMENT_RADIUS = 1.4e-3

_KEYS = {"scaffold", "overtube_radius", "instrument_radius", "hands"}


class BimanualDesign:
    """One scaffold and one instrument design per hand (frozen value object).

    Parameters
    ----------
    scaffold : Scaffold
        Shared by every hand.
    hands : mapping of str to Design
        Hand name → its design; every design has ``scaffold``. Order is kept.
    overtube_radius : float
        m, outer radius of every overtube (the tool's capsule up to the bend).
    instrument_radius : float
        m, radius of the instrument past the bend of a curved tool (≤ ``overtube_radius``
        is typical, not required).

    Raises
    ------
    DesignError
        A hand with another scaffold, no hands, or a bad radius (names the hand/field).
    """

    __slots__ = ("_scaffold", "_hands", "_radius", "_r_instrument")
    # Declared for the type checker only (annotations without values do not clash with __slots__).
    _scaffold: Scaffold
    _hands: dict[str, Design]
    _radius: float
    _r_instrument: float

    def __init__(self, scaffold: Scaffold, hands: Mapping[str, Design], overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
                 instrument_radius: float = DEFAULT_INSTRUMENT_RADIUS):
        hands = dict(hands)
        if not hands:
            raise DesignError("bimanual design: hands: at least one hand is needed")
        for name, d in hands.items():
            if not isinstance(name, str) or not name:
                raise DesignError(f"bimanual design: hands: hand names must be non-empty strings, got {name!r}")
            if not isinstance(d, Design):
                raise DesignError(f"bimanual design: hands.{name}: expected a Design, got {type(d).__name__}")
            if d.scaffold != scaffold:
                raise DesignError(f"bimanual design: hands.{name}.scaffold = {d.scaffold.model_dump()} differs from "
                                  f"the shared scaffold {scaffold.model_dump()}: both instruments sit in one scaffold")
        r = float(overtube_radius)
        if not 0.0 < r < scaffold.radius:
            raise DesignError(f"bimanual design: overtube_radius = {overtube_radius!r} m must be positive and "
                              f"smaller than the scaffold radius {scaffold.radius!r} m")
        ri = float(instrument_radius)
        if not 0.0 < ri < scaffold.radius:
            raise DesignError(f"bimanual design: instrument_radius = {instrument_radius!r} m must be positive and "
                              f"smaller than the scaffold radius {scaffold.radius!r} m")
        object.__setattr__(self, "_r_instrument", ri)
        object.__setattr__(self, "_scaffold", scaffold)
        object.__setattr__(self, "_hands", hands)
        object.__setattr__(self, "_radius", r)

    def __setattr__(self, key, value):
        raise AttributeError("BimanualDesign is frozen")

    @classmethod
    def from_designs(cls, designs: Mapping[str, Design], overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
                     instrument_radius: float = DEFAULT_INSTRUMENT_RADIUS):
        """From per-hand designs that share one scaffold (the first hand's)."""
        designs = dict(designs)
        if not designs:
            raise DesignError("bimanual design: hands: at least one hand is needed")
        return cls(next(iter(designs.values())).scaffold, designs, overtube_radius, instrument_radius)

    # -- views -------------------------------------------------------------
    @property
    def scaffold(self) -> Scaffold:
        return self._scaffold

    @property
    def overtube_radius(self) -> float:
        """m."""
        return self._radius

    @property
    def instrument_radius(self) -> float:
        """m, past the bend of a curved tool."""
        return self._r_instrument

    @property
    def hands(self) -> tuple[str, ...]:
        return tuple(self._hands)

    def designs(self) -> dict[str, Design]:
        """Hand name → its :class:`Design` (a new dict; the designs are frozen)."""
        return dict(self._hands)

    def __getitem__(self, hand: str) -> Design:
        try:
            return self._hands[hand]
        except KeyError:
            raise KeyError(f"no hand {hand!r} in the bimanual design; it has {list(self._hands)}") from None

    def __eq__(self, other):
        if not isinstance(other, BimanualDesign):
            return NotImplemented
        return (self._scaffold == other._scaffold and self._radius == other._radius
                and self._r_instrument == other._r_instrument and list(self._hands.items()) == list(other._hands.items()))

    def __hash__(self):
        return hash((self._scaffold.radius, self._scaffold.length, self._radius, tuple(self._hands)))

    def __repr__(self):
        return (f"BimanualDesign(hands={list(self._hands)}, overtube_radius={self._radius!r}, "
                f"instrument_radius={self._r_instrument!r})")

    # -- JSON --------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        hands = {}
        for name, d in self._hands.items():
            h = d.to_dict()
            h.pop("scaffold")
            hands[name] = h
        return {"scaffold": {"radius": self._scaffold.radius, "length": self._scaffold.length},
                "overtube_radius": self._radius, "instrument_radius": self._r_instrument, "hands": hands}

    def to_json(self, indent: int | None = 2) -> str:
        return strict_json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any, source: str = "bimanual design", *, hand: str = "left",
                  overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
                  instrument_radius: float = DEFAULT_INSTRUMENT_RADIUS) -> "BimanualDesign":
        """Validate a parsed bimanual design JSON, or a single-instrument design JSON
        (then one hand named ``hand`` with the radii given); errors name ``source`` and the field.
        Radii missing from a bimanual JSON take the given defaults."""
        if not isinstance(data, dict):
            raise DesignError(f"{source}: invalid design: (top level): expected an object, got {type(data).__name__}")
        if "hands" not in data:
            return cls.from_designs({hand: Design.from_dict(data, source)}, overtube_radius, instrument_radius)
        unknown = sorted(set(data) - _KEYS)
        if unknown:
            raise DesignError(f"{source}: invalid bimanual design:\n  {unknown[0]}: unknown key "
                              f"(a bimanual design has {sorted(_KEYS)})")
        if "scaffold" not in data:
            raise DesignError(f"{source}: invalid bimanual design:\n  scaffold: field required")
        hands = data["hands"]
        if not isinstance(hands, dict) or not hands:
            raise DesignError(f"{source}: invalid bimanual design:\n  hands: expected a non-empty object of hand → design")
        designs = {}
        for name, h in hands.items():
            if not isinstance(h, dict):
                raise DesignError(f"{source}: invalid bimanual design:\n  hands.{name}: expected an object")
            if "scaffold" in h:
                raise DesignError(f"{source}: invalid bimanual design:\n  hands.{name}.scaffold: unknown key "
                                  "(the scaffold is shared: give it once, at the top level)")
            designs[name] = Design.from_dict({**h, "scaffold": data["scaffold"]}, f"{source}: hands.{name}")
        radii = {}
        for key, default in (("overtube_radius", overtube_radius), ("instrument_radius", instrument_radius)):
            r = data.get(key, default)
            if isinstance(r, bool) or not isinstance(r, (int, float)):
                raise DesignError(f"{source}: invalid bimanual design:\n  {key}: must be a number (m), got {r!r}")
            radii[key] = float(r)
        scaffold = next(iter(designs.values())).scaffold
        try:
            return cls(scaffold, designs, **radii)
        except DesignError as exc:
            raise DesignError(f"{source}: {exc}") from None

    @classmethod
    def from_json(cls, text: str, source: str = "bimanual design JSON", **kw) -> "BimanualDesign":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DesignError(f"{source}: line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}") from None
        return cls.from_dict(data, source, **kw)


def load_bimanual(path: str | os.PathLike, *, hand: str = "left", overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
                  instrument_radius: float = DEFAULT_INSTRUMENT_RADIUS) -> BimanualDesign:
    """Read a bimanual design file, or a single-instrument design file (one hand ``hand``).

    Raises
    ------
    DesignError
        Naming the file and the field, e.g. ``b.json: hands.right: tendons[2].attach: ...``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DesignError(f"{path}: cannot read design: {exc.strerror}") from None
    except UnicodeDecodeError as exc:  # a binary file (found by the reliability harness's long profile)
        raise DesignError(f"{path}: not a design JSON file: byte 0x{exc.object[exc.start]:02x} at offset "
                          f"{exc.start} is not UTF-8 text") from None
    return BimanualDesign.from_json(text, source=str(path), hand=hand, overtube_radius=overtube_radius,
                                    instrument_radius=instrument_radius)


def save_bimanual(design: BimanualDesign, path: str | os.PathLike) -> Path:
    """Write the bimanual design JSON atomically."""
    return atomic_write_text(path, design.to_json() + "\n")
