// A mission's page: where it is (timeline, its phases, progress), how it ended (verdict, the
// paper's numbers), what it did (plots that grow as states arrive; a robot with reaction wheels:
// their speeds and torques and the carrier's attitude error too), its files, and what to do next
// (Cancel, Run again with changes, Compare, Delete, the 3D view); a mission in orbit, its orbit
// panel and path in LVLH (mission-orbit.js); a mission with a coverage, its Coverage panel
// (mission-coverage.js). Live through the mission's SSE stream.
import { api } from "./api.js";
import { go } from "./nav.js";
import { activityBadge, ACTIVE, bytes, deg, fixed, mm, num, rtf, seconds, statusBadge, TERMINAL, verdictBadge, verdictWords, when } from "./format.js";
import { createRef, html, nothing, ref, render } from "./html.js";
import { Chart, COLORS } from "./plots.js";
import { inOrbit, orbitPanel } from "./mission-orbit.js";
import { coveragePanel } from "./mission-coverage.js";
import { liveCoverage } from "./coverage.js";
import { robotInfo, systemInfo } from "./system-info.js";
import { DEG } from "./rotation.js";
import { segmentLabel, Trace } from "./trace.js";

const STEPS = ["accepted", "planned", "running"];
const RANK = Object.fromEntries(["submitted", "accepted", "queued", "planned", "running"].map((k, i) => [k, i]));
let s = null;

export async function mount(el, route) {
  const id = decodeURIComponent(route.parts[1]);
  document.title = `${id} · Flyalong`;
  s = { el, id, m: null, error: null, trace: null, simTime: null, planDuration: null, stream: null,
    charts: {}, refs: { joints: createRef(), drift: createRef(), clearance: createRef(), tracking: createRef(),
      torques: createRef(), wheels: createRef(), wheelTorques: createRef(), attitude: createRef() },
    robot: null, system: null, action: "", view3d: null, recording: null, finishedSeries: false, timers: [],
    drawn: -1, shown: 0, orbit: null, coverage: null, coverageImage: { state: "loading", note: "", tries: 0 } };
  const mine = s;
  draw();
  try {
    mine.m = await api(`/missions/${encodeURIComponent(id)}`);
  } catch (err) {
    mine.error = err;
    draw();
    return () => { s = null; };
  }
  if (mine !== s) return undefined;
  systemInfo().then((x) => { mine.system = x; draw(); }).catch(() => {});
  mine.robot = await robotInfo(mine.m.robot);
  mine.trace = new Trace(mine.m.spec, dof());
  draw();
  loadOrbit(mine);
  await loadSeries(mine);
  redraw(mine); // at once, not at the next tick
  if (!TERMINAL.includes(mine.m.status)) follow(mine);
  else settle(mine);
  mine.timers.push(setInterval(() => redraw(mine), 400));
  return () => {
    mine.stream?.close();
    mine.timers.forEach(clearInterval);
    Object.values(mine.charts).forEach((c) => c.destroy());
    if (s === mine) s = null;
  };
}

const dof = () => s.robot?.dof || (s.m.spec.initial.joints_deg || s.m.spec.initial.joints || []).length;

async function loadSeries(mine, fresh = false) {
  try {
    const series = await api(`/missions/${encodeURIComponent(mine.id)}/series?points=3000`);
    if (mine !== s) return;
    const seen = mine.trace;
    if (fresh) mine.trace = new Trace(mine.m.spec, dof());
    mine.trace.addSeries(series);
    if (fresh) mine.trace.adoptWheels(seen); // a series without the wheels' columns: the live ones stay
    mine.planDuration = series.plan_duration ?? mine.planDuration;
    mine.finishedSeries = series.finished;
    if (mine.trace.t.length) mine.simTime = Math.max(mine.simTime ?? 0, mine.trace.last);
  } catch {
    // no recording (yet): the live states fill the plots
  }
}

// A mission in orbit: its figures, and its path in LVLH once the plan is recorded (asked again
// when the planned event comes, and at the end: the recorder may have it a moment after).
async function loadOrbit(mine) {
  if (!inOrbit(mine.m.spec) || mine.orbit?.path) return;
  try {
    const view = await api(`/missions/${encodeURIComponent(mine.id)}/orbit`);
    if (mine !== s) return;
    mine.orbit = view;
    draw();
  } catch {
    // the panel says the API has not answered; the rest of the page does not need it
  }
}

