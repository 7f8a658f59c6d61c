// End-to-end test of the gncvt dashboard in real headless Chromium (Debian's /usr/bin/chromium),
// driven by playwright-core. Usage: node tests/e2e/dashboard.mjs http://127.0.0.1:PORT
// Env: CHROMIUM (browser binary, default /usr/bin/chromium), E2E_SCREENSHOT_DIR (default
// target/e2e-screenshots). Exits 0 when every check passes, 1 otherwise.
import { mkdirSync, mkdtempSync, rmSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { chromium } from 'playwright-core';

const base = (process.argv[2] || 'http://127.0.0.1:8080').replace(/\/$/, '');
const baseUrl = new URL(base);
const shots = resolve(process.env.E2E_SCREENSHOT_DIR || 'target/e2e-screenshots');
const exe = process.env.CHROMIUM || '/usr/bin/chromium';
mkdirSync(shots, { recursive: true });

const started = Date.now();
let passed = 0; let failed = 0;
const problems = [];
function check(name, ok, detail = '') {
  if (ok) { passed += 1; console.log(`ok   ${name}`); } else { failed += 1; console.log(`FAIL ${name} ${detail}`); }
}
const elapsed = () => `${((Date.now() - started) / 1000).toFixed(1)} s`;

const userDataDir = mkdtempSync(join(tmpdir(), 'gncvt-e2e-'));
// A fresh --user-data-dir (playwright passes it for a persistent context).
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: exe,
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'],
  viewport: { width: 1280, height: 900 },
  acceptDownloads: true,
});
const page = context.pages()[0] || await context.newPage();

// Every console error, page error, failed request and request to another host fails the test.
// Chromium logs every 4xx response as a console error; only the deliberate bad inputs below
// may cause one, and only a 422 naming the API.
let expect422 = false;
// While set, requests to the batch jobs may fail (the "server gone" check aborts them).
let expectBatchDown = false;
page.on('console', (m) => {
  if (m.type() !== 'error') return;
  const api = (m.location()?.url || '').startsWith(`${base}/api/v1/`);
  if (expect422 && api && m.text().includes('status of 422')) return;
  if (expectBatchDown && m.text().includes('net::ERR_')) return;
  problems.push(`console error: ${m.text()} at ${m.location()?.url}`);
});
page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
page.on('requestfailed', (r) => { if (!r.url().startsWith('blob:') && !(expectBatchDown && r.url().startsWith(`${base}/api/v1/batches/`))) problems.push(`request failed: ${r.url()} ${r.failure()?.errorText}`); });
page.on('request', (r) => {
  const u = new URL(r.url());
  if (['blob:', 'data:'].includes(u.protocol)) return;
  if (u.host !== baseUrl.host) problems.push(`request to another host: ${r.url()}`);
});
page.on('websocket', (ws) => { const u = new URL(ws.url()); if (u.host !== baseUrl.host) problems.push(`websocket to another host: ${ws.url()}`); });
// Anything leaving for another host is refused outright too.
await context.route((url) => url.host !== baseUrl.host && !['blob:', 'data:'].includes(url.protocol), (route) => route.abort());

const tid = (id) => page.getByTestId(id);
// Whether each element (by data-testid) lies wholly inside the viewport, and on top there
// (not under another element): [{id, ok, box}].
const inView = (ids) => page.evaluate((list) => list.map((id) => {
  const el = document.querySelector(`[data-testid="${id}"]`);
  if (!el) return { id, ok: false, box: 'missing' };
  const r = el.getBoundingClientRect();
  const onTop = el.contains(document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2));
  const ok = r.width > 0 && r.top >= 0 && r.left >= 0 && r.bottom <= innerHeight && r.right <= innerWidth && onTop;
  return { id, ok, box: [r.top, r.bottom, r.left, r.right].map(Math.round) };
}), ids);
const allIn = (rows) => rows.every((r) => r.ok);
const RUN_BAR = ['run-rest', 'run-live', 'live-pause', 'live-stop', 'run-compare', 'pace', 'status'];
const debug = (expr) => page.evaluate(expr);

async function restRunError(request) {
  const res = await fetch(`${base}/api/v1/simulations`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(request) });
  return res.ok ? null : (await res.json()).error;
}

async function restRun(request) {
  const res = await fetch(`${base}/api/v1/simulations`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(request) });
  if (!res.ok) throw new Error(`REST ${res.status}: ${await res.text()}`);
  return res.json();
}

// Non-transparent pixels on each named plot's canvas (sampled every 4th pixel).
function inkOf(names) {
  return page.evaluate((ns) => ns.map((p) => {
    const c = document.querySelector(`[data-testid="plot-${p}"] canvas`);
    if (!c) return 0;
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let ink = 0; for (let i = 3; i < d.length; i += 16) if (d[i] > 0) ink += 1;
    return ink;
  }), names);
}

// The summary panel's figures by key (an empty data-value is a null figure).
function shownSummary() {
  return page.locator('[data-testid="summary"] .fig[data-key]').evaluateAll((els) => Object.fromEntries(els.map((e) => [e.dataset.key, e.dataset.value === '' ? null : +e.dataset.value])));
}
const figText = (key) => page.locator(`[data-testid="summary"] [data-key="${key}"] dd`).textContent();
const waitStatus = (text, scenario, timeout = 15000) => page.waitForFunction(([t, sc]) => document.querySelector('[data-testid="status"]').textContent.includes(t)
  && (sc == null || window.gncvtDebug.lastRequest()?.scenario === sc), [text, scenario], { timeout });

function sameSummary(a, b, rel = 1e-9) {
  const bad = [];
  for (const k of Object.keys(b)) {
    const x = a?.[k]; const y = b[k];
    if (typeof y === 'number' ? !(Math.abs(x - y) <= rel * Math.max(1, Math.abs(y))) : x !== y) bad.push(`${k}: ${x} vs ${y}`);
  }
  if (Object.keys(a || {}).length !== Object.keys(b).length) bad.push('different keys');
  return bad;
}

