// gncvt dashboard: simulation view (REST and live WebSocket runs) and the fit view.
import { ApiError, apiBase, errorText, getJson, liveUrl, postJson } from './api.js';
import { COLORS, TimePlot, runsOf } from './plots.js';
import { initFit } from './fit.js';
import { initCompare } from './compare.js';
import { previewCycle } from './cycles.js';

const $ = (sel) => document.querySelector(sel);
const API = apiBase();
const RPM = 60 / (2 * Math.PI);
const KMH = 3.6;

const state = {
  defaults: null,   // GET /defaults
  result: null,     // last finished result document {signals, summary, diagnostics, scenario, ...}
  cols: null,       // signals being shown (live: growing)
  tEnd: null,
  ws: null,
  paused: false,
  lastRequest: null,
  runs: 0,
  cycles: [],       // GET /cycles
  view: { tc: false, trace: false }, // which optional series the plots show (set per run)
  shown: null,      // {label, summary, diagnostics, stale}: the result on screen
};

// ---------------------------------------------------------------- debug hook for tests
window.gncvtDebug = Object.assign(window.gncvtDebug || {}, {
  state,
  plots: () => Object.fromEntries(Object.entries(plots).map(([k, p]) => [k, p.lengths()])),
  summary: () => state.result?.summary ?? null,
  lastRequest: () => state.lastRequest,
  // The columns of the latest run: none while a new run has not sent its first samples.
  column: (name) => (state.pending ? null : state.cols?.[name] ?? null),
  shown: () => state.shown,
  modeRuns: () => modeRuns(),
  uplot: (name) => plots[name]?.u ?? null,
});

// ---------------------------------------------------------------- driveline modes (MODEL §11)
// The speed plot's background band: the GN-CVT's mode (§11), or on a TC-CVT run (whose `mode`
// is always 2 by CONTRACT) the lock-up clutch (§13), converter or locked. One table per
// driveline gives the canvas fill and the legend swatch, so they cannot disagree.
const BANDS = {
  gn: {
    sig: 'mode', title: 'Mode band:',
    values: {
      0: { label: 'Low', fill: 'rgba(31, 95, 191, 0.09)' },
      1: { label: 'overlap', fill: 'rgba(233, 162, 59, 0.38)' },
      2: { label: 'High', fill: 'rgba(42, 157, 143, 0.16)' },
    },
  },
  tc: {
    sig: 'lockup', title: 'Lock-up band:',
    values: {
      0: { label: 'converter', fill: 'rgba(233, 162, 59, 0.16)' },
      1: { label: 'lock-up', fill: 'rgba(42, 157, 143, 0.16)' },
    },
  },
};
const currentBand = () => (state.view.tc ? BANDS.tc : BANDS.gn);
const bandSpec = (b) => ({ sig: b.sig, fills: Object.fromEntries(Object.entries(b.values).map(([v, m]) => [v, m.fill])) });

function modeRuns() {
  const b = currentBand();
  return runsOf(state.cols?.time_s, state.cols?.[b.sig])
    .map((r) => ({ mode: r.value, label: b.values[r.value]?.label ?? `${b.sig} ${r.value}`, t0: r.t0, t1: r.t1 }));
}

// The band's key (title and swatches), for the driveline being viewed.
function renderModeKeys() {
  const b = currentBand();
  const box = $('#mode-keys');
  box.textContent = '';
  const title = document.createElement('span');
  title.className = 'mode-key';
  title.textContent = b.title;
  box.append(title);
  for (const [v, m] of Object.entries(b.values)) {
    const key = document.createElement('span');
    key.className = 'mode-key';
    const sw = document.createElement('i');
    sw.className = 'swatch';
    sw.dataset.mode = v;
    sw.style.background = m.fill;
    key.append(sw, m.label);
    box.append(key);
  }
}

// The legend line below the speed plot: each run of a mode with its time span.
const MAX_RUNS_LISTED = 12;
function renderModeBand() {
  const box = $('#mode-runs');
  const runs = modeRuns();
  box.textContent = '';
  for (const [i, r] of runs.slice(0, MAX_RUNS_LISTED).entries()) {
    if (i) box.append(' → ');
    const span = document.createElement('span');
    span.className = 'run';
    span.dataset.mode = r.label;
    span.dataset.t0 = String(r.t0);
    span.dataset.t1 = String(r.t1);
    span.textContent = `${r.label} ${fmtNum(r.t0)}–${fmtNum(r.t1)} s`;
    box.append(span);
  }
  if (runs.length > MAX_RUNS_LISTED) box.append(` → … (${runs.length - MAX_RUNS_LISTED} more)`);
}

// ---------------------------------------------------------------- parameters
const PARAMS = [
  ['parameters.vehicle.mass_kg', 'Vehicle mass', 'kg'],
  ['parameters.vehicle.wheel_radius_m', 'Wheel radius', 'm'],
  ['parameters.vehicle.final_drive_ratio', 'Final drive ratio', '–'],
  ['parameters.vehicle.grade_rad', 'Road grade', 'rad'],
  ['parameters.transmission.planetary_ratio', 'Planetary ratio', '–'],
  ['parameters.transmission.chain_ratio', 'Chain ratio', '–'],
  ['parameters.variator.ratio_min', 'Variator ratio min', '–'],
  ['parameters.variator.ratio_max', 'Variator ratio max', '–'],
  // The slip control (GN-CVT) and the TC-CVT's own clamping and lock-up (MODEL §13): each
  // shows with its driveline; a value set on the other driveline's row is still sent.
  ['parameters.controller.slip_setpoint', 'Slip setpoint', '– (fraction)', 'gn_cvt'],
  ['parameters.controller.slip_gain_n', 'Slip gain', 'N', 'gn_cvt'],
  ['parameters.controller.clamp_force_min_n', 'Clamp force min', 'N', 'gn_cvt'],
  ['parameters.tc_cvt_control.safety_factor', 'Clamping safety factor', '–', 'tc_cvt'],
  ['parameters.tc_cvt_control.belt_capacity_share', 'Belt protection budget (share of capacity)', '–', 'tc_cvt'],
  ['parameters.tc_cvt_control.clamp_force_min_n', 'Clamp force min', 'N', 'tc_cvt'],
  ['parameters.torque_converter.lockup_capacity_nm', 'Lock-up capacity', 'N m', 'tc_cvt'],
  ['parameters.controller.clamp_force_max_n', 'Clamp force max', 'N'],
  ['parameters.engine.inertia_kg_m2', 'Engine inertia', 'kg m²'],
  ['parameters.sensor.slip_noise_std', 'Slip sensor noise σ', '–', 'gn_cvt'],
  ['sample_interval_s', 'Sample interval', 's'],
  ['t_end_s', 'Run to (blank = scenario)', 's'],
];

// Fields that may be negative (no decimal keypad, which lacks a minus sign on some phones).
const NEGATIVE_OK = new Set(['parameters.vehicle.grade_rad']);

const getPath = (obj, path) => path.split('.').reduce((o, k) => (o == null ? undefined : o[k]), obj);
function setPath(obj, path, value) {
  const keys = path.split('.');
  let o = obj;
  for (const k of keys.slice(0, -1)) o = (o[k] ??= {});
  o[keys.at(-1)] = value;
}

function defaultOf(path) {
  const d = state.defaults;
  if (path === 't_end_s') return null;
  if (path === 'sample_interval_s') return d.sample_interval_s;
  return getPath(d, path);
}

function buildParamFields() {
  const box = $('#param-fields');
  box.textContent = '';
  for (const [path, label, unit, driveline] of PARAMS) {
    const id = `p-${path.replace(/[^a-z0-9]+/gi, '-')}`;
    const div = document.createElement('div');
    div.className = 'param';
    if (driveline) div.dataset.driveline = driveline;
    const def = defaultOf(path);
    // Text, not type=number: Chromium's number input silently drops what it cannot parse
    // ("0,31" becomes 031, "1e" becomes blank); the text is checked here instead (checkNumber).
    div.innerHTML = `<label for="${id}">${label} <span class="unit">${unit}</span></label>
      <input type="text" autocomplete="off" spellcheck="false" id="${id}" data-field="${path}" data-testid="param-${path.replace(/^parameters\./, '')}">
      <span class="field-error" data-error-for="${path}"></span>`;
    const input = div.querySelector('input');
    input.dataset.label = label;
    if (!NEGATIVE_OK.has(path)) input.inputMode = 'decimal';
    input.value = def ?? '';
    input.placeholder = def == null ? 'not set' : `default ${def}`;
    box.append(div);
  }
  showDrivelineParams();
}

// The key parameters of the picked driveline (rows without one apply to both).
function showDrivelineParams() {
  const kind = $('#driveline').value;
  for (const div of document.querySelectorAll('#param-fields [data-driveline]')) div.hidden = div.dataset.driveline !== kind;
}

