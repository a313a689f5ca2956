// How numbers, times and outcomes are written on every page (one place, so a unit never
// changes between the table, the mission page and the comparison).
import { html, nothing } from "./html.js";

export const TERMINAL = ["completed", "failed", "cancelled"];
export const ACTIVE = ["submitted", "accepted", "queued", "planned", "running"];
export const STATUSES = [...ACTIVE, ...TERMINAL];
export const VERDICTS = ["safe", "clearance-violated", "collision", "unchecked"];

const missing = (v) => v === null || v === undefined || Number.isNaN(v);

// Significant digits: drifts and errors span many decades (1.6e-14 m of CoM drift).
export function num(v, digits = 4) {
  if (missing(v)) return "–";
  if (v === Infinity) return "∞";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return v.toExponential(digits - 1).replace(/\.?0+e/, "e");
  return String(Number(v.toPrecision(digits)));
}
export const fixed = (v, d = 3) => (missing(v) ? "–" : v.toFixed(d));
export const deg = (v, d = 3) => (missing(v) ? "–" : `${v.toFixed(d)}°`);
export const mm = (m, d = 1) => (missing(m) ? "–" : `${(m * 1000).toFixed(d)} mm`);
export const mmSig = (m) => (missing(m) ? "–" : `${num(m * 1000)} mm`);
export const seconds = (s, d = 1) => (missing(s) ? "–" : `${s.toFixed(d)} s`);
export const rtf = (v) => (v === "Infinity" || v === Infinity ? "as fast as possible" : `${v}×`);

export function bytes(n) {
  if (missing(n)) return "–";
  const units = ["B", "KiB", "MiB", "GiB"];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) {
    n /= 1024;
    i += 1;
  }
  return i === 0 ? `${n} B` : `${n.toFixed(1)} ${units[i]}`;
}

export function when(iso) {
  if (!iso) return "–";
  const d = new Date(iso);
  return d.toLocaleString(undefined, { year: "numeric", month: "2-digit", day: "2-digit",
    hour: "2-digit", minute: "2-digit", second: "2-digit" });
}

export function ago(iso, now = Date.now()) {
  if (!iso) return "–";
  const s = Math.max(0, (now - new Date(iso).getTime()) / 1000);
  if (s < 60) return `${Math.round(s)} s ago`;
  if (s < 3600) return `${Math.round(s / 60)} min ago`;
  if (s < 86400) return `${(s / 3600).toFixed(1)} h ago`;
  return `${Math.round(s / 86400)} d ago`;
}

const VERDICT_TEXT = { safe: "SAFE", "clearance-violated": "CLEARANCE VIOLATED", collision: "COLLISION",
  unchecked: "UNCHECKED" };

export function verdictBadge(verdict) {
  if (!verdict) return html`<span class="badge badge-none" title="no verdict yet">–</span>`;
  return html`<span class="badge verdict-${verdict}">${VERDICT_TEXT[verdict] || verdict}</span>`;
}

export function statusBadge(status, reason) {
  return html`<span class="badge status-${status}">${status}</span>${reason && status !== "cancelled"
    ? html` <span class="reason">${reason}</span>` : nothing}`;
}

export const verdictWords = (v) => VERDICT_TEXT[v] || v || "–";

// What a mission not ended is doing now (Mission.activity, from the kinematics' events): a wait
// stands out, so that a mission held back by its collision check is told from one flying.
export const ACTIVITY_TEXT = { queued: "queued for a flight slot", "waiting-for-checker": "waiting for a collision service",
  flying: "flying", "waiting-for-check": "waiting for the collision check", "waiting-for-verdict": "waiting for its verdict" };

export function activityBadge(activity, detail = "") {
  if (!activity) return nothing;
  const waiting = activity !== "flying";
  return html`<span class=${`activity activity-${activity}${waiting ? " activity-waiting" : ""}`} title=${detail}
    data-activity=${activity}>${ACTIVITY_TEXT[activity] || activity}</span>`;
}

// A coverage's verdict (MissionSummary.coverage): `unchecked` is grey and says so, never green.
const COVERAGE_TEXT = { covered: "COVERED", "not-covered": "NOT COVERED", unchecked: "UNCHECKED" };

export function coverageBadge(verdict) {
  if (!verdict) return html`<span class="badge badge-none" title="no coverage verdict yet">–</span>`;
  return html`<span class=${`badge coverage-${verdict}`}>${COVERAGE_TEXT[verdict] || verdict}</span>`;
}

// A share of the coverage region (%), to two decimals everywhere it is written.
export const pct = (v, d = 2) => (missing(v) ? "–" : `${v.toFixed(d)} %`);
