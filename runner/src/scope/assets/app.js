// flexjoint-run scope: the live run (server-sent events) or a recorded one (min/max
// ranges from the server), drawn on canvases with the min and max of every pixel
// column (no peak is lost however many samples a column holds). Loads nothing else.
'use strict';

const TOKEN = new URLSearchParams(location.search).get('token') || '';
const url = (p) => p + (p.includes('?') ? '&' : '?') + 'token=' + encodeURIComponent(TOKEN);
const $ = (id) => document.getElementById(id);

const PANELS = [
  { title: 'link angle y, reference model y_m, reference u_m (rad)', sigs: [['y', '#1565c0'], ['y_m', '#2e7d32'], ['u_m', '#9e9e9e']] },
  { title: 'command u (A), limits u_min / u_max (dashed)', sigs: [['u', '#c62828']], limits: true },
  { title: 'estimation error y - x_hat[1] (rad)', sigs: [['est', '#6a1b9a']] },
  { title: 'e_hat[1]', sigs: [['e_hat', '#ef6c00']] },
  { title: 'sigma', sigs: [['sigma', '#00838f']] },
  { title: 'timing (us): wake-up lateness, work; skipped periods (count)', sigs: [['late_us', '#5d4037'], ['work_us', '#f9a825'], ['skipped', '#d50000']] },
];
const SIGNALS = ['y', 'y_m', 'u_m', 'u', 'est', 'e_hat', 'sigma', 'late_us', 'work_us', 'skipped'];

const S = {
  info: null,
  mode: 'live',
  period: 1e-3,
  ring: null,          // live samples
  lastK: -1,
  received: 0,
  frames: 0,
  paused: false,
  span: 10,            // seconds shown
  view: null,          // [t0, t1] when paused or in replay
  range: null,         // replay: the server's min/max columns for S.view
  ended: false,
  dirty: true,
  lagged: 0,
  uLimits: [NaN, NaN],
  outcomes: {},        // tuning outcomes by request id
};
window.scope = S; // for the browser tests

// ---- live samples: a ring of the last window ------------------------------------------
class Ring {
  constructor(cap) {
    this.cap = cap; this.len = 0; this.head = 0;
    this.k = new Float64Array(cap);
    this.cols = {};
    for (const s of SIGNALS) this.cols[s] = new Float32Array(cap);
  }
  push(k, row) {
    const i = this.head;
    this.k[i] = k;
    for (const s of SIGNALS) this.cols[s][i] = row[s];
    this.head = (i + 1) % this.cap;
    if (this.len < this.cap) this.len++;
  }
  // index of the j-th oldest sample
  at(j) { return (this.head - this.len + j + this.cap) % this.cap; }
}

function addBatch(b) {
  const n = b.k.length;
  for (let j = 0; j < n; j++) {
    const k = b.k[j];
    if (k <= S.lastK) continue; // a batch sent twice at connect
    const row = {};
    for (const s of SIGNALS) { const v = b[s][j]; row[s] = v === null ? NaN : v; }
    S.ring.push(k, row);
    S.lastK = k;
    S.received++;
  }
  S.dirty = true;
}

// ---- min/max per pixel column -----------------------------------------------------------
// {sig: {min: Float64Array(n), max: Float64Array(n)}} over [t0, t1]
function columnsLive(t0, t1, n) {
  const out = {};
  for (const s of SIGNALS) out[s] = { min: new Float64Array(n).fill(NaN), max: new Float64Array(n).fill(NaN) };
  const r = S.ring, h = S.period, scale = n / (t1 - t0);
  for (let j = 0; j < r.len; j++) {
    const i = r.at(j);
    const t = r.k[i] * h;
    if (t < t0 || t > t1) continue;
    const c = Math.min(n - 1, Math.floor((t - t0) * scale));
    for (const s of SIGNALS) {
      const v = r.cols[s][i];
      if (!Number.isFinite(v)) continue;
      const o = out[s];
      if (!(o.min[c] <= v)) o.min[c] = v;
      if (!(o.max[c] >= v)) o.max[c] = v;
    }
  }
  return out;
}

