// Linkages in the viewer (api.md, "Linkages"): a linkage given by joints and links, drawn with its
// plates as polygons, its ground pins and its slots; joints dragged to redesign it; its circuits
// coloured on the input's range with their dead points; a plan animated, the dead points it passes
// marked with the links that line up; the motion timed (refine, with unit masses and gravity), its
// input's torque or force plotted over time and the pin forces drawn as arrows on the animated
// linkage. Everything comes from the service's own API (units: degrees).

import { COLOURS, clear, drawArrow, plotAngles } from "./draw.js";

const INK = "#1d2433", GROUND = "#57606a", DEAD = "#d1242f";

// The panel's state, exposed as window.nbarLinkage for the browser tests and the console.
export const linkage = {
  examples: [],       // GET /v1/mechanisms/examples
  description: null,  // the linkage being edited: {joints, links, inputs}
  topology: null,     // POST /v1/topology answer
  drawnBranch: null,  // the drawn assembly's {circuit, branch}
  plan: null,         // POST /v1/plan answer (with positions), or POST /v1/refine's (timed, with dynamics)
  timed: false,       // whether `plan` is a timed refinement
  arrows: 0,          // pin-force arrows drawn in the last frame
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
    $("linkage-time-btn").addEventListener("click", () => this.run(() => this.timedMotion()));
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
    linkage.plan = null; linkage.timed = false; linkage.topology = null; linkage.drawnBranch = null; linkage.deadShown = null;
    clear(this.$("linkage-torque"));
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

  goal() {
    const value = +this.$("linkage-target").value;
    const flip = this.$("linkage-signs").value;
    return this.$("linkage-driven").checked ? { joints: { [this.inputName()]: value } }
      : { inputs: { [this.inputName()]: value }, signs: flip ? JSON.parse(flip) : "start" };
  }

  async planned() {
    if (!linkage.topology) await this.topology();
    const plan = await this.api("/v1/plan", { body: { mechanism: linkage.description, units: "deg", include: ["positions"],
                                                      goal: this.goal() } });
    linkage.plan = plan; linkage.timed = false;
    clear(this.$("linkage-torque"));
    if (!plan.exists) {
      this.draw();
      return `no motion: ${plan.reason}`;
    }
    this.scrubFrom(plan);
    const passes = plan.dead_points.length ? `, through ${plan.dead_points.length} dead point${plan.dead_points.length > 1 ? "s" : ""}` : "";
    return `planned: ${plan.path.length} samples on circuit ${plan.circuit.start}${passes}`;
  }

  // refine: the planned motion timed (60 °/s and 120 °/s² on every angle), every link given a unit
  // mass at its middle, under gravity; the input's torque or force plotted, the pin forces animated
  async timedMotion() {
    if (!linkage.topology) await this.topology();
    const d = linkage.description;
    const inertia = Object.fromEntries(d.links.map((l) => [l.name, { mass: 1.0, com: [0.5, 0.0], inertia: 0.01 }]));
    const mechanism = { ...d, inertia, gravity: [0.0, -9.81] };
    const answer = await this.api("/v1/refine", { body: { mechanism, units: "deg", include: ["positions", "reactions", "torques"],
                                                          goal: this.goal(), limits: { velocity: 60.0, acceleration: 120.0 } } });
    linkage.plan = answer; linkage.timed = true;
    if (!answer.path) {
      this.draw();
      return `no motion: ${answer.message}`;
    }
    this.scrubFrom(answer);
    this.plotTorque(answer);
    const dyn = answer.dynamics;
    const unit = d.inputs[0].crank ? "N·m" : "N";
    const peak = dyn ? dyn.motors[0].peak_torque : NaN;
    return `timed: ${answer.times[answer.times.length - 1].toFixed(2)} s (${answer.status}); ${this.inputName()} peak ${peak.toFixed(2)} ${unit}`;
  }

  plotTorque(answer) {
    const canvas = this.$("linkage-torque");
    const ctx = clear(canvas);
    const dyn = answer.dynamics;
    if (!dyn) return;
    const span = answer.times[answer.times.length - 1];
    const s = answer.times.map((t) => (span > 0 ? t / span : 0));
    const rows = dyn.torques.map((r) => r.map((v) => (v === null ? NaN : v)));
    const units = linkage.description.inputs.map((i) => (i.crank ? "N·m" : "N"));
    plotAngles(ctx, canvas.width, canvas.height, [{ s, rows }], null, dyn.actuated.map((_, i) => i),
               dyn.actuated.map((n, i) => `${n} [${units[i]}]`), span);
    this.$("linkage-torque-caption").textContent = `${dyn.actuated.join(", ")}: torque or force over ${span.toFixed(2)} s; ` +
      `the pin forces drawn as arrows on the animated linkage`;
  }

  scrubFrom(plan) {
    const scrub = this.$("linkage-scrubber");
    scrub.max = String(plan.path.length - 1); scrub.value = "0"; scrub.disabled = false;
    this.$("linkage-play").disabled = false;
    this.map = null;
    this.show(0);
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
    if (linkage.timed) {
      const tau = linkage.plan.dynamics ? linkage.plan.dynamics.torques[k][0] : null;
      this.$("linkage-frame").textContent += `, t = ${linkage.plan.times[k].toFixed(2)} s` +
        (tau === null ? " (the input cannot drive it here)" : `, ${this.inputName()} torque or force ${tau.toFixed(2)}`);
    }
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
    linkage.arrows = plan && linkage.timed ? this.drawForces(ctx, plan, at) : 0;
  }

  // the pin forces of the frame as arrows at the joints (the force on each pin's first link there),
  // the largest over the motion a sixth of the canvas; returns how many were drawn
  drawForces(ctx, answer, at) {
    const dyn = answer.dynamics;
    if (!dyn || !dyn.reactions) return 0;
    if (!answer.forceScale) {
      let top = 0;
      for (const row of dyn.reactions) for (const f of row) if (f && f[0] !== null) top = Math.max(top, Math.hypot(f[0], f[1]));
      answer.forceScale = top > 0 ? this.canvas.height / 6 / top : 0;
    }
    const row = dyn.reactions[linkage.frame];
    let drawn = 0;
    const seen = new Set();
    dyn.pins.forEach(([joint], r) => {
      if (seen.has(joint) || !row[r] || row[r][0] === null) return;
      seen.add(joint);
      const [cx, cy] = this.map.to(...at[joint]);
      drawArrow(ctx, cx, cy, answer.forceScale * row[r][0], -answer.forceScale * row[r][1], "#bf8700");
      drawn += 1;
    });
    return drawn;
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
