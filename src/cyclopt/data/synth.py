"""Synthetic ESD recordings that go through the real ingest path (the embedded default).

:func:`esd_recording` writes what the rig would have written: a Motive CSV
(two rigid bodies, ``LeftGrasper`` and ``RightKnife``, 120 Hz, quaternions,
brief occlusions, Y-up tracker world), an ATI DAQ F/T CSV (1 kHz, N and
N-mm, load-cell frame) for the grasper, and a pivot-calibration take per
instrument; and returns the ground truth (tip poses and loads in S) and the
:class:`~cyclopt.data.pipeline.IngestOptions` that describe the rig.
:func:`default_taskspace` generates, writes, ingests and returns the
:class:`~cyclopt.data.taskspace.TaskSpace`.

Who performs the task is a :class:`SurgeonProfile` (lesion position, hand
posture, speed, tremor, grasp force); the apparatus is a :class:`Rig`.
:func:`cohort_profiles` / :func:`cohort_recordings` give several surgeons ×
repeats. Every modelling choice and its source: ``docs/data.md``.

Preset ``"esd"`` (the default) is true to the seed's recorded ESD task: the
smooth ESD motion is calibrated (:mod:`cyclopt.data.esdfacts`) so that the
ingested task-space has the published figures (triangulating tools at −40° /
+46° yaw, their spread about the mean, extents, each hand's side of the axis,
5-36 mm distal of the 100 mm scaffold), the grasper above the knife, lifted
clear wherever the two would touch (0 impossible poses,
:func:`cyclopt.data.contact.impossible_poses`). Preset ``"esd-legacy"`` is
the generator before issue 22, byte for byte (tools along the axis, shafts
through each other in 7.5 % of the samples), kept to reproduce earlier
results. Geometry in S (MODEL.md): x along the scaffold axis, distal; z up;
y to the left as seen from the endoscope. Both ESD presets share the lesion
(20 mm, on a tissue surface tilted 30° toward the endoscope, x ≈ 125 mm,
z ≈ −8 mm) and the steps.

Examples
--------
>>> import tempfile
>>> rec = esd_recording(1, tempfile.mkdtemp(), preset="mockup", duration=15.0)
>>> rec.motive.name, rec.ft.name
('take.csv', 'ft.csv')
>>> sorted(rec.truth.tracks)
['left', 'right']
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .. import _json as strict_json
from .._atomic import atomic_write_text
from ..rotations import matrix_from_yaw_pitch_roll, quaternion_from_matrix, rot_x, rot_y, rot_z
from .ati import write_ati_daq
from .contact import impossible_poses
from .esdfacts import ESD_FACTS, DirectionMap, PositionMap, yaw_pitch_of
from .motive import MotiveBody, write_motive
from .pipeline import IngestOptions, InstrumentOptions, LoadCellOptions, RegistrationOptions, ingest
from .taskspace import TaskSpace, Track, save_taskspace

__all__ = ["SurgeonProfile", "Rig", "SynthRecording", "esd_recording", "default_taskspace", "cohort_profiles",
           "cohort_recordings", "PRESETS", "SEED_GRASPER_LOAD"]

Vec3 = tuple[float, float, float]
PRESETS = ("esd", "esd-legacy", "mockup")
Preset = Literal["esd", "esd-legacy", "mockup"]
#: One instant of the seed's grasper load, load-cell frame, N.
SEED_GRASPER_LOAD = (-1.66, 0.09, -1.16)
#: The default profile's lesion centre, m in S: the calibration boxes below move with a profile's lesion.
_LESION0 = (0.125, 0.0, -0.008)
#: Preset "esd": where each instrument's tips go (bounding box, m in S, for the default lesion). Extents
#: as the facts (:data:`cyclopt.data.esdfacts.ESD_FACTS`): left 24 x 26 x 23 mm, right 31 x 28 x 25 mm;
#: left at y < -1.6 mm, right at y > +1.7 mm (0.4 mm inside, for the tracker noise); 5-36 mm distal of
#: the 100 mm scaffold. The grasper works higher (it lifts the flap), the knife lower, beneath it.
_BOXES = {"left": ((0.108, -0.028, 0.0), (0.132, -0.002, 0.023)),
          "right": ((0.1052, 0.0021, -0.021), (0.1358, 0.0301, 0.004))}
#: Each box is inset by this much per side before the tracker's noise (about 0.2 mm RMS at the tip)
#: widens the ingested extents again (measured: +0.9-1.1 mm per axis on seed 0).
_NOISE_INSET = 0.0005


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class SurgeonProfile(_Frozen):
    """Who performs the task (SI units; angles in degrees as people state them).

    Attributes
    ----------
    lesion_center : (3,)
        m in S.
    lesion_diameter : float
        m (ESD case: 20 mm).
    surface_tilt_deg : float
        Tissue surface normal tilted from +z toward −x (facing the endoscope).
    roll_left_deg, roll_right_deg, pitch_bias_deg : float
        Hand posture: instrument roll and extra pitch.
    speed : float
        1 = nominal; durations scale by 1/speed.
    tremor_rms : float
        Physiological tremor, m RMS per axis, band ``tremor_hz`` ± 2 Hz.
    grasp_force : float
        Scale of the grasper's retraction load (1: peak ≈ the seed's [−1.66, 0.09, −1.16] N).
    yaw_bias_deg, spread_scale : float
        Preset ``"esd"`` only: added to both instruments' mean yaw (posture), and the factor on the
        spread of the tool direction about its mean (steadiness); 0 and 1 give the facts' figures.
    """

    name: str = "surgeon-0"
    lesion_center: Vec3 = (0.125, 0.0, -0.008)
    lesion_diameter: float = Field(0.020, gt=0.005, lt=0.04)
    surface_tilt_deg: float = Field(30.0, ge=0, le=60)
    roll_left_deg: float = 20.0
    roll_right_deg: float = -15.0
    pitch_bias_deg: float = 0.0
    speed: float = Field(1.0, gt=0.2, lt=5)
    tremor_rms: float = Field(30e-6, ge=0, le=1e-3)
    tremor_hz: float = Field(10.0, ge=4, le=14)
    grasp_force: float = Field(1.0, ge=0, le=3)
    yaw_bias_deg: float = Field(0.0, ge=-15, le=15)
    spread_scale: float = Field(1.0, gt=0.3, lt=3)


class Rig(_Frozen):
    """The recording apparatus (SI).

    Attributes
    ----------
    camera_rate, ft_rate : float
        Hz (Prime 13 at 120 Hz; Nano17 via DAQ at 1 kHz).
    marker_noise : float
        Rigid-body position noise, m RMS per axis.
    rotation_noise : float
        Rigid-body orientation noise, rad RMS per axis.
    ft_force_noise, ft_torque_noise : float
        Load-cell noise, N and N·m RMS per axis.
    tip_length : float
        Distance from the marker cluster (rigid-body pivot) to the tip along the shaft, m.
    sensor_lever : float
        Distance from the load cell's origin to the grasper tip, m.
    occlusion_rate : float
        Brief occlusions per second per body (1-15 frames each).
    long_occlusion : float
        One long occlusion of the knife during dissection, s (0: none).
    """

    camera_rate: float = 120.0
    ft_rate: float = 1000.0
    marker_noise: float = 1.0e-4
    rotation_noise: float = 1.0e-3
    ft_force_noise: float = 0.004
    ft_torque_noise: float = 2.0e-5
    tip_length: float = 0.20
    sensor_lever: float = 0.030
    occlusion_rate: float = 0.1
    long_occlusion: float = 0.5
    ft_delay: tuple[float, float] = (0.5, 1.5)


@dataclass(frozen=True)
class SynthRecording:
    """Files written by :func:`esd_recording` and the truth to check the pipeline against.

    ``truth``: tip poses and loads in S at every tracker frame in the task
    window (tap trimmed), loads being the external load on the tip;
    ``options``: the rig description for :func:`~cyclopt.data.pipeline.ingest`;
    ``time_offset``: the true ``t_tracker − t_loadcell``.
    """

    motive: Path
    ft: Path
    pivots: dict
    options: IngestOptions
    truth: TaskSpace
    time_offset: float
    tap_time: float
    directory: Path


# --------------------------------------------------------------------------- geometry helpers

def _lesion_frame(p: SurgeonProfile):
    a = np.radians(p.surface_tilt_deg)
    n = np.array([-np.sin(a), 0.0, np.cos(a)])  # surface normal, toward the endoscope and up
    u = np.array([0.0, 1.0, 0.0])               # lateral (left)
    v = np.cross(u, n)                          # in-plane, distal and up
    return np.asarray(p.lesion_center, float), u, v, n


class _Keys:
    """Keyframes of one instrument: time, tip position (S), extra yaw/pitch/roll (rad), force (S)."""

    def __init__(self):
        self.rows = []

    def add(self, t, pos, dyaw=0.0, dpitch=0.0, roll=0.0, force=(0.0, 0.0, 0.0)):
        if self.rows and t <= self.rows[-1][0]:
            t = self.rows[-1][0] + 1e-3
        self.rows.append((float(t), *np.asarray(pos, float), dyaw, dpitch, roll, *np.asarray(force, float)))

    @property
    def last(self):
        r = self.rows[-1]
        return r[0], np.array(r[1:4]), r[4], r[5], r[6], np.array(r[7:10])

    def hold(self, t, **kw):
        _, p, dy, dp, ro, f = self.last
        args = dict(dyaw=dy, dpitch=dp, roll=ro, force=f)
        args.update(kw)
        self.add(t, p, **args)

    def interpolant(self):
        from scipy.interpolate import PchipInterpolator

        a = np.array(self.rows)
        return PchipInterpolator(a[:, 0], a[:, 1:], axis=0, extrapolate=False), a[0, 0], a[-1, 0]


def _base_direction_angles(p_tip, base):
    d = p_tip - base
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    yaw = np.arctan2(d[..., 1], d[..., 0])
    pitch = -np.arcsin(np.clip(d[..., 2], -1, 1))
    return yaw, pitch


def _bandlimited(rng, t, lo, hi, rms, k):
    """``k`` channels of Gaussian noise band-passed to [lo, hi] Hz, ``rms`` per channel, at times ``t`` (uniform)."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / (t[1] - t[0])
    x = rng.standard_normal((t.size, k))
    sos = butter(2, [lo, hi], btype="band", fs=fs, output="sos") if lo > 0 else butter(2, hi, fs=fs, output="sos")
    y = sosfiltfilt(sos, x, axis=0)
    s = y.std(axis=0)
    return y * (rms / np.where(s > 0, s, 1.0))


