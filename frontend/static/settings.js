/* aclab settings pages — shared helpers (hand-written, no CDN).
 *
 * Forms are declarative: every <input data-key="start.0" data-unit="mm"> maps to the SI field `start[0]`
 * of the request body.  Units: mm ↔ m (×1e-3), N/mm ↔ N/m (×1e3), "N·s/m", "N·m" and "int" unchanged.
 * Errors from the API (HTTP 422, FastAPI's {detail: [{loc, msg}]}) are shown next to the field whose
 * <span class="error" data-error-for="..."> matches the longest prefix of the loc (after "body"/"spec").
 */
"use strict";

const ACLAB = (() => {
  const UNIT_TO_SI = { "mm": 1e-3, "N/mm": 1e3, "N·s/m": 1, "N·m": 1, "int": 1, "1": 1 };

  function toSI(value, unit) { return value * (UNIT_TO_SI[unit] ?? 1); }
  function fromSI(value, unit) { return value / (UNIT_TO_SI[unit] ?? 1); }

  /** Display a SI value in the page unit, without floating-point noise (0.07/1e-3 → "70"). */
  function formatValue(si, unit) {
    if (si === null || si === undefined) return "";
    const v = fromSI(si, unit);
    return unit === "int" ? String(Math.round(v)) : String(Number(v.toPrecision(12)));
  }

  function getPath(obj, key) {
    return key.split(".").reduce((o, k) => (o === undefined || o === null ? undefined : o[k]), obj);
  }

  function setPath(obj, key, value) {
    const parts = key.split(".");
    let o = obj;
    parts.slice(0, -1).forEach((k, i) => {
      if (o[k] === undefined) o[k] = /^\d+$/.test(parts[i + 1]) ? [] : {};
      o = o[k];
    });
    o[parts[parts.length - 1]] = value;
  }

  function inputs(form) { return Array.from(form.querySelectorAll("[data-key]")); }

  /** Fill the form's inputs from a SI object. */
  function fillForm(form, obj) {
    for (const el of inputs(form)) {
      const v = getPath(obj, el.dataset.key);
      if (el.dataset.unit) el.value = formatValue(v, el.dataset.unit);
      else el.value = v ?? "";
    }
  }

  /** Read the form into a SI object; returns {value, errors: {key: msg}} (client-side number checks). */
  function readForm(form) {
    const value = {}, errors = {};
    for (const el of inputs(form)) {
      const unit = el.dataset.unit;
      if (!unit) { setPath(value, el.dataset.key, el.value.trim() === "" && el.dataset.optional ? null : el.value); continue; }
      const raw = el.value.trim().replace(",", ".");
      const num = Number(raw);
      if (raw === "" || !Number.isFinite(num)) { errors[el.dataset.key] = "must be a number"; continue; }
      if (unit === "int" && !Number.isInteger(num)) { errors[el.dataset.key] = "must be a whole number"; continue; }
      setPath(value, el.dataset.key, unit === "int" ? num : toSI(num, unit));
    }
    return { value, errors };
  }

  /** Start of a user action: clear the field errors and the status line. */
  function begin(root) {
    status("", false);
    clearErrors(root);
  }

  function clearErrors(root) {
    root.querySelectorAll("[data-error-for]").forEach(el => { el.textContent = ""; });
    root.querySelectorAll(".invalid").forEach(el => el.classList.remove("invalid"));
  }

  /** Place one message next to the field whose key is the longest prefix of `key`; else in the general box. */
  function showError(root, key, msg) {
    const parts = key.split(".");
    for (let n = parts.length; n > 0; n--) {
      const k = parts.slice(0, n).join(".");
      const span = root.querySelector(`[data-error-for="${k}"]`);
      if (span) {
        span.textContent = span.textContent ? span.textContent + "; " + msg : msg;
        root.querySelectorAll(`[data-key="${k}"], [data-key^="${k}."]`).forEach(el => el.classList.add("invalid"));
        return span;
      }
    }
    const general = root.querySelector('[data-error-for="_general"]');
    if (general) general.textContent = (key ? key + ": " : "") + msg;
    return general;
  }

  /** Clear the error of the field `key` (its span and its inputs' highlight): the user is fixing it. */
  function clearFieldError(root, key) {
    const parts = key.split(".");
    for (let n = parts.length; n > 0; n--) {
      const k = parts.slice(0, n).join(".");
      const span = root.querySelector(`[data-error-for="${k}"]`);
      if (span) {
        span.textContent = "";
        root.querySelectorAll(`[data-key="${k}"], [data-key^="${k}."]`).forEach(el => el.classList.remove("invalid"));
        return;
      }
    }
  }

  // editing a field clears its stale error (a new Plot/Save checks it again), and the status line's "please
  // correct" once no highlighted field is left
  for (const type of ["input", "change"]) {
    document.addEventListener(type, ev => {
      const el = ev.target.closest && ev.target.closest("[data-key]");
      const form = el && el.closest("form");
      if (form) clearFieldError(form, el.dataset.key);
      const st = document.getElementById("status");
      if (st && st.classList.contains("error") && !document.querySelector(".invalid") &&
          ![...document.querySelectorAll("[data-error-for]")].some(x => x.textContent)) st.textContent = "";
    });
  }

  function showErrors(root, errors) { Object.entries(errors).forEach(([k, m]) => showError(root, k, m)); }

  /** Map FastAPI's 422 detail to field keys: the loc without its leading "body" ("spec.start", "x_min"). */
  function detailErrors(detail) {
    const out = {};
    if (!Array.isArray(detail)) { out[""] = typeof detail === "string" ? detail : JSON.stringify(detail); return out; }
    for (const d of detail) {
      const loc = (d.loc || []).filter((p, i) => !(i === 0 && p === "body"));
      const key = loc.join(".");
      out[key] = out[key] ? out[key] + "; " + d.msg : d.msg;
    }
    return out;
  }

  /** fetch JSON; 401 → sign-in page.  Resolves {ok, status, data}. */
  async function api(method, url, body) {
    const opts = { method, headers: {}, credentials: "same-origin" };
    if (body !== undefined) { opts.headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(body); }
    const r = await fetch(url, opts);
    if (r.status === 401) {
      location.href = "/login?next=" + encodeURIComponent(location.pathname + location.search);
      return { ok: false, status: 401, data: null };
    }
    let data = null;
    const text = await r.text();
    try { data = text ? JSON.parse(text) : null; } catch (e) { data = text; }
    return { ok: r.ok, status: r.status, data, headers: r.headers };
  }

  /** GET every page of a list endpoint, following its RFC 8288 `Link: <…>; rel="next"` (backend/api/paging.py)
   *  until the last page: resolves {ok, status, data: every row, total: X-Total-Count}, or the first failed
   *  page's answer — a select or table never silently holds only the first page of what it lists. */
  async function apiAll(url) {
    const rows = [];
    let next = url, r = null;
    while (next) {
      r = await api("GET", next);
      if (!r.ok || !Array.isArray(r.data)) return r;
      rows.push(...r.data);
      const m = /<([^>]*)>\s*;\s*rel="next"/.exec(r.headers.get("Link") || "");
      next = m && r.data.length ? m[1] : null;
    }
    return { ok: true, status: r.status, data: rows, total: Number(r.headers.get("X-Total-Count") || rows.length) };
  }

  /** Lists may come bare or wrapped ({items: [...]}). */
  function items(data) { return Array.isArray(data) ? data : (data && (data.items || data.results)) || []; }

  let statusTimer = null;
  /** The page's status line: a success note clears itself after 8 s; an error stays until the next action
   *  (begin) or until the highlighted fields are all corrected. */
  function status(text, isError) {
    const el = document.getElementById("status");
    if (!el) return;
    clearTimeout(statusTimer);
    el.textContent = text;
    el.className = isError ? "status error" : "status ok";
    if (text && !isError) statusTimer = setTimeout(() => { if (el.textContent === text) el.textContent = ""; }, 8000);
  }

  /** Handle a response: 422 → field errors, other failure → status line.  Returns true when ok. */
  function report(root, res, okText) {
    if (res.ok) { if (okText) status(okText, false); return true; }
    if (res.status === 422 && res.data) {
      showErrors(root, detailErrors(res.data.detail));
      status("Please correct the highlighted fields.", true);
    } else if (res.data && Array.isArray(res.data.detail) && res.data.detail.every(d => d && d.loc)) {
      showErrors(root, detailErrors(res.data.detail));          // e.g. a 409 naming its field
      status("Please correct the highlighted fields.", true);
    } else {
      const msg = res.data && res.data.detail ? detailText(res.data.detail) : "";
      status(msg || `The request failed (HTTP ${res.status}).`, true);
    }
    return false;
  }

  function query(name) { return new URLSearchParams(location.search).get(name); }

  /** The newest queued or running job of `kind` (GET /api/jobs?kind=…&active=true&limit=1), or null: what a page
   *  reattaches to after a reload or in another tab. */
  async function activeJob(kind) {
    const r = await api("GET", `/api/jobs?kind=${encodeURIComponent(kind)}&active=true&limit=1`);
    return r.ok && Array.isArray(r.data) && r.data.length ? r.data[0] : null;
  }

  /** Poll job `jobId` (GET /api/jobs/{id}) until it ends, driving the <progress> `bar` and the text `msg`, with a
   *  Cancel button beside them (POST /api/jobs/{id}/cancel); `each(job)` after every poll.  Resolves with the
   *  last job, or null when it is not known any more. */
  async function followJob(jobId, bar, msg, each) {
    msg.classList.remove("error");
    const cancel = document.createElement("button");
    cancel.type = "button"; cancel.className = "job-cancel"; cancel.textContent = "Cancel";
    cancel.addEventListener("click", async () => {
      cancel.disabled = true;
      const r = await api("POST", `/api/jobs/${encodeURIComponent(jobId)}/cancel`);
      if (!r.ok) { cancel.disabled = false; status(`The job could not be cancelled (HTTP ${r.status}).`, true); }
    });
    msg.after(cancel);
    try {
      for (;;) {
        const r = await api("GET", `/api/jobs/${encodeURIComponent(jobId)}`);
        if (!r.ok) { msg.textContent = `The job is not known any more (HTTP ${r.status}).`; msg.classList.add("error"); return null; }
        const j = r.data;
        bar.value = j.progress;
        const why = j.error_message || (j.error || "").split("\n")[0];
        msg.textContent = j.status === "failed" ? `failed: ${why}` : j.status === "cancelled" ? "cancelled"
          : j.status === "interrupted" ? `interrupted: ${why}` : `${Math.round(100 * j.progress)} % ${j.message || j.status}`;
        if (each) await each(j);
        if (["failed", "cancelled", "interrupted"].includes(j.status)) { msg.classList.add("error"); return j; }
        if (j.status === "done") return j;
        await new Promise(res => setTimeout(res, 400));
      }
    } finally {
      cancel.remove();
    }
  }

  /** A refusal's detail in words (a string as it is; a 422 list as its messages), never raw JSON. */
  function detailText(detail) {
    if (typeof detail === "string") return detail;
    if (Array.isArray(detail)) return detail.map(d => (d && d.msg) || String(d)).join("; ");
    return "";
  }

  /** Workspace in SI for the previews; falls back to the thesis bounds when the API has none. */
  async function workspace() {
    const r = await api("GET", "/api/workspace");
    return r.ok && r.data ? r.data : { x_min: -0.09, x_max: 0.09, y_min: -0.07, y_max: 0.005, z_min: -0.03, z_max: 0.03 };
  }

  /**
   * The path-following / target-reaching editor (Fig. 2.7, 2.9): pick a task, edit it in mm, "Plot" previews
   * without saving (POST /api/tasks/preview), "Update" saves the picked task (PUT; disabled when none is
   * picked), "Save as new" stores the form as a new task (POST).  opts: {kind, defaults: {name, spec}, describe(geometry)}.
   */
  async function taskEditor(opts) {
    const form = document.getElementById("task-form");
    const picker = document.getElementById("task-picker");
    const svg = document.getElementById("preview");
    const info = document.getElementById("preview-info");
    const ws = await workspace();
    let current = null;  // id of the picked task, null for a new one

    function draw(geometry) {
      TaskPlot.draw(svg, geometry, ws);
      if (info) info.textContent = geometry && opts.describe ? opts.describe(geometry) : "";
    }

    async function refreshList(selectId) {
      const r = await apiAll(`/api/tasks?kind=${opts.kind}`);
      const tasks = items(r.data).filter(t => !t.kind || t.kind === opts.kind);
      picker.innerHTML = "";
      const fresh = document.createElement("option"); fresh.value = ""; fresh.textContent = "— new task —";
      picker.appendChild(fresh);
      for (const t of tasks) {
        const o = document.createElement("option"); o.value = String(t.id); o.textContent = `#${t.id} ${t.name}`;
        picker.appendChild(o);
      }
      picker.value = selectId != null && tasks.some(t => String(t.id) === String(selectId)) ? String(selectId) : "";
      return tasks;
    }

    async function pick(id) {
      begin(form);                        // another task: no stale error or status
      if (!id) {
        current = null;
        document.getElementById("update").disabled = true;   // "Update" saves this task; none is picked
        fillForm(form, opts.defaults);
        await plot();
        return;
      }
      const r = await api("GET", `/api/tasks/${id}`);
      if (!report(form, r)) return;
      current = r.data.id;
      document.getElementById("update").disabled = false;
      fillForm(form, { name: r.data.name, spec: r.data.spec });
      history.replaceState(null, "", `${location.pathname}?id=${current}`);
      if (r.data.geometry) draw(r.data.geometry); else await plot();
      status(`Task #${current} loaded.`, false);
    }

    function body() {
      begin(form);
      const { value, errors } = readForm(form);
      if (Object.keys(errors).length) { showErrors(form, errors); status("Please correct the highlighted fields.", true); return null; }
      return { kind: opts.kind, name: value.name, spec: value.spec };
    }

    async function preview(b, okText) {
      const r = await api("POST", "/api/tasks/preview", { kind: b.kind, spec: b.spec });
      if (report(form, r, okText)) draw(r.data.geometry || r.data);
    }

    async function plot() {
      const b = body();
      if (b) await preview(b, "Preview updated (not saved).");
    }

    async function save(asNew) {
      const b = body();
      if (!b) return;
      const r = asNew || current === null ? await api("POST", "/api/tasks", b) : await api("PUT", `/api/tasks/${current}`, b);
      if (!report(form, r)) return;
      current = r.data.id ?? current;
      document.getElementById("update").disabled = false;
      await refreshList(current);
      history.replaceState(null, "", `${location.pathname}?id=${current}`);
      if (r.data.geometry) draw(r.data.geometry); else await preview(b);
      status(`Task #${current} saved.`, false);
    }

    picker.addEventListener("change", () => pick(picker.value));
    document.getElementById("plot").addEventListener("click", plot);
    document.getElementById("update").addEventListener("click", () => save(false));
    const saveNew = document.getElementById("save");
    if (saveNew) saveNew.addEventListener("click", () => save(true));
    form.addEventListener("submit", e => { e.preventDefault(); plot(); });

    const wanted = query("id");
    const tasks = await refreshList(wanted);
    const first = wanted && picker.value ? picker.value : (tasks[0] ? String(tasks[0].id) : "");
    picker.value = first;
    await pick(first);
  }

  return { toSI, fromSI, formatValue, fillForm, readForm, clearErrors, showError, showErrors, detailErrors, api, apiAll,
           items, status, report, query, workspace, taskEditor, begin, clearFieldError, activeJob, followJob, detailText };
})();
