// dashboard.mjs: the live dashboard in a real Chromium, served by a private mosquitto with the
// shipped configuration's listeners (systemd/evtelem-mosquitto.conf: TCP for the publisher, a
// read-only websockets listener with http_dir), fed by `evtelem ingest --mqtt --speed 20` of
// the sample drive. mosquitto_sub on the TCP listener is the independent witness of what was
// published. Asserts: the page loads from the broker with no console error, finds the car
// online (and a second car from its retained status), its data-values equal the last snapshot
// mosquitto_sub received, every chart holds one point per snapshot, data-stale appears 5 s
// after the feed pauses (and not before 4 s) and at once when the car goes offline, a
// duplicated snapshot is dropped, a broker restart reconnects with no duplicated point, a
// fresh page paints the retained values (stale), and the websockets listener refuses writes.
// A screenshot stays in BUILD/tests/browser/. Usage: node dashboard.mjs BUILD SRC.
import fs from 'node:fs';
import path from 'node:path';
import { spawn } from 'node:child_process';
import * as L from './lib.mjs';

const [build, src] = process.argv.slice(2);
const evtelem = path.join(build, 'evtelem');
const bundle = path.join(src, 'data/sample/beetle-drive');
const artifacts = path.join(build, 'tests/browser');
fs.mkdirSync(artifacts, { recursive: true });
const dir = L.tmpdir('dash');
const VID = 'testcar';
const procs = [];
let ctx = null;

function parseSub(file) {
  const snaps = [];
  let all = 0;
  for (const line of fs.readFileSync(file, 'utf8').split('\n')) {
    const sp = line.indexOf(' ');
    if (sp < 0 || line.slice(0, sp) !== `evtelem/${VID}/snapshot`) continue;
    const o = JSON.parse(line.slice(sp + 1));
    all++;
    snaps.push(o);
  }
  const keyOf = o => o.seq != null ? `q${o.session}:${o.seq}` : `s${o.session}:${o.mono_s}`;
  const unique = new Map();
  for (const o of snaps) unique.set(keyOf(o), o);
  return { snaps, all, unique, last: snaps[snaps.length - 1], keyOf };
}

async function liveValues(page) {
  return page.$$eval('[data-key]', els => els.map(e => [e.dataset.key, e.getAttribute('data-value'), e.hasAttribute('data-stale')]));
}

function sameValue(a, b) {
  return JSON.stringify(a) === JSON.stringify(b);
}

async function compareWithLast(page, last, what) {
  const vals = await liveValues(page);
  const byKey = new Map(vals.map(([k, v]) => [k, v]));
  const counts = new Map();
  for (const [k] of vals) counts.set(k, (counts.get(k) || 0) + 1);
  L.check([...counts.values()].every(n => n === 1), `${what}: one element per data-key`);
  let bad = [];
  for (const [k, v] of Object.entries(last)) {
    if (!byKey.has(k)) { bad.push(`${k}: no element`); continue; }
    const dv = byKey.get(k);
    let parsed;
    try { parsed = JSON.parse(dv); } catch (e) { parsed = undefined; }
    if (!sameValue(parsed, v)) bad.push(`${k}: page ${dv}, snapshot ${JSON.stringify(v)}`);
  }
  L.check(bad.length === 0, `${what}: every data-value equals the last snapshot's (${Object.keys(last).length} keys)${bad.length ? ': ' + bad.join('; ') : ''}`);
}

