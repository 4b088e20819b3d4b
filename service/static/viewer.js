// nbar viewer: the page's state, its controls and the animation. It calls this service's own
// API (relative URLs) and draws on canvases; no build step and no external resources. State
// lives in `viewer`, exposed as window.nbarViewer for the browser tests and the console.

import { ApiError, api as request } from "./api.js";
import { COLOURS, COMPONENT_COLOUR, LONG_COLOUR, clear, drawArrow, drawLinkage, plotAngles, toCanvas } from "./draw.js";
import { progressOf, sampleAt, viewBox } from "./geometry.js";
import { LinkagePanel } from "./linkage.js";
import { DEG, PivotEditor, defaultMechanism, drawCurve, drawPivots, jointNames, mechanismBody, normalise } from "./mechanism.js";
import { CONTACT, ObstacleEditor, amongFields, drawObstacles, newObstacle, obstaclesOf, plannerObstacles, withObstacles } from "./obstacles.js";

const $ = (id) => document.getElementById(id);
const api = (path, options = {}) => request(path, { ...options, key: $("api-key").value.trim() });
const MAX_PLOTTED_JOINTS = 12;
const MAX_DRAWN_LINKS = 2000;  // a 2,000-link path measured 26-37 MB of JSON; past that use the API or the CLI

const viewer = {
  presets: [],
  problem: null,      // {lengths, start, goal} as last sent (radians; with `mechanism` and `box` for a mechanism)
  topology: null,     // /v1/topology answer
  plan: null,         // {path (K, n), moves, s (K,) progress in [0, 1], body: the request as JSON}
  refined: null,      // {path (K', n), times, s (K',), status, metrics}
  noPath: null,       // {reason, certificate, searched} when the planner proved there is none (or found none)
  idleMap: null,      // the planned canvas's map while it shows start and goal (the obstacle editor's)
  progress: 0,
  playing: false,
  framesDrawn: 0,
  busy: false,
};
window.nbarViewer = viewer;

// ---------------------------------------------------------------- messages

function showError(message) {
  const box = $("error");
  box.textContent = message;
  box.hidden = false;
}

function clearError() { $("error").hidden = true; $("error").textContent = ""; }

function setStatus(text, cls = "") {
  const el = $("status");
  el.textContent = text;
  el.className = cls;
}

async function busy(label, work) {
  if (viewer.busy) return;
  viewer.busy = true;
  clearError();
  for (const id of ["topology-btn", "plan-btn", "refine-btn", "random-btn"]) $(id).disabled = true;
  const t0 = performance.now();
  setStatus(`${label}…`);
  try {
    const done = await work();
    setStatus(`${done} (${Math.round(performance.now() - t0)} ms)`, viewer.noPath ? "no-path" : "");
  } catch (err) {
    setStatus("");
    showError(err instanceof ApiError ? err.message : `${label} failed: ${err.message}`);
  } finally {
    viewer.busy = false;
    for (const id of ["topology-btn", "plan-btn", "refine-btn", "random-btn"]) $(id).disabled = false;
  }
}

// ---------------------------------------------------------------- the problem box

function readProblem() {
  let value;
  try {
    value = JSON.parse($("problem").value);
  } catch (err) {
    throw new Error(`the problem box is not valid JSON: ${err.message}`);
  }
  if (value === null || typeof value !== "object" || Array.isArray(value)) {
    throw new Error("the problem box must hold an object with `lengths`, `start` and `goal`, or a `mechanism`");
  }
  if (value.mechanism) {
    if (!Array.isArray(value.mechanism.pivots) || value.mechanism.pivots.length < 3) {
      throw new Error("`mechanism.pivots` must list at least 3 points [x, y]");
    }
    return normalise(value);
  }
  return value;
}

// The box of a mechanism problem, rewritten (after an edit or a new driven goal).
function writeMechanism(box) {
  $("problem").value = JSON.stringify(box, null, 1);
  resetMotion();
  syncDriveJoints(box.mechanism);
  drawIdle(normalise(box));
}

function syncDriveJoints(mech) {
  const select = $("drive-joint");
  const names = mech ? jointNames(mech) : [];
  const keep = select.value;
  select.replaceChildren(...names.map((name) => new Option(name, name, false, name === keep)));
}

