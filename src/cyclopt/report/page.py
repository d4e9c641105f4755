"""The report's page shell: styles, the figure loader, the figure registry, escaping and number formatting.

Every section module (``html``, ``bimanual``, ``misses``, ``seedclaims``) builds on these helpers;
this module imports no section, so the sections import it and not each other.

- :func:`fmt`, :data:`FORMATS`: how a table number is written (``data-kind`` of a cell).
- :func:`esc`, :func:`num_cell`: HTML escaping and a table cell that names its results.json field.
- :class:`Figures`: collects plotly figures as ``<script type="application/json">`` blocks, parsed only
  when the figure is drawn.
- :func:`page_html`: the whole document: text and tables first, then plotly.js (inlined, or a
  ``plotly.min.js`` file beside the page), the figure data and :data:`LOADER`.

The loader draws a figure when it comes near the viewport (IntersectionObserver), keeps at most
:data:`MAX_LIVE_3D` 3-D figures (one WebGL context per 3-D scene) alive, releasing the one farthest
from the viewport (``Plotly.purge`` and the context lost on purpose) before drawing another, and
sets ``window.__reportReady`` once the page and the figures in the first screen are drawn. Each
drawn figure carries ``data-drawn="1"``; a live 3-D one ``data-live="1"``.

Examples
--------
>>> fmt(98.333, "pct"), fmt(None, "cm2"), fmt(0.0123, "mm")
('98.3', '—', '12.3')
>>> esc('<a & "b">')
'&lt;a &amp; &quot;b&quot;&gt;'
"""

from __future__ import annotations

import html as _html
import json
import math
from typing import Any

import numpy as np

from .. import _json as strict_json

__all__ = ["FORMATS", "MISSING", "FONT", "TENDON_COLOURS", "STD_COLOUR", "OPT_COLOUR", "SEED_COLOUR", "MAX_LIVE_3D",
           "PLOTLY_JS_MODES", "PLOTLY_FILE", "CSS", "LOADER", "fmt", "esc", "num_cell", "Figures", "plotly_js",
           "page_html"]

#: How table numbers are formatted, by kind (``data-kind`` of a cell).
FORMATS = {"pct": "{:.1f}", "cm2": "{:.2f}", "cm3": "{:.2f}", "ratio": "{:.2f}", "mm": "{:.1f}", "deg": "{:.1f}",
           "n": "{:.1f}", "s": "{:.1f}", "int": "{:d}"}
MISSING = "—"

# Tendon colours (colour-blind-safe, Okabe-Ito), shared by the 3-D view and the tension plots.
TENDON_COLOURS = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000"]
STD_COLOUR, OPT_COLOUR, SEED_COLOUR = "#7f8c9a", "#1f6fb2", "#c0392b"
FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, sans-serif"

#: 3-D figures alive at once. Chromium keeps about 16 WebGL contexts per page and drops the
#: oldest beyond that (a blank figure); a handful is all one screen shows.
MAX_LIVE_3D = 3

#: ``--plotly-js``: ``inline`` (one file travels) or ``file`` (:data:`PLOTLY_FILE` beside the page).
PLOTLY_JS_MODES = ("inline", "file")
PLOTLY_FILE = "plotly.min.js"


def fmt(value, kind: str) -> str:
    """Format a table number as the report shows it (``—`` for a missing value)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return MISSING
    if kind == "mm":
        value = value * 1e3
    elif kind == "deg":
        value = math.degrees(value)
    elif kind == "int":
        value = int(value)
    return FORMATS[kind].format(value)


def esc(text: Any) -> str:
    """HTML-escaped text (quotes too: safe in attributes)."""
    return _html.escape(str(text), quote=True)


def num_cell(value, kind: str, field: str | None = None, cls: str = "") -> str:
    """A ``<td>`` with :func:`fmt` of ``value``, ``data-kind`` and (when given) ``data-field``,
    the value's path in results.json."""
    attrs = f' data-kind="{kind}"'
    if field is not None:
        attrs += f' data-field="{esc(field)}"'
    klass = f' class="num {cls}"'.replace(" \"", "\"")
    return f"<td{klass}{attrs}>{esc(fmt(value, kind))}</td>"


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)


