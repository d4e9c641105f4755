"""Workspaces on grids and their metrics (MODEL.md "Workspaces").

- :func:`dexterous_workspace`: positions feasible at every orientation of a set,
  under every load of a wrench set;
- :func:`maximal_workspace`: positions feasible at some orientation of the set;
- :func:`constant_orientation_workspace`: one orientation (the wrench-feasible
  workspace of the cable-robot literature);
- :func:`reachable_workspace`: zero wrench, some orientation of the set (by
  default only the reference orientation): the seed's reachable-workspace plot.

Each returns a :class:`Workspace` (grid, mask, per-node margins) with its
volume (cm³) or area (cm²). :func:`dexterous_area` and
:func:`dexterous_volume` are the fast scalar forms for an optimiser's inner
loop (adaptive, feasibility only).

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.workspace import orientation_grid, plane_grid
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> O = orientation_grid(R, np.deg2rad(5), np.deg2rad(5), np.deg2rad(5))
>>> ws = dexterous_workspace(d, plane_grid(p[0], 0.035, 0.002), O, method="numpy")
>>> ws.area_cm2 > 0
True
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _json as strict_json
from .._atomic import atomic_path
from ..design import Design
from ..kinematics import tool_pose_from_tip_pose
from .adaptive import refine
from .evaluate import evaluate_positions
from .grids import Grid, GridError, cylinder_grid, plane_grid
from .sets import WrenchSet, check_orientations

__all__ = [
    "Workspace",
    "workspace",
    "dexterous_workspace",
    "maximal_workspace",
    "constant_orientation_workspace",
    "reachable_workspace",
    "dexterous_area",
    "dexterous_volume",
    "reach_region",
    "load_workspace",
]

KINDS = ("dexterous", "maximal", "constant-orientation", "reachable")


@dataclass(frozen=True, eq=False)
class Workspace:
    """A workspace found on a grid.

    Attributes
    ----------
    kind : str
        "dexterous", "maximal", "constant-orientation" or "reachable".
    grid : Grid
    mask : grid.shape bool
        Feasible nodes.
    margins : grid.shape float
        Tension margin (N) at evaluated nodes: min over (orientation, load) for
        dexterous, max over orientations of the min over loads for maximal /
        reachable. NaN where not computed (outside the domain; nodes the
        adaptive method filled without evaluating; everywhere with ``margins=False``).
    evaluated : grid.shape bool
        Nodes that were evaluated (all in-domain nodes unless adaptive).
    evaluations : int
        Tension-kernel pose evaluations spent.
    seconds : float
        Wall time of the evaluation.
    orientations : (K, 3, 3)
    wrenches : WrenchSet
    """

    kind: str
    grid: Grid
    mask: np.ndarray
    margins: np.ndarray
    evaluated: np.ndarray
    evaluations: int
    seconds: float
    orientations: np.ndarray
    wrenches: WrenchSet
    info: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        """Number of feasible nodes."""
        return int(np.count_nonzero(self.mask))

    @property
    def volume_cm3(self) -> float:
        """Volume (cm³): feasible nodes × step³. Only for 3-D grids."""
        if self.grid.dims != 3:
            raise GridError("this workspace is on a plane: it has an area (area_cm2), not a volume")
        return self.size * self.grid.step**3 * 1e6

    @property
    def area_cm2(self) -> float:
        """Area (cm²) of a plane workspace: feasible nodes × step²."""
        if self.grid.dims != 2:
            raise GridError("this workspace is 3-D: use cross_section_cm2(x_c) for an area")
        return self.size * self.grid.step**2 * 1e4

    @property
    def measure(self) -> float:
        """``volume_cm3`` or ``area_cm2``, whichever the grid has."""
        return self.volume_cm3 if self.grid.dims == 3 else self.area_cm2

    def cross_section_cm2(self, x_c: float) -> float:
        """Area (cm²) of the cross-section of a 3-D workspace at the grid layer nearest ``x_c`` (m)."""
        if self.grid.dims == 2:
            return self.area_cm2
        i = int(round((float(x_c) - self.grid.origin[0]) / self.grid.step))
        if not 0 <= i < self.grid.shape[0]:
            raise GridError(f"x_c = {x_c!r} m is outside the grid's x range")
        return int(np.count_nonzero(self.mask[i])) * self.grid.step**2 * 1e4

    @property
    def points(self) -> np.ndarray:
        """``(F, 3)`` feasible tip positions, m."""
        return self.grid.positions(np.argwhere(self.mask))

    @property
    def min_margin(self) -> float:
        """Smallest margin over the feasible evaluated nodes (N); NaN if none."""
        m = self.margins[self.mask & self.evaluated]
        m = m[np.isfinite(m)]
        return float(m.min()) if m.size else math.nan

    def summary(self) -> str:
        what = (f"volume {self.volume_cm3:.3f} cm³" if self.grid.dims == 3 else f"area {self.area_cm2:.3f} cm²")
        return (f"{self.kind} workspace: {what} ({self.size} of {len(self.grid)} nodes at "
                f"{self.grid.step * 1e3:g} mm), {len(self.orientations)} orientations × {len(self.wrenches)} "
                f"loads, {self.evaluations} pose evaluations in {self.seconds:.3f} s")

    def save(self, path) -> Path:
        """Write an ``.npz`` (mask, margins, grid; positions in m) atomically."""
        path = Path(path)
        meta = {"kind": self.kind, "units": {"origin": "m", "step": "m", "margins": "N"},
                "evaluations": self.evaluations, "seconds": self.seconds, **self.info}
        if self.grid.dims == 3:
            meta["volume_cm3"] = self.volume_cm3
        else:
            meta["area_cm2"] = self.area_cm2
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(
                tmp, mask=self.mask, margins=self.margins, evaluated=self.evaluated, domain=self.grid.domain,
                origin=self.grid.origin, step=np.float64(self.grid.step), dims=np.int64(self.grid.dims),
                orientations=self.orientations, forces=self.wrenches.forces, torques=self.wrenches.torques,
                meta=np.array(strict_json.dumps(meta)),
            )
        return path


def load_workspace(path) -> Workspace:
    """Read a workspace written by :meth:`Workspace.save` (weights are not restored)."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        grid = Grid(origin=z["origin"], step=float(z["step"]), domain=z["domain"], dims=int(z["dims"]))
        return Workspace(kind=meta.pop("kind"), grid=grid, mask=z["mask"], margins=z["margins"],
                         evaluated=z["evaluated"], evaluations=int(meta.pop("evaluations")),
                         seconds=float(meta.pop("seconds")), orientations=z["orientations"],
                         wrenches=WrenchSet(z["forces"], z["torques"]), info=meta)


