/* aclab: the one header of every operator page (start page included).
 * Fills <nav id="nav"> with a link to every page (the current one marked), the signed-in state from
 * GET /api/auth/me and a sign-out button (POST /api/auth/logout, then the sign-in page).
 * Included once per page as <script src="/static/header.js"></script>; hand-written, no CDN. */
"use strict";

(() => {
  const PAGES = [
    ["/", "Home"], ["/ui/workspace", "Workspace"], ["/ui/path", "Path"], ["/ui/target", "Target"],
    ["/ui/tasks", "Tasks"], ["/ui/subjects", "Subjects"], ["/ui/sessions", "Sessions"],
    ["/ui/console", "Console"], ["/ui/trials", "Trials"], ["/ui/analysis", "Analysis"], ["/ui/sweeps", "Sweeps"],
    ["/demo", "Demo"],
    ["/docs", "API docs"],
  ];
  // pages reached from another one (the trial page from the trials list) mark their parent
  const PARENT = { "/ui/trial": "/ui/trials" };

  function link(href, label, current) {
    const a = document.createElement("a");
    a.href = href; a.textContent = label;
    if (current) { a.className = "current"; a.setAttribute("aria-current", "page"); }
    return a;
  }

  async function signedIn() {
    try {
      const r = await fetch("/api/auth/me", { credentials: "same-origin" });
      if (!r.ok) return null;
      return await r.json();
    } catch (e) { return null; }
  }

  async function signOut() {
    await fetch("/api/auth/logout", { method: "POST", credentials: "same-origin" });
    location.href = "/login?next=" + encodeURIComponent(location.pathname + location.search);
  }

  async function render() {
    const nav = document.getElementById("nav");
    if (!nav) return;
    nav.textContent = "";
    nav.classList.add("site-nav");
    const here = PARENT[location.pathname] || location.pathname;
    const links = document.createElement("span");
    links.className = "nav-links";
    for (const [href, label] of PAGES) links.appendChild(link(href, label, here === href));
    nav.appendChild(links);
    const who = document.createElement("span");
    who.className = "nav-user"; who.id = "nav-user";
    nav.appendChild(who);
    const me = await signedIn();
    if (me && me.role === "operator") {
      const label = document.createElement("span");
      label.id = "signed-in"; label.textContent = "Signed in as operator";
      const out = document.createElement("button");
      out.type = "button"; out.id = "sign-out"; out.textContent = "Sign out";
      out.addEventListener("click", signOut);
      who.append(label, out);
    } else {
      const label = document.createElement("span");
      label.id = "signed-out"; label.textContent = "Not signed in";
      who.append(label, link("/login?next=" + encodeURIComponent(location.pathname), "Sign in", false));
      who.lastChild.id = "nav-sign-in";
    }
    nav.dataset.ready = "1";
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", render);
  else render();
})();
