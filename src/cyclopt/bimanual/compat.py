"""Are separately optimised designs compatible? Put them in one scaffold and check.

:func:`compatibility` takes one design per hand (e.g. the case study's left
and right optimised designs, or the two standard configurations) and the
recording, synchronises the hands' tracks, and reports as a JSON-ready dict
(SI units; keys carry the unit): the feeding-hole conflicts, the samples with
a collision and their share (per kind), the worst clearance and where (sample,
time, elements), and, given each hand's objective options (its loads), each
hand's coverage and the joint coverage (every hand feasible with its load and
nothing colliding). It also returns a few frames (poses of every hand with
the collision flag) for the report's time slider.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import TaskSpace, Track
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> tr = {h: Track(np.arange(3.0), np.tile(p + [0, s, 0], (3, 1)), np.tile(R, (3, 1, 1)), np.zeros((3, 3)))
...       for h, s in (("left", 0.012), ("right", -0.012))}
>>> rep = compatibility({"left": d, "right": d}, TaskSpace(tr))
>>> rep["holes"]["n_conflicts"], rep["compatible"]
(6, False)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..data.contact import impossible_poses
from ..data.taskspace import TaskSpace, Track
from ..design import Design
from ..rotations import quaternion_from_matrix
from .collisions import KINDS, CollisionOptions, check_collisions, hand_geometry, pair_gaps
from .design import DEFAULT_INSTRUMENT_RADIUS, DEFAULT_OVERTUBE_RADIUS, BimanualDesign
from .sync import synchronise

__all__ = ["compatibility", "frames", "frame_hits"]

#: Conflicting hole pairs listed in the report (the count is always exact).
MAX_LISTED = 12


def _index(n: int, k: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, k)).round().astype(int)) if n else np.zeros(0, int)


def frame_hits(designs: Mapping[str, Design], positions: Mapping[str, np.ndarray], rotations: Mapping[str, np.ndarray],
               *, overtube_radius: float, instrument_radius: float | None, clearance: float,
               tube_clearance: float) -> dict[str, dict[str, list]]:
    """Which elements collide at each frame, per hand: ``tendons`` (F, n) and ``overtube`` (F,) booleans.

    A tendon is flagged when it comes within ``clearance`` of a tendon of another hand or within
    ``tube_clearance`` of another hand's overtube (capsules of the given radii); an overtube when a
    tendon of another hand or another overtube comes within ``tube_clearance`` of it. ``positions``
    (F, 3) and ``rotations`` (F, 3, 3) per hand: the frames' tip poses (m)."""
    names = list(designs)
    geo = {h: hand_geometry(designs[h], positions[h], rotations[h], overtube_radius, instrument_radius) for h in names}
    F = geo[names[0]].attach.shape[0]
    hit_tendons = {h: np.zeros((F, designs[h].n_tendons), bool) for h in names}
    hit_tube = {h: np.zeros(F, bool) for h in names}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            g = pair_gaps(geo[a], geo[b])
            tt = g["tendon_tendon"] < clearance
            hit_tendons[a] |= tt.any(axis=2)
            hit_tendons[b] |= tt.any(axis=1)
            to = g["tendon_overtube"][:, :, 0] < tube_clearance
            na = designs[a].n_tendons
            hit_tendons[a] |= to[:, :na]
            hit_tube[b] |= to[:, :na].any(axis=1)
            hit_tendons[b] |= to[:, na:]
            hit_tube[a] |= to[:, na:].any(axis=1)
            oo = (g["overtube_overtube"] < tube_clearance).reshape(F, -1).any(axis=1)
            hit_tube[a] |= oo
            hit_tube[b] |= oo
    return {h: {"tendons": hit_tendons[h].tolist(), "overtube": hit_tube[h].tolist()} for h in names}


