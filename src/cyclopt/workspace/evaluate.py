"""Position-wise feasibility over an orientation set and a wrench set.

A tip position p is

- **dexterous-feasible** when every (orientation k, load l) combination is
  feasible (:func:`dexterous_feasible`, :func:`dexterous_margin`: the min
  over combinations of the tension margin);
- **maximal-feasible** when some orientation carries every load
  (:func:`maximal_feasible`, :func:`maximal_margin`: max over k of min over l).

``method="numba"`` runs the compiled loops of :mod:`._numba_loops` (early exit,
last-deciding orientation first); ``method="numpy"`` evaluates every
combination with the NumPy reference kernel. Both return the same answer;
tests check it.

The scaffold (``inside_scaffold=True``, the default): a pose also needs the
tool inside the scaffold: tool origin o with ``0 ≤ o_x ≤ L_s`` and radial
distance below R_s, and the farthest attachment point radially inside R_s
(by convexity every attachment between them then is too). Physically the
overtube runs inside the scaffold, so this is on by default; the tension
kernel itself already rejects attachment points on or outside the wall.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.workspace import orientation_grid
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> O = orientation_grid(R, 0.1, 0.1, 0.1)
>>> dexterous_feasible(d, p[None], O, None, None, method="numpy").tolist()
[True]
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from ..feasibility import tension_margin
from ..kinematics import tool_pose_from_tip_pose
from ..statics import PointLoad, weight_terms
from .grids import GridError
from .sets import WrenchSet, check_orientations

__all__ = [
    "dexterous_feasible",
    "dexterous_margin",
    "maximal_feasible",
    "maximal_margin",
    "inside_scaffold",
    "evaluate_positions",
    "WORKSPACE_METHODS",
]

WORKSPACE_METHODS = ("numba", "numpy")
#: Poses per NumPy reference call (bounds the memory of the batched SVDs).
_NUMPY_CHUNK = 20000
#: Positions per numba thread task (contiguous, so neighbours share a thread).
_NUMBA_CHUNK = 64


def inside_scaffold(design: Design, positions, rotations) -> np.ndarray:
    """Whether the tool lies inside the scaffold at each tip pose.

    ``positions (N, 3)``, ``rotations (N, 3, 3)`` → ``(N,)`` bool: tool origin o
    with ``0 ≤ o_x ≤ L_s`` and ``|o_yz| < R_s``, and the farthest attachment
    point ``o + max(p_i) d`` with radial distance below R_s.
    """
    o, R_T = tool_pose_from_tip_pose(design.tool, np.asarray(positions, float), np.asarray(rotations, float))
    d = R_T[..., :, 0]
    r2 = design.scaffold.radius**2
    a = o + float(np.max(design.attach)) * d
    with np.errstate(invalid="ignore"):
        return ((o[..., 0] >= 0.0) & (o[..., 0] <= design.scaffold.length)
                & (o[..., 1] ** 2 + o[..., 2] ** 2 < r2) & (a[..., 1] ** 2 + a[..., 2] ** 2 < r2))


def _attachments_inside_wall(design: Design, positions, rotations) -> np.ndarray:
    # The numba tension kernel's own rule (every attachment strictly inside the wall),
    # applied here so that the NumPy path decides exactly as the numba path does.
    o, R_T = tool_pose_from_tip_pose(design.tool, positions, rotations)
    a = o[:, None, :] + design.attach[None, :, None] * R_T[:, None, :, 0]
    with np.errstate(invalid="ignore"):
        return np.all(a[..., 1] ** 2 + a[..., 2] ** 2 < design.scaffold.radius**2, axis=1)


def _wrenches(forces, torques, weights) -> WrenchSet:
    if isinstance(forces, WrenchSet):
        if torques is not None:
            raise GridError("pass torques inside the WrenchSet, not separately")
        return forces.with_weights(weights) if weights else forces
    if forces is None and torques is None:
        return WrenchSet(np.zeros((1, 3)), np.zeros((1, 3)), weights or ())
    f = np.zeros((1, 3)) if forces is None else np.atleast_2d(np.asarray(forces, float))
    t = np.zeros_like(f) if torques is None else np.atleast_2d(np.asarray(torques, float))
    if forces is None:
        f = np.zeros_like(t)
    return WrenchSet(f, t, weights or ())


def writable(a) -> np.ndarray:
    """A C-contiguous, writable float64 array (a copy only if needed). Read-only
    inputs (e.g. a Track's arrays) would make numba compile a second specialisation."""
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    return a if a.flags.writeable else a.copy()


def _positions(positions) -> np.ndarray:
    P = writable(positions)
    if P.ndim != 2 or P.shape[1] != 3:
        raise GridError(f"positions must have shape (M, 3), got {P.shape}")
    return P


def evaluate_positions(design: Design, positions, rotations, wrenches: WrenchSet, *, mode: str = "all",
                       want_margin: bool = False, method: str = "numba", threads: int | None = None,
                       inside: bool = True):
    """The engine behind the public functions.

    Parameters
    ----------
    positions : (M, 3)
    rotations : (K, 3, 3)
    wrenches : WrenchSet
    mode : {"all", "any"}
        Every orientation must carry every load, or some orientation must.
    want_margin : bool
        Compute margins (no early exit) instead of only signs.

    Returns
    -------
    values : (M,) float
        min over k (``all``) or max over k (``any``) of the min over loads of the
        margin; with ``want_margin=False`` only its sign is meaningful (≥ 0 feasible).
    evaluations : int
        Tension-kernel pose evaluations done.
    """
    if method not in WORKSPACE_METHODS:
        raise ValueError(f"method must be one of {WORKSPACE_METHODS}, got {method!r}")
    if mode not in ("all", "any"):
        raise ValueError(f"mode must be 'all' or 'any', got {mode!r}")
    P = _positions(positions)
    O = check_orientations(rotations)
    if not isinstance(wrenches, WrenchSet):
        raise TypeError(f"wrenches must be a WrenchSet, got {type(wrenches).__name__}")
    if P.shape[0] == 0:
        return np.empty(0), 0
    wf, wm = weight_terms(list(wrenches.weights) or None)
    if method == "numba":
        return _evaluate_numba(design, P, O, wrenches, wf, wm, mode, want_margin, threads, inside)
    return _evaluate_numpy(design, P, O, wrenches, mode, want_margin, inside)


def _evaluate_numba(design, P, O, W, wf, wm, mode, want_margin, threads, inside):
    from ..kernels.numba_kernel import design_arrays, numba_threads
    from ._numba_loops import loop_for, positions_loop

    args = design_arrays(design)
    with numba_threads(threads):
        values, evals = loop_for(positions_loop, threads)(
            *args, P, writable(O), writable(W.forces), writable(W.torques), writable(wf), writable(wm),
            mode == "any", bool(want_margin), bool(inside), float(design.scaffold.radius),
            float(design.scaffold.length), float(np.max(design.attach)), _NUMBA_CHUNK,
        )
    return values, int(evals.sum())


def _evaluate_numpy(design, P, O, W, mode, want_margin, inside):
    M, K, L = P.shape[0], O.shape[0], len(W)
    values = np.empty((M, K))
    evals = 0
    per = max(1, _NUMPY_CHUNK // (K * L))
    weights = list(W.weights) or None
    for s in range(0, M, per):
        Pc = P[s:s + per]
        m = Pc.shape[0]
        pos = np.repeat(Pc, K, axis=0)              # (m*K, 3): position-major
        rot = np.tile(O, (m, 1, 1))                 # (m*K, 3, 3)
        ok = _attachments_inside_wall(design, pos, rot)
        if inside:
            ok &= inside_scaffold(design, pos, rot)
        mk = np.full(m * K, -np.inf)
        idx = np.flatnonzero(ok)
        if idx.size:
            pose_p = np.repeat(pos[idx], L, axis=0)
            pose_R = np.repeat(rot[idx], L, axis=0)
            f = np.tile(W.forces, (idx.size, 1))
            t = np.tile(W.torques, (idx.size, 1))
            marg = tension_margin(design, pose_p, pose_R, f, t, weights=weights, method="numpy")
            evals += marg.size
            mk[idx] = marg.reshape(idx.size, L).min(axis=1)
        values[s:s + m] = mk.reshape(m, K)
    out = values.max(axis=1) if mode == "any" else values.min(axis=1)
    if not want_margin:
        out = np.where(out >= 0.0, 0.0, -1.0)  # same convention as the numba loop: sign only
        # evaluations: the reference evaluates every combination (no early exit)
    return out, evals


def _public(design, positions, rotations, forces, torques, weights, method, threads, inside, mode, want_margin):
    W = _wrenches(forces, torques, weights)
    values, _ = evaluate_positions(design, positions, rotations, W, mode=mode, want_margin=want_margin,
                                   method=method, threads=threads, inside=inside)
    return values if want_margin else values >= 0.0


def dexterous_feasible(design: Design, positions, rotations, forces=None, torques=None, *,
                       weights: PointLoad | list[PointLoad] | None = None, method: str = "numba",
                       threads: int | None = None, inside_scaffold: bool = True) -> np.ndarray:
    """Whether each tip position is feasible at every orientation under every load.

    Parameters
    ----------
    design : Design
    positions : (M, 3)
        Tip positions in S, m (a :class:`~cyclopt.workspace.Grid` works too).
    rotations : (K, 3, 3)
        Tip orientations in S (e.g. :func:`~cyclopt.workspace.orientation_grid`);
        put the likely-failing ones first.
    forces : (L, 3) or (3,) or WrenchSet or None
        Tip forces in S, N; each row is one load case. None: no tip force.
    torques : (L, 3) or (3,) or None
        Tip torques in S, N·m, paired row by row with ``forces``.
    weights : PointLoad or list of PointLoad, optional
        Point loads on the tool applied in every load case (e.g. its weight).
    method : {"numba", "numpy"}
    threads : int, optional
        numba threads (default: numba's current setting).
    inside_scaffold : bool
        Also require the tool inside the scaffold (see the module docstring).

    Returns
    -------
    feasible : (M,) bool
        True where all K × L combinations are feasible.

    Examples
    --------
    >>> import numpy as np, cyclopt
    >>> d = cyclopt.standard_design()
    >>> p, R = cyclopt.home_pose(d)
    >>> dexterous_feasible(d, p[None], R[None], method="numpy").tolist()
    [True]
    """
    return _public(design, positions, rotations, forces, torques, weights, method, threads,
                   inside_scaffold, "all", False)


def dexterous_margin(design: Design, positions, rotations, forces=None, torques=None, *, weights=None,
                     method: str = "numba", threads: int | None = None, inside_scaffold: bool = True) -> np.ndarray:
    """Min over all (orientation, load) combinations of the tension margin, N → ``(M,)``.

    Same parameters as :func:`dexterous_feasible`; no early exit. −inf where a
    combination is singular or the tool leaves the scaffold.
    """
    return _public(design, positions, rotations, forces, torques, weights, method, threads,
                   inside_scaffold, "all", True)


def maximal_feasible(design: Design, positions, rotations, forces=None, torques=None, *, weights=None,
                     method: str = "numba", threads: int | None = None, inside_scaffold: bool = True) -> np.ndarray:
    """Whether some orientation of the set carries every load at each position → ``(M,)`` bool."""
    return _public(design, positions, rotations, forces, torques, weights, method, threads,
                   inside_scaffold, "any", False)


def maximal_margin(design: Design, positions, rotations, forces=None, torques=None, *, weights=None,
                   method: str = "numba", threads: int | None = None, inside_scaffold: bool = True) -> np.ndarray:
    """Max over orientations of the min over loads of the margin, N → ``(M,)``."""
    return _public(design, positions, rotations, forces, torques, weights, method, threads,
                   inside_scaffold, "any", True)
