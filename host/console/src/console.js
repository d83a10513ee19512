// The omnisurf console's page: polls the state and the latest picture,
// draws the touches on the display, and sends pause/play/step.
"use strict";

const token = new URLSearchParams(location.search).get("token");
const headers = token ? { "X-Omnisurf-Token": token } : {};
const palette = ["#e6194b", "#3cb44b", "#ffe119", "#0082c8", "#f58230", "#911eb4", "#46f0f0", "#f032e6"];
const $ = (id) => document.getElementById(id);

// What the page has done, for people and for the browser test.
window.omnisurf = { picturesShown: 0, lastPicture: null, lastZone: null, lastPictures: [], fitPicture: null, touchIds: [], state: null, horizon: null, displayMessage: null };

async function api(path, options) {
  const response = await fetch(path, { ...options, headers: { ...headers, ...(options && options.headers) } });
  if (!response.ok && response.status !== 204) {
    throw new Error(`${path}: ${response.status} ${await response.text()}`);
  }
  return response;
}

async function control(cmd) {
  try {
    await api("/api/control", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ cmd }),
    });
    problem(null);
  } catch (e) {
    problem(e.message);
  }
}

function problem(text) {
  $("problem").hidden = !text;
  $("problem").textContent = text || "";
}

function showStats(s) {
  const kind = s.method ? `${s.source}, ${s.method} calibration` : s.guide ? `${s.source}, being calibrated (${s.guide.method})` : `${s.source}, no calibration (touches need --calib)`;
  $("source").textContent = kind;
  const state = $("playback");
  state.textContent = s.error ? "stopped" : s.ended ? "ended" : s.paused ? "paused" : "live";
  state.className = "state" + (s.ended || s.error ? " ended" : s.paused ? " paused" : "");
  $("pause").hidden = !s.pausable || s.paused || s.ended;
  $("play").hidden = !s.pausable || !s.paused || s.ended;
  $("step").hidden = !s.pausable || s.ended;
  $("frame").textContent = s.frame;
  $("fps").textContent = s.paused ? "paused" : s.fps.toFixed(1);
  $("frames").textContent = s.frames;
  $("unreadable").textContent = s.unreadable;
  $("detected").textContent = s.method ? s.detected : "no calibration";
  $("lost").textContent = s.lost;
  $("down").textContent = s.touches.length;
  $("started").textContent = s.touches_started;
  $("legend-zone").hidden = s.method !== "lateral";
  const list = $("touch-list");
  list.replaceChildren(...s.touches.map((t) => {
    const li = document.createElement("li");
    const [u, v] = t.trail[t.trail.length - 1];
    li.textContent = `touch ${t.id}: u ${u.toFixed(0)} v ${v.toFixed(0)}, ${t.height_mm.toFixed(1)} mm, sensor ${t.sensor}`;
    li.style.borderLeft = `0.4em solid ${palette[t.id % palette.length]}`;
    return li;
  }));
  if (s.error) problem(`the frame loop stopped: ${s.error}`);
}

function drawDisplay(s) {
  const canvas = $("display");
  const [w, h] = s.display;
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  const g = canvas.getContext("2d");
  g.fillStyle = "#0b0d10";
  g.fillRect(0, 0, w, h);
  g.strokeStyle = "#2a3340";
  g.lineWidth = 1;
  for (let x = 0; x <= w; x += w / 8) { g.beginPath(); g.moveTo(x, 0); g.lineTo(x, h); g.stroke(); }
  for (let y = 0; y <= h; y += h / 6) { g.beginPath(); g.moveTo(0, y); g.lineTo(w, y); g.stroke(); }
  const scale = Math.max(w, h) / 640;
  for (const t of s.touches) {
    const colour = palette[t.id % palette.length];
    g.strokeStyle = colour;
    g.lineWidth = 3 * scale;
    g.beginPath();
    t.trail.forEach(([u, v], i) => (i ? g.lineTo(u, v) : g.moveTo(u, v)));
    g.stroke();
    const [u, v] = t.trail[t.trail.length - 1];
    g.beginPath();
    g.arc(u, v, 14 * scale, 0, 2 * Math.PI);
    g.stroke();
    g.fillStyle = colour;
    g.font = `${Math.round(18 * scale)}px system-ui, sans-serif`;
    g.fillText(String(t.id), u + 18 * scale, v - 12 * scale);
  }
  const message = displayMessage(s);
  window.omnisurf.displayMessage = message;
  if (message) {
    g.fillStyle = "#889";
    g.font = `${Math.round(20 * scale)}px system-ui, sans-serif`;
    g.fillText(message, 20 * scale, 40 * scale);
  }
}

