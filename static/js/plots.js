// uPlot wrappers: time plots with a shared cursor, and x/y scatter-with-curve plots.
import uPlot from '../vendor/uPlot.esm.js';

export const COLORS = ['#1f5fbf', '#d1495b', '#2a9d8f', '#e9a23b', '#6a4c93', '#3d3d3d', '#8ab17d', '#c05299'];

const fmt = (v) => (v == null || Number.isNaN(v) ? '–' : Math.abs(v) >= 1000 || Math.abs(v) < 0.01 && v !== 0 ? v.toPrecision(4) : (+v.toPrecision(4)).toString());

// A "nice" step (1, 2 or 5 times a power of ten) near `raw`.
function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(raw));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}
const decimalsOf = (step) => Math.max(0, -Math.floor(Math.log10(step) + 1e-9));

/**
 * Tick positions (in the scale's unit) of an axis showing the scale times k: round values in
 * the axis's own unit (0, 5, 10, 15 L/h), not relabelled ticks of the other unit (0, 9.66, 19.3).
 */
export function scaledSplits(min, max, k, count) {
  if (!(k > 0) || !Number.isFinite(min) || !Number.isFinite(max) || max <= min) return [];
  const lo = min * k; const hi = max * k;
  const step = niceStep((hi - lo) / Math.max(1, count));
  const out = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toFixed(decimalsOf(step) + 2) / k);
  return out;
}

function widthOf(el) {
  return Math.max(240, Math.floor(el.clientWidth - 10));
}

/**
 * Runs of equal value in a column: [{value, t0, t1}], each run from the sample where the value
 * starts to the sample where the next one starts (the last to the last sample).
 */
export function runsOf(t, col) {
  const runs = [];
  const n = Math.min(t?.length ?? 0, col?.length ?? 0);
  for (let i = 0; i < n; i++) {
    const v = col[i];
    if (v == null || Number.isNaN(v)) continue;
    const last = runs.at(-1);
    if (last && last.value === v) last.t1 = t[i];
    else {
      if (last) last.t1 = t[i];
      runs.push({ value: v, t0: t[i], t1: t[i] });
    }
  }
  return runs;
}

/**
 * A uPlot plugin shading the plot background by the runs of one signal (the driveline mode).
 * band: {sig, fills: {value: css colour}}; cols() gives the columns being drawn.
 */
function bandPlugin(band, cols) {
  return {
    hooks: {
      drawClear: (u) => {
        const c = cols();
        const runs = runsOf(c?.time_s, c?.[band.sig]);
        if (!runs.length) return;
        const { ctx } = u;
        const { top, height } = u.bbox;
        ctx.save();
        for (const r of runs) {
          const fill = band.fills[r.value];
          if (!fill) continue;
          const x0 = u.valToPos(r.t0, 'x', true);
          const x1 = u.valToPos(r.t1, 'x', true);
          ctx.fillStyle = fill;
          ctx.fillRect(x0, top, Math.max(1, x1 - x0), height);
        }
        ctx.restore();
      },
    },
  };
}

/**
 * A plot of signals against time_s.
 * spec: {title, height?, yLabel, y2Label?, y2Axis? ({k: () => factor}: a right axis showing y times k),
 *        series: [{label, sig, color, dash?, scale? ('y'|'y2'), k? (display factor), width?, value? (v => legend text),
 *                  show? (false: off until its legend entry is clicked)}],
 *        band? ({sig, fills}: background shaded by that signal's runs)}
 * A <figcaption> already in the element stays, below the plot.
 */
export class TimePlot {
  constructor(el, spec, syncKey) {
    this.el = el; this.spec = spec; this.syncKey = syncKey; this.tEnd = null; this.cols = null;
    this.build();
  }