function writeProblem(p) {
  const fmt = (a) => `[${a.map((x) => +x.toPrecision(17)).join(", ")}]`;
  $("problem").value = `{\n "lengths": ${fmt(p.lengths)},\n "start": ${fmt(p.start)},\n "goal": ${fmt(p.goal)}\n}`;
  resetMotion();
  drawIdle(p);
}

function options() {
  const num = (id) => ($(id).value.trim() === "" ? undefined : Number($(id).value));
  const out = { max_step: num("max-step") };
  if ($("strategy").value) out.strategy = $("strategy").value;
  const knots = num("knots");
  const velocity = num("velocity");
  const acceleration = num("acceleration");
  return { out, knots, limits: velocity !== undefined && acceleration !== undefined ? { velocity, acceleration } : undefined };
}

// The box a problem came from (a mechanism's is kept as `box`).
function boxOf(p) { return p.box || p; }

function planBody(p) {
  const { out } = options();
  if (p.mechanism) return mechanismBody(p, out);
  return { lengths: p.lengths, start: p.start, goal: p.goal, ...amongFields(p), ...out };
}

function refineBody(p) {
  const { out, knots, limits } = options();
  const body = p.mechanism ? mechanismBody(p, out) : { lengths: p.lengths, start: p.start, goal: p.goal, ...amongFields(p), ...out };
  if (knots !== undefined) body.knots = knots;
  if (limits) body.limits = limits;
  return body;
}

// ---------------------------------------------------------------- drawing

function longLinks() { return viewer.topology ? viewer.topology.long_links : []; }

function componentOf(index) {
  const reports = viewer.topology ? viewer.topology.configurations : [];
  return reports[index] ? reports[index].component : 0;
}

// Start bold, goal thin (as in the paper's Fig. 1), coloured by component when there are two.
function drawIdle(p, canvas = $("planned-canvas"), note = "") {
  const ctx = clear(canvas);
  if (p && p.mechanism && editor.active && canvas === $("planned-canvas")) {
    drawPivots(ctx, editor.map || editor.fit(), p.mechanism);
    return;
  }
  if (!p || !Array.isArray(p.lengths) || !Array.isArray(p.start)) return;
  const goal = Array.isArray(p.goal) ? p.goal : p.start;  // a driven goal is known once planned
  if (p.start.length !== p.lengths.length || goal.length !== p.lengths.length) return;
  p = { ...p, goal };
  const obstacles = obstaclesOf(boxOf(p));
  const map = toCanvas(canvas, withObstacles(viewBox(p.lengths, [[p.start], [p.goal]]), obstacles));
  if (canvas === $("planned-canvas")) viewer.idleMap = map;
  const contact = viewer.noPath && viewer.noPath.certificate ? viewer.noPath.certificate.obstacle : "";
  drawObstacles(ctx, map, obstacles, contact);
  const two = viewer.topology && viewer.topology.components === 2;
  const goalColour = two ? COMPONENT_COLOUR[componentOf(1)] : "#57606a";
  const startColour = two ? COMPONENT_COLOUR[componentOf(0)] : "#1d2433";
  drawLinkage(ctx, map, p.lengths, p.goal, { colour: goalColour, width: 1.5, alpha: 0.8, longLinks: longLinks(),
    longColour: two ? goalColour : LONG_COLOUR });
  drawLinkage(ctx, map, p.lengths, p.start, { colour: startColour, width: 3, longLinks: longLinks(),
    longColour: two ? startColour : LONG_COLOUR });
  ctx.font = "13px system-ui, sans-serif";
  const lines = note ? [[note, "#b42318"]] : [];
  if (two) {
    const name = (c) => (c > 0 ? "+1" : c < 0 ? "−1" : "?");
    lines.push([`start (bold): component ${name(componentOf(0))}`, startColour]);
    lines.push([`goal (thin): component ${name(componentOf(1))}`, goalColour]);
  } else {
    lines.push(["start bold, goal thin", "#57606a"]);
  }
  lines.forEach(([text, colour], k) => { ctx.fillStyle = colour; ctx.fillText(text, 10, 20 + 17 * k); });
}

