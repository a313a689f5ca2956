// Paths into a mission spec as the API names its fields: `trajectory[1].circle.radius`,
// `initial.joints_deg[2]`. The form keeps a data path (without the segment's type) per input;
// the API's path has the segment type after `trajectory[i]` (its union tag).

export function tokens(path) {
  const out = [];
  for (const part of path.split(".")) {
    const m = part.match(/^([^[\]]*)((?:\[\d+\])*)$/);
    if (!m) {
      out.push(part);
      continue;
    }
    if (m[1]) out.push(m[1]);
    for (const i of m[2].matchAll(/\[(\d+)\]/g)) out.push(Number(i[1]));
  }
  return out;
}

export function join(parts) {
  let out = "";
  for (const p of parts) out += typeof p === "number" ? `[${p}]` : (out ? "." : "") + p;
  return out;
}

export function getAt(obj, path) {
  let v = obj;
  for (const t of tokens(path)) {
    if (v == null) return undefined;
    v = v[t];
  }
  return v;
}

// value undefined: the key is removed (an optional field left empty)
export function setAt(obj, path, value) {
  const ts = tokens(path);
  let v = obj;
  for (let i = 0; i < ts.length - 1; i++) {
    if (v[ts[i]] == null) v[ts[i]] = typeof ts[i + 1] === "number" ? [] : {};
    v = v[ts[i]];
  }
  const last = ts[ts.length - 1];
  if (value === undefined) {
    if (Array.isArray(v)) v[last] = null;
    else delete v[last];
  } else {
    v[last] = value;
  }
}

// The API's name of a data path: trajectory[i].x -> trajectory[i].<type>.x
export function apiPath(spec, path) {
  const ts = tokens(path);
  if (ts[0] === "trajectory" && typeof ts[1] === "number" && ts.length > 2) {
    const type = spec.trajectory?.[ts[1]]?.type;
    if (type) return join([ts[0], ts[1], type, ...ts.slice(2)]);
  }
  return path;
}

// Where an error goes: the deepest of `known` paths that the error's path starts with.
export function placeError(field, known) {
  let ts = tokens(field);
  while (ts.length) {
    const p = join(ts);
    if (known.has(p)) return p;
    ts = ts.slice(0, -1);
  }
  return null;
}
