"""The nearest printable design: feeding points moved inward until every hole's edge is inside the tube.

Only the ``hole-outside-tube`` rule is repaired (by moving feeding points along
the scaffold axis); other rules need a different design or other options and
are left for the caller to report. Tendons that share a feeding x (the seed's
x_front / x_back triads) move together, so the design keeps its layout.

Examples
--------
>>> from cyclopt import standard_design
>>> d = standard_design(x_front=0.10, l_entry=0.05)
>>> fixed, moves = repair_design({"tool": d})
>>> [round(m.shift * 1e3, 2) for m in moves]
[-1.51]
>>> from cyclopt.export import check_designs
>>> check_designs(fixed)[3]
[]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..design import Design
from .holes import holes_from_designs
from .options import ExportOptions
from .scaffold import scaffold_layout

__all__ = ["FeedMove", "repair_design"]

#: Moved this much further than the measured excess, m, so the repaired hole passes the
#: rule's strict inequality after rounding (0.1 µm: far below any printer's resolution).
_SLACK = 1e-7


@dataclass(frozen=True)
class FeedMove:
    """One feeding x moved: ``instrument``, ``tendons`` (1-based, moved together), ``old``, ``new`` (m)."""

    instrument: str
    tendons: tuple[int, ...]
    old: float
    new: float

    @property
    def shift(self) -> float:
        return self.new - self.old

    def __str__(self) -> str:
        ts = ",".join(map(str, self.tendons))
        return (f"{self.instrument}: tendon{'s' if len(self.tendons) > 1 else ''} {ts} feed x "
                f"{self.old * 1e3:.2f} → {self.new * 1e3:.2f} mm ({self.shift * 1e3:+.2f} mm)")


def _with_feed(design: Design, feed_x: np.ndarray) -> Design:
    d = design.to_dict()
    for t, x in zip(d["tendons"], feed_x):
        t["feed_x"] = float(x)
    return Design.from_dict(d, source="repaired design")


def repair_design(designs: Mapping[str, Design], options: ExportOptions = ExportOptions(), *,
                  max_rounds: int = 20) -> tuple[dict[str, Design], list[FeedMove]]:
    """Move feeding points inward until no hole breaks ``hole-outside-tube``.

    Each round measures every hole's x-extent (the exact edge curves, as the rule does)
    and moves each group of tendons sharing a feeding x by its worst excess; the hole axes
    follow the tendons, so a few rounds converge (one or two in practice).

    Parameters
    ----------
    designs : mapping instrument → Design
    options : ExportOptions

    Returns
    -------
    (designs, moves)
        The repaired designs (unchanged ones are the same objects) and one
        :class:`FeedMove` per group moved (old = the original feeding x, new = the final one).

    Raises
    ------
    ValueError
        When the tube is too short for the holes (no feeding x passes) or the rounds do not converge.
    """
    current = dict(designs)
    original = {n: np.asarray(d.feed_x, float).copy() for n, d in designs.items()}
    e = options.min_edge_distance
    for _ in range(max_rounds):
        changed = False
        for name, d in list(current.items()):
            holes = holes_from_designs({name: d}, options)
            layout = scaffold_layout(d.scaffold.radius, d.scaffold.length, holes, options)
            L = layout.length
            fx = np.asarray(d.feed_x, float).copy()
            shift = np.zeros_like(fx)
            for h in holes:
                if h.inner is None:  # hole-too-oblique: not this repair's rule
                    continue
                lo, hi = h.x_extent(layout.inner_radius)
                i = h.tendon - 1
                if lo < e:
                    shift[i] = max(shift[i], e - lo + _SLACK)
                if hi > L - e:
                    shift[i] = min(shift[i], (L - e) - hi - _SLACK)
                if lo < e and hi > L - e:
                    raise ValueError(f"{name}:{h.tendon}: the hole spans {(hi - lo) * 1e3:.2f} mm of a "
                                     f"{L * 1e3:.2f} mm tube: no feeding x keeps its edges {e * 1e3:.3g} mm inside")
            if not np.any(shift):
                continue
            for x in np.unique(fx[shift != 0]):
                group = fx == x
                s = shift[group]
                fx[group] = x + (s.max() if np.all(s >= 0) else s.min())
            current[name] = _with_feed(d, fx)
            changed = True
        if not changed:
            break
    else:
        raise ValueError(f"repair: the feeding points did not settle in {max_rounds} rounds")
    moves = []
    for name in designs:
        old, new = original[name], np.asarray(current[name].feed_x, float)
        done = np.zeros(len(old), bool)
        for j in np.flatnonzero(old != new):
            if done[j]:
                continue
            group = (old == old[j]) & (new == new[j])
            done |= group
            moves.append(FeedMove(str(name), tuple(int(k) + 1 for k in np.flatnonzero(group)), float(old[j]),
                                  float(new[j])))
    return current, moves