# --------------------------------------------------------------------------- the task

def _esd_keys(rng, prof: SurgeonProfile, scale: float):
    """Keyframes for the ESD steps (seed §IV-B). Returns (left, right, tap_time, t_end)."""
    c, u, v, n = _lesion_frame(prof)
    r_les = prof.lesion_diameter / 2
    r_mark, r_cut = r_les + 0.005, r_les + 0.007
    L, R = _Keys(), _Keys()
    park_l = np.array([c[0] - 0.018, 0.016, c[2] + 0.016])
    park_r = np.array([c[0] - 0.018, -0.016, c[2] + 0.016])
    rl, rr = np.radians(prof.roll_left_deg), np.radians(prof.roll_right_deg)
    pb = np.radians(prof.pitch_bias_deg)
    jit = lambda s: rng.normal(0.0, s)  # noqa: E731
    t = 0.0
    L.add(t, park_l, roll=rl, dpitch=pb)
    R.add(t, park_r, roll=rr, dpitch=pb)
    # Tap: the grasper taps the tissue surface beside the lesion (time-alignment event).
    tap_pt = c + (r_cut + 0.004) * u - 0.006 * v
    t += 1.0 * scale
    L.add(t, tap_pt + 0.024 * n, roll=rl, dpitch=pb)
    t_tap = t + 0.6
    f_tap = 2.5 * n
    L.add(t_tap - 0.3, tap_pt + 0.024 * n, roll=rl, dpitch=pb)
    # Constant approach speed (80 mm/s) until contact, then the tool stops within ~30 ms while the
    # contact force rises: the deceleration and the force rise coincide, as in a real tap.
    L.add(t_tap - 0.05, tap_pt + 0.004 * n, roll=rl, dpitch=pb)
    L.add(t_tap, tap_pt, roll=rl, dpitch=pb)
    L.add(t_tap + 0.005, tap_pt - 0.0003 * n, roll=rl, dpitch=pb, force=0.5 * f_tap)
    L.add(t_tap + 0.015, tap_pt - 0.00045 * n, roll=rl, dpitch=pb, force=0.85 * f_tap)
    L.add(t_tap + 0.03, tap_pt - 0.0005 * n, roll=rl, dpitch=pb, force=f_tap)
    L.add(t_tap + 0.25, tap_pt - 0.0005 * n, roll=rl, dpitch=pb, force=f_tap)
    L.add(t_tap + 0.30, tap_pt + 0.001 * n, roll=rl, dpitch=pb)
    L.add(t_tap + 0.8, tap_pt + 0.02 * n, roll=rl, dpitch=pb)
    t = t_tap + 1.6
    L.add(t, park_l, roll=rl, dpitch=pb)
    R.add(t, park_r, roll=rr, dpitch=pb)
    t_task = t + 0.2
    # 1. Marking dots around the lesion (knife), grasper idle.
    n_dots = 8
    for k in range(n_dots):
        a = 2 * np.pi * k / n_dots + jit(0.05)
        dot = c + r_mark * (np.cos(a) * v + np.sin(a) * u)
        roll = rr + np.radians(25) * np.sin(a)
        t += 1.0 * scale
        R.add(t, dot + 0.005 * n, dpitch=pb + np.radians(8), roll=roll)
        t += 0.35 * scale
        R.add(t, dot - 0.0003 * n, dpitch=pb + np.radians(10), roll=roll, force=0.05 * -n)
        t += 0.6 * scale
        R.add(t, dot - 0.0003 * n, dpitch=pb + np.radians(10), roll=roll, force=0.05 * -n)
        t += 0.4 * scale
        R.add(t, dot + 0.004 * n, dpitch=pb + np.radians(8), roll=roll)
    L.add(t * 0.5 + t_task * 0.5, park_l + np.array([0.002, -0.002, 0.001]), roll=rl + np.radians(5), dpitch=pb)
    L.add(t, park_l, roll=rl, dpitch=pb)
    # 2. Circumferential incision (knife traces the circle; grasper gives light counter-traction).
    n_seg = 36
    a0 = np.pi / 2
    for k in range(n_seg + 1):
        a = a0 + 2 * np.pi * k / n_seg
        pt = c + r_cut * (np.cos(a) * v + np.sin(a) * u) - 0.0005 * n
        t += 1.2 * scale * (1 + 0.2 * jit(1.0) if k else 1.0)
        R.add(t, pt, dyaw=np.radians(10) * np.sin(a), dpitch=pb + np.radians(12), roll=rr + np.radians(30) * np.cos(a),
              force=0.08 * -n)
        if k % 6 == 0:
            side = c + (r_cut + 0.006) * (np.cos(a + np.pi) * v + abs(np.sin(a + np.pi)) * u) + 0.001 * n
            L.add(t, side, roll=rl, dpitch=pb + np.radians(5), force=prof.grasp_force * 0.3 * -n)
    t += 1.0 * scale
    R.add(t, park_r, roll=rr, dpitch=pb)
    L.add(t, park_l, roll=rl, dpitch=pb)
    # 3. Submucosal dissection: the grasper lifts and retracts the flap; the knife sweeps beneath it.
    f_seed_tip = np.array([-SEED_GRASPER_LOAD[0], -SEED_GRASPER_LOAD[1], SEED_GRASPER_LOAD[2]])  # R_TS = R_z(π)
    grasp = c - r_cut * np.cos(np.radians(30)) * v + r_cut * np.sin(np.radians(30)) * u
    n_strokes = 28
    t_dis0 = t
    regrasp = {9, 19}
    for k in range(n_strokes):
        prog = (k + 1) / n_strokes  # dissection progress
        lift, retract = 0.004 + 0.008 * prog, 0.005 * prog
        g_pos = grasp + lift * n - retract * v + 0.002 * prog * u
        pitch_g = pb - np.radians(10) - np.radians(15) * prog  # tip pitched up to lift
        roll_g = rl + np.radians(10) * np.sin(3 * prog)
        yaw_g, pitch_abs = _base_direction_angles(g_pos, np.array([0.0, 0.012, 0.0]))
        Rg = matrix_from_yaw_pitch_roll(np.array([yaw_g, pitch_abs + pitch_g, roll_g]))
        load = prof.grasp_force * (0.55 + 0.45 * prog) * (1 + 0.15 * jit(1.0)) * (Rg @ f_seed_tip)
        if k in regrasp:  # release, move to a fresh grip, grasp again
            t += 1.0 * scale
            L.add(t, g_pos - 0.004 * n, dpitch=pitch_g, roll=roll_g)
            t += 1.0 * scale
            L.add(t, g_pos - 0.001 * n, dpitch=pitch_g, roll=roll_g, force=0.3 * load)
        # knife stroke: lateral sweep under the flap, advancing distally
        depth = -r_cut * np.cos(np.radians(30)) + (2 * r_cut * 0.8) * prog
        y0, y1 = (-0.012, 0.012) if k % 2 == 0 else (0.012, -0.012)
        for yy in (y0, 0.5 * (y0 + y1), y1):
            pt = c + depth * v + (yy + jit(0.001)) * u + (0.002 + 0.002 * prog) * n
            t += 0.8 * scale
            R.add(t, pt, dyaw=np.radians(12) * np.sign(yy), dpitch=pb - np.radians(15) - np.radians(10) * prog,
                  roll=rr + np.radians(35) * (yy / 0.012), force=0.05 * -n)
        L.add(t, g_pos, dpitch=pitch_g, roll=roll_g, force=load)
    t_long_occ = 0.5 * (t_dis0 + t)
    t += 1.5 * scale
    L.add(t, park_l, roll=rl, dpitch=pb)
    R.add(t, park_r, roll=rr, dpitch=pb)
    t += 1.0 * scale
    L.hold(t)
    R.hold(t)
    return L, R, t_tap, t_task, t, t_long_occ


