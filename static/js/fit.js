// Fit view: bench data in, fit document out; traction curves, loss and efficiency, parameter
// table, and the fitted variator run through paper_fig8 next to the default one.
import { ApiError, errorText, getText, postCsv, postJson } from './api.js';
import { COLORS, TimePlot, XYPlot } from './plots.js';

const $ = (sel) => document.querySelector(sel);

// shown: the dataset name of the fit on screen (null before any); doc: the fit of the data
// loaded now, null until one succeeds (Simulate needs it); compareOf: the fit the comparison is of.
const fit = { csv: null, name: null, doc: null, compare: null, plots: {}, shown: null, compareOf: null };

window.gncvtDebug = window.gncvtDebug || {};
window.gncvtDebug.fit = fit;
window.gncvtDebug.fitPlots = () => Object.fromEntries(Object.entries(fit.plots).map(([k, p]) => [k, p.lengths()]));

// ---------------------------------------------------------------- plain-words errors
export function plainField(field) {
  if (!field) return '';
  let m = field.match(/^operating_points\[r_G=([^,]+), F_sec=([^,]+), w_pri=([^\]]+)\](.*)$/);
  if (m) return `The operating point at ratio r_G = ${m[1]}, clamp force F_sec = ${m[2]} N, primary speed ω_pri = ${m[3]} rad/s${m[4] ? ` (${m[4].replace(/^\./, '')})` : ''}`;
  m = field.match(/^csv row (\d+), column (.+)$/);
  if (m) return `Row ${m[1]} of the CSV, column ${m[2]},`;
  m = field.match(/^csv row (\d+)$/);
  if (m) return `Row ${m[1]} of the CSV`;
  m = field.match(/^measurements\[(\d+)\]\.(.+)$/);
  if (m) return `Measurement ${+m[1] + 1}, ${m[2]},`;
  const names = { columns: 'The CSV columns', csv: 'The CSV file', measurements: 'The measurements', model: 'The model choice',
    'tables.mu_eff': 'The fitted traction table', 'tables.torque_loss_nm': 'The fitted torque-loss table' };
  return names[field] || `${field}:`;
}

function showFitError(e) {
  const box = $('#fit-errors');
  box.textContent = '';
  const p = document.createElement('p');
  const where = plainField(e.field);
  p.textContent = where ? `${where} ${e.message}.`.replace(/\.\.$/, '.') : e.message;
  box.append(p);
  if (e.code && e.code !== 'validation_failed') {
    const c = document.createElement('p'); c.className = 'hint'; c.textContent = `(${e.code})`; box.append(c);
  }
  box.hidden = false;
  setFitStatus(e instanceof ApiError ? 'The fit was refused: see the message.' : 'The fit did not run: see the message.', true);
}

function setFitStatus(text, bad = false) {
  $('#fit-status').textContent = text;
  $('#fit-status').classList.toggle('bad', bad);
}

// ---------------------------------------------------------------- stale results
// The results on screen belong to an earlier fit (other data loaded, or this data's fit was
// refused): greyed, said so above them, and Simulate off until a fit of the loaded data succeeds.
function markStale(why) {
  fit.doc = null;
  $('#fit-simulate').disabled = true;
  if (!fit.shown) return;
  const note = $('#fit-results-note');
  note.textContent = `The results below are of the earlier fit of ${fit.shown}; ${why}`;
  note.hidden = false;
  for (const el of document.querySelectorAll('#view-fit .results > section')) setStale(el, true);
}

function markFresh() {
  $('#fit-results-note').hidden = true;
  const oldCompare = !!fit.compareOf && fit.compareOf !== fit.doc;
  for (const el of document.querySelectorAll('#view-fit .results > section')) setStale(el, el.id === 'fit-compare-panel' && oldCompare);
  $('#fit-compare-note').hidden = !oldCompare;
}

// Greys a results section's content (its notes stay legible).
function setStale(section, on) {
  section.classList.toggle('is-stale', on);
  for (const c of section.children) if (!c.classList.contains('note')) c.classList.toggle('stale', on);
}

