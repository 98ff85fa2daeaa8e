// lcsim's web page: launch runs, follow them live, draw the paper's figures from a run's
// trace. Plain JavaScript, no dependencies; everything comes from lcsim's own API.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);
const COLORS = ["#1f5fbf", "#d2553a", "#2e8b57", "#8e44ad", "#c99a06", "#555"];
// What the run figures need, fetched downsampled (never the whole trace).
const RUN_FIELDS = ["t", "x", "y", "psi", "vx", "r", "lane", "lc_intention", "lc_safety",
  "lk_safety", "u", "u_b", "u_c", "d_pe", "g_l", "g_f", "gap_lead", "gap_lag", "p_lc",
  "v_preceding"];
const MAX_POINTS = 2000;
const FRAME_WINDOW = 200; // steps fetched around the slider

const state = {
  scenarios: [],
  runs: [],
  run: null,        // {view, series, frames: Map(index -> step), steps, dt, t0, egos, ego, near}
  playing: null,
  live: null,
};

// ---------------------------------------------------------------------------------------
// The API

function headers(extra) {
  const h = Object.assign({}, extra || {});
  const token = $("token").value.trim();
  if (token) h["Authorization"] = "Bearer " + token;
  return h;
}

/** fetch + JSON; a non-2xx answer becomes an Error with the API's message and field. */
async function api(path, options) {
  const opts = Object.assign({}, options || {});
  opts.headers = headers(opts.headers);
  let res;
  try {
    res = await fetch(path, opts);
  } catch (e) {
    throw new Error(`cannot reach the server (${e.message})`);
  }
  const text = await res.text();
  let body = null;
  try { body = text ? JSON.parse(text) : null; } catch (_) { body = null; }
  if (!res.ok) {
    const err = body && body.error;
    const msg = err
      ? `${res.status} ${err.code}${err.field ? " (" + err.field + ")" : ""}: ${err.message}`
      : `${res.status} ${res.statusText}: ${text.slice(0, 200)}`;
    const e = new Error(msg);
    e.field = err && err.field;
    e.status = res.status;
    throw e;
  }
  return body;
}

function showError(el, err) {
  if (!err) { el.hidden = true; el.textContent = ""; return; }
  el.hidden = false;
  el.textContent = err.message || String(err);
}

const fmt = (v, digits = 2, unit = "") =>
  v === null || v === undefined || Number.isNaN(v) ? "-" : `${Number(v).toFixed(digits)}${unit}`;

// ---------------------------------------------------------------------------------------
// SVG helpers

function el(name, attrs, parent) {
  const e = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function text(parent, x, y, s, attrs) {
  const t = el("text", Object.assign({ x, y }, attrs || {}), parent);
  t.textContent = s;
  return t;
}

function clear(svg) { while (svg.firstChild) svg.removeChild(svg.firstChild); }

function viewSize(svg) {
  const vb = svg.viewBox.baseVal;
  return { W: vb.width, H: vb.height };
}

function niceTicks(lo, hi, n) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / Math.max(1, n);
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toFixed(10));
  return out;
}

function extent(values, pad) {
  let lo = Infinity, hi = -Infinity;
  for (const v of values) if (v !== null && v !== undefined && Number.isFinite(v)) {
    lo = Math.min(lo, v); hi = Math.max(hi, v);
  }
  if (!Number.isFinite(lo)) return [0, 1];
  if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
  const p = (hi - lo) * (pad === undefined ? 0.05 : pad);
  return [lo - p, hi + p];
}

/**
 * A plot frame in `svg`: axes, ticks, labels, title. Returns the scales and the plot group;
 * the group carries its domain and pixel box as data attributes, so a test (or a reader)
 * can map drawn coordinates back to data.
 */
function frame(svg, o) {
  clear(svg);
  const { W, H } = viewSize(svg);
  const m = { l: 58, r: 14, t: 22, b: 34 };
  const w = W - m.l - m.r, h = H - m.t - m.b;
  const [x0, x1] = o.xDomain, [y0, y1] = o.yDomain;
  const sx = (x) => m.l + ((x - x0) / (x1 - x0)) * w;
  const sy = (y) => m.t + h - ((y - y0) / (y1 - y0)) * h;
  if (o.title) text(svg, m.l, 15, o.title, { class: "title" });
  const grid = el("g", { class: "grid" }, svg);
  const axis = el("g", { class: "axis" }, svg);
  for (const v of niceTicks(x0, x1, 8)) {
    el("line", { x1: sx(v), x2: sx(v), y1: m.t, y2: m.t + h }, grid);
    text(axis, sx(v), m.t + h + 13, String(+v.toPrecision(6)), { "text-anchor": "middle" });
  }
  for (const v of niceTicks(y0, y1, o.yTicks || 5)) {
    el("line", { x1: m.l, x2: m.l + w, y1: sy(v), y2: sy(v) }, grid);
    text(axis, m.l - 4, sy(v) + 4, o.yTickFormat ? o.yTickFormat(v) : String(+v.toPrecision(6)),
      { "text-anchor": "end" });
  }
  el("rect", { x: m.l, y: m.t, width: w, height: h, fill: "none", stroke: "#999" }, axis);
  if (o.xLabel) text(axis, m.l + w / 2, H - 4, o.xLabel, { "text-anchor": "middle" });
  if (o.yLabel) text(axis, 12, m.t + h / 2, o.yLabel,
    { "text-anchor": "middle", transform: `rotate(-90 12 ${m.t + h / 2})` });
  const clipId = svg.id + "-clip";
  const defs = el("defs", {}, svg);
  const clip = el("clipPath", { id: clipId }, defs);
  el("rect", { x: m.l, y: m.t, width: w, height: h }, clip);
  const plot = el("g", {
    class: "plot", "clip-path": `url(#${clipId})`,
    "data-x0": x0, "data-x1": x1, "data-y0": y0, "data-y1": y1,
    "data-left": m.l, "data-top": m.t, "data-width": w, "data-height": h,
  }, svg);
  return { sx, sy, plot, svg, m, w, h };
}

/** One data series as polylines (broken where a value is missing), in a group that says
 * its name and its number of points. */
function polyline(f, name, xs, ys, color, extra) {
  const g = el("g", { class: "series", "data-series": name }, f.plot);
  let pts = [], n = 0;
  const flush = () => {
    if (pts.length) el("polyline", Object.assign({
      points: pts.join(" "), fill: "none", stroke: color, "stroke-width": 1.6,
    }, extra || {}), g);
    pts = [];
  };
  for (let i = 0; i < xs.length; i++) {
    const x = xs[i], y = ys[i];
    if (x === null || y === null || x === undefined || y === undefined) { flush(); continue; }
    pts.push(`${f.sx(x).toFixed(2)},${f.sy(y).toFixed(2)}`);
    n++;
  }
  flush();
  g.setAttribute("data-n", n);
  return g;
}

