// Navigation: the hash a page is at, and going to another. The shell (app.js) routes on
// `hashchange`; pages call go() and never import the shell, so no module imports back up.
export function parseHash(hash = location.hash) {
  const [path, query = ""] = hash.replace(/^#/, "").split("?");
  const parts = path.split("/").filter(Boolean);
  return { parts, query: new URLSearchParams(query) };
}

// To `hash`; to the same hash again, the page is routed anew (a "go" to where it is reloads it).
export function go(hash) {
  if (location.hash === hash) window.dispatchEvent(new HashChangeEvent("hashchange"));
  else location.hash = hash;
}
