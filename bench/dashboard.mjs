// bench/dashboard.mjs: the live dashboard in Debian's Chromium at 10 snapshots per second,
// through a private mosquitto with the shipped configuration. The snapshots are the rows of a
// synthetic 1 h drive (evtelem synth + ingest, the archive's 10 Hz rows as the pipeline's
// snapshot JSON), repeated for HOURS hours with the time moving on. Hours of data are fed
// fast (about 400 per second); at the start, after each hour and at the end the feed runs at
// real time, 10 Hz, for SECONDS seconds while Chromium's CPU time (every process of this
// browser, from /proc) is counted; memory is the browser's processes' PSS (smaps_rollup) and
// the page's JS heap. Targets (issue 11): under 150 MB and 20 % of one core at 10 Hz.
// Prints figures; never fails on them. Usage: node bench/dashboard.mjs BUILD SRC [HOURS [SECONDS]]
import fs from 'node:fs';
import path from 'node:path';
import { spawn } from 'node:child_process';
import * as L from '../tests/browser/lib.mjs';

const [build, src, hoursArg, secondsArg] = process.argv.slice(2);
const HOURS = Number(hoursArg || 4), SECONDS = Number(secondsArg || 60);
const evtelem = path.join(build, 'evtelem');
const dir = L.tmpdir('bench-dash');
const TICK = 100; // USER_HZ, the unit of /proc/PID/stat's times on Linux
let broker = null, ctx = null, baseline = null;

function rows() {
  L.run(evtelem, ['synth', '--vehicle', 'vw-beetle', '--set', 'battery.pack=calb-100', '--set', 'battery.series=44',
                  '--seed', '11', '--duration', '3600', '--bundle', path.join(dir, 'b')]);
  L.run(evtelem, ['ingest', path.join(dir, 'b'), '--db', path.join(dir, 'b.db'), '--no-progress']);
  const csv = L.run(evtelem, ['export', '--db', path.join(dir, 'b.db'), '--session', '1', '--format', 'csv'],
                    { maxBuffer: 1 << 30 }).trim().split('\n');
  const head = csv[0].split(',');
  return csv.slice(1).map(l => {
    const v = l.split(','), o = {};
    head.forEach((h, i) => { o[h] = v[i] === '' ? null : Number(v[i]); });
    return o;
  });
}

const g6 = x => x == null || !Number.isFinite(x) ? null : Number(x.toPrecision(6));
/* a row as the pipeline's snapshot (pipeline.c publish_step), hour h of the feed */
function snapshot(r, h) {
  const wind = r.wind_u_mps == null ? null : Math.hypot(r.wind_u_mps, r.wind_v_mps);
  return JSON.stringify({
    ts: Number((r.utc_s + 3600 * h).toFixed(3)), session: 1, speed_mps: g6(r.speed_mps), lat: g6(r.lat), lon: g6(r.lon),
    elevation_m: g6(r.elevation_m), heading_deg: g6(r.heading_deg), wind_mps: g6(wind),
    wind_dir_deg: wind == null ? null : g6((Math.atan2(-r.wind_u_mps, -r.wind_v_mps) * 180 / Math.PI + 360) % 360),
    pack_v: g6(r.pack_v), pack_a: g6(r.pack_a), power_kw: g6(r.power_kw), energy_kwh: g6(r.energy_kwh),
    soc_pct: g6(r.soc_pct != null ? r.soc_pct : r.soc_measured_current_pct), model_power_kw: g6(r.model_power_kw),
    model_energy_kwh: g6(r.model_energy_kwh), model_soc_pct: g6(r.model_soc_pct), model_range_km: g6(r.model_range_km),
    residual_kw: g6(r.residual_kw), mono_s: Number((r.mono_ns / 1e9 + 3600 * h).toFixed(3)),
    clock: { source: 'gps', quality: 'gps' },
  });
}

