// /system, asked once per page load: the viewer's URL does not change while the page is open.
import { api } from "./api.js";

let info = null;
export async function systemInfo() {
  if (!info) info = api("/system").catch((err) => { info = null; throw err; });
  return info;
}

const robots = new Map();
export async function robotInfo(name) {
  if (!robots.has(name)) robots.set(name, api(`/robots/${encodeURIComponent(name)}`).catch(() => null));
  return robots.get(name);
}
