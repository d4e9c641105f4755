"""Meshes the report's 3-D views draw (no model computation).

Examples
--------
>>> x, y, z, i, j, k = cylinder_mesh(0.035, 0.1, k=8)
>>> x.shape, i.shape
((16,), (16,))
"""

from __future__ import annotations

import numpy as np

__all__ = ["cylinder_mesh"]


def cylinder_mesh(radius: float, length: float, k: int = 48):
    """The scaffold as a triangle mesh along +x: vertices ``x, y, z`` (2k,) and triangles ``i, j, kk`` (2k,),
    in the units given."""
    phi = np.linspace(0, 2 * np.pi, k, endpoint=False)
    y, z = radius * np.cos(phi), radius * np.sin(phi)
    x = np.concatenate([np.zeros(k), np.full(k, length)])
    Y, Z = np.concatenate([y, y]), np.concatenate([z, z])
    a = np.arange(k)
    b = (a + 1) % k
    i = np.concatenate([a, b])
    j = np.concatenate([b, b + k])
    kk = np.concatenate([a + k, a + k])
    return x, Y, Z, i, j, kk