// ---------------------------------------------------------------- custom scenario editor
const STEP_COLS = [
  ['t_s', 'number'], ['ramp_s', 'number'], ['engine_speed_setpoint_rad_s', 'number'],
  ['torque_out_demand_nm', 'number'], ['brake', 'brake'], ['slip_setpoint', 'number'],
];

const STEP_WORDS = {
  t_s: 'time', ramp_s: 'ramp', engine_speed_setpoint_rad_s: 'engine setpoint', torque_out_demand_nm: 'demand',
  brake: 'brake', slip_setpoint: 'slip setpoint',
};

function brakeText(v) {
  if (v === true) return 'on';
  if (v === false) return 'off';
  return v == null ? '' : String(v);
}

function addStepRow(step, index) {
  const tr = document.createElement('tr');
  const prefix = index === 'initial' ? 'scenario.initial' : `scenario.steps[${index}]`;
  for (const [key] of STEP_COLS) {
    const td = document.createElement('td');
    if (index === 'initial' && (key === 't_s' || key === 'ramp_s')) {
      td.innerHTML = key === 't_s' ? '<span class="hint">initial</span>' : '';
      tr.append(td);
      continue;
    }
    const input = document.createElement('input');
    const engine = key === 'engine_speed_setpoint_rad_s';
    input.type = 'text';
    input.autocomplete = 'off';
    input.spellcheck = false;
    if (engine) input.setAttribute('list', 'engine-choices');
    if (key !== 'brake' && key !== 'torque_out_demand_nm') input.inputMode = 'decimal';
    input.dataset.key = key;
    input.dataset.field = `${prefix}.${key}`;
    input.setAttribute('aria-label', `${index === 'initial' ? 'initial' : `step ${index + 1}`} ${key}`);
    input.dataset.label = `${index === 'initial' ? 'Initial setpoints' : `Step ${index + 1}`}: ${STEP_WORDS[key]}`;
    const v = step[key];
    input.value = key === 'brake' ? brakeText(v) : (v ?? '');
    td.append(input);
    if (key === 'engine_speed_setpoint_rad_s') {
      const rpm = document.createElement('span');
      rpm.className = 'rpm';
      const show = () => {
        const raw = input.value.trim();
        rpm.textContent = raw === '' ? '' : /^auto$/i.test(raw) ? 'operating line' : `${Math.round(+raw * RPM)} rpm`;
      };
      input.addEventListener('input', show); show();
      td.append(rpm);
    }
    const err = document.createElement('span');
    err.className = 'field-error';
    err.dataset.errorFor = `${prefix}.${key}`;
    td.append(err);
    tr.append(td);
  }
  const td = document.createElement('td');
  if (index !== 'initial') {
    const rm = document.createElement('button');
    rm.type = 'button'; rm.textContent = '×'; rm.setAttribute('aria-label', `remove step ${index + 1}`);
    rm.addEventListener('click', () => { const sc = readCustom(); sc.steps.splice(index, 1); fillCustom(sc); });
    td.append(rm);
  }
  tr.append(td);
  tr.dataset.row = String(index);
  $('#steps-body').append(tr);
}

function fillCustom(sc) {
  $('#custom-t-end').value = sc.t_end_s ?? '';
  $('#custom-modes').value = sc.modes === 'low_only' ? 'low_only' : 'auto';
  $('#steps-body').textContent = '';
  addStepRow(sc.initial || {}, 'initial');
  (sc.steps || []).forEach((s, i) => addStepRow(s, i));
}

// A cell's value; blank = unchanged (undefined). With `problems` (an array) a cell that is no
// valid entry is reported there and read as undefined; without it (editing: add or remove a
// row) the text is kept as it is.
function readCell(input, problems) {
  const raw = input.value.trim();
  if (raw === '') return undefined;
  if (input.dataset.key === 'brake') {
    if (/^(on|true|yes)$/i.test(raw)) return true;
    if (/^(off|false|no)$/i.test(raw)) return false;
  }
  if (input.dataset.key === 'engine_speed_setpoint_rad_s' && /^auto$/i.test(raw)) return 'auto';
  if (!problems) return asTyped(raw);
  const extra = input.dataset.key === 'brake' ? ' (on, off or a level 0–1)' : input.dataset.key === 'engine_speed_setpoint_rad_s' ? ' (rad/s or auto)' : '';
  const v = checkNumber(input, problems, extra);
  return v === null ? undefined : v;
}

function readCustom(problems) {
  const tEnd = $('#custom-t-end');
  const rawEnd = tEnd.value.trim();
  // Blank "Run to" is not set: omitted (the request's own t_end_s, or a trace's end, applies).
  const end = problems ? checkNumber(tEnd, problems) : (rawEnd === '' ? null : asTyped(rawEnd));
  const sc = { name: 'custom', ...(end == null ? {} : { t_end_s: end }), modes: $('#custom-modes').value, initial: {}, steps: [] };
  for (const tr of $('#steps-body').children) {
    const row = tr.dataset.row;
    const obj = {};
    for (const input of tr.querySelectorAll('input')) {
      const v = readCell(input, problems);
      if (v !== undefined) obj[input.dataset.key] = v;
    }
    if (row === 'initial') sc.initial = obj;
    else sc.steps.push({ t_s: obj.t_s ?? 0, ...obj });
  }
  return sc;
}

// ---------------------------------------------------------------- scenario picker
// The named scenarios come from GET /defaults; these words only describe the ones we know.
// Short words for the picker (its closed box is about 265 px wide: nothing cut off), longer
// ones for the hint under it.
const SCENARIO_WORDS = {
  paper_fig8: 'stall and launch (Fig. 8)',
  reverse_launch: '−400 N m demand',
  full_launch: 'upshift, 4500 rpm',
  full_launch_auto: 'upshift, auto rpm',
  kickdown: 'power-cap demand',
  launch_and_stop: 'launch, then stop',
  stall_compare: 'for Compare',
};
const SCENARIO_HINTS = {
  full_launch_auto: 'Launch with an upshift, engine speed on the operating line',
  launch_and_stop: 'Launch to about 80 km/h, then brake to rest (an upshift and a downshift)',
  stall_compare: 'Stall, then launch: made for Compare GN ⇄ TC',
};
const SCENARIO_ORDER = ['paper_fig8', 'reverse_launch', 'full_launch', 'full_launch_auto', 'kickdown', 'launch_and_stop'];
let customEdited = false;

function buildScenarioPicker() {
  const sel = $('#scenario');
  const names = Object.keys(state.defaults.scenarios || {});
  const rank = (n) => { const i = SCENARIO_ORDER.indexOf(n); return i < 0 ? SCENARIO_ORDER.length : i; };
  names.sort((a, b) => rank(a) - rank(b) || a.localeCompare(b));
  const keep = sel.value;
  sel.textContent = '';
  for (const name of [...names, 'custom']) {
    const o = document.createElement('option');
    o.value = name;
    o.textContent = name === 'custom' ? 'custom — edit the setpoint table' : `${name}${SCENARIO_WORDS[name] ? ` — ${SCENARIO_WORDS[name]}` : ''}`;
    sel.append(o);
  }
  sel.value = names.includes(keep) ? keep : (names[0] ?? 'custom');
  describeScenario();
}

// One line under the picker: length, modes, and whether the engine speed is automatic.
function describeScenario() {
  const name = $('#scenario').value;
  const sc = state.defaults?.scenarios?.[name];
  const hint = $('#scenario-hint');
  if (!sc) { hint.textContent = name === 'custom' ? 'Your own setpoint table, below.' : ''; return; }
  const points = [sc.initial || {}, ...(sc.steps || [])];
  const auto = points.some((p) => p.engine_speed_setpoint_rad_s === 'auto');
  const modes = sc.modes === 'low_only' ? 'Low mode only' : 'Low ⇄ High shifts';
  const words = SCENARIO_HINTS[name] ? `${SCENARIO_HINTS[name]}: ` : '';
  hint.textContent = `${words}${fmtNum(sc.t_end_s)} s, ${(sc.steps || []).length} steps, ${modes}${auto ? ', auto engine speed' : ''}.`;
}

// ---------------------------------------------------------------- Low-only scenarios
// A scenario with modes "low_only" (paper_fig8, reverse_launch, or a custom one) needs the
// GN-CVT's Low mode: the TC-CVT has none and the service refuses it there. While one is
// picked, tc_cvt and Compare are off, and a note under the driveline picker says why.
function lowOnlyScenario() {
  const sel = $('#scenario').value;
  if (sel === 'custom') return $('#custom-modes').value === 'low_only' ? 'This custom scenario (modes low_only)' : null;
  return state.defaults?.scenarios?.[sel]?.modes === 'low_only' ? sel : null;
}

