// uavbeam dashboard: renders the latest monitor snapshot from /ws (docs/dashboard.md).
"use strict";

const $ = (id) => document.getElementById(id);
const fmt = (x, d = 2) => (x === null || x === undefined || !isFinite(x)) ? "–" : Number(x).toFixed(d);
const keyOf = (v) => `${v.sysid}/${v.compid}`;

// What tests (and curious operators, from the console) can read.
const dash = window.uavbeam = {
  snapshots: 0,          // snapshots received
  latency: [],
  renderMs: [],          // time to render a snapshot (ms)           // per vehicle update: ms from the block's t_us to the next frame after the DOM shows it
  view: null, wallOffset: 0, selected: null, connected: false,
};

// ---- WebSocket: latest snapshot, rendered once per animation frame ----
let pending = null, frameQueued = false;
function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onopen = () => { dash.connected = true; $("ws-state").className = "dot dot-on"; };
  ws.onclose = () => { dash.connected = false; $("ws-state").className = "dot dot-off"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type !== "snapshot") return;
    dash.snapshots++;
    pending = msg;
    ws.send("next");  // taken: the server may send the newest one now
    if (!frameQueued) { frameQueued = true; requestAnimationFrame(renderFrame); }
  };
}

// Previous k per vehicle: a row whose k changed is an update (for the latency).
const lastK = new Map();
function renderFrame() {
  frameQueued = false;
  const msg = pending; pending = null;
  if (!msg) return;
  const view = msg.view;
  dash.view = view;
  dash.wallOffset = msg.wall_ms / 1000 - view.now;   // monitor time → Unix s
  const updated = [];
  for (const v of view.vehicles) {
    if (v.data && lastK.get(keyOf(v)) !== v.data.k) { updated.push(v.data.t_us); lastK.set(keyOf(v), v.data.k); }
  }
  const t0 = performance.now();
  renderHeader(view);
  renderAlerts(view);
  renderTable(view);
  drawPlan(view);
  renderDetail(view);
  dash.renderMs.push(performance.now() - t0);
  if (dash.renderMs.length > 5000) dash.renderMs.splice(0, 2500);
  // Measured at the start of the next frame: the DOM above has been painted.
  if (updated.length) requestAnimationFrame(() => {
    const now = Date.now();
    for (const t of updated) dash.latency.push(now - t / 1000);
    if (dash.latency.length > 20000) dash.latency.splice(0, 10000);
  });
}

// ---- header ----
function hms(s) {
  if (!isFinite(s)) return "–";
  s = Math.floor(s);
  const h = Math.floor(s / 3600), m = Math.floor(s / 60) % 60, sec = s % 60;
  return (h ? h + "h " : "") + String(m).padStart(h ? 2 : 1, "0") + "m " + String(sec).padStart(2, "0") + "s";
}
function renderHeader(view) {
  const st = view.gs.status;
  const pill = $("gs-state");
  pill.textContent = st ? "GS UP" : (view.gs.status_age_s === null ? "WAITING FOR GS" : "GS NO DATA");
  pill.className = "pill " + (st ? "pill-ok" : "pill-off");
  $("h-uptime").textContent = st ? hms(st.uptime_s) : "–";
  $("h-blocks").textContent = st ? fmt(st.rates.blocks_per_s, 0) : "–";
  $("h-pilots").textContent = st ? fmt(st.rates.pilots_per_s, 0) : "–";
  $("h-airtime").textContent = st ? fmt(st.rates.pilot_airtime * 100, 1) + " %" : "–";
  const misses = $("h-misses");
  misses.textContent = st ? st.deadline_misses : "–";
  misses.className = st && st.deadline_misses > 0 ? "bad" : "";
  const restarts = $("h-restarts");
  restarts.textContent = view.gs.restarts;
  restarts.className = view.gs.restarts > 0 ? "bad" : "";
  const live = view.vehicles.filter((v) => v.data).length;
  $("h-vehicles").textContent = `${live} / ${view.vehicles.length}`;
  $("clock").textContent = new Date().toISOString().substring(11, 19) + " UTC";
}