async function main() {
  const tcp = await L.freePort(), ws = await L.freePort();
  const conf = L.brokerConf(dir, src, build, tcp, ws);
  const brokerLog = path.join(dir, 'broker.log');
  let broker = L.startBroker(conf, brokerLog);
  procs.push(() => broker);
  if (!L.check(await L.waitPort(tcp) && await L.waitPort(ws), `broker up (tcp ${tcp}, websockets ${ws})`)) return;
  const subFile = path.join(dir, 'sub.txt');
  const sub = spawn('mosquitto_sub', ['-h', '127.0.0.1', '-p', String(tcp), '-q', '1', '-v', '-t', 'evtelem/#'],
                    { stdio: ['ignore', fs.openSync(subFile, 'w'), 'ignore'] });
  procs.push(() => sub);
  // a second car, parked: only its retained status
  L.run('mosquitto_pub', ['-h', '127.0.0.1', '-p', String(tcp), '-t', 'evtelem/parked/status', '-m', 'offline', '-r', '-q', '1']);

  ctx = await L.browser(dir);
  const page = await ctx.newPage();
  const log = L.watch(page);
  const url = `http://127.0.0.1:${ws}/`;
  await page.goto(url);
  L.check(await L.until(() => page.$('[data-role="connection"][data-state="connected"]'), 10000) !== null,
          'the page served by mosquitto connects back to it over websockets');
  L.check(await L.until(async () => (await page.$$('#vehicle option')).length === 1, 5000) !== null,
          'the picker lists the parked car from its retained status');

  // phase 1: the sample drive at 20x, paused for 7 s in the middle
  const db = path.join(dir, 'a.db');
  const ingestArgs = (speed) => ['ingest', bundle, '--db', db, '--mqtt', `127.0.0.1:${tcp}`, '--vehicle-id', VID,
                                 '--speed', String(speed), '--no-progress', '--force']; // one bundle, two sessions
  const t0 = Date.now();
  let ingest = spawn(evtelem, ingestArgs(20), { stdio: ['ignore', 'ignore', fs.openSync(path.join(dir, 'ingest1.log'), 'w')] });
  procs.push(() => ingest);
  L.check(await L.until(() => page.$(`#vehicle option[value="evtelem/${VID}"][data-status="online"]`), 15000) !== null,
          'the picker shows the car online');
  L.check(await L.until(() => page.$('[data-role="car-status"][data-status="online"]'), 5000) !== null,
          'the page chose the online car');
  L.check(await L.until(() => page.$('[data-key="soc_pct"][data-value]:not([data-stale])'), 10000) !== null,
          'live values arrive (soc_pct fresh)');
  await L.sleep(15000);
  // pause the feed: the car does not say offline, so staleness must come from the values' age
  ingest.kill('SIGSTOP');
  const paused = Date.now();
  await L.sleep(3500);
  const early = await page.$$eval('[data-key="speed_mps"][data-stale], [data-source="can"][data-stale]', e => e.length);
  L.check(early === 0, 'no data-stale 3.5 s after the feed paused');
  const staleAt = await L.until(async () => (await page.$$('[data-key="speed_mps"][data-stale]')).length &&
                                           (await page.$$('[data-key="power_kw"][data-stale]')).length &&
                                           (await page.$$('[data-source="can"][data-stale]')).length ? Date.now() : 0, 4000, 50);
  L.check(staleAt && staleAt - paused >= 4500 && staleAt - paused <= 6000,
          `data-stale appears ${staleAt ? ((staleAt - paused) / 1000).toFixed(2) : '>7.5'} s after the feed paused (5 s rule)`);
  ingest.kill('SIGCONT');
  L.check(await L.until(() => page.$('[data-key="speed_mps"]:not([data-stale])'), 5000) !== null,
          'the values are fresh again when the feed resumes');
  // the window "all held" so that the charts show every point
  await page.selectOption('#window', '0');
  const code = await L.exited(ingest);
  L.check(code === 0, `ingest 1 exited ${code} after ${((Date.now() - t0) / 1000).toFixed(0)} s`);
  L.check(await L.until(() => page.$('[data-role="car-status"][data-status="offline"]'), 5000) !== null,
          'the car is offline after the ingest ends');
  const offlineStale = await L.until(async () => {
    const v = await liveValues(page);
    return v.length > 0 && v.every(([, , s]) => s);
  }, 1500, 50);
  L.check(offlineStale, 'every live value is data-stale at once when the car says offline');
  await L.sleep(1500); // the last redraw
  let s1 = parseSub(subFile);
  L.check(s1.unique.size > 1000, `mosquitto_sub received ${s1.all} snapshots (${s1.unique.size} distinct)`);
  await compareWithLast(page, s1.last, 'after the drive');
  const held = Number(await page.textContent('[data-role="held"]'));
  L.check(held === s1.unique.size, `the page holds ${held} points, one per distinct snapshot (${s1.unique.size})`);
  const plots = await page.$$eval('[data-plot]', els => els.map(e => [e.dataset.plot, Number(e.dataset.points),
                                                                    !!e.querySelector('canvas, svg')]));
  for (const [name, n, drawn] of plots.filter(p => p[0] !== 'track_map'))
    L.check(drawn && n === s1.unique.size, `chart ${name}: ${n} points (expected ${s1.unique.size}), canvas ${drawn}`);
  const mapPts = plots.find(p => p[0] === 'track_map');
  L.check(mapPts && mapPts[2] && mapPts[1] > 100 && mapPts[1] <= s1.unique.size,
          `the track map draws ${mapPts && mapPts[1]} points (decimated by distance, at most one per snapshot)`);
  await page.screenshot({ path: path.join(artifacts, 'dashboard.png'), fullPage: true });
  L.check(log.errors.length === 0, `no console errors, page errors or failed requests${log.errors.length ? ': ' + log.errors.join(' | ') : ''}`);
  const elsewhere = log.requests.filter(u => !(u.startsWith(url) || u.startsWith('ws://127.0.0.1:' + ws) || u.startsWith('data:') || u.startsWith('blob:' + url)));
  L.check(elsewhere.length === 0, `every request went to the broker that served the page${elsewhere.length ? ': ' + elsewhere.slice(0, 5).join(' ') : ''}`);

  // a snapshot delivered twice (at least once): dropped
  const dupes0 = Number(await page.textContent('[data-role="dupes"]'));
  const line = fs.readFileSync(subFile, 'utf8').split('\n').filter(l => l.startsWith(`evtelem/${VID}/snapshot `)).pop();
  L.run('mosquitto_pub', ['-h', '127.0.0.1', '-p', String(tcp), '-q', '1', '-t', `evtelem/${VID}/snapshot`, '-m', line.slice(line.indexOf(' ') + 1)]);
  L.check(await L.until(async () => Number(await page.textContent('[data-role="dupes"]')) === dupes0 + 1, 3000) !== null,
          'a snapshot published again is counted as a duplicate');
  await L.sleep(700);
  L.check(Number(await page.textContent('[data-role="held"]')) === held, 'and adds no point');

  // the websockets listener is read-only (the ACL): a browser client's publish never arrives
  const mqtt = (await import('mqtt')).default;
  const c = mqtt.connect(`ws://127.0.0.1:${ws}/`, { reconnectPeriod: 0 });
  await new Promise((res, rej) => { c.on('connect', res); c.on('error', rej); });
  await new Promise(res => c.publish(`evtelem/${VID}/status`, 'hijacked', { qos: 1, retain: true }, res));
  c.end();
  await L.sleep(800);
  L.check(!fs.readFileSync(subFile, 'utf8').includes('hijacked'), 'a publish on the websockets listener is refused');

  // a fresh page: first paint from the retained topics (the car is offline: stale at once)
  L.run('mosquitto_pub', ['-h', '127.0.0.1', '-p', String(tcp), '-r', '-q', '1', '-t', `evtelem/${VID}/model/effect`, '-m',
    JSON.stringify({ ts: 1700001200, session: 1, effect: 'accessory', value: 1.5, unit: 'kW', ambiguous_with: null,
      before: { energy_error_pct: -15.1, power_rmse_kw: 1.8 }, after: { energy_error_pct: 0.2, power_rmse_kw: 0.9 }, samples: 1200 })]);
  const page2 = await ctx.newPage();
  const log2 = L.watch(page2);
  await page2.goto(url);
  const retained = await L.until(() => page2.$('[data-key="model_soc_pct"][data-value][data-stale]'), 8000);
  const effect = await L.until(async () => /accessory/.test(await page2.textContent('[data-role="effect"]')), 5000);
  const retainedSoc = L.run('mosquitto_sub', ['-h', '127.0.0.1', '-p', String(tcp), '-t', `evtelem/${VID}/model/soc_pct`, '-C', '1', '-W', '3']).trim();
  L.check(retained && await page2.getAttribute('[data-key="model_soc_pct"]', 'data-value') === retainedSoc,
          `a fresh page paints the retained model/soc_pct (${retainedSoc}), marked stale`);
  L.check(!!effect, 'and the retained model/effect');
  L.check(log2.errors.length === 0, `the fresh page logs no error${log2.errors.length ? ': ' + log2.errors.join(' | ') : ''}`);
  await page2.close();

  // phase 2: a second session, the broker restarted in the middle
  const heldBefore = held;
  ingest = spawn(evtelem, ingestArgs(40), { stdio: ['ignore', 'ignore', fs.openSync(path.join(dir, 'ingest2.log'), 'w')] });
  L.check(await L.until(() => page.$('[data-role="car-status"][data-status="online"]'), 15000) !== null, 'session 2: online');
  await L.sleep(8000);
  const errorsBefore = log.errors.length;
  await L.stop(broker, 'SIGKILL');
  await L.sleep(2000);
  broker = L.startBroker(conf, brokerLog);
  L.check(await L.waitPort(tcp) && await L.waitPort(ws), 'the broker is back');
  L.check(await L.until(() => page.$('[data-role="connection"][data-state="connected"]'), 15000) !== null,
          'the page reconnected after the broker restart');
  const code2 = await L.exited(ingest);
  L.check(code2 === 0, `ingest 2 exited ${code2}`);
  await L.sleep(2500);
  const s2 = parseSub(subFile);
  const keys = await page.evaluate(() => window.evtelemDashboard.keys());
  const keySet = new Set(keys);
  L.check(keySet.size === keys.length, `no duplicated point on the page (${keys.length} held)`);
  const session2 = keys.filter(k => /^[sq]2:/.test(k));
  const sub2 = [...s2.unique.keys()].filter(k => /^[sq]2:/.test(k));
  const unknown = keys.filter(k => !s2.unique.has(k));
  L.check(unknown.length === 0, 'every point on the page was published (mosquitto_sub saw it)');
  L.check(session2.length >= 0.9 * sub2.length && session2.length <= sub2.length,
          `session 2: the page holds ${session2.length} of the ${sub2.length} distinct snapshots mosquitto_sub saw` +
          ` (it saw ${s2.all - s1.all} deliveries); the page dropped ${await page.textContent('[data-role="dupes"]')} duplicates in all`);
  const held2 = Number(await page.textContent('[data-role="held"]'));
  L.check(held2 === keys.length && held2 === heldBefore + session2.length, `points held ${held2} = session 1 + session 2`);
  await compareWithLast(page, s2.last, 'after the restart');
  const outage = log.errors.slice(errorsBefore);
  L.check(outage.every(e => /WebSocket connection to .* failed|ERR_CONNECTION_REFUSED/.test(e)),
          `during the outage only the browser's own failed-reconnect messages (${outage.length})${outage.some(e => !/WebSocket|REFUSED/.test(e)) ? ': ' + outage.join(' | ') : ''}`);
  await page.screenshot({ path: path.join(artifacts, 'dashboard-after-restart.png'), fullPage: true });

  // on a phone
  const phone = await ctx.newPage();
  await phone.setViewportSize({ width: 390, height: 844 });
  const logp = L.watch(phone);
  await phone.goto(url);
  await L.until(() => phone.$('[data-key="model_soc_pct"][data-value]'), 8000);
  await L.sleep(1500); // the numbers are painted up to 250 ms after their data-value
  const wide = await phone.evaluate(() => document.documentElement.scrollWidth);
  L.check(wide <= 390, `on a 390 px phone the page does not scroll sideways (${wide} px)`);
  await phone.screenshot({ path: path.join(artifacts, 'dashboard-phone.png'), fullPage: true });
  L.check(logp.errors.length === 0, 'the phone page logs no error');
  await ctx.close();
  ctx = null;
}

let code = 0;
try {
  await main();
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
  code = 1;
} finally {
  if (ctx) await ctx.close().catch(() => {});
  for (const p of procs) { const x = p(); if (x) await L.stop(x, 'SIGKILL'); }
  if (L.failed() || code) {
    console.log(`kept for a look: ${dir}`);
    try { console.log(fs.readFileSync(path.join(dir, 'broker.log'), 'utf8').split('\n').slice(-15).join('\n')); } catch (e) { /* none */ }
  } else {
    fs.rmSync(dir, { recursive: true, force: true });
  }
}
console.log(L.failed() || code ? `dashboard: ${L.failed()} checks failed` : 'dashboard: all checks passed');
process.exit(L.failed() || code ? 1 : 0);