const TC_TEXT = 'tc_cvt — torque converter + CVT';
function applyLowOnly() {
  const name = lowOnlyScenario();
  const dl = $('#driveline');
  const tc = dl.querySelector('option[value="tc_cvt"]');
  let switched = false;
  if (name && dl.value === 'tc_cvt') { dl.value = 'gn_cvt'; showDrivelineParams(); switched = true; }
  tc.disabled = Boolean(name);
  tc.textContent = name ? `${TC_TEXT} — not for ${name === $('#scenario').value ? name : 'this scenario'}: Low mode only` : TC_TEXT;
  const why = name ? `${name} runs in Low mode only (modes: low_only), which the TC-CVT does not have` : '';
  tc.title = name ? `${why}.` : 'The baseline: torque converter with lock-up, then the same CVT';
  dl.title = name ? `tc_cvt is off: ${why}.` : '';
  const cmp = $('#run-compare');
  cmp.title = name ? `Compare is off: ${why}. Pick stall_compare to compare the drivelines.` : 'Run this request on both drivelines';
  const note = $('#lowonly-note');
  note.hidden = !name;
  note.textContent = '';
  if (name) {
    note.append(`${why}: tc_cvt and Compare are off for it${switched ? ', and the driveline went back to gn_cvt' : ''}. `);
    if (state.defaults?.scenarios?.stall_compare) {
      const b = document.createElement('button');
      b.type = 'button'; b.className = 'link'; b.dataset.testid = 'lowonly-use-stall'; b.textContent = 'Pick stall_compare';
      note.append(b, ' to compare GN-CVT and TC-CVT.');
    }
  }
  refreshControls();
}

// ---------------------------------------------------------------- drive cycles
// Picking a cycle picks the scenario cycle_<name>; the picker follows the scenario picker back.
// A cycle is long (up to 1800 s), so it is sampled every 0.1 s unless the sample interval was
// edited (the summary does not depend on the output grid).
// The service's default grid on a speed trace (GET /api/v1/defaults).
let CYCLE_SAMPLE_S = 0.1;
let cycleCoarsened = false;

async function loadCycles() {
  try {
    state.cycles = await getJson(`${API}/cycles`);
  } catch (e) {
    state.cycles = [];
    $('#cycle-hint').textContent = `cannot list the drive cycles: ${e.message}`;
    return;
  }
  const sel = $('#cycle');
  for (const c of state.cycles) {
    const o = document.createElement('option');
    o.value = c.name;
    // Short enough for the picker's width (the 340 px column); the rest is in the hint below
    // and in the option's title.
    o.textContent = `${c.name} — ${fmtNum(+(c.duration_s / 60).toFixed(1))} min, ${fmtNum(c.distance_m / 1000)} km`;
    o.title = `${c.name}: ${fmtNum(c.duration_s)} s, ${fmtNum(c.distance_m / 1000)} km, max ${fmtNum(c.speed_max_m_s * KMH)} km/h`;
    sel.append(o);
  }
  syncCycle();
}

function syncCycle() {
  const sc = $('#scenario').value;
  const c = sc.startsWith('cycle_') ? state.cycles.find((x) => `cycle_${x.name}` === sc) : null;
  $('#cycle').value = c ? c.name : '';
  const si = document.querySelector('[data-field="sample_interval_s"]');
  const dt = state.defaults?.sample_interval_s;
  if (c && si && +si.value === dt) { si.value = String(CYCLE_SAMPLE_S); cycleCoarsened = true; }
  if (!c && si && cycleCoarsened && +si.value === CYCLE_SAMPLE_S) si.value = String(dt);
  if (!c) cycleCoarsened = false;
  previewCycle($('#cycle-preview'), API, c?.name, $('#unit-kmh').checked).catch((e) => { $('#cycle-hint').textContent = `cannot load the trace: ${e.message}`; });
  $('#cycle-hint').textContent = c
    ? `${c.name}: ${fmtNum(c.duration_s)} s, ${fmtNum(c.distance_m / 1000)} km, max ${fmtNum(c.speed_max_m_s * KMH)} km/h; the driver model follows the trace (drawn behind the vehicle speed)${cycleCoarsened ? `, sampled every ${CYCLE_SAMPLE_S} s` : ''}.`
    : '';
}

// ---------------------------------------------------------------- request
// A plain decimal number as typed ("1500", "-0.02", ".5", "2e-3"); no comma, no unit.
const NUMBER_RE = /^[+-]?(\d+\.?\d*|\.\d+)(e[+-]?\d+)?$/i;

// Unchecked text kept as typed while a table is edited: its number if it is one, else the text.
function asTyped(raw) {
  const n = Number(raw);
  return NUMBER_RE.test(raw) && Number.isFinite(n) ? n : raw;
}

/** Thrown by buildRequest when a field holds no valid number: nothing is sent. */
class InvalidInput extends Error {
  constructor(problems) {
    super(problems.map((p) => p.message).join(' '));
    this.problems = problems;
  }
}

const fieldLabel = (input) => input.dataset.label || input.getAttribute('aria-label') || input.dataset.field;

// The number in a text field: null when blank (not set), else a finite number within the
// field's declared min/max; anything else is reported in `problems` (and read as null).
function checkNumber(input, problems, extra = '') {
  const raw = input.value.trim();
  if (raw === '') return null;
  const label = fieldLabel(input);
  const bad = (why) => { problems.push({ input, field: input.dataset.field, label, message: `${label}: ${why}` }); return null; };
  if (!NUMBER_RE.test(raw)) {
    if (/^[+-]?\d*,\d+$/.test(raw)) return bad(`“${raw}” is not a number; write the decimal with a point (${raw.replace(',', '.')}).`);
    return bad(`“${raw}” is not a number${extra}.`);
  }
  const v = Number(raw);
  if (!Number.isFinite(v)) return bad(`“${raw}” is too large to be a number.`);
  const min = input.getAttribute('min'); const max = input.getAttribute('max');
  if (min != null && v < +min) return bad(`${raw} is below the least value allowed, ${min}.`);
  if (max != null && v > +max) return bad(`${raw} is above the greatest value allowed, ${max}.`);
  if (input.dataset.minExcl != null && !(v > +input.dataset.minExcl)) return bad(`${raw} must be greater than ${input.dataset.minExcl}.`);
  return v;
}

// The simulation request from the form. Every field is checked here first: a field that
// holds no valid number throws InvalidInput (nothing is sent, no value is replaced). A blank
// field is not set: omitted, so the default (or the scenario's own value) applies.
function buildRequest() {
  const problems = [];
  const sel = $('#scenario').value;
  const req = { scenario: sel === 'custom' ? readCustom(problems) : sel };
  for (const [path] of PARAMS) {
    const input = document.querySelector(`[data-field="${path}"]`);
    const v = checkNumber(input, problems);
    if (v == null || v === defaultOf(path)) continue;
    setPath(req, path, v);
  }
  setPath(req, 'parameters.driveline.kind', $('#driveline').value);
  if (problems.length) throw new InvalidInput(problems);
  return req;
}

// The pace of a live run: null when blank (as fast as possible), else checked like any field.
function readPace() {
  const problems = [];
  const pace = checkNumber($('#pace'), problems);
  if (problems.length) throw new InvalidInput(problems);
  return pace;
}

// ---------------------------------------------------------------- errors beside fields
// Each message is shown once: beside the field it is about (that field marked invalid and
// described by it), with a short pointer in the status line; a message about no field goes
// in the status line, or, when long, in the error box under it.
function clearErrors() {
  for (const el of document.querySelectorAll('#view-sim [data-error-for]')) el.textContent = '';
  for (const el of document.querySelectorAll('#view-sim [aria-invalid]')) el.removeAttribute('aria-invalid');
  for (const el of document.querySelectorAll('#view-sim [data-described]')) { el.removeAttribute('aria-describedby'); delete el.dataset.described; }
  $('#sim-errors').hidden = true;
  $('#sim-errors').textContent = '';
}

// The control of a field and its error slot; when that control is hidden (scenario.modes of a
// named scenario lives in the closed custom editor) the nearest visible one up the path.
function fieldControl(field) {
  for (let f = field; f; f = f.includes('.') ? f.slice(0, f.lastIndexOf('.')) : null) {
    const input = document.querySelector(`#view-sim [data-field="${CSS.escape(f)}"]`);
    const slot = document.querySelector(`#view-sim [data-error-for="${CSS.escape(f)}"]`);
    if (input && slot && input.getClientRects().length) return { f, input, slot };
  }
  return null;
}

let slotIds = 0;
function markField(input, slot, message) {
  input.setAttribute('aria-invalid', 'true');
  slot.textContent = message;
  slot.id ||= `field-error-${++slotIds}`;
  if (!input.hasAttribute('aria-describedby')) { input.setAttribute('aria-describedby', slot.id); input.dataset.described = '1'; }
}

