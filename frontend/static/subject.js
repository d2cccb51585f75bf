// aclab subject page: viser task view (iframe: the static scene, no input) + one canvas + pointer overlay + HUD.
// The projection maths mirrors backend/runner/projection.py (fitCamera, screenToPlane): a head-on camera on
// +z, vertical fov so the workspace (plus margin) fills the view; the task plane maps linearly to the screen.
// Its constants, the session states and the task kinds come from GET /api/contract (never a copy here).
//
// One picture: everything that moves — the tip (pink dot), the hand marker (grey ring: where the mouse holds
// the stylus), the force cue (an orange line from the tip to the hand, thicker with |f|), the active target
// (green) and its wall, the start pose to reach — is drawn on one canvas from one state message; viser shows
// only the static task.  Bounded work per message: a state message is parsed, acknowledged (the server sends
// the next one only then, so a slow page never queues stale frames: backend/api/pointer_socket.py) and kept
// as the latest; the page draws at the display's frame rate (requestAnimationFrame) from the latest state,
// touching the DOM only where a shown value changed.  The overlay's box is measured on resize only, so a
// pointer event costs no layout.  The page sends its pointer position at least every KEEPALIVE_MS even when
// the mouse rests, so a silent stream means lost input, never a resting hand; a lost connection is retried
// at once (the server keeps the trial for its grace period), and a closed page says "bye".
"use strict";

let CONTRACT = null, ST = null, KIND = null;   // set by init() from /api/contract before anything renders
const KEEPALIVE_MS = 20, CUE_MIN_N = 0.05, RETRY_MS = [100, 250, 500, 1000];
const C = { cue: "rgb(255,140,0)", hand: "rgb(90,90,90)", tip: "rgb(230,20,120)", active: "rgb(30,170,60)",
            wall: "rgb(20,20,20)", hatch: "rgb(90,90,90)", start: "rgb(30,170,60)" };
const HAND_RING_M = 0.003, TIP_M = 0.0022, TARGET_M = 0.003, WALL_HALF_M = 0.025, HATCH_M = 0.004;  // m

function fitCamera(ws, aspect, distance = CONTRACT.camera.distance, margin = CONTRACT.camera.margin) {
  const hw = 0.5 * (ws.x_max - ws.x_min) * (1 + margin);
  const hh = 0.5 * (ws.y_max - ws.y_min) * (1 + margin);
  const halfH = Math.max(hh, hw / aspect);
  return { cx: 0.5 * (ws.x_min + ws.x_max), cy: 0.5 * (ws.y_min + ws.y_max), z_plane: 0.5 * (ws.z_min + ws.z_max),
           distance, fov_y: 2 * Math.atan(halfH / distance), aspect };
}

function screenToPlane(u, v, width, height, cam) {
  const halfH = cam.distance * Math.tan(0.5 * cam.fov_y);
  const ndcX = 2 * u / width - 1, ndcY = 1 - 2 * v / height;
  return [cam.cx + ndcX * halfH * (width / height), cam.cy + ndcY * halfH];
}

function planeToScreen(x, y, width, height, cam) {
  const halfH = cam.distance * Math.tan(0.5 * cam.fov_y), halfW = halfH * (width / height);
  return [(1 + (x - cam.cx) / halfW) * width / 2, (1 - (y - cam.cy) / halfH) * height / 2];
}

const token = decodeURIComponent(location.pathname.split("/")[2] || "");
const overlay = document.getElementById("overlay"), canvas = document.getElementById("cue");
const $ = (id) => document.getElementById(id);
const aclab = window.aclab = { latency: [], sent: 0, state: null, tip: null, ws: null, handled: 0, drawn: 0,
                               reconnects: 0, fitCamera, screenToPlane, planeToScreen };
let workspace = null, seq = 0, lastAck = -1, epoch = 0, retry = 0;
let box = null;                               // the overlay's box and camera: measured on resize, never per event
let sessionDirty = false, frameAsked = false, placedKey = null, drawnKey = null, lastState = null;
const shown = {};                             // text last written into each element (write only on change)

