"""Regular grids of tip positions: a box, a cylinder (the scaffold and the
region in front of it) and a plane cross-section, all in S and in metres.

A :class:`Grid` is a lattice ``origin + step * index`` with a boolean
``domain`` saying which lattice nodes belong to the region (a cylinder is the
nodes of its bounding box that lie inside it). A plane grid has one node
along x. ``np.asarray(grid)`` gives the ``(M, 3)`` in-domain points, so a grid
can be passed wherever positions are expected.

Examples
--------
>>> g = box_grid((0.0, -0.01, -0.01), (0.02, 0.01, 0.01), 0.005)
>>> g.shape, len(g)
((5, 5, 5), 125)
>>> plane_grid(0.12, 0.035, 0.002).dims
2
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Grid",
    "GridError",
    "box_grid",
    "cylinder_grid",
    "plane_grid",
    "scaffold_grid",
    "front_grid",
    "estimate_grid_bytes",
    "check_step",
]

#: Bytes held per lattice node by a workspace: domain and mask (1 each),
#: margin (8), and the node's position when the in-domain points are listed (24).
BYTES_PER_NODE = 34
#: A step at or above this (m) is almost surely millimetres given as metres.
_MAX_PLAUSIBLE_STEP = 0.1


class GridError(ValueError):
    """A grid or orientation/wrench set is invalid (empty, inverted, too large...)."""


def _memory_limit() -> int:
    """Default cap on a grid's memory: a quarter of the physical memory, at most 8 GiB."""
    try:
        phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        phys = 8 << 30
    return int(min(phys // 4, 8 << 30))


def estimate_grid_bytes(shape) -> int:
    """Memory a workspace on a lattice of ``shape`` nodes needs, in bytes (an estimate)."""
    return int(math.prod(int(s) for s in shape)) * BYTES_PER_NODE


def _fmt_bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if b < 1024 or unit == "TiB":
            return f"{b:.1f} {unit}"
        b /= 1024
    return f"{b:.1f} TiB"  # pragma: no cover


def check_step(step, name: str = "step") -> float:
    """Validate a grid resolution in metres; return it as float."""
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise GridError(f"{name} must be a number (m), got {step!r}") from None
    if not math.isfinite(step) or step <= 0:
        raise GridError(f"{name} must be a positive resolution in metres, got {step!r}")
    if step >= _MAX_PLAUSIBLE_STEP:
        raise GridError(
            f"{name} = {step!r} m is implausibly coarse for a CYCLOPS workspace; steps are in metres "
            f"(SI), not millimetres: did you mean {step / 1000:g}?"
        )
    return step


def _check_range(lo: float, hi: float, name: str) -> tuple[float, float]:
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise GridError(f"{name}: range bounds must be finite, got ({lo!r}, {hi!r})")
    if hi < lo:
        raise GridError(f"{name}: inverted range ({lo!r}, {hi!r}) m: the lower bound is above the upper")
    if hi == lo:
        raise GridError(f"{name}: empty range ({lo!r}, {hi!r}) m")
    for v in (lo, hi):
        if abs(v) > 1.0:
            raise GridError(f"{name}: bound {v!r} m is implausibly large; grids are in metres (SI), not millimetres")
    return lo, hi


def _n_nodes(lo: float, hi: float, step: float) -> int:
    # Nodes lo, lo+step, ... up to hi (inclusive, with round-off slack).
    return int(math.floor((hi - lo) / step + 1e-9)) + 1


@dataclass(frozen=True, eq=False)
class Grid:
    """A lattice of tip positions ``origin + step * (i, j, k)`` with a region mask.

    Attributes
    ----------
    origin : (3,)
        Position of node (0, 0, 0), m.
    step : float
        Node spacing, m.
    domain : (nx, ny, nz) bool
        Which nodes belong to the region.
    dims : int
        3 for a volume, 2 for a plane (``nx == 1``): the measure of one node is
        ``step ** dims``.
    """

    origin: np.ndarray
    step: float
    domain: np.ndarray
    dims: int = 3

    def __post_init__(self):
        origin = np.asarray(self.origin, dtype=float).reshape(3)
        domain = np.asarray(self.domain, dtype=bool)
        if domain.ndim != 3:
            raise GridError(f"Grid.domain must be 3-D (nx, ny, nz), got shape {domain.shape}")
        if self.dims not in (2, 3) or (self.dims == 2 and domain.shape[0] != 1):
            raise GridError("Grid.dims must be 3, or 2 for a plane grid with one node along x")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "domain", domain)
        object.__setattr__(self, "step", float(self.step))

    @property
    def shape(self) -> tuple[int, int, int]:
        nx, ny, nz = (int(s) for s in self.domain.shape)
        return nx, ny, nz

    @property
    def cell_measure(self) -> float:
        """Volume (m³) or area (m²) that one node stands for."""
        return self.step**self.dims

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The node coordinates along x, y, z, m."""
        return tuple(self.origin[a] + self.step * np.arange(self.shape[a]) for a in range(3))

    def positions(self, index) -> np.ndarray:
        """``index : (M, 3)`` integer node indices → ``(M, 3)`` positions, m."""
        return self.origin + self.step * np.asarray(index, dtype=float)

    @property
    def points(self) -> np.ndarray:
        """``(M, 3)`` positions of the in-domain nodes (C order), m."""
        return self.positions(np.argwhere(self.domain))

    def __array__(self, dtype=None, copy=None):
        pts = self.points
        return pts if dtype is None else pts.astype(dtype)

    def __len__(self) -> int:
        return int(np.count_nonzero(self.domain))

    def __repr__(self) -> str:
        kind = "plane" if self.dims == 2 else "volume"
        return (f"Grid({kind}, shape={self.shape}, step={self.step * 1e3:g} mm, nodes={len(self)}, "
                f"origin={np.round(self.origin * 1e3, 3).tolist()} mm)")


def _make(origin, step, shape, inside, dims, max_bytes):
    need = estimate_grid_bytes(shape)
    limit = _memory_limit() if max_bytes is None else int(max_bytes)
    if need > limit:
        n = math.prod(shape)
        raise GridError(
            f"grid of {shape[0]}×{shape[1]}×{shape[2]} = {n:.3g} nodes at {step * 1e3:g} mm would need about "
            f"{_fmt_bytes(need)} (limit {_fmt_bytes(limit)}); use a coarser step, a smaller region, "
            f"or pass max_bytes"
        )
    return Grid(origin=np.asarray(origin, float), step=step, domain=inside, dims=dims)


def box_grid(lower, upper, step, *, max_bytes: int | None = None) -> Grid:
    """Nodes of the box ``lower ≤ p ≤ upper`` (m) at ``step`` (m).

    Parameters
    ----------
    lower, upper : (3,)
        Opposite corners, m. A range with ``lower == upper`` on x gives a plane.
    step : float
        Resolution, m.
    max_bytes : int, optional
        Memory cap (default: a quarter of the physical memory, at most 8 GiB).

    Examples
    --------
    >>> box_grid((0, 0, 0), (0.01, 0.01, 0.01), 0.001).shape
    (11, 11, 11)
    """
    step = check_step(step)
    lower = np.asarray(lower, dtype=float).reshape(3)
    upper = np.asarray(upper, dtype=float).reshape(3)
    shape = []
    dims = 3
    for a, name in enumerate("xyz"):
        if a == 0 and lower[0] == upper[0]:
            shape.append(1)
            dims = 2
            continue
        lo, hi = _check_range(lower[a], upper[a], f"box {name} range")
        shape.append(_n_nodes(lo, hi, step))
    nodes = tuple(shape)
    _make(lower, step, nodes, np.zeros((1, 1, 1), bool), dims, max_bytes)  # size check before allocating
    return _make(lower, step, nodes, np.ones(nodes, bool), dims, max_bytes)


def cylinder_grid(radius, x_range, step, *, center_yz=(0.0, 0.0), max_bytes: int | None = None) -> Grid:
    """Nodes within ``radius`` of the axis line through ``center_yz`` parallel to x,
    for ``x_range[0] ≤ x ≤ x_range[1]`` (m).

    The lattice is centred on the axis in y and z, so a design symmetric under a
    rotation about the axis sees a grid symmetric under 90° rotations.

    Examples
    --------
    >>> g = cylinder_grid(0.01, (0.0, 0.02), 0.005)
    >>> g.shape
    (5, 5, 5)
    """
    step = check_step(step)
    radius = float(radius)
    if not (math.isfinite(radius) and radius > 0):
        raise GridError(f"cylinder radius must be positive (m), got {radius!r}")
    if radius > 1.0:
        raise GridError(f"cylinder radius {radius!r} m is implausibly large; grids are in metres (SI)")
    x0, x1 = _check_range(x_range[0], x_range[1], "cylinder x range")
    nyz = int(math.floor(radius / step + 1e-9))
    nx = _n_nodes(x0, x1, step)
    shape = (nx, 2 * nyz + 1, 2 * nyz + 1)
    origin = np.array([x0, center_yz[0] - nyz * step, center_yz[1] - nyz * step])
    _make(origin, step, shape, np.zeros((1, 1, 1), bool), 3, max_bytes)
    r = step * np.arange(-nyz, nyz + 1)
    disc = (r[:, None] ** 2 + r[None, :] ** 2) <= radius**2 * (1 + 1e-12)
    return _make(origin, step, shape, np.broadcast_to(disc, shape).copy(), 3, max_bytes)


def plane_grid(x_c, radius, step, *, center_yz=(0.0, 0.0), square: bool = False,
               max_bytes: int | None = None) -> Grid:
    """Nodes of the plane ``x = x_c`` within ``radius`` of ``center_yz`` (a disc),
    or within the square of half-side ``radius`` with ``square=True``.

    Its ``dims`` is 2: workspaces on it report an area.

    Examples
    --------
    >>> g = plane_grid(0.12, 0.004, 0.002)
    >>> len(g), g.shape
    (13, (1, 5, 5))
    """
    step = check_step(step)
    radius = float(radius)
    if not (math.isfinite(radius) and radius > 0):
        raise GridError(f"plane radius must be positive (m), got {radius!r}")
    if radius > 1.0:
        raise GridError(f"plane radius {radius!r} m is implausibly large; grids are in metres (SI)")
    x_c = float(x_c)
    if not math.isfinite(x_c) or abs(x_c) > 1.0:
        raise GridError(f"plane x_c = {x_c!r} m is not a plausible position in metres")
    n = int(math.floor(radius / step + 1e-9))
    shape = (1, 2 * n + 1, 2 * n + 1)
    origin = np.array([x_c, center_yz[0] - n * step, center_yz[1] - n * step])
    r = step * np.arange(-n, n + 1)
    if square:
        inside = np.ones(shape, bool)
    else:
        inside = ((r[:, None] ** 2 + r[None, :] ** 2) <= radius**2 * (1 + 1e-12))[None]
    return _make(origin, step, shape, inside, 2, max_bytes)


def scaffold_grid(design, step, *, front: float | None = None, radius: float | None = None,
                  max_bytes: int | None = None) -> Grid:
    """The scaffold's cylinder and the region in front of it: radius R_s about the
    axis, ``0 ≤ x ≤ L_s + front`` (``front`` defaults to the tool length, the
    farthest a tip can reach past the scaffold while the tool origin stays inside).
    """
    front = design.tool.length if front is None else float(front)
    if front < 0:
        raise GridError(f"front must be non-negative (m), got {front!r}")
    r = design.scaffold.radius if radius is None else radius
    return cylinder_grid(r, (0.0, design.scaffold.length + front), step, max_bytes=max_bytes)


def front_grid(design, step, *, depth: float | None = None, radius: float | None = None,
               max_bytes: int | None = None) -> Grid:
    """Only the region in front of the scaffold: radius R_s, ``L_s ≤ x ≤ L_s + depth``
    (``depth`` defaults to the tool length)."""
    depth = design.tool.length if depth is None else float(depth)
    r = design.scaffold.radius if radius is None else radius
    L = design.scaffold.length
    return cylinder_grid(r, (L, L + depth), step, max_bytes=max_bytes)
