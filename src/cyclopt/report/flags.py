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

__all__ = ["case_flag_lines", "case_flags_html", "format_mm", "refit_phrase", "study_flags_html"]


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


def refit_phrase(c) -> str:
    """What a case's ``violating_standard`` (:class:`~cyclopt.report.schema.ViolatingStandard`) says,
    as one clause: which standard the tables show and by how much the seed-style fit broke a rule."""
    v = c.violating_standard
    what = ", ".join(f"{k} by {format_mm(a)}" for k, a in v.violations_mm.items())
    fitted = (f"the seed-style standard fit (L_att {1000 * v.l_att_m:.0f} mm, L_entry {1000 * v.l_entry_m:.0f} mm: "
              f"{v.task_coverage_pct:.1f} %, {v.area_cm2:.2f} cm²) breaks {what} on the full task")
    if v.replaced:
        return (f"{fitted}; the standard shown is the one fitted among admissible designs (the optimiser's "
                "start and the candidate it had to beat)")
    return f"{fitted}; the grid has no admissible design ({v.reason or 'none'}), so the standard shown is that fit"


def case_flag_lines(cases: Sequence) -> list[str]:
    """The text lines under Tables I and II: every design of ``cases`` whose ``violations_mm`` is not
    empty ("!" in the table) and every standard fitted again among admissible designs ("*")."""
    lines = []
    for c in cases:
        if c.violating_standard is not None:
            lines.append(f"* {c.instrument}, {c.case}: {refit_phrase(c)}")
        for which in ("standard", "optimised"):
            v = getattr(c, which).violations_mm
            if v:
                lines.append(f"! {c.instrument}, {c.case}, {which}: breaks "
                             + ", ".join(f"{k} by {format_mm(a)}" for k, a in v.items())
                             + " on the full task (its coverage is not an admissible design's)")
    return lines


def case_flags_html(cases: Sequence) -> str:
    """A ``<ul class="flags">`` under Tables I and II: every design of ``cases``
    (:class:`~cyclopt.report.schema.CaseResult`) whose ``violations_mm`` is not empty, and every
    case whose seed-style standard broke a constraint (``violating_standard``)."""
    items = []
    for c in cases:
        if c.violating_standard is not None:
            items.append(f"<li data-flag=\"refit\"><b>{html.escape(c.instrument)}, {html.escape(c.case)}, standard</b>: "
                         f"{html.escape(refit_phrase(c))}.</li>")
        for which in ("standard", "optimised"):
            v = getattr(c, which).violations_mm
            if v:
                what = ", ".join(f"{k} by {format_mm(a)}" for k, a in v.items())
                items.append(f"<li><b>{html.escape(c.instrument)}, {html.escape(c.case)}, {which}</b> breaks "
                             f"{html.escape(what)} on the full task: its coverage is not an admissible design's.</li>")
    return f'<ul class="flags" data-flags="cases">{"".join(items)}</ul>' if items else ""