  build() {
    const s = this.spec;
    const series = [{ label: 't [s]', value: (u, v) => fmt(v) }];
    for (const [i, d] of s.series.entries()) {
      series.push({
        label: d.label, stroke: d.color || COLORS[i % COLORS.length], width: d.width || 1.5, _dash: d.dash,
        dash: d.dash, scale: d.scale || 'y', value: d.value ? (u, v) => d.value(v) : (u, v) => fmt(v), spanGaps: false, points: { show: false },
        show: d.show ?? true,
      });
    }
    const axes = [
      { label: 't [s]', size: 34, labelSize: 16 },
      { scale: 'y', label: s.yLabel, size: 56, labelSize: 16 },
    ];
    const scales = {
      x: { time: false, range: (u, lo, hi) => [0, Math.max(this.tEnd ?? 0, hi ?? 1, 1e-6)] },
      y: s.yRange ? { range: s.yRange } : { auto: true, range: (u, lo, hi) => this.range('y', lo, hi, s.yMinSpan) },
    };
    if (s.y2Axis) {
      // A second unit of the same quantity: an axis on the y scale whose ticks are round
      // values of its own unit, placed where they fall on the first.
      const k = s.y2Axis.k;
      let step = 1;
      axes.push({ scale: 'y', side: 1, label: s.y2Label, grid: { show: false }, size: 56, labelSize: 16,
        splits: (u, i, min, max, incr) => {
          const splits = scaledSplits(min, max, k(), Math.round((max - min) / incr));
          step = splits.length > 1 ? (splits[1] - splits[0]) * k() : 1;
          return splits;
        },
        values: (u, splits) => splits.map((v) => (v * k()).toFixed(decimalsOf(step))) });
    } else if (s.series.some((d) => d.scale === 'y2')) {
      // The right axis may take the colour of its series (y2Color), to show which it belongs to.
      axes.push({ scale: 'y2', side: 1, label: s.y2Label, grid: { show: false }, size: 56, labelSize: 16,
        ...(s.y2Color ? { stroke: s.y2Color } : {}) });
      scales.y2 = { auto: true, range: (u, lo, hi) => this.range('y2', lo, hi, s.y2MinSpan) };
    }
    const opts = {
      title: s.title, width: widthOf(this.el), height: s.height || 230, series, axes, scales,
      cursor: { sync: { key: this.syncKey, setSeries: false }, drag: { x: true, y: false } },
      // Legend swatches drawn like their lines: dashed or dotted for a dashed series.
      legend: { live: true, markers: { dash: (u, i) => { const d = u.series[i]._dash; return !d ? 'solid' : d[0] <= 3 ? 'dotted' : 'dashed'; } } },
      plugins: s.band ? [bandPlugin(s.band, () => this.cols)] : [],
    };
    for (const child of [...this.el.children]) if (child.tagName !== 'FIGCAPTION') child.remove();
    this.u = new uPlot(opts, this.data(), this.el);
    for (const cap of this.el.querySelectorAll(':scope > figcaption')) this.el.append(cap);
    this.u.root.setAttribute('aria-label', s.title);
    if (!this.ro) {
      this.ro = new ResizeObserver(() => {
        const w = widthOf(this.el);
        if (this.u && Math.abs(w - this.u.width) > 2) this.u.setSize({ width: w, height: this.u.height });
      });
      this.ro.observe(this.el);
    }
  }

  data() {
    const c = this.cols;
    const t = c?.time_s || [];
    const out = [t];
    for (const d of this.spec.series) {
      const col = c?.[d.sig] || [];
      const k = typeof d.k === 'function' ? d.k() : (d.k ?? 1);
      out.push(k === 1 ? col : col.map((v) => (v == null ? null : v * k)));
    }
    return out;
  }

  /** Sets the columns (signals by name) and redraws. */
  set(cols, tEnd) {
    this.cols = cols; if (tEnd != null) this.tEnd = tEnd;
    this.u.setData(this.data());
  }

  respec(spec) { this.spec = spec; this.lastRange = {}; this.u?.destroy(); this.build(); }

