// aclab live device demo: canvas view of the task plane (mm), hand input by mouse or sliders,
// live state over the websocket /api/demo/ws (falls back to POST /api/demo/hand + polling).
(function () {
  "use strict";
  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const $ = (id) => document.getElementById(id);
  let geom = null, last = null, ws = null, wsOpen = false;
  let view = { sx: 1, ox: 0, oy: 0 };

  // ---- mapping device mm <-> canvas px (y up) ------------------------------------------------------
  function fitView(ws_) {
    const m = 12;                                           // mm margin round the workspace box
    const x0 = ws_.x_min * 1e3 - m, x1 = ws_.x_max * 1e3 + m;
    const y0 = ws_.y_min * 1e3 - m, y1 = ws_.y_max * 1e3 + m;
    const s = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
    view = { sx: s, ox: (canvas.width - s * (x1 - x0)) / 2 - s * x0, oy: (canvas.height + s * (y1 - y0)) / 2 + s * y0 };
  }
  const px = (xmm) => view.ox + view.sx * xmm;
  const py = (ymm) => view.oy - view.sx * ymm;
  const toMM = (cx, cy) => [(cx - view.ox) / view.sx, (view.oy - cy) / view.sx];

  function fmt(v, digits, unit) { return v === null || v === undefined ? "–" : v.toFixed(digits) + (unit || ""); }

  // ---- drawing -----------------------------------------------------------------------------------------
  function draw() {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    if (!geom) return;
    const w = geom.workspace, mode = currentMode();
    ctx.strokeStyle = "#99a"; ctx.setLineDash([4, 4]); ctx.lineWidth = 1;
    ctx.strokeRect(px(w.x_min * 1e3), py(w.y_max * 1e3), (w.x_max - w.x_min) * 1e3 * view.sx, (w.y_max - w.y_min) * 1e3 * view.sx);
    ctx.setLineDash([]);
    // tube: the path drawn 2r wide
    ctx.lineCap = "round"; ctx.lineJoin = "round";
    ctx.strokeStyle = mode === "tube" ? "rgba(76,175,80,0.35)" : "rgba(150,150,150,0.18)";
    ctx.lineWidth = 2 * geom.tube_radius * 1e3 * view.sx;
    ctx.beginPath();
    geom.path.forEach((p, i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, px(p[0] * 1e3), py(p[1] * 1e3)));
    ctx.stroke();
    ctx.strokeStyle = mode === "tube" ? "#2e7d32" : "#aaa"; ctx.lineWidth = 1.5; ctx.stroke();
    // wall (vertical line x = px, forbidden side along +n)
    const wx = px(geom.wall.px * 1e3);
    ctx.fillStyle = mode === "wall" ? "rgba(229,57,53,0.12)" : "rgba(150,150,150,0.08)";
    ctx.fillRect(wx, py(w.y_max * 1e3 + 10), px(w.x_max * 1e3 + 10) - wx, (w.y_max - w.y_min) * 1e3 * view.sx + 20 * view.sx);
    ctx.strokeStyle = mode === "wall" ? "#c62828" : "#aaa"; ctx.lineWidth = 3;
    ctx.beginPath(); ctx.moveTo(wx, py(w.y_max * 1e3 + 10)); ctx.lineTo(wx, py(w.y_min * 1e3 - 10)); ctx.stroke();
    if (!last || last.x === undefined || last.x === null) return;
    const tx = px(last.x * 1e3), ty = py(last.y * 1e3);
    if (last.hx !== null) {                                   // hand ring + spring line
      const hx = px(last.hx * 1e3), hy = py(last.hy * 1e3);
      ctx.strokeStyle = "rgba(31,59,87,0.35)"; ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(hx, hy); ctx.lineTo(tx, ty); ctx.stroke();
      ctx.beginPath(); ctx.arc(hx, hy, 7, 0, 2 * Math.PI); ctx.stroke();
    }
    if (last.f > 1e-6) {                                      // force arrow, 10 mm per newton
      const s = 10 * view.sx;
      ctx.strokeStyle = "#ef6c00"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(tx, ty); ctx.lineTo(tx + last.fx * s, ty - last.fy * s); ctx.stroke();
    }
    ctx.fillStyle = last.penetration > 0 ? "#c62828" : "#1f3b57";
    ctx.beginPath(); ctx.arc(tx, ty, 4.5, 0, 2 * Math.PI); ctx.fill();
  }

  let starting = false;                                      // Start clicked, servo process not up yet
  function showState(s) {
    last = s;
    if (s.running) starting = false;
    $("status").textContent = s.running ? "running" : starting ? "starting…" : "stopped";
    $("status").className = s.running ? "ok" : "";
    if (s.x !== undefined) {
      $("f-force").textContent = fmt(s.f, 3, " N");
      $("f-pen").textContent = s.penetration > 0 ? fmt(s.penetration * 1e3, 3, " mm") : "0 (clear)";
      $("f-tip").textContent = fmt(s.x * 1e3, 1) + ", " + fmt(s.y * 1e3, 1) + " mm";
      $("f-sat").textContent = s.saturated ? "yes" : "no";
      $("f-fb").textContent = fmt(s.fb, 3, " N");
      $("f-t").textContent = fmt(s.t, 2, " s");
      $("f-m").textContent = s.m === null || s.m === undefined ? "–" : s.m.toFixed(6);
      $("f-m").className = "v " + (s.m === null || s.m === undefined ? "" : Math.abs(s.m - 1) < 1e-3 ? "ok" : "bad");
      $("f-q").textContent = s.q === null || s.q === undefined ? "–" : (s.q * 1e3).toFixed(3) + " ms";
      $("f-dt").textContent = s.dt_real === null || s.dt_real === undefined ? "–" : (s.dt_real * 1e3).toFixed(5) + " ms";
      $("f-lag").textContent = s.lag_p99 === null || s.lag_p99 === undefined ? "–"
        : (s.lag_p99 * 1e3).toFixed(2) + " / " + (s.lag_max * 1e3).toFixed(2) + " ms";
      $("f-miss").textContent = s.misses === null || s.misses === undefined ? "–" : String(s.misses);
    }
    draw();
  }

  // ---- hand input --------------------------------------------------------------------------------------
  let pendingHand = null, lastSent = 0;
  function sendHand(xmm, ymm) {
    $("hx").value = xmm; $("hy").value = ymm;
    $("hx-v").textContent = (+xmm).toFixed(1); $("hy-v").textContent = (+ymm).toFixed(1);
    pendingHand = { x: xmm / 1e3, y: ymm / 1e3 };
    const now = performance.now();
    if (now - lastSent >= 15) flushHand();
  }
  function flushHand() {
    if (!pendingHand) return;
    const h = pendingHand; pendingHand = null; lastSent = performance.now();
    if (wsOpen) ws.send(JSON.stringify(h));
    else fetch("/api/demo/hand", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(h) })
      .then((r) => r.ok ? ($("hand-error").textContent = "") : r.json().then((j) => {
        const d = (j.detail || [])[0] || {}; $("hand-error").textContent = (d.loc || []).slice(-1)[0] + ": " + d.msg;
      }));
  }
  setInterval(flushHand, 20);
  canvas.addEventListener("pointermove", (ev) => {
    const r = canvas.getBoundingClientRect();
    const [x, y] = toMM((ev.clientX - r.left) * canvas.width / r.width, (ev.clientY - r.top) * canvas.height / r.height);
    sendHand(Math.round(x * 10) / 10, Math.round(y * 10) / 10);
  });
  ["hx", "hy"].forEach((id) => $(id).addEventListener("input", () => sendHand(+$("hx").value, +$("hy").value)));

  function currentMode() { return document.querySelector("input[name=mode]:checked").value; }
  document.querySelectorAll("input[name=mode]").forEach((el) => el.addEventListener("change", () => {
    post("/api/demo/mode", { mode: currentMode() }); draw();
  }));

  function post(url, body) {
    return fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}) })
      .then((r) => r.json()).then((s) => { if (s.running !== undefined && s.mode) showState(s); return s; });
  }
  $("start").addEventListener("click", () => {
    starting = true;                                          // the servo process takes a second or two
    $("status").textContent = "starting…";
    post("/api/demo/start", { mode: currentMode() }).finally(() => { starting = false; });
  });
  $("stop").addEventListener("click", () => post("/api/demo/stop"));

  // ---- live state --------------------------------------------------------------------------------------
  let pollTimer = null;
  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(proto + "//" + location.host + "/api/demo/ws");
    ws.onopen = () => { wsOpen = true; if (pollTimer) { clearInterval(pollTimer); pollTimer = null; } };
    ws.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      if (msg.state) showState(msg.state);
      if (msg.error) $("hand-error").textContent = msg.error.field + ": " + msg.error.reason;
    };
    ws.onclose = () => {
      wsOpen = false;
      if (!pollTimer) pollTimer = setInterval(() => fetch("/api/demo/state").then((r) => r.json()).then(showState), 100);
      setTimeout(connect, 2000);
    };
  }

  fetch("/api/demo/geometry").then((r) => r.json()).then((g) => {
    geom = g; fitView(g.workspace);
    const w = g.workspace;
    $("hx").min = w.x_min * 1e3; $("hx").max = w.x_max * 1e3; $("hy").min = w.y_min * 1e3; $("hy").max = w.y_max * 1e3;
    return fetch("/api/demo/state").then((r) => r.json()).then((s) => {
      if (s.mode) document.querySelector("input[name=mode][value=" + s.mode + "]").checked = true;
      if (s.hand_set) { $("hx").value = s.hand_set[0] * 1e3; $("hy").value = s.hand_set[1] * 1e3; }
      showState(s);
      window.aclabDemo.ready = true;
    });
  }).then(connect);
  window.aclabDemo = { state: () => last, toMM: toMM, px: px, py: py, ready: false };
})();