function legend(f, items) {
  let x = f.m.l + f.w - 6;
  const y = f.m.t + 12;
  const g = el("g", { class: "legend" }, f.svg);
  for (const it of items.slice().reverse()) {
    const t = text(g, x, y, it.name, { "text-anchor": "end" });
    // Hidden SVGs measure text as 0 wide: never less than an estimate.
    let len = it.name.length * 6.5 + 4;
    try { len = Math.max(len, t.getComputedTextLength() + 4); } catch (_) { /* not laid out */ }
    el("line", { x1: x - len - 18, x2: x - len - 2, y1: y - 4, y2: y - 4, stroke: it.color,
      "stroke-width": 2, "stroke-dasharray": it.dash || "" }, g);
    x -= len + 34;
  }
}

/** A line chart of several series over a shared x. */
function lineChart(svg, o) {
  const ys = [];
  for (const s of o.series) ys.push(...s.y);
  const xs = [];
  for (const s of o.series) xs.push(...s.x);
  const f = frame(svg, Object.assign({
    xDomain: o.xDomain || extent(xs, 0),
    yDomain: o.yDomain || extent(ys),
  }, o));
  o.series.forEach((s, i) => polyline(f, s.name, s.x, s.y, s.color || COLORS[i % COLORS.length],
    s.dash ? { "stroke-dasharray": s.dash } : {}));
  legend(f, o.series.map((s, i) => ({ name: s.label || s.name, color: s.color || COLORS[i % COLORS.length], dash: s.dash })));
  return f;
}

// ---------------------------------------------------------------------------------------
// The road, vehicles, corridor, triangles (the replay and Fig. 8)

/** The road's lanes: SUMO's lane shapes when the run has them (`road.lanes`), otherwise
 * straight lanes from the scenario (lane 0 centred on y = 0). */
function roadLanes(view, xRange) {
  const road = view.road || (view.result && view.result.road);
  if (road && Array.isArray(road.lanes) && road.lanes.length) return road.lanes;
  const scenario = (view.request && view.request.scenario) || "";
  const info = state.scenarios.find((s) => s.name === scenario);
  let lanes = info ? info.lanes : (scenario.includes("three-lane") ? 3 : 2);
  lanes = Math.max(lanes, (state.run && state.run.maxLane + 1) || 0);
  const width = 3.5;
  const out = [];
  for (let i = 0; i < lanes; i++) {
    out.push({ id: `lane_${i}`, index: i, width, shape: [[xRange[0], i * width], [xRange[1], i * width]] });
  }
  return out;
}

const pt = (p) => (Array.isArray(p) ? { x: p[0], y: p[1] } : { x: p.x, y: p.y });

function drawRoad(f, lanes) {
  const g = el("g", { class: "road" }, f.plot);
  const pxPerM = Math.abs(f.sy(0) - f.sy(1));
  for (const lane of lanes) {
    const points = lane.shape.map(pt).map((p) => `${f.sx(p.x).toFixed(2)},${f.sy(p.y).toFixed(2)}`).join(" ");
    el("polyline", { points, fill: "none", stroke: "#c9ced6", "stroke-width": Math.max(1, lane.width * pxPerM - 1),
      "data-lane": lane.id }, g);
    el("polyline", { points, fill: "none", stroke: "#fff", "stroke-width": 0.8,
      "stroke-dasharray": "6 6", "data-lane-centre": lane.id }, g);
  }
  return g;
}

function corners(v) {
  const c = Math.cos(v.psi || 0), s = Math.sin(v.psi || 0);
  const hl = v.length / 2, hw = v.width / 2;
  return [[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]].map(([a, b]) => ({
    x: v.x + a * c - b * s, y: v.y + a * s + b * c,
  }));
}

function drawVehicle(f, g, v, cls, color) {
  const points = corners(v).map((p) => `${f.sx(p.x).toFixed(2)},${f.sy(p.y).toFixed(2)}`).join(" ");
  const poly = el("polygon", { points, fill: color, stroke: "#222", "stroke-width": 0.8, class: cls,
    "data-id": v.id || "ego" }, g);
  const title = el("title", {}, poly);
  title.textContent = `${v.id || "ego"}: x = ${fmt(v.x)} m, y = ${fmt(v.y)} m, v = ${fmt(v.speed !== undefined ? v.speed : v.vx)} m/s`;
  return poly;
}

/** An ego of a run with several: drawn in the ego style, labelled with its id and rho_e;
 * a click shows its record in the run's figures. */
function drawEgo(f, g, ego, sample, selected) {
  const poly = drawVehicle(f, g, Object.assign({}, sample, { id: ego.id }), "ego", "#e8542f");
  poly.setAttribute("data-role", ego.role);
  if (selected) poly.setAttribute("data-selected", "true");
  poly.style.cursor = "pointer";
  poly.addEventListener("click", () => selectEgo(ego.id));
  const label = `${ego.id} rho_e ${fmt(ego.rho_e, 2)}`;
  const top = Math.max(...corners(sample).map((p) => p.y));
  const t = text(g, f.sx(sample.x).toFixed(2), (f.sy(top) - 3).toFixed(2), label,
    { class: "ego-label", "text-anchor": "middle", "data-id": ego.id,
      "data-rho": ego.rho_e === null || ego.rho_e === undefined ? "" : String(ego.rho_e) });
  if (selected) t.setAttribute("font-weight", "bold");
}

/** The step's vehicles: the others grey, the ego highlighted. A run with several egos
 * draws each in the ego style where its own record has it at the step's time (`near`:
 * the other egos' samples then), and none of them among the others. */
function drawVehicles(f, step) {
  const g = el("g", { class: "vehicles" }, f.plot);
  const r = state.run;
  const egos = r && r.egos && r.egos.length > 1 ? r.egos : null;
  const isEgo = (id) => egos && egos.some((e) => e.id === id);
  for (const o of step.others || []) if (!isEgo(o.id)) drawVehicle(f, g, o, "other", "#8a94a6");
  if (!egos) {
    drawVehicle(f, g, Object.assign({ id: "ego" }, step.ego), "ego", "#e8542f");
    return g;
  }
  for (const e of egos) {
    if (e.id === r.ego) drawEgo(f, g, e, step.ego, true);
    else if (r.near && r.near.has(e.id)) drawEgo(f, g, e, r.near.get(e.id).ego, false);
  }
  return g;
}

/** The step's corridor boundaries as network points: the trace records the corridor in
 * the road frame (s, d); the frames route adds it converted with the run's road
 * (`corridor_network`). Without it (a run stored before the road was kept) the road is
 * taken as its own frame, as the built-in straight roads are (s = x, d = y). */
function corridorPoints(step) {
  const c = step.corridor;
  if (!c || !c.x || !c.x.length) return null;
  const n = step.corridor_network;
  if (n && n.upper && n.lower) return { upper: n.upper.map(pt), lower: n.lower.map(pt) };
  return {
    upper: c.x.map((x, i) => ({ x, y: c.upper[i] })),
    lower: c.x.map((x, i) => ({ x, y: c.lower[i] })),
  };
}

function drawCorridor(f, step) {
  const c = corridorPoints(step);
  if (!c) return null;
  const g = el("g", { class: "corridor" }, f.plot);
  const px = (p) => `${f.sx(p.x).toFixed(2)},${f.sy(p.y).toFixed(2)}`;
  el("polygon", { points: c.upper.map(px).concat(c.lower.map(px).reverse()).join(" "),
    fill: "rgba(46,139,87,0.18)", stroke: "none" }, g);
  for (const side of ["upper", "lower"]) {
    polyline(f, "corridor-" + side, c[side].map((p) => p.x), c[side].map((p) => p.y), "#2e8b57",
      { "stroke-width": 1.4 }).setAttribute("data-kind", "corridor");
  }
  return g;
}

