// aclab subject page: viser task view (iframe, no input) + pointer overlay + protocol HUD.
// The projection maths mirrors backend/runner/projection.py (fitCamera, screenToPlane): a head-on camera on
// +z, vertical fov so the workspace (plus margin) fills the view; the task plane maps linearly to the screen.
// Its constants, the session states and the task kinds come from GET /api/contract (never a copy here).
// On a canvas above the view the page draws, from the 100 Hz state stream, the hand marker (a grey ring:
// where the mouse holds the stylus) and the force cue (an orange line from the tip to the hand, thicker
// with |f|); the tip and the task are drawn by viser.  The page sends its pointer position at least every
// KEEPALIVE_MS even when the mouse rests, so a silent stream means lost input, never a resting hand.
"use strict";

let CONTRACT = null, ST = null, KIND = null;   // set by init() from /api/contract before anything renders
const KEEPALIVE_MS = 20, CUE_MIN_N = 0.05, CUE_COLOUR = "rgb(255,140,0)", HAND_COLOUR = "rgb(90,90,90)";
const HAND_RING_M = 0.003;                                                        // ring radius, m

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

const token = decodeURIComponent(location.pathname.split("/")[2] || "");
const overlay = document.getElementById("overlay");
const $ = (id) => document.getElementById(id);
const aclab = window.aclab = { latency: [], sent: 0, state: null, tip: null, ws: null, fitCamera, screenToPlane };
let workspace = null, seq = 0, lastAck = -1, lastState = null, epoch = 0;

function camera() {
  const r = overlay.getBoundingClientRect();
  return { cam: fitCamera(workspace, r.width / r.height), rect: r };
}

function planeToScreen(x, y, width, height, cam) {
  const halfH = cam.distance * Math.tan(0.5 * cam.fov_y), halfW = halfH * (width / height);
  return [(1 + (x - cam.cx) / halfW) * width / 2, (1 - (y - cam.cy) / halfH) * height / 2];
}
aclab.planeToScreen = planeToScreen;

function toPlane(ev, c) {
  return screenToPlane(ev.clientX - c.rect.left, ev.clientY - c.rect.top, c.rect.width, c.rect.height, c.cam);
}

async function post(path, body) {
  const r = await fetch(`/api/s/${encodeURIComponent(token)}/${path}`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}) });
  const j = await r.json().catch(() => ({}));
  if (!r.ok) showError(typeof j.detail === "string" ? j.detail : j.detail ? JSON.stringify(j.detail) : `error ${r.status}`);
  else render(j);
  return j;
}

// an error stays until the subject's next action (a click or Begin), never overwritten by the state stream
function showError(text) { const e = $("error"); e.textContent = text; e.hidden = false; }
function clearError() { const e = $("error"); e.textContent = ""; e.hidden = true; }

// the dialog goes to the top or the bottom, whichever keeps it clear of the start points and the centre
function placePanel(s) {
  const panel = $("panel");
  if (panel.hidden || !workspace) return;
  const c = camera(), pts = [...(s.ends || []), ...(s.centre ? [s.centre] : [])]
    .map(([x, y]) => planeToScreen(x, y, c.rect.width, c.rect.height, c.cam));
  const margin = 24;
  const clear = () => { const b = panel.getBoundingClientRect();
    return pts.every(([u, v]) => u < b.left - margin || u > b.right + margin || v < b.top - margin || v > b.bottom + margin); };
  panel.dataset.place = "top"; panel.className = "top";
  if (!clear()) { panel.dataset.place = "bottom"; panel.className = "bottom"; }
}

