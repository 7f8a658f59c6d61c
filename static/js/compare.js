// Driveline comparison: the simulation request (less parameters.driveline) run on both
// drivelines by POST /comparisons?include_signals=true; the MODEL.md §13 figures side by side
// and both runs overlaid on five plots.
import { ApiError, errorText, postJson } from './api.js';
import { COLORS, TimePlot } from './plots.js';

const $ = (sel) => document.querySelector(sel);
const RPM = 60 / (2 * Math.PI);
const KMH = 3.6;
const KINDS = [
  { key: 'gn_cvt', label: 'GN-CVT', color: COLORS[0] },
  { key: 'tc_cvt', label: 'TC-CVT', color: COLORS[1], dash: [7, 3] },
];
const HEAT = ['power_loss_slip_w', 'power_loss_torque_w', 'power_loss_clutch_w', 'power_loss_converter_w'];

const rpmOn = () => $('#unit-rpm').checked;
const kmhOn = () => $('#unit-kmh').checked;

// A figure's unit from its name's suffix (the first match wins): [unit, factor to it].
function figureUnit(name) {
  if (name.endsWith('_l_per_100km')) return ['L/100 km', 1];
  if (name.endsWith('_rad_s')) return rpmOn() ? ['rpm', RPM] : ['rad/s', 1];
  if (name.endsWith('_m_s2')) return ['m/s²', 1];
  if (name.endsWith('_m_s')) return kmhOn() ? ['km/h', KMH] : ['m/s', 1];
  if (name.endsWith('_nm')) return ['N m', 1];
  if (name.endsWith('_w')) return ['kW', 1e-3];
  if (name.endsWith('_j')) return ['kJ', 1e-3];
  if (name.endsWith('_g')) return ['g', 1];
  if (name.endsWith('_m')) return ['m', 1];
  if (name.endsWith('_s')) return ['s', 1];
  if (name.endsWith('_n')) return ['N', 1];
  return ['', 1];
}

const WORDS = {
  time_to_90pct_torque_s: 'time to 90 % output torque',
  stall_torque_out_nm: 'stall output torque',
  stall_engine_speed_rad_s: 'stall engine speed',
  stall_heat_power_w: 'stall heat power',
  time_0_30_kmh_s: '0–30 km/h',
  time_0_50_kmh_s: '0–50 km/h',
  time_0_100_kmh_s: '0–100 km/h',
  launch_heat_j: 'launch heat (to its own shift: GN-CVT upshift, TC-CVT lock-up)',
  launch_heat_0_50_kmh_j: 'launch heat to 50 km/h (both)',
  fuel_g: 'fuel',
  fuel_l_per_100km: 'fuel consumption',
  distance_m: 'distance',
  trace_speed_error_rms_m_s: 'trace speed error (RMS)',
  trace_speed_error_max_m_s: 'trace speed error (max)',
  trace_time_off_s: 'time off the trace (> 2 km/h)',
  energy_engine_j: 'engine energy',
  energy_loss_torque_j: 'torque loss energy',
  force_clamp_ref_mean_n: 'mean clamping force',
  force_secondary_mean_n: 'mean secondary force',
};
const SUFFIX = /_(l_per_100km|rad_s|m_s2|m_s|nm|w|j|g|m|s|n)$/;
const wordsOf = (name) => WORDS[name] ?? name.replace(SUFFIX, '').replace(/_/g, ' ');

function fmt(v) {
  if (v == null || !Number.isFinite(v)) return '—';
  if (v === 0) return '0';
  const a = Math.abs(v);
  return a >= 1e6 || a < 1e-3 ? v.toExponential(3) : (+v.toPrecision(4)).toLocaleString('en-US', { maximumFractionDigits: 6 });
}

// ---------------------------------------------------------------- table
// A figure neither run has (both null) gets no row of dashes: the drive-cycle figures of a run
// without a speed trace, a 0–100 km/h time neither reached. They are named under the table.
const bothNull = (d) => d.gn_cvt == null && d.tc_cvt == null;