def _mockup_keys(rng, prof: SurgeonProfile, scale: float):
    """The mock-up simple task (seed §IIc baseline): a tap, then the grasper holds a light load
    while moving it around a 16 mm square; the knife traces a 15 mm circle."""
    c = np.asarray(prof.lesion_center, float)
    L, R = _Keys(), _Keys()
    park_l = c + np.array([-0.015, 0.012, 0.012])
    park_r = c + np.array([-0.015, -0.012, 0.012])
    rl, rr = np.radians(prof.roll_left_deg), np.radians(prof.roll_right_deg)
    t = 0.0
    L.add(t, park_l, roll=rl)
    R.add(t, park_r, roll=rr)
    tap_pt = c + np.array([0.0, 0.012, -0.004])
    t += 1.0
    L.add(t, tap_pt + [0, 0, 0.024], roll=rl)
    t_tap = t + 0.6
    L.add(t_tap - 0.3, tap_pt + [0, 0, 0.024], roll=rl)
    L.add(t_tap - 0.05, tap_pt + [0, 0, 0.004], roll=rl)
    L.add(t_tap, tap_pt, roll=rl)
    L.add(t_tap + 0.005, tap_pt - [0, 0, 0.0003], roll=rl, force=(0, 0, 1.25))
    L.add(t_tap + 0.015, tap_pt - [0, 0, 0.00045], roll=rl, force=(0, 0, 2.1))
    L.add(t_tap + 0.03, tap_pt - [0, 0, 0.0005], roll=rl, force=(0, 0, 2.5))
    L.add(t_tap + 0.25, tap_pt - [0, 0, 0.0005], roll=rl, force=(0, 0, 2.5))
    L.add(t_tap + 0.30, tap_pt + [0, 0, 0.001], roll=rl)
    L.add(t_tap + 0.8, tap_pt + [0, 0, 0.02], roll=rl)
    t = t_tap + 1.6
    L.add(t, park_l, roll=rl)
    R.add(t, park_r, roll=rr)
    t_task = t + 0.2
    corners = [(-0.008, 0.004), (0.008, 0.004), (0.008, 0.020), (-0.008, 0.020)]
    n_loops = 2
    steps = 12 * n_loops
    for k in range(steps + 1):
        t += 1.0 * scale
        cx, cy = corners[k % 4]
        L.add(t, c + np.array([cx, cy, 0.004]), roll=rl + np.radians(15) * np.sin(k), dpitch=np.radians(10) * np.cos(k),
              force=prof.grasp_force * np.array([0.2, 0.0, -0.45]))
        a = 2 * np.pi * k / 12
        R.add(t, c + np.array([0.0075 * np.cos(a), -0.008 + 0.0075 * np.sin(a), 0.0]),
              roll=rr + np.radians(20) * np.cos(a), dyaw=np.radians(8) * np.sin(a), dpitch=np.radians(12))
    t += 1.0 * scale
    L.add(t, park_l, roll=rl)
    R.add(t, park_r, roll=rr)
    return L, R, t_tap, t_task, t, None