function setText(id, text) { if (shown[id] !== text) { shown[id] = text; $(id).textContent = text; } }

function measure() {
  if (!workspace) return;
  const r = overlay.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  box = { left: r.left, top: r.top, w: r.width, h: r.height, dpr, cam: fitCamera(workspace, r.width / r.height) };
  canvas.width = Math.round(r.width * dpr); canvas.height = Math.round(r.height * dpr);   // (this clears it)
  placedKey = null; drawnKey = null;          // the dialog placed and the picture drawn again for the new size
  askFrame();
}

function toPlane(ev) { return screenToPlane(ev.clientX - box.left, ev.clientY - box.top, box.w, box.h, box.cam); }

function detailText(j, status) {               // a refusal in words (the server's message, never raw JSON)
  const d = j && j.detail;
  if (typeof d === "string") return d;
  if (Array.isArray(d)) return d.map((e) => e.msg || String(e)).join("; ");
  return `The lab service refused this (error ${status}).`;
}

async function post(path, body) {
  const r = await fetch(`/api/s/${encodeURIComponent(token)}/${path}`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}) });
  const j = await r.json().catch(() => ({}));
  if (!r.ok) showError(detailText(j, r.status));
  else takeSession(j);
  return j;
}

// an error stays until the subject's next action (a click or Begin), never overwritten by the state stream
function showError(text) { const e = $("error"); e.textContent = text; e.hidden = false; }
function clearError() { const e = $("error"); e.textContent = ""; e.hidden = true; }

// the dialog goes where it covers none of the task's points: top, bottom, left or right (the first clear one)
function placePanel(s) {
  const panel = $("panel");
  if (panel.hidden || !box) return;
  const pts = [...(s.ends || []), ...(s.centre ? [s.centre] : []), ...(s.targets || [])]
    .map(([x, y]) => planeToScreen(x, y, box.w, box.h, box.cam));
  const margin = 24;
  const covered = () => { const b = panel.getBoundingClientRect();
    return pts.filter(([u, v]) => u >= b.left - margin && u <= b.right + margin && v >= b.top - margin && v <= b.bottom + margin).length; };
  let best = null;
  for (const place of ["top", "bottom", "left", "right"]) {
    panel.className = panel.dataset.place = place;
    const n = covered();
    if (best === null || n < best.n) best = { place, n };
    if (n === 0) break;
  }
  panel.className = panel.dataset.place = best.place;
  panel.dataset.covers = best.n;
}

function takeSession(s) { if (s && s.state) { aclab.state = s; sessionDirty = true; askFrame(); } }

function render(s) {
  const p = s.progress || {};
  const block = p.block === KIND.PATH ? "path-following" : p.block === KIND.TARGET ? "target-reaching" : "";
  const n = p.total ?? p.n, k = Math.min((p.index ?? 0) + 1, n);    // one count over the whole session
  const done = s.state === ST.COMPLETED ? n : (p.index ?? 0);
  setText("progress", s.state === ST.COMPLETED ? `All ${n} tasks done` : `Task ${k} of ${n} (${block})`);
  $("progressbar").style.width = `${n ? Math.round(100 * done / n) : 0}%`;
  $("progressbox").title = `${done} of ${n} tasks done`;
  const panel = $("panel"), begin = $("begin"), prompt = $("prompt");
  let dialog = null, ask = null;
  if (s.state === ST.WAITING) dialog = ["Please wait", "The operator will start the session."];
  else if (s.state === ST.INSTRUCTIONS)
    dialog = [`Task ${k} of ${n}`, s.instructions || `Next ${block} task.`, s.last_trial && s.last_trial.status !== "completed"
      ? "The previous attempt was interrupted; this task starts again." : "", true];
  else if (s.state === ST.CHOOSE_START) ask = "Click either end of the path to start there.";
  else if (s.state === ST.TO_START) ask = "Move the grey ring onto the pink tip in the green circle: the task starts there.";
  else if (s.state === ST.REST) dialog = ["Rest", "Take a break. The target-reaching tasks follow.", `${Math.ceil(s.rest_left)} s left`];
  else if (s.state === ST.PAUSED) dialog = ["Paused", "The operator paused the session. Please wait."];
  else if (s.state === ST.COMPLETED) dialog = ["Thank you", "The session is complete."];
  else if (s.state === ST.ABORTED) dialog = ["Stopped", "The operator stopped the session."];
  panel.hidden = !dialog; prompt.hidden = !ask;
  if (ask) setText("prompt", ask);
  if (dialog) {
    setText("panel-title", dialog[0]); setText("panel-text", dialog[1] || ""); setText("panel-extra", dialog[2] || "");
    begin.hidden = !dialog[3];
  }
  if (s.start_error) showError(s.start_error);
  $("hold").hidden = !(s.state === ST.RUNNING && s.kind === KIND.TARGET);
  const key = `${s.state}/${p.index}/${panel.hidden}`;
  if (key !== placedKey) { placedKey = key; placePanel(s); }   // layout only when the dialog changes
  document.body.dataset.state = s.state;
  // a session nobody has started has no task view yet (it holds nothing): connect the view once it starts
  if (lastState === ST.WAITING && s.state !== ST.WAITING && $("view").src) $("view").src = $("view").src;
  lastState = s.state;
  document.body.dataset.trialIndex = p.index;
}

