/* aclab trials page: filters (subject, task, type, source, status, input-quality flag) kept in the address, pages of 50 from
 * GET /api/trials (X-Total-Count), and the "generate a virtual cohort" form (POST /api/simulate) with
 * live progress.  The preset field appears only when the API's SimulateIn schema has one.  Data is
 * inserted with textContent only. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;
  const PAGE = 50;
  let offset = Number(A.query("offset")) || 0, total = 0;
  const subjects = {}, tasks = {};
  let FLAGS = {};                               // flag → {label, rule} (GET /api/contract)

  function option(sel, value, text) {
    const o = document.createElement("option"); o.value = String(value); o.textContent = text; sel.appendChild(o);
  }

  function params() {
    const p = new URLSearchParams();
    for (const el of document.querySelectorAll("#filters [data-param]")) if (el.value) p.set(el.dataset.param, el.value);
    return p;
  }

  async function loadChoices() {
    const [su, ta, pr, ct] = await Promise.all([A.apiAll("/api/subjects"), A.apiAll("/api/tasks"),
                                                A.apiAll("/api/protocols"), A.api("GET", "/api/contract")]);
    FLAGS = (ct.ok && ct.data.quality_flags) || {};
    for (const s of A.items(su.data)) { subjects[s.id] = s.code; option($("f-subject"), s.id, s.code); }
    for (const t of A.items(ta.data)) { tasks[t.id] = t.name; option($("f-task"), t.id, `#${t.id} ${t.name}`); }
    for (const p of A.items(pr.data)) option($("c-protocol"), p.id, p.name);
    const q = new URLSearchParams(location.search);      // filters from the address (back/forward, links)
    for (const el of document.querySelectorAll("#filters [data-param]")) if (q.get(el.dataset.param)) el.value = q.get(el.dataset.param);
  }

  function cell(tr, text, cls) {
    const td = document.createElement("td"); td.textContent = text ?? ""; if (cls) td.className = cls; tr.appendChild(td);
    return td;
  }

  async function load() {
    const p = params();
    p.set("limit", PAGE); p.set("offset", offset); p.set("order", "newest");   // the latest trials first
    const r = await fetch(`/api/trials?${p}`, { credentials: "same-origin" });
    if (r.status === 401) { location.href = "/login?next=" + encodeURIComponent(location.pathname + location.search); return; }
    const data = await r.json().catch(() => null);
    if (!r.ok) { A.status(`Could not list the trials: ${A.detailText(data && data.detail) || `HTTP ${r.status}`}`, true); return; }
    total = Number(r.headers.get("X-Total-Count") || data.length);
    const view = params(); if (offset) view.set("offset", offset);
    history.replaceState(null, "", `${location.pathname}${view.toString() ? "?" + view : ""}`);
    const tbody = document.querySelector("#trials tbody");
    tbody.textContent = "";
    for (const t of data) {
      const tr = document.createElement("tr");
      tr.dataset.id = t.id;
      const a = document.createElement("a"); a.href = `/ui/trial?id=${t.id}`; a.textContent = `#${t.id}`;
      cell(tr, "").appendChild(a);
      cell(tr, t.subject_code || (t.subject_id ? `#${t.subject_id}` : "—"));
      cell(tr, t.task_id ? (tasks[t.task_id] || `#${t.task_id}`) : "—");
      cell(tr, t.task_kind); cell(tr, t.source); cell(tr, t.status, "status-" + t.status);
      cell(tr, (t.params && t.params.end_reason) || "", "reason");
      const sc = cell(tr, "", "session");
      if (t.session_id) { const l = document.createElement("a"); l.href = `/ui/console?session=${t.session_id}`;
        l.textContent = `session ${t.session_id}`; sc.appendChild(l); }
      else if (t.cohort_id) sc.textContent = `cohort ${t.cohort_id}`;
      cell(tr, (t.started_at || "").replace("T", " ").slice(0, 19));
      cell(tr, (t.n_samples / 1000).toFixed(1), "num");
      cell(tr, t.m == null ? "—" : t.m.toFixed(4), "num");
      const flags = (t.quality && t.quality.flags) || [];       // the flags of the trial's input-quality record
      const fc = cell(tr, flags.length ? flags.map(f => (FLAGS[f] || { label: f }).label).join(", ") : (t.flagged ? "flagged" : ""), "flags");
      fc.dataset.flags = flags.join(",");
      fc.title = flags.map(f => (FLAGS[f] || { rule: f }).rule).join("; ");
      tbody.appendChild(tr);
    }
    const first = total ? offset + 1 : 0, last = Math.min(offset + PAGE, total);
    $("page-info").textContent = total ? `trials ${first}–${last} of ${total}` : "no trials match";
    $("prev").disabled = offset === 0;
    $("next").disabled = offset + PAGE >= total;
  }

  /** The cohort form: the preset select only when POST /api/simulate advertises a preset field. */
  async function setupPreset() {
    const r = await fetch("/openapi.json");
    if (!r.ok) return;
    const spec = await r.json();
    const schema = (spec.components && spec.components.schemas && spec.components.schemas.SimulateIn) || {};
    const preset = (schema.properties || {}).preset;
    if (!preset) return;
    const values = preset.enum || ((preset.anyOf || []).find(x => x.enum) || {}).enum ||
                   (preset.$ref ? ((spec.components.schemas[preset.$ref.split("/").pop()] || {}).enum) : null) || [];
    if (!values.length) return;
    for (const v of values) option($("c-preset"), v, v);
    if (preset.default) $("c-preset").value = preset.default;
    $("preset-field").hidden = false;
  }

  function intOrRaw(v) { return /^\s*-?\d+\s*$/.test(v) ? parseInt(v, 10) : v; }

  async function generate(ev) {
    ev.preventDefault();
    const form = $("cohort-form");
    A.begin(form);
    const body = { subjects: intOrRaw($("c-subjects").value), seed: intOrRaw($("c-seed").value) };
    if ($("c-protocol").value) body.protocol_id = Number($("c-protocol").value);
    if (!$("preset-field").hidden) body.preset = $("c-preset").value;
    const r = await A.api("POST", "/api/simulate", body);
    if (!A.report(form, r)) return;
    await followCohort(r.data.job);
  }

  /** Follow a cohort job: its progress, a Cancel beside it, the list reloaded when it is done. */
  async function followCohort(jobId) {
    $("generate").disabled = true;
    try {
      const j = await A.followJob(jobId, $("cohort-progress"), $("cohort-message"));
      if (j && j.status === "done") { const res = j.result || {};
        A.status(`Cohort ${res.cohort_id ?? ""} generated: ${res.trials ?? "?"} trials.`, false); await load(); }
    } finally { $("generate").disabled = false; }
  }

  for (const el of document.querySelectorAll("#filters [data-param]")) el.addEventListener("change", () => { offset = 0; load(); });
  $("prev").addEventListener("click", () => { offset = Math.max(0, offset - PAGE); load(); });
  $("next").addEventListener("click", () => { offset += PAGE; load(); });
  for (const id of ["c-subjects", "c-seed"]) $(id).addEventListener("input", () => A.clearErrors($("cohort-form")));
  $("cohort-form").addEventListener("submit", generate);
  document.addEventListener("DOMContentLoaded", async () => {
    await loadChoices();
    await Promise.all([load(), setupPreset()]);
    const running = await A.activeJob("cohort");         // a cohort started before a reload or in another tab
    if (running) await followCohort(running.id);
  });
})();
