"""One instrument's live numbers: what the view recomputes after every edit, on the full task.

:class:`HandModel` holds one instrument's full task track and the objective's options, with
everything that does not depend on the design prepared once (the cross-section plane's
grid, the orientation set, the loads). :meth:`HandModel.evaluate` gives, for a design:

- coverage and the cause of every missed sample (:func:`cyclopt.diagnose.miss_causes`, the
  function ``cyclopt evaluate`` prints; its ``covered`` count is the coverage the objective's
  :meth:`~cyclopt.problem.DesignProblem.coverage` gives);
- the dexterous cross-section area and which grid nodes of the plane are in it (the nodes of
  :meth:`DesignProblem.workspace`'s "area" measure, position weight 0: the same count);
- the constraint amounts (:func:`cyclopt.problem.constraints.check_constraints`) and the
  manufacturing rules of the printed part (:func:`cyclopt.export.check_designs`, no mesh).

:meth:`HandModel.binding` (the closest tendon pairs over the task: ~0.2 s on 16k samples) and
:meth:`HandModel.tension_profile` (one sample) are asked for separately. SI inside; the
dicts returned are JSON-ready with their units in the key names.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..design import Design
from ..diagnose import CAUSE_LABELS, CAUSES, binding_constraints, closest_tensions, coverage_loads, miss_causes
from ..feasibility import tension_margin, tensions
from ..problem import DesignProblem, DesignSpace, ObjectiveOptions
from ..problem.constraints import check_constraints
from ..workspace import dexterous_feasible, plane_grid

__all__ = ["HandModel", "MAX_LP_MISSES"]

#: For n > 6 tendons the binding limits of a tension miss are named by one HiGHS LP per sample (~8 ms
#: each): on every edit the view names them for at most about this many misses (every k-th sample),
#: and says so; the coverage is always exact.
MAX_LP_MISSES = 60


class HandModel:
    """One instrument's task and objective options, prepared for repeated evaluation.

    Parameters
    ----------
    name : str
        The instrument (``left``, ``right``).
    track : cyclopt.data.taskspace.Track
        The full task: K tip poses in S with their loads.
    options : ObjectiveOptions
        Loads, workspace grid and orientation set, crossing rule (the position weight is
        set to 0: the view shows the dexterous workspace, as the results do).
    space : DesignSpace
        The design space (its bowel radius sets the area grid's disc, its printable band
        the ``holes`` rule, its ``min_distal_length`` the bend rule).
    """

    def __init__(self, name: str, track, options: ObjectiveOptions, space: DesignSpace):
        self.name = name
        self.track = track
        self.options = options.model_copy(update={"position_weight": 0.0})
        self.space = space
        # the problem computes the plane's x, the grid's disc and the orientation set as the objective does
        self.problem = DesignProblem(space, track, self.options)
        opt = self.options
        self.plane = np.ascontiguousarray(np.asarray(plane_grid(self.problem.plane_x, self.problem.grid_radius,
                                                                opt.grid_step)))
        self._ws_weights = opt.workspace_weights()
        self._ws_F = self._ws_T = None
        if opt.workspace_load == "peak":  # DesignProblem's rule: the largest measured tip load, constant
            k = int(np.argmax(np.linalg.norm(track.forces, axis=1)))
            self._ws_F, self._ws_T = track.forces[k:k + 1].copy(), track.torques[k:k + 1].copy()
        self._F, self._T, self._weights = coverage_loads(track, opt)

    @property
    def n_samples(self) -> int:
        return len(self.track)

    # ---------------------------------------------------------------- per edit
    def evaluate(self, design: Design, *, rules: bool = True) -> dict[str, Any]:
        """The live numbers of ``design`` on the full task (JSON-ready, SI with units in the keys).

        Returns
        -------
        dict
            ``coverage_pct``, ``n_samples``, ``n_covered``, ``counts`` and ``percent`` per cause,
            ``codes`` (K,) the cause code of every sample (:data:`cyclopt.diagnose.CAUSES`; −1 for a sample
            left out when ``miss_stride`` > 1: then ``counts`` and ``percent`` are of every
            ``miss_stride``-th sample, see :meth:`misses`),
            ``tendon_limits``, ``area_cm2``, ``area_mask`` (the plane's nodes in the dexterous
            set, 0/1), ``violations_mm`` per constraint, ``rules`` (manufacturing rule
            violations, each ``rule`` and ``message``), ``times_ms``.
        """
        times: dict[str, float] = {}
        t0 = time.perf_counter()
        rep, stride, n_cov = self.misses(design)
        t1 = time.perf_counter()
        mask = self.area_mask(design)
        t2 = time.perf_counter()
        times["misses_ms"] = 1e3 * (t1 - t0)
        times["area_ms"] = 1e3 * (t2 - t1)
        codes = rep.codes
        if stride > 1:  # the samples left out: -1, "not classified"
            codes = np.full(self.n_samples, -1, dtype=np.int64)
            codes[::stride] = rep.codes
        out: dict[str, Any] = {
            "hand": self.name,
            "n_samples": self.n_samples,
            "n_covered": n_cov,
            "coverage_pct": 100.0 * n_cov / max(self.n_samples, 1),
            "counts": rep.counts,
            "percent": rep.percent,
            "miss_stride": stride,
            "codes": codes.tolist(),
            "tendon_limits": rep.tendon_limits(),
            "area_cm2": float(mask.sum()) * self.options.grid_step ** 2 * 1e4,
            "area_mask": mask.astype(int).tolist(),
        }
        out["violations_mm"] = {k: 1e3 * v for k, v in self.violations(design).items()}
        t3 = time.perf_counter()
        times["constraints_ms"] = 1e3 * (t3 - t2)
        if rules:
            out["rules"] = self.rules(design)
            times["rules_ms"] = 1e3 * (time.perf_counter() - t3)
        times["total_ms"] = 1e3 * (time.perf_counter() - t0)
        out["times_ms"] = times
        return out

    def misses(self, design: Design):
        """``(report, stride, n_covered)``: :func:`~cyclopt.diagnose.miss_causes` of every ``stride``-th sample
        (1 for n = 6, whose limits are named in closed form; for n > 6 as many as keep the LPs near
        :data:`MAX_LP_MISSES`) and the exact number of covered samples of the whole task."""
        opt = self.options
        if design.n_tendons == 6:
            rep = miss_causes(design, self.track, opt, binding=False)
            return rep, 1, rep.counts["covered"]
        n_cov = int(self.problem.coverage(design)[3])
        stride = max(1, math.ceil((self.n_samples - n_cov) / MAX_LP_MISSES))
        track = self.track if stride == 1 else self.track.subset(np.arange(0, self.n_samples, stride))
        return miss_causes(design, track, opt, binding=False), stride, n_cov

    def area_mask(self, design: Design) -> np.ndarray:
        """``(M,)`` bool: the plane's grid nodes in the dexterous set of ``design`` (every orientation, the
        workspace load); their count × step² is :meth:`DesignProblem.workspace`'s area."""
        opt = self.options
        return dexterous_feasible(design, self.plane, self.problem.orientations, self._ws_F, self._ws_T,
                                  weights=self._ws_weights, method=opt.method, threads=opt.threads)

    def violations(self, design: Design) -> dict[str, float]:
        """m per constraint (``origin`` counted by the coverage when ``options.origin`` says so, as the objective does)."""
        opt = self.options
        v = check_constraints(design, self.track.positions, self.track.rotations, clearance=opt.clearance,
                              near=opt.near, min_distal_length=self.space.min_distal_length, method="numba",
                              printable=self.space.printable)
        if opt.origin == "coverage":
            v["origin"] = 0.0
        return v

    def rules(self, design: Design) -> list[dict[str, str]]:
        """The printed part's rules this design breaks (``cyclopt export``'s checks, no mesh, no task)."""
        from ..export import check_designs
        from ..export.options import ExportError

        try:
            _, _, _, violations = check_designs({self.name: design})
        except ExportError as exc:
            return [{"rule": "export", "message": str(exc)}]
        return [{"rule": v.rule, "message": v.message} for v in violations]

    # ---------------------------------------------------------------- asked for separately
    def binding(self, design: Design) -> dict[str, Any]:
        """:func:`cyclopt.diagnose.binding_constraints` over the full task (closest tendon pairs, spacing rule)."""
        return binding_constraints(design, self.track, self.options)

    def tension_profile(self, design: Design, k: int, track=None) -> dict[str, Any]:
        """The tendon tensions at sample ``k`` (of ``track``, default this hand's task).

        Feasible: the L1-minimal distribution within the limits (``kind`` "l1"); infeasible:
        the distribution closest to feasible (the margin LP's, ``kind`` "closest"), with the
        tendons at t_min / t_max. ``margin_n`` is the kernel's tension margin.
        """
        tr = self.track if track is None else track
        if not 0 <= k < len(tr):
            raise IndexError(f"sample {k} is outside the task's {len(tr)} samples")
        opt = self.options
        if track is None:
            F, T, w = self._F[k:k + 1], self._T[k:k + 1], self._weights
        else:
            F, T, w = coverage_loads(tr.subset([k]), opt)
        P, R = tr.positions[k:k + 1], tr.rotations[k:k + 1]
        m = float(tension_margin(design, P, R, F, T, weights=w, method=opt.method)[0])
        out: dict[str, Any] = {"sample": int(k), "time_s": float(tr.times[k]), "margin_n": m if math.isfinite(m) else None,
                               "t_min_n": design.tension.min, "t_max_n": design.tension.max,
                               "at_min": [], "at_max": []}
        if m >= 0.0:
            out["kind"] = "l1"
            out["tensions_n"] = tensions(design, P, R, F, T, weights=w, objective="l1")[0].tolist()
        elif math.isfinite(m):
            _, t, lo, hi = closest_tensions(design, P, R, F, T, weights=w)
            out.update(kind="closest", tensions_n=t[0].tolist(), at_min=np.flatnonzero(lo[0]).tolist(),
                       at_max=np.flatnonzero(hi[0]).tolist())
        else:
            out.update(kind="none", tensions_n=None)
        return out

    def task_dict(self) -> dict[str, Any]:
        """The task for the scene: positions (mm, 0.01 mm), times (s), the cause legend, the area plane (mm)."""
        return {
            "hand": self.name,
            "n_samples": self.n_samples,
            "positions_mm": np.round(self.track.positions * 1e3, 2).tolist(),
            "times_s": np.round(self.track.times, 4).tolist(),
            "plane_x_mm": self.problem.plane_x * 1e3,
            "plane_yz_mm": np.round(self.plane[:, 1:] * 1e3, 3).tolist(),
            "grid_step_mm": self.options.grid_step * 1e3,
            "causes": list(CAUSES),
            "cause_labels": [CAUSE_LABELS[c] for c in CAUSES],
        }
