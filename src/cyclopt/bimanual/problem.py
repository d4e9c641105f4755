"""The joint bimanual design problem: one vector for both hands over one scaffold.

:class:`BimanualSpace` joins one :class:`~cyclopt.problem.DesignSpace` per hand
into one design vector: every hand's free parameters, prefixed by the hand
(``left.theta_1`` …), except the shared scaffold parameters (``R_s``, ``L_s``
when free), which appear once. :class:`BimanualProblem` scores it against the
synchronised recording with the tiered objective of
:mod:`cyclopt.problem.objective` (same bands, same value functions):

====  ==========================================  ==========================================
band  condition                                   value
====  ==========================================  ==========================================
1     a geometric constraint of a hand, or the    ``3 + v / (v + 1 cm)``, v the sum of every
      feeding-hole spacing, is violated           hand's violations and the hole deficit
2     admissible; some synchronised sample not    ``1 + ((K − j) + m/2) / (K + 1)``
      covered                                     (:func:`~cyclopt.problem.objective.value_uncovered`)
3     every sample covered                        ``−W / (1 + W)``, W the mean over hands of
                                                  each hand's normalised dexterous workspace
====  ==========================================  ==========================================

A synchronised sample k is *covered* when every hand is feasible there with its
own load (tool inside the scaffold, tension margin ≥ 0, as
:meth:`DesignProblem.coverage <cyclopt.problem.DesignProblem.coverage>`) and
nothing collides (:func:`~cyclopt.bimanual.collisions.check_collisions`). The
miss of an uncovered sample is the larger of the tension miss ``δ / (δ + r)``
of its worst hand (δ the negative margin, r = (t_max − t_min)/2; 1 when
singular or outside) and the collision miss ``c / (c + 1 mm)`` (c its largest
clearance deficit). Collisions make samples uncovered; they do not violate
(they depend on the pose, as coverage does). The workspace of band 3 is each
hand's own (the other hand is not in it).

The problem is a plain picklable callable, so :func:`cyclopt.optim.minimize`
(and its checkpoints and executors) optimise it as they do a
:class:`~cyclopt.problem.DesignProblem`: :func:`optimise_bimanual`.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> opts = ObjectiveOptions(method="numpy", grid_step=0.005, dexterous_yaw=0.0, dexterous_pitch=0.0)
>>> sp = DesignSpace.for_design(d)
>>> probs = {h: DesignProblem(sp, Track(np.zeros(1), (p + [0, s, 0])[None], R[None], np.zeros((1, 3))), opts)
...          for h, s in (("left", 0.01), ("right", -0.01))}
>>> bp = BimanualProblem(BimanualSpace({h: sp for h in probs}), probs)
>>> bp.dim == 2 * sp.dim
True
>>> x = bp.space.from_designs({"left": d, "right": d})
>>> bp.evaluate(x).band   # the two hands' holes coincide
1
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..design import Design, DesignError
from ..feasibility import tension_margin
from ..manufacturing import DEFAULT_RULES
from ..problem.constraints import tool_origins
from ..problem.objective import (
    BAND_COVERED,
    BAND_UNCOVERED,
    BAND_VIOLATED,
    DesignProblem,
    ObjectiveOptions,
    SpaceView,
    value_covered,
    value_uncovered,
    value_violated,
)
from ..problem.space import DesignSpace
from .collisions import CollisionOptions, check_collisions, check_holes
from .design import DEFAULT_INSTRUMENT_RADIUS, DEFAULT_OVERTUBE_RADIUS, BimanualDesign

__all__ = ["SHARED", "COLLISION_SCALE", "BimanualOptions", "BimanualSpace", "BimanualEvaluation",
           "BimanualProblem", "sample_margins", "optimise_bimanual"]

#: Parameters the hands share (the scaffold): once in the joint vector when free.
SHARED = ("R_s", "L_s")
#: m. A clearance deficit of this size counts as half a miss.
COLLISION_SCALE = 1e-3


class BimanualOptions(BaseModel):
    """Options of the joint problem (frozen; unknown keys are errors). SI units.

    Parameters
    ----------
    overtube_radius : float
        m, outer radius of every overtube (:data:`~cyclopt.bimanual.design.DEFAULT_OVERTUBE_RADIUS`).
    instrument_radius : float
        m, radius of the instrument past a curved tool's bend
        (:data:`~cyclopt.bimanual.design.DEFAULT_INSTRUMENT_RADIUS`).
    clearance, tube_clearance, min_hole_spacing : float
        m; see :class:`~cyclopt.bimanual.collisions.CollisionOptions`.

    The collision checks use the hands' kernel choice (``ObjectiveOptions.method``:
    the compiled loop with "numba", the NumPy reference with "numpy").
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    overtube_radius: Annotated[float, Field(gt=0, lt=0.05, allow_inf_nan=False)] = DEFAULT_OVERTUBE_RADIUS
    instrument_radius: Annotated[float, Field(gt=0, lt=0.05, allow_inf_nan=False)] = DEFAULT_INSTRUMENT_RADIUS
    clearance: Annotated[float, Field(ge=0, lt=0.1, allow_inf_nan=False)] = 1e-3
    tube_clearance: Annotated[float, Field(ge=0, lt=0.1, allow_inf_nan=False)] = 0.0
    # the manufacturing rules' spacing (hole diameter + edge distance: 2 mm by default), from one place
    min_hole_spacing: Annotated[float, Field(ge=0, lt=0.1, allow_inf_nan=False)] = DEFAULT_RULES.hole_spacing

    def collision_options(self) -> CollisionOptions:
        return CollisionOptions(clearance=self.clearance, tube_clearance=self.tube_clearance,
                                min_hole_spacing=self.min_hole_spacing)


