// The fixed-power page's glue: draws the figures that evpowertrain built (plotly JSON in the
// page's data), fills in the tables, and picks the topology and colouring of the operating
// points.
(function () {
  "use strict";
  const { DATA, CONFIG, $, clone, fmt, fixed, cell } = EVPT;
  const FIG = DATA.figures;
  const state = { topology: "", colour: "topology" };

  function swatch(topo) {
    const span = document.createElement("span");
    span.className = "nowrap";
    const s = document.createElement("span");
    s.className = "swatch";
    s.style.background = (DATA.topologies[topo] || { colour: "#bdbdbd" }).colour;
    span.appendChild(s);
    span.appendChild(document.createTextNode(topo));
    return span;
  }

  const DECIMALS = { mass: 1, accel: 2, cost: 0, energy: 2 };

  function fillTable5() {
    const table = $("table5");
    const top = table.tHead.insertRow();
    const sub = table.tHead.insertRow();
    const first = cell(top, "topology", "th");
    first.rowSpan = 2;
    for (const m of DATA.metrics) {
      const th = cell(top, `${m.label} (${m.unit})`, "th");
      th.colSpan = 3;
      th.style.textAlign = "center";
      cell(sub, "ours", "th");
      cell(sub, "paper", "th");
      cell(sub, `difference (${m.diff_unit})`, "th");
    }
    for (const label of ["follows the CADC", "within tolerance"]) cell(top, label, "th").rowSpan = 2;
    for (const r of DATA.table5) {
      const tr = table.tBodies[0].insertRow();
      tr.dataset.topology = r.topology;
      cell(tr, swatch(r.topology));
      for (const m of DATA.metrics) {
        const d = DECIMALS[m.key];
        cell(tr, fixed(r[m.ours], d));
        cell(tr, r[m.paper] === null ? "-" : String(r[m.paper]));
        const diff = cell(tr, fixed(r[m.diff], m.key === "cost" || m.key === "mass" ? 1 : 2, true));
        if (r[m.diff] !== null && Math.abs(r[m.diff]) > m.tolerance) diff.className = "over";
      }
      cell(tr, fmt(r.feasible));
      cell(tr, r.within_tolerance ? "yes" : "NO");
    }
    $("table5-note").textContent = "Tolerances: " + DATA.metrics.map((m) =>
      `${m.label} ${m.tolerance} ${m.diff_unit}`).join(", ") +
      ". A difference past its tolerance is in bold. Energy over the CADC, from the battery " +
      "(kWh/100 km); cost of the powertrain (US$).";
  }

  function fillEnvelopes() {
    const table = $("envelopes");
    const tr = table.tHead.insertRow();
    for (const c of DATA.envelope_columns) cell(tr, c.unit ? `${c.label} (${c.unit})` : c.label, "th");
    // One envelope's rows share its label, map and per-envelope numbers: one cell for them.
    const shared = new Set(["envelope", "map", "smallest_sm_sa_kw", "smallest_sm_sa_kw_cadc130",
      "paper_smallest_sm_sa_kw", "mean_abs_accel_diff_s"]);
    DATA.envelopes.forEach((r, k) => {
      const row = table.tBodies[0].insertRow();
      const firstOfEnvelope = k === 0 || DATA.envelopes[k - 1].envelope !== r.envelope;
      let span = 1;
      while (k + span < DATA.envelopes.length && DATA.envelopes[k + span].envelope === r.envelope) span++;
      for (const c of DATA.envelope_columns) {
        const v = r[c.column];
        if (shared.has(c.column)) {
          if (!firstOfEnvelope) continue;
          const td = number(row, c, v);
          td.rowSpan = span;
          td.style.verticalAlign = "top";
        } else if (c.column === "topology") cell(row, swatch(v));
        else if (c.column === "cadc_failure") cell(row, fmt(v)).className = "reason";
        else number(row, c, v);
      }
    });
  }

  function number(row, c, v) {
    if (typeof v === "number") {
      return cell(row, c.unit === "s" ? fixed(v, 2, c.column.includes("diff")) : fixed(v, c.unit === "kW" ? 1 : 2));
    }
    return cell(row, fmt(v));
  }

  // ---- operating points --------------------------------------------------------------
  function pointTraces() {
    const gd = $("points");
    return gd.data.map((t, i) => i).filter((i) => gd.data[i].meta && gd.data[i].meta.role === "points");
  }

  function restylePoints() {
    const gd = $("points");
    const idx = pointTraces();
    const [cmin, cmax] = DATA.efficiency_range;
    const visible = idx.map((i) => !state.topology || gd.data[i].meta.topology === state.topology);
    let scale = true;
    const marker = idx.map((i, k) => {
      const t = gd.data[i];
      if (state.colour === "topology") return { color: DATA.topologies[t.meta.topology].colour, showscale: false };
      const m = {
        color: t.customdata.map((c) => c[1]), colorscale: "Cividis", cmin, cmax,
        showscale: scale && visible[k],
        colorbar: { title: { text: "machine efficiency (%)" } },
      };
      if (visible[k]) scale = false;
      return m;
    });
    const update = {
      visible: visible,
      "marker.color": marker.map((m) => m.color),
      "marker.colorscale": marker.map((m) => m.colorscale || null),
      "marker.cmin": marker.map((m) => (m.cmin === undefined ? null : m.cmin)),
      "marker.cmax": marker.map((m) => (m.cmax === undefined ? null : m.cmax)),
      "marker.showscale": marker.map((m) => m.showscale),
      "marker.colorbar": marker.map((m) => m.colorbar || {}),
    };
    return Plotly.restyle(gd, update, idx).then(() => {
      const counts = pointCounts();
      const shown = Object.entries(counts).filter(([t]) => !state.topology || t === state.topology);
      $("points-info").textContent = shown.map(([t, n]) => `${t}: ${n} points`).join(", ");
    });
  }

  function pointCounts() { // {topology: operating points drawn}, of the visible traces
    const gd = $("points");
    const out = {};
    for (const i of pointTraces()) {
      const t = gd._fullData[i];
      if (t.visible !== true) continue;
      out[t.meta.topology] = (out[t.meta.topology] || 0) + t._length;
    }
    return out;
  }

  function start() {
    $("title").textContent = DATA.title;
    $("description").textContent = "Each topology with 80 kW of machines in total, the case " +
      "study's gear ratio and battery, simulated over the CADC (energy) and the NEDC (range).";
    $("provenance").textContent = `evpowertrain ${DATA.version}, plotly.js ${DATA.plotly_version}.`;
    fillTable5();
    fillEnvelopes();
    for (const topo of Object.keys(DATA.point_counts)) $("points-topology").add(new Option(topo, topo));
    $("points-topology").addEventListener("change", () => { state.topology = $("points-topology").value; restylePoints(); });
    $("points-colour").addEventListener("change", () => { state.colour = $("points-colour").value; restylePoints(); });
    const drawn = [
      Plotly.newPlot($("table5-bars"), clone(FIG.table5.data), clone(FIG.table5.layout), CONFIG),
      Plotly.newPlot($("points"), clone(FIG.points.data), clone(FIG.points.layout), CONFIG).then(restylePoints),
    ];
    return Promise.all(drawn).then(() => { window.evptReady = true; });
  }

  window.evpt = { state, pointCounts, restylePoints, data: DATA };
  start().catch((err) => { console.error("explorer failed to start: " + err); });
})();
