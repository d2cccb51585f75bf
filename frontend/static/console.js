// aclab operator console: session list, controls, and a hand-written canvas strip chart of the live trial.
"use strict";
const $ = (id) => document.getElementById(id);
const WINDOW_S = 10;
let selected = null, liveWs = null, samples = [];
// column name → index of the live rows; each message names its columns (backend/api/runner.py LIVE_*_COLUMNS)
let COLS = { samples: {}, recognition: {} };
const indexOf = (names) => Object.fromEntries((names || []).map((n, i) => [n, i]));
const names = {};                               // session id → "subject · protocol" (the list's names)
window.aclabConsole = { samples: () => samples, cols: () => COLS, last: null };

async function api(method, path, body) {
  const r = await fetch(path, { method, headers: { "Content-Type": "application/json" },
                                body: body === undefined ? undefined : JSON.stringify(body) });
  const j = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(typeof j.detail === "string" ? j.detail
    : Array.isArray(j.detail) ? j.detail.map((d) => d.msg).join("; ") : `the request failed (HTTP ${r.status})`);
  return j;
}

/** Every row of a list endpoint (ACLAB.apiAll follows its Link rel="next" page by page); a failure throws. */
async function listAll(path) {
  const r = await ACLAB.apiAll(path);
  if (!r.ok) throw new Error(ACLAB.detailText(r.data && r.data.detail) || `the request failed (HTTP ${r.status})`);
  return r.data;
}

async function refresh() {
  let all = [], live = [];
  try { [all, live] = await Promise.all([listAll("/api/sessions"), listAll("/api/runner/sessions")]); }
  catch (e) { $("action-error").textContent = e.message; return; }
  const byId = Object.fromEntries(live.map((s) => [s.session_id, s]));
  const tbody = document.querySelector("#sessions tbody");
  tbody.innerHTML = "";
  for (const s of all) {
    const l = byId[s.id];
    const tr = document.createElement("tr");
    tr.dataset.id = s.id;
    if (s.id === selected) tr.className = "selected";
    const prog = (l ? progressText(l) : `${(s.position.completed || []).length} tasks done`) + (l && l.block ? ` · ${l.block} block` : "");
    const subject = (l && l.subject) || s.subject_code || `subject #${s.subject_id}`;
    const protocol = (l && l.protocol) || s.protocol_name || `protocol #${s.protocol_id}`;
    names[s.id] = `${subject} · ${protocol}`;
    if (s.id === selected) $("sel-name").textContent = names[s.id];
    for (const [v, cls] of [[subject, "subject"], [protocol, "protocol"], [l ? l.state : s.status, "state"], [prog], [s.id, "id"]]) {
      const td = document.createElement("td"); td.textContent = v; if (cls) td.className = cls; tr.appendChild(td);
    }
    const link = document.createElement("td"); AclabLinks.linkCell(link, s); tr.appendChild(link);
    const btn = document.createElement("button"); btn.type = "button"; btn.className = "select"; btn.textContent = "watch";
    btn.onclick = () => select(s.id);
    const td = document.createElement("td"); td.appendChild(btn); tr.appendChild(td);
    tbody.appendChild(tr);
  }
}

// live recognition of an adaptive trial: the score against Γ now, and each decision as it happens
let lastDecision = 0;
const fmt = (v) => (v == null ? "—" : v.toFixed(3));
function showRecognition(rows) {
  if (!rows.length) return;
  const list = $("r-decisions");
  const R = COLS.recognition, pick = (r) => [r[R.t], r[R.score], r[R.gamma], r[R.decision], r[R.scale]];
  for (const [t, score, gamma, decision, scale] of rows.map(pick)) {
    if (decision !== lastDecision) {
      const li = document.createElement("li");
      li.textContent = `${new Date(1e3 * t).toLocaleTimeString()}: ${decision ? "intentional — yield" : "reverted"} ` +
        `(score ${fmt(score)} vs Γ ${fmt(gamma)}, scale ${fmt(scale)})`;
      list.insertBefore(li, list.firstChild);
      while (list.children.length > 20) list.removeChild(list.lastChild);
      lastDecision = decision;
    }
  }
  const [, score, gamma, decision, scale] = pick(rows[rows.length - 1]);
  $("r-now").textContent = `recognition: score ${fmt(score)} vs Γ ${fmt(gamma)} — ` +
    `${decision ? "intentional" : "not intentional"}, assistance scale ${fmt(scale)}`;
  $("r-now").className = decision ? "flagged" : "";
}

