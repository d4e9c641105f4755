"""The standard configuration fitted to a task (seed §IIc): the baseline design.

:func:`place_standard` puts :func:`cyclopt.standard_design` at the task: the
*centre pose* is the tip at the task centroid with the task's mean
orientation (chordal mean of the tip rotations; its yaw and pitch are the
"mean yaw and pitch"). The standard design has two free placement
parameters, x_front (where the front triad feeds) and p_front (where it
attaches on the overtube). They are chosen so that at the centre pose the
instrument is in its *balanced* standard geometry, the same rule that
:func:`cyclopt.home_pose` uses for the tool on the axis:

- the front triad feeds at the scaffold's distal rim, ``x_front = L_s``
  (overridable), so the long front lever arm of the seed's layout is kept;
- the attachment centroid lies in the plane of the feeding-point centroid:
  ``o_x + d_x (p_front − L_att/2) = x_front − L_entry/2`` with o, d the tool
  origin and axis at the centre pose. p_front is clipped into
  ``[L_att, attachment limit]`` when the tool cannot reach the balanced value
  (the table records it).

With ``curvature="single"`` or ``"double"`` the standard's instrument has the
case's curvature, as the seed defines its comparison (§IV-C: "the tip of the
instrument is placed in the centre point of the task-space, and the mean yaw
and pitch angles from the dataset are used to set the orientation"): the
tip is at the task centroid with the task's mean rotation, and the bend
(:func:`standard_bend`) is chosen so that the overtube keeps the standard
layout, its axis parallel to the scaffold axis. Double curvature
(``R_b = R_y(ξ_y) R_z(ξ_z)``) matches both angles exactly; single curvature
(ξ_z = 0, MODEL.md) bends only about the tool's own y axis, so it matches the
pitch of the scaffold axis seen from the tip and leaves the overtube tilted by
the remaining yaw (``info["overtube_tilt"]``). The bend sits 1 mm past the
front attachment (the rule the case study uses to put a straight design into
a curved design space), unless ``bend_at`` is given.

:func:`fit_standard` then searches a grid of (L_att, L_entry), keeping
MODEL.md's constraint ``x_front − x_back ≥ max p − min p`` (``L_entry ≥
L_att``), and picks the design with the highest task coverage, then the
largest dexterous workspace (cross-section area in the plane of the task
centroid, or volume), then the largest minimum margin along the task.
Every grid point and its scores are in :attr:`StandardFit.table`.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> n = 5
>>> P = np.tile([0.13, 0.0, 0.0], (n, 1)) + np.linspace(-0.002, 0.002, n)[:, None] * [0, 1, 0]
>>> tr = Track(np.arange(n, dtype=float), P, np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)))
>>> fit = fit_standard(tr, l_att=[0.02, 0.04], l_entry=[0.04, 0.06], dexterous_range=0.05, method="numpy")
>>> fit.coverage.percent
100.0
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..data.taskspace import TaskSpace, Track
from ..design import Design, DesignError, standard_design
from ..kinematics import tool_pose_from_tip_pose
from ..manufacturing import DEFAULT_RULES, ManufacturingRules
from ..rotations import yaw_pitch_roll_from_matrix
from ..statics import PointLoad
from .analysis import reach_region, workspace
from .coverage import CoverageResult, check_task_frame, task_coverage
from .grids import GridError, check_step
from .sets import WrenchSet, mean_rotation, orientation_grid

__all__ = ["StandardFit", "place_standard", "fit_standard", "default_standard_grid", "task_track", "standard_bend"]

#: m. The curved standard's bend lies this far past its front attachment (and
#: at least this far before the tip).
BEND_GAP = 1e-3
CURVATURES = (None, "straight", "single", "double")


def task_track(task, instrument: str | None = None) -> Track:
    """The Track of ``task`` (a Track, or a TaskSpace and an instrument name)."""
    if isinstance(task, Track):
        return task
    if isinstance(task, TaskSpace):
        if instrument is None:
            if len(task.instruments) != 1:
                raise GridError(f"the task-space has instruments {task.instruments}: name one (instrument=...)")
            instrument = task.instruments[0]
        return task[instrument]
    raise TypeError(f"task must be a Track or a TaskSpace, got {type(task).__name__}")


def _centre_pose(track: Track):
    c = track.positions.mean(axis=0)
    R = mean_rotation(track.rotations)
    return c, R


def standard_bend(rotation, curvature: str) -> tuple[float, float]:
    """Bend angles that give the tip ``rotation`` with the overtube's axis along the scaffold axis.

    With the tool rotation ``R_T`` and the bend ``R_b = R_y(ξ_y) R_z(ξ_z)`` the
    tip has ``R_tip = R_T R_b``, so the overtube axis ``d = R_tip R_bᵀ e_x`` is
    the scaffold axis ``e_x`` exactly when ``R_bᵀ e_x = (cξ_y cξ_z, −cξ_y sξ_z, sξ_y)``
    equals ``a = R_tipᵀ e_x``, the scaffold axis seen from the tip. The overtube
    may roll about its axis freely (every attachment is on the axis).

    Parameters
    ----------
    rotation : (3, 3)
        The tip rotation to match (the task's mean rotation).
    curvature : {"single", "double"}
        "double": both angles, exact (``ξ_y = asin a_z``, ``ξ_z = atan2(−a_y, a_x)``).
        "single": ξ_z = 0 (MODEL.md), ``ξ_y = atan2(a_z, a_x)``: the pitch about the
        tool's own y axis, the angle that leaves the least overtube tilt,
        ``asin |a_y|`` (the yaw seen from the tip, which one bend about y cannot undo).

    Returns
    -------
    bend_y, bend_z : float
        rad.

    Examples
    --------
    >>> from cyclopt.rotations import matrix_from_yaw_pitch_roll
    >>> R = matrix_from_yaw_pitch_roll(np.radians([[6.0, -4.0, 0.0]]))[0]
    >>> [round(float(np.degrees(v)), 3) for v in standard_bend(R, "single")]
    [-4.0, 0.0]
    """
    R = np.asarray(rotation, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"rotation must have shape (3, 3), got {R.shape}")
    a = R[0, :]  # R_tipᵀ e_x
    if curvature == "double":
        return float(math.asin(np.clip(a[2], -1.0, 1.0))), float(math.atan2(-a[1], a[0]))
    if curvature == "single":
        return float(math.atan2(a[2], a[0])), 0.0
    raise ValueError(f"curvature must be 'single' or 'double', got {curvature!r}")


def place_standard(track: Track, l_att: float, l_entry: float, *, scaffold_radius: float = 0.035,
                   scaffold_length: float = 0.10, tool_length: float = 0.10, bend_at: float | None = None,
                   bend_y: float = 0.0, bend_z: float = 0.0, t_min: float = 1.0, t_max: float = 60.0,
                   x_front: float | None = None, curvature: str | None = None,
                   printable: ManufacturingRules | None = DEFAULT_RULES) -> tuple[Design, dict]:
    """The standard design for (L_att, L_entry) placed at the task's centre pose.

    ``curvature=None`` (or "straight") uses the tool as given (``bend_at``,
    ``bend_y``, ``bend_z``; by default the straight tool, which then points along
    the task's mean orientation). ``curvature="single"`` / ``"double"`` is the
    seed's §IV-C standard: the bend angles from :func:`standard_bend`, so the
    tip has the task's mean rotation at the task centroid while the overtube
    keeps the standard layout (its axis parallel to the scaffold axis; single
    curvature up to the tilt it cannot undo), and the bend ``BEND_GAP`` past the
    front attachment unless ``bend_at`` is given.

    Returns ``(design, info)`` with ``info`` holding x_front, p_front, whether
    p_front had to be clipped (``balanced``), the centre pose, the tool's
    ``bend_at``/``bend_y``/``bend_z`` and ``overtube_tilt`` (rad, angle between
    the overtube axis at the centre pose and the scaffold axis). Raises
    :class:`cyclopt.DesignError` when the parameters give no valid design
    (e.g. ``x_front − L_entry < 0``).

    ``printable`` (default :data:`cyclopt.manufacturing.DEFAULT_RULES`): the feeding
    points must lie in the rules' printable band (``ManufacturingRules.feed_band``), so
    the part can be made: ``x_front`` defaults to the band's distal end (L_s − 6.58 mm
    by default) and a back row ``x_front − L_entry`` outside the band is a DesignError.
    ``printable=None`` is the seed's standard: ``x_front`` defaults to L_s, the rim.
    """
    c, R = _centre_pose(track)
    if curvature not in CURVATURES:
        raise ValueError(f"curvature must be one of {CURVATURES}, got {curvature!r}")
    seed_curved = curvature in ("single", "double")
    if seed_curved:
        if bend_y != 0.0 or bend_z != 0.0:
            raise ValueError(f"curvature={curvature!r} sets the bend angles from the task: do not pass bend_y/bend_z")
        assert curvature is not None
        bend_y, bend_z = standard_bend(R, curvature)
    curved = bend_at is not None or seed_curved
    from ..design import Tool

    if printable is None:
        xf = scaffold_length if x_front is None else float(x_front)
    else:
        try:
            band = printable.feed_band(scaffold_length)
        except ValueError as exc:
            raise DesignError(str(exc)) from None
        xf = band[1] if x_front is None else float(x_front)
        for name, x in (("x_front", xf), ("x_back = x_front − L_entry", xf - l_entry)):
            if not band[0] - 1e-12 <= x <= band[1] + 1e-12:
                raise DesignError(f"{name} = {x * 1e3:.2f} mm lies outside the printable band "
                                  f"[{band[0] * 1e3:.2f}, {band[1] * 1e3:.2f}] mm (manufacturing rules: a hole's "
                                  f"edge must stay inside the tube)")

    def balanced(a_L):
        tool = Tool(length=tool_length, bend_at=a_L, bend_y=bend_y if curved else 0.0,
                    bend_z=bend_z if curved else 0.0)
        o, R_T = tool_pose_from_tip_pose(tool, c[None], R[None])
        o, d = o[0], R_T[0][:, 0]
        if d[0] <= 1e-6:
            raise DesignError("the task's mean orientation does not point distally (d_x ≤ 0): cannot place the "
                              "standard configuration")
        return (xf - l_entry / 2 - o[0]) / d[0] + l_att / 2, d

    if seed_curved and bend_at is None:
        # The bend just past the front attachment; p_front depends on it only through
        # the bend's (1 − cos) term, so a few fixed-point steps converge.
        limit = tool_length - 2 * BEND_GAP
        if limit < l_att:
            raise DesignError(f"L_att = {l_att:g} m leaves no room for the bend on a {tool_length:g} m tool")
        a_L = limit + BEND_GAP
        for _ in range(50):
            p_bal, d = balanced(a_L)
            new = float(np.clip(p_bal, l_att, limit)) + BEND_GAP
            if abs(new - a_L) < 1e-12:
                break
            a_L = new
        bend_at = a_L
    p_bal, d = balanced(bend_at)
    limit = tool_length if bend_at is None else bend_at  # curved ⇔ a bend position by now
    p_front = float(np.clip(p_bal, l_att, limit))
    design = standard_design(x_front=xf, l_entry=l_entry, p_front=p_front, l_att=l_att, tool_length=tool_length,
                             scaffold_radius=scaffold_radius, scaffold_length=scaffold_length, bend_at=bend_at,
                             bend_y=bend_y if curved else 0.0, bend_z=bend_z if curved else 0.0,
                             t_min=t_min, t_max=t_max)
    info = {"x_front": xf, "p_front": p_front, "p_front_balanced": float(p_bal),
            "balanced": bool(abs(p_front - p_bal) < 1e-9), "centre": c, "centre_rotation": R,
            "centre_ypr": yaw_pitch_roll_from_matrix(R), "curvature": curvature or "straight",
            "bend_at": bend_at, "bend_y": float(bend_y) if curved else 0.0,
            "bend_z": float(bend_z) if curved else 0.0,
            "overtube_tilt": float(math.acos(np.clip(d[0], -1.0, 1.0)))}
    return design, info


def default_standard_grid(scaffold_length: float = 0.10, attach_limit: float = 0.10, step: float = 0.005):
    """The default (L_att, L_entry) grid: L_att from 10 mm to the attachment limit,
    L_entry from 10 mm to L_s, both in ``step`` (5 mm), in m."""
    step = check_step(step, "grid step")
    l_att = np.arange(0.01, attach_limit + 1e-9, step)
    l_entry = np.arange(0.01, scaffold_length + 1e-9, step)
    return l_att, l_entry


@dataclass(frozen=True, eq=False)
class StandardFit:
    """The fitted standard configuration and the grid search behind it.

    Attributes
    ----------
    design : Design
    l_att, l_entry, x_front, p_front : float
        The chosen parameters, m.
    coverage : CoverageResult
        Of the chosen design.
    workspace : float
        Its dexterous workspace: cm² (``measure="area"``) or cm³.
    measure : str
    table : dict of (G,) arrays
        Every grid point: ``l_att``, ``l_entry``, ``p_front`` (m), ``valid``,
        ``balanced``, ``coverage`` (%), ``workspace`` (cm² or cm³, NaN where not
        computed), ``min_margin`` (N); ``reason`` (list of str) for skipped points.
    l_att_grid, l_entry_grid : arrays
        The grid searched, m.
    centre, centre_rotation : (3,), (3, 3)
        The task's centre pose.
    seconds : float
    """

    design: Design
    l_att: float
    l_entry: float
    x_front: float
    p_front: float
    coverage: CoverageResult
    workspace: float
    measure: str
    table: dict
    l_att_grid: np.ndarray
    l_entry_grid: np.ndarray
    centre: np.ndarray
    centre_rotation: np.ndarray
    seconds: float
    options: dict = field(default_factory=dict)

    def summary(self) -> str:
        unit = "cm²" if self.measure == "area" else "cm³"
        ypr = np.degrees(yaw_pitch_roll_from_matrix(self.centre_rotation))
        n_valid = int(np.count_nonzero(self.table["valid"]))
        return "\n".join([
            f"standard configuration fitted in {self.seconds:.2f} s",
            f"  task centre {np.round(self.centre * 1e3, 2).tolist()} mm, mean yaw {ypr[0]:.2f}°, pitch {ypr[1]:.2f}°",
            f"  grid searched: L_att {self.l_att_grid.min() * 1e3:g}..{self.l_att_grid.max() * 1e3:g} mm "
            f"({len(self.l_att_grid)} values) × L_entry {self.l_entry_grid.min() * 1e3:g}.."
            f"{self.l_entry_grid.max() * 1e3:g} mm ({len(self.l_entry_grid)} values); {n_valid} valid designs",
            f"  best: L_att {self.l_att * 1e3:g} mm, L_entry {self.l_entry * 1e3:g} mm, x_front "
            f"{self.x_front * 1e3:g} mm, p_front {self.p_front * 1e3:.3f} mm",
            f"  {self.coverage.summary()}",
            f"  dexterous workspace {self.workspace:.3f} {unit}",
        ])

    def table_text(self) -> str:
        """The grid as text: one row per (L_att, L_entry)."""
        unit = "cm2" if self.measure == "area" else "cm3"
        rows = [f"{'L_att mm':>9} {'L_entry mm':>10} {'p_front mm':>10} {'coverage %':>10} {'ws ' + unit:>9} "
                f"{'min margin N':>12}  note"]
        t = self.table
        for i in range(len(t["l_att"])):
            note = t["reason"][i] or ("" if t["balanced"][i] else "p_front clipped")
            rows.append(f"{t['l_att'][i] * 1e3:9.1f} {t['l_entry'][i] * 1e3:10.1f} {t['p_front'][i] * 1e3:10.2f} "
                        f"{t['coverage'][i]:10.2f} {t['workspace'][i]:9.3f} {t['min_margin'][i]:12.3f}  {note}")
        return "\n".join(rows)


def fit_standard(task, *, instrument: str | None = None, scaffold_radius: float = 0.035,
                 scaffold_length: float = 0.10, tool_length: float = 0.10, bend_at: float | None = None,
                 bend_y: float = 0.0, bend_z: float = 0.0, t_min: float = 1.0, t_max: float = 60.0,
                 l_att=None, l_entry=None, x_front: float | None = None,
                 weights: PointLoad | list[PointLoad] | None = None, loads: str = "measured",
                 dexterous_range: float = math.radians(15), orientation_step: float = math.radians(5),
                 workspace_step: float = 0.002, measure: str = "area", enforce_x_distance: bool = True,
                 method: str = "numba", threads: int | None = None, curvature: str | None = None,
                 printable: ManufacturingRules | None = DEFAULT_RULES, admissible=None) -> StandardFit:
    """Fit the standard configuration to a task by a grid search over L_att and L_entry.

    Parameters
    ----------
    task : Track or TaskSpace
        The task-space in S (SI); with a TaskSpace, ``instrument`` names the track.
    scaffold_radius, scaffold_length, tool_length, bend_at, bend_y, bend_z : float
        Scaffold and tool model, m and rad (``bend_at=None``: straight tool).
    t_min, t_max : float
        Tension limits, N.
    l_att, l_entry : sequence of float, optional
        The grid, m (default :func:`default_standard_grid`: 10 mm to the limit in 5 mm).
    x_front : float, optional
        Front feeding x, m (default: the printable band's distal end, L_s − 6.58 mm with the
        default rules; L_s, the scaffold's distal rim, with ``printable=None``).
    weights : PointLoad or list, optional
        Point loads on the tool for coverage and the workspace (e.g. its weight).
    loads : {"measured", "zero"}
        The tip loads used for coverage.
    dexterous_range, orientation_step : float
        The dexterous orientation set: yaw and pitch ± ``dexterous_range`` about the
        task's mean orientation, in ``orientation_step`` (rad).
    workspace_step : float
        Grid step for the dexterous workspace, m.
    measure : {"area", "volume"}
        Dexterous cross-section area in the plane x = task centroid x (cm²), or volume (cm³).
    enforce_x_distance : bool
        Skip grid points with L_entry < L_att (MODEL.md: x_front − x_back ≥ max p − min p).
    method : {"numba", "numpy"}
    curvature : {None, "straight", "single", "double"}
        None/"straight" (default): the tool as given by ``bend_at``/``bend_y``/``bend_z``
        (the straight tool by default). "single"/"double": the seed's §IV-C standard
        for a curved case, the bend set from the task's mean rotation
        (:func:`standard_bend`, see :func:`place_standard`); ``bend_y``/``bend_z``
        must then stay 0.
    printable : ManufacturingRules or None
        Feeding points within the rules' printable band (:func:`place_standard`); None:
        the seed's standard (x_front at the rim).
    admissible : callable, optional
        ``admissible(design) -> str``: why a grid point's design is not admissible (e.g. a
        constraint it breaks on the task), "" when it is; such points are skipped with that
        reason, so the fit is restricted to admissible designs. None: every valid design counts.

    Returns
    -------
    StandardFit
    """
    t0 = time.perf_counter()
    track = task_track(task, instrument)
    if len(track) == 0:
        raise GridError("the task-space track has no samples")
    if measure not in ("area", "volume"):
        raise ValueError(f"measure must be 'area' or 'volume', got {measure!r}")
    if curvature not in CURVATURES:
        raise ValueError(f"curvature must be one of {CURVATURES}, got {curvature!r}")
    seed_curved = curvature in ("single", "double")
    attach_limit = bend_at if bend_at is not None else tool_length
    if seed_curved and bend_at is None:
        attach_limit = tool_length - 2 * BEND_GAP
    if l_att is None or l_entry is None:
        da, de = default_standard_grid(scaffold_length, attach_limit)
        l_att = da if l_att is None else l_att
        l_entry = de if l_entry is None else l_entry
    l_att = np.atleast_1d(np.asarray(l_att, dtype=float))
    l_entry = np.atleast_1d(np.asarray(l_entry, dtype=float))
    for name, g in (("l_att", l_att), ("l_entry", l_entry)):
        if g.size == 0:
            raise GridError(f"{name}: the grid is empty")
        if np.any(~np.isfinite(g)) or np.any(g <= 0):
            raise GridError(f"{name}: grid values must be positive lengths in m, got {g.tolist()}")
        if np.any(g > 1.0):
            raise GridError(f"{name}: grid values {g.max():g} m are implausibly large; lengths are in metres (SI)")
    # A temporary design with the scaffold and tool, only to check the task's frame.
    probe = standard_design(x_front=scaffold_length, l_entry=min(0.01, scaffold_length), p_front=attach_limit,
                            l_att=min(0.01, attach_limit), tool_length=tool_length, scaffold_radius=scaffold_radius,
                            scaffold_length=scaffold_length, bend_at=bend_at,
                            bend_y=bend_y if bend_at is not None else 0.0,
                            bend_z=bend_z if bend_at is not None else 0.0, t_min=t_min, t_max=t_max)
    check_task_frame(track, probe)
    centre, R_c = _centre_pose(track)
    O = orientation_grid(R_c, dexterous_range, dexterous_range, orientation_step)
    W = WrenchSet.zero().with_weights(weights) if weights else WrenchSet.zero()

    rows: dict[str, list] = {k: [] for k in ("l_att", "l_entry", "p_front", "valid", "balanced", "coverage", "workspace",
                            "min_margin", "reason")}
    best = None
    best_key = None
    for la in l_att:
        for le in l_entry:
            rows["l_att"].append(float(la))
            rows["l_entry"].append(float(le))
            reason = ""
            design = None
            if enforce_x_distance and le < la - 1e-12:
                reason = "L_entry < L_att (x-distance constraint)"
            else:
                try:
                    design, info = place_standard(track, la, le, scaffold_radius=scaffold_radius,
                                                  scaffold_length=scaffold_length, tool_length=tool_length,
                                                  bend_at=bend_at, bend_y=bend_y, bend_z=bend_z, t_min=t_min,
                                                  t_max=t_max, x_front=x_front, curvature=curvature,
                                                  printable=printable)
                except DesignError as exc:
                    reason = str(exc).splitlines()[-1].strip()
                if design is not None and admissible is not None:
                    reason = admissible(design)
                    if reason:
                        design = None
            if design is None:
                rows["p_front"].append(math.nan)
                rows["valid"].append(False)
                rows["balanced"].append(False)
                rows["coverage"].append(math.nan)
                rows["workspace"].append(math.nan)
                rows["min_margin"].append(math.nan)
                rows["reason"].append(reason)
                continue
            cov = task_coverage(design, track, weights=weights, loads=loads, method=method, threads=threads,
                                check_frame=False)
            if measure == "area":  # the full plane: cheap, and nothing small is missed
                grid = reach_region(design, O, workspace_step, kind="dexterous", x_c=float(centre[0]))
            else:
                grid = reach_region(design, O, workspace_step, kind="dexterous")
            ws = workspace(design, grid, O, W, kind="dexterous", margins=False, adaptive=measure == "volume",
                           coarse=8, method=method, threads=threads)
            size = ws.measure
            rows["p_front"].append(info["p_front"])
            rows["valid"].append(True)
            rows["balanced"].append(info["balanced"])
            rows["coverage"].append(cov.percent)
            rows["workspace"].append(size)
            rows["min_margin"].append(cov.min_margin)
            rows["reason"].append("")
            key = (cov.percent, size, cov.min_margin)
            if best_key is None or key > best_key:
                best_key = key
                best = (design, info, cov, size, float(la), float(le))
    if best is None:
        raise GridError("no point of the (L_att, L_entry) grid gives a valid standard design: "
                        + "; ".join(sorted(set(r for r in rows["reason"] if r))))
    table = {k: (np.array(v) if k != "reason" else v) for k, v in rows.items()}
    design, info, cov, size, la, le = best
    return StandardFit(design=design, l_att=la, l_entry=le, x_front=info["x_front"], p_front=info["p_front"],
                       coverage=cov, workspace=float(size), measure=measure, table=table, l_att_grid=l_att,
                       l_entry_grid=l_entry, centre=centre, centre_rotation=R_c,
                       seconds=time.perf_counter() - t0,
                       options={"dexterous_range": dexterous_range, "orientation_step": orientation_step,
                                "workspace_step": workspace_step, "loads": loads, "method": method,
                                "curvature": curvature or "straight", "bend_at": info["bend_at"],
                                "bend_y": info["bend_y"], "bend_z": info["bend_z"],
                                "overtube_tilt": info["overtube_tilt"]})