function drawFrame() {
  const p = viewer.problem;
  if (!p) return;
  const views = [["planned-canvas", viewer.plan], ["refined-canvas", viewer.refined]];
  const labels = [];
  for (const [id, motion] of views) {
    const canvas = $(id);
    if (!motion) continue;
    const ctx = clear(canvas);
    const k = sampleAt(motion.s, viewer.progress);
    const least = motion.clearance;  // where the certified clearance is least: that obstacle and configuration in red
    drawObstacles(ctx, motion.map, obstaclesOf(boxOf(p)), least ? least.obstacle : "");
    if (least) drawLinkage(ctx, motion.map, p.lengths, motion.path[least.sample], { colour: CONTACT, width: 1.2, alpha: 0.5 });
    drawLinkage(ctx, motion.map, p.lengths, motion.path[motion.path.length - 1], { colour: "#8c959f", width: 1.2, alpha: 0.6 });
    drawLinkage(ctx, motion.map, p.lengths, motion.path[k], { colour: "#1d2433", width: p.lengths.length > 100 ? 1.2 : 2.5, longLinks: longLinks() });
    if (motion.dynamics && motion.dynamics.reactions) drawForces(ctx, motion, k);
    if (motion.coupler && p.mechanism) {  // coupler curves, the point where it is now
      const origin = p.mechanism.pivots[0];
      for (const [name, curve] of Object.entries(motion.coupler)) {
        drawCurve(ctx, motion.map, curve, origin);
        const [cx, cy] = motion.map(curve[k][0] - origin[0], curve[k][1] - origin[1]);
        ctx.fillStyle = "#8250df"; ctx.beginPath(); ctx.arc(cx, cy, 4, 0, 2 * Math.PI); ctx.fill();
        ctx.fillText(name, cx + 6, cy - 6);
      }
    }
    const time = motion.times ? ` t = ${motion.times[k].toFixed(2)} s` : "";
    labels.push(`${id === "planned-canvas" ? "planned" : "refined"} ${k + 1}/${motion.path.length}${time}`);
  }
  viewer.framesDrawn += 1;
  $("planned-canvas").dataset.frames = String(viewer.framesDrawn);
  $("frame-label").textContent = labels.join(" · ");
  $("scrubber").value = String(Math.round(viewer.progress * 1000));
  drawCursor();
}

// The pivot forces of sample `k` as arrows at the pivots, the largest over the motion a sixth of the canvas.
function drawForces(ctx, motion, k) {
  const forces = motion.dynamics.reactions;
  if (!motion.forceScale) {
    let top = 0;
    for (const row of forces) for (const [fx, fy] of row) top = Math.max(top, Math.hypot(fx, fy));
    motion.forceScale = top > 0 ? ctx.canvas.height / 6 / top : 0;
  }
  const L = viewer.problem.lengths;
  let x = 0, y = 0;
  const th = motion.path[k];
  for (let j = 0; j < L.length; j++) {  // pivot j (joint positions from joint 0)
    const [cx, cy] = motion.map(x, y);
    const [fx, fy] = forces[k][j];
    drawArrow(ctx, cx, cy, motion.forceScale * fx, -motion.forceScale * fy, "#bf8700");
    x += L[j] * Math.cos(th[j]); y += L[j] * Math.sin(th[j]);
  }
}

// ---------------------------------------------------------------- joint-angle plot

function plottedJoints(n, names = null) {
  const spec = $("joints").value.trim();
  const out = new Set();
  for (const part of spec.split(",")) {
    const named = names ? names.indexOf(part.trim()) : -1;
    if (named >= 0) { out.add(named); continue; }
    const m = part.trim().match(/^(\d+)(?:\s*-\s*(\d+))?$/);
    if (!m) continue;
    const a = Number(m[1]), b = m[2] === undefined ? a : Number(m[2]);
    for (let i = Math.min(a, b); i <= Math.max(a, b) && out.size < MAX_PLOTTED_JOINTS; i++) if (i < n) out.add(i);
  }
  if (!out.size) for (let i = 1; i < Math.min(n, 7); i++) out.add(i);
  return [...out].sort((a, b) => a - b);
}

