// System: the live services and their instances per host (GET /health, from the bus's
// liveliness tokens), this API's versions, bus, database and viewer (GET /system), and how busy
// it is (GET /metrics). Refreshed every 2 s.
import { api } from "./api.js";
import { html, nothing, render } from "./html.js";

let s = null;
const EXPECTED = ["planner", "kinematics", "monitor", "collision", "recorder", "viewer", "api"];

export async function mount(el) {
  document.title = "System · Flyalong";
  s = { el, health: null, system: null, metrics: null, error: null, systemError: null };
  draw();
  api("/system").then((x) => { if (s) { s.system = x; draw(); } }).catch((err) => { if (s) { s.systemError = err; draw(); } });
  await refresh();
  const timer = setInterval(refresh, 2000);
  return () => {
    clearInterval(timer);
    s = null;
  };
}

async function refresh() {
  const mine = s;
  try {
    const [health, metrics] = await Promise.all([api("/health"),
      api("/metrics", { accept: "text/plain" }).catch(() => null)]);
    if (mine !== s) return;
    mine.health = health;
    mine.metrics = metrics ? parseMetrics(metrics) : null;
    mine.error = null;
  } catch (err) {
    if (mine !== s) return;
    mine.error = err;
  }
  draw();
}

// Prometheus text: name{labels} value, comments skipped.
function parseMetrics(text) {
  const out = {};
  for (const line of text.split("\n")) {
    const m = line.match(/^([a-z_]+)(\{[^}]*\})?\s+(\S+)$/);
    if (!m) continue;
    (out[m[1]] ||= []).push({ labels: m[2] || "", value: Number(m[3]) });
  }
  return out;
}

const one = (metrics, name) => metrics?.[name]?.[0]?.value;

// An instance is "<host>-<pid>": grouped by host.
function byHost(instances) {
  const hosts = new Map();
  for (const i of instances) {
    const cut = i.lastIndexOf("-");
    const host = cut > 0 ? i.slice(0, cut) : i;
    const pid = cut > 0 ? i.slice(cut + 1) : "";
    hosts.set(host, [...(hosts.get(host) || []), pid]);
  }
  return [...hosts];
}

function services() {
  const h = s.health;
  const names = [...new Set([...EXPECTED, ...Object.keys(h.services)])];
  return html`<table>
    <thead><tr><th scope="col">Service</th><th scope="col" class="num">Instances</th><th scope="col">Hosts (pids)</th></tr></thead>
    <tbody>${names.map((name) => {
      const inst = h.services[name]?.instances || [];
      const needed = ["planner", "kinematics"].includes(name);
      return html`<tr class=${inst.length ? "" : needed ? "down" : "absent"}>
        <th scope="row">${name}</th>
        <td class="num">${inst.length}</td>
        <td>${inst.length ? byHost(inst).map(([host, pids]) => html`<span class="host"><strong>${host}</strong> ${pids.join(", ")}</span> `)
          : html`<span class=${needed ? "error-text" : "muted"}>${needed ? "none: no mission can fly" : name === "api" ? "(this API: see below)" : "none"}</span>`}</td>
      </tr>`;
    })}</tbody></table>`;
}

function activity() {
  const m = s.metrics;
  if (!m) return nothing;
  const byStatus = (m.flyalong_missions || []).map((x) => [x.labels.replace(/.*"(.*)".*/, "$1"), x.value]);
  return html`<section class="card" aria-labelledby="h-activity"><h2 id="h-activity">Activity</h2>
    <dl class="facts">
      <dt>States received</dt><dd>${(one(m, "flyalong_states_per_second") ?? 0).toFixed(1)} /s</dd>
      <dt>Missions waiting to fly</dt><dd>${one(m, "flyalong_missions_waiting") ?? "–"} of at most ${one(m, "flyalong_missions_waiting_limit") ?? "–"}</dd>
      <dt>Event streams open</dt><dd>${one(m, "flyalong_sse_clients") ?? "–"}</dd>
      <dt>Events stored</dt><dd>${one(m, "flyalong_events_stored_total") ?? "–"}</dd>
      <dt>Missions by status</dt><dd>${byStatus.filter(([, n]) => n).map(([k, n]) => `${k} ${n}`).join(", ") || "none"}</dd>
    </dl></section>`;
}

function about() {
  const x = s.system;
  if (!x) {
    return html`<section class="card"><p class=${s.systemError ? "error" : "muted"}>${s.systemError
      ? `This API's details: ${s.systemError.message}` : "Loading…"}</p></section>`;
  }
  return html`<section class="card" aria-labelledby="h-api"><h2 id="h-api">This API</h2>
      <dl class="facts">
        <dt>Instance</dt><dd>${x.api} on ${x.host}</dd>
        <dt>Listens on</dt><dd><code>${x.url}</code>${x.token ? " · token required" : ""}</dd>
        <dt>Bus</dt><dd>Zenoh ${x.bus.mode}, prefix <code>${x.bus.prefix}</code>; connects to
          <code>${x.bus.connect.join(", ") || "(none)"}</code>, listens on <code>${x.bus.listen.join(", ") || "(none)"}</code></dd>
        <dt>Database</dt><dd><code>${x.database}</code></dd>
        <dt>Recordings</dt><dd><code>${x.recordings}</code></dd>
        <dt>3D viewer</dt><dd>${x.viewer ? html`<a href=${x.viewer} target="_blank" rel="noopener">${x.viewer}</a>` : "–"}</dd>
        <dt>Limits</dt><dd>${x.limits.max_waiting} missions waiting; per mission ${x.limits.max_steps.toLocaleString()} control
          steps and ${x.limits.max_states.toLocaleString()} states; ${(x.limits.max_body / 1024).toFixed(0)} KiB per request</dd>
        <dt>API docs</dt><dd><a href="/docs">/docs</a> · <a href="/openapi.json">/openapi.json</a></dd>
      </dl></section>
    <section class="card" aria-labelledby="h-versions"><h2 id="h-versions">Versions</h2>
      <table class="compact"><tbody>${Object.entries(x.versions).map(([k, v]) => html`<tr><th scope="row">${k}</th><td>${v}</td></tr>`)}</tbody></table>
    </section>`;
}

function draw() {
  if (!s) return;
  const h = s.health;
  render(html`
    <div class="page-head"><h1 tabindex="-1">System</h1>
      ${h ? html`<span class=${`badge health-${h.status}`}>${h.status}</span>` : nothing}</div>
    ${s.error ? html`<p class="error" role="alert">${s.error.message}</p>` : nothing}
    ${h?.missing?.length ? html`<p class=${h.status === "ok" ? "warn" : "error"}>Not running: ${h.missing.join(", ")}.
      ${h.status !== "ok" ? "Missions wait until a planner and a kinematics service are up." : ""}</p>` : nothing}
    <div class="grid-2">
      <section class="card" aria-labelledby="h-services"><h2 id="h-services">Services on the bus</h2>
        ${h ? services() : html`<p class="muted">Loading…</p>`}
        <p class="muted small">From the bus's liveliness tokens; an instance is named host-pid.</p></section>
      ${activity()}
    </div>
    <div class="grid-2">${about()}</div>`, s.el);
}