// The event stream: events after those the page has, and 10 states a second.
function follow(mine) {
  const last = mine.m.events.length ? mine.m.events[mine.m.events.length - 1].seq : 0;
  const es = new EventSource(`/missions/${encodeURIComponent(mine.id)}/events?states=10&after=${last}`);
  mine.stream = es;
  es.onmessage = (e) => {
    const event = JSON.parse(e.data);
    const seq = Number(e.lastEventId);
    if (mine.m.events.some((r) => r.seq === seq)) return;
    mine.m.events.push({ seq, received: new Date().toISOString(), event });
    if (event.activity && !TERMINAL.includes(mine.m.status)) mine.m.activity = event.activity;
    if (TERMINAL.includes(event.kind) && !TERMINAL.includes(mine.m.status)) {
      mine.m.status = event.kind;
      mine.m.activity = null;
      mine.m.reason = event.reason;
      mine.m.verdict = event.verdict ?? mine.m.verdict;
      if (mine.action.startsWith("Cancel requested")) mine.action = ""; // it has: the status says so
      es.close();
      settle(mine);
    } else if (RANK[event.kind] > (RANK[mine.m.status] ?? -1)) {
      mine.m.status = event.kind;
    }
    if (event.sim_time != null) mine.simTime = Math.max(mine.simTime ?? 0, event.sim_time);
    if (event.kind === "planned" && mine.planDuration == null) loadSeries(mine);
    if (event.kind === "planned" || event.kind === "running") loadOrbit(mine);
    draw();
  };
  es.addEventListener("state", (e) => {
    const state = JSON.parse(e.data);
    mine.trace.addRobotState(state);
    mine.simTime = Math.max(mine.simTime ?? 0, state.t);
  });
  es.addEventListener("clearance", (e) => {
    const c = JSON.parse(e.data);
    mine.trace.addClearance(c.t, c.min_distance);
  });
  es.addEventListener("coverage", (e) => {
    mine.coverage = liveCoverage(JSON.parse(e.data));
    draw();
  });
}

// coverage.png loaded, or not: then the API's reason (asked once: the image has none to give).
async function coverageImage(mine, state) {
  if (mine !== s || mine.coverageImage.state !== "loading") return;
  const tries = mine.coverageImage.tries;
  mine.coverageImage = { state, note: "", tries };
  if (state === "failed") {
    try {
      await api(mine.m.links.plots.coverage, { accept: "application/json, image/png" });
      if (tries < 2) mine.coverageImage = { state: "loading", note: "", tries: tries + 1 }; // drawn since: asked again
      else mine.coverageImage.note = "the image would not load";
    } catch (err) {
      mine.coverageImage.note = err.message;
    }
  }
  draw();
}

// After the end: the summary and verdict arrive just after the terminal event, the recording is
// finished a moment later; then the plots are redrawn from the whole recording. A mission that
// ended long ago has what it will ever have: asked once.
async function settle(mine) {
  const ended = new Date(mine.m.ended || mine.m.updated).getTime();
  const patient = Date.now() - ended < 15000;
  const pause = (ms) => new Promise((r) => setTimeout(r, ms));
  for (let i = 0; patient && i < 40 && mine === s; i++) {
    try {
      mine.m = await api(`/missions/${encodeURIComponent(mine.id)}`);
    } catch {
      return;
    }
    draw();
    if (mine.m.summary || (!mine.m.events.some((r) => r.event.kind === "running") && i > 4)) break;
    await pause(500);
  }
  for (let i = 0; (patient ? i < 30 : i < 1) && mine === s && !mine.finishedSeries; i++) {
    await loadSeries(mine, true);
    await loadOrbit(mine);
    redraw(mine);
    if (mine.finishedSeries) break;
    await pause(1000);
  }
  // Its files are offered once the recorder has closed them (artifacts-ready).
  for (let i = 0; (patient ? i < 20 : i < 1) && mine === s; i++) {
    mine.m = await api(`/missions/${encodeURIComponent(mine.id)}`).catch(() => mine.m);
    draw();
    if (mine.m.artifacts?.recording || mine.m.recording?.state === "not-recorded"
        || !mine.m.events.some((r) => r.event.kind === "running")) break;
    await pause(500);
  }
}

// ---- actions

async function cancel() {
  s.action = "Cancel requested…";
  draw();
  try {
    await api(`/missions/${encodeURIComponent(s.id)}/cancel`, { method: "POST" });
    // The end comes on the stream (its terminal event may even be here before this answer):
    // the status is the stream's, never set back by the answer's.
    s.m.cancel_requested = true;
    s.action = TERMINAL.includes(s.m.status) ? "" : "Cancel requested: the mission stops within 0.5 s.";
  } catch (err) {
    s.action = err.message;
  }
  draw();
}

async function remove() {
  if (!confirm(`Delete mission ${s.id}, its recording, text log and plots?`)) return;
  try {
    await api(`/missions/${encodeURIComponent(s.id)}`, { method: "DELETE" });
    go("#/missions");
  } catch (err) {
    s.action = err.message;
    draw();
  }
}

async function playRecording() {
  s.action = "Opening the recording in the playback viewer…";
  draw();
  try {
    const list = await api("/recordings");
    const rec = list.items.find((r) => r.mission_id === s.id);
    if (!rec) throw new Error("the recorder has no file of this mission");
    const p = await api(rec.play, { method: "POST" });
    s.view3d = { url: p.url, what: `playback of ${p.recording}` };
    s.action = "";
  } catch (err) {
    s.action = err.message;
  }
  draw();
}

// ---- plots

