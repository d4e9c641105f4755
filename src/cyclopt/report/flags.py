"""Flags beside printed coverages (issue 28 item 3): which designs break a constraint on the
full task (their coverage is then not an admissible design's), and where the standard won.

Examples
--------
>>> from cyclopt.report.example import example_results
>>> st = example_results(0, cases=1, baseline=False).study
>>> study_flags_html(st.entries, st.recordings)
''
"""

from __future__ import annotations

import html
from collections.abc import Sequence

__all__ = ["case_flags_html", "format_mm", "study_flags_html"]


def format_mm(a: float) -> str:
    """A violation in mm, readable when it is a few microns (``0.00 mm`` would hide it)."""
    return f"{a:.2f} mm" if a >= 0.005 else f"{a:.1e} mm"


def study_flags_html(entries: Sequence, recordings: Sequence) -> str:
    """A ``<ul class="flags">`` under one instrument × case's study table (empty when nothing to say).

    ``entries``: the :class:`~cyclopt.report.schema.StudyEntry` rows of the table;
    ``recordings``: :attr:`Study.recordings`, in the order of their coverage lists."""
    names = [r.name for r in recordings]
    items = []
    for e in entries:
        for label, v in (("in-sample", e.violation_mm), ("held out", e.heldout_violation_mm)):
            bad = [f"{names[i]} ({format_mm(a)})" for i, a in enumerate(v or []) if a > 0.0]
            if bad:
                items.append(f"<li><b>{html.escape(e.method)}</b> ({label}) breaks a constraint on the full recording "
                             f"{html.escape(', '.join(bad))}: that coverage is not an admissible design's.</li>")
        won = (["all recordings"] if e.kept == "standard" else []) + [
            f"fold {k + 1}" for k, w in enumerate(e.heldout_kept or []) if w == "standard"]
        if won:
            items.append(f"<li><b>{html.escape(e.method)}</b>: the standard configuration scored better than the "
                         f"optimised design on its own objective and is the answer for {html.escape(', '.join(won))}."
                         "</li>")
    return f'<ul class="flags" data-flags="study">{"".join(items)}</ul>' if items else ""


def case_flags_html(cases: Sequence) -> str:
    """A ``<ul class="flags">`` under Tables I and II: every design of ``cases``
    (:class:`~cyclopt.report.schema.CaseResult`) whose ``violations_mm`` is not empty."""
    items = []
    for c in cases:
        for which in ("standard", "optimised"):
            v = getattr(c, which).violations_mm
            if v:
                what = ", ".join(f"{k} by {format_mm(a)}" for k, a in v.items())
                items.append(f"<li><b>{html.escape(c.instrument)}, {html.escape(c.case)}, {which}</b> breaks "
                             f"{html.escape(what)} on the full task: its coverage is not an admissible design's.</li>")
    return f'<ul class="flags" data-flags="cases">{"".join(items)}</ul>' if items else ""