# --------------------------------------------------------------------------- rig transforms

def _rig_frames():
    """Tracker world (Motive, Y up) → S: S x = world −Z (the endoscope's view), S z = world +Y."""
    R_reg = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # rows: S axes in world coords
    origin_w = np.array([0.35, 1.05, 0.60])  # where S's origin sits in the room, m
    t_reg = -R_reg @ origin_w
    # Body-to-tip: rigid bodies created with the instrument along the view axis, tilted 5°.
    R_bt = R_reg.T @ rot_x(np.radians(5.0)) @ rot_y(np.radians(-4.0))
    R_ts = rot_z(np.pi)  # sensor x points proximally, y to the right: R_TS = R_z(180°)
    return R_reg, t_reg, R_bt, R_ts


def _q(R):
    return tuple(float(x) for x in quaternion_from_matrix(R))


def _small_rotations(rng, n, sigma):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(rng.normal(0.0, sigma, (n, 3))).as_matrix()


def _occlusions(rng, n, rate_hz, per_s, long_span=None):
    """Boolean (n,) occluded mask: brief occlusions (1-15 frames) at ``per_s`` per second, plus ``long_span`` (i0, i1)."""
    occ = np.zeros(n, bool)
    k = rng.poisson(per_s * n / rate_hz)
    for s in rng.integers(0, n, k):
        occ[s: s + int(rng.integers(1, 16))] = True
    if long_span is not None:
        occ[long_span[0]: long_span[1]] = True
    occ[:3] = False  # tracked at the start and end, as a take usually is
    occ[-3:] = False
    return occ


