// The omnisurf console's page: polls the state and the latest picture,
// draws the touches on the display, and sends pause/play/step.
"use strict";

const token = new URLSearchParams(location.search).get("token");
const headers = token ? { "X-Omnisurf-Token": token } : {};
const palette = ["#e6194b", "#3cb44b", "#ffe119", "#0082c8", "#f58230", "#911eb4", "#46f0f0", "#f032e6"];
const $ = (id) => document.getElementById(id);

// What the page has done, for people and for the browser test.
window.omnisurf = { picturesShown: 0, lastPicture: null, fitPicture: null, touchIds: [], state: null };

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
  if (!s.method) {
    g.fillStyle = "#889";
    g.font = `${Math.round(20 * scale)}px system-ui, sans-serif`;
    g.fillText("no calibration: start with --calib FILE to see touches", 20 * scale, 40 * scale);
  }
}

async function drawPicture(index) {
  const response = await api("/api/frame.png");
  if (response.status === 204) return;
  const bitmap = await createImageBitmap(await response.blob());
  const canvas = $("depth");
  if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
    canvas.width = bitmap.width;
    canvas.height = bitmap.height;
  }
  canvas.getContext("2d").drawImage(bitmap, 0, 0);
  window.omnisurf.picturesShown += 1;
  window.omnisurf.lastPicture = index;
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
    if (s.picture !== null && s.picture !== window.omnisurf.lastPicture) {
      await drawPicture(s.picture);
    }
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
    $("guide-figures").textContent = g.proposed ? `L proposed: (${g.proposed[0][0].map((x) => x.toFixed(1))}) to (${g.proposed[0][1].map((x) => x.toFixed(1))}), τh ${g.proposed[1]} rows` : `${g.frames} frames recorded`;
  }
  $("guide-step1").textContent = g.method === "surface"
    ? `1. Keep the surface clear: ${g.empty_frames} frames of it empty`
    : "1. Move a fingertip over the whole surface, touching it";
  showFitPicture(g).catch((e) => problem(e.message));
  drawTargets(s);
}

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
