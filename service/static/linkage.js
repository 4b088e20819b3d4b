// Linkages in the viewer (api.md, "Linkages"): a linkage given by joints and links, drawn with its
// plates as polygons, its ground pins and its slots; joints dragged to redesign it; its circuits
// coloured on the input's range with their dead points; a plan animated, the dead points it passes
// marked with the links that line up. Everything comes from the service's own API (units: degrees).

import { COLOURS, clear } from "./draw.js";

const INK = "#1d2433", GROUND = "#57606a", DEAD = "#d1242f";

// The panel's state, exposed as window.nbarLinkage for the browser tests and the console.
export const linkage = {
  examples: [],       // GET /v1/mechanisms/examples
  description: null,  // the linkage being edited: {joints, links, inputs}
  topology: null,     // POST /v1/topology answer
  drawnBranch: null,  // the drawn assembly's {circuit, branch}
  plan: null,         // POST /v1/plan answer (with positions)
  frame: 0,
  deadShown: null,    // the dead point the frame shows, or null
  playing: false,
};
window.nbarLinkage = linkage;

function fit(canvas, points) {
  const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
  const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 1e-9);
  const pad = 0.25 * span;
  const box = { xmin: Math.min(...xs) - pad, xmax: Math.max(...xs) + pad, ymin: Math.min(...ys) - pad, ymax: Math.max(...ys) + pad };
  const s = Math.min(canvas.width / (box.xmax - box.xmin), canvas.height / (box.ymax - box.ymin));
  const ox = (canvas.width - s * (box.xmax - box.xmin)) / 2 - s * box.xmin;
  const oy = (canvas.height + s * (box.ymax - box.ymin)) / 2 + s * box.ymin;
  return { to: (x, y) => [ox + s * x, oy - s * y], from: (cx, cy) => [(cx - ox) / s, (oy - cy) / s] };
}

// Every frame's joint positions `{name: [x, y]}`: the drawing, or the plan's sample `k`.
function positionsAt(k) {
  const d = linkage.description;
  if (linkage.plan && linkage.plan.positions) {
    const row = linkage.plan.positions[k];
    return Object.fromEntries(linkage.plan.joint_names.map((n, i) => [n, row[i]]));
  }
  return Object.fromEntries(d.joints.map((j) => [j.name, j.at]));
}

function rotationOf(link, at) {
  // the link's turn from the drawing: the angle of its first two fixed joints now against as drawn
  const d = linkage.description;
  const fixed = link.joints.filter((n) => ((d.joints.find((j) => j.name === n).slider || {}).guide) !== link.name);
  if (fixed.length < 2) return 0;
  const [a, b] = fixed.map((n) => d.joints.find((j) => j.name === n).at);
  const [p, q] = fixed.map((n) => at[n]);
  return Math.atan2(q[1] - p[1], q[0] - p[0]) - Math.atan2(b[1] - a[1], b[0] - a[0]);
}

