// eyerobot panel: the page side of eyerobot_panel/protocol.py (read its docstring: the
// messages on the WebSocket /ws). Plain JavaScript, no libraries, nothing fetched but
// this server's own files and its WebSocket, so it works offline.
//
// Messages only update `model` and mark what changed; one requestAnimationFrame callback
// draws what is marked from the latest data, so the page redraws at most once per frame
// however many messages arrive, and never queues up work behind them.
'use strict';

(() => {
  const WINDOW_S = 20;             // the rolling plots' time span [s]
  const RECONNECT_MS = 1000;       // a closed WebSocket is opened again after this
  const STALE_STATUS_S = 1.0;      // older controller status: a banner
  const SILENT_S = 3.0;            // no state message for this long: a banner
  const JOG_TIMEOUT_MS = 15000;    // a manual move with no answer by then is given up
  const LOG_LINES = 50;
  const MAX_TRACE_POINTS = 200000; // the oldest traced points go first
  const MAX_FILE_BYTES = 1 << 20;  // protocol.MAX_MESSAGE_BYTES
  const STEP_KEYS = { '1': 1, '2': 5, '3': 10, '4': 50 };  // the terminal jog's keys [um]
  // key: [axis, sign]; the upper key of each pair is +, the one below it - (eyerobot-jog)
  const MOVE_KEYS = { u: [0, 1], j: [0, -1], i: [1, 1], k: [1, -1], o: [2, 1], l: [2, -1] };
  const AXES = ['x', 'y', 'z'];
  const SERIES_KEYS = ['tip_error_um', 'rcm_error_um', 'force_mn'];
  const LOG_SPAN = 1000;           // a plot's values over more than this ratio: a log axis
  const COLOURS = {
    plan: '#2da44e', trace: '#1f6feb', tip: '#cf222e', grid: '#e1e4e8', text: '#57606a',
    eye: '#fff5f3', wall: '#e8b4ac', safe: '#8c959f', trocar: '#6e7781', needle: '#24292f',
    rcm: '#8250df', series: ['#1f6feb', '#8250df', '#bc4c00'],
  };

  const $ = (id) => document.getElementById(id);
  // Text into an element, only when it changed (25 states a second, most the same).
  const setText = (id, text) => {
    const element = $(id);
    const value = String(text);
    if (element.textContent !== value) element.textContent = value;
  };

  // What the server last told us.
  const model = {
    views: null,        // hello.views
    graph: null,        // {up, missing, status_age_s}
    controller: null,   // {state, index, text, tip_error_um, rcm_error_um} | null
    sim: null,
    side: null,         // {tip: [h, y], tail: [h, y]} | null
    tip: null,          // [x, y, h] the true tip in plane coordinates [mm] | null
    force_mn: null,     // the trocar force now [mN] | null
    deltaSource: null,  // 'planner' | 'manual': what the delta node passes | null
    plan: [],           // [[x, y], ...] [mm]
    trace: [],
    series: { t: [], tip_error_um: [], rcm_error_um: [], force_mn: [] },
    planBox: null,
    traceBox: null,
    lastStateAt: 0,     // performance.now() of the last state message
  };
  // What the page counts about itself (read by tests: draws never exceed frames).
  const stats = {
    messages: 0, states: 0, frames: 0, draws: 0, connects: 0, errors: 0,
    drawMs: 0,      // time spent drawing, all frames together [ms]
    longestMs: 0,   // the longest frame's drawing [ms]
  };
  const dirty = { plane: true, side: true, plots: true, text: true, banners: true };

  let socket = null;
  let connected = false;
  let attempts = 0;
  let nextId = 1;
  const pending = new Map();  // id -> {what, op, item (its log line), timer (a jog's)}
  let jogPending = null;      // the id of the manual move awaiting its answer
  let frameRequested = false;

  // ---- the connection ------------------------------------------------------------------

  // The run's token, from this page's address (the one eyerobot-launch prints): the
  // server lets in no WebSocket without it (unless it runs with no token).
  const TOKEN = new URLSearchParams(window.location.search).get('token');

  // The WebSocket's address; `withToken` false: as the page shows it (no secret on screen).
  function socketUrl(withToken = false) {
    const url = new URL('ws', window.location.href);
    url.protocol = window.location.protocol === 'https:' ? 'wss:' : 'ws:';
    url.search = '';
    if (withToken && TOKEN) url.searchParams.set('token', TOKEN);
    return url.href;
  }

  function connect() {
    attempts += 1;
    let ws;
    try {
      ws = new WebSocket(socketUrl(true));
    } catch (error) {
      setTimeout(connect, RECONNECT_MS);
      return;
    }
    socket = ws;
    ws.onopen = () => {
      connected = true;
      attempts = 0;
      stats.connects += 1;
      model.lastStateAt = performance.now();
      setLink();
      mark('banners');
    };
    ws.onmessage = (event) => {
      let message;
      try {
        message = JSON.parse(event.data);
      } catch (error) {
        log(`the server sent something that is not JSON: ${String(event.data).slice(0, 80)}`,
          'refused');
        return;
      }
      stats.messages += 1;
      receive(message);
    };
    ws.onclose = () => {
      if (socket !== ws) return;
      socket = null;
      const was = connected;
      connected = false;
      setLink();
      for (const id of [...pending.keys()]) {
        finish(id, false, 'no answer: the connection closed before it came');
      }
      if (was) log('the connection to the server closed; reconnecting every second', 'refused');
      mark('banners');
      setTimeout(connect, RECONNECT_MS);
    };
    ws.onerror = () => {};  // onclose follows and says it
  }

  function setLink() {
    const link = $('link');
    link.textContent = connected ? 'connected' :
      (stats.connects === 0 ? 'connecting' : 'disconnected');
    link.className = `link ${connected ? 'link-open' : 'link-closed'}`;
    document.body.classList.toggle('offline', !connected);
    for (const button of document.querySelectorAll('button')) button.disabled = !connected;
  }

  // ---- messages from the server --------------------------------------------------------

  function receive(message) {
    if (!message || typeof message !== 'object') return;
    switch (message.type) {
      case 'hello':
        model.views = message.views || null;
        // A new connection: what the page held may be old. The server sends the plan with
        // its first state, the trace's and the plots' points from then on.
        model.plan = [];
        model.planBox = null;
        clearTrace();
        clearSeries();
        model.side = null;
        model.tip = null;
        model.force_mn = null;
        mark('plane', 'side', 'plots', 'text');
        break;
      case 'state':
        stats.states += 1;
        model.lastStateAt = performance.now();
        takeState(message);
        break;
      case 'answer':
        finish(message.id, message.ok === true, String(message.text ?? ''), message.op);
        break;
      case 'error':
        if (message.id !== null && message.id !== undefined && pending.has(message.id)) {
          finish(message.id, false, `error: ${message.text}`);
        } else {
          showAnswer(`error from the server: ${message.text}`, 'refused');
          log(`error: ${message.text}`, 'refused');
        }
        break;
      default:
        break;
    }
  }

  function takeState(message) {
    // A state message carries what changed: a key that is absent keeps its value.
    if ('graph' in message) { model.graph = message.graph; mark('banners'); }
    if ('controller' in message) { model.controller = message.controller; mark('text'); }
    if ('sim' in message) { model.sim = message.sim; mark('text'); }
    if ('side' in message) { model.side = message.side; mark('side'); }
    if ('tip' in message) { model.tip = message.tip; mark('plane'); }
    if ('force_mn' in message) { model.force_mn = message.force_mn; mark('text'); }
    if ('delta_source' in message) { model.deltaSource = message.delta_source; mark('text'); }
    if (Array.isArray(message.plan)) {
      model.plan = message.plan;
      model.planBox = box(message.plan, null);
      clearTrace();  // a new plan: a new trace
      mark('plane', 'side');
    }
    if (Array.isArray(message.trace) && message.trace.length) {
      for (const point of message.trace) model.trace.push(point);
      if (model.trace.length > MAX_TRACE_POINTS) {
        model.trace.splice(0, model.trace.length - MAX_TRACE_POINTS);
        model.traceBox = box(model.trace, null);
      } else {
        model.traceBox = box(message.trace, model.traceBox);
      }
      mark('plane');
    }
    if (message.series && Array.isArray(message.series.t) && message.series.t.length) {
      addSeries(message.series);
      mark('plots', 'text');
    }
  }

  function clearTrace() {
    model.trace = [];
    model.traceBox = null;
  }

  function clearSeries() {
    model.series = { t: [], tip_error_um: [], rcm_error_um: [], force_mn: [] };
  }

  function addSeries(points) {
    const s = model.series;
    const last = s.t.length ? s.t[s.t.length - 1] : -Infinity;
    if (points.t[0] < last) clearSeries();  // time went back: a new run, a restarted sim
    for (let i = 0; i < points.t.length; i += 1) {
      model.series.t.push(points.t[i]);
      for (const key of SERIES_KEYS) {
        const values = points[key];
        model.series[key].push(Array.isArray(values) && i < values.length ? values[i] : null);
      }
    }
    // Keep the window (and a little more), cut in one go when it has grown by a tenth.
    const t = model.series.t;
    const cut = t[t.length - 1] - WINDOW_S * 1.1;
    if (t[0] < cut - WINDOW_S * 0.1) {
      let n = 0;
      while (n < t.length && t[n] < cut) n += 1;
      for (const key of ['t', ...SERIES_KEYS]) model.series[key].splice(0, n);
    }
  }

  function box(points, start) {
    let b = start ? { ...start } : null;
    for (const p of points) {
      if (!Array.isArray(p) || !Number.isFinite(p[0]) || !Number.isFinite(p[1])) continue;
      if (!b) b = { x0: p[0], x1: p[0], y0: p[1], y1: p[1] };
      else {
        if (p[0] < b.x0) b.x0 = p[0];
        if (p[0] > b.x1) b.x1 = p[0];
        if (p[1] < b.y0) b.y0 = p[1];
        if (p[1] > b.y1) b.y1 = p[1];
      }
    }
    return b;
  }

  // ---- commands ------------------------------------------------------------------------

  function send(command, what) {
    if (!connected || !socket) {
      showAnswer(`${what}: not sent, no connection to the server`, 'refused');
      return null;
    }
    const id = nextId;
    nextId += 1;
    socket.send(JSON.stringify({ id, ...command }));
    showAnswer(`#${id} ${what}: sent, waiting for the answer`, 'pending');
    // One line per command in the log: "sent" until its answer takes its place.
    pending.set(id, { what, op: command.op, item: log(`#${id} ${what}: sent`, 'pending') });
    return id;
  }

  function finish(id, ok, text, op) {
    const entry = pending.get(id);
    pending.delete(id);
    if (entry && entry.timer) clearTimeout(entry.timer);
    if (jogPending === id) jogPending = null;
    const what = entry ? entry.what : (op || 'command');
    let shown = text;
    if (!ok && !/refused|error|no answer/i.test(text)) shown = `refused: ${text}`;
    const line = `#${id} ${what}: ${shown}`;
    showAnswer(line, ok ? 'ok' : 'refused');
    if (entry && entry.item && entry.item.isConnected) {
      entry.item.textContent = `${entry.item.dataset.time} ${line}`;
      entry.item.className = ok ? 'ok' : 'refused';
    } else {
      log(line, ok ? 'ok' : 'refused');
    }
  }

  function showAnswer(text, kind) {
    const answer = $('answer');
    answer.textContent = text;
    answer.className = `answer ${kind}`;
  }

  function log(text, kind) {
    const list = $('log');
    const item = document.createElement('li');
    const time = new Date().toLocaleTimeString([], { hour12: false });
    item.dataset.time = time;
    item.textContent = `${time} ${text}`;
    if (kind) item.className = kind;
    list.prepend(item);
    while (list.children.length > LOG_LINES) list.lastElementChild.remove();
    return item;
  }

  function step() {
    const checked = document.querySelector('input[name="step"]:checked');
    return checked ? Number(checked.value) : 10;
  }

  function jog(axis, sign) {
    if (jogPending !== null) {
      // As the terminal jog: no new move while one is on its way (none pile up).
      showAnswer(`#${jogPending} the last manual move is still waiting for its answer; ` +
        'this one was not sent', 'pending');
      return;
    }
    const size = step();
    const delta = [0, 0, 0];
    delta[axis] = sign * size;
    const what = `${sign > 0 ? '+' : '-'}${AXES[axis]} ${size} um`;
    const id = send({ op: 'jog', dx_um: delta[0], dy_um: delta[1], dz_um: delta[2] }, what);
    if (id === null) return;
    jogPending = id;
    pending.get(id).timer = setTimeout(() => {
      if (pending.has(id)) finish(id, false, `no answer within ${JOG_TIMEOUT_MS / 1000} s`);
    }, JOG_TIMEOUT_MS);
  }

  function sendShapeFile(file) {
    if (file.size > MAX_FILE_BYTES) {
      showAnswer(`${file.name}: not sent, ${file.size} bytes; a shape file may have at most ` +
        `${MAX_FILE_BYTES} bytes`, 'refused');
      return;
    }
    const reader = new FileReader();
    reader.onload = () => {
      send({ op: 'shape', file: String(reader.result), filename: file.name },
        `shape file ${file.name}`);
    };
    reader.onerror = () => showAnswer(`${file.name}: could not be read`, 'refused');
    reader.readAsText(file);
  }

  function isTextEntry(element) {
    if (!element) return false;
    if (element.isContentEditable) return true;
    const tag = element.tagName;
    if (tag === 'TEXTAREA' || tag === 'SELECT') return true;
    if (tag !== 'INPUT') return false;
    return !['button', 'checkbox', 'radio', 'range', 'reset', 'submit', 'file', 'color',
      'image'].includes((element.type || 'text').toLowerCase());
  }

  function flash(button) {
    if (!button) return;
    button.classList.add('pressed');
    setTimeout(() => button.classList.remove('pressed'), 150);
  }

  function onKey(event) {
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    if (isTextEntry(document.activeElement)) return;
    const key = event.key;
    if (key in STEP_KEYS) {
      const radio = document.querySelector(`input[name="step"][value="${STEP_KEYS[key]}"]`);
      if (radio) radio.checked = true;
      event.preventDefault();
      return;
    }
    if (key in MOVE_KEYS) {
      event.preventDefault();
      if (event.repeat) return;  // one move per key press, as in the terminal
      const [axis, sign] = MOVE_KEYS[key];
      flash(document.querySelector(`.pad button[data-axis="${axis}"][data-sign="${sign}"]`));
      jog(axis, sign);
    }
  }

  function wire() {
    for (const button of document.querySelectorAll('button[data-op]')) {
      button.addEventListener('click', () => send({ op: button.dataset.op }, button.dataset.op));
    }
    for (const button of document.querySelectorAll('.pad button')) {
      button.addEventListener('click',
        () => jog(Number(button.dataset.axis), Number(button.dataset.sign)));
    }
    $('manual-toggle').addEventListener('click', () => {
      const on = model.deltaSource !== 'manual';
      send({ op: 'manual', on }, `manual moves ${on ? 'on' : 'off'}`);
    });
    $('shape-send').addEventListener('click', () => {
      const name = $('shape-name').value;
      send({ op: 'shape', name }, `shape ${name}`);
    });
    $('shape-file').addEventListener('change', (event) => {
      const file = event.target.files && event.target.files[0];
      if (file) sendShapeFile(file);
      event.target.value = '';  // the same file can be chosen again
    });
    document.addEventListener('keydown', onKey);
    window.addEventListener('resize', () => mark('plane', 'side', 'plots'));
    if (window.ResizeObserver) {
      const observer = new ResizeObserver(() => mark('plane', 'side', 'plots'));
      for (const id of ['plane', 'side', 'plot-tip', 'plot-rcm', 'plot-force']) {
        observer.observe($(id));
      }
    }
    // Time passes without messages too (a silent server, an old status): check twice a second.
    setInterval(() => mark('banners'), 500);
  }

  // ---- drawing -------------------------------------------------------------------------

  function mark(...parts) {
    for (const part of parts) dirty[part] = true;
    if (!frameRequested) {
      frameRequested = true;
      window.requestAnimationFrame(frame);
    }
  }

  function frame() {
    frameRequested = false;
    stats.frames += 1;
    const began = performance.now();
    let drew = false;
    for (const [part, draw] of PARTS) {
      if (!dirty[part]) continue;
      dirty[part] = false;
      drew = true;
      try {
        draw();
      } catch (error) {  // one part's bad data must not stop the others
        stats.errors += 1;
        console.error(`drawing ${part}:`, error);
      }
    }
    if (drew) stats.draws += 1;
    const took = performance.now() - began;
    stats.drawMs += took;
    if (took > stats.longestMs) stats.longestMs = took;
  }

  function format(value, digits = 3) {
    if (value === null || value === undefined || !Number.isFinite(value)) return '—';
    const size = Math.abs(value);
    if (size >= 1000) return value.toFixed(0);
    if (size >= 100) return value.toFixed(1);
    if (size >= 10) return value.toFixed(2);
    return value.toFixed(digits);
  }

  function lastValue(key) {
    const values = model.series[key];
    for (let i = values.length - 1; i >= 0; i -= 1) {
      if (values[i] !== null && Number.isFinite(values[i])) return values[i];
    }
    return null;
  }

  function stateClass(state) {
    if (!state) return 'state-none';
    if (state === 'IDLE' || state === 'DONE') return 'state-idle';
    if (state === 'HOLDING' || state.startsWith('FAULT')) return 'state-holding';
    return 'state-moving';
  }

  function drawText() {
    const c = model.controller;
    const state = $('ctl-state');
    setText('ctl-state', c ? c.state : '—');
    state.className = `state ${stateClass(c ? String(c.state) : '')}`;
    setText('ctl-index', c && c.index !== undefined && c.index !== null ? c.index : '—');
    setText('ctl-text', c ? String(c.text ?? '') : 'no controller status yet');
    const manual = model.deltaSource === 'manual';
    setText('manual-toggle', `manual moves: ${model.deltaSource ? (manual ? 'on' : 'off') :
      '—'}`);
    $('manual-toggle').setAttribute('aria-pressed', String(manual));
    // Now: the latest status (the plots' points stop while sim time stands still).
    const now = (value, key) => (Number.isFinite(value) ? value : lastValue(key));
    const tip = now(c ? c.tip_error_um : null, 'tip_error_um');
    const rcm = now(c ? c.rcm_error_um : null, 'rcm_error_um');
    const force = now(model.force_mn, 'force_mn');
    setText('ctl-tip', format(tip));
    setText('ctl-rcm', format(rcm));
    setText('ctl-force', format(force));
    setText('now-tip', format(tip));
    setText('now-rcm', format(rcm));
    setText('now-force', format(force));

    const s = model.sim;
    const level = $('sim-level');
    setText('sim-level', s ? s.level : '—');
    level.className = `level level-${s ? String(s.level).toLowerCase() : 'none'}`;
    setText('sim-message', s ? String(s.message ?? '') : 'no simulator status yet');
    setText('sim-contacts', s && s.contacts ? String(s.contacts) : '—');
    setText('sim-stalled', s ? String(s.stalled_steps ?? '—') : '—');
    setText('sim-slipped', s ? String(s.slipped_steps ?? '—') : '—');
  }

  function drawBanners() {
    const lines = [];
    if (!connected && stats.connects === 0) {
      lines.push(['closed', `Connecting to the panel server (${socketUrl()})` +
        `${attempts > 1 ? `: no answer yet, trying every second (attempt ${attempts})` : ''}.`]);
      if (attempts > 1) {
        lines.push(['closed', TOKEN ? 'If the server runs, it refused this page: the ' +
          'token in its address is not the run\'s, or the page is not of the panel\'s ' +
          'own address (the server\'s log says which).' : 'This address has no token: ' +
          'open the one eyerobot-launch printed (http://HOST:PORT/?token=...); the server ' +
          'lets no page in without it.']);
      }
    } else if (!connected) {
      lines.push(['closed', `No connection to the panel server (${socketUrl()}): ` +
        `reconnecting every second${attempts > 1 ? ` (attempt ${attempts})` : ''}. ` +
        'What the page shows is old.']);
    } else {
      const silent = (performance.now() - model.lastStateAt) / 1000;
      if (silent > SILENT_S) {
        lines.push(['stale', `No state from the server for ${silent.toFixed(0)} s.`]);
      }
      const g = model.graph;
      if (g && g.up === false) {
        const missing = Array.isArray(g.missing) && g.missing.length ?
          `missing: ${g.missing.join(', ')}` : 'some nodes are missing';
        lines.push(['graph', `The graph is not up: ${missing}.`]);
      }
      if (g) {
        const age = g.status_age_s;
        if (age === null || age === undefined) {
          lines.push(['stale', 'No controller status yet.']);
        } else if (age > STALE_STATUS_S) {
          lines.push(['stale', `The controller status is ${age.toFixed(1)} s old: ` +
            'the controller is not answering.']);
        }
      }
    }
    const banners = $('banners');
    const text = lines.map((line) => line.join('|')).join('\n');
    if (banners.dataset.shown === text) return;  // unchanged: leave the DOM alone
    banners.dataset.shown = text;
    banners.replaceChildren(...lines.map(([kind, words]) => {
      const p = document.createElement('p');
      p.className = `banner banner-${kind}`;
      p.textContent = words;
      return p;
    }));
  }

  // The canvas at the device's resolution, its context drawing in CSS pixels.
  function surface(canvas) {
    const ratio = window.devicePixelRatio || 1;
    const w = Math.max(1, canvas.clientWidth);
    const h = Math.max(1, canvas.clientHeight);
    const pw = Math.round(w * ratio);
    const ph = Math.round(h * ratio);
    if (canvas.width !== pw || canvas.height !== ph) {
      canvas.width = pw;
      canvas.height = ph;
    }
    const ctx = canvas.getContext('2d');
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, w, h);
    ctx.font = '12px system-ui, "DejaVu Sans", sans-serif';
    return { ctx, w, h, tiny: w < 80 || h < 60 };  // tiny: hidden, or being laid out
  }

  // A map from a box in mm into the canvas, y up, the whole box in view with a margin.
  function fit(b, w, h, margin) {
    const dx = Math.max(b.x1 - b.x0, 1e-6);
    const dy = Math.max(b.y1 - b.y0, 1e-6);
    const scale = Math.min((w - 2 * margin) / dx, (h - 2 * margin - 18) / dy);
    const cx = (b.x0 + b.x1) / 2;
    const cy = (b.y0 + b.y1) / 2;
    return {
      scale,
      x: (x) => w / 2 + (x - cx) * scale,
      y: (y) => (h - 18) / 2 - (y - cy) * scale,
    };
  }

  function grow(b, by) {
    return { x0: b.x0 - by, x1: b.x1 + by, y0: b.y0 - by, y1: b.y1 + by };
  }

  function union(a, b) {
    if (!a) return b;
    if (!b) return a;
    return { x0: Math.min(a.x0, b.x0), x1: Math.max(a.x1, b.x1),
      y0: Math.min(a.y0, b.y0), y1: Math.max(a.y1, b.y1) };
  }

  function polyline(ctx, points, map, colour, width) {
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.lineJoin = 'round';
    ctx.beginPath();
    let first = true;
    for (const p of points) {
      if (!Array.isArray(p) || !Number.isFinite(p[0]) || !Number.isFinite(p[1])) {
        first = true;
        continue;
      }
      if (first) ctx.moveTo(map.x(p[0]), map.y(p[1]));
      else ctx.lineTo(map.x(p[0]), map.y(p[1]));
      first = false;
    }
    ctx.stroke();
  }

  function dot(ctx, x, y, r, colour) {
    ctx.fillStyle = colour;
    ctx.beginPath();
    ctx.arc(x, y, r, 0, 2 * Math.PI);
    ctx.fill();
  }

  // A scale bar of a round length (1, 2 or 5 x 10^n mm) about a fifth of the width.
  function scaleBar(ctx, map, w, h) {
    const target = (w / 5) / map.scale;
    const power = 10 ** Math.floor(Math.log10(target));
    const length = [5, 2, 1].map((m) => m * power).find((l) => l <= target) || power;
    const pixels = length * map.scale;
    const x = 12;
    const y = h - 10;
    ctx.strokeStyle = COLOURS.needle;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x, y - 4);
    ctx.lineTo(x, y);
    ctx.lineTo(x + pixels, y);
    ctx.lineTo(x + pixels, y - 4);
    ctx.stroke();
    ctx.fillStyle = COLOURS.needle;
    ctx.textBaseline = 'bottom';
    ctx.textAlign = 'left';
    ctx.fillText(`${Number(length.toPrecision(2))} mm`, x + pixels + 6, y + 2);
  }

  function label(ctx, text, x, y, colour, align = 'left') {
    ctx.fillStyle = colour;
    ctx.textAlign = align;
    ctx.textBaseline = 'middle';
    ctx.fillText(text, x, y);
  }

  function drawPlane() {
    const { ctx, w, h, tiny } = surface($('plane'));
    if (tiny) return;
    let b = union(model.planBox, model.traceBox);
    if (!b) {
      label(ctx, 'no plan yet', w / 2, h / 2, COLOURS.text, 'center');
      return;
    }
    const size = Math.max(b.x1 - b.x0, b.y1 - b.y0, 0.01);
    b = grow(b, size * 0.05);
    const map = fit(b, w, h, 14);
    const plane = model.views && model.views.plane;
    if (plane && Array.isArray(plane.eye_centre) && Number.isFinite(plane.safe_radius_mm)) {
      // The safe region's edge, where it crosses the view (dashed).
      ctx.setLineDash([5, 4]);
      ctx.strokeStyle = COLOURS.safe;
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.arc(map.x(plane.eye_centre[0]), map.y(plane.eye_centre[1]),
        plane.safe_radius_mm * map.scale, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    polyline(ctx, model.plan, map, COLOURS.plan, 2);
    polyline(ctx, model.trace, map, COLOURS.trace, 1.5);
    const tip = Array.isArray(model.tip) ? model.tip : model.trace[model.trace.length - 1];
    if (tip) dot(ctx, map.x(tip[0]), map.y(tip[1]), 3.5, COLOURS.tip);
    label(ctx, `planned ${model.plan.length} points, traced ${model.trace.length}`,
      w - 8, 12, COLOURS.text, 'right');
    if (Array.isArray(model.tip)) {
      const [x, y, hh] = model.tip;
      label(ctx, `tip x ${format(x)}, y ${format(y)}, h ${format(hh)} mm`, w - 8, 28,
        COLOURS.text, 'right');
    }
    scaleBar(ctx, map, w, h);
  }

  function drawSide() {
    const { ctx, w, h, tiny } = surface($('side'));
    if (tiny) return;
    const v = model.views && model.views.side;
    if (!v) {
      label(ctx, 'waiting for the server', w / 2, h / 2, COLOURS.text, 'center');
      return;
    }
    const [ch, cy] = v.eye_centre;
    const r = v.eye_radius_mm;
    let b = { x0: ch - r, x1: ch + r, y0: cy - r, y1: cy + r };
    for (const p of v.trocar || []) b = union(b, { x0: p[0], x1: p[0], y0: p[1], y1: p[1] });
    b = grow(b, r * 0.06);
    const map = fit(b, w, h, 10);
    const circle = (radius) => {
      ctx.beginPath();
      ctx.arc(map.x(ch), map.y(cy), radius * map.scale, 0, 2 * Math.PI);
    };
    circle(r);                          // the wall: outer to inner radius
    ctx.fillStyle = COLOURS.wall;
    ctx.fill();
    circle(v.inner_radius_mm);
    ctx.fillStyle = COLOURS.eye;
    ctx.fill();
    ctx.setLineDash([5, 4]);            // the safe region
    circle(v.safe_radius_mm);
    ctx.strokeStyle = COLOURS.safe;
    ctx.lineWidth = 1;
    ctx.stroke();
    ctx.setLineDash([]);
    // The drawing plane, edge on (h = 0), with the plan's extent along y.
    ctx.strokeStyle = COLOURS.grid;
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(map.x(0), map.y(cy + v.inner_radius_mm));
    ctx.lineTo(map.x(0), map.y(cy - v.inner_radius_mm));
    ctx.stroke();
    if (model.planBox) {
      polyline(ctx, [[0, model.planBox.y0], [0, model.planBox.y1]], map, COLOURS.plan, 3);
    }
    if (Array.isArray(v.trocar) && v.trocar.length === 2) {
      polyline(ctx, v.trocar, map, COLOURS.trocar, 6);
    }
    if (Array.isArray(v.rcm)) {
      ctx.strokeStyle = COLOURS.rcm;
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.arc(map.x(v.rcm[0]), map.y(v.rcm[1]), 5, 0, 2 * Math.PI);
      ctx.stroke();
      label(ctx, 'RCM', map.x(v.rcm[0]), map.y(v.rcm[1]) + 15, COLOURS.rcm, 'center');
    }
    const s = model.side;
    if (s && Array.isArray(s.tip) && Array.isArray(s.tail)) {
      polyline(ctx, [s.tail, s.tip], map, COLOURS.needle, 2);
      dot(ctx, map.x(s.tip[0]), map.y(s.tip[1]), 3.5, COLOURS.tip);
    }
    label(ctx, 'h: into the eye \u2192', w - 8, 12, COLOURS.text, 'right');
    label(ctx, s ? `tip h ${format(s.tip[0])} mm, y ${format(s.tip[1])} mm` : 'no needle yet',
      8, 12, COLOURS.text);
    scaleBar(ctx, map, w, h);
  }

  function niceCeil(value) {
    if (!(value > 0)) return 1;
    const power = 10 ** Math.floor(Math.log10(value));
    return [1, 2, 5, 10].map((m) => m * power).find((c) => c >= value * (1 - 1e-9));
  }

  // An axis label: 0.0005, 0.02, 5, 200, 20000 (the ticks are round numbers).
  function tick(value) {
    if (value === 0) return '0';
    return Math.abs(value) >= 1000 ? value.toFixed(0) : String(Number(value.toPrecision(2)));
  }

  function decade(value) {
    const k = Math.round(Math.log10(value));
    return k >= -3 && k <= 4 ? String(Number(value.toPrecision(1))) : `1e${k}`;
  }

  function drawPlot(canvas, key, colour) {
    const { ctx, w, h, tiny } = surface(canvas);
    if (tiny) return;
    const t = model.series.t;
    const values = model.series[key];
    const left = 44;
    const right = 6;
    const top = 6;
    const bottom = 16;
    const now = t.length ? t[t.length - 1] : 0;
    const start = now - WINDOW_S;
    let lo = 0;
    let hi = 0;
    let smallest = Infinity;  // the smallest value above 0
    let first = t.length;
    for (let i = t.length - 1; i >= 0 && t[i] >= start; i -= 1) {
      first = i;
      const value = values[i];
      if (value === null || !Number.isFinite(value)) continue;
      if (value > hi) hi = value;
      if (value < lo) lo = value;
      if (value > 0 && value < smallest) smallest = value;
    }
    // Values over more than LOG_SPAN (an entry's millimetres, then a trace's hundredths of
    // a micrometre): a log axis, so the small ones still show; zeros sit on its floor.
    const log = lo >= 0 && hi / smallest > LOG_SPAN;
    let ticks;
    let y;
    if (log) {
      const floor = Math.floor(Math.log10(smallest));
      const ceiling = Math.max(Math.ceil(Math.log10(hi)), floor + 1);
      lo = 10 ** floor;
      hi = 10 ** ceiling;
      ticks = [];
      for (let k = floor; k <= ceiling; k += 1) ticks.push(10 ** k);
      y = (value) => top + (ceiling - Math.log10(Math.max(value, lo))) / (ceiling - floor) *
        (h - top - bottom);
    } else {
      hi = niceCeil(hi);
      lo = lo < 0 ? -niceCeil(-lo) : 0;
      ticks = [lo, (lo + hi) / 2, hi];
      y = (value) => top + (hi - value) / (hi - lo) * (h - top - bottom);
    }
    const x = (time) => left + (time - start) / WINDOW_S * (w - left - right);
    ctx.strokeStyle = COLOURS.grid;
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (const value of ticks) {
      ctx.moveTo(left, y(value));
      ctx.lineTo(w - right, y(value));
    }
    for (let s = 0; s <= WINDOW_S; s += 5) {
      ctx.moveTo(x(start + s), top);
      ctx.lineTo(x(start + s), h - bottom);
    }
    ctx.stroke();
    ctx.font = '11px system-ui, "DejaVu Sans", sans-serif';
    for (const value of [lo, hi]) {
      label(ctx, log ? decade(value) : tick(value), left - 4, y(value), COLOURS.text,
        'right');
    }
    if (log) label(ctx, 'log', w - right - 4, top + 7, COLOURS.text, 'right');
    ctx.textBaseline = 'alphabetic';
    for (let s = 0; s <= WINDOW_S; s += 5) {
      ctx.textAlign = s === WINDOW_S ? 'right' : 'center';
      ctx.fillStyle = COLOURS.text;
      ctx.fillText(s === WINDOW_S ? '0 s' : `-${WINDOW_S - s}`, x(start + s), h - 3);
    }
    if (first >= t.length) {
      label(ctx, 'no points yet', (left + w) / 2, (h - bottom) / 2, COLOURS.text, 'center');
      return;
    }
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    let open = false;
    for (let i = first; i < t.length; i += 1) {
      const value = values[i];
      if (value === null || !Number.isFinite(value)) { open = false; continue; }
      if (open) ctx.lineTo(x(t[i]), y(value));
      else ctx.moveTo(x(t[i]), y(value));
      open = true;
    }
    ctx.stroke();
  }

  function drawPlots() {
    drawPlot($('plot-tip'), 'tip_error_um', COLOURS.series[0]);
    drawPlot($('plot-rcm'), 'rcm_error_um', COLOURS.series[1]);
    drawPlot($('plot-force'), 'force_mn', COLOURS.series[2]);
  }

  const PARTS = [['banners', drawBanners], ['text', drawText], ['plane', drawPlane],
    ['side', drawSide], ['plots', drawPlots]];

  // ---- start ---------------------------------------------------------------------------

  // For tests and for the curious (the console): what the page holds and counts.
  window.eyerobotPanel = { model, stats, pending };

  wire();
  setLink();
  mark('banners', 'text', 'plane', 'side', 'plots');
  connect();
})();
