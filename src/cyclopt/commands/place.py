"""``cyclopt place TASK --out PLACED.npz``: move a task where the standard configuration wants it.

The tip centroid goes to ``--centroid-mm`` (default 120,0,0: on the
scaffold axis) and the mean tool axis onto the scaffold axis (+x); prints
the move (translation mm, rotation deg) and the standard configuration's
coverage before and after (:func:`cyclopt.workspace.placement.place_taskspace`).
Units at this boundary: mm and degrees; the files are SI.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, NoReturn

import typer

from .. import defaults as D  # every verb's and every study's measurement defaults: one place

__all__ = ["LOW_COVERAGE_PCT", "parse_mm3", "register", "shared_placement_warnings"]

#: %. Below this standard coverage after a shared placement, a hand's task is reported as not held.
LOW_COVERAGE_PCT = 10.0


def _fail(msg: str) -> NoReturn:
    print(f"error: {msg}", file=sys.stderr)
    raise typer.Exit(2)


def parse_mm3(text: str | None, option: str):
    """``"x,y,z"`` in mm → a tuple in m (None stays None); a bad value exits 2 naming the option."""
    if text is None:
        return None
    try:
        v = [float(x) * 1e-3 for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        _fail(f"{option} must be three comma-separated numbers in mm, got {text!r}")
    return tuple(v)


def shared_placement_warnings(report, hint: str = "--each") -> list[str]:
    """Warnings for a placement that moved several hands with one transform and left one of them
    where a scaffold cannot hold it: samples outside the bowel, or a standard coverage below
    :data:`LOW_COVERAGE_PCT` (a scaffold is centred on one hand's task; two hands a few cm apart
    put both off its axis). ``hint`` names the per-hand option of the command."""
    if report.reference == "each" or len(report.transforms) < 2:
        return []
    out = []
    for k in report.transforms:
        why = []
        if report.outside_bowel[k]:
            why.append(f"{report.outside_bowel[k]} samples outside the bowel")
        cov = report.coverage_after.get(k, (None, ""))[0]
        if cov is not None and cov < LOW_COVERAGE_PCT:
            why.append(f"the standard configuration reaches {cov:.1f} % of it")
        if why:
            c = report.centroid_after[k]
            out.append(f"warning: one transform for all hands leaves {k}'s task {1000 * math.hypot(c[1], c[2]):.1f} mm "
                       f"off the scaffold axis ({'; '.join(why)}); a scaffold holds one hand's task about its axis: "
                       f"place each hand on its own with {hint} (their relative pose is then not kept)")
    return out


def place_and_print(ts, echo=print, *, hint: str = "--each", **kwargs):
    """Run :func:`~cyclopt.workspace.placement.place_taskspace`, print its summary (and
    :func:`shared_placement_warnings`, naming ``hint``), return the moved task-space.

    ``ValueError``/``KeyError`` (a bad instrument, centroid, axis) exit 2 with the message.
    """
    from ..workspace.placement import place_taskspace

    try:
        placed, report = place_taskspace(ts, **kwargs)
    except KeyError as exc:
        _fail(exc.args[0] if exc.args else str(exc))
    except ValueError as exc:
        _fail(str(exc))
    echo(report.summary())
    for line in shared_placement_warnings(report, hint):
        echo(line)
    return placed


def register(app: typer.Typer) -> None:
    @app.command("place")
    def place_cmd(
        task: Path = typer.Argument(..., help="task-space file (.npz or .csv, SI) in any frame"),
        out: Path = typer.Option(..., "--out", help="placed task-space to write: .npz or .csv"),
        instrument: str | None = typer.Option(None, "--instrument", help="compute the move from this "
                                                 "instrument's track (applied to all; default: all tracks pooled)"),
        each: bool = typer.Option(False, "--each", help="place every instrument on its own (their relative pose "
                                  "is not kept)"),
        centroid_mm: str | None = typer.Option(None, "--centroid-mm", help="where the tip centroid goes in S, "
                                                  "'x,y,z' mm (default 120,0,0)"),
        up_axis: str | None = typer.Option(None, "--up-axis", help="task-frame axis (+x, -z, ...) turned toward "
                                              "S's +z (default: the shortest rotation)"),
        bowel_diameter_mm: float = typer.Option(70.0, "--bowel-diameter-mm", help="bowel diameter (2 R_s), mm"),
        tool_length_mm: float = typer.Option(D.TOOL_LENGTH_MM, "--tool-length-mm", help="L_tool, mm"),
        bend_at_mm: float | None = typer.Option(None, "--bend-at-mm", help="bend a_L, mm (curved tool)"),
        bend_y_deg: float = typer.Option(0.0, "--bend-y-deg", help="ξ_y, degrees"),
        bend_z_deg: float = typer.Option(0.0, "--bend-z-deg", help="ξ_z, degrees"),
        roll_step_deg: float | None = typer.Option(None, "--roll-step-deg", help="search the roll about the axis in "
                                                   "this step for the best standard coverage (default: shortest "
                                                   "rotation)"),
        coverage: bool = typer.Option(True, "--coverage/--no-coverage", help="fit the standard configuration "
                                      "before and after and print its coverage"),
    ) -> None:
        """Move a task rigidly so its tip centroid and mean tool axis sit where the standard
        configuration wants them (centroid on the scaffold axis, tool axis along +x), print
        what was done and the standard's coverage before and after, and write it."""
        from ..data.taskspace import read_taskspace

        try:
            ts = read_taskspace(task)
        except FileNotFoundError:
            _fail(f"{task}: no such task-space file")
        except ValueError as exc:
            _fail(str(exc))
        kwargs: dict[str, Any] = {
                  "instrument": instrument, "each": each, "up": up_axis, "bowel_diameter": bowel_diameter_mm * 1e-3,
                  "tool_length": tool_length_mm * 1e-3,
                  "bend_at": None if bend_at_mm is None else bend_at_mm * 1e-3,
                  "bend_y": math.radians(bend_y_deg), "bend_z": math.radians(bend_z_deg), "coverage": coverage,
                  "roll_step": None if roll_step_deg is None else math.radians(roll_step_deg)}
        c = parse_mm3(centroid_mm, "--centroid-mm")
        if c is not None:
            kwargs["centroid"] = c
        placed = place_and_print(ts, **kwargs)
        try:
            placed.save(out)
        except OSError as exc:
            _fail(f"{out}: cannot write the task-space: {exc.strerror}")
        print(f"wrote {out} ({placed.n_samples} samples)")