// The linkage at joint positions `at` on `ctx` through `map`; `hot` links drawn red (a dead point).
function drawLinkage(ctx, map, at, { colour = INK, hot = [], names = true } = {}) {
  const d = linkage.description;
  ctx.lineCap = "round"; ctx.lineJoin = "round";
  for (const link of d.links) {
    const pts = link.joints.map((n) => map.to(...at[n]));
    ctx.strokeStyle = hot.includes(link.name) ? DEAD : colour;
    ctx.lineWidth = hot.includes(link.name) ? 5 : 3;
    ctx.beginPath();
    pts.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    if (pts.length > 2) {  // a plate: a filled polygon
      ctx.closePath();
      ctx.fillStyle = "rgba(31, 111, 235, 0.12)";
      ctx.fill();
    }
    ctx.stroke();
  }
  for (const j of d.joints) {
    const [x, y] = map.to(...at[j.name]);
    if (j.slider) {  // the slot: a line through the joint along its axis (turned with a moving guide)
      const guide = j.slider.guide === "ground" ? null : d.links.find((l) => l.name === j.slider.guide);
      const turn = guide ? rotationOf(guide, at) : 0;
      const [ax, ay] = j.slider.axis;
      const n = Math.hypot(ax, ay);
      const c = Math.cos(turn), s = Math.sin(turn);
      const ux = (c * ax - s * ay) / n, uy = (s * ax + c * ay) / n;
      ctx.strokeStyle = GROUND; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]);
      ctx.beginPath(); ctx.moveTo(x - 400 * ux, y + 400 * uy); ctx.lineTo(x + 400 * ux, y - 400 * uy); ctx.stroke();
      ctx.setLineDash([]);
      ctx.strokeStyle = colour; ctx.lineWidth = 2;
      ctx.strokeRect(x - 8, y - 6, 16, 12);
    }
    if (j.ground) {
      ctx.fillStyle = GROUND;
      ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x - 8, y + 12); ctx.lineTo(x + 8, y + 12); ctx.closePath(); ctx.fill();
    }
    ctx.fillStyle = "#fff"; ctx.strokeStyle = colour; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(x, y, 4.5, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    if (names) { ctx.fillStyle = INK; ctx.font = "12px system-ui, sans-serif"; ctx.fillText(j.name, x + 7, y - 7); }
  }
}

function circuitColour(c) { return COLOURS[c % COLOURS.length]; }

// The input's range, one row per circuit: its ranges as bars in the circuit's colour, its dead
// points as black ticks, the drawn circuit marked.
function drawRanges(canvas, topology) {
  const ctx = clear(canvas);
  const circuits = topology.circuits;
  const all = circuits.flatMap((c) => Object.values(c.ranges)[0]).flat();
  const lo = Math.min(...all), hi = Math.max(...all);
  const left = 118, width = canvas.width - left - 10;
  const row = Math.min(26, (canvas.height - 20) / Math.max(circuits.length, 1));
  const x = (v) => left + (width * (v - lo)) / Math.max(hi - lo, 1e-9);
  ctx.font = "12px system-ui, sans-serif";
  circuits.forEach((c, i) => {
    const y = 10 + i * row;
    ctx.fillStyle = INK;
    ctx.fillText(`circuit ${c.id}${c.drawn ? " (drawn)" : ""}`, 4, y + row / 2 + 4);
    ctx.fillStyle = circuitColour(c.id);
    for (const [a, b] of Object.values(c.ranges)[0]) ctx.fillRect(x(a), y + 4, Math.max(x(b) - x(a), 2), row - 8);
    ctx.fillStyle = "#000";
    for (const p of c.dead_points) ctx.fillRect(x(p.value) - 1, y, 3, row);
  });
  ctx.fillStyle = "#5b6478";
  ctx.fillText(`${lo.toFixed(0)}°`, left, canvas.height - 2);
  ctx.fillText(`${hi.toFixed(0)}°`, left + width - 30, canvas.height - 2);
}

export class LinkagePanel {
  constructor({ $, api, showError, clearError }) {
    Object.assign(this, { $, api, showError, clearError, dragging: null, map: null });
    this.canvas = $("linkage-canvas");
    window.nbarLinkagePanel = this;
    this.ranges = $("linkage-ranges");
    $("linkage-example").addEventListener("change", () => this.choose($("linkage-example").value));
    $("linkage-topology-btn").addEventListener("click", () => this.run(() => this.topology()));
    $("linkage-plan-btn").addEventListener("click", () => this.run(() => this.planned()));
    $("linkage-play").addEventListener("click", () => this.play());
    $("linkage-scrubber").addEventListener("input", () => { this.stop(); this.show(+$("linkage-scrubber").value); });
    this.canvas.addEventListener("pointerdown", (e) => this.down(e));
    this.canvas.addEventListener("pointermove", (e) => this.move(e));
    this.canvas.addEventListener("pointerup", () => this.up());
    this.canvas.addEventListener("pointerleave", () => this.up());
  }