function columnsReplay(n) {
  const out = {};
  const r = S.range;
  for (const s of SIGNALS) {
    const src = r && r.cols[s];
    const min = new Float64Array(n).fill(NaN), max = new Float64Array(n).fill(NaN);
    if (src) {
      const m = src.min.length;
      for (let c = 0; c < n; c++) {
        const i = Math.floor(c * m / n);
        if (src.min[i] !== null) { min[c] = src.min[i]; max[c] = src.max[i]; }
      }
    }
    out[s] = { min, max };
  }
  return out;
}

// ---- drawing ----------------------------------------------------------------------------
const LEFT = 58, RIGHT = 6, TOP = 16, BOTTOM = 16;
const canvases = [];

function buildPlots() {
  const root = $('plots');
  root.textContent = '';
  for (const p of PANELS) {
    const div = document.createElement('div');
    div.className = 'plot';
    const c = document.createElement('canvas');
    const title = document.createElement('div');
    title.className = 'title legend';
    for (const [name, color] of p.sigs) {
      const sp = document.createElement('span');
      sp.style.color = color;
      sp.textContent = '\u25A0 ' + name;
      title.appendChild(sp);
    }
    const t = document.createElement('span');
    t.className = 'muted';
    t.textContent = p.title;
    title.appendChild(t);
    div.appendChild(c); div.appendChild(title);
    root.appendChild(div);
    canvases.push(c);
    c.addEventListener('wheel', onWheel, { passive: false });
    c.addEventListener('mousedown', onDrag);
  }
}

function fmt(v) {
  if (!Number.isFinite(v)) return '-';
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
  return v.toPrecision(4).replace(/\.?0+$/, '');
}

function currentView() {
  if (S.mode === 'replay' || S.paused) return S.view;
  const tEnd = Math.max(S.lastK, 0) * S.period;
  return [tEnd - S.span, tEnd];
}

function draw() {
  const view = currentView();
  if (!view) return;
  const [t0, t1] = view;
  $('view').textContent = `${fmt(t0)} .. ${fmt(t1)} s (${fmt(t1 - t0)} s)` + (S.paused ? ' paused' : '');
  for (let pi = 0; pi < PANELS.length; pi++) {
    const c = canvases[pi], p = PANELS[pi];
    const dpr = window.devicePixelRatio || 1;
    const W = Math.max(100, Math.round(c.clientWidth * dpr)), H = Math.round(c.clientHeight * dpr);
    if (c.width !== W || c.height !== H) { c.width = W; c.height = H; }
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const w = W / dpr, h = H / dpr;
    g.clearRect(0, 0, w, h);
    const n = Math.max(1, Math.floor(w - LEFT - RIGHT));
    const cols = S.mode === 'replay' ? columnsReplay(n) : columnsLive(t0, t1, n);
    let lo = Infinity, hi = -Infinity;
    for (const [s] of p.sigs) {
      const o = cols[s];
      for (let i = 0; i < n; i++) {
        if (o.min[i] < lo) lo = o.min[i];
        if (o.max[i] > hi) hi = o.max[i];
      }
    }
    const lim = p.limits ? S.uLimits.filter(Number.isFinite) : [];
    for (const l of lim) { lo = Math.min(lo, l); hi = Math.max(hi, l); }
    if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
    if (hi - lo < 1e-12) { lo -= 0.5; hi += 0.5; }
    const pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
    const ph = h - TOP - BOTTOM;
    const Y = (v) => TOP + (hi - v) / (hi - lo) * ph;
    // frame, zero line, labels
    g.strokeStyle = '#ccc'; g.lineWidth = 1;
    g.strokeRect(LEFT - 0.5, TOP - 0.5, n + 1, ph + 1);
    if (lo < 0 && hi > 0) { g.strokeStyle = '#eee'; g.beginPath(); g.moveTo(LEFT, Y(0)); g.lineTo(LEFT + n, Y(0)); g.stroke(); }
    g.fillStyle = '#555'; g.font = '11px sans-serif'; g.textAlign = 'right';
    g.fillText(fmt(hi - pad), LEFT - 4, TOP + 9);
    g.fillText(fmt(lo + pad), LEFT - 4, TOP + ph);
    g.textAlign = 'left'; g.fillText(fmt(t0) + ' s', LEFT, h - 3);
    g.textAlign = 'right'; g.fillText(fmt(t1) + ' s', LEFT + n, h - 3);
    for (const l of lim) {
      g.strokeStyle = '#c62828'; g.setLineDash([5, 4]); g.beginPath();
      g.moveTo(LEFT, Y(l)); g.lineTo(LEFT + n, Y(l)); g.stroke(); g.setLineDash([]);
    }
    // each signal: through every column from its max to its min
    for (const [s, color] of p.sigs) {
      const o = cols[s];
      g.strokeStyle = color; g.lineWidth = 1.2; g.beginPath();
      let open = false;
      for (let i = 0; i < n; i++) {
        if (!Number.isFinite(o.min[i])) { open = false; continue; }
        const x = LEFT + i + 0.5;
        if (!open) { g.moveTo(x, Y(o.max[i])); open = true; } else g.lineTo(x, Y(o.max[i]));
        g.lineTo(x, Y(o.min[i]));
      }
      g.stroke();
    }
  }
  S.frames++;
}