function render(s) {
  if (!s) return;
  aclab.state = s;
  const p = s.progress || {};
  const block = p.block === KIND.PATH ? "path-following" : p.block === KIND.TARGET ? "target-reaching" : "";
  const k = (p.index ?? 0) + 1, n = p.total ?? p.n;            // over the whole session, never per block
  $("progress").textContent = s.state === ST.COMPLETED ? "All tasks done" : `Task ${k} of ${n} (${block})`;
  const panel = $("panel"), begin = $("begin"), prompt = $("prompt");
  panel.hidden = true; begin.hidden = true; prompt.hidden = true;
  const show = (title, text, extra = "", withBegin = false) => {
    panel.hidden = false; $("panel-title").textContent = title; $("panel-text").textContent = text || "";
    $("panel-extra").textContent = extra; begin.hidden = !withBegin;
  };
  if (s.state === ST.WAITING) show("Please wait", "The operator will start the session.");
  else if (s.state === ST.INSTRUCTIONS)
    show(`Task ${k} of ${n}`, s.instructions || `Next ${block} task.`,
         s.last_trial && s.last_trial.status !== "completed" ? "The previous attempt was interrupted; this task starts again." : "", true);
  else if (s.state === ST.CHOOSE_START) { prompt.hidden = false; prompt.textContent = "Click either end of the path to start there."; }
  else if (s.state === ST.REST) show("Rest", "Take a break. The target-reaching tasks follow.", `${Math.ceil(s.rest_left)} s left`);
  else if (s.state === ST.PAUSED) show("Paused", "The operator paused the session. Please wait.");
  else if (s.state === ST.COMPLETED) show("Thank you", "The session is complete.");
  else if (s.state === ST.ABORTED) show("Stopped", "The operator stopped the session.");
  $("hold").hidden = !(s.state === ST.RUNNING && s.kind === KIND.TARGET);
  placePanel(s);
  document.body.dataset.state = s.state;
  // a session nobody has started has no task view yet (it holds nothing): connect the view once it starts
  if (lastState === ST.WAITING && s.state !== ST.WAITING && $("view").src) $("view").src = $("view").src;
  if (lastState !== s.state) { lastState = s.state; document.body.dataset.trialIndex = p.index; }
}

function onTip(m) {
  aclab.tip = m;
  if (aclab.onTipHook) aclab.onTipHook(m, performance.now());   // benches/tests observe every state message
  if (m.session) render(m.session);
  $("phase").textContent = m.phase_name ? `phase: ${m.phase_name}` : "";
  $("holdbar").style.width = `${Math.round(100 * (m.hold || 0))}%`;
  drawCue(m);
  if (m.ack_epoch === epoch && m.ack_seq > lastAck && m.ack_seq >= 0) {   // first state reflecting a newer sample
    lastAck = m.ack_seq;
    aclab.latency.push(performance.now() - m.ack_client_t);
    if (aclab.latency.length > 5000) aclab.latency.shift();
  }
}

// a station that cannot be reached STATION_GONE_TRIES times in a row (≈ 5 s) has stopped: the subject is told to
// reopen the link (the operator gives one of another station; finished tasks are in the store), while the
// page keeps trying in case this station comes back
const STATION_GONE_TRIES = 5;
let failedConnects = 0;

