"""The HTML report: ``report.html``, offline (no network request).

The page needs nothing but itself (``plotly_js_mode="inline"``, the default) or itself and a
``plotly.min.js`` beside it (``"file"``): the figure data (JSON in ``<script type="application/json">``
blocks, drawn when scrolled to by :data:`cyclopt.report.page.LOADER`), the styles (system fonts only)
and, when given, the static figures as data URIs, their SVGs linked relative to the page. Every text
taken from the results is HTML-escaped. The page shell (styles, loader, figure registry, escaping,
number formats) is :mod:`cyclopt.report.page`; the sections render what results.json holds.

Each number in a table cell carries ``data-field`` (its path in results.json,
e.g. ``cases[0].standard.task_coverage_pct``) and ``data-kind`` (how
:func:`fmt` formatted it), so that a test can compare the page with the file.

Examples
--------
>>> import tempfile
>>> from cyclopt.report.example import example_results
>>> path = write_report(example_results(0, cases=1, baseline=False, study=False), tempfile.mkdtemp())
>>> path.name
'report.html'
"""

from __future__ import annotations

import base64
import math
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .. import _json as strict_json
from .._atomic import atomic_write_text
from ..design import Design
from ..kinematics import attachment_points, home_pose, tool_pose_from_tip_pose
from ..rotations import matrix_from_quaternion
from .bimanual import bimanual_section
from .downsample import minmax
from .misses import case_misses
from .page import (FORMATS, MISSING, OPT_COLOUR, PLOTLY_FILE, SEED_COLOUR, STD_COLOUR, TENDON_COLOURS, Figures, fmt,
                   page_html, plotly_js)
from .page import esc as _e
from .page import num_cell as _num
from .schema import CaseResult, DesignResult, Results, validate_results
from .flags import case_flags_html, study_flags_html
from .seedclaims import seed_sections_html
from .shapes import cylinder_mesh

__all__ = ["write_report", "render_report", "fmt", "FORMATS"]

# ============================================================ figure building
def _arr(values, dtype=float) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=dtype) if dtype is float and values and not \
        isinstance(values[0], (list, tuple)) else np.array(
        [[np.nan if x is None else x for x in row] for row in values], dtype=dtype)


def _tip_pose(case: CaseResult, design: Design):
    task = case.task
    if task is not None and task.quaternions_wxyz is not None and task.n:
        k = case.view_sample if case.view_sample is not None else _central_sample(task.positions_m)
        p = np.asarray(task.positions_m[k], dtype=float)
        R = matrix_from_quaternion(np.asarray(task.quaternions_wxyz[k], dtype=float))
        return p, R, f"task sample {k}"
    p, R = home_pose(design)
    return p, R, "home pose"


def _central_sample(positions) -> int:
    P = np.asarray(positions, dtype=float)
    return int(np.argmin(np.linalg.norm(P - P.mean(0), axis=1)))


def _robot_traces(design: Design, p_tip, R_tip, label: str, visible: bool):
    """3-D traces (mm) of one design at one tip pose: scaffold, feeding points,
    tendons, attachment points and the overtube."""
    import plotly.graph_objects as go

    mm = 1e3
    x, y, z, i, j, k = cylinder_mesh(design.scaffold.radius, design.scaffold.length)
    traces = [go.Mesh3d(x=x * mm, y=y * mm, z=z * mm, i=i, j=j, k=k, color="#9aa7b4", opacity=0.12,
                        name=f"scaffold ({label})", hoverinfo="skip", showlegend=True, visible=visible,
                        flatshading=True, lighting=dict(ambient=0.9))]
    o, R_T = tool_pose_from_tip_pose(design.tool, p_tip[None], R_tip[None])
    a = attachment_points(design, o, R_T)[0]
    b = design.feeding_points
    d = R_T[0][:, 0]
    tool_pts: Any = [o[0]]  # a list of points, then an (k, 3) array in mm
    if design.tool.curved:
        tool_pts.append(o[0] + design.tool.bend_at * d)
    tool_pts.append(p_tip)
    tool_pts = np.array(tool_pts) * mm
    traces.append(go.Scatter3d(x=tool_pts[:, 0], y=tool_pts[:, 1], z=tool_pts[:, 2], mode="lines+markers",
                               line=dict(color="#2c3e50", width=9), marker=dict(size=[3] * (len(tool_pts) - 1) + [5],
                               color="#2c3e50"), name=f"overtube ({label})", visible=visible))
    for t in range(design.n_tendons):
        seg = np.array([a[t], b[t]]) * mm
        traces.append(go.Scatter3d(x=seg[:, 0], y=seg[:, 1], z=seg[:, 2], mode="lines",
                                   line=dict(color=TENDON_COLOURS[t % len(TENDON_COLOURS)], width=4),
                                   name=f"tendon {t + 1}", legendgroup=f"t{t}", visible=visible, showlegend=False,
                                   hovertemplate=f"tendon {t + 1}<extra></extra>"))
    traces.append(go.Scatter3d(x=b[:, 0] * mm, y=b[:, 1] * mm, z=b[:, 2] * mm, mode="markers+text",
                               text=[f"b{t + 1}" for t in range(design.n_tendons)], textposition="top center",
                               marker=dict(size=5, color=TENDON_COLOURS[: design.n_tendons], symbol="diamond"),
                               name=f"feeding points ({label})", visible=visible))
    traces.append(go.Scatter3d(x=a[:, 0] * mm, y=a[:, 1] * mm, z=a[:, 2] * mm, mode="markers",
                               marker=dict(size=4, color=TENDON_COLOURS[: design.n_tendons]),
                               name=f"attachments ({label})", visible=visible))
    return traces


