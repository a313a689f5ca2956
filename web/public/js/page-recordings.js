// Recordings: the recorder's files (GET /recordings), to download or to play in the viewer
// (POST /recordings/<name>/play starts the API's playback viewer on that file).
import { api } from "./api.js";
import { bytes, fixed, verdictBadge, when } from "./format.js";
import { html, nothing, render } from "./html.js";

let s = null;

export async function mount(el) {
  document.title = "Recordings · Flyalong";
  s = { el, list: null, error: null, playing: null, busy: "", embed: false };
  draw();
  await load();
  const timer = setInterval(load, 10000); // new files appear as missions fly
  api("/playback").then((p) => { if (s && p) { s.playing = p; draw(); } }).catch(() => {});
  return () => {
    clearInterval(timer);
    s = null;
  };
}

async function load() {
  const mine = s;
  try {
    const list = await api("/recordings");
    if (mine !== s) return;
    mine.list = list;
    mine.error = null;
  } catch (err) {
    if (mine !== s) return;
    mine.error = err;
  }
  draw();
}

async function play(r) {
  s.busy = r.name;
  draw();
  try {
    s.playing = await api(r.play, { method: "POST" });
    s.embed = true; // asked for: shown here at once (not on every visit: a 3D page is heavy)
    s.error = null;
  } catch (err) {
    s.error = err;
  }
  s.busy = "";
  draw();
  document.getElementById("playing")?.focus();
}

function draw() {
  if (!s) return;
  const items = s.list?.items || [];
  render(html`
    <div class="page-head"><h1 tabindex="-1">Recordings</h1>
      <span class="muted small">${s.list ? html`in <code>${s.list.folder}</code>` : ""}</span>
      <div class="spacer"></div><button type="button" @click=${load}>Refresh</button></div>
    ${s.error ? html`<p class="error" role="alert">${s.error.message}</p>` : nothing}
    ${s.playing ? html`<section class="card playing" id="playing" tabindex="-1" aria-labelledby="h-playing">
      <h2 id="h-playing">In the playback viewer: ${s.playing.recording}</h2>
      <p>It plays from its start, with Play, Pause, speed and the time slider.</p>
      <div class="actions">
        <a class="button primary" href=${s.playing.url} target="_blank" rel="noopener">Open the playback viewer</a>
        <button type="button" @click=${() => { s.embed = !s.embed; draw(); }}>${s.embed ? "Hide it here" : "Show it here"}</button>
        <span class="muted small">${s.playing.url}</span></div>
      ${s.embed ? html`<iframe class="viewer" src=${s.playing.url} title=${`Playback viewer: ${s.playing.recording}`}></iframe>` : nothing}
    </section>` : nothing}
    <div class="table-wrap" tabindex="0" role="region" aria-label="Recordings table">
      <table class="cards no-pick">
        <thead><tr><th scope="col">File</th><th scope="col">Mission</th><th scope="col">Recorded</th>
          <th scope="col" class="num">Length (s)</th><th scope="col">Outcome</th><th scope="col">Verdict</th>
          <th scope="col" class="num">Messages</th><th scope="col" class="num">Size</th><th scope="col">Actions</th></tr></thead>
        <tbody>${items.map((r) => html`<tr>
          <th scope="row" class="file">${r.name}${r.state !== "ok" ? html` <span class="badge badge-warn">${r.state}</span>` : nothing}</th>
          <td data-label="Mission">${r.mission ? html`<a href=${`#/missions/${r.mission_id}`}>${r.mission_id}</a>` : r.mission_id}</td>
          <td data-label="Recorded">${when(r.started)}</td>
          <td data-label="Length (s)" class="num">${fixed(r.duration, 1)}</td>
          <td data-label="Outcome">${r.status}${r.reason && r.reason !== r.status ? html` <span class="reason">${r.reason}</span>` : nothing}</td>
          <td data-label="Verdict">${verdictBadge(r.verdict)}</td>
          <td data-label="Messages" class="num">${r.messages.toLocaleString()}</td>
          <td data-label="Size" class="num">${bytes(r.size)}</td>
          <td class="row-actions wide-cell">
            <button type="button" @click=${() => play(r)} ?disabled=${!!s.busy} aria-label=${`Play ${r.name} in the viewer`}>
              ${s.busy === r.name ? "Opening…" : "Play in the viewer"}</button>
            <a href=${r.download} download aria-label=${`Download ${r.name}`}>Download</a></td>
        </tr>`)}</tbody>
      </table>
      ${s.list && !items.length ? html`<p class="empty">No recordings yet: the recorder writes one per mission.</p>` : nothing}
      ${!s.list && !s.error ? html`<p class="muted">Loading…</p>` : nothing}
    </div>`, s.el);
}