# --------------------------------------------------------------------------- public API

def _calibration(prof: SurgeonProfile, name: str, pos, Rt):
    """Preset "esd": the maps that take the smooth motion ``pos (N, 3)``, ``Rt (N, 3, 3)`` (task window,
    tracker frames) onto the facts' figures, moved by the profile's lesion, yaw bias and spread scale."""
    f = ESD_FACTS[name]
    shift = np.asarray(prof.lesion_center, float) - np.asarray(_LESION0)
    lo, hi = _BOXES[name]
    pmap = PositionMap.fit(pos, np.asarray(lo) + shift + _NOISE_INSET, np.asarray(hi) + shift - _NOISE_INSET)
    k = prof.spread_scale
    spread = tuple(k * v for v in f["spread"])
    b = prof.yaw_bias_deg
    pitch = (f["pitch_range"][0] + prof.pitch_bias_deg, f["pitch_range"][1] + prof.pitch_bias_deg)
    yaw_range = (f["yaw_range"][0] + b, f["yaw_range"][1] + b)
    dmap = DirectionMap.fit(Rt[:, :, 0], f["yaw_mean"] + b, pitch, yaw_range, spread)
    return pmap, dmap


#: Preset "esd": the truth keeps the instruments' axes at least this far beyond touching (m), so that
#: the tracker's noise does not bring them into contact in the ingested task.
_CONTACT_MARGIN = 0.8e-3


def _lift(truth_of, cals, t, rounds: int = 8):
    """The grasper's lift ``(t, h)`` (s, m; added to its z) that keeps the two instruments apart.

    ``truth_of(cals)`` gives both tracks at times ``t`` for the calibrations ``cals``. Where the
    instruments' axes (tip back to the scaffold's distal plane, :func:`~cyclopt.data.contact.
    impossible_poses`) come closer than their radii plus :data:`_CONTACT_MARGIN`, the grasper is
    lifted by the deficit, spread smoothly over ±1 s (it lifts the flap higher while the knife
    passes beneath); repeated until no sample is short. Returns None when nothing needs lifting.
    """
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    h = np.zeros(t.size)
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(1.0 / dt)))
    for _ in range(rounds):
        c = dict(cals)
        c["left"] = (*cals["left"][:2], (t, h))
        rep = impossible_poses(truth_of(c))
        deficit = np.maximum(0.0, _CONTACT_MARGIN - rep.gap)
        if not deficit.any():
            return (t, h) if h.any() else None
        bump = maximum_filter1d(deficit, 2 * w + 1)
        h = h + 1.5 * gaussian_filter1d(bump, w / 2.0) + deficit
    raise RuntimeError(f"synthetic ESD: the instruments still touch at {int((deficit > 0).sum())} samples after "
                       f"{rounds} lifts")