// ---------------------------------------------------------------- data in
function useDataset(text, name) {
  const lines = text.split(/\r?\n/).filter((l) => l.trim());
  const rows = Math.max(0, lines.length - 1);
  $('#fit-errors').hidden = true;
  markStale(`${name} is loaded${rows ? '; press Fit to fit it.' : ', with nothing to fit.'}`);
  if (!rows) {
    // Nothing the fitter could use: said, and Fit stays off (it would only be refused).
    fit.csv = null; fit.name = null;
    $('#fit-dataset').textContent = lines.length ? `${name}: a header and no data rows.` : `${name}: empty file, no rows.`;
    $('#fit-run').disabled = true;
    setFitStatus(`No rows in ${name}: load a bench CSV with data rows.`, true);
    return;
  }
  fit.csv = text; fit.name = name;
  $('#fit-dataset').textContent = `${name}: ${rows} rows.`;
  $('#fit-run').disabled = false;
  setFitStatus('Data loaded; press Fit.');
}

function parseCsv(text) {
  const lines = text.trim().split(/\r?\n/);
  const head = lines[0].split(',').map((h) => h.trim());
  return lines.slice(1).filter((l) => l.trim()).map((l) => {
    const cells = l.split(',');
    return Object.fromEntries(head.map((h, i) => [h, Number(cells[i])]));
  });
}

// Rows of each operating point in input order (the server's grouping, CONTRACT.md).
function rowsByPoint(doc) {
  let rows;
  try { rows = parseCsv(fit.csv); } catch { return new Map(); }
  const key = (r, f, w) => `${r}|${f}|${w}`;
  const groups = new Map();
  for (const r of rows) {
    const k = key(r.ratio_geometric, Math.round(r.force_sec_n / 100) * 100, Math.round(r.omega_pri_rad_s / 5) * 5);
    if (!groups.has(k)) groups.set(k, []);
    groups.get(k).push(r);
  }
  const out = new Map();
  for (const op of doc.operating_points) {
    const g = groups.get(key(op.ratio_geometric, op.force_sec_n, op.omega_pri_rad_s));
    if (g && g.length === op.n) out.set(op, g);
  }
  return out;
}

// ---------------------------------------------------------------- rendering
const num = (v, p = 4) => (v == null || !Number.isFinite(v) ? '–' : Math.abs(v) >= 1e5 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(p - 1) : (+v.toPrecision(p)).toString());
const pm = (v, s, p = 4) => `${num(v, p)} ± ${num(s, 2)}`;

function renderTable(doc) {
  const t = $('#fit-table');
  const paramNames = [...new Set(doc.operating_points.flatMap((o) => Object.keys(o.params)))];
  const head = ['r_G', 'F_sec [N]', 'ω_pri [rad/s]', 'n', 'model', ...paramNames, 'r_w0', 'μ_max', 's_sat', 'η_max', 'at slip', 'T_loss [N m]', 'r_T', 'RMSE', 'R²'];
  const rows = doc.operating_points.map((o) => [
    num(o.ratio_geometric), num(o.force_sec_n), num(o.omega_pri_rad_s), o.n, o.model,
    ...paramNames.map((n) => (o.params[n] ? pm(o.params[n].value, o.params[n].stderr) : '–')),
    pm(o.r_speed_no_slip, o.r_speed_no_slip_stderr, 6), num(o.mu_max), num(o.slip_saturation), num(o.eta_max), num(o.slip_eta_max),
    pm(o.torque_loss_nm, o.torque_loss_nm_stderr), pm(o.r_torque, o.r_torque_stderr), num(o.rmse, 3), num(o.r2, 6),
  ]);
  t.textContent = '';
  const thead = t.createTHead().insertRow();
  head.forEach((h, i) => { const th = document.createElement('th'); th.scope = 'col'; th.textContent = h; if (i === 4) th.className = 'l'; thead.append(th); });
  const tb = t.createTBody();
  for (const [i, r] of rows.entries()) {
    const tr = tb.insertRow();
    tr.dataset.op = String(i);
    r.forEach((c, j) => { const td = tr.insertCell(); td.textContent = String(c); if (j === 4) td.className = 'l'; });
    const failed = doc.operating_points[i].failed;
    if (failed?.length) tr.title = failed.map((f) => `${f.model}: ${f.reason}`).join('; ');
  }
  const cap = t.createCaption();
  cap.className = 'hint';
  const models = [...new Set(doc.operating_points.map((o) => o.model))].join(', ');
  const worst = Math.min(...doc.operating_points.map((o) => o.r2));
  cap.textContent = `${doc.operating_points.length} operating points; chosen model(s): ${models}; lowest R² = ${num(worst, 6)}.`;
}

