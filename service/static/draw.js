// Canvas drawing: a linkage in one configuration, and joint angles against progress.

import { joints } from "./geometry.js";

export const COLOURS = ["#1f6feb", "#d1242f", "#2da44e", "#8250df", "#bf8700", "#0a7d8c", "#cf222e", "#57606a",
  "#e16f24", "#6639ba", "#1a7f37", "#953800"];
export const COMPONENT_COLOUR = { 1: "#1f6feb", "-1": "#d1242f", 0: "#1d2433" };
export const LONG_COLOUR = "#e16f24";

export function clear(canvas) {
  const ctx = canvas.getContext("2d");
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  return ctx;
}

export function toCanvas(canvas, box) {
  const scale = Math.min(canvas.width / (box.xmax - box.xmin), canvas.height / (box.ymax - box.ymin));
  const ox = (canvas.width - scale * (box.xmax - box.xmin)) / 2 - scale * box.xmin;
  const oy = (canvas.height + scale * (box.ymax - box.ymin)) / 2 + scale * box.ymin;
  const map = (x, y) => [ox + scale * x, oy - scale * y];
  map.from = (cx, cy) => [(cx - ox) / scale, (oy - cy) / scale];  // canvas pixels back to the drawing's frame
  return map;
}

// Draw one configuration: base link as ground, long links highlighted, joints as dots when few.
export function drawLinkage(ctx, map, L, theta, { colour = "#1d2433", width = 2.5, alpha = 1, longLinks = [], longColour = LONG_COLOUR } = {}) {
  const pts = joints(L, theta);
  const n = L.length;
  ctx.globalAlpha = alpha;
  ctx.lineCap = "round";
  ctx.lineJoin = "round";
  const long = new Set(longLinks);
  ctx.strokeStyle = colour;
  ctx.lineWidth = width;
  ctx.beginPath();
  for (let i = 1; i < n; i++) {
    if (long.has(i)) continue;
    const [x0, y0] = map(pts[2 * i], pts[2 * i + 1]);
    const [x1, y1] = map(pts[2 * i + 2], pts[2 * i + 3]);
    ctx.moveTo(x0, y0); ctx.lineTo(x1, y1);
  }
  ctx.stroke();
  if (long.size) {
    ctx.strokeStyle = longColour;
    ctx.lineWidth = width * 1.8;
    ctx.beginPath();
    for (const i of long) {
      if (i === 0) continue;
      const [x0, y0] = map(pts[2 * i], pts[2 * i + 1]);
      const [x1, y1] = map(pts[2 * i + 2], pts[2 * i + 3]);
      ctx.moveTo(x0, y0); ctx.lineTo(x1, y1);
    }
    ctx.stroke();
  }
  // the base (link 0): ground, drawn dark and wide; orange outline when it is a long link
  const [bx0, by0] = map(pts[0], pts[1]);
  const [bx1, by1] = map(pts[2], pts[3]);
  ctx.strokeStyle = long.has(0) ? longColour : "#57606a";
  ctx.lineWidth = width * 2.4;
  ctx.beginPath(); ctx.moveTo(bx0, by0); ctx.lineTo(bx1, by1); ctx.stroke();
  if (n <= 60) {
    ctx.fillStyle = "#fff";
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.2;
    for (let i = 0; i < n; i++) {
      const [x, y] = map(pts[2 * i], pts[2 * i + 1]);
      ctx.beginPath(); ctx.arc(x, y, 3, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    }
  }
  ctx.globalAlpha = 1;
}

// Columns `chosen` of each motion's `rows` ({rows (K, c), s (K,) in [0, 1]}) against s, the
// `dashed` motion dashed with vertical lines at the ends of its `moves`; `labels[i]` names column
// i, `span` (seconds, or 0: progress) labels the horizontal axis. Returns {x(s), top, bottom} for
// the cursor.
export function plotAngles(ctx, width, height, motions, dashed, chosen, labels = null, span = 0) {
  let lo = Infinity, hi = -Infinity;
  for (const m of motions) for (const row of m.rows) for (const i of chosen) {
    if (Number.isFinite(row[i])) { lo = Math.min(lo, row[i]); hi = Math.max(hi, row[i]); }
  }
  if (!(hi > lo)) { lo -= 1; hi += 1; }
  const left = 48, right = width - 10, top = 10, bottom = height - 28;
  const x = (s) => left + s * (right - left);
  const y = (v) => bottom - (v - lo) / (hi - lo) * (bottom - top);
  ctx.strokeStyle = "#d5dae3"; ctx.lineWidth = 1;
  ctx.strokeRect(left, top, right - left, bottom - top);
  ctx.fillStyle = "#5b6478"; ctx.font = "11px system-ui, sans-serif";
  for (let t = 0; t <= 4; t++) {
    const v = lo + (hi - lo) * t / 4;
    ctx.fillText(v.toFixed(2), 4, y(v) + 4);
    ctx.fillText(span > 0 ? `${(span * t / 4).toFixed(2)} s` : (t / 4).toFixed(2), x(t / 4) - 10, bottom + 16);
  }
  if (dashed && dashed.moves) {  // ends of the planner's moves
    ctx.strokeStyle = "#8c959f"; ctx.setLineDash([2, 3]);
    for (const move of dashed.moves) {
      const sx = x(dashed.s[Math.min(move.end, dashed.s.length - 1)]);
      ctx.beginPath(); ctx.moveTo(sx, top); ctx.lineTo(sx, bottom); ctx.stroke();
      ctx.fillText(move.kind, sx + 2, top + 12);
    }
  }
  for (const m of motions) {
    const stride = Math.max(1, Math.floor(m.rows.length / (2 * (right - left))));  // at most 2 points per pixel
    ctx.setLineDash(m === dashed ? [6, 4] : []);
    chosen.forEach((i, c) => {
      ctx.strokeStyle = COLOURS[c % COLOURS.length];
      ctx.lineWidth = m === dashed ? 1.2 : 2;
      ctx.beginPath();
      let pen = false;
      for (let k = 0; k < m.rows.length; k += stride) {
        const v = m.rows[k][i];
        if (!Number.isFinite(v)) { pen = false; continue; }  // a singular sample: a gap
        const px = x(m.s[k]), py = y(v);
        if (!pen) ctx.moveTo(px, py); else ctx.lineTo(px, py);
        pen = true;
      }
      const last = m.rows.length - 1;
      if (Number.isFinite(m.rows[last][i])) ctx.lineTo(x(m.s[last]), y(m.rows[last][i]));
      ctx.stroke();
      if (m === motions[0] && Number.isFinite(m.rows[0][i])) {
        ctx.fillStyle = ctx.strokeStyle;
        ctx.fillText(labels ? labels[i] : `θ${i}`, left + 4, y(m.rows[0][i]) - 3);
      }
    });
  }
  ctx.setLineDash([]);
  return { x, top, bottom };
}

// An arrow from canvas point (x, y) along (dx, dy) pixels, with a head.
export function drawArrow(ctx, x, y, dx, dy, colour) {
  const size = Math.hypot(dx, dy);
  if (size < 2) return;
  ctx.strokeStyle = colour; ctx.fillStyle = colour; ctx.lineWidth = 1.8;
  ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + dx, y + dy); ctx.stroke();
  const ux = dx / size, uy = dy / size, head = Math.min(8, 0.4 * size);
  ctx.beginPath();
  ctx.moveTo(x + dx, y + dy);
  ctx.lineTo(x + dx - head * ux - 0.5 * head * uy, y + dy - head * uy + 0.5 * head * ux);
  ctx.lineTo(x + dx - head * ux + 0.5 * head * uy, y + dy - head * uy - 0.5 * head * ux);
  ctx.closePath(); ctx.fill();
}