const LONG_MESSAGE = 110;
// Shows an error of the service (or the network) once; returns the short status text it set.
function showError(err, what = 'The run') {
  let field = err.field || null;
  if (field?.startsWith('request.')) field = field.slice('request.'.length);
  const message = err instanceof ApiError ? err.message : errorText(err);
  const ctl = field && fieldControl(field);
  let short;
  if (ctl) {
    markField(ctl.input, ctl.slot, ctl.f === field ? message : `${field}: ${message}`);
    ctl.input.focus();
    short = `error: ${what} was refused; see the message beside ${fieldLabel(ctl.input)}.`;
  } else if (message.length > LONG_MESSAGE) {
    const box = $('#sim-errors');
    const p = document.createElement('p');
    p.textContent = field ? `${field}: ${message}` : message;
    box.append(p);
    box.hidden = false;
    short = `error: ${what} failed; see the message below.`;
  } else {
    short = `error: ${field ? `${field}: ` : ''}${message}`;
  }
  setStatus(short, true);
  return short;
}

// Fields that hold no valid number: each marked, its message beside it; nothing was sent.
function showInvalid(e, what = 'The run') {
  for (const p of e.problems) {
    const slot = document.querySelector(`#view-sim [data-error-for="${CSS.escape(p.field)}"]`);
    if (slot) markField(p.input, slot, p.message);
  }
  const names = [...new Set(e.problems.map((p) => p.label))];
  const first = e.problems[0].input;
  if (first.getClientRects().length) first.focus();
  const short = `error: ${what} was not sent: ${names.length === 1 ? `${names[0]} holds` : `${names.join(', ')} hold`} no valid number (see beside the field).`;
  setStatus(short, true);
  return short;
}

// The status line shows every change at once; the screen-reader copy (a polite live region)
// says state changes at once and the running progress at most every 3 s.
let announcedAt = 0;
let announceTimer = null;
function setStatus(text, bad = false, progress = false) {
  const el = $('#status');
  el.textContent = text;
  el.classList.toggle('bad', bad);
  const sr = $('#status-sr');
  clearTimeout(announceTimer);
  const now = performance.now();
  if (!progress) { sr.textContent = text; announcedAt = now; return; }
  const wait = announcedAt + 3000 - now;
  if (wait <= 0) { sr.textContent = text; announcedAt = now; } else announceTimer = setTimeout(() => { sr.textContent = $('#status').textContent; announcedAt = performance.now(); }, wait);
}

// The run bar's progress bar (role=progressbar): a live run's simulated time of its end
// (aria-valuenow in %, the seconds in aria-valuetext); while a REST run or a comparison goes,
// indeterminate (no aria-valuenow); hidden before the first run and after a REST run.
function setProgress(mode, simulated, tEnd) {
  const el = $('#run-progress');
  el.classList.toggle('indeterminate', mode === 'busy');
  el.classList.toggle('ended', mode === 'ended');
  if (mode === 'hidden') { el.hidden = true; return; }
  el.hidden = false;
  if (mode === 'busy') {
    el.removeAttribute('aria-valuenow');
    el.setAttribute('aria-valuetext', 'running');
    el.style.removeProperty('--p');
    return;
  }
  const frac = tEnd > 0 && Number.isFinite(simulated) ? Math.min(1, Math.max(0, simulated / tEnd)) : 0;
  const pct = Math.round(frac * 1000) / 10;
  el.setAttribute('aria-valuenow', String(pct));
  el.setAttribute('aria-valuetext', tEnd > 0 ? `${fmtNum(simulated)} of ${fmtNum(tEnd)} s simulated (${pct} %)${mode === 'ended' ? ', ended' : ''}` : 'starting');
  el.style.setProperty('--p', `${pct}%`);
}

// ---------------------------------------------------------------- plots
const speedK = () => ($('#unit-rpm').checked ? RPM : 1);
// g/s to L/h with the fuel density of the run (a request may override it).
function lPerHPerGPerS() {
  const rho = getPath(state.lastRequest, 'parameters.fuel.density_kg_l') ?? state.defaults?.parameters?.fuel?.density_kg_l ?? 0.745;
  return 3.6 / rho;
}
const vehK = () => ($('#unit-kmh').checked ? KMH : 1);

function plotSpecs() {
  const rpm = $('#unit-rpm').checked; const kmh = $('#unit-kmh').checked;
  return {
    speeds: {
      // The least spans shown: all-zero first frames of a live run get 0–100 rpm and
      // 0–10 km/h, not uPlot's 0–100 of anything (likewise below).
      title: 'Speeds', yLabel: rpm ? 'rpm' : 'rad/s', y2Label: kmh ? 'km/h' : 'm/s', yMinSpan: rpm ? 100 : 10, y2MinSpan: kmh ? 10 : 3,
      series: [
        { label: `engine ω_e [${rpm ? 'rpm' : 'rad/s'}]`, sig: 'engine_speed_rad_s', color: COLORS[0], k: speedK },
        { label: 'engine setpoint', sig: 'engine_speed_setpoint_rad_s', color: COLORS[0], dash: [6, 4], k: speedK },
        { label: 'turbine ω_t', sig: 'turbine_speed_rad_s', color: COLORS[4], dash: [3, 3], k: speedK, tc: true },
        { label: `output ω_out [${rpm ? 'rpm' : 'rad/s'}]`, sig: 'output_speed_rad_s', color: COLORS[1], k: speedK },
        // The drive-cycle trace, drawn before (behind) the vehicle speed.
        { label: 'trace v_ref', sig: 'vehicle_speed_target_m_s', color: '#9aa5b1', width: 3.5, scale: 'y2', k: vehK, trace: true },
        { label: `vehicle v [${kmh ? 'km/h' : 'm/s'}]`, sig: 'vehicle_speed_m_s', color: COLORS[2], scale: 'y2', k: vehK },
      ],
      band: bandSpec(currentBand()),
    },
    slip: {
      // μ_eff on the right axis, drawn in its colour; the ± setpoints told apart by colour and
      // dash (their legend swatches too: dashed and dotted).
      title: 'Slip', yLabel: 'slip [%]', y2Label: 'μ_eff (right axis)', y2Color: COLORS[4], yMinSpan: 1, y2MinSpan: 0.05,
      series: [
        { label: 'slip [%]', sig: 'slip', color: COLORS[1], k: 100 },
        { label: 'setpoint [%]', sig: 'slip_setpoint', gn: true, color: COLORS[5], dash: [6, 4], k: 100 },
        { label: '−setpoint [%]', sig: 'slip_setpoint', gn: true, color: '#8a939d', dash: [2, 3], k: -100 },
        { label: 'μ_eff [–, right axis]', sig: 'mu_eff', color: COLORS[4], scale: 'y2' },
      ],
    },
    torques: {
      title: 'Torques', yLabel: 'N m', yMinSpan: 10,
      series: [
        { label: 'T_out', sig: 'torque_out_nm', color: COLORS[0], width: 2 },
        { label: 'T_out demand', sig: 'torque_out_demand_nm', color: COLORS[0], dash: [6, 4] },
        { label: 'T_engine', sig: 'torque_engine_nm', color: COLORS[3] },
        { label: 'T_sec', sig: 'torque_secondary_nm', color: COLORS[1] },
        { label: 'T_pri', sig: 'torque_primary_nm', color: COLORS[2] },
        { label: 'T_C1 (clutch)', sig: 'torque_clutch_c1_nm', color: COLORS[4] },
        { label: 'T_C2 (clutch)', sig: 'torque_clutch_c2_nm', color: COLORS[7] },
        { label: 'T_pump', sig: 'torque_pump_nm', color: COLORS[5], tc: true },
        { label: 'T_turbine', sig: 'torque_turbine_nm', color: COLORS[6], tc: true },
        { label: 'T_lock-up', sig: 'torque_lockup_nm', color: COLORS[4], tc: true },
        // Off at first (click its legend entry): its plateau would squash the torques' scale.
        { label: 'lock-up capacity', sig: 'capacity_lockup_nm', color: COLORS[4], dash: [2, 4], tc: true, show: false },
      ],
    },
    accel: {
      title: 'Vehicle acceleration', yLabel: 'm/s²', yMinSpan: 0.5,
      series: [{ label: 'a [m/s²]', sig: 'vehicle_accel_m_s2', color: COLORS[2] }],
    },
    ratio: {
      title: 'Variator ratios', yLabel: '–', yMinSpan: 0.1,
      series: [
        { label: 'r_w (speed)', sig: 'ratio_speed', color: COLORS[0] },
        { label: 'r_G (geometric)', sig: 'ratio_geometric', color: COLORS[1], dash: [6, 4] },
        { label: 'lock-up (0/1)', sig: 'lockup', color: COLORS[4], tc: true },
      ],
    },
    powers: {
      title: 'Powers', yLabel: 'kW', yMinSpan: 1,
      series: [
        { label: 'P_engine [kW]', sig: 'power_engine_w', color: COLORS[3], k: 1e-3 },
        { label: 'P_primary (variator)', sig: 'power_primary_w', color: COLORS[1], k: 1e-3 },
        { label: 'P_chain', sig: 'power_chain_w', color: COLORS[4], k: 1e-3 },
        { label: 'P_clutch loss', sig: 'power_loss_clutch_w', color: COLORS[7], k: 1e-3 },
        { label: 'P_converter loss', sig: 'power_loss_converter_w', color: COLORS[5], k: 1e-3 },
      ],
    },
    fuel: {
      title: 'Fuel rate', yLabel: 'g/s', y2Label: 'L/h', y2Axis: { k: lPerHPerGPerS }, yMinSpan: 0.1,
      series: [{
        label: 'fuel rate', sig: 'fuel_rate_g_s', color: COLORS[3], width: 2,
        value: (v) => (v == null ? '–' : `${fmtNum(v)} g/s · ${fmtNum(v * lPerHPerGPerS())} L/h`),
      }],
    },
  };
}

