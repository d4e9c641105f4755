"""The report's bimanual section: compatibility table, joint-vs-separate table, and a
3-D view of both instruments with a time slider that plays the recording.

``bimanual_section(results, figs)`` takes the JSON-ready bimanual results::

    {"compatibility": [cyclopt.study.bimanual.compatibility_table rows],
     "joint": [cyclopt.study.bimanual.run_bimanual_case results]}

and returns HTML. The 3-D view draws, at each frame of the recording (the
``frames`` of a :func:`~cyclopt.bimanual.compat.compatibility` report), both
hands' overtubes and tendons; the elements that collide at that frame are drawn
red and thick (the flags the run stored in ``frames.hits``: the report computes no
collision). The page's loader adds the animation frames once it has drawn the figure.

Examples
--------
>>> bimanual_section(None)
''
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _json as strict_json
from ..bimanual.collisions import hand_geometry
from ..design import Design
from ..rotations import matrix_from_quaternion
from .page import esc as _e
from .page import num_cell as _num
from .shapes import cylinder_mesh

__all__ = ["bimanual_section", "fig_bimanual_3d", "measured_claims"]

HAND_COLOURS = {"left": "#0072B2", "right": "#D55E00"}
COLLISION_COLOUR = "#e0002a"
_OTHER = ["#009E73", "#CC79A7", "#56B4E9", "#E69F00"]

def _colour(hand: str, k: int) -> str:
    return HAND_COLOURS.get(hand, _OTHER[k % len(_OTHER)])


def _frame_geometry(designs, positions, quats, radius, instrument_radius=None):
    """Per hand: the drawn geometry at each frame (tube segments, attachment and feeding points, m),
    from the frames' stored tip poses; which elements collide is stored by the run (``frames.hits``)."""
    names = list(designs)
    return {h: hand_geometry(designs[h], np.asarray(positions[h], float),
                             matrix_from_quaternion(np.asarray(quats[h], float)), radius, instrument_radius)
            for h in names}


def _stored_hits(fr, designs) -> tuple[dict, dict, bool]:
    """The frames' collision flags per hand (``frames.hits``, stored by the run); all False and
    ``False`` for "stored" when the results predate them."""
    F = len(fr["sample"])
    hits = fr.get("hits")
    if not hits:
        return ({h: np.zeros((F, designs[h].n_tendons), bool) for h in designs},
                {h: np.zeros(F, bool) for h in designs}, False)
    return ({h: np.asarray(hits[h]["tendons"], bool).reshape(F, designs[h].n_tendons) for h in designs},
            {h: np.asarray(hits[h]["overtube"], bool).reshape(F) for h in designs}, True)


def _lines(segments):
    """``(m, 2, 3)`` segments as x, y, z lists with None breaks (mm)."""
    xs, ys, zs = [], [], []
    for s in segments:
        for p in s:
            xs.append(float(p[0] * 1e3))
            ys.append(float(p[1] * 1e3))
            zs.append(float(p[2] * 1e3))
        xs.append(None)
        ys.append(None)
        zs.append(None)
    return xs, ys, zs


