"""Placing a task in the scaffold: a rigid move of a task-space into S where the standard configuration wants it.

The standard configuration (seed §IIc, :mod:`cyclopt.workspace.standard`)
is built around the task's *centre pose* (the tip at the centroid of the
tip positions, with the chordal mean of the tip rotations), and its home
pose has the tool on the scaffold axis pointing distally (``R_T = I``,
:func:`cyclopt.home_pose`). The case study's baseline "places the task
conveniently for the standard configuration" by moving its centroid onto
the scaffold axis. :func:`place_taskspace` does this for any task-space:

1. the *mean tool axis* ``d`` is the overtube axis at the centre pose
   (``R_T = R_c R_bᵀ``, ``d = R_T e_x``; for a straight tool the tip's x axis);
2. the rotation ``Q`` is the shortest rotation taking ``d`` onto the
   scaffold axis ``+x``, followed by the roll about ``+x`` that brings
   ``up`` (a recording-frame direction, optional) as close to ``+z`` as
   possible;
3. the translation puts the tip centroid at ``centroid`` (default
   ``(0.12, 0, 0)`` m: on the axis, 20 mm beyond a 100 mm scaffold; the
   same default as the ingest registration).

Every sample moves rigidly: ``p' = Q p + t``, ``R_tip' = Q R_tip``, and
loads (in S) rotate with the scene, ``f' = Q f``, ``τ' = Q τ``. The move is
recorded in ``meta["placement"]`` (a list: placements compose). The chordal
mean is equivariant (``mean(Q R) = Q mean(R)``), so after the move the
centre pose's tool axis is exactly ``+x``.

Examples
--------
>>> import numpy as np
>>> from cyclopt.data.taskspace import TaskSpace, Track
>>> from cyclopt.rotations import matrix_from_yaw_pitch_roll
>>> R = np.tile(matrix_from_yaw_pitch_roll([0.3, -0.2, 0.0]), (4, 1, 1))
>>> P = np.array([[0.5, 0.1, 0.0], [0.5, 0.11, 0.0], [0.51, 0.1, 0.0], [0.5, 0.1, 0.01]])
>>> ts = TaskSpace({"left": Track(np.arange(4.0), P, R, np.zeros((4, 3)))})
>>> placed, rep = place_taskspace(ts, coverage=False)
>>> (placed["left"].centroid.round(12) + 0.0).tolist(), (placed["left"].rotations[0][:, 0].round(12) + 0.0).tolist()
([0.12, 0.0, 0.0], [1.0, 0.0, 0.0])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..data.taskspace import TaskSpace, Track, jsonable
from ..defaults import TOOL_LENGTH_MM

__all__ = [
    "DEFAULT_CENTROID",
    "PlacementReport",
    "mean_tool_axis",
    "place_taskspace",
    "register_taskspace",
    "rotation_onto_x",
    "standard_coverage",
    "transform_taskspace",
]

#: Where :func:`place_taskspace` puts the tip centroid by default, m in S.
DEFAULT_CENTROID = (0.12, 0.0, 0.0)


def transform_taskspace(ts: TaskSpace, rotation, translation, *, meta: dict | None = None) -> TaskSpace:
    """Move every track rigidly: ``p' = R p + t``, ``R_tip' = R R_tip``, ``f' = R f``, ``τ' = R τ``.

    Parameters
    ----------
    ts : TaskSpace
    rotation : (3, 3)
    translation : (3,)
        m.
    meta : dict, optional
        The new task-space's metadata (default: a copy of ``ts.meta``).

    Examples
    --------
    >>> import numpy as np
    >>> t = Track(np.arange(1.0), [[0.1, 0.0, 0.0]], np.eye(3)[None], [[1.0, 0.0, 0.0]])
    >>> Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> out = transform_taskspace(TaskSpace({"a": t}), Rz, [0.0, 0.0, 0.5])
    >>> out["a"].positions.round(12).tolist(), out["a"].forces.round(12).tolist()
    ([[0.0, 0.1, 0.5]], [[0.0, 1.0, 0.0]])
    """
    Q = np.asarray(rotation, dtype=float)
    t = np.asarray(translation, dtype=float)
    if Q.shape != (3, 3) or t.shape != (3,):
        raise ValueError(f"rotation must be (3, 3) and translation (3,), got {Q.shape} and {t.shape}")
    if not np.allclose(Q.T @ Q, np.eye(3), atol=1e-9) or np.linalg.det(Q) < 0:
        raise ValueError("rotation is not a proper rotation matrix")
    tracks = {}
    for k, tr in ts.tracks.items():
        tracks[k] = Track(tr.times, tr.positions @ Q.T + t, Q @ tr.rotations, tr.forces @ Q.T, tr.torques @ Q.T)
    return TaskSpace(tracks, dict(ts.meta) if meta is None else meta)


def _tool(tool_length, bend_at, bend_y, bend_z):
    from ..design import Tool

    curved = bend_at is not None
    return Tool(length=tool_length, bend_at=bend_at, bend_y=bend_y if curved else 0.0,
                bend_z=bend_z if curved else 0.0)


def mean_tool_axis(positions, rotations, tool=None) -> np.ndarray:
    """The overtube axis ``d (3,)`` at the centre pose (tip centroid, chordal mean rotation).

    Parameters
    ----------
    positions : (N, 3)
    rotations : (N, 3, 3)
        Tip rotations.
    tool : cyclopt.design.Tool, optional
        The tool model (default: straight, so ``d`` is the mean tip x axis).
    """
    from ..kinematics import tool_pose_from_tip_pose
    from .sets import mean_rotation

    R_c = mean_rotation(rotations)
    if tool is None:
        return R_c[:, 0].copy()
    c = np.asarray(positions, float).mean(axis=0)
    _, R_T = tool_pose_from_tip_pose(tool, c[None], R_c[None])
    return R_T[0][:, 0].copy()


def rotation_onto_x(d, up=None) -> np.ndarray:
    """The rotation ``Q (3, 3)`` with ``Q d = +x``: the shortest one, then a roll about ``+x``
    bringing ``Q up`` as close to ``+z`` as possible (``up=None``: no roll).

    Examples
    --------
    >>> Q = rotation_onto_x([0.0, 0.0, -1.0], up=[0.0, 1.0, 0.0])
    >>> (Q @ [0.0, 0.0, -1.0]).round(12).tolist(), (Q @ [0.0, 1.0, 0.0]).round(12).tolist()
    ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    """
    d = np.asarray(d, float)
    n = np.linalg.norm(d)
    if not n > 0 or not np.all(np.isfinite(d)):
        raise ValueError(f"tool axis must be a non-zero finite 3-vector, got {d!r}")
    d = d / n
    x = np.array([1.0, 0.0, 0.0])
    v = np.cross(d, x)
    s, c = np.linalg.norm(v), float(d @ x)
    if s < 1e-12:
        if c > 0:
            Q = np.eye(3)
        else:  # antiparallel: half a turn about z (keeps z)
            Q = np.diag([-1.0, -1.0, 1.0])
    else:
        k = v / s
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        Q = np.eye(3) + s * K + (1 - c) * K @ K
    if up is not None:
        u = Q @ np.asarray(up, float)
        r = math.hypot(u[1], u[2])
        if r < 1e-6:
            raise ValueError(f"up axis {up!r} is parallel to the tool axis: it cannot fix the roll")
        a = math.atan2(u[1], u[2])  # roll about x by +a takes (u_y, u_z) to (0, r)
        Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        Q = Rx @ Q
    return Q


def register_taskspace(ts: TaskSpace, *, view_axis=None, up_axis="+y", centroid=DEFAULT_CENTROID,
                       rotation=None, translation=None) -> TaskSpace:
    """Apply ingest's registration (:class:`cyclopt.data.pipeline.RegistrationOptions` semantics) to a task-space.

    ``view_axis`` (+ ``up_axis``, ``centroid`` m in S): S's x is the view axis,
    z the up axis, and the centroid of all tip samples goes to ``centroid``
    (:func:`cyclopt.data.processing.registration_from_view`). Or ``rotation``
    (scalar-first quaternion) + ``translation`` (m). The registration is
    recorded in ``meta["registration"]`` (an earlier one is kept under
    ``registration_before``).
    """
    from ..rotations import matrix_from_quaternion
    from ..data.processing import Registration, registration_from_view

    if view_axis is not None:
        if rotation is not None or translation is not None:
            raise ValueError("registration: give rotation+translation or view_axis, not both")
        allp = np.concatenate([t.positions for t in ts.tracks.values()])
        if not len(allp):
            raise ValueError("no tip samples to compute the task centroid")
        reg = registration_from_view(view_axis, allp.mean(axis=0), centroid, up_axis)
    elif rotation is not None or translation is not None:
        reg = Registration(matrix_from_quaternion(np.asarray(rotation or (1, 0, 0, 0), float)),
                           np.asarray(translation or (0, 0, 0), float), "given", {})
    else:
        return ts
    meta = dict(ts.meta)
    if "registration" in meta:
        meta["registration_before"] = meta["registration"]
    meta["registration"] = jsonable(reg.to_dict())
    meta["frame"] = "S"
    return transform_taskspace(ts, reg.rotation, reg.translation, meta=meta)


def standard_coverage(track: Track, *, scaffold_radius: float, tool_length: float = TOOL_LENGTH_MM / 1000,
                      bend_at: float | None = None, bend_y: float = 0.0, bend_z: float = 0.0,
                      **fit_options) -> tuple[float | None, str]:
    """Task coverage (%) of the standard configuration fitted to ``track``, and a note.

    Uses :func:`cyclopt.workspace.standard.fit_standard` with the measurement defaults
    (:func:`cyclopt.defaults.standard_fit_options`: the standard's L_att × L_entry grid, ±yaw/pitch,
    orientation step, grid step; scaffold length 100 mm; measured loads), the studies' defaults too,
    unless ``fit_options`` override them. A task the standard cannot be placed at (not in S,
    pointing backwards, no valid grid point) gives ``(None, reason)``.
    """
    from ..defaults import standard_fit_options
    from ..design import DesignError
    from .grids import GridError
    from .standard import fit_standard

    opts: dict[str, Any] = standard_fit_options()
    opts.update(fit_options)
    try:
        fit = fit_standard(track, scaffold_radius=scaffold_radius, tool_length=tool_length, bend_at=bend_at,
                           bend_y=bend_y, bend_z=bend_z, **opts)
    except (GridError, DesignError) as exc:
        return None, str(exc).splitlines()[0]
    return float(fit.coverage.percent), (f"standard L_att {fit.l_att * 1e3:g} mm, L_entry {fit.l_entry * 1e3:g} mm, "
                                         f"dexterous area {fit.workspace:.2f} cm²")


@dataclass(frozen=True, eq=False)
class PlacementReport:
    """What :func:`place_taskspace` did.

    Attributes
    ----------
    transforms : dict
        Per instrument, ``(rotation (3, 3), translation (3,))`` with ``p' = Q p + t``
        (one shared transform unless placed ``each``).
    reference : str
        The samples the transform was computed from (an instrument, ``"all"`` or ``"each"``).
    centroid_before, centroid_after : dict of (3,)
        Per instrument tip centroid, m.
    axis_before, axis_after : dict of (3,)
        Per instrument mean tool axis.
    outside_bowel : dict of int
        Per instrument, samples after the move farther from the scaffold axis than the bowel radius.
    coverage_before, coverage_after : dict of (float or None, str)
        Per instrument standard coverage (%) and a note (:func:`standard_coverage`); empty without coverage.
    roll_search : dict
        With ``roll_step``: per group of instruments, the rolls tried (deg), their mean
        coverage (%) and the chosen roll.
    bowel_diameter : float
        m.
    """

    transforms: dict
    reference: str
    centroid_before: dict
    centroid_after: dict
    axis_before: dict
    axis_after: dict
    outside_bowel: dict
    bowel_diameter: float
    coverage_before: dict = field(default_factory=dict)
    coverage_after: dict = field(default_factory=dict)
    roll_search: dict = field(default_factory=dict)

    def rotation_deg(self, instrument: str) -> float:
        """Angle of the rotation applied to ``instrument``, degrees."""
        Q = self.transforms[instrument][0]
        return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(Q) - 1) / 2))))

    def translation_mm(self, instrument: str) -> np.ndarray:
        """``(3,)`` how far the instrument's tip centroid moved, mm."""
        return (np.asarray(self.centroid_after[instrument]) - np.asarray(self.centroid_before[instrument])) * 1e3

    def to_dict(self) -> dict:
        return jsonable({
            "reference": self.reference, "bowel_diameter_m": self.bowel_diameter,
            "instruments": {k: {"rotation": self.transforms[k][0], "translation_m": self.transforms[k][1],
                                "rotation_deg": self.rotation_deg(k), "centroid_before_m": self.centroid_before[k],
                                "centroid_after_m": self.centroid_after[k], "tool_axis_before": self.axis_before[k],
                                "tool_axis_after": self.axis_after[k], "outside_bowel": self.outside_bowel[k],
                                "standard_coverage_before_pct": self.coverage_before.get(k, (None, ""))[0],
                                "standard_coverage_after_pct": self.coverage_after.get(k, (None, ""))[0]}
                            for k in self.transforms},
        })

    def summary(self) -> str:
        lines = [f"placement (transform from {self.reference}; p' = Q p + t):"]
        for names, r in self.roll_search.items():
            cov = r["mean_coverage_pct"]
            lines.append(f"  roll about the axis searched for {names}: {len(cov)} rolls, "
                         f"{r['roll_deg'][0]:g}..{r['roll_deg'][-1]:g}°, standard coverage "
                         f"{min(cov):.1f}..{max(cov):.1f} %; "
                         f"chosen {r['chosen_roll_deg']:g}°")
        for k in self.transforms:
            c0 = np.round(np.asarray(self.centroid_before[k]) * 1e3, 2).tolist()
            c1 = np.round(np.asarray(self.centroid_after[k]) * 1e3, 2).tolist()
            mv = np.round(self.translation_mm(k), 2).tolist()
            lines.append(f"  {k}: centroid {c0} → {c1} mm (moved {mv} mm, {np.linalg.norm(mv):.2f} mm), "
                         f"rotated {self.rotation_deg(k):.2f}°, tool axis "
                         f"{np.round(self.axis_before[k], 3).tolist()} → {np.round(self.axis_after[k], 3).tolist()}")
            lines.append(f"  {k}: {self.outside_bowel[k]} samples outside the bowel "
                         f"(radius {self.bowel_diameter * 500:g} mm about the scaffold axis)")
            if k in self.coverage_before:
                lines.append(f"  {k}: coverage of the standard configuration: before {_pct(self.coverage_before[k])}, "
                             f"after {_pct(self.coverage_after[k])}")
        return "\n".join(lines)


