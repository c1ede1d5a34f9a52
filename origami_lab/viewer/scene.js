// The manipulator's moving parts, computed in the page from its configuration.
//
// The kernel sends a "config frame" of a few numbers: the estimate's L, φ, θ (one triple
// per module of a stack) and the ghost (see origami_lab/viewer/page.py, pack_config).
// This file turns it into one 4×4 transform per moving node, the same ones that
// ManipulatorScene.frame and put_trail (origami_lab/viewer/scene.py) or
// StackScene.transforms (stack.py) compute in Python, in the order of the layout's paths.
//
// The model is the paper's eq. (2): n rigid links of length L/n; link j points at
// (2j − 1)θ/(2n) from z, tilted toward φ; frame j, at the end of link j, is turned by jθ/n.
// In a stack, module k starts on the plate on top of module k − 1.
// (Eq. (3), tendon lengths → L, φ, θ, stays in the kernel: the page gets L, φ, θ.)
//
// A transform here is {axes: [X, Y, Z], origin}: its three columns (scale included) and
// its translation, each a vector [x, y, z] in metres. put() writes it as meshcat and
// three.js take it: 16 numbers, column by column.

const OrigamiScene = (() => {
  "use strict";

  const KINDS = ["none", "shape", "tip"]; // the ghost: nothing, a second shape, a point
  const HEADER = 16; // bytes before the float64 numbers
  const IDENTITY = { axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], origin: [0, 0, 0] };

  // sin(x)/x with its limit 1 at x = 0: the series below 1e-4, as kinematics._sinc.
  function sinc(x) {
    return Math.abs(x) < 1e-4 ? 1 - (x * x) / 6 : Math.sin(x) / x;
  }

  // The rotation by alpha about (−sin φ, cos φ, 0): a tilt toward φ with no twist
  // (Rodrigues' formula, as kinematics._tilt_into). Returns its three columns.
  function tilt(phi, alpha) {
    const sp = Math.sin(phi), cp = Math.cos(phi);
    const ca = Math.cos(alpha), sa = Math.sin(alpha);
    const one = 1 - ca, cross = -sp * cp * one;
    return [
      [ca + sp * sp * one, cross, -cp * sa],
      [cross, ca + cp * cp * one, -sp * sa],
      [cp * sa, sp * sa, ca],
    ];
  }

  // Frame j (0…n) of the n-link backbone, eq. (2) summed in closed form: turned by jθ/n,
  // its origin at (L/n)·(sin(ja)/sin a)·(cos φ sin(ja), sin φ sin(ja), cos(ja)), a = θ/(2n).
  // sin(ja)/sin a is written j·sinc(ja)/sinc(a), so a straight tube (θ = 0) gives j.
  function backboneFrame(cfg, n, j) {
    const a = cfg.theta / (2 * n);
    const reach = (cfg.L / n) * ((j * sinc(j * a)) / sinc(a));
    const s = reach * Math.sin(j * a);
    return {
      axes: tilt(cfg.phi, 2 * j * a),
      origin: [s * Math.cos(cfg.phi), s * Math.sin(cfg.phi), reach * Math.cos(j * a)],
    };
  }

  // Where the point (x, y, 0) of a frame lands in the base frame: x·X + y·Y + origin.
  function place(frame, x, y) {
    const [X, Y] = frame.axes, o = frame.origin;
    return [0, 1, 2].map(i => X[i] * x + Y[i] * y + o[i]);
  }

  // Two unit vectors that complete the unit vector u to a right-handed frame (Duff et al.,
  // "Building an orthonormal basis, revisited", JCGT 2017; scene.orthonormal_basis).
  function basis(u) {
    const [x, y, z] = u;
    const sign = z >= 0 ? 1 : -1;
    const a = -1 / (sign + z), b = x * y * a;
    return [[1 + sign * x * x * a, sign * b, -sign * x], [b, sign + y * y * a, -y]];
  }

  // A unit prism along z, from 0 to 1, carried onto the segment p0 → p1 (a tendon between
  // two rings' holes, a ghost link; scene.segment_transforms).
  function segment(p0, p1) {
    const axis = [0, 1, 2].map(i => p1[i] - p0[i]);
    const length = Math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const u = length > 0 ? axis.map(c => c / length) : [0, 0, 1];
    const stretch = Math.max(length, 1e-9); // a zero scale breaks meshcat's decompose
    return { axes: [...basis(u), u.map(c => c * stretch)], origin: p0 };
  }

  // Transform a after transform b (the 4×4 product a·b): b's columns turned by a, b's
  // origin carried by a. (a is rigid here: a module's base; b may stretch.)
  function compose(a, b) {
    const [X, Y, Z] = a.axes;
    const turn = v => [0, 1, 2].map(i => X[i] * v[0] + Y[i] * v[1] + Z[i] * v[2]);
    return { axes: b.axes.map(turn), origin: turn(b.origin).map((c, i) => c + a.origin[i]) };
  }

  // A move by z along the local z axis (a plate's thickness).
  function lift(z) {
    return { axes: IDENTITY.axes, origin: [0, 0, z] };
  }

  function sum(numbers) {
    return numbers.reduce((a, b) => a + b, 0);
  }

  // A sphere of radius r (drawn as a unit sphere) at p.
  function ball(p, r) {
    return { axes: [[r, 0, 0], [0, r, 0], [0, 0, r]], origin: p };
  }

  // Write transform t as node i's 16 numbers of out, column-major.
  function put(out, i, t) {
    const [X, Y, Z] = t.axes, o = t.origin;
    out.set([...X, 0, ...Y, 0, ...Z, 0, ...o, 1], 16 * i);
  }

  // What is wrong with a configuration {L, phi, theta}, or null (as kinematics checks).
  function badConfig(c) {
    if (!(c.L > 0 && c.L < Infinity)) return `L = ${c.L} m, expected > 0 and finite`;
    if (!Number.isFinite(c.phi)) return `φ = ${c.phi} rad, expected finite`;
    if (!(c.theta >= 0 && c.theta < Infinity)) return `θ = ${c.theta} rad, expected ≥ 0`;
    return null;
  }

  // Read a config frame (an ArrayBuffer) of a stack of m modules (1: one module):
  // bytes 0–3 "OLC1", byte 4 the ghost's kind (0 none, 1 shape, 2 tip), bytes 8–11 the
  // trail's epoch (uint32, one more at each clear_trail), 12–15 the kernel's count of tips
  // pushed onto the trail since then, then little-endian float64s: L [m], φ, θ [rad] of
  // each module, base first, and for a ghost its L, φ, θ of each module (shape) or its
  // x, y, z [m] (tip). Returns {kind, cfgs, ghost, epoch, pushes}, or a string that says
  // what is wrong with the message.
  function parse(buffer, m = 1) {
    const view = new DataView(buffer);
    if (view.byteLength < HEADER) return `${view.byteLength} bytes, shorter than the header`;
    const kind = KINDS[view.getUint8(4)];
    if (kind === undefined) return `ghost kind ${view.getUint8(4)}, expected 0, 1 or 2`;
    const count = { none: 3 * m, shape: 6 * m, tip: 3 * m + 3 }[kind];
    if (view.byteLength !== HEADER + 8 * count) {
      return `${view.byteLength} bytes, expected ${HEADER + 8 * count} for a ghost "${kind}"`;
    }
    const f = k => view.getFloat64(HEADER + 8 * k, true);
    const triples = first => [...Array(m).keys()].map(k => {
      const i = first + 3 * k;
      return { L: f(i), phi: f(i + 1), theta: f(i + 2) };
    });
    const cfgs = triples(0);
    let ghost = null;
    if (kind === "shape") ghost = triples(3 * m);
    if (kind === "tip") ghost = [f(3 * m), f(3 * m + 1), f(3 * m + 2)]; // NaN: out of sight
    for (const [who, shape] of [["estimate", cfgs], ["ghost", kind === "shape" ? ghost : []]]) {
      for (let k = 0; k < shape.length; k++) {
        const bad = badConfig(shape[k]);
        if (bad) return `the ${who}'s ${m > 1 ? `module ${k + 1}: ` : ""}${bad}`;
      }
    }
    return { kind, cfgs, ghost, epoch: view.getUint32(8, true), pushes: view.getUint32(12, true) };
  }

  // The whole backbone of a stack, base first (kinematics.stack_backbone): module k's
  // frames of eq. (2) carried by the top of module k − 1 and the plate on it. With them,
  // each module's units (from ring j − 1, along link j, folds stretched from pitch to L/n)
  // and each module's top (kinematics.stack_frames; tops[0] is the base).
  function stackBackbone(cfgs, S) {
    const frames = [IDENTITY], units = [], tops = [IDENTITY];
    cfgs.forEach((cfg, k) => {
      const n = S.modules[k];
      const base = k === 0 ? IDENTITY : compose(tops[k], lift(S.plate_thickness));
      const stretch = cfg.L / n / S.pitch;
      for (let j = 1; j <= n; j++) {
        const [X, Y, Z] = tilt(cfg.phi, ((2 * j - 1) * cfg.theta) / (2 * n)); // link j
        const origin = backboneFrame(cfg, n, j - 1).origin;
        units.push(compose(base, { axes: [X, Y, Z.map(c => c * stretch)], origin }));
        frames.push(compose(base, backboneFrame(cfg, n, j)));
      }
      tops.push(compose(base, backboneFrame(cfg, n, n)));
    });
    return { frames, units, tops };
  }

  // A module's or a stack's scene, from the layout's "scene" entry
  // (ManipulatorScene.page_layout): modules (links per module, base first), pitch [m],
  // plate_thickness and plate_lift [m] (the plate between modules, and where it is drawn
  // from a module's top), a tendon's holes [[x, y], …] [m] and tendon_module (the module it
  // ends on), tip_radius and ghost_tip_radius [m], trail_radii [m] (newest first), and the
  // slices {group: [first, end)} of the nodes.
  class Scene {
    constructor(layout, nNodes) {
      this.layout = layout;
      this.nNodes = nNodes;
      this.trail = []; // past tips [m], newest first
      this.epoch = null;
      this.pushes = null;
    }

    get nModules() {
      return this.layout.modules.length;
    }

    // The transforms of every node (16·N numbers) for a parsed config frame.
    frame(msg) {
      const S = this.layout, out = new Float64Array(16 * this.nNodes);
      const row = (group, k) => S.slices[group][0] + k;
      const { frames, units, tops } = stackBackbone(msg.cfgs, S);
      const n = frames.length - 1; // links in all
      const tip = frames[n].origin;
      units.forEach((unit, j) => put(out, row("units", j), unit));
      for (let j = 1; j <= n; j++) put(out, row("rings", j - 1), frames[j]); // ring j: frame j
      // tendon t: a straight segment between its holes in consecutive rings, up to the top
      // of its own module; above it, folded to nothing at its end
      S.holes.forEach(([x, y], t) => {
        const end = sum(S.modules.slice(0, S.tendon_module[t] + 1)); // its module's top
        const hole = j => place(frames[Math.min(j, end)], x, y);
        for (let j = 1; j <= n; j++) {
          put(out, row("tendons", t * n + j - 1), segment(hole(j - 1), hole(j)));
        }
      });
      if (S.slices.plates) {
        for (let k = 1; k < this.nModules; k++) {
          put(out, row("plates", k - 1), compose(tops[k], lift(S.plate_lift)));
        }
      }
      put(out, row("tip", 0), ball(tip, S.tip_radius));
      this.putGhost(out, msg, tip, row);
      this.putTrail(out, msg, tip, row);
      return out;
    }

    // The ghost: a second backbone (its links and rings) and its tip, or a point; hidden
    // links and rings keep the identity, a hidden tip sits on the estimate's.
    putGhost(out, msg, tip, row) {
      const n = sum(this.layout.modules);
      let ghostTip = msg.kind === "tip" ? msg.ghost : tip;
      for (let j = 1; j <= n; j++) {
        put(out, row("ghost_links", j - 1), IDENTITY);
        put(out, row("ghost_rings", j - 1), IDENTITY);
      }
      if (msg.kind === "shape") {
        const { frames } = stackBackbone(msg.ghost, this.layout);
        for (let j = 1; j <= n; j++) {
          put(out, row("ghost_links", j - 1), segment(frames[j - 1].origin, frames[j].origin));
          put(out, row("ghost_rings", j - 1), frames[j]);
        }
        ghostTip = frames[n].origin;
      }
      put(out, row("ghost_tip", 0), ball(ghostTip, this.layout.ghost_tip_radius));
    }

    // The trail of past tips (TipTrail): the kernel decides when a tip is kept (it moved
    // trail_step from the newest) and counts it; the page keeps its own tip whenever that
    // count moves on, and starts again when the epoch does (clear_trail). A page that
    // connects late, or skips frames (the server sends the newest), misses the tips of
    // the frames it did not get. Slots past the kept tips wait, hidden inside the oldest.
    // The trail as a frame of the kernel's left it ({points, epoch, pushes}, page.py's
    // trail_message), for a page that connects late: the frames that follow go on from it.
    seedTrail(msg) {
      this.trail = msg.points.slice(0, this.layout.trail_radii.length);
      this.epoch = msg.epoch;
      this.pushes = this.trail.length ? msg.pushes : null; // none: the next tip starts it
    }

    putTrail(out, msg, tip, row) {
      const radii = this.layout.trail_radii;
      if (msg.epoch !== this.epoch) {
        this.trail = [];
        this.epoch = msg.epoch;
        this.pushes = null;
      }
      if (msg.pushes !== this.pushes) {
        this.trail = [tip, ...this.trail].slice(0, radii.length);
        this.pushes = msg.pushes;
      }
      radii.forEach((r, i) => {
        put(out, row("trail", i), ball(this.trail[Math.min(i, this.trail.length - 1)], r));
      });
    }
  }

  return { Scene, parse, backboneFrame, stackBackbone, sinc };
})();