/** The ego's planned horizon at the step (the MPC's predicted positions) as network
 * points: the trace records it in the road frame (`plan`, [s, d] pairs); the frames route
 * adds it converted with the run's road (`plan_network`). Without it the road is taken as
 * its own frame, as for the corridor. */
function planPoints(step) {
  const n = step.plan_network;
  if (Array.isArray(n) && n.length) return n.map(pt);
  return Array.isArray(step.plan) ? step.plan.map(pt) : [];
}

function drawPlan(f, step) {
  const ps = planPoints(step);
  if (ps.length < 2) return null;
  const g = polyline(f, "plan", ps.map((p) => p.x), ps.map((p) => p.y), "#8e44ad",
    { "stroke-width": 2, "stroke-dasharray": "4 2" });
  g.setAttribute("data-kind", "plan");
  for (const p of ps) el("circle", { cx: f.sx(p.x).toFixed(2), cy: f.sy(p.y).toFixed(2), r: 1.6, fill: "#8e44ad" }, g);
  return g;
}

/** The constrained Delaunay triangles of the step, when the trace holds them (`triangles`,
 * or `channel` as a list of triangles or `{triangles}`): each a list of three points,
 * [x, y] or {x, y}. */
function stepTriangles(step) {
  let t = step.triangles;
  if (!t && step.channel) t = Array.isArray(step.channel) ? step.channel : step.channel.triangles;
  return Array.isArray(t) ? t : [];
}

function drawTriangles(f, step) {
  const tris = stepTriangles(step);
  if (!tris.length) return null;
  const g = el("g", { class: "triangles", "data-n": tris.length }, f.plot);
  for (const tri of tris) {
    const ps = (Array.isArray(tri) ? tri : [tri.a, tri.b, tri.c]).map(pt);
    el("polygon", { points: ps.map((p) => `${f.sx(p.x).toFixed(2)},${f.sy(p.y).toFixed(2)}`).join(" "),
      fill: "none", stroke: "#6c7bd1", "stroke-width": 0.6 }, g);
  }
  return g;
}

// ---------------------------------------------------------------------------------------
// Runs list, launch form, live view

async function loadScenarios() {
  const list = await api("/api/scenarios");
  state.scenarios = list;
  const sel = $("f-scenario");
  sel.innerHTML = "";
  for (const s of list) {
    const o = document.createElement("option");
    o.value = s.name; o.textContent = s.name; o.title = s.description;
    sel.appendChild(o);
  }
  if (list.some((s) => s.name === "paper-medium")) sel.value = "paper-medium";
}

function runLabel(r) {
  const q = r.request || {};
  const agg = q.aggressiveness === undefined ? "" : ` rho ${q.aggressiveness}`;
  return `${q.scenario || "custom"} · ${q.controller || ""} · ${q.world || ""} · seed ${q.seed}${agg}`;
}

async function refreshRuns() {
  try {
    const list = await api("/api/runs?limit=100");
    state.runs = list.runs;
    showError($("global-error"), null);
  } catch (e) {
    showError($("global-error"), e);
    return;
  }
  const ul = $("run-list");
  ul.innerHTML = "";
  for (const r of state.runs) {
    const li = document.createElement("li");
    li.dataset.id = r.id;
    li.dataset.status = r.status;
    if (state.run && state.run.view.id === r.id) li.classList.add("selected");
    const badge = document.createElement("span");
    badge.className = `status ${r.status}`;
    badge.textContent = r.status;
    li.appendChild(badge);
    li.appendChild(document.createTextNode(" " + runLabel(r)));
    li.title = r.id;
    li.tabIndex = 0;
    li.addEventListener("click", () => openRun(r.id));
    li.addEventListener("keydown", (e) => { if (e.key === "Enter") openRun(r.id); });
    ul.appendChild(li);
  }
  fillCompareSelects();
  fillLevelsSelect();
}

function formRequest() {
  const body = {
    scenario: $("f-scenario").value,
    controller: $("f-controller").value,
    lane_rule: $("f-lane-rule").value,
    world: $("f-world").value,
  };
  body.aggressiveness = $("f-agg-fixed").checked ? numberOrText($("f-agg-value").value) : "auto";
  body.seed = numberOrText($("f-seed").value);
  body.duration_s = numberOrText($("f-duration").value);
  return body;
}

// What the user typed, as a number when it is one; otherwise as typed, so the API names
// the field at fault instead of the page guessing.
function numberOrText(s) {
  const t = String(s).trim();
  if (t !== "" && Number.isFinite(Number(t))) return Number(t);
  return t === "" ? null : t;
}

async function launch(ev) {
  ev.preventDefault();
  const err = $("launch-error");
  showError(err, null);
  for (const i of document.querySelectorAll("#launch-form [aria-invalid]")) i.removeAttribute("aria-invalid");
  try {
    const accepted = await api("/api/runs", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify(formRequest()),
    });
    await refreshRuns();
    follow(accepted.id);
  } catch (e) {
    showError(err, e);
    const byField = { seed: "f-seed", scenario: "f-scenario", controller: "f-controller",
    lane_rule: "f-lane-rule",
      world: "f-world", duration_s: "f-duration", aggressiveness: "f-agg-value" };
    if (e.field && byField[e.field]) $(byField[e.field]).setAttribute("aria-invalid", "true");
  }
}

function setFlag(id, on, label) {
  const f = $(id);
  f.classList.toggle("on", !!on);
  if (label) f.textContent = label;
}

function showProgress(p) {
  const frac = p.total_steps ? Math.min(1, (p.step + 1) / p.total_steps) : 0;
  $("live-progress").value = frac;
  $("live-text").textContent = `step ${p.step + 1} of ${p.total_steps}, t = ${fmt(p.t)} s (${Math.round(frac * 100)} %)`;
  setFlag("flag-intention", p.lc_intention);
  setFlag("flag-safety", p.lc_safety);
  setFlag("flag-decision", p.decision === "lane_change", p.decision);
}

async function finished(id, f) {
  stopLive();
  $("live-status").textContent = `finished: ${f.status}${f.error ? " (" + f.error + ")" : ""}`;
  if (f.status === "succeeded") {
    $("live-progress").value = 1;
    $("live-text").textContent = "every step done (100 %)";
  }
  await refreshRuns();
  if (f.status === "succeeded") await openRun(id);
}

function stopLive() {
  if (state.live) {
    if (state.live.es) state.live.es.close();
    if (state.live.timer) clearInterval(state.live.timer);
  }
  state.live = null;
}

/** The live view of a queued or running run: the event stream (or, with a token, which
 * EventSource cannot send, polling). */