  /**
   * The range of a y scale over [lo, hi], the data's extremes: uPlot's padded range, but never
   * narrower than minSpan (the spec's, default 1 unit). Data all at one value (the first
   * frames of a live run: everything 0) keep the plot's last range when it holds that value,
   * or get minSpan around it (from 0 up for a value at 0), instead of uPlot's 0–100.
   */
  range(key, lo, hi, minSpan = 1) {
    this.lastRange ??= {};
    if (lo == null || hi == null || !Number.isFinite(lo) || !Number.isFinite(hi)) return this.lastRange[key] ?? [0, minSpan];
    if (hi - lo >= minSpan * 1e-3) {
      let [a, b] = uPlot.rangeNum(lo, hi, 0.1, true);
      if (b - a < minSpan) {
        const c = (lo + hi) / 2;
        [a, b] = lo >= 0 && c - minSpan / 2 < 0 ? [0, minSpan] : hi <= 0 && c + minSpan / 2 > 0 ? [-minSpan, 0] : [c - minSpan / 2, c + minSpan / 2];
      }
      return (this.lastRange[key] = [a, b]);
    }
    const last = this.lastRange[key];
    if (last && lo >= last[0] && hi <= last[1]) return last;
    const v = (lo + hi) / 2;
    const half = Math.max(minSpan, Math.abs(v) * 0.2) / 2;
    return v === 0 ? [0, minSpan] : v > 0 && v - half < 0 ? [0, v + half] : v < 0 && v + half > 0 ? [v - half, 0] : [v - half, v + half];
  }

  /** Points drawn per series (for tests). */
  lengths() {
    const d = this.u.data;
    return Object.fromEntries(this.spec.series.map((s, i) => [s.label, d[i + 1].filter((v) => v != null && Number.isFinite(v)).length]));
  }
}

/**
 * A plot of several (x, y) sets on one x axis, each drawn as points or as a line.
 * sets: [{label, x: [...], y: [...], color, points: bool, dash?}]
 * categories: labels of a categorical x axis (x is then the index 0, 1, … into it).
 */
export class XYPlot {
  constructor(el, { title, xLabel, yLabel, height, legend, categories }) {
    this.el = el; this.title = title; this.xLabel = xLabel; this.yLabel = yLabel; this.height = height || 240;
    this.legend = legend ?? true; this.sets = []; this.categories = categories || null;
  }

  set(sets) {
    this.sets = sets;
    const tables = sets.map((s) => {
      const idx = s.x.map((_, i) => i).sort((a, b) => s.x[a] - s.x[b]);
      return [idx.map((i) => s.x[i]), idx.map((i) => s.y[i])];
    });
    const data = tables.length ? uPlot.join(tables) : [[]];
    const cats = this.categories;
    const series = [{ label: this.xLabel, value: cats ? (u, v) => (v == null ? '–' : cats[v] ?? '–') : (u, v) => fmt(v) }];
    for (const s of sets) {
      series.push(s.points
        ? { label: s.label, stroke: s.color, fill: s.color, width: 0, paths: () => null, points: { show: true, size: s.size || 4, stroke: s.color, fill: s.color }, value: (u, v) => fmt(v) }
        : { label: s.label, stroke: s.color, width: 1.5, dash: s.dash, spanGaps: true, points: { show: false }, value: (u, v) => fmt(v) });
    }
    this.u?.destroy();
    this.el.textContent = '';
    this.u = new uPlot({
      title: this.title, width: widthOf(this.el), height: this.height, series,
      axes: [cats
        ? { label: this.xLabel, size: 34, labelSize: 16, splits: () => cats.map((_, i) => i), values: (u, splits) => splits.map((i) => cats[i] ?? '') }
        : { label: this.xLabel, size: 34, labelSize: 16 }, { label: this.yLabel, size: 56, labelSize: 16 }],
      scales: { x: cats ? { time: false, range: () => [-0.5, cats.length - 0.5] } : { time: false } }, legend: { show: this.legend, live: this.legend },
      cursor: { drag: { x: true, y: false } },
    }, data, this.el);
    this.u.root.setAttribute('aria-label', this.title);
    if (!this.ro) {
      this.ro = new ResizeObserver(() => {
        const w = widthOf(this.el);
        if (this.u && Math.abs(w - this.u.width) > 2) this.u.setSize({ width: w, height: this.u.height });
      });
      this.ro.observe(this.el);
    }
  }

  lengths() {
    if (!this.u) return {};
    const d = this.u.data;
    return Object.fromEntries(this.sets.map((s, i) => [s.label, d[i + 1].filter((v) => v != null && Number.isFinite(v)).length]));
  }
}
