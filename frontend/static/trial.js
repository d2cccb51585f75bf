/* aclab trial page: the trial's record, its traces over time (|f|, penetration, tip and hand x/y; from
 * GET /api/trials/{id}/trace, decimated by the server), the tip's path over the task geometry rebuilt from
 * the trial's own snapshot, the input-quality record of a mouse trial (backend/runner/input_health.py), the
 * recogniser's channels of a live adaptive trial (GET /api/trials/{id}/adaptive: the score against Γ, the
 * decisions, the assistance scale) and the raw samples as CSV/NPZ.  Hand-written SVG; textContent only. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;
  const NS = "http://www.w3.org/2000/svg";

  function node(tag, attrs, parent) {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (parent) parent.appendChild(e);
    return e;
  }

  /** A line chart of series [{y: [...], color, dashed, cls}] over t (s) with a y label and its range; a null
   *  value is a gap in its line. */
  function chart(svg, t, series, label) {
    svg.textContent = "";
    const W = svg.clientWidth || 700, H = svg.clientHeight || 150, L = 64, R = 8, T = 8, B = 22;
    svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    let lo = Infinity, hi = -Infinity;
    for (const s of series) for (const v of s.y) { if (v == null) continue; if (v < lo) lo = v; if (v > hi) hi = v; }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
    const t0 = t.length ? t[0] : 0, t1 = t.length ? t[t.length - 1] : 1;
    const X = v => L + (v - t0) / ((t1 - t0) || 1) * (W - L - R), Y = v => H - B - (v - lo) / (hi - lo) * (H - T - B);
    node("rect", { x: L, y: T, width: W - L - R, height: H - T - B, fill: "none", stroke: "#ccd" }, svg);
    const text = (x, y, s, anchor) => { node("text", { x, y, "font-size": 11, fill: "#333", "text-anchor": anchor || "start",
                                                      "font-family": "system-ui, sans-serif" }, svg).textContent = s; };
    text(4, T + 11, label); text(L - 4, T + 24, hi.toPrecision(3), "end"); text(L - 4, H - B, lo.toPrecision(3), "end");
    text(L, H - 6, `${t0.toFixed(1)} s`); text(W - R, H - 6, `${t1.toFixed(1)} s`, "end");
    for (const s of series) {
      const d = s.y.map((v, i) => v == null ? ""
        : `${i && s.y[i - 1] != null ? "L" : "M"}${X(t[i]).toFixed(1)},${Y(v).toFixed(1)}`).join("");
      node("path", { d, fill: "none", stroke: s.color, "stroke-width": 1.2, "stroke-dasharray": s.dashed ? "5 3" : "none",
                     class: s.cls ? `series ${s.cls}` : "series" }, svg);
    }
  }

  function metaRow(tbody, k, v) {
    const tr = document.createElement("tr");
    const th = document.createElement("th"); th.textContent = k;
    const td = document.createElement("td"); td.textContent = v ?? "—";
    tr.append(th, td); tbody.appendChild(tr);
  }

  const fix = (v, n, scale = 1) => (v == null ? null : (scale * v).toFixed(n));

  /** The trial's input-quality record as a table; trials recorded without one (virtual) say so. */
  function quality(t) {
    const q = t.quality, tbody = $("quality").querySelector("tbody");
    if (!q) {
      $("quality-info").textContent = t.source === "virtual"
        ? "Virtual trials have no input-quality record: their hand is simulated, not a pointer."
        : "This trial has no input-quality record.";
      $("quality").hidden = true;
      return;
    }
    const inp = q.input || {}, loop = q.loop || {}, flags = q.flags || [];
    $("quality-info").textContent = flags.length ? "Flagged: left out of new datasets unless flagged trials are included."
                                                 : "No flags.";
    for (const [k, v] of [["distinct input updates/s, median", fix(inp.rate_median_hz, 1)],
                          ["distinct input updates/s, 5th percentile", fix(inp.rate_p5_hz, 1)],
                          ["longest input gap [ms]", fix(inp.longest_gap_s, 1, 1e3)],
                          ["holds", inp.holds], ["rate-limited jumps", inp.jumps],
                          ["servo loop misses", fix(loop.misses, 0)], ["servo loop max lag [ms]", fix(loop.lag_max, 2, 1e3)],
                          ["reconnects", q.reconnects], ...storeRows(q.store),
                          ["flags", flags.length ? flags.join(", ") : "none"]])
      metaRow(tbody, k, v);
  }

  /** The write path's part of the record (backend/runner/chunk_writer.py): what reached the store, and why not. */
  function storeRows(st) {
    if (!st) return [];
    const rows = [["samples lost before the store", st.lost_samples ?? 0]];
    if (st.lost_samples) rows.push(["why lost", st.lost_reason]);
    if (st.pending_samples) rows.push(["samples waiting in the spill file", st.pending_samples]);
    if (st.replayed_samples) rows.push(["samples replayed from the spill file", st.replayed_samples]);
    if (st.longest_wait_s != null) rows.push(["longest store wait [s]", fix(st.longest_wait_s, 1)]);
    return rows;
  }

  /** One value per trace point (rows i·step … (i+1)·step − 1 of a per-sample channel): reduced by `pick`
   *  (Math.max, Math.min) over its rows, or the row i·step itself; null where the rows have no value. */
  function perPoint(v, step, n, pick) {
    const out = [];
    for (let i = 0; i < n; i++) {
      if (!pick) { out.push(v[i * step] ?? null); continue; }
      const w = v.slice(i * step, (i + 1) * step).filter(x => x != null);
      out.push(w.length ? pick(...w) : null);
    }
    return out;
  }

  /** The live recogniser's channels of an adaptive trial, on the trace's time points. */
  async function adaptive(id, g) {
    const r = await A.api("GET", `/api/trials/${id}/adaptive`);
    if (!r.ok) { A.status(`Could not load the recogniser's channels (HTTP ${r.status}).`, true); return; }
    const c = r.data.channels, set = r.data.settings || {}, n = g.t.length, step = g.step;
    const gamma = typeof set.gamma === "number" ? set.gamma : null;
    const segs = new Set(), decided = new Set();
    c.segment.forEach((sid, k) => { if (sid >= 0) { segs.add(sid); if (c.decision[k] === 1) decided.add(sid); } });
    const lowest = c.scale.reduce((a, b) => Math.min(a, b), 1);
    $("adaptive-info").textContent = `model #${set.model_id} (${set.classifier || "?"}), Sp ${set.sp}, policy ${set.policy}, `
      + `Γ ${gamma == null ? String(set.gamma) + " (every scored instant flags)" : gamma.toPrecision(4)}: `
      + `contact segments ${segs.size}, decided intentional ${decided.size}, lowest scale ${lowest.toFixed(3)}.`;
    const score = [{ y: perPoint(c.score, step, n), color: "#6a1b9a", cls: "score" }];
    if (gamma != null) score.push({ y: g.t.map(() => gamma), color: "#c22", dashed: true, cls: "gamma" });
    chart($("plot-score"), g.t, score, "score");
    const assist = [{ y: perPoint(c.decision, step, n, Math.max), color: "#a60", cls: "decision" },
                    { y: perPoint(c.scale, step, n, Math.min), color: "#080", cls: "scale" }];
    const modulate = set.policy === "modulate";
    if (modulate) assist.push({ y: perPoint(c.p, step, n, Math.max), color: "#22c", cls: "p" });
    $("legend-p").hidden = !modulate;
    chart($("plot-assist"), g.t, assist, "decision, s");
    $("adaptive-trace-info").textContent = `${r.data.n} samples recorded; per point shown: the score at its first sample, `
      + "the decision's maximum and the scale's lowest value over its samples.";
    $("adaptive").hidden = false;
  }

  async function main() {
    const id = Number(A.query("id"));
    if (!Number.isInteger(id) || id < 1) { A.status("No trial given: open one from the trials page.", true); return; }
    $("trial-id").textContent = `#${id}`;
    const [d, tr] = await Promise.all([A.api("GET", `/api/trials/${id}`), A.api("GET", `/api/trials/${id}/trace`)]);
    if (!d.ok) { A.status(d.status === 404 ? `There is no trial #${id}.` : `Could not load trial #${id} (HTTP ${d.status}).`, true); return; }
    const t = d.data, snap = t.task_snapshot || {};
    $("trial-summary").textContent = `${snap.name || t.task_kind} — ${t.subject_code || "no subject"}, ${t.source}, ${t.status}`;
    $("dl-csv").href = `/api/trials/${id}/samples.csv`;
    $("dl-npz").href = `/api/trials/${id}/samples.npz`;
    const tbody = $("meta").querySelector("tbody");
    const dur = t.ended_at && t.started_at ? ((new Date(t.ended_at) - new Date(t.started_at)) / 1000).toFixed(1) + " s" : null;
    for (const [k, v] of [["subject", t.subject_code], ["task", `${snap.name || ""} (${t.task_kind})`], ["task id", t.task_id],
                          ["session", t.session_id], ["cohort", t.cohort_id], ["source", t.source], ["status", t.status],
                          ["started (UTC)", (t.started_at || "").replace("T", " ").slice(0, 19)], ["wall time", dur],
                          ["samples (1 kHz)", t.n_samples], ["m (real-time block)", t.m == null ? null : t.m.toFixed(6)],
                          ["q", t.q == null ? null : t.q.toFixed(6)],
                          ["ΔT real [ms]", t.dt_real == null ? null : (1e3 * t.dt_real).toFixed(3)],
                          ["parameters", Object.keys(t.params || {}).length ? JSON.stringify(t.params) : null]])
      metaRow(tbody, k, v);
    quality(t);
    if (!tr.ok) { A.status(`Could not load the traces (HTTP ${tr.status}).`, true); return; }
    const g = tr.data, mm = a => a.map(v => v * 1e3);
    chart($("plot-force"), g.t, [{ y: g.f, color: "#c22" }], "|f| [N]");
    chart($("plot-pen"), g.t, [{ y: mm(g.penetration), color: "#22c" }], "penetration [mm]");
    chart($("plot-x"), g.t, [{ y: mm(g.x), color: "#080" }, { y: mm(g.hx), color: "#080", dashed: true }], "x [mm]");
    chart($("plot-y"), g.t, [{ y: mm(g.y), color: "#a60" }, { y: mm(g.hy), color: "#a60", dashed: true }], "y [mm]");
    $("trace-info").textContent = `${g.t.length} points shown (every ${g.step}. of ${g.n_samples} samples); the downloads hold every sample.`;
    const svg = $("task-plot");
    TaskPlot.draw(svg, g.geometry, g.workspace);
    const pts = (xs, ys) => xs.map((x, i) => `${(x * 1e3).toFixed(2)},${(-ys[i] * 1e3).toFixed(2)}`).join(" ");
    node("polyline", { points: pts(g.hx, g.hy), fill: "none", stroke: "#999", "stroke-dasharray": "2 1.5",
                       "vector-effect": "non-scaling-stroke", class: "hand-path" }, svg);
    node("polyline", { points: pts(g.x, g.y), fill: "none", stroke: "#6a1b9a", "stroke-width": 1.5,
                       "vector-effect": "non-scaling-stroke", class: "tip-path" }, svg);
    if (!g.geometry) A.status("The task of this trial could not be rebuilt from its snapshot: the path is drawn alone.", true);
    if ((t.params || {}).adaptive) await adaptive(id, g);
  }

  document.addEventListener("DOMContentLoaded", main);
})();