function follow(id) {
  stopLive();
  $("live").hidden = false;
  $("live-id").textContent = id;
  $("live-progress").value = 0;
  $("live-text").textContent = "queued";
  $("live-status").textContent = "running";
  setFlag("flag-intention", false);
  setFlag("flag-safety", false);
  setFlag("flag-decision", false, "lane_keep");
  const live = { id };
  state.live = live;
  const poll = () => {
    live.timer = setInterval(async () => {
      try {
        const r = await api(`/api/runs/${id}`);
        if (r.progress) showProgress(r.progress);
        if (!["queued", "running"].includes(r.status)) await finished(id, r);
      } catch (e) { showError($("global-error"), e); }
    }, 500);
  };
  if ($("token").value.trim()) { poll(); return; }
  const es = new EventSource(`/api/runs/${id}/events`);
  live.es = es;
  es.addEventListener("progress", (e) => showProgress(JSON.parse(e.data)));
  es.addEventListener("status", (e) => finished(id, JSON.parse(e.data)));
  es.onerror = () => {
    if (state.live !== live) return;
    es.close();
    live.es = null;
    poll();
  };
}

// ---------------------------------------------------------------------------------------
// A finished run: its figures

/** Where a run's record of one ego is read: the run's own routes for its main ego (or a
 * run without a list of egos), `/egos/{ego}` for a fleet ego. */
function recordPath(id, egos, ego) {
  const e = egos.find((x) => x.id === ego);
  return e && e.role === "fleet" ? `/api/runs/${id}/egos/${encodeURIComponent(ego)}` : `/api/runs/${id}`;
}

/** Show another ego's record of the open run in its figures. */
function selectEgo(ego) {
  const r = state.run;
  if (!r || ego === r.ego) return;
  openRun(r.view.id, ego);
}

function fillEgoSelect(egos, ego) {
  const sel = $("run-ego");
  sel.innerHTML = "";
  for (const e of egos) {
    const o = document.createElement("option");
    o.value = e.id;
    o.textContent = `${e.id} (${e.role === "ego" ? "main ego" : "fleet"}, ${e.driver}, rho_e ${fmt(e.rho_e, 2)})`;
    sel.appendChild(o);
  }
  sel.value = ego || "";
  $("run-ego-box").hidden = egos.length < 2;
}

async function openRun(id, ego) {
  const view = await api(`/api/runs/${id}`).catch((e) => { showError($("global-error"), e); return null; });
  if (!view) return;
  for (const li of document.querySelectorAll("#run-list li")) li.classList.toggle("selected", li.dataset.id === id);
  if (view.status === "queued" || view.status === "running") { follow(id); return; }
  stopPlay();
  $("run").hidden = false;
  $("run-id").textContent = id;
  // Which run (and ego) the figures show, once they are drawn (until then, the previous's).
  $("run").dataset.loaded = "";
  $("run").dataset.ego = "";
  // A run that failed at a step keeps its trace up to the failure (and a summary of it).
  const failedWithRecord = view.status === "failed" && view.summary;
  if (view.status !== "succeeded" && !failedWithRecord) {
    state.run = null;
    for (const s of document.querySelectorAll("#run svg")) clear(s);
    $("run-summary").textContent = `${view.status}: ${view.error || "no trace"}`;
    return;
  }
  // The run's egos (one for most runs); an older server without the route has none listed.
  const listed = await api(`/api/runs/${id}/egos`).catch(() => null);
  const egos = (listed && listed.egos) || [];
  const main = egos.find((e) => e.role === "ego");
  if (!egos.some((e) => e.id === ego)) ego = main ? main.id : null;
  const record = egos.find((e) => e.id === ego) || null;
  const base = recordPath(id, egos, ego);
  fillEgoSelect(egos, ego);
  let series;
  try {
    series = await api(`${base}/series?fields=${RUN_FIELDS.join(",")}&max_points=${MAX_POINTS}`);
  } catch (e) {
    $("run-summary").textContent = "";
    showError($("global-error"), e);
    return;
  }
  const t = series.fields.t;
  const n = series.steps;
  const dt = t.length > 1 ? (t[t.length - 1] - t[0]) / (series.indices[series.indices.length - 1] - series.indices[0]) : 0.05;
  const maxLane = Math.max(0, ...series.fields.lane.filter((v) => v !== null));
  state.run = { view, series, frames: new Map(), steps: n, dt, t0: t[0], maxLane, pending: null,
    egos, ego, base, others: new Map(), near: null };
  const s = (record && record.role === "fleet" ? record.summary : view.summary) || {};
  $("run-summary").textContent =
    (failedWithRecord ? `failed: ${view.error} — the trace up to the failure: ` : "") +
    (egos.length > 1 ? `ego ${ego} (${record.role === "ego" ? "main ego" : "fleet"}, ${record.driver}) of ${egos.length}: ` : "") +
    `${runLabel(view)} — ${n} steps; rho_e ${fmt(s.rho_e, 4)} (${s.level || "-"}), ${s.decision || "-"}; ` +
    `intention ${fmt(s.t_intention)} s at x = ${fmt(s.x_intention, 1)} m; lane change done ${fmt(s.t_lane_change_done)} s; ` +
    (s.t_arrived !== null && s.t_arrived !== undefined ? `arrived at the route's end ${fmt(s.t_arrived)} s; ` : "") +
    `min gap ${fmt(s.min_gap_m)} m; collisions ${s.collisions}`;
  const slider = $("slider");
  slider.max = Math.max(0, n - 1);
  const intention = series.indices[series.fields.lc_intention.findIndex((v) => v === 1)];
  slider.value = intention !== undefined ? intention : 0;
  drawSeriesFigures();
  await showInstant(+slider.value);
  if (state.run && state.run.view.id === id) {
    $("run").dataset.ego = ego || "";
    $("run").dataset.loaded = id;
  }
}

function timeOf(index) {
  const r = state.run;
  return r.t0 + index * r.dt;
}

async function frameAt(index) {
  const r = state.run;
  if (r.frames.has(index)) return r.frames.get(index);
  const from = timeOf(Math.max(0, index - 10)) - r.dt / 2;
  const to = timeOf(index + FRAME_WINDOW) + r.dt / 2;
  const got = await api(`${r.base}/frames?from=${from}&to=${to}&limit=${FRAME_WINDOW + 20}`);
  if (state.run !== r) return null;
  got.frames.forEach((f, k) => r.frames.set(got.first_index + k, f));
  // Keep the cache bounded on long runs.
  if (r.frames.size > 4000) {
    for (const k of r.frames.keys()) if (Math.abs(k - index) > 2000) r.frames.delete(k);
  }
  return r.frames.get(index) || null;
}

async function showInstant(index) {
  const r = state.run;
  if (!r) return;
  let step;
  try {
    step = await frameAt(index);
  } catch (e) { showError($("global-error"), e); return; }
  if (!step || state.run !== r) return;
  if (r.egos.length > 1) {
    let near;
    try { near = await otherEgosAt(step.t); } catch (e) { showError($("global-error"), e); return; }
    if (state.run !== r) return;
    r.near = near;
  }
  $("slider-time").textContent = `${fmt(step.t)} s`;
  drawReplay(step);
  drawFig8(step);
  for (const id of ["fig-9-time", "fig-9-speed", "fig-u", "fig-gaps", "fig-plc"]) cursor(id, step.t);
  cursor("fig-9-x", step.ego.x);
}

/** The step of each other ego of the open run at time `t`, from its own record (the run's
 * clock is shared: every ego's `t` counts from the main ego's takeover); an ego without a
 * step at `t` (not yet departed, or arrived) is left out. Each ego's record is fetched a
 * window at a time, as the selected one's. */