const plotBuffer = document.createElement("canvas");  // the plot without its cursor
let plotImage = null;  // plotBuffer once it holds the current data
let plotFrame = null;  // {x(s), top, bottom}

function drawAnglePlot() {
  const canvas = $("angles-canvas");
  clear(canvas);
  plotBuffer.width = canvas.width;
  plotBuffer.height = canvas.height;
  const motions = [viewer.plan, viewer.refined].filter(Boolean);
  plotImage = null;
  if (!motions.length || !viewer.problem) return;
  const p = viewer.problem;
  const n = p.lengths.length;
  // a mechanism's plots speak its language: its named joint angles in its units, against time
  // once the refined motion is timed
  const named = p.mechanism && motions.every((m) => m.joints);
  const names = named ? jointNames(p.mechanism) : null;
  const unit = named && p.units === "deg" ? "°" : "rad";
  const timed = viewer.refined && viewer.refined.times && viewer.refined.times[viewer.refined.times.length - 1] > 0;
  const span = timed ? viewer.refined.times[viewer.refined.times.length - 1] : 0;
  const series = motions.map((m) => ({ ...m, rows: named ? m.joints : m.path, s: timed && m.times ? m.times.map((t) => t / span) : m.s }));
  const chosen = plottedJoints(n, names);
  plotFrame = plotAngles(clear(plotBuffer), canvas.width, canvas.height, series, series[0] === viewer.plan ? series[0] : null,
    chosen, names, span);
  plotFrame.span = span;
  $("angles-title").textContent = `${named ? "Joint angles" : "Link angles"} (${unit}) against ${timed ? "time (the refined motion; planned by progress)" : "progress along the motion"}`;
  $("legend").replaceChildren(document.createTextNode(`${named ? "joints" : "angles"} plotted (of ${n}): `), ...chosen.map((i, c) => {
    const el = document.createElement("span");
    el.style.color = COLOURS[c % COLOURS.length];
    el.textContent = `${names ? names[i] : `θ${i}`} `;
    return el;
  }));
  plotImage = plotBuffer;
  drawCursor();
  drawTorques();
}

// The refined motion's motor torques against time, one line per motor.
function drawTorques() {
  const r = viewer.refined;
  const d = r && r.dynamics;
  $("torques-figure").hidden = !d;
  if (!d) return;
  const canvas = $("torques-canvas");
  const span = r.times[r.times.length - 1];
  const rows = d.torques.map((row) => row.map((v) => (v === null ? NaN : v)));
  const motion = { rows, s: r.times.map((t) => t / (span || 1)) };
  plotAngles(clear(canvas), canvas.width, canvas.height, [motion], null, d.actuated.map((_, i) => i), d.actuated, span);
}

function drawCursor() {
  if (!plotImage || !plotFrame) return;
  const ctx = clear($("angles-canvas"));
  ctx.drawImage(plotImage, 0, 0);
  const r = viewer.refined;  // on a time axis, the refined motion's current sample's time
  const at = plotFrame.span && r ? r.times[sampleAt(r.s, viewer.progress)] / plotFrame.span : viewer.progress;
  const sx = plotFrame.x(at);
  ctx.strokeStyle = "#d1242f"; ctx.lineWidth = 1.5;
  ctx.beginPath(); ctx.moveTo(sx, plotFrame.top); ctx.lineTo(sx, plotFrame.bottom); ctx.stroke();
}

// ---------------------------------------------------------------- motion state

function motionFrom(path, extra = {}) {
  return { path, s: progressOf(path), ...extra };
}

// A path answer's angles in radians (a mechanism's answers are in its units).
function radians(p, rows) {
  if (!p.mechanism || p.units !== "deg") return rows;
  return rows.map((row) => row.map((x) => x * DEG));
}

function showLimits(answer) {
  const el = $("limits-note");
  if (!answer || !answer.limits || !viewer.problem || !viewer.problem.mechanism) { el.hidden = true; return; }
  const v = answer.limits.violations;
  el.hidden = false;
  el.className = v.length ? "bad" : "";
  el.textContent = v.length
    ? `joint limits broken: ${v.slice(0, 3).map((x) => `${x.joint} at sample ${x.sample} (${x.value.toFixed(2)} past ${x.limit})`).join("; ")}`
    : "joint limits kept";
}