// ---- alerts ----
const wallTime = (t) => new Date((t + dash.wallOffset) * 1000).toISOString().substring(11, 19);
const alertWho = (a) => a.sysid === null ? "GS" : `${a.sysid}/${a.compid}`;
function renderAlerts(view) {
  const ul = $("alerts");
  const rows = [];
  for (const a of view.alerts.slice().reverse()) rows.push(alertRow(a, false));
  for (const a of view.alerts_cleared.slice(0, 30)) rows.push(alertRow(a, true));
  if (!rows.length) rows.push('<li class="none">no alerts</li>');
  const html = rows.join("");
  if (ul.dataset.html !== html) { ul.innerHTML = html; ul.dataset.html = html; }
  $("alert-count").textContent = view.alerts.length ? `${view.alerts.length} active` : "";
  const crit = view.alerts.filter((a) => a.severity === "critical");
  const banner = $("banner");
  if (crit.length) {
    banner.classList.remove("hidden");
    banner.textContent = "⚠ " + crit.slice(0, 4).map((a) => `${alertWho(a)} ${a.kind}: ${a.detail}`).join("   ·   ") + (crit.length > 4 ? `   (+${crit.length - 4} more)` : "");
  } else banner.classList.add("hidden");
}
function alertRow(a, cleared) {
  const when = cleared ? `${wallTime(a.raised)}–${wallTime(a.cleared)}` : wallTime(a.raised);
  return `<li class="${a.severity}${cleared ? " cleared" : ""}" data-kind="${a.kind}" data-who="${alertWho(a)}" data-active="${!cleared}">` +
    `<span class="when">${when.substring(0, cleared ? 17 : 8)}</span><span class="who">${alertWho(a)}</span><span class="kind">${a.kind}</span><span class="what">${a.detail}${cleared ? " (cleared)" : ""}</span></li>`;
}

// ---- vehicle table ----
const FLAG_CLASS = { measured: "t-ok", carried: "t-ok", prediction: "t-warn", "outside-fov": "t-warn", "at-edge": "t-warn" };
function vehicleClass(v, view) {
  const mine = view.alerts.filter((a) => a.sysid === v.sysid && a.compid === v.compid);
  if (!v.data || mine.some((a) => a.severity === "critical")) return "crit";
  if (mine.length) return "warn";
  return "ok";
}
function renderTable(view) {
  const table = $("vtable");
  table.classList.toggle("has-site", view.vehicles.some((v) => v.site));
  const tbody = table.tBodies[0];
  const seen = new Set();
  for (const v of view.vehicles) {
    const key = keyOf(v);
    seen.add(key);
    let tr = tbody.querySelector(`tr[data-key="${key}"]`);
    if (!tr) {
      tr = document.createElement("tr");
      tr.dataset.key = key;
      tr.onclick = () => select(v.sysid, v.compid);
      tbody.appendChild(tr);
    }
    const d = v.data;
    const link = v.link === null ? '<span class="tag t-dim">?</span>' : `<span class="tag ${v.link === "up" ? "t-ok" : "t-crit"}">${v.link}</span>`;
    const est = d ? `<span class="tag ${FLAG_CLASS[d.estimate] || "t-crit"}">${d.estimate || "–"}</span>` : '<span class="tag t-crit">no data</span>';
    const cls = vehicleClass(v, view);
    tr.className = (d ? "" : "stale") + (dash.selected === key ? " sel" : "");
    tr.dataset.k = d ? d.k : "";
    tr.dataset.gain = d && d.gain_achieved != null ? d.gain_achieved : "";
    tr.dataset.pilots = d ? d.pilots : "";
    const html = `<td><span class="tag t-${cls === "ok" ? "ok" : cls}">●</span> ${key}</td><td class="site-col">${v.site || ""}</td><td>${link}</td><td>${est}</td>` +
      (d ? `<td class="n" data-f="gain">${fmt(d.gain_achieved, 4)}</td><td class="n">${fmt(d.gain_pred, 4)}</td><td class="n">${fmt(d.se_achieved ?? d.se_pred, 1)}</td>` +
        `<td class="n">${fmt(d.se_eff, 1)}</td><td class="n">${d.share == null ? "–" : fmt(d.share * 100, 1) + " %"}</td><td class="n">${fmt(d.throughput, 2)}</td><td class="n">${d.pilots}</td><td class="n">${fmt(d.gps_age_ms, 0)} ms</td><td class="n">${fmt(d.range_m, 0)} m</td>` +
        `<td class="n">${fmt(d.bearing_deg, 1)}° / ${fmt(d.elevation_deg, 1)}°</td><td class="n">${fmt(d.beam_commands_per_s, 0)}</td>`
        : `<td class="n" data-f="gain">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td><td class="n">–</td>`) +
      `<td class="n">${v.loss === null ? "–" : fmt(v.loss * 100, 1) + " %"}</td>`;
    if (tr.dataset.html !== html) { tr.innerHTML = html; tr.dataset.html = html; }
  }
  for (const tr of [...tbody.rows]) if (!seen.has(tr.dataset.key)) tr.remove();
  if (!dash.selected && view.vehicles.length) select(view.vehicles[0].sysid, view.vehicles[0].compid);
}