// Series marked tc (torque converter, lock-up) show on TC-CVT runs, gn (the slip control's
// setpoint) on GN-CVT runs only, trace on runs with a speed trace.
function viewedSpecs() {
  const specs = plotSpecs();
  for (const spec of Object.values(specs)) {
    spec.series = spec.series.filter((d) => (!d.tc || state.view.tc) && (!d.gn || !state.view.tc) && (!d.trace || state.view.trace));
  }
  return specs;
}

function scenarioHasTrace(req) {
  const sc = typeof req.scenario === 'object' ? req.scenario : state.defaults?.scenarios?.[req.scenario];
  return Boolean(sc?.speed_trace);
}

// Before a run: the optional series for its request; the plots are rebuilt when they change.
function viewOf(req) {
  return { tc: getPath(req, 'parameters.driveline.kind') === 'tc_cvt', trace: scenarioHasTrace(req) };
}
function viewFor(req) {
  const view = viewOf(req);
  if (view.tc === state.view.tc && view.trace === state.view.trace) return;
  state.view = view;
  buildPlots();
  renderModeKeys();
}

const plots = {};
function buildPlots() {
  const specs = viewedSpecs();
  for (const [name, spec] of Object.entries(specs)) {
    if (plots[name]) plots[name].respec(spec);
    else plots[name] = new TimePlot($(`#plot-${name}`), spec, 'gncvt-sim');
    if (state.cols) plots[name].set(state.cols, state.tEnd);
  }
}

// Each draw redraws the whole run so far, which grows costly on a long cycle (an 1800 s
// trace); live draws are spaced so that drawing takes at most about a quarter of the time.
let drawQueued = false;
let drawCostMs = 0;
let drawnAt = 0;
function scheduleDraw() {
  if (drawQueued) return;
  drawQueued = true;
  const frame = () => requestAnimationFrame(() => { drawQueued = false; drawNow(); });
  const wait = drawnAt + 3 * drawCostMs - performance.now();
  if (wait > 0) setTimeout(frame, wait); else frame();
}

function drawNow() {
  const t0 = performance.now();
  for (const p of Object.values(plots)) p.set(state.cols, state.tEnd);
  renderModeBand();
  drawnAt = performance.now();
  drawCostMs = drawnAt - t0;
}

// ---------------------------------------------------------------- summary
const UNITS = [['_nm', 'N m'], ['_w', 'W'], ['_j', 'J'], ['_m_s2', 'm/s²'], ['_m_s', 'm/s'], ['_kmh_s', 's'], ['_rad_s', 'rad/s'], ['_s', 's'],
  ['_l_per_100km', 'L/100 km'], ['_g', 'g'], ['_m', 'm'], ['_n', 'N']];
function unitOf(key) {
  for (const [suf, u] of UNITS) if (key.endsWith(suf)) return u;
  return '';
}
function fmtNum(v) {
  if (typeof v !== 'number') return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  return a >= 1e5 || a < 1e-3 ? v.toExponential(3) : (+v.toPrecision(4)).toLocaleString('en-US', { maximumFractionDigits: 6 });
}
function display(key, v) {
  if (v == null) return '—';
  if (typeof v !== 'number') return String(v);
  const u = unitOf(key);
  if (u === 'm' && Math.abs(v) >= 1000) return `${fmtNum(v / 1000)} km`;
  // Speeds (the vehicle's, the trace error) in the display unit first, SI beside it.
  if (u === 'm/s') return $('#unit-kmh').checked ? `${fmtNum(v * KMH)} km/h (${fmtNum(v)} m/s)` : `${fmtNum(v)} m/s (${fmtNum(v * KMH)} km/h)`;
  if (u === 'rad/s') return `${fmtNum(v)} rad/s (${Math.round(v * RPM)} rpm)`;
  if (u === 'W' && Math.abs(v) >= 1000) return `${fmtNum(v / 1000)} kW`;
  if (u === 'J' && Math.abs(v) >= 1000) return `${fmtNum(v / 1000)} kJ`;
  if (key.includes('slip') && u === '') return `${fmtNum(v * 100)} %`;
  return `${fmtNum(v)}${u ? ` ${u}` : ''}`;
}

// Summary figures in groups, by name; a figure the dashboard does not know goes under "Other"
// with its own name. Hovering a label shows the summary key.
const SUMMARY_GROUPS = [
  ['Drive', {
    time_0_100_kmh_s: '0–100 km/h', shifts_up: 'upshifts', shifts_down: 'downshifts', distance_m: 'distance',
    final_vehicle_speed_m_s: 'final vehicle speed', fuel_g: 'fuel', fuel_l_per_100km: 'fuel consumption',
    energy_loss_clutch_j: 'clutch heat', lockups: 'lock-ups', peak_decel_m_s2: 'peak deceleration',
  }],
  ['Launch', {
    time_0_30_kmh_s: '0–30 km/h', time_0_50_kmh_s: '0–50 km/h', launch_accel_mean_m_s2: 'mean launch acceleration',
    peak_accel_m_s2: 'peak acceleration', time_to_90pct_torque_s: 'time to 90 % torque', stall_torque_out_nm: 'stall output torque',
    stall_slip_abs: 'stall |slip|', stall_power_engine_w: 'stall engine power', stall_power_variator_w: 'stall variator power',
    stall_engine_speed_rad_s: 'stall engine speed', stall_heat_power_w: 'stall heat power', launch_heat_j: 'launch heat (to the shift)',
    launch_heat_0_50_kmh_j: 'launch heat to 50 km/h',
  }],
  ['Variator', {
    peak_power_engine_w: 'peak engine power', peak_power_variator_w: 'peak variator power', max_abs_slip: 'max |slip|',
    time_macro_slip_s: 'time in macro slip', min_ratio_geometric: 'min geometric ratio',
    force_clamp_ref_mean_n: 'mean clamping force', force_secondary_mean_n: 'mean secondary force',
    force_pulley_max_n: 'peak pulley force',
  }],
  ['Energy', {
    energy_engine_j: 'engine', energy_road_j: 'road', energy_brake_j: 'brake', energy_loss_slip_j: 'slip loss',
    energy_loss_torque_j: 'torque loss', energy_loss_converter_j: 'converter loss',
  }],
  ['Drive cycle', {
    trace_distance_m: 'trace distance', trace_speed_error_rms_m_s: 'speed error (RMS)', trace_speed_error_max_m_s: 'speed error (max)',
    trace_time_off_s: 'time off the trace (> 2 km/h)',
  }],
];

function summaryFigure(key, label, v) {
  const div = document.createElement('div');
  div.className = 'fig';
  div.dataset.key = key;
  div.dataset.value = v == null ? '' : String(v);
  div.innerHTML = '<dt></dt><dd></dd>';
  const dt = div.querySelector('dt');
  dt.textContent = label;
  dt.title = key;
  div.querySelector('dd').textContent = display(key, v);
  return div;
}

