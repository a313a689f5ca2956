// lit-html, from public/vendor (copied from npm by web/vendor.mjs): templates that escape what
// they interpolate, and update the DOM in place.
export { html, nothing, render, svg } from "/ui/vendor/lit-html/lit-html.js";
export { classMap } from "/ui/vendor/lit-html/directives/class-map.js";
export { ifDefined } from "/ui/vendor/lit-html/directives/if-defined.js";
export { live } from "/ui/vendor/lit-html/directives/live.js";
export { ref, createRef } from "/ui/vendor/lit-html/directives/ref.js";
export { repeat } from "/ui/vendor/lit-html/directives/repeat.js";
