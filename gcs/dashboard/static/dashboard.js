// drca-gcs dashboard: frames from /events (Server-Sent Events) drawn on two canvases.
// No build step and no dependency. The page state is exposed as window.__drca for tests:
//   frames (count), vehicles {id: {n, e, x, y, conflict}} as last drawn, margins, events,
//   scale_m (length of the map's scale bar).
"use strict";

// vehicle colours: no red or amber, which mean conflict and in-bound
const COLORS = ["#1565c0", "#2e7d32", "#6a1b9a", "#00838f", "#4e342e", "#283593", "#558b2f",
  "#0277bd", "#455a64", "#7b1fa2"];
const HISTORY_S = 60;
const drca = { frames: 0, vehicles: {}, margins: {}, events: [], status: null, frame: null };
window.__drca = drca;

const mapCanvas = document.getElementById("map");
const marginCanvas = document.getElementById("margins");
let view = null;           // map bounds {nMin, nMax, eMin, eMax} [m]
const seen = new Set();

function color(id) { return COLORS[(Number(id) - 1 + COLORS.length) % COLORS.length]; }
function fmt(x, digits) { return x === null || x === undefined ? "–" : Number(x).toFixed(digits); }

function onFrame(frame) {
  drca.frames += 1;
  drca.frame = frame;
  if (frame.status) drca.status = frame.status;
  const t = frame.wall_time_unix_s;
  for (const [pair, m] of Object.entries(frame.margins_m || {})) {
    (drca.margins[pair] = drca.margins[pair] || []).push([t, m]);
  }
  for (const series of Object.values(drca.margins)) {
    while (series.length && series[0][0] < t - HISTORY_S) series.shift();
  }
  const fresh = (frame.events || []).filter(ev => {
    const key = ev.seq + ":" + ev.wall_time_unix_s;   // a frame may repeat a few events
    if (seen.has(key)) return false;
    seen.add(key);
    return true;
  });
  for (const ev of fresh) drca.events.push(ev);
  if (drca.events.length > 200) drca.events.splice(0, drca.events.length - 200);
  updateHeader(frame);
  updateTable(frame);
  updateEvents(fresh);
  drawMap(frame);
  drawMargins();
}

function updateHeader(frame) {
  document.getElementById("fleet").textContent = "fleet " + frame.fleet;
  const daemon = document.getElementById("daemon");
  daemon.textContent = frame.daemon_alive ? "daemon: alive" : "daemon: no token";
  daemon.className = frame.daemon_alive ? "badge" : "badge off";
  const st = drca.status;
  if (st) {
    document.getElementById("mission").textContent =
      "mission: " + (st.mission ? st.mission.name : "?");
    const run = st.run || {};
    document.getElementById("run").textContent = run.done
      ? (run.completed ? "completed" : "ended: " + (run.failure || "incomplete"))
      : (run.started ? "flying" : "starting");
  }
}

function updateTable(frame) {
  const body = document.querySelector("#vehicles tbody");
  const rows = [];
  for (const v of Object.values(frame.vehicles)) {
    const s = v.state || {}, d = v.drca || {};
    const vel = s.vel_ned_m_s || [null, null, null];
    const speed = vel[0] === null ? null : Math.hypot(vel[0], vel[1]);
    const alt = s.pos_ned_m && s.pos_ned_m[2] !== null ? -s.pos_ned_m[2] : null;
    const link = v.alive ? (s.link || "up") : (s.link === "up" ? "no token" : s.link || "?");
    rows.push(`<tr data-id="${v.id}"><td style="color:${color(v.id)}">${v.id}</td>` +
      `<td>${s.mode || "?"}</td><td class="${v.alive ? "" : "down"}">${link}</td>` +
      `<td class="${d.conflict ? "conflict" : ""}">${d.conflict ? "yes" : "no"}</td>` +
      `<td>${s.source || "?"}</td><td>${fmt(s.age_s, 2)}</td><td>${fmt(speed, 2)}</td>` +
      `<td>${fmt(alt, 2)}</td></tr>`);
  }
  body.innerHTML = rows.join("");
}

