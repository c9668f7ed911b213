// The validation page's glue: draws the figures that evpowertrain built (plotly JSON in the
// page's data), fills in the tables, and shows a clicked configuration's rows of results.csv.
(function () {
  "use strict";
  const { DATA, CONFIG, $, clone, fmt, fixed, cell } = EVPT;
  const FIG = DATA.figures;
  const COLUMN = {};
  DATA.columns.forEach((c, i) => { COLUMN[c.column] = i; });

  function head(table, labels) {
    const tr = table.tHead.insertRow();
    for (const label of labels) cell(tr, label, "th");
  }

  function link(ident) {
    const a = document.createElement("a");
    a.className = "design";
    a.textContent = ident;
    a.dataset.configId = ident;
    a.addEventListener("click", () => showDetail(ident));
    return a;
  }

  function swatch(make) {
    const span = document.createElement("span");
    span.className = "nowrap";
    const style = DATA.makes[make];
    const s = document.createElement("span");
    s.className = "swatch";
    s.style.background = style ? style.colour : "#bdbdbd";
    span.appendChild(s);
    span.appendChild(document.createTextNode(make));
    return span;
  }

  // ---- the detail of a configuration: every column of its rows of results.csv ---------
  function showDetail(ident) {
    const rows = DATA.rows.filter((r) => r[COLUMN.config_id] === ident);
    $("detail-id").textContent = ident;
    const table = $("detail-table");
    table.tHead.replaceChildren();
    table.tBodies[0].replaceChildren();
    if (!rows.length) return;
    head(table, ["column"].concat(rows.map((r) => r[COLUMN.test])));
    for (const c of DATA.columns) {
      const tr = table.tBodies[0].insertRow();
      cell(tr, c.unit && c.unit !== "-" ? `${c.label} (${c.unit})` : c.label);
      for (const r of rows) {
        const v = r[COLUMN[c.column]];
        const td = cell(tr, fmt(v, 6));
        if (typeof v === "string") td.className = "text";
      }
    }
    table.dataset.configId = ident;
    const gd = $("simulated");
    const idx = [];
    const xs = [];
    const ys = [];
    gd.data.forEach((t, i) => {
      if (!t.meta || t.meta.role !== "selected") return;
      const mine = rows.filter((r) => r[COLUMN.test] === t.meta.test && r[COLUMN.feasible]);
      idx.push(i);
      xs.push(mine.map((r) => r[COLUMN.measured_wall_kwh_per_100km]));
      ys.push(mine.map((r) => r[COLUMN.simulated_wall_kwh_per_100km]));
    });
    if (idx.length) Plotly.restyle(gd, { x: xs, y: ys }, idx);
  }

  function onClick(ev) {
    if (!ev.points || !ev.points.length) return;
    const p = ev.points[0];
    if (!p.data.meta || p.data.meta.role !== "points") return;
    showDetail(DATA.rows[p.customdata[0]][COLUMN.config_id]);
  }

  // ---- tables ------------------------------------------------------------------------
  function fillSummary() {
    const table = $("summary-table");
    head(table, ["test", "configurations", "MAE (%)", "bias (%)", "worst (%)", "worst configuration"]);
    for (const s of DATA.summary) {
      const tr = table.tBodies[0].insertRow();
      cell(tr, s.test);
      cell(tr, fmt(s.configurations));
      cell(tr, fixed(s.mean_absolute_error_percent, 2));
      cell(tr, fixed(s.bias_percent, 2, true));
      cell(tr, fixed(s.worst_error_percent, 1, true));
      cell(tr, s.worst_config_id ? link(s.worst_config_id) : "-");
    }
  }

  function fillParameters() {
    const p = DATA.parameters;
    const body = $("parameters-table").tBodies[0];
    if (!p) {
      $("parameters-note").textContent = "The folder has no parameters.json.";
      return;
    }
    for (const v of p.values) {
      const tr = body.insertRow();
      cell(tr, v.unit && v.unit !== "-" ? `${v.label} (${v.unit})` : v.label);
      cell(tr, fmt(v.value, 4));
    }
    const notes = [];
    notes.push(p.fitted_on ? `Fitted on ${p.fitted_on}.` : "Fixed parameters: where they were fitted is not recorded.");
    if (p.method) notes.push(`Method: ${p.method}.`);
    if (p.evaluated_on) notes.push(`Evaluated on ${p.evaluated_on}.`);
    if (p.rms_error_percent !== null) notes.push(`RMS error of the fit: ${fmt(p.rms_error_percent, 3)} %.`);
    if (p.at_bound.length) notes.push(`At a bound: ${p.at_bound.join(", ")}.`);
    $("parameters-note").textContent = notes.join(" ");
  }

  function fillList(id, rows, labels, keys, none) {
    const table = $(`${id}-table`);
    if (!rows.length) {
      table.style.display = "none";
      $(`${id}-note`).textContent = none;
      return;
    }
    head(table, labels);
    for (const r of rows) {
      const tr = table.tBodies[0].insertRow();
      keys.forEach((k, i) => {
        const content = i === 0 && id === "infeasible" ? link(r[k])
          : k === "make" && DATA.makes[r[k]] ? swatch(r[k]) : fmt(r[k]);
        const td = cell(tr, content);
        td.style.textAlign = "left";
      });
    }
    $(`${id}-note`).textContent = `${rows.length} row(s).`;
  }

  function pointCounts() { // {test: points drawn} of the simulated-against-measured figure
    const gd = $("simulated");
    const out = {};
    gd.data.forEach((t, i) => {
      if (!t.meta || t.meta.role !== "points") return;
      out[t.meta.test] = (out[t.meta.test] || 0) + gd._fullData[i]._length;
    });
    return out;
  }

  function start() {
    $("title").textContent = DATA.title;
    const tests = DATA.tests.map((t) => `${t.test} (${t.cycle.toUpperCase()})`).join(" and ");
    $("description").textContent = `${DATA.configurations} configurations of the EPA test car ` +
      `list, simulated over the ${tests} tests; energy from the wall in kWh/100 km.`;
    $("provenance").textContent = `evpowertrain ${DATA.version}, plotly.js ${DATA.plotly_version}.`;
    fillSummary();
    fillParameters();
    fillList("infeasible", DATA.infeasible, ["configuration", "make", "model", "test", "reason"],
      ["config_id", "make", "model", "test", "infeasible_reason"],
      "None: every configuration follows both tests.");
    fillList("excluded", DATA.excluded, ["configuration", "make", "model", "reason"],
      ["config_id", "make", "model", "reason"], "None (or no excluded.csv).");
    const drawn = [
      Plotly.newPlot($("simulated"), clone(FIG.simulated.data), clone(FIG.simulated.layout), CONFIG)
        .then((gd) => gd.on("plotly_click", onClick)),
      Plotly.newPlot($("by-make"), clone(FIG.by_make.data), clone(FIG.by_make.layout), CONFIG),
    ];
    return Promise.all(drawn).then(() => { window.evptReady = true; });
  }

  window.evpt = { pointCounts, showDetail, data: DATA };
  start().catch((err) => { console.error("explorer failed to start: " + err); });
})();