def _fig_3d(case: CaseResult):
    import plotly.graph_objects as go

    mm = 1e3
    fig = go.Figure()
    groups = []
    for label, dr in (("standard", case.standard), ("optimised", case.optimised)):
        design = dr.to_design()
        p, R, where = _tip_pose(case, design)
        start = len(fig.data)
        for tr in _robot_traces(design, p, R, label, visible=(label == "optimised")):
            fig.add_trace(tr)
        if dr.workspace_points_m:
            W = np.asarray(dr.workspace_points_m) * mm
            fig.add_trace(go.Scatter3d(x=W[:, 0], y=W[:, 1], z=W[:, 2], mode="markers", visible=(label == "optimised"),
                                       marker=dict(size=2.5, color=OPT_COLOUR if label == "optimised" else STD_COLOUR,
                                                   opacity=0.35), name=f"workspace ({label})"))
        part = dr.export
        if part is not None and part.preview_vertices_m and part.preview_faces:
            V = np.asarray(part.preview_vertices_m) * mm
            F = np.asarray(part.preview_faces)
            fig.add_trace(go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1], k=F[:, 2], color="#9aa5b1",
                                    opacity=0.45, flatshading=True, name=f"printable part ({label})",
                                    showlegend=True, visible=(label == "optimised")))
        groups.append((label, start, len(fig.data), where))
    n_design = len(fig.data)
    if case.task is not None and case.task.n:
        P = np.asarray(case.task.positions_m) * mm
        fig.add_trace(go.Scatter3d(x=P[:, 0], y=P[:, 1], z=P[:, 2], mode="lines", line=dict(color="#c0392b", width=3),
                                   name="task trajectory"))
    n_all = len(fig.data)
    buttons = []
    for label, s, e, where in groups:
        vis = [s <= t < e for t in range(n_design)] + [True] * (n_all - n_design)
        buttons.append(dict(label=f"{label} ({where})", method="update", args=[{"visible": vis}]))
    fig.update_layout(
        updatemenus=[dict(type="buttons", direction="right", x=0.0, y=1.08, xanchor="left", buttons=buttons, active=1,
                          showactive=True, bgcolor="#f4f6f8")],
        scene=dict(aspectmode="data", xaxis_title="x (mm)", yaxis_title="y (mm)", zaxis_title="z (mm)",
                   camera=dict(eye=dict(x=-1.4, y=-1.6, z=0.9), up=dict(x=0, y=0, z=1))),
        legend=dict(itemsizing="constant", orientation="h", y=-0.02, font=dict(size=11)),
        margin=dict(l=0, r=0, t=40, b=0),
    )
    return fig


def _circle(radius_mm: float):
    phi = np.linspace(0, 2 * np.pi, 121)
    return radius_mm * np.cos(phi), radius_mm * np.sin(phi)


def _fig_cross_sections(case: CaseResult):
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    mm = 1e3
    pairs = [(lab, dr, dr.cross_section) for lab, dr in (("standard", case.standard), ("optimised", case.optimised))
             if dr.cross_section]
    titles = [f"{lab}: {fmt(dr.area_cm2, 'cm2')} cm² ({_e(cs.kind)})" for lab, dr, cs in pairs]
    fig = make_subplots(rows=1, cols=len(pairs), subplot_titles=titles, horizontal_spacing=0.08)
    for c, (lab, dr, cs) in enumerate(pairs, start=1):
        colour = OPT_COLOUR if lab == "optimised" else STD_COLOUR
        fig.add_trace(go.Heatmap(x=np.asarray(cs.y_m) * mm, y=np.asarray(cs.z_m) * mm,
                                 z=np.asarray(cs.mask, dtype=float), zmin=0, zmax=1, showscale=False,
                                 colorscale=[[0, "rgba(255,255,255,0)"], [1, colour]], opacity=0.55,
                                 hovertemplate="y %{x:.1f} mm, z %{y:.1f} mm<extra></extra>", name=lab), 1, c)
        r = dr.to_design().scaffold.radius * mm
        cy, cz = _circle(r)
        fig.add_trace(go.Scatter(x=cy, y=cz, mode="lines", line=dict(color="#555", width=1.5), name="scaffold wall",
                                 showlegend=(c == 1), legendgroup="wall"), 1, c)
        if case.task is not None and case.task.n:
            P = np.asarray(case.task.positions_m) * mm
            fig.add_trace(go.Scatter(x=P[:, 1], y=P[:, 2], mode="markers", marker=dict(size=4, color="#c0392b"),
                                     name="task samples (projected)", showlegend=(c == 1), legendgroup="task"), 1, c)
        fig.update_xaxes(title_text="y (mm)", row=1, col=c, constrain="domain")
        fig.update_yaxes(title_text="z (mm)", row=1, col=c, scaleanchor=f"x{'' if c == 1 else c}", scaleratio=1)
    x_c = pairs[0][2].x_m * mm if pairs else 0.0
    fig.update_layout(title=dict(text=f"Cross-sections in the task plane x = {x_c:.1f} mm", x=0.01),
                      legend=dict(orientation="h", y=-0.18))
    return fig


def _sample_axis(case: CaseResult):
    if case.task is not None and case.task.times_s is not None:
        return np.asarray(case.task.times_s), "time (s)"
    n = case.task.n if case.task is not None else 0
    return np.arange(n), "task sample"


def _fig_tensions(case: CaseResult):
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    t_axis, t_label = _sample_axis(case)
    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.07, row_heights=[0.38, 0.38, 0.24],
                        subplot_titles=["standard: tendon tensions", "optimised: tendon tensions", "tension margin"])
    for row, (lab, dr) in enumerate((("standard", case.standard), ("optimised", case.optimised)), start=1):
        d = dr.to_design()
        if dr.tensions_n is not None:
            T = _arr(dr.tensions_n)
            for i in range(T.shape[1]):
                tx, ty = minmax(t_axis, T[:, i])
                fig.add_trace(go.Scatter(x=tx, y=ty, mode="lines", name=f"tendon {i + 1}",
                                         line=dict(color=TENDON_COLOURS[i % len(TENDON_COLOURS)], width=1.6),
                                         legendgroup=f"t{i}", showlegend=(row == 1), connectgaps=False), row, 1)
        for lim, txt in ((d.tension.min, "t_min"), (d.tension.max, "t_max")):
            fig.add_hline(y=lim, line=dict(color=SEED_COLOUR, dash="dash", width=1), row=row, col=1,
                          annotation_text=f"{txt} = {lim:g} N", annotation_position="top right",
                          annotation_font=dict(size=10, color=SEED_COLOUR))
        fig.update_yaxes(title_text="tension (N)", row=row, col=1, range=[0, d.tension.max * 1.1])
        if dr.margin_n is not None:
            mx, my = minmax(t_axis, _arr(dr.margin_n))
            fig.add_trace(go.Scatter(x=mx, y=my, mode="lines", name=f"margin ({lab})",
                                     line=dict(color=OPT_COLOUR if lab == "optimised" else STD_COLOUR, width=1.6)), 3, 1)
    fig.add_hline(y=0, line=dict(color="#333", width=1), row=3, col=1)
    fig.update_yaxes(title_text="margin (N)", row=3, col=1)
    fig.update_xaxes(title_text=t_label, row=3, col=1)
    fig.update_layout(title=dict(text="Tension in each tendon along the task (gaps: infeasible samples)", x=0.01))
    return fig