// ---- plan view ----
const plan = $("plan");
const planHits = [];
function mountAxes(array) {
  // Columns of the array → ENU rotation (crates/core/src/frames.rs ArrayMount).
  const yaw = (array ? array.yaw_deg : 0) * Math.PI / 180, tilt = (array ? array.tilt_deg : 0) * Math.PI / 180;
  const [sy, cy, st, ct] = [Math.sin(yaw), Math.cos(yaw), Math.sin(tilt), Math.cos(tilt)];
  return { x: [cy, sy, 0], y: [-ct * sy, ct * cy, -st], z: [-st * sy, st * cy, ct] };
}
function arrayToEnu(ax, u, v) {
  const w = Math.sqrt(Math.max(0, 1 - u * u - v * v));
  return [0, 1, 2].map((i) => ax.x[i] * u + ax.y[i] * v + ax.z[i] * w);
}
function niceStep(r) {
  const raw = r / 4, p = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 2.5, 5, 10].map((m) => m * p).find((s) => s >= raw) || raw;
}
function drawPlan(view) {
  const dpr = window.devicePixelRatio || 1;
  const w = plan.clientWidth, h = plan.clientHeight;
  if (plan.width !== w * dpr || plan.height !== h * dpr) { plan.width = w * dpr; plan.height = h * dpr; }
  const g = plan.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  const cx = w / 2, cy = h / 2;
  let rmax = 50;
  const alts = [];
  for (const v of view.vehicles) {
    for (const p of v.trail) rmax = Math.max(rmax, Math.hypot(p[0], p[1]));
    if (v.data) { rmax = Math.max(rmax, Math.hypot(v.data.enu_m[0], v.data.enu_m[1])); alts.push(v.data.enu_m[2]); }
  }
  const step = niceStep(rmax * 1.1), rings = Math.ceil(rmax * 1.1 / step);
  const scale = (Math.min(w, h) / 2 - 18) / (rings * step);
  const X = (e) => cx + e * scale, Y = (n) => cy - n * scale;
  // Range rings and compass.
  g.strokeStyle = "#26313d"; g.fillStyle = "#5d6b78"; g.lineWidth = 1; g.font = "11px system-ui";
  for (let i = 1; i <= rings; i++) {
    g.beginPath(); g.arc(cx, cy, i * step * scale, 0, 2 * Math.PI); g.stroke();
    g.fillText(i * step >= 1000 ? `${(i * step / 1000).toFixed(1)} km` : `${i * step} m`, cx + 4, cy - i * step * scale - 3);
  }
  g.beginPath(); g.moveTo(cx, cy - rings * step * scale); g.lineTo(cx, cy + rings * step * scale);
  g.moveTo(cx - rings * step * scale, cy); g.lineTo(cx + rings * step * scale, cy); g.stroke();
  g.fillStyle = "#9aa7b4"; g.font = "bold 12px system-ui"; g.fillText("N", cx - 4, 13);
  // Field of view at the vehicles' median height (the cone cut by that plane), and boresight.
  const array = view.gs.array, ax = mountAxes(array);
  alts.sort((a, b) => a - b);
  const hRef = alts.length ? alts[Math.floor(alts.length / 2)] : 100;
  if (array) {
    const fov = array.fov_deg * Math.PI / 180;
    g.strokeStyle = "#58a6ff"; g.setLineDash([6, 4]); g.lineWidth = 1.5; g.beginPath();
    let started = false;
    for (let i = 0; i <= 120; i++) {
      const phi = i / 120 * 2 * Math.PI;
      const [u, v] = [Math.sin(fov) * Math.cos(phi), Math.sin(fov) * Math.sin(phi)];
      const d = arrayToEnu(ax, u, v);
      if (d[2] <= 1e-3) { started = false; continue; }
      const px = X(d[0] * hRef / d[2]), py = Y(d[1] * hRef / d[2]);
      if (started) g.lineTo(px, py); else { g.moveTo(px, py); started = true; }
    }
    g.stroke(); g.setLineDash([]);
    const b = ax.z;
    g.fillStyle = "#58a6ff"; g.font = "11px system-ui";
    if (Math.hypot(b[0], b[1]) < 1e-6) g.fillText(`boresight: zenith · FOV ${array.fov_deg}° (dashed at ${fmt(hRef, 0)} m)`, 8, h - 8);
    else {
      const n = Math.hypot(b[0], b[1]), L = rings * step * scale;
      g.strokeStyle = "#58a6ff"; g.beginPath(); g.moveTo(cx, cy); g.lineTo(cx + b[0] / n * L, cy - b[1] / n * L); g.stroke();
      g.fillText(`boresight ${fmt(90 - array.tilt_deg, 0)}° el · FOV ${array.fov_deg}°`, 8, h - 8);
    }
  }
  // Site.
  g.fillStyle = "#e6edf3"; g.beginPath(); g.moveTo(cx, cy - 7); g.lineTo(cx + 6, cy + 5); g.lineTo(cx - 6, cy + 5); g.closePath(); g.fill();
  // Vehicles: trail, beam, prediction, estimate.
  planHits.length = 0;
  const colors = { ok: "#3fb950", warn: "#e3b341", crit: "#f85149" };
  for (const v of view.vehicles) {
    const key = keyOf(v), sel = dash.selected === key, d = v.data;
    if (v.trail.length > 1) {
      g.strokeStyle = sel ? "rgba(57,197,207,.9)" : "rgba(57,197,207,.45)"; g.lineWidth = sel ? 2 : 1.2; g.beginPath();
      v.trail.forEach((p, i) => i ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1]))); g.stroke();
    }
    if (!d) {
      const p = v.trail[v.trail.length - 1];
      if (p) { g.strokeStyle = "#7d8a97"; g.lineWidth = 1.5; g.beginPath(); g.arc(X(p[0]), Y(p[1]), 5, 0, 2 * Math.PI); g.stroke(); planHits.push([X(p[0]), Y(p[1]), v]); }
      continue;
    }
    const [e, n, u] = d.enu_m;
    // The beam: the steered direction to the estimate's height.
    const bd = arrayToEnu(ax, d.u, d.v);
    if (bd[2] > 1e-3) {
      const bx = X(bd[0] * u / bd[2]), by = Y(bd[1] * u / bd[2]);
      g.strokeStyle = sel ? "rgba(240,136,62,.95)" : "rgba(240,136,62,.55)"; g.lineWidth = sel ? 2 : 1; g.beginPath(); g.moveTo(cx, cy); g.lineTo(bx, by); g.stroke();
    }
    if (v.pred_enu_m) {
      const [pe, pn] = v.pred_enu_m;
      g.strokeStyle = "#c9d1d9"; g.lineWidth = 1; g.beginPath(); g.arc(X(pe), Y(pn), 6, 0, 2 * Math.PI); g.stroke();
    }
    const cls = vehicleClass(v, view);
    g.fillStyle = colors[cls]; g.beginPath(); g.arc(X(e), Y(n), sel ? 6 : 4.5, 0, 2 * Math.PI); g.fill();
    if (sel) { g.strokeStyle = "#fff"; g.lineWidth = 1.5; g.stroke(); }
    if (sel || view.vehicles.length <= 12) { g.fillStyle = "#d7dee6"; g.font = "11px system-ui"; g.fillText(key, X(e) + 8, Y(n) - 6); }
    planHits.push([X(e), Y(n), v]);
  }
}
plan.onclick = (ev) => {
  const r = plan.getBoundingClientRect(), x = ev.clientX - r.left, y = ev.clientY - r.top;
  let best = null, bd = 15;
  for (const [px, py, v] of planHits) { const dd = Math.hypot(px - x, py - y); if (dd < bd) { bd = dd; best = v; } }
  if (best) select(best.sysid, best.compid);
};