function updateEvents(events) {
  const list = document.getElementById("events");
  for (const ev of events) {
    const li = document.createElement("li");
    const who = ev.vehicle !== undefined ? " vehicle " + ev.vehicle
      : ev.vehicles !== undefined ? " vehicles " + ev.vehicles.join(",") : "";
    li.textContent = `t=${fmt(ev.t_s, 2)} s ${ev.kind}${who}`;
    li.dataset.kind = ev.kind;
    list.prepend(li);
  }
  while (list.children.length > 100) list.lastChild.remove();
}

// ---- map ------------------------------------------------------------------------------
function extendBounds(b, n, e, pad) {
  if (n === null || e === null || n === undefined || e === undefined) return b;
  if (!b) return { nMin: n - pad, nMax: n + pad, eMin: e - pad, eMax: e + pad };
  return { nMin: Math.min(b.nMin, n - pad), nMax: Math.max(b.nMax, n + pad),
    eMin: Math.min(b.eMin, e - pad), eMax: Math.max(b.eMax, e + pad) };
}

function bounds(frame) {
  let b = view;
  const st = drca.status || {};
  if (st.geofence) {
    b = extendBounds(b, st.geofence.north_min_m, st.geofence.east_min_m, 1);
    b = extendBounds(b, st.geofence.north_max_m, st.geofence.east_max_m, 1);
  }
  for (const mv of (st.mission && st.mission.vehicles) || []) {
    b = extendBounds(b, mv.start_ne_m[0], mv.start_ne_m[1], 2);
    for (const w of mv.waypoints_ne_m) b = extendBounds(b, w[0], w[1], 2);
  }
  for (const v of Object.values(frame.vehicles)) {
    const p = v.state && v.state.pos_ned_m;
    if (p) b = extendBounds(b, p[0], p[1], 2);
  }
  return b || { nMin: -10, nMax: 10, eMin: -10, eMax: 10 };
}

function projector(b, w, h) {
  const scale = Math.min(w / (b.eMax - b.eMin), h / (b.nMax - b.nMin));
  const ec = (b.eMin + b.eMax) / 2, nc = (b.nMin + b.nMax) / 2;
  return { scale, xy: (n, e) => [w / 2 + (e - ec) * scale, h / 2 - (n - nc) * scale] };
}

function circle(ctx, x, y, r, stroke, dash, fill) {
  ctx.beginPath();
  ctx.setLineDash(dash || []);
  ctx.arc(x, y, r, 0, 2 * Math.PI);
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  ctx.strokeStyle = stroke;
  ctx.stroke();
  ctx.setLineDash([]);
}

function drawGrid(ctx, p, b, w, h) {
  ctx.strokeStyle = "#eef";
  ctx.lineWidth = 1;
  for (let e = Math.ceil(b.eMin); e <= b.eMax; e++) {
    const [x] = p.xy(0, e);
    ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, h); ctx.stroke();
  }
  for (let n = Math.ceil(b.nMin); n <= b.nMax; n++) {
    const [, y] = p.xy(n, 0);
    ctx.beginPath(); ctx.moveTo(0, y); ctx.lineTo(w, y); ctx.stroke();
  }
}