def _fig_loads(case: CaseResult):
    import plotly.graph_objects as go

    t_axis, t_label = _sample_axis(case)
    assert case.task is not None  # drawn only for a case with a task (see _case_section)
    F = np.asarray(case.task.forces_n, dtype=float)
    fig = go.Figure()
    for i, (c, col) in enumerate(zip("xyz", ["#0072B2", "#009E73", "#D55E00"])):
        fx, fy = minmax(t_axis, F[:, i])
        fig.add_trace(go.Scatter(x=fx, y=fy, mode="lines", name=f"f_{c}", line=dict(color=col, width=1.5)))
    nx, ny = minmax(t_axis, np.linalg.norm(F, axis=1))
    fig.add_trace(go.Scatter(x=nx, y=ny, mode="lines", name="|f|", line=dict(color="#333", width=2, dash="dot")))
    load = f" — {_e(case.task.load)}" if case.task.load else ""
    fig.update_layout(title=dict(text=f"Tip load in S{load}", x=0.01), xaxis_title=t_label, yaxis_title="force (N)",
                      legend=dict(orientation="h", y=-0.25))
    return fig


def _fig_convergence(dr: DesignResult):
    import plotly.graph_objects as go

    h = dr.history
    assert h is not None  # drawn only with a history (see _case_section)
    fig = go.Figure(go.Scatter(x=h.nfev, y=h.best_f, mode="lines", line=dict(shape="hv", color="#9aa7b4", width=1.5),
                               showlegend=False, hoverinfo="skip"))
    palette = ["#1f6fb2", "#E69F00", "#009E73", "#CC79A7", "#D55E00"]
    for s_i, stage in enumerate(dict.fromkeys(h.stage)):
        idx = [k for k, s in enumerate(h.stage) if s == stage]
        fig.add_trace(go.Scatter(x=[h.nfev[k] for k in idx], y=[h.best_f[k] for k in idx], mode="markers", name=stage,
                                 marker=dict(size=6, color=palette[s_i % len(palette)]),
                                 hovertemplate="%{x} evaluations: %{y:.4g}<extra>" + _e(stage) + "</extra>"))
    fig.update_layout(title=dict(text="Optimiser convergence (best so far)", x=0.01), xaxis_title="evaluations",
                      yaxis_title=_e(h.objective), legend=dict(orientation="h", y=-0.25))
    return fig


def _fig_grid(dr: DesignResult):
    import plotly.graph_objects as go

    g = dr.grid
    assert g is not None  # drawn only with a grid (see _case_section)
    mm = 1e3
    C = _arr(g.coverage_pct)
    fig = go.Figure(go.Heatmap(x=np.asarray(g.l_entry_m) * mm, y=np.asarray(g.l_att_m) * mm, z=C, colorscale="Blues",
                               colorbar=dict(title="%"), zmin=0, zmax=100,
                               hovertemplate="L_entry %{x:.1f} mm, L_att %{y:.1f} mm: %{z:.1f} %<extra></extra>"))
    if g.best is not None:
        fig.add_trace(go.Scatter(x=[g.l_entry_m[g.best[1]] * mm], y=[g.l_att_m[g.best[0]] * mm], mode="markers",
                                 marker=dict(symbol="star", size=14, color="#c0392b", line=dict(color="white", width=1)),
                                 name="fitted"))
    fig.update_layout(title=dict(text="Standard fit: task coverage over L_att × L_entry", x=0.01),
                      xaxis_title="L_entry (mm)", yaxis_title="L_att (mm)", showlegend=False)
    return fig


def _fig_summary(res: Results):
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    labels = [f"{c.instrument}<br>{c.case}" for c in res.cases]
    fig = make_subplots(rows=1, cols=2, subplot_titles=["task-space reached (%)", "workspace area (cm²)"])
    for col, attr, seed in ((1, "task_coverage_pct", "seed_coverage_pct"), (2, "area_cm2", "seed_area_cm2")):
        for lab, colour in (("standard", STD_COLOUR), ("optimised", OPT_COLOUR)):
            fig.add_trace(go.Bar(x=labels, y=[getattr(getattr(c, lab), attr) for c in res.cases], name=lab, offsetgroup=lab,
                                 marker_color=colour, showlegend=(col == 1), legendgroup=lab), 1, col)
            seeds = [getattr(getattr(c, lab), seed) for c in res.cases]
            if any(v is not None for v in seeds):
                fig.add_trace(go.Scatter(x=labels, y=seeds, mode="markers", name=f"seed, {lab}", legendgroup=f"s{lab}",
                                         marker=dict(symbol="line-ew-open" if lab == "standard" else "diamond-open",
                                                     size=14, color=SEED_COLOUR, line=dict(width=2)),
                                         showlegend=(col == 1), offsetgroup=lab), 1, col)
    fig.update_layout(barmode="group", scattermode="group", legend=dict(orientation="h", y=-0.3))
    return fig


def _fig_baseline(res: Results):
    import plotly.graph_objects as go

    b = res.baseline
    assert b is not None  # drawn only with a baseline (see render)
    fig = go.Figure()
    fig.add_trace(go.Bar(x=["standard", "optimised"], y=[b.standard.dexterous_volume_cm3, b.optimised.dexterous_volume_cm3],
                         name="ours", marker_color=[STD_COLOUR, OPT_COLOUR], text=[fmt(b.standard.dexterous_volume_cm3, "cm3"),
                         fmt(b.optimised.dexterous_volume_cm3, "cm3")], textposition="outside"))
    fig.add_trace(go.Bar(x=["standard", "optimised"], y=[b.seed_standard_volume_cm3, b.seed_optimised_volume_cm3],
                         name="seed", marker_color="rgba(192,57,43,0.25)", marker_line=dict(color=SEED_COLOUR, width=1.5),
                         text=[fmt(b.seed_standard_volume_cm3, "cm3"), fmt(b.seed_optimised_volume_cm3, "cm3")],
                         textposition="outside"))
    fig.update_layout(barmode="group", title=dict(text="Dexterous workspace volume (cm³)", x=0.01),
                      yaxis_title="volume (cm³)", legend=dict(orientation="h", y=-0.2))
    return fig


def _fig_study(entries, recordings):
    import plotly.graph_objects as go

    fig = go.Figure()
    names = [r.name for r in recordings]
    palette = [STD_COLOUR, OPT_COLOUR, "#009E73", "#E69F00", "#CC79A7"]
    for k, e in enumerate(entries):
        fig.add_trace(go.Bar(x=names, y=e.coverage_pct, name=f"{e.method}, in-sample", offsetgroup=str(k),
                             marker_color=palette[k % len(palette)]))
        if e.heldout_coverage_pct is not None:
            fig.add_trace(go.Scatter(x=names, y=e.heldout_coverage_pct, mode="markers", name=f"{e.method}, held out",
                                     offsetgroup=str(k),
                                     marker=dict(symbol="diamond", size=11, color=palette[k % len(palette)],
                                                 line=dict(color="#222", width=1))))
    fig.update_layout(barmode="group", scattermode="group", yaxis_title="task-space reached (%)", yaxis_range=[0, 105],
                      title=dict(text="Coverage per recording (bars: in-sample; diamonds: held out)", x=0.01),
                      legend=dict(orientation="h", y=-0.25))
    return fig