/* this browser's processes: those whose command line names its profile folder */
function procs(profile) {
  const out = [];
  for (const p of fs.readdirSync('/proc')) {
    if (!/^\d+$/.test(p)) continue;
    try {
      if (fs.readFileSync(`/proc/${p}/cmdline`, 'utf8').includes(profile)) out.push(p);
    } catch (e) { /* gone */ }
  }
  return out;
}
/* CPU ticks by process type (browser, renderer, gpu-process, utility, ...) and in all */
function cpuTicks(pids) {
  const t = {all: 0};
  for (const p of pids) {
    try {
      const f = fs.readFileSync(`/proc/${p}/stat`, 'utf8').split(') ')[1].split(' ');
      const type = (fs.readFileSync(`/proc/${p}/cmdline`, 'utf8').match(/--type=([a-z-]+)/) || [0, 'browser'])[1];
      const n = Number(f[11]) + Number(f[12]); // utime, stime
      t[type] = (t[type] || 0) + n;
      t.all += n;
    } catch (e) { /* gone */ }
  }
  return t;
}
/* PSS of every process, and the renderers' PSS and private memory (USS) */
function pssMb(pids) {
  let kb = 0, rss = 0, renderer = 0, uss = 0;
  const field = (s, k) => Number((s.match(new RegExp(`^${k}:\\s+(\\d+)`, 'm')) || [0, 0])[1]);
  for (const p of pids) {
    try {
      const s = fs.readFileSync(`/proc/${p}/smaps_rollup`, 'utf8');
      kb += field(s, 'Pss');
      rss += field(s, 'Rss');
      if (fs.readFileSync(`/proc/${p}/cmdline`, 'utf8').includes('--type=renderer')) {
        renderer += field(s, 'Pss');
        uss += field(s, 'Private_Clean') + field(s, 'Private_Dirty');
      }
    } catch (e) { /* gone */ }
  }
  return { pss: kb / 1024, rss: rss / 1024, renderer: renderer / 1024, uss: uss / 1024 };
}