function ensureCharts() {
  const { refs, charts } = s;
  if (!charts.joints && refs.joints.value && s.trace) { // the trace comes with the robot's joint names
    const names = s.robot?.joints.map((j) => j.name) || Array.from({ length: dof() }, (_, i) => `q${i + 1}`);
    charts.joints = new Chart(refs.joints.value, { yLabel: "joint angle (°)", series: names.map((n) => ({ label: n, unit: "°" })) });
    charts.drift = new Chart(refs.drift.value, { yLabel: "base attitude change (°)", y2Label: "base moved (mm)", series: [
      { label: "angle", unit: "°", width: 2.2, color: COLORS[0] },
      { label: "roll", unit: "°", color: COLORS[1], dash: [4, 3] },
      { label: "pitch", unit: "°", color: COLORS[2], dash: [4, 3] },
      { label: "yaw", unit: "°", color: COLORS[3], dash: [4, 3] },
      { label: "moved", unit: "mm", color: COLORS[4], scale: "y2" }] });
    charts.clearance = new Chart(refs.clearance.value, { yLabel: "min clearance (mm)", series: [
      { label: "clearance", unit: "mm", width: 2, color: COLORS[0] },
      { label: "margin", unit: "mm", color: "#c0392b", dash: [6, 4] }] });
    charts.tracking = new Chart(refs.tracking.value, { yLabel: "position error (mm)", y2Label: "rotation error (°)",
      digits: 3, series: [{ label: "position", unit: "mm", color: COLORS[0] },
        { label: "rotation", unit: "°", color: COLORS[1], scale: "y2" }] });
    charts.torques = new Chart(refs.torques.value, { yLabel: "joint torque (N m)", series: names.map((n) => ({ label: n, unit: "N m" })) });
    s.drawn = -1;
  }
  if (!charts.wheels && refs.wheels.value && s.trace?.hasWheels) {
    const names = wheelNames();
    charts.wheels = new Chart(refs.wheels.value, { yLabel: "wheel speed (rad/s)", series: names.map((n) => ({ label: n, unit: "rad/s" })) });
    charts.wheelTorques = new Chart(refs.wheelTorques.value, { yLabel: "wheel torque (N m)", series: names.map((n) => ({ label: n, unit: "N m" })) });
    charts.attitude = new Chart(refs.attitude.value, { yLabel: "from its goal (°)", y2Label: "control error (°)", series: [
      { label: "from its goal", unit: "°", width: 2, color: COLORS[4] },
      { label: "control error", unit: "°", color: COLORS[0], scale: "y2", gaps: true }] });
    s.drawn = -1;
  }
}

// The wheels' names: the summary's (wheel_peaks), else wheel1 … wheelK.
function wheelNames() {
  const peaks = s.m?.summary?.wheel_peaks || [];
  const k = s.trace?.wheels || peaks.length;
  return Array.from({ length: k }, (_, i) => peaks[i]?.name || `wheel${i + 1}`);
}

function redraw(mine) {
  if (mine !== s || !s.trace) return;
  ensureCharts();
  const t = s.trace;
  if (!s.charts.joints || s.drawn === t.version) return;
  s.drawn = t.version;
  s.shown = t.t.length; // what the heading says: the states the plots have, not those on the way
  s.charts.joints.setData([t.t, ...t.joints]);
  s.charts.drift.setData([t.t, t.drift, t.roll, t.pitch, t.yaw, t.moved]);
  const margin = (s.m.spec.safety_clearance ?? 0.05) * 1000;
  s.charts.clearance.setData([t.ct, t.clearance, t.ct.map(() => margin)]);
  s.charts.tracking.setData([t.t, t.errPos, t.errRot]);
  s.charts.torques.setData([t.t, ...t.torques]);
  if (s.charts.wheels && !t.hasWheels) { // a trace without them (another robot's): the charts go
    for (const k of ["wheels", "wheelTorques", "attitude"]) {
      s.charts[k].destroy();
      delete s.charts[k];
    }
  }
  if (s.charts.wheels) {
    s.charts.wheels.setData([t.wt, ...t.wheelRates]);
    s.charts.wheelTorques.setData([t.wt, ...t.wheelTorques]);
    s.charts.attitude.setData([t.wt, t.attGoal, t.attError]);
  }
  draw(); // the progress bar and the live numbers (and the wheels' charts, drawn at the next tick)
}

// ---- parts of the page

// What the latest event that told the mission's activity said of it (the wait's reason).
function activityDetail(m) {
  for (let i = m.events.length - 1; i >= 0; i -= 1) if (m.events[i].event.activity) return m.events[i].event.detail || "";
  return "";
}

function timeline(m) {
  const first = (kind) => m.events.find((r) => r.event.kind === kind);
  const end = m.events.find((r) => TERMINAL.includes(r.event.kind));
  const queued = first("queued");
  const steps = [...STEPS.slice(0, 1), ...(queued ? ["queued"] : []), ...STEPS.slice(1)];
  const item = (kind, r, state) => html`<li class=${`step step-${state}`}>
    <span class="dot" aria-hidden="true"></span>
    <span class="what">${kind}</span>
    ${r ? html`<span class="when" title=${when(r.received)}>${new Date(r.event.wall_time * 1000).toLocaleTimeString()}</span>
      <span class="who" title="the service instance">${r.event.service}</span>
      ${r.event.sim_time != null ? html`<span class="sim">t = ${fixed(r.event.sim_time, 2)} s</span>` : nothing}
      ${r.event.detail ? html`<span class="detail">${r.event.detail}</span>` : nothing}`
      : html`<span class="when muted">${state === "skipped" ? "–" : "waiting"}</span>`}
  </li>`;
  const rank = RANK[m.status] ?? 99;
  return html`<ol class="timeline" aria-label="Status timeline">
    ${item("submitted", { event: { wall_time: new Date(m.created).getTime() / 1000, service: m.origin === "bus" ? "bus client" : "api" },
      received: m.created }, "done")}
    ${steps.map((k) => {
      const r = first(k);
      const state = r ? "done" : end ? "skipped" : rank >= RANK[k] ? "done" : "pending";
      return item(k, r, state);
    })}
    ${end ? item(`${end.event.kind}${end.event.reason && end.event.kind === "failed" ? `: ${end.event.reason}` : ""}`, end,
      end.event.kind === "completed" ? "done" : `end-${end.event.kind}`) : item("completed", null, "pending")}
  </ol>`;
}

