/* aclab sessions page: create a session (subject × protocol), show its absolute link with a copy button and
 * a QR code (SVG rendered by the server), its state and progress (live state from the runner when it has
 * one), and revoke it.  Uses settings.js (ACLAB) and links.js (AclabLinks); data only via textContent. */
"use strict";

(() => {
  const $ = id => document.getElementById(id);
  const A = ACLAB;
  const form = $("session-form");
  let subjects = {}, protocols = {}, current = null, shown = null;

  function option(value, text) {
    const o = document.createElement("option"); o.value = String(value); o.textContent = text; return o;
  }

  async function loadChoices() {
    const [su, pr] = await Promise.all([A.apiAll("/api/subjects"), A.apiAll("/api/protocols")]);
    if (!A.report(form, su) || !A.report(form, pr)) return;
    subjects = Object.fromEntries(A.items(su.data).map(s => [s.id, s]));
    protocols = Object.fromEntries(A.items(pr.data).map(p => [p.id, p]));
    const sSel = $("subject"), pSel = $("protocol");
    sSel.textContent = ""; pSel.textContent = "";
    sSel.appendChild(option("", "— pick a subject —"));
    for (const s of Object.values(subjects)) sSel.appendChild(option(s.id, s.code));
    for (const p of Object.values(protocols)) pSel.appendChild(option(p.id, `${p.name} (${p.task_ids.length} tasks)`));
  }

  /** State and progress of a session: the runner's live view when it has one, else the stored row. */
  function describe(s, live) {
    const n = (protocols[s.protocol_id] || { task_ids: [] }).task_ids.length;
    if (live) {                          // one count over the session, as the subject's page and the console
      const p = live.progress || {}, total = p.total ?? n;
      return { state: live.state, progress: live.state === "completed" ? `all ${total} tasks done`
               : `task ${Math.min((p.index ?? 0) + 1, total)} of ${total}, ${live.completed} done` };
    }
    const done = (s.position && (s.position.completed || []).length) || 0;
    return { state: s.status, progress: `${done} of ${n} tasks done` };
  }

  function showLink(s, live) {
    current = s;
    const panel = $("link-panel");
    panel.hidden = false;
    $("link-id").textContent = s.id;
    const key = `${s.id} ${s.url}`;
    if (shown !== key) {                 // rebuilt only when it changes (the list refreshes every 3 s)
      shown = key;
      AclabLinks.linkCell($("link-url"), s);
      const qr = $("link-qr");
      qr.hidden = !s.url;
      $("link-warning").hidden = !s.url_loopback;       // no other device can open a loopback link
      if (s.url) $("link-host").textContent = new URL(s.url).host;
      if (s.url) qr.src = `/api/sessions/${s.id}/qr.svg`; else qr.removeAttribute("src");
    }
    const d = describe(s, live);
    $("link-state").textContent = d.state;
    $("link-progress").textContent = d.progress;
    $("link-console").href = `/ui/console?session=${s.id}`;
    $("revoke").disabled = s.status === "revoked";
    document.querySelectorAll("#sessions tbody tr").forEach(tr => tr.classList.toggle("selected", tr.dataset.id === String(s.id)));
  }

  async function load(selectId) {
    const [all, live] = await Promise.all([A.apiAll("/api/sessions"), A.apiAll("/api/runner/sessions")]);
    if (!A.report(form, all)) return;
    const byId = Object.fromEntries((live.ok ? live.data : []).map(l => [l.session_id, l]));
    const tbody = document.querySelector("#sessions tbody");
    tbody.textContent = "";
    for (const s of A.items(all.data).slice().reverse()) {
      const tr = document.createElement("tr");
      tr.dataset.id = s.id;
      const d = describe(s, byId[s.id]);
      const subj = subjects[s.subject_id], proto = protocols[s.protocol_id];
      for (const v of [s.id, subj ? subj.code : `#${s.subject_id}`, proto ? proto.name : `#${s.protocol_id}`,
                       d.state, d.progress]) {
        const td = document.createElement("td"); td.textContent = v; tr.appendChild(td);
      }
      const td = document.createElement("td"); AclabLinks.linkCell(td, s); tr.appendChild(td);
      tr.addEventListener("click", ev => { if (!ev.target.closest("a, button")) showLink(s, byId[s.id]); });
      tbody.appendChild(tr);
      if (selectId === s.id) showLink(s, byId[s.id]);
    }
  }

  async function create(ev) {
    ev.preventDefault();
    A.begin(form);
    const body = { subject_id: $("subject").value ? Number($("subject").value) : null,
                   protocol_id: $("protocol").value ? Number($("protocol").value) : null };
    if (body.subject_id === null) { A.showError(form, "subject_id", "pick a subject (create one on the Subjects page)"); return; }
    if (body.protocol_id === null) { A.showError(form, "protocol_id", "pick a protocol"); return; }
    const r = await A.api("POST", "/api/sessions", body);
    if (!A.report(form, r, `Session ${r.data && r.data.id} created: give the subject its link.`)) return;
    await load(r.data.id);
  }

  async function revoke() {
    if (!current || !confirm(`Revoke the link of session ${current.id}? The subject's page stops working.`)) return;
    A.begin(form);
    const r = await A.api("POST", `/api/sessions/${current.id}/revoke`);
    if (A.report(form, r, `Session ${current.id} revoked: its link no longer opens.`)) await load(current.id);
  }

  for (const id of ["subject", "protocol"]) $(id).addEventListener("change", () => A.clearErrors(form));
  form.addEventListener("submit", create);
  $("revoke").addEventListener("click", revoke);
  document.addEventListener("DOMContentLoaded", async () => {
    await loadChoices();
    const wanted = Number(A.query("session")) || null;
    await load(wanted);
    setInterval(() => load(current ? current.id : null), 3000);
  });
})();