function frame() {
  if (S.dirty) { S.dirty = false; draw(); }
  requestAnimationFrame(frame);
}

// ---- view: pause, zoom, pan -------------------------------------------------------------
function wholeSpan() {
  return S.mode === 'replay' ? [S.info.t_start, S.info.t_end] : null;
}

function setView(v) {
  let [a, b] = v;
  const minSpan = 20 * S.period;
  if (b - a < minSpan) { const m = (a + b) / 2; a = m - minSpan / 2; b = m + minSpan / 2; }
  if (S.mode === 'replay') {
    const [s, e] = wholeSpan();
    const span = Math.min(b - a, e - s);
    if (a < s) { a = s; b = s + span; }
    if (b > e) { b = e; a = e - span; }
    S.view = [a, b];
    fetchRange();
  } else {
    S.view = [a, b];
  }
  S.dirty = true;
}

function zoom(f, at) {
  if (S.mode === 'live' && !S.paused) {
    S.span = Math.min(S.info.window_s, Math.max(20 * S.period, S.span * f));
    S.dirty = true;
    return;
  }
  const [a, b] = S.view;
  const m = at === undefined ? (a + b) / 2 : at;
  setView([m - (m - a) * f, m + (b - m) * f]);
}

function tAt(canvas, clientX) {
  const r = canvas.getBoundingClientRect();
  const [a, b] = currentView();
  const n = r.width - LEFT - RIGHT;
  return a + (clientX - r.left - LEFT) / n * (b - a);
}

function onWheel(ev) {
  ev.preventDefault();
  if (S.mode === 'live' && !S.paused) { zoom(ev.deltaY > 0 ? 1.25 : 0.8); return; }
  zoom(ev.deltaY > 0 ? 1.25 : 0.8, tAt(ev.currentTarget, ev.clientX));
}

function onDrag(ev) {
  if (S.mode === 'live' && !S.paused) return;
  const c = ev.currentTarget, x0 = ev.clientX, v0 = S.view.slice();
  const move = (e) => {
    const r = c.getBoundingClientRect();
    const dt = (e.clientX - x0) / (r.width - LEFT - RIGHT) * (v0[1] - v0[0]);
    setView([v0[0] - dt, v0[1] - dt]);
  };
  const up = () => { window.removeEventListener('mousemove', move); window.removeEventListener('mouseup', up); };
  window.addEventListener('mousemove', move);
  window.addEventListener('mouseup', up);
}

function togglePause() {
  S.paused = !S.paused;
  if (S.paused) S.view = currentView().slice();
  $('pause').textContent = S.paused ? 'resume' : 'pause';
  S.dirty = true;
}

let rangeTimer = null;
function fetchRange() {
  clearTimeout(rangeTimer);
  rangeTimer = setTimeout(async () => {
    const [a, b] = S.view;
    const n = Math.max(100, Math.floor(canvases[0].clientWidth - LEFT - RIGHT));
    const r = await fetch(url(`/api/range?t0=${a}&t1=${b}&n=${n}`));
    if (r.ok) { S.range = await r.json(); S.dirty = true; }
  }, 30);
}

