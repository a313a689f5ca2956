// Missions: the live table. Filters and search live in the hash (#/missions?status=running&q=x),
// so a view can be bookmarked; /events pushes every change, so the table never needs a reload.
import { api } from "./api.js";
import { go } from "./nav.js";
import { activityBadge, ago, deg, num, STATUSES, statusBadge, verdictBadge, VERDICTS, when } from "./format.js";
import { classMap, html, live, nothing, render, repeat } from "./html.js";

const LIMIT = 25;
let s = null; // this page's state while it is mounted

export async function mount(el, route) {
  document.title = "Missions · Flyalong";
  s = { el, items: [], next: null, cursors: [null], page: 0, filters: filtersOf(route), selected: new Set(),
    live: "connecting", error: null, loading: true, robots: [], fresh: new Set() };
  const mine = s;
  draw();
  api("/robots").then((r) => { mine.robots = r.map((x) => x.name); draw(); }).catch(() => {});
  // The feed first, then the list: nothing that changes in between is missed.
  const feed = new EventSource("/events");
  feed.onopen = () => { mine.live = "live"; load(); };
  feed.onerror = () => { mine.live = "reconnecting"; draw(); };
  feed.addEventListener("mission", (e) => merge(JSON.parse(e.data)));
  feed.addEventListener("deleted", (e) => remove(JSON.parse(e.data).id));
  const clock = setInterval(draw, 15000); // "2 min ago" moves on
  return () => {
    feed.close();
    clearInterval(clock);
    s = null;
  };
}

export function update(route) {
  if (!s) return;
  s.filters = filtersOf(route);
  s.cursors = [null];
  s.page = 0;
  load();
}

function filtersOf(route) {
  const q = route.query;
  return { status: q.get("status") || "", verdict: q.get("verdict") || "", robot: q.get("robot") || "",
    q: q.get("q") || "" };
}

function setFilter(name, value) {
  const f = { ...s.filters, [name]: value };
  const query = new URLSearchParams(Object.entries(f).filter(([, v]) => v));
  go(`#/missions${query.size ? `?${query}` : ""}`);
}

async function load() {
  const mine = s;
  if (!mine) return;
  const f = mine.filters;
  const query = new URLSearchParams({ limit: String(LIMIT) });
  for (const k of ["status", "verdict", "robot", "q"]) if (f[k]) query.set(k, f[k]);
  const cursor = mine.cursors[mine.page];
  if (cursor) query.set("cursor", cursor);
  mine.loading = true;
  draw();
  try {
    const page = await api(`/missions?${query}`);
    if (mine !== s) return;
    mine.items = page.items;
    mine.next = page.next_cursor;
    mine.error = null;
  } catch (err) {
    if (mine !== s) return;
    mine.error = err;
  }
  mine.loading = false;
  draw();
}

function matches(m) {
  const f = s.filters;
  return (!f.status || m.status === f.status) && (!f.verdict || m.verdict === f.verdict)
    && (!f.robot || m.robot === f.robot) && (!f.q || m.id.includes(f.q.toLowerCase()));
}

function merge(m) {
  if (!s) return;
  const i = s.items.findIndex((x) => x.id === m.id);
  if (i >= 0) {
    if (matches(m)) s.items[i] = m;
    else s.items.splice(i, 1);
  } else if (s.page === 0 && matches(m)) {
    // Newest first, as the API lists them; the page keeps its length.
    s.items.push(m);
    s.items.sort((a, b) => (a.created < b.created ? 1 : a.created > b.created ? -1 : a.id < b.id ? 1 : -1));
    if (s.items.length > LIMIT) s.items.length = LIMIT;
    s.fresh.add(m.id);
    setTimeout(() => { s?.fresh.delete(m.id); draw(); }, 4000);
  }
  draw();
}

function remove(id) {
  if (!s) return;
  s.items = s.items.filter((x) => x.id !== id);
  s.selected.delete(id);
  draw();
}

function page(delta) {
  if (delta > 0) {
    s.cursors[s.page + 1] = s.next;
    s.page += 1;
  } else {
    s.page = Math.max(0, s.page - 1);
  }
  load();
}

function toggle(id, on) {
  if (on) s.selected.add(id);
  else s.selected.delete(id);
  draw();
}