async function otherEgosAt(t) {
  const r = state.run;
  const out = new Map();
  const half = r.dt / 2;
  await Promise.all(r.egos.filter((e) => e.id !== r.ego && e.trace_stored).map(async (e) => {
    let w = r.others.get(e.id);
    if (!w || t < w.from || t > w.to) {
      const from = t - 10 * r.dt, to = t + FRAME_WINDOW * r.dt;
      const got = await api(`${recordPath(r.view.id, r.egos, e.id)}/frames?from=${from}&to=${to}&limit=${FRAME_WINDOW + 20}`);
      w = { from: from + half, to: to - half, frames: got.frames };
      r.others.set(e.id, w);
    }
    const step = w.frames.find((s) => Math.abs(s.t - t) < half);
    if (step) out.set(e.id, step);
  }));
  return out;
}

/** A vertical line at the slider's instant on a time (or x) plot. */
function cursor(svgId, v) {
  const svg = $(svgId);
  const plot = svg.querySelector("g.plot");
  if (!plot) return;
  let line = plot.querySelector("line.cursor");
  const x0 = +plot.dataset.x0, x1 = +plot.dataset.x1;
  const px = +plot.dataset.left + ((v - x0) / (x1 - x0)) * +plot.dataset.width;
  if (!line) line = el("line", { class: "cursor", stroke: "#e8542f", "stroke-width": 1, "stroke-dasharray": "3 3" }, plot);
  line.setAttribute("x1", px); line.setAttribute("x2", px);
  line.setAttribute("y1", plot.dataset.top); line.setAttribute("y2", +plot.dataset.top + +plot.dataset.height);
}

/** The y range the lanes cover; with `xr`, only where they are within x in xr (a road
 * that bends away is not squeezed into the window). */
function laneYRange(lanes, xr) {
  let lo = Infinity, hi = -Infinity;
  const add = (y, w) => { lo = Math.min(lo, y - w / 2); hi = Math.max(hi, y + w / 2); };
  for (const l of lanes) {
    const ps = l.shape.map(pt);
    for (let i = 0; i < ps.length; i++) {
      const p = ps[i];
      if (!xr || (p.x >= xr[0] && p.x <= xr[1])) add(p.y, l.width);
      const q = ps[i + 1];
      if (!xr || !q) continue;
      // Where the segment p-q crosses the window's edges.
      for (const x of xr) {
        if ((p.x - x) * (q.x - x) < 0) add(p.y + ((x - p.x) / (q.x - p.x)) * (q.y - p.y), l.width);
      }
    }
  }
  if (!Number.isFinite(lo)) return xr ? laneYRange(lanes) : [-1, 1];
  return [lo - 0.5, hi + 0.5];
}

function drawReplay(step) {
  const svg = $("fig-replay");
  const { W, H } = viewSize(svg);
  const r = state.run;
  const lanesAll = roadLanes(r.view, [step.ego.x - 200, step.ego.x + 400]);
  let [y0, y1] = laneYRange(lanesAll, [step.ego.x - 60, step.ego.x + 120]);
  // Equal scales on x and y: the window follows the ego.
  const plotW = W - 72, plotH = H - 56;
  let span = (plotW / plotH) * (y1 - y0);
  let x0 = step.ego.x - span * 0.3;
  // With other egos of the run close by (within the road's 200 m), the window holds them
  // too: centred on them all, and wider (the y range grown alike) when they need it.
  const near = [...((r.near && r.near.values()) || [])].map((s) => s.ego.x)
    .filter((x) => Math.abs(x - step.ego.x) < 200);
  if (near.length) {
    const lo = Math.min(step.ego.x, ...near) - 10, hi = Math.max(step.ego.x, ...near) + 10;
    if (hi - lo > span) {
      const grow = ((hi - lo) / span - 1) * (y1 - y0) / 2;
      [y0, y1] = [y0 - grow, y1 + grow];
      span = hi - lo;
    }
    x0 = (lo + hi) / 2 - span / 2;
  }
  const f = frame(svg, { xDomain: [x0, x0 + span], yDomain: [y0, y1], title: `Replay at t = ${fmt(step.t)} s`,
    xLabel: "x (m)", yLabel: "y (m)", yTicks: 3 });
  drawRoad(f, lanesAll);
  drawCorridor(f, step);
  drawTriangles(f, step);
  drawVehicles(f, step);
  drawPlan(f, step);
  legend(f, [{ name: "corridor", color: "#2e8b57" }, { name: "planned horizon", color: "#8e44ad", dash: "4 2" }]);
}

function drawFig8(step) {
  const r = state.run;
  const xs = r.series.fields.x, ys = r.series.fields.y;
  const xr = extent(xs.concat((step.others || []).map((o) => o.x)), 0.03);
  const lanes = roadLanes(r.view, xr);
  const f = frame($("fig-8"), { xDomain: xr, yDomain: laneYRange(lanes, xr),
    title: `Fig. 8: the ego's trajectory, the vehicles and the corridor at t = ${fmt(step.t)} s`,
    xLabel: "x (m)", yLabel: "y (m)", yTicks: 4 });
  drawRoad(f, lanes);
  drawTriangles(f, step);
  drawCorridor(f, step);
  const traj = polyline(f, "trajectory", xs, ys, "#1f5fbf", { "stroke-width": 1.8 });
  traj.setAttribute("data-kind", "trajectory");
  drawVehicles(f, step);
  drawPlan(f, step);
  legend(f, [{ name: "ego trajectory", color: "#1f5fbf" }, { name: "corridor", color: "#2e8b57" },
    { name: "planned horizon", color: "#8e44ad", dash: "4 2" }]);
}

/** Fig. 9's flags over `xs` (each flag offset by its row: LK_safety 0, LC_safety 1,
 * LC_intention 2; on = row + 0.8). */
function flagChart(svg, F, xs, o) {
  const flag = (v, off) => v.map((a) => (a === null ? null : a * 0.8 + off));
  const f = lineChart(svg, Object.assign({
    yLabel: "flag", yDomain: [-0.2, 3.4], yTicks: 3,
    yTickFormat: () => "",
    series: [
      { name: "lk_safety", label: "LK_safety", x: xs, y: flag(F.lk_safety, 0), color: COLORS[2] },
      { name: "lc_safety", label: "LC_safety", x: xs, y: flag(F.lc_safety, 1), color: COLORS[1] },
      { name: "lc_intention", label: "LC_intention", x: xs, y: flag(F.lc_intention, 2), color: COLORS[0] },
    ],
  }, o));
  for (const [off, name] of [[0, "LK_safety"], [1, "LC_safety"], [2, "LC_intention"]]) {
    text(f.svg, f.m.l + 4, f.sy(off + 0.4) + 4, name, { class: "flag-label" });
  }
  return f;
}

/** Fig. 9's speed: the ego's v_x against the target speed (the preceding car's). */
function speedChart(svg, F, o) {
  return lineChart(svg, Object.assign({
    xLabel: "t (s)", yLabel: "m/s",
    series: [
      { name: "vx", label: "ego v_x", x: F.t, y: F.vx },
      { name: "v_preceding", label: "target (preceding car)", x: F.t, y: F.v_preceding, dash: "5 3" },
    ],
  }, o));
}

