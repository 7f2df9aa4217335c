// graylitho view: 2-D maps, a 3-D relief, a profile tool and the render's facts, from the data
// embedded in the page (no network). Lengths are µm; x right, y up, origin at the lower-left.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const api = { ready: false, profile: null };
  window.graylitho = api;
  let D = null, maps = {}, current = "design", surface = "design";
  let view = null, tool = "pan", drag = null, line = null, gl3 = null;

  function colour(t) {  // 0..1 -> [r, g, b] through viridis' five stops
    t = Math.min(1, Math.max(0, t)) * (STOPS.length - 1);
    const i = Math.min(STOPS.length - 2, Math.floor(t)), f = t - i;
    return STOPS[i].map((a, k) => Math.round(a * (1 - f) + STOPS[i + 1][k] * f));
  }
  function diverging(t) {  // -1..1 -> blue, white, red
    t = Math.min(1, Math.max(-1, t));
    const w = 1 - Math.abs(t);
    return t < 0 ? [Math.round(255 * w), Math.round(255 * w), 255]
                 : [255, Math.round(255 * w), Math.round(255 * w)];
  }
  async function inflate(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }
  async function decode(a) {  // rows of deltas, mod 2^bits, then value = q * scale + offset
    const bytes = await inflate(a.data);
    const q = a.bits === 16 ? new Uint16Array(bytes.buffer) : bytes;
    const mask = a.bits === 16 ? 0xffff : 0xff, out = new Float32Array(a.rows * a.cols);
    for (let r = 0; r < a.rows; r++) {
      let acc = 0;
      for (let c = 0, i = r * a.cols; c < a.cols; c++, i++) {
        acc = (acc + q[i]) & mask;
        out[i] = acc * a.scale + a.offset;
      }
    }
    return out;
  }

  // ---- 2-D maps -------------------------------------------------------------------------
  const M = { left: 64, right: 12, top: 10, bottom: 40 };
  function plotBox(canvas) {
    return { x: M.left, y: M.top, w: canvas.width - M.left - M.right,
             h: canvas.height - M.top - M.bottom };
  }
  function fitView() {
    const b = plotBox($("map"));
    const k = Math.min(b.w / D.width, b.h / D.height);
    view = { cx: D.width / 2, cy: D.height / 2, k: k };
  }
  function toScreen(x, y) {
    const b = plotBox($("map"));
    return [b.x + b.w / 2 + (x - view.cx) * view.k, b.y + b.h / 2 - (y - view.cy) * view.k];
  }
  function toDesign(sx, sy) {
    const b = plotBox($("map"));
    return [view.cx + (sx - b.x - b.w / 2) / view.k, view.cy - (sy - b.y - b.h / 2) / view.k];
  }
  function sample(name, x, y) {  // the value of the map pixel under (x, y), or NaN off it
    const m = maps[name];
    if (!m) return NaN;
    const c = Math.floor(x / (D.pixel * m.stride)), r = Math.floor((D.height - y) / (D.pixel * m.stride));
    if (c < 0 || r < 0 || c >= m.cols || r >= m.rows) return NaN;
    return m.values[r * m.cols + c];
  }
  function range(name) {
    if (name === "gray") return D.gray_range;  // the mask's own levels, not 0..g_max
    if (name === "error") return [-D.error_span, D.error_span];
    return [0, D.shown_top];  // the depths shown, not max_depth: a shallow relief spans the map
  }
  function paint(name) {  // an off-screen canvas of the map at its own resolution
    const m = maps[name];
    if (m.image) return m.image;
    const off = document.createElement("canvas");
    off.width = m.cols; off.height = m.rows;
    const ctx = off.getContext("2d"), img = ctx.createImageData(m.cols, m.rows);
    const [lo, hi] = range(name), lut = [];
    for (let i = 0; i < 1024; i++) {
      const t = i / 1023;
      lut.push(name === "gray" ? [255 * t, 255 * t, 255 * t]
               : name === "error" ? diverging(2 * t - 1) : colour(t));
    }
    for (let i = 0; i < m.values.length; i++) {
      const t = (m.values[i] - lo) / (hi - lo || 1);
      const rgb = lut[Math.max(0, Math.min(1023, Math.round(t * 1023)))];
      img.data[4 * i] = rgb[0]; img.data[4 * i + 1] = rgb[1]; img.data[4 * i + 2] = rgb[2];
      img.data[4 * i + 3] = 255;
    }
    ctx.putImageData(img, 0, 0);
    m.image = off;
    return off;
  }
  function niceStep(span) {
    const e = Math.pow(10, Math.floor(Math.log10(span / 5)));
    for (const m of [1, 2, 5, 10]) if (span / (m * e) <= 8) return m * e;
    return 10 * e;
  }
  function fmt(v, step) {
    const d = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
    return v.toFixed(Math.min(d, 6));
  }
  function drawMap() {
    const canvas = $("map"), ctx = canvas.getContext("2d"), b = plotBox(canvas);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#202020"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    const m = maps[current];
    ctx.save();
    ctx.beginPath(); ctx.rect(b.x, b.y, b.w, b.h); ctx.clip();
    ctx.fillStyle = "#111"; ctx.fillRect(b.x, b.y, b.w, b.h);
    ctx.imageSmoothingEnabled = false;
    const [x0, y0] = toScreen(0, D.height);
    ctx.drawImage(paint(current), x0, y0, m.cols * m.stride * D.pixel * view.k,
                  m.rows * m.stride * D.pixel * view.k);
    if ($("grid").checked) {
      ctx.strokeStyle = "#ff4040"; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]);
      for (const f of D.fields) {
        const [a, bb] = toScreen(f[0], f[3]), [c, d] = toScreen(f[2], f[1]);
        ctx.strokeRect(a, bb, c - a, d - bb);
      }
      ctx.setLineDash([]);
    }
    if (line) {
      const [a, bb] = toScreen(line[0], line[1]), [c, d] = toScreen(line[2], line[3]);
      ctx.strokeStyle = "#ffffff"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(a, bb); ctx.lineTo(c, d); ctx.stroke();
    }
    ctx.restore();
    // µm axes along the bottom (x) and the left (y).
    ctx.fillStyle = "#ddd"; ctx.strokeStyle = "#ddd"; ctx.font = "12px sans-serif";
    const [xa, ya] = toDesign(b.x, b.y + b.h), [xb, yb] = toDesign(b.x + b.w, b.y);
    const sx = niceStep(xb - xa), sy = niceStep(yb - ya);
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (let v = Math.ceil(xa / sx) * sx; v <= xb; v += sx) {
      const [px] = toScreen(v, 0);
      ctx.fillRect(px, b.y + b.h, 1, 5); ctx.fillText(fmt(v, sx), px, b.y + b.h + 7);
    }
    ctx.fillText("x (µm)", b.x + b.w / 2, b.y + b.h + 22);
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (let v = Math.ceil(ya / sy) * sy; v <= yb; v += sy) {
      const [, py] = toScreen(0, v);
      ctx.fillRect(b.x - 5, py, 5, 1); ctx.fillText(fmt(v, sy), b.x - 7, py);
    }
    ctx.save(); ctx.translate(12, b.y + b.h / 2); ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center"; ctx.fillText("y (µm)", 0, 0); ctx.restore();
    drawBar();
  }
  function drawBar() {
    const canvas = $("bar"), ctx = canvas.getContext("2d");
    const [lo, hi] = range(current), w = canvas.width - 120;
    ctx.fillStyle = "#202020"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    for (let i = 0; i < w; i++) {
      const t = i / (w - 1);
      const rgb = current === "gray" ? [255 * t, 255 * t, 255 * t]
                : current === "error" ? diverging(2 * t - 1) : colour(t);
      ctx.fillStyle = `rgb(${rgb[0]},${rgb[1]},${rgb[2]})`; ctx.fillRect(60 + i, 4, 1, 14);
    }
    ctx.fillStyle = "#ddd"; ctx.font = "12px sans-serif"; ctx.textBaseline = "top";
    ctx.textAlign = "left"; ctx.fillText(MAPS[current].unit, 60 + w + 6, 4);
    ctx.textAlign = "center";
    for (const v of [lo, (lo + hi) / 2, hi]) {
      ctx.fillText(+v.toPrecision(3) + "", 60 + (v - lo) / (hi - lo || 1) * (w - 1), 22);
    }
    if (current !== "gray" && current !== "error" && D.reach) {  // the calibration's reach
      ctx.fillStyle = "#ff6060";
      if (D.reach < hi) {
        const x = 60 + (D.reach - lo) / (hi - lo) * (w - 1);
        ctx.fillRect(x - 1, 0, 2, 20); ctx.fillText("reach " + D.reach.toPrecision(3), x, 36);
      } else {
        ctx.textAlign = "right";
        ctx.fillText(`calibration reach ${D.reach.toPrecision(3)} µm (beyond the bar)`, 60 + w, 36);
      }
    }
  }
  const MAPS = {
    design: { label: "design depth", unit: "µm" }, gray: { label: "mask gray", unit: "level" },
    predicted: { label: "predicted depth", unit: "µm" }, error: { label: "error (predicted − design)", unit: "µm" },
  };
  function readout(x, y) {  // the pixel whose sample is under (x, y)
    const s = Object.values(maps)[0].stride;
    const c = s * Math.floor(x / (D.pixel * s)), r = s * Math.floor((D.height - y) / (D.pixel * s));
    const out = { x: (c + 0.5) * D.pixel, y: D.height - (r + 0.5) * D.pixel, row: r, col: c };
    for (const name of ["design", "gray", "predicted", "error"]) out[name] = sample(name, x, y);
    return out;
  }
  function showReadout(x, y) {
    const v = readout(x, y), f = (a, d) => (isNaN(a) ? "–" : a.toFixed(d));
    if (v.col < 0 || v.row < 0 || v.col >= D.cols || v.row >= D.rows) return;
    $("ro-x").textContent = f(v.x, 3); $("ro-y").textContent = f(v.y, 3);
    $("ro-design").textContent = f(v.design, 4); $("ro-gray").textContent = f(v.gray, 0);
    $("ro-predicted").textContent = f(v.predicted, 4); $("ro-error").textContent = f(v.error, 4);
  }
  function setupMap() {
    const canvas = $("map");
    canvas.addEventListener("mousedown", (e) => {
      const [x, y] = toDesign(e.offsetX, e.offsetY);
      drag = { sx: e.offsetX, sy: e.offsetY, cx: view.cx, cy: view.cy, x: x, y: y };
      if (tool === "profile") line = [x, y, x, y];
    });
    window.addEventListener("mouseup", () => {
      if (drag && tool === "profile" && line) drawProfile();
      drag = null;
    });
    canvas.addEventListener("mousemove", (e) => {
      const [x, y] = toDesign(e.offsetX, e.offsetY);
      showReadout(x, y);
      if (!drag) return;
      if (tool === "pan") {
        view.cx = drag.cx - (e.offsetX - drag.sx) / view.k;
        view.cy = drag.cy + (e.offsetY - drag.sy) / view.k;
      } else {
        line[2] = x; line[3] = y;
      }
      drawMap();
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      const [x, y] = toDesign(e.offsetX, e.offsetY), f = Math.exp(-e.deltaY * 0.0015);
      view.k = Math.min(Math.max(view.k * f, 1e-3), 64 / D.pixel);
      const [x2, y2] = toDesign(e.offsetX, e.offsetY);
      view.cx += x - x2; view.cy += y - y2;
      drawMap();
    }, { passive: false });
    for (const name of Object.keys(MAPS)) {
      const button = $("show-" + name);
      if (!maps[name]) { button.disabled = true; continue; }
      button.onclick = () => { current = name; drawMap(); };
    }
    $("grid").onchange = drawMap;
    $("grid").disabled = D.fields.length === 0;
    $("grid").checked = D.fields.length > 0;
    $("tool-pan").onchange = () => { tool = "pan"; };
    $("tool-profile").onchange = () => { tool = "profile"; };
    $("fit").onclick = () => { fitView(); drawMap(); };
  }

  // ---- profile ------------------------------------------------------------------------
  function drawProfile() {
    const [x0, y0, x1, y1] = line, length = Math.hypot(x1 - x0, y1 - y0);
    const n = Math.max(2, Math.ceil(length / (D.pixel / 2)) + 1);
    const p = { line: line.slice(), u: [], x: [], y: [], design: [], predicted: [] };
    for (let i = 0; i < n; i++) {
      const t = i / (n - 1), x = x0 + t * (x1 - x0), y = y0 + t * (y1 - y0);
      p.u.push(t * length); p.x.push(x); p.y.push(y);
      p.design.push(sample("design", x, y)); p.predicted.push(sample("predicted", x, y));
    }
    const scan = D.scan, on = scan && scan.line.every((v, i) => Math.abs(v - line[i]) < 1e-6);
    if (on) { p.scan_u = scan.u; p.measured = scan.depth; }
    api.profile = p;
    const canvas = $("profile"), ctx = canvas.getContext("2d");
    const L = 64, R = 12, T = 24, B = 36, w = canvas.width - L - R, h = canvas.height - T - B;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    // The axes span the line and the design's depths, and a scan's points where they reach
    // beyond them (a scan longer than the line, a spike deeper than the design).
    const reach = (a, lo, hi) => (a || []).reduce(([l, h], v) => isFinite(v)
      ? [Math.min(l, v), Math.max(h, v)] : [l, h], [lo, hi]);  // no spread: scans are long
    const [u0, u1] = reach(on ? scan.u : null, 0, length || 1);
    const [d0, d1] = reach(on ? scan.depth : null, 0, D.depth_top || 1);
    const span = u1 - u0 || 1, top = d1 - d0 || 1;
    const X = (u) => L + (u - u0) / span * w, Y = (d) => T + (d - d0) / top * h;  // depth down
    const clipToAxes = () => { ctx.beginPath(); ctx.rect(L, T, w, h); ctx.clip(); };
    ctx.strokeStyle = "#000"; ctx.strokeRect(L, T, w, h);
    ctx.fillStyle = "#000"; ctx.font = "12px sans-serif";
    const su = niceStep(span), sd = niceStep(top);
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (let v = Math.ceil(u0 / su - 1e-9) * su; v <= u1 + 1e-9; v += su) { ctx.fillRect(X(v), T + h, 1, 5); ctx.fillText(fmt(v, su), X(v), T + h + 7); }
    ctx.fillText("distance along the line (µm)", L + w / 2, T + h + 20);
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (let v = Math.ceil(d0 / sd - 1e-9) * sd; v <= d1 + 1e-9; v += sd) { ctx.fillRect(L - 5, Y(v), 5, 1); ctx.fillText(fmt(v, sd), L - 7, Y(v)); }
    ctx.save(); ctx.translate(12, T + h / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = "center";
    ctx.fillText("depth (µm)", 0, 0); ctx.restore();
    const curves = [["design", "#2060d0", 3], ["predicted", "#e07020", 1.5]]
      .filter(([k]) => p[k].some((v) => !isNaN(v)));
    if (on) curves.push(["measured (" + scan.name + ")", "#20a040", 2]);
    let lx = L + 8;
    ctx.textAlign = "left"; ctx.textBaseline = "middle";
    for (const [k, c, lw] of curves) {
      ctx.strokeStyle = c; ctx.lineWidth = lw; ctx.beginPath();
      if (!p[k]) {  // drawn as points above: only its legend here
        ctx.beginPath(); ctx.moveTo(lx, 12); ctx.lineTo(lx + 24, 12); ctx.stroke();
        ctx.fillStyle = "#000"; ctx.fillText(k, lx + 28, 12); lx += 28 + ctx.measureText(k).width + 16;
        continue;
      }
      ctx.save(); clipToAxes(); ctx.beginPath();
      let on = false;
      for (let i = 0; i < n; i++) {
        if (isNaN(p[k][i])) { on = false; continue; }
        if (on) ctx.lineTo(X(p.u[i]), Y(p[k][i])); else ctx.moveTo(X(p.u[i]), Y(p[k][i]));
        on = true;
      }
      ctx.stroke(); ctx.restore();
      ctx.beginPath(); ctx.moveTo(lx, 12); ctx.lineTo(lx + 24, 12); ctx.stroke();
      ctx.fillStyle = "#000"; ctx.fillText(k, lx + 28, 12); lx += 28 + ctx.measureText(k).width + 16;
    }
    if (on) {  // the measured profile, at its own points, over the curves, inside the axes
      ctx.save(); clipToAxes();
      ctx.fillStyle = "#20a040";
      for (let i = 0; i < scan.u.length; i++) ctx.fillRect(X(scan.u[i]) - 1, Y(scan.depth[i]) - 1, 3, 3);
      ctx.restore();
      ctx.fillStyle = "#000";
    }
    ctx.lineWidth = 1;
    ctx.fillText(`from (${x0.toFixed(1)}, ${y0.toFixed(1)}) to (${x1.toFixed(1)}, ${y1.toFixed(1)}) µm`, lx, 12);
  }

  // ---- 3-D relief (WebGL2) ------------------------------------------------------------
  const VS = `#version 300 es
    in vec3 p; in vec2 g; uniform mat4 mvp; uniform float ex; uniform float top;
    out float t; out vec3 n;
    void main() { t = p.z / max(top, 1e-9); n = normalize(vec3(-g.x * ex, -g.y * ex, 1.0));
      gl_Position = mvp * vec4(p.xy, p.z * ex, 1.0); }`;
  const FS = `#version 300 es
    precision highp float; in float t; in vec3 n; out vec4 o;
    vec3 cm(float x) { x = clamp(x, 0.0, 1.0) * 4.0;
      vec3 s0 = vec3(68, 1, 84), s1 = vec3(59, 82, 139), s2 = vec3(33, 145, 140),
           s3 = vec3(94, 201, 98), s4 = vec3(253, 231, 37);
      vec3 c = x < 1.0 ? mix(s0, s1, x) : x < 2.0 ? mix(s1, s2, x - 1.0)
             : x < 3.0 ? mix(s2, s3, x - 2.0) : mix(s3, s4, x - 3.0);
      return c / 255.0; }
    void main() { float l = 0.35 + 0.65 * max(dot(normalize(n), normalize(vec3(0.4, -0.5, 0.8))), 0.0);
      o = vec4(cm(t) * l, 1.0); }`;
  function shader(gl, kind, src) {
    const s = gl.createShader(kind);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  function mul(a, b) {  // column-major 4x4
    const o = new Float32Array(16);
    for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + j] * b[i * 4 + k];
      o[i * 4 + j] = s;
    }
    return o;
  }
  function perspective(fov, aspect, near, far) {
    const f = 1 / Math.tan(fov / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1,
                             0, 0, 2 * far * near * nf, 0]);
  }
  function lookAt(eye, at, up) {
    const sub = (a, b) => a.map((v, i) => v - b[i]);
    const norm = (a) => { const l = Math.hypot(...a); return a.map((v) => v / l); };
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const z = norm(sub(eye, at)), x = norm(cross(up, z)), y = cross(z, x);
    return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
                             -dot(x, eye), -dot(y, eye), -dot(z, eye), 1]);
  }
  function mesh(name) {  // a decimated grid of the surface: heights above the deepest point
    const m = maps[name], step = Math.max(1, Math.ceil(Math.max(m.rows, m.cols) / D.mesh_side));
    const rr = [], cc = [];
    for (let r = 0; r < m.rows; r += step) rr.push(r);
    for (let c = 0; c < m.cols; c += step) cc.push(c);
    const nr = rr.length, nc = cc.length, s = D.pixel * m.stride;
    const pos = new Float32Array(nr * nc * 3), grad = new Float32Array(nr * nc * 2);
    const z = (i, j) => {
      const d = m.values[rr[i] * m.cols + cc[j]];
      return D.polarity === "resist" ? D.max_depth - d : d;
    };
    for (let i = 0; i < nr; i++) for (let j = 0; j < nc; j++) {
      const k = i * nc + j;
      // The centre of the design pixel each sample was taken at.
      pos[3 * k] = (cc[j] * m.stride + 0.5) * D.pixel;
      pos[3 * k + 1] = D.height - (rr[i] * m.stride + 0.5) * D.pixel;
      pos[3 * k + 2] = Math.max(0, z(i, j));
      const jl = Math.max(0, j - 1), jr = Math.min(nc - 1, j + 1);
      const iu = Math.max(0, i - 1), id = Math.min(nr - 1, i + 1);
      grad[2 * k] = (z(i, jr) - z(i, jl)) / (((cc[jr] - cc[jl]) * s) || 1);
      grad[2 * k + 1] = (z(iu, j) - z(id, j)) / (((rr[id] - rr[iu]) * s) || 1);
    }
    const index = new Uint32Array((nr - 1) * (nc - 1) * 6);
    let n = 0;
    for (let i = 0; i < nr - 1; i++) for (let j = 0; j < nc - 1; j++) {
      const a = i * nc + j, b = a + 1, c = a + nc, d = c + 1;
      index.set([a, c, b, b, c, d], n); n += 6;
    }
    return { pos, grad, index, nr, nc };
  }
  function setup3d() {
    const canvas = $("relief"), gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true, antialias: true });
    if (!gl) { $("relief-note").textContent = "WebGL2 is not available in this browser"; return; }
    const prog = gl.createProgram();
    gl.attachShader(prog, shader(gl, gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, shader(gl, gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    const size = Math.max(D.width, D.height);
    gl3 = { gl, prog, buffers: null, az: -0.6, el: 0.75, dist: 1.9 * size, ex: null,
            chosen: true, slope: 0 };
    let last = null;
    canvas.addEventListener("mousedown", (e) => { last = [e.clientX, e.clientY]; });
    window.addEventListener("mouseup", () => { last = null; });
    window.addEventListener("mousemove", (e) => {
      if (!last) return;
      gl3.az -= (e.clientX - last[0]) * 0.01;
      gl3.el = Math.min(1.55, Math.max(0.05, gl3.el + (e.clientY - last[1]) * 0.01));
      last = [e.clientX, e.clientY]; draw3d();
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault(); gl3.dist *= Math.exp(e.deltaY * 0.0015); draw3d();
    }, { passive: false });
    $("exaggeration").oninput = () => {
      gl3.ex = +$("exaggeration").value; gl3.chosen = false; draw3d();
    };
    $("surface-design").disabled = !maps.design;
    $("surface-predicted").disabled = !maps.predicted;
    $("surface-design").onclick = () => { surface = "design"; upload(); draw3d(); };
    $("surface-predicted").onclick = () => { surface = "predicted"; upload(); draw3d(); };
  }
  function upload() {
    if (!gl3) return;
    const { gl, prog } = gl3, g = mesh(surface);
    if (!gl3.vao) gl3.vao = gl.createVertexArray();
    gl.bindVertexArray(gl3.vao);
    for (const [name, data, k] of [["p", g.pos, 3], ["g", g.grad, 2]]) {
      const b = gl.createBuffer(), at = gl.getAttribLocation(prog, name);
      gl.bindBuffer(gl.ARRAY_BUFFER, b); gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      gl.enableVertexAttribArray(at); gl.vertexAttribPointer(at, k, gl.FLOAT, false, 0, 0);
    }
    const e = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, e); gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, g.index, gl.STATIC_DRAW);
    gl3.count = g.index.length;
    gl3.grid = [g.nc, g.nr];
    // The steep part of the surface (the 99th percentile of its slope) at true scale; the first
    // relief shown is exaggerated so that it reads at about 45° (never below 1×, at most 100×).
    const slopes = new Float32Array(g.grad.length / 2);
    for (let i = 0; i < slopes.length; i++) slopes[i] = Math.hypot(g.grad[2 * i], g.grad[2 * i + 1]);
    gl3.slope = percentile(slopes, 0.99);
    let high = 0;  // the relief's own height range colours it
    for (let i = 2; i < g.pos.length; i += 3) if (g.pos[i] > high) high = g.pos[i];
    gl3.top = high;
    if (gl3.ex === null) {
      gl3.ex = gl3.slope > 0 ? Math.min(100, Math.max(1, Math.round(1 / gl3.slope))) : 1;
      $("exaggeration").value = gl3.ex;
    }
  }
  function project(mvp, x, y, z, W, H) {  // design point (z true µm) -> canvas pixels
    const v = [x, y, z * gl3.ex, 1], o = [0, 0, 0, 0];
    for (let j = 0; j < 4; j++) for (let k = 0; k < 4; k++) o[j] += mvp[k * 4 + j] * v[k];
    return [(o[0] / o[3] + 1) / 2 * W, (1 - o[1] / o[3]) / 2 * H];
  }
  function drawAxes3d(mvp) {  // µm ticks on the x, y and height axes and a scale bar, on top
    const canvas = $("relief-axes"), ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
    ctx.clearRect(0, 0, W, H);
    ctx.font = "11px sans-serif"; ctx.fillStyle = "#eee"; ctx.strokeStyle = "#eee";
    const labels = [], top = gl3.top || D.max_depth || 1;
    const text = (s, [px, py], align) => {
      ctx.textAlign = align || "center"; ctx.textBaseline = "middle"; ctx.fillText(s, px, py);
      labels.push(s);
    };
    const line = (a, b, w) => { ctx.lineWidth = w || 1; ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke(); };
    const P = (x, y, z) => project(mvp, x, y, z, W, H);
    line(P(0, 0, 0), P(D.width, 0, 0)); line(P(0, 0, 0), P(0, D.height, 0)); line(P(0, 0, 0), P(0, 0, top));
    const sx = niceStep(D.width), sy = niceStep(D.height), sz = niceStep(top);
    const off = 0.04 * Math.max(D.width, D.height);
    for (let v = 0; v <= D.width + 1e-9; v += sx) text(fmt(v, sx), P(v, -off, 0));
    for (let v = sy; v <= D.height + 1e-9; v += sy) text(fmt(v, sy), P(-off, v, 0), "right");
    const [, z0] = P(0, 0, 0), [, z1] = P(0, 0, top), tall = Math.abs(z1 - z0);
    if (tall / (top / sz) >= 14) {  // height ticks where they stand apart, else only its top
      for (let v = sz; v <= top + 1e-9; v += sz) { line(P(0, 0, v), P(-off / 3, 0, v)); text(fmt(v, sz), P(-off / 2, 0, v), "right"); }
      text("height (µm)", P(0, 0, top * 1.18), "center");
    } else text(`height 0..${+top.toPrecision(3)} µm`, P(-off / 2, 0, top), "right");
    text("x (µm)", P(D.width / 2, -3.6 * off, 0));
    text("y (µm)", P(-2.6 * off, D.height / 2, 0), "right");
    // The scale bar: a 1-2-5 length up to a quarter of the width, along the front edge.
    const e10 = Math.pow(10, Math.floor(Math.log10(D.width / 4))), m10 = D.width / 4 / e10;
    const bar = (m10 >= 5 ? 5 : m10 >= 2 ? 2 : 1) * e10;
    line(P(0, -2.3 * off, 0), P(bar, -2.3 * off, 0), 4);
    text(`${bar} µm`, P(bar + 0.8 * off, -2.3 * off, 0), "left");
    api.reliefAxes = { labels: labels, scale_bar_um: bar, ex: gl3.ex, slope: gl3.slope,
                       surface: surfaceKind() };
  }
  function surfaceKind() {
    return D.polarity === "mold" ? "cast of the mold (depth shown rising: what is molded in it)"
                                 : "resist (the surface left standing after development)";
  }
  function draw3d() {
    if (!gl3) return;
    const { gl, prog } = gl3, canvas = gl.canvas;
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.125, 0.125, 0.125, 1); gl.enable(gl.DEPTH_TEST);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const c = [D.width / 2, D.height / 2, 0];
    const eye = [c[0] + gl3.dist * Math.cos(gl3.el) * Math.sin(gl3.az),
                 c[1] - gl3.dist * Math.cos(gl3.el) * Math.cos(gl3.az), gl3.dist * Math.sin(gl3.el)];
    const mvp = mul(perspective(0.7, canvas.width / canvas.height, gl3.dist / 100, gl3.dist * 10),
                    lookAt(eye, c, [0, 0, 1]));
    gl.useProgram(prog);
    gl.uniformMatrix4fv(gl.getUniformLocation(prog, "mvp"), false, mvp);
    gl.uniform1f(gl.getUniformLocation(prog, "ex"), gl3.ex);
    gl.uniform1f(gl.getUniformLocation(prog, "top"), gl3.top || D.max_depth);
    gl.bindVertexArray(gl3.vao);
    gl.drawElements(gl.TRIANGLES, gl3.count, gl.UNSIGNED_INT, 0);
    drawAxes3d(mvp);
    const deg = (a) => (Math.atan(a) * 180 / Math.PI).toFixed(0);
    const why = gl3.chosen ? `chosen so the steepest slopes (${deg(gl3.slope)}° at true scale) read ` +
      `at ${deg(gl3.slope * gl3.ex)}°` : `set by the slider; the steepest slopes are ${deg(gl3.slope)}° at true scale`;
    $("relief-note").textContent = `${surface} relief, ${surfaceKind()}: ${D.width} × ${D.height} µm, ` +
      `height 0..${+(gl3.top || 0).toPrecision(3)} µm, vertical exaggeration ${gl3.ex}× (${why}; ${gl3.grid[0]} × ${gl3.grid[1]} samples)`;
  }

  // ---- facts --------------------------------------------------------------------------
  function facts() {
    const rows = D.facts.map(([k, v]) => `<tr><th>${esc(k)}</th><td>${esc(v)}</td></tr>`);
    $("facts").innerHTML = rows.join("");
  }
  function esc(s) {
    return String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
  }

  function percentile(values, q) {  // of |values|, through a 4096-bin histogram (one pass)
    let top = 0;
    for (let i = 0; i < values.length; i++) top = Math.max(top, Math.abs(values[i]));
    if (!(top > 0)) return 0;
    const bins = new Uint32Array(4096), k = 4095 / top;
    for (let i = 0; i < values.length; i++) bins[Math.floor(Math.abs(values[i]) * k)]++;
    let seen = 0;
    for (let b = 0; b < 4096; b++) {
      seen += bins[b];
      if (seen >= q * values.length) return (b + 1) / k;
    }
    return top;
  }
  async function load(data) {
    const first = D === null, old = D, t0 = performance.now();
    D = data;
    const decoded = {};
    for (const [name, a] of Object.entries(D.maps)) {
      decoded[name] = { values: await decode(a), rows: a.rows, cols: a.cols, stride: a.stride };
    }
    if (decoded.design && decoded.predicted) {
      const a = decoded.design, b = decoded.predicted, e = new Float32Array(a.values.length);
      for (let i = 0; i < e.length; i++) e[i] = b.values[i] - a.values[i];
      decoded.error = { values: e, rows: a.rows, cols: a.cols, stride: a.stride };
      D.error_span = Math.max(percentile(e, 0.99), 0.01 * D.max_depth);
    }
    if (decoded.gray) {  // the mask's own range of levels (a 0..62 mask is not drawn black)
      let lo = Infinity, hi = -Infinity;
      for (const v of decoded.gray.values) { if (v < lo) lo = v; if (v > hi) hi = v; }
      D.gray_range = hi > lo ? [lo, hi] : [Math.max(0, lo - 1), lo + 1];
    } else D.gray_range = [0, D.g_max];
    let deepest = 0;
    for (const name of ["design", "predicted"]) {
      if (decoded[name]) for (const v of decoded[name].values) if (v > deepest) deepest = v;
    }
    D.shown_top = deepest > 0 ? deepest : D.depth_top;
    const t1 = performance.now();
    maps = decoded;
    api.data = D;
    api.version = D.version;
    if (!maps[current]) current = maps.design ? "design" : maps.predicted ? "predicted" : "gray";
    if (!maps[surface]) surface = maps.design ? "design" : "predicted";
    $("title").textContent = D.title;
    facts();
    if (first) { fitView(); setupMap(); setup3d(); }
    else if (old.width !== D.width || old.height !== D.height) fitView();
    const t2 = performance.now();
    drawMap();
    const t3 = performance.now();
    upload(); draw3d();
    api.timings = { decode_ms: t1 - t0, setup_ms: t2 - t1, map_ms: t3 - t2,
                    relief_ms: performance.now() - t3 };
    if (!line && D.scan) line = D.scan.line.slice();
    if (line) { drawMap(); drawProfile(); }
    api.ready = true;
  }
  api.load = load;
  api.screenOf = (x, y) => {  // page coordinates of design point (x, y), µm
    const r = $("map").getBoundingClientRect(), [sx, sy] = toScreen(x, y);
    return [r.left + sx, r.top + sy];
  };
  api.readout = readout;
  api.setView = (cx, cy, k) => { view = { cx: cx, cy: cy, k: k }; drawMap(); };
  api.drawLine = (x0, y0, x1, y1) => { line = [x0, y0, x1, y1]; drawMap(); drawProfile(); return api.profile; };
  api.show = (name) => { current = name; drawMap(); };
  api.viewState = () => ({ view: Object.assign({}, view),
                           camera: gl3 ? { az: gl3.az, el: gl3.el, dist: gl3.dist, ex: gl3.ex } : null });
  // Served by `graylitho watch --view`: follow each new render in place (view and camera kept).
  if (location.protocol === "http:") {
    let busy = false;
    setInterval(async () => {
      if (busy || !api.ready) return;
      busy = true;
      try {
        const state = await (await fetch("state", { cache: "no-store" })).json();
        $("status").textContent = state.error || "";
        if (state.version !== api.version) {
          await load(await (await fetch("data.json", { cache: "no-store" })).json());
        }
      } catch (e) {
        $("status").textContent = "the watch has stopped; this is its last render";
      } finally { busy = false; }
    }, 200);
  }
  load(JSON.parse($("graylitho-data").textContent)).catch((e) => { console.error(e); throw e; });
})();
