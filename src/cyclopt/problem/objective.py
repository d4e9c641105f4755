"""The tiered objective (minimised) that scores a design vector against a task-space.

After the seed (§IV-D.2, following Bryson et al.): the conditions carry much
larger weight than the measure, so the value lies in a band that says how
far the design got, and within the band it is ordered by a measure:

====  ==========================================  ==============  ===========================
band  condition                                   value range     ordered by (lower is better)
====  ==========================================  ==============  ===========================
1     a geometric constraint is violated          [3, 4]          total violation v (m)
2     admissible, task-space not fully covered    [1, 2)          uncovered samples, then how
                                                                  far they miss (tension margin)
3     admissible and the whole task is covered    (−1, 0]         dexterous workspace W
====  ==========================================  ==============  ===========================

- band 1: ``f = 3 + v / (v + 1 cm)``; ``f = 4`` for a non-finite vector.
- band 2: with K task samples of which j are covered and mean normalised
  miss ``m ∈ [0, 1]`` (for each uncovered sample, ``δ / (δ + r)`` with δ the
  negative tension margin and ``r = (t_max − t_min)/2``; 1 for singular),
  ``f = 1 + ((K − j) + m/2) / (K + 1)``: one more covered sample always beats any
  miss distance (lexicographic order), near misses beat far misses.
- band 3: ``f = −W / (1 + W)`` with W the dexterous workspace normalised by
  the scaffold (cross-section area / (π R_s²), or volume / (π R_s² L_s)).

The bands are a unit apart (gaps (0, 1) and (2, 3) are never used), so the
order between bands survives rounding: a violation of 1e-300 m still scores 3.

Every design in a better band scores lower than every design in a worse one
(tested as a property). See docs/objective.md for the flowchart.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
>>> from cyclopt.data.taskspace import Track
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> track = Track(np.zeros(1), p[None], R[None], np.zeros((1, 3)))
>>> space = DesignSpace.for_design(d)
>>> problem = DesignProblem(space, track, ObjectiveOptions(method="numpy", grid_step=0.005,
...                         dexterous_yaw=0.0, dexterous_pitch=0.0))
>>> problem.evaluate(space.from_design(d)).band
3
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .. import workspace as _ws
from ..design import Design, DesignError
from ..feasibility import tension_margin
from ..rotations import rot_y, rot_z
from ..statics import PointLoad
from .constraints import CONSTRAINTS, check_constraints, hole_deficit, tool_origins
from .robust import RobustOptions, robust_margins, stencil
from .space import DesignSpace

__all__ = [
    "ObjectiveOptions",
    "Evaluation",
    "DesignProblem",
    "BAND_VIOLATED",
    "BAND_UNCOVERED",
    "BAND_COVERED",
    "VIOLATION_SCALE",
    "value_violated",
    "value_uncovered",
    "value_covered",
]

BAND_VIOLATED, BAND_UNCOVERED, BAND_COVERED = 1, 2, 3
#: Whether this process has loaded the fast path's compiled functions (DesignProblem._warm_up).
_WARM = False

#: How many values :meth:`DesignProblem.__call__` remembers (by the vector's bytes).
MEMO_SIZE = 4096
#: m. A total violation of this size puts a design half-way through band 1.
VIOLATION_SCALE = 1e-2


def value_violated(total_violation: float) -> float:
    """Band 1 value: ``3 + v / (v + VIOLATION_SCALE)`` in [3, 4]; 4 for v = inf or NaN."""
    v = float(total_violation)
    if not math.isfinite(v):
        return 4.0
    return 3.0 + v / (v + VIOLATION_SCALE)


def value_uncovered(n_samples: int, n_covered: int, miss: float) -> float:
    """Band 2 value ``1 + ((K − j) + m/2) / (K + 1)`` in [1, 2): lexicographic in
    (uncovered samples K − j, mean normalised miss m ∈ [0, 1]); the half keeps
    one more covered sample strictly better than any miss, even m = 1."""
    return 1.0 + ((n_samples - n_covered) + 0.5 * float(miss)) / (n_samples + 1)


def value_covered(workspace: float) -> float:
    """Band 3 value ``−W / (1 + W)`` in (−1, 0] for the normalised workspace W ≥ 0."""
    w = float(workspace)
    return -w / (1.0 + w)


def coverage_summary(margins: np.ndarray, design: Design,
                     weights: np.ndarray | None = None) -> tuple[float, float, float, int]:
    """``(share covered, min margin, mean normalised miss, n covered)`` from per-sample margins ``(K,)`` N.

    The one definition both evaluation paths use (band 2's miss: ``δ / (δ + r)`` per
    uncovered sample, ``r = (t_max − t_min)/2``, 1 where the margin is not finite).
    With ``weights (K,)`` (integers ≥ 0: the full-task samples each kept sample stands
    for, :func:`cyclopt.data.reduce.representation`) the share, the count and the mean
    miss are weighted: the share then estimates the full task's coverage, and the count is
    in full-task samples (out of ``weights.sum()``).
    """
    m = margins
    covered = m >= 0.0
    if weights is not None:
        w = weights
        n_cov = int(w[covered].sum())
        total = int(w.sum())
        miss = 0.0
        if n_cov < total:
            r = 0.5 * (design.tension.max - design.tension.min)
            deficit = -m[~covered]
            with np.errstate(invalid="ignore"):
                q = np.where(np.isfinite(deficit), deficit / (deficit + r), 1.0)
            miss = float(np.average(q, weights=w[~covered]))
        return n_cov / total, float(m.min()), miss, n_cov
    n_cov = int(covered.sum())
    K = m.size
    miss = 0.0
    if n_cov < K:
        r = 0.5 * (design.tension.max - design.tension.min)
        deficit = -m[~covered]
        with np.errstate(invalid="ignore"):
            q = np.where(np.isfinite(deficit), deficit / (deficit + r), 1.0)
        miss = float(np.mean(q))
    return n_cov / K, float(m.min()), miss, n_cov


class ObjectiveOptions(BaseModel):
    """Options of the objective (frozen; unknown keys are errors). SI units.

    Parameters
    ----------
    coverage_load : {"measured", "zero", "weight"}
        Load of each task sample in the coverage test: its measured tip force
        and torque plus ``weights`` ("measured", the seed's), only ``weights``
        ("weight"), or nothing ("zero").
    weights : tuple of PointLoad
        Loads on the tool's axis that always act (e.g. the right knife's 0.1 N
        on its overtube); used by "measured" and "weight" loads.
    workspace_load : {"weight", "zero", "peak"}
        Load for the dexterous workspace: ``weights`` only, nothing, or the
        task's largest measured tip load (constant) plus ``weights``.
    measure : {"area", "volume"}
        Dexterous workspace measure of band 3: the cross-section area in the
        plane x = ``plane_x`` (a disc grid of the bowel's radius), or the
        volume of the bowel cylinder over the task's x-range ± ``volume_padding``.
    plane_x : float, optional
        m. Default: the x of the task-space centroid.
    grid_step : float
        m. Grid resolution of the workspace term.
    dexterous_yaw, dexterous_pitch, orientation_step : float
        rad. The orientation set: a yaw × pitch grid of ± these ranges about
        the task's mean tip orientation, in this step.
    position_weight : float in [0, 1]
        α: a grid position counts ``(1 − α)·[feasible at every orientation]
        + α·[feasible at some orientation]``; 0 is the dexterous workspace (the
        seed's), 1 the maximal one (reaching a point matters, not how).
    clearance, near : float
        m. Tendon crossing: minimum distance between tendons; ignored part
        of two tendons near a shared attachment (see constraints module).
    origin : {"constraint", "coverage"}
        The tool origin outside the scaffold at a task pose is a constraint
        violation (band 1, the issue's rule, default), or only makes that
        sample uncovered ("coverage", as the workspace module's coverage and
        the standard fit count it).
    volume_padding : float
        m. Region of the volume measure beyond the task's x-range.
    method : {"numba", "numpy"}
        Kernel for coverage and workspace (:func:`cyclopt.feasible`).
    threads : int, optional
        Threads for the numba kernel per evaluation (1 for process pools).
    robust : RobustOptions, optional
        Robust coverage (:mod:`cyclopt.problem.robust`): a sample counts as covered only if
        every pose of its neighbourhood (position ± δ, direction ± ε, load × factor) is reached
        with a tension margin of at least ``margin``. None (default): the nominal coverage.
        Constraints and the workspace term are not changed by it.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    coverage_load: Literal["measured", "zero", "weight"] = "measured"
    weights: tuple[PointLoad, ...] = ()
    workspace_load: Literal["weight", "zero", "peak"] = "weight"
    measure: Literal["area", "volume"] = "area"
    plane_x: Annotated[float, Field(allow_inf_nan=False)] | None = None
    grid_step: Annotated[float, Field(gt=0, lt=0.1)] = 0.002
    dexterous_yaw: Annotated[float, Field(ge=0, le=math.pi / 2)] = math.radians(15)
    dexterous_pitch: Annotated[float, Field(ge=0, le=math.pi / 2)] = math.radians(15)
    orientation_step: Annotated[float, Field(gt=0)] = math.radians(5)
    position_weight: Annotated[float, Field(ge=0, le=1)] = 0.0
    clearance: Annotated[float, Field(ge=0, lt=0.1)] = 1e-3
    near: Annotated[float, Field(ge=0, lt=0.1)] = 5e-3
    origin: Literal["constraint", "coverage"] = "constraint"
    volume_padding: Annotated[float, Field(ge=0, lt=0.5)] = 0.02
    method: Literal["numba", "numpy"] = "numba"
    threads: Annotated[int, Field(ge=1)] | None = None
    robust: RobustOptions | None = None

    # The one rule for which loads apply (issue 26): every coverage and workspace test takes them here.
    def coverage_loads(self, track) -> tuple[np.ndarray, np.ndarray, list[PointLoad] | None]:
        """The load of each sample of ``track`` as the coverage test applies it:
        ``(forces (N, 3), torques (N, 3), weights or None)``. ``coverage_load`` "measured": the
        track's tip loads and the point loads ``weights``; "weight": the point loads only; "zero":
        nothing (no tip load, no weight)."""
        if self.coverage_load == "measured":
            F, T = np.asarray(track.forces, float), np.asarray(track.torques, float)
        else:
            F = np.zeros_like(np.asarray(track.positions, float))
            T = np.zeros_like(F)
        return F, T, self.coverage_weights()

    def coverage_weights(self) -> list[PointLoad] | None:
        """The point loads (``weights``) the coverage test applies: None with ``coverage_load = "zero"``."""
        return list(self.weights) if self.coverage_load != "zero" and self.weights else None

    def workspace_weights(self) -> list[PointLoad] | None:
        """The point loads the dexterous workspace applies: None with ``workspace_load = "zero"``."""
        return list(self.weights) if self.workspace_load != "zero" and self.weights else None


@dataclass
class Evaluation:
    """Value and diagnostics of one design vector.

    Attributes
    ----------
    value : float
        The objective (minimised).
    band : int
        1 constraints violated, 2 task not fully covered, 3 fully covered.
    violations : dict
        Amount per constraint (m; "bounds" mixes m and rad), all zero when admissible.
    total_violation : float
    coverage : float or None
        Fraction of task samples feasible (band ≥ 2); weighted by the problem's
        ``sample_weights`` when it has them (then an estimate of the full task's coverage).
    min_margin : float or None
        N, smallest tension margin over the task samples.
    miss : float or None
        Mean normalised miss of the uncovered samples, in [0, 1] (band 2).
    workspace : float or None
        Normalised workspace W of band 3 (the measure's value / the scaffold's).
    workspace_area : float or None
        m², cross-section area (when measured).
    workspace_volume : float or None
        m³ (when measured).
    times : dict
        Seconds spent in "constraints", "coverage", "workspace" and "total".
    """

    value: float
    band: int
    violations: dict[str, float]
    total_violation: float
    coverage: float | None = None
    min_margin: float | None = None
    miss: float | None = None
    workspace: float | None = None
    workspace_area: float | None = None
    workspace_volume: float | None = None
    times: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (SI units)."""
        return {
            "value": self.value, "band": self.band, "violations": dict(self.violations),
            "total_violation": self.total_violation, "coverage": self.coverage,
            "min_margin": self.min_margin, "miss": self.miss, "workspace": self.workspace,
            "workspace_area": self.workspace_area, "workspace_volume": self.workspace_volume,
            "times": dict(self.times),
        }


class SpaceView:
    """What an optimiser needs of a problem over a design space ``self.space``:
    ``dim``, ``bounds (D, 2)``, ``periodic (D,)`` and the parameter ``names``.

    ``self.space`` is a :class:`DesignSpace`, or anything with the same four
    attributes (``dim``, ``bounds_array``, ``periodic``, ``names``), such as the
    bimanual problem's joint space."""

    space: Any

    @property
    def dim(self) -> int:
        return self.space.dim

    @property
    def bounds(self) -> np.ndarray:
        return self.space.bounds_array

    @property
    def periodic(self) -> np.ndarray:
        return self.space.periodic

    @property
    def names(self) -> tuple[str, ...]:
        return self.space.names


class DesignProblem(SpaceView):
    """The design problem: a design space, a (reduced) task track and the options.

    A plain picklable callable: ``problem(x)`` with ``x (D,)`` → float, with a
    swarm ``X (S, D)`` → ``(S,)`` values. :meth:`evaluate` returns the
    diagnostics as well.

    Parameters
    ----------
    space : DesignSpace
    track : cyclopt.data.taskspace.Track
        The instrument's task samples (tip poses in S with their loads); use a
        reduced task-space: every sample is evaluated at every call.
    options : ObjectiveOptions, optional
    sample_weights : (K,) int, optional
        How many full-task samples each task sample stands for
        (:func:`cyclopt.data.reduce.representation`; integers ≥ 0, not all 0). With
        them the coverage is the weighted share (an estimate of the full task's
        coverage) and band 2 counts uncovered full-task samples, so one more
        represented sample covered still beats any miss distance. A design is in band
        3 when every sample of positive weight is covered. None: every sample counts 1.

    Attributes
    ----------
    bounds : (D, 2)
    periodic : (D,) bool
    names : tuple of str
    """

    def __init__(self, space: DesignSpace, track, options: ObjectiveOptions | None = None, *,
                 sample_weights=None):
        self.space = space
        self.track = track
        self.options = ObjectiveOptions() if options is None else options
        if len(track) == 0:
            raise ValueError("the task track has no samples")
        self.sample_weights = None
        if sample_weights is not None:
            w = np.asarray(sample_weights)
            if w.shape != (len(track),) or not np.issubdtype(w.dtype, np.integer) or np.any(w < 0) or w.sum() == 0:
                raise ValueError(f"sample_weights: expected ({len(track)},) integers >= 0, not all 0; "
                                 f"got shape {w.shape}, dtype {w.dtype}")
            self.sample_weights = np.ascontiguousarray(w, dtype=np.int64)
        #: The count band 2 is out of: the samples, or the full-task samples they stand for.
        self.n_represented = len(track) if self.sample_weights is None else int(self.sample_weights.sum())
        self._prepare()

    # -- set-up: everything that does not depend on the design ----------------------
    def _prepare(self):
        opt = self.options
        tr = self.track
        self._P = np.ascontiguousarray(tr.positions)
        self._R = np.ascontiguousarray(tr.rotations)
        F, T, self._cov_weights = opt.coverage_loads(tr)
        self._F, self._T = np.ascontiguousarray(F), np.ascontiguousarray(T)
        # The poses the coverage term tests: the samples, or each sample's robust stencil
        # (sample-major, so robust_margins folds them back to one margin per sample).
        if opt.robust is None:
            self._stencil = 1
            self._cP, self._cR, self._cF, self._cT = self._P, self._R, self._F, self._T
        else:
            st = stencil(self._P, self._R, self._F, self._T, opt.robust)
            self._stencil = st.size
            self._cP, self._cR, self._cF, self._cT = st.positions, st.rotations, st.forces, st.torques
        self._need = 0.0 if opt.robust is None else float(opt.robust.margin)
        self.reference = _ws.mean_rotation(tr.rotations)
        self.orientations = _ws.orientation_grid(self.reference, opt.dexterous_yaw, opt.dexterous_pitch,
                                                opt.orientation_step)
        if opt.workspace_load == "peak":
            k = int(np.argmax(np.linalg.norm(tr.forces, axis=1)))
            self._ws_F, self._ws_T = tr.forces[k:k + 1].copy(), tr.torques[k:k + 1].copy()
        else:
            self._ws_F, self._ws_T = None, None
        self._ws_weights = opt.workspace_weights()
        self.plane_x = float(tr.positions[:, 0].mean()) if opt.plane_x is None else float(opt.plane_x)
        self.grid_radius = self.space.bowel_diameter / 2.0
        self._plane = np.ascontiguousarray(np.asarray(_ws.plane_grid(self.plane_x, self.grid_radius, opt.grid_step)))
        self._volume = None  # built on first use (it can be large)
        self._memo: dict[bytes, float] = {}
        self._prepare_fast()
        self.reset_times()

    def _prepare_fast(self):
        # What the fast path (see _evaluate_one) needs and that does not depend on the
        # design: bounds, the vector → arrays map, contiguous task arrays, load terms.
        from ..statics import weight_terms
        from ..workspace.evaluate import _wrenches, writable
        from ..workspace.sets import check_orientations

        sp, opt = self.space, self.options
        self._lo, self._hi, self._per = sp.lower, sp.upper, sp.periodic
        table = sp.parameters
        free = [i for i, q in enumerate(table) if q.free]
        self._full0 = np.array([0.0 if q.free else float(q.value) for q in table])
        self._free_pos = np.array(free, dtype=int)
        self._wrap_pos = np.array([i for i in free if table[i].periodic], dtype=int)
        idx = {q.name: i for i, q in enumerate(table)}
        n = sp.n_tendons
        feed6 = ([idx["x_front"]] * 3 + [idx["x_back"]] * 3) if sp.feed == "shared" else [idx[f"x_{i}"] for i in range(1, 7)]
        self._ix_theta = np.array([idx[f"theta_{i}"] for i in range(1, n + 1)], dtype=int)
        self._ix_attach = np.array([idx[name] for name in sp.attach_names], dtype=int)
        self._ix_feed = np.array(feed6 + [idx[f"x_{i}"] for i in range(7, n + 1)], dtype=int)
        self._ix_scalar = {k: idx[k] for k in ("R_s", "L_s", "L_tool", "a_L", "xi_y", "xi_z") if k in idx}
        self._Pw, self._Rw = writable(self._cP), writable(self._cR)
        self._Fw, self._Tw = writable(self._cF), writable(self._cT)
        wf, wm = weight_terms(self._cov_weights)
        self._cov_wf, self._cov_wm = writable(wf), writable(wm)
        self._O = writable(check_orientations(self.orientations))
        W = _wrenches(self._ws_F, self._ws_T, self._ws_weights)
        wf, wm = weight_terms(list(W.weights) or None)
        self._ws_arrays = (writable(W.forces), writable(W.torques), writable(wf), writable(wm))
        if opt.method == "numba":
            self._warm_up()

    def _warm_up(self):
        # Load (or compile, then cache) the fast path's compiled functions here, with the
        # argument types the evaluations use, once per process: the process that builds
        # the problem then writes numba's cache before a process pool's workers need it,
        # instead of every worker compiling them at the same time (fresh clone).
        global _WARM
        if not _WARM:
            from .warm import warm_objective

            warm_objective()
            _WARM = True

    # -- time spent, per term (see cyclopt.problem.timing) -------------------------------
    def reset_times(self) -> None:
        """Zero the accumulated evaluation times (:attr:`times`)."""
        self._times = {"evaluations": 0, "constraints": 0.0, "coverage": 0.0, "workspace": 0.0, "total": 0.0,
                       "memo_hits": 0}

    @property
    def times(self) -> dict:
        """Accumulated over this object's evaluations: ``evaluations`` (count), seconds
        in ``constraints``, ``coverage``, ``workspace`` and ``total``, and ``memo_hits``
        (calls answered from :meth:`__call__`'s memory, not evaluated). A process pool
        evaluates copies: :class:`cyclopt.problem.timing.TimedExecutor` brings theirs back."""
        return dict(self._times)

    def _account(self, times: dict) -> None:
        acc = self._times
        acc["evaluations"] += 1
        for k in ("constraints", "coverage", "workspace", "total"):
            acc[k] += times.get(k, 0.0)

    def _volume_grid(self) -> np.ndarray:
        if self._volume is None:
            opt = self.options
            x_lo = float(self._P[:, 0].min()) - opt.volume_padding
            x_hi = float(self._P[:, 0].max()) + opt.volume_padding
            grid = _ws.cylinder_grid(self.grid_radius, (x_lo, x_hi), opt.grid_step)
            self._volume = np.ascontiguousarray(np.asarray(grid))
        return self._volume

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_volume"] = None  # rebuilt on demand: keep pickles small
        state["_memo"] = {}
        return state

    def __call__(self, x):
        """The objective's value of ``x (D,)`` (or ``(S, D)`` → ``(S,)``).

        The last :data:`MEMO_SIZE` values are remembered by the vector's bytes: a
        swarm's resampling and the pattern search's polls revisit points (3 % of a
        case's evaluations, mostly costly band-3 designs), and the value of a vector
        never changes, so a revisit is answered without evaluating it again.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim != 1:
            return np.array([e.value for e in self.evaluate(x)])
        key = x.tobytes()
        memo = self._memo
        v = memo.get(key)
        if v is None:
            v = self.evaluate(x).value
            if len(memo) >= MEMO_SIZE:
                del memo[next(iter(memo))]  # the oldest
            memo[key] = v
        else:
            self._times["memo_hits"] += 1
        return v

    def evaluate(self, x, *, full: bool = False, reference: bool = False):
        """Value and diagnostics.

        Parameters
        ----------
        x : (D,) or (S, D)
        full : bool
            Also measure the other workspace measure (area and volume both), and
            the workspace of designs outside band 3 when they are admissible.
        reference : bool
            Compute the terms with the public methods (:meth:`violations`,
            :meth:`coverage`, :meth:`workspace`) instead of the fast path; the
            results are the same to the bit (tests check it); for tests and timing.

        Returns
        -------
        Evaluation, or a list of S of them.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim == 2:
            if x.shape[1] != self.dim:
                raise ValueError(f"swarm must have shape (S, {self.dim}), got {x.shape}")
            return [self._evaluate_one(row, full, reference) for row in x]
        if x.shape != (self.dim,):
            raise ValueError(f"design vector must have shape ({self.dim},) for {self.names}, got {x.shape}")
        return self._evaluate_one(x, full, reference)

    def evaluate_design(self, design: Design, *, full: bool = True) -> Evaluation:
        """Evaluate a :class:`Design` of this space."""
        return self._evaluate_one(self.space.from_design(design), full)

    # -- the flowchart -----------------------------------------------------------------
    def _evaluate_one(self, x, full, reference=False) -> Evaluation:
        t0 = time.perf_counter()
        times = {"constraints": 0.0, "coverage": 0.0, "workspace": 0.0}
        if not np.all(np.isfinite(x)):
            v = {name: 0.0 for name in CONSTRAINTS}
            v["bounds"] = math.inf
            times["total"] = time.perf_counter() - t0
            self._account(times)
            return Evaluation(4.0, BAND_VIOLATED, v, math.inf, times=times)
        if reference:
            violations, frame = self.violations(x), None
        else:
            violations, frame = self._fast_violations(x)
        total = float(sum(violations.values()))
        design = None
        if total == 0.0:
            try:
                if reference or frame is None:
                    design = self.space.to_design(x)
                else:
                    design = self._design_of(frame[0])
            except DesignError:
                # Cannot happen when all amounts are zero; kept as a guard so a
                # gap between the constraints and Design's validation shows up
                # as a worst-band value with the reason, not an optimiser crash.
                violations["bounds"] = math.inf
                total = math.inf
        t1 = time.perf_counter()
        times["constraints"] = t1 - t0
        if design is None:
            times["total"] = t1 - t0
            self._account(times)
            return Evaluation(value_violated(total), BAND_VIOLATED, violations, total, times=times)

        if reference:
            coverage, min_margin, miss, n_cov = self.coverage(design)
        else:
            coverage, min_margin, miss, n_cov = self._fast_coverage(design, frame)
        t2 = time.perf_counter()
        times["coverage"] = t2 - t1
        K = self.n_represented
        ev = Evaluation(0.0, BAND_COVERED, violations, 0.0, coverage=coverage, min_margin=min_margin)
        if n_cov < K:
            ev.band = BAND_UNCOVERED
            ev.miss = miss
            ev.value = value_uncovered(K, n_cov, miss)
        if ev.band == BAND_COVERED or full:
            measures = ("area", "volume") if full else (self.options.measure,)
            for m in measures:
                size, norm = self.workspace(design, m) if reference else self._fast_workspace(design, m, frame)
                if m == "area":
                    ev.workspace_area = size
                else:
                    ev.workspace_volume = size
                if m == self.options.measure:
                    ev.workspace = norm
            if ev.band == BAND_COVERED:
                assert ev.workspace is not None  # set just above for the objective's measure
                ev.value = value_covered(ev.workspace)
            times["workspace"] = time.perf_counter() - t2
        times["total"] = time.perf_counter() - t0
        ev.times = times
        self._account(times)
        return ev

    # -- the fast path: the same numbers as the public terms, less Python per design ------
    def _arrays(self, x) -> dict:
        """:meth:`DesignSpace.arrays` of ``x`` from index tables built once (same floats)."""
        full = self._full0.copy()
        full[self._free_pos] = x
        if self._wrap_pos.size:
            full[self._wrap_pos] = np.mod(full[self._wrap_pos], 2.0 * math.pi)
        ix = self._ix_scalar
        curved = self.space.curved
        return {
            "theta": full[self._ix_theta], "feed_x": full[self._ix_feed], "attach": full[self._ix_attach],
            "R_s": float(full[ix["R_s"]]), "L_s": float(full[ix["L_s"]]), "L_tool": float(full[ix["L_tool"]]),
            "bend_at": float(full[ix["a_L"]]) if curved else None,
            "xi_y": float(full[ix["xi_y"]]) if curved else 0.0,
            "xi_z": float(full[ix["xi_z"]]) if curved else 0.0,
        }

    def _fast_violations(self, x):
        """``(violations, (o, d))``: :meth:`violations` of ``x`` and the tool frames at the task poses."""
        from ._numba_constraints import constraint_amounts

        lo, hi = self._lo, self._hi
        out = {"bounds": float(np.sum(np.where(self._per, 0.0, np.maximum(0.0, lo - x) + np.maximum(0.0, x - hi))))}
        g = self._arrays(x)
        o, d, R_b = self._tool_frames(g, self._P, self._R)
        th, fx, R_s = g["theta"], g["feed_x"], g["R_s"]
        b = np.ascontiguousarray(np.stack([fx, R_s * np.cos(th), R_s * np.sin(th)], axis=1))
        amounts = np.empty(6)
        curved = g["bend_at"] is not None
        constraint_amounts(g["attach"], fx, b, g["L_tool"], g["L_s"], R_s, g["bend_at"] if curved else 0.0, curved,
                           float(self.space.min_distal_length), o, d, float(self.options.clearance),
                           float(self.options.near), self.options.origin != "coverage", amounts)
        for name, v in zip(CONSTRAINTS[1:], amounts.tolist()):
            out[name] = v
        out["holes"] = hole_deficit(g, self.space.printable, method=self.options.method)  # as the reference path
        tmin, tmax = self.space.tension
        # design_arrays(design) of the design these numbers make (Design.feeding_points is b)
        kernel = (b, g["attach"], g["L_tool"], g["bend_at"] if curved else 0.0, np.ascontiguousarray(R_b), curved,
                  float(tmin), float(tmax))
        return out, (g, o, d, kernel)

    @staticmethod
    def _tool_frames(g, p_tip, R_tip):
        """``(o, d, R_b)``: tool origins and proximal axes ``(N, 3)`` at tip poses ``p_tip (N, 3)``,
        ``R_tip (N, 3, 3)``, and the bend rotation, from the arrays ``g`` of :meth:`_arrays`."""
        # tool_origins' and bend_rotation's expressions, the bend rotation computed once
        if g["bend_at"] is None:
            R_b = np.eye(3)
            d = R_tip[:, :, 0]
            o = p_tip - g["L_tool"] * d
        else:
            R_b = rot_y(g["xi_y"]) @ rot_z(g["xi_z"])
            d = (R_tip @ R_b.T)[:, :, 0]
            o = p_tip - g["bend_at"] * d - (g["L_tool"] - g["bend_at"]) * R_tip[:, :, 0]
        return np.ascontiguousarray(o), np.ascontiguousarray(d), R_b

    def _design_of(self, g) -> Design:
        """:meth:`DesignSpace.to_design` from the arrays ``g`` of :meth:`_arrays` (same dict, same validation)."""
        curved = self.space.curved
        tendons = [{"theta": float(t), "feed_x": float(f), "attach": float(p)}
                   for t, f, p in zip(g["theta"], g["feed_x"], g["attach"])]
        tool = {"length": g["L_tool"], "bend_at": g["bend_at"], "bend_y": g["xi_y"] if curved else 0.0,
                "bend_z": g["xi_z"] if curved else 0.0}
        return Design.from_dict(
            {"scaffold": {"radius": g["R_s"], "length": g["L_s"]}, "tendons": tendons, "tool": tool,
             "tension": {"min": self.space.tension[0], "max": self.space.tension[1]}},
            source="design vector",
        )

    def _fast_coverage(self, design: Design, frame):
        """:meth:`coverage` with the arrays, tool frames ``o, d (K, 3)`` and kernel
        arguments of the violations step (``frame``)."""
        from ..kernels.numba_kernel import margins_serial

        g, o, d, kernel = frame
        P, R = self._Pw, self._Rw
        if self._stencil > 1:  # the frames at the stencil's poses, not the samples'
            o, d, _ = self._tool_frames(g, self._cP, self._cR)
        attach = g["attach"]
        r2 = g["R_s"] ** 2
        a_far = o + float(np.max(attach)) * d
        ok = ((o[:, 0] >= 0.0) & (o[:, 0] <= g["L_s"]) & (o[:, 1] ** 2 + o[:, 2] ** 2 < r2)
              & (a_far[:, 1] ** 2 + a_far[:, 2] ** 2 < r2))
        a = o[:, None, 1:] + attach[None, :, None] * d[:, None, 1:]
        ok &= np.all(np.einsum("nik,nik->ni", a, a) < r2, axis=1)
        m = np.full(P.shape[0], -np.inf)
        if np.any(ok):
            every = bool(ok.all())
            sub = (lambda A: A) if every else (lambda A: np.ascontiguousarray(A[ok]))
            out = np.empty(int(ok.sum()))
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                margins_serial(*kernel, sub(P), sub(R), sub(self._Fw), sub(self._Tw),  # type: ignore[call-arg]  # numba's dynamic API
                               self._cov_wf, self._cov_wm, True, out)
            if every:
                m = out
            else:
                m[ok] = out
        return coverage_summary(robust_margins(m, self._stencil, self._need), design, self.sample_weights)

    def _fast_workspace(self, design: Design, measure: str, frame):
        """:meth:`workspace` calling the compiled loop directly with the prepared arrays."""
        from ..kernels.numba_kernel import numba_threads
        from ..workspace._numba_loops import counts_loop
        from ..workspace.evaluate import _NUMBA_CHUNK

        opt = self.options
        if opt.method != "numba":
            return self.workspace(design, measure)
        grid = self._plane if measure == "area" else self._volume_grid()
        WF, WT, wf, wm = self._ws_arrays
        g, args = frame[0], frame[3]
        tail = (float(g["R_s"]), float(g["L_s"]), float(np.max(g["attach"])), _NUMBA_CHUNK)
        a = opt.position_weight
        with numba_threads(opt.threads):
            # the parallel loop even on one thread: its parfor-compiled code is about 1.4× faster
            # than the serial twin's (bench/objective.py), and this is the run's hot loop
            n_all, n_any = counts_loop(*args, grid, self._O, WF, WT, wf, wm, a < 1.0, a > 0.0, *tail)  # type: ignore[call-arg]  # numba's dynamic API
        # the reference's sum, term by term (the same floats)
        count = 0.0
        if a < 1.0:
            count += (1.0 - a) * float(n_all)
        if a > 0.0:
            count += a * float(n_any)
        R_s, L_s = g["R_s"], g["L_s"]
        if measure == "area":
            size = count * opt.grid_step**2
            return size, size / (math.pi * R_s**2)
        size = count * opt.grid_step**3
        return size, size / (math.pi * R_s**2 * L_s)

    # -- the terms (public: a report or a test can call each) ------------------------------
    def violations(self, x) -> dict[str, float]:
        """Violation amount per constraint (:data:`CONSTRAINTS`) of vector ``x``."""
        sp = self.space
        x = np.asarray(x, dtype=float)
        per = sp.periodic
        lo, hi = sp.lower, sp.upper
        out = {"bounds": float(np.sum(np.where(per, 0.0, np.maximum(0.0, lo - x) + np.maximum(0.0, x - hi))))}
        out.update(check_constraints(sp.arrays(x), self._P, self._R, clearance=self.options.clearance,
                                     near=self.options.near, min_distal_length=sp.min_distal_length,
                                     method=self.options.method, printable=sp.printable))
        if self.options.origin == "coverage":
            out["origin"] = 0.0  # counted by the coverage instead (tool outside: sample uncovered)
        return out

    def coverage(self, design: Design):
        """``(coverage, min_margin, miss, n_covered)`` over the task samples, each
        with the load of ``options.coverage_load``."""
        opt = self.options
        # The workspace module's definition (cyclopt.workspace.task_coverage: tool
        # inside the scaffold, every attachment inside the wall, each sample with
        # its own load), computed with the pose kernel directly: several times
        # faster for a few hundred samples on one thread; a test checks they agree.
        # With ``options.robust`` the poses are each sample's stencil, folded back to one
        # margin per sample (the least over its stencil, less the required margin).
        P, R = self._cP, self._cR
        ok = _ws.inside_scaffold(design, P, R)
        o, d = tool_origins(design, P, R)
        a = o[:, None, 1:] + design.attach[None, :, None] * d[:, None, 1:]
        ok &= np.all(np.einsum("nik,nik->ni", a, a) < design.scaffold.radius**2, axis=1)
        m = np.full(P.shape[0], -np.inf)
        if np.any(ok):
            m[ok] = tension_margin(design, P[ok], R[ok], self._cF[ok], self._cT[ok], weights=self._cov_weights,
                                   method=opt.method, threads=opt.threads)
        return coverage_summary(robust_margins(m, self._stencil, self._need), design, self.sample_weights)

    def workspace(self, design: Design, measure: str | None = None):
        """Dexterous workspace of ``design``: ``(size, normalised)`` with size in m²
        ("area") or m³ ("volume") and normalised by the scaffold's cross-section
        π R_s² or volume π R_s² L_s."""
        opt = self.options
        measure = opt.measure if measure is None else measure
        grid = self._plane if measure == "area" else self._volume_grid()
        kw = dict(weights=self._ws_weights, method=opt.method, threads=opt.threads)
        a = opt.position_weight
        count = 0.0
        if a < 1.0:
            count += (1.0 - a) * float(_ws.dexterous_feasible(design, grid, self.orientations, self._ws_F,
                                                            self._ws_T, **kw).sum())
        if a > 0.0:
            count += a * float(_ws.maximal_feasible(design, grid, self.orientations, self._ws_F,
                                                   self._ws_T, **kw).sum())
        R_s, L_s = design.scaffold.radius, design.scaffold.length
        if measure == "area":
            size = count * opt.grid_step**2
            return size, size / (math.pi * R_s**2)
        size = count * opt.grid_step**3
        return size, size / (math.pi * R_s**2 * L_s)