// ---- vehicle detail: numbers, pilot heat map, time series ----
const series = { t: [], ga: [], gp: [], se: [], see: [], pil: [], gps: [] };
const SPAN = 60;  // s of history plotted
let plots = null, lastDetailK = null, lastPlot = 0;
function makePlots() {
  const common = (title, ser, yRange) => ({
    title, width: $("p-gain").clientWidth || 300, height: 150, legend: { live: false },
    scales: { x: { time: true }, y: yRange ? { range: yRange } : {} },
    axes: [{ stroke: "#7d8a97", grid: { stroke: "#1f2830" }, ticks: { stroke: "#1f2830" } },
           { stroke: "#7d8a97", grid: { stroke: "#1f2830" }, ticks: { stroke: "#1f2830" }, size: 44 }],
    series: [{}, ...ser],
  });
  const empty = (n) => [[], ...Array(n).fill([])];
  plots = {
    gain: new uPlot(common("Gain", [{ label: "achieved", stroke: "#3fb950", width: 1.5 }, { label: "predicted", stroke: "#58a6ff", width: 1, dash: [4, 3] }], [0, 1]), empty(2), $("p-gain")),
    se: new uPlot(common("SE (bit/s/Hz)", [{ label: "SE", stroke: "#39c5cf", width: 1.5 }, { label: "effective", stroke: "#d2a8ff", width: 1.5 }]), empty(2), $("p-se")),
    pilots: new uPlot(common("Pilots per block", [{ label: "pilots", stroke: "#f0883e", width: 1.5 }]), empty(1), $("p-pilots")),
    gps: new uPlot(common("GPS age (ms)", [{ label: "GPS age", stroke: "#e3b341", width: 1.5 }]), empty(1), $("p-gps")),
  };
}
function pushSample(s) {
  const t = s.t + dash.wallOffset;
  if (series.t.length && t <= series.t[series.t.length - 1]) return;
  series.t.push(t); series.ga.push(s.gain_achieved); series.gp.push(s.gain_pred); series.se.push(s.se);
  series.see.push(s.se_eff); series.pil.push(s.pilots); series.gps.push(s.gps_age_ms);
  while (series.t.length && series.t[0] < t - SPAN) for (const k in series) series[k].shift();
}
async function select(sysid, compid) {
  const key = `${sysid}/${compid}`;
  dash.selected = key;
  for (const k in series) series[k] = [];
  lastDetailK = null;
  try {
    const r = await fetch(`/api/vehicles/${sysid}/${compid}`);
    if (r.ok && dash.selected === key) { const j = await r.json(); for (const s of j.history) pushSample(s); }
  } catch (_) { /* the live stream fills the plots anyway */ }
  if (dash.view) { renderTable(dash.view); drawPlan(dash.view); renderDetail(dash.view); }
}
function renderDetail(view) {
  const v = view.vehicles.find((x) => keyOf(x) === dash.selected);
  $("d-title").textContent = dash.selected || "–";
  if (!v) { $("d-sub").textContent = "not heard"; return; }
  const d = v.data;
  $("d-sub").textContent = d ? `${d.scheme} · block ${d.k}${v.site ? " · site " + v.site : ""}${v.via ? " · " + v.via : ""}` : `no beam command for ${fmt(v.beam_age_s, 1)} s`;
  const kv = d ? [
    ["gain achieved", fmt(d.gain_achieved, 4)], ["gain predicted", fmt(d.gain_pred, 4)], ["estimate", d.estimate || "–"],
    ["SE", fmt(d.se_achieved ?? d.se_pred, 2)], ["SE effective", fmt(d.se_eff, 2)], ["pilots / rounds", `${d.pilots} / ${d.rounds ?? "–"}`],
    ["range", fmt(d.range_m, 0) + " m"], ["bearing / elev", `${fmt(d.bearing_deg, 1)}° / ${fmt(d.elevation_deg, 1)}°`], ["alt (MSL)", fmt(d.alt_m, 0) + " m"],
    ["GPS age", fmt(d.gps_age_ms, 0) + " ms"], ["blocks/s", fmt(d.beam_commands_per_s, 0)], ["link loss", v.loss === null ? "–" : fmt(v.loss * 100, 1) + " %"],
  ] : [["link", v.link || "?"], ["silent", v.silent_ms === null ? "–" : fmt(v.silent_ms / 1000, 1) + " s"]];
  // The tracker's calibration (estimate ± σ) and its model check.
  const c = v.calibration;
  if (c && c.fits > 0) {
    const tri = (a, s, n) => a.map((x, i) => `${fmt(x, n)}±${fmt(s[i], n)}`).join(", ");
    kv.push(["model", (v.flags || []).includes("model-mismatch") ? "MISMATCH" : "ok"], ["NIS / GPS σ used", `${fmt(c.nis, 2)} / ${fmt(c.gps_sigma_m, 1)} m`],
      ["GPS offset (E, N, U)", tri(c.offset_enu_m, c.offset_sigma_m, 1) + " m"], ["latency", `${fmt(c.latency_ms, 0)}±${fmt(c.latency_sigma_ms, 0)} ms`],
      ["mount (yaw, tilt, roll)", tri(c.mount_deg, c.mount_sigma_deg, 2) + "°"], ["noise floor", c.noise_floor_db === null ? "–" : `${fmt(c.noise_floor_db, 1)}±${fmt(c.noise_floor_sigma_db, 1)} dB`]);
  }
  const html = kv.map(([k, x]) => `<div><label>${k}</label><b>${x}</b></div>`).join("");
  if ($("d-kv").dataset.html !== html) { $("d-kv").innerHTML = html; $("d-kv").dataset.html = html; }
  if (d && d.k !== lastDetailK) {
    lastDetailK = d.k;
    pushSample({ t: view.now - (v.beam_age_s || 0), gain_achieved: d.gain_achieved, gain_pred: d.gain_pred, se: d.se_achieved ?? d.se_pred, se_eff: d.se_eff, pilots: d.pilots, gps_age_ms: d.gps_age_ms });
  }
  if (!plots) makePlots();
  // Plots at 5 Hz: enough for 60 s of history, and the frame stays cheap.
  const t = performance.now();
  if (t - lastPlot < 200) { drawHeat(v); return; }
  lastPlot = t;
  plots.gain.setData([series.t, series.ga, series.gp]);
  plots.se.setData([series.t, series.se, series.see]);
  plots.pilots.setData([series.t, series.pil]);
  plots.gps.setData([series.t, series.gps]);
  drawHeat(v);
}

