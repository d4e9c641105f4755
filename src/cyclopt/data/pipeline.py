"""From a Motive take and an ATI log to a :class:`TaskSpace` in S: the ingest pipeline.

Steps (``docs/data.md``): read both files (SI at the boundary) → pick the
rigid bodies → resample poses on the tracker's frame grid (short gaps
filled, long gaps cut) → tip pose from a tip offset (given or by pivot
calibration) → load cell: fill lost samples, zero-phase low-pass, sensor to
tip frame → time offset (given, or from the tap) → loads onto the pose grid
→ registration into S → trim → :class:`TaskSpace` whose ``meta["ingest"]``
counts every sample read, filled, cut and dropped.

Examples
--------
>>> from cyclopt.data.synth import esd_recording
>>> import tempfile
>>> rec = esd_recording(0, tempfile.mkdtemp(), preset="mockup", duration=20.0)
>>> ts = ingest(rec.motive, rec.ft, rec.options)
>>> sorted(ts.tracks)
['left', 'right']
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator

from ..design import FiniteFloat
from ..rotations import matrix_from_quaternion
from .ati import ForceLog, read_ft
from .checks import MAX_TIP_EXTENT_M, check_taskspace
from .contact import impossible_poses
from .errors import DataFormatError
from .motive import MotiveTake, read_motive
from .processing import (STATUS_CUT, STATUS_FILLED, Registration, fill_uniform, estimate_time_offset,
                         loads_at_tip, lowpass, pivot_calibration, registration_from_reference,
                         registration_from_view, resample_poses, tip_poses)
from .taskspace import TaskSpace, Track, jsonable

__all__ = ["InstrumentOptions", "LoadCellOptions", "RegistrationOptions", "IngestOptions", "ingest",
           "format_report", "format_impossible", "load_options"]

# Numbers as JSON numbers (no "0.035", no true), finite.
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
Quat = tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]
#: Offsets and levers on an instrument (m) beyond this are millimetres written as metres.
_MAX_OFFSET_M = 1.0


def _short(name: str, v, limit: float = _MAX_OFFSET_M):
    if v is not None and float(np.linalg.norm(v)) > limit:
        raise ValueError(f"{name} = {list(v)} is {float(np.linalg.norm(v)):g} m long; lengths here are in metres "
                         f"(at most {limit:g} m): millimetres given as metres?")
    return v


def _no_bool(v):
    if isinstance(v, bool):
        raise ValueError(f"must be 1 or -1, got {str(v).lower()}")
    return v


def _unit_quat(name: str, q):
    if q is not None and not 0.5 < float(np.linalg.norm(q)) < 2.0:
        raise ValueError(f"{name} = {list(q)} is not a unit quaternion (w, x, y, z)")
    return q


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class InstrumentOptions(_Frozen):
    """One tracked instrument: the Motive rigid body and its tip (SI).

    ``tip_offset`` (m, body frame) or ``pivot`` (a Motive pivot recording, the
    offset then comes from :func:`~cyclopt.data.processing.pivot_calibration`);
    neither means the rigid body's pivot point is the tip. ``tip_rotation``:
    scalar-first quaternion of ``R_BT`` (tip axes in the body frame).
    """

    rigid_body: str
    tip_offset: Vec3 | None = None
    pivot: str | None = None
    tip_rotation: Quat = (1.0, 0.0, 0.0, 0.0)

    @field_validator("tip_offset")
    @classmethod
    def _offset(cls, v):
        return _short("tip_offset", v)

    @field_validator("tip_rotation")
    @classmethod
    def _rot(cls, v):
        return _unit_quat("tip_rotation", v)


class LoadCellOptions(_Frozen):
    """The load cell: which instrument carries it, and the fixed sensor-to-tip transform.

    ``rotation``: scalar-first quaternion of ``R_TS`` (sensor axes into tip
    axes); ``lever``: the tip point in the sensor frame, m; ``sign``: +1 if the
    cell reads the load the environment applies to the tool (assumed), −1 if
    the opposite. ``cutoff``: low-pass cut-off, Hz (None: no filter);
    ``max_gap``: lost-sample runs up to this long (s) are interpolated, longer
    ones cut.
    """

    instrument: str = "left"
    rotation: Quat = (1.0, 0.0, 0.0, 0.0)
    lever: Vec3 = (0.0, 0.0, 0.0)
    sign: Annotated[Literal[1, -1], BeforeValidator(_no_bool)] = 1
    cutoff: FiniteFloat | None = Field(20.0, gt=0)
    order: int = Field(4, ge=1, le=8, strict=True)
    max_gap: FiniteFloat = Field(0.05, ge=0, le=3600.0)
    format: Literal["auto", "daq", "netft"] = "auto"

    @field_validator("lever")
    @classmethod
    def _lever(cls, v):
        return _short("lever", v)

    @field_validator("rotation")
    @classmethod
    def _rot(cls, v):
        return _unit_quat("rotation", v)


class RegistrationOptions(_Frozen):
    """Tracker → S: either ``rotation`` (quaternion) + ``translation`` (m), or
    ``view_axis`` (tracker axis the endoscope looks along, ``"+x"``... or a
    vector) + ``up_axis`` + ``centroid`` (m in S, where the tips' centroid goes),
    or ``reference`` (a tracked rigid body, e.g. the phantom or the endoscope: S is
    fixed in its frame, origin ``reference_offset`` (m) and axes ``reference_rotation``
    (quaternion, S's axes in the body's frame); the body's mean pose over the take,
    :func:`~cyclopt.data.processing.registration_from_reference`).
    None of them: the identity (data already in S)."""

    rotation: Quat | None = None
    translation: Vec3 | None = None
    view_axis: str | Vec3 | None = None
    up_axis: str | Vec3 = "+y"
    centroid: Vec3 = (0.12, 0.0, 0.0)
    reference: str | None = None
    reference_offset: Vec3 = (0.0, 0.0, 0.0)
    reference_rotation: Quat = (1.0, 0.0, 0.0, 0.0)

    @field_validator("reference_offset")
    @classmethod
    def _ref_offset(cls, v):
        return _short("reference_offset", v)

    @field_validator("reference_rotation")
    @classmethod
    def _ref_rot(cls, v):
        return _unit_quat("reference_rotation", v)

    @field_validator("translation")
    @classmethod
    def _translation(cls, v):
        return _short("translation", v, 100.0)

    @field_validator("centroid")
    @classmethod
    def _centroid(cls, v):
        return _short("centroid", v)

    @field_validator("rotation")
    @classmethod
    def _rot(cls, v):
        return _unit_quat("rotation", v)

    @field_validator("view_axis")
    @classmethod
    def _axis(cls, v):
        if isinstance(v, str) and v.strip().lower().lstrip("+-") not in ("x", "y", "z"):
            raise ValueError(f"view_axis must be +x, -x, +y, -y, +z, -z or a vector, got {v!r}")
        return v


class IngestOptions(_Frozen):
    """Everything :func:`ingest` needs besides the two files (SI units, seconds on the tracker clock).

    ``time_offset``: ``t_tracker = t_loadcell + time_offset``; None estimates
    it from the tap within ``tap_window``. ``rate``: output rate (Hz, default
    the tracker's). ``max_gap``: tracker occlusions up to this long (s) are
    filled, longer ones cut. ``trim``: keep only tracker times in this
    interval (e.g. to drop the tap).
    """

    instruments: dict[str, InstrumentOptions] = {"left": InstrumentOptions(rigid_body="left"),
                                                 "right": InstrumentOptions(rigid_body="right")}
    load_cell: LoadCellOptions = LoadCellOptions()
    registration: RegistrationOptions = RegistrationOptions()
    time_offset: FiniteFloat | None = Field(None, ge=-3600.0, le=3600.0)
    tap_window: tuple[FiniteFloat, FiniteFloat] = (0.0, 10.0)
    max_lag: FiniteFloat = Field(5.0, gt=0, le=3600.0)
    rate: FiniteFloat | None = Field(None, gt=0, le=10000.0)
    max_gap: FiniteFloat = Field(0.2, ge=0, le=3600.0)
    trim: tuple[FiniteFloat | None, FiniteFloat | None] = (None, None)

    @field_validator("instruments")
    @classmethod
    def _some(cls, v):
        if not v:
            raise ValueError("at least one instrument is needed")
        for name in v:
            if not name or "." in name:
                raise ValueError(f"instrument name {name!r} must be non-empty and contain no '.'")
        return v


def load_options(path) -> IngestOptions:
    """Read :class:`IngestOptions` from JSON; unknown keys and bad values name the field and file."""
    from .checks import read_text

    path = Path(path)
    try:
        data = json.loads(read_text(path, strict=True))
    except json.JSONDecodeError as exc:
        raise DataFormatError(path, exc.lineno, f"not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise DataFormatError(path, None, "not valid JSON: nested too deeply") from None
    try:
        return IngestOptions.model_validate(data)
    except ValidationError as exc:
        msgs = "; ".join(f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors())
        raise DataFormatError(path, None, msgs) from None


def _tip_offset(name: str, opt: InstrumentOptions, base: Path | None):
    if opt.tip_offset is not None and opt.pivot is not None:
        raise ValueError(f"instrument {name!r}: give tip_offset or pivot, not both")
    if opt.tip_offset is not None:
        return np.asarray(opt.tip_offset, float), {"method": "given", "offset_m": list(opt.tip_offset)}
    if opt.pivot is not None:
        p = Path(opt.pivot)
        if base is not None and not p.is_absolute() and not p.exists():
            p = base / p
        take = read_motive(p)
        body = take.rigid_body(opt.rigid_body)
        try:
            cal = pivot_calibration(body.positions, body.quaternions)
        except ValueError as exc:
            raise DataFormatError(p, None, f"pivot calibration of {opt.rigid_body!r}: {exc}") from None
        return cal.offset, {"method": "pivot", "file": str(p), "offset_m": cal.offset.tolist(),
                            "rms_residual_m": cal.rms, "samples": cal.n, "spread_deg": cal.spread_deg}
    return np.zeros(3), {"method": "none (rigid-body pivot point taken as the tip)", "offset_m": [0.0, 0.0, 0.0]}


def ingest(motive, ft=None, options: IngestOptions | dict | None = None, *, base_dir=None) -> TaskSpace:
    """Run the pipeline: Motive CSV (+ ATI log) → :class:`TaskSpace` in S.

    Parameters
    ----------
    motive : path-like
        Motive CSV export with the instruments' rigid bodies.
    ft : path-like, optional
        ATI DAQ F/T or Net F/T log of the load cell on ``options.load_cell.instrument``.
        Without it every force is zero (and the metadata says so).
    options : IngestOptions or dict
    base_dir : path-like, optional
        Where relative pivot-file paths are looked up (default: the Motive file's folder).

    Returns
    -------
    TaskSpace
        ``meta["ingest"]`` holds, per instrument, the counts (``read``,
        ``missing_frames``, ``occluded``, ``filled``, ``cut_long_gaps``,
        ``outside_load_cell``, ``trimmed``, ``kept``; kept + cut + outside +
        trimmed = grid samples), the tip offset, and for the load cell its
        units, rate, lost/filled/cut samples, filter and time offset.
    """
    if options is None:
        options = IngestOptions()
    elif isinstance(options, dict):
        options = IngestOptions.model_validate(options)
    motive = Path(motive)
    base = Path(base_dir) if base_dir is not None else motive.parent
    take: MotiveTake = read_motive(motive)
    rate = options.rate or take.frame_rate
    t_first, t_last = float(take.times[0]), float(take.times[-1])
    # +1e-3 absorbs the 6-decimal rounding of Motive's time column.
    n_grid = int(np.floor((t_last - t_first) * rate + 1e-3)) + 1
    if n_grid > max(20 * len(take), 3600 * rate):
        k = int(np.argmax(np.diff(take.times))) + 1
        raise DataFormatError(motive, take.first_data_line + k, f"time jumps from {take.times[k - 1]:.6g} s to "
                              f"{take.times[k]:.6g} s: {len(take)} frames would span {n_grid} samples at {rate:g} Hz; "
                              "a corrupt Time cell or a wrong Export Frame Rate")
    grid = t_first + np.arange(n_grid) / rate

    meta_inst: dict = {}
    world: dict = {}
    for name, opt in options.instruments.items():
        body = take.rigid_body(opt.rigid_body)
        v = body.valid
        P, Q, status = resample_poses(take.times[v], body.positions[v], body.quaternions[v], grid, options.max_gap)
        offset, off_meta = _tip_offset(name, opt, base)
        Rbt = matrix_from_quaternion(np.asarray(opt.tip_rotation, float))
        keep = status != STATUS_CUT
        Rb = np.full((len(grid), 3, 3), np.nan)
        Rb[keep] = matrix_from_quaternion(Q[keep])
        p_tip, R_tip = tip_poses(P, Rb, offset, Rbt)
        if keep.any():
            extent = float(np.linalg.norm(np.nanmax(p_tip[keep], axis=0) - np.nanmin(p_tip[keep], axis=0)))
            if not extent <= MAX_TIP_EXTENT_M:
                raise DataFormatError(motive, None, f"instrument {name!r}: the tip moves over {extent:.3g} m "
                                      f"(bounding-box diagonal), more than a room ({MAX_TIP_EXTENT_M:g} m): "
                                      f"wrong length unit ({take.length_unit}) or tip offset {off_meta['offset_m']} m?")
        world[name] = (p_tip, R_tip, status)
        exp_frames = int(round((t_last - t_first) * take.frame_rate)) + 1
        meta_inst[name] = {
            "rigid_body": opt.rigid_body, "tip": off_meta,
            "tip_rotation_wxyz": list(opt.tip_rotation),
            "read": int(len(take)), "missing_frames": int(exp_frames - len(take)),
            "occluded": int((~v).sum()), "grid": int(len(grid)),
            "filled": int((status == STATUS_FILLED).sum()),
            "cut_long_gaps": int((status == STATUS_CUT).sum()),
        }

    # Load cell.
    ft_meta = None
    loads: dict = {}
    if ft is not None:
        lc = options.load_cell
        if lc.instrument not in options.instruments:
            raise ValueError(f"load_cell.instrument {lc.instrument!r} is not one of the instruments "
                             f"{sorted(options.instruments)}")
        log: ForceLog = read_ft(ft, format=lc.format)
        if len(log) < 2:
            raise DataFormatError(ft, None, f"{len(log)} usable load-cell sample(s): nothing to align or resample")
        try:
            fg, vals, fstat = fill_uniform(log.times, np.column_stack([log.forces, log.torques]), log.rate, lc.max_gap)
        except ValueError as exc:
            raise DataFormatError(ft, None, f"load-cell samples: {exc}") from None
        vals = lowpass(vals, log.rate, lc.cutoff, lc.order)
        R_ts = matrix_from_quaternion(np.asarray(lc.rotation, float))
        f_tip, tau_tip = loads_at_tip(vals[:, :3], vals[:, 3:], R_ts, lc.lever, lc.sign)
        p_w, R_w, st = world[lc.instrument]
        if options.time_offset is None:
            ok = st != STATUS_CUT
            # Force in a fixed frame for the event: the magnitude is frame-independent.
            try:
                offset_t, score = estimate_time_offset(grid[ok], p_w[ok], fg, vals[:, :3], window=options.tap_window,
                                                       max_lag=options.max_lag)
            except ValueError as exc:
                raise DataFormatError(ft, None, f"time alignment (tap cross-correlation) failed: {exc}; "
                                      "give the offset (time_offset, --time-offset)") from None
            time_meta = {"method": "tap cross-correlation", "offset_s": offset_t, "score": score,
                         "window_s": list(options.tap_window)}
        else:
            offset_t = float(options.time_offset)
            time_meta = {"method": "given", "offset_s": offset_t}
        tq = grid - offset_t  # grid times on the load-cell clock
        inside = (tq >= fg[0] - 1e-9) & (tq <= fg[-1] + 1e-9)
        fi = np.column_stack([np.interp(tq, fg, f_tip[:, c]) for c in range(3)])
        ti = np.column_stack([np.interp(tq, fg, tau_tip[:, c]) for c in range(3)])
        # A grid point whose nearest load-cell sample lies in a cut gap is cut too.
        near = np.clip(np.rint((tq - fg[0]) * log.rate).astype(np.int64), 0, len(fg) - 1)
        ft_cut = inside & (fstat[near] == STATUS_CUT)
        loads[lc.instrument] = (fi, ti, inside & ~ft_cut)
        ft_meta = {"file": str(ft), "format": log.format, "instrument": lc.instrument, "units": log.units,
                   "rate_hz": log.rate, "samples": int(len(log)), "lost": int(log.lost),
                   "nonfinite": int(log.nonfinite),
                   "filled": int((fstat == STATUS_FILLED).sum()), "cut_long_gaps": int((fstat == STATUS_CUT).sum()),
                   "lowpass": {"cutoff_hz": lc.cutoff, "order": lc.order, "type": "Butterworth, zero-phase (sosfiltfilt)"}
                   if lc.cutoff else None,
                   "sensor_to_tip": {"rotation_wxyz": list(lc.rotation), "lever_m": list(lc.lever), "sign": lc.sign},
                   "time_alignment": time_meta, "info": log.info}

    # Registration.
    ro = options.registration
    given = [k for k, v in (("rotation/translation", ro.rotation or ro.translation), ("view_axis", ro.view_axis),
                            ("reference", ro.reference)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"registration: give one of rotation+translation, view_axis or reference; got {', '.join(given)}")
    if ro.reference is not None:
        ref = take.rigid_body(ro.reference)
        try:
            reg = registration_from_reference(ro.reference, ref.positions, ref.quaternions, ro.reference_offset,
                                              ro.reference_rotation)
        except ValueError as exc:
            raise DataFormatError(motive, None, f"registration: {exc}") from None
    elif ro.rotation is not None or ro.translation is not None:
        reg = Registration(matrix_from_quaternion(np.asarray(ro.rotation or (1, 0, 0, 0), float)),
                           np.asarray(ro.translation or (0, 0, 0), float), "given", {})
    elif ro.view_axis is not None:
        pts = []
        for name, (p_w, _, st) in world.items():
            m = st != STATUS_CUT
            m &= _trim_mask(grid, options.trim)
            if name in loads:
                m &= loads[name][2]
            pts.append(p_w[m])
        allp = np.concatenate(pts)
        if not len(allp):
            raise DataFormatError(motive, None, "registration: no tracked tip samples (after gaps, load-cell span "
                                  "and trim) to compute the task centroid from")
        reg = registration_from_view(ro.view_axis, allp.mean(axis=0), ro.centroid, ro.up_axis)
    else:
        reg = Registration.identity()

    def opt_name(name):
        return options.instruments[name].rigid_body

    tracks = {}
    for name, (p_w, R_w, st) in world.items():
        m_keep = st != STATUS_CUT
        m_ft = loads[name][2] if name in loads else np.ones(len(grid), bool)
        m_trim = _trim_mask(grid, options.trim)
        keep = m_keep & m_ft & m_trim
        p_s = reg.points(p_w[keep])
        R_s = reg.rotations(R_w[keep])
        if name in loads:
            fi, ti, _ = loads[name]
            # Tip frame → S: f_S = R_tip f_tip.
            f_s = np.einsum("nij,nj->ni", R_s, fi[keep])
            t_s = np.einsum("nij,nj->ni", R_s, ti[keep])
        else:
            f_s = np.zeros((keep.sum(), 3))
            t_s = np.zeros((keep.sum(), 3))
        if not keep.any():
            mi = meta_inst[name]
            raise DataFormatError(motive, None, f"instrument {name!r} (rigid body {opt_name(name)!r}): no sample left "
                                  f"({mi['read']} frames read, {mi['occluded']} occluded, {mi['cut_long_gaps']} cut, "
                                  f"{int((m_keep & ~m_ft).sum())} outside the load cell's span, "
                                  f"{int((m_keep & m_ft & ~m_trim).sum())} trimmed): an empty track")
        tracks[name] = Track(grid[keep], p_s, R_s, f_s, t_s)
        mi = meta_inst[name]
        mi["outside_load_cell"] = int((m_keep & ~m_ft).sum())
        mi["trimmed"] = int((m_keep & m_ft & ~m_trim).sum())
        mi["kept"] = int(keep.sum())
        mi["filled_kept"] = int((keep & (st == STATUS_FILLED)).sum())
        mi["loads"] = "measured (load cell)" if name in loads else "not measured: zeros"
    meta = {
        "sources": {"motive": str(motive), "ft": None if ft is None else str(ft)},
        "tracker": {"format_version": take.header.get("Format Version"), "rate_hz": take.frame_rate,
                    "length_unit": take.length_unit, "rotation_type": take.rotation_type,
                    "first_frame": int(take.frames[0]), "rigid_bodies": list(take.rigid_bodies),
                    "take": take.header.get("Take Name")},
        "rate_hz": rate,
        "max_gap_s": options.max_gap,
        "trim_s": list(options.trim),
        "registration": reg.to_dict(),
        "ingest": {"instruments": meta_inst, "load_cell": ft_meta},
        "options": json.loads(options.model_dump_json()),
        "frame": "S",
    }
    # The readers screen their cells; this is the guard that nothing non-finite, implausible or
    # not a rotation got through a step (docs/data.md "Every task-space validated in one place").
    ts = check_taskspace(TaskSpace(tracks, jsonable(meta)), source=motive)
    # Poses no surgeon can make (instruments through each other), counted for every recording.
    ts.meta["ingest"]["impossible_poses"] = impossible_poses(ts).to_dict()
    return ts


def _trim_mask(grid, trim):
    lo, hi = trim
    m = np.ones(len(grid), bool)
    if lo is not None:
        m &= grid >= lo - 1e-9
    if hi is not None:
        m &= grid <= hi + 1e-9
    return m


def format_impossible(imp: dict) -> str:
    """One line on :func:`~cyclopt.data.contact.impossible_poses`' summary (its ``to_dict()``)."""
    if len(imp.get("hands", [])) < 2:
        return "impossible poses: one instrument, nothing to check"
    r = imp["instrument_radius_m"]
    radii = "/".join(f"{1e3 * v:g}" for v in r.values())
    share = f" ({100 * imp['share']:.1f} %)" if imp.get("share") is not None else ""
    worst = (f"; closest {1e3 * imp['min_gap_m']:+.2f} mm from touching at {imp['worst_time_s']:.2f} s"
             if imp.get("min_gap_m") is not None and imp.get("worst_time_s") is not None else "")
    return (f"impossible poses (instruments through each other, radii {radii} mm, tip back to "
            f"x = {1e3 * imp['distal_plane_x_m']:g} mm): {imp['n_impossible']} of {imp['n_synchronised']} "
            f"synchronised samples{share}{worst}")


def format_report(taskspace: TaskSpace) -> str:
    """A plain-text table of what was read, filled, cut and dropped (from ``meta["ingest"]``)."""
    ing = taskspace.meta.get("ingest", {})
    inst = ing.get("instruments", {})
    rows = [("", *inst.keys())]
    keys = [("rigid body", "rigid_body"), ("frames read", "read"), ("missing frames", "missing_frames"),
            ("occluded", "occluded"), ("grid samples", "grid"), ("filled (short gaps)", "filled"),
            ("cut (long gaps)", "cut_long_gaps"), ("outside load-cell span", "outside_load_cell"),
            ("trimmed", "trimmed"), ("kept", "kept"), ("  of which filled", "filled_kept"), ("loads", "loads")]
    for label, k in keys:
        rows.append((label, *[str(inst[n].get(k, "")) for n in inst]))
    rows.append(("tip offset (mm)", *[",".join(f"{1e3 * v:.1f}" for v in inst[n]["tip"]["offset_m"]) for n in inst]))
    rows.append(("tip from", *[inst[n]["tip"]["method"].split(" ")[0] +
                               (f" (rms {1e3 * inst[n]['tip']['rms_residual_m']:.2f} mm)"
                                if "rms_residual_m" in inst[n]["tip"] else "") for n in inst]))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in rows]
    imp = ing.get("impossible_poses")
    if imp:
        out.append("")
        out.append(format_impossible(imp))
    lc = ing.get("load_cell")
    if lc:
        ta = lc["time_alignment"]
        out.append("")
        out.append(f"load cell ({lc['format']}, on {lc['instrument']}): {lc['samples']} samples at {lc['rate_hz']:g} Hz, "
                   f"units {lc['units'].get('force')} / {lc['units'].get('torque')}, lost {lc['lost']}, "
                   f"filled {lc['filled']}, cut {lc['cut_long_gaps']}"
                   + (f" (of which {lc['nonfinite']} row{'s' if lc['nonfinite'] != 1 else ''} with NaN/inf, dropped as lost)"
                      if lc.get("nonfinite") else ""))
        if lc.get("lowpass"):
            out.append(f"low-pass: {lc['lowpass']['cutoff_hz']:g} Hz, order {lc['lowpass']['order']}, zero-phase")
        extra = f" (correlation {ta['score']:.2f})" if "score" in ta else ""
        out.append(f"time offset (tracker = load cell + δ): δ = {ta['offset_s']:.4f} s, {ta['method']}{extra}")
        if lc.get("info", {}).get("note"):
            out.append(f"note in the load-cell file: {lc['info']['note']}")
    reg = taskspace.meta.get("registration", {})
    if reg:
        out.append(f"registration: {reg.get('method')}, translation (mm) "
                   + ",".join(f"{1e3 * v:.1f}" for v in reg.get("translation_m", [])))
        if "reference" in reg:
            out.append(f"reference body {reg['reference']!r}: mean pose of {reg['samples']} samples; it moved up to "
                       f"{1e3 * reg['body_motion_max_m']:.2f} mm and {reg['body_rotation_max_deg']:.2f}° from it "
                       "(not followed sample by sample)")
    return "\n".join(out)