// ---- the phases: the summary's (a robot with reaction wheels), else the spec's segments at their
// planned times, followed by the live states' segment

// Each spec segment's planned start and end (s; null where the spec does not say: an approach at
// a max speed, and every one after it); a restabilize ends when settled, at `max_duration` at most.
function plannedTimes(trajectory) {
  let t = 0;
  return trajectory.map((seg) => {
    const d = seg.type === "joints" ? (seg.duration ?? NaN) * (seg.waypoints?.length ?? NaN)
      : seg.type === "restabilize" ? (seg.max_duration ?? 300) : seg.duration;
    const t0 = Number.isFinite(t) ? t : null;
    t = Number.isFinite(d) && t0 !== null ? t0 + d : NaN;
    return { t0, t1: Number.isFinite(t) ? t : null };
  });
}

const attitudeOf = (seg) => (seg?.type === "restabilize" ? "slew" : seg?.attitude || "off");

// `failure`: the mission's, when it ended in this phase.
function phaseOutcome(p, failure) {
  const parts = failure ? [`${failure.reason} at t = ${fixed(failure.time, 2)} s`] : [];
  if (p.kind === "restabilize" && p.settle_time != null) {
    parts.push(`settled in ${fixed(p.settle_time, 2)} s, ${num(p.attitude_error_deg, 3)}° off its goal`);
  } else if (p.kind === "restabilize" || p.attitude !== "off") {
    parts.push(`${failure || p.kind !== "restabilize" ? "" : "not settled: "}${num(p.attitude_error_deg, 3)}° off its goal`);
  }
  parts.push(`carrier turned ${deg(p.base_rotation_deg, 3)}, moved ${fixed(p.base_translation * 1000, 2)} mm`);
  if (p.peak_wheel_speed > 0) parts.push(`wheels up to ${num(p.peak_wheel_speed, 3)} rad/s, ${num(p.wheel_energy, 3)} J`);
  return parts.join(" · ");
}

// A segment of a mission without phases in its summary: what the summary says of it (a closed
// circle's drift, a stow's), by its time.
function specOutcome(seg, t0, x) {
  if (!x || t0 == null) return "";
  const at = (list) => (list || []).find((c) => Math.abs(c.t_start - t0) < 1e-6);
  const c = seg.type === "circle" ? at(x.circles) : null;
  if (c) return `probe back within ${num(c.ee_return_error * 1000, 3)} mm, carrier turned ${deg(c.base_rotation_deg, 3)}`;
  const st = seg.type === "stow" ? at(x.stows) : null;
  if (st) return `arm stowed within ${num(st.joint_error, 3)} rad, carrier turned ${deg(st.base_rotation_deg, 3)}`;
  return "";
}

function phaseRows(m) {
  const trajectory = m.spec.trajectory || [];
  const x = m.summary;
  const ended = TERMINAL.includes(m.status);
  const failedAt = x?.failure ? x.failure.time : null;
  if (x?.phases?.length) {
    const rows = x.phases.map((p, i) => {
      const last = failedAt != null && i === x.phases.length - 1; // where it ended early
      return { label: p.label, attitude: p.attitude, t0: p.t_start, t1: p.t_end, state: last ? `end-${m.status}` : "done",
        outcome: phaseOutcome(p, last ? x.failure : null) };
    });
    for (const seg of trajectory.slice(x.phases.length)) {
      rows.push({ label: segmentLabel(seg), attitude: attitudeOf(seg), t0: null, t1: null, state: "skipped", outcome: "not flown" });
    }
    return rows;
  }
  const planned = plannedTimes(trajectory);
  const seen = new Map((s.trace?.segments || []).map((g) => [g.index, g]));
  const current = s.trace?.segments?.[s.trace.segments.length - 1];
  const reached = ended ? (x?.duration ?? m.sim_time ?? s.simTime) : (s.simTime ?? m.sim_time);
  return trajectory.map((seg, i) => {
    const g = seen.get(i);
    let { t0, t1 } = planned[i];
    if (g && t0 == null) t0 = g.t0; // not planned to the second (after an approach at a max speed): as flown
    let state = "pending";
    if (!ended && current && current.index === i) state = "flying";
    else if (g || (reached != null && t1 != null && t1 <= reached + 1e-6)) state = "done";
    else if (!ended && reached != null && t0 != null && t0 <= reached && (t1 == null || reached < t1)) state = "flying";
    if (ended && failedAt != null && t0 != null && t0 <= failedAt + 1e-6 && (t1 == null || failedAt < t1 - 1e-6)) {
      state = `end-${m.status}`;
      t1 = failedAt;
    } else if (ended && state !== "done") {
      state = m.status === "completed" && seg.type === "restabilize" ? "done" : "skipped";
    }
    if (state === "done" && seg.type === "restabilize" && ended) t1 = x?.duration ?? t1; // when it settled
    if (state === "done" && t1 == null && g) t1 = g.t1;
    return { label: segmentLabel(seg), attitude: attitudeOf(seg), t0, t1: state === "flying" ? null : t1,
      upTo: seg.type === "restabilize" && state !== "done" ? seg.max_duration ?? 300 : null, state,
      outcome: state === "skipped" ? "not flown" : specOutcome(seg, t0, x) };
  });
}