function renderTable(differences) {
  const table = $('#compare-table');
  table.textContent = '';
  const omitted = differences.filter(bothNull);
  differences = differences.filter((d) => !bothNull(d));
  const head = table.createTHead().insertRow();
  for (const [text, cls] of [['Figure', 'l'], ['Unit', 'l'], ['GN-CVT', ''], ['TC-CVT', ''], ['TC − GN', '']]) {
    const th = document.createElement('th');
    th.scope = 'col'; th.textContent = text; if (cls) th.className = cls;
    head.append(th);
  }
  const body = table.createTBody();
  for (const d of differences) {
    const [unit, k] = figureUnit(d.figure);
    const tr = body.insertRow();
    tr.dataset.figure = d.figure;
    const name = tr.insertCell();
    name.className = 'l'; name.textContent = wordsOf(d.figure); name.title = d.figure;
    const u = tr.insertCell();
    u.className = 'l'; u.textContent = unit;
    for (const key of ['gn_cvt', 'tc_cvt', 'difference']) {
      const td = tr.insertCell();
      const v = d[key];
      td.dataset.key = key;
      td.dataset.value = v == null ? '' : String(v);
      td.textContent = v == null ? '—' : `${key === 'difference' && v > 0 ? '+' : ''}${fmt(v * k)}`;
    }
  }
  if (!differences.length) body.insertRow().insertCell().textContent = 'No figures.';
  const note = $('#compare-omitted');
  const trace = omitted.filter((d) => d.figure.startsWith('trace_'));
  const other = omitted.filter((d) => !d.figure.startsWith('trace_'));
  const parts = [];
  if (other.length) parts.push(`${other.map((d) => wordsOf(d.figure)).join(', ')} — reached by neither run`);
  if (trace.length) parts.push(`${trace.map((d) => wordsOf(d.figure)).join(', ')} — not a speed trace`);
  note.hidden = parts.length === 0;
  note.textContent = parts.length ? `Not shown, as neither driveline has a value: ${parts.join('; ')}.` : '';
  note.dataset.figures = omitted.map((d) => d.figure).join(' ');
}

// ---------------------------------------------------------------- plots
function plotSpecs(hasTrace) {
  const both = (sig, k, extra = {}) => KINDS.map((d) => ({ label: d.label, sig: `${d.key}:${sig}`, color: d.color, dash: d.dash, k, width: 1.75, ...extra }));
  const vk = () => (kmhOn() ? KMH : 1);
  const ek = () => (rpmOn() ? RPM : 1);
  return {
    speed: {
      title: 'Vehicle speed', yLabel: kmhOn() ? 'km/h' : 'm/s',
      series: [
        ...(hasTrace ? [{ label: 'trace', sig: 'gn_cvt:vehicle_speed_target_m_s', color: '#9aa5b1', width: 3, k: vk }] : []),
        ...both('vehicle_speed_m_s', vk),
      ],
    },
    torque: {
      title: 'Output torque', yLabel: 'N m',
      series: [{ label: 'demand', sig: 'gn_cvt:torque_out_demand_nm', color: '#9aa5b1', dash: [2, 3] }, ...both('torque_out_nm', 1)],
    },
    engine: { title: 'Engine speed', yLabel: rpmOn() ? 'rpm' : 'rad/s', series: both('engine_speed_rad_s', ek) },
    heat: { title: 'Heat (slip + torque + clutch + converter loss)', yLabel: 'kW', series: both('heat_w', 1e-3) },
    fuel: { title: 'Fuel rate', yLabel: 'g/s', series: both('fuel_rate_g_s', 1) },
  };
}

// Linear interpolation of (t, y) onto the grid tq (the runs share a grid; this is the fallback).
function resample(t, y, tq) {
  const out = new Array(tq.length);
  let j = 0;
  for (let i = 0; i < tq.length; i++) {
    while (j < t.length - 2 && t[j + 1] < tq[i]) j += 1;
    const t0 = t[j]; const t1 = t[j + 1] ?? t0;
    out[i] = tq[i] > t.at(-1) || tq[i] < t[0] ? null : t1 === t0 ? y[j] : y[j] + (y[j + 1] - y[j]) * (tq[i] - t0) / (t1 - t0);
  }
  return out;
}

// One column set for the plots: time_s of the GN-CVT run, `<kind>:<signal>` for both runs.
function columns(cmp) {
  const t = cmp.gn_cvt.signals.time_s;
  const cols = { time_s: t };
  for (const { key } of KINDS) {
    const s = cmp[key].signals;
    const same = s.time_s.length === t.length && s.time_s.every((v, i) => v === t[i]);
    const on = (col) => (same ? col : resample(s.time_s, col, t));
    const heat = s.time_s.map((_, i) => HEAT.reduce((a, n) => a + (s[n]?.[i] ?? 0), 0));
    for (const n of ['vehicle_speed_m_s', 'vehicle_speed_target_m_s', 'torque_out_nm', 'torque_out_demand_nm', 'engine_speed_rad_s', 'fuel_rate_g_s']) {
      cols[`${key}:${n}`] = on(s[n] || []);
    }
    cols[`${key}:heat_w`] = on(heat);
  }
  return cols;
}

