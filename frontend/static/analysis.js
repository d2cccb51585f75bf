/* aclab analysis page: trials → datasets → training (live progress) → report (view, download).
 * Uses the shared helpers of settings.js (ACLAB.api, showErrors, detailErrors, status); hand-written. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;

  const follow = (jobId, bar, msg) => A.followJob(jobId, bar, msg);

  /** Submit and show 422 errors next to the fields of `form`; resolves with the response or null. */
  async function submit(form, url, body) {
    A.clearErrors(form);
    const r = await A.api("POST", url, body);
    if (r.ok) return r;
    if ((r.status === 422 || r.status === 409) && r.data && Array.isArray(r.data.detail)) {
      A.showErrors(form, A.detailErrors(r.data.detail));
      A.status("Please correct the highlighted fields.", true);
    } else {
      const d = r.data && r.data.detail;
      A.status(A.detailText(d) || `The request failed (HTTP ${r.status}).`, true);
    }
    return null;
  }

  /** A cell with a Delete button: confirm, DELETE `url`, then `reload`; a refusal goes to the status line. */
  function deleteCell(what, url, reload) {
    const td = document.createElement("td"), b = document.createElement("button");
    b.type = "button"; b.className = "delete"; b.textContent = "Delete";
    b.addEventListener("click", async () => {
      if (!confirm(`Delete ${what}? This cannot be undone.`)) return;
      const r = await A.api("DELETE", url);
      if (r.ok) { A.status(`Deleted ${what}.`, false); await reload(); }
      else A.status(`Not deleted: ${A.detailText(r.data && r.data.detail) || `HTTP ${r.status}`}`, true);
    });
    td.appendChild(b);
    return td;
  }

  /** Append one <td> per value to `row`, each filled with textContent (never markup). */
  function cells(row, values) {
    for (const v of values) { const td = document.createElement("td"); td.textContent = String(v); row.appendChild(td); }
  }

  /** The cohorts, protocol and mixing choice of the dataset form (request fields). */
  function origin() {
    const out = {}, cohorts = [...$("cohorts").selectedOptions].map(o => +o.value);
    if (cohorts.length) out.cohorts = cohorts;
    if ($("protocol").value) out.protocol_id = +$("protocol").value;
    if ($("mix").checked) out.mix = true;
    return out;
  }
  window.AclabAnalysis = { origin };

  function intOrRaw(v) { return /^-?\d+$/.test(v.trim()) ? parseInt(v, 10) : v; }

  /** A box for every registered classifier (GET /api/contract: name → words, simplest rules first), the
   *  training defaults (options.classifiers) ticked: no list of them is copied here. */
  function addClassifiers(named, ticked) {
    const box = document.querySelector('[data-choices-for="classifiers"]');
    box.innerHTML = "";
    for (const [value, words] of Object.entries(named)) {
      const label = document.createElement("label"), input = document.createElement("input");
      input.type = "checkbox"; input.name = "classifier"; input.value = value; input.checked = ticked.includes(value);
      label.append(input, ` ${words} `);
      box.appendChild(label);
    }
  }

  async function loadOptions() {
    const [r, c] = await Promise.all([A.api("GET", "/api/analysis/options"), A.api("GET", "/api/contract")]);
    if (!r.ok) return;
    if (c.ok) addClassifiers(c.data.classifiers, r.data.classifiers || []);
    const sel = $("subjects");
    sel.innerHTML = "";
    for (const code of r.data.subjects) {
      const o = document.createElement("option"); o.value = code; o.textContent = code; sel.appendChild(o);
    }
    const cs = $("cohorts");
    cs.innerHTML = "";
    for (const c of r.data.cohorts || []) {
      const o = document.createElement("option"); o.value = c.id;
      o.textContent = `${c.name} (${c.preset || "?"}, ${c.trials} trials)`; cs.appendChild(o);
    }
    for (const p of r.data.protocols || []) {
      const o = document.createElement("option"); o.value = p.id; o.textContent = p.name; $("protocol").appendChild(o);
    }
    if (r.data.default_mode) $("mode").value = r.data.default_mode;   // the measured default (docs/results.md)
    const t = r.data.trials;
    $("trial-counts").textContent = `completed trials: ${t.path || 0} path-following, ${t.target || 0} target-reaching`;
  }

  async function loadDatasets(select) {
    const [ds, models] = await Promise.all([A.apiAll("/api/datasets"), A.apiAll("/api/models")]);
    if (!ds.ok) return;
    const checked = new Set(select || selectedDatasets());
    const count = {};
    for (const m of (models.ok ? models.data : [])) count[m.dataset_id] = (count[m.dataset_id] || 0) + 1;
    const mine = $("datasets").querySelector("tbody"), sweeps = $("sweep-datasets").querySelector("tbody");
    mine.innerHTML = ""; sweeps.innerHTML = "";
    for (const d of ds.data) {
      const body = d.sweep ? sweeps : mine;       // a sweep's datasets are listed apart
      const s = d.sizes || {}, tr = s.train || {}, va = s.validation || {};
      const row = document.createElement("tr");
      row.dataset.id = d.id;
      const box = document.createElement("input");
      box.type = "checkbox"; box.value = d.id; box.setAttribute("aria-label", `use dataset ${d.id}`);
      const first = document.createElement("td"); first.appendChild(box); row.appendChild(first);
      const nOut = (d.flagged_excluded || []).length;
      const name = d.name + (d.include_flagged ? " (flagged trials included)"
                             : nOut ? ` (${nOut} flagged trial${nOut > 1 ? "s" : ""} left out)` : "");
      cells(row, [d.id, name, d.kind, `${d.method || ""} / ${d.seed ?? ""}`,
                  `${tr.intentional ?? "?"} / ${tr.unintentional ?? "?"}`,
                  `${va.intentional ?? "?"} / ${va.unintentional ?? "?"}`, count[d.id] || 0]);
      row.lastChild.className = "models";
      row.querySelector("input").checked = checked.has(d.id);
      // the dialog names the trained models, so confirming it deletes them too (else the server answers 409)
      row.appendChild(deleteCell(`dataset ${d.id} (${d.name}) and its ${count[d.id] || 0} trained model(s)`,
                                 `/api/datasets/${d.id}?with_models=true`, () => loadDatasets()));
      body.appendChild(row);
    }
  }

  function selectedDatasets() {
    return [...document.querySelectorAll("#datasets input:checked, #sweep-datasets input:checked")].map(i => +i.value);
  }

  async function loadReports() {
    const r = await A.apiAll("/api/reports");
    if (!r.ok) return null;
    const body = $("reports").querySelector("tbody");
    body.innerHTML = "";
    for (const rep of r.data) {
      const row = document.createElement("tr");
      cells(row, [rep.id, rep.title, rep.status || "", ""]);
      row.children[3].className = "links";
      if (rep.status === "done") {
        for (const [label, href, dl] of [["HTML", rep.html, false], ["ZIP", rep.zip, true], ["PDF", rep.pdf, true]]) {
          const a = document.createElement("a");
          a.href = href; a.textContent = label;
          if (dl) a.setAttribute("download", ""); else a.target = "_blank";
          row.children[3].appendChild(a);
        }
      } else if (rep.error) {
        row.children[3].textContent = rep.error;
      }
      row.appendChild(deleteCell(`report ${rep.id} (${rep.title}) and its files`, `/api/reports/${rep.id}`, loadReports));
      body.appendChild(row);
    }
    return r.data;
  }

  function showHeadline(info) {
    const h = info.headline;
    const el = $("headline");
    if (!h) { const p = document.createElement("p"); p.textContent = "No headline."; el.replaceChildren(p); return; }
    const table = document.createElement("table");
    table.className = "headline"; table.id = "headline-table";
    if (h.title) { const cap = document.createElement("caption"); cap.textContent = h.title; table.appendChild(cap); }
    const head = document.createElement("tr");
    for (const c of h.header) { const th = document.createElement("th"); th.textContent = c; head.appendChild(th); }
    table.appendChild(head);
    for (const r of h.rows) {
      const tr = document.createElement("tr");
      for (const c of r) { const td = document.createElement("td"); td.textContent = c; tr.appendChild(td); }
      table.appendChild(tr);
    }
    el.innerHTML = ""; el.appendChild(table);
  }

  async function buildDataset(ev) {
    ev.preventDefault();
    const subjects = [...$("subjects").selectedOptions].map(o => o.value);
    const margin = $("label_margin").value.trim();
    const body = { task_kind: $("task_kind").value, method: $("method").value, seed: intOrRaw($("dataset-seed").value),
                   name: $("dataset-name").value };
    if (subjects.length) body.subjects = subjects;
    if ($("source").value) body.source = $("source").value;     // required: the API names it when missing
    if (margin) body.label_margin = isNaN(+margin) ? margin : A.toSI(+margin, "mm");
    body.include_flagged = $("include_flagged").checked;
    Object.assign(body, origin());
    const r = await submit($("dataset-form"), "/api/datasets", body);
    if (!r) {
      const span = document.querySelector('#dataset-form [data-error-for="source"]');
      if (!body.source && span) span.textContent = "pick where the trials come from (sources are never mixed)";
      return;
    }
    const job = await follow(r.data.job_id, $("dataset-progress"), $("dataset-message"));
    if (job && job.status === "done") {
      const ids = job.result.datasets.map(d => d.id);
      await loadDatasets([...selectedDatasets(), ...ids]);
      A.status(`Dataset(s) ${ids.join(", ")} built.`, false);
    }
  }

  async function train(ev) {
    ev.preventDefault();
    const ids = selectedDatasets();
    const form = $("training-form");
    if (!ids.length) { A.clearErrors(form); A.showError(form, "dataset_id", "select at least one dataset in the table"); return; }
    const classifiers = [...document.querySelectorAll('input[name="classifier"]:checked')].map(i => i.value);
    const bar = $("train-progress"), msg = $("train-message");
    for (let k = 0; k < ids.length; k++) {
      const r = await submit(form, "/api/training", { dataset_id: ids[k], classifiers, mode: $("mode").value,
                                                     seed: intOrRaw($("train-seed").value) });
      if (!r) return;
      const job = await follow(r.data.job_id, bar, msg);
      if (!job || job.status !== "done") return;
      msg.textContent = `dataset ${ids[k]}: trained ${classifiers.join(", ")} (${k + 1}/${ids.length})`;
    }
    await loadDatasets();
    A.status("Training done.", false);
  }

  async function buildReport(ev) {
    ev.preventDefault();
    const r = await submit($("report-form"), "/api/reports", { dataset_ids: selectedDatasets(), title: $("report-title").value,
                                                               replicate: $("report-replicate").checked,
                                                               boot: intOrRaw($("report-boot").value) });
    if (!r) return;
    $("report-links").hidden = true;
    const job = await follow(r.data.job_id, $("report-progress"), $("report-message"));
    await loadReports();
    if (!job || job.status !== "done") return;
    await showReport(r.data.report_id);
    A.status(`Report ${r.data.report_id} ready.`, false);
  }

  /** The report `id`: its headline, links and the report itself in the frame. */
  async function showReport(id) {
    $("report-id").textContent = `report ${id}`;
    $("view-report").href = `/api/reports/${id}`;
    $("download-zip").href = `/api/reports/${id}.zip`;
    $("download-pdf").href = `/api/reports/${id}.pdf`;
    const info = await A.api("GET", `/api/reports/${id}.json`);
    if (info.ok) showHeadline(info.data);
    $("report-links").hidden = false;           // after the headline: the page is complete when the links show
    const frame = $("report-frame");
    frame.src = `/api/reports/${id}`; frame.hidden = false;
  }

  /** After a reload or in another tab: follow the running dataset, training and report jobs; show the latest
   *  finished report. */
  async function showLatest(reports) {
    const done = (reports || []).filter(r => r.status === "done");
    if (done.length) await showReport(done.reduce((a, b) => (a.id > b.id ? a : b)).id);
  }

  async function reattach(reports) {
    await showLatest(reports);
    const jobs = [["dataset", "dataset-progress", "dataset-message", () => loadDatasets()],
                  ["training", "train-progress", "train-message", () => loadDatasets()],
                  ["report", "report-progress", "report-message", async () => showLatest(await loadReports())]];
    await Promise.all(jobs.map(async ([kind, bar, msg, after]) => {
      const j = await A.activeJob(kind);
      if (!j) return;
      const end = await follow(j.id, $(bar), $(msg));
      if (end && end.status === "done") await after();
    }));
  }

  document.addEventListener("DOMContentLoaded", async () => {
    $("dataset-form").addEventListener("submit", buildDataset);
    $("training-form").addEventListener("submit", train);
    $("report-form").addEventListener("submit", buildReport);
    const [, , reports] = await Promise.all([loadOptions(), loadDatasets(), loadReports()]);
    await reattach(reports);
  });
})();