// one progress count, as the subject's page shows it: task k of n over the whole session
function progressText(s) {
  const p = s.progress || {}, n = p.total ?? p.n ?? 0;
  if (s.state === "completed") return `all ${n} tasks done`;
  const kind = p.block === "path" ? "path-following" : p.block === "target" ? "target-reaching" : "";
  return `task ${Math.min((p.index ?? 0) + 1, n)} of ${n}${kind ? ` (${kind})` : ""}`;
}

// which controls the session's state allows (backend/runner/live_session.py); the others are disabled
const OVER = ["completed", "aborted", "revoked"];
function allowed(s) {
  const st = s ? s.state : null;
  return {
    start: st === "waiting",
    pause: !!st && !["waiting", "paused", ...OVER].includes(st),
    resume: st === "paused",
    "skip-rest": st === "rest" || (st === "paused" && s.rest_left > 0),
    abort: !!st && !OVER.includes(st),
  };
}
function updateButtons(s) {
  const ok = allowed(s);
  for (const [name, yes] of Object.entries(ok)) {
    const b = $(`btn-${name}`); b.disabled = !yes;
    b.title = yes ? "" : `not while the session is ${s ? s.state : "not live"}`;
  }
}

// the subject page's connection, as the server sees it
function pageText(s) {
  const pg = s.page;
  if (!pg) return "";
  if (pg.connected) return "subject's page: connected";
  if (pg.lost_s != null) return `subject's page: connection lost ${pg.lost_s.toFixed(1)} s ago (the trial is kept for ${pg.grace_s} s)`;
  return "subject's page: not open";
}