function drawMission(ctx, p, st) {
  if (st.geofence) {
    const g = st.geofence;
    const [x0, y0] = p.xy(g.north_max_m, g.east_min_m), [x1, y1] = p.xy(g.north_min_m, g.east_max_m);
    ctx.setLineDash([8, 4]); ctx.strokeStyle = "#999";
    ctx.strokeRect(x0, y0, x1 - x0, y1 - y0); ctx.setLineDash([]);
  }
  for (const mv of (st.mission && st.mission.vehicles) || []) {
    ctx.strokeStyle = color(mv.id);
    ctx.setLineDash([4, 4]);
    ctx.beginPath();
    ctx.moveTo(...p.xy(mv.start_ne_m[0], mv.start_ne_m[1]));
    for (const wp of mv.waypoints_ne_m) ctx.lineTo(...p.xy(wp[0], wp[1]));
    ctx.stroke();
    ctx.setLineDash([]);
    for (const wp of mv.waypoints_ne_m) {
      const [x, y] = p.xy(wp[0], wp[1]);
      ctx.beginPath(); ctx.moveTo(x - 5, y - 5); ctx.lineTo(x + 5, y + 5);
      ctx.moveTo(x - 5, y + 5); ctx.lineTo(x + 5, y - 5); ctx.stroke();
    }
  }
}

function drawVehicle(ctx, p, v, st) {
  const s = v.state, d = v.drca || {};
  const pos = s && s.pos_ned_m;
  if (!pos || pos[0] === null || pos[1] === null) return null;
  const [x, y] = p.xy(pos[0], pos[1]);
  const dSep = d.d_sep_m || (st.params && st.params.d_sep_m) || 1;
  const gamma = d.gamma_m || (st.params && st.params.gamma_m) || 6;
  const hot = d.conflict ? "#d32f2f" : d.in_bound ? "#ff8f00" : color(v.id);
  circle(ctx, x, y, gamma * p.scale, d.in_bound ? "#ffb74d" : "#ccd", [6, 6]);
  circle(ctx, x, y, dSep / 2 * p.scale, hot, null, d.conflict ? "rgba(211,47,47,0.25)" : null);
  const vel = s.vel_ned_m_s;
  if (vel && vel[0] !== null) {
    const [x2, y2] = p.xy(pos[0] + vel[0], pos[1] + vel[1]);
    ctx.strokeStyle = hot; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x2, y2); ctx.stroke();
    const a = Math.atan2(y2 - y, x2 - x);
    ctx.beginPath(); ctx.moveTo(x2, y2);
    ctx.lineTo(x2 - 8 * Math.cos(a - 0.4), y2 - 8 * Math.sin(a - 0.4));
    ctx.lineTo(x2 - 8 * Math.cos(a + 0.4), y2 - 8 * Math.sin(a + 0.4));
    ctx.closePath(); ctx.fillStyle = hot; ctx.fill(); ctx.lineWidth = 1;
  }
  circle(ctx, x, y, 5, "#000", null, v.alive ? color(v.id) : "#999");
  ctx.fillStyle = "#000"; ctx.font = "12px sans-serif";
  ctx.fillText(String(v.id), x + 7, y - 7);
  return { n: pos[0], e: pos[1], x, y, conflict: !!d.conflict, mode: s.mode };
}

function drawMap(frame) {
  const ctx = mapCanvas.getContext("2d");
  const w = mapCanvas.width, h = mapCanvas.height;
  ctx.clearRect(0, 0, w, h);
  view = bounds(frame);
  const p = projector(view, w, h);
  const st = drca.status || {};
  drawGrid(ctx, p, view, w, h);
  drawMission(ctx, p, st);
  const drawn = {};
  for (const v of Object.values(frame.vehicles)) {
    const got = drawVehicle(ctx, p, v, st);
    if (got) drawn[v.id] = got;
  }
  drca.vehicles = drawn;
  drawScale(ctx, p, h);
}

// scale bar (a round length of about 1/5 of the canvas) and north arrow, bottom left
function drawScale(ctx, p, h) {
  const target = mapCanvas.width / 5 / p.scale;
  const steps = [0.5, 1, 2, 5, 10, 20, 50, 100];
  const len = steps.reduce((best, s) => (s <= target ? s : best), steps[0]);
  const px = len * p.scale, x = 12, y = h - 14;
  ctx.strokeStyle = "#000"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(x, y - 5); ctx.lineTo(x, y); ctx.lineTo(x + px, y);
  ctx.lineTo(x + px, y - 5); ctx.stroke(); ctx.lineWidth = 1;
  ctx.fillStyle = "#000"; ctx.font = "12px sans-serif";
  ctx.fillText(`${len} m`, x + px + 6, y);
  ctx.beginPath(); ctx.moveTo(x + 4, y - 40); ctx.lineTo(x, y - 28); ctx.lineTo(x + 8, y - 28);
  ctx.closePath(); ctx.fill();
  ctx.fillText("N", x + 12, y - 30);
  drca.scale_m = len;
}