function fitMaps() {
  const p = viewer.problem;
  const lists = [viewer.plan, viewer.refined].filter(Boolean).map((m) => m.path);
  if (!lists.length) return;
  const box = withObstacles(viewBox(p.lengths, lists), obstaclesOf(boxOf(p)));
  if (viewer.plan) viewer.plan.map = toCanvas($("planned-canvas"), box);
  if (viewer.refined) viewer.refined.map = toCanvas($("refined-canvas"), box);
}

function resetMotion() {
  stop();
  viewer.plan = viewer.refined = viewer.noPath = viewer.topology = null;
  viewer.progress = 0;
  plotImage = null;
  clear($("planned-canvas")); clear($("refined-canvas")); clear($("angles-canvas"));
  $("torques-figure").hidden = true;
  for (const id of ["plan-csv", "refine-csv", "refine-jt", "play-btn", "scrubber"]) $(id).disabled = true;
  $("frame-label").textContent = "";
  $("planned-caption").textContent = "";
  $("refined-caption").textContent = "";
  $("legend").textContent = "";
  $("limits-note").hidden = true;
  $("topology").textContent = "Press Topology or Plan.";
  $("topology").className = "hint";
}

function motionsChanged() {
  fitMaps();
  const any = viewer.plan || viewer.refined;
  $("play-btn").disabled = !any;
  $("scrubber").disabled = !any;
  $("plan-csv").disabled = !viewer.plan;  // a plan has no times: no JointTrajectory
  $("refine-csv").disabled = $("refine-jt").disabled = !viewer.refined;
  drawAnglePlot();
  drawFrame();
}

// ---------------------------------------------------------------- animation

let lastTick = null;

function duration() {
  const r = viewer.refined;
  return r && r.times && r.times[r.times.length - 1] > 0 ? r.times[r.times.length - 1] * 1000 : 4000;
}

function tick(now) {
  if (!viewer.playing) return;
  if (lastTick !== null) viewer.progress = Math.min(1, viewer.progress + (now - lastTick) / duration());
  lastTick = now;
  drawFrame();
  if (viewer.progress >= 1) { stop(); return; }
  requestAnimationFrame(tick);
}

function play() {
  if (viewer.progress >= 1) viewer.progress = 0;
  viewer.playing = true;
  lastTick = null;
  $("play-btn").textContent = "Pause";
  requestAnimationFrame(tick);
}

function stop() {
  viewer.playing = false;
  $("play-btn").textContent = "Play";
}

// ---------------------------------------------------------------- actions

function showTopology(t) {
  const el = $("topology");
  el.className = "";
  el.replaceChildren();
  const head = document.createElement("div");
  head.className = "kind";
  head.textContent = `${t.kind}: ${t.components} component${t.components === 1 ? "" : "s"}`
    + (t.dimension === null ? "" : `, dimension ${t.dimension}`);
  const long = document.createElement("div");
  long.textContent = t.long_links.length
    ? `long links: ${t.long_links.join(", ")} (drawn orange)` : "no three long links";
  const note = document.createElement("div");
  note.className = "hint";
  note.textContent = t.note;
  el.append(head, long, note);
  if (t.configurations.length === 2) {
    const comp = (r) => (r.valid ? (r.component ? `component ${r.component > 0 ? "+1" : "−1"}` : "valid") : `does not close (residual ${r.residual.toExponential(1)})`);
    const cfg = document.createElement("div");
    cfg.textContent = `start: ${comp(t.configurations[0])}; goal: ${comp(t.configurations[1])}`;
    el.append(cfg);
  }
  t.configurations.forEach((r, k) => {
    if (!r.winding) return;
    const line = document.createElement("div");
    line.className = "among";
    const winding = Object.entries(r.winding).map(([name, w]) => `${name} ${w}`).join(", ");
    line.textContent = `${k === 0 ? "start" : "goal"} among obstacles: clearance ${r.clearance === null ? "-" : r.clearance.toPrecision(3)}`
      + (winding ? `, winding numbers ${winding}` : "");
    el.append(line);
  });
}

