"""The recorded ESD task's figures: the targets, their measurement, and the maps that hit them.

The seed's authors published their processed ESD task-spaces; the figures
measured from them (``../shared/seed/reference-implementation.md``, the
seed's figures, not ours) are :data:`ESD_FACTS`. :func:`measure_figures`
measures the same figures on any task-space in S, and :class:`PositionMap` /
:class:`DirectionMap` are the monotone calibrations the synthetic generator
(:mod:`cyclopt.data.synth`, preset ``"esd"``) applies to a smooth motion so
that its task-space hits them (``docs/data.md``).

Angles: the tool direction is ``d = R_tip e_x``; yaw and pitch as in
``R = R_z(yaw) R_y(pitch)``, so ``d = (cos p cos y, cos p sin y, −sin p)``
(the seed's convention and MODEL.md's: y = z × x points left looking
distally, a positive pitch points the tool down). The spread is the angle
between each sample's direction and the mean direction (the normalised mean
of the unit directions).

Examples
--------
>>> import numpy as np
>>> d = direction_from_yaw_pitch(np.radians(-40.0), np.radians(2.0))
>>> np.degrees(yaw_pitch_of(d)).round(6).tolist()
[-40.0, 2.0]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .taskspace import TaskSpace, Track

__all__ = ["ESD_FACTS", "TOLERANCES", "direction_from_yaw_pitch", "yaw_pitch_of", "measure_track",
           "measure_figures", "PositionMap", "DirectionMap", "compare_figures"]

#: The seed's processed ESD task-spaces, per instrument (mm, degrees). ``x_distal``: the tips'
#: distance distal of the scaffold's distal end (both tasks together: 5-36 mm); ``radial_max``:
#: the largest tip distance from the axis (the facts: "up to 29-35 mm").
ESD_FACTS: dict[str, dict] = {
    "left": {"extent": (24.0, 26.0, 23.0), "yaw_mean": -40.0, "yaw_range": (-46.0, -34.0),
             "pitch_range": (-4.0, 8.0), "spread": (1.4, 5.3, 10.1), "y_max": -1.6},
    "right": {"extent": (31.0, 28.0, 25.0), "yaw_mean": 46.0, "yaw_range": (38.0, 54.0),
              "pitch_range": (-11.0, 18.0), "spread": (3.0, 8.0, 17.6), "y_min": 1.7},
}
#: What "matches" means (mm, degrees): see docs/data.md, tested in tests/test_synth_esd.py.
TOLERANCES: dict[str, Any] = {"extent": 1.0, "yaw_mean": 1.0, "range": 2.0, "spread_q": 0.3, "spread_max": 0.6,
              "x_distal": (4.0, 37.0), "radial_max": 35.0}


def direction_from_yaw_pitch(yaw, pitch) -> np.ndarray:
    """``(..., 3)`` unit tool direction ``R_z(yaw) R_y(pitch) e_x`` for angles (rad) of shape ``(...)``."""
    yaw, pitch = np.asarray(yaw, float), np.asarray(pitch, float)
    return np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)


def yaw_pitch_of(d) -> np.ndarray:
    """``(..., 2)`` yaw and pitch (rad) of directions ``d (..., 3)`` (normalised here)."""
    d = np.asarray(d, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.stack([np.arctan2(d[..., 1], d[..., 0]), -np.arcsin(np.clip(d[..., 2], -1.0, 1.0))], axis=-1)


def _mean_direction(d: np.ndarray) -> np.ndarray:
    m = d.mean(axis=0)
    return m / np.linalg.norm(m)


def measure_track(track: Track, *, distal_plane_x: float = 0.10) -> dict:
    """The facts table's figures of one instrument's track (mm and degrees).

    Returns
    -------
    dict
        ``n``, ``extent`` (3,), ``yaw_mean``, ``pitch_mean``, ``yaw_range``, ``pitch_range``,
        ``spread`` (median, 95th percentile, max), ``y_min``, ``y_max``, ``x_distal`` (min, max of
        ``x − distal_plane_x``), ``radial_max``.
    """
    p = np.asarray(track.positions, float) * 1e3
    d = np.asarray(track.rotations, float)[:, :, 0]
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    m = _mean_direction(d)
    yp = np.degrees(yaw_pitch_of(d))
    ym = np.degrees(yaw_pitch_of(m))
    ang = np.degrees(np.arccos(np.clip(d @ m, -1.0, 1.0)))
    return {"n": int(len(p)), "extent": (p.max(axis=0) - p.min(axis=0)).tolist(),
            "yaw_mean": float(ym[0]), "pitch_mean": float(ym[1]),
            "yaw_range": (float(yp[:, 0].min()), float(yp[:, 0].max())),
            "pitch_range": (float(yp[:, 1].min()), float(yp[:, 1].max())),
            "spread": (float(np.median(ang)), float(np.percentile(ang, 95)), float(ang.max())),
            "y_min": float(p[:, 1].min()), "y_max": float(p[:, 1].max()),
            "x_distal": (float(p[:, 0].min() - 1e3 * distal_plane_x), float(p[:, 0].max() - 1e3 * distal_plane_x)),
            "radial_max": float(np.hypot(p[:, 1], p[:, 2]).max())}


def measure_figures(ts: TaskSpace, *, distal_plane_x: float = 0.10) -> dict[str, dict]:
    """:func:`measure_track` of every instrument of ``ts``."""
    return {h: measure_track(ts[h], distal_plane_x=distal_plane_x) for h in ts.instruments}


def compare_figures(measured: dict[str, dict], facts: dict[str, dict] | None = None,
                    tol: dict[str, Any] | None = None) -> list[str]:
    """Every figure of ``facts`` (default :data:`ESD_FACTS`) outside ``tol`` (default
    :data:`TOLERANCES`), as messages; an empty list when all match."""
    facts = ESD_FACTS if facts is None else facts
    tol = TOLERANCES if tol is None else tol
    bad = []

    def off(name, got, want, t):
        if not abs(got - want) <= t:
            bad.append(f"{name}: {got:.2f}, the facts {want:.2f} (± {t:g})")

    for h, f in facts.items():
        g = measured[h]
        for k, ax in enumerate("xyz"):
            off(f"{h} extent {ax} (mm)", g["extent"][k], f["extent"][k], tol["extent"])
        off(f"{h} mean yaw (deg)", g["yaw_mean"], f["yaw_mean"], tol["yaw_mean"])
        for key in ("yaw_range", "pitch_range"):
            for k, end in enumerate(("min", "max")):
                off(f"{h} {key} {end} (deg)", g[key][k], f[key][k], tol["range"])
        for k, q in enumerate(("median", "95th pct")):
            off(f"{h} spread {q} (deg)", g["spread"][k], f["spread"][k], tol["spread_q"])
        off(f"{h} spread max (deg)", g["spread"][2], f["spread"][2], tol["spread_max"])
        if "y_max" in f and not g["y_max"] < f["y_max"]:
            bad.append(f"{h} tips: y up to {g['y_max']:.2f} mm, the facts y < {f['y_max']} mm")
        if "y_min" in f and not g["y_min"] > f["y_min"]:
            bad.append(f"{h} tips: y down to {g['y_min']:.2f} mm, the facts y > {f['y_min']} mm")
        lo, hi = tol["x_distal"]
        if not (lo <= g["x_distal"][0] and g["x_distal"][1] <= hi):
            bad.append(f"{h} tips {g['x_distal'][0]:.1f}-{g['x_distal'][1]:.1f} mm distal of the scaffold, "
                       f"the facts {lo:g}-{hi:g}")
        if not g["radial_max"] <= tol["radial_max"]:
            bad.append(f"{h} tips up to {g['radial_max']:.1f} mm from the axis, the facts up to {tol['radial_max']:g}")
    return bad


@dataclass(frozen=True)
class PositionMap:
    """Per-axis affine map ``p' = lo' + (p − lo) (hi' − lo') / (hi − lo)`` (m): a box onto a box."""

    lo: np.ndarray
    hi: np.ndarray
    lo_t: np.ndarray
    hi_t: np.ndarray

    @classmethod
    def fit(cls, positions, lo_t, hi_t) -> "PositionMap":
        """The map taking the bounding box of ``positions (N, 3)`` onto ``[lo_t, hi_t]``."""
        p = np.asarray(positions, float)
        return cls(p.min(axis=0), p.max(axis=0), np.asarray(lo_t, float), np.asarray(hi_t, float))

    def __call__(self, positions) -> np.ndarray:
        s = (self.hi_t - self.lo_t) / np.where(self.hi > self.lo, self.hi - self.lo, 1.0)
        return self.lo_t + (np.asarray(positions, float) - self.lo) * s


def _basis(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent vectors at direction ``m``: along increasing yaw and increasing pitch."""
    y, p = yaw_pitch_of(m)
    e_u = np.array([-np.sin(y), np.cos(y), 0.0])
    e_w = np.array([-np.sin(p) * np.cos(y), -np.sin(p) * np.sin(y), -np.cos(p)])
    return e_u, e_w


