// A mission page's Coverage panel (a mission whose spec has a `coverage`): while it flies, the
// share of the region looked at within spec so far (the collision check's CoverageUpdates, as the
// SSE stream's `event: coverage`); once it has ended, the summary's figures and verdict against
// the required share, and coverage.png (GET /missions/{id}/plots/coverage.png: the API draws it
// from the recording, as `flyalong simulate` does, with the footprint's path: a client-side heat
// map would need the region's 90 000 sample positions sent and drawn, for the same picture).
import { html, nothing } from "./html.js";
import { coverageBadge, fixed, num, pct, TERMINAL } from "./format.js";
import { coverageOf, requiredOf } from "./coverage.js";

// `live`: liveCoverage() of the newest update (null: none yet); `image`: {state: "loading" |
// "loaded" | "failed", note, tries} of coverage.png, and `onImage(state, event)` to report it.
export function coveragePanel(m, live, image, onImage) {
  const ended = TERMINAL.includes(m.status);
  const c = coverageOf(m);
  const required = c?.required ?? requiredOf(m.spec);
  return html`<section class="card coverage-card" aria-labelledby="h-coverage">
    <h2 id="h-coverage">Coverage</h2>
    <div class="coverage-big">${c ? coverageBadge(c.verdict) : nothing}
      <span class="muted">required: <span data-figure="required">${pct(required, 1)}</span> of the region within spec</span></div>
    ${c ? figures(c) : html`<p class="muted" data-figure="live">${liveLine(live, ended)}</p>`}
    ${c?.counted ? picture(m, image, onImage) : nothing}
  </section>`;
}

function figures(c) {
  if (!c.counted) {
    return html`<p class="warn">Not counted${c.detail ? `: ${c.detail}` : ""}. The region's looks are unknown:
      this says nothing about whether it was covered.</p>`;
  }
  return html`<p class="headline"><strong data-figure="within">${pct(c.within)}</strong> of the region looked at within spec
      <span class="muted">(${c.samples.toLocaleString()} samples, ${c.sensorSamples.toLocaleString()} sensor samples)</span></p>
    <dl class="facts">
      <dt>Sighted at all (any look)</dt><dd data-figure="any-look">${pct(c.anyLook)}</dd>
      <dt>Looks per sample, mean</dt><dd data-figure="mean">${num(c.mean, 4)}</dd>
      <dt>Looks per sample, least</dt><dd data-figure="least">${c.least}</dd>
    </dl>`;
}

function liveLine(live, ended) {
  if (live) {
    return html`So far: <strong>${pct(live.within)}</strong> of the region looked at within spec, after
      ${live.sensorSamples.toLocaleString()} sensor samples (t = ${fixed(live.t, 1)} s).
      The verdict comes with the summary.`;
  }
  return ended ? "Waiting for the summary…" : "Counted from the states as they are checked: the share so far shows here while it flies.";
}

function picture(m, image, onImage) {
  const href = m.links.plots.coverage;
  if (!href) return nothing;
  // The API draws it from the recording, once the recorder has closed it.
  if (m.recording?.state === "not-recorded") {
    return html`<p class="muted small">No heat map: it is drawn from the recording, and the mission was not recorded.</p>`;
  }
  if (!m.artifacts?.recording) {
    return html`<p class="muted small">The heat map of looks is drawn from the recording once the recorder has closed it.</p>`;
  }
  if (image.state === "failed") return html`<p class="muted small">No heat map: ${image.note}</p>`;
  return html`<a href=${href} target="_blank" rel="noopener" title="the heat map at full size">
      <img class="coverage-map" src=${image.tries ? `${href}?try=${image.tries}` : href} @load=${(e) => onImage("loaded", e)} @error=${(e) => onImage("failed", e)}
        alt="The coverage region as a heat map of looks within spec per sample (grey: never looked at), the footprint's path over it"></a>
    ${image.state === "loading" ? html`<p class="muted small">Drawing the heat map from the recording (a few seconds the first time)…</p>` : nothing}
    <p class="muted small">One colour rule with the viewer and the recording: viridis from one look to the 95th percentile of the looks, grey for none.</p>`;
}