function renderTraction(doc) {
  const box = $('#plot-traction');
  for (const k of Object.keys(fit.plots)) if (k.startsWith('traction')) { fit.plots[k].u?.destroy(); delete fit.plots[k]; }
  box.textContent = '';
  const ratios = [...new Set(doc.operating_points.map((o) => o.ratio_geometric))].sort((a, b) => a - b);
  const forces = [...new Set(doc.operating_points.map((o) => o.force_sec_n))].sort((a, b) => a - b);
  const omegas = [...new Set(doc.operating_points.map((o) => o.omega_pri_rad_s))].sort((a, b) => a - b);
  const dashes = [undefined, [6, 3], [2, 3], [8, 3, 2, 3]];
  for (const r of ratios) {
    const fig = document.createElement('figure');
    fig.className = 'plot';
    fig.dataset.ratio = String(r);
    box.append(fig);
    const sets = [];
    for (const o of doc.operating_points.filter((p) => p.ratio_geometric === r)) {
      const color = COLORS[forces.indexOf(o.force_sec_n) % COLORS.length];
      const tag = `F ${o.force_sec_n / 1000} kN, ω ${o.omega_pri_rad_s}`;
      sets.push({ label: `${tag} measured`, x: o.samples.slip, y: o.samples.mu_eff, color, points: true });
      sets.push({ label: `${tag} ${o.model}`, x: o.curve.slip, y: o.curve.mu_eff, color, dash: dashes[omegas.indexOf(o.omega_pri_rad_s) % dashes.length] });
    }
    const p = new XYPlot(fig, { title: `r_G = ${r}`, xLabel: 'slip', yLabel: 'μ_eff', legend: false, height: 230 });
    p.set(sets);
    fit.plots[`traction_${r}`] = p;
  }
  colourKey($('#traction-legend'), 'Points: measured; lines: fitted model. Colour = clamp force F_sec:',
    forces.map((f, i) => [COLORS[i % COLORS.length], `${f / 1000} kN`]), `; line dash = primary speed (${omegas.join(', ')} rad/s).`);
}

// A key of colour swatches: "intro [■ label] [■ label] … tail".
function colourKey(box, intro, items, tail = '') {
  box.textContent = intro;
  for (const [color, label] of items) {
    const k = document.createElement('span');
    k.className = 'key';
    const sw = document.createElement('span');
    sw.className = 'swatch'; sw.style.background = color;
    k.append(sw, label);
    box.append(' ', k);
  }
  if (tail) box.append(tail);
}

function renderLossEfficiency(doc) {
  const groups = rowsByPoint(doc);
  const ratios = [...new Set(doc.operating_points.map((o) => o.ratio_geometric))].sort((a, b) => a - b);
  const lossSets = []; const effSets = []; const optSets = [];
  for (const [i, r] of ratios.entries()) {
    const color = COLORS[i % COLORS.length];
    const ops = doc.operating_points.filter((o) => o.ratio_geometric === r);
    const lx = []; const ly = []; const ex = []; const ey = []; const ox = []; const oy = [];
    for (const o of ops) {
      const rows = groups.get(o);
      if (rows) {
        rows.forEach((row, k) => { lx.push(o.samples.slip[k]); ly.push(row.torque_pri_nm - o.r_torque * row.torque_sec_nm); });
      }
      ex.push(...o.samples.slip); ey.push(...o.samples.efficiency);
      ox.push(o.slip_eta_max); oy.push(o.eta_max);
    }
    if (lx.length) lossSets.push({ label: `r_G ${r} measured T_pri − r_T·T_sec`, x: lx, y: ly, color, points: true });
    for (const o of ops) {
      const sMax = Math.max(...o.samples.slip);
      lossSets.push({ label: `r_G ${r} F ${o.force_sec_n / 1000} kN ω ${o.omega_pri_rad_s} fitted T_loss`, x: [0, sMax], y: [o.torque_loss_nm, o.torque_loss_nm], color });
    }
    effSets.push({ label: `r_G ${r} measured`, x: ex, y: ey, color, points: true });
    for (const o of ops) {
      effSets.push({ label: `r_G ${r} F ${o.force_sec_n / 1000} kN ω ${o.omega_pri_rad_s} fitted η`, x: o.curve.slip, y: o.curve.efficiency, color });
    }
    optSets.push({ label: `r_G ${r} fitted optimum η_max`, x: ox, y: oy, color: '#000', points: true });
  }
  if (!fit.plots.loss) fit.plots.loss = new XYPlot($('#plot-torque-loss'), { title: 'Torque loss vs slip (lines: Eq. 9 fit per operating point)', xLabel: 'slip', yLabel: 'T_loss [N m]', legend: false });
  if (!fit.plots.eff) fit.plots.eff = new XYPlot($('#plot-efficiency'), { title: 'Efficiency vs slip (lines: fitted curve per operating point; black: its optimum)', xLabel: 'slip', yLabel: 'η', legend: false });
  fit.plots.loss.set(lossSets);
  fit.plots.eff.set([...effSets, ...optSets]);
  $('#plot-efficiency').dataset.legend = ratios.map((r, i) => `${r}:${COLORS[i]}`).join(' ');
  // Colour here is the ratio, not the clamp force of the traction plots above: keyed.
  colourKey($('#loss-legend'), 'Colour = geometric ratio r_G (not clamp force as above):',
    ratios.map((r, i) => [COLORS[i % COLORS.length], `r_G ${r}`]),
    '; points: measured; lines: fitted per operating point (torque loss: T_loss, Eq. 9; efficiency: η curve); black points: each operating point\'s optimum η_max.');
}