// Why the display shows no touches, if it shows none: no calibration, or
// one being made by the guide (touches follow once it is saved).
function displayMessage(s) {
  if (s.method) return null;
  const g = s.guide;
  if (!g) return "no calibration: start with --calib FILE to see touches";
  if (g.step === "fitted") return "fitted, not saved yet: Save to see touches here";
  // Saved: the console takes it from the next frame, or says why not.
  if (g.step === "saved") return g.message;
  return "being calibrated: touches show here once the calibration is saved";
}

// Several sensors (a fused surface): a view of each, side by side, made
// once from the first's; each shows its own depth image, zone and blobs.
function cameraViews(s) {
  const n = s.sensors.length;
  if (document.querySelectorAll("section.camera").length === n) return;
  const first = $("camera-0");
  for (let k = 1; k < n; k++) {
    const section = document.createElement("section");
    section.className = "camera";
    section.id = `camera-${k}`;
    const title = document.createElement("h2");
    title.textContent = `What sensor ${s.sensors[k].id} sees`;
    const canvas = document.createElement("canvas");
    canvas.id = `depth-${k}`;
    [canvas.width, canvas.height] = s.sensors[k].camera;
    canvas.setAttribute("aria-label", `depth image of sensor ${s.sensors[k].id}`);
    const legend = first.querySelector(".legend").cloneNode(true);
    for (const e of legend.querySelectorAll("[id]")) e.removeAttribute("id");
    for (const e of legend.querySelectorAll("[hidden]")) e.remove();
    section.append(title, canvas, legend);
    $("display").closest("section").before(section);
  }
  if (n > 1) {
    $("camera-title").textContent = `What sensor ${s.sensors[0].id} sees`;
    $("display-legend").textContent = `The touches fused from the ${n} sensors: each touch's id, where it is now (ring) and where it went (trail); the list below names the sensor that saw it best.`;
  }
}

function showSensors(s) {
  const list = $("sensor-list");
  list.hidden = s.sensors.length < 2;
  if (list.hidden) return;
  list.replaceChildren(...s.sensors.map((k) => {
    const li = document.createElement("li");
    li.textContent = `sensor ${k.id}: frame ${k.frame}, ${s.paused ? "paused" : `${k.fps.toFixed(1)} fps`}, ${k.frames} read, ${k.unreadable} dropped, lost ${k.lost} times${k.ended ? ", ended" : ""}`;
    return li;
  }));
}

async function drawPicture(k, index, zone) {
  const response = await api(`/api/frame.png?sensor=${k}`);
  if (response.status === 204) return;
  const bitmap = await createImageBitmap(await response.blob());
  const canvas = k === 0 ? $("depth") : $(`depth-${k}`);
  if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
    canvas.width = bitmap.width;
    canvas.height = bitmap.height;
  }
  canvas.getContext("2d").drawImage(bitmap, 0, 0);
  window.omnisurf.picturesShown += 1;
  window.omnisurf.lastPictures[k] = index;
  if (k === 0) {
    window.omnisurf.lastPicture = index;
    window.omnisurf.lastZone = zone;
  }
  $("shown").textContent = window.omnisurf.picturesShown;
}

async function tick() {
  try {
    const s = await (await api("/api/state")).json();
    window.omnisurf.state = s;
    for (const t of s.touches) {
      if (!window.omnisurf.touchIds.includes(t.id)) window.omnisurf.touchIds.push(t.id);
    }
    showStats(s);
    drawDisplay(s);
    showGuide(s);
    showHorizon(s);
    cameraViews(s);
    showSensors(s);
    const shown = window.omnisurf;
    await Promise.all(s.sensors.map((k, i) => {
      const changed = k.picture !== shown.lastPictures[i] || (i === 0 && k.zone_changes !== shown.lastZone);
      return k.picture !== null && changed ? drawPicture(i, k.picture, k.zone_changes) : null;
    }));
    if (!s.error) problem(null);
  } catch (e) {
    problem(`no answer from the console: ${e.message}`);
  }
  setTimeout(tick, 30);
}

