// The operator's dashboard: toiled's control API from a page (docs/api.md). It signs in with the
// token once (the session cookie, HttpOnly, then carries every request and the event stream),
// follows the rig through the event stream and refreshes the lists on each change.
const $ = (id) => document.getElementById(id);
let current = null;  // the session scanning, as /status says
let waiting = null;  // the placement the plan waits for

// A request to the API; the answer's JSON, or an Error with the API's message.
async function api(method, path, body) {
  const init = { method, headers: {}, credentials: 'same-origin' };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const json = await res.json().catch(() => ({}));
  if (!res.ok) {
    const error = new Error(json.error ? json.error.message : `${res.status} ${res.statusText}`);
    error.status = res.status;
    throw error;
  }
  return json;
}

function cells(row, values) {
  const tr = document.createElement('tr');
  for (const v of values) {
    const td = document.createElement('td');
    td.textContent = v === undefined || v === null ? '' : String(v);
    tr.appendChild(td);
  }
  row.appendChild(tr);
}

function showScan(state) {
  current = state.session || null;
  $('daemon-state').textContent = current ? `${state.state}: ${current}` : state.state;
  $('scan').hidden = !current && !$('scan-session').textContent;  // the last scan stays shown
  if (current) {
    const p = state.progress || {};
    showProgress(current, p.done || 0, p.total || 0, p.step || '');
  }
  showPrompt(state.operator || null);
}

function showProgress(session, done, total, step) {
  $('scan-session').textContent = session;
  $('scan-step').textContent = step;
  $('progress').max = Math.max(total, 1);
  $('progress').value = done;
  $('percent').textContent = total ? `${Math.floor((100 * done) / total)} %` : '0 %';
}

function showPrompt(placement) {
  waiting = placement && placement.state === 'waiting' ? placement : null;
  $('prompt').hidden = !waiting;
  if (waiting) $('prompt-text').textContent = waiting.prompt;
}

async function refreshLists() {
  const [sessions, jobs, devices] = await Promise.all(
      [api('GET', '/api/v1/sessions'), api('GET', '/api/v1/jobs'), api('GET', '/api/v1/devices')]);
  const s = $('sessions').tBodies[0];
  s.replaceChildren();
  for (const x of sessions)
    cells(s, [x.id, x.state, x.plan, x.events, x.products ? 'processed' : '']);
  const j = $('jobs').tBodies[0];
  j.replaceChildren();
  for (const x of jobs)
    cells(j, [x.id, x.name, x.state, x.stage ? `${x.stage} (${x.stage_index}/${x.stages})` : '',
              x.total ? `${Math.round((100 * x.done) / x.total)} %` : '']);
  const d = $('devices').tBodies[0];
  d.replaceChildren();
  for (const [name, device] of Object.entries(devices)) cells(d, [name, device.driver]);
}

async function refresh() {
  showScan(await api('GET', '/api/v1/status'));
  await refreshLists();
}

// The event stream: progress at every frame, the lists at every change of a session or job.
function follow() {
  const events = new EventSource('/api/v1/events');
  events.addEventListener('step', (e) => {
    const step = JSON.parse(e.data);
    $('scan').hidden = false;
    showProgress(step.session, step.done, step.total, step.step);
  });
  events.addEventListener('operator', (e) => showPrompt(JSON.parse(e.data)));
  events.addEventListener('session', (e) => {
    const s = JSON.parse(e.data);
    if (s.state !== 'scanning' && s.state !== 'paused' && s.session === $('scan-session').textContent)
      $('scan-step').textContent = s.reason ? `${s.state}: ${s.reason}` : s.state;
    refresh().catch(report);
  });
  events.addEventListener('job', () => refreshLists().catch(report));
}

function report(error) {
  if (error.status === 401) return signedOut();
  $('scan-error').textContent = error.message;
}

function signedOut() {
  $('console').hidden = true;
  $('sign-in').hidden = false;
  $('daemon-state').textContent = 'signed out';
}

async function start() {
  try {
    await refresh();
  } catch (error) {
    if (error.status === 401) return signedOut();
    throw error;
  }
  $('sign-in').hidden = true;
  $('console').hidden = false;
  follow();
}

$('sign-in-form').addEventListener('submit', async (e) => {
  e.preventDefault();
  const res = await fetch('/api/v1/sign-in', {
    method: 'POST',
    credentials: 'same-origin',
    headers: { Authorization: `Bearer ${$('token').value.trim()}` },
  });
  $('token').value = '';
  if (!res.ok) {
    $('sign-in-error').textContent = 'the token was refused';
    return;
  }
  $('sign-in-error').textContent = '';
  $('estop-report').hidden = true;
  start();
});

$('scan-form').addEventListener('submit', async (e) => {
  e.preventDefault();
  $('scan-error').textContent = '';
  const body = { plan: $('plan').value };
  if ($('session-id').value.trim()) body.session = $('session-id').value.trim();
  try {
    const started = await api('POST', '/api/v1/scans', body);
    showProgress(started.session, 0, 0, 'starting');
    $('scan').hidden = false;
  } catch (error) {
    report(error);
  }
});

for (const action of ['pause', 'resume', 'abort']) {
  $(action).addEventListener('click', () => {
    if (current) api('POST', `/api/v1/sessions/${encodeURIComponent(current)}/${action}`).catch(report);
  });
}

$('continue').addEventListener('click', () => {
  if (!current || !waiting) return;
  api('POST', `/api/v1/sessions/${encodeURIComponent(current)}/continue`,
      { kind: waiting.kind, index: waiting.index }).catch(report);
});

$('estop').addEventListener('click', async () => {
  const out = $('estop-report');
  out.hidden = false;
  out.textContent = 'emergency stop…';
  try {
    const r = await fetch('/api/v1/estop', { method: 'POST', credentials: 'same-origin' });
    const body = await r.json().catch(() => ({}));
    const did = Object.entries(body.devices || {}).map(([d, s]) => `${d}: ${s.did}`).join('; ');
    out.textContent = r.ok ? `stopped${body.scan_aborted ? ', the scan aborted' : ''}. ${did}`
                           : `emergency stop: ${r.status} ${body.error ? body.error.message : did}`;
  } catch (error) {
    out.textContent = `emergency stop: ${error.message}`;
  }
});

$('sign-out').addEventListener('click', async () => {
  await fetch('/api/v1/sign-out', { method: 'POST', credentials: 'same-origin' });
  location.reload();
});

start().catch(report);