# ================================================================== tables
def _table_cases(res: Results, attr: str, seed_attr: str, kind: str, caption: str) -> str:
    head = (
        "<thead><tr><th rowspan=2>Instrument</th><th rowspan=2>Case</th>"
        "<th colspan=2>Standard</th><th colspan=2>Optimised</th></tr>"
        "<tr><th>ours</th><th class=seedh>seed</th><th>ours</th><th class=seedh>seed</th></tr></thead>"
    )
    rows = []
    for i, c in enumerate(res.cases):
        f = f"cases[{i}]"
        better = getattr(c.optimised, attr) >= getattr(c.standard, attr)
        rows.append(
            f"<tr><td>{_e(c.instrument)}</td><td>{_e(c.case)}</td>"
            + _num(getattr(c.standard, attr), kind, f"{f}.standard.{attr}")
            + _num(getattr(c.standard, seed_attr), kind, f"{f}.standard.{seed_attr}", "seed")
            + _num(getattr(c.optimised, attr), kind, f"{f}.optimised.{attr}", "best" if better else "")
            + _num(getattr(c.optimised, seed_attr), kind, f"{f}.optimised.{seed_attr}", "seed")
            + "</tr>"
        )
    return f'<table class="data" data-table="{_e(attr)}"><caption>{caption}</caption>{head}<tbody>{"".join(rows)}</tbody></table>'


def _table_seed_spread(res: Results) -> str:
    """Per case: the default pipeline's coverage at several optimiser seeds (bench/spread.py), stored."""
    rows = []
    for i, c in enumerate(res.cases):
        sp = c.seed_spread
        if not sp:
            continue
        rows.append(f"<tr><td>{_e(c.instrument)}</td><td>{_e(c.case)}</td>"
                    + _num(c.optimised.task_coverage_pct, "pct", f"cases[{i}].optimised.task_coverage_pct")
                    + _num(sp["median_pct"], "pct", f"cases[{i}].seed_spread.median_pct")
                    + f"<td>{sp['min_pct']:.1f}–{sp['max_pct']:.1f}</td><td>{sp['range_pp']:.1f}</td>"
                    + f"<td>{_e(', '.join(f'{v:.1f}' for v in sp['coverage_pct']))}</td></tr>")
    if not rows:
        return ""
    src = next(c.seed_spread for c in res.cases if c.seed_spread)["source"]
    return ('<h3 id="seed-spread">Seed to seed</h3><p>The default pipeline at several optimiser seeds, same task and '
            f'budget (stored: <code>{_e(src)}</code>; not run by this run; synthetic task): % of the full task '
            'reached.</p><table class="data"><thead><tr><th>Instrument</th><th>Case</th><th>this run %</th>'
            '<th>median %</th><th>min–max %</th><th>range, pts</th><th>per seed %</th></tr></thead><tbody>'
            + "".join(rows) + "</tbody></table>")


def _table_best_known(res: Results) -> str:
    """This run's optimised designs next to the best known (bench/bestknown), with the gap."""
    rows = []
    for i, c in enumerate(res.cases):
        bk = c.best_known
        if not bk:
            continue
        gap = bk["coverage_pct"] - c.optimised.task_coverage_pct
        rows.append(f"<tr><td>{_e(c.instrument)}</td><td>{_e(c.case)}</td>"
                    + _num(c.optimised.task_coverage_pct, "pct", f"cases[{i}].optimised.task_coverage_pct")
                    + _num(bk["coverage_pct"], "pct", f"cases[{i}].best_known.coverage_pct")
                    + f"<td>{gap:+.1f}</td><td>{_e(bk.get('method', ''))}, {_e(bk.get('evaluations_used', ''))} "
                      f"evaluations</td><td><code>{_e(bk.get('command', ''))}</code></td></tr>")
    if not rows:
        return ""
    return ('<h3 id="best-known">Best known vs this run</h3><p>Is there a better design? The best design of the long '
            'multi-method searches stored in <code>bench/bestknown/</code>, on the same objective and task-space '
            '(synthetic); gap = best known − this run, in percentage points (negative: this run found better).</p>'
            '<table class="data"><thead><tr><th>Instrument</th><th>Case</th><th>this run %</th><th>best known %</th>'
            '<th>gap, pts</th><th>found by</th><th>command</th></tr></thead><tbody>' + "".join(rows) + "</tbody></table>")


def _table_reduced_check(res: Results) -> str:
    """Per case: the optimised design's coverage as its objective predicted it and as the full task gives it."""
    rows = []
    entries = [("baseline", "", "baseline.reduced_check", res.baseline.reduced_check)] if res.baseline else []
    entries += [(c.instrument, c.case, f"cases[{i}].reduced_check", c.reduced_check) for i, c in enumerate(res.cases)]
    for inst, case, f, rc in entries:
        if rc is None:
            continue
        rows.append(f"<tr><td>{_e(inst)}</td><td>{_e(case)}</td>"
                    + _num(rc.predicted_coverage_pct, "pct", f"{f}.predicted_coverage_pct")
                    + _num(rc.full_coverage_pct, "pct", f"{f}.full_coverage_pct")
                    + f'<td class="num" data-field="{_e(f)}.gap_points">{rc.gap_points:+.2f}</td>'
                    + f"<td>{rc.kept_samples} of {rc.full_samples}</td><td>{rc.rounds}</td>"
                    + f"<td>{'yes' if rc.holds else 'no'}</td></tr>")
    if not rows:
        return ""
    b = next(rc for *_, rc in entries if rc is not None).bound_points
    return ('<h3 id="reduced-check">Reduced task vs full task</h3><p>The optimiser scores designs on a reduced '
            'task (each kept sample weighted by the full-task samples it stands for; verification rounds grow it '
            'and, where it is still off, a last round runs on the full task: docs/objective.md). Predicted: the '
            'coverage the objective the design was optimised on gave it; full: its coverage of the full task; '
            f'gap = full − predicted, percentage points (bound ±{b:g}).</p>'
            '<table class="data"><thead><tr><th>Instrument</th><th>Case</th><th>predicted %</th><th>full %</th>'
            '<th>gap, pts</th><th>samples</th><th>rounds</th><th>within bound</th></tr></thead><tbody>'
            + "".join(rows) + "</tbody></table>")


