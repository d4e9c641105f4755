// cyclopt view: the page. Vanilla JS + the plotly.js the plotly package ships; no build step.
// Every number comes from the server (/api/*); this file only draws and sends edits.
"use strict";

const CAUSE_COLOURS = {
  covered: "#2ca02c", origin_radial: "#7f7f7f", origin_axial: "#bcbd22", attachment_outside: "#8c564b",
  rank_deficient: "#9467bd", tension_min: "#1f77b4", tension_max: "#d62728", tension_min_max: "#ff7f0e",
  "not classified": "#cccccc",
};
const HAND_TOOL = ["#222222", "#6a3d9a", "#b15928"];

const app = { task: null, state: null, hand: null, k: 0, pose: null, playing: null, rev: 0,
              detailsTimer: null, poseBusy: false, posePending: false, previewBusy: false, previewNext: null,
              optTimer: null, sceneDrawn: false };

// ------------------------------------------------------------------ requests
function pending(delta) {
  const b = document.body;
  b.dataset.pending = String(Number(b.dataset.pending) + delta);
}

async function api(path, body) {
  pending(1);
  try {
    const opts = body === undefined ? {} : {method: "POST", headers: {"Content-Type": "application/json"},
                                           body: JSON.stringify(body)};
    const r = await fetch(path, opts);
    const data = await r.json();
    if (!r.ok) { const e = new Error(data.error || r.statusText); e.key = data.key; e.status = r.status; throw e; }
    return data;
  } finally { pending(-1); }
}

function fmt(v, d = 2) { return (v === null || v === undefined) ? "–" : Number(v).toFixed(d); }
function esc(s) { return String(s).replace(/[&<>"]/g, c => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"})[c]); }
function keyId(key) { return key.replace(/\./g, "-"); }

// ------------------------------------------------------------------ state
function setState(state, {scene = true} = {}) {
  app.state = state;
  app.taskTraces = null;  // the samples' causes changed: rebuilt once, then reused by every pose
  if (!app.hand || !state.hands.includes(app.hand)) app.hand = state.hands[0];
  renderTabs(); renderFields(); renderDrag(); renderNumbers();
  if (scene) renderScene();
  document.getElementById("undo").disabled = !state.undo;
  document.getElementById("redo").disabled = !state.redo;
  app.rev += 1;
  document.body.dataset.rev = String(app.rev);
}

async function refresh(state, {details = true} = {}) {
  setState(state, {scene: false});  // the pose request below draws the scene
  await loadPose(app.k);
  if (details && !state.preview) scheduleDetails();
}

function scheduleDetails() {
  clearTimeout(app.detailsTimer);
  document.getElementById("details-state").textContent = "(updating…)";
  app.detailsTimer = setTimeout(async () => {
    const st = app.state;
    const d = await api("/api/details");
    if (st === app.state) { d.state = st; app.details = d; renderDetails(); app.taskTraces = null; renderScene(); }
  }, 350);
}

// ------------------------------------------------------------------ fields
function renderTabs() {
  const tabs = document.getElementById("hand-tabs");
  tabs.innerHTML = app.state.hands.length < 2 ? "" : app.state.hands.map(h =>
    `<button data-hand="${esc(h)}" class="${h === app.hand ? "active" : ""}">${esc(h)}</button>`).join(" ");
  tabs.querySelectorAll("button").forEach(b => b.onclick = () => {
    app.hand = b.dataset.hand; setState(app.state); renderTensions();
    if (detailsValid()) renderDetails();
  });
}

