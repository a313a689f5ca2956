// Sweeps: the list (#/sweeps, with a form to start one from its YAML) and one sweep
// (#/sweeps/<id>): its dispersions, progress, pass rate, report, worst runs and every run, each
// a mission of its own (#/missions/<sweep id>-<index>), with its coverage within spec where its
// mission asks for one (coverage.js: a sweep metric). The API has no event feed for sweeps, so
// a page polls while a sweep it shows is pending or running, and stops when none is.
import { api } from "./api.js";
import { go } from "./nav.js";
import { ago, deg, mm, num, pct, statusBadge, verdictBadge, when } from "./format.js";
import { runWithinSpec } from "./coverage.js";
import { html, live, nothing, render } from "./html.js";
import { anyActive, dispersionParameters, passRate, rerunnable, runsDone, SWEEP_ACTIVE, valueColumns } from "./sweeps.js";

const POLL_MS = 2000;
const EXAMPLE = `id: my-sweep
description: the first three joints, ±2°
mission: paper-circle
runs: 8
seed: 1
dispersions:
  - {path: "initial.joints_deg[0]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[1]", distribution: uniform, low: -2, high: 2}
  - {path: "initial.joints_deg[2]", distribution: normal, std: 1}
`;

let s = null;

export async function mount(el, route) {
  const id = route.parts[1] ? decodeURIComponent(route.parts[1]) : null;
  document.title = `${id ? `Sweep ${id}` : "Sweeps"} · Flyalong`;
  s = { el, id, list: null, sweep: null, error: null, timer: null, selected: new Set(), action: "",
    yaml: EXAMPLE, errors: [], submitting: false };
  draw();
  await load();
  const mine = s;
  return () => {
    clearTimeout(mine.timer);
    s = null;
  };
}

async function load() {
  const mine = s;
  if (!mine) return;
  clearTimeout(mine.timer);
  try {
    if (mine.id) mine.sweep = await api(`/sweeps/${encodeURIComponent(mine.id)}`);
    else mine.list = (await api("/sweeps?limit=100")).items;
    mine.error = null;
  } catch (err) {
    mine.error = err;
  }
  if (mine !== s) return;
  draw();
  const active = mine.id ? mine.sweep && SWEEP_ACTIVE.includes(mine.sweep.status) : anyActive(mine.list);
  // Also after an error: the API may come back.
  if (active || mine.error) mine.timer = setTimeout(load, POLL_MS);
}

const sweepBadge = (status) => html`<span class=${`badge sweep-${status}`}>${status}</span>`;

function progressBar(done, total) {
  const share = total ? (100 * done) / total : 0;
  return html`<div class="progress" role="progressbar" aria-label="Runs done" aria-valuemin="0"
      aria-valuemax=${total} aria-valuenow=${done}>
    <div class="bar" style=${`width: ${share.toFixed(1)}%`}></div>
    <span class="label">${done} of ${total} runs done</span></div>`;
}

// ---- the list

async function submit(e) {
  e.preventDefault();
  s.submitting = true;
  s.errors = [];
  s.action = "";
  draw();
  try {
    const created = await api("/sweeps", { method: "POST", yaml: s.yaml });
    go(`#/sweeps/${encodeURIComponent(created.id)}`);
  } catch (err) {
    if (!s) return;
    // Each bad field by its path (dispersions[0].path); a YAML or other error as one line.
    s.errors = err.errors?.length ? err.errors : [{ field: "", message: err.message }];
    s.submitting = false;
    draw();
  }
}

function startForm() {
  const bad = s.errors.length > 0;
  return html`<details class="card start" ?open=${bad || (s.list && !s.list.length)}>
    <summary>Start a sweep</summary>
    <form @submit=${submit}>
      <p class="muted small">A sweep file as <code>flyalong sweep</code> takes it, its <code>mission</code> a
        preset name or a mission spec (docs/sweeps.md). Its runs go to Ray on the API's host.</p>
      <label for="sweep-yaml">Sweep YAML</label>
      <textarea id="sweep-yaml" rows="12" spellcheck="false" aria-invalid=${bad ? "true" : "false"}
        aria-describedby="sweep-yaml-err" .value=${live(s.yaml)} @input=${(e) => { s.yaml = e.target.value; }}></textarea>
      <div class="field-error" id="sweep-yaml-err" role="alert" ?hidden=${!bad}>${s.errors.map((x) =>
        html`<span class="line">${x.field ? html`<code>${x.field}</code>: ` : nothing}${x.message}</span>`)}</div>
      <div class="actions"><button type="submit" class="primary" ?disabled=${s.submitting}>${
        s.submitting ? "Submitting…" : "Start the sweep"}</button></div>
    </form></details>`;
}

