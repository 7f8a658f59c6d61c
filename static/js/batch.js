// The batch view (issue 11): up to two varied parameters and the summary figures to keep,
// sent as a batch job (POST /api/v1/batches), its progress followed on the job's event
// stream, then its table, a plot of one figure over the varied parameters (lines, or a heat
// map for two numeric parameters) and the CSV. Self-contained: it owns its tab and view and
// only hides the others when its tab is chosen.
import { ApiError, apiBase, deleteJson, errorText, getCsv, getJson } from './api.js';
import { COLORS, XYPlot } from './plots.js';

const API = apiBase();
const $ = (sel) => document.querySelector(sel);
// table/csv: the last finished batch's, held here (its job is deleted once they are fetched:
// the server holds at most --batch-max-jobs jobs). jsonEdited: the JSON box was typed in, so
// the form no longer rewrites it. cancel: the DELETE of Cancel, while it is under way or done.
const state = { location: null, status: null, table: null, csv: null, figures: [], jsonEdited: false, cancel: null };
/** Test hooks, like window.gncvtDebug of the simulation view. */
window.gncvtBatchDebug = { state };

const PRESET_PATHS = [
  'parameters.controller.slip_setpoint', 'parameters.vehicle.mass_kg', 'parameters.vehicle.grade_rad',
  'parameters.controller.clamp_force_min_n', 'parameters.vehicle.final_drive_ratio', 'parameters.driveline.kind', 'scenario', 't_end_s',
];

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v; else if (k in e && k !== 'list') e[k] = v; else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

function fmt(v) {
  if (v == null) return '';
  if (typeof v === 'number') return Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(3) : String(+v.toPrecision(5));
  return typeof v === 'string' ? v : JSON.stringify(v);
}

// ---------------------------------------------------------------- tab
function select(on) {
  $('#tab-batch').setAttribute('aria-selected', String(on));
  $('#tab-batch').tabIndex = on ? 0 : -1;
  $('#view-batch').hidden = !on;
  if (!on) return;
  for (const t of document.querySelectorAll('[role="tab"]')) {
    if (t.id !== 'tab-batch') { t.setAttribute('aria-selected', 'false'); t.tabIndex = -1; }
  }
  for (const v of document.querySelectorAll('[role="tabpanel"]')) v.hidden = v.id !== 'view-batch';
  window.dispatchEvent(new Event('resize'));
}

// ---------------------------------------------------------------- editor
// A number field with its message ("required") beside it.
function numberField(text, id, attrs) {
  return el('label', {}, text, el('input', { id, 'data-testid': id, type: 'number', step: 'any', 'aria-describedby': `${id}-error`, ...attrs }),
    el('span', { class: 'field-error', id: `${id}-error`, 'data-testid': `${id}-error` }));
}

function axisRow(k) {
  const list = `batch-paths-${k}`;
  return el('fieldset', { class: 'batch-axis' },
    el('legend', {}, k === 1 ? 'Parameter 1' : 'Parameter 2 (optional)'),
    el('label', {}, 'path ', el('input', { id: `batch-path-${k}`, 'data-testid': `batch-path-${k}`, list, size: 34,
      value: k === 1 ? PRESET_PATHS[0] : (k === 2 ? PRESET_PATHS[1] : '') })),
    el('datalist', { id: list }, ...PRESET_PATHS.map((p) => el('option', { value: p }))),
    numberField('from ', `batch-from-${k}`, { value: k === 1 ? 0.01 : 1200 }),
    numberField('to ', `batch-to-${k}`, { value: k === 1 ? 0.04 : 2000 }),
    numberField('count ', `batch-n-${k}`, { min: 1, step: 1, value: k === 1 ? 7 : 3 }),
  );
}