function phases(m) {
  const rows = phaseRows(m);
  if (!rows.length) return nothing;
  const span = (r) => (r.t0 == null ? "–" : r.upTo != null ? `from ${fixed(r.t0, 2)} s, up to ${fixed(r.upTo, 0)} s`
    : r.t1 != null ? `${fixed(r.t0, 2)}–${fixed(r.t1, 2)} s` : `from ${fixed(r.t0, 2)} s`);
  return html`<h3 class="phases-head" id="h-phases">Phases</h3>
  <ol class="timeline phases" aria-labelledby="h-phases">${rows.map((r) => html`<li class=${`step phase step-${r.state}`}>
    <span class="dot" aria-hidden="true"></span>
    <span class="what">${r.label}</span>
    <span class="when">${span(r)}</span>
    <span class="who" title="the carrier's attitude control">attitude ${r.attitude}</span>
    ${r.state === "flying" ? html`<span class="detail">flying now</span>`
      : r.outcome ? html`<span class="detail">${r.outcome}</span>` : nothing}
  </li>`)}</ol>`;
}

function progressBar(m) {
  const total = s.planDuration ?? m.numbers.planned_duration;
  const t = TERMINAL.includes(m.status) ? (m.summary?.duration ?? m.sim_time ?? s.simTime) : s.simTime ?? m.sim_time ?? 0;
  // A restabilize ends the mission once the carrier has settled: its plan's time is the longest.
  const settled = m.status === "completed" && (m.spec.trajectory || []).some((seg) => seg.type === "restabilize");
  const share = settled ? 1 : total > 0 && t != null ? Math.min(1, t / total) : 0;
  return html`<div class="progress" role="progressbar" aria-label="Simulated time" aria-valuemin="0"
      aria-valuemax=${fixed(total, 2)} aria-valuenow=${fixed(t ?? 0, 2)}>
    <div class="bar" style=${`width: ${(share * 100).toFixed(1)}%`}></div>
    <span class="label">${settled ? html`t = ${fixed(t ?? 0, 1)} s simulated (up to ${fixed(total, 1)} s planned: the restabilize settled)`
      : html`t = ${fixed(t ?? 0, 1)} of ${fixed(total, 1)} s simulated`}
      ${m.spec.realtime_factor ? html` · ${rtf(m.spec.realtime_factor)}` : nothing}</span>
  </div>`;
}

function verdictPanel(m) {
  const c = m.collision || m.summary?.collision;
  return html`<section class="card verdict-card" aria-labelledby="h-verdict">
    <h2 id="h-verdict">Collision verdict</h2>
    <div class="verdict-big">${verdictBadge(m.verdict)}</div>
    ${c ? html`<dl class="facts">
      <dt>Closest approach</dt><dd>${mm(c.min_distance)}${c.min_pair ? html` <span class="muted">(${c.min_pair[0]} / ${c.min_pair[1]}${
        c.min_time != null ? ` at t = ${fixed(c.min_time, 2)} s` : ""})</span>` : nothing}</dd>
      <dt>Safety clearance</dt><dd>${mm(c.safety_clearance, 0)}</dd>
      ${c.first_time != null ? html`<dt>First ${m.verdict === "collision" ? "contact" : "violation"}</dt>
        <dd>t = ${fixed(c.first_time, 2)} s${c.first_pair ? ` (${c.first_pair[0]} / ${c.first_pair[1]})` : ""}</dd>` : nothing}
      <dt>Checked</dt><dd>${c.states_checked} states × ${c.pairs_checked} pairs</dd>
      ${c.detail ? html`<dt>Detail</dt><dd>${c.detail}</dd>` : nothing}
    </dl>` : html`<p class="muted">${TERMINAL.includes(m.status) ? "No verdict was recorded." : "Decided when the mission ends."}
      ${s.trace?.clearance.length ? html`Closest so far: ${fixed(Math.min(...s.trace.clearance), 1)} mm.` : nothing}</p>`}
  </section>`;
}

