"""Report sections on the seed paper's terms: its claims checked on ours (stored by the run), the area
sensitivity and the causes of small areas (stored per design).

Renders what results.json holds and computes nothing: the run fills ``paper_claims``
(``cyclopt.study.seedcompare.shape_table``), ``area_sensitivity_cm2`` and ``area_causes``.
Results written before the run stored the claims show "not measured" in their place.

Examples
--------
>>> from cyclopt.report.example import example_results
>>> html = seed_sections_html(example_results(0, cases=1, baseline=False, study=False))
>>> 'id="shape"' in html and "not measured" in html
True
"""

from __future__ import annotations

from .page import esc
from .schema import Results

__all__ = ["seed_sections_html", "VERDICT"]

#: How a claim's ``holds`` reads in the table.
VERDICT = {True: "holds", False: "does not hold", None: "n/a"}

_SHAPE_HEAD = ('<h2 id="shape">The seed\'s claims, checked on ours</h2>'
               '<p>Each qualitative claim of the seed\'s case study; the seed\'s numbers are its published values, '
               'measured on its unpublished recording; ours depend on the synthetic task-space '
               '(<code>cyclopt.study.seedcompare.shape_table</code>).</p>')


def _shape_table(res: Results) -> str:
    if res.paper_claims is None:
        return (_SHAPE_HEAD + '<p class="muted" data-claims="not-measured">The seed\'s claims: not measured (these '
                'results were written before the run stored them; rerun the case study to fill '
                '<code>paper_claims</code>).</p>')
    rows = "".join(
        f"<tr><td>({esc(r.id)})</td><td>{esc(r.claim)}</td><td class=seed>{esc(r.seed)}</td>"
        f"<td>{esc(r.ours)}</td><td><b>{VERDICT[r.holds]}</b></td><td>{esc(r.why)}</td></tr>"
        for r in res.paper_claims)
    return (_SHAPE_HEAD + '<table class="data shape"><thead><tr><th></th><th>Claim</th><th class=seedh>Seed</th>'
            f'<th>Ours</th><th>Verdict</th><th>Why</th></tr></thead><tbody>{rows}</tbody></table>')


def seed_sections_html(res: Results) -> str:
    """The shape table, the area sensitivity and (when the results hold them) the causes of small
    areas, as HTML (``""`` without cases)."""
    if not res.cases:
        return ""
    out = [_shape_table(res)]
    rng = res.meta.config.get("workspace", {}).get("yaw_deg") if isinstance(res.meta.config, dict) else None
    sens = [(c, lab, getattr(c, lab).area_sensitivity_cm2) for c in res.cases for lab in ("standard", "optimised")]
    sens = [s for s in sens if s[2]]
    if sens:
        keys = sorted({k for _, _, v in sens for k in v}, key=float)
        head = "".join(f"<th>±{esc(k)}°</th>" for k in keys)
        body = "".join(
            f"<tr><td>{esc(c.instrument)}</td><td>{esc(c.case)}</td><td>{lab}</td>"
            + "".join(f"<td class=num>{'—' if v.get(k) is None else format(v[k], '.2f')}</td>" for k in keys)
            + "</tr>" for c, lab, v in sens)
        out.append('<h3 id="sensitivity">Dexterous area vs the orientation range (cm²)</h3>'
                   '<p>The dexterous cross-section area of each design for ± yaw and pitch ranges about the task\'s '
                   'mean orientation; the headline Table II uses '
                   + (f"±{rng:g}°" if rng is not None else "the study's <code>[workspace] yaw_deg</code>")
                   + '.</p><table class="data"><thead><tr><th>Instrument</th><th>Case</th><th>Design</th>'
                   + head + f"</tr></thead><tbody>{body}</tbody></table>")
    causes = [(c, c.standard.area_causes) for c in res.cases if c.standard.area_causes]
    if causes:
        parts = []
        details: dict[str, str] = {}
        for c, rows_c in causes:
            keys = sorted({k for r in rows_c for k in r.area_cm2}, key=float)
            body = "".join(f"<tr><td>{esc(r.switch)}</td>"
                           + "".join(f"<td class=num>{r.area_cm2[k]:.2f}</td>" for k in keys) + "</tr>"
                           for r in rows_c)
            parts.append(f'<table class="data"><caption>{esc(c.instrument)}, {esc(c.case)}: standard</caption>'
                         "<thead><tr><th>Switch</th>" + "".join(f"<th>±{esc(k)}°</th>" for k in keys)
                         + f"</tr></thead><tbody>{body}</tbody></table>")
            for r in rows_c:
                details.setdefault(r.switch, r.detail)
        items = "".join(f"<li><b>{esc(k)}</b>: {esc(v)}</li>" for k, v in details.items())
        out.append('<h3 id="causes">Why the areas are smaller than the seed\'s</h3><p>The standard\'s dexterous '
                   'area with one modelling choice switched at a time (cm²; '
                   '<code>cyclopt.study.seedcompare.area_causes</code>, also <code>python bench/areas.py</code>):</p>'
                   f"<ul>{items}</ul>" + "".join(parts))
    return "".join(out)