// ---------------------------------------------------------------- wiring
export function initCompare({ api, validRequest, showError, clearErrors, scenarioHasTrace, runName, onBusy }) {
  const state = { result: null, cols: null, trace: false, request: null };
  const plots = {};
  // The plots are made when the first comparison arrives (their box is hidden until then).
  const build = () => {
    if ($('#plot-compare').hidden) return;
    for (const [name, spec] of Object.entries(plotSpecs(state.trace))) {
      if (plots[name]) plots[name].respec(spec);
      else plots[name] = new TimePlot($(`#plot-compare-${name}`), spec, 'gncvt-compare');
      if (state.cols) plots[name].set(state.cols, state.cols.time_s.at(-1));
    }
  };
  const status = (text, bad = false) => { const el = $('#compare-status'); el.textContent = text; el.classList.toggle('bad', bad); };

  // The caption over the table names the comparison it shows; stale greys table and plots.
  const caption = (text, stale) => {
    const c = $('#compare-caption');
    c.hidden = false; c.textContent = text; c.classList.toggle('stale', stale);
    for (const id of ['#compare-table', '#plot-compare']) $(id).classList.toggle('stale', stale);
  };
  const nameOf = (req) => `${typeof req.scenario === 'string' ? req.scenario : 'custom scenario'} on GN-CVT and TC-CVT, compare`;
  let shown = null;

  async function run() {
    clearErrors();
    const req = validRequest('The comparison');
    if (!req) { status('error: the comparison was not sent: a field holds no valid number (see beside it).', true); return; }
    if (req.parameters?.driveline) {
      delete req.parameters.driveline;
      if (!Object.keys(req.parameters).length) delete req.parameters;
    }
    state.request = req;
    onBusy(true);
    status('comparing: running both drivelines…');
    if (shown) caption(`Comparing ${nameOf(req)}… The table still shows the previous comparison: ${shown}.`, true);
    try {
      const cmp = await postJson(`${api}/comparisons?include_signals=true`, req);
      state.result = cmp;
      state.trace = scenarioHasTrace(req);
      state.cols = columns(cmp);
      renderTable(cmp.differences || []);
      $('#plot-compare').hidden = false;
      build();
      // One parameter set for both: each driveline's own parts are lost on the other.
      const unread = KINDS.map((d) => [d.label, cmp[d.key].diagnostics?.parameters_without_effect || []]).filter(([, u]) => u.length);
      const note = $('#compare-unread');
      note.hidden = unread.length === 0;
      note.textContent = unread.map(([label, u]) => `${label} does not read ${u.join(', ')}.`).join(' ');
      const n = cmp.gn_cvt.signals.time_s.length;
      const inv = KINDS.filter((d) => cmp[d.key].diagnostics?.invariants && !cmp[d.key].diagnostics.invariants.ok).map((d) => d.label);
      const sc = typeof req.scenario === 'string' ? req.scenario : 'custom scenario';
      status(`done: ${sc} on GN-CVT and TC-CVT, ${n} samples each to ${fmt(cmp.gn_cvt.signals.time_s.at(-1))} s${inv.length ? ` — invariants VIOLATED on ${inv.join(', ')}` : ''}`, inv.length > 0);
      shown = nameOf(req);
      caption(`Shown: ${shown}.`, false);
    } catch (e) {
      const err = e instanceof ApiError ? e : { message: errorText(e) };
      onBusy(false);
      // The message once (beside its field, or in the status line); here a pointer to it.
      const short = showError(err, 'The comparison');
      status(short, true);
      if (shown) caption(`Previous comparison shown: ${shown}. The new one (${nameOf(req)}) ${e instanceof ApiError ? 'was refused' : 'could not be run'}.`, true);
    } finally {
      onBusy(false);
    }
  }

  $('#run-compare').addEventListener('click', run);
  for (const id of ['#unit-rpm', '#unit-kmh']) {
    $(id).addEventListener('change', () => { build(); if (state.result) renderTable(state.result.differences || []); });
  }
  window.gncvtDebug = Object.assign(window.gncvtDebug || {}, {
    compare: {
      result: () => state.result,
      request: () => state.request,
      plots: () => Object.fromEntries(Object.entries(plots).map(([k, p]) => [k, p.lengths()])),
    },
  });
}