// ---- run state, tuning, events ----------------------------------------------------------
function showRun(run) {
  $('t-now').textContent = fmt(run.t);
  $('rms').textContent = fmt(run.rms === null ? NaN : run.rms);
  $('overruns').textContent = run.overruns;
  $('skipped').textContent = run.skipped;
  $('dropped').textContent = run.dropped + (S.lagged ? ` (+${S.lagged} batches lost by this page)` : '');
  if (run.stopped) {
    $('state').textContent = 'stopped: ' + run.stopped;
    $('state').className = 'stopped';
  } else if (S.mode === 'live') {
    $('state').textContent = 'running';
  }
}

function buildTunables(list) {
  const root = $('tunables');
  if (!list.length) return;
  root.textContent = '';
  for (const t of list) {
    const d = document.createElement('div');
    d.className = 'tun';
    d.innerHTML = '<label></label><input type="number" step="any"><button type="button">set</button><span class="now"></span><div class="muted lim"></div>';
    d.querySelector('label').textContent = t.name;
    const inp = d.querySelector('input');
    inp.id = 'tune-' + t.name; inp.min = t.lo; inp.max = t.hi; inp.value = t.value;
    d.querySelector('button').id = 'set-' + t.name;
    d.querySelector('.now').id = 'now-' + t.name;
    d.querySelector('.now').textContent = 'in force: ' + fmt(t.value);
    d.querySelector('.lim').textContent = `limits ${t.lo} .. ${t.hi}`;
    d.querySelector('button').addEventListener('click', () => sendTune(t.name, parseFloat(inp.value)));
    root.appendChild(d);
  }
}

function tuneStatus(text, attrs, refused) {
  const el = $('tune-status');
  el.textContent = text;
  el.className = refused ? 'refused' : '';
  for (const k of ['id', 'k', 'status']) el.dataset[k] = attrs[k] === undefined ? '' : attrs[k];
}

async function sendTune(name, value) {
  if (S.ended) return;
  let r;
  try {
    r = await fetch(url('/api/tune'), {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ name, value: Number.isFinite(value) ? value : null }),
    });
  } catch (e) {
    tuneStatus(`${name} = ${value}: not sent (${e})`, { status: 'error' }, true);
    return;
  }
  let body = null;
  try { body = await r.json(); } catch (e) { body = null; }
  if (r.status === 202) {
    // the loop may have applied it (and the stream said so) before this answer came
    if (S.outcomes[body.id]) showOutcome(S.outcomes[body.id]);
    else tuneStatus(`${name} = ${value}: queued (request ${body.id}), waiting for the loop`, { id: body.id, status: 'queued' }, false);
  } else {
    // refused by the server (limits, rate, queue) or by the FMU's check instance (then
    // with the request's id: its event in the table carries the same)
    const why = body && body.reason ? body.reason : `HTTP ${r.status}`;
    tuneStatus(`${name} = ${value}: REFUSED: ${why}`, { status: 'refused', id: body && body.id }, true);
  }
}

function addEvent(ev) {
  const tb = $('events').querySelector('tbody');
  const tr = document.createElement('tr');
  tr.className = ev.status;
  tr.dataset.id = ev.id; tr.dataset.k = ev.k; tr.dataset.status = ev.status; tr.dataset.name = ev.name; tr.dataset.value = ev.value;
  for (const v of [ev.k, fmt(ev.t), ev.name, fmt(ev.value), ev.status + (ev.reason ? ': ' + ev.reason : '')]) {
    const td = document.createElement('td'); td.textContent = v; tr.appendChild(td);
  }
  tb.insertBefore(tr, tb.firstChild);
}

function showOutcome(ev) {
  if (ev.status === 'applied') {
    const took = ev.apply_us == null ? '' : `; the FMU took it in ${fmt(ev.apply_us)} us`;
    tuneStatus(`${ev.name} = ${ev.value} applied from period ${ev.k} (t = ${fmt(ev.t)} s${took})`, ev, false);
  } else {
    const where = ev.apply_us == null ? `its check, at period ${ev.k}` : `the loop at period ${ev.k}`;
    tuneStatus(`${ev.name} = ${ev.value} REFUSED by the FMU (${where}): ${ev.reason}; nothing changed`, ev, true);
  }
}