function select(id) {
  selected = id; samples = []; lastDecision = 0;
  $("r-now").textContent = ""; $("r-decisions").replaceChildren();
  $("detail").hidden = false; $("sel-id").textContent = id;
  updateButtons(null);
  if (liveWs) liveWs.close();
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/sessions/${id}/live`);
  liveWs = ws;
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    window.aclabConsole.last = m;
    const s = m.session;
    COLS = { samples: indexOf(m.columns.samples), recognition: indexOf(m.columns.recognition) };
    $("sel-state").textContent = s.state;
    updateButtons(s);
    // progress.block is the task kind; s.block the fixed/adaptive block of a counterbalanced session
    $("sel-progress").textContent = progressText(s) + (s.block ? ` · ${s.block} block (order ${s.block_order})` : "");
    $("h-page").textContent = pageText(s);
    $("h-page").className = s.page && !s.page.connected && s.page.lost_s != null ? "flagged" : "";
    for (const row of m.samples) samples.push(row);
    const T = COLS.samples.t, tEnd = samples.length ? samples[samples.length - 1][T] : 0;
    while (samples.length && samples[0][T] < tEnd - WINDOW_S) samples.shift();
    if (m.health && m.health.m != null) {
      $("h-m").textContent = `m ${m.health.m.toFixed(6)}`;
      $("h-lag").textContent = `lag p99 ${(1e3 * m.health.lag_p99).toFixed(2)} ms, max ${(1e3 * m.health.lag_max).toFixed(2)} ms`;
      $("h-miss").textContent = `misses ${m.health.misses}`;
    }
    $("h-rate").textContent = `hand input ${m.hand_rate_hz.toFixed(0)} Hz`;
    const inp = m.input || {};
    $("q-live").textContent = inp.rate_hz == null ? "" :
      `input now: ${inp.rate_hz.toFixed(0)} updates/s, longest gap ${(1e3 * inp.longest_gap_s).toFixed(0)} ms ` +
      `(hold beyond ${(1e3 * inp.gap_limit_s).toFixed(0)} ms), reconnects ${inp.reconnects}`;
    $("q-live").className = inp.longest_gap_s > inp.gap_limit_s ? "flagged" : "";
    const h = m.health;  // the servo process's own input figures (every 2 s): what the loop actually got
    if (h && h.in_rate_median != null) {
      $("q-servo").textContent = `servo loop got: median ${h.in_rate_median.toFixed(0)} updates/s, ` +
        `p5 ${h.in_rate_p5.toFixed(0)}/s, longest gap ${(1e3 * h.in_gap_max).toFixed(0)} ms, holds ${h.in_holds}, ` +
        `rate-limited jumps ${h.in_jumps}`;
      $("q-servo").className = h.in_gap_max > inp.gap_limit_s || h.in_jumps > 0 ? "flagged" : "";
    } else if (!s.trial_id) {
      $("q-servo").textContent = "";
    }
    storeLine(h, s);
    $("q-last").textContent = qualityText(s.last_trial);
    $("q-last").className = s.last_trial && s.last_trial.quality && (s.last_trial.quality.flags || []).length ? "flagged" : "";
    $("h-trial").textContent = s.trial_id ? `trial ${s.trial_id}` : "";
    showRecognition(m.recognition || []);
    draw();
  };
  refresh();
}

// the trial's write path as the servo process publishes it (backend/runner/chunk_writer.py): quiet while the
// store answers; says how long it has been waiting, what is queued or spilled, what was lost and a full disk
function storeLine(h, s) {
  const el = $("q-store");
  if (!h || h.st_backlog == null) { if (!s.trial_id) { el.textContent = ""; el.className = ""; } return; }
  const waiting = h.st_wait >= 1, bad = h.st_lost > 0 || h.st_full === 1;
  el.textContent = !waiting && !bad && !h.st_spilled ? "" :
    `store: ${h.st_full === 1 ? "DISK FULL, " : ""}${waiting ? `not answering for ${h.st_wait.toFixed(0)} s, ` : ""}` +
    `${h.st_backlog} samples queued, ${h.st_spilled} spilled to disk, ${h.st_lost} lost`;
  el.className = bad ? "flagged" : waiting ? "warning" : "";
}

// the stored quality record of the session's last trial (backend/runner/input_health.py)
function qualityText(t) {
  if (!t) return "";
  const q = t.quality, head = `last trial ${t.id}: ${t.status}${t.reason ? ` (${t.reason})` : ""}` +
    (t.write_error ? ` · ${t.write_error}` : "") + storeText(q && q.store);
  if (!q || !q.input) return head;
  const i = q.input, l = q.loop || {}, f = (v, d = 0) => (v == null ? "—" : (+v).toFixed(d));
  return `${head} · input median ${f(i.rate_median_hz)}/s, p5 ${f(i.rate_p5_hz)}/s · longest gap ` +
    `${f(1e3 * i.longest_gap_s)} ms · holds ${i.holds} · rate-limited jumps ${i.jumps} · loop misses ${f(l.misses)}, ` +
    `max lag ${f(1e3 * (l.lag_max || 0), 1)} ms · reconnects ${q.reconnects || 0} · flags: ` +
    `${(q.flags || []).join(", ") || "none"}`;
}

function storeText(st) {
  if (!st) return "";
  const parts = [];
  if (st.lost_samples > 0) parts.push(`${st.lost_samples} samples LOST (${st.lost_reason})`);
  if (st.pending_samples > 0) parts.push(`${st.pending_samples} samples wait in the spill file`);
  if (st.replayed_samples > 0) parts.push(`${st.replayed_samples} samples replayed from the spill file`);
  if (st.longest_wait_s >= 1) parts.push(`the store kept writes waiting up to ${st.longest_wait_s.toFixed(1)} s`);
  return parts.length ? ` · store: ${parts.join(", ")}` : "";
}

// strip chart: |f| (N), penetration (mm), x and y of tip (solid) and hand (dashed) in mm
function draw() {
  const c = $("chart"), g = c.getContext("2d"), W = c.width, H = c.height;
  g.clearRect(0, 0, W, H);
  const C = COLS.samples, T = C.t;
  const panes = [
    { label: "|f| [N]", series: [[C.f, "#c22", 1]] },
    { label: "penetration [mm]", series: [[C.pen, "#22c", 1e3]] },
    { label: "x [mm] tip / hand", series: [[C.x, "#080", 1e3], [C.hx, "#080", 1e3, true]] },
    { label: "y [mm] tip / hand", series: [[C.y, "#a60", 1e3], [C.hy, "#a60", 1e3, true]] },
  ];
  const axis = 22, ph = (H - axis) / panes.length, left = 70, right = W - 10;
  const tEnd = samples.length ? samples[samples.length - 1][T] : 0, t0 = tEnd - WINDOW_S;
  panes.forEach((p, i) => {
    const top = i * ph + 6, bot = (i + 1) * ph - 6;
    let lo = Infinity, hi = -Infinity;
    for (const [col, , k] of p.series) for (const r of samples) { const v = r[col] * k; if (v < lo) lo = v; if (v > hi) hi = v; }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    g.strokeStyle = "#ccd"; g.strokeRect(left, top, right - left, bot - top);
    g.fillStyle = "#333"; g.font = "11px system-ui";
    g.fillText(p.label, 4, top + 12); g.fillText(hi.toFixed(2), 4, top + 26); g.fillText(lo.toFixed(2), 4, bot);
    for (const [col, color, k, dashed] of p.series) {
      g.strokeStyle = color; g.setLineDash(dashed ? [4, 3] : []); g.beginPath();
      samples.forEach((r, j) => {
        const x = left + (r[T] - t0) / WINDOW_S * (right - left);
        const y = bot - (r[col] * k - lo) / (hi - lo) * (bot - top);
        if (j === 0) g.moveTo(x, y); else g.lineTo(x, y);
      });
      g.stroke();
    }
    g.setLineDash([]);
  });
  // the time axis: seconds before the newest sample, a tick every second, labelled every 2 s
  const y0 = panes.length * ph;
  g.strokeStyle = "#889"; g.fillStyle = "#333"; g.font = "11px system-ui"; g.textAlign = "center";
  g.beginPath(); g.moveTo(left, y0); g.lineTo(right, y0);
  for (let k = 0; k <= WINDOW_S; k++) {
    const x = left + (WINDOW_S - k) / WINDOW_S * (right - left);
    g.moveTo(x, y0); g.lineTo(x, y0 + (k % 2 ? 3 : 6));
    if (k % 2 === 0) g.fillText(k === 0 ? "now" : `−${k} s`, x, y0 + 17);
  }
  g.stroke(); g.textAlign = "left";
  g.fillText("time", 4, y0 + 17);
  window.aclabConsole.axis = { y: y0, ticks: WINDOW_S + 1, labels: WINDOW_S / 2 + 1 };
}

// Pause (and Abort) during a trial end it: the operator is told what is kept and what will be re-run
function confirmText(name) {
  const s = window.aclabConsole.last && window.aclabConsole.last.session;
  if (!s || s.state !== "running" || !["pause", "abort"].includes(name)) return null;
  const p = s.progress || {}, task = `task ${(p.index ?? 0) + 1} of ${p.total ?? p.n}`;
  return name === "pause"
    ? `Pause now? The running trial ${s.trial_id} (${task}) stops here: it is kept as "aborted" with its samples, ` +
      `and ${task} is re-run from its start when you resume.`
    : `Abort the session? The running trial ${s.trial_id} (${task}) is kept as "aborted" with its samples; ` +
      `the session ends and nothing is re-run.`;
}

async function act(name) {
  if (selected == null) return;
  $("action-error").textContent = "";
  const ask = confirmText(name);
  if (ask && !window.confirm(ask)) return;
  const body = name === "start" ? { rest_s: Number($("rest-s").value) } : undefined;
  try { await api("POST", `/api/sessions/${selected}/${name}`, body); }
  catch (e) { $("action-error").textContent = e.message; }
  refresh();
}
for (const name of ["start", "pause", "resume", "skip-rest", "abort"]) $(`btn-${name}`).onclick = () => act(name);
updateButtons(null);
const wanted = Number(new URLSearchParams(location.search).get("session"));
if (wanted) select(wanted); else refresh();
setInterval(refresh, 3000);