function onTip(m) {
  aclab.tip = m; aclab.handled++;
  if (aclab.onTipHook) aclab.onTipHook(m, performance.now());   // benches/tests observe every state message
  if (m.session) takeSession(m.session);
  if (m.ack_epoch === epoch && m.ack_seq > lastAck && m.ack_seq >= 0) {   // first state reflecting a newer sample
    lastAck = m.ack_seq;
    aclab.latency.push(performance.now() - m.ack_client_t);
    if (aclab.latency.length > 5000) aclab.latency.shift();
  }
  askFrame();
}

function askFrame() { if (!frameAsked) { frameAsked = true; requestAnimationFrame(frame); } }

function frame() {                            // at most once per display frame, from the latest state
  frameAsked = false;
  if (sessionDirty && aclab.state) { sessionDirty = false; render(aclab.state); }
  const m = aclab.tip;
  if (m) {
    setText("phase", m.phase_name ? `phase: ${m.phase_name}` : "");
    const hold = `${Math.round(100 * (m.hold || 0))}%`;
    if (shown.holdbar !== hold) { shown.holdbar = hold; $("holdbar").style.width = hold; }
  }
  draw(m, aclab.state);
}

// a station that cannot be reached for STATION_GONE_MS has stopped: the subject is told to reopen the link (the
// operator gives one of another station; finished tasks are in the store), while the page keeps trying in case
// this station comes back (a shorter loss is a dropped connection: the server keeps the trial for its grace)
const STATION_GONE_MS = 8000;
let lostSince = null;

