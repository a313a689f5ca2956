// Foxglove's own schema-parsing code, as Foxglove published it on npm.
//
// `parseChannel` and `parseJsonSchema` (Foxglove's mcap-support: what the Foxglove app, and
// Lichtblick, its fork, run on every channel of an MCAP file they open) were never published
// as a package of their own. The one published copy is inside `@foxglove/studio-base`
// (1.48.0, the app's core): its webpack build ships them, compiled but not minified, in the
// chunk of the MCAP data source's worker. This module finds that chunk by its content, takes
// the mcap-support modules out of it as they are, and evaluates them with their imports
// resolved to the same npm packages the app bundled (protobufjs, @protobufjs/base64); the
// imports only other encodings use (ROS, FlatBuffers) are left unresolved: using one throws.

import { readdirSync, readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, join } from "node:path";

const require = createRequire(import.meta.url);
const START = "CONCATENATED MODULE: ../mcap-support/src/parseJsonSchema.ts";
const END = "CONCATENATED MODULE: ../mcap-support/src/decompressHandlers.ts";
// The app's bundled imports this test resolves, by the path webpack names in its comment.
const RESOLVED = {
  "../../node_modules/protobufjs/index.js": "protobufjs",
  "../../node_modules/protobufjs/ext/descriptor/index.js": "protobufjs/ext/descriptor",
  "../../node_modules/@protobufjs/base64/index.js": "@protobufjs/base64",
};

function unresolved(path) {
  const fail = () => {
    throw new Error(`${path} is not loaded by this test (only JSON and protobuf channels are read)`);
  };
  return new Proxy(fail, { get: fail, apply: fail, construct: fail });
}

export function studioBaseVersion() {
  return require("@foxglove/studio-base/package.json").version;
}

/** {parseChannel, parseJsonSchema, chunk}: Foxglove's functions and the file they came from. */
export function loadFoxgloveParsers() {
  const assets = join(dirname(require.resolve("@foxglove/studio-base/package.json")), "assets");
  for (const name of readdirSync(assets).filter((n) => n.endsWith(".js")).sort()) {
    const text = readFileSync(join(assets, name), "utf8");
    const end = text.indexOf(END);
    if (text.indexOf(START) < 0 || end < 0) {
      continue;
    }
    // The module's code from its first line: its imports, then the mcap-support modules.
    const head = text.lastIndexOf("__webpack_require__) => {", text.indexOf(START));
    const body = text.slice(head + "__webpack_require__) => {".length, end);
    const paths = new Map();
    for (const m of body.matchAll(/\/\/ EXTERNAL MODULE: (\S+)\n(?:var|const|let) \w+ = __webpack_require__\((\d+)\)/g)) {
      paths.set(Number(m[2]), m[1]);
    }
    const webpackRequire = (id) => {
      const path = paths.get(id);
      return RESOLVED[path] != undefined ? require(RESOLVED[path]) : unresolved(path ?? String(id));
    };
    webpackRequire.n = (module) => () => (module && module.__esModule ? module.default : module);
    webpackRequire.d = (exports, getters) => {
      for (const [key, get] of Object.entries(getters)) {
        Object.defineProperty(exports, key, { enumerable: true, get });
      }
    };
    // eslint-disable-next-line no-new-func
    const evaluate = new Function("__webpack_require__", `${body}\n;return { parseChannel, parseJsonSchema };`);
    return { ...evaluate(webpackRequire), chunk: `@foxglove/studio-base@${studioBaseVersion()}/assets/${name}` };
  }
  throw new Error("no chunk of @foxglove/studio-base holds Foxglove's mcap-support");
}
