"""A picture of the part: the scaffold mesh rendered with matplotlib to PNG.

Examples
--------
>>> import trimesh
>>> png = render_png(trimesh.creation.box((10, 10, 10)), [])
>>> png[:4] == b"\\x89PNG"
True
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["render_png"]


def render_png(mesh_mm, labels, *, size_px: tuple[int, int] = (900, 600), elev: float = 22.0,
               azim: float = -58.0, title: str | None = None) -> bytes:
    """PNG bytes of ``mesh_mm`` (a trimesh in mm, scaffold frame S), flat-shaded.

    Parameters
    ----------
    mesh_mm : trimesh.Trimesh
    labels : list of (text, (3,) point in mm)
        Drawn next to the points (the hole labels).
    size_px : (width, height)
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tris = mesh_mm.vertices[mesh_mm.faces]
    n = mesh_mm.face_normals
    light = np.array([0.4, -0.5, 0.77])
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.abs(n @ light)
    base = np.array([0.72, 0.74, 0.78])
    colours = np.clip(shade[:, None] * base, 0, 1)
    dpi = 100
    fig = plt.figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    coll = Poly3DCollection(tris, facecolors=colours, edgecolors="none", linewidths=0)
    ax.add_collection3d(coll)
    lo, hi = mesh_mm.bounds
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    for text, p in labels:
        ax.text(*(np.asarray(p) * 1.0), text, fontsize=7, color="#b03a2e")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.view_init(elev=elev, azim=azim)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