// ---------------------------------------------------------------- fitted simulation
const CMP_KEYS = ['stall_torque_out_nm', 'stall_slip_abs', 'stall_power_variator_w', 'stall_power_engine_w', 'launch_accel_mean_m_s2',
  'time_0_30_kmh_s', 'max_abs_slip', 'min_ratio_geometric', 'final_vehicle_speed_m_s', 'energy_engine_j', 'energy_loss_slip_j', 'energy_loss_torque_j'];

// A change in per cent to two decimals; one that rounds to zero is 0.00 %, not -0.00 %.
function percent(v) {
  const t = v.toFixed(2);
  return `${Number(t) === 0 ? '0.00' : t} %`;
}

// The SI unit of a summary figure, from its name's suffix (the values are shown in SI).
function siUnit(name) {
  const units = [['_l_per_100km', 'L/100 km'], ['_rad_s', 'rad/s'], ['_m_s2', 'm/s²'], ['_m_s', 'm/s'], ['_nm', 'N m'], ['_w', 'W'],
    ['_j', 'J'], ['_g', 'g'], ['_m', 'm'], ['_s', 's'], ['_n', 'N']];
  return units.find(([suffix]) => name.endsWith(suffix))?.[1] ?? '–';
}

function renderCompare(def, fitted) {
  const box = $('#fit-compare');
  box.textContent = '';
  const t = document.createElement('table');
  t.className = 'data';
  t.innerHTML = '<thead><tr><th class="l" scope="col">figure</th><th class="l" scope="col">unit</th><th scope="col">default variator</th><th scope="col">fitted variator</th><th scope="col">change</th></tr></thead>';
  const tb = t.createTBody();
  const keys = CMP_KEYS.filter((k) => k in def.summary).concat(Object.keys(def.summary).filter((k) => !CMP_KEYS.includes(k)));
  for (const k of keys) {
    const a = def.summary[k]; const b = fitted.summary[k];
    const tr = tb.insertRow();
    tr.dataset.key = k;
    const rel = typeof a === 'number' && typeof b === 'number' && a !== 0 ? percent((b - a) / Math.abs(a) * 100) : '–';
    [k, siUnit(k), num(a, 5), num(b, 5), rel].forEach((c, j) => { const td = tr.insertCell(); td.textContent = String(c); if (j < 2) td.className = 'l'; });
  }
  const extra = tb.insertRow();
  ['energy residual', '–', num(def.diagnostics.energy_residual_rel, 3), num(fitted.diagnostics.energy_residual_rel, 3), ''].forEach((c, j) => { const td = extra.insertCell(); td.textContent = c; if (j < 2) td.className = 'l'; });
  box.append(t);

  const merged = {
    time_s: def.signals.time_s,
    def_torque: def.signals.torque_out_nm, fit_torque: fitted.signals.torque_out_nm,
    def_slip: def.signals.slip, fit_slip: fitted.signals.slip,
    def_v: def.signals.vehicle_speed_m_s, fit_v: fitted.signals.vehicle_speed_m_s,
  };
  const tEnd = def.signals.time_s.at(-1);
  if (!fit.plots.cmpTorque) {
    fit.plots.cmpTorque = new TimePlot($('#plot-fit-compare-torque'), {
      title: 'Output torque and vehicle speed', yLabel: 'N m', y2Label: 'km/h',
      series: [
        { label: 'T_out default', sig: 'def_torque', color: COLORS[0] },
        { label: 'T_out fitted', sig: 'fit_torque', color: COLORS[1], dash: [6, 4] },
        { label: 'v default [km/h]', sig: 'def_v', color: COLORS[2], scale: 'y2', k: 3.6 },
        { label: 'v fitted [km/h]', sig: 'fit_v', color: COLORS[3], scale: 'y2', dash: [6, 4], k: 3.6 },
      ],
    }, 'gncvt-fit');
    fit.plots.cmpSlip = new TimePlot($('#plot-fit-compare-slip'), {
      title: 'Slip', yLabel: 'slip [%]',
      series: [
        { label: 'slip default [%]', sig: 'def_slip', color: COLORS[0], k: 100 },
        { label: 'slip fitted [%]', sig: 'fit_slip', color: COLORS[1], dash: [6, 4], k: 100 },
      ],
    }, 'gncvt-fit');
  }
  fit.plots.cmpTorque.set(merged, tEnd);
  fit.plots.cmpSlip.set(merged, tEnd);
}

