"""The design space: which numbers an optimiser varies, their bounds, and the
map between a design vector ``x`` and a :class:`~cyclopt.design.Design`.

The seed's vector (§IV-D.1, MODEL.md) for n = 6 and a straight tool is
θ_1..6, p_1..6, x_front (feeding x of tendons 1-3), x_back (tendons 4-6),
L_tool: 15 numbers. Each tendon beyond six adds (θ_i, p_i, x_i); a curved
tool adds (ξ_y, ξ_z, a_L): ``15 + 3(n − 6) + 3c`` numbers. Single curvature
fixes ξ_z = 0, so its free vector is one shorter.

A user can fix any parameter (``fixed={"L_tool": 0.1}``) or free the extra
ones the seed keeps fixed (``free=("R_s",)`` the scaffold radius,
``free=("L_s",)`` its length, ``feed="per_tendon"`` for x_1..x_6 instead of
x_front / x_back); the vector's length follows.

Examples
--------
>>> space = DesignSpace(n_tendons=6, curvature="double")
>>> space.dim, space.names[:2], space.names[-3:]
(18, ('theta_1', 'theta_2'), ('xi_y', 'xi_z', 'a_L'))
>>> import numpy as np
>>> x = space.from_design(space.to_design(space.center()))
>>> bool(np.array_equal(x, space.center()))
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from ..design import Design
from ..manufacturing import DEFAULT_RULES, ManufacturingRules

__all__ = ["DesignSpace", "Parameter", "EXTRA_PARAMETERS"]

_TWO_PI = 2.0 * math.pi
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]

#: Parameters the seed keeps fixed that a user may free with ``free=(...)``.
EXTRA_PARAMETERS = ("R_s", "L_s")


@dataclass(frozen=True)
class Parameter:
    """One scalar of the design: ``name``, box ``[lower, upper]`` (SI), whether it
    is an angle with period 2π, and, if fixed, its ``value``."""

    name: str
    lower: float
    upper: float
    periodic: bool = False
    value: float | None = None  # not None: fixed at this value, not in the vector

    @property
    def free(self) -> bool:
        return self.value is None


class DesignSpace(BaseModel):
    """Which design parameters are free, and their bounds (frozen configuration).

    Parameters
    ----------
    n_tendons : int, ≥ 6
    curvature : {"straight", "single", "double"}
        Straight tool (c = 0); a curved tool with one bend (c = 1) whose
        ξ_z is fixed at 0 ("single") or free ("double").
    bowel_diameter : float
        m. The scaffold radius R_s is half of it unless ``scaffold_radius`` is
        given; free R_s is bounded by ``[0.5, 1] × bowel_diameter / 2``.
    scaffold_radius, scaffold_length : float
        m. Values of R_s and L_s when they are not free.
    tool_length : (2,) float
        m. Tool limits for L_tool; p_i and a_L are bounded by its upper end.
    bend_angle : float
        rad. Tool limit |ξ_y|, |ξ_z| ≤ bend_angle.
    min_distal_length : float
        m. The bend must lie at least this far before the tip: a_L ≤ L_tool − this.
    tension : (2,) float
        Tension limits (t_min, t_max), N, written into every design.
    feed : {"shared", "per_tendon"}
        "shared" is the seed's x_front / x_back; "per_tendon" frees x_1..x_6.
    attach : {"per_tendon", "shared"}
        "per_tendon" is the seed's p_1..p_6; "shared" has one attachment point per
        triad, as in the standard configuration: p_front (tendons 1-3) and p_back
        (4-6). Tendons 7.. always have their own p_i.
    printable : ManufacturingRules or None
        The manufacturing rules whose printable band bounds every feeding x:
        ``[edge_margin, L_s − edge_margin]`` (:mod:`cyclopt.manufacturing`; 6.58 mm
        from either end by default), so every design of the space has its holes'
        edges inside the tube. None: the seed's ``[0, L_s]``. With ``L_s`` free the
        band's distal end is taken from L_s's upper bound.
    free : tuple of str
        Extra parameters to free, from :data:`EXTRA_PARAMETERS` ("R_s", "L_s").
    fixed : dict
        Parameter name → value (SI): removed from the vector, held at value.
    bounds : dict
        Parameter name → (lower, upper), SI, replacing the derived bounds.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_tendons: Annotated[int, Field(ge=6)] = 6
    curvature: Literal["straight", "single", "double"] = "straight"
    bowel_diameter: Annotated[float, Field(gt=0, le=1.0, allow_inf_nan=False)] = 0.07
    scaffold_radius: Annotated[float, Field(gt=0, le=1.0, allow_inf_nan=False)] | None = None
    scaffold_length: Annotated[float, Field(gt=0, le=1.0, allow_inf_nan=False)] = 0.10
    tool_length: tuple[FiniteFloat, FiniteFloat] = (0.04, 0.16)
    bend_angle: Annotated[float, Field(gt=0, le=math.pi, allow_inf_nan=False)] = math.radians(60.0)
    min_distal_length: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.001
    tension: tuple[FiniteFloat, FiniteFloat] = (1.0, 60.0)
    feed: Literal["shared", "per_tendon"] = "shared"
    attach: Literal["per_tendon", "shared"] = "per_tendon"
    printable: ManufacturingRules | None = DEFAULT_RULES
    free: tuple[str, ...] = ()
    fixed: dict[str, FiniteFloat] = {}
    bounds: dict[str, tuple[FiniteFloat, FiniteFloat]] = {}

    _table: tuple[Parameter, ...] = PrivateAttr()
    _free_index: np.ndarray = PrivateAttr()
    _index: dict = PrivateAttr()

    @model_validator(mode="after")
    def _check(self):
        lo, hi = self.tool_length
        if not 0 < lo < hi <= 1.0:
            raise ValueError(f"tool_length = {self.tool_length!r} m must satisfy 0 < lower < upper ≤ 1")
        if not 0 <= self.tension[0] < self.tension[1]:
            raise ValueError(f"tension = {self.tension!r} N must satisfy 0 ≤ t_min < t_max")
        for name in self.free:
            if name not in EXTRA_PARAMETERS:
                raise ValueError(f"free: unknown extra parameter {name!r}; choose from {EXTRA_PARAMETERS}")
        table = self._build_table()
        names = [p.name for p in table]
        for field, keys in (("fixed", self.fixed), ("bounds", self.bounds)):
            for key in keys:
                if key not in names:
                    raise ValueError(f"{field}: unknown parameter {key!r}; this space has {names}")
        if self.curvature == "single" and "xi_z" in self.bounds:
            raise ValueError("bounds: xi_z is fixed at 0 by single curvature")
        for key, (a, b) in self.bounds.items():
            if not a < b:
                raise ValueError(f"bounds[{key!r}] = ({a!r}, {b!r}) must have lower < upper")
        self._table = table
        self._free_index = np.array([i for i, p in enumerate(table) if p.free], dtype=int)
        self._index = {p.name: i for i, p in enumerate(table)}
        return self

    # -- the parameter table -------------------------------------------------
    def _build_table(self) -> tuple[Parameter, ...]:
        n = self.n_tendons
        R_bowel = self.bowel_diameter / 2.0
        R_s = R_bowel if self.scaffold_radius is None else self.scaffold_radius
        L_s = self.scaffold_length
        L_lo, L_hi = self.tool_length
        ang = self.bend_angle
        if "L_s" in self.free:
            x_hi = self.bounds.get("L_s", (0.5 * L_s, 1.5 * L_s))[1]
        else:
            x_hi = L_s
        x_lo = 0.0
        if self.printable is not None:
            x_lo, x_hi = self.printable.feed_band(x_hi)
        rows: list[Parameter] = []
        add = rows.append
        for i in range(1, 7):
            add(Parameter(f"theta_{i}", 0.0, _TWO_PI, periodic=True))
        if self.attach == "shared":
            add(Parameter("p_front", 0.0, L_hi))
            add(Parameter("p_back", 0.0, L_hi))
        else:
            for i in range(1, 7):
                add(Parameter(f"p_{i}", 0.0, L_hi))
        if self.feed == "shared":
            add(Parameter("x_front", x_lo, x_hi))
            add(Parameter("x_back", x_lo, x_hi))
        else:
            for i in range(1, 7):
                add(Parameter(f"x_{i}", x_lo, x_hi))
        add(Parameter("L_tool", L_lo, L_hi))
        for i in range(7, n + 1):
            add(Parameter(f"theta_{i}", 0.0, _TWO_PI, periodic=True))
            add(Parameter(f"p_{i}", 0.0, L_hi))
            add(Parameter(f"x_{i}", x_lo, x_hi))
        if self.curvature != "straight":
            add(Parameter("xi_y", -ang, ang))
            add(Parameter("xi_z", -ang, ang, value=0.0 if self.curvature == "single" else None))
            add(Parameter("a_L", 0.0, L_hi))
        add(Parameter("R_s", 0.5 * R_bowel, R_bowel, value=None if "R_s" in self.free else R_s))
        add(Parameter("L_s", 0.5 * L_s, 1.5 * L_s, value=None if "L_s" in self.free else L_s))
        out = []
        for p in rows:
            lower, upper = self.bounds.get(p.name, (p.lower, p.upper))
            value = self.fixed.get(p.name, p.value)
            out.append(Parameter(p.name, float(lower), float(upper), p.periodic, value))
        return tuple(out)

    # -- public views ----------------------------------------------------------
    @property
    def attach_names(self) -> tuple[str, ...]:
        """The parameter that holds each tendon's attachment point ``p``, tendon by tendon (n,)."""
        six = ("p_front",) * 3 + ("p_back",) * 3 if self.attach == "shared" else tuple(f"p_{i}" for i in range(1, 7))
        return six + tuple(f"p_{i}" for i in range(7, self.n_tendons + 1))

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        """Every parameter of the design, free and fixed, in the vector's order."""
        return self._table

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the free parameters, in the vector's order."""
        return tuple(self._table[i].name for i in self._free_index)

    @property
    def dim(self) -> int:
        """Length D of the design vector."""
        return int(self._free_index.size)

    @property
    def seed_dim(self) -> int:
        """The seed's vector length ``15 + 3(n − 6) + 3c`` (before any fixing)."""
        return 15 + 3 * (self.n_tendons - 6) + (3 if self.curvature != "straight" else 0)

    @property
    def lower(self) -> np.ndarray:
        """``(D,)`` lower bounds, SI."""
        return np.array([self._table[i].lower for i in self._free_index])

    @property
    def upper(self) -> np.ndarray:
        """``(D,)`` upper bounds, SI. For a periodic θ the upper bound 2π is the same angle as 0."""
        return np.array([self._table[i].upper for i in self._free_index])

    @property
    def bounds_array(self) -> np.ndarray:
        """``(D, 2)`` bounds, the form scipy.optimize and the optimiser take."""
        return np.stack([self.lower, self.upper], axis=1)

    @property
    def periodic(self) -> np.ndarray:
        """``(D,)`` bool: True for angles with period 2π (θ_i). An optimiser
        should wrap these instead of clipping them (no boundary at 0 / 2π)."""
        return np.array([self._table[i].periodic for i in self._free_index], dtype=bool)

    @property
    def curved(self) -> bool:
        return self.curvature != "straight"

    def index(self, name: str) -> int:
        """Position of free parameter ``name`` in the vector."""
        names = self.names
        if name not in names:
            raise KeyError(f"{name!r} is not a free parameter; free: {names}")
        return names.index(name)

    def center(self) -> np.ndarray:
        """``(D,)`` the middle of the box."""
        return 0.5 * (self.lower + self.upper)

    def random(self, rng=None, size: int | None = None) -> np.ndarray:
        """Uniform points in the box: ``(D,)`` or ``(size, D)``. ``rng``: seed or Generator."""
        rng = np.random.default_rng(rng)
        shape = (self.dim,) if size is None else (size, self.dim)
        return self.lower + rng.random(shape) * (self.upper - self.lower)

    def wrap(self, x) -> np.ndarray:
        """Periodic entries of ``x (..., D)`` wrapped into [0, 2π)."""
        x = np.array(x, dtype=float, copy=True)
        per = self.periodic
        x[..., per] = np.mod(x[..., per], _TWO_PI)
        return x

    # -- vector ↔ values ↔ design -------------------------------------------------
    def _check_x(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dim,):
            raise ValueError(f"design vector must have shape ({self.dim},) for parameters {self.names}, got {x.shape}")
        return x

    def values(self, x) -> dict[str, float]:
        """All parameter values (free from ``x``, θ wrapped into [0, 2π); fixed
        from the space), name → float, SI."""
        x = self._check_x(x)
        out = {}
        k = 0
        for p in self._table:
            if p.free:
                v = float(x[k])
                k += 1
                if p.periodic:
                    v = float(np.mod(v, _TWO_PI))
            else:
                assert p.value is not None  # a fixed parameter has its value
                v = float(p.value)
            out[p.name] = v
        return out

    def arrays(self, x) -> dict:
        """The design's numbers as arrays, without validation: ``theta, feed_x,
        attach : (n,)``, ``R_s, L_s, L_tool`` and, curved, ``bend_at, xi_y, xi_z``
        (None for a straight tool). The constraints use this form, so they can
        measure how far an x is from a buildable design."""
        v = self.values(x)
        n = self.n_tendons
        theta = np.array([v[f"theta_{i}"] for i in range(1, n + 1)])
        attach = np.array([v[name] for name in self.attach_names])
        if self.feed == "shared":
            feed6 = [v["x_front"]] * 3 + [v["x_back"]] * 3
        else:
            feed6 = [v[f"x_{i}"] for i in range(1, 7)]
        feed_x = np.array(feed6 + [v[f"x_{i}"] for i in range(7, n + 1)])
        return {
            "theta": theta,
            "feed_x": feed_x,
            "attach": attach,
            "R_s": v["R_s"],
            "L_s": v["L_s"],
            "L_tool": v["L_tool"],
            "bend_at": v["a_L"] if self.curved else None,
            "xi_y": v["xi_y"] if self.curved else 0.0,
            "xi_z": v["xi_z"] if self.curved else 0.0,
        }

    def to_design(self, x) -> Design:
        """The design of vector ``x (D,)``; θ wrapped into [0, 2π).

        Raises
        ------
        DesignError
            When ``x`` is not a buildable design (e.g. an attachment beyond the
            bend); :func:`cyclopt.problem.check_constraints` measures by how much.
        """
        a = self.arrays(x)
        tendons = [
            {"theta": float(t), "feed_x": float(f), "attach": float(p)}
            for t, f, p in zip(a["theta"], a["feed_x"], a["attach"])
        ]
        tool = {"length": a["L_tool"], "bend_at": a["bend_at"],
                "bend_y": a["xi_y"] if self.curved else 0.0, "bend_z": a["xi_z"] if self.curved else 0.0}
        return Design.from_dict(
            {
                "scaffold": {"radius": a["R_s"], "length": a["L_s"]},
                "tendons": tendons,
                "tool": tool,
                "tension": {"min": self.tension[0], "max": self.tension[1]},
            },
            source="design vector",
        )

    def from_design(self, design: Design) -> np.ndarray:
        """The vector ``(D,)`` of ``design``; θ wrapped into [0, 2π).

        Exact inverse of :meth:`to_design` for designs with θ in [0, 2π).

        Raises
        ------
        ValueError
            If the design does not belong to this space: wrong number of tendons,
            straight vs curved, a fixed parameter with another value, or tendons
            1-3 (4-6) that do not share a feeding x under ``feed="shared"``.
        """
        n = self.n_tendons
        if design.n_tendons != n:
            raise ValueError(f"design has {design.n_tendons} tendons, this space has {n}")
        if design.tool.curved != self.curved:
            raise ValueError(f"design's tool is {'curved' if design.tool.curved else 'straight'}, "
                             f"this space's curvature is {self.curvature!r}")
        th = np.mod(design.theta, _TWO_PI)
        v: dict[str, float] = {}
        for i in range(n):
            v[f"theta_{i + 1}"] = float(th[i])
        for i, name in enumerate(self.attach_names):
            if v.setdefault(name, float(design.attach[i])) != float(design.attach[i]):
                raise ValueError(f"tendon {i + 1} is attached at {design.attach[i]!r} m, not at {name} = {v[name]!r} m "
                                 f"as its triad; {name} needs them shared (use attach='per_tendon')")
        fx = design.feed_x
        if self.feed == "shared":
            for lo, name in ((0, "x_front"), (3, "x_back")):
                if not np.all(fx[lo:lo + 3] == fx[lo]):
                    raise ValueError(
                        f"tendons {lo + 1}-{lo + 3} feed at different x {fx[lo:lo + 3].tolist()} m; "
                        f"{name} needs them shared (use feed='per_tendon')"
                    )
                v[name] = float(fx[lo])
        else:
            for i in range(6):
                v[f"x_{i + 1}"] = float(fx[i])
        for i in range(6, n):
            v[f"x_{i + 1}"] = float(fx[i])
        v["L_tool"] = design.tool.length
        if self.curved:
            assert design.tool.bend_at is not None  # curved: Design validates bend_at
            v["xi_y"], v["xi_z"], v["a_L"] = design.tool.bend_y, design.tool.bend_z, design.tool.bend_at
        v["R_s"], v["L_s"] = design.scaffold.radius, design.scaffold.length
        x = []
        for p in self._table:
            if p.free:
                x.append(v[p.name])
            elif v[p.name] != p.value:
                raise ValueError(f"design's {p.name} = {v[p.name]!r} differs from this space's fixed value {p.value!r}")
        if (design.tension.min, design.tension.max) != tuple(self.tension):
            raise ValueError(f"design's tension limits ({design.tension.min}, {design.tension.max}) N differ "
                             f"from this space's {tuple(self.tension)}")
        return np.array(x, dtype=float)

    @classmethod
    def for_design(cls, design: Design, **options) -> "DesignSpace":
        """A space that holds ``design``: same n, curvature ("double" if curved),
        scaffold, tension limits, feeding layout; bounds widened to contain it (a feeding
        x outside the printable band widens that parameter's bounds to hold it; the
        ``holes`` constraint still applies).

        Examples
        --------
        >>> from cyclopt import standard_design
        >>> d = standard_design()
        >>> DesignSpace.for_design(d).to_design(DesignSpace.for_design(d).from_design(d)) == d
        True
        """
        fx = design.feed_x
        shared = bool(np.all(fx[0:3] == fx[0]) and np.all(fx[3:6] == fx[3]))
        kw: dict[str, object] = dict(
            n_tendons=design.n_tendons,
            curvature="double" if design.tool.curved else "straight",
            scaffold_radius=design.scaffold.radius,
            bowel_diameter=max(0.07, 2 * design.scaffold.radius),
            scaffold_length=design.scaffold.length,
            tension=(design.tension.min, design.tension.max),
            feed="shared" if shared else "per_tendon",
        )
        L = design.tool.length
        lo, hi = 0.04, 0.16
        kw["tool_length"] = (min(lo, 0.5 * L), max(hi, L, float(design.attach.max()) + 1e-3))
        if design.tool.curved:
            kw["bend_angle"] = min(math.pi, max(math.radians(60), abs(design.tool.bend_y), abs(design.tool.bend_z)))
        rules = options.get("printable", DEFAULT_RULES)
        if rules is not None:
            L_s = design.scaffold.length
            band = rules.feed_band(L_s) if L_s > 2 * rules.edge_margin else (0.0, L_s)
            names = (["x_front"] * 3 + ["x_back"] * 3 if shared else [f"x_{i}" for i in range(1, 7)]) + \
                [f"x_{i}" for i in range(7, design.n_tendons + 1)]
            wide: dict[str, tuple[float, float]] = {}
            for name, x in zip(names, fx.tolist()):
                if not band[0] <= x <= band[1]:  # a feeding point outside the printable band: widen to hold it
                    lo, hi = wide.get(name, band)
                    wide[name] = (min(lo, x), max(hi, x))
            if wide:
                kw["bounds"] = {**wide, **dict(options.get("bounds", {}))}
        kw.update({k: v for k, v in options.items() if k != "bounds" or "bounds" not in kw})
        return cls(**kw)
