/* aclab sweeps page: start a sweep (POST /api/sweeps, SI units in the body: the page shows mm and N/mm),
 * follow its job (GET /api/sweeps/jobs/{id}) and its points (GET /api/sweeps/{id}) until done, then link the
 * report. Uses settings.js (ACLAB.api, showErrors, detailErrors, status); hand-written. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;
  const form = $("sweep-form");

  /** "0.5, 1" → [0.5, 1] in SI (× factor); "" → null; a non-number → an error naming the field. */
  function numbers(id, key, factor, errors, integer = false) {
    const text = $(id).value.trim();
    if (!text) return null;
    const out = [];
    for (const part of text.split(",").map(s => s.trim()).filter(Boolean)) {
      const v = Number(part);
      if (!Number.isFinite(v) || (integer && !Number.isInteger(v))) {
        errors[key] = `"${part}" is not ${integer ? "a whole number" : "a number"}`;
        return null;
      }
      out.push(integer ? v : v * factor);
    }
    return out;
  }

  const checked = name => Array.from(form.querySelectorAll(`input[name="${name}"]:checked`)).map(el => el.value);
  const fmt = (f, digits = 3) => !f || f.value === null || f.value === undefined ? "—"
    : Number(f.value).toPrecision(digits) + (f.lo !== null && f.hi !== null && f.lo !== undefined
      ? ` [${Number(f.lo).toPrecision(digits)}, ${Number(f.hi).toPrecision(digits)}]` : "");
  const shown = (v, scale) => v === null || v === undefined ? "own" : String(Number((v * scale).toPrecision(12)));

  function renderPoints(sw) {
    $("sweep-title").textContent = `— sweep ${sw.id} (${sw.name}): ${sw.meta.status || ""}`
      + (sw.meta.error ? ` — ${sw.meta.error}` : "");
    const body = $("sweep-points").querySelector("tbody");
    body.textContent = "";
    for (const p of sw.points) {
      const tr = document.createElement("tr");
      tr.dataset.status = p.status;
      const kinds = (p.results && p.results.kinds) || {};
      const figs = Object.entries(kinds).flatMap(([kind, k]) => Object.entries(k.classifiers).map(
        ([name, f]) => `${kind} ${name}: ${fmt(f.latency)} s · AUC ${fmt(f.auc)}`));
      const cells = [p.position + 1, shown(p.params.tube_radius, 1e3), shown(p.params.stiffness, 1e-3), p.params.preset,
        p.params.seed, p.status, p.cohort_id ?? "", figs.join("; ") || (p.results && p.results.error) || ""];
      cells.forEach((c, i) => {
        const td = document.createElement("td");
        td.textContent = String(c);
        if (i === 5) td.className = `status-${p.status}`;
        tr.appendChild(td);
      });
      body.appendChild(tr);
    }
    const rep = $("sweep-report");
    rep.textContent = "";
    if (sw.meta.status === "done") {
      for (const [href, label] of [[`/api/sweeps/${sw.id}/report.html`, "report (HTML)"], [`/api/sweeps/${sw.id}/report.csv`, "report (CSV)"]]) {
        const a = document.createElement("a");
        a.href = href; a.textContent = label; a.target = "_blank";
        rep.appendChild(a);
      }
    }
  }

  async function follow(jobId, sweepId) {
    const bar = $("sweep-progress"), msg = $("sweep-message");
    msg.classList.remove("error");
    for (;;) {
      const [j, s] = await Promise.all([A.api("GET", `/api/sweeps/jobs/${jobId}`), A.api("GET", `/api/sweeps/${sweepId}`)]);
      if (s.ok) renderPoints(s.data);
      if (!j.ok) { msg.textContent = `job ${jobId}: HTTP ${j.status}`; msg.classList.add("error"); return; }
      bar.value = j.data.progress;
      msg.textContent = j.data.status === "failed" ? `failed: ${j.data.error_message || j.data.error}`
        : `${Math.round(100 * j.data.progress)} % ${j.data.message || j.data.status}`;
      if (["failed", "cancelled", "interrupted"].includes(j.data.status)) { msg.classList.add("error"); return; }
      if (j.data.status === "done") { const f = await A.api("GET", `/api/sweeps/${sweepId}`); if (f.ok) renderPoints(f.data); return; }
      await new Promise(res => setTimeout(res, 400));
    }
  }

  async function start(ev) {
    ev.preventDefault();
    A.begin(form);
    const errors = {};
    const body = {
      name: $("sweep-name").value,
      tube_radius: numbers("sweep-radius", "tube_radius", 1e-3, errors),
      stiffness: numbers("sweep-stiffness", "stiffness", 1e3, errors),
      preset: checked("preset"),
      seeds: numbers("sweep-seeds", "seeds", 1, errors, true) || [],
      subjects: Number($("sweep-subjects").value),
      classifiers: checked("classifier"),
      n_boot: Number($("sweep-boot").value),
    };
    if ($("sweep-protocol").value) body.protocol_id = Number($("sweep-protocol").value);
    if (Object.keys(errors).length) { A.showErrors(form, errors); A.status("Please correct the highlighted fields.", true); return; }
    $("start-sweep").disabled = true;
    try {
      const r = await A.api("POST", "/api/sweeps", body);
      if (!r.ok) {
        if (r.status === 422 && r.data && Array.isArray(r.data.detail)) {
          A.showErrors(form, A.detailErrors(r.data.detail));
          A.status("Please correct the highlighted fields.", true);
        } else {
          A.status(`Request failed (HTTP ${r.status}) ${JSON.stringify(r.data && r.data.detail || "")}`, true);
        }
        return;
      }
      A.status(`sweep ${r.data.sweep_id}: ${r.data.points} point(s) started`, false);
      await follow(r.data.job, r.data.sweep_id);
      loadList();
    } finally {
      $("start-sweep").disabled = false;
    }
  }

  async function loadList() {
    const r = await A.api("GET", "/api/sweeps");
    const ul = $("sweep-list");
    ul.textContent = "";
    for (const s of (r.ok ? r.data : [])) {
      const li = document.createElement("li");
      const a = document.createElement("a");
      a.href = `/api/sweeps/${s.id}/report.html`; a.target = "_blank";
      a.textContent = `sweep ${s.id}: ${s.name}`;
      li.appendChild(a);
      li.appendChild(document.createTextNode(` — ${s.status}, ${s.done}/${s.points} points`));
      ul.appendChild(li);
    }
  }

  async function loadProtocols() {
    const r = await A.api("GET", "/api/protocols");
    const sel = $("sweep-protocol");
    for (const p of (r.ok ? A.items(r.data) : [])) {
      const o = document.createElement("option");
      o.value = p.id; o.textContent = p.name;
      sel.appendChild(o);
    }
  }

  document.addEventListener("DOMContentLoaded", () => {
    form.addEventListener("submit", start);
    loadProtocols();
    loadList();
  });
})();