def _script_json(obj, id_: str) -> str:
    # '</' inside a string would end the script element; JSON allows the escaped form
    payload = strict_json.dumps(obj, separators=(",", ":"), default=_json_default).replace("</", "<\\/")
    return f'<script type="application/json" id="{id_}">{payload}</script>'


class Figures:
    """Collects plotly figures as JSON blocks with one shared template."""

    def __init__(self) -> None:
        import plotly.graph_objects as go

        self.template = json.loads(go.Figure(layout=dict(template="plotly_white")).to_json())["layout"]["template"]
        self.blocks: list[str] = []
        self.count = 0

    def add(self, fig, name: str, height: int = 420, css: str = "") -> str:
        """Register ``fig``; returns its placeholder ``<div class="plot ...">`` (``css="plot3d"``
        for a figure with a 3-D scene: the loader caps those)."""
        self.count += 1
        fid = f"fig{self.count}"
        fig.update_layout(height=height, font=dict(family=FONT, size=12), margin=dict(l=60, r=20, t=50, b=50),
                          paper_bgcolor="rgba(0,0,0,0)")
        spec = json.loads(fig.to_json())
        spec["layout"].pop("template", None)
        self.blocks.append(_script_json(spec, f"{fid}-data"))
        return (f'<div class="plot {css}" id="{fid}" data-figure="{esc(name)}" style="height:{height}px">'
                f'<div class="plot-wait">figure loads when scrolled to</div></div>')

    def template_block(self) -> str:
        return _script_json(self.template, "plotly-template")


def plotly_js() -> str:
    """The installed plotly package's plotly.min.js."""
    import plotly.offline

    return plotly.offline.get_plotlyjs()


def page_html(title: str, body: str, figs: Figures, *, header: str = "", plotly_js_mode: str = "inline") -> str:
    """The document: ``header`` and ``body`` (text and tables), then plotly.js, the figure data and the
    loader, so the browser shows the text before it parses the figure code.

    ``plotly_js_mode``: ``"inline"`` embeds plotly.js; ``"file"`` references :data:`PLOTLY_FILE`
    beside the page (the caller writes it: :func:`plotly_js`)."""
    if plotly_js_mode not in PLOTLY_JS_MODES:
        raise ValueError(f"plotly_js_mode must be one of {PLOTLY_JS_MODES}, got {plotly_js_mode!r}")
    js = (f'<script type="text/javascript">{plotly_js()}</script>' if plotly_js_mode == "inline"
          else f'<script type="text/javascript" src="{PLOTLY_FILE}"></script>')
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>{header}{body}"
        f'{figs.template_block()}{"".join(figs.blocks)}<script>{CANVAS_HINT}</script>{js}<script>{LOADER}</script>'
        "</body></html>\n"
    )