function drawSeriesFigures() {
  const r = state.run;
  const F = r.series.fields;
  const t = F.t, x = F.x;
  flagChart($("fig-9-time"), F, t, { xLabel: "t (s)",
    title: "Fig. 9: LC_intention, LC_safety, LK_safety over time" });
  flagChart($("fig-9-x"), F, x, { xLabel: "x (m)",
    title: "Fig. 9: the same flags over the ego's longitudinal position" });
  speedChart($("fig-9-speed"), F, {
    title: "Fig. 9: the ego's speed against the target speed (the preceding car's; the trace has no v_target)",
  });
  lineChart($("fig-u"), {
    title: "U (Eq. 3) against the thresholds U_B (Eq. 4) and U_C (Eq. 5)", xLabel: "t (s)", yLabel: "U",
    series: [
      { name: "u", label: "U", x: t, y: F.u },
      { name: "u_b", label: "U_B", x: t, y: F.u_b, dash: "5 3" },
      { name: "u_c", label: "U_C", x: t, y: F.u_c, dash: "2 3" },
    ],
  });
  lineChart($("fig-gaps"), {
    title: "Critical gaps G_l, G_f (Eq. 6) against the real lead and lag gaps", xLabel: "t (s)", yLabel: "m",
    series: [
      { name: "g_l", label: "G_l", x: t, y: F.g_l, dash: "5 3", color: COLORS[0] },
      { name: "gap_lead", label: "lead gap", x: t, y: F.gap_lead, color: COLORS[0] },
      { name: "g_f", label: "G_f", x: t, y: F.g_f, dash: "5 3", color: COLORS[1] },
      { name: "gap_lag", label: "lag gap", x: t, y: F.gap_lag, color: COLORS[1] },
    ],
  });
  lineChart($("fig-plc"), {
    title: "P(LC) (Eq. 7); the lane change is judged safe above 0.5", xLabel: "t (s)", yLabel: "P(LC)",
    yDomain: [0, 1.05],
    series: [
      { name: "p_lc", label: "P(LC)", x: t, y: F.p_lc },
      { name: "half", label: "0.5", x: [t[0], t[t.length - 1]], y: [0.5, 0.5], dash: "2 3", color: "#999" },
    ],
  });
}

// Playback: one step per period of the trace, in real time.
function stopPlay() {
  if (state.playing) clearInterval(state.playing);
  state.playing = null;
  $("play").textContent = "Play";
}

function togglePlay() {
  if (state.playing) { stopPlay(); return; }
  if (!state.run) return;
  const slider = $("slider");
  if (+slider.value >= +slider.max) slider.value = 0;
  $("play").textContent = "Pause";
  let busy = false;
  state.playing = setInterval(async () => {
    if (busy) return;
    busy = true;
    const next = Math.min(+slider.max, +slider.value + 1);
    slider.value = next;
    await showInstant(next);
    busy = false;
    if (next >= +slider.max) stopPlay();
  }, Math.max(20, (state.run.dt || 0.05) * 1000));
}

// ---------------------------------------------------------------------------------------
// Fig. 9 for several runs (aggressiveness levels) side by side

const LEVEL_FIELDS = ["t", "x", "vx", "v_preceding", "lc_intention", "lc_safety", "lk_safety"];

function fillLevelsSelect() {
  const sel = $("levels-runs");
  const keep = new Set([...sel.selectedOptions].map((o) => o.value));
  sel.innerHTML = "";
  for (const r of state.runs.filter((r) => r.status === "succeeded" && r.keep_trace)) {
    const o = document.createElement("option");
    o.value = r.id; o.textContent = `${runLabel(r)} (${r.id.slice(0, 7)})`;
    o.selected = keep.has(r.id);
    sel.appendChild(o);
  }
}

/** A run's rho_e: the fixed value it ran with, else the one it estimated. */
function runRho(view) {
  const a = view.request && view.request.aggressiveness;
  if (typeof a === "number") return a;
  const s = view.summary;
  return s && typeof s.rho_e === "number" ? s.rho_e : null;
}

/** Fig. 9 of each run in `ids`, one column per run ordered by rho_e, on shared axes. */
async function drawLevels(ids) {
  const err = $("levels-error");
  showError(err, null);
  if (!ids.length) { showError(err, new Error("pick finished runs (several, to compare their levels)")); return; }
  let runs;
  try {
    runs = await Promise.all(ids.map(async (id) => {
      const [view, series] = await Promise.all([api(`/api/runs/${id}`),
        api(`/api/runs/${id}/series?fields=${LEVEL_FIELDS.join(",")}&max_points=${MAX_POINTS}`)]);
      return { id, view, series };
    }));
  } catch (e) { showError(err, e); return; }
  runs.sort((a, b) => (runRho(a.view) ?? Infinity) - (runRho(b.view) ?? Infinity));
  const all = (k) => [].concat(...runs.map((r) => r.series.fields[k]));
  const tDomain = extent(all("t"), 0), xDomain = extent(all("x"), 0);
  const vDomain = extent(all("vx").concat(all("v_preceding")));
  const box = $("levels-figures");
  box.innerHTML = "";
  runs.forEach((r, k) => {
    const col = document.createElement("div");
    col.className = "level";
    col.dataset.run = r.id;
    const rho = runRho(r.view);
    col.dataset.rho = rho === null ? "" : String(rho);
    const h = document.createElement("h4");
    const q = r.view.request || {};
    const how = typeof q.aggressiveness === "number" ? "fixed" : `estimated, ${(r.view.summary || {}).level || "-"}`;
    h.textContent = `rho_e ${fmt(rho, 2)} (${how}) · ${q.controller || ""} · ${q.scenario || "custom"} · seed ${q.seed} (${r.id.slice(0, 7)})`;
    col.appendChild(h);
    const svg = (kind, label, height) => {
      const e = document.createElementNS(SVG_NS, "svg");
      e.id = `fig-9-level-${k}-${kind}`;
      e.setAttribute("viewBox", `0 0 440 ${height}`);
      e.setAttribute("role", "img");
      e.setAttribute("aria-label", `${label}, rho_e ${fmt(rho, 2)}`);
      col.appendChild(e);
      return e;
    };
    const F = r.series.fields;
    flagChart(svg("time", "flags over time", 200), F, F.t, { xLabel: "t (s)", xDomain: tDomain, title: "Flags over t" });
    flagChart(svg("x", "flags over x", 200), F, F.x, { xLabel: "x (m)", xDomain: xDomain, title: "Flags over x" });
    speedChart(svg("speed", "speed against target speed", 200), F, { xDomain: tDomain, yDomain: vDomain,
      title: "Speed against the target speed" });
    box.appendChild(col);
  });
  box.dataset.runs = runs.map((r) => r.id).join(",");
}

async function drawLevelsOfSweep() {
  const s = state.sweep;
  if (!s) return;
  if (!s.view.request.keep_traces) {
    showError($("levels-error"), new Error(
      `sweep ${s.view.id} kept its runs' summaries only (keep_traces: false): no trace to draw Fig. 9 from`));
    $("levels").scrollIntoView();
    return;
  }
  const ids = s.view.runs.filter((r) => r.status === "succeeded").map((r) => r.id);
  const sel = $("levels-runs");
  for (const o of sel.options) o.selected = ids.includes(o.value);
  await drawLevels(ids);
  $("levels").scrollIntoView();
}