async function calibrate(cmd) {
  try {
    await api("/api/calibrate", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ cmd }),
    });
    problem(null);
  } catch (e) {
    problem(e.message);
  }
}

const order = ["idle", "surface", "targets", "fitting", "fitted", "saved"];

// The guide's panel, and the target page: one target at a time at its
// display coordinates, its ring filling while the finger dwells.
function showGuide(s) {
  const g = s.guide;
  $("guide").hidden = !g;
  if (!g) return;
  $("guide-step").textContent = g.step === "targets" ? `(target ${Math.min(g.held + 1, g.targets.length)} of ${g.targets.length})` : `(${g.step})`;
  for (const li of document.querySelectorAll("#guide-steps li")) {
    const at = order.indexOf(li.dataset.step), now = order.indexOf(g.step === "fitting" ? "fitted" : g.step);
    li.className = at === now ? "now" : at < now ? "done" : "";
  }
  $("guide-message").textContent = g.message;
  $("cal-start").disabled = g.step !== "idle";
  $("cal-done").disabled = g.step !== "surface";
  $("cal-undo").disabled = !["surface", "targets", "fitted"].includes(g.step);
  $("cal-save").disabled = g.step !== "fitted";
  const checks = $("guide-checks");
  checks.hidden = !g.fit;
  if (g.fit) {
    const body = checks.tBodies[0];
    body.replaceChildren(...g.fit.checks.map((c, i) => {
      const tr = document.createElement("tr");
      tr.className = c.outlier ? "outlier" : "";
      const r = c.residual_px === null ? "no touch" : `${c.residual_px.toFixed(2)} px${c.outlier ? " (left out)" : ""}`;
      for (const text of [i + 1, `${c.target[0].toFixed(0)}, ${c.target[1].toFixed(0)}`, `${c.frames[0]}-${c.frames[1]}`, r]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.append(td);
      }
      return tr;
    }));
    const f = g.fit;
    $("guide-figures").replaceChildren(`H: ${f.targets_used} of ${f.checks.length} targets, RMS ${f.homography_rms_px.toFixed(2)} px.`,
      ...f.report.flatMap((line) => [document.createElement("br"), line]));
  } else {
    $("guide-figures").textContent = g.proposed ? `L ${g.horizon_moved ? "moved on the picture" : "proposed"}: (${g.proposed[0][0].map((x) => x.toFixed(1))}) to (${g.proposed[0][1].map((x) => x.toFixed(1))}), τh ${g.proposed[1]} rows` : `${g.frames} frames recorded`;
  }
  $("guide-step1").textContent = g.method === "surface"
    ? `1. Keep the surface clear: ${g.empty_frames} frames of it empty`
    : "1. Move a fingertip over the whole surface, touching it";
  showFitPicture(g).catch((e) => problem(e.message));
  drawTargets(s);
}

// Lateral: the horizon line L and the zone's top edge (τh rows above it)
// over the live picture; in step 2 either can be dragged (pointer events:
// mouse, pen or finger) or moved a row with the arrow keys, and the new L
// and τh are sent to the console, whose fit then uses them.
const horizon = { line: null, drag: null, pending: null, editable: false };

function showHorizon(s) {
  const g = s.guide, c = $("horizon");
  const p = g && g.method === "lateral" ? g.proposed : null;
  c.hidden = !p;
  $("legend-horizon").hidden = !p;
  if (!p) {
    horizon.line = null;
    return;
  }
  horizon.editable = g.step === "targets" || g.step === "fitted";
  $("legend-drag").hidden = !horizon.editable;
  c.classList.toggle("editable", horizon.editable);
  horizon.line = { u: [p[0][0][0], p[0][1][0]], v: [p[0][0][1], p[0][1][1]], rows: p[1] };
  if (c.width !== s.camera[0] || c.height !== s.camera[1]) {
    c.width = s.camera[0];
    c.height = s.camera[1];
  }
  drawHorizon();
}