function buildEditor(scenarios, figures) {
  const form = $('#batch-editor');
  const scenario = el('select', { id: 'batch-scenario', 'data-testid': 'batch-scenario' }, ...scenarios.map((n) => el('option', { value: n }, n)));
  const outputs = el('select', { id: 'batch-outputs', 'data-testid': 'batch-outputs', multiple: true, size: 6 },
    ...figures.map((f) => el('option', { value: f, selected: ['time_0_30_kmh_s', 'stall_torque_out_nm', 'energy_loss_slip_j', 'max_abs_slip'].includes(f) }, f)));
  form.append(
    el('label', {}, 'base scenario ', scenario),
    el('label', {}, 'end time, s (empty: the scenario\'s) ', el('input', { id: 'batch-t-end', 'data-testid': 'batch-t-end', type: 'number', min: 0, step: 'any' })),
    axisRow(1), axisRow(2),
    el('label', { class: 'batch-outputs' }, 'figures (ctrl-click for several) ', outputs),
    el('details', {}, el('summary', {}, 'Batch request (JSON, editable: any request path, lists, zip)'),
      el('textarea', { id: 'batch-json', 'data-testid': 'batch-json', rows: 10, spellcheck: false, 'aria-label': 'Batch request as JSON (Run sends this text)' })),
    // Once the JSON box is typed in, the form no longer rewrites it: said here, with the way back.
    el('p', { id: 'batch-json-note', class: 'hint note', 'data-testid': 'batch-json-note', hidden: true },
      el('span', { id: 'batch-json-note-text' }), ' ',
      el('button', { type: 'button', id: 'batch-json-regen', 'data-testid': 'batch-json-regen', class: 'link' }, 'Replace it with the form\'s request')),
  );
  const formChanged = (e) => {
    if (e.target.id === 'batch-json') return;
    checkForm();
    if (!state.jsonEdited) writeJson();
    else jsonNote('The form changed since the JSON was edited; Run still sends the JSON as it stands.');
  };
  form.addEventListener('input', formChanged);
  form.addEventListener('change', formChanged);
  $('#batch-json').addEventListener('input', () => {
    state.jsonEdited = true;
    jsonNote('JSON edited: Run sends it as written; the form no longer replaces it.');
  });
  $('#batch-json-regen').addEventListener('click', () => { state.jsonEdited = false; $('#batch-json-note').hidden = true; writeJson(); });
  scenario.value = scenarios.includes('paper_fig8') ? 'paper_fig8' : scenarios[0];
  writeJson();
}

function jsonNote(text) {
  $('#batch-json-note-text').textContent = text;
  $('#batch-json-note').hidden = false;
}

function writeJson() { $('#batch-json').value = JSON.stringify(requestFromForm(), null, 1); }

// The number fields of the parameters that have a path: a blank one is "required" (never
// sent as 0), a count a whole number of at least 1. Marks each; true when all are good.
function checkForm() {
  let ok = true;
  for (const k of [1, 2]) {
    const used = $(`#batch-path-${k}`).value.trim() !== '';
    for (const f of ['from', 'to', 'n']) {
      const input = $(`#batch-${f}-${k}`);
      let msg = '';
      if (used) {
        if (input.value === '') msg = input.validity.badInput ? 'not a number' : 'required';
        else if (f === 'n' && !(Number.isInteger(Number(input.value)) && Number(input.value) >= 1)) msg = 'a whole number ≥ 1';
      }
      $(`#batch-${f}-${k}-error`).textContent = msg;
      input.setAttribute('aria-invalid', String(msg !== ''));
      if (msg) ok = false;
    }
  }
  return ok;
}

// The form's request; a blank number is null there (checkForm stops it from being sent).
function requestFromForm() {
  const base = { scenario: $('#batch-scenario').value };
  const tEnd = $('#batch-t-end').value;
  if (tEnd !== '') base.t_end_s = Number(tEnd);
  const vary = {};
  const num = (id) => ($(id).value === '' ? null : Number($(id).value));
  for (const k of [1, 2]) {
    const path = $(`#batch-path-${k}`).value.trim();
    if (!path) continue;
    vary[path] = { linspace: [num(`#batch-from-${k}`), num(`#batch-to-${k}`), num(`#batch-n-${k}`)] };
  }
  const outputs = [...$('#batch-outputs').selectedOptions].map((o) => o.value);
  return { base, vary, combine: 'grid', ...(outputs.length ? { outputs } : {}) };
}

// ---------------------------------------------------------------- run
function setProgress(s) {
  state.status = s;
  const bar = $('#batch-progress-bar');
  bar.max = Math.max(1, s.runs_total); bar.value = s.runs_done;
  const rest = s.remaining_s != null ? `, about ${s.remaining_s.toFixed(1)} s left` : '';
  const failed = s.runs_failed ? `, ${s.runs_failed} failed` : '';
  // What the base sets that no run's driveline reads: said, not dropped in silence.
  const unread = (s.parameters_without_effect || []).length ? ` — no run reads ${s.parameters_without_effect.join(', ')}` : '';
  $('#batch-progress-text').textContent = `${s.state}: ${s.runs_done} / ${s.runs_total} runs, ${s.elapsed_s.toFixed(2)} s${rest}${failed}${unread}`;
}