def _table_what_it_takes(res: Results) -> str:
    """Per case: the smallest change found that reaches the target, and every lever's coverage."""
    found = [(c, c.what_it_takes) for c in res.cases if c.what_it_takes]
    if not found:
        return ""
    w = found[0][1]
    levers = [r["lever"] for r in w["levers"]]
    head = "".join(f"<th>{_e(lv)}</th>" for lv in levers)
    rows = []
    for c, t in found:
        cov = {r["lever"]: r["coverage_pct"] for r in t["levers"]}
        cells = "".join(f"<td>{cov[lv]:.1f}</td>" if lv in cov else "<td>—</td>" for lv in levers)
        rows.append(f"<tr><td>{_e(c.instrument)}</td><td>{_e(c.case)}</td><td><b>{_e(t['answer'])}</b></td>{cells}</tr>")
    return (f'<h3 id="what-it-takes">What it takes to reach {w["target_pct"]:g} % of the task</h3>'
            f'<p>Each lever of <code>cyclopt explore</code> (more tendons, the scaffold radius free up to the bowel\'s, '
            f'a longer tool-length range, per-tendon feeding, one attachment point per triad, a looser clearance) '
            f'optimised with the case study\'s pipeline at {w["evals_per_lever"]} evaluations × {w["seeds"]} '
            f'start{"s" if w["seeds"] != 1 else ""} per lever ({_e(w["method"])}), next to the unchanged problem at '
            f'the same budget ("none"); % of the task reached. A small search: the spread between seeds is several '
            f'points (docs/misses.md). Stored in <code>bench/explore-results/</code>; '
            f'the task-space is synthetic.</p><table class="data"><thead><tr><th>Instrument</th><th>Case</th>'
            f'<th>answer</th>{head}</tr></thead><tbody>' + "".join(rows) + "</tbody></table>")


def _design_rows(designs: list[tuple[str, Design]], fields: list[str]) -> str:
    """A design-parameter table: one column group per design, people's units."""
    head = "<tr><th>Parameter</th>" + "".join(f"<th>{_e(lab)}</th>" for lab, _ in designs) + "</tr>"
    rows = []

    def row(name, unit, kind, getter, key):
        # a value not applicable to a design (bend angles of a straight tool) shows '—' and names no field
        cells = "".join(_num(getter(d), kind, f"{fields[k]}.{key}" if fields[k] and getter(d) is not None else None)
                        for k, (_, d) in enumerate(designs))
        rows.append(f"<tr><th class=param>{name} <span class=unit>({unit})</span></th>{cells}</tr>")

    row("scaffold radius R<sub>s</sub>", "mm", "mm", lambda d: d.scaffold.radius, "design.scaffold.radius")
    row("scaffold length L<sub>s</sub>", "mm", "mm", lambda d: d.scaffold.length, "design.scaffold.length")
    row("tool length L<sub>tool</sub>", "mm", "mm", lambda d: d.tool.length, "design.tool.length")
    row("bend at a<sub>L</sub>", "mm", "mm", lambda d: d.tool.bend_at, "design.tool.bend_at")
    row("bend ξ<sub>y</sub>", "°", "deg", lambda d: d.tool.bend_y if d.tool.curved else None, "design.tool.bend_y")
    row("bend ξ<sub>z</sub>", "°", "deg", lambda d: d.tool.bend_z if d.tool.curved else None, "design.tool.bend_z")
    row("tension limits t<sub>min</sub>", "N", "n", lambda d: d.tension.min, "design.tension.min")
    row("tension limits t<sub>max</sub>", "N", "n", lambda d: d.tension.max, "design.tension.max")
    top = f'<table class="data design"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'
    # tendons: one row per tendon, θ / x / p per design
    n = max(d.n_tendons for _, d in designs)
    head2 = ("<tr><th rowspan=2>Tendon</th>" + "".join(f"<th colspan=3>{_e(lab)}</th>" for lab, _ in designs)
             + "</tr><tr>" + "<th>θ<sub>i</sub> (°)</th><th>x<sub>i</sub> (mm)</th><th>p<sub>i</sub> (mm)</th>" * len(designs)
             + "</tr>")
    trows = []
    for t in range(n):
        sw = f'<span class=sw style="background:{TENDON_COLOURS[t % len(TENDON_COLOURS)]}"></span>'
        cells = ""
        for k, (_, d) in enumerate(designs):
            for kind, attr in (("deg", "theta"), ("mm", "feed_x"), ("mm", "attach")):
                ok = t < d.n_tendons
                cells += _num(getattr(d.tendons[t], attr) if ok else None, kind,
                              f"{fields[k]}.design.tendons[{t}].{attr}" if fields[k] and ok else None,
                              "first" if attr == "theta" and k else "")
        trows.append(f"<tr><th class=param>{sw}{t + 1}</th>{cells}</tr>")
    return top + (f'<table class="data design tendons"><caption>Tendons: feeding angle θ<sub>i</sub>, feeding point '
                  f'x<sub>i</sub>, attachment p<sub>i</sub></caption><thead>{head2}</thead><tbody>{"".join(trows)}'
                  '</tbody></table>')



# ================================================================== sections
def _kpi(title: str, a, b, kind: str, unit: str, field_a: str, field_b: str) -> str:
    return (f'<div class="kpi"><div class="k">{_e(title)}</div><div class="v">'
            f'<span data-field="{_e(field_a)}" data-kind="{kind}">{_e(fmt(a, kind))}</span><span class="arrow">→</span>'
            f'<span data-field="{_e(field_b)}" data-kind="{kind}">{_e(fmt(b, kind))}</span> '
            f'<span class="unit">{unit}</span></div></div>')