class BimanualSpace:
    """One design vector for several hands over one scaffold.

    Parameters
    ----------
    spaces : mapping of str to DesignSpace
        One per hand (order kept). Shared parameters (:data:`SHARED`) must be
        defined alike in every space (both fixed at one value, or both free
        with the same bounds).

    Attributes
    ----------
    names : tuple of str
        ``D`` names: ``"<hand>.<parameter>"``, shared ones unprefixed.
    """

    def __init__(self, spaces: Mapping[str, DesignSpace]):
        self.spaces = dict(spaces)
        if not self.spaces:
            raise ValueError("BimanualSpace needs at least one hand")
        first_hand, first = next(iter(self.spaces.items()))
        ref = {p.name: p for p in first.parameters}
        for h, sp in self.spaces.items():
            params = {p.name: p for p in sp.parameters}
            for name in SHARED:
                if params[name] != ref[name]:
                    raise ValueError(f"BimanualSpace: {h}'s {name} ({params[name]}) differs from {first_hand}'s "
                                     f"({ref[name]}): the hands share one scaffold")
        names: list[str] = []
        lower, upper, periodic = [], [], []
        index: dict[str, np.ndarray] = {}
        shared_at: dict[str, int] = {}
        for h, sp in self.spaces.items():
            idx = []
            for k, name in enumerate(sp.names):
                if name in SHARED and name in shared_at:
                    idx.append(shared_at[name])
                    continue
                pos = len(names)
                if name in SHARED:
                    shared_at[name] = pos
                    names.append(name)
                else:
                    names.append(f"{h}.{name}")
                lower.append(sp.lower[k])
                upper.append(sp.upper[k])
                periodic.append(sp.periodic[k])
                idx.append(pos)
            index[h] = np.array(idx, dtype=int)
        self.names = tuple(names)
        self.lower = np.array(lower, float)
        self.upper = np.array(upper, float)
        self.periodic = np.array(periodic, bool)
        self._index = index

    def __eq__(self, other):
        return isinstance(other, BimanualSpace) and self.spaces == other.spaces

    @property
    def hands(self) -> tuple[str, ...]:
        return tuple(self.spaces)

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def bounds_array(self) -> np.ndarray:
        """``(D, 2)``."""
        return np.stack([self.lower, self.upper], axis=1)

    def center(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    def random(self, rng=None, size: int | None = None) -> np.ndarray:
        """Uniform points in the box: ``(D,)`` or ``(size, D)``."""
        rng = np.random.default_rng(rng)
        shape = (self.dim,) if size is None else (size, self.dim)
        return self.lower + rng.random(shape) * (self.upper - self.lower)

    def split(self, x) -> dict[str, np.ndarray]:
        """The joint vector ``(D,)`` as one vector per hand (hand → ``(D_h,)``)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dim,):
            raise ValueError(f"bimanual design vector must have shape ({self.dim},) for {self.names}, got {x.shape}")
        return {h: x[idx] for h, idx in self._index.items()}

    def join(self, parts: Mapping[str, np.ndarray]) -> np.ndarray:
        """Per-hand vectors → the joint vector ``(D,)``; shared entries must agree."""
        x = np.full(self.dim, np.nan)
        for h, idx in self._index.items():
            v = np.asarray(parts[h], float)
            clash = ~np.isnan(x[idx]) & (x[idx] != v)
            if np.any(clash):
                bad = [self.names[i] for i in idx[clash]]
                raise ValueError(f"BimanualSpace.join: {h} disagrees on the shared {bad}")
            x[idx] = v
        return x

    def to_designs(self, x) -> dict[str, Design]:
        """Hand → Design (raises DesignError when a hand is not buildable)."""
        return {h: self.spaces[h].to_design(v) for h, v in self.split(x).items()}

    def to_bimanual(self, x, overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
                    instrument_radius: float = DEFAULT_INSTRUMENT_RADIUS) -> BimanualDesign:
        return BimanualDesign.from_designs(self.to_designs(x), overtube_radius, instrument_radius)

    def from_designs(self, designs: Mapping[str, Design] | BimanualDesign) -> np.ndarray:
        """The joint vector of per-hand designs (each must belong to its hand's space)."""
        if isinstance(designs, BimanualDesign):
            designs = designs.designs()
        return self.join({h: self.spaces[h].from_design(designs[h]) for h in self.spaces})


def sample_margins(design: Design, track, options: ObjectiveOptions) -> np.ndarray:
    """Tension margin (N) of each task sample with its load, ``-inf`` where the tool
    is outside the scaffold or an attachment outside its wall: the per-sample form of
    :meth:`DesignProblem.coverage <cyclopt.problem.DesignProblem.coverage>` (covered: ≥ 0).

    Parameters
    ----------
    design : Design
    track : Track
        N samples.
    options : ObjectiveOptions
        ``coverage_load``, ``weights``, ``method``, ``threads`` are used.

    Returns
    -------
    (N,)
    """
    from ..workspace import inside_scaffold

    P, R = track.positions, track.rotations
    F, T, weights = options.coverage_loads(track)
    ok = inside_scaffold(design, P, R)
    o, d = tool_origins(design, P, R)
    a = o[:, None, 1:] + design.attach[None, :, None] * d[:, None, 1:]
    ok &= np.all(np.einsum("nik,nik->ni", a, a) < design.scaffold.radius ** 2, axis=1)
    m = np.full(P.shape[0], -np.inf)
    if np.any(ok):
        m[ok] = tension_margin(design, P[ok], R[ok], F[ok], T[ok], weights=weights, method=options.method,
                               threads=options.threads)
    return m


@dataclass
class BimanualEvaluation:
    """Value and diagnostics of one joint design vector.

    Attributes
    ----------
    value : float
    band : int
        1 violated, 2 not every synchronised sample covered, 3 all covered.
    violations : dict
        ``"<hand>.<constraint>"`` and ``"holes"``, m.
    total_violation : float
    coverage : float or None
        Fraction of synchronised samples covered (every hand feasible, nothing collides).
    hand_coverage : dict of str to float
        Fraction feasible per hand alone (collisions ignored).
    n_colliding : int or None
        Samples with a collision.
    collision_share : float or None
    miss : float or None
    workspace : float or None
        Mean normalised workspace of the hands (band 3).
    hand_workspace : dict
    times : dict
        s per stage.
    """

    value: float
    band: int
    violations: dict[str, float]
    total_violation: float
    coverage: float | None = None
    hand_coverage: dict[str, float] = field(default_factory=dict)
    n_colliding: int | None = None
    collision_share: float | None = None
    miss: float | None = None
    workspace: float | None = None
    hand_workspace: dict[str, float] = field(default_factory=dict)
    times: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"value": self.value, "band": self.band, "violations": dict(self.violations),
                "total_violation": self.total_violation, "coverage": self.coverage,
                "hand_coverage": dict(self.hand_coverage), "n_colliding": self.n_colliding,
                "collision_share": self.collision_share, "miss": self.miss, "workspace": self.workspace,
                "hand_workspace": dict(self.hand_workspace), "times": dict(self.times)}


class BimanualProblem(SpaceView):
    """The joint design problem over synchronised tracks (see the module docstring).

    A plain picklable callable: ``problem(x)`` with ``x (D,)`` → float, ``X (S, D)`` → ``(S,)``.

    Parameters
    ----------
    space : BimanualSpace
    problems : mapping of str to DesignProblem
        One per hand of ``space``, each with that hand's space, options (loads)
        and track; the tracks synchronised (same times, sample k at one instant).
    options : BimanualOptions, optional
    """

    def __init__(self, space: BimanualSpace, problems: Mapping[str, DesignProblem],
                 options: BimanualOptions | None = None):
        self.space = space
        self.problems = dict(problems)
        self.options = BimanualOptions() if options is None else options
        if set(self.problems) != set(space.hands):
            raise ValueError(f"BimanualProblem: problems for {sorted(self.problems)}, space for {sorted(space.hands)}")
        times = None
        for h, p in self.problems.items():
            if p.space != space.spaces[h]:
                raise ValueError(f"BimanualProblem: problems[{h!r}] has another design space than space.spaces[{h!r}]")
            t = np.asarray(p.track.times)
            if times is None:
                times = t
            elif t.shape != times.shape or not np.allclose(t, times, rtol=0, atol=1e-9):
                raise ValueError(f"BimanualProblem: problems[{h!r}]'s track is not synchronised with the others' "
                                 "(use cyclopt.bimanual.synchronise)")
        self._collision = self.options.collision_options()
        #: Indices of these samples in the recording they were reduced from (set by the builder), or None.
        self.index: np.ndarray | None = None

    # -- the optimiser's view (dim, bounds, periodic, names) comes from SpaceView ----
    @property
    def hands(self) -> tuple[str, ...]:
        return self.space.hands

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.problems.values())).track)

    def __len__(self) -> int:
        return self.n_samples

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return self.evaluate(x).value
        return np.array([e.value for e in self.evaluate(x)])

    def evaluate(self, x, *, full: bool = False):
        """Value and diagnostics of ``x (D,)`` (a list for ``(S, D)``); ``full``: also
        the workspaces of an admissible design outside band 3."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 2:
            if x.shape[1] != self.dim:
                raise ValueError(f"swarm must have shape (S, {self.dim}), got {x.shape}")
            return [self._evaluate_one(row, full) for row in x]
        if x.shape != (self.dim,):
            raise ValueError(f"design vector must have shape ({self.dim},) for {self.names}, got {x.shape}")
        return self._evaluate_one(x, full)

    def evaluate_designs(self, designs: Mapping[str, Design] | BimanualDesign, *, full: bool = True):
        """Evaluate per-hand designs of this space."""
        return self._evaluate_one(self.space.from_designs(designs), full)

    # -- the tiers --------------------------------------------------------------------
    def violations(self, x) -> dict[str, float]:
        """``"<hand>.<constraint>"`` violation amounts (each hand's, on its track) and ``"holes"``, m."""
        parts = self.space.split(x)
        out = {}
        arrays = {}
        for h, p in self.problems.items():
            for k, v in p.violations(parts[h]).items():
                out[f"{h}.{k}"] = v
            arrays[h] = p.space.arrays(parts[h])
        R_s = next(iter(arrays.values()))["R_s"]
        out["holes"] = check_holes(arrays, R_s, self.options.min_hole_spacing)["violation"]
        return out

    def collisions(self, designs: Mapping[str, Design]):
        """:func:`~cyclopt.bimanual.collisions.check_collisions` of per-hand designs over this problem's samples."""
        poses = {h: (p.track.positions, p.track.rotations) for h, p in self.problems.items()}
        method = next(iter(self.problems.values())).options.method
        return check_collisions(designs, poses, self._collision, overtube_radius=self.options.overtube_radius,
                                instrument_radius=self.options.instrument_radius, method=method)

    def covered(self, designs: Mapping[str, Design] | BimanualDesign) -> np.ndarray:
        """``(K,)`` bool: every hand feasible with its load and nothing colliding, per sample."""
        if isinstance(designs, BimanualDesign):
            designs = designs.designs()
        ok = ~self.collisions(designs).collides
        for h, p in self.problems.items():
            ok &= sample_margins(designs[h], p.track, p.options) >= 0.0
        return ok

    def subset(self, index) -> "BimanualProblem":
        """The same problem on the samples ``index`` of every hand's track."""
        return BimanualProblem(self.space, {h: DesignProblem(p.space, p.track.subset(index), p.options)
                                            for h, p in self.problems.items()}, self.options)

    def _evaluate_one(self, x, full) -> BimanualEvaluation:
        t0 = time.perf_counter()
        times = {"constraints": 0.0, "coverage": 0.0, "collisions": 0.0, "workspace": 0.0}
        if not np.all(np.isfinite(x)):
            return BimanualEvaluation(4.0, BAND_VIOLATED, {"bounds": math.inf}, math.inf, times=times)
        violations = self.violations(x)
        total = float(sum(violations.values()))
        designs = None
        if total == 0.0:
            try:
                designs = self.space.to_designs(x)
            except DesignError:  # the same guard as DesignProblem's
                violations["bounds"] = total = math.inf
        t1 = time.perf_counter()
        times["constraints"] = t1 - t0
        if designs is None:
            times["total"] = t1 - t0
            return BimanualEvaluation(value_violated(total), BAND_VIOLATED, violations, total, times=times)
        margins = {h: sample_margins(designs[h], p.track, p.options) for h, p in self.problems.items()}
        t2 = time.perf_counter()
        times["coverage"] = t2 - t1
        col = self.collisions(designs)
        t3 = time.perf_counter()
        times["collisions"] = t3 - t2
        M = np.stack([margins[h] for h in self.hands])  # (H, K)
        worst = M.min(axis=0)
        covered = (worst >= 0.0) & ~col.collides
        K = covered.size
        n_cov = int(covered.sum())
        ev = BimanualEvaluation(0.0, BAND_COVERED, violations, 0.0, coverage=n_cov / K,
                                hand_coverage={h: float(np.mean(margins[h] >= 0)) for h in self.hands},
                                n_colliding=col.n_colliding, collision_share=col.n_colliding / K)
        if n_cov < K:
            ev.band = BAND_UNCOVERED
            unc = ~covered
            r = {h: 0.5 * (designs[h].tension.max - designs[h].tension.min) for h in self.hands}
            q_t = np.zeros(K)
            for i, h in enumerate(self.hands):
                deficit = -M[i]
                with np.errstate(invalid="ignore"):
                    q = np.where(deficit <= 0, 0.0, np.where(np.isfinite(deficit), deficit / (deficit + r[h]), 1.0))
                q_t = np.maximum(q_t, q)
            q_c = col.deficit / (col.deficit + COLLISION_SCALE)
            ev.miss = float(np.mean(np.maximum(q_t, q_c)[unc]))
            ev.value = value_uncovered(K, n_cov, ev.miss)
        if ev.band == BAND_COVERED or full:
            for h, p in self.problems.items():
                ev.hand_workspace[h] = float(p.workspace(designs[h])[1])
            ev.workspace = float(np.mean(list(ev.hand_workspace.values())))
            if ev.band == BAND_COVERED:
                ev.value = value_covered(ev.workspace)
            times["workspace"] = time.perf_counter() - t3
        times["total"] = time.perf_counter() - t0
        ev.times = times
        return ev


def optimise_bimanual(problem: BimanualProblem, initial=None, *, max_evals: int = 2000, rng=None, executor=None,
                      checkpoint=None, resume: bool = False, problem_id: str | None = None,
                      progress: bool | None = None, method: str = "hybrid", **kwargs):
    """Optimise the joint problem with the project's optimiser (checkpoints and executors as for one hand).

    Parameters
    ----------
    problem : BimanualProblem
    initial : sequence of (mapping of hand → Design, or BimanualDesign, or (D,) vector), optional
        Points placed in the first swarm (e.g. the standard pair, the separately
        optimised pair); points outside the space's bounds are clipped, ones that
        do not belong to it (another n or curvature) raise.
    max_evals, rng, executor, checkpoint, resume, problem_id, progress
        As :func:`cyclopt.optim.minimize`.
    method : {"hybrid", "cma-es"}
    **kwargs
        Optimiser options (e.g. ``swarm_size=42``).

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``x`` the best joint vector; ``problem.space.to_bimanual(res.x)`` its design.
    """
    from ..optim import minimize

    init = None
    if initial is not None:
        rows = []
        for item in initial:
            if isinstance(item, (BimanualDesign, Mapping)):
                v = problem.space.from_designs(item)
            else:
                v = np.asarray(item, float)
            rows.append(np.clip(v, problem.space.lower, problem.space.upper))
        init = np.stack(rows) if rows else None
    return minimize(problem, problem.bounds, method=method, rng=rng, max_evals=max_evals, periodic=problem.periodic,
                    initial=init, executor=executor, checkpoint=checkpoint, resume=resume, problem_id=problem_id,
                    progress=progress, **kwargs)
