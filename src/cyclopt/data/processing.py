"""Processing steps from raw tracker/load-cell samples to tip poses and loads in S.

Each function does one step and is usable on its own; :mod:`cyclopt.data.pipeline`
chains them. Conventions (MODEL.md, ``docs/data.md``):

- A rigid body's pose ``(p_B, R_B)`` gives the tip ``p_tip = p_B + R_B o`` with
  the tip offset ``o`` in the body frame, and ``R_tip = R_B R_BT`` with the
  fixed body-to-tip rotation ``R_BT`` (columns: tip axes in body coordinates).
- The load cell reads, in its own frame, the load the environment applies to
  the tool beyond it (force ``f_s``; torque ``τ_s`` about the sensor origin).
  With the tip at ``r`` (sensor frame) and ``R_TS`` the rotation of sensor
  axes into tip axes: ``f_tip = R_TS f_s`` and ``τ_tip = R_TS (τ_s − r × f_s)``.
  A cell that reports the opposite sign takes ``sign=-1``.
- Registration: ``p_S = R p_W + t`` for tracker-world points.

Examples
--------
>>> import numpy as np
>>> from cyclopt.rotations import random_rotations
>>> R = random_rotations(0, 50); o = np.array([0.0, 0.0, 0.2]); c = np.array([0.1, 0.2, 0.3])
>>> cal = pivot_calibration(c - R @ o, R)
>>> np.allclose(cal.offset, o), cal.rms < 1e-12
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..rotations import matrix_from_quaternion, quaternion_from_matrix, quaternion_slerp

__all__ = [
    "PivotCalibration",
    "pivot_calibration",
    "registration_from_reference",
    "tip_poses",
    "loads_at_tip",
    "Registration",
    "axis_vector",
    "registration_from_view",
    "resample_poses",
    "fill_uniform",
    "lowpass",
    "estimate_time_offset",
    "STATUS_ORIGINAL",
    "STATUS_FILLED",
    "STATUS_CUT",
]

STATUS_ORIGINAL, STATUS_FILLED, STATUS_CUT = 0, 1, 2


@dataclass(frozen=True)
class PivotCalibration:
    """Result of :func:`pivot_calibration`: ``offset (3,)`` tip in the body frame (m),
    ``pivot (3,)`` the fixed point in the world (m), ``rms`` residual (m), ``n`` samples used,
    ``spread_deg`` the largest angle between used orientations (a poor spread means a poor fit)."""

    offset: np.ndarray
    pivot: np.ndarray
    rms: float
    n: int
    spread_deg: float


def pivot_calibration(positions, rotations) -> PivotCalibration:
    """Tip offset by pivot calibration: least squares over ``p_i + R_i o = c``.

    Parameters
    ----------
    positions : (N, 3)
        Body positions while the tip rests in a divot, m (NaN rows are skipped).
    rotations : (N, 3, 3) or (N, 4)
        Body rotations (matrices or scalar-first quaternions).

    Returns
    -------
    PivotCalibration
        ``rms`` is the RMS of ``‖p_i + R_i o − c‖``.
    """
    p = np.asarray(positions, float)
    R = np.asarray(rotations, float)
    if R.shape[-1] == 4:
        R = matrix_from_quaternion(R)
    ok = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(R), axis=(1, 2))
    p, R = p[ok], R[ok]
    n = p.shape[0]
    if n < 3:
        raise ValueError(f"pivot calibration needs at least 3 tracked samples, got {n}")
    A = np.concatenate([R, -np.broadcast_to(np.eye(3), (n, 3, 3))], axis=2).reshape(3 * n, 6)
    b = -p.reshape(3 * n)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    o, c = x[:3], x[3:]
    res = p + R @ o - c
    rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
    # Orientation spread: angle of each body z... use the rotation angle relative to the mean.
    q = quaternion_from_matrix(R)
    q0 = q[0]
    dots = np.clip(np.abs(q @ q0), 0, 1)
    spread = float(np.degrees(2 * np.arccos(dots.min())))
    return PivotCalibration(o, c, rms, n, spread)


def tip_poses(body_positions, body_rotations, offset, tip_rotation=None):
    """Tip poses from rigid-body poses.

    Parameters
    ----------
    body_positions : (N, 3)
    body_rotations : (N, 3, 3)
    offset : (3,)
        Tip in the body frame, m.
    tip_rotation : (3, 3), optional
        ``R_BT``, default identity.

    Returns
    -------
    positions (N, 3), rotations (N, 3, 3)
    """
    R = np.asarray(body_rotations, float)
    p = np.asarray(body_positions, float) + R @ np.asarray(offset, float)
    if tip_rotation is not None:
        R = R @ np.asarray(tip_rotation, float)
    return p, R


def loads_at_tip(forces, torques, rotation=None, lever=(0.0, 0.0, 0.0), sign: float = 1.0):
    """Move a load-cell reading to the tip frame.

    Parameters
    ----------
    forces, torques : (N, 3)
        Sensor frame, N and N·m about the sensor origin.
    rotation : (3, 3), optional
        ``R_TS``: sensor axes into tip axes (default identity).
    lever : (3,)
        Tip point in the sensor frame, m.
    sign : ±1
        −1 if the cell reports the load the tool applies to the environment.

    Returns
    -------
    forces_tip (N, 3), torques_tip (N, 3)
        Tip frame; torque about the tip.
    """
    f = sign * np.asarray(forces, float)
    tau = sign * np.asarray(torques, float)
    r = np.asarray(lever, float)
    tau = tau - np.cross(r, f)
    if rotation is not None:
        Rts = np.asarray(rotation, float)
        f, tau = f @ Rts.T, tau @ Rts.T
    return f, tau


@dataclass(frozen=True)
class Registration:
    """Rigid transform tracker world W → scaffold frame S: ``p_S = rotation @ p_W + translation``.

    Attributes
    ----------
    rotation : (3, 3)
    translation : (3,)
        m.
    method : str
        ``"given"`` or ``"view-axis"``.
    params : dict
        How it was built (JSON-serialisable).
    """

    rotation: np.ndarray
    translation: np.ndarray
    method: str = "given"
    params: dict = field(default_factory=dict)

    def points(self, p):
        """``(..., 3)`` world points → S."""
        return np.asarray(p, float) @ self.rotation.T + self.translation

    def vectors(self, v):
        """``(..., 3)`` world vectors (forces) → S."""
        return np.asarray(v, float) @ self.rotation.T

    def rotations(self, R):
        """``(..., 3, 3)`` world orientations → S."""
        return self.rotation @ np.asarray(R, float)

    def inverse(self) -> "Registration":
        Rt = self.rotation.T
        return Registration(Rt, -Rt @ self.translation, "inverse", {})

    def to_dict(self) -> dict:
        return {"method": self.method, "rotation": self.rotation.tolist(),
                "translation_m": self.translation.tolist(), **self.params}

    @classmethod
    def identity(cls) -> "Registration":
        return cls(np.eye(3), np.zeros(3), "given", {"note": "identity: tracker frame taken as S"})


def axis_vector(axis) -> np.ndarray:
    """``"+x"``, ``"-z"``, ``"y"`` or a 3-vector → unit ``(3,)``."""
    if isinstance(axis, str):
        s = axis.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        s = s.lstrip("+-")
        if s not in ("x", "y", "z"):
            raise ValueError(f"axis must be one of +x, -x, +y, -y, +z, -z or a vector, got {axis!r}")
        v = np.zeros(3)
        v["xyz".index(s)] = sign
        return v
    v = np.asarray(axis, float)
    if v.shape != (3,) or not np.linalg.norm(v) > 0:
        raise ValueError(f"axis must be a non-zero 3-vector, got {axis!r}")
    return v / np.linalg.norm(v)


def registration_from_view(view_axis, centroid_world, centroid_s, up_axis="+y") -> Registration:
    """Registration from "the endoscope looks along tracker axis k; the task centroid goes to c in S".

    S's x is ``view_axis``; S's z is ``up_axis`` (Motive: +Y, against gravity)
    made perpendicular to x; y completes the right-handed frame. The
    translation takes ``centroid_world`` to ``centroid_s``.

    Examples
    --------
    >>> reg = registration_from_view("-z", [0.0, 1.0, 0.0], [0.12, 0.0, 0.0])
    >>> reg.points([0.0, 1.0, -0.01]).round(6).tolist()
    [0.13, 0.0, 0.0]
    """
    x = axis_vector(view_axis)
    up = axis_vector(up_axis)
    z = up - (up @ x) * x
    if np.linalg.norm(z) < 1e-6:
        raise ValueError(f"up axis {up_axis!r} is parallel to the view axis {view_axis!r}")
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: S axes in world coordinates
    c_w = np.asarray(centroid_world, float)
    t = np.asarray(centroid_s, float) - R @ c_w
    return Registration(R, t, "view-axis", {"view_axis": view_axis if isinstance(view_axis, str) else list(x),
                                            "up_axis": up_axis if isinstance(up_axis, str) else list(up),
                                            "centroid_world_m": c_w.tolist(),
                                            "centroid_S_m": np.asarray(centroid_s, float).tolist()})


def registration_from_reference(name: str, positions, quaternions, offset=(0.0, 0.0, 0.0),
                                rotation=(1.0, 0.0, 0.0, 0.0)) -> Registration:
    """Registration to a tracked reference body (phantom, endoscope): S fixed in that body's frame.

    S's origin is ``offset`` (m) and its axes are the columns of ``R(rotation)`` (scalar-first
    quaternion), both in the reference body's frame: ``p_B = R_off p_S + offset``. The body's pose is
    its mean over the tracked samples (position mean, chordal mean rotation), so
    ``p_S = R_offᵀ (R_refᵀ (p_W − p_ref) − offset)``; how far the body moved from that mean is
    reported in ``params`` (a reference that moves is not followed sample by sample).

    Parameters
    ----------
    name : str
        The reference rigid body's name (for the record).
    positions : (N, 3)
        Its tracked positions, m (NaN rows are skipped).
    quaternions : (N, 4)
        Its scalar-first orientations.
    offset : (3,)
    rotation : (4,)

    Examples
    --------
    >>> import numpy as np
    >>> reg = registration_from_reference("Ref", np.array([[1.0, 2.0, 3.0]]), np.array([[1.0, 0, 0, 0]]),
    ...                                   offset=(0.1, 0.0, 0.0))
    >>> reg.points([1.2, 2.0, 3.0]).round(12).tolist()
    [0.1, 0.0, 0.0]
    """
    P = np.asarray(positions, float)
    Q = np.asarray(quaternions, float)
    ok = np.isfinite(P).all(axis=1) & np.isfinite(Q).all(axis=1)
    if not ok.any():
        raise ValueError(f"reference rigid body {name!r} is never tracked")
    Rs = matrix_from_quaternion(Q[ok])
    # Chordal mean: the rotation nearest to the mean matrix (SVD projection).
    U, _, Vt = np.linalg.svd(Rs.mean(axis=0))
    R_ref = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    p_ref = P[ok].mean(axis=0)
    R_off = matrix_from_quaternion(np.asarray(rotation, float))
    t_off = np.asarray(offset, float)
    R = R_off.T @ R_ref.T
    t = -R_off.T @ (R_ref.T @ p_ref + t_off)
    cosang = np.clip((np.einsum("ij,nij->n", R_ref, Rs) - 1.0) / 2.0, -1.0, 1.0)
    return Registration(R, t, "reference body", {
        "reference": name, "samples": int(ok.sum()), "offset_m": t_off.tolist(),
        "rotation_wxyz": [float(v) for v in rotation], "body_position_m": p_ref.tolist(),
        "body_rotation": R_ref.tolist(),
        "body_motion_max_m": float(np.linalg.norm(P[ok] - p_ref, axis=1).max()),
        "body_rotation_max_deg": float(np.degrees(np.arccos(cosang)).max())})


def resample_poses(times, positions, quaternions, grid, max_gap: float):
    """Poses at ``grid`` times from tracked samples, short gaps filled, long gaps cut.

    Positions are interpolated linearly, quaternions by slerp (shortest arc).
    A grid time between two tracked samples more than ``max_gap`` + one
    sample interval apart (i.e. more than ``max_gap`` seconds missing), or
    outside the tracked span, is cut.

    Parameters
    ----------
    times : (M,)
        Times of tracked samples (increasing).
    positions : (M, 3), quaternions : (M, 4)
    grid : (G,)
    max_gap : float
        s.

    Returns
    -------
    positions (G, 3), quaternions (G, 4), status (G,) int
        ``status``: 0 original sample, 1 filled, 2 cut (values NaN).
    """
    t = np.asarray(times, float)
    g = np.asarray(grid, float)
    G = g.shape[0]
    P = np.full((G, 3), np.nan)
    Q = np.full((G, 4), np.nan)
    status = np.full(G, STATUS_CUT, dtype=np.int8)
    if t.size == 0:
        return P, Q, status
    dt = np.median(np.diff(g)) if G > 1 else 0.0
    tol = 1e-6 + 1e-3 * dt
    j = np.searchsorted(t, g - tol, side="left")  # first tracked time ≥ g − tol
    exact = (j < t.size) & (np.abs(t[np.minimum(j, t.size - 1)] - g) <= tol)
    jj = np.minimum(j, t.size - 1)
    P[exact] = positions[jj[exact]]
    Q[exact] = quaternions[jj[exact]]
    status[exact] = STATUS_ORIGINAL
    inner = ~exact & (j > 0) & (j < t.size)
    if np.any(inner):
        hi = j[inner]
        lo = hi - 1
        gap = t[hi] - t[lo]
        missing = gap - dt  # time without samples
        ok = missing <= max_gap + tol
        idx = np.flatnonzero(inner)[ok]
        lo, hi = lo[ok], hi[ok]
        u = (g[idx] - t[lo]) / (t[hi] - t[lo])
        P[idx] = positions[lo] + u[:, None] * (positions[hi] - positions[lo])
        Q[idx] = quaternion_slerp(quaternions[lo], quaternions[hi], u)
        status[idx] = STATUS_FILLED
    return P, Q, status


def fill_uniform(times, values, rate: float, max_gap: float):
    """Put samples on a uniform grid at ``rate`` (from the first sample), filling gaps linearly.

    Returns ``grid (G,)``, ``values (G, k)`` (every grid point has a value, so
    a filter can run), and ``status (G,)`` (0 original, 1 filled, 2 in a gap
    longer than ``max_gap``: filled for filtering but to be cut later).
    """
    t = np.asarray(times, float)
    v = np.asarray(values, float)
    if t.size == 0 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError("fill_uniform needs at least one sample and finite times and values")
    n = int(round((t[-1] - t[0]) * rate)) + 1
    if n > 100 * t.size + 10 * rate:
        raise ValueError(f"{t.size} samples span {t[-1] - t[0]:.6g} s at {rate:g} Hz: too sparse to fill")
    grid = t[0] + np.arange(n) / rate
    k = np.rint((t - t[0]) * rate).astype(np.int64)
    if k.size == n and np.all(k == np.arange(n)):
        return grid, v.copy(), np.zeros(n, np.int8)
    out = np.empty((n, v.shape[1]))
    for c in range(v.shape[1]):
        out[:, c] = np.interp(grid, t, v[:, c])
    status = np.full(n, STATUS_FILLED, np.int8)
    status[k] = STATUS_ORIGINAL
    dk = np.diff(k)
    for a, d in zip(k[:-1][dk > 1], dk[dk > 1]):
        if (d - 1) / rate > max_gap:
            status[a + 1: a + d] = STATUS_CUT
    return grid, out, status


def lowpass(x, rate: float, cutoff: float | None, order: int = 4):
    """Zero-phase Butterworth low-pass (``scipy.signal.sosfiltfilt``) along axis 0.

    ``cutoff`` in Hz; ``None`` or ≥ Nyquist returns ``x`` unchanged.
    """
    from scipy.signal import butter, sosfiltfilt

    x = np.asarray(x, float)
    if cutoff is None or cutoff >= 0.5 * rate:
        return x
    sos = butter(order, cutoff, btype="low", fs=rate, output="sos")
    padlen = min(3 * (2 * len(sos) + 1) * 4, x.shape[0] - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=max(padlen, 0))


def estimate_time_offset(tracker_times, tip_positions, ft_times, ft_forces, *, window=(0.0, 10.0),
                         max_lag: float = 5.0, rate: float = 1000.0, smooth_hz: float = 8.0):
    """Offset ``δ`` with ``t_tracker = t_loadcell + δ``, from a tap event.

    At the tap the tool stops abruptly as the force rises, so the tool's
    deceleration (−d|v|/dt, clipped at 0) and the rate of rise of the force
    magnitude (d|f|/dt, clipped at 0) peak together. Their cross-correlation
    over lags in [−max_lag, max_lag], each lag normalised by the energy of the
    force signal it overlaps (with a parabolic refinement of the peak), gives δ.
    Both signals are first low-passed alike (``smooth_hz``,
    zero-phase) so tracker noise does not dominate the derivative. Only tracker samples within ``window`` (tracker clock, s)
    and load-cell samples within ``window − δ`` for any admissible δ are used.

    Parameters
    ----------
    tracker_times : (M,)
    tip_positions : (M, 3)
        Any frame (speed is frame-independent), NaN-free.
    ft_times : (K,)
    ft_forces : (K, 3)
        Preferably low-passed.

    Returns
    -------
    offset : float
        s.
    score : float
        Normalised correlation at the peak, in [0, 1] (below ~0.3 the event is doubtful).
    """
    from scipy.signal import correlate

    tt = np.asarray(tracker_times, float)
    for label, arr in (("tracker times", tt), ("tip positions", tip_positions), ("load-cell times", ft_times),
                       ("forces", ft_forces)):
        if not np.all(np.isfinite(np.asarray(arr, float))):
            raise ValueError(f"{label} contain NaN or inf: the correlation would be meaningless")
    w0, w1 = window
    m = (tt >= w0) & (tt <= w1)
    if m.sum() < 10:
        raise ValueError(f"fewer than 10 tracker samples in the tap window {window} s")
    tt, pp = tt[m], np.asarray(tip_positions, float)[m]
    ft_t = np.asarray(ft_times, float)
    mf = (ft_t >= w0 - max_lag) & (ft_t <= w1 + max_lag)
    if mf.sum() < 10:
        raise ValueError("fewer than 10 load-cell samples near the tap window")
    ft_t = ft_t[mf]
    ff = np.asarray(ft_forces, float)[mf]
    # Both signals on a fine uniform grid, both low-passed by the same zero-phase
    # filter: differentiating raw tracker noise (~0.3 mm at 120 Hz) would swamp the event,
    # and equal filtering keeps the two peaks' shapes alike (no relative delay).
    g1 = np.arange(tt[0], tt[-1], 1.0 / rate)
    pg = np.column_stack([np.interp(g1, tt, pp[:, i]) for i in range(3)])
    pg = lowpass(pg, rate, smooth_hz)
    speed = np.linalg.norm(np.gradient(pg, g1, axis=0), axis=1)
    dec = np.clip(-np.gradient(speed, g1), 0, None)
    g2 = np.arange(ft_t[0], ft_t[-1], 1.0 / rate)
    fg = np.column_stack([np.interp(g2, ft_t, ff[:, i]) for i in range(3)])
    mag = np.linalg.norm(lowpass(fg, rate, smooth_hz), axis=1)
    rise = np.clip(np.gradient(mag, g2), 0, None)
    a = dec - dec.mean()
    b = rise - rise.mean()
    c = correlate(a, b, mode="full", method="fft")
    lags = np.arange(-(len(b) - 1), len(a)) / rate  # lag L: a[n] ~ b[n - L]
    # t_tracker(g1[n]) matches t_ft(g2[n - L]): δ = g1[0] - g2[0] + L
    delta = g1[0] - g2[0] + lags
    ok = np.abs(delta) <= max_lag
    if not np.any(ok):
        raise ValueError("no admissible lag within max_lag")
    # Normalise each lag by the energy of the part of the force signal it overlaps:
    # otherwise a large force rise later in the task (a grasp) outscores the tap
    # whenever it falls inside the search range, as it does in short recordings.
    na, nb = len(a), len(b)
    L = np.arange(-(nb - 1), na)
    b2 = np.concatenate([[0.0], np.cumsum(b * b)])
    lo, hi = np.clip(-L, 0, nb), np.clip(na - L, 0, nb)
    norm_b = np.sqrt(np.maximum(b2[hi] - b2[lo], 0.0))
    ncc = c / (np.linalg.norm(a) * np.maximum(norm_b, 1e-3 * norm_b.max()) + 1e-300)
    ci = np.where(ok, ncc, -np.inf)
    i = int(np.argmax(ci))
    frac = 0.0
    if 0 < i < len(c) - 1 and np.isfinite(ci[i - 1]) and np.isfinite(ci[i + 1]):
        y0, y1, y2 = ci[i - 1], ci[i], ci[i + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    score = float(min(1.0, ncc[i]))
    if not (np.isfinite(delta[i] + frac) and np.isfinite(score)):
        raise ValueError("the correlation peak is not finite")
    for label, sig in (("force", mag), ("tool position", pg)):
        if np.ptp(sig, axis=0).max() <= 1e-9 * max(1.0, float(np.abs(sig).max())):
            raise ValueError(f"no tap: the {label} does not change in the tap window")
    return float(delta[i] + frac / rate), max(0.0, score)