def _as_wrenches(wrenches) -> WrenchSet:
    if wrenches is None:
        return WrenchSet.zero()
    if not isinstance(wrenches, WrenchSet):
        raise TypeError(f"wrenches must be a WrenchSet or None, got {type(wrenches).__name__}")
    return wrenches


def workspace(design: Design, grid: Grid, orientations, wrenches: WrenchSet | None = None, *,
              kind: str = "dexterous", margins: bool = True, adaptive: bool = False, coarse: int = 8,
              method: str = "numba", threads: int | None = None, inside_scaffold: bool = True) -> Workspace:
    """Evaluate a workspace of ``kind`` on ``grid``.

    Parameters
    ----------
    design : Design
    grid : Grid
        From :func:`~cyclopt.workspace.box_grid`, :func:`~cyclopt.workspace.cylinder_grid`,
        :func:`~cyclopt.workspace.plane_grid`, :func:`reach_region`.
    orientations : (K, 3, 3) or (3, 3)
        Tip orientations; for "dexterous" every one must be feasible, for the
        others some one.
    wrenches : WrenchSet, optional
        Loads every pose must carry (default: zero wrench).
    kind : {"dexterous", "maximal", "constant-orientation", "reachable"}
    margins : bool
        Compute per-node margins (no early exit: slower by up to K × L).
    adaptive : bool
        Coarse grid first, refine boundary cells (:mod:`.adaptive`).
    coarse : int
        Coarse spacing in fine steps (power of 2) for the adaptive method.
    method : {"numba", "numpy"}
    inside_scaffold : bool
        Require the tool inside the scaffold (see :mod:`.evaluate`).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be a Grid, got {type(grid).__name__}")
    O = check_orientations(orientations)
    W = WrenchSet.zero() if kind == "reachable" else _as_wrenches(wrenches)
    if kind == "constant-orientation" and len(O) != 1:
        raise GridError(f"a constant-orientation workspace takes one orientation, got {len(O)}")
    mode = "all" if kind == "dexterous" else "any"

    def evaluate(P):
        return evaluate_positions(design, P, O, W, mode=mode, want_margin=margins, method=method,
                                  threads=threads, inside=inside_scaffold)

    t0 = time.perf_counter()
    if adaptive:
        r = refine(grid, evaluate, coarse=coarse)
        mask, values, evaluated, count = r.mask, r.values, r.evaluated, r.evaluations
    else:
        values = np.full(grid.shape, np.nan)
        v, count = evaluate(grid.points)
        values[grid.domain] = v
        mask = np.zeros(grid.shape, bool)
        mask[grid.domain] = v >= 0.0
        evaluated = grid.domain.copy()
    seconds = time.perf_counter() - t0
    if not margins:
        values = np.full(grid.shape, np.nan)
    return Workspace(kind=kind, grid=grid, mask=mask, margins=values, evaluated=evaluated, evaluations=count,
                     seconds=seconds, orientations=O, wrenches=W,
                     info={"adaptive": bool(adaptive), "coarse": int(coarse) if adaptive else 1, "method": method,
                           "inside_scaffold": bool(inside_scaffold)})


def dexterous_workspace(design, grid, orientations, wrenches=None, **kwargs) -> Workspace:
    """Tip positions feasible at every orientation of ``orientations`` under every load.
    Keyword arguments as :func:`workspace`."""
    return workspace(design, grid, orientations, wrenches, kind="dexterous", **kwargs)


def maximal_workspace(design, grid, orientations, wrenches=None, **kwargs) -> Workspace:
    """Tip positions feasible at some orientation of ``orientations`` under every load."""
    return workspace(design, grid, orientations, wrenches, kind="maximal", **kwargs)


def constant_orientation_workspace(design, grid, rotation, wrenches=None, **kwargs) -> Workspace:
    """Tip positions feasible at the one orientation ``rotation (3, 3)`` under every load."""
    return workspace(design, grid, np.asarray(rotation, float).reshape(1, 3, 3), wrenches,
                     kind="constant-orientation", **kwargs)


def reachable_workspace(design, grid, orientations=None, **kwargs) -> Workspace:
    """Zero-wrench workspace: positions where some orientation of the set (default:
    the tool along the scaffold axis, the identity) is feasible with no load."""
    O = np.eye(3)[None] if orientations is None else orientations
    return workspace(design, grid, O, None, kind="reachable", **kwargs)


def _tool_offsets(design: Design, O: np.ndarray) -> np.ndarray:
    """``(K, 3)`` vectors ``p_tip − o`` of the tool at each orientation."""
    o, _ = tool_pose_from_tip_pose(design.tool, np.zeros((len(O), 3)), O)
    return -o


def reach_region(design: Design, orientations, step: float, *, kind: str = "maximal",
                 x_c: float | None = None, max_bytes: int | None = None) -> Grid:
    """The smallest cylinder grid that holds every tip position the tool can take
    with its origin inside the scaffold, for an orientation set.

    With the tool origin o inside the scaffold (``0 ≤ o_x ≤ L_s``, radial < R_s)
    and ``p = o + v_k`` at orientation k: a dexterous position lies in *every*
    cylinder ``v_k + scaffold`` (so in the one of the orientation nearest the
    set's mean, radius R_s), a maximal one in *some* (radius R_s plus the spread
    of the v_k). With ``x_c`` the region is the plane ``x = x_c``.

    Parameters
    ----------
    kind : {"dexterous", "maximal"}
    x_c : float, optional
        Return a plane grid at this x instead of a volume.
    """
    O = check_orientations(orientations)
    v = _tool_offsets(design, O)
    Rs, Ls = design.scaffold.radius, design.scaffold.length
    if kind == "dexterous":
        k = int(np.argmin(np.linalg.norm(v - v.mean(axis=0), axis=1)))
        center, radius = v[k, 1:], Rs
        x0, x1 = v[:, 0].max(), Ls + v[:, 0].min()
    elif kind == "maximal":
        center = v[:, 1:].mean(axis=0)
        radius = Rs + float(np.linalg.norm(v[:, 1:] - center, axis=1).max())
        x0, x1 = v[:, 0].min(), Ls + v[:, 0].max()
    else:
        raise ValueError(f"kind must be 'dexterous' or 'maximal', got {kind!r}")
    if x_c is not None:
        return plane_grid(x_c, radius, step, center_yz=tuple(center), max_bytes=max_bytes)
    if x1 <= x0:
        raise GridError("the orientation set is so wide that no tip position keeps the tool inside the scaffold "
                        "at every orientation")
    return cylinder_grid(radius, (x0, x1), step, center_yz=tuple(center), max_bytes=max_bytes)


def dexterous_area(design: Design, x_c: float, orientations, wrenches: WrenchSet | None = None, *,
                   step: float = 0.002, adaptive: bool = False, coarse: int = 4, method: str = "numba",
                   threads: int | None = None, inside_scaffold: bool = True) -> float:
    """Area (cm²) of the dexterous workspace's cross-section in the plane ``x = x_c`` (m).

    The fast scalar form for an optimiser: feasibility only (no margins, early
    exit), on :func:`reach_region` ``(kind="dexterous", x_c=x_c)`` at ``step`` (m).
    The full plane grid is the default: on a plane the adaptive method saves
    little (``bench/workspace.py``) and could miss a cross-section smaller than
    a coarse cell (``coarse × step``), which would flatten an optimiser's landscape.

    Examples
    --------
    >>> import numpy as np, cyclopt
    >>> from cyclopt.workspace import orientation_grid
    >>> d = cyclopt.standard_design()
    >>> p, R = cyclopt.home_pose(d)
    >>> O = orientation_grid(R, np.deg2rad(5), np.deg2rad(5), np.deg2rad(5))
    >>> dexterous_area(d, p[0], O, method="numpy") > 0
    True
    """
    grid = reach_region(design, orientations, step, kind="dexterous", x_c=x_c)
    ws = workspace(design, grid, orientations, wrenches, kind="dexterous", margins=False, adaptive=adaptive,
                   coarse=coarse, method=method, threads=threads, inside_scaffold=inside_scaffold)
    return ws.area_cm2


def dexterous_volume(design: Design, orientations, wrenches: WrenchSet | None = None, *, step: float = 0.002,
                     adaptive: bool = True, coarse: int = 8, method: str = "numba", threads: int | None = None,
                     inside_scaffold: bool = True) -> float:
    """Volume (cm³) of the dexterous workspace on :func:`reach_region` at ``step`` (m), adaptive
    by default (a workspace smaller than a coarse cell, ``coarse × step``, can be missed)."""
    grid = reach_region(design, orientations, step, kind="dexterous")
    ws = workspace(design, grid, orientations, wrenches, kind="dexterous", margins=False, adaptive=adaptive,
                   coarse=coarse, method=method, threads=threads, inside_scaffold=inside_scaffold)
    return ws.volume_cm3