def fig_bimanual_3d(report: dict[str, Any], title: str = ""):
    """A plotly figure of a :func:`~cyclopt.bimanual.compat.compatibility` report with ``frames``:
    scaffold, feeding holes, both hands' overtubes and tendons at each frame (slider and play
    button), colliding elements in red."""
    import plotly.graph_objects as go

    designs = {h: Design.from_dict(d, f"bimanual.designs.{h}") for h, d in report["designs"].items()}
    fr = report["frames"]
    names = list(designs)
    radius = float(report["overtube_radius_m"])
    geo = _frame_geometry(designs, fr["positions_m"], fr["quaternions_wxyz"], radius, report.get("instrument_radius_m"))
    hit_t, hit_o, stored = _stored_hits(fr, designs)
    if not stored:
        title = f"{title} (colliding elements not stored in these results)"
    first = designs[names[0]]
    mm = 1e3
    x, y, z, i, j, k = cylinder_mesh(first.scaffold.radius, first.scaffold.length)
    static = [go.Mesh3d(x=x * mm, y=y * mm, z=z * mm, i=i, j=j, k=k, color="#9aa7b4", opacity=0.10, name="scaffold",
                        hoverinfo="skip", flatshading=True, lighting=dict(ambient=0.9))]
    for n_h, h in enumerate(names):
        b = designs[h].feeding_points * mm
        static.append(go.Scatter3d(x=b[:, 0], y=b[:, 1], z=b[:, 2], mode="markers",
                                   marker=dict(size=4, color=_colour(h, n_h), symbol="diamond"),
                                   name=f"{h} feeding holes"))
        P = np.asarray(fr["positions_m"][h]) * mm
        static.append(go.Scatter3d(x=P[:, 0], y=P[:, 1], z=P[:, 2], mode="lines",
                                   line=dict(color=_colour(h, n_h), width=2, dash="dot"), opacity=0.5,
                                   name=f"{h} tip path"))
    n_static = len(static)
    F = len(fr["sample"])

    def dynamic(f):
        out = []
        red = []
        for n_h, h in enumerate(names):
            g = geo[h]
            tube = g.tube[f]
            tx, ty, tz = _lines(tube)
            out.append(go.Scatter3d(x=tx, y=ty, z=tz, mode="lines", line=dict(color="#2c3e50", width=10),
                                    name=f"{h} overtube"))
            seg = np.stack([g.attach[f], g.feed], axis=1)
            sx, sy, sz = _lines(seg)
            out.append(go.Scatter3d(x=sx, y=sy, z=sz, mode="lines", line=dict(color=_colour(h, n_h), width=4),
                                    name=f"{h} tendons"))
            red += list(seg[hit_t[h][f]])
            if hit_o[h][f]:
                red += list(tube)
        rx, ry, rz = _lines(red) if red else ([None], [None], [None])
        out.append(go.Scatter3d(x=rx, y=ry, z=rz, mode="lines", line=dict(color=COLLISION_COLOUR, width=12),
                                name="colliding"))
        return out

    fig = go.Figure(data=static + (dynamic(0) if F else []))
    dyn_idx = list(range(n_static, len(fig.data)))
    frames, steps = [], []
    for f in range(F):
        name = f"{fr['times_s'][f]:.2f} s"
        label = name + (" ✖" if fr["collides"][f] else "")
        frames.append(go.Frame(data=dynamic(f), traces=dyn_idx, name=name,
                               layout=dict(title=dict(text=f"{title} t = {label}"))))
        steps.append(dict(method="animate", label=label,
                          args=[[name], dict(mode="immediate", frame=dict(duration=0, redraw=True),
                                             transition=dict(duration=0))]))
    fig.frames = frames
    n_hit = int(sum(fr["collides"]))
    fig.update_layout(
        title=dict(text=f"{title} t = {steps[0]['label'] if steps else ''}", x=0.01),
        scene=dict(aspectmode="data", xaxis_title="x (mm)", yaxis_title="y (mm)", zaxis_title="z (mm)",
                   camera=dict(eye=dict(x=-1.4, y=-1.6, z=0.9), up=dict(x=0, y=0, z=1))),
        sliders=[dict(active=0, steps=steps, x=0.08, len=0.9, y=0.02,
                      currentvalue=dict(prefix=f"frame ({n_hit} of {F} with a collision): "))],
        updatemenus=[dict(type="buttons", x=0.0, y=0.08, xanchor="left", showactive=False, buttons=[
            dict(label="▶ play", method="animate",
                 args=[None, dict(frame=dict(duration=150, redraw=True), fromcurrent=True, transition=dict(duration=0))]),
            dict(label="❚❚", method="animate",
                 args=[[None], dict(mode="immediate", frame=dict(duration=0, redraw=False))])])],
        legend=dict(x=1.0, xanchor="right", y=0.95, font=dict(size=11), bgcolor="rgba(255,255,255,0.7)"),
        margin=dict(l=0, r=0, t=40, b=10),
    )
    return fig