// What is drawn: the drag under way, else the value being sent, else the console's.
function shownHorizon() {
  return horizon.drag ? horizon.drag.now : horizon.pending || horizon.line;
}

function drawHorizon() {
  const c = $("horizon"), h = shownHorizon();
  const g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  if (!h) return;
  const at = (x, up) => h.v[0] + (h.v[1] - h.v[0]) * (x - h.u[0]) / (h.u[1] - h.u[0]) - up;
  const w = c.width;
  g.lineWidth = 2;
  g.strokeStyle = horizon.drag ? "#f58230" : "#ffe119";
  g.setLineDash([]);
  g.beginPath(); g.moveTo(0, at(0, 0)); g.lineTo(w, at(w, 0)); g.stroke();
  g.setLineDash([8, 6]);
  g.beginPath(); g.moveTo(0, at(0, h.rows)); g.lineTo(w, at(w, h.rows)); g.stroke();
  g.setLineDash([]);
  g.font = "14px system-ui, sans-serif";
  g.fillStyle = g.strokeStyle;
  const y = at(8, 0);
  g.fillText(`L, τh ${h.rows} rows`, 8, y > 24 ? y - 6 : y + 18);
  c.setAttribute("aria-valuemin", "0");
  c.setAttribute("aria-valuemax", String(c.height - 1));
  c.setAttribute("aria-valuenow", String(Math.round((h.v[0] + h.v[1]) / 2)));
  c.setAttribute("aria-valuetext", `L at rows ${h.v[0].toFixed(1)} to ${h.v[1].toFixed(1)}, zone ${h.rows} rows`);
  window.omnisurf.horizon = { v: h.v.slice(), rows: h.rows, dragging: !!horizon.drag };
}

// L moved by `dv` rows and τh by `drows`, kept inside the image.
function movedHorizon(from, dv, drows) {
  const height = $("horizon").height;
  const lo = -Math.min(...from.v), hi = height - 1 - Math.max(...from.v);
  const d = Math.max(lo, Math.min(hi, dv));
  return { u: from.u, v: from.v.map((x) => x + d), rows: Math.max(1, Math.min(height, from.rows + drows)) };
}

async function sendHorizon(h) {
  horizon.pending = h;
  drawHorizon();
  try {
    const response = await api("/api/calibrate", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ cmd: "horizon", v: h.v, rows: h.rows }),
    });
    const g = await response.json();
    if (g.proposed) horizon.line = { u: h.u, v: [g.proposed[0][0][1], g.proposed[0][1][1]], rows: g.proposed[1] };
    problem(null);
  } catch (e) {
    problem(e.message);
  }
  horizon.pending = null;
  drawHorizon();
}

// Where a pointer event falls on the picture, image pixels.
function imagePoint(e) {
  const c = $("horizon"), r = c.getBoundingClientRect();
  return [(e.clientX - r.left) * c.width / r.width, (e.clientY - r.top) * c.height / r.height];
}

$("horizon").addEventListener("pointerdown", (e) => {
  const h = shownHorizon();
  if (!horizon.editable || !h || horizon.pending) return;
  const [x, y] = imagePoint(e);
  const onL = h.v[0] + (h.v[1] - h.v[0]) * (x - h.u[0]) / (h.u[1] - h.u[0]);
  const reach = 12 * $("horizon").height / $("horizon").getBoundingClientRect().height;
  const mode = Math.abs(y - onL) <= reach ? "line" : Math.abs(y - (onL - h.rows)) <= reach ? "rows" : null;
  if (!mode) return;
  e.preventDefault();
  $("horizon").setPointerCapture(e.pointerId);
  $("horizon").focus();
  horizon.drag = { mode, y, from: h, now: h };
  drawHorizon();
});
$("horizon").addEventListener("pointermove", (e) => {
  const d = horizon.drag;
  if (!d) return;
  const dy = Math.round(imagePoint(e)[1] - d.y);
  d.now = d.mode === "line" ? movedHorizon(d.from, dy, 0) : movedHorizon(d.from, 0, -dy);
  drawHorizon();
});
$("horizon").addEventListener("pointerup", () => {
  const d = horizon.drag;
  horizon.drag = null;
  if (!d) return;
  if (d.now.v[0] !== d.from.v[0] || d.now.rows !== d.from.rows) sendHorizon(d.now);
  else drawHorizon();
});
$("horizon").addEventListener("pointercancel", () => {
  horizon.drag = null;
  drawHorizon();
});
$("horizon").addEventListener("keydown", (e) => {
  const h = shownHorizon();
  if (!horizon.editable || !h || horizon.drag || !["ArrowUp", "ArrowDown"].includes(e.key)) return;
  e.preventDefault();
  const step = e.key === "ArrowUp" ? -1 : 1;
  const moved = e.shiftKey ? movedHorizon(h, 0, -step) : movedHorizon(h, step, 0);
  if (moved.v[0] !== h.v[0] || moved.rows !== h.rows) sendHorizon(moved);
});