def _log(d: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``(N, 2)`` rad: the tangent coordinates (yaw-wise, pitch-wise) of ``d (N, 3)`` about ``m``."""
    e_u, e_w = _basis(m)
    c = np.clip(d @ m, -1.0, 1.0)
    th = np.arccos(c)
    v = d - c[:, None] * m
    nv = np.linalg.norm(v, axis=1)
    v = np.where(nv[:, None] > 1e-15, v / np.where(nv > 1e-15, nv, 1.0)[:, None], 0.0)
    return th[:, None] * np.column_stack([v @ e_u, v @ e_w])


def _exp(uw: np.ndarray, m: np.ndarray) -> np.ndarray:
    e_u, e_w = _basis(m)
    th = np.linalg.norm(uw, axis=1)
    v = uw[:, :1] * e_u + uw[:, 1:] * e_w
    v = np.where(th[:, None] > 1e-15, v / np.where(th > 1e-15, th, 1.0)[:, None], 0.0)
    return np.cos(th)[:, None] * m + np.sin(th)[:, None] * v


def _two_sided(uw: np.ndarray, sc) -> np.ndarray:
    """Scale each tangent coordinate by ``sc[2k]`` below 0 and ``sc[2k + 1]`` above (monotone)."""
    out = np.array(uw, float)
    for k in range(2):
        out[:, k] *= np.where(out[:, k] < 0, sc[2 * k], sc[2 * k + 1])
    return out


@dataclass(frozen=True)
class _Stage:
    centre: np.ndarray  # source centre direction (3,)
    target: np.ndarray  # where the centre goes (3,)
    scale: tuple[float, ...]  # tangent scales: yaw-wise below / above the centre, pitch-wise below / above
    knots: tuple[np.ndarray, np.ndarray]  # radial map: source radii → target radii (rad), increasing


@dataclass(frozen=True)
class DirectionMap:
    """Monotone calibration of tool directions: a few stages, each about a centre direction,
    that scale the tangent coordinates (yaw-wise, pitch-wise), remap the deviation angle
    piecewise linearly (so its median, 95th percentile and maximum hit the targets) and move the
    centre onto the target mean (scales on each side of the centre: monotone). A function of the
    direction alone: it applies at any time."""

    stages: tuple[_Stage, ...]

    def __call__(self, d) -> np.ndarray:
        """``(N, 3)`` calibrated unit directions of ``d (N, 3)``."""
        d = np.asarray(d, float)
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        for s in self.stages:
            uw = _two_sided(_log(d, s.centre), s.scale)
            r = np.linalg.norm(uw, axis=1)
            r2 = np.interp(r, s.knots[0], s.knots[1])  # beyond the last knot: the max (clipped)
            uw = uw * np.where(r > 1e-15, r2 / np.where(r > 1e-15, r, 1.0), 0.0)[:, None]
            d = _exp(uw, s.target)
        return d

    @classmethod
    def fit(cls, d, yaw_mean: float, pitch_range: tuple[float, float], yaw_range: tuple[float, float],
            spread: tuple[float, float, float], iterations: int = 8) -> "DirectionMap":
        """The map for sample directions ``d (N, 3)`` (angles in degrees, as the facts state them).

        Each stage, about the current mean: scales the yaw-wise and pitch-wise coordinates on each
        side of the mean so the ranges reach the targets' ends, remaps the deviation angle so its
        median, 95th percentile and maximum are the targets, and puts the mean at the target yaw
        and the pitch range's middle (the facts give no mean pitch). The stages repeat; the last
        one's remap makes the spread exact.
        """
        d = np.asarray(d, float)
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        q_t = np.radians(np.asarray(spread, float))
        pitch_mean = 0.5 * (pitch_range[0] + pitch_range[1])  # not a fact: the range's middle
        ends = np.radians([[yaw_range[0] - yaw_mean, yaw_range[1] - yaw_mean],
                           [pitch_range[0] - pitch_mean, pitch_range[1] - pitch_mean]])
        target = direction_from_yaw_pitch(np.radians(yaw_mean), np.radians(pitch_mean))
        stages: list[_Stage] = []
        cur = d
        for _ in range(iterations):
            m = _mean_direction(cur)
            rel = yaw_pitch_of(cur) - yaw_pitch_of(m)
            sc = []
            for k in range(2):
                lo, hi = rel[:, k].min(), rel[:, k].max()
                sc += [ends[k, 0] / lo if lo < 0 else 1.0, ends[k, 1] / hi if hi > 0 else 1.0]
            uw = _two_sided(_log(cur, m), sc)
            r = np.linalg.norm(uw, axis=1)
            q_s = np.array([np.median(r), np.percentile(r, 95), r.max()])
            knots = (np.concatenate([[0.0], q_s]), np.concatenate([[0.0], q_t]))
            st = _Stage(m, target, tuple(float(x) for x in sc), knots)
            stages.append(st)
            cur = DirectionMap((st,))(cur)
        return cls(tuple(stages))
