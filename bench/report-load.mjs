// bench/report-load.mjs: how long Chromium takes to open a report and draw every plot, with
// the network refused (best of 3). Usage: node bench/report-load.mjs REPORT.html
import fs from 'node:fs';
import path from 'node:path';
import * as L from '../tests/browser/lib.mjs';

const file = process.argv[2];
const dir = L.tmpdir('bench-report');
const ctx = await L.browser(dir, ['--proxy-server=http://127.0.0.1:9']);
let best = Infinity, plots = 0;
for (let i = 0; i < 3; i++) {
  const page = await ctx.newPage();
  const t0 = Date.now();
  await page.goto('file://' + path.resolve(file));
  await page.waitForSelector('body[data-ready="1"]', { timeout: 60000 });
  best = Math.min(best, Date.now() - t0);
  plots = await page.$$eval('[data-plot]', e => e.length);
  await page.close();
}
await ctx.close();
fs.rmSync(dir, { recursive: true, force: true });
console.log(`Chromium: ${plots} plots drawn ${(best / 1000).toFixed(2)} s after the load began (best of 3)`);