async function fetchTopology(p) {
  const configurations = Array.isArray(p.goal) ? [p.start, p.goal] : [p.start];
  const among = amongFields(boxOf(p));
  if (among.obstacles) among.obstacles = plannerObstacles(boxOf(p));
  const t = await api("v1/topology", { body: { lengths: p.lengths, configurations, ...among } });
  viewer.topology = t;
  showTopology(t);
  return t;
}

async function doTopology() {
  const p = readProblem();
  resetMotion();
  viewer.problem = p;
  const t = await fetchTopology(p);
  drawIdle(p);
  return `topology: ${t.kind}`;
}

function checkDrawable(p) {
  const n = Array.isArray(p.lengths) ? p.lengths.length : 0;
  if (n > MAX_DRAWN_LINKS) {
    throw new Error(`this page draws motions of up to ${MAX_DRAWN_LINKS} links and the problem has ${n}: `
      + "use POST v1/plan or `nbar plan` for it (Topology works at any size)");
  }
}

async function doPlan() {
  const p = readProblem();
  checkDrawable(p);
  resetMotion();
  viewer.problem = p;
  await fetchTopology(p);
  const res = await api("v1/plan", { body: planBody(p) });
  if (!res.exists) {
    viewer.noPath = { reason: res.reason, certificate: res.certificate || null, searched: res.searched || null };
    drawIdle(p, $("planned-canvas"), noPathNote(res));
    $("planned-caption").textContent = "start bold, goal thin, coloured by component";
    return `${res.exists === null ? "no path found" : "no path"}: ${res.reason}`;
  }
  const path = radians(p, res.path);
  if (p.mechanism) p.goal = path[path.length - 1];
  viewer.plan = motionFrom(path, { moves: res.moves, body: JSON.stringify(planBody(p)), coupler: res.coupler_points,
    clearance: res.clearance || null, joints: res.joint_angles || null });
  showLimits(res);
  $("planned-caption").textContent = `${res.path.length} samples, ${res.moves.length} moves (${[...new Set(res.moves.map((m) => m.kind))].join(", ")})`
    + clearanceText(res.clearance);
  motionsChanged();
  return `planned: ${res.path.length} samples`;
}

// "certified clearance 0.012 (link 2, boss)" for an answer among obstacles.
function clearanceText(c) {
  return c ? `, certified clearance ${c.min.toPrecision(3)} (link ${c.link}, ${c.obstacle}, step ${c.sample})` : "";
}

// The canvas note of a plan without a path: what the certificate says, or what was searched.
function noPathNote(res) {
  const c = res.certificate;
  if (c && c.kind === "winding") return `no path: winds ${c.start} times about ${c.obstacle} at start, ${c.goal} at goal`;
  if (c && c.kind === "component") return "no path: start and goal in different components";
  if (res.exists === null && res.searched) {
    const s = res.searched;
    return s.guarantee === "resolution" ? `no path found on a grid of ${s.resolution} cells per diagonal` : `no path found (${s.method}, ${s.seconds.toFixed(1)} s)`;
  }
  return "no path";
}

async function doRefine() {
  const stale = !viewer.plan || viewer.problem === null || viewer.plan.body !== JSON.stringify(planBody(readProblemKeepingGoal()));
  if (stale) {  // plan first, with the options the refinement will use
    await doPlan();
    if (!viewer.plan) return `no path: ${viewer.noPath ? viewer.noPath.reason : ""}`;
  }
  const p = viewer.problem;
  setStatus("refining…");
  const res = await api("v1/refine", { body: refineBody(p) });
  if (res.status === "no_path") return `no path: ${res.message}`;
  viewer.refined = motionFrom(radians(p, res.path), { times: res.times, status: res.status, metrics: res.metrics,
    coupler: res.coupler_points, clearance: res.clearance || null, joints: res.joint_angles || null,
    dynamics: res.dynamics || null });
  showLimits(res);
  const m = res.metrics;
  const fmt = (v) => (typeof v === "number" ? v.toPrecision(3) : v);
  $("refined-caption").textContent = `${res.status}, ${res.path.length} samples`
    + (res.times ? `, ${res.times[res.times.length - 1].toFixed(2)} s` : "")
    + (m.smoothness_before !== undefined ? `, smoothness ${fmt(m.smoothness_before)} → ${fmt(m.smoothness_after)}` : "")
    + clearanceText(res.clearance);
  motionsChanged();
  return `refined: ${res.status}${res.message ? ` (${res.message})` : ""}`;
}

