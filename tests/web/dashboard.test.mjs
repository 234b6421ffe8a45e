// The operator's dashboard in headless Chromium (Debian's, driven by playwright-core) against a
// live toiled on loopback with the small simulated rig: a page without the cookie can neither
// start nor stop anything; signed in, a scan is started from the page and its progress reaches
// 100 %; the emergency-stop button stops a running scan within 1 s, the arm halted and the lamp
// off; on a rig that is not simulated (a recorded calibration, replayed) a calibration plan's
// prompts are answered from the page and the plan completes. Screenshots of each step go to OUT.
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

// toiled on the small simulated rig (or replaying a recording), its camera slowed to a frame per
// 20 ms so that a scan lasts long enough to be stopped.
const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'toile-web-'));
const rig = fs.readFileSync(path.join(source, 'tests/sim/data/small-rig.yaml'), 'utf8')
    .replace('  samples_per_pixel: 4\n', '  samples_per_pixel: 1\n  frame_interval_ms: 20\n');
fs.writeFileSync(path.join(dir, 'rig.yaml'), rig);
const simulated = (device) => `{driver: sim, rig: rig.yaml${device === 'camera' ? ', serial: WEB' : ''}}`;
const daemons = [];

async function launch(name, device) {
  const port = await freePort();
  const config = path.join(dir, `${name}.yaml`);
  fs.writeFileSync(config, [
    'devices:',
    ...['camera', 'projector', 'arm'].map((d) => `  ${d}: ${device(d)}`),
    'scan:',
    '  geometry_exposures_us: [4000]',
    '  reflectance_exposures_us: [5000]',
    '  phase_steps: 4',
    '  rings: [{elevation_deg: 25, count: 8}, {elevation_deg: 50, count: 6}]',
    'plans:',
    '  calibration: {poses: 3, board: {type: charuco, squares_x: 5, squares_y: 4, square_mm: 4, ' +
        'marker_mm: 3}}',
    'storage: {margin_mb: 1}',
    'processing: {after_scan: false}',
    `api: {port: ${port}, web_root: ${JSON.stringify(path.join(source, 'daemon/web'))}}`,
    '',
  ].join('\n'));
  const storage = path.join(dir, name);
  const process_ = spawn(toiled, ['--config', config, '--storage', storage],
                         { stdio: ['ignore', 'inherit', 'inherit'] });
  const exited = new Promise((r) => process_.once('exit', r));
  daemons.push({ process_, exited });
  const base = `http://127.0.0.1:${port}`;
  await until(`toiled ${name}`,
              async () => (await fetch(`${base}/api/v1/health`).catch(() => null))?.ok, 20000);
  const token = fs.readFileSync(path.join(storage, 'api-token'), 'utf8').trim();
  const call = (method, p, body) =>
      fetch(`${base}${p}`, { method, headers: { Authorization: `Bearer ${token}` },
                             body: body && JSON.stringify(body) }).then((r) => r.json());
  const stop = async () => {
    process_.kill('SIGTERM');
    await exited;
  };
  return { base, token, storage, get: (p) => call('GET', p), post: (p, b) => call('POST', p, b), stop };
}

let browser;
try {
  const rigd = await launch('sim', simulated);
  const { base, token } = rigd;
  const withToken = rigd.get;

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

  // A calibration plan's prompts answered from the page, on a rig that is not simulated: the
  // board poses of a recorded calibration, replayed (the simulator would place its own board).
  const recorder = await launch('recorded', simulated);
  await recorder.post('/api/v1/scans', { plan: 'calibration', session: 'cal' });
  await until('the recorded calibration', async () =>
      (await recorder.get('/api/v1/sessions/cal')).state === 'success', 120000);
  await recorder.stop();
  const replay = path.join(recorder.storage, 'cal');
  const replayed = await launch('replayed', () => `{driver: replay, session: ${JSON.stringify(replay)}}`);
  await page.goto(`${replayed.base}/`);
  await page.waitForSelector('#sign-in:not([hidden])', { timeout: 10000 });
  await page.fill('#token', replayed.token);
  await page.click('#sign-in-form button');
  await page.waitForSelector('#console:not([hidden])', { timeout: 10000 });
  await page.selectOption('#plan', 'calibration');
  await page.fill('#session-id', 'answered');
  await page.click('#start');
  const prompts = [];
  for (let pose = 0; pose < 3; ++pose) {
    await page.waitForSelector(`#prompt-text:has-text("pose ${pose + 1} of 3")`, { timeout: 60000 });
    prompts.push(await page.textContent('#prompt-text'));
    if (pose === 1) await page.screenshot({ path: path.join(out, '05-operator-prompt.png') });
    await page.click('#continue');
  }
  await until('the answered calibration', async () =>
      (await replayed.get('/api/v1/sessions/answered')).state === 'success', 120000);
  check(prompts.length === 3, `three prompts answered from the page (${prompts.join(' | ')})`);
  await page.waitForSelector('#scan-step:has-text("success")', { timeout: 10000 });
  await page.screenshot({ path: path.join(out, '06-calibration-done.png') });
} catch (error) {
  check(false, error.message);
} finally {
  if (browser) await browser.close();
  for (const d of daemons) d.process_.kill('SIGTERM');
  await Promise.all(daemons.map((d) => d.exited));
  fs.rmSync(dir, { recursive: true, force: true });
}
console.log(failures ? `${failures} check(s) failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
