"""The view's state: the design being edited (one hand or both), its history, and its live numbers.

A :class:`ViewSession` holds one :class:`~cyclopt.view.live.HandModel` per instrument of the
design, the design (a hand → :class:`~cyclopt.design.Design` mapping sharing one scaffold),
an undo/redo history, and where the task came from. Every method returns JSON-ready dicts
(SI inside; mm, °, N, cm² at this boundary, with the unit in each key). It knows nothing of
HTTP (:mod:`cyclopt.view.app` serves it) and nothing of the command line
(:mod:`cyclopt.view.open` builds it).

Both instruments (a bimanual design): each hand's coverage is on its own track (as
``cyclopt evaluate --instrument HAND`` gives it), the time slider runs over the
synchronised samples (:func:`cyclopt.bimanual.sync.synchronise`), and the collisions are
checked there (:func:`cyclopt.bimanual.collisions.check_collisions`), with the slower
numbers of :meth:`ViewSession.details`.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..bimanual.collisions import CollisionOptions, check_collisions, hand_geometry
from ..bimanual.design import BimanualDesign, save_bimanual
from ..design import Design, save_design
from .fields import FieldError, Limits, apply_changes, fields_of
from .live import HandModel

__all__ = ["ViewSession", "Source", "MAX_HISTORY"]

#: Edits kept for undo.
MAX_HISTORY = 500


@dataclass
class Source:
    """Where the view's design and task came from, and how to rebuild the study's pieces.

    Attributes
    ----------
    design_path : Path or None
    task_label : str
        The task file, or the study's task (``synthetic-esd (seed 0)``).
    case : str or None
        The study case (``--config --case``).
    standard : callable hand → Design, optional
        The standard configuration of the hand (the case's fit, or the task's).
    optimiser : callable hand, Design → (problem, x0, cfg, label), optional
        The study's reduced problem of the hand, the design as its start vector, the configuration.
    out_dir : Path
        Where saved designs and exported parts go by default.
    """

    design_path: Path | None
    task_label: str
    case: str | None = None
    config_path: Path | None = None
    standard: Callable[[str], Design] | None = None
    optimiser: Callable[[str, Design], Any] | None = None
    out_dir: Path = Path(".")
    notes: list[str] = field(default_factory=list)


class ViewSession:
    """The design under edit and its live evaluation.

    Parameters
    ----------
    models : mapping of hand → HandModel
    design : mapping of hand → Design
        Every hand of ``models``, one scaffold.
    limits : mapping of hand → Limits
    synced : mapping of hand → Track
        The hands' tracks on one time base (one hand: its own track).
    source : Source
    radii : (2,) float
        m, overtube and instrument radius (collision checks, the bimanual JSON).
    bimanual : bool
        The design file held ``hands`` (saved back in that form).
    """

    def __init__(self, models: Mapping[str, HandModel], design: Mapping[str, Design], limits: Mapping[str, Limits],
                 synced: Mapping[str, Any], source: Source, *, radii: tuple[float, float] = (2e-3, 1.4e-3),
                 bimanual: bool = False):
        self.models = dict(models)
        self.hands = list(self.models)
        self.limits = dict(limits)
        self.synced = dict(synced)
        self.source = source
        self.radii = radii
        self.bimanual = bimanual
        self.history: list[dict[str, Design]] = [dict(design)]
        self.pos = 0
        self.lock = threading.RLock()  # the server's threads edit one session
        self._standard: dict[str, Design] = {}
        self.n_synced = len(next(iter(self.synced.values())))

    # ---------------------------------------------------------------- the design
    @property
    def design(self) -> dict[str, Design]:
        return self.history[self.pos]

    def _push(self, design: dict[str, Design]) -> None:
        del self.history[self.pos + 1:]
        self.history.append(design)
        if len(self.history) > MAX_HISTORY:
            del self.history[0]
        self.pos = len(self.history) - 1

    def resolve_hand(self, hand: str | None) -> str:
        hand = hand or self.hands[0]
        if hand not in self.models:
            raise FieldError("hand", f"no hand {hand!r} (this design has {', '.join(self.hands)})")
        return hand

    def edited(self, hand: str | None, changes: Mapping[str, Any]) -> dict[str, Design]:
        """The design with ``changes`` applied to ``hand`` (not committed); :class:`FieldError` if refused."""
        hand = self.resolve_hand(hand)
        if not changes:
            raise FieldError("changes", "no field given")
        new = dict(self.design)
        new[hand] = apply_changes(new[hand], changes, self.limits[hand])
        return new

    def edit(self, hand: str | None, changes: Mapping[str, Any]) -> dict[str, Any]:
        """Apply and commit ``changes`` (field key → typed value) to ``hand``: the new state."""
        with self.lock:
            self._push(self.edited(hand, changes))
            return self.state()

    def preview(self, hand: str | None, changes: Mapping[str, Any]) -> dict[str, Any]:
        """The state ``changes`` would give, not committed (a drag in progress)."""
        with self.lock:
            return self.state(self.edited(hand, changes))

    def set_design(self, design: Mapping[str, Design]) -> dict[str, Any]:
        """Commit a whole design (the optimiser's best, the standard): the new state."""
        with self.lock:
            self._push({h: design.get(h, self.design[h]) for h in self.hands})
            return self.state()

    def undo(self) -> dict[str, Any]:
        with self.lock:
            self.pos = max(0, self.pos - 1)
            return self.state()

    def redo(self) -> dict[str, Any]:
        with self.lock:
            self.pos = min(len(self.history) - 1, self.pos + 1)
            return self.state()

    def reset_to_standard(self, hand: str | None) -> dict[str, Any]:
        """Replace ``hand``'s design with its standard configuration (computed once, then kept)."""
        hand = self.resolve_hand(hand)
        if self.source.standard is None:
            raise FieldError("standard", "no standard configuration for this task")
        if hand not in self._standard:
            self._standard[hand] = self.source.standard(hand)
        std = self._standard[hand]
        if std.scaffold != self.design[hand].scaffold and len(self.hands) > 1:
            raise FieldError("standard", f"the standard configuration of {hand} has another scaffold than the "
                                         "other hand's design")
        return self.set_design({hand: std})

    # ---------------------------------------------------------------- numbers
    def bimanual_design(self, design: Mapping[str, Design] | None = None) -> BimanualDesign:
        d = self.design if design is None else design
        return BimanualDesign.from_designs(d, *self.radii)

    def collisions(self, design: Mapping[str, Design]) -> dict[str, Any] | None:
        """The collision checks of both hands over the synchronised samples (None: one hand)."""
        if len(self.hands) < 2:
            return None
        t0 = time.perf_counter()
        res = check_collisions(self.bimanual_design(design), self.synced, CollisionOptions(), method="numba")
        worst = {k: (v if not isinstance(v, (np.floating, np.integer)) else v.item()) for k, v in res.worst.items()
                 if k in ("kind", "sample", "gap_m", "clearance_m", "elements")}
        return {"n_samples": res.n_samples, "n_colliding": res.n_colliding,
                "colliding": np.flatnonzero(res.collides).tolist(), "worst": worst,
                "holes_conflicts": int(res.holes.get("n_conflicts", 0)),
                "time_ms": 1e3 * (time.perf_counter() - t0)}

    def state(self, design: Mapping[str, Design] | None = None) -> dict[str, Any]:
        """Everything the page shows after an edit: the design, its fields, its live numbers."""
        d = dict(self.design if design is None else design)
        t0 = time.perf_counter()
        evals = {h: self.models[h].evaluate(d[h], rules=False) for h in self.hands}
        return {
            "hands": self.hands,
            "bimanual": self.bimanual or len(self.hands) > 1,
            "design": {h: d[h].to_dict() for h in self.hands},
            "fields": {h: [f.to_dict() for f in fields_of(d[h], self.limits[h])] for h in self.hands},
            "evaluation": evals,
            "undo": self.pos > 0,
            "redo": self.pos < len(self.history) - 1,
            "preview": design is not None,
            "time_ms": 1e3 * (time.perf_counter() - t0),
        }

    def details(self, design: Mapping[str, Design] | None = None) -> dict[str, Any]:
        """The slower numbers, asked for when the edits pause: per hand the binding pairs and the manufacturing
        rules; the collisions of both hands (~0.2-0.4 s each on 16k samples, too slow for every drag step).
        Of ``design`` (default the current one: pass a snapshot to compute without holding :attr:`lock`)."""
        d = dict(self.design if design is None else design)
        return {"hands": {h: {"binding": self.models[h].binding(d[h]), "rules": self.models[h].rules(d[h])}
                          for h in self.hands},
                "collisions": self.collisions(d)}

    def pose(self, k: int) -> dict[str, Any]:
        """The scene at synchronised sample ``k``: per hand the feeding points, attachment points, tool
        axis polyline and tip (mm), and the tension profile; whether the hands collide there."""
        if not 0 <= k < self.n_synced:
            raise FieldError("sample", f"sample {k} is outside the task's {self.n_synced} samples [0, {self.n_synced - 1}]")
        d = self.design
        out: dict[str, Any] = {"sample": k, "hands": {}}
        for h in self.hands:
            tr = self.synced[h]
            P, R = tr.positions[k:k + 1], tr.rotations[k:k + 1]
            g = hand_geometry(d[h], P, R)
            axis = np.concatenate([g.tube[0, :, 0, :], g.tube[0, -1:, 1, :]], axis=0)  # o → (bend →) tip
            out["hands"][h] = {
                "feed_mm": np.round(g.feed * 1e3, 4).tolist(),
                "attach_mm": np.round(g.attach[0] * 1e3, 4).tolist(),
                "axis_mm": np.round(axis * 1e3, 4).tolist(),
                "tip_mm": np.round(P[0] * 1e3, 4).tolist(),
                "time_s": float(tr.times[k]),
                "tensions": self.models[h].tension_profile(d[h], k, track=tr),
            }
        return out

    def task(self) -> dict[str, Any]:
        """The task for the scene (each hand's samples, mm) and the slider's time base."""
        first = self.synced[self.hands[0]]
        return {"hands": {h: self.models[h].task_dict() for h in self.hands},
                "synced_times_s": np.round(first.times, 4).tolist(), "n_synced": self.n_synced,
                "scaffold": {"radius_mm": self.design[self.hands[0]].scaffold.radius * 1e3,
                             "length_mm": self.design[self.hands[0]].scaffold.length * 1e3},
                "limits": {h: self.limits[h].to_dict() for h in self.hands},
                "source": {"design": str(self.source.design_path) if self.source.design_path else None,
                           "task": self.source.task_label, "case": self.source.case,
                           "config": str(self.source.config_path) if self.source.config_path else None,
                           "notes": self.source.notes},
                "default_save": str(self.default_save_path())}

    # ---------------------------------------------------------------- files
    def default_save_path(self) -> Path:
        stem = self.source.design_path.stem if self.source.design_path else "design"
        return self.source.out_dir / f"{stem}-view.json"

    def save(self, path: str | Path | None = None) -> dict[str, Any]:
        """Write the design JSON (atomically; bimanual when the design file was): the path and the text."""
        target = Path(path) if path else self.default_save_path()
        if target.suffix.lower() != ".json":
            raise FieldError("path", f"{target}: a design file ends in .json")
        if target.is_dir():
            raise FieldError("path", f"{target} is a folder; give a file name ending in .json")
        if not target.parent.is_dir():
            raise FieldError("path", f"{target.parent}: no such folder")
        d = self.design
        if self.bimanual or len(self.hands) > 1:
            bd = self.bimanual_design(d)
            save_bimanual(bd, target)
            text = bd.to_json()
        else:
            save_design(d[self.hands[0]], target)
            text = d[self.hands[0]].to_json()
        return {"path": str(target.resolve()), "json": text}

    def export(self, out_dir: Path) -> dict[str, Any]:
        """``cyclopt export`` of the current design into ``out_dir`` (every rule checked, violations listed
        on the sheet instead of refusing the part): the files written and the rules broken."""
        from ..export import ExportOptions, export_design

        d = self.design
        prov = {"design": str(self.source.design_path or "edited in cyclopt view"), "task": self.source.task_label,
                "instrument": ",".join(self.hands), "case": self.source.case or ""}
        tracks = {h: self.models[h].track for h in self.hands}
        res = export_design(d, out_dir, options=ExportOptions(on_violation="report"), provenance=prov, task=tracks)
        return {"dir": str(Path(out_dir).resolve()), "files": {k: str(v) for k, v in res.files.items()},
                "violations": [str(v) for v in res.violations], "holes": len(res.holes),
                "volume_cm3": res.volume_mm3 / 1e3}
