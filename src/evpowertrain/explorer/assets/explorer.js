// The explorer's glue: draws the figures that evpowertrain built (plotly JSON in the page's
// data), links the views (selection, limits, constrained optima) and fills in the detail
// view of a clicked design from the traces simulated when the page was written.
(function () {
  "use strict";
  const { DATA, CONFIG, $, clone, decode, fmt, cell, el, plotText, rgba } = EVPT;
  const FIG = DATA.figures;
  const RPM_PER_RAD_S = 60 / (2 * Math.PI);
  // Each metric's limits: the usual one first (its control's id is limit-<metric>), then the
  // other (limit-<metric>-min or -max), so that any optimum of a study can be set.
  const LIMITS = [ // metric, usual bound, name
    ["accel", "max", "0-100 km/h"],
    ["cost", "max", "cost"],
    ["energy", "max", "energy"],
    ["range", "min", "range"],
    ["mass", "max", "mass"],
  ].filter(([metric]) => DATA.metrics[metric]);
  const other = (bound) => (bound === "max" ? "min" : "max");
  const limitId = (metric, bound, usual) => (bound === usual ? `limit-${metric}` : `limit-${metric}-${bound}`);
  const CONTROLS = LIMITS.flatMap(([metric, usual]) => [usual, other(usual)].map((bound) => [metric, bound, limitId(metric, bound, usual)]));
  const state = {
    case: DATA.cases[0].name,
    minimise: "energy",
    limits: {},
    selection: null, // {topology: Set of row numbers} while designs are selected
    optima: {}, // topology -> row number (-1: none passes) of the current case
  };

  const frontsOf = (c) => DATA.fronts[c] || {};
  const idOf = (c, topo, k) => `${c}/${topo}/${k}`;

  // ---- limits and optima -------------------------------------------------------------
  function passes(front, k) {
    if (!front.feasible[k]) return false;
    for (const [metric, bound] of CONTROLS) {
      const limit = state.limits[metric][bound];
      if (limit === null) continue;
      const v = front.metrics[metric][k];
      if (v === null) return false;
      if (bound === "max" && !(v <= limit)) return false;
      if (bound === "min" && !(v >= limit)) return false;
    }
    return true;
  }

  // The first row with the least (the most, for range) value of the minimised metric among
  // the feasible rows that pass the limits (`ok[k]`, from `passes`): the rule of
  // reporting.optima.optimum_table.
  function optimumOf(front, ok) {
    const values = front.metrics[state.minimise];
    const maximise = DATA.metrics[state.minimise].maximise;
    let best = -1;
    let count = 0;
    for (let k = 0; k < values.length; k++) {
      if (values[k] === null || !ok[k]) continue; // pandas' argmin skips NaN too
      count++;
      if (best < 0 || (maximise ? values[k] > values[best] : values[k] < values[best])) best = k;
    }
    return { best, count };
  }

  // ---- front views -------------------------------------------------------------------
  function viewDivs() {
    return Object.keys(FIG.views[state.case]).map((id) => $(id));
  }

  function tracesWith(gd, role) {
    const out = [];
    gd.data.forEach((t, i) => { if (t.meta && t.meta.role === role) out.push(i); });
    return out;
  }

  // The colour of every front point (grey: fails a limit; faded in 3-D: outside a selection)
  // and each topology's constrained optimum, then each view redrawn once with Plotly.react
  // (the arrays that changed are new objects; the others are left as they are).
  function restyleFronts() {
    const fronts = frontsOf(state.case);
    const picks = [];
    const counts = {};
    const ok = {}; // topology -> does each row pass the limits (once, for every view)
    state.optima = {};
    for (const topo of Object.keys(DATA.topologies)) {
      const front = fronts[topo];
      if (!front) continue;
      ok[topo] = front.ids.map((_, k) => passes(front, k));
      const { best, count } = optimumOf(front, ok[topo]);
      state.optima[topo] = best;
      counts[topo] = count;
      if (best >= 0) picks.push([topo, best]);
    }
    const redraws = viewDivs().map((gd) => {
      const is3d = gd.id === "view-3d";
      for (const i of tracesWith(gd, "front")) {
        const trace = gd.data[i];
        const topo = trace.meta.topology;
        const front = fronts[topo];
        const colour = DATA.topologies[topo].colour;
        const sel = state.selection ? state.selection[topo] || new Set() : null;
        const c = new Array(front.ids.length);
        for (let k = 0; k < front.ids.length; k++) {
          let col = ok[topo][k] ? colour : FIG.grey;
          if (is3d && sel && !sel.has(k)) col = rgba(col, 0.1);
          c[k] = col;
        }
        const old = trace.marker.color;
        if (!Array.isArray(old) || old.length !== c.length || old.some((v, k) => v !== c[k])) {
          trace.marker = Object.assign({}, trace.marker, { color: c });
        }
        if (!is3d) {
          const want = sel ? Array.from(sel) : null;
          if (JSON.stringify(trace.selectedpoints || null) !== JSON.stringify(want)) {
            trace.selectedpoints = want;
          }
        }
      }
      const opt = gd.data[tracesWith(gd, "optimum")[0]];
      const axes = is3d ? ["accel", "energy", "cost"] : axesOf(gd.id);
      opt.marker = Object.assign({}, opt.marker, { color: picks.map(([t]) => DATA.topologies[t].colour) });
      // [the id as plotly shows it (its hover), the id (a click)]
      opt.customdata = picks.map(([t, k]) => [plotText(idOf(state.case, t, k)), idOf(state.case, t, k)]);
      ["x", "y", "z"].slice(0, axes.length).forEach((a, j) => {
        opt[a] = picks.map(([t, k]) => fronts[t].metrics[axes[j]][k]);
      });
      return Plotly.react(gd, gd.data, gd.layout, CONFIG);
    });
    optimaTable(counts);
    return Promise.all(redraws);
  }

  function axesOf(viewId) { // "view-energy-accel" -> [x, y] = ["accel", "energy"]
    const [, y, x] = viewId.split("-");
    return [x, y];
  }

  function swatch(topo) {
    return el("span", { className: "swatch", style: { background: DATA.topologies[topo].colour } });
  }

  function designLink(id) { // a design's id in a table: a click shows its detail
    const a = el("a", { className: "design", href: "#detail", dataset: { id } }, id);
    a.addEventListener("click", () => showDetail(id));
    return a;
  }

  const WORDS = { max: "\u2264", min: "\u2265" }; // <=, >=

  function optimaTable(counts) {
    const m = DATA.metrics;
    const cols = ["energy", "accel", "cost", "range"];
    const target = state.minimise;
    const head = document.createElement("tr");
    const labels = ["topology", "design", ...cols.map((c) => `${m[c].label} (${m[c].unit})`),
      `${m[target].label} against the case study (%)`, "pass the limits"];
    for (const label of labels) cell(head, label, "th");
    $("optima-table").tHead.replaceChildren(head);
    const body = $("optima-table").tBodies[0];
    body.replaceChildren();
    const fronts = frontsOf(state.case);
    const cs = DATA.case_study[state.case];
    const base = cs && cs.feasible ? cs.metrics[target] : null;
    const against = (v) => (base && v !== null ? fmt(100 * (v / base - 1), 3) : "-");
    if (cs) {
      const tr = el("tr", { dataset: { role: "case-study" } });
      cell(tr, `case study (${cs.topology})`);
      cell(tr, designLink("case study")).append(cs.feasible ? "" : " (infeasible)");
      for (const c of cols) cell(tr, fmt(cs.metrics[c], 5));
      cell(tr, "0");
      cell(tr, "");
      body.appendChild(tr);
    }
    const empty = []; // topologies with no feasible design at all in this case
    for (const topo of Object.keys(DATA.topologies)) {
      const front = fronts[topo];
      if (!front) continue;
      const k = state.optima[topo];
      const tr = el("tr", { dataset: { topology: topo, case: state.case } });
      cell(tr, swatch(topo)).append(topo);
      const total = front.ids.length;
      if (k < 0) {
        tr.className = "none";
        tr.dataset.designId = "";
        if (!total) empty.push(topo);
        cell(tr, total ? "none passes" : "no feasible design");
        for (let j = 0; j <= cols.length; j++) cell(tr, "-");
        cell(tr, `0 of ${total}`);
      } else {
        const id = idOf(state.case, topo, k);
        tr.dataset.designId = id;
        cell(tr, designLink(id));
        for (const c of cols) cell(tr, fmt(front.metrics[c][k], 5));
        cell(tr, against(front.metrics[target][k]));
        cell(tr, `${counts[topo]} of ${total}`);
      }
      body.appendChild(tr);
    }
    const lim = CONTROLS.filter(([mm, b]) => state.limits[mm][b] !== null)
      .map(([mm, b]) => `${m[mm].label} ${WORDS[b]} ${state.limits[mm][b]} ${m[mm].unit}`);
    const none = empty.map((t) => `${t}: ${DATA.no_feasible[`${state.case} ${t}`] || "no feasible design"}`);
    $("optima-note").textContent = (DATA.metrics[state.minimise].maximise ? "Most " : "Least ") +
      m[state.minimise].label + ` among each front's feasible designs` +
      (lim.length ? ` with ${lim.join(" and ")}` : " (no limits set)") + `, case ${state.case}.` +
      (none.length ? ` No design meets the study's limits (no feasible design) for ${none.join("; ")}.` : "");
  }

  let busy = 0; // redraws asked for and not yet done (`settled()` is true at 0)
  function refresh() {
    busy++;
    return restyleFronts().finally(() => { busy--; });
  }

  let pending = null;
  function refreshSoon() { // a burst of keystrokes in a limit box redraws once
    if (pending === null) busy++;
    clearTimeout(pending);
    pending = setTimeout(() => { pending = null; busy--; refresh(); }, 120);
  }

  // ---- selection linking --------------------------------------------------------------
  function onSelected(gd, ev) {
    if (!ev || !ev.points) return;
    const sel = {};
    let n = 0;
    for (const p of ev.points) {
      const meta = p.data && p.data.meta;
      if (!meta || meta.role !== "front") continue;
      (sel[meta.topology] = sel[meta.topology] || new Set()).add(p.pointIndex);
      n++;
    }
    state.selection = sel;
    $("selection-info").textContent = `${n} designs selected`;
    restyleFronts();
  }

  function clearSelection() {
    state.selection = null;
    $("selection-info").textContent = "";
    restyleFronts();
  }

  function onClick(ev) {
    if (!ev || !ev.points || !ev.points.length) return;
    const p = ev.points[0];
    const meta = p.data && p.data.meta;
    if (!meta) return;
    const k = p.pointNumber !== undefined ? p.pointNumber : p.pointIndex;
    if (meta.role === "front") showDetail(idOf(state.case, meta.topology, k));
    else if (meta.role === "optimum") showDetail(p.data.customdata[k][1]);
    else if (meta.role === "case-study") showDetail("case study");
  }

  // ---- detail view --------------------------------------------------------------------
  function designRow(id) {
    if (id === "case study") {
      const cs = DATA.case_study[state.case];
      return { topology: cs.topology, feasible: cs.feasible, reason: cs.reason, metrics: cs.metrics,
        variables: cs.variables, detail: DATA.case_study_details[state.case], onBound: "" };
    }
    const [c, topo, kText] = id.split("/");
    const front = frontsOf(c)[topo];
    const k = Number(kText);
    const variables = {};
    for (const [col, vals] of Object.entries(front.variables)) variables[col] = vals[k];
    const metrics = {};
    for (const [name, vals] of Object.entries(front.metrics)) metrics[name] = vals[k];
    return { topology: topo, feasible: front.feasible[k], reason: "", metrics, variables,
      detail: DATA.details[id], onBound: front.on_bound[k], passes: passes(front, k) };
  }

  function simulateCommand(row) {
    const v = row.variables;
    const payload = DATA.cases.find((c) => c.name === state.case).payload_kg;
    const parts = ["evpt simulate", `--topology ${row.topology}`];
    const opt = { front_kw: "--front-kw", rear_kw: "--rear-kw", front_ratio: "--front-ratio",
      rear_ratio: "--rear-ratio", cells_series: "--cells-series", cells_parallel: "--cells-parallel" };
    for (const [col, flag] of Object.entries(opt)) {
      if (v[col] !== undefined && v[col] !== null) parts.push(`${flag} ${Number(v[col]).toPrecision(10).replace(/\.?0+$/, "")}`);
    }
    if (payload) parts.push(`--payload-kg ${payload}`);
    parts.push(`--cycle ${DATA.cycle.name} --trace design.csv`);
    return parts.join(" ");
  }

  function showDetail(id) {
    const row = designRow(id);
    $("detail-id").textContent = id;
    const m = DATA.metrics;
    const lines = [["case", `${state.case}`], ["topology", row.topology],
      ["feasible", row.feasible ? "yes" : `no${row.reason ? ": " + row.reason : ""}`]];
    if (row.passes !== undefined) lines.push(["passes the limits", row.passes ? "yes" : "no"]);
    if (row.onBound) lines.push(["at a bound of the design space", row.onBound]);
    for (const v of DATA.variables) {
      if (row.variables[v.column] === undefined || row.variables[v.column] === null) continue;
      lines.push([v.label, `${fmt(row.variables[v.column], 5)}${v.unit === "-" ? "" : " " + v.unit}`]);
    }
    for (const [name, info] of Object.entries(m)) lines.push([info.label, `${fmt(row.metrics[name], 5)} ${info.unit}`]);
    $("detail-table").tBodies[0].replaceChildren(...lines.map(([a, b]) => {
      const tr = document.createElement("tr");
      cell(tr, a);
      cell(tr, b);
      return tr;
    }));
    const d = row.detail;
    if (!d) {
      $("detail-note").replaceChildren(`Not simulated when this page was written (the page holds the traces of ` +
        `${DATA.designs_per_front} designs per front, spread along it, and the study's constrained optima). ` +
        "Its trace: ", el("code", {}, simulateCommand(row)), DATA.simulate_hint ? ` (${DATA.simulate_hint})` : "");
      ["detail-trace", "detail-map", "detail-energy"].forEach((e) => Plotly.purge($(e)));
      $("detail-trace").dataset.design = "";
      return Promise.resolve();
    }
    $("detail-note").textContent = d.completed ? `Over ${DATA.cycle.name.toUpperCase()} (${fmt(DATA.cycle.distance_km, 4)} km).`
      : `It cannot follow ${DATA.cycle.name.toUpperCase()}: first failure "${d.status}"; the trace shows what the engine computed.`;
    return Promise.all([drawTrace(id, d), drawMap(d), drawEnergy(d)]);
  }

  let cycleCache = null;
  function cycleArrays() {
    if (!cycleCache) cycleCache = { t: decode(DATA.cycle.time_s), v: decode(DATA.cycle.speed_kmh) };
    return cycleCache;
  }

  function drawTrace(id, d) {
    const fig = clone(FIG.trace);
    const { t, v } = cycleArrays();
    fig.data[0].x = t; fig.data[0].y = v;
    for (const axle of d.axles) {
      const i = axle.axle === "front" ? 1 : 2;
      fig.data[i].x = t;
      fig.data[i].y = decode(axle.torque_nm);
      fig.data[i].name = plotText(`${axle.axle} machine torque` + (axle.machines > 1 ? ` (each of ${axle.machines})` : ""));
    }
    fig.data[3].x = t; fig.data[3].y = decode(d.battery_kw);
    fig.data[4].x = t; fig.data[4].y = decode(d.soc_pct);
    fig.layout.title = { text: plotText(`${id} over ${DATA.cycle.name.toUpperCase()}`) };
    $("detail-trace").dataset.design = id;
    return Plotly.react($("detail-trace"), fig.data, fig.layout, CONFIG);
  }

  function drawMap(d) {
    const traces = [];
    const layout = clone(FIG.map);
    const n = d.axles.length;
    const { v } = cycleArrays();
    d.axles.forEach((axle, j) => {
      const grid = DATA.maps[axle.map];
      const xa = j === 0 ? "x" : `x${j + 1}`;
      const ya = j === 0 ? "y" : `y${j + 1}`;
      const rpm = axle.max_speed_rpm;
      const peak = axle.peak_torque_nm;
      traces.push({
        type: "contour", xaxis: xa, yaxis: ya, name: plotText(`${axle.map} map`),
        x: grid.speed_fraction.map((u) => u * rpm), y: grid.torque_fraction.map((s) => s * peak),
        z: grid.efficiency_pct, colorscale: "Viridis", zmin: 60, zmax: 98,
        contours: { start: 60, end: 96, size: 4, showlabels: true, labelfont: { size: 9, color: "#fff" } },
        colorbar: { title: { text: "efficiency (%)" }, len: 0.9 }, showscale: j === 0,
        hovertemplate: "%{x:.0f} rpm, %{y:.1f} N m: %{z:.1f} %<extra></extra>",
      });
      const ex = grid.envelope_speed_fraction.map((u) => u * rpm);
      traces.push({ type: "scatter", mode: "lines", xaxis: xa, yaxis: ya, x: ex.concat([null], ex),
        y: grid.envelope_motoring.map((s) => s * peak).concat([null], grid.envelope_generating.map((s) => s * peak)),
        line: { color: "#000", width: 2 }, name: "torque envelope", showlegend: j === 0, hoverinfo: "skip" });
      const torque = decode(axle.torque_nm);
      const xs = [], ys = [];
      for (let k = 0; k < torque.length; k++) {
        if (v[k] <= 0.36 || torque[k] === 0 || !Number.isFinite(torque[k])) continue; // 0.1 m/s
        xs.push(v[k] / 3.6 * axle.speed_per_mps * RPM_PER_RAD_S);
        ys.push(torque[k]);
      }
      traces.push({ type: "scatter", mode: "markers", xaxis: xa, yaxis: ya, x: xs, y: ys,
        name: plotText(`${axle.axle} operating points (${xs.length} steps)`),
        marker: { color: FIG.axle_colours[axle.axle], size: 4, opacity: 0.45, line: { width: 0 } },
        hovertemplate: "%{x:.0f} rpm, %{y:.1f} N m<extra></extra>" });
      const w = 1 / n;
      layout[j === 0 ? "xaxis" : `xaxis${j + 1}`] = { domain: [j * w + (j ? 0.06 : 0), (j + 1) * w - (j + 1 < n ? 0.06 : 0)],
        anchor: ya, title: { text: plotText(`${axle.axle} machine speed (rpm), ${fmt(axle.rating_kw, 3)} kW ${axle.map}`) } };
      layout[j === 0 ? "yaxis" : `yaxis${j + 1}`] = { anchor: xa, title: { text: "torque (N m)" } };
    });
    return Plotly.react($("detail-map"), traces, layout, CONFIG);
  }

  function drawEnergy(d) {
    const fig = clone(FIG.energy);
    const terms = Object.keys(d.energy_kwh_per_100km);
    const cs = DATA.case_study_details[state.case];
    fig.data[0].y = terms.map(plotText); fig.data[0].x = terms.map((t) => d.energy_kwh_per_100km[t]);
    fig.data[1].y = terms.map(plotText); fig.data[1].x = terms.map((t) => cs.energy_kwh_per_100km[t]);
    fig.data[0].hovertemplate = "%{y}: %{x:.3f} kWh/100 km<extra>this design</extra>";
    fig.data[1].hovertemplate = "%{y}: %{x:.3f} kWh/100 km<extra>case study</extra>";
    fig.layout.title = { text: `Where the energy goes: ${fmt(d.cells_kwh_per_100km, 4)} kWh/100 km ` +
      `(case study ${fmt(cs.cells_kwh_per_100km, 4)})` };
    return Plotly.react($("detail-energy"), fig.data, fig.layout, CONFIG);
  }

  // ---- controls -----------------------------------------------------------------------
  function buildControls() {
    $("title").textContent = DATA.title;
    $("description").textContent = DATA.description;
    $("notes").textContent = (DATA.notes || []).map((n) => `Note: ${n}.`).join(" ");
    $("provenance").textContent = `Written by evpowertrain ${DATA.version} (plotly ${DATA.plotly_version}) ` +
      `from the results in this page's folder; the detail view holds ${DATA.designs_per_front} designs per front and the constrained optima.`;
    for (const c of DATA.cases) $("case").add(new Option(`${c.name} (${c.payload_kg} kg payload)`, c.name));
    for (const name of Object.keys(DATA.metrics)) {
      $("minimise").add(new Option(`${DATA.metrics[name].label}${DATA.metrics[name].maximise ? " (maximise)" : ""}`, name));
    }
    $("minimise").value = state.minimise;
    const span = $("limits");
    const words = { max: "at most", min: "at least" };
    for (const [metric, usual, name] of LIMITS) {
      const box = (bound) => el("label", {}, `${words[bound]} `, el("input", {
        id: limitId(metric, bound, usual), type: "number", step: "any", inputmode: "decimal",
        "aria-label": `${name} ${words[bound]}`,
      }));
      span.appendChild(el("span", { className: "limit" }, `${name} `, box(usual),
        ` ${DATA.metrics[metric].unit}, `, box(other(usual))));
      state.limits[metric] = { min: null, max: null };
    }
    for (const o of DATA.optima) $("preset").add(new Option(o.label, o.name));
    $("case").addEventListener("change", () => { state.case = $("case").value; drawCase(); });
    $("minimise").addEventListener("change", () => { state.minimise = $("minimise").value; refresh(); });
    for (const [, , id] of CONTROLS) {
      $(id).addEventListener("input", readLimits);
      $(id).addEventListener("change", readLimits);
    }
    $("preset").addEventListener("change", () => applyPreset($("preset").value));
    $("reset").addEventListener("click", () => { for (const [, , id] of CONTROLS) $(id).value = ""; readLimits(); });
    $("clear-selection").addEventListener("click", clearSelection);
  }

  function readLimits() {
    for (const [metric, bound, id] of CONTROLS) {
      const text = $(id).value.trim();
      const value = text === "" ? null : Number(text);
      state.limits[metric][bound] = value === null || Number.isFinite(value) ? value : null;
    }
    refreshSoon();
  }

  function applyPreset(name) {
    const o = DATA.optima.find((p) => p.name === name);
    if (!o) return;
    state.minimise = o.minimise;
    $("minimise").value = o.minimise;
    for (const [metric, bound, id] of CONTROLS) {
      const lim = o.limits[metric];
      $(id).value = lim && lim[bound] !== null && lim[bound] !== undefined ? lim[bound] : "";
    }
    readLimits();
  }

  function drawCase() {
    busy++;
    state.selection = null;
    $("selection-info").textContent = "";
    const views = FIG.views[state.case];
    return Promise.all(Object.entries(views).map(([id, fig]) =>
      Plotly.react($(id), clone(fig.data), clone(fig.layout), CONFIG))).then(refresh)
      .finally(() => { busy--; });
  }

  function pointCounts() { // {topology: points drawn} per view of the current case
    const out = {};
    for (const gd of viewDivs()) {
      out[gd.id] = {};
      for (const i of tracesWith(gd, "front")) out[gd.id][gd.data[i].meta.topology] = gd._fullData[i]._length;
    }
    return out;
  }

  function start() {
    buildControls();
    const first = Object.entries(FIG.views[state.case]).map(([id, fig]) =>
      Plotly.newPlot($(id), clone(fig.data), clone(fig.layout), CONFIG).then((gd) => {
        gd.on("plotly_click", onClick);
        if (id !== "view-3d") {
          gd.on("plotly_selected", (ev) => onSelected(gd, ev));
          gd.on("plotly_deselect", clearSelection);
        }
      }));
    const rest = [];
    if (Object.keys(DATA.history).length) {
      rest.push(Plotly.newPlot($("hypervolume"), FIG.hypervolume.data, FIG.hypervolume.layout, CONFIG));
    } else {
      $("hypervolume").replaceWith(el("p", { className: "small" }, "No optimisation run in this folder: no convergence to show."));
    }
    if (DATA.guidelines.length) {
      rest.push(Plotly.newPlot($("guidelines"), FIG.guidelines.data, FIG.guidelines.layout, CONFIG));
    } else {
      $("guidelines").replaceWith(el("p", { className: "small" }, "No guidelines: they are made from an optimisation run's report."));
    }
    return Promise.all(first.concat(rest)).then(refresh).then(() => {
      window.evptReady = true;
    });
  }

  window.evpt = { state, pointCounts, showDetail, applyPreset, data: DATA, settled: () => busy === 0 };
  start().catch((err) => { console.error("explorer failed to start: " + err); });
})();