/** The job can no longer be followed (server gone, job gone): its outcome is unknown. */
function setLost(why) {
  const s = state.status;
  const seen = s ? ` (last seen: ${s.runs_done} / ${s.runs_total} runs)` : '';
  $('#batch-progress-text').textContent = `lost: ${why}${seen}; the batch's outcome is unknown.`;
  state.status = { ...(s || {}), state: 'lost' };
}

function showError(e) {
  const box = $('#batch-errors');
  box.hidden = false;
  box.textContent = e instanceof ApiError && e.field ? `${e.field}: ${e.message}` : errorText(e);
}

// The table and plot on screen are an earlier batch's: greyed, said so, no download.
function markPrevious(why) {
  $('#batch-download').disabled = true;
  state.csv = null;
  if (!state.table) { $('#batch-table-note').textContent = ''; return; }
  $('#batch-table-wrap').classList.add('stale');
  $('#plot-batch').classList.add('stale');
  $('#batch-table-note').textContent = `The table and plot are the previous batch's (${state.table.rows} rows); ${why}`;
}

async function runBatch() {
  $('#batch-errors').hidden = true;
  // The form's request, unless the JSON was edited by hand: then the JSON as it stands.
  if (!state.jsonEdited) {
    if (!checkForm()) { showError(new Error('Fill in the fields marked beside them (a blank field is never sent as 0).')); return; }
    writeJson();
  }
  let body;
  try { body = JSON.parse($('#batch-json').value); } catch (e) { showError(new Error(`The batch request is not JSON: ${e.message}`)); return; }
  $('#run-batch').disabled = true;
  state.cancel = null; state.location = null;
  markPrevious('the new batch\'s replace them when it is done.');
  let location = null;
  try {
    // The text as written: the order of `vary` is the order of the grid's axes.
    let res;
    try {
      res = await fetch(`${API}/batches`, { method: 'POST', headers: { 'Content-Type': 'application/json', Accept: 'application/json' }, body: JSON.stringify(body) });
    } catch { throw new TypeError('network'); }
    const doc = await res.json();
    if (!res.ok) throw new ApiError(res.status, doc.error);
    location = res.headers.get('location');
    state.location = location;
    $('#batch-cancel').disabled = false;
    setProgress(doc);
    let done;
    // The stream ends after `end`; one cut short (a proxy's timeout) is followed again while
    // the job still runs. A job that cannot be asked for is lost, and said to be.
    for (let tries = 0; ; tries += 1) {
      let followed = null;
      try { await follow(`${location}/events`); } catch (e) { followed = e; }
      if (state.cancel) { await cancelled(); return; }
      try {
        done = await getJson(location);
      } catch (e) {
        setLost(e instanceof ApiError && e.status === 404 ? 'the server no longer holds this batch' : 'the server stopped answering during the batch');
        throw followed && !(e instanceof ApiError) ? followed : e;
      }
      if (!['queued', 'running'].includes(done.state) || tries >= 20) break;
      setProgress(done);
      await new Promise((r) => { setTimeout(r, 500); });
    }
    if (state.cancel) { await cancelled(); return; }
    setProgress(done);
    if (done.state === 'done') {
      // The CSV too, before the job is deleted: Download saves it from here.
      let csv = null;
      try { csv = await getCsv(location); } catch (e) { showError(new Error(`The table is shown, but its CSV could not be fetched: ${errorText(e)}`)); }
      showTable(done.table, csv);
    } else {
      markPrevious(`this batch ${done.state === 'failed' ? 'failed' : `ended ${done.state}`}.`);
      if (done.error) showError(new ApiError(500, done.error));
    }
    dropJob(location);
  } catch (e) {
    if (location && state.status?.state !== 'lost' && ['queued', 'running'].includes(state.status?.state)) setLost('the server stopped answering during the batch');
    showError(e);
    if (state.csv == null) markPrevious(location ? 'the last batch did not finish.' : 'the last request was refused.');
  } finally {
    $('#run-batch').disabled = false;
    $('#batch-cancel').disabled = true;
  }
}

// A finished job is deleted once its table is here: the server holds at most
// --batch-max-jobs jobs, so a dashboard that kept them would be refused after that many.
function dropJob(location) {
  deleteJson(location).catch(() => { /* it expires anyway */ });
}

/** After Cancel: the DELETE's answer (its runs_done, not the event stream's end) on the line. */
async function cancelled() {
  try {
    const s = await state.cancel;
    setProgress(s.state === 'running' || s.state === 'queued' ? { ...s, state: 'cancelled' } : s);
    if (s.table) { showTable(s.table, null); return; }
    markPrevious('the last batch was cancelled.');
  } catch (e) {
    if (e instanceof ApiError && e.status === 404) setLost('the server no longer holds this batch');
    else setLost('the server did not answer the cancel');
    showError(e);
    markPrevious('the last batch did not finish.');
  }
}

