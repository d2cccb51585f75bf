/* aclab analysis page: the dataset preview — counts per class per task kind of the trials the form selects
 * (POST /api/datasets/preview: segments cut and labelled, nothing built), refreshed as the form changes;
 * the reasons a selection cannot train are shown next to their fields before "Build dataset" is pressed. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;
  const KIND = { path: "path-following", target: "target-reaching" };
  let timer = null, seq = 0, last = null;
  const SELECTION = ["task_kind", "subjects", "source", "method", "label_margin", "cohorts", "protocol_id", "mix",
                     "include_flagged", "trial_ids", "_general"];   // the fields the preview judges

  function body() {
    const b = { task_kind: $("task_kind").value, source: $("source").value, method: $("method").value };
    const subjects = [...$("subjects").selectedOptions].map(o => o.value);
    if (subjects.length) b.subjects = subjects;
    const margin = $("label_margin").value.trim();
    if (margin) b.label_margin = isNaN(+margin) ? margin : A.toSI(+margin, "mm");
    Object.assign(b, AclabAnalysis.origin());
    return b;
  }

  function render(p) {
    const box = $("dataset-preview");
    box.textContent = "";
    const table = document.createElement("table");
    table.id = "preview-table";
    const head = document.createElement("tr");
    for (const h of ["task type", "trials", "intentional", "unintentional", "subjects"]) {
      const th = document.createElement("th"); th.textContent = h; head.appendChild(th);
    }
    table.appendChild(head);
    for (const [kind, c] of Object.entries(p.kinds)) {
      const tr = document.createElement("tr");
      tr.dataset.kind = kind;
      for (const v of [KIND[kind] || kind, c.trials, c.intentional, c.unintentional, c.subjects]) {
        const td = document.createElement("td"); td.textContent = v; tr.appendChild(td);
      }
      table.appendChild(tr);
    }
    const from = document.createElement("p");
    from.id = "preview-origins";
    const o = p.origins || {}, list = (xs, what) => (xs || []).map(x => `${x.name || `no ${what}`} (${x.trials})`).join(", ");
    from.textContent = `From cohorts: ${list(o.cohorts, "cohort") || "—"}; protocols: ${list(o.protocols, "protocol") || "—"}.`;
    const note = document.createElement("p");
    note.id = "preview-verdict";
    note.textContent = p.can_train ? `Segments per class: enough to train (at least ${p.min_per_class} of each).`
                                   : "This selection cannot train: see the reasons next to the fields.";
    note.className = p.can_train ? "status ok" : "status error";
    box.append(table, from, note);
  }

  async function preview() {
    const form = $("dataset-form");
    const key = JSON.stringify(body());
    if (key === last) return;                  // e.g. the "change" of a field left without editing it
    last = key;
    // a stale error of the selection goes as soon as it changes; the others (seed, name: a build's) stay
    for (const k of SELECTION) A.clearFieldError(form, k);
    if (!$("source").value) { $("dataset-preview").textContent = "Pick a source to see the segments per class."; return; }
    const mine = ++seq;
    $("dataset-preview").textContent = "Counting segments…";
    const r = await A.api("POST", "/api/datasets/preview", body());
    if (mine !== seq) return;                  // a newer change is on its way
    if (r.ok) {
      render(r.data);
      A.showErrors(form, A.detailErrors(r.data.problems));
    } else if (r.status === 422 && r.data) {
      $("dataset-preview").textContent = "";
      A.showErrors(form, A.detailErrors(r.data.detail));
    } else {
      $("dataset-preview").textContent = `Preview failed (HTTP ${r.status}).`;
    }
  }

  function soon() { clearTimeout(timer); timer = setTimeout(preview, 300); }

  document.addEventListener("DOMContentLoaded", () => {
    for (const id of ["task_kind", "subjects", "source", "method", "label_margin", "cohorts", "protocol", "mix"]) {
      $(id).addEventListener("change", soon);
      $(id).addEventListener("input", soon);
    }
    preview();
  });
})();