def _case_section(i: int, case: CaseResult, figs: Figures, link=lambda p: p) -> str:
    """One case's section; ``link`` turns a results-relative path into the page's href."""
    f = f"cases[{i}]"
    out = [f'<section class="case" id="case-{i}"><h3>{_e(case.instrument.capitalize())} instrument · {_e(case.case)} bowel '
           f'<span class="muted">(diameter {_e(fmt(case.bowel_diameter_m, "mm"))} mm)</span></h3>']
    if case.task is not None and case.task.load:
        n_tot = case.task.n_samples_total
        extra = f"; {n_tot} samples in the task, {case.task.n} shown" if n_tot and n_tot != case.task.n else \
            f"; {case.task.n} task samples"
        out.append(f'<p class="muted">Load: {_e(case.task.load)}{_e(extra)}.</p>')
    out.append('<div class="kpis">')
    out.append(_kpi("task-space reached", case.standard.task_coverage_pct, case.optimised.task_coverage_pct, "pct", "%",
                    f"{f}.standard.task_coverage_pct", f"{f}.optimised.task_coverage_pct"))
    out.append(_kpi("workspace area", case.standard.area_cm2, case.optimised.area_cm2, "cm2", "cm²",
                    f"{f}.standard.area_cm2", f"{f}.optimised.area_cm2"))
    if case.standard.dexterous_volume_cm3 is not None or case.optimised.dexterous_volume_cm3 is not None:
        out.append(_kpi("dexterous volume", case.standard.dexterous_volume_cm3, case.optimised.dexterous_volume_cm3, "cm3",
                        "cm³", f"{f}.standard.dexterous_volume_cm3", f"{f}.optimised.dexterous_volume_cm3"))
    out.append('</div><p class="muted" style="margin-top:0">Each box: standard → optimised.</p>')
    part = case.optimised.export
    if part is not None:
        names = {"3mf": "part (3MF)", "stl": "part (STL)", "sheet_html": "design sheet", "picture": "picture",
                 "holes_csv": "hole table"}
        links = " · ".join(f'<a href="{_e(link(part.files[k]))}">{_e(v)}</a>' for k, v in names.items() if k in part.files)
        plans = " · ".join(f'<a href="{_e(link(v))}">attachment plan ({_e(k.split(":", 1)[1])})</a>'
                           for k, v in part.files.items() if k.startswith("plan_svg:"))
        broken = (f' <span class="warn">Breaks {len(part.violations)} printing rule(s): '
                  f'{_e("; ".join(part.violations))}</span>') if part.violations else " Passes every printing rule."
        if part.written:
            out.append(f'<p><b>Printable part of the optimised design</b> (cyclopt export, mm): {links}'
                       f'{" · " + plans if plans else ""}.{broken}</p>')
        else:
            out.append(f'<p><b>No part written for the optimised design</b>: it cannot be made as designed.{broken} '
                       f'(<code>export_violations = true</code> writes it anyway.)</p>')
    out.append('<div class="grid2"><div>')
    out.append('<h4>3-D view at a task pose</h4>')
    out.append(figs.add(_fig_3d(case), f"case{i}-3d", height=520, css="plot3d"))
    out.append('<p class="muted">Drag to rotate, scroll to zoom. Scaffold (grey), feeding points b<sub>i</sub>, tendons, '
               'overtube (dark) at the task pose, task trajectory (red) and workspace samples.</p></div><div>')
    out.append('<h4>Design parameters</h4>')
    out.append(_design_rows([("standard", case.standard.to_design()), ("optimised", case.optimised.to_design())],
                            [f"{f}.standard", f"{f}.optimised"]))
    out.append("</div></div>")
    if case.standard.cross_section or case.optimised.cross_section:
        out.append(figs.add(_fig_cross_sections(case), f"case{i}-cross-sections", height=430))
    if case.task is not None and (case.standard.tensions_n is not None or case.optimised.tensions_n is not None):
        out.append(figs.add(_fig_tensions(case), f"case{i}-tensions", height=620))
    out.append('<div class="grid2">')
    if case.task is not None and case.task.forces_n is not None:
        out.append("<div>" + figs.add(_fig_loads(case), f"case{i}-loads", height=340) + "</div>")
    if case.optimised.history is not None:
        out.append("<div>" + figs.add(_fig_convergence(case.optimised), f"case{i}-convergence", height=340) + "</div>")
    if case.standard.grid is not None:
        out.append("<div>" + figs.add(_fig_grid(case.standard), f"case{i}-standard-grid", height=340) + "</div>")
    out.append("</div>" + case_misses(i, case, figs) + "</section>")  # miss causes, when the results carry them
    return "".join(out)


def _baseline_section(res: Results, figs: Figures) -> str:
    b = res.baseline
    assert b is not None  # written only with a baseline (see render)
    rng = f" (every orientation within ±{b.orientation_range_deg:g}° yaw and pitch)" \
        if b.orientation_range_deg is not None else ""
    rows = (
        "<tr><td>standard</td>" + _num(b.standard.dexterous_volume_cm3, "cm3", "baseline.standard.dexterous_volume_cm3")
        + _num(b.seed_standard_volume_cm3, "cm3", "baseline.seed_standard_volume_cm3", "seed")
        + _num(b.standard.task_coverage_pct, "pct", "baseline.standard.task_coverage_pct") + "</tr>"
        + "<tr><td>optimised</td>" + _num(b.optimised.dexterous_volume_cm3, "cm3", "baseline.optimised.dexterous_volume_cm3")
        + _num(b.seed_optimised_volume_cm3, "cm3", "baseline.seed_optimised_volume_cm3", "seed")
        + _num(b.optimised.task_coverage_pct, "pct", "baseline.optimised.task_coverage_pct") + "</tr>"
        + "<tr><td>optimised / standard</td>" + _num(b.ratio if math.isfinite(b.ratio) else None, "ratio")
        + _num(b.seed_ratio, "ratio", None, "seed") + "<td></td></tr>"
    )
    table = ('<table class="data" data-table="baseline"><caption>Dexterous workspace volume' + _e(rng) + '</caption>'
             '<thead><tr><th>Design</th><th>ours (cm³)</th><th class=seedh>seed (cm³)</th><th>task reached (%)</th></tr>'
             f'</thead><tbody>{rows}</tbody></table>')
    design = _design_rows([("standard", b.standard.to_design()), ("optimised", b.optimised.to_design())],
                          ["baseline.standard", "baseline.optimised"])
    own = ('<p class="note">This study changes the seed\'s set-up (' + _e("; ".join(b.differs_from_seed))
           + '): the baseline is its own, and the seed\'s numbers are not shown beside it.</p>') \
        if b.differs_from_seed else ""
    return (
        ('<h2 id="baseline">Baseline comparison (seed §II-C)</h2>' if not b.differs_from_seed else
         '<h2 id="baseline">Baseline (this study\'s own set-up)</h2>') + own +
        '<p>The mock-up simple task placed conveniently for the standard configuration; the standard configuration '
        '(fitted by its L<sub>att</sub> × L<sub>entry</sub> grid search) against the optimised design under the same '
        'size constraints. Both must reach the whole task-space.</p>'
        f'<div class="grid2"><div>{table}{figs.add(_fig_baseline(res), "baseline-volumes", height=360)}</div>'
        f'<div><h4>Design parameters</h4>{design}</div></div>'
    )