def frames(designs: Mapping[str, Design], tracks: Mapping[str, Track], collides: np.ndarray, *,
           n_frames: int = 60, deficit: np.ndarray | None = None, options: CollisionOptions | None = None,
           overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
           instrument_radius: float | None = DEFAULT_INSTRUMENT_RADIUS) -> dict[str, Any]:
    """Evenly spaced frames of synchronised tracks for an animation: ``times_s``,
    ``sample`` (indices), per hand ``positions_m`` / ``quaternions_wxyz``, ``collides``,
    and ``hits`` (:func:`frame_hits`: the elements the report draws red).

    Frames with a collision are always included (up to ``n_frames`` of them) so the
    slider shows them; ``n_frames`` evenly spaced ones besides."""
    names = list(designs)
    n = len(next(iter(tracks.values())))
    idx = _index(n, n_frames)
    hits = np.flatnonzero(collides)
    if hits.size:
        if deficit is not None:
            hits = hits[np.argsort(-deficit[hits], kind="stable")]
        idx = np.unique(np.concatenate([idx, np.sort(hits[:n_frames])]))
    t0 = next(iter(tracks.values()))
    opt = CollisionOptions() if options is None else options
    flags = frame_hits(designs, {h: tracks[h].positions[idx] for h in names},
                      {h: tracks[h].rotations[idx] for h in names}, overtube_radius=overtube_radius,
                      instrument_radius=instrument_radius, clearance=opt.clearance, tube_clearance=opt.tube_clearance)
    return {
        "sample": idx.tolist(), "times_s": t0.times[idx].tolist(),
        "positions_m": {h: tracks[h].positions[idx].tolist() for h in names},
        "quaternions_wxyz": {h: quaternion_from_matrix(tracks[h].rotations[idx]).tolist() for h in names},
        "collides": collides[idx].astype(bool).tolist(),
        "hits": flags,
    }


