"""The one-page design sheet: numbers, tendon table, a picture of the part, provenance.

Written as a self-contained HTML page (the picture and the attachment plans are
embedded) and as an SVG page. Lengths in mm, angles in degrees, tensions in N.

Examples
--------
>>> rows = [{"instrument": "tool", "tendon": 1, "theta_deg": 90.0, "feed_x_mm": 90.0, "attach_mm": 60.0,
...          "hole_angle_deg": 15.9, "home_length_mm": 36.4, "length_min_mm": None, "length_max_mm": None,
...          "peak_tension_N": None}]
>>> page = sheet_html({"title": "t", "numbers": [("R_s", "35 mm")], "rows": rows, "provenance": {},
...                    "violations": [], "picture_png": b"", "plans": {}, "notes": [], "files": {}})
>>> "<table" in page and "90.00" in page
True
"""

from __future__ import annotations

import base64
import html

__all__ = ["sheet_html", "sheet_svg", "TABLE_COLUMNS"]

#: (key, header) of the tendon table.
TABLE_COLUMNS = (
    ("instrument", "instrument"), ("tendon", "tendon"), ("theta_deg", "θ (°)"), ("feed_x_mm", "feed x (mm)"),
    ("attach_mm", "attach p (mm)"), ("hole_angle_deg", "hole ∠ radial (°)"), ("home_length_mm", "length home (mm)"),
    ("length_min_mm", "length min (mm)"), ("length_max_mm", "length max (mm)"), ("peak_tension_N", "peak tension (N)"),
)


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "n/a" if v != v else f"{v:.2f}"
    return html.escape(str(v))


def sheet_html(content: dict) -> str:
    """The sheet as one self-contained HTML page.

    ``content`` keys: ``title``, ``numbers`` (list of (name, text)), ``rows``
    (tendon rows, :data:`TABLE_COLUMNS`), ``provenance`` (dict), ``violations``
    (list of str), ``picture_png`` (bytes), ``plans`` (instrument → SVG text),
    ``notes`` (list of str), ``files`` (name → relative path).
    """
    e = html.escape
    png = base64.b64encode(content["picture_png"]).decode("ascii")
    nums = "".join(f"<tr><th>{e(k)}</th><td>{e(v)}</td></tr>" for k, v in content["numbers"])
    head = "".join(f"<th>{e(h)}</th>" for _, h in TABLE_COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(r.get(k))}</td>" for k, _ in TABLE_COLUMNS) + "</tr>"
                   for r in content["rows"])
    prov = "".join(f"<tr><th>{e(str(k))}</th><td>{e(str(v))}</td></tr>" for k, v in content["provenance"].items())
    viol = ""
    if content["violations"]:
        viol = ('<div class="viol"><b>Export rules violated (written on request, on_violation="report"):</b><ul>'
                + "".join(f"<li>{e(v)}</li>" for v in content["violations"]) + "</ul></div>")
    plans = "".join(f"<h3>Attachment plan: {e(k)}</h3><div class='plan'>{v}</div>" for k, v in content["plans"].items())
    notes = "".join(f"<li>{e(n)}</li>" for n in content["notes"])
    files = "".join(f'<li><a href="{e(p)}">{e(k)}</a></li>' for k, p in content["files"].items())
    img = f'<img alt="the scaffold" src="data:image/png;base64,{png}">' if png else ""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(content['title'])}</title>
<style>
body{{font-family:sans-serif;margin:1.5em;max-width:1100px;color:#222}}
table{{border-collapse:collapse;font-size:13px;margin:.5em 0}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}} th{{background:#f3f3f3}}
.kv th{{text-align:left}} .kv td{{text-align:left}}
.grid{{display:flex;gap:1.5em;flex-wrap:wrap}} img{{max-width:560px;border:1px solid #ddd}}
.viol{{background:#fdecea;border:1px solid #e57373;padding:.5em;margin:.5em 0}}
.plan svg{{max-width:100%;height:auto}}
@media print{{body{{margin:0}}}}
</style></head><body>
<h1>{e(content['title'])}</h1>
{viol}
<div class="grid"><div><h3>Numbers</h3><table class="kv">{nums}</table>
<h3>Provenance</h3><table class="kv">{prov}</table></div><div>{img}</div></div>
<h3>Tendons</h3><table><tr>{head}</tr>{body}</table>
<ul>{notes}</ul>
{plans}
<h3>Files</h3><ul>{files}</ul>
</body></html>
"""


def sheet_svg(content: dict, *, width: int = 1100) -> str:
    """The sheet as one SVG page (A4-like proportions): numbers, tendon table, picture, provenance."""
    e = html.escape
    out = []
    y = 30
    out.append(f'<text x="20" y="{y}" font-size="18" font-weight="bold">{e(content["title"])}</text>')
    y += 24
    for v in content["violations"]:
        out.append(f'<text x="20" y="{y}" font-size="11" fill="#c0392b">{e(v)}</text>')
        y += 14
    y0 = y
    for k, v in content["numbers"]:
        out.append(f'<text x="20" y="{y}" font-size="11"><tspan font-weight="bold">{e(k)}:</tspan> {e(v)}</text>')
        y += 15
    y += 10
    for k, v in content["provenance"].items():
        out.append(f'<text x="20" y="{y}" font-size="10" fill="#444">{e(str(k))}: {e(str(v))}</text>')
        y += 13
    if content["picture_png"]:
        png = base64.b64encode(content["picture_png"]).decode("ascii")
        out.append(f'<image x="520" y="{y0 - 12}" width="560" height="373" href="data:image/png;base64,{png}"/>')
    y = max(y, y0 + 373) + 20
    xs = [20 + 106 * j for j in range(len(TABLE_COLUMNS))]
    for x, (_, h) in zip(xs, TABLE_COLUMNS):
        out.append(f'<text x="{x}" y="{y}" font-size="10" font-weight="bold">{e(h)}</text>')
    y += 4
    out.append(f'<line x1="20" y1="{y}" x2="{width - 20}" y2="{y}" stroke="#999"/>')
    y += 14
    for r in content["rows"]:
        for x, (k, _) in zip(xs, TABLE_COLUMNS):
            out.append(f'<text x="{x}" y="{y}" font-size="10">{_fmt(r.get(k))}</text>')
        y += 14
    y += 8
    for n in content["notes"]:
        out.append(f'<text x="20" y="{y}" font-size="9" fill="#555">{e(n)}</text>')
        y += 12
    height = y + 20
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
            f'viewBox="0 0 {width} {height}" font-family="sans-serif">\n'
            f'<rect width="100%" height="100%" fill="#fff"/>\n' + "\n".join(out) + "\n</svg>\n")
