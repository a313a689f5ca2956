// Copies the browser libraries from node_modules (installed by `npm ci` from package-lock.json)
// into public/vendor, where the API serves them: the page loads nothing from elsewhere.
// Run by `make up` / `make test` (the Makefile's web step); writes public/vendor/VERSIONS.json.
import { cpSync, mkdirSync, readFileSync, readdirSync, rmSync, writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const modules = join(here, "node_modules");
const out = join(here, "public", "vendor");

// package -> [from (in the package), to (in public/vendor/<folder>)]
const FILES = {
  "lit-html": {
    folder: "lit-html",
    // lit-html's modules import each other by relative path: copy them all (the minified
    // production build at the package's top level and in directives/), but the hooks for
    // server-side rendering and old browsers.
    copy: () => [
      ...readdirSync(join(modules, "lit-html"))
        .filter((f) => f.endsWith(".js") && !f.startsWith("private-") && f !== "polyfill-support.js")
        .map((f) => [f, f]),
      ...readdirSync(join(modules, "lit-html", "directives")).filter((f) => f.endsWith(".js"))
        .map((f) => [`directives/${f}`, `directives/${f}`]),
      ["LICENSE", "LICENSE"],
    ],
  },
  uplot: {
    folder: "uplot",
    copy: () => [["dist/uPlot.iife.min.js", "uPlot.iife.min.js"], ["dist/uPlot.min.css", "uPlot.min.css"],
                 ["LICENSE", "LICENSE"]],
  },
  "js-yaml": {
    folder: "js-yaml",
    copy: () => [["dist/browser/js-yaml.esm.min.mjs", "js-yaml.mjs"], ["LICENSE", "LICENSE"]],
  },
};

rmSync(out, { recursive: true, force: true });
const versions = {};
for (const [name, spec] of Object.entries(FILES)) {
  const pkg = JSON.parse(readFileSync(join(modules, name, "package.json"), "utf8"));
  for (const [from, to] of spec.copy()) {
    const target = join(out, spec.folder, to);
    mkdirSync(dirname(target), { recursive: true });
    cpSync(join(modules, name, from), target);
  }
  versions[name] = { version: pkg.version, license: pkg.license };
}
writeFileSync(join(out, "VERSIONS.json"), JSON.stringify(versions, null, 2) + "\n");
console.log(`web/public/vendor: ${Object.entries(versions).map(([n, v]) => `${n} ${v.version}`).join(", ")}`);
