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

  // Every string from the data reaches the page as text: as a DOM text node (`el`, `cell`;
  // no page script writes HTML), or, for plotly, which reads tags and entities in its titles,
  // legends, tick and hover labels (and %{...} in a hover template), through `plotText`.

  // A new element `tag` with `props` (className, id, href, dataset: {...}, style: {...}, or
  // any attribute) and `children` (strings, as text, or nodes) appended in order.
  function el(tag, props, ...children) {
    const node = document.createElement(tag);
    for (const [key, value] of Object.entries(props || {})) {
      if (key === "dataset" || key === "style") Object.assign(node[key], value);
      else if (key === "className") node.className = value;
      else node.setAttribute(key, value);
    }
    for (const child of children) node.append(child instanceof Node ? child : String(child));
    return node;
  }

  // `text` as plotly shows it as it is (tables.plotly_text in Python): & < > % as entities.
  function plotText(text) {
    return String(text).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;")
      .replace(/%/g, "&#37;");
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
    decode, fmt, fixed, cell, el, plotText, rgba,
  };
})();