/** Reads the job's server-sent events to their end (the server closes after `end`). */
async function follow(url) {
  let res;
  try { res = await fetch(url, { headers: { Accept: 'text/event-stream' } }); } catch { throw new TypeError('network'); }
  if (!res.ok) throw new ApiError(res.status, (await res.json()).error);
  const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
  let buf = '';
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buf += value;
    let cut;
    while ((cut = buf.indexOf('\n\n')) >= 0) {
      const frame = buf.slice(0, cut); buf = buf.slice(cut + 2);
      const data = frame.split('\n').filter((l) => l.startsWith('data:')).map((l) => l.slice(5).trim()).join('\n');
      // Once cancelled, the DELETE's answer says how far it got, not these frames.
      if (data && !state.cancel) setProgress(JSON.parse(data));
    }
  }
}

function cancelBatch() {
  if (!state.location || state.cancel) return;
  $('#batch-cancel').disabled = true;
  state.cancel = deleteJson(state.location);
  state.cancel.catch(() => { /* shown by cancelled() */ });
}

// ---------------------------------------------------------------- table and plot
function showTable(t, csv) {
  state.table = t;
  state.csv = csv;
  $('#batch-table-wrap').classList.remove('stale');
  $('#plot-batch').classList.remove('stale');
  const cols = ['run', ...t.varied, ...t.outputs, 'error'];
  const shown = Math.min(t.rows, 500);
  const head = el('tr', {}, ...cols.map((c) => el('th', { scope: 'col' }, c)));
  const rows = [];
  for (let r = 0; r < shown; r += 1) {
    rows.push(el('tr', {}, ...cols.map((c) => {
      const v = t.columns[c][r];
      return el('td', {}, c === 'error' ? (v ? `${v.field ? `${v.field}: ` : ''}${v.message}` : '') : fmt(v));
    })));
  }
  const table = $('#batch-table');
  table.replaceChildren(el('thead', {}, head), el('tbody', {}, ...rows));
  $('#batch-table-note').textContent = shown < t.rows ? `First ${shown} of ${t.rows} rows; the CSV has all.` : `${t.rows} rows.`;
  const figure = $('#batch-figure');
  figure.replaceChildren(...t.outputs.map((o) => el('option', { value: o }, o)));
  $('#batch-download').disabled = csv == null;
  plot();
}

function plot() {
  const t = state.table;
  if (!t) return;
  const fig = $('#batch-figure').value;
  const [p1, p2] = t.varied;
  const y = t.columns[fig];
  const box = $('#plot-batch');
  const numeric = (p) => p && t.columns[p].every((v) => typeof v === 'number');
  const note = $('#batch-plot-note');
  note.hidden = true;
  if ($('#batch-heat').checked) {
    if (numeric(p1) && numeric(p2)) { heatMap(box, t.columns[p1], t.columns[p2], y, p1, p2, fig); return; }
    // Said in the plot area, not a toggle that silently does nothing.
    const text = [p1, p2].filter((p) => p && !numeric(p));
    const why = [...(p2 ? [] : ['the batch varies one parameter']), ...(text.length ? [`${text.join(' and ')} ${text.length > 1 ? 'are' : 'is'} not numeric`] : [])];
    note.textContent = `No heat map: it needs two numeric parameters, and ${why.join(' and ')}. Shown as ${text.includes(p1) ? 'points per value' : 'lines'} instead.`;
    note.hidden = false;
  }
  // A parameter 1 of text or objects (a scenario, a driveline kind, a section) is categorical:
  // one point per value, in the order of the runs.
  const categories = p1 && !numeric(p1) ? [...new Set(t.columns[p1].map(fmt))] : null;
  const x = !p1 ? t.columns.run : categories ? t.columns[p1].map((v) => categories.indexOf(fmt(v))) : t.columns[p1];
  const groups = new Map();
  for (let r = 0; r < t.rows; r += 1) {
    const key = p2 ? fmt(t.columns[p2][r]) : fig;
    if (!groups.has(key)) groups.set(key, { x: [], y: [] });
    groups.get(key).x.push(x[r]); groups.get(key).y.push(y[r]);
  }
  const sets = [...groups].map(([k, g], i) => ({ label: p2 ? `${p2} = ${k}` : k, x: g.x, y: g.y, color: COLORS[i % COLORS.length], points: !!categories, size: categories ? 9 : undefined }));
  box.replaceChildren();
  state.plot = new XYPlot(box, { title: `${fig} over ${p1 || 'run'}`, xLabel: p1 || 'run', yLabel: fig, height: 300, categories });
  state.plot.set(sets);
  if (!(y || []).some((v) => v != null && Number.isFinite(v))) {
    note.textContent = `No run has a value of ${fig}${t.columns.error.some((e) => e) ? ' (see the errors in the table)' : ''}: nothing to draw.`;
    note.hidden = false;
  }
}