// Pilot magnitudes over (u, v): the block detail line's beams, the estimated peak (+) and the steered beam (○).
function drawHeat(v) {
  const c = $("heat"), dpr = window.devicePixelRatio || 1, w = c.clientWidth, h = c.clientHeight;
  if (c.width !== w * dpr) { c.width = w * dpr; c.height = h * dpr; }
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0); g.clearRect(0, 0, w, h);
  const b = v.block;
  if (!b || !b.beams || !b.beams.length) {
    g.fillStyle = "#7d8a97"; g.font = "12px system-ui"; g.textAlign = "center";
    g.fillText("no block detail", w / 2, h / 2 - 6);
    g.fillText("(gs --block-detail-hz)", w / 2, h / 2 + 12); g.textAlign = "left";
    $("heat-caption").textContent = "pilot magnitudes over the beams measured";
    return;
  }
  let [u0, u1, v0, v1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (const [u, vv] of b.beams.concat([b.peak_uv, b.pred_uv])) { u0 = Math.min(u0, u); u1 = Math.max(u1, u); v0 = Math.min(v0, vv); v1 = Math.max(v1, vv); }
  const pad = 0.1 * Math.max(u1 - u0, v1 - v0, 0.02);
  u0 -= pad; u1 += pad; v0 -= pad; v1 += pad;
  const span = Math.max(u1 - u0, v1 - v0), su = (w - 10) / span, sv = (h - 10) / span;
  const s = Math.min(su, sv), ox = (w - (u1 - u0) * s) / 2, oy = (h - (v1 - v0) * s) / 2;
  const P = (u, vv) => [ox + (u - u0) * s, h - oy - (vv - v0) * s];
  const mmax = Math.max(...b.magnitudes, 1e-12);
  const cell = Math.max(3, Math.min(14, s * span / Math.sqrt(b.beams.length) * 0.8));
  b.beams.forEach(([u, vv], i) => {
    const m = b.magnitudes[i] / mmax, [x, y] = P(u, vv);
    g.fillStyle = `hsl(${240 - 240 * m}, 85%, ${25 + 35 * m}%)`; g.fillRect(x - cell / 2, y - cell / 2, cell, cell);
  });
  if (b.peak_uv) { const [x, y] = P(b.peak_uv[0], b.peak_uv[1]); g.strokeStyle = "#fff"; g.lineWidth = 2; g.beginPath(); g.moveTo(x - 7, y); g.lineTo(x + 7, y); g.moveTo(x, y - 7); g.lineTo(x, y + 7); g.stroke(); }
  if (b.pred_uv) { const [x, y] = P(b.pred_uv[0], b.pred_uv[1]); g.strokeStyle = "#58a6ff"; g.lineWidth = 1.5; g.beginPath(); g.arc(x, y, 5, 0, 2 * Math.PI); g.stroke(); }
  $("heat-caption").textContent = `block ${b.k}: ${b.beams.length} pilots · + peak · ○ prediction`;
}

window.addEventListener("resize", () => { if (plots) { for (const p of Object.values(plots)) p.setSize({ width: $("p-gain").clientWidth, height: 150 }); } });
connect();