// ---------------------------------------------------------------------------------------
// Fig. 10: two runs

function fillCompareSelects() {
  const done = state.runs.filter((r) => r.status === "succeeded");
  for (const [id, pick] of [["cmp-a", 0], ["cmp-b", 1]]) {
    const sel = $(id);
    const keep = sel.value;
    sel.innerHTML = "";
    for (const r of done) {
      const o = document.createElement("option");
      o.value = r.id; o.textContent = `${runLabel(r)} (${r.id.slice(0, 7)})`;
      sel.appendChild(o);
    }
    if (keep && done.some((r) => r.id === keep)) sel.value = keep;
    else if (done[pick]) sel.value = done[pick].id;
  }
}

async function compare(ev) {
  ev.preventDefault();
  const a = $("cmp-a").value, b = $("cmp-b").value;
  const err = $("compare-error");
  showError(err, null);
  if (!a || !b) { showError(err, new Error("pick two finished runs")); return; }
  try {
    const q = "fields=t,x,y,r,force_y&max_points=" + MAX_POINTS;
    const [sa, sb] = await Promise.all([api(`/api/runs/${a}/series?${q}`), api(`/api/runs/${b}/series?${q}`)]);
    const label = (id) => { const r = state.runs.find((x) => x.id === id); return r ? `${r.request.controller} (${id.slice(0, 7)})` : id; };
    $("compare-figures").hidden = false;
    lineChart($("fig-10-y"), {
      title: "Fig. 10: trajectories y(x)", xLabel: "x (m)", yLabel: "y (m)",
      series: [{ name: "A", label: "A: " + label(a), x: sa.fields.x, y: sa.fields.y },
               { name: "B", label: "B: " + label(b), x: sb.fields.x, y: sb.fields.y, dash: "5 3" }],
    });
    lineChart($("fig-10-f"), {
      title: "Fig. 10: lateral repulsive force F_y = -dP^r/dy (Eq. 10) at the ego along x",
      xLabel: "x (m)", yLabel: "F_y (1/m)",
      series: [{ name: "A", label: "A: " + label(a), x: sa.fields.x, y: sa.fields.force_y },
               { name: "B", label: "B: " + label(b), x: sb.fields.x, y: sb.fields.force_y, dash: "5 3" }],
    });
    lineChart($("fig-10-r"), {
      title: "Fig. 10: yaw rate r(t)", xLabel: "t (s)", yLabel: "r (rad/s)",
      series: [{ name: "A", label: "A: " + label(a), x: sa.fields.t, y: sa.fields.r },
               { name: "B", label: "B: " + label(b), x: sb.fields.t, y: sb.fields.r, dash: "5 3" }],
    });
  } catch (e) { showError(err, e); }
}

// ---------------------------------------------------------------------------------------
// Sweeps

const SWEEP_METRICS = ["rho_e", "t_intention", "x_intention", "t_decision", "t_lane_departure",
  "t_lane_change_done", "t_arrived", "collisions", "min_gap_m", "min_ttc_s", "max_abs_yaw_rate",
  "max_abs_yaw_accel", "max_abs_lat_accel", "controller_fallbacks"];
const SWEEP_COLUMNS = ["id", "status", "scenario", "controller", "aggressiveness", "seed", "penetration",
  "decision"]
  .concat(SWEEP_METRICS);

async function refreshSweeps() {
  let list;
  try { list = await api("/api/sweeps?limit=50"); } catch (e) { showError($("global-error"), e); return; }
  const ul = $("sweep-list");
  ul.innerHTML = "";
  for (const s of list.sweeps) {
    const li = document.createElement("li");
    li.dataset.id = s.id;
    li.tabIndex = 0;
    li.textContent = `${s.id.slice(0, 9)} · ${s.finished}/${s.total} finished · ${(s.request.scenarios || []).join(", ")}`;
    li.addEventListener("click", () => openSweep(s.id));
    li.addEventListener("keydown", (e) => { if (e.key === "Enter") openSweep(s.id); });
    ul.appendChild(li);
  }
}

function sweepValue(row, col) {
  if (["id", "status", "scenario", "controller", "aggressiveness", "seed", "penetration"].includes(col)) {
    return row[col];
  }
  return row.summary ? row.summary[col] : null;
}

async function openSweep(id) {
  let sweep;
  try { sweep = await api(`/api/sweeps/${id}`); } catch (e) { showError($("global-error"), e); return; }
  state.sweep = { view: sweep, sort: { col: "seed", dir: 1 } };
  $("sweep").hidden = false;
  $("sweep-id").textContent = id;
  const a = sweep.aggregates;
  $("sweep-counts").textContent = `${sweep.finished} of ${sweep.total} finished; ` +
    Object.entries(sweep.counts).filter(([, n]) => n).map(([k, n]) => `${k} ${n}`).join(", ") +
    `; lane changes ${a.lane_changes}, collisions ${a.collisions}, min gap mean ${fmt(a.min_gap_m.mean)} m`;
  const sel = $("sweep-metric");
  if (!sel.options.length) {
    for (const m of SWEEP_METRICS) {
      const o = document.createElement("option"); o.value = m; o.textContent = m; sel.appendChild(o);
    }
    sel.value = "min_gap_m";
  }
  drawSweep();
  drawPenetration();
}

function drawSweep() {
  const s = state.sweep;
  if (!s) return;
  const { col, dir } = s.sort;
  const rows = s.view.runs.slice().sort((a, b) => {
    const va = sweepValue(a, col), vb = sweepValue(b, col);
    if (va === vb) return 0;
    if (va === null || va === undefined) return 1;
    if (vb === null || vb === undefined) return -1;
    return (va < vb ? -1 : 1) * dir;
  });
  const table = $("sweep-table");
  const thead = table.tHead, tbody = table.tBodies[0];
  thead.innerHTML = ""; tbody.innerHTML = "";
  const tr = thead.insertRow();
  for (const c of SWEEP_COLUMNS) {
    const th = document.createElement("th");
    th.textContent = c; th.scope = "col"; th.tabIndex = 0;
    if (c === col) th.setAttribute("aria-sort", dir > 0 ? "ascending" : "descending");
    const sortBy = () => { s.sort = { col: c, dir: c === col ? -dir : 1 }; drawSweep(); };
    th.addEventListener("click", sortBy);
    th.addEventListener("keydown", (e) => { if (e.key === "Enter") sortBy(); });
    tr.appendChild(th);
  }
  for (const r of rows) {
    const row = tbody.insertRow();
    for (const c of SWEEP_COLUMNS) {
      const v = sweepValue(r, c);
      const td = row.insertCell();
      td.textContent = typeof v === "number" && !Number.isInteger(v) ? v.toFixed(3) : (v === null || v === undefined ? "-" : String(v));
      if (c === "id") { td.style.cursor = "pointer"; td.addEventListener("click", () => openRun(r.id)); }
    }
  }
  const metric = $("sweep-metric").value;
  const xs = rows.map((_, i) => i + 1);
  const ys = rows.map((r) => { const v = sweepValue(r, metric); return typeof v === "number" ? v : null; });
  const f = lineChart($("fig-sweep"), {
    title: `${metric} across the sweep's runs (in the table's order, sorted by ${col})`,
    xLabel: "run (row of the table)", yLabel: metric, xDomain: [0.5, Math.max(1.5, rows.length + 0.5)],
    series: [{ name: metric, x: xs, y: ys }],
  });
  const g = f.plot.querySelector("g.series");
  xs.forEach((x, i) => { if (ys[i] !== null) el("circle", { cx: f.sx(x), cy: f.sy(ys[i]), r: 3, fill: COLORS[0] }, g); });
}

