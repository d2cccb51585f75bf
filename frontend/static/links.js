/* aclab: absolute subject links with a copy button (sessions page and console); hand-written, no CDN. */
"use strict";

const AclabLinks = (() => {
  /** Copy `text` to the clipboard (Clipboard API; execCommand in an insecure context). */
  async function copy(text) {
    try { await navigator.clipboard.writeText(text); return true; }
    catch (e) {
      const ta = document.createElement("textarea");
      ta.value = text; ta.setAttribute("readonly", ""); ta.style.position = "fixed"; ta.style.opacity = "0";
      document.body.appendChild(ta); ta.select();
      const ok = document.execCommand("copy");
      ta.remove();
      return ok;
    }
  }

  /** A button that copies `text`; it records what it copied in data-copied and says "Copied". */
  function copyButton(text, label) {
    const b = document.createElement("button");
    b.type = "button"; b.className = "copy"; b.textContent = label || "Copy link";
    b.title = text;
    b.addEventListener("click", async () => {
      const ok = await copy(text);
      b.dataset.copied = ok ? text : "";
      b.textContent = ok ? "Copied" : "Copy failed";
      setTimeout(() => { b.textContent = label || "Copy link"; }, 2000);
    });
    return b;
  }

  /** The absolute URL of a session (the API's `url`, else this page's origin + `link`). */
  function absolute(session) {
    if (session.url) return session.url;
    return session.link ? location.origin + session.link : null;
  }

  /** A cell's content: the full URL as a link (opens a new tab) and its copy button; "—" once revoked. */
  function linkCell(td, session) {
    td.textContent = "";
    const url = absolute(session);
    if (!url) { td.textContent = "— (revoked)"; return; }
    const a = document.createElement("a");
    a.href = url; a.target = "_blank"; a.rel = "noopener"; a.className = "subject-url"; a.textContent = url;
    td.append(a, copyButton(url));
  }

  return { copy, copyButton, absolute, linkCell };
})();