function numbersPanel(m) {
  const x = m.summary;
  if (!x) {
    return html`<section class="card" aria-labelledby="h-numbers"><h2 id="h-numbers">The paper's numbers</h2>
      <p class="muted">${TERMINAL.includes(m.status) ? (m.status === "completed" ? "Waiting for the summary…" : "No summary: the mission did not fly to its end.")
        : "Known when the mission ends: base drift over the closed circle, the probe's return error, the CoM drift."}</p>
      </section>`;
  }
  return html`<section class="card" aria-labelledby="h-numbers">
    <h2 id="h-numbers">The paper's numbers</h2>
    ${x.failure ? html`<p class=${x.failure.reason === "cancelled" ? "warn" : "error"}>${x.failure.reason} at t = ${fixed(x.failure.time, 2)} s: ${x.failure.detail}</p>` : nothing}
    ${x.circles.map((c, i) => html`<p class="headline">Closed circle${x.circles.length > 1 ? ` ${i + 1}` : ""}
      ${fixed(c.t_start, 1)}–${fixed(c.t_end, 1)} s: probe back within ${num(c.ee_return_error * 1000, 3)} mm,
      <strong>base turned ${deg(c.base_rotation_deg, 3)}</strong> and moved ${fixed(c.base_translation * 1000, 2)} mm
      <span class="muted">(non-holonomic drift; roll, pitch, yaw ${c.base_rpy_change_deg.map((a) => deg(a, 3)).join(", ")})</span></p>`)}
    <dl class="facts">
      <dt>Base over the mission</dt><dd>turned ${deg(x.base_rotation_deg, 3)}, moved ${fixed(x.base_translation * 1000, 2)} mm</dd>
      <dt>Tracking error, max</dt><dd>${num(x.max_err_pos * 1000, 4)} mm, ${num(x.max_err_rot_deg, 4)}°</dd>
      <dt>CoM drift</dt><dd>${num(x.max_com_drift, 3)} m <span class="muted">(zero momentum: must stay put)</span></dd>
      <dt>|momentum|, max</dt><dd>${num(x.max_momentum, 3)}</dd>
      <dt>Smallest σ of J*</dt><dd>${num(x.min_sigma, 4)}${x.rate_limited_steps ? `, ${x.rate_limited_steps} rate-limited steps` : ""}</dd>
      <dt>Simulated</dt><dd>${seconds(x.duration, 2)}: ${x.steps.toLocaleString()} steps, ${x.states.toLocaleString()} states,
        in ${seconds(x.wall_time, 1)} (${Math.round(x.steps_per_second).toLocaleString()} steps/s)</dd>
    </dl>
    <div class="table-wrap" tabindex="0" role="region" aria-label="Joints over the mission"><table class="compact">
      <caption>Joints over the mission</caption>
      <thead><tr><th scope="col">joint</th><th scope="col" class="num">min (°)</th><th scope="col" class="num">max (°)</th>
        <th scope="col" class="num">limits (°)</th>${x.torque_peaks?.length ? html`<th scope="col" class="num">peak torque (N m)</th>
        <th scope="col" class="num">at t (s)</th><th scope="col" class="num">of its limit</th>` : nothing}</tr></thead>
      <tbody>${x.joint_ranges.map((j, i) => {
        const lim = s.robot?.joints[i];
        const tp = x.torque_peaks?.find((p) => p.name === j.name);
        const share = tp && tp.limit > 0 ? tp.peak / tp.limit : null;
        return html`<tr><th scope="row">${j.name}</th><td class="num">${fixed(j.min_deg, 2)}</td><td class="num">${fixed(j.max_deg, 2)}</td>
          <td class="num muted">${lim ? `${(lim.lower * DEG).toFixed(0)} … ${(lim.upper * DEG).toFixed(0)}` : "–"}</td>
          ${x.torque_peaks?.length ? html`<td class="num">${tp ? num(tp.peak, 3) : "–"}</td><td class="num">${tp ? fixed(tp.time, 2) : "–"}</td>
            <td class=${`num ${share != null && share > 1 ? "bad" : ""}`}>${share == null ? "–" : `${(share * 100).toFixed(share < 0.1 ? 1 : 0)} %`}</td>` : nothing}</tr>`;
      })}</tbody></table></div>
    ${x.wheel_peaks?.length ? wheelTable(x.wheel_peaks) : nothing}
  </section>`;
}

const percent = (v, limit) => (limit > 0 ? `${((v / limit) * 100).toFixed(v / limit < 0.1 ? 1 : 0)} %` : "–");

function wheelTable(peaks) {
  return html`<div class="table-wrap" tabindex="0" role="region" aria-label="Reaction wheels over the mission"><table class="compact">
    <caption>Reaction wheels over the mission</caption>
    <thead><tr><th scope="col">wheel</th><th scope="col" class="num">peak speed (rad/s)</th><th scope="col" class="num">at t (s)</th>
      <th scope="col" class="num">of its top speed</th><th scope="col" class="num">peak torque (N m)</th><th scope="col" class="num">at t (s)</th>
      <th scope="col" class="num">of its torque</th></tr></thead>
    <tbody>${peaks.map((w) => html`<tr><th scope="row">${w.name}</th><td class="num">${num(w.peak_speed, 3)}</td>
      <td class="num">${fixed(w.speed_time, 2)}</td><td class=${`num ${w.peak_speed > w.speed_limit ? "bad" : ""}`}>${percent(w.peak_speed, w.speed_limit)}</td>
      <td class="num">${num(w.peak_torque, 3)}</td><td class="num">${fixed(w.torque_time, 2)}</td>
      <td class=${`num ${w.peak_torque > w.torque_limit * (1 + 1e-6) ? "bad" : ""}`}>${percent(w.peak_torque, w.torque_limit)}</td></tr>`)}</tbody>
  </table></div>`;
}

