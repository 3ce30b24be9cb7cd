// report.mjs: the HTML reports in a real Chromium with every network request refused (a proxy
// that does not exist, host names that do not resolve, and any non-file request aborted and
// counted). For `evtelem report` on the ingested sample drive: every plot the issue names is
// drawn (a canvas or SVG with pixels on it and values in the chart), the session table equals
// `evtelem sessions`, the summary table equals the archive's summary (read with Python's
// sqlite3), and the loop's finding names the heater the sample drive hides (1.5 kW, the
// bundle's truth). For `evtelem sim --report`: all 22 plots drawn, the results tables equal
// `evtelem sim --json` under the thesis's labels (ch. 5 Figure 14), and a comparison route's
// columns are compared. Screenshots stay in BUILD/tests/browser/. Usage: node report.mjs BUILD SRC.
import fs from 'node:fs';
import path from 'node:path';
import * as L from './lib.mjs';

const [build, src] = process.argv.slice(2);
const evtelem = path.join(build, 'evtelem');
const artifacts = path.join(build, 'tests/browser');
fs.mkdirSync(artifacts, { recursive: true });
const dir = L.tmpdir('report');

const THESIS_PLOTS = ['velocity_distance', 'soc_time', 'soc_distance', 'energy_time', 'energy_distance',
  'power_time', 'power_distance', 'elevation_time', 'elevation_distance', 'pack_voltage_time',
  'pack_current_time', 'motor_efficiency_time', 'motor_torque_time', 'motor_rpm_time', 'torque_speed',
  'losses_time', 'total_loss_time', 'losses_pie', 'gear_time', 'acceleration', 'velocity_elevation', 'compare'];
const SESSION_REQUIRED = ['velocity_distance', 'soc_time', 'soc_distance', 'energy_time', 'energy_distance',
  'power_time', 'power_distance', 'elevation_time', 'elevation_distance', 'pack_voltage_time',
  'pack_current_time', 'velocity_elevation', 'compare', 'residual_time', 'track_map'];

/* Per data-plot element: drawn = a canvas with non-background pixels or an SVG with shapes,
 * and for a chart, values in its data. */
async function plotState(page) {
  return page.$$eval('[data-plot]', els => els.map(el => {
    let inked = 0, values = 0;
    for (const c of el.querySelectorAll('canvas')) {
      if (!c.width || !c.height) continue;
      const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
      for (let i = 3; i < d.length; i += 16) if (d[i] > 0 && (d[i - 3] < 200 || d[i - 2] < 200 || d[i - 1] < 200)) inked++;
    }
    for (const s of el.querySelectorAll('svg')) inked += 100 * s.querySelectorAll('path, circle, polyline').length; /* a shape is many pixels */
    const charts = [el, ...el.querySelectorAll('.plot')].map(e => e.evchart).filter(Boolean);
    for (const u of charts) for (let k = 1; k < u.data.length; k++) values += u.data[k].filter(v => v != null).length;
    if (el.evmap) values = el.evmap.points();
    if (el.dataset.plot === 'losses_pie') values = Number(el.dataset.points);
    return { name: el.dataset.plot, inked, values, subcharts: el.querySelectorAll('.plot').length };
  }));
}

async function open(ctx, file) {
  const page = await ctx.newPage();
  const log = L.watch(page);
  const outside = [];
  await page.route('**/*', route => {
    const u = route.request().url();
    if (u.startsWith('file://')) return route.continue();
    outside.push(u);
    return route.abort();
  });
  await page.goto('file://' + file);
  await L.until(() => page.$('body[data-ready="1"]'), 15000);
  await L.sleep(500);
  return { page, log, outside };
}

function fields(page) {
  return page.$$eval('[data-field]', els => Object.fromEntries(els.map(e => [e.dataset.field, [e.dataset.value, e.textContent]])));
}

