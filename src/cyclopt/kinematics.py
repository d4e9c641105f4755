"""Kinematics of one instrument: tip pose ↔ tool pose, attachment and feeding
points, tendon vectors and lengths (inverse kinematics).

Every function is batched over poses. Conventions are MODEL.md's: the tool's
axis is ``d = R_T e_x``; attachment i is ``a_i = o + p_i d``; a curved tool
bends once at ``a_L`` by ``R_b = R_y(ξ_y) R_z(ξ_z)``.

Examples
--------
>>> import numpy as np
>>> from cyclopt.design import standard_design
>>> d = standard_design()
>>> p, R = home_pose(d)
>>> o, RT = tool_pose_from_tip_pose(d.tool, p[None], R[None])
>>> np.allclose(tip_pose_from_tool_pose(d.tool, o, RT)[0], p)
True
"""

from __future__ import annotations

import numpy as np

from .design import Design, Tool
from .rotations import rot_y, rot_z

__all__ = [
    "bend_rotation",
    "tool_pose_from_tip_pose",
    "tip_pose_from_tool_pose",
    "attachment_points",
    "tendon_vectors",
    "tendon_lengths",
    "home_pose",
    "attachments_inside",
    "check_poses",
]

#: A tendon shorter than this (m) is degenerate: its direction is undefined.
MIN_TENDON_LENGTH = 1e-9


def bend_rotation(tool: Tool) -> np.ndarray:
    """``R_b = R_y(ξ_y) R_z(ξ_z)`` of the tool's bend, ``(3, 3)``; identity if straight."""
    if not tool.curved:
        return np.eye(3)
    return rot_y(tool.bend_y) @ rot_z(tool.bend_z)


def tool_pose_from_tip_pose(tool: Tool, tip_positions, tip_rotations):
    """Invert the tool geometry: the tool pose that puts the tip at the given pose.

    Parameters
    ----------
    tool : Tool
    tip_positions : (N, 3)
        Tip positions in S, m.
    tip_rotations : (N, 3, 3)
        Tip rotations R_tip in S.

    Returns
    -------
    origins : (N, 3)
        Tool origins o, m.
    tool_rotations : (N, 3, 3)
        ``R_T = R_tip R_bᵀ``.
    """
    p = np.asarray(tip_positions, dtype=float)
    R_tip = np.asarray(tip_rotations, dtype=float)
    if tool.bend_at is None:  # straight (not tool.curved)
        return p - tool.length * R_tip[..., :, 0], R_tip
    R_b = bend_rotation(tool)
    R_T = R_tip @ R_b.T
    o = p - tool.bend_at * R_T[..., :, 0] - (tool.length - tool.bend_at) * R_tip[..., :, 0]
    return o, R_T


def tip_pose_from_tool_pose(tool: Tool, origins, tool_rotations):
    """Forward tool geometry: ``(origins (N,3), R_T (N,3,3))`` → ``(tip_positions (N,3), tip_rotations (N,3,3))``."""
    o = np.asarray(origins, dtype=float)
    R_T = np.asarray(tool_rotations, dtype=float)
    if tool.bend_at is None:  # straight (not tool.curved)
        return o + tool.length * R_T[..., :, 0], R_T
    R_tip = R_T @ bend_rotation(tool)
    p = o + tool.bend_at * R_T[..., :, 0] + (tool.length - tool.bend_at) * R_tip[..., :, 0]
    return p, R_tip


def attachment_points(design: Design, origins, tool_rotations) -> np.ndarray:
    """``a_i = o + p_i d`` → ``(N, n, 3)`` in S, m."""
    o = np.asarray(origins, dtype=float)
    d = np.asarray(tool_rotations, dtype=float)[..., :, 0]
    return o[..., None, :] + design.attach[:, None] * d[..., None, :]


def tendon_vectors(design: Design, origins, tool_rotations):
    """Unit tendon vectors from attachment to feeding point, and tendon lengths.

    Returns
    -------
    u : (N, n, 3)
        ``(b_i − a_i) / ‖b_i − a_i‖``; NaN where the tendon has zero length.
    lengths : (N, n)
        ``‖b_i − a_i‖``, m.
    """
    a = attachment_points(design, origins, tool_rotations)
    v = design.feeding_points - a
    lengths = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = v / np.where(lengths > MIN_TENDON_LENGTH, lengths, np.nan)[..., None]
    return u, lengths


def tendon_lengths(design: Design, tip_positions, tip_rotations) -> np.ndarray:
    """Inverse kinematics: tendon lengths ``(N, n)`` (m) between attachment and
    feeding point for the given tip poses."""
    o, R_T = tool_pose_from_tip_pose(design.tool, tip_positions, tip_rotations)
    return tendon_vectors(design, o, R_T)[1]


def attachments_inside(design: Design, tip_positions, tip_rotations) -> np.ndarray:
    """Whether the tool geometry can reach each tip pose: every attachment point
    lies strictly inside the scaffold's cylinder (``a_y² + a_z² < R_s²``), so the
    overtube between its attachments does not pass through the scaffold wall.

    ``tip_positions (N, 3)``, ``tip_rotations (N, 3, 3)`` → ``(N,)`` bool; False for
    non-finite input. The scaffold's axial extent is not checked (the tendons can
    pull an attachment that lies proximal or distal of the scaffold).
    """
    o, R_T = tool_pose_from_tip_pose(design.tool, tip_positions, tip_rotations)
    a = attachment_points(design, o, R_T)
    with np.errstate(invalid="ignore"):
        r2 = a[..., 1] ** 2 + a[..., 2] ** 2
        return np.all(r2 < design.scaffold.radius**2, axis=-1)


def home_pose(design: Design):
    """The design's home pose: tool on the scaffold axis pointing distally (R_T = I),
    with the attachment centroid at the x of the feeding-point centroid.

    Returns ``(tip_position (3,), tip_rotation (3, 3))``.
    """
    x_o = float(np.mean(design.feed_x) - np.mean(design.attach))
    p, R = tip_pose_from_tool_pose(design.tool, np.array([[x_o, 0.0, 0.0]]), np.eye(3)[None])
    return p[0], R[0]


def check_poses(positions, rotations, name: str = "poses"):
    """Validate shapes of a batch of tip poses; return float64 arrays.

    ``positions : (N, 3)``, ``rotations : (N, 3, 3)``; raises ``ValueError`` on a
    shape mismatch. Non-finite values are allowed (such poses are infeasible).
    """
    p = np.asarray(positions, dtype=float)
    R = np.asarray(rotations, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name}: positions must have shape (N, 3), got {p.shape}")
    if R.shape != (p.shape[0], 3, 3):
        raise ValueError(f"{name}: rotations must have shape ({p.shape[0]}, 3, 3), got {R.shape}")
    return p, R