// What the recorders said of the mission's recording (the API's `recording`): not recorded, and
// why; or taken over from a recorder that could not write it.
function recordingWord(m) {
  const r = m.recording;
  if (r?.state === "not-recorded") {
    return html`<p class="bad" data-recording="not-recorded" role="status"><strong>Not recorded.</strong>
      The mission flew on to its own outcome, but no recorder could write it: ${r.reason}</p>`;
  }
  if (r?.handovers?.length) {
    const from = r.handovers.map((h) => `${h.recorder} at ${new Date(h.at).toLocaleTimeString()}`).join(", then ");
    return html`<p class="muted small" data-recording="handed-over">Handed over: ${from} could not write it
      (${r.handovers.at(-1).detail}); ${r.recorder || "the next recorder"} recorded it from there.</p>`;
  }
  return nothing;
}

function downloads(m) {
  const L = m.links;
  const ended = TERMINAL.includes(m.status);
  const a = m.artifacts || {};
  const lost = m.recording?.state === "not-recorded";
  const pending = lost ? "not recorded" : ended ? "being closed by the recorder" : "once the mission has ended";
  return html`<section class="card" aria-labelledby="h-files"><h2 id="h-files">Files</h2>
    ${recordingWord(m)}
    <ul class="files">
      <li>${a.recording ? html`<a href=${L.recording} download>Recording (MCAP)</a> <span class="muted">${bytes(a.recording)} · opens in Foxglove</span>`
        : html`<span class="muted">Recording (MCAP): ${pending}</span>`}</li>
      <li>${a["states.csv"] ? html`<a href=${L.states_csv} download>Text log (states.csv)</a> <span class="muted">${bytes(a["states.csv"])}</span>`
        : html`<span class="muted">Text log (states.csv): ${pending}</span>`}</li>
      <li>${m.summary ? html`<a href=${L.summary} download=${`${m.id}-summary.json`}>Summary (JSON)</a>` : html`<span class="muted">Summary (JSON): at the end</span>`}</li>
      ${L.coverage_csv ? html`<li>${ended && a.recording ? html`<a href=${L.coverage_csv} download>Coverage samples (coverage.csv)</a>
        <span class="muted">one row per sample of the region: its looks, best standoff and incidence</span>`
        : html`<span class="muted">Coverage samples (coverage.csv): ${lost ? "none (they come from the recording)" : "from the recording, once it is closed"}</span>`}</li>` : nothing}
      <li>Plots (PNG, as <code>flyalong simulate</code> draws them):
        ${lost ? html`<span class="muted">none: they are drawn from the recording</span>`
          : ended ? Object.entries(L.plots).map(([name, href]) => html` <a href=${href} target="_blank" rel="noopener">${name.replace("_", " ")}</a>`)
          : html`<span class="muted">once the mission has ended</span>`}</li>
    </ul></section>`;
}

function view3d(m) {
  const viewer = s.system?.viewer;
  const ended = TERMINAL.includes(m.status);
  return html`<section class="card" aria-labelledby="h-3d"><h2 id="h-3d">3D view</h2>
    <p class="muted small">${ended ? "The live viewer keeps the recent missions; the playback viewer replays this one from its recording, with Play, Pause, speed and the time slider."
      : "The live viewer shows a flying mission as its states arrive (its GUI is shared by everyone watching)."}</p>
    <div class="actions">
      ${viewer ? html`<a class="button" href=${viewer} target="_blank" rel="noopener">Open the live viewer</a>
        <button type="button" @click=${() => { s.view3d = s.view3d?.url === viewer ? null : { url: viewer, what: "the live viewer" }; draw(); }}>
          ${s.view3d?.url === viewer ? "Hide the live viewer" : "Show the live viewer here"}</button>` : nothing}
      ${ended && m.recording?.state !== "not-recorded" ? html`<button type="button" @click=${playRecording}>Play the recording in the viewer</button>` : nothing}
    </div>
    ${s.view3d ? html`<p class="small">Showing ${s.view3d.what}: <a href=${s.view3d.url} target="_blank" rel="noopener">${s.view3d.url}</a></p>
      <iframe class="viewer" src=${s.view3d.url} title=${`3D viewer: ${s.view3d.what}`} loading="lazy"></iframe>` : nothing}
  </section>`;
}

function events(m) {
  return html`<details class="card"><summary>Every event (${m.events.length})</summary>
    <div class="table-wrap"><table class="compact"><thead><tr><th scope="col">#</th><th scope="col">kind</th>
      <th scope="col">service</th><th scope="col">wall time</th><th scope="col" class="num">sim time (s)</th><th scope="col">reason / detail</th></tr></thead>
    <tbody>${m.events.map((r) => html`<tr><td>${r.seq}</td><td>${r.event.kind}</td><td>${r.event.service}</td>
      <td>${new Date(r.event.wall_time * 1000).toLocaleTimeString()}</td><td class="num">${fixed(r.event.sim_time, 2)}</td>
      <td>${[r.event.reason, r.event.detail].filter(Boolean).join(": ")}</td></tr>`)}</tbody></table></div></details>`;
}

