/* aclab rig recordings into the trials page's import box (docs/interchange.md "Recordings from real rigs"):
 * a ROS bag, an XDF or a CSV file with the task it was recorded on and a mapping form, prefilled from
 * GET /api/interchange/recording/defaults (the Phantom Omni drivers' topics, aclab's LSL channel labels,
 * CSV columns), sent to POST /api/interchange/recording.  The import button (interchange.js) hands a
 * recording to `window.aclabRecording.submit`.  Offsets are typed in mm and sent in m.  Hand-written. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  let defaults = null;
  const KIND_OF = [[/\.bag$/i, "bag"], [/\.xdfz?$/i, "xdf"], [/\.csv$/i, "csv"], [/\.(zip|parquet)$/i, "study"]];

  const kind = () => $("import-kind").value;

  function fill(fmt) {
    const d = defaults && defaults[fmt];
    if (!d) return;
    for (const el of $("recording-mapping").querySelectorAll("[data-key]")) {
      const v = d[el.dataset.key];
      el.value = Array.isArray(v) ? v.join(", ") : (v ?? "");
    }
    $("rec-offset").value = d.offset_m.map(v => +(v * 1000).toFixed(6)).join(", ");
  }

  function show() {
    const fmt = kind(), box = $("recording-mapping");
    box.hidden = fmt === "study";
    for (const sec of box.querySelectorAll("[data-format]")) sec.hidden = sec.dataset.format !== fmt;
    if (fmt !== "study") fill(fmt);
  }

  function mapping() {
    const fmt = kind(), out = { format: fmt };
    const box = $("recording-mapping");
    for (const el of box.querySelectorAll("[data-key]")) {
      const sec = el.closest("[data-format]");
      if (sec && sec.dataset.format !== fmt) continue;
      const v = el.value.trim();
      if (el.hasAttribute("data-list")) out[el.dataset.key] = v.split(",").map(s => s.trim()).filter(Boolean);
      else out[el.dataset.key] = v === "" && el.dataset.key === "joint_topic" ? null : v;
    }
    out.offset_m = $("rec-offset").value.split(",").map(s => Number(s.trim()) / 1000);
    return out;
  }

  function clearErrors() {
    for (const el of document.querySelectorAll("#interchange-form [data-error-for]")) el.textContent = "";
  }

  function showErrors(detail, status) {
    const list = Array.isArray(detail) ? detail : [{ loc: ["body", "file"], msg: detail || `HTTP ${status}` }];
    for (const d of list) {
      const parts = (d.loc || []).slice(1).map(String);
      let el = null;
      while (parts.length && !el) {  // "mapping.axes.0" is shown beside "mapping.axes"
        el = document.querySelector(`#interchange-form [data-error-for="${parts.join(".")}"]`);
        parts.pop();
      }
      el = el || document.querySelector('#interchange-form [data-error-for="file"]');
      el.textContent = (el.textContent ? el.textContent + "; " : "") + d.msg;
    }
  }

  async function submit() {
    const input = $("import-file"), msg = $("import-message");
    clearErrors();
    msg.textContent = "";
    if (!input.files.length) { document.querySelector('[data-error-for="file"]').textContent = "choose a recording first"; return; }
    const body = new FormData();
    body.append("file", input.files[0]);
    body.append("task_id", $("rec-task").value);
    body.append("mapping", JSON.stringify(mapping()));
    if ($("rec-subject").value.trim()) body.append("subject_code", $("rec-subject").value.trim());
    msg.textContent = "importing…";
    const r = await fetch("/api/interchange/recording", { method: "POST", body, credentials: "same-origin" });
    const data = await r.json().catch(() => null);
    msg.textContent = "";
    if (!r.ok) { showErrors(data && data.detail, r.status); return; }
    if (data.skipped !== null) { msg.textContent = `skipped: the same samples are already stored as trial ${data.skipped}`; return; }
    const streams = Object.entries(data.provenance.streams)
      .map(([k, s]) => `${k}: ${s.source} (${s.samples} at ${Math.round(s.rate_hz)} Hz)`).join("; ");
    msg.textContent = `imported trial ${data.trial_id} as source "device", ${data.samples} samples at 1 kHz from ${streams}; ` +
      `derived from the task: ${data.derived.join(", ")}`;
  }

  async function load() {
    const [d, t] = await Promise.all([
      fetch("/api/interchange/recording/defaults", { credentials: "same-origin" }),
      ACLAB.apiAll("/api/tasks"),  // every page of them
    ]);
    if (d.ok) defaults = await d.json();
    if (t.ok) {
      for (const task of t.data) {
        const o = document.createElement("option");
        o.value = task.id; o.textContent = `${task.name} (${task.kind}, id ${task.id})`;
        $("rec-task").appendChild(o);
      }
    }
    show();
  }

  window.aclabRecording = { active: () => kind() !== "study", submit };

  document.addEventListener("DOMContentLoaded", () => {
    $("import-kind").addEventListener("change", show);
    $("import-file").addEventListener("change", () => {
      const f = $("import-file").files[0];
      const hit = f && KIND_OF.find(([re]) => re.test(f.name));
      if (hit && !(hit[1] === "study" && kind() === "bag" && /\.zip$/i.test(f.name))) $("import-kind").value = hit[1];
      show();
    });
    load();
  });
})();