function renderSummary(summary, diagnostics) {
  const box = $('#summary');
  box.style.minHeight = '';
  box.textContent = '';
  const all = summary || {};
  const known = new Set();
  const groups = SUMMARY_GROUPS.map(([title, labels]) => [title, Object.entries(labels).filter(([k]) => {
    if (!(k in all)) return false;
    known.add(k); return true;
  })]);
  groups.push(['Other', Object.keys(all).filter((k) => !known.has(k)).map((k) => [k, k.replace(/_/g, ' ')])]);
  for (const [title, entries] of groups) {
    if (!entries.length) continue;
    const h = document.createElement('h3');
    h.textContent = title;
    const dl = document.createElement('dl');
    // The drive-cycle figures are all null on a run without a speed trace: hidden then.
    if (title === 'Drive cycle' && entries.every(([k]) => all[k] == null)) { h.hidden = true; dl.hidden = true; }
    for (const [k, label] of entries) dl.append(summaryFigure(k, label, all[k]));
    box.append(h, dl);
  }
  if (diagnostics) {
    const d = document.createElement('div');
    d.className = 'diag';
    const inv = diagnostics.invariants;
    const events = diagnostics.mode_events || [];
    d.innerHTML = `<dl>
      <div class="fig" data-key="energy_residual_rel" data-value="${diagnostics.energy_residual_rel}"><dt>energy residual (relative)</dt><dd>${fmtNum(diagnostics.energy_residual_rel)}</dd></div>
      <div class="fig"><dt>invariants</dt><dd class="${inv?.ok ? 'okflag' : 'badflag'}">${inv ? (inv.ok ? 'ok' : 'VIOLATED') : '–'}</dd></div>
      <div class="fig"><dt>solver steps / rejected</dt><dd>${diagnostics.steps ?? '–'} / ${diagnostics.rejected_steps ?? '–'}</dd></div>
      <div class="fig"><dt>samples</dt><dd>${diagnostics.samples ?? '–'}</dd></div>
      <div class="fig" data-key="mode_events" data-value="${events.length}"><dt>mode events</dt><dd>${events.length}</dd></div>
    </dl><p class="hint">${diagnostics.solver ?? ''}${diagnostics.rtol != null ? ` at rtol ${diagnostics.rtol}, atol ${diagnostics.atol}` : ''}</p>`;
    // The mode events (several hundred on a long cycle) as a count, the list folded away.
    if (events.length) {
      const det = document.createElement('details');
      det.className = 'events';
      det.dataset.testid = 'mode-events';
      const sum = document.createElement('summary');
      sum.textContent = `${events.length} mode event${events.length === 1 ? '' : 's'}: the list`;
      const ol = document.createElement('ol');
      for (const e of events) { const li = document.createElement('li'); li.textContent = `${e.event} at ${fmtNum(e.time_s)} s`; ol.append(li); }
      det.append(sum, ol);
      d.append(det);
    }
    // What the request set that this driveline does not read: said, not dropped in silence.
    const unread = diagnostics.parameters_without_effect || [];
    if (unread.length) {
      const p = document.createElement('p');
      p.className = 'hint unread';
      p.dataset.testid = 'parameters-without-effect';
      p.textContent = `Not read by this driveline, so without effect on this run: ${unread.join(', ')}`;
      d.append(p);
    }
    box.append(d);
  }
}

// ---------------------------------------------------------------- runs
// What is running ('rest', 'live', 'compare' or null); the buttons and inputs follow it.
let running = null;
let liveView = { tc: false, trace: false }; // the optional parts of the live run's request

// kind: 'rest', true or 'live', 'compare'.
function busy(on, kind = 'rest') {
  const was = running;
  running = on ? (kind === true ? 'live' : kind) : null;
  if (on && running !== 'live') setProgress('busy');
  else if (!on && was && was !== 'live') setProgress('hidden');
  refreshControls();
}

function refreshControls() {
  const on = running != null;
  const live = running === 'live';
  $('#run-rest').disabled = on;
  $('#run-live').disabled = on;
  $('#run-compare').disabled = on || lowOnlyScenario() != null;
  $('#live-stop').disabled = !live;
  $('#live-pause').disabled = !live;
  // What cannot change in a running live run: the scenario, driveline, parameters and pace.
  for (const id of ['#fs-scenario', '#fs-params']) $(id).disabled = live;
  $('#pace').disabled = live;
  for (const s of document.querySelectorAll('#live-controls input')) s.disabled = !live;
  if ($('#live-engine-auto').checked) $('#live-engine').disabled = true;
  // What the run takes from elsewhere stays disabled (the service refuses it): on a speed
  // trace the driver model sets the demand and the brake and the operating line the engine
  // speed; the TC-CVT has no slip control.
  const fixed = [...(liveView.trace ? ['#live-engine', '#live-engine-auto', '#live-demand', '#live-brake'] : []),
    ...(liveView.tc ? ['#live-slip'] : [])];
  for (const id of fixed) $(id).disabled = true;
  $('#download-csv').disabled = on || !state.result;
  $('#download-json').disabled = on || !state.result;
  const what = state.shown ? `${state.shown.stale ? 'the previous run: ' : ''}${state.shown.label}` : '';
  $('#download-csv').title = what ? `CSV of ${what}` : '';
  $('#download-json').title = what ? `JSON of ${what}` : '';
}

// ---------------------------------------------------------------- what is on screen
const drivelineName = (req) => (getPath(req, 'parameters.driveline.kind') === 'tc_cvt' ? 'TC-CVT (tc_cvt)' : 'GN-CVT (gn_cvt)');
const scenarioText = (req) => (typeof req.scenario === 'string' ? req.scenario : 'custom scenario');
const runName = (req, kind) => `${scenarioText(req)} on the ${drivelineName(req)}, ${kind}`;

// The caption over the plots names the run they show; `stale` greys plots and summary.
function caption(text, stale = false) {
  $('#run-caption').textContent = text;
  $('#run-caption').classList.toggle('stale', stale);
  $('#sim-plots').classList.toggle('stale', stale);
  $('#summary').classList.toggle('stale', stale);
}

// A new run starts: its summary is not there yet; the plots still show the last result, marked.
function startShowing(req, kind) {
  const next = runName(req, kind);
  // The panel keeps its height until the figures come, so the page does not shrink under
  // the user (a scrolled page would jump up).
  $('#summary').style.minHeight = `${$('#summary').offsetHeight}px`;
  $('#summary').innerHTML = `<p class="hint">Running ${next}: its figures appear when it finishes.</p>`;
  caption(state.shown ? `Running ${next}… The plots still show the previous run: ${state.shown.label}.` : `Running ${next}…`, true);
}

// The run did not happen (refused, or the server is away): the previous result stays, marked
// as the previous run, with its summary back.
function keepPrevious(req, kind, why = 'was refused') {
  const next = runName(req, kind);
  if (!state.shown) {
    const earlier = state.cols?.time_s?.length > 0;
    caption(earlier ? `The plots show an earlier, unfinished run. The new run (${next}) ${why}.` : `No result: ${next} ${why}.`, earlier);
    $('#summary').style.minHeight = '';
    $('#summary').innerHTML = '<p class="hint">Run a simulation to see its figures.</p>';
    return;
  }
  state.shown.stale = true;
  renderSummary(state.shown.summary, state.shown.diagnostics);
  const h = document.createElement('p');
  h.className = 'hint previous';
  h.textContent = `Previous run: ${state.shown.label}.`;
  $('#summary').prepend(h);
  caption(`Previous run shown: ${state.shown.label}. The new run (${next}) ${why}.`, true);
}

function nowShowing(req, kind, summary, diagnostics, detail) {
  state.shown = { label: runName(req, kind), summary, diagnostics, stale: false };
  caption(`Shown: ${state.shown.label}${detail ? ` — ${detail}` : ''}.`, false);
}

function tEndOf(req) {
  if (req.t_end_s != null) return req.t_end_s;
  if (typeof req.scenario === 'object') return req.scenario.t_end_s;
  return state.defaults?.scenarios?.[req.scenario]?.t_end_s ?? null;
}

// The request of the form, or null when a field holds no valid number (then marked).
function validRequest(what = 'The run') {
  try {
    return buildRequest();
  } catch (e) {
    if (e instanceof InvalidInput) { showInvalid(e, what); return null; }
    throw e;
  }
}

async function runRest() {
  if (running) return;
  clearErrors();
  const req = validRequest();
  if (!req) return;
  state.lastRequest = req;
  busy(true);
  state.pending = true;
  startShowing(req, 'REST run');
  setStatus('running (REST)…');
  try {
    const res = await postJson(`${API}/simulations`, req);
    state.result = res;
    state.cols = res.signals;
    state.tEnd = tEndOf(req) ?? res.signals.time_s.at(-1);
    viewFor(req); // the plots' layout changes with a result, never for a refused run
    drawNow();
    renderSummary(res.summary, res.diagnostics);
    state.runs += 1;
    const detail = `${res.signals.time_s.length} samples to ${fmtNum(res.signals.time_s.at(-1))} s`;
    nowShowing(req, 'REST run', res.summary, res.diagnostics, detail);
    setStatus(`done: REST run, ${detail}`);
  } catch (e) {
    busy(false);
    keepPrevious(req, 'REST run', e instanceof ApiError ? 'was refused' : 'could not be run');
    showError(e instanceof ApiError ? e : { message: errorText(e) });
  } finally {
    state.pending = false;
    busy(false);
  }
}

function initialSetpoints(req) {
  const sc = typeof req.scenario === 'object' ? req.scenario : state.defaults.scenarios[req.scenario];
  const i = sc?.initial || {};
  const brake = i.brake === true ? 1 : i.brake === false ? 0 : (i.brake ?? 0);
  const slip = i.slip_setpoint ?? getPath(req, 'parameters.controller.slip_setpoint') ?? state.defaults.parameters.controller.slip_setpoint;
  const idle = state.defaults.parameters.engine.idle_speed_rad_s;
  const auto = i.engine_speed_setpoint_rad_s === 'auto';
  const engine = (typeof i.engine_speed_setpoint_rad_s === 'number' ? i.engine_speed_setpoint_rad_s : idle) * RPM;
  return { engine, engineAuto: auto, demand: i.torque_out_demand_nm ?? 0, brake, slip };
}

