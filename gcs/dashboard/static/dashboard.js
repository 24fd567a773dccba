// drca-gcs dashboard: frames from /events (Server-Sent Events) drawn on two canvases.
// No build step and no dependency. The page state is exposed as window.__drca for tests:
//   frames (count), vehicles {id: {n, e, x, y, conflict, mode, stale}} as last drawn, margins,
//   events, trails {id: [[n, e], ...]}, scale_m (length of the map's scale bar), commands (the
//   replies of the commands sent, newest last).
"use strict";

// vehicle colours: no red or amber, which mean conflict and in-bound
const COLORS = ["#1565c0", "#2e7d32", "#6a1b9a", "#00838f", "#4e342e", "#283593", "#558b2f",
  "#0277bd", "#455a64", "#7b1fa2"];
const HISTORY_S = 60;
// a trail point per TRAIL_STEP_M moved, the last TRAIL_POINTS kept (as the server's trails)
const TRAIL_STEP_M = 0.05, TRAIL_POINTS = 4000;
const drca = { frames: 0, vehicles: {}, margins: {}, events: [], status: null, frame: null,
  trails: {}, commands: [] };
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
  updateTrails(frame);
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
  // the daemon's liveliness token goes with its session (even kill -9): seen, then gone = offline
  daemon.textContent = frame.daemon_alive ? "daemon: alive"
    : frame.daemon_seen ? `daemon: OFFLINE (last heard ${fmt(frame.rx_age_s, 0)} s ago)`
      : "daemon: not found";
  daemon.className = frame.daemon_alive ? "badge" : "badge off";
  const st = drca.status;
  if (st) {
    document.getElementById("mission").textContent =
      "mission: " + (st.mission ? st.mission.name : "?");
    const run = st.run || {};
    const state = run.done
      ? (run.completed ? "completed" : "ended: " + (run.failure || "incomplete"))
      : (run.started ? "flying" : "starting");
    document.getElementById("run").textContent = frame.daemon_alive ? state
      : "last known: " + state;
  }
}

function battery(s) {
  if (s.battery_remaining_pct === null || s.battery_remaining_pct === undefined) {
    return s.battery_voltage_v ? fmt(s.battery_voltage_v, 1) + " V" : "–";
  }
  return fmt(s.battery_remaining_pct, 0) + " %" +
    (s.battery_voltage_v ? " " + fmt(s.battery_voltage_v, 1) + " V" : "");
}


// One row per vehicle, kept across frames: only its data cells change, so the hold / land
// buttons in the last cell are never replaced under the operator's pointer.
function vehicleCells(v) {
  const s = v.state || {}, d = v.drca || {};
  const vel = s.vel_ned_m_s || [null, null, null];
  const speed = vel[0] === null ? null : Math.hypot(vel[0], vel[1]);
  const alt = s.pos_ned_m && s.pos_ned_m[2] !== null ? -s.pos_ned_m[2] : null;
  const link = v.alive ? (s.link || "up") : (s.link === "up" ? "no token" : s.link || "?");
  const text = s.statustext ? s.statustext.text : "";
  const warn = s.statustext && s.statustext.severity <= 4;        // MAV_SEVERITY_WARNING
  const armed = s.armed === undefined ? "?" : s.armed ? "ARMED" : "disarmed";
  return [                                                       // [class, text] per column
    ["id", String(v.id)], ["armed", armed], ["ap", s.autopilot_mode || "?"],
    ["", s.mode || "?"], [v.alive ? "" : "down", link],
    [d.conflict ? "conflict" : "", d.conflict ? "yes" : "no"],
    [s.alarm ? "alarm" : "", s.alarm ? "ALARM" : "no"], ["battery", battery(s)],
    ["rx", (v.stale ? "stale " : "") + fmt(v.rx_age_s, 1)], ["", s.source || "?"],
    ["", fmt(s.age_s, 2)], ["", fmt(speed, 2)], ["", fmt(alt, 2)],
    [warn ? "msg warn" : "msg", text]];
}

function newRow(id) {
  const row = document.createElement("tr");
  row.dataset.id = id;
  const actions = document.createElement("td");
  for (const [cmd, cls] of [["hold", ""], ["land", "danger"]]) {
    const button = document.createElement("button");
    Object.assign(button, { type: "button", className: cls, textContent: cmd });
    Object.assign(button.dataset, { cmd, vehicles: String(id) });
    actions.append(button, " ");
  }
  row.append(actions);
  return row;
}