function stationStopped() {
  $("conn").textContent = "this station stopped — reopen your link";
  document.body.dataset.station = "stopped";
  $("panel").hidden = false; $("begin").hidden = true; $("prompt").hidden = true;
  $("panel-title").textContent = "This station stopped";
  $("panel-text").textContent = "The computer running your session stopped. Please reopen your link " +
    "(ask the operator for one if it does not work); the tasks you finished are kept.";
  $("panel-extra").textContent = "";
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/s/${encodeURIComponent(token)}/pointer`);
  let opened = false;
  aclab.ws = ws;
  ws.onopen = () => { opened = true; failedConnects = 0; delete document.body.dataset.station; $("conn").textContent = "connected"; };
  ws.onclose = (ev) => {
    aclab.ws = null; epoch = 0;
    if (!opened && ev.code === 1006) failedConnects++;   // never reached (a server's refusal has a 4xxx code)
    if (failedConnects >= STATION_GONE_TRIES) stationStopped(); else $("conn").textContent = "disconnected — retrying";
    setTimeout(connect, 1000);
  };
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type === "tip") onTip(m);
    else if (m.type === "hello") { epoch = aclab.epoch = m.epoch; seq = 0; lastAck = -1; }  // a new sequence per connection
  };
}

// hand marker and force cue on the canvas above the view (device pixels match CSS pixels × dpr)
function drawCue(m) {
  const cv = $("cue"), dpr = window.devicePixelRatio || 1;
  const w = cv.clientWidth, h = cv.clientHeight;
  if (cv.width !== Math.round(w * dpr) || cv.height !== Math.round(h * dpr)) { cv.width = Math.round(w * dpr); cv.height = Math.round(h * dpr); }
  const g = cv.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  if (!workspace || m.hx == null || !isFinite(m.hx)) return;
  const cam = fitCamera(workspace, w / h);
  const [hu, hv] = planeToScreen(m.hx, m.hy, w, h, cam), [tu, tv] = planeToScreen(m.x, m.y, w, h, cam);
  const f = Math.hypot(m.fx || 0, m.fy || 0) || m.f || 0;
  aclab.cue = { f, shown: f >= CUE_MIN_N, tip: [tu, tv], hand: [hu, hv] };
  if (f >= CUE_MIN_N) {                       // the force cue: tip → hand, 2 px + 4 px per newton
    g.strokeStyle = CUE_COLOUR; g.lineCap = "round"; g.lineWidth = Math.min(16, 2 + 4 * f);
    g.beginPath(); g.moveTo(tu, tv); g.lineTo(hu, hv); g.stroke();
  }
  const rPx = planeToScreen(m.hx + HAND_RING_M, m.hy, w, h, cam)[0] - hu;
  g.strokeStyle = HAND_COLOUR; g.lineWidth = 2;
  g.beginPath(); g.arc(hu, hv, Math.max(6, rPx), 0, 2 * Math.PI); g.stroke();
}

let lastPlane = null, lastSent = 0;
function send(samples) {
  aclab.ws.send(JSON.stringify({ type: "pointer", samples }));
  aclab.sent += samples.length;
  lastSent = performance.now();
}

overlay.addEventListener("pointermove", (e) => {
  if (!workspace) return;
  const c = camera();
  const evs = e.getCoalescedEvents ? e.getCoalescedEvents() : [];
  const list = evs.length ? evs : [e];
  lastPlane = toPlane(list[list.length - 1], c);
  if (!aclab.ws || aclab.ws.readyState !== 1 || !epoch) return;
  send(list.map((ev) => { const [x, y] = toPlane(ev, c); return [seq++, ev.timeStamp, x, y]; }));
});

setInterval(() => {                           // keep-alive: the resting mouse's position, ≥ 1000/KEEPALIVE_MS Hz
  if (!lastPlane || !aclab.ws || aclab.ws.readyState !== 1 || !epoch) return;
  const now = performance.now();
  if (now - lastSent >= KEEPALIVE_MS - 2) { send([[seq++, now, lastPlane[0], lastPlane[1]]]); aclab.keepalive = (aclab.keepalive || 0) + 1; }
}, KEEPALIVE_MS / 2);

overlay.addEventListener("pointerdown", (e) => {
  clearError();                               // the next action clears the previous error
  const s = aclab.state;
  if (!s || s.state !== ST.CHOOSE_START || !s.ends) return;
  const [x, y] = toPlane(e, camera());
  const d = s.ends.map(([ex, ey]) => Math.hypot(ex - x, ey - y));
  const k = d[0] <= d[1] ? 0 : 1;
  if (d[k] <= CONTRACT.camera.start_pick_radius) post("start-end", { end: k });
  else showError(`Click closer to one end of the path (you clicked ${(1e3 * d[k]).toFixed(0)} mm from the nearest end).`);
});

$("begin").addEventListener("click", () => { clearError(); post("begin"); });
addEventListener("resize", () => { if (aclab.state) placePanel(aclab.state); });

async function init() {
  const c = await fetch("/api/contract");
  if (!c.ok) { $("progress").textContent = `The lab service did not answer (${c.status}).`; return; }
  CONTRACT = aclab.contract = await c.json();
  ST = CONTRACT.session_states; KIND = CONTRACT.task_kinds;
  const r = await fetch(`/api/s/${encodeURIComponent(token)}/state?aspect=${innerWidth / innerHeight}`);
  if (!r.ok) { $("progress").textContent = `This link is not valid (${r.status}).`; return; }
  const s = await r.json();
  workspace = aclab.workspace = s.workspace;
  render(s);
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