def _mm(v):
    return None if v is None else float(v)


def _compat_rows(label: str, rep: dict[str, Any], field: str) -> str:
    cov = rep.get("coverage") or {}
    hp = cov.get("hand_pct") or {}
    col = rep["collisions"]
    w = rep.get("worst") or {}
    where = ""
    if w.get("kind"):
        where = f"{' – '.join(w.get('elements', []))} at {w.get('time_s', 0):.1f} s"
    return (f"<td>{_e(label)}</td>"
            + _num(rep["holes"]["n_conflicts"], "int", f"{field}.holes.n_conflicts")
            + _num(col["n_samples"], "int", f"{field}.collisions.n_samples")
            + _num(None if col["share"] is None else 100 * col["share"], "pct", None)
            + "".join(_num(col["by_kind"][k]["n_samples"], "int", f"{field}.collisions.by_kind.{k}.n_samples")
                      for k in ("tendon_tendon", "tendon_overtube", "overtube_overtube"))
            + _num(w.get("gap_m"), "mm", f"{field}.worst.gap_m") + f"<td>{_e(where)}</td>"
            + "".join(_num(hp.get(h), "pct", f"{field}.coverage.hand_pct.{h}") for h in ("left", "right"))
            + _num(cov.get("joint_pct"), "pct", f"{field}.coverage.joint_pct"))


_HEAD = ("<thead><tr><th rowspan=2>Case</th><th rowspan=2>Pair</th><th rowspan=2>hole conflicts</th>"
         "<th colspan=2>samples with a collision</th><th colspan=3>by kind (samples)</th>"
         "<th colspan=2>worst clearance</th><th colspan=3>task reached (%)</th></tr>"
         "<tr><th>n</th><th>%</th><th>tendon–tendon</th><th>tendon–overtube</th><th>overtube–overtube</th>"
         "<th>gap (mm)</th><th>where</th><th>left</th><th>right</th><th>both, no collision</th></tr></thead>")


def bimanual_section(results: dict[str, Any] | None, figs=None) -> str:
    """HTML of the bimanual section ('' when ``results`` is None or empty).

    Parameters
    ----------
    results : dict or None
        ``{"compatibility": [...], "joint": [...]}`` (see the module docstring).
    figs : cyclopt.report.page.Figures, optional
        The page's figure collector (the 3-D views are added to it); without it
        only the tables are written.
    """
    if not results:
        return ""
    out = ['<h2 id="bimanual">Both instruments in one scaffold</h2>',
           '<p>The left and right designs put into one scaffold and checked over the synchronised recording: '
           'feeding holes closer than the spacing rule, samples where a tendon of one hand comes within the '
           'clearance of a tendon of the other, a tendon touches the other overtube, or the overtubes touch. '
           '"Both, no collision": samples where both hands are feasible with their loads and nothing collides. '
           'The overtube is a capsule of the stated radius (an assumption, see docs/bimanual.md).</p>']
    out.append(measured_claims(results))
    rows = []
    for i, row in enumerate(results.get("compatibility") or []):
        for kind in ("optimised", "standard"):
            if kind in row:
                rows.append(f"<tr><td>{_e(row['case'])}</td>"
                            + _compat_rows(f"{kind} (separately)", row[kind], f"bimanual.compatibility[{i}].{kind}")
                            + "</tr>")
    if rows:
        out.append('<table class="data" data-table="bimanual-compatibility"><caption>Are the separately designed '
                   f'instruments compatible?</caption>{_HEAD}<tbody>{"".join(rows)}</tbody></table>')
    joint = results.get("joint") or []
    for i, jc in enumerate(joint):
        jrows = []
        for kind, label in (("standard", "standard pair"), ("separate", "separately optimised pair"),
                            ("joint", "jointly optimised")):
            if kind in jc:
                jrows.append(f"<tr><td>{_e(jc['case'])}</td>"
                             + _compat_rows(label, jc[kind], f"bimanual.joint[{i}].{kind}") + "</tr>")
        o = jc.get("optimiser", {})
        out.append(f'<h3 id="bimanual-joint-{i}">Joint design · {_e(jc["case"])}</h3>'
                   f'<p class="muted">One design vector for both hands; {_e(o.get("nfev", "?"))} evaluations on '
                   f'{_e(o.get("n_samples", "?"))} synchronised samples; kept: {_e(o.get("kept", "?"))}.</p>'
                   f'<table class="data" data-table="bimanual-joint"><caption>Joint vs separate</caption>{_HEAD}'
                   f'<tbody>{"".join(jrows)}</tbody></table>')
        if figs is not None:
            for kind, label in (("joint", "jointly optimised"), ("separate", "separately optimised")):
                rep = jc.get(kind)
                if rep and rep.get("frames") and rep["frames"]["sample"]:
                    div = figs.add(fig_bimanual_3d(rep, label + ":"), f"bimanual{i}-{kind}-3d", height=640,
                                   css="plot3d")
                    out.append(f"<h4>{_e(label)}: both instruments over the recording</h4>"
                               + div.replace('<div class="plot', '<div data-frames="1" class="plot', 1))
    if figs is None and not rows and not joint:
        return ""
    return "".join(out)