function listRow(w) {
  return html`<tr data-sweep=${w.id}>
    <th scope="row" class="id"><a href=${`#/sweeps/${encodeURIComponent(w.id)}`}>${w.id}</a>
      ${w.description ? html`<div class="desc" title=${w.description}>${w.description}</div>` : nothing}</th>
    <td data-label="Base mission"><span class="mono">${w.base_mission || "–"}</span></td>
    <td data-label="Status">${sweepBadge(w.status)}</td>
    <td data-label="Runs done" class="num">${runsDone(w.progress)} / ${w.runs}</td>
    <td data-label="Pass rate" class="num">${passRate(w.pass_rate)}</td>
    <td data-label="Created" class="when" title=${when(w.created)}>${ago(w.created)}</td>
  </tr>`;
}

function drawList() {
  const list = s.list;
  render(html`
    <div class="page-head">
      <h1 tabindex="-1">Sweeps</h1>
      ${anyActive(list) ? html`<span class="live-pill live-live" role="status">● refreshing while a sweep runs</span>` : nothing}
    </div>
    ${s.error ? html`<p class="error" role="alert">${s.error.message}</p>` : nothing}
    <div class="table-wrap" tabindex="0" role="region" aria-label="Sweeps table">
      <table class="missions cards no-pick" aria-busy=${list ? "false" : "true"}>
        <thead><tr><th scope="col">Sweep</th><th scope="col">Base mission</th><th scope="col">Status</th>
          <th scope="col" class="num">Runs done</th>
          <th scope="col" class="num" title="completed and safe, over every run">Pass rate</th>
          <th scope="col">Created</th></tr></thead>
        <tbody>${(list || []).map(listRow)}</tbody>
      </table>
      ${list && !list.length ? html`<p class="empty">No sweeps yet: start one below, or run
        <code>flyalong sweep models/sweeps/paper-dispersions.yaml</code>.</p>` : nothing}
    </div>
    ${startForm()}`, s.el);
}

// ---- one sweep

async function rerun() {
  s.action = "Sending the failed runs again…";
  draw();
  try {
    s.sweep = await api(s.sweep.links.rerun_failed, { method: "POST" });
    s.action = "The failed runs are running again.";
  } catch (err) {
    s.action = err.message;
  }
  if (s) load();
}

function toggle(id, on) {
  if (on) s.selected.add(id);
  else s.selected.delete(id);
  draw();
}

function spread(x, show) {
  if (!x || !x.n) return "–";
  return `${show(x.min)} … ${show(x.max)} (mean ${show(x.mean)}, σ ${show(x.std)}, ${x.n} runs)`;
}

function outcome(w) {
  const r = w.report;
  const counts = (o) => Object.entries(o || {}).map(([k, v]) => `${v} ${k}`).join(", ") || "–";
  return html`<section class="card" aria-labelledby="h-outcome"><h2 id="h-outcome">Outcome</h2>
    <p class="headline"><strong class="pass-rate">${passRate(w.pass_rate)}</strong> pass rate${
      r ? html` <span class="muted">(${r.passed} of ${r.runs} runs completed and safe)</span>`
        : html` <span class="muted">(once every run has ended)</span>`}</p>
    <dl class="facts">
      <dt>Runs</dt><dd>${counts(w.progress)}</dd>
      ${r ? html`<dt>Verdicts</dt><dd>${counts(r.verdicts)}</dd>
        <dt>Base drift, circle</dt><dd>${spread(r.drift_deg, (v) => deg(v, 4))}</dd>
        <dt>Min clearance</dt><dd>${spread(r.min_clearance, (v) => mm(v, 1))}</dd>
        ${r.within_spec_percent?.n ? html`<dt>Coverage within spec</dt><dd>${spread(r.within_spec_percent, (v) => pct(v))}</dd>` : nothing}
        ${r.pass_requires ? html`<dt>A run passes</dt><dd>completed and ${r.pass_requires.join(" and ")}</dd>` : nothing}
        ${r.record ? html`<dt>Recordings</dt><dd>${r.recorded} of ${r.runs} runs <span class="muted">(record: ${r.record})</span></dd>` : nothing}
        ${w.threshold_lines?.length ? html`<dt>Thresholds</dt><dd><ul class="thresholds">${
          w.threshold_lines.map((line) => html`<li>${line}</li>`)}</ul></dd>` : nothing}` : nothing}
      <dt>Seed</dt><dd>${w.seed}</dd>
      <dt>Files</dt><dd class="mono small">${w.out_dir}</dd>
    </dl></section>`;
}

function dispersions(w) {
  const list = w.spec.dispersions || [];
  return html`<section class="card" aria-labelledby="h-disp"><h2 id="h-disp">Dispersions</h2>
    ${list.length ? html`<div class="table-wrap"><table class="compact cards no-pick">
      <thead><tr><th scope="col">Field</th><th scope="col">Distribution</th><th scope="col">Parameters</th></tr></thead>
      <tbody>${list.map((d) => html`<tr><th scope="row" class="mono">${d.path}</th>
        <td data-label="Distribution">${d.distribution}</td>
        <td data-label="Parameters">${dispersionParameters(d)}</td></tr>`)}</tbody></table></div>`
      : html`<p class="muted">None: every run flies the base mission.</p>`}
    <p class="muted small">Base mission <code>${w.base.id}</code>${typeof w.spec.mission === "string"
      ? html` (preset <code>${w.spec.mission}</code>)` : nothing}${Object.keys(w.spec.overrides || {}).length
      ? " with overrides" : ""}; ${w.runs} runs, retries ${w.spec.retries}, timeout ${w.spec.timeout} s.</p>
  </section>`;
}

function worst(w) {
  const list = w.report?.worst || [];
  if (!list.length) return nothing;
  const coverage = list.some((x) => runWithinSpec(x) != null);
  return html`<section class="card" aria-labelledby="h-worst"><h2 id="h-worst">Worst runs</h2>
    <div class="table-wrap"><table class="compact cards no-pick">
      <thead><tr><th scope="col">Run</th><th scope="col">Status</th><th scope="col">Verdict</th>
        <th scope="col" class="num">Min clearance (mm)</th><th scope="col" class="num">Base drift, circle (°)</th>
        ${coverage ? html`<th scope="col" class="num">Within spec (%)</th>` : nothing}</tr></thead>
      <tbody>${list.map((x) => html`<tr>
        <th scope="row"><a class="mono" href=${`#/missions/${encodeURIComponent(x.mission_id)}`}>#${x.index}</a></th>
        <td data-label="Status">${statusBadge(x.status, x.reason)}</td>
        <td data-label="Verdict">${verdictBadge(x.verdict)}</td>
        <td data-label="Min clearance (mm)" class="num">${x.min_clearance == null ? "–" : (x.min_clearance * 1000).toFixed(1)}</td>
        <td data-label="Base drift, circle (°)" class="num">${x.drift_deg == null ? "–" : x.drift_deg.toFixed(4)}</td>
        ${coverage ? withinCell(x) : nothing}</tr>`)}</tbody>
    </table></div></section>`;
}

// A run's coverage within spec (its mission's region), to two decimals; – without a counted one.
function withinCell(r) {
  const v = runWithinSpec(r);
  return html`<td data-label="Within spec (%)" class="num">${v == null ? "–" : v.toFixed(2)}</td>`;
}

function runRow(r, columns, coverage) {
  return html`<tr data-run=${r.index}>
    <td class="pick"><input type="checkbox" aria-label=${`Select run ${r.index} to compare`}
      .checked=${live(s.selected.has(r.mission_id))} @change=${(e) => toggle(r.mission_id, e.target.checked)}></td>
    <th scope="row" class="id"><a href=${`#/missions/${encodeURIComponent(r.mission_id)}`}>#${r.index}</a>
      <div class="desc">${r.mission_id}</div></th>
    <td data-label="Status">${statusBadge(r.status, r.reason)}</td>
    <td data-label="Verdict">${verdictBadge(r.verdict)}</td>
    ${columns.map((c) => html`<td data-label=${c} class="num">${num(r.values[c], 5)}</td>`)}
    <td data-label="Base drift, circle (°)" class="num">${r.drift_deg == null ? "–" : r.drift_deg.toFixed(4)}</td>
    <td data-label="Min clearance (mm)" class="num">${r.min_clearance == null ? "–" : (r.min_clearance * 1000).toFixed(1)}</td>
    ${coverage ? withinCell(r) : nothing}
    <td data-label="Attempts" class="num" title=${r.detail || ""}>${r.attempts}</td>
  </tr>`;
}

function runs(w) {
  const columns = valueColumns(w.spec.dispersions, w.items);
  const coverage = w.items.some((r) => runWithinSpec(r) != null);
  return html`<section class="card" aria-labelledby="h-runs"><h2 id="h-runs">Runs (${w.items.length})</h2>
    <div class="table-wrap" tabindex="0" role="region" aria-label="Runs table">
      <table class="missions cards runs">
        <thead><tr><th scope="col"><span class="sr-only">Compare</span></th><th scope="col">Run</th>
          <th scope="col">Status</th><th scope="col">Verdict</th>
          ${columns.map((c) => html`<th scope="col" class="num mono" title="the value this run's mission has there">${c}</th>`)}
          <th scope="col" class="num" title="the base's attitude change over the first closed circle">Base drift, circle (°)</th>
          <th scope="col" class="num" title="closest approach the collision check saw">Min clearance (mm)</th>
          ${coverage ? html`<th scope="col" class="num" title="the share of its coverage region looked at within the detector's spec">Within spec (%)</th>` : nothing}
          <th scope="col" class="num">Attempts</th></tr></thead>
        <tbody>${w.items.map((r) => runRow(r, columns, coverage))}</tbody>
      </table></div></section>`;
}

function drawSweep() {
  const w = s.sweep;
  if (!w) {
    render(html`<p class="crumbs"><a href="#/sweeps">Sweeps</a> /</p><h1 tabindex="-1">Sweep ${s.id}</h1>
      ${s.error ? html`<p class="error" role="alert">${s.error.message}</p>` : html`<p class="muted">Loading…</p>`}`, s.el);
    return;
  }
  const active = SWEEP_ACTIVE.includes(w.status);
  const again = rerunnable(w.items).length;
  const ids = [...s.selected];
  render(html`
    <div class="page-head mission-head">
      <div>
        <p class="crumbs"><a href="#/sweeps">Sweeps</a> /</p>
        <h1 tabindex="-1">${w.id}</h1>
        <p class="muted">${w.description || "no description"} · base <code>${w.base.id}</code> · created ${when(w.created)}</p>
      </div>
      <div class="head-badges">${sweepBadge(w.status)}</div>
    </div>
    <div class="actions">
      <button type="button" ?disabled=${active || !again} @click=${rerun}
        title="the runs not executed to their end (timed out, crashed, interrupted) go to Ray again">Rerun failed (${again})</button>
      <button type="button" ?disabled=${ids.length < 2}
        @click=${() => go(`#/compare?ids=${ids.map(encodeURIComponent).join(",")}`)}>Compare selected (${ids.length})</button>
      ${w.report ? html`<a class="button" href=${w.links.report_json} download>report.json</a>` : nothing}
      <span class="muted" role="status">${s.action}${active ? " Refreshing while it runs." : ""}</span>
    </div>
    ${s.error ? html`<p class="error" role="alert">${s.error.message}</p>` : nothing}
    ${progressBar(runsDone(w.progress), w.runs)}
    <div class="grid-2">${outcome(w)}${dispersions(w)}</div>
    ${w.report ? html`<section class="card" aria-labelledby="h-report"><h2 id="h-report">Report</h2>
      <a href=${w.links.report_png} target="_blank" rel="noopener" title="the report at full size">
        <img class="report" src=${`${w.links.report_png}?t=${encodeURIComponent(w.updated)}`}
          alt=${`The sweep's report: histograms of the base drift over the circle and of the minimum clearance over its ${w.report.executed} executed runs`}></a>
      </section>` : nothing}
    ${worst(w)}
    ${runs(w)}
    <details class="card"><summary>The sweep file</summary><pre class="spec">${JSON.stringify(w.spec, null, 2)}</pre></details>
  `, s.el);
}

function draw() {
  if (!s) return;
  if (s.id) drawSweep();
  else drawList();
}