function chart(title, r, caption) {
  return html`<figure class="chart"><figcaption>${title}</figcaption><div class="plot" ${ref(r)} role="img" aria-label=${caption}></div></figure>`;
}

function draw() {
  if (!s) return;
  const m = s.m;
  if (s.error) {
    render(html`<h1 tabindex="-1">Mission ${s.id}</h1><p class="error" role="alert">${s.error.message}</p>
      <p><a href="#/missions">All missions</a></p>`, s.el);
    return;
  }
  if (!m) {
    render(html`<h1 tabindex="-1">Mission ${s.id}</h1><p class="muted">Loading…</p>`, s.el);
    return;
  }
  const active = ACTIVE.includes(m.status);
  render(html`
    <div class="page-head mission-head">
      <div>
        <p class="crumbs"><a href="#/missions">Missions</a> /</p>
        <h1 tabindex="-1">${m.id}</h1>
        <p class="muted">${m.description || "no description"} · robot ${m.robot} · created ${when(m.created)}${m.origin === "bus" ? " · submitted on the bus" : ""}</p>
      </div>
      <div class="head-badges">${statusBadge(m.status, m.reason)} ${verdictBadge(m.verdict)}${
        active ? activityBadge(m.activity, activityDetail(m)) : nothing}</div>
    </div>
    <div class="actions">
      ${active ? html`<button type="button" class="danger" @click=${cancel} ?disabled=${!!m.cancel_requested}>Cancel</button>` : nothing}
      <a class="button" href=${`#/new?from=${encodeURIComponent(m.id)}`}>Run again with changes</a>
      <a class="button" href=${`#/compare?ids=${encodeURIComponent(m.id)}`}>Compare…</a>
      ${!active ? html`<button type="button" @click=${remove}>Delete</button>` : nothing}
      <span class="muted" role="status">${s.action || (m.cancel_requested && active ? "Cancel requested…" : "")}</span>
    </div>
    ${progressBar(m)}
    ${active && m.activity && m.activity !== "flying" && activityDetail(m)
      ? html`<p class="activity-line muted" data-activity=${m.activity}>${activityDetail(m)}</p>` : nothing}
    ${m.reason && m.status !== "completed" ? html`<p class=${m.status === "cancelled" ? "warn" : "error"}>${m.status}${
      m.reason !== m.status ? `: ${m.reason}` : ""}${m.detail ? ` — ${m.detail}` : ""}</p>` : nothing}
    <div class="grid-2">
      <section class="card" aria-labelledby="h-timeline"><h2 id="h-timeline">Status</h2>${timeline(m)}${phases(m)}</section>
      ${verdictPanel(m)}
    </div>
    ${numbersPanel(m)}
    ${m.spec.coverage ? coveragePanel(m, s.coverage, s.coverageImage, (state) => coverageImage(s, state)) : nothing}
    ${inOrbit(m.spec) ? orbitPanel(m, s.orbit) : nothing}
    <section class="card" aria-labelledby="h-plots">
      <h2 id="h-plots">Plots <span class="muted small">${s.shown ? `${s.shown} states shown`
        : m.recording?.state === "not-recorded" ? "none: the mission was not recorded" : "waiting for states"}${active ? " · live" : ""}</span></h2>
      <div class="charts">
        ${chart("Joint angles (the paper's Fig. 7)", s.refs.joints, "joint angles over time")}
        ${chart("Base drift: attitude change since the start, and how far it moved (Fig. 8)", s.refs.drift, "base attitude drift over time")}
        ${chart("Clearance: closest monitored pair, and the safety margin", s.refs.clearance, "clearance over time")}
        ${chart("Tracking error of the probe", s.refs.tracking, "tracking error over time")}
        ${chart("Joint torques it takes (free-floating, no gravity)", s.refs.torques, "joint torques over time")}
        ${s.trace?.hasWheels ? html`
          ${chart("Reaction wheel speeds, relative to the carrier", s.refs.wheels, "reaction wheel speeds over time")}
          ${chart("Reaction wheel torques", s.refs.wheelTorques, "reaction wheel torques over time")}
          ${chart("Carrier attitude: how far from its goal, and the control's error to its reference", s.refs.attitude,
            "carrier attitude error over time")}` : nothing}
      </div>
      ${!s.trace?.hasWheels && m.summary?.wheel_peaks?.length ? html`<p class="muted small">The reaction wheels' time series
        are drawn from the states as they arrive, and from the recording's series where it has them: this one has none
        (their peaks are in the table above; the recording and the text log hold every state).</p>` : nothing}
    </section>
    <div class="grid-2">${downloads(m)}${view3d(m)}</div>
    ${events(m)}
    <details class="card"><summary>The mission spec</summary><pre class="spec">${JSON.stringify(m.spec, null, 2)}</pre></details>
    <p class="sr-only" aria-live="polite">${verdictWords(m.verdict)}</p>`, s.el);
  queueMicrotask(() => s && ensureCharts());
}