// ---------------------------------------------------------------- live setpoint sliders
// The sliders follow the run: each frame's last setpoints move them (and their outputs), so
// a nudge starts from the run's present value. Not moved: the slider being dragged, the
// focused one the user moved in the last 2 s, and one whose set the frames do not show yet
// (waited for up to 2 s). A focused slider left alone follows again, so an arrow key pressed
// later starts from the present value, not from where it was when it got the focus.
const SLIDERS = [
  { id: '#live-engine', sig: 'engine_speed_setpoint_rad_s', k: RPM },
  { id: '#live-demand', sig: 'torque_out_demand_nm', k: 1 },
  { id: '#live-brake', sig: 'brake', k: 1 },
  { id: '#live-slip', sig: 'slip_setpoint', k: 1 },
];
const held = new Set();       // sliders under a pointer
const movedAt = {};           // id -> when the user last moved it
const reported = {};          // id -> the run's value in slider units (shown in the output)
const sentSet = {};           // signal -> {value, at}: the last value sent, until the run shows it
let engineTouched = false;    // the user set the engine speed (or auto) in this run

function setSliders(v) {
  $('#live-engine').value = v.engine; $('#live-demand').value = v.demand;
  $('#live-brake').value = v.brake; $('#live-slip').value = v.slip;
  $('#live-engine-auto').checked = v.engineAuto;
  for (const { id } of SLIDERS) delete reported[id];
  for (const k of Object.keys(sentSet)) delete sentSet[k];
  engineTouched = false;
  updateSliderOutputs();
}

function followRun(signals, req) {
  const now = performance.now();
  for (const { id, sig, k } of SLIDERS) {
    const v = signals[sig]?.at(-1);
    if (typeof v !== 'number' || !Number.isFinite(v)) continue;
    const el = $(id);
    const sent = sentSet[sig];
    if (sent) {
      const seen = typeof sent.value === 'number' && Math.abs(v - sent.value) <= 1e-6 * Math.max(1, Math.abs(v));
      if (seen || now - sent.at > 2000) delete sentSet[sig]; else continue;
    }
    if (held.has(id) || (document.activeElement === el && now - (movedAt[id] ?? -Infinity) < 2000)) continue;
    el.value = String(v * k);
    reported[id] = v * k;
  }
  // The auto box follows the scenario's own schedule until the user sets the engine speed.
  if (!engineTouched && document.activeElement !== $('#live-engine-auto')) {
    const t = signals.time_s?.at(-1);
    const auto = engineAutoAt(req, t);
    if (auto != null && auto !== $('#live-engine-auto').checked) {
      $('#live-engine-auto').checked = auto;
      if (!liveView.trace) $('#live-engine').disabled = auto;
    }
  }
  updateSliderOutputs();
}

// Whether the scenario's engine setpoint is "auto" at time t (null: not known).
function engineAutoAt(req, t) {
  const sc = typeof req.scenario === 'object' ? req.scenario : state.defaults?.scenarios?.[req.scenario];
  if (!sc || t == null) return null;
  let auto = sc.initial?.engine_speed_setpoint_rad_s === 'auto';
  for (const st of sc.steps || []) if (st.t_s <= t && st.engine_speed_setpoint_rad_s != null) auto = st.engine_speed_setpoint_rad_s === 'auto';
  return auto;
}

function updateSliderOutputs() {
  const val = (id) => reported[id] ?? +$(id).value;
  const engine = `${Math.round(val('#live-engine'))} rpm`;
  const text = {
    '#live-engine': $('#live-engine-auto').checked ? (reported['#live-engine'] != null ? `auto (${engine})` : 'auto') : engine,
    '#live-demand': `${Math.round(val('#live-demand'))} N m`,
    '#live-brake': val('#live-brake').toFixed(2),
    '#live-slip': `${(val('#live-slip') * 100).toFixed(2)} %`,
  };
  for (const [id, t] of Object.entries(text)) {
    $(`${id}-out`).textContent = t;
    $(id).setAttribute('aria-valuetext', t);
  }
}

function runLive() {
  if (running) return;
  clearErrors();
  const req = validRequest('The live run');
  if (!req) return;
  let pace;
  try { pace = readPace(); } catch (e) { if (e instanceof InvalidInput) { showInvalid(e, 'The live run'); return; } throw e; }
  state.lastRequest = req;
  liveView = viewOf(req);
  state.paused = false;
  $('#live-pause').textContent = 'Pause';
  setSliders(initialSetpoints(req));
  busy(true, true);
  state.pending = true;
  startShowing(req, 'live run');
  setStatus('live: connecting…');
  setProgress('live', 0, tEndOf(req));
  let opened = false; let started = false; let finished = false;
  let cols = null; // this run's columns; on screen from its first frame
  const ws = new WebSocket(liveUrl());
  state.ws = ws;
  ws.addEventListener('open', () => {
    opened = true;
    ws.send(JSON.stringify({ type: 'start', request: req, pace }));
    setStatus('live: started');
  });
  ws.addEventListener('message', (ev) => {
    let m;
    try { m = JSON.parse(ev.data); } catch { return; }
    if (m.type === 'frame') {
      if (!started) {
        // The first frame: the plots switch to this run (its layout, its samples).
        started = true;
        state.pending = false;
        cols = Object.fromEntries(Object.keys(m.signals).map((k) => [k, []]));
        state.result = null;
        state.shown = null;
        state.cols = cols;
        state.tEnd = tEndOf(req);
        viewFor(req);
        caption(`Shown: ${runName(req, 'live run')} — running.`, false);
        $('#summary').classList.remove('stale');
        refreshControls();
      }
      for (const [k, vals] of Object.entries(m.signals)) {
        const col = (cols[k] ??= []);
        for (const v of vals) col.push(v);
      }
      followRun(m.signals, req);
      scheduleDraw();
    } else if (m.type === 'progress') {
      if (!state.paused) setStatus(`live: ${fmtNum(m.simulated_s)} / ${fmtNum(m.t_end_s)} s`, false, true);
      setProgress('live', m.simulated_s, m.t_end_s);
      if (started) state.tEnd = m.t_end_s;
    } else if (m.type === 'done') {
      finished = true;
      // The same document as the REST result (signals, summary, diagnostics, parameters,
      // scenario), and the request it ran.
      state.result = {
        signals: cols || {}, summary: m.summary, diagnostics: m.diagnostics,
        parameters: m.parameters, scenario: m.scenario, request: req,
      };
      state.cols = cols || {};
      drawNow();
      renderSummary(m.summary, m.diagnostics);
      state.runs += 1;
      const t = cols?.time_s?.at(-1) ?? 0;
      const stopped = state.tEnd != null && t < state.tEnd - 1e-9;
      setProgress('ended', t, state.tEnd ?? t);
      const detail = `${cols?.time_s?.length ?? 0} samples to ${fmtNum(t)} s${stopped ? ' (stopped)' : ''}`;
      nowShowing(req, 'live run', m.summary, m.diagnostics, detail);
      busy(false);
      setStatus(`done: live run, ${detail}`);
      ws.close();
    } else if (m.type === 'error') {
      if (!started) {
        finished = true;
        state.pending = false;
        busy(false);
        setProgress('hidden');
        keepPrevious(req, 'live run');
        ws.close();
      }
      showError(m.error || { message: 'The live run failed.' }, 'The live run');
    }
  });
  ws.addEventListener('close', () => {
    if (state.ws === ws) state.ws = null;
    state.pending = false;
    if (finished) return;
    busy(false);
    if (!started) setProgress('hidden'); else setProgress('ended', cols?.time_s?.at(-1) ?? 0, state.tEnd);
    if (!opened) {
      keepPrevious(req, 'live run', 'did not start');
      setStatus('error: The server did not answer: is it running? (the live connection did not open)', true);
    } else if (!started) {
      keepPrevious(req, 'live run', 'did not start');
      setStatus('error: The connection to the server closed before the run started: is the server still running?', true);
    } else {
      const t = cols?.time_s?.at(-1) ?? 0;
      caption(`Shown: ${runName(req, 'live run')} — incomplete: the connection closed at ${fmtNum(t)} s.`, false);
      $('#summary').style.minHeight = '';
      $('#summary').innerHTML = '<p class="hint">No figures: the live run did not finish.</p>';
      setStatus(`error: The connection to the server closed at ${fmtNum(t)} s, before the run finished: is the server still running?`, true);
    }
  });
  ws.addEventListener('error', () => { /* close follows */ });
}

function sendLive(msg) {
  if (state.ws && state.ws.readyState === WebSocket.OPEN) state.ws.send(JSON.stringify(msg));
}

// Sliders send `set`, at most every 50 ms while dragging and always on release; only in
// answer to the user's own input (never when a frame moves them).
const pendingSet = {};
let setTimer = null;
function queueSet(key, value, now = false) {
  pendingSet[key] = value;
  if (key === 'engine_speed_setpoint_rad_s') engineTouched = true;
  const flush = () => {
    setTimer = null;
    if (!Object.keys(pendingSet).length) return;
    sendLive({ type: 'set', ...pendingSet });
    for (const [k, v] of Object.entries(pendingSet)) { sentSet[k] = { value: v, at: performance.now() }; delete pendingSet[k]; }
  };
  if (now) { clearTimeout(setTimer); flush(); } else if (!setTimer) setTimer = setTimeout(flush, 50);
}

