// Obstacles in the viewer (api.md, "Obstacles"): drawn on the canvases, added and edited by
// dragging (a disc or polygon moves; with shift held it is resized), kept in the problem box
// as the request sends them. With a mechanism the box's obstacles are in the pivots' frame and
// the canvases draw the planner's (pivot 0 at the origin), so they are shifted by pivot 0.

const FILL = "rgba(87, 96, 106, 0.35)";
const EDGE = "#57606a";
export const CONTACT = "#d1242f";

// The box's obstacles in the drawing's frame: [{kind, name, centre: [x, y], radius, vertices}].
export function obstaclesOf(box) {
  const list = Array.isArray(box && box.obstacles) ? box.obstacles : [];
  const [ox, oy] = box && box.mechanism ? box.mechanism.pivots[0] : [0, 0];
  return list.map((o, k) => {
    const name = o.name || `#${k}`;
    if (o.polygon) {
      const vertices = o.polygon.map(([x, y]) => [x - ox, y - oy]);
      const centre = [vertices.reduce((s, v) => s + v[0], 0) / vertices.length, vertices.reduce((s, v) => s + v[1], 0) / vertices.length];
      return { kind: "polygon", name, centre, vertices, radius: Math.max(...vertices.map((v) => Math.hypot(v[0] - centre[0], v[1] - centre[1]))) };
    }
    const [x, y] = o.disc ? o.disc.center : o.point;
    return { kind: o.disc ? "disc" : "point", name, centre: [x - ox, y - oy], radius: o.disc ? o.disc.radius : 0 };
  });
}

// Each obstacle through `map` ((x, y) -> canvas pixels), named; `highlight` (a name) in red.
export function drawObstacles(ctx, map, obstacles, highlight = "") {
  ctx.font = "11px system-ui, sans-serif";
  for (const o of obstacles) {
    const hot = o.name === highlight;
    ctx.fillStyle = hot ? "rgba(209, 36, 47, 0.3)" : FILL;
    ctx.strokeStyle = hot ? CONTACT : EDGE;
    ctx.lineWidth = hot ? 2 : 1;
    ctx.beginPath();
    if (o.kind === "polygon") {
      o.vertices.forEach(([x, y], i) => { const [px, py] = map(x, y); if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py); });
      ctx.closePath();
    } else {
      const [cx, cy] = map(o.centre[0], o.centre[1]);
      const [ex] = map(o.centre[0] + o.radius, o.centre[1]);
      ctx.arc(cx, cy, Math.max(3, Math.abs(ex - cx)), 0, 2 * Math.PI);
    }
    ctx.fill(); ctx.stroke();
    const [lx, ly] = map(o.centre[0], o.centre[1]);
    ctx.fillStyle = hot ? CONTACT : "#24292f";
    ctx.fillText(o.name, lx + 4, ly - 4);
  }
}

// The box's obstacles as a request gives them, in the planner's frame (for /v1/topology, which
// gets the mechanism's lengths): a mechanism's shifted by its pivot 0.
export function plannerObstacles(box) {
  const list = Array.isArray(box && box.obstacles) ? box.obstacles : [];
  if (!box.mechanism) return list;
  const [ox, oy] = box.mechanism.pivots[0];
  const move = ([x, y]) => [x - ox, y - oy];
  return list.map((o) => (o.polygon ? { ...o, polygon: o.polygon.map(move) }
    : o.disc ? { ...o, disc: { ...o.disc, center: move(o.disc.center) } } : { ...o, point: move(o.point) }));
}

// The fields of the box that describe its obstacles (sent with every request that has them).
export function amongFields(box) {
  const out = {};
  for (const key of ["obstacles", "clearance", "link_width"]) if (box && box[key] !== undefined) out[key] = box[key];
  return out;
}