// plot area of the margins canvas: left labels, bottom time axis, right legend (off the data)
const PLOT = { left: 35, right: 80, top: 8, bottom: 22 };

function drawMargins() {
  const ctx = marginCanvas.getContext("2d");
  const w = marginCanvas.width, h = marginCanvas.height;
  ctx.clearRect(0, 0, w, h);
  const series = Object.entries(drca.margins);
  if (!series.length) return;
  const tMax = Math.max(...series.map(([, s]) => s.length ? s[s.length - 1][0] : 0));
  let lo = 0, hi = 1;
  for (const [, s] of series) for (const [, m] of s) { lo = Math.min(lo, m); hi = Math.max(hi, m); }
  hi = Math.min(hi, 10);
  const x0 = PLOT.left, x1 = w - PLOT.right, y0 = PLOT.top, y1 = h - PLOT.bottom;
  const x = t => x0 + (t - (tMax - HISTORY_S)) / HISTORY_S * (x1 - x0);
  const y = m => y1 - (Math.min(m, hi) - lo) / (hi - lo) * (y1 - y0);
  ctx.strokeStyle = "#ccd"; ctx.strokeRect(x0, y0, x1 - x0, y1 - y0);
  ctx.strokeStyle = "#d32f2f"; ctx.beginPath(); ctx.moveTo(x0, y(0)); ctx.lineTo(x1, y(0)); ctx.stroke();
  ctx.fillStyle = "#555"; ctx.font = "11px sans-serif";
  ctx.fillText(hi.toFixed(1), 2, y(hi) + 10);
  ctx.fillText("0", 2, y(0) + 4);
  if (lo < -0.05) ctx.fillText(lo.toFixed(1), 2, y(lo));
  // time axis: seconds before the newest frame
  ctx.textAlign = "center";
  for (let ago = HISTORY_S; ago >= 0; ago -= 15) {
    const xt = x(tMax - ago);
    ctx.strokeStyle = "#888"; ctx.beginPath(); ctx.moveTo(xt, y1); ctx.lineTo(xt, y1 + 4); ctx.stroke();
    ctx.fillText(ago ? `-${ago} s` : "now", xt, h - 6);
  }
  ctx.textAlign = "left";
  ctx.save();
  ctx.beginPath(); ctx.rect(x0, y0, x1 - x0, y1 - y0); ctx.clip();
  series.forEach(([pair, s], k) => {
    ctx.strokeStyle = COLORS[k % COLORS.length]; ctx.beginPath();
    s.forEach(([t, m], i) => (i ? ctx.lineTo(x(t), y(m)) : ctx.moveTo(x(t), y(m))));
    ctx.stroke();
  });
  ctx.restore();
  series.forEach(([pair], k) => {           // legend right of the plot area, never over data
    const ly = y0 + 10 + 13 * k;
    if (ly > h) return;
    ctx.fillStyle = COLORS[k % COLORS.length];
    ctx.fillRect(x1 + 6, ly - 7, 10, 3);
    ctx.fillText(pair, x1 + 20, ly);
  });
}

function connect() {
  const stream = document.getElementById("stream");
  const source = new EventSource("/events");
  source.onopen = () => { stream.textContent = "stream: live"; stream.className = "badge"; };
  source.onerror = () => { stream.textContent = "stream: reconnecting"; stream.className = "badge off"; };
  source.onmessage = msg => onFrame(JSON.parse(msg.data));
}

connect();