/** A heat map on a canvas: p1 across, p2 up, the figure as colour (grey where missing). */
function heatMap(box, xs, ys, vs, p1, p2, fig) {
  const ux = [...new Set(xs)].sort((a, b) => a - b);
  const uy = [...new Set(ys)].sort((a, b) => a - b);
  const finite = vs.filter((v) => v != null && Number.isFinite(v));
  const lo = Math.min(...finite); const hi = Math.max(...finite);
  const w = Math.max(300, box.clientWidth || 600); const h = 300; const pad = { l: 70, r: 90, t: 24, b: 40 };
  const canvas = el('canvas', { width: w, height: h, role: 'img', 'aria-label': `${fig} over ${p1} and ${p2}` });
  const g = canvas.getContext('2d');
  const cw = (w - pad.l - pad.r) / ux.length; const ch = (h - pad.t - pad.b) / uy.length;
  const color = (v) => {
    if (v == null || !Number.isFinite(v)) return '#ccc';
    const s = hi > lo ? (v - lo) / (hi - lo) : 0.5;
    return `hsl(${240 - 240 * s}, 70%, 50%)`;
  };
  for (let r = 0; r < vs.length; r += 1) {
    g.fillStyle = color(vs[r]);
    g.fillRect(pad.l + ux.indexOf(xs[r]) * cw, h - pad.b - (uy.indexOf(ys[r]) + 1) * ch, Math.ceil(cw), Math.ceil(ch));
  }
  g.fillStyle = '#222'; g.font = '12px sans-serif';
  g.fillText(`${fig}`, pad.l, 14);
  g.fillText(`${p1}: ${fmt(ux[0])} … ${fmt(ux.at(-1))}`, pad.l, h - 12);
  g.save(); g.translate(14, h - pad.b); g.rotate(-Math.PI / 2); g.fillText(`${p2}: ${fmt(uy[0])} … ${fmt(uy.at(-1))}`, 0, 0); g.restore();
  for (let i = 0; i <= 10; i += 1) {
    g.fillStyle = color(lo + (hi - lo) * (i / 10));
    g.fillRect(w - pad.r + 16, h - pad.b - (i + 1) * ((h - pad.t - pad.b) / 11), 16, (h - pad.t - pad.b) / 11 + 1);
  }
  g.fillStyle = '#222';
  g.fillText(fmt(hi), w - pad.r + 36, pad.t + 10); g.fillText(fmt(lo), w - pad.r + 36, h - pad.b);
  box.replaceChildren(canvas);
  state.plot = { lengths: () => ({ cells: finite.length }) };
}

// The CSV the server wrote for this table (fetched before its job was deleted).
function downloadCsv() {
  if (state.csv == null) return;
  const blob = new Blob([state.csv], { type: 'text/csv' });
  const a = el('a', { href: URL.createObjectURL(blob), download: 'gncvt-batch.csv' });
  document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

// ---------------------------------------------------------------- wiring
async function init() {
  if (!$('#view-batch')) return;
  $('#tab-batch').addEventListener('click', () => select(true));
  for (const t of document.querySelectorAll('[role="tab"]')) {
    if (t.id !== 'tab-batch') t.addEventListener('click', () => select(false));
  }
  const [defaults, spec] = await Promise.all([getJson(`${API}/defaults`), getJson(new URL('openapi.json', new URL('.', location.href)).pathname)]);
  state.figures = Object.keys(spec.components.schemas.Summary.properties);
  buildEditor(Object.keys(defaults.scenarios), state.figures);
  $('#run-batch').addEventListener('click', runBatch);
  $('#batch-cancel').addEventListener('click', cancelBatch);
  $('#batch-figure').addEventListener('change', plot);
  $('#batch-heat').addEventListener('change', plot);
  $('#batch-download').addEventListener('click', downloadCsv);
  $('#run-batch').disabled = false;
}

init().catch((e) => showError(e));
