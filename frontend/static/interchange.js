/* aclab trials in and out (analysis page): import a study zip or a Parquet trial file (multipart upload to
 * POST /api/interchange/import), export a protocol's trials (GET /api/interchange/export, a zip). Hand-written. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);

  async function loadProtocols() {
    const sel = $("export-protocol");
    const r = await ACLAB.apiAll("/api/protocols");  // every page of them
    if (!r.ok) return;
    for (const p of r.data) {
      const o = document.createElement("option");
      o.value = p.name; o.textContent = p.name;
      sel.appendChild(o);
    }
    const setLink = () => { $("export-study").href = `/api/interchange/export?protocol=${encodeURIComponent(sel.value)}`; };
    sel.addEventListener("change", setLink);
    setLink();
  }

  async function importStudy() {
    if (window.aclabRecording && window.aclabRecording.active()) return window.aclabRecording.submit();  // a rig recording
    const input = $("import-file"), msg = $("import-message"), err = document.querySelector('[data-error-for="file"]');
    msg.textContent = ""; err.textContent = ""; msg.classList.remove("error");
    if (!input.files.length) { err.textContent = "choose a .zip or .parquet file first"; return; }
    const body = new FormData();
    body.append("file", input.files[0]);
    msg.textContent = "importing…";
    const r = await fetch("/api/interchange/import", { method: "POST", body, credentials: "same-origin" });
    const data = await r.json().catch(() => null);
    if (r.ok) {
      const derived = data.derived.length ? `; derived: ${data.derived.join(", ")}` : "";
      const ids = data.trial_ids.length ? ` (ids ${data.trial_ids.join(", ")})` : "";
      const skipped = data.skipped.length
        ? `; skipped ${data.skipped.length} file(s) already in the store: ` +
          data.skipped.map(s => `${s.file} (${s.reason})`).join(", ")
        : "";
      msg.textContent = `imported ${data.trials} trial(s), ${data.samples} samples, as source "imported"${ids}${derived}${skipped}`;
      return;
    }
    msg.textContent = "";
    const detail = data && data.detail;
    err.textContent = Array.isArray(detail) ? detail.map(d => d.msg).join("; ") : (detail || `HTTP ${r.status}`);
  }

  document.addEventListener("DOMContentLoaded", () => {
    $("import-study").addEventListener("click", importStudy);
    loadProtocols();
  });
})();