function selfContained(file) {
  const html = fs.readFileSync(file, 'utf8');
  const refs = [...html.matchAll(/<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)="([^"]*)"/gi)].map(m => m[1]);
  return refs.filter(r => !r.startsWith('data:'));
}

async function main() {
  const db = path.join(dir, 'drive.db');
  L.run(evtelem, ['ingest', path.join(src, 'data/sample/beetle-drive'), '--db', db, '--no-progress']);
  const sessions = L.run(evtelem, ['sessions', '--db', db]).trim().split('\n').map(l => l.split('\t'));
  const summary = JSON.parse(L.run('python3', ['-c',
    'import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute("select summary from sessions where id=1").fetchone()[0])', db]));
  const rep = path.join(dir, 'session.html');
  const t0 = process.hrtime.bigint();
  L.run(evtelem, ['report', '--db', db, '--session', '1', '-o', rep]);
  console.log(`(evtelem report of a 20 min session: ${Number(process.hrtime.bigint() - t0) / 1e6} ms, ${fs.statSync(rep).size} bytes)`);
  const sim = path.join(dir, 'sim.html'), simc = path.join(dir, 'sim-compare.html');
  L.run(evtelem, ['sim', '--vehicle', 'vw-beetle', '--cycle', 'udds', '--report', sim]);
  const simJson = JSON.parse(L.run(evtelem, ['sim', '--vehicle', 'vw-beetle', '--cycle', 'udds', '--json']));
  L.run(evtelem, ['sim', '--vehicle', 'vw-beetle', '--route', path.join(src, 'tests/data/comparison_sample.txt'), '--report', simc]);
  for (const f of [rep, sim, simc]) {
    const refs = selfContained(f);
    L.check(refs.length === 0, `${path.basename(f)}: no script, style or image outside the file${refs.length ? ': ' + refs.join(' ') : ''}`);
  }

  // every network request refused: no proxy that exists, no name that resolves
  const ctx = await L.browser(dir, ['--proxy-server=http://127.0.0.1:9', '--host-resolver-rules=MAP * ~NOTFOUND']);
  try {
    // the session report
    let { page, log, outside } = await open(ctx, rep);
    const st = await plotState(page);
    const names = st.map(p => p.name);
    for (const n of [...THESIS_PLOTS, 'residual_time', 'track_map']) {
      const p = st.find(x => x.name === n);
      const need = SESSION_REQUIRED.includes(n) ? 'required' : 'its channels allow it';
      L.check(p && p.inked > 20 && p.values > 0, `session report: ${n} drawn (${need}; ${p ? `${p.inked} inked, ${p.values} values` : 'missing'})`);
    }
    L.check(new Set(names).size === names.length, 'session report: each plot once');
    const f = await fields(page);
    const [id, start, dur, vehicle, source] = sessions[0];
    L.check(f['session.id'] && f['session.id'][0] === id, `session id ${id} as evtelem sessions`);
    L.check(f['session.start_utc_s'] && Number(f['session.start_utc_s'][0]).toFixed(0) === start, `start ${start} as evtelem sessions`);
    L.check(f['session.duration_s'] && `${Number(f['session.duration_s'][0]).toFixed(0)} s` === dur, `duration ${dur} as evtelem sessions`);
    L.check(f['session.vehicle'] && f['session.vehicle'][0] === vehicle && f['session.source'][0] === source, 'vehicle and source as evtelem sessions');
    let bad = Object.entries(summary).filter(([k, v]) => !f[`summary.${k}`] || JSON.stringify(JSON.parse(f[`summary.${k}`][0])) !== JSON.stringify(v));
    L.check(bad.length === 0, `every member of the session's summary is in the report with its value (${Object.keys(summary).length})${bad.length ? ': ' + bad.map(b => b[0]).join(', ') : ''}`);
    L.check(f['finding.effect'] && f['finding.effect'][0] === 'accessory' && Math.abs(Number(f['finding.value'][0]) - 1.5) < 0.3,
            `the loop's finding: ${f['finding.effect'] && f['finding.effect'][0]} ${f['finding.value'] && f['finding.value'][0]} (the sample hides a 1.5 kW heater)`);
    L.check(log.errors.length === 0, `session report: no console error${log.errors.length ? ': ' + log.errors.join(' | ') : ''}`);
    L.check(outside.length === 0 && log.requests.every(u => u.startsWith('file://') || u.startsWith('data:')),
            `session report: no request but the file itself${outside.length ? ': ' + outside.join(' ') : ''}`);
    await page.screenshot({ path: path.join(artifacts, 'report-session.png'), fullPage: true });
    await page.close();

    // the simulation reports
    ({ page, log, outside } = await open(ctx, sim));
    const ss = await plotState(page);
    for (const n of THESIS_PLOTS) {
      const p = ss.find(x => x.name === n);
      L.check(p && p.inked > 20 && p.values > 0, `sim report: ${n} drawn${p ? ` (${p.inked} inked, ${p.values} values)` : ': missing'}`);
    }
    const sf = await fields(page);
    const labels = await page.$$eval('table[data-table="route"] th, table[data-table="performance"] th', e => e.map(x => x.textContent));
    L.check(JSON.stringify(labels) === JSON.stringify(['Range [miles]', 'Cycles Complete', 'Ending SOC [%]', 'Total Energy Usage [kWh]',
      'Total Accessory Usage [kWh]', 'Charge Time [hours]', 'Distance Energy Density [Watt.Hrs / Mi]', 'Top Speed [mph]',
      '0 - 30 mph [secs]', '0 - 50 mph [secs]', '30 - 40 mph [secs]', '0 - 70 mph [secs]', 'Maximum Grade [%]',
      '4% Grade (0-30 mph) [secs]', '6% Grade (0-30 mph) [secs]']), 'sim report: the thesis\'s result rows (ch. 5 Figure 14)');
    bad = [];
    for (const part of ['route', 'performance'])
      for (const [k, v] of Object.entries(simJson[part])) {
        const cell = sf[`${part}.${k}`];
        if (!cell) continue;
        const x = JSON.parse(cell[0]);
        if (!(v === null ? x === null : Math.abs(x - v) <= 1e-6 * Math.max(1, Math.abs(v)))) bad.push(`${part}.${k}: ${x} vs ${v}`);
      }
    const shown = Object.keys(sf).filter(k => /^(route|performance)\./.test(k)).length;
    L.check(bad.length === 0 && shown >= 15, `sim report: ${shown} results equal evtelem sim --json${bad.length ? ': ' + bad.join('; ') : ''}`);
    L.check(log.errors.length === 0 && outside.length === 0, `sim report: no console error, no request${log.errors.concat(outside).join(' | ')}`);
    await page.screenshot({ path: path.join(artifacts, 'report-sim.png'), fullPage: true });
    await page.close();

    ({ page, log, outside } = await open(ctx, simc));
    const sc = await plotState(page);
    const cmp = sc.find(x => x.name === 'compare');
    L.check(sc.length === 22 && sc.every(p => p.inked > 20 && p.values > 0), `comparison route: all ${sc.length} plots drawn`);
    L.check(cmp && cmp.subcharts >= 6, `comparison route: compare plots the file's columns (${cmp && cmp.subcharts} charts)`);
    L.check(log.errors.length === 0 && outside.length === 0, 'comparison route: no console error, no request');
    await page.close();
  } finally {
    await ctx.close();
  }
}

let code = 0;
try {
  await main();
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
  code = 1;
}
if (L.failed() || code) console.log(`kept for a look: ${dir}`);
else fs.rmSync(dir, { recursive: true, force: true });
console.log(L.failed() || code ? `report: ${L.failed()} checks failed` : 'report: all checks passed');
process.exit(L.failed() || code ? 1 : 0);
