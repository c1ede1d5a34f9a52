// origami_lab live plot: the browser draws SVG lines from rows the kernel streams (see
// origami_lab/viewer/plot.py for the messages). Needs the elements of plot_pane.html;
// both the plot's page (plot.html) and the panel's page (plot + 3D view) include it.
// Its names stay inside; it sets window.plot.
(() => {
  const NS = "http://www.w3.org/2000/svg";
  const STYLE = {  // estimate solid, truth dotted, target dashed: as the kit's figures
    estimate: {width: 1.8, dash: ""}, truth: {width: 1.3, dash: "1.5 3"},
    target: {width: 1.1, dash: "6 4"},
  };
  function el(parent, tag, attrs, text) {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    parent.appendChild(e);
    return e;
  }
  function niceStep(span, n) {
    const raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (raw <= m * p) return m * p;
    return 10 * p;
  }
  function swatch(colour, dash, width) {
    const s = document.createElementNS(NS, "svg");
    s.setAttribute("width", "26"); s.setAttribute("height", "10");
    el(s, "line", {x1: 1, y1: 5, x2: 25, y2: 5, stroke: colour, "stroke-width": width,
                   "stroke-dasharray": dash});
    return s;
  }

  const plot = {
    layout: null, rows: [], messages: 0, draws: 0, pending: false, lines: {},
    status(text) { document.getElementById("status").textContent = text; },
    // One message of the plot's (see origami_lab/viewer/plot.py): the layout, JSON text,
    // or rows, "OLP1". True if it was one (the panel's page hands the others to the scene).
    receive(data) {
      if (typeof data === "string") {
        const msg = JSON.parse(data);
        if (msg.type !== "origami_plot") return false;
        this.setLayout(msg);
        return true;
      }
      if (data.byteLength < 16) return false;
      const magic = String.fromCharCode(...new Uint8Array(data, 0, 4));
      if (magic !== "OLP1") return false;
      const head = new DataView(data, 0, 16);
      const flags = head.getUint32(4, true), n = head.getUint32(8, true);
      const c = head.getUint32(12, true);
      this.addRows(new Float32Array(data, 16, n * c), n, c, (flags & 1) === 1);
      return true;
    },
    setLayout(layout) {
      this.layout = layout; this.rows = [];
      const legend = document.getElementById("legend");
      for (const item of Array.from(legend.querySelectorAll(".item"))) item.remove();
      const status = document.getElementById("status");
      const add = (label, colour, style) => {
        const item = document.createElement("span");
        item.className = "item";
        item.appendChild(swatch(colour, style.dash, style.width + 0.7));
        item.appendChild(document.createTextNode(label));
        legend.insertBefore(item, status);
      };
      for (const s of layout.lengths.series) add(s.name, s.colour, STYLE.estimate);
      add("estimate", "#1f2328", STYLE.estimate);
      if (layout.truth !== false) add("truth (simulated rig)", "#1f2328", STYLE.truth);
      add("target", "#1f2328", STYLE.target);
      this.build();
    },
    build() {
      const L = this.layout, svgL = document.getElementById("lengths");
      const svgT = document.getElementById("tip");
      svgL.replaceChildren(); svgT.replaceChildren();
      // tendon lengths over time
      this.box = {x0: 52, x1: 690, y0: 8, y1: 192};
      const b = this.box;
      this.gridL = el(svgL, "g", {});
      el(svgL, "rect", {class: "frame", x: b.x0, y: b.y0, width: b.x1 - b.x0, height: b.y1 - b.y0});
      el(svgL, "text", {x: (b.x0 + b.x1) / 2, y: 224, "text-anchor": "middle"}, "time [s]");
      el(svgL, "text", {x: 12, y: (b.y0 + b.y1) / 2, "text-anchor": "middle",
                        transform: `rotate(-90 12 ${(b.y0 + b.y1) / 2})`}, L.lengths.ylabel);
      const clipL = el(el(svgL, "defs", {}), "clipPath", {id: "clipL"});
      el(clipL, "rect", {x: b.x0, y: b.y0, width: b.x1 - b.x0, height: b.y1 - b.y0});
      const gL = el(svgL, "g", {"clip-path": "url(#clipL)"});
      this.lines = {};
      for (const [k, s] of L.lengths.series.entries()) {
        for (const kind of ["target", "truth", "estimate"]) {
          this.lines[`${kind}${k}`] = el(gL, "path", {fill: "none", stroke: s.colour,
            "stroke-width": STYLE[kind].width, "stroke-dasharray": STYLE[kind].dash,
            "data-kind": kind, "data-series": s.name});
        }
      }
      // the tip, seen from above
      this.tbox = {x0: 44, x1: 240, y0: 8, y1: 204};
      const t = this.tbox, h = L.tip.half_width;
      const sx = (x) => t.x0 + (x + h) / (2 * h) * (t.x1 - t.x0);
      const sy = (y) => t.y1 - (y + h) / (2 * h) * (t.y1 - t.y0);
      this.tipScale = [sx, sy];
      const gT = el(svgT, "g", {});
      const step = niceStep(2 * h, 4);
      for (let v = Math.ceil(-h / step) * step; v <= h + 1e-9; v += step) {
        el(gT, "line", {class: "grid", x1: sx(v), x2: sx(v), y1: t.y0, y2: t.y1});
        el(gT, "line", {class: "grid", x1: t.x0, x2: t.x1, y1: sy(v), y2: sy(v)});
        el(gT, "text", {x: sx(v), y: t.y1 + 13, "text-anchor": "middle"}, v.toFixed(0));
        el(gT, "text", {x: t.x0 - 4, y: sy(v) + 4, "text-anchor": "end"}, v.toFixed(0));
      }
      el(svgT, "rect", {class: "frame", x: t.x0, y: t.y0, width: t.x1 - t.x0, height: t.y1 - t.y0});
      el(svgT, "text", {x: (t.x0 + t.x1) / 2, y: 232, "text-anchor": "middle"},
         "tip from above: x, y [mm]");
      const clipT = el(el(svgT, "defs", {}), "clipPath", {id: "clipT"});
      el(clipT, "rect", {x: t.x0, y: t.y0, width: t.x1 - t.x0, height: t.y1 - t.y0});
      const gTip = el(svgT, "g", {"clip-path": "url(#clipT)"});
      this.lines.tipTruth = el(gTip, "path", {fill: "none", stroke: "#ff7f0e",
        "stroke-width": STYLE.truth.width, "stroke-dasharray": STYLE.truth.dash});
      this.lines.tip = el(gTip, "path", {fill: "none", stroke: "#1f2328",
        "stroke-width": STYLE.estimate.width - 0.4});
      this.tipNow = el(gTip, "circle", {r: 3.5, fill: "#1f2328", cx: -10, cy: -10});
    },
    addRows(floats, nRows, nCols, reset) {
      if (!this.layout || nCols !== this.layout.columns.length) return;
      if (reset) this.rows = [];
      for (let i = 0; i < nRows; i++) this.rows.push(floats.subarray(i * nCols, (i + 1) * nCols));
      const n = this.rows.length;
      if (n) {
        const tMin = this.rows[n - 1][0] - this.layout.window_s;
        let k = 0;
        while (k < n && this.rows[k][0] < tMin) k++;
        if (k) this.rows.splice(0, k);
      }
      this.messages++;
      if (!this.pending) { this.pending = true; requestAnimationFrame(() => this.draw()); }
    },
    path(sx, sy, cx, cy) {  // an SVG path through rows' (cx, cy), broken at NaN
      let d = "", pen = false;
      for (const r of this.rows) {
        const x = r[cx], y = r[cy];
        if (!Number.isFinite(x) || !Number.isFinite(y)) { pen = false; continue; }
        d += (pen ? "L" : "M") + sx(x).toFixed(1) + " " + sy(y).toFixed(1);
        pen = true;
      }
      return d;
    },
    draw() {
      this.pending = false;
      const L = this.layout, b = this.box, rows = this.rows;
      if (!L) return;
      const w = L.window_s;
      const tEnd = rows.length ? Math.max(rows[rows.length - 1][0], rows[0][0] + w) : w;
      const t0 = tEnd - w, [lo, hi] = L.lengths.ylim;
      const sx = (t) => b.x0 + (t - t0) / w * (b.x1 - b.x0);
      const sy = (v) => b.y1 - (v - lo) / (hi - lo) * (b.y1 - b.y0);
      // the grid moves with time: redraw it (a few lines)
      this.gridL.replaceChildren();
      const ts = niceStep(w, 5);
      for (let v = Math.ceil(t0 / ts) * ts; v <= tEnd + 1e-9; v += ts) {
        el(this.gridL, "line", {class: "grid", x1: sx(v), x2: sx(v), y1: b.y0, y2: b.y1});
        el(this.gridL, "text", {x: sx(v), y: b.y1 + 14, "text-anchor": "middle"}, v.toFixed(0));
      }
      const ys = niceStep(hi - lo, 5);
      for (let v = Math.ceil(lo / ys) * ys; v <= hi + 1e-9; v += ys) {
        el(this.gridL, "line", {class: "grid", x1: b.x0, x2: b.x1, y1: sy(v), y2: sy(v)});
        el(this.gridL, "text", {x: b.x0 - 5, y: sy(v) + 4, "text-anchor": "end"}, v.toFixed(0));
      }
      for (const [k, s] of L.lengths.series.entries()) {
        for (const kind of ["target", "truth", "estimate"]) {
          this.lines[`${kind}${k}`].setAttribute("d", this.path(sx, sy, 0, s[kind]));
        }
      }
      const [tx, ty] = this.tipScale, tip = L.tip;
      this.lines.tip.setAttribute("d", this.path(tx, ty, tip.estimate[0], tip.estimate[1]));
      this.lines.tipTruth.setAttribute("d", this.path(tx, ty, tip.truth[0], tip.truth[1]));
      if (rows.length) {
        const r = rows[rows.length - 1];
        this.tipNow.setAttribute("cx", tx(r[tip.estimate[0]]));
        this.tipNow.setAttribute("cy", ty(r[tip.estimate[1]]));
      }
      this.draws++;
    },
  };
  window.plot = plot;
})();
