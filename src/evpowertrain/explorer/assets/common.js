// What every explorer page's script shares, before the page's own (one <script>): the data,
// and small helpers to read it and to write numbers and tables.
const EVPT = (() => {
  "use strict";
  const DATA = JSON.parse(document.getElementById("evpt-data").textContent);

  // A float32 array stored as base64 (evpowertrain.explorer.details.float32_b64).
  function decode(b64) {
    const bin = atob(b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }

  // `digits` significant digits, no trailing zeros; "-" where there is no value.
  function fmt(value, digits) {
    if (value === null || value === undefined || Number.isNaN(value)) return "-";
    if (typeof value === "boolean") return value ? "yes" : "no";
    if (typeof value !== "number") return String(value);
    return Number(value).toPrecision(digits || 4).replace(/\.?0+$/, (m) => (m.includes(".") ? "" : m));
  }

  // `decimals` decimals (a "+" before a positive value with `sign`), never "-0.00".
  function fixed(value, decimals, sign) {
    if (value === null || value === undefined || Number.isNaN(value)) return "-";
    let text = Number(value).toFixed(decimals);
    if (Number(text) === 0) text = Math.abs(0).toFixed(decimals);
    return sign && Number(text) > 0 ? "+" + text : text;
  }

  // A table cell (td, or `tag`) holding `text` (a string, or a DOM node) appended to `row`.
  function cell(row, text, tag) {
    const td = document.createElement(tag || "td");
    if (text instanceof Node) td.appendChild(text); else td.textContent = text;
    row.appendChild(td);
    return td;
  }

  function rgba(hex, alpha) {
    const n = parseInt(hex.slice(1), 16);
    return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${alpha})`;
  }

  return {
    DATA,
    CONFIG: { responsive: true, displaylogo: false },
    $: (id) => document.getElementById(id),
    clone: (x) => JSON.parse(JSON.stringify(x)),
    decode, fmt, fixed, cell, rgba,
  };
})();
