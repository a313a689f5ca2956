// The API, same origin. Errors are RFC 9457 problem details: ApiError keeps the problem and its
// `errors` (every bad field by its path), so a form can show each message beside its field.

export class ApiError extends Error {
  constructor(status, problem) {
    super(problem?.detail || problem?.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem || {};
    this.errors = problem?.errors || [];
  }
}

// Listeners told when the API asks for a token (401): the app shows the token form.
const unauthorized = new Set();
export function onUnauthorized(fn) {
  unauthorized.add(fn);
  return () => unauthorized.delete(fn);
}

// The token lives in a cookie (an EventSource cannot send a header); SameSite=Strict keeps
// other sites' pages from using it.
export function setToken(token) {
  const value = encodeURIComponent(token);
  document.cookie = `flyalong_token=${value}; path=/; SameSite=Strict`;
}

export async function api(path, { method = "GET", json, yaml, signal, accept = "application/json" } = {}) {
  const headers = { Accept: accept };
  let body;
  if (json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(json);
  } else if (yaml !== undefined) {
    headers["Content-Type"] = "application/yaml";
    body = yaml;
  }
  let response;
  try {
    response = await fetch(path, { method, headers, body, signal, credentials: "same-origin" });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, { title: "The API does not answer", detail: `${method} ${path}: ${err.message}` });
  }
  if (response.status === 401) unauthorized.forEach((fn) => fn());
  if (!response.ok) {
    let problem;
    try {
      problem = await response.json();
    } catch {
      problem = { title: response.statusText, detail: `${method} ${path}: HTTP ${response.status}` };
    }
    throw new ApiError(response.status, problem);
  }
  if (response.status === 204) return null;
  const type = response.headers.get("content-type") || "";
  return type.includes("json") ? response.json() : response.text();
}

// JSON has no inf: the API sends and takes the string "Infinity" (a real-time factor).
export const INF = "Infinity";
export function number(value) {
  if (value === INF || value === "inf") return Infinity;
  return typeof value === "number" ? value : Number(value);
}