function row(m) {
  const n = m.numbers;
  const below = n.min_clearance != null && n.safety_clearance != null && n.min_clearance < n.safety_clearance;
  return html`<tr class=${classMap({ fresh: s.fresh.has(m.id) })} data-mission=${m.id}>
    <td class="pick"><input type="checkbox" aria-label=${`Select ${m.id} to compare`}
      .checked=${live(s.selected.has(m.id))} @change=${(e) => toggle(m.id, e.target.checked)}></td>
    <th scope="row" class="id"><a href=${`#/missions/${m.id}`}>${m.id}</a>
      ${m.description ? html`<div class="desc" title=${m.description}>${m.description}</div>` : nothing}</th>
    <td data-label="Status">${statusBadge(m.status, m.reason)}${activityBadge(m.activity)}</td>
    <td data-label="Verdict">${verdictBadge(m.verdict)}</td>
    <td data-label="Min clearance (mm)" class=${classMap({ num: true, bad: below })}>${
      n.min_clearance == null ? "–" : (n.min_clearance * 1000).toFixed(1)}</td>
    <td data-label="Base drift, circle (°)" class="num">${n.circle_base_rotation_deg == null ? "–" : n.circle_base_rotation_deg.toFixed(3)}</td>
    <td data-label="Base drift, mission (°)" class="num">${n.base_rotation_deg == null ? "–" : n.base_rotation_deg.toFixed(3)}</td>
    <td data-label="Max tracking error (mm)" class="num" title=${n.max_err_rot_deg == null ? "" : `rotation ${deg(n.max_err_rot_deg, 6)}`}>${
      n.max_err_pos == null ? "–" : num(n.max_err_pos * 1000, 3)}</td>
    <td data-label="Duration (s)" class="num">${n.duration == null ? "–" : n.duration.toFixed(1)}</td>
    <td data-label="Robot">${m.robot}</td>
    <td data-label="Created" class="when" title=${when(m.created)}>${ago(m.created)}</td>
  </tr>`;
}

function draw() {
  if (!s) return;
  const f = s.filters;
  const ids = [...s.selected];
  render(html`
    <div class="page-head">
      <h1 tabindex="-1">Missions</h1>
      <span class=${`live-pill live-${s.live}`} role="status">${s.live === "live" ? "● live" : s.live === "connecting"
        ? "connecting…" : "reconnecting…"}</span>
      <div class="spacer"></div>
      <button type="button" ?disabled=${ids.length < 2}
        @click=${() => go(`#/compare?ids=${ids.map(encodeURIComponent).join(",")}`)}>Compare selected (${ids.length})</button>
      <a class="button primary" href="#/new">New mission</a>
    </div>
    <form class="filters" role="search" @submit=${(e) => { e.preventDefault(); setFilter("q", e.target.q.value.trim()); }}>
      <label>Search by id <input type="search" name="q" .value=${live(f.q)} placeholder="part of an id"
        @search=${(e) => setFilter("q", e.target.value.trim())}></label>
      <label>Status <select @change=${(e) => setFilter("status", e.target.value)}>
        <option value="" ?selected=${!f.status}>any</option>
        ${STATUSES.map((x) => html`<option ?selected=${f.status === x}>${x}</option>`)}</select></label>
      <label>Verdict <select @change=${(e) => setFilter("verdict", e.target.value)}>
        <option value="" ?selected=${!f.verdict}>any</option>
        ${VERDICTS.map((x) => html`<option ?selected=${f.verdict === x}>${x}</option>`)}</select></label>
      <label>Robot <select @change=${(e) => setFilter("robot", e.target.value)}>
        <option value="" ?selected=${!f.robot}>any</option>
        ${[...new Set([...s.robots, ...(f.robot ? [f.robot] : [])])].map((x) =>
          html`<option ?selected=${f.robot === x}>${x}</option>`)}</select></label>
      <button type="submit">Search</button>
      ${f.status || f.verdict || f.robot || f.q ? html`<a href="#/missions">Clear filters</a>` : nothing}
    </form>
    ${s.error ? html`<p class="error" role="alert">${s.error.message}</p>` : nothing}
    <div class="table-wrap" tabindex="0" role="region" aria-label="Missions table">
      <table class="missions cards" aria-busy=${s.loading ? "true" : "false"}>
        <thead><tr>
          <th scope="col"><span class="sr-only">Compare</span></th>
          <th scope="col">Mission</th><th scope="col">Status</th><th scope="col">Verdict</th>
          <th scope="col" class="num" title="closest approach of any monitored pair of bodies">Min clearance (mm)</th>
          <th scope="col" class="num" title="the base's attitude change over the first closed circle">Base drift, circle (°)</th>
          <th scope="col" class="num" title="the base's attitude change from start to end">Base drift, mission (°)</th>
          <th scope="col" class="num" title="largest probe position error against the plan">Max tracking error (mm)</th>
          <th scope="col" class="num" title="simulated time">Duration (s)</th>
          <th scope="col">Robot</th><th scope="col">Created</th>
        </tr></thead>
        <tbody>${repeat(s.items, (m) => m.id, row)}</tbody>
      </table>
      ${!s.loading && !s.items.length ? html`<p class="empty">${f.status || f.verdict || f.robot || f.q
        ? "No mission matches these filters." : html`No missions yet: <a href="#/new">submit one</a>, or run
          <code>flyalong submit models/missions/paper-circle.yaml</code>.`}</p>` : nothing}
    </div>
    <nav class="pager" aria-label="Pages">
      <button type="button" ?disabled=${s.page === 0} @click=${() => page(-1)}>← Newer</button>
      <span>page ${s.page + 1}</span>
      <button type="button" ?disabled=${!s.next} @click=${() => page(1)}>Older →</button>
    </nav>`, s.el);
}

