// The dashboard's shell: the header (navigation, the system's health), the hash router
// (#/missions, #/new, #/missions/<id>, #/compare?ids=a,b, #/sweeps, #/sweeps/<id>, #/recordings,
// #/system) and the
// token form. Each page module exports mount(element, route) -> cleanup function.
import { api, onUnauthorized, setToken } from "./api.js";
import { html, render } from "./html.js";
import { parseHash } from "./nav.js";
import * as compare from "./page-compare.js";
import * as mission from "./page-mission.js";
import * as missions from "./page-missions.js";
import * as newMission from "./page-new.js";
import * as recordings from "./page-recordings.js";
import * as sweeps from "./page-sweeps.js";
import * as system from "./page-system.js";

const NAV = [
  ["#/missions", "Missions", missions],
  ["#/new", "New mission", newMission],
  ["#/compare", "Compare", compare],
  ["#/sweeps", "Sweeps", sweeps],
  ["#/recordings", "Recordings", recordings],
  ["#/system", "System", system],
];

function pageFor({ parts }) {
  if (parts.length === 0 || (parts[0] === "missions" && parts.length === 1)) return missions;
  if (parts[0] === "missions" && parts.length === 2) return mission;
  if (parts[0] === "sweeps" && parts.length <= 2) return sweeps;
  return NAV.find(([href]) => href === `#/${parts[0]}`)?.[2] || null;
}

let cleanup = null;
let current = null;
let routed = false;
const main = document.getElementById("main");

async function route() {
  const r = parseHash();
  const page = pageFor(r);
  const key = `${r.parts.join("/")}?${r.query}`;
  if (page === current?.page && page?.update && current.key !== key) {
    current.key = key; // the same page with other parameters (a filter): it updates itself
    page.update(r);
    highlight(r);
    return;
  }
  if (cleanup) cleanup();
  cleanup = null;
  main.replaceChildren();
  current = { page, key };
  highlight(r);
  if (!page) {
    document.title = "Not found · Flyalong";
    render(html`<h1 tabindex="-1">Not found</h1><p>No page <code>${location.hash}</code>.
      <a href="#/missions">The missions</a>.</p>`, main);
    return;
  }
  const el = document.createElement("div");
  main.append(el);
  const navigated = routed;
  routed = true;
  cleanup = (await page.mount(el, r)) || null;
  // After a navigation (not the first load: Tab starts at the skip link then), focus goes to
  // the new page's heading, so a screen reader says where it is and Tab goes on from there.
  if (navigated && current.page === page) main.querySelector("h1")?.focus({ preventScroll: true });
}

function highlight({ parts }) {
  const section = parts[0] === "missions" && parts.length === 2 ? null : `#/${parts[0] || "missions"}`;
  document.querySelectorAll("nav.main a").forEach((a) => {
    if (a.getAttribute("href") === section) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  });
}

// The header's health pill: /health every 5 s (no token needed).
async function health() {
  const el = document.getElementById("health");
  let state;
  let text;
  try {
    const h = await api("/health");
    state = h.status;
    text = h.status === "ok" ? "system ok" : `degraded: no ${h.missing.join(", ")}`;
  } catch (err) {
    state = "down";
    text = err.status === 503 ? "database down" : "API unreachable";
  }
  render(html`<a href="#/system" class="health health-${state}" title="System status">${text}</a>`, el);
}

function tokenDialog() {
  const dialog = document.getElementById("token-dialog");
  if (dialog.open) return;
  render(html`<form method="dialog" @submit=${(e) => {
    const token = new FormData(e.target).get("token");
    if (token) setToken(token);
    setTimeout(() => route(), 0);
  }}>
    <h2>This API needs a token</h2>
    <p>It runs with <code>FLYALONG_API_TOKEN</code>. The token is kept in a cookie of this
      site only.</p>
    <label>API token <input name="token" type="password" autocomplete="current-password" required></label>
    <div class="actions"><button type="submit">Use the token</button></div>
  </form>`, dialog);
  dialog.showModal();
}

render(html`${NAV.map(([href, label]) => html`<a href=${href}>${label}</a>`)}`,
  document.querySelector("nav.main"));
onUnauthorized(tokenDialog);
window.addEventListener("hashchange", route);
if (!location.hash) history.replaceState(null, "", "#/missions");
route();
health();
setInterval(health, 5000);