def _pct(cv):
    v, note = cv
    return f"n/a ({note})" if v is None else f"{v:.1f} % ({note})"


def place_taskspace(ts: TaskSpace, *, instrument: str | None = None, each: bool = False,
                    centroid=DEFAULT_CENTROID, up=None, tool_length: float = 0.10, bend_at: float | None = None,
                    bend_y: float = 0.0, bend_z: float = 0.0, bowel_diameter: float = 0.07,
                    coverage: bool = True, roll_step: float | None = None,
                    **fit_options) -> tuple[TaskSpace, PlacementReport]:
    """Move a task so its tip centroid and mean tool axis sit where the standard configuration wants them.

    Parameters
    ----------
    ts : TaskSpace
        In any frame (SI).
    instrument : str, optional
        The track the transform is computed from; it is applied to every
        track, so the instruments keep their relative pose. Default: all
        samples of all tracks pooled (centroid of all tips; mean axis from
        the chordal mean of all tip rotations).
    each : bool
        Place every track on its own (its own transform; the instruments'
        relative pose is not kept). Excludes ``instrument``.
    centroid : (3,)
        Where the tip centroid goes in S, m (default on the axis, x = 120 mm).
    up : (3,) or str, optional
        A recording-frame direction (``"+y"``, a vector) to turn as close to
        S's ``+z`` as the alignment allows (fixes the roll about the axis);
        default: the shortest rotation.
    tool_length, bend_at, bend_y, bend_z : float
        The tool model (m, rad) used for the mean tool axis and the coverage;
        ``bend_at=None``: straight.
    bowel_diameter : float
        m; the scaffold radius for the coverage is half of it.
    coverage : bool
        Fit the standard configuration before and after and report its coverage
        per instrument (:func:`standard_coverage`, ~0.5 s per fit after the first numba compile).
    roll_step : float, optional
        Instead of the shortest rotation (or ``up``), search the roll about +x in
        this step (rad) for the highest mean standard coverage of the instruments
        the transform is computed from; the roll turns the task about the
        line through ``centroid`` along +x. With ``centroid`` on the axis and
        no ``weights`` in ``fit_options`` the search covers 0-120° (the
        standard's triads are 3-fold symmetric about the axis and the loads
        turn with the task), else 0-360°. One fit per roll and instrument;
        the table is in ``meta["placement"]``.
    **fit_options
        Passed to :func:`standard_coverage`.

    Returns
    -------
    (TaskSpace, PlacementReport)
        The moved task-space, with ``meta["placement"]`` (a list, this move
        appended) and ``meta["frame"] = "S"``.
    """
    from ..data.processing import axis_vector

    if not ts.tracks:
        raise ValueError("the task-space has no tracks")
    if each and instrument is not None:
        raise ValueError("give instrument or each, not both")
    if instrument is not None:
        _ = ts[instrument]  # KeyError naming the instruments
    target = np.asarray(centroid, float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ValueError(f"centroid must be 3 finite numbers (m), got {centroid!r}")
    if not (bowel_diameter > 0 and math.isfinite(bowel_diameter)):
        raise ValueError(f"bowel diameter must be a positive length in m, got {bowel_diameter!r}")
    up_v = None if up is None else axis_vector(up)
    if roll_step is not None:
        if up is not None:
            raise ValueError("give up or roll_step, not both: both fix the roll about the axis")
        if not (math.isfinite(roll_step) and 0 < roll_step <= math.pi):
            raise ValueError(f"roll_step must be in (0, pi] rad, got {roll_step!r}")
    tool = _tool(tool_length, bend_at, bend_y, bend_z)
    for k, tr in ts.tracks.items():
        if len(tr) == 0:
            raise ValueError(f"instrument {k!r} has no samples")
        if not (np.all(np.isfinite(tr.positions)) and np.all(np.isfinite(tr.rotations))):
            raise ValueError(f"instrument {k!r} has non-finite positions or rotations")

    def transform_from(P, R):
        Q = rotation_onto_x(mean_tool_axis(P, R, tool), up_v)
        return Q, target - Q @ P.mean(axis=0)

    r_s = bowel_diameter / 2
    kw = dict(scaffold_radius=r_s, tool_length=tool_length, bend_at=bend_at, bend_y=bend_y, bend_z=bend_z,
              **fit_options)
    roll_table: dict = {}

    def best_roll(Qt, names):
        """The roll about +x (after Qt) with the best mean standard coverage of ``names``."""
        Q, t = Qt
        on_axis = abs(target[1]) < 1e-12 and abs(target[2]) < 1e-12
        span = 2 * math.pi / 3 if on_axis and not fit_options.get("weights") else 2 * math.pi
        angles = np.arange(0.0, span - 1e-9, roll_step)
        c = target  # the centroid sits on target; rolling about the line through it along +x keeps it there
        rows = []
        for a in angles:
            Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
            Qa = Rx @ Q
            ta = Rx @ (t - c) + c
            covs = [standard_coverage(transform_taskspace(TaskSpace({k: ts[k]}), Qa, ta)[k], **kw)[0] for k in names]
            score = float(np.mean([-1.0 if v is None else v for v in covs]))
            rows.append((float(a), score, covs, Qa, ta))
        best = max(rows, key=lambda r: r[1])  # first of equal scores: the smallest roll
        roll_table[",".join(names)] = {"roll_deg": [math.degrees(r[0]) for r in rows],
                                       "mean_coverage_pct": [r[1] for r in rows],
                                       "chosen_roll_deg": math.degrees(best[0])}
        return best[3], best[4]

    if each:
        transforms = {k: transform_from(t.positions, t.rotations) for k, t in ts.tracks.items()}
        if roll_step is not None:
            transforms = {k: best_roll(Qt, [k]) for k, Qt in transforms.items()}
        reference = "each"
    else:
        src = [ts[instrument]] if instrument is not None else list(ts.tracks.values())
        Qt = transform_from(np.concatenate([t.positions for t in src]), np.concatenate([t.rotations for t in src]))
        if roll_step is not None:
            Qt = best_roll(Qt, [instrument] if instrument is not None else list(ts.tracks))
        transforms = {k: Qt for k in ts.tracks}
        reference = instrument if instrument is not None else "all"

    moved = {}
    for k, tr in ts.tracks.items():
        Q, t = transforms[k]
        moved[k] = transform_taskspace(TaskSpace({k: tr}), Q, t)[k]
    axis = {k: mean_tool_axis(t.positions, t.rotations, tool) for k, t in ts.tracks.items()}
    axis_after = {k: mean_tool_axis(t.positions, t.rotations, tool) for k, t in moved.items()}
    outside = {k: int(np.count_nonzero(np.hypot(t.positions[:, 1], t.positions[:, 2]) > r_s))
               for k, t in moved.items()}
    cov_b, cov_a = {}, {}
    if coverage:
        for k in ts.tracks:
            cov_b[k] = standard_coverage(ts[k], **kw)
            cov_a[k] = standard_coverage(moved[k], **kw)
    report = PlacementReport(transforms=transforms, reference=reference,
                             centroid_before={k: t.centroid for k, t in ts.tracks.items()},
                             centroid_after={k: t.centroid for k, t in moved.items()},
                             axis_before=axis, axis_after=axis_after, outside_bowel=outside,
                             bowel_diameter=float(bowel_diameter), coverage_before=cov_b, coverage_after=cov_a,
                             roll_search=jsonable(roll_table))
    meta = dict(ts.meta)
    entry = report.to_dict()
    entry.update({"target_centroid_m": target, "up": up_v,
                  "tool_m_rad": {"length": tool_length, "bend_at": bend_at, "bend_y": bend_y, "bend_z": bend_z},
                  "method": "tip centroid → target; centre-pose tool axis → +x (shortest rotation"
                            + (", then roll: up → +z)" if up_v is not None else
                               ", then the roll with the best standard coverage)" if roll_step is not None else ")")})
    if roll_table:
        entry["roll_search"] = roll_table
    meta["placement"] = list(meta.get("placement", [])) + [jsonable(entry)]
    meta["frame"] = "S"
    return TaskSpace(moved, meta), report