// Surface: the error map of the empty surface's fit, fetched once per fit.
let fitPicture = null;
async function showFitPicture(g) {
  $("guide-empty-fit").replaceChildren(...g.empty_fit.flatMap((line, i) => i ? [document.createElement("br"), line] : [line]));
  const want = g.picture;
  if (want === fitPicture) return;
  fitPicture = want;
  $("guide-fit").hidden = want === null;
  if (want === null) return;
  const response = await api("/api/fit.png");
  if (response.status === 204) return;
  const bitmap = await createImageBitmap(await response.blob());
  const canvas = $("guide-fit-picture");
  canvas.width = bitmap.width;
  canvas.height = bitmap.height;
  canvas.getContext("2d").drawImage(bitmap, 0, 0);
  window.omnisurf.fitPicture = want;
}

function drawTargets(s) {
  const g = s.guide, c = $("targets");
  if (c.width !== s.display[0] || c.height !== s.display[1]) {
    c.width = s.display[0];
    c.height = s.display[1];
  }
  const ctx = c.getContext("2d");
  ctx.fillStyle = "#000";
  ctx.fillRect(0, 0, c.width, c.height);
  ctx.font = "28px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.fillStyle = "#ddd";
  const k = g.held;
  if (g.step !== "targets" || k >= g.targets.length) {
    ctx.fillText(g.message, c.width / 2, c.height / 2);
    return;
  }
  const [u, v] = g.targets[k];
  const r = 40;
  ctx.strokeStyle = "#555";
  ctx.lineWidth = 10;
  ctx.beginPath();
  ctx.arc(u, v, r, 0, 2 * Math.PI);
  ctx.stroke();
  ctx.strokeStyle = "#3cb44b";
  ctx.beginPath();
  ctx.arc(u, v, r, -Math.PI / 2, -Math.PI / 2 + 2 * Math.PI * Math.min(g.dwell, 1));
  ctx.stroke();
  ctx.strokeStyle = "#fff";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(u - 20, v); ctx.lineTo(u + 20, v);
  ctx.moveTo(u, v - 20); ctx.lineTo(u, v + 20);
  ctx.stroke();
  const below = v < c.height - 120;
  ctx.fillText(`target ${k + 1} of ${g.targets.length}`, u < 200 ? 200 : u > c.width - 200 ? c.width - 200 : u, below ? v + 90 : v - 70);
  ctx.font = "22px system-ui, sans-serif";
  ctx.fillText(g.message, c.width / 2, below ? c.height - 30 : 40);
  ctx.fillStyle = "#889";
  ctx.fillText("hold the fingertip on the cross until the ring is full", c.width / 2, below ? c.height - 62 : 72);
}

$("cal-start").addEventListener("click", () => calibrate("start"));
$("cal-done").addEventListener("click", () => calibrate("done"));
$("cal-undo").addEventListener("click", () => calibrate("undo"));
$("cal-save").addEventListener("click", () => calibrate("save"));
$("cal-targets").addEventListener("click", () => $("targets").requestFullscreen());
$("pause").addEventListener("click", () => control("pause"));
$("play").addEventListener("click", () => control("play"));
$("step").addEventListener("click", () => control("step"));
$("feedback").addEventListener("click", () => $("display").requestFullscreen());
tick();