function renderFields() {
  const table = document.getElementById("fields");
  const fields = app.state.fields[app.hand];
  let html = "", group = null;
  for (const f of fields) {
    if (f.group !== group) { group = f.group; html += `<tr class="group"><td colspan="3">${esc(group)}</td></tr>`; }
    const v = f.value === null ? "" : (f.integer ? String(f.value) : String(Number(f.value.toFixed(4))));
    const b = `[${Number(f.lower.toFixed(3))}, ${Number(f.upper.toFixed(3))}] ${f.unit}`;
    html += `<tr><td>${esc(f.label)}</td><td><input data-key="${esc(f.key)}" value="${esc(v)}"` +
            ` title="${esc(f.key)}: bounds ${esc(b)}${f.optional ? " (empty: straight tool)" : ""}">` +
            `<span class="field-error" id="err-${keyId(f.key)}"></span></td><td class="bounds">${esc(b)}</td></tr>`;
  }
  table.innerHTML = html;
  table.querySelectorAll("input").forEach(inp => {
    inp.addEventListener("change", () => submitField(inp));
    inp.addEventListener("keydown", e => { if (e.key === "Enter") inp.blur(); });
  });
}

async function submitField(inp) {
  const key = inp.dataset.key, err = document.getElementById("err-" + keyId(key));
  try {
    const state = await api("/api/edit", {hand: app.hand, changes: {[key]: inp.value}});
    await refresh(state);
  } catch (e) {
    // refused in place: the field keeps what was typed, marked, with the reason (it names the bound)
    const el = document.querySelector(`#fields input[data-key="${key}"]`) || inp;
    el.classList.add("invalid");
    const msg = document.getElementById("err-" + keyId(key)) || err;
    if (msg) msg.textContent = e.message;
    document.body.dataset.lastError = e.message;
  }
}

// ------------------------------------------------------------------ drag (SVG)
function svgEl(tag, attrs) {
  const el = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  return el;
}

function renderDrag() {
  const d = app.state.design[app.hand], lim = app.task.limits[app.hand];
  const Ls = d.scaffold.length * 1e3;
  // scaffold, unrolled: x (mm) to the right, θ (°) downwards
  const S = document.getElementById("scaffold-svg"); S.innerHTML = "";
  const W = 360, H = 190, m = 22;
  const sx = x => m + (W - 2 * m) * x / Ls, sy = t => m + (H - 2 * m) * t / 360;
  const ix = px => (px - m) * Ls / (W - 2 * m), it = py => (py - m) * 360 / (H - 2 * m);
  S.appendChild(svgEl("rect", {x: sx(0), y: sy(0), width: sx(Ls) - sx(0), height: sy(360) - sy(0), fill: "#eef3f8", stroke: "#99a"}));
  S.appendChild(svgEl("rect", {x: sx(lim.feed_x[0] * 1e3), y: sy(0), width: sx(lim.feed_x[1] * 1e3) - sx(lim.feed_x[0] * 1e3),
                               height: sy(360) - sy(0), fill: "#dfe9f3", stroke: "none"}));
  for (const t of [0, 90, 180, 270, 360]) {
    const lab = svgEl("text", {x: 2, y: sy(t) + 4, "font-size": 9, fill: "#666"}); lab.textContent = t + "°"; S.appendChild(lab);
  }
  const cap = svgEl("text", {x: sx(0), y: H - 5, "font-size": 9, fill: "#666"});
  cap.textContent = `x 0 … ${Ls.toFixed(0)} mm (shaded: printable band)`; S.appendChild(cap);
  d.tendons.forEach((t, i) => {
    const th = ((t.theta * 180 / Math.PI) % 360 + 360) % 360;
    const c = svgEl("circle", {id: `feed-${i}`, class: "handle", cx: sx(t.feed_x * 1e3), cy: sy(th), r: 7,
                               fill: "#1f77b4", stroke: "#fff", "stroke-width": 1.5});
    const lab = svgEl("text", {x: sx(t.feed_x * 1e3) + 8, y: sy(th) - 6, "font-size": 10}); lab.textContent = String(i + 1);
    S.appendChild(c); S.appendChild(lab);
    draggable(S, c, (px, py) => {
      const x = Math.min(lim.feed_x[1] * 1e3, Math.max(lim.feed_x[0] * 1e3, ix(px)));
      const th2 = ((it(py) % 360) + 360) % 360;
      c.setAttribute("cx", sx(x)); c.setAttribute("cy", sy(th2));
      lab.setAttribute("x", sx(x) + 8); lab.setAttribute("y", sy(th2) - 6);
      return {[`tendons.${i}.feed_x`]: x.toFixed(4), [`tendons.${i}.theta`]: th2.toFixed(4)};
    });
  });
  // overtube: p (mm) from the tool origin to the right, up to the bend (or the tip)
  const T = document.getElementById("tube-svg"); T.innerHTML = "";
  const L = d.tool.length * 1e3, pmax = (d.tool.bend_at === null ? d.tool.length : d.tool.bend_at) * 1e3;
  const H2 = 64, tx = p => m + (W - 2 * m) * p / L, ip = px => (px - m) * L / (W - 2 * m);
  T.appendChild(svgEl("line", {x1: tx(0), y1: 32, x2: tx(L), y2: 32, stroke: "#444", "stroke-width": 6}));
  if (d.tool.bend_at !== null) T.appendChild(svgEl("line", {x1: tx(pmax), y1: 20, x2: tx(pmax), y2: 44, stroke: "#b15928", "stroke-width": 2}));
  const cap2 = svgEl("text", {x: tx(0), y: 60, "font-size": 9, fill: "#666"});
  cap2.textContent = `overtube p 0 … ${L.toFixed(0)} mm${d.tool.bend_at === null ? "" : " (bar: the bend)"}`; T.appendChild(cap2);
  d.tendons.forEach((t, i) => {
    const y = 14 + (i % 3) * 0;
    const c = svgEl("circle", {id: `attach-${i}`, class: "handle", cx: tx(t.attach * 1e3), cy: 32, r: 6,
                               fill: "#ff7f0e", stroke: "#fff", "stroke-width": 1.5});
    const lab = svgEl("text", {x: tx(t.attach * 1e3) - 3, y: y + (i % 2) * 0, "font-size": 10}); lab.textContent = String(i + 1);
    T.appendChild(c); T.appendChild(lab);
    draggable(T, c, (px) => {
      const p = Math.min(pmax, Math.max(0, ip(px)));
      c.setAttribute("cx", tx(p)); lab.setAttribute("x", tx(p) - 3);
      return {[`tendons.${i}.attach`]: p.toFixed(4)};
    });
  });
}

