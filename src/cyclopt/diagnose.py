"""Why a design misses task samples, and which of its constraints bind.

:func:`miss_causes` gives every task sample of a track one cause code, in the
order the coverage test (:meth:`cyclopt.problem.DesignProblem.coverage`)
decides it, so the uncovered samples add up to exactly the uncovered count:

==================  ====  =====================================================
cause               code  meaning
==================  ====  =====================================================
covered             0     feasible with the sample's load (margin ≥ 0)
origin_radial       1     tool origin o radially on or outside the scaffold
                          (``o_y² + o_z² ≥ R_s²``)
origin_axial        2     o inside radially but axially outside ``[0, L_s]``
attachment_outside  3     o inside, but an attachment point ``o + p_i d`` lies
                          on or outside the scaffold wall (docs/model.md: the
                          overtube between its attachments would pass through
                          the wall; infeasible in every method)
rank_deficient      4     the tool is inside, the structure matrix A is
                          rank-deficient (σ5/σ1 ≤ 1e-9 after row scaling) or a
                          tendon has zero length: the kernel's margin is −inf
tension_min         5     A has full rank, no tension distribution within the
                          limits; in the distribution closest to feasible (the
                          margin LP's optimum) only t_min limits bind: some
                          tendon would have to push (go slack)
tension_max         6     … only t_max limits bind: some tendon would exceed
                          t_max
tension_min_max     7     … both kinds bind
==================  ====  =====================================================

"Closest to feasible" is the tension margin's LP (MODEL.md): ``max s`` subject
to ``A t = −w``, ``t_min + s ≤ t_i ≤ t_max − s``, on the same row-scaled system
as :func:`cyclopt.tension.margin_lp`. For a missed sample s < 0 and the optimal
t sits ``|s|`` below t_min for the tendons reported at t_min and ``|s|`` above
t_max for those at t_max: the LP's active constraints with a positive dual
multiplier, the limits whose relaxation would raise the margin (the multipliers
sum to one; degenerate active limits with a zero multiplier are not named).
:func:`closest_tensions` solves it exactly in closed form for n = 6 (the
tensions lie on a line ``t_p + λ h``; the dual's vertices are pairs of a
rising and a falling tendon line, all poses at once) and with HiGHS, one LP
per pose, for n > 6 (``method="auto"``; ``"lp"`` forces HiGHS, the reference:
the two name the same limits, a test checks it). The cause itself is decided
by the production kernel's margin (the same call as the coverage), the LP only
says which limits; the two margins agree to round-off (a test checks it).

:func:`binding_constraints` lists, for every tendon pair, the smallest
distance between the two tendon segments over the task poses (the crossing
constraint of :mod:`cyclopt.problem.constraints`), at which pose, and its slack
to the clearance, plus the slack of the feeding/attachment spacing rule.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> far = p + [0.0, 0.2, 0.0]              # tool origin far outside the scaffold
>>> tr = Track(np.arange(2.0), np.stack([p, far]), np.stack([R, R]), np.zeros((2, 3)))
>>> rep = miss_causes(d, tr)
>>> rep.names
['covered', 'origin_radial']
>>> rep.counts["origin_radial"], rep.n_uncovered
(1, 1)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import tension as _tension
from .design import Design
from .feasibility import tension_margin
from .kinematics import attachment_points, tool_pose_from_tip_pose
from .statics import equilibrium_system

__all__ = [
    "CAUSES",
    "COVERED",
    "ORIGIN_RADIAL",
    "ORIGIN_AXIAL",
    "ATTACHMENT_OUTSIDE",
    "RANK_DEFICIENT",
    "TENSION_MIN",
    "TENSION_MAX",
    "TENSION_MIN_MAX",
    "MissReport",
    "miss_causes",
    "closest_tensions",
    "closest_tensions_system",
    "CLOSEST_METHODS",
    "binding_constraints",
    "coverage_loads",
]

#: Cause names; a sample's code is its index here.
CAUSES = ("covered", "origin_radial", "origin_axial", "attachment_outside", "rank_deficient",
          "tension_min", "tension_max", "tension_min_max")
(COVERED, ORIGIN_RADIAL, ORIGIN_AXIAL, ATTACHMENT_OUTSIDE, RANK_DEFICIENT,
 TENSION_MIN, TENSION_MAX, TENSION_MIN_MAX) = range(len(CAUSES))
#: Human-readable labels of the causes (report, CLI).
CAUSE_LABELS = {
    "covered": "covered",
    "origin_radial": "tool origin outside the scaffold (radially)",
    "origin_axial": "tool origin outside the scaffold (axially)",
    "attachment_outside": "an attachment point outside the scaffold wall",
    "rank_deficient": "structure matrix rank-deficient",
    "tension_min": "tension infeasible: tendons at t_min (would have to push)",
    "tension_max": "tension infeasible: tendons at t_max",
    "tension_min_max": "tension infeasible: tendons at t_min and at t_max",
}
#: A tension limit binds when its dual multiplier exceeds this (the multipliers sum to 1).
DUAL_ATOL = 1e-9


def coverage_loads(track, options=None):
    """The load of each sample as the coverage test applies it.

    ``(forces (N, 3), torques (N, 3), weights list or None)`` following
    ``options.coverage_load`` ("measured": the track's loads plus ``weights``;
    "weight": only ``weights``; "zero": nothing), exactly as
    :meth:`cyclopt.problem.DesignProblem.coverage` does.
    """
    from .problem import ObjectiveOptions

    return (ObjectiveOptions() if options is None else options).coverage_loads(track)


#: The methods of :func:`closest_tensions`.
CLOSEST_METHODS = ("auto", "analytic", "lp")


def closest_tensions(design: Design, positions, rotations, forces, torques=None, *, weights=None,
                     method: str = "auto"):
    """The tension distribution closest to feasible at each pose: the margin LP's optimum.

    Parameters
    ----------
    design : Design
    positions : (N, 3)
    rotations : (N, 3, 3)
    forces, torques : (N, 3)
        Tip loads in S (N, N·m).
    weights : list of PointLoad, optional
    method : {"auto", "analytic", "lp"}
        "analytic": the exact 1-D solution on the line ``t = t_p + λ h`` of
        the n = 6 tensions (:func:`closest_tensions_system`, vectorised; n ≠ 6
        is refused). "lp": one HiGHS LP per pose (any n; the reference).
        "auto" (the default): "analytic" for n = 6, "lp" for n > 6.

    Returns
    -------
    margin : (N,)
        N, the LP's optimum s (−inf where A is rank-deficient or not finite).
    tensions : (N, n)
        N, the optimal t (NaN where singular).
    at_min, at_max : (N, n) bool
        Tendons whose lower (``t_i = t_min + s``) or upper (``t_i = t_max − s``)
        limit binds: a positive multiplier in the LP's dual (so the limit is
        active, and relaxing it would raise the margin).

    Examples
    --------
    >>> import numpy as np, cyclopt
    >>> d = cyclopt.standard_design()
    >>> p, R = cyclopt.home_pose(d)
    >>> P, RR = np.stack([p, p + [0.0, 0.0, 0.004]]), np.stack([R, R])   # home and 4 mm off
    >>> m, t, lo, hi = closest_tensions(d, P, RR, np.zeros((2, 3)))
    >>> bool(m[0] > 0), t.shape
    (True, (2, 6))
    >>> m2, t2, lo2, hi2 = closest_tensions(d, P, RR, np.zeros((2, 3)), method="lp")
    >>> bool(np.allclose(m, m2, atol=1e-7) and np.array_equal(lo, lo2) and np.array_equal(hi, hi2))
    True
    """
    if method not in CLOSEST_METHODS:
        raise ValueError(f"method must be one of {CLOSEST_METHODS}, got {method!r}")
    P = np.atleast_2d(np.asarray(positions, float))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        A, w = equilibrium_system(design, P, rotations, forces, torques, weights)
        A, w = _tension.scale_system(A, w, design.tool.length)
    return closest_tensions_system(A, w, design.tension.min, design.tension.max, method=method)


def closest_tensions_system(A, w, t_min: float, t_max: float, *, method: str = "auto"):
    """:func:`closest_tensions` of equilibrium systems ``A (N, 5, n)``, ``w (N, 5)`` (row-scaled).

    The margin LP is ``max s`` subject to ``A t = −w``, ``t_min + s ≤ t_i ≤
    t_max − s``, ``s ≤ r = (t_max − t_min)/2``.

    "lp" solves it with HiGHS, one pose at a time, and names the limits whose
    multiplier in HiGHS's dual exceeds :data:`DUAL_ATOL`.

    "analytic" (n = 6 only) solves it exactly and vectorised. With ``t_p, h``
    of :func:`cyclopt.tension.single_redundancy` (SVD: minimum-norm solution,
    unit null vector) the tensions are ``t = t_p + λ h`` and every tendon with
    ``|h_i| > NULL_ATOL`` gives a rising line ``α + |h_i| λ`` and a falling line
    ``γ − |h_i| λ`` (its distances to its two limits). The dual's vertices are
    the (rising r, falling f) pairs, with multipliers ``|h_f| / (|h_r| + |h_f|)``
    on r and ``|h_r| / (|h_r| + |h_f|)`` on f, and value the lines' crossing
    ``(α_r |h_f| + γ_f |h_r|) / (|h_r| + |h_f|)``; a flat tendon (``|h_i| ≤
    NULL_ATOL``: its tension is fixed) gives a vertex of multiplier 1 on its
    nearer limit, value ``min(t_p,i − t_min, t_max − t_p,i)``; the cap gives r.
    The margin is the least of these values (LP duality); the optimal t is at
    the least pair's crossing. Degenerate cases, decided so:

    - the named limits are those of the least vertex with a multiplier above
      :data:`DUAL_ATOL` (as for "lp"; a pair whose one slope is ~1e-9 of the
      other names one limit);
    - ties (three or more lines through the optimum, where the dual optimum is
      not unique and HiGHS reports one of its vertices by its pivoting) go to
      the first least pair in the order (rising tendon, falling tendon); a flat
      tendon's vertex wins only when strictly less than every pair (a plateau;
      t is then the least pair's crossing, one point of the plateau);
    - when the margin reaches the cap r (within 1e-12 r: all tensions at the
      middle of their range), no limit is named (the cap's multiplier is 1).

    Returns ``margin (N,)``, ``tensions (N, n)``, ``at_min, at_max (N, n)``
    as :func:`closest_tensions`.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> A, w = rng.normal(size=(3, 5, 6)), 20.0 * rng.normal(size=(3, 5))
    >>> ma, ta, loa, hia = closest_tensions_system(A, w, 1.0, 60.0, method="analytic")
    >>> ml, tl, lol, hil = closest_tensions_system(A, w, 1.0, 60.0, method="lp")
    >>> bool(np.allclose(ma, ml, atol=1e-6) and np.array_equal(loa, lol) and np.array_equal(hia, hil))
    True
    """
    if method not in CLOSEST_METHODS:
        raise ValueError(f"method must be one of {CLOSEST_METHODS}, got {method!r}")
    A = np.asarray(A, dtype=float)
    w = np.asarray(w, dtype=float)
    n = A.shape[-1]
    if method == "analytic" and n != 6:
        raise ValueError(f"method='analytic' needs n = 6 tendons (a one-dimensional null space), got n = {n}; "
                         "use method='lp' (or 'auto')")
    if method == "lp" or (method == "auto" and n != 6):
        return _closest_lp(A, w, t_min, t_max)
    return _closest_analytic(A, w, t_min, t_max)


def _closest_lp(A, w, t_min, t_max):
    """The margin LP by HiGHS, one pose at a time (any n): the reference."""
    N, _, n = A.shape
    margin = np.full(N, -np.inf)
    t_out = np.full((N, n), np.nan)
    at_min = np.zeros((N, n), bool)
    at_max = np.zeros((N, n), bool)
    ok = _tension.rank_ok(A) & np.all(np.isfinite(w), axis=-1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    eye = np.eye(n)
    A_ub = np.block([[-eye, np.ones((n, 1))], [eye, np.ones((n, 1))]])
    b_ub = np.concatenate([np.full(n, -t_min), np.full(n, t_max)])
    bounds = [(None, None)] * n + [(None, (t_max - t_min) / 2)]
    for k in np.flatnonzero(ok):
        res = _tension._linprog(c, np.hstack([A[k], np.zeros((5, 1))]), -w[k], A_ub, b_ub, bounds)
        if res.status != 0:
            continue
        t, s = res.x[:n], res.x[n]
        margin[k] = s
        t_out[k] = t
        # The limits that bind are those with a positive multiplier in the LP's dual:
        # they sum to 1 (s's column), and relaxing any of them raises the margin.
        lam = -np.asarray(res.ineqlin.marginals)
        at_min[k] = lam[:n] > DUAL_ATOL
        at_max[k] = lam[n:] > DUAL_ATOL
    return margin, t_out, at_min, at_max


def _closest_analytic(A, w, t_min, t_max):
    """The margin LP for n = 6 on the line t = t_p + λ h, all poses at once (see closest_tensions_system)."""
    N, _, n = A.shape
    t_p, h, ok = _tension.single_redundancy(A, w)
    r = 0.5 * (t_max - t_min)
    flat = np.abs(h) <= _tension.NULL_ATOL
    pos = h > 0
    slope = np.where(flat, 0.0, np.abs(h))
    d_lo, d_hi = t_p - t_min, t_max - t_p
    alpha = np.where(pos, d_lo, d_hi)  # rising line α + |h| λ: tendon's t_min limit if h > 0, else t_max
    gamma = np.where(pos, d_hi, d_lo)  # falling line γ − |h| λ: t_max if h > 0, else t_min
    b = slope[:, :, None]   # rising tendon on axis 1
    dl = slope[:, None, :]  # falling tendon on axis 2
    valid = ~flat[:, :, None] & ~flat[:, None, :]
    den = np.where(valid, b + dl, 1.0)
    val = np.where(valid, (alpha[:, :, None] * dl + b * gamma[:, None, :]) / den, np.inf)
    k = np.argmin(val.reshape(N, n * n), axis=1)
    rows = np.arange(N)
    i_r, i_f = np.divmod(k, n)
    v_pair = val.reshape(N, n * n)[rows, k]
    lam = (gamma[rows, i_f] - alpha[rows, i_r]) / den.reshape(N, n * n)[rows, k]
    c_flat = np.where(flat, np.minimum(d_lo, d_hi), np.inf)
    i_c = np.argmin(c_flat, axis=1)
    v_flat = c_flat[rows, i_c]
    flat_wins = v_flat < v_pair
    best = np.minimum(v_pair, v_flat)
    cap = best >= r * (1.0 - 1e-12)
    margin = np.where(ok, np.minimum(best, r), -np.inf)
    t_out = np.where(ok[:, None], t_p + lam[:, None] * h, np.nan)
    at_min = np.zeros((N, n), bool)
    at_max = np.zeros((N, n), bool)
    pair = ok & ~flat_wins & ~cap
    s_r, s_f = slope[rows, i_r], slope[rows, i_f]
    y_r = s_f / (s_r + s_f)
    y_f = s_r / (s_r + s_f)
    for idx, y, lower in ((i_r, y_r, pos[rows, i_r]), (i_f, y_f, ~pos[rows, i_f])):
        named = pair & (y > DUAL_ATOL)
        at_min[rows[named & lower], idx[named & lower]] = True
        at_max[rows[named & ~lower], idx[named & ~lower]] = True
    fl = ok & flat_wins & ~cap
    lower = d_lo[rows, i_c] < d_hi[rows, i_c]
    at_min[rows[fl & lower], i_c[fl & lower]] = True
    at_max[rows[fl & ~lower], i_c[fl & ~lower]] = True
    return margin, t_out, at_min, at_max


@dataclass
class MissReport:
    """Why each task sample is missed (see the module docstring for the codes).

    Attributes
    ----------
    codes : (K,) int
        Cause code of each sample, an index into :data:`CAUSES`.
    margin : (K,)
        N, the kernel's tension margin (−inf when the tool is outside or A singular).
    times : (K,)
        s, the samples' recording times.
    positions : (K, 3)
        m, tip positions (for the 3-D view).
    at_min, at_max : (K, n) bool
        For tension-infeasible samples, the tendons whose t_min / t_max limit
        binds in the distribution closest to feasible; False elsewhere.
    tensions : (K, n)
        N, that distribution (NaN where not computed).
    binding : dict
        :func:`binding_constraints` of the design on the track (or empty).
    """

    codes: np.ndarray
    margin: np.ndarray
    times: np.ndarray
    positions: np.ndarray
    at_min: np.ndarray
    at_max: np.ndarray
    tensions: np.ndarray
    binding: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.codes.size)

    @property
    def n_uncovered(self) -> int:
        return int(np.count_nonzero(self.codes != COVERED))

    @property
    def names(self) -> list[str]:
        """The cause name of each sample, ``(K,)`` list of str."""
        return [CAUSES[c] for c in self.codes.tolist()]

    @property
    def counts(self) -> dict[str, int]:
        """Samples per cause (every cause listed, zeros included)."""
        bc = np.bincount(self.codes, minlength=len(CAUSES))
        return {name: int(bc[i]) for i, name in enumerate(CAUSES)}

    @property
    def percent(self) -> dict[str, float]:
        """% of the task's samples per cause."""
        K = max(self.n_samples, 1)
        return {k: 100.0 * v / K for k, v in self.counts.items()}

    def tendon_limits(self) -> dict[str, list[int]]:
        """Per tendon (1-based order), how many tension-infeasible samples bind it at t_min / at t_max."""
        return {"t_min": self.at_min.sum(axis=0).astype(int).tolist(),
                "t_max": self.at_max.sum(axis=0).astype(int).tolist()}

    def to_dict(self, *, per_sample: bool = True, view: int = 800) -> dict[str, Any]:
        """JSON-ready dict (SI units): ``counts``, ``percent``, the code legend and,
        with ``per_sample``, ``codes`` (one int per sample), ``times_s`` (every
        sample's time), the tension misses' binding tendons (0-based) and
        ``view``: ``index``, ``positions_m`` of at most ``view`` evenly spaced
        samples plus every missed one up to ``view`` more (for a 3-D figure)."""
        out: dict[str, Any] = {
            "n_samples": self.n_samples,
            "n_uncovered": self.n_uncovered,
            "counts": self.counts,
            "percent": self.percent,
            "cause_names": list(CAUSES),
            "tendon_limits": self.tendon_limits(),
            "binding": self.binding,
        }
        if per_sample:
            out["codes"] = self.codes.tolist()
            miss = np.flatnonzero(self.codes >= TENSION_MIN)
            out["tension_samples"] = {
                "index": miss.tolist(),
                "deficit_n": [float(-self.margin[k]) for k in miss],
                "at_min": [np.flatnonzero(self.at_min[k]).tolist() for k in miss],
                "at_max": [np.flatnonzero(self.at_max[k]).tolist() for k in miss],
            }
            out["times_s"] = [round(float(t), 6) for t in self.times]
            K = self.n_samples
            even = np.unique(np.linspace(0, K - 1, min(K, view)).round().astype(int)) if K else np.zeros(0, int)
            missed = np.flatnonzero(self.codes != COVERED)
            if missed.size > view:
                missed = missed[np.unique(np.linspace(0, missed.size - 1, view).round().astype(int))]
            idx = np.union1d(even, missed)
            out["view"] = {"index": idx.tolist(),
                           "positions_m": np.round(self.positions[idx], 7).tolist()}
        return out

    def format(self) -> str:
        """The table of causes as terminal text."""
        K = self.n_samples
        lines = [f"miss causes ({self.n_uncovered} of {K} samples uncovered):"]
        for name, cnt in self.counts.items():
            if name == "covered" or cnt:
                lines.append(f"  {CAUSE_LABELS[name]:<58} {cnt:>7}  {100.0 * cnt / max(K, 1):6.2f} %")
        lim = self.tendon_limits()
        if any(lim["t_min"]) or any(lim["t_max"]):
            lines.append("  tendons binding in tension misses (tendon: at t_min / at t_max): "
                         + ", ".join(f"{i + 1}: {a}/{b}" for i, (a, b) in enumerate(zip(lim["t_min"], lim["t_max"]))))
        b = self.binding
        if b:
            lines.append(f"binding constraints (clearance {b['clearance_m'] * 1e3:g} mm; closest tendon pairs over "
                         f"the task):")
            for e in b["pairs"][: b.get("show", 5)]:
                lines.append(f"  tendons {e['pair'][0]}-{e['pair'][1]}{' (shared attachment)' if e['shared'] else ''}:"
                             f" {e['distance_m'] * 1e3:.3f} mm at sample {e['sample']} (t = {e['time_s']:.2f} s),"
                             f" slack {e['slack_m'] * 1e3:+.3f} mm" + ("  ← at the clearance" if e["binding"] else ""))
            lines.append(f"  spacing rule x_front − x_back ≥ max p − min p: slack {b['x_distance_slack_m'] * 1e3:+.3f} mm")
        return "\n".join(lines)


def binding_constraints(design: Design, track, options=None, *, tolerance: float = 1e-4) -> dict[str, Any]:
    """Which geometric constraints of ``design`` bind over the track's poses.

    Parameters
    ----------
    design : Design
    track : cyclopt.data.taskspace.Track
    options : ObjectiveOptions, optional
        ``clearance`` and ``near`` of the crossing rule.
    tolerance : float
        m. A pair whose smallest distance is within this of the clearance (or
        below it) is reported as binding.

    Returns
    -------
    dict
        ``pairs``: one entry per tendon pair, closest first: ``pair`` (1-based
        tendon numbers), ``distance_m`` (smallest over the poses), ``sample``
        (its index) and ``time_s``, ``slack_m`` (distance − clearance; negative
        = violated on this track), ``shared`` (a shared attachment, whose first
        ``near`` is ignored), ``binding``; ``clearance_m``, ``near_m``,
        ``x_distance_slack_m`` and ``n_binding``.

    Examples
    --------
    >>> import numpy as np, cyclopt
    >>> from cyclopt.data.taskspace import Track
    >>> d = cyclopt.standard_design()
    >>> p, R = cyclopt.home_pose(d)
    >>> b = binding_constraints(d, Track(np.zeros(1), p[None], R[None], np.zeros((1, 3))))
    >>> len(b["pairs"])
    15
    """
    from .problem import ObjectiveOptions
    from .problem.constraints import tendon_distances

    opt = ObjectiveOptions() if options is None else options
    P, R = np.asarray(track.positions, float), np.asarray(track.rotations, float)
    dist, pairs = tendon_distances(design, P, R, clearance=opt.clearance, near=opt.near)
    p = design.attach
    times = np.asarray(track.times, float)
    entries = []
    for q, (i, j) in enumerate(pairs.tolist()):
        col = dist[:, q]
        k = int(np.argmin(col))
        dmin = float(col[k])
        slack = dmin - opt.clearance
        entries.append({"pair": [i + 1, j + 1], "distance_m": dmin, "sample": k, "time_s": float(times[k]),
                        "slack_m": slack, "shared": bool(abs(p[i] - p[j]) < opt.clearance),
                        "binding": bool(slack <= tolerance)})
    entries.sort(key=lambda e: float(e["distance_m"]))  # type: ignore[arg-type]  # a float, set above
    fx = design.feed_x
    x_slack = float(np.min(fx[0:3]) - np.max(fx[3:6]) - (p.max() - p.min()))
    return {"clearance_m": opt.clearance, "near_m": opt.near, "tolerance_m": tolerance, "pairs": entries,
            "n_binding": sum(e["binding"] for e in entries), "x_distance_slack_m": x_slack}


def miss_causes(design: Design, track, options=None, *, binding: bool = True,
                closest_method: str = "auto") -> MissReport:
    """The cause of every task sample's miss (or ``covered``).

    Parameters
    ----------
    design : Design
    track : cyclopt.data.taskspace.Track
        The task samples (tip poses in S with their measured loads).
    options : ObjectiveOptions, optional
        Load rules (``coverage_load``, ``weights``), kernel (``method``,
        ``threads``) and crossing rule (``clearance``, ``near``), as given to
        the :class:`~cyclopt.problem.DesignProblem` whose coverage this explains.
    binding : bool
        Also compute :func:`binding_constraints`.
    closest_method : {"auto", "analytic", "lp"}
        ``method`` of :func:`closest_tensions`, which names the binding limits
        of the tension misses ("auto": analytic for n = 6, HiGHS for n > 6;
        both give the same names, a test checks it).

    Returns
    -------
    MissReport
        ``n_uncovered`` equals ``K − n_covered`` of
        :meth:`DesignProblem.coverage` with the same options.

    Examples
    --------
    >>> import numpy as np, cyclopt
    >>> from cyclopt.data.taskspace import Track
    >>> d = cyclopt.standard_design()
    >>> p, R = cyclopt.home_pose(d)
    >>> miss_causes(d, Track(np.zeros(1), p[None], R[None], np.zeros((1, 3)))).counts["covered"]
    1
    """
    from .problem import ObjectiveOptions

    opt = ObjectiveOptions() if options is None else options
    P = np.ascontiguousarray(track.positions, dtype=float)
    R = np.ascontiguousarray(track.rotations, dtype=float)
    K, n = P.shape[0], design.n_tendons
    F, T, weights = coverage_loads(track, opt)
    o, R_T = tool_pose_from_tip_pose(design.tool, P, R)
    a = attachment_points(design, o, R_T)
    r2 = design.scaffold.radius ** 2
    with np.errstate(invalid="ignore"):
        radial_out = ~(o[:, 1] ** 2 + o[:, 2] ** 2 < r2)
        axial_out = ~((o[:, 0] >= 0.0) & (o[:, 0] <= design.scaffold.length))
        attach_out = ~np.all(a[..., 1] ** 2 + a[..., 2] ** 2 < r2, axis=1)
    codes = np.full(K, COVERED, dtype=np.int64)
    codes[attach_out] = ATTACHMENT_OUTSIDE
    codes[axial_out] = ORIGIN_AXIAL
    codes[radial_out] = ORIGIN_RADIAL
    inside = codes == COVERED
    m = np.full(K, -np.inf)
    if np.any(inside):
        m[inside] = tension_margin(design, P[inside], R[inside], F[inside], T[inside], weights=weights,
                                   method=opt.method, threads=opt.threads)
    codes[inside & ~np.isfinite(m)] = RANK_DEFICIENT
    tense = np.flatnonzero(inside & np.isfinite(m) & (m < 0.0))
    at_min = np.zeros((K, n), bool)
    at_max = np.zeros((K, n), bool)
    tens = np.full((K, n), np.nan)
    if tense.size:
        _, t, lo, hi = closest_tensions(design, P[tense], R[tense], F[tense], T[tense], weights=weights,
                                         method=closest_method)
        at_min[tense], at_max[tense], tens[tense] = lo, hi, t
        any_lo, any_hi = lo.any(axis=1), hi.any(axis=1)
        bad = ~(any_lo | any_hi)
        if np.any(bad):
            k = int(tense[np.flatnonzero(bad)[0]])
            raise RuntimeError(f"margin LP found no active tension limit at task sample {k} "
                               f"(kernel margin {m[k]:.6g} N): cannot name the binding tendons")
        codes[tense] = np.where(any_lo & any_hi, TENSION_MIN_MAX, np.where(any_hi, TENSION_MAX, TENSION_MIN))
    rep = MissReport(codes=codes, margin=m, times=np.asarray(track.times, float).copy(), positions=P.copy(),
                     at_min=at_min, at_max=at_max, tensions=tens)
    if binding:
        rep.binding = binding_constraints(design, track, opt)
    return rep