def esd_recording(rng=None, out_dir=".", *, preset: Preset = "esd", duration: float | None = None,
                  profile: SurgeonProfile | None = None, rig: Rig | None = None, write_truth: bool = True) -> SynthRecording:
    """Write a synthetic ESD (or mock-up) recording to ``out_dir``, deterministic for ``rng``.

    Parameters
    ----------
    rng : seed or numpy Generator
    out_dir : path-like
        Gets ``take.csv`` (Motive), ``ft.csv`` (ATI DAQ F/T), ``pivot_left.csv``,
        ``pivot_right.csv``, ``ingest.json`` (the rig as ingest options) and,
        with ``write_truth``, ``truth.npz``.
    preset : ``"esd"`` (about 150 s: tap, 8 marking dots, circumferential
        incision, submucosal dissection; calibrated to the seed's recorded ESD
        figures), ``"esd-legacy"`` (the same steps, the generator before issue 22)
        or ``"mockup"`` (about 30 s).
    duration : float, optional
        Target length of the recording, s (phases are scaled).
    profile : SurgeonProfile, optional
    rig : Rig, optional

    Returns
    -------
    SynthRecording
    """
    rng = np.random.default_rng(rng)
    prof = profile or SurgeonProfile()
    rig = rig or Rig()
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    make = _mockup_keys if preset == "mockup" else _esd_keys
    # First pass at nominal scale to measure the length, then rescale to the target duration.
    nominal_scale = 1.0 / prof.speed
    if duration is not None:
        _, _, _, t_task0, t_end0, _ = make(np.random.default_rng(0), prof, nominal_scale)
        nominal_scale *= max(0.1, (duration - t_task0) / max(t_end0 - t_task0, 1e-9))
    L, R, t_tap, t_task, t_end, t_long = make(rng, prof, nominal_scale)

    R_reg, t_reg, R_bt, R_ts = _rig_frames()
    dt = 1.0 / rig.camera_rate
    n_frames = int(np.floor(t_end * rig.camera_rate)) + 1
    t_cam = np.arange(n_frames) / rig.camera_rate
    master = np.arange(0.0, t_end + 0.5, 1e-3)
    bases = {"left": np.array([0.0, 0.012, 0.0]), "right": np.array([0.0, -0.012, 0.0])}
    tremor_l = _bandlimited(rng, master, prof.tremor_hz - 2, prof.tremor_hz + 2, prof.tremor_rms, 3)
    tremor_r = _bandlimited(rng, master, prof.tremor_hz - 2, prof.tremor_hz + 2, prof.tremor_rms, 3)
    fluct = _bandlimited(rng, master, 0.0, 3.0, 0.05, 3)  # ±5 % slow grasp-force fluctuation

    def evaluate(keys, base, tremor, t, with_fluct, cal=None):
        f, t0, t1 = keys.interpolant()
        tc = np.clip(t, t0, t1)
        a = f(tc)
        pos = a[:, :3] + np.column_stack([np.interp(t, master, tremor[:, i]) for i in range(3)])
        yaw, pitch = _base_direction_angles(a[:, :3], base)
        Rt = matrix_from_yaw_pitch_roll(np.column_stack([yaw + a[:, 3], pitch + a[:, 4], a[:, 5]]))
        if cal is not None:  # preset "esd": the smooth motion calibrated onto the facts' figures
            pmap, dmap, lift = cal
            pos = pmap(pos)
            if lift is not None:  # the grasper lifted clear of the knife's shaft (see _lift)
                pos[:, 2] += np.interp(t, lift[0], lift[1])
            yp = yaw_pitch_of(dmap(Rt[:, :, 0]))
            R_new = matrix_from_yaw_pitch_roll(np.column_stack([yp, a[:, 5]]))
            # The load turns with the tool: in the tip frame (so at the load cell) it stays the
            # legacy generator's, i.e. the seed's measured grasper load.
            a[:, 6:9] = np.einsum("nij,nkj,nk->ni", R_new, Rt, a[:, 6:9])
            Rt = R_new
        force = a[:, 6:9]
        if with_fluct:
            force = force * (1 + np.column_stack([np.interp(t, master, fluct[:, i]) for i in range(3)]))
        return pos, Rt, force

    cals: dict = {"left": None, "right": None}
    if preset == "esd":
        win0 = t_cam >= t_task - 1e-9
        for name, keys, trem in (("left", L, tremor_l), ("right", R, tremor_r)):
            pos0, Rt0, _ = evaluate(keys, bases[name], trem, t_cam[win0], False)
            cals[name] = (*_calibration(prof, name, pos0, Rt0), None)
        cals["left"] = (*cals["left"][:2], _lift(lambda c: {
            n: Track(t_cam[win0], *evaluate(k, bases[n], tr, t_cam[win0], False, c[n])) for n, k, tr in
            (("left", L, tremor_l), ("right", R, tremor_r))}, cals, t_cam[win0]))

    truth_tracks, pivots = {}, {}
    bodies: list[MotiveBody] = []
    names = {"left": "LeftGrasper", "right": "RightKnife"}
    offsets = {}
    for name, keys, trem in (("left", L, tremor_l), ("right", R, tremor_r)):
        pos, Rt, force = evaluate(keys, bases[name], trem, t_cam, name == "left", cals[name])
        if name == "right":
            force = np.zeros_like(force)  # the knife's light contact is not measured (no load cell)
        win = t_cam >= t_task - 1e-9  # the same tolerance as the pipeline's trim
        truth_tracks[name] = Track(t_cam[win], pos[win], Rt[win], force[win], np.zeros((win.sum(), 3)))
        # Tracker world: tip pose → rigid-body pose, plus tracker noise.
        # Tip offset in the body frame (p_tip = p_B + R_B o): the tip is tip_length ahead along the shaft.
        o_body = R_bt @ np.array([rig.tip_length, 0.004 if name == "left" else -0.004, -0.006])
        offsets[name] = o_body
        p_w = (pos - t_reg) @ R_reg  # R_reg^T (p_S − t)
        R_tip_w = R_reg.T @ Rt
        R_b = R_tip_w @ R_bt.T
        p_b = p_w - R_b @ o_body
        R_noisy = R_b @ _small_rotations(rng, n_frames, rig.rotation_noise)
        p_noisy = p_b + rng.normal(0.0, rig.marker_noise, p_b.shape)
        span = None
        if name == "right" and t_long is not None and rig.long_occlusion > 0:
            i0 = int(t_long * rig.camera_rate)
            span = (i0, i0 + int(rig.long_occlusion * rig.camera_rate))
        occ = _occlusions(rng, n_frames, rig.camera_rate, rig.occlusion_rate, span)
        q = quaternion_from_matrix(R_noisy)
        p_noisy[occ] = np.nan
        q[occ] = np.nan
        err = np.abs(rng.normal(1.5e-4, 3e-5, n_frames))
        bodies.append(MotiveBody(names[name], p_noisy, q, err, asset_id=str(len(bodies) + 1)))
        # Pivot calibration take: tip held in a divot, the body swung ±25° about it for 8 s.
        tp = np.arange(0, 8.0, dt)
        ang = np.radians(25) * np.column_stack([np.sin(2 * np.pi * 0.3 * tp), np.sin(2 * np.pi * 0.23 * tp + 1),
                                                0.3 * np.sin(tp)])
        from scipy.spatial.transform import Rotation

        Rp = R_reg.T @ Rotation.from_rotvec(ang).as_matrix() @ R_bt.T
        divot = R_reg.T @ (np.array([0.12, 0.0, -0.03]) - t_reg)
        pp = divot - Rp @ o_body + rng.normal(0.0, rig.marker_noise, (tp.size, 3))
        Rp = Rp @ _small_rotations(rng, tp.size, rig.rotation_noise)
        pivots[name] = write_motive(out / f"pivot_{name}.csv", tp, [MotiveBody(names[name], pp, quaternion_from_matrix(Rp))],
                                    take_name=f"pivot_{names[name]}", frame_rate=rig.camera_rate)
    motive = write_motive(out / "take.csv", t_cam, bodies, take_name=f"synthetic_{preset.removesuffix('-legacy')}_{prof.name}",
                          frame_rate=rig.camera_rate)

    # Load cell on the grasper: starts δ after the tracker, on its own clock.
    delta = float(rng.uniform(*rig.ft_delay))
    n_ft = int(np.floor((t_end + 0.3 - delta) * rig.ft_rate))
    t_ft = np.arange(n_ft) / rig.ft_rate
    pos, Rt, f_s = evaluate(L, bases["left"], tremor_l, t_ft + delta, True, cals["left"])
    f_tip = np.einsum("nji,nj->ni", Rt, f_s)  # R_tip^T f_S
    r = np.array([-rig.sensor_lever, 0.0, 0.0])  # tip point in the sensor frame (sensor x points proximally)
    f_sensor = f_tip @ R_ts  # R_TS^T f_tip
    tau_sensor = np.cross(r, f_sensor)  # no torque at the tip (point grip): τ_s = r × f_s
    f_sensor = f_sensor + rng.normal(0.0, rig.ft_force_noise, f_sensor.shape)
    tau_sensor = tau_sensor + rng.normal(0.0, rig.ft_torque_noise, tau_sensor.shape)
    ft = write_ati_daq(out / "ft.csv", f_sensor, tau_sensor, frequency=rig.ft_rate, serial="FT99999",
                       time_started="1/1/2024 9:00:01 AM")

    opts = IngestOptions(
        instruments={k: InstrumentOptions(rigid_body=names[k], pivot=f"pivot_{k}.csv", tip_rotation=_q(R_bt))
                     for k in ("left", "right")},
        load_cell=LoadCellOptions(instrument="left", rotation=_q(R_ts), lever=tuple(r), sign=1),
        registration=RegistrationOptions(rotation=_q(R_reg), translation=tuple(float(x) for x in t_reg)),
        time_offset=None, tap_window=(0.0, t_task), trim=(t_task, None))
    meta = {"synthetic": True, "preset": preset, "profile": prof.model_dump(), "rig": rig.model_dump(),
            "time_offset_s": delta, "tap_time_s": t_tap, "task_start_s": t_task, "duration_s": t_end,
            "tip_offsets_m": {k: v.tolist() for k, v in offsets.items()}}
    truth = TaskSpace(truth_tracks, meta)
    atomic_write_text(out / "ingest.json", opts.model_dump_json(indent=2) + "\n")
    if write_truth:
        save_taskspace(truth, out / "truth.npz")
    return SynthRecording(motive, ft, pivots, opts, truth, delta, t_tap, out)


