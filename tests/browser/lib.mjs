// lib.mjs: what the browser tests share: Chromium as this closed network needs it, free
// loopback ports, a private mosquitto with the shipped configuration's listeners, and small
// process and polling helpers. Every test works in its own mktemp folder.
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

export const sleep = ms => new Promise(r => setTimeout(r, ms));

export function tmpdir(tag) {
  return fs.mkdtempSync(path.join(os.tmpdir(), `evtelem-${tag}-`));
}

export function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.unref();
    s.on('error', reject);
    s.listen(0, '127.0.0.1', () => { const p = s.address().port; s.close(() => resolve(p)); });
  });
}

let failures = 0;
export function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures++;
  return ok;
}
export function failed() { return failures; }

/* Chromium headless as root on this network (the field notes' flags), a new empty profile. */
export async function browser(dir, extraArgs = []) {
  const udd = path.join(dir, 'chromium-profile');
  fs.mkdirSync(udd);
  const ctx = await chromium.launchPersistentContext(udd, {
    executablePath: '/usr/bin/chromium', headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync',
           ...extraArgs],
    viewport: { width: 1100, height: 900 },
  });
  return ctx;
}

/* Records what a page says: console errors, page errors, failed requests, HTTP errors. */
export function watch(page) {
  const log = { errors: [], requests: [] };
  page.on('console', m => { if (m.type() === 'error') log.errors.push(`console: ${m.text()}`); });
  page.on('pageerror', e => log.errors.push(`pageerror: ${e.message}`));
  page.on('request', r => log.requests.push(r.url()));
  page.on('requestfailed', r => log.errors.push(`requestfailed: ${r.url()} ${r.failure() && r.failure().errorText}`));
  page.on('response', r => { if (r.status() >= 400) log.errors.push(`http ${r.status()}: ${r.url()}`); });
  return log;
}

/* The shipped broker configuration (systemd/evtelem-mosquitto.conf) as conf.d/ of a main
 * file like Debian's, with this test's ports, page folder and ACL path. */
export function brokerConf(dir, src, build, tcpPort, wsPort) {
  const shipped = fs.readFileSync(path.join(src, 'systemd/evtelem-mosquitto.conf'), 'utf8');
  let conf = shipped
    .replace(/^listener 1883 127\.0\.0\.1$/m, `listener ${tcpPort} 127.0.0.1`)
    .replace(/^listener 9001$/m, `listener ${wsPort} 127.0.0.1`)
    .replace(/^http_dir .*$/m, `http_dir ${path.join(build, 'dashboard')}`)
    .replace(/^acl_file .*$/m, `acl_file ${path.join(src, 'systemd/evtelem-dashboard.acl')}`);
  if (conf === shipped || !conf.includes(`listener ${wsPort}`) || !conf.includes(`listener ${tcpPort}`))
    throw new Error('systemd/evtelem-mosquitto.conf no longer has the listeners this test rewrites');
  fs.mkdirSync(path.join(dir, 'conf.d'));
  fs.writeFileSync(path.join(dir, 'conf.d/evtelem-mosquitto.conf'), conf);
  fs.writeFileSync(path.join(dir, 'mosquitto.conf'),
    // as root mosquitto drops to the mosquitto user, who may not read this checkout's page
    `# as Debian's /etc/mosquitto/mosquitto.conf, privately\npersistence false\nuser ${os.userInfo().username}\n` +
    `include_dir ${path.join(dir, 'conf.d')}\n`);
  return path.join(dir, 'mosquitto.conf');
}

export function startBroker(conf, logPath) {
  const out = fs.openSync(logPath, 'a');
  return spawn('mosquitto', ['-c', conf], { stdio: ['ignore', out, out] });
}

/* Until a TCP port accepts connections. */
export async function waitPort(port, ms = 10000) {
  const end = Date.now() + ms;
  while (Date.now() < end) {
    const ok = await new Promise(res => {
      const s = net.connect(port, '127.0.0.1');
      s.on('connect', () => { s.destroy(); res(true); });
      s.on('error', () => res(false));
    });
    if (ok) return true;
    await sleep(100);
  }
  return false;
}

export function stop(proc, sig = 'SIGTERM') {
  return new Promise(res => {
    if (!proc || proc.exitCode !== null || proc.signalCode !== null) return res();
    proc.once('exit', () => res());
    proc.kill(sig);
  });
}

export function exited(proc) {
  return new Promise(res => {
    if (proc.exitCode !== null || proc.signalCode !== null) return res(proc.exitCode);
    proc.once('exit', code => res(code));
  });
}

/* Until fn() is truthy (it may be async); returns its value, or null after ms. */
export async function until(fn, ms, step = 100) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) return null;
    await sleep(step);
  }
}

export function run(cmd, args, opts = {}) {
  return execFileSync(cmd, args, { encoding: 'utf8', ...opts });
}
