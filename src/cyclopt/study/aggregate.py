"""Optimising one design to several recordings: the aggregated objective.

A design fitted to one recording may miss the next surgeon's task-space. Given
one :class:`~cyclopt.problem.DesignProblem` per recording (same design space,
same options, each with its own task track), :class:`AggregateProblem` scores a
design vector against all of them at once, with a choice of *aggregation*:

``"pooled"``
    All samples of all recordings pooled into one track; the value is that of the
    pooled :class:`DesignProblem` (long recordings weigh more).
``"worst"``
    Robust: ordered by the coverage of the worst-covered recording.
``"mean-floor"``
    Mean coverage over recordings, but a design whose worst recording is below
    the floor (a fraction of its samples) is penalised below every design that
    meets it.

The tiers (lower is better; the bands of :mod:`cyclopt.problem.objective`)
-------------------------------------------------------------------------
Let ``u_r ∈ [0, 1)`` be recording r's band-2 score, ``value_uncovered(K_r, j_r,
m_r) − 1`` (≈ its uncovered fraction, near misses before far misses; 0 when every
sample of r is covered), ``u_max = max_r u_r``, ``ū = mean_r u_r`` and
``w = (u_max + ε ū) / (1 + ε)`` with ε = 1e-3 (ties on the worst recording are
broken by the mean).

====  =====================================  ===========================================
band  condition                              value
====  =====================================  ===========================================
1     a geometric constraint is violated     ``3 + v / (v + 1 cm)`` ∈ [3, 4]; the
      at some pose of some recording         constraints of the pooled track (every pose)
2     admissible, some sample of some        pooled: ``value_uncovered`` of the pooled
      recording not covered                  samples; worst: ``1 + w``; mean-floor:
                                             ``1 + ū / 2`` if every recording's coverage
                                             ≥ floor, else ``1.5 + w / 2``
3     every sample of every recording        ``−W / (1 + W)``, W the dexterous workspace
      covered                                of the pooled problem (plane at the pooled
                                             centroid, orientations about the pooled mean)
====  =====================================  ===========================================

Bands 1 and 3 are the same for every aggregation; they differ only in how a
design that does not cover everything is ranked. Band 2 stays in [1, 2) in all
three, so a fully covering design always beats a partial one and any admissible
design beats a violating one.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> tracks = [Track(np.zeros(1), (p + dp)[None], R[None], np.zeros((1, 3))) for dp in ([0, 0, 0], [0, 0.001, 0])]
>>> space = DesignSpace.for_design(d)
>>> opts = ObjectiveOptions(method="numpy", grid_step=0.005, dexterous_yaw=0.0, dexterous_pitch=0.0)
>>> agg = AggregateProblem([DesignProblem(space, t, opts) for t in tracks], "worst")
>>> ev = agg.evaluate(space.from_design(d))
>>> ev.band, ev.coverage.tolist()
(3, [1.0, 1.0])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..data.taskspace import Track
from ..design import DesignError
from ..problem.objective import (
    SpaceView,
    BAND_COVERED,
    BAND_UNCOVERED,
    BAND_VIOLATED,
    DesignProblem,
    value_covered,
    value_uncovered,
    value_violated,
)

__all__ = ["AGGREGATIONS", "TIE_WEIGHT", "AggregateEvaluation", "AggregateProblem", "Aggregation", "pool_tracks"]

Aggregation = Literal["pooled", "worst", "mean-floor"]
AGGREGATIONS: tuple[Aggregation, ...] = ("pooled", "worst", "mean-floor")
#: ε: weight of the mean in the "worst" tie-break.
TIE_WEIGHT = 1e-3


def pool_tracks(tracks: Sequence[Track], gap: float = 1.0) -> Track:
    """All samples of ``tracks`` in one track (times shifted so they keep increasing).

    Parameters
    ----------
    tracks : sequence of Track
    gap : float
        s between the end of one track and the start of the next.

    Returns
    -------
    Track
        ``sum(len(t) for t in tracks)`` samples, in the order given.
    """
    tracks = list(tracks)
    if not tracks:
        raise ValueError("pool_tracks needs at least one track")
    times, offset = [], 0.0
    for t in tracks:
        tt = np.asarray(t.times, float)
        if tt.size:
            times.append(tt - tt[0] + offset)
            offset = float(times[-1][-1]) + gap
    return Track(
        times=np.concatenate(times) if times else np.zeros(0),
        positions=np.concatenate([t.positions for t in tracks]),
        rotations=np.concatenate([t.rotations for t in tracks]),
        forces=np.concatenate([t.forces for t in tracks]),
        torques=np.concatenate([t.torques for t in tracks]),
    )


@dataclass
class AggregateEvaluation:
    """Value and per-recording diagnostics of one design vector.

    Attributes
    ----------
    value : float
        The aggregated objective (minimised).
    band : int
        1 violated, 2 some recording not fully covered, 3 all covered.
    aggregation : str
    floor_met : bool or None
        "mean-floor": whether every recording's coverage reaches the floor.
    total_violation : float
        m (constraints of the pooled track).
    coverage : (R,) ndarray or None
        Fraction of each recording's samples covered (band ≥ 2).
    min_margin : (R,) ndarray or None
        N, each recording's smallest tension margin.
    pooled_coverage : float or None
        Fraction of all samples covered.
    workspace : float or None
        Normalised workspace of the pooled problem (band 3).
    """

    value: float
    band: int
    aggregation: str
    floor_met: bool | None = None
    total_violation: float = 0.0
    coverage: np.ndarray | None = None
    min_margin: np.ndarray | None = None
    pooled_coverage: float | None = None
    workspace: float | None = None
    violations: dict[str, float] = field(default_factory=dict)

    @property
    def worst_coverage(self) -> float | None:
        return None if self.coverage is None else float(self.coverage.min())

    @property
    def mean_coverage(self) -> float | None:
        return None if self.coverage is None else float(self.coverage.mean())


class AggregateProblem(SpaceView):
    """One design scored against several recordings (see the module docstring for the tiers).

    A plain picklable callable like :class:`~cyclopt.problem.DesignProblem`:
    ``problem(x)`` with ``x (D,)`` → float, with a swarm ``X (S, D)`` → ``(S,)``.

    Parameters
    ----------
    problems : list of DesignProblem
        One per recording, all with the same design space and options (use
        reduced tracks: every sample is evaluated at every call).
    aggregation : {"pooled", "worst", "mean-floor"}
    floor : float
        "mean-floor": the least fraction (0-1) of each recording's samples a
        design must cover not to be penalised. Ignored by the others.
    tie_weight : float
        ε of the module docstring: weight of the mean in ``w`` (0: the worst alone).

    Attributes
    ----------
    pooled : DesignProblem
        The problem on all samples pooled (constraints, workspace, and the "pooled" value).
    bounds : (D, 2)
    periodic : (D,) bool
    """

    def __init__(self, problems: Sequence[DesignProblem], aggregation: Aggregation = "worst", floor: float = 0.8,
                 *, tie_weight: float = TIE_WEIGHT):
        problems = list(problems)
        if not problems:
            raise ValueError("AggregateProblem needs at least one DesignProblem")
        if aggregation not in AGGREGATIONS:
            raise ValueError(f"aggregation must be one of {AGGREGATIONS}, got {aggregation!r}")
        if not 0.0 <= float(floor) <= 1.0:
            raise ValueError(f"floor is a fraction of samples in [0, 1], got {floor!r}")
        space, options = problems[0].space, problems[0].options
        for i, p in enumerate(problems[1:], 1):
            if p.space != space:
                raise ValueError(f"problems[{i}] has another design space than problems[0]")
            if p.options != options:
                raise ValueError(f"problems[{i}] has other objective options than problems[0]")
        self.problems = problems
        self.aggregation = aggregation
        self.floor = float(floor)
        if not 0.0 <= float(tie_weight) <= 1.0:
            raise ValueError(f"tie_weight must be in [0, 1], got {tie_weight!r}")
        self.tie_weight = float(tie_weight)
        self.space = space
        self.options = options
        self.pooled = DesignProblem(space, pool_tracks([p.track for p in problems]), options)

    # -- the optimiser's view ----------------------------------------------------------
    @property
    def n_recordings(self) -> int:
        return len(self.problems)

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return self._value(x)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"swarm must have shape (S, {self.dim}), got {x.shape}")
        return np.array([self._value(row) for row in x])

    def _value(self, x) -> float:
        if self.aggregation == "pooled":
            return float(self.pooled(x))  # identical to the pooled DesignProblem, and cheapest
        return self.evaluate(x, diagnostics=False).value

    # -- the tiers -----------------------------------------------------------------------
    def evaluate(self, x, *, diagnostics: bool = True):
        """Value and per-recording diagnostics of ``x (D,)`` (or a list for ``(S, D)``).

        ``diagnostics=True`` (default) also fills the per-recording coverage of
        designs in band 3 and the pooled coverage.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim == 2:
            return [self.evaluate(row, diagnostics=diagnostics) for row in x]
        if x.shape != (self.dim,):
            raise ValueError(f"design vector must have shape ({self.dim},) for {self.names}, got {x.shape}")
        agg = self.aggregation
        if not np.all(np.isfinite(x)):
            return AggregateEvaluation(4.0, BAND_VIOLATED, agg, total_violation=math.inf)
        violations = self.pooled.violations(x)
        total = float(sum(violations.values()))
        design = None
        if total == 0.0:
            try:
                design = self.space.to_design(x)
            except DesignError:  # the same guard as DesignProblem: shows up as a worst-band value
                violations["bounds"] = total = math.inf
        if design is None:
            return AggregateEvaluation(value_violated(total), BAND_VIOLATED, agg, total_violation=total,
                                       violations=violations)
        cov = np.empty(self.n_recordings)
        margin = np.empty(self.n_recordings)
        u = np.zeros(self.n_recordings)
        n_cov_total = 0
        for r, p in enumerate(self.problems):
            c, m, miss, n_cov = p.coverage(design)
            cov[r], margin[r] = c, m
            n_cov_total += n_cov
            K = len(p.track)
            if n_cov < K:
                u[r] = value_uncovered(K, n_cov, miss) - 1.0
        K_total = sum(len(p.track) for p in self.problems)
        ev = AggregateEvaluation(0.0, BAND_COVERED, agg, total_violation=0.0, coverage=cov, min_margin=margin,
                                 pooled_coverage=n_cov_total / K_total, violations=violations)
        if agg == "mean-floor":
            ev.floor_met = bool(cov.min() >= self.floor - 1e-12)
        if n_cov_total == K_total:
            _, ev.workspace = self.pooled.workspace(design)
            ev.value = value_covered(ev.workspace)
            return ev
        ev.band = BAND_UNCOVERED
        w = (u.max() + self.tie_weight * u.mean()) / (1.0 + self.tie_weight)
        if agg == "pooled":
            ev.value = float(self.pooled.evaluate(x).value)
        elif agg == "worst":
            ev.value = 1.0 + float(w)
        elif ev.floor_met:
            ev.value = 1.0 + 0.5 * float(u.mean())
        else:
            ev.value = 1.5 + 0.5 * float(w)
        return ev

    def coverages(self, design) -> np.ndarray:
        """``(R,)`` fraction of each recording's samples covered by a :class:`~cyclopt.Design`."""
        return np.array([p.coverage(design)[0] for p in self.problems])
