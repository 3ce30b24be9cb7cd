/* report.js: draws an evtelem report (evtelem report, evtelem sim --report) from the JSON in
 * #evtelem-report-data with the dashboard's chart code (evcharts.js): the summary tables and
 * the thesis's plots (ch. 5 section 3.9), each an element with data-plot = its name. A plot
 * whose columns the data lacks (a session without an rpm channel) is listed as not drawn.
 * Classic script (see evcharts.js). */
(function () {
  'use strict';
  const ev = window.evcharts;
  const C = ev.COLORS;
  const D = JSON.parse(document.getElementById('evtelem-report-data').textContent);
  const cols = D.cols || {};
  const U = D.units || {speed: 'mph', distance: 'mi'};
  const modelCols = new Set(D.model_cols || []);
  const main = document.getElementById('report');

  const has = c => Array.isArray(cols[c]) && cols[c].some(v => v != null);
  const lbl = (c, text) => modelCols.has(c) ? `${text} (model)` : text;

  function table(t) {
    const sec = document.createElement('section');
    const h = document.createElement('h2');
    h.textContent = t.title;
    sec.appendChild(h);
    const tab = document.createElement('table');
    tab.className = 'summary';
    tab.dataset.table = t.key || t.title;
    for (const [label, value, field, dec, data] of t.rows) {
      const tr = document.createElement('tr');
      const th = document.createElement('th');
      th.textContent = label;
      const td = document.createElement('td');
      if (field) td.dataset.field = field;
      td.dataset.value = data != null ? data : value == null ? 'null' : String(value);
      td.textContent = value == null ? '-' : typeof value === 'number' && dec != null ? value.toFixed(dec) : String(value);
      tr.appendChild(th);
      tr.appendChild(td);
      tab.appendChild(tr);
    }
    sec.appendChild(tab);
    main.appendChild(sec);
  }

  /* The session's summary as the archive keeps it (the pipeline's JSON), one row per member. */
  const SUMMARY = {
    duration_s: ['Duration [s]', 0], distance_km: ['Distance [km]', 3],
    energy_measured_kwh: ['Energy measured [kWh]', 3], energy_model_kwh: ['Energy predicted [kWh]', 3],
    energy_error_pct: ['Energy error, predicted vs measured [%]', 2], soc_start_pct: ['SOC at the start [%]', 1],
    soc_end_pct: ['SOC at the end [%]', 1], samples: ['Aligned samples', 0],
    gps_offset_s: ['GPS clock offset [s]', 2], parse_errors: ['Bad input lines', 0],
    session: ['Session', 0], seq: ['Messages (seq)', 0], ts: ['Ended [s: UTC epoch, or monotonic]', 3],
    rows_lost: ['Rows lost', 0], soc_source: ['SOC from', null], speed_source: ['Speed from', null],
    soc_estimate_pct: ['SOC at the end, estimated from the current [%]', 1],
    soc_estimate_start_pct: ['SOC at the start, estimated from the current [%]', 1],
  };
  /* each row's data-value is the member's own JSON text */
  function summaryTable(sum) {
    const rows = Object.entries(sum).map(([k, v]) => {
      const [label, dec] = SUMMARY[k] || [k, Number.isInteger(v) ? 0 : typeof v === 'number' ? 3 : null];
      const shown = k === 'ts' && typeof v === 'number' && v > 1e9 ? new Date(v * 1000).toISOString()
                    : typeof v === 'object' && v !== null ? JSON.stringify(v) : v;
      return [label, shown, `summary.${k}`, dec, JSON.stringify(v)];
    });
    if (sum.distance_km > 0 && sum.energy_measured_kwh != null)
      rows.push(['Consumption [Wh/km]', 1000 * sum.energy_measured_kwh / sum.distance_km, 'derived.wh_per_km', 0]);
    return {title: 'Session summary', key: 'summary', rows};
  }

  const drawn = [], skipped = [];
  let plots;
  function box(name, title) {
    const sec = document.createElement('section');
    sec.className = 'plotbox';
    const h = document.createElement('h3');
    h.textContent = title;
    sec.appendChild(h);
    const el = document.createElement('div');
    el.className = 'plot';
    el.dataset.plot = name;
    sec.appendChild(el);
    plots.appendChild(sec);
    drawn.push(name);
    return el;
  }

  /* A line chart of columns against t_s or the distance. */
  function lines(name, title, x, series, extra) {
    const need = series.filter(s => has(s.col));
    if (!need.length || !has(x)) { skipped.push([name, `no ${series.map(s => s.col).join(', ')}`]); return null; }
    const el = box(name, title);
    const xs = cols[x];
    const spec = Object.assign({
      x: {label: x === 't_s' ? 'time [s]' : `distance [${U.distance}]`, time: false},
      sync: x === 't_s' ? 'rt' : 'rd', height: 220,
      series: need.map(s => ({label: s.label, color: s.color, unit: s.unit, scale: s.scale, dec: s.dec, step: s.step})),
    }, extra || {});
    ev.lineChart(el, spec, [xs, ...need.map(s => cols[s.col])]);
    return el;
  }

  function speedSeries(col, label, color) {
    return {col, label: label || `speed [${U.speed}]`, color: color || C.speed, unit: U.speed, dec: 1};
  }

  function drawAll() {
    const T = 't_s', X = 'dist';
    const m = (col, text, unit, color, dec) => ({col, label: lbl(col, text), color, unit, dec});
    lines('velocity_distance', 'Velocity vs. Distance', X, [speedSeries('speed')]);
    lines('soc_time', 'SOC vs. Time', T, [m('soc_pct', 'SOC [%]', '%', C.measured, 1), m('model_soc_pct', 'SOC [%]', '%', C.model, 1)]);
    lines('soc_distance', 'SOC vs. Distance', X, [m('soc_pct', 'SOC [%]', '%', C.measured, 1), m('model_soc_pct', 'SOC [%]', '%', C.model, 1)]);
    lines('energy_time', 'Energy Used vs. Time', T, [m('energy_kwh', 'energy [kWh]', 'kWh', C.measured, 3), m('model_energy_kwh', 'energy [kWh]', 'kWh', C.model, 3)]);
    lines('energy_distance', 'Energy Used vs. Distance', X, [m('energy_kwh', 'energy [kWh]', 'kWh', C.measured, 3), m('model_energy_kwh', 'energy [kWh]', 'kWh', C.model, 3)]);
    lines('power_time', 'Power vs. Time', T, [m('power_kw', 'battery power [kW]', 'kW', C.measured, 2), m('model_power_kw', 'battery power [kW]', 'kW', C.model, 2)]);
    lines('power_distance', 'Power vs. Distance', X, [m('power_kw', 'battery power [kW]', 'kW', C.measured, 2), m('model_power_kw', 'battery power [kW]', 'kW', C.model, 2)]);
    lines('elevation_time', 'Elevation vs. Time', T, [m('elevation_m', 'elevation [m]', 'm', C.elevation, 1)]);
    lines('elevation_distance', 'Elevation vs. Distance', X, [m('elevation_m', 'elevation [m]', 'm', C.elevation, 1)]);
    lines('pack_voltage_time', 'Pack Voltage vs. Time', T, [m('pack_v', 'pack voltage [V]', 'V', C.a, 1)]);
    lines('pack_current_time', 'Pack Current vs. Time', T, [m('pack_a', 'pack current [A]', 'A', C.d, 1)]);
    lines('motor_efficiency_time', 'Motor Efficiency vs. Time', T, [m('motor_eff_pct', 'motor efficiency [%]', '%', C.c, 1)]);
    lines('motor_torque_time', 'Motor Torque vs. Time', T, [m('motor_torque_nm', 'motor torque [N m]', 'N m', C.e, 1)]);
    lines('motor_rpm_time', 'Motor RPM vs. Time', T, [m('motor_rpm', 'motor speed [rpm]', 'rpm', C.b, 0)]);
    torqueSpeed();
    lines('losses_time', 'Individual Efficiency Losses vs. Time', T, [
      m('loss_transmission_kw', 'transmission [kW]', 'kW', C.a, 3), m('loss_motor_kw', 'motor [kW]', 'kW', C.b, 3),
      m('loss_battery_kw', 'battery [kW]', 'kW', C.c, 3), m('friction_brake_kw', 'friction brakes [kW]', 'kW', C.d, 3)]);
    lines('total_loss_time', 'Total Efficiency Loss vs. Time', T, [m('total_loss_kw', 'total loss [kW]', 'kW', C.d, 3)]);
    lossesPie();
    lines('gear_time', 'Transmission Gear vs. Time', T, [Object.assign(m('gear', 'gear', '', C.f, 0), {step: true})]);
    acceleration();
    lines('velocity_elevation', 'Velocity and Elevation', T, [speedSeries('speed'),
      Object.assign(m('elevation_m', 'elevation [m]', 'm', C.elevation, 1), {scale: 'y2'})]);
    compare();
    if (D.kind === 'session') {
      lines('residual_time', 'Residual (measured - model power) vs. Time', T, [
        m('residual_kw', 'residual [kW]', 'kW', C.residual, 2), m('residual_mean_kw', 'rolling mean [kW]', 'kW', C.f, 2)]);
      trackMap();
    }
  }

  function torqueSpeed() {
    if (!has('motor_rpm') || !has('motor_torque_nm')) { skipped.push(['torque_speed', 'no motor speed and torque']); return; }
    const pairs = [];
    cols.motor_rpm.forEach((r, i) => { const q = cols.motor_torque_nm[i]; if (r != null && q != null) pairs.push([r, q]); });
    pairs.sort((a, b) => a[0] - b[0]);
    const el = box('torque_speed', 'Motor Torque/Speed Profile');
    ev.lineChart(el, {x: {label: 'motor speed [rpm]', time: false}, height: 240,
      series: [{label: lbl('motor_torque_nm', 'torque [N m]'), color: C.e, unit: 'N m', points: true, dec: 1}]},
      [pairs.map(p => p[0]), pairs.map(p => p[1])]);
  }

  function lossesPie() {
    if (!Array.isArray(D.pie) || !D.pie.length) { skipped.push(['losses_pie', 'no losses']); return; }
    const el = box('losses_pie', 'Efficiency Losses Pie Chart' + (D.pie_model ? ' (model)' : ''));
    ev.pie(el, {title: `energy lost over the ${D.kind === 'sim' ? 'route' : 'session'}`, unit: 'kWh'},
      D.pie.map(p => ({label: p.label, value: p.kwh})));
  }

  function acceleration() {
    const a = D.accel;
    if (!a || !Array.isArray(a.t_s) || !a.t_s.length) { skipped.push(['acceleration', 'no performance runs']); return; }
    const el = box('acceleration', 'Acceleration Profiles' + (D.kind === 'session' ? ` (model, ${D.vehicle || 'the session\'s vehicle'} at 90 % SOC)` : ''));
    const colors = [C.a, C.b, C.d, C.c];
    ev.lineChart(el, {x: {label: 'time [s]', time: false}, height: 240,
      series: a.series.map((s, i) => ({label: `${s.label} [${U.speed}]`, color: colors[i % colors.length], unit: U.speed, dec: 1}))},
      [a.t_s, ...a.series.map(s => s.v)]);
  }

  /* Compare Against Input File: a sim's route file comparison columns against the simulation
   * (the route's speed against the one achieved without them); a session's measurement
   * against the shadow model. One element with a chart per quantity. */
  function compare() {
    const pairs = D.kind === 'sim'
      ? [['speed', 'cmp_speed', `speed [${U.speed}]`], ['soc_pct', 'cmp_soc_pct', 'SOC [%]'],
         ['energy_kwh', 'cmp_energy_kwh', 'energy [kWh]'], ['power_kw', 'cmp_power_kw', 'power [kW]'],
         ['pack_v', 'cmp_pack_v', 'pack voltage [V]'], ['pack_a', 'cmp_pack_a', 'pack current [A]'],
         ['dist', 'cmp_dist', `distance [${U.distance}]`]]
      : [['power_kw', 'model_power_kw', 'battery power [kW]'], ['energy_kwh', 'model_energy_kwh', 'energy [kWh]'],
         ['soc_pct', 'model_soc_pct', 'SOC [%]']];
    let use = pairs.filter(([a, b]) => has(a) && has(b));
    let names = D.kind === 'sim' ? ['simulated', 'input file'] : ['measured', 'model'];
    if (D.kind === 'sim' && !use.length && has('speed_target')) {
      use = [['speed', 'speed_target', `speed [${U.speed}]`]];
      names = ['achieved', 'route'];
    }
    if (!use.length) { skipped.push(['compare', 'nothing to compare']); return; }
    const el = box('compare', D.kind === 'sim' ? 'Compare Against Input File' : 'Measured vs. Model');
    el.dataset.points = '0';
    for (const [a, b, label] of use) {
      const sub = document.createElement('div');
      sub.className = 'plot';
      sub.dataset.compare = a;
      el.appendChild(sub);
      ev.lineChart(sub, {title: label, x: {label: 'time [s]', time: false}, sync: 'rt', height: 180,
        series: [{label: `${names[0]}`, color: C.measured, dec: 2}, {label: `${names[1]}`, color: C.model, dec: 2}]},
        [cols.t_s, cols[a], cols[b]]);
    }
    el.dataset.points = String(cols.t_s.length);
  }

  function trackMap() {
    if (!has('lat') || !has('lon')) { skipped.push(['track_map', 'no GPS position']); return; }
    const el = box('track_map', 'Track, coloured by residual');
    el.classList.add('map');
    const map = ev.trackMap(el, {sync: 'rt', minStepM: 1.0});
    const t = cols.t_s, la = cols.lat, lo = cols.lon, r = cols.residual_kw || [];
    for (let i = 0; i < t.length; i++) map.add(t[i], la[i], lo[i], r[i]);
    map.fit(true);
    el.parentNode.appendChild(map.legend());
  }

  function start() {
    document.getElementById('title').textContent = D.title || 'evtelem report';
    document.title = D.title || 'evtelem report';
    document.getElementById('subtitle').textContent = D.subtitle || '';
    const tables = (D.tables || []).slice();
    if (D.summary && typeof D.summary === 'object') tables.splice(1, 0, summaryTable(D.summary));
    for (const t of tables) table(t);
    if (Array.isArray(D.notes) && D.notes.length) {
      const sec = document.createElement('section');
      sec.className = 'notes';
      for (const n of D.notes) { const p = document.createElement('p'); p.textContent = n; sec.appendChild(p); }
      main.appendChild(sec);
    }
    plots = document.createElement('div');
    plots.className = 'plots';
    main.appendChild(plots);
    drawAll();
    if (skipped.length) {
      const sec = document.createElement('section');
      sec.className = 'skipped';
      sec.textContent = 'Not drawn (the data has no such channel): ' + skipped.map(([n, why]) => `${n} (${why})`).join(', ');
      main.appendChild(sec);
    }
    if (Array.isArray(D.events) && D.events.length) {
      const sec = document.createElement('section');
      sec.innerHTML = '<h2>Events</h2>';
      const ul = document.createElement('ul');
      for (const e of D.events) {
        const li = document.createElement('li');
        li.dataset.event = e.name;
        li.textContent = `${e.t_s.toFixed(1)} s ${e.name} ${e.detail || ''}`;
        ul.appendChild(li);
      }
      sec.appendChild(ul);
      main.appendChild(sec);
    }
    document.body.dataset.plots = drawn.join(' ');
    document.body.dataset.ready = '1';
  }
  start();
})();
