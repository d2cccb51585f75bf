/* aclab sweeps page: start a sweep (POST /api/sweeps, SI units in the body: the page shows mm and N/mm),
 * follow its job (GET /api/sweeps/jobs/{id}) and its points (GET /api/sweeps/{id}) until done, then link the
 * report. Uses settings.js (ACLAB.api, showErrors, detailErrors, status); hand-written. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;
  const form = $("sweep-form");

  // the API's limits (SweepIn in /openapi.json, SI), shown and checked here in the page's units
  const LIMITS = { tube_radius: { unit: "mm", factor: 1e-3 }, stiffness: { unit: "N/mm", factor: 1e3 },
                   n_boot: { unit: "", factor: 1 } };

  // the presets and classifiers a sweep accepts, and which are ticked, are SweepIn's (enum, default); their
  // names in words come from GET /api/contract (models/registry.py LABELS): no list is copied here
  const CHOICES = { preset: "preset", classifiers: "classifier" };   // SweepIn field → checkbox name

  function addChoices(props, labels) {
    for (const [key, name] of Object.entries(CHOICES)) {
      const p = props.properties[key] || {};
      const ticked = new Set(p.default || []);
      const box = document.querySelector(`[data-choices-for="${key}"]`);
      const given = (p.items || {}).enum || [], order = Object.keys(labels);
      const rank = v => (order.includes(v) ? order.indexOf(v) : order.length + given.indexOf(v));
      const values = given.slice().sort((x, y) => rank(x) - rank(y));   // the registry's order: simplest first
      for (const value of values) {
        const label = document.createElement("label"), input = document.createElement("input");
        input.type = "checkbox"; input.name = name; input.value = value; input.checked = ticked.has(value);
        label.append(input, ` ${labels[value] || value} `);
        box.appendChild(label);
      }
    }
  }

  async function loadLimits() {
    const [r, c] = await Promise.all([A.api("GET", "/openapi.json"), A.api("GET", "/api/contract")]);
    const props = (((r.data || {}).components || {}).schemas || {}).SweepIn;
    if (!props) return;
    addChoices(props, (c.ok && c.data.classifiers) || {});
    const item = p => (p.anyOf ? (p.anyOf.find(x => x.items) || {}).items : p.items) || p;
    for (const [key, lim] of Object.entries(LIMITS)) {
      const f = item(props.properties[key] || {});
      lim.lo = f.minimum; lim.hi = f.maximum;
      const hint = document.querySelector(`[data-range-for="${key}"]`);
      if (hint && lim.lo !== undefined) hint.textContent = `${shownIn(lim.lo, lim)}–${shownIn(lim.hi, lim)} ${lim.unit}`.trim();
    }
  }
  const shownIn = (si, lim) => String(Number((si / lim.factor).toPrecision(12)));

  /** "0.5, 1" → [0.5, 1] in SI (× factor); "" → null; an empty entry ("0.3,, 0.8"), a non-number or a value
   *  outside the API's range → an error naming the field, in the page's unit. */
  function numbers(id, key, factor, errors, integer = false) {
    const text = $(id).value.trim();
    if (!text) return null;
    const out = [], parts = text.split(",").map(s => s.trim()), lim = LIMITS[key];
    if (parts.some(p => !p)) { errors[key] = "an empty entry between commas: give one value between each pair of commas"; return null; }
    for (const part of parts) {
      const v = Number(part);
      if (!Number.isFinite(v) || (integer && !Number.isInteger(v))) {
        errors[key] = `"${part}" is not ${integer ? "a whole number" : "a number"}`;
        return null;
      }
      const si = integer ? v : v * factor;
      if (lim && lim.lo !== undefined && (si < lim.lo - 1e-12 || si > lim.hi + 1e-12)) {
        errors[key] = `${part} ${lim.unit} is outside ${shownIn(lim.lo, lim)}–${shownIn(lim.hi, lim)} ${lim.unit}`;
        return null;
      }
      out.push(si);
    }
    return out;
  }

  /** A whole number field within the API's range (n_boot), else an error naming it. */
  function whole(id, key, errors) {
    const raw = $(id).value.trim(), v = Number(raw), lim = LIMITS[key] || {};
    if (!raw || !Number.isInteger(v)) { errors[key] = "must be a whole number"; return null; }
    if (lim.lo !== undefined && (v < lim.lo || v > lim.hi)) { errors[key] = `must be from ${lim.lo} to ${lim.hi}`; return null; }
    return v;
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

  /** Follow a sweep's job (progress, Cancel, the points as they finish). */
  async function follow(jobId, sweepId) {
    const job = await A.followJob(jobId, $("sweep-progress"), $("sweep-message"), async () => {
      const s = await A.api("GET", `/api/sweeps/${sweepId}`);
      if (s.ok) renderPoints(s.data);
    });
    const f = await A.api("GET", `/api/sweeps/${sweepId}`);
    if (f.ok) renderPoints(f.data);
    return job;
  }

  async function start(ev) {
    ev.preventDefault();
    await limitsReady;                            // the ranges are checked here, in the page's units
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
      n_boot: whole("sweep-boot", "n_boot", errors),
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
          A.status(A.detailText(r.data && r.data.detail) || `The request failed (HTTP ${r.status}).`, true);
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

  /** After a reload or in another tab: follow the sweep that is still running (its progress and Cancel). */
  async function reattach(list) {
    const running = list.find(s => ["pending", "running"].includes(s.status) && s.job);
    if (!running) return;
    A.status(`sweep ${running.id} (${running.name}) is running`, false);
    await follow(running.job, running.id);
    loadList();
  }

  async function loadList() {
    const r = await A.apiAll("/api/sweeps");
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
    return r.ok ? r.data : [];
  }

  async function loadProtocols() {
    const r = await A.apiAll("/api/protocols");
    const sel = $("sweep-protocol");
    for (const p of (r.ok ? A.items(r.data) : [])) {
      const o = document.createElement("option");
      o.value = p.id; o.textContent = p.name;
      sel.appendChild(o);
    }
  }

  let limitsReady = Promise.resolve();
  document.addEventListener("DOMContentLoaded", async () => {
    limitsReady = loadLimits();
    form.addEventListener("submit", start);
    await limitsReady;                            // the boxes exist before the protocol list fills
    loadProtocols();
    const [list] = await Promise.all([loadList(), limitsReady]);
    await reattach(list);
  });
})();