def _pairs(results: dict[str, Any]):
    """Every pair the results checked: ``(case, label, report, field)``."""
    for i, row in enumerate(results.get("compatibility") or []):
        for kind in ("optimised", "standard"):
            if kind in row:
                yield row["case"], f"{kind} pair (separately)", row[kind], f"bimanual.compatibility[{i}].{kind}"
    for i, jc in enumerate(results.get("joint") or []):
        if "joint" in jc:
            yield jc["case"], "jointly optimised", jc["joint"], f"bimanual.joint[{i}].joint"


def measured_claims(results: dict[str, Any] | None) -> str:
    """What "both instruments in one scaffold" achieves, as the run measured it: per case the best
    share of synchronised samples with both hands reached and nothing colliding
    (``coverage.joint_pct``), and the share the recording itself makes impossible
    (``collisions.unavoidable_samples`` / ``n_samples``; "not measured" where a report lacks it).

    Examples
    --------
    >>> rep = {"n_samples": 200, "coverage": {"joint_pct": 35.0}, "collisions": {"unavoidable_samples": 4}}
    >>> "35.0 %" in measured_claims({"compatibility": [{"case": "c", "optimised": rep}]})
    True
    >>> "not measured" in measured_claims({"compatibility": [{"case": "c", "optimised": {"coverage": {}}}]})
    True
    """
    best: dict[str, tuple] = {}
    for case, label, rep, field in _pairs(results or {}):
        pct = (rep.get("coverage") or {}).get("joint_pct")
        if pct is not None and (case not in best or pct > best[case][0]):
            best[case] = (pct, label, rep, field)
        best.setdefault(case, (None, label, rep, field))
    if not best:
        return ""
    items = []
    for case, (pct, label, rep, field) in best.items():
        both = ("not measured" if pct is None else
                f'<b data-field="{_e(field)}.coverage.joint_pct">{pct:.1f} %</b> ({_e(label)})')
        n, unav = rep.get("n_samples"), (rep.get("collisions") or {}).get("unavoidable_samples")
        imp = ("not measured" if unav is None or not n else
               f'<b data-field="{_e(field)}.collisions.unavoidable_samples">{100.0 * unav / n:.1f} %</b> '
               f"({unav} of {n})")
        items.append(f"<li>{_e(case)}: both hands reached and nothing colliding at best in {both} of the "
                     f"synchronised samples; the recording itself makes {imp} impossible for any design.</li>")
    return ('<p>Measured in this run (not a design goal taken as met):</p><ul class="claims">'
            + "".join(items) + "</ul>")


def _dumps(obj) -> str:
    return strict_json.dumps(obj, separators=(",", ":"))
