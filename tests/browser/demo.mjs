// demo.mjs: the README's main command shows the drive in a browser. replay/demo.sh --watch
// (here at 60x, so that the 20 minute drive takes 20 s) prints the dashboard's URL; the page
// at that URL finds the car "demo" online and shows its values; after the drive the broker
// stays up with the page; Ctrl-C (SIGINT) ends the demo with status 0 and stops the broker.
// Usage: node demo.mjs BUILD SRC.
import fs from 'node:fs';
import path from 'node:path';
import { spawn } from 'node:child_process';
import * as L from './lib.mjs';

const [build, src] = process.argv.slice(2);
const dir = L.tmpdir('demo');
let out = '';
let ctx = await L.browser(dir), code = 0; // before the demo: the page opens as the URL appears
const demo = spawn('bash', [path.join(src, 'replay/demo.sh'), '--watch', '--speed', '60',
                            path.join(src, 'data/sample/beetle-drive'), path.join(dir, 'demo.db')],
                   { cwd: src, env: { ...process.env, EVTELEM_BUILD: build }, stdio: ['ignore', 'pipe', 'pipe'] });
demo.stdout.on('data', d => { out += d; });
demo.stderr.on('data', d => { out += d; });
try {
  const url = await L.until(() => (out.match(/the dashboard: (http:\/\/127\.0\.0\.1:\d+\/)/) || [])[1], 20000);
  if (L.check(!!url, `demo.sh prints the dashboard's URL (${url})`)) {
    const page = await ctx.newPage();
    const log = L.watch(page);
    await page.goto(url);
    L.check(await L.until(() => page.$('#vehicle option[value="evtelem/demo"][data-status="online"]'), 15000) !== null,
            'the page at that URL shows the car "demo" online');
    L.check(await L.until(() => page.$('[data-key="speed_mps"][data-value]:not([data-stale])'), 10000) !== null,
            'and its live values');
    L.check(await L.until(() => /the drive is over/.test(out), 60000) !== null, 'the drive ends; the demo keeps running');
    await L.sleep(1500);
    const held = Number(await page.textContent('[data-role="held"]'));
    L.check(held >= 100, `the page holds the drive since it opened (${held} points)`);
    const again = await ctx.newPage();
    await again.goto(url);
    L.check(await L.until(() => again.$('[data-key="model_soc_pct"][data-value]'), 8000) !== null,
            'after the drive the broker still serves the page, with the retained values');
    L.check(log.errors.length === 0, `no console errors${log.errors.length ? ': ' + log.errors.join(' | ') : ''}`);
    await ctx.close();
    ctx = null;
    const port = Number(url.match(/:(\d+)\//)[1]);
    demo.kill('SIGINT');
    const rc = await Promise.race([L.exited(demo), L.sleep(10000).then(() => 'timeout')]);
    L.check(rc === 0, `Ctrl-C ends the demo with status ${rc}`);
    L.check(await L.until(async () => !(await L.waitPort(port, 200)), 5000) !== null, 'and stops its broker');
  }
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
  code = 1;
} finally {
  if (ctx) await ctx.close().catch(() => {});
  await L.stop(demo, 'SIGINT');
}
if (L.failed() || code) console.log(`demo output:\n${out}`);
fs.rmSync(dir, { recursive: true, force: true });
console.log(L.failed() || code ? `demo: ${L.failed()} checks failed` : 'demo: all checks passed');
process.exit(L.failed() || code ? 1 : 0);
