/* aclab task preview — hand-written SVG drawing of a task geometry inside the workspace rectangle.
 *
 * TaskPlot.draw(svg, geometry, workspace): geometry is device/tasks task_geometry_dict (SI, m), the
 * workspace is GET /api/workspace (m).  The drawing is in millimetres (viewBox units = mm, y up).
 * Path tasks (Fig. 2.7): tube band and edges (±r), path, obstacles, start (green) and end (red).
 * Target tasks (Fig. 2.9): centre (blue), targets (red), helpful walls (solid green) and not-helpful walls
 * (dashed orange), with their forbidden half-planes shaded (clipped to the workspace).
 */
"use strict";

const TaskPlot = (() => {
  const NS = "http://www.w3.org/2000/svg";
  const MM = 1e3;

  function node(tag, attrs, parent) {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (parent) parent.appendChild(e);
    return e;
  }

  const X = p => p[0] * MM;
  const Y = p => -p[1] * MM;               // SVG y grows downwards
  const pts = list => list.map(p => `${X(p).toFixed(3)},${Y(p).toFixed(3)}`).join(" ");
  const line = { "vector-effect": "non-scaling-stroke", fill: "none" };

  function frame(svg, ws) {
    const pad = 8, x0 = ws.x_min * MM, y0 = -ws.y_max * MM;
    const w = (ws.x_max - ws.x_min) * MM, h = (ws.y_max - ws.y_min) * MM;
    svg.setAttribute("viewBox", `${x0 - pad} ${y0 - pad} ${w + 2 * pad} ${h + 2 * pad}`);
    svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
    const defs = node("defs", {}, svg);
    const clip = node("clipPath", { id: "ws-clip" }, defs);
    node("rect", { x: x0, y: y0, width: w, height: h }, clip);
    node("rect", { x: x0, y: y0, width: w, height: h, fill: "#fbfcfe", stroke: "#456", "stroke-width": 1.5,
                   class: "workspace", "vector-effect": "non-scaling-stroke" }, svg);
    const grid = node("g", { class: "grid", stroke: "#e3e8ee", "stroke-width": 0.5 }, svg);
    const labels = node("g", { class: "ticks", "font-size": 3, fill: "#789", "font-family": "sans-serif" }, svg);
    for (let x = Math.ceil(ws.x_min * 100) * 10; x <= ws.x_max * MM + 1e-9; x += 10) {
      node("line", { x1: x, y1: y0, x2: x, y2: y0 + h, "vector-effect": "non-scaling-stroke" }, grid);
      if (Math.round(x) % 30 === 0) node("text", { x: x, y: y0 + h + 4, "text-anchor": "middle" }, labels).textContent = `${Math.round(x)}`;
    }
    for (let y = Math.ceil(ws.y_min * 100) * 10; y <= ws.y_max * MM + 1e-9; y += 10) {
      node("line", { x1: x0, y1: -y, x2: x0 + w, y2: -y, "vector-effect": "non-scaling-stroke" }, grid);
      node("text", { x: x0 - 1.5, y: -y + 1, "text-anchor": "end" }, labels).textContent = `${Math.round(y)}`;
    }
    node("text", { x: x0 + w, y: y0 - 2, "text-anchor": "end", "font-size": 3, fill: "#789" }, svg)
      .textContent = "mm (x right, y up)";
  }

  /** Offset a dense polyline by ±r along its normals (central differences). */
  function offset(path, r) {
    const left = [], right = [];
    for (let i = 0; i < path.length; i++) {
      const a = path[Math.max(0, i - 1)], b = path[Math.min(path.length - 1, i + 1)];
      const tx = b[0] - a[0], ty = b[1] - a[1], n = Math.hypot(tx, ty) || 1;
      const nx = -ty / n, ny = tx / n;
      left.push([path[i][0] + r * nx, path[i][1] + r * ny]);
      right.push([path[i][0] - r * nx, path[i][1] - r * ny]);
    }
    return [left, right];
  }

  function drawPath(svg, g) {
    const [left, right] = offset(g.path, g.tube_radius);
    const layer = node("g", { "clip-path": "url(#ws-clip)" }, svg);
    node("polygon", { points: pts(left.concat(right.slice().reverse())), fill: "#cfe3ff", opacity: 0.7,
                      class: "tube" }, layer);
    for (const edge of [left, right])
      node("polyline", { points: pts(edge), stroke: "#5b8fd6", "stroke-width": 1, "stroke-dasharray": "4 3",
                         class: "tube-edge", ...line }, layer);
    node("polyline", { points: pts(g.path), stroke: "#1a55b0", "stroke-width": 2, class: "path", ...line }, layer);
    for (const c of g.obstacles)
      node("circle", { cx: X(c), cy: Y(c), r: g.obstacle_radius * MM, fill: "#ffdede", stroke: "#c62828",
                       "stroke-width": 1.5, class: "obstacle", "vector-effect": "non-scaling-stroke" }, layer);
    for (const c of g.control_points.slice(1, -1))
      node("circle", { cx: X(c), cy: Y(c), r: 0.6, fill: "#2e7d32", opacity: 0.6, class: "control-point" }, layer);
    for (const [p, cls, colour, text] of [[g.start, "start", "#2e7d32", "Start"], [g.end, "end", "#c62828", "End"]]) {
      node("circle", { cx: X(p), cy: Y(p), r: 1.6, fill: colour, class: cls }, svg);
      node("text", { x: X(p), y: Y(p) - 2.8, "font-size": 3.2, "text-anchor": "middle", fill: colour,
                     "font-family": "sans-serif" }, svg).textContent = text;
    }
  }

  function drawTarget(svg, g) {
    const shade = node("g", { "clip-path": "url(#ws-clip)", class: "forbidden-regions" }, svg);
    const far = 0.4;  // m: the half-plane drawn as a long band, clipped to the workspace
    for (const w of g.walls) {
      const n = w.normal, a = w.a, b = w.b;
      const a2 = [a[0] + far * n[0], a[1] + far * n[1]], b2 = [b[0] + far * n[0], b[1] + far * n[1]];
      node("polygon", { points: pts([a, b, b2, a2]), fill: w.helpful ? "#43a047" : "#fb8c00", opacity: 0.12,
                        class: "forbidden " + (w.helpful ? "helpful" : "not-helpful") }, shade);
    }
    for (const w of g.walls)
      node("line", { x1: X(w.a), y1: Y(w.a), x2: X(w.b), y2: Y(w.b), stroke: w.helpful ? "#2e7d32" : "#ef6c00",
                     "stroke-width": 2.5, "stroke-dasharray": w.helpful ? "" : "6 4",
                     class: "wall " + (w.helpful ? "helpful" : "not-helpful"), ...line }, svg);
    node("circle", { cx: X(g.centre), cy: Y(g.centre), r: g.radius * MM, stroke: "#9aa", "stroke-width": 0.8,
                     "stroke-dasharray": "2 3", class: "dispersion", ...line }, svg);
    g.targets.forEach((t, k) => {
      node("circle", { cx: X(t), cy: Y(t), r: 1.4, fill: "#d32f2f", class: "target" }, svg);
      node("text", { x: X(t) + 2, y: Y(t) - 2, "font-size": 3, fill: "#933", "font-family": "sans-serif" }, svg)
        .textContent = String(k + 1);
    });
    node("circle", { cx: X(g.centre), cy: Y(g.centre), r: 1.6, fill: "#1565c0", class: "centre" }, svg);
  }

  function draw(svg, geometry, workspace) {
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    frame(svg, workspace);
    if (!geometry) return;
    if (geometry.kind === "path") drawPath(svg, geometry);
    else if (geometry.kind === "target") drawTarget(svg, geometry);
  }

  return { draw };
})();
