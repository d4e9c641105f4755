"""Robust coverage: a task sample counts as covered only if its neighbourhood is.

One recording is one surgeon on one day; the next procedure passes near, not through, the
same poses. :class:`RobustOptions` describes the neighbourhood a sample must hold in the
objective's coverage term (``ObjectiveOptions(robust=...)``):

- **position** ± ``delta`` (m) along the x, y and z axes of the scaffold frame S (6 poses,
  the tip orientation and load kept);
- **direction** ± ``eps`` (rad) about the tip's own y and z axes (4 poses: the tool axis tilted
  in both planes that contain it; the position and load kept);
- **load** × ``load_factor`` (1 pose: the sample's measured tip force and torque scaled, the
  constant tool weights not: they are physics, not the surgeon);
- **tension margin** ``margin`` (N): each of those poses needs a tension distribution inside
  ``[t_min + margin, t_max − margin]`` (the kernel's tension margin ≥ ``margin``), i.e. spare
  tension for what the recording did not see (a firmer tissue, a tendon's friction).

The sample itself is always in its stencil. A sample's *robust margin* is the smallest tension
margin over its stencil minus ``margin``: it is covered when that is ≥ 0, and the band-2 miss of
an uncovered one is measured from it, so the objective ranks designs exactly as before with
these margins in place of the nominal ones. ``RobustOptions()`` (all zero, factor 1) is the
nominal coverage.

Examples
--------
>>> import numpy as np
>>> P, R, F = np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)), np.ones((2, 3))
>>> s = stencil(P, R, F, F, RobustOptions(delta=0.001, eps=0.0, load_factor=1.5))
>>> s.size, s.positions.shape
(8, (16, 3))
>>> robust_margins(np.arange(16.0), 8, 1.0).tolist()
[-1.0, 7.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..rotations import rot_y, rot_z

__all__ = ["RobustOptions", "Stencil", "stencil", "robust_margins"]


class RobustOptions(BaseModel):
    """The neighbourhood a covered sample must hold (frozen; unknown keys are errors). SI units.

    Parameters
    ----------
    delta : float
        m, position offset along ±x, ±y, ±z of S (0: no position poses).
    eps : float
        rad, tilt of the tip about its own ±y and ±z axes (0: no direction poses).
    load_factor : float
        The measured tip load scaled by this (1: no load pose).
    margin : float
        N, tension margin required at every pose of the stencil (0: feasible is enough).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    delta: Annotated[float, Field(ge=0, le=0.02, allow_inf_nan=False)] = 0.0
    eps: Annotated[float, Field(ge=0, le=math.pi / 6, allow_inf_nan=False)] = 0.0
    load_factor: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 1.0
    margin: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.0

    @property
    def size(self) -> int:
        """Poses per sample in the stencil (1 + 6 + 4 + 1 at most)."""
        return 1 + 6 * (self.delta > 0) + 4 * (self.eps > 0) + (self.load_factor != 1.0)


@dataclass(frozen=True)
class Stencil:
    """The stencil poses of K samples, sample-major: rows ``k·size … (k+1)·size − 1`` are sample k's.

    Attributes
    ----------
    positions : (K·size, 3)
    rotations : (K·size, 3, 3)
    forces, torques : (K·size, 3)
    size : int
    """

    positions: np.ndarray
    rotations: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    size: int


def stencil(positions, rotations, forces, torques, robust: RobustOptions) -> Stencil:
    """The stencil poses of every sample (see the module docstring); contiguous arrays.

    Parameters
    ----------
    positions : (K, 3)
    rotations : (K, 3, 3)
    forces, torques : (K, 3)
        The loads the coverage test applies to each sample (already those of ``coverage_load``).
    robust : RobustOptions

    Returns
    -------
    Stencil
        ``size == robust.size``; offset 0 of each sample is the sample itself.
    """
    P, R = np.asarray(positions, float), np.asarray(rotations, float)
    F, T = np.asarray(forces, float), np.asarray(torques, float)
    dp = [np.zeros(3)]
    dR = [np.eye(3)]
    scale = [1.0]
    if robust.delta > 0:
        for axis in range(3):
            for sign in (1.0, -1.0):
                v = np.zeros(3)
                v[axis] = sign * robust.delta
                dp.append(v)
                dR.append(np.eye(3))
                scale.append(1.0)
    if robust.eps > 0:
        for rot in (rot_y, rot_z):
            for sign in (1.0, -1.0):
                dp.append(np.zeros(3))
                dR.append(rot(sign * robust.eps))  # about the tip's own axis: R @ rot
                scale.append(1.0)
    if robust.load_factor != 1.0:
        dp.append(np.zeros(3))
        dR.append(np.eye(3))
        scale.append(robust.load_factor)
    S = len(dp)
    D = np.stack(dp)                                     # (S, 3)
    Q = np.stack(dR)                                     # (S, 3, 3)
    c = np.asarray(scale)[None, :, None]                 # (1, S, 1)
    Ps = (P[:, None, :] + D[None]).reshape(-1, 3)
    Rs = np.einsum("kij,sjl->ksil", R, Q).reshape(-1, 3, 3)
    Fs = (F[:, None, :] * c).reshape(-1, 3)
    Ts = (T[:, None, :] * c).reshape(-1, 3)
    c_ = np.ascontiguousarray
    return Stencil(c_(Ps), c_(Rs), c_(Fs), c_(Ts), S)


def robust_margins(margins, size: int, margin: float) -> np.ndarray:
    """``(K,)`` robust margin per sample: the least of its ``size`` stencil margins minus ``margin``.

    ``margins`` is ``(K·size,)`` in the order of :func:`stencil` (−inf where a pose is out of
    reach); with ``size == 1`` and ``margin == 0`` it is returned as it is (the nominal coverage).
    """
    m = np.asarray(margins, float)
    if size == 1 and margin == 0.0:
        return m
    return m.reshape(-1, size).min(axis=1) - float(margin)
