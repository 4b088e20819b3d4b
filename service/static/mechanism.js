// The designer's description in the viewer: a mechanism given by pivots (api.md, "Mechanisms"),
// edited by dragging them on a canvas, its lengths and start angles, and the request bodies
// that carry it. Angles the page sends for a mechanism are degrees (`units: "deg"`).

export const DEG = Math.PI / 180;

// A crank-rocker four-bar with a coupler point: a designer's first mechanism.
export function defaultMechanism() {
  return {
    mechanism: {
      pivots: [[0, 0], [3, 0], [3.49, 1.94], [0.82, 0.57]],
      joint_names: ["crank", "O2", "B", "A"],
      coupler_points: [{ name: "P", link: 2, along: 0.5, normal: 0.4 }],
    },
    units: "deg",
    goal: { joints: { crank: -60 } },
  };
}

// Link lengths (n,) of pivots (n, 2): link i from pivot i to pivot i+1 (mod n).
export function lengthsOf(pivots) {
  const n = pivots.length;
  return pivots.map((p, i) => Math.hypot(pivots[(i + 1) % n][0] - p[0], pivots[(i + 1) % n][1] - p[1]));
}

// Link angles (n,) of pivots, continuous from the base's (as planner.Mechanism.from_pivots).
export function anglesOf(pivots) {
  const n = pivots.length;
  const raw = pivots.map((p, i) => Math.atan2(pivots[(i + 1) % n][1] - p[1], pivots[(i + 1) % n][0] - p[0]));
  const out = [raw[0]];
  for (let i = 1; i < n; i++) {
    let d = raw[i] - raw[i - 1];
    d -= 2 * Math.PI * Math.round(d / (2 * Math.PI));
    out.push(out[i - 1] + d);
  }
  return out;
}

export function jointNames(mech) {
  return mech.joint_names || mech.pivots.map((_, i) => `J${i}`);
}

// The page's problem ({lengths, start, goal} in radians, `mechanism` kept) of a mechanism box.
export function normalise(box) {
  const pivots = box.mechanism.pivots;
  const scale = box.units === "deg" ? DEG : 1;
  let start = anglesOf(pivots);
  if (Array.isArray(box.start)) start = box.start.map((x) => x * scale);
  const goal = Array.isArray(box.goal) ? box.goal.map((x) => x * scale) : null;
  return { lengths: lengthsOf(pivots), start, goal, mechanism: box.mechanism, units: box.units || "rad", box };
}

// The request body of a mechanism problem: the box as written, with the series the page draws.
export function mechanismBody(p, extra) {
  const body = { ...p.box, ...extra };
  body.include = ["link_angles", "joint_angles", "coupler_points"];
  if (p.mechanism.inertia) body.include.push("torques", "reactions");  // the refined motion's dynamics
  return body;
}

// Dragging pivots on `canvas`: `get()` the pivots, `set(pivots)` after each move, `done()` on release.
export class PivotEditor {
  constructor(canvas, { get, set, done, draw }) {
    Object.assign(this, { canvas, get, set, done, draw, active: false, dragging: -1, map: null });
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", () => this.up());
    canvas.addEventListener("pointerleave", () => this.up());
  }

  // World <-> canvas pixels for the current pivots (fixed while a drag lasts).
  fit() {
    const pts = this.get();
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
    const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 1e-9);
    const pad = 0.35 * span;
    const box = { xmin: Math.min(...xs) - pad, xmax: Math.max(...xs) + pad, ymin: Math.min(...ys) - pad, ymax: Math.max(...ys) + pad };
    const { width, height } = this.canvas;
    const s = Math.min(width / (box.xmax - box.xmin), height / (box.ymax - box.ymin));
    const ox = (width - s * (box.xmax - box.xmin)) / 2 - s * box.xmin;
    const oy = (height + s * (box.ymax - box.ymin)) / 2 + s * box.ymin;
    this.map = { to: (x, y) => [ox + s * x, oy - s * y], from: (cx, cy) => [(cx - ox) / s, (oy - cy) / s] };
    return this.map;
  }

  pixel(e) {
    const r = this.canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * this.canvas.width / r.width, (e.clientY - r.top) * this.canvas.height / r.height];
  }

  down(e) {
    if (!this.active) return;
    const [cx, cy] = this.pixel(e);
    const map = this.map || this.fit();
    const pts = this.get();
    let best = -1, bestDist = 14;
    pts.forEach((p, i) => {
      const [x, y] = map.to(p[0], p[1]);
      const d = Math.hypot(x - cx, y - cy);
      if (d < bestDist) { best = i; bestDist = d; }
    });
    if (best < 0 && e.shiftKey) {  // shift-click adds a pivot at the end of the loop
      this.set([...pts, map.from(cx, cy)]);
      this.done();
      return;
    }
    this.dragging = best;
  }

  move(e) {
    if (!this.active || this.dragging < 0) return;
    const [cx, cy] = this.pixel(e);
    const pts = this.get().map((p) => [...p]);
    const [x, y] = this.map.from(cx, cy);
    pts[this.dragging] = [+x.toFixed(4), +y.toFixed(4)];
    this.set(pts);
    this.draw();
  }

  up() {
    if (this.dragging < 0) return;
    this.dragging = -1;
    this.map = null;
    this.done();
  }
}

// The pivots with handles and names (edit mode), on `ctx` through `map`.
export function drawPivots(ctx, map, mech) {
  const pts = mech.pivots;
  const names = jointNames(mech);
  ctx.strokeStyle = "#1d2433"; ctx.lineWidth = 2.5;
  ctx.beginPath();
  pts.forEach((p, i) => {
    const [x, y] = map.to(p[0], p[1]);
    if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
  });
  ctx.closePath(); ctx.stroke();
  const [bx0, by0] = map.to(...pts[0]);
  const [bx1, by1] = map.to(...pts[1]);
  ctx.strokeStyle = "#57606a"; ctx.lineWidth = 6;
  ctx.beginPath(); ctx.moveTo(bx0, by0); ctx.lineTo(bx1, by1); ctx.stroke();
  ctx.font = "12px system-ui, sans-serif";
  pts.forEach((p, i) => {
    const [x, y] = map.to(p[0], p[1]);
    ctx.fillStyle = "#fff"; ctx.strokeStyle = "#1f6feb"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(x, y, 7, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.fillStyle = "#1f6feb";
    ctx.fillText(names[i], x + 9, y - 9);
  });
}

// A coupler curve (K, 2) relative to pivot 0 (the drawing's origin), through `map`.
export function drawCurve(ctx, map, curve, origin, colour = "#8250df") {
  ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.setLineDash([]);
  ctx.beginPath();
  curve.forEach(([x, y], k) => {
    const [px, py] = map(x - origin[0], y - origin[1]);
    if (k === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
  });
  ctx.stroke();
}