try {
  // ------------------------------------------------------------ load
  await page.goto(`${base}/`);
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]')?.textContent.includes('ready'), null, { timeout: 10000 });
  const testids = ['scenario-select', 'run-rest', 'run-live', 'live-stop', 'pace', 'status', 'summary', 'plot-speeds', 'plot-torques',
    'plot-accel', 'plot-ratio', 'plot-powers', 'plot-slip', 'fit-upload', 'fit-use-default', 'fit-run', 'fit-table', 'plot-traction',
    'fit-simulate', 'download-csv', 'mode-band', 'plot-fuel', 'live-engine-auto', 'custom-modes',
    'cycle-select', 'driveline-select', 'run-compare', 'compare-table', 'plot-compare'];
  const missing = [];
  for (const id of testids) if ((await page.locator(`[data-testid="${id}"]`).count()) === 0) missing.push(id);
  check('every CONTRACT.md data-testid is present', missing.length === 0, missing.join(', '));
  const defaults0 = await (await fetch(`${base}/api/v1/defaults`)).json();

  // ------------------------------------------------------------ Low-only default scenario (paper_fig8): tc_cvt and Compare are off, said why
  const lowOnlyAtLoad = await page.evaluate(() => ({
    compareDisabled: document.querySelector('[data-testid="run-compare"]').disabled,
    compareTitle: document.querySelector('[data-testid="run-compare"]').title,
    tcDisabled: document.querySelector('[data-testid="driveline-select"] option[value="tc_cvt"]').disabled,
    tcText: document.querySelector('[data-testid="driveline-select"] option[value="tc_cvt"]').textContent,
  }));
  const lowNote = await tid('lowonly-note').textContent();
  check('paper_fig8 (low_only) at load: Compare and the tc_cvt option are disabled, with a visible reason',
    lowOnlyAtLoad.compareDisabled && lowOnlyAtLoad.tcDisabled && /Low mode only/.test(lowOnlyAtLoad.compareTitle) && /Low mode only/.test(lowOnlyAtLoad.tcText)
    && await tid('lowonly-note').isVisible() && lowNote.includes('paper_fig8') && lowNote.includes('Low mode only') && lowNote.includes('Compare'), JSON.stringify(lowOnlyAtLoad) + lowNote);

  // ------------------------------------------------------------ the run bar stays in view (audit #5)
  await page.setViewportSize({ width: 1280, height: 800 });
  await page.waitForTimeout(200);
  const barTop = await inView(RUN_BAR);
  await page.evaluate(() => window.scrollTo(0, document.documentElement.scrollHeight));
  await page.waitForTimeout(200);
  const barBottom = await inView(RUN_BAR);
  const scrolled = await page.evaluate(() => scrollY);
  check('1280×800: Run, Live, Pause, Stop, Compare, Pace and the status are in view at load and scrolled to the bottom', allIn(barTop) && allIn(barBottom) && scrolled > 300,
    JSON.stringify([barTop.filter((r) => !r.ok), barBottom.filter((r) => !r.ok), scrolled]));
  await page.setViewportSize({ width: 390, height: 844 });
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.waitForTimeout(200);
  const narrowTop = await inView(RUN_BAR);
  await page.evaluate(() => window.scrollTo(0, 1500));
  await page.waitForTimeout(200);
  const narrowMid = await inView(RUN_BAR);
  const narrowBar = await tid('run-bar').evaluate((e) => e.getBoundingClientRect().height);
  check('390×844: the run bar is in view at the top and 1500 px down, and stays compact (≤ 130 px)', allIn(narrowTop) && allIn(narrowMid) && narrowBar <= 130,
    JSON.stringify([narrowTop.filter((r) => !r.ok), narrowMid.filter((r) => !r.ok), narrowBar]));
  await page.setViewportSize({ width: 1280, height: 900 });
  await page.evaluate(() => window.scrollTo(0, 0));
  // The pickers' options fit their closed box (340 px column): no text cut off (audit #8).
  const cutOff = await page.evaluate(() => {
    const ctx = document.createElement('canvas').getContext('2d');
    return ['scenario-select', 'cycle-select', 'driveline-select'].flatMap((id) => {
      const sel = document.querySelector(`[data-testid="${id}"]`);
      const cs = getComputedStyle(sel);
      ctx.font = `${cs.fontWeight} ${cs.fontSize} ${cs.fontFamily}`;
      // The arrow takes about 20 px of the box.
      const room = sel.clientWidth - parseFloat(cs.paddingLeft) - parseFloat(cs.paddingRight) - 20;
      return [...sel.options].filter((o) => !o.disabled).map((o) => [id, o.text, Math.round(ctx.measureText(o.text).width), Math.round(room)]).filter(([, , w, r]) => w > r);
    });
  });
  const cycleOpts = await tid('cycle-select').locator('option').count();
  check('the scenario, cycle and driveline pickers show every option\'s text whole', cutOff.length === 0 && cycleOpts === 6, JSON.stringify(cutOff));

  // ------------------------------------------------------------ keyboard and names (ARIA tabs, slider labels)
  await tid('tab-sim').focus();
  const tabWalk = [];
  for (const key of ['ArrowRight', 'ArrowRight', 'ArrowRight', 'ArrowLeft', 'End', 'Home']) {
    await page.keyboard.press(key);
    tabWalk.push(await page.evaluate(() => {
      const a = document.activeElement;
      const panel = document.getElementById(a.getAttribute('aria-controls'));
      return `${a.id}:${a.getAttribute('aria-selected')}:${panel && !panel.hidden}`;
    }));
  }
  check('the arrow keys, Home and End reach and select every tab (Batch too)', tabWalk.join(' ') === 'tab-fit:true:true tab-batch:true:true tab-sim:true:true tab-batch:true:true tab-batch:true:true tab-sim:true:true', tabWalk.join(' '));
  const sliderNames = await page.evaluate(() => ['live-engine', 'live-demand', 'live-brake', 'live-slip'].map((id) => {
    const el = document.getElementById(id);
    return el.labels.length === 1 ? el.labels[0].textContent.trim() : '';
  }));
  check('each live slider has a label of its own', sliderNames.every((n) => n.length > 3), sliderNames.join(' | '));

  // ------------------------------------------------------------ typed numbers are checked here, never altered or dropped
  let simPosts = 0;
  const countPosts = (r) => { if (r.method() === 'POST' && /\/api\/v1\/(simulations|comparisons)/.test(r.url())) simPosts += 1; };
  page.on('request', countPosts);
  const badField = async (testid, text, runId, field, label) => {
    await tid(testid).fill(text);
    const before = simPosts;
    await tid(runId).click();
    await page.waitForTimeout(150);
    const slot = await page.locator(`[data-error-for="${field}"]`).textContent();
    const st = await tid('status').textContent();
    const invalid = await tid(testid).getAttribute('aria-invalid');
    const value = await tid(testid).inputValue();
    return { ok: simPosts === before && invalid === 'true' && slot.includes(label) && slot.includes(text) && st.startsWith('error') && value === text, slot, st };
  };
  const comma = await badField('param-vehicle.wheel_radius_m', '0,31', 'run-rest', 'parameters.vehicle.wheel_radius_m', 'Wheel radius');
  check('"0,31" in Wheel radius: not sent, marked invalid, a message names the field', comma.ok, `${comma.slot} | ${comma.st}`);
  await tid('param-vehicle.wheel_radius_m').fill(String(defaults0.parameters.vehicle.wheel_radius_m));
  const half = await badField('param-vehicle.mass_kg', '1e', 'run-rest', 'parameters.vehicle.mass_kg', 'Vehicle mass');
  check('"1e" in Vehicle mass: not sent (no silent default), marked invalid, named', half.ok, `${half.slot} | ${half.st}`);
  await tid('param-vehicle.mass_kg').fill('1500');
  let sockets = 0;
  const countWs = () => { sockets += 1; };
  page.on('websocket', countWs);
  const huge = await badField('pace', '1e400', 'run-live', 'pace', 'Pace');
  const big = await badField('pace', '1e9', 'run-live', 'pace', 'Pace');
  check('Pace 1e400 and 1e9 are both refused beside the field, no live run opened', huge.ok && big.ok && sockets === 0, `${huge.slot} | ${big.slot} | ${sockets}`);
  page.off('websocket', countWs);
  await tid('pace').fill('1');
  await tid('run-rest').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('done: REST'), null, { timeout: 10000 });
  check('after the fix the field is no longer marked and the run goes', (await tid('param-vehicle.mass_kg').getAttribute('aria-invalid')) === null && simPosts === 1, String(simPosts));
  // Enter in a field runs.
  const postsBefore = simPosts;
  await tid('param-vehicle.final_drive_ratio').press('Enter');
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('done: REST'), null, { timeout: 10000 });
  check('Enter in a parameter field runs', simPosts === postsBefore + 1, String(simPosts - postsBefore));
  page.off('request', countPosts);

  // ------------------------------------------------------------ validation message beside the field
  expect422 = true;
  await tid('param-vehicle.mass_kg').fill('-5');
  await tid('run-rest').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.startsWith('error'), null, { timeout: 10000 });
  const massErr = await page.locator('[data-error-for="parameters.vehicle.mass_kg"]').textContent();
  check('server validation message shown beside the mass field', /> 0/.test(massErr), massErr);
  check('the field is marked invalid', (await tid('param-vehicle.mass_kg').getAttribute('aria-invalid')) === 'true');
  const massOnce = await page.evaluate((m) => document.body.innerText.split(m).length - 1, massErr);
  check('the refusal is shown once (beside the field), the driveline picker not marked', massOnce === 1
    && (await tid('driveline-select').getAttribute('aria-invalid')) === null && await tid('sim-errors').isHidden(), String(massOnce));
  const refusedCaption = await tid('run-caption').textContent();
  check('a refused run leaves the previous result marked as the previous run', refusedCaption.startsWith('Previous run shown: paper_fig8')
    && refusedCaption.includes('refused') && await page.locator('#sim-plots.stale').count() === 1, refusedCaption);
  await page.screenshot({ path: join(shots, '01-validation-1280.png'), fullPage: false });
  await tid('param-vehicle.mass_kg').fill('1500');
  expect422 = false;

  // ------------------------------------------------------------ live run of paper_fig8 to done
  await tid('scenario-select').selectOption('paper_fig8');
  await tid('pace').fill('15');
  // At 1280×800, scrolled to the bottom (the sliders' end): pressing Live keeps the run bar and
  // its progress bar in view (audit #5).
  await page.setViewportSize({ width: 1280, height: 800 });
  await page.evaluate(() => window.scrollTo(0, document.documentElement.scrollHeight));
  await page.waitForTimeout(150);
  const yBefore = await page.evaluate(() => scrollY);
  await tid('run-live').click();
  const midProgress = await page.waitForFunction(() => {
    const p = document.querySelector('[data-testid="run-progress"]');
    const v = p && !p.hidden ? Number(p.getAttribute('aria-valuenow')) : NaN;
    return v > 0 && v < 100 && !document.querySelector('[data-testid="status"]').textContent.includes('done')
      ? { v, role: p.getAttribute('role'), text: p.getAttribute('aria-valuetext'), max: p.getAttribute('aria-valuemax') } : null;
  }, null, { timeout: 10000, polling: 20 }).then((h) => h.jsonValue(), () => null);
  const liveView = await inView(['run-progress', 'status', 'live-stop', 'live-pause']);
  const yAfter = await page.evaluate(() => scrollY);
  check('Live: a progress bar (role=progressbar, aria-valuenow in %) moves while the run goes, in view with Stop and the status',
    midProgress?.role === 'progressbar' && midProgress.max === '100' && / of 15 s/.test(midProgress.text) && allIn(liveView) && Math.abs(yAfter - yBefore) < 100,
    JSON.stringify([midProgress, liveView.filter((r) => !r.ok), yBefore, yAfter]));
  // The first frames (all at rest, brake on): the acceleration axis is no 0–100 m/s².
  const earlyAccel = await debug(() => { const sc = window.gncvtDebug.uplot('accel').scales.y; return [sc.min, sc.max]; });
  // It draws while the frames arrive.
  await page.waitForFunction(() => {
    const n = window.gncvtDebug.column('time_s')?.length ?? 0;
    return n > 20 && !document.querySelector('[data-testid="status"]').textContent.includes('done');
  }, null, { timeout: 10000 });
  const midLengths = await debug(() => window.gncvtDebug.plots().torques['T_out']);
  check('the live run draws before it is done', midLengths > 0 && midLengths < 1501, String(midLengths));
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('done'), null, { timeout: 20000 });
  const status = await tid('status').textContent();
  check('live paper_fig8 run reaches done', status.includes('done') && !status.includes('stopped'), status);
  const endProgress = await tid('run-progress').getAttribute('aria-valuenow');
  check('the progress bar ends at 100 %, and the first frames did not stretch the acceleration axis to 0–100', endProgress === '100' && earlyAccel[1] < 20,
    `${endProgress} ${earlyAccel}`);
  await page.setViewportSize({ width: 1280, height: 900 });
  const liveCaption = await tid('run-caption').textContent();
  check('the caption names the run on screen (paper_fig8, GN-CVT, live)', /^Shown: paper_fig8 on the GN-CVT/.test(liveCaption) && liveCaption.includes('live run')
    && await page.locator('#sim-plots.stale').count() === 0, liveCaption);

  const lengths = await debug(() => window.gncvtDebug.plots());
  const empty = [];
  for (const [plot, series] of Object.entries(lengths)) for (const [s, n] of Object.entries(series)) if (!(n >= 1500)) empty.push(`${plot}/${s}=${n}`);
  check('every plot series has drawn the whole run (1501 samples)', empty.length === 0 && Object.keys(lengths).length === 7, empty.join(' '));
  const canvases = await inkOf(['speeds', 'slip', 'torques', 'accel', 'ratio', 'powers', 'fuel']);
  check('every plot canvas has ink on it', canvases.every((n) => n > 500), canvases.join(','));

  const request = await debug(() => window.gncvtDebug.lastRequest());
  const rest = await restRun(request);
  const liveSummary = await debug(() => window.gncvtDebug.summary());
  // The live run integrates in paced chunks, so it agrees with the one-shot REST run to the
  // solver tolerance (rtol 1e-6), not bit for bit.
  const diff = sameSummary(liveSummary, rest.summary, 1e-4);
  check('live summary matches the REST result for the same request (rel 1e-4)', diff.length === 0, diff.join('; '));
  const shownAll = await shownSummary();
  const shownDiff = sameSummary(Object.fromEntries(Object.keys(rest.summary).map((k) => [k, shownAll[k]])), rest.summary, 1e-4);
  check('summary panel shows the REST figures', shownDiff.length === 0, shownDiff.join('; '));
  const summaryText = await tid('summary').textContent();
  check('summary shows the energy residual', summaryText.includes('energy residual'));
  const groups = await page.locator('[data-testid="summary"] h3').allTextContents();
  check('every summary figure has a label (none falls under "Other")', !groups.includes('Other'), groups.join(' | '));
  const liveT = await debug(() => window.gncvtDebug.column('time_s'));
  check('live samples equal the REST time grid', liveT.length === rest.signals.time_s.length && liveT.every((t, i) => t === rest.signals.time_s[i]));
  await page.screenshot({ path: join(shots, '02-live-done-1280.png'), fullPage: true });

  // ------------------------------------------------------------ JSON download of a live run: the REST document's parameters (audit #10)
  const canon = (v) => JSON.stringify(v, (k, x) => (x && typeof x === 'object' && !Array.isArray(x) ? Object.fromEntries(Object.keys(x).sort().map((q) => [q, x[q]])) : x));
  const liveJson = async () => {
    const [dj] = await Promise.all([page.waitForEvent('download'), tid('download-json').click()]);
    return JSON.parse(readFileSync(await dj.path(), 'utf8'));
  };
  const liveDoc = await liveJson();
  check('the live JSON has the REST result\'s members, its parameters equal to the REST result\'s', ['signals', 'summary', 'diagnostics', 'parameters', 'scenario'].every((k) => k in liveDoc)
    && canon(liveDoc.parameters) === canon(rest.parameters), Object.keys(liveDoc).join());

  // ------------------------------------------------------------ CSV download
  const [dl] = await Promise.all([page.waitForEvent('download'), tid('download-csv').click()]);
  const csv = readFileSync(await dl.path(), 'utf8');
  const header = csv.split('\n')[0].split(',');
  check('CSV download has the signal header and one row per sample', header[0] === 'time_s' && header.includes('torque_out_demand_nm') && csv.trim().split('\n').length === 1502, `${header.slice(0, 3)} ${csv.trim().split('\n').length}`);

  // ------------------------------------------------------------ REST run, unit toggles
  await tid('run-rest').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('done: REST'), null, { timeout: 10000 });
  const restShown = await page.locator('[data-testid="summary"] [data-key="peak_power_engine_w"]').getAttribute('data-value');
  check('REST run summary shown', Math.abs(+restShown - rest.summary.peak_power_engine_w) < 1e-6, restShown);
  await tid('unit-rpm').uncheck();
  const radLabel = await page.locator('[data-testid="plot-speeds"] .u-legend').textContent();
  check('rpm toggle switches the speed display to rad/s', radLabel.includes('rad/s'), radLabel.slice(0, 80));
  await tid('unit-rpm').check();

  // ------------------------------------------------------------ live slider changes the demand
  await tid('pace').fill('4');
  const liveSent = [];
  const onLiveWs = (ws) => ws.on('framesent', (f) => liveSent.push(JSON.parse(String(f.payload))));
  page.on('websocket', onLiveWs);
  await tid('run-live').click();
  const atStart = await page.evaluate(() => ({
    figures: document.querySelectorAll('[data-testid="summary"] .fig[data-key]').length,
    locked: ['run-compare', 'run-rest', 'scenario-select', 'driveline-select', 'param-vehicle.mass_kg', 'cycle-select', 'pace']
      .filter((id) => !document.querySelector(`[data-testid="${id}"]`).matches(':disabled')),
  }));
  check('a new live run clears the previous summary and locks Run, Compare and the inputs', atStart.figures === 0 && atStart.locked.length === 0, JSON.stringify(atStart));
  // The brake slider has the focus from the start (brake on); the run releases the brake at 5 s.
  await tid('live-brake').focus();
  await page.waitForFunction(() => (window.gncvtDebug.column('time_s')?.at(-1) ?? 0) > 6, null, { timeout: 15000 });
  const slider = tid('live-torque-demand');
  check('live sliders are enabled during a live run', await slider.isEnabled());
  // paper_fig8 from 5 s: demand 400 N m, brake off, engine 4500 rpm; the sliders follow it.
  const follow = await page.evaluate(() => Object.fromEntries(['live-engine', 'live-demand', 'live-brake'].map((id) => [id,
    [+document.getElementById(id).value, document.getElementById(`${id}-out`).textContent]])));
  check('the live sliders follow the run\'s setpoints (4500 rpm, 400 N m, brake 0.00)', follow['live-engine'][0] === 4500 && follow['live-engine'][1] === '4500 rpm'
    && follow['live-demand'][0] === 400 && follow['live-demand'][1] === '400 N m' && follow['live-brake'][0] === 0 && follow['live-brake'][1] === '0.00', JSON.stringify(follow));
  // ← on the focused brake slider, now at the run's 0: nothing to send (it was 1.00 when focused).
  await page.keyboard.press('ArrowLeft');
  await page.waitForTimeout(200);
  check('following the run sends nothing, and ← on a focused slider at the run\'s brake 0 sends nothing either', liveSent.filter((m) => m.type === 'set').length === 0
    && await page.evaluate(() => document.activeElement.id) === 'live-brake', JSON.stringify(liveSent.filter((m) => m.type === 'set')));
  // A nudge starts from the run's present value: ↓ on the demand slider sends 390 N m.
  await slider.focus();
  await page.keyboard.press('ArrowDown');
  const reached0 = (nm) => page.waitForFunction((v) => (window.gncvtDebug.column('torque_out_demand_nm') || []).includes(v), nm, { timeout: 10000 })
    .then(() => true, () => false);
  check('↓ on the demand slider sends 390 N m (from the run\'s 400), nothing else', await reached0(390)
    && liveSent.filter((m) => m.type === 'set').every((m) => Object.keys(m).join() === 'type,torque_out_demand_nm' && m.torque_out_demand_nm === 390),
  JSON.stringify(liveSent.filter((m) => m.type === 'set')));
  await slider.fill('250');
  const reached = (nm) => page.waitForFunction((v) => (window.gncvtDebug.column('torque_out_demand_nm') || []).includes(v), nm, { timeout: 10000 })
    .then(() => true, () => false);
  check('moving the demand slider puts 250 N m into the plotted demand', await reached(250));
  // Keyboard: arrow keys move it too.
  await page.keyboard.press('ArrowUp');
  check('the keyboard moves the demand slider (260 N m)', await reached(260));
  const plotted = await page.evaluate(() => {
    const u = document.querySelector('[data-testid="plot-torques"]');
    return u ? window.gncvtDebug.plots().torques['T_out demand'] : 0;
  });
  check('the demand series is plotted', plotted > 0, String(plotted));
  await tid('live-pause').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('paused'));
  await tid('live-pause').click();
  await tid('live-stop').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('done'), null, { timeout: 10000 });
  const stopped = await tid('status').textContent();
  check('stop ends the live run early', stopped.includes('stopped'), stopped);
  page.off('websocket', onLiveWs);
  const userSets = liveSent.filter((m) => m.type === 'set').map((m) => m.torque_out_demand_nm);
  check('every set sent was one the user chose (390, 250, 260 N m)', userSets.every((v) => [390, 250, 260].includes(v)) && liveSent.filter((m) => m.type === 'set').every((m) => Object.keys(m).length === 2),
    JSON.stringify(liveSent.filter((m) => m.type === 'set')));
  check('after the live run the inputs are unlocked', await tid('scenario-select').isEnabled() && await tid('run-rest').isEnabled() && await tid('param-vehicle.mass_kg').isEnabled());
  await page.screenshot({ path: join(shots, '03-live-slider-1280.png'), fullPage: true });

  // ------------------------------------------------------------ High mode: scenarios, mode band, fuel, new summary
  const defaults = await (await fetch(`${base}/api/v1/defaults`)).json();
  const options = await tid('scenario-select').locator('option').evaluateAll((os) => os.map((o) => o.value));
  check('the scenario picker offers every named scenario of GET /defaults, launch_and_stop among them',
    options.includes('launch_and_stop') && Object.keys(defaults.scenarios).every((n) => options.includes(n)) && options.at(-1) === 'custom', options.join(','));
  await tid('scenario-select').selectOption('full_launch');
  await tid('run-rest').click();
  await waitStatus('done: REST', 'full_launch');
  const modeRuns = await tid('mode-band').locator('.run').evaluateAll((els) => els.map((e) => e.dataset.mode));
  check('full_launch: the mode band lists Low, overlap, High', modeRuns.join(',') === 'Low,overlap,High', modeRuns.join(','));
  // The shading itself, on the speed canvas: the commonest colour of a pixel column in the
  // plot area is the Low tint (blue) at 1 s and the High tint (green) at 17.5 s.
  const band = await page.evaluate(() => {
    const u = window.gncvtDebug.uplot('speeds');
    const at = (t) => {
      const x = Math.round(u.valToPos(t, 'x', true));
      const d = u.ctx.getImageData(x, Math.round(u.bbox.top), 1, Math.round(u.bbox.height)).data;
      const count = {};
      for (let i = 0; i < d.length; i += 4) { const k = `${d[i]},${d[i + 1]},${d[i + 2]},${d[i + 3]}`; count[k] = (count[k] || 0) + 1; }
      return Object.entries(count).sort((a, b) => b[1] - a[1])[0][0].split(',').map(Number);
    };
    return { low: at(1), high: at(17.5) };
  });
  check('the speed plot is shaded blue in Low and green in High', band.low[3] > 0 && band.low[2] > band.low[1] && band.high[3] > 0 && band.high[1] > band.high[2],
    JSON.stringify(band));
  const flLengths = await debug(() => window.gncvtDebug.plots());
  check('full_launch: the fuel plot and the clutch torques are drawn (2501 samples)', flLengths.fuel?.['fuel rate'] === 2501
    && flLengths.torques['T_C1 (clutch)'] === 2501 && flLengths.torques['T_C2 (clutch)'] === 2501, JSON.stringify(flLengths.fuel));
  const [fuelInk] = await inkOf(['fuel']);
  const fuelAxes = await debug(() => window.gncvtDebug.uplot('fuel').axes.map((a) => a.label).filter(Boolean));
  check('plot-fuel has ink and both units on its axes (g/s, L/h)', fuelInk > 500 && fuelAxes.includes('g/s') && fuelAxes.includes('L/h'), `${fuelInk} ${fuelAxes}`);
  // Audit #11: the L/h axis has round, even ticks of its own; ω_out has a unit; the ± slip
  // setpoints have swatches that differ.
  const lph = await debug(() => { const u = window.gncvtDebug.uplot('fuel'); const a = u.axes.find((x) => x.label === 'L/h'); return a._values; });
  const lphNum = lph.map(Number);
  const lphStep = lphNum[1] - lphNum[0];
  const niceStep = lphStep > 0 && [1, 2, 5].some((m) => Math.abs(lphStep / 10 ** Math.floor(Math.log10(lphStep)) - m) < 1e-6);
  check('the fuel plot\'s L/h axis has even, round ticks (0, 10, 20, … style)', lph.length >= 3 && niceStep
    && lphNum.every((v, i) => i === 0 || Math.abs(v - lphNum[i - 1] - lphStep) < 1e-9 * Math.max(1, lphStep)) && lphNum.every((v) => Math.abs(v / lphStep - Math.round(v / lphStep)) < 1e-6), lph.join(', '));
  const legend = await page.evaluate(() => {
    const entries = (plot) => Object.fromEntries([...document.querySelectorAll(`[data-testid="plot-${plot}"] .u-legend .u-series`)].map((tr) => {
      const m = tr.querySelector('.u-marker');
      return [tr.querySelector('.u-label')?.textContent ?? '', m ? `${m.style.borderStyle} ${m.style.borderColor}` : ''];
    }));
    return { speeds: Object.keys(entries('speeds')), slip: entries('slip') };
  });
  check('the speed legend gives ω_out its unit, and the slip setpoint and −setpoint swatches differ', legend.speeds.includes('output ω_out [rpm]')
    && legend.slip['setpoint [%]'] && legend.slip['−setpoint [%]'] && legend.slip['setpoint [%]'] !== legend.slip['−setpoint [%]']
    && /dashed|dotted/.test(legend.slip['−setpoint [%]']), JSON.stringify(legend));
  const flRest = await restRun({ scenario: 'full_launch' });
  const flShown = await shownSummary();
  const flDiff = sameSummary(Object.fromEntries(Object.keys(flRest.summary).map((k) => [k, flShown[k]])), flRest.summary, 1e-9);
  check('full_launch: the summary panel shows every REST figure', flDiff.length === 0, flDiff.join('; '));
  const noCycleGroup = await page.evaluate(() => [...document.querySelectorAll('[data-testid="summary"] h3')].filter((e) => e.textContent === 'Drive cycle' && e.checkVisibility()).length);
  check('a run without a speed trace hides the Drive cycle group', noCycleGroup === 0, String(noCycleGroup));
  const t100 = await figText('time_0_100_kmh_s');
  check('full_launch: shifts up = 1, down = 0, 0–100 km/h in 9–13 s', flShown.shifts_up === 1 && flShown.shifts_down === 0
    && flShown.time_0_100_kmh_s >= 9 && flShown.time_0_100_kmh_s <= 13 && / s$/.test(t100), `${flShown.shifts_up} ${flShown.shifts_down} ${t100}`);
  const units = await Promise.all(['fuel_l_per_100km', 'fuel_g', 'distance_m', 'energy_loss_clutch_j'].map(figText));
  check('new summary figures carry units (L/100 km, g, m, J)', /L\/100 km$/.test(units[0]) && / g$/.test(units[1]) && / k?m$/.test(units[2]) && / k?J$/.test(units[3]), units.join(' | '));
  await page.screenshot({ path: join(shots, '08-full-launch-1280.png'), fullPage: true });

  // A run that never moves: no 0–100 time, no L/100 km (below 100 m) — shown as a dash.
  await tid('param-t_end_s').fill('2.5');
  await tid('run-rest').click();
  await page.waitForFunction(() => window.gncvtDebug.lastRequest()?.t_end_s === 2.5 && /done: REST|error/.test(document.querySelector('[data-testid="status"]').textContent), null, { timeout: 10000 });
  const dashes = await Promise.all(['fuel_l_per_100km', 'time_0_100_kmh_s'].map(figText));
  check('a null summary figure is shown as —', dashes.every((t) => t === '—'), dashes.join(' | '));
  await tid('param-t_end_s').fill('');

  // Live full_launch; halfway the "auto" box hands the engine speed to the operating line.
  const sent = [];
  const onWs = (ws) => ws.on('framesent', (f) => sent.push(String(f.payload)));
  page.on('websocket', onWs);
  await tid('pace').fill('10');
  await tid('run-live').click();
  await page.waitForFunction(() => (window.gncvtDebug.column('time_s')?.at(-1) ?? 0) > 9, null, { timeout: 15000 });
  const auto = tid('live-engine-auto');
  check('the auto engine box is enabled during a live run', await auto.isEnabled() && !(await auto.isChecked()));
  await auto.check();
  check('ticking auto disables the engine slider', await tid('live-engine-speed').isDisabled());
  const setAt = await debug(() => window.gncvtDebug.column('time_s').length);
  await waitStatus('done', 'full_launch', 20000);
  page.off('websocket', onWs);
  const autoSets = sent.map((m) => JSON.parse(m)).filter((m) => m.type === 'set' && m.engine_speed_setpoint_rad_s === 'auto');
  check('the auto box sends {"type":"set","engine_speed_setpoint_rad_s":"auto"}', autoSets.length === 1, sent.join(' '));
  const liveStatus = await tid('status').textContent();
  check('the server accepts the auto set: the run finishes, no error shown', !liveStatus.includes('error') && !liveStatus.includes('stopped')
    && await tid('sim-errors').isHidden(), liveStatus);
  const setpoint = await debug(() => window.gncvtDebug.column('engine_speed_setpoint_rad_s'));
  const after = setpoint.slice(setAt + 50);
  check('after the auto set the engine setpoint leaves 4500 rpm', after.length > 0 && after.some((w) => Math.abs(w - 4500 / 60 * 2 * Math.PI) > 1),
    `${setpoint[setAt - 1]} -> ${after.at(-1)}`);
  await page.screenshot({ path: join(shots, '09-live-auto-1280.png'), fullPage: true });
  await tid('scenario-select').selectOption('paper_fig8');

  // ------------------------------------------------------------ drive cycles (short runs: t_end_s 30)
  const cycles = await (await fetch(`${base}/api/v1/cycles`)).json();
  const cycleOptions = await tid('cycle-select').locator('option').evaluateAll((os) => os.map((o) => o.value).filter(Boolean));
  check('cycle-select lists the 5 shipped cycles of GET /cycles', cycleOptions.length === 5 && cycles.length === 5
    && cycles.every((c) => cycleOptions.includes(c.name)), cycleOptions.join(','));
  await tid('cycle-select').selectOption('wltc_low3');
  const cycleScenario = await tid('scenario-select').inputValue();
  check('picking a cycle picks the scenario cycle_<name>', cycleScenario === 'cycle_wltc_low3', cycleScenario);
  await page.waitForFunction(() => document.querySelector('[data-testid="cycle-preview"]')?.dataset.points === '590', null, { timeout: 10000 });
  const previewInk = await page.evaluate(() => {
    const c = document.querySelector('[data-testid="cycle-preview"] canvas');
    const d = c ? c.getContext('2d').getImageData(0, 0, c.width, c.height).data : [];
    let ink = 0; for (let i = 3; i < d.length; i += 16) if (d[i] > 0) ink += 1;
    return ink;
  });
  check('the picked cycle\'s trace is previewed under the picker (590 points of GET /cycles/wltc_low3)', await tid('cycle-preview').isVisible() && previewInk > 200, String(previewInk));
  await tid('param-t_end_s').fill('30');
  await tid('run-rest').click();
  await waitStatus('done: REST', 'cycle_wltc_low3', 20000);
  const traceCsv = (await (await fetch(`${base}/api/v1/cycles/wltc_low3`)).text()).trim().split('\n').slice(1).map((l) => l.split(',').map(Number));
  const traceCol = await debug(() => ({ t: window.gncvtDebug.column('time_s'), v: window.gncvtDebug.column('vehicle_speed_target_m_s'), n: window.gncvtDebug.plots().speeds['trace v_ref'] }));
  // The plotted trace is the CSV trace at its own points (whole seconds), 0–30 s.
  const traceOff = traceCsv.filter(([t]) => t <= 30).map(([t, v]) => {
    const i = traceCol.t.findIndex((x) => Math.abs(x - t) < 1e-9);
    return i < 0 ? Infinity : Math.abs(traceCol.v[i] - v);
  });
  check('a cycle run draws the trace on the speed plot, equal to GET /cycles/{name}', traceCol.n === traceCol.t.length && traceCol.n > 100
    && Math.max(...traceCol.v) > 1 && traceOff.length === 31 && Math.max(...traceOff) < 1e-6, `${traceCol.n} ${Math.max(...traceOff)}`);
  const cycleGroup = await page.evaluate(() => {
    const h = [...document.querySelectorAll('[data-testid="summary"] h3')].find((e) => e.textContent === 'Drive cycle');
    const err = document.querySelector('[data-testid="summary"] [data-key="trace_speed_error_rms_m_s"] dd')?.textContent ?? '';
    const events = document.querySelector('[data-testid="summary"] [data-key="mode_events"]');
    const det = document.querySelector('[data-testid="mode-events"]');
    return { shown: Boolean(h && !h.hidden), err, n: events ? +events.dataset.value : -1, det: det ? det.tagName + det.open + det.querySelectorAll('li').length : 'none' };
  });
  check('a cycle run shows its Drive cycle group, the speed error in km/h, the mode events as a count (list folded)', cycleGroup.shown && /^[\d.e+-]+ km\/h \(/.test(cycleGroup.err)
    && cycleGroup.n >= 0 && (cycleGroup.n === 0 ? cycleGroup.det === 'none' : cycleGroup.det === `DETAILSfalse${cycleGroup.n}`), JSON.stringify(cycleGroup));
  const cycleReq = await debug(() => window.gncvtDebug.lastRequest());
  check('a cycle is sampled every 0.1 s', cycleReq.sample_interval_s === 0.1, JSON.stringify(cycleReq));
  await page.screenshot({ path: join(shots, '10-cycle-1280.png'), fullPage: true });
  // Live, as fast as possible: frames, progress and done for a cycle too.
  const progress = [];
  const onProgress = (ws) => ws.on('framereceived', (f) => { if (String(f.payload).includes('"progress"')) progress.push(JSON.parse(f.payload)); });
  page.on('websocket', onProgress);
  await tid('pace').fill('');
  await tid('run-live').click();
  await waitStatus('done: live', 'cycle_wltc_low3', 20000);
  page.off('websocket', onProgress);
  const cycleDoc = await liveJson();
  const cycleRest = await restRun(cycleReq);
  check('a live cycle run\'s JSON carries the parameters that ran (the speed trace\'s solver tolerances), as REST', canon(cycleDoc.parameters) === canon(cycleRest.parameters),
    `${JSON.stringify(cycleDoc.parameters?.solver)} vs ${JSON.stringify(cycleRest.parameters.solver)}`);
  const liveTrace = await debug(() => ({ n: window.gncvtDebug.plots().speeds['trace v_ref'], v: window.gncvtDebug.column('vehicle_speed_target_m_s') }));
  check('a live cycle run streams to done with progress and draws the trace', liveTrace.n === traceCol.n && progress.length > 0
    && progress.at(-1).t_end_s === 30 && liveTrace.v.every((v, i) => v === traceCol.v[i]), `${liveTrace.n} ${progress.length}`);
  await tid('param-t_end_s').fill('');
  await tid('cycle-select').selectOption('');
  check('cycle "none" goes back to the scenario before it, and to the default sample interval',
    await tid('scenario-select').inputValue() === 'paper_fig8' && +(await tid('param-sample_interval_s').inputValue()) === defaults.sample_interval_s);

  // ------------------------------------------------------------ driveline: the TC-CVT
  await tid('scenario-select').selectOption('full_launch');
  await tid('driveline-select').selectOption('tc_cvt');
  check('TC-CVT: the key parameters show its clamping and lock-up, not the slip control',
    await tid('param-tc_cvt_control.safety_factor').isVisible() && await tid('param-torque_converter.lockup_capacity_nm').isVisible()
    && !(await tid('param-controller.slip_gain_n').isVisible()) && !(await tid('param-sensor.slip_noise_std').isVisible()) && await tid('param-controller.clamp_force_max_n').isVisible());
  await tid('param-tc_cvt_control.safety_factor').fill('1.4');
  await tid('scenario-select').selectOption('full_launch');
  await tid('run-rest').click();
  await waitStatus('done: REST', 'full_launch', 20000);
  const tcReq = await debug(() => window.gncvtDebug.lastRequest());
  check('TC-CVT: a key parameter of its own goes into the request', tcReq.parameters?.tc_cvt_control?.safety_factor === 1.4, JSON.stringify(tcReq.parameters));
  await tid('param-tc_cvt_control.safety_factor').fill('');
  const tcRest = await restRun(tcReq);
  const tcShown = await shownSummary();
  const tcDiff = sameSummary(Object.fromEntries(Object.keys(tcRest.summary).map((k) => [k, tcShown[k]])), tcRest.summary, 1e-9);
  check('driveline tc_cvt: full_launch runs with parameters.driveline.kind = tc_cvt and the summary shows', tcReq.parameters?.driveline?.kind === 'tc_cvt'
    && tcDiff.length === 0 && tcShown.energy_loss_converter_j > 0, tcDiff.join('; '));
  const tcLengths = await debug(() => window.gncvtDebug.plots());
  check('TC-CVT runs plot the converter signals (turbine, pump, lock-up, converter loss)', tcLengths.speeds['turbine ω_t'] === 2501
    && tcLengths.torques.T_pump === 2501 && tcLengths.torques['T_lock-up'] === 2501 && tcLengths.ratio['lock-up (0/1)'] === 2501
    && tcLengths.powers['P_converter loss'] === 2501, JSON.stringify(tcLengths.torques));
  check('TC-CVT runs do not plot a slip setpoint (no slip control)', !('setpoint [%]' in tcLengths.slip) && !('−setpoint [%]' in tcLengths.slip),
    JSON.stringify(tcLengths.slip));
  // The TC-CVT's mode is always 2 (CONTRACT): its band shows the lock-up clutch instead.
  const tcBand = await tid('mode-band').locator('.run').evaluateAll((els) => els.map((e) => e.dataset.mode));
  const tcKeys = await tid('mode-band').locator('.mode-key').allTextContents();
  const lockedAt = tcRest.signals.time_s[tcRest.signals.lockup.indexOf(1)];
  const tcRuns = await debug(() => window.gncvtDebug.modeRuns());
  check('TC-CVT: the band shows converter, then lock-up (not the GN-CVT modes)', tcBand.join(',') === 'converter,lock-up'
    && tcKeys.join('|') === 'Lock-up band:|converter|lock-up' && tcRuns[1].t0 === lockedAt, `${tcBand} ${tcKeys} ${tcRuns[1]?.t0} ${lockedAt}`);
  await page.screenshot({ path: join(shots, '11-tc-cvt-1280.png'), fullPage: true });
  // A refused run keeps the TC-CVT result (layout, caption) as the previous run.
  const tcCaption = await tid('run-caption').textContent();
  expect422 = true;
  await tid('driveline-select').selectOption('gn_cvt');
  await tid('param-vehicle.mass_kg').fill('-5');
  await tid('run-rest').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.startsWith('error'), null, { timeout: 10000 });
  expect422 = false;
  const keptView = await debug(() => window.gncvtDebug.state.view);
  const keptCaption = await tid('run-caption').textContent();
  const keptSummary = await page.locator('[data-testid="summary"] .previous').textContent();
  check('a refused GN-CVT run keeps the TC-CVT layout and marks the TC-CVT result as the previous run', tcCaption.startsWith('Shown: full_launch on the TC-CVT')
    && keptView.tc === true && keptCaption.startsWith('Previous run shown: full_launch on the TC-CVT') && keptSummary.includes('TC-CVT')
    && (await tid('driveline-select').getAttribute('aria-invalid')) === null, `${tcCaption} | ${keptCaption} | ${JSON.stringify(keptView)}`);
  await tid('param-vehicle.mass_kg').fill('1500');
  await tid('driveline-select').selectOption('tc_cvt');
  // A GN-CVT value left on its row is still sent on a TC-CVT run, and the run names it.
  await tid('driveline-select').selectOption('gn_cvt');
  await tid('param-controller.slip_gain_n').fill('500000');
  await tid('driveline-select').selectOption('tc_cvt');
  await tid('run-rest').click();
  await waitStatus('done: REST', 'full_launch', 20000);
  const unreadNote = await tid('parameters-without-effect').textContent();
  const unreadReq = await debug(() => window.gncvtDebug.lastRequest());
  check('a GN-CVT parameter sent on a TC-CVT run is named under the summary as without effect',
    unreadReq.parameters?.controller?.slip_gain_n === 500000 && unreadNote.includes('parameters.controller.slip_gain_n'), unreadNote);
  await tid('driveline-select').selectOption('gn_cvt');
  await tid('param-controller.slip_gain_n').fill('');
  await tid('driveline-select').selectOption('tc_cvt');

  // The TC-CVT cannot run low_only (paper_fig8): picking it goes back to gn_cvt and says so;
  // the service's refusal is never reached.
  const refusal = await restRunError({ scenario: 'paper_fig8', parameters: { driveline: { kind: 'tc_cvt' } } });
  await tid('scenario-select').selectOption('paper_fig8');
  const backNote = await tid('lowonly-note').textContent();
  check('tc_cvt + paper_fig8 (refused by the service) cannot be set up: the driveline goes back to gn_cvt, the note says why',
    refusal?.field === 'scenario.modes' && await tid('driveline-select').inputValue() === 'gn_cvt' && backNote.includes('went back to gn_cvt')
    && await tid('run-compare').isDisabled() && await page.locator('[data-testid="driveline-select"] option[value="tc_cvt"]').isDisabled(), backNote);
  await tid('run-rest').click();
  await waitStatus('done: REST', 'paper_fig8', 20000);
  check('so the first Run on paper_fig8 works', (await debug(() => window.gncvtDebug.lastRequest())).parameters.driveline.kind === 'gn_cvt'
    && await tid('sim-errors').isHidden());
  await page.screenshot({ path: join(shots, '12-low-only-1280.png'), fullPage: false });

  // ------------------------------------------------------------ compare both drivelines on stall_compare
  await tid('scenario-select').selectOption('stall_compare');
  check('stall_compare lifts the Low-only limits (Compare and tc_cvt on, no note)', await tid('run-compare').isEnabled()
    && await page.locator('[data-testid="driveline-select"] option[value="tc_cvt"]').isEnabled() && await tid('lowonly-note').isHidden());
  await tid('driveline-select').selectOption('tc_cvt');
  // A refused comparison: its message once, beside the field; the driveline picker not marked.
  expect422 = true;
  await tid('param-vehicle.mass_kg').fill('-5');
  await tid('run-compare').click();
  await page.waitForFunction(() => /^(done|error)/.test(document.querySelector('[data-testid="compare-status"]').textContent), null, { timeout: 30000 });
  expect422 = false;
  const cmpErr = await page.locator('[data-error-for="parameters.vehicle.mass_kg"]').textContent();
  const cmpOnce = await page.evaluate((m) => document.body.innerText.split(m).length - 1, cmpErr);
  check('a refused comparison shows its message once and does not mark the driveline picker', cmpErr.length > 5 && cmpOnce === 1
    && (await tid('driveline-select').getAttribute('aria-invalid')) === null && (await tid('compare-status').textContent()).startsWith('error'), `${cmpErr} ${cmpOnce}`);
  await tid('param-vehicle.mass_kg').fill('1500');
  await tid('run-compare').click();
  await page.waitForFunction(() => /^(done|error)/.test(document.querySelector('[data-testid="compare-status"]').textContent), null, { timeout: 30000 });
  const cmpState = await tid('compare-status').textContent();
  const cmpReq = await debug(() => window.gncvtDebug.compare.request());
  const cmpRest = await (await fetch(`${base}/api/v1/comparisons`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(cmpReq) })).json();
  const cmpTable = await tid('compare-table').locator('tbody tr').evaluateAll((trs) => trs.map((tr) => ({
    figure: tr.dataset.figure, unit: tr.cells[1]?.textContent, text: [...tr.cells].map((c) => c.textContent),
    ...Object.fromEntries([...tr.querySelectorAll('td[data-key]')].map((td) => [td.dataset.key, td.dataset.value === '' ? null : +td.dataset.value])),
  })));
  const cmpHas = (cmpRest.differences || []).filter((d) => d.gn_cvt != null || d.tc_cvt != null);
  const cmpNone = (cmpRest.differences || []).filter((d) => d.gn_cvt == null && d.tc_cvt == null);
  const rowsOff = cmpHas.filter((d, i) => {
    const r = cmpTable[i];
    return !r || r.figure !== d.figure || ['gn_cvt', 'tc_cvt', 'difference'].some((k) => (d[k] == null ? r[k] !== null : Math.abs(r[k] - d[k]) > 1e-9 * Math.max(1, Math.abs(d[k]))));
  });
  check('run-compare on stall_compare fills compare-table (≥ 10 rows, the server\'s figures, no driveline in the request)',
    cmpState.startsWith('done') && cmpTable.length >= 10 && cmpTable.length === cmpHas.length && rowsOff.length === 0 && !cmpReq.parameters?.driveline,
    `${cmpState} ${cmpTable.length} ${rowsOff.map((d) => d.figure)}`);
  const emptyRows = cmpTable.filter((r) => r.gn_cvt == null && r.tc_cvt == null);
  const omitted = await tid('compare-omitted').textContent();
  const omittedFigs = (await tid('compare-omitted').getAttribute('data-figures')).split(' ').filter(Boolean);
  check('compare-table has no all-empty rows; the drive-cycle figures of this non-cycle scenario are named below it as "not a speed trace"',
    emptyRows.length === 0 && cmpNone.some((d) => d.figure.startsWith('trace_')) && omittedFigs.join() === cmpNone.map((d) => d.figure).join()
    && await tid('compare-omitted').isVisible() && omitted.includes('not a speed trace') && !cmpTable.some((r) => r.figure.startsWith('trace_')),
  `${JSON.stringify(emptyRows.map((r) => r.figure))} | ${omitted}`);
  const unitOf = (f) => cmpTable.find((r) => r.figure === f);
  const rpmRow = unitOf('stall_engine_speed_rad_s'); const heatRow = unitOf('stall_heat_power_w'); const tRow = unitOf('time_to_90pct_torque_s');
  check('compare-table units: rad/s as rpm, W as kW, s', rpmRow?.unit === 'rpm' && heatRow?.unit === 'kW' && tRow?.unit === 's'
    && Math.abs(Number(rpmRow.text[2].replace(/,/g, '')) - rpmRow.gn_cvt * 60 / (2 * Math.PI)) < 1, JSON.stringify([rpmRow?.text, heatRow?.text]));
  const unitless = cmpTable.filter((r) => !r.unit || r.text[0] === r.figure || /\b(n|nm|j|w)$/.test(r.text[0]));
  check('every compare-table row has a unit and a name in words', unitless.length === 0, JSON.stringify(unitless.map((r) => r.text.slice(0, 2))));
  const cmpPlots = await debug(() => window.gncvtDebug.compare.plots());
  const cmpEmpty = ['speed', 'torque', 'engine', 'heat', 'fuel'].flatMap((p) => ['GN-CVT', 'TC-CVT'].filter((k) => cmpPlots[p]?.[k] !== 1501).map((k) => `${p}/${k}`));
  const cmpInk = await page.evaluate(() => [...document.querySelectorAll('[data-testid="plot-compare"] canvas')].map((c) => {
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let ink = 0; for (let i = 3; i < d.length; i += 16) if (d[i] > 0) ink += 1;
    return ink;
  }));
  check('plot-compare draws both drivelines on 5 plots (speed, torque, engine speed, heat, fuel)', cmpEmpty.length === 0 && cmpInk.length === 5
    && cmpInk.every((n) => n > 500), `${cmpEmpty.join(' ')} ${cmpInk}`);
  check('no compare-unread note when both drivelines read everything sent', await tid('compare-unread').isHidden());
  const cmpCaption = await tid('compare-caption').textContent();
  check('the comparison caption names it (stall_compare, both drivelines, compare)', cmpCaption === 'Shown: stall_compare on GN-CVT and TC-CVT, compare.', cmpCaption);
  // The TC-CVT's own parameter in a comparison: the GN-CVT half says it does not read it.
  await tid('param-tc_cvt_control.safety_factor').fill('1.4');
  await tid('run-compare').click();
  await page.waitForFunction(() => /^(done|error)/.test(document.querySelector('[data-testid="compare-status"]').textContent)
    && !document.querySelector('[data-testid="compare-unread"]').hidden, null, { timeout: 30000 });
  const cmpUnread = await tid('compare-unread').textContent();
  check('a comparison names what one driveline does not read', cmpUnread === 'GN-CVT does not read parameters.tc_cvt_control.safety_factor.', cmpUnread);
  await tid('param-tc_cvt_control.safety_factor').fill('');
  await tid('driveline-select').selectOption('gn_cvt');
  await page.locator('#compare-panel').scrollIntoViewIfNeeded();
  await page.screenshot({ path: join(shots, '13-compare-1280.png'), fullPage: true });
  await tid('scenario-select').selectOption('paper_fig8');

  // ------------------------------------------------------------ custom scenario editor
  await tid('scenario-select').selectOption('custom');
  check('custom editor appears', await tid('custom-editor').isVisible());
  expect422 = true;
  await page.locator('[data-field="scenario.steps[0].t_s"]').fill('99');
  await tid('run-rest').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.startsWith('error'), null, { timeout: 10000 });
  const stepErr = await page.locator('[data-error-for="scenario.steps[0].t_s"]').textContent();
  check('a bad step time is reported beside its cell', stepErr.length > 0, stepErr);
  expect422 = false;
  await page.locator('[data-field="scenario.steps[0].t_s"]').fill('2');
  await tid('run-rest').click();
  const customDone = await page.waitForFunction(() => document.querySelector('[data-testid="status"]').textContent.includes('done'), null, { timeout: 10000 })
    .then(() => true, () => false);
  const customSteps = await page.evaluate(() => (window.gncvtDebug.column('time_s') || []).length);
  check('custom scenario runs', customDone && customSteps > 1, String(customSteps));
  // "auto" engine speed in a step and the modes selector go into the request.
  await page.locator('[data-field="scenario.steps[1].engine_speed_setpoint_rad_s"]').fill('auto');
  await tid('custom-modes').selectOption('auto');
  await tid('run-rest').click();
  await page.waitForFunction(() => window.gncvtDebug.lastRequest()?.scenario?.modes === 'auto' && /done|error/.test(document.querySelector('[data-testid="status"]').textContent), null, { timeout: 10000 });
  const autoReq = await debug(() => window.gncvtDebug.lastRequest().scenario);
  const autoStatus = await tid('status').textContent();
  check('custom scenario with an "auto" engine step and modes auto runs', autoStatus.includes('done') && autoReq.steps[1].engine_speed_setpoint_rad_s === 'auto',
    `${autoStatus} ${JSON.stringify(autoReq.steps[1])}`);
  // A blank custom "Run to" is not set: omitted from the request (never sent as 0).
  check('the blank custom "Run to" says it is not set', (await page.locator('#custom-t-end').getAttribute('placeholder')).includes('not set'));
  await page.locator('#custom-t-end').fill('');
  await tid('param-t_end_s').fill('6');
  await tid('run-rest').click();
  await page.waitForFunction(() => window.gncvtDebug.lastRequest()?.t_end_s === 6 && /done|error/.test(document.querySelector('[data-testid="status"]').textContent), null, { timeout: 10000 });
  const blankReq = await debug(() => window.gncvtDebug.lastRequest());
  check('a blank custom "Run to" is left out of the request; the run goes to the Key parameters\' 6 s', !('t_end_s' in blankReq.scenario)
    && (await tid('status').textContent()).includes('done'), JSON.stringify(blankReq.scenario).slice(0, 120));
  await tid('param-t_end_s').fill('');
  await page.locator('#custom-t-end').fill('15');
  await tid('scenario-select').selectOption('paper_fig8');

  // ------------------------------------------------------------ narrow screen
  await page.setViewportSize({ width: 400, height: 900 });
  await page.waitForTimeout(300);
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  check('no horizontal page overflow at 400 px', overflow <= 1, String(overflow));
  await page.screenshot({ path: join(shots, '04-sim-400.png'), fullPage: true });
  await page.setViewportSize({ width: 390, height: 844 });
  await page.waitForTimeout(300);
  const cmpFit = await page.evaluate(() => { const w = document.querySelector('[data-testid="compare-table"]').parentElement; return [w.scrollWidth, w.clientWidth]; });
  check('390×844: the comparison table (TC − GN too) fits its box, nothing cut off at the right', cmpFit[0] <= cmpFit[1] + 1, JSON.stringify(cmpFit));
  await page.setViewportSize({ width: 1280, height: 900 });

  // ------------------------------------------------------------ fit
  await page.getByTestId('tab-fit').click();
  await tid('fit-use-default').click();
  await page.waitForFunction(() => !document.querySelector('[data-testid="fit-run"]').disabled);
  await tid('fit-run').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="fit-status"]').textContent.includes('done'), null, { timeout: 20000 });
  const rows = await page.locator('[data-testid="fit-table"] tbody tr').count();
  check('fit table has one row per operating point (27)', rows === 27, String(rows));
  const tableText = await tid('fit-table').textContent();
  check('fit table shows ± standard errors and R²', tableText.includes('±') && tableText.includes('R²'));
  const fitLengths = await debug(() => window.gncvtDebug.fitPlots());
  const tractionPlots = Object.keys(fitLengths).filter((k) => k.startsWith('traction'));
  check('one traction plot per ratio (3)', tractionPlots.length === 3, tractionPlots.join(','));
  const emptyFit = Object.entries(fitLengths).flatMap(([p, s]) => Object.entries(s).filter(([, n]) => !(n > 0)).map(([k]) => `${p}/${k}`));
  check('every fit plot series has data', emptyFit.length === 0, emptyFit.slice(0, 5).join(' '));
  const lossPoints = Object.entries(fitLengths.loss || {}).filter(([k]) => k.includes('measured')).reduce((a, [, n]) => a + n, 0);
  check('torque loss vs slip has measured points', lossPoints > 1000, String(lossPoints));
  await page.screenshot({ path: join(shots, '05-fit-1280.png'), fullPage: true });

  await tid('fit-simulate').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="fit-status"]').textContent.includes('done: paper_fig8'), null, { timeout: 20000 });
  const cmp = await debug(() => window.gncvtDebug.fit.compare);
  check('fitted simulation ran and compares with the default', cmp && cmp.fitted.stall_torque_out_nm > 300 && cmp.default.stall_torque_out_nm > 300,
    JSON.stringify(cmp?.fitted?.stall_torque_out_nm));
  const cmpRows = await page.locator('[data-testid="fit-compare"] tbody tr').count();
  check('comparison table shown', cmpRows > 5, String(cmpRows));
  await page.screenshot({ path: join(shots, '06-fit-simulate-1280.png'), fullPage: true });
  const lossKey = await tid('loss-legend').evaluate((e) => ({ text: e.textContent, swatches: [...e.querySelectorAll('.swatch')].map((w) => w.style.background) }));
  const tractionKey = await page.locator('#traction-legend .swatch').count();
  check('the loss and efficiency plots have a colour key by r_G (one swatch per ratio), the traction plots one by clamp force',
    lossKey.swatches.length === 3 && new Set(lossKey.swatches).size === 3 && lossKey.text.includes('r_G') && lossKey.text.includes('clamp force') && tractionKey === 3, JSON.stringify(lossKey));
  const fitCmp = await page.locator('[data-testid="fit-compare"] table').evaluate((t) => ({
    head: [...t.tHead.rows[0].cells].map((c) => c.textContent),
    torque: [...(t.querySelector('tr[data-key="stall_torque_out_nm"]')?.cells || [])].map((c) => c.textContent),
    negZero: [...t.querySelectorAll('td')].filter((c) => c.textContent.trim() === '-0.00 %').length,
  }));
  check('default vs fitted variator table: a unit column (N m for the stall torque), no "-0.00 %"',
    fitCmp.head[1] === 'unit' && fitCmp.torque[1] === 'N m' && fitCmp.negZero === 0, JSON.stringify(fitCmp));

  // ------------------------------------------------------------ fitter validation in plain words
  expect422 = true;
  await page.setInputFiles('[data-testid="fit-upload"]', { name: 'bad.csv', mimeType: 'text/csv', buffer: Buffer.from('ratio_geometric,omega_pri_rad_s\n1,2\n') });
  await page.waitForFunction(() => document.querySelector('[data-testid="fit-dataset"]').textContent.includes('bad.csv'));
  await tid('fit-run').click();
  await page.waitForFunction(() => !document.querySelector('[data-testid="fit-errors"]').hidden, null, { timeout: 10000 });
  const fitErr = await tid('fit-errors').textContent();
  expect422 = false;
  check('fitter refusal shown in plain words', fitErr.startsWith('The CSV columns') && fitErr.includes('missing'), fitErr);
  const staleFit = await page.evaluate(() => ({
    note: document.querySelector('[data-testid="fit-results-note"]').hidden ? null : document.querySelector('[data-testid="fit-results-note"]').textContent,
    simulate: document.querySelector('[data-testid="fit-simulate"]').disabled,
    greyed: document.querySelector('[data-testid="plot-traction"]').classList.contains('stale') && document.querySelector('[data-testid="fit-table"]').closest('.stale') != null,
  }));
  check('after new data and a refused fit, the old results are marked as the earlier fit\'s and Simulate is off',
    staleFit.note?.includes('earlier fit of default bench dataset') && staleFit.note.includes('bad.csv') && staleFit.simulate && staleFit.greyed, JSON.stringify(staleFit));
  check('the file input is emptied once read (choosing the same file again reads it again)', (await tid('fit-upload').inputValue()) === '');
  await page.setInputFiles('[data-testid="fit-upload"]', { name: 'empty.csv', mimeType: 'text/csv', buffer: Buffer.alloc(0) });
  await page.waitForFunction(() => document.querySelector('[data-testid="fit-dataset"]').textContent.includes('empty.csv'));
  const emptyFile = await page.evaluate(() => [document.querySelector('[data-testid="fit-dataset"]').textContent, document.querySelector('[data-testid="fit-status"]').textContent,
    document.querySelector('[data-testid="fit-run"]').disabled]);
  check('a 0-byte CSV says it has no rows and Fit stays off', emptyFile[0].includes('no rows') && emptyFile[1].includes('No rows') && emptyFile[2], JSON.stringify(emptyFile));
  await tid('fit-use-default').click();
  await page.waitForFunction(() => !document.querySelector('[data-testid="fit-run"]').disabled);
  check('loading data after a fit leaves Simulate off until the data is fitted', await tid('fit-simulate').isDisabled());
  await tid('fit-run').click();
  await page.waitForFunction(() => document.querySelector('[data-testid="fit-status"]').textContent.includes('done'), null, { timeout: 20000 });
  const refit = await page.evaluate(() => ({ note: document.querySelector('[data-testid="fit-results-note"]').hidden,
    simulate: document.querySelector('[data-testid="fit-simulate"]').disabled, cmpNote: !document.querySelector('[data-testid="fit-compare-note"]').hidden,
    tableGrey: document.querySelector('[data-testid="fit-table"]').closest('.stale') != null }));
  check('a new fit clears the marks; the comparison (of the earlier fit) says so until simulated again',
    refit.note && !refit.simulate && refit.cmpNote && !refit.tableGrey, JSON.stringify(refit));

  await page.setViewportSize({ width: 400, height: 900 });
  await page.waitForTimeout(300);
  const overflowFit = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  check('no horizontal page overflow at 400 px (fit view)', overflowFit <= 1, String(overflowFit));
  await page.screenshot({ path: join(shots, '07-fit-400.png'), fullPage: true });
  await page.setViewportSize({ width: 390, height: 844 });
  await page.waitForTimeout(300);
  const fitCmpFit = await page.evaluate(() => { const w = document.querySelector('[data-testid="fit-compare"]'); return [w.scrollWidth, w.clientWidth]; });
  check('390×844: the default vs fitted variator table fits its box', fitCmpFit[0] <= fitCmpFit[1] + 1, JSON.stringify(fitCmpFit));

  // ------------------------------------------------------------ batch view (issue 11)
  await page.setViewportSize({ width: 1280, height: 900 });
  await tid('tab-batch').click();
  await page.waitForFunction(() => !document.querySelector('[data-testid="run-batch"]').disabled, null, { timeout: 10000 });
  check('batch tab shows its view only', await page.evaluate(() => !document.querySelector('#view-batch').hidden && document.querySelector('#view-sim').hidden && document.querySelector('#view-fit').hidden));
  await tid('batch-t-end').fill('4');
  await tid('batch-n-1').fill('3');
  await tid('batch-n-2').fill('2');
  await tid('run-batch').click();
  await page.waitForFunction(() => /^done: 6 \/ 6 runs/.test(document.querySelector('#batch-progress-text').textContent)
    && !document.querySelector('[data-testid="batch-download"]').disabled, null, { timeout: 30000 });
  const batchRows = await page.locator('[data-testid="batch-table"] tbody tr').count();
  check('batch table has a row per run', batchRows === 6, String(batchRows));
  const batchSent = await debug(() => JSON.parse(document.querySelector('[data-testid="batch-json"]').value));
  check('batch request varies two parameters over the base', Object.keys(batchSent.vary).length === 2 && batchSent.base.t_end_s === 4, JSON.stringify(batchSent));
  const lineLengths = await debug(() => window.gncvtBatchDebug.state.plot.lengths());
  check('batch line plot: one line of 3 points per value of parameter 2', Object.values(lineLengths).length === 2 && Object.values(lineLengths).every((n) => n === 3), JSON.stringify(lineLengths));
  const [lineInk] = await inkOf(['batch']);
  check('batch line plot drawn', lineInk > 100, String(lineInk));
  await tid('batch-heat').check();
  const [heatInk] = await inkOf(['batch']);
  check('batch heat map drawn', heatInk > 1000, String(heatInk));
  await page.screenshot({ path: join(shots, '10-batch-1280.png'), fullPage: true });
  const [batchCsv] = await Promise.all([page.waitForEvent('download'), tid('batch-download').click()]);
  const csvText = readFileSync(await batchCsv.path(), 'utf8');
  check('batch CSV downloaded with every run', csvText.trim().split('\n').length === 7 && csvText.startsWith('run,'), csvText.slice(0, 120));
  check('the batch CSV has the server\'s columns', csvText.split('\n')[0] === ['run', ...batchSent.varied ?? Object.keys(batchSent.vary), ...batchSent.outputs, 'error_code', 'error_field', 'error_message'].join(','),
    csvText.split('\n')[0]);
  // The finished job is deleted once its table and CSV are fetched (the server holds 16).
  const doneLoc = await debug(() => window.gncvtBatchDebug.state.location);
  check('a finished batch job is deleted on the server once fetched', doneLoc && (await fetch(`${base}${doneLoc}`)).status === 404, doneLoc);

  // A blank number field is "required" beside it, and nothing is sent (never 0).
  const batchPosts = [];
  page.on('request', (r) => { if (r.method() === 'POST' && r.url().endsWith('/api/v1/batches')) batchPosts.push(r.url()); });
  await tid('batch-n-1').fill('');
  await tid('batch-from-2').fill('');
  await tid('run-batch').click();
  await page.waitForTimeout(300);
  const blankMsgs = [await tid('batch-n-1-error').textContent(), await tid('batch-from-2-error').textContent()];
  check('blank batch count and from fields: "required" beside each, no request sent', blankMsgs.every((m) => m === 'required') && batchPosts.length === 0
    && !(await tid('batch-errors').isHidden()), JSON.stringify([blankMsgs, batchPosts.length]));
  await tid('batch-n-1').fill('3');
  await tid('batch-from-2').fill('1200');
  check('the marks go once the fields are filled', (await tid('batch-n-1-error').textContent()) === '' && (await tid('batch-from-2-error').textContent()) === '');

  // Edits in the JSON box survive form changes and are what Run sends; categorical parameter 1.
  await page.locator('[data-testid="batch-editor"] details summary').click();
  const edited = JSON.stringify({ base: { scenario: 'paper_fig8', t_end_s: 3 }, vary: { scenario: ['paper_fig8', 'stall_compare'] }, outputs: ['max_abs_slip', 'stall_torque_out_nm'] }, null, 1);
  await tid('batch-json').fill(edited);
  await tid('batch-n-2').fill('4');
  await tid('batch-scenario').selectOption('stall_compare');
  const jsonKept = await tid('batch-json').inputValue();
  const jsonNote = await tid('batch-json-note').textContent();
  check('an edited batch JSON is not overwritten by form changes, and a note says so', jsonKept === edited && await tid('batch-json-note').isVisible() && jsonNote.includes('form changed'), jsonNote);
  await tid('run-batch').click();
  await page.waitForFunction(() => /^done: 2 \/ 2 runs/.test(document.querySelector('#batch-progress-text').textContent)
    && !document.querySelector('[data-testid="batch-download"]').disabled, null, { timeout: 30000 });
  const catTable = await debug(() => window.gncvtBatchDebug.state.table.varied);
  check('Run sends the edited JSON (it varies scenario)', catTable.join() === 'scenario', catTable.join());
  await tid('batch-heat').check();
  const catPlot = await debug(() => window.gncvtBatchDebug.state.plot.lengths());
  const [catInk] = await inkOf(['batch']);
  const heatNote = await tid('batch-plot-note').textContent();
  check('text parameter 1 (scenario): one point per value, drawn; the heat map toggle says why it cannot draw',
    Object.values(catPlot).length === 1 && Object.values(catPlot)[0] === 2 && catInk > 100 && await tid('batch-plot-note').isVisible() && heatNote.includes('scenario') && heatNote.includes('not numeric'),
    `${JSON.stringify(catPlot)} ${catInk} ${heatNote}`);
  await tid('batch-heat').uncheck();
  await page.screenshot({ path: join(shots, '11-batch-categorical-1280.png'), fullPage: true });
  await tid('batch-json-regen').click();
  const regen = JSON.parse(await tid('batch-json').inputValue());
  check('"Replace it with the form\'s request" regenerates the JSON from the form', await tid('batch-json-note').isHidden() && regen.base.scenario === 'stall_compare'
    && Object.values(regen.vary).map((v) => v.linspace[2]).join() === '3,4', JSON.stringify(regen));

  // Cancel mid-batch: the DELETE's runs_done on the line, no error, the old table marked, no download.
  await tid('batch-scenario').selectOption('cycle_udds');
  await tid('batch-t-end').fill('');
  await tid('batch-path-1').fill('parameters.vehicle.mass_kg');
  await tid('batch-from-1').fill('1000'); await tid('batch-to-1').fill('2000'); await tid('batch-n-1').fill('40');
  await tid('batch-path-2').fill('');
  const deleteAnswer = new Promise((ok) => {
    const on = async (r) => { if (r.request().method() === 'DELETE' && r.url().includes('/api/v1/batches/')) { page.off('response', on); ok(await r.json()); } };
    page.on('response', on);
  });
  await tid('run-batch').click();
  await page.waitForFunction(() => /^running: [1-9]\d* \/ 40 runs/.test(document.querySelector('#batch-progress-text').textContent), null, { timeout: 30000 });
  const whileRunning = await page.evaluate(() => [document.querySelector('[data-testid="batch-download"]').disabled, document.querySelector('#batch-table-note').textContent,
    document.querySelector('#batch-table-wrap').classList.contains('stale')]);
  check('while a batch runs, Download CSV is off and the old table is marked as the previous batch\'s', whileRunning[0] && whileRunning[1].includes('previous batch') && whileRunning[2], JSON.stringify(whileRunning));
  await tid('batch-cancel').click();
  const deleted = await deleteAnswer;
  await page.waitForFunction(() => !document.querySelector('[data-testid="run-batch"]').disabled, null, { timeout: 30000 });
  await page.waitForTimeout(300);
  const afterCancel = await page.evaluate(() => ({ text: document.querySelector('#batch-progress-text').textContent, bar: document.querySelector('#batch-progress-bar').value,
    errors: document.querySelector('[data-testid="batch-errors"]').hidden, download: document.querySelector('[data-testid="batch-download"]').disabled }));
  check('Cancel mid-batch: "cancelled: N / 40" with N from the DELETE answer, no error, no download',
    afterCancel.text.startsWith(`cancelled: ${deleted.runs_done} / 40 runs`) && deleted.runs_done < 40 && afterCancel.bar === deleted.runs_done && afterCancel.errors && afterCancel.download,
    `${JSON.stringify(afterCancel)} ${deleted.runs_done}`);

  // The server gone mid-batch (its event stream and the job cut off): the line says lost.
  expectBatchDown = true;
  await page.route('**/api/v1/batches/*', (route) => (route.request().method() === 'GET' ? route.abort('connectionrefused') : route.continue()));
  await page.route('**/api/v1/batches/*/events', (route) => route.abort('connectionreset'));
  const lostLoc = new Promise((ok) => {
    const on = (r) => { if (r.request().method() === 'POST' && r.url().endsWith('/api/v1/batches')) { page.off('response', on); ok(r.headers().location); } };
    page.on('response', on);
  });
  await tid('run-batch').click();
  const lostAt = await lostLoc;
  await page.waitForFunction(() => !document.querySelector('[data-testid="run-batch"]').disabled, null, { timeout: 30000 });
  const lostText = await page.locator('#batch-progress-text').textContent();
  check('a batch whose server stops answering is said to be lost, not still running', lostText.startsWith('lost:') && lostText.includes('unknown') && !lostText.includes('left')
    && !(await tid('batch-errors').isHidden()), lostText);
  await page.unroute('**/api/v1/batches/*/events');
  await page.unroute('**/api/v1/batches/*');
  expectBatchDown = false;
  if (lostAt) await fetch(`${base}${lostAt}`, { method: 'DELETE' });
  expect422 = true;
  await page.locator('[data-testid="batch-editor"] details').evaluate((d) => { d.open = true; });
  await tid('batch-json').fill('{"vary": {"parameters.vehicle.mass": [1500]}}');
  await tid('run-batch').click();
  await page.waitForFunction(() => !document.querySelector('[data-testid="batch-errors"]').hidden, null, { timeout: 10000 });
  const batchErr = await tid('batch-errors').textContent();
  expect422 = false;
  check('a bad batch path is named', batchErr.includes('vary.parameters.vehicle.mass'), batchErr);
} catch (e) {
  failed += 1;
  console.log(`FAIL unexpected: ${e.stack || e}`);
  try { await page.screenshot({ path: join(shots, 'failure.png'), fullPage: true }); } catch { /* ignore */ }
} finally {
  check('no console errors, failed requests or requests to other hosts', problems.length === 0, problems.join('\n  '));
  await context.close();
  rmSync(userDataDir, { recursive: true, force: true });
}
console.log(`screenshots in ${shots}; ${elapsed()}`);
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