def default_taskspace(seed: int = 0, *, preset: Preset = "esd", duration: float | None = None,
                      out_dir=None, profile: SurgeonProfile | None = None) -> TaskSpace:
    """The embedded default: generate the synthetic recording, write its files, ingest them.

    The files go to ``out_dir`` (default a temporary folder, removed after).
    The result is the real pipeline's output, not the ground truth.

    Examples
    --------
    >>> ts = default_taskspace(0, preset="mockup", duration=12.0)
    >>> ts["left"].positions.shape[1], ts.meta["frame"]
    (3, 'S')
    """
    import tempfile

    def run(d):
        rec = esd_recording(seed, d, preset=preset, duration=duration, profile=profile, write_truth=False)
        ts = ingest(rec.motive, rec.ft, rec.options)
        meta = dict(ts.meta)
        meta["synthetic"] = {"seed": seed, "preset": preset, "duration": duration,
                             "profile": (profile or SurgeonProfile()).model_dump()}
        return TaskSpace(ts.tracks, meta)

    if out_dir is not None:
        return run(Path(out_dir))
    with tempfile.TemporaryDirectory(prefix="cyclopt-synth-") as d:
        return run(Path(d))


def cohort_profiles(rng=None, n_surgeons: int = 5) -> list[SurgeonProfile]:
    """``n_surgeons`` profiles around the default: lesion position (±6 mm lateral, ±5 mm axial,
    ±3 mm vertical), tilt 20-40°, roll ±15°, pitch ±5°, speed 0.75-1.3, tremor 15-60 µm at
    8-12 Hz, grasp force 0.7-1.4; for preset ``"esd"`` also a yaw bias ±5° (posture) and a spread
    scale 0.8-1.25 (steadiness). Deterministic for ``rng``."""
    rng = np.random.default_rng(rng)
    out = []
    for i in range(n_surgeons):
        c = np.array(SurgeonProfile().lesion_center) + rng.uniform([-0.005, -0.006, -0.003], [0.005, 0.006, 0.003])
        out.append(SurgeonProfile(
            name=f"surgeon-{i + 1}", lesion_center=tuple(float(x) for x in c),
            surface_tilt_deg=float(rng.uniform(20, 40)),
            roll_left_deg=float(20 + rng.uniform(-15, 15)), roll_right_deg=float(-15 + rng.uniform(-15, 15)),
            pitch_bias_deg=float(rng.uniform(-5, 5)), speed=float(rng.uniform(0.75, 1.3)),
            tremor_rms=float(rng.uniform(15e-6, 60e-6)), tremor_hz=float(rng.uniform(8, 12)),
            grasp_force=float(rng.uniform(0.7, 1.4))))
    # Drawn after the others, so the fields above are the same as before these two existed.
    return [p.model_copy(update={"yaw_bias_deg": float(rng.uniform(-5, 5)),
                                 "spread_scale": float(rng.uniform(0.8, 1.25))}) for p in out]