// The box's problem with the goal the last plan found for a driven goal (so that refining does
// not see a new problem).
function readProblemKeepingGoal() {
  const p = readProblem();
  if (p.mechanism && viewer.problem && viewer.problem.mechanism) p.goal = viewer.problem.goal;
  return p;
}

async function download(kind, format) {
  const p = viewer.problem;
  const body = kind === "plan" ? planBody(p) : refineBody(p);
  const data = await api(`v1/${kind}`, { body, format });
  const text = typeof data === "string" ? data : JSON.stringify(data);
  const blob = new Blob([text], { type: format === "csv" ? "text/csv" : "application/json" });
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = `nbar-${kind === "plan" ? "planned" : "refined"}.${format === "csv" ? "csv" : "joint_trajectory.json"}`;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  return `downloaded ${a.download}`;
}

// The option inputs start with the service's defaults (one source: the API), editable from there.
function applyDefaults(d) {
  $("max-step").value = String(d.max_step);
  $("knots").value = String(d.knots);
  $("strategy").replaceChildren(...d.strategies.map((name) => new Option(name, name, false, name === d.strategy)));
}

async function loadPresets() {
  const res = await api("v1/examples");
  applyDefaults(res.defaults);
  viewer.presets = res.presets;
  const select = $("preset");
  select.replaceChildren(...res.presets.map((pr) => {
    const o = document.createElement("option");
    o.value = pr.name;
    o.textContent = `${pr.name} (${pr.lengths.length} links)`;
    return o;
  }), new Option("(random or edited)", "custom"));
  choosePreset(res.presets[0].name);
}

function choosePreset(name) {
  const pr = viewer.presets.find((x) => x.name === name);
  if (!pr) return;
  $("preset").value = name;
  $("preset-description").textContent = pr.description;
  writeProblem(pr);
  viewer.problem = { lengths: pr.lengths, start: pr.start, goal: pr.goal };
}

async function doRandom() {
  const n = $("random-n").value;
  const family = $("random-family").value;
  const r = await api(`v1/random?n=${encodeURIComponent(n)}&family=${encodeURIComponent(family)}`);
  $("preset").value = "custom";
  $("preset-description").textContent = `random ${r.family} ${r.lengths.length}-bar, seed ${r.seed}`;
  writeProblem(r);
  viewer.problem = { lengths: r.lengths, start: r.start, goal: r.goal };
  return `drew a random ${r.family} problem (seed ${r.seed})`;
}