  async load() {
    const answer = await this.api("/v1/mechanisms/examples");
    linkage.examples = answer.examples;
    const select = this.$("linkage-example");
    select.innerHTML = "";
    for (const e of answer.examples) {
      const o = document.createElement("option");
      o.value = e.name; o.textContent = e.name; o.title = e.description;
      select.appendChild(o);
    }
    this.choose(answer.examples[0].name);
  }

  choose(name) {
    const example = linkage.examples.find((e) => e.name === name);
    linkage.description = JSON.parse(JSON.stringify(example.mechanism));
    this.$("linkage-description").textContent = example.description;
    this.reset();
  }

  reset() {
    linkage.plan = null; linkage.topology = null; linkage.drawnBranch = null; linkage.deadShown = null;
    this.stop();
    this.$("linkage-scrubber").disabled = true; this.$("linkage-play").disabled = true;
    this.$("linkage-report").textContent = "Press Circuits or Plan.";
    clear(this.ranges);
    this.map = null;
    this.draw();
  }

  async run(work) {
    this.clearError();
    try {
      this.$("linkage-status").textContent = await work();
    } catch (err) {
      this.$("linkage-status").textContent = "";
      this.showError(err.message);
    }
  }

  inputName() { return linkage.description.inputs[0].name; }

  async topology() {
    const d = linkage.description;
    const at = Object.fromEntries(d.joints.filter((j) => !j.ground).map((j) => [j.name, j.at]));
    linkage.topology = await this.api("/v1/topology", { body: { mechanism: d, units: "deg", configurations: [{ positions: at }] } });
    linkage.drawnBranch = linkage.topology.configurations[0];
    drawRanges(this.ranges, linkage.topology);
    const lines = linkage.topology.circuits.map((c) => {
      const turns = Object.values(c.full_turn)[0] ? "turns fully" : `ranges ${Object.values(c.ranges)[0].map(([a, b]) => `${a.toFixed(1)}..${b.toFixed(1)}°`).join(", ")}`;
      const dead = c.dead_points.map((p) => `${p.value.toFixed(2)}° (${p.joint}: ${p.links.join(", ")} in line)`).join("; ");
      return `circuit ${c.id}${c.drawn ? " (drawn)" : ""}: ${turns}${dead ? `; dead points ${dead}` : ""}`;
    });
    this.$("linkage-report").textContent = `mobility ${linkage.topology.mobility}, ${linkage.topology.circuits.length} circuits\n` + lines.join("\n");
    this.fillFlips();
    this.draw();
    return `${linkage.topology.circuits.length} circuits, certified`;
  }

  fillFlips() {
    const select = this.$("linkage-signs");
    const circuit = linkage.topology.circuits.find((c) => c.id === linkage.drawnBranch.circuit);
    const branch = circuit.branches.find((b) => b.id === linkage.drawnBranch.branch);
    select.innerHTML = "";
    const keep = document.createElement("option");
    keep.value = ""; keep.textContent = "the start's assembly";
    select.appendChild(keep);
    for (const [joint, sign] of Object.entries(branch.signs)) {
      const o = document.createElement("option");
      o.value = JSON.stringify({ [joint]: -sign }); o.textContent = `${joint} flipped`;
      select.appendChild(o);
    }
    select.disabled = false;
  }

  async planned() {
    if (!linkage.topology) await this.topology();
    const value = +this.$("linkage-target").value;
    const flip = this.$("linkage-signs").value;
    const goal = this.$("linkage-driven").checked ? { joints: { [this.inputName()]: value } }
      : { inputs: { [this.inputName()]: value }, signs: flip ? JSON.parse(flip) : "start" };
    const plan = await this.api("/v1/plan", { body: { mechanism: linkage.description, units: "deg", include: ["positions"], goal } });
    linkage.plan = plan;
    if (!plan.exists) {
      this.draw();
      return `no motion: ${plan.reason}`;
    }
    const scrub = this.$("linkage-scrubber");
    scrub.max = String(plan.path.length - 1); scrub.value = "0"; scrub.disabled = false;
    this.$("linkage-play").disabled = false;
    this.show(0);
    const passes = plan.dead_points.length ? `, through ${plan.dead_points.length} dead point${plan.dead_points.length > 1 ? "s" : ""}` : "";
    return `planned: ${plan.path.length} samples on circuit ${plan.circuit.start}${passes}`;
  }