def _study_section(res: Results, figs: Figures) -> str:
    st = res.study
    assert st is not None  # written only with a study (see render)
    out = ['<h2 id="study">Many recordings: generalisation across surgeons and repeats</h2>',
           '<p>In-sample coverage per recording and leave-one-recording-out coverage (fold k: the design fitted to all '
           'recordings but k, scored on k). The held-out numbers say whether a design will work for the next patient.</p>']
    groups: dict[tuple[str, str], list[tuple[int, Any]]] = {}
    for k, e in enumerate(st.entries):
        groups.setdefault((e.instrument, e.case), []).append((k, e))
    for (inst, case), items in groups.items():
        out.append(f"<h3>{_e(inst.capitalize())} instrument · {_e(case)}</h3>")
        head = "<tr><th>Recording</th>" + "".join(
            f"<th>{_e(e.method)}<br><span class=unit>in-sample</span></th>"
            f"<th>{_e(e.method)}<br><span class=unit>held out</span></th>"
            for _, e in items) + "</tr>"
        rows = []
        for r_i, rec in enumerate(st.recordings):
            cells = "".join(
                _num(e.coverage_pct[r_i], "pct", f"study.entries[{k}].coverage_pct[{r_i}]")
                + _num(e.heldout_coverage_pct[r_i] if e.heldout_coverage_pct is not None else None, "pct",
                       f"study.entries[{k}].heldout_coverage_pct[{r_i}]" if e.heldout_coverage_pct is not None else None)
                for k, e in items)
            rows.append(f"<tr><td>{_e(rec.name)}</td>{cells}</tr>")
        for label, fn in (("mean", np.mean), ("worst", np.min)):
            cells = "".join(
                _num(float(fn(e.coverage_pct)) if e.coverage_pct else None, "pct")
                + _num(float(fn(e.heldout_coverage_pct)) if e.heldout_coverage_pct else None, "pct")
                for _, e in items)
            rows.append(f'<tr class="first"><th class=param>{label}</th>{cells}</tr>')
        out.append(f'<div class="grid2"><div><table class="data" data-table="study"><caption>Task-space reached (%)</caption>'
                   f'<thead>{head}</thead><tbody>{"".join(rows)}</tbody></table></div>')
        fig = figs.add(_fig_study([e for _, e in items], st.recordings), f"study-{inst}-{case}", 360)
        out.append("<div>" + fig + "</div></div>")
        out.append(study_flags_html([e for _, e in items], st.recordings))
        out.append("<h4>Designs side by side</h4>")
        out.append(_design_rows([(e.method, e.to_design()) for _, e in items], [f"study.entries[{k}]" for k, _ in items]))
    return "".join(out)


def _task_summary(res: Results) -> str:
    """A paragraph on the full task-space: samples per instrument and its impossible poses."""
    ts = res.meta.task_summary
    if not ts:
        return ""
    n = ", ".join(f"{_e(k)} {v}" for k, v in ts.get("samples", {}).items())
    imp = ts.get("impossible_poses") or {}
    if len(imp.get("hands", [])) < 2:
        tail = "one instrument: no impossible pose to count."
    else:
        share = imp.get("share")
        pct = f" ({100 * share:.1f} %)" if share is not None else ""
        where = (f" at {imp['worst_time_s']:.2f} s" if imp.get("worst_time_s") is not None else "")
        gap = (f"; closest approach {1e3 * imp['min_gap_m']:+.2f} mm from touching{where}"
               if imp.get("min_gap_m") is not None else "")
        tail = (f'impossible poses: <b data-field="meta.task_summary.impossible_poses.n_impossible">'
                f'{imp["n_impossible"]}</b> of {imp["n_synchronised"]} synchronised samples{pct} have the recorded '
                f'instruments closer than their radii allow (tip back to the scaffold\'s distal plane){gap}.'
                + (" No design can meet those samples with both hands." if imp["n_impossible"] else ""))
    return f'<p class="task-summary">Task-space samples: {n}; {tail}</p>'


