"""``cyclopt ingest``: Motive CSV + ATI F/T log (+ calibration, registration) → task-space file."""

from __future__ import annotations

import sys
from pathlib import Path

import typer


def _vec(text: str | None, name: str, scale: float = 1e-3, n: int = 3):
    if text is None:
        return None
    try:
        v = [float(x) * scale for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != n:
        print(f"error: {name} must be {('three', 'four')[n - 3]} comma-separated numbers, got {text!r}", file=sys.stderr)
        raise typer.Exit(2)
    return tuple(v)


SIDES = ("left", "right")


def parse_rigid_bodies(values: list[str] | None) -> dict[str, str]:
    """``["right=RH Tool", ...]`` → ``{"right": "RH Tool"}``; a bad item exits 2 naming it."""
    out: dict[str, str] = {}
    for item in values or []:
        side, sep, name = item.partition("=")
        side, name = side.strip(), name.strip()
        if not sep or side not in SIDES or not name:
            print(f"error: --rigid-body takes SIDE=NAME with SIDE left or right and a non-empty Motive name, got "
                  f"{item!r} (e.g. --rigid-body right=\"RH Tool\")", file=sys.stderr)
            raise typer.Exit(2)
        if side in out:
            print(f"error: --rigid-body {side}= given twice", file=sys.stderr)
            raise typer.Exit(2)
        out[side] = name
    return out


def instrument_options(instruments: dict, named: dict[str, str], offsets: dict, pivots: dict,
                       from_file: bool) -> dict:
    """The ``instruments`` of the ingest options from the flags.

    ``instruments``: those of an options file (kept as they are unless a flag changes them);
    ``named``/``offsets``/``pivots``: per side, the rigid-body name, tip offset (m) and pivot
    take given on the command line. A side mentioned by any flag is ingested (its rigid body
    defaults to the side's name); without an options file and without any side flag, both
    sides are, with the rigid bodies ``left`` and ``right`` (the behaviour before one-instrument
    recordings were accepted).
    """
    out = {k: dict(v) for k, v in instruments.items()} if from_file else {}
    mentioned = [s for s in SIDES if s in named or offsets.get(s) is not None or pivots.get(s) is not None]
    if not from_file and not mentioned:
        mentioned = list(SIDES)
    for side in mentioned:
        inst = out.setdefault(side, {"rigid_body": side})
        if side in named:
            inst["rigid_body"] = named[side]
        if offsets.get(side) is not None:
            inst["tip_offset"], inst["pivot"] = offsets[side], None
        if pivots.get(side) is not None:
            inst["pivot"], inst["tip_offset"] = str(pivots[side]), None
    return out


def register(app: typer.Typer) -> None:
    @app.command("ingest")
    def ingest_cmd(
        motive: Path = typer.Option(None, "--motive", help="Motive CSV export (format 1.1-1.25: Motive 1.x-3.x) with "
                                    "the instruments' rigid bodies."),
        ft: Path = typer.Option(None, "--ft", help="ATI DAQ F/T or Net F/T log of the load cell (format detected)."),
        from_csv: Path = typer.Option(None, "--from-csv",
            help="Instead of --motive/--ft: a task-space file, .csv (cyclopt's plain format) or .npz."),
        from_reference: Path = typer.Option(None, "--from-reference", help="Instead of --motive/--ft: a task-space "
            "file of the seed's reference implementation (TP_TYPE 1/2/3: mm, rad, scaffold at x in [-L_s, 0])."),
        scaffold_length_mm: float = typer.Option(None, "--scaffold-length-mm", help="--from-reference: the scaffold "
            "length L_s of the file's base frame, mm (x_S = x + L_s)."),
        instrument: str = typer.Option(None, "--instrument", help="--from-reference: the track's name, left "
            "(default) or right."),
        options: Path = typer.Option(None, "--options",
            help="Ingest options JSON (e.g. ingest.json from cyclopt synth); flags override it."),
        rigid_body: list[str] = typer.Option(None, "--rigid-body", help="SIDE=NAME: the Motive rigid body of the "
            "left or right instrument, e.g. right=\"RH Tool\" (repeat for both). Only the sides named (by this or "
            "the -left/-right flags) are ingested; none named: both, rigid bodies 'left' and 'right'."),
        rigid_body_left: str = typer.Option(None, "--rigid-body-left", help="Motive rigid-body name of the left instrument."),
        rigid_body_right: str = typer.Option(None, "--rigid-body-right", help="Motive rigid-body name of the right instrument."),
        load_cell_on: str = typer.Option(None, "--load-cell-on", help="The instrument carrying the load cell of --ft, "
            "left or right (default left, or the options file's)."),
        tip_offset_left: str = typer.Option(None, "--tip-offset-left",
            help="Tip offset in the left body's frame, 'x,y,z' in mm."),
        tip_offset_right: str = typer.Option(None, "--tip-offset-right",
            help="Tip offset in the right body's frame, 'x,y,z' in mm."),
        pivot_left: Path = typer.Option(None, "--pivot-left", help="Motive pivot-calibration take for the left instrument."),
        pivot_right: Path = typer.Option(None, "--pivot-right", help="Motive pivot-calibration take for the right instrument."),
        time_offset: float = typer.Option(None, "--time-offset",
            help="t_tracker = t_loadcell + OFFSET, s (default: estimated from the tap)."),
        view_axis: str = typer.Option(None, "--view-axis",
            help="Registration: tracker axis the endoscope looks along (+x, -z, ...)."),
        up_axis: str = typer.Option(None, "--up-axis",
            help="Registration: tracker axis pointing up (default +y, Motive); "
                 "with --place alone: the task's axis turned toward S's +z."),
        centroid: str = typer.Option(None, "--centroid",
            help="Registration: where the tips' centroid goes in S, 'x,y,z' in mm (default 120,0,0)."),
        register_to: str = typer.Option(None, "--register-to", help="Registration: S fixed in this tracked rigid "
            "body's frame (the phantom, the endoscope), at its mean pose over the take; with "
            "--reference-offset-mm / --reference-rotation for where S sits in that frame."),
        reference_offset: str = typer.Option(None, "--reference-offset-mm", help="With --register-to: S's origin "
            "in the reference body's frame, 'x,y,z' in mm (default 0,0,0)."),
        reference_rotation: str = typer.Option(None, "--reference-rotation", help="With --register-to: S's axes "
            "in the reference body's frame, a quaternion 'w,x,y,z' (default 1,0,0,0: S's axes are the body's)."),
        max_gap: float = typer.Option(None, "--max-gap",
            help="Occlusions up to this long are interpolated, longer ones cut, s (default 0.2)."),
        cutoff: float = typer.Option(None, "--cutoff", help="Load-cell low-pass cut-off, Hz (default 20)."),
        trim_start: float = typer.Option(None, "--trim-start", help="Drop samples before this tracker time, s (e.g. the tap)."),
        out: Path = typer.Option(..., "--out", help="Task-space file to write: .npz (lossless) or .csv (plain)."),
        jigsaws: Path = typer.Option(None, "--jigsaws", help="Instead of --motive/--ft: a JIGSAWS kinematics .txt "
                                     "(76 columns, 30 Hz; no loads: they are zero)."),
        manipulators: str = typer.Option(None, "--manipulators", help="JIGSAWS: which manipulators, e.g. psm1,psm2 "
                                         "(default; PSM1 → left = columns 39-57, PSM2 → right = 58-76) or left=psm2."),
        axis_column: str = typer.Option(None, "--axis-column", help="JIGSAWS: column of the rotation that is the "
                                        "instrument axis, +x..-z (default +z)."),
        subsample: int = typer.Option(None, "--subsample", help="JIGSAWS: keep every k-th frame (default 1)."),
        bad_rotations: str = typer.Option(None, "--bad-rotations", help="JIGSAWS: non-orthonormal rotations: "
                                          "orthonormalise (default, counted) or refuse."),
        rotation_tolerance: float = typer.Option(None, "--rotation-tolerance", help="JIGSAWS: max |RᵀR − I| "
                                                 "accepted as orthonormal (default 0.01)."),
        place: bool = typer.Option(False, "--place", help="Then place the task (cyclopt place): tip centroid to "
                                   "--centroid (default 120,0,0 mm), mean tool axis onto +x; prints the standard's "
                                   "coverage before and after."),
        place_each: bool = typer.Option(False, "--place-each", help="Then place every instrument on its own (as "
                                        "cyclopt place --each): each hand's centroid on the axis, its tool axis "
                                        "onto +x; the hands' relative pose is not kept."),
    ) -> None:
        """Read a recording, run the pipeline (gaps, tip, loads, time alignment, registration) and write
        a task-space in S, printing what was read, filled, cut and dropped."""
        from cyclopt.data.errors import DataFormatError
        from cyclopt.data.pipeline import IngestOptions, format_report, ingest, load_options
        from cyclopt.data.taskspace import read_taskspace

        def fail(msg):
            print(f"error: {msg}", file=sys.stderr)
            raise typer.Exit(2)

        sources = [n for n, v in (("--motive", motive), ("--from-csv", from_csv), ("--jigsaws", jigsaws),
                                  ("--from-reference", from_reference)) if v is not None]
        if len(sources) > 1:
            fail(f"give one of --motive (with --ft), --from-csv, --jigsaws, --from-reference; got {', '.join(sources)}")
        if not sources:
            fail("--motive is required (or --from-csv, --jigsaws, --from-reference)")
        ref_opts = {"--scaffold-length-mm": scaffold_length_mm, "--instrument": instrument}
        if from_reference is None:
            given = [n for n, v in ref_opts.items() if v is not None]
            if given:
                fail(f"{', '.join(given)}: only for --from-reference input, not for {sources[0]}")
        elif scaffold_length_mm is None:
            fail("--from-reference needs --scaffold-length-mm (the files' base frame puts the scaffold at "
                 "x in [-L_s, 0])")
        elif not 0 < scaffold_length_mm <= 1000:
            fail(f"--scaffold-length-mm {scaffold_length_mm:g}: a scaffold length in mm, in (0, 1000]")
        elif instrument is not None and instrument not in SIDES:
            fail(f"--instrument must be left or right, got {instrument!r}")
        jig_opts = {"--manipulators": manipulators, "--axis-column": axis_column, "--subsample": subsample,
                    "--bad-rotations": bad_rotations, "--rotation-tolerance": rotation_tolerance}
        motive_opts = {"--ft": ft, "--options": options, "--rigid-body": rigid_body or None,
                       "--load-cell-on": load_cell_on, "--register-to": register_to,
                       "--reference-offset-mm": reference_offset, "--reference-rotation": reference_rotation,
                       "--rigid-body-left": rigid_body_left,
                       "--rigid-body-right": rigid_body_right, "--tip-offset-left": tip_offset_left,
                       "--tip-offset-right": tip_offset_right, "--pivot-left": pivot_left, "--pivot-right": pivot_right,
                       "--time-offset": time_offset, "--max-gap": max_gap, "--cutoff": cutoff}
        # Registration/placement options are honoured on every path or refused: never ignored.
        if place and place_each:
            fail("give --place or --place-each, not both")
        placing = place or place_each
        if view_axis is None and not placing:
            unused = [n for n, v in (("--centroid", centroid), ("--up-axis", up_axis)) if v is not None]
            if unused:
                fail(f"{' and '.join(unused)} need{'s' if len(unused) == 1 else ''} --view-axis (registration) "
                     "or --place (placement)")
        if register_to is None:
            unused = [n for n, v in (("--reference-offset-mm", reference_offset),
                                     ("--reference-rotation", reference_rotation)) if v is not None]
            if unused:
                fail(f"{' and '.join(unused)} need{'s' if len(unused) == 1 else ''} --register-to")
        elif view_axis is not None:
            fail("give one registration: --view-axis or --register-to, not both")
        if motive is None:
            given = [n for n, v in motive_opts.items() if v is not None]
            if given:
                fail(f"{', '.join(given)}: only for --motive input, not for {sources[0]}")
        if jigsaws is None:
            given = [n for n, v in jig_opts.items() if v is not None]
            if given:
                fail(f"{', '.join(given)}: only for --jigsaws input, not for {sources[0]}")

        def finish(ts, report):
            """Report, registration, trim: shared by the non-Motive paths (placement follows)."""
            from cyclopt.workspace.placement import DEFAULT_CENTROID, register_taskspace

            if report:
                print(report)
            target = _vec(centroid, "--centroid") or DEFAULT_CENTROID
            if view_axis is not None:
                ts = register_taskspace(ts, view_axis=view_axis, up_axis=up_axis or "+y", centroid=target)
                print(f"registration: view axis {view_axis} → +x, up {up_axis or '+y'} → +z, centroid → "
                      + ",".join(f"{1e3 * v:g}" for v in target) + " mm")
            if trim_start is not None:
                ts = ts.subset({k: t.times >= trim_start - 1e-9 for k, t in ts.tracks.items()},
                               meta=dict(ts.meta, trim_start_s=trim_start))
                print(f"trimmed before {trim_start:g} s: "
                      + ", ".join(f"{k} {len(t)} kept" for k, t in ts.tracks.items()))
            return ts

        try:
            if from_csv is not None:
                ts = read_taskspace(from_csv)
                print(f"read {from_csv}: " + ", ".join(f"{k} {len(t)} samples" for k, t in ts.tracks.items()))
                ts = finish(ts, None)
            elif from_reference is not None:
                from cyclopt.data.reference_taskspace import format_reference_report, read_reference_taskspace

                ts = read_reference_taskspace(from_reference, scaffold_length_mm * 1e-3, instrument=instrument or "left")
                ts = finish(ts, format_reference_report(ts))
            elif jigsaws is not None:
                from cyclopt.data.jigsaws import format_jigsaws_report, read_jigsaws

                kw = {k: v for k, v in (("manipulators", manipulators), ("axis_column", axis_column),
                                        ("subsample", subsample), ("bad_rotations", bad_rotations),
                                        ("rotation_tolerance", rotation_tolerance)) if v is not None}
                ts = read_jigsaws(jigsaws, **kw)
                ts = finish(ts, format_jigsaws_report(ts))
                if view_axis is None and not placing:
                    print("note: the positions are in the JIGSAWS recording's frame, not in the scaffold frame S; "
                          "place them (--place, or cyclopt place) before a study")
        except DataFormatError as exc:
            fail(str(exc))
        except (ValueError, FileNotFoundError) as exc:
            fail(str(exc))
        if motive is None:
            if placing:
                from .place import place_and_print

                ts = place_and_print(ts, centroid=_vec(centroid, "--centroid") or (0.12, 0.0, 0.0),
                                     up="+z" if view_axis is not None else up_axis, each=place_each,
                                     hint="--place-each")
            from cyclopt.data.contact import impossible_poses
            from cyclopt.data.pipeline import format_impossible

            if jigsaws is not None and view_axis is None and not placing:
                print("impossible poses: not counted (the task is not in the scaffold frame S)")
            else:
                print(format_impossible(impossible_poses(ts).to_dict()))
            ts.save(out)
            print(f"wrote {out} ({ts.n_samples} samples)")
            return
        try:
            base = load_options(options) if options is not None else IngestOptions()
            d = base.model_dump()
            named = parse_rigid_bodies(rigid_body)
            for side, name in (("left", rigid_body_left), ("right", rigid_body_right)):
                if name is not None:
                    if side in named and named[side] != name:
                        fail(f"--rigid-body {side}={named[side]!r} and --rigid-body-{side} {name!r} disagree")
                    named[side] = name
            d["instruments"] = instrument_options(
                d["instruments"], named,
                {"left": _vec(tip_offset_left, "--tip-offset-left"), "right": _vec(tip_offset_right, "--tip-offset-right")},
                {"left": pivot_left, "right": pivot_right}, from_file=options is not None)
            if load_cell_on is not None:
                if load_cell_on not in SIDES:
                    fail(f"--load-cell-on must be left or right, got {load_cell_on!r}")
                d["load_cell"]["instrument"] = load_cell_on
            if ft is not None and d["load_cell"]["instrument"] not in d["instruments"]:
                fail(f"the load cell (--ft) is on the {d['load_cell']['instrument']} instrument, which is not ingested "
                     f"(instruments: {', '.join(d['instruments'])}); name its rigid body or give --load-cell-on")
            if register_to is not None:
                rot = None
                if reference_rotation is not None:
                    rot = _vec(reference_rotation, "--reference-rotation", 1.0, n=4)
                d["registration"] = {"reference": register_to,
                                     "reference_offset": _vec(reference_offset, "--reference-offset-mm") or (0.0, 0.0, 0.0),
                                     "reference_rotation": rot or (1.0, 0.0, 0.0, 0.0)}
            if time_offset is not None:
                d["time_offset"] = time_offset
            if view_axis is not None:
                d["registration"] = {"view_axis": view_axis, "up_axis": up_axis or "+y",
                                     "centroid": _vec(centroid, "--centroid") or (0.12, 0.0, 0.0)}
            if max_gap is not None:
                d["max_gap"] = max_gap
            if cutoff is not None:
                d["load_cell"]["cutoff"] = cutoff
            if trim_start is not None:
                d["trim"] = (trim_start, d["trim"][1])
            opts = IngestOptions.model_validate(d)
            base_dir = options.parent if options is not None else None
            ts = ingest(motive, ft, opts, base_dir=base_dir)
        except DataFormatError as exc:
            print(f"error: {exc}", file=sys.stderr)
            raise typer.Exit(2) from exc
        except (ValueError, FileNotFoundError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            raise typer.Exit(2) from exc
        print(format_report(ts))
        if str(ts.meta.get("registration", {}).get("note", "")).startswith("identity") and not placing:
            print("note: no registration: the positions are in the tracker's world frame, not in the scaffold frame "
                  "S; register (--view-axis, --register-to) or place them (--place, or cyclopt place) before a study")
        if placing:
            from .place import place_and_print

            ts = place_and_print(ts, centroid=_vec(centroid, "--centroid") or (0.12, 0.0, 0.0),
                                 up="+z" if view_axis is not None else up_axis, each=place_each, hint="--place-each")
        ts.save(out)
        print(f"wrote {out} ({ts.n_samples} samples)")