  // frame `k` of the plan, with the dead point it is at (within two samples) marked
  show(k) {
    linkage.frame = k;
    this.$("linkage-scrubber").value = String(k);
    const dead = (linkage.plan.dead_points || []).find((p) => Math.abs(p.sample - k) <= 2) || null;
    linkage.deadShown = dead;
    this.$("linkage-frame").textContent = dead
      ? `sample ${k}: dead point at ${dead.input} = ${dead.value.toFixed(2)}°, links ${dead.links.join(" and ")} in line`
      : `sample ${k} of ${linkage.plan.path.length - 1}, ${this.inputName()} = ${linkage.plan.path[k][0].toFixed(1)}°`;
    this.draw();
  }

  play() {
    if (linkage.playing) { this.stop(); return; }
    linkage.playing = true;
    this.$("linkage-play").textContent = "Pause";
    const step = () => {
      if (!linkage.playing || !linkage.plan) { this.stop(); return; }
      const next = linkage.frame + 1;
      if (next >= linkage.plan.path.length) { this.stop(); return; }
      this.show(next);
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  }

  stop() { linkage.playing = false; this.$("linkage-play").textContent = "Play"; }

  draw() {
    const ctx = clear(this.canvas);
    const d = linkage.description;
    if (!d) return;
    const plan = linkage.plan && linkage.plan.exists ? linkage.plan : null;
    if (!this.map || this.dragging === null) {
      const pts = d.joints.map((j) => j.at);
      if (plan) for (const row of plan.positions) pts.push(...row);
      this.map = fit(this.canvas, pts);
    }
    const colour = linkage.drawnBranch ? circuitColour(linkage.drawnBranch.circuit) : INK;
    if (plan) {  // the moving joints' loci on the circuit, in its colour
      ctx.strokeStyle = colour; ctx.globalAlpha = 0.45; ctx.lineWidth = 1.2;
      plan.joint_names.forEach((_, i) => {
        ctx.beginPath();
        plan.positions.forEach((row, k) => { const [x, y] = this.map.to(...row[i]); if (k) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
        ctx.stroke();
      });
      ctx.globalAlpha = 1;
    }
    const at = plan ? positionsAt(linkage.frame) : positionsAt(0);
    drawLinkage(ctx, this.map, at, { colour, hot: linkage.deadShown ? linkage.deadShown.links : [] });
  }

  // dragging joints (with "drag joints" on): the description's drawn positions follow
  pixel(e) {
    const r = this.canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * this.canvas.width / r.width, (e.clientY - r.top) * this.canvas.height / r.height];
  }

  down(e) {
    if (!this.$("linkage-edit").checked || !linkage.description) return;
    const [cx, cy] = this.pixel(e);
    let best = null, bestDist = 12;
    for (const j of linkage.description.joints) {
      const [x, y] = this.map.to(...j.at);
      const dist = Math.hypot(x - cx, y - cy);
      if (dist < bestDist) { best = j; bestDist = dist; }
    }
    if (best) { this.stop(); this.dragging = best; linkage.plan = null; }
  }

  move(e) {
    if (this.dragging === null) return;
    const [x, y] = this.map.from(...this.pixel(e));
    this.dragging.at = [+x.toFixed(4), +y.toFixed(4)];
    this.draw();
  }

  up() {
    if (this.dragging === null) return;
    this.dragging = null;
    this.reset();
    this.run(() => this.topology());  // the circuits of the new design
  }
}