function updateTable(frame) {
  const body = document.querySelector("#vehicles tbody");
  const ids = new Set();
  for (const v of Object.values(frame.vehicles)) {
    ids.add(String(v.id));
    let row = body.querySelector(`tr[data-id="${v.id}"]`);
    if (!row) body.append(row = newRow(v.id));
    row.className = v.stale ? "stale" : "";
    vehicleCells(v).forEach(([cls, text], i) => {
      let cell = row.cells[i];
      if (cell === row.lastElementChild) cell = row.insertBefore(document.createElement("td"), cell);
      if (cell.className !== cls) cell.className = cls;
      if (cell.textContent !== text) { cell.textContent = text; cell.title = text; }
    });
    row.cells[0].style.color = color(v.id);
  }
  for (const row of [...body.rows]) if (!ids.has(row.dataset.id)) row.remove();
}

function updateEvents(events) {
  const list = document.getElementById("events");
  for (const ev of events) {
    const li = document.createElement("li");
    const who = ev.vehicle !== undefined ? " vehicle " + ev.vehicle
      : ev.vehicles !== undefined ? " vehicles " + ev.vehicles.join(",") : "";
    const text = ev.text !== undefined ? `: ${ev.text}` : "";
    li.textContent = `t=${fmt(ev.t_s, 2)} s ${ev.kind}${who}${text}`;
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
  for (const trail of Object.values(drca.trails)) {
    for (const [n, e] of trail) b = extendBounds(b, n, e, 1);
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
  circle(ctx, x, y, 5, "#000", null, v.stale ? "#fff" : v.alive ? color(v.id) : "#999");
  ctx.fillStyle = v.stale ? "#888" : "#000"; ctx.font = "12px sans-serif";
  ctx.fillText(v.stale ? `${v.id} (stale ${fmt(v.rx_age_s, 0)} s)` : String(v.id), x + 7, y - 7);
  return { n: pos[0], e: pos[1], x, y, conflict: !!d.conflict, mode: s.mode, stale: !!v.stale };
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
  drawTrails(ctx, p);
  const drawn = {};
  for (const v of Object.values(frame.vehicles)) {
    const got = drawVehicle(ctx, p, v, st);
    if (got) drawn[v.id] = got;
  }
  drca.vehicles = drawn;
  drawScale(ctx, p, h);
}

// ---- trails: the paths flown, from the stream's first frame on --------------------------
function updateTrails(frame) {
  for (const v of Object.values(frame.vehicles)) {
    if (v.trail_ne_m) { drca.trails[v.id] = v.trail_ne_m.slice(-TRAIL_POINTS); continue; }
    const p = v.state && v.state.pos_ned_m;
    if (!p || p[0] === null || p[1] === null) continue;
    const trail = drca.trails[v.id] = drca.trails[v.id] || [];
    const last = trail[trail.length - 1];
    if (!last || Math.hypot(p[0] - last[0], p[1] - last[1]) >= TRAIL_STEP_M) trail.push([p[0], p[1]]);
    if (trail.length > TRAIL_POINTS) trail.splice(0, trail.length - TRAIL_POINTS);
  }
}

function drawTrails(ctx, p) {
  ctx.lineWidth = 2.5;
  for (const [id, trail] of Object.entries(drca.trails)) {
    if (trail.length < 2) continue;
    ctx.strokeStyle = color(id); ctx.globalAlpha = 0.45;
    ctx.beginPath();
    trail.forEach(([n, e], i) => (i ? ctx.lineTo(...p.xy(n, e)) : ctx.moveTo(...p.xy(n, e))));
    ctx.stroke();
  }
  ctx.globalAlpha = 1; ctx.lineWidth = 1;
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

// ---- operator commands: confirm, POST /api/cmd/NAME, show the service's reply -----------
function ask(cmd, vehicles) {
  const dialog = document.getElementById("confirm");
  const who = vehicles.length ? "vehicle " + vehicles.join(", ") : "ALL vehicles";
  document.getElementById("confirm-text").textContent = `${cmd.toUpperCase()} ${who}?`;
  dialog.returnValue = "";
  dialog.onclose = () => { if (dialog.returnValue === "yes") send(cmd, vehicles, who); };
  dialog.showModal();
}

async function send(cmd, vehicles, who) {
  const result = document.getElementById("cmd-result");
  result.textContent = `${cmd} ${who}: sending…`; result.className = "";
  let reply;
  try {
    const response = await fetch("/api/cmd/" + cmd, { method: "POST",
      headers: { "Content-Type": "application/json" }, body: JSON.stringify({ vehicles }) });
    reply = await response.json();
  } catch (err) {
    reply = { ok: false, error: "dashboard unreachable: " + err };
  }
  drca.commands.push({ cmd, vehicles, ...reply });
  result.textContent = `${cmd} ${who}: ` + (reply.ok ? "accepted" : "FAILED: " + reply.error);
  result.className = reply.ok ? "ok" : "fail";
}

document.addEventListener("click", ev => {
  const button = ev.target.closest("button[data-cmd]");
  if (!button) return;
  const vehicles = button.dataset.vehicles ? button.dataset.vehicles.split(",").map(Number) : [];
  ask(button.dataset.cmd, vehicles);
});

connect();