function draggable(svg, el, move) {
  el.addEventListener("pointerdown", ev => {
    ev.preventDefault();
    el.setPointerCapture(ev.pointerId);
    let changes = null;
    const pt = e => { const r = svg.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
    const onMove = e => { changes = move(...pt(e)); preview(changes); };
    const onUp = async e => {
      el.removeEventListener("pointermove", onMove); el.removeEventListener("pointerup", onUp);
      if (changes) {
        app.previewNext = null;
        try { await refresh(await api("/api/edit", {hand: app.hand, changes})); }
        catch (err) { showFileStatus("refused: " + err.message); setState(app.state); }
      }
    };
    el.addEventListener("pointermove", onMove); el.addEventListener("pointerup", onUp);
  });
}

async function preview(changes) {
  // one preview in flight; the latest position waits for it (the numbers follow the drag)
  if (app.previewBusy) { app.previewNext = changes; return; }
  app.previewBusy = true;
  try {
    const s = await api("/api/edit", {hand: app.hand, changes, preview: true});
    app.state = s; app.taskTraces = null; renderNumbers(); renderScene();
  } catch (e) { /* a position the model refuses while dragging: keep the last numbers */ }
  finally {
    app.previewBusy = false;
    if (app.previewNext) { const n = app.previewNext; app.previewNext = null; preview(n); }
  }
}

// ------------------------------------------------------------------ numbers
function renderNumbers() {
  const s = app.state;
  let html = "";
  for (const h of s.hands) {
    const e = s.evaluation[h];
    html += `<div>${s.hands.length > 1 ? esc(h) + ": " : ""}coverage <span class="big" id="coverage-${esc(h)}" ` +
            `data-value="${e.coverage_pct}">${fmt(e.coverage_pct)} %</span> of ${e.n_samples} samples · dexterous area ` +
            `<b id="area-${esc(h)}" data-value="${e.area_cm2}">${fmt(e.area_cm2, 3)} cm²</b></div>`;
  }
  html += `<div class="bounds">evaluated in ${fmt(s.time_ms, 1)} ms on the full task${s.preview ? " (preview)" : ""}</div>`;
  document.getElementById("numbers").innerHTML = html;
  const e = s.evaluation[app.hand];
  document.getElementById("misses").innerHTML = "<tr><th>cause</th><th>samples</th><th>%</th></tr>" +
    app.task.hands[app.hand].causes.map((c, i) => (c === "covered" || e.counts[c]) ?
      `<tr data-cause="${c}"><td><span class="cause-swatch" style="background:${CAUSE_COLOURS[c]}"></span>` +
      `${esc(app.task.hands[app.hand].cause_labels[i])}</td><td>${e.counts[c]}</td><td>${fmt(e.percent[c])}</td></tr>` : "").join("") +
    (e.miss_stride > 1 ? `<tr><td colspan="3" class="bounds" id="miss-stride">causes of every ${e.miss_stride}-th sample: with ` +
      `more than 6 tendons the binding limits are named by one LP per sample (coverage: every sample)</td></tr>` : "");
  const v = e.violations_mm;
  document.getElementById("constraints").innerHTML = Object.keys(v).map(k =>
    `<tr><td>${esc(k)}</td><td class="${v[k] > 0 ? "binding-yes" : ""}">${fmt(v[k], 3)}</td></tr>`).join("");
  renderCollisions();
  renderArea();
}

function renderCollisions() {
  const col = detailsValid() ? app.details.collisions : null;
  document.getElementById("collisions").innerHTML = !col ? "" :
    `<h3>Both instruments</h3><div id="collision-count" data-value="${col.n_colliding}">${col.n_colliding} of ` +
    `${col.n_samples} synchronised samples collide${col.worst && col.worst.kind ? "; closest: " +
    esc((col.worst.elements || []).join(" / ")) + " at sample " + col.worst.sample : ""}; hole conflicts: ${col.holes_conflicts}</div>`;
}

function renderArea() {
  const t = app.task.hands[app.hand], e = app.state.evaluation[app.hand];
  const yin = [], zin = [], yout = [], zout = [];
  t.plane_yz_mm.forEach((p, i) => { (e.area_mask[i] ? yin : yout).push(p[0]); (e.area_mask[i] ? zin : zout).push(p[1]); });
  const R = app.task.scaffold.radius_mm;
  Plotly.react("area", [
    {x: yout, y: zout, mode: "markers", type: "scattergl", marker: {size: 3, color: "#ddd"}, name: "outside", hoverinfo: "skip"},
    {x: yin, y: zin, mode: "markers", type: "scattergl", marker: {size: 5, color: "#2ca02c", symbol: "square"}, name: "dexterous"},
  ], {title: {text: `dexterous cross-section, x = ${fmt(t.plane_x_mm, 1)} mm: ${fmt(e.area_cm2, 3)} cm²`, font: {size: 12}},
      margin: {l: 35, r: 5, t: 28, b: 28}, showlegend: false, xaxis: {title: "y (mm)", scaleanchor: "y"}, yaxis: {title: "z (mm)"},
      shapes: [{type: "circle", x0: -R, x1: R, y0: -R, y1: R, line: {color: "#99a"}}]},
    {displayModeBar: false, responsive: true});
}

function detailsValid() { return !!app.details && app.details.state === app.state; }

function renderDetails() {
  renderCollisions();
  const d = app.details.hands[app.hand];
  document.getElementById("details-state").textContent = "";
  const b = d.binding;
  document.getElementById("binding").innerHTML = "<tr><th>tendons</th><th>closest (mm)</th><th>slack (mm)</th><th>sample</th></tr>" +
    b.pairs.slice(0, 6).map(p => `<tr><td>${p.pair[0]}-${p.pair[1]}${p.shared ? " (shared)" : ""}</td>` +
      `<td>${fmt(p.distance_m * 1e3, 3)}</td><td class="${p.binding ? "binding-yes" : ""}">${fmt(p.slack_m * 1e3, 3)}</td>` +
      `<td>${p.sample}</td></tr>`).join("") +
    `<tr><td colspan="4">spacing rule x_front − x_back ≥ max p − min p: slack ${fmt(b.x_distance_slack_m * 1e3, 3)} mm</td></tr>`;
  const rules = d.rules;
  document.getElementById("rules").innerHTML = rules.length === 0 ? '<li class="ok" id="rules-ok">every rule met</li>' :
    rules.map(r => `<li class="bad"><b>${esc(r.rule)}</b>: ${esc(r.message)}</li>`).join("");
}

// ------------------------------------------------------------------ scene
function scaffoldTraces() {
  const R = app.task.scaffold.radius_mm, L = app.task.scaffold.length_mm;
  const x = [], y = [], z = [];
  for (const xc of [0, L]) {
    for (let i = 0; i <= 48; i++) { const a = 2 * Math.PI * i / 48; x.push(xc); y.push(R * Math.cos(a)); z.push(R * Math.sin(a)); }
    x.push(null); y.push(null); z.push(null);
  }
  for (let i = 0; i < 12; i++) {
    const a = 2 * Math.PI * i / 12;
    x.push(0, L, null); y.push(R * Math.cos(a), R * Math.cos(a), null); z.push(R * Math.sin(a), R * Math.sin(a), null);
  }
  return [{type: "scatter3d", mode: "lines", x, y, z, line: {color: "#9ab", width: 2}, name: "scaffold", hoverinfo: "skip"}];
}

function taskTraces() {
  const out = [];
  for (const h of app.state.hands) {
    const t = app.task.hands[h], codes = app.state.evaluation[h].codes;
    const groups = {};
    codes.forEach((c, i) => { (groups[c] = groups[c] || []).push(i); });
    for (const [c, idx] of Object.entries(groups)) {
      const name = Number(c) >= 0 ? t.causes[c] : "not classified";
      out.push({type: "scatter3d", mode: "markers", name: `${app.state.hands.length > 1 ? h + ": " : ""}${name} (${idx.length})`,
                x: idx.map(i => t.positions_mm[i][0]), y: idx.map(i => t.positions_mm[i][1]), z: idx.map(i => t.positions_mm[i][2]),
                marker: {size: 1.6, color: CAUSE_COLOURS[name], opacity: name === "covered" ? 0.35 : 0.8}, hoverinfo: "name"});
    }
  }
  const col = detailsValid() ? app.details.collisions : null;
  if (col && col.colliding.length) {
    const x = [], y = [], z = [];
    for (const h of app.state.hands) {
      const P = app.task.hands[h].positions_mm;
      col.colliding.forEach(i => { if (P[i]) { x.push(P[i][0]); y.push(P[i][1]); z.push(P[i][2]); } });
    }
    out.push({type: "scatter3d", mode: "markers", name: `collisions (${col.n_colliding} samples)`, x, y, z,
              marker: {size: 3, color: "#e31a1c", symbol: "x"}});
  }
  return out;
}

function poseTraces() {
  const out = [];
  if (!app.pose) return out;
  app.state.hands.forEach((h, j) => {
    const p = app.pose.hands[h];
    if (!p) return;
    const x = [], y = [], z = [];
    p.feed_mm.forEach((b, i) => { const a = p.attach_mm[i]; x.push(b[0], a[0], null); y.push(b[1], a[1], null); z.push(b[2], a[2], null); });
    out.push({type: "scatter3d", mode: "lines", x, y, z, line: {color: "#1f77b4", width: 3}, name: `${h} tendons`, hoverinfo: "skip"});
    out.push({type: "scatter3d", mode: "markers+text", x: p.feed_mm.map(b => b[0]), y: p.feed_mm.map(b => b[1]), z: p.feed_mm.map(b => b[2]),
              text: p.feed_mm.map((_, i) => String(i + 1)), textposition: "top center", marker: {size: 4, color: "#1f77b4"},
              name: `${h} feeding points`});
    out.push({type: "scatter3d", mode: "markers", x: p.attach_mm.map(a => a[0]), y: p.attach_mm.map(a => a[1]), z: p.attach_mm.map(a => a[2]),
              marker: {size: 3, color: "#ff7f0e"}, name: `${h} attachments`});
    out.push({type: "scatter3d", mode: "lines", x: p.axis_mm.map(a => a[0]), y: p.axis_mm.map(a => a[1]), z: p.axis_mm.map(a => a[2]),
              line: {color: HAND_TOOL[j % HAND_TOOL.length], width: 9}, name: `${h} overtube and tool`});
    out.push({type: "scatter3d", mode: "markers", x: [p.tip_mm[0]], y: [p.tip_mm[1]], z: [p.tip_mm[2]],
              marker: {size: 5, color: "#e31a1c", symbol: "diamond"}, name: `${h} tip`});
  });
  return out;
}

function renderScene() {
  if (!app.task || !app.state) return;
  if (!app.scaffold) app.scaffold = scaffoldTraces();
  if (!app.taskTraces) app.taskTraces = taskTraces();
  const data = [...app.scaffold, ...app.taskTraces, ...poseTraces()];
  const layout = {uirevision: "keep", margin: {l: 0, r: 0, t: 0, b: 0}, legend: {font: {size: 10}, x: 0, y: 1},
                  scene: {aspectmode: "data", xaxis: {title: "x (mm)"}, yaxis: {title: "y (mm)"}, zaxis: {title: "z (mm)"},
                          camera: {eye: {x: -1.4, y: -1.2, z: 0.8}}}};
  Plotly.react("view3d", data, layout, {displaylogo: false, responsive: true}).then(() => {
    app.sceneDrawn = true;
    document.getElementById("view3d").dataset.rendered = "1";
  });
}

function renderTensions() {
  const p = app.pose && app.pose.hands[app.hand];
  if (!p) return;
  const t = p.tensions, n = app.state.design[app.hand].tendons.length;
  const labels = Array.from({length: n}, (_, i) => String(i + 1));
  const colours = labels.map((_, i) => t.at_max.includes(i) ? "#d62728" : t.at_min.includes(i) ? "#1f77b4" : "#7f7f7f");
  const title = t.kind === "l1" ? `tensions at sample ${t.sample} (t = ${fmt(t.time_s)} s): feasible, margin ${fmt(t.margin_n)} N`
    : t.kind === "closest" ? `sample ${t.sample}: infeasible (margin ${fmt(t.margin_n)} N); closest distribution (red: at t_max, blue: at t_min)`
    : `sample ${t.sample}: the tool is outside the scaffold (no tensions)`;
  Plotly.react("tensions", [{type: "bar", x: labels, y: t.tensions_n || labels.map(() => 0), marker: {color: colours}}],
    {title: {text: title, font: {size: 11}}, margin: {l: 40, r: 5, t: 30, b: 30}, xaxis: {title: "tendon"}, yaxis: {title: "N"},
     shapes: [t.t_min_n, t.t_max_n].map(v => ({type: "line", xref: "paper", x0: 0, x1: 1, y0: v, y1: v, line: {dash: "dot", color: "#555"}}))},
    {displayModeBar: false, responsive: true});
}

async function loadPose(k) {
  // one pose request in flight; the latest slider position follows
  app.k = k;
  if (app.poseBusy) { app.posePending = true; return; }
  app.poseBusy = true;
  try {
    app.pose = await api(`/api/pose?k=${k}`);
    document.getElementById("time").textContent = `sample ${k} · t = ${fmt(app.task.synced_times_s[k])} s`;
    renderScene(); renderTensions();
  } finally {
    app.poseBusy = false;
    if (app.posePending) { app.posePending = false; if (app.pose.sample !== app.k) loadPose(app.k); }
  }
}

// ------------------------------------------------------------------ actions
function showFileStatus(text) { document.getElementById("file-status").textContent = text; }

async function action(path, body) {
  try { await refresh(await api(path, body || {})); } catch (e) { showFileStatus(e.message); }
}

async function pollOptimiser() {
  const s = await api("/api/optimise");
  const el = document.getElementById("opt-status");
  el.dataset.state = s.state;
  if (s.state === "none") return;
  document.getElementById("progress").value = s.progress;
  el.textContent = `${s.label}: ${s.state}, ${s.nfev} of ${s.max_evals} evaluations; best so far: coverage ` +
    `${fmt(s.best.coverage_pct)} %, area ${fmt(s.best.area_cm2, 3)} cm² (full task; objective ${fmt(s.best_value, 5)} ` +
    `from ${fmt(s.start_value, 5)})${s.message && s.state !== "running" ? " — " + s.message : ""}`;
  el.dataset.nfev = String(s.nfev);
  const running = s.state === "running";
  document.getElementById("cancel").disabled = !running;
  document.getElementById("optimise").disabled = running;
  document.getElementById("take").disabled = !s.improved;
  clearTimeout(app.optTimer);
  if (running) app.optTimer = setTimeout(pollOptimiser, 500);
}

function wire() {
  document.getElementById("undo").onclick = () => action("/api/undo");
  document.getElementById("redo").onclick = () => action("/api/redo");
  document.getElementById("reset").onclick = async () => {
    showFileStatus("fitting the standard configuration…");
    await action("/api/reset", {hand: app.hand});
    showFileStatus("standard configuration");
  };
  document.getElementById("save").onclick = async () => {
    try {
      const r = await api("/api/save", {path: document.getElementById("save-path").value});
      showFileStatus(`saved ${r.path}`);
      document.getElementById("file-status").dataset.saved = r.path;
    } catch (e) { showFileStatus("not saved: " + e.message); }
  };
  document.getElementById("export").onclick = async () => {
    showFileStatus("exporting the part…");
    try {
      const r = await api("/api/export", {});
      const links = Object.entries(r.urls).map(([k, u]) => `<a href="${u}">${esc(k)}</a>`).join(" ");
      document.getElementById("file-status").innerHTML = `exported to ${esc(r.dir)}: ${links}` +
        (r.violations.length ? ` — rules broken: ${esc(r.violations.join("; "))}` : "");
    } catch (e) { showFileStatus("export failed: " + e.message); }
  };
  document.getElementById("optimise").onclick = async () => {
    try { await api("/api/optimise", {hand: app.hand, max_evals: document.getElementById("evals").value}); pollOptimiser(); }
    catch (e) { const el = document.getElementById("opt-status"); el.textContent = "not started: " + e.message; el.dataset.state = "refused"; }
  };
  document.getElementById("cancel").onclick = async () => { await api("/api/optimise/cancel", {}); pollOptimiser(); };
  document.getElementById("take").onclick = () => action("/api/optimise/take");
  const slider = document.getElementById("slider");
  slider.addEventListener("input", () => loadPose(Number(slider.value)));
  document.getElementById("play").onclick = () => {
    const btn = document.getElementById("play");
    if (app.playing) { clearInterval(app.playing); app.playing = null; btn.textContent = "▶"; return; }
    btn.textContent = "❚❚";
    const step = Math.max(1, Math.round(app.task.n_synced / 400));
    app.playing = setInterval(() => {
      if (app.poseBusy) return;
      const k = (Number(slider.value) + step) % app.task.n_synced;
      slider.value = String(k); loadPose(k);
    }, 80);
  };
  document.addEventListener("keydown", e => {
    if (e.target.tagName === "INPUT") return;
    if ((e.ctrlKey || e.metaKey) && e.key === "z") action("/api/undo");
    if ((e.ctrlKey || e.metaKey) && e.key === "y") action("/api/redo");
  });
}

async function main() {
  wire();
  app.task = await api("/api/task");
  const src = app.task.source;
  document.getElementById("source").textContent = `${src.design || "standard configuration"} on ${src.task}` +
    (src.case ? ` · case ${src.case}` : "") + (src.notes.length ? " · " + src.notes.join("; ") : "");
  document.getElementById("save-path").value = app.task.default_save;
  const slider = document.getElementById("slider");
  slider.max = String(app.task.n_synced - 1);
  app.k = Math.floor(app.task.n_synced / 2);
  slider.value = String(app.k);
  await refresh(await api("/api/state"));
  pollOptimiser();
  document.body.dataset.ready = "1";
}

main().catch(e => { document.body.dataset.ready = "error"; document.body.dataset.lastError = String(e); console.error(e); });