def compatibility(designs: Mapping[str, Design] | BimanualDesign, taskspace: TaskSpace | Mapping[str, Track], *,
                  options: CollisionOptions | None = None, overtube_radius: float = DEFAULT_OVERTUBE_RADIUS,
                  instrument_radius: float = DEFAULT_INSTRUMENT_RADIUS,
                  objective: Mapping[str, Any] | None = None, n_frames: int = 60,
                  max_gap: float = 0.1) -> dict[str, Any]:
    """Compatibility report of per-hand designs in one scaffold over a recording.

    Parameters
    ----------
    designs : mapping of hand → Design, or BimanualDesign
        They must share one scaffold (same radius and length).
    taskspace : TaskSpace or mapping of hand → Track
        Holds a track per hand of ``designs``; synchronised here (:func:`synchronise`).
    options : CollisionOptions, optional
    overtube_radius, instrument_radius : float
        m (ignored for a BimanualDesign, which has its own).
    objective : mapping of hand → ObjectiveOptions, optional
        Each hand's loads (``coverage_load``, ``weights``): then per-hand and
        joint coverage are reported too.
    n_frames : int
        Frames for the report's animation (0: none).
    max_gap : float
        s; see :func:`synchronise`.

    Returns
    -------
    dict
        JSON-ready: ``hands``, ``n_samples``, ``overtube_radius_m``, ``instrument_radius_m``, ``clearances_m``,
        ``holes`` {``n_conflicts``, ``min_spacing_m``, ``conflicts`` (first
        :data:`MAX_LISTED`)}, ``collisions`` {``n_samples``, ``share``, ``by_kind``
        {kind: {``n_samples``, ``share``, ``min_gap_m``}}, ``unavoidable_samples`` (no design avoids
        these: the recorded instruments through each other in front of the scaffold,
        :func:`cyclopt.data.contact.impossible_poses`, or the tips closer than the sum of the tips'
        radii), ``impossible_poses`` (that test's summary)}, ``worst`` {``kind``,
        ``sample``, ``time_s``, ``gap_m``, ``clearance_m``, ``elements``,
        ``tip_positions_m``}, ``violations_m``, ``coverage`` (with ``objective``:
        ``hand_pct``, ``joint_pct``, ``joint_without_collisions_pct``),
        ``compatible`` (no hole conflict, no collision), ``designs``, ``frames``.
    """
    from .problem import sample_margins

    opt = CollisionOptions() if options is None else options
    if isinstance(designs, BimanualDesign):
        bd = designs
    else:
        bd = BimanualDesign.from_designs(designs, overtube_radius, instrument_radius)
    hands = bd.hands
    src = taskspace.tracks if isinstance(taskspace, TaskSpace) else dict(taskspace)
    missing = [h for h in hands if h not in src]
    if missing:
        raise KeyError(f"compatibility: the recording has no track for {missing}; it has {sorted(src)}")
    tracks = synchronise({h: src[h] for h in hands}, max_gap=max_gap)
    N = len(tracks[hands[0]])
    res = check_collisions(bd, tracks, opt)
    share = res.n_colliding / N if N else math.nan
    by_kind = {}
    clear = {"tendon_tendon": opt.clearance, "tendon_overtube": opt.tube_clearance,
             "overtube_overtube": opt.tube_clearance}
    for k in KINDS:
        hit = res.min_gap[k] < clear[k]
        by_kind[k] = {"n_samples": int(hit.sum()), "share": float(hit.mean()) if N else None,
                      "min_gap_m": float(res.min_gap[k].min()) if N else None}
    worst = dict(res.worst)
    if worst.get("sample") is not None:
        s = worst["sample"]
        worst["time_s"] = float(tracks[hands[0]].times[s])
        worst["tip_positions_m"] = {h: tracks[h].positions[s].tolist() for h in hands}
    worst.pop("slack_m", None)
    # No design avoids a collision where the recording itself puts the instruments through each
    # other: the shafts in front of the scaffold (tip back to its distal plane) closer than the
    # instruments' radii (the same test as `cyclopt ingest` and results.json,
    # cyclopt.data.contact.impossible_poses), or the tips closer than the sum of the tips' radii
    # (the overtube's for a straight tool) and the tube clearance.
    imp = impossible_poses(tracks, hands, instrument_radius=bd.instrument_radius,
                           distal_plane_x=bd.scaffold.length)
    tips = [tracks[h].positions for h in hands]
    r_tip = [bd.instrument_radius if bd[h].tool.curved else bd.overtube_radius for h in hands]
    close = imp.impossible.copy()  # the tracks are synchronised: one entry per sample
    for i in range(len(tips)):
        for j in range(i + 1, len(tips)):
            close |= np.linalg.norm(tips[i] - tips[j], axis=1) < r_tip[i] + r_tip[j] + opt.tube_clearance
    out: dict[str, Any] = {
        "hands": list(hands), "n_samples": N, "overtube_radius_m": bd.overtube_radius,
        "instrument_radius_m": bd.instrument_radius,
        "clearances_m": {"tendon_tendon": opt.clearance, "tube": opt.tube_clearance,
                         "min_hole_spacing": opt.min_hole_spacing},
        "holes": {"n_conflicts": len(res.holes["conflicts"]), "min_spacing_m": res.holes["min_spacing_m"],
                  "conflicts": res.holes["conflicts"][:MAX_LISTED]},
        "collisions": {"n_samples": res.n_colliding, "share": share, "by_kind": by_kind,
                       "unavoidable_samples": int(close.sum()), "impossible_poses": imp.to_dict()},
        "worst": worst,
        "violations_m": dict(res.violations),
        "compatible": bool(not res.holes["conflicts"] and res.n_colliding == 0),
        "designs": {h: d.to_dict() for h, d in bd.designs().items()},
    }
    if objective is not None:
        margins = {h: sample_margins(bd[h], tracks[h], objective[h]) for h in hands}
        feas = np.all(np.stack([margins[h] >= 0 for h in hands]), axis=0)
        out["coverage"] = {"hand_pct": {h: 100.0 * float(np.mean(margins[h] >= 0)) for h in hands},
                           "joint_without_collisions_pct": 100.0 * float(feas.mean()),
                           "joint_pct": 100.0 * float(np.mean(feas & ~res.collides))}
    if n_frames:
        out["frames"] = frames(bd.designs(), tracks, res.collides, n_frames=n_frames, deficit=res.deficit, options=opt,
                               overtube_radius=bd.overtube_radius, instrument_radius=bd.instrument_radius)
    return _jsonable(out)


def _jsonable(obj):
    from ..data.taskspace import jsonable

    return jsonable(obj)
