"""Report section: why each task sample is missed (issue 11).

For one case, from the :meth:`cyclopt.diagnose.MissReport.to_dict` of the
standard and the optimised design: a table of causes (counts and % of the
task), a strip along the recording's time axis of covered / missed by cause,
a 3-D scatter of the task samples coloured by cause, and the optimised
design's binding constraints (tendon pairs closest to the clearance).

:func:`misses_section` renders into the main report's figure collector
(``report/html.py``); :func:`render_misses_page` makes a stand-alone page.

Examples
--------
>>> import numpy as np, cyclopt
>>> from cyclopt.data.taskspace import Track
>>> from cyclopt.diagnose import miss_causes
>>> d = cyclopt.standard_design()
>>> p, R = cyclopt.home_pose(d)
>>> tr = Track(np.arange(2.0), np.stack([p, p + [0, 0.04, 0]]), np.stack([R, R]), np.zeros((2, 3)))
>>> page = render_misses_page({"standard": miss_causes(d, tr).to_dict()}, title="demo")
>>> "origin outside the scaffold (radially)" in page
True
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..diagnose import CAUSE_LABELS, CAUSES
from .downsample import MAX_BINS, category_runs
from .page import Figures, page_html
from .page import esc as _e

__all__ = ["CAUSE_COLOURS", "misses_table", "fig_miss_strip", "fig_miss_3d", "misses_section", "render_misses_page",
           "case_misses"]

#: Colour of each cause (Okabe-Ito; covered is a light grey).
CAUSE_COLOURS = {
    "covered": "#c9ced4",
    "origin_radial": "#E69F00",
    "origin_axial": "#F0E442",
    "attachment_outside": "#CC79A7",
    "rank_deficient": "#000000",
    "tension_min": "#0072B2",
    "tension_max": "#D55E00",
    "tension_min_max": "#009E73",
}


def misses_table(misses: Mapping[str, Mapping[str, Any]]) -> str:
    """HTML table: one row per cause that occurs, a count and % column per design.

    Parameters
    ----------
    misses : mapping label → MissReport.to_dict()
        E.g. ``{"standard": ..., "optimised": ...}``.
    """
    labels = list(misses)
    used = [c for c in CAUSES if c == "covered" or any(m["counts"].get(c, 0) for m in misses.values())]
    head = "".join(f'<th class="num">{_e(lab)} (n)</th><th class="num">{_e(lab)} (%)</th>' for lab in labels)
    rows = []
    for c in used:
        sw = f'<span style="display:inline-block;width:.8em;height:.8em;background:{CAUSE_COLOURS[c]};' \
             f'margin-right:.4em;border:1px solid #8885"></span>'
        cells = "".join(f'<td class="num" data-cause="{c}">{m["counts"].get(c, 0)}</td>'
                        f'<td class="num">{m["percent"].get(c, 0.0):.1f}</td>' for m in misses.values())
        rows.append(f"<tr><td>{sw}{_e(CAUSE_LABELS[c])}</td>{cells}</tr>")
    tot = "".join(f'<td class="num">{m["n_uncovered"]}</td>'
                  f'<td class="num">{100.0 * m["n_uncovered"] / max(m["n_samples"], 1):.1f}</td>' for m in misses.values())
    rows.append(f"<tr><td><b>uncovered, all causes</b></td>{tot}</tr>")
    return (f'<table class="misses"><caption>Why task samples are missed (each sample with its own load)</caption>'
            f"<thead><tr><th>cause</th>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>")


def fig_miss_strip(misses: Mapping[str, Mapping[str, Any]], max_bins: int = MAX_BINS):
    """Plotly figure (SVG, no WebGL): per design a strip along the recording's time (s), coloured by cause.

    Drawn from :func:`cyclopt.report.downsample.category_runs`: at most ``max_bins`` bins per design,
    each bin drawn in every cause that occurs in it (misses over covered), neighbouring bins of one
    cause merged; exact when a design has fewer samples than bins."""
    import plotly.graph_objects as go

    fig = go.Figure()
    shown = set()
    # covered first, so a miss is drawn over the covered samples of its bin
    for lab, m in misses.items():
        runs = category_runs(np.asarray(m["times_s"], float), np.asarray(m["codes"], int), max_bins)
        for ci, c in enumerate(CAUSES):
            segs = runs.get(ci)
            if not segs:
                continue
            xs: list[float | None] = []
            for a, b in segs:
                xs += [a, b, None]
            fig.add_trace(go.Scatter(x=xs, y=[lab if x is not None else None for x in xs], mode="lines",
                                     name=CAUSE_LABELS[c], legendgroup=c, showlegend=c not in shown,
                                     line=dict(color=CAUSE_COLOURS[c], width=18), connectgaps=False,
                                     hovertemplate=f"{lab}: {CAUSE_LABELS[c]}<br>t = %{{x:.2f}} s<extra></extra>"))
            shown.add(c)
    fig.update_layout(title="Covered and missed samples along the recording", xaxis_title="time (s)",
                      yaxis=dict(type="category", categoryorder="array", categoryarray=list(misses)[::-1]),
                      legend=dict(orientation="h", y=-0.35))
    return fig


def fig_miss_3d(misses: Mapping[str, Mapping[str, Any]]):
    """Plotly figure: the task's tip positions (mm) coloured by cause, one 3-D scene with a button per
    design (one WebGL context for the figure, not one per design)."""
    import plotly.graph_objects as go

    labels = list(misses)
    fig = go.Figure()
    groups = []
    for k, (lab, m) in enumerate(misses.items()):
        idx = np.asarray(m["view"]["index"], int)
        P = np.asarray(m["view"]["positions_m"], float).reshape(-1, 3) * 1e3
        codes = np.asarray(m["codes"], int)[idx]
        start = len(fig.data)
        for ci, c in enumerate(CAUSES):
            sel = codes == ci
            if not sel.any():
                continue
            fig.add_trace(go.Scatter3d(x=P[sel, 0], y=P[sel, 1], z=P[sel, 2], mode="markers",
                                       name=f"{CAUSE_LABELS[c]}", legendgroup=c, visible=(k == len(labels) - 1),
                                       marker=dict(size=2 if c == "covered" else 3, color=CAUSE_COLOURS[c],
                                                   opacity=0.35 if c == "covered" else 0.9)))
        groups.append((lab, start, len(fig.data)))
    n = len(fig.data)
    buttons = [dict(label=lab, method="update", args=[{"visible": [s <= t < e for t in range(n)]},
                                                      {"title.text": f"Task samples by cause: {lab}"}])
               for lab, s, e in groups]
    scene = dict(aspectmode="data", xaxis_title="x (mm)", yaxis_title="y (mm)", zaxis_title="z (mm)")
    fig.update_layout(scene=scene, title=dict(text=f"Task samples by cause: {labels[-1]}" if labels else "", x=0.01),
                      updatemenus=[dict(type="buttons", direction="right", x=1.0, y=1.0, xanchor="right", yanchor="bottom",
                                        buttons=buttons, active=len(buttons) - 1, showactive=True, bgcolor="#f4f6f8")]
                      if len(buttons) > 1 else [],
                      legend=dict(orientation="h", y=-0.05), margin=dict(l=0, r=0, t=70, b=0))
    return fig


def _binding_html(binding: Mapping[str, Any], show: int = 5) -> str:
    if not binding:
        return ""
    rows = []
    for e in binding["pairs"][:show]:
        rows.append(f'<tr><td>{e["pair"][0]}–{e["pair"][1]}{" (shared attachment)" if e["shared"] else ""}</td>'
                    f'<td class="num">{1e3 * e["distance_m"]:.3f}</td><td class="num">{1e3 * e["slack_m"]:+.3f}</td>'
                    f'<td class="num">{e["sample"]}</td><td class="num">{e["time_s"]:.2f}</td>'
                    f'<td>{"at the clearance" if e["binding"] else ""}</td></tr>')
    return (f'<table class="binding"><caption>Closest tendon pairs over the task (clearance '
            f'{1e3 * binding["clearance_m"]:g} mm, first {1e3 * binding["near_m"]:g} mm from a shared attachment '
            f'ignored); spacing rule slack {1e3 * binding["x_distance_slack_m"]:+.2f} mm</caption>'
            "<thead><tr><th>tendons</th><th>distance (mm)</th><th>slack (mm)</th><th>sample</th><th>time (s)</th>"
            f"<th></th></tr></thead><tbody>{''.join(rows)}</tbody></table>")


def misses_section(misses: Mapping[str, Mapping[str, Any]], figs, name: str) -> str:
    """The section's HTML for one case, its figures added to ``figs``.

    Parameters
    ----------
    misses : mapping label → MissReport.to_dict()
        ``{"standard": ..., "optimised": ...}`` (any labels; per_sample dicts).
    figs : cyclopt.report.page.Figures
        The report's figure collector (``figs.add(fig, name, height)`` → HTML).
    name : str
        Figure-name prefix, e.g. ``"case0"``.
    """
    if not misses:
        return ""
    out = ["<h4>Why samples are missed</h4>", misses_table(misses)]
    out.append(figs.add(fig_miss_strip(misses), f"{name}-miss-strip", height=150 + 60 * len(misses)))
    out.append(figs.add(fig_miss_3d(misses), f"{name}-miss-3d", height=460, css="plot3d"))
    last = list(misses)[-1]
    if misses[last].get("binding"):
        out.append(f"<p>Binding constraints of the {_e(last)} design:</p>" + _binding_html(misses[last]["binding"]))
    out.append('<p class="muted">Causes in the order the coverage test decides them: tool origin outside the scaffold, '
               'an attachment outside the wall, a rank-deficient structure matrix, else no tension distribution within '
               'the limits; for those, which limits bind in the distribution closest to feasible (the tension-margin '
               'LP). See docs/misses.md.</p>')
    return "".join(out)


def case_misses(i: int, case, figs) -> str:
    """The section for a report case, reading ``case.standard.misses`` / ``case.optimised.misses``
    when the results carry them ("" otherwise): the hook ``report/html.py`` calls."""
    misses = {lab: m for lab in ("standard", "optimised") if (m := getattr(case, lab).misses)}
    return misses_section(misses, figs, f"case{i}") if misses else ""


def render_misses_page(misses: Mapping[str, Mapping[str, Any]], *, title: str = "Miss causes") -> str:
    """A stand-alone, offline HTML page of :func:`misses_section` (plotly inlined)."""
    figs = Figures()
    body = misses_section(misses, figs, "m")
    return page_html(title, f'<main class="wrap"><h1>{_e(title)}</h1>{body}</main>', figs)