function onTune(ev) {
  S.outcomes[ev.id] = ev;
  addEvent(ev);
  for (const t of ev.tunables || []) {
    const now = $('now-' + t.name);
    if (now) now.textContent = 'in force: ' + fmt(t.value);
  }
  if (ev.status === 'applied') {
    if (ev.name === 'u_min') S.uLimits[0] = ev.value;
    if (ev.name === 'u_max') S.uLimits[1] = ev.value;
  }
  showOutcome(ev);
  S.dirty = true;
}

function onEnd(run) {
  S.ended = true;
  showRun(run);
  $('stop').disabled = true;
  $('stop').textContent = 'stopped';
  for (const b of document.querySelectorAll('.tun button')) b.disabled = true;
}

async function stopRun() {
  $('stop').disabled = true;
  $('stop').textContent = 'stopping...';
  const r = await fetch(url('/api/stop'), { method: 'POST' });
  if (r.status !== 202) { $('stop').disabled = false; $('stop').textContent = 'STOP (failed: HTTP ' + r.status + ')'; }
}

function applyInfo(info) {
  S.info = info;
  S.mode = info.mode;
  S.period = info.period || 1e-3;
  S.uLimits = info.u_limits ? info.u_limits.slice() : [NaN, NaN];
  $('mode').textContent = info.mode === 'replay' ? 'replay' : 'live scope';
  buildTunables(info.tunables || []);
  const tb = $('events').querySelector('tbody');
  tb.textContent = '';
  for (const ev of info.events || []) addEvent(ev);
  showRun(info.run);
}

// ---- start ------------------------------------------------------------------------------
async function main() {
  buildPlots();
  $('pause').addEventListener('click', togglePause);
  $('zoom-in').addEventListener('click', () => zoom(0.5));
  $('zoom-out').addEventListener('click', () => zoom(2));
  $('zoom-reset').addEventListener('click', () => {
    if (S.mode === 'replay') setView(wholeSpan());
    else { S.span = S.info.window_s; if (S.paused) togglePause(); S.dirty = true; }
  });
  $('stop').addEventListener('click', stopRun);
  window.addEventListener('resize', () => { S.dirty = true; if (S.mode === 'replay') fetchRange(); });
  const r = await fetch(url('/api/state'));
  if (!r.ok) { $('state').textContent = 'refused: HTTP ' + r.status; return; }
  const info = await r.json();
  applyInfo(info);
  if (info.mode === 'replay') {
    $('state').textContent = 'replay: ' + info.rows + ' rows; ' + (info.run.stopped || '');
    $('stop').style.display = 'none';
    $('pause').style.display = 'none';
    setView(wholeSpan());
  } else {
    S.span = info.window_s;
    S.ring = new Ring(Math.ceil(info.window_s / S.period) + 16);
    const es = new EventSource(url('/api/stream'));
    // a browser opens at most 6 HTTP/1.1 connections to one site, and every open scope
    // tab of it holds one: a further tab's stream waits until another tab is closed
    let connected = false;
    setTimeout(() => {
      if (!connected && !S.ended) {
        $('state').textContent = 'waiting for the live stream: this browser may already hold its 6 connections to this address in other scope tabs; close one';
      }
    }, 3000);
    es.addEventListener('hello', (e) => { connected = true; applyInfo(JSON.parse(e.data)); });
    es.addEventListener('data', (e) => addBatch(JSON.parse(e.data)));
    es.addEventListener('state', (e) => {
      const s = JSON.parse(e.data);
      if (s.u_limits) S.uLimits = s.u_limits;
      showRun(s.run);
    });
    es.addEventListener('tune', (e) => onTune(JSON.parse(e.data)));
    es.addEventListener('lagged', (e) => { S.lagged += parseInt(e.data, 10) || 0; });
    es.addEventListener('end', (e) => { onEnd(JSON.parse(e.data).run); es.close(); });
    es.onerror = () => { if (!S.ended) $('state').textContent = 'disconnected (the run may have ended)'; };
  }
  requestAnimationFrame(frame);
}

main();