// A view box `box` grown to hold the obstacles too.
export function withObstacles(box, obstacles) {
  const out = { ...box };
  for (const o of obstacles) {
    out.xmin = Math.min(out.xmin, o.centre[0] - o.radius); out.xmax = Math.max(out.xmax, o.centre[0] + o.radius);
    out.ymin = Math.min(out.ymin, o.centre[1] - o.radius); out.ymax = Math.max(out.ymax, o.centre[1] + o.radius);
  }
  return out;
}

// A new obstacle of `kind` ("disc" or "polygon") at `centre` (the box's frame) of size `size`.
export function newObstacle(kind, centre, size, name) {
  const [x, y] = centre.map((v) => +v.toFixed(4));
  if (kind === "disc") return { name, disc: { center: [x, y], radius: +size.toFixed(4) } };
  const corners = [0, 1, 2, 3, 4].map((k) => 2 * Math.PI * k / 5 + 0.3);
  return { name, polygon: corners.map((a) => [+(x + size * Math.cos(a)).toFixed(4), +(y + size * Math.sin(a)).toFixed(4)]) };
}

// Dragging obstacles on `canvas`: `get()` the box, `set(box)` after each move, `done()` on release;
// `map()` is the drawing's map, with `map().from(cx, cy)` back to the drawing's frame.
export class ObstacleEditor {
  constructor(canvas, { get, set, done, draw, map }) {
    Object.assign(this, { canvas, get, set, done, draw, map, active: false, dragging: -1, grab: null, resize: false });
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", () => this.up());
    canvas.addEventListener("pointerleave", () => this.up());
  }

  pixel(e) {
    const r = this.canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * this.canvas.width / r.width, (e.clientY - r.top) * this.canvas.height / r.height];
  }

  down(e) {
    const map = this.map();
    if (!this.active || !map) return;
    const [cx, cy] = this.pixel(e);
    const [x, y] = map.from(cx, cy);
    const found = obstaclesOf(this.get());
    let best = -1, bestDist = Infinity;
    const perPixel = 1 / Math.abs(map(1, 0)[0] - map(0, 0)[0]);
    found.forEach((o, i) => {
      const d = Math.hypot(x - o.centre[0], y - o.centre[1]);
      if (d <= Math.max(o.radius, 10 * perPixel) && d < bestDist) { best = i; bestDist = d; }  // at least 10 px
    });
    this.dragging = best;
    this.grab = [x, y];
    this.resize = e.shiftKey;
  }

  move(e) {
    if (!this.active || this.dragging < 0) return;
    const [cx, cy] = this.pixel(e);
    const [x, y] = this.map().from(cx, cy);
    const box = this.get();
    const o = box.obstacles[this.dragging];
    const [dx, dy] = [x - this.grab[0], y - this.grab[1]];
    const round = (v) => +v.toFixed(4);
    if (this.resize) {
      const drawn = obstaclesOf(box)[this.dragging].centre;  // the drawing's frame, as the pointer
      const before = Math.hypot(this.grab[0] - drawn[0], this.grab[1] - drawn[1]) || 1e-9;
      const factor = Math.max(0.05, Math.hypot(x - drawn[0], y - drawn[1]) / before);
      const centre = obstaclesOf({ obstacles: [o] })[0].centre;  // the box's own frame
      if (o.disc) o.disc.radius = round(o.disc.radius * factor);
      if (o.polygon) o.polygon = o.polygon.map(([px, py]) => [round(centre[0] + factor * (px - centre[0])), round(centre[1] + factor * (py - centre[1]))]);
    } else if (o.disc) {
      o.disc.center = [round(o.disc.center[0] + dx), round(o.disc.center[1] + dy)];
    } else if (o.polygon) {
      o.polygon = o.polygon.map(([px, py]) => [round(px + dx), round(py + dy)]);
    } else {
      o.point = [round(o.point[0] + dx), round(o.point[1] + dy)];
    }
    this.grab = [x, y];
    this.set(box);
    this.draw();
  }

  up() {
    if (this.dragging < 0) return;
    this.dragging = -1;
    this.done();
  }
}