// ---------------------------------------------------------------- wiring
export function initFit({ api }) {
  $('#fit-use-default').addEventListener('click', async () => {
    setFitStatus('Loading the default dataset…');
    try {
      useDataset(await getText(`${api}/datasets/bench-default`), 'default bench dataset');
    } catch (e) { showFitError(e instanceof ApiError ? e : { message: errorText(e) }); }
  });
  $('#fit-upload').addEventListener('change', async (ev) => {
    const file = ev.target.files?.[0];
    // Emptied once read, so choosing the same file again (after the default dataset) reads it again.
    ev.target.value = '';
    if (file) useDataset(await file.text(), file.name);
  });
  $('#fit-run').addEventListener('click', async () => {
    if (!fit.csv) return;
    $('#fit-errors').hidden = true;
    $('#fit-run').disabled = true; $('#fit-simulate').disabled = true;
    const model = $('#fit-model').value;
    setFitStatus(`Fitting (${model})…`);
    try {
      const doc = await postCsv(`${api}/fits?model=${encodeURIComponent(model)}`, fit.csv);
      fit.doc = doc;
      renderTable(doc);
      renderTraction(doc);
      renderLossEfficiency(doc);
      fit.shown = fit.name;
      markFresh();
      setFitStatus(`done: fitted ${doc.operating_points.length} operating points of ${fit.name} (${model}).`);
      $('#fit-simulate').disabled = false;
    } catch (e) {
      showFitError(e instanceof ApiError ? e : { message: errorText(e) });
      markStale(`the fit of ${fit.name} ${e instanceof ApiError ? 'was refused' : 'did not run'}.`);
    } finally {
      $('#fit-run').disabled = !fit.csv;
    }
  });
  $('#fit-simulate').addEventListener('click', async () => {
    if (!fit.doc) return;
    const doc = fit.doc;
    $('#fit-simulate').disabled = true;
    setFitStatus('Simulating paper_fig8 on the default and the fitted variator…');
    try {
      const [def, fitted] = await Promise.all([
        postJson(`${api}/simulations`, { scenario: 'paper_fig8' }),
        postJson(`${api}/simulations`, { scenario: 'paper_fig8', parameters: { variator: doc.variator } }),
      ]);
      fit.compare = { default: def.summary, fitted: fitted.summary };
      renderCompare(def, fitted);
      fit.compareOf = doc;
      markFresh();
      setFitStatus('done: paper_fig8 on the fitted variator, compared with the default run.');
    } catch (e) {
      showFitError(e instanceof ApiError ? e : { message: errorText(e) });
    } finally {
      $('#fit-simulate').disabled = !fit.doc;
    }
  });
}
