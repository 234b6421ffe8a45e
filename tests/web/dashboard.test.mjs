// The operator's dashboard in headless Chromium (Debian's, driven by playwright-core) against a
// live toiled on loopback with the small simulated rig: a page without the cookie can neither
// start nor stop anything; signed in, a scan is started from the page and its progress reaches
// 100 %; the emergency-stop button stops a running scan within 1 s, the arm halted and the lamp
// off. Screenshots of each step go to OUT.
//
//   node dashboard.test.mjs TOILED SOURCE_DIR OUT
import { chromium } from 'playwright-core';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';

const [toiled, source, out] = process.argv.slice(2);
if (!toiled || !source || !out) {
  console.error('usage: node dashboard.test.mjs TOILED SOURCE_DIR OUT');
  process.exit(2);
}
fs.mkdirSync(out, { recursive: true });
let failures = 0;
function check(ok, what) {
  console.log(`${ok ? 'ok' : 'FAILED'}: ${what}`);
  if (!ok) failures++;
}

function freePort() {
  return new Promise((resolve) => {
    const server = net.createServer().listen(0, '127.0.0.1', () => {
      const { port } = server.address();
      server.close(() => resolve(port));
    });
  });
}

async function until(what, predicate, timeoutMs) {
  const t0 = Date.now();
  for (;;) {
    const value = await predicate();
    if (value) return value;
    if (Date.now() - t0 > timeoutMs) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 50));
  }
}

// toiled on the small simulated rig, its camera slowed to a frame per 20 ms so that a scan
// lasts long enough to be stopped.
const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'toile-web-'));
const rig = fs.readFileSync(path.join(source, 'tests/sim/data/small-rig.yaml'), 'utf8')
    .replace('  samples_per_pixel: 4\n', '  samples_per_pixel: 1\n  frame_interval_ms: 20\n');
fs.writeFileSync(path.join(dir, 'rig.yaml'), rig);
const port = await freePort();
fs.writeFileSync(path.join(dir, 'toiled.yaml'), [
  'devices:',
  '  camera: {driver: sim, rig: rig.yaml, serial: WEB}',
  '  projector: {driver: sim, rig: rig.yaml}',
  '  arm: {driver: sim, rig: rig.yaml}',
  'scan:',
  '  geometry_exposures_us: [4000]',
  '  reflectance_exposures_us: [5000]',
  '  phase_steps: 4',
  '  rings: [{elevation_deg: 25, count: 8}, {elevation_deg: 50, count: 6}]',
  'storage: {margin_mb: 1}',
  'processing: {after_scan: false}',
  `api: {port: ${port}, web_root: ${JSON.stringify(path.join(source, 'daemon/web'))}}`,
  '',
].join('\n'));
const storage = path.join(dir, 'sessions');
const daemon = spawn(toiled, ['--config', path.join(dir, 'toiled.yaml'), '--storage', storage],
                     { stdio: ['ignore', 'inherit', 'inherit'] });
const base = `http://127.0.0.1:${port}`;
let browser;
try {
  await until('toiled', async () => (await fetch(`${base}/api/v1/health`).catch(() => null))?.ok,
              20000);
  const token = fs.readFileSync(path.join(storage, 'api-token'), 'utf8').trim();
  const withToken = (p) => fetch(`${base}${p}`, { headers: { Authorization: `Bearer ${token}` } })
                               .then((r) => r.json());

  browser = await chromium.launch({
    executablePath: '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = await browser.newPage({ viewport: { width: 1000, height: 900 } });
  page.on('pageerror', (e) => check(false, `no script error on the page (${e.message})`));
  await page.goto(`${base}/`);
  await page.waitForSelector('#sign-in:not([hidden])', { timeout: 10000 });
  await page.screenshot({ path: path.join(out, '01-sign-in.png') });
  check(await page.isVisible('#estop'), 'the emergency stop is on screen before signing in');

  // Without the cookie nothing starts or stops.
  const refused = await page.evaluate(async () => {
    const scan = await fetch('/api/v1/scans', { method: 'POST', body: '{}' });
    const stop = await fetch('/api/v1/estop', { method: 'POST' });
    return [scan.status, stop.status];
  });
  check(refused[0] === 401 && refused[1] === 401,
        `without the cookie a scan and a stop are refused (${refused})`);
  await page.click('#estop');
  await page.waitForSelector('#estop-report:has-text("401")', { timeout: 5000 });
  check((await withToken('/api/v1/sessions')).length === 0, 'nothing was started');

  await page.fill('#token', 'not-the-token');
  await page.click('#sign-in-form button');
  await page.waitForSelector('#sign-in-error:has-text("refused")', { timeout: 5000 });
  await page.fill('#token', token);
  await page.click('#sign-in-form button');
  await page.waitForSelector('#console:not([hidden])', { timeout: 10000 });
  const cookies = await page.context().cookies();
  const session = cookies.find((c) => c.name === 'toile_session');
  check(session && session.httpOnly && session.sameSite === 'Strict',
        'signed in with an HttpOnly, SameSite=Strict cookie');
  await page.screenshot({ path: path.join(out, '02-signed-in.png') });

  // A scan from the page, its progress to 100 %.
  await page.selectOption('#plan', 'standard');
  await page.fill('#session-id', 'from-the-page');
  await page.click('#start');
  await page.waitForSelector('#percent:has-text("100 %")', { timeout: 180000 });
  await until('the session to end', async () =>
      (await withToken('/api/v1/sessions/from-the-page')).state === 'success', 30000);
  check(true, 'the scan started from the page reached 100 % and succeeded');
  await page.waitForSelector('#sessions td:has-text("from-the-page")', { timeout: 10000 });
  await page.screenshot({ path: path.join(out, '03-scan-done.png') });

  // The emergency stop during a scan.
  await page.fill('#session-id', 'stopped');
  await page.click('#start');
  await until('frames of the second scan', async () =>
      ((await withToken('/api/v1/status')).progress || {}).done > 5, 60000);
  const t0 = Date.now();
  await page.click('#estop');
  await page.waitForSelector('#estop-report:has-text("stopped")', { timeout: 5000 });
  const ms = Date.now() - t0;
  const text = await page.textContent('#estop-report');
  check(ms < 1000, `the emergency stop answered on the page in ${ms} ms`);
  check(/halted/.test(text) && /lamp off/.test(text), `the arm halted and the lamp off (${text})`);
  await until('the stopped scan to end', async () =>
      ['abort', 'fail'].includes((await withToken('/api/v1/sessions/stopped')).state), 30000);
  check(true, 'the stopped scan ended');
  await page.screenshot({ path: path.join(out, '04-emergency-stop.png') });

  await page.click('#sign-out');
  await page.waitForSelector('#sign-in:not([hidden])', { timeout: 10000 });
  check(true, 'signed out');
} catch (error) {
  check(false, error.message);
} finally {
  if (browser) await browser.close();
  daemon.kill('SIGTERM');
  await new Promise((r) => daemon.once('exit', r));
  fs.rmSync(dir, { recursive: true, force: true });
}
console.log(failures ? `${failures} check(s) failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