function sliderValue(id) {
  const v = +$(id).value;
  switch (id) {
    case '#live-engine': return ['engine_speed_setpoint_rad_s', v / RPM];
    case '#live-demand': return ['torque_out_demand_nm', v];
    case '#live-brake': return ['brake', v];
    default: return ['slip_setpoint', v];
  }
}

// ---------------------------------------------------------------- downloads
function download(name, text, type) {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = document.createElement('a');
  a.href = url; a.download = name;
  document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

function resultCsv(signals) {
  const names = Object.keys(signals);
  const n = signals.time_s?.length ?? 0;
  const lines = [names.join(',')];
  for (let i = 0; i < n; i++) lines.push(names.map((k) => { const v = signals[k][i]; return typeof v === 'boolean' ? (v ? 1 : 0) : v; }).join(','));
  return `${lines.join('\n')}\n`;
}

function scenarioName() {
  const r = state.lastRequest;
  return typeof r?.scenario === 'string' ? r.scenario : 'custom';
}

// ---------------------------------------------------------------- tabs
// The ARIA tabs pattern: ←/→ (wrapping), Home and End move to a tab and select it. A click
// selects (batch.js listens to the clicks too, for its own tab).
function tabKeys(e) {
  const tabs = [...document.querySelectorAll('.tabs [role="tab"]')];
  const i = tabs.indexOf(e.target);
  if (i < 0) return;
  const to = { ArrowRight: i + 1, ArrowLeft: i - 1, Home: 0, End: tabs.length - 1 }[e.key];
  if (to == null) return;
  e.preventDefault();
  const next = tabs[(to + tabs.length) % tabs.length];
  next.click();
  next.focus();
}

function selectTab(which) {
  for (const [tab, view] of [['#tab-sim', '#view-sim'], ['#tab-fit', '#view-fit']]) {
    const on = tab === which;
    $(tab).setAttribute('aria-selected', String(on));
    $(tab).tabIndex = on ? 0 : -1;
    $(view).hidden = !on;
  }
  window.dispatchEvent(new Event('resize'));
}

// ---------------------------------------------------------------- wiring
async function main() {
  for (const t of ['#tab-sim', '#tab-fit']) $(t).addEventListener('click', () => selectTab(t));
  $('.tabs').addEventListener('keydown', tabKeys);
  buildPlots();
  renderModeKeys();
  $('#unit-rpm').addEventListener('change', buildPlots);
  $('#unit-kmh').addEventListener('change', buildPlots);
  $('#unit-kmh').addEventListener('change', () => previewCycle($('#cycle-preview'), API, $('#cycle').value, $('#unit-kmh').checked).catch(() => {}));
  busy(true);
  try {
    state.defaults = await getJson(`${API}/defaults`);
    CYCLE_SAMPLE_S = state.defaults.sample_interval_speed_trace_s ?? CYCLE_SAMPLE_S;
  } catch (e) {
    setStatus(`error: cannot load the defaults. ${errorText(e)}`, true);
    return;
  }
  buildParamFields();
  buildScenarioPicker();
  fillCustom(state.defaults.scenarios.paper_fig8 ?? Object.values(state.defaults.scenarios)[0] ?? { t_end_s: 15, initial: {}, steps: [] });
  $('#custom-editor').addEventListener('input', () => { customEdited = true; });
  $('#custom-editor').addEventListener('click', (e) => { if (e.target.closest('button')) customEdited = true; }, true);
  let previous = $('#scenario').value;
  let plain = previous; // the last scenario that is no cycle
  $('#scenario').addEventListener('change', () => {
    const sel = $('#scenario').value;
    // An untouched editor starts from the scenario that was picked before "custom".
    if (sel === 'custom' && !customEdited && state.defaults.scenarios[previous]) fillCustom(state.defaults.scenarios[previous]);
    if (sel !== 'custom') previous = sel;
    if (!sel.startsWith('cycle_')) plain = sel;
    $('#custom-editor').hidden = sel !== 'custom';
    describeScenario();
    syncCycle();
    applyLowOnly();
  });
  $('#custom-modes').addEventListener('change', applyLowOnly);
  $('#cycle').addEventListener('change', () => {
    const name = $('#cycle').value;
    const sel = $('#scenario');
    if (name && [...sel.options].some((o) => o.value === `cycle_${name}`)) sel.value = `cycle_${name}`;
    else if (!name && sel.value.startsWith('cycle_')) sel.value = plain;
    sel.dispatchEvent(new Event('change'));
  });
  $('#driveline').addEventListener('change', () => { showDrivelineParams(); applyLowOnly(); });
  await loadCycles();
  $('#add-step').addEventListener('click', () => {
    const sc = readCustom();
    const last = sc.steps.at(-1)?.t_s;
    const end = typeof sc.t_end_s === 'number' ? sc.t_end_s : Infinity;
    sc.steps.push({ t_s: typeof last === 'number' ? Math.min(end, last + 1) : 0, ramp_s: 0 });
    fillCustom(sc);
  });
  $('#reset-params').addEventListener('click', () => { buildParamFields(); clearErrors(); });
  $('#run-rest').addEventListener('click', runRest);
  $('#run-live').addEventListener('click', runLive);
  $('#sim-form').addEventListener('submit', (e) => { e.preventDefault(); runRest(); });
  // Enter in a field runs (the form has no submit button, so the browser would not).
  $('#sim-form').addEventListener('keydown', (e) => {
    if (e.key !== 'Enter' || e.isComposing || !e.target.matches('input:not([type="checkbox"]):not([type="range"]):not([type="file"])')) return;
    e.preventDefault();
    if (!running) runRest();
  });
  $('#pace').addEventListener('keydown', (e) => {
    if (e.key !== 'Enter' || e.isComposing) return;
    e.preventDefault();
    if (!running) runRest();
  });
  $('#live-stop').addEventListener('click', () => { sendLive({ type: 'stop' }); setStatus('live: stopping…'); });
  $('#live-pause').addEventListener('click', () => {
    state.paused = !state.paused;
    sendLive({ type: state.paused ? 'pause' : 'resume' });
    $('#live-pause').textContent = state.paused ? 'Resume' : 'Pause';
    if (state.paused) setStatus('live: paused');
  });
  for (const id of ['#live-engine', '#live-demand', '#live-brake', '#live-slip']) {
    $(id).addEventListener('input', () => { movedAt[id] = performance.now(); delete reported[id]; updateSliderOutputs(); queueSet(...sliderValue(id)); });
    $(id).addEventListener('change', () => { movedAt[id] = performance.now(); delete reported[id]; updateSliderOutputs(); queueSet(...sliderValue(id), true); });
    $(id).addEventListener('pointerdown', () => held.add(id));
  }
  window.addEventListener('pointerup', () => held.clear());
  window.addEventListener('pointercancel', () => held.clear());
  // "auto" hands the engine speed to the operating line; unticking sends the slider's speed again.
  $('#live-engine-auto').addEventListener('change', () => {
    engineTouched = true;
    const auto = $('#live-engine-auto').checked;
    $('#live-engine').disabled = auto || !state.ws;
    updateSliderOutputs();
    if (auto) queueSet('engine_speed_setpoint_rad_s', 'auto', true);
    else queueSet(...sliderValue('#live-engine'), true);
  });
  $('#download-csv').addEventListener('click', () => state.result && download(`gncvt-${scenarioName()}.csv`, resultCsv(state.result.signals), 'text/csv'));
  $('#download-json').addEventListener('click', () => state.result && download(`gncvt-${scenarioName()}.json`, JSON.stringify(state.result, null, 1), 'application/json'));
  // The summary shows speeds in the display unit.
  $('#unit-kmh').addEventListener('change', () => {
    if (state.shown && !running) {
      renderSummary(state.shown.summary, state.shown.diagnostics);
      if (state.shown.stale) { const h = document.createElement('p'); h.className = 'hint previous'; h.textContent = `Previous run: ${state.shown.label}.`; $('#summary').prepend(h); }
    }
  });
  busy(false);
  applyLowOnly();
  setStatus('ready');
  initFit({ api: API, defaults: state.defaults });
  initCompare({
    api: API, validRequest, showError, clearErrors, scenarioHasTrace, runName,
    onBusy: (on) => busy(on, 'compare'),
  });
  const useStall = () => {
    if (!state.defaults.scenarios.stall_compare) return;
    $('#scenario').value = 'stall_compare';
    $('#scenario').dispatchEvent(new Event('change'));
  };
  $('#compare-use-stall').addEventListener('click', useStall);
  $('#lowonly-note').addEventListener('click', (e) => { if (e.target.closest('button')) { useStall(); $('#scenario').focus(); } });
}

main();