CSS = """
:root{--fg:#1d2733;--muted:#5d6b7a;--line:#dde3ea;--bg:#f6f8fa;--accent:#1f6fb2;--seed:#c0392b;--warn:#fff6d6;}
*{box-sizing:border-box}
body{margin:0;font-family:%(font)s;color:var(--fg);background:#fff;line-height:1.45;font-size:15px}
header{background:linear-gradient(135deg,#16324f,#1f6fb2);color:#fff;padding:28px 0 22px}
header h1{margin:0 0 4px;font-size:26px;font-weight:650;letter-spacing:.2px}
header .sub{opacity:.85;font-size:13.5px}
.wrap{max-width:1480px;margin:0 auto;padding:0 28px}
nav{position:sticky;top:0;z-index:5;background:rgba(255,255,255,.96);border-bottom:1px solid var(--line);
  backdrop-filter:blur(4px)}
nav .wrap{display:flex;flex-wrap:wrap;gap:4px 18px;padding-top:9px;padding-bottom:9px;font-size:13.5px}
nav a{color:var(--accent);text-decoration:none}nav a:hover{text-decoration:underline}
h2{font-size:21px;margin:38px 0 10px;padding-bottom:6px;border-bottom:2px solid var(--line)}
h3{font-size:17px;margin:26px 0 8px}
h4{font-size:14.5px;margin:18px 0 6px;color:var(--muted);font-weight:600;text-transform:uppercase;letter-spacing:.5px}
p{margin:6px 0 10px}
.note{background:var(--warn);border:1px solid #f0dc9a;border-left:5px solid #e0b422;padding:10px 14px;border-radius:6px;
  margin:16px 0;font-size:14px}
.muted{color:var(--muted)}
.warn{color:#b03a2e}
.tscroll{max-width:100%%;overflow-x:auto;margin:10px 0 18px}
.tscroll>table{margin:0}
table.data{border-collapse:collapse;margin:10px 0 18px;font-size:13.5px}
table.data caption{caption-side:top;text-align:left;font-weight:600;padding:0 0 6px;font-size:14px}
table.data th,table.data td{border-bottom:1px solid var(--line);padding:5px 11px;text-align:left}
table.data thead th{background:var(--bg);font-weight:600;border-bottom:2px solid var(--line);text-align:center}
table.data td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
table.data td.seed,table.data th.seedh{color:var(--seed)}
table.data td.best{font-weight:650}
table.data tbody tr:hover{background:#f3f7fb}
table.design th.param{font-weight:normal;white-space:nowrap}
table.design td.first{border-left:1px solid #c5ced8}
table.data tr.first th,table.data tr.first td{border-top:1px solid #c5ced8}
.unit{color:var(--muted);font-size:12px}
.sw{display:inline-block;width:10px;height:10px;border-radius:2px;margin-right:6px;vertical-align:baseline}
.grid2{display:grid;grid-template-columns:minmax(0,1fr) minmax(0,1fr);gap:8px 26px;align-items:start}
.grid2>*{min-width:0}
@media (max-width:1100px){.grid2{grid-template-columns:minmax(0,1fr)}}
.plot{width:100%%;max-width:100%%;overflow:hidden;position:relative}
.plot-wait{position:absolute;inset:0;display:flex;align-items:center;justify-content:center;color:var(--muted);
  font-size:13px;background:var(--bg);border-radius:6px}
.card{border:1px solid var(--line);border-radius:8px;padding:6px 10px;margin:10px 0;background:#fff}
.kpis{display:flex;flex-wrap:wrap;gap:12px;margin:8px 0 6px}
.kpi{background:var(--bg);border:1px solid var(--line);border-radius:8px;padding:8px 14px;min-width:170px}
.kpi .k{font-size:12px;color:var(--muted);text-transform:uppercase;letter-spacing:.4px}
.kpi .v{font-size:18px;font-weight:600;font-variant-numeric:tabular-nums}
.kpi .v .arrow{color:var(--muted);font-weight:400;padding:0 4px}
section.case{border-top:1px solid var(--line);margin-top:34px}
pre{background:var(--bg);border:1px solid var(--line);border-radius:6px;padding:10px 12px;font-size:12px;overflow:auto;
  max-height:360px}
img.static{display:block;max-width:100%%;max-height:560px;width:auto;height:auto;border:1px solid var(--line);
  border-radius:6px;background:#fff}
figure{margin:10px 0 22px;min-width:0}figcaption{font-size:13px;color:var(--muted)}
footer{margin:50px 0 30px;font-size:12.5px;color:var(--muted)}
""" % {"font": FONT}

# Runs before plotly.js: plotly reads text rasters back from 2-D canvases (the 3-D views' labels);
# saying so up front keeps Chromium from warning "Multiple readback operations using getImageData".
CANVAS_HINT = """
(function(){
  var get = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function(kind, opts){
    if(kind === '2d'){ return get.call(this, kind, Object.assign({willReadFrequently: true}, opts || {})); }
    return get.apply(this, arguments);
  };
})();
"""

