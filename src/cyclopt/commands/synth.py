"""``cyclopt synth``: write a synthetic ESD (or mock-up) recording as the rig would have."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import cast

import typer

#: The longest synthetic recording written (s): two hours, about 860k Motive frames.
MAX_DURATION_S = 7200.0


def register(app: typer.Typer) -> None:
    @app.command("synth")
    def synth(
        preset: str = typer.Argument("esd", help="esd (about 150 s: tap, marking, incision, dissection; calibrated to the "
                                     "seed's recorded ESD figures), esd-legacy (the ESD generator before issue 22, "
                                     "to reproduce earlier results) or mockup (about 30 s)."),
        out: Path = typer.Option(Path("recording"), "--out",
            help="Folder for take.csv, ft.csv, pivot_*.csv, ingest.json, truth.npz."),
        seed: int = typer.Option(0, "--seed", help="Random seed (same seed, same files)."),
        duration: float = typer.Option(None, "--duration", help="Target length of the recording, s."),
        legacy: bool = typer.Option(False, "--legacy", help="With esd: the legacy generator (same as esd-legacy)."),
    ) -> None:
        """Write a synthetic recording: Motive CSV (LeftGrasper, RightKnife, 120 Hz), ATI DAQ F/T CSV
        (1 kHz, grasper), pivot takes, the rig as ingest options, and the ground truth in S."""
        from cyclopt.data.synth import PRESETS, Preset, esd_recording

        if legacy:
            if preset not in ("esd", "esd-legacy"):
                print(f"error: --legacy goes with the esd preset, not {preset!r}", file=sys.stderr)
                raise typer.Exit(2)
            preset = "esd-legacy"
        if preset not in PRESETS:
            print(f"error: preset must be one of {', '.join(PRESETS)}, got {preset!r}", file=sys.stderr)
            raise typer.Exit(2)
        # NaN passes a "<= 5" test and 1e308 s overflows the frame count: both refused here.
        if duration is not None and not (5 < duration <= MAX_DURATION_S):
            print(f"error: --duration must be more than 5 s and at most {MAX_DURATION_S:g} s, got {duration}",
                  file=sys.stderr)
            raise typer.Exit(2)
        rec = esd_recording(seed, out, preset=cast(Preset, preset), duration=duration)  # checked above
        n = len(rec.truth["left"])
        print(f"wrote {rec.motive}, {rec.ft}, {', '.join(str(p) for p in rec.pivots.values())}, "
              f"{out / 'ingest.json'}, {out / 'truth.npz'}")
        label = " (legacy generator: tools along the axis, shafts that pass through each other)" \
            if preset == "esd-legacy" else ""
        print(f"{preset}{label}: {rec.truth.meta['duration_s']:.1f} s, {n} task samples per instrument, "
              f"load-cell offset {rec.time_offset:.4f} s (to be estimated from the tap at {rec.tap_time:.2f} s)")
        print(f"ingest with: cyclopt ingest --motive {rec.motive} --ft {rec.ft} --options {out / 'ingest.json'} "
              f"--out {out / 'task.npz'}")