function stationStopped() {
  setText("conn", "this station stopped — reopen your link");
  document.body.dataset.station = "stopped";
  $("panel").hidden = false; $("begin").hidden = true; $("prompt").hidden = true;
  setText("panel-title", "This station stopped");
  setText("panel-text", "The computer running your session stopped. Please reopen your link " +
    "(ask the operator for one if it does not work); the tasks you finished are kept.");
  setText("panel-extra", "");
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/s/${encodeURIComponent(token)}/pointer`);
  let opened = false;
  aclab.ws = ws;
  ws.onopen = () => {
    opened = true; retry = 0; lostSince = null; delete document.body.dataset.station;
    setText("conn", "connected"); placedKey = null; sessionDirty = !!aclab.state; askFrame();
  };
  ws.onclose = (ev) => {
    if (aclab.ws !== ws) return;
    aclab.ws = null; epoch = 0;
    if (lostSince === null) lostSince = performance.now();
    // not reached for STATION_GONE_MS (a server's refusal has a 4xxx code, a reachable one opens): stopped
    if (!opened && ev.code === 1006 && performance.now() - lostSince >= STATION_GONE_MS) stationStopped();
    else if (document.body.dataset.station !== "stopped") setText("conn", "connection lost — reconnecting…");
    setTimeout(connect, RETRY_MS[Math.min(retry++, RETRY_MS.length - 1)]);
  };
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type === "tip") {
      if (m.k) ws.send(`{"type":"ack","k":${m.k}}`);   // taken: the server may send the next (newest) frame
      onTip(m);
    } else if (m.type === "hello") {
      if (aclab.epoch) aclab.reconnects++;
      epoch = aclab.epoch = m.epoch; seq = 0; lastAck = -1;             // a new sequence per connection
    }
  };
}

// the moving picture, on the canvas above the view (device pixels = CSS pixels × dpr)
function draw(m, s) {
  // nothing that shows changed (to a tenth of a pixel): the canvas stays as it is (no repaint while the hand rests)
  const key = box && m ? [box.w, box.h, s && s.state, m.active_target, ...(s && s.start ? s.start : []),
    ...[m.x, m.y, m.hx, m.hy].map((v) => Math.round(1e5 * (v || 0))), Math.round(20 * (m.f || 0))].join() : null;
  if (key !== null && key === drawnKey) return;
  drawnKey = key;
  aclab.drawn++;
  const g = canvas.getContext("2d");
  g.setTransform(1, 0, 0, 1, 0, 0);
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!box || !m || m.hx == null || !isFinite(m.hx)) return;
  const { w, h, cam, dpr } = box;
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  const P = (x, y) => planeToScreen(x, y, w, h, cam);
  const px = w / (2 * cam.distance * Math.tan(0.5 * cam.fov_y) * (w / h));   // pixels per metre
  const running = s && s.state === ST.RUNNING && m.t != null;
  const disc = ([u, v], r, colour) => { g.fillStyle = colour; g.beginPath(); g.arc(u, v, r, 0, 2 * Math.PI); g.fill(); };
  if (running && s.targets && m.active_target >= 0) drawActive(g, P, px, s, m.active_target);
  let tip = null;
  if (s && s.state === ST.TO_START && s.start) {
    const [sx, sy, tol] = s.start;
    tip = P(sx, sy);
    g.strokeStyle = C.start; g.lineWidth = 2; g.setLineDash([5, 4]);
    g.beginPath(); g.arc(tip[0], tip[1], Math.max(8, tol * px), 0, 2 * Math.PI); g.stroke(); g.setLineDash([]);
  } else if (running) tip = P(m.x, m.y);
  const hand = P(m.hx, m.hy);
  const f = running ? Math.hypot(m.fx || 0, m.fy || 0) || m.f || 0 : 0;
  aclab.cue = { f, shown: f >= CUE_MIN_N, tip, hand };
  if (tip) disc(tip, Math.max(4, TIP_M * px), C.tip);
  if (tip && f >= CUE_MIN_N) {                // the force cue over the tip: tip → hand, 2 px + 4 px per newton
    g.strokeStyle = C.cue; g.lineCap = "round"; g.lineWidth = Math.min(16, 2 + 4 * f);
    g.beginPath(); g.moveTo(tip[0], tip[1]); g.lineTo(hand[0], hand[1]); g.stroke();
  }
  g.strokeStyle = C.hand; g.lineWidth = 2;
  g.beginPath(); g.arc(hand[0], hand[1], Math.max(6, HAND_RING_M * px), 0, 2 * Math.PI); g.stroke();
}

function drawActive(g, P, px, s, k) {         // the active target (green) and its wall, hatched on the far side
  const [tx, ty] = s.targets[k];
  const [u, v] = P(tx, ty);
  g.fillStyle = C.active; g.beginPath(); g.arc(u, v, Math.max(5, TARGET_M * px), 0, 2 * Math.PI); g.fill();
  const wall = s.walls && s.walls[k];
  if (!wall) return;
  const [wx, wy, nx, ny] = wall, ax = -ny, ay = nx;
  const a = P(wx - WALL_HALF_M * ax, wy - WALL_HALF_M * ay), b = P(wx + WALL_HALF_M * ax, wy + WALL_HALF_M * ay);
  g.strokeStyle = C.wall; g.lineWidth = 4; g.lineCap = "butt";
  g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
  g.strokeStyle = C.hatch; g.lineWidth = 1; g.beginPath();
  for (let i = 0; i <= 10; i++) {
    const t = -WALL_HALF_M + i * WALL_HALF_M / 5, p0 = P(wx + t * ax, wy + t * ay);
    const p1 = P(wx + t * ax + HATCH_M * nx, wy + t * ay + HATCH_M * ny);
    g.moveTo(p0[0], p0[1]); g.lineTo(p1[0], p1[1]);
  }
  g.stroke();
}

let lastPlane = null, lastSent = 0;
function send(samples) {
  aclab.ws.send(JSON.stringify({ type: "pointer", samples }));
  aclab.sent += samples.length;
  lastSent = performance.now();
}

overlay.addEventListener("pointermove", (e) => {
  if (!box) return;
  const evs = e.getCoalescedEvents ? e.getCoalescedEvents() : [];
  const list = evs.length ? evs : [e];
  lastPlane = toPlane(list[list.length - 1]);
  if (!aclab.ws || aclab.ws.readyState !== 1 || !epoch) return;
  send(list.map((ev) => { const [x, y] = toPlane(ev); return [seq++, ev.timeStamp, x, y]; }));
});

setInterval(() => {                           // keep-alive: the resting mouse's position, ≥ 1000/KEEPALIVE_MS Hz
  if (!lastPlane || !aclab.ws || aclab.ws.readyState !== 1 || !epoch) return;
  const now = performance.now();
  if (now - lastSent >= KEEPALIVE_MS - 2) { send([[seq++, now, lastPlane[0], lastPlane[1]]]); aclab.keepalive = (aclab.keepalive || 0) + 1; }
}, KEEPALIVE_MS / 2);

overlay.addEventListener("pointerdown", (e) => {
  clearError();                               // the next action clears the previous error
  const s = aclab.state;
  if (!s || s.state !== ST.CHOOSE_START || !s.ends || !box) return;
  const [x, y] = toPlane(e);
  const d = s.ends.map(([ex, ey]) => Math.hypot(ex - x, ey - y));
  const k = d[0] <= d[1] ? 0 : 1;
  if (d[k] <= CONTRACT.camera.start_pick_radius) post("start-end", { end: k });
  else showError(`Click closer to one end of the path (you clicked ${(1e3 * d[k]).toFixed(0)} mm from the nearest end).`);
});

$("begin").addEventListener("click", () => { clearError(); post("begin"); });
addEventListener("resize", measure);
addEventListener("pagehide", () => {           // closed or reloaded: the trial ends now (no grace to wait out)
  if (aclab.ws && aclab.ws.readyState === 1) aclab.ws.send('{"type":"bye"}');
});

async function init() {
  const c = await fetch("/api/contract");
  if (!c.ok) { $("progress").textContent = `The lab service did not answer (${c.status}).`; return; }
  CONTRACT = aclab.contract = await c.json();
  ST = CONTRACT.session_states; KIND = CONTRACT.task_kinds;
  const r = await fetch(`/api/s/${encodeURIComponent(token)}/state?aspect=${innerWidth / innerHeight}`);
  if (!r.ok) { $("progress").textContent = "This link no longer works. Please ask the operator for a new one."; return; }
  const s = await r.json();
  workspace = aclab.workspace = s.workspace;
  measure();
  takeSession(s);
  // The view comes from another host name of this same server and port when there is one (ACLAB_VIEW_HOST,
  // or the loopback alias): a cross-site iframe gets its own renderer process, so WebGL frames never hold up
  // this page's pointer events and websocket.  Otherwise it is same-origin.
  const alias = { "127.0.0.1": "localhost", "localhost": "127.0.0.1" }[location.hostname];
  const host = s.view_host || alias;
  const origin = host ? `${location.protocol}//${host}${location.port ? ":" + location.port : ""}` : "";
  $("view").src = `${origin}/s/${encodeURIComponent(token)}/view/?hideViserLogo`;
  connect();
}
init();