function wire() {
  $("preset").addEventListener("change", (e) => { clearError(); choosePreset(e.target.value); });
  $("random-btn").addEventListener("click", () => busy("drawing", doRandom));
  $("topology-btn").addEventListener("click", () => busy("topology", doTopology));
  $("plan-btn").addEventListener("click", () => busy("planning", doPlan));
  $("refine-btn").addEventListener("click", () => busy("refining", doRefine));
  $("play-btn").addEventListener("click", () => (viewer.playing ? stop() : play()));
  $("scrubber").addEventListener("input", (e) => { stop(); viewer.progress = Number(e.target.value) / 1000; drawFrame(); });
  $("joints").addEventListener("change", drawAnglePlot);
  $("problem").addEventListener("change", () => {
    resetMotion();
    $("preset").value = "custom";
    try { const p = readProblem(); syncDriveJoints(p.mechanism); drawIdle(p); } catch (_) { /* shown on the next action */ }
  });
  $("mech-new").addEventListener("click", () => {
    clearError();
    $("preset").value = "custom";
    $("preset-description").textContent = "a crank-rocker four-bar: drag its pivots, pick the driven joint and its angle";
    writeMechanism(defaultMechanism());
  });
  $("mech-edit").addEventListener("change", (e) => {
    editor.active = e.target.checked;
    editor.map = null;
    try { drawIdle(readProblem()); } catch (err) { showError(err.message); }
  });
  $("drive-btn").addEventListener("click", () => {
    clearError();
    try {
      const box = JSON.parse($("problem").value);
      if (!box.mechanism) throw new Error("a driven goal needs a mechanism: press New four-bar or write one");
      const name = $("drive-joint").value;
      const start = normalise(box);
      const scale = box.units === "deg" ? 1 : DEG;  // the target input is in degrees
      box.goal = { joints: { [name]: Number($("drive-target").value) * scale } };
      writeMechanism(box);
      viewer.problem = start;
    } catch (err) { showError(err.message); }
  });
  for (const [id, kind, format] of [["plan-csv", "plan", "csv"], ["refine-csv", "refine", "csv"],
    ["refine-jt", "refine", "joint_trajectory"]]) {
    $(id).addEventListener("click", () => busy("exporting", () => download(kind, format)));
  }
  $("obstacle-edit").addEventListener("change", (e) => {
    obstacleEditor.active = e.target.checked;
    if (e.target.checked && $("mech-edit").checked) { $("mech-edit").checked = false; editor.active = false; }
    try { drawIdle(readProblem()); } catch (err) { showError(err.message); }
  });
  $("mech-edit").addEventListener("change", () => {
    if ($("mech-edit").checked) { $("obstacle-edit").checked = false; obstacleEditor.active = false; }
  });
  for (const [id, kind] of [["add-disc", "disc"], ["add-polygon", "polygon"]]) {
    $(id).addEventListener("click", () => {
      clearError();
      try { addObstacle(kind); } catch (err) { showError(err.message); }
    });
  }
  const linkages = new LinkagePanel({ $, api, showError, clearError });
  const presets = () => busy("loading presets", async () => { await loadPresets(); await linkages.load(); return "ready"; });
  $("api-key").addEventListener("change", () => { if (!viewer.presets.length) presets(); });
  presets();
}

// A disc or pentagon in the middle of the start's drawing, a twentieth of the chain's length across.
function addObstacle(kind) {
  const box = JSON.parse($("problem").value);
  const p = readProblem();
  if (!Array.isArray(p.lengths)) throw new Error("obstacles need a problem: lengths, start and goal, or a mechanism");
  drawIdle(p);
  const map = viewer.idleMap;
  const [cx, cy] = map.from($("planned-canvas").width / 2, $("planned-canvas").height / 2);
  const [ox, oy] = box.mechanism ? box.mechanism.pivots[0] : [0, 0];
  const size = 0.05 * p.lengths.reduce((a, b) => a + b, 0);
  box.obstacles = [...(box.obstacles || []), newObstacle(kind, [cx + ox, cy + oy], size, `${kind}${(box.obstacles || []).length}`)];
  $("problem").value = JSON.stringify(box, null, 1);
  $("preset").value = "custom";
  resetMotion();
  drawIdle(readProblem());
}

const obstacleEditor = new ObstacleEditor(document.getElementById("planned-canvas") || document.createElement("canvas"), {
  get: () => JSON.parse($("problem").value),
  set: (box) => { $("problem").value = JSON.stringify(box, null, 1); },
  done: () => { resetMotion(); try { drawIdle(readProblem()); } catch (_) { /* shown on the next action */ } },
  draw: () => { try { drawIdle(readProblem()); } catch (_) { /* an edit in progress */ } },
  map: () => viewer.idleMap,
});

const editor = new PivotEditor(document.getElementById("planned-canvas") || document.createElement("canvas"), {
  get: () => JSON.parse($("problem").value).mechanism.pivots,
  set: (pivots) => {
    const box = JSON.parse($("problem").value);
    box.mechanism.pivots = pivots;
    $("problem").value = JSON.stringify(box, null, 1);
  },
  done: () => { const box = JSON.parse($("problem").value); writeMechanism(box); },
  draw: () => { try { drawIdle(readProblem()); } catch (_) { /* an edit in progress */ } },
});

document.addEventListener("DOMContentLoaded", wire);
