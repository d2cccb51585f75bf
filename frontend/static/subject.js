// aclab subject page: viser task view (iframe, no input) + pointer overlay + protocol HUD.
// The projection maths mirrors backend/runner/projection.py (fitCamera, screenToPlane): a head-on camera on
// +z, vertical fov so the workspace (plus margin) fills the view; the task plane maps linearly to the screen.
// Its constants, the session states and the task kinds come from GET /api/contract (never a copy here).
"use strict";

let CONTRACT = null, ST = null, KIND = null;   // set by init() from /api/contract before anything renders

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
let workspace = null, seq = 0, lastAck = -1, lastState = null;

function camera() {
  const r = overlay.getBoundingClientRect();
  return { cam: fitCamera(workspace, r.width / r.height), rect: r };
}

function toPlane(ev, c) {
  return screenToPlane(ev.clientX - c.rect.left, ev.clientY - c.rect.top, c.rect.width, c.rect.height, c.cam);
}

async function post(path, body) {
  const r = await fetch(`/api/s/${encodeURIComponent(token)}/${path}`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}) });
  const j = await r.json();
  if (!r.ok) { $("prompt").hidden = false; $("prompt").textContent = j.detail ? JSON.stringify(j.detail) : r.status; }
  else render(j);
  return j;
}

function render(s) {
  if (!s) return;
  aclab.state = s;
  const p = s.progress || {};
  const block = p.block === KIND.PATH ? "path-following" : p.block === KIND.TARGET ? "target-reaching" : "";
  $("progress").textContent = s.state === ST.COMPLETED ? "All tasks done" : `Task ${p.k} of ${p.n} (${block})`;
  const panel = $("panel"), begin = $("begin"), prompt = $("prompt");
  panel.hidden = true; begin.hidden = true; prompt.hidden = true;
  const show = (title, text, extra = "", withBegin = false) => {
    panel.hidden = false; $("panel-title").textContent = title; $("panel-text").textContent = text || "";
    $("panel-extra").textContent = extra; begin.hidden = !withBegin;
  };
  if (s.state === ST.WAITING) show("Please wait", "The operator will start the session.");
  else if (s.state === ST.INSTRUCTIONS)
    show(`Task ${p.k} of ${p.n}`, s.instructions || `Next ${block} task.`,
         s.last_trial && s.last_trial.status !== "completed" ? "The previous attempt was interrupted; this task starts again." : "", true);
  else if (s.state === ST.CHOOSE_START) { prompt.hidden = false; prompt.textContent = "Click either end of the path to start there."; }
  else if (s.state === ST.REST) show("Rest", "Take a break. The target-reaching tasks follow.", `${Math.ceil(s.rest_left)} s left`);
  else if (s.state === ST.PAUSED) show("Paused", "The operator paused the session. Please wait.");
  else if (s.state === ST.COMPLETED) show("Thank you", "The session is complete.");
  else if (s.state === ST.ABORTED) show("Stopped", "The operator stopped the session.");
  $("hold").hidden = !(s.state === ST.RUNNING && s.kind === KIND.TARGET);
  document.body.dataset.state = s.state;
  if (lastState !== s.state) { lastState = s.state; document.body.dataset.trialIndex = p.index; }
}

function onTip(m) {
  aclab.tip = m;
  if (aclab.onTipHook) aclab.onTipHook(m, performance.now());   // benches/tests observe every state message
  if (m.session) render(m.session);
  $("phase").textContent = m.phase_name ? `phase: ${m.phase_name}` : "";
  $("holdbar").style.width = `${Math.round(100 * (m.hold || 0))}%`;
  if (m.ack_seq > lastAck && m.ack_seq >= 0) {          // first state that reflects a newer pointer sample
    lastAck = m.ack_seq;
    aclab.latency.push(performance.now() - m.ack_client_t);
    if (aclab.latency.length > 5000) aclab.latency.shift();
  }
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/s/${encodeURIComponent(token)}/pointer`);
  aclab.ws = ws;
  ws.onopen = () => { $("conn").textContent = "connected"; };
  ws.onclose = () => { $("conn").textContent = "disconnected — retrying"; aclab.ws = null; setTimeout(connect, 1000); };
  ws.onmessage = (e) => { const m = JSON.parse(e.data); if (m.type === "tip") onTip(m); };
}

overlay.addEventListener("pointermove", (e) => {
  if (!workspace || !aclab.ws || aclab.ws.readyState !== 1) return;
  const c = camera();
  const evs = e.getCoalescedEvents ? e.getCoalescedEvents() : [];
  const list = evs.length ? evs : [e];
  const samples = list.map((ev) => { const [x, y] = toPlane(ev, c); return [seq++, ev.timeStamp, x, y]; });
  aclab.ws.send(JSON.stringify({ type: "pointer", samples }));
  aclab.sent += samples.length;
});

overlay.addEventListener("pointerdown", (e) => {
  const s = aclab.state;
  if (!s || s.state !== ST.CHOOSE_START || !s.ends) return;
  const [x, y] = toPlane(e, camera());
  const d = s.ends.map(([ex, ey]) => Math.hypot(ex - x, ey - y));
  const k = d[0] <= d[1] ? 0 : 1;
  if (d[k] <= CONTRACT.camera.start_pick_radius) post("start-end", { end: k });
  else { $("prompt").hidden = false; $("prompt").textContent = "Click closer to one end of the path."; }
});

$("begin").addEventListener("click", () => post("begin"));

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
