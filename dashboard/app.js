/* app.js: the live dashboard. Connects to the broker that served the page (mosquitto's
 * websockets listener with http_dir), finds every vehicle under evtelem/ from its retained
 * status, and shows the chosen one: big numbers, time-synced charts of a chosen window, the
 * track coloured by residual, per-source freshness, events, the loop's finding and the
 * session. Topics and JSON: docs/pipeline.md; this page: docs/dashboard.md.
 *
 * Test hooks (a contract): every live value is an element with data-key = its snapshot key
 * and data-value = the raw value as received (the JSON text of that member); it gets
 * data-stale when it has had no value for more than 5 s (or the car said offline); every
 * chart is an element with data-plot = its name, holding its canvas or SVG, and
 * data-points = the points it holds. Classic script (see evcharts.js for why). */
(function () {
  'use strict';
  const STALE_MS = 5000;
  const CAP = 36000;          /* points held: 1 h at 10 Hz, 10 h at 1 Hz; memory stays flat */
  const EVENTS_MAX = 200;
  const REDRAW_MS = 1000;     /* charts redraw at most once a second, whatever the rate */
  const TEXT_MS = 250;        /* numbers are redrawn at most 4 times a second */
  const COLS = ['ts', 'speed_mps', 'power_kw', 'model_power_kw', 'residual_kw', 'soc_pct',
                'model_soc_pct', 'energy_kwh', 'model_energy_kwh', 'lat', 'lon', 'session'];
  /* retained plain values (first paint) and the snapshot keys they stand for */
  const RETAINED = {'state/speed_mps': 'speed_mps', 'state/power_kw': 'power_kw',
                    'state/soc_pct': 'soc_pct', 'model/power_kw': 'model_power_kw',
                    'model/soc_pct': 'model_soc_pct', 'model/range_km': 'model_range_km'};
  const $ = s => document.querySelector(s);
  const ev = window.evcharts;

  const st = {
    client: null, vehicles: new Map(), root: null, online: false, chooseTimer: null,
    ring: new ev.Ring(CAP, COLS), live: new Map(), snapshotSeen: false,
    dupes: 0, badJson: 0, lastSession: null, sessionStart: new Map(), summary: null,
    src: {can: 0, gps: 0, wind: 0}, healthAt: 0, dirty: false, redrawTimer: null,
    textDirty: new Set(), textTimer: null, trip: null, derivedEls: {},
    follow: true, windowS: 600, zoom: null, mapUpTo: 0, charts: {}, map: null,
  };

  /* --- raw members of a flat JSON object: the text of each top-level value ------------- */
  function rawMembers(text) {
    const out = new Map();
    let i = 0;
    const n = text.length;
    const space = c => c === 32 || c === 9 || c === 10 || c === 13;
    const ws = () => { while (i < n && space(text.charCodeAt(i))) i++; };
    const str = () => { const s = i; i++; while (i < n && text[i] !== '"') { if (text[i] === '\\') i++; i++; } i++; return text.slice(s, i); };
    const val = () => {
      const s = i;
      if (text[i] === '"') return str();
      if (text[i] === '{' || text[i] === '[') {
        let depth = 0;
        while (i < n) {
          const c = text[i];
          if (c === '"') { str(); continue; }
          if (c === '{' || c === '[') depth++;
          else if (c === '}' || c === ']') { depth--; if (depth === 0) { i++; break; } }
          i++;
        }
        return text.slice(s, i);
      }
      while (i < n && text[i] !== ',' && text[i] !== '}' && !space(text.charCodeAt(i))) i++;
      return text.slice(s, i);
    };
    ws();
    if (text[i] !== '{') return out;
    i++;
    for (;;) {
      ws();
      if (i >= n || text[i] === '}') break;
      const k = JSON.parse(str());
      ws(); i++; ws(); /* the colon */
      out.set(k, val());
      ws();
      if (text[i] === ',') i++;
    }
    return out;
  }

  /* --- live values --------------------------------------------------------------------- */
  const FMT = {
    speed_mps: v => (v * 3.6).toFixed(1), power_kw: v => v.toFixed(1), model_power_kw: v => v.toFixed(1),
    residual_kw: v => v.toFixed(2), soc_pct: v => v.toFixed(1), model_soc_pct: v => v.toFixed(1),
    model_range_km: v => v.toFixed(0), pack_v: v => v.toFixed(1), pack_a: v => v.toFixed(1),
    energy_kwh: v => v.toFixed(3), model_energy_kwh: v => v.toFixed(3), wind_mps: v => v.toFixed(1),
    wind_dir_deg: v => v.toFixed(0), heading_deg: v => v.toFixed(0), elevation_m: v => v.toFixed(1),
    lat: v => v.toFixed(6), lon: v => v.toFixed(6),
    ts: v => new Date(v * 1000).toISOString().replace('T', ' ').slice(0, 19) + ' UTC',
  };
  function liveEl(key) {
    let el = st.live.get(key);
    if (el) return el;
    el = document.querySelector(`[data-key="${CSS.escape(key)}"]`);
    if (!el) { /* a key this page does not know (a newer publisher): listed as it comes */
      const row = document.createElement('tr');
      const th = document.createElement('th');
      th.textContent = key;
      el = document.createElement('td');
      el.dataset.key = key;
      row.appendChild(th);
      row.appendChild(el);
      $('#other-values').appendChild(row);
    }
    el._t = 0;
    st.live.set(key, el);
    return el;
  }
  /* value: the member already parsed (a snapshot's), or undefined to parse raw */
  function setLive(key, raw, now, retained, value) {
    const el = liveEl(key);
    el.dataset.value = raw;
    let v = value;
    if (v === undefined) try { v = JSON.parse(raw); } catch (e) { v = raw; }
    if (v !== null) el._t = retained ? -1 : now; /* a retained value's age is unknown */
    let text;
    if (v === null) text = '-';
    else if (typeof v === 'number') text = FMT[key] ? FMT[key](v) : String(v);
    else if (typeof v === 'object') text = Object.values(v).join(' / ');
    else text = String(v);
    /* the attribute at once, the text at most 4 times a second: at 10 Hz most of a
     * snapshot's cost was layout and paint of numbers no one can read that fast */
    el._text = text;
    st.textDirty.add(el);
    if (!st.textTimer) st.textTimer = setTimeout(flushText, TEXT_MS);
    markStale(el, Date.now());
  }
  function flushText() {
    st.textTimer = null;
    for (const el of st.textDirty) {
      const out = el._out || (el._out = el.querySelector('.v') || el);
      if (out.textContent !== el._text) out.textContent = el._text;
    }
    st.textDirty.clear();
  }
  function markStale(el, now) {
    const stale = !st.online || !(el._t > 0) || now - el._t > STALE_MS;
    if (stale !== el.hasAttribute('data-stale')) el.toggleAttribute('data-stale', stale);
  }
  function staleTick() {
    const now = Date.now();
    for (const el of st.live.values()) markStale(el, now);
    for (const [name, t] of Object.entries(st.src)) {
      const el = $(`[data-source="${name}"]`);
      const age = t > 0 ? (now - t) / 1000 : null;
      setText(el, 'ageS', age == null ? '' : age.toFixed(0));
      setText(el.querySelector('.age'), null, age == null ? 'no data' : age < 1.5 ? 'live' : `${age.toFixed(0)} s ago`);
      const stale = !st.online || age == null || age * 1000 > STALE_MS;
      if (stale !== el.hasAttribute('data-stale')) el.toggleAttribute('data-stale', stale);
    }
    const h = $('[data-role="health"]'), hs = !st.healthAt || now - st.healthAt > 30000;
    if (hs !== h.hasAttribute('data-stale')) h.toggleAttribute('data-stale', hs);
    sessionTick();
  }
  /* Writes a text (or a data- attribute) only when it changes: a write is a layout and a
   * paint even when the text is the same, four times a second on each of these. */
  function setText(el, attr, text) {
    const k = attr ? '_a' + attr : '_t';
    if (el[k] === text) return;
    el[k] = text;
    if (attr) el.dataset[attr] = text;
    else el.textContent = text;
  }

  /* --- snapshots ----------------------------------------------------------------------- */
  function onSnapshot(text) {
    let obj;
    try { obj = JSON.parse(text); } catch (e) { obj = null; }
    if (!obj || typeof obj !== 'object' || typeof obj.ts !== 'number') {
      st.badJson++;
      $('[data-role="bad"]').textContent = String(st.badJson);
      return;
    }
    /* at least once: the same row may come twice (a broker or car restart); seq names it
     * when the publisher sends one, else the session and the grid time */
    const key = obj.seq != null ? `q${obj.session}:${obj.seq}`
              : `s${obj.session}:${obj.mono_s != null ? obj.mono_s : obj.ts}`;
    if (st.ring.has(key)) {
      st.dupes++;
      $('[data-role="dupes"]').textContent = String(st.dupes);
      return;
    }
    const now = Date.now();
    st.snapshotSeen = true;
    for (const [k, raw] of rawMembers(text)) setLive(k, raw, now, false, obj[k]);
    const wasLast = st.ring.length === 0 || obj.ts >= st.ring.x(st.ring.length - 1);
    st.ring.push(key, obj);
    if (!wasLast) st.mapUpTo = -1; /* a late point: the map is redrawn from the ring */
    if (obj.pack_v != null || obj.pack_a != null) st.src.can = now;
    if (obj.lat != null && obj.lon != null) st.src.gps = now;
    if (obj.wind_mps != null) st.src.wind = now;
    /* the session's own start when the snapshot carries it (a page opened late shows the same
     * start as one open from the beginning); else the first snapshot seen */
    if (obj.session != null && (obj.session_start_ts != null || !st.sessionStart.has(obj.session)))
      st.sessionStart.set(obj.session, obj.session_start_ts != null ? obj.session_start_ts : obj.ts);
    st.lastSession = obj.session;
    derived(obj);
    scheduleRedraw();
  }

  function setDerived(name, v, text) {
    const el = st.derivedEls[name] || (st.derivedEls[name] = $(`[data-derived="${name}"]`));
    el.dataset.value = v == null ? '' : String(v);
    el._text = v == null ? '-' : text;
    st.textDirty.add(el);
    if (!st.textTimer) st.textTimer = setTimeout(flushText, TEXT_MS);
  }
  /* Wh/km since the page saw the session begin (or since it opened): the change of the
   * session's cumulative energy over the distance integrated from speed x time between
   * consecutive snapshots (gaps over 5 s skipped); the wind relative to the car from the
   * wind's compass direction and the heading. O(1) per snapshot. */
  function derived(o) {
    const tr = st.trip;
    if (!tr || tr.session !== o.session) st.trip = {session: o.session, e0: o.energy_kwh, dist: 0, t: o.ts, v: o.speed_mps};
    else if (o.ts > tr.t) {
      if (o.ts - tr.t <= 5 && o.speed_mps != null && tr.v != null) tr.dist += 0.5 * (o.speed_mps + tr.v) * (o.ts - tr.t);
      tr.t = o.ts;
      tr.v = o.speed_mps;
      if (tr.e0 == null) tr.e0 = o.energy_kwh;
    }
    const t = st.trip;
    const whkm = t.dist > 200 && t.e0 != null && o.energy_kwh != null ? (o.energy_kwh - t.e0) * 1000 / (t.dist / 1000) : null;
    setDerived('wh_per_km', whkm, whkm == null ? '-' : whkm.toFixed(0));
    if (o.wind_mps != null && o.wind_dir_deg != null && o.heading_deg != null) {
      const rel = ((o.wind_dir_deg - o.heading_deg) % 360 + 540) % 360 - 180; /* from the bow, + right */
      const head = o.wind_mps * Math.cos(rel * Math.PI / 180);
      setDerived('wind_relative_deg', rel,
        `${Math.abs(rel).toFixed(0)}° ${rel >= 0 ? 'right' : 'left'}, head ${head.toFixed(1)} m/s`);
    } else {
      setDerived('wind_relative_deg', null, '-');
    }
  }

  /* --- charts and map ------------------------------------------------------------------ */
  function makeCharts() {
    const C = ev.COLORS;
    const x = {label: 'time', time: true};
    const specs = {
      power_time: {title: 'Battery power', x, sync: 'live', series: [
        {label: 'measured kW', color: C.measured, unit: 'kW', col: 'power_kw'},
        {label: 'model kW', color: C.model, unit: 'kW', col: 'model_power_kw'}]},
      residual_time: {title: 'Residual (measured - model)', x, sync: 'live', height: 140, series: [
        {label: 'residual kW', color: C.residual, unit: 'kW', col: 'residual_kw'}]},
      speed_time: {title: 'Speed', x, sync: 'live', height: 160, series: [
        {label: 'speed km/h', color: C.speed, unit: 'km/h', col: 'speed_mps', factor: 3.6, dec: 1}]},
      soc_time: {title: 'State of charge', x, sync: 'live', height: 160, series: [
        {label: 'measured %', color: C.measured, unit: '%', col: 'soc_pct', dec: 1},
        {label: 'model %', color: C.model, unit: '%', col: 'model_soc_pct', dec: 1}]},
      energy_time: {title: 'Energy used this session', x, sync: 'live', height: 160, series: [
        {label: 'measured kWh', color: C.measured, unit: 'kWh', col: 'energy_kwh', dec: 3},
        {label: 'model kWh', color: C.model, unit: 'kWh', col: 'model_energy_kwh', dec: 3}]},
    };
    for (const [name, spec] of Object.entries(specs)) {
      const el = $(`[data-plot="${name}"]`);
      st.charts[name] = {el, spec};
      ev.lineChart(el, spec, [[], ...spec.series.map(() => [])]);
    }
    const g = ev.group('live');
    g.zoomFns.push((min, max, u) => {
      if (st.redrawing) return;
      const xs = u.data[0], n = xs.length;
      if (!n || (min <= xs[0] && max >= xs[n - 1])) { /* a double click: back to live */
        st.follow = true;
        st.zoom = null;
        $('#follow').hidden = true;
        scheduleRedraw();
        return;
      }
      st.follow = false; /* a drag zoom holds the window until "follow live" */
      st.zoom = [min, max];
      $('#follow').hidden = false;
      scheduleRedraw();
    });
    st.map = ev.trackMap($('[data-plot="track_map"]'), {sync: 'live', maxPoints: CAP,
                                                        tileUrl: localStorage.getItem('evtelem.tileUrl') || ''});
    $('#map-legend').appendChild(st.map.legend());
  }

  function scheduleRedraw() {
    st.dirty = true;
    if (!st.redrawTimer) st.redrawTimer = setTimeout(redraw, REDRAW_MS);
  }
  function redraw() {
    st.redrawTimer = null;
    if (!st.dirty) return;
    st.dirty = false;
    const r = st.ring, n = r.length;
    let from = 0, to = n, range = null;
    if (n) {
      const last = r.x(n - 1);
      if (st.follow) {
        const lo = st.windowS > 0 ? last - st.windowS : -Infinity;
        from = st.windowS > 0 ? r.lowerBound(lo) : 0;
        range = [Math.max(lo, r.x(0)), last];
        if (range[1] - range[0] < 1) range = [range[1] - 1, range[1]];
      } else {
        from = r.lowerBound(st.zoom[0]);
        to = Math.min(n, r.lowerBound(st.zoom[1]) + 1);
        range = st.zoom;
      }
    }
    st.redrawing = true;
    const xs = r.slice('ts', from, to);
    for (const {el, spec} of Object.values(st.charts)) {
      const data = [xs];
      for (const s of spec.series) {
        let ys = r.slice(s.col, from, to);
        if (s.factor) ys = ys.map(v => v == null ? null : v * s.factor);
        data.push(ys);
      }
      ev.setChartData(el, data, range);
      el.dataset.held = String(n);
    }
    st.redrawing = false;
    /* the map takes the points that came since the last redraw (it bounds itself, as the
     * ring does); a late point that went into the middle of the ring redraws it whole */
    if (st.mapUpTo < 0) {
      st.map.clear();
      st.mapUpTo = r.evicted;
    }
    for (let i = Math.max(0, st.mapUpTo - r.evicted); i < n; i++)
      st.map.add(r.x(i), r.get('lat', i), r.get('lon', i), r.get('residual_kw', i));
    st.mapUpTo = r.evicted + n; /* counted from the first point the ring ever held */
    if (n) st.map.trimBefore(r.x(0)); /* the map spans what the ring holds */
    st.map.fit(false);
    $('[data-role="held"]').textContent = String(n);
    if (st.dirty && !st.redrawTimer) st.redrawTimer = setTimeout(redraw, REDRAW_MS);
  }

  /* --- the other topics ---------------------------------------------------------------- */
  function vehicle(root) {
    let v = st.vehicles.get(root);
    if (!v) {
      v = {root, id: root.replace(/^evtelem\//, ''), status: 'unknown', cache: new Map()};
      st.vehicles.set(root, v);
      renderPicker();
    }
    return v;
  }
  function onStatus(root, payload) {
    const v = vehicle(root);
    v.status = payload;
    renderPicker();
    if (!st.root && payload === 'online') choose(root);
    else if (!st.root && !st.chooseTimer) st.chooseTimer = setTimeout(chooseParked, 1500);
    if (root === st.root) showStatus();
  }
  /* No car online: the one chosen last time on this browser, else the one with the most
   * retained values. */
  function chooseParked() {
    st.chooseTimer = null;
    if (st.root || !st.vehicles.size) return;
    const last = localStorage.getItem('evtelem.car');
    if (last && st.vehicles.has(last)) return choose(last);
    const best = [...st.vehicles.values()].sort((a, b) => b.cache.size - a.cache.size || (a.root < b.root ? -1 : 1))[0];
    choose(best.root);
  }
  function renderPicker() {
    const sel = $('#vehicle');
    const roots = [...st.vehicles.keys()].sort();
    sel.textContent = '';
    for (const root of roots) {
      const v = st.vehicles.get(root);
      const o = document.createElement('option');
      o.value = root;
      o.dataset.status = v.status;
      o.textContent = `${v.id} (${v.status})`;
      if (root === st.root) o.selected = true;
      sel.appendChild(o);
    }
    $('[data-role="vehicles"]').textContent = String(roots.length);
  }
  function showStatus() {
    const v = st.vehicles.get(st.root);
    const s = v ? v.status : 'unknown';
    st.online = s === 'online';
    const el = $('[data-role="car-status"]');
    el.dataset.status = s;
    el.textContent = s;
    staleTick();
  }

  function onEvent(name, text) {
    let obj = null;
    try { obj = JSON.parse(text); } catch (e) { obj = null; }
    const li = document.createElement('li');
    li.dataset.event = name;
    const when = obj && typeof obj.ts === 'number' ? FMT.ts(obj.ts).slice(11, 19) : new Date().toISOString().slice(11, 19);
    const detail = obj && typeof obj === 'object' ? Object.entries(obj).filter(([k]) => k !== 'ts' && k !== 'session')
      .map(([k, v]) => `${k}=${typeof v === 'object' ? JSON.stringify(v) : v}`).join(' ') : text;
    li.textContent = `${when} ${name} ${detail}`;
    const ul = $('#events');
    ul.insertBefore(li, ul.firstChild);
    while (ul.children.length > EVENTS_MAX) ul.removeChild(ul.lastChild);
    $('[data-role="events-count"]').textContent = String(ul.children.length);
  }

  function onEffect(text) {
    const el = $('[data-role="effect"]');
    el.dataset.value = text;
    let e = null;
    try { e = JSON.parse(text); } catch (x) { e = null; }
    if (!e) { el.textContent = text; return; }
    const pct = v => v == null ? '-' : `${v.toFixed(1)} %`;
    el.textContent = (e.effect ? `${e.effect} = ${e.value} ${e.unit || ''}` : 'no effect found') +
      (e.ambiguous_with ? ` (or ${e.ambiguous_with})` : '') +
      `; energy error ${pct(e.before && e.before.energy_error_pct)} -> ${pct(e.after && e.after.energy_error_pct)}` +
      (e.samples != null ? `, ${e.samples} s` : '');
  }

  function onSummary(id, text) {
    let s = null;
    try { s = JSON.parse(text); } catch (e) { s = null; }
    if (!s) return;
    st.summary = {id, s};
    const el = $('[data-role="summary"]');
    el.dataset.session = id;
    el.dataset.value = text;
    /* a figure the session did not measure is null: shown as "-", never "NaN" */
    const f = (v, d) => (typeof v === 'number' && isFinite(v)) ? v.toFixed(d) : '-';
    el.textContent = `session ${id}: ${f(s.duration_s / 60, 1)} min, ${f(s.distance_km, 2)} km, ` +
      `${f(s.energy_measured_kwh, 3)} kWh measured, ${f(s.energy_model_kwh, 3)} kWh model` +
      (s.energy_error_pct != null ? ` (${s.energy_error_pct > 0 ? '+' : ''}${f(s.energy_error_pct, 1)} %)` : '') +
      `, SOC ${f(s.soc_start_pct, 1)} -> ${f(s.soc_end_pct, 1)} %` +
      (s.soc_source === 'bus' ? ' (the car\'s own)' : s.soc_source === 'current' ? ' (estimated from the current)' : '');
  }
  function sessionTick() {
    const id = st.lastSession;
    const t0 = id != null ? st.sessionStart.get(id) : null;
    const n = st.ring.length;
    setText($('[data-role="session-start"]'), null, t0 != null ? FMT.ts(t0) : '-');
    if (t0 != null && n) {
      const d = st.ring.x(n - 1) - t0;
      setText($('[data-role="session-duration"]'), null,
        `${Math.floor(d / 3600)}:${String(Math.floor(d / 60) % 60).padStart(2, '0')}:${String(Math.floor(d) % 60).padStart(2, '0')}`);
    }
  }

  function onHealth(text) {
    let h = null;
    try { h = JSON.parse(text); } catch (e) { h = null; }
    if (!h) return;
    st.healthAt = Date.now();
    const el = $('[data-role="health"]');
    el.dataset.value = text;
    const parts = [];
    if (h.frames_per_s != null) parts.push(`CAN ${h.frames_per_s} frames/s`);
    if (h.clock) parts.push(`clock ${h.clock.source}/${h.clock.quality}` +
      (h.clock.gps_offset_s != null ? ` (GPS ${h.clock.gps_offset_s > 0 ? '+' : ''}${h.clock.gps_offset_s} s)` : ''));
    parts.push(`drops ${h.drops}`, `backlog ${h.outbox_backlog}`, `errors ${h.parse_errors}`);
    el.textContent = parts.join(', ');
    /* the live daemon names its sources: a closed one is shown as such */
    if (Array.isArray(h.sources)) {
      for (const s of h.sources) {
        const kind = /can|obd/i.test(s.name) ? 'can' : /gps/i.test(s.name) ? 'gps' : /wind|serial|tty/i.test(s.name) ? 'wind' : null;
        if (!kind) continue;
        $(`[data-source="${kind}"] .open`).textContent = s.open ? '' : ' (closed)';
      }
    }
  }

  /* --- MQTT ---------------------------------------------------------------------------- */
  function choose(root) {
    if (root === st.root) return;
    st.root = root;
    localStorage.setItem('evtelem.car', root);
    st.ring.clear();
    st.snapshotSeen = false;
    st.sessionStart.clear();
    st.lastSession = null;
    st.trip = null;
    for (const el of st.live.values()) { el._t = 0; el.removeAttribute('data-value'); el.removeAttribute('data-stale'); }
    for (const k of Object.keys(st.src)) st.src[k] = 0;
    st.mapUpTo = -1;
    $('#events').textContent = '';
    $('[data-role="effect"]').textContent = '-';
    $('[data-role="summary"]').textContent = '-';
    renderPicker();
    showStatus();
    /* first paint: what the broker kept for this car (its age unknown: stale until fresh) */
    for (const [sub, text] of st.vehicles.get(root).cache) handle(sub, text, true);
    scheduleRedraw();
  }

  /* Topics kept per car for a later choice of that car (the retained ones). */
  const CACHED = new Set([...Object.keys(RETAINED), 'model/effect', 'session/current']);

  function handle(sub, text, retained) {
    if (sub === 'snapshot') onSnapshot(text);
    else if (sub === 'health') onHealth(text);
    else if (sub === 'model/effect') onEffect(text);
    else if (sub.startsWith('event/')) onEvent(sub.slice(6), text);
    else if (/^session\/\d+\/summary$/.test(sub)) onSummary(sub.split('/')[1], text);
    else if (sub === 'session/current') $('[data-role="session-current"]').textContent = text;
    else if (RETAINED[sub] && !st.snapshotSeen) setLive(RETAINED[sub], text, Date.now(), retained);
  }

  /* The car a topic belongs to: the longest known root that prefixes it; a status or a
   * snapshot names a new one. */
  function rootOf(topic) {
    let best = null;
    for (const root of st.vehicles.keys())
      if (topic.startsWith(root + '/') && (!best || root.length > best.length)) best = root;
    return best;
  }

  const utf8 = new TextDecoder();
  function onMessage(topic, buf, packet) {
    const text = utf8.decode(buf);
    const retained = !!packet.retain;
    if (topic.endsWith('/status') && (text === 'online' || text === 'offline')) {
      onStatus(topic.slice(0, -7), text);
      return;
    }
    let root = rootOf(topic);
    if (!root && topic.endsWith('/snapshot')) root = vehicle(topic.slice(0, -9)).root;
    if (!root) return;
    const sub = topic.slice(root.length + 1);
    if (CACHED.has(sub)) st.vehicles.get(root).cache.set(sub, text);
    if (!st.root && sub === 'snapshot') choose(root); /* a publisher without a status */
    if (root === st.root) handle(sub, text, retained);
  }

  function connect() {
    const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/';
    const conn = $('[data-role="connection"]');
    $('[data-role="broker"]').textContent = location.host;
    const c = mqtt.connect(url, {
      clientId: 'evtelem-dash-' + Math.random().toString(16).slice(2, 10),
      clean: true, keepalive: 30, reconnectPeriod: 1000, connectTimeout: 5000, protocolVersion: 4,
    });
    st.client = c;
    c.on('connect', () => {
      conn.textContent = 'connected';
      conn.dataset.state = 'connected';
      /* every car under evtelem/ at once: no message is missed between a car's status and a
       * subscription to it, and switching cars needs no new subscription */
      c.subscribe('evtelem/#', {qos: 1});
    });
    c.on('reconnect', () => { conn.textContent = 'reconnecting'; conn.dataset.state = 'reconnecting'; });
    c.on('close', () => { if (conn.dataset.state === 'connected') { conn.textContent = 'disconnected'; conn.dataset.state = 'disconnected'; } });
    c.on('error', () => { conn.textContent = 'error'; conn.dataset.state = 'error'; });
    c.on('message', onMessage);
  }

  /* --- controls ------------------------------------------------------------------------ */
  function controls() {
    $('#vehicle').addEventListener('change', e => choose(e.target.value));
    $('#window').addEventListener('change', e => {
      st.windowS = Number(e.target.value);
      st.follow = true;
      st.zoom = null;
      $('#follow').hidden = true;
      scheduleRedraw();
    });
    $('#follow').addEventListener('click', () => {
      st.follow = true;
      st.zoom = null;
      $('#follow').hidden = true;
      scheduleRedraw();
    });
    $('#recenter').addEventListener('click', () => st.map.fit(true));
    const tile = $('#tile-url');
    tile.value = localStorage.getItem('evtelem.tileUrl') || '';
    $('#tile-apply').addEventListener('click', () => {
      localStorage.setItem('evtelem.tileUrl', tile.value.trim());
      location.reload();
    });
  }

  function start() {
    makeCharts();
    controls();
    setInterval(staleTick, 250);
    connect();
    /* for tests and the curious: the keys of the points held, in order */
    window.evtelemDashboard = {
      keys: () => { const r = st.ring, a = []; for (let i = 0; i < r.length; i++) a.push(r.key(i)); return a; },
      stats: () => ({held: st.ring.length, dupes: st.dupes, badJson: st.badJson, root: st.root}),
    };
  }
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start);
  else start();
})();