def cohort_recordings(rng=None, out_dir=".", *, n_surgeons: int = 3, n_repeats: int = 2, preset="esd",
                      duration: float | None = None) -> list[SynthRecording]:
    """Several surgeons × repeats, each in ``out_dir/<surgeon>/rep<k>/``; deterministic for ``rng``.

    Repeats of one surgeon share the profile and differ in the random parts
    (dot placement, timing, grasp loads, tremor, noise, occlusions). An
    ``index.json`` lists the recordings.
    """
    ss = np.random.SeedSequence(None if rng is None else (rng if isinstance(rng, int) else None))
    if isinstance(rng, np.random.Generator):
        ss = np.random.SeedSequence(int(rng.integers(2**63)))
    profiles = cohort_profiles(np.random.default_rng(ss.spawn(1)[0]), n_surgeons)
    children = ss.spawn(n_surgeons * n_repeats)
    recs, index = [], []
    out = Path(out_dir)
    for i, prof in enumerate(profiles):
        for k in range(n_repeats):
            d = out / prof.name / f"rep{k + 1}"
            rec = esd_recording(np.random.default_rng(children[i * n_repeats + k]), d, preset=preset,
                                duration=duration, profile=prof)
            recs.append(rec)
            index.append({"surgeon": prof.name, "repeat": k + 1, "dir": str(d.relative_to(out))})
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "index.json", strict_json.dumps(index, indent=2) + "\n")
    return recs
