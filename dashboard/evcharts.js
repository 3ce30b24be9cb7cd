/* evcharts.js: the chart code shared by the live dashboard (index.html) and the HTML reports
 * (evtelem report, evtelem sim --report): a bounded ring of points, time-synced uPlot line
 * charts with drag zoom, a pie in SVG, and a track map (Leaflet, no tile server needed)
 * coloured by residual, with the charts' cursor shown on the map.
 *
 * A classic script, not an ES module: a report inlines its scripts (inline module scripts
 * cannot import one another), and mosquitto's http_dir sends no Content-Type, which browsers
 * refuse for module scripts. Needs the globals uPlot and L (Leaflet). Defines window.evcharts. */
(function (g) {
  'use strict';

  const COLORS = {
    measured: '#1f6fb4', model: '#d9731a', residual: '#7a3fa8', speed: '#2a8c4a',
    elevation: '#8a6d3b', a: '#1f6fb4', b: '#d9731a', c: '#2a8c4a', d: '#b8323c', e: '#7a3fa8',
    f: '#555555',
  };

  /* A bounded ring of rows, sorted by its first column (x), stored in Float64Arrays of twice
   * the capacity so that a window is one contiguous run: when the write end reaches the end
   * of the buffer the live part is copied to the front (amortised O(1) per row). NaN stands
   * for a missing value; slice() turns it into the null uPlot draws as a gap. Each row has a
   * key (its identity in the stream) so that a message delivered twice is recognised. */
  class Ring {
    constructor(cap, names) {
      this.cap = cap;
      this.names = names.slice();
      this.cols = {};
      for (const n of names) this.cols[n] = new Float64Array(2 * cap);
      this.keys = new Array(2 * cap);
      this.keySet = new Set();
      this.start = 0;
      this.end = 0;
      this.evicted = 0;
    }
    get length() { return this.end - this.start; }
    has(key) { return this.keySet.has(key); }
    clear() { this.start = this.end = 0; this.keySet.clear(); this.evicted = 0; }
    /* Adds a row (an object name -> number or null); returns its index. */
    push(key, row) {
      const x0 = this.cols[this.names[0]];
      if (this.length === this.cap) {
        this.keySet.delete(this.keys[this.start]);
        this.keys[this.start] = undefined;
        this.start++;
        this.evicted++;
      }
      if (this.end === 2 * this.cap) {
        for (const n of this.names) this.cols[n].copyWithin(0, this.start, this.end);
        this.keys.copyWithin(0, this.start, this.end);
        this.end -= this.start;
        this.start = 0;
      }
      const x = num(row[this.names[0]]);
      let i = this.end;
      while (i > this.start && x0[i - 1] > x) i--; /* late arrivals: rare, kept in order */
      if (i < this.end) {
        for (const n of this.names) this.cols[n].copyWithin(i + 1, i, this.end);
        this.keys.copyWithin(i + 1, i, this.end);
      }
      for (const n of this.names) this.cols[n][i] = num(row[n]);
      this.keys[i] = key;
      this.keySet.add(key);
      this.end++;
      return i - this.start;
    }
    x(i) { return this.cols[this.names[0]][this.start + i]; }
    get(name, i) { const v = this.cols[name][this.start + i]; return Number.isNaN(v) ? null : v; }
    key(i) { return this.keys[this.start + i]; }
    /* The first index whose x is >= x. */
    lowerBound(x) {
      const c = this.cols[this.names[0]];
      let lo = this.start, hi = this.end;
      while (lo < hi) { const m = (lo + hi) >> 1; if (c[m] < x) lo = m + 1; else hi = m; }
      return lo - this.start;
    }
    /* Values [from, to) of a column as an Array, NaN as null. */
    slice(name, from, to) {
      const c = this.cols[name], out = new Array(to - from);
      for (let i = from, k = 0; i < to; i++, k++) {
        const v = c[this.start + i];
        out[k] = Number.isNaN(v) ? null : v;
      }
      return out;
    }
  }

  function num(v) {
    return typeof v === 'number' && Number.isFinite(v) ? v : NaN;
  }

  /* Charts that share a sync group move their cursor together (uPlot's sync) and zoom
   * together (setScale on x passed on); listeners hear the cursor's x for the map. */
  const groups = {};
  function group(name) {
    if (!groups[name]) groups[name] = {charts: [], cursorFns: [], zoomFns: [], busy: false};
    return groups[name];
  }

  function fmtTick(v, dec) {
    if (v == null) return '';
    return Math.abs(v) >= 1000 ? v.toFixed(0) : v.toFixed(dec);
  }

  /* A line chart in el (the data-plot element). spec: {title, x: {label, time}, series:
   * [{label, color, scale ('y' or 'y2'), unit, points, step}], sync, height}; data: [xs,
   * ys...] as uPlot takes it. Returns the uPlot instance (el.evchart). */
  function lineChart(el, spec, data) {
    const sync = spec.sync || null;
    const grp = sync ? group(sync) : null;
    const hasY2 = spec.series.some(s => s.scale === 'y2');
    const units = {y: null, y2: null};
    for (const s of spec.series) if (!units[s.scale || 'y']) units[s.scale || 'y'] = s.unit || '';
    const series = [{label: spec.x.label, value: spec.x.time ? undefined : (u, v) => fmtTick(v, 1)}];
    for (const s of spec.series) {
      series.push({
        label: s.label, stroke: s.color || COLORS.a, width: s.width || 1.5, scale: s.scale || 'y',
        spanGaps: false, paths: s.points ? () => null : (s.step ? uPlot.paths.stepped({align: 1}) : undefined),
        points: s.points ? {show: true, size: 3, stroke: s.color, fill: s.color} : {show: false},
        value: (u, v) => v == null ? '-' : v.toFixed(s.dec != null ? s.dec : 2),
      });
    }
    const axes = [
      {label: spec.x.time ? undefined : spec.x.label, size: 40},
      {label: units.y, scale: 'y', size: 56},
    ];
    if (hasY2) axes.push({label: units.y2, scale: 'y2', side: 1, grid: {show: false}, size: 56});
    const scales = {x: {time: !!spec.x.time}};
    if (spec.yRange) scales.y = {range: spec.yRange};
    const width = Math.max(240, Math.floor(el.clientWidth || 600));
    const opts = {
      title: spec.title, width, height: spec.height || 200, series, axes, scales,
      legend: {live: true},
      cursor: {
        sync: sync ? {key: sync, setSeries: false} : undefined,
        drag: {x: true, y: false, setScale: true},
      },
      hooks: {
        setCursor: [u => {
          if (!grp) return;
          const i = u.cursor.idx, x = i == null ? null : u.data[0][i];
          for (const f of grp.cursorFns) f(x, u);
        }],
        setScale: [(u, key) => {
          if (!grp || key !== 'x' || grp.busy) return;
          grp.busy = true;
          const {min, max} = u.scales.x;
          for (const c of grp.charts) if (c !== u && c.data[0].length) c.setScale('x', {min, max});
          for (const f of grp.zoomFns) f(min, max, u);
          grp.busy = false;
        }],
      },
    };
    el.textContent = '';
    const u = new uPlot(opts, data, el);
    u.evspec = spec;
    if (grp) grp.charts.push(u);
    el.evchart = u;
    el.dataset.points = String(data[0].length);
    if (g.ResizeObserver) {
      new ResizeObserver(() => {
        const w = Math.max(240, Math.floor(el.clientWidth));
        if (Math.abs(w - u.width) > 2) u.setSize({width: w, height: u.height});
      }).observe(el);
    }
    return u;
  }

  /* New data for a chart; range [min, max] of x to show, or null for all of it. */
  function setChartData(el, data, range) {
    const u = el.evchart;
    el.dataset.points = String(data[0].length);
    u.setData(data, !range);
    if (range && data[0].length) u.setScale('x', {min: range[0], max: range[1]});
  }

  /* A pie of named parts (SVG, with a legend of value and share). */
  function pie(el, spec, parts) {
    const NS = 'http://www.w3.org/2000/svg';
    const total = parts.reduce((a, p) => a + Math.max(0, p.value), 0);
    const colors = [COLORS.a, COLORS.b, COLORS.c, COLORS.d, COLORS.e, COLORS.f];
    el.textContent = '';
    const h = document.createElement('div');
    h.className = 'ev-title';
    h.textContent = spec.title;
    el.appendChild(h);
    const svg = document.createElementNS(NS, 'svg');
    svg.setAttribute('viewBox', '-110 -110 220 220');
    svg.setAttribute('width', '220');
    svg.setAttribute('height', '220');
    let a0 = -Math.PI / 2;
    parts.forEach((p, i) => {
      const frac = total > 0 ? Math.max(0, p.value) / total : 0;
      if (frac <= 0) return;
      const a1 = a0 + frac * 2 * Math.PI;
      let shape;
      if (frac >= 0.9999) {
        shape = document.createElementNS(NS, 'circle');
        shape.setAttribute('r', '100');
      } else {
        shape = document.createElementNS(NS, 'path');
        const large = a1 - a0 > Math.PI ? 1 : 0;
        shape.setAttribute('d', `M0,0 L${100 * Math.cos(a0)},${100 * Math.sin(a0)} ` +
          `A100,100 0 ${large} 1 ${100 * Math.cos(a1)},${100 * Math.sin(a1)} Z`);
      }
      shape.setAttribute('fill', colors[i % colors.length]);
      shape.setAttribute('stroke', '#fff');
      const t = document.createElementNS(NS, 'title');
      t.textContent = `${p.label}: ${p.value.toFixed(3)} ${spec.unit}`;
      shape.appendChild(t);
      svg.appendChild(shape);
      a0 = a1;
    });
    el.appendChild(svg);
    const ul = document.createElement('ul');
    ul.className = 'ev-legend';
    parts.forEach((p, i) => {
      const li = document.createElement('li');
      const sw = document.createElement('span');
      sw.className = 'ev-swatch';
      sw.style.background = colors[i % colors.length];
      li.appendChild(sw);
      li.appendChild(document.createTextNode(
        `${p.label}: ${p.value.toFixed(3)} ${spec.unit} (${total > 0 ? (100 * p.value / total).toFixed(1) : '0.0'} %)`));
      ul.appendChild(li);
    });
    el.appendChild(ul);
    el.dataset.points = String(parts.length);
    return svg;
  }

  /* Residual colour: blue where the model predicts more power than was measured, grey near
   * zero, red where the car drew more than predicted; bins of `step` kW. */
  const RES_STEPS = 5;
  function residualBin(r, step) {
    if (r == null || !Number.isFinite(r)) return null;
    const b = Math.round(r / step);
    return Math.max(-RES_STEPS, Math.min(RES_STEPS, b));
  }
  function binColor(b) {
    if (b == null) return '#999999';
    const f = Math.abs(b) / RES_STEPS;
    const grey = [150, 150, 150], end = b < 0 ? [33, 102, 172] : [178, 24, 43];
    const c = grey.map((v, k) => Math.round(v + (end[k] - v) * f));
    return `rgb(${c[0]},${c[1]},${c[2]})`;
  }

  /* The track on a map: Leaflet with no tile layer unless a tile URL is given (no tile
   * server is needed: a blank background with a scale), the track as polylines coloured by
   * residual, a marker for the charts' cursor. Points are added in time order; points closer
   * than minStepM to the last one are skipped (a smooth track without every 10 Hz sample).
   * The colour is the residual's mean over about 10 s (an exponential mean on the points'
   * times): a single sample's residual is mostly noise. With opts.maxPoints the oldest
   * stretch goes, a twentieth at a time, once the track holds more. */
  function trackMap(el, opts) {
    opts = opts || {};
    el.textContent = '';
    const map = L.map(el, {attributionControl: false, preferCanvas: true, zoomSnap: 0.25});
    L.control.scale({imperial: false}).addTo(map);
    if (opts.tileUrl) L.tileLayer(opts.tileUrl, {maxZoom: 19}).addTo(map);
    map.setView([0, 0], 2);
    const layer = L.layerGroup().addTo(map);
    const renderer = L.canvas({padding: 0.2});
    const step = opts.residualStepKw || 1.0, minStepM = opts.minStepM == null ? 2.0 : opts.minStepM;
    const cursor = L.circleMarker([0, 0], {radius: 6, color: '#111', weight: 2, fillColor: '#fff',
                                           fillOpacity: 1, renderer});
    /* bounded: past maxPoints (plus a chunk) the oldest polylines go, whole */
    const maxPoints = opts.maxPoints || Infinity, chunk = Math.max(1, Math.floor(maxPoints / 20));
    const runs = []; /* [{line, n}] in time order */
    const t = [], lat = [], lon = [];
    const tauS = opts.residualTauS || 10.0;
    /* the view follows the track until the user pans or zooms; "fit" brings that back */
    let line = null, bin, bounds = null, autoFit = true, fitting = false, last = null, rMean = null, rT = null;
    map.on('dragstart', () => { autoFit = false; });
    map.on('zoomstart', () => { if (!fitting) autoFit = false; });
    const api = {
      map, points: () => t.length,
      clear() {
        layer.clearLayers(); t.length = lat.length = lon.length = runs.length = 0; line = null; bounds = null;
        last = null; rMean = rT = null; el.dataset.points = '0';
      },
      add(ti, la, lo, res) {
        if (res != null && Number.isFinite(res)) {
          const k = rT == null || !(ti > rT) ? 1 : 1 - Math.exp(-(ti - rT) / tauS);
          rMean = rMean == null ? res : rMean + k * (res - rMean);
          rT = ti;
        }
        if (la == null || lo == null || !Number.isFinite(la) || !Number.isFinite(lo)) { line = null; return; }
        const p = L.latLng(la, lo);
        if (last && map.distance(last, p) < minStepM && t.length) return;
        const b = residualBin(rMean, step);
        if (!line || b !== bin) {
          const pts = line && last ? [last, p] : [p];
          line = L.polyline(pts, {color: binColor(b), weight: 4, opacity: 0.9, renderer}).addTo(layer);
          runs.push({line, n: 0});
          bin = b;
        } else {
          line.addLatLng(p);
        }
        runs[runs.length - 1].n++;
        last = p;
        t.push(ti); lat.push(la); lon.push(lo);
        bounds = bounds ? bounds.extend(p) : L.latLngBounds(p, p);
        if (t.length > maxPoints + chunk) {
          let drop = 0;
          while (runs.length > 1 && drop < chunk) { const r = runs.shift(); layer.removeLayer(r.line); drop += r.n; }
          t.splice(0, drop); lat.splice(0, drop); lon.splice(0, drop);
          bounds = L.latLngBounds(lat.map((a, i) => [a, lon[i]]));
        }
        el.dataset.points = String(t.length);
      },
      /* Drops the stretch before time x (the ring's oldest point), whole polylines, once
       * there is a chunk of it. */
      trimBefore(x) {
        let k = 0, hi = t.length;
        while (k < hi) { const m = (k + hi) >> 1; if (t[m] < x) k = m + 1; else hi = m; }
        if (k < chunk) return;
        let drop = 0;
        while (runs.length > 1 && drop + runs[0].n <= k) { const r = runs.shift(); layer.removeLayer(r.line); drop += r.n; }
        if (!drop) return;
        t.splice(0, drop); lat.splice(0, drop); lon.splice(0, drop);
        bounds = L.latLngBounds(lat.map((a, i) => [a, lon[i]]));
        el.dataset.points = String(t.length);
      },
      fit(force) {
        if (force) autoFit = true;
        if (!bounds || !autoFit) return;
        fitting = true;
        map.fitBounds(bounds.pad(0.05), {animate: false, maxZoom: 17});
        fitting = false;
      },
      /* The cursor at time x (nearest point), or hidden for null. */
      cursorAt(x) {
        if (x == null || !t.length) { cursor.remove(); return; }
        let lo = 0, hi = t.length - 1;
        while (lo < hi) { const m = (lo + hi) >> 1; if (t[m] < x) lo = m + 1; else hi = m; }
        if (lo > 0 && Math.abs(t[lo - 1] - x) < Math.abs(t[lo] - x)) lo--;
        cursor.setLatLng([lat[lo], lon[lo]]);
        if (!map.hasLayer(cursor)) cursor.addTo(map);
      },
      legend() {
        const d = document.createElement('div');
        d.className = 'ev-maplegend';
        for (let b = -RES_STEPS; b <= RES_STEPS; b++) {
          const s = document.createElement('span');
          s.style.background = binColor(b);
          s.title = `${(b * step).toFixed(1)} kW`;
          d.appendChild(s);
        }
        const cap = document.createElement('div');
        cap.textContent = `residual (measured - model): blue ${(-RES_STEPS * step).toFixed(0)} kW, red +${(RES_STEPS * step).toFixed(0)} kW`;
        d.appendChild(cap);
        return d;
      },
    };
    el.dataset.points = '0';
    if (opts.sync) group(opts.sync).cursorFns.push(x => api.cursorAt(x));
    if (g.ResizeObserver) new ResizeObserver(() => map.invalidateSize()).observe(el);
    el.evmap = api;
    return api;
  }

  g.evcharts = {Ring, lineChart, setChartData, pie, trackMap, group, COLORS, residualBin, binColor};
})(window);