def _provenance(res: Results) -> str:
    m = res.meta
    rows: list[tuple[str, Any]] = [("cyclopt", m.cyclopt_version), ("Python", m.python_version), ("NumPy", m.numpy_version),
            ("git commit", m.git_commit or MISSING), ("date", m.date), ("command", m.command or MISSING),
            ("task-space", (m.task_label or "") + (" (synthetic)" if m.synthetic else " (recorded)"))]
    rows += [("task file", f) for f in m.task_files]
    rows += [(f"seed: {k}", v) for k, v in m.seeds.items()]
    info = "".join(f"<tr><th class=param>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in rows)
    timing = "".join(f"<tr><td>{_e(k)}</td>{_num(v, 's', f'meta.timings_s.{k}')}</tr>" for k, v in m.timings_s.items())
    units = "".join(f"<tr><td><code>{_e(k)}</code></td><td>{_e(v)}</td></tr>" for k, v in res.units.items())
    return (
        '<h2 id="provenance">Provenance</h2><div class="grid2"><div>'
        f'<table class="data"><caption>Run</caption><tbody>{info}</tbody></table>'
        + (f'<table class="data"><caption>Timings</caption><thead><tr><th>stage</th><th>wall time (s)</th></tr></thead>'
           f'<tbody>{timing}</tbody></table>' if timing else "")
        + f'</div><div><table class="data"><caption>Units of results.json</caption><tbody>{units}</tbody></table></div></div>'
        f'<h4>Resolved configuration</h4><pre>{_e(strict_json.dumps(m.config, indent=2, sort_keys=True))}</pre>'
    )


def _href(target: Path, report_dir: Path | None) -> str:
    """``target`` as a link from the report's folder (posix; as given when the folder is unknown)."""
    if report_dir is None:
        return target.as_posix()
    return Path(os.path.relpath(Path(target).resolve(), Path(report_dir).resolve())).as_posix()


def _static_section(figures: Iterable[os.PathLike], report_dir: Path | None) -> str:
    items = []
    for path in figures:
        path = Path(path)
        if path.suffix.lower() != ".png":
            continue
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        svg = path.with_suffix(".svg")
        link = (f' · <a href="{_e(_href(svg, report_dir) if report_dir else svg.name)}">{_e(svg.name)}</a>'
                if svg.exists() else "")
        items.append(f'<figure><img class="static" alt="{_e(path.stem)}" src="data:image/png;base64,{data}">'
                     f"<figcaption>{_e(path.name)}{link}</figcaption></figure>")
    if not items:
        return ""
    return ('<h2 id="static">Static figures (for papers)</h2><p class="muted">The PNGs embedded; the SVG files beside '
            'them in the figures folder.</p><div class="grid2">' + "".join(items) + "</div>")


def _scrolling_tables(html: str) -> str:
    # a wide table scrolls inside its own box instead of running under the figure beside it
    return html.replace("<table", '<div class="tscroll"><table').replace("</table>", "</table></div>")


def render_report(results: Results | dict, *, figures: Iterable[os.PathLike] | None = None,
                  ladder: dict | None = None, report_dir: os.PathLike | None = None,
                  results_dir: os.PathLike | None = None, plotly_js_mode: str = "inline") -> str:
    """The report as one HTML string (see :func:`write_report`); ``ladder``: a checked
    seedladder.json (:func:`cyclopt.report.seedladder.load_ladder`) to include.

    ``report_dir`` (where the page will be) and ``results_dir`` (the folder results.json's relative
    paths start from; default ``report_dir``) make every link relative to the page."""
    res = validate_results(results)
    rdir = Path(report_dir) if report_dir is not None else None
    base = Path(results_dir) if results_dir is not None else rdir

    def link(stored: str) -> str:
        return _href(base / stored, rdir) if base is not None else stored

    figs = Figures()
    title = res.meta.title or "CYCLOPS design study"
    nav = ['<a href="#tables">Tables I and II</a>']
    body = []
    if res.meta.synthetic:
        body.append('<div class="note"><b>Synthetic task-space.</b> The task-space in these results is synthetic (generated '
                    'by cyclopt, not recorded in a real procedure), so the numbers cannot match the seed\'s, which come '
                    'from a recorded ESD. The seed\'s values stand beside ours for the comparison of trends.</div>')
    for note in res.meta.notes:
        body.append(f'<div class="note">{_e(note)}</div>')
    if res.cases:
        body.append(f'<h2 id="tables">Case study on {_e(res.meta.task_label or "the task-space")}: Tables I and II</h2>'
                    '<p>Each instrument and case with tensions limited to the design\'s t<sub>min</sub>…t<sub>max</sub>. '
                    '<span style="color:var(--seed)">Seed</span> columns hold the seed\'s published values; '
                    'bold: the optimised design reaches at least as much as the standard configuration.</p>'
                    + _task_summary(res))
        body.append('<div class="grid2"><div>'
                    + _table_cases(res, "task_coverage_pct", "seed_coverage_pct", "pct",
                                   "Table I — task-space reached (% of task samples)")
                    + "</div><div>"
                    + _table_cases(res, "area_cm2", "seed_area_cm2", "cm2",
                                   "Table II — workspace area in the task plane (cm²)")
                    + "</div></div>" + case_flags_html(res.cases))
        body.append(figs.add(_fig_summary(res), "summary", height=400))
        best = _table_best_known(res)
        if best:
            nav.append('<a href="#best-known">Best known</a>')
            body.append(best)
        spread = _table_seed_spread(res)
        if spread:
            nav.append('<a href="#seed-spread">Seed to seed</a>')
            body.append(spread)
        check = _table_reduced_check(res)
        if check:
            nav.append('<a href="#reduced-check">Reduced vs full</a>')
            body.append(check)
        takes = _table_what_it_takes(res)
        if takes:
            nav.append('<a href="#what-it-takes">What it takes</a>')
            body.append(takes)
        body.append(seed_sections_html(res))  # the seed's claims (stored by the run), area sensitivity
        nav.append('<a href="#shape">Seed\'s claims</a>')
    else:
        nav = []
    if ladder is not None:
        from .seedladder import ladder_section_html

        nav.append('<a href="#seed-ladder">Seed ladder</a>')
        body.append(ladder_section_html(ladder))
    if res.baseline is not None:
        nav.append('<a href="#baseline">Baseline</a>')
        body.append(_baseline_section(res, figs))
    if res.cases:
        body.append('<h2 id="cases">Cases</h2>')
        for i, c in enumerate(res.cases):
            nav.append(f'<a href="#case-{i}">{_e(c.instrument)} · {_e(c.case)}</a>')
            body.append(_case_section(i, c, figs, link))
    if res.study is not None:
        nav.append('<a href="#study">Many recordings</a>')
        body.append(_study_section(res, figs))
    if res.bimanual is not None:
        nav.append('<a href="#bimanual">Both instruments</a>')
        body.append(bimanual_section(res.bimanual, figs))
    static = _static_section(figures or [], rdir)
    if static:
        nav.append('<a href="#static">Static figures</a>')
        body.append(static)
    nav.append('<a href="#provenance">Provenance</a>')
    body.append(_provenance(res))
    m = res.meta
    sub = f"cyclopt {m.cyclopt_version} · {m.date}" + (f" · commit {m.git_commit[:10]}" if m.git_commit else "")
    header = (f'<header><div class="wrap"><h1>{_e(title)}</h1><div class="sub">{_e(sub)}</div></div></header>'
              f'<nav><div class="wrap">{"".join(nav)}</div></nav>')
    main = (f'<main class="wrap">{_scrolling_tables("".join(body))}'
            f'<footer>Generated by <code>cyclopt report</code>. Frames and units: MODEL.md (scaffold frame S; tables in '
            f'the seed\'s units, parameters in mm and degrees).</footer></main>')
    return page_html(title, main, figs, header=header, plotly_js_mode=plotly_js_mode)


def write_report(results: Results | dict, out_dir: str | os.PathLike, *,
                 figures: Iterable[os.PathLike] | None = None, ladder: dict | None = None,
                 results_dir: os.PathLike | None = None, plotly_js_mode: str = "inline") -> Path:
    """Write ``out_dir/report.html`` atomically (offline: no network request).

    Parameters
    ----------
    results : Results or dict
        Validated against the schema (a dict gets the same errors as a file).
    out_dir : path
        Created if missing.
    figures : iterable of paths, optional
        Static PNG figures (from :func:`cyclopt.report.write_figures`) to embed; their SVGs are
        linked relative to ``out_dir``.
    ladder : dict, optional
        The seed ladder (seedladder.json of bench/seedladder.py) to include.
    results_dir : path, optional
        The folder results.json's relative paths (the printable parts) start from (default ``out_dir``).
    plotly_js_mode : {"inline", "file"}
        ``inline``: plotly.js inside the page (one file travels); ``file``: ``plotly.min.js``
        written beside it and referenced.

    Returns
    -------
    Path of report.html.
    """
    out = Path(out_dir)
    text = render_report(results, figures=figures, ladder=ladder, report_dir=out,
                         results_dir=results_dir if results_dir is not None else out, plotly_js_mode=plotly_js_mode)
    if plotly_js_mode == "file":
        atomic_write_text(out / PLOTLY_FILE, plotly_js())
    return atomic_write_text(out / "report.html", text)
