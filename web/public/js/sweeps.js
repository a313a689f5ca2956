// A sweep's numbers as the Sweeps page writes them, kept free of the DOM so Node can test them
// (tests/system/test_dashboard_js.py): how far it is, its pass rate, a dispersion's parameters.

// pending: stored, not yet sent; running: on Ray. Every other run status is an end.
export const RUN_ACTIVE = ["pending", "running"];
export const SWEEP_ACTIVE = ["pending", "running"];

// Runs that have ended (a mission outcome, or `error`: not executed after every attempt).
export function runsDone(progress) {
  return Object.entries(progress || {}).reduce((n, [status, k]) => (RUN_ACTIVE.includes(status) ? n : n + k), 0);
}

// A pass rate (0..1) as a percentage; null until the report is written.
export function passRate(rate) {
  if (rate === null || rate === undefined) return "–";
  return `${(rate * 100).toFixed(1)}%`;
}

// What a dispersion draws from: its distribution's parameters and whether it adds or replaces.
export function dispersionParameters(d) {
  const parts = d.distribution === "uniform" ? [`low ${d.low}`, `high ${d.high}`]
    : d.distribution === "normal" ? [`mean ${d.mean ?? 0}`, `std ${d.std}`]
      : [`values ${(d.values || []).join(", ")}`];
  // The API's default: uniform and normal are offsets, a grid absolute (SweepSpec's Dispersion).
  const offset = d.mode ? d.mode === "offset" : d.distribution !== "grid";
  return `${parts.join(", ")} · ${offset ? "added to the base" : "replaces the base"}`;
}

// The dispersed fields that any run has, in the order the sweep file lists them.
export function valueColumns(dispersions, runs) {
  const seen = (dispersions || []).map((d) => d.path);
  for (const r of runs || []) for (const k of Object.keys(r.values || {})) if (!seen.includes(k)) seen.push(k);
  return seen.filter((k) => (runs || []).some((r) => k in (r.values || {})));
}

// Whether a page of sweeps needs polling: the API has no event feed for sweeps.
export const anyActive = (sweeps) => (sweeps || []).some((s) => SWEEP_ACTIVE.includes(s.status));

// Runs that "Rerun failed" would send again (the API's RERUN: not executed to their end).
export const rerunnable = (runs) => (runs || []).filter((r) => ["pending", "running", "error"].includes(r.status));