const SUMO_MODEL_LABELS = { "sumo": "SUMO LC2013", "sumo-sl2015": "SUMO SL2015" };

/** A penetration sweep's figure: the chosen traffic measure against the share, one series
 * per controller (the server's rows: mean and 95 % interval per share); a SUMO model that
 * ran at 0 % only is a level line across the shares, as in `lcsim report --penetration`. */
function drawPenetration() {
  const s = state.sweep;
  const p = s && s.view.penetration;
  $("sweep-penetration").hidden = !p;
  if (!p) return;
  const msel = $("pen-measure");
  if (!msel.options.length) {
    for (const m of p.measures) {
      const o = document.createElement("option"); o.value = m.key; o.textContent = m.label; msel.appendChild(o);
    }
    msel.value = "flow_veh_h";
  }
  const k = p.measures.findIndex((m) => m.key === msel.value);
  const measure = p.measures[k];
  const group = $("pen-group").value;
  const byController = new Map();
  for (const row of p.rows) {
    if (!byController.has(row.controller)) byController.set(row.controller, []);
    byController.get(row.controller).push({ share: row.share, cell: row[group][k] });
  }
  const series = [];
  for (const [controller, cells] of byController) {
    const level = controller in SUMO_MODEL_LABELS && cells.length === 1 && cells[0].share === 0;
    const label = SUMO_MODEL_LABELS[controller] || controller;
    const mean = (c) => (c.cell ? c.cell.mean : null);
    series.push(level
      ? { name: controller, label, x: [0, 1], y: [mean(cells[0]), mean(cells[0])], dash: "5 3", cells: [] }
      : { name: controller, label, x: cells.map((c) => c.share), y: cells.map(mean), cells });
  }
  const bounds = [];
  for (const sr of series) {
    for (const y of sr.y) if (y !== null) bounds.push(y);
    for (const c of sr.cells) if (c.cell && c.cell.half_width !== null) {
      bounds.push(c.cell.mean - c.cell.half_width, c.cell.mean + c.cell.half_width);
    }
  }
  const groupName = $("pen-group").selectedOptions[0].textContent;
  const f = lineChart($("fig-penetration"), {
    title: `${measure.label} of ${groupName} against the share lcsim drives (mean, 95 % interval)`,
    xLabel: "share of the other vehicles lcsim drives", yLabel: measure.label,
    xDomain: [-0.04, 1.04], yDomain: extent(bounds), series,
  });
  series.forEach((sr, i) => {
    const g = f.plot.querySelector(`g.series[data-series="${sr.name}"]`);
    const color = COLORS[i % COLORS.length];
    for (const c of sr.cells) {
      if (!c.cell) continue;
      el("circle", { cx: f.sx(c.share), cy: f.sy(c.cell.mean), r: 3.5, fill: color }, g);
      if (c.cell.half_width === null) continue;
      const lo = c.cell.mean - c.cell.half_width, hi = c.cell.mean + c.cell.half_width;
      el("line", { class: "interval", "data-share": c.share, "data-lo": lo, "data-hi": hi,
        x1: f.sx(c.share), x2: f.sx(c.share), y1: f.sy(lo), y2: f.sy(hi), stroke: color, "stroke-width": 1.4 }, g);
    }
  });
}

// ---------------------------------------------------------------------------------------

function wire() {
  $("launch-form").addEventListener("submit", launch);
  for (const r of document.querySelectorAll("input[name=agg-mode]")) {
    r.addEventListener("change", () => { $("f-agg-value").disabled = !$("f-agg-fixed").checked; });
  }
  $("runs-refresh").addEventListener("click", refreshRuns);
  $("sweeps-refresh").addEventListener("click", refreshSweeps);
  $("slider").addEventListener("input", (e) => showInstant(+e.target.value));
  $("play").addEventListener("click", togglePlay);
  $("run-ego").addEventListener("change", (e) => selectEgo(e.target.value));
  $("compare-form").addEventListener("submit", compare);
  $("levels-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    drawLevels([...$("levels-runs").selectedOptions].map((o) => o.value));
  });
  $("sweep-levels").addEventListener("click", drawLevelsOfSweep);
  $("sweep-metric").addEventListener("change", drawSweep);
  $("pen-measure").addEventListener("change", drawPenetration);
  $("pen-group").addEventListener("change", drawPenetration);
  // Enter in the token field stays on the page (the policy allows no inline handler).
  $("token-form").addEventListener("submit", (e) => e.preventDefault());
  const saved = sessionStorage.getItem("lcsim-token");
  if (saved) $("token").value = saved;
  $("token").addEventListener("change", () => {
    sessionStorage.setItem("lcsim-token", $("token").value.trim());
    init();
  });
}

/** A link to a run, such as the ones `lcsim regress` writes for each missed target
 * (`#launch?scenario=seed:445&controller=cdt-apf-mpc&world=sumo&duration_s=30`), fills
 * the launch form with it. It does not launch: a link from anywhere must not start runs;
 * the user presses Launch. A scenario the list does not name (a traffic seed) is added. */
function applyLaunchLink() {
  const prefix = "#launch?";
  if (!location.hash.startsWith(prefix)) return;
  const q = new URLSearchParams(location.hash.slice(prefix.length));
  const scenario = q.get("scenario");
  if (scenario) {
    const sel = $("f-scenario");
    if (![...sel.options].some((o) => o.value === scenario)) {
      const o = document.createElement("option");
      o.value = scenario; o.textContent = scenario;
      sel.appendChild(o);
    }
    sel.value = scenario;
  }
  for (const [key, id] of [["controller", "f-controller"], ["world", "f-world"],
    ["lane_rule", "f-lane-rule"]]) {
    const v = q.get(key);
    if (v && [...$(id).options].some((o) => o.value === v)) $(id).value = v;
  }
  if (q.get("duration_s")) $("f-duration").value = q.get("duration_s");
  // Seed 0 lets a traffic seed choose SUMO's seed, as `lcsim report` and `lcsim regress` do.
  $("f-seed").value = q.get("seed") || "0";
  $("launch-form").scrollIntoView();
}

async function init() {
  try {
    await loadScenarios();
    applyLaunchLink();
    showError($("global-error"), null);
  } catch (e) { showError($("global-error"), e); }
  await refreshRuns();
  await refreshSweeps();
  document.body.dataset.ready = "true";
}

wire();
init();
// The list follows runs started elsewhere (other tabs, sweeps, curl).
setInterval(() => { if (!document.hidden) refreshRuns(); }, 5000);