async function main() {
  const data = rows();
  console.log(`feed: ${data.length} rows of a 1 h drive at 10 Hz, ${HOURS} h in all; real-time windows of ${SECONDS} s`);
  const tcp = await L.freePort(), ws = await L.freePort();
  const conf = L.brokerConf(dir, src, build, tcp, ws);
  broker = L.startBroker(conf, path.join(dir, 'broker.log'));
  await L.waitPort(tcp);
  await L.waitPort(ws);
  const mqtt = (await import('mqtt')).default;
  const pub = mqtt.connect(`mqtt://127.0.0.1:${tcp}`);
  await new Promise(r => pub.on('connect', r));
  pub.publish('evtelem/bench/status', 'online', { qos: 1, retain: true });
  ctx = await L.browser(dir);
  const profile = path.join(dir, 'chromium-profile');
  const page = await ctx.newPage();
  { /* the browser with an empty page: what the dashboard's figures are beside */
    await L.sleep(3000);
    const pids = procs(profile), c0 = cpuTicks(pids).all;
    await L.sleep(10000);
    const m = pssMb(procs(profile));
    const base = { label: 'about:blank (the browser alone)', hours: '-', held: '-', cpu_pct: (100 * (cpuTicks(procs(profile)).all - c0) / TICK / 10).toFixed(1),
                   cpu_by: '', pss_mb: m.pss.toFixed(0), renderer_pss_mb: m.renderer.toFixed(0), renderer_uss_mb: m.uss.toFixed(0),
                   rss_mb: m.rss.toFixed(0), js_heap_mb: '-', dom_nodes: '-' };
    console.log(JSON.stringify(base));
    baseline = base;
  }
  await page.goto(`http://127.0.0.1:${ws}/`);
  const cdp = await ctx.newCDPSession(page);
  await L.until(() => page.$('[data-role="car-status"][data-status="online"]'), 10000);

  let sent = 0;
  const send = () => { const h = Math.floor(sent / data.length); pub.publish('evtelem/bench/snapshot', snapshot(data[sent % data.length], h), { qos: 0 }); sent++; };
  const held = async () => Number(await page.textContent('[data-role="held"]'));
  const table = [];
  async function measure(label) {
    const pids = procs(profile);
    const t0 = Date.now(), c0 = cpuTicks(pids);
    const n0 = sent;
    while (Date.now() - t0 < SECONDS * 1000) { // 10 Hz on an absolute schedule
      send();
      const due = t0 + (sent - n0) * 100;
      await L.sleep(Math.max(0, due - Date.now()));
    }
    const c1 = cpuTicks(procs(profile));
    const wall = (Date.now() - t0) / 1000, cpu = (c1.all - c0.all) / TICK;
    const by = Object.keys(c1).filter(k => k !== 'all').map(k => `${k} ${(100 * (c1[k] - (c0[k] || 0)) / TICK / wall).toFixed(1)}`).join(', ');
    await L.sleep(1000);
    const m = pssMb(procs(profile));
    /* and what stays after a garbage collection and a memory-pressure signal (Blink then
     * returns its caches): growth here is kept memory, not churn of the fast feed */
    await cdp.send('HeapProfiler.collectGarbage');
    await cdp.send('Memory.simulatePressureNotification', { level: 'critical' });
    await L.sleep(2000);
    const kept = pssMb(procs(profile));
    const heap = await page.evaluate(() => performance.memory ? performance.memory.usedJSHeapSize / 1048576 : null);
    const nodes = await page.evaluate(() => document.getElementsByTagName('*').length);
    const row = { label, hours: (sent / 36000).toFixed(2), held: await held(), cpu_pct: (100 * cpu / wall).toFixed(1), cpu_by: by,
                  pss_mb: m.pss.toFixed(0), renderer_pss_mb: m.renderer.toFixed(0), renderer_uss_mb: m.uss.toFixed(0), kept_uss_mb: kept.uss.toFixed(0), rss_mb: m.rss.toFixed(0),
                  js_heap_mb: heap == null ? '-' : heap.toFixed(1), dom_nodes: nodes };
    table.push(row);
    console.log(JSON.stringify(row));
  }
  async function fast(until) { // about 400 messages per second, in bursts the page keeps up with
    while (sent < until) {
      for (let k = 0; k < 40 && sent < until; k++) send();
      await L.sleep(100);
    }
    await L.until(async () => (await held()) >= Math.min(sent, 36000) - 5, 30000, 250);
  }
  await measure('start, 10 Hz');
  for (let h = 1; h <= HOURS; h++) {
    await fast(h * data.length - SECONDS * 10);
    await measure(`hour ${h}, 10 Hz, window 10 min`);
  }
  await page.selectOption('#window', '0');
  await measure('end, 10 Hz, window "all held"');
  console.log('\n| when | data [h] | points held | Chromium CPU [% of a core] | Chromium PSS [MB] | renderer PSS [MB] | renderer private [MB] | after GC [MB] | JS heap [MB] | DOM nodes |');
  console.log('|---|---|---|---|---|---|---|---|---|---|');
  for (const r of [baseline, ...table])
    console.log(`| ${r.label} | ${r.hours} | ${r.held} | ${r.cpu_pct} | ${r.pss_mb} | ${r.renderer_pss_mb} | ${r.renderer_uss_mb} | ${r.kept_uss_mb || '-'} | ${r.js_heap_mb} | ${r.dom_nodes} |`);
  console.log('\nCPU by process type [% of a core]:');
  for (const r of table) console.log(`  ${r.label}: ${r.cpu_by}`);
  pub.end();
}

process.on('SIGINT', async () => { // Ctrl-C: the broker and the browser go too
  if (ctx) await ctx.close().catch(() => {});
  await L.stop(broker);
  fs.rmSync(dir, { recursive: true, force: true });
  process.exit(130);
});
try {
  await main();
} finally {
  if (ctx) await ctx.close().catch(() => {});
  await L.stop(broker);
  fs.rmSync(dir, { recursive: true, force: true });
}