# Why lazy: a full report holds ~20 3-D scenes and Chromium keeps ~16 WebGL contexts per page,
# dropping the oldest (a blank figure); and drawing ~60 figures up front delays the page by minutes.
LOADER = """
(function(){
  var MAX3D = %(max3d)d, NEAR = '900px 0px', tpl = null, live3d = [], pending = 0, seen = false;
  var CONFIG = {responsive:true, displaylogo:false};
  function template(){ if(!tpl){ tpl = JSON.parse(document.getElementById('plotly-template').textContent); } return tpl; }
  function distance(div){
    var r = div.getBoundingClientRect(), h = window.innerHeight;
    return r.bottom < 0 ? -r.bottom : (r.top > h ? r.top - h : 0);
  }
  function loseContexts(div){
    // purge removes the canvases, but Chromium counts a context until it is collected: lose it now
    div.querySelectorAll('canvas').forEach(function(c){
      var gl = null;
      ['webgl2', 'webgl', 'experimental-webgl'].some(function(k){ try { gl = c.getContext(k); } catch(e){} return !!gl; });
      var ext = gl && gl.getExtension('WEBGL_lose_context');
      if(ext){ ext.loseContext(); }
    });
  }
  function release(div){
    loseContexts(div);
    Plotly.purge(div);
    div.removeAttribute('data-live');
    live3d = live3d.filter(function(d){ return d !== div; });
  }
  function makeRoom(){
    while(live3d.length >= MAX3D){
      var far = live3d.slice().sort(function(a, b){ return distance(b) - distance(a); })[0];
      release(far);
    }
  }
  function finished(){ if(--pending <= 0 && seen){ markReady(); } }
  function markReady(){
    if(window.__reportReady){ return; }
    window.__reportReady = true;
    document.body.setAttribute('data-rendered', '1');
  }
  function draw(div){
    if(div.__busy || div.getAttribute('data-live') === '1' || (!div.classList.contains('plot3d') &&
       div.getAttribute('data-drawn') === '1')){ return; }
    div.__busy = true;
    var is3d = div.classList.contains('plot3d');
    if(is3d){ makeRoom(); live3d.push(div); }
    var spec = JSON.parse(document.getElementById(div.id + '-data').textContent);
    spec.layout.template = template();
    var wait = div.querySelector('.plot-wait');
    if(wait){ wait.remove(); }
    var cfg = Object.assign({}, CONFIG, {toImageButtonOptions: {format: 'svg', filename: div.getAttribute('data-figure')}});
    pending++;
    Plotly.newPlot(div, spec.data, spec.layout, cfg).then(function(){
      return spec.frames && spec.frames.length ? Plotly.addFrames(div, spec.frames) : null;
    }).then(function(){
      if(spec.frames && spec.frames.length){ div.setAttribute('data-frames-added', '1'); }
      div.setAttribute('data-live', '1');
      div.setAttribute('data-drawn', '1');
      div.setAttribute('data-rendered', '1');
      div.__busy = false;
      finished();
    }, function(err){ console.error('figure ' + div.id + ': ' + err); div.__busy = false; finished(); });
  }
  function start(){
    var divs = Array.prototype.slice.call(document.querySelectorAll('div.plot'));
    var near = new IntersectionObserver(function(entries){
      entries.forEach(function(e){ if(e.isIntersecting){ draw(e.target); } });
      // the first report covers every figure: ready once those near the first screen are drawn
      if(!seen){ seen = true; if(pending <= 0){ markReady(); } }
    }, {rootMargin: NEAR});
    divs.forEach(function(d){ near.observe(d); });
    // a 3-D figure far from the screen gives its WebGL context back
    var far = new IntersectionObserver(function(entries){
      entries.forEach(function(e){
        if(!e.isIntersecting && e.target.getAttribute('data-live') === '1'){ release(e.target); }
      });
    }, {rootMargin: '2500px 0px'});
    divs.filter(function(d){ return d.classList.contains('plot3d'); }).forEach(function(d){ far.observe(d); });
    if(!divs.length){ markReady(); }
  }
  if(document.readyState === 'loading'){ document.addEventListener('DOMContentLoaded', start); } else { start(); }
})();
""" % {"max3d": MAX_LIVE_3D}
