"""The seed ladder's table (issue 23) in the report: rendered from ``seedladder.json``
(written by ``bench/seedladder.py`` beside results.json); nothing is computed here."""

from __future__ import annotations

import html
import json
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["LADDER_FILE", "LadderError", "load_ladder", "ladder_section_html"]

#: The file the report includes when it lies beside results.json.
LADDER_FILE = "seedladder.json"


class LadderError(ValueError):
    """seedladder.json is not what bench/seedladder.py writes; the message names the file and field."""


def load_ladder(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check seedladder.json (schema ``cyclopt-seedladder`` version 1)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LadderError(f"{path}: cannot read the seed ladder: {exc}") from None
    if not isinstance(data, dict) or data.get("schema") != "cyclopt-seedladder" or data.get("version") != 1:
        raise LadderError(f"{path}: not a seed ladder (schema 'cyclopt-seedladder', version 1)")
    for key in ("steps", "rows", "synthetic"):
        if key not in data:
            raise LadderError(f"{path}: missing field {key!r}")
    n = len(data["steps"])
    for i, row in enumerate(data["rows"]):
        for key in ("instrument", "case", "design", "steps"):
            if key not in row:
                raise LadderError(f"{path}: rows[{i}]: missing field {key!r}")
        if len(row["steps"]) != n:
            raise LadderError(f"{path}: rows[{i}].steps: {len(row['steps'])} entries, the ladder has {n} steps")
    return data


def _cell(s: dict) -> str:
    c = s.get("coverage_pct")
    out = "–" if c is None or not math.isfinite(c) else f"{c:.1f} %"
    if s.get("tier2_count") is not None:
        out += f" <small>({int(s['tier2_count'])})</small>"
    if s.get("area_cm2") is not None:
        out += f"<br><small>{s['area_cm2']:.2f} cm²</small>"
    if s.get("checks_failed"):
        out += f' <span title="{html.escape("; ".join(s["checks_failed"]))}">✗</span>'
    return out


def ladder_section_html(data: dict[str, Any]) -> str:
    """``<h2 id="seed-ladder">`` and the table: one row per design, one column per step."""
    steps = data["steps"]
    head = "".join(f'<th title="{html.escape(s["what"])}">{k}. {html.escape(s["step"])}</th>'
                   for k, s in enumerate(steps))
    rows = "".join(
        f"<tr><td>{html.escape(r['instrument'])} · {html.escape(r['case'])} · {html.escape(r['design'])}</td>"
        + "".join(f"<td>{_cell(s)}</td>" for s in r["steps"]) + "</tr>" for r in data["rows"])
    legend = "".join(f"<li><b>{html.escape(s['step'])}</b>: {html.escape(s['what'])}</li>" for s in steps)
    synth = " The task-space is <b>synthetic</b>." if data["synthetic"] else ""
    return ('<h2 id="seed-ladder">From the seed\'s reference model to ours</h2>'
            "<p>Task coverage (% of samples) after each step, switching one difference of the seed's reference "
            "model (its code's statics, which has a frame error at tilted poses) to ours; in brackets the "
            "reference's tier-2 count; the last step is our own evaluation with its dexterous area. ✗: a "
            f"geometric check fails (the reference would score the design −1.5).{synth} Written by "
            "<code>bench/seedladder.py</code>; see docs/seedmodel.md.</p>"
            f'<table class="data"><thead><tr><th>design</th>{head}</tr></thead><tbody>{rows}</tbody></table>'
            f"<ul>{legend}</ul>")
